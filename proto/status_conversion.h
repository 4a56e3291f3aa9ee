// The one place where absl::Status and grpc::Status meet. Their codes are the same numbers.
#ifndef MMT_PROTO_STATUS_CONVERSION_H_
#define MMT_PROTO_STATUS_CONVERSION_H_

#include <grpcpp/support/status.h>

#include "absl/status/status.h"

namespace mmt {

grpc::Status ToGrpcStatus(const absl::Status& status);
absl::Status FromGrpcStatus(const grpc::Status& status);

// Trailing metadata of a RESOURCE_EXHAUSTED status when the server is full (rather than the
// request too large): milliseconds after which a retry may find room, in decimal.
inline constexpr char kRetryAfterMetadata[] = "retry-after-ms";

}  // namespace mmt

#endif  // MMT_PROTO_STATUS_CONVERSION_H_
