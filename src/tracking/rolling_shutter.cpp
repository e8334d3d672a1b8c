#include "voom/tracking/rolling_shutter.h"

#include <cmath>

#include <Eigen/Geometry>

namespace voom {

namespace {

Eigen::Matrix3d ExpRotation(const Eigen::Vector3d& rotation_vector) {
  const double angle = rotation_vector.norm();
  if (angle < 1e-12) return Eigen::Matrix3d::Identity();
  return Eigen::AngleAxisd(angle, rotation_vector / angle).toRotationMatrix();
}

}  // namespace

Eigen::Vector2d RollingShutter::ToMiddleRow(const PinholeCamera& pinhole, double row,
                                            const Eigen::Vector2d& ideal) const {
  if (!(readout != 0) || !(height > 0)) return ideal;
  const double row_time = (row / height - 0.5) * readout;
  const Eigen::Vector3d x = ExpRotation(-row_time * omega) * pinhole.Unproject(ideal, 1.0);
  if (!(x.z() > 1e-9)) return ideal;
  return pinhole.ProjectUndistorted(x);
}

}  // namespace voom
