#include "core/cube_table.h"

#include <algorithm>

namespace mmt::cube {
namespace {

void EnumeratePartitions(std::array<uint8_t, 8>& rgs, int c, int max_class,
                         std::vector<std::array<uint8_t, 8>>* out) {
  if (c == 8) {
    out->push_back(rgs);
    return;
  }
  for (int k = 0; k <= max_class + 1; ++k) {
    rgs[c] = static_cast<uint8_t>(k);
    EnumeratePartitions(rgs, c + 1, std::max(max_class, k), out);
  }
}

}  // namespace

const CubeTable& CubeTable::Get() {
  static const CubeTable* const table = new CubeTable();
  return *table;
}

CubeTable::CubeTable() {
  std::array<uint8_t, 8> rgs{};
  EnumeratePartitions(rgs, 1, 0, &partitions_);
  partition_of_rgs_.assign(kRgsIndexRange, 0);
  for (size_t p = 0; p < partitions_.size(); ++p) {
    int index = 0;
    for (int c = 1; c < 8; ++c) index += partitions_[p][c] * kFactorial[c];
    partition_of_rgs_[index] = static_cast<uint16_t>(p);
  }

  auto add_codes = [this](const std::vector<uint8_t>& used) {
    Range r{static_cast<uint32_t>(codes_.size()), static_cast<uint32_t>(used.size())};
    codes_.insert(codes_.end(), used.begin(), used.end());
    return r;
  };
  auto add_tris = [&](const std::vector<SurfaceTri>& tris) {
    PieceRange pr;
    std::vector<uint8_t> used;
    for (const SurfaceTri& t : tris) {
      for (uint8_t v : t.v) {
        if (std::find(used.begin(), used.end(), v) == used.end()) used.push_back(v);
      }
    }
    pr.codes = add_codes(used);
    pr.items = {static_cast<uint32_t>(tris_.size()), static_cast<uint32_t>(tris.size())};
    tris_.insert(tris_.end(), tris.begin(), tris.end());
    return pr;
  };
  auto add_cells = [&](const std::vector<VolumeCell>& cells) {
    PieceRange pr;
    std::vector<uint8_t> used;
    for (const VolumeCell& cell : cells) {
      for (int i = 0; i < static_cast<int>(cell.type); ++i) {
        if (std::find(used.begin(), used.end(), cell.v[i]) == used.end()) used.push_back(cell.v[i]);
      }
    }
    pr.codes = add_codes(used);
    pr.items = {static_cast<uint32_t>(cells_.size()), static_cast<uint32_t>(cells.size())};
    cells_.insert(cells_.end(), cells.begin(), cells.end());
    return pr;
  };

  entries_.resize(2 * kNumPartitions);
  for (int parity = 0; parity < 2; ++parity) {
    for (int p = 0; p < kNumPartitions; ++p) {
      const CubePieces pieces = SplitCube(parity, partitions_[p]);
      TableEntry& e = entries_[parity * kNumPartitions + p];
      e.surface = add_tris(pieces.surface);
      for (int f = 0; f < 6; ++f) e.box[f] = add_tris(pieces.box[f]);
      e.mixed = add_cells(pieces.mixed);
      e.pure = add_cells(pieces.pure);
      e.num_classes = static_cast<uint8_t>(
          1 + *std::max_element(partitions_[p].begin(), partitions_[p].end()));
    }
  }
}

}  // namespace mmt::cube
