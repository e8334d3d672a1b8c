#include "voom/core/progress.h"

#include <unistd.h>

#include <cstdio>

namespace voom {

Progress::Progress(std::string label, size_t total)
    : label_(std::move(label)), total_(total), tty_(::isatty(STDERR_FILENO) != 0),
      start_(std::chrono::steady_clock::now()) {}

Progress::~Progress() { Finish(); }

void Progress::Update(size_t done) {
  if (finished_ || total_ == 0) return;
  const int percent = int(100 * std::min(done, total_) / total_);
  // Plain output: one line every 10%; terminal: redraw on every percent.
  const int step = tty_ ? 1 : 10;
  if (percent / step == last_percent_ / step && done < total_) return;
  last_percent_ = percent;
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
  if (tty_) {
    const int width = 30;
    const int filled = percent * width / 100;
    std::fprintf(stderr, "\r%s [%.*s%*s] %3d%% %zu/%zu %.1fs", label_.c_str(), filled,
                 "##############################", width - filled, "", percent, done, total_, seconds);
  } else {
    std::fprintf(stderr, "%s: %zu/%zu (%d%%) %.1fs\n", label_.c_str(), done, total_, percent, seconds);
  }
  std::fflush(stderr);
}

void Progress::Finish() {
  if (finished_) return;
  finished_ = true;
  if (tty_ && last_percent_ >= 0) std::fprintf(stderr, "\n");
}

}  // namespace voom
