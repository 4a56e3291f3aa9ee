#include "server/idle_memory_release.h"

#include <malloc.h>

#include <chrono>
#include <utility>

namespace mmt {

namespace {
constexpr auto kPeriod = std::chrono::seconds(1);
constexpr int kReleasesAfterActivity = 3;
}  // namespace

IdleMemoryRelease::IdleMemoryRelease(std::function<bool()> idle, std::function<uint64_t()> activity)
    : idle_(std::move(idle)), activity_(std::move(activity)), thread_([this] { Run(); }) {}

IdleMemoryRelease::~IdleMemoryRelease() {
  {
    std::lock_guard<std::mutex> lock(mu_);
    stopping_ = true;
  }
  cv_.notify_all();
  thread_.join();
}

void IdleMemoryRelease::Run() {
  uint64_t seen = activity_();
  int releases_left = 0;
  std::unique_lock<std::mutex> lock(mu_);
  while (!cv_.wait_for(lock, kPeriod, [this] { return stopping_; })) {
    const uint64_t now = activity_();
    if (now != seen) {
      seen = now;
      releases_left = kReleasesAfterActivity;
    }
    if (releases_left > 0 && idle_()) {
      malloc_trim(0);
      --releases_left;
    }
  }
}

}  // namespace mmt
