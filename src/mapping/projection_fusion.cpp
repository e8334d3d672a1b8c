#include "voom/mapping/projection_fusion.h"

#include <algorithm>
#include <unordered_set>

#include "voom/features/orb_matcher.h"

namespace voom {

int MatchAtProjection(const FrameFeatures& f, const Rigid3& cam_from_world, const Eigen::Vector3d& center,
                      const MapPoint& p, const ProjectionFusionParams& params, std::vector<int>* window) {
  const Eigen::Vector3d pc = cam_from_world * p.position;
  if (pc.z() <= 0) return -1;
  const Eigen::Vector2d uv = params.camera.ProjectUndistorted(pc);
  const float u = float(uv.x()), v = float(uv.y());
  if (!f.bounds.Contains(u, v)) return -1;
  const float ur = float(u - params.intrinsics.bf / pc.z());
  const Eigen::Vector3d ray = p.position - center;
  const float distance = float(ray.norm());
  if (distance < p.MinDistanceInvariance() || distance > p.MaxDistanceInvariance()) return -1;
  if (ray.dot(p.normal) < 0.5 * distance) return -1;
  const int level = p.PredictScale(distance, f.scales);
  const float r = params.radius * f.scales.scale_factors[size_t(level)];
  f.FeaturesInArea(u, v, r, -1, -1, window);
  int best_distance = 256, best_index = -1;
  for (int idx : *window) {
    const cv::KeyPoint& kp = f.keypoints_undistorted[size_t(idx)];
    if (kp.octave < level - 1 || kp.octave > level) continue;
    if (!WithinFusionChi2(f, size_t(idx), u, v, ur, params)) continue;
    const int d = HammingDistance(p.descriptor, f.descriptors[size_t(idx)]);
    if (d < best_distance) {
      best_distance = d;
      best_index = idx;
    }
  }
  return best_distance <= params.max_descriptor_distance ? best_index : -1;
}

int FuseByProjection(Map& map, Keyframe* keyframe, const std::vector<MapPoint*>& points,
                     const ProjectionFusionParams& params) {
  const Eigen::Vector3d center = keyframe->CameraCenter();
  std::vector<int> window;
  int fused = 0;
  for (MapPoint* p : points) {
    if (!p || p->bad || p->IndexIn(keyframe) >= 0) continue;
    const int best_index = MatchAtProjection(keyframe->features, keyframe->cam_from_world, center, *p, params, &window);
    if (best_index < 0) continue;
    MapPoint* existing = keyframe->points[size_t(best_index)];
    if (existing && !existing->bad) {
      // Keep the better observed of the two.
      if (existing->observations.size() > p->observations.size()) {
        map.ReplacePoint(p, existing);
      } else {
        map.ReplacePoint(existing, p);
      }
    } else {
      p->AddObservation(keyframe, best_index);
      keyframe->AddPoint(p, best_index);
    }
    ++fused;
  }
  return fused;
}

int CountProjectionMatches(const FrameFeatures& f, const Rigid3& cam_from_world, const std::vector<MapPoint*>& points,
                           const ProjectionFusionParams& params) {
  const Eigen::Vector3d center = cam_from_world.Inverse().translation();
  std::vector<int> window;
  int count = 0;
  for (const MapPoint* p : points)
    if (p && !p->bad && MatchAtProjection(f, cam_from_world, center, *p, params, &window) >= 0) ++count;
  return count;
}

std::vector<MapPoint*> PointsOfOldKeyframes(const std::vector<Keyframe*>& seeds, int64_t newest_old,
                                            size_t second_neighbours) {
  std::vector<Keyframe*> old_keyframes;
  std::unordered_set<const Keyframe*> taken;
  auto take_old = [&](Keyframe* kf) {
    if (kf->bad || kf->id > newest_old || !taken.insert(kf).second) return;
    old_keyframes.push_back(kf);
  };
  for (Keyframe* kf : seeds) take_old(kf);
  const size_t first = old_keyframes.size();
  for (size_t k = 0; k < first; ++k)
    for (Keyframe* n2 : old_keyframes[k]->BestCovisibles(second_neighbours)) take_old(n2);
  std::vector<MapPoint*> old_points;
  std::unordered_set<const MapPoint*> offered;
  for (Keyframe* kf : old_keyframes)
    for (MapPoint* p : kf->MapPoints())
      if (offered.insert(p).second) old_points.push_back(p);
  return old_points;
}

OldMapVote VoteOfTheOldMap(const Keyframe& keyframe, const Rigid3& corrected, int64_t newest_old,
                           const std::vector<Keyframe*>& observers, size_t neighbours, size_t second_neighbours,
                           const ProjectionFusionParams& params) {
  const std::vector<Keyframe*> seeds(observers.begin(), observers.begin() + std::min(observers.size(), neighbours));
  const std::vector<MapPoint*> old_points = PointsOfOldKeyframes(seeds, newest_old, second_neighbours);
  OldMapVote vote;
  vote.old_points = old_points.size();
  vote.at_corrected = CountProjectionMatches(keyframe.features, corrected, old_points, params);
  vote.at_own = CountProjectionMatches(keyframe.features, keyframe.cam_from_world, old_points, params);
  return vote;
}

int FuseCorrectedWindow(Map& map, Keyframe* keyframe, int64_t newest_old, size_t neighbours,
                        size_t second_neighbours, const ProjectionFusionParams& params) {
  // The old map around the place: the old keyframes the verified points connected the
  // keyframe to, by weight, and their best neighbours from before the drift.
  std::vector<Keyframe*> seeds;
  for (Keyframe* n : keyframe->ordered_connections) {
    if (seeds.size() >= neighbours) break;
    if (!n->bad && n->id <= newest_old) seeds.push_back(n);
  }
  const std::vector<MapPoint*> old_points = PointsOfOldKeyframes(seeds, newest_old, second_neighbours);
  if (old_points.empty()) return 0;
  std::vector<Keyframe*> window;
  for (Keyframe* kf : map.Keyframes())
    if (!kf->bad && kf->id > newest_old) window.push_back(kf);
  int fused = 0;
  for (Keyframe* kf : window) fused += FuseByProjection(map, kf, old_points, params);
  for (Keyframe* kf : window) {
    if (kf->bad) continue;
    for (MapPoint* p : kf->MapPoints()) p->UpdateNormalAndDepth();
    kf->UpdateConnections();
  }
  return fused;
}

}  // namespace voom
