#pragma once
// Detections made the way real instance-segmentation detections are: from the rendered
// instance-id mask, the largest outer contour of each visible instance gives the ellipse
// (cv::fitEllipse) and the box (its bounding rectangle); then controllable noise.
#include <cstdint>
#include <opencv2/core/mat.hpp>
#include <vector>

#include "voom/io/detections.h"
#include "voom/synth/scene.h"

namespace voom::synth {

struct DetectionNoiseOptions {
  double box_jitter_px = 0.0;                      // sigma (px) of each box edge; the ellipse follows the box
  double miss_rate = 0.0;                          // probability of dropping a true detection
  double false_positives = 0.0;                    // mean number of false positives per frame (Poisson)
  double class_flip_rate = 0.0;                    // probability of reporting another category
  // 1: each detection flips independently. N > 1: an object's flips come in runs of N
  // frames (the flip and its wrong category drawn per object and run), like a detector
  // that keeps calling a monitor a laptop while the view stays similar.
  int class_flip_run = 1;
  double score_min = 0.5, score_max = 0.95;        // true detections, uniform
  double fp_score_min = 0.1, fp_score_max = 0.45;  // false positives, uniform
  int min_visible_pixels = 150;                    // instances with a smaller visible mask are not detected
  // Throws ConfigError naming the option.
  void Check() const;
};

// A true detection before noise.
struct InstanceDetection {
  int object_id = 0;
  int category = 0;
  int visible_pixels = 0;  // mask pixels of the instance in the image
  Detection detection;     // score 1, box and ellipse from the largest contour
};

// One detection per instance with at least `min_visible_pixels` mask pixels and a
// contour of at least 5 points, sorted by object id. The ellipse is fitEllipse's
// (cx, cy, full axes w and h, theta = OpenCV's angle converted to radians); the box is
// [x, y, x + width, y + height] of the contour's bounding rectangle.
std::vector<InstanceDetection> DetectInstances(const cv::Mat& instances, const SynthScene& scene,
                                               int min_visible_pixels);

// Applies misses, class flips, box jitter and false positives; scores are drawn per
// detection. Deterministic in (seed, frame_index). Output sorted by decreasing score.
std::vector<Detection> ApplyDetectionNoise(const std::vector<InstanceDetection>& truth,
                                           const DetectionNoiseOptions& noise,
                                           const std::vector<int>& flip_categories, int width, int height,
                                           uint64_t seed, int frame_index);

}  // namespace voom::synth
