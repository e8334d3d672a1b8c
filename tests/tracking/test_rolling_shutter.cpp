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

// Camera coordinates at time t (t = 0 at the middle row) of the static point with middle-row
// coordinates x_0, for a camera rotating at `omega` and with translational rate `velocity`.
Eigen::Vector3d AtTime(const Eigen::Vector3d& omega, const Eigen::Vector3d& velocity, double t,
                       const Eigen::Vector3d& x0) {
  return Exp(t * omega) * x0 + t * velocity;
}

// Where a rolling-shutter camera images the point x_0: the row whose exposure time puts the
// point on that very row (fixed point over the row). `seen_cam`: the point in that row's camera.
Eigen::Vector2d RollingShutterPixel(const PinholeCamera& camera, const Eigen::Vector3d& omega, double readout,
                                    const Eigen::Vector3d& x0, const Eigen::Vector3d& velocity = Eigen::Vector3d::Zero(),
                                    Eigen::Vector3d* seen_cam = nullptr) {
  Eigen::Vector2d p = camera.ProjectUndistorted(x0);
  Eigen::Vector3d x = x0;
  for (int i = 0; i < 50; ++i) {
    x = AtTime(omega, velocity, (p.y() / camera.height - 0.5) * readout, x0);
    p = camera.ProjectUndistorted(x);
  }
  if (seen_cam) *seen_cam = x;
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

TEST(RollingShutter, TakesTheTranslationOverTheReadoutForKeypointsWithDepth) {
  const PinholeCamera camera = Fr1Like();
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> u(0, camera.width - 1), v(0, camera.height - 1), w(-1.0, 1.0), z(0.6, 3.0);
  double max_rotation_only_error = 0;
  for (int trial = 0; trial < 200; ++trial) {
    const Eigen::Vector3d omega(w(rng), w(rng), 0.5 * w(rng));
    const Eigen::Vector3d velocity(0.6 * w(rng), 0.6 * w(rng), 0.3 * w(rng));  // m/s, hand-held
    const double readout = 0.02;
    const Eigen::Vector3d x0 = camera.Unproject(Eigen::Vector2d(u(rng), v(rng)), z(rng));
    Eigen::Vector3d seen_cam;
    const Eigen::Vector2d seen = RollingShutterPixel(camera, omega, readout, x0, velocity, &seen_cam);
    const Eigen::Vector2d global = camera.ProjectUndistorted(x0);
    const RollingShutter shutter{omega, readout, double(camera.height), velocity};
    // The depth image gives the point's depth in the row's own camera.
    const Eigen::Vector2d corrected = shutter.ToMiddleRow(camera, seen.y(), seen, seen_cam.z());
    EXPECT_LT((corrected - global).norm(), 1e-6) << "trial " << trial;
    // Without depth only the rotation is taken out: off by the translation's share.
    const Eigen::Vector2d rotation_only = shutter.ToMiddleRow(camera, seen.y(), seen);
    max_rotation_only_error = std::max(max_rotation_only_error, (rotation_only - global).norm());
  }
  EXPECT_GT(max_rotation_only_error, 1.5);  // px: the translation's share at these speeds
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

// Matches of a rolling-shutter image: points 0.8-3 m in front of the middle row's camera,
// detected where the rotating camera saw them, optionally with pixel noise and a fraction of
// wrong matches (a random pixel).
std::vector<ShutterMatch> ShearedMatches(const PinholeCamera& camera, const Eigen::Vector3d& omega, double readout,
                                         int count, double noise_px, double outlier_fraction, unsigned seed,
                                         const Eigen::Vector3d& velocity = Eigen::Vector3d::Zero()) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(20, camera.width - 20), v(20, camera.height - 20), z(0.8, 3.0), unit(0, 1);
  std::normal_distribution<double> noise(0, noise_px);
  std::vector<ShutterMatch> matches;
  for (int i = 0; i < count; ++i) {
    ShutterMatch m;
    m.point_cam = camera.Unproject(Eigen::Vector2d(u(rng), v(rng)), z(rng));
    m.detected =
        RollingShutterPixel(camera, omega, readout, m.point_cam, velocity) + Eigen::Vector2d(noise(rng), noise(rng));
    if (unit(rng) < outlier_fraction) m.detected = Eigen::Vector2d(u(rng), v(rng));
    m.row = m.detected.y();
    matches.push_back(m);
  }
  return matches;
}

TEST(RollingShutterRate, RecoversTheRateFromTheShearOfTheMatches) {
  const PinholeCamera camera = Fr1Like();
  const double readout = 0.02;
  for (const Eigen::Vector3d& truth : {Eigen::Vector3d(0.4, -2.5, 0.6), Eigen::Vector3d(-1.8, 0.3, -0.9),
                                       Eigen::Vector3d(0.0, 0.0, 0.0)}) {
    // Noise-free: exact, from a prior 1 rad/s off on every axis with a weak weight.
    const Eigen::Vector3d prior = truth + Eigen::Vector3d(1, -1, 1);
    const RateEstimate exact =
        EstimateRotationRate(camera, readout, camera.height, ShearedMatches(camera, truth, readout, 200, 0, 0, 1),
                             prior, 100.0);
    ASSERT_TRUE(exact.ok);
    EXPECT_LT((exact.omega - truth).norm(), 2e-3) << exact.omega.transpose();
    // 1 px noise and 20% wrong matches (the pose optimiser's inliers are never this bad):
    // within 0.15 rad/s, a shear error of 1.5 px top to bottom; the prior alone is 1.7 rad/s off.
    const RateEstimate noisy =
        EstimateRotationRate(camera, readout, camera.height, ShearedMatches(camera, truth, readout, 200, 1.0, 0.2, 2),
                             prior, 1.0);
    ASSERT_TRUE(noisy.ok);
    EXPECT_LT((noisy.omega - truth).norm(), 0.15) << noisy.omega.transpose();
    EXPECT_GT(noisy.num_used, 140);
  }
}

TEST(RollingShutterRate, TheTranslationalRateIsTakenOutOfTheShear) {
  // A camera translating fast past near points: the shear's translational share, if left in,
  // reads as rotation (a sideways drift looks like a turn about the perpendicular axis).
  const PinholeCamera camera = Fr1Like();
  const double readout = 0.02;
  const Eigen::Vector3d truth(0.3, -0.8, 0.2), velocity(0.8, -0.5, 0.2);
  const std::vector<ShutterMatch> matches = ShearedMatches(camera, truth, readout, 200, 0, 0, 4, velocity);
  const Eigen::Vector3d prior = truth + Eigen::Vector3d(0.5, 0.5, -0.5);
  const RateEstimate with = EstimateRotationRate(camera, readout, camera.height, matches, prior, 100.0, velocity);
  ASSERT_TRUE(with.ok);
  EXPECT_LT((with.omega - truth).norm(), 2e-3) << with.omega.transpose();
  const RateEstimate without = EstimateRotationRate(camera, readout, camera.height, matches, prior, 100.0);
  ASSERT_TRUE(without.ok);
  EXPECT_GT((without.omega - truth).norm(), 0.1) << without.omega.transpose();
}

TEST(RollingShutterRate, ThePriorDecidesWhatTheMatchesDoNotShow) {
  const PinholeCamera camera = Fr1Like();
  const double readout = 0.02;
  const Eigen::Vector3d truth(0.4, -2.5, 0.6), prior(0.9, -2.0, 0.1);
  const std::vector<ShutterMatch> matches = ShearedMatches(camera, truth, readout, 200, 0.5, 0, 3);
  // A strong prior holds the rate at the prior, a weak one lets the matches decide, and the
  // estimate moves monotonically between the two.
  double last = 0;
  for (const double sigma : {1e-4, 0.1, 0.5, 2.0, 10.0}) {
    const RateEstimate e = EstimateRotationRate(camera, readout, camera.height, matches, prior, sigma);
    ASSERT_TRUE(e.ok);
    const double from_prior = (e.omega - prior).norm();
    if (sigma == 1e-4) {
      EXPECT_LT(from_prior, 1e-3);
    }
    if (sigma == 10.0) {
      EXPECT_LT((e.omega - truth).norm(), 0.05);
    }
    EXPECT_GE(from_prior, last - 1e-9) << "sigma " << sigma;
    last = from_prior;
  }
  // Without readout, without a prior width or with too few matches there is nothing to solve:
  // the prior comes back, not ok.
  const std::vector<ShutterMatch> few(matches.begin(), matches.begin() + 5);
  for (const RateEstimate& e : {EstimateRotationRate(camera, 0.0, camera.height, matches, prior, 1.0),
                                EstimateRotationRate(camera, readout, camera.height, matches, prior, 0.0),
                                EstimateRotationRate(camera, readout, camera.height, few, prior, 1.0)}) {
    EXPECT_FALSE(e.ok);
    EXPECT_EQ(e.omega, prior);
  }
}

}  // namespace
}  // namespace voom
