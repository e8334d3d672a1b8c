#pragma once
// Internal to the system module. Reads the frames of a TUM sequence in order: colour,
// depth and detections, checked against the camera file. With prefetching on, a background
// thread reads the next frames and extracts their ORB features while the caller tracks and
// maps the current one; extraction uses the same settings as the tracker, so results do
// not change.
#include <condition_variable>
#include <cstddef>
#include <deque>
#include <exception>
#include <limits>
#include <mutex>
#include <optional>
#include <string>
#include <thread>

#include <opencv2/core/mat.hpp>

#include "voom/core/config.h"
#include "voom/features/frame_features.h"
#include "voom/io/detections.h"
#include "voom/io/tum_sequence.h"

namespace voom {

// One frame as the tracker takes it: colour BGR as the tracker wants it, depth in metres.
struct RgbdInput {
  double timestamp = 0;
  // The depth image's own time (TUM depth.txt); NaN = taken with the colour image.
  double depth_timestamp = std::numeric_limits<double>::quiet_NaN();
  cv::Mat color;                 // 8-bit BGR
  cv::Mat depth;                 // CV_32F metres, 0 = no reading, registered to colour
  const FrameDetections* detections = nullptr;  // nullptr = none for this frame
  std::string rgb_path;          // relative to the sequence folder (stored in keyframes)
  std::string depth_path;
  // Features extracted ahead (FramePrefetcher) and the time that took; empty: the tracker
  // extracts them.
  std::optional<FrameFeatures> features;
  double extraction_ms = 0;
};

class FramePrefetcher {
 public:
  // `detections` may be null. `capacity` frames are read ahead when `prefetch` is on: enough
  // to keep decoding and extraction busy while tracking waits for a local BA (40-100 ms, i.e.
  // several frames; about 2 MB per frame).
  FramePrefetcher(const TumSequence& sequence, const SystemConfig& config, const DetectionFile* detections,
                  size_t total, bool prefetch, size_t capacity = 8);
  ~FramePrefetcher();
  FramePrefetcher(const FramePrefetcher&) = delete;
  FramePrefetcher& operator=(const FramePrefetcher&) = delete;

  // The next frame, in order. Rethrows the error (e.g. InputError) of a frame that could
  // not be read; prefetching() tells whether it happened on the prefetch thread.
  // Call at most `total` times.
  RgbdInput Next();
  bool prefetching() const { return thread_.joinable(); }

 private:
  RgbdInput Read(size_t index) const;
  void Loop();

  const TumSequence& sequence_;
  const SystemConfig& config_;
  const DetectionFile* detections_;
  const size_t total_;
  const size_t capacity_;
  size_t next_ = 0;  // next index handed out (synchronous mode)
  std::optional<FrameFeatureExtractor> extractor_;  // prefetch thread only

  std::mutex mutex_;
  std::condition_variable changed_;
  std::deque<RgbdInput> ready_;
  std::exception_ptr error_;
  bool stop_ = false;
  std::thread thread_;
};

}  // namespace voom
