#ifndef MMT_CORE_REFINE_FAN_EMBEDDING_H_
#define MMT_CORE_REFINE_FAN_EMBEDDING_H_

#include <cmath>
#include <cstdint>

#include "core/vec3.h"

namespace mmt {

// Whether the k triangles (p, positions[from[i]], positions[to[i]]) around a vertex at p form
// a disc that projects one-to-one onto a plane: their link is one cycle (each vertex once as
// a start and once as an end), every triangle turns counter-clockwise about p by less than
// half a turn (with a margin) and together they wind around p once. Then no two of them meet
// but in the edges they share: two points of different triangles with one projection would
// need overlapping projected sectors. A sufficient test for "no two triangles of the fan
// intersect"; false sends a caller to the pairwise one.
// The link of the fan is one cycle: each vertex once as a start and once as an end (topology
// only: a caller that tests the same fan at many positions can test this once).
inline bool FanLinkIsCycle(const int32_t* from, const int32_t* to, int k) {
  for (int i = 0; i < k; ++i) {
    int ends = 0;
    for (int j = 0; j < k; ++j) ends += to[j] == from[i];
    if (ends != 1) return false;
  }
  return true;
}

// An orthonormal basis (e1, e2) of the plane normal to the unit vector n.
inline void PlaneBasis(const Vec3& n, Vec3* e1, Vec3* e2) {
  *e1 = Cross(n, std::abs(n[0]) < 0.6 ? Vec3{1, 0, 0} : Vec3{0, 1, 0});
  *e1 = Scale(*e1, 1.0 / Norm(*e1));
  *e2 = Cross(n, *e1);
}

// The geometric half of FanEmbedded in a given plane (e1, e2 orthonormal): every triangle
// turns counter-clockwise about p, projected, by less than half a turn, and they wind once.
template <typename Positions>
bool FanWindsOnceInPlane(const Vec3& p, const int32_t* from, const int32_t* to, int k,
                         const Positions& positions, const Vec3& e1, const Vec3& e2) {
  constexpr double kMargin = 1e-6;  // sine of the smallest projected angle accepted
  int crossings = 0;
  for (int i = 0; i < k; ++i) {
    const Vec3 da = Sub(positions[from[i]], p), db = Sub(positions[to[i]], p);
    const double ax = Dot(da, e1), ay = Dot(da, e2), bx = Dot(db, e1), by = Dot(db, e2);
    const double cross = ax * by - ay * bx;
    // cross > kMargin |a| |b|, squared (no square roots).
    if (!(cross > 0 &&
          cross * cross > kMargin * kMargin * (ax * ax + ay * ay) * (bx * bx + by * by)))
      return false;
    crossings += ay < 0 && by >= 0;
  }
  return crossings == 1;
}

// The geometric half of FanEmbedded, for a fan whose link is one cycle, in the plane normal
// to the fan's area vector.
template <typename Positions>
bool FanWindsOnce(const Vec3& p, const int32_t* from, const int32_t* to, int k,
                  const Positions& positions) {
  Vec3 n{0, 0, 0};
  for (int i = 0; i < k; ++i) {
    n = Add(n, Cross(Sub(positions[from[i]], p), Sub(positions[to[i]], p)));
  }
  const double len = Norm(n);
  if (!(len > 0)) return false;
  Vec3 e1, e2;
  PlaneBasis(Scale(n, 1.0 / len), &e1, &e2);
  return FanWindsOnceInPlane(p, from, to, k, positions, e1, e2);
}

template <typename Positions>
bool FanEmbedded(const Vec3& p, const int32_t* from, const int32_t* to, int k,
                 const Positions& positions) {
  return FanLinkIsCycle(from, to, k) && FanWindsOnce(p, from, to, k, positions);
}

}  // namespace mmt

#endif  // MMT_CORE_REFINE_FAN_EMBEDDING_H_
