#include "server/job_scheduler.h"

#include <algorithm>
#include <chrono>

#include "absl/strings/str_format.h"

namespace mmt {

JobScheduler::JobScheduler(int workers, int max_queue)
    : workers_(std::max(1, workers)), max_queue_(std::max(0, max_queue)) {
  for (int w = 0; w < workers_; ++w) threads_.emplace_back([this] { Work(); });
}

JobScheduler::~JobScheduler() {
  {
    std::lock_guard<std::mutex> lock(mu_);
    stopping_ = true;
  }
  cv_.notify_all();
  for (std::thread& t : threads_) t.join();
}

absl::Status JobScheduler::Submit(std::function<void()> job) {
  {
    std::lock_guard<std::mutex> lock(mu_);
    // Queued jobs wait only while every worker is busy, so running + queued counts both.
    if (running_ + static_cast<int>(queue_.size()) >= workers_ + max_queue_) {
      return absl::ResourceExhaustedError(absl::StrFormat(
          "server busy: %d jobs running on %d workers and %d waiting (--max-queue %d); retry later",
          running_, workers_, queue_.size(), max_queue_));
    }
    queue_.push_back(std::move(job));
  }
  cv_.notify_one();
  return absl::OkStatus();
}

void JobScheduler::Resume(std::function<void()> job) {
  {
    std::lock_guard<std::mutex> lock(mu_);
    queue_.push_front(std::move(job));
  }
  cv_.notify_one();
}

JobScheduler::Load JobScheduler::load() const {
  std::lock_guard<std::mutex> lock(mu_);
  return Load{running_, static_cast<int>(queue_.size()), workers_, max_queue_};
}

absl::Duration JobScheduler::RetryHint() const {
  std::lock_guard<std::mutex> lock(mu_);
  const double mean = finished_ > 0 ? busy_seconds_ / static_cast<double>(finished_) : 1.0;
  const double ahead = 1.0 + static_cast<double>(queue_.size()) / workers_;
  return absl::Milliseconds(std::clamp(mean * ahead * 1000.0, 100.0, 60000.0));
}

void JobScheduler::Work() {
  for (;;) {
    std::function<void()> job;
    {
      std::unique_lock<std::mutex> lock(mu_);
      cv_.wait(lock, [&] { return stopping_ || !queue_.empty(); });
      if (queue_.empty()) return;  // stopping, nothing left
      job = std::move(queue_.front());
      queue_.pop_front();
      ++running_;
    }
    const auto start = std::chrono::steady_clock::now();
    job();
    const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    {
      std::lock_guard<std::mutex> lock(mu_);
      --running_;
      ++finished_;
      busy_seconds_ += seconds;
    }
  }
}

}  // namespace mmt
