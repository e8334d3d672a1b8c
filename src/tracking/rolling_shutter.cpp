#include "voom/tracking/rolling_shutter.h"

#include <cmath>

#include <Eigen/Cholesky>

namespace voom {

Eigen::Vector2d RollingShutter::ToMiddleRow(const PinholeCamera& pinhole, double row, const Eigen::Vector2d& ideal,
                                            double depth) const {
  if (!(readout != 0) || !(height > 0)) return ideal;
  const double tau = RowTime(row);
  // With depth the keypoint's point at its row's time is known, and the camera's translation over
  // tau is taken out of it; without depth (or translation) only the ray's direction is.
  const Eigen::Vector3d ray = depth > 0 && !velocity.isZero(0)
                                  ? Eigen::Vector3d(pinhole.Unproject(ideal, depth) - tau * velocity)
                                  : Eigen::Vector3d(pinhole.Unproject(ideal, 1.0));
  const Eigen::Vector3d x = RotationOver(-tau, omega) * ray;
  if (!(x.z() > 1e-9)) return ideal;
  return pinhole.ProjectUndistorted(x);
}

Eigen::Quaterniond RollingShutter::RotationOver(double tau, const Eigen::Vector3d& omega) {
  return Rigid3::Exp((Vector6d() << tau * omega, Eigen::Vector3d::Zero()).finished()).rotation();
}

RateEstimate EstimateRotationRate(const PinholeCamera& pinhole, double readout, double height,
                                  const std::vector<ShutterMatch>& matches, const Eigen::Vector3d& prior,
                                  double prior_sigma, const Eigen::Vector3d& velocity) {
  RateEstimate estimate;
  estimate.omega = prior;
  if (!(readout > 0) || !(height > 0) || !(prior_sigma > 0) || matches.size() < 10) return estimate;
  constexpr double kHuberChi2 = 5.991;
  const double delta = std::sqrt(kHuberChi2);
  const double prior_weight = 1.0 / (prior_sigma * prior_sigma);
  const RollingShutter timing{Eigen::Vector3d::Zero(), readout, height};
  Eigen::Vector3d omega = prior;
  int used = 0;
  for (int iteration = 0; iteration < 5; ++iteration) {
    Eigen::Matrix3d normal = prior_weight * Eigen::Matrix3d::Identity();
    Eigen::Vector3d rhs = prior_weight * (prior - omega);
    used = 0;
    for (const ShutterMatch& m : matches) {
      const double tau = timing.RowTime(m.row);
      const Eigen::Vector3d rotated = RollingShutter::RotationOver(tau, omega) * m.point_cam;
      const Eigen::Vector3d y = rotated + tau * velocity;
      if (!(y.z() > 1e-6)) continue;
      // Projected here rather than by PinholeCamera: the Jacobian needs the same 1 / z.
      const double inv_z = 1.0 / y.z();
      const Eigen::Vector2d predicted(pinhole.fx * y.x() * inv_z + pinhole.cx, pinhole.fy * y.y() * inv_z + pinhole.cy);
      const Eigen::Vector2d r = m.detected - predicted;
      Eigen::Matrix<double, 2, 3> d_pixel_d_y;
      d_pixel_d_y << pinhole.fx * inv_z, 0, -pinhole.fx * y.x() * inv_z * inv_z,  //
          0, pinhole.fy * inv_z, -pinhole.fy * y.y() * inv_z * inv_z;
      // A left increment d of the rotation moves y by d x rotated = -[rotated]_x d; d = tau * d_omega.
      Eigen::Matrix3d minus_y_cross;
      minus_y_cross << 0, rotated.z(), -rotated.y(),  //
          -rotated.z(), 0, rotated.x(),               //
          rotated.y(), -rotated.x(), 0;
      const Eigen::Matrix<double, 2, 3> jacobian = tau * d_pixel_d_y * minus_y_cross;
      const double chi2 = m.inv_sigma2 * r.squaredNorm();
      const double e = std::sqrt(chi2);
      const double huber = e <= delta ? 1.0 : delta / e;
      if (e <= delta) ++used;
      const double w = m.inv_sigma2 * huber;
      normal += w * jacobian.transpose() * jacobian;
      rhs += w * jacobian.transpose() * r;
    }
    const Eigen::Vector3d step = normal.ldlt().solve(rhs);
    if (!step.allFinite()) return estimate;
    omega += step;
    if (step.norm() < 1e-4) break;
  }
  if (used < 10) return estimate;
  estimate.omega = omega;
  estimate.num_used = used;
  estimate.ok = true;
  return estimate;
}

}  // namespace voom
