// Snapshot comparison (`voom compare A.png B.png`): the metric on known differences, the
// command line and its exit codes.
#include <filesystem>
#include <string>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "support/test_support.h"
#include "voom/core/error.h"
#include "voom/eval/image_compare.h"

namespace voom {
namespace {

cv::Mat Gradient() {
  cv::Mat image(100, 200, CV_8UC3);
  for (int y = 0; y < image.rows; ++y)
    for (int x = 0; x < image.cols; ++x) image.at<cv::Vec3b>(y, x) = cv::Vec3b(uchar(x), uchar(2 * y), uchar(x + y));
  return image;
}

TEST(ImageCompare, KnownDifferences) {
  const cv::Mat a = Gradient();
  ImageComparison same = CompareImages(a, a, ImageCompareOptions());
  EXPECT_EQ(same.match_fraction, 1.0);
  EXPECT_EQ(same.max_difference, 0);
  EXPECT_TRUE(std::isinf(same.psnr));
  EXPECT_TRUE(same.pass);

  // 30 pixels off by 50 in one channel (0.15% of 20000), everything else off by 2.
  cv::Mat b = a.clone();
  for (int y = 0; y < b.rows; ++y)
    for (int x = 0; x < b.cols; ++x) b.at<cv::Vec3b>(y, x)[1] = cv::saturate_cast<uchar>(b.at<cv::Vec3b>(y, x)[1] + 2);
  for (int i = 0; i < 30; ++i) b.at<cv::Vec3b>(10 + i, 20)[0] = uchar(a.at<cv::Vec3b>(10 + i, 20)[0] + 50);
  const ImageComparison c = CompareImages(a, b, ImageCompareOptions());
  EXPECT_EQ(c.differing, 30u);
  EXPECT_NEAR(c.match_fraction, 1.0 - 30.0 / 20000, 1e-12);
  EXPECT_EQ(c.max_difference, 50);
  EXPECT_FALSE(c.pass);  // needs 99.9%
  ImageCompareOptions loose;
  loose.min_match = 0.998;
  EXPECT_TRUE(CompareImages(a, b, loose).pass);
  loose.tolerance = 1;  // the +2 everywhere now counts
  EXPECT_LT(CompareImages(a, b, loose).match_fraction, 0.5);
  EXPECT_EQ(AmplifiedDifference(c).at<uchar>(10, 20), 255);  // 50 x 16, saturated

  EXPECT_THROW(CompareImages(a, a(cv::Rect(0, 0, 100, 100)), ImageCompareOptions()), InputError);
  loose.tolerance = 300;
  EXPECT_THROW(CompareImages(a, a, loose), ConfigError);
}

TEST(ImageCompare, CommandLine) {
  const std::string root = test::TempDir("image_compare");
  const cv::Mat a = Gradient();
  cv::Mat b = a.clone();
  for (int i = 0; i < 100; ++i) b.at<cv::Vec3b>(i, 5) = cv::Vec3b(255, 255, 255);
  ASSERT_TRUE(cv::imwrite(root + "/a.png", a));
  ASSERT_TRUE(cv::imwrite(root + "/b.png", b));
  ASSERT_TRUE(cv::imwrite(root + "/small.png", a(cv::Rect(0, 0, 50, 50))));
  auto r = test::RunVoom("compare " + root + "/a.png " + root + "/a.png");
  EXPECT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("100.0000%"), std::string::npos) << r.output;
  r = test::RunVoom("compare " + root + "/a.png " + root + "/b.png --json --diff " + root + "/diff.png 2>/dev/null");
  EXPECT_EQ(r.exit_code, 2) << r.output;  // 0.5% differ
  const nlohmann::json j = nlohmann::json::parse(r.output);
  EXPECT_EQ(j["differing_pixels"].get<int>(), 100);
  EXPECT_FALSE(j["pass"].get<bool>());
  EXPECT_TRUE(std::filesystem::exists(root + "/diff.png"));
  EXPECT_EQ(test::RunVoom("compare " + root + "/a.png " + root + "/b.png --min-match 0.99").exit_code, 0);
  r = test::RunVoom("compare " + root + "/a.png " + root + "/small.png");
  EXPECT_EQ(r.exit_code, 1) << r.output;
  EXPECT_NE(r.output.find("differ in size"), std::string::npos) << r.output;
  r = test::RunVoom("compare " + root + "/a.png " + root + "/missing.png");
  EXPECT_EQ(r.exit_code, 1) << r.output;
  EXPECT_NE(r.output.find(root + "/missing.png: image not found"), std::string::npos) << r.output;
}

}  // namespace
}  // namespace voom
