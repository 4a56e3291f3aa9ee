#include "server/service_metrics.h"

#include <prometheus/counter.h>
#include <prometheus/exposer.h>
#include <prometheus/gauge.h>
#include <prometheus/histogram.h>
#include <prometheus/registry.h>

#include <exception>

#include "absl/strings/str_format.h"

namespace mmt {

absl::StatusOr<std::unique_ptr<ServiceMetrics>> ServiceMetrics::Start(const std::string& address) {
  std::unique_ptr<ServiceMetrics> m(new ServiceMetrics());
  m->registry_ = std::make_shared<prometheus::Registry>();
  prometheus::Registry& r = *m->registry_;
  m->requests_ = &prometheus::BuildCounter().Name("mmt_requests_total")
                      .Help("Mesh calls ended, by gRPC status code").Register(r);
  m->queued_ = &prometheus::BuildGauge().Name("mmt_queued_jobs").Help("Jobs waiting for a worker")
                    .Register(r).Add({});
  m->active_ = &prometheus::BuildGauge().Name("mmt_active_jobs").Help("Jobs meshing now")
                    .Register(r).Add({});
  m->voxels_ = &prometheus::BuildCounter().Name("mmt_voxels_total").Help("Voxels received")
                    .Register(r).Add({});
  m->elements_ = &prometheus::BuildCounter().Name("mmt_elements_total")
                      .Help("Triangles and cells sent").Register(r).Add({});
  m->bytes_in_ = &prometheus::BuildCounter().Name("mmt_bytes_received_total")
                      .Help("Request bytes received").Register(r).Add({});
  m->bytes_out_ = &prometheus::BuildCounter().Name("mmt_bytes_sent_total")
                       .Help("Response bytes sent").Register(r).Add({});
  m->job_seconds_ = &prometheus::BuildHistogram().Name("mmt_job_seconds")
                         .Help("Wall time of jobs, upload included").Register(r)
                         .Add({}, prometheus::Histogram::BucketBoundaries{0.1, 0.3, 1, 3, 10, 30, 100, 300});
  try {
    m->exposer_ = std::make_unique<prometheus::Exposer>(address);
  } catch (const std::exception& e) {
    return absl::UnavailableError(absl::StrFormat("cannot serve metrics on %s: %s", address, e.what()));
  }
  m->exposer_->RegisterCollectable(m->registry_);
  const std::vector<int> ports = m->exposer_->GetListeningPorts();
  m->port_ = ports.empty() ? 0 : ports[0];
  return m;
}

ServiceMetrics::~ServiceMetrics() = default;

void ServiceMetrics::RequestEnded(const absl::Status& status) {
  const std::string code = absl::StatusCodeToString(status.code());
  std::lock_guard<std::mutex> lock(mu_);
  auto it = by_code_.find(code);
  if (it == by_code_.end()) it = by_code_.emplace(code, &requests_->Add({{"code", code}})).first;
  it->second->Increment();
}

void ServiceMetrics::JobQueued() { queued_->Increment(); }
void ServiceMetrics::JobStarted() {
  queued_->Decrement();
  active_->Increment();
}
void ServiceMetrics::JobEnded(double seconds) {
  active_->Decrement();
  job_seconds_->Observe(seconds);
}
void ServiceMetrics::Voxels(int64_t n) { voxels_->Increment(static_cast<double>(n)); }
void ServiceMetrics::Elements(int64_t n) { elements_->Increment(static_cast<double>(n)); }
void ServiceMetrics::BytesReceived(int64_t n) { bytes_in_->Increment(static_cast<double>(n)); }
void ServiceMetrics::BytesSent(int64_t n) { bytes_out_->Increment(static_cast<double>(n)); }

}  // namespace mmt
