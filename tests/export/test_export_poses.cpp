// `voom export --poses`: dense products from another trajectory, for a map's keyframes or
// every frame of a sequence, measured against the synthetic scene's true surface.
#include <filesystem>
#include <fstream>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "export/geometry_compare.h"
#include "export/synthetic_room.h"
#include "support/test_support.h"
#include "voom/export/compare.h"
#include "voom/export/export.h"
#include "voom/export/readback.h"
#include "voom/io/trajectory.h"
#include "voom/map/map_data.h"

namespace voom::test {
namespace {

namespace fs = std::filesystem;

SurfaceComparison AgainstTruth(const std::string& truth, const std::string& product) {
  return CompareSurfaces(LoadGeometry(truth, SamplingOptions()), LoadGeometry(product, SamplingOptions()),
                         CompareOptions());
}

// The ground-truth trajectory of `voom synth` reproduces the scene: with exact depth to
// well under a millimetre, with the hard preset's Kinect-like depth noise (sigma_z =
// 1.5 mm z^2: 6 mm at 2 m) within that noise level.
TEST(ExportPoses, GroundTruthPosesReproduceTheSyntheticScene) {
  for (const char* preset : {"easy", "hard"}) {
    const std::string dir = TempDir(std::string("poses_") + preset);
    auto r = RunVoom("synth --out " + dir + " --preset " + preset + " --frames 10 --width 320 --height 240 --threads 2");
    ASSERT_EQ(r.exit_code, 0) << r.output;
    r = RunVoom("export --sequence " + dir + " --poses " + dir + "/groundtruth.txt --out " + dir +
                "/gt --what dense,tsdf --quiet");
    ASSERT_EQ(r.exit_code, 0) << r.output;
    EXPECT_NE(r.output.find("(every frame): 10 frames"), std::string::npos) << r.output;
    const SurfaceComparison dense = AgainstTruth(dir + "/scene_gt_seen.ply", dir + "/gt/dense.ply");
    const SurfaceComparison tsdf = AgainstTruth(dir + "/scene_gt_seen.ply", dir + "/gt/tsdf_mesh.ply");
    const bool noisy = std::string(preset) == "hard";
    // Measured: easy 0.02 / 0.32 mm, hard 2.7 / 0.83 mm (dense / TSDF accuracy median).
    EXPECT_LT(dense.accuracy.median, noisy ? 0.006 : 0.0005) << preset;
    EXPECT_LT(tsdf.accuracy.median, noisy ? 0.002 : 0.001) << preset;
    // F-score at 2 cm: measured easy 0.982 / 0.991, hard 0.976 / 0.979.
    EXPECT_GT(dense.fscores[1].fscore, 0.93) << preset;
    EXPECT_GT(tsdf.fscores[1].fscore, 0.93) << preset;
  }
}

// Counts within `count_relative`, bounding box and Chamfer within `distance`, Hausdorff 10x.
GeometryTolerance Within(double count_relative, double distance) {
  GeometryTolerance t;
  t.count_relative = t.triangles_relative = count_relative;
  t.bbox = t.chamfer = distance;
  t.hausdorff = 10 * distance;
  return t;
}

// F-score at 2 cm of `product` against `truth`, brought into its frame by `transform`.
double FscoreAt2cm(const std::string& truth, const std::string& product, const std::string& transform) {
  const auto r = RunVoom("compare " + truth + " " + product + " --transform " + transform + " --tau 0.02 --json");
  EXPECT_EQ(r.exit_code, 0) << r.output;
  return nlohmann::json::parse(r.output.substr(r.output.find('{')))["fscores"][0]["fscore"].get<double>();
}

// `voom export --map --frames all`: map.voom keeps every tracked frame at its final pose
// (those of trajectory.txt) with its images, and the depth products of those frames are the
// ones `--sequence --poses trajectory.txt` builds. They cover what the keyframes alone miss.
TEST(ExportPoses, EveryTrackedFrameOfAMapAtItsFinalPose) {
  const std::string dir = TempDir("poses_frames");
  auto r = RunVoom("synth --out " + dir + "/seq --preset easy --frames 60 --width 320 --height 240 --threads 2");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  r = RunVoom("run --sequence " + dir + "/seq --out " + dir + "/run");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const MapData map = LoadMapFile(dir + "/run/map.voom");
  const std::vector<StampedPose> trajectory = ReadTumTrajectory(dir + "/run/trajectory.txt");
  ASSERT_EQ(map.frames.size(), 60u);
  ASSERT_EQ(trajectory.size(), map.frames.size());
  ASSERT_LT(map.keyframes.size(), 20u);  // measured 5: most frames are not keyframes
  for (size_t i = 0; i < map.frames.size(); ++i) {
    const FrameData& f = map.frames[i];
    EXPECT_NEAR(f.timestamp, trajectory[i].timestamp, 1e-6) << i;
    EXPECT_LT((f.world_from_cam.translation() - trajectory[i].world_from_cam.translation()).norm(), 1e-6) << i;
    EXPECT_LT(f.world_from_cam.rotation().angularDistance(trajectory[i].world_from_cam.rotation()), 1e-6) << i;
    EXPECT_TRUE(fs::exists(dir + "/seq/" + f.rgb_path)) << f.rgb_path;
    EXPECT_TRUE(fs::exists(dir + "/seq/" + f.depth_path)) << f.depth_path;
  }
  const std::string what = " --what dense,tsdf --quiet";
  r = RunVoom("export --map " + dir + "/run/map.voom --frames all --out " + dir + "/all" + what);
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("(every tracked frame): 60 frames"), std::string::npos) << r.output;
  r = RunVoom("export --sequence " + dir + "/seq --poses " + dir + "/run/trajectory.txt --out " + dir + "/traj" + what);
  ASSERT_EQ(r.exit_code, 0) << r.output;
  r = RunVoom("export --map " + dir + "/run/map.voom --out " + dir + "/kf" + what);
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const GeometryTolerance same = Within(0.001, 1e-4);  // the poses agree to the trajectory file's precision
  const auto tsdf = CompareGeometryFiles(dir + "/all/tsdf_mesh.ply", dir + "/traj/tsdf_mesh.ply", true, same);
  EXPECT_TRUE(tsdf.ok) << tsdf.report;
  const auto dense = CompareGeometryFiles(dir + "/all/dense.pcd", dir + "/traj/dense.pcd", false, same);
  EXPECT_TRUE(dense.ok) << dense.report;
  // Against the true surface (voom's map frame is its first camera: the ATE alignment).
  r = RunVoom("eval --groundtruth " + dir + "/seq/groundtruth.txt --estimate " + dir +
              "/run/trajectory.txt --no-rpe --write-alignment " + dir + "/gt_from_est.txt");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const std::string truth = dir + "/seq/scene_gt_seen.ply", align = dir + "/gt_from_est.txt";
  const double every_frame = FscoreAt2cm(truth, dir + "/all/tsdf_mesh.ply", align);
  const double keyframes = FscoreAt2cm(truth, dir + "/kf/tsdf_mesh.ply", align);
  EXPECT_GT(every_frame, 0.97);
  EXPECT_GT(every_frame, keyframes + 0.01);
  std::printf("TSDF F @ 2 cm: every frame %.3f, keyframes %.3f\n", every_frame, keyframes);
  // --frame-step picks among the tracked frames; alone with --map it is refused.
  r = RunVoom("export --map " + dir + "/run/map.voom --frames all --frame-step 7 --out " + dir + "/step --what dense --quiet");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("(every 7th tracked frame): 9 frames"), std::string::npos) << r.output;
  r = RunVoom("export --map " + dir + "/run/map.voom --frame-step 7 --out " + dir + "/bad --what dense --quiet");
  EXPECT_EQ(r.exit_code, 1) << r.output;
  EXPECT_NE(r.output.find("with --map it needs --frames all"), std::string::npos) << r.output;
  EXPECT_FALSE(fs::exists(dir + "/bad"));
}

class ExportPosesMap : public ::testing::Test {
 protected:
  void SetUp() override {
    root_ = TempDir("poses_map");
    truth_ = BuildSyntheticMap(SyntheticRoom(), SyntheticCamera(160, 120), SyntheticKeyframePoses(3),
                               root_ + "/sequence");
    // The same keyframes with poses 5 cm and 2 degrees off: what another system might have.
    MapData wrong = truth_;
    std::vector<StampedPose> trajectory;
    for (KeyframeData& keyframe : wrong.keyframes) {
      // The ground truth at 100 Hz around each keyframe (interpolated back to it).
      for (int k = -1; k <= 1; ++k) trajectory.push_back({keyframe.timestamp + 0.01 * k, keyframe.world_from_cam});
      keyframe.world_from_cam =
          Rigid3(Eigen::Quaterniond(Eigen::AngleAxisd(0.035, Eigen::Vector3d::UnitY())), Eigen::Vector3d(0.05, 0, 0)) *
          keyframe.world_from_cam;
    }
    SaveMapFile(root_ + "/truth.voom", truth_);
    SaveMapFile(root_ + "/wrong.voom", wrong);
    WriteTumTrajectory(root_ + "/gt.txt", trajectory);
  }
  std::string root_;
  MapData truth_;
};

TEST_F(ExportPosesMap, KeyframesTakeTheTrajectorysPoses) {
  for (const char* name : {"truth", "wrong"}) {
    auto r = RunVoom("export --map " + root_ + "/" + name + ".voom --out " + root_ + "/" + name +
                     " --what dense --voxel 0.03 --quiet");
    ASSERT_EQ(r.exit_code, 0) << r.output;
  }
  auto r = RunVoom("export --map " + root_ + "/wrong.voom --poses " + root_ + "/gt.txt --out " + root_ +
                   "/fixed --what dense --voxel 0.03 --quiet");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("3 keyframes, 0 without a pose"), std::string::npos) << r.output;
  const GeometryTolerance exact = Within(0, 1e-5);
  const auto fixed = CompareGeometryFiles(root_ + "/fixed/dense.pcd", root_ + "/truth/dense.pcd", false, exact);
  EXPECT_TRUE(fixed.ok) << fixed.report;
  const auto wrong = CompareGeometryFiles(root_ + "/wrong/dense.pcd", root_ + "/truth/dense.pcd", false, exact);
  EXPECT_FALSE(wrong.ok) << wrong.report;
}

TEST_F(ExportPosesMap, BadInputIsACleanError) {
  const auto expect_error = [&](const std::string& args, const std::string& words) {
    const auto r = RunVoom("export " + args + " --quiet");
    EXPECT_EQ(r.exit_code, 1) << args << ": " << r.output;
    EXPECT_NE(r.output.find(words), std::string::npos) << r.output;
  };
  // A trajectory of another time range matches no keyframe.
  WriteTumTrajectory(root_ + "/late.txt", {{5000.0, Rigid3()}, {5001.0, Rigid3()}});
  expect_error("--map " + root_ + "/wrong.voom --poses " + root_ + "/late.txt --out " + root_ + "/o",
               root_ + "/late.txt: no pose within");
  std::ofstream(root_ + "/nan.txt") << "1 nan 0 0 0 0 0 1\n";
  expect_error("--map " + root_ + "/wrong.voom --poses " + root_ + "/nan.txt --out " + root_ + "/o", root_ + "/nan.txt");
  expect_error("--out " + root_ + "/o", "give --map MAP, or --sequence DIR with --poses TRAJ");
  // A map without tracked frames (built here from keyframes alone) has none to fuse.
  expect_error("--map " + root_ + "/wrong.voom --frames all --out " + root_ + "/o", "holds no tracked frames");
  expect_error("--map " + root_ + "/wrong.voom --frames some --out " + root_ + "/o", "--frames");
  // Map points and objects stay in the map's frame: not exported with --poses.
  expect_error("--map " + root_ + "/wrong.voom --poses " + root_ + "/gt.txt --out " + root_ + "/o --what dense,ellipsoids",
               "--what ellipsoids is in the map's own frame");
  expect_error("--sequence " + root_ + "/sequence --poses " + root_ + "/gt.txt --out " + root_ + "/o --what sparse",
               "--what sparse needs a map");
  // The test sequence has no camera.yaml: the camera file is named.
  expect_error("--sequence " + root_ + "/sequence --poses " + root_ + "/gt.txt --out " + root_ + "/o --what dense",
               root_ + "/sequence/camera.yaml");
  EXPECT_FALSE(fs::exists(root_ + "/o"));
}

}  // namespace
}  // namespace voom::test
