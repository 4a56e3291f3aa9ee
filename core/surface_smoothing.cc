#include "core/surface_smoothing.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <vector>

#include "absl/container/flat_hash_map.h"
#include "core/status_macros.h"
#include "core/surface_topology.h"
#include "core/thread_pool.h"
#include "core/vec3.h"

namespace mmt {
namespace {


// Cells in this library's convention, as tetrahedra (for their volumes).
constexpr int kPyramidTets[2][4] = {{0, 1, 2, 4}, {0, 2, 3, 4}};
constexpr int kPrismTets[3][4] = {{0, 1, 2, 3}, {1, 2, 3, 4}, {2, 3, 4, 5}};

// Vertices of both meshes in one numbering: the surface's, then the volume's own.
struct Vertices {
  std::vector<Vec3> position;
  std::vector<uint8_t> box;
  // Neighbours whose mean the vertex moves towards (CSR); empty for fixed vertices.
  std::vector<int32_t> start, neighbours;
  std::vector<int32_t> volume_of;      // unified -> volume vertex, or -1
  std::vector<int32_t> from_volume;    // volume vertex -> unified
};

struct Cell {
  const int32_t* v;  // volume vertex ids
  int n;             // 4, 5 or 6
};

template <typename F>
void ForEachCell(const VolumeMesh& m, F f) {
  for (const auto& c : m.tets) f(Cell{c.data(), 4});
  for (const auto& c : m.pyramids) f(Cell{c.data(), 5});
  for (const auto& c : m.prisms) f(Cell{c.data(), 6});
}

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

}  // namespace

absl::Status SmoothMeshes(const VolumeGeometry& geometry, const SmoothingOptions& options,
                          const ExecutionContext& context, InterfaceMesh* surface,
                          VolumeMesh* volume, SmoothingReport* report) {
  if (options.iterations <= 0) return absl::OkStatus();
  const int threads = std::max(1, options.threads);
  const size_t ns = surface->num_vertices();
  const SurfaceTopology topology = AnalyseTopology(*surface, geometry.dims);
  const BoxPlanes planes = MakeBoxPlanes(geometry);

  Vertices vx;
  vx.position.assign(surface->positions.begin(), surface->positions.end());
  vx.box = topology.box;
  vx.volume_of.assign(ns, -1);
  // The volume's vertices: those on the surface by grid point, the others appended.
  std::vector<Cell> cells;
  if (volume != nullptr) {
    absl::flat_hash_map<uint64_t, int32_t> surface_at;
    auto key = [](const GridPoint& g) {
      return (uint64_t{static_cast<uint32_t>(g.z)} << 42) ^ (uint64_t{static_cast<uint32_t>(g.y)} << 21) ^
             uint64_t{static_cast<uint32_t>(g.x)};
    };
    surface_at.reserve(ns);
    for (size_t v = 0; v < ns; ++v) surface_at[key(surface->grid[v])] = static_cast<int32_t>(v);
    vx.from_volume.resize(volume->num_vertices());
    for (size_t v = 0; v < volume->num_vertices(); ++v) {
      const auto it = surface_at.find(key(volume->grid[v]));
      if (it != surface_at.end()) {
        vx.from_volume[v] = it->second;
        vx.volume_of[it->second] = static_cast<int32_t>(v);
      } else {
        vx.from_volume[v] = static_cast<int32_t>(vx.position.size());
        vx.position.push_back(volume->positions[v]);
        vx.box.push_back(BoxMask(volume->grid[v], geometry.dims));
        vx.volume_of.push_back(static_cast<int32_t>(v));
      }
    }
    ForEachCell(*volume, [&](const Cell& c) { cells.push_back(c); });
  }
  const size_t nu = vx.position.size();

  // Neighbours. Surface vertices by role; volume-only vertices along the cells' edges.
  vx.start.assign(nu + 1, 0);
  {
    std::vector<std::vector<int32_t>> volume_neighbours;
    if (volume != nullptr) {
      volume_neighbours.resize(nu - ns);
      static constexpr int kTetEdges[6][2] = {{0, 1}, {0, 2}, {0, 3}, {1, 2}, {1, 3}, {2, 3}};
      static constexpr int kPyramidEdges[8][2] = {{0, 1}, {1, 2}, {2, 3}, {3, 0},
                                                  {0, 4}, {1, 4}, {2, 4}, {3, 4}};
      static constexpr int kPrismEdges[9][2] = {{0, 1}, {1, 2}, {2, 0}, {3, 4}, {4, 5},
                                                {5, 3}, {0, 3}, {1, 4}, {2, 5}};
      for (const Cell& c : cells) {
        const int(*edges)[2] = c.n == 4 ? kTetEdges : c.n == 5 ? kPyramidEdges : kPrismEdges;
        const int ne = c.n == 4 ? 6 : c.n == 5 ? 8 : 9;
        for (int e = 0; e < ne; ++e) {
          const int32_t a = vx.from_volume[c.v[edges[e][0]]], b = vx.from_volume[c.v[edges[e][1]]];
          if (a >= static_cast<int32_t>(ns)) volume_neighbours[a - ns].push_back(b);
          if (b >= static_cast<int32_t>(ns)) volume_neighbours[b - ns].push_back(a);
        }
      }
      for (auto& n : volume_neighbours) {
        std::sort(n.begin(), n.end());
        n.erase(std::unique(n.begin(), n.end()), n.end());
      }
    }
    for (size_t u = 0; u < nu; ++u) {
      if (u < ns) {
        switch (topology.role[u]) {
          case VertexRole::kPatch:
            vx.neighbours.insert(vx.neighbours.end(),
                                 topology.neighbours.begin() + topology.neighbour_start[u],
                                 topology.neighbours.begin() + topology.neighbour_start[u + 1]);
            break;
          case VertexRole::kCurve:
            vx.neighbours.push_back(topology.curve_neighbours[u][0]);
            vx.neighbours.push_back(topology.curve_neighbours[u][1]);
            break;
          case VertexRole::kCorner:
            break;
        }
      } else {
        const auto& n = volume_neighbours[u - ns];
        vx.neighbours.insert(vx.neighbours.end(), n.begin(), n.end());
      }
      vx.start[u + 1] = static_cast<int32_t>(vx.neighbours.size());
    }
  }

  // What the steps must keep: each triangle's original orientation and a share of its area,
  // each cell's positive volume (a share of its original).
  const size_t nt = surface->num_triangles();
  std::vector<std::array<float, 3>> normal0(nt);
  std::vector<float> area0(nt);
  for (size_t t = 0; t < nt; ++t) {
    const Triangle& tri = surface->triangles[t];
    const Vec3 n = Cross(Sub(vx.position[tri[1]], vx.position[tri[0]]),
                         Sub(vx.position[tri[2]], vx.position[tri[0]]));
    const double len = std::sqrt(Dot(n, n));
    normal0[t] = {static_cast<float>(n[0] / len), static_cast<float>(n[1] / len),
                  static_cast<float>(n[2] / len)};
    area0[t] = static_cast<float>(len);
  }
  std::vector<float> volume0(cells.size());
  auto unified = [&](int32_t volume_vertex) { return vx.from_volume[volume_vertex]; };
  for (size_t c = 0; c < cells.size(); ++c) {
    volume0[c] = static_cast<float>(
        MinTet6(cells[c].v, cells[c].n, [&](int32_t v) { return vx.position[unified(v)]; }));
  }

  std::vector<Vec3> d(nu);
  std::vector<float> scale(nu);
  std::vector<std::atomic<uint8_t>> offending(nu);
  constexpr int64_t kBlock = 8192;
  const int64_t vblocks = (static_cast<int64_t>(nu) + kBlock - 1) / kBlock;
  const int64_t tblocks = (static_cast<int64_t>(nt) + kBlock - 1) / kBlock;
  const int64_t cblocks = (static_cast<int64_t>(cells.size()) + kBlock - 1) / kBlock;
  std::vector<double> weights;
  for (int i = 0; i < options.iterations; ++i) {
    weights.push_back(options.lambda);
    if (options.method == SmoothingMethod::kTaubin) weights.push_back(options.mu);
  }
  int64_t limited = 0;
  for (size_t step = 0; step < weights.size(); ++step) {
    MMT_RETURN_IF_ERROR(context.CheckContinue());
    const double w = weights[step];
    // The step's moves, from the current positions (all vertices at once).
    ParallelFor(threads, vblocks, [&](int, int64_t b) {
      for (int64_t u = b * kBlock; u < std::min<int64_t>(nu, (b + 1) * kBlock); ++u) {
        const int32_t s = vx.start[u], e = vx.start[u + 1];
        scale[u] = 1.0f;
        offending[u].store(0, std::memory_order_relaxed);
        if (s == e) {
          d[u] = {0, 0, 0};
          continue;
        }
        Vec3 mean = {0, 0, 0};
        for (int32_t k = s; k < e; ++k) {
          for (int a = 0; a < 3; ++a) mean[a] += vx.position[vx.neighbours[k]][a];
        }
        const Vec3& p = vx.position[u];
        const Vec3 m = {w * (mean[0] / (e - s) - p[0]), w * (mean[1] / (e - s) - p[1]),
                        w * (mean[2] / (e - s) - p[2])};
        d[u] = planes.Project(m, vx.box[u]);
      }
      return absl::OkStatus();
    }).IgnoreError();
    // Scale back the moves of the vertices of elements the step would spoil, until none is.
    auto moved = [&](int32_t u) {
      const Vec3& p = vx.position[u];
      const float s = scale[u];
      return Vec3{p[0] + s * d[u][0], p[1] + s * d[u][1], p[2] + s * d[u][2]};
    };
    for (int round = 0;; ++round) {
      std::atomic<bool> any{false};
      ParallelFor(threads, tblocks, [&](int, int64_t b) {
        for (int64_t t = b * kBlock; t < std::min<int64_t>(nt, (b + 1) * kBlock); ++t) {
          const Triangle& tri = surface->triangles[t];
          const Vec3 p0 = moved(tri[0]);
          const Vec3 n = Cross(Sub(moved(tri[1]), p0), Sub(moved(tri[2]), p0));
          const double along = n[0] * normal0[t][0] + n[1] * normal0[t][1] + n[2] * normal0[t][2];
          if (!(along > 0.05 * area0[t])) {  // flipped, or shrunk to a sliver of its area
            for (int32_t v : tri) offending[v].store(1, std::memory_order_relaxed);
            any.store(true, std::memory_order_relaxed);
          }
        }
        return absl::OkStatus();
      }).IgnoreError();
      ParallelFor(threads, cblocks, [&](int, int64_t b) {
        for (int64_t c = b * kBlock; c < std::min<int64_t>(cells.size(), (b + 1) * kBlock); ++c) {
          const Cell& cell = cells[c];
          if (!(MinTet6(cell.v, cell.n, [&](int32_t v) { return moved(unified(v)); }) >
                0.05 * volume0[c])) {
            for (int k = 0; k < cell.n; ++k) offending[unified(cell.v[k])].store(1, std::memory_order_relaxed);
            any.store(true, std::memory_order_relaxed);
          }
        }
        return absl::OkStatus();
      }).IgnoreError();
      if (!any.load()) break;
      // Halve for a few rounds, then give up on the vertex's move (the previous state is valid,
      // so this ends: every round with a spoilt element stops a vertex that still moves).
      for (size_t u = 0; u < nu; ++u) {
        if (offending[u].load(std::memory_order_relaxed) && scale[u] > 0) {
          scale[u] = round < 4 ? scale[u] * 0.5f : 0.0f;
          ++limited;
        }
        offending[u].store(0, std::memory_order_relaxed);
      }
    }
    ParallelFor(threads, vblocks, [&](int, int64_t b) {
      for (int64_t u = b * kBlock; u < std::min<int64_t>(nu, (b + 1) * kBlock); ++u) {
        vx.position[u] = moved(static_cast<int32_t>(u));
      }
      return absl::OkStatus();
    }).IgnoreError();
    context.ReportProgress("smooth", static_cast<double>(step + 1) / weights.size());
  }
  // Back into the meshes.
  for (size_t v = 0; v < ns; ++v) surface->positions[v] = vx.position[v];
  if (volume != nullptr) {
    for (size_t v = 0; v < volume->num_vertices(); ++v) volume->positions[v] = vx.position[vx.from_volume[v]];
  }
  if (report != nullptr) report->limited_moves = limited;
  return absl::OkStatus();
}

}  // namespace mmt
