#pragma once
// Rigid transform: unit quaternion + translation. Name instances by the frames they
// map between, e.g. `world_from_cam` maps camera coordinates to world coordinates:
//   x_w = world_from_cam * x_c,   cam_from_world = world_from_cam.Inverse().
#include <Eigen/Core>
#include <Eigen/Geometry>

namespace voom {

using Vector6d = Eigen::Matrix<double, 6, 1>;
using Matrix34d = Eigen::Matrix<double, 3, 4>;

class Rigid3 {
 public:
  Rigid3() : rotation_(Eigen::Quaterniond::Identity()), translation_(Eigen::Vector3d::Zero()) {}
  // The quaternion is normalised here, so a Rigid3 always holds a unit rotation.
  Rigid3(const Eigen::Quaterniond& rotation, const Eigen::Vector3d& translation);
  Rigid3(const Eigen::Matrix3d& rotation, const Eigen::Vector3d& translation);

  static Rigid3 Identity() { return Rigid3(); }
  // From a 4x4 (or top 3x4) homogeneous matrix; the rotation block is re-orthonormalised.
  static Rigid3 FromMatrix(const Eigen::Matrix4d& matrix);

  const Eigen::Quaterniond& rotation() const { return rotation_; }
  const Eigen::Vector3d& translation() const { return translation_; }
  Eigen::Matrix3d RotationMatrix() const { return rotation_.toRotationMatrix(); }
  Eigen::Matrix4d Matrix() const;
  Matrix34d Matrix34() const;

  Rigid3 Inverse() const;
  // (a_from_b * b_from_c) = a_from_c
  Rigid3 operator*(const Rigid3& rhs) const;
  Eigen::Vector3d operator*(const Eigen::Vector3d& point) const {
    return rotation_ * point + translation_;
  }

  // Exponential map on SO(3) x R^3: xi = [omega (rotation vector); translation].
  // Left-multiplied perturbations (Exp(xi) * T) are what the optimisers use.
  static Rigid3 Exp(const Vector6d& xi);
  Vector6d Log() const;

  // Interpolation at t in [0, 1]: slerp of the rotation, linear in the translation.
  static Rigid3 Interpolate(const Rigid3& a, const Rigid3& b, double t);

  // Rotation angle (rad) and translation distance of a relative transform.
  double RotationAngle() const;
  double TranslationNorm() const { return translation_.norm(); }

  bool IsFinite() const;

 private:
  Eigen::Quaterniond rotation_;
  Eigen::Vector3d translation_;
};

}  // namespace voom
