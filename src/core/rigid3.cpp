#include "voom/core/rigid3.h"

#include <cmath>

namespace voom {

namespace {
// Normalises only when the quaternion is not already unit to double precision, so that
// normalisation is idempotent: a Rigid3 rebuilt from another's rotation() (a map file,
// a copy through a plain struct) gets the identical bits. Re-normalising a unit
// quaternion changes its last bits about a third of the time, so a saved map would
// otherwise drift by an ulp on every save/load cycle.
Eigen::Quaterniond UnitQuaternion(Eigen::Quaterniond q) {
  constexpr double kTolerance = 1e-15;  // on |q|^2 - 1, a few ulps
  for (int i = 0; i < 4 && !(std::abs(q.squaredNorm() - 1.0) <= kTolerance); ++i) q.normalize();
  return q;
}
}  // namespace

Rigid3::Rigid3(const Eigen::Quaterniond& rotation, const Eigen::Vector3d& translation)
    : rotation_(UnitQuaternion(rotation)), translation_(translation) {}

Rigid3::Rigid3(const Eigen::Matrix3d& rotation, const Eigen::Vector3d& translation)
    : rotation_(UnitQuaternion(Eigen::Quaterniond(rotation))), translation_(translation) {}

Rigid3 Rigid3::FromMatrix(const Eigen::Matrix4d& matrix) {
  // Project the rotation block onto SO(3) (nearest rotation in Frobenius norm).
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(matrix.topLeftCorner<3, 3>(),
                                        Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d rotation = svd.matrixU() * svd.matrixV().transpose();
  if (rotation.determinant() < 0) {
    Eigen::Matrix3d u = svd.matrixU();
    u.col(2) *= -1.0;
    rotation = u * svd.matrixV().transpose();
  }
  return Rigid3(rotation, matrix.topRightCorner<3, 1>());
}

Eigen::Matrix4d Rigid3::Matrix() const {
  Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
  m.topLeftCorner<3, 3>() = RotationMatrix();
  m.topRightCorner<3, 1>() = translation_;
  return m;
}

Matrix34d Rigid3::Matrix34() const {
  Matrix34d m;
  m.leftCols<3>() = RotationMatrix();
  m.col(3) = translation_;
  return m;
}

Rigid3 Rigid3::Inverse() const {
  const Eigen::Quaterniond inv = rotation_.conjugate();
  return Rigid3(inv, -(inv * translation_));
}

Rigid3 Rigid3::operator*(const Rigid3& rhs) const {
  return Rigid3(rotation_ * rhs.rotation_, rotation_ * rhs.translation_ + translation_);
}

Rigid3 Rigid3::Exp(const Vector6d& xi) {
  const Eigen::Vector3d omega = xi.head<3>();
  const double angle = omega.norm();
  Eigen::Quaterniond q;
  if (angle < 1e-12) {
    q = Eigen::Quaterniond(1.0, 0.5 * omega.x(), 0.5 * omega.y(), 0.5 * omega.z());
  } else {
    q = Eigen::Quaterniond(Eigen::AngleAxisd(angle, omega / angle));
  }
  return Rigid3(q, xi.tail<3>());
}

Vector6d Rigid3::Log() const {
  Eigen::AngleAxisd aa(rotation_);
  double angle = aa.angle();
  Eigen::Vector3d axis = aa.axis();
  if (angle > M_PI) {
    angle -= 2.0 * M_PI;
  }
  Vector6d xi;
  xi.head<3>() = axis * angle;
  xi.tail<3>() = translation_;
  return xi;
}

Rigid3 Rigid3::Interpolate(const Rigid3& a, const Rigid3& b, double t) {
  return Rigid3(a.rotation_.slerp(t, b.rotation_), (1.0 - t) * a.translation_ + t * b.translation_);
}

double Rigid3::RotationAngle() const {
  // Angle of the rotation, robust near 0 and pi: 2 atan2(|v|, |w|).
  return 2.0 * std::atan2(rotation_.vec().norm(), std::abs(rotation_.w()));
}

bool Rigid3::IsFinite() const {
  return rotation_.coeffs().allFinite() && translation_.allFinite();
}

}  // namespace voom
