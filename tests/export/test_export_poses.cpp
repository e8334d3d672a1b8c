// `voom export --poses`: dense products from another trajectory, for a map's keyframes or
// every frame of a sequence, measured against the synthetic scene's true surface.
#include <filesystem>
#include <fstream>

#include <gtest/gtest.h>

#include "export/geometry_compare.h"
#include "export/synthetic_room.h"
#include "support/test_support.h"
#include "voom/export/compare.h"
#include "voom/export/export.h"
#include "voom/export/readback.h"
#include "voom/io/trajectory.h"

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
    EXPECT_NE(r.output.find("10 keyframes"), std::string::npos) << r.output;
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
  GeometryTolerance exact;
  exact.count_relative = 0;
  exact.bbox = 1e-5;
  exact.chamfer = 1e-5;
  exact.hausdorff = 1e-4;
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
