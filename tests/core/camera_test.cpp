// PinholeCamera against OpenCV (cv::projectPoints, cv::undistortPoints iterated to
// convergence) under the real TUM fr1 distortion, over the whole image including its
// corners, plus the round-trip properties the frontend relies on.
#include <cmath>
#include <random>
#include <vector>

#include <gtest/gtest.h>
#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>

#include "voom/core/camera.h"
#include "support/test_support.h"
#include "voom/core/error.h"

namespace voom {
namespace {


// Stated tolerances.
constexpr double kProjectTolPx = 1e-6;     // vs cv::projectPoints
constexpr double kUndistortTolPx = 1e-4;   // vs cv::undistortPoints (iterative)
constexpr double kRoundTripTolPx = 1e-7;   // Distort(Undistort(p)) == p

cv::Mat CvK(const PinholeCamera& c) {
  return (cv::Mat_<double>(3, 3) << c.fx, 0, c.cx, 0, c.fy, c.cy, 0, 0, 1);
}
cv::Mat CvDist(const PinholeCamera& c) { return (cv::Mat_<double>(1, 5) << c.k1, c.k2, c.p1, c.p2, c.k3); }

// Distorted pixels covering the whole image: a grid plus every corner, the edge
// midpoints and the far borders (width, height) that UndistortedBounds samples.
std::vector<Eigen::Vector2d> ImageSamples(const PinholeCamera& c) {
  std::vector<Eigen::Vector2d> s;
  for (int v = 0; v < c.height; v += 12)
    for (int u = 0; u < c.width; u += 12) s.emplace_back(u + 0.25, v + 0.75);
  const double W = c.width - 1, H = c.height - 1;
  for (double u : {0.0, W / 2, W, double(c.width)})
    for (double v : {0.0, H / 2, H, double(c.height)}) s.emplace_back(u, v);
  for (int u = 0; u <= c.width; ++u) {
    s.emplace_back(u, 0.0);
    s.emplace_back(u, H);
  }
  for (int v = 0; v <= c.height; ++v) {
    s.emplace_back(0.0, v);
    s.emplace_back(W, v);
  }
  return s;
}

std::vector<cv::Point2d> CvUndistort(const PinholeCamera& c, const std::vector<Eigen::Vector2d>& px) {
  std::vector<cv::Point2d> src, dst;
  for (const auto& p : px) src.emplace_back(p.x(), p.y());
  const cv::Mat K = CvK(c);
  cv::undistortPoints(src, dst, K, CvDist(c), cv::noArray(), K,
                      cv::TermCriteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 1000, 1e-12));
  return dst;
}

TEST(PinholeCamera, IntrinsicMatrix) {
  const PinholeCamera c = test::Fr1Camera();
  const Eigen::Matrix3d K = c.K();
  EXPECT_EQ(K(0, 0), c.fx);
  EXPECT_EQ(K(1, 1), c.fy);
  EXPECT_EQ(K(0, 2), c.cx);
  EXPECT_EQ(K(1, 2), c.cy);
  EXPECT_EQ(K(0, 1), 0.0);
  EXPECT_EQ(K(2, 2), 1.0);
  EXPECT_EQ(K.row(2).head<2>().norm(), 0.0);
  EXPECT_TRUE(c.HasDistortion());
  EXPECT_FALSE(c.Undistorted().HasDistortion());
  EXPECT_EQ(c.Undistorted().fx, c.fx);
  EXPECT_EQ(c.Undistorted().width, c.width);
}

TEST(PinholeCamera, ProjectAgreesWithOpenCvOverTheWholeImage) {
  const PinholeCamera c = test::Fr1Camera();
  const auto samples = ImageSamples(c);
  // Back-project every distorted sample to a 3D point at a random depth, then project
  // it with both implementations.
  std::mt19937 rng(1);
  std::uniform_real_distribution<double> depth(0.3, 8.0);
  std::vector<cv::Point3d> object;
  std::vector<Eigen::Vector3d> points;
  for (const auto& px : samples) {
    const Eigen::Vector3d p = c.UnprojectDistorted(px, depth(rng));
    points.push_back(p);
    object.emplace_back(p.x(), p.y(), p.z());
  }
  std::vector<cv::Point2d> projected;
  cv::projectPoints(object, cv::Vec3d(0, 0, 0), cv::Vec3d(0, 0, 0), CvK(c), CvDist(c), projected);
  double worst = 0;
  for (size_t i = 0; i < points.size(); ++i) {
    const Eigen::Vector2d ours = c.Project(points[i]);
    const double err = (ours - Eigen::Vector2d(projected[i].x, projected[i].y)).norm();
    worst = std::max(worst, err);
    ASSERT_LT(err, kProjectTolPx) << "sample " << samples[i].transpose();
    // And it lands back on the distorted pixel it came from.
    ASSERT_LT((ours - samples[i]).norm(), kRoundTripTolPx) << "sample " << samples[i].transpose();
  }
  RecordProperty("worst_projection_error_px", std::to_string(worst));
}

TEST(PinholeCamera, ProjectAgreesWithOpenCvOnRandomPoints) {
  const PinholeCamera c = test::Fr1Camera();
  std::mt19937 rng(2);
  // Normalised coordinates out to the image corners (|x| ~ 0.62, |y| ~ 0.5).
  std::uniform_real_distribution<double> xn(-0.65, 0.65), yn(-0.55, 0.55), z(0.1, 20.0);
  std::vector<cv::Point3d> object;
  for (int i = 0; i < 2000; ++i) {
    const double Z = z(rng);
    object.emplace_back(xn(rng) * Z, yn(rng) * Z, Z);
  }
  std::vector<cv::Point2d> projected;
  cv::projectPoints(object, cv::Vec3d(0, 0, 0), cv::Vec3d(0, 0, 0), CvK(c), CvDist(c), projected);
  for (size_t i = 0; i < object.size(); ++i) {
    const Eigen::Vector3d p(object[i].x, object[i].y, object[i].z);
    EXPECT_LT((c.Project(p) - Eigen::Vector2d(projected[i].x, projected[i].y)).norm(), kProjectTolPx);
    // Project = Distort o ProjectUndistorted.
    EXPECT_LT((c.Project(p) - c.Distort(c.ProjectUndistorted(p))).norm(), 1e-9);
  }
}

TEST(PinholeCamera, UndistortAgreesWithOpenCvOverTheWholeImage) {
  const PinholeCamera c = test::Fr1Camera();
  const auto samples = ImageSamples(c);
  const auto cv_points = CvUndistort(c, samples);
  double worst = 0;
  for (size_t i = 0; i < samples.size(); ++i) {
    const Eigen::Vector2d ours = c.Undistort(samples[i]);
    const double err = (ours - Eigen::Vector2d(cv_points[i].x, cv_points[i].y)).norm();
    worst = std::max(worst, err);
    ASSERT_LT(err, kUndistortTolPx) << "pixel " << samples[i].transpose() << " ours " << ours.transpose()
                                    << " opencv " << cv_points[i];
  }
  RecordProperty("worst_undistortion_error_px", std::to_string(worst));
  // The corners move by several pixels under fr1: a test that would pass with
  // Undistort = identity is no test.
  EXPECT_GT((c.Undistort({0, 0}) - Eigen::Vector2d(0, 0)).norm(), 2.0);
}

TEST(PinholeCamera, DistortUndistortRoundTrip) {
  const PinholeCamera c = test::Fr1Camera();
  for (const auto& px : ImageSamples(c)) {
    const Eigen::Vector2d ideal = c.Undistort(px);
    ASSERT_LT((c.Distort(ideal) - px).norm(), kRoundTripTolPx) << "pixel " << px.transpose();
  }
  // The other way round, over ideal pixels inside the undistorted bounds.
  const Eigen::Vector4d b = c.UndistortedBounds();
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(b[0], b[1]), v(b[2], b[3]);
  for (int i = 0; i < 2000; ++i) {
    const Eigen::Vector2d ideal(u(rng), v(rng));
    ASSERT_LT((c.Undistort(c.Distort(ideal)) - ideal).norm(), kRoundTripTolPx) << ideal.transpose();
  }
  // The principal point is a fixed point of the distortion.
  EXPECT_LT((c.Undistort({c.cx, c.cy}) - Eigen::Vector2d(c.cx, c.cy)).norm(), 1e-12);
  EXPECT_LT((c.Distort({c.cx, c.cy}) - Eigen::Vector2d(c.cx, c.cy)).norm(), 1e-12);
}

TEST(PinholeCamera, Fr2DistortionAlsoAgreesWithOpenCv) {
  PinholeCamera c = test::Fr1Camera();
  c.fx = 520.908620;
  c.fy = 521.007327;
  c.cx = 325.141442;
  c.cy = 249.701764;
  c.k1 = 0.231222;
  c.k2 = -0.784899;
  c.p1 = -0.003257;
  c.p2 = -0.000105;
  c.k3 = 0.917205;
  const auto samples = ImageSamples(c);
  const auto cv_points = CvUndistort(c, samples);
  for (size_t i = 0; i < samples.size(); ++i) {
    ASSERT_LT((c.Undistort(samples[i]) - Eigen::Vector2d(cv_points[i].x, cv_points[i].y)).norm(), kUndistortTolPx);
    ASSERT_LT((c.Distort(c.Undistort(samples[i])) - samples[i]).norm(), kRoundTripTolPx);
  }
}

TEST(PinholeCamera, ProjectUnprojectRoundTrips) {
  const PinholeCamera c = test::Fr1Camera();
  std::mt19937 rng(4);
  std::uniform_real_distribution<double> xn(-0.6, 0.6), yn(-0.5, 0.5), z(0.2, 10.0);
  for (int i = 0; i < 1000; ++i) {
    const double Z = z(rng);
    const Eigen::Vector3d p(xn(rng) * Z, yn(rng) * Z, Z);
    EXPECT_LT((c.Unproject(c.ProjectUndistorted(p), Z) - p).norm(), 1e-12 * Z + 1e-12);
    EXPECT_LT((c.UnprojectDistorted(c.Project(p), Z) - p).norm(), 1e-8 * Z);
  }
  // Known value: the principal point at depth 2 is the optical axis.
  EXPECT_LT((c.Unproject({c.cx, c.cy}, 2.0) - Eigen::Vector3d(0, 0, 2)).norm(), 1e-15);
  // One focal length off the centre is a 45 degree ray.
  const Eigen::Vector3d ray = c.Unproject({c.cx + c.fx, c.cy - c.fy}, 3.0);
  EXPECT_NEAR(ray.x(), 3.0, 1e-12);
  EXPECT_NEAR(ray.y(), -3.0, 1e-12);
  EXPECT_EQ(ray.z(), 3.0);
}

TEST(PinholeCamera, NoDistortionIsTheIdentity) {
  const PinholeCamera c = test::Fr1Camera().Undistorted();
  for (const auto& px : ImageSamples(c)) {
    EXPECT_EQ((c.Undistort(px) - px).norm(), 0.0);
    EXPECT_LT((c.Distort(px) - px).norm(), 1e-12);
  }
  const Eigen::Vector4d b = c.UndistortedBounds();
  EXPECT_EQ(b[0], 0.0);
  EXPECT_EQ(b[1], 640.0);
  EXPECT_EQ(b[2], 0.0);
  EXPECT_EQ(b[3], 480.0);
  const Eigen::Vector3d p(0.3, -0.2, 1.7);
  EXPECT_LT((c.Project(p) - c.ProjectUndistorted(p)).norm(), 1e-12);
}

TEST(PinholeCamera, UndistortedBoundsEncloseTheUndistortedBorder) {
  const PinholeCamera c = test::Fr1Camera();
  const Eigen::Vector4d b = c.UndistortedBounds();
  ASSERT_LT(b[0], b[1]);
  ASSERT_LT(b[2], b[3]);
  // Compute the border's image with OpenCV, densely, and compare.
  std::vector<Eigen::Vector2d> border;
  for (int u = 0; u <= c.width; ++u) {
    border.emplace_back(u, 0.0);
    border.emplace_back(u, double(c.height));
  }
  for (int v = 0; v <= c.height; ++v) {
    border.emplace_back(0.0, v);
    border.emplace_back(double(c.width), v);
  }
  const auto ideal = CvUndistort(c, border);
  double min_u = 1e30, max_u = -1e30, min_v = 1e30, max_v = -1e30;
  for (const auto& p : ideal) {
    min_u = std::min(min_u, p.x);
    max_u = std::max(max_u, p.x);
    min_v = std::min(min_v, p.y);
    max_v = std::max(max_v, p.y);
  }
  // The bounds hold every undistorted border pixel and are no looser than needed.
  EXPECT_NEAR(b[0], min_u, 1e-3);
  EXPECT_NEAR(b[1], max_u, 1e-3);
  EXPECT_NEAR(b[2], min_v, 1e-3);
  EXPECT_NEAR(b[3], max_v, 1e-3);
  EXPECT_LE(b[0], min_u + 1e-9);
  EXPECT_GE(b[1], max_u - 1e-9);
  EXPECT_LE(b[2], min_v + 1e-9);
  EXPECT_GE(b[3], max_v - 1e-9);
}

TEST(PinholeCamera, InImage) {
  const PinholeCamera c = test::Fr1Camera();
  EXPECT_TRUE(c.InImage({0, 0}));
  EXPECT_TRUE(c.InImage({639, 479}));
  EXPECT_FALSE(c.InImage({639.01, 100}));
  EXPECT_FALSE(c.InImage({-0.01, 100}));
  EXPECT_FALSE(c.InImage({10, 10}, 19));
  EXPECT_TRUE(c.InImage({19, 19}, 19));
  EXPECT_FALSE(c.InImage({620.5, 100}, 19));
}

TEST(PinholeCamera, CheckNamesTheBadParameter) {
  auto expect_bad = [](PinholeCamera c, const std::string& key) {
    try {
      c.Check("cam.yaml");
      ADD_FAILURE() << "expected ConfigError for " << key;
    } catch (const ConfigError& e) {
      EXPECT_NE(std::string(e.what()).find("cam.yaml"), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find(key), std::string::npos) << e.what();
    }
  };
  EXPECT_NO_THROW(test::Fr1Camera().Check());
  PinholeCamera c = test::Fr1Camera();
  c.fx = 0;
  expect_bad(c, "Camera.fx");
  c = test::Fr1Camera();
  c.fy = -1;
  expect_bad(c, "Camera.fy");
  c = test::Fr1Camera();
  c.cx = NAN;
  expect_bad(c, "Camera.cx");
  c = test::Fr1Camera();
  c.k2 = INFINITY;
  expect_bad(c, "k2");
  c = test::Fr1Camera();
  c.width = 0;
  expect_bad(c, "Camera.width");
  c = test::Fr1Camera();
  c.height = -480;
  expect_bad(c, "Camera.height");
}

}  // namespace
}  // namespace voom
