// A uniform grid over triangles' bounding boxes, for finding the triangles near a moved one.
#ifndef MMT_CORE_REFINE_TRIANGLE_GRID_H_
#define MMT_CORE_REFINE_TRIANGLE_GRID_H_

#include <algorithm>
#include <array>
#include <cstdint>
#include <limits>
#include <span>
#include <vector>

#include "core/interface_mesh.h"

namespace mmt {

struct Box3 {
  Vec3 lo, hi;
  static Box3 Of(const std::array<Vec3, 3>& t);
  void Grow(double slack) {
    for (int k = 0; k < 3; ++k) {
      lo[k] -= slack;
      hi[k] += slack;
    }
  }
  bool Overlaps(const Box3& o) const {
    for (int k = 0; k < 3; ++k) {
      if (lo[k] > o.hi[k] || o.lo[k] > hi[k]) return false;
    }
    return true;
  }
  // Grows this box to hold `o` too.
  void Include(const Box3& o) {
    for (int k = 0; k < 3; ++k) {
      lo[k] = std::min(lo[k], o.lo[k]);
      hi[k] = std::max(hi[k], o.hi[k]);
    }
  }
};

// Built once over many triangles (cells in one contiguous array), then added to one triangle
// at a time. Each entry keeps the box the triangle had when added, rounded outwards to float.
// Invariant: a query returns every entry whose box overlaps it, so a caller that re-adds a
// triangle whenever it moves finds it by its current box (old entries stay, and are returned
// when their old box overlaps: the caller tests current geometry anyway).
class TriangleGrid {
 public:
  // A triangle and its box when added, rounded outwards to float, and the caller's version of
  // the triangle then (a caller that counts its triangles' moves can tell stale entries).
  struct Entry {
    float lo[3], hi[3];
    int32_t id;
    uint32_t version;
    static Entry Of(int32_t id, const Box3& box, uint32_t version = 0);
    Box3 box() const { return {{lo[0], lo[1], lo[2]}, {hi[0], hi[1], hi[2]}}; }
    bool Overlaps(const Box3& q) const {
      for (int k = 0; k < 3; ++k) {
        if (lo[k] > q.hi[k] || q.lo[k] > hi[k]) return false;
      }
      return true;
    }
    // Against a query box in float, rounded outwards (FloatBox): no entry that overlaps the
    // double box is missed.
    bool Overlaps(const std::array<float, 6>& q) const {
      return !(lo[0] > q[3] || q[0] > hi[0] || lo[1] > q[4] || q[1] > hi[1] || lo[2] > q[5] ||
               q[2] > hi[2]);
    }
  };
  // `box` in float, lo then hi, each rounded outwards.
  static std::array<float, 6> FloatBox(const Box3& box);
  // The same as a Box3 (its bounds floats).
  static Box3 FloatBounds(const Box3& box) {
    const std::array<float, 6> f = FloatBox(box);
    return {{f[0], f[1], f[2]}, {f[3], f[4], f[5]}};
  }

  // `bounds`: where the triangles are (points outside fall into the border cells); `cell`: the
  // wanted cell edge (mm), enlarged when the grid would have more than `max_cells` cells.
  // `versions`: per entry, or empty for 0.
  void Build(const Box3& bounds, double cell, int64_t max_cells, std::span<const int32_t> ids,
             std::span<const Box3> boxes, std::span<const uint32_t> versions = {});
  void Add(int32_t id, const Box3& box, uint32_t version = 0);
  // Entries added since Build, and built: a caller rebuilds when the first grows large, since
  // added entries are slower to visit.
  size_t added() const { return added_.size(); }
  size_t built() const { return entries_.size(); }
  // Calls f(entry) for each entry whose box overlaps `query`, once per entry (an id may have
  // more than one entry): an entry is reported from the cell holding the low corner of its overlap
  // with the query.
  template <typename F>
  void ForEach(const Box3& query, F&& f) const {
    ForEachUntil(query, [&](const auto& entry) {
      f(entry);
      return true;
    });
  }

  // ForEach until f(entry) returns false; returns whether it never did. Comparisons are made
  // in double: give a query whose bounds are floats (FloatBox) for the float tests to agree.
  template <typename F>
  bool ForEachUntil(const Box3& query, F&& f) const {
    int64_t lo[3], hi[3];
    Range(query, lo, hi);
    // Per axis, the least low corner an entry reported from the cell may have (see Reports).
    constexpr double kAny = -std::numeric_limits<double>::infinity();
    for (int64_t z = lo[2]; z <= hi[2]; ++z) {
      const double start_z = z == lo[2] ? kAny : start_[2][z];
      for (int64_t y = lo[1]; y <= hi[1]; ++y) {
        const double start_y = y == lo[1] ? kAny : start_[1][y];
        const int64_t row = (z * n_[1] + y) * n_[0];
        for (int64_t x = lo[0]; x <= hi[0]; ++x) {
          const int64_t c = row + x;
          const double start[3] = {x == lo[0] ? kAny : start_[0][x], start_y, start_z};
          for (int64_t e = cells_[c].start; e < cells_[c + 1].start; ++e) {
            if (Reports(entries_[e], query, start) && !f(entries_[e])) return false;
          }
          for (int32_t n = cells_[c].head; n >= 0; n = added_[n].next) {
            if (Reports(added_[n].entry, query, start) && !f(added_[n].entry)) return false;
          }
        }
      }
    }
    return true;
  }

  // Calls f(entry) for every entry in the cells `query` touches, whatever its box, an entry
  // perhaps more than once: for callers that look at current geometry anyway and skip what
  // they have seen.
  template <typename F>
  void ForEachInCells(const Box3& query, F&& f) const {
    ForEachInCellsUntil(query, [&](const Entry& e) {
      f(e);
      return true;
    });
  }
  // The same until f(entry) returns false; returns whether it never did.
  template <typename F>
  bool ForEachInCellsUntil(const Box3& query, F&& f) const {
    int64_t lo[3], hi[3];
    Range(query, lo, hi);
    for (int64_t z = lo[2]; z <= hi[2]; ++z) {
      for (int64_t y = lo[1]; y <= hi[1]; ++y) {
        const int64_t row = (z * n_[1] + y) * n_[0];
        for (int64_t c = row + lo[0]; c <= row + hi[0]; ++c) {
          for (int64_t e = cells_[c].start; e < cells_[c + 1].start; ++e) {
            if (!f(entries_[e])) return false;
          }
          for (int32_t n = cells_[c].head; n >= 0; n = added_[n].next) {
            if (!f(added_[n].entry)) return false;
          }
        }
      }
    }
    return true;
  }

 private:
  struct Added {
    Entry entry;
    int32_t next;
  };
  void Range(const Box3& box, int64_t lo[3], int64_t hi[3]) const {
    for (int k = 0; k < 3; ++k) {
      lo[k] = CellOf(box.lo[k], k);
      hi[k] = CellOf(box.hi[k], k);
    }
  }
  int64_t CellOf(double coordinate, int axis) const {
    // Clamped before the conversion, which then rounds down.
    return static_cast<int64_t>(std::clamp((coordinate - origin_[axis]) * inverse_cell_, 0.0,
                                           static_cast<double>(n_[axis] - 1)));
  }
  // Whether entry e, stored in a cell the query q visits, is reported from it: e overlaps q,
  // and the cell holds the low corner of the overlap, max(e.lo, q.lo). Per axis, with c the
  // cell's index and c_q that of q.lo: CellOf(max(e.lo, q.lo)) = max(CellOf(e.lo), c_q)
  // (CellOf does not decrease), and CellOf(e.lo) <= c (e is stored in cells from CellOf(e.lo)
  // on). So the rule is c == c_q, or else CellOf(e.lo) >= c, which is e.lo >= start_[k][c]:
  // `start` holds -infinity on the axes where c == c_q, start_[k][c] on the others.
  static bool Reports(const Entry& e, const Box3& q, const double start[3]) {
    return e.Overlaps(q) && e.lo[0] >= start[0] && e.lo[1] >= start[1] && e.lo[2] >= start[2];
  }

  Vec3 origin_{};
  double inverse_cell_ = 1.0;
  int64_t n_[3] = {1, 1, 1};
  // Per cell, together (a query reads both, row by row): where its built entries begin in
  // entries_ (CSR; one more cell at the end holds the total), and the last entry added since
  // Build (-1: none).
  struct Cell {
    int64_t start;
    int32_t head;
  };
  std::vector<Cell> cells_;
  // Per axis k and cell index c < n_[k]: the least double x with CellOf(x, k) >= c (-infinity
  // for c = 0), found with CellOf itself, so that x >= start_[k][c] exactly when
  // CellOf(x, k) >= c.
  std::vector<double> start_[3];
  std::vector<Entry> entries_;
  std::vector<Added> added_;
};

}  // namespace mmt

#endif  // MMT_CORE_REFINE_TRIANGLE_GRID_H_
