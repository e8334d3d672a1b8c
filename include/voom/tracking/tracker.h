#pragma once
// ORB-SLAM2-style RGB-D tracking (no loop closure): constant-velocity motion model with
// projection matching, reference-keyframe fallback by descriptor matching, local-map
// tracking, keyframe decision and relocalisation. Objects plug in through
// ObjectGuide: extra matches before the first pose optimisation (coarse-to-fine).
#include <functional>
#include <limits>
#include <memory>
#include <optional>
#include <utility>
#include <vector>

#include "voom/core/config.h"
#include "voom/core/timing.h"
#include "voom/features/frame_features.h"
#include "voom/features/orb_matcher.h"
#include "voom/map/map.h"
#include "voom/tracking/frame.h"
#include "voom/tracking/keyframe_sink.h"
#include "voom/tracking/track_state.h"
#include "voom/tracking/pose_optimizer.h"
#include "voom/tracking/projection_match.h"

namespace voom {

// Map points an object offers to a frame: keypoints inside the object's detection are
// matched against them by descriptor (they may have been seen long ago).
struct ObjectPointCandidates {
  std::vector<int> keypoint_indices;   // keypoints of the frame inside the detection
  std::vector<MapPoint*> points;       // map points attached to the associated object
};

class ObjectGuide {
 public:
  virtual ~ObjectGuide() = default;
  // Called with the map locked and the frame's predicted pose. Returns candidate sets.
  virtual std::vector<ObjectPointCandidates> CandidatesFor(const Frame& frame) = 0;
  // Called after a keyframe has been created from `frame` (map locked).
  virtual void OnKeyframe(Keyframe* keyframe, const Frame& frame) = 0;
  // True when mapping fuses the objects' old points into keyframes and corrects drift
  // (object_point_fusion.h): the tracker then hands drift over to it instead of matching
  // old points against a drifted pose.
  virtual bool FusesInMapping() const { return false; }
};

// One tracked frame, stored relative to its reference keyframe so that the final
// trajectory follows the keyframes' optimised poses.
// Object-guided matches over a run: how many were made per frame, how many survived the
// first pose optimisation, and how old (in keyframes) the surviving points were.
struct GuidedMatchStats {
  std::vector<double> per_frame;      // matches offered through objects, every tracked frame
  std::vector<double> age_keyframes;  // per surviving match
  std::vector<double> local_map_keyframes;  // keyframes joining the local map through objects, per frame
  size_t frames = 0;                  // frames with at least one guided match
  size_t inliers = 0;                 // guided matches that survived the first optimisation
  size_t drift_frames = 0;            // frames whose objects' old points showed drift
  size_t snaps = 0;                   // drift frames given the pose of the objects' old points
  size_t snaps_refused = 0;           // drift frames whose snap the map around the points refused
};

struct TrackedFrameRecord {
  double timestamp = 0;
  Keyframe* reference = nullptr;
  Rigid3 cam_from_reference;
  std::string rgb_path, depth_path;  // relative to the sequence folder
};

class Tracker {
 public:
  Tracker(const SystemConfig& config, Map& map, StageTimer& timer);

  void SetKeyframeSink(KeyframeSink* sink) { sink_ = sink; }
  void SetObjectGuide(ObjectGuide* guide) { object_guide_ = guide; }

  // Tracks one frame. `color` BGR 8-bit, `depth` CV_32F metres. Returns the state
  // (kRelocalised: tracked again after being lost).
  // `features`, when given, are the frame's features already extracted (with an extractor
  // of the same config, e.g. on a prefetch thread, in `extraction_ms`); otherwise the
  // tracker extracts them.
  // `depth_timestamp` is the depth image's own time (NaN = the colour image's; see
  // Tracking.depthTimeCompensation).
  TrackState Track(double timestamp, const cv::Mat& color, const cv::Mat& depth, const std::string& rgb_path,
                   const std::string& depth_path, std::optional<FrameFeatures> features = std::nullopt,
                   double extraction_ms = 0.0, double depth_timestamp = std::numeric_limits<double>::quiet_NaN());
  const Frame& LastFrame() const { return last_frame_; }
  // Keyframe created by the last Track() call, or nullptr.
  Keyframe* LastCreatedKeyframe() const { return created_keyframe_; }

  // Every tracked frame at its final pose, through its reference keyframe's current
  // (optimised) pose, with its image paths. Call with local mapping finished.
  std::vector<FrameData> TrackedFrames() const;

  size_t num_relocalisations() const { return num_relocalisations_; }
  // Frames tracked by descriptor matching after a weak motion-model search (TrackLastFrameByDescriptor).
  size_t num_descriptor_recoveries() const { return num_descriptor_recoveries_; }
  const GuidedMatchStats& guided_stats() const { return guided_stats_; }

 private:
  // Tracking.depthTimeCompensation: re-reads the frame's depth at the keypoints' positions at
  // the depth image's time, predicted by the motion model. Returns the milliseconds it took.
  double CompensateDepthTime(Frame& frame, double depth_timestamp);
  // Tracking.rollingShutterReadout: keypoints moved to the middle row's time by the motion
  // model's rotation (needs a motion model; the first frames and those after a loss keep theirs).
  void CompensateRollingShutter(Frame& frame);
  bool Initialise(Frame& frame);
  // The constant-velocity prediction of this frame's pose from the last frame's.
  Rigid3 MotionModelPrediction() const;
  bool TrackWithMotionModel(Frame& frame);
  // Window-free descriptor matches (ratio test, rotation check) from the frame's keypoints to
  // `source`'s good map points (`source_outliers`: also skipped when given): per frame keypoint,
  // the matched source keypoint or -1.
  std::vector<int> MatchMapPointsByDescriptor(const Frame& frame, const FrameFeatures& source,
                                              const std::vector<MapPoint*>& source_points,
                                              const std::vector<bool>* source_outliers, float ratio) const;
  // Those matches (ratio kDescriptorRatio) taken as the frame's map points.
  void AssignDescriptorMatches(Frame& frame, const FrameFeatures& source, const std::vector<MapPoint*>& source_points,
                               const std::vector<bool>* source_outliers) const;
  // The frame-to-frame projection search of the last frame's points from `predicted`, then the pose.
  bool TrackLastFrameFrom(Frame& frame, const Rigid3& predicted);
  bool TrackReferenceKeyframe(Frame& frame);
  // After a weak motion-model search (`motion_model_ok` = it succeeded): matches the last
  // frame's points by descriptor alone, takes the pose they give as a new prediction for the
  // projection search and keeps that search if it tracks more points than the motion model's,
  // else restores the motion model's. Returns whether the frame is tracked.
  bool TrackLastFrameByDescriptor(Frame& frame, bool motion_model_ok);
  // A frame's matches and pose with the tracker's per-frame object matches, to try two searches.
  struct MatchState {
    Rigid3 cam_from_world;
    bool has_pose = false;
    std::vector<MapPoint*> points;
    std::vector<bool> outliers, guided;
    bool object_drift = false;
    std::vector<std::pair<int, MapPoint*>> object_matches;
    std::vector<MapPoint*> object_points;
  };
  MatchState SaveMatchState(const Frame& frame) const;
  void RestoreMatchState(Frame& frame, MatchState state);
  bool Relocalise(Frame& frame);
  bool TrackLocalMap(Frame& frame);
  void AddObjectGuidedMatches(Frame& frame);
  // What the offered (keypoint, old point) matches say about the frame's pose: the pose
  // they agree on (rigid_consensus.h), the ones the frame's pose explains, and drift when
  // they agree on a pose and the frame's explains fewer than half of them.
  struct ObjectPointCheck {
    bool decided = false;   // enough of them agree on one pose
    bool drift = false;
    // Drift of the map, not only of the frame: the newest keyframe observing the agreeing old
    // points is older than the last keyframe (the keyframes since then are the drifted copy).
    bool map_drifted = false;
    // Most of the agreeing old points (not one) are unseen by the last keyframe.
    bool mostly_old = false;
    int64_t newest_observer = -1;  // of the agreeing old points
    Rigid3 cam_from_world;  // the pose they agree on (decided only)
    std::vector<size_t> consensus, agreeing;  // indices into the matches
  };
  ObjectPointCheck CheckObjectPoints(const Frame& frame, const std::vector<std::pair<int, MapPoint*>>& matches) const;
  // Objects in odometry only: the old points that agree with the frame's pose become guided
  // matches.
  void GuideByObjectPoints(Frame& frame, const ObjectPointCheck& check);
  // On drift the frame takes the old points' pose: always in odometry only, and in the mapping
  // modes when only the frame is off (the map's drift is mapping's to correct).
  void SnapToObjectPoints(Frame& frame, const ObjectPointCheck& check);
  // Before a snap (Tracking.confirmSnapByMap): the map around the agreeing old points matches the
  // frame significantly better at their pose than at the frame's own (OldMapVote). Map locked.
  bool MapConfirmsSnap(const Frame& frame, const ObjectPointCheck& check) const;
  bool IsStale(const Keyframe* kf) const { return kf->id > stale_after_id_ && kf->id <= stale_until_id_; }
  void CountGuidedMatches(const Frame& frame);
  void UpdateLocalMap(Frame& frame);
  int SearchLocalPoints(Frame& frame);
  // Optimises the frame pose from its matches, flags outliers. Returns inliers.
  int OptimizeFramePose(Frame& frame);
  int OptimizeFramePose(Frame& frame, const PoseOptimizerOptions& options);
  // Drops outlier matches. Returns the number of remaining matches to points seen by keyframes.
  int DiscardOutliers(Frame& frame);
  int SearchLastFrameByProjection(Frame& frame, float radius);
  // Matches projected candidates into the frame's unmatched keypoints; returns how many.
  int AssignProjectionMatches(Frame& frame, const std::vector<ProjectionCandidate>& candidates,
                              const std::vector<MapPoint*>& sources, const ProjectionSearchOptions& options);
  bool NeedNewKeyframe(const Frame& frame) const;
  void CreateNewKeyframe(Frame& frame);
  // Creates map points in `keyframe` from its closest depth keypoints (RGB-D).
  void CreatePointsFromDepth(Keyframe* keyframe, Frame& frame, bool initial);
  // Rolling shutter: keypoints moved to the middle row's time under `rate` (rotation rad/s,
  // then translation m/s, camera frame), and the rate re-estimated from the frame's first
  // pose and, with Tracking.shutterRateSigma, from its local-map pose (see tracker.cpp).
  void MoveToMiddleRow(Frame& frame, const Vector6d& rate) const;
  // The shear's rate of a camera motion `cam_from_previous` over `interval` seconds; the
  // translation is zero without Tracking.shutterTranslation.
  Vector6d ShutterRate(const Rigid3& cam_from_previous, double interval) const;
  void RefineRollingShutter(Frame& frame, bool after_local_map);
  // The rotation rate the shear of the frame's inlier matches shows, with `prior` as its
  // prior and the translational rate `velocity` held fixed.
  Eigen::Vector3d ShutterRateFromMatches(const Frame& frame, const Eigen::Vector3d& prior,
                                         const Eigen::Vector3d& velocity) const;
  // Once, at the first velocity: the first keyframe's shear removed (see tracker.cpp).
  bool CorrectInitialKeyframe(Frame& frame);
  bool IsInFrustum(MapPoint* point, const Frame& frame, float min_view_cos) const;
  std::array<uint8_t, 3> ColorAt(const Frame& frame, size_t keypoint) const;

  SystemConfig config_;
  PinholeCamera camera_;        // with distortion (as the sensor)
  PinholeCamera pinhole_;       // undistorted intrinsics
  ProjectionIntrinsics intrinsics_;
  PoseOptimizerOptions pose_options_;
  ProjectionFusionParams projection_params_;  // the gates of MapConfirmsSnap's projection matches
  Map& map_;
  StageTimer& timer_;
  FrameFeatureExtractor extractor_;
  KeyframeSink* sink_ = nullptr;
  ObjectGuide* object_guide_ = nullptr;

  TrackState state_ = TrackState::kNotInitialised;  // never kRelocalised (that is kOk)
  Frame last_frame_;
  int64_t next_frame_id_ = 0;
  Keyframe* reference_keyframe_ = nullptr;
  Keyframe* last_keyframe_ = nullptr;
  Keyframe* created_keyframe_ = nullptr;
  int64_t last_keyframe_frame_id_ = 0;
  int64_t last_relocalisation_frame_id_ = -1000;
  bool velocity_valid_ = false;
  bool initial_keyframe_checked_ = false;
  Rigid3 velocity_;  // cam_from_last_cam of the last tracked step
  // The map's world corrections already applied to last_frame_ (Map::RecordWorldCorrection).
  uint64_t world_corrections_seen_ = 0;
  Rigid3 world_correction_seen_;
  double velocity_interval_ = 0;  // seconds between the two frames of velocity_
  int matches_inliers_ = 0;
  bool just_relocalised_ = false;
  size_t num_relocalisations_ = 0;
  size_t num_descriptor_recoveries_ = 0;
  GuidedMatchStats guided_stats_;
  std::vector<Keyframe*> local_keyframes_;
  std::vector<MapPoint*> local_points_;
  std::vector<MapPoint*> object_points_;  // points of the objects associated in the current frame
  // The objects' old points offered to this frame (keypoint, point), checked against the
  // pose of the first optimisation.
  std::vector<std::pair<int, MapPoint*>> object_matches_;
  // Keyframes (ids in (after, until]) of a drifted stretch the tracker snapped away from: they
  // stay out of its local map, their points are the drifted copy of the old map.
  int64_t stale_after_id_ = -1, stale_until_id_ = -1;
  std::vector<TrackedFrameRecord> records_;
};

}  // namespace voom
