#pragma once
// The whole VOOM pipeline behind one object: tracking in the caller's thread, local
// mapping in its own thread or inline (see MappingMode), objects when detections are
// given. `voom run` feeds it frames and writes what it returns.
#include <map>
#include <limits>
#include <optional>
#include <memory>
#include <string>
#include <vector>

#include <opencv2/core/mat.hpp>

#include "voom/core/config.h"
#include "voom/core/timing.h"
#include "voom/features/frame_features.h"
#include "voom/io/detections.h"
#include "voom/io/object_file.h"
#include "voom/io/trajectory.h"
#include "voom/map/map_data.h"

namespace voom {

struct RgbdInput {
  double timestamp = 0;
  // The depth image's own time (TUM depth.txt); NaN = taken with the colour image.
  double depth_timestamp = std::numeric_limits<double>::quiet_NaN();
  cv::Mat color;                 // 8-bit BGR as read by OpenCV
  cv::Mat depth;                 // CV_32F metres, 0 = no reading, registered to colour
  const FrameDetections* detections = nullptr;  // nullptr = none for this frame
  std::string rgb_path;          // relative to the sequence folder (stored in keyframes)
  std::string depth_path;
  // Features extracted ahead (FramePrefetcher) and the time that took; empty: the tracker
  // extracts them.
  std::optional<FrameFeatures> features;
  double extraction_ms = 0;
};

// How local mapping runs beside tracking.
enum class MappingMode {
  kSequential,  // inline, in the caller's thread, right after each new keyframe
  // In its own thread; tracking the next frame waits until the last keyframe is mapped.
  // Results equal kSequential exactly (deterministic); the caller overlaps image decoding
  // and feature extraction with mapping.
  kLockstep,
  // In its own thread and never waited for, as with a live camera (ORB-SLAM2): tracking
  // inserts keyframes only when mapping can take them and interrupts bundle adjustment.
  // Lowest latency, but which keyframes are made depends on timing: not deterministic.
  kFree,
};

enum class TrackState { kNotInitialised, kOk, kRelocalised, kLost };

struct RunStats {
  size_t frames = 0, tracked = 0, lost = 0, relocalised = 0;
  size_t keyframes = 0, map_points = 0, objects = 0;
  // Object-guided matches (coarse-to-fine odometry): made, frames with any, median per
  // tracked frame, survivors of the first pose optimisation and their median age in keyframes.
  size_t guided_matches = 0, guided_frames = 0, guided_inliers = 0;
  double guided_median_per_frame = 0, guided_median_age_keyframes = 0;
  // Keyframes that joined the tracker's local map through objects: total and median per frame.
  size_t local_map_object_keyframes = 0;
  double local_map_object_keyframes_median = 0;
  std::map<std::string, StageTimer::Summary> timing;  // ms
};

class SlamSystem {
 public:
  SlamSystem(const SystemConfig& config, MappingMode mode, bool objects_enabled);
  ~SlamSystem();
  SlamSystem(const SlamSystem&) = delete;
  SlamSystem& operator=(const SlamSystem&) = delete;

  TrackState Track(RgbdInput input);
  // Drains the local-mapping queue and stops its thread.
  void Finish();

  // Tracked frames only (lost frames are omitted), poses re-expressed through their
  // reference keyframes' optimised poses.
  std::vector<StampedPose> FrameTrajectory() const;
  std::vector<StampedPose> KeyframeTrajectory() const;
  MapData ExportMap(const std::string& sequence_dir) const;
  std::vector<ObjectRecord> ExportObjects() const;
  RunStats Stats() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace voom
