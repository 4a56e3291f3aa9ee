// A fixed set of worker threads running submitted tasks in submission order.
#ifndef MMT_CORE_THREAD_POOL_H_
#define MMT_CORE_THREAD_POOL_H_

#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <functional>
#include <mutex>
#include <thread>
#include <vector>

#include "absl/status/status.h"

namespace mmt {

class ThreadPool {
 public:
  explicit ThreadPool(int threads);
  ~ThreadPool();  // Runs the tasks already queued, then joins.
  ThreadPool(const ThreadPool&) = delete;
  ThreadPool& operator=(const ThreadPool&) = delete;

  void Submit(std::function<void()> task);
  int size() const { return static_cast<int>(workers_.size()); }

 private:
  void Work();
  std::mutex mu_;
  std::condition_variable cv_;
  std::deque<std::function<void()>> tasks_;
  bool stopping_ = false;
  std::vector<std::thread> workers_;
};

// Number of threads to use for a `requested` count (0 = all hardware threads), at least 1.
int ResolveThreadCount(int requested);

// Runs body(worker, i) for i in [0, n) on `threads` threads (worker in [0, threads); the caller
// is worker 0), items handed out in increasing order. Stops handing out items after the first
// error, which it returns. Each item must write only its own results, so the outcome does not
// depend on scheduling.
absl::Status ParallelFor(int threads, int64_t n,
                         const std::function<absl::Status(int worker, int64_t i)>& body);

}  // namespace mmt

#endif  // MMT_CORE_THREAD_POOL_H_
