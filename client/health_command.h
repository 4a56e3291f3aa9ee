// `mmt health`: a server's grpc.health.v1 status, for container health checks and scripts.
#ifndef MMT_CLIENT_HEALTH_COMMAND_H_
#define MMT_CLIENT_HEALTH_COMMAND_H_

#include <string>

namespace mmt {

struct HealthCommandOptions {
  std::string server;       // host:port
  std::string service;      // "" (overall), mmt.v1.MeshService, or liveness
  double timeout_s = 5;
  bool tls = false;
  std::string tls_ca;       // path
};

// Prints the status; exit code 0 when SERVING, 1 when not (or unreachable), 2 on bad flags.
int RunHealthCommand(const HealthCommandOptions& options);

}  // namespace mmt

#endif  // MMT_CLIENT_HEALTH_COMMAND_H_
