#include "core/packed_ints.h"

namespace mmt {
namespace {

uint32_t ZigZag(uint32_t delta) {
  return (delta << 1) ^ (0u - (delta >> 31));
}
uint32_t UnZigZag(uint32_t z) { return (z >> 1) ^ (0u - (z & 1)); }

// Calls put(byte) for each byte of x's varint.
template <typename Put>
void Varint(uint32_t x, Put&& put) {
  while (x >= 0x80) {
    put(static_cast<uint8_t>(x | 0x80));
    x >>= 7;
  }
  put(static_cast<uint8_t>(x));
}

// Calls put(byte) for every byte of the packed form of values[0, n).
template <typename Put>
void Encode(const int32_t* values, size_t n, Put&& put) {
  uint32_t previous = 0;
  for (size_t i = 0; i < n;) {
    const uint32_t v = static_cast<uint32_t>(values[i]);
    const uint32_t delta = v - previous;  // modulo 2^32: exact on the way back
    Varint(ZigZag(delta), put);
    ++i;
    if (delta == 0) {
      size_t run = 0;
      while (i < n && static_cast<uint32_t>(values[i]) == v && run < 0xffffffffu) {
        ++run;
        ++i;
      }
      Varint(static_cast<uint32_t>(run), put);
    }
    previous = v;
  }
}

}  // namespace

PackedInts::PackedInts(const int32_t* values, size_t n) : n_(n) {
  size_t total = 0;
  Encode(values, n, [&](uint8_t) { ++total; });
  bytes_.resize(total);
  uint8_t* p = bytes_.data();
  Encode(values, n, [&](uint8_t b) { *p++ = b; });
}

void PackedInts::Unpack(int32_t* out) const {
  const uint8_t* p = bytes_.data();
  auto varint = [&] {
    uint32_t x = 0;
    for (int shift = 0;; shift += 7) {
      const uint8_t b = *p++;
      x |= static_cast<uint32_t>(b & 0x7f) << shift;
      if (b < 0x80) return x;
    }
  };
  uint32_t previous = 0;
  for (size_t i = 0; i < n_;) {
    const uint32_t delta = UnZigZag(varint());
    previous += delta;
    out[i++] = static_cast<int32_t>(previous);
    if (delta == 0) {
      for (uint32_t run = varint(); run > 0; --run) out[i++] = static_cast<int32_t>(previous);
    }
  }
}

}  // namespace mmt
