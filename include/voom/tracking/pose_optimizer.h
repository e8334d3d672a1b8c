#pragma once
// Pose-only optimisation of a frame against fixed map points (ORB-SLAM2 `PoseOptimization`).
// Plain-data interface: no map classes, no Ceres in this header.
//
// Minimises over cam_from_world
//   sum_i rho_i( w_i |z_i - pi(cam_from_world * X_i)|^2 )
// where z_i = [u, v] (mono) or [u, v, u_right] (depth / virtual stereo), pi is the pinhole
// projection with u_right = u - bf / Z, w_i = 1 / sigma^2 of the keypoint's pyramid level, and
// rho_i the Huber kernel with delta^2 = chi2 threshold (5.991 mono, 7.815 stereo).
// Rounds: every round starts from the initial pose (as ORB-SLAM2 does) and runs a few
// Levenberg-Marquardt iterations over the current inliers; afterwards *every* observation is
// re-classified by its chi2 against the threshold, so an outlier can come back. The Huber kernel is
// dropped for the rounds after `robust_rounds` (ORB-SLAM2: after the classification of round 2,
// i.e. the last of 4 rounds is plain least squares). A round whose start, inlier set and kernel
// equal the previous round's is not re-solved (its result would be identical).
// Implementation: Ceres LM, DENSE_NORMAL_CHOLESKY, one thread, analytic Jacobians, the pose as a
// left so(3) x R^3 increment, all matches in one residual block folded into 7 rows with the same
// cost, gradient and Gauss-Newton matrix (see src/tracking/reprojection_residuals.h). Cost here: ~0.26 ms CPU
// for 300 matches, ~0.5 ms for 600 (tests/tracking/test_pose_optimizer.cpp, Timing; 0.5 / 1.1 ms
// with the full rows).
#include <vector>

#include <Eigen/Core>

#include "voom/core/camera.h"
#include "voom/core/config.h"
#include "voom/core/rigid3.h"

namespace voom {

// Undistorted pinhole intrinsics plus the virtual stereo baseline bf = baseline * fx (m px).
struct ProjectionIntrinsics {
  double fx = 0, fy = 0, cx = 0, cy = 0;
  double bf = 0;
  // Weight of the u_right row relative to the pixel rows: 1 / (its sigma in px at level 0).
  // 1 is ORB-SLAM2's (a real stereo pair's u_right is a matched pixel); an RGB-D sensor's
  // virtual u_right = u - bf / z is known far better (see Tracking.disparitySigma).
  double disparity_weight = 1.0;

  static ProjectionIntrinsics From(const PinholeCamera& camera, double bf, double disparity_sigma = 1.0) {
    return ProjectionIntrinsics{camera.fx, camera.fy, camera.cx, camera.cy, bf, 1.0 / disparity_sigma};
  }
};

// One 3D-2D match of the frame.
struct PoseObservation {
  Eigen::Vector3d point_world = Eigen::Vector3d::Zero();  // fixed map point
  Eigen::Vector2d pixel = Eigen::Vector2d::Zero();        // undistorted keypoint (u, v)
  double u_right = -1.0;    // virtual right coordinate u - bf / depth; < 0 = no depth (mono residual)
  double inv_sigma2 = 1.0;  // information weight 1 / sigma^2 of the keypoint's pyramid level
  // In: only read when PoseOptimizerOptions::use_input_outliers (else every match starts as an
  // inlier, as in ORB-SLAM2). Out: the final classification (chi2 above threshold, or behind the
  // camera).
  bool outlier = false;
};

struct PoseOptimizerOptions {
  double chi2_mono = 5.991;    // 2-DoF outlier threshold (95%); Huber delta = sqrt of it
  double chi2_stereo = 7.815;  // 3-DoF outlier threshold (95%); Huber delta = sqrt of it
  int num_rounds = 4;          // optimise / re-classify rounds
  int iterations_per_round = 10;  // Levenberg-Marquardt iterations per round (at most)
  int robust_rounds = 3;       // rounds that use the Huber kernel; the rest are plain least squares
  // ORB-SLAM2 restarts each round from the initial pose; false warm-starts from the previous round.
  bool restart_each_round = true;
  // Stop after the first round when fewer than this many observations exist (ORB-SLAM2: 10).
  int min_observations_for_rounds = 10;
  int min_observations = 3;    // fewer: nothing is optimised (result.optimized = false)
  bool use_input_outliers = false;  // start the first round without the observations flagged outlier
  // true: all observations of a round in one Ceres residual block with the Huber kernel applied
  // inside (several times faster); false: one block per observation with ceres::HuberLoss (the
  // reference formulation; both reach the same optimum).
  bool single_residual_block = true;
  // With single_residual_block: the block folded into 7 rows with the same cost, gradient and
  // Gauss-Newton matrix (PoseOnlyNormalCost; the same iterates up to round-off, ~2x less CPU);
  // false: the 2-4 rows per observation.
  bool normal_equation_rows = true;

  // Thresholds from the tracking config; the rest keep the ORB-SLAM2 values above.
  static PoseOptimizerOptions FromTracking(const TrackingOptions& tracking) {
    PoseOptimizerOptions options;
    options.chi2_mono = tracking.chi2_mono;
    options.chi2_stereo = tracking.chi2_stereo;
    return options;
  }
};

struct PoseOptimizationResult {
  Rigid3 cam_from_world;   // optimised (the initial pose when not optimised)
  bool optimized = false;  // false: too few observations, pose untouched
  int num_inliers = 0;     // observations not flagged outlier after the last round (0 when not
                           // optimised, as ORB-SLAM2 returns)
  int num_outliers = 0;
  int num_rounds = 0;      // rounds actually run
  int num_iterations = 0;  // solver iterations over all rounds
  double final_cost = 0.0;  // 0.5 sum of (robustified) chi2 over the inliers of the last round
  double time_ms = 0.0;  // wall clock
  double cpu_ms = 0.0;   // CPU time of the calling thread (the solvers run single-threaded by default)
};

// Optimises the pose; writes each observation's `outlier` flag (left untouched when not
// optimised). Never throws for bad input: points behind the camera and matches with non-finite
// values or a non-positive weight are outliers; a degenerate set returns the initial pose.
PoseOptimizationResult OptimizePose(const Rigid3& initial_cam_from_world,
                                    const ProjectionIntrinsics& intrinsics,
                                    std::vector<PoseObservation>& observations,
                                    const PoseOptimizerOptions& options = PoseOptimizerOptions());

}  // namespace voom
