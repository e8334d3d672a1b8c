#pragma once
// Helpers shared by the feature tests: images, synthetic texture, brute-force references.
#include <algorithm>
#include <cstdint>
#include <ctime>
#include <random>
#include <string>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "support/test_support.h"
#include "voom/io/tum_sequence.h"

namespace voom::test {

// A deterministic textured image: random filled rectangles, ellipses and lines of random
// grey levels over a smooth gradient, lightly blurred and with mild noise, so FAST finds
// corners of every scale and the texture is not periodic (no ambiguous matches).
inline cv::Mat SyntheticTexture(int width, int height, uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_int_distribution<int> grey(0, 255);
  cv::Mat image(height, width, CV_8UC1);
  for (int y = 0; y < height; ++y) {
    for (int x = 0; x < width; ++x) image.at<uchar>(y, x) = static_cast<uchar>(60 + 80 * x / width + 40 * y / height);
  }
  std::uniform_int_distribution<int> px(0, width - 1), py(0, height - 1), extent(4, 60), angle(0, 179);
  for (int i = 0; i < 700; ++i) {
    const int kind = i % 3;
    const cv::Scalar c(grey(rng));
    const cv::Point p(px(rng), py(rng));
    if (kind == 0) {
      cv::rectangle(image, cv::Rect(p.x, p.y, extent(rng), extent(rng)), c, cv::FILLED);
    } else if (kind == 1) {
      cv::ellipse(image, p, cv::Size(extent(rng) / 2 + 2, extent(rng) / 2 + 2), angle(rng), 0, 360, c, cv::FILLED,
                  cv::LINE_AA);
    } else {
      cv::line(image, p, cv::Point(px(rng), py(rng)), c, 1 + i % 3, cv::LINE_AA);
    }
  }
  cv::GaussianBlur(image, image, cv::Size(3, 3), 0.8);
  cv::Mat noise(height, width, CV_16SC1);
  cv::randn(noise, 0, 2);
  cv::Mat image16;
  image.convertTo(image16, CV_16SC1);
  image16 += noise;
  image16.convertTo(image, CV_8UC1);
  return image;
}

// CPU time of the process (ms): on a shared machine wall time mostly measures others.
inline double ProcessCpuMs() {
  timespec t{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &t);
  return t.tv_sec * 1e3 + t.tv_nsec * 1e-6;
}

// The i-th rgb frame of the real TUM chunk as grey; empty when the data is absent.
inline cv::Mat RealGray(size_t i) {
  const std::string dir = DataPath("tum_fr1_rpy_0_150");
  if (dir.empty()) return {};
  const TumSequence seq = TumSequence::Open(dir);
  cv::Mat gray;
  cv::cvtColor(seq.LoadColor(i), gray, cv::COLOR_BGR2GRAY);
  return gray;
}

}  // namespace voom::test
