#include "core/refine/box_pair_grid.h"

#include <array>
#include <cmath>
#include <vector>

namespace mmt {

void BoxPairGrid::Index(double cell, int64_t max_cells, const Runner& run,
                        const std::vector<Bounds>* bounds) {
  const size_t n = boxes_.size();
  const int64_t blocks = (static_cast<int64_t>(n) + kBlock - 1) / kBlock;
  // The bounds per block, then over the blocks (min and max: exact in any order).
  std::vector<Bounds> own;
  if (bounds == nullptr) {
    own.resize(blocks);
    run(blocks, [&](int64_t b) {
      for (size_t i = b * kBlock; i < std::min<size_t>(n, (b + 1) * kBlock); ++i) {
        own[b].Add(boxes_[i]);
      }
    });
    bounds = &own;
  }
  double lo[3] = {1e300, 1e300, 1e300}, hi[3] = {-1e300, -1e300, -1e300};
  for (const Bounds& r : *bounds) {
    for (int k = 0; k < 3; ++k) {
      lo[k] = std::min<double>(lo[k], r.lo[k]);
      hi[k] = std::max<double>(hi[k], r.hi[k]);
    }
  }
  if (n == 0) {
    for (int k = 0; k < 3; ++k) lo[k] = hi[k] = 0;
  }
  cell = std::max(cell, 1e-12);
  for (;;) {
    int64_t total = 1;
    for (int k = 0; k < 3; ++k) {
      n_[k] = std::max<int64_t>(1, static_cast<int64_t>(std::ceil((hi[k] - lo[k]) / cell)));
      total *= n_[k];
    }
    if (total <= std::max<int64_t>(max_cells, 1) &&
        std::max({n_[0], n_[1], n_[2]}) <= kMaxCellsPerAxis)
      break;
    cell *= 1.25;
  }
  for (int k = 0; k < 3; ++k) {
    origin_[k] = lo[k];
    last_cell_[k] = static_cast<double>(n_[k] - 1);
  }
  inverse_cell_ = 1.0 / cell;
  const int64_t cells = n_[0] * n_[1] * n_[2];
  cell_lo_.resize(n);
  listed_lo_.resize(n);
  listed_hi_.resize(n);
  start_.assign(cells + 1, 0);
  head_.assign(cells, -1);
  overflow_.clear();
  auto for_cells = [&](size_t i, auto&& f) {
    const Cells &l = listed_lo_[i], &h = listed_hi_[i];
    if (l[0] == h[0] && l[1] == h[1] && l[2] == h[2]) {  // most boxes: one cell
      f((static_cast<int64_t>(l[2]) * n_[1] + l[1]) * n_[0] + l[0]);
      return;
    }
    for (int32_t z = l[2]; z <= h[2]; ++z) {
      for (int32_t y = l[1]; y <= h[1]; ++y) {
        for (int32_t x = l[0]; x <= h[0]; ++x) f((static_cast<int64_t>(z) * n_[1] + y) * n_[0] + x);
      }
    }
  };
  run(blocks, [&](int64_t b) {
    for (size_t i = b * kBlock; i < std::min<size_t>(n, (b + 1) * kBlock); ++i) {
      cell_lo_[i] = listed_lo_[i] = CellsOf(boxes_[i].lo);
      listed_hi_[i] = CellsOf(boxes_[i].hi);
    }
  });
  // Counting sort of (cell, id), ids increasing within a cell.
  for (size_t i = 0; i < n; ++i) for_cells(i, [&](int64_t c) { ++start_[c + 1]; });
  for (int64_t c = 0; c < cells; ++c) start_[c + 1] += start_[c];
  ids_.resize(start_[cells]);
  std::vector<int64_t> fill(start_.begin(), start_.end() - 1);
  for (size_t i = 0; i < n; ++i) {
    for_cells(i, [&](int64_t c) { ids_[fill[c]++] = static_cast<int32_t>(i); });
  }
}

void BoxPairGrid::Update(int32_t id, const Box3& box) {
  boxes_[id] = Round(box);
  if (!StaysListed(id)) ListAgain(id);
}

void BoxPairGrid::ListAgain(int32_t id) {
  const Cells l = cell_lo_[id], h = CellsOf(boxes_[id].hi);
  const Cells ll = listed_lo_[id], lh = listed_hi_[id];
  for (int32_t z = l[2]; z <= h[2]; ++z) {
    for (int32_t y = l[1]; y <= h[1]; ++y) {
      for (int32_t x = l[0]; x <= h[0]; ++x) {
        if (x >= ll[0] && x <= lh[0] && y >= ll[1] && y <= lh[1] && z >= ll[2] && z <= lh[2])
          continue;
        const int64_t c = (static_cast<int64_t>(z) * n_[1] + y) * n_[0] + x;
        overflow_.push_back({id, head_[c]});
        head_[c] = static_cast<int32_t>(overflow_.size() - 1);
      }
    }
  }
  listed_lo_[id] = l;
  listed_hi_[id] = h;
}

}  // namespace mmt
