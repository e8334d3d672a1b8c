#include "voom/io/detections.h"

#include <cmath>
#include <filesystem>
#include <fstream>
#include <iomanip>

#include <nlohmann/json.hpp>

#include "voom/core/atomic_file.h"
#include "voom/core/error.h"

namespace voom {

using nlohmann::json;

namespace {

std::string Basename(const std::string& path) { return std::filesystem::path(path).filename().string(); }

double Number(const json& j, const std::string& where) {
  if (!j.is_number()) throw InputError(where + " must be a number");
  const double v = j.get<double>();
  if (!std::isfinite(v)) throw InputError(where + " is not finite");
  return v;
}

Detection ParseDetection(const json& d, const std::string& where) {
  if (!d.is_object()) throw InputError(where + " must be an object");
  for (const char* key : {"category_id", "detection_score", "bbox", "ellipse"}) {
    if (!d.contains(key)) throw InputError(where + " has no '" + key + "'");
  }
  Detection det;
  const double category = Number(d["category_id"], where + " category_id");
  if (category != std::floor(category) || category < 0 || category > 79)
    throw InputError(where + " category_id " + std::to_string(category) + " is not a COCO index 0..79");
  det.category_id = int(category);
  det.score = Number(d["detection_score"], where + " detection_score");
  if (det.score < 0 || det.score > 1) throw InputError(where + " detection_score must be in [0, 1]");
  const json& box = d["bbox"];
  if (!box.is_array() || box.size() != 4) throw InputError(where + " bbox must be [x1, y1, x2, y2]");
  det.x1 = Number(box[0], where + " bbox[0]");
  det.y1 = Number(box[1], where + " bbox[1]");
  det.x2 = Number(box[2], where + " bbox[2]");
  det.y2 = Number(box[3], where + " bbox[3]");
  if (det.x2 < det.x1 || det.y2 < det.y1) throw InputError(where + " bbox corners are out of order (need x1 <= x2, y1 <= y2)");
  const json& e = d["ellipse"];
  if (!e.is_array() || e.size() != 5) throw InputError(where + " ellipse must be [cx, cy, w, h, theta]");
  det.ellipse_cx = Number(e[0], where + " ellipse[0]");
  det.ellipse_cy = Number(e[1], where + " ellipse[1]");
  det.ellipse_w = Number(e[2], where + " ellipse[2]");
  det.ellipse_h = Number(e[3], where + " ellipse[3]");
  det.ellipse_theta = Number(e[4], where + " ellipse[4]");
  if (det.ellipse_w < 0 || det.ellipse_h < 0) throw InputError(where + " ellipse axes must not be negative");
  return det;
}

}  // namespace

DetectionFile DetectionFile::Read(const std::string& path) {
  if (std::filesystem::is_directory(path)) throw InputError(path + ": is a directory, not a detection file");
  std::ifstream in(path);
  if (!in) throw InputError(path + ": cannot open detection file");
  json root;
  try {
    root = json::parse(in);
  } catch (const json::exception& e) {
    // parse_error for syntax (NaN, truncation), out_of_range for numbers such as 1e400.
    throw InputError(path + ": not valid JSON (" + std::string(e.what()) + ")");
  }
  if (!root.is_array()) throw InputError(path + ": expected a JSON list of {file_name, detections} entries");
  DetectionFile file;
  for (size_t i = 0; i < root.size(); ++i) {
    const std::string where = path + ": entry " + std::to_string(i);
    const json& entry = root[i];
    if (!entry.is_object() || !entry.contains("file_name") || !entry["file_name"].is_string())
      throw InputError(where + " needs a string 'file_name'");
    if (!entry.contains("detections") || !entry["detections"].is_array())
      throw InputError(where + " needs a list 'detections'");
    FrameDetections frame;
    frame.file_name = entry["file_name"].get<std::string>();
    const json& dets = entry["detections"];
    for (size_t k = 0; k < dets.size(); ++k) {
      frame.detections.push_back(ParseDetection(dets[k], where + " detection " + std::to_string(k)));
    }
    if (file.index_.count(Basename(frame.file_name)))
      throw InputError(where + ": file_name '" + frame.file_name + "' appears twice");
    file.Add(std::move(frame));
  }
  return file;
}

void DetectionFile::Write(const std::string& path) const {
  json root = json::array();
  for (const auto& frame : frames_) {
    json dets = json::array();
    for (const auto& d : frame.detections) {
      dets.push_back({{"category_id", d.category_id},
                      {"detection_score", d.score},
                      {"bbox", {d.x1, d.y1, d.x2, d.y2}},
                      {"ellipse", {d.ellipse_cx, d.ellipse_cy, d.ellipse_w, d.ellipse_h, d.ellipse_theta}}});
    }
    root.push_back({{"file_name", frame.file_name}, {"detections", dets}});
  }
  WriteFileAtomically(path, [&](std::ostream& out) { out << root.dump() << "\n"; });
}

size_t DetectionFile::NumDetections() const {
  size_t n = 0;
  for (const auto& f : frames_) n += f.detections.size();
  return n;
}

const FrameDetections* DetectionFile::Find(const std::string& image_path) const {
  auto it = index_.find(Basename(image_path));
  return it == index_.end() ? nullptr : &frames_[it->second];
}

void DetectionFile::Add(FrameDetections frame) {
  index_[Basename(frame.file_name)] = frames_.size();
  frames_.push_back(std::move(frame));
}

}  // namespace voom
