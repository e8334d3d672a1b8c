#include "voom/io/tum_sequence.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "voom/core/error.h"
#include "voom/io/png_decoder.h"
#include "voom/io/text_lines.h"

namespace voom {

namespace fs = std::filesystem;

std::vector<std::pair<size_t, size_t>> AssociateTimestamps(const std::vector<double>& first,
                                                           const std::vector<double>& second,
                                                           double max_dt, const std::string& what) {
  // TUM associate.py: potential_matches = sorted((|a - b|, a, b) for all pairs with
  // |a - b| < max_dt), taken greedily, each timestamp once; the result sorted by (a, b).
  // Ties sort by the timestamps' values (Python tuple order), not by list position, so
  // unsorted lists associate exactly as the script does.
  struct Candidate {
    double diff;
    size_t a, b;
  };
  std::vector<Candidate> candidates;
  if (!(max_dt > 0)) return {};
  // A window search over the sorted second list keeps this O(n log n); the window is
  // padded so rounding in t - max_dt never drops a pair that the |a - b| test keeps.
  std::vector<size_t> order(second.size());
  for (size_t i = 0; i < order.size(); ++i) order[i] = i;
  std::stable_sort(order.begin(), order.end(), [&](size_t x, size_t y) { return second[x] < second[y]; });
  std::vector<double> sorted;
  sorted.reserve(order.size());
  for (size_t i : order) sorted.push_back(second[i]);
  const size_t max_candidates = kMaxPairsPerTimestamp * (first.size() + second.size());
  for (size_t a = 0; a < first.size(); ++a) {
    const double pad = 2.0 * max_dt;
    auto lo = std::lower_bound(sorted.begin(), sorted.end(), first[a] - pad);
    for (auto it = lo; it != sorted.end() && *it <= first[a] + pad; ++it) {
      const double diff = std::abs(first[a] - *it);
      if (!(diff < max_dt)) continue;
      if (candidates.size() == max_candidates)
        throw InputError(what + ": more than " + std::to_string(kMaxPairsPerTimestamp) + " pairs per timestamp (on average) lie within " +
                         std::to_string(max_dt) + " s of each other (duplicated timestamps, or a max_dt far above the frame spacing)");
      candidates.push_back({diff, a, order[size_t(it - sorted.begin())]});
    }
  }
  std::sort(candidates.begin(), candidates.end(), [&](const Candidate& x, const Candidate& y) {
    if (x.diff != y.diff) return x.diff < y.diff;
    if (first[x.a] != first[y.a]) return first[x.a] < first[y.a];
    if (second[x.b] != second[y.b]) return second[x.b] < second[y.b];
    return x.a != y.a ? x.a < y.a : x.b < y.b;  // equal timestamps: keep list order
  });
  std::vector<bool> used_a(first.size(), false), used_b(second.size(), false);
  std::vector<std::pair<size_t, size_t>> matches;
  for (const auto& c : candidates) {
    if (used_a[c.a] || used_b[c.b]) continue;
    used_a[c.a] = used_b[c.b] = true;
    matches.emplace_back(c.a, c.b);
  }
  std::sort(matches.begin(), matches.end(), [&](const std::pair<size_t, size_t>& x, const std::pair<size_t, size_t>& y) {
    if (first[x.first] != first[y.first]) return first[x.first] < first[y.first];
    if (second[x.second] != second[y.second]) return second[x.second] < second[y.second];
    return x < y;
  });
  return matches;
}

std::vector<StampedFile> ReadFileList(const std::string& path) {
  std::vector<StampedFile> out;
  ForEachDataLine(path, [&](const std::vector<std::string>& fields, size_t line) {
    if (fields.size() < 2) throw InputError(path + ":" + std::to_string(line) + ": expected 'timestamp filename'");
    out.push_back({ParseDouble(fields[0], path, line), fields[1]});
  });
  return out;
}

TumSequence TumSequence::Open(const std::string& dir, double max_dt) {
  if (!fs::is_directory(dir)) {
    throw InputError(dir + (fs::exists(dir) ? ": is a file, not a sequence folder" : ": sequence folder does not exist"));
  }
  TumSequence seq;
  seq.dir_ = dir;
  const std::string assoc = (fs::path(dir) / "associations.txt").string();
  if (fs::exists(assoc)) {
    ForEachDataLine(assoc, [&](const std::vector<std::string>& f, size_t line) {
      if (f.size() < 4)
        throw InputError(assoc + ":" + std::to_string(line) + ": expected 't_rgb rgb_file t_depth depth_file'");
      RgbdEntry e;
      e.rgb_time = ParseDouble(f[0], assoc, line);
      e.rgb_path = f[1];
      e.depth_time = ParseDouble(f[2], assoc, line);
      e.depth_path = f[3];
      seq.entries_.push_back(e);
    });
  } else {
    const std::string rgb_list = (fs::path(dir) / "rgb.txt").string();
    const std::string depth_list = (fs::path(dir) / "depth.txt").string();
    if (!fs::exists(rgb_list)) throw InputError(dir + ": neither associations.txt nor rgb.txt found");
    if (!fs::exists(depth_list)) throw InputError(dir + ": neither associations.txt nor depth.txt found");
    const auto rgb = ReadFileList(rgb_list);
    const auto depth = ReadFileList(depth_list);
    std::vector<double> ta, tb;
    for (const auto& r : rgb) ta.push_back(r.time);
    for (const auto& d : depth) tb.push_back(d.time);
    for (const auto& [a, b] : AssociateTimestamps(ta, tb, max_dt, rgb_list + " and " + depth_list)) {
      seq.entries_.push_back({rgb[a].time, rgb[a].path, depth[b].time, depth[b].path});
    }
    if (seq.entries_.empty() && !rgb.empty() && !depth.empty())
      throw InputError(dir + ": rgb.txt and depth.txt have no timestamps within " + std::to_string(max_dt) +
                       " s of each other (unsynchronised sequence)");
  }
  if (seq.entries_.empty()) throw InputError(dir + ": the sequence has no RGB-D frames");
  for (size_t i = 1; i < seq.entries_.size(); ++i) {
    if (!(seq.entries_[i].rgb_time > seq.entries_[i - 1].rgb_time))
      throw InputError(dir + ": frame timestamps are not increasing at frame " + std::to_string(i));
  }
  return seq;
}

std::string TumSequence::RgbPath(size_t i) const { return (fs::path(dir_) / entry(i).rgb_path).string(); }
std::string TumSequence::DepthPath(size_t i) const { return (fs::path(dir_) / entry(i).depth_path).string(); }
std::string TumSequence::GroundTruthPath() const { return (fs::path(dir_) / "groundtruth.txt").string(); }

cv::Mat TumSequence::LoadColor(size_t i) const { return ReadColorImage(RgbPath(i)); }
cv::Mat TumSequence::LoadDepth(size_t i, double factor) const { return ReadDepthImage(DepthPath(i), factor); }

namespace {
// imread as it is, with every failure an InputError naming the file: a missing file, a
// directory, and a header that OpenCV refuses (e.g. more pixels than its decoding limit)
// or a corrupt body (cv::Exception inside the decoder).
// The plain PNGs of RGB-D sequences take the libdeflate path (png_decoder.h: the same pixels);
// every other file, and any PNG that path declines, goes to OpenCV.
cv::Mat DecodeImage(const std::string& path, const std::string& what) {
  if (!fs::exists(path)) throw InputError(path + ": " + what + " not found");
  if (fs::is_directory(path)) throw InputError(path + ": is a directory, not a " + what);
  cv::Mat image;
  {
    std::ifstream in(path, std::ios::binary);
    std::vector<std::uint8_t> bytes;
    if (in && in.seekg(0, std::ios::end)) {
      const std::streamoff size = in.tellg();
      // Larger than any plain RGB-D frame: left to OpenCV rather than read twice.
      if (size > 0 && size <= (std::streamoff(1) << 28) && in.seekg(0, std::ios::beg)) {
        bytes.resize(static_cast<size_t>(size));
        if (!in.read(reinterpret_cast<char*>(bytes.data()), size)) bytes.clear();
      }
    }
    image = DecodePngFast(bytes.data(), bytes.size());
    if (!image.empty()) return image;
  }
  try {
    image = cv::imread(path, cv::IMREAD_UNCHANGED);
  } catch (const cv::Exception& e) {
    throw InputError(path + ": " + what + " cannot be decoded (too large or corrupt: " + e.err + ")");
  }
  if (image.empty()) throw InputError(path + ": not a readable image");
  return image;
}
}  // namespace

cv::Mat ReadColorImage(const std::string& path) {
  cv::Mat image = DecodeImage(path, "colour image");
  if (image.depth() != CV_8U) throw InputError(path + ": colour image must be 8-bit");
  if (image.channels() == 1) {
    cv::cvtColor(image, image, cv::COLOR_GRAY2BGR);
  } else if (image.channels() == 4) {
    cv::cvtColor(image, image, cv::COLOR_BGRA2BGR);
  } else if (image.channels() != 3) {
    throw InputError(path + ": unsupported number of channels");
  }
  return image;
}

cv::Mat ReadDepthImage(const std::string& path, double depth_map_factor) {
  cv::Mat raw = DecodeImage(path, "depth image");
  if (raw.type() != CV_16UC1) throw InputError(path + ": depth image must be 16-bit single channel");
  cv::Mat depth;
  raw.convertTo(depth, CV_32F, 1.0 / depth_map_factor);
  return depth;
}

}  // namespace voom
