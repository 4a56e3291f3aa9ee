#include "core/refine/surface_smoothing.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <functional>
#include <limits>
#include <type_traits>
#include <vector>

#if defined(__SSE2__)
#include <emmintrin.h>
#endif

#include "absl/base/attributes.h"
#include "absl/container/flat_hash_map.h"
#include "core/grid/grid_transform.h"
#include "core/refine/box_pair_grid.h"
#include "core/refine/fan_embedding.h"
#include "core/refine/surface_topology.h"
#include "core/refine/triangle_grid.h"
#include "core/refine/triangle_intersection.h"
#include "core/refine/windowed_sinc.h"
#include "core/status_macros.h"
#include "core/thread_pool.h"
#include "core/vec3.h"

namespace mmt {
namespace {

// planes.Project(m, mask) for a nonzero mask, with the commonest case inline: the planes of
// one axis (a box face), m - (m . u) u, the same operations as BoxPlanes::Project's.
inline Vec3 ProjectOnBox(const BoxPlanes& planes, const Vec3& m, uint8_t mask) {
  const int axis = (mask & 0x3) == mask    ? 0
                   : (mask & 0xc) == mask  ? 1
                   : (mask & 0x30) == mask ? 2
                                           : -1;
  if (axis < 0) return planes.Project(m, mask);
  const Vec3& u = planes.normal[axis];
  const double k = Dot(m, u);
  return {m[0] - k * u[0], m[1] - k * u[1], m[2] - k * u[2]};
}

// Four float lanes of which x, y and z count, for the sinc recursion's float deltas (12 bytes a
// vertex). Lane-wise IEEE float operations: the same bits with SSE2 and without.
#if defined(__SSE2__)
using F4 = __m128;
inline F4 F4Add(F4 a, F4 b) { return _mm_add_ps(a, b); }
inline F4 F4Sub(F4 a, F4 b) { return _mm_sub_ps(a, b); }
inline F4 F4Mul(F4 a, F4 b) { return _mm_mul_ps(a, b); }
inline F4 F4Splat(float a) { return _mm_set1_ps(a); }
// p[0..2] in lanes 0..2; lane 3 is p[3], the next element's x (the arrays hold one spare
// element at the end), never stored nor read back. Only for arrays no thread writes meanwhile
// (the next element may be another thread's); F4LoadExact3 reads the 12 bytes alone.
inline F4 F4Load3(const float* p) { return _mm_loadu_ps(p); }
inline F4 F4LoadExact3(const float* p) {
  return _mm_movelh_ps(_mm_loadl_pi(_mm_setzero_ps(), reinterpret_cast<const __m64*>(p)),
                       _mm_load_ss(p + 2));
}
inline void F4Store3(F4 a, float* p) {
  _mm_storel_pi(reinterpret_cast<__m64*>(p), a);
  _mm_store_ss(p + 2, _mm_movehl_ps(a, a));
}
inline float F4Z(F4 a) { return _mm_cvtss_f32(_mm_movehl_ps(a, a)); }
#else
struct F4 {
  float v[4];
};
inline F4 F4Add(F4 a, F4 b) { return {a.v[0] + b.v[0], a.v[1] + b.v[1], a.v[2] + b.v[2], 0}; }
inline F4 F4Sub(F4 a, F4 b) { return {a.v[0] - b.v[0], a.v[1] - b.v[1], a.v[2] - b.v[2], 0}; }
inline F4 F4Mul(F4 a, F4 b) { return {a.v[0] * b.v[0], a.v[1] * b.v[1], a.v[2] * b.v[2], 0}; }
inline F4 F4Splat(float a) { return {a, a, a, a}; }
inline F4 F4Load3(const float* p) { return {p[0], p[1], p[2], 0}; }
inline F4 F4LoadExact3(const float* p) { return {p[0], p[1], p[2], 0}; }
inline void F4Store3(F4 a, float* p) {
  p[0] = a.v[0];
  p[1] = a.v[1];
  p[2] = a.v[2];
}
inline float F4Z(F4 a) { return a.v[2]; }
#endif
inline Vec3 F4ToVec3(F4 a) {
  alignas(16) float f[4];
#if defined(__SSE2__)
  _mm_store_ps(f, a);
#else
  std::memcpy(f, a.v, sizeof(f));
#endif
  return {f[0], f[1], f[2]};
}
inline F4 Vec3ToF4(const Vec3& a) {
  const float f[4] = {static_cast<float>(a[0]), static_cast<float>(a[1]),
                      static_cast<float>(a[2]), 0.0f};
#if defined(__SSE2__)
  return _mm_loadu_ps(f);
#else
  return {f[0], f[1], f[2], 0};
#endif
}

// m - (m . u) u, u's fourth lane 0 (m's fourth lane finite): the dot product as (m0 u0 + m2
// u2) + (m1 u1 + m3 u3).
inline F4 F4RemoveAlong(F4 m, F4 u) {
#if defined(__SSE2__)
  const F4 p = _mm_mul_ps(m, u);
  const F4 t = _mm_add_ps(p, _mm_movehl_ps(p, p));
  const F4 k = _mm_add_ss(t, _mm_shuffle_ps(t, t, _MM_SHUFFLE(1, 1, 1, 1)));
  return _mm_sub_ps(m, _mm_mul_ps(_mm_shuffle_ps(k, k, 0), u));
#else
  const float k = (m.v[0] * u.v[0] + m.v[2] * u.v[2]) + (m.v[1] * u.v[1] + m.v[3] * u.v[3]);
  return {m.v[0] - k * u.v[0], m.v[1] - k * u.v[1], m.v[2] - k * u.v[2], 0};
#endif
}

// The sum of p[offsets[k]..] over k < n in float, lanes as F4Load3's: even k and odd k in
// two chains, each in order of k, then added (a fixed order per vertex).
inline F4 SumOfNeighbours(const float* p, const int32_t* offsets, int n) {
  F4 even = F4Splat(0), odd = F4Splat(0);
  int k = 0;
  for (; k + 1 < n; k += 2) {
    even = F4Add(even, F4Load3(p + offsets[k]));
    odd = F4Add(odd, F4Load3(p + offsets[k + 1]));
  }
  if (k < n) even = F4Add(even, F4Load3(p + offsets[k]));
  return F4Add(even, odd);
}

// Whether triangles p and q, with no common vertex and area vectors (p1 - p0) x (p2 - p0) np
// and nq, lie apart across an edge: for some edge of either, the plane through it normal to
// its triangle has that triangle on one side and the other triangle beyond it by more than
// 64 tolerance (longest edge of the two) / (the edge's length), far outside the tolerance
// band of TrianglesIntersect's projected orientations. Then they do not meet, and the exact
// test would say so: a sufficient test for coplanar and nearly coplanar neighbours, which the
// planes of the triangles do not separate. Triangles the exact test calls degenerate (and
// refuses) never pass.
bool ApartAcrossAnEdge(const std::array<Vec3, 3>& p, const Vec3& np, const std::array<Vec3, 3>& q,
                       const Vec3& nq, double tolerance) {
  auto longest2 = [](const std::array<Vec3, 3>& t) {
    const Vec3 u = Sub(t[1], t[0]), w = Sub(t[2], t[0]), z = Sub(t[2], t[1]);
    return std::max({Dot(u, u), Dot(w, w), Dot(z, z)});
  };
  const double lp = longest2(p), lq = longest2(q);
  const double tol2 = tolerance * tolerance;
  if (!(Dot(np, np) > tol2 * lp) || !(Dot(nq, nq) > tol2 * lq)) return false;
  const double band = 64 * tolerance * std::sqrt(std::max(lp, lq));
  // The edge i -> i + 1 of t, its inward normal in t's plane u = n x edge (|u| = |n| |edge|):
  // the other triangle's vertices below -band |n| along u.
  auto across = [band](const std::array<Vec3, 3>& t, const Vec3& n,
                       const std::array<Vec3, 3>& other) {
    const double limit = -band * Norm(n);
    for (int i = 0; i < 3; ++i) {
      const Vec3& o = t[i];
      const Vec3 u = Cross(n, Sub(t[i == 2 ? 0 : i + 1], o));
      if (Dot(u, Sub(other[0], o)) < limit && Dot(u, Sub(other[1], o)) < limit &&
          Dot(u, Sub(other[2], o)) < limit)
        return true;
    }
    return false;
  };
  return across(p, np, q) || across(q, nq, p);
}

// Cells in this library's convention, as tetrahedra (for their volumes).
constexpr int kPyramidTets[2][4] = {{0, 1, 2, 4}, {0, 2, 3, 4}};
constexpr int kPrismTets[3][4] = {{0, 1, 2, 3}, {1, 2, 3, 4}, {2, 3, 4, 5}};

// Vertices of both meshes in one numbering: the surface's, then the volume's own.
struct Vertices {
  std::vector<Vec3> position;
  std::vector<uint8_t> box;
  // Neighbours whose mean the vertex moves towards (CSR); empty for fixed vertices.
  std::vector<int32_t> start, neighbours;
  std::vector<int32_t> volume_of;    // unified -> volume vertex, or -1
  std::vector<int32_t> from_volume;  // volume vertex -> unified
};

struct Cell {
  const int32_t* v;  // volume vertex ids
  int n;             // 4, 5 or 6
};

// 6 x the smallest volume of the cell's tetrahedra, positions through `pos`.
template <typename Pos>
double MinTet6(const int32_t* v, int n, Pos pos) {
  auto tet = [&](int a, int b, int c, int d) {
    const Vec3 p = pos(v[a]);
    return Dot(Cross(Sub(pos(v[b]), p), Sub(pos(v[c]), p)), Sub(pos(v[d]), p));
  };
  if (n == 4) return tet(0, 1, 2, 3);
  double m = 1e300;
  if (n == 5) {
    for (const auto& t : kPyramidTets) m = std::min(m, tet(t[0], t[1], t[2], t[3]));
  } else {
    for (const auto& t : kPrismTets) m = std::min(m, tet(t[0], t[1], t[2], t[3]));
  }
  return m;
}

// Increasing lists of ids per vertex (the cells around each vertex), delta-coded as varints
// (7 bits a byte, high bit: more follows): cells made in lattice order lie close in id, so
// about 1.5 bytes an entry instead of 4. Built in two passes over the (vertex, id) pairs,
// which must come in increasing id order.
class CompactLists {
 public:
  // for_each_pair(f) calls f(vertex, id) for every pair, ids non-decreasing.
  template <typename ForEachPair>
  void Build(size_t vertices, ForEachPair&& for_each_pair) {
    offset_.assign(vertices + 1, 0);
    std::vector<int32_t> last(vertices, 0);
    for_each_pair([&](int32_t v, int32_t id) {
      offset_[v + 1] += Bytes(static_cast<uint32_t>(id - last[v]));
      last[v] = id;
    });
    for (size_t v = 0; v < vertices; ++v) offset_[v + 1] += offset_[v];
    bytes_.resize(offset_[vertices]);
    std::fill(last.begin(), last.end(), 0);
    std::vector<int64_t> at(offset_.begin(), offset_.end() - 1);
    for_each_pair([&](int32_t v, int32_t id) {
      uint32_t delta = static_cast<uint32_t>(id - last[v]);
      last[v] = id;
      int64_t& p = at[v];
      while (delta >= 0x80) {
        bytes_[p++] = static_cast<uint8_t>(delta | 0x80);
        delta >>= 7;
      }
      bytes_[p++] = static_cast<uint8_t>(delta);
    });
  }
  // Calls f(id) for vertex v's ids, in increasing order.
  template <typename F>
  void ForEach(size_t v, F&& f) const {
    const uint8_t* p = bytes_.data() + offset_[v];
    const uint8_t* end = bytes_.data() + offset_[v + 1];
    int32_t id = 0;
    while (p < end) {
      uint32_t delta = 0;
      int shift = 0;
      for (;; shift += 7) {
        const uint8_t b = *p++;
        delta |= static_cast<uint32_t>(b & 0x7f) << shift;
        if (b < 0x80) break;
      }
      id += static_cast<int32_t>(delta);
      f(id);
    }
  }

 private:
  static int Bytes(uint32_t x) {
    int n = 1;
    while (x >= 0x80) {
      x >>= 7;
      ++n;
    }
    return n;
  }
  std::vector<int64_t> offset_;
  std::vector<uint8_t> bytes_;
};

// The mesh's regions and interfaces, once: regions by label in increasing order, interfaces by
// (region of labels[0], region of labels[1] or -1 on the box) in increasing order, and each
// triangle's interface. Triangles come in runs of one label pair, so a one-entry cache spares
// nearly every search.
struct Interfaces {
  std::vector<int32_t> labels;                // region labels
  std::vector<std::array<int32_t, 2>> pairs;  // region indices; [1] == -1: the box
  std::vector<int32_t> of_triangle;           // per triangle: index into pairs
};
Interfaces MakeInterfaces(const InterfaceMesh& mesh) {
  Interfaces f;
  std::vector<LabelPair> distinct;
  LabelPair last{kOutsideLabel, kOutsideLabel};
  // Pairs compared by element (std::array's == goes through memcmp, a call per triangle).
  auto same = [](const LabelPair& a, const LabelPair& b) { return a[0] == b[0] && a[1] == b[1]; };
  for (const LabelPair& l : mesh.labels) {
    if (same(l, last)) continue;
    last = l;
    distinct.push_back(l);
  }
  std::sort(distinct.begin(), distinct.end());
  distinct.erase(std::unique(distinct.begin(), distinct.end()), distinct.end());
  for (const LabelPair& l : distinct) {
    f.labels.push_back(l[0]);
    if (l[1] != kOutsideLabel) f.labels.push_back(l[1]);
  }
  std::sort(f.labels.begin(), f.labels.end());
  f.labels.erase(std::unique(f.labels.begin(), f.labels.end()), f.labels.end());
  auto region = [&](int32_t label) -> int32_t {
    if (label == kOutsideLabel) return -1;
    return static_cast<int32_t>(std::lower_bound(f.labels.begin(), f.labels.end(), label) -
                                f.labels.begin());
  };
  for (const LabelPair& l : distinct) f.pairs.push_back({region(l[0]), region(l[1])});
  // distinct is sorted by label, and region() is increasing: pairs are sorted too.
  f.of_triangle.resize(mesh.num_triangles());
  int32_t cached = -1;
  for (size_t t = 0; t < mesh.num_triangles(); ++t) {
    const LabelPair& l = mesh.labels[t];
    if (cached < 0 || !same(distinct[cached], l)) {
      cached = static_cast<int32_t>(std::lower_bound(distinct.begin(), distinct.end(), l) -
                                    distinct.begin());
    }
    f.of_triangle[t] = cached;
  }
  return f;
}

// Each region's enclosed volume (mm^3, about the first vertex), by region index.
template <typename Positions>
std::vector<double> MeasureRegionVolumes(const InterfaceMesh& mesh, const Interfaces& f,
                                         const Positions& pos) {
  std::vector<double> by_pair(f.pairs.size(), 0.0), volume(f.labels.size(), 0.0);
  if (mesh.num_vertices() == 0) return volume;
  const Vec3 o = pos[0];
  for (size_t t = 0; t < mesh.num_triangles(); ++t) {
    const Triangle& tri = mesh.triangles[t];
    by_pair[f.of_triangle[t]] +=
        Dot(Sub(pos[tri[0]], o), Cross(Sub(pos[tri[1]], o), Sub(pos[tri[2]], o)));
  }
  // The normal points out of labels[0], into labels[1].
  for (size_t i = 0; i < f.pairs.size(); ++i) {
    volume[f.pairs[i][0]] += by_pair[i] / 6;
    if (f.pairs[i][1] >= 0) volume[f.pairs[i][1]] -= by_pair[i] / 6;
  }
  return volume;
}

// Adds to d the moves that give every region of `mesh` (at `pos`) back its volume in
// `target`, to first order (see the caller); nothing for vertices that are not patch vertices.
template <typename Positions>
void RestoreVolumes(const InterfaceMesh& mesh, const SurfaceTopology& topology, const Interfaces& f,
                    const std::vector<double>& target, const Positions& pos,
                    const BoxPlanes& planes, WorkerTeam* team, std::vector<Vec3>* d) {
  const size_t nr = f.labels.size();
  if (nr < 2) return;
  const std::vector<double> now = MeasureRegionVolumes(mesh, f, pos);
  // Patch vertex u's interface (-1: not a patch vertex of one between two regions) and the sum
  // of the cross products of its triangles' edges (twice their area-weighted normals).
  const size_t ns = mesh.num_vertices();
  auto interface_of = [&](size_t u) -> int32_t {
    if (topology.role[u] != VertexRole::kPatch) return -1;
    const int32_t s = topology.triangles_around.start[u];
    if (s == topology.triangles_around.start[u + 1]) return -1;
    const int32_t pair = f.of_triangle[topology.triangles_around.triangles[s]];
    return f.pairs[pair][1] < 0 ? -1 : pair;
  };
  auto normal_sum = [&](size_t u) {
    Vec3 n{0, 0, 0};
    for (int32_t k = topology.triangles_around.start[u]; k < topology.triangles_around.start[u + 1];
         ++k) {
      const Triangle& tri = mesh.triangles[topology.triangles_around.triangles[k]];
      n = Add(n, Cross(Sub(pos[tri[1]], pos[tri[0]]), Sub(pos[tri[2]], pos[tri[0]])));
    }
    return n;
  };
  // Each interface's effective area, d(volume) / d(offset): moving patch vertex u by t along
  // its unit normal changes the enclosed volume by t |sum of its triangles' area normals| / 3
  // (the volume's gradient at u is that sum / 3), so curve and corner vertices, which stay,
  // and the fans' curvature count as they do. With the whole area instead, each restoration
  // fell 10-20 % short on thin structures and needed rounds more.
  // The normal sums once (in parallel: each vertex its own), the areas then summed in vertex
  // order.
  constexpr int64_t kBlock = 8192;
  const int64_t blocks = (static_cast<int64_t>(ns) + kBlock - 1) / kBlock;
  std::vector<Vec3> normals(ns);
  team->Run(blocks, [&](int, int64_t b) {
    for (size_t u = b * kBlock; u < std::min<size_t>(ns, (b + 1) * kBlock); ++u) {
      if (interface_of(u) >= 0) normals[u] = normal_sum(u);
    }
  });
  std::vector<double> area(f.pairs.size(), 0.0);
  for (size_t u = 0; u < ns; ++u) {
    const int32_t i = interface_of(u);
    if (i >= 0) area[i] += Norm(normals[u]) / 6;
  }
  // L lambda = lack, by conjugate gradients (L is positive semi-definite; the lacks sum to
  // about zero when the box stays, and the regularization keeps it definite).
  std::vector<double> lack(nr), x(nr, 0.0), r(nr), p(nr), q(nr), diag(nr, 0.0);
  for (size_t i = 0; i < nr; ++i) lack[i] = target[i] - now[i];
  for (size_t i = 0; i < f.pairs.size(); ++i) {
    if (f.pairs[i][1] < 0) continue;
    diag[f.pairs[i][0]] += area[i];
    diag[f.pairs[i][1]] += area[i];
  }
  const double eps = 1e-9 * (*std::max_element(diag.begin(), diag.end()) + 1e-300);
  auto apply = [&](const std::vector<double>& v, std::vector<double>* out) {
    for (size_t i = 0; i < nr; ++i) (*out)[i] = (diag[i] + eps) * v[i];
    for (size_t i = 0; i < f.pairs.size(); ++i) {
      if (f.pairs[i][1] < 0) continue;
      (*out)[f.pairs[i][0]] -= area[i] * v[f.pairs[i][1]];
      (*out)[f.pairs[i][1]] -= area[i] * v[f.pairs[i][0]];
    }
  };
  r = lack;
  p = r;
  double rr = 0, rr0;
  for (double v : r) rr += v * v;
  rr0 = rr;
  for (size_t it = 0; it < 4 * nr + 20 && rr > 1e-28 * rr0 && rr > 0; ++it) {
    apply(p, &q);
    double pq = 0;
    for (size_t i = 0; i < nr; ++i) pq += p[i] * q[i];
    if (!(pq > 0)) break;
    const double alpha = rr / pq;
    double rr_next = 0;
    for (size_t i = 0; i < nr; ++i) {
      x[i] += alpha * p[i];
      r[i] -= alpha * q[i];
      rr_next += r[i] * r[i];
    }
    const double beta = rr_next / rr;
    rr = rr_next;
    for (size_t i = 0; i < nr; ++i) p[i] = r[i] + beta * p[i];
  }
  std::vector<double> offset(f.pairs.size(), 0.0);
  for (size_t i = 0; i < f.pairs.size(); ++i) {
    if (f.pairs[i][1] >= 0) offset[i] = x[f.pairs[i][0]] - x[f.pairs[i][1]];
  }
  // Patch vertices along their unit normal (area-weighted over their triangles, all of one
  // interface and orientation), projected onto their box planes. All moves are found before
  // any is added: `pos` may be read through d.
  // The moves, in place of the normal sums (each is read for its own vertex's move alone).
  team->Run(blocks, [&](int, int64_t b) {
    for (size_t u = b * kBlock; u < std::min<size_t>(ns, (b + 1) * kBlock); ++u) {
      const int32_t pair = interface_of(u);
      if (pair < 0) continue;
      const Vec3 n = normals[u];
      const double len = Norm(n);
      Vec3 m{0, 0, 0};
      if (len > 0) {
        // The normal points out of labels[0] (region a): a positive offset grows a.
        m = Scale(n, offset[pair] / len);
        if (topology.box[u] != 0) m = ProjectOnBox(planes, m, topology.box[u]);
      }
      normals[u] = m;
    }
  });
  team->Run(blocks, [&](int, int64_t b) {
    for (size_t u = b * kBlock; u < std::min<size_t>(ns, (b + 1) * kBlock); ++u) {
      if (interface_of(u) >= 0) (*d)[u] = Add((*d)[u], normals[u]);
    }
  });
}

}  // namespace

double MaxMoveMm(const SmoothingOptions& options, const VolumeGeometry& geometry) {
  if (options.max_move_mm > 0) return options.max_move_mm;  // +inf too
  if (options.max_move_mm < 0) return std::numeric_limits<double>::infinity();
  return kDefaultMaxMoveVoxels *
         *std::min_element(geometry.spacing.begin(), geometry.spacing.end());
}

absl::Status SmoothMeshes(const VolumeGeometry& geometry, const SmoothingOptions& options,
                          const ExecutionContext& context, InterfaceMesh* surface,
                          VolumeMesh* volume, SmoothingReport* report) {
  if (options.iterations <= 0) return absl::OkStatus();

  const int threads = std::max(1, options.threads);
  const size_t ns = surface->num_vertices();
  SurfaceTopology topology = AnalyseTopology(*surface, geometry.dims, threads);
  const BoxPlanes planes = MakeBoxPlanes(geometry);

  Vertices vx;
  vx.position.assign(surface->positions.begin(), surface->positions.end());
  vx.box = topology.box;
  vx.volume_of.assign(ns, -1);
  // The volume's vertices: those on the surface by grid point, the others appended.
  // Cells by index (tetrahedra, pyramids, prisms), read in place from the mesh.
  const size_t n_tets = volume != nullptr ? volume->tets.size() : 0;
  const size_t n_pyramids = volume != nullptr ? volume->pyramids.size() : 0;
  const size_t n_cells = volume != nullptr ? volume->num_cells() : 0;
  auto cell_at = [&](size_t c) -> Cell {
    if (c < n_tets) return Cell{volume->tets[c].data(), 4};
    if (c < n_tets + n_pyramids) return Cell{volume->pyramids[c - n_tets].data(), 5};
    return Cell{volume->prisms[c - n_tets - n_pyramids].data(), 6};
  };
  if (volume != nullptr) {
    absl::flat_hash_map<uint64_t, int32_t> surface_at;
    auto key = [](const GridPoint& g) {
      return (uint64_t{static_cast<uint32_t>(g.z)} << 42) ^
             (uint64_t{static_cast<uint32_t>(g.y)} << 21) ^ uint64_t { static_cast<uint32_t>(g.x) };
    };
    surface_at.reserve(ns);
    for (size_t v = 0; v < ns; ++v) surface_at[key(surface->grid[v])] = static_cast<int32_t>(v);
    vx.from_volume.resize(volume->num_vertices());
    size_t own = 0;  // volume-only vertices; counted first so that the arrays fit exactly
    for (size_t v = 0; v < volume->num_vertices(); ++v) {
      const auto it = surface_at.find(key(volume->grid[v]));
      if (it != surface_at.end()) {
        vx.from_volume[v] = it->second;
        vx.volume_of[it->second] = static_cast<int32_t>(v);
      } else {
        vx.from_volume[v] = -1;
        ++own;
      }
    }
    vx.position.reserve(ns + own);
    vx.box.reserve(ns + own);
    vx.volume_of.reserve(ns + own);
    for (size_t v = 0; v < volume->num_vertices(); ++v) {
      if (vx.from_volume[v] >= 0) continue;
      vx.from_volume[v] = static_cast<int32_t>(vx.position.size());
      vx.position.push_back(volume->positions[v]);
      vx.box.push_back(BoxMask(volume->grid[v], geometry.dims));
      vx.volume_of.push_back(static_cast<int32_t>(v));
    }
  }
  const size_t nu = vx.position.size();
  // The volume mesh's positions, when each is its grid point's map (as extracted), are dropped
  // until the end: vx holds them, and the start positions are the grid points' maps, bit for
  // bit. Every return puts them back (the smoothed ones, or on failure the start ones). (The
  // surface keeps its own: its vertex count is its positions'.)
  const GridTransform transform(geometry);
  auto all_from_grid = [&](const Buffer<Vec3>& p, const Buffer<GridPoint>& g) {
    if (g.size() != p.size()) return false;
    for (size_t i = 0; i < p.size(); ++i) {
      const Vec3 q = transform(g[i]);
      if (std::memcmp(&q, &p[i], sizeof(Vec3)) != 0) return false;
    }
    return true;
  };
  struct DroppedPositions {
    const GridTransform& transform;
    VolumeMesh* volume;
    bool volume_dropped = false;
    ~DroppedPositions() {  // only on failure: the start positions
      if (!volume_dropped) return;
      volume->positions.resize(volume->grid.size());
      for (size_t i = 0; i < volume->grid.size(); ++i) {
        volume->positions[i] = transform(volume->grid[i]);
      }
    }
  } dropped{transform, volume};
  if (volume != nullptr && all_from_grid(volume->positions, volume->grid)) {
    Buffer<Vec3>().swap(volume->positions);
    dropped.volume_dropped = true;
  }
  const size_t nt = surface->num_triangles();
  auto unified = [&](int32_t volume_vertex) { return vx.from_volume[volume_vertex]; };

  // Cells around each vertex (cell c, as element nt + c), to find the volume-only vertices'
  // neighbours and to check again only the cells whose corners moved back; the triangles
  // around surface vertices are the topology's. Sinc frees them for its recursion (which
  // holds the most besides) and builds them again for the checks.
  CompactLists cells_around;
  auto build_cells_around = [&] {
    if (volume == nullptr) return;
    cells_around.Build(nu, [&](auto&& f) {
      for (size_t c = 0; c < n_cells; ++c) {
        const Cell cell = cell_at(c);
        for (int k = 0; k < cell.n; ++k) f(unified(cell.v[k]), static_cast<int32_t>(c));
      }
    });
  };
  build_cells_around();

  // Neighbours. Surface vertices by role; volume-only vertices along the edges of their cells
  // (found through the elements around them: no per-vertex lists), sorted, each once.
  vx.start.assign(nu + 1, 0);
  {
    static constexpr int kTetEdges[6][2] = {{0, 1}, {0, 2}, {0, 3}, {1, 2}, {1, 3}, {2, 3}};
    static constexpr int kPyramidEdges[8][2] = {{0, 1}, {1, 2}, {2, 3}, {3, 0},
                                                {0, 4}, {1, 4}, {2, 4}, {3, 4}};
    static constexpr int kPrismEdges[9][2] = {{0, 1}, {1, 2}, {2, 0}, {3, 4}, {4, 5},
                                              {5, 3}, {0, 3}, {1, 4}, {2, 5}};
    // Volume-only vertex u's neighbours into `out` (cleared first).
    auto volume_neighbours = [&](size_t u, std::vector<int32_t>* out) {
      out->clear();
      cells_around.ForEach(u, [&](int32_t cell) {
        const Cell c = cell_at(static_cast<size_t>(cell));
        const int(*edges)[2] = c.n == 4 ? kTetEdges : c.n == 5 ? kPyramidEdges : kPrismEdges;
        const int ne = c.n == 4 ? 6 : c.n == 5 ? 8 : 9;
        for (int e = 0; e < ne; ++e) {
          const int32_t a = unified(c.v[edges[e][0]]), b = unified(c.v[edges[e][1]]);
          if (a == static_cast<int32_t>(u)) out->push_back(b);
          if (b == static_cast<int32_t>(u)) out->push_back(a);
        }
      });
      std::sort(out->begin(), out->end());
      out->erase(std::unique(out->begin(), out->end()), out->end());
    };
    std::vector<int32_t> volume_counts(nu - ns);
    ParallelFor(threads, (static_cast<int64_t>(nu - ns) + 65535) / 65536, [&](int, int64_t b) {
      std::vector<int32_t> scratch;
      for (size_t u = ns + b * 65536; u < std::min<size_t>(nu, ns + (b + 1) * 65536); ++u) {
        volume_neighbours(u, &scratch);
        volume_counts[u - ns] = static_cast<int32_t>(scratch.size());
      }
      return absl::OkStatus();
    }).IgnoreError();
    // Counts, then the lists in place (in parallel: each vertex writes its own range).
    auto count = [&](size_t u) -> int32_t {
      if (u >= ns) return volume_counts[u - ns];
      switch (topology.role[u]) {
        case VertexRole::kPatch:
          return topology.neighbour_start[u + 1] - topology.neighbour_start[u];
        case VertexRole::kCurve:
          return 2;
        case VertexRole::kCorner:
          return 0;
      }
      return 0;
    };
    for (size_t u = 0; u < nu; ++u) vx.start[u + 1] = vx.start[u] + count(u);
    vx.neighbours.resize(vx.start[nu]);
    ParallelFor(threads, (static_cast<int64_t>(nu) + 65535) / 65536, [&](int, int64_t b) {
      std::vector<int32_t> n;
      for (size_t u = b * 65536; u < std::min<size_t>(nu, (b + 1) * 65536); ++u) {
        int32_t* out = vx.neighbours.data() + vx.start[u];
        if (u >= ns) {
          volume_neighbours(u, &n);
          std::copy(n.begin(), n.end(), out);
        } else if (topology.role[u] == VertexRole::kPatch) {
          std::copy(topology.neighbours.begin() + topology.neighbour_start[u],
                    topology.neighbours.begin() + topology.neighbour_start[u + 1], out);
        } else if (topology.role[u] == VertexRole::kCurve) {
          out[0] = topology.curve_neighbours[u][0];
          out[1] = topology.curve_neighbours[u][1];
        }
      }
      return absl::OkStatus();
    }).IgnoreError();
  }

  // The surface neighbours are in vx now.
  std::vector<int32_t>().swap(topology.neighbours);
  std::vector<int32_t>().swap(topology.neighbour_start);
  std::vector<std::array<int32_t, 2>>().swap(topology.curve_neighbours);

  // What the steps must keep: each triangle's original orientation and a share of its area,
  // each cell's positive volume (a share of its original); measured at the start positions
  // once the checks begin (sinc: after its recursion, whose arrays are gone by then).
  std::vector<std::array<float, 3>> normal0;
  std::vector<float> area0, volume0;
  auto measure_start = [&] {
    normal0.resize(nt);
    area0.resize(nt);
    ParallelFor(threads, (static_cast<int64_t>(nt) + 65535) / 65536, [&](int, int64_t b) {
      for (size_t t = b * 65536; t < std::min<size_t>(nt, (b + 1) * 65536); ++t) {
        const Triangle& tri = surface->triangles[t];
        const Vec3 n = Cross(Sub(vx.position[tri[1]], vx.position[tri[0]]),
                             Sub(vx.position[tri[2]], vx.position[tri[0]]));
        const double len = std::sqrt(Dot(n, n));
        normal0[t] = {static_cast<float>(n[0] / len), static_cast<float>(n[1] / len),
                      static_cast<float>(n[2] / len)};
        area0[t] = static_cast<float>(len);
      }
      return absl::OkStatus();
    }).IgnoreError();
    volume0.resize(n_cells);
    for (size_t c = 0; c < n_cells; ++c) {
      const Cell cell = cell_at(c);
      volume0[c] = static_cast<float>(
          MinTet6(cell.v, cell.n, [&](int32_t v) { return vx.position[unified(v)]; }));
    }
  };

  // A step's move, and the share of it kept; both are sized once the checks begin (after
  // sinc's recursion, whose arrays are gone by then).
  std::vector<Vec3> d;
  std::vector<float> scale;
  // Where the step takes vertex u: position + scale x move, computed where read (no array).
  struct NextPositions {
    const std::vector<Vec3>& position;
    const std::vector<Vec3>& d;
    const std::vector<float>& scale;
    ABSL_ATTRIBUTE_ALWAYS_INLINE Vec3 operator[](size_t u) const {
      return Add(position[u], Scale(d[u], scale[u]));
    }
  };
  const NextPositions next{vx.position, d, scale};
  // Whether element e (a triangle, or cell e - nt) would be spoilt at the `next` positions.
  auto spoilt = [&](int64_t e) {
    if (e < static_cast<int64_t>(nt)) {
      const Triangle& tri = surface->triangles[e];
      const Vec3 p0 = next[tri[0]];
      const Vec3 n = Cross(Sub(next[tri[1]], p0), Sub(next[tri[2]], p0));
      const double along = n[0] * normal0[e][0] + n[1] * normal0[e][1] + n[2] * normal0[e][2];
      return !(along > 0.05 * area0[e]);  // flipped, or shrunk to a sliver of its area
    }
    const Cell cell = cell_at(static_cast<size_t>(e - nt));
    return !(MinTet6(cell.v, cell.n, [&](int32_t v) { return next[unified(v)]; }) >
             0.05 * volume0[e - nt]);
  };
  auto corners = [&](int64_t e, auto&& f) {
    if (e < static_cast<int64_t>(nt)) {
      for (int32_t v : surface->triangles[e]) f(v);
    } else {
      const Cell cell = cell_at(static_cast<size_t>(e - nt));
      for (int k = 0; k < cell.n; ++k) f(unified(cell.v[k]));
    }
  };
  WorkerTeam team(threads);
  constexpr int64_t kBlock = 8192;
  const int64_t vblocks = (static_cast<int64_t>(nu) + kBlock - 1) / kBlock;
  const int64_t ne = static_cast<int64_t>(nt + n_cells);
  const int64_t eblocks = (ne + kBlock - 1) / kBlock;
  std::vector<std::vector<int32_t>> block_offenders(eblocks);
  std::vector<int32_t> offenders, to_check;
  int64_t limited = 0;
  std::vector<int32_t> moved_back;  // vertices whose moves were scaled back
  const double max_move = MaxMoveMm(options, geometry);
  const bool bounded = std::isfinite(max_move);
  // Where every vertex began, for max_move: the meshes' positions, which stay as extracted
  // until the end (no copy), or their grid points' maps when dropped.
  auto start_of = [&](int64_t u) -> Vec3 {
    if (u < static_cast<int64_t>(ns)) {
      return surface->positions[u];
    }
    const int32_t v = vx.volume_of[u];
    return dropped.volume_dropped ? transform(volume->grid[v]) : volume->positions[v];
  };
  // Shortens move d[u] of vertex u (now at vx.position[u], scale 1) so that it ends within
  // max_move of its start. The ball is convex: any scaled-back move stays within it too.
  auto bound_move = [&](int64_t u) {
    if (bounded) {
      const Vec3 from = Sub(vx.position[u], start_of(u));
      const Vec3 to = Add(from, d[u]);
      const double len2 = Dot(to, to);
      if (len2 > max_move * max_move) {
        d[u] = Sub(Scale(to, max_move / std::sqrt(len2)), from);
      }
    }
  };
  // Scales back the moves d (next = position + d, scale 1) of the corners of elements they
  // would spoil, until none is: all elements in the first round, then those around a vertex
  // that moved back. Then makes `next` the positions.
  // Scales back by half (four times, then wholly) the moves of `offenders`, then checks the
  // elements around them again, until no element is spoilt; `offenders` ends empty.
  auto settle = [&](int round0) {
    for (int round = round0;; ++round) {
      std::sort(offenders.begin(), offenders.end());
      offenders.erase(std::unique(offenders.begin(), offenders.end()), offenders.end());
      // Halve for a few rounds, then give up on the vertex's move (the previous state is valid,
      // so this ends: every round with a spoilt element stops a vertex that still moves).
      bool any = false;
      for (int32_t u : offenders) {
        if (scale[u] == 0) continue;
        scale[u] = round < 4 ? scale[u] * 0.5f : 0.0f;
        moved_back.push_back(u);
        ++limited;
        any = true;
      }
      if (!any) break;
      to_check.clear();
      for (int32_t u : offenders) {
        if (u < static_cast<int32_t>(ns)) {
          const auto& around = topology.triangles_around;
          to_check.insert(to_check.end(), around.triangles.begin() + around.start[u],
                          around.triangles.begin() + around.start[u + 1]);
        }
        if (volume != nullptr) {
          cells_around.ForEach(
              u, [&](int32_t c) { to_check.push_back(static_cast<int32_t>(nt) + c); });
        }
      }
      std::sort(to_check.begin(), to_check.end());
      to_check.erase(std::unique(to_check.begin(), to_check.end()), to_check.end());
      offenders.clear();
      for (int32_t e : to_check) {
        if (spoilt(e)) corners(e, [&](int32_t v) { offenders.push_back(v); });
      }
    }
    offenders.clear();
  };
  // The corners of surface triangles (all, or those around `around`'s vertices) that meet
  // another triangle at the `next` positions other than in the vertices and edge they share,
  // into `offenders` (sorted, each once).
  const double tolerance = 1e-10 * [&] {
    Box3 b{vx.position.empty() ? Vec3{0, 0, 0} : vx.position[0], b.lo};
    for (size_t v = 0; v < ns; ++v) {
      for (int k = 0; k < 3; ++k) {
        b.lo[k] = std::min(b.lo[k], vx.position[v][k]);
        b.hi[k] = std::max(b.hi[k], vx.position[v][k]);
      }
    }
    return Norm(Sub(b.hi, b.lo)) + 1.0;
  }();
  // Cell edge of the grid of triangle boxes, in mean box extents: fewer, longer cell lists than
  // at 1.5 (callgrind, one thread: 1.5 % less of the smoothing on the 64 mouse and the 80
  // spheres; 3.0-3.5 another 0.3-0.5 %, with longer lists to scan in the partial checks).
  constexpr double kCellPerExtent = 2.5;
  BoxPairGrid grid;
  // Built at the first full check; from then on every triangle is in it at its box at `next`
  // as last checked (each check moves the boxes of the triangles it tests).
  bool grid_built = false;
  // Whether the triangles around patch vertex v (at `next`) form a disc that projects one to
  // one onto a plane: each turns counter-clockwise about v by less than half a turn (with a
  // margin) and together they wind around v once. Then no two of them meet but in the edges
  // they share (two points with one projection would need overlapping projected sectors): a
  // sufficient test that spares the pairwise one for triangles sharing v.
  // fan_cycle: per surface vertex, 1 if it is a patch vertex whose fan's link is one cycle
  // (topology: found at the first full check), the fans worth the geometric test.
  std::vector<uint8_t> fan_ok, fan_cycle;
  constexpr int kMaxFan = 64;
  auto fan_of = [&](int32_t v, int32_t* from, int32_t* to) -> int {
    const int32_t s = topology.triangles_around.start[v],
                  e = topology.triangles_around.start[v + 1];
    const int k = e - s;
    if (k < 3 || k > kMaxFan) return 0;
    for (int i = 0; i < k; ++i) {
      const Triangle& ids = surface->triangles[topology.triangles_around.triangles[s + i]];
      const int r = ids[0] == v ? 0 : ids[1] == v ? 1 : 2;
      from[i] = ids[(r + 1) % 3];
      to[i] = ids[(r + 2) % 3];
    }
    return k;
  };
  auto fan_embedded = [&](int32_t v) -> bool {
    if (!fan_cycle[v]) return false;
    int32_t from[kMaxFan], to[kMaxFan];
    const int k = fan_of(v, from, to);
    return FanWindsOnce(next[v], from, to, k, next);
  };
  auto find_intersections = [&](const std::vector<int32_t>* around) {
    if (nt == 0) return;
    // Fans: at the positions of a full check only (a partial one tests every pair).
    const bool use_fans = around == nullptr;
    if (use_fans && fan_cycle.empty()) {
      fan_cycle.assign(ns, 0);
      team.Run(static_cast<int64_t>(ns + kBlock - 1) / kBlock, [&](int, int64_t b) {
        int32_t from[kMaxFan], to[kMaxFan];
        for (int64_t v = b * kBlock; v < std::min<int64_t>(ns, (b + 1) * kBlock); ++v) {
          if (topology.role[v] != VertexRole::kPatch) continue;
          const int k = fan_of(static_cast<int32_t>(v), from, to);
          fan_cycle[v] = k > 0 && FanLinkIsCycle(from, to, k);
        }
      });
    }
    if (use_fans) {
      fan_ok.assign(ns, 0);
      team.Run(static_cast<int64_t>(ns + kBlock - 1) / kBlock, [&](int, int64_t b) {
        for (int64_t v = b * kBlock; v < std::min<int64_t>(ns, (b + 1) * kBlock); ++v) {
          fan_ok[v] = fan_embedded(static_cast<int32_t>(v));
        }
      });
    }
    auto box_of = [&](size_t t) {
      // Box3::Of and Grow, inline.
      const Triangle& tri = surface->triangles[t];
      const Vec3 &p = next[tri[0]], &q = next[tri[1]], &r = next[tri[2]];
      Box3 b;
      for (int k = 0; k < 3; ++k) {
        b.lo[k] = std::min(std::min(p[k], q[k]), r[k]) - 2 * tolerance;
        b.hi[k] = std::max(std::max(p[k], q[k]), r[k]) + 2 * tolerance;
      }
      return b;
    };
    if (around == nullptr) {
      const BoxPairGrid::Runner run = [&](int64_t blocks,
                                          const std::function<void(int64_t)>& body) {
        team.Run(blocks, [&](int, int64_t b) { body(b); });
      };
      if (!grid_built) {
        // All triangles, into a new grid; the cell edge from their mean extent.
        grid.BuildByExtent(nt, box_of, kCellPerExtent, 2 * static_cast<int64_t>(nt) + 1, run);
        grid_built = true;
      } else {
        // Later full checks (after a volume restoration: small moves) move every box instead;
        // most stay within the cells they are listed in.
        grid.UpdateAll(box_of, run);
      }
    }
    std::vector<int32_t> candidates;
    if (around != nullptr) {
      for (int32_t u : *around) {
        if (u >= static_cast<int32_t>(ns)) continue;
        candidates.insert(
            candidates.end(),
            topology.triangles_around.triangles.begin() + topology.triangles_around.start[u],
            topology.triangles_around.triangles.begin() + topology.triangles_around.start[u + 1]);
      }
      std::sort(candidates.begin(), candidates.end());
      candidates.erase(std::unique(candidates.begin(), candidates.end()), candidates.end());
      // Moved triangles: found by their new boxes (see BoxPairGrid).
      for (int32_t t : candidates) grid.Update(t, box_of(t));
    }
    // Whether triangles t and o (no two of them with all three corners in common) meet at the
    // `next` positions other than in the corners they share, given t's corner a0, area vector
    // na and plane margin, and t's PlanarTriangle once made (have_pa).
    auto pair_meets = [&](int32_t t, int32_t o, const Vec3& a0, const Vec3& na, double a_margin,
                          bool* have_pa, PlanarTriangle* pa) -> bool {
      const Triangle& a = surface->triangles[t];
      const Triangle& bt = surface->triangles[o];
      const CommonCornersFirst order = OrderCommonCornersFirst(a, bt);
      const int* ia = order.ia;
      const int* ib = order.ib;
      const int shared = order.shared;
      if (shared == 3) return false;
      if (use_fans) {
        for (int x = 0; x < shared; ++x) {
          if (fan_ok[a[ia[x]]]) return false;
        }
      }
      // Wholly on one side of the other's plane, but for the shared vertices: they meet in
      // those alone (a cheap, conservative test first, both ways).
      auto one_side = [&](const Vec3& n, const Vec3& origin, double margin,
                          const Triangle& other, const int* order) {
        int above = 0, below = 0;
        for (int x = shared; x < 3; ++x) {
          const double dist = Dot(n, Sub(next[other[order[x]]], origin));
          above += dist > margin;
          below += dist < -margin;
        }
        return above == 3 - shared || below == 3 - shared;
      };
      if (one_side(na, a0, a_margin, bt, ib)) return false;
      const Vec3 b0 = next[bt[0]];
      const Vec3 nb = Cross(Sub(next[bt[1]], b0), Sub(next[bt[2]], b0));
      if (one_side(nb, b0, 8 * tolerance * Norm(nb), a, ia)) return false;
      if (shared == 0 &&
          ApartAcrossAnEdge({next[a[0]], next[a[1]], next[a[2]]}, na,
                            {next[bt[0]], next[bt[1]], next[bt[2]]}, nb, tolerance))
        return false;
      if (!*have_pa) {
        *pa = MakePlanarTriangle({next[a[0]], next[a[1]], next[a[2]]}, tolerance);
        *have_pa = true;
      }
      const PlanarTriangle pb =
          MakePlanarTriangle({next[bt[0]], next[bt[1]], next[bt[2]]}, tolerance);
      return TrianglesIntersect(*pa, ia, pb, ib, shared, tolerance);
    };
    auto record = [&](int32_t t, int32_t o, std::vector<int32_t>* out) {
      const Triangle& a = surface->triangles[t];
      const Triangle& bt = surface->triangles[o];
      out->insert(out->end(), a.begin(), a.end());
      out->insert(out->end(), bt.begin(), bt.end());
    };
    std::vector<std::vector<int32_t>> found;
    if (around == nullptr) {
      // Every pair of overlapping boxes once (from the lower id's side), cell by cell: the pairs
      // and tests the triangle-by-triangle loop below makes, from each cell's listings gathered
      // once. A pair sharing a corner whose fan is one to one needs no test (pair_meets drops
      // it, after more work): left out by the grid's comparisons, from the ids alone (a corner
      // is a drop key of every triangle around it or of none).
      constexpr int64_t kCellBlock = 16384;
      const int64_t cells = grid.num_cells();
      const int64_t blocks = (cells + kCellBlock - 1) / kCellBlock;
      found.resize(blocks);
      // Per listing: the triangle's corners (its keys), and those whose fans are one to one
      // (its drop keys; -1 for the others).
      struct Corners {
        int32_t v[3];
      };
      team.Run(blocks, [&](int, int64_t b) {
        std::vector<int32_t>& out = found[b];
        BoxPairGrid::CellScratch<Corners> scratch;
        grid.ForEachPairInCells(
            b * kCellBlock, std::min(cells, (b + 1) * kCellBlock), &scratch,
            [&](int32_t t) {
              const Triangle& a = surface->triangles[t];
              return Corners{{a[0], a[1], a[2]}};
            },
            [&](int32_t t, int32_t* key, int32_t* drop) {
              const Triangle& a = surface->triangles[t];
              for (int k = 0; k < 3; ++k) {
                key[k] = a[k];
                drop[k] = fan_ok[a[k]] ? a[k] : -1;
              }
            },
            [&](int32_t t, int32_t o, const Corners& ct, const Corners&) {
              const Vec3 a0 = next[ct.v[0]];
              const Vec3 na = Cross(Sub(next[ct.v[1]], a0), Sub(next[ct.v[2]], a0));
              bool have_pa = false;
              PlanarTriangle pa;
              if (pair_meets(t, o, a0, na, 8 * tolerance * Norm(na), &have_pa, &pa)) {
                record(t, o, &out);
              }
            });
      });
    } else {
      const int64_t n_candidates = static_cast<int64_t>(candidates.size());
      const int64_t cblocks = (n_candidates + kBlock - 1) / kBlock;
      found.resize(cblocks);
      team.Run(cblocks, [&](int, int64_t b) {
        std::vector<int32_t>& out = found[b];
        for (int64_t i = b * kBlock; i < std::min(n_candidates, (b + 1) * kBlock); ++i) {
          const int32_t t = candidates[i];
          const Triangle& a = surface->triangles[t];
          const Vec3 a0 = next[a[0]];
          const Vec3 na = Cross(Sub(next[a[1]], a0), Sub(next[a[2]], a0));
          const double a_margin = 8 * tolerance * Norm(na);
          bool have_pa = false;
          PlanarTriangle pa;
          // Each pair once: the smaller id tests, unless only t is a candidate.
          grid.ForEachOverlap(t, false, [&](int32_t o) {
            if (o < t && std::binary_search(candidates.begin(), candidates.end(), o)) return;
            if (pair_meets(t, o, a0, na, a_margin, &have_pa, &pa)) record(t, o, &out);
          });
        }
      });
    }
    offenders.clear();
    for (const auto& part : found) offenders.insert(offenders.end(), part.begin(), part.end());
    std::sort(offenders.begin(), offenders.end());
    offenders.erase(std::unique(offenders.begin(), offenders.end()), offenders.end());
  };
  // Makes the moves d (next = position + d, scale 1) valid, then `next` the positions: scales
  // back the moves of the corners of elements they would spoil, until none is (all elements
  // in the first round, then those around a vertex that moved back); with `disjoint`, then also
  // those of surface triangles that would meet another, and again, until neither happens (the
  // positions before the moves are valid: this ends, at worst there).
  auto limit_and_apply = [&](bool disjoint) {
    team.Run(eblocks, [&](int, int64_t b) {
      std::vector<int32_t>& out = block_offenders[b];
      out.clear();
      for (int64_t e = b * kBlock; e < std::min(ne, (b + 1) * kBlock); ++e) {
        if (spoilt(e)) corners(e, [&](int32_t v) { out.push_back(v); });
      }
    });
    offenders.clear();
    for (const auto& part : block_offenders)
      offenders.insert(offenders.end(), part.begin(), part.end());
    moved_back.clear();
    settle(0);
    if (disjoint) {
      find_intersections(nullptr);
      for (int round = 0; !offenders.empty(); ++round) {
        moved_back.clear();
        settle(round);
        std::sort(moved_back.begin(), moved_back.end());
        moved_back.erase(std::unique(moved_back.begin(), moved_back.end()), moved_back.end());
        find_intersections(&moved_back);
      }
    }
    // The moves applied; d and scale are rewritten whole before `next` is read again.
    team.Run(vblocks, [&](int, int64_t b) {
      for (int64_t u = b * kBlock; u < std::min<int64_t>(nu, (b + 1) * kBlock); ++u) {
        vx.position[u] = next[u];
      }
    });
  };
  // Half the umbrella step of vertex u from positions `p`: 0.5 (mean of neighbours - p[u]),
  // projected onto u's box planes; zero for fixed vertices.
  auto half_step = [&](const std::vector<Vec3>& p, int64_t u, double w) -> Vec3 {
    const int32_t s = vx.start[u], e = vx.start[u + 1];
    if (s == e) return {0, 0, 0};
    double mx = 0, my = 0, mz = 0;
    for (int32_t k = s; k < e; ++k) {
      const Vec3& q = p[vx.neighbours[k]];
      mx += q[0];
      my += q[1];
      mz += q[2];
    }
    const double inv = 1.0 / (e - s);
    const Vec3& o = p[u];
    Vec3 m = {w * (mx * inv - o[0]), w * (my * inv - o[1]), w * (mz * inv - o[2])};
    if (vx.box[u] != 0) m = ProjectOnBox(planes, m, vx.box[u]);
    return m;
  };

  const bool restoring = options.method == SmoothingMethod::kSinc && options.preserve_volume;
  const Interfaces interfaces = restoring ? MakeInterfaces(*surface) : Interfaces{};
  const std::vector<double> start_volumes =
      restoring ? MeasureRegionVolumes(*surface, interfaces, vx.position) : std::vector<double>{};
  if (options.method == SmoothingMethod::kSinc) {
    MMT_ASSIGN_OR_RETURN(const std::vector<double> c,
                         WindowedSincCoefficients(options.iterations,
                                                  options.pass_band > 0
                                                      ? options.pass_band
                                                      : DefaultPassBand(options.iterations)));
    // The Chebyshev recursion P_i = 2 M P_{i-1} - P_{i-2} (P_1 = M P_0), M p = p + half_step,
    // kept and computed as D_i = P_i - P_0 in float (moves of a few voxels at most: about 1e-7
    // of a voxel lost an operation; the recursion's error grows at most linearly in i, as the
    // Chebyshev polynomials of the second kind on [-1, 1]), D_i = 2 (D_{i-1} + h(P_0 +
    // D_{i-1})) - D_{i-2}, h the half step (linear: h(P_0) + h(D_{i-1})); D_{i-2} is
    // overwritten by D_i in place (only vertex u reads D_{i-2}[u]). The filtered move
    // sum_{i>=1} c_i D_i accumulates in `filtered` (float), then d (sum c_i = 1: see
    // windowed_sinc.h). The arrays are freed before the checks.
    const std::vector<Vec3>& p0 = vx.position;
    using Delta = std::array<float, 3>;
    static_assert(sizeof(Delta) == 3 * sizeof(float), "the pass reads Deltas as floats");
    cells_around = CompactLists();
    // One spare element each, for F4Load3's fourth lane at the last vertex.
    std::vector<Delta> older(nu + 1, Delta{0, 0, 0}), cur(nu + 1, Delta{0, 0, 0});
    // h(P_0) before the box projection, once (float, as the D_i).
    std::vector<Delta> h0(nu + 1, Delta{0, 0, 0});
    // The filtered move sum_{i>=1} c_i D_i (float, as the D_i), into d after the recursion.
    std::vector<Delta> filtered(nu + 1, Delta{0, 0, 0});
    team.Run(vblocks, [&](int, int64_t b) {
      for (int64_t u = b * kBlock; u < std::min<int64_t>(nu, (b + 1) * kBlock); ++u) {
        const int32_t s = vx.start[u], e = vx.start[u + 1];
        if (s == e) continue;
        const Vec3& o = p0[u];
        double mx = 0, my = 0, mz = 0;
        for (int32_t k = s; k < e; ++k) {
          const Vec3& pw = p0[vx.neighbours[k]];
          mx += pw[0] - o[0];
          my += pw[1] - o[1];
          mz += pw[2] - o[2];
        }
        const double half = 0.5 / (e - s);
        h0[u] = {static_cast<float>(half * mx), static_cast<float>(half * my),
                 static_cast<float>(half * mz)};
      }
    });
    // The box faces' unit normals in float (fourth lane 0), for the recursion's projections.
    F4 face_normal[3];
    for (int a = 0; a < 3; ++a) face_normal[a] = Vec3ToF4(planes.normal[a]);
    // The neighbours as offsets 3 w into the float arrays (their last use).
    if (nu > static_cast<size_t>(std::numeric_limits<int32_t>::max() / 3)) {
      return absl::ResourceExhaustedError("smoothing: too many vertices");
    }
    team.Run((static_cast<int64_t>(vx.neighbours.size()) + kBlock - 1) / kBlock,
             [&](int, int64_t b) {
               const int64_t n = static_cast<int64_t>(vx.neighbours.size());
               for (int64_t k = b * kBlock; k < std::min(n, (b + 1) * kBlock); ++k) {
                 vx.neighbours[k] *= 3;
               }
             });
    for (int i = 1; i <= options.iterations; ++i) {
      MMT_RETURN_IF_ERROR(context.CheckContinue());
      const double ci = c[i];
      // One pass over a block; `first` a constant in each of its two instances.
      auto pass = [&](int64_t b, auto first_constant) {
        constexpr bool first = decltype(first_constant)::value;
        // Raw pointers, read once: the compiler cannot tell that the stores below leave the
        // vectors themselves alone. The deltas as floats, three a vertex.
        const int32_t* start = vx.start.data();
        const int32_t* neighbours = vx.neighbours.data();
        const uint8_t* box = vx.box.data();
        const float* now = cur.data()->data();
        const float* h = h0.data()->data();
        float* out = older.data()->data();  // D_{i-2} in, D_i out
        float* sum = filtered.data()->data();
        const F4 c_i = F4Splat(static_cast<float>(ci));
        const int64_t end = std::min<int64_t>(nu, (b + 1) * kBlock);
        for (int64_t u = b * kBlock; u < end; ++u) {
          const int32_t s = start[u], e = start[u + 1];
          if (s == e) continue;  // fixed: D_i = 0, the sum stays 0
          // m: half the umbrella step at P_0 + D_{i-1}, h(P_0) + h(D_{i-1}) = h(P_0) + half
          // (sum of the neighbours' D - n D) (D_0 = 0: m = h(P_0) in the first pass); then
          // projected onto u's box planes.
          F4 m = F4Load3(h + 3 * u);
          F4 q;
          if constexpr (!first) {
            const int n = e - s;
            q = F4Load3(now + 3 * u);
            const F4 around = SumOfNeighbours(now, neighbours + s, n);  // offsets 3 w
            m = F4Add(m, F4Mul(F4Splat(0.5f / static_cast<float>(n)),
                               F4Sub(around, F4Mul(F4Splat(static_cast<float>(n)), q))));
          }
          if (box[u] != 0) {
            // A box face (the commonest) in float, edges and corners as ProjectOnBox.
            const uint8_t mask = box[u];
            const int axis = (mask & 0x3) == mask    ? 0
                             : (mask & 0xc) == mask  ? 1
                             : (mask & 0x30) == mask ? 2
                                                     : -1;
            m = axis >= 0 ? F4RemoveAlong(m, face_normal[axis])
                          : Vec3ToF4(ProjectOnBox(planes, F4ToVec3(m), mask));
          }
          // D_i = 2 (D_{i-1} + m) - D_{i-2} (D_1 = m); the sum gains c_i D_i.
          F4 di;
          if constexpr (first) {
            di = m;
          } else {
            di = F4Sub(F4Mul(F4Splat(2.0f), F4Add(q, m)), F4LoadExact3(out + 3 * u));
          }
          if constexpr (first) {
            F4Store3(F4Mul(c_i, di), sum + 3 * u);
          } else {
            F4Store3(F4Add(F4LoadExact3(sum + 3 * u), F4Mul(c_i, di)), sum + 3 * u);
          }
          F4Store3(di, out + 3 * u);
        }
      };
      if (i == 1) {
        team.Run(vblocks, [&](int, int64_t b) { pass(b, std::true_type{}); });
      } else {
        team.Run(vblocks, [&](int, int64_t b) { pass(b, std::false_type{}); });
      }
      // older holds D_i, cur D_{i-1}: swap so that cur is the newest.
      cur.swap(older);
      context.ReportProgress("smooth", static_cast<double>(i) / (options.iterations + 1));
    }
    std::vector<Delta>().swap(older);
    std::vector<Delta>().swap(h0);
    std::vector<Delta>().swap(cur);
    std::vector<int32_t>().swap(vx.neighbours);  // the recursion was their last use
    d.resize(nu);
    team.Run(vblocks, [&](int, int64_t b) {
      for (int64_t u = b * kBlock; u < std::min<int64_t>(nu, (b + 1) * kBlock); ++u) {
        d[u] = {filtered[u][0], filtered[u][1], filtered[u][2]};
      }
    });
    std::vector<Delta>().swap(filtered);
    build_cells_around();
    measure_start();  // vx.position is still the start
    scale.resize(nu);
    // Box vertices: the recursion keeps them on their planes up to rounding; project the
    // filtered move once more so they stay there exactly.
    team.Run(vblocks, [&](int, int64_t b) {
      for (int64_t u = b * kBlock; u < std::min<int64_t>(nu, (b + 1) * kBlock); ++u) {
        scale[u] = 1.0f;
        if (vx.start[u] == vx.start[u + 1]) {
          d[u] = {0, 0, 0};
        } else if (vx.box[u] != 0) {
          d[u] = ProjectOnBox(planes, d[u], vx.box[u]);
        }
        if (!options.preserve_volume) bound_move(u);
      }
    });
    std::vector<int32_t>().swap(vx.start);  // fixed vertices have d = 0 from here on
    // The filter shrinks what is small against its pass band (a thin rib, a small sphere):
    // give each region back its volume by moving each interface along its normal by one
    // offset t_i, the smallest (sum of area_i t_i^2) that restores every region's volume:
    // t_i = lambda_a - lambda_b over interface i between regions a and b, where L lambda = the
    // volume each region lacks, L the graph Laplacian of the regions weighted by interface
    // areas. Patch vertices move (their box planes still apply), curves and corners stay.
    // Restores from the `next` positions into the moves d (so into next): from the filtered
    // positions, without the max_move bound (a strong filter shrinks a small sphere by more
    // than max_move; bounding first cut the moves of the most shrunk vertices alone, and
    // restoring then made bumps of them), then once more, bounded.
    auto restore = [&](bool clamp) -> absl::Status {
      MMT_RETURN_IF_ERROR(context.CheckContinue());
      RestoreVolumes(*surface, topology, interfaces, start_volumes, next, planes, &team, &d);
      if (clamp) {
        team.Run(vblocks, [&](int, int64_t b) {
          for (int64_t u = b * kBlock; u < std::min<int64_t>(nu, (b + 1) * kBlock); ++u) {
            bound_move(u);
          }
        });
      }
      return absl::OkStatus();
    };
    if (options.preserve_volume) {
      MMT_RETURN_IF_ERROR(restore(false));
      MMT_RETURN_IF_ERROR(restore(true));
    }
    limit_and_apply(true);
    // Then again from where the checks left the vertices, while a region is further than
    // kVolumeTolerance from its volume (the checks put back moves, mostly where thin
    // structures shrank most: on the mouse's ribs 4-8 % of the bone's volume comes back that
    // way, and each round gives back about a tenth of what is left).
    auto volumes_restored = [&]() {
      const std::vector<double> now = MeasureRegionVolumes(*surface, interfaces, vx.position);
      for (size_t r = 0; r < now.size(); ++r) {
        if (!(std::abs(now[r] - start_volumes[r]) <= kVolumeTolerance * std::abs(start_volumes[r])))
          return false;
      }
      return true;
    };
    for (int round = 0; options.preserve_volume && round < kVolumeRounds && !volumes_restored();
         ++round) {
      team.Run(vblocks, [&](int, int64_t b) {
        for (int64_t u = b * kBlock; u < std::min<int64_t>(nu, (b + 1) * kBlock); ++u) {
          scale[u] = 1.0f;
          d[u] = {0, 0, 0};
        }
      });
      MMT_RETURN_IF_ERROR(restore(true));
      limit_and_apply(true);
    }
    context.ReportProgress("smooth", 1.0);
  } else {
    std::vector<double> weights;
    for (int i = 0; i < options.iterations; ++i) {
      weights.push_back(options.lambda);
      if (options.method == SmoothingMethod::kTaubin) weights.push_back(options.mu);
    }
    measure_start();
    d.resize(nu);
    scale.resize(nu);
    for (size_t step = 0; step < weights.size(); ++step) {
      MMT_RETURN_IF_ERROR(context.CheckContinue());
      const double w = weights[step];
      // The step's moves, from the current positions (all vertices at once).
      team.Run(vblocks, [&](int, int64_t b) {
        for (int64_t u = b * kBlock; u < std::min<int64_t>(nu, (b + 1) * kBlock); ++u) {
          scale[u] = 1.0f;
          d[u] = half_step(vx.position, u, w);
          bound_move(u);
        }
      });
      limit_and_apply(false);
      context.ReportProgress("smooth", static_cast<double>(step + 1) / weights.size());
    }
  }
  // Back into the meshes, the working arrays gone first (the volume's positions come back).
  std::vector<Vec3>().swap(d);
  std::vector<float>().swap(volume0);
  cells_around = CompactLists();
  for (size_t v = 0; v < ns; ++v) surface->positions[v] = vx.position[v];
  if (volume != nullptr) {
    if (dropped.volume_dropped) volume->positions.resize(volume->grid.size());
    for (size_t v = 0; v < volume->positions.size(); ++v)
      volume->positions[v] = vx.position[vx.from_volume[v]];
    dropped.volume_dropped = false;
  }
  if (report != nullptr) report->limited_moves = limited;
  return absl::OkStatus();
}

}  // namespace mmt
