#include "voom/eval/image_compare.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <limits>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "voom/core/error.h"

namespace voom {

void ImageCompareOptions::Check() const {
  if (tolerance < 0 || tolerance > 255) throw ConfigError("compare: --pixel-tolerance must be 0..255");
  if (!(min_match >= 0 && min_match <= 1)) throw ConfigError("compare: --min-match must be a fraction in [0, 1]");
}

namespace {

cv::Mat AsBgr(const cv::Mat& image) {
  if (image.type() == CV_8UC3) return image;
  cv::Mat out;
  if (image.type() == CV_8UC1) {
    cv::cvtColor(image, out, cv::COLOR_GRAY2BGR);
  } else if (image.type() == CV_8UC4) {
    cv::cvtColor(image, out, cv::COLOR_BGRA2BGR);
  } else {
    throw InputError("compare: images must have 8-bit channels");
  }
  return out;
}

}  // namespace

ImageComparison CompareImages(const cv::Mat& a_in, const cv::Mat& b_in, const ImageCompareOptions& options) {
  options.Check();
  if (a_in.size() != b_in.size()) {
    throw InputError("compare: the images differ in size (" + std::to_string(a_in.cols) + "x" +
                     std::to_string(a_in.rows) + " vs " + std::to_string(b_in.cols) + "x" +
                     std::to_string(b_in.rows) + ")");
  }
  const cv::Mat a = AsBgr(a_in), b = AsBgr(b_in);
  ImageComparison c;
  c.width = a.cols;
  c.height = a.rows;
  c.difference.create(a.rows, a.cols, CV_8U);
  double squared = 0, sum = 0;
  for (int y = 0; y < a.rows; ++y) {
    const cv::Vec3b* pa = a.ptr<cv::Vec3b>(y);
    const cv::Vec3b* pb = b.ptr<cv::Vec3b>(y);
    uint8_t* out = c.difference.ptr<uint8_t>(y);
    for (int x = 0; x < a.cols; ++x) {
      int m = 0;
      for (int ch = 0; ch < 3; ++ch) {
        const int d = std::abs(int(pa[x][ch]) - int(pb[x][ch]));
        squared += double(d) * d;
        m = std::max(m, d);
      }
      out[x] = uint8_t(m);
      sum += m;
      c.max_difference = std::max(c.max_difference, m);
      c.differing += m > options.tolerance;
    }
  }
  const double pixels = double(a.rows) * a.cols;
  c.match_fraction = pixels > 0 ? 1.0 - double(c.differing) / pixels : 1.0;
  c.mean_difference = pixels > 0 ? sum / pixels : 0;
  const double mse = pixels > 0 ? squared / (3 * pixels) : 0;
  c.psnr = mse > 0 ? 10 * std::log10(255.0 * 255.0 / mse) : std::numeric_limits<double>::infinity();
  c.pass = c.match_fraction >= options.min_match;
  return c;
}

ImageComparison CompareImageFiles(const std::string& a, const std::string& b, const ImageCompareOptions& options) {
  const auto read = [](const std::string& path) {
    std::error_code ec;
    if (!std::filesystem::is_regular_file(path, ec)) throw InputError(path + ": image not found");
    cv::Mat image;
    try {
      image = cv::imread(path, cv::IMREAD_COLOR);
    } catch (const cv::Exception&) {
    }
    if (image.empty()) throw InputError(path + ": not a readable image");
    return image;
  };
  const cv::Mat image_a = read(a), image_b = read(b);
  try {
    return CompareImages(image_a, image_b, options);
  } catch (const InputError& e) {
    throw InputError(a + " vs " + b + ": " + e.what());
  }
}

cv::Mat AmplifiedDifference(const ImageComparison& comparison, double gain) {
  cv::Mat amplified;
  comparison.difference.convertTo(amplified, CV_8U, gain);
  return amplified;
}

}  // namespace voom
