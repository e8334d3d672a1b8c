#include "voom/tracking/pose_optimizer.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <ctime>
#include <memory>

#include <ceres/ceres.h>

#include "voom/core/timing.h"
#include "tracking/reprojection_residuals.h"

namespace voom {
namespace {

// CPU time of the calling thread: on a loaded machine wall time overstates the cost.
double ThreadCpuMilliseconds() {
  timespec now{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &now);
  return 1e3 * static_cast<double>(now.tv_sec) + 1e-6 * static_cast<double>(now.tv_nsec);
}

bool IsStereo(const PoseObservation& observation) { return observation.u_right >= 0.0; }

// Non-finite inputs or a non-positive weight cannot be optimised; such matches are outliers.
bool IsUsable(const PoseObservation& observation) {
  return observation.point_world.allFinite() && observation.pixel.allFinite() &&
         std::isfinite(observation.u_right) && std::isfinite(observation.inv_sigma2) &&
         observation.inv_sigma2 > 0.0;
}

ceres::Solver::Options PoseSolverOptions(int max_iterations) {
  ceres::Solver::Options solver;
  solver.minimizer_type = ceres::TRUST_REGION;
  solver.trust_region_strategy_type = ceres::LEVENBERG_MARQUARDT;
  // 6 unknowns and a few hundred to a thousand rows: forming the 6x6 normal equations is the
  // cheapest exact solve.
  solver.linear_solver_type = ceres::DENSE_NORMAL_CHOLESKY;
  solver.max_num_iterations = max_iterations;
  solver.num_threads = 1;
  solver.logging_type = ceres::SILENT;
  solver.minimizer_progress_to_stdout = false;
  return solver;
}

}  // namespace

PoseOptimizationResult OptimizePose(const Rigid3& initial_cam_from_world,
                                    const ProjectionIntrinsics& intrinsics,
                                    std::vector<PoseObservation>& observations,
                                    const PoseOptimizerOptions& options) {
  const auto start = std::chrono::steady_clock::now();
  const double cpu_start = ThreadCpuMilliseconds();
  PoseOptimizationResult result;
  result.cam_from_world = initial_cam_from_world;
  const int num_observations = static_cast<int>(observations.size());
  if (num_observations < options.min_observations || !initial_cam_from_world.IsFinite()) {
    result.time_ms = MillisecondsSince(start);
    result.cpu_ms = ThreadCpuMilliseconds() - cpu_start;
    return result;
  }

  // Reference path only (options.single_residual_block = false): one cost function per
  // observation, built once and re-used (not owned) by every round's problem.
  std::vector<std::unique_ptr<ceres::CostFunction>> costs;
  if (!options.single_residual_block) {
    costs.reserve(observations.size());
    for (const PoseObservation& observation : observations) {
      if (IsStereo(observation)) {
        costs.push_back(std::make_unique<PoseOnlyReprojectionCost<3>>(
            intrinsics, observation.point_world, observation.pixel, observation.u_right,
            observation.inv_sigma2));
      } else {
        costs.push_back(std::make_unique<PoseOnlyReprojectionCost<2>>(
            intrinsics, observation.point_world, observation.pixel, -1.0, observation.inv_sigma2));
      }
    }
  }
  // Huber: rho(s) = s for s <= delta^2, 2 delta sqrt(s) - delta^2 beyond, s = chi2.
  const double delta_mono = std::sqrt(options.chi2_mono);
  const double delta_stereo = std::sqrt(options.chi2_stereo);
  ceres::HuberLoss huber_mono(delta_mono);
  ceres::HuberLoss huber_stereo(delta_stereo);
  LeftRigidManifold manifold;

  std::vector<char> usable(observations.size(), 0);
  std::vector<char> excluded(observations.size(), 0);
  for (int i = 0; i < num_observations; ++i) {
    usable[i] = IsUsable(observations[i]) ? 1 : 0;
    excluded[i] = (!usable[i] || (options.use_input_outliers && observations[i].outlier)) ? 1 : 0;
  }

  double initial_block[7];
  PoseToBlock(initial_cam_from_world, initial_block);
  double pose_block[7];
  std::copy(initial_block, initial_block + 7, pose_block);

  const int num_rounds =
      num_observations < options.min_observations_for_rounds ? 1 : std::max(1, options.num_rounds);
  const ceres::Solver::Options solver_options = PoseSolverOptions(options.iterations_per_round);

  // The previous round's inputs and result: a round that restarts from the same pose with the
  // same observations and kernel reproduces it exactly, so it is not solved again (ORB-SLAM2's
  // rounds 1 and 2 often coincide once the outlier set has settled).
  std::vector<char> previous_active;
  bool previous_robust = false;
  double previous_block[7];

  for (int round = 0; round < num_rounds; ++round) {
    if (options.restart_each_round) {
      std::copy(initial_block, initial_block + 7, pose_block);
    }
    const bool robust = round < options.robust_rounds;
    const Rigid3 round_start = PoseFromBlock(pose_block);
    std::vector<char> active(observations.size(), 0);
    for (int i = 0; i < num_observations; ++i) {
      // A point behind the camera at the start would make the first evaluation fail.
      active[i] = !excluded[i] && (round_start * observations[i].point_world).z() >= kMinResidualDepth;
    }
    if (options.restart_each_round && round > 0 && robust == previous_robust && active == previous_active) {
      std::copy(previous_block, previous_block + 7, pose_block);
      ++result.num_rounds;
      continue;  // same classification as well: nothing changes
    }

    ceres::Problem::Options problem_options;
    problem_options.cost_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
    problem_options.loss_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
    problem_options.manifold_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
    ceres::Problem problem(problem_options);
    problem.AddParameterBlock(pose_block, 7, &manifold);
    std::vector<PoseOnlyBatchCost::Item> items;
    if (options.single_residual_block) {
      items.reserve(observations.size());
    }
    int active_rows = 0;
    for (int i = 0; i < num_observations; ++i) {
      if (!active[i]) {
        continue;
      }
      const PoseObservation& observation = observations[i];
      const bool stereo = IsStereo(observation);
      if (options.single_residual_block) {
        PoseOnlyBatchCost::Item item;
        item.point_world = observation.point_world;
        item.observed = Eigen::Vector3d(observation.pixel.x(), observation.pixel.y(), observation.u_right);
        item.sqrt_info = std::sqrt(observation.inv_sigma2);
        item.stereo = stereo;
        item.huber_delta = robust ? (stereo ? delta_stereo : delta_mono) : 0.0;
        items.push_back(item);
      } else {
        ceres::LossFunction* loss = nullptr;
        if (robust) {
          loss = stereo ? static_cast<ceres::LossFunction*>(&huber_stereo) : &huber_mono;
        }
        problem.AddResidualBlock(costs[i].get(), loss, pose_block);
      }
      active_rows += stereo ? 3 : 2;  // measurement rows (the kernel rows add no information)
    }
    std::unique_ptr<ceres::CostFunction> batch_cost;
    if (options.single_residual_block && active_rows > 0) {
      if (options.normal_equation_rows) {
        batch_cost = std::make_unique<PoseOnlyNormalCost>(intrinsics, std::move(items));
      } else {
        batch_cost = std::make_unique<PoseOnlyBatchCost>(intrinsics, std::move(items));
      }
      problem.AddResidualBlock(batch_cost.get(), nullptr, pose_block);
    }

    // Fewer rows than unknowns: the round cannot determine the pose; keep its start.
    if (active_rows >= 6) {
      ceres::Solver::Summary summary;
      ceres::Solve(solver_options, &problem, &summary);
      result.num_iterations += std::max(0, static_cast<int>(summary.iterations.size()) - 1);
      result.final_cost = summary.final_cost;
      if (!summary.IsSolutionUsable()) {
        std::copy(initial_block, initial_block + 7, pose_block);
      }
    }
    ++result.num_rounds;
    previous_active = std::move(active);
    previous_robust = robust;
    std::copy(pose_block, pose_block + 7, previous_block);

    // Re-classify every observation, the excluded ones included.
    const Rigid3 cam_from_world = PoseFromBlock(pose_block);
    for (int i = 0; i < num_observations; ++i) {
      const PoseObservation& observation = observations[i];
      const double chi2 = ObservationChi2(intrinsics, cam_from_world * observation.point_world,
                                          observation.pixel, observation.u_right,
                                          observation.inv_sigma2);
      const double threshold = IsStereo(observation) ? options.chi2_stereo : options.chi2_mono;
      excluded[i] = (usable[i] && chi2 <= threshold) ? 0 : 1;
    }
  }

  result.cam_from_world = PoseFromBlock(pose_block);
  result.optimized = true;
  for (int i = 0; i < num_observations; ++i) {
    observations[i].outlier = excluded[i] != 0;
    if (excluded[i]) {
      ++result.num_outliers;
    } else {
      ++result.num_inliers;
    }
  }
  result.time_ms = MillisecondsSince(start);
  result.cpu_ms = ThreadCpuMilliseconds() - cpu_start;
  return result;
}

}  // namespace voom
