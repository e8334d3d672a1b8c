// TumSequence and the TUM associate.py rule, on the real fr1_rpy chunk and on
// hand-made lists; images that are missing, of the wrong type or not images at all.
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <random>
#include <set>
#include <string>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>

#include "io/io_test_util.h"
#include "support/test_support.h"
#include "voom/core/error.h"
#include "voom/io/text_lines.h"
#include "voom/io/tum_sequence.h"

namespace voom {
namespace {

namespace fs = std::filesystem;
using test::Contains;
using test::InputErrorOf;
using test::WriteText;

constexpr const char* kSeq = "tum_fr1_rpy_0_150";

// The definition in TUM's associate.py, written out literally (all pairs, sort the
// (diff, a, b) tuples, take greedily, sort the result), as the reference.
std::vector<std::pair<double, double>> AssociateReference(std::vector<double> first, std::vector<double> second,
                                                          double max_dt) {
  std::vector<std::tuple<double, double, double>> potential;
  for (double a : first)
    for (double b : second)
      if (std::abs(a - b) < max_dt) potential.emplace_back(std::abs(a - b), a, b);
  std::sort(potential.begin(), potential.end());
  std::multiset<double> fa(first.begin(), first.end()), fb(second.begin(), second.end());
  std::vector<std::pair<double, double>> matches;
  for (const auto& [d, a, b] : potential) {
    auto ia = fa.find(a), ib = fb.find(b);
    if (ia != fa.end() && ib != fb.end()) {
      fa.erase(ia);
      fb.erase(ib);
      matches.emplace_back(a, b);
    }
  }
  std::sort(matches.begin(), matches.end());
  return matches;
}

std::vector<std::pair<double, double>> AsValues(const std::vector<std::pair<size_t, size_t>>& m,
                                                const std::vector<double>& first, const std::vector<double>& second) {
  std::vector<std::pair<double, double>> out;
  for (const auto& [a, b] : m) out.emplace_back(first[a], second[b]);
  return out;
}

// ---- Real data ---------------------------------------------------------------------

// CRC-32 of PNG chunks (ISO 3309), for a crafted but well-formed header.
uint32_t PngCrc(const std::string& bytes) {
  uint32_t crc = 0xffffffffu;
  for (unsigned char c : bytes) {
    crc ^= c;
    for (int k = 0; k < 8; ++k) crc = (crc >> 1) ^ (0xedb88320u & (0u - (crc & 1u)));
  }
  return crc ^ 0xffffffffu;
}

// A real 8x8 PNG whose IHDR (with a correct CRC) claims width x height pixels.
std::string PngClaiming(const std::string& dir, uint32_t width, uint32_t height) {
  const std::string path = dir + "/huge.png";
  cv::imwrite(path, cv::Mat(8, 8, CV_8UC3, cv::Scalar(1, 2, 3)));
  std::ifstream in(path, std::ios::binary);
  std::string png((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  auto put32 = [&](size_t at, uint32_t v) {
    for (int b = 0; b < 4; ++b) png[at + size_t(b)] = char((v >> (24 - 8 * b)) & 0xff);
  };
  put32(16, width);   // IHDR data starts at byte 16: width, height
  put32(20, height);
  put32(29, PngCrc(png.substr(12, 17)));  // CRC over "IHDR" and its 13 data bytes
  std::ofstream(path, std::ios::binary) << png;
  return path;
}

TEST(ImageFiles, BadImagesAreInputErrorsNamingTheFile) {
  const std::string dir = test::TempDir("bad_images");
  const std::string huge = PngClaiming(dir, 100000, 100000);
  // The header is well formed: OpenCV itself refuses it with an exception (its pixel limit).
  EXPECT_THROW(cv::imread(huge, cv::IMREAD_UNCHANGED), cv::Exception);
  for (const bool colour : {true, false}) {
    try {
      if (colour) {
        ReadColorImage(huge);
      } else {
        ReadDepthImage(huge, 5000.0);
      }
      ADD_FAILURE() << "a 100000 x 100000 header was accepted";
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find(huge), std::string::npos) << e.what();
    }
  }
  std::filesystem::create_directories(dir + "/folder.png");
  try {
    ReadColorImage(dir + "/folder.png");
    ADD_FAILURE() << "a directory was read as an image";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("is a directory"), std::string::npos) << e.what();
  }
}

TEST(TumSequence, OpensTheRealChunk) {
  VOOM_REQUIRE_DATA(kSeq);
  const std::string dir = test::DataPath(kSeq);
  const TumSequence seq = TumSequence::Open(dir);
  ASSERT_EQ(seq.size(), 150u);
  EXPECT_EQ(seq.dir(), dir);
  EXPECT_DOUBLE_EQ(seq.entry(0).rgb_time, 1305031229.528748);
  EXPECT_DOUBLE_EQ(seq.entry(0).depth_time, 1305031229.528784);
  EXPECT_EQ(seq.entry(0).rgb_path, "rgb/1305031229.528748.png");
  EXPECT_EQ(seq.entry(0).depth_path, "depth/1305031229.528784.png");
  EXPECT_DOUBLE_EQ(seq.entry(149).rgb_time, 1305031234.493831);
  EXPECT_EQ(seq.RgbPath(0), (fs::path(dir) / "rgb/1305031229.528748.png").string());
  EXPECT_TRUE(fs::exists(seq.GroundTruthPath()));
  for (size_t i = 0; i < seq.size(); ++i) {
    EXPECT_TRUE(fs::exists(seq.RgbPath(i))) << seq.RgbPath(i);
    EXPECT_TRUE(fs::exists(seq.DepthPath(i))) << seq.DepthPath(i);
    if (i > 0) {
      EXPECT_GT(seq.entry(i).rgb_time, seq.entry(i - 1).rgb_time);
    }
    EXPECT_LT(std::abs(seq.entry(i).rgb_time - seq.entry(i).depth_time), 0.02);
  }
  EXPECT_THROW(seq.entry(150), std::out_of_range);
}

TEST(TumSequence, LoadsColourAndMetricDepth) {
  VOOM_REQUIRE_DATA(kSeq);
  const TumSequence seq = TumSequence::Open(test::DataPath(kSeq));
  for (size_t i : {size_t(0), size_t(75), size_t(149)}) {
    const cv::Mat color = seq.LoadColor(i);
    EXPECT_EQ(color.cols, 640);
    EXPECT_EQ(color.rows, 480);
    EXPECT_EQ(color.type(), CV_8UC3);
    cv::Scalar mean = cv::mean(color);
    EXPECT_GT(mean[0] + mean[1] + mean[2], 30.0);  // not a black frame

    const cv::Mat depth = seq.LoadDepth(i, 5000.0);
    EXPECT_EQ(depth.cols, 640);
    EXPECT_EQ(depth.rows, 480);
    ASSERT_EQ(depth.type(), CV_32FC1);
    // Exactly raw / 5000 (0 stays "no reading").
    const cv::Mat raw = cv::imread(seq.DepthPath(i), cv::IMREAD_UNCHANGED);
    ASSERT_EQ(raw.type(), CV_16UC1);
    size_t valid = 0;
    double min_d = 1e9, max_d = 0, sum = 0;
    for (int v = 0; v < depth.rows; ++v) {
      for (int u = 0; u < depth.cols; ++u) {
        const float d = depth.at<float>(v, u);
        ASSERT_FLOAT_EQ(d, float(raw.at<uint16_t>(v, u) / 5000.0)) << u << "," << v;
        if (raw.at<uint16_t>(v, u) == 0) {
          ASSERT_EQ(d, 0.0f);
        }
        if (d > 0) {
          ++valid;
          min_d = std::min(min_d, double(d));
          max_d = std::max(max_d, double(d));
          sum += d;
        }
      }
    }
    // An office desk seen by a Kinect: most pixels valid, 0.4 m .. ~10 m, mean 0.5-4 m.
    EXPECT_GT(valid, size_t(0.5 * 640 * 480)) << i;
    EXPECT_GT(min_d, 0.3);
    EXPECT_LT(max_d, 10.0);
    EXPECT_GT(sum / valid, 0.5);
    EXPECT_LT(sum / valid, 4.0);
  }
}

TEST(TumSequence, AssociatingTheListsReproducesTheShippedAssociations) {
  VOOM_REQUIRE_DATA(kSeq);
  const std::string src = test::DataPath(kSeq);
  // Only the lists, not the images: association needs no pixels.
  const std::string dir = test::TempDir("assoc");
  fs::copy_file(fs::path(src) / "rgb.txt", fs::path(dir) / "rgb.txt");
  fs::copy_file(fs::path(src) / "depth.txt", fs::path(dir) / "depth.txt");
  ASSERT_FALSE(fs::exists(fs::path(dir) / "associations.txt"));
  const TumSequence from_lists = TumSequence::Open(dir);
  const TumSequence shipped = TumSequence::Open(src);
  ASSERT_EQ(from_lists.size(), shipped.size());
  ASSERT_EQ(from_lists.size(), 150u);
  for (size_t i = 0; i < shipped.size(); ++i) {
    EXPECT_EQ(from_lists.entry(i).rgb_time, shipped.entry(i).rgb_time) << i;
    EXPECT_EQ(from_lists.entry(i).rgb_path, shipped.entry(i).rgb_path) << i;
    EXPECT_EQ(from_lists.entry(i).depth_time, shipped.entry(i).depth_time) << i;
    EXPECT_EQ(from_lists.entry(i).depth_path, shipped.entry(i).depth_path) << i;
  }
  // And it is what the associate.py definition gives.
  const auto rgb = ReadFileList(fs::path(dir) / "rgb.txt");
  const auto depth = ReadFileList(fs::path(dir) / "depth.txt");
  EXPECT_EQ(rgb.size(), 150u);
  EXPECT_EQ(depth.size(), 150u);
  std::vector<double> ta, tb;
  for (const auto& r : rgb) ta.push_back(r.time);
  for (const auto& d : depth) tb.push_back(d.time);
  EXPECT_EQ(AsValues(AssociateTimestamps(ta, tb, 0.02), ta, tb), AssociateReference(ta, tb, 0.02));
}

// ---- The association rule ------------------------------------------------------------

TEST(AssociateTimestamps, HandPickedCases) {
  using P = std::vector<std::pair<size_t, size_t>>;
  // Greedy by difference, not nearest-neighbour per entry: 0.01 takes 0.009 first.
  EXPECT_EQ(AssociateTimestamps({0.0, 0.01}, {0.009}, 0.02), (P{{1, 0}}));
  // Strictly closer than max_dt.
  EXPECT_EQ(AssociateTimestamps({0.0}, {0.25}, 0.25), P{});
  EXPECT_EQ(AssociateTimestamps({0.0}, {0.125}, 0.25), (P{{0, 0}}));
  // Each entry used once.
  EXPECT_EQ(AssociateTimestamps({1.0}, {1.002, 0.999}, 0.02), (P{{0, 1}}));
  // Equal differences: the smaller first timestamp wins, as in Python's tuple sort...
  EXPECT_EQ(AssociateTimestamps({0.0, 0.5}, {0.25}, 0.3), (P{{0, 0}}));
  // ...also when the lists are not sorted (it is the value, not the position, that counts).
  EXPECT_EQ(AssociateTimestamps({0.5, 0.0}, {0.25}, 0.3), (P{{1, 0}}));
  // Equal differences on the second list: the smaller second timestamp wins.
  EXPECT_EQ(AssociateTimestamps({0.25}, {0.5, 0.0}, 0.3), (P{{0, 1}}));
  // The result is sorted by the first list's time.
  EXPECT_EQ(AssociateTimestamps({3.0, 1.0, 2.0}, {2.0, 3.0, 1.0}, 0.02), (P{{1, 2}, {2, 0}, {0, 1}}));
  // Empty inputs and no overlap.
  EXPECT_EQ(AssociateTimestamps({}, {1.0}, 0.02), P{});
  EXPECT_EQ(AssociateTimestamps({1.0}, {}, 0.02), P{});
  EXPECT_EQ(AssociateTimestamps({1.0, 2.0}, {5.0, 6.0}, 0.02), P{});
}

TEST(AssociateTimestamps, MatchesTheReferenceOnRandomLists) {
  std::mt19937 rng(99);
  for (int trial = 0; trial < 300; ++trial) {
    const int n = 1 + int(rng() % 40), m = 1 + int(rng() % 40);
    const bool quantised = trial % 3 == 0;  // many exact ties
    const bool shuffled = trial % 2 == 0;
    std::uniform_real_distribution<double> u(0.0, 1.0);
    std::vector<double> a, b;
    double t = 1305031229.0;
    for (int i = 0; i < n; ++i) a.push_back(quantised ? t + 0.01 * double(rng() % 60) : t + u(rng) * 0.6);
    for (int i = 0; i < m; ++i) b.push_back(quantised ? t + 0.01 * double(rng() % 60) : t + u(rng) * 0.6);
    // Unique timestamps per list (the Python script keys a dict by timestamp).
    std::sort(a.begin(), a.end());
    a.erase(std::unique(a.begin(), a.end()), a.end());
    std::sort(b.begin(), b.end());
    b.erase(std::unique(b.begin(), b.end()), b.end());
    if (shuffled) {
      std::shuffle(a.begin(), a.end(), rng);
      std::shuffle(b.begin(), b.end(), rng);
    }
    const double max_dt = quantised ? 0.025 : 0.02;
    const auto got = AssociateTimestamps(a, b, max_dt);
    ASSERT_EQ(AsValues(got, a, b), AssociateReference(a, b, max_dt)) << "trial " << trial;
    std::set<size_t> ua, ub;
    for (const auto& [i, j] : got) {
      EXPECT_TRUE(ua.insert(i).second);
      EXPECT_TRUE(ub.insert(j).second);
      EXPECT_LT(std::abs(a[i] - b[j]), max_dt);
    }
  }
}

// ---- Error paths ----------------------------------------------------------------------

TEST(TumSequence, UnsynchronisedListsGiveAClearError) {
  const std::string dir = test::TempDir("unsync");
  WriteText(dir + "/rgb.txt", "# rgb\n100.00 rgb/a.png\n100.03 rgb/b.png\n");
  WriteText(dir + "/depth.txt", "# depth\n200.00 depth/a.png\n200.03 depth/b.png\n");
  const std::string msg = InputErrorOf([&] { TumSequence::Open(dir); });
  EXPECT_TRUE(Contains(msg, dir)) << msg;
  EXPECT_TRUE(Contains(msg, "unsynchronised")) << msg;
}

TEST(TumSequence, DuplicatedTimestampsAreRefusedBeforeTheCandidatesGrow) {
  // Two 64 KB lists of one timestamp: every pair within max_dt, 64 M candidates (60 s and
  // 1.7 GB before the cap); now refused after 16 per timestamp, naming both lists.
  const std::string dir = test::TempDir("dup_stamps");
  std::string list;
  for (int i = 0; i < 8000; ++i) list += "0 a.png\n";
  WriteText(dir + "/rgb.txt", list);
  WriteText(dir + "/depth.txt", list);
  const std::string msg = InputErrorOf([&] { TumSequence::Open(dir); });
  EXPECT_TRUE(Contains(msg, dir + "/rgb.txt and " + dir + "/depth.txt")) << msg;
  EXPECT_TRUE(Contains(msg, "duplicated timestamps")) << msg;
  // The same through the function: the bound is per timestamp, so real lists pass.
  std::vector<double> a(100, 1.0), b(100, 1.0);
  EXPECT_THROW(AssociateTimestamps(a, b, 0.02, "lists"), InputError);
  for (size_t i = 0; i < a.size(); ++i) a[i] = b[i] = 1.0 + 0.033 * double(i);
  EXPECT_EQ(AssociateTimestamps(a, b, 0.02).size(), a.size());
}

TEST(TumSequence, EmptySequencesAreErrors) {
  // Comment-only associations.txt.
  std::string dir = test::TempDir("empty_assoc");
  WriteText(dir + "/associations.txt", "# nothing here\n\n");
  std::string msg = InputErrorOf([&] { TumSequence::Open(dir); });
  EXPECT_TRUE(Contains(msg, dir)) << msg;
  EXPECT_TRUE(Contains(msg, "no RGB-D frames")) << msg;
  // Empty lists.
  dir = test::TempDir("empty_lists");
  WriteText(dir + "/rgb.txt", "# color images\n");
  WriteText(dir + "/depth.txt", "");
  msg = InputErrorOf([&] { TumSequence::Open(dir); });
  EXPECT_TRUE(Contains(msg, "no RGB-D frames")) << msg;
  // No lists at all, and no folder at all.
  dir = test::TempDir("no_lists");
  msg = InputErrorOf([&] { TumSequence::Open(dir); });
  EXPECT_TRUE(Contains(msg, "rgb.txt")) << msg;
  WriteText(dir + "/rgb.txt", "1.0 rgb/a.png\n");
  msg = InputErrorOf([&] { TumSequence::Open(dir); });
  EXPECT_TRUE(Contains(msg, "depth.txt")) << msg;
  msg = InputErrorOf([&] { TumSequence::Open(dir + "/missing"); });
  EXPECT_TRUE(Contains(msg, dir + "/missing")) << msg;
}

TEST(TumSequence, MalformedListLinesNameFileAndLine) {
  std::string dir = test::TempDir("badline");
  WriteText(dir + "/associations.txt", "# header\n1.0 rgb/a.png 1.0 depth/a.png\n2.0x rgb/b.png 2.0 depth/b.png\n");
  std::string msg = InputErrorOf([&] { TumSequence::Open(dir); });
  EXPECT_TRUE(Contains(msg, dir + "/associations.txt:3")) << msg;
  WriteText(dir + "/associations.txt", "1.0 rgb/a.png 1.0\n");
  msg = InputErrorOf([&] { TumSequence::Open(dir); });
  EXPECT_TRUE(Contains(msg, "associations.txt:1")) << msg;
  WriteText(dir + "/associations.txt", "2.0 rgb/a.png 2.0 depth/a.png\n1.0 rgb/b.png 1.0 depth/b.png\n");
  msg = InputErrorOf([&] { TumSequence::Open(dir); });
  EXPECT_TRUE(Contains(msg, "not increasing")) << msg;
  WriteText(dir + "/associations.txt", "nan rgb/a.png 1.0 depth/a.png\n");
  msg = InputErrorOf([&] { TumSequence::Open(dir); });
  EXPECT_TRUE(Contains(msg, "associations.txt:1")) << msg;

  dir = test::TempDir("badlist");
  WriteText(dir + "/rgb.txt", "# c\n# t f\n1.0 rgb/a.png\n1.5\n");
  WriteText(dir + "/depth.txt", "1.0 depth/a.png\n");
  msg = InputErrorOf([&] { TumSequence::Open(dir); });
  EXPECT_TRUE(Contains(msg, dir + "/rgb.txt:4")) << msg;
}

TEST(TumSequence, CommaSeparatedAndCrlfListsParse) {
  const std::string dir = test::TempDir("crlf");
  WriteText(dir + "/associations.txt", "# h\r\n1.0,rgb/a.png,1.001,depth/a.png\r\n\r\n2.0\trgb/b.png 2.0 depth/b.png\r\n");
  const TumSequence seq = TumSequence::Open(dir);
  ASSERT_EQ(seq.size(), 2u);
  EXPECT_EQ(seq.entry(0).rgb_path, "rgb/a.png");
  EXPECT_EQ(seq.entry(0).depth_time, 1.001);
  EXPECT_EQ(seq.entry(1).depth_path, "depth/b.png");
}

TEST(TumSequence, BadImagesAreInputErrorsNamingTheFile) {
  const std::string dir = test::TempDir("badimg");
  fs::create_directories(dir + "/rgb");
  fs::create_directories(dir + "/depth");
  WriteText(dir + "/associations.txt",
            "1.0 rgb/ok.png 1.0 depth/8bit.png\n"
            "2.0 rgb/garbage.png 2.0 depth/garbage.png\n"
            "3.0 rgb/missing.png 3.0 depth/missing.png\n"
            "4.0 rgb/16bit.png 4.0 depth/color.png\n");
  cv::imwrite(dir + "/rgb/ok.png", cv::Mat(48, 64, CV_8UC3, cv::Scalar(10, 20, 30)));
  cv::imwrite(dir + "/depth/8bit.png", cv::Mat(48, 64, CV_8UC1, cv::Scalar(100)));
  WriteText(dir + "/rgb/garbage.png", "this is not a png");
  WriteText(dir + "/depth/garbage.png", std::string("\x89PNG\r\n\x1a\n truncated", 18));
  cv::imwrite(dir + "/rgb/16bit.png", cv::Mat(48, 64, CV_16UC3, cv::Scalar(1000, 2000, 3000)));
  cv::imwrite(dir + "/depth/color.png", cv::Mat(48, 64, CV_16UC3, cv::Scalar(1000, 2000, 3000)));
  const TumSequence seq = TumSequence::Open(dir);
  ASSERT_EQ(seq.size(), 4u);

  const cv::Mat ok = seq.LoadColor(0);
  EXPECT_EQ(ok.type(), CV_8UC3);
  EXPECT_EQ(ok.at<cv::Vec3b>(0, 0), cv::Vec3b(10, 20, 30));
  auto expect_names = [](const std::string& msg, const std::string& file) {
    EXPECT_TRUE(Contains(msg, file)) << "message '" << msg << "' should name " << file;
  };
  expect_names(InputErrorOf([&] { seq.LoadDepth(0, 5000); }), seq.DepthPath(0));  // 8-bit depth
  expect_names(InputErrorOf([&] { seq.LoadColor(1); }), seq.RgbPath(1));          // garbage
  expect_names(InputErrorOf([&] { seq.LoadDepth(1, 5000); }), seq.DepthPath(1));  // truncated PNG
  expect_names(InputErrorOf([&] { seq.LoadColor(2); }), seq.RgbPath(2));          // missing
  expect_names(InputErrorOf([&] { seq.LoadDepth(2, 5000); }), seq.DepthPath(2));
  expect_names(InputErrorOf([&] { seq.LoadColor(3); }), seq.RgbPath(3));          // 16-bit colour
  expect_names(InputErrorOf([&] { seq.LoadDepth(3, 5000); }), seq.DepthPath(3));  // 3-channel depth
}

TEST(TumSequence, GreyAndAlphaColourImagesBecomeBgr) {
  const std::string dir = test::TempDir("channels");
  cv::imwrite(dir + "/grey.png", cv::Mat(4, 4, CV_8UC1, cv::Scalar(77)));
  cv::imwrite(dir + "/rgba.png", cv::Mat(4, 4, CV_8UC4, cv::Scalar(1, 2, 3, 255)));
  const cv::Mat grey = ReadColorImage(dir + "/grey.png");
  EXPECT_EQ(grey.type(), CV_8UC3);
  EXPECT_EQ(grey.at<cv::Vec3b>(1, 1), cv::Vec3b(77, 77, 77));
  const cv::Mat rgba = ReadColorImage(dir + "/rgba.png");
  EXPECT_EQ(rgba.type(), CV_8UC3);
  EXPECT_EQ(rgba.at<cv::Vec3b>(2, 2), cv::Vec3b(1, 2, 3));
}

TEST(TumSequence, DepthScaleFollowsTheFactor) {
  const std::string dir = test::TempDir("depthscale");
  cv::Mat raw(2, 2, CV_16UC1);
  raw.at<uint16_t>(0, 0) = 0;
  raw.at<uint16_t>(0, 1) = 5000;
  raw.at<uint16_t>(1, 0) = 5208;
  raw.at<uint16_t>(1, 1) = 65535;
  cv::imwrite(dir + "/d.png", raw);
  const cv::Mat d5000 = ReadDepthImage(dir + "/d.png", 5000.0);
  EXPECT_EQ(d5000.at<float>(0, 0), 0.0f);
  EXPECT_FLOAT_EQ(d5000.at<float>(0, 1), 1.0f);
  EXPECT_FLOAT_EQ(d5000.at<float>(1, 1), 13.107f);
  const cv::Mat d5208 = ReadDepthImage(dir + "/d.png", 5208.0);
  EXPECT_FLOAT_EQ(d5208.at<float>(1, 0), 1.0f);
}

}  // namespace
}  // namespace voom
