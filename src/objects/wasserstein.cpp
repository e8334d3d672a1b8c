#include "voom/objects/wasserstein.h"

#include <algorithm>
#include <cmath>

#include <Eigen/LU>

namespace voom {

double WassersteinSquared(const Ellipse& e1, const Ellipse& e2) {
  return WassersteinSquared<double>(e1.center, e1.Covariance(), e2.center, e2.Covariance());
}

double NormalisedWasserstein(const Ellipse& e1, const Ellipse& e2, double constant) {
  const double w2 = WassersteinSquared(e1, e2);
  if (!std::isfinite(w2)) return 0.0;
  return std::exp(-std::sqrt(std::max(0.0, w2)) / constant);
}

double ShapeSimilarity(const Ellipse& e1, const Ellipse& e2) {
  const Eigen::Matrix2d s1 = e1.Covariance(), s2 = e2.Covariance();
  const double d1 = s1.determinant(), d2 = s2.determinant();
  const double dm = (0.5 * (s1 + s2)).determinant();
  if (!(d1 > 0) || !(d2 > 0) || !(dm > 0)) return 0.0;
  return std::clamp(std::pow(d1 * d2, 0.25) / std::sqrt(dm), 0.0, 1.0);
}

}  // namespace voom
