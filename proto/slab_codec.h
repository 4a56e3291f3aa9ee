// Compression of slab payloads (label slices): none, deflate (zlib format) or zstd.
#ifndef MMT_PROTO_SLAB_CODEC_H_
#define MMT_PROTO_SLAB_CODEC_H_

#include <string>
#include <string_view>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "mmt/v1/mesh_service.pb.h"

namespace mmt {

// `raw` compressed with `codec` (levels: zstd 3, deflate 6; fast enough to keep up with a
// gigabit link on one core).
absl::StatusOr<std::string> CompressSlab(v1::Codec codec, std::string_view raw);

// `data` decompressed into `out`, which must come to exactly `expected_bytes`; InvalidArgument
// naming the codec otherwise (corrupt data, or more or fewer bytes than the slices need).
absl::Status DecompressSlab(v1::Codec codec, std::string_view data, size_t expected_bytes,
                            std::string* out);

}  // namespace mmt

#endif  // MMT_PROTO_SLAB_CODEC_H_
