// A one-line progress bar on stderr, shown only on a terminal and only for work that lasts.
#ifndef MMT_CLIENT_PROGRESS_BAR_H_
#define MMT_CLIENT_PROGRESS_BAR_H_

#include <chrono>
#include <mutex>
#include <string>
#include <string_view>

namespace mmt {

class ProgressBar {
 public:
  // Draws only when `enabled` (stderr is a terminal), starting 0.5 s after construction.
  explicit ProgressBar(bool enabled);
  ~ProgressBar();

  // `fraction` in [0, 1] of `phase`; negative for work of unknown length. Thread-safe,
  // redraws at most 10 times per second.
  void Update(std::string_view phase, double fraction);
  // Erases the bar.
  void Clear();

  static bool StderrIsTerminal();

 private:
  bool enabled_;
  bool drawn_ = false;
  std::chrono::steady_clock::time_point start_, last_draw_;
  std::string phase_;
  std::mutex mu_;
};

}  // namespace mmt

#endif  // MMT_CLIENT_PROGRESS_BAR_H_
