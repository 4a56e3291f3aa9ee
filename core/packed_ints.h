// Arrays of 32-bit integers held packed while nothing reads them (a refined job's volume
// regions and boundary faces during smoothing): lossless, a few bytes per run of equal values
// and one to three per value that differs from its predecessor by less than 2^20.
#ifndef MMT_CORE_PACKED_INTS_H_
#define MMT_CORE_PACKED_INTS_H_

#include <cstddef>
#include <cstdint>
#include <vector>

namespace mmt {

// Each value as its difference from the previous one (the first from 0), zigzag-mapped, as a
// varint (7 bits a byte, high bit: more follows); a zero difference is followed by a varint
// count of the further zero differences that come after it. Sized exactly (two passes).
class PackedInts {
 public:
  PackedInts() = default;
  PackedInts(const int32_t* values, size_t n);

  size_t size() const { return n_; }
  size_t bytes() const { return bytes_.size(); }
  // Writes the size() values into out.
  void Unpack(int32_t* out) const;

 private:
  size_t n_ = 0;
  std::vector<uint8_t> bytes_;
};

}  // namespace mmt

#endif  // MMT_CORE_PACKED_INTS_H_
