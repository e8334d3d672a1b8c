// Rigid3 against plain 4x4 matrix algebra, plus the Exp/Log, interpolation and angle
// edge cases (identity, near-zero and near-pi rotations).
#include <algorithm>
#include <cmath>
#include <random>

#include <gtest/gtest.h>

#include "voom/core/rigid3.h"

namespace voom {
namespace {

constexpr double kPi = 3.14159265358979323846;

Eigen::Vector3d RandomVector(std::mt19937& rng, double scale) {
  std::uniform_real_distribution<double> u(-scale, scale);
  return {u(rng), u(rng), u(rng)};
}

Eigen::Vector3d RandomUnit(std::mt19937& rng) {
  std::normal_distribution<double> n(0.0, 1.0);
  Eigen::Vector3d v(n(rng), n(rng), n(rng));
  return v.normalized();
}

// Rotation angle uniform in [0, pi), random axis.
Rigid3 RandomRigid(std::mt19937& rng) {
  std::uniform_real_distribution<double> angle(0.0, kPi);
  const Eigen::AngleAxisd aa(angle(rng), RandomUnit(rng));
  return Rigid3(Eigen::Quaterniond(aa), RandomVector(rng, 5.0));
}

double MaxAbs(const Eigen::MatrixXd& m) { return m.cwiseAbs().maxCoeff(); }

TEST(Rigid3, DefaultAndIdentityAreIdentity) {
  const Rigid3 a;
  EXPECT_EQ(MaxAbs(a.Matrix() - Eigen::Matrix4d::Identity()), 0.0);
  EXPECT_EQ(MaxAbs(Rigid3::Identity().Matrix() - Eigen::Matrix4d::Identity()), 0.0);
  EXPECT_EQ(Rigid3::Identity().RotationAngle(), 0.0);
  EXPECT_EQ(Rigid3::Identity().TranslationNorm(), 0.0);
  const Eigen::Vector3d p(1.5, -2.0, 3.25);
  EXPECT_EQ((Rigid3::Identity() * p - p).norm(), 0.0);
}

TEST(Rigid3, KnownRotationOfAPoint) {
  // 90 degrees about z maps x to y; then the translation is added.
  const Rigid3 world_from_cam(Eigen::Quaterniond(Eigen::AngleAxisd(kPi / 2, Eigen::Vector3d::UnitZ())),
                              Eigen::Vector3d(1, 2, 3));
  const Eigen::Vector3d x_w = world_from_cam * Eigen::Vector3d(1, 0, 0);
  EXPECT_NEAR(x_w.x(), 1.0, 1e-15);
  EXPECT_NEAR(x_w.y(), 3.0, 1e-15);
  EXPECT_NEAR(x_w.z(), 3.0, 1e-15);
  EXPECT_NEAR(world_from_cam.RotationAngle(), kPi / 2, 1e-15);
  EXPECT_NEAR(world_from_cam.TranslationNorm(), std::sqrt(14.0), 1e-15);
}

TEST(Rigid3, ComposeInverseApplyAgreeWithMatrices) {
  std::mt19937 rng(7);
  for (int trial = 0; trial < 500; ++trial) {
    const Rigid3 a_from_b = RandomRigid(rng);
    const Rigid3 b_from_c = RandomRigid(rng);
    const Eigen::Matrix4d A = a_from_b.Matrix();
    const Eigen::Matrix4d B = b_from_c.Matrix();
    // The rotation block is orthonormal with det +1.
    const Eigen::Matrix3d R = A.topLeftCorner<3, 3>();
    EXPECT_LT(MaxAbs(R * R.transpose() - Eigen::Matrix3d::Identity()), 1e-14);
    EXPECT_NEAR(R.determinant(), 1.0, 1e-14);
    EXPECT_EQ(MaxAbs(A.row(3) - Eigen::RowVector4d(0, 0, 0, 1)), 0.0);

    EXPECT_LT(MaxAbs((a_from_b * b_from_c).Matrix() - A * B), 1e-13);
    EXPECT_LT(MaxAbs(a_from_b.Inverse().Matrix() - A.inverse()), 1e-13);
    EXPECT_LT(MaxAbs((a_from_b * a_from_b.Inverse()).Matrix() - Eigen::Matrix4d::Identity()), 1e-14);
    EXPECT_LT(MaxAbs((a_from_b.Inverse() * a_from_b).Matrix() - Eigen::Matrix4d::Identity()), 1e-14);
    EXPECT_EQ(MaxAbs(a_from_b.Matrix34() - A.topRows<3>()), 0.0);

    const Eigen::Vector3d p = RandomVector(rng, 10.0);
    const Eigen::Vector4d ph = A * p.homogeneous();
    EXPECT_LT((a_from_b * p - ph.head<3>()).norm(), 1e-13);
    // Inverse undoes apply.
    EXPECT_LT((a_from_b.Inverse() * (a_from_b * p) - p).norm(), 1e-13);
  }
}

TEST(Rigid3, CompositionIsAssociative) {
  std::mt19937 rng(11);
  for (int trial = 0; trial < 200; ++trial) {
    const Rigid3 a = RandomRigid(rng), b = RandomRigid(rng), c = RandomRigid(rng);
    EXPECT_LT(MaxAbs(((a * b) * c).Matrix() - (a * (b * c)).Matrix()), 1e-13);
    // (ab)^-1 = b^-1 a^-1
    EXPECT_LT(MaxAbs((a * b).Inverse().Matrix() - (b.Inverse() * a.Inverse()).Matrix()), 1e-13);
  }
}

TEST(Rigid3, ConstructorsNormaliseTheRotation) {
  const Rigid3 t(Eigen::Quaterniond(2.0, 0.0, 0.0, 2.0), Eigen::Vector3d(1, 2, 3));
  EXPECT_NEAR(t.rotation().norm(), 1.0, 1e-15);
  EXPECT_NEAR(t.RotationAngle(), kPi / 2, 1e-14);
  std::mt19937 rng(3);
  for (int trial = 0; trial < 100; ++trial) {
    const Rigid3 r = RandomRigid(rng);
    const Rigid3 from_matrix3(r.RotationMatrix(), r.translation());
    EXPECT_LT(MaxAbs(from_matrix3.Matrix() - r.Matrix()), 1e-14);
  }
}

TEST(Rigid3, NormalisationIsIdempotent) {
  // Rebuilding a Rigid3 from another's rotation must give identical bits (map files,
  // plain-data copies), for quaternions straight from users and from composition.
  std::mt19937 rng(37);
  std::normal_distribution<double> n(0.0, 1.0);
  for (int trial = 0; trial < 20000; ++trial) {
    const Eigen::Quaterniond raw(n(rng), n(rng), n(rng), n(rng));
    const Rigid3 a(raw, Eigen::Vector3d(n(rng), 0, 0));
    EXPECT_NEAR(a.rotation().norm(), 1.0, 1e-15);
    const Rigid3 b(a.rotation(), a.translation());
    ASSERT_EQ(a.rotation().coeffs(), b.rotation().coeffs()) << "trial " << trial;
    const Rigid3 c = a * b;
    ASSERT_EQ(Rigid3(c.rotation(), c.translation()).rotation().coeffs(), c.rotation().coeffs());
    // Still the same rotation as the raw input.
    ASSERT_LT(a.rotation().angularDistance(raw.normalized()), 1e-14);
  }
  // Far-from-unit inputs are still normalised.
  const Rigid3 big(Eigen::Quaterniond(1e6, 0, 0, 0), Eigen::Vector3d::Zero());
  EXPECT_NEAR(big.rotation().w(), 1.0, 1e-15);
  const Rigid3 small(Eigen::Quaterniond(0, 1e-6, 0, 1e-6), Eigen::Vector3d::Zero());
  EXPECT_NEAR(small.rotation().norm(), 1.0, 1e-15);
}

TEST(Rigid3, FromMatrixReorthonormalises) {
  std::mt19937 rng(5);
  std::normal_distribution<double> noise(0.0, 1e-3);
  for (int trial = 0; trial < 200; ++trial) {
    const Rigid3 truth = RandomRigid(rng);
    // Exact matrices come back exactly (up to rounding).
    EXPECT_LT(MaxAbs(Rigid3::FromMatrix(truth.Matrix()).Matrix() - truth.Matrix()), 1e-13);

    Eigen::Matrix4d noisy = truth.Matrix();
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) noisy(r, c) += noise(rng);
    const Rigid3 fixed = Rigid3::FromMatrix(noisy);
    const Eigen::Matrix3d R = fixed.RotationMatrix();
    EXPECT_LT(MaxAbs(R * R.transpose() - Eigen::Matrix3d::Identity()), 1e-14);
    EXPECT_NEAR(R.determinant(), 1.0, 1e-14);
    // It is the nearest rotation: closer to the noisy block than the truth is (or equal).
    const Eigen::Matrix3d M = noisy.topLeftCorner<3, 3>();
    EXPECT_LE((R - M).norm(), (truth.RotationMatrix() - M).norm() + 1e-15);
    EXPECT_LT((fixed * truth.Inverse()).RotationAngle(), 1e-2);
    EXPECT_EQ((fixed.translation() - truth.translation()).norm(), 0.0);
  }
  // A uniformly scaled rotation block loses its scale.
  Eigen::Matrix4d scaled = Eigen::Matrix4d::Identity();
  scaled.topLeftCorner<3, 3>() = 3.0 * Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitX()).toRotationMatrix();
  EXPECT_NEAR(Rigid3::FromMatrix(scaled).RotationAngle(), 0.3, 1e-14);
  // A reflection is projected onto a proper rotation (det +1), not kept.
  Eigen::Matrix4d reflect = Eigen::Matrix4d::Identity();
  reflect(2, 2) = -1.0;
  EXPECT_NEAR(Rigid3::FromMatrix(reflect).RotationMatrix().determinant(), 1.0, 1e-14);
}

TEST(Rigid3, ExpOfKnownVectors) {
  Vector6d xi;
  xi << 0, 0, kPi / 2, 1, 2, 3;
  const Rigid3 t = Rigid3::Exp(xi);
  const Eigen::Matrix3d expected = Eigen::AngleAxisd(kPi / 2, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  EXPECT_LT(MaxAbs(t.RotationMatrix() - expected), 1e-15);
  EXPECT_EQ((t.translation() - Eigen::Vector3d(1, 2, 3)).norm(), 0.0);
  EXPECT_EQ(MaxAbs(Rigid3::Exp(Vector6d::Zero()).Matrix() - Eigen::Matrix4d::Identity()), 0.0);
  EXPECT_EQ(Rigid3::Identity().Log().norm(), 0.0);
}

TEST(Rigid3, ExpLogRoundTrip) {
  std::mt19937 rng(13);
  std::uniform_real_distribution<double> angle(0.0, kPi - 1e-6);
  for (int trial = 0; trial < 500; ++trial) {
    Vector6d xi;
    xi.head<3>() = angle(rng) * RandomUnit(rng);
    xi.tail<3>() = RandomVector(rng, 3.0);
    const Vector6d back = Rigid3::Exp(xi).Log();
    EXPECT_LT((back - xi).norm(), 1e-12) << "xi = " << xi.transpose();
    const Rigid3 t = RandomRigid(rng);
    EXPECT_LT(MaxAbs(Rigid3::Exp(t.Log()).Matrix() - t.Matrix()), 1e-13);
    // |omega| is the rotation angle.
    EXPECT_NEAR(t.Log().head<3>().norm(), t.RotationAngle(), 1e-12);
  }
}

TEST(Rigid3, ExpLogNearZeroAngle) {
  std::mt19937 rng(17);
  for (double a : {1e-3, 1e-6, 1e-9, 1e-11, 1e-12, 5e-13, 1e-13, 1e-15, 1e-150}) {
    Vector6d xi;
    xi.head<3>() = a * RandomUnit(rng);
    xi.tail<3>() = RandomVector(rng, 1.0);
    const Rigid3 t = Rigid3::Exp(xi);
    EXPECT_NEAR(t.rotation().norm(), 1.0, 1e-15);
    const Vector6d back = t.Log();
    // Relative accuracy on the tiny rotation vector, not only absolute.
    EXPECT_LT((back.head<3>() - xi.head<3>()).norm(), 1e-9 * a) << "angle " << a;
    EXPECT_LT((back.tail<3>() - xi.tail<3>()).norm(), 1e-15);
    EXPECT_NEAR(t.RotationAngle(), a, 1e-9 * a);
  }
}

TEST(Rigid3, ExpLogNearPi) {
  std::mt19937 rng(19);
  for (double eps : {1e-3, 1e-6, 1e-8}) {
    for (int trial = 0; trial < 20; ++trial) {
      Vector6d xi;
      xi.head<3>() = (kPi - eps) * RandomUnit(rng);
      xi.tail<3>() = RandomVector(rng, 1.0);
      const Vector6d back = Rigid3::Exp(xi).Log();
      EXPECT_LT((back - xi).norm(), 1e-7) << "eps " << eps;
      EXPECT_LE(back.head<3>().norm(), kPi + 1e-12);
    }
  }
  // Exactly pi: the axis sign is ambiguous, but the rotation must come back.
  Vector6d xi;
  xi << kPi, 0, 0, 0, 0, 0;
  const Rigid3 t = Rigid3::Exp(xi);
  EXPECT_NEAR(t.RotationAngle(), kPi, 1e-12);
  EXPECT_LT(MaxAbs(Rigid3::Exp(t.Log()).Matrix() - t.Matrix()), 1e-12);
  EXPECT_NEAR(std::abs(t.Log()(0)), kPi, 1e-12);
  // Beyond pi, Log returns the equivalent rotation with angle < pi.
  Vector6d beyond;
  beyond << 0, 0, kPi + 0.5, 0, 0, 0;
  const Vector6d wrapped = Rigid3::Exp(beyond).Log();
  EXPECT_NEAR(wrapped(2), -(kPi - 0.5), 1e-12);
}

TEST(Rigid3, RotationAngleIsRobustAndSignInvariant) {
  std::mt19937 rng(23);
  for (double a : {0.0, 1e-12, 1e-6, 0.5, 2.0, kPi - 1e-6, kPi}) {
    const Eigen::Quaterniond q(Eigen::AngleAxisd(a, RandomUnit(rng)));
    const Eigen::Quaterniond neg(-q.w(), -q.x(), -q.y(), -q.z());
    EXPECT_NEAR(Rigid3(q, Eigen::Vector3d::Zero()).RotationAngle(), a, 1e-12 + 1e-9 * a);
    EXPECT_NEAR(Rigid3(neg, Eigen::Vector3d::Zero()).RotationAngle(), a, 1e-12 + 1e-9 * a);
  }
  // Against the matrix formula acos((tr R - 1) / 2) away from its ill-conditioned ends.
  for (int trial = 0; trial < 200; ++trial) {
    const Rigid3 t = RandomRigid(rng);
    const double c = std::clamp((t.RotationMatrix().trace() - 1.0) / 2.0, -1.0, 1.0);
    if (std::abs(c) < 0.99) {
      EXPECT_NEAR(t.RotationAngle(), std::acos(c), 1e-12);
    }
  }
}

TEST(Rigid3, InterpolateEndpointsMidpointAndConstantRate) {
  std::mt19937 rng(29);
  for (int trial = 0; trial < 100; ++trial) {
    const Rigid3 a = RandomRigid(rng);
    const Rigid3 b = RandomRigid(rng);
    EXPECT_LT(MaxAbs(Rigid3::Interpolate(a, b, 0.0).Matrix() - a.Matrix()), 1e-13);
    EXPECT_LT(MaxAbs(Rigid3::Interpolate(a, b, 1.0).Matrix() - b.Matrix()), 1e-13);

    // Midpoint: halfway rotation (equal angles to both ends) and mean translation.
    const Rigid3 mid = Rigid3::Interpolate(a, b, 0.5);
    const double total = (a.Inverse() * b).RotationAngle();
    EXPECT_NEAR((a.Inverse() * mid).RotationAngle(), total / 2, 1e-12);
    EXPECT_NEAR((mid.Inverse() * b).RotationAngle(), total / 2, 1e-12);
    EXPECT_LT((mid.translation() - 0.5 * (a.translation() + b.translation())).norm(), 1e-14);

    // Constant angular rate about one axis: the rotation from a at t is t * total,
    // and consecutive steps are equal.
    for (double t : {0.1, 0.25, 0.7, 0.9}) {
      const Rigid3 at = Rigid3::Interpolate(a, b, t);
      EXPECT_NEAR((a.Inverse() * at).RotationAngle(), t * total, 1e-11);
      EXPECT_NEAR((at.Inverse() * b).RotationAngle(), (1 - t) * total, 1e-11);
      EXPECT_LT((at.translation() - ((1 - t) * a.translation() + t * b.translation())).norm(), 1e-13);
    }
    // The relative rotation keeps its axis (geodesic): log of a^-1 * at is t * log(a^-1 b).
    const Eigen::Vector3d w = (a.Inverse() * b).Log().head<3>();
    const Rigid3 a_at = Rigid3(a.rotation().conjugate() * Rigid3::Interpolate(a, b, 0.3).rotation(),
                               Eigen::Vector3d::Zero());
    EXPECT_LT((a_at.Log().head<3>() - 0.3 * w).norm(), 1e-10);
  }
}

TEST(Rigid3, InterpolateTakesTheShortPath) {
  // b's quaternion in the opposite hemisphere must not make slerp go the long way.
  const Rigid3 a = Rigid3::Identity();
  const Eigen::Quaterniond q(Eigen::AngleAxisd(0.4, Eigen::Vector3d::UnitY()));
  const Rigid3 b(Eigen::Quaterniond(-q.w(), -q.x(), -q.y(), -q.z()), Eigen::Vector3d::Zero());
  EXPECT_NEAR(Rigid3::Interpolate(a, b, 0.5).RotationAngle(), 0.2, 1e-14);
  // Identical endpoints stay put for every t.
  for (double t : {0.0, 0.3, 1.0}) {
    EXPECT_LT(MaxAbs(Rigid3::Interpolate(b, b, t).Matrix() - b.Matrix()), 1e-15);
  }
}

TEST(Rigid3, IsFinite) {
  EXPECT_TRUE(Rigid3::Identity().IsFinite());
  EXPECT_FALSE(Rigid3(Eigen::Quaterniond::Identity(), Eigen::Vector3d(0, NAN, 0)).IsFinite());
  EXPECT_FALSE(Rigid3(Eigen::Quaterniond::Identity(), Eigen::Vector3d(INFINITY, 0, 0)).IsFinite());
}

}  // namespace
}  // namespace voom
