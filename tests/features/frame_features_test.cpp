#include "voom/features/frame_features.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <random>

#include <gtest/gtest.h>

#include "feature_test_util.h"
#include "voom/core/error.h"
#include "voom/core/timing.h"

namespace voom {
namespace {

// An undistorted 640x480 camera (fx = fy = 500) with every other option at its default.
SystemConfig PinholeConfig640x480() {
  SystemConfig config;
  config.camera.fx = config.camera.fy = 500;
  config.camera.cx = 320;
  config.camera.cy = 240;
  config.camera.width = 640;
  config.camera.height = 480;
  return config;
}

SystemConfig RealConfig() { return SystemConfig::Load(test::DataPath("tum_fr1_rpy_0_150") + "/camera.yaml"); }

// The depth-edge rule written out independently: every pixel within `radius` valid and within
// tolerance * d of the keypoint's depth d.
bool DepthAgrees(const cv::Mat& depth, int x, int y, float d, int radius, double tolerance) {
  for (int yy = std::max(0, y - radius); yy <= std::min(depth.rows - 1, y + radius); ++yy)
    for (int xx = std::max(0, x - radius); xx <= std::min(depth.cols - 1, x + radius); ++xx) {
      const float q = depth.at<float>(yy, xx);
      if (!(q > 0) || std::abs(q - d) > tolerance * d) return false;
    }
  return true;
}

TEST(FrameFeatures, RealFrameDepthUndistortionAndBounds) {
  VOOM_REQUIRE_DATA("tum_fr1_rpy_0_150");
  const SystemConfig config = RealConfig();
  ASSERT_TRUE(config.camera.HasDistortion());
  const TumSequence seq = TumSequence::Open(test::DataPath("tum_fr1_rpy_0_150"));
  const cv::Mat gray = ToGray(seq.LoadColor(10), /*rgb_order=*/false);
  const cv::Mat depth = seq.LoadDepth(10, config.depth_map_factor);
  const FrameFeatures f = ExtractFrameFeatures(gray, depth, config.camera, config);

  ASSERT_GE(f.size(), 950u);
  ASSERT_EQ(f.keypoints_undistorted.size(), f.size());
  ASSERT_EQ(f.descriptors.size(), f.size());
  ASSERT_EQ(f.depth.size(), f.size());
  ASSERT_EQ(f.u_right.size(), f.size());
  EXPECT_EQ(f.scales.num_levels, 8);
  EXPECT_FLOAT_EQ(f.bf, 40.0f);
  EXPECT_NEAR(f.close_depth, config.CloseDepth(), 1e-5);
  const Eigen::Vector4d b = config.camera.UndistortedBounds();
  EXPECT_FLOAT_EQ(f.bounds.min_x, static_cast<float>(b[0]));
  EXPECT_FLOAT_EQ(f.bounds.max_y, static_cast<float>(b[3]));

  int with_depth = 0, close = 0;
  double max_shift = 0;
  for (size_t i = 0; i < f.size(); ++i) {
    const cv::KeyPoint& kp = f.keypoints[i];
    const cv::KeyPoint& ku = f.keypoints_undistorted[i];
    EXPECT_EQ(ku.octave, kp.octave);
    EXPECT_EQ(ku.angle, kp.angle);
    const Eigen::Vector2d expected = config.camera.Undistort(Eigen::Vector2d(kp.pt.x, kp.pt.y));
    EXPECT_NEAR(ku.pt.x, expected.x(), 1e-3);
    EXPECT_NEAR(ku.pt.y, expected.y(), 1e-3);
    // The distortion model maps the undistorted point back onto the detection.
    const Eigen::Vector2d back = config.camera.Distort(Eigen::Vector2d(ku.pt.x, ku.pt.y));
    EXPECT_NEAR(back.x(), kp.pt.x, 1e-2);
    max_shift = std::max(max_shift, double(std::hypot(ku.pt.x - kp.pt.x, ku.pt.y - kp.pt.y)));

    const int x = cvRound(kp.pt.x), y = cvRound(kp.pt.y);
    const float d = depth.at<float>(y, x);
    if (d > 0 && DepthAgrees(depth, x, y, d, config.tracking.depth_edge_radius, config.tracking.depth_edge_tolerance)) {
      ++with_depth;
      EXPECT_FLOAT_EQ(f.depth[i], d);
      EXPECT_NEAR(f.u_right[i], ku.pt.x - 40.0f / d, 1e-3);
      EXPECT_EQ(f.IsClose(i), d < config.CloseDepth());
      close += f.IsClose(i);
      const Eigen::Vector3d p = f.UnprojectKeypoint(i, config.camera);
      EXPECT_NEAR(p.z(), d, 1e-6);
      const Eigen::Vector2d reproj = config.camera.Project(p);
      EXPECT_NEAR(reproj.x(), kp.pt.x, 1e-2);
    } else {
      EXPECT_LE(f.depth[i], 0.0f);
      EXPECT_FALSE(f.HasDepth(i));
      EXPECT_EQ(f.u_right[i], -1.0f);
    }
  }
  // fr1 has real distortion (corners move by several pixels) and mostly valid depth.
  EXPECT_GT(max_shift, 3.0);
  // Most keypoints keep their depth; the edge rule drops those at depth edges and holes.
  EXPECT_GT(with_depth, static_cast<int>(f.size() * 5 / 10));
  EXPECT_GT(close, 100);

  // The whole per-frame front end as the tracker calls it (extraction, undistortion,
  // depth, grid), timed over a few frames.
  std::vector<double> wall, cpu;
  for (size_t frame = 0; frame < 150; frame += 15) {
    const cv::Mat g = ToGray(seq.LoadColor(frame), false);
    const cv::Mat dm = seq.LoadDepth(frame, config.depth_map_factor);
    for (int rep = 0; rep < 3; ++rep) {
      const double cpu0 = test::ProcessCpuMs();
      const auto t0 = std::chrono::steady_clock::now();
      const FrameFeatures ff = ExtractFrameFeatures(g, dm, config.camera, config);
      wall.push_back(MillisecondsSince(t0));
      cpu.push_back(test::ProcessCpuMs() - cpu0);
      ASSERT_GE(ff.size(), 950u);
    }
  }
  std::printf("[ timing ] ExtractFrameFeatures 640x480 (fr1, with distortion + depth): CPU median %.2f ms, "
              "wall median %.2f ms\n",
              Percentile(cpu, 0.5), Percentile(wall, 0.5));
}

TEST(FrameFeatures, FeaturesInAreaEqualsBruteForce) {
  PinholeCamera camera;
  camera.fx = camera.fy = 500;
  camera.cx = 319.5;
  camera.cy = 239.5;
  camera.k1 = -0.2;  // barrel distortion: undistorted bounds exceed the image
  camera.k2 = 0.05;
  camera.width = 640;
  camera.height = 480;
  SystemConfig config;
  config.camera = camera;
  FrameFeatureExtractor extractor(camera, config);
  const FrameFeatures f = extractor.Extract(test::SyntheticTexture(640, 480, 21), cv::Mat());
  ASSERT_GT(f.size(), 900u);
  EXPECT_EQ(f.grid.cols(), 64);
  EXPECT_EQ(f.grid.rows(), 48);

  std::mt19937 rng(7);
  std::uniform_real_distribution<float> ux(f.bounds.min_x - 60, f.bounds.max_x + 60);
  std::uniform_real_distribution<float> uy(f.bounds.min_y - 60, f.bounds.max_y + 60);
  std::uniform_real_distribution<float> ur(0.5f, 80.0f);
  std::uniform_int_distribution<int> level(-1, 7);
  size_t total_found = 0;
  for (int q = 0; q < 2000; ++q) {
    const float x = ux(rng), y = uy(rng), r = ur(rng);
    int min_level = level(rng), max_level = level(rng);
    if (q % 3 == 0) min_level = max_level = -1;
    std::vector<int> expected;
    for (size_t i = 0; i < f.size(); ++i) {
      const cv::KeyPoint& kp = f.keypoints_undistorted[i];
      if (min_level > 0 && kp.octave < min_level) continue;
      if (max_level >= 0 && kp.octave > max_level) continue;
      if (std::abs(kp.pt.x - x) < r && std::abs(kp.pt.y - y) < r) expected.push_back(static_cast<int>(i));
    }
    ASSERT_EQ(f.FeaturesInArea(x, y, r, min_level, max_level), expected)
        << "query " << x << " " << y << " r " << r << " levels " << min_level << ".." << max_level;
    total_found += expected.size();
  }
  EXPECT_GT(total_found, 5000u);  // the queries are not trivially empty
  EXPECT_TRUE(f.FeaturesInArea(std::nanf(""), 10, 10).empty());
}

TEST(FrameFeatures, RejectsMismatchedDepth) {
  const SystemConfig config = PinholeConfig640x480();
  FrameFeatureExtractor extractor(config.camera, config);
  const cv::Mat gray = test::SyntheticTexture(640, 480, 2);
  EXPECT_THROW(extractor.Extract(gray, cv::Mat(480, 640, CV_16UC1, cv::Scalar(0))), InputError);
  EXPECT_THROW(extractor.Extract(gray, cv::Mat(240, 320, CV_32FC1, cv::Scalar(1))), InputError);
  // NaN and zero depth are "no depth".
  cv::Mat depth(480, 640, CV_32FC1, cv::Scalar(std::nanf("")));
  depth(cv::Rect(0, 0, 320, 480)).setTo(0.0f);
  const FrameFeatures f = extractor.Extract(gray, depth);
  for (size_t i = 0; i < f.size(); ++i) EXPECT_FALSE(f.HasDepth(i));
}

TEST(FrameFeatures, ToGrayHonoursChannelOrder) {
  cv::Mat bgr(2, 2, CV_8UC3, cv::Scalar(255, 0, 0));  // pure blue in BGR
  EXPECT_EQ(ToGray(bgr, false).at<uchar>(0, 0), 29);   // 0.114 * 255
  EXPECT_EQ(ToGray(bgr, true).at<uchar>(0, 0), 76);    // read as red: 0.299 * 255
  const cv::Mat gray(2, 2, CV_8UC1, cv::Scalar(9));
  EXPECT_EQ(ToGray(gray, true).data, gray.data);
}

// A textured plane whose depth steps from 1 m to 2 m at column 320, with a hole: keypoints
// whose (2r+1)^2 depth window crosses the step or the hole lose their depth, the others keep
// it; tolerance 0 keeps every reading; Tracking.farDepth = 0 drops readings beyond ThDepth.
TEST(FrameFeatures, DepthAtEdgesAndHolesIsNotUsed) {
  const SystemConfig config = PinholeConfig640x480();
  const cv::Mat gray = test::SyntheticTexture(640, 480, 7);
  cv::Mat depth(480, 640, CV_32FC1, cv::Scalar(1.0f));
  depth.colRange(320, 640).setTo(2.0f);
  depth(cv::Rect(100, 100, 40, 40)).setTo(0.0f);

  const int radius = config.tracking.depth_edge_radius;
  ASSERT_GT(config.tracking.depth_edge_tolerance, 0.0);
  const FrameFeatures f = ExtractFrameFeatures(gray, depth, config.camera, config);
  ASSERT_GT(f.size(), 300u);
  int near_edge = 0, kept = 0;
  for (size_t i = 0; i < f.size(); ++i) {
    const int x = cvRound(f.keypoints[i].pt.x), y = cvRound(f.keypoints[i].pt.y);
    const bool crosses_step = x - radius < 320 && x + radius >= 320;
    const bool touches_hole = x + radius >= 100 && x - radius < 140 && y + radius >= 100 && y - radius < 140;
    if (crosses_step || touches_hole) {
      ++near_edge;
      EXPECT_FALSE(f.HasDepth(i)) << "keypoint at " << x << "," << y;
    } else {
      ++kept;
      ASSERT_TRUE(f.HasDepth(i)) << "keypoint at " << x << "," << y;
      EXPECT_FLOAT_EQ(f.depth[i], x < 320 ? 1.0f : 2.0f);
    }
  }
  EXPECT_GT(near_edge, 3);
  EXPECT_GT(kept, 200);

  SystemConfig off = config;
  off.tracking.depth_edge_tolerance = 0;  // every valid reading, as ORB-SLAM2
  const FrameFeatures all = ExtractFrameFeatures(gray, depth, off.camera, off);
  for (size_t i = 0; i < all.size(); ++i) {
    const float d = depth.at<float>(cvRound(all.keypoints[i].pt.y), cvRound(all.keypoints[i].pt.x));
    EXPECT_EQ(all.HasDepth(i), d > 0);
  }

  SystemConfig near_only = config;
  near_only.tracking.far_depth = 0;
  near_only.th_depth = 1.5 * near_only.camera.fx / near_only.bf;  // close below 1.5 m
  const FrameFeatures near = ExtractFrameFeatures(gray, depth, near_only.camera, near_only);
  int near_with_depth = 0;
  for (size_t i = 0; i < near.size(); ++i) {
    if (!near.HasDepth(i)) continue;
    ++near_with_depth;
    EXPECT_FLOAT_EQ(near.depth[i], 1.0f);
  }
  EXPECT_GT(near_with_depth, 100);
}

}  // namespace
}  // namespace voom

namespace voom {
namespace {

// Depth image of a square patch at z = 1 m (|x|, |y| <= 0.2 m) in front of a wall at z = 2 m,
// both given in the colour camera's frame, seen by the depth camera `depth_from_color`.
cv::Mat PatchDepthImage(const PinholeCamera& camera, const Rigid3& depth_from_color) {
  cv::Mat depth(camera.height, camera.width, CV_32FC1);
  const Rigid3 color_from_depth = depth_from_color.Inverse();
  const Eigen::Vector3d origin = color_from_depth.translation();
  for (int v = 0; v < depth.rows; ++v) {
    for (int u = 0; u < depth.cols; ++u) {
      const Eigen::Vector3d ray_depth = camera.Unproject(Eigen::Vector2d(u, v), 1.0);  // z = 1
      const Eigen::Vector3d ray = color_from_depth.rotation() * ray_depth;
      double lambda = (1.0 - origin.z()) / ray.z();
      const Eigen::Vector3d on_patch = origin + lambda * ray;
      if (std::abs(on_patch.x()) > 0.2 || std::abs(on_patch.y()) > 0.2) lambda = (2.0 - origin.z()) / ray.z();
      depth.at<float>(v, u) = static_cast<float>(lambda);  // ray_depth has z = 1: lambda is z
    }
  }
  return depth;
}

// Keypoints just inside the patch's left and right borders at colour time: while the camera
// yaws between the colour and the depth image, the depth under them belongs to the wall (or
// the edge); compensated by the motion they read the patch.
TEST(FrameFeatures, DepthTimeCompensationReadsWhereThePointWas) {
  for (const bool distorted : {false, true}) {
    SystemConfig config = PinholeConfig640x480();
    if (distorted) {
      config.camera.k1 = 0.26;
      config.camera.k2 = -0.95;
      config.camera.p1 = -0.005;
      config.camera.p2 = 0.0026;
      config.camera.k3 = 1.16;
    }
    const PinholeCamera& camera = config.camera;
    const PinholeCamera ideal = camera.Undistorted();
    // 1 rad/s for 12 ms about y plus a little about x, and 4 mm of translation.
    const Rigid3 depth_from_color = Rigid3::Exp((Vector6d() << 0.002, 0.012, 0.0, 0.004, 0.0, 0.001).finished());
    cv::Mat depth = PatchDepthImage(ideal, depth_from_color);
    if (distorted) {
      // Registered to the raw colour image: the raw pixel q shows what the ideal pixel
      // Undistort(q) shows.
      cv::Mat raw(depth.size(), CV_32FC1);
      for (int v = 0; v < raw.rows; ++v) {
        for (int u = 0; u < raw.cols; ++u) {
          const Eigen::Vector2d p = camera.Undistort(Eigen::Vector2d(u, v));
          const int x = std::clamp(int(std::lround(p.x())), 0, raw.cols - 1);
          const int y = std::clamp(int(std::lround(p.y())), 0, raw.rows - 1);
          raw.at<float>(v, u) = depth.at<float>(y, x);
        }
      }
      depth = raw;
    }

    FrameFeatures f;
    const double border_u[2] = {ideal.fx * -0.2 + ideal.cx, ideal.fx * 0.2 + ideal.cx};
    for (const double u_border : border_u) {
      for (const double inset : {4.0, 6.0}) {
        for (const double y_metric : {-0.1, 0.0, 0.1}) {
          const double u = u_border < ideal.cx ? u_border + inset : u_border - inset;
          const Eigen::Vector2d ideal_pixel(u, ideal.fy * y_metric + ideal.cy);
          const Eigen::Vector2d raw_pixel = camera.Distort(ideal_pixel);
          cv::KeyPoint kp(cv::Point2f(float(raw_pixel.x()), float(raw_pixel.y())), 31.0f, 0.0f, 0.0f, 0);
          f.keypoints.push_back(kp);
          kp.pt = cv::Point2f(float(ideal_pixel.x()), float(ideal_pixel.y()));
          f.keypoints_undistorted.push_back(kp);
        }
      }
    }
    const FrameFeatureExtractor extractor(camera, config);
    FrameFeatures plain = f;
    extractor.AttachDepth(&plain, depth, nullptr);
    extractor.AttachDepth(&f, depth, &depth_from_color);
    int plain_on_patch = 0;
    for (size_t i = 0; i < f.size(); ++i) {
      ASSERT_TRUE(f.HasDepth(i)) << "keypoint " << i << (distorted ? " (distorted)" : "");
      // z of the patch point at colour time is exactly 1 m; the depth image's nearest pixel
      // and the small motion change it by well under 1%.
      EXPECT_NEAR(f.depth[i], 1.0f, 0.01f) << "keypoint " << i;
      EXPECT_NEAR(f.u_right[i], f.keypoints_undistorted[i].pt.x - config.bf / f.depth[i], 1e-3);
      if (plain.HasDepth(i) && std::abs(plain.depth[i] - 1.0f) < 0.01f) ++plain_on_patch;
    }
    // Uncompensated, the keypoints of one border read the wall or an edge.
    EXPECT_LE(plain_on_patch, int(f.size()) / 2 + 1);
  }
}

}  // namespace
}  // namespace voom
