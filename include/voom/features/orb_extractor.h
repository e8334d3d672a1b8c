#pragma once
// ORB extractor in the ORB-SLAM2 style: an image pyramid, FAST corners per ~30 px cell
// (a lower threshold where a cell has none), a quadtree that spreads each level's quota
// over the image, intensity-centroid orientation and rotated BRIEF descriptors computed
// on the Gaussian-blurred level.
#include <vector>

#include <opencv2/core/mat.hpp>
#include <opencv2/core/types.hpp>

#include "voom/core/config.h"
#include "voom/core/descriptor.h"

namespace voom {

// Scale of every pyramid level and the derived tables the matchers and optimisers use.
// Level l is the image shrunk by scale_factors[l] = scale^l; a keypoint of level l has
// a position uncertainty of level_sigma2[l] = scale^(2 l) pixels^2 at level 0.
struct ScalePyramid {
  int num_levels = 0;
  float scale_factor = 1.0f;
  float log_scale_factor = 0.0f;  // log(scale_factor), for PredictScaleLevel
  std::vector<float> scale_factors, inv_scale_factors;
  std::vector<float> level_sigma2, inv_level_sigma2;

  static ScalePyramid Make(int num_levels, double scale_factor);
};

// Border constants of the extractor (pixels at the level where a keypoint is found).
constexpr int kOrbPatchSize = 31;      // BRIEF patch, also the keypoint `size` at level 0
constexpr int kOrbHalfPatchSize = 15;  // radius of the orientation disc
constexpr int kOrbEdgeThreshold = 19;  // keypoints stay this far from every level border
constexpr int kOrbCellSize = 30;       // FAST cell side before rounding to the image

// Keypoint angle (degrees in [0, 360), OpenCV convention) from the intensity centroid of
// the radius-15 disc around `pixel` of an 8-bit level image:
//   angle = atan2(m01, m10),  m_pq = sum over the disc of x^p y^q I(x, y).
// `pixel` must be at least 15 px inside the image.
float OrbOrientation(const cv::Mat& level_image, cv::Point pixel);

// Rotated BRIEF descriptor (256 tests of the learned ORB pattern, steered by
// `angle_deg`) at `pixel` of a blurred 8-bit level image. `pixel` must be at least 19 px
// inside the image. Bit-identical to OpenCV ORB for the same blurred image and angle.
Descriptor OrbDescriptor(const cv::Mat& blurred_level, cv::Point pixel, float angle_deg);

// Number of features each level should get: geometric in 1/scale, summing to `total`.
std::vector<int> FeaturesPerLevel(int total, int num_levels, double scale_factor);

// Quadtree distribution (ORB-SLAM2's DistributeOctTree): the region is split into
// quadrants, most populated nodes first near the end, until there are `quota` nodes or
// no node holds two separable corners; each node keeps its highest-response corner.
// Returns the indices of the kept corners (at most `quota`, best responses when the
// last split overshoots). Coordinates are those of `corners` (level pixels).
std::vector<int> DistributeQuadtree(const std::vector<cv::KeyPoint>& corners, const cv::Rect2f& region,
                                    int quota);

// FAST corners (9-of-16, non-maximum suppressed) of `view`, detected 3 px inside it, kept per
// ~kOrbCellSize cell as ORB-SLAM2 keeps them: a cell's corners at `strict`, or its corners at
// `lenient` when it has none at `strict`. Exactly the corners of one whole-view cv::FAST pass at
// `lenient` filtered that way, in that pass's order (rows, then columns); view coordinates.
void DetectCellCorners(const cv::Mat& view, int strict, int lenient, std::vector<cv::KeyPoint>* corners);

class OrbExtractor {
 public:
  // Throws ConfigError when the options are unusable (no features, < 1 level, scale <= 1,
  // thresholds outside 1..254).
  explicit OrbExtractor(const OrbOptions& options);

  // Detects and describes ORB features of an 8-bit grey image (CV_8UC1).
  // Keypoints are in level-0 pixels (distorted, as the sensor sees them); `octave` is the
  // level, `angle` degrees, `response` the FAST score, `size` 31 * scale of the level.
  // At most options.num_features keypoints; fewer on low-texture images.
  // Throws InputError for an empty or non-8-bit single-channel image.
  // Not thread-safe: one extractor per thread (it reuses its pyramid buffers).
  void Extract(const cv::Mat& gray, std::vector<cv::KeyPoint>* keypoints,
               std::vector<Descriptor>* descriptors);

  const OrbOptions& options() const { return options_; }
  const ScalePyramid& scales() const { return scales_; }
  // Feature quota per level.
  const std::vector<int>& features_per_level() const { return features_per_level_; }
  // The pyramid of the last Extract call (level 0 = the input), unblurred.
  const std::vector<cv::Mat>& pyramid() const { return pyramid_; }

  // Wall time of the stages of the last Extract call and the process CPU time of the
  // whole call (what it costs on an unloaded core when nothing else in the process runs),
  // milliseconds.
  struct Timing {
    double pyramid_ms = 0, fast_ms = 0, distribute_ms = 0, orientation_ms = 0, blur_ms = 0,
           descriptor_ms = 0, total_ms = 0, cpu_ms = 0;
  };
  const Timing& last_timing() const { return timing_; }

 private:
  void BuildPyramid(const cv::Mat& gray);
  // FAST corners of one level in level pixels, inside the edge margin.
  void DetectLevel(int level, std::vector<cv::KeyPoint>* corners);

  OrbOptions options_;
  ScalePyramid scales_;
  std::vector<int> features_per_level_;
  std::vector<cv::Mat> pyramid_;
  std::vector<cv::Mat> blurred_;
  std::vector<cv::KeyPoint> corners_, cell_corners_;
  std::vector<int> order_;
  Timing timing_;
};

}  // namespace voom
