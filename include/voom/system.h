#pragma once
// voom::System — the public entry point of the voom library: RGB-D object SLAM (VOOM:
// ORB map points and ellipsoid objects used coarse to fine, no loop closure) behind one
// object. `voom run` is a client of this class and nothing more, so a program that feeds
// the same frames gets the same trajectory, map and objects, byte for byte.
//
//   voom::System slam("camera.yaml");                       // or a voom::SystemConfig
//   for (...) slam.Track(color, depth, timestamp, detections);  // or slam.RunSequence(...)
//   slam.Shutdown();                 // drains local mapping, refines the objects once more
//   for (const voom::StampedPose& p : slam.Trajectory()) use(p.world_from_cam);
//   slam.SaveMap("map.voom");        // what `voom export` / `voom render` read
//
// Threads. Call every member function from one thread (the "caller"). Tracking runs in the
// caller's thread; local mapping runs inline or in a thread the System owns (MappingMode);
// RunSequence() reads and extracts the next frames on a prefetch thread it owns (not in
// kSequential). Shutdown() (or the destructor) stops and joins every thread.
//
// Errors. Every failure reaches the caller as an exception, whichever thread it happened in
// (the mapping and prefetch threads keep their first error and the caller's next call
// rethrows it). The types, all derived from voom::Error (voom/core/error.h):
//   ConfigError    the constructor: a camera/config file or key that cannot be used, bad options;
//   InputError     a frame that cannot be used (empty or wrong-size image, wrong pixel type,
//                  a non-finite detection), a sequence file that cannot be read (in order:
//                  frames before it were tracked), a map file LoadMap() cannot read;
//   OutputError    SaveMap() cannot write the file;
//   UsageError     Track() or RunSequence() after Shutdown();
//   InternalError  anything else that went wrong inside voom (a bug): what() names the thread
//                  and carries the original message.
// std::bad_alloc passes through as it is. After an error from tracking or mapping the System
// keeps it: the next Track() / RunSequence() / Shutdown() rethrow it (the readers below still
// return what was mapped). An InputError about a frame's own images or detections is found
// before the frame touches the map: the System stays usable and the frame is skipped.
#include <array>
#include <cstddef>
#include <cstdint>
#include <functional>
#include <limits>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core/mat.hpp>

#include "voom/core/config.h"
#include "voom/core/error.h"
#include "voom/core/rigid3.h"
#include "voom/core/timing.h"
#include "voom/io/detections.h"
#include "voom/io/object_file.h"
#include "voom/io/trajectory.h"
#include "voom/io/tum_sequence.h"
#include "voom/map/map_data.h"
#include "voom/tracking/track_state.h"

namespace voom {

// How local mapping runs beside tracking.
enum class MappingMode {
  kSequential,  // inline, in the caller's thread, right after each new keyframe (one thread)
  // In its own thread; tracking the next frame waits until the last keyframe is in the map,
  // and a keyframe's local BA result is applied at a fixed frame (Mapping.bundleAdjustmentLag
  // frames later, or at the next keyframe), the solve overlapping tracking meanwhile.
  // Results equal kSequential exactly (deterministic); RunSequence() overlaps image
  // decoding and feature extraction with mapping. The default.
  kLockstep,
  // In its own thread and never waited for, as with a live camera (ORB-SLAM2): tracking
  // inserts keyframes only when mapping can take them and interrupts bundle adjustment.
  // Lowest latency, but which keyframes are made depends on timing: not deterministic.
  kFree,
};

// The result of tracking one frame is the tracker's TrackState (kNotInitialised, kOk,
// kRelocalised, kLost; ToString gives its label), from voom/tracking/track_state.h.

struct SystemOptions {
  MappingMode mapping = MappingMode::kLockstep;
  // Object landmarks from the detections given with the frames. false: no objects at all
  // (`voom run --detections none`); detections passed to Track() are then ignored.
  bool objects = true;
  // When not empty, replace the config's Objects.mode (off | odometry | mapping | full),
  // Objects.association (da1 | da2 | da3 | da4) and Objects.observation (m1 | m2).
  std::string objects_mode, association, observation;
  // Folder the frames' rgb_path / depth_path are relative to, stored in the map (voom export
  // reads keyframe images from there). RunSequence() sets it to the sequence's absolute path.
  std::string sequence_dir;
};

// One RGB-D frame, in memory. Track() copies the images: the caller may reuse the buffers.
struct RgbdFrame {
  double timestamp = 0;  // seconds, the colour image's time
  // 8-bit colour in OpenCV's BGR order, as cv::imread returns an image file (1 or 4
  // channels are converted as the sequence reader does; Camera.RGB = 0 swaps the channels,
  // as for files). Its size must be the camera's.
  cv::Mat color;
  // Registered to the colour image, the camera's size: CV_32F metres (0 = no reading) or
  // CV_16U sensor units, divided by DepthMapFactor here (as the sequence reader does).
  cv::Mat depth;
  // This frame's object detections (instance ellipses and boxes, see voom/io/detections.h).
  std::vector<Detection> detections;
  // The depth image's own time (Tracking.depthTimeCompensation); NaN = the colour image's.
  double depth_timestamp = std::numeric_limits<double>::quiet_NaN();
  // Optional image paths relative to SystemOptions::sequence_dir, stored with keyframes.
  std::string rgb_path, depth_path;
};

// How System::RunSequence() reads a sequence.
struct SequenceOptions {
  size_t max_frames = 0;  // 0 = every frame
  // Detections looked up by each frame's image file name (a VOOM detection file); nullptr = none.
  const DetectionFile* detections = nullptr;
  // Called after each frame with (frames done, frames in all), in the caller's thread.
  std::function<void(size_t, size_t)> progress;
};

struct KeyframeInfo {
  int64_t id = -1;
  double timestamp = 0;
  Rigid3 world_from_cam;      // after bundle adjustment
  size_t num_points = 0;      // map points it observes
  std::string rgb_path, depth_path;
};

struct MapPointInfo {
  int64_t id = -1;
  Eigen::Vector3d position = Eigen::Vector3d::Zero();  // world, metres
  std::array<uint8_t, 3> color = {128, 128, 128};      // RGB
  size_t num_keyframes = 0;                            // keyframes observing it
  int64_t object_id = -1;                              // object it is attached to, -1 = none
};

struct RunStats {
  size_t frames = 0, tracked = 0, lost = 0, relocalised = 0;
  // Frames whose motion-model search was weak and that were tracked by descriptor matching instead.
  size_t descriptor_recoveries = 0;
  size_t keyframes = 0, map_points = 0, objects = 0;
  // Object-guided matches (coarse-to-fine odometry): made, frames with any, median per
  // tracked frame, survivors of the first pose optimisation and their median age in keyframes.
  size_t guided_matches = 0, guided_frames = 0, guided_inliers = 0;
  double guided_median_per_frame = 0, guided_median_age_keyframes = 0;
  // Keyframes that joined the tracker's local map through objects: total and median per frame.
  size_t local_map_object_keyframes = 0;
  double local_map_object_keyframes_median = 0;
  // Local BA windows collected, and the keyframes that joined them through the object graph
  // (objects in mapping: total, median and most per window).
  size_t local_ba_windows = 0, local_ba_object_keyframes = 0, local_ba_object_keyframes_max = 0;
  double local_ba_object_keyframes_median = 0;
  // Frames whose objects' old points showed drift (a keyframe asked for); with objects in
  // odometry only, those the tracker snapped onto the old map.
  size_t guided_drift_frames = 0, guided_snaps = 0, guided_snaps_refused = 0;
  // Object-guided fusion in local mapping: keyframes that took old points of their objects (or a
  // drift correction), the old points linked, and the drift corrections (count, median and
  // largest shift of the keyframe's camera centre, mm).
  size_t object_fusion_keyframes = 0, object_fusion_points = 0, drift_corrections = 0;
  double drift_correction_median_mm = 0, drift_correction_max_mm = 0;
  size_t corrected_window_fused = 0;  // points the corrected windows fused with the old map
  size_t drift_corrections_refused = 0;  // proposed by the objects' points, not confirmed by the old map
  std::map<std::string, StageTimer::Summary> timing;  // per stage, ms (wall-clock: varies run to run)
};

class System {
 public:
  // The config a System with these options runs with: `config` with the options applied,
  // checked (ConfigError names the source and the key).
  static SystemConfig Configured(SystemConfig config, const SystemOptions& options);

  // `config` is checked (with the options applied): ConfigError names the key.
  explicit System(SystemConfig config, const SystemOptions& options = {});
  // Loads the camera/config file (OpenCV YAML, as config/tum1.yaml). ConfigError names it.
  explicit System(const std::string& config_path, const SystemOptions& options = {});
  // Shuts down; errors are not thrown from here (call Shutdown() to see them).
  ~System();
  // Movable (a moved-from System may only be destroyed or assigned to), not copyable.
  System(const System&) = delete;
  System& operator=(const System&) = delete;
  System(System&&) noexcept;
  System& operator=(System&&) noexcept;

  // Tracks one frame (and maps it, when it becomes a keyframe, as MappingMode says).
  TrackState Track(const cv::Mat& color, const cv::Mat& depth, double timestamp,
                   const std::vector<Detection>& detections = {});
  TrackState Track(RgbdFrame frame);

  // Tracks the frames of a TUM-layout sequence in order (images checked against the
  // camera). Frames are read and their features extracted one ahead on a prefetch thread,
  // unless the mapping mode is kSequential; the results are the same either way. Returns
  // the number of frames tracked. Can be called again (more frames, another sequence).
  size_t RunSequence(const TumSequence& sequence, const SequenceOptions& options = {});
  size_t RunSequence(const std::string& sequence_dir, const SequenceOptions& options = {});

  // Finishes local mapping (every queued keyframe), refines every object against the final
  // keyframe poses and joins the threads. Throws the System's error if it has one (see
  // Errors above; also one Track() already threw). Idempotent: later calls do nothing.
  void Shutdown();
  bool IsShutdown() const;

  // The config in use (the options applied).
  const SystemConfig& config() const;
  bool objects_enabled() const;

  // Readers: a snapshot of the state after the last Track() (local mapping of its keyframe
  // included: in the threaded modes they wait for it). Objects get their final refinement in
  // Shutdown().
  TrackState State() const;                          // of the last Track(); kNotInitialised before any
  std::optional<Rigid3> CurrentWorldFromCam() const; // last frame's pose as tracked; none when lost
  // Every tracked frame (lost ones omitted), poses re-expressed through their reference
  // keyframes' current (optimised) poses: what `voom run` writes as trajectory.txt.
  std::vector<StampedPose> Trajectory() const;
  std::vector<StampedPose> KeyframeTrajectory() const;  // keyframes.txt
  std::vector<KeyframeInfo> Keyframes() const;          // live keyframes, by id
  std::vector<MapPointInfo> MapPoints() const;          // live map points, by id
  // Objects confirmed by at least two keyframes (objects.json); empty without objects.
  std::vector<ObjectRecord> Objects() const;
  RunStats Stats() const;

  // The whole map as plain data (keyframes with their features, points, both covisibility
  // graphs, objects, the camera): what map.voom holds.
  MapData ExportMap() const;
  // Writes map.voom atomically (OutputError when it cannot).
  void SaveMap(const std::string& path) const;
  // Reads a map.voom back (InputError naming the file when it cannot). The map is for
  // reading (exports, evaluation, rendering): tracking does not continue on a loaded map.
  static MapData LoadMap(const std::string& path);

 private:
  friend struct SystemTestAccess;  // tests: fault injection into the threads
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace voom
