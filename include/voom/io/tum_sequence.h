#pragma once
// TUM RGB-D sequence folder: rgb/, depth/, rgb.txt, depth.txt, optional
// associations.txt (t_rgb rgb/f.png t_depth depth/f.png) and groundtruth.txt.
#include <string>
#include <vector>

#include <opencv2/core/mat.hpp>

namespace voom {

struct RgbdEntry {
  double rgb_time = 0;
  std::string rgb_path;  // relative to the sequence folder, as listed
  double depth_time = 0;
  std::string depth_path;
};

// A timestamped file list entry of rgb.txt / depth.txt.
struct StampedFile {
  double time = 0;
  std::string path;
};

// Associates two timestamp lists like the TUM `associate.py`: all pairs closer than
// max_dt are sorted by time difference and taken greedily, each entry used once; the
// result is sorted by the first list's time. More than kMaxPairsPerTimestamp candidate
// pairs per timestamp (duplicated timestamps, or a max_dt far above the frame spacing)
// is an InputError starting with `what`: the candidates would grow as n * m.
constexpr size_t kMaxPairsPerTimestamp = 16;
std::vector<std::pair<size_t, size_t>> AssociateTimestamps(const std::vector<double>& first,
                                                           const std::vector<double>& second,
                                                           double max_dt,
                                                           const std::string& what = "timestamp lists");

class TumSequence {
 public:
  // Reads associations.txt when present, else associates rgb.txt and depth.txt
  // within max_dt seconds. Throws InputError naming the file and line.
  static TumSequence Open(const std::string& dir, double max_dt = 0.02);

  const std::string& dir() const { return dir_; }
  size_t size() const { return entries_.size(); }
  const RgbdEntry& entry(size_t i) const { return entries_.at(i); }
  const std::vector<RgbdEntry>& entries() const { return entries_; }
  std::string RgbPath(size_t i) const;    // absolute/joined path
  std::string DepthPath(size_t i) const;
  std::string GroundTruthPath() const;     // may not exist

  // Colour image as 8-bit BGR (3 channels). Throws InputError when unreadable.
  cv::Mat LoadColor(size_t i) const;
  // Depth in metres as CV_32F (0 = no reading) from a 16-bit PNG / depth_map_factor.
  cv::Mat LoadDepth(size_t i, double depth_map_factor) const;

 private:
  std::string dir_;
  std::vector<RgbdEntry> entries_;
};

// Reads an image as 8-bit BGR; throws InputError naming the file on failure.
cv::Mat ReadColorImage(const std::string& path);
// Reads a 16-bit single-channel depth PNG to metres (CV_32F); throws InputError.
cv::Mat ReadDepthImage(const std::string& path, double depth_map_factor);

// Reads a TUM file list ("t path" lines, # comments). Throws InputError.
std::vector<StampedFile> ReadFileList(const std::string& path);

}  // namespace voom
