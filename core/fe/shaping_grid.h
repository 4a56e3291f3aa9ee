// The surface shaping steps' local, exact checks (surface_shaping.cc's flips, wedge_opening.cc's
// vertex moves): the level's triangles on a grid, re-added as they change, and the reference
// surface's vertices on a second grid for the distance bound.
#ifndef MMT_CORE_FE_SHAPING_GRID_H_
#define MMT_CORE_FE_SHAPING_GRID_H_

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <initializer_list>
#include <vector>

#include "core/interface_mesh.h"
#include "core/refine/mesh_distance.h"
#include "core/refine/triangle_grid.h"
#include "core/refine/triangle_intersection.h"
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

// Per vertex, its triangles, in triangle order.
std::vector<std::vector<int32_t>> TrianglesAroundVertices(const InterfaceMesh& mesh);

// The triangles on edge ab, found among a's (`around_a`): their count, the first `capacity`
// of them in `out`.
int EdgeTriangles(const InterfaceMesh& mesh, const std::vector<int32_t>& around_a, int32_t b,
                  int32_t* out, int capacity);

// Invariant: every triangle of `mesh` is in the grid with its current box and version (the
// caller calls Update after changing one); older entries are skipped by their version. The
// mesh must outlive this, and keep its triangle count.
class ShapingGrid {
 public:
  // The points grid only with a reference of vertices and a finite bound >= 0 (mm).
  ShapingGrid(const InterfaceMesh& mesh, const InterfaceMesh* reference, double max_distance_mm);

  // Exact tests' tolerance: 1e-10 of the level's extent (mm).
  double tolerance() const { return tolerance_; }
  bool has_points() const { return use_points_; }
  const TriangleGrid& points() const { return points_; }  // reference vertex ids
  Box3 TriangleBox(int32_t t) const;
  // After triangle t's corners or their positions changed.
  void Update(int32_t t);

  // Whether a triangle with corners `at` meets a current triangle u of the mesh with !skip(u)
  // other than in the vertices they share (`ids`: its corners' vertex ids, or ids no vertex
  // has for corners that are not vertices; TrianglesIntersect's tolerance). A copy of a
  // triangle meets it. The grid is queried over the corners' box grown by `slack` (mm).
  template <typename Skip>
  bool Meets(const Triangle& ids, const std::array<Vec3, 3>& at, double slack, Skip skip) const {
    const Vec3* p = m_.positions.data();
    Box3 box = BoxOf({at[0], at[1], at[2]});
    if (slack > 0) box.Grow(slack);
    return !grid_.ForEachUntil(TriangleGrid::FloatBounds(box), [&](const TriangleGrid::Entry& e) {
      const int32_t t = e.id;
      if (e.version != version_[t] || skip(t)) return true;
      const Triangle& u = m_.triangles[t];
      const CommonCornersFirst o = OrderCommonCornersFirst(ids, u);
      if (o.shared == 3) return false;
      const std::array<Vec3, 3> qa = {at[o.ia[0]], at[o.ia[1]], at[o.ia[2]]};
      const std::array<Vec3, 3> qb = {p[u[o.ib[0]]], p[u[o.ib[1]]], p[u[o.ib[2]]]};
      return !TrianglesIntersect(qa, qb, o.shared, tolerance_);
    });
  }

  // Whether a vertex w of a current triangle, !skip(w), lies in tetrahedron q (within the
  // tolerance: on its faces counts).
  template <typename Skip>
  bool VertexInside(const Vec3 q[4], Skip skip) const {
    const Vec3* p = m_.positions.data();
    const Box3 query = TriangleGrid::FloatBounds(BoxOf({q[0], q[1], q[2], q[3]}));
    const Vec3 centre = Scale(Add(Add(q[0], q[1]), Add(q[2], q[3])), 0.25);
    static constexpr int kFace[4][3] = {{1, 2, 3}, {0, 3, 2}, {0, 1, 3}, {0, 2, 1}};
    return !grid_.ForEachUntil(query, [&](const TriangleGrid::Entry& e) {
      if (e.version != version_[e.id]) return true;
      for (int32_t w : m_.triangles[e.id]) {
        if (skip(w)) continue;
        bool inside = true;
        for (const auto& f : kFace) {
          // Same side of face f's plane as the centre, or within the tolerance of it.
          const Vec3 n = Cross(Sub(q[f[1]], q[f[0]]), Sub(q[f[2]], q[f[0]]));
          const double len = Norm(n);
          const double sv = Dot(n, Sub(p[w], q[f[0]])), sc = Dot(n, Sub(centre, q[f[0]]));
          if (sv * (sc >= 0 ? 1.0 : -1.0) < -tolerance_ * len) {
            inside = false;
            break;
          }
        }
        if (inside) return false;
      }
      return true;
    });
  }

  // The squared distance from v to the current triangles t with !skip(t), when below
  // `limit2`; else limit2.
  template <typename Skip>
  double RestDistance2(const Vec3& v, double limit2, Skip skip) const {
    const Vec3* p = m_.positions.data();
    Box3 query{v, v};
    query.Grow(std::sqrt(limit2));
    double best = limit2;
    grid_.ForEach(TriangleGrid::FloatBounds(query), [&](const TriangleGrid::Entry& e) {
      if (e.version != version_[e.id] || skip(e.id)) return;
      const Triangle& t = m_.triangles[e.id];
      best = std::min(best, PointTriangleDistance2(v, p[t[0]], p[t[1]], p[t[2]]));
    });
    return best;
  }

 private:
  const InterfaceMesh& m_;
  TriangleGrid grid_, points_;
  std::vector<uint32_t> version_;  // per triangle, its changes
  double tolerance_ = 0.0;
  bool use_points_ = false;
};

}  // namespace mmt

#endif  // MMT_CORE_FE_SHAPING_GRID_H_
