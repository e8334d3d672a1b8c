#pragma once
// VOOM detection JSON: a list of {"file_name": "<image basename>", "detections": [
//   {"category_id": 0..79, "detection_score": 0..1, "bbox": [x1, y1, x2, y2],
//    "ellipse": [cx, cy, w, h, theta]}]}   (w, h full axis lengths, theta in radians, as
// OpenCV fitEllipse returns them).
#include <string>
#include <unordered_map>
#include <vector>

namespace voom {

struct Detection {
  int category_id = 0;
  double score = 0;
  double x1 = 0, y1 = 0, x2 = 0, y2 = 0;  // box, pixels
  double ellipse_cx = 0, ellipse_cy = 0, ellipse_w = 0, ellipse_h = 0, ellipse_theta = 0;

  double BoxWidth() const { return x2 - x1; }
  double BoxHeight() const { return y2 - y1; }
  double BoxArea() const { return BoxWidth() * BoxHeight(); }
};

struct FrameDetections {
  std::string file_name;  // image basename, e.g. "1305031229.528748.png"
  std::vector<Detection> detections;
};

class DetectionFile {
 public:
  // Parses and validates every entry. Structural problems (not JSON, wrong types,
  // non-finite numbers, category outside 0..79, score outside [0, 1], x2 < x1 or
  // y2 < y1, negative ellipse axes) throw InputError naming the file and the entry
  // index. Zero-size boxes or ellipses are real detector output: they are kept here and
  // rejected, with a reason, by the object frontend's filter.
  static DetectionFile Read(const std::string& path);
  void Write(const std::string& path) const;

  const std::vector<FrameDetections>& frames() const { return frames_; }
  std::vector<FrameDetections>& frames() { return frames_; }
  size_t NumDetections() const;
  // Detections of an image by basename (any directory part of `image_path` is ignored);
  // nullptr when the file has no entry for it.
  const FrameDetections* Find(const std::string& image_path) const;
  void Add(FrameDetections frame);

 private:
  std::vector<FrameDetections> frames_;
  std::unordered_map<std::string, size_t> index_;
};

}  // namespace voom
