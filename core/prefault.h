// Fresh output memory touched in bulk before it is written.
#ifndef MMT_CORE_PREFAULT_H_
#define MMT_CORE_PREFAULT_H_

#include <cstddef>
#include <utility>
#include <vector>

#include "core/buffer.h"

namespace mmt {

// Touches the whole pages of `regions` (data, bytes) in blocks on `threads` threads
// (MADV_POPULATE_WRITE: about 1.5-2x cheaper than first-touch faults, and spread over the
// cores); contents are unchanged. A no-op where the kernel lacks it. Only for memory that is
// about to be written in full: populated pages count as used.
void PrefaultInParallel(int threads, const std::vector<std::pair<void*, size_t>>& regions);

template <typename T>
std::pair<void*, size_t> Region(Buffer<T>& b) {
  return {b.data(), b.size() * sizeof(T)};
}

}  // namespace mmt

#endif  // MMT_CORE_PREFAULT_H_
