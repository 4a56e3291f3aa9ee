// Whether two triangles of one mesh meet anywhere but in the vertices they share.
#ifndef MMT_CORE_REFINE_TRIANGLE_INTERSECTION_H_
#define MMT_CORE_REFINE_TRIANGLE_INTERSECTION_H_

#include <array>

#include "core/interface_mesh.h"

namespace mmt {

// A triangle with its plane, prepared once for many tests.
struct PlanarTriangle {
  std::array<Vec3, 3> p;
  Vec3 normal;      // unit, counter-clockwise; meaningless when degenerate
  bool degenerate;  // its height within the tolerance: no plane to speak of
};
PlanarTriangle MakePlanarTriangle(const std::array<Vec3, 3>& p, double tolerance);

// The corners of triangles a and b (vertex ids) with their common vertices first, in the same
// order on both: a[ia[k]] == b[ib[k]] for k < shared (in order of a's corners); the others
// follow, each triangle's in corner order. The orders TrianglesIntersect takes.
struct CommonCornersFirst {
  int ia[3], ib[3];
  int shared = 0;
};
inline CommonCornersFirst OrderCommonCornersFirst(const Triangle& a, const Triangle& b) {
  CommonCornersFirst o;
  bool used_a[3] = {false, false, false}, used_b[3] = {false, false, false};
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) {
      if (a[i] == b[j]) {
        o.ia[o.shared] = i;
        o.ib[o.shared] = j;
        used_a[i] = used_b[j] = true;
        ++o.shared;
      }
    }
  }
  int na = o.shared, nb = o.shared;
  for (int i = 0; i < 3; ++i) {
    if (!used_a[i]) o.ia[na++] = i;
    if (!used_b[i]) o.ib[nb++] = i;
  }
  return o;
}

// True when triangles a and b intersect other than in their common vertices and the edge
// between them. `shared` vertices are common: a.p[ia[k]] == b.p[ib[k]] for k < shared, and no
// others. Touching counts as intersecting, as in CGAL's does_self_intersect, and so do
// configurations within `tolerance` (a length, mm) of touching, and degenerate triangles: a
// caller that refuses a move on a false positive loses a little, one that accepted a move on
// a false negative would lose a valid mesh. Pick the tolerance far above the rounding of
// coordinate differences and far below any feature, e.g. 1e-10 of the mesh's extent.
bool TrianglesIntersect(const PlanarTriangle& a, const int ia[3], const PlanarTriangle& b,
                        const int ib[3], int shared, double tolerance);

// The same for vertices given in order: the first `shared` of a and b coincide.
bool TrianglesIntersect(const std::array<Vec3, 3>& a, const std::array<Vec3, 3>& b, int shared,
                        double tolerance);

}  // namespace mmt

#endif  // MMT_CORE_REFINE_TRIANGLE_INTERSECTION_H_
