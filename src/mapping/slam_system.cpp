#include "voom/mapping/slam_system.h"

#include <algorithm>
#include <chrono>

#include "voom/map/map.h"
#include "voom/mapping/local_mapper.h"
#include "voom/mapping/object_landmarks.h"
#include "voom/tracking/tracker.h"

namespace voom {

namespace {
MapperSchedule ScheduleOf(MappingMode mode) {
  switch (mode) {
    case MappingMode::kSequential: return MapperSchedule::kInline;
    case MappingMode::kLockstep: return MapperSchedule::kLockstep;
    case MappingMode::kFree: default: return MapperSchedule::kFree;
  }
}
}  // namespace

struct SlamSystem::Impl {
  Impl(const SystemConfig& config, MappingMode mode, bool with_objects)
      : config(config), mode(mode), tracker(config, map, timer),
        mapper(config, map, timer, ScheduleOf(mode)) {
    tracker.SetKeyFrameSink(&mapper);
    if (with_objects) {
      objects = std::make_unique<ObjectLandmarks>(config, map);
      tracker.SetObjectGuide(objects.get());
      mapper.extra_ba_keyframes = [this](KeyFrame* kf) { return objects->ObjectCovisibleKeyFrames(kf); };
      mapper.on_keyframe_culled = [this](KeyFrame* kf) { objects->OnKeyFrameCulled(kf); };
      mapper.after_bundle_adjustment = [this](KeyFrame* kf) {
        const auto start = std::chrono::steady_clock::now();
        objects->ProcessKeyFrame(kf);
        timer.Add("objects", MillisecondsSince(start));
      };
    }
  }
  SystemConfig config;
  MappingMode mode;
  StageTimer timer;
  Map map;
  Tracker tracker;
  LocalMapper mapper;
  std::unique_ptr<ObjectLandmarks> objects;  // null with --detections none
  RunStats stats;
  bool finished = false;
};

SlamSystem::SlamSystem(const SystemConfig& config, MappingMode mode, bool objects_enabled)
    : impl_(std::make_unique<Impl>(config, mode, objects_enabled)) {}

SlamSystem::~SlamSystem() {
  // A mapping-thread error was already given to the caller by Track() or Finish(); a
  // destructor must not throw (it may run while that very error unwinds the stack).
  try {
    Finish();
  } catch (...) {
  }
}

TrackState SlamSystem::Track(RgbdInput input) {
  if (impl_->mode != MappingMode::kFree) {
    const auto start = std::chrono::steady_clock::now();
    impl_->mapper.BeforeFrame();
    impl_->timer.Add("mapping_wait", MillisecondsSince(start));
  }
  if (impl_->objects) impl_->objects->SetFrameDetections(input.detections);
  const TrackingState state = impl_->tracker.Track(input.timestamp, input.color, input.depth, input.rgb_path,
                                                   input.depth_path, std::move(input.features), input.extraction_ms,
                                                   input.depth_timestamp);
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
  impl_->finished = true;  // also when the mapper rethrows its thread's error below
  impl_->mapper.Finish();
  if (impl_->objects) impl_->objects->FinalRefine();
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
  if (impl_->objects) {
    data.objects = impl_->objects->ToData();
  }
  return data;
}

std::vector<ObjectRecord> SlamSystem::ExportObjects() const {
  return impl_->objects ? impl_->objects->ToRecords() : std::vector<ObjectRecord>{};
}

RunStats SlamSystem::Stats() const {
  RunStats s = impl_->stats;
  {
    std::lock_guard<std::mutex> lock(impl_->map.mutex());
    s.keyframes = impl_->map.NumKeyFrames();
    s.map_points = impl_->map.NumPoints();
  }
  s.relocalised = impl_->tracker.num_relocalisations();
  const GuidedMatchStats& guided = impl_->tracker.guided_stats();
  auto median = [](std::vector<double> v) {
    if (v.empty()) return 0.0;
    std::nth_element(v.begin(), v.begin() + long(v.size() / 2), v.end());
    return v[v.size() / 2];
  };
  for (double n : guided.per_frame) s.guided_matches += size_t(n);
  s.guided_frames = guided.frames;
  s.guided_inliers = guided.inliers;
  s.guided_median_per_frame = median(guided.per_frame);
  s.guided_median_age_keyframes = median(guided.age_keyframes);
  for (double n : guided.local_map_keyframes) s.local_map_object_keyframes += size_t(n);
  s.local_map_object_keyframes_median = median(guided.local_map_keyframes);
  s.objects = impl_->objects ? impl_->objects->NumObjects() : 0;
  s.timing = impl_->timer.Summaries();
  return s;
}

}  // namespace voom
