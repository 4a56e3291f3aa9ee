#include "core/refine/cost_order.h"

#include <algorithm>
#include <array>
#include <cstring>
#include <utility>

#include "core/thread_pool.h"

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

void SortByCost(std::vector<CostKey>* keys, std::vector<CostKey>* scratch, WorkerTeam* team) {
  const size_t n = keys->size();
  if (n < 2) return;
  // The keys in `chunks` consecutive parts, each counted and moved by one worker: a part's keys
  // of a bucket go after those of the parts before it, so each pass stays stable.
  constexpr size_t kPerChunk = 65536;  // keys worth a worker's start
  const size_t chunks =
      team == nullptr ? 1 : std::clamp<size_t>(n / kPerChunk, 1, team->size());
  auto first = [&](size_t k) { return n * k / chunks; };
  auto each_chunk = [&](const auto& body) {
    if (chunks == 1) {
      body(0);
    } else {
      team->Run(static_cast<int64_t>(chunks), [&](int, int64_t k) { body(k); });
    }
  };
  // Every digit's histogram, per part, in one read.
  std::vector<std::vector<std::array<uint32_t, kBuckets>>> count(
      chunks, std::vector<std::array<uint32_t, kBuckets>>(kDigits));
  const CostKey* input = keys->data();
  each_chunk([&](size_t k) {
    std::array<uint32_t, kBuckets>* c = count[k].data();
    for (int d = 0; d < kDigits; ++d) c[d].fill(0);
    const size_t end = first(k + 1);
    for (size_t i = first(k); i < end; ++i) {
      const CostKey& key = input[i];
      const uint64_t bits = CostBits(key);
      for (int d = 0; d < kDigits; ++d) ++c[d][Digit(key, bits, d)];
    }
  });
  scratch->resize(n);
  CostKey* from = keys->data();
  CostKey* to = scratch->data();
  for (int d = 0; d < kDigits; ++d) {
    // A digit every key shares leaves the order as it is.
    bool trivial = false;
    for (uint32_t b = 0; b < kBuckets && !trivial; ++b) {
      size_t all = 0;
      for (size_t k = 0; k < chunks; ++k) all += count[k][d][b];
      trivial = all == n;
    }
    if (trivial) continue;
    // Locals the loops below see as constants (a count's store could otherwise change `d`).
    const CostKey* const src = from;
    CostKey* const dst = to;
    const int digit = d;
    if (chunks > 1 && d > 0) {
      // The parts of the order the last pass left: their own histograms of this digit.
      each_chunk([&](size_t k) {
        uint32_t* const c = count[k][d].data();
        std::fill(c, c + kBuckets, 0u);
        const size_t end = first(k + 1);
        for (size_t i = first(k); i < end; ++i) ++c[Digit(src[i], CostBits(src[i]), digit)];
      });
    }
    uint32_t sum = 0;
    if (chunks == 1) {
      uint32_t* const c = count[0][d].data();
      for (uint32_t b = 0; b < kBuckets; ++b) sum += std::exchange(c[b], sum);
    } else {
      for (uint32_t b = 0; b < kBuckets; ++b) {
        for (size_t k = 0; k < chunks; ++k) sum += std::exchange(count[k][d][b], sum);
      }
    }
    each_chunk([&](size_t k) {
      uint32_t* const c = count[k][d].data();
      const size_t end = first(k + 1);
      for (size_t i = first(k); i < end; ++i) {
        const CostKey& key = src[i];
        dst[c[Digit(key, CostBits(key), digit)]++] = key;
      }
    });
    std::swap(from, to);
  }
  if (from != keys->data()) keys->swap(*scratch);
}

}  // namespace mmt
