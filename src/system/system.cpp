#include "voom/system.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <exception>
#include <filesystem>
#include <map>
#include <new>
#include <set>
#include <string>
#include <utility>
#include <vector>

#include <opencv2/imgproc.hpp>

#include "frame_prefetcher.h"
#include "system_test_access.h"
#include "voom/map/map.h"
#include "voom/mapping/local_mapper.h"
#include "voom/mapping/object_landmarks.h"
#include "voom/tracking/tracker.h"

namespace voom {

namespace {

// The exception boundary of the System: voom's own errors (and bad_alloc) pass as they
// are, anything else becomes an InternalError naming the thread it came from.
[[noreturn]] void RethrowTranslated(std::exception_ptr error, const char* thread) {
  try {
    std::rethrow_exception(error);
  } catch (const Error&) {
    throw;
  } catch (const std::bad_alloc&) {
    throw;
  } catch (const std::exception& e) {
    throw InternalError(std::string(thread) + ": " + e.what());
  } catch (...) {
    throw InternalError(std::string(thread) + ": unknown exception");
  }
}

std::string FrameName(double timestamp) {
  char buffer[64];
  std::snprintf(buffer, sizeof buffer, "frame at t=%.6f", timestamp);
  return buffer;
}

void CheckDetection(const Detection& d, const std::string& where) {
  for (double v : {d.score, d.x1, d.y1, d.x2, d.y2, d.ellipse_cx, d.ellipse_cy, d.ellipse_w, d.ellipse_h,
                   d.ellipse_theta}) {
    if (!std::isfinite(v)) throw InputError(where + " has a non-finite number");
  }
  if (d.category_id < 0 || d.category_id > 79)
    throw InputError(where + " category_id " + std::to_string(d.category_id) + " is not a COCO index 0..79");
  if (d.score < 0 || d.score > 1) throw InputError(where + " detection_score must be in [0, 1]");
  if (d.x2 < d.x1 || d.y2 < d.y1) throw InputError(where + " bbox corners are out of order (need x1 <= x2, y1 <= y2)");
  if (d.ellipse_w < 0 || d.ellipse_h < 0) throw InputError(where + " ellipse axes must not be negative");
}

}  // namespace

namespace {
MapperSchedule ScheduleOf(MappingMode mode) {
  switch (mode) {
    case MappingMode::kSequential: return MapperSchedule::kInline;
    case MappingMode::kLockstep: return MapperSchedule::kLockstep;
    case MappingMode::kFree: default: return MapperSchedule::kFree;
  }
}
}  // namespace

struct System::Impl {
  Impl(SystemConfig checked, const SystemOptions& options)
      : config(std::move(checked)), mode(options.mapping), sequence_dir(options.sequence_dir),
        tracker(config, map, timer), mapper(config, map, timer, ScheduleOf(mode)) {
    tracker.SetKeyframeSink(&mapper);
    if (options.objects) {
      objects = std::make_unique<ObjectLandmarks>(config, map);
      tracker.SetObjectGuide(objects.get());
      mapper.extra_ba_keyframes = [this](Keyframe* kf) { return objects->ObjectCovisibleKeyframes(kf); };
      mapper.object_point_sets = [this](Keyframe* kf) { return objects->ObjectPointSets(kf); };
      mapper.on_keyframe_culled = [this](Keyframe* kf) { objects->OnKeyframeCulled(kf); };
      mapper.after_bundle_adjustment = [this](Keyframe* kf) {
        const auto start = std::chrono::steady_clock::now();
        objects->ProcessKeyframe(kf);
        timer.Add("objects", MillisecondsSince(start));
      };
    }
  }

  // Refuses work after Shutdown() and after an earlier tracking or mapping error.
  void CheckUsable(const char* call) const {
    if (failure) std::rethrow_exception(failure);
    if (shut_down) throw UsageError(std::string("voom::System::") + call + ": called after Shutdown()");
  }

  // Keeps the error (translated) so later calls report it too, and throws it.
  [[noreturn]] void Fail(std::exception_ptr error) {
    const char* thread = mapper.Failed()                     ? "local mapping thread"
                         : mode == MappingMode::kSequential ? "tracking and mapping"
                                                            : "tracking";
    try {
      RethrowTranslated(error, thread);
    } catch (...) {
      failure = std::current_exception();
      throw;
    }
  }

  // In the threaded modes the readers see the map once the last keyframe is mapped (as the
  // next Track() would). A mapping error is left for the next Track() / Shutdown() to throw.
  void Quiesce() {
    if (mode == MappingMode::kSequential) return;
    try {
      mapper.WaitUntilMapSettled();
    } catch (...) {
    }
  }

  TrackState Track(RgbdInput input) {
    try {
      if (mode != MappingMode::kFree) {
        const auto start = std::chrono::steady_clock::now();
        mapper.BeforeFrame();
        timer.Add("mapping_wait", MillisecondsSince(start));
      }
      if (objects) objects->SetFrameDetections(input.detections);
      last_state = tracker.Track(input.timestamp, input.color, input.depth, input.rgb_path, input.depth_path,
                                 std::move(input.features), input.extraction_ms, input.depth_timestamp);
      ++stats.frames;
      switch (last_state) {
        case TrackState::kRelocalised:
          ++stats.relocalised;
          ++stats.tracked;
          break;
        case TrackState::kOk:
          ++stats.tracked;
          break;
        case TrackState::kNotInitialised:
        case TrackState::kLost:
          ++stats.lost;
          break;
      }
      return last_state;
    } catch (...) {
      Fail(std::current_exception());
    }
  }

  // An in-memory frame made into what the tracker takes, checked first (InputError).
  RgbdInput Convert(RgbdFrame& frame, FrameDetections* detections) const {
    const std::string name = FrameName(frame.timestamp);
    if (!std::isfinite(frame.timestamp)) throw InputError(name + ": timestamp is not finite");
    const auto check_size = [&](const cv::Mat& image, const char* what) {
      if (image.empty()) throw InputError(name + ": " + what + " image is empty");
      if (image.cols != config.camera.width || image.rows != config.camera.height)
        throw InputError(name + ": " + what + " image size " + std::to_string(image.cols) + "x" +
                         std::to_string(image.rows) + " differs from the camera's " +
                         std::to_string(config.camera.width) + "x" + std::to_string(config.camera.height));
    };
    check_size(frame.color, "colour");
    check_size(frame.depth, "depth");
    RgbdInput input;
    input.timestamp = frame.timestamp;
    input.depth_timestamp = frame.depth_timestamp;
    if (frame.color.depth() != CV_8U) throw InputError(name + ": colour image must be 8-bit");
    // As ReadColorImage and the sequence reader do, so a frame read with cv::imread tracks
    // exactly like the same file read by RunSequence().
    if (frame.color.channels() == 1) {
      cv::cvtColor(frame.color, input.color, cv::COLOR_GRAY2BGR);
    } else if (frame.color.channels() == 4) {
      cv::cvtColor(frame.color, input.color, cv::COLOR_BGRA2BGR);
    } else if (frame.color.channels() == 3) {
      // A copy: keyframes keep their images for the mapping thread, and a camera driver may
      // reuse the caller's buffer for the next frame.
      input.color = frame.color.clone();
    } else {
      throw InputError(name + ": colour image must have 1, 3 or 4 channels");
    }
    if (config.rgb == 0) cv::cvtColor(input.color, input.color, cv::COLOR_RGB2BGR);
    if (frame.depth.type() == CV_16UC1) {
      frame.depth.convertTo(input.depth, CV_32F, 1.0 / config.depth_map_factor);
    } else if (frame.depth.type() == CV_32FC1) {
      input.depth = frame.depth.clone();
    } else {
      throw InputError(name + ": depth image must be CV_32FC1 (metres) or CV_16UC1 (sensor units)");
    }
    for (size_t k = 0; k < frame.detections.size(); ++k)
      CheckDetection(frame.detections[k], name + ": detection " + std::to_string(k));
    input.rgb_path = std::move(frame.rgb_path);
    input.depth_path = std::move(frame.depth_path);
    if (!frame.detections.empty()) {
      detections->file_name = input.rgb_path;
      detections->detections = std::move(frame.detections);
      input.detections = detections;
    }
    return input;
  }

  void Shutdown() {
    if (shut_down) return;
    shut_down = true;
    try {
      mapper.Finish();  // rethrows the mapping thread's error, even one Track() already threw
      if (objects && !failure) objects->FinalRefine();
    } catch (...) {
      if (!failure) Fail(std::current_exception());
    }
    if (failure) std::rethrow_exception(failure);
  }

  SystemConfig config;
  MappingMode mode;
  std::string sequence_dir;
  StageTimer timer;
  Map map;
  Tracker tracker;
  LocalMapper mapper;
  std::unique_ptr<ObjectLandmarks> objects;  // null without object landmarks
  RunStats stats;
  TrackState last_state = TrackState::kNotInitialised;
  bool shut_down = false;
  std::exception_ptr failure;  // first tracking / mapping error, translated
};

SystemConfig System::Configured(SystemConfig config, const SystemOptions& options) {
  if (!options.objects_mode.empty()) config.objects.mode = options.objects_mode;
  if (!options.association.empty()) config.objects.association = options.association;
  if (!options.observation.empty()) config.objects.observation = options.observation;
  config.Check();
  return config;
}

System::System(SystemConfig config, const SystemOptions& options)
    : impl_(std::make_unique<Impl>(Configured(std::move(config), options), options)) {}

System::System(const std::string& config_path, const SystemOptions& options)
    : System(SystemConfig::Load(config_path), options) {}

System::~System() {
  if (!impl_) return;  // moved from
  // A destructor must not throw (it may run while that very error unwinds the stack);
  // Shutdown() reports errors.
  try {
    impl_->Shutdown();
  } catch (...) {
  }
}

System::System(System&&) noexcept = default;
System& System::operator=(System&&) noexcept = default;

TrackState System::Track(const cv::Mat& color, const cv::Mat& depth, double timestamp,
                         const std::vector<Detection>& detections) {
  RgbdFrame frame;
  frame.timestamp = timestamp;
  frame.color = color;
  frame.depth = depth;
  frame.detections = detections;
  return Track(std::move(frame));
}

TrackState System::Track(RgbdFrame frame) {
  impl_->CheckUsable("Track");
  FrameDetections detections;
  RgbdInput input = impl_->Convert(frame, &detections);
  return impl_->Track(std::move(input));
}

size_t System::RunSequence(const std::string& sequence_dir, const SequenceOptions& options) {
  const TumSequence sequence = TumSequence::Open(sequence_dir);
  return RunSequence(sequence, options);
}

size_t System::RunSequence(const TumSequence& sequence, const SequenceOptions& options) {
  impl_->CheckUsable("RunSequence");
  impl_->sequence_dir = std::filesystem::absolute(sequence.dir()).lexically_normal().string();
  const size_t total =
      options.max_frames > 0 ? std::min(options.max_frames, sequence.size()) : sequence.size();
  // The prefetch thread reads ahead only when local mapping has its own thread to overlap with.
  FramePrefetcher frames(sequence, impl_->config, options.detections, total,
                         impl_->mode != MappingMode::kSequential);
  for (size_t i = 0; i < total; ++i) {
    RgbdInput input;
    try {
      input = frames.Next();
    } catch (...) {
      RethrowTranslated(std::current_exception(), frames.prefetching() ? "prefetch thread" : "sequence reader");
    }
    impl_->Track(std::move(input));
    if (options.progress) options.progress(i + 1, total);
  }
  return total;
}

void System::Shutdown() { impl_->Shutdown(); }
bool System::IsShutdown() const { return impl_->shut_down; }
const SystemConfig& System::config() const { return impl_->config; }
bool System::objects_enabled() const { return impl_->objects != nullptr; }
TrackState System::State() const { return impl_->last_state; }

std::optional<Rigid3> System::CurrentWorldFromCam() const {
  if (impl_->last_state != TrackState::kOk && impl_->last_state != TrackState::kRelocalised) return std::nullopt;
  const Frame& frame = impl_->tracker.LastFrame();
  if (!frame.has_pose) return std::nullopt;
  return frame.cam_from_world.Inverse();
}

std::vector<StampedPose> System::Trajectory() const {
  impl_->Quiesce();
  std::lock_guard<std::mutex> lock(impl_->map.mutex());
  std::vector<StampedPose> out;
  for (const FrameData& f : impl_->tracker.TrackedFrames()) out.push_back({f.timestamp, f.world_from_cam});
  return out;
}

std::vector<StampedPose> System::KeyframeTrajectory() const {
  impl_->Quiesce();
  std::lock_guard<std::mutex> lock(impl_->map.mutex());
  std::vector<StampedPose> out;
  for (Keyframe* kf : impl_->map.Keyframes()) out.push_back({kf->timestamp, kf->WorldFromCam()});
  return out;
}

std::vector<KeyframeInfo> System::Keyframes() const {
  impl_->Quiesce();
  std::lock_guard<std::mutex> lock(impl_->map.mutex());
  std::vector<KeyframeInfo> out;
  for (Keyframe* kf : impl_->map.Keyframes()) {
    KeyframeInfo info;
    info.id = kf->id;
    info.timestamp = kf->timestamp;
    info.world_from_cam = kf->WorldFromCam();
    info.num_points = kf->MapPoints().size();
    info.rgb_path = kf->rgb_path;
    info.depth_path = kf->depth_path;
    out.push_back(std::move(info));
  }
  return out;
}

std::vector<MapPointInfo> System::MapPoints() const {
  impl_->Quiesce();
  std::lock_guard<std::mutex> lock(impl_->map.mutex());
  std::vector<MapPointInfo> out;
  for (MapPoint* p : impl_->map.Points()) {
    MapPointInfo info;
    info.id = p->id;
    info.position = p->position;
    info.color = p->color;
    info.num_keyframes = p->observations.size();
    info.object_id = p->object_id();
    out.push_back(info);
  }
  return out;
}

std::vector<ObjectRecord> System::Objects() const {
  impl_->Quiesce();
  return impl_->objects ? impl_->objects->ToRecords() : std::vector<ObjectRecord>{};
}

MapData System::ExportMap() const {
  impl_->Quiesce();
  MapData data;
  {
    std::lock_guard<std::mutex> lock(impl_->map.mutex());
    data = impl_->map.ToData();
    data.frames = impl_->tracker.TrackedFrames();
  }
  data.camera = impl_->config.camera;
  data.depth_map_factor = impl_->config.depth_map_factor;
  data.bf = impl_->config.bf;
  data.sequence_dir = impl_->sequence_dir;
  if (impl_->objects) data.objects = impl_->objects->ToData();  // takes the map's lock itself
  return data;
}

void System::SaveMap(const std::string& path) const { SaveMapFile(path, ExportMap()); }

MapData System::LoadMap(const std::string& path) { return LoadMapFile(path); }

RunStats System::Stats() const {
  impl_->Quiesce();
  RunStats s = impl_->stats;
  {
    std::lock_guard<std::mutex> lock(impl_->map.mutex());
    s.keyframes = impl_->map.NumKeyframes();
    s.map_points = impl_->map.NumPoints();
  }
  s.relocalised = impl_->tracker.num_relocalisations();
  s.descriptor_recoveries = impl_->tracker.num_descriptor_recoveries();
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
  s.guided_drift_frames = guided.drift_frames;
  s.guided_snaps = guided.snaps;
  s.guided_snaps_refused = guided.snaps_refused;
  const std::vector<double>& ba_objects = impl_->mapper.ba_object_keyframes();
  s.local_ba_windows = ba_objects.size();
  for (double n : ba_objects) {
    s.local_ba_object_keyframes += size_t(n);
    s.local_ba_object_keyframes_max = std::max(s.local_ba_object_keyframes_max, size_t(n));
  }
  s.local_ba_object_keyframes_median = median(ba_objects);
  const LocalMapper::ObjectFusionStats& fusion = impl_->mapper.object_fusion_stats();
  s.object_fusion_keyframes = fusion.keyframes;
  s.object_fusion_points = fusion.points;
  s.drift_corrections = fusion.corrections_mm.size();
  s.drift_correction_median_mm = median(fusion.corrections_mm);
  for (double mm : fusion.corrections_mm) s.drift_correction_max_mm = std::max(s.drift_correction_max_mm, mm);
  s.corrected_window_fused = fusion.window_fused;
  s.drift_corrections_refused = fusion.corrections_refused;
  s.objects = impl_->objects ? impl_->objects->NumObjects() : 0;
  s.timing = impl_->timer.Summaries();
  return s;
}

void SystemTestAccess::FailMappingAfterKeyframes(System& system, int keyframes, std::function<void()> fault) {
  LocalMapper& mapper = system.impl_->mapper;
  auto previous = mapper.after_bundle_adjustment;
  auto count = std::make_shared<int>(0);
  mapper.after_bundle_adjustment = [previous, count, keyframes, fault](Keyframe* kf) {
    if (previous) previous(kf);
    if (++*count >= keyframes) fault();
  };
}

void SystemTestAccess::BeforeEachObjectUpdate(System& system, std::function<void()> check) {
  LocalMapper& mapper = system.impl_->mapper;
  auto previous = mapper.after_bundle_adjustment;
  mapper.after_bundle_adjustment = [previous, check](Keyframe* kf) {
    check();
    if (previous) previous(kf);
  };
}

std::vector<std::string> SystemTestAccess::LandmarkLinkProblems(System& system) {
  std::vector<std::string> problems;
  if (!system.impl_->objects) return problems;
  const std::vector<Object> objects = system.impl_->objects->object_map().Objects();
  Map& map = system.impl_->map;
  std::lock_guard<std::mutex> lock(map.mutex());
  std::map<int64_t, std::set<int64_t>> linked;  // object -> live points naming it
  for (MapPoint* p : map.Points()) {
    if (p->object_id() >= 0) linked[p->object_id()].insert(p->id);
  }
  std::set<int64_t> object_ids;
  for (const Object& o : objects) object_ids.insert(o.id);
  for (const auto& [object, points] : linked) {
    if (!object_ids.count(object))
      problems.push_back(std::to_string(points.size()) + " points attached to object " + std::to_string(object) +
                         ", which the object map does not have");
  }
  for (const auto& [object, points] : linked) object_ids.insert(object);
  for (int64_t object : object_ids) {
    std::set<int64_t> indexed;
    for (MapPoint* p : map.PointsOfObject(object)) {
      if (p->bad) problems.push_back("culled point " + std::to_string(p->id) + " indexed for object " + std::to_string(object));
      indexed.insert(p->id);
    }
    if (indexed != linked[object])
      problems.push_back("object " + std::to_string(object) + ": the index lists " + std::to_string(indexed.size()) +
                         " points, " + std::to_string(linked[object].size()) + " are linked to it");
  }
  for (const Object& o : objects) {
    std::set<int64_t> observers, in_graph;
    for (const ObjectObservation& obs : o.observations) {
      observers.insert(obs.keyframe_id);
      if (map.FindKeyframe(obs.keyframe_id) == nullptr)
        problems.push_back("object " + std::to_string(o.id) + " observed from culled keyframe " +
                           std::to_string(obs.keyframe_id));
    }
    for (Keyframe* kf : map.KeyframesObserving(o.id)) in_graph.insert(kf->id);
    if (observers != in_graph)
      problems.push_back("object " + std::to_string(o.id) + ": observed from " + std::to_string(observers.size()) +
                         " keyframes, " + std::to_string(in_graph.size()) + " in the map's object graph");
  }
  return problems;
}

}  // namespace voom
