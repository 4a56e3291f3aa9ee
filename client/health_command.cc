#include "client/health_command.h"

#include <chrono>
#include <cstdio>

#include "client/remote_mesh.h"
#include "core/io/flag_file.h"
#include "grpc/health/v1/health.grpc.pb.h"
#include "spdlog/spdlog.h"

namespace mmt {

int RunHealthCommand(const HealthCommandOptions& o) {
  RemoteOptions remote;
  remote.server = o.server;
  remote.tls = o.tls;
  if (!o.tls_ca.empty()) {
    absl::StatusOr<std::string> ca = ReadFlagFile(o.tls_ca, "--tls-ca");
    if (!ca.ok()) {
      spdlog::error("{}", std::string(ca.status().message()));
      return 2;
    }
    remote.tls_ca = *std::move(ca);
  }
  auto stub = grpc::health::v1::Health::NewStub(MakeChannel(remote));
  grpc::ClientContext context;
  context.set_deadline(std::chrono::system_clock::now() +
                       std::chrono::milliseconds(static_cast<int64_t>(o.timeout_s * 1000)));
  grpc::health::v1::HealthCheckRequest request;
  request.set_service(o.service);
  grpc::health::v1::HealthCheckResponse response;
  const grpc::Status status = stub->Check(&context, request, &response);
  if (!status.ok()) {
    spdlog::error("server {}: {}", o.server, status.error_message());
    return 1;
  }
  std::printf("%s\n", grpc::health::v1::HealthCheckResponse::ServingStatus_Name(response.status()).c_str());
  return response.status() == grpc::health::v1::HealthCheckResponse::SERVING ? 0 : 1;
}

}  // namespace mmt
