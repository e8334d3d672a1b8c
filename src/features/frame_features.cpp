#include "voom/features/frame_features.h"

#include <algorithm>
#include <cmath>
#include <string>

#include <opencv2/imgproc.hpp>

#include "voom/core/error.h"

namespace voom {

FeatureGrid::FeatureGrid(const ImageBounds& bounds, const std::vector<cv::KeyPoint>& keypoints, int cols, int rows)
    : bounds_(bounds), cols_(cols), rows_(rows) {
  inv_cell_w_ = cols / std::max(bounds.max_x - bounds.min_x, 1e-3f);
  inv_cell_h_ = rows / std::max(bounds.max_y - bounds.min_y, 1e-3f);
  // Counting sort into cells: two passes, no per-cell allocations.
  cell_start_.assign(cols * rows + 1, 0);
  std::vector<int> cell_of(keypoints.size());
  for (size_t i = 0; i < keypoints.size(); ++i) {
    int cx, cy;
    CellOf(keypoints[i].pt.x, keypoints[i].pt.y, &cx, &cy);
    cell_of[i] = cy * cols + cx;
    ++cell_start_[cell_of[i] + 1];
  }
  for (int c = 0; c < cols * rows; ++c) cell_start_[c + 1] += cell_start_[c];
  indices_.resize(keypoints.size());
  std::vector<int> fill(cell_start_.begin(), cell_start_.end() - 1);
  for (size_t i = 0; i < keypoints.size(); ++i) indices_[fill[cell_of[i]]++] = static_cast<int>(i);
}

void FeatureGrid::CellOf(float u, float v, int* cx, int* cy) const {
  const float fx = std::floor((u - bounds_.min_x) * inv_cell_w_);
  const float fy = std::floor((v - bounds_.min_y) * inv_cell_h_);
  // Clamp in float first: a far-away (or NaN) coordinate must not overflow the int cast.
  *cx = std::isfinite(fx) ? static_cast<int>(std::clamp(fx, 0.0f, float(cols_ - 1))) : 0;
  *cy = std::isfinite(fy) ? static_cast<int>(std::clamp(fy, 0.0f, float(rows_ - 1))) : 0;
}

void FeatureGrid::FeaturesInArea(const std::vector<cv::KeyPoint>& keypoints, float x, float y, float radius,
                                 int min_level, int max_level, std::vector<int>* out) const {
  out->clear();
  if (cols_ == 0 || !(radius >= 0) || !std::isfinite(x) || !std::isfinite(y)) return;
  int cx0, cy0, cx1, cy1;
  CellOf(x - radius, y - radius, &cx0, &cy0);
  CellOf(x + radius, y + radius, &cx1, &cy1);
  const bool check_min = min_level > 0, check_max = max_level >= 0;
  for (int cy = cy0; cy <= cy1; ++cy) {
    for (int cx = cx0; cx <= cx1; ++cx) {
      const int c = cy * cols_ + cx;
      for (int k = cell_start_[c]; k < cell_start_[c + 1]; ++k) {
        const int i = indices_[k];
        const cv::KeyPoint& kp = keypoints[i];
        if (check_min && kp.octave < min_level) continue;
        if (check_max && kp.octave > max_level) continue;
        if (std::abs(kp.pt.x - x) < radius && std::abs(kp.pt.y - y) < radius) out->push_back(i);
      }
    }
  }
  // Cells are visited row by row; callers (and tests) like a canonical order.
  std::sort(out->begin(), out->end());
}

std::vector<int> FrameFeatures::FeaturesInArea(float x, float y, float radius, int min_level, int max_level) const {
  std::vector<int> out;
  grid.FeaturesInArea(keypoints_undistorted, x, y, radius, min_level, max_level, &out);
  return out;
}

void FrameFeatures::FeaturesInArea(float x, float y, float radius, int min_level, int max_level,
                                   std::vector<int>* out) const {
  grid.FeaturesInArea(keypoints_undistorted, x, y, radius, min_level, max_level, out);
}

Eigen::Vector3d FrameFeatures::UnprojectKeypoint(size_t i, const PinholeCamera& camera) const {
  const cv::Point2f& p = keypoints_undistorted[i].pt;
  return camera.Unproject(Eigen::Vector2d(p.x, p.y), depth[i]);
}

std::vector<cv::Point2f> UndistortPoints(const std::vector<cv::Point2f>& distorted, const PinholeCamera& camera) {
  std::vector<cv::Point2f> out(distorted.size());
  if (!camera.HasDistortion()) {
    std::copy(distorted.begin(), distorted.end(), out.begin());
    return out;
  }
  for (size_t i = 0; i < distorted.size(); ++i) {
    const Eigen::Vector2d u = camera.Undistort(Eigen::Vector2d(distorted[i].x, distorted[i].y));
    out[i] = cv::Point2f(static_cast<float>(u.x()), static_cast<float>(u.y()));
  }
  return out;
}

cv::Mat ToGray(const cv::Mat& image, bool rgb_order) {
  if (image.channels() == 1) return image;
  cv::Mat gray;
  if (image.channels() == 3) {
    cv::cvtColor(image, gray, rgb_order ? cv::COLOR_RGB2GRAY : cv::COLOR_BGR2GRAY);
  } else if (image.channels() == 4) {
    cv::cvtColor(image, gray, rgb_order ? cv::COLOR_RGBA2GRAY : cv::COLOR_BGRA2GRAY);
  } else {
    throw InputError("ToGray: unsupported image with " + std::to_string(image.channels()) + " channels");
  }
  return gray;
}

FrameFeatureExtractor::FrameFeatureExtractor(const PinholeCamera& camera, const SystemConfig& config)
    : camera_(camera),
      bf_(static_cast<float>(config.bf)),
      close_depth_(static_cast<float>(config.CloseDepth())),
      edge_radius_(config.tracking.depth_edge_radius),
      edge_tolerance_(static_cast<float>(config.tracking.depth_edge_tolerance)),
      use_far_depth_(config.tracking.far_depth != 0),
      orb_(config.orb) {
  const Eigen::Vector4d b = camera.UndistortedBounds();
  bounds_ = {static_cast<float>(b[0]), static_cast<float>(b[1]), static_cast<float>(b[2]), static_cast<float>(b[3])};
}

bool FrameFeatureExtractor::DepthAgreesAround(const cv::Mat& depth_m, int x, int y, float depth) const {
  if (edge_tolerance_ <= 0) return true;
  const float band = edge_tolerance_ * depth;
  for (int yy = std::max(0, y - edge_radius_); yy <= std::min(depth_m.rows - 1, y + edge_radius_); ++yy) {
    const float* row = depth_m.ptr<float>(yy);
    for (int xx = std::max(0, x - edge_radius_); xx <= std::min(depth_m.cols - 1, x + edge_radius_); ++xx) {
      const float q = row[xx];
      if (!(q > 0) || std::abs(q - depth) > band) return false;  // hole or edge
    }
  }
  return true;
}

FrameFeatures FrameFeatureExtractor::Extract(const cv::Mat& gray, const cv::Mat& depth_m) {
  if (!depth_m.empty()) {
    if (depth_m.type() != CV_32FC1) {
      throw InputError("ExtractFrameFeatures: depth must be CV_32F metres, got type " + std::to_string(depth_m.type()));
    }
    if (depth_m.size() != gray.size()) {
      throw InputError("ExtractFrameFeatures: depth " + std::to_string(depth_m.cols) + "x" +
                       std::to_string(depth_m.rows) + " does not match the image " + std::to_string(gray.cols) + "x" +
                       std::to_string(gray.rows));
    }
  }
  FrameFeatures f;
  orb_.Extract(gray, &f.keypoints, &f.descriptors);
  const size_t n = f.keypoints.size();
  f.scales = orb_.scales();
  f.bounds = bounds_;
  f.bf = bf_;
  f.close_depth = close_depth_;

  std::vector<cv::Point2f> distorted(n);
  for (size_t i = 0; i < n; ++i) distorted[i] = f.keypoints[i].pt;
  const std::vector<cv::Point2f> undistorted = UndistortPoints(distorted, camera_);
  f.keypoints_undistorted = f.keypoints;
  for (size_t i = 0; i < n; ++i) f.keypoints_undistorted[i].pt = undistorted[i];

  AttachDepth(&f, depth_m, nullptr);
  f.grid = FeatureGrid(f.bounds, f.keypoints_undistorted);
  return f;
}

float FrameFeatureExtractor::DepthAt(const cv::Mat& depth_m, const Eigen::Vector2d& distorted_pixel) const {
  // Outside the image (a compensated position may be): no reading.
  if (!(distorted_pixel.x() > -0.5 && distorted_pixel.x() < depth_m.cols - 0.5 && distorted_pixel.y() > -0.5 &&
        distorted_pixel.y() < depth_m.rows - 0.5)) {
    return 0;
  }
  const int x = std::clamp(cvRound(float(distorted_pixel.x())), 0, depth_m.cols - 1);
  const int y = std::clamp(cvRound(float(distorted_pixel.y())), 0, depth_m.rows - 1);
  const float d = depth_m.at<float>(y, x);
  if (!(std::isfinite(d) && d > 0) || !DepthAgreesAround(depth_m, x, y, d)) return 0;
  return d;
}

void FrameFeatureExtractor::AttachDepth(FrameFeatures* f, const cv::Mat& depth_m, const Rigid3* depth_from_color) const {
  const size_t n = f->keypoints.size();
  f->depth.assign(n, -1.0f);
  f->u_right.assign(n, -1.0f);
  if (depth_m.empty()) return;
  for (size_t i = 0; i < n; ++i) {
    // The depth image is registered to the raw colour image, not to the undistorted one:
    // look up the distorted keypoint (nearest pixel).
    const cv::Point2f& raw = f->keypoints[i].pt;
    const cv::Point2f& ideal = f->keypoints_undistorted[i].pt;
    float d = DepthAt(depth_m, Eigen::Vector2d(raw.x, raw.y));
    if (depth_from_color != nullptr) {
      // Fixed point z <- depth image at the pixel where the colour-time point x(z) was at depth
      // time; the result is the point's z at colour time. Start from the uncompensated reading
      // (or a pure rotation, whose flow does not depend on depth, when there is none).
      const Eigen::Vector2d pixel(ideal.x, ideal.y);
      bool rotation_only = !(d > 0);
      double z = rotation_only ? 1.0 : d;
      d = 0;
      for (int iteration = 0; iteration < 2; ++iteration) {
        const Eigen::Vector3d at_color = camera_.Unproject(pixel, z);
        const Eigen::Vector3d at_depth =
            rotation_only ? Eigen::Vector3d(depth_from_color->rotation() * at_color) : *depth_from_color * at_color;
        if (!(at_depth.z() > 1e-3)) break;
        const Eigen::Vector2d ideal_at_depth = camera_.ProjectUndistorted(at_depth);
        const float reading = DepthAt(depth_m, camera_.Distort(ideal_at_depth));
        if (!(reading > 0)) break;
        const Eigen::Vector3d back = depth_from_color->Inverse() * camera_.Unproject(ideal_at_depth, reading);
        if (!(back.z() > 1e-3)) break;
        z = back.z();
        d = static_cast<float>(z);
        rotation_only = false;
      }
    }
    if (!use_far_depth_ && d > close_depth_) d = 0;
    if (std::isfinite(d) && d > 0) {
      f->depth[i] = d;
      f->u_right[i] = ideal.x - bf_ / d;
    }
  }
}

FrameFeatures ExtractFrameFeatures(const cv::Mat& gray, const cv::Mat& depth_m, const PinholeCamera& camera,
                                   const SystemConfig& config) {
  struct Cache {
    PinholeCamera camera;
    SystemConfig config;
    std::unique_ptr<FrameFeatureExtractor> extractor;
  };
  thread_local Cache cache;
  auto same_camera = [](const PinholeCamera& a, const PinholeCamera& b) {
    return a.fx == b.fx && a.fy == b.fy && a.cx == b.cx && a.cy == b.cy && a.k1 == b.k1 && a.k2 == b.k2 &&
           a.p1 == b.p1 && a.p2 == b.p2 && a.k3 == b.k3 && a.width == b.width && a.height == b.height;
  };
  const OrbOptions& o = config.orb;
  const OrbOptions& c = cache.config.orb;
  const bool same = cache.extractor && same_camera(cache.camera, camera) && cache.config.bf == config.bf &&
                    cache.config.th_depth == config.th_depth && cache.config.camera.fx == config.camera.fx &&
                    o.num_features == c.num_features && o.scale_factor == c.scale_factor &&
                    o.num_levels == c.num_levels && o.initial_fast_threshold == c.initial_fast_threshold &&
                    o.min_fast_threshold == c.min_fast_threshold &&
                    cache.config.tracking.depth_edge_radius == config.tracking.depth_edge_radius &&
                    cache.config.tracking.depth_edge_tolerance == config.tracking.depth_edge_tolerance &&
                    cache.config.tracking.far_depth == config.tracking.far_depth;
  if (!same) {
    cache.camera = camera;
    cache.config = config;
    cache.extractor = std::make_unique<FrameFeatureExtractor>(camera, config);
  }
  return cache.extractor->Extract(gray, depth_m);
}

}  // namespace voom
