// Geometry checks independent of golden images: what the renderer draws lands where a
// pinhole camera says it must.
#include <cmath>

#include <gtest/gtest.h>
#include <opencv2/core.hpp>

#include "test_scenes.h"
#include "voom/viewer/egl_context.h"
#include "voom/viewer/renderer.h"

namespace voom::viewer {
namespace {

// A camera with off-centre principal point and non-square pixels, looking roughly along
// +z from slightly above and to the side (so nothing is axis-aligned by accident).
ViewCamera TestCamera() {
  ViewCamera view;
  view.width = 400;
  view.height = 300;
  view.fx = 420;
  view.fy = 400;
  view.cx = 185.3;
  view.cy = 160.7;
  const Eigen::Matrix3d world_from_cam_rotation =
      (Eigen::AngleAxisd(0.2, Eigen::Vector3d::UnitY()) * Eigen::AngleAxisd(-0.1, Eigen::Vector3d::UnitX()))
          .toRotationMatrix();
  const Rigid3 world_from_cam(world_from_cam_rotation, Eigen::Vector3d(-0.3, -0.2, -0.5));
  view.cam_from_world = world_from_cam.Inverse();
  view.near_plane = 0.1;
  view.far_plane = 20;
  return view;
}

RendererOptions OptionsFor(const ViewCamera& view) {
  RendererOptions options;
  options.width = view.width;
  options.height = view.height;
  return options;
}

TEST(RenderGeometry, PointsLandOnTheirProjectedPixels) {
  const ViewCamera view = TestCamera();
  const std::vector<Eigen::Vector3d> points = {
      {0.0, 0.0, 2.0}, {0.4, 0.3, 2.5}, {-0.5, -0.2, 1.8}, {0.2, -0.4, 3.0}, {-0.3, 0.35, 2.2}};
  SceneGeometry scene;
  for (const auto& p : points) {
    scene.points.push_back(p.cast<float>());
    scene.point_colors.push_back({0, 0, 0});
  }
  scene.point_size_px = 7;
  OffscreenRenderer renderer(OptionsFor(view));
  renderer.SetScene(scene);
  const cv::Mat image = renderer.Render(view);
  ASSERT_EQ(image.cols, view.width);
  ASSERT_EQ(image.rows, view.height);
  for (const auto& p : points) {
    const Eigen::Vector2d expected = view.Project(p);
    ASSERT_TRUE(expected.x() > 10 && expected.x() < view.width - 10 && expected.y() > 10 &&
                expected.y() < view.height - 10)
        << "test point must be inside the image: " << expected.transpose();
    // Darkness-weighted centroid in a window around the expected pixel.
    double sum = 0, su = 0, sv = 0;
    for (int v = static_cast<int>(expected.y()) - 8; v <= static_cast<int>(expected.y()) + 8; ++v) {
      for (int u = static_cast<int>(expected.x()) - 8; u <= static_cast<int>(expected.x()) + 8; ++u) {
        const double w = 255.0 - image.at<cv::Vec3b>(v, u)[1];
        sum += w;
        su += w * u;
        sv += w * v;
      }
    }
    ASSERT_GT(sum, 255.0 * 20) << "no point drawn near " << expected.transpose();
    EXPECT_NEAR(su / sum, expected.x(), 0.15) << "point " << p.transpose();
    EXPECT_NEAR(sv / sum, expected.y(), 0.15) << "point " << p.transpose();
  }
}

// Analytic silhouette: Q* = T diag(a^2, b^2, c^2, -1) T^T (T = world_from_object),
// C* = P Q* P^T with P = K [R | t] (cam_from_world); the point conic C = (C*)^-1 and a
// pixel x is inside when x^T C x has the sign it has at the ellipse centre.
cv::Mat AnalyticEllipseMask(const ViewCamera& view, const EllipsoidInstance& e) {
  Eigen::Matrix4d world_from_object = e.world_from_object.Matrix();
  const Eigen::Vector4d d(e.axes.x() * e.axes.x(), e.axes.y() * e.axes.y(), e.axes.z() * e.axes.z(), -1.0);
  const Eigen::Matrix4d dual_quadric = world_from_object * d.asDiagonal() * world_from_object.transpose();
  Eigen::Matrix3d k = Eigen::Matrix3d::Identity();
  k(0, 0) = view.fx;
  k(1, 1) = view.fy;
  k(0, 2) = view.cx;
  k(1, 2) = view.cy;
  const Eigen::Matrix<double, 3, 4> p = k * view.cam_from_world.Matrix34();
  const Eigen::Matrix3d dual_conic = p * dual_quadric * p.transpose();
  const Eigen::Matrix3d conic = dual_conic.inverse();
  const Eigen::Vector3d centre(dual_conic(0, 2) / dual_conic(2, 2), dual_conic(1, 2) / dual_conic(2, 2), 1.0);
  const double inside_sign = centre.dot(conic * centre) < 0 ? -1.0 : 1.0;
  cv::Mat mask(view.height, view.width, CV_8U, cv::Scalar(0));
  for (int v = 0; v < view.height; ++v) {
    for (int u = 0; u < view.width; ++u) {
      const Eigen::Vector3d x(u, v, 1.0);
      if (inside_sign * x.dot(conic * x) > 0) mask.at<uint8_t>(v, u) = 255;
    }
  }
  return mask;
}

double Iou(const cv::Mat& a, const cv::Mat& b) {
  int inter = 0, uni = 0;
  for (int i = 0; i < a.rows * a.cols; ++i) {
    const bool x = a.data[i] != 0, y = b.data[i] != 0;
    inter += x && y;
    uni += x || y;
  }
  return uni == 0 ? 0.0 : static_cast<double>(inter) / uni;
}

TEST(RenderGeometry, EllipsoidCoversItsProjectedConic) {
  const ViewCamera view = TestCamera();
  EllipsoidInstance e;
  e.world_from_object = Rigid3(Eigen::Quaterniond(Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, 2, 0.5).normalized())),
                               Eigen::Vector3d(0.1, 0.05, 2.2));
  e.axes = Eigen::Vector3d(0.45, 0.25, 0.15);
  e.color = {30, 90, 200};
  SceneGeometry scene;
  scene.ellipsoids.push_back(e);
  OffscreenRenderer renderer(OptionsFor(view));
  renderer.SetScene(scene);
  const cv::Mat rendered = test::ForegroundMask(renderer.Render(view), scene.background, 60);
  const cv::Mat analytic = AnalyticEllipseMask(view, e);
  const int area = cv::countNonZero(analytic);
  ASSERT_GT(area, 2000) << "the test ellipse should be a sizeable part of the image";
  ASSERT_LT(area, view.width * view.height / 2);
  const double iou = Iou(rendered, analytic);
  std::printf("ellipsoid silhouette vs analytic conic: IoU %.4f over %d px\n", iou, area);
  EXPECT_GE(iou, 0.95);
  // Non-vacuous: the same ellipse shifted by a few pixels must score clearly worse.
  cv::Mat shifted = cv::Mat::zeros(analytic.size(), CV_8U);
  analytic(cv::Rect(0, 0, analytic.cols - 12, analytic.rows)).copyTo(shifted(cv::Rect(12, 0, analytic.cols - 12, analytic.rows)));
  EXPECT_LT(Iou(rendered, shifted), 0.9);
  // Also the wireframe stays inside the silhouette.
  scene.ellipsoid_wireframe = true;
  renderer.SetScene(scene);
  const cv::Mat wire = test::ForegroundMask(renderer.Render(view), scene.background, 60);
  cv::Mat outside;
  cv::bitwise_and(wire, ~analytic, outside);
  EXPECT_GT(cv::countNonZero(wire), 300);
  EXPECT_LT(cv::countNonZero(outside), cv::countNonZero(wire) / 10);
}

TEST(RenderGeometry, NearerSurfaceWinsTheDepthTest) {
  const ViewCamera view = TestCamera();
  SceneGeometry scene;
  EllipsoidInstance far_one, near_one;
  far_one.world_from_object = Rigid3(Eigen::Quaterniond::Identity(), Eigen::Vector3d(0, 0, 3.0));
  far_one.axes = Eigen::Vector3d(0.5, 0.5, 0.5);
  far_one.color = {255, 0, 0};
  near_one.world_from_object = Rigid3(Eigen::Quaterniond::Identity(), Eigen::Vector3d(0, 0, 2.0));
  near_one.axes = Eigen::Vector3d(0.1, 0.1, 0.1);
  near_one.color = {0, 0, 255};
  // Drawn far-last, so only the depth test can put the near one on top.
  scene.ellipsoids = {near_one, far_one};
  OffscreenRenderer renderer(OptionsFor(view));
  renderer.SetScene(scene);
  const cv::Mat image = renderer.Render(view);
  const Eigen::Vector2d c = view.Project(Eigen::Vector3d(0, 0, 2.0));
  const cv::Vec3b centre = image.at<cv::Vec3b>(static_cast<int>(std::lround(c.y())), static_cast<int>(std::lround(c.x())));
  EXPECT_GT(centre[0], 100) << "blue (near) expected at the centre";
  EXPECT_LT(centre[2], 50);
}

TEST(RenderGeometry, PolylineSegmentsBehindTheCameraAreClipped) {
  const ViewCamera view = TestCamera();
  SceneGeometry scene;
  Polyline line;
  // From far in front to far behind the camera: only the visible half may be drawn, and
  // it must not wrap around to the other side of the image.
  const Rigid3 world_from_cam = view.cam_from_world.Inverse();
  line.vertices = {(world_from_cam * Eigen::Vector3d(0.3, 0.0, 4.0)).cast<float>(),
                   (world_from_cam * Eigen::Vector3d(0.3, 0.0, -4.0)).cast<float>()};
  line.width_px = 3;
  scene.lines.push_back(line);
  OffscreenRenderer renderer(OptionsFor(view));
  renderer.SetScene(scene);
  const cv::Mat mask = test::ForegroundMask(renderer.Render(view), scene.background, 60);
  const double u_far = view.fx * 0.3 / 4.0 + view.cx;
  ASSERT_GT(cv::countNonZero(mask), 50);
  for (int v = 0; v < mask.rows; ++v) {
    for (int u = 0; u < mask.cols; ++u) {
      if (mask.at<uint8_t>(v, u)) {
        ASSERT_GE(u, u_far - 3) << "line drawn left of its far end at " << u << "," << v;
      }
    }
  }
}

TEST(RenderGeometry, RenderingIsDeterministic) {
  const ViewCamera view = TestCamera();
  SceneGeometry scene;
  EllipsoidInstance e;
  e.world_from_object = Rigid3(Eigen::Quaterniond::Identity(), Eigen::Vector3d(0, 0, 2.5));
  e.axes = Eigen::Vector3d(0.4, 0.2, 0.3);
  scene.ellipsoids.push_back(e);
  for (int i = 0; i < 200; ++i) {
    scene.points.emplace_back(std::sin(i) * 0.8f, std::cos(1.3 * i) * 0.5f, 2.0f + 0.01f * i);
    scene.point_colors.push_back({static_cast<uint8_t>(i), 100, 50});
  }
  OffscreenRenderer renderer(OptionsFor(view));
  renderer.SetScene(scene);
  const cv::Mat a = renderer.Render(view);
  const cv::Mat b = renderer.Render(view);
  EXPECT_EQ(cv::norm(a, b, cv::NORM_INF), 0.0);
}

TEST(RenderGeometry, ViewSizeMustMatchTheRenderer) {
  ViewCamera view = TestCamera();
  OffscreenRenderer renderer(OptionsFor(view));
  view.width += 1;
  EXPECT_THROW(renderer.Render(view), ConfigError);
}

TEST(EglContextTest, BogusPlatformFailsWithATypedError) {
  try {
    EglContext context(EglPlatform::kInvalid);
    FAIL() << "a bogus EGL platform must not give a context";
  } catch (const RenderError& e) {
    EXPECT_NE(std::string(e.what()).find("EGL unavailable"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("invalid"), std::string::npos) << e.what();
  }
  RendererOptions options;
  options.platform = EglPlatform::kInvalid;
  EXPECT_THROW(OffscreenRenderer renderer(options), RenderError);
  EXPECT_THROW(ParseEglPlatform("wayland-please"), ConfigError);
}

TEST(EglContextTest, SurfacelessAndSharedDisplaysWork) {
  EglContext a(EglPlatform::kSurfaceless);
  EXPECT_EQ(a.platform(), EglPlatform::kSurfaceless);
  EXPECT_FALSE(a.renderer().empty());
  {
    // A second context on the same display, destroyed first, must leave the first usable.
    EglContext b(EglPlatform::kAuto);
    b.MakeCurrent();
  }
  EXPECT_NO_THROW(a.MakeCurrent());
  RendererOptions options;
  options.width = 64;
  options.height = 48;
  OffscreenRenderer renderer(options);
  EXPECT_GE(renderer.samples(), 2) << "multisampling expected on Mesa";
}

}  // namespace
}  // namespace voom::viewer
