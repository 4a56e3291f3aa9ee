// Quadric-error simplification of the whole interface mesh: every interface stays shared by its
// two regions, junction curves are simplified along themselves, corners and the box stay.
#ifndef MMT_CORE_REFINE_SURFACE_SIMPLIFICATION_H_
#define MMT_CORE_REFINE_SURFACE_SIMPLIFICATION_H_

#include <cstdint>
#include <limits>
#include <vector>

#include "absl/status/statusor.h"
#include "core/execution_context.h"
#include "core/grid/label_volume.h"
#include "core/interface_mesh.h"

namespace mmt {

struct SimplifyOptions {
  // Kept fractions of the triangles, one output mesh per fraction (levels of detail), each
  // taken on the way down from the same run. Empty: one level, limited by max_error_mm only.
  std::vector<double> fractions;
  // Triangle counts to reach, one more level each (after the fractions' levels, in this
  // order); a count above the mesh's gives the mesh as it is.
  std::vector<int64_t> target_triangles = {};
  // Stop when the cheapest collapse would move the surface further than this (RMS distance
  // to the planes of the triangles it replaces, mm).
  double max_error_mm = std::numeric_limits<double>::infinity();
  // Refuse collapses after which a vertex of the input mesh would lie further than this from
  // the simplified surface, or a vertex of the simplified mesh further from the input surface
  // (mm; distances to nearby triangles, upper bounds of the true ones). Negative: half the
  // smallest voxel spacing. Infinity: no bound.
  double max_distance_mm = -1.0;
  // Refuse collapses that leave a triangle with a smaller angle than this, unless the triangle
  // was already worse.
  double min_angle_deg = 5.0;
};

struct SimplifyLevel {
  // Asked for (1 when only max_error_mm limits); for a target_triangles level, the target
  // over the input's triangles.
  double fraction = 1.0;
  int64_t target_triangles = 0;  // asked for, or 0 for a fraction level
  InterfaceMesh mesh;     // compact; vertices and triangles in their original relative order
  double max_error_mm = 0.0;  // largest error of the collapses made so far
};

// Garland-Heckbert edge collapses, cheapest first (area-weighted plane quadrics, plus quadrics
// that hold junction curves), in passes: each pass evaluates every edge, sorts, and collapses
// the cheapest half (each vertex at most once per pass), so a collapse refused once is tried
// again later. Placement is optimal within each vertex's freedom:
//   a patch vertex (see SurfaceTopology) may collapse into any neighbour; a junction-curve
//   vertex only into its curve neighbours; corners never; a box vertex only into a vertex on
//   the same box planes. When both ends have the same freedom the merged vertex takes the
//   best place within it (free, in a box plane, or on the segment along a curve or box edge),
//   else the more constrained end's place.
// A collapse is refused when it breaks the link condition (of vertices and of edges), merges
// two junction-curve edges or changes what kind of edge one is, flips a triangle, makes a
// sliver, makes any triangle intersect another, or leaves an input vertex further than
// max_distance_mm from the surface. Deterministic for any `threads` (which evaluate the candidates). Cancellable; reports
// progress as phase "simplify". `geometry`: the grid the mesh was made on.
absl::StatusOr<std::vector<SimplifyLevel>> SimplifyInterfaceMesh(const InterfaceMesh& mesh,
                                                                 const VolumeGeometry& geometry,
                                                                 const SimplifyOptions& options,
                                                                 const ExecutionContext& context,
                                                                 int threads = 1);

}  // namespace mmt

#endif  // MMT_CORE_REFINE_SURFACE_SIMPLIFICATION_H_
