#pragma once
// Progress reporting for long work: a redrawn bar on a terminal, plain lines otherwise
// (logs, CI). Writes to stderr so stdout stays machine-readable.
#include <chrono>
#include <string>

namespace voom {

class Progress {
 public:
  Progress(std::string label, size_t total);
  ~Progress();
  void Update(size_t done);
  void Finish();

 private:
  std::string label_;
  size_t total_;
  bool tty_;
  bool finished_ = false;
  int last_percent_ = -1;
  std::chrono::steady_clock::time_point start_;
};

}  // namespace voom
