#include "core/refine/surface_topology.h"
#include "core/thread_pool.h"
#include "core/vec3.h"

#include <algorithm>
#include <cmath>

namespace mmt {
namespace {


}  // namespace

BoxPlanes MakeBoxPlanes(const VolumeGeometry& g) {
  // Physical position p = origin + M i with M = direction * diag(spacing); the plane i_a = c
  // has normal (M^-T) e_a, i.e. the cross product of M's other two columns.
  Vec3 col[3];
  for (int a = 0; a < 3; ++a) {
    for (int r = 0; r < 3; ++r) col[a][r] = g.direction[r * 3 + a] * g.spacing[a];
  }
  BoxPlanes planes;
  for (int a = 0; a < 3; ++a) planes.normal[a] = Unit(Cross(col[(a + 1) % 3], col[(a + 2) % 3]));
  return planes;
}

Vec3 BoxPlanes::Project(const Vec3& d, uint8_t mask) const {
  int axes[3], n = 0;
  for (int a = 0; a < 3; ++a) {
    if (mask & (3 << (2 * a))) axes[n++] = a;
  }
  if (n == 0) return d;
  if (n == 3) return {0, 0, 0};
  if (n == 1) {
    const Vec3& u = normal[axes[0]];
    const double k = Dot(d, u);
    return {d[0] - k * u[0], d[1] - k * u[1], d[2] - k * u[2]};
  }
  const Vec3 t = Unit(Cross(normal[axes[0]], normal[axes[1]]));  // along the box edge
  const double k = Dot(d, t);
  return {k * t[0], k * t[1], k * t[2]};
}

uint8_t BoxMask(const GridPoint& g, const std::array<int64_t, 3>& dims) {
  const int32_t c[3] = {g.x, g.y, g.z};
  uint8_t mask = 0;
  for (int a = 0; a < 3; ++a) {
    if (c[a] == 0) mask |= 1 << (2 * a);
    if (c[a] == 12 * (dims[a] - 1)) mask |= 1 << (2 * a + 1);
  }
  return mask;
}

SurfaceTopology AnalyseTopology(const InterfaceMesh& mesh, const std::array<int64_t, 3>& dims,
                                int threads) {
  const int64_t nv = static_cast<int64_t>(mesh.num_vertices());
  SurfaceTopology t;
  t.role.assign(nv, VertexRole::kPatch);
  t.box.resize(nv);
  t.curve_neighbours.assign(nv, {-1, -1});
  t.triangles_around = IncidentTriangles(mesh);
  const std::vector<int32_t>& start = t.triangles_around.start;
  const std::vector<int32_t>& incident = t.triangles_around.triangles;
  // Per vertex: its edges (v, w) and how many triangles of which label pairs use them;
  // feature edges decide the role. In blocks of vertices, each with its own list of
  // neighbours, joined in block order.
  constexpr int64_t kBlock = 16384;
  const int64_t blocks = (nv + kBlock - 1) / kBlock;
  std::vector<std::vector<int32_t>> neighbours(blocks);
  std::vector<int64_t> feature_edges(blocks, 0);
  t.neighbour_start.assign(nv + 1, 0);
  ParallelFor(threads, blocks, [&](int, int64_t b) {
    // Vertex v's distinct neighbours w, each with the number of its triangles using the edge
    // (v, w) and whether the first two of them have the same label pair: found by a linear
    // scan of the (few) neighbours so far, then sorted by w. Exactly two triangles of one
    // label pair make (v, w) a patch edge; any other count or pair, a feature edge.
    struct Neighbour {
      int32_t w;
      int32_t count;
      int32_t triangle;  // the first triangle using (v, w)
      bool same;         // count == 2: the two triangles have the same label pair
    };
    constexpr int kLocal = 64;  // the neighbours of nearly every vertex fit
    Neighbour local[kLocal];
    std::vector<Neighbour> large;
    std::vector<int32_t>& out = neighbours[b];
    for (int64_t v = b * kBlock; v < std::min(nv, (b + 1) * kBlock); ++v) {
      t.box[v] = BoxMask(mesh.grid[v], dims);
      const int32_t first = start[v], last = start[v + 1];
      // At most two new neighbours a triangle.
      Neighbour* around = local;
      if (2 * (last - first) > kLocal) {
        large.resize(2 * (last - first));
        around = large.data();
      }
      int n = 0;
      auto add = [&](int32_t w, int32_t tri_id) {
        int j = 0;
        while (j < n && around[j].w != w) ++j;
        if (j == n) {
          around[n++] = {w, 1, tri_id, false};
        } else if (++around[j].count == 2) {
          const LabelPair& x = mesh.labels[around[j].triangle];
          const LabelPair& y = mesh.labels[tri_id];
          around[j].same = x[0] == y[0] && x[1] == y[1];  // by element: no memcmp call
        }
      };
      for (int32_t k = first; k < last; ++k) {
        const int32_t tri_id = incident[k];
        const Triangle& tri = mesh.triangles[tri_id];
        const int r = tri[0] == v ? 0 : tri[1] == v ? 1 : 2;  // corners are distinct
        add(tri[r == 2 ? 0 : r + 1], tri_id);
        add(tri[r == 0 ? 2 : r - 1], tri_id);
      }
      // A handful: insertion sort (the ws are distinct).
      for (int i = 1; i < n; ++i) {
        const Neighbour x = around[i];
        int j = i;
        for (; j > 0 && around[j - 1].w > x.w; --j) around[j] = around[j - 1];
        around[j] = x;
      }
      int32_t features = 0, first_feature = -1, second_feature = -1;
      for (int i = 0; i < n; ++i) {
        const Neighbour& a = around[i];
        out.push_back(a.w);
        if (a.count == 2 && a.same) continue;
        if (features == 0) first_feature = a.w;
        if (features == 1) second_feature = a.w;
        ++features;
        feature_edges[b] += a.w > v;
      }
      t.neighbour_start[v + 1] = n;
      if (features == 2) {
        t.role[v] = VertexRole::kCurve;
        t.curve_neighbours[v] = {first_feature, second_feature};
      } else if (features > 0) {
        t.role[v] = VertexRole::kCorner;
      }
    }
    return absl::OkStatus();
  }).IgnoreError();
  for (int64_t v = 0; v < nv; ++v) t.neighbour_start[v + 1] += t.neighbour_start[v];
  t.neighbours.reserve(t.neighbour_start[nv]);
  for (int64_t b = 0; b < blocks; ++b) {
    t.neighbours.insert(t.neighbours.end(), neighbours[b].begin(), neighbours[b].end());
    t.feature_edges += feature_edges[b];
  }
  return t;
}

}  // namespace mmt
