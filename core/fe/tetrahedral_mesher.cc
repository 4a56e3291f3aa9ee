#include "core/fe/tetrahedral_mesher.h"

// The library is built with TETLIBRARY: errors throw an int instead of exiting.
#define TETLIBRARY
#include <fcntl.h>
#include <malloc.h>
#include <poll.h>
#include <sys/mman.h>
#include <sys/wait.h>
#include <tetgen.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <cerrno>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <deque>
#include <numeric>
#include <string>
#include <utility>

#include "absl/container/flat_hash_map.h"
#include "absl/container/flat_hash_set.h"
#include "absl/status/status.h"
#include "absl/strings/str_format.h"
#include "core/fe/face_key.h"
#include "core/fe/sliver_flips.h"
#include "core/sanitized_allocator.h"
#include "core/thread_pool.h"

namespace mmt {
namespace {

Vec3 Sub(const Vec3& a, const Vec3& b) { return {a[0] - b[0], a[1] - b[1], a[2] - b[2]}; }
Vec3 Cross(const Vec3& a, const Vec3& b) {
  return {a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]};
}
double Dot(const Vec3& a, const Vec3& b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }
double Norm(const Vec3& a) { return std::sqrt(Dot(a, a)); }

template <typename V>
using FaceMap = absl::flat_hash_map<FaceKey, V, absl::Hash<FaceKey>, FaceKeyEq>;
// The same triangle up to a cyclic rotation (the same orientation).
bool SameOrientation(const Triangle& t, int32_t a, int32_t b, int32_t c) {
  return (t[0] == a && t[1] == b && t[2] == c) || (t[0] == b && t[1] == c && t[2] == a) ||
         (t[0] == c && t[1] == a && t[2] == b);
}

// Whether segment pq meets triangle abc (closed; a conservative floating-point test).
bool SegmentMeetsTriangle(const Vec3& p, const Vec3& q, const Vec3& a, const Vec3& b,
                          const Vec3& c) {
  const Vec3 d = Sub(q, p), e1 = Sub(b, a), e2 = Sub(c, a);
  const Vec3 h = Cross(d, e2);
  const double det = Dot(e1, h);
  const double scale = Norm(d) * Norm(e1) * Norm(e2);
  if (std::abs(det) <= 1e-12 * scale) {
    // Parallel: count it as meeting when the segment lies in the triangle's plane and within
    // its bounding box (conservative, and local: voxel surfaces have many parallel planes).
    const Vec3 n = Cross(e1, e2);
    const double nn = Norm(n);
    if (nn == 0 || std::abs(Dot(n, Sub(p, a))) > 1e-9 * nn * Norm(e1)) return false;
    for (int k = 0; k < 3; ++k) {
      const double lo = std::min({a[k], b[k], c[k]}), hi = std::max({a[k], b[k], c[k]});
      if (std::max(p[k], q[k]) < lo || std::min(p[k], q[k]) > hi) return false;
    }
    return true;
  }
  const double inv = 1.0 / det;
  const Vec3 s = Sub(p, a);
  const double u = Dot(s, h) * inv;
  const double eps = 1e-9;
  if (u < -eps || u > 1 + eps) return false;
  const Vec3 qv = Cross(s, e1);
  const double v = Dot(d, qv) * inv;
  if (v < -eps || u + v > 1 + eps) return false;
  const double t = Dot(e2, qv) * inv;
  return t >= -eps && t <= 1 + eps;
}

// One region's tetrahedralization in its surface's numbering: points [0, surface points) are
// the surface's, the rest interior points.
struct RegionTets {
  std::vector<Vec3> interior_points;
  std::vector<Tetrahedron> tets;
  absl::Status status;
};

std::string TetgenError(int code) {
  switch (code) {
    case 1:
      return "out of memory";
    case 2:
      return "internal error";
    case 3:
      return "its surface intersects itself";
    case 4:
      return "its surface has a feature too small (points or facets too close together)";
    case 5:
      return "two of its surface's segments are very close";
    case 10:
      return "its surface has duplicated or degenerate triangles";
    default:
      return absl::StrFormat("TetGen error %d", code);
  }
}

// TetGen's predicates keep their constants in globals that its tetrahedralize() sets on every
// call from the input's box (exactinit: the error bounds and the static filter, which answers
// orient3d and insphere without their error bounds when the determinant is far from 0 for any
// points in a box of those extents). Each region runs in a child process of its own (below), so
// those globals are the child's alone: they are set after TetGen reads the points, as
// tetrahedralize() does, and the steps of a -p run are driven from here in TetGen's order (-Y:
// boundary recovery without points on the surface, holes, Steiner point suppression, Delaunay
// recovery, -q refinement, -O optimisation), none of which prints with -Q. The filter only skips
// the error bound of a determinant it leaves as it is, so every sign and value is the same as
// without it.

// On an error TetGen frees the mesh's memory and throws an int, and its mesh's destructor would
// free it again: the mesh object is then left undeleted (its memory is already freed).
absl::Status RunTetgen(tetgenbehavior* b, tetgenio* in, tetgenio* out) {
  auto* m = new tetgenmesh();
  try {
    m->b = b;
    m->in = in;
    m->addin = nullptr;
    m->initializepools();
    m->transfernodes();
    exactinit(0, 0, /*nofilter=*/0, m->xmax - m->xmin, m->ymax - m->ymin, m->zmax - m->zmin);
    clock_t timer = 0;
    m->incrementaldelaunay(timer);
    m->meshsurface();
    m->recoverboundary(timer);
    m->carveholes();
    if (m->subvertstack->objects > 0) m->suppresssteinerpoints();
    m->recoverdelaunay();
    if (b->quality) m->delaunayrefinement();
    if (b->optlevel > 0) m->optimizemesh();
    out->firstnumber = in->firstnumber;
    out->mesh_dim = 3;
    m->outnodes(out);
    if (m->tetrahedrons->items > 0) m->outelements(out);
  } catch (int code) {
    return absl::InvalidArgumentError(TetgenError(code));
  } catch (...) {
    return absl::InvalidArgumentError("TetGen failed");
  }
  delete m;
  return absl::OkStatus();
}

// Points just outside each edge-connected component of the region's closed surface (on the
// outer side of its largest triangle, the segment to it crossing no other triangle): TetGen
// removes everything reached from them, the cavities of other regions and the outside.
std::vector<Vec3> HolePoints(const RegionSurface& r) {
  const int32_t n = static_cast<int32_t>(r.triangles.size());
  std::vector<int32_t> parent(n);
  std::iota(parent.begin(), parent.end(), 0);
  auto find = [&](int32_t x) {
    while (parent[x] != x) x = parent[x] = parent[parent[x]];
    return x;
  };
  absl::flat_hash_map<std::pair<int32_t, int32_t>, int32_t> edge_triangle;
  edge_triangle.reserve(3 * static_cast<size_t>(n) / 2 + 1);
  for (int32_t t = 0; t < n; ++t) {
    for (int e = 0; e < 3; ++e) {
      int32_t a = r.triangles[t][e], b = r.triangles[t][(e + 1) % 3];
      if (a > b) std::swap(a, b);
      auto [it, inserted] = edge_triangle.try_emplace({a, b}, t);
      if (!inserted) parent[find(t)] = find(it->second);
    }
  }
  // The largest triangle of each component, components in order of their first triangle.
  absl::flat_hash_map<int32_t, int32_t> best;                    // root -> triangle
  absl::flat_hash_map<int32_t, std::pair<double, double>> size;  // root -> (6 V, 2 A)
  absl::flat_hash_map<int32_t, int32_t> component_triangles;     // root -> triangles
  std::vector<int32_t> roots;
  std::vector<double> area(n);
  for (int32_t t = 0; t < n; ++t) {
    const Triangle& tri = r.triangles[t];
    area[t] = Norm(Cross(Sub(r.positions[tri[1]], r.positions[tri[0]]),
                         Sub(r.positions[tri[2]], r.positions[tri[0]])));
    auto [it, inserted] = best.try_emplace(find(t), t);
    if (inserted) roots.push_back(it->first);
    if (area[t] > area[it->second]) it->second = t;
    // 6 x enclosed volume and 2 x area of the component, for its thickness.
    auto& [volume6, area2] = size[it->first];
    const Vec3 &a = r.positions[tri[0]], &b = r.positions[tri[1]], &c = r.positions[tri[2]];
    volume6 += Dot(a, Cross(b, c));
    area2 += area[t];
    ++component_triangles[it->first];
  }
  std::vector<Vec3> holes;
  for (int32_t root : roots) {
    // Small components get none: TetGen's carving from inside a flat pocket has been seen to
    // leak out of it; their inside is dropped after (DropOutsideTets).
    if (size[root].second > 0 && component_triangles[root] < 64) continue;
    const int32_t t = best[root];
    const Triangle& tri = r.triangles[t];
    const Vec3 &a = r.positions[tri[0]], &b = r.positions[tri[1]], &c = r.positions[tri[2]];
    const Vec3 centre = {(a[0] + b[0] + c[0]) / 3, (a[1] + b[1] + c[1]) / 3,
                         (a[2] + b[2] + c[2]) / 3};
    const Vec3 normal = Cross(Sub(b, a), Sub(c, a));
    const double len = Norm(normal);
    if (len == 0) continue;
    const double perimeter = Norm(Sub(b, a)) + Norm(Sub(c, b)) + Norm(Sub(a, c));
    // A quarter of the inradius, and a tenth of the component's mean thickness (3 V / A: a flat
    // pocket is much thinner than its triangles are wide).
    const auto [volume6, area2] = size[root];
    double step = std::min(0.25 * len / perimeter, 0.1 * std::abs(volume6) / area2);
    for (int tries = 0; tries < 30; ++tries, step *= 0.5) {
      const Vec3 p = {centre[0] + step * normal[0] / len, centre[1] + step * normal[1] / len,
                      centre[2] + step * normal[2] / len};
      // Twice as far, so that p is also clear of the triangles it would nearly touch.
      const Vec3 q = {centre[0] + 2 * step * normal[0] / len,
                      centre[1] + 2 * step * normal[1] / len,
                      centre[2] + 2 * step * normal[2] / len};
      bool clear = true;
      for (int32_t o = 0; o < n && clear; ++o) {
        if (o == t) continue;
        const Triangle& ot = r.triangles[o];
        clear = !SegmentMeetsTriangle(centre, q, r.positions[ot[0]], r.positions[ot[1]],
                                      r.positions[ot[2]]);
      }
      if (clear) {
        holes.push_back(p);
        break;
      }
    }
  }
  return holes;
}

// The flip pass after TetGen: tetrahedra whose smallest dihedral angle is below this (degrees)
// are flipped while that raises it, over at most this many sweeps.
constexpr double kFlipTargetDeg = 20.0;
constexpr int kFlipPasses = 4;
// Below this (degrees), a point may be inserted inside the region instead (more tetrahedra).
constexpr double kInsertBelowDeg = 12.0;

// TetGen's switches for one try: its quality bounds, and its algorithm for the interior
// Steiner points of boundary recovery with -Y (-Y/1, TetGen's default, or -Y/2). -Y/1 can end
// with a Steiner point left on a surface segment (seen on an i.i.d. random 32^3 volume at 10 %:
// a long interface edge split, its two triangles not in the output), where -Y/2 recovers it.
struct Attempt {
  bool quality = true;
  double radius_edge_ratio = 1.5, min_dihedral_deg = 10.0;
  int steiner_algorithm = 1;
};

// Drops the tetrahedra outside the region's surface (in the small cavities left without a hole
// point, see HolePoints): a tetrahedron on a surface triangle is inside when its outward face
// there turns as the triangle does; the others take the side of their neighbours across faces
// that are not surface triangles. Unused interior points go too, the rest keep their order.
void DropOutsideTets(const RegionSurface& r, int n_points, RegionTets* m) {
  const int64_t n = static_cast<int64_t>(m->tets.size());
  auto outward = [&](int64_t t) { return OutwardFaces(m->tets[t]); };
  FaceMap<std::array<int32_t, 2>> on_face;
  on_face.reserve(static_cast<size_t>(2 * n));
  for (int64_t t = 0; t < n; ++t) {
    for (const auto& f : outward(t)) {
      auto [it, inserted] =
          on_face.try_emplace(SortedFaceKey(f[0], f[1], f[2]), std::array<int32_t, 2>{-1, -1});
      it->second[it->second[0] < 0 ? 0 : 1] = static_cast<int32_t>(t);
    }
  }
  FaceMap<int32_t> surface_face;
  for (size_t f = 0; f < r.triangles.size(); ++f) {
    const Triangle& t = r.triangles[f];
    surface_face[SortedFaceKey(t[0], t[1], t[2])] = static_cast<int32_t>(f);
  }
  std::vector<int8_t> side(n, 0);  // 1 inside, -1 outside, 0 not reached
  std::vector<int32_t> queue;
  for (const auto& [key, f] : surface_face) {
    auto it = on_face.find(key);
    if (it == on_face.end()) continue;
    for (int32_t t : it->second) {
      if (t < 0) continue;
      for (const auto& g : outward(t)) {
        if (SortedFaceKey(g[0], g[1], g[2]) != key) continue;
        const int8_t s = SameOrientation(r.triangles[f], g[0], g[1], g[2]) ? 1 : -1;
        if (side[t] == 0) queue.push_back(t);
        if (side[t] == 0 || s == 1) side[t] = s;  // inside wins: the check after catches a clash
      }
    }
  }
  while (!queue.empty()) {
    const int32_t t = queue.back();
    queue.pop_back();
    for (const auto& g : outward(t)) {
      const FaceKey key = SortedFaceKey(g[0], g[1], g[2]);
      if (surface_face.contains(key)) continue;
      for (int32_t u : on_face[key]) {
        if (u >= 0 && side[u] == 0) {
          side[u] = side[t];
          queue.push_back(u);
        }
      }
    }
  }
  std::vector<Tetrahedron> kept;
  kept.reserve(m->tets.size());
  for (int64_t t = 0; t < n; ++t) {
    if (side[t] >= 0) kept.push_back(m->tets[t]);
  }
  if (kept.size() == m->tets.size()) return;
  std::vector<int32_t> index(m->interior_points.size(), -1);
  for (const Tetrahedron& t : kept) {
    for (int32_t v : t) {
      if (v >= n_points) index[v - n_points] = 0;
    }
  }
  std::vector<Vec3> points;
  for (size_t i = 0; i < index.size(); ++i) {
    if (index[i] == 0) {
      index[i] = n_points + static_cast<int32_t>(points.size());
      points.push_back(m->interior_points[i]);
    }
  }
  for (Tetrahedron& t : kept) {
    for (int32_t& v : t) {
      if (v >= n_points) v = index[v - n_points];
    }
  }
  m->tets = std::move(kept);
  m->interior_points = std::move(points);
}

RegionTets TetrahedralizeRegion(const RegionSurface& r, const FeMeshOptions& options,
                                const Attempt& attempt) {
  RegionTets out;
  const std::vector<Vec3> holes = HolePoints(r);
  const int n_points = static_cast<int>(r.positions.size());
  tetgenio in, result;
  in.firstnumber = 0;
  in.numberofpoints = n_points;
  in.pointlist = new REAL[3 * static_cast<size_t>(n_points)];
  for (int i = 0; i < n_points; ++i) {
    for (int k = 0; k < 3; ++k) in.pointlist[3 * i + k] = r.positions[i][k];
  }
  const int n_facets = static_cast<int>(r.triangles.size());
  in.numberoffacets = n_facets;
  in.facetlist = new tetgenio::facet[n_facets];
  for (int f = 0; f < n_facets; ++f) {
    tetgenio::facet& facet = in.facetlist[f];
    tetgenio::init(&facet);
    facet.numberofpolygons = 1;
    facet.polygonlist = new tetgenio::polygon[1];
    tetgenio::init(&facet.polygonlist[0]);
    facet.polygonlist[0].numberofvertices = 3;
    facet.polygonlist[0].vertexlist = new int[3];
    for (int k = 0; k < 3; ++k) facet.polygonlist[0].vertexlist[k] = r.triangles[f][k];
  }
  in.numberofholes = static_cast<int>(holes.size());
  if (!holes.empty()) {
    in.holelist = new REAL[3 * holes.size()];
    for (size_t h = 0; h < holes.size(); ++h) {
      for (int k = 0; k < 3; ++k) in.holelist[3 * h + k] = holes[h][k];
    }
  }
  // p: a piecewise linear complex; Y: no point added on the surface (/2: the other interior
  // Steiner point algorithm); q: quality bound; J: keep
  // the point numbering; Q: quiet.
  std::string switches = attempt.steiner_algorithm == 1
                             ? std::string("pYJQT1e-16")
                             : absl::StrFormat("pY/%dJQT1e-16", attempt.steiner_algorithm);
  if (attempt.quality) {
    switches += absl::StrFormat("q%.6g/%.6g", attempt.radius_edge_ratio, attempt.min_dihedral_deg);
  }
  if (options.max_edge_mm > 0) {
    const double e = options.max_edge_mm;
    switches += absl::StrFormat("a%.9g", e * e * e / (6.0 * std::sqrt(2.0)));
  }
  tetgenbehavior behavior;
  std::vector<char> text(switches.begin(), switches.end());
  text.push_back('\0');
  if (!behavior.parse_commandline(text.data())) {
    out.status = absl::InternalError("TetGen refused the switches " + switches);
    return out;
  }
  if (absl::Status s = RunTetgen(&behavior, &in, &result); !s.ok()) {
    out.status = absl::InvalidArgumentError(
        absl::StrFormat("region %d cannot be tetrahedralized: %s", r.label, s.message()));
    return out;
  }
  if (result.numberofpoints < n_points || result.numberofcorners != 4) {
    out.status = absl::InvalidArgumentError(absl::StrFormat(
        "region %d cannot be tetrahedralized: TetGen dropped surface points", r.label));
    return out;
  }
  for (int i = 0; i < n_points; ++i) {
    for (int k = 0; k < 3; ++k) {
      if (result.pointlist[3 * i + k] != r.positions[i][k]) {
        out.status = absl::InvalidArgumentError(absl::StrFormat(
            "region %d cannot be tetrahedralized: TetGen moved surface point %d", r.label, i));
        return out;
      }
    }
  }
  for (int i = n_points; i < result.numberofpoints; ++i) {
    out.interior_points.push_back(
        {result.pointlist[3 * i], result.pointlist[3 * i + 1], result.pointlist[3 * i + 2]});
  }
  // TetGen orients all its tetrahedra alike: swap two corners of each when that is the opposite
  // of this library's (decided on the total signed volume, which is positive for the right one).
  out.tets.resize(result.numberoftetrahedra);
  double volume6 = 0;
  auto point = [&](int i) -> Vec3 {
    return {result.pointlist[3 * i], result.pointlist[3 * i + 1], result.pointlist[3 * i + 2]};
  };
  for (int t = 0; t < result.numberoftetrahedra; ++t) {
    const int* v = result.tetrahedronlist + 4 * static_cast<size_t>(t);
    const Vec3 a = point(v[0]);
    volume6 += Dot(Sub(point(v[1]), a), Cross(Sub(point(v[2]), a), Sub(point(v[3]), a)));
  }
  const bool swap = volume6 < 0;
  for (int t = 0; t < result.numberoftetrahedra; ++t) {
    const int* v = result.tetrahedronlist + 4 * static_cast<size_t>(t);
    out.tets[t] = swap ? Tetrahedron{v[0], v[1], v[3], v[2]} : Tetrahedron{v[0], v[1], v[2], v[3]};
  }
  DropOutsideTets(r, n_points, &out);
  {
    // Slivers TetGen leaves (against the surface, where -Y adds no point): flipped away where
    // that raises the smallest angle (core/fe/sliver_flips.h); the surface stays as it is.
    std::vector<Vec3> points = r.positions;
    points.insert(points.end(), out.interior_points.begin(), out.interior_points.end());
    ImproveByFlips(&points, &out.tets, n_points, kFlipTargetDeg, kFlipPasses, kInsertBelowDeg);
    // A point inside a later cavity is left on no tetrahedron: dropped, the rest in order.
    std::vector<int32_t> index(points.size() - n_points, -1);
    for (const Tetrahedron& t : out.tets) {
      for (int32_t v : t) {
        if (v >= n_points) index[v - n_points] = 0;
      }
    }
    out.interior_points.clear();
    for (size_t i = 0; i < index.size(); ++i) {
      if (index[i] < 0) continue;
      index[i] = n_points + static_cast<int32_t>(out.interior_points.size());
      out.interior_points.push_back(points[n_points + i]);
    }
    for (Tetrahedron& t : out.tets) {
      for (int32_t& v : t) {
        if (v >= n_points) v = index[v - n_points];
      }
    }
  }
  // The faces on no other tetrahedron must be exactly the surface's triangles, each once, each
  // with the tetrahedron on its inner side: else TetGen meshed a cavity or missed a part.
  FaceMap<int32_t> face_count;
  face_count.reserve(out.tets.size() * 2);
  for (const Tetrahedron& t : out.tets) {
    const std::array<FaceKey, 4> faces = {
        SortedFaceKey(t[1], t[2], t[3]), SortedFaceKey(t[0], t[3], t[2]),
        SortedFaceKey(t[0], t[1], t[3]), SortedFaceKey(t[0], t[2], t[1])};
    for (const FaceKey& k : faces) ++face_count[k];
  }
  FaceMap<int32_t> surface_face;
  surface_face.reserve(r.triangles.size());
  for (int32_t f = 0; f < n_facets; ++f) {
    const Triangle& t = r.triangles[f];
    surface_face[SortedFaceKey(t[0], t[1], t[2])] = f;
  }
  int64_t boundary = 0;
  for (const auto& [key, count] : face_count) {
    if (count > 2 || (count == 1 && !surface_face.contains(key)) ||
        (count == 2 && surface_face.contains(key))) {
      // What and where (the face's centroid).
      auto at = [&](int32_t v) {
        return v < n_points ? r.positions[v] : out.interior_points[v - n_points];
      };
      Vec3 c;
      for (int k = 0; k < 3; ++k) c[k] = (at(key[0])[k] + at(key[1])[k] + at(key[2])[k]) / 3.0;
      const std::string what =
          count > 2   ? absl::StrFormat("a face on %d tetrahedra", count)
          : count == 1 ? std::string("a face on one tetrahedron that is no surface triangle")
                       : std::string("a surface triangle between two of its tetrahedra");
      out.status = absl::InvalidArgumentError(absl::StrFormat(
          "region %d cannot be tetrahedralized: its tetrahedra do not fill exactly its surface "
          "(%s, near (%.4g, %.4g, %.4g) mm; is it closed and free of self-intersections?)",
          r.label, what, c[0], c[1], c[2]));
      return out;
    }
    boundary += count == 1;
  }
  if (boundary != n_facets) {
    // Where, and the volume those triangles enclose (0 for a flat, degenerate component).
    double volume6 = 0;
    Vec3 at = {0, 0, 0};
    for (int32_t f = 0; f < n_facets; ++f) {
      const Triangle& t = r.triangles[f];
      if (face_count.contains(SortedFaceKey(t[0], t[1], t[2]))) continue;
      const Vec3 &a = r.positions[t[0]], &b = r.positions[t[1]], &c = r.positions[t[2]];
      volume6 += Dot(a, Cross(b, c));
      at = a;
    }
    out.status = absl::InvalidArgumentError(absl::StrFormat(
        "region %d cannot be tetrahedralized: %d of its %d surface triangles bound no "
        "tetrahedron (near (%.4g, %.4g, %.4g) mm, enclosing %.3g mm^3)",
        r.label, n_facets - boundary, n_facets, at[0], at[1], at[2], volume6 / 6));
    return out;
  }
  for (const Tetrahedron& t : out.tets) {
    for (const auto& f : OutwardFaces(t)) {
      auto it = surface_face.find(SortedFaceKey(f[0], f[1], f[2]));
      if (it == surface_face.end() || face_count[it->first] != 1) continue;
      if (!SameOrientation(r.triangles[it->second], f[0], f[1], f[2])) {
        out.status = absl::InvalidArgumentError(absl::StrFormat(
            "region %d cannot be tetrahedralized: tetrahedra outside its surface (a cavity "
            "TetGen did not remove)",
            r.label));
        return out;
      }
    }
  }
  return out;
}

// The result through a pipe from a child process: status code, message, interior points,
// tetrahedra.
void WriteAll(int fd, const void* data, size_t n) {
  const char* p = static_cast<const char*>(data);
  while (n > 0) {
    const ssize_t w = write(fd, p, n);
    if (w < 0 && errno == EINTR) continue;
    if (w <= 0) _exit(3);
    p += w;
    n -= static_cast<size_t>(w);
  }
}

void SendRegionTets(int fd, const RegionTets& m) {
  const int32_t code = static_cast<int32_t>(m.status.code());
  const std::string message(m.status.message());
  const uint64_t sizes[3] = {message.size(), m.interior_points.size(), m.tets.size()};
  WriteAll(fd, &code, sizeof code);
  WriteAll(fd, sizes, sizeof sizes);
  WriteAll(fd, message.data(), message.size());
  WriteAll(fd, m.interior_points.data(), m.interior_points.size() * sizeof(Vec3));
  WriteAll(fd, m.tets.data(), m.tets.size() * sizeof(Tetrahedron));
}

// Reads the child's whole output; false when it is cut short.
bool ReceiveRegionTets(const std::string& bytes, RegionTets* m) {
  int32_t code;
  uint64_t sizes[3];
  if (bytes.size() < sizeof code + sizeof sizes) return false;
  std::memcpy(&code, bytes.data(), sizeof code);
  std::memcpy(sizes, bytes.data() + sizeof code, sizeof sizes);
  const size_t head = sizeof code + sizeof sizes;
  if (sizes[1] > bytes.size() || sizes[2] > bytes.size() ||
      bytes.size() != head + sizes[0] + sizes[1] * sizeof(Vec3) + sizes[2] * sizeof(Tetrahedron)) {
    return false;
  }
  const char* p = bytes.data() + head;
  m->status = absl::Status(static_cast<absl::StatusCode>(code), std::string(p, sizes[0]));
  p += sizes[0];
  m->interior_points.resize(sizes[1]);
  // (memcpy with an empty vector's null data is undefined, even for no bytes)
  if (sizes[1] > 0) std::memcpy(m->interior_points.data(), p, sizes[1] * sizeof(Vec3));
  p += sizes[1] * sizeof(Vec3);
  m->tets.resize(sizes[2]);
  if (sizes[2] > 0) std::memcpy(m->tets.data(), p, sizes[2] * sizeof(Tetrahedron));
  return true;
}

// One try in a child process of its own: TetGen 1.5 aborts on its internal assertions (seen on
// lattice-aligned input in its refinement), which must not take the program down. The child
// shares the parent's memory copy-on-write, runs only TetGen and this file's code, and _exits.
struct Child {
  pid_t pid = -1;
  int fd = -1;  // the read end of its pipe
  size_t region = 0, attempt = 0;
  std::string bytes;  // what it has sent so far
};


// In a child, before TetGen: the heap it allocates from on transparent huge pages (2 MiB; the
// system's setting is usually "madvise", so only memory asked for gets them). A region's
// TetGen and sliver pass touch a few hundred MiB of memory in small pieces: on 4 KiB pages
// that is a page fault per page (a copy of the parent's page where its free memory is reused)
// and many TLB misses (measured on the 128 mouse's regions through the mesher: 92 k faults,
// about a sixth of the CPU time). In glibc's main heap (the child has one thread): the free
// memory the parent left there is given back (malloc_trim: then it comes back as fresh
// pages), malloc keeps blocks up to 32 MiB in the heap, grows it 256 MiB at a time and never
// shrinks it; it is made to grow once, and the whole heap is marked MADV_HUGEPAGE (advice
// only: where the kernel has no huge page, or a 2 MiB range still holds the parent's data, it
// uses small ones). A thread's own arena (the server's workers) is left as it is. Where the
// memory comes from does not change what is computed.
void HeapOnHugePages() {
#if defined(__GLIBC__)
  if (kSanitizedAllocator) return;
  constexpr size_t kMiB = size_t{1} << 20;
  constexpr size_t kBlock = 30 * kMiB, kPad = 256 * kMiB, kHuge = 2 * kMiB;
  constexpr int kMaxBlocks = 16;
  // The main heap's start, from the process's map.
  uintptr_t heap = 0;
  if (FILE* maps = fopen("/proc/self/maps", "r")) {
    char line[512];
    while (fgets(line, sizeof line, maps) != nullptr) {
      if (strstr(line, "[heap]") != nullptr) {
        heap = static_cast<uintptr_t>(strtoull(line, nullptr, 16));
        break;
      }
    }
    fclose(maps);
  }
  if (heap == 0) return;
  mallopt(M_MMAP_THRESHOLD, 32 * kMiB);
  mallopt(M_TRIM_THRESHOLD, 1 << 30);
  mallopt(M_TOP_PAD, kPad);
  malloc_trim(0);
  const uintptr_t brk_before = reinterpret_cast<uintptr_t>(sbrk(0));
  void* blocks[kMaxBlocks];
  int n = 0;
  bool in_heap = true;
  while (n < kMaxBlocks && in_heap) {
    blocks[n] = malloc(kBlock);
    if (blocks[n] == nullptr) break;
    const uintptr_t b = reinterpret_cast<uintptr_t>(blocks[n++]);
    in_heap = b >= heap && b < reinterpret_cast<uintptr_t>(sbrk(0));
    if (reinterpret_cast<uintptr_t>(sbrk(0)) != brk_before) break;
  }
  const uintptr_t brk_after = reinterpret_cast<uintptr_t>(sbrk(0));
  while (n > 0) free(blocks[--n]);
  if (!in_heap || brk_after == brk_before) return;  // not the main heap, or it did not grow
  const uintptr_t start = (heap + kHuge - 1) & ~(kHuge - 1);
  if (brk_after > start) madvise(reinterpret_cast<void*>(start), brk_after - start, MADV_HUGEPAGE);
#endif
}

// Forks the child for `attempt` on `r`; an error status when it cannot start.
absl::Status StartTry(const RegionSurface& r, const FeMeshOptions& options, const Attempt& attempt,
                      Child* child) {
  int fds[2];
  if (pipe2(fds, O_CLOEXEC) != 0) {
    return absl::InternalError("cannot make a pipe for TetGen's process");
  }
  const pid_t pid = fork();
  if (pid < 0) {
    close(fds[0]);
    close(fds[1]);
    return absl::ResourceExhaustedError("cannot start TetGen's process");
  }
  if (pid == 0) {
    close(fds[0]);
    // TetGen's messages (its assertions') are not the program's.
    const int null = open("/dev/null", O_WRONLY);
    if (null >= 0) {
      dup2(null, STDOUT_FILENO);
      dup2(null, STDERR_FILENO);
    }
    HeapOnHugePages();
    SendRegionTets(fds[1], TetrahedralizeRegion(r, options, attempt));
    close(fds[1]);
    _exit(0);
  }
  close(fds[1]);
  child->pid = pid;
  child->fd = fds[0];
  return absl::OkStatus();
}

// After the child's end of the pipe closed: reaps it and reads its result.
RegionTets FinishTry(Child& c, const RegionSurface& r) {
  close(c.fd);
  c.fd = -1;
  RegionTets out;
  int wstatus = 0;
  while (waitpid(c.pid, &wstatus, 0) < 0 && errno == EINTR) {
  }
  if (WIFSIGNALED(wstatus)) {
    out.status = absl::InvalidArgumentError(absl::StrFormat(
        "region %d cannot be tetrahedralized: TetGen stopped on signal %d (an internal "
        "assertion)",
        r.label, WTERMSIG(wstatus)));
    return out;
  }
  if (!WIFEXITED(wstatus) || WEXITSTATUS(wstatus) != 0 || !ReceiveRegionTets(c.bytes, &out)) {
    out = RegionTets();
    out.status = absl::InternalError(
        absl::StrFormat("region %d: TetGen's process ended without its result", r.label));
  }
  return out;
}

// Every region meshed, `processes` children at a time, in `order`: for each, the quality asked
// for, then the same with -Y/2, then looser bounds, then none, until TetGen gets through (the
// first try's error when none does). The children are all forked from this one thread, which
// does nothing else meanwhile but read their pipes: a fork copies a process whose other threads
// may hold locks (an allocator's: AddressSanitizer's, unlike glibc's malloc, is not made safe
// across fork), and a child that needs such a lock waits forever; forking from worker threads, as
// this file once did, hung the FE tests under ASan whenever one worker forked while another
// allocated. The result does not depend on `processes`.
std::vector<RegionTets> MeshRegions(const std::vector<RegionSurface>& regions,
                                    const std::vector<int64_t>& order, const FeMeshOptions& options,
                                    int processes) {
  const Attempt attempts[] = {
      {true, options.radius_edge_ratio, options.min_dihedral_deg, 1},
      {true, options.radius_edge_ratio, options.min_dihedral_deg, 2},
      {true, options.radius_edge_ratio * 1.1, options.min_dihedral_deg * 0.5, 1},
      {false, 0, 0, 1},
  };
  std::vector<RegionTets> meshed(regions.size()), first(regions.size());
  std::deque<std::pair<size_t, size_t>> todo;  // (region, attempt); retries go first
  for (int64_t i : order) todo.emplace_back(static_cast<size_t>(i), 0);
  std::vector<Child> running;
  std::vector<pollfd> polls;
  char buffer[1 << 16];
  // A try's result: final, or the next try queued.
  auto settle = [&](size_t region, size_t attempt, RegionTets m) {
    if (m.status.ok() || m.status.code() != absl::StatusCode::kInvalidArgument) {
      meshed[region] = std::move(m);
      return;
    }
    if (attempt == 0) first[region] = std::move(m);
    if (attempt + 1 < std::size(attempts)) {
      todo.emplace_front(region, attempt + 1);
    } else {
      meshed[region] = std::move(first[region]);
    }
  };
  while (!todo.empty() || !running.empty()) {
    while (running.size() < static_cast<size_t>(processes) && !todo.empty()) {
      const auto [region, attempt] = todo.front();
      todo.pop_front();
      Child c;
      c.region = region;
      c.attempt = attempt;
      if (absl::Status s = StartTry(regions[region], options, attempts[attempt], &c); !s.ok()) {
        meshed[region].status = s;
        continue;
      }
      running.push_back(std::move(c));
    }
    if (running.empty()) continue;
    polls.resize(running.size());
    for (size_t k = 0; k < running.size(); ++k) polls[k] = {running[k].fd, POLLIN, 0};
    if (poll(polls.data(), polls.size(), -1) < 0) {
      if (errno == EINTR) continue;
      // Cannot happen with valid descriptors; read them in turn (blocking) instead.
      for (pollfd& p : polls) p.revents = POLLIN;
    }
    for (size_t k = running.size(); k-- > 0;) {
      if (polls[k].revents == 0) continue;
      Child& c = running[k];
      const ssize_t n = read(c.fd, buffer, sizeof buffer);
      if (n < 0 && errno == EINTR) continue;
      if (n > 0) {
        c.bytes.append(buffer, static_cast<size_t>(n));
        continue;
      }
      RegionTets m = FinishTry(c, regions[c.region]);
      const size_t region = c.region, attempt = c.attempt;
      running.erase(running.begin() + static_cast<std::ptrdiff_t>(k));
      settle(region, attempt, std::move(m));
    }
  }
  return meshed;
}

// Each region's mesh fills its own surface exactly (checked per region); the regions must also
// meet only along their interfaces: every listed face bounds one tetrahedron per meshed side,
// each on the side its labels say, and no other face of surface vertices only bounds more than
// two. Fails when two regions' meshes overlap (their surfaces cross each other).
absl::Status CheckRegionsMeet(const VolumeMesh& mesh, int32_t n_surface_vertices) {
  struct Side {
    int32_t count = 0;
    int32_t region[3] = {0, 0, 0};
    bool outward[3] = {false, false, false};  // the tetrahedron's outward face has key order
  };
  FaceMap<Side> faces;
  for (size_t t = 0; t < mesh.tets.size(); ++t) {
    const Tetrahedron& v = mesh.tets[t];
    for (const auto& f : OutwardFaces(v)) {
      if (f[0] >= n_surface_vertices || f[1] >= n_surface_vertices || f[2] >= n_surface_vertices) {
        continue;
      }
      const FaceKey key = SortedFaceKey(f[0], f[1], f[2]);
      Side& side = faces[key];
      if (side.count < 3) {
        side.region[side.count] = mesh.tet_regions[t];
        side.outward[side.count] = SameOrientation({key[0], key[1], key[2]}, f[0], f[1], f[2]);
      }
      ++side.count;
    }
  }
  auto overlap = [&](int32_t a, int32_t b, const FaceKey& key) {
    const Vec3& p = mesh.positions[key[0]];
    return absl::InvalidArgumentError(absl::StrFormat(
        "regions %d and %d cannot be tetrahedralized together: their meshes overlap near "
        "(%.4g, %.4g, %.4g) mm (their surfaces cross there)",
        std::min(a, b), std::max(a, b), p[0], p[1], p[2]));
  };
  for (size_t f = 0; f < mesh.face_triangles.size(); ++f) {
    const Triangle& t = mesh.face_triangles[f];
    const FaceKey key = SortedFaceKey(t[0], t[1], t[2]);
    auto it = faces.find(key);
    if (it == faces.end()) continue;  // an internal error the per-region check rules out
    const Side& side = it->second;
    const bool key_is_triangle = SameOrientation(t, key[0], key[1], key[2]);
    for (int k = 0; k < std::min(side.count, 3); ++k) {
      // Outward along the triangle's normal: the tetrahedron is in labels[0].
      const bool along = side.outward[k] == key_is_triangle;
      const int32_t expected = mesh.face_triangle_labels[f][along ? 0 : 1];
      if (side.region[k] != expected) return overlap(side.region[k], expected, key);
    }
    if (side.count > 2) return overlap(side.region[0], side.region[1], key);
  }
  for (const auto& [key, side] : faces) {
    if (side.count > 2) return overlap(side.region[0], side.region[2], key);
  }
  return absl::OkStatus();
}

}  // namespace

absl::StatusOr<VolumeMesh> TetrahedralizeInterfaceMesh(const InterfaceMesh& surface,
                                                       const FeMeshOptions& options) {
  if (!(options.radius_edge_ratio >= 1.0)) {
    return absl::InvalidArgumentError("the FE quality bound (radius-edge ratio) must be >= 1");
  }
  if (!(options.max_edge_mm >= 0)) {
    return absl::InvalidArgumentError("the FE largest edge must be a positive length in mm");
  }
  if (!(options.min_dihedral_deg >= 0 && options.min_dihedral_deg < 70)) {
    return absl::InvalidArgumentError("the FE dihedral bound must be in [0, 70) degrees");
  }
  const absl::flat_hash_set<int32_t> excluded(options.exclude.begin(), options.exclude.end());
  std::vector<RegionSurface> all = ExtractRegionSurfaces(surface);
  std::vector<RegionSurface> regions;
  for (RegionSurface& r : all) {
    if (!excluded.contains(r.label) && !r.triangles.empty()) regions.push_back(std::move(r));
  }
  // Largest regions first, so that the processes finish together; results kept by region.
  std::vector<int64_t> order(regions.size());
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(), [&](int64_t a, int64_t b) {
    return regions[a].triangles.size() > regions[b].triangles.size();
  });
  const int processes =
      std::max(1, std::min<int>(ResolveThreadCount(options.threads), regions.size()));
  const std::vector<RegionTets> meshed = MeshRegions(regions, order, options, processes);
  for (const RegionTets& m : meshed) {
    if (!m.status.ok()) return m.status;
  }

  VolumeMesh mesh;
  // The surface vertices that bound a meshed region, in the surface's order.
  std::vector<int32_t> global(surface.num_vertices(), -1);
  std::vector<uint8_t> kept_face(surface.num_triangles(), 0);
  for (size_t f = 0; f < surface.num_triangles(); ++f) {
    const LabelPair& l = surface.labels[f];
    const auto meshed_label = [&](int32_t label) {
      return label != -1 && !excluded.contains(label);
    };
    if (!meshed_label(l[0]) && !meshed_label(l[1])) continue;
    kept_face[f] = 1;
    for (int32_t v : surface.triangles[f]) global[v] = 0;
  }
  size_t n_vertices = 0;
  for (int32_t& g : global) {
    if (g == 0) g = static_cast<int32_t>(n_vertices++);
  }
  const int32_t n_surface_vertices = static_cast<int32_t>(n_vertices);
  size_t n_tets = 0, n_faces = 0;
  for (const RegionTets& m : meshed) {
    n_vertices += m.interior_points.size();
    n_tets += m.tets.size();
  }
  for (uint8_t k : kept_face) n_faces += k;
  mesh.positions.resize(n_vertices);
  for (size_t v = 0; v < surface.num_vertices(); ++v) {
    if (global[v] >= 0) mesh.positions[global[v]] = surface.positions[v];
  }
  mesh.tets.resize(n_tets);
  mesh.tet_regions.resize(n_tets);
  size_t next_vertex = n_vertices, next_tet = 0;
  for (const RegionTets& m : meshed) next_vertex -= m.interior_points.size();
  for (size_t i = 0; i < regions.size(); ++i) {
    const RegionSurface& r = regions[i];
    const RegionTets& m = meshed[i];
    const int32_t n_surface = static_cast<int32_t>(r.positions.size());
    const int32_t first_interior = static_cast<int32_t>(next_vertex);
    for (const Vec3& p : m.interior_points) mesh.positions[next_vertex++] = p;
    for (const Tetrahedron& t : m.tets) {
      Tetrahedron g;
      for (int k = 0; k < 4; ++k) {
        g[k] =
            t[k] < n_surface ? global[r.source_vertex[t[k]]] : first_interior + (t[k] - n_surface);
      }
      mesh.tets[next_tet] = g;
      mesh.tet_regions[next_tet++] = r.label;
    }
  }
  mesh.face_triangles.resize(n_faces);
  mesh.face_triangle_labels.resize(n_faces);
  size_t next_face = 0;
  for (size_t f = 0; f < surface.num_triangles(); ++f) {
    if (!kept_face[f]) continue;
    const Triangle& t = surface.triangles[f];
    mesh.face_triangles[next_face] = {global[t[0]], global[t[1]], global[t[2]]};
    mesh.face_triangle_labels[next_face++] = surface.labels[f];
  }
  if (absl::Status s = CheckRegionsMeet(mesh, n_surface_vertices); !s.ok()) return s;
  return mesh;
}

}  // namespace mmt
