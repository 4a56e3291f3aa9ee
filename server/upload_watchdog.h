// Ends uploads that send nothing for too long (--upload-idle-timeout).
//
// A call waiting for its client's next slab holds no worker (see MeshCall), but it holds its
// user's quota slot and the memory of its job's state; a client that stops sending would hold
// them until its deadline, or for ever. The watchdog asks every call with an upload in progress,
// several times per timeout, to end itself if it has been waiting longer than the timeout.
#ifndef MMT_SERVER_UPLOAD_WATCHDOG_H_
#define MMT_SERVER_UPLOAD_WATCHDOG_H_

#include <condition_variable>
#include <mutex>
#include <set>
#include <thread>

#include "absl/time/clock.h"
#include "absl/time/time.h"

namespace mmt {

class UploadWatchdog {
 public:
  class Watched {
   public:
    // Ends the call if it has been waiting for its client since before now - timeout. Called
    // under the watchdog's lock: it may take its own locks, never the watchdog's.
    virtual void ExpireIfIdle(absl::Time now, absl::Duration timeout) = 0;

   protected:
    ~Watched() = default;
  };

  // `timeout` > 0. Checks every timeout / 5 (10 ms to 1 s).
  explicit UploadWatchdog(absl::Duration timeout);
  ~UploadWatchdog();  // stops checking; calls still registered are left alone
  UploadWatchdog(const UploadWatchdog&) = delete;
  UploadWatchdog& operator=(const UploadWatchdog&) = delete;

  absl::Duration timeout() const { return timeout_; }
  // A call registers once its upload begins and unregisters before it is destroyed; after
  // Remove returns, ExpireIfIdle is not running on it and will not be called again.
  void Add(Watched* call);
  void Remove(Watched* call);

 private:
  void Run();

  const absl::Duration timeout_;
  std::mutex mu_;
  std::condition_variable cv_;
  std::set<Watched*> calls_;  // under mu_
  bool stopping_ = false;     // under mu_
  std::thread thread_;
};

}  // namespace mmt

#endif  // MMT_SERVER_UPLOAD_WATCHDOG_H_
