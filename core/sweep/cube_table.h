// The cube decomposition tabulated by corner partition.
//
// A cube's labelling, up to renaming of labels, is a set partition of its 8 corners, written as
// a restricted growth string (RGS): class[0] = 0 and class[c] <= 1 + max(class[0..c-1]). There
// are Bell(8) = 4140 of them; with the two parities that is 8280 table entries, each holding the
// pieces SplitCube emits, in cube-local vertex codes and partition classes. An entry is built
// the first time it is asked for (a volume uses a few hundred; i.i.d. random labels use all).
#ifndef MMT_CORE_SWEEP_CUBE_TABLE_H_
#define MMT_CORE_SWEEP_CUBE_TABLE_H_

#include <array>
#include <atomic>
#include <cstdint>
#include <memory>
#include <span>
#include <vector>

#include "core/sweep/cube_decomposition.h"

namespace mmt::cube {

inline constexpr int kNumPartitions = 4140;
// RGS index: sum over corners c of class[c] * c!, in [0, 8!).
inline constexpr int kRgsIndexRange = 40320;
inline constexpr int kFactorial[8] = {1, 1, 2, 6, 24, 120, 720, 5040};

struct Range {
  uint32_t begin = 0;
  uint32_t count = 0;
};

// A list of pieces and the distinct codes they use, in first-use order.
struct PieceRange {
  Range codes;
  Range items;
};

// The pieces of one (parity, partition), immutable once built.
class TableEntry {
 public:
  TableEntry(int parity, const std::array<uint8_t, 8>& partition);

  std::span<const uint8_t> codes(const PieceRange& r) const {
    return {codes_.data() + r.codes.begin, r.codes.count};
  }
  std::span<const uint8_t> codes(const Range& r) const { return {codes_.data() + r.begin, r.count}; }
  std::span<const SurfaceTri> tris(const PieceRange& r) const {
    return {tris_.data() + r.items.begin, r.items.count};
  }
  std::span<const VolumeCell> cells(const PieceRange& r) const {
    return {cells_.data() + r.items.begin, r.items.count};
  }
  std::span<const CellFace> faces(const PieceRange& r) const {
    return {faces_.data() + r.items.begin, r.items.count};
  }
  // For the codes of `volume_codes`: bit c set when a cell of class c uses the code.
  std::span<const uint8_t> volume_code_classes() const { return volume_code_classes_; }

  PieceRange surface;              // interfaces inside the cube: tris()
  std::array<PieceRange, 6> box;   // cube face 2*axis + side: tris()
  PieceRange mixed;                // tetrahedra, pyramids, prisms: cells()
  PieceRange pure;                 // tetrahedra only: cells()
  // The codes any cell uses (mixed and pure cells use the same vertices); see
  // volume_code_classes().
  Range volume_codes;
  PieceRange mixed_interface;           // faces(), quads kept
  std::array<PieceRange, 6> mixed_box;  // faces(), per cube face
  // Cells per class: mixed [class][0 tets, 1 pyramids, 2 prisms], pure [class] (tetrahedra).
  std::array<std::array<uint8_t, 3>, 8> mixed_cells = {};
  std::array<uint8_t, 8> pure_cells = {};
  uint8_t num_classes = 1;
  // Surface codes whose position lies in the cube's own grid column (offset x, y < 12; this
  // includes the interior codes), by plane: [0] bottom (z = 0), [1] between, [2] top (z = 12).
  std::array<uint8_t, 3> surface_own_column = {0, 0, 0};
  // The surface codes counted in surface_own_column[2] (at most the 8 positions of a column on
  // a plane).
  std::array<uint8_t, 8> surface_own_top = {};
  // The first corner of each class (class c's label is the label at corner first_corner[c]).
  std::array<uint8_t, 8> first_corner = {0, 0, 0, 0, 0, 0, 0, 0};

 private:
  std::vector<uint8_t> codes_;
  std::vector<SurfaceTri> tris_;
  std::vector<VolumeCell> cells_;
  std::vector<CellFace> faces_;
  std::vector<uint8_t> volume_code_classes_;
};

class CubeTable {
 public:
  static const CubeTable& Get();
  ~CubeTable();

  const TableEntry& entry(int parity, int partition) const {
    return entry(EntryIndex(parity, partition));
  }
  // Entries by flat index parity * kNumPartitions + partition.
  static int EntryIndex(int parity, int partition) { return parity * kNumPartitions + partition; }
  const TableEntry& entry(int index) const {
    const TableEntry* e = entries_[index].load(std::memory_order_acquire);
    return e != nullptr ? *e : Build(index / kNumPartitions, index % kNumPartitions);
  }
  int partition_of_rgs_index(int rgs_index) const { return partition_of_rgs_[rgs_index]; }
  // The RGS of partition `p`.
  const std::array<uint8_t, 8>& partition(int p) const { return partitions_[p]; }

 private:
  CubeTable();
  const TableEntry& Build(int parity, int partition) const;

  std::vector<uint16_t> partition_of_rgs_;
  std::vector<std::array<uint8_t, 8>> partitions_;
  mutable std::unique_ptr<std::atomic<const TableEntry*>[]> entries_;
};

}  // namespace mmt::cube

#endif  // MMT_CORE_SWEEP_CUBE_TABLE_H_
