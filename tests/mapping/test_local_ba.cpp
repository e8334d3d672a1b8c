// Local bundle adjustment on synthetic windows: error reduction, outlier detection, gauge and fixed
// keyframes, the stop flag, timing.
#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <limits>
#include <random>
#include <set>
#include <stdexcept>
#include <vector>

#include <gtest/gtest.h>

#include "support/test_support.h"
#include "voom/core/timing.h"
#include "voom/mapping/local_ba.h"

namespace voom {
namespace {

ProjectionIntrinsics TestIntrinsics() { return ProjectionIntrinsics{525.0, 525.0, 319.5, 239.5, 40.0}; }

// Camera on a horizontal arc of radius `radius` around the origin, looking at the origin.
Rigid3 ArcCamFromWorld(double angle_rad, double radius, double height) {
  const Eigen::Vector3d centre(radius * std::sin(angle_rad), height, -radius * std::cos(angle_rad));
  const Eigen::Vector3d forward = (-centre).normalized();
  const Eigen::Vector3d right = Eigen::Vector3d::UnitY().cross(forward).normalized();
  const Eigen::Vector3d down = forward.cross(right);
  Eigen::Matrix3d world_from_cam_rotation;
  world_from_cam_rotation << right, down, forward;
  return Rigid3(world_from_cam_rotation, centre).Inverse();
}

struct SyntheticWindow {
  std::vector<BaKeyframe> keyframes;        // noisy (free) / true (fixed)
  std::vector<BaPoint> points;              // noisy
  std::vector<BaObservation> observations;
  std::vector<Rigid3> true_cam_from_world;
  std::vector<Eigen::Vector3d> true_points;
  std::set<int> planted_outliers;           // observation indices
};

// `num_keyframes` keyframes over +-25 deg, the first `num_fixed` fixed at their true pose; points
// in a 1.6 m cube at the origin; 60% stereo observations; pixel noise 0.5 px times the level scale.
// `sweep` instead: keyframes 0.35 m apart on a line looking along +z at a 10 m wide volume, half
// of the visible points matched, so each point is seen by a few keyframes (as in a real window).
SyntheticWindow MakeWindow(int num_keyframes, int num_fixed, int num_points, int num_outliers,
                           std::mt19937& rng, bool sweep = false) {
  const ProjectionIntrinsics intrinsics = TestIntrinsics();
  std::uniform_real_distribution<double> uniform(0.0, 1.0);
  std::normal_distribution<double> normal(0.0, 1.0);
  SyntheticWindow window;
  for (int k = 0; k < num_keyframes; ++k) {
    const double angle = (-25.0 + 50.0 * k / std::max(1, num_keyframes - 1)) * M_PI / 180.0;
    Rigid3 cam_from_world = ArcCamFromWorld(angle, 2.5, 0.1 * std::sin(3.0 * k));
    if (sweep) {
      const Eigen::Vector3d centre(0.35 * (k - 0.5 * (num_keyframes - 1)), 0.1 * std::sin(3.0 * k), 0.0);
      const Eigen::Matrix3d world_from_cam_rotation =
          Eigen::AngleAxisd(0.05 * std::cos(2.0 * k), Eigen::Vector3d::UnitY()).toRotationMatrix();
      cam_from_world = Rigid3(world_from_cam_rotation, centre).Inverse();
    }
    window.true_cam_from_world.push_back(cam_from_world);
    BaKeyframe keyframe;
    keyframe.id = 100 + k;
    keyframe.fixed = k < num_fixed;
    keyframe.cam_from_world = cam_from_world;
    if (!keyframe.fixed) {
      // 2-5 cm and about 1 degree.
      const Eigen::Vector3d direction = Eigen::Vector3d(normal(rng), normal(rng), normal(rng)).normalized();
      const Eigen::Vector3d axis = Eigen::Vector3d(normal(rng), normal(rng), normal(rng)).normalized();
      Vector6d xi;
      xi << (0.5 + uniform(rng)) * M_PI / 180.0 * axis, (0.02 + 0.03 * uniform(rng)) * direction;
      keyframe.cam_from_world = Rigid3::Exp(xi) * cam_from_world;
    }
    window.keyframes.push_back(keyframe);
  }
  for (int p = 0; p < num_points; ++p) {
    const Eigen::Vector3d point =
        sweep ? Eigen::Vector3d(10.0 * (uniform(rng) - 0.5), 2.4 * (uniform(rng) - 0.5), 2.0 + 2.0 * uniform(rng))
              : Eigen::Vector3d(1.6 * (uniform(rng) - 0.5), 1.2 * (uniform(rng) - 0.5), 1.6 * (uniform(rng) - 0.5));
    window.true_points.push_back(point);
    BaPoint noisy;
    noisy.id = 1000 + p;
    noisy.point_world = point + 0.02 / std::sqrt(3.0) * Eigen::Vector3d(normal(rng), normal(rng), normal(rng));
    window.points.push_back(noisy);
  }
  for (int p = 0; p < num_points; ++p) {
    for (int k = 0; k < num_keyframes; ++k) {
      const Eigen::Vector3d point_cam = window.true_cam_from_world[k] * window.true_points[p];
      const double u = intrinsics.fx * point_cam.x() / point_cam.z() + intrinsics.cx;
      const double v = intrinsics.fy * point_cam.y() / point_cam.z() + intrinsics.cy;
      if (point_cam.z() < 0.5 || u < 0 || u > 639 || v < 0 || v > 479 || (sweep && uniform(rng) < 0.5)) {
        continue;
      }
      const int level = static_cast<int>(8.0 * uniform(rng)) % 8;
      const double scale = std::pow(1.2, level);
      BaObservation observation;
      observation.keyframe_index = k;
      observation.point_index = p;
      observation.inv_sigma2 = 1.0 / (scale * scale);
      observation.pixel = Eigen::Vector2d(u + 0.5 * scale * normal(rng), v + 0.5 * scale * normal(rng));
      if (uniform(rng) < 0.6) {
        observation.u_right = u - intrinsics.bf / point_cam.z() + 0.5 * scale * normal(rng);
      }
      window.observations.push_back(observation);
    }
  }
  // Gross outliers: displaced 20-60 px.
  std::uniform_int_distribution<int> pick(0, static_cast<int>(window.observations.size()) - 1);
  while (static_cast<int>(window.planted_outliers.size()) < num_outliers) {
    const int i = pick(rng);
    if (!window.planted_outliers.insert(i).second) {
      continue;
    }
    BaObservation& observation = window.observations[i];
    const double angle = 2.0 * M_PI * uniform(rng);
    const Eigen::Vector2d shift = (20.0 + 40.0 * uniform(rng)) * Eigen::Vector2d(std::cos(angle), std::sin(angle));
    observation.pixel += shift;
    if (observation.u_right >= 0.0) {
      observation.u_right += shift.x();
    }
  }
  return window;
}

struct PoseErrors {
  double mean_translation_m = 0.0;
  double mean_rotation_deg = 0.0;
};

PoseErrors FreePoseErrors(const SyntheticWindow& window, const std::vector<BaKeyframe>& keyframes) {
  PoseErrors errors;
  int count = 0;
  for (size_t k = 0; k < keyframes.size(); ++k) {
    if (window.keyframes[k].fixed) {
      continue;
    }
    const Rigid3 delta = keyframes[k].cam_from_world * window.true_cam_from_world[k].Inverse();
    // Camera-centre error: independent of how the error splits between rotation and translation.
    const Eigen::Vector3d centre = keyframes[k].cam_from_world.Inverse().translation();
    const Eigen::Vector3d true_centre = window.true_cam_from_world[k].Inverse().translation();
    errors.mean_translation_m += (centre - true_centre).norm();
    errors.mean_rotation_deg += delta.RotationAngle() * 180.0 / M_PI;
    ++count;
  }
  errors.mean_translation_m /= std::max(1, count);
  errors.mean_rotation_deg /= std::max(1, count);
  return errors;
}

double MedianPointError(const SyntheticWindow& window, const std::vector<BaPoint>& points) {
  std::vector<double> errors;
  for (size_t p = 0; p < points.size(); ++p) {
    errors.push_back((points[p].point_world - window.true_points[p]).norm());
  }
  return Percentile(errors, 0.5);
}

// Unweighted pixel RMSE at the ground truth over the observations not in `exclude`: the noise floor.
double TruthRmse(const SyntheticWindow& window, const std::set<int>& exclude) {
  const ProjectionIntrinsics intrinsics = TestIntrinsics();
  double sum = 0.0;
  int count = 0;
  for (size_t i = 0; i < window.observations.size(); ++i) {
    if (exclude.count(static_cast<int>(i))) {
      continue;
    }
    const BaObservation& observation = window.observations[i];
    const Eigen::Vector3d point_cam =
        window.true_cam_from_world[observation.keyframe_index] * window.true_points[observation.point_index];
    const Eigen::Vector2d predicted(intrinsics.fx * point_cam.x() / point_cam.z() + intrinsics.cx,
                                    intrinsics.fy * point_cam.y() / point_cam.z() + intrinsics.cy);
    sum += (observation.pixel - predicted).squaredNorm();
    ++count;
  }
  return std::sqrt(sum / std::max(1, count));
}

TEST(LocalBa, ReducesReprojectionAndPoseErrorAndFindsOutliers) {
  std::mt19937 rng(2024);
  SyntheticWindow window = MakeWindow(6, 2, 300, 12, rng);
  ASSERT_GT(window.observations.size(), 1500u);
  std::vector<BaKeyframe> keyframes = window.keyframes;
  std::vector<BaPoint> points = window.points;
  const PoseErrors before = FreePoseErrors(window, keyframes);
  const double point_error_before = MedianPointError(window, points);

  const LocalBaResult result =
      RunLocalBundleAdjustment(keyframes, points, window.observations, TestIntrinsics(), LocalBaOptions());
  const PoseErrors after = FreePoseErrors(window, keyframes);
  const double point_error_after = MedianPointError(window, points);
  std::printf("[local_ba] %zu obs: rmse %.3f -> %.3f px, centre error %.2f -> %.2f mm, rotation %.3f -> %.4f deg, "
              "median point error %.2f -> %.2f mm, %zu outliers, %d iterations, cpu %.1f ms\n",
              window.observations.size(), result.initial_rmse_px, result.final_rmse_px,
              1000 * before.mean_translation_m, 1000 * after.mean_translation_m, before.mean_rotation_deg,
              after.mean_rotation_deg, 1000 * point_error_before, 1000 * point_error_after,
              result.outlier_observations.size(), result.num_iterations, result.cpu_ms);

  ASSERT_TRUE(result.ran);
  EXPECT_TRUE(result.second_stage);
  EXPECT_FALSE(result.stopped_early);
  EXPECT_EQ(result.num_free_keyframes, 4);
  EXPECT_EQ(result.num_fixed_keyframes, 2);
  EXPECT_LE(result.num_iterations, 15);
  // Starts several pixels off (2-5 cm of pose error at 2.5 m), ends at the noise floor (the RMSE
  // at the ground truth: 0.5 px per axis times the level scale, ~1.5 px unweighted).
  const std::set<int> reported(result.outlier_observations.begin(), result.outlier_observations.end());
  const double truth_rmse = TruthRmse(window, reported);
  std::printf("[local_ba] rmse at ground truth %.3f px\n", truth_rmse);
  EXPECT_GT(result.initial_rmse_px, 3.0 * truth_rmse);
  EXPECT_LT(result.final_rmse_px, 1.02 * truth_rmse);
  EXPECT_LT(result.final_rmse_px, 0.3 * result.initial_rmse_px);
  EXPECT_GT(before.mean_translation_m, 0.02);
  EXPECT_LT(after.mean_translation_m, 0.005);
  EXPECT_LT(after.mean_rotation_deg, 0.1);
  EXPECT_LT(after.mean_rotation_deg, 0.2 * before.mean_rotation_deg);
  EXPECT_LT(point_error_after, 0.005);
  EXPECT_LT(point_error_after, 0.4 * point_error_before);

  // Every planted outlier is reported; at most a handful of good observations with it.
  for (int planted : window.planted_outliers) {
    EXPECT_TRUE(reported.count(planted)) << "planted outlier " << planted << " not reported";
  }
  EXPECT_LE(reported.size(), window.planted_outliers.size() + 3);

  // Fixed keyframes are untouched, bit for bit; ids are carried through.
  for (size_t k = 0; k < keyframes.size(); ++k) {
    EXPECT_EQ(keyframes[k].id, window.keyframes[k].id);
    if (window.keyframes[k].fixed) {
      EXPECT_LT((keyframes[k].cam_from_world.translation() - window.keyframes[k].cam_from_world.translation()).norm(), 1e-12);
      EXPECT_LT(keyframes[k].cam_from_world.rotation().angularDistance(window.keyframes[k].cam_from_world.rotation()), 1e-12);
    }
  }
}

// A point seen by a single keyframe of the window carries no information about any pose (its
// three coordinates absorb the residual): BA leaves it out of the solver and moves it rigidly
// with its keyframe. The poses must then be what they are without such points, and each such
// point keeps its keyframe-frame coordinates (so its residual) exactly.
TEST(LocalBa, SingleObservationPointsFollowTheirKeyframe) {
  std::mt19937 rng(77);
  SyntheticWindow window = MakeWindow(5, 1, 200, 0, rng);
  std::vector<BaKeyframe> keyframes_plain = window.keyframes;
  std::vector<BaPoint> points_plain = window.points;
  const LocalBaResult plain = RunLocalBundleAdjustment(keyframes_plain, points_plain, window.observations,
                                                       TestIntrinsics(), LocalBaOptions());
  ASSERT_TRUE(plain.ran);

  // The same window plus 40 points, each seen once by a free keyframe (mono and depth).
  std::vector<BaKeyframe> keyframes = window.keyframes;
  std::vector<BaPoint> points = window.points;
  std::vector<BaObservation> observations = window.observations;
  std::uniform_real_distribution<double> uniform(0.0, 1.0);
  const ProjectionIntrinsics intrinsics = TestIntrinsics();
  std::vector<Eigen::Vector3d> in_camera_before;
  for (int extra = 0; extra < 40; ++extra) {
    const int k = 1 + extra % 4;
    const Eigen::Vector3d point_cam(uniform(rng) - 0.5, 0.6 * (uniform(rng) - 0.5), 1.5 + uniform(rng));
    BaPoint point;
    point.id = 5000 + extra;
    point.point_world = keyframes[k].cam_from_world.Inverse() * point_cam;
    BaObservation observation;
    observation.keyframe_index = k;
    observation.point_index = static_cast<int>(points.size());
    // 0.3 px off the projection at the starting pose: a residual the solver would have removed.
    observation.pixel = Eigen::Vector2d(intrinsics.fx * point_cam.x() / point_cam.z() + intrinsics.cx + 0.3,
                                        intrinsics.fy * point_cam.y() / point_cam.z() + intrinsics.cy);
    if (extra % 2 == 0) observation.u_right = observation.pixel.x() - intrinsics.bf / point_cam.z();
    points.push_back(point);
    observations.push_back(observation);
    in_camera_before.push_back(point_cam);
  }
  const LocalBaResult result =
      RunLocalBundleAdjustment(keyframes, points, observations, intrinsics, LocalBaOptions());
  ASSERT_TRUE(result.ran);
  for (size_t k = 0; k < keyframes.size(); ++k) {
    EXPECT_LT((keyframes[k].cam_from_world.translation() - keyframes_plain[k].cam_from_world.translation()).norm(), 1e-9)
        << "keyframe " << k;
    EXPECT_LT(keyframes[k].cam_from_world.rotation().angularDistance(keyframes_plain[k].cam_from_world.rotation()), 1e-9);
  }
  for (size_t p = 0; p < window.points.size(); ++p) {
    EXPECT_LT((points[p].point_world - points_plain[p].point_world).norm(), 1e-9);
  }
  double largest_move = 0.0;
  for (int extra = 0; extra < 40; ++extra) {
    const BaObservation& observation = observations[window.observations.size() + size_t(extra)];
    const size_t k = size_t(observation.keyframe_index);
    const BaPoint& point = points[window.points.size() + size_t(extra)];
    EXPECT_LT((keyframes[k].cam_from_world * point.point_world - in_camera_before[size_t(extra)]).norm(), 1e-9);
    const Eigen::Vector3d start_world = window.keyframes[k].cam_from_world.Inverse() * in_camera_before[size_t(extra)];
    largest_move = std::max(largest_move, (point.point_world - start_world).norm());
  }
  // The keyframes moved by centimetres, and their single-observation points with them.
  EXPECT_GT(largest_move, 0.005);
}

// Without robust kernels and outlier removal the planted outliers bend the solution: the
// schedule, not just least squares, is what the test above measures.
TEST(LocalBa, OutliersHurtWithoutTheSchedule) {
  std::mt19937 rng(2024);
  SyntheticWindow window = MakeWindow(6, 2, 300, 60, rng);
  std::vector<BaKeyframe> robust_keyframes = window.keyframes, plain_keyframes = window.keyframes;
  std::vector<BaPoint> robust_points = window.points, plain_points = window.points;
  RunLocalBundleAdjustment(robust_keyframes, robust_points, window.observations, TestIntrinsics());
  LocalBaOptions plain;
  plain.chi2_mono = plain.chi2_stereo = 1e12;  // Huber never active, nothing rejected
  RunLocalBundleAdjustment(plain_keyframes, plain_points, window.observations, TestIntrinsics(), plain);
  EXPECT_LT(MedianPointError(window, robust_points), MedianPointError(window, plain_points));
  EXPECT_LT(FreePoseErrors(window, robust_keyframes).mean_translation_m,
            FreePoseErrors(window, plain_keyframes).mean_translation_m);
}

TEST(LocalBa, FixesTheFirstObservedKeyframeWhenNoneIsFixed) {
  std::mt19937 rng(7);
  SyntheticWindow window = MakeWindow(4, 0, 150, 0, rng);
  std::vector<BaKeyframe> keyframes = window.keyframes;
  std::vector<BaPoint> points = window.points;
  const LocalBaResult result = RunLocalBundleAdjustment(keyframes, points, window.observations, TestIntrinsics());
  EXPECT_EQ(result.num_fixed_keyframes, 1);
  EXPECT_EQ(result.num_free_keyframes, 3);
  EXPECT_EQ((keyframes[0].cam_from_world.translation() - window.keyframes[0].cam_from_world.translation()).norm(), 0.0);
  EXPECT_EQ(keyframes[0].cam_from_world.rotation().coeffs(), window.keyframes[0].cam_from_world.rotation().coeffs());
  EXPECT_LT(result.final_rmse_px, 0.3 * result.initial_rmse_px);
  // The others moved.
  EXPECT_GT((keyframes[1].cam_from_world.translation() - window.keyframes[1].cam_from_world.translation()).norm(), 1e-4);
}

TEST(LocalBa, StopRequestedBeforeStartChangesNothing) {
  std::mt19937 rng(8);
  SyntheticWindow window = MakeWindow(4, 1, 100, 0, rng);
  std::vector<BaKeyframe> keyframes = window.keyframes;
  std::vector<BaPoint> points = window.points;
  std::atomic<bool> stop{true};
  LocalBaOptions options;
  options.stop_requested = &stop;
  const LocalBaResult result = RunLocalBundleAdjustment(keyframes, points, window.observations, TestIntrinsics(), options);
  EXPECT_FALSE(result.ran);
  EXPECT_TRUE(result.outlier_observations.empty());
  for (size_t p = 0; p < points.size(); ++p) {
    EXPECT_EQ(points[p].point_world, window.points[p].point_world);
  }
  for (size_t k = 0; k < keyframes.size(); ++k) {
    EXPECT_EQ(keyframes[k].cam_from_world.translation(), window.keyframes[k].cam_from_world.translation());
  }
}

TEST(LocalBa, StopRequestedDuringTheFirstStageEndsAfterThatIteration) {
  std::mt19937 rng(9);
  SyntheticWindow window = MakeWindow(6, 2, 300, 5, rng);
  std::vector<BaKeyframe> keyframes = window.keyframes;
  std::vector<BaPoint> points = window.points;
  std::atomic<bool> stop{false};
  LocalBaOptions options;
  options.stop_requested = &stop;
  std::vector<double> costs;
  options.on_iteration = [&](int stage, int iteration, double cost) {
    EXPECT_EQ(stage, 1);
    costs.push_back(cost);
    if (iteration == 2) {
      stop = true;  // as the tracker would when it inserts a new keyframe
    }
  };
  const LocalBaResult result = RunLocalBundleAdjustment(keyframes, points, window.observations, TestIntrinsics(), options);
  EXPECT_TRUE(result.ran);
  EXPECT_TRUE(result.stopped_early);
  EXPECT_FALSE(result.second_stage);
  EXPECT_EQ(result.num_iterations, 2);
  ASSERT_EQ(costs.size(), 3u);  // iterations 0, 1, 2
  EXPECT_LT(costs.back(), costs.front());
  // The progress made is kept and the outlier report still covers the window.
  EXPECT_LT(result.final_rmse_px, result.initial_rmse_px);
  const std::set<int> reported(result.outlier_observations.begin(), result.outlier_observations.end());
  for (int planted : window.planted_outliers) {
    EXPECT_TRUE(reported.count(planted));
  }
}

TEST(LocalBa, RunsBothStagesWithTheConfiguredIterations) {
  std::mt19937 rng(10);
  SyntheticWindow window = MakeWindow(5, 1, 200, 3, rng);
  std::vector<BaKeyframe> keyframes = window.keyframes;
  std::vector<BaPoint> points = window.points;
  MappingOptions mapping;
  mapping.ba_iterations_first = 2;
  mapping.ba_iterations_second = 3;
  LocalBaOptions options = LocalBaOptions::FromConfig(mapping, TrackingOptions());
  int max_stage1 = -1, max_stage2 = -1;
  options.on_iteration = [&](int stage, int iteration, double) {
    (stage == 1 ? max_stage1 : max_stage2) = std::max(stage == 1 ? max_stage1 : max_stage2, iteration);
  };
  const LocalBaResult result = RunLocalBundleAdjustment(keyframes, points, window.observations, TestIntrinsics(), options);
  EXPECT_TRUE(result.second_stage);
  EXPECT_EQ(max_stage1, 2);
  EXPECT_GE(max_stage2, 1);
  EXPECT_LE(max_stage2, 3);
  EXPECT_LE(result.num_iterations, 5);
}

TEST(LocalBa, PointBehindACameraIsReportedNotFatal) {
  std::mt19937 rng(11);
  SyntheticWindow window = MakeWindow(4, 1, 100, 0, rng);
  // Move point 0 behind keyframe 1: its observations cannot be in front of every camera.
  const Rigid3 world_from_cam = window.keyframes[1].cam_from_world.Inverse();
  window.points[0].point_world = world_from_cam * Eigen::Vector3d(0.0, 0.0, -1.0);
  std::vector<BaKeyframe> keyframes = window.keyframes;
  std::vector<BaPoint> points = window.points;
  const LocalBaResult result = RunLocalBundleAdjustment(keyframes, points, window.observations, TestIntrinsics());
  EXPECT_TRUE(result.ran);
  int point0_observations = 0, point0_reported = 0;
  const std::set<int> reported(result.outlier_observations.begin(), result.outlier_observations.end());
  for (size_t i = 0; i < window.observations.size(); ++i) {
    if (window.observations[i].point_index == 0) {
      ++point0_observations;
      point0_reported += reported.count(static_cast<int>(i));
    }
  }
  ASSERT_GT(point0_observations, 0);
  EXPECT_GT(point0_reported, 0);
  EXPECT_TRUE(std::isfinite(result.final_rmse_px));
  EXPECT_LT(result.final_rmse_px, 1.02 * TruthRmse(window, reported));
}

TEST(LocalBa, BadObservationsAreReportedAndUnobservedBlocksUntouched) {
  std::mt19937 rng(13);
  SyntheticWindow window = MakeWindow(4, 1, 120, 0, rng);
  window.observations[0].pixel.y() = std::numeric_limits<double>::quiet_NaN();
  window.observations[1].inv_sigma2 = -1.0;
  // A keyframe and a point that nothing observes.
  BaKeyframe lonely;
  lonely.id = 999;
  lonely.cam_from_world = Rigid3(Eigen::Quaterniond(0.3, 0.1, -0.5, 0.8), Eigen::Vector3d(1.0, 2.0, 3.0));
  window.keyframes.push_back(lonely);
  BaPoint unseen;
  unseen.point_world = Eigen::Vector3d(0.1, 0.2, 0.3);
  window.points.push_back(unseen);
  std::vector<BaKeyframe> keyframes = window.keyframes;
  std::vector<BaPoint> points = window.points;
  const LocalBaResult result = RunLocalBundleAdjustment(keyframes, points, window.observations, TestIntrinsics());
  ASSERT_TRUE(result.ran);
  const std::set<int> reported(result.outlier_observations.begin(), result.outlier_observations.end());
  EXPECT_TRUE(reported.count(0));
  EXPECT_TRUE(reported.count(1));
  EXPECT_LE(reported.size(), 4u);
  EXPECT_EQ(result.num_free_keyframes, 3);  // the unobserved keyframe is not part of the problem
  EXPECT_EQ(keyframes.back().cam_from_world.rotation().coeffs(), lonely.cam_from_world.rotation().coeffs());
  EXPECT_EQ(keyframes.back().cam_from_world.translation(), lonely.cam_from_world.translation());
  EXPECT_EQ(points.back().point_world, unseen.point_world);
  EXPECT_TRUE(std::isfinite(result.final_rmse_px));
  EXPECT_LT(result.final_rmse_px, 0.3 * result.initial_rmse_px);
}

TEST(LocalBa, RejectsBadIndicesAndHandlesEmptyInput) {
  std::vector<BaKeyframe> keyframes(2);
  keyframes[0].fixed = true;
  std::vector<BaPoint> points(1);
  std::vector<BaObservation> observations(1);
  observations[0].keyframe_index = 2;
  observations[0].point_index = 0;
  EXPECT_THROW(RunLocalBundleAdjustment(keyframes, points, observations, TestIntrinsics()), std::invalid_argument);
  observations[0].keyframe_index = 0;
  observations[0].point_index = -1;
  EXPECT_THROW(RunLocalBundleAdjustment(keyframes, points, observations, TestIntrinsics()), std::invalid_argument);
  observations.clear();
  EXPECT_FALSE(RunLocalBundleAdjustment(keyframes, points, observations, TestIntrinsics()).ran);
}

// A window the size ORB-SLAM2 sees on TUM: ~12 free + 6 fixed keyframes, 2000 points.
TEST(LocalBa, TimingTypicalWindow) {
  std::mt19937 rng(12);
  SyntheticWindow window = MakeWindow(18, 6, 2000, 40, rng, /*sweep=*/true);
  std::vector<BaKeyframe> keyframes = window.keyframes;
  std::vector<BaPoint> points = window.points;
  const LocalBaResult result = RunLocalBundleAdjustment(keyframes, points, window.observations, TestIntrinsics());
  std::printf("[local_ba] timing: %d free + %d fixed keyframes, %zu points, %zu observations: cpu %.1f ms (wall %.1f ms), "
              "%d iterations, rmse %.3f -> %.3f px\n",
              result.num_free_keyframes, result.num_fixed_keyframes, points.size(), window.observations.size(),
              result.cpu_ms, result.time_ms, result.num_iterations, result.initial_rmse_px, result.final_rmse_px);
  const std::set<int> reported(result.outlier_observations.begin(), result.outlier_observations.end());
  EXPECT_LT(result.final_rmse_px, 1.02 * TruthRmse(window, reported));
  if (test::TimingAssertsEnabled()) { EXPECT_LT(result.cpu_ms, 1000.0); }  // generous: shared machine; read the printed figure
}

}  // namespace
}  // namespace voom
