#include "core/mesh_statistics.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "absl/container/flat_hash_map.h"
#include "absl/container/flat_hash_set.h"
#include "core/label_volume.h"

namespace mmt {
namespace {

Vec3 Sub(const Vec3& a, const Vec3& b) { return {a[0] - b[0], a[1] - b[1], a[2] - b[2]}; }
Vec3 Cross(const Vec3& a, const Vec3& b) {
  return {a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]};
}
double Dot(const Vec3& a, const Vec3& b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }

Vec3 BoundingBoxCentre(std::span<const Vec3> positions) {
  if (positions.empty()) return {0, 0, 0};
  Vec3 lo = positions[0], hi = positions[0];
  for (const Vec3& p : positions) {
    for (int a = 0; a < 3; ++a) {
      lo[a] = std::min(lo[a], p[a]);
      hi[a] = std::max(hi[a], p[a]);
    }
  }
  return {(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, (lo[2] + hi[2]) / 2};
}

// One triangle of region `region` seen from a vertex v, in the region's outward orientation
// (v, next, prev).
struct Corner {
  int32_t region;  // index into the region list
  int32_t next;
  int32_t prev;
};

struct EdgeEnd {
  int32_t w;
  int32_t outgoing;  // 1 when the triangle traverses v -> w
  int32_t corner;
};

int Find(int* parent, int i) {
  while (parent[i] != i) i = parent[i] = parent[parent[i]];
  return i;
}

}  // namespace

double EnclosedVolume(std::span<const Vec3> positions, std::span<const Triangle> triangles) {
  const Vec3 c = BoundingBoxCentre(positions);
  double v6 = 0.0;
  for (const Triangle& t : triangles) {
    const Vec3 a = Sub(positions[t[0]], c), b = Sub(positions[t[1]], c), d = Sub(positions[t[2]], c);
    v6 += Dot(a, Cross(b, d));
  }
  return v6 / 6.0;
}

SurfaceStatistics ComputeSurfaceStatistics(const InterfaceMesh& mesh) {
  SurfaceStatistics out;
  out.vertices = static_cast<int64_t>(mesh.num_vertices());
  out.triangles = static_cast<int64_t>(mesh.num_triangles());
  const std::vector<int32_t> labels = RegionLabels(mesh);
  absl::flat_hash_map<int32_t, int32_t> index;
  for (size_t r = 0; r < labels.size(); ++r) index[labels[r]] = static_cast<int32_t>(r);
  out.regions.resize(labels.size());
  for (size_t r = 0; r < labels.size(); ++r) out.regions[r].label = labels[r];

  // Region index per triangle side (-1 for outside).
  std::vector<std::array<int32_t, 2>> side(mesh.num_triangles());
  absl::flat_hash_set<std::pair<int32_t, int32_t>> pairs;
  int32_t last0 = std::numeric_limits<int32_t>::min(), last1 = last0;
  std::array<int32_t, 2> last_side = {-1, -1};
  for (size_t t = 0; t < mesh.num_triangles(); ++t) {
    const LabelPair& lp = mesh.labels[t];
    if (lp[0] != last0 || lp[1] != last1) {
      last0 = lp[0];
      last1 = lp[1];
      last_side = {lp[0] == kOutsideLabel ? -1 : index[lp[0]],
                   lp[1] == kOutsideLabel ? -1 : index[lp[1]]};
      pairs.emplace(lp[0], lp[1]);
    }
    side[t] = last_side;
  }
  out.interfaces = static_cast<int64_t>(pairs.size());

  // Area and enclosed volume.
  const Vec3 c = BoundingBoxCentre(mesh.positions);
  for (size_t t = 0; t < mesh.num_triangles(); ++t) {
    const Triangle& tri = mesh.triangles[t];
    const Vec3 a = Sub(mesh.positions[tri[0]], c), b = Sub(mesh.positions[tri[1]], c),
               d = Sub(mesh.positions[tri[2]], c);
    const Vec3 n = Cross(Sub(b, a), Sub(d, a));
    const double area = 0.5 * std::sqrt(Dot(n, n));
    const double v = Dot(a, Cross(b, d)) / 6.0;
    for (int s = 0; s < 2; ++s) {
      const int32_t r = side[t][s];
      if (r < 0) continue;
      RegionStatistics& rs = out.regions[r];
      ++rs.triangles;
      rs.area_mm2 += area;
      rs.volume_mm3 += s == 0 ? v : -v;
    }
  }

  // Vertex -> triangle incidence (CSR).
  const size_t nv = mesh.num_vertices();
  std::vector<int32_t> start(nv + 1, 0);
  for (const Triangle& tri : mesh.triangles) {
    for (int32_t v : tri) ++start[v + 1];
  }
  for (size_t v = 0; v < nv; ++v) start[v + 1] += start[v];
  std::vector<int32_t> incident(start[nv]);
  {
    std::vector<int32_t> fill(start.begin(), start.end() - 1);
    for (size_t t = 0; t < mesh.num_triangles(); ++t) {
      for (int32_t v : mesh.triangles[t]) incident[fill[v]++] = static_cast<int32_t>(t);
    }
  }

  std::vector<Corner> corners;
  std::vector<int> parent;
  std::vector<EdgeEnd> ends;
  for (size_t v = 0; v < nv; ++v) {
    corners.clear();
    for (int32_t k = start[v]; k < start[v + 1]; ++k) {
      const int32_t t = incident[k];
      const Triangle& tri = mesh.triangles[t];
      const int at = tri[0] == static_cast<int32_t>(v) ? 0 : tri[1] == static_cast<int32_t>(v) ? 1 : 2;
      const int32_t next = tri[(at + 1) % 3], prev = tri[(at + 2) % 3];
      if (side[t][0] >= 0) corners.push_back({side[t][0], next, prev});
      if (side[t][1] >= 0) corners.push_back({side[t][1], prev, next});
    }
    std::sort(corners.begin(), corners.end(),
              [](const Corner& a, const Corner& b) { return a.region < b.region; });
    for (size_t g = 0; g < corners.size();) {
      size_t h = g;
      while (h < corners.size() && corners[h].region == corners[g].region) ++h;
      RegionStatistics& rs = out.regions[corners[g].region];
      const int n = static_cast<int>(h - g);
      parent.resize(n);
      for (int i = 0; i < n; ++i) parent[i] = i;
      // Edges (v, w) of this region: each triangle at v uses (v, next) outgoing and (prev, v)
      // incoming. Count the uses of each w, check orientation, join fans sharing an edge.
      ends.clear();
      for (int i = 0; i < n; ++i) {
        ends.push_back({corners[g + i].next, 1, i});
        ends.push_back({corners[g + i].prev, 0, i});
      }
      std::sort(ends.begin(), ends.end(),
                [](const EdgeEnd& a, const EdgeEnd& b) { return a.w < b.w; });
      for (size_t e = 0; e < ends.size();) {
        size_t f = e;
        int outgoing = 0;
        while (f < ends.size() && ends[f].w == ends[e].w) {
          outgoing += ends[f].outgoing;
          parent[Find(parent.data(), ends[f].corner)] = Find(parent.data(), ends[e].corner);
          ++f;
        }
        const int uses = static_cast<int>(f - e);
        if (static_cast<size_t>(ends[e].w) > v) {  // count each edge at its smaller end
          if (uses == 1) ++rs.open_edges;
          if (uses > 2) ++rs.nonmanifold_edges;
          if (uses == 2 && outgoing != 1) ++rs.inconsistent_edges;
        }
        e = f;
      }
      int fans = 0;
      for (int i = 0; i < n; ++i) fans += Find(parent.data(), i) == i;
      if (fans > 1) ++rs.nonmanifold_vertices;
      g = h;
    }
  }
  return out;
}

}  // namespace mmt
