#pragma once
// Fusion of map points into a keyframe by projection (ORB-SLAM2's Fuse): each point is
// projected with the keyframe's pose, and the best descriptor match among the keypoints near
// its projection, at its predicted scale and within the chi-square test of the reprojection
// (and virtual-stereo u_right where the keypoint has depth), takes it: as a new observation
// on a free keypoint, or merged with the point the keypoint already holds (the better
// observed of the two survives). Used by local mapping for the covisible neighbours and,
// after an object-verified drift correction, for the corrected window against the old map.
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
