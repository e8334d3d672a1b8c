// `voom synth` end to end: layout, determinism, ground truth consistency, errors.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <map>
#include <opencv2/imgcodecs.hpp>
#include <sstream>

#include "support/test_support.h"
#include "voom/core/config.h"
#include "voom/io/detections.h"
#include "voom/io/object_file.h"
#include "voom/io/trajectory.h"
#include "voom/io/tum_sequence.h"
#include "voom/synth/generator.h"

namespace voom::synth {
namespace {

namespace fs = std::filesystem;

std::string ReadAll(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

// Every regular file below `dir`, relative path -> bytes.
std::map<std::string, std::string> Snapshot(const std::string& dir) {
  std::map<std::string, std::string> files;
  for (const auto& entry : fs::recursive_directory_iterator(dir))
    if (entry.is_regular_file()) files[fs::relative(entry.path(), dir).string()] = ReadAll(entry.path());
  return files;
}

constexpr int kFrames = 8;
const char* kSmall = " --frames 8 --width 320 --height 240";

TEST(SynthCli, WritesCompleteTumSequenceConsistentWithGroundTruth) {
  const std::string out = test::TempDir("seq");
  const auto result = test::RunVoom("synth --out " + out + kSmall + " --seed 3");
  ASSERT_EQ(result.exit_code, 0) << result.output;
  for (const char* name : {"rgb.txt", "depth.txt", "associations.txt", "groundtruth.txt", "camera.yaml",
                           "objects_gt.json", "detections.json", "scene_gt.ply", "scene_gt_seen.ply"})
    EXPECT_TRUE(fs::exists(fs::path(out) / name)) << name;

  const TumSequence sequence = TumSequence::Open(out);
  ASSERT_EQ(sequence.size(), size_t(kFrames));
  const SystemConfig config = SystemConfig::Load(out + "/camera.yaml");
  EXPECT_EQ(config.camera.width, 320);
  EXPECT_FALSE(config.camera.HasDistortion());
  EXPECT_EQ(config.depth_map_factor, 5000);

  const auto groundtruth = ReadTumTrajectory(out + "/groundtruth.txt");
  ASSERT_EQ(groundtruth.size(), size_t(kFrames));
  const SynthSetup setup = BuildSynthSetup(Preset::kEasy, 3, kFrames, 320, 240);
  for (size_t i = 0; i < size_t(kFrames); ++i) {
    EXPECT_NEAR(groundtruth[i].timestamp, sequence.entry(i).rgb_time, 1e-6);
    EXPECT_LT((groundtruth[i].world_from_cam.translation() - setup.trajectory[i].world_from_cam.translation())
                  .norm(),
              1e-6);
  }

  // Colour: 8-bit, 3 channels. Depth: 16-bit; value / 5000 is the ray-cast z at the GT pose.
  const cv::Mat color = cv::imread(sequence.RgbPath(5), cv::IMREAD_UNCHANGED);
  ASSERT_EQ(color.type(), CV_8UC3);
  const cv::Mat depth16 = cv::imread(sequence.DepthPath(5), cv::IMREAD_UNCHANGED);
  ASSERT_EQ(depth16.type(), CV_16U);
  const Rigid3& world_from_cam = groundtruth[5].world_from_cam;
  for (int v = 3; v < 240; v += 17) {
    for (int u = 2; u < 320; u += 13) {
      const Eigen::Vector3d dir_cam((u - config.camera.cx) / config.camera.fx,
                                    (v - config.camera.cy) / config.camera.fy, 1.0);
      const RayHit hit =
          setup.scene.Raycast(world_from_cam.translation(), world_from_cam.rotation() * dir_cam);
      ASSERT_TRUE(hit.hit);
      const double z = hit.distance / dir_cam.norm();
      // Rounded to 1/5000 m; the pose went through 9 significant digits.
      EXPECT_NEAR(depth16.at<uint16_t>(v, u) / 5000.0, z, 0.5 / 5000 + 2e-5) << u << "," << v;
    }
  }

  const auto objects = ReadObjectFile(out + "/objects_gt.json");
  ASSERT_EQ(objects.size(), setup.scene.objects().size());
  EXPECT_EQ(objects[0].shape, setup.scene.ObjectRecords()[0].shape);

  const DetectionFile detections = DetectionFile::Read(out + "/detections.json");
  ASSERT_EQ(detections.frames().size(), size_t(kFrames));
  EXPECT_GT(detections.NumDetections(), size_t(kFrames) * 5);
  EXPECT_NE(detections.Find(sequence.RgbPath(0)), nullptr);
  // Each frame's list in rgb.txt is written last, after every image it names exists.
  for (size_t i = 0; i < sequence.size(); ++i) EXPECT_TRUE(fs::exists(sequence.RgbPath(i)));
  EXPECT_NE(result.output.find("frames/s"), std::string::npos);
}

TEST(SynthCli, SameSeedSameBytesWhateverTheThreads) {
  const std::string a = test::TempDir("a"), b = test::TempDir("b"), c = test::TempDir("c");
  const std::string common = std::string(kSmall) + " --preset hard --seed 11";
  ASSERT_EQ(test::RunVoom("synth --out " + a + common + " --threads 1").exit_code, 0);
  ASSERT_EQ(test::RunVoom("synth --out " + b + common + " --threads 3").exit_code, 0);
  ASSERT_EQ(test::RunVoom("synth --out " + c + kSmall + " --preset hard --seed 12").exit_code, 0);
  const auto files_a = Snapshot(a), files_b = Snapshot(b), files_c = Snapshot(c);
  ASSERT_EQ(files_a.size(), 2u * kFrames + 9);  // + scene_gt.ply, scene_gt_seen.ply
  ASSERT_EQ(files_a.size(), files_b.size());
  for (const auto& [name, bytes] : files_a) {
    ASSERT_TRUE(files_b.count(name)) << name;
    EXPECT_TRUE(files_b.at(name) == bytes) << name << " differs between thread counts";
  }
  EXPECT_FALSE(files_c.at("detections.json") == files_a.at("detections.json"));
  EXPECT_FALSE(files_c.at("groundtruth.txt") == files_a.at("groundtruth.txt"));
}

TEST(SynthCli, OptionsOverridePresetNoise) {
  const std::string out = test::TempDir("noise");
  const auto result = test::RunVoom("synth --out " + out + kSmall +
                                    " --miss-rate 1 --false-positives 0 --exact-depth --preset hard");
  ASSERT_EQ(result.exit_code, 0) << result.output;
  const DetectionFile detections = DetectionFile::Read(out + "/detections.json");
  EXPECT_EQ(detections.NumDetections(), 0u);
  // --exact-depth: depth equals the exact rendering at the ground-truth pose.
  const SynthSetup setup = BuildSynthSetup(Preset::kHard, 1, kFrames, 320, 240);
  RenderOptions options;
  const RenderedFrame frame =
      RenderFrame(setup.scene, setup.camera, setup.trajectory[7].world_from_cam, options);
  const TumSequence sequence = TumSequence::Open(out);
  const cv::Mat depth16 = cv::imread(sequence.DepthPath(7), cv::IMREAD_UNCHANGED);
  const cv::Mat expected = DepthToU16(frame.depth, 5000);
  EXPECT_EQ(cv::norm(depth16, expected, cv::NORM_INF), 0);
}

TEST(SynthCli, BadArgumentsFailWithAMessage) {
  const std::string out = test::TempDir("bad");
  struct Case {
    std::string args;
    std::string expected;
  };
  const Case cases[] = {
      {"synth --out " + out + " --frames 0", "--frames"},
      {"synth --out " + out + " --preset medium", "medium"},
      {"synth --out " + out + " --miss-rate 1.5", "miss rate"},
      {"synth --out " + out + " --width 4", "--width"},
      {"synth --frames 3", "--out"},
      {"synth --out " + out + " --frames abc", "abc"},
      {"synth --out " + out + " --texture-loss", "--texture-loss"},
      {"synth --out " + out + " --preset revisit --texture-loss --texture-residual 2", "--texture-residual"},
  };
  for (const Case& c : cases) {
    const auto result = test::RunVoom(c.args);
    EXPECT_NE(result.exit_code, 0) << c.args;
    EXPECT_NE(result.output.find(c.expected), std::string::npos) << c.args << "\n" << result.output;
  }
  // Nothing that looks like a sequence was left behind.
  EXPECT_FALSE(fs::exists(fs::path(out) / "associations.txt"));
  // Output inside a regular file cannot be created.
  const std::string file = out + "/plain_file";
  std::ofstream(file) << "x";
  const auto result = test::RunVoom("synth --frames 2 --width 64 --height 48 --out " + file + "/seq");
  EXPECT_EQ(result.exit_code, 1) << result.output;
}

// --readout: rows from their own poses, camera.yaml states the readout, ground truth is the
// middle row's pose and so the same file as with a global shutter.
TEST(SynthCli, ReadoutRendersRowsAtTheirTimesKeepingGroundTruth) {
  const std::string global = test::TempDir("global"), rolling = test::TempDir("rolling");
  const std::string common = std::string(kSmall) + " --preset hard --exact-depth --seed 4";
  ASSERT_EQ(test::RunVoom("synth --out " + global + common).exit_code, 0);
  const auto result = test::RunVoom("synth --out " + rolling + common + " --readout 0.025");
  ASSERT_EQ(result.exit_code, 0) << result.output;

  EXPECT_EQ(SystemConfig::Load(global + "/camera.yaml").tracking.rolling_shutter_readout, 0.0);
  EXPECT_EQ(SystemConfig::Load(rolling + "/camera.yaml").tracking.rolling_shutter_readout, 0.025);
  EXPECT_NE(ReadAll(rolling + "/camera.yaml").find("Tracking.rollingShutterReadout: 0.025\n"), std::string::npos);
  EXPECT_EQ(ReadAll(global + "/groundtruth.txt"), ReadAll(rolling + "/groundtruth.txt"));

  // Depth of frame 6 is the rendering with one pose per row, and differs from the global one.
  const SynthSetup setup = BuildSynthSetup(Preset::kHard, 4, kFrames, 320, 240);
  const std::vector<Rigid3> rows = RowPoses(Preset::kHard, 4, 6 / 30.0, 0.025, 240);
  const RenderedFrame frame = RenderFrameRowPoses(setup.scene, setup.camera, rows, RenderOptions());
  const TumSequence sequence = TumSequence::Open(rolling);
  const cv::Mat depth16 = cv::imread(sequence.DepthPath(6), cv::IMREAD_UNCHANGED);
  EXPECT_EQ(cv::norm(depth16, DepthToU16(frame.depth, 5000), cv::NORM_INF), 0);
  const cv::Mat global16 = cv::imread(TumSequence::Open(global).DepthPath(6), cv::IMREAD_UNCHANGED);
  EXPECT_GT(cv::norm(depth16, global16, cv::NORM_INF), 0);
}

TEST(SynthCli, BadReadoutIsRefusedNamingTheOption) {
  const std::string out = test::TempDir("bad_readout");
  for (const char* value : {"-0.001", "nan", "inf", "0.034", "1e9"}) {
    const auto result = test::RunVoom("synth --out " + out + kSmall + " --readout " + value);
    EXPECT_NE(result.exit_code, 0) << value;
    EXPECT_NE(result.output.find("--readout"), std::string::npos) << value << "\n" << result.output;
  }
  // One frame interval at 60 fps is 16.7 ms.
  const auto result = test::RunVoom("synth --out " + out + kSmall + " --fps 60 --readout 0.02");
  EXPECT_NE(result.exit_code, 0);
  EXPECT_NE(result.output.find("--readout"), std::string::npos) << result.output;
  EXPECT_FALSE(fs::exists(fs::path(out) / "camera.yaml"));
  EXPECT_FALSE(fs::exists(fs::path(out) / "rgb"));
}

}  // namespace
}  // namespace voom::synth
