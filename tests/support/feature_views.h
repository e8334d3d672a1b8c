#pragma once
// Hand-built views for the projection tests (tracking's map vote, mapping's object fusion): one
// level-0 keypoint per world point, seen from a known pose, with its depth and the virtual
// u_right = u - 40 / z (bf = 40), on a 640 x 480 image grid. Header-only: test_support itself
// links only voom_core.
#include <vector>

#include <Eigen/Core>

#include "voom/core/camera.h"
#include "voom/core/rigid3.h"
#include "voom/features/frame_features.h"

namespace voom::test {

// A 640 x 480 image's bounds and keypoint grid, for the projection searches.
inline void SetGrid(FrameFeatures& f) {
  f.bounds = ImageBounds{0, 640, 0, 480};
  f.grid = FeatureGrid(f.bounds, f.keypoints_undistorted);
}

// Features of a view of `points` (world) from `cam_from_world`, one keypoint each, in order.
inline FrameFeatures View(const std::vector<Eigen::Vector3d>& points, const std::vector<Descriptor>& descriptors,
                          const Rigid3& cam_from_world, const PinholeCamera& camera) {
  FrameFeatures f;
  f.scales = ScalePyramid::Make(8, 1.2);
  for (size_t i = 0; i < points.size(); ++i) {
    const Eigen::Vector3d pc = cam_from_world * points[i];
    const Eigen::Vector2d uv = camera.ProjectUndistorted(pc);
    cv::KeyPoint kp(float(uv.x()), float(uv.y()), 31, -1, 0, 0);
    f.keypoints.push_back(kp);
    f.keypoints_undistorted.push_back(kp);
    f.descriptors.push_back(descriptors[i]);
    f.depth.push_back(float(pc.z()));
    f.u_right.push_back(float(uv.x() - 40.0 / pc.z()));
  }
  SetGrid(f);
  return f;
}

}  // namespace voom::test
