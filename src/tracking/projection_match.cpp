#include "voom/tracking/projection_match.h"

#include <algorithm>
#include <map>
#include <unordered_set>
#include <utility>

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

std::vector<Keyframe*> ObserversByCount(const std::vector<const MapPoint*>& points, int64_t newest_old) {
  std::map<Keyframe*, int, ById> count;
  for (const MapPoint* p : points)
    for (const auto& [kf, index] : p->observations)
      if (kf->id <= newest_old) ++count[kf];
  std::vector<std::pair<int, Keyframe*>> ranked;
  for (const auto& [kf, n] : count) ranked.push_back({n, kf});
  std::stable_sort(ranked.begin(), ranked.end(), [](const auto& a, const auto& b) { return a.first > b.first; });
  std::vector<Keyframe*> out;
  for (const auto& [n, kf] : ranked) out.push_back(kf);
  return out;
}

OldMapVote VoteOfTheOldMap(const FrameFeatures& f, const Rigid3& own, const Rigid3& corrected, int64_t newest_old,
                           const std::vector<Keyframe*>& observers, size_t neighbours, size_t second_neighbours,
                           const ProjectionFusionParams& params) {
  const std::vector<Keyframe*> seeds(observers.begin(), observers.begin() + std::min(observers.size(), neighbours));
  const std::vector<MapPoint*> old_points = PointsOfOldKeyframes(seeds, newest_old, second_neighbours);
  OldMapVote vote;
  vote.old_points = old_points.size();
  vote.at_corrected = CountProjectionMatches(f, corrected, old_points, params);
  vote.at_own = CountProjectionMatches(f, own, old_points, params);
  return vote;
}

}  // namespace voom
