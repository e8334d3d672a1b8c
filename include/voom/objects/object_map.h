#pragma once
// The object map: ellipsoid landmarks with their observations and category votes; the
// entry point the tracker/mapper integrate.
//
// Per frame (tracking):   FilterDetections -> ObjectMap::Associate(cam_from_world, ...)
// Per keyframe (mapping): ObjectMap::AddKeyframe(...)  (observations, creation, point
//                         attachment, refinement of the touched objects, merging, culling)
// After bundle adjustment: ObjectMap::RefineAll(pose lookup)
// Saving:                 ToData() -> MapData::objects
//
// What the object map does not keep: keyframe poses and the point-object links. Both belong
// to the caller's map (the live Map: Keyframe poses, MapPoint::object_id()). AddKeyframe takes
// the poses and the points' current objects in its input and reports the links it makes in its
// result; Refine / RefineAll read poses through a lookup.
//
// Thread safety: every public method locks one internal mutex, so the tracker may call
// Associate while the mapper adds keyframes. AddKeyframe refines the objects it touched
// under that lock (a few ms each); Refine / RefineAll solve unlocked. Everything in pixels
// is undistorted (detections go through FilterDetections).
#include <cstdint>
#include <functional>
#include <map>
#include <mutex>
#include <optional>
#include <unordered_map>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core/mat.hpp>

#include "voom/core/camera.h"
#include "voom/core/config.h"
#include "voom/core/rigid3.h"
#include "voom/core/object_data.h"
#include "voom/objects/association.h"
#include "voom/objects/detection_filter.h"
#include "voom/objects/ellipse.h"
#include "voom/objects/ellipsoid.h"
#include "voom/objects/refinement.h"

namespace voom {

struct ObjectObservation {
  int64_t keyframe_id = -1;
  int category = 0;
  double score = 0;
  Ellipse ellipse;  // M2 contour ellipse, undistorted
  Box box;          // undistorted
  bool truncated = false;  // cut by the image border: not used in the refinement

  Ellipse Observed(ObservationModel model) const {
    return model == ObservationModel::kM1 ? Ellipse::InscribedInBox(box) : ellipse;
  }
};

struct Object {
  int64_t id = -1;
  Ellipsoid ellipsoid;
  // The single-view RGB-D initialisation: the refinement's priors pull towards it, so the
  // directions the ellipses do not observe (depth along similar viewing rays) keep the
  // depth-based estimate instead of drifting over repeated refinements.
  Ellipsoid prior;
  std::vector<ObjectObservation> observations;  // at most one per keyframe
  int64_t last_seen_keyframe_count = 0;         // ObjectMap keyframe counter at the last observation

  // Majority vote of the observations' categories (ties: the larger summed score).
  int Category() const;
  // Mean detection score.
  double Score() const;
  int NumKeyframes() const { return int(observations.size()); }
  bool ObservedIn(int64_t keyframe_id) const;
};

// A map point visible in a keyframe.
struct KeyframeMapPoint {
  int64_t id = -1;
  Eigen::Vector3d position = Eigen::Vector3d::Zero();  // world
  Eigen::Vector2d pixel = Eigen::Vector2d::Zero();     // undistorted
  int64_t object_id = -1;                              // object it is attached to now, -1 = none
};

// world_from_cam per keyframe id.
using KeyframePoses = std::unordered_map<int64_t, Rigid3>;

struct KeyframeObjectsInput {
  int64_t keyframe_id = -1;
  Rigid3 world_from_cam;
  // The current poses of the keyframes objects were observed from (more may be given):
  // refinement uses these; an observation from a keyframe not listed is left out.
  // `world_from_cam` stands for this keyframe's.
  KeyframePoses keyframe_poses;
  PinholeCamera camera;                    // with the original distortion
  cv::Mat depth;                           // CV_32F metres, registered to the colour image; may be empty
  std::vector<ObjectDetection> detections; // from FilterDetections
  std::vector<int64_t> associations;       // per detection: object id or -1 (from Associate)
  std::vector<KeyframeMapPoint> map_points;
};

// What the caller applies to its map, in this order: `merged` (the removed object's
// observations and points go to the kept one), `culled` (the object goes, its points are
// released), then `attached`.
struct KeyframeObjectsResult {
  std::vector<int64_t> detection_objects;               // per detection: object id after this call, or -1
  std::vector<int64_t> created;
  std::vector<std::pair<int64_t, int64_t>> merged;      // (removed id, kept id), in the order made
  std::vector<int64_t> culled;
  // (map point id, object id): input points attached to an object, or moved to another one;
  // every object named survives this call.
  std::vector<std::pair<int64_t, int64_t>> attached;
  int refined = 0;
};

struct ObjectMapOptions {
  ObjectOptions objects;                     // thresholds (config.h)
  AssociationMethod association = AssociationMethod::kDA4;
  ObservationModel observation = ObservationModel::kM2;
  RefinementOptions refinement;              // its model is set from `observation`
  SingleViewInitOptions init;
  std::optional<Eigen::Vector3d> world_up;   // object z axis at creation; camera -y if unset
  double min_depth = 0.1;                    // objects closer than this are not visible
  double attach_inflation = 1.2;             // map points within 1.2x the ellipsoid attach
  double merge_iou = 0.2;                    // 3D IoU for merging (with one centre inside the other)
  // A fragment also merges: the smaller object's centre and at least merge_fragment_inside
  // of its volume inside the larger one grown by merge_fragment_inflation (thin slabs,
  // such as a laptop, do not contain the centre of a fragment sitting on them).
  double merge_fragment_inflation = 1.15;
  double merge_fragment_inside = 0.6;
  bool refine_on_keyframe = true;            // refine objects observed in each new keyframe

  // From the config keys (Objects.association / Objects.observation parsed; ConfigError).
  static ObjectMapOptions FromConfig(const ObjectOptions& objects);
};

// world_from_cam of a keyframe, or nullopt when it is unknown (e.g. culled).
using KeyframePoseLookup = std::function<std::optional<Rigid3>(int64_t keyframe_id)>;

class ObjectMap {
 public:
  explicit ObjectMap(ObjectMapOptions options = {});

  const ObjectMapOptions& options() const { return options_; }

  // Objects whose ellipsoid projects to an ellipse overlapping the image.
  std::vector<ObjectProjection> VisibleObjects(const Rigid3& cam_from_world, const PinholeCamera& camera) const;
  // Per-frame association: per detection the object id or -1. `camera` gives the
  // intrinsics (distortion ignored: detections are already undistorted).
  std::vector<int64_t> Associate(const Rigid3& cam_from_world, const PinholeCamera& camera,
                                 const std::vector<ObjectDetection>& detections) const;

  // Adds a keyframe's detections: observations for associated ones; a new object, from a
  // single-view RGB-D initialisation (depth inside the box; map points inside it when
  // there is no usable depth), for each unmatched detection with >= min_points_new_object
  // map points inside its box; attaches the keyframe's map points lying inside the
  // (inflated) ellipsoids observed here; refines those objects; merges duplicates (one
  // centre inside the other ellipsoid and 3D IoU >= merge_iou, or both centres inside, or
  // a fragment mostly inside the other, see merge_fragment_inside);
  // culls objects seen in <= cull_min_keyframes keyframes once cull_after_keyframes
  // keyframes have passed since their last observation.
  KeyframeObjectsResult AddKeyframe(const KeyframeObjectsInput& input);

  // Re-optimises one object over its observing keyframes, with their poses from `lookup`
  // (an observation whose keyframe it does not know is left out). The lookup is called
  // without this map's lock held (it may take the caller's locks), and the solve runs
  // unlocked too; an object changed meanwhile is left as it is.
  RefinementSummary Refine(int64_t object_id, const KeyframePoseLookup& lookup);
  // All objects; returns how many were refined.
  int RefineAll(const KeyframePoseLookup& lookup);

  // A culled keyframe: its observations are dropped (objects left without any are removed;
  // their ids are returned).
  std::vector<int64_t> RemoveKeyframe(int64_t keyframe_id);

  size_t size() const;
  std::vector<int64_t> Ids() const;
  std::optional<Object> Find(int64_t id) const;
  std::vector<Object> Objects() const;  // snapshot
  int64_t NumKeyframesAdded() const;

  // Map file conversion. Observations' ellipses are undistorted, [cx, cy, a, b, theta] with
  // semi-axes. map_point_ids is left empty: the links are the caller's (MapPoint::object_id()).
  std::vector<ObjectData> ToData() const;
  // Replaces the content (map_point_ids are not read). `camera` lets Refine work on a loaded
  // map.
  void FromData(const std::vector<ObjectData>& objects, const PinholeCamera& camera);

 private:
  // Owners of the input points while AddKeyframe runs: point id -> object id.
  using PointOwners = std::unordered_map<int64_t, int64_t>;

  std::vector<ObjectProjection> VisibleObjectsLocked(const Rigid3& cam_from_world, const PinholeCamera& camera) const;
  std::vector<RefinementObservation> ObservationsLocked(const Object& object, const KeyframePoses& poses) const;
  RefinementSummary RefineLocked(Object& object, const KeyframePoses& poses);
  // `ids` null: all objects.
  std::vector<std::pair<int64_t, RefinementSummary>> RefineObjects(const std::vector<int64_t>* ids,
                                                                   const KeyframePoseLookup& lookup);
  std::optional<Ellipsoid> InitializeObject(const KeyframeObjectsInput& input, const ObjectDetection& detection) const;
  bool Mergeable(const Object& a, const Object& b) const;
  // Moves b's observations (and, in `owners`, its points) into a, erases b.
  void MergeInto(Object& a, Object& b, KeyframeObjectsResult* result, PointOwners* owners);

  ObjectMapOptions options_;
  mutable std::mutex mutex_;
  std::map<int64_t, Object> objects_;
  // Undistorted intrinsics of the keyframes (one camera): the first AddKeyframe's, or FromData's.
  std::optional<PinholeCamera> camera_;
  int64_t next_id_ = 0;
  int64_t keyframe_count_ = 0;
};

}  // namespace voom
