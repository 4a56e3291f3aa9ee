#include "core/fe/sliver_flips.h"

// The library is built with TETLIBRARY (see tetrahedral_mesher.cc); only its exact predicates
// are used here.
#define TETLIBRARY
#include <tetgen.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <numbers>

#include "absl/container/flat_hash_map.h"
#include "core/fe/face_key.h"
#include "core/vec3.h"

namespace mmt {
namespace {

// +1 when abcd is positive in this library's convention, -1 negative, 0 flat (exact).
int Orientation(const Vec3& a, const Vec3& b, const Vec3& c, const Vec3& d) {
  // Shewchuk's orient3d is det(a - d, b - d, c - d): the opposite sign of det(b-a, c-a, d-a).
  const double o = orient3d(const_cast<double*>(a.data()), const_cast<double*>(b.data()),
                            const_cast<double*>(c.data()), const_cast<double*>(d.data()));
  return o < 0 ? 1 : o > 0 ? -1 : 0;
}

// Below this (degrees), an interior point of a tetrahedron no flip or insertion helps may move.
constexpr double kSmoothBelowDeg = 15.0;
// The last sweeps (after the others, at most kGrowPasses): a tetrahedron below this (degrees)
// may get a new point in a cavity grown around it (GrowCavity) of at most kGrowMaxTets
// tetrahedra.
constexpr double kGrowBelowDeg = 5.0;
constexpr size_t kGrowMaxTets = 48;
constexpr int kGrowPasses = 3;
// A point whose cavity meets a boundary face it does not see is moved to that face's inner
// side, at most this many times, before it is given up.
constexpr int kGrowRepairs = 6;
// Edge removal (TryBest) replaces rings of at most this many tetrahedra.
constexpr size_t kMaxRemovalRing = 7;

class Flipper {
 public:
  Flipper(std::vector<Vec3>* points, std::vector<Tetrahedron>* tets, int32_t fixed_points,
          double insert_below_deg)
      : p_(*points), t_(*tets), fixed_(fixed_points), insert_below_(insert_below_deg) {
    alive_.assign(t_.size(), 1);
    failed_at_.assign(t_.size(), 0);
    touched_.assign(p_.size(), 0);
    q_.resize(t_.size());
    for (int k = 0; k < 3; ++k) {
      lo_[k] = hi_[k] = fixed_ > 0 ? p_[0][k] : 0.0;
      for (int32_t v = 1; v < fixed_; ++v) {
        lo_[k] = std::min(lo_[k], p_[v][k]);
        hi_[k] = std::max(hi_[k], p_[v][k]);
      }
    }
    faces_.reserve(t_.size() * 2 + 16);
    for (size_t i = 0; i < t_.size(); ++i) {
      q_[i] = Quality(t_[i]);
      Link(static_cast<int32_t>(i));
    }
  }

  // One sweep over the tetrahedra below `target`; whether anything was flipped.
  bool Sweep(double target, FlipCounts* counts) {
    bool changed = false;
    for (size_t i = 0; i < t_.size(); ++i) {
      if (!alive_[i] || q_[i] >= target) continue;
      // A flip or smoothing try reads only the tetrahedra on i's vertices: when none of them
      // changed since i's last failed try, this one would fail the same way. A grown cavity
      // reaches further, so there the skip only forgoes a chance (never validity).
      if (failed_at_[i] > 0) {
        const Tetrahedron& t = t_[i];
        if (std::max({touched_[t[0]], touched_[t[1]], touched_[t[2]], touched_[t[3]]}) <
            failed_at_[i]) {
          continue;
        }
      }
      const bool improved = grow_ ? TryGrow(static_cast<int32_t>(i), counts)
                                  : TryBest(static_cast<int32_t>(i), counts) ||
                                        Smooth(static_cast<int32_t>(i), counts);
      if (improved) {
        changed = true;
      } else {
        failed_at_[i] = ++clock_;
      }
    }
    return changed;
  }

  // From now on, sweeps try TryGrow only (the last sweeps), every tetrahedron afresh: a grown
  // cavity reads beyond the tetrahedra on i's vertices, so a skipped try (Sweep) could have
  // succeeded there; that only costs a chance, never validity.
  void EnableGrowth() {
    grow_ = true;
    std::fill(failed_at_.begin(), failed_at_.end(), 0);
  }

  std::vector<Tetrahedron> Survivors() const {
    std::vector<Tetrahedron> out;
    out.reserve(t_.size());
    for (size_t i = 0; i < t_.size(); ++i) {
      if (alive_[i]) out.push_back(t_[i]);
    }
    return out;
  }

 private:
  // Whether x lies in the box of the surface points: every point a move or an insertion may
  // take is inside the region (all its new tetrahedra positive), so in that box; one outside
  // is refused before any predicate sees it (the caller's static filter holds in the box only).
  bool InBox(const Vec3& x) const {
    return x[0] >= lo_[0] && x[0] <= hi_[0] && x[1] >= lo_[1] && x[1] <= hi_[1] &&
           x[2] >= lo_[2] && x[2] <= hi_[2];
  }
  // Six times t's signed volume (positive for a positive tetrahedron), mm^3.
  double SignedVolume6(const Tetrahedron& t) const {
    const Vec3& a = p_[t[0]];
    return Dot(Sub(p_[t[1]], a), Cross(Sub(p_[t[2]], a), Sub(p_[t[3]], a)));
  }
  double Quality(const Tetrahedron& t) const {
    return MinDihedralDeg(p_[t[0]], p_[t[1]], p_[t[2]], p_[t[3]]);
  }
  std::array<FaceKey, 4> Faces(const Tetrahedron& t) const {
    return {SortedFaceKey(t[1], t[2], t[3]), SortedFaceKey(t[0], t[2], t[3]),
            SortedFaceKey(t[0], t[1], t[3]), SortedFaceKey(t[0], t[1], t[2])};
  }
  void Link(int32_t i) {
    for (const FaceKey& k : Faces(t_[i])) {
      auto [it, inserted] = faces_.try_emplace(k, std::array<int32_t, 2>{-1, -1});
      it->second[it->second[0] < 0 ? 0 : 1] = i;
    }
  }
  void Unlink(int32_t i) {
    for (const FaceKey& k : Faces(t_[i])) {
      auto it = faces_.find(k);
      if (it == faces_.end()) continue;
      std::array<int32_t, 2>& s = it->second;
      if (s[0] == i) s[0] = s[1];
      s[1] = -1;
      if (s[0] < 0) faces_.erase(it);
    }
    alive_[i] = 0;
  }
  int32_t Across(const FaceKey& k, int32_t i) const {
    auto it = faces_.find(k);
    if (it == faces_.end()) return -1;
    return it->second[0] == i ? it->second[1] : it->second[0];
  }
  // The vertex of t not in face k.
  static int32_t Apex(const Tetrahedron& t, const FaceKey& k) {
    for (int32_t v : t) {
      if (v != k[0] && v != k[1] && v != k[2]) return v;
    }
    return -1;
  }
  // Walks the tetrahedra around edge uv from i (its other corners w1, w2), each step across
  // the face of uv and the last link vertex, at most max_steps: whether the walk came back to
  // i (the edge is interior). ring: the tetrahedra from i on; link: w1, w2, then each new apex.
  bool WalkRing(int32_t i, int32_t u, int32_t v, int32_t w1, int32_t w2, size_t max_steps,
                std::vector<int32_t>* ring, std::vector<int32_t>* link) const {
    *ring = {i};
    *link = {w1, w2};
    int32_t cur = i, w = w2;
    for (size_t step = 0; step < max_steps; ++step) {
      const int32_t n = Across(SortedFaceKey(u, v, w), cur);
      if (n < 0) return false;
      if (n == i) return true;
      const int32_t x = Apex(t_[n], SortedFaceKey(u, v, w));
      ring->push_back(n);
      if (x != w1) link->push_back(x);
      cur = n;
      w = x;
    }
    return false;
  }
  // Orients candidate tetrahedra positively; false when one is flat or they disagree.
  bool Orient(std::vector<Tetrahedron>* c) const {
    int sign = 0;
    for (Tetrahedron& t : *c) {
      const int s = Orientation(p_[t[0]], p_[t[1]], p_[t[2]], p_[t[3]]);
      if (s == 0 || (sign != 0 && s != sign)) return false;
      sign = s;
    }
    if (sign < 0) {
      for (Tetrahedron& t : *c) std::swap(t[2], t[3]);
    }
    return true;
  }
  // The smallest angle of c's tetrahedra, or, once one is at or below `bound`, that one's
  // (the caller takes only results above `bound`: the rest need not be computed).
  double MinQuality(const std::vector<Tetrahedron>& c, double bound) const {
    double m = 180;
    for (const Tetrahedron& t : c) {
      m = std::min(m, Quality(t));
      if (!(m > bound)) break;
    }
    return m;
  }

  // The tetrahedra on vertex v, reached from i (which holds v) across the faces on v.
  std::vector<int32_t> Star(int32_t v, int32_t i) const {
    std::vector<int32_t> star = {i};
    for (size_t k = 0; k < star.size(); ++k) {
      for (const FaceKey& f : Faces(t_[star[k]])) {
        if (f[0] != v && f[1] != v && f[2] != v) continue;
        const int32_t j = Across(f, star[k]);
        if (j >= 0 && std::find(star.begin(), star.end(), j) == star.end()) star.push_back(j);
      }
    }
    return star;
  }

  // Below kSmoothBelowDeg, moves one of tetrahedron i's movable vertices (not the surface's) to
  // where the smallest angle of its star is larger, every tetrahedron of it staying positive
  // (exact); candidates: the centroid of its link, half-way there, and away from the face
  // opposite it in its worst tetrahedron. Whether a vertex moved.
  bool Smooth(int32_t i, FlipCounts* counts) {
    if (q_[i] >= kSmoothBelowDeg) return false;
    double best = -1;
    int32_t best_v = -1;
    Vec3 best_x{};
    std::vector<int32_t> best_star;
    for (int32_t v : t_[i]) {
      if (v < fixed_) continue;
      const std::vector<int32_t> star = Star(v, i);
      double now = 180;
      int32_t worst = i;
      Vec3 link{0, 0, 0};
      int links = 0;
      for (int32_t s : star) {
        if (q_[s] < now) {
          now = q_[s];
          worst = s;
        }
        for (int32_t u : t_[s]) {
          if (u == v) continue;
          for (int k = 0; k < 3; ++k) link[k] += p_[u][k];
          ++links;
        }
      }
      for (int k = 0; k < 3; ++k) link[k] /= links;
      const Vec3 at = p_[v];
      std::vector<Vec3> candidates = {
          link, {(at[0] + link[0]) / 2, (at[1] + link[1]) / 2, (at[2] + link[2]) / 2}};
      {
        // Away from the opposite face of the worst tetrahedron, along its normal.
        std::array<int32_t, 3> f{};
        int m = 0;
        for (int32_t u : t_[worst]) {
          if (u != v) f[m++] = u;
        }
        const Vec3 e1 = Sub(p_[f[1]], p_[f[0]]), e2 = Sub(p_[f[2]], p_[f[0]]);
        Vec3 n = Cross(e1, e2);
        const double nn = std::sqrt(Dot(n, n));
        if (nn > 0) {
          if (Dot(n, Sub(at, p_[f[0]])) < 0) n = {-n[0], -n[1], -n[2]};
          const double edge = (std::sqrt(Dot(e1, e1)) + std::sqrt(Dot(e2, e2))) / 2;
          for (double h : {0.1, 0.2, 0.4}) {
            candidates.push_back({at[0] + h * edge * n[0] / nn, at[1] + h * edge * n[1] / nn,
                                  at[2] + h * edge * n[2] / nn});
          }
        }
      }
      for (const Vec3& x : candidates) {
        if (!InBox(x)) continue;
        double after = 180;
        for (int32_t s : star) {
          std::array<Vec3, 4> c;
          for (int k = 0; k < 4; ++k) c[k] = t_[s][k] == v ? x : p_[t_[s][k]];
          if (Orientation(c[0], c[1], c[2], c[3]) != 1) {
            after = -1;
            break;
          }
          after = std::min(after, MinDihedralDeg(c[0], c[1], c[2], c[3]));
          // (taken only above both: the rest of the star cannot raise it)
          if (!(after > best) || !(after > now + 1e-9)) break;
        }
        if (!(after > now + 1e-9) || !(after > best)) continue;
        best = after;
        best_v = v;
        best_x = x;
        best_star = star;
      }
    }
    if (best_v < 0) return false;
    p_[best_v] = best_x;
    ++clock_;
    for (int32_t s : best_star) {
      q_[s] = Quality(t_[s]);
      for (int32_t u : t_[s]) touched_[u] = clock_;
    }
    ++counts->smoothed;
    return true;
  }

  // The mean position of points `ids`.
  Vec3 Centroid(const std::vector<int32_t>& ids) const {
    Vec3 m{0, 0, 0};
    for (int32_t id : ids) {
      for (int k = 0; k < 3; ++k) m[k] += p_[id][k];
    }
    for (int k = 0; k < 3; ++k) m[k] /= static_cast<double>(ids.size());
    return m;
  }
  // The tetrahedra joining the next point to be added (id p_.size()) to each of a cavity's
  // outward boundary faces.
  std::vector<Tetrahedron> ConeFromNewPoint(
      const std::vector<std::array<int32_t, 3>>& boundary) const {
    const int32_t id = static_cast<int32_t>(p_.size());
    std::vector<Tetrahedron> cone;
    cone.reserve(boundary.size());
    for (const auto& f : boundary) cone.push_back({id, f[0], f[1], f[2]});
    return cone;
  }

  // The cavity of point x grown from tetrahedron i: i, the neighbours across interior faces
  // whose circumsphere holds x (breadth first, at most kGrowMaxTets), then the neighbours
  // across every face x does not see from inside (exact orient3d) until it sees them all.
  // False when a face x does not see is a boundary face of the region, the cavity grows past
  // kGrowMaxTets, or a surface point (index < fixed_) of the cavity is on none of its
  // boundary faces; interior points inside it are left on no tetrahedron. `boundary`: the
  // cavity's boundary faces, outward, x on the inner side of each.
  bool GrowCavity(int32_t i, const Vec3& x, std::vector<int32_t>* cavity,
                  std::vector<std::array<int32_t, 3>>* boundary,
                  std::array<int32_t, 3>* blocking = nullptr) const {
    std::vector<int32_t>& c = *cavity;
    c = {i};
    auto in_cavity = [&](int32_t y) { return std::find(c.begin(), c.end(), y) != c.end(); };
    for (size_t k = 0; k < c.size() && c.size() < kGrowMaxTets; ++k) {
      for (const FaceKey& f : Faces(t_[c[k]])) {
        const int32_t j = Across(f, c[k]);
        if (j < 0 || in_cavity(j) || !InCircumsphere(t_[j], x) || !SeesBoundaryFaces(j, x)) {
          continue;
        }
        c.push_back(j);
        if (c.size() >= kGrowMaxTets) break;
      }
    }
    for (;;) {
      boundary->clear();
      int32_t grow = -1;
      for (int32_t y : c) {
        const Tetrahedron& v = t_[y];
        for (const auto& f : OutwardFaces(v)) {
          const int32_t j = Across(SortedFaceKey(f[0], f[1], f[2]), y);
          if (j >= 0 && in_cavity(j)) continue;
          if (Orientation(x, p_[f[0]], p_[f[1]], p_[f[2]]) != 1) {
            if (j < 0) {
              if (blocking != nullptr) *blocking = f;
              return false;
            }
            grow = j;
            break;
          }
          boundary->push_back(f);
        }
        if (grow >= 0) break;
      }
      if (grow < 0) break;
      if (c.size() >= kGrowMaxTets) return false;
      c.push_back(grow);
    }
    std::vector<int32_t> on_boundary;
    for (const auto& f : *boundary) on_boundary.insert(on_boundary.end(), f.begin(), f.end());
    std::sort(on_boundary.begin(), on_boundary.end());
    for (int32_t y : c) {
      for (int32_t v : t_[y]) {
        if (v < fixed_ && !std::binary_search(on_boundary.begin(), on_boundary.end(), v)) {
          return false;
        }
      }
    }
    return true;
  }

  // Whether x is on the inner side of every boundary face of tetrahedron j (exact).
  bool SeesBoundaryFaces(int32_t j, const Vec3& x) const {
    const Tetrahedron& v = t_[j];
    for (const auto& f : OutwardFaces(v)) {
      if (Across(SortedFaceKey(f[0], f[1], f[2]), j) < 0 &&
          Orientation(x, p_[f[0]], p_[f[1]], p_[f[2]]) != 1) {
        return false;
      }
    }
    return true;
  }

  // Whether x is strictly inside the circumsphere of t (floating point: it only chooses the
  // cavity, whose validity GrowCavity checks exactly).
  bool InCircumsphere(const Tetrahedron& t, const Vec3& x) const {
    const Vec3 a = p_[t[0]];
    const Vec3 b = Sub(p_[t[1]], a), c = Sub(p_[t[2]], a), d = Sub(p_[t[3]], a);
    const double det = 2 * Dot(b, Cross(c, d));
    if (!(std::abs(det) > 0)) return false;
    const Vec3 bc = Cross(c, d), cd = Cross(d, b), db = Cross(b, c);
    const double bb = Dot(b, b), cc = Dot(c, c), dd = Dot(d, d);
    const Vec3 o = {(bb * bc[0] + cc * cd[0] + dd * db[0]) / det,
                    (bb * bc[1] + cc * cd[1] + dd * db[1]) / det,
                    (bb * bc[2] + cc * cd[2] + dd * db[2]) / det};
    const Vec3 r = Sub(Sub(x, a), o);
    return Dot(r, r) < Dot(o, o);
  }

  // The best flip that removes tetrahedron i, taken when it raises the smallest angle.
  bool TryBest(int32_t i, FlipCounts* counts) {
    const Tetrahedron t = t_[i];
    double best = -1;
    std::vector<int32_t> best_old;
    std::vector<Tetrahedron> best_new, candidate;
    bool best_is_23 = false, best_is_removal = false;
    // 2-3 across each interior face.
    for (const FaceKey& k : Faces(t)) {
      const int32_t j = Across(k, i);
      if (j < 0) continue;  // a boundary face: kept
      const int32_t a = k[0], b = k[1], c = k[2], p = Apex(t, k), q = Apex(t_[j], k);
      candidate = {{a, b, p, q}, {b, c, p, q}, {c, a, p, q}};
      if (!Orient(&candidate)) continue;
      const double now = std::min(q_[i], q_[j]);
      const double after = MinQuality(candidate, std::max(now + 1e-9, best));
      if (after > now + 1e-9 && after > best) {
        best = after;
        best_old = {i, j};
        best_new = candidate;
        best_is_23 = true;
        best_is_removal = false;
      }
    }
    // 3-2 around each edge whose ring is three interior tetrahedra.
    static constexpr int kEdges[6][4] = {{0, 1, 2, 3}, {0, 2, 1, 3}, {0, 3, 1, 2},
                                         {1, 2, 0, 3}, {1, 3, 0, 2}, {2, 3, 0, 1}};
    for (const auto& e : kEdges) {
      const int32_t u = t[e[0]], v = t[e[1]], w1 = t[e[2]], w2 = t[e[3]];
      // Walk from i across face (u, v, w2): the ring's tetrahedra and its other vertices.
      int32_t ring[3] = {i, -1, -1}, others[3] = {w1, w2, -1};
      int32_t cur = i, w = w2;
      bool closed = false;
      for (int step = 1; step <= 3; ++step) {
        const int32_t n = Across(SortedFaceKey(u, v, w), cur);
        if (n < 0) break;
        if (n == i) {
          closed = step == 3;
          break;
        }
        if (step == 3) break;  // more than three
        const int32_t x = Apex(t_[n], SortedFaceKey(u, v, w));
        ring[step] = n;
        if (step == 1) others[2] = x;
        cur = n;
        w = x;
      }
      if (!closed) continue;
      // The third tetrahedron's far vertex must be w1, closing the ring.
      if (Apex(t_[ring[2]], SortedFaceKey(u, v, others[2])) != w1) continue;
      candidate = {{others[0], others[1], others[2], u}, {others[0], others[1], others[2], v}};
      // u and v on opposite sides of the plane of the three others.
      const int su = Orientation(p_[others[0]], p_[others[1]], p_[others[2]], p_[u]);
      const int sv = Orientation(p_[others[0]], p_[others[1]], p_[others[2]], p_[v]);
      if (su == 0 || sv == 0 || su == sv) continue;
      if (su < 0) std::swap(candidate[0][2], candidate[0][3]);
      if (sv < 0) std::swap(candidate[1][2], candidate[1][3]);
      const double now = std::min({q_[ring[0]], q_[ring[1]], q_[ring[2]]});
      const double after = MinQuality(candidate, std::max(now + 1e-9, best));
      if (after > now + 1e-9 && after > best) {
        best = after;
        best_old = {ring[0], ring[1], ring[2]};
        best_new = candidate;
        best_is_23 = false;
        best_is_removal = false;
      }
    }
    // Edge removal below insert_below_: the ring of 4 to kMaxRemovalRing tetrahedra around an
    // interior edge uv of i replaced by u and v joined to a fan triangulation of the ring's
    // link polygon (from each of its corners). With the link in ring order (every uvw_kw_k+1
    // positive), each new tetrahedron must be positive on its side (the polygon's triangle
    // below u, above v), and their volume is the ring's.
    if (q_[i] < insert_below_) {
      for (const auto& e : kEdges) {
        const int32_t u = t[e[0]], v = t[e[1]];
        int32_t w1 = t[e[2]], w2 = t[e[3]];
        if (Orientation(p_[u], p_[v], p_[w1], p_[w2]) != 1) std::swap(w1, w2);
        std::vector<int32_t> ring, link;
        const bool closed = WalkRing(i, u, v, w1, w2, kMaxRemovalRing, &ring, &link);
        const size_t n = ring.size();
        if (!closed || n < 4 || link.size() != n) continue;
        double now = 180, volume = 0;
        for (int32_t r : ring) {
          now = std::min(now, q_[r]);
          volume += SignedVolume6(t_[r]);
        }
        for (size_t r = 0; r < n; ++r) {
          candidate.clear();
          bool valid = true;
          double fresh_volume = 0;
          for (size_t k = 1; k + 1 < n && valid; ++k) {
            const int32_t a = link[r], b = link[(r + k) % n], c = link[(r + k + 1) % n];
            if (Orientation(p_[a], p_[b], p_[c], p_[u]) != -1 ||
                Orientation(p_[a], p_[b], p_[c], p_[v]) != 1) {
              valid = false;
              break;
            }
            candidate.push_back({b, a, c, u});
            candidate.push_back({a, b, c, v});
            fresh_volume += SignedVolume6(candidate[candidate.size() - 2]) +
                            SignedVolume6(candidate.back());
          }
          if (!valid || !(std::abs(fresh_volume - volume) <= 1e-9 * std::abs(volume))) continue;
          const double after = MinQuality(candidate, std::max(now + 1e-9, best));
          if (after > now + 1e-9 && after > best) {
            best = after;
            best_old = ring;
            best_new = candidate;
            best_is_23 = false;
            best_is_removal = true;
          }
        }
      }
    }
    // A point inside a cavity around i (i and its neighbours across interior faces; or the
    // ring of tetrahedra around one of i's interior edges), joined to the cavity's boundary
    // faces (which stay), when that beats every flip.
    Vec3 best_point{};
    bool best_is_insert = false;
    // Tries the candidate points in `cavity` (which holds i).
    auto try_cavity = [&](const std::vector<int32_t>& cavity, std::vector<Vec3> points) {
      auto in_cavity = [&](int32_t x) {
        return std::find(cavity.begin(), cavity.end(), x) != cavity.end();
      };
      std::vector<std::array<int32_t, 3>> boundary;  // outward, as seen from the cavity
      std::vector<int32_t> vertices;
      for (int32_t c : cavity) {
        const Tetrahedron& v = t_[c];
        for (const auto& f : OutwardFaces(v)) {
          if (in_cavity(Across(SortedFaceKey(f[0], f[1], f[2]), c))) continue;
          boundary.push_back(f);
          vertices.insert(vertices.end(), f.begin(), f.end());
        }
      }
      std::sort(vertices.begin(), vertices.end());
      vertices.erase(std::unique(vertices.begin(), vertices.end()), vertices.end());
      // Every vertex of the cavity on its boundary (else removing it would orphan it).
      for (int32_t c : cavity) {
        for (int32_t v : t_[c]) {
          if (!std::binary_search(vertices.begin(), vertices.end(), v)) return;
        }
      }
      points.push_back(Centroid(vertices));
      double now = 180;
      for (int32_t c : cavity) now = std::min(now, q_[c]);
      for (const Vec3& x : points) {
        if (!InBox(x)) continue;
        double after = 180;
        bool valid = true;
        for (const auto& f : boundary) {
          if (Orientation(x, p_[f[0]], p_[f[1]], p_[f[2]]) != 1) {
            valid = false;
            break;
          }
          after = std::min(after, MinDihedralDeg(x, p_[f[0]], p_[f[1]], p_[f[2]]));
          if (!(after > best) || !(after > now + 1e-9)) break;
        }
        if (!valid || !(after > now + 1e-9) || !(after > best)) continue;
        best = after;
        best_old = cavity;
        best_point = x;
        best_new = ConeFromNewPoint(boundary);
        best_is_insert = true;
      }
    };
    if (q_[i] < insert_below_) {
      std::vector<int32_t> cavity = {i};
      for (const FaceKey& k : Faces(t)) {
        const int32_t j = Across(k, i);
        if (j >= 0) cavity.push_back(j);
      }
      std::vector<Vec3> points = {Centroid({t[0], t[1], t[2], t[3]})};
      // Above each of i's boundary faces, the apex of a regular tetrahedron on it (and half).
      for (const auto& f : OutwardFaces(t)) {
        if (Across(SortedFaceKey(f[0], f[1], f[2]), i) >= 0) continue;
        const Vec3 a = p_[f[0]], b = p_[f[1]], c = p_[f[2]];
        const Vec3 e1 = Sub(b, a), e2 = Sub(c, a);
        const Vec3 n = {e1[1] * e2[2] - e1[2] * e2[1], e1[2] * e2[0] - e1[0] * e2[2],
                        e1[0] * e2[1] - e1[1] * e2[0]};
        const double nn = std::sqrt(Dot(n, n));
        if (nn <= 0) continue;
        const double edge = (std::sqrt(Dot(e1, e1)) + std::sqrt(Dot(e2, e2)) +
                             std::sqrt(Dot(Sub(c, b), Sub(c, b)))) /
                            3.0;
        const double h = edge * std::sqrt(2.0 / 3.0);
        for (double scale : {1.0, 0.5, 0.25}) {
          Vec3 x;  // inward: against the outward normal
          for (int m = 0; m < 3; ++m) x[m] = (a[m] + b[m] + c[m]) / 3.0 - scale * h * n[m] / nn;
          points.push_back(x);
        }
      }
      try_cavity(cavity, points);
      // The ring around each interior edge of i (at most 12 tetrahedra).
      for (const auto& e : kEdges) {
        const int32_t u = t[e[0]], v = t[e[1]], w1 = t[e[2]], w2 = t[e[3]];
        std::vector<int32_t> ring, link;
        if (!WalkRing(i, u, v, w1, w2, 12, &ring, &link) || ring.size() < 3) continue;
        const Vec3 mid = {(p_[u][0] + p_[v][0]) / 2, (p_[u][1] + p_[v][1]) / 2,
                          (p_[u][2] + p_[v][2]) / 2};
        const Vec3 l = Centroid(link);
        const std::vector<Vec3> ring_points = {
            l, {(l[0] + mid[0]) / 2, (l[1] + mid[1]) / 2, (l[2] + mid[2]) / 2}, mid};
        try_cavity(ring, ring_points);
        // The ring and the face neighbours together, with every candidate.
        std::vector<int32_t> both = cavity;
        for (int32_t r : ring) {
          if (std::find(both.begin(), both.end(), r) == both.end()) both.push_back(r);
        }
        std::vector<Vec3> all = points;
        all.insert(all.end(), ring_points.begin(), ring_points.end());
        try_cavity(both, all);
      }
    }
    if (best < 0) return false;
    if (best_is_insert) {
      ++counts->inserted;
    } else if (best_is_removal) {
      ++counts->edge_removals;
    } else {
      ++(best_is_23 ? counts->two_three : counts->three_two);
    }
    Replace(best_old, best_new, best_is_insert ? &best_point : nullptr);
    return true;
  }

  // Replaces tetrahedra `old` by `fresh`, after adding `point` (when given: the index fresh
  // refers to as p_.size()).
  void Replace(const std::vector<int32_t>& old, const std::vector<Tetrahedron>& fresh,
               const Vec3* point) {
    if (point != nullptr) {
      p_.push_back(*point);
      touched_.push_back(0);
    }
    ++clock_;
    for (int32_t o : old) {
      for (int32_t v : t_[o]) touched_[v] = clock_;
    }
    for (const Tetrahedron& n : fresh) {
      for (int32_t v : n) touched_[v] = clock_;
    }
    for (int32_t o : old) Unlink(o);
    for (const Tetrahedron& n : fresh) {
      t_.push_back(n);
      alive_.push_back(1);
      failed_at_.push_back(0);
      q_.push_back(Quality(n));
      Link(static_cast<int32_t>(t_.size() - 1));
    }
  }

  // The last sweeps' move for a tetrahedron below kGrowBelowDeg: a new interior point in a
  // cavity grown around it (GrowCavity); candidates: its centroid, points inward of each of its
  // boundary faces and above each edge it has on two boundary faces (a cap over two surface
  // triangles). Taken when it raises the smallest angle of the cavity and leaves fewer
  // tetrahedra below kGrowBelowDeg there. Whether a point was inserted.
  bool TryGrow(int32_t i, FlipCounts* counts) {
    const Tetrahedron t = t_[i];
    double best = -1;
    std::vector<int32_t> best_old;
    std::vector<Tetrahedron> best_new;
    Vec3 best_point{};

    // Points above i's edges that lie on two of its boundary faces (a cap over two surface
    // triangles), along their mean inward normal, at half and a quarter of the edge.
    std::vector<Vec3> points = {Centroid({t[0], t[1], t[2], t[3]})};
    const std::array<std::array<int32_t, 3>, 4> outward = OutwardFaces(t);
    std::array<Vec3, 4> normal{};
    std::array<bool, 4> on_boundary{};
    for (int f = 0; f < 4; ++f) {
      const auto& g = outward[f];
      on_boundary[f] = Across(SortedFaceKey(g[0], g[1], g[2]), i) < 0;
      const Vec3 n = Cross(Sub(p_[g[1]], p_[g[0]]), Sub(p_[g[2]], p_[g[0]]));
      const double nn = Norm(n);
      normal[f] = nn > 0 ? Vec3{n[0] / nn, n[1] / nn, n[2] / nn} : Vec3{0, 0, 0};
      if (!on_boundary[f] || !(nn > 0)) continue;
      const Vec3 a = p_[g[0]], b = p_[g[1]], c = p_[g[2]];
      const double edge = (Norm(Sub(b, a)) + Norm(Sub(c, b)) + Norm(Sub(a, c))) / 3.0;
      for (double scale : {0.6, 0.3, 0.15, 0.07}) {
        Vec3 x;
        for (int m = 0; m < 3; ++m) x[m] = (a[m] + b[m] + c[m]) / 3.0 - scale * edge * normal[f][m];
        points.push_back(x);
      }
    }
    // Face f is opposite corner f: the edge of faces f and g joins the other two corners.
    for (int f = 0; f < 4; ++f) {
      for (int g = f + 1; g < 4; ++g) {
        if (!on_boundary[f] || !on_boundary[g]) continue;
        int32_t e[2];
        int m = 0;
        for (int k = 0; k < 4; ++k) {
          if (k != f && k != g) e[m++] = t[k];
        }
        Vec3 n = {normal[f][0] + normal[g][0], normal[f][1] + normal[g][1],
                  normal[f][2] + normal[g][2]};
        const double nn = Norm(n);
        if (!(nn > 1e-6)) continue;
        const Vec3 mid = {(p_[e[0]][0] + p_[e[1]][0]) / 2, (p_[e[0]][1] + p_[e[1]][1]) / 2,
                          (p_[e[0]][2] + p_[e[1]][2]) / 2};
        const double len = Norm(Sub(p_[e[1]], p_[e[0]]));
        for (double scale : {0.5, 0.25, 0.12, 0.06}) {
          Vec3 x;
          for (int k = 0; k < 3; ++k) x[k] = mid[k] - scale * len * n[k] / nn;
          points.push_back(x);
        }
      }
    }
    for (const Vec3& start : points) {
      if (!InBox(start)) continue;
      std::vector<int32_t> cavity;
      std::vector<std::array<int32_t, 3>> boundary;
      Vec3 x = start;
      bool grown = false;
      for (int repair = 0; repair <= kGrowRepairs; ++repair) {
        std::array<int32_t, 3> f{-1, -1, -1};
        if (GrowCavity(i, x, &cavity, &boundary, &f)) {
          grown = true;
          break;
        }
        if (f[0] < 0 || repair == kGrowRepairs) break;
        // x is on the outer side of boundary face f (or on it): moved to its inner side, by
        // its distance to f's plane and a tenth of f's mean edge.
        const Vec3 a = p_[f[0]], b = p_[f[1]], c = p_[f[2]];
        const Vec3 n = Cross(Sub(b, a), Sub(c, a));
        const double nn = Norm(n);
        if (!(nn > 0)) break;
        const double edge = (Norm(Sub(b, a)) + Norm(Sub(c, b)) + Norm(Sub(a, c))) / 3.0;
        const double move = Dot(n, Sub(x, a)) / nn + 0.1 * edge;
        for (int m = 0; m < 3; ++m) x[m] -= move * n[m] / nn;
        if (!InBox(x)) break;
      }
      if (!grown) continue;
      double now = 180;
      int below_before = 0, below_after = 0;
      for (int32_t c : cavity) {
        now = std::min(now, q_[c]);
        below_before += q_[c] < kGrowBelowDeg;
      }
      double after = 180;
      for (const auto& f : boundary) {
        const double q = MinDihedralDeg(x, p_[f[0]], p_[f[1]], p_[f[2]]);
        after = std::min(after, q);
        below_after += q < kGrowBelowDeg;
        if (!(after > best) || !(after > now + 1e-9) || below_after >= below_before) break;
      }
      if (below_after >= below_before) continue;
      if (!(after > now + 1e-9) || !(after > best)) continue;
      best = after;
      best_old = cavity;
      best_point = x;
      best_new = ConeFromNewPoint(boundary);
    }
    if (best < 0) return false;
    ++counts->inserted;
    Replace(best_old, best_new, &best_point);
    return true;
  }

  std::vector<Vec3>& p_;
  std::vector<Tetrahedron>& t_;
  const int32_t fixed_;        // points [0, fixed_) never move
  const double insert_below_;  // degrees: insertion for tetrahedra below this only
  Vec3 lo_{}, hi_{};           // the box of points [0, fixed_), mm
  bool grow_ = false;
  std::vector<uint8_t> alive_;
  // A counter of events (flips, failed tries); per tetrahedron, when its last try failed (0:
  // none yet); per point, when a tetrahedron on it last changed.
  int64_t clock_ = 0;
  std::vector<int64_t> failed_at_, touched_;
  std::vector<double> q_;
  absl::flat_hash_map<FaceKey, std::array<int32_t, 2>, absl::Hash<FaceKey>, FaceKeyEq> faces_;
};

}  // namespace

double MinDihedralDeg(const Vec3& a, const Vec3& b, const Vec3& c, const Vec3& d) {
  // The normals of the faces opposite a, b, c, d, all outward (or all inward, for a negative
  // tetrahedron): the dihedral angle at the edge of faces i and j is acos(-n_i.n_j / |n_i||n_j|),
  // so the smallest is that of the largest such cosine (one acos, not six).
  const Vec3 ab = Sub(b, a), ac = Sub(c, a), ad = Sub(d, a), bc = Sub(c, b), bd = Sub(d, b);
  const Vec3 n[4] = {Cross(bc, bd), Cross(ad, ac), Cross(ab, ad), Cross(ac, ab)};
  double len[4];
  for (int i = 0; i < 4; ++i) {
    len[i] = std::sqrt(Dot(n[i], n[i]));
    if (!(len[i] > 0)) return 0;
  }
  double largest = -1;
  for (int i = 0; i < 4; ++i) {
    for (int j = i + 1; j < 4; ++j) {
      largest = std::max(largest, -Dot(n[i], n[j]) / (len[i] * len[j]));
    }
  }
  return std::acos(std::clamp(largest, -1.0, 1.0)) * 180.0 / std::numbers::pi;
}

FlipCounts ImproveByFlips(std::vector<Vec3>* points, std::vector<Tetrahedron>* tets,
                          int32_t fixed_points, double target_deg, int passes,
                          double insert_below_deg) {
  FlipCounts counts;
  Flipper f(points, tets, fixed_points, insert_below_deg);
  for (int pass = 0; pass < passes; ++pass) {
    if (!f.Sweep(target_deg, &counts)) break;
  }
  f.EnableGrowth();
  for (int pass = 0; pass < kGrowPasses; ++pass) {
    if (!f.Sweep(kGrowBelowDeg, &counts)) break;
  }
  *tets = f.Survivors();
  return counts;
}

}  // namespace mmt
