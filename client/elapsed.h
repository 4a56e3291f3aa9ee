// The commands' stage timings (progress lines, reports): seconds on the steady clock.
#ifndef MMT_CLIENT_ELAPSED_H_
#define MMT_CLIENT_ELAPSED_H_

#include <chrono>

namespace mmt {

using StageClock = std::chrono::steady_clock;

// Seconds from `a` to `b`.
inline double Seconds(StageClock::time_point a, StageClock::time_point b) {
  return std::chrono::duration<double>(b - a).count();
}

}  // namespace mmt

#endif  // MMT_CLIENT_ELAPSED_H_
