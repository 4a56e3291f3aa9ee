#include "core/huge_page_heap.h"

#include <unistd.h>

#include <cstdlib>
#include <cstring>

#include "core/sanitized_allocator.h"

namespace mmt {

void RestartOnHugePageHeap(char** argv) {
#if defined(__GLIBC__)
  if (kSanitizedAllocator || std::getenv("GLIBC_TUNABLES") != nullptr) return;
  // Valgrind preloads its vgpreload_*.so into the program it runs.
  const char* preload = std::getenv("LD_PRELOAD");
  if (preload != nullptr && std::strstr(preload, "vgpreload") != nullptr) return;
  if (setenv("GLIBC_TUNABLES", "glibc.malloc.hugetlb=1", 1) != 0) return;
  execv("/proc/self/exe", argv);
  unsetenv("GLIBC_TUNABLES");  // no /proc, or not allowed: run on as we are
#else
  (void)argv;
#endif
}

}  // namespace mmt
