// The arrays of MESH_ENCODING_COMPACT blocks (see mmt/v1/mesh_service.proto): each one zstd
// frame over the byte planes of per-value residuals.
//   grid points      x, y, z each minus the previous vertex's (0 before the first), zigzag
//                    int32, 4 byte planes;
//   element ids      the first id minus the previous element's first id, every other id minus
//                    its element's first id, zigzag int32, 4 byte planes;
//   labels, regions  each minus the previous element's value in the same column, zigzag
//                    int32, 4 byte planes;
//   positions        the float64 bit pattern XOR the previous vertex's same coordinate, 8
//                    byte planes (lossless).
// Byte plane b holds byte b (little-endian) of every residual in order; zigzag maps d to
// (d << 1) ^ (d >> 31) in 32-bit two's complement, so every int32 round-trips. A block decodes
// alone: predictions start from 0 in each.
#ifndef MMT_PROTO_MESH_CODEC_H_
#define MMT_PROTO_MESH_CODEC_H_

#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>

#include "absl/status/status.h"
#include "core/interface_mesh.h"

namespace mmt {

// zstd level of the packed arrays: 1 keeps the server's send path at a few hundred MB/s of
// raw mesh per core; higher levels gain a few per cent for several times the CPU.
inline constexpr int kMeshZstdLevel = 1;

std::string PackGridPoints(const GridPoint* points, size_t n);
std::string PackPositions(const Vec3* positions, size_t n);
// `n` elements of `width` ids each, row after row.
std::string PackElementIds(const int32_t* ids, size_t n, size_t width);
// `n` elements of `width` values each (a label pair: 2; a region: 1).
std::string PackLabels(const int32_t* values, size_t n, size_t width);

// The inverses, into `out` (room for exactly `n` items); DataLoss naming `what` when `data`
// is not a zstd frame of exactly the size n items need.
absl::Status UnpackGridPoints(std::string_view data, size_t n, const char* what, GridPoint* out);
absl::Status UnpackPositions(std::string_view data, size_t n, const char* what, Vec3* out);
// UnpackElementIds also gives, through `max_id` when not null, the largest id as unsigned (a
// negative id counts as larger than any vertex count).
absl::Status UnpackElementIds(std::string_view data, size_t n, size_t width, const char* what,
                              int32_t* out, uint32_t* max_id = nullptr);
absl::Status UnpackLabels(std::string_view data, size_t n, size_t width, const char* what,
                          int32_t* out);

// OK when `data` is a zstd frame that states it unpacks to `n` items of `item_bytes` (checked
// before anything is allocated for them); DataLoss naming `what` otherwise.
absl::Status CheckPacked(std::string_view data, size_t n, size_t item_bytes, const char* what);

// The largest packed size of `raw_bytes` of residuals (zstd's bound), for sizing blocks.
size_t PackedBound(size_t raw_bytes);

}  // namespace mmt

#endif  // MMT_PROTO_MESH_CODEC_H_
