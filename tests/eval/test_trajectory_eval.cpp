// ATE / RPE: conformance with the TUM benchmark tools on the fr1_xyz fixture (numbers
// printed by evaluate_ate.py / evaluate_rpe.py, see shared/data/README.md), and
// properties with exactly known answers on synthetic trajectories.
#include <cmath>
#include <filesystem>
#include <fstream>
#include <random>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "support/test_support.h"
#include "voom/core/error.h"
#include "voom/eval/trajectory_eval.h"
#include "voom/io/trajectory.h"

namespace voom {
namespace {

using nlohmann::json;
namespace fs = std::filesystem;

constexpr char kFixtures[] = "eval_fixtures";
constexpr char kGtName[] = "freiburg1_xyz-groundtruth.txt";
constexpr char kEstName[] = "freiburg1_xyz-rgbdslam.txt";

// A smooth hand-held-like motion: a wobbling helix with a turning, nodding camera.
std::vector<StampedPose> SyntheticTrajectory(double rate_hz, double duration_s, double t0 = 1000.0) {
  std::vector<StampedPose> poses;
  const int n = static_cast<int>(std::round(duration_s * rate_hz)) + 1;
  for (int k = 0; k < n; ++k) {
    const double t = k / rate_hz;
    const Eigen::Vector3d position(0.8 * std::cos(0.5 * t), 0.6 * std::sin(0.7 * t), 0.1 * t + 0.05 * std::sin(2 * t));
    const Eigen::Quaterniond q = Eigen::AngleAxisd(0.4 * t, Eigen::Vector3d::UnitZ()) *
                                 Eigen::AngleAxisd(0.3 * std::sin(t), Eigen::Vector3d::UnitX()) *
                                 Eigen::AngleAxisd(0.2 * std::cos(1.3 * t), Eigen::Vector3d::UnitY());
    poses.push_back({t0 + t, Rigid3(q, position)});
  }
  return poses;
}

// est = world transform applied to gt: x_est = s R x_gt + t, orientation R R_gt.
std::vector<StampedPose> TransformTrajectory(const std::vector<StampedPose>& gt, const Eigen::Quaterniond& rotation,
                                             const Eigen::Vector3d& translation, double scale) {
  std::vector<StampedPose> out;
  for (const auto& p : gt) {
    out.push_back({p.timestamp, Rigid3(rotation * p.world_from_cam.rotation(),
                                       scale * (rotation * p.world_from_cam.translation()) + translation)});
  }
  return out;
}

json RunEvalJson(const std::string& args, int* exit_code = nullptr) {
  const auto result = test::RunVoom("eval " + args + " --json");
  if (exit_code) *exit_code = result.exit_code;
  EXPECT_EQ(result.exit_code, 0) << result.output;
  try {
    return json::parse(result.output);
  } catch (const json::exception& e) {
    ADD_FAILURE() << "not JSON: " << e.what() << "\n" << result.output;
    return json();
  }
}

// ---------------------------------------------------------------------------------------
// Conformance with the TUM scripts.

TEST(TumConformance, AteMatchesEvaluateAte) {
  VOOM_REQUIRE_DATA(kFixtures);
  const std::string dir = test::DataPath(kFixtures);
  const auto gt = ReadTumTrajectory(dir + "/" + kGtName);
  const auto est = ReadTumTrajectory(dir + "/" + kEstName);
  const AteResult ate = ComputeAte(gt, est);
  EXPECT_EQ(ate.stats.count, 786u);
  EXPECT_NEAR(ate.stats.rmse, 0.013473, 1e-6);
  EXPECT_NEAR(ate.stats.mean, 0.012029, 1e-6);
  EXPECT_NEAR(ate.stats.median, 0.011176, 1e-6);
  EXPECT_DOUBLE_EQ(ate.gt_from_est.scale, 1.0);
  EXPECT_NEAR(ate.gt_from_est.rotation.determinant(), 1.0, 1e-12);
  ASSERT_EQ(ate.pairs.size(), 786u);
  for (size_t k = 1; k < ate.pairs.size(); ++k) EXPECT_LT(ate.pairs[k - 1].gt_time, ate.pairs[k].gt_time);
  for (const auto& p : ate.pairs) EXPECT_LT(std::abs(p.gt_time - p.est_time), 0.02);
}

TEST(TumConformance, RpeMatchesEvaluateRpeFixedDelta1s) {
  VOOM_REQUIRE_DATA(kFixtures);
  const std::string dir = test::DataPath(kFixtures);
  const auto gt = ReadTumTrajectory(dir + "/" + kGtName);
  const auto est = ReadTumTrajectory(dir + "/" + kEstName);
  const RpeResult rpe = ComputeRpe(gt, est, ParseRpeDelta("1s"));
  EXPECT_EQ(rpe.trans.count, 753u);
  EXPECT_EQ(rpe.rot_deg.count, 753u);
  EXPECT_NEAR(rpe.trans.rmse, 0.021217, 1e-6);
  EXPECT_NEAR(rpe.rot_deg.rmse, 0.934480, 1e-4);
  // Each pair spans about one second of the estimate.
  for (const auto& p : rpe.pairs) EXPECT_NEAR(p.est_time_1 - p.est_time_0, 1.0, 0.05);
}

TEST(TumConformance, CliJsonReproducesBothScripts) {
  VOOM_REQUIRE_DATA(kFixtures);
  const std::string dir = test::DataPath(kFixtures);
  const json j = RunEvalJson("--groundtruth '" + dir + "/" + kGtName + "' --estimate '" + dir + "/" + kEstName + "'");
  ASSERT_TRUE(j.is_object());
  EXPECT_EQ(j.at("align"), "se3");
  const json& ate = j.at("ate");
  EXPECT_EQ(ate.at("pairs").get<int>(), 786);
  EXPECT_NEAR(ate.at("rmse").get<double>(), 0.013473, 1e-6);
  EXPECT_NEAR(ate.at("mean").get<double>(), 0.012029, 1e-6);
  EXPECT_NEAR(ate.at("median").get<double>(), 0.011176, 1e-6);
  for (const char* key : {"std", "min", "max"}) EXPECT_TRUE(ate.contains(key)) << key;
  EXPECT_LE(ate.at("min").get<double>(), ate.at("median").get<double>());
  EXPECT_LE(ate.at("median").get<double>(), ate.at("max").get<double>());
  const json& rpe = j.at("rpe");
  EXPECT_EQ(rpe.at("pairs").get<int>(), 753);
  EXPECT_DOUBLE_EQ(rpe.at("delta").get<double>(), 1.0);
  EXPECT_EQ(rpe.at("unit"), "s");
  EXPECT_NEAR(rpe.at("trans_rmse").get<double>(), 0.021217, 1e-6);
  EXPECT_NEAR(rpe.at("rot_rmse_deg").get<double>(), 0.934480, 1e-4);
}

TEST(TumConformance, CliTextNamesTheScriptsQuantities) {
  VOOM_REQUIRE_DATA(kFixtures);
  const std::string dir = test::DataPath(kFixtures);
  const auto r = test::RunVoom("eval --groundtruth '" + dir + "/" + kGtName + "' --estimate '" + dir + "/" + kEstName +
                               "'");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("compared_pose_pairs 786 pairs"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("absolute_translational_error.rmse   0.013473 m"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("compared_pose_pairs 753 pairs"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("translational_error.rmse   0.021217 m"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("rotational_error.rmse      0.934480 deg"), std::string::npos) << r.output;
}

// ---------------------------------------------------------------------------------------
// Properties.

TEST(Ate, RigidlyTransformedTrajectoryHasZeroErrorUnderSe3) {
  const auto gt = SyntheticTrajectory(30, 8);
  const Eigen::Quaterniond rotation(Eigen::AngleAxisd(1.1, Eigen::Vector3d(0.3, -0.5, 0.8).normalized()));
  const auto est = TransformTrajectory(gt, rotation, Eigen::Vector3d(2.0, -1.0, 0.5), 1.0);
  const AteResult ate = ComputeAte(gt, est);
  EXPECT_EQ(ate.stats.count, gt.size());
  EXPECT_LT(ate.stats.rmse, 1e-9);
  EXPECT_LT(ate.stats.max, 1e-9);
  // The alignment recovered is the inverse of the applied transform.
  EXPECT_LT((ate.gt_from_est.rotation - rotation.conjugate().toRotationMatrix()).norm(), 1e-9);
  const RpeResult rpe = ComputeRpe(gt, est);
  EXPECT_LT(rpe.trans.max, 1e-9);
  EXPECT_LT(rpe.rot_deg.max, 1e-4);  // arccos of a trace near 3 resolves ~1e-6 deg
}

TEST(Ate, ScaledTrajectoryNeedsSim3) {
  const auto gt = SyntheticTrajectory(30, 8);
  const Eigen::Quaterniond rotation(Eigen::AngleAxisd(-0.7, Eigen::Vector3d(1, 2, 3).normalized()));
  const double scale = 2.5;
  const auto est = TransformTrajectory(gt, rotation, Eigen::Vector3d(-0.3, 0.4, 1.2), scale);
  AteOptions sim3;
  sim3.align = AlignmentMode::kSim3;
  const AteResult ate_sim3 = ComputeAte(gt, est, sim3);
  EXPECT_LT(ate_sim3.stats.rmse, 1e-9);
  EXPECT_NEAR(ate_sim3.gt_from_est.scale, 1.0 / scale, 1e-12);
  const AteResult ate_se3 = ComputeAte(gt, est);
  EXPECT_GT(ate_se3.stats.rmse, 0.1);  // a rigid alignment cannot undo the scale
}

TEST(Ate, CliSim3OnScaledTrajectoryGivesZeroAteAndRpe) {
  const std::string dir = test::TempDir("sim3");
  const auto gt = SyntheticTrajectory(30, 8);
  const auto est = TransformTrajectory(gt, Eigen::Quaterniond(Eigen::AngleAxisd(0.9, Eigen::Vector3d::UnitY())),
                                       Eigen::Vector3d(1, 2, 3), 0.4);
  WriteTumTrajectory(dir + "/gt.txt", gt);
  WriteTumTrajectory(dir + "/est.txt", est);
  const std::string files = "--groundtruth '" + dir + "/gt.txt' --estimate '" + dir + "/est.txt'";
  const json j = RunEvalJson(files + " --align sim3");
  EXPECT_EQ(j.at("align"), "sim3");
  // Files hold 9 significant digits, so "zero" is ~1e-8 m.
  EXPECT_LT(j.at("ate").at("rmse").get<double>(), 1e-6);
  EXPECT_NEAR(j.at("ate").at("scale").get<double>(), 2.5, 1e-6);
  EXPECT_LT(j.at("rpe").at("trans_rmse").get<double>(), 1e-6);
  EXPECT_LT(j.at("rpe").at("rot_rmse_deg").get<double>(), 1e-3);
  const json se3 = RunEvalJson(files + " --align se3");
  EXPECT_GT(se3.at("ate").at("rmse").get<double>(), 0.1);
  EXPECT_GT(se3.at("rpe").at("trans_rmse").get<double>(), 0.01);
}

TEST(Ate, KnownOffsetGivesExactRmse) {
  // Stop-and-go motion: every position is visited twice in a row. The estimate is off by
  // +d then -d at each stop, so the offsets cancel in the centroid and in the
  // cross-covariance: the best alignment is the identity and every error is |d|.
  const Eigen::Vector3d d(0.03, -0.04, 0.012);  // |d| = 0.0514...
  std::vector<StampedPose> gt, est;
  const auto path = SyntheticTrajectory(10, 6);
  for (size_t k = 0; k < path.size(); ++k) {
    for (int twice = 0; twice < 2; ++twice) {
      const double t = 100.0 + 0.05 * static_cast<double>(2 * k + twice);
      const Rigid3& pose = path[k].world_from_cam;
      gt.push_back({t, pose});
      est.push_back({t + 0.004, Rigid3(pose.rotation(), pose.translation() + (twice ? -d : d))});
    }
  }
  const AteResult ate = ComputeAte(gt, est);
  EXPECT_EQ(ate.stats.count, gt.size());
  EXPECT_NEAR(ate.stats.rmse, d.norm(), 1e-12);
  EXPECT_NEAR(ate.stats.mean, d.norm(), 1e-12);
  EXPECT_NEAR(ate.stats.median, d.norm(), 1e-12);
  EXPECT_NEAR(ate.stats.std, 0.0, 1e-12);
  EXPECT_LT((ate.gt_from_est.rotation - Eigen::Matrix3d::Identity()).norm(), 1e-12);
}

TEST(Ate, ErrorStatsFollowNumpy) {
  const ErrorStats s = ComputeErrorStats({3, 1, 4, 1, 5, 9});
  EXPECT_EQ(s.count, 6u);
  EXPECT_DOUBLE_EQ(s.mean, 23.0 / 6.0);
  EXPECT_DOUBLE_EQ(s.median, 3.5);  // mean of the two middle values
  EXPECT_DOUBLE_EQ(s.min, 1);
  EXPECT_DOUBLE_EQ(s.max, 9);
  EXPECT_NEAR(s.rmse, std::sqrt(133.0 / 6.0), 1e-15);
  // Population standard deviation (ddof = 0).
  EXPECT_NEAR(s.std, std::sqrt(133.0 / 6.0 - (23.0 / 6.0) * (23.0 / 6.0)), 1e-12);
  EXPECT_DOUBLE_EQ(ComputeErrorStats({2, 7, 4}).median, 4);
}

// Constant-velocity motion without rotation: the estimate moves with velocity v + w, so
// every relative translation over delta seconds is off by exactly w * delta.
TEST(Rpe, KnownVelocityErrorAndFramesVersusSeconds) {
  const double rate = 20;  // 121 poses over 6 s
  const Eigen::Vector3d v(0.3, 0.1, -0.2), w(0.02, 0.0, -0.01);
  std::vector<StampedPose> gt, est;
  for (int k = 0; k <= 120; ++k) {
    const double t = k / rate;
    gt.push_back({50.0 + t, Rigid3(Eigen::Quaterniond::Identity(), v * t)});
    est.push_back({50.0 + t, Rigid3(Eigen::Quaterniond::Identity(), (v + w) * t)});
  }
  const RpeResult by_seconds = ComputeRpe(gt, est, ParseRpeDelta("1s"));
  const RpeResult by_frames = ComputeRpe(gt, est, ParseRpeDelta("20f"));
  // j = i + 20 for i = 0..100, and the script drops the pair whose j is the last pose.
  EXPECT_EQ(by_seconds.pairs.size(), 100u);
  ASSERT_EQ(by_frames.pairs.size(), 100u);
  EXPECT_NEAR(by_seconds.trans.rmse, w.norm() * 1.0, 1e-9);
  EXPECT_NEAR(by_seconds.trans.std, 0.0, 1e-9);
  EXPECT_NEAR(by_seconds.rot_deg.max, 0.0, 1e-4);
  for (size_t k = 0; k < by_frames.pairs.size(); ++k) {
    EXPECT_DOUBLE_EQ(by_frames.pairs[k].est_time_0, by_seconds.pairs[k].est_time_0);
    EXPECT_DOUBLE_EQ(by_frames.pairs[k].est_time_1, by_seconds.pairs[k].est_time_1);
  }
  // 10 frames at 20 Hz is half a second: half the error, ten more pairs.
  const RpeResult ten_frames = ComputeRpe(gt, est, ParseRpeDelta("10f"));
  EXPECT_EQ(ten_frames.pairs.size(), 110u);
  EXPECT_NEAR(ten_frames.trans.rmse, w.norm() * 0.5, 1e-9);
  EXPECT_EQ(ten_frames.options.unit, DeltaUnit::kFrames);
}

// A camera turning about z at the wrong rate: every relative rotation over delta is off
// by (omega_est - omega_gt) * delta, with no translational error.
TEST(Rpe, KnownAngularRateError) {
  const double omega_gt = 0.5, omega_est = 0.52;  // rad/s
  std::vector<StampedPose> gt, est;
  for (int k = 0; k <= 90; ++k) {
    const double t = k / 30.0;
    gt.push_back({t, Rigid3(Eigen::Quaterniond(Eigen::AngleAxisd(omega_gt * t, Eigen::Vector3d::UnitZ())),
                            Eigen::Vector3d::Zero())});
    est.push_back({t, Rigid3(Eigen::Quaterniond(Eigen::AngleAxisd(omega_est * t, Eigen::Vector3d::UnitZ())),
                             Eigen::Vector3d::Zero())});
  }
  const RpeResult rpe = ComputeRpe(gt, est, ParseRpeDelta("1s"));
  EXPECT_EQ(rpe.pairs.size(), 91u - 31u);
  EXPECT_NEAR(rpe.rot_deg.rmse, 0.02 * 180.0 / M_PI, 1e-6);
  EXPECT_NEAR(rpe.trans.max, 0.0, 1e-12);
}

TEST(Rpe, ParseDelta) {
  EXPECT_EQ(ParseRpeDelta("1s").unit, DeltaUnit::kSeconds);
  EXPECT_DOUBLE_EQ(ParseRpeDelta("1.5s").delta, 1.5);
  EXPECT_EQ(ParseRpeDelta("2").unit, DeltaUnit::kSeconds);
  EXPECT_EQ(ParseRpeDelta("10f").unit, DeltaUnit::kFrames);
  EXPECT_DOUBLE_EQ(ParseRpeDelta("10f").delta, 10);
  EXPECT_EQ(ParseRpeDelta("0.5m").unit, DeltaUnit::kMeters);
  EXPECT_EQ(ParseRpeDelta("5deg").unit, DeltaUnit::kDegrees);
  EXPECT_THROW(ParseRpeDelta("1x"), InputError);
  EXPECT_THROW(ParseRpeDelta("-1s"), InputError);
  EXPECT_THROW(ParseRpeDelta("s"), InputError);
  EXPECT_THROW(ParseRpeDelta("0f"), InputError);
}

TEST(Rpe, FindClosestIndexIsTheScriptsBinarySearch) {
  const std::vector<double> l = {0.0, 1.0, 2.0, 3.0, 10.0};
  EXPECT_EQ(FindClosestIndex(l, -5), 0u);
  EXPECT_EQ(FindClosestIndex(l, 2.4), 2u);
  EXPECT_EQ(FindClosestIndex(l, 2.6), 3u);
  EXPECT_EQ(FindClosestIndex(l, 3.0), 3u);
  EXPECT_EQ(FindClosestIndex(l, 6.0), 3u);
  EXPECT_EQ(FindClosestIndex(l, 7.0), 4u);
  EXPECT_EQ(FindClosestIndex(l, 99), 4u);
  // A tie keeps the first element visited: the middle (index 2) is seen before index 1.
  EXPECT_EQ(FindClosestIndex(l, 1.5), 2u);
  EXPECT_EQ(FindClosestIndex({5.0}, 1.0), 0u);
}

TEST(Rpe, DeltaLongerThanTrajectoryIsAnError) {
  const auto gt = SyntheticTrajectory(30, 2);
  EXPECT_THROW(ComputeRpe(gt, gt, ParseRpeDelta("5s")), InputError);
}

// ---------------------------------------------------------------------------------------
// Association.

TEST(Association, GreedyByDifferenceLikeAssociatePy) {
  // 1.018 is nearer to 1.03 than to 1.00, but 1.024 is nearer still to 1.03 and is taken
  // first (smallest difference), leaving 1.018 to 1.00.
  const Rigid3 id;
  std::vector<StampedPose> gt = {{1.00, id}, {1.03, id}, {2.00, id}, {3.00, id}};
  std::vector<StampedPose> est = {{1.018, id}, {1.024, id}, {2.019, id}, {3.021, id}, {5.0, id}};
  for (size_t k = 0; k < gt.size(); ++k) gt[k].world_from_cam = Rigid3(Eigen::Quaterniond::Identity(), Eigen::Vector3d(k, k * k, 1));
  for (size_t k = 0; k < est.size(); ++k) est[k].world_from_cam = gt[std::min<size_t>(k, 3)].world_from_cam;
  const AteResult ate = ComputeAte(gt, est);
  ASSERT_EQ(ate.pairs.size(), 3u);  // 3.021 is 0.021 away: beyond max_dt
  EXPECT_DOUBLE_EQ(ate.pairs[0].gt_time, 1.00);
  EXPECT_DOUBLE_EQ(ate.pairs[0].est_time, 1.018);
  EXPECT_DOUBLE_EQ(ate.pairs[1].gt_time, 1.03);
  EXPECT_DOUBLE_EQ(ate.pairs[1].est_time, 1.024);
  EXPECT_DOUBLE_EQ(ate.pairs[2].gt_time, 2.00);
  EXPECT_DOUBLE_EQ(ate.pairs[2].est_time, 2.019);
  AteOptions wide;
  wide.max_dt = 0.03;
  EXPECT_EQ(ComputeAte(gt, est, wide).pairs.size(), 4u);
}

TEST(Association, RepeatedTimestampKeepsTheLastLine) {
  // As the scripts' dicts do: the later line of a repeated stamp replaces the earlier one.
  auto gt = SyntheticTrajectory(10, 3);
  auto est = gt;
  est.insert(est.begin() + 5, StampedPose{est[5].timestamp, Rigid3(Eigen::Quaterniond::Identity(), Eigen::Vector3d(9, 9, 9))});
  const AteResult ate = ComputeAte(gt, est);
  EXPECT_EQ(ate.stats.count, gt.size());
  EXPECT_LT(ate.stats.max, 1e-9);
}

TEST(Association, NoOverlapIsAnError) {
  const auto gt = SyntheticTrajectory(30, 3, 1000.0);
  const auto est = SyntheticTrajectory(30, 3, 2000.0);
  EXPECT_THROW(ComputeAte(gt, est), InputError);
  EXPECT_THROW(ComputeRpe(gt, est), InputError);
  // 10 Hz, shifted by 25 ms: every stamp is at least 25 ms from the other list, beyond
  // the default 20 ms, but within a 30 ms window.
  const auto gt10 = SyntheticTrajectory(10, 3, 0.0);
  const auto est10 = SyntheticTrajectory(10, 3, 0.025);
  EXPECT_THROW(ComputeAte(gt10, est10), InputError);
  AteOptions wide;
  wide.max_dt = 0.03;
  EXPECT_EQ(ComputeAte(gt10, est10, wide).stats.count, gt10.size());
}

TEST(Association, OffsetShiftsTheEstimateStamps) {
  const auto gt = SyntheticTrajectory(10, 3, 0.0);
  const auto est = SyntheticTrajectory(10, 3, 0.5);
  AteOptions options;
  options.offset = -0.5;
  EXPECT_EQ(ComputeAte(gt, est, options).stats.count, gt.size());
  EXPECT_LT(ComputeAte(gt, est, options).stats.rmse, 1e-9);
}

// ---------------------------------------------------------------------------------------
// CLI errors.

TEST(EvalCli, BadInputGivesMessageAndNonZeroExit) {
  const std::string dir = test::TempDir("bad");
  const auto gt = SyntheticTrajectory(30, 3, 1000.0);
  WriteTumTrajectory(dir + "/gt.txt", gt);
  WriteTumTrajectory(dir + "/far.txt", SyntheticTrajectory(30, 3, 5000.0));
  {
    std::ofstream bad(dir + "/bad.txt");
    bad << "# comment\n1000.0 1 2 3 0 0 0 1\n1000.1 1 2 oops 0 0 0 1\n";
  }
  auto r = test::RunVoom("eval --groundtruth '" + dir + "/gt.txt' --estimate '" + dir + "/missing.txt'");
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.output.find("missing.txt"), std::string::npos) << r.output;

  r = test::RunVoom("eval --groundtruth '" + dir + "/gt.txt' --estimate '" + dir + "/bad.txt'");
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.output.find("bad.txt:3"), std::string::npos) << r.output;

  r = test::RunVoom("eval --groundtruth '" + dir + "/gt.txt' --estimate '" + dir + "/far.txt'");
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.output.find("timestamp"), std::string::npos) << r.output;

  r = test::RunVoom("eval --groundtruth '" + dir + "/gt.txt' --estimate '" + dir + "/gt.txt' --align affine");
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.output.find("affine"), std::string::npos) << r.output;

  r = test::RunVoom("eval --groundtruth '" + dir + "/gt.txt' --estimate '" + dir + "/gt.txt' --rpe-delta 3q");
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.output.find("3q"), std::string::npos) << r.output;

  r = test::RunVoom("eval --groundtruth '" + dir + "/gt.txt'");
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.output.find("--estimate"), std::string::npos) << r.output;

  r = test::RunVoom("eval");
  EXPECT_NE(r.exit_code, 0);
}

TEST(EvalCli, NoRpeAndFramesDelta) {
  const std::string dir = test::TempDir("flags");
  const auto gt = SyntheticTrajectory(30, 4);
  WriteTumTrajectory(dir + "/gt.txt", gt);
  const std::string files = "--groundtruth '" + dir + "/gt.txt' --estimate '" + dir + "/gt.txt'";
  const json no_rpe = RunEvalJson(files + " --no-rpe");
  EXPECT_TRUE(no_rpe.contains("ate"));
  EXPECT_FALSE(no_rpe.contains("rpe"));
  const json frames = RunEvalJson(files + " --rpe-delta 30f");
  EXPECT_EQ(frames.at("rpe").at("unit"), "f");
  EXPECT_DOUBLE_EQ(frames.at("rpe").at("delta").get<double>(), 30);
  EXPECT_EQ(frames.at("rpe").at("pairs").get<int>(), static_cast<int>(gt.size()) - 31);
}


// ---------------------------------------------------------------------------------------
// The error several runs share.

// K runs of one trajectory: a common error pattern c(t) plus each run's own independent noise
// (sigma per axis), each run in its own world frame.
struct SharedErrorCase {
  std::vector<StampedPose> gt, common_only;
  std::vector<std::vector<StampedPose>> runs;
};
SharedErrorCase MakeSharedErrorCase(size_t runs, double sigma) {
  SharedErrorCase c;
  c.gt = SyntheticTrajectory(30, 10);
  std::mt19937 rng(7);
  std::normal_distribution<double> noise(0.0, sigma);
  auto with_error = [&](bool own, size_t k) {
    std::vector<StampedPose> est;
    for (const auto& p : c.gt) {
      const double t = p.timestamp - c.gt.front().timestamp;
      Eigen::Vector3d e(0.008 * std::sin(1.3 * t), 0.006 * std::cos(0.9 * t), 0.004 * std::sin(2.1 * t + 1));
      if (own) e += Eigen::Vector3d(noise(rng), noise(rng), noise(rng));
      est.push_back({p.timestamp + 0.003, Rigid3(p.world_from_cam.rotation(), p.world_from_cam.translation() + e)});
    }
    const Eigen::Quaterniond rotation(Eigen::AngleAxisd(0.3 + 0.5 * double(k), Eigen::Vector3d(1, -2, 0.5 + double(k)).normalized()));
    return TransformTrajectory(est, rotation, Eigen::Vector3d(0.1 * double(k), -1.0, 2.0), 1.0);
  };
  c.common_only = with_error(false, 0);
  for (size_t k = 0; k < runs; ++k) c.runs.push_back(with_error(true, k + 1));
  return c;
}

TEST(SharedError, SplitsACommonPatternFromEachRunsOwnNoise) {
  const double sigma = 0.004;
  const SharedErrorCase c = MakeSharedErrorCase(8, sigma);
  // What the runs share: the ATE of the common pattern alone (after its own alignment).
  const double common = ComputeAte(c.gt, c.common_only).stats.rmse;
  ASSERT_GT(common, 0.004);
  const SharedErrorResult r = ComputeSharedError(c.gt, c.runs);
  EXPECT_EQ(r.runs, 8u);
  EXPECT_EQ(r.stamps, c.gt.size());
  EXPECT_NEAR(r.shared_rmse, common, 0.05 * common);
  // A run's own error: sigma per axis (the alignment takes 6 of the 3N degrees of freedom).
  EXPECT_NEAR(r.own_rmse, std::sqrt(3.0) * sigma, 0.05 * std::sqrt(3.0) * sigma);
  ASSERT_EQ(r.run_rmse.size(), 8u);
  for (size_t k = 0; k < r.run_rmse.size(); ++k) {
    EXPECT_NEAR(r.run_rmse[k], ComputeAte(c.gt, c.runs[k]).stats.rmse, 1e-12);
    // ATE^2 ~ shared^2 + own^2.
    EXPECT_NEAR(r.run_rmse[k], std::hypot(r.shared_rmse, r.own_rmse), 0.1 * r.run_rmse[k]);
  }
}

TEST(SharedError, IdenticalRunsShareAllTheirErrorAndIndependentOnesNone) {
  const SharedErrorCase c = MakeSharedErrorCase(3, 0.004);
  const SharedErrorResult same = ComputeSharedError(c.gt, {c.common_only, c.common_only, c.common_only});
  EXPECT_NEAR(same.shared_rmse, ComputeAte(c.gt, c.common_only).stats.rmse, 1e-12);
  EXPECT_NEAR(same.own_rmse, 0.0, 1e-12);
  // Pure noise about the truth: nothing shared beyond what 3 runs' average leaves by chance.
  std::mt19937 rng(11);
  std::normal_distribution<double> noise(0.0, 0.005);
  std::vector<std::vector<StampedPose>> independent(6);
  for (auto& run : independent)
    for (const auto& p : c.gt)
      run.push_back({p.timestamp, Rigid3(p.world_from_cam.rotation(),
                                         p.world_from_cam.translation() + Eigen::Vector3d(noise(rng), noise(rng), noise(rng)))});
  const SharedErrorResult none = ComputeSharedError(c.gt, independent);
  EXPECT_LT(none.shared_rmse, 0.15 * none.own_rmse);
  EXPECT_NEAR(none.own_rmse, std::sqrt(3.0) * 0.005, 0.05 * std::sqrt(3.0) * 0.005);
}

TEST(SharedError, OnlyTheStampsEveryRunHasCountAndBadInputIsAnError) {
  SharedErrorCase c = MakeSharedErrorCase(3, 0.002);
  c.runs[1].erase(c.runs[1].begin(), c.runs[1].begin() + 50);  // the second run starts later
  const SharedErrorResult r = ComputeSharedError(c.gt, c.runs);
  EXPECT_EQ(r.stamps, c.gt.size() - 50);
  EXPECT_THROW(ComputeSharedError(c.gt, {c.runs[0]}), InputError);
  std::vector<StampedPose> elsewhere = c.runs[2];
  for (auto& p : elsewhere) p.timestamp += 1000;  // another sequence's stamps
  EXPECT_THROW(ComputeSharedError(c.gt, {c.runs[0], elsewhere}), InputError);
}

TEST(EvalCli, SeveralEstimatesReportEachRunAndTheSharedError) {
  const std::string dir = test::TempDir("shared");
  const SharedErrorCase c = MakeSharedErrorCase(3, 0.003);
  WriteTumTrajectory(dir + "/gt.txt", c.gt);
  std::string estimates;
  for (size_t k = 0; k < c.runs.size(); ++k) {
    WriteTumTrajectory(dir + "/run" + std::to_string(k) + ".txt", c.runs[k]);
    estimates += " '" + dir + "/run" + std::to_string(k) + ".txt'";
  }
  const std::string args = "--groundtruth '" + dir + "/gt.txt' --estimate" + estimates + " --no-rpe";
  const json j = RunEvalJson(args);
  ASSERT_EQ(j.at("runs").size(), 3u);
  const SharedErrorResult expected = ComputeSharedError(c.gt, c.runs);
  for (size_t k = 0; k < 3; ++k) {
    EXPECT_EQ(j.at("runs")[k].at("estimate"), dir + "/run" + std::to_string(k) + ".txt");
    EXPECT_NEAR(j.at("runs")[k].at("ate").at("rmse").get<double>(), expected.run_rmse[k], 1e-6);  // 9 digits in the files
  }
  EXPECT_NEAR(j.at("shared").at("shared_rmse").get<double>(), expected.shared_rmse, 1e-6);
  EXPECT_NEAR(j.at("shared").at("own_rmse").get<double>(), expected.own_rmse, 1e-6);
  EXPECT_EQ(j.at("shared").at("stamps").get<size_t>(), c.gt.size());
  const auto text = test::RunVoom("eval " + args);
  EXPECT_EQ(text.exit_code, 0) << text.output;
  EXPECT_NE(text.output.find("shared_rmse"), std::string::npos) << text.output;
  EXPECT_NE(text.output.find("run 3: "), std::string::npos) << text.output;
  // One estimate only where one alignment is meant.
  const auto objects = test::RunVoom("eval " + args + " --objects-gt '" + dir + "/a.json' --objects '" + dir + "/b.json'");
  EXPECT_NE(objects.exit_code, 0);
  EXPECT_NE(objects.output.find("one --estimate"), std::string::npos) << objects.output;
}

}  // namespace
}  // namespace voom
