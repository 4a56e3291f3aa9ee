// Measures of an interface mesh: per-region area, enclosed volume and manifoldness.
#ifndef MMT_CORE_MEASURE_MESH_STATISTICS_H_
#define MMT_CORE_MEASURE_MESH_STATISTICS_H_

#include <cstdint>
#include <span>
#include <vector>

#include "core/interface_mesh.h"

namespace mmt {

struct RegionStatistics {
  int32_t label = 0;
  int64_t triangles = 0;           // triangles of its closed surface (incl. box faces)
  double area_mm2 = 0.0;           // area of its closed surface
  double volume_mm3 = 0.0;         // volume enclosed by its closed surface
  int64_t open_edges = 0;          // edges of its surface used by one triangle (0 when closed)
  int64_t nonmanifold_edges = 0;   // edges used by more than two of its triangles
  int64_t nonmanifold_vertices = 0;  // vertices around which its triangles form > 1 fan
  int64_t inconsistent_edges = 0;  // edges whose two triangles traverse it the same way
};

struct SurfaceStatistics {
  int64_t vertices = 0;
  int64_t triangles = 0;
  int64_t interfaces = 0;          // distinct label pairs
  std::vector<RegionStatistics> regions;  // sorted by label
};

// `threads` analyse the topology in parallel; the result does not depend on it.
SurfaceStatistics ComputeSurfaceStatistics(const InterfaceMesh& mesh, int threads = 1);

// Signed volume enclosed by a closed, outward-oriented triangle surface (divergence theorem,
// about the bounding-box centre to limit cancellation).
double EnclosedVolume(std::span<const Vec3> positions, std::span<const Triangle> triangles);

}  // namespace mmt

#endif  // MMT_CORE_MEASURE_MESH_STATISTICS_H_
