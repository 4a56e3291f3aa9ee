// The meshing server: the Mesh service on a bounded worker pool, health, reflection,
// keepalive and a two-step shutdown (drain, then stop).
#ifndef MMT_SERVER_MESH_SERVER_H_
#define MMT_SERVER_MESH_SERVER_H_

#include <grpcpp/grpcpp.h>

#include <atomic>
#include <memory>
#include <string>

#include "absl/status/statusor.h"
#include "absl/time/time.h"
#include "server/idle_memory_release.h"
#include "server/job_scheduler.h"
#include "server/mesh_call.h"

namespace mmt {

// The health service name that stays SERVING while draining (for liveness probes).
inline constexpr char kLivenessService[] = "liveness";

struct ServerOptions {
  std::string listen = "0.0.0.0:50051";  // host:port; port 0 picks one; "" in-process only
  int workers = 0;      // jobs meshed at once; 0: the hardware threads
  int max_queue = 16;   // jobs waiting for a worker, at most; beyond, RESOURCE_EXHAUSTED
  int job_threads = 0;  // meshing threads per job; 0: hardware threads / workers, at least 1
  CallLimits limits;
  int max_request_bytes = 64 << 20;               // largest request message accepted
  absl::Duration keepalive_time = absl::Seconds(30);    // pings on idle connections
  absl::Duration keepalive_timeout = absl::Seconds(10);
  std::shared_ptr<spdlog::logger> log;  // default: spdlog's default logger
  // TLS: PEM files. With a client CA, clients must present a certificate it signed.
  std::string tls_cert, tls_key, tls_client_ca;
  std::string tokens_file;  // "TOKEN USER QUOTA" lines; empty: no authentication
  std::string metrics_address;  // Prometheus /metrics on host:port (port 0 picks); empty: none
  // An upload that sends nothing for this long ends (DEADLINE_EXCEEDED naming the flag).
  absl::Duration upload_idle_timeout = absl::Seconds(10);
};

class MeshServer {
 public:
  static absl::StatusOr<std::unique_ptr<MeshServer>> Start(const ServerOptions& options);
  // Stops at once (cancelling calls in flight), if Stop has not run.
  ~MeshServer();

  int port() const { return port_; }  // the bound port, 0 for in-process only
  std::shared_ptr<grpc::Channel> InProcessChannel();
  int active_calls() const { return active_calls_.load(); }
  // No call alive and no job running or queued (a cancelled call's job may outlive it).
  bool idle() const;
  int metrics_port() const { return metrics_ == nullptr ? 0 : metrics_->port(); }

  // Health turns NOT_SERVING and new Mesh calls are refused (UNAVAILABLE); calls in flight go on.
  void BeginDrain();
  // Drains, waits for the calls in flight until `deadline`, cancels the rest, and stops.
  void Stop(absl::Time deadline);

 private:
  class Service;
  MeshServer() = default;

  ServerOptions options_;
  std::unique_ptr<UploadWatchdog> watchdog_;  // outlives the calls (reset after the scheduler)
  std::unique_ptr<JobScheduler> scheduler_;
  std::unique_ptr<TokenTable> tokens_;
  std::unique_ptr<ServiceMetrics> metrics_;
  UserQuotas quotas_;
  std::atomic<uint64_t> next_request_id_{1};
  std::atomic<int> active_calls_{0};
  std::atomic<bool> draining_{false};
  CallEnvironment env_;
  std::unique_ptr<Service> service_;
  std::unique_ptr<grpc::Server> server_;
  std::unique_ptr<IdleMemoryRelease> memory_release_;  // reads scheduler_ and active_calls_
  int port_ = 0;
  bool stopped_ = false;
};

}  // namespace mmt

#endif  // MMT_SERVER_MESH_SERVER_H_
