#include "server/upload_watchdog.h"

#include <algorithm>

namespace mmt {

UploadWatchdog::UploadWatchdog(absl::Duration timeout) : timeout_(timeout) {
  thread_ = std::thread([this] { Run(); });
}

UploadWatchdog::~UploadWatchdog() {
  {
    std::lock_guard<std::mutex> lock(mu_);
    stopping_ = true;
  }
  cv_.notify_all();
  thread_.join();
}

void UploadWatchdog::Add(Watched* call) {
  std::lock_guard<std::mutex> lock(mu_);
  calls_.insert(call);
}

void UploadWatchdog::Remove(Watched* call) {
  std::lock_guard<std::mutex> lock(mu_);
  calls_.erase(call);
}

void UploadWatchdog::Run() {
  const absl::Duration period = std::clamp(timeout_ / 5, absl::Milliseconds(10), absl::Seconds(1));
  std::unique_lock<std::mutex> lock(mu_);
  while (!stopping_) {
    cv_.wait_for(lock, absl::ToChronoMilliseconds(period), [&] { return stopping_; });
    if (stopping_) break;
    const absl::Time now = absl::Now();
    for (Watched* call : calls_) call->ExpireIfIdle(now, timeout_);
  }
}

}  // namespace mmt
