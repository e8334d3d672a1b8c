#include "voom/eval/object_eval.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <stdexcept>

namespace voom::eval {

bool Ellipsoid::Contains(const Eigen::Vector3d& x_world) const {
  const Eigen::Vector3d local = rotation.conjugate() * (x_world - center);
  return local.cwiseQuotient(axes).squaredNorm() <= 1.0;
}

double Ellipsoid::Volume() const { return 4.0 / 3.0 * M_PI * axes.x() * axes.y() * axes.z(); }

Ellipsoid EllipsoidOf(const ObjectRecord& object) {
  Ellipsoid e;
  e.center = object.center;
  e.axes = object.axes;
  e.rotation = object.rotation.normalized();
  return e;
}

namespace {

// Fraction of the grid samples of `sampled` that fall inside `other`. With u a grid point
// of the unit ball, the sample is x = c_s + R_s diag(a_s) u and it lies in `other` when
// |diag(1/a_o) R_o^T (x - c_o)| <= 1, i.e. |A u + b| <= 1 with the A, b below.
double InsideFraction(const Ellipsoid& sampled, const Ellipsoid& other, int n) {
  const Eigen::Matrix3d other_from_world =
      other.axes.cwiseInverse().asDiagonal() * other.rotation.conjugate().toRotationMatrix();
  const Eigen::Matrix3d a =
      other_from_world * sampled.rotation.toRotationMatrix() * sampled.axes.asDiagonal();
  const Eigen::Vector3d b = other_from_world * (sampled.center - other.center);
  size_t total = 0, inside = 0;
  const double step = 2.0 / n;
  for (int i = 0; i < n; ++i) {
    const double ux = -1.0 + (i + 0.5) * step;
    for (int j = 0; j < n; ++j) {
      const double uy = -1.0 + (j + 0.5) * step;
      const double rxy = ux * ux + uy * uy;
      if (rxy > 1.0) continue;
      const Eigen::Vector3d partial = b + a.col(0) * ux + a.col(1) * uy;
      for (int k = 0; k < n; ++k) {
        const double uz = -1.0 + (k + 0.5) * step;
        if (rxy + uz * uz > 1.0) continue;
        ++total;
        if ((partial + a.col(2) * uz).squaredNorm() <= 1.0) ++inside;
      }
    }
  }
  return total ? static_cast<double>(inside) / static_cast<double>(total) : 0.0;
}

}  // namespace

double EllipsoidIntersectionVolume(const Ellipsoid& a, const Ellipsoid& b, int samples_per_axis) {
  if (samples_per_axis < 2) throw std::invalid_argument("EllipsoidIntersectionVolume: samples_per_axis < 2");
  if ((a.center - b.center).norm() > a.BoundingRadius() + b.BoundingRadius()) return 0.0;
  const double va = a.Volume(), vb = b.Volume();
  // Sampling the smaller one gives the better relative accuracy of the intersection.
  if (std::abs(va - vb) <= 1e-12 * std::max(va, vb)) {
    return 0.5 * (va * InsideFraction(a, b, samples_per_axis) + vb * InsideFraction(b, a, samples_per_axis));
  }
  return va < vb ? va * InsideFraction(a, b, samples_per_axis) : vb * InsideFraction(b, a, samples_per_axis);
}

double EllipsoidIoU(const Ellipsoid& a, const Ellipsoid& b, int samples_per_axis) {
  const double inter = EllipsoidIntersectionVolume(a, b, samples_per_axis);
  if (inter <= 0) return 0.0;
  const double uni = a.Volume() + b.Volume() - inter;
  return uni > 0 ? std::min(1.0, std::max(0.0, inter / uni)) : 0.0;
}

std::vector<std::pair<size_t, size_t>> MaxWeightMatching(const Eigen::MatrixXd& weights, double min_weight) {
  const bool transposed = weights.rows() > weights.cols();
  const Eigen::MatrixXd w = transposed ? Eigen::MatrixXd(weights.transpose()) : weights;
  const int n = static_cast<int>(w.rows()), m = static_cast<int>(w.cols());  // n <= m
  std::vector<std::pair<size_t, size_t>> out;
  if (n == 0) return out;
  // Minimum-cost assignment of every row to a distinct column with cost -w for allowed
  // pairs and 0 for forbidden ones: a forbidden assignment is then worth the same as
  // leaving the row unmatched, so dropping those afterwards gives the maximum-weight
  // matching over allowed pairs. Potentials u (rows), v (columns); 1-based, column 0 is
  // the virtual start of each augmenting path.
  auto cost = [&](int i, int j) { return w(i - 1, j - 1) > min_weight ? -w(i - 1, j - 1) : 0.0; };
  const double inf = std::numeric_limits<double>::infinity();
  std::vector<double> u(n + 1, 0.0), v(m + 1, 0.0);
  std::vector<int> row_of_col(m + 1, 0), way(m + 1, 0);
  for (int i = 1; i <= n; ++i) {
    row_of_col[0] = i;
    int j0 = 0;
    std::vector<double> min_v(m + 1, inf);
    std::vector<char> used(m + 1, 0);
    do {
      used[j0] = 1;
      const int i0 = row_of_col[j0];
      double delta = inf;
      int j1 = 0;
      for (int j = 1; j <= m; ++j) {
        if (used[j]) continue;
        const double reduced = cost(i0, j) - u[i0] - v[j];
        if (reduced < min_v[j]) {
          min_v[j] = reduced;
          way[j] = j0;
        }
        if (min_v[j] < delta) {
          delta = min_v[j];
          j1 = j;
        }
      }
      for (int j = 0; j <= m; ++j) {
        if (used[j]) {
          u[row_of_col[j]] += delta;
          v[j] -= delta;
        } else {
          min_v[j] -= delta;
        }
      }
      j0 = j1;
    } while (row_of_col[j0] != 0);
    do {
      const int j1 = way[j0];
      row_of_col[j0] = row_of_col[j1];
      j0 = j1;
    } while (j0 != 0);
  }
  for (int j = 1; j <= m; ++j) {
    const int i = row_of_col[j];
    if (i == 0 || !(w(i - 1, j - 1) > min_weight)) continue;
    if (transposed) {
      out.emplace_back(static_cast<size_t>(j - 1), static_cast<size_t>(i - 1));
    } else {
      out.emplace_back(static_cast<size_t>(i - 1), static_cast<size_t>(j - 1));
    }
  }
  std::sort(out.begin(), out.end());
  return out;
}

ObjectEvalResult EvaluateObjects(const std::vector<ObjectRecord>& groundtruth,
                                 const std::vector<ObjectRecord>& estimated, const ObjectEvalOptions& options) {
  ObjectEvalResult result;
  result.options = options;
  result.gt_count = groundtruth.size();
  result.est_count = estimated.size();
  std::vector<Ellipsoid> gt_e, est_e;
  for (const auto& o : groundtruth) gt_e.push_back(EllipsoidOf(o));
  for (const auto& o : estimated) est_e.push_back(EllipsoidOf(o));
  Eigen::MatrixXd iou = Eigen::MatrixXd::Zero(static_cast<Eigen::Index>(gt_e.size()),
                                              static_cast<Eigen::Index>(est_e.size()));
  for (size_t g = 0; g < gt_e.size(); ++g) {
    for (size_t e = 0; e < est_e.size(); ++e) {
      if (options.same_category && groundtruth[g].category != estimated[e].category) continue;
      iou(static_cast<Eigen::Index>(g), static_cast<Eigen::Index>(e)) =
          EllipsoidIoU(gt_e[g], est_e[e], options.iou_samples_per_axis);
    }
  }
  double sum_iou = 0, sum_center = 0;
  for (const auto& [g, e] : MaxWeightMatching(iou, options.min_iou)) {
    ObjectMatch m;
    m.gt_index = g;
    m.est_index = e;
    m.gt_id = groundtruth[g].id;
    m.est_id = estimated[e].id;
    m.gt_category = groundtruth[g].category;
    m.est_category = estimated[e].category;
    m.iou = iou(static_cast<Eigen::Index>(g), static_cast<Eigen::Index>(e));
    m.center_error = (estimated[e].center - groundtruth[g].center).norm();
    sum_iou += m.iou;
    sum_center += m.center_error;
    if (m.gt_category == m.est_category) ++result.same_category_matches;
    result.matches.push_back(m);
  }
  const size_t matched = result.matches.size();
  if (matched > 0) {
    result.mean_iou = sum_iou / static_cast<double>(matched);
    result.mean_center_error = sum_center / static_cast<double>(matched);
  }
  if (result.est_count > 0) result.precision = static_cast<double>(matched) / static_cast<double>(result.est_count);
  if (result.gt_count > 0) result.recall = static_cast<double>(matched) / static_cast<double>(result.gt_count);

  std::map<int, CategoryCounts> per_category;
  auto entry = [&](int category) -> CategoryCounts& {
    CategoryCounts& c = per_category[category];
    c.category = category;
    return c;
  };
  for (const auto& o : groundtruth) ++entry(o.category).gt;
  for (const auto& o : estimated) ++entry(o.category).est;
  for (const auto& m : result.matches) {
    CategoryCounts& c = entry(m.gt_category);
    ++c.matched;
    if (m.est_category == m.gt_category) ++c.matched_same_class;
  }
  for (const auto& [category, counts] : per_category) result.per_category.push_back(counts);
  return result;
}

}  // namespace voom::eval
