#pragma once
// Object landmarks inside the SLAM system: per-frame association of detections with the
// object map, coarse-to-fine guidance of tracking (map points attached to associated
// objects offered as matches, or checked for drift) and of mapping (object-guided fusion;
// keyframes that share objects join local BA), and the object map's keyframe updates after
// bundle adjustment.
//
// The live Map holds what the objects share with the points: keyframe poses (the object map
// is given them each time it refines) and the point-object links (MapPoint::object_id(),
// changed only through the Map, which keeps the object -> points index).
#include <map>
#include <mutex>
#include <vector>

#include "voom/core/config.h"
#include "voom/io/detections.h"
#include "voom/io/object_file.h"
#include "voom/map/map.h"
#include "voom/objects/object_map.h"
#include "voom/tracking/tracker.h"

namespace voom {

class ObjectLandmarks : public ObjectGuide {
 public:
  // `mode` (config Objects.mode): off = objects are mapped but never touch the points,
  // odometry = verified guided matches, object keyframes in tracking's local map and the snap
  // onto the old map on drift (Tracker::GuideByObjectPoints), mapping =
  // object-guided fusion and object-covisible keyframes in local BA, full = mapping's, with
  // tracking checking the objects' old points for drift and asking for a keyframe
  // (Tracker::TrackLocalMap; README, the VOOM ablation).
  ObjectLandmarks(const SystemConfig& config, Map& map);

  // Detections of the frame about to be tracked (nullptr: none).
  void SetFrameDetections(const FrameDetections* detections);

  // ObjectGuide (called by the tracker with the map locked).
  std::vector<ObjectPointCandidates> CandidatesFor(const Frame& frame) override;
  void OnKeyframe(Keyframe* keyframe, const Frame& frame) override;
  bool FusesInMapping() const override { return guide_mapping_; }

  // Local-mapping hooks. Map locked: earlier keyframes that share objects with `keyframe`.
  std::vector<Keyframe*> ObjectCovisibleKeyframes(Keyframe* keyframe);
  // Map locked: per detection of `keyframe` associated in tracking with a mapped object, the
  // keypoints inside it and the object's map points (object-guided fusion; mapping modes).
  std::vector<ObjectPointCandidates> ObjectPointSets(Keyframe* keyframe);
  // Map unlocked: adds the keyframe's detections to the object map (after local BA, so the
  // observations use the optimised poses).
  void ProcessKeyframe(Keyframe* keyframe);
  // A culled keyframe leaves the object map: its observations are dropped (objects left
  // with none are removed), so no object is refined against its stale pose. Map locked.
  void OnKeyframeCulled(Keyframe* keyframe);
  // Re-optimises every object against the final keyframe poses.
  void FinalRefine();

  // Exported objects: those confirmed by at least two keyframes (a single-view hypothesis
  // that no later keyframe confirmed is not an object of the map), with their map points.
  // Map unlocked (they lock it).
  std::vector<ObjectData> ToData() const;
  std::vector<ObjectRecord> ToRecords() const;
  size_t NumObjects() const;
  size_t NumFilteredDetections() const { return filtered_; }
  const ObjectMap& object_map() const { return objects_; }
  size_t NumRejectedDetections() const { return rejected_; }

 private:
  // world_from_cam of every live keyframe, for the object map's refinement. Map locked.
  KeyframePoses KeyframePosesLocked() const;
  // Per associated detection: the keypoints inside its box and the object's points. Map locked.
  std::vector<ObjectPointCandidates> PointSets(const FrameFeatures& features,
                                               const std::vector<ObjectDetection>& detections,
                                               const std::vector<int64_t>& associations) const;

  struct Pending {
    cv::Mat depth;
    std::vector<ObjectDetection> detections;
    std::vector<int64_t> associated_objects;
  };

  SystemConfig config_;
  Map& map_;
  ObjectMap objects_;
  bool guide_odometry_ = false, guide_mapping_ = false;
  std::vector<ObjectDetection> frame_detections_;
  std::mutex pending_mutex_;
  std::map<int64_t, Pending> pending_;
  size_t filtered_ = 0, rejected_ = 0;
};

}  // namespace voom
