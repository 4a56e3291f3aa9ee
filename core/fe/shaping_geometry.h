// Small geometry shared by the FE surface shaping steps (surface_shaping.cc, wedge_opening.cc).
#ifndef MMT_CORE_FE_SHAPING_GEOMETRY_H_
#define MMT_CORE_FE_SHAPING_GEOMETRY_H_

#include <algorithm>
#include <initializer_list>

#include "core/refine/triangle_grid.h"
#include "core/vec3.h"

namespace mmt {

// The smallest angle of triangle abc as its cosine (larger: smaller angle); 1 when degenerate.
inline double MaxAngleCosine(const Vec3& a, const Vec3& b, const Vec3& c) {
  const Vec3 e[3] = {Sub(b, a), Sub(c, b), Sub(a, c)};
  const double l[3] = {Norm(e[0]), Norm(e[1]), Norm(e[2])};
  if (!(l[0] > 0 && l[1] > 0 && l[2] > 0)) return 1.0;
  double worst = -1.0;
  for (int k = 0; k < 3; ++k) {
    // The angle between edge k and edge k+2 reversed, at the vertex they share.
    const int j = (k + 2) % 3;
    worst = std::max(worst, -Dot(e[k], e[j]) / (l[k] * l[j]));
  }
  return worst;
}

// The smallest box holding `points` (at least one).
inline Box3 BoxOf(std::initializer_list<Vec3> points) {
  Box3 b{*points.begin(), *points.begin()};
  for (const Vec3& p : points) {
    for (int k = 0; k < 3; ++k) {
      b.lo[k] = std::min(b.lo[k], p[k]);
      b.hi[k] = std::max(b.hi[k], p[k]);
    }
  }
  return b;
}

}  // namespace mmt

#endif  // MMT_CORE_FE_SHAPING_GEOMETRY_H_
