// A triangular face of a tetrahedral mesh as a hash key: its vertex indices, sorted.
#ifndef MMT_CORE_FE_FACE_KEY_H_
#define MMT_CORE_FE_FACE_KEY_H_

#include <array>
#include <cstdint>
#include <utility>

namespace mmt {

using FaceKey = std::array<int32_t, 3>;  // vertex indices, sorted

inline FaceKey SortedFaceKey(int32_t a, int32_t b, int32_t c) {
  // Three compare-exchanges (std::sort is a call and a loop per key).
  if (a > b) std::swap(a, b);
  if (b > c) std::swap(b, c);
  if (a > b) std::swap(a, b);
  return {a, b, c};
}

// (std::array's == compares through memcmp, a call per probe.)
struct FaceKeyEq {
  bool operator()(const FaceKey& x, const FaceKey& y) const {
    return x[0] == y[0] && x[1] == y[1] && x[2] == y[2];
  }
};

}  // namespace mmt

#endif  // MMT_CORE_FE_FACE_KEY_H_
