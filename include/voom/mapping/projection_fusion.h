#pragma once
// Fusion of map points into a keyframe by projection (ORB-SLAM2's Fuse): each point is
// projected with the keyframe's pose, and the best descriptor match among the keypoints near
// its projection, at its predicted scale and within the chi-square test of the reprojection
// (and virtual-stereo u_right where the keypoint has depth), takes it: as a new observation
// on a free keypoint, or merged with the point the keypoint already holds (the better
// observed of the two survives). Used by local mapping for the covisible neighbours and,
// after an object-verified drift correction, for the corrected window against the old map.
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <vector>

#include "voom/core/camera.h"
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

// The old map's say on a drift correction that an object's verified points propose for
// `keyframe`: the points of the old keyframes that observe them (up to `neighbours`, most
// observations first, made up to `newest_old`; plus up to `second_neighbours` best covisibles
// of each made up to then), matched at their projection under the corrected pose and under the
// keyframe's own. Read-only; map locked by the caller.
struct OldMapVote {
  size_t old_points = 0;
  int at_corrected = 0, at_own = 0;
  // The old map matches the keyframe significantly better at the corrected pose: by more than
  // two standard deviations of the difference of two counts (Poisson, variance = the count).
  // Two poses that explain the old map about as well leave the choice to neither.
  bool Confirms() const { return at_corrected - at_own > 2 * std::sqrt(double(at_corrected + at_own)); }
};
OldMapVote VoteOfTheOldMap(const Keyframe& keyframe, const Rigid3& corrected, int64_t newest_old,
                           const std::vector<Keyframe*>& observers, size_t neighbours, size_t second_neighbours,
                           const ProjectionFusionParams& params);

// Projects `points` into `keyframe` and fuses them (see above). Map locked by the caller.
// Returns the points fused.
int FuseByProjection(Map& map, Keyframe* keyframe, const std::vector<MapPoint*>& points,
                     const ProjectionFusionParams& params);

// After a drift correction has moved the keyframes made after `newest_old` onto the old map
// (object_point_fusion.h), the drifted copy of the place still sits beside the old map, point
// for point, out of reach of the neighbours' fusion (the corrected keyframes' neighbours are
// each other). Here the points of the old keyframes around the place (up to `neighbours` of
// `keyframe`'s covisible keyframes made up to `newest_old`, and up to `second_neighbours` of
// theirs made before it) are fused into every corrected keyframe, so the copies merge into the old
// points. Connections and the points' normals are updated. Map locked by the caller. Returns
// the points fused.
int FuseCorrectedWindow(Map& map, Keyframe* keyframe, int64_t newest_old, size_t neighbours,
                        size_t second_neighbours, const ProjectionFusionParams& params);

}  // namespace voom
