// Gives the memory that finished calls freed back to the system once the server is idle.
// glibc keeps freed pages in its arenas, so without this an idle server would keep the
// footprint of its busiest moment. Connections close and cancelled jobs end after their calls,
// so the release runs a few times, a second apart, after the last activity.
#ifndef MMT_SERVER_IDLE_MEMORY_RELEASE_H_
#define MMT_SERVER_IDLE_MEMORY_RELEASE_H_

#include <condition_variable>
#include <cstdint>
#include <functional>
#include <mutex>
#include <thread>

namespace mmt {

class IdleMemoryRelease {
 public:
  // `idle`: no call and no job in flight. `activity`: grows with every call started.
  IdleMemoryRelease(std::function<bool()> idle, std::function<uint64_t()> activity);
  ~IdleMemoryRelease();  // stops and joins
  IdleMemoryRelease(const IdleMemoryRelease&) = delete;
  IdleMemoryRelease& operator=(const IdleMemoryRelease&) = delete;

 private:
  void Run();

  const std::function<bool()> idle_;
  const std::function<uint64_t()> activity_;
  std::mutex mu_;
  std::condition_variable cv_;
  bool stopping_ = false;
  std::thread thread_;
};

}  // namespace mmt

#endif  // MMT_SERVER_IDLE_MEMORY_RELEASE_H_
