#include "core/refine/mesh_distance.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

#include "core/thread_pool.h"
#include "core/vec3.h"

namespace mmt {
namespace {

// Triangles binned in a uniform grid of cubes, for closest-point queries.
class ClosestPointGrid {
 public:
  ClosestPointGrid(std::span<const Vec3> pos, std::span<const Triangle> tris) : pos_(pos), tris_(tris) {
    lo_ = {1e300, 1e300, 1e300};
    Vec3 hi = {-1e300, -1e300, -1e300};
    double edges = 0;
    for (const Triangle& t : tris) {
      for (int32_t v : t) {
        for (int a = 0; a < 3; ++a) {
          lo_[a] = std::min(lo_[a], pos[v][a]);
          hi[a] = std::max(hi[a], pos[v][a]);
        }
      }
      edges += std::sqrt(Dot(Sub(pos[t[1]], pos[t[0]]), Sub(pos[t[1]], pos[t[0]])));
    }
    cell_ = std::max(2.0 * edges / std::max<size_t>(1, tris.size()), 1e-9);
    for (int a = 0; a < 3; ++a) {
      n_[a] = std::max<int64_t>(1, static_cast<int64_t>((hi[a] - lo_[a]) / cell_) + 1);
    }
    // Limit the cell count for meshes of sparse extent.
    while (n_[0] * n_[1] * n_[2] > int64_t{1} << 24) {
      cell_ *= 2;
      for (int a = 0; a < 3; ++a) n_[a] = std::max<int64_t>(1, static_cast<int64_t>((hi[a] - lo_[a]) / cell_) + 1);
    }
    start_.assign(n_[0] * n_[1] * n_[2] + 1, 0);
    auto for_cells = [&](const Triangle& t, auto f) {
      int64_t a0[3], a1[3];
      for (int a = 0; a < 3; ++a) {
        double mn = 1e300, mx = -1e300;
        for (int32_t v : t) {
          mn = std::min(mn, pos[v][a]);
          mx = std::max(mx, pos[v][a]);
        }
        a0[a] = Clamp(a, (mn - lo_[a]) / cell_);
        a1[a] = Clamp(a, (mx - lo_[a]) / cell_);
      }
      for (int64_t z = a0[2]; z <= a1[2]; ++z) {
        for (int64_t y = a0[1]; y <= a1[1]; ++y) {
          for (int64_t x = a0[0]; x <= a1[0]; ++x) f((z * n_[1] + y) * n_[0] + x);
        }
      }
    };
    for (const Triangle& t : tris) for_cells(t, [&](int64_t c) { ++start_[c + 1]; });
    for (size_t c = 0; c + 1 < start_.size(); ++c) start_[c + 1] += start_[c];
    items_.resize(start_.back());
    std::vector<int64_t> fill(start_.begin(), start_.end() - 1);
    for (size_t t = 0; t < tris.size(); ++t) {
      for_cells(tris[t], [&](int64_t c) { items_[fill[c]++] = static_cast<int32_t>(t); });
    }
  }

  // Distance from p to the nearest triangle.
  double Distance(const Vec3& p) const {
    int64_t c[3];
    for (int a = 0; a < 3; ++a) c[a] = Clamp(a, (p[a] - lo_[a]) / cell_);
    double best = std::numeric_limits<double>::infinity();
    const int64_t max_ring = std::max({n_[0], n_[1], n_[2]});
    for (int64_t r = 0; r <= max_ring; ++r) {
      // Every triangle within r - 1 cells is found: stop when the best is closer than that.
      if (r > 0 && best <= (r - 1) * cell_) break;
      for (int64_t z = c[2] - r; z <= c[2] + r; ++z) {
        if (z < 0 || z >= n_[2]) continue;
        for (int64_t y = c[1] - r; y <= c[1] + r; ++y) {
          if (y < 0 || y >= n_[1]) continue;
          for (int64_t x = c[0] - r; x <= c[0] + r; ++x) {
            if (x < 0 || x >= n_[0]) continue;
            if (std::max({std::abs(x - c[0]), std::abs(y - c[1]), std::abs(z - c[2])}) != r) continue;
            const int64_t cell = (z * n_[1] + y) * n_[0] + x;
            for (int64_t k = start_[cell]; k < start_[cell + 1]; ++k) {
              const Triangle& t = tris_[items_[k]];
              best = std::min(best, std::sqrt(PointTriangleDistance2(p, pos_[t[0]], pos_[t[1]], pos_[t[2]])));
            }
          }
        }
      }
    }
    return best;
  }

 private:
  int64_t Clamp(int a, double x) const {
    return std::clamp<int64_t>(static_cast<int64_t>(std::floor(x)), 0, n_[a] - 1);
  }
  std::span<const Vec3> pos_;
  std::span<const Triangle> tris_;
  Vec3 lo_;
  double cell_ = 1;
  int64_t n_[3] = {1, 1, 1};
  std::vector<int64_t> start_;
  std::vector<int32_t> items_;
};

}  // namespace

// Closest point by region (Ericson, Real-Time Collision Detection, 5.1.5).
double PointTriangleDistance2(const Vec3& p, const Vec3& a, const Vec3& b, const Vec3& c) {
  const Vec3 ab = Sub(b, a), ac = Sub(c, a), ap = Sub(p, a);
  const double d1 = Dot(ab, ap), d2 = Dot(ac, ap);
  auto dist2 = [&](const Vec3& q) {
    const Vec3 d = Sub(p, q);
    return Dot(d, d);
  };
  if (d1 <= 0 && d2 <= 0) return dist2(a);
  const Vec3 bp = Sub(p, b);
  const double d3 = Dot(ab, bp), d4 = Dot(ac, bp);
  if (d3 >= 0 && d4 <= d3) return dist2(b);
  const double vc = d1 * d4 - d3 * d2;
  if (vc <= 0 && d1 >= 0 && d3 <= 0) return dist2(Add(a, Scale(ab, d1 / (d1 - d3))));
  const Vec3 cp = Sub(p, c);
  const double d5 = Dot(ab, cp), d6 = Dot(ac, cp);
  if (d6 >= 0 && d5 <= d6) return dist2(c);
  const double vb = d5 * d2 - d1 * d6;
  if (vb <= 0 && d2 >= 0 && d6 <= 0) return dist2(Add(a, Scale(ac, d2 / (d2 - d6))));
  const double va = d3 * d6 - d5 * d4;
  if (va <= 0 && (d4 - d3) >= 0 && (d5 - d6) >= 0) {
    return dist2(Add(b, Scale(Sub(c, b), (d4 - d3) / ((d4 - d3) + (d5 - d6)))));
  }
  const double denom = 1.0 / (va + vb + vc);
  return dist2(Add(a, Add(Scale(ab, vb * denom), Scale(ac, vc * denom))));
}


double SampledDistance(std::span<const Vec3> from_pos, std::span<const Triangle> from_tris,
                       std::span<const Vec3> to_pos, std::span<const Triangle> to_tris,
                       int per_triangle, int threads) {
  if (to_tris.empty()) return std::numeric_limits<double>::infinity();
  const ClosestPointGrid grid(to_pos, to_tris);
  // Stratified barycentric samples: a k x k lattice of sub-triangle centroids.
  const int k = std::max(1, static_cast<int>(std::ceil(std::sqrt(static_cast<double>(per_triangle)))));
  std::vector<std::array<double, 2>> bary;
  for (int i = 0; i < k; ++i) {
    for (int j = 0; j < k - i; ++j) {
      bary.push_back({(i + 1.0 / 3) / k, (j + 1.0 / 3) / k});
      if (i + j + 1 < k) bary.push_back({(i + 2.0 / 3) / k, (j + 2.0 / 3) / k});
    }
  }
  bary.resize(std::min<size_t>(bary.size(), std::max(1, per_triangle)));
  constexpr int64_t kBlock = 4096;
  const int64_t nv = static_cast<int64_t>(from_pos.size()), nt = static_cast<int64_t>(from_tris.size());
  const int64_t blocks = (nv + nt + kBlock - 1) / kBlock;
  std::vector<double> worst(blocks, 0.0);
  ParallelFor(threads, blocks, [&](int, int64_t b) {
    for (int64_t i = b * kBlock; i < std::min(nv + nt, (b + 1) * kBlock); ++i) {
      if (i < nv) {
        worst[b] = std::max(worst[b], grid.Distance(from_pos[i]));
        continue;
      }
      const Triangle& t = from_tris[i - nv];
      const Vec3 &a = from_pos[t[0]], &u = from_pos[t[1]], &w = from_pos[t[2]];
      for (const auto& [s, r] : bary) {
        const Vec3 p = Add(a, Add(Scale(Sub(u, a), s), Scale(Sub(w, a), r)));
        worst[b] = std::max(worst[b], grid.Distance(p));
      }
    }
    return absl::OkStatus();
  }).IgnoreError();
  return *std::max_element(worst.begin(), worst.end());
}

double HausdorffDistance(const InterfaceMesh& a, const InterfaceMesh& b, int per_triangle, int threads) {
  return std::max(SampledDistance(a.positions, a.triangles, b.positions, b.triangles, per_triangle, threads),
                  SampledDistance(b.positions, b.triangles, a.positions, a.triangles, per_triangle, threads));
}

}  // namespace mmt
