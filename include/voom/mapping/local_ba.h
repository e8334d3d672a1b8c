#pragma once
// Local bundle adjustment of keyframe poses and map points (ORB-SLAM2 `LocalBundleAdjustment`).
// Plain-data interface: the local mapper copies the local window into these structs, calls
// RunLocalBundleAdjustment, then writes poses / points back and erases the reported observations.
// No Ceres in this header.
//
// Minimises over the free keyframes' cam_from_world and all points x_w
//   sum_obs rho( w |z - pi(cam_from_world_k * x_w)|^2 )
// (residual model, weights and Huber kernels as in pose_optimizer.h). Schedule:
//   1. `iterations_first` Levenberg-Marquardt iterations with Huber kernels over all observations;
//   2. unless stopped: drop the observations whose chi2 exceeds the threshold or whose point lies
//      behind the camera, then `iterations_second` iterations without the robust kernel;
//   3. report every observation (dropped ones included) that is still an outlier at the final
//      estimate, so the caller can erase it from the map.
// Objects are not part of this problem (DESIGN.md, coarse-to-fine mapping).
#include <atomic>
#include <cstdint>
#include <functional>
#include <vector>

#include <Eigen/Core>

#include "voom/core/config.h"
#include "voom/core/rigid3.h"
#include "voom/tracking/pose_optimizer.h"  // ProjectionIntrinsics

namespace voom {

struct BaKeyframe {
  int64_t id = -1;        // caller's keyframe id (carried through, not used)
  Rigid3 cam_from_world;  // in: initial, out: optimised (unchanged when fixed)
  bool fixed = false;     // gauge / boundary keyframes: observed, not optimised
};

struct BaPoint {
  int64_t id = -1;  // caller's map point id (carried through, not used)
  Eigen::Vector3d point_world = Eigen::Vector3d::Zero();  // in: initial, out: optimised
};

struct BaObservation {
  int keyframe_index = -1;  // index into the keyframe vector
  int point_index = -1;     // index into the point vector
  Eigen::Vector2d pixel = Eigen::Vector2d::Zero();  // undistorted keypoint (u, v)
  double u_right = -1.0;    // < 0: mono residual, else stereo [u, v, u_right]
  double inv_sigma2 = 1.0;  // 1 / sigma^2 of the keypoint's pyramid level
};

struct LocalBaOptions {
  double chi2_mono = 5.991;    // outlier threshold, Huber delta = sqrt of it
  double chi2_stereo = 7.815;
  int iterations_first = 5;    // with Huber kernels
  int iterations_second = 10;  // after dropping outliers, without the kernel
  int num_threads = 1;         // the local mapper shares the machine with tracking
  // Checked between solver iterations (and between the two stages); when it becomes true the
  // solver stops after the current iteration, keeping the progress made so far.
  const std::atomic<bool>* stop_requested = nullptr;
  // Diagnostics hook, called after every solver iteration with the stage (1 or 2), the iteration
  // number within the stage (0 = initial evaluation) and the current cost; runs before the stop
  // check. Empty = none.
  std::function<void(int stage, int iteration, double cost)> on_iteration;

  static LocalBaOptions FromConfig(const MappingOptions& mapping, const TrackingOptions& tracking) {
    LocalBaOptions options;
    options.chi2_mono = tracking.chi2_mono;
    options.chi2_stereo = tracking.chi2_stereo;
    options.iterations_first = mapping.ba_iterations_first;
    options.iterations_second = mapping.ba_iterations_second;
    return options;
  }
};

struct LocalBaResult {
  bool ran = false;           // false: empty problem, bad indices, or stop requested before start
  bool stopped_early = false; // the stop flag cut the optimisation short
  bool second_stage = false;  // the outlier-free stage ran
  // Indices into the observation vector whose chi2 exceeds the threshold (or whose point is
  // behind the camera) at the final estimate: erase these associations.
  std::vector<int> outlier_observations;
  int num_free_keyframes = 0;
  int num_fixed_keyframes = 0;  // after gauge fixing (the first keyframe is fixed when none is)
  int num_iterations = 0;       // both stages
  double initial_rmse_px = 0.0;  // RMS of the unweighted pixel error over all observations
  double final_rmse_px = 0.0;    // ... at the final estimate, over the inliers
  double time_ms = 0.0;  // wall clock
  double cpu_ms = 0.0;   // CPU time of the calling thread (the solvers run single-threaded by default)
};

// Optimises `keyframes` (free ones) and `points` in place. Observations with an out-of-range
// index make it throw std::invalid_argument (a programming error in the caller).
LocalBaResult RunLocalBundleAdjustment(std::vector<BaKeyframe>& keyframes, std::vector<BaPoint>& points,
                                       const std::vector<BaObservation>& observations,
                                       const ProjectionIntrinsics& intrinsics,
                                       const LocalBaOptions& options = LocalBaOptions());

}  // namespace voom
