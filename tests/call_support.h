// Raw Mesh calls for the service tests: requests written as given, responses drained.
#ifndef MMT_TESTS_CALL_SUPPORT_H_
#define MMT_TESTS_CALL_SUPPORT_H_

#include <grpcpp/grpcpp.h>

#include <memory>
#include <vector>

#include "mmt/v1/mesh_service.pb.h"

namespace mmt::testing {

// Sends `requests`, then ends the upload; the final status. `context`: the call's, when the
// test sets a deadline or metadata.
grpc::Status Exchange(std::shared_ptr<grpc::Channel> channel, const std::vector<v1::MeshRequest>& requests,
                      grpc::ClientContext* context = nullptr);

}  // namespace mmt::testing

#endif  // MMT_TESTS_CALL_SUPPORT_H_
