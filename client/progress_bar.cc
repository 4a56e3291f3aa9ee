#include "client/progress_bar.h"

#include <unistd.h>

#include <algorithm>
#include <cstdio>

namespace mmt {

ProgressBar::ProgressBar(bool enabled)
    : enabled_(enabled), start_(std::chrono::steady_clock::now()) {
  if (enabled_) thread_ = std::thread([this] { Run(); });
}

ProgressBar::~ProgressBar() {
  Clear();
  if (thread_.joinable()) thread_.join();
}

bool ProgressBar::StderrIsTerminal() { return isatty(STDERR_FILENO) == 1; }

void ProgressBar::Update(std::string_view phase, double fraction) {
  if (!enabled_) return;
  std::lock_guard<std::mutex> lock(mu_);
  phase_ = std::string(phase);
  fraction_ = fraction;
}

void ProgressBar::Run() {
  std::unique_lock<std::mutex> lock(mu_);
  if (cv_.wait_until(lock, start_ + std::chrono::milliseconds(500), [this] { return stopped_; })) {
    return;
  }
  while (!cv_.wait_for(lock, std::chrono::milliseconds(100), [this] { return stopped_; })) {
    if (!phase_.empty()) Draw();
  }
}

void ProgressBar::Draw() {
  constexpr int kWidth = 30;
  char bar[kWidth + 1];
  const auto now = std::chrono::steady_clock::now();
  if (fraction_ < 0) {
    // Unknown length: a moving block.
    const int pos = static_cast<int>((now - start_) / std::chrono::milliseconds(100)) % kWidth;
    for (int i = 0; i < kWidth; ++i) bar[i] = (i >= pos && i < pos + 4) ? '#' : ' ';
    bar[kWidth] = 0;
    std::fprintf(stderr, "\r\033[K%-10s [%s]", phase_.c_str(), bar);
  } else {
    const double f = std::clamp(fraction_, 0.0, 1.0);
    const int filled = static_cast<int>(f * kWidth);
    for (int i = 0; i < kWidth; ++i) bar[i] = i < filled ? '#' : '.';
    bar[kWidth] = 0;
    std::fprintf(stderr, "\r\033[K%-10s [%s] %3d%%", phase_.c_str(), bar, static_cast<int>(f * 100));
  }
  std::fflush(stderr);
  drawn_ = true;
}

void ProgressBar::Clear() {
  {
    std::lock_guard<std::mutex> lock(mu_);
    stopped_ = true;
    if (drawn_) {
      std::fprintf(stderr, "\r\033[K");
      std::fflush(stderr);
      drawn_ = false;
    }
  }
  cv_.notify_all();
}

}  // namespace mmt
