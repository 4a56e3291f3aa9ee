#include "tests/call_support.h"

#include <thread>

#include "mmt/v1/mesh_service.grpc.pb.h"

namespace mmt::testing {

grpc::Status Exchange(std::shared_ptr<grpc::Channel> channel, const std::vector<v1::MeshRequest>& requests,
                      grpc::ClientContext* context) {
  grpc::ClientContext own;
  if (context == nullptr) context = &own;
  auto stub = v1::MeshService::NewStub(channel);
  std::unique_ptr<grpc::ClientReaderWriter<v1::MeshRequest, v1::MeshResponse>> stream = stub->Mesh(context);
  std::thread reader([&] {
    v1::MeshResponse r;
    while (stream->Read(&r)) {
    }
  });
  for (const v1::MeshRequest& r : requests) {
    if (!stream->Write(r)) break;
  }
  stream->WritesDone();
  reader.join();
  return stream->Finish();
}

}  // namespace mmt::testing
