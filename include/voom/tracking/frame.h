#pragma once
// The frame being tracked: its features, pose estimate and matches to map points.
#include <cstdint>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core/mat.hpp>

#include "voom/features/frame_features.h"
#include "voom/map/map.h"

namespace voom {

struct Frame {
  int64_t id = -1;
  double timestamp = 0;
  FrameFeatures features;
  Rigid3 cam_from_world;
  bool has_pose = false;
  std::vector<MapPoint*> points;  // per keypoint, nullptr = unmatched
  std::vector<bool> outliers;     // per keypoint, set by pose optimisation
  std::vector<bool> guided;       // per keypoint, matched through an object (coarse-to-fine)
  // The old points of the associated objects agree with one pose, not with this frame's:
  // the recent map has drifted (Tracker::AddObjectGuidedMatches); the frame asks for a keyframe.
  bool object_drift = false;
  Keyframe* reference_keyframe = nullptr;
  cv::Mat color;  // BGR, kept for the keyframe it may become (point colours, objects)
  cv::Mat depth;  // metres
  // Rolling shutter: the undistorted keypoints as detected, and the rotation rate (rad/s,
  // camera frame) that moved features.keypoints_undistorted to the middle row's time.
  std::vector<cv::Point2f> as_detected;
  Eigen::Vector3d shutter_omega = Eigen::Vector3d::Zero();

  void ResetMatches() {
    points.assign(features.size(), nullptr);
    outliers.assign(features.size(), false);
    guided.assign(features.size(), false);
    object_drift = false;
  }
  int NumMatches() const {
    int n = 0;
    for (size_t i = 0; i < points.size(); ++i) n += (points[i] && !outliers[i]) ? 1 : 0;
    return n;
  }
};

}  // namespace voom
