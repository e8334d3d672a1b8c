#pragma once
// Trajectory evaluation with the semantics of the TUM RGB-D benchmark tools:
//   ATE  = evaluate_ate.py (associate.py matching, Horn alignment of positions, per-pair
//          position error after alignment),
//   RPE  = evaluate_rpe.py --fixed_delta (relative motions over a fixed delta, compared
//          without alignment).
// Both take world_from_cam poses (TUM files) and report the same numbers as the scripts
// (see the notes on each function for the few documented departures).
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Core>

#include "voom/io/trajectory.h"

namespace voom {

// Summary of a list of non-negative errors, as the TUM scripts print them: rmse =
// sqrt(mean(e^2)), mean, median (mean of the two middle values for an even count, like
// numpy.median), std = population standard deviation (numpy.std, ddof = 0), min, max.
struct ErrorStats {
  size_t count = 0;
  double rmse = 0, mean = 0, median = 0, std = 0, min = 0, max = 0;
};
// Throws std::invalid_argument on an empty list.
ErrorStats ComputeErrorStats(const std::vector<double>& values);

enum class AlignmentMode {
  kSE3,   // rotation + translation (Horn 1987; what evaluate_ate.py does)
  kSim3,  // rotation + translation + scale (Umeyama 1991)
};
// "se3" / "sim3"; throws InputError otherwise.
AlignmentMode ParseAlignmentMode(const std::string& text);
const char* AlignmentModeName(AlignmentMode mode);

// x_gt ~= scale * rotation * x_est + translation.
struct Sim3Alignment {
  Eigen::Matrix3d rotation = Eigen::Matrix3d::Identity();
  Eigen::Vector3d translation = Eigen::Vector3d::Zero();
  double scale = 1.0;
  Eigen::Vector3d Apply(const Eigen::Vector3d& x_est) const { return scale * (rotation * x_est) + translation; }
};

// Least-squares alignment of corresponding points: minimises sum |gt_i - (s R est_i + t)|^2
// (s = 1 for kSE3). With centred points p_i = est_i - mean(est), q_i = gt_i - mean(gt) and
// W = sum q_i p_i^T = U D V^T:  R = U S V^T with S = diag(1, 1, det(U V^T)) (no
// reflection), s = trace(D S) / sum |p_i|^2 (kSim3), t = mean(gt) - s R mean(est).
// Needs at least 2 points of equal count; throws std::invalid_argument otherwise.
Sim3Alignment AlignPositions(const std::vector<Eigen::Vector3d>& est, const std::vector<Eigen::Vector3d>& gt,
                             AlignmentMode mode);

// ---------------------------------------------------------------------------------------
// Absolute trajectory error.
struct AteOptions {
  double max_dt = 0.02;  // associate.py --max_difference (s): |t_gt - (t_est + offset)| < max_dt
  double offset = 0.0;   // added to the estimate's timestamps
  double scale = 1.0;    // applied to the estimate's positions before alignment
  AlignmentMode align = AlignmentMode::kSE3;
};

struct AtePair {
  double gt_time = 0, est_time = 0;
  double error = 0;                                   // |gt position - aligned estimated position| (m)
  Eigen::Vector3d residual = Eigen::Vector3d::Zero();  // aligned estimated position - gt position (m)
};

struct AteResult {
  ErrorStats stats;
  std::vector<AtePair> pairs;  // sorted by ground-truth time
  Sim3Alignment gt_from_est;   // the alignment found (scale includes AteOptions::scale only via s)
};

// Timestamps are deduplicated like the scripts' dicts (the last line of a stamp wins) and
// associated with AssociateTimestamps (associate.py's greedy matching by time difference).
// Throws InputError when fewer than 2 pairs associate (as evaluate_ate.py refuses).
AteResult ComputeAte(const std::vector<StampedPose>& groundtruth, const std::vector<StampedPose>& estimate,
                     const AteOptions& options = {});

// ---------------------------------------------------------------------------------------
// The error several runs of one sequence share (e.g. one method under a perturbation set).
// Each run is aligned to the ground truth on its own (ComputeAte). At the ground-truth stamps
// every run associates with, the runs' residuals r_k(t) (aligned estimate - truth) split into
// their mean m(t) and each run's deviation d_k(t) = r_k(t) - m(t). With K runs whose own errors
// are independent:
//   own_rmse    = sqrt(mean_t sum_k |d_k|^2 / (K - 1))   (a run's own error; ddof 1)
//   shared_rmse = sqrt(max(0, mean_t |m|^2 - own_rmse^2 / K))   (the mean keeps 1/K of it)
// so that a run's ATE^2 ~ shared^2 + own^2. When the shared part is most of every run's ATE,
// what the runs differ in barely moves the error: the rest comes from what they have in
// common (the sensor and its calibration, the ground truth, the method's own bias).
struct SharedErrorResult {
  size_t runs = 0;
  size_t stamps = 0;             // ground-truth stamps every run associates with
  std::vector<double> run_rmse;  // each run's ATE RMSE over those stamps
  double shared_rmse = 0, own_rmse = 0;
};
// Needs at least 2 runs; throws InputError otherwise, when a run does not associate
// (ComputeAte) or when fewer than 2 stamps are common to all runs.
SharedErrorResult ComputeSharedError(const std::vector<StampedPose>& groundtruth,
                                     const std::vector<std::vector<StampedPose>>& estimates,
                                     const AteOptions& options = {});

// ---------------------------------------------------------------------------------------
// Relative pose error.
enum class DeltaUnit {
  kSeconds,  // "s": delta in seconds between estimate timestamps
  kFrames,   // "f": delta in estimate poses
  kMeters,   // "m": delta in distance travelled by the estimate
  kRadians,  // "rad": delta in accumulated estimate rotation
  kDegrees,  // "deg"
};
const char* DeltaUnitName(DeltaUnit unit);

struct RpeOptions {
  double delta = 1.0;
  DeltaUnit unit = DeltaUnit::kSeconds;
  double offset = 0.0;  // added to the estimate's timestamps for the ground-truth look-up
  double scale = 1.0;   // applied to the estimate's relative translations
};
// Parses "1s", "1.5s", "10f", "0.5m", "10deg", "1rad" or a bare number (seconds).
// Throws InputError on anything else or a non-positive delta.
RpeOptions ParseRpeDelta(const std::string& text);

struct RpePair {
  double est_time_0 = 0, est_time_1 = 0, gt_time_0 = 0, gt_time_1 = 0;
  double trans_error = 0;    // m
  double rot_error_rad = 0;  // rad
};

struct RpeResult {
  RpeOptions options;
  std::vector<RpePair> pairs;
  ErrorStats trans;    // m
  ErrorStats rot_deg;  // degrees
};

// evaluate_rpe.py --fixed_delta semantics. For each estimate index i (sorted by time),
// j = closest index of (key_i + delta) in the estimate's keys (timestamps, frame numbers,
// travelled distance or rotation), found with the scripts' binary search; the pair is
// dropped when j is the last pose. Each estimate time is matched to the closest
// ground-truth time (same binary search); pairs where either is farther than twice the
// median ground-truth interval are dropped. With dE = inv(E_i) E_j (translation scaled by
// options.scale) and dG = inv(G_i) G_j the error is
//     error = dE * inv(dG)   (= ominus(ominus(E_j, E_i), ominus(G_j, G_i)) in the script),
// translational error = |translation(error)|, rotational = arccos((trace(R) - 1) / 2).
// Departure: evaluate_rpe.py randomly subsamples to 10000 pairs when there are more; this
// evaluates them all. Throws InputError when fewer than 2 pairs remain.
RpeResult ComputeRpe(const std::vector<StampedPose>& groundtruth, const std::vector<StampedPose>& estimate,
                     const RpeOptions& options = {});

// The scripts' find_closest_index: binary search over a sorted list that keeps the
// closest element among those it visits (both neighbours of t always are), the earliest
// visited one on ties, and returns an exact hit at once. Exposed for tests.
size_t FindClosestIndex(const std::vector<double>& sorted, double t);

}  // namespace voom
