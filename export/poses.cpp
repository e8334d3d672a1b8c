// Keyframe poses from another trajectory, and maps of every frame of a sequence
// (`voom export --poses`), so dense products can be built from ground truth or another
// system's estimate.
#include <algorithm>
#include <cmath>

#include "voom/core/error.h"
#include "voom/export/export.h"

namespace voom {

namespace {

std::vector<StampedPose> Sorted(const std::vector<StampedPose>& trajectory, const std::string& path) {
  if (trajectory.empty()) throw InputError(path + ": no poses in the trajectory");
  for (const StampedPose& p : trajectory) {
    if (!std::isfinite(p.timestamp) || !p.world_from_cam.IsFinite())
      throw InputError(path + ": pose at t = " + std::to_string(p.timestamp) + " is not finite");
  }
  std::vector<StampedPose> sorted = trajectory;
  std::stable_sort(sorted.begin(), sorted.end(),
                   [](const StampedPose& a, const StampedPose& b) { return a.timestamp < b.timestamp; });
  return sorted;
}

void CheckMatched(const PoseSubstitution& s, const std::string& path, double max_dt, const char* what) {
  if (s.replaced == 0) {
    throw InputError(path + ": no pose within " + std::to_string(max_dt) + " s of any " + what +
                     " timestamp (wrong trajectory, or raise --max-dt)");
  }
}

// A keyframe of the depth products alone: pose and images, no features.
KeyframeData ImageOnlyKeyframe(int64_t id, const FrameData& frame) {
  KeyframeData keyframe;
  keyframe.id = id;
  keyframe.timestamp = frame.timestamp;
  keyframe.world_from_cam = frame.world_from_cam;
  keyframe.rgb_path = frame.rgb_path;
  keyframe.depth_path = frame.depth_path;
  return keyframe;
}

}  // namespace

PoseSubstitution ReplaceKeyframePoses(const std::vector<StampedPose>& trajectory, const std::string& path,
                                      double max_dt, MapData* map) {
  const std::vector<StampedPose> sorted = Sorted(trajectory, path);
  PoseSubstitution s;
  std::vector<KeyframeData> kept;
  for (KeyframeData& keyframe : map->keyframes) {
    const std::optional<Rigid3> pose = PoseAt(sorted, keyframe.timestamp, max_dt);
    if (!pose) {
      ++s.dropped;
      continue;
    }
    keyframe.world_from_cam = *pose;
    kept.push_back(std::move(keyframe));
    ++s.replaced;
  }
  map->keyframes = std::move(kept);
  CheckMatched(s, path, max_dt, "keyframe");
  return s;
}

MapData MapFromSequence(const TumSequence& sequence, const SystemConfig& config,
                        const std::vector<StampedPose>& trajectory, const std::string& path, double max_dt,
                        int frame_step, PoseSubstitution* substitution) {
  if (frame_step < 1) throw ConfigError("export option --frame-step must be >= 1");
  const std::vector<StampedPose> sorted = Sorted(trajectory, path);
  MapData map;
  map.camera = config.camera;
  map.depth_map_factor = config.depth_map_factor;
  map.bf = config.bf;
  map.sequence_dir = sequence.dir();
  PoseSubstitution s;
  for (size_t i = 0; i < sequence.size(); i += size_t(frame_step)) {
    const RgbdEntry& entry = sequence.entry(i);
    const std::optional<Rigid3> pose = PoseAt(sorted, entry.rgb_time, max_dt);
    if (!pose) {
      ++s.dropped;
      continue;
    }
    map.keyframes.push_back(ImageOnlyKeyframe(int64_t(i), {entry.rgb_time, *pose, entry.rgb_path, entry.depth_path}));
    ++s.replaced;
  }
  CheckMatched(s, path, max_dt, "frame");
  if (substitution) *substitution = s;
  return map;
}

void UseTrackedFrames(int frame_step, MapData* map) {
  if (frame_step < 1) throw ConfigError("export option --frame-step must be >= 1");
  if (map->frames.empty()) throw InputError(map->MessagePrefix() + "the map holds no tracked frames for --frames all");
  std::vector<KeyframeData> frames;
  for (size_t i = 0; i < map->frames.size(); i += size_t(frame_step)) {
    frames.push_back(ImageOnlyKeyframe(int64_t(i), map->frames[i]));
  }
  map->keyframes = std::move(frames);
}

}  // namespace voom
