#include "voom/tracking/rolling_shutter.h"

namespace voom {

Eigen::Vector2d RollingShutter::ToMiddleRow(const PinholeCamera& pinhole, double row,
                                            const Eigen::Vector2d& ideal) const {
  if (!(readout != 0) || !(height > 0)) return ideal;
  const double row_time = (row / height - 0.5) * readout;
  const Vector6d rotation_only = (Vector6d() << -row_time * omega, Eigen::Vector3d::Zero()).finished();
  const Eigen::Vector3d x = Rigid3::Exp(rotation_only).rotation() * pinhole.Unproject(ideal, 1.0);
  if (!(x.z() > 1e-9)) return ideal;
  return pinhole.ProjectUndistorted(x);
}

}  // namespace voom
