#pragma once
// Rolling-shutter model of the colour camera. Image row y is exposed at
//   t(y) = t_mid + (y / height - 1/2) * readout,
// so during a fast rotation every row sees the scene from a slightly different orientation
// (Kinect-class RGB sensors: ~10^-2 s top to bottom, several pixels at 1 rad/s). The frame's
// pose is taken to be the middle row's; a keypoint is moved to where it would have been seen
// at t_mid under the motion model's angular velocity omega (x_{t+d} = Exp(d omega) x_t for a
// static point's camera coordinates):
//   p_mid = pi(Exp(-(t(y) - t_mid) omega) K^-1 p).
// The translation over the readout is not modelled (it needs the point's depth and is small
// against the rotation for a hand-held camera).

#include <Eigen/Core>

#include "voom/core/camera.h"
#include "voom/core/rigid3.h"

namespace voom {

struct RollingShutter {
  Eigen::Vector3d omega = Eigen::Vector3d::Zero();  // rad/s, camera frame
  double readout = 0;                               // s, first row to last row
  double height = 0;                                // image rows

  // The ideal (undistorted) pixel `ideal` of a keypoint detected on raw image row `row`,
  // moved to the middle row's time. `pinhole` is the undistorted camera.
  Eigen::Vector2d ToMiddleRow(const PinholeCamera& pinhole, double row, const Eigen::Vector2d& ideal) const;
};

}  // namespace voom
