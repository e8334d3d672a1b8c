#include "frame_prefetcher.h"

#include <chrono>
#include <string>

#include <opencv2/imgproc.hpp>

#include "voom/core/error.h"
#include "voom/core/timing.h"

namespace voom {

FramePrefetcher::FramePrefetcher(const TumSequence& sequence, const SystemConfig& config,
                                 const DetectionFile* detections, size_t total, bool prefetch, size_t capacity)
    : sequence_(sequence), config_(config), detections_(detections), total_(total),
      capacity_(capacity < 1 ? 1 : capacity) {
  if (!prefetch) return;
  extractor_.emplace(config_.camera, config_);
  thread_ = std::thread([this] { Loop(); });
}

FramePrefetcher::~FramePrefetcher() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    stop_ = true;
  }
  changed_.notify_all();
  if (thread_.joinable()) thread_.join();
}

RgbdInput FramePrefetcher::Read(size_t i) const {
  RgbdInput input;
  input.timestamp = sequence_.entry(i).rgb_time;
  input.depth_timestamp = sequence_.entry(i).depth_time;
  input.color = sequence_.LoadColor(i);
  if (config_.rgb == 0) cv::cvtColor(input.color, input.color, cv::COLOR_RGB2BGR);
  input.depth = sequence_.LoadDepth(i, config_.depth_map_factor);
  // Each image against the camera file, so the message names the one of the wrong size.
  const auto check_size = [&](const cv::Mat& image, const std::string& path) {
    if (image.cols != config_.camera.width || image.rows != config_.camera.height)
      throw InputError(path + ": image size " + std::to_string(image.cols) + "x" + std::to_string(image.rows) +
                       " differs from the camera file's " + std::to_string(config_.camera.width) + "x" +
                       std::to_string(config_.camera.height));
  };
  check_size(input.color, sequence_.RgbPath(i));
  check_size(input.depth, sequence_.DepthPath(i));
  input.rgb_path = sequence_.entry(i).rgb_path;
  input.depth_path = sequence_.entry(i).depth_path;
  if (detections_) input.detections = detections_->Find(input.rgb_path);
  return input;
}

void FramePrefetcher::Loop() {
  for (size_t i = 0; i < total_; ++i) {
    RgbdInput input;
    std::exception_ptr error;
    try {
      input = Read(i);
      const auto start = std::chrono::steady_clock::now();
      input.features = extractor_->Extract(ToGray(input.color, false), input.depth);
      input.extraction_ms = MillisecondsSince(start);
    } catch (...) {
      error = std::current_exception();
    }
    std::unique_lock<std::mutex> lock(mutex_);
    changed_.wait(lock, [this] { return stop_ || ready_.size() < capacity_; });
    if (stop_) return;
    if (error) {
      error_ = error;
      changed_.notify_all();
      return;  // frames after a bad one are not read
    }
    ready_.push_back(std::move(input));
    changed_.notify_all();
  }
}

RgbdInput FramePrefetcher::Next() {
  if (!thread_.joinable()) return Read(next_++);
  std::unique_lock<std::mutex> lock(mutex_);
  changed_.wait(lock, [this] { return !ready_.empty() || error_; });
  if (ready_.empty()) std::rethrow_exception(error_);
  RgbdInput input = std::move(ready_.front());
  ready_.pop_front();
  changed_.notify_all();
  return input;
}

}  // namespace voom
