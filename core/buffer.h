// Storage for large mesh arrays.
#ifndef MMT_CORE_BUFFER_H_
#define MMT_CORE_BUFFER_H_

#include <sys/mman.h>

#include <cstddef>
#include <cstdint>
#include <memory>
#include <new>
#include <type_traits>
#include <utility>
#include <vector>

namespace mmt {

// An allocator for trivially copyable elements that
//  - leaves elements default-initialised on resize (no zero fill: the sweep overwrites every
//    element, often from several threads), and
//  - asks Linux for transparent huge pages on allocations of 4 MiB and more, which turns the
//    ~250 first-touch page faults per MiB into about one.
template <typename T>
class BufferAllocator {
 public:
  using value_type = T;
  static_assert(std::is_trivially_copyable_v<T>);

  BufferAllocator() = default;
  template <typename U>
  BufferAllocator(const BufferAllocator<U>&) {}  // NOLINT: rebinding

  T* allocate(size_t n) {
    const size_t bytes = n * sizeof(T);
    if (bytes < kHugeThreshold) return static_cast<T*>(::operator new(bytes));
    void* p = nullptr;
    if (posix_memalign(&p, kHugePage, bytes) != 0) throw std::bad_alloc();
    madvise(p, bytes, MADV_HUGEPAGE);  // advisory; ignored where THP is off
    return static_cast<T*>(p);
  }
  void deallocate(T* p, size_t n) {
    if (n * sizeof(T) < kHugeThreshold) {
      ::operator delete(p);
    } else {
      free(p);
    }
  }
  template <typename U, typename... Args>
  void construct(U* p, Args&&... args) {
    if constexpr (sizeof...(Args) == 0) {
      ::new (static_cast<void*>(p)) U;  // default-initialise: no zero fill
    } else {
      ::new (static_cast<void*>(p)) U(std::forward<Args>(args)...);
    }
  }

  friend bool operator==(const BufferAllocator&, const BufferAllocator&) { return true; }

 private:
  static constexpr size_t kHugePage = size_t{2} << 20;
  static constexpr size_t kHugeThreshold = size_t{4} << 20;
};

// A growable array of trivially copyable elements; see BufferAllocator.
template <typename T>
using Buffer = std::vector<T, BufferAllocator<T>>;

}  // namespace mmt

#endif  // MMT_CORE_BUFFER_H_
