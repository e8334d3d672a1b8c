// The object coupling itself, end to end: on the synthetic revisit with texture loss
// (`voom synth --preset revisit --texture-loss`), point tracking alone is starved when the
// camera is back at the desk (the room and the table fade to flat colour, only the objects keep
// their texture), so it keeps the drift of the walls. Object-guided odometry (O) must find the
// old desk points again through the associated objects and remove that drift, and so must the
// default (F), through mapping's object-guided fusion. On the plain revisit, objects in mapping
// alone (M) must correct the drift.
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <regex>
#include <iterator>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "support/test_support.h"
#include "voom/eval/trajectory_eval.h"
#include "voom/io/trajectory.h"

namespace voom {
namespace {

namespace fs = std::filesystem;
using test::RunCommand;
using test::RunVoom;
using test::VoomBinary;
using test::TempDir;

// RMSE (m) of the camera positions at the end of the revisit (t >= 21 s, back on the first
// loop's views) once the estimate is aligned to the ground truth on the first 4 s alone: the
// drift the camera still has when it is back where it started (as bench/synth_revisit.sh).
double RevisitError(const std::string& groundtruth_path, const std::string& estimate_path) {
  const std::vector<StampedPose> groundtruth = ReadTumTrajectory(groundtruth_path);
  const std::vector<StampedPose> estimate = ReadTumTrajectory(estimate_path);
  EXPECT_FALSE(groundtruth.empty());
  EXPECT_FALSE(estimate.empty());
  if (groundtruth.empty() || estimate.empty()) return 1e9;
  std::vector<double> gt_times;
  for (const StampedPose& pose : groundtruth) gt_times.push_back(pose.timestamp);
  const double start = groundtruth.front().timestamp;
  std::vector<Eigen::Vector3d> first_est, first_gt, end_est, end_gt;
  for (const StampedPose& pose : estimate) {
    const StampedPose& truth = groundtruth[FindClosestIndex(gt_times, pose.timestamp)];
    if (std::abs(truth.timestamp - pose.timestamp) > 0.02) continue;
    const double t = pose.timestamp - start;
    if (t < 4.0) {
      first_est.push_back(pose.world_from_cam.translation());
      first_gt.push_back(truth.world_from_cam.translation());
    } else if (t >= 21.0) {
      end_est.push_back(pose.world_from_cam.translation());
      end_gt.push_back(truth.world_from_cam.translation());
    }
  }
  EXPECT_GT(first_est.size(), 60u);
  EXPECT_GT(end_est.size(), 60u);
  const Sim3Alignment gt_from_est = AlignPositions(first_est, first_gt, AlignmentMode::kSE3);
  double sum = 0.0;
  for (size_t i = 0; i < end_est.size(); ++i) sum += (gt_from_est.Apply(end_est[i]) - end_gt[i]).squaredNorm();
  return end_est.empty() ? 1e9 : std::sqrt(sum / double(end_est.size()));
}

nlohmann::json ReadJson(const std::string& path) {
  std::ifstream in(path);
  return nlohmann::json::parse(in);
}

std::string FileText(const std::string& path) {
  std::ifstream in(path);
  return std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}

// A fresh `voom synth --preset revisit` at 320 x 240 (the generator and the runs take about a
// minute; the full-size sequence behaves the same: README, the synthetic revisit ablation).
std::string MakeRevisit(const std::string& name, const std::string& synth_flags) {
  const std::string seq =
      (fs::path(test::BinaryDir()) / "test_tmp" / (name + "_" + std::to_string(::getpid()))).string();
  fs::remove_all(seq);
  const auto synth = RunVoom("synth --out " + seq + " --preset revisit --width 320 --height 240 " + synth_flags);
  EXPECT_EQ(synth.exit_code, 0) << synth.output;
  return synth.exit_code == 0 ? seq : std::string();
}

// O's way back to the old map (stats.json "guided"): guided matches of points far older than the
// local map (median age >= 10 keyframes) or a snap onto the objects' old points' pose.
void ExpectOldPointsReachedThroughObjects(const nlohmann::json& guided) {
  EXPECT_GT(guided["matches"].get<int>(), 0) << guided.dump();
  EXPECT_TRUE(guided["snaps"].get<int>() >= 1 || guided["median_age_keyframes"].get<double>() >= 10) << guided.dump();
}

// `voom run` of `seq` into a new folder with `flags`; the folder, or "" after a failure.
std::string RunOn(const std::string& seq, const std::string& label, const std::string& flags) {
  const std::string out = TempDir(label);
  const auto r = RunVoom("run --sequence " + seq + " --out " + out + " " + flags);
  EXPECT_EQ(r.exit_code, 0) << r.output;
  return r.exit_code == 0 ? out : std::string();
}

TEST(RevisitCoupling, ObjectGuidanceRecoversTheOldPointsWhenPointTrackingIsStarved) {
  const std::string seq = MakeRevisit("revisit_starved", "--seed 2 --texture-loss");
  ASSERT_FALSE(seq.empty());
  const std::string points_only = RunOn(seq, "points", "--detections none");
  const std::string odometry = RunOn(seq, "odometry", "--objects odometry");
  const std::string full = RunOn(seq, "full", "");
  // O again with the map's vote on its snaps (Tracking.confirmSnapByMap), its counts logged.
  const std::string voted = TempDir("odometry_voted");
  const auto voted_run = RunCommand("SPDLOG_LEVEL=debug '" + VoomBinary() + "' run --sequence " + seq + " --out " + voted +
                                    " --objects odometry --set Tracking.confirmSnapByMap=1");
  ASSERT_EQ(voted_run.exit_code, 0) << voted_run.output.substr(0, 2000);
  ASSERT_FALSE(points_only.empty() || odometry.empty() || full.empty());

  const double points_error = RevisitError(seq + "/groundtruth.txt", points_only + "/trajectory.txt");
  const double odometry_error = RevisitError(seq + "/groundtruth.txt", odometry + "/trajectory.txt");
  const double full_error = RevisitError(seq + "/groundtruth.txt", full + "/trajectory.txt");
  std::printf("[revisit] error at the end of the revisit: points only %.4f m, objects in odometry %.4f m, "
              "objects full %.4f m\n", points_error, odometry_error, full_error);
  // Measured 0.038 m against 0.0042 m (O) and 0.0040 m (F) (2026-12-18). Points only keeps
  // centimetres of drift; with objects the old desk points pull the camera back to millimetres.
  EXPECT_GT(points_error, 0.015);
  EXPECT_LT(odometry_error, 0.01);
  EXPECT_LT(odometry_error, 0.4 * points_error);
  EXPECT_LT(full_error, 0.01);
  EXPECT_LT(full_error, 0.4 * points_error);

  // In odometry, through the objects' old points (guided matches far older than the local map,
  // or a snap) that survive the pose optimisation.
  const auto odometry_stats = ReadJson(odometry + "/stats.json");
  ExpectOldPointsReachedThroughObjects(odometry_stats["guided"]);
  EXPECT_GE(odometry_stats["guided"]["inliers_after_first_optimisation"].get<int>(),
            odometry_stats["guided"]["matches"].get<int>() / 2);
  EXPECT_EQ(ReadJson(points_only + "/stats.json")["guided"]["matches"].get<int>(), 0);
  // Full: tracking sees the drift in the objects' old points and hands it to mapping, whose
  // object-guided fusion corrects it.
  const auto full_stats = ReadJson(full + "/stats.json");
  EXPECT_GE(full_stats["guided"]["drift_frames"].get<int>(), 1);
  EXPECT_GE(full_stats["object_fusion"]["drift_corrections"].get<int>(), 1);
  EXPECT_GT(full_stats["object_fusion"]["points"].get<int>(), 15);
  // O's snap back onto the old desk (45 mm; measured 2026-12-25) is a real one: the old map
  // around the desk points matches the frame at their pose (114 points) and not at its own (0),
  // so with the map's vote the snap is made all the same and the run does not change.
  const std::regex vote_line(R"(the map \((\d+) points\) matches (\d+) at the objects' pose, (\d+) at the frame's)");
  std::smatch vote;
  ASSERT_TRUE(std::regex_search(voted_run.output, vote, vote_line)) << "no vote on a snap was logged";
  EXPECT_GT(std::stoi(vote[2]), 50);
  EXPECT_LT(std::stoi(vote[3]), 10);
  const auto& guided = odometry_stats["guided"];
  const auto voted_stats = ReadJson(voted + "/stats.json");
  EXPECT_GE(guided["snaps"].get<int>(), 1);
  EXPECT_EQ(guided["snaps_refused"].get<int>(), 0);
  EXPECT_EQ(voted_stats["guided"]["snaps"].get<int>(), guided["snaps"].get<int>());
  EXPECT_EQ(voted_stats["guided"]["snaps_refused"].get<int>(), 0);
  const std::string trajectory = FileText(odometry + "/trajectory.txt");
  EXPECT_FALSE(trajectory.empty());
  EXPECT_EQ(FileText(voted + "/trajectory.txt"), trajectory);
  fs::remove_all(seq);
}

TEST(RevisitCoupling, ObjectGuidedFusionInMappingCorrectsTheDriftOfTheRevisit) {
  // The plain revisit (seed 1, 320 x 240): after ~8 s of walls the recent map has drifted some
  // centimetres from the old desk. With objects in mapping only (M: no guided matching in
  // tracking), the first keyframe back at the desk takes the objects' old points through
  // object-guided fusion, which finds the drift and moves the path since the old map onto it.
  const std::string seq = MakeRevisit("revisit_plain", "--seed 1");
  ASSERT_FALSE(seq.empty());
  const std::string points_only = RunOn(seq, "points", "--objects off");
  const std::string mapping = RunOn(seq, "mapping", "--objects mapping");
  const std::string odometry = RunOn(seq, "odometry", "--objects odometry");
  ASSERT_FALSE(points_only.empty() || mapping.empty() || odometry.empty());
  const double points_error = RevisitError(seq + "/groundtruth.txt", points_only + "/trajectory.txt");
  const double mapping_error = RevisitError(seq + "/groundtruth.txt", mapping + "/trajectory.txt");
  const double odometry_error = RevisitError(seq + "/groundtruth.txt", odometry + "/trajectory.txt");
  std::printf("[revisit] error at the end of the revisit: objects off %.4f m, objects in mapping %.4f m, "
              "objects in odometry %.4f m\n", points_error, mapping_error, odometry_error);
  // Measured 0.051 m against 0.0029 m (M) and 0.0022 m (O, through a snap) (2026-12-17).
  EXPECT_GT(points_error, 0.02);
  EXPECT_LT(mapping_error, 0.2 * points_error);
  EXPECT_LT(odometry_error, 0.2 * points_error);
  // O, without mapping to move the recent map, reaches the old map through the objects' old
  // points, which the local-map search cannot reach: either guided matches of points far older
  // than the local map (the new keyframe holding them links the old keyframes back into it), or,
  // when the old points agree on a pose centimetres from the frame's, a snap onto the old map.
  // Guided matches are only points outside the previous frame's local map; with them the ATE of
  // all frames is 0.0105 against 0.0235 m points only (2026-12-18; guiding every agreeing point
  // gave 0.0247 m, through a snap after a transient of mixed matches).
  const auto odometry_stats = ReadJson(odometry + "/stats.json");
  const auto& guided = odometry_stats["guided"];
  ExpectOldPointsReachedThroughObjects(guided);
  EXPECT_GE(guided["drift_frames"].get<int>(), guided["snaps"].get<int>());
  const auto ate_of = [&](const std::string& run) {
    return ComputeAte(ReadTumTrajectory(seq + "/groundtruth.txt"), ReadTumTrajectory(run + "/trajectory.txt")).stats.rmse;
  };
  EXPECT_LT(ate_of(odometry), ate_of(points_only));
  EXPECT_EQ(odometry_stats["object_fusion"]["drift_corrections"].get<int>(), 0);

  // Through one drift correction of several centimetres, and no guided matching.
  const auto stats = ReadJson(mapping + "/stats.json");
  EXPECT_GE(stats["object_fusion"]["drift_corrections"].get<int>(), 1);
  EXPECT_GT(stats["object_fusion"]["drift_correction_max_mm"].get<double>(), 20.0);
  EXPECT_GT(stats["object_fusion"]["points"].get<int>(), 15);
  // The drift is real: the old map around the desk confirms every correction the desk's points
  // propose (Mapping.confirmCorrectionByOldMap).
  EXPECT_EQ(stats["object_fusion"]["drift_corrections_refused"].get<int>(), 0);
  // The corrected window's copies of the desk merge into the old desk points.
  std::printf("[revisit] objects in mapping: %d points of the corrected windows fused with the old map\n",
              stats["object_fusion"]["corrected_window_fused"].get<int>());
  EXPECT_GT(stats["object_fusion"]["corrected_window_fused"].get<int>(), 15);
  EXPECT_EQ(stats["guided"]["matches"].get<int>(), 0);
  // Objects off: mapped, never touching the points.
  const auto off = ReadJson(points_only + "/stats.json");
  EXPECT_EQ(off["object_fusion"]["keyframes"].get<int>(), 0);
  EXPECT_EQ(off["object_fusion"]["drift_corrections"].get<int>(), 0);
  fs::remove_all(seq);
}

}  // namespace
}  // namespace voom
