#include "core/fe/wedge_opening.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <numbers>
#include <tuple>
#include <utility>
#include <vector>

#include "core/fe/shaping_grid.h"
#include "core/grid/label_volume.h"
#include "core/refine/mesh_distance.h"
#include "core/refine/triangle_grid.h"
#include "core/refine/triangle_intersection.h"
#include "core/vec3.h"

namespace mmt {
namespace {

constexpr double kDeg = std::numbers::pi / 180.0;

// A sector in radians.
struct Sector {
  int32_t region, from, to;
  double angle;
};

bool Meshed(int32_t label, const std::vector<int32_t>& exclude) {
  return label != kOutsideLabel &&
         std::find(exclude.begin(), exclude.end(), label) == exclude.end();
}

// The sectors around edge a -> b of the triangles `on` (every triangle on the edge), counter-
// clockwise about a -> b: about the axis e, a triangle's apex direction u (perpendicular to e)
// has the angle atan2(u.(e x x), u.x) from the first triangle's x; the normal of a triangle
// with the directed edge a -> b is |b - a| e x u, towards growing angles, so labels[1] is on
// that side; with b -> a, labels[0]. False when a triangle is degenerate about the axis or
// two neighbours disagree on the region between them.
bool EdgeSectors(const InterfaceMesh& m, int32_t a, int32_t b, const int32_t* on, int n,
                 std::vector<Sector>* out) {
  out->clear();
  if (n < 2) return false;
  const Vec3* p = m.positions.data();
  const Vec3 axis = Sub(p[b], p[a]);
  const double len = Norm(axis);
  if (!(len > 0)) return false;
  const Vec3 e = Scale(axis, 1.0 / len);
  struct Around {
    double theta;
    int32_t t;
    int32_t up, down;  // the region on the growing-angle side, the other
  };
  std::array<Around, 16> around;
  if (n > static_cast<int>(around.size())) return false;
  Vec3 x{}, y{};
  for (int i = 0; i < n; ++i) {
    const Triangle& tri = m.triangles[on[i]];
    int k = 0;
    while (tri[k] != a) ++k;
    const bool forward = tri[(k + 1) % 3] == b;
    const int32_t c = forward ? tri[(k + 2) % 3] : tri[(k + 1) % 3];
    const Vec3 d = Sub(p[c], p[a]);
    const Vec3 u = Sub(d, Scale(e, Dot(d, e)));
    if (!(Norm(u) > 0)) return false;
    if (i == 0) {
      x = Unit(u);
      y = Cross(e, x);
    }
    double theta = std::atan2(Dot(u, y), Dot(u, x));
    if (theta < 0) theta += 2 * std::numbers::pi;
    if (i == 0) theta = 0;
    const LabelPair& l = m.labels[on[i]];
    around[i] = {theta, on[i], forward ? l[1] : l[0], forward ? l[0] : l[1]};
  }
  std::sort(around.begin(), around.begin() + n, [](const Around& u, const Around& v) {
    return std::tie(u.theta, u.t) < std::tie(v.theta, v.t);
  });
  for (int i = 0; i < n; ++i) {
    const Around& s = around[i];
    const Around& t = around[(i + 1) % n];
    if (s.up != t.down) return false;
    double angle = t.theta - s.theta;
    if (i + 1 == n) angle += 2 * std::numbers::pi;
    out->push_back({s.up, s.t, t.t, angle});
  }
  return true;
}

std::vector<Wedge> Measure(const InterfaceMesh& m, const std::vector<std::vector<int32_t>>& around,
                           const std::vector<int32_t>& exclude, double below_deg) {
  std::vector<Wedge> out;
  std::vector<Sector> sectors;
  for (size_t t = 0; t < m.triangles.size(); ++t) {
    const Triangle& tri = m.triangles[t];
    for (int k = 0; k < 3; ++k) {
      const int32_t a = std::min(tri[k], tri[(k + 1) % 3]), b = std::max(tri[k], tri[(k + 1) % 3]);
      int32_t on[16] = {};
      const int n = EdgeTriangles(m, around[a], b, on, 16);
      if (n > 16 || *std::min_element(on, on + n) != static_cast<int32_t>(t)) continue;
      if (!EdgeSectors(m, a, b, on, n, &sectors)) continue;
      for (const Sector& s : sectors) {
        if (!Meshed(s.region, exclude)) continue;
        const double deg = s.angle / kDeg;
        if (deg < below_deg) out.push_back({a, b, s.region, s.from, s.to, deg});
      }
    }
  }
  return out;
}

// p turned by `angle` (radians, right-handed) about the line through o along unit e.
Vec3 Rotate(const Vec3& p, const Vec3& o, const Vec3& e, double angle) {
  const Vec3 v = Sub(p, o);
  const double c = std::cos(angle), s = std::sin(angle);
  const Vec3 r = Add(Add(Scale(v, c), Scale(Cross(e, v), s)), Scale(e, Dot(e, v) * (1 - c)));
  return Add(o, r);
}

class Opener {
 public:
  Opener(InterfaceMesh* mesh, const InterfaceMesh* reference, const WedgeOpeningOptions& o)
      : m_(*mesh), ref_(reference), o_(o), grid_(*mesh, reference, o.max_distance_mm) {
    bound_ = o.min_wedge_deg * kDeg;
    bounded_ = o.max_distance_mm >= 0 && std::isfinite(o.max_distance_mm);
    around_ = TrianglesAroundVertices(m_);
    stamp_.assign(m_.triangles.size(), 0);
    origin_.assign(m_.positions.begin(), m_.positions.end());
    fixed_.assign(m_.num_vertices(), 0);
    double level_min_cos = -1.0;
    for (size_t t = 0; t < m_.triangles.size(); ++t) {
      const Triangle& tri = m_.triangles[t];
      if (m_.labels[t][1] == kOutsideLabel) {
        for (int32_t v : tri) fixed_[v] = 1;
      }
      level_min_cos = std::max(level_min_cos, MaxAngleCosine(m_.positions[tri[0]],
                                                             m_.positions[tri[1]],
                                                             m_.positions[tri[2]]));
    }
    floor_cos_ = std::min(std::cos(o.min_triangle_angle_deg * kDeg), level_min_cos);
  }

  WedgeCounts Run() {
    WedgeCounts counts;
    std::vector<Wedge> narrow = Measure(m_, around_, o_.exclude, o_.min_wedge_deg);
    Summarize(narrow, &counts.below_bound_before, &counts.min_before_deg);
    constexpr int kSweeps = 8;
    for (int sweep = 0; sweep < kSweeps && !narrow.empty(); ++sweep) {
      std::stable_sort(narrow.begin(), narrow.end(), [](const Wedge& u, const Wedge& v) {
        return u.angle_deg < v.angle_deg;
      });
      int64_t moved = 0;
      for (const Wedge& w : narrow) {
        if (TryOpen(w)) ++moved;
      }
      counts.moves += moved;
      if (moved == 0) break;
      narrow = Measure(m_, around_, o_.exclude, o_.min_wedge_deg);
    }
    Summarize(narrow, &counts.below_bound_after, &counts.min_after_deg);
    return counts;
  }

  // Vertices closer to a triangle of one of their meshed regions than o_.min_gap_fraction of
  // their triangles' mean edge (see ThinGap); each moved away from that region, at most
  // kGapSweeps sweeps.
  // The sweeps visit the vertices thin at the start and their neighbours (a move widens the
  // gap it measures; it may narrow a neighbour's), in vertex order.
  GapCounts RunGaps() {
    GapCounts counts;
    const std::vector<int32_t> thin = Thin();
    counts.thin_before = static_cast<int64_t>(thin.size());
    std::vector<int32_t> visit;
    for (int32_t v : thin) {
      for (int32_t t : around_[v]) {
        for (int32_t w : m_.triangles[t]) visit.push_back(w);
      }
    }
    std::sort(visit.begin(), visit.end());
    visit.erase(std::unique(visit.begin(), visit.end()), visit.end());
    constexpr int kGapSweeps = 4;
    for (int sweep = 0; sweep < kGapSweeps && !visit.empty(); ++sweep) {
      int64_t moved = 0;
      for (int32_t v : visit) {
        if (!fixed_[v] && TryWiden(v)) ++moved;
      }
      counts.moves += moved;
      if (moved == 0) break;
    }
    counts.thin_after = static_cast<int64_t>(Thin().size());
    return counts;
  }

  // The vertices in a thin place (ThinGap below 1), in order.
  std::vector<int32_t> Thin() const {
    std::vector<int32_t> out;
    for (int32_t v = 0; v < static_cast<int32_t>(m_.num_vertices()); ++v) {
      if (!around_[v].empty() && ThinGap(v) < 1.0) out.push_back(v);
    }
    return out;
  }

 private:
  // The mean length of the edges of v's triangles (mm).
  double StarEdge(int32_t v) const {
    const Vec3* p = m_.positions.data();
    double sum = 0;
    int n = 0;
    for (int32_t t : around_[v]) {
      const Triangle& tri = m_.triangles[t];
      for (int k = 0; k < 3; ++k) {
        sum += Norm(Sub(p[tri[(k + 1) % 3]], p[tri[k]]));
        ++n;
      }
    }
    return n > 0 ? sum / n : 0.0;
  }

  // The smallest, over the meshed regions R of v's triangles, of v's distance to the nearest
  // triangle of R not on v, over o_.min_gap_fraction times `edge` (v's star's mean edge, kept
  // fixed while v moves), capped at 1: below 1, R is thinner at v than its triangles.
  double ThinGap(int32_t v, double edge = -1) const {
    if (edge < 0) edge = StarEdge(v);
    const double want = o_.min_gap_fraction * edge;
    if (!(want > 0)) return 1.0;
    double worst = 1.0;
    std::array<int32_t, 8> regions{};
    int nr = 0;
    for (int32_t t : around_[v]) {
      for (int32_t r : m_.labels[t]) {
        if (!Meshed(r, o_.exclude) || nr == 8) continue;
        if (std::find(regions.begin(), regions.begin() + nr, r) == regions.begin() + nr) {
          regions[nr++] = r;
        }
      }
    }
    for (int i = 0; i < nr; ++i) {
      const int32_t r = regions[i];
      const double d2 = grid_.RestDistance2(m_.positions[v], want * want, [&](int32_t t) {
        const Triangle& tri = m_.triangles[t];
        return tri[0] == v || tri[1] == v || tri[2] == v ||
               (m_.labels[t][0] != r && m_.labels[t][1] != r);
      });
      worst = std::min(worst, std::sqrt(d2) / want);
    }
    return worst;
  }

  // Moves v away from its thinnest region (along the mean normal of v's triangles of that
  // region, pointing out of it) by the missing gap, half or a quarter of it, when that widens
  // v's thinnest gap (ThinGap), does not make the sorted sectors of v's edges (capped at the
  // bound) lexicographically smaller, and passes every check of TryOpen. Whether v moved.
  bool TryWiden(int32_t v) {
    const double edge = StarEdge(v);
    const double gap = ThinGap(v, edge);
    if (gap >= 1.0) return false;
    // The thinnest region, the first of the smallest gap.
    const Vec3* p = m_.positions.data();
    int32_t region = -1;
    double thinnest = 2.0;
    for (int32_t t : around_[v]) {
      for (int32_t r : m_.labels[t]) {
        if (!Meshed(r, o_.exclude) || r == region) continue;
        const double want = o_.min_gap_fraction * edge;
        const double d2 = grid_.RestDistance2(p[v], want * want, [&](int32_t u) {
          const Triangle& tri = m_.triangles[u];
          return tri[0] == v || tri[1] == v || tri[2] == v ||
                 (m_.labels[u][0] != r && m_.labels[u][1] != r);
        });
        const double g = std::sqrt(d2) / want;
        if (g < thinnest) {
          thinnest = g;
          region = r;
        }
      }
    }
    if (region < 0) return false;
    // A triangle's normal points to labels[1]'s side: out of the region when it is labels[0].
    Vec3 out{0, 0, 0};
    for (int32_t t : around_[v]) {
      const Triangle& tri = m_.triangles[t];
      const LabelPair& l = m_.labels[t];
      if (l[0] != region && l[1] != region) continue;
      const Vec3 n = Cross(Sub(p[tri[1]], p[tri[0]]), Sub(p[tri[2]], p[tri[0]]));
      out = l[0] == region ? Add(out, n) : Sub(out, n);
    }
    const double len = Norm(out);
    if (!(len > 0)) return false;
    const Vec3 dir = Scale(out, 1.0 / len);
    const double missing = (1.0 - thinnest) * o_.min_gap_fraction * edge;
    std::vector<std::array<int32_t, 2>> edges;
    for (int32_t t : around_[v]) {
      const Triangle& tri = m_.triangles[t];
      for (int k = 0; k < 3; ++k) {
        edges.push_back({std::min(tri[k], tri[(k + 1) % 3]), std::max(tri[k], tri[(k + 1) % 3])});
      }
    }
    std::sort(edges.begin(), edges.end());
    edges.erase(std::unique(edges.begin(), edges.end()), edges.end());
    std::vector<double> before, after;
    if (!Objective(edges, &before)) return false;
    const Vec3 old = m_.positions[v];
    for (double f : {1.0, 0.5, 0.25}) {
      const Vec3 to = Add(old, Scale(dir, f * missing));
      if (bounded_ && Norm(Sub(to, origin_[v])) > o_.max_distance_mm) continue;
      ++stamp_now_;
      for (int32_t t : around_[v]) stamp_[t] = stamp_now_;
      m_.positions[v] = to;
      const bool ok = StarShapeKept(v, old) && Objective(edges, &after) &&
                      !Better(before, after) && ThinGap(v, edge) > gap + 1e-9 &&
                      !StarIntersects(v) && !SweepHoldsVertex(v, old) &&
                      !SweepFacesMeet(v, old) && DistanceKept(v, old);
      if (ok) {
        for (int32_t t : around_[v]) grid_.Update(t);
        return true;
      }
      m_.positions[v] = old;
    }
    return false;
  }

  static void Summarize(const std::vector<Wedge>& w, int64_t* n, double* min_deg) {
    *n = static_cast<int64_t>(w.size());
    for (const Wedge& x : w) *min_deg = std::min(*min_deg, x.angle_deg);
  }

  // The meshed sectors of the edges of v's triangles, each capped at the bound, sorted; false
  // when an edge's sectors cannot be measured.
  bool Objective(const std::vector<std::array<int32_t, 2>>& edges, std::vector<double>* out) {
    out->clear();
    for (const auto& [a, b] : edges) {
      int32_t on[16];
      const int n = EdgeTriangles(m_, around_[a], b, on, 16);
      if (n > 16 || !EdgeSectors(m_, a, b, on, n, &sectors_)) return false;
      for (const Sector& s : sectors_) {
        if (Meshed(s.region, o_.exclude)) out->push_back(std::min(s.angle, bound_));
      }
    }
    std::sort(out->begin(), out->end());
    return true;
  }

  static bool Better(const std::vector<double>& after, const std::vector<double>& before) {
    if (after.size() != before.size()) return false;
    for (size_t i = 0; i < after.size(); ++i) {
      if (after[i] > before[i] + 1e-9) return true;
      if (after[i] < before[i] - 1e-9) return false;
    }
    return false;
  }

  // Whether moving v to q (positions already holding q) keeps v's triangles good: not
  // degenerate, normals turned by less than 90°, angles above the floor (see the header).
  bool StarShapeKept(int32_t v, const Vec3& old) const {
    const Vec3* p = m_.positions.data();
    double before = -1.0, after = -1.0;
    for (int32_t t : around_[v]) {
      const Triangle& tri = m_.triangles[t];
      Vec3 q[3], r[3];
      for (int k = 0; k < 3; ++k) {
        q[k] = p[tri[k]];
        r[k] = tri[k] == v ? old : q[k];
      }
      const Vec3 n1 = Cross(Sub(q[1], q[0]), Sub(q[2], q[0]));
      const Vec3 n0 = Cross(Sub(r[1], r[0]), Sub(r[2], r[0]));
      if (!(Norm(n1) > 0) || !(Dot(n0, n1) > 0)) return false;
      before = std::max(before, MaxAngleCosine(r[0], r[1], r[2]));
      after = std::max(after, MaxAngleCosine(q[0], q[1], q[2]));
    }
    return after <= std::max(before, floor_cos_);
  }

  // Whether a triangle of v meets another triangle (positions holding v's new place).
  bool StarIntersects(int32_t v) const {
    const Vec3* p = m_.positions.data();
    const std::vector<int32_t>& star = around_[v];
    for (size_t i = 0; i < star.size(); ++i) {
      const Triangle& fresh = m_.triangles[star[i]];
      const std::array<Vec3, 3> f = {p[fresh[0]], p[fresh[1]], p[fresh[2]]};
      const bool clear =
          !grid_.Meets(fresh, f, 0.0, [&](int32_t t) { return stamp_[t] == stamp_now_; });
      if (!clear) return true;
      for (size_t j = i + 1; j < star.size(); ++j) {
        const Triangle& u = m_.triangles[star[j]];
        const CommonCornersFirst o = OrderCommonCornersFirst(fresh, u);
        if (o.shared == 3) return true;
        const std::array<Vec3, 3> qa = {f[o.ia[0]], f[o.ia[1]], f[o.ia[2]]};
        const std::array<Vec3, 3> qb = {p[u[o.ib[0]]], p[u[o.ib[1]]], p[u[o.ib[2]]]};
        if (TrianglesIntersect(qa, qb, o.shared, grid_.tolerance())) return true;
      }
    }
    return false;
  }

  // Whether a vertex lies in the volume v's triangles sweep from `old` to its new place.
  bool SweepHoldsVertex(int32_t v, const Vec3& old) const {
    const Vec3* p = m_.positions.data();
    for (int32_t t : around_[v]) {
      const Triangle& tri = m_.triangles[t];
      int k = 0;
      while (tri[k] != v) ++k;
      const int32_t x = tri[(k + 1) % 3], y = tri[(k + 2) % 3];
      const Vec3 q[4] = {old, p[v], p[x], p[y]};
      if (grid_.VertexInside(q, [&](int32_t w) { return w == v || w == x || w == y; })) {
        return true;
      }
    }
    return false;
  }

  // Whether a triangle not on v meets a face the sweep of v from `old` to its new place
  // passes through inside: (old, new, a) for each neighbour a of v. With the old and the new
  // surface intersection-free (StarIntersects) and no vertex inside the swept tetrahedra
  // (SweepHoldsVertex), a triangle that enters the swept volume crosses one of these faces:
  // the volume's boundary is v's old and new triangles, its inner faces these, so a triangle
  // inside one swept tetrahedron without crossing them would have its corners inside it or at
  // two of its corners with the third inside. Without this a vertex could pass through a
  // triangle spanning its neighbours (a flat tetrahedron's apex through its base), turning a
  // region inside out with both surfaces embedded.
  bool SweepFacesMeet(int32_t v, const Vec3& old) const {
    const Vec3* p = m_.positions.data();
    std::vector<int32_t> ring;
    for (int32_t t : around_[v]) {
      for (int32_t w : m_.triangles[t]) {
        if (w != v) ring.push_back(w);
      }
    }
    std::sort(ring.begin(), ring.end());
    ring.erase(std::unique(ring.begin(), ring.end()), ring.end());
    for (int32_t a : ring) {
      // Corner a first, the only one that may be shared (-1, -2: no vertex's ids).
      if (grid_.Meets({a, -1, -2}, {p[a], old, p[v]}, 2 * grid_.tolerance(),
                      [&](int32_t t) { return stamp_[t] == stamp_now_; })) {
        return true;
      }
    }
    return false;
  }

  // Whether no reference vertex near v's triangles gets further from the surface than the
  // bound and than it was (as surface_shaping's DistanceKept, over v's triangles).
  bool DistanceKept(int32_t v, const Vec3& old) const {
    if (!grid_.has_points()) return true;
    const Vec3* p = m_.positions.data();
    Box3 query{old, old};
    for (int32_t t : around_[v]) {
      query.Include(grid_.TriangleBox(t));
    }
    constexpr double kReach = 2.0;
    query.Grow(kReach * o_.max_distance_mm);
    query = TriangleGrid::FloatBounds(query);
    const double d2 = o_.max_distance_mm * o_.max_distance_mm;
    return grid_.points().ForEachUntil(query, [&](const TriangleGrid::Entry& e) {
      const Vec3& r = ref_->positions[e.id];
      double after = std::numeric_limits<double>::infinity(), before = after;
      for (int32_t t : around_[v]) {
        const Triangle& tri = m_.triangles[t];
        Vec3 q[3];
        for (int k = 0; k < 3; ++k) q[k] = tri[k] == v ? old : p[tri[k]];
        after = std::min(after, PointTriangleDistance2(r, p[tri[0]], p[tri[1]], p[tri[2]]));
        before = std::min(before, PointTriangleDistance2(r, q[0], q[1], q[2]));
      }
      if (after <= d2 || after <= before) return true;
      const double rest =
          grid_.RestDistance2(r, after, [&](int32_t t) { return stamp_[t] == stamp_now_; });
      return std::min(after, rest) <= std::max(d2, std::min(before, rest));
    });
  }

  struct Candidate {
    int32_t v;
    Vec3 to;
    std::vector<double> objective;
  };

  bool TryOpen(const Wedge& w) {
    // The sector now (earlier moves may have changed or opened it).
    int32_t on[16];
    const int n = EdgeTriangles(m_, around_[w.a], w.b, on, 16);
    if (n > 16 || !EdgeSectors(m_, w.a, w.b, on, n, &sectors_)) return false;
    const Sector* s = nullptr;
    for (const Sector& x : sectors_) {
      if (x.region == w.region && x.from == w.from && x.to == w.to) s = &x;
    }
    if (s == nullptr || s->angle >= bound_) return false;
    const Sector sector = *s;
    const Vec3* p = m_.positions.data();
    const Vec3 pa = p[w.a], pb = p[w.b];
    const Vec3 e = Unit(Sub(pb, pa));
    auto apex = [&](int32_t t) {
      const Triangle& tri = m_.triangles[t];
      for (int32_t v : tri) {
        if (v != w.a && v != w.b) return v;
      }
      return tri[0];
    };
    const int32_t c = apex(sector.from), d = apex(sector.to);
    // Proposals: the apices turned apart about the edge, the edge ends moved into the sector
    // along its bisector (by fractions of the apices' distance from the axis).
    std::vector<std::pair<int32_t, Vec3>> proposals;
    const double need = bound_ + 1.0 * kDeg - sector.angle;
    for (double f : {1.0, 0.5, 0.25}) {
      proposals.push_back({c, Rotate(p[c], pa, e, -f * need)});
      proposals.push_back({d, Rotate(p[d], pa, e, f * need)});
    }
    auto perp = [&](const Vec3& q) {
      const Vec3 u = Sub(q, pa);
      return Sub(u, Scale(e, Dot(u, e)));
    };
    const Vec3 uc = perp(p[c]), ud = perp(p[d]);
    const double lc = Norm(uc), ld = Norm(ud);
    if (lc > 0 && ld > 0) {
      const Vec3 bis = Add(Scale(uc, 1.0 / lc), Scale(ud, 1.0 / ld));
      const double lb = Norm(bis);
      if (lb > 0) {
        const Vec3 dir = Scale(bis, 1.0 / lb);
        const double l = std::min(lc, ld);
        for (double f : {0.5, 0.25, 0.125}) {
          proposals.push_back({w.a, Add(pa, Scale(dir, f * l))});
          proposals.push_back({w.b, Add(pb, Scale(dir, f * l))});
        }
      }
    }
    std::vector<Candidate> good;
    std::vector<double> before;
    for (const auto& [v, to] : proposals) {
      if (fixed_[v]) continue;
      if (bounded_ && Norm(Sub(to, origin_[v])) > o_.max_distance_mm) continue;
      std::vector<std::array<int32_t, 2>> edges;
      for (int32_t t : around_[v]) {
        const Triangle& tri = m_.triangles[t];
        for (int k = 0; k < 3; ++k) {
          edges.push_back({std::min(tri[k], tri[(k + 1) % 3]), std::max(tri[k], tri[(k + 1) % 3])});
        }
      }
      std::sort(edges.begin(), edges.end());
      edges.erase(std::unique(edges.begin(), edges.end()), edges.end());
      if (!Objective(edges, &before)) continue;
      const Vec3 old = m_.positions[v];
      m_.positions[v] = to;
      Candidate cand{v, to, {}};
      const bool ok = StarShapeKept(v, old) && Objective(edges, &cand.objective) &&
                      Better(cand.objective, before);
      m_.positions[v] = old;
      if (ok) good.push_back(std::move(cand));
    }
    // Best first (lexicographically larger), ties in proposal order.
    std::stable_sort(good.begin(), good.end(), [](const Candidate& x, const Candidate& y) {
      return Better(x.objective, y.objective);
    });
    for (const Candidate& cand : good) {
      const int32_t v = cand.v;
      const Vec3 old = m_.positions[v];
      ++stamp_now_;
      for (int32_t t : around_[v]) stamp_[t] = stamp_now_;
      m_.positions[v] = cand.to;
      if (!StarIntersects(v) && !SweepHoldsVertex(v, old) && !SweepFacesMeet(v, old) &&
          DistanceKept(v, old)) {
        for (int32_t t : around_[v]) {
          grid_.Update(t);
        }
        return true;
      }
      m_.positions[v] = old;
    }
    return false;
  }

  InterfaceMesh& m_;
  const InterfaceMesh* ref_;
  WedgeOpeningOptions o_;
  double bound_ = 0, floor_cos_ = 1;
  bool bounded_ = false;
  std::vector<std::vector<int32_t>> around_;  // per vertex, its triangles
  std::vector<uint32_t> stamp_;               // per triangle, the try that skips it
  uint32_t stamp_now_ = 0;
  std::vector<Vec3> origin_;                  // per vertex, where it was
  std::vector<uint8_t> fixed_;                // per vertex, on the box
  std::vector<Sector> sectors_;
  ShapingGrid grid_;
};

}  // namespace

std::vector<Wedge> MeasureWedges(const InterfaceMesh& mesh, const std::vector<int32_t>& exclude,
                                 double below_deg) {
  return Measure(mesh, TrianglesAroundVertices(mesh), exclude, below_deg);
}

WedgeCounts OpenWedges(InterfaceMesh* mesh, const InterfaceMesh* reference,
                       const WedgeOpeningOptions& options) {
  if (mesh->num_triangles() == 0) return {};
  return Opener(mesh, reference, options).Run();
}

GapCounts OpenThinGaps(InterfaceMesh* mesh, const InterfaceMesh* reference,
                       const WedgeOpeningOptions& options) {
  if (mesh->num_triangles() == 0) return {};
  return Opener(mesh, reference, options).RunGaps();
}

std::pair<WedgeCounts, GapCounts> OpenWedgesAndThinGaps(InterfaceMesh* mesh,
                                                        const InterfaceMesh* reference,
                                                        const WedgeOpeningOptions& options) {
  if (mesh->num_triangles() == 0) return {};
  Opener opener(mesh, reference, options);
  const WedgeCounts wedges = opener.Run();
  return {wedges, opener.RunGaps()};
}

}  // namespace mmt
