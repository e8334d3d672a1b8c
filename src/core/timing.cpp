#include "voom/core/timing.h"

#include <algorithm>
#include <cmath>
#include <numeric>

namespace voom {

void StageTimer::Add(const std::string& stage, double milliseconds) {
  std::lock_guard<std::mutex> lock(mutex_);
  samples_[stage].push_back(milliseconds);
}

std::map<std::string, StageTimer::Summary> StageTimer::Summaries() const {
  std::lock_guard<std::mutex> lock(mutex_);
  std::map<std::string, Summary> out;
  for (const auto& [stage, values] : samples_) {
    Summary s;
    s.count = values.size();
    s.total_ms = std::accumulate(values.begin(), values.end(), 0.0);
    s.mean_ms = values.empty() ? 0.0 : s.total_ms / values.size();
    s.median_ms = Percentile(values, 0.5);
    s.p90_ms = Percentile(values, 0.9);
    out[stage] = s;
  }
  return out;
}

double Percentile(std::vector<double> values, double fraction) {
  if (values.empty()) return 0.0;
  // Clamp: a fraction outside [0, 1] (or NaN) would index outside the sample.
  if (!(fraction > 0.0)) fraction = 0.0;
  if (fraction > 1.0) fraction = 1.0;
  std::sort(values.begin(), values.end());
  const double pos = fraction * (values.size() - 1);
  const size_t lo = size_t(std::floor(pos));
  const size_t hi = std::min(values.size() - 1, lo + 1);
  return values[lo] + (pos - lo) * (values[hi] - values[lo]);
}

}  // namespace voom
