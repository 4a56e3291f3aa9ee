// From input slices to mesh chunks: crop, downsample, then the slab sweep.
#ifndef MMT_CORE_MESH_PIPELINE_H_
#define MMT_CORE_MESH_PIPELINE_H_

#include <memory>
#include <optional>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "core/execution_context.h"
#include "core/grid/label_volume.h"
#include "core/grid/volume_crop.h"
#include "core/interface_mesh.h"
#include "core/sweep/mesh_sink.h"
#include "core/sweep/slab_sweep.h"
#include "core/volume_mesh.h"

namespace mmt {

struct MeshOptions {
  int threads = 0;               // 0: all hardware threads
  int downsample = 1;            // mode filter over K x K x K blocks
  std::optional<CropBox> crop;   // input voxel index box, applied before downsampling
  bool surface = true;           // the interface mesh
  bool volume = false;           // the region-tagged volume mesh
  bool pure_tets = false;        // volume in tetrahedra only
  std::vector<int32_t> exclude = {0};  // labels left out of the volume mesh
  int max_slabs_in_flight = 0;   // streaming: slabs queued or meshing at once; 0: 2 x threads
  // MeshPipeline only: mesh one piece of the volume, fed its slices only (no crop or
  // downsampling: a client splitting a volume prepares it first).
  std::optional<SlicePiece> piece;
};

// The grid that is meshed: `input` cropped and downsampled as `options` ask.
absl::StatusOr<VolumeGeometry> MeshedGeometry(const VolumeGeometry& input, const MeshOptions& options);

// The sweep's options for `options`.
ExtractOptions ExtractOptionsFor(const MeshOptions& options);

// Builds now every entry of the cube-case table, which meshing otherwise builds on first use
// of each corner-label partition (2 x 4140 entries, about 30 MiB, a quarter of a second). A
// long-running process calls it at start: its footprint then stays flat as new cases appear,
// and the entries sit together instead of scattered among the pages jobs free.
void BuildAllCubeCases();

class MeshPipeline {
 public:
  static absl::StatusOr<std::unique_ptr<MeshPipeline>> Create(const VolumeGeometry& input,
                                                              LabelType type,
                                                              const MeshOptions& options,
                                                              MeshSink* sink,
                                                              const ExecutionContext* context);

  ~MeshPipeline();

  // The grid that is meshed (after crop and downsampling).
  const VolumeGeometry& mesh_geometry() const { return mesh_geometry_; }
  // Input slice k (k = slices added so far, from the piece's first), of the input geometry
  // and type.
  absl::Status AddSlice(SliceRef slice);
  absl::Status Finish();

 private:
  MeshPipeline() = default;

  VolumeGeometry input_geometry_;
  VolumeGeometry cropped_geometry_;
  VolumeGeometry mesh_geometry_;
  LabelType type_ = LabelType::kUint8;
  std::optional<CropBox> crop_;
  std::unique_ptr<class ModeDownsampler> downsampler_;
  std::unique_ptr<SlabSweep> sweep_;
  int64_t input_slices_ = 0;
  int64_t first_slice_ = 0, end_slice_ = 0;  // of the input (the piece's)
};

struct MeshResult {
  VolumeGeometry mesh_geometry;
  InterfaceMesh surface;  // when options.surface
  VolumeMesh volume;      // when options.volume
};

// The volume that is meshed: `volume` cropped and downsampled as `options` ask (a copy only
// when they ask for it).
absl::StatusOr<LabelVolume> PrepareVolume(const LabelVolume& volume, const MeshOptions& options);

// Meshes a volume held in memory (PrepareVolume, then ExtractMeshes).
absl::StatusOr<MeshResult> MeshVolume(const LabelVolume& volume, const MeshOptions& options,
                                      const ExecutionContext& context);

}  // namespace mmt

#endif  // MMT_CORE_MESH_PIPELINE_H_
