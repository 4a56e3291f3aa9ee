#include "client/huge_page_heap.h"

#include <unistd.h>

#include <cstdlib>
#include <cstring>

namespace mmt {
namespace {

#if defined(__SANITIZE_ADDRESS__) || defined(__SANITIZE_THREAD__)
constexpr bool kSanitized = true;
#elif defined(__has_feature)
#if __has_feature(address_sanitizer) || __has_feature(thread_sanitizer) || \
    __has_feature(memory_sanitizer)
constexpr bool kSanitized = true;
#else
constexpr bool kSanitized = false;
#endif
#else
constexpr bool kSanitized = false;
#endif

}  // namespace

void RestartOnHugePageHeap(char** argv) {
#if defined(__GLIBC__)
  if (kSanitized || std::getenv("GLIBC_TUNABLES") != nullptr) return;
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
