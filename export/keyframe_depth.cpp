#include "voom/export/keyframe_depth.h"

#include <cmath>
#include <filesystem>

#include "voom/core/error.h"
#include "voom/io/tum_sequence.h"

namespace voom {

namespace fs = std::filesystem;

UndistortionLookup::UndistortionLookup(const PinholeCamera& camera, int stride)
    : stride_(stride),
      cols_((camera.width + stride - 1) / stride),
      rows_((camera.height + stride - 1) / stride) {
  rays_.resize(size_t(cols_) * rows_);
  for (int r = 0; r < rows_; ++r) {
    for (int c = 0; c < cols_; ++c) {
      const Eigen::Vector2d ideal = camera.Undistort({double(c * stride), double(r * stride)});
      rays_[size_t(r) * cols_ + c] = Eigen::Vector2f(float((ideal.x() - camera.cx) / camera.fx),
                                                      float((ideal.y() - camera.cy) / camera.fy));
    }
  }
}

void UndistortRemapMaps(const PinholeCamera& camera, cv::Mat* map_u, cv::Mat* map_v) {
  map_u->create(camera.height, camera.width, CV_32F);
  map_v->create(camera.height, camera.width, CV_32F);
  for (int v = 0; v < camera.height; ++v) {
    float* mu = map_u->ptr<float>(v);
    float* mv = map_v->ptr<float>(v);
    for (int u = 0; u < camera.width; ++u) {
      const Eigen::Vector2d d = camera.Distort({double(u), double(v)});
      mu[u] = float(d.x());
      mv[u] = float(d.y());
    }
  }
}

void BackprojectKeyframe(const cv::Mat& depth, const cv::Mat& color_bgr,
                         const UndistortionLookup& lookup, double min_depth, double max_depth,
                         const Rigid3& target_from_cam, std::vector<ColoredPoint>* points) {
  const Eigen::Matrix3f rotation = target_from_cam.RotationMatrix().cast<float>();
  const Eigen::Vector3f translation = target_from_cam.translation().cast<float>();
  const int stride = lookup.stride();
  const int rows = std::min(lookup.rows(), (depth.rows + stride - 1) / stride);
  const int cols = std::min(lookup.cols(), (depth.cols + stride - 1) / stride);
  for (int r = 0; r < rows; ++r) {
    const float* depth_row = depth.ptr<float>(r * stride);
    const cv::Vec3b* color_row = color_bgr.ptr<cv::Vec3b>(r * stride);
    for (int c = 0; c < cols; ++c) {
      const float z = depth_row[c * stride];
      // NaN compares false, so it is dropped here too.
      if (!(z >= min_depth && z <= max_depth)) continue;
      const Eigen::Vector2f& ray = lookup.Ray(r, c);
      const Eigen::Vector3f p_cam(ray.x() * z, ray.y() * z, z);
      const cv::Vec3b& bgr = color_row[c * stride];
      points->push_back({rotation * p_cam + translation, {bgr[2], bgr[1], bgr[0]}});
    }
  }
}

std::string KeyframeColorPath(const std::string& sequence_dir, const KeyframeData& keyframe) {
  return (fs::path(sequence_dir) / keyframe.rgb_path).string();
}

std::string KeyframeDepthPath(const std::string& sequence_dir, const KeyframeData& keyframe) {
  return (fs::path(sequence_dir) / keyframe.depth_path).string();
}

void LoadKeyframeImages(const MapData& map, const std::string& sequence_dir,
                        const KeyframeData& keyframe, cv::Mat* color_bgr, cv::Mat* depth) {
  const std::string color_path = KeyframeColorPath(sequence_dir, keyframe);
  const std::string depth_path = KeyframeDepthPath(sequence_dir, keyframe);
  *color_bgr = ReadColorImage(color_path);
  *depth = ReadDepthImage(depth_path, map.depth_map_factor);
  const auto check = [&](const cv::Mat& image, const std::string& path) {
    if (image.cols != map.camera.width || image.rows != map.camera.height) {
      throw InputError(path + ": image is " + std::to_string(image.cols) + "x" +
                       std::to_string(image.rows) + " but the map's camera is " +
                       std::to_string(map.camera.width) + "x" + std::to_string(map.camera.height) +
                       " (keyframe " + std::to_string(keyframe.id) + ")");
    }
  };
  check(*color_bgr, color_path);
  check(*depth, depth_path);
}

}  // namespace voom
