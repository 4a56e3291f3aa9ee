#include "core/sweep/cube_table.h"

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

// Appends `items` to `store` and their distinct codes (first-use order) to `codes`.
template <typename Item, typename VerticesOf>
PieceRange Append(const std::vector<Item>& items, VerticesOf vertices_of,
                  std::vector<uint8_t>* codes, std::vector<Item>* store) {
  PieceRange pr;
  pr.codes.begin = static_cast<uint32_t>(codes->size());
  bool used[kNumCodes] = {};
  for (const Item& item : items) {
    for (uint8_t v : vertices_of(item)) {
      if (!used[v]) {
        used[v] = true;
        codes->push_back(v);
      }
    }
  }
  pr.codes.count = static_cast<uint32_t>(codes->size()) - pr.codes.begin;
  pr.items = {static_cast<uint32_t>(store->size()), static_cast<uint32_t>(items.size())};
  store->insert(store->end(), items.begin(), items.end());
  return pr;
}

}  // namespace

TableEntry::TableEntry(int parity, const std::array<uint8_t, 8>& partition) {
  const CubePieces pieces = SplitCube(parity, partition);
  auto tri_vertices = [](const SurfaceTri& t) { return std::span<const uint8_t>(t.v); };
  auto cell_vertices = [](const VolumeCell& c) {
    return std::span<const uint8_t>(c.v.data(), static_cast<size_t>(c.type));
  };
  auto face_vertices = [](const CellFace& f) { return std::span<const uint8_t>(f.v.data(), f.n); };
  surface = Append(pieces.surface, tri_vertices, &codes_, &tris_);
  for (int f = 0; f < 6; ++f) box[f] = Append(pieces.box[f], tri_vertices, &codes_, &tris_);
  mixed = Append(pieces.mixed, cell_vertices, &codes_, &cells_);
  pure = Append(pieces.pure, cell_vertices, &codes_, &cells_);
  mixed_interface = Append(pieces.mixed_interface, face_vertices, &codes_, &faces_);
  for (int f = 0; f < 6; ++f) mixed_box[f] = Append(pieces.mixed_box[f], face_vertices, &codes_, &faces_);
  // The volume's codes: those of the mixed cells, with the classes using each.
  volume_codes = mixed.codes;
  volume_code_classes_.assign(mixed.codes.count, 0);
  for (const VolumeCell& cell : pieces.mixed) {
    for (int k = 0; k < static_cast<int>(cell.type); ++k) {
      for (uint32_t n = 0; n < mixed.codes.count; ++n) {
        if (codes_[mixed.codes.begin + n] == cell.v[k]) volume_code_classes_[n] |= 1 << cell.cls;
      }
    }
    ++mixed_cells[cell.cls][cell.type == CellType::kTet ? 0 : cell.type == CellType::kPyramid ? 1 : 2];
  }
  for (const VolumeCell& cell : pieces.pure) ++pure_cells[cell.cls];
  num_classes = static_cast<uint8_t>(1 + *std::max_element(partition.begin(), partition.end()));
  for (int c = 7; c >= 0; --c) first_corner[partition[c]] = static_cast<uint8_t>(c);
  for (uint8_t code : codes(surface)) {
    const Offset12 o = CodeOffset(code);
    if (o.x < 12 && o.y < 12) {
      const int plane = o.z == 0 ? 0 : o.z == 12 ? 2 : 1;
      if (plane == 2) surface_own_top[surface_own_column[2]] = code;
      ++surface_own_column[plane];
    }
  }
}

const CubeTable& CubeTable::Get() {
  static const CubeTable* const table = new CubeTable();
  return *table;
}

CubeTable::CubeTable() : entries_(new std::atomic<const TableEntry*>[2 * kNumPartitions]) {
  for (int e = 0; e < 2 * kNumPartitions; ++e) entries_[e].store(nullptr);
  std::array<uint8_t, 8> rgs{};
  EnumeratePartitions(rgs, 1, 0, &partitions_);
  partition_of_rgs_.assign(kRgsIndexRange, 0);
  for (size_t p = 0; p < partitions_.size(); ++p) {
    int index = 0;
    for (int c = 1; c < 8; ++c) index += partitions_[p][c] * kFactorial[c];
    partition_of_rgs_[index] = static_cast<uint16_t>(p);
  }
}

CubeTable::~CubeTable() {
  for (int e = 0; e < 2 * kNumPartitions; ++e) delete entries_[e].load();
}

const TableEntry& CubeTable::Build(int parity, int partition) const {
  // Threads racing on one entry build identical copies; the first published wins.
  auto* fresh = new TableEntry(parity, partitions_[partition]);
  const TableEntry* expected = nullptr;
  std::atomic<const TableEntry*>& slot = entries_[parity * kNumPartitions + partition];
  if (slot.compare_exchange_strong(expected, fresh, std::memory_order_acq_rel)) return *fresh;
  delete fresh;
  return *expected;
}

}  // namespace mmt::cube
