// The request side of the protocol: the volume header to and from the core's terms.
#ifndef MMT_PROTO_REQUEST_MESSAGES_H_
#define MMT_PROTO_REQUEST_MESSAGES_H_

#include <cstdint>

#include "absl/status/statusor.h"
#include "core/grid/label_volume.h"
#include "core/mesh_job.h"
#include "mmt/v1/mesh_service.pb.h"

namespace mmt {

inline constexpr uint32_t kDefaultChunkBytes = 1 << 20;
inline constexpr uint32_t kMinChunkBytes = 64 << 10;

// What a header asks for.
struct VolumeRequest {
  VolumeGeometry geometry;
  LabelType type = LabelType::kUint8;
  v1::Codec codec = v1::CODEC_NONE;
  MeshJobOptions job;  // job.mesh.threads 0: the server chooses; job.mesh.piece: the header's
  uint32_t max_chunk_bytes = kDefaultChunkBytes;
  // Of the response's mesh blocks; a value this server does not know reads as plain.
  v1::MeshEncoding mesh_encoding = v1::MESH_ENCODING_PLAIN;
};

// The header's request, or InvalidArgument naming what is wrong (dims, spacing, direction,
// label type, codec, options).
absl::StatusOr<VolumeRequest> ParseVolumeHeader(const v1::VolumeHeader& header);

// The header for a request (the client side). `request.job.mesh.threads` is not sent.
v1::VolumeHeader MakeVolumeHeader(const VolumeRequest& request);

}  // namespace mmt

#endif  // MMT_PROTO_REQUEST_MESSAGES_H_
