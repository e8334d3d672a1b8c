#pragma once
// Keyframe depth -> camera-frame points, shared by the dense cloud, OctoMap and TSDF
// exports. Plain OpenCV + Eigen (no PCL here).
#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core/mat.hpp>

#include "voom/core/camera.h"
#include "voom/map/map_data.h"

namespace voom {

// Per-pixel undistortion, computed once per camera: the camera's Undistort() iterates
// to convergence, far too slow to run for 300k pixels x 150 keyframes.
class UndistortionLookup {
 public:
  // Rays for the pixels (u, v) with u, v multiples of `stride`.
  UndistortionLookup(const PinholeCamera& camera, int stride);

  int stride() const { return stride_; }
  int cols() const { return cols_; }  // sampled columns
  int rows() const { return rows_; }
  // Normalised undistorted coordinates (x/z, y/z) of the distorted pixel
  // (col * stride, row * stride): the camera point is z * (x, y, 1).
  const Eigen::Vector2f& Ray(int row, int col) const { return rays_[row * cols_ + col]; }

 private:
  int stride_, cols_, rows_;
  std::vector<Eigen::Vector2f> rays_;
};

// Maps for cv::remap from the ideal (undistorted, same K) image to the sensor image:
// map_u/map_v(v, u) = distorted pixel of the ideal pixel (u, v). CV_32F, camera size.
void UndistortRemapMaps(const PinholeCamera& camera, cv::Mat* map_u, cv::Mat* map_v);

struct ColoredPoint {
  Eigen::Vector3f position;     // frame given by the caller (camera or world)
  std::array<uint8_t, 3> rgb;
};

// Back-projects one keyframe: depth (CV_32F metres) and colour (CV_8UC3 BGR, as OpenCV
// reads it; written out as RGB) sampled every stride pixels; readings outside
// [min_depth, max_depth] are dropped. Points are transformed by `target_from_cam`.
void BackprojectKeyframe(const cv::Mat& depth, const cv::Mat& color_bgr,
                         const UndistortionLookup& lookup, double min_depth, double max_depth,
                         const Rigid3& target_from_cam, std::vector<ColoredPoint>* points);

// Absolute paths of a keyframe's images.
std::string KeyframeColorPath(const std::string& sequence_dir, const KeyframeData& keyframe);
std::string KeyframeDepthPath(const std::string& sequence_dir, const KeyframeData& keyframe);

// Loads a keyframe's colour (BGR) and depth (metres), checking the sizes against the
// camera. Throws InputError naming the file.
void LoadKeyframeImages(const MapData& map, const std::string& sequence_dir,
                        const KeyframeData& keyframe, cv::Mat* color_bgr, cv::Mat* depth);

}  // namespace voom
