// A uniform grid over the bounding boxes of many triangles that all move a little: finds the
// pairs whose current boxes overlap, each pair once, with a few integer compares per candidate
// (the smoothing's intersection check).
#ifndef MMT_CORE_REFINE_BOX_PAIR_GRID_H_
#define MMT_CORE_REFINE_BOX_PAIR_GRID_H_

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <functional>
#include <limits>
#include <vector>

#if defined(__SSE2__)
#include <emmintrin.h>
#endif

#include "core/refine/triangle_grid.h"

namespace mmt {

// Boxes are kept as float, rounded outwards (they contain the double boxes given).
// Invariants: every id is listed in every cell its current box touches (in the cells built,
// or, after an Update that left them, in the cells' overflow lists); cell_lo_[id] is the cell
// of its current box's low corner. The pair (a, b) with overlapping current boxes is reported
// from the one cell max(cell_lo_[a], cell_lo_[b]) (per axis), which lies in both boxes' ranges
// since the boxes overlap and the cell of a coordinate is monotone in it: so exactly once by
// a query over a's range, and once more for each further listing of b there: a box that left a
// cell in an Update and came back is listed in it again (callers that need each pair once
// deduplicate, as the smoothing's check does with its offenders).
class BoxPairGrid {
 public:
  struct FloatBox {
    float lo[3], hi[3];
    bool Overlaps(const FloatBox& o) const {
      return !(lo[0] > o.hi[0] || o.lo[0] > hi[0] || lo[1] > o.hi[1] || o.lo[1] > hi[1] ||
               lo[2] > o.hi[2] || o.lo[2] > hi[2]);
    }
  };
  static FloatBox Round(const Box3& box) {
    FloatBox f;
    for (int k = 0; k < 3; ++k) {
      // Outwards by far more than float rounding, so that the float box contains the double one.
      const double pad = 1e-6 * (std::abs(box.lo[k]) + std::abs(box.hi[k])) + 1e-30;
      f.lo[k] = static_cast<float>(box.lo[k] - pad);
      f.hi[k] = static_cast<float>(box.hi[k] + pad);
    }
    return f;
  }

  // run(blocks, body) calls body(b) once for every b in [0, blocks), in any order, on any
  // threads; the grid built or updated does not depend on the order (blocks of kBlock ids).
  using Runner = std::function<void(int64_t, const std::function<void(int64_t)>&)>;
  static void Serial(int64_t blocks, const std::function<void(int64_t)>& body) {
    for (int64_t b = 0; b < blocks; ++b) body(b);
  }
  static constexpr int64_t kBlock = 16384;

  // All boxes, ids 0..boxes.size()-1; `cell` the wanted cell edge (mm), enlarged when the grid
  // would have more than `max_cells` cells.
  void Build(const std::vector<Box3>& boxes, double cell, int64_t max_cells) {
    Build(
        boxes.size(), [&](size_t i) { return boxes[i]; }, cell, max_cells);
  }
  // The same with box(i) giving box i (no array of double boxes).
  template <typename BoxOf>
  void Build(size_t n, BoxOf&& box, double cell, int64_t max_cells) {
    boxes_.resize(n);
    for (size_t i = 0; i < n; ++i) boxes_[i] = Round(box(i));
    Index(cell, max_cells, Serial);
  }
  // The same with the cell edge `cells_per_extent` times the boxes' mean extent (the largest
  // side of each float box, summed per block of ids, then the blocks in order), the boxes
  // computed once, through `run` (box(i) is called from its threads).
  template <typename BoxOf>
  void BuildByExtent(size_t n, BoxOf&& box, double cells_per_extent, int64_t max_cells,
                     const Runner& run = Serial) {
    boxes_.resize(n);
    const int64_t blocks = (static_cast<int64_t>(n) + kBlock - 1) / kBlock;
    std::vector<double> extents(blocks, 0.0);
    std::vector<Bounds> bounds(blocks);
    run(blocks, [&](int64_t b) {
      double extent = 0;
      Bounds r;
      for (size_t i = b * kBlock; i < std::min<size_t>(n, (b + 1) * kBlock); ++i) {
        const FloatBox& f = boxes_[i] = Round(box(i));
        extent += std::max({static_cast<double>(f.hi[0]) - f.lo[0],
                            static_cast<double>(f.hi[1]) - f.lo[1],
                            static_cast<double>(f.hi[2]) - f.lo[2]});
        r.Add(f);
      }
      extents[b] = extent;
      bounds[b] = r;
    });
    double extent = 0;
    for (double e : extents) extent += e;
    Index(n > 0 ? cells_per_extent * extent / static_cast<double>(n) : 1.0, max_cells, run,
          &bounds);
  }
  // Box `id` moved to `box`.
  void Update(int32_t id, const Box3& box);
  // Every box moved, box `id` to box(id) (called from run's threads): the same grid as Update
  // for every id in increasing order.
  template <typename BoxOf>
  void UpdateAll(BoxOf&& box, const Runner& run = Serial) {
    const int64_t n = static_cast<int64_t>(boxes_.size());
    const int64_t blocks = (n + kBlock - 1) / kBlock;
    std::vector<std::vector<int32_t>> leaving(blocks);
    run(blocks, [&](int64_t b) {
      for (int64_t i = b * kBlock; i < std::min(n, (b + 1) * kBlock); ++i) {
        const int32_t id = static_cast<int32_t>(i);
        boxes_[id] = Round(box(id));
        if (!StaysListed(id)) leaving[b].push_back(id);
      }
    });
    for (const std::vector<int32_t>& ids : leaving) {
      for (int32_t id : ids) ListAgain(id);
    }
  }
  const FloatBox& box(int32_t id) const { return boxes_[id]; }

  // Calls f(other) for each other id whose current box overlaps id's, from the cell rule above
  // (other == id excluded; `only_greater`: only other > id, so that a loop over all ids sees
  // each pair once).
  template <typename F>
  void ForEachOverlap(int32_t id, bool only_greater, F&& f) const {
    const FloatBox& q = boxes_[id];
    const Cells& ql = cell_lo_[id];
    const Cells qh = CellsOf(q.hi);
    for (int32_t z = ql[2]; z <= qh[2]; ++z) {
      for (int32_t y = ql[1]; y <= qh[1]; ++y) {
        const int64_t row = (static_cast<int64_t>(z) * n_[1] + y) * n_[0];
        for (int32_t x = ql[0]; x <= qh[0]; ++x) {
          const int64_t c = row + x;
          auto visit = [&](int32_t o) {
            if (o == id || (only_greater && o < id)) return;
            if (!boxes_[o].Overlaps(q)) return;
            const Cells& ol = cell_lo_[o];
            if (std::max(ol[0], ql[0]) != x || std::max(ol[1], ql[1]) != y ||
                std::max(ol[2], ql[2]) != z)
              return;
            f(o);
          };
          // Built lists are in increasing id order: with only_greater, from the first > id.
          const int32_t* first = ids_.data() + start_[c];
          const int32_t* last = ids_.data() + start_[c + 1];
          if (only_greater) first = std::upper_bound(first, last, id);
          for (; first != last; ++first) visit(*first);
          for (int32_t n = head_[c]; n >= 0; n = overflow_[n].next) visit(overflow_[n].id);
        }
      }
    }
  }

  int64_t num_cells() const { return n_[0] * n_[1] * n_[2]; }

  // Calls f(a, b, tag_a, tag_b), a < b, for every pair reported (by the cell rule above) from a
  // cell in [cell_begin, cell_end): over all cells, the pairs a loop of ForEachOverlap(a, true,
  // ...) over all a reports, with the same multiplicity or more (a box listed twice in a cell,
  // after an Update that left it and came back, reports its pairs there twice), in another
  // order. tag_x is tag_of(x) (a Tag), fetched once per listing. Each cell's listings are
  // gathered once into `scratch` (contiguous, only those whose current low cell is at or below
  // the cell on every axis: the others cannot pass the rule there), and their pairs compared
  // from it, four at a time: no box is read from the grid's arrays per pair. keys_of(x, key,
  // drop) gives x's three keys, each >= 0 (the four-lane comparison takes a key of -1 for an
  // absent drop key), and three drop keys (-1: none; every drop key is one of its keys, and a
  // key that is a drop key of one id is one of every id that has it): a pair
  // where a drop key of one is a key of the other (so of both) is left out, in the same
  // comparisons.
  template <typename Tag>
  struct CellScratch {
    std::vector<int32_t> id;
    std::vector<float> lo[3], hi[3];
    std::vector<int32_t> home;  // per listing: bit k set if its low cell equals the cell on axis k
    std::vector<int32_t> key[3], drop[3];
    std::vector<Tag> tag;
  };
  template <typename Tag, typename TagOf, typename KeysOf, typename F>
  void ForEachPairInCells(int64_t cell_begin, int64_t cell_end, CellScratch<Tag>* scratch,
                          TagOf&& tag_of, KeysOf&& keys_of, F&& f) const;

 private:
  // Cell coordinates; Index keeps every axis under 65536 cells.
  using Cells = std::array<uint16_t, 3>;
  static constexpr int64_t kMaxCellsPerAxis = 65535;
  struct Overflow {
    int32_t id, next;
  };
  // The bounds of some boxes (empty: lo > hi).
  struct Bounds {
    float lo[3] = {std::numeric_limits<float>::infinity(), std::numeric_limits<float>::infinity(),
                   std::numeric_limits<float>::infinity()};
    float hi[3] = {-std::numeric_limits<float>::infinity(),
                   -std::numeric_limits<float>::infinity(),
                   -std::numeric_limits<float>::infinity()};
    void Add(const FloatBox& f) {
      for (int k = 0; k < 3; ++k) {
        lo[k] = std::min(lo[k], f.lo[k]);
        hi[k] = std::max(hi[k], f.hi[k]);
      }
    }
  };
  // The grid over boxes_; `bounds`: theirs per block of kBlock ids, if known.
  void Index(double cell, int64_t max_cells, const Runner& run,
             const std::vector<Bounds>* bounds = nullptr);
  // After boxes_[id] changed: sets cell_lo_[id]; whether the listed cells still cover the box.
  bool StaysListed(int32_t id) {
    const Cells l = CellsOf(boxes_[id].lo), h = CellsOf(boxes_[id].hi);
    cell_lo_[id] = l;
    const Cells &ll = listed_lo_[id], &lh = listed_hi_[id];
    return l[0] >= ll[0] && l[1] >= ll[1] && l[2] >= ll[2] && h[0] <= lh[0] && h[1] <= lh[1] &&
           h[2] <= lh[2];
  }
  // Lists id in the cells of its box's range that its listed range lacks; then the box's range
  // is the listed one.
  void ListAgain(int32_t id);
  int32_t CellOf(double coordinate, int axis) const {
    // Clamped before the conversion, which then rounds down.
    return static_cast<int32_t>(
        std::clamp((coordinate - origin_[axis]) * inverse_cell_, 0.0, last_cell_[axis]));
  }
  Cells CellsOf(const float p[3]) const {
    return {static_cast<uint16_t>(CellOf(p[0], 0)), static_cast<uint16_t>(CellOf(p[1], 1)),
            static_cast<uint16_t>(CellOf(p[2], 2))};
  }

  double origin_[3] = {0, 0, 0};
  double inverse_cell_ = 1.0;
  int64_t n_[3] = {1, 1, 1};
  double last_cell_[3] = {0, 0, 0};           // n_ - 1, as double (for CellOf)
  std::vector<FloatBox> boxes_;               // per id, current
  std::vector<Cells> cell_lo_;                // per id, of the current box
  std::vector<Cells> listed_lo_, listed_hi_;  // per id: cells it is listed in
  std::vector<int64_t> start_;                // per cell, CSR into ids_
  std::vector<int32_t> ids_;
  std::vector<int32_t> head_;  // per cell, its last overflow entry (-1: none)
  std::vector<Overflow> overflow_;
};

template <typename Tag, typename TagOf, typename KeysOf, typename F>
void BoxPairGrid::ForEachPairInCells(int64_t cell_begin, int64_t cell_end,
                                     CellScratch<Tag>* scratch, TagOf&& tag_of, KeysOf&& keys_of,
                                     F&& f) const {
  if (cell_begin >= cell_end) return;
  CellScratch<Tag>& s = *scratch;
  // The cell's coordinates, stepped along with c (x fastest).
  int32_t x = static_cast<int32_t>(cell_begin % n_[0]);
  int32_t y = static_cast<int32_t>((cell_begin / n_[0]) % n_[1]);
  int32_t z = static_cast<int32_t>(cell_begin / (n_[0] * n_[1]));
  for (int64_t c = cell_begin; c < cell_end; ++c) {
    const int64_t b = start_[c], e = start_[c + 1];
    if (e - b + (head_[c] >= 0 ? 2 : 0) >= 2) {
      s.id.clear();
      for (int k = 0; k < 3; ++k) {
        s.lo[k].clear();
        s.hi[k].clear();
        s.key[k].clear();
        s.drop[k].clear();
      }
      s.home.clear();
      s.tag.clear();
      auto gather = [&](int32_t o) {
        const Cells& l = cell_lo_[o];
        if (l[0] > x || l[1] > y || l[2] > z) return;
        const FloatBox& q = boxes_[o];
        s.id.push_back(o);
        for (int k = 0; k < 3; ++k) {
          s.lo[k].push_back(q.lo[k]);
          s.hi[k].push_back(q.hi[k]);
        }
        s.home.push_back((l[0] == x) | (l[1] == y) << 1 | (l[2] == z) << 2);
        s.tag.push_back(tag_of(o));
        int32_t key[3], drop[3];
        keys_of(o, key, drop);
        for (int k = 0; k < 3; ++k) {
          s.key[k].push_back(key[k]);
          s.drop[k].push_back(drop[k]);
        }
      };
      for (int64_t i = b; i < e; ++i) gather(ids_[i]);
      for (int32_t n = head_[c]; n >= 0; n = overflow_[n].next) gather(overflow_[n].id);
      const int m = static_cast<int>(s.id.size());
      auto report = [&](int i, int j) {
        const int32_t ai = s.id[i], bi = s.id[j];
        if (ai == bi) return;
        if (ai < bi) {
          f(ai, bi, s.tag[i], s.tag[j]);
        } else {
          f(bi, ai, s.tag[j], s.tag[i]);
        }
      };
#if defined(__SSE2__)
      // Three spare listings, so that four lanes can be read from any j < m (lanes >= m masked).
      for (int k = 0; k < 3; ++k) {
        s.id.push_back(-1);
        s.home.push_back(0);
        for (int a = 0; a < 3; ++a) {
          s.lo[a].push_back(0.0f);
          s.hi[a].push_back(0.0f);
          s.key[a].push_back(-1);
        }
      }
      const __m128i seven = _mm_set1_epi32(7);
      // Raw pointers, read once (f may write anywhere, as far as the compiler knows).
      const float* lo[3] = {s.lo[0].data(), s.lo[1].data(), s.lo[2].data()};
      const float* hi[3] = {s.hi[0].data(), s.hi[1].data(), s.hi[2].data()};
      const int32_t* home = s.home.data();
      const int32_t* key[3] = {s.key[0].data(), s.key[1].data(), s.key[2].data()};
      for (int i = 0; i + 1 < m; ++i) {
        __m128 alo[3], ahi[3];
        __m128i adrop[3];
        for (int a = 0; a < 3; ++a) {
          alo[a] = _mm_set1_ps(lo[a][i]);
          ahi[a] = _mm_set1_ps(hi[a][i]);
          adrop[a] = _mm_set1_epi32(s.drop[a][i]);
        }
        const bool drops = s.drop[0][i] >= 0 || s.drop[1][i] >= 0 || s.drop[2][i] >= 0;
        const __m128i ah = _mm_set1_epi32(home[i]);
        for (int j = i + 1; j < m; j += 4) {
          // The rule: the larger of the two low cells is this cell on every axis; then the
          // overlap: FloatBox::Overlaps's ordered comparisons (false with a NaN), lane-wise.
          __m128 apart = _mm_setzero_ps();
          for (int a = 0; a < 3; ++a) {
            apart = _mm_or_ps(apart, _mm_cmpgt_ps(alo[a], _mm_loadu_ps(hi[a] + j)));
            apart = _mm_or_ps(apart, _mm_cmpgt_ps(_mm_loadu_ps(lo[a] + j), ahi[a]));
          }
          __m128i rule = _mm_cmpeq_epi32(
              _mm_or_si128(ah, _mm_loadu_si128(reinterpret_cast<const __m128i*>(home + j))),
              seven);
          if (drops) {
            // A key of j (never -1) equal to a drop key of i.
            __m128i common = _mm_setzero_si128();
            for (int a = 0; a < 3; ++a) {
              const __m128i kj = _mm_loadu_si128(reinterpret_cast<const __m128i*>(key[a] + j));
              common = _mm_or_si128(common, _mm_cmpeq_epi32(kj, adrop[0]));
              common = _mm_or_si128(common, _mm_cmpeq_epi32(kj, adrop[1]));
              common = _mm_or_si128(common, _mm_cmpeq_epi32(kj, adrop[2]));
            }
            rule = _mm_andnot_si128(common, rule);
          }
          int pass = _mm_movemask_ps(_mm_andnot_ps(apart, _mm_castsi128_ps(rule)));
          if (m - j < 4) pass &= (1 << (m - j)) - 1;
          while (pass != 0) {
            const int lane = __builtin_ctz(pass);
            pass &= pass - 1;
            report(i, j + lane);
          }
        }
      }
#else
      for (int i = 0; i + 1 < m; ++i) {
        const float alo[3] = {s.lo[0][i], s.lo[1][i], s.lo[2][i]};
        const float ahi[3] = {s.hi[0][i], s.hi[1][i], s.hi[2][i]};
        const int32_t ah = s.home[i];
        for (int j = i + 1; j < m; ++j) {
          // The rule: the larger of the two low cells is this cell on every axis; then the
          // overlap (FloatBox::Overlaps, the same comparisons).
          if ((ah | s.home[j]) != 7) continue;
          bool common = false;
          for (int a = 0; a < 3; ++a) {
            for (int b = 0; b < 3; ++b) common |= s.drop[a][i] >= 0 && s.drop[a][i] == s.key[b][j];
          }
          if (common) continue;
          if (alo[0] > s.hi[0][j] || s.lo[0][j] > ahi[0] || alo[1] > s.hi[1][j] ||
              s.lo[1][j] > ahi[1] || alo[2] > s.hi[2][j] || s.lo[2][j] > ahi[2])
            continue;
          report(i, j);
        }
      }
#endif
    }
    if (++x == n_[0]) {
      x = 0;
      if (++y == n_[1]) {
        y = 0;
        ++z;
      }
    }
  }
}

}  // namespace mmt

#endif  // MMT_CORE_REFINE_BOX_PAIR_GRID_H_
