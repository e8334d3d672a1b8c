#pragma once
// Pinhole camera with OpenCV's radial-tangential distortion (k1, k2, p1, p2, k3).
// Pixel conventions follow OpenCV: (u, v) with the origin at the centre of the
// top-left pixel.  Normalised coordinates x = X/Z, y = Y/Z are distorted as
//   r2 = x^2 + y^2, radial = 1 + k1 r2 + k2 r2^2 + k3 r2^3
//   x_d = x radial + 2 p1 x y + p2 (r2 + 2 x^2)
//   y_d = y radial + p1 (r2 + 2 y^2) + 2 p2 x y
//   u = fx x_d + cx,  v = fy y_d + cy.
#include <string>

#include <Eigen/Core>

namespace voom {

// Largest image side accepted for a camera (pixels).
constexpr int kMaxImageSide = 16384;

struct PinholeCamera {
  double fx = 0, fy = 0, cx = 0, cy = 0;
  double k1 = 0, k2 = 0, p1 = 0, p2 = 0, k3 = 0;
  int width = 0, height = 0;

  Eigen::Matrix3d K() const;
  bool HasDistortion() const { return k1 != 0 || k2 != 0 || p1 != 0 || p2 != 0 || k3 != 0; }

  // Camera-frame point -> distorted pixel (what the sensor sees).
  Eigen::Vector2d Project(const Eigen::Vector3d& point_cam) const;
  // Camera-frame point -> ideal (undistorted) pixel.
  Eigen::Vector2d ProjectUndistorted(const Eigen::Vector3d& point_cam) const;
  // Ideal pixel -> distorted pixel.
  Eigen::Vector2d Distort(const Eigen::Vector2d& undistorted_pixel) const;
  // Distorted pixel -> ideal pixel, by fixed-point iteration (as cv::undistortPoints,
  // but iterated to convergence).
  Eigen::Vector2d Undistort(const Eigen::Vector2d& distorted_pixel) const;
  // Ideal pixel + depth (Z, metres) -> camera-frame point.
  Eigen::Vector3d Unproject(const Eigen::Vector2d& undistorted_pixel, double depth) const;
  // Distorted pixel + depth -> camera-frame point.
  Eigen::Vector3d UnprojectDistorted(const Eigen::Vector2d& distorted_pixel, double depth) const;
  // Ideal-pixel bounds of the undistorted image (min_u, max_u, min_v, max_v), from its
  // undistorted border.
  Eigen::Vector4d UndistortedBounds() const;

  bool InImage(const Eigen::Vector2d& pixel, double margin = 0.0) const {
    return pixel.x() >= margin && pixel.y() >= margin && pixel.x() <= width - 1 - margin &&
           pixel.y() <= height - 1 - margin;
  }
  // Camera with the same intrinsics and no distortion.
  PinholeCamera Undistorted() const;
  // Throws ConfigError naming `source` when a parameter is not usable.
  void Check(const std::string& source = "camera") const;
};

// Rolling shutter: the exposure time of image row `row` (pixel coordinate, 0 = top) relative to
// the middle row's, for a sensor that reads its `height` rows top to bottom in `readout`
// seconds. The tracker's shear (tracking/rolling_shutter.h) and the synthetic renderer's row
// poses (synth/camera_path.h) both use it, so row height / 2 is the frame's own time.
inline double RowExposureOffset(double row, double height, double readout) { return (row / height - 0.5) * readout; }

}  // namespace voom
