#pragma once
// Rolling-shutter model of the colour camera. Image row y is exposed at
//   t(y) = t_mid + (y / height - 1/2) * readout,
// so during a fast rotation every row sees the scene from a slightly different orientation
// (Kinect-class RGB sensors: ~10^-2 s top to bottom, several pixels at 1 rad/s). The frame's
// pose is taken to be the middle row's; a keypoint is moved to where it would have been seen
// at t_mid under the motion model's angular velocity omega (x_{t+d} = Exp(d omega) x_t for a
// static point's camera coordinates):
//   p_mid = pi(Exp(-(t(y) - t_mid) omega) K^-1 p).
// With the keypoint's depth z, the translation over the readout is modelled too:
//   x_mid = Exp(-tau omega) (z K^-1 p - tau velocity),  tau = t(y) - t_mid,
// where `velocity` is the motion model's translational rate (that of the camera-from-world
// translation, so a static point's camera coordinates drift by `velocity` per second; it is
// minus the camera's own velocity when the camera does not turn). At 0.4 m/s and 1 m depth
// this moves the edge rows by ~2 px, as much as 0.4 rad/s of rotation. Keypoints without
// depth get the rotation only.

#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "voom/core/camera.h"
#include "voom/core/rigid3.h"

namespace voom {

struct RollingShutter {
  Eigen::Vector3d omega = Eigen::Vector3d::Zero();  // rad/s, camera frame
  double readout = 0;                               // s, first row to last row
  double height = 0;                                // image rows
  Eigen::Vector3d velocity = Eigen::Vector3d::Zero();  // m/s, translational rate (see above)

  // The ideal (undistorted) pixel `ideal` of a keypoint detected on raw image row `row`,
  // moved to the middle row's time. `pinhole` is the undistorted camera; `depth` the
  // keypoint's (m, 0 = none: rotation only).
  Eigen::Vector2d ToMiddleRow(const PinholeCamera& pinhole, double row, const Eigen::Vector2d& ideal,
                              double depth = 0) const;

  // Exposure time of raw image row `row` relative to the middle row's: (row / height - 1/2) * readout.
  double RowTime(double row) const { return RowExposureOffset(row, height, readout); }
  // The rotation Exp(tau omega) that takes a static point's camera coordinates from the
  // middle row's time to tau later.
  static Eigen::Quaterniond RotationOver(double tau, const Eigen::Vector3d& omega);
};

// One match for the rate estimate: a keypoint as detected and its map point in the middle
// row's camera frame (the frame's current pose).
struct ShutterMatch {
  Eigen::Vector2d detected = Eigen::Vector2d::Zero();  // undistorted pixel, as detected (not moved)
  double row = 0;                                     // raw image row: the keypoint's exposure time
  Eigen::Vector3d point_cam = Eigen::Vector3d::Zero();
  double inv_sigma2 = 1;                              // 1 / sigma^2 of the keypoint's pyramid level
};

struct RateEstimate {
  Eigen::Vector3d omega = Eigen::Vector3d::Zero();
  int num_used = 0;  // matches inside the Huber kernel's quadratic zone in the last Gauss-Newton step
  bool ok = false;   // false: too few usable matches, omega = the prior
};

// The rotation rate that the shear of the frame's own matches shows. A point's camera
// coordinates at row time tau = (row / height - 1/2) * readout are Exp(tau omega) x + tau v
// (x: the middle row's; v: the translational rate `velocity`, held fixed), so the rate minimises
//   sum_i rho(w_i |detected_i - pi(Exp(tau_i omega) x_i + tau_i v)|^2) + |omega - prior|^2 / prior_sigma^2
// (rho: Huber at the 2-DoF chi2 5.991, as the pose optimiser). Gauss-Newton from the prior.
// The rows' times average to about zero, so the rate is nearly independent of the middle row's
// pose and can be solved with the pose held fixed. The prior (the motion model's rate) keeps the
// components the matches do not show (few rows, a narrow band of keypoints) where they were.
RateEstimate EstimateRotationRate(const PinholeCamera& pinhole, double readout, double height,
                                  const std::vector<ShutterMatch>& matches, const Eigen::Vector3d& prior,
                                  double prior_sigma, const Eigen::Vector3d& velocity = Eigen::Vector3d::Zero());

}  // namespace voom
