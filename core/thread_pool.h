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

// Threads kept for many short parallel loops, where starting threads each time would cost more
// than the loop: Run(n, body) runs body(worker, i) for i in [0, n) on all of them (the caller
// is worker 0), items handed out in increasing order, and returns when every item is done.
class WorkerTeam {
 public:
  explicit WorkerTeam(int threads);
  ~WorkerTeam();
  WorkerTeam(const WorkerTeam&) = delete;
  WorkerTeam& operator=(const WorkerTeam&) = delete;

  int size() const { return static_cast<int>(helpers_.size()) + 1; }
  void Run(int64_t n, const std::function<void(int worker, int64_t i)>& body);

 private:
  void Help(int worker);
  void Items(int worker);
  std::mutex mu_;
  std::condition_variable start_, done_;
  const std::function<void(int, int64_t)>* body_ = nullptr;
  int64_t n_ = 0;
  std::atomic<int64_t> next_{0};
  uint64_t generation_ = 0;
  int busy_ = 0;  // helpers still on the current loop
  bool stopping_ = false;
  std::vector<std::thread> helpers_;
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
