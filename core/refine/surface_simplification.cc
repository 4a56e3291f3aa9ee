#include "core/refine/surface_simplification.h"

#include <algorithm>
#include <cmath>
#include <numbers>

#include "OpenMesh/Core/Geometry/VectorT.hh"
#include "OpenMesh/Core/Utils/vector_traits.hh"

// After the two above, which it needs and does not include.
#include "OpenMesh/Core/Geometry/QuadricT.hh"

#include "absl/strings/str_format.h"
#include "core/refine/cost_order.h"
#include "core/refine/fan_embedding.h"
#include "core/refine/mesh_distance.h"
#include "core/refine/surface_topology.h"
#include "core/refine/triangle_grid.h"
#include "core/refine/triangle_intersection.h"
#include "core/status_macros.h"
#include "core/thread_pool.h"
#include "core/vec3.h"

namespace mmt {
namespace {

using Quadric = OpenMesh::Geometry::QuadricT<double>;

// Weight of the planes that hold a junction curve in place, relative to face planes.
constexpr double kCurveWeight = 10.0;
// Collapses checked at once, at most.
constexpr size_t kBatch = 256;

double Evaluate(const Quadric& q, const Vec3& p) { return q(OpenMesh::Vec3d(p[0], p[1], p[2])); }
// A p and b of the quadric p^T A p + 2 b.p + c.
Vec3 Apply(const Quadric& q, const Vec3& p) {
  return {q.xx() * p[0] + q.xy() * p[1] + q.xz() * p[2],
          q.xy() * p[0] + q.yy() * p[1] + q.yz() * p[2],
          q.xz() * p[0] + q.yz() * p[1] + q.zz() * p[2]};
}
Vec3 Linear(const Quadric& q) { return {q.xw(), q.yw(), q.zw()}; }

Quadric PlaneQuadric(const Vec3& n, const Vec3& p, double weight) {
  Quadric q(n[0], n[1], n[2], -Dot(n, p));
  q *= weight;
  return q;
}

// Cosine of a triangle's smallest angle (1 for a degenerate triangle).
double MaxCos(const Vec3& a, const Vec3& b, const Vec3& c) {
  const Vec3 e[3] = {Sub(b, a), Sub(c, b), Sub(a, c)};
  const double len[3] = {Norm(e[0]), Norm(e[1]), Norm(e[2])};
  double hi = -1.0;
  for (int k = 0; k < 3; ++k) {
    const double s = len[k] * len[(k + 2) % 3];
    if (s <= 0) return 1.0;
    hi = std::max(hi, -Dot(e[k], e[(k + 2) % 3]) / s);
  }
  return hi;
}

// The largest side of the mesh's bounding box (mm).
double Extent(const InterfaceMesh& mesh) {
  if (mesh.num_vertices() == 0) return 1.0;
  Vec3 lo = mesh.positions[0], hi = lo;
  for (const Vec3& p : mesh.positions) {
    for (int k = 0; k < 3; ++k) {
      lo[k] = std::min(lo[k], p[k]);
      hi[k] = std::max(hi[k], p[k]);
    }
  }
  return std::max({hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2], 1e-300});
}

double MaxDistance(const SimplifyOptions& o, const VolumeGeometry& g) {
  if (o.max_distance_mm >= 0) return o.max_distance_mm;
  return 0.5 * std::min({g.spacing[0], g.spacing[1], g.spacing[2]});
}

int PlaneAxes(uint8_t box) {
  int n = 0;
  for (int a = 0; a < 3; ++a) n += (box >> (2 * a) & 3) != 0;
  return n;
}

struct Candidate {
  double cost;           // squared RMS distance (mm^2)
  int32_t from, to;      // `from` merges into `to`
  Vec3 p;                // where the merged vertex goes
  uint32_t scatter = 0;  // Scatter(), kept
  // Equal costs (flat parts) in an order scattered over the mesh, not vertex order, which
  // follows the sweep: neighbours in the order would touch each other and fill batches badly.
  uint32_t Scatter() const {
    uint64_t h =
        (static_cast<uint64_t>(static_cast<uint32_t>(from)) << 32) | static_cast<uint32_t>(to);
    h *= 0x9E3779B97F4A7C15ull;
    return static_cast<uint32_t>(h >> 32);
  }
  bool operator<(const Candidate& o) const {
    if (cost != o.cost) return cost < o.cost;
    if (scatter != o.scatter) return scatter < o.scatter;
    if (from != o.from) return from < o.from;
    return to < o.to;
  }
};

class Simplifier {
  // Input vertices and the triangles that are to carry them: (input vertex, triangle).
  using Pending = std::vector<std::pair<int32_t, int32_t>>;
  struct StarTriangle {
    int32_t id;
    Triangle ids;
    PlanarTriangle tri;  // after the collapse
    Box3 box;
    bool changed;  // moved or renamed
  };
  struct AfterTriangle {
    int32_t id;
    std::array<Vec3, 3> corners;
  };
  // What one worker needs to check collapses.
  struct Scratch {
    std::vector<int32_t> lists[4];
    std::vector<std::array<int32_t, 2>> sig[4];
    std::vector<StarTriangle> star;
    std::vector<AfterTriangle> after;
    // Link vertices of the collapse being checked, and whether the triangles around each
    // after it form an embedded fan (UmbrellaEmbedded): 1 yes, 0 no, 2 not yet known.
    std::vector<std::pair<int32_t, int>> umbrella;
    // Per star triangle (changed ones only): where each corner is in `umbrella` (-1 for v).
    std::vector<std::array<int32_t, 3>> corner_umbrella;
    // Per star triangle: its corners projected on the plane of the fans (e1, e2 of the
    // collapse, in IntersectionFree).
    std::vector<std::array<std::array<double, 2>, 3>> flat;
  };
  // Coarse cells of space claimed by the collapses of one batch: collapses whose claims are
  // disjoint read and write disjoint parts of the mesh, so checking them all against the state
  // before the batch and applying them in order is the same as doing one after the other.
  struct Claims {
    Vec3 origin{};
    double inverse_cell = 1.0;
    int64_t n[3] = {1, 1, 1};
    std::vector<uint32_t> stamp;  // per cell: the batch that claimed it
    uint32_t batch = 0;
  };
  // Claim cells, inclusive, per axis.
  struct ClaimRange {
    int32_t lo[3], hi[3];
  };
  // Changes of the signed volumes of region components a collapse makes: (component, mm^3).
  using VolumeChanges = std::vector<std::pair<int32_t, double>>;
  struct Slot {
    int32_t from, to;
    Vec3 p;
    double cost;
    bool valid;
    Pending pending;
    VolumeChanges volumes;
    // For a valid collapse: the triangles around v after it, each with whether
    // MakePlanarTriangle finds it degenerate then (found by the check, kept for GridInsert).
    std::vector<std::pair<int32_t, uint8_t>> degenerate;
  };

 public:
  Simplifier(const InterfaceMesh& mesh, const VolumeGeometry& geometry,
             const SimplifyOptions& options, int threads)
      : in_(mesh),
        options_(options),
        topology_(AnalyseTopology(mesh, geometry.dims, threads)),
        planes_(MakeBoxPlanes(geometry)),
        pos_(mesh.positions.begin(), mesh.positions.end()),
        tris_(mesh.triangles.begin(), mesh.triangles.end()),
        tri_alive_(mesh.num_triangles(), 1),
        vertex_alive_(mesh.num_vertices(), 1),
        quadric_(mesh.num_vertices()),
        weight_(mesh.num_vertices(), 0.0),
        tris_of_(mesh.num_vertices()),
        curve_(topology_.curve_neighbours),
        max_cos_(std::cos(options.min_angle_deg * std::numbers::pi / 180.0)),
        tolerance_(1e-10 * Extent(mesh)),
        max_distance2_(MaxDistance(options, geometry) * MaxDistance(options, geometry)),
        carried_head_(mesh.num_triangles(), -1),
        carried_next_(mesh.num_vertices(), -1),
        alive_triangles_(static_cast<int64_t>(mesh.num_triangles())),
        box_(mesh.num_triangles()),
        degenerate_(mesh.num_triangles(), 0),
        version_(mesh.num_triangles(), 0),
        claimed_(mesh.num_vertices(), 0) {
    {
      std::vector<int32_t> degree(pos_.size(), 0);
      for (const Triangle& tri : tris_) {
        for (int32_t v : tri) ++degree[v];
      }
      for (size_t v = 0; v < pos_.size(); ++v) tris_of_[v].reserve(degree[v]);
    }
    for (size_t t = 0; t < tris_.size(); ++t) {
      for (int32_t v : tris_[t]) tris_of_[v].push_back(static_cast<int32_t>(t));
      const std::array<Vec3, 3> corners = {pos_[tris_[t][0]], pos_[tris_[t][1]],
                                           pos_[tris_[t][2]]};
      box_[t] = Box3::Of(corners);
      degenerate_[t] = MakePlanarTriangle(corners, tolerance_).degenerate;
    }
    // Each input vertex carried by one of its triangles.
    for (size_t v = tris_of_.size(); v-- > 0;) {
      if (tris_of_[v].empty()) continue;
      const int32_t t = tris_of_[v][0];
      carried_next_[v] = carried_head_[t];
      carried_head_[t] = static_cast<int32_t>(v);
    }
    FindComponents();
    // Face planes, area-weighted.
    for (size_t t = 0; t < tris_.size(); ++t) {
      const Triangle& tri = tris_[t];
      const Vec3 n = Cross(Sub(pos_[tri[1]], pos_[tri[0]]), Sub(pos_[tri[2]], pos_[tri[0]]));
      const double twice_area = Norm(n);
      if (twice_area <= 0) continue;
      const Quadric q = PlaneQuadric(Scale(n, 1.0 / twice_area), pos_[tri[0]], 0.5 * twice_area);
      for (int32_t v : tri) {
        quadric_[v] += q;
        weight_[v] += 0.5 * twice_area;
      }
    }
    // Junction curves: planes through each curve edge, perpendicular to its triangles.
    for (size_t v = 0; v < mesh.num_vertices(); ++v) {
      if (topology_.role[v] != VertexRole::kCurve) continue;
      for (int32_t w : topology_.curve_neighbours[v]) {
        if (w < static_cast<int32_t>(v)) continue;
        const Vec3 e = Sub(pos_[w], pos_[v]);
        for (int32_t t : tris_of_[v]) {
          const Triangle& tri = tris_[t];
          if (tri[0] != w && tri[1] != w && tri[2] != w) continue;
          const Vec3 n = Cross(Sub(pos_[tri[1]], pos_[tri[0]]), Sub(pos_[tri[2]], pos_[tri[0]]));
          const Vec3 m = Cross(e, n);
          const double len = Norm(m);
          if (len <= 0) continue;
          const Quadric q = PlaneQuadric(Scale(m, 1.0 / len), pos_[v], kCurveWeight * Dot(e, e));
          quadric_[v] += q;
          quadric_[w] += q;
        }
      }
    }
  }

  absl::StatusOr<std::vector<SimplifyLevel>> Run(const ExecutionContext& context, int threads) {
    // The levels as triangle counts, largest first; `order`: where each goes in the output
    // (the fractions', then the target counts', each in the order asked for).
    const int64_t initial = alive_triangles_;
    struct Goal {
      int64_t triangles;
      size_t order;
    };
    std::vector<Goal> goals;
    for (double f : options_.fractions)
      goals.push_back({static_cast<int64_t>(std::llround(f * initial)), goals.size()});
    for (int64_t n : options_.target_triangles) goals.push_back({n, goals.size()});
    if (goals.empty()) goals.push_back({0, 0});  // only the error bound stops it
    std::stable_sort(goals.begin(), goals.end(),
                     [](const Goal& x, const Goal& y) { return x.triangles > y.triangles; });
    std::vector<SimplifyLevel> out(goals.size());
    auto snapshot = [&](size_t g) {
      const size_t i = goals[g].order;
      out[i] = Snapshot();
      if (i < options_.fractions.size()) {
        out[i].fraction = options_.fractions[i];
      } else if (!options_.target_triangles.empty()) {
        out[i].target_triangles = goals[g].triangles;
        out[i].fraction = static_cast<double>(goals[g].triangles) /
                          static_cast<double>(std::max<int64_t>(1, initial));
      }
    };
    const double max_cost = options_.max_error_mm * options_.max_error_mm;
    size_t level = 0;
    const int64_t final_target = goals.back().triangles;
    auto target_of = [&](size_t l) { return goals[l].triangles; };
    while (level < goals.size() && alive_triangles_ <= target_of(level)) snapshot(level++);
    std::vector<Candidate> candidates;
    std::vector<CostKey> order, order_scratch;  // index: into candidates
    // Per candidate (by place in `order`): its claim cells, and the batch they were found for.
    std::vector<ClaimRange> range_of;
    std::vector<uint64_t> range_batch;
    uint64_t batches = 0;        // formed so far, over all passes
    std::vector<size_t> window;  // candidates a batch may look at
    std::vector<uint32_t> locked_pass(pos_.size(), 0);
    WorkerTeam team(std::max(1, threads));
    scratch_.resize(team.size());
    // The batch: its first batch_size slots. Slots are kept from batch to batch, so that their
    // lists keep their storage.
    std::vector<Slot> batch(kBatch);
    size_t batch_size = 0;
    for (uint32_t pass = 1; level < goals.size(); ++pass) {
      MMT_RETURN_IF_ERROR(context.CheckContinue());
      // Every edge's cheapest allowed collapse, from the current mesh, and the grid for the
      // pass, built alongside.
      CandidatesAndGrid(threads, &candidates);
      if (candidates.empty()) break;
      // Take the cheapest half of this pass's candidates (but no more than the next level needs),
      // in order, so that collapses stay cheapest-first across passes.
      const int64_t needed = alive_triangles_ - target_of(level);
      const size_t limit = std::max<size_t>(
          1, std::min<size_t>(candidates.size() / 2 + 1, static_cast<size_t>(needed / 2 + 1)));
      // The batches look at the first `take` first; the rest only if the pass gets that far
      // (candidates refused again and again must not block it).
      const size_t take = std::min(candidates.size(), limit);
      // Sorted as small keys (cost, scatter, index), in Candidate's order: by radix on (cost,
      // scatter), then ties of both (rare) by the candidates' ends.
      order.resize(candidates.size());
      for (size_t i = 0; i < candidates.size(); ++i) {
        order[i] = {candidates[i].cost, candidates[i].scatter, static_cast<int32_t>(i)};
      }
      SortByCost(&order, &order_scratch);
      for (size_t i = 0; i + 1 < order.size();) {
        size_t j = i + 1;
        while (j < order.size() && order[j].cost == order[i].cost &&
               order[j].scatter == order[i].scatter) {
          ++j;
        }
        if (j - i > 1) {
          std::sort(order.begin() + i, order.begin() + j, [&](const CostKey& x, const CostKey& y) {
            return candidates[x.index] < candidates[y.index];
          });
        }
        i = j;
      }
      if (order.front().cost > max_cost) break;
      size_t collapsed = 0;
      bool stop = false, exhausted = false;
      range_of.resize(order.size());
      range_batch.assign(order.size(), 0);
      std::vector<size_t> retry, deferred;  // candidates that overlapped a batch, in order
      for (size_t c = 0; !stop && (retry.size() > 0 || (!exhausted && c < candidates.size()));) {
        MMT_RETURN_IF_ERROR(context.CheckContinue());
        // A batch: candidates in order whose claims are disjoint; those that overlap it wait
        // for the next batch, ahead of new ones. Which candidate goes into which batch depends
        // on the mesh only, not on the number of threads.
        ++claims_.batch;
        ++batches;
        batch_size = 0;
        deferred.clear();
        // The claim cells of the candidates this batch may look at, found by all workers a
        // chunk at a time, in the order they are looked at: the mesh does not change while a
        // batch forms.
        window.clear();
        for (size_t r = 0; r < retry.size() && r < 4 * kBatch; ++r) window.push_back(retry[r]);
        const size_t window_end = std::min(c + 4 * kBatch, c < take ? take : order.size());
        for (size_t w = c; w < window_end; ++w) window.push_back(w);
        size_t window_next = 0;  // window[window_next..] not yet looked at
        auto range_for = [&](size_t index, const Candidate& k) {
          if (range_batch[index] == batches) return range_of[index];
          while (window_next < window.size() && window[window_next] != index) ++window_next;
          if (window_next == window.size() || team.size() == 1)
            return ClaimRangeOf(k.from, k.to, k.p);
          const size_t end = std::min(window.size(), window_next + 64 * team.size());
          team.Run(static_cast<int64_t>(end - window_next), [&](int, int64_t i) {
            const size_t at = window[window_next + i];
            const Candidate& a = candidates[order[at].index];
            if (locked_pass[a.from] == pass || locked_pass[a.to] == pass ||
                !vertex_alive_[a.from] || !vertex_alive_[a.to]) {
              return;
            }
            range_of[at] = ClaimRangeOf(a.from, a.to, a.p);
            range_batch[at] = batches;
          });
          window_next = end;
          return range_of[index];
        };
        // 0: drop it, 1: in the batch, 2: wait.
        auto consider = [&](size_t index) {
          const Candidate& k = candidates[order[index].index];
          // A vertex takes part in one collapse per pass.
          if (locked_pass[k.from] == pass || locked_pass[k.to] == pass || !vertex_alive_[k.from] ||
              !vertex_alive_[k.to]) {
            return 0;
          }
          // Neither end has changed since the pass began (else it would be locked, or gone):
          // the placement found then holds. An end in an earlier claim's neighbourhood: Claim
          // would refuse it, so its claim cells are not needed.
          if (claimed_[k.from] == claims_.batch || claimed_[k.to] == claims_.batch) return 2;
          const ClaimRange range = range_for(index, k);
          if (!Claim(k.from, k.to, range)) return 2;
          Slot& slot = batch[batch_size++];
          slot.from = k.from;
          slot.to = k.to;
          slot.p = k.p;
          slot.cost = k.cost;
          return 1;
        };
        // At most 4 kBatch of them are looked at per batch; the rest wait, in order.
        for (size_t r = 0; r < retry.size(); ++r) {
          if (batch_size == kBatch || r >= 4 * kBatch || consider(retry[r]) == 2)
            deferred.push_back(retry[r]);
        }
        for (size_t scanned = 0;
             !exhausted && c < candidates.size() && batch_size < kBatch && scanned < 4 * kBatch;
             ++scanned, ++c) {
          if (order[c].cost > max_cost) {
            exhausted = true;
            break;
          }
          if (consider(c) == 2) deferred.push_back(c);
        }
        retry.swap(deferred);
        team.Run(static_cast<int64_t>(batch_size), [&](int worker, int64_t i) {
          Slot& slot = batch[i];
          Scratch& scratch = scratch_[worker];
          slot.valid = Valid(slot.from, slot.to, slot.p, scratch, &slot.pending, &slot.volumes);
          slot.degenerate.clear();
          if (slot.valid) {
            for (const StarTriangle& t : scratch.star) {
              slot.degenerate.push_back({t.id, static_cast<uint8_t>(t.tri.degenerate)});
            }
          }
        });
        for (size_t b = 0; b < batch_size; ++b) {
          const Slot& slot = batch[b];
          if (!slot.valid) continue;
          Collapse(slot.from, slot.to, slot.p, slot.pending, slot.degenerate);
          for (const auto& [c, d] : slot.volumes) volume_[c] += d;
          if (grid_.added() > grid_.built()) RebuildGrid();
          locked_pass[slot.to] = pass;
          max_error_ = std::max(max_error_, std::sqrt(std::max(0.0, slot.cost)));
          while (level < goals.size() && alive_triangles_ <= target_of(level)) snapshot(level++);
          if (level == goals.size() || ++collapsed == limit) {
            stop = true;
            break;
          }
        }
      }
      context.ReportProgress(
          "simplify", static_cast<double>(initial - alive_triangles_) /
                          std::max<double>(1.0, static_cast<double>(initial - final_target)));
      if (collapsed == 0) break;  // nothing left that may collapse
    }
    // Levels not reached (the error bound, or nothing left to collapse): the mesh as it is.
    while (level < goals.size()) snapshot(level++);
    return out;
  }

 private:
  // Distinct current neighbours of v, sorted, into `out`; with kAbove, only those after v.
  template <bool kAbove = false>
  void Neighbours(int32_t v, std::vector<int32_t>* out) const {
    out->clear();
    for (int32_t t : tris_of_[v]) {
      for (int32_t w : tris_[t]) {
        if (kAbove ? w > v : w != v) out->push_back(w);
      }
    }
    // Few elements: insertion sort.
    int32_t* a = out->data();
    for (size_t i = 1; i < out->size(); ++i) {
      const int32_t x = a[i];
      size_t j = i;
      for (; j > 0 && a[j - 1] > x; --j) a[j] = a[j - 1];
      a[j] = x;
    }
    out->erase(std::unique(out->begin(), out->end()), out->end());
  }

  bool Allowed(int32_t u, int32_t v) const {
    const VertexRole ru = topology_.role[u];
    if (ru == VertexRole::kCorner) return false;
    if (topology_.box[u] & ~topology_.box[v]) return false;  // u would leave a box plane
    // A curve vertex only into its neighbours along the curve.
    if (ru == VertexRole::kCurve && curve_[u][0] != v && curve_[u][1] != v) return false;
    return true;
  }

  // Every alive edge's cheaper allowed direction (unordered), and RebuildGrid(), which reads
  // and writes none of what the candidates read and write, as the loop's first item.
  void CandidatesAndGrid(int threads, std::vector<Candidate>* out) {
    constexpr int64_t kBlock = 16384;
    const int64_t n = static_cast<int64_t>(pos_.size());
    const int64_t blocks = (n + kBlock - 1) / kBlock;
    std::vector<std::vector<Candidate>> parts(blocks);
    ParallelFor(threads, blocks + 1, [&](int, int64_t item) {
      if (item == 0) {
        RebuildGrid();
        return absl::OkStatus();
      }
      const int64_t b = item - 1;
      std::vector<int32_t> nbrs;
      for (int64_t v = b * kBlock; v < std::min(n, (b + 1) * kBlock); ++v) {
        if (!vertex_alive_[v]) continue;
        Neighbours</*kAbove=*/true>(static_cast<int32_t>(v), &nbrs);
        for (int32_t w : nbrs) {
          Vec3 pa, pb;
          double ca = 0, cb = 0;
          const int32_t a = static_cast<int32_t>(v);
          // With the same freedom at both ends the placement is symmetric: one evaluation.
          const bool same =
              topology_.role[a] == topology_.role[w] && topology_.box[a] == topology_.box[w];
          const bool ab = Place(a, w, &pa, &ca);
          const bool ba = same ? ab : Place(w, a, &pb, &cb);
          if (same) cb = ca;
          if (!ab && !ba) continue;
          const bool use_ab = ab && (!ba || ca <= cb);
          parts[b].push_back(use_ab ? Candidate{ca, a, w, pa} : Candidate{cb, w, a, pb});
          parts[b].back().scatter = parts[b].back().Scatter();
        }
      }
      return absl::OkStatus();
    }).IgnoreError();
    out->clear();
    for (const auto& part : parts) out->insert(out->end(), part.begin(), part.end());
  }

  // Where u merging into v goes, and the cost; false when the rules forbid it.
  bool Place(int32_t u, int32_t v, Vec3* p, double* cost) const {
    if (!Allowed(u, v)) return false;
    Quadric q = quadric_[u];
    q += quadric_[v];
    const double w = std::max(weight_[u] + weight_[v], 1e-300);
    const Vec3 &a = pos_[u], &b = pos_[v];
    const bool same =
        topology_.role[u] == topology_.role[v] && topology_.box[u] == topology_.box[v];
    Vec3 candidates[4] = {b};
    int count = 1;
    if (same) {
      candidates[count++] = a;
      candidates[count++] = Scale(Add(a, b), 0.5);
      const int axes = PlaneAxes(topology_.box[u]);
      if (topology_.role[u] == VertexRole::kCurve || axes == 2) {
        // On the segment a-b (a curve, or a box edge).
        const Vec3 d = Sub(b, a);
        const double dad = Dot(d, Apply(q, d));
        if (dad > 0) {
          const double t = -(Dot(d, Apply(q, a)) + Dot(Linear(q), d)) / dad;
          candidates[count++] = Add(a, Scale(d, std::clamp(t, 0.0, 1.0)));
        }
      } else if (axes == 1) {
        // In the box plane through b.
        int axis = 0;
        while (!(topology_.box[u] >> (2 * axis) & 3)) ++axis;
        const Vec3& n = planes_.normal[axis];
        Vec3 e1 = Cross(n, {1, 0, 0});
        if (Norm(e1) < 0.5) e1 = Cross(n, {0, 1, 0});
        e1 = Scale(e1, 1.0 / Norm(e1));
        const Vec3 e2 = Cross(n, e1);
        const Vec3 g = Add(Apply(q, b), Linear(q));
        const double m11 = Dot(e1, Apply(q, e1)), m12 = Dot(e1, Apply(q, e2)),
                     m22 = Dot(e2, Apply(q, e2));
        const double det = m11 * m22 - m12 * m12;
        if (std::abs(det) > 1e-12 * (m11 * m11 + m22 * m22 + 1e-300)) {
          const double s = -(m22 * Dot(e1, g) - m12 * Dot(e2, g)) / det;
          const double t = -(m11 * Dot(e2, g) - m12 * Dot(e1, g)) / det;
          candidates[count++] = Add(b, Add(Scale(e1, s), Scale(e2, t)));
        }
      } else if (axes == 0) {
        // Free: A p = -b.
        const double m[3][3] = {
            {q.xx(), q.xy(), q.xz()}, {q.xy(), q.yy(), q.yz()}, {q.xz(), q.yz(), q.zz()}};
        const double det = m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1]) -
                           m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0]) +
                           m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0]);
        const double scale = std::abs(m[0][0]) + std::abs(m[1][1]) + std::abs(m[2][2]);
        if (std::abs(det) > 1e-9 * scale * scale * scale) {
          const Vec3 r = Scale(Linear(q), -1.0);
          auto col = [&](int c, const Vec3& x) {
            double mm[3][3];
            for (int i = 0; i < 3; ++i) {
              for (int j = 0; j < 3; ++j) mm[i][j] = j == c ? x[i] : m[i][j];
            }
            return mm[0][0] * (mm[1][1] * mm[2][2] - mm[1][2] * mm[2][1]) -
                   mm[0][1] * (mm[1][0] * mm[2][2] - mm[1][2] * mm[2][0]) +
                   mm[0][2] * (mm[1][0] * mm[2][1] - mm[1][1] * mm[2][0]);
          };
          const Vec3 opt = {col(0, r) / det, col(1, r) / det, col(2, r) / det};
          // Only near the edge: far optima of nearly flat regions are numerical noise.
          const Vec3 mid = Scale(Add(a, b), 0.5);
          if (Norm(Sub(opt, mid)) < 2.0 * Norm(Sub(b, a))) candidates[count++] = opt;
        }
      }
    }
    double best = Evaluate(q, candidates[0]);
    *p = candidates[0];
    for (int k = 1; k < count; ++k) {
      const double e = Evaluate(q, candidates[k]);
      if (e < best) {
        best = e;
        *p = candidates[k];
      }
    }
    *cost = std::max(0.0, best) / w;
    return true;
  }

  // Label pairs of the triangles on edge a-b, each oriented as the triangle runs along a -> b,
  // sorted: what kind of edge it is (`all`); and the same without the triangles through `skip`
  // (`rest`).
  void Signatures(int32_t a, int32_t b, int32_t skip, std::vector<std::array<int32_t, 2>>* all,
                  std::vector<std::array<int32_t, 2>>* rest) const {
    all->clear();
    rest->clear();
    for (int32_t t : tris_of_[a]) {
      const Triangle& tri = tris_[t];
      int k = -1;
      bool has_b = false, has_skip = false;
      for (int i = 0; i < 3; ++i) {
        if (tri[i] == a) k = i;
        has_b |= tri[i] == b;
        has_skip |= tri[i] == skip;
      }
      if (!has_b) continue;
      const LabelPair& l = in_.labels[t];
      const std::array<int32_t, 2> pair = tri[(k + 1) % 3] == b
                                              ? std::array<int32_t, 2>{l[0], l[1]}
                                              : std::array<int32_t, 2>{l[1], l[0]};
      all->push_back(pair);
      if (!has_skip) rest->push_back(pair);
    }
    std::sort(all->begin(), all->end());
    std::sort(rest->begin(), rest->end());
  }
  // Two triangles of one interface, consistently oriented.
  static bool IsPatchEdge(const std::vector<std::array<int32_t, 2>>& s) {
    return s.size() == 2 && s[0][0] == s[1][1] && s[0][1] == s[1][0];
  }

  // Link condition and geometry of u (and v) moving to p.
  // Reads the mesh only: several workers check collapses at once, each with its own scratch.
  // `pending`: what Collapse must do with the input vertices the changed triangles carry.
  bool Valid(int32_t u, int32_t v, const Vec3& p, Scratch& scratch, Pending* pending,
             VolumeChanges* volumes) const {
    // The cheap rules first: the shape rule refuses about one collapse in five tried.
    if (!ShapeOk(u, v, p) || !KeepsVolumes(u, v, p, volumes)) return false;
    // Link: the common neighbours of u and v are exactly the apexes of their shared triangles.
    std::vector<int32_t>&nu = scratch.lists[0], &nv = scratch.lists[1], &common = scratch.lists[2],
    &apex = scratch.lists[3];
    auto& sig = scratch.sig;
    Neighbours(u, &nu);
    Neighbours(v, &nv);
    common.clear();
    apex.clear();
    std::set_intersection(nu.begin(), nu.end(), nv.begin(), nv.end(), std::back_inserter(common));
    for (int32_t t : tris_of_[u]) {
      const Triangle& tri = tris_[t];
      if (tri[0] != v && tri[1] != v && tri[2] != v) continue;
      for (int32_t w : tri) {
        if (w != u && w != v) apex.push_back(w);
      }
    }
    std::sort(apex.begin(), apex.end());
    apex.erase(std::unique(apex.begin(), apex.end()), apex.end());
    if (apex.empty() || common != apex) return false;
    // Edge link: no triangle (u, w, x) may become a copy of an existing (v, w, x).
    for (int32_t t : tris_of_[u]) {
      const Triangle& tri = tris_[t];
      if (tri[0] == v || tri[1] == v || tri[2] == v) continue;
      int32_t w = -1, x = -1;
      for (int32_t y : tri) {
        if (y != u) (w < 0 ? w : x) = y;
      }
      if (!std::binary_search(common.begin(), common.end(), w) ||
          !std::binary_search(common.begin(), common.end(), x)) {
        continue;
      }
      for (int32_t s : tris_of_[v]) {
        const Triangle& o = tris_[s];
        if ((o[0] == w || o[1] == w || o[2] == w) && (o[0] == x || o[1] == x || o[2] == x))
          return false;
      }
    }
    // Edges keep their kind: for each apex w the edges u-w and v-w merge into one, which must
    // look exactly like the feature edge among them (two feature edges may not merge), or like
    // the patch edges they were. Other edges of u move to v unchanged.
    for (int32_t w : apex) {
      Signatures(u, w, v, &sig[0], &sig[2]);
      Signatures(v, w, u, &sig[1], &sig[3]);
      const bool fu = !IsPatchEdge(sig[0]), fv = !IsPatchEdge(sig[1]);
      if (fu && fv) return false;
      sig[2].insert(sig[2].end(), sig[3].begin(), sig[3].end());
      std::sort(sig[2].begin(), sig[2].end());
      if (sig[2] != sig[fv ? 1 : 0]) return false;
    }
    if (!StaysClose(u, v, p, scratch, pending)) return false;
    return IntersectionFree(u, v, p, scratch);
  }

  // The surviving triangles around u and v after u merges into v at p: none flipped (or
  // turned by more than 84 degrees), none with an angle under min_angle_deg unless it had one.
  bool ShapeOk(int32_t u, int32_t v, const Vec3& p) const {
    auto check = [&](int32_t moving, int32_t other) {
      for (int32_t t : tris_of_[moving]) {
        const Triangle& tri = tris_[t];
        if (tri[0] == other || tri[1] == other || tri[2] == other) continue;  // removed
        Vec3 old_p[3], new_p[3];
        for (int k = 0; k < 3; ++k) {
          old_p[k] = pos_[tri[k]];
          new_p[k] = tri[k] == moving ? p : pos_[tri[k]];
        }
        const Vec3 n0 = Cross(Sub(old_p[1], old_p[0]), Sub(old_p[2], old_p[0]));
        const Vec3 n1 = Cross(Sub(new_p[1], new_p[0]), Sub(new_p[2], new_p[0]));
        // cos > 0.1, squared.
        const double d = Dot(n0, n1);
        if (!(d > 0 && d * d > 0.01 * Dot(n0, n0) * Dot(n1, n1))) return false;
        if (HasAngleBelow(new_p) &&
            MaxCos(new_p[0], new_p[1], new_p[2]) > MaxCos(old_p[0], old_p[1], old_p[2])) {
          return false;  // a new sliver, or a sliver made worse
        }
      }
      return true;
    };
    return check(u, v) && (p == pos_[v] || check(v, u));
  }
  // Whether triangle t has an angle whose cosine exceeds max_cos_ (degenerate: true).
  bool HasAngleBelow(const Vec3 t[3]) const {
    const Vec3 e[3] = {Sub(t[1], t[0]), Sub(t[2], t[1]), Sub(t[0], t[2])};
    const double l[3] = {Dot(e[0], e[0]), Dot(e[1], e[1]), Dot(e[2], e[2])};
    const double c2 = max_cos_ * max_cos_;
    for (int k = 0; k < 3; ++k) {
      // The angle between e[k] and -e[k + 2]: cos = -e[k].e[k+2] / (|e[k]| |e[k+2]|).
      const double s = l[k] * l[(k + 2) % 3];
      if (!(s > 0)) return true;
      const double d = -Dot(e[k], e[(k + 2) % 3]);
      if (max_cos_ >= 0 ? (d > 0 && d * d > c2 * s) : (d > 0 || d * d < c2 * s)) return true;
    }
    return false;
  }

  // Whether every region component around u and v keeps the sign of its volume (and a
  // thousandth of it) after u merges into v at p: a small closed component (a voxel's blob,
  // down to a tetrahedron) must not turn inside out, which no other rule sees (it need not
  // intersect itself, nor turn a triangle by much). The changes go to `volumes`.
  bool KeepsVolumes(int32_t u, int32_t v, const Vec3& p, VolumeChanges* volumes) const {
    volumes->clear();
    // Signed volumes relative to o: the triangles before and after have the same boundary,
    // so the difference does not depend on o, and o near them keeps it accurate.
    const Vec3& o = pos_[v];
    auto add = [&](int32_t t, const std::array<Vec3, 3>& c, double sign) {
      const double det = sign * Dot(Sub(c[0], o), Cross(Sub(c[1], o), Sub(c[2], o))) / 6.0;
      for (int side = 0; side < 2; ++side) {
        const int32_t comp = component_[t][side];
        if (comp < 0) continue;
        const double d = side == 0 ? det : -det;  // outward for labels[0]
        auto it = std::find_if(volumes->begin(), volumes->end(),
                               [&](const auto& e) { return e.first == comp; });
        if (it == volumes->end()) {
          volumes->push_back({comp, d});
        } else {
          it->second += d;
        }
      }
    };
    for (int32_t side : {u, v}) {
      const int32_t other = side == u ? v : u;
      for (int32_t t : tris_of_[side]) {
        const Triangle& tri = tris_[t];
        const bool goes = tri[0] == other || tri[1] == other || tri[2] == other;
        if (side == v && goes) continue;  // seen from u
        std::array<Vec3, 3> c;
        for (int k = 0; k < 3; ++k) c[k] = pos_[tri[k]];
        add(t, c, -1.0);
        if (goes) continue;
        for (int k = 0; k < 3; ++k) {
          if (tri[k] == u || tri[k] == v) c[k] = p;
        }
        add(t, c, 1.0);
      }
    }
    for (const auto& [comp, d] : *volumes) {
      const double before = volume_[comp], after = before + d;
      if (before > 0 ? !(after > 1e-3 * before) : !(after < 1e-3 * before)) return false;
    }
    return true;
  }

  // Whether every input vertex that the triangles around u and v carry is within
  // max_distance_ of one of the triangles around v after the collapse, and v within
  // max_distance_ of the input surface; the carriers it finds
  // go to `pending`, for Collapse. Each input vertex is carried by one triangle, initially one
  // of its own, and is checked again whenever that triangle changes: the bound holds at every
  // step for every input vertex.
  bool StaysClose(int32_t u, int32_t v, const Vec3& p, Scratch& scratch, Pending* pending) const {
    pending->clear();
    if (!std::isfinite(max_distance2_)) return true;
    // The triangles around v after the collapse, with their new corners.
    std::vector<AfterTriangle>& after = scratch.after;
    after.clear();
    for (int32_t side : {u, v}) {
      const int32_t other = side == u ? v : u;
      for (int32_t t : tris_of_[side]) {
        const Triangle& tri = tris_[t];
        if (tri[0] == other || tri[1] == other || tri[2] == other) continue;
        std::array<Vec3, 3> c;
        for (int k = 0; k < 3; ++k) c[k] = tri[k] == u || tri[k] == v ? p : pos_[tri[k]];
        after.push_back({t, c});
      }
    }
    auto distance2 = [&](const Vec3& q, const std::array<Vec3, 3>& c) {
      return PointTriangleDistance2(q, c[0], c[1], c[2]);
    };
    for (int32_t side : {u, v}) {
      for (int32_t t : tris_of_[side]) {
        if (side == v && (tris_[t][0] == u || tris_[t][1] == u || tris_[t][2] == u))
          continue;  // seen
        for (int32_t o = carried_head_[t]; o >= 0; o = carried_next_[o]) {
          const Vec3& q = in_.positions[o];
          // Its own triangle first, when it stays.
          int32_t carrier = -1;
          for (const AfterTriangle& a : after) {
            if (a.id == t && distance2(q, a.corners) <= max_distance2_) carrier = t;
          }
          for (size_t k = 0; carrier < 0 && k < after.size(); ++k) {
            if (distance2(q, after[k].corners) <= max_distance2_) carrier = after[k].id;
          }
          if (carrier < 0) return false;
          pending->push_back({o, carrier});
        }
      }
    }
    // And the other way: where the merged vertex goes lies within max_distance_ of the input
    // surface, near the input vertices the region carries (when it moves at all).
    if (p == pos_[v]) return true;
    const VertexTriangles& input = topology_.triangles_around;
    for (const auto& [o, t] : *pending) {
      for (int32_t k = input.start[o]; k < input.start[o + 1]; ++k) {
        const Triangle& tri = in_.triangles[input.triangles[k]];
        if (PointTriangleDistance2(p, in_.positions[tri[0]], in_.positions[tri[1]],
                                   in_.positions[tri[2]]) <= max_distance2_) {
          return true;
        }
      }
    }
    return false;
  }

  // Hands the input vertices carried around u and v to the carriers StaysClose found.
  void MoveCarried(int32_t u, int32_t v, const Pending& pending) {
    if (!std::isfinite(max_distance2_)) return;
    for (int32_t side : {u, v}) {
      for (int32_t t : tris_of_[side]) carried_head_[t] = -1;
    }
    for (const auto& [o, t] : pending) {
      carried_next_[o] = carried_head_[t];
      carried_head_[t] = o;
    }
  }

  // Whether u and v lie inside one patch that is flat around them, before and after the
  // collapse (every triangle's normal the same, within the tolerance). Then the triangles
  // around v after it, all facing the same way, tile the same polygon as those around u and v
  // before (the link of the disc is unchanged and the new fan winds once around p): the
  // surface covers the same points, so it cannot meet anything new.
  bool FlatInPlace(int32_t u, int32_t v, const std::vector<StarTriangle>& star) const {
    if (topology_.role[u] != VertexRole::kPatch || topology_.role[v] != VertexRole::kPatch) {
      return false;
    }
    if (star.empty() || star[0].tri.degenerate) return false;
    const Vec3& n = star[0].tri.normal;
    constexpr double kSame = 1e-12;  // 1 - cos of the largest angle between normals
    for (const StarTriangle& s : star) {
      if (s.tri.degenerate || Dot(s.tri.normal, n) < 1.0 - kSame) return false;
    }
    for (int32_t side : {u, v}) {
      for (int32_t t : tris_of_[side]) {
        const Triangle& tri = tris_[t];
        const Vec3 m = Cross(Sub(pos_[tri[1]], pos_[tri[0]]), Sub(pos_[tri[2]], pos_[tri[0]]));
        const double len = Norm(m);
        if (!(Dot(m, n) >= (1.0 - kSame) * len) || len == 0) return false;
      }
    }
    return true;
  }

  // Whether the triangles around v after the collapse meet each other or any other triangle
  // only in shared vertices and edges.
  bool IntersectionFree(int32_t u, int32_t v, const Vec3& p, Scratch& scratch) const {
    std::vector<StarTriangle>& star = scratch.star;
    star.clear();
    const bool moves = p != pos_[v];
    for (int32_t from : {u, v}) {
      const int32_t other = from == u ? v : u;
      for (int32_t t : tris_of_[from]) {
        const Triangle& tri = tris_[t];
        if (tri[0] == other || tri[1] == other || tri[2] == other) continue;
        // v's own triangles keep their shape when v stays.
        StarTriangle s{t, tri, {}, {}, from == u || moves};
        std::array<Vec3, 3> corners;
        for (int k = 0; k < 3; ++k) {
          if (s.ids[k] == u) s.ids[k] = v;
          corners[k] = s.ids[k] == v ? p : pos_[s.ids[k]];
        }
        s.box = Box3::Of(corners);
        s.tri = MakePlanarTriangle(corners, tolerance_);
        star.push_back(s);
      }
    }
    if (FlatInPlace(u, v, star)) return true;
    if (!FanEmbedded(u, v, p, star)) {
      for (size_t i = 0; i < star.size(); ++i) {
        for (size_t j = i + 1; j < star.size(); ++j) {
          if (!star[i].changed && !star[j].changed) continue;
          if (Intersect(star[i].ids, star[i].tri, star[j].ids, star[j].tri)) return false;
        }
      }
    }
    // Every other triangle near the star, once, by its current box.
    const double slack = 2 * tolerance_;
    Box3 near{p, p};
    for (StarTriangle& t : star) {
      t.box.Grow(slack);
      if (!t.changed) continue;
      for (int k = 0; k < 3; ++k) {
        near.lo[k] = std::min(near.lo[k], t.box.lo[k]);
        near.hi[k] = std::max(near.hi[k], t.box.hi[k]);
      }
    }
    // The slab of planes normal to the star's mean normal that holds every changed triangle:
    // a triangle wholly outside it cannot meet them.
    Vec3 n{0, 0, 0};
    for (const StarTriangle& t : star) {
      if (t.changed && !t.tri.degenerate) n = Add(n, t.tri.normal);
    }
    double slab_lo = Dot(n, p), slab_hi = slab_lo;
    for (const StarTriangle& t : star) {
      if (!t.changed) continue;
      for (const Vec3& c : t.tri.p) {
        const double d = Dot(n, c);
        slab_lo = std::min(slab_lo, d);
        slab_hi = std::max(slab_hi, d);
      }
    }
    const double slab_slack = slack * (std::abs(n[0]) + std::abs(n[1]) + std::abs(n[2])) +
                              1e-12 * (std::abs(slab_lo) + std::abs(slab_hi));
    slab_lo -= slab_slack;
    slab_hi += slab_slack;
    std::vector<int32_t>& changed = scratch.lists[0];  // the changed triangles of the star
    std::vector<int32_t>& reach = scratch.lists[1];    // those an other triangle's box meets
    changed.clear();
    for (size_t i = 0; i < star.size(); ++i) {
      if (star[i].changed) changed.push_back(static_cast<int32_t>(i));
    }
    // The link vertices of the changed triangles (state 2: not yet known), and whether the fan
    // around each after the collapse projects one to one (1; then no two of its triangles meet
    // but in the edges they share), found when first asked.
    auto& umbrella = scratch.umbrella;
    auto& corner_umbrella = scratch.corner_umbrella;
    umbrella.clear();
    corner_umbrella.resize(star.size());
    for (int32_t i : changed) {
      for (int k = 0; k < 3; ++k) {
        const int32_t a = star[i].ids[k];
        int32_t at = -1;
        if (a != v) {
          for (size_t j = 0; j < umbrella.size() && at < 0; ++j) {
            if (umbrella[j].first == a) at = static_cast<int32_t>(j);
          }
          if (at < 0) {
            at = static_cast<int32_t>(umbrella.size());
            umbrella.push_back({a, 2});
          }
        }
        corner_umbrella[i][k] = at;
      }
    }
    // The plane the fans are projected on: normal to the changed triangles' mean normal.
    const double n_len = Norm(n);
    const bool has_plane = n_len > 0;
    Vec3 e1{1, 0, 0}, e2{0, 1, 0};
    if (has_plane) PlaneBasis(Scale(n, 1.0 / n_len), &e1, &e2);
    // By its place in `umbrella`.
    auto embedded_at = [&](int32_t at) {
      auto& [a, state] = umbrella[at];
      if (state == 2) {
        state = topology_.role[a] == VertexRole::kPatch && has_plane &&
                        UmbrellaEmbedded(a, u, v, p, e1, e2)
                    ? 1
                    : 0;
      }
      return state == 1;
    };
    // The changed triangles projected on that plane, for the separation test of pairs with no
    // common vertex.
    auto& flat = scratch.flat;
    flat.resize(star.size());
    auto project = [&](const Vec3& x) { return std::array<double, 2>{Dot(x, e1), Dot(x, e2)}; };
    if (has_plane) {
      for (int32_t i : changed) {
        for (int k = 0; k < 3; ++k) flat[i][k] = project(star[i].tri.p[k]);
      }
    }
    // Projections further apart than this (mm) prove two triangles apart: far above the
    // rounding of the projection and below any feature.
    const double apart = 1e3 * tolerance_;
    bool hit = false;
    // Each entry once (by the grid's reporting rule), in float bounds so that the entries'
    // float boxes compare alike.
    near = TriangleGrid::FloatBounds(near);
    grid_.ForEachUntil(near, [&](const TriangleGrid::Entry& entry) {
      const int32_t t = entry.id;
      // Only the triangle's current entry (a moved or removed triangle has a newer version):
      // its float box holds the triangle's current box, so the pairs tested below include
      // every pair whose current boxes overlap.
      if (entry.version != version_[t]) return true;
      const Triangle& tri = tris_[t];
      // The star itself, and the triangles that go.
      for (int32_t w : tri) {
        if (w == u || w == v) return true;
      }
      const double d0 = Dot(n, pos_[tri[0]]), d1 = Dot(n, pos_[tri[1]]), d2 = Dot(n, pos_[tri[2]]);
      if ((d0 < slab_lo && d1 < slab_lo && d2 < slab_lo) ||
          (d0 > slab_hi && d1 > slab_hi && d2 > slab_hi))
        return true;
      reach.clear();
      const Box3 box = entry.box();  // in double once (exact), for the comparisons below
      for (int32_t i : changed) {
        if (box.Overlaps(star[i].box)) reach.push_back(i);
      }
      if (reach.empty()) return true;
      // Its plane only for an exact test; whether it is degenerate, from when it last changed.
      PlanarTriangle other;
      bool planar = false;
      const bool other_degenerate = degenerate_[t];
      std::array<std::array<double, 2>, 3> flat_other;
      bool projected = false;
      for (int32_t i : reach) {
        // A pair with a common vertex whose fan is embedded meets only where it is shared
        // (both triangles lie in that fan), which is all the exact test would allow. Degenerate
        // triangles are refused as the exact test refuses them.
        if (!star[i].tri.degenerate && !other_degenerate) {
          const Triangle& ids = star[i].ids;
          // Projections on that plane that lie on either side of a line, each corner but the
          // common ones further than `apart` from it, prove the triangles apart but where they
          // are joined (a projection does not increase distances): with no common vertex, a
          // side's line of one of them (ProjectionsApart); with one, a line through it along
          // a side (ApartAtCorner); with an edge, the edge's line (ApartAcrossEdge). These
          // need neither the fans around the common vertices nor the exact test.
          if (has_plane) {
            int shared = 0, ka[3] = {0, 0, 0}, kb[3] = {0, 0, 0};
            for (int k = 0; k < 3; ++k) {
              for (int j = 0; j < 3; ++j) {
                if (ids[k] == tri[j]) {
                  ka[shared] = k;
                  kb[shared] = j;
                  ++shared;
                }
              }
            }
            if (shared < 3) {
              if (!projected) {
                for (int k = 0; k < 3; ++k) flat_other[k] = project(pos_[tri[k]]);
                projected = true;
              }
              if (shared == 0 ? ProjectionsApart(flat[i], flat_other, apart)
                  : shared == 1
                      ? ApartAtCorner(flat[i], ka[0], flat_other, kb[0], apart)
                      : ApartAcrossEdge(flat[i], ka[0], ka[1], 3 - ka[0] - ka[1], flat_other,
                                        3 - kb[0] - kb[1], apart)) {
                continue;
              }
              if (shared == 0) goto exact;  // no fan holds both
            }
          }
          bool proven = false;
          for (int k = 0; k < 3; ++k) {
            const int32_t a = ids[k];
            if (a != v && (tri[0] == a || tri[1] == a || tri[2] == a) &&
                embedded_at(corner_umbrella[i][k])) {
              proven = true;
              break;
            }
          }
          if (proven) continue;
        }
      exact:
        if (!planar) {
          other = MakePlanarTriangle({pos_[tri[0]], pos_[tri[1]], pos_[tri[2]]}, tolerance_);
          planar = true;
        }
        if (Intersect(star[i].ids, star[i].tri, tri, other)) {
          hit = true;
          return false;
        }
      }
      return true;
    });
    return !hit;
  }

  // Whether two triangles in a plane lie more than `apart` from each other beyond the line of
  // one of their sides (a separating line; sufficient, not necessary).
  static bool ProjectionsApart(const std::array<std::array<double, 2>, 3>& a,
                               const std::array<std::array<double, 2>, 3>& b, double apart) {
    auto beyond = [apart](const std::array<std::array<double, 2>, 3>& s,
                          const std::array<std::array<double, 2>, 3>& t) {
      const double turn = (s[1][0] - s[0][0]) * (s[2][1] - s[0][1]) -
                          (s[1][1] - s[0][1]) * (s[2][0] - s[0][0]);
      if (turn == 0) return false;
      const double sign = turn > 0 ? 1.0 : -1.0;  // interior to the left of each side
      for (int k = 0; k < 3; ++k) {
        const auto &p = s[k], &q = s[(k + 1) % 3];
        const double dx = q[0] - p[0], dy = q[1] - p[1];
        // Every corner of t right of p -> q by more than apart: cross < -apart |pq|.
        const double limit = apart * std::sqrt(dx * dx + dy * dy);
        bool all = true;
        for (int j = 0; j < 3 && all; ++j) {
          all = sign * (dx * (t[j][1] - p[1]) - dy * (t[j][0] - p[0])) < -limit;
        }
        if (all) return true;
      }
      return false;
    };
    return beyond(a, b) || beyond(b, a);
  }

  // Whether two triangles in a plane whose only common corner is a[ka] = b[kb] lie on either
  // side of a line through it along a side of one of them, every other corner further than
  // `apart` from that line (but the side's own far end, which is further than `apart` from the
  // other triangle): then they meet only at that corner, and every corner of either is further
  // than `apart` from the other.
  // Two sectors of less than half a turn about a point that meet only there are split so by
  // the line of one of their four sides, but when two sides are opposite.
  static bool ApartAtCorner(const std::array<std::array<double, 2>, 3>& a, int ka,
                            const std::array<std::array<double, 2>, 3>& b, int kb,
                            double apart) {
    static constexpr int kNext[3] = {1, 2, 0}, kPrev[3] = {2, 0, 1};
    const double ox = a[ka][0], oy = a[ka][1];
    // a's other corners, then b's, from the common one.
    const auto &a1 = a[kNext[ka]], &a2 = a[kPrev[ka]], &b1 = b[kNext[kb]], &b2 = b[kPrev[kb]];
    const double x[4] = {a1[0] - ox, a2[0] - ox, b1[0] - ox, b2[0] - ox};
    const double y[4] = {a1[1] - oy, a2[1] - oy, b1[1] - oy, b2[1] - oy};
    for (int d = 0; d < 4; ++d) {
      // |side d| times the signed distance of corner j from its line.
      auto side = [&](int j) { return x[d] * y[j] - y[d] * x[j]; };
      const double limit2 = apart * apart * (x[d] * x[d] + y[d] * y[d]);
      const double mate = side(d ^ 1);  // the other corner of the side's triangle
      if (!(mate * mate > limit2)) continue;
      const int first = d < 2 ? 2 : 0;  // the other triangle's corners
      const double s0 = side(first), s1 = side(first + 1);
      // side(j) / |corner j| is the distance of the side's far end from corner j's side
      // through the common corner: that far end, on the line, is further than `apart` from
      // the other triangle too (a short side's end may lie next to the other triangle's side).
      const double r0 = x[first] * x[first] + y[first] * y[first];
      const double r1 = x[first + 1] * x[first + 1] + y[first + 1] * y[first + 1];
      if ((mate > 0 ? (s0 < 0 && s1 < 0) : (s0 > 0 && s1 > 0)) && s0 * s0 > limit2 &&
          s1 * s1 > limit2 && s0 * s0 > apart * apart * r0 && s1 * s1 > apart * apart * r1) {
        return true;
      }
    }
    return false;
  }
  // Whether two triangles in a plane whose common corners are a[a0], a[a1] (the same points
  // in b) have their third corners a[ac], b[bc] on either side of that edge's line, each
  // further than `apart` from it: then they meet only on the edge.
  static bool ApartAcrossEdge(const std::array<std::array<double, 2>, 3>& a, int a0, int a1,
                              int ac, const std::array<std::array<double, 2>, 3>& b, int bc,
                              double apart) {
    const double ox = a[a0][0], oy = a[a0][1];
    const double dx = a[a1][0] - ox, dy = a[a1][1] - oy;
    const double sa = dx * (a[ac][1] - oy) - dy * (a[ac][0] - ox);
    const double sb = dx * (b[bc][1] - oy) - dy * (b[bc][0] - ox);
    const double limit2 = apart * apart * (dx * dx + dy * dy);
    return ((sa > 0 && sb < 0) || (sa < 0 && sb > 0)) && sa * sa > limit2 && sb * sb > limit2;
  }

  // Whether the triangles around vertex a (not u or v) after u merges into v at p, projected
  // onto the plane spanned by the orthonormal e1, e2, form an embedded fan: their link is one
  // cycle, each turns counter-clockwise about a by less than half a turn (with a margin) and
  // together they wind around a once. Then the projection is one to one on them (their
  // projected sectors tile a disc around a without overlap), so no two of them meet but in the
  // edges they share. The argument of mmt::FanEmbedded, in a plane given for the collapse.
  bool UmbrellaEmbedded(int32_t a, int32_t u, int32_t v, const Vec3& p, const Vec3& e1,
                        const Vec3& e2) const {
    constexpr int kMax = 64;
    int32_t from[kMax], to[kMax];
    int k = 0;
    for (int32_t t : tris_of_[a]) {
      Triangle ids = tris_[t];
      bool has_u = false, has_v = false;
      for (int32_t w : ids) {
        has_u |= w == u;
        has_v |= w == v;
      }
      if (has_u && has_v) continue;  // goes
      if (k == kMax) return false;
      int r = 0;
      for (int i = 0; i < 3; ++i) {
        if (ids[i] == u) ids[i] = v;
        if (ids[i] == a) r = i;
      }
      from[k] = ids[(r + 1) % 3];
      to[k] = ids[(r + 2) % 3];
      ++k;
    }
    if (k < 3 || !FanLinkIsCycle(from, to, k)) return false;
    // Positions after the collapse: v at p, every other vertex where it is.
    struct AfterCollapse {
      const std::vector<Vec3>& pos;
      int32_t v;
      const Vec3& p;
      const Vec3& operator[](int32_t w) const { return w == v ? p : pos[w]; }
    };
    return FanWindsOnceInPlane(pos_[a], from, to, k, AfterCollapse{pos_, v, p}, e1, e2);
  }

  // Whether the triangles around v after the collapse (`star`), when u and v lie inside one
  // patch, form a disc that projects one-to-one onto a plane: every triangle (v, a, b) turns
  // counter-clockwise about p by less than half a turn (with a margin), and together they
  // wind around p once. Then no two of them meet but in the edges they share: two points of
  // different triangles with one projection would need overlapping projected sectors.
  // A sufficient test; false sends the caller to the pairwise one.
  bool FanEmbedded(int32_t u, int32_t v, const Vec3& p,
                   const std::vector<StarTriangle>& star) const {
    if (topology_.role[u] != VertexRole::kPatch || topology_.role[v] != VertexRole::kPatch)
      return false;
    constexpr size_t kMax = 64;
    const size_t k = star.size();
    if (k < 3 || k > kMax) return false;
    int32_t from[kMax], to[kMax];
    for (size_t i = 0; i < k; ++i) {
      const Triangle& ids = star[i].ids;
      const int r = ids[0] == v ? 0 : ids[1] == v ? 1 : 2;
      if (ids[r] != v) return false;
      from[i] = ids[(r + 1) % 3];
      to[i] = ids[(r + 2) % 3];
    }
    return mmt::FanEmbedded(p, from, to, static_cast<int>(k), pos_);
  }

  // Triangles given by vertex ids and positions: reordered so that their common vertices lead.
  bool Intersect(const Triangle& a, const PlanarTriangle& pa, const Triangle& b,
                 const PlanarTriangle& pb) const {
    const CommonCornersFirst o = OrderCommonCornersFirst(a, b);
    if (o.shared == 3) return true;
    return TrianglesIntersect(pa, o.ia, pb, o.ib, o.shared, tolerance_);
  }

  // Claims the cells around the collapse of u into v at p: everything it reads or writes lies
  // in the box of p and the vertices of the triangles around u and v. False when another
  // collapse of the batch claimed one of them.
  bool Claim(int32_t u, int32_t v, const ClaimRange& range) {
    // A vertex of an earlier claim's neighbourhood lies in a cell it claimed: a quick refusal.
    if (claimed_[u] == claims_.batch || claimed_[v] == claims_.batch) return false;
    const int32_t *lo = range.lo, *hi = range.hi;
    auto cell = [&](int64_t x, int64_t y, int64_t z) {
      return (z * claims_.n[1] + y) * claims_.n[0] + x;
    };
    for (int64_t z = lo[2]; z <= hi[2]; ++z) {
      for (int64_t y = lo[1]; y <= hi[1]; ++y) {
        for (int64_t x = lo[0]; x <= hi[0]; ++x) {
          if (claims_.stamp[cell(x, y, z)] == claims_.batch) return false;
        }
      }
    }
    for (int64_t z = lo[2]; z <= hi[2]; ++z) {
      for (int64_t y = lo[1]; y <= hi[1]; ++y) {
        for (int64_t x = lo[0]; x <= hi[0]; ++x) claims_.stamp[cell(x, y, z)] = claims_.batch;
      }
    }
    for (int32_t side : {u, v}) {
      for (int32_t t : tris_of_[side]) {
        for (int32_t w : tris_[t]) claimed_[w] = claims_.batch;
      }
    }
    return true;
  }
  // The claim cells of that box. Reads the mesh only (workers compute these at once).
  ClaimRange ClaimRangeOf(int32_t u, int32_t v, const Vec3& p) const {
    // The box of those vertices, from the triangles' boxes (one read each).
    Box3 box{p, p};
    for (int32_t side : {u, v}) {
      for (int32_t t : tris_of_[side]) {
        const Box3& b = box_[t];
        for (int k = 0; k < 3; ++k) {
          box.lo[k] = std::min(box.lo[k], b.lo[k]);
          box.hi[k] = std::max(box.hi[k], b.hi[k]);
        }
      }
    }
    box.Grow(4 * tolerance_);
    ClaimRange range;
    for (int k = 0; k < 3; ++k) {
      // Cell counts fit int32: a claim grid has at most one cell per triangle.
      const double top = static_cast<double>(claims_.n[k] - 1);
      range.lo[k] = static_cast<int32_t>(
          std::clamp((box.lo[k] - claims_.origin[k]) * claims_.inverse_cell, 0.0, top));
      range.hi[k] = static_cast<int32_t>(
          std::clamp((box.hi[k] - claims_.origin[k]) * claims_.inverse_cell, 0.0, top));
    }
    return range;
  }

  // component_ and volume_ of the input.
  void FindComponents() {
    const size_t nt = tris_.size();
    // Union-find over (triangle, side) = 2 t + side.
    std::vector<int32_t> parent(2 * nt);
    for (size_t i = 0; i < parent.size(); ++i) parent[i] = static_cast<int32_t>(i);
    auto find = [&](int32_t x) {
      while (parent[x] != x) x = parent[x] = parent[parent[x]];
      return x;
    };
    std::vector<int32_t> around;
    for (size_t a = 0; a < tris_of_.size(); ++a) {
      for (int32_t t : tris_of_[a]) {
        for (int32_t b : tris_[t]) {
          if (b <= static_cast<int32_t>(a)) continue;
          // The triangles on edge a-b: sides with one label are one surface there. Each edge
          // once, from its first triangle t; each pair of its triangles once (the union is
          // symmetric, and a triangle's two sides have two labels).
          around.clear();
          for (int32_t s : tris_of_[a]) {
            const Triangle& o = tris_[s];
            if (o[0] == b || o[1] == b || o[2] == b) around.push_back(s);
          }
          if (around.front() != t) continue;
          for (size_t i = 0; i < around.size(); ++i) {
            const int32_t r = around[i];
            for (size_t j = i + 1; j < around.size(); ++j) {
              const int32_t s = around[j];
              for (int ss = 0; ss < 2; ++ss) {
                for (int rs = 0; rs < 2; ++rs) {
                  if (in_.labels[s][ss] != in_.labels[r][rs]) continue;
                  const int32_t x = find(2 * s + ss), y = find(2 * r + rs);
                  if (x != y) parent[std::max(x, y)] = std::min(x, y);
                }
              }
            }
          }
        }
      }
    }
    component_.assign(nt, {-1, -1});
    std::vector<int32_t> id(2 * nt, -1);
    for (size_t t = 0; t < nt; ++t) {
      const Triangle& tri = tris_[t];
      const double det = Dot(pos_[tri[0]], Cross(pos_[tri[1]], pos_[tri[2]])) / 6.0;
      for (int side = 0; side < 2; ++side) {
        if (in_.labels[t][side] < 0) continue;
        const int32_t r = find(2 * t + side);
        if (id[r] < 0) {
          id[r] = static_cast<int32_t>(volume_.size());
          volume_.push_back(0.0);
        }
        component_[t][side] = id[r];
        volume_[id[r]] += side == 0 ? det : -det;
      }
    }
  }

  // The grid for this pass: cells about as large as the triangles are now.
  void RebuildGrid() {
    std::vector<int32_t> ids;
    std::vector<Box3> boxes;
    std::vector<uint32_t> versions;
    double extent = 0.0;
    Box3 bounds{pos_[0], pos_[0]};
    for (size_t t = 0; t < tris_.size(); ++t) {
      if (!tri_alive_[t]) continue;
      const Box3& b = box_[t];
      extent += std::max({b.hi[0] - b.lo[0], b.hi[1] - b.lo[1], b.hi[2] - b.lo[2]});
      for (int k = 0; k < 3; ++k) {
        bounds.lo[k] = std::min(bounds.lo[k], b.lo[k]);
        bounds.hi[k] = std::max(bounds.hi[k], b.hi[k]);
      }
      ids.push_back(static_cast<int32_t>(t));
      boxes.push_back(b);
      versions.push_back(version_[t]);
    }
    const double cell =
        ids.empty() || extent <= 0 ? 1.0 : 1.5 * extent / static_cast<double>(ids.size());
    grid_.Build(bounds, cell, 2 * static_cast<int64_t>(ids.size()) + 1, ids, boxes, versions);
    // Claim cells twice as large, at most one per triangle; the stamps start afresh.
    double claim = 2 * cell;
    for (;;) {
      int64_t total = 1;
      for (int k = 0; k < 3; ++k) {
        claims_.n[k] = std::max<int64_t>(
            1, static_cast<int64_t>(std::ceil((bounds.hi[k] - bounds.lo[k]) / claim)));
        total *= claims_.n[k];
      }
      if (total <= static_cast<int64_t>(ids.size()) + 1) break;
      claim *= 1.25;
    }
    claims_.origin = bounds.lo;
    claims_.inverse_cell = 1.0 / claim;
    claims_.stamp.assign(claims_.n[0] * claims_.n[1] * claims_.n[2], 0);
    claims_.batch = 0;
    std::fill(claimed_.begin(), claimed_.end(), 0);
  }
  // Triangle t where it is now, whose degeneracy (MakePlanarTriangle's) is `degenerate`.
  void GridInsert(int32_t t, bool degenerate) {
    const std::array<Vec3, 3> corners = {pos_[tris_[t][0]], pos_[tris_[t][1]], pos_[tris_[t][2]]};
    box_[t] = Box3::Of(corners);
    degenerate_[t] = degenerate;
    grid_.Add(t, box_[t], ++version_[t]);
  }

  // After Valid(u, v, p).
  // `degenerate`: the Slot's, from the check (the star's triangles are those around v after the
  // collapse, with the same corners in the same order).
  void Collapse(int32_t u, int32_t v, const Vec3& p, const Pending& pending,
                const std::vector<std::pair<int32_t, uint8_t>>& degenerate) {
    MoveCarried(u, v, pending);
    for (int32_t t : tris_of_[u]) {
      Triangle& tri = tris_[t];
      if (tri[0] == v || tri[1] == v || tri[2] == v) {
        tri_alive_[t] = 0;
        ++version_[t];  // its grid entries are stale
        --alive_triangles_;
        for (int32_t w : tri) {
          if (w == u) continue;
          auto& list = tris_of_[w];
          list.erase(std::find(list.begin(), list.end(), t));
        }
      } else {
        for (int32_t& w : tri) {
          if (w == u) w = v;
        }
        tris_of_[v].push_back(t);
      }
    }
    tris_of_[u].clear();
    tris_of_[u].shrink_to_fit();
    vertex_alive_[u] = 0;
    pos_[v] = p;
    for (int32_t t : tris_of_[v]) {
      auto it = std::find_if(degenerate.begin(), degenerate.end(),
                             [t](const auto& d) { return d.first == t; });
      GridInsert(t, it != degenerate.end()
                        ? it->second != 0
                        : MakePlanarTriangle({pos_[tris_[t][0]], pos_[tris_[t][1]],
                                              pos_[tris_[t][2]]},
                                             tolerance_)
                              .degenerate);
    }
    quadric_[v] += quadric_[u];
    weight_[v] += weight_[u];
    // Along a curve: u's other curve neighbour x and v become neighbours on it.
    if (topology_.role[u] == VertexRole::kCurve) {
      const int32_t x = curve_[u][0] == v ? curve_[u][1] : curve_[u][0];
      if (x != v) {
        if (topology_.role[v] == VertexRole::kCurve)
          (curve_[v][0] == u ? curve_[v][0] : curve_[v][1]) = x;
        if (topology_.role[x] == VertexRole::kCurve)
          (curve_[x][0] == u ? curve_[x][0] : curve_[x][1]) = v;
      }
    }
  }

  SimplifyLevel Snapshot() const {
    SimplifyLevel level;
    level.max_error_mm = max_error_;
    std::vector<int32_t> index(pos_.size(), -1);
    InterfaceMesh& m = level.mesh;
    for (size_t v = 0; v < pos_.size(); ++v) {
      if (!vertex_alive_[v]) continue;
      index[v] = static_cast<int32_t>(m.positions.size());
      m.positions.push_back(pos_[v]);
      m.grid.push_back(in_.grid[v]);
    }
    for (size_t t = 0; t < tris_.size(); ++t) {
      if (!tri_alive_[t]) continue;
      const Triangle& tri = tris_[t];
      m.triangles.push_back({index[tri[0]], index[tri[1]], index[tri[2]]});
      m.labels.push_back(in_.labels[t]);
    }
    return level;
  }

  const InterfaceMesh& in_;
  SimplifyOptions options_;
  SurfaceTopology topology_;
  BoxPlanes planes_;
  std::vector<Vec3> pos_;
  std::vector<Triangle> tris_;
  std::vector<uint8_t> tri_alive_, vertex_alive_;
  std::vector<Quadric> quadric_;
  std::vector<double> weight_;
  std::vector<std::vector<int32_t>> tris_of_;
  std::vector<std::array<int32_t, 2>> curve_;  // curve vertices: their neighbours along the curve
  double max_cos_;
  double tolerance_;      // of the intersection predicates, mm
  double max_distance2_;  // squared, mm^2
  // Input vertices carried by each triangle (intrusive lists: head per triangle, next per
  // input vertex), and what a pending collapse would change.
  std::vector<int32_t> carried_head_, carried_next_;
  int64_t alive_triangles_;
  double max_error_ = 0.0;
  std::vector<Scratch> scratch_;  // per worker
  TriangleGrid grid_;             // of the alive triangles, for the intersection tests
  Claims claims_;
  std::vector<Box3> box_;  // per triangle: its current bounding box
  // Per triangle: whether MakePlanarTriangle finds it degenerate (kept with box_).
  std::vector<uint8_t> degenerate_;
  // Per triangle: how often it has moved or been removed; its current grid entry has this
  // version, older entries less.
  std::vector<uint32_t> version_;
  // Per triangle and side (labels[0], labels[1]): its component of that region's surface
  // (edge-connected), or -1 for the outside of the box; per component its signed volume (mm^3,
  // positive when it bounds the region from outside, negative around a cavity).
  std::vector<std::array<int32_t, 2>> component_;
  std::vector<double> volume_;
  std::vector<uint32_t> claimed_;  // per vertex: the last batch whose claims hold it
};

}  // namespace

absl::StatusOr<std::vector<SimplifyLevel>> SimplifyInterfaceMesh(const InterfaceMesh& mesh,
                                                                 const VolumeGeometry& geometry,
                                                                 const SimplifyOptions& options,
                                                                 const ExecutionContext& context,
                                                                 int threads) {
  for (double f : options.fractions) {
    if (!(f > 0.0 && f <= 1.0)) {
      return absl::InvalidArgumentError(
          absl::StrFormat("simplification fraction %g must be in (0, 1]", f));
    }
  }
  for (int64_t n : options.target_triangles) {
    if (n < 1) {
      return absl::InvalidArgumentError(
          absl::StrFormat("simplification target %d triangles must be at least 1", n));
    }
  }
  if (!(options.max_error_mm > 0.0)) {
    return absl::InvalidArgumentError("the simplification error bound must be positive");
  }
  Simplifier s(mesh, geometry, options, threads);
  return s.Run(context, threads);
}

}  // namespace mmt
