// Sliver removal inside one region's tetrahedralization: 2-3 flips across interior faces, 3-2
// flips and edge removal around interior edges and interior point insertion, each taken only
// when it raises the smallest dihedral angle of the tetrahedra it replaces. No surface point is
// added or moved, and the region's boundary faces are never touched: the mesh fills the same
// surface exactly.
#ifndef MMT_CORE_FE_SLIVER_FLIPS_H_
#define MMT_CORE_FE_SLIVER_FLIPS_H_

#include <cstdint>
#include <vector>

#include "core/volume_mesh.h"

namespace mmt {

struct FlipCounts {
  int64_t two_three = 0, three_two = 0, inserted = 0, smoothed = 0, edge_removals = 0;
};

// `tets`: positively oriented tetrahedra over `points` (det(v1-v0, v2-v0, v3-v0) > 0) filling
// one region, every face on one tetrahedron a boundary face. Visits, in index order, the
// tetrahedra whose smallest dihedral angle is below `target_deg` and flips their faces and edges
// while that helps, over at most `passes` sweeps; deterministic. Orientation by exact
// predicates (TetGen's, initialized by the caller). New tetrahedra are appended; the result
// keeps the survivors in their order.
// Below `insert_below_deg`, an interior edge of the tetrahedron whose ring is 4 to 7
// tetrahedra may be removed (the ring replaced by the edge's ends joined to a fan
// triangulation of its link polygon, every new tetrahedron positive, the same volume), and a
// point may also be added strictly inside the region: in a cavity
// around the bad tetrahedron (it and its neighbours across interior faces, or the ring around
// one of its interior edges), joined to the cavity's boundary faces (appended to `points`;
// every new tetrahedron positive, so the point lies inside the cavity).
// Below 15 degrees, when no flip or insertion helps, a point of index >=
// `fixed_points` (not a surface point) of the tetrahedron may move to raise the smallest angle
// of the tetrahedra on it (every one staying positive).
// Then, over at most 3 more sweeps, each tetrahedron below 5 degrees may get a new point in a
// cavity grown around it until the point sees every one of its boundary faces (at most 48
// tetrahedra; never across a boundary face, and no surface point inside it), taken when that
// raises the cavity's smallest angle and leaves fewer tetrahedra below 5 degrees there; a
// point whose cavity meets a boundary face it does not see is moved to that face's inner side
// (by its distance to the face's plane and a tenth of the face's mean edge), at most 6 times.
// The predicates' static filter (exactinit), when on, must hold for the box of points
// [0, fixed_points) (as TetGen sets it for its input, the region's surface points): every
// point a move or an insertion tries is first checked to lie in that box.
FlipCounts ImproveByFlips(std::vector<Vec3>* points, std::vector<Tetrahedron>* tets,
                          int32_t fixed_points, double target_deg, int passes,
                          double insert_below_deg);

// The smallest dihedral angle of tetrahedron abcd, degrees (0 for a flat one).
double MinDihedralDeg(const Vec3& a, const Vec3& b, const Vec3& c, const Vec3& d);

}  // namespace mmt

#endif  // MMT_CORE_FE_SLIVER_FLIPS_H_
