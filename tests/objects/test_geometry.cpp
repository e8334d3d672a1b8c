// Ellipse, dual quadric and Wasserstein geometry: known values, round trips,
// projection vs silhouette, derivative checks and degenerate cases.
#include <algorithm>
#include <cmath>
#include <iostream>
#include <map>
#include <random>
#include <type_traits>

#include <ceres/jet.h>
#include <gtest/gtest.h>
#include <opencv2/core.hpp>

#include "support/test_support.h"
#include "voom/objects/ellipse.h"
#include "voom/objects/ellipsoid.h"
#include "voom/objects/wasserstein.h"

namespace voom {
namespace {

constexpr double kPi = 3.14159265358979323846;

PinholeCamera TestCamera() {
  PinholeCamera c;
  c.fx = 525;
  c.fy = 520;
  c.cx = 319.5;
  c.cy = 239.5;
  c.width = 640;
  c.height = 480;
  return c;
}

PinholeCamera DistortedCamera() { return test::Fr1Camera(); }

Ellipse RandomEllipse(std::mt19937& rng) {
  std::uniform_real_distribution<double> pos(50, 550), ax(2, 120), ang(-3, 3);
  return Ellipse::FromAxes({pos(rng), pos(rng)}, ax(rng), ax(rng), ang(rng));
}

bool SameEllipse(const Ellipse& e1, const Ellipse& e2, double tol) {
  if ((e1.center - e2.center).norm() > tol || std::abs(e1.a - e2.a) > tol || std::abs(e1.b - e2.b) > tol) return false;
  // Angles matter only when the ellipse is not a circle; compare modulo pi.
  if (e1.a - e1.b > 1e-3 * e1.a) {
    double d = std::fmod(std::abs(e1.angle - e2.angle), kPi);
    d = std::min(d, kPi - d);
    if (d * e1.a > 10 * tol) return false;
  }
  return true;
}

TEST(Ellipse, FromVoomUsesFullAxesAndOrdersThem) {
  // w = 40 along theta = 0.3, h = 100: the major axis is h, at 0.3 + pi/2 (normalised).
  const Ellipse e = Ellipse::FromVoom(100, 50, 40, 100, 0.3);
  EXPECT_DOUBLE_EQ(e.a, 50);
  EXPECT_DOUBLE_EQ(e.b, 20);
  EXPECT_NEAR(e.angle, 0.3 + kPi / 2 - kPi, 1e-12);
  // The end of the w axis lies on the ellipse.
  const Eigen::Vector2d w_end(100 + 20 * std::cos(0.3), 50 + 20 * std::sin(0.3));
  EXPECT_NEAR(e.NormalisedRadius(w_end), 1.0, 1e-12);
  const Eigen::Vector2d h_end(100 - 50 * std::sin(0.3), 50 + 50 * std::cos(0.3));
  EXPECT_NEAR(e.NormalisedRadius(h_end), 1.0, 1e-12);
}

TEST(Ellipse, VoomRoundTrip) {
  std::mt19937 rng(10);
  for (int i = 0; i < 50; ++i) {
    const Ellipse e = RandomEllipse(rng);
    const auto v = e.ToVoom();
    EXPECT_TRUE(SameEllipse(Ellipse::FromVoom(v[0], v[1], v[2], v[3], v[4]), e, 1e-12));
  }
}

TEST(Ellipse, InscribedInBoxTouchesTheBox) {
  const Box box{10, 20, 110, 60};
  const Ellipse e = Ellipse::InscribedInBox(box);
  const Box bb = e.BoundingBox();
  EXPECT_NEAR(bb.x1, 10, 1e-9);
  EXPECT_NEAR(bb.y1, 20, 1e-9);
  EXPECT_NEAR(bb.x2, 110, 1e-9);
  EXPECT_NEAR(bb.y2, 60, 1e-9);
  EXPECT_NEAR(e.Area(), kPi * 50 * 20, 1e-9);
}

TEST(Ellipse, ConicAndDualConicRoundTrips) {
  std::mt19937 rng(1);
  for (int i = 0; i < 200; ++i) {
    const Ellipse e = RandomEllipse(rng);
    // Boundary points satisfy x^T C x = 0; the centre is inside (negative).
    const Eigen::Matrix3d c = e.Conic();
    for (const auto& p : e.SampleBoundary(16)) {
      EXPECT_NEAR(p.homogeneous().dot(c * p.homogeneous()), 0.0, 1e-9);
    }
    EXPECT_LT(e.center.homogeneous().dot(c * e.center.homogeneous()), 0.0);
    // C* ~ C^-1.
    const Eigen::Matrix3d dual = e.DualConic();
    const Eigen::Matrix3d inv = c.inverse();
    EXPECT_LT((inv / inv(2, 2) - dual).norm() / dual.norm(), 1e-9);
    // Any scale, any sign.
    const double scale = (i % 2 ? -1.0 : 1.0) * std::pow(10.0, (i % 7) - 3);
    auto back = Ellipse::FromDualConic(scale * dual);
    ASSERT_TRUE(back.has_value());
    EXPECT_TRUE(SameEllipse(e, *back, 1e-6)) << i;
    auto from_conic = Ellipse::FromConic(-3.0 * c);
    ASSERT_TRUE(from_conic.has_value());
    EXPECT_TRUE(SameEllipse(e, *from_conic, 1e-6)) << i;
    // Tangent lines of the bounding box: l^T C* l = 0 for l = (1, 0, -x1).
    const Box bb = e.BoundingBox();
    const Eigen::Vector3d l(1, 0, -bb.x1), m(0, 1, -bb.y2);
    EXPECT_NEAR(l.dot(dual * l) / dual.norm(), 0.0, 1e-9);
    EXPECT_NEAR(m.dot(dual * m) / dual.norm(), 0.0, 1e-9);
    // Gaussian: Sigma has eigenvalues a^2, b^2.
    auto g = Ellipse::FromGaussian(e.center, e.Covariance());
    ASSERT_TRUE(g.has_value());
    EXPECT_TRUE(SameEllipse(e, *g, 1e-6));
  }
}

TEST(Ellipse, BoundingBoxContainsTheBoundary) {
  std::mt19937 rng(2);
  for (int i = 0; i < 50; ++i) {
    const Ellipse e = RandomEllipse(rng);
    Box hull{1e9, 1e9, -1e9, -1e9};
    for (const auto& p : e.SampleBoundary(4000)) {
      hull.x1 = std::min(hull.x1, p.x());
      hull.y1 = std::min(hull.y1, p.y());
      hull.x2 = std::max(hull.x2, p.x());
      hull.y2 = std::max(hull.y2, p.y());
    }
    const Box bb = e.BoundingBox();
    EXPECT_NEAR(bb.x1, hull.x1, 1e-3 * e.a + 1e-9);
    EXPECT_NEAR(bb.x2, hull.x2, 1e-3 * e.a + 1e-9);
    EXPECT_NEAR(bb.y1, hull.y1, 1e-3 * e.a + 1e-9);
    EXPECT_NEAR(bb.y2, hull.y2, 1e-3 * e.a + 1e-9);
  }
}

TEST(Ellipse, DegenerateDualConicsAreRejected) {
  Ellipse flat = Ellipse::FromAxes({10, 10}, 5, 0, 0.2);
  EXPECT_FALSE(Ellipse::FromDualConic(flat.DualConic()).has_value());
  Eigen::Matrix3d parabola = Ellipse::FromAxes({1, 2}, 3, 2, 0).DualConic();
  parabola(2, 2) = 0;
  EXPECT_FALSE(Ellipse::FromDualConic(parabola).has_value());
  EXPECT_FALSE(Ellipse::FromDualConic(Eigen::Matrix3d::Constant(std::nan(""))).has_value());
  EXPECT_FALSE(Ellipse::FromDualConic(Eigen::Matrix3d::Zero()).has_value());
  // A hyperbola: Sigma indefinite.
  Eigen::Matrix3d hyperbola = Eigen::Matrix3d::Identity();
  hyperbola(0, 0) = -4;
  hyperbola(1, 1) = 1;
  EXPECT_FALSE(Ellipse::FromDualConic(hyperbola).has_value());
}

TEST(Ellipse, IouKnownValues) {
  const Ellipse small = Ellipse::FromAxes({0, 0}, 10, 10, 0), big = Ellipse::FromAxes({0, 0}, 20, 20, 0);
  EXPECT_NEAR(EllipseIoU(small, big), 0.25, 2e-3);
  EXPECT_NEAR(EllipseIoU(small, small), 1.0, 1e-9);
  EXPECT_EQ(EllipseIoU(small, Ellipse::FromAxes({100, 0}, 10, 10, 0)), 0.0);
  // Two equal ellipses crossed at right angles: intersection of x^2/a^2 + y^2/b^2 <= 1 and
  // its transpose is 4 a b atan(b / a); union 2 pi a b - that.
  const double a = 30, b = 10;
  const Ellipse h = Ellipse::FromAxes({5, 5}, a, b, 0), v = Ellipse::FromAxes({5, 5}, a, b, kPi / 2);
  const double inter = 4 * a * b * std::atan(b / a);
  EXPECT_NEAR(EllipseIoU(h, v), inter / (2 * kPi * a * b - inter), 3e-3);
  EXPECT_NEAR(EllipseIoU(h, v), EllipseIoU(v, h), 1e-12);
  // Zero-size ellipse.
  EXPECT_EQ(EllipseIoU(Ellipse::FromAxes({0, 0}, 0, 0, 0), small), 0.0);
}

TEST(Box, IouExact) {
  EXPECT_DOUBLE_EQ(BoxIoU({0, 0, 10, 10}, {5, 0, 15, 10}), 50.0 / 150.0);
  EXPECT_DOUBLE_EQ(BoxIoU({0, 0, 10, 10}, {0, 0, 10, 10}), 1.0);
  EXPECT_DOUBLE_EQ(BoxIoU({0, 0, 10, 10}, {10, 0, 20, 10}), 0.0);
  EXPECT_DOUBLE_EQ(BoxIoU({0, 0, 0, 10}, {0, 0, 0, 10}), 0.0);
  EXPECT_DOUBLE_EQ(BoxIoU({2, 2, 4, 4}, {0, 0, 10, 10}), 0.04);
}

TEST(Ellipse, FitRecoversEllipseFromPoints) {
  std::mt19937 rng(3);
  std::normal_distribution<double> noise(0, 0.3);
  for (int i = 0; i < 50; ++i) {
    const Ellipse e = RandomEllipse(rng);
    auto fit = FitEllipse(e.SampleBoundary(40));
    ASSERT_TRUE(fit.has_value());
    EXPECT_TRUE(SameEllipse(e, *fit, 1e-6 * e.a)) << i;
    if (e.b > 20) {
      std::vector<Eigen::Vector2d> noisy = e.SampleBoundary(200);
      for (auto& p : noisy) p += Eigen::Vector2d(noise(rng), noise(rng));
      auto nfit = FitEllipse(noisy);
      ASSERT_TRUE(nfit.has_value());
      EXPECT_LT((nfit->center - e.center).norm(), 0.5);
      EXPECT_NEAR(nfit->a, e.a, 1.0);
      EXPECT_NEAR(nfit->b, e.b, 1.0);
    }
  }
  // Collinear points and too few points.
  EXPECT_FALSE(FitEllipse({{0, 0}, {1, 1}, {2, 2}, {3, 3}, {4, 4}, {5, 5}}).has_value());
  EXPECT_FALSE(FitEllipse({{0, 0}, {1, 1}}).has_value());
}

TEST(Ellipse, UndistortIsIdentityWithoutDistortionAndFollowsThePoints) {
  const Ellipse e = Ellipse::FromAxes({400, 300}, 60, 30, 0.4);
  const Ellipse same = UndistortEllipse(e, TestCamera());
  EXPECT_EQ(same.center, e.center);
  EXPECT_EQ(same.a, e.a);
  const PinholeCamera cam = DistortedCamera();
  for (const Ellipse& d : {e, Ellipse::FromAxes({100, 80}, 40, 25, -0.7), Ellipse::FromAxes({320, 250}, 20, 20, 0)}) {
    const Ellipse u = UndistortEllipse(d, cam);
    // Undistorted boundary samples lie on the refitted ellipse (to a fraction of a pixel;
    // the distortion is smooth over an object).
    for (const auto& p : d.SampleBoundary(97)) {
      const Eigen::Vector2d q = cam.Undistort(p);
      EXPECT_NEAR(u.NormalisedRadius(q) * 1.0, 1.0, 0.5 / u.b);
    }
    // Distortion moves the ellipse (it is not identity here) for off-centre ellipses.
    if ((d.center - Eigen::Vector2d(cam.cx, cam.cy)).norm() > 50) {
      EXPECT_GT((u.center - d.center).norm(), 0.5);
    }
  }
  const Box box{100, 80, 200, 160};
  const Box ub = UndistortBox(box, cam);
  EXPECT_NEAR(ub.x1, std::min(cam.Undistort({100, 80}).x(), cam.Undistort({100, 160}).x()), 1.0);
}

// ---------------------------------------------------------------------------------------
// Wasserstein.

TEST(Wasserstein, ZeroForEqualSymmetricAndClosedFormAxisAligned) {
  std::mt19937 rng(4);
  for (int i = 0; i < 200; ++i) {
    const Ellipse e1 = RandomEllipse(rng), e2 = RandomEllipse(rng);
    EXPECT_NEAR(WassersteinSquared(e1, e1), 0.0, 1e-7 * e1.a * e1.a);
    EXPECT_NEAR(WassersteinSquared(e1, e2), WassersteinSquared(e2, e1), 1e-8 * (1 + WassersteinSquared(e1, e2)));
    EXPECT_GE(WassersteinSquared(e1, e2), 0.0);
    // Axis-aligned (same orientation): |dmu|^2 + (a1 - a2)^2 + (b1 - b2)^2.
    Ellipse a1 = e1, a2 = e2;
    a1.angle = a2.angle = 0;
    const double closed = (a1.center - a2.center).squaredNorm() + (a1.a - a2.a) * (a1.a - a2.a) +
                          (a1.b - a2.b) * (a1.b - a2.b);
    EXPECT_NEAR(WassersteinSquared(a1, a2), closed, 1e-7 * (1 + closed));
    // Commuting covariances, axes swapped (angle pi/2): Frobenius form.
    Ellipse c2 = a2;
    c2.angle = kPi / 2;
    const Eigen::Matrix2d f = SqrtSpd2<double>(a1.Covariance()) - SqrtSpd2<double>(c2.Covariance());
    const double frob = (a1.center - c2.center).squaredNorm() + f.squaredNorm();
    EXPECT_NEAR(WassersteinSquared(a1, c2), frob, 1e-7 * (1 + frob));
    // General: matches the explicit matrix form tr(S1 + S2 - 2 (S1^1/2 S2 S1^1/2)^1/2).
    const Eigen::Matrix2d s1 = e1.Covariance(), s2 = e2.Covariance();
    const Eigen::Matrix2d r1 = SqrtSpd2<double>(s1);
    const Eigen::Matrix2d inner = SqrtSpd2<double>(Eigen::Matrix2d(r1 * s2 * r1));
    const double general = (e1.center - e2.center).squaredNorm() + (s1 + s2 - 2 * inner).trace();
    EXPECT_NEAR(WassersteinSquared(e1, e2), general, 1e-7 * (1 + general));
    // NWD in (0, 1].
    const double nwd = NormalisedWasserstein(e1, e2);
    EXPECT_GT(nwd, 0.0);
    EXPECT_LE(nwd, 1.0);
    EXPECT_NEAR(NormalisedWasserstein(e1, e1), 1.0, 1e-3);
    EXPECT_NEAR(ShapeSimilarity(e1, e1), 1.0, 1e-9);
    EXPECT_LE(ShapeSimilarity(e1, e2), 1.0);
  }
}

TEST(Wasserstein, MatrixSquareRootSquaresBack) {
  std::mt19937 rng(5);
  for (int i = 0; i < 100; ++i) {
    const Eigen::Matrix2d s = RandomEllipse(rng).Covariance();
    const Eigen::Matrix2d r = SqrtSpd2<double>(s);
    EXPECT_LT((r * r - s).norm(), 1e-9 * s.norm());
    EXPECT_LT((r - r.transpose()).norm(), 1e-12 * r.norm());
  }
  // Rank-deficient: still the square root.
  Eigen::Matrix2d p;
  p << 4, 0, 0, 0;
  EXPECT_LT((SqrtSpd2<double>(p) - Eigen::Matrix2d(Eigen::Vector2d(2, 0).asDiagonal())).norm(), 1e-12);
}

TEST(Wasserstein, NwdValues) {
  const Ellipse e1 = Ellipse::FromAxes({0, 0}, 10, 5, 0);
  Ellipse e2 = e1;
  e2.center.x() = 20;  // W2 = 20 px
  EXPECT_NEAR(NormalisedWasserstein(e1, e2, 10.0), std::exp(-2.0), 1e-12);
  e2.center.x() = 53;  // exp(-5.3) ~ 0.005: the DA4 acceptance edge
  EXPECT_NEAR(NormalisedWasserstein(e1, e2, 10.0), 0.00499, 1e-4);
}

// W2^2 between an observed ellipse and the projection of an ellipsoid parameterised by
// (centre, quaternion, axes), evaluated with any scalar.
template <typename T>
T ProjectedW2(const Matrix34d& p, const Ellipse& observed, const T* params) {
  const Matrix3T<T> dual = ProjectDualQuadric<T>(p, params, params + 3, params + 7);
  Vector2T<T> mu;
  Matrix2T<T> sigma;
  DualConicToGaussian<T>(dual, &mu, &sigma);
  return WassersteinSquared<T>(observed.center.cast<T>(), observed.Covariance().cast<T>(), mu, sigma);
}

TEST(Wasserstein, JetDerivativesMatchCentralDifferences) {
  const PinholeCamera cam = TestCamera();
  std::mt19937 rng(6);
  std::uniform_real_distribution<double> u(-1, 1);
  for (int trial = 0; trial < 20; ++trial) {
    const Rigid3 cam_from_world(Eigen::Quaterniond(Eigen::AngleAxisd(0.3 * u(rng), Eigen::Vector3d(u(rng), u(rng), 1).normalized())),
                                Eigen::Vector3d(0.2 * u(rng), 0.2 * u(rng), 0.5 * u(rng)));
    const Matrix34d p = ProjectionMatrix(cam_from_world, cam);
    const Eigen::Quaterniond q = Eigen::Quaterniond(Eigen::AngleAxisd(2 * u(rng), Eigen::Vector3d(u(rng), u(rng), u(rng)).normalized()));
    double params[10] = {0.3 * u(rng), 0.3 * u(rng), 2.5 + 0.5 * u(rng), q.w(), q.x(), q.y(), q.z(),
                         0.2 + 0.1 * u(rng), 0.15 + 0.05 * u(rng), 0.1 + 0.05 * u(rng)};
    const Ellipse observed = Ellipse::FromAxes({320 + 50 * u(rng), 240 + 50 * u(rng)}, 40, 25, u(rng));
    using Jet = ceres::Jet<double, 10>;
    Jet jparams[10];
    for (int i = 0; i < 10; ++i) jparams[i] = Jet(params[i], i);
    const Jet value = ProjectedW2<Jet>(p, observed, jparams);
    EXPECT_NEAR(value.a, ProjectedW2<double>(p, observed, params), 1e-9 * (1 + value.a));
    for (int i = 0; i < 10; ++i) {
      const double h = 1e-6;
      double plus[10], minus[10];
      std::copy(params, params + 10, plus);
      std::copy(params, params + 10, minus);
      plus[i] += h;
      minus[i] -= h;
      const double numeric = (ProjectedW2<double>(p, observed, plus) - ProjectedW2<double>(p, observed, minus)) / (2 * h);
      EXPECT_NEAR(value.v[i], numeric, 1e-5 * (1 + std::abs(numeric))) << "trial " << trial << " param " << i;
    }
  }
}

TEST(Wasserstein, NearZeroAxesStayFiniteAndContinuous) {
  // A needle (b -> 0) against a disc: W2 tends to the axis-aligned closed form.
  const Ellipse disc = Ellipse::FromAxes({10, 20}, 15, 15, 0);
  for (double b : {1e-3, 1e-6, 1e-9, 0.0}) {
    const Ellipse needle = Ellipse::FromAxes({12, 20}, 30, b, 0.0);
    const double w2 = WassersteinSquared(needle, disc);
    EXPECT_TRUE(std::isfinite(w2));
    EXPECT_NEAR(w2, 4 + 15 * 15 + (15 - b) * (15 - b), 1e-6 * w2);
    const double nwd = NormalisedWasserstein(needle, disc);
    EXPECT_GT(nwd, 0.0);
    EXPECT_LE(nwd, 1.0);
  }
  Ellipse bad = disc;
  bad.center.x() = std::nan("");
  EXPECT_EQ(NormalisedWasserstein(bad, disc), 0.0);
}

// The least-squares residual (|r|^2 = W2^2) differentiated by Jets through the projection.
TEST(Wasserstein, ResidualJetDerivativesMatchCentralDifferences) {
  const PinholeCamera cam = TestCamera();
  std::mt19937 rng(13);
  std::uniform_real_distribution<double> u(-1, 1);
  for (int trial = 0; trial < 10; ++trial) {
    const Rigid3 cam_from_world(Eigen::Quaterniond(Eigen::AngleAxisd(0.3 * u(rng), Eigen::Vector3d::UnitY())),
                                Eigen::Vector3d(0.1 * u(rng), 0.1 * u(rng), 0.2 * u(rng)));
    const Matrix34d p = ProjectionMatrix(cam_from_world, cam);
    const Eigen::Quaterniond q(Eigen::AngleAxisd(2 * u(rng), Eigen::Vector3d(u(rng), u(rng), u(rng)).normalized()));
    const double params[10] = {0.2 * u(rng), 0.2 * u(rng), 2.0 + 0.3 * u(rng), q.w(), q.x(), q.y(), q.z(),
                               0.2 + 0.1 * u(rng), 0.12 + 0.05 * u(rng), 0.08 + 0.03 * u(rng)};
    const Ellipse observed = Ellipse::FromAxes({320 + 40 * u(rng), 240 + 40 * u(rng)}, 50, 30, u(rng));
    auto residual = [&](const auto* x, auto* r) {
      using T = std::remove_cv_t<std::remove_reference_t<decltype(x[0])>>;
      const Matrix3T<T> dual = ProjectDualQuadric<T>(p, x, x + 3, x + 7);
      Vector2T<T> mu;
      Matrix2T<T> sigma;
      DualConicToGaussian<T>(dual, &mu, &sigma);
      WassersteinResidual<T>(observed.center.cast<T>(), observed.Covariance().cast<T>(), mu, sigma, r);
    };
    using Jet = ceres::Jet<double, 10>;
    Jet jx[10], jr[6];
    for (int i = 0; i < 10; ++i) jx[i] = Jet(params[i], i);
    residual(jx, jr);
    for (int i = 0; i < 10; ++i) {
      const double h = 1e-6;
      double plus[10], minus[10], rp[6], rm[6];
      std::copy(params, params + 10, plus);
      std::copy(params, params + 10, minus);
      plus[i] += h;
      minus[i] -= h;
      residual(plus, rp);
      residual(minus, rm);
      for (int k = 0; k < 6; ++k) {
        const double numeric = (rp[k] - rm[k]) / (2 * h);
        EXPECT_NEAR(jr[k].v[i], numeric, 1e-5 * (1 + std::abs(numeric))) << "trial " << trial << " param " << i;
      }
    }
  }
}

// ---------------------------------------------------------------------------------------
// Ellipsoids.

Ellipsoid RandomEllipsoid(std::mt19937& rng) {
  std::uniform_real_distribution<double> u(-1, 1), ax(0.05, 0.6);
  Ellipsoid e;
  e.center = Eigen::Vector3d(u(rng), u(rng), u(rng));
  e.rotation = Eigen::Quaterniond(Eigen::AngleAxisd(3 * u(rng), Eigen::Vector3d(u(rng), u(rng), u(rng)).normalized()));
  e.axes = Eigen::Vector3d(ax(rng), ax(rng), ax(rng));
  return e;
}

TEST(Ellipsoid, DualQuadricRoundTrip) {
  std::mt19937 rng(7);
  for (int i = 0; i < 100; ++i) {
    const Ellipsoid e = RandomEllipsoid(rng);
    const Eigen::Matrix4d q = e.DualQuadric();
    EXPECT_NEAR(q(3, 3), -1.0, 1e-12);
    auto back = Ellipsoid::FromDualQuadric(-7.5 * q);
    ASSERT_TRUE(back.has_value());
    EXPECT_LT((back->center - e.center).norm(), 1e-9);
    EXPECT_LT((back->DualQuadric() - q).norm(), 1e-9 * q.norm());
    // The same surface: samples of one lie on the other.
    for (const auto& p : e.SampleSurface(20)) EXPECT_NEAR(back->NormalisedRadius(p), 1.0, 1e-9);
  }
  Ellipsoid flat;
  flat.axes = Eigen::Vector3d(1, 1, 0);
  EXPECT_FALSE(Ellipsoid::FromDualQuadric(flat.DualQuadric()).has_value());
}

std::vector<Eigen::Vector2d> ConvexHull(std::vector<Eigen::Vector2d> pts) {
  // Andrew's monotone chain.
  std::sort(pts.begin(), pts.end(), [](const auto& a, const auto& b) { return a.x() < b.x() || (a.x() == b.x() && a.y() < b.y()); });
  std::vector<Eigen::Vector2d> hull(2 * pts.size());
  size_t k = 0;
  auto cross = [](const Eigen::Vector2d& o, const Eigen::Vector2d& a, const Eigen::Vector2d& b) {
    return (a - o).x() * (b - o).y() - (a - o).y() * (b - o).x();
  };
  for (size_t i = 0; i < pts.size(); ++i) {
    while (k >= 2 && cross(hull[k - 2], hull[k - 1], pts[i]) <= 0) --k;
    hull[k++] = pts[i];
  }
  for (size_t i = pts.size() - 1, t = k + 1; i > 0; --i) {
    while (k >= t && cross(hull[k - 2], hull[k - 1], pts[i - 1]) <= 0) --k;
    hull[k++] = pts[i - 1];
  }
  hull.resize(k - 1);
  return hull;
}

TEST(Ellipsoid, ProjectionEqualsTheSilhouetteOfTheSurface) {
  const PinholeCamera cam = TestCamera();
  std::mt19937 rng(8);
  std::uniform_real_distribution<double> u(-1, 1);
  int checked = 0;
  for (int trial = 0; trial < 12; ++trial) {
    Ellipsoid e;
    e.center = Eigen::Vector3d(0.4 * u(rng), 0.3 * u(rng), 0.3 * u(rng));
    e.rotation = Eigen::Quaterniond(Eigen::AngleAxisd(3 * u(rng), Eigen::Vector3d(u(rng), u(rng), u(rng)).normalized()));
    // Elongated: one axis up to 5x another.
    e.axes = Eigen::Vector3d(0.05 + 0.25 * std::abs(u(rng)), 0.05 + 0.05 * std::abs(u(rng)), 0.1 + 0.1 * std::abs(u(rng)));
    // Camera 1.5-3 m away looking roughly at the object, off-axis.
    const Eigen::Vector3d eye = e.center + Eigen::Vector3d(u(rng), u(rng), -1).normalized() * (1.5 + 1.5 * std::abs(u(rng)));
    const Eigen::Vector3d forward = (e.center + Eigen::Vector3d(0.2 * u(rng), 0.2 * u(rng), 0) - eye).normalized();
    const Eigen::Vector3d right = forward.cross(Eigen::Vector3d(0, 1, 0)).normalized();
    const Eigen::Vector3d down = forward.cross(right);
    Eigen::Matrix3d r_wc;
    r_wc << right, down, forward;
    const Rigid3 world_from_cam(r_wc, eye);
    const Rigid3 cam_from_world = world_from_cam.Inverse();
    const ProjectionResult proj = ProjectEllipsoid(e, cam_from_world, cam);
    ASSERT_EQ(proj.visibility, EllipsoidVisibility::kVisible) << VisibilityName(proj.visibility);
    std::vector<Eigen::Vector2d> pixels;
    for (const auto& p : e.SampleSurface(20000)) pixels.push_back(cam.ProjectUndistorted(cam_from_world * p));
    double max_radius = 0;
    for (const auto& px : pixels) max_radius = std::max(max_radius, proj.ellipse.NormalisedRadius(px));
    EXPECT_LE(max_radius, 1.0 + 1e-9);   // every surface point projects inside
    EXPECT_GE(max_radius, 0.999);        // and the outline is reached
    const std::vector<Eigen::Vector2d> hull = ConvexHull(pixels);
    for (const auto& h : hull) EXPECT_NEAR(proj.ellipse.NormalisedRadius(h), 1.0, 0.01);
    auto fit = FitEllipse(hull);
    ASSERT_TRUE(fit.has_value());
    EXPECT_LT((fit->center - proj.ellipse.center).norm(), 0.01 * proj.ellipse.a + 0.1);
    EXPECT_NEAR(fit->a, proj.ellipse.a, 0.01 * proj.ellipse.a);
    EXPECT_NEAR(fit->b, proj.ellipse.b, 0.01 * proj.ellipse.a);
    ++checked;
  }
  EXPECT_EQ(checked, 12);
}

TEST(Ellipsoid, VisibilityCases) {
  const PinholeCamera cam = TestCamera();
  Ellipsoid e;
  e.axes = Eigen::Vector3d(0.2, 0.1, 0.1);
  const Rigid3 identity;
  e.center = Eigen::Vector3d(0, 0, 2);
  EXPECT_EQ(ProjectEllipsoid(e, identity, cam).visibility, EllipsoidVisibility::kVisible);
  e.center = Eigen::Vector3d(0, 0, -2);
  EXPECT_EQ(ProjectEllipsoid(e, identity, cam).visibility, EllipsoidVisibility::kBehind);
  e.center = Eigen::Vector3d(0, 0, 0.05);
  EXPECT_EQ(ProjectEllipsoid(e, identity, cam).visibility, EllipsoidVisibility::kTooClose);
  // Centre in front but the ellipsoid straddles the camera plane (camera outside it).
  e.center = Eigen::Vector3d(0.5, 0, 0.15);
  e.axes = Eigen::Vector3d(0.3, 0.1, 0.3);
  EXPECT_EQ(ProjectEllipsoid(e, identity, cam).visibility, EllipsoidVisibility::kNotEllipse);
  e.axes = Eigen::Vector3d(0.2, 0.1, 0.1);
  e.center = Eigen::Vector3d(20, 0, 2);  // far to the right
  EXPECT_EQ(ProjectEllipsoid(e, identity, cam).visibility, EllipsoidVisibility::kOutsideImage);
  // A sphere straight ahead: a circle of radius f r / sqrt(d^2 - r^2).
  e.axes = Eigen::Vector3d(0.3, 0.3, 0.3);
  e.center = Eigen::Vector3d(0, 0, 3);
  PinholeCamera square = cam;
  square.fy = square.fx;
  const ProjectionResult p = ProjectEllipsoid(e, identity, square);
  ASSERT_TRUE(p.visible());
  EXPECT_NEAR(p.ellipse.a, square.fx * 0.3 / std::sqrt(9 - 0.09), 1e-6);
  EXPECT_NEAR(p.ellipse.b, p.ellipse.a, 1e-6);
  EXPECT_NEAR(p.ellipse.center.x(), square.cx, 1e-9);
}

TEST(Ellipsoid, MeshIsClosedWithOutwardWinding) {
  std::mt19937 rng(9);
  for (int trial = 0; trial < 5; ++trial) {
    const Ellipsoid e = RandomEllipsoid(rng);
    std::vector<Eigen::Vector3d> v;
    std::vector<Eigen::Vector3i> t;
    e.Mesh(12, 24, &v, &t);
    EXPECT_EQ(v.size(), size_t(2 + 11 * 24));
    EXPECT_EQ(t.size(), size_t(2 * 24 + 2 * 10 * 24));
    // Closed and consistently oriented: every directed edge appears once, its reverse once.
    std::map<std::pair<int, int>, int> edges;
    for (const auto& tri : t) {
      for (int k = 0; k < 3; ++k) edges[{tri[k], tri[(k + 1) % 3]}]++;
    }
    for (const auto& [edge, count] : edges) {
      EXPECT_EQ(count, 1);
      EXPECT_EQ(edges.count({edge.second, edge.first}), 1u);
    }
    // Outward: signed volume (divergence theorem) positive and close to the ellipsoid's.
    double volume = 0;
    for (const auto& tri : t) {
      const Eigen::Vector3d a = v[tri[0]] - e.center, b = v[tri[1]] - e.center, c = v[tri[2]] - e.center;
      volume += a.dot(b.cross(c)) / 6.0;
      // Each face normal points away from the centre.
      EXPECT_GT((b - a).cross(c - a).dot((a + b + c) / 3.0), 0.0);
    }
    EXPECT_GT(volume, 0.9 * e.Volume());
    EXPECT_LT(volume, e.Volume());
    for (const auto& p : v) EXPECT_NEAR(e.NormalisedRadius(p), 1.0, 1e-9);
  }
}

TEST(Ellipsoid, InsideFractionKnownValues) {
  Ellipsoid big, small;
  big.axes = Eigen::Vector3d(1.0, 1.0, 1.0);
  small.axes = Eigen::Vector3d(0.1, 0.2, 0.1);
  EXPECT_NEAR(EllipsoidInsideFraction(small, big, 20), 1.0, 1e-9);
  // Concentric spheres of radius 1 and 0.5: an eighth of the larger lies in the smaller.
  Ellipsoid half;
  half.axes = Eigen::Vector3d(0.5, 0.5, 0.5);
  EXPECT_NEAR(EllipsoidInsideFraction(big, half, 24), 0.125, 0.01);
  // A sphere cut through its centre by a huge sphere's surface: about half inside.
  Ellipsoid huge;
  huge.axes = Eigen::Vector3d(100.0, 100.0, 100.0);
  Ellipsoid on_surface = half;
  on_surface.center = Eigen::Vector3d(100.0, 0, 0);
  EXPECT_NEAR(EllipsoidInsideFraction(on_surface, huge, 24), 0.5, 0.03);
  small.center = Eigen::Vector3d(3, 0, 0);
  EXPECT_EQ(EllipsoidInsideFraction(small, big), 0.0);
}

TEST(Ellipsoid, IouKnownValues) {
  Ellipsoid a;
  a.axes = Eigen::Vector3d(0.2, 0.2, 0.2);
  Ellipsoid b = a;
  EXPECT_NEAR(EllipsoidIoU(a, b), 1.0, 1e-9);
  b.axes = Eigen::Vector3d(0.1, 0.1, 0.1);
  EXPECT_NEAR(EllipsoidIoU(a, b), 0.125, 0.02);
  b.center = Eigen::Vector3d(1, 0, 0);
  EXPECT_EQ(EllipsoidIoU(a, b), 0.0);
}

// ---------------------------------------------------------------------------------------
// Single-view initialisation from a ray-cast depth image.

// Depth image (camera z) of the first positive hit `hit(origin, direction)` of each pixel's
// world ray (direction with unit camera z, so the ray parameter is the depth), and
// `wall_depth` (a fronto-parallel wall) where the ray misses.
template <class Hit>
cv::Mat RenderHitDepth(const Rigid3& world_from_cam, const PinholeCamera& cam, double wall_depth, const Hit& hit) {
  cv::Mat depth(cam.height, cam.width, CV_32F);
  const Eigen::Vector3d eye = world_from_cam.translation();
  const Eigen::Matrix3d r_wc = world_from_cam.RotationMatrix();
  for (int v = 0; v < cam.height; ++v) {
    for (int u = 0; u < cam.width; ++u) {
      const Eigen::Vector2d ideal = cam.Undistort({double(u), double(v)});
      const Eigen::Vector3d ray_cam((ideal.x() - cam.cx) / cam.fx, (ideal.y() - cam.cy) / cam.fy, 1.0);
      const double t = hit(eye, Eigen::Vector3d(r_wc * ray_cam));
      depth.at<float>(v, u) = float(t > 0 && std::isfinite(t) ? t : wall_depth);
    }
  }
  return depth;
}

// Depth image of `object` in front of a fronto-parallel wall at `wall_depth`.
cv::Mat RenderDepth(const Ellipsoid& object, const Rigid3& world_from_cam, const PinholeCamera& cam, double wall_depth) {
  const Eigen::Matrix3d r_ow = object.rotation.conjugate().toRotationMatrix();
  return RenderHitDepth(world_from_cam, cam, wall_depth, [&](const Eigen::Vector3d& origin, const Eigen::Vector3d& dir) {
    // Unit-sphere frame of the object: |o + t d| = 1.
    const Eigen::Vector3d o = (r_ow * (origin - object.center)).cwiseQuotient(object.axes);
    const Eigen::Vector3d d = (r_ow * dir).cwiseQuotient(object.axes);
    const double qa = d.squaredNorm(), qb = 2 * o.dot(d), qc = o.squaredNorm() - 1;
    const double disc = qb * qb - 4 * qa * qc;
    return disc >= 0 ? (-qb - std::sqrt(disc)) / (2 * qa) : -1.0;
  });
}

TEST(SingleViewInit, RecoversRayCastEllipsoid) {
  // Camera looking horizontally along world +y, world z up.
  Eigen::Matrix3d r_wc;
  r_wc << 1, 0, 0, 0, 0, 1, 0, -1, 0;
  const Rigid3 world_from_cam(r_wc, Eigen::Vector3d(0.3, -0.2, 1.0));
  struct Case {
    PinholeCamera cam;
    Eigen::Vector3d axes;
    double yaw;
    double centre_tol, axis_tol;
  };
  const std::vector<Case> cases = {
      {TestCamera(), {0.10, 0.10, 0.15}, 0.5, 0.02, 0.15},
      {DistortedCamera(), {0.10, 0.10, 0.15}, 0.0, 0.02, 0.15},
      {TestCamera(), {0.14, 0.08, 0.10}, 0.4, 0.05, 0.35},
  };
  for (const Case& c : cases) {
    Ellipsoid truth;
    truth.center = Eigen::Vector3d(0.45, 1.4, 0.85);
    truth.rotation = Eigen::Quaterniond(Eigen::AngleAxisd(c.yaw, Eigen::Vector3d::UnitZ()));
    truth.axes = c.axes;
    const cv::Mat depth = RenderDepth(truth, world_from_cam, c.cam, 3.0);
    // Detection box: bounding box of the distorted outline, padded by 2 px.
    const ProjectionResult proj = ProjectEllipsoid(truth, world_from_cam.Inverse(), c.cam);
    ASSERT_TRUE(proj.visible());
    Box box{1e9, 1e9, -1e9, -1e9};
    for (const auto& p : proj.ellipse.SampleBoundary(200)) {
      const Eigen::Vector2d d = c.cam.Distort(p);
      box = {std::min(box.x1, d.x()), std::min(box.y1, d.y()), std::max(box.x2, d.x()), std::max(box.y2, d.y())};
    }
    box = {box.x1 - 2, box.y1 - 2, box.x2 + 2, box.y2 + 2};
    auto init = InitializeEllipsoidFromDepth(depth, box, c.cam, world_from_cam, Eigen::Vector3d(0, 0, 1));
    ASSERT_TRUE(init.has_value());
    std::cout << "[ single view ] centre error " << 100 * (init->ellipsoid.center - truth.center).norm()
              << " cm, axes " << init->ellipsoid.axes.transpose() << " (truth " << truth.axes.transpose() << "), "
              << init->depth_points << " depth points\n";
    EXPECT_LT((init->ellipsoid.center - truth.center).norm(), c.centre_tol)
        << init->ellipsoid.center.transpose() << " vs " << truth.center.transpose();
    // Object z is world up; the vertical semi-axis is recovered.
    EXPECT_NEAR((init->ellipsoid.rotation * Eigen::Vector3d::UnitZ()).z(), 1.0, 1e-9);
    EXPECT_NEAR(init->ellipsoid.axes.z(), truth.axes.z(), c.axis_tol * truth.axes.z());
    // Volume in the right range.
    EXPECT_NEAR(std::cbrt(init->ellipsoid.Volume() / truth.Volume()), 1.0, c.axis_tol);
    // Without the world up the camera's -y is used: here the same direction.
    auto init_cam_up = InitializeEllipsoidFromDepth(depth, box, c.cam, world_from_cam);
    ASSERT_TRUE(init_cam_up.has_value());
    EXPECT_LT((init_cam_up->ellipsoid.center - init->ellipsoid.center).norm(), 1e-6);
  }
}

// Depth image of a box (centre, rotation, half sizes) in front of a fronto-parallel wall.
cv::Mat RenderBoxDepth(const Ellipsoid& box, const Rigid3& world_from_cam, const PinholeCamera& cam,
                       double wall_depth) {
  const Eigen::Matrix3d r_ow = box.rotation.conjugate().toRotationMatrix();
  return RenderHitDepth(world_from_cam, cam, wall_depth, [&](const Eigen::Vector3d& origin, const Eigen::Vector3d& dir) {
    const Eigen::Vector3d o = r_ow * (origin - box.center), d = r_ow * dir;
    double t_near = -1e300, t_far = 1e300;  // slab test
    for (int k = 0; k < 3; ++k) {
      if (std::abs(d(k)) < 1e-12) {
        if (std::abs(o(k)) > box.axes(k)) return -1.0;
        continue;
      }
      double t1 = (-box.axes(k) - o(k)) / d(k), t2 = (box.axes(k) - o(k)) / d(k);
      if (t1 > t2) std::swap(t1, t2);
      t_near = std::max(t_near, t1);
      t_far = std::min(t_far, t2);
    }
    return t_near <= t_far ? t_near : -1.0;
  });
}

TEST(SingleViewInit, FlatSurfacesGiveSlabs) {
  // A monitor standing upright, turned 0.35 rad, and a book lying on a table seen from
  // above at 45 degrees: the visible face is planar, so the object is a slab whose thin
  // semi-axis is along the face normal, not the smaller lateral extent.
  const PinholeCamera cam = TestCamera();
  struct Case {
    Rigid3 world_from_cam;
    Eigen::Vector3d half_size;  // object x, y, z
    double yaw;
    int thin;                   // object axis of the slab's normal
  };
  Eigen::Matrix3d level;  // camera looking along world +y, world z up
  level << 1, 0, 0, 0, 0, 1, 0, -1, 0;
  const Eigen::Matrix3d down = level * Eigen::AngleAxisd(-0.25 * kPi, Eigen::Vector3d::UnitX()).toRotationMatrix();
  const std::vector<Case> cases = {
      {Rigid3(level, Eigen::Vector3d(0.45, 0.2, 0.9)), {0.30, 0.03, 0.20}, 0.35, 1},
      {Rigid3(down, Eigen::Vector3d(0.45, 0.6, 1.55)), {0.11, 0.075, 0.02}, 0.3, 2},
  };
  for (const Case& c : cases) {
    Ellipsoid truth;  // the box's centre, rotation and half sizes
    truth.center = Eigen::Vector3d(0.45, 1.4, 0.85);
    truth.rotation = Eigen::Quaterniond(Eigen::AngleAxisd(c.yaw, Eigen::Vector3d::UnitZ()));
    truth.axes = c.half_size;
    const cv::Mat depth = RenderBoxDepth(truth, c.world_from_cam, cam, 4.0);
    // Detection box: bounding box of the projected corners, padded by 2 px.
    Box box{1e9, 1e9, -1e9, -1e9};
    const Rigid3 cam_from_world = c.world_from_cam.Inverse();
    for (int corner = 0; corner < 8; ++corner) {
      const Eigen::Vector3d local((corner & 1 ? 1 : -1) * c.half_size.x(), (corner & 2 ? 1 : -1) * c.half_size.y(),
                                  (corner & 4 ? 1 : -1) * c.half_size.z());
      const Eigen::Vector2d px = cam.Project(cam_from_world * (truth.center + truth.rotation * local));
      box = {std::min(box.x1, px.x()), std::min(box.y1, px.y()), std::max(box.x2, px.x()), std::max(box.y2, px.y())};
    }
    box = {box.x1 - 2, box.y1 - 2, box.x2 + 2, box.y2 + 2};
    auto init = InitializeEllipsoidFromDepth(depth, box, cam, c.world_from_cam, Eigen::Vector3d(0, 0, 1));
    ASSERT_TRUE(init.has_value());
    const Ellipsoid& e = init->ellipsoid;
    std::cout << "[ slab ] centre error " << 100 * (e.center - truth.center).norm() << " cm, axes "
              << e.axes.transpose() << " (box half sizes " << c.half_size.transpose() << ")\n";
    // The thin axis points along the face normal (the truth's axis `thin`).
    const Eigen::Vector3d normal = truth.rotation * Eigen::Vector3d::Unit(c.thin);
    int thin = 0;
    e.axes.minCoeff(&thin);
    EXPECT_GT(std::abs((e.rotation * Eigen::Vector3d::Unit(thin)).dot(normal)), 0.97);
    EXPECT_LT(e.axes(thin), 0.06);
    // In-plane extents within 25% of the box's half sizes, centre within 2.5 cm.
    std::vector<double> got, want;
    for (int k = 0; k < 3; ++k) {
      if (k != thin) got.push_back(e.axes(k));
      if (k != c.thin) want.push_back(c.half_size(k));
    }
    std::sort(got.begin(), got.end());
    std::sort(want.begin(), want.end());
    for (size_t k = 0; k < 2; ++k) EXPECT_NEAR(got[k], want[k], 0.25 * want[k]) << k;
    EXPECT_LT((e.center - truth.center).norm(), 0.025);
  }
}

TEST(SingleViewInit, FailsWithoutDepth) {
  const PinholeCamera cam = TestCamera();
  cv::Mat empty_depth(cam.height, cam.width, CV_32F, cv::Scalar(0));
  EXPECT_FALSE(InitializeEllipsoidFromDepth(empty_depth, {100, 100, 200, 200}, cam, Rigid3()).has_value());
  cv::Mat nan_depth(cam.height, cam.width, CV_32F, cv::Scalar(std::nanf("")));
  EXPECT_FALSE(InitializeEllipsoidFromDepth(nan_depth, {100, 100, 200, 200}, cam, Rigid3()).has_value());
  cv::Mat depth(cam.height, cam.width, CV_32F, cv::Scalar(2.0));
  // A box outside the image.
  EXPECT_FALSE(InitializeEllipsoidFromDepth(depth, {700, 100, 800, 200}, cam, Rigid3()).has_value());
  // A flat wall still gives a finite object (thin in depth is not observable; it is clamped).
  auto flat = InitializeEllipsoidFromDepth(depth, {100, 100, 200, 200}, cam, Rigid3());
  ASSERT_TRUE(flat.has_value());
  EXPECT_TRUE(flat->ellipsoid.IsFinite());
  EXPECT_GT(flat->ellipsoid.axes.minCoeff(), 0.0);
}

}  // namespace
}  // namespace voom
