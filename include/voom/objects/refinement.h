#pragma once
// Multi-view ellipsoid refinement (Ceres): minimises
//   J = sum_k rho(W2^2(E_obs,k, E_est,k)) (+ weak priors)
// over the object's centre, rotation (unit quaternion on its manifold) and log semi-axes
// (axes = exp(log_axes), so they stay positive), where E_est,k is the projection of the
// ellipsoid into observing keyframe k (observation model M1 or M2, see association.h)
// and rho is Huber's loss with scale `huber_px` (pixels of W2). Each observation
// contributes the 6-vector WassersteinResidual (|r|^2 = W2^2 exactly).
#include <vector>

#include "voom/core/camera.h"
#include "voom/core/rigid3.h"
#include "voom/objects/detection_filter.h"
#include "voom/objects/ellipse.h"
#include "voom/objects/ellipsoid.h"

namespace voom {

struct RefinementObservation {
  Rigid3 cam_from_world;
  PinholeCamera camera;  // intrinsics only (undistorted)
  Ellipse observed;      // undistorted, under the chosen model (M1: box-inscribed)
};

struct RefinementOptions {
  ObservationModel model = ObservationModel::kM2;
  double huber_px = 10.0;          // W2 beyond this many pixels counts linearly (outliers)
  int max_iterations = 50;
  // Priors towards the starting ellipsoid, in pixel-equivalents (a residual of 1 costs
  // like 1 px of W2): keep the problem well posed with a short baseline (e.g. pure
  // rotation, where depth and size are not separable) and are negligible otherwise.
  double center_prior_px_per_m = 10.0;  // residual = weight * |c - c0| (m)
  // residual = weight * |log a - log a0|: a 2x error in one semi-axis costs ~2 px of W2.
  // Measured on `voom synth --preset easy` (DA4 + M2) with the prior anchored at the
  // depth initialisation: mean 3D IoU 0.58 (weight 1), 0.59 (3).
  double log_axes_prior_px = 3.0;
  double min_axis = 0.005, max_axis = 10.0;  // metres, bounds of the semi-axes
  int min_observations = 3;        // fewer: not refined
};

struct RefinementSummary {
  bool refined = false;            // false: too few usable observations or the solver failed
  int observations_used = 0;       // with the object visible (projection an ellipse)
  double initial_cost = 0, final_cost = 0;  // Ceres cost (1/2 sum of robustified squares)
  int iterations = 0;
};

// Refines `ellipsoid` in place (left unchanged when not refined). Observations where the
// starting ellipsoid is not visible (behind / too close / not an ellipse) are skipped.
// The centre and axes priors pull towards `prior` when given, else towards the start.
RefinementSummary RefineEllipsoid(const std::vector<RefinementObservation>& observations, Ellipsoid* ellipsoid,
                                  const RefinementOptions& options = {}, const Ellipsoid* prior = nullptr);

}  // namespace voom
