// Prometheus metrics of the service, served over HTTP at /metrics.
#ifndef MMT_SERVER_SERVICE_METRICS_H_
#define MMT_SERVER_SERVICE_METRICS_H_

#include <cstdint>
#include <map>
#include <memory>
#include <mutex>
#include <string>

#include "absl/status/status.h"
#include "absl/status/statusor.h"

namespace prometheus {
class Counter;
class Exposer;
template <typename T>
class Family;
class Gauge;
class Histogram;
class Registry;
}  // namespace prometheus

namespace mmt {

// mmt_requests_total{code}, mmt_queued_jobs, mmt_active_jobs, mmt_voxels_total,
// mmt_elements_total (triangles and cells sent), mmt_bytes_received_total,
// mmt_bytes_sent_total, mmt_job_seconds (histogram). Rates (voxels or elements per second)
// are rate() of the counters. Safe from any thread.
class ServiceMetrics {
 public:
  // Serves on `address` (host:port; port 0 picks one).
  static absl::StatusOr<std::unique_ptr<ServiceMetrics>> Start(const std::string& address);
  ~ServiceMetrics();

  int port() const { return port_; }
  void RequestEnded(const absl::Status& status);
  void JobQueued();
  void JobStarted();
  void JobEnded(double seconds);
  void Voxels(int64_t n);
  void Elements(int64_t n);
  void BytesReceived(int64_t n);
  void BytesSent(int64_t n);

 private:
  ServiceMetrics() = default;

  std::shared_ptr<prometheus::Registry> registry_;
  std::unique_ptr<prometheus::Exposer> exposer_;
  int port_ = 0;
  std::mutex mu_;  // over by_code_
  prometheus::Family<prometheus::Counter>* requests_ = nullptr;
  std::map<std::string, prometheus::Counter*> by_code_;
  prometheus::Gauge *queued_ = nullptr, *active_ = nullptr;
  prometheus::Counter *voxels_ = nullptr, *elements_ = nullptr, *bytes_in_ = nullptr, *bytes_out_ = nullptr;
  prometheus::Histogram* job_seconds_ = nullptr;
};

}  // namespace mmt

#endif  // MMT_SERVER_SERVICE_METRICS_H_
