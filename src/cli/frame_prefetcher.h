#pragma once
// Reads the frames of a TUM sequence in order: colour, depth and detections, checked
// against the camera file. With prefetching on, a background thread reads the next
// frames and extracts their ORB features while the caller tracks and maps the current
// one; extraction uses the same settings as the tracker, so results do not change.
#include <condition_variable>
#include <cstddef>
#include <deque>
#include <exception>
#include <mutex>
#include <optional>
#include <thread>

#include "voom/core/config.h"
#include "voom/features/frame_features.h"
#include "voom/io/detections.h"
#include "voom/io/tum_sequence.h"
#include "voom/mapping/slam_system.h"

namespace voom::cli {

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
  // not be read. Call at most `total` times.
  RgbdInput Next();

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

}  // namespace voom::cli
