#pragma once
// Object-map evaluation: 3D IoU between ellipsoids, optimal one-to-one matching of
// estimated to ground-truth objects, and the summary `voom eval --objects` prints.
// Namespace voom::eval: the objects module has its own voom::Ellipsoid (dual quadric,
// projection) and a coarse voom::EllipsoidIoU for association; this evaluation module
// stays independent of it (no Ceres) and uses a finer, exactly symmetric IoU.
#include <cstddef>
#include <utility>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "voom/io/object_file.h"

namespace voom::eval {

// Solid ellipsoid {x : |diag(1/axes) R^T (x - center)| <= 1}, R = world_from_object.
struct Ellipsoid {
  Eigen::Vector3d center = Eigen::Vector3d::Zero();
  Eigen::Vector3d axes = Eigen::Vector3d::Ones();  // semi-axes along the object's x, y, z
  Eigen::Quaterniond rotation = Eigen::Quaterniond::Identity();

  bool Contains(const Eigen::Vector3d& x_world) const;
  double Volume() const;  // 4/3 pi a b c
  // Radius of the smallest centred sphere containing it (the largest semi-axis).
  double BoundingRadius() const { return axes.maxCoeff(); }
};

// A box (half-extents = axes) is compared as its inscribed ellipsoid, which has the same
// centre, rotation and semi-axes; an ellipsoid is itself.
Ellipsoid EllipsoidOf(const ObjectRecord& object);

// Default resolution of EllipsoidIoU: 48^3 cell centres of the cube around the unit
// ball, of which ~57,900 fall inside it: ~0.4 ms per pair, IoU within 2e-3 of the closed
// form on overlapping spheres (measured max 1.7e-3).
constexpr int kDefaultIoUSamplesPerAxis = 48;

// Volume of the intersection A n B. Deterministic: the smaller ellipsoid S is sampled at
// the centres of a regular samples_per_axis^3 grid of the cube [-1, 1]^3 restricted to the
// unit ball, mapped to S by x = c + R diag(axes) u, and |A n B| = |S| * (fraction of those
// points inside the other ellipsoid). Equal volumes average both directions so the result
// is exactly symmetric. Exact (up to rounding) when one ellipsoid contains the other's
// samples, 0 when the bounding spheres are disjoint.
double EllipsoidIntersectionVolume(const Ellipsoid& a, const Ellipsoid& b,
                                   int samples_per_axis = kDefaultIoUSamplesPerAxis);
// |A n B| / (|A| + |B| - |A n B|), in [0, 1].
double EllipsoidIoU(const Ellipsoid& a, const Ellipsoid& b, int samples_per_axis = kDefaultIoUSamplesPerAxis);

// Optimal assignment (Hungarian / Kuhn-Munkres with potentials, O(n^2 m)) maximising the
// sum of weights[row, col] over one-to-one pairs. Only pairs with weight > min_weight may be
// matched; the result is sorted by row. Any rectangular shape.
std::vector<std::pair<size_t, size_t>> MaxWeightMatching(const Eigen::MatrixXd& weights, double min_weight);

struct ObjectEvalOptions {
  // A match needs IoU > min_iou; 0 means any overlap.
  double min_iou = 0.0;
  // Only objects of the same category may be matched (off: category agreement is reported).
  bool same_category = false;
  int iou_samples_per_axis = kDefaultIoUSamplesPerAxis;
};

struct ObjectMatch {
  size_t gt_index = 0, est_index = 0;  // indices into the input lists
  int gt_id = 0, est_id = 0;
  int gt_category = 0, est_category = 0;
  double iou = 0;
  double center_error = 0;  // |c_est - c_gt| (m)
};

struct CategoryCounts {
  int category = 0;
  size_t gt = 0, est = 0;
  size_t matched = 0;           // matches whose ground truth has this category
  size_t matched_same_class = 0;  // ... and whose estimate has it too
};

struct ObjectEvalResult {
  ObjectEvalOptions options;
  size_t gt_count = 0, est_count = 0;
  std::vector<ObjectMatch> matches;  // sorted by ground-truth index
  size_t same_category_matches = 0;  // matches whose categories agree
  double mean_center_error = 0;      // over matches (0 when none)
  double mean_iou = 0;               // over matches (0 when none)
  double precision = 0;              // matched / est_count (0 when no estimate)
  double recall = 0;                 // matched / gt_count (0 when no ground truth)
  std::vector<CategoryCounts> per_category;  // categories present in either list, ascending
};

// Matches estimated objects to ground-truth objects one-to-one, maximising the summed 3D
// IoU (Hungarian), and summarises. Either list may be empty.
ObjectEvalResult EvaluateObjects(const std::vector<ObjectRecord>& groundtruth,
                                 const std::vector<ObjectRecord>& estimated, const ObjectEvalOptions& options = {});

}  // namespace voom::eval
