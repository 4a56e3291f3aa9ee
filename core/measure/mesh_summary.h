// What a meshing run reports: the input, the grid meshed, the surface's measures, the timings.
// The CLI writes it as JSON (--report); the service sends it as its final message.
#ifndef MMT_CORE_MEASURE_MESH_SUMMARY_H_
#define MMT_CORE_MEASURE_MESH_SUMMARY_H_

#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "core/grid/label_volume.h"
#include "core/grid/volume_crop.h"
#include "core/measure/mesh_statistics.h"
#include "core/measure/triangle_shape.h"
#include "core/measure/volume_statistics.h"

namespace mmt {

// A simplified level of the surface.
struct SimplifiedSummary {
  double fraction = 1.0;
  int64_t target_triangles = 0;  // a level asked for by triangle count; 0: by fraction
  double max_error_mm = 0.0;
  std::string surface_path;  // where it was written, if a surface file was asked for
  SurfaceStatistics surface;
  TriangleShape shape;
};

// A finite-element volume mesh (TetGen on a surface level, or on the whole surface).
struct FeSummary {
  double fraction = 1.0;         // of the level it was made from (1: the unsimplified surface)
  int64_t target_triangles = 0;  // of that level; 0: by fraction
  std::string path;              // where it was written
  VolumeStatistics volume;
  double min_dihedral_p1_deg = 0, min_dihedral_p5_deg = 0;  // quantiles of tets' smallest angles
  double seconds = 0;            // the tetrahedralization's wall time
};

struct MeshSummary {
  std::string input_path;
  VolumeGeometry input_geometry;
  LabelType label_type = LabelType::kUint8;
  LabelCounts input_labels;          // voxels per label of the input
  VolumeGeometry mesh_geometry;      // after crop and downsampling
  std::optional<CropBox> crop;
  int downsample = 1;
  int threads = 1;
  bool has_surface = true;
  // False when only counts are known (a server streaming meshes it never holds whole): the
  // per-region measures, interfaces and element quality are then unknown (null in JSON).
  bool measured = true;
  SurfaceStatistics surface;
  bool has_volume = false;
  bool pure_tets = false;
  std::vector<int32_t> excluded;     // labels left out of the volume mesh
  VolumeStatistics volume;
  int64_t smoothing_limited_moves = 0;     // vertex steps scaled back to keep elements valid
  std::vector<SimplifiedSummary> simplified;
  std::vector<FeSummary> fe;         // one per FE mesh written (--fe-volume)
  // Seconds per phase, in the order they ran ("read_s", "extract_s", ...); "total_s" last.
  std::vector<std::pair<std::string, double>> timings;
  // When a server did the meshing: its phases, as it reported them.
  std::vector<std::pair<std::string, double>> server_timings;
  // Remote runs: bytes of the messages the client sent (header, slabs) and received (progress,
  // mesh blocks, summary), and the mesh blocks' encoding ("plain" or "compact"); empty locally.
  std::string wire_encoding;
  int64_t wire_sent_bytes = 0, wire_received_bytes = 0;
};

}  // namespace mmt

#endif  // MMT_CORE_MEASURE_MESH_SUMMARY_H_
