#pragma once
// Read-only matching of map points at their projection into a frame or keyframe, with the gates
// of ORB-SLAM2's Fuse (predicted scale, chi-square test of the reprojection and of the virtual
// u_right, TH_LOW), and the old map's vote between two poses built on it. Mapping fuses with it
// (mapping/projection_fusion.h) and asks it before a drift correction; tracking asks it before a
// frame takes the pose of the objects' points.
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <vector>

#include "voom/core/camera.h"
#include "voom/core/config.h"
#include "voom/features/frame_features.h"
#include "voom/map/map.h"
#include "voom/tracking/pose_optimizer.h"

namespace voom {

struct ProjectionFusionParams {
  PinholeCamera camera;               // undistorted pinhole
  ProjectionIntrinsics intrinsics;    // bf and the u_right weight
  double chi2_mono = 5.991, chi2_stereo = 7.815;
  int max_descriptor_distance = 50;   // TH_LOW
  float radius = 3.0f;                // search radius at level 0, px

  // Tracking's chi-square thresholds and TH_LOW, the default radius.
  static ProjectionFusionParams FromTracking(const PinholeCamera& camera, const ProjectionIntrinsics& intrinsics,
                                             const TrackingOptions& tracking) {
    ProjectionFusionParams p;
    p.camera = camera;
    p.intrinsics = intrinsics;
    p.chi2_mono = tracking.chi2_mono;
    p.chi2_stereo = tracking.chi2_stereo;
    p.max_descriptor_distance = tracking.match_threshold_low;
    return p;
  }
};

// Chi-square test of a projection (u, v, u_right) against keypoint `index` of `f`,
// stereo-style (u_right weighted as in BA) when the keypoint has depth. T is the caller's
// precision.
template <typename T>
bool WithinFusionChi2(const FrameFeatures& f, size_t index, T u, T v, T u_right, const ProjectionFusionParams& params) {
  const cv::KeyPoint& kp = f.keypoints_undistorted[index];
  const double sigma2 = f.scales.level_sigma2[size_t(kp.octave)];
  const T du = u - T(kp.pt.x), dv = v - T(kp.pt.y);
  double e2 = du * du + dv * dv;
  if (!f.HasDepth(index)) return e2 <= params.chi2_mono * sigma2;
  const double ur_error = params.intrinsics.disparity_weight * (u_right - T(f.u_right[index]));
  e2 += ur_error * ur_error;
  return e2 <= params.chi2_stereo * sigma2;
}

// The keypoint of `f` that `p` matches at its projection under `cam_from_world` (camera centre
// `center`; the gates above), or -1. `window` is scratch space.
int MatchAtProjection(const FrameFeatures& f, const Rigid3& cam_from_world, const Eigen::Vector3d& center,
                      const MapPoint& p, const ProjectionFusionParams& params, std::vector<int>* window);

// How many of `points` match a keypoint of `f` at their projection under `cam_from_world`
// (whether or not the keypoint holds a point already). Read-only.
int CountProjectionMatches(const FrameFeatures& f, const Rigid3& cam_from_world, const std::vector<MapPoint*>& points,
                           const ProjectionFusionParams& params);

// The points of the old map around a place: those of the `seeds` made up to `newest_old`
// and of up to `second_neighbours` of each one's best covisibles made up to then.
std::vector<MapPoint*> PointsOfOldKeyframes(const std::vector<Keyframe*>& seeds, int64_t newest_old,
                                            size_t second_neighbours);

// The keyframes that observe `points`, made up to `newest_old`, most observations first (ties
// by id).
std::vector<Keyframe*> ObserversByCount(const std::vector<const MapPoint*>& points, int64_t newest_old);

// The old map's say on a pose that an object's verified points propose for a keyframe (mapping's
// drift correction) or a frame (tracking's snap) with features `f` and pose `own`: the points of
// the old keyframes that observe them (`observers`, ObserversByCount: up to `neighbours` of them,
// plus up to `second_neighbours` best covisibles of each, all made up to `newest_old`), matched
// at their projection under the proposed (corrected) pose and under the own one. Read-only; map
// locked by the caller.
struct OldMapVote {
  size_t old_points = 0;
  int at_corrected = 0, at_own = 0;
  // The old map matches the keyframe significantly better at the corrected pose: by more than
  // two standard deviations of the difference of two counts (Poisson, variance = the count).
  // Two poses that explain the old map about as well leave the choice to neither.
  bool Confirms() const { return at_corrected - at_own > 2 * std::sqrt(double(at_corrected + at_own)); }
};
OldMapVote VoteOfTheOldMap(const FrameFeatures& f, const Rigid3& own, const Rigid3& corrected, int64_t newest_old,
                           const std::vector<Keyframe*>& observers, size_t neighbours, size_t second_neighbours,
                           const ProjectionFusionParams& params);

}  // namespace voom
