#include "core/fe/surface_shaping.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <deque>
#include <limits>
#include <numbers>
#include <utility>
#include <vector>

#include "core/fe/shaping_grid.h"
#include "core/refine/mesh_distance.h"
#include "core/refine/triangle_grid.h"
#include "core/refine/triangle_intersection.h"
#include "core/thread_pool.h"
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
    auto commit = [&](const Candidate& f) {
      if (f.refused == Candidate::kIntersection) ++counts_.refused_intersection;
      if (f.refused == Candidate::kDistance) ++counts_.refused_distance;
      if (!f.flip) return false;
      Apply(f);
      queue.push_back({std::min(f.a, f.c), std::max(f.a, f.c)});
      queue.push_back({std::min(f.b, f.c), std::max(f.b, f.c)});
      queue.push_back({std::min(f.a, f.d), std::max(f.a, f.d)});
      queue.push_back({std::min(f.b, f.d), std::max(f.b, f.d)});
      return true;
    };
    const int threads = std::max(1, o_.threads);
    if (threads == 1) {
      Candidate f;
      while (!queue.empty() && counts_.flips < cap) {
        const auto [a, b] = queue.front();
        queue.pop_front();
        Evaluate(a, b, &f);
        commit(f);
      }
      return counts_;
    }
    // The queue's next edges evaluated at once (read only), then taken in queue order as the
    // loop above takes them: an evaluation is used when no flip taken before it in the batch
    // changed a triangle in its read box (it then reads what it would read now), else it is
    // made again. So the flips and their order are the one-thread loop's.
    WorkerTeam team(threads);
    std::vector<std::array<int32_t, 2>> batch;
    std::vector<Candidate> evaluated;
    std::vector<Box3> changed;
    while (!queue.empty() && counts_.flips < cap) {
      const size_t n = std::min(queue.size(), kBatch);
      batch.assign(queue.begin(), queue.begin() + static_cast<std::ptrdiff_t>(n));
      evaluated.resize(n);
      team.Run(static_cast<int64_t>(n), [&](int, int64_t i) {
        Evaluate(batch[i][0], batch[i][1], &evaluated[i]);
      });
      changed.clear();
      for (size_t i = 0; i < n && counts_.flips < cap; ++i) {
        queue.pop_front();
        Candidate& f = evaluated[i];
        for (const Box3& box : changed) {
          if (box.Overlaps(f.read)) {
            Evaluate(batch[i][0], batch[i][1], &f);
            break;
          }
        }
        if (commit(f)) changed.push_back(f.changed);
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
                    const Triangle& new0, const Triangle& new1, Box3* read) const {
    if (!grid_.has_points()) return true;
    const Vec3* p = m_.positions.data();
    constexpr double kReach = 2.0;
    Box3 query = BoxOf({p[old0[0]], p[old0[1]], p[old0[2]], p[old1[0]], p[old1[1]], p[old1[2]]});
    query.Grow(kReach * o_.max_distance_mm);
    query = TriangleGrid::FloatBounds(query);
    // The reference's points and every position are fixed: of the mutable mesh, this reads only
    // the candidate's own triangles (in the four corners' box) and what RestDistance2 reads.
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
      // Kept when another triangle is within max(d2, before) (< after): only those are looked
      // for (a limit just above it; RestDistance2 returns its limit when none is nearer).
      const double keep = std::max(d2, before);
      const double limit = std::nextafter(keep, std::numeric_limits<double>::infinity());
      Box3 rest{v, v};
      rest.Grow(std::sqrt(limit));
      read->Include(rest);
      return grid_.RestDistance2(v, limit, [&](int32_t t) { return t == t1 || t == t2; }) <= keep;
    });
  }

  // Edges evaluated at once by the batched loop.
  static constexpr size_t kBatch = 128;

  // A flip of edge ab as evaluated on the current mesh: whether it is taken, and the box
  // holding everything of the mesh that can change that the evaluation read (triangles it
  // looked at or queried the triangle grid for; positions and the reference never change), as
  // float bounds (the grid's reports) grown by the tolerance.
  struct Candidate {
    static constexpr int kIntersection = 1, kDistance = 2;
    bool flip = false;
    int refused = 0;
    int32_t a = -1, b = -1, c = -1, d = -1, t1 = -1, t2 = -1;
    Triangle n1{}, n2{};
    Box3 read{}, changed{};  // changed: the four corners' box (as float bounds), when taken
  };

  Box3 Rounded(Box3 box) const {
    box = TriangleGrid::FloatBounds(box);
    box.Grow(16 * grid_.tolerance());
    return box;
  }

  // Reads the mesh and grids only, so evaluations run at once while nothing changes.
  void Evaluate(int32_t a, int32_t b, Candidate* f) const {
    *f = Candidate();
    const Vec3* p = m_.positions.data();
    Box3 read = BoxOf({p[a], p[b]});
    EvaluateIn(a, b, f, &read);
    f->read = Rounded(read);
  }

  void EvaluateIn(int32_t a, int32_t b, Candidate* f, Box3* read) const {
    int32_t on[3];
    if (EdgeTriangles(a, b, on) != 2) return;
    int32_t t1 = on[0], t2 = on[1];
    if (m_.labels[t1] != m_.labels[t2]) return;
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
      if (r1[1] != b) return;
    }
    const Triangle r2 = rotated(t2, b);
    if (r2[1] != a) return;  // not consistently oriented: never in a valid mesh
    const int32_t c = r1[2], d = r2[2];
    const Vec3* p = m_.positions.data();
    const Vec3 &pa = p[a], &pb = p[b], &pc = p[c], &pd = p[d];
    const Box3 quad = BoxOf({pa, pb, pc, pd});
    read->Include(quad);
    if (c == d) return;
    int32_t on_cd[3];
    if (EdgeTriangles(c, d, on_cd) != 0) return;
    // Quad a, d, b, c counter-clockwise; the new triangles (a, d, c) and (d, b, c).
    const Vec3 n[4] = {Cross(Sub(pb, pa), Sub(pc, pa)), Cross(Sub(pa, pb), Sub(pd, pb)),
                       Cross(Sub(pd, pa), Sub(pc, pa)), Cross(Sub(pb, pd), Sub(pc, pd))};
    double len[4];
    for (int k = 0; k < 4; ++k) {
      len[k] = Norm(n[k]);
      if (!(len[k] > 0)) return;
    }
    for (int i = 0; i < 4; ++i) {
      for (int j = i + 1; j < 4; ++j) {
        if (Dot(n[i], n[j]) < cos_bound_ * len[i] * len[j]) return;
      }
    }
    const double before = std::max(MaxAngleCosine(pa, pb, pc), MaxAngleCosine(pb, pa, pd));
    const double after = std::max(MaxAngleCosine(pa, pd, pc), MaxAngleCosine(pd, pb, pc));
    // Strictly better, by more than rounding.
    if (!(after < before - 1e-9)) return;
    const Triangle n1 = {a, d, c}, n2 = {d, b, c};
    if (Intersects(n1, t1, t2) || Intersects(n2, t1, t2) || VertexInside(a, b, c, d)) {
      f->refused = Candidate::kIntersection;
      return;
    }
    if (!DistanceKept(t1, t2, r1, r2, n1, n2, read)) {
      f->refused = Candidate::kDistance;
      return;
    }
    *f = {true, 0, a, b, c, d, t1, t2, n1, n2, {}, Rounded(quad)};
  }

  // t1 (a, b, c) -> (a, d, c): b loses it, d gains it; t2 (b, a, d) -> (d, b, c): a loses it,
  // c gains it.
  void Apply(const Candidate& f) {
    m_.triangles[f.t1] = f.n1;
    m_.triangles[f.t2] = f.n2;
    auto drop = [&](int32_t v, int32_t t) {
      std::vector<int32_t>& l = around_[v];
      l.erase(std::find(l.begin(), l.end(), t));
    };
    drop(f.b, f.t1);
    around_[f.d].push_back(f.t1);
    drop(f.a, f.t2);
    around_[f.c].push_back(f.t2);
    for (int32_t t : {f.t1, f.t2}) grid_.Update(t);
    ++counts_.flips;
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
