// End-to-end tests of `voom run` through the binary: accuracy on synthetic and real
// sequences, the output contract, determinism and bad input.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "support/test_support.h"
#include "voom/io/trajectory.h"
#include "voom/map/map_data.h"

namespace voom {
namespace {

namespace fs = std::filesystem;
using test::RunVoom;
using test::TempDir;

nlohmann::json ReadJson(const std::string& path) {
  std::ifstream in(path);
  return nlohmann::json::parse(in);
}

nlohmann::json Eval(const std::string& args) {
  const auto r = RunVoom("eval " + args + " --json");
  EXPECT_EQ(r.exit_code, 0) << r.output;
  return nlohmann::json::parse(r.output);
}

std::string ReadFile(const std::string& path) {
  std::ifstream in(path);
  return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

// One short synthetic sequence shared by the tests of this file (made once for all their
// processes: under ASan its 90 frames took a minute of CPU in each).
const std::string& SyntheticSequence() {
  static const std::string dir = test::SharedSynthSequence("--preset easy --frames 90 --seed 4");
  return dir;
}

TEST(RunEndToEnd, SyntheticEasyIsAccurateAndOutputsAreConsistent) {
  const std::string seq = SyntheticSequence();
  const std::string out = TempDir("out");
  const auto r = RunVoom("run --sequence " + seq + " --out " + out + " --sequential");
  ASSERT_EQ(r.exit_code, 0) << r.output;

  const auto stats = ReadJson(out + "/stats.json");
  EXPECT_EQ(stats["frames"], 90);
  EXPECT_EQ(stats["lost_frames"], 0);
  const auto trajectory = ReadTumTrajectory(out + "/trajectory.txt");
  EXPECT_EQ(trajectory.size(), 90u);
  // Synthetic depth is exact: the trajectory must be millimetre-accurate (measured ~1 mm).
  const auto ate = Eval("--groundtruth " + seq + "/groundtruth.txt --estimate " + out + "/trajectory.txt --no-rpe");
  EXPECT_LT(ate["ate"]["rmse"].get<double>(), 0.005);
  const auto ate_kf = Eval("--groundtruth " + seq + "/groundtruth.txt --estimate " + out + "/keyframes.txt --no-rpe");
  EXPECT_LT(ate_kf["ate"]["rmse"].get<double>(), 0.005);

  // The map file holds what stats.json reports.
  const MapData map = LoadMapFile(out + "/map.voom");
  EXPECT_EQ(map.keyframes.size(), stats["keyframes"].get<size_t>());
  EXPECT_EQ(map.points.size(), stats["map_points"].get<size_t>());
  EXPECT_EQ(map.objects.size(), stats["objects"].get<size_t>());
  EXPECT_EQ(ReadTumTrajectory(out + "/keyframes.txt").size(), map.keyframes.size());
  ASSERT_GE(map.keyframes.size(), 2u);
  for (const auto& kf : map.keyframes) {
    EXPECT_TRUE(fs::exists(fs::path(map.sequence_dir) / kf.rgb_path)) << kf.rgb_path;
    EXPECT_EQ(kf.keypoints.size(), kf.descriptors.size());
  }
  // Every point observation refers to a keyframe keypoint that refers back to the point.
  for (const auto& p : map.points) {
    for (const auto& o : p.observations) {
      const KeyframeData* kf = map.FindKeyframe(o.keyframe_id);
      ASSERT_NE(kf, nullptr);
      EXPECT_EQ(kf->keypoint_point_ids.at(size_t(o.keypoint_index)), p.id);
    }
  }

  // Objects: found where the ground truth puts them (after the trajectory alignment).
  const auto objects = Eval("--groundtruth " + seq + "/groundtruth.txt --estimate " + out +
                            "/trajectory.txt --no-rpe --objects-gt " + seq + "/objects_gt.json --objects " + out +
                            "/objects.json");
  // 90 frames give few keyframes per object: measured 11 of 12 matched, 3.2 cm here.
  EXPECT_GE(objects["objects"]["matched"].get<int>(), 9);
  EXPECT_LT(objects["objects"]["mean_center_error"].get<double>(), 0.05);
}

TEST(RunEndToEnd, DefaultThreadedRunsEqualTheSequentialRun) {
  // The default run (prefetch thread + local mapping thread in lockstep) must give the
  // one-thread results byte for byte, every time.
  const std::string seq = SyntheticSequence();
  const std::string a = TempDir("a"), b = TempDir("b"), c = TempDir("c");
  ASSERT_EQ(RunVoom("run --sequence " + seq + " --out " + a + " --sequential --max-frames 60").exit_code, 0);
  ASSERT_EQ(RunVoom("run --sequence " + seq + " --out " + b + " --max-frames 60").exit_code, 0);
  ASSERT_EQ(RunVoom("run --sequence " + seq + " --out " + c + " --max-frames 60").exit_code, 0);
  for (const std::string file : {"/trajectory.txt", "/keyframes.txt", "/objects.json", "/map.voom"}) {
    EXPECT_EQ(ReadFile(a + file), ReadFile(b + file)) << file;
    EXPECT_EQ(ReadFile(b + file), ReadFile(c + file)) << file;
  }
  EXPECT_EQ(ReadTumTrajectory(a + "/trajectory.txt").size(), 60u);
}

TEST(RunEndToEnd, DeferredBundleAdjustmentIsDeterministicAndChangesWhatTrackingSees) {
  // With Mapping.bundleAdjustmentLag = 3 a keyframe's BA result reaches the map three frames
  // later (or at the next keyframe): the lockstep thread must still equal the inline run byte
  // for byte, and the tracker must really have seen a different map than with a lag of 1.
  // (The default lag, 2, is covered by DefaultThreadedRunsEqualTheSequentialRun.)
  const std::string seq = SyntheticSequence();
  const std::string lag3_inline = TempDir("l3i"), lag3_thread = TempDir("l3t"), lag1 = TempDir("l1");
  const std::string common = " --max-frames 60 --objects off --set Mapping.bundleAdjustmentLag=";
  ASSERT_EQ(RunVoom("run --sequence " + seq + " --out " + lag3_inline + " --sequential" + common + "3").exit_code, 0);
  ASSERT_EQ(RunVoom("run --sequence " + seq + " --out " + lag3_thread + common + "3").exit_code, 0);
  ASSERT_EQ(RunVoom("run --sequence " + seq + " --out " + lag1 + common + "1").exit_code, 0);
  for (const std::string file : {"/trajectory.txt", "/keyframes.txt", "/map.voom"}) {
    EXPECT_EQ(ReadFile(lag3_inline + file), ReadFile(lag3_thread + file)) << file;
  }
  EXPECT_NE(ReadFile(lag3_inline + "/trajectory.txt"), ReadFile(lag1 + "/trajectory.txt"));
  const auto ate = Eval("--groundtruth " + seq + "/groundtruth.txt --estimate " + lag3_thread + "/trajectory.txt --no-rpe");
  EXPECT_LT(ate["ate"]["rmse"].get<double>(), 0.005);
  // A lag outside [1, 30] is refused with the key's name.
  const auto bad = RunVoom("run --sequence " + seq + " --out " + TempDir("bad") + common + "0");
  EXPECT_EQ(bad.exit_code, 1);
  EXPECT_NE(bad.output.find("Mapping.bundleAdjustmentLag"), std::string::npos) << bad.output;
}

TEST(RunEndToEnd, FreeMappingRunTracksEveryFrame) {
  const std::string seq = SyntheticSequence();
  const std::string out = TempDir("out");
  const auto r = RunVoom("run --sequence " + seq + " --out " + out + " --objects off --free-mapping --snapshot");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_EQ(ReadTumTrajectory(out + "/trajectory.txt").size(), 90u);
  // --snapshot renders the map at the renderer's default size, not a blank image.
  const cv::Mat snapshot = cv::imread(out + "/snapshot.png");
  ASSERT_FALSE(snapshot.empty());
  EXPECT_EQ(snapshot.cols, 1280);
  EXPECT_EQ(snapshot.rows, 960);
  cv::Mat gray;
  cv::cvtColor(snapshot, gray, cv::COLOR_BGR2GRAY);
  EXPECT_GT(cv::countNonZero(gray < 200), 500) << "snapshot shows almost nothing";
  const auto ate = Eval("--groundtruth " + seq + "/groundtruth.txt --estimate " + out + "/trajectory.txt --no-rpe");
  EXPECT_LT(ate["ate"]["rmse"].get<double>(), 0.005);
}

// Mapping.covisibleKeyframes is the number of neighbours local mapping triangulates and fuses
// with: one neighbour must create fewer points than the default ten (measured 1467 against 1536).
TEST(RunEndToEnd, CovisibleKeyframesKeySetsTheMappingNeighbourhood) {
  const std::string seq = SyntheticSequence();
  int64_t points[2] = {0, 0};
  for (int k = 0; k < 2; ++k) {
    const std::string out = TempDir(k == 0 ? "covisible_10" : "covisible_1");
    const auto r = RunVoom("run --sequence " + seq + " --out " + out + " --objects off --sequential" +
                           (k == 0 ? "" : " --set Mapping.covisibleKeyframes=1"));
    ASSERT_EQ(r.exit_code, 0) << r.output;
    points[k] = ReadJson(out + "/stats.json")["map_points"].get<int64_t>();
  }
  EXPECT_LT(points[1], points[0]);
}

// One line of a TUM associations.txt, image paths absolute (a derived sequence in another
// folder then names the original images; nothing is copied).
struct AssociatedPair {
  std::string rgb_time, rgb, depth_time, depth;
};

std::vector<AssociatedPair> ReadAssociations(const fs::path& sequence) {
  std::ifstream in(sequence / "associations.txt");
  std::vector<AssociatedPair> pairs;
  const auto absolute = [&](const std::string& path) { return (sequence / path).lexically_normal().string(); };
  for (std::string line; std::getline(in, line);) {
    if (line.empty() || line[0] == '#') continue;
    std::istringstream fields(line);
    AssociatedPair p;
    fields >> p.rgb_time >> p.rgb >> p.depth_time >> p.depth;
    p.rgb = absolute(p.rgb);
    p.depth = absolute(p.depth);
    pairs.push_back(p);
  }
  return pairs;
}

// A sequence folder of `pairs` with `source`'s camera file and ground truth.
void WriteDerivedSequence(const fs::path& source, const fs::path& dir, const std::vector<AssociatedPair>& pairs) {
  std::ofstream out(dir / "associations.txt");
  for (const auto& p : pairs) out << p.rgb_time << ' ' << p.rgb << ' ' << p.depth_time << ' ' << p.depth << '\n';
  out.close();
  fs::copy_file(source / "camera.yaml", dir / "camera.yaml");
  fs::copy_file(source / "groundtruth.txt", dir / "groundtruth.txt");
}

// ATE RMSE (m) of one default (threaded, lockstep) run of a real sequence; checks that every
// frame was tracked. `stats_out`, if given, receives the run's stats.json.
double RealRunAte(const std::string& seq, size_t frames, const std::string& args, const std::string& label,
                  nlohmann::json* stats_out = nullptr) {
  const std::string out = TempDir(label);
  const auto r = RunVoom("run --sequence " + seq + " --out " + out + " " + args);
  EXPECT_EQ(r.exit_code, 0) << label << ": " << r.output;
  if (r.exit_code != 0) return 1.0;
  const auto stats = ReadJson(out + "/stats.json");
  if (stats_out) *stats_out = stats;
  EXPECT_EQ(stats["lost_frames"], 0) << label;
  EXPECT_EQ(ReadTumTrajectory(out + "/trajectory.txt").size(), frames) << label;
  const auto ate = Eval("--groundtruth " + seq + "/groundtruth.txt --estimate " + out + "/trajectory.txt --no-rpe");
  return ate["ate"]["rmse"].get<double>();
}

// The point core under small perturbations: the camera file's feature count moved by 10%
// either way must not multiply the error (before the depth-edge rule, 1100 features gave
// 0.093 m on tum_fr1_rpy_0_150 against 0.025 m at 1000). Bounds: the measured worst case of the
// whole perturbation set (bench/real_table.sh, README: 0.0118 / 0.0071 m) plus ~25-50%, room for
// another CPU's floating-point paths (OpenCV dispatches SIMD kernels at run time); ORB-SLAM2
// gets 0.024-0.035 m on the first chunk and 0.021-0.022 m on the second. Without the
// rolling-shutter model these runs gave 0.049 / 0.031 / 0.023 m and 0.0226 / 0.0229 / 0.0214 m;
// with it but before ORB-SLAM2's keyframe rule and the per-frame rate, 0.0186 / 0.0147 /
// 0.0180 m and 0.0096 / 0.0092 / 0.0103 m; with rotation only in the shear, its rate from the
// frame's own matches (session 10), 0.0121 / 0.0126 / 0.0113 m and 0.0077 / 0.0074 / 0.0074 m.
// Returns the median of the three runs.
double CheckFeatureCountPerturbation(const std::string& name, size_t frames, double max_ate, double max_spread,
                                     const std::string& extra_args = "") {
  const std::string seq = test::DataPath(name);
  std::vector<double> ates;
  for (const int features : {900, 1000, 1100}) {
    const std::string label = name + "_" + std::to_string(features) + (extra_args.empty() ? "" : "_variant");
    ates.push_back(RealRunAte(seq, frames,
                              "--detections none --set ORBextractor.nFeatures=" + std::to_string(features) + " " + extra_args,
                              label));
    EXPECT_LT(ates.back(), max_ate) << label;
  }
  std::vector<double> sorted = ates;
  std::sort(sorted.begin(), sorted.end());
  EXPECT_LT(sorted.back() / sorted[1], max_spread) << name << ": worst " << sorted.back() << " m, median " << sorted[1];
  return sorted[1];
}

TEST(RunEndToEnd, RealChunkIsRobustToFeatureCount) {
  VOOM_REQUIRE_DATA("tum_fr1_rpy_0_150");
  // Measured 0.0094 / 0.0100 / 0.0109 m (0.0112 / 0.0109 / 0.0117 before the descriptor search
  // after a weak motion-model search, Tracking.descriptorFallback).
  const double median = CheckFeatureCountPerturbation("tum_fr1_rpy_0_150", 150, 0.018, 1.4);
  // The shear with the camera's translation over the readout (Tracking.shutterTranslation)
  // against rotation only: 0.0134 / 0.0133 / 0.0145 m for the same three runs, and worse in
  // all ten of the bench's perturbations on all three real chunks (README, "Point core on real
  // data").
  const double rotation_only_median = CheckFeatureCountPerturbation("tum_fr1_rpy_0_150", 150, 0.021, 1.4,
                                                                    "--set Tracking.shutterTranslation=0");
  EXPECT_LT(median, 0.9 * rotation_only_median);
}

TEST(RunEndToEnd, SecondRealChunkIsRobustToFeatureCount) {
  VOOM_REQUIRE_DATA("tum_fr1_rpy_150_400");
  // Measured 0.0064 / 0.0064 / 0.0069 m (0.0079 / 0.0079 / 0.0079 with rotation only in the
  // shear); ORB-SLAM2 0.0206-0.0216 m.
  CheckFeatureCountPerturbation("tum_fr1_rpy_150_400", 250, 0.009, 1.35);
}

// Every third frame of a real sequence (10 Hz), written as a sequence of its own: at the fast
// pans of fr1_rpy (up to 2 rad/s) the camera turns by up to ~11 degrees between frames and the
// turn rate doubles from one interval to the next, so the constant-velocity prediction misses
// by more than the projection windows. There the last frame's points are also matched by
// descriptor alone and the projection search is redone from their pose
// (Tracking.descriptorFallback). Measured 0.0123 m with it and 0.046 m without it (the bench's
// seven perturbations of this sequence: 0.010-0.071 m without): without it a pan's weak frame
// became a keyframe 5-10 cm off and the map carried the error on.
TEST(RunEndToEnd, RealChunkAtATenthOfTheFrameRateStillTracksTheFastPans) {
  VOOM_REQUIRE_DATA("tum_fr1_rpy_0_400");
  const fs::path source = test::DataPath("tum_fr1_rpy_0_400");
  const std::string seq = TempDir("every_third_frame");
  const std::vector<AssociatedPair> pairs = ReadAssociations(source);
  std::vector<AssociatedPair> every_third;
  for (size_t i = 1; i < pairs.size(); i += 3) every_third.push_back(pairs[i]);
  const size_t kept = every_third.size();
  ASSERT_EQ(kept, 133u);
  WriteDerivedSequence(source, seq, every_third);
  const std::string points = "--detections none";
  const std::string run_out = TempDir("every_third_frame_run");
  const auto run = RunVoom("run --sequence " + seq + " --out " + run_out + " " + points);
  ASSERT_EQ(run.exit_code, 0) << run.output;
  const auto stats = ReadJson(run_out + "/stats.json");
  EXPECT_EQ(stats["lost_frames"], 0);
  EXPECT_GT(stats["descriptor_recoveries"].get<int>(), 0);  // measured 23
  const double with_fallback =
      Eval("--groundtruth " + seq + "/groundtruth.txt --estimate " + run_out + "/trajectory.txt --no-rpe")["ate"]["rmse"]
          .get<double>();
  EXPECT_LT(with_fallback, 0.016);
  const double motion_model_only =
      RealRunAte(seq, kept, points + " --set Tracking.descriptorFallback=0", "every_third_frame_no_fallback");
  EXPECT_LT(with_fallback, 0.5 * motion_model_only);
}

// A real-image revisit at the full frame rate (bench/real_table.sh --ping-pong 2): the chunk
// forwards, then backwards, the return leg seeing the outward leg's images again in reverse
// order after the outward leg's drift. Global-shutter model (a reversed image keeps the shear
// of its original motion), as ORB-SLAM2: without the shutter model the reversed fast pan around
// frame 50 throws point tracking 3 -> 16 cm off and it stays about 15 cm off to the end of the
// return leg, where the objects' old points put the frame back on the first leg's map (a snap in odometry,
// a drift correction in mapping; their keyframes join local BA). Measured, 900 / 1000 / 1100
// features: points only 0.0745 / 0.0715 / 0.0652 m, objects full 0.0438 / 0.0330 / 0.0418 m
// (snaps 1 / 2 / 1); the forward leg alone gives the two the same error (README, sessions 16
// and 17: 1.02x over the bench's ten runs).
TEST(RunEndToEnd, RealImageRevisitObjectsHoldWherePointsDrift) {
  VOOM_REQUIRE_DATA("tum_fr1_rpy_0_150");
  const fs::path source = test::DataPath("tum_fr1_rpy_0_150");
  const std::vector<AssociatedPair> pairs = ReadAssociations(source);
  ASSERT_EQ(pairs.size(), 150u);
  std::vector<AssociatedPair> played = pairs;
  played.insert(played.end(), pairs.rbegin() + 1, pairs.rend() - 1);  // back, both ends left out
  const std::vector<StampedPose> truth = ReadTumTrajectory((source / "groundtruth.txt").string());
  ASSERT_FALSE(truth.empty());
  // New, evenly spaced timestamps; each frame keeps its depth offset and its original pose.
  const double t0 = std::stod(pairs.front().rgb_time);
  const double dt = (std::stod(pairs.back().rgb_time) - t0) / double(pairs.size() - 1);
  const fs::path seq = TempDir("ping_pong");
  std::vector<StampedPose> played_truth;
  char time[32];
  for (size_t k = 0; k < played.size(); ++k) {
    AssociatedPair& p = played[k];
    const double t = std::stod(p.rgb_time), t_new = t0 + double(k) * dt;
    std::snprintf(time, sizeof time, "%.6f", t_new);
    p.rgb_time = time;
    std::snprintf(time, sizeof time, "%.6f", t_new + std::stod(p.depth_time) - t);
    p.depth_time = time;
    const auto nearest = std::min_element(truth.begin(), truth.end(), [t](const StampedPose& a, const StampedPose& b) {
      return std::abs(a.timestamp - t) < std::abs(b.timestamp - t);
    });
    if (std::abs(nearest->timestamp - t) <= 0.02) played_truth.push_back({t_new, nearest->world_from_cam});
  }
  WriteDerivedSequence(source, seq, played);
  WriteTumTrajectory((seq / "groundtruth.txt").string(), played_truth);
  ASSERT_GT(played_truth.size(), 290u);
  const std::string detections = "--detections " + (source / "detections.json").string();
  std::vector<double> points, full;
  for (const int features : {900, 1000, 1100}) {
    const std::string common = "--set Tracking.rollingShutterReadout=0 --set ORBextractor.nFeatures=" + std::to_string(features);
    const std::string label = "ping_pong_" + std::to_string(features);
    points.push_back(RealRunAte(seq.string(), played.size(), "--detections none " + common, label + "_points"));
    nlohmann::json stats;
    full.push_back(RealRunAte(seq.string(), played.size(), detections + " " + common, label + "_full", &stats));
    ASSERT_TRUE(stats.is_object()) << label << ": the run failed";
    // The coupling acted: the objects' old points moved a frame or the recent map back.
    EXPECT_GE(stats["guided"]["snaps"].get<int>() + stats["object_fusion"]["drift_corrections"].get<int>(), 1) << label;
    EXPECT_GT(stats["local_ba"]["object_keyframes"].get<int>(), 0) << label;
    std::printf("%s: points only %.4f m, objects full %.4f m\n", label.c_str(), points.back(), full.back());
    EXPECT_LT(full.back(), 0.9 * points.back()) << label << ": full " << full.back() << " m, points " << points.back();
  }
  std::sort(points.begin(), points.end());
  std::sort(full.begin(), full.end());
  EXPECT_LT(full[1], 0.75 * points[1]) << "medians: full " << full[1] << " m, points only " << points[1] << " m";
}

// Tracking loss and relocalisation on real data: half a second of black frames (lens covered)
// in the middle of tum_fr1_rpy_0_150. Those frames are lost and left out of the trajectory; the
// first real frame after them is relocalised against the map (not a new map: one alignment
// holds the whole trajectory). Measured: 15 lost, relocalised at the first frame after the
// blackout (against keyframe 3, 75 inliers), ATE 0.0119 m (0.0100 m without the blackout).
TEST(RunEndToEnd, RealChunkRelocalisesAfterABlackout) {
  VOOM_REQUIRE_DATA("tum_fr1_rpy_0_150");
  const fs::path source = test::DataPath("tum_fr1_rpy_0_150");
  const fs::path seq = TempDir("blackout");
  ASSERT_TRUE(cv::imwrite((seq / "black.png").string(), cv::Mat::zeros(480, 640, CV_8UC3)));
  ASSERT_TRUE(cv::imwrite((seq / "black_depth.png").string(), cv::Mat::zeros(480, 640, CV_16UC1)));
  constexpr size_t kFirstBlack = 70, kBlackFrames = 15;
  std::vector<AssociatedPair> pairs = ReadAssociations(source);
  const size_t n = pairs.size();
  ASSERT_EQ(n, 150u);
  std::set<std::string> black_times;
  for (size_t i = kFirstBlack; i < kFirstBlack + kBlackFrames; ++i) {
    pairs[i].rgb = "black.png";
    pairs[i].depth = "black_depth.png";
    black_times.insert(pairs[i].rgb_time);
  }
  const std::string first_after = pairs[kFirstBlack + kBlackFrames].rgb_time;
  WriteDerivedSequence(source, seq, pairs);
  const std::string run_out = TempDir("blackout_run");
  const auto run = RunVoom("run --sequence " + seq.string() + " --out " + run_out + " --detections none");
  ASSERT_EQ(run.exit_code, 0) << run.output;
  const auto stats = ReadJson(run_out + "/stats.json");
  EXPECT_EQ(stats["lost_frames"], kBlackFrames);
  EXPECT_EQ(stats["relocalised"], 1);
  const auto trajectory = ReadTumTrajectory(run_out + "/trajectory.txt");
  EXPECT_EQ(trajectory.size(), n - kBlackFrames);
  bool first_after_tracked = false;
  for (const auto& pose : trajectory) {
    char time[32];
    std::snprintf(time, sizeof time, "%.6f", pose.timestamp);
    EXPECT_FALSE(black_times.count(time)) << "a black frame has a pose: " << time;
    if (first_after == time) first_after_tracked = true;
  }
  EXPECT_TRUE(first_after_tracked) << "the first frame after the blackout (" << first_after << ") is not tracked";
  const auto eval = Eval("--groundtruth " + seq.string() + "/groundtruth.txt --estimate " + run_out +
                         "/trajectory.txt --no-rpe");
  EXPECT_LT(eval["ate"]["rmse"].get<double>(), 0.016);
}

// A rolling-shutter synthetic sequence (voom synth --readout: every row rendered from the
// path's pose at its own time, ground truth at the middle row) at 0.45 m/s past the desk: the
// translation over the readout shears the image as much as the rotation does. The model with
// both is as good as on the same path without a rolling shutter (1.08 mm); rotation only reads
// the translation's share as a turn and is worse than no model at all. Measured 1.31 mm,
// rotation only 3.87 mm, no model 2.71 mm.
TEST(RunEndToEnd, RollingShutterSyntheticNeedsTheShearsTranslation) {
  const std::string seq = TempDir("rolling_shutter_easy");
  const auto made = RunVoom("synth --out " + seq + " --preset easy --seed 1 --frames 100 --fps 15 --readout 0.03");
  ASSERT_EQ(made.exit_code, 0) << made.output;
  const std::string points = "--detections none";
  const double full = RealRunAte(seq, 100, points, "rolling_shutter_full");
  const double rotation_only = RealRunAte(seq, 100, points + " --set Tracking.shutterTranslation=0", "rolling_shutter_rot");
  const double unmodelled = RealRunAte(seq, 100, points + " --set Tracking.rollingShutterReadout=0", "rolling_shutter_off");
  EXPECT_LT(full, 0.002);
  EXPECT_LT(full, 0.5 * rotation_only);
  EXPECT_LT(full, 0.7 * unmodelled);
}

// The map's two views of the point observations agree: every keypoint -> point link of a
// keyframe is listed by the point, every observation of a point is the keyframe's link, and a
// point is linked from at most one keypoint of a keyframe.
void CheckObservationsAreConsistent(const MapData& map, size_t min_links = 1000) {
  std::map<int64_t, const KeyframeData*> keyframes;
  for (const KeyframeData& kf : map.keyframes) keyframes[kf.id] = &kf;
  std::map<int64_t, const MapPointData*> points;
  for (const MapPointData& p : map.points) points[p.id] = &p;
  size_t links = 0;
  for (const KeyframeData& kf : map.keyframes) {
    std::set<int64_t> seen;
    for (size_t i = 0; i < kf.keypoint_point_ids.size(); ++i) {
      const int64_t id = kf.keypoint_point_ids[i];
      if (id < 0) continue;
      ++links;
      EXPECT_TRUE(seen.insert(id).second) << "point " << id << " twice in keyframe " << kf.id;
      auto it = points.find(id);
      ASSERT_NE(it, points.end()) << "keyframe " << kf.id << " links a point not in the map";
      const auto& obs = it->second->observations;
      EXPECT_TRUE(std::any_of(obs.begin(), obs.end(), [&](const PointObservationData& o) {
        return o.keyframe_id == kf.id && o.keypoint_index == int32_t(i);
      })) << "point " << id << " does not list keyframe " << kf.id << " keypoint " << i;
    }
  }
  for (const MapPointData& p : map.points) {
    for (const PointObservationData& o : p.observations) {
      auto it = keyframes.find(o.keyframe_id);
      ASSERT_NE(it, keyframes.end()) << "point " << p.id << " observed by a keyframe not in the map";
      ASSERT_LT(size_t(o.keypoint_index), it->second->keypoint_point_ids.size());
      EXPECT_EQ(it->second->keypoint_point_ids[size_t(o.keypoint_index)], p.id);
    }
  }
  EXPECT_GT(links, min_links);
}

// Objects are observed only from keyframes that are still in the map: a culled keyframe
// leaves the object map with it (objects would otherwise be refined against its stale pose).
void CheckObjectObservationsReferLiveKeyframes(const MapData& map) {
  std::set<int64_t> keyframes;
  for (const KeyframeData& kf : map.keyframes) keyframes.insert(kf.id);
  size_t observations = 0;
  for (const ObjectData& object : map.objects) {
    for (const ObjectObservationData& o : object.observations) {
      ++observations;
      EXPECT_TRUE(keyframes.count(o.keyframe_id)) << "object " << object.id << " observed from culled keyframe "
                                                  << o.keyframe_id;
    }
  }
  EXPECT_GT(observations, 5u);
}

// The point-object links in the file agree both ways: an object lists exactly the map's
// points that name it (none that culling or fusion removed from the map).
void CheckPointObjectLinksAgree(const MapData& map) {
  std::map<int64_t, int64_t> point_object;
  for (const MapPointData& p : map.points) point_object[p.id] = p.object_id;
  size_t listed = 0;
  std::set<int64_t> objects;
  for (const ObjectData& object : map.objects) {
    objects.insert(object.id);
    for (int64_t id : object.map_point_ids) {
      ++listed;
      auto it = point_object.find(id);
      ASSERT_NE(it, point_object.end()) << "object " << object.id << " lists point " << id << ", not in the map";
      EXPECT_EQ(it->second, object.id) << "object " << object.id << " lists point " << id;
    }
  }
  size_t linked = 0;
  for (const MapPointData& p : map.points) linked += objects.count(p.object_id);
  EXPECT_EQ(listed, linked);
  EXPECT_GT(listed, 50u);
}

TEST(RunEndToEnd, CulledKeyframesLeaveTheObjectMap) {
  // A low redundancy threshold makes local mapping cull keyframes (200 frames: 7 made, 4 kept).
  const std::string seq = TempDir("culling_seq");
  ASSERT_EQ(RunVoom("synth --out " + seq + " --preset easy --frames 200").exit_code, 0);
  const std::string out = TempDir("culling");
  const auto r = RunVoom("run --sequence " + seq + " --out " + out + " --sequential --set Mapping.keyframeRedundancy=0.2");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const MapData map = LoadMapFile(out + "/map.voom");
  const int64_t made = std::max_element(map.keyframes.begin(), map.keyframes.end(), [](const auto& a, const auto& b) {
                         return a.id < b.id;
                       })->id + 1;
  EXPECT_LT(int64_t(map.keyframes.size()), made) << "no keyframe was culled: the test checks nothing";
  EXPECT_GT(map.objects.size(), 0u);
  CheckObservationsAreConsistent(map, 200);
  CheckObjectObservationsReferLiveKeyframes(map);
  CheckPointObjectLinksAgree(map);
}

TEST(RunEndToEnd, RealSequencesWithObjectsTrackEveryFrame) {
  VOOM_REQUIRE_DATA("tum_fr1_rpy_0_400");
  // Objects full (the default) with the shipped detections. Measured 0.0143 m on the first
  // chunk and 0.0117 m over all 400 frames; ORB-SLAM2 0.029 m and 0.023-0.026 m.
  const std::string first = test::DataPath("tum_fr1_rpy_0_150");
  const std::string first_out = TempDir("full_0_150");
  const auto first_run = RunVoom("run --sequence " + first + " --out " + first_out + " --objects full");
  ASSERT_EQ(first_run.exit_code, 0) << first_run.output;
  const auto first_ate =
      Eval("--groundtruth " + first + "/groundtruth.txt --estimate " + first_out + "/trajectory.txt --no-rpe");
  EXPECT_LT(first_ate["ate"]["rmse"].get<double>(), 0.019);
  // Objects full: tracking hands the objects' old points to mapping; on this chunk no map drift is
  // seen, and mapping fuses some of them into keyframes. The only guided matches are those of a
  // frame whose own pose was off and took the objects' points' pose (a snap: 0-2 per run).
  const auto first_stats = ReadJson(first_out + "/stats.json");
  EXPECT_EQ(first_stats["guided"]["drift_frames"].get<int>(), 0);
  EXPECT_LE(first_stats["guided"]["matches"].get<int>(), 100 * first_stats["guided"]["snaps"].get<int>());
  EXPECT_EQ(first_stats["object_fusion"]["drift_corrections"].get<int>(), 0);
  EXPECT_GT(first_stats["object_fusion"]["keyframes"].get<int>(), 0);
  CheckObservationsAreConsistent(LoadMapFile(first_out + "/map.voom"));
  // Objects in odometry: guided matches are only the objects' points outside the previous frame's
  // local map; on this chunk (the camera turns in place) that leaves those of a snap (measured 17
  // in one frame; guiding every agreeing point gave ~750, median age 1 keyframe, and made O 1.07x
  // points only over the 10-run bench). They survive the first pose optimisation, and the map
  // holds each point at most once per keyframe.
  const std::string odometry_out = TempDir("odometry_0_150");
  const auto odometry_run = RunVoom("run --sequence " + first + " --out " + odometry_out + " --objects odometry");
  ASSERT_EQ(odometry_run.exit_code, 0) << odometry_run.output;
  const auto guided = ReadJson(odometry_out + "/stats.json")["guided"];
  EXPECT_LE(guided["matches"].get<int>(), 100 * guided["snaps"].get<int>());
  EXPECT_GE(guided["inliers_after_first_optimisation"].get<int>(), guided["matches"].get<int>() / 2);
  EXPECT_LE(guided["inliers_after_first_optimisation"].get<int>(), guided["matches"].get<int>());
  CheckObservationsAreConsistent(LoadMapFile(odometry_out + "/map.voom"));
  const std::string whole = test::DataPath("tum_fr1_rpy_0_400");
  const std::string out = TempDir("full_0_400");
  const auto r = RunVoom("run --sequence " + whole + " --out " + out + " --objects full");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const auto stats = ReadJson(out + "/stats.json");
  EXPECT_EQ(stats["lost_frames"], 0);
  EXPECT_GT(stats["objects"].get<int>(), 0);
  const auto ate = Eval("--groundtruth " + whole + "/groundtruth.txt --estimate " + out + "/trajectory.txt --no-rpe");
  EXPECT_LT(ate["ate"]["rmse"].get<double>(), 0.0155);
  const MapData map = LoadMapFile(out + "/map.voom");
  CheckObservationsAreConsistent(map);
  CheckObjectObservationsReferLiveKeyframes(map);
}

TEST(RunEndToEnd, BadInputGivesClearErrorsAndNoOutputs) {
  const std::string out = TempDir("out");
  auto r = RunVoom("run --sequence /nonexistent/seq --out " + out);
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.output.find("/nonexistent/seq"), std::string::npos) << r.output;

  // A sequence folder without a camera file.
  const std::string seq = TempDir("seq");
  fs::copy_file(SyntheticSequence() + "/associations.txt", seq + "/associations.txt");
  r = RunVoom("run --sequence " + seq + " --out " + out);
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.output.find("camera.yaml"), std::string::npos) << r.output;

  // An unreadable image.
  fs::copy_file(SyntheticSequence() + "/camera.yaml", seq + "/camera.yaml");
  const std::string first_rgb = ReadFile(seq + "/associations.txt").substr(0, 80);
  fs::create_directories(seq + "/rgb");
  fs::create_directories(seq + "/depth");
  {
    std::ifstream in(seq + "/associations.txt");
    std::string t1, rgb, t2, depth;
    in >> t1 >> rgb >> t2 >> depth;
    std::ofstream(seq + "/" + rgb) << "not a png";
    fs::copy_file(SyntheticSequence() + "/" + depth, seq + "/" + depth);
    r = RunVoom("run --sequence " + seq + " --out " + out + " --detections none");
    EXPECT_NE(r.exit_code, 0);
    EXPECT_NE(r.output.find(rgb), std::string::npos) << r.output;
    EXPECT_EQ(r.output.find("internal error"), std::string::npos) << r.output;
  }

  // Malformed detections.
  std::ofstream(seq + "/bad.json") << "[{\"file_name\": 3}]";
  r = RunVoom("run --sequence " + SyntheticSequence() + " --out " + out + " --detections " + seq + "/bad.json");
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.output.find("bad.json"), std::string::npos) << r.output;

  // A bad config override.
  r = RunVoom("run --sequence " + SyntheticSequence() + " --out " + out + " --set Tracking.chi2Mono=-1");
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.output.find("Tracking.chi2Mono"), std::string::npos) << r.output;

  // An unreadable depth image in the middle of the sequence (read by the prefetch thread
  // in the default mode, inline with --sequential): the error names it, in both modes.
  {
    const std::string mid = TempDir("mid");
    fs::copy(SyntheticSequence(), mid, fs::copy_options::recursive);
    std::ifstream in(mid + "/associations.txt");
    std::string t1, rgb, t2, depth;
    for (int i = 0; i < 12; ++i) in >> t1 >> rgb >> t2 >> depth;
    fs::remove(mid + "/" + depth);
    std::ofstream(mid + "/" + depth) << "truncated";
    for (const std::string mode : {"", " --sequential"}) {
      r = RunVoom("run --sequence " + mid + " --out " + out + " --max-frames 20 --detections none" + mode);
      EXPECT_NE(r.exit_code, 0) << mode;
      EXPECT_NE(r.output.find(depth), std::string::npos) << mode << r.output;
      EXPECT_EQ(r.output.find("internal error"), std::string::npos) << r.output;
    }
  }

  // A colour image of the wrong size is reported against the colour file (its depth image is fine).
  {
    const std::string sized = TempDir("sized");
    fs::copy(SyntheticSequence(), sized, fs::copy_options::recursive);
    std::ifstream in(sized + "/associations.txt");
    std::string t1, rgb, t2, depth;
    for (int i = 0; i < 5; ++i) in >> t1 >> rgb >> t2 >> depth;
    cv::imwrite(sized + "/" + rgb, cv::Mat(240, 320, CV_8UC3, cv::Scalar(90, 120, 150)));
    r = RunVoom("run --sequence " + sized + " --out " + out + " --max-frames 8 --detections none");
    EXPECT_EQ(r.exit_code, 1) << r.output;
    EXPECT_NE(r.output.find(rgb + ": image size 320x240"), std::string::npos) << r.output;
    EXPECT_EQ(r.output.find(depth), std::string::npos) << r.output;
  }

  // Nothing was written by any failed run.
  EXPECT_FALSE(fs::exists(out + "/trajectory.txt"));
  EXPECT_FALSE(fs::exists(out + "/map.voom"));
}

}  // namespace
}  // namespace voom
