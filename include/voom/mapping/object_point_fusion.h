#pragma once
// Object-guided fusion in local mapping (coarse-to-fine mapping, the M of the ablation).
//
// When a keyframe re-observes an object mapped long ago, the map points attached to that
// object may be ones no recent keyframe shares with it: drift has moved the recent map away
// from the old one, so projection-based fusion (a few pixels) cannot find them. Here the
// keypoints inside each associated detection are matched to the object's points by ORB
// descriptor, and the matches are verified in 3D: the keypoints' depths give camera-frame
// points, and a rigid consensus (rigid_consensus.h; hypotheses scored by the points' ages)
// keeps the set consistent with one camera pose. Verified old points gain the keyframe's observation, and a recent duplicate at the
// same keypoint is merged into the older point. Local BA then holds the new keyframe, its
// recent window and the earlier keyframes of those points in one problem: the link through
// which objects reduce drift.
#include <cstdint>
#include <functional>
#include <vector>

#include "voom/core/camera.h"
#include "voom/core/rigid3.h"
#include "voom/map/map.h"
#include "voom/tracking/rigid_consensus.h"
#include "voom/tracking/tracker.h"

namespace voom {

// A second opinion on a drift correction: the keyframe, the pose the verified old points agree
// on, the newest old keyframe and the old keyframes that observe the verified points (most of
// them first); false stops the correction.
using ConfirmCorrection = std::function<bool(const Keyframe&, const Rigid3&, int64_t, const std::vector<Keyframe*>&)>;

struct ObjectFusionOptions {
  int max_descriptor_distance = 50;  // TH_LOW
  float ratio = 0.8f;                // best / second best descriptor distance
  int min_inliers = 15;              // verified matches needed to fuse anything
  double min_inlier_ratio = 0.3;     // of the descriptor matches
  int iterations = 150;
  // Points created within this many keyframes of the keyframe are not "old": recent
  // points are the projection search's business.
  int64_t min_age_keyframes = 5;
  // The keyframe counts as drifted when its own pose explains fewer than this fraction of the
  // verified matches (the consensus's chi2 test).
  double drift_agreement = 0.5;
  // Drift correction before the merge (see FuseObjectPoints): larger corrections than these
  // are not drift but a wrong fit, and nothing is fused.
  double max_correction_translation = 0.3;  // m, at the keyframe's camera centre
  double max_correction_angle = 0.26;       // rad (15 degrees)
  // Optional (none: the verified points decide); when it says no, nothing is fused.
  ConfirmCorrection confirm_correction;
};

struct ObjectFusionResult {
  int matches = 0;   // descriptor matches offered to the check
  int inliers = 0;   // consistent with the consensus pose
  int added = 0;     // observations added to free keypoints
  int merged = 0;    // recent duplicates merged into old points
  bool accepted = false;
  bool drifted = false;   // the verified pose disagrees with the keyframe's (see drift_agreement)
  // The window correction (identity unless drifted): corrected_from_drifted, and what it moved.
  Rigid3 world_correction;
  double correction_shift = 0, correction_angle = 0;  // at the keyframe's camera centre: m, rad
  int corrected_keyframes = 0, corrected_points = 0;
  int64_t newest_old_keyframe = -1;  // the corrected keyframes are the ones after it
  bool correction_refused = false;  // drifted, but confirm_correction said no
};

// When the verified pose differs from the keyframe's (the recent map has drifted from the old
// one), the recent window is first moved rigidly onto the old map: the keyframe, its
// covisible keyframes and theirs that observe none of the verified old points, and the
// points only they observe. The correction is recorded in the map (the tracker moves its
// last frame with it). Local BA then starts from one consistent map instead of averaging two
// versions of the same place.
// Map locked by the caller. `sets` hold, per associated detection of the keyframe, its
// keypoint indices and the associated object's points.
// `check` holds the intrinsics and chi2 thresholds of the pose test (tracking's).
ObjectFusionResult FuseObjectPoints(Map& map, Keyframe* keyframe, const std::vector<ObjectPointCandidates>& sets,
                                    const PinholeCamera& camera, const PoseConsensus& check,
                                    const ObjectFusionOptions& options);

}  // namespace voom
