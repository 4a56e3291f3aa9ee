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
  // Per vertex: its edges (v, w) with the triangles using them; feature edges decide the role.
  // In blocks of vertices, each with its own list of neighbours, joined in block order.
  constexpr int64_t kBlock = 16384;
  const int64_t blocks = (nv + kBlock - 1) / kBlock;
  std::vector<std::vector<int32_t>> neighbours(blocks);
  std::vector<int64_t> feature_edges(blocks, 0);
  t.neighbour_start.assign(nv + 1, 0);
  ParallelFor(threads, blocks, [&](int, int64_t b) {
    struct End {
      int32_t w;
      int32_t triangle;
    };
    std::vector<End> ends;
    std::vector<int32_t> features;
    std::vector<int32_t>& out = neighbours[b];
    for (int64_t v = b * kBlock; v < std::min(nv, (b + 1) * kBlock); ++v) {
      t.box[v] = BoxMask(mesh.grid[v], dims);
      ends.clear();
      for (int32_t k = start[v]; k < start[v + 1]; ++k) {
        const Triangle& tri = mesh.triangles[incident[k]];
        for (int32_t w : tri) {
          if (w != v) ends.push_back({w, incident[k]});
        }
      }
      // A dozen or so: insertion sort.
      for (size_t i = 1; i < ends.size(); ++i) {
        const End x = ends[i];
        size_t j = i;
        for (; j > 0 && (ends[j - 1].w > x.w || (ends[j - 1].w == x.w && ends[j - 1].triangle > x.triangle)); --j) {
          ends[j] = ends[j - 1];
        }
        ends[j] = x;
      }
      features.clear();
      int32_t count = 0;
      for (size_t e = 0; e < ends.size();) {
        size_t f = e;
        while (f < ends.size() && ends[f].w == ends[e].w) ++f;
        const bool patch =
            f - e == 2 && mesh.labels[ends[e].triangle] == mesh.labels[ends[e + 1].triangle];
        if (!patch) features.push_back(ends[e].w);
        out.push_back(ends[e].w);
        ++count;
        e = f;
      }
      t.neighbour_start[v + 1] = count;
      if (features.size() == 2) {
        t.role[v] = VertexRole::kCurve;
        t.curve_neighbours[v] = {features[0], features[1]};
      } else if (!features.empty()) {
        t.role[v] = VertexRole::kCorner;
      }
      for (int32_t w : features) feature_edges[b] += w > v;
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
