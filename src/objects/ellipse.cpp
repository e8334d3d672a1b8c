#include "voom/objects/ellipse.h"

#include <algorithm>
#include <cmath>

#include <Eigen/Dense>
#include <Eigen/Eigenvalues>

namespace voom {

namespace {

constexpr double kPi = 3.14159265358979323846;

double NormaliseAxisAngle(double angle) {
  // An axis direction is defined modulo pi: map to (-pi/2, pi/2].
  double t = std::fmod(angle, kPi);
  if (t <= -kPi / 2) t += kPi;
  if (t > kPi / 2) t -= kPi;
  return t;
}

using Polygon = std::vector<Eigen::Vector2d>;

double Cross(const Eigen::Vector2d& a, const Eigen::Vector2d& b) { return a.x() * b.y() - a.y() * b.x(); }

double PolygonArea(const Polygon& p) {
  double area = 0;
  for (size_t i = 0; i < p.size(); ++i) area += Cross(p[i], p[(i + 1) % p.size()]);
  return 0.5 * std::abs(area);
}

// Sutherland-Hodgman: clips `subject` by the convex counter-clockwise polygon `clip`.
Polygon ClipConvex(const Polygon& subject, const Polygon& clip) {
  Polygon output = subject;
  for (size_t i = 0; i < clip.size() && !output.empty(); ++i) {
    const Eigen::Vector2d& e0 = clip[i];
    const Eigen::Vector2d& e1 = clip[(i + 1) % clip.size()];
    const Eigen::Vector2d edge = e1 - e0;
    auto side = [&](const Eigen::Vector2d& p) { return Cross(edge, p - e0); };  // >= 0 inside
    Polygon input;
    input.swap(output);
    for (size_t j = 0; j < input.size(); ++j) {
      const Eigen::Vector2d& p = input[j];
      const Eigen::Vector2d& q = input[(j + 1) % input.size()];
      const double sp = side(p), sq = side(q);
      if (sp >= 0) output.push_back(p);
      if ((sp >= 0) != (sq >= 0)) {
        const double t = sp / (sp - sq);
        output.push_back(p + t * (q - p));
      }
    }
  }
  return output;
}

Polygon EllipsePolygon(const Ellipse& e, int vertices) {
  // Counter-clockwise in a right-handed (u, v) frame; the orientation only has to be
  // consistent between the two polygons.
  Polygon p;
  p.reserve(vertices);
  for (int i = 0; i < vertices; ++i) p.push_back(e.BoundaryPoint(2.0 * kPi * i / vertices));
  return p;
}

}  // namespace

double Box::Area() const {
  const double w = x2 - x1, h = y2 - y1;
  return (w > 0 && h > 0) ? w * h : 0.0;
}

bool Box::IsFinite() const {
  return std::isfinite(x1) && std::isfinite(y1) && std::isfinite(x2) && std::isfinite(y2);
}

Box Box::Intersection(const Box& a, const Box& b) {
  return {std::max(a.x1, b.x1), std::max(a.y1, b.y1), std::min(a.x2, b.x2), std::min(a.y2, b.y2)};
}

double BoxIoU(const Box& a, const Box& b) {
  const double inter = Box::Intersection(a, b).Area();
  if (inter <= 0) return 0.0;
  const double uni = a.Area() + b.Area() - inter;
  return uni > 0 ? inter / uni : 0.0;
}

Ellipse Ellipse::FromAxes(const Eigen::Vector2d& center, double s1, double s2, double angle1) {
  Ellipse e;
  e.center = center;
  if (s1 >= s2) {
    e.a = s1;
    e.b = s2;
    e.angle = NormaliseAxisAngle(angle1);
  } else {
    e.a = s2;
    e.b = s1;
    e.angle = NormaliseAxisAngle(angle1 + kPi / 2);
  }
  return e;
}

Ellipse Ellipse::FromVoom(double cx, double cy, double w, double h, double theta) {
  return FromAxes({cx, cy}, 0.5 * w, 0.5 * h, theta);
}

Ellipse Ellipse::InscribedInBox(const Box& box) {
  return FromAxes(box.Center(), 0.5 * box.Width(), 0.5 * box.Height(), 0.0);
}

std::optional<Ellipse> Ellipse::FromGaussian(const Eigen::Vector2d& mean, const Eigen::Matrix2d& covariance) {
  if (!mean.allFinite() || !covariance.allFinite()) return std::nullopt;
  const Eigen::Matrix2d sym = 0.5 * (covariance + covariance.transpose());
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> solver(sym);
  const Eigen::Vector2d values = solver.eigenvalues();  // ascending
  if (!(values(1) > 0) || !(values(0) > 1e-12 * values(1))) return std::nullopt;
  const Eigen::Vector2d major = solver.eigenvectors().col(1);
  Ellipse e;
  e.center = mean;
  e.a = std::sqrt(values(1));
  e.b = std::sqrt(values(0));
  e.angle = NormaliseAxisAngle(std::atan2(major.y(), major.x()));
  return e;
}

std::optional<Ellipse> Ellipse::FromDualConic(const Eigen::Matrix3d& dual_conic) {
  // C* / C*_22 = [c c^T - Sigma, c; c^T, 1]  =>  c = N[0:2, 2], Sigma = c c^T - N[0:2, 0:2].
  if (!dual_conic.allFinite()) return std::nullopt;
  const double scale = dual_conic(2, 2);
  if (!(std::abs(scale) > 1e-15 * dual_conic.norm())) return std::nullopt;
  const Eigen::Matrix3d n = dual_conic / scale;
  const Eigen::Vector2d c = 0.5 * (n.block<2, 1>(0, 2) + n.block<1, 2>(2, 0).transpose());
  const Eigen::Matrix2d sigma = c * c.transpose() - n.topLeftCorner<2, 2>();
  return FromGaussian(c, sigma);
}

std::optional<Ellipse> Ellipse::FromConic(const Eigen::Matrix3d& conic) {
  // The dual of a non-degenerate conic is its inverse (up to scale).
  if (!conic.allFinite()) return std::nullopt;
  const Eigen::Matrix3d sym = 0.5 * (conic + conic.transpose());
  Eigen::FullPivLU<Eigen::Matrix3d> lu(sym);
  if (!lu.isInvertible()) return std::nullopt;
  return FromDualConic(lu.inverse());
}

Eigen::Matrix2d Ellipse::Rotation() const {
  const double c = std::cos(angle), s = std::sin(angle);
  Eigen::Matrix2d r;
  r << c, -s, s, c;
  return r;
}

Eigen::Matrix2d Ellipse::Covariance() const {
  const Eigen::Matrix2d r = Rotation();
  return r * Eigen::Vector2d(a * a, b * b).asDiagonal() * r.transpose();
}

Eigen::Matrix3d Ellipse::DualConic() const {
  Eigen::Matrix3d n;
  n.topLeftCorner<2, 2>() = center * center.transpose() - Covariance();
  n.block<2, 1>(0, 2) = center;
  n.block<1, 2>(2, 0) = center.transpose();
  n(2, 2) = 1.0;
  return n;
}

Eigen::Matrix3d Ellipse::Conic() const {
  // C = H^-T diag(1/a^2, 1/b^2, -1) H^-1 with H^-1 = [R^T, -R^T c; 0 1]:
  // C = [A, -A c; -c^T A, c^T A c - 1], A = R diag(1/a^2, 1/b^2) R^T.
  const Eigen::Matrix2d r = Rotation();
  const Eigen::Matrix2d inv = r * Eigen::Vector2d(1.0 / (a * a), 1.0 / (b * b)).asDiagonal() * r.transpose();
  Eigen::Matrix3d c;
  c.topLeftCorner<2, 2>() = inv;
  c.block<2, 1>(0, 2) = -inv * center;
  c.block<1, 2>(2, 0) = -(inv * center).transpose();
  c(2, 2) = center.dot(inv * center) - 1.0;
  return c;
}

Box Ellipse::BoundingBox() const {
  // Tangent lines u = const satisfy l^T C* l = 0 with l = (1, 0, -u): u = c_u +- sqrt(Sigma_uu).
  const Eigen::Matrix2d s = Covariance();
  const double hu = std::sqrt(std::max(0.0, s(0, 0))), hv = std::sqrt(std::max(0.0, s(1, 1)));
  return {center.x() - hu, center.y() - hv, center.x() + hu, center.y() + hv};
}

double Ellipse::Area() const { return kPi * a * b; }

bool Ellipse::IsFinite() const {
  return center.allFinite() && std::isfinite(a) && std::isfinite(b) && std::isfinite(angle);
}

Eigen::Vector2d Ellipse::BoundaryPoint(double t) const {
  return center + Rotation() * Eigen::Vector2d(a * std::cos(t), b * std::sin(t));
}

std::vector<Eigen::Vector2d> Ellipse::SampleBoundary(int count) const {
  std::vector<Eigen::Vector2d> points;
  points.reserve(std::max(0, count));
  for (int i = 0; i < count; ++i) points.push_back(BoundaryPoint(2.0 * kPi * i / count));
  return points;
}

double Ellipse::NormalisedRadius(const Eigen::Vector2d& p) const {
  const Eigen::Vector2d local = Rotation().transpose() * (p - center);
  return std::sqrt((local.x() / a) * (local.x() / a) + (local.y() / b) * (local.y() / b));
}

double EllipseIoU(const Ellipse& e1, const Ellipse& e2, int vertices) {
  if (!e1.IsFinite() || !e2.IsFinite() || !(e1.b > 0) || !(e2.b > 0)) return 0.0;
  vertices = std::max(8, vertices);
  // Cheap rejection: disjoint bounding boxes.
  if (Box::Intersection(e1.BoundingBox(), e2.BoundingBox()).Area() <= 0) return 0.0;
  const Polygon p1 = EllipsePolygon(e1, vertices), p2 = EllipsePolygon(e2, vertices);
  const double inter = PolygonArea(ClipConvex(p1, p2));
  const double uni = PolygonArea(p1) + PolygonArea(p2) - inter;
  return uni > 0 ? std::clamp(inter / uni, 0.0, 1.0) : 0.0;
}

std::optional<Ellipse> FitEllipse(const std::vector<Eigen::Vector2d>& points) {
  if (points.size() < 5) return std::nullopt;
  // Normalise: zero mean, unit RMS distance (conditioning of the scatter matrices).
  Eigen::Vector2d mean = Eigen::Vector2d::Zero();
  for (const auto& p : points) mean += p;
  mean /= double(points.size());
  double spread = 0;
  for (const auto& p : points) spread += (p - mean).squaredNorm();
  spread = std::sqrt(spread / double(points.size()));
  if (!(spread > 0) || !std::isfinite(spread)) return std::nullopt;

  // Halir & Flusser: conic a^T [x^2, xy, y^2, x, y, 1] = 0 minimising the algebraic
  // distance subject to 4 a0 a2 - a1^2 = 1 (ellipse-specific constraint).
  Eigen::Matrix3d s1 = Eigen::Matrix3d::Zero(), s2 = Eigen::Matrix3d::Zero(), s3 = Eigen::Matrix3d::Zero();
  for (const auto& p : points) {
    const Eigen::Vector2d q = (p - mean) / spread;
    const Eigen::Vector3d d1(q.x() * q.x(), q.x() * q.y(), q.y() * q.y());
    const Eigen::Vector3d d2(q.x(), q.y(), 1.0);
    s1 += d1 * d1.transpose();
    s2 += d1 * d2.transpose();
    s3 += d2 * d2.transpose();
  }
  Eigen::FullPivLU<Eigen::Matrix3d> lu3(s3);
  if (!lu3.isInvertible()) return std::nullopt;
  const Eigen::Matrix3d t = -lu3.inverse() * s2.transpose();
  const Eigen::Matrix3d m = s1 + s2 * t;
  // Premultiply by C1^-1, C1 = [0 0 2; 0 -1 0; 2 0 0].
  Eigen::Matrix3d reduced;
  reduced.row(0) = m.row(2) / 2.0;
  reduced.row(1) = -m.row(1);
  reduced.row(2) = m.row(0) / 2.0;
  Eigen::EigenSolver<Eigen::Matrix3d> solver(reduced);
  if (solver.info() != Eigen::Success) return std::nullopt;
  int best = -1;
  double best_value = 0;
  for (int i = 0; i < 3; ++i) {
    const Eigen::Vector3d v = solver.eigenvectors().col(i).real();
    const double constraint = 4.0 * v(0) * v(2) - v(1) * v(1);
    if (constraint > best_value) {
      best_value = constraint;
      best = i;
    }
  }
  if (best < 0) return std::nullopt;
  const Eigen::Vector3d a1 = solver.eigenvectors().col(best).real();
  const Eigen::Vector3d a2 = t * a1;
  // Conic in normalised coordinates q = (p - mean) / spread.
  Eigen::Matrix3d cq;
  cq << a1(0), a1(1) / 2, a2(0) / 2, a1(1) / 2, a1(2), a2(1) / 2, a2(0) / 2, a2(1) / 2, a2(2);
  // q = S p with S = [1/s, 0, -mx/s; 0, 1/s, -my/s; 0 0 1]  =>  C_p = S^T C_q S.
  Eigen::Matrix3d s = Eigen::Matrix3d::Identity();
  s(0, 0) = s(1, 1) = 1.0 / spread;
  s(0, 2) = -mean.x() / spread;
  s(1, 2) = -mean.y() / spread;
  return Ellipse::FromConic(s.transpose() * cq * s);
}

Ellipse UndistortEllipse(const Ellipse& ellipse, const PinholeCamera& camera, int samples) {
  if (!camera.HasDistortion()) return ellipse;
  std::vector<Eigen::Vector2d> boundary = ellipse.SampleBoundary(std::max(8, samples));
  for (auto& p : boundary) p = camera.Undistort(p);
  if (auto fitted = FitEllipse(boundary)) return *fitted;
  Ellipse moved = ellipse;
  moved.center = camera.Undistort(ellipse.center);
  return moved;
}

Box UndistortBox(const Box& box, const PinholeCamera& camera, int samples_per_edge) {
  if (!camera.HasDistortion()) return box;
  Box out{1e300, 1e300, -1e300, -1e300};
  const int n = std::max(2, samples_per_edge);
  for (int i = 0; i <= n; ++i) {
    const double f = double(i) / n;
    const double u = box.x1 + f * box.Width(), v = box.y1 + f * box.Height();
    for (const Eigen::Vector2d& p : {Eigen::Vector2d(u, box.y1), Eigen::Vector2d(u, box.y2),
                                     Eigen::Vector2d(box.x1, v), Eigen::Vector2d(box.x2, v)}) {
      const Eigen::Vector2d q = camera.Undistort(p);
      out.x1 = std::min(out.x1, q.x());
      out.y1 = std::min(out.y1, q.y());
      out.x2 = std::max(out.x2, q.x());
      out.y2 = std::max(out.y2, q.y());
    }
  }
  return out;
}

}  // namespace voom
