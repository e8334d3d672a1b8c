#include "voom/map/map.h"

#include <algorithm>
#include <cmath>

#include "voom/features/orb_matcher.h"

namespace voom {

int DescriptorDistance(const Descriptor& a, const Descriptor& b) { return HammingDistance(a, b); }

KeypointData ToKeypointData(const FrameFeatures& features, size_t i) {
  const cv::KeyPoint& kp = features.keypoints_undistorted[i];
  KeypointData k;
  k.u = kp.pt.x;
  k.v = kp.pt.y;
  k.octave = kp.octave;
  k.angle = kp.angle;
  k.depth = features.depth[i] > 0 ? features.depth[i] : -1.0f;
  k.u_right = features.depth[i] > 0 ? features.u_right[i] : -1.0f;
  return k;
}

// ---------------------------------------------------------------------------- MapPoint

MapPoint::MapPoint(int64_t id_in, const Eigen::Vector3d& position_world, Keyframe* reference, int64_t frame)
    : id(id_in), position(position_world), reference_keyframe(reference),
      first_keyframe_id(reference ? reference->id : -1), created_frame(frame) {}

void MapPoint::AddObservation(Keyframe* keyframe, int index) {
  if (observations.count(keyframe)) return;
  observations[keyframe] = index;
  num_observations_ += keyframe->features.HasDepth(size_t(index)) ? 2 : 1;
}

bool MapPoint::EraseObservation(Keyframe* keyframe) {
  auto it = observations.find(keyframe);
  if (it == observations.end()) return false;
  num_observations_ -= keyframe->features.HasDepth(size_t(it->second)) ? 2 : 1;
  observations.erase(it);
  if (reference_keyframe == keyframe) reference_keyframe = observations.empty() ? nullptr : observations.begin()->first;
  return num_observations_ <= 2;
}

int MapPoint::IndexIn(const Keyframe* keyframe) const {
  auto it = observations.find(const_cast<Keyframe*>(keyframe));
  return it == observations.end() ? -1 : it->second;
}

void MapPoint::UpdateNormalAndDepth() {
  if (observations.empty() || reference_keyframe == nullptr) return;
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  for (const auto& [keyframe, index] : observations) {
    const Eigen::Vector3d ray = position - keyframe->CameraCenter();
    const double n = ray.norm();
    if (n > 0) sum += ray / n;
  }
  normal = sum.normalized();
  const int ref_index = IndexIn(reference_keyframe);
  if (ref_index < 0) return;
  const float distance = float((position - reference_keyframe->CameraCenter()).norm());
  const ScalePyramid& scales = reference_keyframe->features.scales;
  const int level = reference_keyframe->features.keypoints_undistorted[size_t(ref_index)].octave;
  // The point stays scale-invariant between the distances at which it would appear at
  // the finest and coarsest levels.
  max_distance = distance * scales.scale_factors[size_t(level)];
  min_distance = max_distance / scales.scale_factors[size_t(scales.num_levels - 1)];
}

void MapPoint::ComputeDistinctiveDescriptor() {
  std::vector<const Descriptor*> descriptors;
  descriptors.reserve(observations.size());
  for (const auto& [keyframe, index] : observations) {
    if (!keyframe->bad) descriptors.push_back(&keyframe->features.descriptors[size_t(index)]);
  }
  if (descriptors.empty()) return;
  const size_t n = descriptors.size();
  std::vector<int> distances(n * n, 0);
  for (size_t i = 0; i < n; ++i)
    for (size_t j = i + 1; j < n; ++j) distances[i * n + j] = distances[j * n + i] = HammingDistance(*descriptors[i], *descriptors[j]);
  int best_median = 1 << 30;
  size_t best = 0;
  std::vector<int> row(n);
  for (size_t i = 0; i < n; ++i) {
    std::copy(distances.begin() + long(i * n), distances.begin() + long((i + 1) * n), row.begin());
    std::nth_element(row.begin(), row.begin() + long((n - 1) / 2), row.end());
    if (row[(n - 1) / 2] < best_median) {
      best_median = row[(n - 1) / 2];
      best = i;
    }
  }
  descriptor = *descriptors[best];
}

int MapPoint::PredictScale(float distance, const ScalePyramid& scales) const {
  return PredictScaleLevel(distance, max_distance, scales);
}

MapPoint* MapPoint::Resolve() {
  MapPoint* p = this;
  for (int guard = 0; p && p->bad && guard < 64; ++guard) p = p->replaced_by;
  return (p && !p->bad) ? p : nullptr;
}

// ---------------------------------------------------------------------------- Keyframe

Keyframe::Keyframe(int64_t id_in, int64_t frame, double stamp, FrameFeatures feats, const Rigid3& pose)
    : id(id_in), frame_id(frame), timestamp(stamp), features(std::move(feats)), cam_from_world(pose),
      points(features.size(), nullptr) {}

void Keyframe::ErasePoint(MapPoint* point) {
  const int index = point->IndexIn(this);
  if (index >= 0 && points[size_t(index)] == point) points[size_t(index)] = nullptr;
}

std::vector<MapPoint*> Keyframe::MapPoints() const {
  std::vector<MapPoint*> out;
  for (MapPoint* p : points)
    if (p && !p->bad) out.push_back(p);
  std::sort(out.begin(), out.end(), ById());
  out.erase(std::unique(out.begin(), out.end()), out.end());
  return out;
}

int Keyframe::TrackedPoints(int min_observations) const {
  int n = 0;
  for (MapPoint* p : points) {
    if (p && !p->bad && (min_observations <= 0 || p->NumObservations() >= min_observations)) ++n;
  }
  return n;
}

void Keyframe::AddConnection(Keyframe* other, int weight) {
  connections[other] = weight;
  SortConnections();
}

void Keyframe::EraseConnection(Keyframe* other) {
  if (connections.erase(other)) SortConnections();
}

void Keyframe::SortConnections() {
  std::vector<std::pair<int, Keyframe*>> by_weight;
  for (const auto& [kf, w] : connections) by_weight.emplace_back(w, kf);
  std::stable_sort(by_weight.begin(), by_weight.end(),
                   [](const auto& a, const auto& b) { return a.first > b.first; });
  ordered_connections.clear();
  ordered_weights.clear();
  for (const auto& [w, kf] : by_weight) {
    ordered_connections.push_back(kf);
    ordered_weights.push_back(w);
  }
}

void Keyframe::UpdateConnections() {
  std::map<Keyframe*, int, ById> counter;
  for (MapPoint* p : points) {
    if (!p || p->bad) continue;
    for (const auto& [kf, index] : p->observations) {
      if (kf != this && !kf->bad) counter[kf]++;
    }
  }
  if (counter.empty()) return;
  // Edges need 15 shared points; keep the strongest neighbour in any case.
  constexpr int kMinShared = 15;
  Keyframe* best = nullptr;
  int best_weight = 0;
  for (const auto& [kf, w] : counter) {
    if (w > best_weight) {
      best_weight = w;
      best = kf;
    }
  }
  for (auto& [kf, w] : connections) {
    if (!counter.count(kf)) kf->EraseConnection(this);
  }
  connections.clear();
  for (const auto& [kf, w] : counter) {
    if (w >= kMinShared || kf == best) {
      connections[kf] = w;
      kf->AddConnection(this, w);
    }
  }
  SortConnections();
  if (parent == nullptr && id != 0 && best != nullptr) {
    parent = best;
    best->children.insert(this);
  }
}

std::vector<Keyframe*> Keyframe::BestCovisibles(size_t n) const {
  std::vector<Keyframe*> out;
  for (Keyframe* kf : ordered_connections) {
    if (out.size() >= n) break;
    if (!kf->bad) out.push_back(kf);
  }
  return out;
}

int Keyframe::Weight(Keyframe* other) const {
  auto it = connections.find(other);
  return it == connections.end() ? 0 : it->second;
}

float Keyframe::SceneMedianDepth() const {
  std::vector<float> depths;
  for (MapPoint* p : points) {
    if (p && !p->bad) depths.push_back(float((cam_from_world * p->position).z()));
  }
  if (depths.empty()) return 1.0f;
  std::nth_element(depths.begin(), depths.begin() + long(depths.size() / 2), depths.end());
  return depths[depths.size() / 2];
}

// ---------------------------------------------------------------------------- Map

Keyframe* Map::AddKeyframe(int64_t frame_id, double timestamp, FrameFeatures features, const Rigid3& cam_from_world) {
  const int64_t id = int64_t(all_keyframes_.size());
  all_keyframes_.push_back(std::make_unique<Keyframe>(id, frame_id, timestamp, std::move(features), cam_from_world));
  Keyframe* kf = all_keyframes_.back().get();
  keyframes_[id] = kf;
  return kf;
}

MapPoint* Map::AddPoint(const Eigen::Vector3d& position_world, Keyframe* reference, int64_t frame_id) {
  all_points_.push_back(std::make_unique<MapPoint>(next_point_id_++, position_world, reference, frame_id));
  MapPoint* p = all_points_.back().get();
  points_[p->id] = p;
  return p;
}

void Map::ErasePoint(MapPoint* point) {
  if (point->bad) return;
  point->bad = true;
  for (const auto& [kf, index] : point->observations) {
    if (index >= 0 && size_t(index) < kf->points.size() && kf->points[size_t(index)] == point)
      kf->points[size_t(index)] = nullptr;
  }
  point->observations.clear();
  SetPointObject(point, -1);
  points_.erase(point->id);
}

void Map::RecordWorldCorrection(const Rigid3& corrected_from_drifted) {
  world_corrections_ = corrected_from_drifted * world_corrections_;
  ++num_world_corrections_;
}

void Map::ReplacePoint(MapPoint* old_point, MapPoint* new_point) {
  if (old_point == new_point || old_point->bad || new_point->bad) return;
  const auto observations = old_point->observations;
  old_point->observations.clear();
  old_point->bad = true;
  old_point->replaced_by = new_point;
  for (const auto& [kf, index] : observations) {
    if (new_point->IndexIn(kf) < 0) {
      kf->points[size_t(index)] = new_point;
      new_point->AddObservation(kf, index);
    } else {
      kf->points[size_t(index)] = nullptr;
    }
  }
  new_point->found += old_point->found;
  new_point->visible += old_point->visible;
  new_point->ComputeDistinctiveDescriptor();
  SetPointObject(old_point, -1);
  points_.erase(old_point->id);
}

void Map::EraseKeyframe(Keyframe* keyframe) {
  if (keyframe->bad || keyframe->id == 0) return;
  for (auto& [kf, w] : keyframe->connections) kf->EraseConnection(keyframe);
  for (MapPoint* p : keyframe->points) {
    if (p && !p->bad && p->EraseObservation(keyframe)) ErasePoint(p);
  }
  // Spanning tree repair: each child is re-attached to the candidate parent (the old
  // parent or an already re-attached sibling) it shares most points with.
  std::set<Keyframe*, ById> parent_candidates;
  if (keyframe->parent) parent_candidates.insert(keyframe->parent);
  auto children = keyframe->children;
  while (!children.empty()) {
    Keyframe* best_child = nullptr;
    Keyframe* best_parent = nullptr;
    int best_weight = -1;
    for (Keyframe* child : children) {
      if (child->bad) continue;
      for (Keyframe* candidate : parent_candidates) {
        const int w = child->Weight(candidate);
        if (w > best_weight) {
          best_weight = w;
          best_child = child;
          best_parent = candidate;
        }
      }
    }
    if (best_child == nullptr || best_weight <= 0) break;
    best_child->parent = best_parent;
    best_parent->children.insert(best_child);
    parent_candidates.insert(best_child);
    children.erase(best_child);
  }
  if (keyframe->parent) keyframe->cam_from_parent = keyframe->cam_from_world * keyframe->parent->WorldFromCam();
  for (Keyframe* child : children) {
    child->parent = keyframe->parent;
    if (keyframe->parent) keyframe->parent->children.insert(child);
  }
  if (keyframe->parent) keyframe->parent->children.erase(keyframe);
  keyframe->connections.clear();
  keyframe->ordered_connections.clear();
  keyframe->ordered_weights.clear();
  for (const auto& [object_id, count] : keyframe->objects) {
    LinkThroughObject(keyframe, object_id, -1);
    auto it = object_keyframes_.find(object_id);
    if (it == object_keyframes_.end()) continue;
    it->second.erase(keyframe);
    if (it->second.empty()) object_keyframes_.erase(it);
  }
  keyframe->objects.clear();
  keyframe->object_connections.clear();
  keyframe->bad = true;
  keyframes_.erase(keyframe->id);
}

void Map::LinkThroughObject(Keyframe* keyframe, int64_t object_id, int delta) {
  auto it = object_keyframes_.find(object_id);
  if (it == object_keyframes_.end()) return;
  auto add = [delta](Keyframe* a, Keyframe* b) {
    const int w = (a->object_connections[b] += delta);
    if (w <= 0) a->object_connections.erase(b);
  };
  for (Keyframe* other : it->second) {
    if (other == keyframe) continue;
    add(keyframe, other);
    add(other, keyframe);
  }
}

void Map::AddObjectObservation(Keyframe* keyframe, int64_t object_id) {
  if (keyframe == nullptr || keyframe->bad || object_id < 0) return;
  if (keyframe->objects[object_id]++ > 0) return;  // already linked through this object
  LinkThroughObject(keyframe, object_id, +1);
  object_keyframes_[object_id].insert(keyframe);
}

void Map::MergeObjects(int64_t removed, int64_t kept) {
  if (removed == kept) return;
  std::vector<MapPoint*> points = PointsOfObject(removed);
  std::vector<std::pair<Keyframe*, int>> counts;
  auto it = object_keyframes_.find(removed);
  if (it != object_keyframes_.end()) {
    for (Keyframe* kf : it->second) counts.emplace_back(kf, kf->objects[removed]);
  }
  RemoveObject(removed);
  for (const auto& [kf, count] : counts) {
    AddObjectObservation(kf, kept);
    kf->objects[kept] += count - 1;
  }
  for (MapPoint* p : points) SetPointObject(p, kept);
}

void Map::RemoveObject(int64_t object_id) {
  auto attached = object_points_.find(object_id);
  if (attached != object_points_.end()) {
    for (MapPoint* p : attached->second) p->object_id_ = -1;
    object_points_.erase(attached);
  }
  auto it = object_keyframes_.find(object_id);
  if (it == object_keyframes_.end()) return;
  // Observers leave one by one, so each pair loses the shared object once.
  while (!it->second.empty()) {
    Keyframe* kf = *it->second.begin();
    it->second.erase(it->second.begin());
    LinkThroughObject(kf, object_id, -1);
    kf->objects.erase(object_id);
  }
  object_keyframes_.erase(it);
}

void Map::SetPointObject(MapPoint* point, int64_t object_id) {
  if (point == nullptr || point->object_id_ == object_id) return;
  // Only live points are attached (a bad point is only ever detached).
  if (object_id >= 0 && point->bad) return;
  if (point->object_id_ >= 0) {
    auto it = object_points_.find(point->object_id_);
    if (it != object_points_.end()) {
      it->second.erase(point);
      if (it->second.empty()) object_points_.erase(it);
    }
  }
  point->object_id_ = object_id;
  if (object_id >= 0) object_points_[object_id].insert(point);
}

std::vector<MapPoint*> Map::PointsOfObject(int64_t object_id) const {
  auto it = object_points_.find(object_id);
  if (it == object_points_.end()) return {};
  return std::vector<MapPoint*>(it->second.begin(), it->second.end());
}

std::vector<Keyframe*> Map::KeyframesObserving(int64_t object_id) const {
  auto it = object_keyframes_.find(object_id);
  if (it == object_keyframes_.end()) return {};
  return std::vector<Keyframe*>(it->second.begin(), it->second.end());
}

std::vector<Keyframe*> Map::ObjectCovisibles(const Keyframe* keyframe) const {
  std::vector<std::pair<int, Keyframe*>> ranked;
  for (const auto& [kf, w] : keyframe->object_connections) ranked.emplace_back(w, kf);
  std::stable_sort(ranked.begin(), ranked.end(), [](const auto& a, const auto& b) { return a.first > b.first; });
  std::vector<Keyframe*> out;
  for (const auto& [w, kf] : ranked) out.push_back(kf);
  return out;
}

std::vector<Keyframe*> Map::Keyframes() const {
  std::vector<Keyframe*> out;
  out.reserve(keyframes_.size());
  for (const auto& [id, kf] : keyframes_) out.push_back(kf);
  return out;
}

std::vector<MapPoint*> Map::Points() const {
  std::vector<MapPoint*> out;
  out.reserve(points_.size());
  for (const auto& [id, p] : points_) out.push_back(p);
  return out;
}

Keyframe* Map::FindKeyframe(int64_t id) const {
  auto it = keyframes_.find(id);
  return it == keyframes_.end() ? nullptr : it->second;
}

MapPoint* Map::FindPoint(int64_t id) const {
  auto it = points_.find(id);
  return it == points_.end() ? nullptr : it->second;
}

MapData Map::ToData() const {
  MapData data;
  for (const auto& [id, kf] : keyframes_) {
    KeyframeData k;
    k.id = kf->id;
    k.timestamp = kf->timestamp;
    k.world_from_cam = kf->WorldFromCam();
    k.rgb_path = kf->rgb_path;
    k.depth_path = kf->depth_path;
    k.descriptors = kf->features.descriptors;
    k.keypoints.reserve(kf->features.size());
    k.keypoint_point_ids.reserve(kf->features.size());
    for (size_t i = 0; i < kf->features.size(); ++i) {
      k.keypoints.push_back(ToKeypointData(kf->features, i));
      MapPoint* p = kf->points[i];
      k.keypoint_point_ids.push_back(p && !p->bad ? p->id : -1);
    }
    k.parent_id = kf->parent ? kf->parent->id : -1;
    for (const auto& [other, w] : kf->connections) {
      if (other->id > kf->id && !other->bad) data.covisibility.push_back({kf->id, other->id, w});
    }
    for (const auto& [other, w] : kf->object_connections) {
      if (other->id > kf->id && !other->bad) data.object_covisibility.push_back({kf->id, other->id, w});
    }
    data.keyframes.push_back(std::move(k));
  }
  for (const auto& [id, p] : points_) {
    MapPointData d;
    d.id = p->id;
    d.position = p->position;
    d.color = p->color;
    d.descriptor = p->descriptor;
    d.normal = p->normal;
    d.min_distance = p->min_distance;
    d.max_distance = p->max_distance;
    d.object_id = p->object_id();
    for (const auto& [kf, index] : p->observations) d.observations.push_back({kf->id, index});
    data.points.push_back(std::move(d));
  }
  return data;
}

}  // namespace voom
