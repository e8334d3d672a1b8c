#include "voom/mapping/slam_system.h"

#include "voom/map/map.h"
#include "voom/mapping/local_mapper.h"
#include "voom/tracking/tracker.h"

namespace voom {

struct SlamSystem::Impl {
  Impl(const SystemConfig& config, bool sequential)
      : config(config), tracker(config, map, timer), mapper(config, map, timer, sequential) {
    tracker.SetKeyFrameSink(&mapper);
  }
  SystemConfig config;
  StageTimer timer;
  Map map;
  Tracker tracker;
  LocalMapper mapper;
  bool objects_enabled = false;
  RunStats stats;
  bool finished = false;
};

SlamSystem::SlamSystem(const SystemConfig& config, bool sequential, bool objects_enabled)
    : impl_(std::make_unique<Impl>(config, sequential)) {
  impl_->objects_enabled = objects_enabled;
}

SlamSystem::~SlamSystem() { Finish(); }

TrackState SlamSystem::Track(const RgbdInput& input) {
  const TrackingState state = impl_->tracker.Track(input.timestamp, input.color, input.depth, input.rgb_path,
                                                   input.depth_path);
  RunStats& s = impl_->stats;
  ++s.frames;
  switch (state) {
    case TrackingState::kOk:
      ++s.tracked;
      if (impl_->tracker.JustRelocalised()) {
        ++s.relocalised;
        return TrackState::kRelocalised;
      }
      return TrackState::kOk;
    case TrackingState::kNotInitialised:
      ++s.lost;
      return TrackState::kNotInitialised;
    case TrackingState::kLost:
    default:
      ++s.lost;
      return TrackState::kLost;
  }
}

void SlamSystem::Finish() {
  if (impl_->finished) return;
  impl_->mapper.Finish();
  impl_->finished = true;
}

std::vector<StampedPose> SlamSystem::FrameTrajectory() const {
  std::lock_guard<std::mutex> lock(impl_->map.mutex());
  std::vector<StampedPose> out;
  for (const auto& [t, world_from_cam] : impl_->tracker.WorldFromCamTrajectory()) out.push_back({t, world_from_cam});
  return out;
}

std::vector<StampedPose> SlamSystem::KeyframeTrajectory() const {
  std::lock_guard<std::mutex> lock(impl_->map.mutex());
  std::vector<StampedPose> out;
  for (KeyFrame* kf : impl_->map.KeyFrames()) out.push_back({kf->timestamp, kf->WorldFromCam()});
  return out;
}

MapData SlamSystem::ExportMap(const std::string& sequence_dir) const {
  std::lock_guard<std::mutex> lock(impl_->map.mutex());
  MapData data = impl_->map.ToData();
  data.camera = impl_->config.camera;
  data.depth_map_factor = impl_->config.depth_map_factor;
  data.bf = impl_->config.bf;
  data.sequence_dir = sequence_dir;
  return data;
}

std::vector<ObjectRecord> SlamSystem::ExportObjects() const { return {}; }

RunStats SlamSystem::Stats() const {
  RunStats s = impl_->stats;
  {
    std::lock_guard<std::mutex> lock(impl_->map.mutex());
    s.keyframes = impl_->map.NumKeyFrames();
    s.map_points = impl_->map.NumPoints();
  }
  s.relocalised = impl_->tracker.num_relocalisations();
  s.timing = impl_->timer.Summaries();
  return s;
}

}  // namespace voom
