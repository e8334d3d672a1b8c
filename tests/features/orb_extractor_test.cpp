#include "voom/features/orb_extractor.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <numeric>
#include <string>

#include <gtest/gtest.h>
#include <opencv2/features2d.hpp>
#include <opencv2/imgproc.hpp>

#include "feature_test_util.h"
#include "voom/core/error.h"
#include "voom/core/timing.h"
#include "voom/features/orb_matcher.h"

namespace voom {
namespace {

// Checks the ORB-SLAM2 properties of one extraction: count, spread over the image,
// spread over the levels, valid geometry.
void ExpectWellDistributed(const OrbExtractor& extractor, const cv::Mat& gray,
                           const std::vector<cv::KeyPoint>& keypoints, const std::vector<Descriptor>& descriptors) {
  const int target = extractor.options().num_features;
  ASSERT_EQ(keypoints.size(), descriptors.size());
  EXPECT_GE(static_cast<int>(keypoints.size()), target * 95 / 100);
  EXPECT_LE(static_cast<int>(keypoints.size()), target);

  // Spread: a 4x4 grid over the image, nearly every cell has features.
  int cells[16] = {0};
  std::vector<int> per_level(extractor.options().num_levels, 0);
  for (const cv::KeyPoint& kp : keypoints) {
    ASSERT_GE(kp.octave, 0);
    ASSERT_LT(kp.octave, extractor.options().num_levels);
    ++per_level[kp.octave];
    const float margin = kOrbEdgeThreshold * extractor.scales().scale_factors[kp.octave] - 2.0f;
    EXPECT_GE(kp.pt.x, margin);
    EXPECT_GE(kp.pt.y, margin);
    EXPECT_LE(kp.pt.x, gray.cols - 1 - margin);
    EXPECT_LE(kp.pt.y, gray.rows - 1 - margin);
    EXPECT_GE(kp.angle, 0.0f);
    EXPECT_LT(kp.angle, 360.0f);
    EXPECT_FLOAT_EQ(kp.size, kOrbPatchSize * extractor.scales().scale_factors[kp.octave]);
    const int cx = std::min(3, static_cast<int>(kp.pt.x * 4 / gray.cols));
    const int cy = std::min(3, static_cast<int>(kp.pt.y * 4 / gray.rows));
    ++cells[cy * 4 + cx];
  }
  EXPECT_GE(std::count_if(cells, cells + 16, [](int c) { return c > 0; }), 13);
  // Every level is used, roughly in the geometric proportion of the quota.
  const std::vector<int>& quota = extractor.features_per_level();
  for (size_t l = 0; l < per_level.size(); ++l) {
    EXPECT_GT(per_level[l], 0) << "level " << l;
    EXPECT_LE(per_level[l], quota[l]) << "level " << l;
    EXPECT_GE(per_level[l], quota[l] * 8 / 10) << "level " << l;
  }
  for (size_t l = 1; l < per_level.size(); ++l) EXPECT_LT(per_level[l], per_level[l - 1] + 5);
}

TEST(OrbExtractor, FeaturesPerLevelIsGeometricAndSumsToTotal) {
  const std::vector<int> per_level = FeaturesPerLevel(1000, 8, 1.2);
  ASSERT_EQ(per_level.size(), 8u);
  EXPECT_EQ(std::accumulate(per_level.begin(), per_level.end(), 0), 1000);
  EXPECT_EQ(per_level[0], 217);  // 1000 (1 - 1/1.2) / (1 - 1.2^-8)
  for (int l = 1; l < 7; ++l) EXPECT_NEAR(per_level[l], per_level[l - 1] / 1.2, 1.0);
}

TEST(OrbExtractor, ScalePyramidTables) {
  const ScalePyramid s = ScalePyramid::Make(8, 1.2);
  ASSERT_EQ(s.scale_factors.size(), 8u);
  for (int l = 0; l < 8; ++l) {
    EXPECT_NEAR(s.scale_factors[l], std::pow(1.2, l), 1e-5);
    EXPECT_NEAR(s.level_sigma2[l], std::pow(1.2, 2 * l), 1e-4);
    EXPECT_NEAR(s.inv_scale_factors[l] * s.scale_factors[l], 1.0, 1e-6);
    EXPECT_NEAR(s.inv_level_sigma2[l] * s.level_sigma2[l], 1.0, 1e-6);
  }
  EXPECT_NEAR(s.log_scale_factor, std::log(1.2), 1e-7);
}

TEST(OrbExtractor, RejectsBadInputAndOptions) {
  OrbOptions bad;
  bad.scale_factor = 1.0;
  EXPECT_THROW(OrbExtractor{bad}, ConfigError);
  OrbExtractor extractor{OrbOptions()};
  std::vector<cv::KeyPoint> kps;
  std::vector<Descriptor> desc;
  EXPECT_THROW(extractor.Extract(cv::Mat(), &kps, &desc), InputError);
  EXPECT_THROW(extractor.Extract(cv::Mat(480, 640, CV_8UC3, cv::Scalar(0)), &kps, &desc), InputError);
  // A flat image has no corners: nothing, and no crash.
  extractor.Extract(cv::Mat(480, 640, CV_8UC1, cv::Scalar(77)), &kps, &desc);
  EXPECT_TRUE(kps.empty());
  // A tiny image (smaller than the edge margin at most levels) works too.
  extractor.Extract(test::SyntheticTexture(60, 50, 3), &kps, &desc);
  EXPECT_EQ(kps.size(), desc.size());
}

TEST(OrbExtractor, QuadtreeKeepsBestPerNodeAndSpreads) {
  // A dense cluster of strong corners in one corner and sparse weak ones elsewhere: a
  // keep-the-strongest selection would take only the cluster; the quadtree must not.
  std::vector<cv::KeyPoint> corners;
  for (int y = 0; y < 20; ++y) {
    for (int x = 0; x < 20; ++x) corners.emplace_back(cv::Point2f(20.0f + x, 20.0f + y), 7.0f, -1.0f, 100.0f + x + y);
  }
  for (int y = 0; y < 8; ++y) {
    for (int x = 0; x < 8; ++x) corners.emplace_back(cv::Point2f(100.0f + 60 * x, 80.0f + 50 * y), 7.0f, -1.0f, 10.0f);
  }
  const std::vector<int> kept = DistributeQuadtree(corners, cv::Rect2f(19, 19, 602, 442), 100);
  EXPECT_EQ(kept.size(), 100u);
  const int sparse = static_cast<int>(std::count_if(kept.begin(), kept.end(), [](int i) { return i >= 400; }));
  EXPECT_GE(sparse, 60);  // nearly all of the 64 isolated corners survive
  // The strongest corner of all is always kept (it wins its node at every depth).
  EXPECT_NE(std::find(kept.begin(), kept.end(), 399), kept.end());
  // Duplicated positions terminate.
  std::vector<cv::KeyPoint> same(50, cv::KeyPoint(cv::Point2f(30, 30), 7.0f, -1.0f, 5.0f));
  EXPECT_EQ(DistributeQuadtree(same, cv::Rect2f(19, 19, 100, 100), 10).size(), 1u);
}

TEST(OrbExtractor, OrientationAndDescriptorMatchOpenCvOrb) {
  // On one level OpenCV's ORB computes the same intensity-centroid angle and the same
  // rotated BRIEF on the 7x7 sigma-2 blurred image; agreement checks the disc, the
  // pattern table and the steering.
  const cv::Mat gray = test::SyntheticTexture(640, 480, 11);
  cv::Ptr<cv::ORB> orb = cv::ORB::create(500, 1.2f, 1, kOrbEdgeThreshold, 0, 2, cv::ORB::FAST_SCORE, 31, 20);
  std::vector<cv::KeyPoint> kps;
  cv::Mat cv_desc;
  orb->detectAndCompute(gray, cv::noArray(), kps, cv_desc);
  ASSERT_GT(kps.size(), 300u);
  // OpenCV ORB blurs each level as a view into its padded pyramid image; OpenCV's blur
  // of a non-contiguous view rounds differently (by 1 grey level) from the blur of a
  // whole image, so the reference blur is made the same way here. (The extractor blurs
  // whole levels, as ORB-SLAM2 does.)
  cv::Mat padded;
  cv::copyMakeBorder(gray, padded, 32, 32, 32, 32, cv::BORDER_REFLECT_101);
  cv::Mat view = padded(cv::Rect(32, 32, gray.cols, gray.rows));
  cv::Mat blurred;
  cv::GaussianBlur(view, blurred, cv::Size(7, 7), 2, 2, cv::BORDER_REFLECT_101);
  int identical = 0;
  for (size_t i = 0; i < kps.size(); ++i) {
    const cv::Point p(cvRound(kps[i].pt.x), cvRound(kps[i].pt.y));
    EXPECT_NEAR(OrbOrientation(gray, p), kps[i].angle, 1e-3);
    const Descriptor d = OrbDescriptor(blurred, p, kps[i].angle);
    Descriptor ref;
    std::copy(cv_desc.ptr<uint8_t>(static_cast<int>(i)), cv_desc.ptr<uint8_t>(static_cast<int>(i)) + 32, ref.begin());
    identical += (d == ref);
  }
  EXPECT_EQ(identical, static_cast<int>(kps.size()));
}

TEST(OrbExtractor, SyntheticImageIsWellDistributed) {
  OrbExtractor extractor{OrbOptions()};
  const cv::Mat gray = test::SyntheticTexture(640, 480, 5);
  std::vector<cv::KeyPoint> kps;
  std::vector<Descriptor> desc;
  extractor.Extract(gray, &kps, &desc);
  ExpectWellDistributed(extractor, gray, kps, desc);
}

// The reference DetectCellCorners must equal: one whole-view FAST pass at the lenient
// threshold, a cell keeping its corners at the strict threshold or, without any, all of them.
std::vector<cv::KeyPoint> OnePassCellCorners(const cv::Mat& view, int strict, int lenient) {
  std::vector<cv::KeyPoint> all, kept;
  cv::FAST(view, all, std::min(lenient, strict), true);
  const int num_cols = std::max(1, view.cols / kOrbCellSize), num_rows = std::max(1, view.rows / kOrbCellSize);
  const int cell_w = (view.cols + num_cols - 1) / num_cols, cell_h = (view.rows + num_rows - 1) / num_rows;
  auto cell_of = [&](const cv::KeyPoint& c) {
    const int cx = std::min(std::max(static_cast<int>(c.pt.x) - 3, 0) / cell_w, num_cols - 1);
    const int cy = std::min(std::max(static_cast<int>(c.pt.y) - 3, 0) / cell_h, num_rows - 1);
    return cy * num_cols + cx;
  };
  std::vector<char> has_strict(num_cols * num_rows, 0);
  for (const cv::KeyPoint& c : all) {
    if (c.response >= strict) has_strict[cell_of(c)] = 1;
  }
  for (const cv::KeyPoint& c : all) {
    if (c.response >= strict || !has_strict[cell_of(c)]) kept.push_back(c);
  }
  return kept;
}

void ExpectSameCorners(const std::vector<cv::KeyPoint>& a, const std::vector<cv::KeyPoint>& b, const std::string& what) {
  ASSERT_EQ(a.size(), b.size()) << what;
  for (size_t i = 0; i < a.size(); ++i) {
    ASSERT_EQ(a[i].pt, b[i].pt) << what << " corner " << i;
    ASSERT_EQ(a[i].response, b[i].response) << what << " corner " << i;
    ASSERT_EQ(a[i].size, b[i].size) << what << " corner " << i;
    ASSERT_EQ(a[i].angle, b[i].angle) << what << " corner " << i;
    ASSERT_EQ(a[i].octave, b[i].octave) << what << " corner " << i;
  }
}

TEST(OrbExtractor, CellCornersEqualOneLenientPass) {
  std::vector<cv::KeyPoint> corners;
  int lenient_cells_seen = 0;
  auto check = [&](const cv::Mat& view, int strict, int lenient, const std::string& what) {
    DetectCellCorners(view, strict, lenient, &corners);
    const std::vector<cv::KeyPoint> reference = OnePassCellCorners(view, strict, lenient);
    ExpectSameCorners(corners, reference, what);
    lenient_cells_seen += static_cast<int>(std::count_if(
        reference.begin(), reference.end(), [&](const cv::KeyPoint& c) { return c.response < strict; }));
  };
  // Synthetic: texture on part of the image only (empty cells next to textured ones), low
  // contrast (mostly lenient corners), odd sizes, views smaller than a cell.
  cv::RNG rng(5);
  for (int trial = 0; trial < 12; ++trial) {
    const cv::Size size(40 + rng.uniform(0, 300), 40 + rng.uniform(0, 250));
    cv::Mat image(size, CV_8UC1, cv::Scalar(128));
    cv::Mat noise(size, CV_8UC1);
    rng.fill(noise, cv::RNG::UNIFORM, 0, trial % 3 == 0 ? 24 : 120);
    const cv::Rect textured(0, 0, size.width * (1 + trial % 3) / 3, size.height);
    noise(textured).copyTo(image(textured));
    cv::GaussianBlur(image, image, cv::Size(3, 3), 0.8);
    check(image, 20, 7, "synthetic " + std::to_string(trial));
    check(image, 20, 20, "synthetic equal thresholds " + std::to_string(trial));
    check(image, 12, 30, "synthetic lenient above strict " + std::to_string(trial));
  }
  check(cv::Mat(6, 30, CV_8UC1, cv::Scalar(3)), 20, 7, "too small");
  // Every level of real frames, as the extractor sees them.
  const std::string sequence = test::DataPath("tum_fr1_rpy_0_150");
  if (!sequence.empty()) {
    OrbExtractor extractor{OrbOptions()};
    std::vector<cv::KeyPoint> kps;
    std::vector<Descriptor> desc;
    for (size_t frame : {0, 50, 100, 149}) {
      extractor.Extract(test::RealGray(frame), &kps, &desc);
      for (size_t level = 0; level < extractor.pyramid().size(); ++level) {
        const cv::Mat& image = extractor.pyramid()[level];
        constexpr int kBorder = kOrbEdgeThreshold - 3;
        const cv::Mat view = image(cv::Rect(kBorder, kBorder, image.cols - 2 * kBorder, image.rows - 2 * kBorder));
        check(view, 20, 7, "frame " + std::to_string(frame) + " level " + std::to_string(level));
      }
    }
  }
  EXPECT_GT(lenient_cells_seen, 100);  // the lenient path is exercised
}

TEST(OrbExtractor, RealImagesAreWellDistributedAndFast) {
  VOOM_REQUIRE_DATA("tum_fr1_rpy_0_150");
  OrbExtractor extractor{OrbOptions()};
  std::vector<cv::KeyPoint> kps;
  std::vector<Descriptor> desc;
  std::vector<double> total, cpu, stages[6];
  for (size_t frame : {0, 30, 60, 90, 120, 149}) {
    const cv::Mat gray = test::RealGray(frame);
    ASSERT_EQ(gray.size(), cv::Size(640, 480));
    extractor.Extract(gray, &kps, &desc);
    SCOPED_TRACE("frame " + std::to_string(frame));
    ExpectWellDistributed(extractor, gray, kps, desc);
    // Repeated runs: time the steady state (buffers allocated), as the tracker sees it.
    for (int rep = 0; rep < 5; ++rep) {
      extractor.Extract(gray, &kps, &desc);
      const OrbExtractor::Timing& t = extractor.last_timing();
      total.push_back(t.total_ms);
      cpu.push_back(t.cpu_ms);
      const double parts[6] = {t.pyramid_ms, t.fast_ms, t.distribute_ms, t.orientation_ms, t.blur_ms, t.descriptor_ms};
      for (int s = 0; s < 6; ++s) stages[s].push_back(parts[s]);
    }
  }
  std::printf("[ timing ] ORB extraction 640x480: CPU median %.2f ms p90 %.2f ms; wall median %.2f ms p90 %.2f ms "
              "(wall medians: pyramid %.2f, fast %.2f, quadtree %.2f, orientation %.2f, blur %.2f, descriptors %.2f)\n",
              Percentile(cpu, 0.5), Percentile(cpu, 0.9), Percentile(total, 0.5), Percentile(total, 0.9),
              Percentile(stages[0], 0.5), Percentile(stages[1], 0.5), Percentile(stages[2], 0.5),
              Percentile(stages[3], 0.5), Percentile(stages[4], 0.5), Percentile(stages[5], 0.5));
  // Loose bound only (the machine is shared); the figure printed above is what matters.
  EXPECT_LT(Percentile(cpu, 0.5), 40.0);
}

}  // namespace
}  // namespace voom
