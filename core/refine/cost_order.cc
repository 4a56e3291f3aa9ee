#include "core/refine/cost_order.h"

#include <array>
#include <cstring>
#include <utility>

namespace mmt {
namespace {

// 96 key bits (scatter low, cost high) in digits of 11 bits: 9 digits, the last of 8 bits.
constexpr int kDigitBits = 11;
constexpr int kDigits = 9;
constexpr uint32_t kBuckets = 1u << kDigitBits;

uint64_t CostBits(const CostKey& k) {
  uint64_t bits;
  std::memcpy(&bits, &k.cost, sizeof bits);
  return bits;
}

// Digit d of the 96-bit key (scatter in bits 0..31, cost's bits in 32..95).
uint32_t Digit(const CostKey& k, uint64_t cost_bits, int d) {
  const int lo = d * kDigitBits;
  if (lo + kDigitBits <= 32) return (k.scatter >> lo) & (kBuckets - 1);
  if (lo < 32) {
    // Straddles scatter and cost.
    const uint64_t joined = (cost_bits << 32) | k.scatter;
    return static_cast<uint32_t>(joined >> lo) & (kBuckets - 1);
  }
  return static_cast<uint32_t>(cost_bits >> (lo - 32)) & (kBuckets - 1);
}

}  // namespace

void SortByCost(std::vector<CostKey>* keys, std::vector<CostKey>* scratch) {
  const size_t n = keys->size();
  if (n < 2) return;
  // Every digit's histogram in one read.
  std::vector<std::array<uint32_t, kBuckets>> count(kDigits);
  for (auto& c : count) c.fill(0);
  for (const CostKey& k : *keys) {
    const uint64_t bits = CostBits(k);
    for (int d = 0; d < kDigits; ++d) ++count[d][Digit(k, bits, d)];
  }
  scratch->resize(n);
  CostKey* from = keys->data();
  CostKey* to = scratch->data();
  for (int d = 0; d < kDigits; ++d) {
    std::array<uint32_t, kBuckets>& c = count[d];
    // A digit every key shares leaves the order as it is.
    bool trivial = false;
    for (uint32_t b = 0; b < kBuckets && !trivial; ++b) trivial = c[b] == n;
    if (trivial) continue;
    uint32_t sum = 0;
    for (uint32_t b = 0; b < kBuckets; ++b) sum += std::exchange(c[b], sum);
    for (size_t i = 0; i < n; ++i) {
      const CostKey& k = from[i];
      to[c[Digit(k, CostBits(k), d)]++] = k;
    }
    std::swap(from, to);
  }
  if (from != keys->data()) keys->swap(*scratch);
}

}  // namespace mmt
