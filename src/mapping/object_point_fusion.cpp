#include "voom/mapping/object_point_fusion.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <map>
#include <set>
#include <unordered_set>

#include "voom/features/orb_matcher.h"
#include "voom/tracking/projection_match.h"

namespace voom {

namespace {

// An old point and the keyframe's keypoint it corresponds to; pairs[k] is its 3D pair.
struct Correspondence {
  int keypoint;
  MapPoint* point;
  bool linked;  // the keyframe already observes the point there (tracking matched it)
};

void MatchObjectPoints(Keyframe* keyframe, const std::vector<ObjectPointCandidates>& sets, const PinholeCamera& camera,
                       const ObjectFusionOptions& options, std::vector<Correspondence>* out,
                       std::vector<PointPair>* pairs) {
  // (camera: the keypoints' back-projection.)
  const FrameFeatures& f = keyframe->features;
  std::unordered_set<const MapPoint*> offered;
  std::vector<bool> keypoint_taken(f.size(), false);
  auto add = [&](int i, MapPoint* p, bool linked) {
    offered.insert(p);
    keypoint_taken[size_t(i)] = true;
    out->push_back({i, p, linked});
    // Scored by age: when the keyframe holds two versions of the object (the old points and
    // a drifted recent copy of them, both self-consistent), the older one is the map before
    // the drift, and it wins unless it is much smaller.
    pairs->push_back(MakePointPair(f, size_t(i), p->position, camera, double(keyframe->id - p->first_keyframe_id)));
  };
  for (const auto& set : sets) {
    std::vector<MapPoint*> points;
    for (MapPoint* p : set.points) {
      if (!p || p->bad || offered.count(p)) continue;
      if (keyframe->id - p->first_keyframe_id < options.min_age_keyframes) continue;
      // Old points tracking already matched take part in the fit as they are.
      const int index = p->IndexIn(keyframe);
      if (index < 0) {
        points.push_back(p);
      } else if (f.HasDepth(size_t(index)) && !keypoint_taken[size_t(index)]) {
        add(index, p, true);
      }
    }
    std::vector<int> keypoints;
    for (int i : set.keypoint_indices)
      if (f.HasDepth(size_t(i)) && !keypoint_taken[size_t(i)]) keypoints.push_back(i);
    if (keypoints.empty() || points.size() < 3) continue;
    std::vector<Descriptor> query, train;
    for (int i : keypoints) query.push_back(f.descriptors[size_t(i)]);
    for (MapPoint* p : points) train.push_back(p->descriptor);
    DescriptorSearchOptions search;
    search.max_distance = options.max_descriptor_distance;
    search.ratio = options.ratio;
    search.check_orientation = false;
    const auto matches = SearchByDescriptor(query, {}, train, {}, search);
    for (size_t k = 0; k < matches.size(); ++k) {
      if (matches[k] < 0) continue;
      MapPoint* p = points[size_t(matches[k])];
      if (!offered.count(p)) add(keypoints[k], p, false);
    }
  }
}

// Newest keyframe, among those that observe the verified old points, made before the recent
// window: the last one that saw the old map (tracking may have matched old points from recent
// keyframes too: those are not counted). -1 if none.
int64_t NewestOldKeyframe(const Keyframe* keyframe, const std::vector<Correspondence>& c,
                          const std::vector<size_t>& inliers, const ObjectFusionOptions& options) {
  int64_t newest_old = -1;
  for (size_t k : inliers)
    for (const auto& [kf, index] : c[k].point->observations)
      if (keyframe->id - kf->id >= options.min_age_keyframes) newest_old = std::max(newest_old, kf->id);
  return newest_old;
}

// The keyframes up to `newest_old` that observe the verified old points, most of them first.
std::vector<Keyframe*> OldObservers(const std::vector<Correspondence>& c, const std::vector<size_t>& inliers,
                                    int64_t newest_old) {
  std::vector<const MapPoint*> points;
  for (size_t k : inliers) points.push_back(c[k].point);
  return ObserversByCount(points, newest_old);
}

// Moves the keyframes made after `newest_old` and the points only they observe onto the old
// map (see the header). Drift grows along the path, so the correction grows with it: keyframe
// k takes the fraction (k - newest_old) / (keyframe - newest_old) of corrected_from_drifted
// (interpolated on SE(3)), a point the fraction of the keyframe that made it.
void CorrectRecentPath(Map& map, Keyframe* keyframe, const std::vector<Correspondence>& c,
                       const std::vector<size_t>& inliers, int64_t newest_old, const Rigid3& corrected_from_drifted,
                       ObjectFusionResult* result) {
  std::unordered_set<const MapPoint*> stay;
  for (size_t k : inliers) {
    stay.insert(c[k].point);
    // The recent duplicate at the keypoint is merged into the old point, not moved.
    if (const MapPoint* duplicate = keyframe->points[size_t(c[k].keypoint)]) stay.insert(duplicate);
  }
  const double span = double(keyframe->id - newest_old);
  auto correction_at = [&](int64_t id) {
    const double t = std::clamp(double(id - newest_old) / span, 0.0, 1.0);
    return Rigid3::Interpolate(Rigid3::Identity(), corrected_from_drifted, t);
  };
  std::vector<Keyframe*> path;
  for (Keyframe* kf : map.Keyframes())
    if (!kf->bad && kf->id > newest_old) path.push_back(kf);
  std::set<MapPoint*, ById> moved;
  for (Keyframe* kf : path) {
    for (MapPoint* p : kf->MapPoints()) {
      if (p->bad || stay.count(p)) continue;
      // Points the old map observes stay where it put them.
      bool seen_by_old = false;
      for (const auto& [observer, index] : p->observations) seen_by_old |= observer->id <= newest_old;
      if (!seen_by_old) moved.insert(p);
    }
  }
  for (Keyframe* kf : path) kf->cam_from_world = kf->cam_from_world * correction_at(kf->id).Inverse();
  for (MapPoint* p : moved) {
    p->position = correction_at(p->first_keyframe_id) * p->position;
    p->UpdateNormalAndDepth();
  }
  result->corrected_keyframes = int(path.size());
  result->corrected_points = int(moved.size());
  result->newest_old_keyframe = newest_old;
}

}  // namespace

ObjectFusionResult FuseObjectPoints(Map& map, Keyframe* keyframe, const std::vector<ObjectPointCandidates>& sets,
                                    const PinholeCamera& camera, const PoseConsensus& check,
                                    const ObjectFusionOptions& options) {
  ObjectFusionResult result;
  if (keyframe->bad) return result;
  std::vector<Correspondence> c;
  std::vector<PointPair> pairs;
  MatchObjectPoints(keyframe, sets, camera, options, &c, &pairs);
  result.matches = int(c.size());
  if (int(c.size()) < options.min_inliers) return result;
  const RigidConsensus consensus = check.Find(pairs, options.iterations, uint32_t(keyframe->id) * 2654435761u + 1u);
  const std::vector<size_t>& best = consensus.inliers;
  if (int(best.size()) < options.min_inliers || double(best.size()) < options.min_inlier_ratio * double(c.size()))
    return result;
  // keyframe->cam_from_world = consensus pose * corrected_from_drifted.
  const Rigid3 correction = consensus.cam_from_world.Inverse() * keyframe->cam_from_world;
  const Eigen::Vector3d centre_shift = correction * keyframe->CameraCenter() - keyframe->CameraCenter();
  const double angle = Eigen::AngleAxisd(correction.rotation()).angle();
  if (centre_shift.norm() > options.max_correction_translation || angle > options.max_correction_angle) return result;
  result.accepted = true;
  result.inliers = int(best.size());
  // Drift: the keyframe's own pose explains too few of the verified old points. Otherwise the
  // map is already where the old points are, and only the matches consistent with both poses
  // are fused (no correction: moving the window by the fit's own noise would add error).
  const std::vector<size_t> agreed = check.Agreeing(consensus, keyframe->cam_from_world, pairs);
  result.drifted = double(agreed.size()) < options.drift_agreement * double(best.size());
  std::vector<size_t> fused = best;
  if (!result.drifted) {
    fused = agreed;
  } else {
    const int64_t newest_old = NewestOldKeyframe(keyframe, c, best, options);
    if (newest_old < 0) return ObjectFusionResult();
    if (options.confirm_correction &&
        !options.confirm_correction(*keyframe, consensus.cam_from_world, newest_old, OldObservers(c, best, newest_old))) {
      ObjectFusionResult refused;
      refused.matches = result.matches;
      refused.inliers = result.inliers;
      refused.drifted = true;
      refused.correction_refused = true;
      return refused;
    }
    result.world_correction = correction;
    result.correction_shift = centre_shift.norm();
    result.correction_angle = angle;
    CorrectRecentPath(map, keyframe, c, best, newest_old, correction, &result);
    map.RecordWorldCorrection(correction);
  }
  for (size_t k : fused) {
    MapPoint* old_point = c[k].point;
    if (old_point->bad || old_point->IndexIn(keyframe) >= 0) continue;
    MapPoint* current = keyframe->points[size_t(c[k].keypoint)];
    if (current && !current->bad) {
      // The keypoint already holds a point: a recent duplicate of the old one.
      if (current->first_keyframe_id <= old_point->first_keyframe_id) continue;
      map.ReplacePoint(current, old_point);
      ++result.merged;
      if (old_point->IndexIn(keyframe) >= 0) continue;
    }
    old_point->AddObservation(keyframe, c[k].keypoint);
    keyframe->AddPoint(old_point, c[k].keypoint);
    old_point->UpdateNormalAndDepth();
    ++result.added;
  }
  if (result.added > 0 || result.merged > 0) keyframe->UpdateConnections();
  return result;
}

}  // namespace voom
