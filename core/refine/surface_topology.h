// What may move where on an interface mesh: each vertex's role and its box constraints.
#ifndef MMT_CORE_REFINE_SURFACE_TOPOLOGY_H_
#define MMT_CORE_REFINE_SURFACE_TOPOLOGY_H_

#include <array>
#include <cstdint>
#include <vector>

#include "core/grid/label_volume.h"
#include "core/interface_mesh.h"

namespace mmt {

// An edge is a *feature* edge unless exactly two triangles with the same label pair share it:
// the junction curves where three or more regions meet. A vertex with no feature edge lies
// inside one patch; with exactly two it lies on a junction curve; otherwise it is a corner.
enum class VertexRole : uint8_t { kPatch = 0, kCurve = 1, kCorner = 2 };

// The planes of the volume's box: index coordinate `axis` at its first (side 0) or last
// (side 1) grid node; bit 2 * axis + side of a vertex's box mask.
struct BoxPlanes {
  std::array<Vec3, 3> normal;  // unit normal of the planes of each axis, physical space
  // Removes from `d` the components that would leave the planes in `mask`.
  Vec3 Project(const Vec3& d, uint8_t mask) const;
};
BoxPlanes MakeBoxPlanes(const VolumeGeometry& grid);
// Box planes a grid point lies on.
uint8_t BoxMask(const GridPoint& g, const std::array<int64_t, 3>& dims);

struct SurfaceTopology {
  std::vector<VertexRole> role;                      // per vertex
  std::vector<uint8_t> box;                          // per vertex: BoxMask of its grid point
  std::vector<std::array<int32_t, 2>> curve_neighbours;  // kCurve vertices: along the curve
  // Distinct neighbours of each vertex (CSR), in increasing order.
  std::vector<int32_t> neighbour_start, neighbours;
  VertexTriangles triangles_around;
  int64_t feature_edges = 0;
};

// `dims`: of the grid the mesh was extracted on (its grid points index it).
SurfaceTopology AnalyseTopology(const InterfaceMesh& mesh, const std::array<int64_t, 3>& dims,
                                int threads = 1);

}  // namespace mmt

#endif  // MMT_CORE_REFINE_SURFACE_TOPOLOGY_H_
