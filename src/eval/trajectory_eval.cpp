#include "voom/eval/trajectory_eval.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <map>
#include <stdexcept>

#include <Eigen/Geometry>
#include <Eigen/SVD>

#include "voom/core/error.h"
#include "voom/io/tum_sequence.h"

namespace voom {

ErrorStats ComputeErrorStats(const std::vector<double>& values) {
  if (values.empty()) throw std::invalid_argument("ComputeErrorStats: empty list");
  ErrorStats s;
  s.count = values.size();
  const double n = static_cast<double>(values.size());
  double sum = 0, sum_sq = 0;
  for (double v : values) {
    sum += v;
    sum_sq += v * v;
  }
  s.rmse = std::sqrt(sum_sq / n);
  s.mean = sum / n;
  // Population variance around the mean (numpy.std with ddof = 0), two-pass for accuracy.
  double var = 0;
  for (double v : values) var += (v - s.mean) * (v - s.mean);
  s.std = std::sqrt(var / n);
  std::vector<double> sorted = values;
  std::sort(sorted.begin(), sorted.end());
  const size_t mid = sorted.size() / 2;
  s.median = (sorted.size() % 2 == 1) ? sorted[mid] : 0.5 * (sorted[mid - 1] + sorted[mid]);
  s.min = sorted.front();
  s.max = sorted.back();
  return s;
}

AlignmentMode ParseAlignmentMode(const std::string& text) {
  if (text == "se3" || text == "SE3") return AlignmentMode::kSE3;
  if (text == "sim3" || text == "Sim3" || text == "SIM3") return AlignmentMode::kSim3;
  throw InputError("unknown alignment '" + text + "' (expected se3 or sim3)");
}

const char* AlignmentModeName(AlignmentMode mode) { return mode == AlignmentMode::kSim3 ? "sim3" : "se3"; }

Sim3Alignment AlignPositions(const std::vector<Eigen::Vector3d>& est, const std::vector<Eigen::Vector3d>& gt,
                             AlignmentMode mode) {
  if (est.size() != gt.size()) throw std::invalid_argument("AlignPositions: point counts differ");
  if (est.size() < 2) throw std::invalid_argument("AlignPositions: needs at least 2 point pairs");
  const double n = static_cast<double>(est.size());
  Eigen::Vector3d mean_est = Eigen::Vector3d::Zero(), mean_gt = Eigen::Vector3d::Zero();
  for (size_t i = 0; i < est.size(); ++i) {
    mean_est += est[i];
    mean_gt += gt[i];
  }
  mean_est /= n;
  mean_gt /= n;
  // W = sum q p^T (q: centred ground truth, p: centred estimate). Horn's / Umeyama's
  // closed form: the rotation maximising trace(R^T W) is U S V^T.
  Eigen::Matrix3d w = Eigen::Matrix3d::Zero();
  double sum_p_sq = 0;
  for (size_t i = 0; i < est.size(); ++i) {
    const Eigen::Vector3d p = est[i] - mean_est;
    const Eigen::Vector3d q = gt[i] - mean_gt;
    w += q * p.transpose();
    sum_p_sq += p.squaredNorm();
  }
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(w, Eigen::ComputeFullU | Eigen::ComputeFullV);
  const Eigen::Matrix3d& u = svd.matrixU();
  const Eigen::Matrix3d& v = svd.matrixV();
  Eigen::Vector3d s_diag(1, 1, 1);
  if (u.determinant() * v.determinant() < 0) s_diag.z() = -1;  // forbid a reflection
  Sim3Alignment out;
  out.rotation = u * s_diag.asDiagonal() * v.transpose();
  if (mode == AlignmentMode::kSim3) {
    if (!(sum_p_sq > 0)) throw std::invalid_argument("AlignPositions: estimate positions are all equal");
    out.scale = svd.singularValues().dot(s_diag) / sum_p_sq;
  }
  out.translation = mean_gt - out.scale * (out.rotation * mean_est);
  return out;
}

namespace {

// Timestamp -> pose with the last line of a repeated stamp winning, sorted by time: what
// the scripts get from dict(...) followed by sorted(keys).
struct SortedTrajectory {
  std::vector<double> stamps;
  std::vector<Rigid3> poses;
};

SortedTrajectory Dedup(const std::vector<StampedPose>& poses) {
  std::map<double, Rigid3> by_time;
  for (const auto& p : poses) by_time[p.timestamp] = p.world_from_cam;
  SortedTrajectory out;
  for (const auto& [t, pose] : by_time) {
    out.stamps.push_back(t);
    out.poses.push_back(pose);
  }
  return out;
}

double RotationAngleFromTrace(const Eigen::Matrix3d& r) {
  // evaluate_rpe.py compute_angle: arccos of (trace - 1) / 2 clamped to [-1, 1].
  return std::acos(std::min(1.0, std::max(-1.0, (r.trace() - 1.0) / 2.0)));
}

Eigen::Matrix4d RigidInverse(const Eigen::Matrix4d& m) {
  Eigen::Matrix4d inv = Eigen::Matrix4d::Identity();
  inv.topLeftCorner<3, 3>() = m.topLeftCorner<3, 3>().transpose();
  inv.topRightCorner<3, 1>() = -(inv.topLeftCorner<3, 3>() * m.topRightCorner<3, 1>());
  return inv;
}

}  // namespace

AteResult ComputeAte(const std::vector<StampedPose>& groundtruth, const std::vector<StampedPose>& estimate,
                     const AteOptions& options) {
  if (groundtruth.empty()) throw InputError("ATE: the ground-truth trajectory is empty");
  if (estimate.empty()) throw InputError("ATE: the estimated trajectory is empty");
  const SortedTrajectory gt = Dedup(groundtruth);
  const SortedTrajectory est = Dedup(estimate);
  std::vector<double> est_shifted(est.stamps.size());
  for (size_t i = 0; i < est.stamps.size(); ++i) est_shifted[i] = est.stamps[i] + options.offset;
  const auto matches = AssociateTimestamps(gt.stamps, est_shifted, options.max_dt, "ATE: ground truth and estimate");
  if (matches.size() < 2) {
    throw InputError("ATE: only " + std::to_string(matches.size()) +
                     " ground-truth / estimate timestamp pairs lie within " + std::to_string(options.max_dt) +
                     " s of each other (need at least 2): do the files belong to the same sequence?");
  }
  std::vector<Eigen::Vector3d> gt_xyz, est_xyz;
  for (const auto& [a, b] : matches) {
    gt_xyz.push_back(gt.poses[a].translation());
    est_xyz.push_back(est.poses[b].translation() * options.scale);
  }
  AteResult result;
  try {
    result.gt_from_est = AlignPositions(est_xyz, gt_xyz, options.align);
  } catch (const std::invalid_argument& e) {
    throw InputError(std::string("ATE: cannot align the trajectories: ") + e.what());
  }
  std::vector<double> errors;
  for (size_t k = 0; k < matches.size(); ++k) {
    const Eigen::Vector3d residual = result.gt_from_est.Apply(est_xyz[k]) - gt_xyz[k];
    errors.push_back(residual.norm());
    result.pairs.push_back({gt.stamps[matches[k].first], est.stamps[matches[k].second], residual.norm(), residual});
  }
  result.stats = ComputeErrorStats(errors);
  return result;
}

SharedErrorResult ComputeSharedError(const std::vector<StampedPose>& groundtruth,
                                     const std::vector<std::vector<StampedPose>>& estimates,
                                     const AteOptions& options) {
  const size_t runs = estimates.size();
  if (runs < 2) throw InputError("shared error: needs at least 2 runs, got " + std::to_string(runs));
  // Per ground-truth stamp: the runs' residuals, in run order.
  std::map<double, std::vector<Eigen::Vector3d>> by_stamp;
  for (size_t k = 0; k < runs; ++k) {
    AteResult ate;
    try {
      ate = ComputeAte(groundtruth, estimates[k], options);
    } catch (const InputError& e) {
      throw InputError("shared error, run " + std::to_string(k + 1) + ": " + e.what());
    }
    for (const AtePair& pair : ate.pairs) {
      auto& residuals = by_stamp[pair.gt_time];
      if (residuals.size() == k) residuals.push_back(pair.residual);  // each run once per stamp
    }
  }
  SharedErrorResult result;
  result.runs = runs;
  result.run_rmse.assign(runs, 0.0);
  double mean_sq = 0, deviation_sq = 0;
  for (const auto& [stamp, residuals] : by_stamp) {
    if (residuals.size() != runs) continue;
    ++result.stamps;
    Eigen::Vector3d mean = Eigen::Vector3d::Zero();
    for (const Eigen::Vector3d& r : residuals) mean += r / double(runs);
    mean_sq += mean.squaredNorm();
    for (size_t k = 0; k < runs; ++k) {
      deviation_sq += (residuals[k] - mean).squaredNorm();
      result.run_rmse[k] += residuals[k].squaredNorm();
    }
  }
  if (result.stamps < 2)
    throw InputError("shared error: only " + std::to_string(result.stamps) +
                     " ground-truth stamps are common to all runs (need at least 2): are they runs of one sequence?");
  const double n = double(result.stamps), K = double(runs);
  for (double& rmse : result.run_rmse) rmse = std::sqrt(rmse / n);
  const double own_sq = deviation_sq / (n * (K - 1));
  result.own_rmse = std::sqrt(own_sq);
  result.shared_rmse = std::sqrt(std::max(0.0, mean_sq / n - own_sq / K));
  return result;
}

const char* DeltaUnitName(DeltaUnit unit) {
  switch (unit) {
    case DeltaUnit::kSeconds: return "s";
    case DeltaUnit::kFrames: return "f";
    case DeltaUnit::kMeters: return "m";
    case DeltaUnit::kRadians: return "rad";
    case DeltaUnit::kDegrees: return "deg";
  }
  return "s";
}

RpeOptions ParseRpeDelta(const std::string& text) {
  RpeOptions options;
  const char* begin = text.c_str();
  char* end = nullptr;
  const double value = std::strtod(begin, &end);
  const std::string unit = (end && end != begin) ? std::string(end) : std::string();
  if (end == begin || !std::isfinite(value) || !(value > 0))
    throw InputError("--rpe-delta '" + text + "': expected a positive number with a unit, e.g. 1s or 10f");
  if (unit.empty() || unit == "s") {
    options.unit = DeltaUnit::kSeconds;
  } else if (unit == "f") {
    options.unit = DeltaUnit::kFrames;
  } else if (unit == "m") {
    options.unit = DeltaUnit::kMeters;
  } else if (unit == "rad") {
    options.unit = DeltaUnit::kRadians;
  } else if (unit == "deg") {
    options.unit = DeltaUnit::kDegrees;
  } else {
    throw InputError("--rpe-delta '" + text + "': unknown unit '" + unit + "' (expected s, f, m, rad or deg)");
  }
  options.delta = value;
  return options;
}

size_t FindClosestIndex(const std::vector<double>& sorted, double t) {
  size_t beginning = 0, end = sorted.size(), best = 0;
  double difference = std::abs(sorted[0] - t);
  while (beginning < end) {
    const size_t middle = (beginning + end) / 2;
    const double d = std::abs(sorted[middle] - t);
    if (d < difference) {
      difference = d;
      best = middle;
    }
    if (sorted[middle] == t) return middle;
    if (sorted[middle] > t) {
      end = middle;
    } else {
      beginning = middle + 1;
    }
  }
  return best;
}

RpeResult ComputeRpe(const std::vector<StampedPose>& groundtruth, const std::vector<StampedPose>& estimate,
                     const RpeOptions& options) {
  if (groundtruth.size() < 2) throw InputError("RPE: the ground-truth trajectory needs at least 2 poses");
  if (estimate.size() < 2) throw InputError("RPE: the estimated trajectory needs at least 2 poses");
  if (!(options.delta > 0)) throw InputError("RPE: delta must be positive");
  const SortedTrajectory gt = Dedup(groundtruth);
  const SortedTrajectory est = Dedup(estimate);
  if (gt.stamps.size() < 2 || est.stamps.size() < 2)
    throw InputError("RPE: both trajectories need at least 2 distinct timestamps");
  const size_t n = est.stamps.size();

  // Overlap check of the script: round trips est -> closest gt -> closest est must reach
  // at least 2 distinct estimate stamps.
  {
    std::vector<double> returned;
    for (double t_est : est.stamps) {
      const double t_gt = gt.stamps[FindClosestIndex(gt.stamps, t_est + options.offset)];
      const double t_back = est.stamps[FindClosestIndex(est.stamps, t_gt - options.offset)];
      if (std::find(returned.begin(), returned.end(), t_back) == returned.end()) returned.push_back(t_back);
      if (returned.size() >= 2) break;
    }
    if (returned.size() < 2)
      throw InputError("RPE: the timestamps of the ground truth and the estimate barely overlap");
  }

  // The key along which delta is measured.
  std::vector<double> index_est(n);
  std::vector<Eigen::Matrix4d> est_m(n), gt_m(gt.poses.size());
  for (size_t i = 0; i < n; ++i) est_m[i] = est.poses[i].Matrix();
  for (size_t i = 0; i < gt.poses.size(); ++i) gt_m[i] = gt.poses[i].Matrix();
  switch (options.unit) {
    case DeltaUnit::kSeconds:
      index_est = est.stamps;
      break;
    case DeltaUnit::kFrames:
      for (size_t i = 0; i < n; ++i) index_est[i] = static_cast<double>(i);
      break;
    case DeltaUnit::kMeters:
    case DeltaUnit::kRadians:
    case DeltaUnit::kDegrees: {
      // Accumulated motion between consecutive estimate poses, inv(E_{k+1}) E_k.
      const double angle_scale = options.unit == DeltaUnit::kDegrees ? 180.0 / M_PI : 1.0;
      index_est[0] = 0;
      for (size_t k = 0; k + 1 < n; ++k) {
        const Eigen::Matrix4d motion = RigidInverse(est_m[k + 1]) * est_m[k];
        const double step = options.unit == DeltaUnit::kMeters
                                ? motion.topRightCorner<3, 1>().norm()
                                : RotationAngleFromTrace(motion.topLeftCorner<3, 3>()) * angle_scale;
        index_est[k + 1] = index_est[k] + step;
      }
      break;
    }
  }

  std::vector<std::pair<size_t, size_t>> pairs;
  for (size_t i = 0; i < n; ++i) {
    const size_t j = FindClosestIndex(index_est, index_est[i] + options.delta);
    if (j != n - 1) pairs.emplace_back(i, j);
  }

  std::vector<double> intervals;
  for (size_t k = 0; k + 1 < gt.stamps.size(); ++k) intervals.push_back(gt.stamps[k + 1] - gt.stamps[k]);
  const double gt_max_time_difference = 2.0 * ComputeErrorStats(intervals).median;

  RpeResult result;
  result.options = options;
  std::vector<double> trans, rot_deg;
  for (const auto& [i, j] : pairs) {
    const size_t g0 = FindClosestIndex(gt.stamps, est.stamps[i] + options.offset);
    const size_t g1 = FindClosestIndex(gt.stamps, est.stamps[j] + options.offset);
    if (std::abs(gt.stamps[g0] - (est.stamps[i] + options.offset)) > gt_max_time_difference ||
        std::abs(gt.stamps[g1] - (est.stamps[j] + options.offset)) > gt_max_time_difference)
      continue;
    Eigen::Matrix4d est_rel = RigidInverse(est_m[i]) * est_m[j];  // est_i_from_est_j
    est_rel.topRightCorner<3, 1>() *= options.scale;
    const Eigen::Matrix4d gt_rel = RigidInverse(gt_m[g0]) * gt_m[g1];  // gt_i_from_gt_j
    const Eigen::Matrix4d error = est_rel * RigidInverse(gt_rel);
    RpePair p;
    p.est_time_0 = est.stamps[i];
    p.est_time_1 = est.stamps[j];
    p.gt_time_0 = gt.stamps[g0];
    p.gt_time_1 = gt.stamps[g1];
    p.trans_error = error.topRightCorner<3, 1>().norm();
    p.rot_error_rad = RotationAngleFromTrace(error.topLeftCorner<3, 3>());
    result.pairs.push_back(p);
    trans.push_back(p.trans_error);
    rot_deg.push_back(p.rot_error_rad * 180.0 / M_PI);
  }
  if (result.pairs.size() < 2) {
    char message[256];
    std::snprintf(message, sizeof(message),
                  "RPE: fewer than 2 pose pairs %g %s apart have ground truth within %g s: do the files belong to "
                  "the same sequence, and is the delta shorter than the trajectory?",
                  options.delta, DeltaUnitName(options.unit), gt_max_time_difference);
    throw InputError(message);
  }
  result.trans = ComputeErrorStats(trans);
  result.rot_deg = ComputeErrorStats(rot_deg);
  return result;
}

}  // namespace voom
