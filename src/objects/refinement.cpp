// Ceres is confined to this file within the objects module.
#include "voom/objects/refinement.h"

#include <algorithm>
#include <cmath>
#include <memory>

#include <ceres/ceres.h>
#include <ceres/manifold.h>

#include "voom/objects/wasserstein.h"

namespace voom {

namespace {

struct EllipseObservationCost {
  Matrix34d projection;
  Eigen::Vector2d observed_mean;
  Eigen::Matrix2d observed_covariance;
  bool box_model = false;  // M1: compare with the ellipse inscribed in the projection's box

  template <typename T>
  bool operator()(const T* center, const T* quaternion, const T* log_axes, T* residual) const {
    using std::exp;
    const T axes[3] = {exp(log_axes[0]), exp(log_axes[1]), exp(log_axes[2])};
    const Matrix3T<T> dual = ProjectDualQuadric<T>(projection, center, quaternion, axes);
    // The outline is a bounded ellipse only while the ellipsoid is entirely in front of
    // the camera plane (C*_22 < 0); reject steps that leave that region.
    if (!(dual(2, 2) < T(0))) return false;
    Vector2T<T> mean;
    Matrix2T<T> covariance;
    DualConicToGaussian<T>(dual, &mean, &covariance);
    if (box_model) {
      // Inscribed in the bounding box c +- sqrt(diag Sigma): the diagonal of Sigma.
      covariance(0, 1) = T(0);
      covariance(1, 0) = T(0);
    }
    const T det = covariance(0, 0) * covariance(1, 1) - covariance(0, 1) * covariance(1, 0);
    if (!(covariance(0, 0) > T(0)) || !(det > T(0))) return false;
    WassersteinResidual<T>(observed_mean.cast<T>(), observed_covariance.cast<T>(), mean, covariance, residual);
    return true;
  }
};

struct CenterPrior {
  Eigen::Vector3d center0;
  double weight;
  template <typename T>
  bool operator()(const T* center, T* residual) const {
    for (int i = 0; i < 3; ++i) residual[i] = T(weight) * (center[i] - T(center0[i]));
    return true;
  }
};

struct LogAxesPrior {
  Eigen::Vector3d log_axes0;
  double weight;
  template <typename T>
  bool operator()(const T* log_axes, T* residual) const {
    for (int i = 0; i < 3; ++i) residual[i] = T(weight) * (log_axes[i] - T(log_axes0[i]));
    return true;
  }
};

}  // namespace

RefinementSummary RefineEllipsoid(const std::vector<RefinementObservation>& observations, Ellipsoid* ellipsoid,
                                  const RefinementOptions& options, const Ellipsoid* prior) {
  RefinementSummary summary;
  if (ellipsoid == nullptr || !ellipsoid->IsFinite() || !(ellipsoid->axes.minCoeff() > 0)) return summary;
  const double lo = std::log(options.min_axis), hi = std::log(options.max_axis);
  double center[3] = {ellipsoid->center.x(), ellipsoid->center.y(), ellipsoid->center.z()};
  const Eigen::Quaterniond q0 = ellipsoid->rotation.normalized();
  double quaternion[4] = {q0.w(), q0.x(), q0.y(), q0.z()};
  double log_axes[3];
  for (int i = 0; i < 3; ++i) log_axes[i] = std::clamp(std::log(ellipsoid->axes[i]), lo + 1e-9, hi - 1e-9);

  ceres::Problem problem;
  for (const RefinementObservation& obs : observations) {
    if (!obs.observed.IsFinite() || !(obs.observed.b > 0)) continue;
    const ProjectionResult start = ProjectEllipsoid(*ellipsoid, obs.cam_from_world, obs.camera);
    if (start.visibility != EllipsoidVisibility::kVisible && start.visibility != EllipsoidVisibility::kOutsideImage) {
      continue;
    }
    auto* functor = new EllipseObservationCost{ProjectionMatrix(obs.cam_from_world, obs.camera), obs.observed.center,
                                               obs.observed.Covariance(), options.model == ObservationModel::kM1};
    problem.AddResidualBlock(new ceres::AutoDiffCostFunction<EllipseObservationCost, 6, 3, 4, 3>(functor),
                             new ceres::HuberLoss(options.huber_px), center, quaternion, log_axes);
    ++summary.observations_used;
  }
  if (summary.observations_used < std::max(1, options.min_observations)) return summary;
  const bool use_prior = prior != nullptr && prior->IsFinite() && prior->axes.minCoeff() > 0;
  if (options.center_prior_px_per_m > 0) {
    const Eigen::Vector3d center0 = use_prior ? prior->center : ellipsoid->center;
    problem.AddResidualBlock(new ceres::AutoDiffCostFunction<CenterPrior, 3, 3>(
                                 new CenterPrior{center0, options.center_prior_px_per_m}),
                             nullptr, center);
  }
  if (options.log_axes_prior_px > 0) {
    Eigen::Vector3d log_axes0(log_axes[0], log_axes[1], log_axes[2]);
    if (use_prior) {
      for (int i = 0; i < 3; ++i) log_axes0[i] = std::clamp(std::log(prior->axes[i]), lo, hi);
    }
    problem.AddResidualBlock(new ceres::AutoDiffCostFunction<LogAxesPrior, 3, 3>(
                                 new LogAxesPrior{log_axes0, options.log_axes_prior_px}),
                             nullptr, log_axes);
  }
  problem.SetManifold(quaternion, new ceres::QuaternionManifold());
  for (int i = 0; i < 3; ++i) {
    problem.SetParameterLowerBound(log_axes, i, lo);
    problem.SetParameterUpperBound(log_axes, i, hi);
  }
  ceres::Solver::Options solver_options;
  solver_options.linear_solver_type = ceres::DENSE_QR;
  solver_options.max_num_iterations = options.max_iterations;
  solver_options.num_threads = 1;
  solver_options.logging_type = ceres::SILENT;
  solver_options.minimizer_progress_to_stdout = false;
  ceres::Solver::Summary solver_summary;
  ceres::Solve(solver_options, &problem, &solver_summary);
  summary.initial_cost = solver_summary.initial_cost;
  summary.final_cost = solver_summary.final_cost;
  summary.iterations = int(solver_summary.iterations.size());
  if (!solver_summary.IsSolutionUsable() || !(solver_summary.final_cost <= solver_summary.initial_cost)) {
    return summary;
  }
  Ellipsoid refined;
  refined.center = Eigen::Vector3d(center[0], center[1], center[2]);
  refined.rotation = Eigen::Quaterniond(quaternion[0], quaternion[1], quaternion[2], quaternion[3]).normalized();
  refined.axes = Eigen::Vector3d(std::exp(log_axes[0]), std::exp(log_axes[1]), std::exp(log_axes[2]));
  if (!refined.IsFinite()) return summary;
  *ellipsoid = refined;
  summary.refined = true;
  return summary;
}

}  // namespace voom
