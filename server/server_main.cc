// mmt-server: the meshing service. Flags only here; everything else in mmt_service.
#include <malloc.h>
#include <signal.h>

#include <cstdio>
#include <fstream>
#include <string>

#include "CLI/CLI.hpp"
#include "absl/strings/str_format.h"
#include "absl/time/clock.h"
#include "core/huge_page_heap.h"
#include "core/io/atomic_file.h"
#include "server/mesh_server.h"
#include "spdlog/spdlog.h"

int main(int argc, char** argv) {
  mmt::RestartOnHugePageHeap(argv);
  // Blocks of 256 KiB and more (mesh buffers, slabs) come from mmap and go back to the system
  // when freed; glibc's default threshold grows with the largest block freed, which leaves a
  // long-running server holding its busiest moment's heap, fragmented. No measurable cost.
  mallopt(M_MMAP_THRESHOLD, 256 << 10);
  CLI::App app{"mmt-server: multiregional marching tetrahedra as a gRPC service (mmt.v1.MeshService)"};
  mmt::ServerOptions o;
  double drain_timeout = 30, keepalive = 30;
  std::string log_level = "info";
  std::string port_file;
  app.add_option("--listen", o.listen,
                 "Address to listen on, host:port; port 0: a free port, reported on stdout "
                 "('listening on HOST:PORT') and in --port-file")
      ->capture_default_str();
  app.add_option("--port-file", port_file,
                 "Once the port is bound, write its number here (atomically: the file appears "
                 "complete, after the server listens)");
  app.add_option("--workers", o.workers, "Jobs meshed at once (0: the cores)")->capture_default_str();
  app.add_option("--max-queue", o.max_queue, "Jobs waiting for a worker, at most")->capture_default_str();
  app.add_option("--job-threads", o.job_threads,
                 "Meshing threads per job (0: cores / workers)")->capture_default_str();
  app.add_option("--max-voxels", o.limits.max_voxels, "Largest volume accepted, voxels")
      ->capture_default_str();
  app.add_option("--max-labels", o.limits.max_labels, "Most distinct labels accepted")
      ->capture_default_str();
  app.add_option("--max-output-bytes", o.limits.max_output_bytes,
                 "Most response bytes per call")->capture_default_str();
  app.add_option("--max-request-bytes", o.max_request_bytes, "Largest request message, bytes")
      ->capture_default_str();
  app.add_option("--drain-timeout", drain_timeout,
                 "On SIGTERM, seconds to let calls in flight finish before cancelling them")
      ->capture_default_str();
  double upload_idle_timeout = 10;
  app.add_option("--upload-idle-timeout", upload_idle_timeout,
                 "Seconds an upload may send nothing before it is ended (DEADLINE_EXCEEDED); a "
                 "call waiting for its client holds no worker meanwhile")
      ->capture_default_str();
  app.add_option("--keepalive", keepalive, "Seconds between keepalive pings on idle connections")
      ->capture_default_str();
  app.add_option("--tls-cert", o.tls_cert, "TLS: the server's certificate chain (PEM)");
  app.add_option("--tls-key", o.tls_key, "TLS: the server's private key (PEM)");
  app.add_option("--tls-client-ca", o.tls_client_ca,
                 "TLS: require client certificates signed by this CA (PEM)");
  app.add_option("--tokens", o.tokens_file,
                 "Require bearer tokens: a file of 'TOKEN USER QUOTA' lines (quota: calls at once)");
  app.add_option("--metrics", o.metrics_address,
                 "Serve Prometheus metrics at http://HOST:PORT/metrics (e.g. 0.0.0.0:9464)");
  int metrics_port = -1;
  app.add_option("--metrics-port", metrics_port, "Same as --metrics 0.0.0.0:PORT")
      ->excludes("--metrics");
  app.add_option("--log-level", log_level, "trace, debug, info, warn, error")->capture_default_str();
  CLI11_PARSE(app, argc, argv);

  spdlog::set_level(spdlog::level::from_str(log_level));
  spdlog::set_pattern("%Y-%m-%dT%H:%M:%S.%e %^%l%$ %v");
  o.keepalive_time = absl::Seconds(keepalive);
  o.upload_idle_timeout = absl::Seconds(upload_idle_timeout);
  if (metrics_port >= 0) o.metrics_address = "0.0.0.0:" + std::to_string(metrics_port);
  if (o.workers < 0 || o.job_threads < 0 || o.limits.max_voxels <= 0 || o.limits.max_labels <= 0 ||
      o.limits.max_output_bytes <= 0 || drain_timeout < 0 || keepalive <= 0 ||
      !(upload_idle_timeout > 0)) {
    spdlog::error("negative or zero limits are not allowed (see --help)");
    return 2;
  }

  // SIGTERM and SIGINT go to this thread's sigwait, not to a handler.
  sigset_t signals;
  sigemptyset(&signals);
  sigaddset(&signals, SIGTERM);
  sigaddset(&signals, SIGINT);
  pthread_sigmask(SIG_BLOCK, &signals, nullptr);

  absl::StatusOr<std::unique_ptr<mmt::MeshServer>> server = mmt::MeshServer::Start(o);
  if (!server.ok()) {
    spdlog::error("{}", std::string(server.status().message()));
    return 1;
  }
  // The bound port, for whoever started the server with port 0: one stdout line, and the
  // port file, both written only once the server accepts calls on it.
  const int port = (*server)->port();
  const std::string host = o.listen.substr(0, o.listen.rfind(':'));
  std::printf("listening on %s:%d\n", host.c_str(), port);
  std::fflush(stdout);
  if (!port_file.empty()) {
    const absl::Status written = mmt::WriteFileAtomically(port_file, [&](const std::string& temp) {
      std::ofstream out(temp);
      out << port << "\n";
      out.close();
      return out ? absl::OkStatus()
                 : absl::UnavailableError(absl::StrFormat("cannot write --port-file %s", port_file));
    });
    if (!written.ok()) {
      spdlog::error("{}", std::string(written.message()));
      return 1;
    }
  }
  int signal = 0;
  sigwait(&signals, &signal);
  spdlog::info("{}: draining for up to {} s", signal == SIGTERM ? "SIGTERM" : "SIGINT", drain_timeout);
  (*server)->Stop(absl::Now() + absl::Seconds(drain_timeout));
  return 0;
}
