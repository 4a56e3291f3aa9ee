// The cube decomposition tabulated by corner partition.
//
// A cube's labelling, up to renaming of labels, is a set partition of its 8 corners, written as
// a restricted growth string (RGS): class[0] = 0 and class[c] <= 1 + max(class[0..c-1]). There
// are Bell(8) = 4140 of them; with the two parities that is 8280 table entries, each holding the
// pieces SplitCube emits, in cube-local vertex codes and partition classes.
#ifndef MMT_CORE_CUBE_TABLE_H_
#define MMT_CORE_CUBE_TABLE_H_

#include <array>
#include <cstdint>
#include <span>
#include <vector>

#include "core/cube_decomposition.h"

namespace mmt::cube {

inline constexpr int kNumPartitions = 4140;
// RGS index: sum over corners c of class[c] * c!, in [0, 8!).
inline constexpr int kRgsIndexRange = 40320;
inline constexpr int kFactorial[8] = {1, 1, 2, 6, 24, 120, 720, 5040};

struct Range {
  uint32_t begin = 0;
  uint32_t count = 0;
};

// A list of pieces and the distinct codes they use (in first-use order).
struct PieceRange {
  Range codes;
  Range items;
};

struct TableEntry {
  PieceRange surface;              // items index surface_tris()
  std::array<PieceRange, 6> box;   // items index surface_tris(); cube face 2*axis + side
  PieceRange mixed;                // items index cells()
  PieceRange pure;                 // items index cells()
  uint8_t num_classes = 1;
};

class CubeTable {
 public:
  // Built once on first use (a few milliseconds), then shared read-only by all threads.
  static const CubeTable& Get();

  const TableEntry& entry(int parity, int partition) const {
    return entries_[parity * kNumPartitions + partition];
  }
  int partition_of_rgs_index(int rgs_index) const { return partition_of_rgs_[rgs_index]; }
  std::span<const uint8_t> codes(Range r) const { return {codes_.data() + r.begin, r.count}; }
  std::span<const SurfaceTri> tris(Range r) const { return {tris_.data() + r.begin, r.count}; }
  std::span<const VolumeCell> cells(Range r) const { return {cells_.data() + r.begin, r.count}; }
  // The RGS of partition `p`.
  const std::array<uint8_t, 8>& partition(int p) const { return partitions_[p]; }

 private:
  CubeTable();
  std::vector<TableEntry> entries_;
  std::vector<uint16_t> partition_of_rgs_;
  std::vector<std::array<uint8_t, 8>> partitions_;
  std::vector<uint8_t> codes_;
  std::vector<SurfaceTri> tris_;
  std::vector<VolumeCell> cells_;
};

}  // namespace mmt::cube

#endif  // MMT_CORE_CUBE_TABLE_H_
