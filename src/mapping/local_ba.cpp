#include "voom/mapping/local_ba.h"

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <ctime>
#include <limits>
#include <memory>
#include <stdexcept>
#include <string>

#include <ceres/ceres.h>

#include "voom/core/timing.h"
#include "tracking/reprojection_residuals.h"

namespace voom {
namespace {

using PoseBlock = std::array<double, 7>;

// CPU time of the calling thread: on a loaded machine wall time overstates the cost.
double ThreadCpuMilliseconds() {
  timespec now{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &now);
  return 1e3 * static_cast<double>(now.tv_sec) + 1e-6 * static_cast<double>(now.tv_nsec);
}

bool IsStereo(const BaObservation& observation) { return observation.u_right >= 0.0; }

// Non-finite inputs or a non-positive weight cannot be optimised; such observations are outliers.
bool IsUsable(const BaObservation& observation) {
  return observation.pixel.allFinite() && std::isfinite(observation.u_right) &&
         std::isfinite(observation.inv_sigma2) && observation.inv_sigma2 > 0.0;
}

// Forwards every iteration to the diagnostics hook, then honours the stop flag. Terminating
// "successfully" keeps the last accepted iterate, as g2o's force-stop flag does.
class StageCallback final : public ceres::IterationCallback {
 public:
  StageCallback(const LocalBaOptions& options, int stage, bool* stopped)
      : options_(options), stage_(stage), stopped_(stopped) {}

  ceres::CallbackReturnType operator()(const ceres::IterationSummary& summary) override {
    if (options_.on_iteration) {
      options_.on_iteration(stage_, summary.iteration, summary.cost);
    }
    if (options_.stop_requested != nullptr && options_.stop_requested->load(std::memory_order_acquire)) {
      *stopped_ = true;
      return ceres::SOLVER_TERMINATE_SUCCESSFULLY;
    }
    return ceres::SOLVER_CONTINUE;
  }

 private:
  const LocalBaOptions& options_;
  int stage_;
  bool* stopped_;
};

bool StopRequested(const LocalBaOptions& options) {
  return options.stop_requested != nullptr && options.stop_requested->load(std::memory_order_acquire);
}

}  // namespace

LocalBaResult RunLocalBundleAdjustment(std::vector<BaKeyframe>& keyframes, std::vector<BaPoint>& points,
                                       const std::vector<BaObservation>& observations,
                                       const ProjectionIntrinsics& intrinsics,
                                       const LocalBaOptions& options) {
  const auto start = std::chrono::steady_clock::now();
  const double cpu_start = ThreadCpuMilliseconds();
  LocalBaResult result;
  const int num_keyframes = static_cast<int>(keyframes.size());
  const int num_points = static_cast<int>(points.size());
  const int num_observations = static_cast<int>(observations.size());
  for (int i = 0; i < num_observations; ++i) {
    const BaObservation& observation = observations[i];
    if (observation.keyframe_index < 0 || observation.keyframe_index >= num_keyframes ||
        observation.point_index < 0 || observation.point_index >= num_points) {
      throw std::invalid_argument("local BA: observation " + std::to_string(i) + " refers to keyframe " +
                                  std::to_string(observation.keyframe_index) + " / point " +
                                  std::to_string(observation.point_index) + " outside the " +
                                  std::to_string(num_keyframes) + " keyframes / " +
                                  std::to_string(num_points) + " points given");
    }
  }
  if (num_observations == 0 || StopRequested(options)) {
    result.time_ms = MillisecondsSince(start);
    result.cpu_ms = ThreadCpuMilliseconds() - cpu_start;
    return result;
  }

  // Parameter storage: 7-double poses (see reprojection_residuals.h) and 3-double points.
  std::vector<PoseBlock> pose_blocks(keyframes.size());
  std::vector<char> fixed(keyframes.size(), 0);
  bool any_fixed = false;
  for (int k = 0; k < num_keyframes; ++k) {
    PoseToBlock(keyframes[k].cam_from_world, pose_blocks[k].data());
    fixed[k] = keyframes[k].fixed ? 1 : 0;
    any_fixed = any_fixed || keyframes[k].fixed;
  }
  // Without a fixed keyframe the problem has a 6-DoF gauge freedom; pin the first observed one.
  if (!any_fixed) {
    int first_observed = num_keyframes;
    for (const BaObservation& observation : observations) {
      first_observed = std::min(first_observed, observation.keyframe_index);
    }
    fixed[first_observed] = 1;
  }
  std::vector<Eigen::Vector3d> point_blocks(points.size());
  for (int p = 0; p < num_points; ++p) {
    point_blocks[p] = points[p].point_world;
  }

  // Unweighted pixel error and chi2 of every observation at the current estimate.
  auto point_cam_of = [&](const BaObservation& observation) {
    const Rigid3 cam_from_world = PoseFromBlock(pose_blocks[observation.keyframe_index].data());
    return Eigen::Vector3d(cam_from_world * point_blocks[observation.point_index]);
  };
  auto chi2_of = [&](const BaObservation& observation) {
    return ObservationChi2(intrinsics, point_cam_of(observation), observation.pixel, observation.u_right,
                           observation.inv_sigma2);
  };
  auto pixel_error2_of = [&](const BaObservation& observation) {
    const Eigen::Vector3d point_cam = point_cam_of(observation);
    Eigen::Vector2d predicted;
    if (!ProjectStereo<2>(intrinsics, point_cam, &predicted, nullptr)) {
      return std::numeric_limits<double>::infinity();
    }
    return (observation.pixel - predicted).squaredNorm();
  };
  auto is_outlier = [&](const BaObservation& observation) {
    if (!IsUsable(observation)) {
      return true;
    }
    const double threshold = IsStereo(observation) ? options.chi2_stereo : options.chi2_mono;
    return !(chi2_of(observation) <= threshold);  // also true for points behind the camera (and NaN)
  };
  std::vector<double> initial_pixel_error2(observations.size());
  for (int i = 0; i < num_observations; ++i) {
    initial_pixel_error2[i] = pixel_error2_of(observations[i]);
  }

  std::vector<std::unique_ptr<ceres::CostFunction>> costs;
  costs.reserve(observations.size());
  for (const BaObservation& observation : observations) {
    if (IsStereo(observation)) {
      costs.push_back(std::make_unique<ReprojectionCost<3>>(intrinsics, observation.pixel, observation.u_right,
                                                            observation.inv_sigma2));
    } else {
      costs.push_back(
          std::make_unique<ReprojectionCost<2>>(intrinsics, observation.pixel, -1.0, observation.inv_sigma2));
    }
  }
  ceres::HuberLoss huber_mono(std::sqrt(options.chi2_mono));
  ceres::HuberLoss huber_stereo(std::sqrt(options.chi2_stereo));
  LeftRigidManifold manifold;

  for (int k = 0; k < num_keyframes; ++k) {
    if (fixed[k]) {
      ++result.num_fixed_keyframes;
    }
  }

  // Blocks of the first stage (a superset of the second's): only these are written back, so
  // keyframes and points outside the problem stay bit-identical.
  std::vector<char> pose_in_problem(keyframes.size(), 0), point_in_problem(points.size(), 0);

  // One stage: the observations with include[i], robust or not, at most `iterations` iterations.
  auto run_stage = [&](const std::vector<char>& include, bool robust, int iterations, int stage) {
    ceres::Problem::Options problem_options;
    problem_options.cost_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
    problem_options.loss_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
    problem_options.manifold_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
    ceres::Problem problem(problem_options);
    auto ordering = std::make_shared<ceres::ParameterBlockOrdering>();
    std::vector<char> pose_added(keyframes.size(), 0), point_added(points.size(), 0);
    int free_keyframes = 0;
    int residual_blocks = 0;
    for (int i = 0; i < num_observations; ++i) {
      if (!include[i]) {
        continue;
      }
      const BaObservation& observation = observations[i];
      const int k = observation.keyframe_index;
      const int p = observation.point_index;
      if (!pose_added[k]) {
        problem.AddParameterBlock(pose_blocks[k].data(), 7, &manifold);
        if (fixed[k]) {
          problem.SetParameterBlockConstant(pose_blocks[k].data());
        } else {
          ++free_keyframes;
        }
        ordering->AddElementToGroup(pose_blocks[k].data(), 1);
        pose_added[k] = 1;
      }
      if (!point_added[p]) {
        problem.AddParameterBlock(point_blocks[p].data(), 3);
        // Points first: the Schur complement eliminates them, leaving the pose system.
        ordering->AddElementToGroup(point_blocks[p].data(), 0);
        point_added[p] = 1;
      }
      ceres::LossFunction* loss = nullptr;
      if (robust) {
        loss = IsStereo(observation) ? static_cast<ceres::LossFunction*>(&huber_stereo) : &huber_mono;
      }
      problem.AddResidualBlock(costs[i].get(), loss, pose_blocks[k].data(), point_blocks[p].data());
      ++residual_blocks;
    }
    if (stage == 1) {
      result.num_free_keyframes = free_keyframes;
      pose_in_problem = pose_added;
      point_in_problem = point_added;
    }
    if (residual_blocks == 0) {
      return;
    }

    ceres::Solver::Options solver;
    solver.minimizer_type = ceres::TRUST_REGION;
    solver.trust_region_strategy_type = ceres::LEVENBERG_MARQUARDT;
    // The reduced camera system is 6 x free keyframes wide: dense for a typical local window
    // (ORB-SLAM2: ~10-20 keyframes), sparse Cholesky beyond.
    solver.linear_solver_type = free_keyframes <= 40 ? ceres::DENSE_SCHUR : ceres::SPARSE_SCHUR;
    solver.linear_solver_ordering = ordering;
    solver.max_num_iterations = iterations;
    solver.num_threads = std::max(1, options.num_threads);
    solver.logging_type = ceres::SILENT;
    solver.minimizer_progress_to_stdout = false;
    bool stopped = false;
    StageCallback callback(options, stage, &stopped);
    solver.callbacks.push_back(&callback);
    ceres::Solver::Summary summary;
    ceres::Solve(solver, &problem, &summary);
    result.num_iterations += std::max(0, static_cast<int>(summary.iterations.size()) - 1);
    result.stopped_early = result.stopped_early || stopped;
  };

  // Stage 1: everything in front of the cameras, Huber kernels. A point behind a camera would make
  // the very first evaluation fail, so such observations wait for the final classification.
  std::vector<char> include(observations.size(), 0);
  for (int i = 0; i < num_observations; ++i) {
    include[i] = (IsUsable(observations[i]) && point_cam_of(observations[i]).z() >= kMinResidualDepth &&
                  point_blocks[observations[i].point_index].allFinite())
                     ? 1
                     : 0;
  }
  // A point with a single observation in the problem adds no information about any pose: its
  // three coordinates absorb the residual whatever the pose. Such points stay out of the solver
  // (they were a quarter to a half of the residual blocks) and follow their keyframe rigidly
  // afterwards, which keeps their residual as it was.
  std::vector<int> included_count(points.size(), 0), sole_observation(points.size(), -1);
  for (int i = 0; i < num_observations; ++i) {
    if (include[i]) {
      ++included_count[observations[i].point_index];
      sole_observation[observations[i].point_index] = i;
    }
  }
  for (int i = 0; i < num_observations; ++i) {
    if (include[i] && included_count[observations[i].point_index] == 1) include[i] = 0;
  }
  std::vector<Rigid3> pose_before(keyframes.size());
  for (int k = 0; k < num_keyframes; ++k) pose_before[k] = PoseFromBlock(pose_blocks[k].data());

  run_stage(include, true, options.iterations_first, 1);
  result.ran = true;

  // Stage 2: without the outliers of stage 1 and without the robust kernel.
  if (!result.stopped_early && !StopRequested(options) && options.iterations_second > 0) {
    for (int i = 0; i < num_observations; ++i) {
      include[i] = (included_count[observations[i].point_index] > 1 && !is_outlier(observations[i])) ? 1 : 0;
    }
    run_stage(include, false, options.iterations_second, 2);
    result.second_stage = true;
  } else if (!result.stopped_early && StopRequested(options)) {
    result.stopped_early = true;
  }

  for (int p = 0; p < num_points; ++p) {
    if (included_count[p] != 1) continue;
    const int k = observations[sole_observation[p]].keyframe_index;
    point_blocks[p] = PoseFromBlock(pose_blocks[k].data()).Inverse() * (pose_before[k] * point_blocks[p]);
    point_in_problem[p] = 1;
  }

  // Final classification over all observations; RMSE before / after over the same inlier set.
  double initial_sum = 0.0, final_sum = 0.0;
  int inliers = 0;
  for (int i = 0; i < num_observations; ++i) {
    if (is_outlier(observations[i])) {
      result.outlier_observations.push_back(i);
      continue;
    }
    if (!std::isfinite(initial_pixel_error2[i])) {
      continue;  // started behind its camera: no initial pixel error to compare
    }
    initial_sum += initial_pixel_error2[i];
    final_sum += pixel_error2_of(observations[i]);
    ++inliers;
  }
  if (inliers > 0) {
    result.initial_rmse_px = std::sqrt(initial_sum / inliers);
    result.final_rmse_px = std::sqrt(final_sum / inliers);
  }

  for (int k = 0; k < num_keyframes; ++k) {
    if (!fixed[k] && pose_in_problem[k]) {
      keyframes[k].cam_from_world = PoseFromBlock(pose_blocks[k].data());
    }
  }
  for (int p = 0; p < num_points; ++p) {
    if (point_in_problem[p]) {
      points[p].point_world = point_blocks[p];
    }
  }
  result.time_ms = MillisecondsSince(start);
  result.cpu_ms = ThreadCpuMilliseconds() - cpu_start;
  return result;
}

}  // namespace voom
