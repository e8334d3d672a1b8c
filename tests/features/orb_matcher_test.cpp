#include "voom/features/orb_matcher.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <random>
#include <set>

#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

#include "feature_test_util.h"
#include "voom/core/timing.h"

namespace voom {
namespace {

PinholeCamera IdealCamera() {
  PinholeCamera c;
  c.fx = c.fy = 500;
  c.cx = 319.5;
  c.cy = 239.5;
  c.width = 640;
  c.height = 480;
  return c;
}

SystemConfig IdealConfig() {
  SystemConfig config;
  config.camera = IdealCamera();
  return config;
}

FrameFeatures Features(const cv::Mat& gray, const cv::Mat& depth = cv::Mat()) {
  FrameFeatureExtractor extractor(IdealCamera(), IdealConfig());
  return extractor.Extract(gray, depth);
}

cv::Point2f Apply(const cv::Mat& affine, const cv::Point2f& p) {
  return {static_cast<float>(affine.at<double>(0, 0) * p.x + affine.at<double>(0, 1) * p.y + affine.at<double>(0, 2)),
          static_cast<float>(affine.at<double>(1, 0) * p.x + affine.at<double>(1, 1) * p.y + affine.at<double>(1, 2))};
}

double Median(std::vector<double> v) { return Percentile(std::move(v), 0.5); }

TEST(OrbMatcher, HammingDistanceEqualsBitwiseReference) {
  std::mt19937 rng(1);
  std::uniform_int_distribution<int> byte(0, 255);
  for (int trial = 0; trial < 2000; ++trial) {
    Descriptor a, b;
    for (int i = 0; i < 32; ++i) {
      a[i] = static_cast<uint8_t>(byte(rng));
      b[i] = static_cast<uint8_t>(trial % 7 == 0 ? a[i] ^ (1 << (i % 8)) : byte(rng));
    }
    int reference = 0;
    for (int i = 0; i < 32; ++i) {
      for (int bit = 0; bit < 8; ++bit) reference += ((a[i] >> bit) & 1) != ((b[i] >> bit) & 1);
    }
    ASSERT_EQ(HammingDistance(a, b), reference);
  }
  Descriptor zero{}, ones;
  ones.fill(0xff);
  EXPECT_EQ(HammingDistance(zero, zero), 0);
  EXPECT_EQ(HammingDistance(zero, ones), 256);
  EXPECT_EQ(internal::PopcountSum4(~0ULL, ~0ULL, ~0ULL, ~0ULL), 256);
}

TEST(OrbMatcher, PredictScaleLevel) {
  const ScalePyramid s = ScalePyramid::Make(8, 1.2);
  // A point created at 2 m on level 0 has max distance 2 m: at 2 m it is level 0, at
  // 2 / 1.2 m level 1, far closer it saturates at the top level.
  EXPECT_EQ(PredictScaleLevel(2.0f, 2.0f, s), 0);
  EXPECT_EQ(PredictScaleLevel(2.0f / 1.2f + 0.01f, 2.0f, s), 1);
  EXPECT_EQ(PredictScaleLevel(2.0f / 1.44f + 0.01f, 2.0f, s), 2);
  EXPECT_EQ(PredictScaleLevel(0.1f, 2.0f, s), 7);
  EXPECT_EQ(PredictScaleLevel(5.0f, 2.0f, s), 0);  // farther than the max distance
  EXPECT_EQ(PredictScaleLevel(0.0f, 2.0f, s), 0);
}

TEST(OrbMatcher, FrameToFrameLevelsFollowMotion) {
  ProjectionCandidate c;
  SetFrameToFrameLevels(&c, 3, 0.2, 0.077);  // forward by more than the baseline
  EXPECT_EQ(c.level, 3);
  EXPECT_EQ(c.min_level, 3);
  EXPECT_EQ(c.max_level, -1);
  SetFrameToFrameLevels(&c, 3, -0.2, 0.077);
  EXPECT_EQ(c.min_level, 0);
  EXPECT_EQ(c.max_level, 3);
  SetFrameToFrameLevels(&c, 3, 0.01, 0.077);
  EXPECT_EQ(c.min_level, 2);
  EXPECT_EQ(c.max_level, 4);
}

TEST(OrbMatcher, MostDistinctiveDescriptorIsTheMedoid) {
  std::mt19937 rng(5);
  std::uniform_int_distribution<int> byte(0, 255), bit(0, 255);
  Descriptor centre;
  for (auto& b : centre) b = static_cast<uint8_t>(byte(rng));
  // Noisy copies of a centre plus two outliers; the copy with the fewest flips wins.
  std::vector<Descriptor> d;
  for (int k = 0; k < 7; ++k) {
    Descriptor x = centre;
    for (int f = 0; f < (k == 4 ? 1 : 10 + k); ++f) {
      const int b = bit(rng);
      x[b / 8] ^= static_cast<uint8_t>(1 << (b % 8));
    }
    d.push_back(x);
  }
  for (int k = 0; k < 2; ++k) {
    Descriptor x;
    for (auto& b : x) b = static_cast<uint8_t>(byte(rng));
    d.push_back(x);
  }
  EXPECT_EQ(MostDistinctiveDescriptor(d), 4);
  EXPECT_EQ(MostDistinctiveDescriptor({}), -1);
  EXPECT_EQ(MostDistinctiveDescriptor({centre}), 0);
}

TEST(OrbMatcher, RotationConsistencyKeepsDominantBins) {
  std::vector<float> d;
  for (int i = 0; i < 50; ++i) d.push_back(30.0f + (i % 5) - 2.0f);  // dominant: ~30 deg
  for (int i = 0; i < 10; ++i) d.push_back(-1.0f + 0.2f * i);       // second: around 0 / 360
  for (int i = 0; i < 3; ++i) d.push_back(180.0f);                   // < 10% of the first: dropped
  d.push_back(90.0f);
  const std::vector<bool> keep = RotationConsistent(d, 30);
  for (int i = 0; i < 60; ++i) EXPECT_TRUE(keep[i]) << i;
  for (size_t i = 60; i < d.size(); ++i) EXPECT_FALSE(keep[i]) << i;
  EXPECT_TRUE(RotationConsistent({}, 30).empty());
}

// Keypoints of `a` and `b` that correspond under `a_to_b`: same level, position within
// 1.5 px of that level. Returns index pairs.
std::vector<std::pair<int, int>> Correspondences(const FrameFeatures& a, const FrameFeatures& b, const cv::Mat& a_to_b) {
  std::vector<std::pair<int, int>> pairs;
  for (size_t i = 0; i < a.size(); ++i) {
    const cv::KeyPoint& ka = a.keypoints[i];
    const cv::Point2f p = Apply(a_to_b, ka.pt);
    const float tol = 1.5f * a.scales.scale_factors[ka.octave];
    int best = -1;
    float best_d = tol;
    for (int j : b.FeaturesInArea(p.x, p.y, tol, ka.octave, ka.octave)) {
      const float d = std::hypot(b.keypoints[j].pt.x - p.x, b.keypoints[j].pt.y - p.y);
      if (d < best_d) {
        best_d = d;
        best = j;
      }
    }
    if (best >= 0) pairs.emplace_back(static_cast<int>(i), best);
  }
  return pairs;
}

TEST(OrbMatcher, DescriptorsAreRotationInvariant) {
  const cv::Mat image = test::SyntheticTexture(640, 480, 31);
  const FrameFeatures a = Features(image);
  std::mt19937 rng(3);
  for (double angle : {30.0, 90.0}) {
    const cv::Mat rot = cv::getRotationMatrix2D(cv::Point2f(319.5f, 239.5f), angle, 1.0);
    cv::Mat rotated;
    cv::warpAffine(image, rotated, rot, image.size(), cv::INTER_LINEAR, cv::BORDER_REFLECT_101);
    const FrameFeatures b = Features(rotated);
    const auto pairs = Correspondences(a, b, rot);
    ASSERT_GT(pairs.size(), 150u) << "angle " << angle;
    std::vector<double> matched, random_pairs, angle_error;
    std::uniform_int_distribution<int> pick(0, static_cast<int>(b.size()) - 1);
    for (const auto& [i, j] : pairs) {
      matched.push_back(HammingDistance(a.descriptors[i], b.descriptors[j]));
      random_pairs.push_back(HammingDistance(a.descriptors[i], b.descriptors[pick(rng)]));
      // OpenCV's angle grows clockwise in the image (y down) and getRotationMatrix2D
      // turns counter-clockwise: a keypoint's angle drops by the rotation.
      double e = std::fmod(a.keypoints[i].angle - angle - b.keypoints[j].angle + 720.0, 360.0);
      angle_error.push_back(std::min(e, 360.0 - e));
    }
    std::printf("[ info ] rotation %.0f deg: %zu corresponding keypoints, median Hamming %.0f (random %.0f), "
                "median angle error %.1f deg\n",
                angle, pairs.size(), Median(matched), Median(random_pairs), Median(angle_error));
    EXPECT_LT(Median(matched), 40.0) << "angle " << angle;
    EXPECT_GT(Median(random_pairs), 100.0);
    EXPECT_LT(Median(angle_error), 5.0);
  }
}

TEST(OrbMatcher, SearchByProjectionRecoversKnownWarp) {
  const cv::Mat image = test::SyntheticTexture(640, 480, 41);
  cv::Mat warp = cv::getRotationMatrix2D(cv::Point2f(300, 250), 6.0, 1.05);
  warp.at<double>(0, 2) += 14.0;
  warp.at<double>(1, 2) -= 9.0;
  cv::Mat warped;
  cv::warpAffine(image, warped, warp, image.size(), cv::INTER_LINEAR, cv::BORDER_REFLECT_101);
  const FrameFeatures a = Features(image);
  const FrameFeatures b = Features(warped);

  // Candidates: A's keypoints predicted into B with a slightly wrong pose (1.5 px off),
  // as a motion model would give.
  std::vector<ProjectionCandidate> candidates;
  std::vector<cv::Point2f> truth;
  for (size_t i = 0; i < a.size(); ++i) {
    const cv::Point2f p = Apply(warp, a.keypoints[i].pt);
    if (p.x < 20 || p.y < 20 || p.x > 620 || p.y > 460) continue;
    ProjectionCandidate c;
    c.u = p.x + 1.5f;
    c.v = p.y - 1.0f;
    c.level = a.keypoints[i].octave;
    c.min_level = c.level - 1;
    c.max_level = c.level + 1;
    c.radius_factor = 15.0f;  // ORB-SLAM2's RGB-D motion-model window
    c.angle = a.keypoints[i].angle;
    c.descriptor = a.descriptors[i];
    candidates.push_back(c);
    truth.push_back(p);
  }
  ASSERT_GT(candidates.size(), 700u);
  const auto options = ProjectionSearchOptions::FrameToFrame(TrackingOptions());
  const auto t0 = std::chrono::steady_clock::now();
  const std::vector<int> match = SearchByProjection(b, candidates, options);
  const double ms = MillisecondsSince(t0);
  int matched = 0, correct = 0;
  std::set<int> used;
  for (size_t c = 0; c < candidates.size(); ++c) {
    if (match[c] < 0) continue;
    ++matched;
    EXPECT_TRUE(used.insert(match[c]).second) << "keypoint matched twice";
    const cv::Point2f& q = b.keypoints[match[c]].pt;
    correct += std::hypot(q.x - truth[c].x, q.y - truth[c].y) < 3.0f * b.scales.scale_factors[candidates[c].level];
  }
  std::printf("[ info ] SearchByProjection: %zu candidates, %d matched, %d correct, %.2f ms\n", candidates.size(),
              matched, correct, ms);
  EXPECT_GT(matched, static_cast<int>(candidates.size() * 45 / 100));
  EXPECT_GT(correct, matched * 9 / 10);

  // Taken keypoints are skipped.
  std::vector<bool> taken(b.size(), false);
  for (int m : match) {
    if (m >= 0) taken[m] = true;
  }
  const std::vector<int> again = SearchByProjection(b, candidates, options, &taken);
  for (int m : again) {
    if (m >= 0) {
      EXPECT_FALSE(taken[m]);
    }
  }
}

TEST(OrbMatcher, SearchByProjectionStereoCheckAndLevels) {
  const cv::Mat image = test::SyntheticTexture(640, 480, 43);
  const cv::Mat depth(480, 640, CV_32FC1, cv::Scalar(2.0f));  // u_right = u - 40 / 2
  const FrameFeatures f = Features(image, depth);
  std::vector<ProjectionCandidate> consistent, inconsistent, wrong_level;
  for (size_t i = 0; i < f.size(); i += 3) {
    ProjectionCandidate c;
    c.u = f.keypoints_undistorted[i].pt.x;
    c.v = f.keypoints_undistorted[i].pt.y;
    c.level = f.keypoints_undistorted[i].octave;
    c.radius_factor = 3.0f;
    c.descriptor = f.descriptors[i];
    c.has_right = true;
    c.u_right = c.u - 20.0f + 1.0f;
    consistent.push_back(c);
    c.u_right = c.u - 20.0f + 40.0f;  // a point at another depth
    inconsistent.push_back(c);
    c.has_right = false;
    c.min_level = c.max_level = (c.level + 4) % 8;
    wrong_level.push_back(c);
  }
  ProjectionSearchOptions options;  // threshold only
  auto count = [](const std::vector<int>& m) { return std::count_if(m.begin(), m.end(), [](int x) { return x >= 0; }); };
  const std::vector<int> ok = SearchByProjection(f, consistent, options);
  EXPECT_GT(count(ok), static_cast<long>(consistent.size() * 95 / 100));
  for (size_t c = 0; c < ok.size(); ++c) {
    if (ok[c] >= 0) {
      EXPECT_EQ(ok[c], static_cast<int>(3 * c));  // itself, distance 0
    }
  }
  EXPECT_EQ(count(SearchByProjection(f, inconsistent, options)), 0);
  const std::vector<int> other_level = SearchByProjection(f, wrong_level, options);
  for (size_t c = 0; c < other_level.size(); ++c) {
    if (other_level[c] >= 0) {
      EXPECT_EQ(f.keypoints_undistorted[other_level[c]].octave, wrong_level[c].min_level);
    }
  }
}

TEST(OrbMatcher, LocalMapRatioOnlyAtEqualLevels) {
  // Two near-identical descriptors in the window: at the same level the 0.8 ratio
  // rejects the ambiguity, at different levels ORB-SLAM2 keeps the best.
  FrameFeatures f;
  f.scales = ScalePyramid::Make(8, 1.2);
  f.bounds = {0, 640, 0, 480};
  Descriptor base{};
  for (int i = 0; i < 32; ++i) base[i] = static_cast<uint8_t>(i * 37);
  Descriptor near = base, nearer = base;
  nearer[0] ^= 0xff;  // distance 9
  nearer[1] ^= 0x01;
  near[0] ^= 0xff;  // distance 10: 9 > 0.8 * 10, ambiguous
  near[1] ^= 0x03;
  f.keypoints_undistorted = {cv::KeyPoint(100, 100, 31, 0, 1, 0), cv::KeyPoint(102, 100, 31, 0, 1, 0)};
  f.keypoints = f.keypoints_undistorted;
  f.descriptors = {nearer, near};
  f.depth = {-1, -1};
  f.u_right = {-1, -1};
  f.grid = FeatureGrid(f.bounds, f.keypoints_undistorted);
  ProjectionCandidate c;
  c.u = 101;
  c.v = 100;
  c.radius_factor = 5;
  c.descriptor = base;
  const auto options = ProjectionSearchOptions::LocalMap(TrackingOptions());
  EXPECT_EQ(SearchByProjection(f, {c}, options)[0], -1);
  f.keypoints_undistorted[1].octave = 1;
  EXPECT_EQ(SearchByProjection(f, {c}, options)[0], 0);
  // Without the same-level rule the ratio applies across levels.
  ProjectionSearchOptions across = options;
  across.ratio_same_level_only = false;
  EXPECT_EQ(SearchByProjection(f, {c}, across)[0], -1);
  // The frame-to-frame ratio 0.9 accepts 9 against 10.
  EXPECT_EQ(SearchByProjection(f, {c}, ProjectionSearchOptions::FrameToFrame(TrackingOptions()))[0], 0);
}

TEST(OrbMatcher, SearchByDescriptorRecoversCropShift) {
  VOOM_REQUIRE_DATA("tum_fr1_rpy_0_150");
  const cv::Mat gray = test::RealGray(40);
  const cv::Point shift(40, 30);
  const cv::Mat crop_a = gray(cv::Rect(0, 0, 560, 420)).clone();
  const cv::Mat crop_b = gray(cv::Rect(shift.x, shift.y, 560, 420)).clone();
  OrbExtractor extractor{OrbOptions()};
  std::vector<cv::KeyPoint> ka, kb;
  std::vector<Descriptor> da, db;
  extractor.Extract(crop_a, &ka, &da);
  extractor.Extract(crop_b, &kb, &db);
  DescriptorSearchOptions options;
  const auto t0 = std::chrono::steady_clock::now();
  const std::vector<int> match = SearchByDescriptor(da, KeypointAngles(ka), db, KeypointAngles(kb), options);
  const double ms = MillisecondsSince(t0);
  int matched = 0, correct = 0;
  std::set<int> used;
  for (size_t i = 0; i < match.size(); ++i) {
    if (match[i] < 0) continue;
    ++matched;
    EXPECT_TRUE(used.insert(match[i]).second);
    const float dx = ka[i].pt.x - kb[match[i]].pt.x - shift.x, dy = ka[i].pt.y - kb[match[i]].pt.y - shift.y;
    correct += std::hypot(dx, dy) < 2.0f * extractor.scales().scale_factors[ka[i].octave];
  }
  std::printf("[ info ] SearchByDescriptor %zux%zu: %d matched, %d with the crop shift, %.2f ms\n", da.size(), db.size(),
              matched, correct, ms);
  EXPECT_GT(matched, 250);
  EXPECT_GT(correct, matched * 9 / 10);

  // Masks: nothing matches a masked-out train set; a masked query stays unmatched.
  std::vector<bool> none(db.size(), false), half(da.size());
  for (size_t i = 0; i < half.size(); ++i) half[i] = i % 2 == 0;
  const auto masked = SearchByDescriptor(da, {}, db, {}, options, nullptr, &none);
  EXPECT_TRUE(std::all_of(masked.begin(), masked.end(), [](int m) { return m < 0; }));
  const auto half_matches = SearchByDescriptor(da, {}, db, {}, options, &half, nullptr);
  for (size_t i = 1; i < half_matches.size(); i += 2) EXPECT_LT(half_matches[i], 0);
}

TEST(OrbMatcher, SearchForTriangulationFollowsEpipolarGeometry) {
  // A textured plane Z = 3 m seen by camera 1 (image = the texture) and camera 2 (the
  // texture warped by the plane homography H21 = K (R + t n^T / d) K^-1).
  const PinholeCamera camera = IdealCamera();
  const Eigen::Matrix3d R = Eigen::AngleAxisd(0.05, Eigen::Vector3d::UnitY()).toRotationMatrix() *
                            Eigen::AngleAxisd(0.02, Eigen::Vector3d::UnitX()).toRotationMatrix();
  const Eigen::Vector3d t(-0.25, 0.04, 0.1);
  const Rigid3 cam2_from_cam1(R, t);
  const Eigen::Vector3d n(0, 0, 1);
  const double plane_d = 3.0;
  const Eigen::Matrix3d H = camera.K() * (R + t * n.transpose() / plane_d) * camera.K().inverse();
  cv::Mat Hcv(3, 3, CV_64F);
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) Hcv.at<double>(r, c) = H(r, c);
  }
  const cv::Mat image1 = test::SyntheticTexture(640, 480, 51);
  cv::Mat image2;
  cv::warpPerspective(image1, image2, Hcv, image1.size(), cv::INTER_LINEAR, cv::BORDER_REFLECT_101);
  const FrameFeatures f1 = Features(image1);
  const FrameFeatures f2 = Features(image2);

  TriangulationSearchOptions options;
  const auto t0 = std::chrono::steady_clock::now();
  const auto pairs = SearchForTriangulation(f1, f2, cam2_from_cam1, camera, options);
  const double ms = MillisecondsSince(t0);
  int correct = 0;
  std::set<int> used;
  for (const auto& [i1, i2] : pairs) {
    EXPECT_TRUE(used.insert(i2).second);
    const cv::Point2f& p1 = f1.keypoints_undistorted[i1].pt;
    const Eigen::Vector3d h = H * Eigen::Vector3d(p1.x, p1.y, 1);
    const cv::Point2f& p2 = f2.keypoints_undistorted[i2].pt;
    correct += std::hypot(h.x() / h.z() - p2.x, h.y() / h.z() - p2.y) < 3.0f * f2.scales.scale_factors[f2.keypoints[i2].octave];
  }
  std::printf("[ info ] SearchForTriangulation %zux%zu: %zu pairs, %d correct, %.2f ms\n", f1.size(), f2.size(),
              pairs.size(), correct, ms);
  EXPECT_GT(pairs.size(), 200u);
  EXPECT_GT(correct, static_cast<int>(pairs.size() * 9 / 10));

  // A wrong relative pose (baseline turned sideways) puts the true matches off their
  // epipolar lines: far fewer pairs survive.
  const Rigid3 wrong(R, Eigen::Vector3d(0.04, 0.25, 0.1));
  const auto wrong_pairs = SearchForTriangulation(f1, f2, wrong, camera, options);
  EXPECT_LT(wrong_pairs.size(), pairs.size() / 4);

  // Only available keypoints take part.
  std::vector<bool> available1(f1.size(), false);
  for (size_t i = 0; i < f1.size(); i += 2) available1[i] = true;
  for (const auto& [i1, i2] : SearchForTriangulation(f1, f2, cam2_from_cam1, camera, options, &available1)) {
    EXPECT_TRUE(available1[i1]);
  }
}

}  // namespace
}  // namespace voom
