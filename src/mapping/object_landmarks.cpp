#include "voom/mapping/object_landmarks.h"

#include <algorithm>

// Lock order: Map::mutex() before the object map's own lock, never the reverse.

namespace voom {

namespace {
constexpr size_t kMaxObjectCovisibleKeyframes = 5;
}

ObjectLandmarks::ObjectLandmarks(const SystemConfig& config, Map& map)
    : config_(config), map_(map), objects_(ObjectMapOptions::FromConfig(config.objects)) {
  guide_odometry_ = config.objects.mode == "odometry" || config.objects.mode == "full";
  guide_mapping_ = config.objects.mode == "mapping" || config.objects.mode == "full";
}

void ObjectLandmarks::SetFrameDetections(const FrameDetections* detections) {
  frame_detections_.clear();
  if (!detections) return;
  FilterResult result = FilterDetections(detections->detections, config_.camera, config_.objects);
  filtered_ += result.kept.size();
  rejected_ += result.rejected.size();
  frame_detections_ = std::move(result.kept);
}

std::vector<ObjectPointCandidates> ObjectLandmarks::PointSets(const FrameFeatures& features,
                                                             const std::vector<ObjectDetection>& detections,
                                                             const std::vector<int64_t>& associations) const {
  std::vector<ObjectPointCandidates> out;
  for (size_t d = 0; d < associations.size() && d < detections.size(); ++d) {
    if (associations[d] < 0) continue;
    ObjectPointCandidates set;
    set.points = map_.PointsOfObject(associations[d]);
    if (set.points.empty()) continue;
    const Box& box = detections[d].box;
    const Eigen::Vector2d c = box.Center();
    const float radius = float(0.5 * std::max(box.Width(), box.Height()));
    for (int i : features.FeaturesInArea(float(c.x()), float(c.y()), radius)) {
      const cv::Point2f& p = features.keypoints_undistorted[size_t(i)].pt;
      if (box.Contains({p.x, p.y})) set.keypoint_indices.push_back(i);
    }
    if (!set.keypoint_indices.empty()) out.push_back(std::move(set));
  }
  return out;
}

std::vector<ObjectPointCandidates> ObjectLandmarks::CandidatesFor(const Frame& frame) {
  if (!guide_odometry_ || frame_detections_.empty() || objects_.size() == 0) return {};
  return PointSets(frame.features, frame_detections_,
                   objects_.Associate(frame.cam_from_world, config_.camera, frame_detections_));
}

std::vector<ObjectPointCandidates> ObjectLandmarks::ObjectPointSets(Keyframe* keyframe) {
  if (!guide_mapping_) return {};
  std::lock_guard<std::mutex> lock(pending_mutex_);
  auto it = pending_.find(keyframe->id);
  if (it == pending_.end()) return {};
  return PointSets(keyframe->features, it->second.detections, it->second.associated_objects);
}

void ObjectLandmarks::OnKeyframe(Keyframe* keyframe, const Frame& frame) {
  if (frame_detections_.empty()) return;
  Pending pending;
  pending.depth = frame.depth.clone();
  pending.detections = frame_detections_;
  pending.associated_objects = objects_.Associate(keyframe->cam_from_world, config_.camera, frame_detections_);
  std::lock_guard<std::mutex> lock(pending_mutex_);
  pending_[keyframe->id] = std::move(pending);
}

std::vector<Keyframe*> ObjectLandmarks::ObjectCovisibleKeyframes(Keyframe* keyframe) {
  if (!guide_mapping_) return {};
  // The map's object graph, plus the objects the keyframe's detections were associated with
  // in tracking: BA runs before ProcessKeyframe adds its observations to the graph.
  std::map<Keyframe*, int, ById> shared(keyframe->object_connections.begin(), keyframe->object_connections.end());
  std::vector<int64_t> pending_objects;
  {
    std::lock_guard<std::mutex> lock(pending_mutex_);
    auto it = pending_.find(keyframe->id);
    if (it != pending_.end()) pending_objects = it->second.associated_objects;
  }
  std::sort(pending_objects.begin(), pending_objects.end());
  pending_objects.erase(std::unique(pending_objects.begin(), pending_objects.end()), pending_objects.end());
  for (int64_t id : pending_objects) {
    if (id < 0 || keyframe->objects.count(id)) continue;
    for (Keyframe* kf : map_.KeyframesObserving(id)) shared[kf]++;
  }
  // Ranked by shared objects; the point-covisible keyframes are already in the window.
  std::vector<std::pair<int, Keyframe*>> ranked;
  for (const auto& [kf, n] : shared) {
    if (kf == keyframe || kf->bad || keyframe->connections.count(kf)) continue;
    ranked.emplace_back(n, kf);
  }
  std::stable_sort(ranked.begin(), ranked.end(), [](const auto& a, const auto& b) { return a.first > b.first; });
  std::vector<Keyframe*> out;
  for (const auto& [n, kf] : ranked) {
    if (out.size() >= kMaxObjectCovisibleKeyframes) break;
    out.push_back(kf);
  }
  return out;
}

void ObjectLandmarks::OnKeyframeCulled(Keyframe* keyframe) {
  {
    std::lock_guard<std::mutex> lock(pending_mutex_);
    pending_.erase(keyframe->id);
  }
  // Map::EraseKeyframe already took the keyframe out of the object graph; objects left
  // without observations leave the map with their points' links.
  for (int64_t id : objects_.RemoveKeyframe(keyframe->id)) map_.RemoveObject(id);
}

KeyframePoses ObjectLandmarks::KeyframePosesLocked() const {
  KeyframePoses poses;
  for (Keyframe* kf : map_.Keyframes()) poses.emplace(kf->id, kf->WorldFromCam());
  return poses;
}

void ObjectLandmarks::ProcessKeyframe(Keyframe* keyframe) {
  Pending pending;
  {
    std::lock_guard<std::mutex> lock(pending_mutex_);
    auto it = pending_.find(keyframe->id);
    if (it == pending_.end()) return;
    pending = std::move(it->second);
    pending_.erase(it);
  }
  KeyframeObjectsInput input;
  {
    std::lock_guard<std::mutex> lock(map_.mutex());
    if (keyframe->bad) return;
    input.keyframe_id = keyframe->id;
    input.world_from_cam = keyframe->WorldFromCam();
    // As bundle adjustment left them.
    input.keyframe_poses = KeyframePosesLocked();
    input.camera = config_.camera;
    input.depth = pending.depth;
    input.detections = std::move(pending.detections);
    for (size_t i = 0; i < keyframe->points.size(); ++i) {
      MapPoint* p = keyframe->points[i];
      if (!p || p->bad) continue;
      const cv::Point2f& px = keyframe->features.keypoints_undistorted[i].pt;
      input.map_points.push_back({p->id, p->position, Eigen::Vector2d(px.x, px.y), p->object_id()});
    }
    input.associations = objects_.Associate(keyframe->cam_from_world, config_.camera, input.detections);
  }
  const KeyframeObjectsResult result = objects_.AddKeyframe(input);
  std::lock_guard<std::mutex> lock(map_.mutex());
  // Merges and culls first: detection_objects and attached already name the surviving objects.
  for (const auto& [removed, kept] : result.merged) map_.MergeObjects(removed, kept);
  for (int64_t culled : result.culled) map_.RemoveObject(culled);
  for (int64_t id : result.detection_objects) {
    if (id >= 0) map_.AddObjectObservation(keyframe, id);
  }
  for (const auto& [point_id, object_id] : result.attached) map_.SetPointObject(map_.FindPoint(point_id), object_id);
}

namespace {
constexpr size_t kMinExportedObservations = 2;
}

std::vector<ObjectData> ObjectLandmarks::ToData() const {
  std::lock_guard<std::mutex> lock(map_.mutex());
  std::vector<ObjectData> out;
  for (ObjectData& o : objects_.ToData()) {
    if (o.observations.size() < kMinExportedObservations) continue;
    for (MapPoint* p : map_.PointsOfObject(o.id)) o.map_point_ids.push_back(p->id);
    out.push_back(std::move(o));
  }
  return out;
}

std::vector<ObjectRecord> ObjectLandmarks::ToRecords() const {
  std::vector<ObjectRecord> out;
  for (const ObjectData& o : ToData()) out.push_back(ToObjectRecord(o));
  return out;
}

size_t ObjectLandmarks::NumObjects() const {
  size_t n = 0;
  for (const Object& o : objects_.Objects()) n += size_t(o.NumKeyframes()) >= kMinExportedObservations ? 1 : 0;
  return n;
}

void ObjectLandmarks::FinalRefine() {
  objects_.RefineAll([this](int64_t keyframe_id) -> std::optional<Rigid3> {
    std::lock_guard<std::mutex> lock(map_.mutex());
    const Keyframe* kf = map_.FindKeyframe(keyframe_id);
    if (kf == nullptr) return std::nullopt;
    return kf->WorldFromCam();
  });
}

}  // namespace voom
