#include "voom/mapping/projection_fusion.h"

namespace voom {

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
