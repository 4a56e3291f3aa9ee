#include "core/sweep/plane_ranks.h"

#include <algorithm>

namespace mmt {

void PlaneRanks::Build(std::span<const uint32_t> keys, size_t bound) {
  const size_t words = (bound + 63) / 64;
  bits_.assign(words, 0);
  prefix_.resize(words);
  for (uint32_t key : keys) bits_[key >> 6] |= uint64_t{1} << (key & 63);
  uint32_t sum = 0;
  for (size_t w = 0; w < words; ++w) {
    prefix_[w] = sum;
    sum += Popcount(bits_[w]);
  }
  size_ = sum;
}

}  // namespace mmt
