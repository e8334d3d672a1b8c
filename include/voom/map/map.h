#pragma once
// The live map: keyframes, map points and their graphs (point covisibility, spanning
// tree), shared by the tracking and local-mapping threads.
//
// Concurrency: one lock, Map::mutex(), guards every mutable part of the graph (poses,
// positions, observations, connections, flags); take it for any read or write of them.
// A keyframe's features are immutable after creation and can be read without the lock.
// The Map owns every keyframe and point until it is destroyed; culled ones are flagged
// bad and leave the live sets but are not freed, so raw pointers held in the graph or
// by a thread stay valid.
#include <array>
#include <cstdint>
#include <map>
#include <memory>
#include <mutex>
#include <set>
#include <string>
#include <vector>

#include "voom/core/rigid3.h"
#include "voom/features/frame_features.h"
#include "voom/map/map_data.h"

namespace voom {

class Keyframe;
class MapPoint;

// Orders graph nodes by id, so every iteration over a graph is deterministic.
struct ById {
  template <class T>
  bool operator()(const T* a, const T* b) const { return a->id < b->id; }
};

class MapPoint {
 public:
  MapPoint(int64_t id, const Eigen::Vector3d& position_world, Keyframe* reference_keyframe, int64_t created_frame);

  const int64_t id;
  Eigen::Vector3d position;                         // world, metres
  Eigen::Vector3d normal = Eigen::Vector3d::Zero(); // mean unit viewing direction (point - camera)
  float min_distance = 0, max_distance = 0;         // scale-invariance range
  Descriptor descriptor{};                          // the observation descriptor closest to all others
  std::array<uint8_t, 3> color = {128, 128, 128};   // RGB
  std::map<Keyframe*, int, ById> observations;      // keyframe -> keypoint index
  Keyframe* reference_keyframe;
  const int64_t first_keyframe_id;
  const int64_t created_frame;
  int visible = 1, found = 1;                       // frames that could / did see it
  bool bad = false;
  MapPoint* replaced_by = nullptr;
  // The object the point is attached to (-1 = none). This is the point-object link's one
  // record: it is set through Map::SetPointObject, and the map keeps its object -> points
  // index from it (Map::PointsOfObject); a point that leaves the map is detached.
  int64_t object_id() const { return object_id_; }

  // Tracking-thread scratch.
  bool track_in_view = false;
  float track_u = 0, track_v = 0, track_u_right = -1, track_view_cos = 0;
  int track_level = 0;
  int64_t track_reference_for_frame = -1, last_frame_seen = -1;
  // Local-mapping-thread scratch.
  int64_t fuse_candidate_for_keyframe = -1, ba_local_for_keyframe = -1;

  // Observation count as ORB-SLAM2 counts it: a keypoint with depth counts twice.
  int NumObservations() const { return num_observations_; }
  void AddObservation(Keyframe* keyframe, int index);
  // Returns true when the point became bad (too few observations left).
  bool EraseObservation(Keyframe* keyframe);
  int IndexIn(const Keyframe* keyframe) const;
  // Mean viewing direction and distance range from the observations.
  void UpdateNormalAndDepth();
  // The observation descriptor with the least median distance to the others.
  void ComputeDistinctiveDescriptor();
  float FoundRatio() const { return visible > 0 ? float(found) / float(visible) : 0.f; }
  float MinDistanceInvariance() const { return 0.8f * min_distance; }
  float MaxDistanceInvariance() const { return 1.2f * max_distance; }
  // Pyramid level where the point should be seen at `distance` (ORB-SLAM2 PredictScale).
  int PredictScale(float distance, const ScalePyramid& scales) const;
  // Follows the replacement chain; nullptr if the end is bad.
  MapPoint* Resolve();

 private:
  friend class Map;
  int num_observations_ = 0;
  int64_t object_id_ = -1;
};

class Keyframe {
 public:
  Keyframe(int64_t id, int64_t frame_id, double timestamp, FrameFeatures features, const Rigid3& cam_from_world);

  const int64_t id;
  const int64_t frame_id;
  const double timestamp;
  // Fixed once made, but for one correction: the tracker removes the first keyframe's
  // rolling-shutter shear at the first velocity, while local mapping is idle.
  FrameFeatures features;
  std::string rgb_path, depth_path;

  Rigid3 cam_from_world;
  Rigid3 WorldFromCam() const { return cam_from_world.Inverse(); }
  Eigen::Vector3d CameraCenter() const { return cam_from_world.Inverse().translation(); }

  std::vector<MapPoint*> points;  // per keypoint, nullptr = none
  // Point covisibility graph and spanning tree.
  std::map<Keyframe*, int, ById> connections;
  std::vector<Keyframe*> ordered_connections;  // by weight, descending
  std::vector<int> ordered_weights;
  Keyframe* parent = nullptr;
  std::set<Keyframe*, ById> children;
  // Set when the keyframe is culled: its pose relative to its parent at that time, so
  // frames that referenced it can still be placed.
  Rigid3 cam_from_parent;
  // Object covisibility graph (kept by Map, see Map::AddObjectObservation): objects observed
  // in this keyframe (object id -> detection count) and keyframes sharing objects with it
  // (-> number of objects both observe).
  std::map<int64_t, int> objects;
  std::map<Keyframe*, int, ById> object_connections;
  bool bad = false;

  // Scratch of the threads.
  int64_t track_reference_for_frame = -1, reloc_query = -1;
  int64_t fuse_target_for_keyframe = -1, ba_local_for_keyframe = -1, ba_fixed_for_keyframe = -1;

  void AddPoint(MapPoint* point, int index) { points[size_t(index)] = point; }
  void ErasePoint(MapPoint* point);
  std::vector<MapPoint*> MapPoints() const;  // good points, by id
  // Points with NumObservations() >= min_observations (depth observations count twice).
  int TrackedPoints(int min_observations) const;
  // Recomputes the covisibility edges (>= 15 shared points, or the best one) and attaches
  // this keyframe to the spanning tree the first time.
  void UpdateConnections();
  void AddConnection(Keyframe* other, int weight);
  void EraseConnection(Keyframe* other);
  std::vector<Keyframe*> BestCovisibles(size_t n) const;
  int Weight(Keyframe* other) const;
  // Median depth of its points in this camera (for triangulation baselines).
  float SceneMedianDepth() const;
  bool InImage(float u, float v) const { return features.bounds.Contains(u, v); }

 private:
  void SortConnections();
};

class Map {
 public:
  std::mutex& mutex() { return mutex_; }

  Keyframe* AddKeyframe(int64_t frame_id, double timestamp, FrameFeatures features, const Rigid3& cam_from_world);
  MapPoint* AddPoint(const Eigen::Vector3d& position_world, Keyframe* reference, int64_t frame_id);
  // Flags a point bad, removes its observations from keyframes and the live set.
  void ErasePoint(MapPoint* point);
  // Replaces `old_point` by `new_point` everywhere (fusion of duplicates).
  void ReplacePoint(MapPoint* old_point, MapPoint* new_point);
  // Flags a keyframe bad, detaches it from the graphs and repairs the spanning tree.
  void EraseKeyframe(Keyframe* keyframe);

  std::vector<Keyframe*> Keyframes() const;   // live, by id
  std::vector<MapPoint*> Points() const;      // live, by id
  size_t NumKeyframes() const { return keyframes_.size(); }
  size_t NumPoints() const { return points_.size(); }
  Keyframe* FindKeyframe(int64_t id) const;
  MapPoint* FindPoint(int64_t id) const;
  // Every keyframe ever created (bad ones too), by id: frames keep references to them.
  const std::vector<std::unique_ptr<Keyframe>>& AllKeyframes() const { return all_keyframes_; }

  // Object covisibility graph (VOOM): keyframe-object observations and keyframe-keyframe
  // weights = shared objects, kept current through these calls and EraseKeyframe.
  void AddObjectObservation(Keyframe* keyframe, int64_t object_id);
  // Object `removed` merged into `kept`: its observations move over (counts add up), and so
  // do its points.
  void MergeObjects(int64_t removed, int64_t kept);
  // The object leaves the graph; its points are detached.
  void RemoveObject(int64_t object_id);
  // Point-object links: attaches a live point to an object (-1 detaches it). ErasePoint and
  // ReplacePoint detach the point that leaves the map.
  void SetPointObject(MapPoint* point, int64_t object_id);
  // Live points attached to the object, by id.
  std::vector<MapPoint*> PointsOfObject(int64_t object_id) const;
  // Live keyframes observing the object, by id.
  std::vector<Keyframe*> KeyframesObserving(int64_t object_id) const;
  // Keyframes sharing objects with `keyframe`, most shared first (ties: older first).
  std::vector<Keyframe*> ObjectCovisibles(const Keyframe* keyframe) const;

  // Plain-data picture of the live map, with both graphs (object landmarks are added by the
  // caller).
  MapData ToData() const;

  // World corrections applied to part of the map (object-guided fusion moves a drifted recent
  // window onto the old map): the composition of all of them, new_world_from_old_world, and
  // their count, so the tracker can move its last frame's pose the same way.
  void RecordWorldCorrection(const Rigid3& corrected_from_drifted);
  const Rigid3& world_corrections() const { return world_corrections_; }
  uint64_t num_world_corrections() const { return num_world_corrections_; }

 private:
  // Adds `delta` to the weight between `keyframe` and every other keyframe observing the
  // object (edges that reach 0 are removed).
  void LinkThroughObject(Keyframe* keyframe, int64_t object_id, int delta);

  std::mutex mutex_;
  Rigid3 world_corrections_;
  uint64_t num_world_corrections_ = 0;
  std::vector<std::unique_ptr<Keyframe>> all_keyframes_;
  std::vector<std::unique_ptr<MapPoint>> all_points_;
  std::map<int64_t, Keyframe*> keyframes_;
  std::map<int64_t, MapPoint*> points_;
  std::map<int64_t, std::set<Keyframe*, ById>> object_keyframes_;  // object id -> observers
  std::map<int64_t, std::set<MapPoint*, ById>> object_points_;      // object id -> attached points
  int64_t next_point_id_ = 0;
};

// Hamming distance of two 256-bit descriptors.
int DescriptorDistance(const Descriptor& a, const Descriptor& b);

// Plain-data picture of keypoint i for the map file.
KeypointData ToKeypointData(const FrameFeatures& features, size_t i);

}  // namespace voom
