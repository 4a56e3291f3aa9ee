// Ranks of grid-plane keys: the canonical numbering of the vertices on a plane between slabs.
#ifndef MMT_CORE_SWEEP_PLANE_RANKS_H_
#define MMT_CORE_SWEEP_PLANE_RANKS_H_

#include <cstdint>
#include <span>
#include <vector>

namespace mmt {

// A set of distinct keys below a bound, with O(1) rank queries: a bitmap and the number of keys
// before each 64-bit word. Building costs O(keys + bound / 64).
class PlaneRanks {
 public:
  // Replaces the set (keys < bound, distinct).
  void Build(std::span<const uint32_t> keys, size_t bound);

  bool Contains(uint32_t key) const { return (bits_[key >> 6] >> (key & 63)) & 1; }
  // Number of keys in the set smaller than `key`.
  uint32_t Rank(uint32_t key) const {
    const uint64_t below = bits_[key >> 6] & ((uint64_t{1} << (key & 63)) - 1);
    return prefix_[key >> 6] + Popcount(below);
  }
  size_t size() const { return size_; }

  // Portable population count (baseline x86-64 has no popcnt instruction).
  static uint32_t Popcount(uint64_t x) {
    x = x - ((x >> 1) & 0x5555555555555555ULL);
    x = (x & 0x3333333333333333ULL) + ((x >> 2) & 0x3333333333333333ULL);
    x = (x + (x >> 4)) & 0x0f0f0f0f0f0f0f0fULL;
    return static_cast<uint32_t>((x * 0x0101010101010101ULL) >> 56);
  }

 private:
  std::vector<uint64_t> bits_;
  std::vector<uint32_t> prefix_;
  size_t size_ = 0;
};

}  // namespace mmt

#endif  // MMT_CORE_SWEEP_PLANE_RANKS_H_
