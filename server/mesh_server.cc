#include "server/mesh_server.h"

#include <grpcpp/ext/proto_server_reflection_plugin.h>
#include <grpcpp/health_check_service_interface.h>

#include <algorithm>
#include <thread>

#include "absl/strings/str_format.h"
#include "core/io/flag_file.h"
#include "core/mesh_pipeline.h"
#include "core/thread_pool.h"
#include "spdlog/spdlog.h"

namespace mmt {


class MeshServer::Service final : public v1::MeshService::CallbackService {
 public:
  explicit Service(const CallEnvironment* env) : env_(env) {}
  grpc::ServerBidiReactor<v1::MeshRequest, v1::MeshResponse>* Mesh(
      grpc::CallbackServerContext* context) override {
    return new MeshCall(context, env_);
  }

 private:
  const CallEnvironment* env_;
};

absl::StatusOr<std::unique_ptr<MeshServer>> MeshServer::Start(const ServerOptions& options) {
  std::unique_ptr<MeshServer> s(new MeshServer());
  s->options_ = options;
  BuildAllCubeCases();  // a flat footprint from the start
  const int cores = ResolveThreadCount(0);
  const int workers = options.workers > 0 ? options.workers : cores;
  if (options.max_queue < 0) return absl::InvalidArgumentError("--max-queue must be 0 or more");
  s->env_.limits = options.limits;
  s->env_.job_threads = options.job_threads > 0 ? options.job_threads : std::max(1, cores / workers);
  s->env_.log = options.log ? options.log : spdlog::default_logger();
  s->env_.next_request_id = &s->next_request_id_;
  s->env_.active_calls = &s->active_calls_;
  s->env_.draining = &s->draining_;
  if (!options.tokens_file.empty()) {
    absl::StatusOr<std::unique_ptr<TokenTable>> tokens = TokenTable::Load(options.tokens_file);
    if (!tokens.ok()) return tokens.status();
    s->tokens_ = *std::move(tokens);
    s->env_.tokens = s->tokens_.get();
    s->env_.quotas = &s->quotas_;
  }
  if (!options.metrics_address.empty()) {
    absl::StatusOr<std::unique_ptr<ServiceMetrics>> metrics = ServiceMetrics::Start(options.metrics_address);
    if (!metrics.ok()) return metrics.status();
    s->metrics_ = *std::move(metrics);
    s->env_.metrics = s->metrics_.get();
  }
  if (!(options.upload_idle_timeout > absl::ZeroDuration())) {
    return absl::InvalidArgumentError("--upload-idle-timeout must be positive");
  }
  s->watchdog_ = std::make_unique<UploadWatchdog>(options.upload_idle_timeout);
  s->env_.watchdog = s->watchdog_.get();
  // The workers start after the environment they read is complete.
  s->scheduler_ = std::make_unique<JobScheduler>(workers, options.max_queue);
  s->env_.scheduler = s->scheduler_.get();
  s->service_ = std::make_unique<Service>(&s->env_);
  std::shared_ptr<grpc::ServerCredentials> credentials = grpc::InsecureServerCredentials();
  if (!options.tls_cert.empty() || !options.tls_key.empty()) {
    absl::StatusOr<std::string> cert = ReadFlagFile(options.tls_cert, "--tls-cert");
    if (!cert.ok()) return cert.status();
    absl::StatusOr<std::string> key = ReadFlagFile(options.tls_key, "--tls-key");
    if (!key.ok()) return key.status();
    grpc::SslServerCredentialsOptions ssl;
    ssl.pem_key_cert_pairs.push_back({*key, *cert});
    if (!options.tls_client_ca.empty()) {
      absl::StatusOr<std::string> ca = ReadFlagFile(options.tls_client_ca, "--tls-client-ca");
      if (!ca.ok()) return ca.status();
      ssl.pem_root_certs = *ca;
      ssl.client_certificate_request = GRPC_SSL_REQUEST_AND_REQUIRE_CLIENT_CERTIFICATE_AND_VERIFY;
    }
    credentials = grpc::SslServerCredentials(ssl);
  } else if (!options.tls_client_ca.empty()) {
    return absl::InvalidArgumentError("--tls-client-ca needs --tls-cert and --tls-key");
  }

  grpc::EnableDefaultHealthCheckService(true);
  grpc::reflection::InitProtoReflectionServerBuilderPlugin();
  grpc::ServerBuilder builder;
  if (!options.listen.empty()) {
    builder.AddListeningPort(options.listen, credentials, &s->port_);
  }
  builder.RegisterService(s->service_.get());
  builder.SetMaxReceiveMessageSize(options.max_request_bytes);
  builder.SetMaxSendMessageSize(64 << 20);
  builder.AddChannelArgument(GRPC_ARG_KEEPALIVE_TIME_MS,
                             static_cast<int>(absl::ToInt64Milliseconds(options.keepalive_time)));
  builder.AddChannelArgument(GRPC_ARG_KEEPALIVE_TIMEOUT_MS,
                             static_cast<int>(absl::ToInt64Milliseconds(options.keepalive_timeout)));
  builder.AddChannelArgument(GRPC_ARG_KEEPALIVE_PERMIT_WITHOUT_CALLS, 1);
  // Clients may ping as often as every 10 s without being told off.
  builder.AddChannelArgument(GRPC_ARG_HTTP2_MIN_RECV_PING_INTERVAL_WITHOUT_DATA_MS, 10000);
  builder.AddChannelArgument(GRPC_ARG_HTTP2_MAX_PING_STRIKES, 0);
  s->server_ = builder.BuildAndStart();
  if (s->server_ == nullptr || (!options.listen.empty() && s->port_ == 0)) {
    return absl::UnavailableError(absl::StrFormat("cannot listen on %s", options.listen));
  }
  MeshServer* const server = s.get();
  s->memory_release_ = std::make_unique<IdleMemoryRelease>(
      [server] { return server->idle(); }, [server] { return server->next_request_id_.load(); });
  grpc::HealthCheckServiceInterface* health = s->server_->GetHealthCheckService();
  health->SetServingStatus(true);
  health->SetServingStatus(v1::MeshService::service_full_name(), true);
  // Liveness: SERVING for as long as the process serves, through the drain (a liveness probe
  // must not kill a draining server); "" and the service turn NOT_SERVING when it drains.
  health->SetServingStatus(kLivenessService, true);
  s->env_.log->info(
      "serving on {}{}{} ({} workers, {} meshing threads per job, queue {}, upload idle timeout {} "
      "s)",
      options.listen.empty() ? "in-process" : absl::StrFormat("port %d", s->port_),
      options.tls_cert.empty() ? "" : " with TLS",
      s->tokens_ == nullptr ? "" : ", bearer tokens required", workers, s->env_.job_threads,
      options.max_queue, absl::ToDoubleSeconds(options.upload_idle_timeout));
  return s;
}

bool MeshServer::idle() const {
  const JobScheduler::Load load = scheduler_->load();
  return active_calls_.load() == 0 && load.running == 0 && load.queued == 0;
}

MeshServer::~MeshServer() {
  if (server_ != nullptr && !stopped_) Stop(absl::Now());
}

std::shared_ptr<grpc::Channel> MeshServer::InProcessChannel() {
  grpc::ChannelArguments args;
  args.SetMaxReceiveMessageSize(64 << 20);
  return server_->InProcessChannel(args);
}

void MeshServer::BeginDrain() {
  if (draining_.exchange(true)) return;
  grpc::HealthCheckServiceInterface* health = server_->GetHealthCheckService();
  health->SetServingStatus(false);  // every name, liveness too: set that one back
  health->SetServingStatus(kLivenessService, true);
  env_.log->info("draining: {} calls in flight", active_calls_.load());
}

void MeshServer::Stop(absl::Time deadline) {
  if (stopped_) return;
  stopped_ = true;
  memory_release_.reset();
  BeginDrain();
  while (active_calls_.load() > 0 && absl::Now() < deadline) absl::SleepFor(absl::Milliseconds(20));
  const int left = active_calls_.load();
  if (left > 0) env_.log->warn("drain timeout: cancelling {} calls", left);
  server_->Shutdown(absl::ToChronoTime(absl::Now()));  // cancels what is left, waits for it
  scheduler_.reset();  // the cancelled jobs end; then the workers join
  watchdog_.reset();
  env_.log->info("stopped");
}

}  // namespace mmt
