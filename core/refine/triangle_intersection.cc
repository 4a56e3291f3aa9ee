#include "core/refine/triangle_intersection.h"

#include <algorithm>
#include <cmath>

#include "core/vec3.h"

namespace mmt {
namespace {

using Vec2 = std::array<double, 2>;
// A triangle's corners in the order a test wants them.
using Tri = std::array<const Vec3*, 3>;

// Twice the signed area of (a, b, c).
double Orient2(const Vec2& a, const Vec2& b, const Vec2& c) {
  return (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]);
}

// The predicates for one configuration: `eps` is the length below which distances count as
// zero, eps2 = eps * size the same for (twice) areas of triangles of that size.
class Predicates {
 public:
  Predicates(double eps, double size) : eps_(eps), eps2_(eps * size) {}

  // Segment pq against the closed triangle t with unit normal n, given the signed distances
  // dp, dq of p and q from t's plane.
  bool SegmentTriangle(const Vec3& p, const Vec3& q, double dp, double dq, const Tri& t,
                       const Vec3& n) const {
    if ((dp > eps_ && dq > eps_) || (dp < -eps_ && dq < -eps_)) return false;
    const int drop = DominantAxis(n);
    if (std::abs(dp) <= eps_ && std::abs(dq) <= eps_) {
      return SegmentTriangle2(Project(p, drop), Project(q, drop), Project(t, drop));
    }
    // The point where pq crosses the plane (or the end that lies in it).
    Vec3 x;
    if (std::abs(dp) <= eps_) {
      x = p;
    } else if (std::abs(dq) <= eps_) {
      x = q;
    } else {
      const double s = dp / (dp - dq);
      x = {p[0] + s * (q[0] - p[0]), p[1] + s * (q[1] - p[1]), p[2] + s * (q[2] - p[2])};
    }
    return PointInTriangle2(Project(x, drop), Project(t, drop));
  }

  // Two triangles in one plane (normal n) with the common vertex a[0] == b[0]: they meet
  // elsewhere exactly when their angular sectors at it overlap or touch along a ray.
  bool CoplanarSectors(const Tri& a, const Tri& b, const Vec3& n) const {
    const int drop = DominantAxis(n);
    const Vec2 w = Project(*a[0], drop);
    Vec2 a1 = Project(*a[1], drop), a2 = Project(*a[2], drop);
    Vec2 b1 = Project(*b[1], drop), b2 = Project(*b[2], drop);
    // Both counter-clockwise (sectors under half a turn: the triangles are not degenerate).
    if (Orient2(w, a1, a2) < 0) std::swap(a1, a2);
    if (Orient2(w, b1, b2) < 0) std::swap(b1, b2);
    auto inside = [&](const Vec2& r, const Vec2& s1, const Vec2& s2) {
      return Sign(Orient2(w, s1, r)) >= 0 && Sign(Orient2(w, r, s2)) >= 0;
    };
    return inside(b1, a1, a2) || inside(b2, a1, a2) || inside(a1, b1, b2) || inside(a2, b1, b2);
  }

  // Two triangles in one plane (normal n), no vertex shared: a vertex of one in the other,
  // or two edges crossing, from one table of orientations.
  bool CoplanarTriangles(const Tri& a, const Tri& b, const Vec3& n) const {
    const int drop = DominantAxis(n);
    std::array<Vec2, 3> p = Project(a, drop), q = Project(b, drop);
    if (Orient2(p[0], p[1], p[2]) < 0) std::swap(p[1], p[2]);
    if (Orient2(q[0], q[1], q[2]) < 0) std::swap(q[1], q[2]);
    int sp[3][3], sq[3][3];  // sp[i][k]: side of q[k] from p's edge i (p[i] -> p[i + 1])
    for (int i = 0; i < 3; ++i) {
      for (int k = 0; k < 3; ++k) {
        sp[i][k] = Sign(Orient2(p[i], p[(i + 1) % 3], q[k]));
        sq[i][k] = Sign(Orient2(q[i], q[(i + 1) % 3], p[k]));
      }
    }
    for (int k = 0; k < 3; ++k) {
      if (sp[0][k] >= 0 && sp[1][k] >= 0 && sp[2][k] >= 0) return true;  // q[k] in p
      if (sq[0][k] >= 0 && sq[1][k] >= 0 && sq[2][k] >= 0) return true;  // p[k] in q
    }
    for (int i = 0; i < 3; ++i) {
      const int i1 = (i + 1) % 3;
      for (int j = 0; j < 3; ++j) {
        const int j1 = (j + 1) % 3;
        if (sp[i][j] * sp[i][j1] > 0 || sq[j][i] * sq[j][i1] > 0) continue;
        if (sp[i][j] != 0 || sp[i][j1] != 0) return true;
        // Collinear: crossing when their extents overlap.
        bool apart = false;
        for (int c = 0; c < 2; ++c) {
          apart |= std::max(p[i][c], p[i1][c]) < std::min(q[j][c], q[j1][c]) - eps_ ||
                   std::max(q[j][c], q[j1][c]) < std::min(p[i][c], p[i1][c]) - eps_;
        }
        if (!apart) return true;
      }
    }
    return false;
  }

  double eps() const { return eps_; }
  double eps2() const { return eps2_; }

 private:
  static int DominantAxis(const Vec3& n) {
    const double x = std::abs(n[0]), y = std::abs(n[1]), z = std::abs(n[2]);
    return x >= y && x >= z ? 0 : (y >= z ? 1 : 2);
  }
  static Vec2 Project(const Vec3& p, int drop) {
    return drop == 0 ? Vec2{p[1], p[2]} : drop == 1 ? Vec2{p[2], p[0]} : Vec2{p[0], p[1]};
  }
  static std::array<Vec2, 3> Project(const Tri& t, int drop) {
    return {Project(*t[0], drop), Project(*t[1], drop), Project(*t[2], drop)};
  }
  // Orientation with a tolerance: -1, 0 or 1 (eps2 is an area).
  int Sign(double o) const { return o > eps2_ ? 1 : (o < -eps2_ ? -1 : 0); }

  bool PointInTriangle2(const Vec2& p, const std::array<Vec2, 3>& t) const {
    const int s0 = Sign(Orient2(t[0], t[1], p)), s1 = Sign(Orient2(t[1], t[2], p)),
              s2 = Sign(Orient2(t[2], t[0], p));
    return !((s0 > 0 || s1 > 0 || s2 > 0) && (s0 < 0 || s1 < 0 || s2 < 0));
  }
  bool SegmentSegment2(const Vec2& p, const Vec2& q, const Vec2& r, const Vec2& s) const {
    const int a = Sign(Orient2(p, q, r)), b = Sign(Orient2(p, q, s));
    const int c = Sign(Orient2(r, s, p)), d = Sign(Orient2(r, s, q));
    if (a * b > 0 || c * d > 0) return false;
    if (a == 0 && b == 0) {  // collinear: overlapping extents
      for (int k = 0; k < 2; ++k) {
        if (std::max(p[k], q[k]) < std::min(r[k], s[k]) - eps_ ||
            std::max(r[k], s[k]) < std::min(p[k], q[k]) - eps_) {
          return false;
        }
      }
    }
    return true;
  }
  bool SegmentTriangle2(const Vec2& p, const Vec2& q, const std::array<Vec2, 3>& t) const {
    if (PointInTriangle2(p, t) || PointInTriangle2(q, t)) return true;
    for (int i = 0; i < 3; ++i) {
      if (SegmentSegment2(p, q, t[i], t[(i + 1) % 3])) return true;
    }
    return false;
  }

  double eps_, eps2_;
};

}  // namespace

PlanarTriangle MakePlanarTriangle(const std::array<Vec3, 3>& p, double tolerance) {
  PlanarTriangle t{p, {0, 0, 0}, true};
  const Vec3 u = Sub(p[1], p[0]), w = Sub(p[2], p[0]), z = Sub(p[2], p[1]);
  const Vec3 n = Cross(u, w);
  const double len2 = Dot(n, n);
  // |n| = longest edge x height.
  if (len2 <= tolerance * tolerance * std::max({Dot(u, u), Dot(w, w), Dot(z, z)})) return t;
  const double inv = 1.0 / std::sqrt(len2);
  t.normal = {n[0] * inv, n[1] * inv, n[2] * inv};
  t.degenerate = false;
  return t;
}

bool TrianglesIntersect(const PlanarTriangle& pa, const int ia[3], const PlanarTriangle& pb,
                        const int ib[3], int shared, double tolerance) {
  if (pa.degenerate || pb.degenerate) return true;  // refuse
  const double e = tolerance;
  const Tri a = {&pa.p[ia[0]], &pa.p[ia[1]], &pa.p[ia[2]]};
  const Tri b = {&pb.p[ib[0]], &pb.p[ib[1]], &pb.p[ib[2]]};
  const Vec3 &na = pa.normal, &nb = pb.normal;
  // Signed distances of each triangle's vertices from the other's plane.
  double db[3], da[3];
  for (int k = 0; k < 3; ++k) {
    db[k] = Dot(na, Sub(*b[k], *a[0]));
    da[k] = Dot(nb, Sub(*a[k], *b[0]));
  }
  // Separating planes: one triangle's unshared vertices strictly on one side of the other's
  // plane, which it then meets only in the shared vertices.
  auto one_side = [e, shared](const double* d) {
    bool above = true, below = true;
    for (int k = shared; k < 3; ++k) {
      above &= d[k] > e;
      below &= d[k] < -e;
    }
    return above || below;
  };
  if (one_side(db) || one_side(da)) return false;
  const Vec3 a1 = Sub(*a[1], *a[0]), a2 = Sub(*a[2], *a[0]);
  const Predicates pred(tolerance, std::sqrt(std::max(Dot(a1, a1), Dot(a2, a2))));
  if (shared == 2) {
    // In one plane: b folds back onto a when the apexes lie on one side of the common edge.
    return Dot(Cross(a1, Sub(*b[2], *a[0])), Cross(a1, a2)) >= 0.0;
  }
  if (shared == 1) {
    if (std::abs(da[1]) <= e && std::abs(da[2]) <= e && std::abs(db[1]) <= e &&
        std::abs(db[2]) <= e) {
      return pred.CoplanarSectors(a, b, na);
    }
    // Meeting beyond the common vertex means an opposite edge reaching the other triangle.
    return pred.SegmentTriangle(*a[1], *a[2], da[1], da[2], b, nb) ||
           pred.SegmentTriangle(*b[1], *b[2], db[1], db[2], a, na);
  }
  bool above = false, below = false;
  for (double d : db) {
    above |= d > e;
    below |= d < -e;
  }
  if (!above && !below) return pred.CoplanarTriangles(a, b, na);
  for (int i = 0; i < 3; ++i) {
    const int j = (i + 1) % 3;
    if (pred.SegmentTriangle(*a[i], *a[j], da[i], da[j], b, nb)) return true;
    if (pred.SegmentTriangle(*b[i], *b[j], db[i], db[j], a, na)) return true;
  }
  return false;
}

bool TrianglesIntersect(const std::array<Vec3, 3>& a, const std::array<Vec3, 3>& b, int shared,
                        double tolerance) {
  static constexpr int kOrder[3] = {0, 1, 2};
  return TrianglesIntersect(MakePlanarTriangle(a, tolerance), kOrder,
                            MakePlanarTriangle(b, tolerance), kOrder, shared, tolerance);
}

}  // namespace mmt
