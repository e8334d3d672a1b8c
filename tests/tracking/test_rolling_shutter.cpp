// Rolling-shutter model: keypoints of an image whose rows were exposed one after another by a
// rotating camera are moved to where the middle row's camera saw them.
#include <cmath>
#include <random>

#include <gtest/gtest.h>

#include <Eigen/Geometry>

#include "voom/core/camera.h"
#include "voom/tracking/rolling_shutter.h"

namespace voom {
namespace {

PinholeCamera Fr1Like() {
  PinholeCamera c;
  c.fx = 517.3;
  c.fy = 516.5;
  c.cx = 318.6;
  c.cy = 255.3;
  c.width = 640;
  c.height = 480;
  return c;
}

Eigen::Matrix3d Exp(const Eigen::Vector3d& w) {
  const double a = w.norm();
  return a < 1e-15 ? Eigen::Matrix3d::Identity() : Eigen::AngleAxisd(a, w / a).toRotationMatrix();
}

// Where a rolling-shutter camera rotating at `omega` (camera coordinates of a static point at
// time t: Exp(t omega) x_0, t = 0 at the middle row) images the direction x_0: the row whose
// exposure time puts the point on that very row (fixed point over the row).
Eigen::Vector2d RollingShutterPixel(const PinholeCamera& camera, const Eigen::Vector3d& omega, double readout,
                                    const Eigen::Vector3d& x0) {
  Eigen::Vector2d p = camera.ProjectUndistorted(x0);
  for (int i = 0; i < 50; ++i) {
    const double t = (p.y() / camera.height - 0.5) * readout;
    p = camera.ProjectUndistorted(Exp(t * omega) * x0);
  }
  return p;
}

TEST(RollingShutter, MovesKeypointsToTheMiddleRowsView) {
  const PinholeCamera camera = Fr1Like();
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(0, camera.width - 1), v(0, camera.height - 1), w(-1.5, 1.5);
  double max_shift = 0;
  for (int trial = 0; trial < 200; ++trial) {
    const Eigen::Vector3d omega(w(rng), w(rng), 0.5 * w(rng));
    const double readout = 0.02;
    const Eigen::Vector3d x0 = camera.Unproject(Eigen::Vector2d(u(rng), v(rng)), 1.0);
    const Eigen::Vector2d seen = RollingShutterPixel(camera, omega, readout, x0);
    const Eigen::Vector2d global = camera.ProjectUndistorted(x0);  // the middle row's camera
    const RollingShutter shutter{omega, readout, double(camera.height)};
    // The raw row is the distorted keypoint's; without distortion it is the ideal one.
    const Eigen::Vector2d corrected = shutter.ToMiddleRow(camera, seen.y(), seen);
    EXPECT_LT((corrected - global).norm(), 1e-6) << "trial " << trial;
    max_shift = std::max(max_shift, (seen - global).norm());
  }
  EXPECT_GT(max_shift, 3.0);  // the effect is several pixels at these rates
}

TEST(RollingShutter, NoReadoutOrNoRotationChangesNothing) {
  const PinholeCamera camera = Fr1Like();
  const Eigen::Vector2d p(100.25, 400.5);
  EXPECT_EQ(RollingShutter({Eigen::Vector3d(1, 0, 0), 0.0, 480.0}).ToMiddleRow(camera, p.y(), p), p);
  const Eigen::Vector2d still = RollingShutter({Eigen::Vector3d::Zero(), 0.02, 480.0}).ToMiddleRow(camera, p.y(), p);
  EXPECT_LT((still - p).norm(), 1e-9);
  // The middle row itself is not moved, whatever the rotation.
  const Eigen::Vector2d middle(200, 240);
  const Eigen::Vector2d same = RollingShutter({Eigen::Vector3d(0.3, 1.2, 0.1), 0.02, 480.0})
                                   .ToMiddleRow(camera, middle.y(), middle);
  EXPECT_LT((same - middle).norm(), 1e-9);
}

}  // namespace
}  // namespace voom
