// Cancellation, deadline and progress for long-running core work.
#ifndef MMT_CORE_EXECUTION_CONTEXT_H_
#define MMT_CORE_EXECUTION_CONTEXT_H_

#include <atomic>
#include <functional>
#include <mutex>
#include <string_view>

#include "absl/status/status.h"
#include "absl/time/clock.h"
#include "absl/time/time.h"

namespace mmt {

// Shared by the caller and the core. The core polls CheckContinue() between units of work
// (slabs, smoothing iterations, collapse batches); any thread may call Cancel().
class ExecutionContext {
 public:
  using ProgressCallback = std::function<void(std::string_view phase, double fraction)>;
  // Polled in addition to Cancel(); e.g. a gRPC server context's IsCancelled().
  using CancelPredicate = std::function<bool()>;

  void Cancel() { cancelled_.store(true, std::memory_order_relaxed); }
  void set_deadline(absl::Time deadline) { deadline_ = deadline; }
  void set_cancel_predicate(CancelPredicate p) { cancel_predicate_ = std::move(p); }
  void set_progress_callback(ProgressCallback cb) { progress_ = std::move(cb); }

  // Cancelled or DeadlineExceeded once the work must stop; OK otherwise.
  absl::Status CheckContinue() const {
    if (cancelled_.load(std::memory_order_relaxed) || (cancel_predicate_ && cancel_predicate_())) {
      return absl::CancelledError("cancelled");
    }
    if (deadline_ != absl::InfiniteFuture() && absl::Now() > deadline_) {
      return absl::DeadlineExceededError("deadline exceeded");
    }
    return absl::OkStatus();
  }

  // `fraction` in [0, 1] of `phase` ("extract", "smooth", ...). Called from one thread at a time.
  void ReportProgress(std::string_view phase, double fraction) const {
    if (progress_) progress_(phase, fraction);
  }

 private:
  std::atomic<bool> cancelled_{false};
  absl::Time deadline_ = absl::InfiniteFuture();
  CancelPredicate cancel_predicate_;
  ProgressCallback progress_;
};

}  // namespace mmt

#endif  // MMT_CORE_EXECUTION_CONTEXT_H_
