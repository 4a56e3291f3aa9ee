// A one-line progress bar on stderr, shown only on a terminal and only for work that lasts.
#ifndef MMT_CLIENT_PROGRESS_BAR_H_
#define MMT_CLIENT_PROGRESS_BAR_H_

#include <chrono>
#include <condition_variable>
#include <mutex>
#include <string>
#include <string_view>
#include <thread>

namespace mmt {

class ProgressBar {
 public:
  // Draws only when `enabled` (stderr is a terminal), starting 0.5 s after construction, and
  // redraws 10 times per second from its own thread, so phases of unknown length animate.
  explicit ProgressBar(bool enabled);
  ~ProgressBar();  // erases the bar

  // The current phase and its fraction in [0, 1]; negative for work of unknown length.
  // Thread-safe and cheap: it only records; the bar's thread draws.
  void Update(std::string_view phase, double fraction);
  // Erases the bar and stops drawing.
  void Clear();

  static bool StderrIsTerminal();

 private:
  void Run();
  void Draw();  // with mu_ held

  const bool enabled_;
  const std::chrono::steady_clock::time_point start_;
  std::mutex mu_;
  std::condition_variable cv_;
  std::string phase_;
  double fraction_ = -1;
  bool drawn_ = false;
  bool stopped_ = false;
  std::thread thread_;
};

}  // namespace mmt

#endif  // MMT_CLIENT_PROGRESS_BAR_H_
