// A bounded worker pool with a bounded queue: jobs beyond both are refused at once. A job may
// run in parts (see Resume): between them it holds no worker and no place in the queue.
#ifndef MMT_SERVER_JOB_SCHEDULER_H_
#define MMT_SERVER_JOB_SCHEDULER_H_

#include <condition_variable>
#include <cstdint>
#include <deque>
#include <functional>
#include <mutex>
#include <thread>
#include <vector>

#include "absl/status/status.h"
#include "absl/time/time.h"

namespace mmt {

class JobScheduler {
 public:
  // `workers` >= 1 threads; at most `max_queue` >= 0 jobs wait for one.
  JobScheduler(int workers, int max_queue);
  // Runs what is queued, then joins the workers.
  ~JobScheduler();
  JobScheduler(const JobScheduler&) = delete;
  JobScheduler& operator=(const JobScheduler&) = delete;

  // Runs `job` on a free worker, or queues it; ResourceExhausted naming the limits when every
  // worker is busy and the queue is full.
  absl::Status Submit(std::function<void()> job);
  // Runs the next part of a job already admitted (one that gave its worker back while it
  // waited for input): queued first, never refused, whatever the queue holds.
  void Resume(std::function<void()> job);

  struct Load {
    int running = 0, queued = 0, workers = 0, max_queue = 0;
  };
  Load load() const;
  // When a refused job might find room: the mean job time so far (1 s before any has run),
  // times the jobs ahead of it per worker.
  absl::Duration RetryHint() const;

 private:
  void Work();

  const int workers_, max_queue_;
  mutable std::mutex mu_;
  std::condition_variable cv_;
  std::deque<std::function<void()>> queue_;
  int running_ = 0;
  bool stopping_ = false;
  int64_t finished_ = 0;
  double busy_seconds_ = 0;  // over finished jobs
  std::vector<std::thread> threads_;
};

}  // namespace mmt

#endif  // MMT_SERVER_JOB_SCHEDULER_H_
