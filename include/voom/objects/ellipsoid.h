#pragma once
// Objects as constrained dual quadrics (ellipsoids).
//
// An ellipsoid has a centre c, an orientation R = world_from_object rotation and semi-axes
// (a, b, c) along the object's x, y, z. With T = [R c; 0 1]:
//   dual quadric   Q* = T diag(a^2, b^2, c^2, -1) T^T
//                  normalised by Q*_33 = -1: Q* = [R A R^T - c c^T, -c; -c^T, -1], A = diag(axes^2)
//   projection     C* = P Q* P^T, P = K [R_cw | t_cw] (cam_from_world, undistorted pinhole),
//                  which is the dual conic of the image ellipse (the silhouette outline).
#include <optional>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <opencv2/core/mat.hpp>

#include "voom/core/camera.h"
#include "voom/core/rigid3.h"
#include "voom/objects/ellipse.h"
#include "voom/objects/wasserstein.h"

namespace voom {

struct Ellipsoid {
  Eigen::Vector3d center = Eigen::Vector3d::Zero();                // world, metres
  Eigen::Quaterniond rotation = Eigen::Quaterniond::Identity();    // world_from_object
  Eigen::Vector3d axes = Eigen::Vector3d::Ones();                  // semi-axes, metres

  Rigid3 WorldFromObject() const { return Rigid3(rotation, center); }
  Eigen::Matrix4d DualQuadric() const;
  // Any scale; empty when the matrix is not a real ellipsoid (Q*_33 ~ 0 or the 3x3 part
  // c c^T - Q*[0:3, 0:3] / Q*_33 not positive definite).
  static std::optional<Ellipsoid> FromDualQuadric(const Eigen::Matrix4d& dual_quadric);

  bool IsFinite() const;
  double Volume() const;
  // sqrt(sum_i (x_i / axis_i)^2) of the point in the object frame: 1 on the surface.
  double NormalisedRadius(const Eigen::Vector3d& point_world) const;
  bool Contains(const Eigen::Vector3d& point_world, double inflation = 1.0) const {
    return NormalisedRadius(point_world) <= inflation;
  }
  // Deterministic near-uniform directions (Fibonacci sphere) mapped onto the surface.
  std::vector<Eigen::Vector3d> SampleSurface(int count) const;
  // Closed triangle mesh: a UV sphere (`stacks` >= 2 rings, `slices` >= 3 segments, one
  // vertex per pole) scaled, rotated, translated. Triangles wind counter-clockwise seen
  // from outside (outward normals by the right-hand rule).
  void Mesh(int stacks, int slices, std::vector<Eigen::Vector3d>* vertices,
            std::vector<Eigen::Vector3i>* triangles) const;
};

// 3x4 projection P = K [R | t] of cam_from_world with the intrinsics of `camera`
// (distortion is ignored: objects live in undistorted pixels).
Matrix34d ProjectionMatrix(const Rigid3& cam_from_world, const PinholeCamera& camera);

// C* = P Q* P^T, templated for Ceres. `quaternion` is (w, x, y, z) world_from_object,
// need not be unit (normalised here); `axes` are semi-axes (positive).
template <typename T>
Matrix3T<T> ProjectDualQuadric(const Matrix34d& projection, const T* center, const T* quaternion, const T* axes) {
  using std::sqrt;
  const T qn = sqrt(quaternion[0] * quaternion[0] + quaternion[1] * quaternion[1] +
                    quaternion[2] * quaternion[2] + quaternion[3] * quaternion[3]);
  const Eigen::Quaternion<T> q(quaternion[0] / qn, quaternion[1] / qn, quaternion[2] / qn, quaternion[3] / qn);
  const Eigen::Matrix<T, 3, 3> r = q.toRotationMatrix();
  // M = P T, T = [R c; 0 1]; C* = M diag(a^2, b^2, c^2, -1) M^T.
  Eigen::Matrix<T, 3, 4> m;
  const Eigen::Matrix<T, 3, 4> p = projection.cast<T>();
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) {
      m(i, j) = p(i, 0) * r(0, j) + p(i, 1) * r(1, j) + p(i, 2) * r(2, j);
    }
    m(i, 3) = p(i, 0) * center[0] + p(i, 1) * center[1] + p(i, 2) * center[2] + p(i, 3);
  }
  Matrix3T<T> dual = Matrix3T<T>::Zero();
  for (int k = 0; k < 3; ++k) dual += (axes[k] * axes[k]) * (m.col(k) * m.col(k).transpose());
  dual -= m.col(3) * m.col(3).transpose();
  return dual;
}

enum class EllipsoidVisibility {
  kVisible,
  kBehind,       // centre behind the camera
  kTooClose,     // centre closer than the minimum depth, or the camera inside/near it
  kNotEllipse,   // projection is not a real ellipse (the ellipsoid straddles the camera plane)
  kOutsideImage  // the projected ellipse does not overlap the image
};
const char* VisibilityName(EllipsoidVisibility v);

struct ProjectionResult {
  EllipsoidVisibility visibility = EllipsoidVisibility::kNotEllipse;
  Ellipse ellipse;  // valid unless kBehind / kTooClose / kNotEllipse
  bool visible() const { return visibility == EllipsoidVisibility::kVisible; }
};

// Projects into the undistorted image of `camera` (its width/height bound the image).
// `min_depth`: centre depth below which the object is kTooClose.
ProjectionResult ProjectEllipsoid(const Ellipsoid& ellipsoid, const Rigid3& cam_from_world,
                                  const PinholeCamera& camera, double min_depth = 0.1);

// Single-view initialisation from an RGB-D keyframe.
struct SingleViewInitOptions {
  double box_shrink = 0.1;          // fraction of the box width/height removed on each side
  int max_samples = 2500;           // pixels sampled inside the shrunk box (regular stride)
  double min_depth = 0.1, max_depth = 10.0;  // valid depth range, metres
  double mad_factor = 2.5;          // keep |z - median| <= mad_factor * 1.4826 MAD ...
  double min_depth_band = 0.03;     // ... but never a band narrower than this (metres)
  int min_points = 20;              // fewer valid depth points: no initialisation
  double percentile = 0.02;         // lateral extent from the [p, 1 - p] percentiles ...
  // ... divided by this: for pixel-uniform samples of an ellipsoid's visible half the
  // lateral coordinate follows the semicircle law, whose 2% quantile lies at 0.9 axis.
  double percentile_axis_fraction = 0.9;
  double min_axis = 0.01;           // metres
  // A flat visible surface (a monitor's screen, a keyboard or book lying on a table): its
  // samples' smallest principal spread below flat_ratio of the middle one and below
  // flat_max_rms metres. The object is then a slab: horizontal (surface normal within
  // flat_normal_degrees of up) or upright (normal within that of horizontal), with its
  // in-plane semi-axes from the samples' percentile range divided by flat_coverage and a
  // thin semi-axis along the normal of flat_thickness_fraction times the smaller in-plane
  // one. The samples of the 80% shrunk box span 0.77 of a frontal face ([p, 1 - p] of
  // 80%) and more of a face seen obliquely from above: 0.85 is between the two.
  double flat_ratio = 0.08;
  // The plane is refitted to the samples within flat_inlier_distance (m) of a first fit,
  // which must be at least flat_min_inliers of them (a box seen from above shows a strip
  // of its side too).
  double flat_inlier_distance = 0.008;
  double flat_min_inliers = 0.7;
  double flat_max_rms = 0.02;
  double flat_normal_degrees = 30.0;
  double flat_coverage = 0.85;
  double flat_thickness_fraction = 0.15;
  // Otherwise (a curved surface) the depth semi-axis is this times the samples' depth
  // spread (their [p, 1 - p] range along their smallest principal direction, so a tilt
  // about the vertical does not count), at most the smaller lateral semi-axis. On
  // ray-cast ellipsoids the samples of the shrunk box span 0.63-0.70 of the semi-axis
  // along the view (its corners reach the silhouette's rim, its edge midpoints do not).
  double curved_depth_factor = 1.5;
};

struct SingleViewInitResult {
  Ellipsoid ellipsoid;
  int depth_points = 0;  // points kept after the robust depth test
  double depth_spread = 0;  // their [p, 1 - p] range along their smallest principal direction (m)
};

// `depth` is CV_32F metres laid out as the (distorted) colour image (<= 0 / non-finite =
// no depth). `box` is the detection box in the distorted image; `camera` has the original
// distortion. The object's z axis is `world_up` when given (unit, world frame), else the
// camera's -y axis; its y axis is the horizontal component of the viewing ray, so the
// visible surface faces -y. The depth semi-axis (along y) is not observable from one view:
// it is estimated from the visible surface's depth spread (curved_depth_factor), at most
// the smaller lateral semi-axis, and the centre lies that far behind the front surface
// (2% depth percentile). The lateral semi-axes are the extents of the box's
// inscribed ellipse back-projected at the centre depth (the box is the silhouette; the
// depth samples come from the shrunk box). A flat visible surface gives a slab instead
// (see SingleViewInitOptions::flat_ratio). Empty when too few depth points survive.
std::optional<SingleViewInitResult> InitializeEllipsoidFromDepth(
    const cv::Mat& depth, const Box& box, const PinholeCamera& camera, const Rigid3& world_from_cam,
    const std::optional<Eigen::Vector3d>& world_up = std::nullopt, const SingleViewInitOptions& options = {});

// The same from camera-frame points of the object's visible surface.
std::optional<SingleViewInitResult> InitializeEllipsoidFromPoints(
    const std::vector<Eigen::Vector3d>& points_cam, const Rigid3& world_from_cam,
    const std::optional<Eigen::Vector3d>& world_up = std::nullopt, const SingleViewInitOptions& options = {});

// Robust depth selection: samples pixels in the shrunk box on a regular stride, keeps
// the median +- max(mad_factor * 1.4826 MAD, min_depth_band) band (rejects background
// and foreground clutter), back-projects with the distortion model (camera frame).
std::vector<Eigen::Vector3d> SampleObjectDepthPoints(const cv::Mat& depth, const Box& box,
                                                     const PinholeCamera& camera,
                                                     const SingleViewInitOptions& options = {});

// 3D IoU estimated on a fixed lattice (lattice^3 cells over each ellipsoid's box):
// deterministic, a few percent accuracy with the default lattice.
double EllipsoidIoU(const Ellipsoid& e1, const Ellipsoid& e2, int lattice = 12);
// Fraction of `inner`'s volume that lies inside `outer` (same lattice estimate).
double EllipsoidInsideFraction(const Ellipsoid& inner, const Ellipsoid& outer, int lattice = 12);

}  // namespace voom
