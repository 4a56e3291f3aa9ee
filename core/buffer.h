// Storage for large mesh arrays.
#ifndef MMT_CORE_BUFFER_H_
#define MMT_CORE_BUFFER_H_

#include <sys/mman.h>

#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <new>
#include <type_traits>
#include <utility>
#include <vector>

namespace mmt {

// An allocator for trivially copyable elements that
//  - leaves elements default-initialised on resize: no zero fill, since the sweep overwrites
//    every element, often from several threads;
//  - maps allocations of 64 KiB and more directly, so that freeing them returns the memory to
//    the system at once (glibc keeps freed arena memory; the sweep frees its per-slab pieces
//    while it assembles the mesh, and peak memory depends on that memory going back).
// Transparent huge pages were tried for the large arrays: they cut fault counts, but the first
// allocation can stall on compaction for longer than all the faults it saves.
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
    if (bytes < kMapThreshold) return static_cast<T*>(::operator new(bytes));
    void* p = mmap(nullptr, bytes, PROT_READ | PROT_WRITE, MAP_PRIVATE | MAP_ANONYMOUS, -1, 0);
    if (p == MAP_FAILED) throw std::bad_alloc();
    return static_cast<T*>(p);
  }
  void deallocate(T* p, size_t n) {
    const size_t bytes = n * sizeof(T);
    if (bytes < kMapThreshold) {
      ::operator delete(p);
    } else {
      munmap(p, bytes);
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
  static constexpr size_t kMapThreshold = size_t{64} << 10;
};

// A growable array of trivially copyable elements; see BufferAllocator.
template <typename T>
using Buffer = std::vector<T, BufferAllocator<T>>;

// Sizes scratch `v` (a vector whose contents are dead) to n elements, its contents then
// unspecified. Growth is geometric in the capacity, not the size: resize() after a shrink grows
// to exactly n, so scratch sized per slab, slabs growing a little each, would be allocated
// again (fresh pages, each a fault) for nearly every slab.
template <typename V>
void ResizeScratch(V* v, size_t n) {
  if (n > v->capacity()) {
    const size_t capacity = std::max(n, 2 * v->capacity());
    v->clear();  // nothing to copy
    v->reserve(capacity);
  }
  v->resize(n);
}

}  // namespace mmt

#endif  // MMT_CORE_BUFFER_H_
