#include "voom/objects/ellipsoid.h"

#include <algorithm>
#include <cmath>

#include <Eigen/Dense>
#include <Eigen/Eigenvalues>
#include <opencv2/core.hpp>

namespace voom {

namespace {
constexpr double kPi = 3.14159265358979323846;

double Quantile(std::vector<double> values, double fraction) {
  if (values.empty()) return 0.0;
  fraction = std::clamp(fraction, 0.0, 1.0);
  const double pos = fraction * double(values.size() - 1);
  const size_t lo = size_t(std::floor(pos));
  const size_t hi = std::min(values.size() - 1, lo + 1);
  std::nth_element(values.begin(), values.begin() + lo, values.end());
  const double vlo = values[lo];
  if (hi == lo) return vlo;
  const double vhi = *std::min_element(values.begin() + lo + 1, values.end());
  return vlo + (pos - double(lo)) * (vhi - vlo);
}
}  // namespace

Eigen::Matrix4d Ellipsoid::DualQuadric() const {
  Eigen::Matrix4d t = Eigen::Matrix4d::Identity();
  t.topLeftCorner<3, 3>() = rotation.normalized().toRotationMatrix();
  t.block<3, 1>(0, 3) = center;
  const Eigen::Vector4d d(axes.x() * axes.x(), axes.y() * axes.y(), axes.z() * axes.z(), -1.0);
  return t * d.asDiagonal() * t.transpose();
}

std::optional<Ellipsoid> Ellipsoid::FromDualQuadric(const Eigen::Matrix4d& q) {
  // Q* / (-Q*_33) = [M - c c^T, -c; -c^T, -1]  =>  c = Q*[0:3, 3] / Q*_33,
  // M = R A R^T = c c^T - Q*[0:3, 0:3] / Q*_33.
  if (!q.allFinite()) return std::nullopt;
  const double s = q(3, 3);
  if (!(std::abs(s) > 1e-15 * q.norm())) return std::nullopt;
  const Eigen::Vector3d c = 0.5 * (q.block<3, 1>(0, 3) + q.block<1, 3>(3, 0).transpose()) / s;
  Eigen::Matrix3d m = c * c.transpose() - q.topLeftCorner<3, 3>() / s;
  m = 0.5 * (m + m.transpose());
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> solver(m);
  const Eigen::Vector3d values = solver.eigenvalues();
  if (!(values(0) > 1e-12 * values(2)) || !(values(2) > 0)) return std::nullopt;
  Eigen::Matrix3d r = solver.eigenvectors();
  if (r.determinant() < 0) r.col(2) = -r.col(2);
  Ellipsoid e;
  e.center = c;
  e.rotation = Eigen::Quaterniond(r).normalized();
  e.axes = values.cwiseSqrt();
  return e;
}

bool Ellipsoid::IsFinite() const {
  return center.allFinite() && axes.allFinite() && rotation.coeffs().allFinite();
}

double Ellipsoid::Volume() const { return 4.0 / 3.0 * kPi * axes.x() * axes.y() * axes.z(); }

double Ellipsoid::NormalisedRadius(const Eigen::Vector3d& p) const {
  const Eigen::Vector3d local = rotation.normalized().conjugate() * (p - center);
  return local.cwiseQuotient(axes).norm();
}

std::vector<Eigen::Vector3d> Ellipsoid::SampleSurface(int count) const {
  std::vector<Eigen::Vector3d> points;
  points.reserve(std::max(0, count));
  const double golden = kPi * (3.0 - std::sqrt(5.0));
  const Eigen::Matrix3d r = rotation.normalized().toRotationMatrix();
  for (int i = 0; i < count; ++i) {
    const double z = count > 1 ? 1.0 - 2.0 * (i + 0.5) / count : 0.0;
    const double rho = std::sqrt(std::max(0.0, 1.0 - z * z));
    const double phi = golden * i;
    const Eigen::Vector3d unit(rho * std::cos(phi), rho * std::sin(phi), z);
    points.push_back(center + r * unit.cwiseProduct(axes));
  }
  return points;
}

void Ellipsoid::Mesh(int stacks, int slices, std::vector<Eigen::Vector3d>* vertices,
                     std::vector<Eigen::Vector3i>* triangles) const {
  stacks = std::max(2, stacks);
  slices = std::max(3, slices);
  vertices->clear();
  triangles->clear();
  const Eigen::Matrix3d r = rotation.normalized().toRotationMatrix();
  auto place = [&](const Eigen::Vector3d& unit) { vertices->push_back(center + r * unit.cwiseProduct(axes)); };
  place({0, 0, 1});  // north pole: index 0
  for (int i = 1; i < stacks; ++i) {
    const double polar = kPi * i / stacks;
    for (int j = 0; j < slices; ++j) {
      const double azimuth = 2.0 * kPi * j / slices;
      place({std::sin(polar) * std::cos(azimuth), std::sin(polar) * std::sin(azimuth), std::cos(polar)});
    }
  }
  place({0, 0, -1});  // south pole: last index
  const int south = int(vertices->size()) - 1;
  auto ring = [&](int i, int j) { return 1 + (i - 1) * slices + (j % slices); };
  // Counter-clockwise seen from outside: azimuth increases counter-clockwise about +z.
  for (int j = 0; j < slices; ++j) triangles->emplace_back(0, ring(1, j), ring(1, j + 1));
  for (int i = 1; i < stacks - 1; ++i) {
    for (int j = 0; j < slices; ++j) {
      const int a = ring(i, j), b = ring(i, j + 1), c = ring(i + 1, j), d = ring(i + 1, j + 1);
      triangles->emplace_back(a, c, d);
      triangles->emplace_back(a, d, b);
    }
  }
  for (int j = 0; j < slices; ++j) triangles->emplace_back(south, ring(stacks - 1, j + 1), ring(stacks - 1, j));
}

Matrix34d ProjectionMatrix(const Rigid3& cam_from_world, const PinholeCamera& camera) {
  return camera.K() * cam_from_world.Matrix34();
}

const char* VisibilityName(EllipsoidVisibility v) {
  switch (v) {
    case EllipsoidVisibility::kVisible: return "visible";
    case EllipsoidVisibility::kBehind: return "behind camera";
    case EllipsoidVisibility::kTooClose: return "too close";
    case EllipsoidVisibility::kNotEllipse: return "projection not an ellipse";
    case EllipsoidVisibility::kOutsideImage: return "outside image";
  }
  return "unknown";
}

ProjectionResult ProjectEllipsoid(const Ellipsoid& ellipsoid, const Rigid3& cam_from_world,
                                  const PinholeCamera& camera, double min_depth) {
  ProjectionResult result;
  if (!ellipsoid.IsFinite()) return result;
  const Eigen::Vector3d center_cam = cam_from_world * ellipsoid.center;
  if (center_cam.z() <= 0) {
    result.visibility = EllipsoidVisibility::kBehind;
    return result;
  }
  const Eigen::Vector3d camera_center_world = cam_from_world.Inverse().translation();
  if (center_cam.z() < min_depth || ellipsoid.Contains(camera_center_world)) {
    result.visibility = EllipsoidVisibility::kTooClose;
    return result;
  }
  const Matrix34d p = ProjectionMatrix(cam_from_world, camera);
  const Eigen::Quaterniond q = ellipsoid.rotation.normalized();
  const double quat[4] = {q.w(), q.x(), q.y(), q.z()};
  const Eigen::Matrix3d dual = ProjectDualQuadric<double>(p, ellipsoid.center.data(), quat, ellipsoid.axes.data());
  // C*_22 = p3^T Q* p3 < 0 iff the camera plane z = 0 misses the ellipsoid, i.e. the whole
  // ellipsoid is in front (its centre is): only then is the outline a bounded ellipse.
  if (!(dual(2, 2) < 0)) return result;
  auto ellipse = Ellipse::FromDualConic(dual);
  if (!ellipse) return result;
  result.ellipse = *ellipse;
  const Box image{0.0, 0.0, double(camera.width), double(camera.height)};
  result.visibility = Box::Intersection(ellipse->BoundingBox(), image).Area() > 0
                          ? EllipsoidVisibility::kVisible
                          : EllipsoidVisibility::kOutsideImage;
  return result;
}

std::vector<Eigen::Vector3d> SampleObjectDepthPoints(const cv::Mat& depth, const Box& box,
                                                     const PinholeCamera& camera,
                                                     const SingleViewInitOptions& options) {
  std::vector<Eigen::Vector3d> points;
  if (depth.empty() || depth.type() != CV_32F || !box.IsFinite()) return points;
  const double sx = options.box_shrink * box.Width(), sy = options.box_shrink * box.Height();
  const int u0 = std::max(0, int(std::ceil(box.x1 + sx))), u1 = std::min(depth.cols - 1, int(std::floor(box.x2 - sx)));
  const int v0 = std::max(0, int(std::ceil(box.y1 + sy))), v1 = std::min(depth.rows - 1, int(std::floor(box.y2 - sy)));
  if (u1 < u0 || v1 < v0) return points;
  const double area = double(u1 - u0 + 1) * double(v1 - v0 + 1);
  const int stride = std::max(1, int(std::ceil(std::sqrt(area / std::max(1, options.max_samples)))));
  struct Sample { int u, v; double z; };
  std::vector<Sample> samples;
  for (int v = v0; v <= v1; v += stride) {
    const float* row = depth.ptr<float>(v);
    for (int u = u0; u <= u1; u += stride) {
      const double z = row[u];
      if (std::isfinite(z) && z >= options.min_depth && z <= options.max_depth) samples.push_back({u, v, z});
    }
  }
  if (samples.empty()) return points;
  std::vector<double> zs;
  zs.reserve(samples.size());
  for (const auto& s : samples) zs.push_back(s.z);
  const double median = Quantile(zs, 0.5);
  for (auto& z : zs) z = std::abs(z - median);
  const double mad = Quantile(zs, 0.5);
  const double band = std::max(options.mad_factor * 1.4826 * mad, options.min_depth_band);
  points.reserve(samples.size());
  for (const auto& s : samples) {
    if (std::abs(s.z - median) <= band) points.push_back(camera.UnprojectDistorted({double(s.u), double(s.v)}, s.z));
  }
  return points;
}

namespace {

// The slab of a flat visible surface (see SingleViewInitOptions::flat_ratio), or nothing
// when the surface is curved or tilted between horizontal and upright.
// Principal axes of the points: eigen-decomposition of their covariance (ascending
// eigenvalues, variances in m^2); their mean in *mean.
Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> PrincipalAxes(const std::vector<Eigen::Vector3d>& points,
                                                            Eigen::Vector3d* mean) {
  *mean = Eigen::Vector3d::Zero();
  for (const auto& p : points) *mean += p;
  *mean /= double(points.size());
  Eigen::Matrix3d covariance = Eigen::Matrix3d::Zero();
  for (const auto& p : points) covariance += (p - *mean) * (p - *mean).transpose();
  covariance /= double(points.size());
  return Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(covariance);
}

std::optional<Ellipsoid> FlatSurfaceEllipsoid(const std::vector<Eigen::Vector3d>& all_points_cam,
                                              const Rigid3& world_from_cam, const Eigen::Vector3d& up_cam,
                                              const SingleViewInitOptions& options) {
  // The dominant plane: a first fit, then the points near it (a box seen from above also
  // shows a strip of its front side), refitted.
  Eigen::Vector3d mean;
  const auto first = PrincipalAxes(all_points_cam, &mean);
  if (first.info() != Eigen::Success) return std::nullopt;
  std::vector<Eigen::Vector3d> points_cam;
  for (const auto& p : all_points_cam) {
    if (std::abs(first.eigenvectors().col(0).dot(p - mean)) <= options.flat_inlier_distance) points_cam.push_back(p);
  }
  if (points_cam.size() < std::max<size_t>(5, size_t(options.flat_min_inliers * all_points_cam.size()))) {
    return std::nullopt;
  }
  const auto eigen = PrincipalAxes(points_cam, &mean);
  if (eigen.info() != Eigen::Success) return std::nullopt;
  const Eigen::Vector3d spread = eigen.eigenvalues().cwiseMax(0.0).cwiseSqrt();  // ascending
  if (!(spread(0) < options.flat_ratio * spread(1)) || !(spread(0) < options.flat_max_rms)) return std::nullopt;
  const Eigen::Vector3d normal = eigen.eigenvectors().col(0);
  const double cos_limit = std::cos(options.flat_normal_degrees * kPi / 180.0);
  const double along_up = std::abs(normal.dot(up_cam));
  const Eigen::Vector3d z = up_cam;
  Eigen::Vector3d x, y;
  int thin = -1;  // index of the thin semi-axis
  if (along_up >= cos_limit) {
    // Lying flat: x along the surface's horizontal principal direction.
    x = eigen.eigenvectors().col(2) - eigen.eigenvectors().col(2).dot(z) * z;
    if (x.norm() < 1e-6) return std::nullopt;
    x.normalize();
    y = z.cross(x);
    thin = 2;
  } else if (along_up <= std::sqrt(1.0 - cos_limit * cos_limit)) {
    // Upright, facing the camera: y along the horizontal normal, away from the camera.
    y = normal - normal.dot(z) * z;
    if (y.norm() < 1e-6) return std::nullopt;
    y.normalize();
    if (y.dot(mean) < 0) y = -y;
    x = y.cross(z);
    thin = 1;
  } else {
    return std::nullopt;
  }
  Eigen::Matrix3d r_co;
  r_co.col(0) = x;
  r_co.col(1) = y;
  r_co.col(2) = z;
  std::vector<double> coordinate[3];
  for (const auto& p : points_cam) {
    for (int k = 0; k < 3; ++k) coordinate[k].push_back(r_co.col(k).dot(p));
  }
  Eigen::Vector3d axes, mid;
  for (int k = 0; k < 3; ++k) {
    const double lo = Quantile(coordinate[k], options.percentile), hi = Quantile(coordinate[k], 1.0 - options.percentile);
    mid(k) = 0.5 * (lo + hi);
    axes(k) = std::max(options.min_axis, 0.5 * (hi - lo) / options.flat_coverage);
  }
  double smaller_in_plane = 1e300;
  for (int k = 0; k < 3; ++k) {
    if (k != thin) smaller_in_plane = std::min(smaller_in_plane, axes(k));
  }
  axes(thin) = std::max(options.min_axis, options.flat_thickness_fraction * smaller_in_plane);
  // The visible face is the slab's top (lying) or front (upright): the centre is behind it.
  mid(thin) += thin == 2 ? -axes(thin) : axes(thin);
  const Eigen::Vector3d center_cam = r_co * mid;
  Ellipsoid e;
  e.center = world_from_cam * center_cam;
  e.rotation = Eigen::Quaterniond(world_from_cam.RotationMatrix() * r_co).normalized();
  e.axes = axes;
  if (!e.IsFinite()) return std::nullopt;
  return e;
}

// Percentile range of the points along their smallest principal direction: the visible
// cap's depth, unaffected by a tilt of the object about the vertical.
double ThicknessSpread(const std::vector<Eigen::Vector3d>& points, double lo, double hi) {
  Eigen::Vector3d mean;
  const auto eigen = PrincipalAxes(points, &mean);
  if (eigen.info() != Eigen::Success) return 0.0;
  const Eigen::Vector3d normal = eigen.eigenvectors().col(0);
  std::vector<double> along;
  along.reserve(points.size());
  for (const auto& p : points) along.push_back(normal.dot(p));
  return Quantile(along, hi) - Quantile(along, lo);
}

// The semi-axis along the viewing direction of a curved surface (see curved_depth_factor).
double CurvedDepthSemiAxis(double depth_spread, double ax, double az, const SingleViewInitOptions& options) {
  const double upper = std::min(ax, az);
  return std::clamp(options.curved_depth_factor * depth_spread, std::min(options.min_axis, upper), upper);
}

}  // namespace

std::optional<SingleViewInitResult> InitializeEllipsoidFromPoints(const std::vector<Eigen::Vector3d>& points_cam,
                                                                  const Rigid3& world_from_cam,
                                                                  const std::optional<Eigen::Vector3d>& world_up,
                                                                  const SingleViewInitOptions& options) {
  if (int(points_cam.size()) < std::max(options.min_points, 5)) return std::nullopt;
  const Eigen::Matrix3d r_wc = world_from_cam.RotationMatrix();
  Eigen::Vector3d z = world_up ? (r_wc.transpose() * world_up->normalized()).eval() : Eigen::Vector3d(0, -1, 0);
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const auto& p : points_cam) mean += p;
  mean /= double(points_cam.size());
  if (!mean.allFinite() || mean.norm() <= 0) return std::nullopt;
  const Eigen::Vector3d ray = mean.normalized();
  // y: horizontal component of the viewing ray (looking straight along the up axis it
  // is undefined: fall back to the camera's forward/x axes).
  Eigen::Vector3d y = ray - ray.dot(z) * z;
  if (y.norm() < 1e-3) {
    y = Eigen::Vector3d::UnitX().cross(z);
  }
  y.normalize();
  const Eigen::Vector3d x = y.cross(z).normalized();
  Eigen::Matrix3d r_co;
  r_co.col(0) = x;
  r_co.col(1) = y;
  r_co.col(2) = z;

  std::vector<double> px, py, pz;
  px.reserve(points_cam.size());
  py.reserve(points_cam.size());
  pz.reserve(points_cam.size());
  for (const auto& p : points_cam) {
    px.push_back(x.dot(p));
    py.push_back(y.dot(p));
    pz.push_back(z.dot(p));
  }
  const double lo = options.percentile, hi = 1.0 - options.percentile;
  const double x_lo = Quantile(px, lo), x_hi = Quantile(px, hi);
  const double z_lo = Quantile(pz, lo), z_hi = Quantile(pz, hi);
  const double front = Quantile(py, lo);
  const double depth_spread = ThicknessSpread(points_cam, lo, hi);
  const double fraction = std::max(1e-3, options.percentile_axis_fraction);
  const double ax = std::max(options.min_axis, 0.5 * (x_hi - x_lo) / fraction);
  const double az = std::max(options.min_axis, 0.5 * (z_hi - z_lo) / fraction);
  const double ay = CurvedDepthSemiAxis(depth_spread, ax, az, options);
  const Eigen::Vector3d center_cam = 0.5 * (x_lo + x_hi) * x + (front + ay) * y + 0.5 * (z_lo + z_hi) * z;

  SingleViewInitResult result;
  result.depth_points = int(points_cam.size());
  result.depth_spread = depth_spread;
  result.ellipsoid.center = world_from_cam * center_cam;
  result.ellipsoid.rotation = Eigen::Quaterniond(r_wc * r_co).normalized();
  result.ellipsoid.axes = Eigen::Vector3d(ax, ay, az);
  if (!result.ellipsoid.IsFinite()) return std::nullopt;
  return result;
}

std::optional<SingleViewInitResult> InitializeEllipsoidFromDepth(const cv::Mat& depth, const Box& box,
                                                                 const PinholeCamera& camera,
                                                                 const Rigid3& world_from_cam,
                                                                 const std::optional<Eigen::Vector3d>& world_up,
                                                                 const SingleViewInitOptions& options) {
  const std::vector<Eigen::Vector3d> points = SampleObjectDepthPoints(depth, box, camera, options);
  auto result = InitializeEllipsoidFromPoints(points, world_from_cam, world_up, options);
  if (!result) return result;
  const Eigen::Vector3d up_cam = world_up ? (world_from_cam.RotationMatrix().transpose() * world_up->normalized()).eval()
                                          : Eigen::Vector3d(0, -1, 0);
  if (auto slab = FlatSurfaceEllipsoid(points, world_from_cam, up_cam, options)) {
    result->ellipsoid = *slab;
    return result;
  }
  // The depth samples come from the shrunk box, so their lateral spread underestimates
  // the object. The box is the silhouette: its inscribed ellipse, undistorted and
  // back-projected onto the plane through the centre parallel to the image, gives the
  // lateral semi-axes (its extents along the object's x and z). The centre depth depends
  // on the depth semi-axis (bounded by the lateral ones), so iterate a few times.
  Ellipsoid& e = result->ellipsoid;
  const Rigid3 cam_from_world = world_from_cam.Inverse();
  const Eigen::Matrix3d r_co = (cam_from_world.rotation() * e.rotation).toRotationMatrix();
  const Eigen::Vector3d x = r_co.col(0), y = r_co.col(1), z = r_co.col(2);
  Eigen::Vector3d center_cam = cam_from_world * e.center;
  const double front = center_cam.dot(y) - e.axes.y();
  const Ellipse outline = UndistortEllipse(Ellipse::InscribedInBox(box), camera);
  const std::vector<Eigen::Vector2d> outline_pixels = outline.SampleBoundary(64);
  for (int iteration = 0; iteration < 3; ++iteration) {
    if (!(center_cam.z() > options.min_depth)) break;
    double x_lo = 1e300, x_hi = -1e300, z_lo = 1e300, z_hi = -1e300;
    for (const auto& px : outline_pixels) {
      const Eigen::Vector3d p = camera.Unproject(px, center_cam.z());
      x_lo = std::min(x_lo, x.dot(p));
      x_hi = std::max(x_hi, x.dot(p));
      z_lo = std::min(z_lo, z.dot(p));
      z_hi = std::max(z_hi, z.dot(p));
    }
    const double ax = std::max(options.min_axis, 0.5 * (x_hi - x_lo));
    const double az = std::max(options.min_axis, 0.5 * (z_hi - z_lo));
    const double ay = CurvedDepthSemiAxis(result->depth_spread, ax, az, options);
    e.axes = Eigen::Vector3d(ax, ay, az);
    center_cam += (front + ay - center_cam.dot(y)) * y;
  }
  e.center = world_from_cam * center_cam;
  if (!e.IsFinite()) return std::nullopt;
  return result;
}

double EllipsoidInsideFraction(const Ellipsoid& inner, const Ellipsoid& outer, int lattice) {
  if (!inner.IsFinite() || !outer.IsFinite()) return 0.0;
  lattice = std::max(4, lattice);
  const Eigen::Matrix3d r = inner.rotation.normalized().toRotationMatrix();
  int inside = 0, total = 0;
  for (int i = 0; i < lattice; ++i) {
    for (int j = 0; j < lattice; ++j) {
      for (int k = 0; k < lattice; ++k) {
        const Eigen::Vector3d unit(2.0 * (i + 0.5) / lattice - 1.0, 2.0 * (j + 0.5) / lattice - 1.0,
                                   2.0 * (k + 0.5) / lattice - 1.0);
        if (unit.squaredNorm() > 1.0) continue;
        ++total;
        if (outer.Contains(inner.center + r * unit.cwiseProduct(inner.axes))) ++inside;
      }
    }
  }
  return total > 0 ? double(inside) / total : 0.0;
}

double EllipsoidIoU(const Ellipsoid& e1, const Ellipsoid& e2, int lattice) {
  if (!e1.IsFinite() || !e2.IsFinite()) return 0.0;
  // Intersection volume estimated as V_i * (fraction of a lattice inside e_i that lies
  // inside e_j), averaged over both directions for symmetry.
  const double v1 = e1.Volume(), v2 = e2.Volume();
  const double inter =
      0.5 * (v1 * EllipsoidInsideFraction(e1, e2, lattice) + v2 * EllipsoidInsideFraction(e2, e1, lattice));
  const double uni = v1 + v2 - inter;
  return uni > 0 ? std::clamp(inter / uni, 0.0, 1.0) : 0.0;
}

}  // namespace voom
