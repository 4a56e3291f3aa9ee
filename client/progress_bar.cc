#include "client/progress_bar.h"

#include <unistd.h>

#include <algorithm>
#include <cstdio>

namespace mmt {

ProgressBar::ProgressBar(bool enabled)
    : enabled_(enabled), start_(std::chrono::steady_clock::now()), last_draw_(start_) {}

ProgressBar::~ProgressBar() { Clear(); }

bool ProgressBar::StderrIsTerminal() { return isatty(STDERR_FILENO) == 1; }

void ProgressBar::Update(std::string_view phase, double fraction) {
  if (!enabled_) return;
  std::lock_guard<std::mutex> lock(mu_);
  const auto now = std::chrono::steady_clock::now();
  if (now - start_ < std::chrono::milliseconds(500)) return;
  if (drawn_ && phase == phase_ && now - last_draw_ < std::chrono::milliseconds(100)) return;
  last_draw_ = now;
  phase_ = std::string(phase);
  constexpr int kWidth = 30;
  char bar[kWidth + 1];
  if (fraction < 0) {
    // Unknown length: a moving block.
    const int pos = static_cast<int>((now - start_) / std::chrono::milliseconds(100)) % kWidth;
    for (int i = 0; i < kWidth; ++i) bar[i] = (i >= pos && i < pos + 4) ? '#' : ' ';
    bar[kWidth] = 0;
    std::fprintf(stderr, "\r\033[K%-10s [%s]", phase_.c_str(), bar);
  } else {
    fraction = std::clamp(fraction, 0.0, 1.0);
    const int filled = static_cast<int>(fraction * kWidth);
    for (int i = 0; i < kWidth; ++i) bar[i] = i < filled ? '#' : '.';
    bar[kWidth] = 0;
    std::fprintf(stderr, "\r\033[K%-10s [%s] %3d%%", phase_.c_str(), bar,
                 static_cast<int>(fraction * 100));
  }
  std::fflush(stderr);
  drawn_ = true;
}

void ProgressBar::Clear() {
  std::lock_guard<std::mutex> lock(mu_);
  if (drawn_) {
    std::fprintf(stderr, "\r\033[K");
    std::fflush(stderr);
    drawn_ = false;
  }
}

}  // namespace mmt
