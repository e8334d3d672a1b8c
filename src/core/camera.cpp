#include "voom/core/camera.h"

#include <algorithm>
#include <cmath>

#include "voom/core/error.h"

namespace voom {

Eigen::Matrix3d PinholeCamera::K() const {
  Eigen::Matrix3d k;
  k << fx, 0, cx, 0, fy, cy, 0, 0, 1;
  return k;
}

Eigen::Vector2d PinholeCamera::ProjectUndistorted(const Eigen::Vector3d& p) const {
  return {fx * p.x() / p.z() + cx, fy * p.y() / p.z() + cy};
}

namespace {
Eigen::Vector2d DistortNormalised(const PinholeCamera& c, double x, double y) {
  const double r2 = x * x + y * y;
  const double radial = 1.0 + r2 * (c.k1 + r2 * (c.k2 + r2 * c.k3));
  const double xd = x * radial + 2.0 * c.p1 * x * y + c.p2 * (r2 + 2.0 * x * x);
  const double yd = y * radial + c.p1 * (r2 + 2.0 * y * y) + 2.0 * c.p2 * x * y;
  return {xd, yd};
}
}  // namespace

Eigen::Vector2d PinholeCamera::Project(const Eigen::Vector3d& p) const {
  const Eigen::Vector2d d = DistortNormalised(*this, p.x() / p.z(), p.y() / p.z());
  return {fx * d.x() + cx, fy * d.y() + cy};
}

Eigen::Vector2d PinholeCamera::Distort(const Eigen::Vector2d& px) const {
  const Eigen::Vector2d d = DistortNormalised(*this, (px.x() - cx) / fx, (px.y() - cy) / fy);
  return {fx * d.x() + cx, fy * d.y() + cy};
}

Eigen::Vector2d PinholeCamera::Undistort(const Eigen::Vector2d& px) const {
  if (!HasDistortion()) return px;
  const double xd = (px.x() - cx) / fx;
  const double yd = (px.y() - cy) / fy;
  // Fixed-point iteration x = (x_d - tangential(x)) / radial(x), as OpenCV does;
  // iterated until the step is negligible instead of OpenCV's default 5 rounds.
  double x = xd, y = yd;
  for (int i = 0; i < 100; ++i) {
    const double r2 = x * x + y * y;
    const double radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3));
    const double dx = 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x);
    const double dy = p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y;
    const double nx = (xd - dx) / radial;
    const double ny = (yd - dy) / radial;
    const double step = std::abs(nx - x) + std::abs(ny - y);
    x = nx;
    y = ny;
    if (step < 1e-14) break;
  }
  return {fx * x + cx, fy * y + cy};
}

Eigen::Vector3d PinholeCamera::Unproject(const Eigen::Vector2d& px, double depth) const {
  return {(px.x() - cx) / fx * depth, (px.y() - cy) / fy * depth, depth};
}

Eigen::Vector3d PinholeCamera::UnprojectDistorted(const Eigen::Vector2d& px, double depth) const {
  return Unproject(Undistort(px), depth);
}

Eigen::Vector4d PinholeCamera::UndistortedBounds() const {
  if (!HasDistortion()) return {0.0, double(width), 0.0, double(height)};
  double min_u = 1e30, max_u = -1e30, min_v = 1e30, max_v = -1e30;
  auto add = [&](double u, double v) {
    const Eigen::Vector2d p = Undistort({u, v});
    min_u = std::min(min_u, p.x());
    max_u = std::max(max_u, p.x());
    min_v = std::min(min_v, p.y());
    max_v = std::max(max_v, p.y());
  };
  // The whole border, one sample per pixel: under the TUM distortions the undistorted
  // edges bow, so ORB-SLAM2's four corners miss the extremes by up to half a pixel and
  // keypoints near the edges would fall outside the bounds. Computed once per camera.
  const double w = width, h = height;
  for (int u = 0; u <= width; ++u) {
    add(u, 0.0);
    add(u, h);
  }
  for (int v = 1; v < height; ++v) {
    add(0.0, v);
    add(w, v);
  }
  return {min_u, max_u, min_v, max_v};
}

PinholeCamera PinholeCamera::Undistorted() const {
  PinholeCamera c = *this;
  c.k1 = c.k2 = c.p1 = c.p2 = c.k3 = 0;
  return c;
}

void PinholeCamera::Check(const std::string& source) const {
  auto bad = [&](const std::string& key, const std::string& why) {
    throw ConfigError(source + ": " + key + " " + why);
  };
  if (!(std::isfinite(fx) && fx > 0)) bad("Camera.fx", "must be a positive number");
  if (!(std::isfinite(fy) && fy > 0)) bad("Camera.fy", "must be a positive number");
  if (!std::isfinite(cx)) bad("Camera.cx", "must be finite");
  if (!std::isfinite(cy)) bad("Camera.cy", "must be finite");
  for (double d : {k1, k2, p1, p2, k3}) {
    if (!std::isfinite(d)) bad("Camera.k1/k2/p1/p2/k3", "must be finite");
  }
  // 16384 px: larger than any RGB-D sensor, small enough that per-pixel loops and
  // allocations over the image stay bounded.
  if (width <= 0 || width > kMaxImageSide) bad("Camera.width", "must be an integer in [1, 16384]");
  if (height <= 0 || height > kMaxImageSide) bad("Camera.height", "must be an integer in [1, 16384]");
}

}  // namespace voom
