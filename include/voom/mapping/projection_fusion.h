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

#include "voom/map/map.h"
#include "voom/tracking/projection_match.h"

namespace voom {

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
