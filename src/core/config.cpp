#include "voom/core/config.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <limits>
#include <set>
#include <sstream>

#include <opencv2/core.hpp>

#include "voom/core/atomic_file.h"
#include "voom/core/error.h"

namespace voom {

namespace {

std::string Describe(const cv::FileNode& node) {
  if (node.isString()) return "'" + std::string(node) + "'";
  if (node.isInt()) return std::to_string(int(node));
  if (node.isReal()) return std::to_string(double(node));
  return "a non-scalar value";
}

struct Loader {
  const cv::FileStorage& fs;
  const std::string& path;

  void Fail(const std::string& key, const std::string& why) const {
    throw ConfigError(path + ": key '" + key + "' " + why);
  }
  cv::FileNode Node(const std::string& key, bool required) const {
    cv::FileNode node = fs[key];
    if (node.empty() && required) Fail(key, "is missing");
    return node;
  }
  void operator()(const std::string& key, double& value, bool required) const {
    cv::FileNode node = Node(key, required);
    if (node.empty()) return;
    if (!node.isReal() && !node.isInt()) Fail(key, "must be a number, got " + Describe(node));
    value = double(node);
  }
  void operator()(const std::string& key, int& value, bool required) const {
    cv::FileNode node = Node(key, required);
    if (node.empty()) return;
    if (node.isInt()) {
      value = int(node);
    } else if (node.isReal() && double(node) == std::floor(double(node))) {
      // Whole reals only within int's range: converting inf or 1e10 to int is undefined.
      const double real = double(node);
      if (!(std::abs(real) <= double(std::numeric_limits<int>::max())))
        Fail(key, "must be an integer in [" + std::to_string(std::numeric_limits<int>::min()) + ", " +
                      std::to_string(std::numeric_limits<int>::max()) + "], got " + Describe(node));
      value = int(real);
    } else {
      Fail(key, "must be an integer, got " + Describe(node));
    }
  }
  void operator()(const std::string& key, std::string& value, bool required) const {
    cv::FileNode node = Node(key, required);
    if (node.empty()) return;
    if (!node.isString()) Fail(key, "must be a string, got " + Describe(node));
    value = std::string(node);
  }
};

struct Setter {
  const std::string& key;
  const std::string& text;
  bool found = false;

  [[noreturn]] void Fail(const std::string& why) const {
    throw ConfigError("--set " + key + "=" + text + ": " + why);
  }
  void operator()(const std::string& k, double& value, bool) {
    if (k != key) return;
    found = true;
    // Parse into a local first: a rejected value must leave the option unchanged.
    double parsed = 0;
    try {
      size_t used = 0;
      parsed = std::stod(text, &used);
      if (used != text.size()) Fail("not a number");
    } catch (const std::logic_error&) {
      Fail("not a number");
    }
    value = parsed;
  }
  void operator()(const std::string& k, int& value, bool) {
    if (k != key) return;
    found = true;
    int parsed = 0;
    try {
      size_t used = 0;
      parsed = std::stoi(text, &used);
      if (used != text.size()) Fail("not an integer");
    } catch (const std::logic_error&) {
      Fail("not an integer");
    }
    value = parsed;
  }
  void operator()(const std::string& k, std::string& value, bool) {
    if (k != key) return;
    found = true;
    value = text;
  }
};

struct Writer {
  std::ostream& out;
  void operator()(const std::string& key, double value, bool) {
    // Shortest of %.15g / %.17g that reads back to the same double, so Save -> Load is
    // exact while the usual calibration values stay readable (517.306408, not 517.30640800000001).
    char buffer[64];
    std::snprintf(buffer, sizeof(buffer), "%.15g", value);
    if (std::strtod(buffer, nullptr) != value) std::snprintf(buffer, sizeof(buffer), "%.17g", value);
    std::string s = buffer;
    // Keep reals recognisable as reals for the YAML reader.
    if (s.find_first_of(".eE") == std::string::npos && s.find("inf") == std::string::npos &&
        s.find("nan") == std::string::npos) {
      s += ".0";
    }
    out << key << ": " << s << "\n";
  }
  void operator()(const std::string& key, int value, bool) { out << key << ": " << value << "\n"; }
  void operator()(const std::string& key, const std::string& value, bool) {
    out << key << ": \"" << value << "\"\n";
  }
};

}  // namespace

SystemConfig SystemConfig::Load(const std::string& path) {
  if (std::filesystem::is_directory(path)) throw ConfigError(path + ": is a directory, not a camera/config file");
  std::ifstream probe(path, std::ios::binary);
  if (!probe) throw ConfigError(path + ": cannot open the camera/config file");
  std::stringstream buffer;
  buffer << probe.rdbuf();
  std::string text = buffer.str();
  // OpenCV insists on the "%YAML:1.0" directive that ORB-SLAM2 files start with; a
  // hand-written file without it is still plain YAML, so supply it.
  if (text.compare(0, 5, "%YAML") != 0) text = "%YAML:1.0\n" + text;
  cv::FileStorage fs;
  try {
    if (!fs.open(text, cv::FileStorage::READ | cv::FileStorage::MEMORY | cv::FileStorage::FORMAT_YAML)) {
      throw ConfigError(path + ": not a readable YAML file");
    }
  } catch (const cv::Exception& e) {
    throw ConfigError(path + ": malformed YAML (" + e.err + ")");
  }
  SystemConfig config;
  config.source = path;
  try {
    // A repeated key would silently keep its first value (OpenCV's lookup), so an edit
    // appended at the end of a file would be ignored: refuse it.
    const cv::FileNode root = fs.root();
    if (!root.isMap() && !root.empty()) throw ConfigError(path + ": expected a map of 'Key: value' lines");
    std::set<std::string> seen;
    for (const cv::FileNode& node : root) {
      if (!seen.insert(node.name()).second) throw ConfigError(path + ": key '" + node.name() + "' appears twice");
    }
    config.Visit(Loader{fs, path});
  } catch (const cv::Exception& e) {
    throw ConfigError(path + ": malformed YAML (" + e.err + ")");
  }
  config.Check();
  return config;
}

void SystemConfig::Set(const std::string& key, const std::string& value) {
  Setter setter{key, value};
  Visit(setter);
  if (!setter.found) throw ConfigError("--set " + key + "=" + value + ": unknown key '" + key + "'");
}

int SystemConfig::MaxFramesBetweenKeyframes() const {
  return tracking.max_frames_between_keyframes > 0 ? tracking.max_frames_between_keyframes
                                                   : std::max(1, int(std::lround(fps)));
}

void SystemConfig::Check() const {
  camera.Check(source);
  auto bad = [&](const std::string& key, const std::string& why) {
    throw ConfigError(source + ": key '" + key + "' " + why);
  };
  auto positive = [&](const std::string& key, double v) {
    if (!(std::isfinite(v) && v > 0)) bad(key, "must be a positive number");
  };
  positive("Camera.fps", fps);
  if (rgb != 0 && rgb != 1) bad("Camera.RGB", "must be 0 or 1");
  positive("Camera.bf", bf);
  positive("ThDepth", th_depth);
  positive("DepthMapFactor", depth_map_factor);
  if (orb.num_features < 50) bad("ORBextractor.nFeatures", "must be at least 50");
  if (!(orb.scale_factor > 1.0 && orb.scale_factor < 4.0)) bad("ORBextractor.scaleFactor", "must be in (1, 4)");
  if (orb.num_levels < 1 || orb.num_levels > 16) bad("ORBextractor.nLevels", "must be in [1, 16]");
  if (orb.num_features > 100000) bad("ORBextractor.nFeatures", "must be at most 100000");
  // The coarsest pyramid level must keep a few pixels (below one pixel the resize itself fails).
  constexpr double kMinTopLevelSide = 16;
  const double top_scale = std::pow(orb.scale_factor, orb.num_levels - 1);
  if (std::min(camera.width, camera.height) / top_scale < kMinTopLevelSide)
    bad("ORBextractor.nLevels", "with ORBextractor.scaleFactor " + std::to_string(orb.scale_factor) + " makes the top level " +
                                    std::to_string(int(camera.width / top_scale)) + " x " +
                                    std::to_string(int(camera.height / top_scale)) +
                                    " px; it must be at least 16 px on each side (fewer levels or a smaller scale factor)");
  if (orb.initial_fast_threshold < 1 || orb.initial_fast_threshold > 255) bad("ORBextractor.iniThFAST", "must be in [1, 255]");
  if (orb.min_fast_threshold < 1 || orb.min_fast_threshold > orb.initial_fast_threshold)
    bad("ORBextractor.minThFAST", "must be in [1, iniThFAST]");
  if (tracking.match_threshold_low <= 0 || tracking.match_threshold_low > 256) bad("Tracking.matchThLow", "must be in (0, 256]");
  if (tracking.match_threshold_high < tracking.match_threshold_low || tracking.match_threshold_high > 256)
    bad("Tracking.matchThHigh", "must be in [matchThLow, 256]");
  if (!(tracking.ratio_frame > 0 && tracking.ratio_frame <= 1)) bad("Tracking.ratioFrame", "must be in (0, 1]");
  if (!(tracking.ratio_local_map > 0 && tracking.ratio_local_map <= 1)) bad("Tracking.ratioLocalMap", "must be in (0, 1]");
  positive("Tracking.chi2Mono", tracking.chi2_mono);
  positive("Tracking.disparitySigma", tracking.disparity_sigma);
  positive("Tracking.chi2Stereo", tracking.chi2_stereo);
  if (tracking.depth_edge_radius < 0 || tracking.depth_edge_radius > 16) bad("Tracking.depthEdgeRadius", "must be in [0, 16]");
  if (!(tracking.depth_edge_tolerance >= 0 && tracking.depth_edge_tolerance <= 10))
    bad("Tracking.depthEdgeTolerance", "must be in [0, 10] (0 = off)");
  if (tracking.far_depth != 0 && tracking.far_depth != 1) bad("Tracking.farDepth", "must be 0 or 1");
  if (!(tracking.rolling_shutter_readout >= 0 && tracking.rolling_shutter_readout <= 1.0)) {
    bad("Tracking.rollingShutterReadout", "must be a time in seconds in [0, 1] (0 = global shutter)");
  }
  if (!(tracking.shutter_rate_sigma >= 0 && tracking.shutter_rate_sigma <= 100)) {
    bad("Tracking.shutterRateSigma", "must be a rate in rad/s in [0, 100] (0 = the pose interval's rate)");
  }
  if (tracking.shutter_translation != 0 && tracking.shutter_translation != 1) {
    bad("Tracking.shutterTranslation", "must be 0 or 1");
  }
  if (tracking.descriptor_fallback != 0 && tracking.descriptor_fallback != 1) {
    bad("Tracking.descriptorFallback", "must be 0 or 1");
  }
  if (tracking.depth_time_compensation != 0 && tracking.depth_time_compensation != 1) {
    bad("Tracking.depthTimeCompensation", "must be 0 or 1");
  }
  if (tracking.confirm_snap_by_map != 0 && tracking.confirm_snap_by_map != 1)
    bad("Tracking.confirmSnapByMap", "must be 0 or 1");
  if (tracking.map_drift_by_majority != 0 && tracking.map_drift_by_majority != 1)
    bad("Tracking.mapDriftByMajority", "must be 0 or 1");
  if (tracking.min_tracked_points < 3) bad("Tracking.minTracked", "must be at least 3");
  if (tracking.max_frames_between_keyframes < 0) bad("Tracking.maxFrames", "must be >= 0");
  if (mapping.ba_iterations_first < 0) bad("Mapping.baIterationsFirst", "must be >= 0");
  if (mapping.ba_iterations_second < 0) bad("Mapping.baIterationsSecond", "must be >= 0");
  if (mapping.covisible_keyframes < 1) bad("Mapping.covisibleKeyframes", "must be >= 1");
  if (mapping.bundle_adjustment_lag < 1 || mapping.bundle_adjustment_lag > 30)
    bad("Mapping.bundleAdjustmentLag", "must be a number of frames in [1, 30]");
  if (!(mapping.keyframe_redundancy > 0 && mapping.keyframe_redundancy <= 1)) bad("Mapping.keyframeRedundancy", "must be in (0, 1]");
  if (mapping.fuse_corrected_window != 0 && mapping.fuse_corrected_window != 1)
    bad("Mapping.fuseCorrectedWindow", "must be 0 or 1");
  if (mapping.confirm_correction_by_old_map != 0 && mapping.confirm_correction_by_old_map != 1)
    bad("Mapping.confirmCorrectionByOldMap", "must be 0 or 1");
  const std::vector<std::string> modes = {"off", "odometry", "mapping", "full"};
  if (std::find(modes.begin(), modes.end(), objects.mode) == modes.end())
    bad("Objects.mode", "must be off, odometry, mapping or full, got '" + objects.mode + "'");
  const std::vector<std::string> das = {"da1", "da2", "da3", "da4"};
  if (std::find(das.begin(), das.end(), objects.association) == das.end())
    bad("Objects.association", "must be da1, da2, da3 or da4, got '" + objects.association + "'");
  if (objects.observation != "m1" && objects.observation != "m2")
    bad("Objects.observation", "must be m1 or m2, got '" + objects.observation + "'");
  if (!(objects.min_score >= 0 && objects.min_score <= 1)) bad("Objects.minScore", "must be in [0, 1]");
  if (!(objects.min_box_area >= 0)) bad("Objects.minBoxArea", "must be >= 0");
  if (!(objects.border_margin >= 0)) bad("Objects.borderMargin", "must be >= 0");
  if (!(objects.max_box_area_fraction > 0 && objects.max_box_area_fraction <= 1)) bad("Objects.maxBoxAreaFraction", "must be in (0, 1]");
  if (!(objects.duplicate_iou_same > 0 && objects.duplicate_iou_same <= 1)) bad("Objects.duplicateIouSame", "must be in (0, 1]");
  if (!(objects.duplicate_iou_other > 0 && objects.duplicate_iou_other <= 1)) bad("Objects.duplicateIouOther", "must be in (0, 1]");
  if (!(objects.iou_threshold > 0 && objects.iou_threshold <= 1)) bad("Objects.iouThreshold", "must be in (0, 1]");
  positive("Objects.nwdConstant", objects.nwd_constant);
  if (!(objects.nwd_threshold > 0 && objects.nwd_threshold < 1)) bad("Objects.nwdThreshold", "must be in (0, 1)");
  if (objects.min_points_new_object < 0) bad("Objects.minPointsNew", "must be >= 0");
  if (objects.cull_min_keyframes < 0) bad("Objects.cullMinKeyframes", "must be >= 0");
  if (objects.cull_after_keyframes < 0) bad("Objects.cullAfterKeyframes", "must be >= 0");
}

void SystemConfig::Save(const std::string& path) const {
  WriteFileAtomically(path, [&](std::ostream& out) {
    out << "%YAML:1.0\n# voom camera + system configuration (ORB-SLAM2 camera-file keys + voom keys)\n";
    SystemConfig copy = *this;
    copy.Visit(Writer{out});
  });
}

}  // namespace voom
