#include "voom/objects/object_map.h"

#include <algorithm>
#include <cmath>
#include <set>

namespace voom {

int Object::Category() const {
  std::map<int, std::pair<int, double>> votes;  // category -> (count, summed score)
  for (const auto& o : observations) {
    auto& v = votes[o.category];
    v.first += 1;
    v.second += o.score;
  }
  int best = observations.empty() ? 0 : observations.front().category;
  std::pair<int, double> best_vote{-1, -1.0};
  for (const auto& [category, vote] : votes) {
    if (vote > best_vote) {
      best_vote = vote;
      best = category;
    }
  }
  return best;
}

double Object::Score() const {
  if (observations.empty()) return 0.0;
  double sum = 0;
  for (const auto& o : observations) sum += o.score;
  return sum / double(observations.size());
}

bool Object::ObservedIn(int64_t keyframe_id) const {
  return std::any_of(observations.begin(), observations.end(),
                     [&](const ObjectObservation& o) { return o.keyframe_id == keyframe_id; });
}

ObjectMapOptions ObjectMapOptions::FromConfig(const ObjectOptions& objects) {
  ObjectMapOptions options;
  options.objects = objects;
  options.association = ParseAssociationMethod(objects.association);
  options.observation = ParseObservationModel(objects.observation);
  options.refinement.model = options.observation;
  return options;
}

ObjectMap::ObjectMap(ObjectMapOptions options) : options_(std::move(options)) {
  options_.refinement.model = options_.observation;
}

std::vector<ObjectProjection> ObjectMap::VisibleObjectsLocked(const Rigid3& cam_from_world,
                                                              const PinholeCamera& camera) const {
  std::vector<ObjectProjection> visible;
  for (const auto& [id, object] : objects_) {
    const ProjectionResult p = ProjectEllipsoid(object.ellipsoid, cam_from_world, camera, options_.min_depth);
    if (!p.visible()) continue;
    visible.push_back({id, object.Category(), p.ellipse});
  }
  return visible;
}

std::vector<ObjectProjection> ObjectMap::VisibleObjects(const Rigid3& cam_from_world,
                                                        const PinholeCamera& camera) const {
  std::lock_guard<std::mutex> lock(mutex_);
  return VisibleObjectsLocked(cam_from_world, camera);
}

std::vector<int64_t> ObjectMap::Associate(const Rigid3& cam_from_world, const PinholeCamera& camera,
                                          const std::vector<ObjectDetection>& detections) const {
  std::vector<ObjectProjection> visible;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    visible = VisibleObjectsLocked(cam_from_world, camera);
  }
  const std::vector<int> match =
      AssociateDetections(detections, visible, options_.association, options_.observation, options_.objects);
  std::vector<int64_t> ids(detections.size(), -1);
  for (size_t i = 0; i < match.size(); ++i) {
    if (match[i] >= 0) ids[i] = visible[match[i]].object_id;
  }
  return ids;
}

std::optional<Ellipsoid> ObjectMap::InitializeObject(const KeyframeObjectsInput& input,
                                                     const ObjectDetection& detection) const {
  if (!input.depth.empty() && input.depth.type() == CV_32F) {
    auto init = InitializeEllipsoidFromDepth(input.depth, detection.raw_box, input.camera, input.world_from_cam,
                                             options_.world_up, options_.init);
    if (init) return init->ellipsoid;
  }
  // No usable depth: the map points inside the shrunk box, through the same robust test.
  const Rigid3 cam_from_world = input.world_from_cam.Inverse();
  const double sx = options_.init.box_shrink * detection.box.Width();
  const double sy = options_.init.box_shrink * detection.box.Height();
  const Box shrunk{detection.box.x1 + sx, detection.box.y1 + sy, detection.box.x2 - sx, detection.box.y2 - sy};
  std::vector<Eigen::Vector3d> points;
  std::vector<double> depths;
  for (const auto& mp : input.map_points) {
    if (!shrunk.Contains(mp.pixel)) continue;
    const Eigen::Vector3d p = cam_from_world * mp.position;
    if (p.z() <= options_.init.min_depth) continue;
    points.push_back(p);
    depths.push_back(p.z());
  }
  if (points.size() < 5) return std::nullopt;
  std::vector<double> sorted = depths;
  std::nth_element(sorted.begin(), sorted.begin() + sorted.size() / 2, sorted.end());
  const double median = sorted[sorted.size() / 2];
  for (auto& d : sorted) d = std::abs(d - median);
  std::nth_element(sorted.begin(), sorted.begin() + sorted.size() / 2, sorted.end());
  const double band = std::max(options_.init.mad_factor * 1.4826 * sorted[sorted.size() / 2], options_.init.min_depth_band);
  std::vector<Eigen::Vector3d> kept;
  for (size_t i = 0; i < points.size(); ++i) {
    if (std::abs(depths[i] - median) <= band) kept.push_back(points[i]);
  }
  SingleViewInitOptions sparse = options_.init;
  sparse.min_points = 5;
  auto init = InitializeEllipsoidFromPoints(kept, input.world_from_cam, options_.world_up, sparse);
  if (!init) return std::nullopt;
  // Few points: take the lateral size from the box at the centre depth instead.
  Ellipsoid e = init->ellipsoid;
  const double z = (cam_from_world * e.center).z();
  if (z > options_.min_depth) {
    const double ax = 0.5 * detection.box.Width() * z / input.camera.fx;
    const double az = 0.5 * detection.box.Height() * z / input.camera.fy;
    // The depth semi-axis keeps the points' estimate, bounded by the new lateral ones.
    const double ay = std::min(e.axes.y(), std::min(ax, az));
    e.axes = Eigen::Vector3d(std::max(ax, options_.init.min_axis), std::max(ay, options_.init.min_axis),
                             std::max(az, options_.init.min_axis));
  }
  return e;
}

bool ObjectMap::Mergeable(const Object& a, const Object& b) const {
  const bool a_in_b = b.ellipsoid.Contains(a.ellipsoid.center);
  const bool b_in_a = a.ellipsoid.Contains(b.ellipsoid.center);
  if (a_in_b && b_in_a) return true;
  if ((a_in_b || b_in_a) && EllipsoidIoU(a.ellipsoid, b.ellipsoid) >= options_.merge_iou) return true;
  const bool a_smaller = a.ellipsoid.Volume() < b.ellipsoid.Volume();
  const Ellipsoid& small = a_smaller ? a.ellipsoid : b.ellipsoid;
  Ellipsoid large = a_smaller ? b.ellipsoid : a.ellipsoid;
  large.axes *= options_.merge_fragment_inflation;
  return large.Contains(small.center) && EllipsoidInsideFraction(small, large) >= options_.merge_fragment_inside;
}

void ObjectMap::MergeInto(Object& a, Object& b, KeyframeObjectsResult* result, PointOwners* owners) {
  for (const auto& o : b.observations) {
    auto same = std::find_if(a.observations.begin(), a.observations.end(),
                             [&](const ObjectObservation& x) { return x.keyframe_id == o.keyframe_id; });
    if (same == a.observations.end()) {
      a.observations.push_back(o);
    } else if (o.score > same->score) {
      *same = o;
    }
  }
  // b's points go with it (the caller's Map::MergeObjects moves them in the map).
  for (auto& [point, owner] : *owners) {
    if (owner == b.id) owner = a.id;
  }
  a.last_seen_keyframe_count = std::max(a.last_seen_keyframe_count, b.last_seen_keyframe_count);
  result->merged.emplace_back(b.id, a.id);
  for (auto& id : result->detection_objects) {
    if (id == b.id) id = a.id;
  }
  objects_.erase(b.id);
}

KeyframeObjectsResult ObjectMap::AddKeyframe(const KeyframeObjectsInput& input) {
  std::lock_guard<std::mutex> lock(mutex_);
  KeyframeObjectsResult result;
  const int64_t now = ++keyframe_count_;
  const PinholeCamera intrinsics = input.camera.Undistorted();
  if (!camera_) camera_ = intrinsics;
  const Rigid3 cam_from_world = input.world_from_cam.Inverse();
  KeyframePoses poses = input.keyframe_poses;
  poses[input.keyframe_id] = input.world_from_cam;
  PointOwners owners;
  for (const auto& mp : input.map_points) {
    if (mp.object_id >= 0) owners[mp.id] = mp.object_id;
  }

  result.detection_objects.assign(input.detections.size(), -1);
  std::set<int64_t> touched;
  auto observe = [&](Object& object, const ObjectDetection& d) {
    ObjectObservation obs{input.keyframe_id, d.category, d.score, d.ellipse, d.box, d.truncated};
    auto same = std::find_if(object.observations.begin(), object.observations.end(),
                             [&](const ObjectObservation& x) { return x.keyframe_id == input.keyframe_id; });
    if (same == object.observations.end()) {
      object.observations.push_back(obs);
    } else if (obs.score > same->score) {
      *same = obs;
    }
    object.last_seen_keyframe_count = now;
    touched.insert(object.id);
  };

  // 1. Associated detections.
  for (size_t i = 0; i < input.detections.size(); ++i) {
    const int64_t id = i < input.associations.size() ? input.associations[i] : -1;
    auto it = id >= 0 ? objects_.find(id) : objects_.end();
    if (it == objects_.end()) continue;
    observe(it->second, input.detections[i]);
    result.detection_objects[i] = id;
  }

  // 2. New objects from unmatched detections with enough map points inside the box.
  for (size_t i = 0; i < input.detections.size(); ++i) {
    if (result.detection_objects[i] >= 0) continue;
    const ObjectDetection& d = input.detections[i];
    if (d.truncated) continue;  // its extent is unknown
    int inside = 0;
    for (const auto& mp : input.map_points) inside += d.box.Contains(mp.pixel) ? 1 : 0;
    if (inside < options_.objects.min_points_new_object) continue;
    auto ellipsoid = InitializeObject(input, d);
    if (!ellipsoid) continue;
    // The new object must project into this keyframe (sanity of the initialisation).
    if (!ProjectEllipsoid(*ellipsoid, cam_from_world, intrinsics, options_.min_depth).visible()) continue;
    Object object;
    object.id = next_id_++;
    object.ellipsoid = *ellipsoid;
    object.prior = *ellipsoid;
    const int64_t id = object.id;
    objects_.emplace(id, std::move(object));
    observe(objects_.at(id), d);
    result.detection_objects[i] = id;
    result.created.push_back(id);
  }

  // 3. Refine what this keyframe observed.
  if (options_.refine_on_keyframe) {
    for (int64_t id : touched) {
      auto it = objects_.find(id);
      if (it != objects_.end() && RefineLocked(it->second, poses).refined) ++result.refined;
    }
  }

  // 4. Merge duplicates of one physical object (the touched ones against all others).
  for (int64_t id : touched) {
    auto it = objects_.find(id);
    if (it == objects_.end()) continue;
    for (auto other = objects_.begin(); other != objects_.end();) {
      if (other->first == id || !Mergeable(it->second, other->second)) {
        ++other;
        continue;
      }
      Object& a = it->second;
      Object& b = other->second;
      ++other;  // b is erased by MergeInto
      // Keep the better-established object (more keyframes; then the older one).
      const bool keep_a = a.NumKeyframes() > b.NumKeyframes() || (a.NumKeyframes() == b.NumKeyframes() && a.id < b.id);
      if (keep_a) {
        MergeInto(a, b, &result, &owners);
      } else {
        const int64_t kept_id = b.id;
        MergeInto(b, a, &result, &owners);
        it = objects_.find(kept_id);
        break;
      }
    }
    if (it != objects_.end() && options_.refine_on_keyframe && it->second.NumKeyframes() >= options_.refinement.min_observations) {
      RefineLocked(it->second, poses);
    }
  }

  // 5. Attach this keyframe's map points to the observed objects containing them.
  std::vector<int64_t> observed_here;
  for (const auto& [id, object] : objects_) {
    if (object.ObservedIn(input.keyframe_id)) observed_here.push_back(id);
  }
  for (const auto& mp : input.map_points) {
    int64_t best = -1;
    double best_radius = options_.attach_inflation;
    for (int64_t id : observed_here) {
      const double r = objects_.at(id).ellipsoid.NormalisedRadius(mp.position);
      if (r <= best_radius) {
        best_radius = r;
        best = id;
      }
    }
    if (best < 0) continue;
    auto owner = owners.find(mp.id);
    if (owner != owners.end()) {
      if (owner->second == best) continue;
      auto previous = objects_.find(owner->second);
      // A point stays with its object unless it is deeper inside the new one.
      if (previous != objects_.end() && previous->second.ellipsoid.NormalisedRadius(mp.position) <= best_radius) continue;
    }
    owners[mp.id] = best;
    result.attached.emplace_back(mp.id, best);
  }

  // 6. Cull objects seen in too few keyframes, long enough ago.
  std::vector<int64_t> cull;
  for (const auto& [id, object] : objects_) {
    if (object.NumKeyframes() <= options_.objects.cull_min_keyframes &&
        now - object.last_seen_keyframe_count >= options_.objects.cull_after_keyframes) {
      cull.push_back(id);
    }
  }
  for (int64_t id : cull) {
    objects_.erase(id);
    result.culled.push_back(id);
    for (auto& d : result.detection_objects) {
      if (d == id) d = -1;
    }
    // Its points are released with it (the caller's Map::RemoveObject).
    auto& attached = result.attached;
    attached.erase(std::remove_if(attached.begin(), attached.end(), [&](const auto& a) { return a.second == id; }),
                   attached.end());
  }
  return result;
}

std::vector<RefinementObservation> ObjectMap::ObservationsLocked(const Object& object,
                                                                const KeyframePoses& poses) const {
  std::vector<RefinementObservation> observations;
  if (!camera_) return observations;
  for (const auto& o : object.observations) {
    if (o.truncated) continue;
    auto world_from_cam = poses.find(o.keyframe_id);
    if (world_from_cam == poses.end()) continue;
    observations.push_back({world_from_cam->second.Inverse(), *camera_, o.Observed(options_.observation)});
  }
  return observations;
}

RefinementSummary ObjectMap::RefineLocked(Object& object, const KeyframePoses& poses) {
  RefinementOptions refinement = options_.refinement;
  refinement.model = options_.observation;
  return RefineEllipsoid(ObservationsLocked(object, poses), &object.ellipsoid, refinement, &object.prior);
}

std::vector<std::pair<int64_t, RefinementSummary>> ObjectMap::RefineObjects(const std::vector<int64_t>* ids,
                                                                           const KeyframePoseLookup& lookup) {
  // The lookup may take the caller's locks: call it without holding ours.
  std::set<int64_t> keyframe_ids;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    for (const auto& [id, object] : objects_) {
      if (ids && std::find(ids->begin(), ids->end(), id) == ids->end()) continue;
      for (const auto& o : object.observations) keyframe_ids.insert(o.keyframe_id);
    }
  }
  KeyframePoses poses;
  for (int64_t kf : keyframe_ids) {
    if (auto pose = lookup(kf)) poses.emplace(kf, *pose);
  }
  struct Job {
    int64_t id;
    size_t num_observations;
    Ellipsoid ellipsoid, prior;
    std::vector<RefinementObservation> observations;
    RefinementSummary summary;
  };
  std::vector<Job> jobs;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    for (const auto& [id, object] : objects_) {
      if (ids && std::find(ids->begin(), ids->end(), id) == ids->end()) continue;
      jobs.push_back({id, object.observations.size(), object.ellipsoid, object.prior, ObservationsLocked(object, poses), {}});
    }
  }
  RefinementOptions refinement = options_.refinement;
  refinement.model = options_.observation;
  // Solved without the lock, so tracking (Associate) is not held up.
  for (Job& job : jobs) job.summary = RefineEllipsoid(job.observations, &job.ellipsoid, refinement, &job.prior);
  std::vector<std::pair<int64_t, RefinementSummary>> out;
  std::lock_guard<std::mutex> lock(mutex_);
  for (Job& job : jobs) {
    auto it = objects_.find(job.id);
    // Skip objects changed meanwhile (new observations, merged, culled).
    if (it == objects_.end() || it->second.observations.size() != job.num_observations) {
      job.summary.refined = false;
    } else if (job.summary.refined) {
      it->second.ellipsoid = job.ellipsoid;
    }
    out.emplace_back(job.id, job.summary);
  }
  return out;
}

RefinementSummary ObjectMap::Refine(int64_t object_id, const KeyframePoseLookup& lookup) {
  const std::vector<int64_t> ids = {object_id};
  const auto results = RefineObjects(&ids, lookup);
  return results.empty() ? RefinementSummary{} : results.front().second;
}

int ObjectMap::RefineAll(const KeyframePoseLookup& lookup) {
  int refined = 0;
  for (const auto& [id, summary] : RefineObjects(nullptr, lookup)) refined += summary.refined ? 1 : 0;
  return refined;
}

std::vector<int64_t> ObjectMap::RemoveKeyframe(int64_t keyframe_id) {
  std::lock_guard<std::mutex> lock(mutex_);
  std::vector<int64_t> removed;
  for (auto& [id, object] : objects_) {
    auto& obs = object.observations;
    obs.erase(std::remove_if(obs.begin(), obs.end(),
                             [&](const ObjectObservation& o) { return o.keyframe_id == keyframe_id; }),
              obs.end());
    if (obs.empty()) removed.push_back(id);
  }
  for (int64_t id : removed) objects_.erase(id);
  return removed;
}

size_t ObjectMap::size() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return objects_.size();
}

std::vector<int64_t> ObjectMap::Ids() const {
  std::lock_guard<std::mutex> lock(mutex_);
  std::vector<int64_t> ids;
  for (const auto& [id, object] : objects_) ids.push_back(id);
  return ids;
}

std::optional<Object> ObjectMap::Find(int64_t id) const {
  std::lock_guard<std::mutex> lock(mutex_);
  auto it = objects_.find(id);
  if (it == objects_.end()) return std::nullopt;
  return it->second;
}

std::vector<Object> ObjectMap::Objects() const {
  std::lock_guard<std::mutex> lock(mutex_);
  std::vector<Object> out;
  for (const auto& [id, object] : objects_) out.push_back(object);
  return out;
}

int64_t ObjectMap::NumKeyframesAdded() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return keyframe_count_;
}

std::vector<ObjectData> ObjectMap::ToData() const {
  std::lock_guard<std::mutex> lock(mutex_);
  std::vector<ObjectData> out;
  for (const auto& [id, object] : objects_) {
    ObjectData d;
    d.id = id;
    d.category = object.Category();
    d.center = object.ellipsoid.center;
    d.axes = object.ellipsoid.axes;
    d.rotation = object.ellipsoid.rotation.normalized();
    d.score = object.Score();
    for (const auto& o : object.observations) {
      ObjectObservationData od;
      od.keyframe_id = o.keyframe_id;
      od.category = o.category;
      od.score = o.score;
      od.ellipse = {o.ellipse.center.x(), o.ellipse.center.y(), o.ellipse.a, o.ellipse.b, o.ellipse.angle};
      od.box = {o.box.x1, o.box.y1, o.box.x2, o.box.y2};
      d.observations.push_back(od);
    }
    out.push_back(std::move(d));
  }
  return out;
}

void ObjectMap::FromData(const std::vector<ObjectData>& objects, const PinholeCamera& camera) {
  std::lock_guard<std::mutex> lock(mutex_);
  objects_.clear();
  camera_ = camera.Undistorted();
  next_id_ = 0;
  for (const ObjectData& d : objects) {
    Object o;
    o.id = d.id;
    o.ellipsoid.center = d.center;
    o.ellipsoid.axes = d.axes;
    o.ellipsoid.rotation = d.rotation.normalized();
    o.last_seen_keyframe_count = keyframe_count_;
    for (const auto& od : d.observations) {
      ObjectObservation obs;
      obs.keyframe_id = od.keyframe_id;
      obs.category = od.category;
      obs.score = od.score;
      obs.ellipse = Ellipse::FromAxes({od.ellipse[0], od.ellipse[1]}, od.ellipse[2], od.ellipse[3], od.ellipse[4]);
      obs.box = {od.box[0], od.box[1], od.box[2], od.box[3]};
      o.observations.push_back(obs);
    }
    next_id_ = std::max(next_id_, d.id + 1);
    objects_[d.id] = std::move(o);
  }
}

}  // namespace voom
