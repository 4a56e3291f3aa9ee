#include "core/prefault.h"

#include <sys/mman.h>
#include <unistd.h>

#include <algorithm>
#include <cstdint>

#include "core/thread_pool.h"

namespace mmt {

void PrefaultInParallel(int threads, const std::vector<std::pair<void*, size_t>>& regions) {
#ifdef MADV_POPULATE_WRITE
  constexpr size_t kBlock = size_t{8} << 20;
  std::vector<std::pair<char*, size_t>> blocks;
  const uintptr_t page = static_cast<uintptr_t>(sysconf(_SC_PAGESIZE));
  for (const auto& [data, bytes] : regions) {
    // Only whole pages inside the region (the allocator maps large arrays page-aligned).
    const uintptr_t begin = (reinterpret_cast<uintptr_t>(data) + page - 1) & ~(page - 1);
    const uintptr_t end = (reinterpret_cast<uintptr_t>(data) + bytes) & ~(page - 1);
    for (uintptr_t b = begin; b < end; b += kBlock) {
      blocks.push_back({reinterpret_cast<char*>(b), std::min<uintptr_t>(kBlock, end - b)});
    }
  }
  ParallelFor(threads, static_cast<int64_t>(blocks.size()), [&](int, int64_t i) {
    madvise(blocks[i].first, blocks[i].second, MADV_POPULATE_WRITE);  // advisory
    return absl::OkStatus();
  }).IgnoreError();
#else
  (void)threads;
  (void)regions;
#endif
}

}  // namespace mmt
