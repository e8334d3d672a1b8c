#pragma once
// Ellipse distances on the Gaussian reading of an ellipse, N(mu, Sigma),
// Sigma = R diag(a^2, b^2) R^T. Templated on the scalar so Ceres Jets differentiate
// through them.
//
// Squared 2-Wasserstein distance (general Bures form):
//   W2^2 = |mu1 - mu2|^2 + tr(S1 + S2 - 2 (S1^1/2 S2 S1^1/2)^1/2).
// For a 2x2 SPD matrix M, sqrt(M) = (M + sqrt(det M) I) / sqrt(tr M + 2 sqrt(det M)),
// hence tr sqrt(M) = sqrt(tr M + 2 sqrt(det M)). With M = S1^1/2 S2 S1^1/2:
//   tr M = tr(S1 S2) (cyclic), det M = det S1 det S2, so
//   W2^2 = |mu1 - mu2|^2 + tr S1 + tr S2 - 2 sqrt(tr(S1 S2) + 2 sqrt(det S1 det S2)).
// (No explicit square root matrix is needed; SqrtSpd2 is kept for tests and users.)
// When S1 and S2 commute this equals the Frobenius form |S1^1/2 - S2^1/2|_F^2.
//
// Normalised Wasserstein distance: NWD = exp(-sqrt(W2^2) / C), in (0, 1].
#include <cmath>

#include <Eigen/Core>

#include "voom/objects/ellipse.h"

namespace voom {

template <typename T>
using Vector2T = Eigen::Matrix<T, 2, 1>;
template <typename T>
using Matrix2T = Eigen::Matrix<T, 2, 2>;
template <typename T>
using Matrix3T = Eigen::Matrix<T, 3, 3>;

// Principal square root of a 2x2 symmetric positive semi-definite matrix (closed form).
template <typename T>
Matrix2T<T> SqrtSpd2(const Matrix2T<T>& m) {
  using std::sqrt;
  const T det = m(0, 0) * m(1, 1) - m(0, 1) * m(1, 0);
  const T s = sqrt(det > T(0) ? det : T(0));
  const T t = sqrt(m(0, 0) + m(1, 1) + T(2) * s);
  return (m + s * Matrix2T<T>::Identity()) / t;
}

// Bures part tr(S1 + S2 - 2 (S1^1/2 S2 S1^1/2)^1/2) >= 0 (clamped against round-off).
template <typename T>
T BuresSquared(const Matrix2T<T>& s1, const Matrix2T<T>& s2) {
  using std::sqrt;
  const T det1 = s1(0, 0) * s1(1, 1) - s1(0, 1) * s1(1, 0);
  const T det2 = s2(0, 0) * s2(1, 1) - s2(0, 1) * s2(1, 0);
  const T det_product = det1 * det2;
  const T trace_product = (s1 * s2).trace();
  const T inner = trace_product + T(2) * sqrt(det_product > T(0) ? det_product : T(0));
  const T value = s1.trace() + s2.trace() - T(2) * sqrt(inner > T(0) ? inner : T(0));
  return value > T(0) ? value : T(0);
}

template <typename T>
T WassersteinSquared(const Vector2T<T>& mu1, const Matrix2T<T>& s1, const Vector2T<T>& mu2,
                     const Matrix2T<T>& s2) {
  return (mu1 - mu2).squaredNorm() + BuresSquared(s1, s2);
}

// Gaussian of a dual conic (any scale): mu = C*[0:2, 2] / C*_22,
// Sigma = mu mu^T - C*[0:2, 0:2] / C*_22 (see ellipse.h). Differentiable; the caller
// checks C*_22 != 0 and Sigma positive definite where that matters.
template <typename T>
void DualConicToGaussian(const Matrix3T<T>& dual_conic, Vector2T<T>* mean, Matrix2T<T>* covariance) {
  const T inv = T(1) / dual_conic(2, 2);
  const Vector2T<T> mu(T(0.5) * (dual_conic(0, 2) + dual_conic(2, 0)) * inv,
                       T(0.5) * (dual_conic(1, 2) + dual_conic(2, 1)) * inv);
  Matrix2T<T> sigma = mu * mu.transpose() - dual_conic.template topLeftCorner<2, 2>() * inv;
  const T off = T(0.5) * (sigma(0, 1) + sigma(1, 0));
  sigma(0, 1) = off;
  sigma(1, 0) = off;
  *mean = mu;
  *covariance = sigma;
}

// A residual vector r (6) with |r|^2 = W2^2 exactly, smooth where W2 is (for least
// squares; sqrt(W2^2) is not differentiable at 0). r = [mu1 - mu2; vec(A - B U)] with
// A = S1^1/2, B = S2^1/2 and U the rotation maximising tr(U^T B A): since
// |A - B U|_F^2 = tr S1 + tr S2 - 2 tr(U^T B A) and, det(B A) > 0, the maximum over
// rotations is the nuclear norm |B A|_* = tr (A S2 A)^1/2, the Bures term. In 2D,
// U = R(phi), (cos phi, sin phi) ~ (N00 + N11, N10 - N01), N = B A (tr N > 0 for SPD).
template <typename T>
void WassersteinResidual(const Vector2T<T>& mu1, const Matrix2T<T>& s1, const Vector2T<T>& mu2,
                         const Matrix2T<T>& s2, T* residual) {
  using std::sqrt;
  const Matrix2T<T> a = SqrtSpd2<T>(s1);
  const Matrix2T<T> b = SqrtSpd2<T>(s2);
  const Matrix2T<T> n = b * a;
  const T c = n(0, 0) + n(1, 1), s = n(1, 0) - n(0, 1);
  const T norm = sqrt(c * c + s * s);
  Matrix2T<T> u;
  u << c / norm, -s / norm, s / norm, c / norm;
  const Matrix2T<T> d = a - b * u;
  residual[0] = mu1(0) - mu2(0);
  residual[1] = mu1(1) - mu2(1);
  residual[2] = d(0, 0);
  residual[3] = d(0, 1);
  residual[4] = d(1, 0);
  residual[5] = d(1, 1);
}

double WassersteinSquared(const Ellipse& e1, const Ellipse& e2);
// exp(-sqrt(W2^2) / constant), constant in pixels (DESIGN: C = 10).
double NormalisedWasserstein(const Ellipse& e1, const Ellipse& e2, double constant = 10.0);
// Bhattacharyya coefficient of the two centred Gaussians (shape only: size, aspect,
// orientation): (det S1 det S2)^(1/4) / det((S1 + S2) / 2)^(1/2), in (0, 1], 1 iff equal.
double ShapeSimilarity(const Ellipse& e1, const Ellipse& e2);

}  // namespace voom
