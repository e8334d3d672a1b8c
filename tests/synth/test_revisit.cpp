// The revisit preset: a smooth path whose phases hold what they promise (objects in view
// in A and C, none in B, walls never too close, C repeats A's views), the texture loss of
// the starved revisit (non-object surfaces flatten, objects keep their texture), and
// determinism per seed.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
#include <filesystem>
#include <fstream>
#include <opencv2/imgcodecs.hpp>
#include <set>
#include <sstream>
#include <vector>

#include "support/test_support.h"
#include "voom/core/error.h"
#include "voom/io/tum_sequence.h"
#include "voom/synth/generator.h"

namespace voom::synth {
namespace {

constexpr double kFps = 30.0;
constexpr double kPi = 3.14159265358979323846;
// Phase intervals (seconds) the tests hold the path to.
constexpr double kPhaseAEnd = 4.0;
constexpr double kPhaseBStart = 8.5, kPhaseBEnd = 16.2;
constexpr double kPhaseCStart = 18.5;  // the desk is back in view
constexpr double kTurnEnd = 21.0;      // the turn is over, back on phase A's loop

TEST(SynthRevisit, PresetDefaultsAndNames) {
  const SynthOptions o = PresetOptions(Preset::kRevisit);
  EXPECT_EQ(o.frames, 720);
  EXPECT_TRUE(o.depth_noise.enabled);
  EXPECT_FALSE(o.texture_loss);
  const SynthOptions easy = PresetOptions(Preset::kEasy), hard = PresetOptions(Preset::kHard);
  // Detections between easy and hard.
  EXPECT_GT(o.detection.miss_rate, easy.detection.miss_rate);
  EXPECT_LT(o.detection.miss_rate, hard.detection.miss_rate);
  EXPECT_GT(o.detection.false_positives, easy.detection.false_positives);
  EXPECT_LT(o.detection.false_positives, hard.detection.false_positives);
  EXPECT_GT(o.detection.class_flip_rate, easy.detection.class_flip_rate);
  EXPECT_LT(o.detection.class_flip_rate, hard.detection.class_flip_rate);
  EXPECT_EQ(ParsePreset("revisit"), Preset::kRevisit);
  EXPECT_STREQ(PresetName(Preset::kRevisit), "revisit");
  EXPECT_DOUBLE_EQ(PathPeriod(Preset::kRevisit) * kFps, o.frames);
  // Texture loss belongs to the revisit preset only; the residual is a contrast.
  SynthOptions bad = easy;
  bad.out_dir = "/tmp/x";
  bad.texture_loss = true;
  EXPECT_THROW(bad.Check(), ConfigError);
  SynthOptions good = o;
  good.out_dir = "/tmp/x";
  good.texture_loss = true;
  EXPECT_NO_THROW(good.Check());
  good.texture_residual = 1.5;
  EXPECT_THROW(good.Check(), ConfigError);
}

TEST(SynthRevisit, PathIsSmoothWithBoundedRates) {
  for (uint64_t seed : {1u, 2u, 3u, 4u, 5u}) {
    const auto path = CameraPath(Preset::kRevisit, seed, PresetOptions(Preset::kRevisit).frames, kFps);
    double max_speed = 0, max_rate = 0, max_accel = 0, max_angular_accel = 0, mean_speed = 0;
    Eigen::Vector3d prev_velocity = Eigen::Vector3d::Zero(), prev_omega = Eigen::Vector3d::Zero();
    for (size_t i = 1; i < path.size(); ++i) {
      const Eigen::Vector3d velocity = (path[i].translation() - path[i - 1].translation()) * kFps;
      const Eigen::AngleAxisd aa(path[i - 1].rotation().inverse() * path[i].rotation());
      const Eigen::Vector3d omega = path[i - 1].rotation() * (aa.axis() * aa.angle() * kFps);  // world
      max_speed = std::max(max_speed, velocity.norm());
      mean_speed += velocity.norm() / (path.size() - 1);
      max_rate = std::max(max_rate, omega.norm());
      if (i > 1) {
        max_accel = std::max(max_accel, (velocity - prev_velocity).norm() * kFps);
        max_angular_accel = std::max(max_angular_accel, (omega - prev_omega).norm() * kFps);
      }
      prev_velocity = velocity;
      prev_omega = omega;
    }
    std::printf("seed %d: speed mean %.2f max %.2f m/s, rate max %.2f rad/s, accel max %.2f m/s^2, "
                "angular accel max %.2f rad/s^2\n",
                int(seed), mean_speed, max_speed, max_rate, max_accel, max_angular_accel);
    EXPECT_GT(mean_speed, 0.12) << seed;  // it keeps moving
    EXPECT_LT(max_speed, 0.8) << seed;
    EXPECT_LT(max_rate, 1.0) << seed;  // below ~57 deg/s
    EXPECT_LT(max_accel, 3.0) << seed;
    EXPECT_LT(max_angular_accel, 4.0) << seed;
  }
}

TEST(SynthRevisit, TurnIsOneFullSmoothTurn) {
  EXPECT_EQ(RevisitTurn(0.0), 0.0);
  EXPECT_EQ(RevisitTurn(4.0), 0.0);
  EXPECT_EQ(RevisitTurn(21.0), 1.0);
  EXPECT_EQ(RevisitTurn(24.0), 1.0);
  EXPECT_NEAR(RevisitTurn(12.5), 0.5, 1e-12);  // symmetric
  double prev = 0;
  for (double t = 4.0; t <= 21.0; t += 0.01) {
    const double u = RevisitTurn(t);
    EXPECT_GE(u, prev - 1e-15);
    prev = u;
  }
  // Zero rate at both ends: the turn starts and stops smoothly.
  EXPECT_LT(RevisitTurn(4.1) * 2 * kPi, 1e-3);
  EXPECT_GT(1 - RevisitTurn(20.9), 0);
  EXPECT_LT((1 - RevisitTurn(20.9)) * 2 * kPi, 1e-3);
}

struct View {
  double seconds = 0;
  int objects = 0;            // objects with at least kMinPixels visible pixels
  double min_depth = 1e9;     // m, over all pixels (exact depth)
  double mean_depth = 0;
};

// A 160x120 rendering (exact depth) of every `step`-th frame: objects in view, nearest surface.
std::vector<View> Views(uint64_t seed, int step) {
  const int frames = PresetOptions(Preset::kRevisit).frames;
  const SynthSetup setup = BuildSynthSetup(Preset::kRevisit, seed, frames, 160, 120);
  // 150 px at 640x480 (the detector's default minimum) is ~10 px at 160x120.
  constexpr int kMinPixels = 10;
  std::vector<View> views;
  RenderOptions options;
  options.threads = 2;
  for (int i = 0; i < frames; i += step) {
    const RenderedFrame frame =
        RenderFrame(setup.scene, setup.camera, setup.trajectory[i].world_from_cam, options);
    View view;
    view.seconds = i / kFps;
    std::vector<int> counts(256, 0);
    for (int v = 0; v < frame.instances.rows; ++v)
      for (int u = 0; u < frame.instances.cols; ++u) ++counts[frame.instances.at<uint8_t>(v, u)];
    for (int id = 1; id < 256; ++id) view.objects += counts[id] >= kMinPixels;
    double min_depth = 1e9, sum = 0;
    for (int v = 0; v < frame.depth.rows; ++v)
      for (int u = 0; u < frame.depth.cols; ++u) {
        min_depth = std::min(min_depth, double(frame.depth.at<float>(v, u)));
        sum += frame.depth.at<float>(v, u);
      }
    view.min_depth = min_depth;
    view.mean_depth = sum / frame.depth.total();
    views.push_back(view);
  }
  return views;
}

TEST(SynthRevisit, PhasesSeeObjectsThenOnlyWallsThenObjectsAgain) {
  for (uint64_t seed : {1u, 2u, 3u}) {
    const std::vector<View> views = Views(seed, 6);
    const int total = int(BuildDefaultScene(seed).objects().size());
    int min_a = 1 << 30, max_b = 0, min_c = 1 << 30;
    double nearest = 1e9;
    for (const View& view : views) {
      if (std::getenv("VOOM_PRINT_VIEWS"))
        std::printf("seed %d t %.1f objects %d min depth %.2f mean %.2f\n", int(seed), view.seconds, view.objects,
                    view.min_depth, view.mean_depth);
      nearest = std::min(nearest, view.min_depth);
      if (view.seconds <= kPhaseAEnd) min_a = std::min(min_a, view.objects);
      if (view.seconds >= kPhaseBStart && view.seconds <= kPhaseBEnd) max_b = std::max(max_b, view.objects);
      if (view.seconds >= kPhaseCStart) min_c = std::min(min_c, view.objects);
    }
    std::printf("seed %d: objects in view: phase A >= %d, phase B <= %d, phase C >= %d of %d; nearest "
                "surface %.2f m\n",
                int(seed), min_a, max_b, min_c, total, nearest);
    EXPECT_GE(min_a, total * 2 / 3) << seed;
    EXPECT_EQ(max_b, 0) << seed;
    EXPECT_GE(min_c, total * 2 / 3) << seed;
    EXPECT_GT(nearest, 0.6) << seed;
  }
}

// Phase C comes back to phase A's views: every C frame has an A frame within 0.25 m and
// 15 degrees (ORB descriptors need a similar view to match the old points).
TEST(SynthRevisit, PhaseCRepeatsPhaseAViews) {
  for (uint64_t seed : {1u, 2u, 3u, 4u, 5u}) {
    const auto path = CameraPath(Preset::kRevisit, seed, PresetOptions(Preset::kRevisit).frames, kFps);
    double worst_distance = 0, worst_angle = 0;
    for (int j = int(kTurnEnd * kFps); j < int(path.size()); ++j) {
      // The nearest A view, by distance plus angle (1 m ~ 60 deg).
      double best = 1e9, distance = 0, angle = 0;
      for (int i = 0; i <= int(kPhaseAEnd * kFps); ++i) {
        const Rigid3 rel = path[i].Inverse() * path[j];
        const double a = rel.RotationAngle() * 180 / kPi;
        if (rel.TranslationNorm() + a / 60.0 < best) {
          best = rel.TranslationNorm() + a / 60.0;
          distance = rel.TranslationNorm();
          angle = a;
        }
      }
      worst_distance = std::max(worst_distance, distance);
      worst_angle = std::max(worst_angle, angle);
    }
    std::printf("seed %d: phase C frames are within %.3f m and %.1f deg of a phase-A frame\n", int(seed),
                worst_distance, worst_angle);
    EXPECT_LT(worst_distance, 0.25) << seed;
    EXPECT_LT(worst_angle, 15.0) << seed;
  }
}

TEST(SynthRevisit, TextureLossScheduleIsInPhaseC) {
  for (double t = 0; t < 18.5; t += 0.1) EXPECT_EQ(RevisitTextureLoss(t), 0.0) << t;
  for (double t = 19.5; t <= 24; t += 0.1) EXPECT_EQ(RevisitTextureLoss(t), 1.0) << t;
  double prev = 0;
  for (double t = 18.5; t <= 19.5; t += 0.01) {
    const double f = RevisitTextureLoss(t);
    EXPECT_GE(f, prev);
    EXPECT_LT(f - prev, 0.02);  // no jump
    prev = f;
  }
  // The loss begins once the desk objects are back in view.
  for (uint64_t seed : {1u, 4u, 5u})
    for (const View& view : Views(seed, 6))
      if (RevisitTextureLoss(view.seconds) > 0) { EXPECT_GE(view.objects, 8) << seed << " " << view.seconds; }
}

// Gradient energy (squared Sobel of the grey image) over the pixels of `mask`, per pixel.
double GradientEnergy(const cv::Mat& color, const cv::Mat& mask) {
  cv::Mat gray, gx, gy;
  cv::cvtColor(color, gray, cv::COLOR_BGR2GRAY);
  cv::Sobel(gray, gx, CV_32F, 1, 0);
  cv::Sobel(gray, gy, CV_32F, 0, 1);
  double sum = 0;
  int n = 0;
  for (int v = 0; v < gray.rows; ++v)
    for (int u = 0; u < gray.cols; ++u)
      if (mask.at<uint8_t>(v, u)) {
        sum += gx.at<float>(v, u) * gx.at<float>(v, u) + gy.at<float>(v, u) * gy.at<float>(v, u);
        ++n;
      }
  return n > 0 ? sum / n : 0;
}

// Pixels of one kind (objects or not) at least 3 px from any other kind and from depth edges,
// so the silhouettes and plane corners (which the texture loss keeps) do not count.
cv::Mat InteriorMask(const RenderedFrame& frame, bool objects) {
  cv::Mat kind = objects ? (frame.instances > 0) : (frame.instances == 0);
  cv::Mat dzx, dzy, edges;
  cv::Sobel(frame.depth, dzx, CV_32F, 1, 0);
  cv::Sobel(frame.depth, dzy, CV_32F, 0, 1);
  cv::Mat jump = cv::abs(dzx) + cv::abs(dzy);
  cv::Mat relative = jump / (frame.depth + 1e-3f);
  edges = relative > 0.02;  // a depth step or a crease
  cv::Mat inside = kind & ~edges;
  cv::erode(inside, inside, cv::getStructuringElement(cv::MORPH_RECT, {7, 7}));
  return inside;
}

TEST(SynthRevisit, TextureLossFlattensRoomAndTableButNotObjects) {
  const SynthOptions preset = PresetOptions(Preset::kRevisit);
  const SynthSetup setup = BuildSynthSetup(Preset::kRevisit, 2, preset.frames, 320, 240);
  const int frame = int(21.0 * kFps);  // phase C, texture fully lost
  RenderOptions full;
  full.threads = 2;
  RenderOptions lost = full;
  lost.surface_texture = 1.0 - RevisitTextureLoss(21.0) * (1.0 - preset.texture_residual);
  EXPECT_NEAR(lost.surface_texture, 0.15, 1e-12);
  const Rigid3& pose = setup.trajectory[frame].world_from_cam;
  const RenderedFrame a = RenderFrame(setup.scene, setup.camera, pose, full);
  const RenderedFrame b = RenderFrame(setup.scene, setup.camera, pose, lost);
  // Geometry and instances do not change.
  EXPECT_EQ(cv::norm(a.depth, b.depth, cv::NORM_INF), 0);
  EXPECT_EQ(cv::norm(a.instances, b.instances, cv::NORM_INF), 0);
  const cv::Mat room = InteriorMask(a, false), objects = InteriorMask(a, true);
  ASSERT_GT(cv::countNonZero(room), 5000);
  ASSERT_GT(cv::countNonZero(objects), 1000);
  const double room_before = GradientEnergy(a.color, room), room_after = GradientEnergy(b.color, room);
  const double objects_before = GradientEnergy(a.color, objects);
  const double objects_after = GradientEnergy(b.color, objects);
  std::printf("gradient energy per pixel: room and table %.1f -> %.1f (%.3f), objects %.1f -> %.1f\n",
              room_before, room_after, room_after / room_before, objects_before, objects_after);
  // Contrast 0.15 scales the texture's gradients by 0.15 (energy by 0.0225); shading and
  // 8-bit rounding leave a little more.
  EXPECT_LT(room_after, 0.06 * room_before);
  EXPECT_EQ(objects_after, objects_before);
  // Object pixels are unchanged, the others keep their mean colour (at their distance): the
  // mean brightness of the room pixels moves by less than 3 grey levels.
  cv::Mat gray_a, gray_b;
  cv::cvtColor(a.color, gray_a, cv::COLOR_BGR2GRAY);
  cv::cvtColor(b.color, gray_b, cv::COLOR_BGR2GRAY);
  EXPECT_NEAR(cv::mean(gray_a, room)[0], cv::mean(gray_b, room)[0], 3.0);
  EXPECT_EQ(cv::norm(a.color, b.color, cv::NORM_INF, a.instances > 0), 0);
  // Full contrast is the plain renderer, byte for byte.
  RenderOptions one = full;
  one.surface_texture = 1.0;
  EXPECT_EQ(cv::norm(a.color, RenderFrame(setup.scene, setup.camera, pose, one).color, cv::NORM_INF), 0);
}

TEST(SynthRevisit, PathIsDeterministicPerSeed) {
  const auto a = CameraPath(Preset::kRevisit, 7, 720, kFps);
  const auto b = CameraPath(Preset::kRevisit, 7, 720, kFps);
  const auto c = CameraPath(Preset::kRevisit, 8, 720, kFps);
  double diff = 0;
  for (int i = 0; i < 720; ++i) {
    EXPECT_EQ(a[i].translation(), b[i].translation());
    EXPECT_EQ(a[i].rotation().coeffs(), b[i].rotation().coeffs());
    diff = std::max(diff, (a[i].translation() - c[i].translation()).norm());
  }
  // Another seed shakes the hand differently, by centimetres.
  EXPECT_GT(diff, 1e-3);
  EXPECT_LT(diff, 0.15);
}

// The generator applies the schedule: at 2 frames/s (the path is a function of time) the
// whole preset is 48 small frames; phases A and B are rendered with full texture, the end
// of phase C with the residual contrast, and a second run gives the same bytes.
TEST(SynthRevisit, GeneratorLosesTextureInPhaseCOnlyAndIsDeterministic) {
  auto generate = [](const std::string& out) {
    SynthOptions o = PresetOptions(Preset::kRevisit);
    o.out_dir = out;
    o.fps = 2.0;
    o.frames = 48;
    o.width = 160;
    o.height = 120;
    o.seed = 3;
    o.texture_loss = true;
    o.threads = 2;
    GenerateSequence(o);
    return o;
  };
  const std::string a = test::TempDir("revisit_a"), b = test::TempDir("revisit_b");
  const SynthOptions options = generate(a);
  generate(b);
  const TumSequence sequence = TumSequence::Open(a);
  ASSERT_EQ(sequence.size(), 48u);
  const SynthSetup setup = BuildSynthSetup(Preset::kRevisit, 3, 48, 160, 120, 2.0);
  auto read_file = [](const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    std::ostringstream s;
    s << in.rdbuf();
    return s.str();
  };
  for (int i : {2, 20, 36, 38, 42, 47}) {  // 1 s, 10 s (B), 18 s, 19 s (fading), 21 s, 23.5 s
    RenderOptions render;
    render.surface_texture = 1.0 - RevisitTextureLoss(i / 2.0) * (1.0 - options.texture_residual);
    const RenderedFrame expected =
        RenderFrame(setup.scene, setup.camera, setup.trajectory[i].world_from_cam, render);
    const cv::Mat color = cv::imread(sequence.RgbPath(i), cv::IMREAD_UNCHANGED);
    EXPECT_EQ(cv::norm(color, expected.color, cv::NORM_INF), 0) << i;
    EXPECT_EQ(render.surface_texture == 1.0, i / 2.0 < 18.5) << i;
    EXPECT_EQ(read_file(sequence.RgbPath(i)), read_file(b + "/rgb/" + std::filesystem::path(sequence.RgbPath(i)).filename().string())) << i;
  }
  EXPECT_EQ(read_file(a + "/detections.json"), read_file(b + "/detections.json"));
  EXPECT_EQ(read_file(a + "/groundtruth.txt"), read_file(b + "/groundtruth.txt"));
}

}  // namespace
}  // namespace voom::synth
