#pragma once
// Image comparison for snapshots (`voom compare A.png B.png`, the viewer's golden tests).
//
// Metric: per pixel, the largest absolute channel difference m = max_c |A_c - B_c|
// (0..255). A pixel matches when m <= tolerance; the images match when the fraction of
// matching pixels is at least min_match. Defaults (tolerance 2, min_match 0.999) are those
// of the golden snapshots: llvmpipe is deterministic, other Mesa builds round a few edge
// samples differently. PSNR = 10 log10(255^2 / MSE) over all channels (inf when equal).
#include <string>

#include <opencv2/core/mat.hpp>

namespace voom {

struct ImageCompareOptions {
  int tolerance = 2;         // 0..255
  double min_match = 0.999;  // fraction of pixels, 0..1
  void Check() const;        // throws ConfigError
};

struct ImageComparison {
  int width = 0, height = 0;
  double match_fraction = 0;  // pixels with m <= tolerance
  size_t differing = 0;       // pixels with m > tolerance
  int max_difference = 0;     // largest m
  double mean_difference = 0;  // mean of m
  double psnr = 0;
  bool pass = false;           // match_fraction >= min_match
  cv::Mat difference;          // CV_8U, m per pixel
};

// Both BGR (CV_8UC3) or grey; grey is compared as BGR. Throws InputError when the sizes
// differ.
ImageComparison CompareImages(const cv::Mat& a, const cv::Mat& b, const ImageCompareOptions& options);

// Reads both files (colour) and compares them. Throws InputError naming a file that is
// missing or not an image, or both when the sizes differ.
ImageComparison CompareImageFiles(const std::string& a, const std::string& b, const ImageCompareOptions& options);

// m scaled by `gain` (saturating), for a visible difference image.
cv::Mat AmplifiedDifference(const ImageComparison& comparison, double gain = 16.0);

}  // namespace voom
