#include "voom/synth/detector.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <opencv2/imgproc.hpp>
#include <string>

#include "random.h"
#include "voom/core/coco.h"
#include "voom/core/error.h"

namespace voom::synth {

namespace {

constexpr double kPi = 3.14159265358979323846;

void CheckRange(const char* name, double value, double lo, double hi) {
  if (!std::isfinite(value) || value < lo || value > hi)
    throw ConfigError(std::string("synth: ") + name + " = " + std::to_string(value) + " is outside [" +
                      std::to_string(lo) + ", " + std::to_string(hi) + "]");
}

// The image of the ellipse (centre c, covariance-like matrix M = R diag((w/2)^2, (h/2)^2) R^T)
// under x -> S (x - c0) + c0', S = diag(sx, sy), is the ellipse with M' = S M S. Its
// semi-axes are the square roots of the eigenvalues of M'; the width keeps the axis
// closest to the old width direction so (w, h, theta) stay consistently labelled.
void ScaleEllipse(double sx, double sy, Detection* d) {
  const double c = std::cos(d->ellipse_theta), s = std::sin(d->ellipse_theta);
  const double a2 = 0.25 * d->ellipse_w * d->ellipse_w, b2 = 0.25 * d->ellipse_h * d->ellipse_h;
  double m00 = c * c * a2 + s * s * b2;
  double m01 = c * s * (a2 - b2);
  double m11 = s * s * a2 + c * c * b2;
  m00 *= sx * sx;
  m01 *= sx * sy;
  m11 *= sy * sy;
  const double mean = 0.5 * (m00 + m11);
  const double diff = 0.5 * (m00 - m11);
  const double radius = std::sqrt(diff * diff + m01 * m01);
  const double l1 = mean + radius, l2 = std::max(0.0, mean - radius);
  double theta1 = 0.5 * std::atan2(2 * m01, m00 - m11);  // direction of l1
  // Pick the labelling whose width direction is closest to the old one.
  const double old_theta = d->ellipse_theta;
  auto angle_gap = [](double a, double b) {
    double g = std::fmod(std::abs(a - b), kPi);
    return std::min(g, kPi - g);
  };
  double w_axis = l1, h_axis = l2, theta = theta1;
  if (angle_gap(theta1 + 0.5 * kPi, old_theta) < angle_gap(theta1, old_theta)) {
    w_axis = l2;
    h_axis = l1;
    theta = theta1 + 0.5 * kPi;
  }
  theta = std::fmod(theta, kPi);
  if (theta < 0) theta += kPi;
  d->ellipse_w = 2 * std::sqrt(w_axis);
  d->ellipse_h = 2 * std::sqrt(h_axis);
  d->ellipse_theta = theta;
}

}  // namespace

void DetectionNoiseOptions::Check() const {
  CheckRange("box jitter (px)", box_jitter_px, 0, 1000);
  CheckRange("miss rate", miss_rate, 0, 1);
  CheckRange("false positives per frame", false_positives, 0, 100);
  CheckRange("class flip rate", class_flip_rate, 0, 1);
  CheckRange("class flip run (frames)", class_flip_run, 1, 1e6);
  CheckRange("score min", score_min, 0, 1);
  CheckRange("score max", score_max, score_min, 1);
  CheckRange("false-positive score min", fp_score_min, 0, 1);
  CheckRange("false-positive score max", fp_score_max, fp_score_min, 1);
  CheckRange("min visible pixels", min_visible_pixels, 5, 1e9);
}

std::vector<InstanceDetection> DetectInstances(const cv::Mat& instances, const SynthScene& scene,
                                               int min_visible_pixels) {
  CV_Assert(instances.type() == CV_8U);
  std::array<int, 256> count{};
  std::array<int, 256> x0, y0, x1, y1;
  x0.fill(instances.cols);
  y0.fill(instances.rows);
  x1.fill(-1);
  y1.fill(-1);
  for (int v = 0; v < instances.rows; ++v) {
    const uint8_t* row = instances.ptr<uint8_t>(v);
    for (int u = 0; u < instances.cols; ++u) {
      const int id = row[u];
      if (id == 0) continue;
      ++count[id];
      x0[id] = std::min(x0[id], u);
      x1[id] = std::max(x1[id], u);
      y0[id] = std::min(y0[id], v);
      y1[id] = std::max(y1[id], v);
    }
  }
  std::vector<InstanceDetection> out;
  for (int id = 1; id < 256; ++id) {
    if (count[id] < min_visible_pixels) continue;
    const SceneObject* object = scene.FindObject(id);
    if (!object) continue;
    // One pixel of background around the instance so contours close inside the ROI.
    const int rx0 = std::max(0, x0[id] - 1), ry0 = std::max(0, y0[id] - 1);
    const int rx1 = std::min(instances.cols - 1, x1[id] + 1), ry1 = std::min(instances.rows - 1, y1[id] + 1);
    const cv::Rect roi(rx0, ry0, rx1 - rx0 + 1, ry1 - ry0 + 1);
    cv::Mat binary;
    cv::compare(instances(roi), cv::Scalar(id), binary, cv::CMP_EQ);
    std::vector<std::vector<cv::Point>> contours;
    cv::findContours(binary, contours, cv::RETR_EXTERNAL, cv::CHAIN_APPROX_NONE, cv::Point(rx0, ry0));
    int best = -1;
    double best_area = -1;
    for (size_t i = 0; i < contours.size(); ++i) {
      const double area = cv::contourArea(contours[i]);
      if (area > best_area) {
        best_area = area;
        best = int(i);
      }
    }
    if (best < 0 || contours[best].size() < 5) continue;
    const cv::RotatedRect ellipse = cv::fitEllipse(contours[best]);
    const cv::Rect box = cv::boundingRect(contours[best]);
    if (!(ellipse.size.width > 0) || !(ellipse.size.height > 0)) continue;
    InstanceDetection det;
    det.object_id = id;
    det.category = object->category;
    det.visible_pixels = count[id];
    det.detection.category_id = object->category;
    det.detection.score = 1.0;
    det.detection.x1 = box.x;
    det.detection.y1 = box.y;
    det.detection.x2 = box.x + box.width;
    det.detection.y2 = box.y + box.height;
    det.detection.ellipse_cx = ellipse.center.x;
    det.detection.ellipse_cy = ellipse.center.y;
    det.detection.ellipse_w = ellipse.size.width;
    det.detection.ellipse_h = ellipse.size.height;
    det.detection.ellipse_theta = ellipse.angle * kPi / 180.0;
    out.push_back(det);
  }
  return out;
}

std::vector<Detection> ApplyDetectionNoise(const std::vector<InstanceDetection>& truth,
                                           const DetectionNoiseOptions& noise,
                                           const std::vector<int>& flip_categories, int width, int height,
                                           uint64_t seed, int frame_index) {
  Rng rng(HashCombine(seed, 0xde7ec7, uint64_t(frame_index)));
  std::vector<Detection> out;
  for (const InstanceDetection& inst : truth) {
    // A fixed number of draws per detection keeps the streams aligned whatever the options.
    const double miss_draw = rng.Uniform();
    const double flip_draw = rng.Uniform();
    const double flip_pick = rng.Uniform();
    double jitter[4];
    for (double& j : jitter) j = rng.Normal();
    const double score_draw = rng.Uniform();
    if (miss_draw < noise.miss_rate) continue;
    Detection d = inst.detection;
    bool flip = flip_draw < noise.class_flip_rate;
    double pick = flip_pick;
    if (noise.class_flip_run > 1) {
      // Runs start at an object-dependent phase, so objects do not flip in step.
      const uint64_t object = uint64_t(inst.object_id);
      const uint64_t phase = HashCombine(seed, 0xc1a55, object) % uint64_t(noise.class_flip_run);
      const uint64_t run = (uint64_t(frame_index) + phase) / uint64_t(noise.class_flip_run);
      Rng run_rng(HashCombine(seed, HashCombine(0xf11b, object), run));
      flip = run_rng.Uniform() < noise.class_flip_rate;
      pick = run_rng.Uniform();
    }
    if (flip) {
      std::vector<int> others;
      for (int c : flip_categories)
        if (c != d.category_id && std::find(others.begin(), others.end(), c) == others.end())
          others.push_back(c);
      if (others.empty()) {
        for (int c = 0; c < kNumCocoCategories; ++c)
          if (c != d.category_id) others.push_back(c);
      }
      d.category_id = others[std::min(others.size() - 1, size_t(pick * others.size()))];
    }
    if (noise.box_jitter_px > 0) {
      const double old_w = d.BoxWidth(), old_h = d.BoxHeight();
      const double old_cx = 0.5 * (d.x1 + d.x2), old_cy = 0.5 * (d.y1 + d.y2);
      double nx1 = std::clamp(d.x1 + noise.box_jitter_px * jitter[0], 0.0, double(width));
      double ny1 = std::clamp(d.y1 + noise.box_jitter_px * jitter[1], 0.0, double(height));
      double nx2 = std::clamp(d.x2 + noise.box_jitter_px * jitter[2], 0.0, double(width));
      double ny2 = std::clamp(d.y2 + noise.box_jitter_px * jitter[3], 0.0, double(height));
      if (nx2 - nx1 < 2) nx2 = std::min(double(width), nx1 + 2), nx1 = nx2 - 2;
      if (ny2 - ny1 < 2) ny2 = std::min(double(height), ny1 + 2), ny1 = ny2 - 2;
      const double sx = old_w > 0 ? (nx2 - nx1) / old_w : 1.0;
      const double sy = old_h > 0 ? (ny2 - ny1) / old_h : 1.0;
      // The ellipse moves and stretches with the box: x' = c' + S (x - c).
      d.ellipse_cx = 0.5 * (nx1 + nx2) + sx * (d.ellipse_cx - old_cx);
      d.ellipse_cy = 0.5 * (ny1 + ny2) + sy * (d.ellipse_cy - old_cy);
      ScaleEllipse(sx, sy, &d);
      d.x1 = nx1;
      d.y1 = ny1;
      d.x2 = nx2;
      d.y2 = ny2;
    }
    d.score = noise.score_min + (noise.score_max - noise.score_min) * score_draw;
    out.push_back(d);
  }
  const int false_positives = rng.Poisson(noise.false_positives);
  for (int k = 0; k < false_positives; ++k) {
    Detection d;
    d.category_id = rng.UniformInt(kNumCocoCategories);
    const double max_side = std::max(24.0, 0.4 * std::min(width, height));
    const double bw = std::min(double(width), std::exp(rng.Uniform(std::log(16.0), std::log(max_side))));
    const double bh = std::min(double(height), bw * std::exp(rng.Uniform(-0.7, 0.7)));
    d.x1 = rng.Uniform(0, width - bw);
    d.y1 = rng.Uniform(0, height - bh);
    d.x2 = d.x1 + bw;
    d.y2 = d.y1 + bh;
    d.ellipse_cx = 0.5 * (d.x1 + d.x2);
    d.ellipse_cy = 0.5 * (d.y1 + d.y2);
    d.ellipse_w = bw * rng.Uniform(0.85, 1.0);
    d.ellipse_h = bh * rng.Uniform(0.85, 1.0);
    d.ellipse_theta = 0;
    d.score = rng.Uniform(noise.fp_score_min, noise.fp_score_max);
    out.push_back(d);
  }
  std::stable_sort(out.begin(), out.end(),
                   [](const Detection& a, const Detection& b) { return a.score > b.score; });
  return out;
}

}  // namespace voom::synth
