#include "proto/mesh_codec.h"

#include <zstd.h>

#include <algorithm>
#include <bit>
#include <cstring>
#include <memory>
#include <vector>

#include "absl/strings/str_format.h"
#include "core/buffer.h"

namespace mmt {
namespace {

static_assert(std::endian::native == std::endian::little, "byte planes are taken little-endian");

uint32_t Zigzag(uint32_t d) {
  return (d << 1) ^ static_cast<uint32_t>(static_cast<int32_t>(d) >> 31);
}
uint32_t Unzigzag(uint32_t z) { return (z >> 1) ^ (0u - (z & 1)); }

struct CctxFree {
  void operator()(ZSTD_CCtx* c) const { ZSTD_freeCCtx(c); }
};
struct DctxFree {
  void operator()(ZSTD_DCtx* d) const { ZSTD_freeDCtx(d); }
};

// Per thread: contexts and scratch reused from block to block.
struct Scratch {
  std::unique_ptr<ZSTD_CCtx, CctxFree> cctx{ZSTD_createCCtx()};
  std::unique_ptr<ZSTD_DCtx, DctxFree> dctx{ZSTD_createDCtx()};
  Buffer<uint8_t> planes;  // default-initialised: no zero fill
  std::unique_ptr<char[]> packed;  // compression output, of packed_size bytes
  size_t packed_size = 0;
};
Scratch& ThreadScratch() {
  thread_local Scratch scratch;
  return scratch;
}

// The thread's planes scratch, `bytes` long (not zero-filled: every byte is written).
uint8_t* PlanesFor(size_t bytes) {
  Scratch& s = ThreadScratch();
  ResizeScratch(&s.planes, bytes);
  return s.planes.data();
}

// Residual k of m into 4 (8) byte planes: byte b of every residual in plane b.
inline void Put32(uint8_t* p, size_t m, size_t k, uint32_t v) {
  p[k] = static_cast<uint8_t>(v);
  p[m + k] = static_cast<uint8_t>(v >> 8);
  p[2 * m + k] = static_cast<uint8_t>(v >> 16);
  p[3 * m + k] = static_cast<uint8_t>(v >> 24);
}
inline void Put64(uint8_t* p, size_t m, size_t k, uint64_t v) {
  for (size_t b = 0; b < 8; ++b) p[b * m + k] = static_cast<uint8_t>(v >> (8 * b));
}

// Compresses the thread's planes (as PlanesFor left them).
std::string CompressPlanes() {
  Scratch& s = ThreadScratch();
  // Into a scratch buffer of zstd's bound (not zero-filled), then only the packed bytes copied.
  const size_t bound = ZSTD_compressBound(s.planes.size());
  if (s.packed_size < bound) {  // geometric growth: blocks grow a little from slab to slab
    s.packed_size = std::max(bound, 2 * s.packed_size);
    s.packed.reset(new char[s.packed_size]);
  }
  const size_t size = ZSTD_compressCCtx(s.cctx.get(), s.packed.get(), bound, s.planes.data(),
                                        s.planes.size(), kMeshZstdLevel);
  // Compression into a buffer of zstd's own bound cannot fail but for memory.
  return ZSTD_isError(size) ? std::string() : std::string(s.packed.get(), size);
}

// The inverse's first half: exactly n values' planes from `data`, into the thread's scratch
// (the caller reads them with Plane32 / Plane64, fused with its own decoding: no array of
// residuals is written and read back).
absl::Status UnpackPlanes(std::string_view data, size_t bytes, const char* what,
                          const uint8_t** planes) {
  Scratch& s = ThreadScratch();
  const unsigned long long content = ZSTD_getFrameContentSize(data.data(), data.size());
  if (content == ZSTD_CONTENTSIZE_ERROR ||
      (content != ZSTD_CONTENTSIZE_UNKNOWN && content != bytes)) {
    return absl::DataLossError(absl::StrFormat(
        "server sent %s whose packed data is not a zstd frame of %d bytes", what, bytes));
  }
  ResizeScratch(&s.planes, bytes);
  const size_t got =
      ZSTD_decompressDCtx(s.dctx.get(), s.planes.data(), bytes, data.data(), data.size());
  if (ZSTD_isError(got) || got != bytes) {
    return absl::DataLossError(
        absl::StrFormat("server sent %s whose packed data is corrupt", what));
  }
  *planes = s.planes.data();
  return absl::OkStatus();
}

// Value i of n from 4 (8) byte planes.
inline uint32_t Plane32(const uint8_t* p, size_t n, size_t i) {
  return static_cast<uint32_t>(p[i]) | static_cast<uint32_t>(p[n + i]) << 8 |
         static_cast<uint32_t>(p[2 * n + i]) << 16 | static_cast<uint32_t>(p[3 * n + i]) << 24;
}
inline uint64_t Plane64(const uint8_t* p, size_t n, size_t i) {
  uint64_t v = 0;
  for (size_t b = 0; b < 8; ++b) v |= static_cast<uint64_t>(p[b * n + i]) << (8 * b);
  return v;
}

}  // namespace

size_t PackedBound(size_t raw_bytes) { return ZSTD_compressBound(raw_bytes); }

absl::Status CheckPacked(std::string_view data, size_t n, size_t item_bytes, const char* what) {
  const unsigned long long content = ZSTD_getFrameContentSize(data.data(), data.size());
  if (content != n * item_bytes) {
    return absl::DataLossError(absl::StrFormat(
        "server sent %s whose packed data is not a zstd frame of %d bytes", what, n * item_bytes));
  }
  return absl::OkStatus();
}

std::string PackGridPoints(const GridPoint* p, size_t n) {
  const size_t m = 3 * n;
  uint8_t* r = PlanesFor(m * sizeof(uint32_t));
  GridPoint prev{0, 0, 0};
  for (size_t i = 0; i < n; ++i) {
    Put32(r, m, 3 * i, Zigzag(static_cast<uint32_t>(p[i].x) - static_cast<uint32_t>(prev.x)));
    Put32(r, m, 3 * i + 1, Zigzag(static_cast<uint32_t>(p[i].y) - static_cast<uint32_t>(prev.y)));
    Put32(r, m, 3 * i + 2, Zigzag(static_cast<uint32_t>(p[i].z) - static_cast<uint32_t>(prev.z)));
    prev = p[i];
  }
  return CompressPlanes();
}

absl::Status UnpackGridPoints(std::string_view data, size_t n, const char* what, GridPoint* out) {
  const uint8_t* r;
  if (absl::Status s = UnpackPlanes(data, 3 * n * sizeof(uint32_t), what, &r); !s.ok()) return s;
  const size_t m = 3 * n;
  uint32_t x = 0, y = 0, z = 0;
  for (size_t i = 0; i < n; ++i) {
    x += Unzigzag(Plane32(r, m, 3 * i));
    y += Unzigzag(Plane32(r, m, 3 * i + 1));
    z += Unzigzag(Plane32(r, m, 3 * i + 2));
    out[i] = {static_cast<int32_t>(x), static_cast<int32_t>(y), static_cast<int32_t>(z)};
  }
  return absl::OkStatus();
}

std::string PackPositions(const Vec3* p, size_t n) {
  const size_t m = 3 * n;
  uint8_t* r = PlanesFor(m * sizeof(uint64_t));
  uint64_t prev[3] = {0, 0, 0};
  for (size_t i = 0; i < n; ++i) {
    for (size_t c = 0; c < 3; ++c) {
      const uint64_t bits = std::bit_cast<uint64_t>(p[i][c]);
      Put64(r, m, 3 * i + c, bits ^ prev[c]);
      prev[c] = bits;
    }
  }
  return CompressPlanes();
}

absl::Status UnpackPositions(std::string_view data, size_t n, const char* what, Vec3* out) {
  const uint8_t* r;
  if (absl::Status s = UnpackPlanes(data, 3 * n * sizeof(uint64_t), what, &r); !s.ok()) return s;
  const size_t m = 3 * n;
  uint64_t prev[3] = {0, 0, 0};
  for (size_t i = 0; i < n; ++i) {
    for (size_t c = 0; c < 3; ++c) {
      prev[c] ^= Plane64(r, m, 3 * i + c);
      out[i][c] = std::bit_cast<double>(prev[c]);
    }
  }
  return absl::OkStatus();
}

std::string PackElementIds(const int32_t* ids, size_t n, size_t width) {
  const size_t m = width * n;
  uint8_t* r = PlanesFor(m * sizeof(uint32_t));
  uint32_t prev_first = 0;
  for (size_t i = 0; i < n; ++i) {
    const int32_t* e = ids + i * width;
    const uint32_t first = static_cast<uint32_t>(e[0]);
    Put32(r, m, i * width, Zigzag(first - prev_first));
    for (size_t j = 1; j < width; ++j) {
      Put32(r, m, i * width + j, Zigzag(static_cast<uint32_t>(e[j]) - first));
    }
    prev_first = first;
  }
  return CompressPlanes();
}

absl::Status UnpackElementIds(std::string_view data, size_t n, size_t width, const char* what,
                              int32_t* out, uint32_t* max_id) {
  const uint8_t* r;
  if (absl::Status s = UnpackPlanes(data, width * n * sizeof(uint32_t), what, &r); !s.ok()) {
    return s;
  }
  const size_t m = width * n;
  uint32_t first = 0, most = 0;
  for (size_t i = 0; i < n; ++i) {
    first += Unzigzag(Plane32(r, m, i * width));
    out[i * width] = static_cast<int32_t>(first);
    most = std::max(most, first);
    for (size_t j = 1; j < width; ++j) {
      const uint32_t id = first + Unzigzag(Plane32(r, m, i * width + j));
      out[i * width + j] = static_cast<int32_t>(id);
      most = std::max(most, id);
    }
  }
  if (max_id != nullptr) *max_id = most;
  return absl::OkStatus();
}

std::string PackLabels(const int32_t* values, size_t n, size_t width) {
  const size_t m = width * n;
  uint8_t* r = PlanesFor(m * sizeof(uint32_t));
  for (size_t k = 0; k < m; ++k) {
    const uint32_t prev = k >= width ? static_cast<uint32_t>(values[k - width]) : 0;
    Put32(r, m, k, Zigzag(static_cast<uint32_t>(values[k]) - prev));
  }
  return CompressPlanes();
}

absl::Status UnpackLabels(std::string_view data, size_t n, size_t width, const char* what,
                          int32_t* out) {
  const uint8_t* r;
  if (absl::Status s = UnpackPlanes(data, width * n * sizeof(uint32_t), what, &r); !s.ok()) {
    return s;
  }
  const size_t m = width * n;
  for (size_t k = 0; k < m; ++k) {
    const uint32_t prev = k >= width ? static_cast<uint32_t>(out[k - width]) : 0;
    out[k] = static_cast<int32_t>(prev + Unzigzag(Plane32(r, m, k)));
  }
  return absl::OkStatus();
}

}  // namespace mmt
