// Whether this build's malloc is a sanitizer's (ASan, TSan, MSan replace glibc's allocator:
// glibc's tunables and heap layout do not apply).
#ifndef MMT_CORE_SANITIZED_ALLOCATOR_H_
#define MMT_CORE_SANITIZED_ALLOCATOR_H_

namespace mmt {

#if defined(__SANITIZE_ADDRESS__) || defined(__SANITIZE_THREAD__)
inline constexpr bool kSanitizedAllocator = true;
#elif defined(__has_feature)
#if __has_feature(address_sanitizer) || __has_feature(thread_sanitizer) || \
    __has_feature(memory_sanitizer)
inline constexpr bool kSanitizedAllocator = true;
#else
inline constexpr bool kSanitizedAllocator = false;
#endif
#else
inline constexpr bool kSanitizedAllocator = false;
#endif

}  // namespace mmt

#endif  // MMT_CORE_SANITIZED_ALLOCATOR_H_
