#pragma once
// Image ellipses and boxes: the observation side of the object landmarks.
//
// An ellipse has a centre c, semi-axes a >= b > 0 and the angle theta of its a-axis,
// measured from +u towards +v (image y points down, so this is clockwise on screen,
// as OpenCV's RotatedRect angle). With R = R(theta):
//   points:        (x - c)^T R diag(1/a^2, 1/b^2) R^T (x - c) = 1
//   dual conic:    C* = H diag(a^2, b^2, -1) H^T,  H = [R c; 0 1]   (lines l with l^T C* l = 0)
//                  normalised by C*_22 = 1:  C* = [c c^T - Sigma, c; c^T, 1]
//   point conic:   C = H^-T diag(1/a^2, 1/b^2, -1) H^-1  (proportional to inverse of C*)
//   Gaussian:      N(c, Sigma), Sigma = R diag(a^2, b^2) R^T
#include <array>
#include <optional>
#include <vector>

#include <Eigen/Core>

#include "voom/core/camera.h"

namespace voom {

struct Detection;

// Axis-aligned box [x1, x2] x [y1, y2] in pixels.
struct Box {
  double x1 = 0, y1 = 0, x2 = 0, y2 = 0;

  double Width() const { return x2 - x1; }
  double Height() const { return y2 - y1; }
  // Zero for an empty or inverted box.
  double Area() const;
  Eigen::Vector2d Center() const { return {0.5 * (x1 + x2), 0.5 * (y1 + y2)}; }
  bool Contains(const Eigen::Vector2d& p) const {
    return p.x() >= x1 && p.x() <= x2 && p.y() >= y1 && p.y() <= y2;
  }
  bool IsFinite() const;
  static Box Intersection(const Box& a, const Box& b);
};

// Exact intersection over union of two boxes; 0 when either is empty.
double BoxIoU(const Box& a, const Box& b);

struct Ellipse {
  Eigen::Vector2d center = Eigen::Vector2d::Zero();
  double a = 1, b = 1;  // semi-axes, a >= b
  double angle = 0;     // radians, of the a-axis, normalised to (-pi/2, pi/2]

  // Any semi-axes and angle: reordered so a >= b, angle normalised.
  static Ellipse FromAxes(const Eigen::Vector2d& center, double semi_axis_1, double semi_axis_2,
                          double angle_of_axis_1);
  // VOOM JSON / OpenCV fitEllipse: [cx, cy, w, h, theta], w and h FULL axis lengths,
  // w along the direction theta (radians). (Model M2.)
  static Ellipse FromVoom(double cx, double cy, double w, double h, double theta);
  // Back to [cx, cy, w, h, theta] (w = 2a along theta).
  std::array<double, 5> ToVoom() const { return {center.x(), center.y(), 2.0 * a, 2.0 * b, angle}; }
  // The axis-aligned ellipse inscribed in a box (model M1).
  static Ellipse InscribedInBox(const Box& box);
  // Ellipse from a dual conic (any scale, any sign). Empty when it is not a real,
  // non-degenerate ellipse (C*_22 ~ 0: a parabola/hyperbola; Sigma not positive definite).
  static std::optional<Ellipse> FromDualConic(const Eigen::Matrix3d& dual_conic);
  // From a point conic (any scale).
  static std::optional<Ellipse> FromConic(const Eigen::Matrix3d& conic);
  // From a 2D Gaussian covariance (eigen-decomposition of Sigma).
  static std::optional<Ellipse> FromGaussian(const Eigen::Vector2d& mean, const Eigen::Matrix2d& covariance);

  Eigen::Matrix2d Rotation() const;
  // Normalised so that C*_22 = 1.
  Eigen::Matrix3d DualConic() const;
  // C = H^-T diag(1/a^2, 1/b^2, -1) H^-1: negative inside, zero on the boundary.
  Eigen::Matrix3d Conic() const;
  Eigen::Matrix2d Covariance() const;
  // Tight axis-aligned box: c +- sqrt(diag(Sigma)).
  Box BoundingBox() const;
  double Area() const;
  bool IsFinite() const;
  // Point on the boundary at parameter t: c + R (a cos t, b sin t).
  Eigen::Vector2d BoundaryPoint(double t) const;
  std::vector<Eigen::Vector2d> SampleBoundary(int count) const;
  // Mahalanobis-like radius: 1 on the boundary, < 1 inside.
  double NormalisedRadius(const Eigen::Vector2d& p) const;
};

// Intersection over union of two ellipses, by clipping their inscribed regular
// `vertices`-gons (convex polygon intersection; deterministic, relative error
// ~ (pi/vertices)^2).
double EllipseIoU(const Ellipse& e1, const Ellipse& e2, int vertices = 128);

// Direct least-squares ellipse fit (Fitzgibbon et al., in Halir & Flusser's numerically
// stable form) on points normalised to zero mean and unit spread. Needs >= 5 points in
// general position; empty otherwise.
std::optional<Ellipse> FitEllipse(const std::vector<Eigen::Vector2d>& points);

// A detection ellipse is measured in the distorted image; the projection model is the
// undistorted pinhole. Samples the boundary, undistorts the points and refits. Identity
// without distortion. Falls back to moving the centre only if the refit fails.
Ellipse UndistortEllipse(const Ellipse& ellipse, const PinholeCamera& camera, int samples = 48);
// The box of a distorted-image box's undistorted boundary (sampled along its edges).
Box UndistortBox(const Box& box, const PinholeCamera& camera, int samples_per_edge = 8);

}  // namespace voom
