#include "core/refine/triangle_grid.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace mmt {

Box3 Box3::Of(const std::array<Vec3, 3>& t) {
  Box3 b{t[0], t[0]};
  for (int i = 1; i < 3; ++i) {
    for (int k = 0; k < 3; ++k) {
      b.lo[k] = std::min(b.lo[k], t[i][k]);
      b.hi[k] = std::max(b.hi[k], t[i][k]);
    }
  }
  return b;
}

TriangleGrid::Entry TriangleGrid::Entry::Of(int32_t id, const Box3& box, uint32_t version) {
  Entry e;
  e.id = id;
  e.version = version;
  for (int k = 0; k < 3; ++k) {
    // Outwards by far more than float rounding, so that the float box contains the double one.
    const double pad = 1e-6 * (std::abs(box.lo[k]) + std::abs(box.hi[k])) + 1e-30;
    e.lo[k] = static_cast<float>(box.lo[k] - pad);
    e.hi[k] = static_cast<float>(box.hi[k] + pad);
  }
  return e;
}

std::array<float, 6> TriangleGrid::FloatBox(const Box3& box) {
  std::array<float, 6> f;
  for (int k = 0; k < 3; ++k) {
    f[k] = static_cast<float>(box.lo[k]);
    if (f[k] > box.lo[k]) f[k] = std::nextafter(f[k], -std::numeric_limits<float>::infinity());
    f[k + 3] = static_cast<float>(box.hi[k]);
    if (f[k + 3] < box.hi[k]) {
      f[k + 3] = std::nextafter(f[k + 3], std::numeric_limits<float>::infinity());
    }
  }
  return f;
}

void TriangleGrid::Build(const Box3& bounds, double cell, int64_t max_cells,
                         std::span<const int32_t> ids, std::span<const Box3> boxes,
                         std::span<const uint32_t> versions) {
  auto version = [&](size_t i) { return versions.empty() ? 0u : versions[i]; };
  origin_ = bounds.lo;
  double extent[3];
  for (int k = 0; k < 3; ++k) extent[k] = std::max(bounds.hi[k] - bounds.lo[k], 0.0);
  cell = std::max(cell, 1e-12);
  for (;;) {
    int64_t total = 1;
    for (int k = 0; k < 3; ++k) {
      n_[k] = std::max<int64_t>(1, static_cast<int64_t>(std::ceil(extent[k] / cell)));
      total *= n_[k];
    }
    if (total <= std::max<int64_t>(max_cells, 1)) break;
    cell *= 1.25;
  }
  inverse_cell_ = 1.0 / cell;
  // CellOf does not decrease in x (a difference, a product by a positive constant, a clamp and
  // a truncation, each rounded monotonically): from a guess, step down while the cell is c or
  // above, then up until it is.
  constexpr double kInf = std::numeric_limits<double>::infinity();
  for (int k = 0; k < 3; ++k) {
    start_[k].assign(n_[k], -kInf);
    for (int64_t c = 1; c < n_[k]; ++c) {
      double x = origin_[k] + static_cast<double>(c) * cell;
      while (CellOf(x, k) >= c) x = std::nextafter(x, -kInf);
      while (CellOf(x, k) < c) x = std::nextafter(x, kInf);
      start_[k][c] = x;
    }
  }
  const int64_t cells = n_[0] * n_[1] * n_[2];
  cells_.assign(cells + 1, Cell{0, -1});
  added_.clear();
  // Counting sort of (cell, entry), cells by the entries' own (float) boxes, which ForEach's
  // reporting rule relies on; each entry's cell range found once (per-axis cell indices fit
  // int32: cells_ holds every cell, at 16 bytes each).
  struct Span {
    int32_t lo[3], hi[3];
  };
  std::vector<Span> spans(ids.size());
  int64_t lo[3], hi[3];
  for (size_t i = 0; i < ids.size(); ++i) {
    Range(Entry::Of(ids[i], boxes[i]).box(), lo, hi);
    Span& s = spans[i];
    for (int k = 0; k < 3; ++k) {
      s.lo[k] = static_cast<int32_t>(lo[k]);
      s.hi[k] = static_cast<int32_t>(hi[k]);
    }
    for (int64_t z = lo[2]; z <= hi[2]; ++z) {
      for (int64_t y = lo[1]; y <= hi[1]; ++y) {
        const int64_t row = (z * n_[1] + y) * n_[0];
        for (int64_t x = lo[0]; x <= hi[0]; ++x) ++cells_[row + x + 1].start;
      }
    }
  }
  for (int64_t c = 0; c < cells; ++c) cells_[c + 1].start += cells_[c].start;
  entries_.resize(cells_[cells].start);
  std::vector<int64_t> fill(cells);
  for (int64_t c = 0; c < cells; ++c) fill[c] = cells_[c].start;
  for (size_t i = 0; i < ids.size(); ++i) {
    const Entry e = Entry::Of(ids[i], boxes[i], version(i));
    const Span& s = spans[i];
    for (int64_t z = s.lo[2]; z <= s.hi[2]; ++z) {
      for (int64_t y = s.lo[1]; y <= s.hi[1]; ++y) {
        const int64_t row = (z * n_[1] + y) * n_[0];
        for (int64_t x = s.lo[0]; x <= s.hi[0]; ++x) entries_[fill[row + x]++] = e;
      }
    }
  }
}

void TriangleGrid::Add(int32_t id, const Box3& box, uint32_t version) {
  const Entry e = Entry::Of(id, box, version);
  int64_t lo[3], hi[3];
  Range(e.box(), lo, hi);
  for (int64_t z = lo[2]; z <= hi[2]; ++z) {
    for (int64_t y = lo[1]; y <= hi[1]; ++y) {
      for (int64_t x = lo[0]; x <= hi[0]; ++x) {
        const int64_t c = (z * n_[1] + y) * n_[0] + x;
        added_.push_back({e, cells_[c].head});
        cells_[c].head = static_cast<int32_t>(added_.size() - 1);
      }
    }
  }
}

}  // namespace mmt
