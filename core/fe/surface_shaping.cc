#include "core/fe/surface_shaping.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <deque>
#include <numbers>
#include <vector>

#include "core/fe/shaping_grid.h"
#include "core/refine/mesh_distance.h"
#include "core/refine/triangle_grid.h"
#include "core/refine/triangle_intersection.h"
#include "core/vec3.h"

namespace mmt {
namespace {

class Shaper {
 public:
  Shaper(InterfaceMesh* mesh, const InterfaceMesh* reference, const SurfaceShapingOptions& o)
      : m_(*mesh), ref_(reference), o_(o), grid_(*mesh, reference, o.max_distance_mm) {
    cos_bound_ = std::cos(o.max_normal_angle_deg * std::numbers::pi / 180.0);
    around_ = TrianglesAroundVertices(m_);
  }

  ShapingCounts Run() {
    std::deque<std::array<int32_t, 2>> queue;
    for (const Triangle& t : m_.triangles) {
      for (int k = 0; k < 3; ++k) {
        if (t[k] < t[(k + 1) % 3]) queue.push_back({t[k], t[(k + 1) % 3]});
      }
    }
    // Each flip raises the sorted vector of all angles lexicographically, so this ends; the
    // cap only guards against rounding.
    const int64_t cap = 8 * static_cast<int64_t>(m_.triangles.size()) + 16;
    while (!queue.empty() && counts_.flips < cap) {
      const auto [a, b] = queue.front();
      queue.pop_front();
      int32_t c = -1, d = -1;
      if (TryFlip(a, b, &c, &d)) {
        queue.push_back({std::min(a, c), std::max(a, c)});
        queue.push_back({std::min(b, c), std::max(b, c)});
        queue.push_back({std::min(a, d), std::max(a, d)});
        queue.push_back({std::min(b, d), std::max(b, d)});
      }
    }
    return counts_;
  }

 private:
  // The triangles on edge ab: their count, the first three in `out`.
  int EdgeTriangles(int32_t a, int32_t b, int32_t out[3]) const {
    return mmt::EdgeTriangles(m_, around_[a], b, out, 3);
  }

  bool Intersects(const Triangle& fresh, int32_t skip0, int32_t skip1) const {
    const Vec3* p = m_.positions.data();
    return grid_.Meets(fresh, {p[fresh[0]], p[fresh[1]], p[fresh[2]]}, 0.0,
                       [&](int32_t t) { return t == skip0 || t == skip1; });
  }

  // Whether a vertex of a triangle other than the four corners lies in tetrahedron abcd
  // (within the tolerance: then refused).
  bool VertexInside(int32_t a, int32_t b, int32_t c, int32_t d) const {
    const Vec3* p = m_.positions.data();
    const Vec3 q[4] = {p[a], p[b], p[c], p[d]};
    return grid_.VertexInside(q, [&](int32_t v) { return v == a || v == b || v == c || v == d; });
  }

  // Whether no reference vertex near the quad gets further from the surface than the bound
  // and than it was: a vertex within the bound stays so, one further (the simplifier's bound
  // is on nearby triangles, so a few are) gets no further. Exact distances to the triangles
  // (the rest of the surface only looked at when the new pair alone does not settle it).
  bool DistanceKept(int32_t t1, int32_t t2, const Triangle& old0, const Triangle& old1,
                    const Triangle& new0, const Triangle& new1) const {
    if (!grid_.has_points()) return true;
    const Vec3* p = m_.positions.data();
    constexpr double kReach = 2.0;
    Box3 query = BoxOf({p[old0[0]], p[old0[1]], p[old0[2]], p[old1[0]], p[old1[1]], p[old1[2]]});
    query.Grow(kReach * o_.max_distance_mm);
    query = TriangleGrid::FloatBounds(query);
    const double d2 = o_.max_distance_mm * o_.max_distance_mm;
    auto dist2 = [&](const Vec3& v, const Triangle& t) {
      return PointTriangleDistance2(v, p[t[0]], p[t[1]], p[t[2]]);
    };
    // Vertices within kReach bounds of the old pair's box: every one within kReach bounds of
    // the surface whose nearest point is on the old pair (the simplifier leaves a few beyond
    // one bound, none measured beyond 1.1).
    return grid_.points().ForEachUntil(query, [&](const TriangleGrid::Entry& e) {
      const Vec3& v = ref_->positions[e.id];
      const double after = std::min(dist2(v, new0), dist2(v, new1));
      if (after <= d2) return true;
      const double before = std::min(dist2(v, old0), dist2(v, old1));
      if (after <= before) return true;
      return grid_.RestDistance2(v, after, [&](int32_t t) { return t == t1 || t == t2; }) <=
             std::max(d2, before);
    });
  }

  bool TryFlip(int32_t a, int32_t b, int32_t* c_out, int32_t* d_out) {
    int32_t on[3];
    if (EdgeTriangles(a, b, on) != 2) return false;
    int32_t t1 = on[0], t2 = on[1];
    if (m_.labels[t1] != m_.labels[t2]) return false;
    // Rotate t1 to (a, b, c): a -> b directed in it; else swap a and b.
    auto rotated = [&](int32_t t, int32_t from) {
      Triangle r = m_.triangles[t];
      while (r[0] != from) std::rotate(r.begin(), r.begin() + 1, r.end());
      return r;
    };
    Triangle r1 = rotated(t1, a);
    if (r1[1] != b) {
      std::swap(a, b);
      r1 = rotated(t1, a);
      if (r1[1] != b) return false;
    }
    const Triangle r2 = rotated(t2, b);
    if (r2[1] != a) return false;  // not consistently oriented: never in a valid mesh
    const int32_t c = r1[2], d = r2[2];
    if (c == d) return false;
    int32_t on_cd[3];
    if (EdgeTriangles(c, d, on_cd) != 0) return false;
    const Vec3* p = m_.positions.data();
    const Vec3 &pa = p[a], &pb = p[b], &pc = p[c], &pd = p[d];
    // Quad a, d, b, c counter-clockwise; the new triangles (a, d, c) and (d, b, c).
    const Vec3 n[4] = {Cross(Sub(pb, pa), Sub(pc, pa)), Cross(Sub(pa, pb), Sub(pd, pb)),
                       Cross(Sub(pd, pa), Sub(pc, pa)), Cross(Sub(pb, pd), Sub(pc, pd))};
    double len[4];
    for (int k = 0; k < 4; ++k) {
      len[k] = Norm(n[k]);
      if (!(len[k] > 0)) return false;
    }
    for (int i = 0; i < 4; ++i) {
      for (int j = i + 1; j < 4; ++j) {
        if (Dot(n[i], n[j]) < cos_bound_ * len[i] * len[j]) return false;
      }
    }
    const double before = std::max(MaxAngleCosine(pa, pb, pc), MaxAngleCosine(pb, pa, pd));
    const double after = std::max(MaxAngleCosine(pa, pd, pc), MaxAngleCosine(pd, pb, pc));
    // Strictly better, by more than rounding.
    if (!(after < before - 1e-9)) return false;
    const Triangle n1 = {a, d, c}, n2 = {d, b, c};
    if (Intersects(n1, t1, t2) || Intersects(n2, t1, t2) || VertexInside(a, b, c, d)) {
      ++counts_.refused_intersection;
      return false;
    }
    if (!DistanceKept(t1, t2, r1, r2, n1, n2)) {
      ++counts_.refused_distance;
      return false;
    }
    // Apply: t1 (a, b, c) -> (a, d, c): b loses it, d gains it; t2 (b, a, d) -> (d, b, c): a
    // loses it, c gains it.
    m_.triangles[t1] = n1;
    m_.triangles[t2] = n2;
    auto drop = [&](int32_t v, int32_t t) {
      std::vector<int32_t>& l = around_[v];
      l.erase(std::find(l.begin(), l.end(), t));
    };
    drop(b, t1);
    around_[d].push_back(t1);
    drop(a, t2);
    around_[c].push_back(t2);
    for (int32_t t : {t1, t2}) grid_.Update(t);
    ++counts_.flips;
    *c_out = c;
    *d_out = d;
    return true;
  }

  InterfaceMesh& m_;
  const InterfaceMesh* ref_;
  SurfaceShapingOptions o_;
  double cos_bound_ = 1.0;
  std::vector<std::vector<int32_t>> around_;  // per vertex, its triangles
  ShapingGrid grid_;
  ShapingCounts counts_;
};

}  // namespace

ShapingCounts ShapeSurfaceForFe(InterfaceMesh* mesh, const InterfaceMesh* reference,
                                const SurfaceShapingOptions& options) {
  if (mesh->num_triangles() == 0) return {};
  return Shaper(mesh, reference, options).Run();
}

}  // namespace mmt
