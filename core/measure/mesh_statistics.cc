#include "core/measure/mesh_statistics.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "absl/container/flat_hash_map.h"
#include "absl/container/flat_hash_set.h"
#include "core/grid/label_volume.h"
#include "core/thread_pool.h"
#include "core/vec3.h"

namespace mmt {
namespace {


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

namespace {

// Maps labels to region indices: a dense table when the label range is small, else a hash map.
class RegionIndex {
 public:
  explicit RegionIndex(const std::vector<int32_t>& labels) {
    if (labels.empty()) return;
    base_ = labels.front();
    const int64_t range = int64_t{labels.back()} - base_ + 1;
    if (range <= (int64_t{1} << 20)) {
      dense_.assign(range, -1);
      for (size_t r = 0; r < labels.size(); ++r) dense_[labels[r] - base_] = static_cast<int32_t>(r);
    } else {
      for (size_t r = 0; r < labels.size(); ++r) sparse_[labels[r]] = static_cast<int32_t>(r);
    }
  }
  int32_t operator()(int32_t label) const {
    if (label == kOutsideLabel) return -1;
    if (!dense_.empty()) return dense_[int64_t{label} - base_];
    return sparse_.at(label);
  }

 private:
  int32_t base_ = 0;
  std::vector<int32_t> dense_;
  absl::flat_hash_map<int32_t, int32_t> sparse_;
};

struct TopologyCounts {
  int64_t open_edges = 0, nonmanifold_edges = 0, nonmanifold_vertices = 0, inconsistent_edges = 0;
};

// The fans of one region's triangles around vertex v: corner c is the triangle (v, next[c],
// prev[c]) in the region's outward orientation. Counts v's defects; edges (v, w) are counted at
// their smaller end only.
void AnalyseFans(int32_t v, const int32_t* next, const int32_t* prev, int n, TopologyCounts* out) {
  // Edges: each corner uses (v, next) outgoing and (prev, v) incoming.
  for (int side = 0; side < 2; ++side) {
    const int32_t* ends = side == 0 ? next : prev;
    for (int c = 0; c < n; ++c) {
      const int32_t w = ends[c];
      if (w < v) continue;
      // Count this edge once: at its first appearance among next[] then prev[].
      bool first = true;
      for (int d = 0; d < (side == 0 ? c : n) && first; ++d) first = next[d] != w;
      for (int d = 0; side == 1 && d < c && first; ++d) first = prev[d] != w;
      if (!first) continue;
      int outgoing = 0, incoming = 0;
      for (int d = 0; d < n; ++d) {
        outgoing += next[d] == w;
        incoming += prev[d] == w;
      }
      const int uses = outgoing + incoming;
      if (uses == 1) ++out->open_edges;
      if (uses > 2) ++out->nonmanifold_edges;
      if (uses == 2 && outgoing != 1) ++out->inconsistent_edges;
    }
  }
  // Fans: corners sharing an edge (v, w) belong to one fan; more than one fan is a pinch.
  int parent[64];
  for (int c = 0; c < n; ++c) parent[c] = c;
  auto find = [&](int c) {
    while (parent[c] != c) c = parent[c] = parent[parent[c]];
    return c;
  };
  for (int c = 0; c < n; ++c) {
    for (int d = c + 1; d < n; ++d) {
      if (next[c] == next[d] || next[c] == prev[d] || prev[c] == next[d] || prev[c] == prev[d]) {
        parent[find(c)] = find(d);
      }
    }
  }
  int fans = 0;
  for (int c = 0; c < n; ++c) fans += find(c) == c;
  if (fans > 1) ++out->nonmanifold_vertices;
}

// True when the corners form one closed, consistently oriented fan: following each corner's
// next to the one corner whose prev it is visits all n corners once and comes back. That is
// every vertex of a closed manifold surface, so the full analysis runs only when this fails.
bool SingleClosedFan(const int32_t* next, const int32_t* prev, int n) {
  if (n < 3 || n > 64) return false;
  // Distinct next values: each edge (v, w) leaves v in one triangle at most.
  for (int c = 1; c < n; ++c) {
    for (int d = 0; d < c; ++d) {
      if (next[c] == next[d]) return false;
    }
  }
  // Walk c -> the corner whose prev is next[c]: it must be one n-cycle, which then pairs every
  // outgoing edge with exactly one incoming edge.
  uint64_t visited = 0;
  int c = 0;
  for (int step = 0; step < n; ++step) {
    if (visited >> c & 1) return false;
    visited |= uint64_t{1} << c;
    int d = 0;
    while (d < n && prev[d] != next[c]) ++d;
    if (d == n) return false;
    c = d;
  }
  return c == 0;
}

struct RegionSums {
  int32_t region;
  int64_t triangles;
  double area, volume;
};

}  // namespace

SurfaceStatistics ComputeSurfaceStatistics(const InterfaceMesh& mesh, int threads) {
  SurfaceStatistics out;
  out.vertices = static_cast<int64_t>(mesh.num_vertices());
  out.triangles = static_cast<int64_t>(mesh.num_triangles());
  const std::vector<int32_t> labels = RegionLabels(mesh);
  const RegionIndex index(labels);
  const size_t regions = labels.size();
  out.regions.resize(regions);
  for (size_t r = 0; r < regions; ++r) out.regions[r].label = labels[r];
  absl::flat_hash_set<std::pair<int32_t, int32_t>> pairs;
  std::pair<int32_t, int32_t> last = {kOutsideLabel, kOutsideLabel};
  for (const LabelPair& lp : mesh.labels) {
    if (lp[0] != last.first || lp[1] != last.second) {
      last = {lp[0], lp[1]};
      pairs.insert(last);
    }
  }
  out.interfaces = static_cast<int64_t>(pairs.size());

  // Area and enclosed volume: partial sums over fixed blocks of triangles, combined in block
  // order, so the result does not depend on the thread count.
  const Vec3 c = BoundingBoxCentre(mesh.positions);
  constexpr int64_t kTriangleBlock = 65536;
  const int64_t tblocks = (static_cast<int64_t>(mesh.num_triangles()) + kTriangleBlock - 1) / kTriangleBlock;
  std::vector<std::vector<RegionSums>> partial(tblocks);
  std::vector<std::vector<int32_t>> slot_of(threads);
  ParallelFor(threads, tblocks, [&](int worker, int64_t block) {
    std::vector<int32_t>& slot = slot_of[worker];
    if (slot.empty()) slot.assign(regions, -1);
    std::vector<RegionSums>& sums = partial[block];
    const int64_t end = std::min<int64_t>(mesh.num_triangles(), (block + 1) * kTriangleBlock);
    for (int64_t t = block * kTriangleBlock; t < end; ++t) {
      const Triangle& tri = mesh.triangles[t];
      const Vec3 a = Sub(mesh.positions[tri[0]], c), b = Sub(mesh.positions[tri[1]], c),
                 d = Sub(mesh.positions[tri[2]], c);
      const Vec3 n = Cross(Sub(b, a), Sub(d, a));
      const double area = 0.5 * std::sqrt(Dot(n, n));
      const double v = Dot(a, Cross(b, d)) / 6.0;
      for (int s = 0; s < 2; ++s) {
        const int32_t r = index(mesh.labels[t][s]);
        if (r < 0) continue;
        if (slot[r] < 0) {
          slot[r] = static_cast<int32_t>(sums.size());
          sums.push_back({r, 0, 0.0, 0.0});
        }
        RegionSums& rs = sums[slot[r]];
        ++rs.triangles;
        rs.area += area;
        rs.volume += s == 0 ? v : -v;
      }
    }
    for (const RegionSums& rs : sums) slot[rs.region] = -1;
    return absl::OkStatus();
  }).IgnoreError();
  for (const auto& sums : partial) {
    for (const RegionSums& rs : sums) {
      RegionStatistics& r = out.regions[rs.region];
      r.triangles += rs.triangles;
      r.area_mm2 += rs.area;
      r.volume_mm3 += rs.volume;
    }
  }

  // Vertex -> triangle incidence (CSR).
  const size_t nv = mesh.num_vertices();
  const VertexTriangles around = IncidentTriangles(mesh);
  const std::vector<int32_t>& start = around.start;
  const std::vector<int32_t>& incident = around.triangles;

  // Topology, per vertex, in parallel over vertex blocks; integer counts sum in any order.
  std::vector<std::vector<TopologyCounts>> per_thread(threads, std::vector<TopologyCounts>(regions));
  constexpr int64_t kBlock = 16384;
  const int64_t blocks = (static_cast<int64_t>(nv) + kBlock - 1) / kBlock;
  ParallelFor(threads, blocks, [&](int worker, int64_t block) {
    std::vector<TopologyCounts>& counts = per_thread[worker];
    struct Corner {
      int32_t region, next, prev;
    };
    std::vector<Corner> corners;
    std::vector<int32_t> next, prev;
    const int64_t end = std::min<int64_t>(nv, (block + 1) * kBlock);
    for (int64_t v = block * kBlock; v < end; ++v) {
      corners.clear();
      for (int32_t k = start[v]; k < start[v + 1]; ++k) {
        const Triangle& tri = mesh.triangles[incident[k]];
        const LabelPair& lp = mesh.labels[incident[k]];
        const int at = tri[0] == v ? 0 : tri[1] == v ? 1 : 2;
        const int32_t a = tri[(at + 1) % 3], b = tri[(at + 2) % 3];
        const int32_t r0 = index(lp[0]), r1 = index(lp[1]);
        if (r0 >= 0) corners.push_back({r0, a, b});
        if (r1 >= 0) corners.push_back({r1, b, a});  // flipped for labels[1]
      }
      // Group by region (few corners: insertion sort).
      for (size_t i = 1; i < corners.size(); ++i) {
        for (size_t j = i; j > 0 && corners[j - 1].region > corners[j].region; --j) {
          std::swap(corners[j - 1], corners[j]);
        }
      }
      for (size_t g = 0; g < corners.size();) {
        size_t h = g;
        next.clear();
        prev.clear();
        while (h < corners.size() && corners[h].region == corners[g].region) {
          next.push_back(corners[h].next);
          prev.push_back(corners[h].prev);
          ++h;
        }
        TopologyCounts& tc = counts[corners[g].region];
        if (SingleClosedFan(next.data(), prev.data(), static_cast<int>(next.size()))) {
          // the common case: nothing to count
        } else if (next.size() > 64) {
          ++tc.nonmanifold_vertices;  // far beyond any fan the sweep makes
        } else {
          AnalyseFans(static_cast<int32_t>(v), next.data(), prev.data(),
                      static_cast<int>(next.size()), &tc);
        }
        g = h;
      }
    }
    return absl::OkStatus();
  }).IgnoreError();
  for (const auto& counts : per_thread) {
    for (size_t r = 0; r < regions; ++r) {
      out.regions[r].open_edges += counts[r].open_edges;
      out.regions[r].nonmanifold_edges += counts[r].nonmanifold_edges;
      out.regions[r].nonmanifold_vertices += counts[r].nonmanifold_vertices;
      out.regions[r].inconsistent_edges += counts[r].inconsistent_edges;
    }
  }
  return out;
}

}  // namespace mmt
