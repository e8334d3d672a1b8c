// Camera paths and presets: speed, rotation rate, revisits, preset differences.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <vector>

#include "support/test_support.h"
#include "voom/core/error.h"
#include "voom/synth/generator.h"

namespace voom::synth {
namespace {

constexpr double kFps = 30.0;

struct Motion {
  double mean_speed = 0, p05_speed = 0, p95_speed = 0, max_speed = 0;
  double max_rotation_deg_s = 0, mean_rotation_deg_s = 0;
};

Motion Measure(const std::vector<Rigid3>& path) {
  std::vector<double> speeds;
  Motion m;
  for (size_t i = 1; i < path.size(); ++i) {
    const Rigid3 prev_from_cur = path[i - 1].Inverse() * path[i];
    speeds.push_back(prev_from_cur.TranslationNorm() * kFps);
    const double rate = prev_from_cur.RotationAngle() * kFps * 180.0 / M_PI;
    m.max_rotation_deg_s = std::max(m.max_rotation_deg_s, rate);
    m.mean_rotation_deg_s += rate / (path.size() - 1);
  }
  std::vector<double> sorted = speeds;
  std::sort(sorted.begin(), sorted.end());
  for (double s : speeds) m.mean_speed += s / speeds.size();
  m.p05_speed = sorted[sorted.size() / 20];
  m.p95_speed = sorted[sorted.size() * 19 / 20];
  m.max_speed = sorted.back();
  return m;
}

// Smallest (position gap, angle) over pose pairs more than `min_dt` apart that are within
// `max_distance` and `max_angle_deg`; returns false when no pair qualifies.
bool FindRevisit(const std::vector<Rigid3>& path, double min_dt, double max_distance, double max_angle_deg,
                 int* first, int* second) {
  const int gap = int(std::ceil(min_dt * kFps));
  for (size_t i = 0; i < path.size(); ++i) {
    for (size_t j = i + gap; j < path.size(); ++j) {
      const Rigid3 rel = path[i].Inverse() * path[j];
      if (rel.TranslationNorm() < max_distance && rel.RotationAngle() * 180 / M_PI < max_angle_deg) {
        *first = int(i);
        *second = int(j);
        return true;
      }
    }
  }
  return false;
}

TEST(SynthPath, EasyMotionIsModerateAndHandHeld) {
  const SynthOptions options = PresetOptions(Preset::kEasy);
  EXPECT_EQ(options.frames, 300);
  const auto path = CameraPath(Preset::kEasy, 1, options.frames, kFps);
  const Motion m = Measure(path);
  EXPECT_GE(m.mean_speed, 0.3);
  EXPECT_LE(m.mean_speed, 0.6);
  EXPECT_GE(m.p05_speed, 0.25);  // never stops
  EXPECT_LE(m.p95_speed, 0.65);
  EXPECT_LE(m.max_rotation_deg_s, 30.0);
  EXPECT_GE(m.mean_rotation_deg_s, 5.0);  // it does turn
  // Always looks at the desk: the optical axis passes within 0.5 m of the table centre.
  for (const auto& world_from_cam : path) {
    const Eigen::Vector3d axis = world_from_cam.rotation() * Eigen::Vector3d::UnitZ();
    const Eigen::Vector3d to_table = Eigen::Vector3d(0, 0, 0.75) - world_from_cam.translation();
    const double miss = (to_table - to_table.dot(axis) * axis).norm();
    EXPECT_LT(miss, 0.5);
    EXPECT_GT(world_from_cam.translation().z(), 1.0);
  }
}

TEST(SynthPath, HardMotionIsFasterWithinLimits) {
  const SynthOptions options = PresetOptions(Preset::kHard);
  EXPECT_EQ(options.frames, 900);
  const auto hard = CameraPath(Preset::kHard, 1, options.frames, kFps);
  const auto easy = CameraPath(Preset::kEasy, 1, 300, kFps);
  const Motion mh = Measure(hard), me = Measure(easy);
  EXPECT_GE(mh.mean_speed, 0.3);
  EXPECT_LE(mh.mean_speed, 0.6);
  EXPECT_LE(mh.p95_speed, 0.75);
  EXPECT_LE(mh.max_rotation_deg_s, 40.0);
  EXPECT_GT(mh.mean_speed, me.mean_speed);
  EXPECT_GT(mh.max_rotation_deg_s, me.max_rotation_deg_s + 5.0);
  // The hard path goes all the way around the desk; the easy one stays in front.
  auto azimuth_span = [](const std::vector<Rigid3>& path) {
    double total = 0;
    for (size_t i = 1; i < path.size(); ++i) {
      const Eigen::Vector3d a = path[i - 1].translation(), b = path[i].translation();
      double d = std::atan2(b.y(), b.x()) - std::atan2(a.y(), a.x());
      d = std::remainder(d, 2 * M_PI);
      total += d;
    }
    return std::abs(total) * 180 / M_PI;
  };
  EXPECT_GT(azimuth_span(hard), 360.0);
  double easy_min = 1e9, easy_max = -1e9;
  for (const auto& pose : easy) {
    const double az = std::atan2(pose.translation().y(), pose.translation().x()) * 180 / M_PI;
    easy_min = std::min(easy_min, az);
    easy_max = std::max(easy_max, az);
  }
  EXPECT_LT(easy_max - easy_min, 60.0);
}

TEST(SynthPath, ComesBackToEarlierViews) {
  for (Preset preset : {Preset::kEasy, Preset::kHard}) {
    for (uint64_t seed : {1u, 2u, 3u}) {
      const auto path = CameraPath(preset, seed, PresetOptions(preset).frames, kFps);
      int i = -1, j = -1;
      EXPECT_TRUE(FindRevisit(path, 3.0, 0.3, 20.0, &i, &j)) << PresetName(preset) << " seed " << seed;
      EXPECT_GT(j - i, 90);
    }
  }
}

TEST(SynthPath, IsAPureFunctionOfPresetSeedAndTime) {
  const auto a = CameraPath(Preset::kEasy, 4, 20, kFps);
  const auto b = CameraPath(Preset::kEasy, 4, 40, kFps);
  const auto c = CameraPath(Preset::kEasy, 5, 20, kFps);
  for (int i = 0; i < 20; ++i) {
    EXPECT_EQ(a[i].translation(), b[i].translation());
    EXPECT_EQ(a[i].rotation().coeffs(), b[i].rotation().coeffs());
  }
  // Another seed shakes the hand differently.
  double diff = 0;
  for (int i = 0; i < 20; ++i) diff = std::max(diff, (a[i].translation() - c[i].translation()).norm());
  EXPECT_GT(diff, 1e-3);
  EXPECT_LT(diff, 0.1);
  // Rotations are proper and the camera's x axis stays roughly horizontal (small roll).
  for (const auto& pose : b) {
    const Eigen::Matrix3d r = pose.RotationMatrix();
    EXPECT_NEAR(r.determinant(), 1.0, 1e-9);
    EXPECT_LT(std::abs(r.col(0).z()), std::sin(15 * M_PI / 180));
  }
}

TEST(SynthPresets, DifferAsDocumented) {
  const SynthOptions easy = PresetOptions(Preset::kEasy);
  const SynthOptions hard = PresetOptions(Preset::kHard);
  EXPECT_FALSE(easy.depth_noise.enabled);
  EXPECT_TRUE(hard.depth_noise.enabled);
  EXPECT_GT(hard.frames, 2 * easy.frames);
  EXPECT_GT(hard.detection.box_jitter_px, easy.detection.box_jitter_px);
  EXPECT_GT(hard.detection.miss_rate, easy.detection.miss_rate);
  EXPECT_GT(hard.detection.false_positives, easy.detection.false_positives);
  EXPECT_GT(hard.detection.class_flip_rate, easy.detection.class_flip_rate);
  EXPECT_LT(easy.detection.fp_score_max, easy.detection.score_min);
  EXPECT_NO_THROW(easy.detection.Check());
  EXPECT_EQ(ParsePreset("hard"), Preset::kHard);
  EXPECT_THROW(ParsePreset("medium"), ConfigError);
}

TEST(SynthPresets, CameraIsTumFr1WithoutDistortion) {
  const PinholeCamera camera = SynthCamera();
  EXPECT_EQ(camera.fx, 517.3);
  EXPECT_EQ(camera.fy, 516.5);
  EXPECT_EQ(camera.cx, 318.6);
  EXPECT_EQ(camera.cy, 255.3);
  EXPECT_EQ(camera.width, 640);
  EXPECT_EQ(camera.height, 480);
  EXPECT_FALSE(camera.HasDistortion());
  const SystemConfig config = SynthConfig(camera);
  EXPECT_EQ(config.depth_map_factor, 5000);
  EXPECT_EQ(config.bf, 40);
  EXPECT_EQ(config.th_depth, 40);
  EXPECT_EQ(config.fps, 30);
  EXPECT_NO_THROW(config.Check());
  // config/synthetic.yaml describes the same camera.
  const SystemConfig file = SystemConfig::Load(test::SourceDir() + "/config/synthetic.yaml");
  EXPECT_EQ(file.camera.fx, camera.fx);
  EXPECT_EQ(file.camera.cy, camera.cy);
  EXPECT_EQ(file.camera.width, camera.width);
  EXPECT_FALSE(file.camera.HasDistortion());
  EXPECT_EQ(file.depth_map_factor, config.depth_map_factor);
  EXPECT_EQ(file.bf, config.bf);
  EXPECT_EQ(file.fps, config.fps);
  // Half resolution: same field of view (pixel edges scale, centres move by half a pixel).
  const PinholeCamera half = SynthCamera(320, 240);
  EXPECT_NEAR(half.fx, 517.3 / 2, 1e-12);
  EXPECT_NEAR(half.cx, (318.6 + 0.5) / 2 - 0.5, 1e-12);
}

TEST(SynthOptionsCheck, RejectsBadValues) {
  SynthOptions o = PresetOptions(Preset::kEasy);
  o.out_dir = "/tmp/x";
  EXPECT_NO_THROW(o.Check());
  auto expect_bad = [&](auto mutate) {
    SynthOptions bad = o;
    mutate(bad);
    EXPECT_THROW(bad.Check(), ConfigError);
  };
  expect_bad([](SynthOptions& b) { b.frames = 0; });
  expect_bad([](SynthOptions& b) { b.frames = -5; });
  expect_bad([](SynthOptions& b) { b.width = 0; });
  expect_bad([](SynthOptions& b) { b.out_dir.clear(); });
  expect_bad([](SynthOptions& b) { b.threads = -1; });
  expect_bad([](SynthOptions& b) { b.detection.miss_rate = 1.5; });
  expect_bad([](SynthOptions& b) { b.detection.class_flip_rate = -0.1; });
  expect_bad([](SynthOptions& b) { b.detection.box_jitter_px = std::nan(""); });
  expect_bad([](SynthOptions& b) { b.detection.score_min = 0.9, b.detection.score_max = 0.5; });
  expect_bad([](SynthOptions& b) { b.detection.false_positives = -1; });
}

}  // namespace
}  // namespace voom::synth
