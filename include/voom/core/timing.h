#pragma once
// Per-stage timing statistics (median and p90 in milliseconds), thread-safe.
#include <chrono>
#include <map>
#include <mutex>
#include <string>
#include <vector>

namespace voom {

class StageTimer {
 public:
  void Add(const std::string& stage, double milliseconds);
  struct Summary {
    size_t count = 0;
    double median_ms = 0, p90_ms = 0, mean_ms = 0, total_ms = 0;
  };
  std::map<std::string, Summary> Summaries() const;

 private:
  mutable std::mutex mutex_;
  std::map<std::string, std::vector<double>> samples_;
};

// Median / percentile of a sample (linear interpolation between order statistics).
double Percentile(std::vector<double> values, double fraction);

// Milliseconds since `start`.
inline double MillisecondsSince(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
}

}  // namespace voom
