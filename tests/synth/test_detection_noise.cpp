// Detection noise: misses, flips, jitter, false positives, scores.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <vector>

#include "voom/core/error.h"
#include "voom/synth/detector.h"

namespace voom::synth {
namespace {

std::vector<InstanceDetection> Truth() {
  std::vector<InstanceDetection> truth;
  for (int i = 0; i < 10; ++i) {
    InstanceDetection t;
    t.object_id = i + 1;
    t.category = 40 + i;
    t.visible_pixels = 1000;
    Detection& d = t.detection;
    d.category_id = t.category;
    d.score = 1;
    d.x1 = 50 + 40 * i;
    d.y1 = 100;
    d.x2 = d.x1 + 30 + i;
    d.y2 = 160;
    d.ellipse_cx = 0.5 * (d.x1 + d.x2);
    d.ellipse_cy = 130;
    d.ellipse_w = 50;
    d.ellipse_h = 20;
    d.ellipse_theta = 1.2;
    truth.push_back(t);
  }
  return truth;
}

std::vector<int> CategoriesOf(const std::vector<InstanceDetection>& truth) {
  std::vector<int> categories;
  for (const auto& t : truth) categories.push_back(t.category);
  return categories;
}

// Half-extents of an ellipse's bounding box: sqrt(a^2 cos^2 + b^2 sin^2), ...
Eigen::Vector2d Extents(const Detection& d) {
  const double a = d.ellipse_w / 2, b = d.ellipse_h / 2, c = std::cos(d.ellipse_theta),
               s = std::sin(d.ellipse_theta);
  return {std::sqrt(a * a * c * c + b * b * s * s), std::sqrt(a * a * s * s + b * b * c * c)};
}

TEST(SynthDetectionNoise, CleanOptionsKeepTruthExactly) {
  DetectionNoiseOptions clean;
  clean.score_min = clean.score_max = 0.8;
  const auto truth = Truth();
  const auto out = ApplyDetectionNoise(truth, clean, {}, 640, 480, 1, 0);
  ASSERT_EQ(out.size(), truth.size());
  for (size_t i = 0; i < out.size(); ++i) {
    EXPECT_EQ(out[i].category_id, truth[i].detection.category_id);
    EXPECT_EQ(out[i].x1, truth[i].detection.x1);
    EXPECT_EQ(out[i].ellipse_theta, truth[i].detection.ellipse_theta);
    EXPECT_DOUBLE_EQ(out[i].score, 0.8);
  }
}

TEST(SynthDetectionNoise, RatesMatchOverManyFrames) {
  DetectionNoiseOptions noise;
  noise.miss_rate = 0.2;
  noise.class_flip_rate = 0.3;
  noise.false_positives = 1.5;
  noise.score_min = 0.5;
  noise.score_max = 0.9;
  noise.fp_score_min = 0.1;
  noise.fp_score_max = 0.3;
  const auto truth = Truth();
  const std::vector<int> categories = CategoriesOf(truth);
  int kept = 0, flipped = 0, false_pos = 0;
  const int frames = 2000;
  for (int f = 0; f < frames; ++f) {
    const auto out = ApplyDetectionNoise(truth, noise, categories, 640, 480, 42, f);
    for (size_t i = 1; i < out.size(); ++i) EXPECT_GE(out[i - 1].score, out[i].score);  // sorted
    for (const Detection& d : out) {
      EXPECT_GE(d.x1, 0);
      EXPECT_LE(d.x2, 640);
      EXPECT_LE(d.y2, 480);
      EXPECT_LT(d.x1, d.x2);
      if (d.score >= 0.5) {
        ++kept;
        // Which truth is it? Boxes are 40 px apart without jitter.
        const int index = int(std::lround((d.x1 - 50) / 40.0));
        ASSERT_GE(index, 0);
        ASSERT_LT(index, 10);
        if (d.category_id != truth[index].category) {
          ++flipped;
          EXPECT_NE(std::find(categories.begin(), categories.end(), d.category_id), categories.end());
        }
        EXPECT_LE(d.score, 0.9);
      } else {
        ++false_pos;
        EXPECT_GE(d.score, 0.1);
        EXPECT_LE(d.score, 0.3);
        EXPECT_GE(d.category_id, 0);
        EXPECT_LT(d.category_id, 80);
      }
    }
  }
  const double n = frames * 10.0;
  EXPECT_NEAR(kept / n, 0.8, 0.02);
  EXPECT_NEAR(flipped / double(kept), 0.3, 0.02);
  EXPECT_NEAR(false_pos / double(frames), 1.5, 0.1);
}

TEST(SynthDetectionNoise, FlipRunsPersistPerObject) {
  DetectionNoiseOptions noise;
  noise.class_flip_rate = 0.3;
  noise.class_flip_run = 20;
  const auto truth = Truth();
  const std::vector<int> categories = CategoriesOf(truth);
  const int frames = 2000;
  std::vector<int> last(truth.size(), -1);
  int changes = 0, flipped = 0, total = 0;
  for (int f = 0; f < frames; ++f) {
    const auto out = ApplyDetectionNoise(truth, noise, categories, 640, 480, 42, f);
    ASSERT_EQ(out.size(), truth.size());
    for (const Detection& d : out) {
      const size_t index = size_t(std::lround((d.x1 - 50) / 40.0));
      ASSERT_LT(index, truth.size());
      if (last[index] >= 0 && last[index] != d.category_id) ++changes;
      last[index] = d.category_id;
      flipped += d.category_id != truth[index].category ? 1 : 0;
      ++total;
    }
  }
  // The rate is kept; the category changes at most at run boundaries (one per 20 frames).
  EXPECT_NEAR(flipped / double(total), 0.3, 0.04);
  EXPECT_LE(changes, int(truth.size()) * (frames / 20 + 1));
  EXPECT_GT(changes, int(truth.size()) * frames / 20 / 4);  // but they do change
  noise.class_flip_run = 0;
  EXPECT_THROW(noise.Check(), ConfigError);
}

TEST(SynthDetectionNoise, JitterMovesBoxAndEllipseTogether) {
  DetectionNoiseOptions noise;
  noise.box_jitter_px = 3.0;
  const auto truth = Truth();
  double sum_sq = 0;
  int count = 0;
  for (int f = 0; f < 300; ++f) {
    const auto out = ApplyDetectionNoise(truth, noise, {}, 640, 480, 7, f);
    ASSERT_EQ(out.size(), truth.size());
    for (const Detection& d : out) {
      const int index = int(std::lround((d.x1 - 50) / 40.0));
      const Detection& t = truth[index].detection;
      sum_sq += (d.x1 - t.x1) * (d.x1 - t.x1) + (d.y2 - t.y2) * (d.y2 - t.y2);
      count += 2;
      // The ellipse follows the box's affine change: its extents scale with the box size
      // and its centre keeps its place relative to the box.
      const Eigen::Vector2d e0 = Extents(t), e1 = Extents(d);
      EXPECT_NEAR(e1.x() / e0.x(), d.BoxWidth() / t.BoxWidth(), 1e-9);
      EXPECT_NEAR(e1.y() / e0.y(), d.BoxHeight() / t.BoxHeight(), 1e-9);
      EXPECT_NEAR(d.ellipse_cx - 0.5 * (d.x1 + d.x2),
                  (t.ellipse_cx - 0.5 * (t.x1 + t.x2)) * d.BoxWidth() / t.BoxWidth(), 1e-9);
      EXPECT_GE(d.ellipse_theta, 0);
      EXPECT_LT(d.ellipse_theta, M_PI);
    }
  }
  EXPECT_NEAR(std::sqrt(sum_sq / count), 3.0, 0.3);
}

TEST(SynthDetectionNoise, DeterministicPerSeedAndFrame) {
  DetectionNoiseOptions noise;
  noise.box_jitter_px = 2;
  noise.miss_rate = 0.3;
  noise.false_positives = 2;
  noise.class_flip_rate = 0.2;
  const auto truth = Truth();
  const auto a = ApplyDetectionNoise(truth, noise, {1, 2}, 640, 480, 5, 3);
  const auto b = ApplyDetectionNoise(truth, noise, {1, 2}, 640, 480, 5, 3);
  const auto c = ApplyDetectionNoise(truth, noise, {1, 2}, 640, 480, 5, 4);
  ASSERT_EQ(a.size(), b.size());
  for (size_t i = 0; i < a.size(); ++i) {
    EXPECT_EQ(a[i].x1, b[i].x1);
    EXPECT_EQ(a[i].score, b[i].score);
    EXPECT_EQ(a[i].category_id, b[i].category_id);
  }
  bool differs = a.size() != c.size();
  for (size_t i = 0; !differs && i < a.size(); ++i) differs = a[i].x1 != c[i].x1;
  EXPECT_TRUE(differs);
}

}  // namespace
}  // namespace voom::synth
