#pragma once
// Everything the tracker needs to know about one RGB-D image's features: ORB keypoints
// (distorted and undistorted), descriptors, depth and virtual stereo coordinate per
// keypoint, the scale tables and a grid for fast window queries.
#include <memory>
#include <vector>

#include <opencv2/core/mat.hpp>
#include <opencv2/core/types.hpp>

#include "voom/core/camera.h"
#include "voom/core/config.h"
#include "voom/core/descriptor.h"
#include "voom/core/rigid3.h"
#include "voom/features/orb_extractor.h"

namespace voom {

// Undistorted-pixel bounds of the image (PinholeCamera::UndistortedBounds()).
struct ImageBounds {
  float min_x = 0, max_x = 0, min_y = 0, max_y = 0;
  bool Contains(float u, float v) const { return u >= min_x && u < max_x && v >= min_y && v < max_y; }
};

// Keypoints bucketed into cols x rows cells over the undistorted bounds (compressed
// storage: cell c holds indices[cell_start[c] .. cell_start[c + 1])). Keypoints outside
// the bounds go to the nearest border cell, so no keypoint is unreachable.
class FeatureGrid {
 public:
  static constexpr int kDefaultCols = 64, kDefaultRows = 48;

  FeatureGrid() = default;
  FeatureGrid(const ImageBounds& bounds, const std::vector<cv::KeyPoint>& keypoints_undistorted,
              int cols = kDefaultCols, int rows = kDefaultRows);

  int cols() const { return cols_; }
  int rows() const { return rows_; }
  // Indices of the keypoints with |u - x| < radius and |v - y| < radius (a square window,
  // as ORB-SLAM2) and, when min_level > 0, octave >= min_level and, when max_level >= 0,
  // octave <= max_level. Ascending index order. Appends to *out after clearing it.
  void FeaturesInArea(const std::vector<cv::KeyPoint>& keypoints_undistorted, float x, float y, float radius,
                      int min_level, int max_level, std::vector<int>* out) const;
  // Cell of a point (clamped to the grid).
  void CellOf(float u, float v, int* cx, int* cy) const;

 private:
  ImageBounds bounds_;
  int cols_ = 0, rows_ = 0;
  float inv_cell_w_ = 0, inv_cell_h_ = 0;
  std::vector<int> cell_start_, indices_;
};

struct FrameFeatures {
  // ORB keypoints in distorted level-0 pixels (as detected): octave = level, angle in
  // degrees, response = FAST score.
  std::vector<cv::KeyPoint> keypoints;
  // The same keypoints with undistorted (ideal pinhole) pixel coordinates.
  std::vector<cv::KeyPoint> keypoints_undistorted;
  std::vector<Descriptor> descriptors;
  // Depth in metres from the registered depth image at the distorted keypoint (nearest
  // pixel); <= 0 = no reading.
  std::vector<float> depth;
  // Virtual right-image coordinate u_undistorted - bf / depth; -1 when there is no depth.
  // Use depth > 0, not the sign of u_right, to test validity (u_right may be negative).
  std::vector<float> u_right;
  ScalePyramid scales;
  ImageBounds bounds;
  FeatureGrid grid;
  float bf = 0;           // baseline x fx of the virtual stereo pair (m px)
  float close_depth = 0;  // points with 0 < depth < close_depth are "close" (config.CloseDepth())

  size_t size() const { return keypoints.size(); }
  bool HasDepth(size_t i) const { return depth[i] > 0; }
  bool IsClose(size_t i) const { return depth[i] > 0 && depth[i] < close_depth; }

  // Indices of keypoints (undistorted) inside the square window of half-size `radius`
  // around (x, y), limited to levels [min_level, max_level] (min_level <= 0 / max_level
  // < 0: no limit), like ORB-SLAM2's Frame::GetFeaturesInArea.
  std::vector<int> FeaturesInArea(float x, float y, float radius, int min_level = -1, int max_level = -1) const;
  void FeaturesInArea(float x, float y, float radius, int min_level, int max_level, std::vector<int>* out) const;

  // Camera-frame point of keypoint i from its depth (needs HasDepth(i)).
  Eigen::Vector3d UnprojectKeypoint(size_t i, const PinholeCamera& camera) const;
};

// Undistorts many pixels with the camera's distortion model (same result as
// PinholeCamera::Undistort per point; no per-pixel tables).
std::vector<cv::Point2f> UndistortPoints(const std::vector<cv::Point2f>& distorted, const PinholeCamera& camera);

// Converts a colour image to grey the way the extractor expects: `rgb` = 1 when the
// channels are R, G, B (Camera.RGB), 0 for B, G, R (cv::imread and TumSequence::LoadColor
// give BGR, so pass 0 for them). Grey input is returned as is.
cv::Mat ToGray(const cv::Mat& image, bool rgb_order);

// Extracts ORB features and fills a FrameFeatures with depth, u_right, bounds and grid.
// `depth_m` is CV_32F in metres registered to the colour image (0 or NaN = none); it may
// be empty (no depth). Throws InputError on a wrong image type or size mismatch.
class FrameFeatureExtractor {
 public:
  FrameFeatureExtractor(const PinholeCamera& camera, const SystemConfig& config);
  FrameFeatures Extract(const cv::Mat& gray, const cv::Mat& depth_m);
  // (Re)computes f's depth and u_right from `depth_m`. With `depth_from_color` (the camera at
  // the depth image's time from the camera at the colour image's time), each keypoint's depth
  // is read where its point was when the depth image was taken, and returned as the point's
  // depth at colour time (Tracking.depthTimeCompensation); null = the pixel under the keypoint.
  void AttachDepth(FrameFeatures* f, const cv::Mat& depth_m, const Rigid3* depth_from_color) const;
  const OrbExtractor& orb() const { return orb_; }

 private:
  // True when every depth pixel within edge_radius_ of (x, y) is valid and within
  // edge_tolerance_ * depth of `depth` (see TrackingOptions::depth_edge_tolerance).
  bool DepthAgreesAround(const cv::Mat& depth_m, int x, int y, float depth) const;
  // Depth (m) at the nearest pixel, 0 when there is none or it fails DepthAgreesAround.
  float DepthAt(const cv::Mat& depth_m, const Eigen::Vector2d& distorted_pixel) const;

  PinholeCamera camera_;
  float bf_, close_depth_;
  int edge_radius_;
  float edge_tolerance_;
  bool use_far_depth_;
  ImageBounds bounds_;
  OrbExtractor orb_;
};

// Convenience: one call with a per-thread cached extractor for (camera, config.orb).
FrameFeatures ExtractFrameFeatures(const cv::Mat& gray, const cv::Mat& depth_m, const PinholeCamera& camera,
                                   const SystemConfig& config);

}  // namespace voom
