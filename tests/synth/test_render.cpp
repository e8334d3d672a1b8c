// Rendering: depth against the ray caster, determinism, texture richness, detections
// against projected ground-truth quadrics, Kinect-like depth noise.
#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <opencv2/core.hpp>
#include <opencv2/features2d.hpp>
#include <opencv2/imgproc.hpp>
#include <vector>

#include "voom/synth/generator.h"

namespace voom::synth {
namespace {

RenderedFrame Render(const SynthSetup& setup, int frame, int threads, bool noise = false, uint64_t seed = 0) {
  RenderOptions options;
  options.threads = threads;
  options.depth_noise.enabled = noise;
  options.noise_seed = seed;
  return RenderFrame(setup.scene, setup.camera, setup.trajectory[frame].world_from_cam, options);
}

TEST(SynthRender, DepthAndInstancesEqualRayCasting) {
  const SynthSetup setup = BuildSynthSetup(Preset::kEasy, 3, 60, 320, 240);
  for (int frame : {0, 59}) {
    const RenderedFrame image = Render(setup, frame, 2);
    const Rigid3& world_from_cam = setup.trajectory[frame].world_from_cam;
    int object_pixels = 0;
    for (int v = 0; v < 240; v += 7) {
      for (int u = 0; u < 320; u += 7) {
        const Eigen::Vector3d dir_cam((u - setup.camera.cx) / setup.camera.fx,
                                      (v - setup.camera.cy) / setup.camera.fy, 1.0);
        const RayHit hit =
            setup.scene.Raycast(world_from_cam.translation(), world_from_cam.rotation() * dir_cam);
        ASSERT_TRUE(hit.hit);
        // Depth is z in the camera frame: distance times the ray's z cosine.
        const double z = hit.distance / dir_cam.norm();
        EXPECT_NEAR(image.depth.at<float>(v, u), z, 2e-6 * z) << u << "," << v;
        EXPECT_EQ(image.instances.at<uint8_t>(v, u), hit.object_id) << u << "," << v;
        // The back-projected pixel lies on a scene surface.
        const Eigen::Vector3d point_world = world_from_cam * (dir_cam * double(image.depth.at<float>(v, u)));
        EXPECT_LT(setup.scene.DistanceToSurface(point_world), 1e-5);
        object_pixels += hit.object_id > 0;
      }
    }
    EXPECT_GT(object_pixels, 50);
  }
}

TEST(SynthRender, SameBytesForAnyThreadCount) {
  const SynthSetup setup = BuildSynthSetup(Preset::kHard, 9, 5, 320, 240);
  const RenderedFrame one = Render(setup, 4, 1, true, 77);
  const RenderedFrame three = Render(setup, 4, 3, true, 77);
  const RenderedFrame again = Render(setup, 4, 2, true, 77);
  EXPECT_EQ(cv::norm(one.color, three.color, cv::NORM_INF), 0);
  EXPECT_EQ(cv::norm(one.depth, three.depth, cv::NORM_INF), 0);
  EXPECT_EQ(cv::norm(one.instances, three.instances, cv::NORM_INF), 0);
  EXPECT_EQ(cv::norm(one.depth, again.depth, cv::NORM_INF), 0);
  // Another noise seed changes the depth noise, not the colours.
  const RenderedFrame other = Render(setup, 4, 2, true, 78);
  EXPECT_EQ(cv::norm(one.color, other.color, cv::NORM_INF), 0);
  EXPECT_GT(cv::norm(one.depth, other.depth, cv::NORM_INF), 0);
}

// ORB needs corners: FAST at threshold 20 must find >= 800 on most 640x480 frames.
TEST(SynthRender, TexturesGiveManyFastCorners) {
  auto fast = cv::FastFeatureDetector::create(20, true);
  int frames = 0, rich = 0;
  size_t fewest = 1u << 30;
  for (Preset preset : {Preset::kEasy, Preset::kHard}) {
    const int total = PresetOptions(preset).frames;
    const SynthSetup setup = BuildSynthSetup(preset, 1, total);
    for (int frame = 0; frame < total; frame += total / 6) {
      const RenderedFrame image = Render(setup, frame, 2);
      cv::Mat gray;
      cv::cvtColor(image.color, gray, cv::COLOR_BGR2GRAY);
      std::vector<cv::KeyPoint> corners;
      fast->detect(gray, corners);
      ++frames;
      rich += corners.size() >= 800;
      fewest = std::min(fewest, corners.size());
    }
  }
  EXPECT_GE(rich, frames * 9 / 10) << "fewest corners: " << fewest;
  EXPECT_GE(fewest, 500u);
}

// Ellipse of a dual conic C* normalised to C*(2,2) = -1: C* = [[A - c c^T, -c], [-c^T, -1]],
// so the centre is c = -C*(0:1, 2) and the shape matrix A = C*(0:1, 0:1) + c c^T has the
// squared semi-axes as eigenvalues.
struct ConicEllipse {
  Eigen::Vector2d center;
  Eigen::Matrix2d shape;
};

ConicEllipse ProjectQuadric(const SceneObject& object, const PinholeCamera& camera,
                            const Rigid3& world_from_cam) {
  Eigen::Matrix4d q_star =
      Eigen::Vector4d(object.axes.x() * object.axes.x(), object.axes.y() * object.axes.y(),
                      object.axes.z() * object.axes.z(), -1.0)
          .asDiagonal();
  const Eigen::Matrix4d t = object.world_from_object.Matrix();
  q_star = t * q_star * t.transpose();
  const Eigen::Matrix<double, 3, 4> p = camera.K() * world_from_cam.Inverse().Matrix34();
  Eigen::Matrix3d c_star = p * q_star * p.transpose();
  c_star /= -c_star(2, 2);
  ConicEllipse e;
  e.center = -c_star.block<2, 1>(0, 2);
  e.shape = c_star.topLeftCorner<2, 2>() + e.center * e.center.transpose();
  return e;
}

TEST(SynthDetections, ContourEllipseMatchesProjectedQuadric) {
  const SynthSetup setup = BuildSynthSetup(Preset::kEasy, 1, 300);
  int compared = 0;
  double max_axis_error = 0, max_center_error = 0;
  for (int frame = 0; frame < 300; frame += 25) {
    const Rigid3& world_from_cam = setup.trajectory[frame].world_from_cam;
    const RenderedFrame image = Render(setup, frame, 2);
    const auto detections = DetectInstances(image.instances, setup.scene, 150);
    for (const InstanceDetection& det : detections) {
      const SceneObject* object = setup.scene.FindObject(det.object_id);
      ASSERT_NE(object, nullptr);
      EXPECT_EQ(det.category, object->category);
      if (object->shape != Shape::kEllipsoid) continue;
      const ConicEllipse truth = ProjectQuadric(*object, setup.camera, world_from_cam);
      Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> eig(truth.shape);
      const double alpha = std::sqrt(eig.eigenvalues()(1)), beta = std::sqrt(eig.eigenvalues()(0));
      // Only unoccluded, untruncated, not tiny objects: the conic's bounding box is inside
      // the image and the mask covers the conic's whole area.
      const double ex = std::sqrt(truth.shape(0, 0)), ey = std::sqrt(truth.shape(1, 1));
      if (truth.center.x() - ex < 3 || truth.center.x() + ex > 636 || truth.center.y() - ey < 3 ||
          truth.center.y() + ey > 476 || beta < 10)
        continue;
      if (det.visible_pixels < 0.97 * M_PI * alpha * beta) continue;
      ++compared;
      const Detection& d = det.detection;
      EXPECT_NEAR(d.ellipse_cx, truth.center.x(), 2.0) << "object " << object->id << " frame " << frame;
      EXPECT_NEAR(d.ellipse_cy, truth.center.y(), 2.0) << "object " << object->id << " frame " << frame;
      const double major = 0.5 * std::max(d.ellipse_w, d.ellipse_h);
      const double minor = 0.5 * std::min(d.ellipse_w, d.ellipse_h);
      // 5%, plus the half pixel by which contour pixel centres sit inside the silhouette.
      EXPECT_NEAR(major, alpha, 0.05 * alpha + 0.6) << "object " << object->id << " frame " << frame;
      EXPECT_NEAR(minor, beta, 0.05 * beta + 0.6) << "object " << object->id << " frame " << frame;
      max_axis_error =
          std::max(max_axis_error, std::max(std::abs(major / alpha - 1), std::abs(minor / beta - 1)));
      max_center_error = std::max(
          max_center_error, std::hypot(d.ellipse_cx - truth.center.x(), d.ellipse_cy - truth.center.y()));
      if (alpha > 1.2 * beta) {
        // Width runs along theta (OpenCV RotatedRect); compare the major axis direction.
        const double theta_major = d.ellipse_w >= d.ellipse_h ? d.ellipse_theta : d.ellipse_theta + M_PI / 2;
        const Eigen::Vector2d axis = eig.eigenvectors().col(1);
        double gap = std::fmod(std::abs(theta_major - std::atan2(axis.y(), axis.x())), M_PI);
        gap = std::min(gap, M_PI - gap);
        EXPECT_LT(gap * 180 / M_PI, 5.0) << "object " << object->id << " frame " << frame;
      }
      // The box is the contour's bounding rectangle: it contains the ellipse centre and
      // spans about the conic's extent.
      EXPECT_NEAR(d.BoxWidth(), 2 * ex, 0.06 * 2 * ex + 2);
      EXPECT_NEAR(d.BoxHeight(), 2 * ey, 0.06 * 2 * ey + 2);
    }
  }
  EXPECT_GE(compared, 10);
  std::printf("compared %d ellipses: max centre error %.2f px, max relative axis error %.3f\n", compared,
              max_center_error, max_axis_error);
}

TEST(SynthDetections, TinyInstancesAreDropped) {
  cv::Mat mask = cv::Mat::zeros(100, 100, CV_8U);
  const SynthScene scene = BuildDefaultScene(1);
  cv::rectangle(mask, cv::Rect(10, 10, 30, 20), cv::Scalar(1), cv::FILLED);  // 600 px
  cv::rectangle(mask, cv::Rect(60, 60, 5, 5), cv::Scalar(2), cv::FILLED);    // 25 px
  // Instance 3 split in two pieces: the largest piece gives the ellipse and the box.
  cv::rectangle(mask, cv::Rect(50, 5, 40, 20), cv::Scalar(3), cv::FILLED);
  cv::rectangle(mask, cv::Rect(80, 80, 6, 6), cv::Scalar(3), cv::FILLED);
  const auto dets = DetectInstances(mask, scene, 100);
  ASSERT_EQ(dets.size(), 2u);
  EXPECT_EQ(dets[0].object_id, 1);
  EXPECT_EQ(dets[0].detection.x1, 10);
  EXPECT_EQ(dets[0].detection.x2, 40);
  EXPECT_EQ(dets[0].detection.y2, 30);
  EXPECT_NEAR(dets[0].detection.ellipse_cx, 24.5, 0.5);
  EXPECT_EQ(dets[1].object_id, 3);
  EXPECT_EQ(dets[1].detection.x2, 90);
  EXPECT_EQ(dets[1].detection.y2, 25);
  EXPECT_EQ(dets[1].visible_pixels, 800 + 36);
}

TEST(SynthDepthNoise, KinectLikeErrorsAndHoles) {
  const SynthSetup setup = BuildSynthSetup(Preset::kHard, 1, 100);
  const RenderedFrame clean = Render(setup, 50, 2, false);
  const RenderedFrame noisy = Render(setup, 50, 2, true, 5);
  int total = 0, missing = 0;
  // Error statistics in two depth bands: sigma grows like z^2.
  double sq_near = 0, sq_far = 0;
  int n_near = 0, n_far = 0;
  for (int v = 0; v < clean.depth.rows; ++v) {
    for (int u = 0; u < clean.depth.cols; ++u) {
      const float z = clean.depth.at<float>(v, u);
      const float zn = noisy.depth.at<float>(v, u);
      ++total;
      if (zn == 0) {
        ++missing;
        continue;
      }
      const double err = zn - z;
      EXPECT_LT(std::abs(err), 0.02 * z * z + 0.01);
      if (z > 1.0 && z < 1.4) sq_near += err * err, ++n_near;
      if (z > 2.6 && z < 3.4) sq_far += err * err, ++n_far;
    }
  }
  const double fraction_missing = double(missing) / total;
  EXPECT_GT(fraction_missing, 0.01);
  EXPECT_LT(fraction_missing, 0.3);
  ASSERT_GT(n_near, 1000);
  ASSERT_GT(n_far, 1000);
  const double sigma_near = std::sqrt(sq_near / n_near), sigma_far = std::sqrt(sq_far / n_far);
  // (3.0 / 1.2)^2 = 6.25 between the band centres; allow for quantisation effects.
  EXPECT_GT(sigma_far / sigma_near, 3.5);
  EXPECT_GT(sigma_near, 0.001);
  EXPECT_LT(sigma_near, 0.01);
}

}  // namespace
}  // namespace voom::synth
