// DetectionFile: the two real files (exact counts from the data README), lookup by
// basename, every malformed-input path (file and entry index in the message) and the
// Write/Read round trip.
#include <filesystem>
#include <fstream>
#include <random>
#include <string>

#include <gtest/gtest.h>

#include "io/io_test_util.h"
#include "support/test_support.h"
#include "voom/core/error.h"
#include "voom/io/detections.h"
#include "voom/io/tum_sequence.h"

namespace voom {
namespace {

namespace fs = std::filesystem;
using test::Contains;
using test::InputErrorOf;
using test::WriteText;

constexpr const char* kDiamond = "voom_format/detections_yolov8x_seg_diamond_ground_robot_with_ellipse.json";
constexpr const char* kTumDetections = "tum_fr1_rpy_0_150/detections.json";

TEST(DetectionFile, ReadsTheRealDiamondFile) {
  VOOM_REQUIRE_DATA(kDiamond);
  const DetectionFile file = DetectionFile::Read(test::DataPath(kDiamond));
  ASSERT_EQ(file.frames().size(), 1600u);
  EXPECT_EQ(file.NumDetections(), 9793u);
  const FrameDetections& first = file.frames().front();
  EXPECT_EQ(first.file_name, "0000000000000000000.png");
  ASSERT_EQ(first.detections.size(), 19u);
  const Detection& d = first.detections[0];
  EXPECT_EQ(d.category_id, 62);
  EXPECT_DOUBLE_EQ(d.score, 0.6909378170967102);
  EXPECT_DOUBLE_EQ(d.x1, 350.9136962890625);
  EXPECT_DOUBLE_EQ(d.y1, 60.907806396484375);
  EXPECT_DOUBLE_EQ(d.x2, 407.20281982421875);
  EXPECT_DOUBLE_EQ(d.y2, 105.42289733886719);
  EXPECT_DOUBLE_EQ(d.ellipse_cx, 380.43804931640625);
  EXPECT_DOUBLE_EQ(d.ellipse_cy, 86.26455688476562);
  EXPECT_DOUBLE_EQ(d.ellipse_w, 40.99066162109375);
  EXPECT_DOUBLE_EQ(d.ellipse_h, 61.46173858642578);
  EXPECT_DOUBLE_EQ(d.ellipse_theta, 1.2440373800026434);
  EXPECT_NEAR(d.BoxWidth(), 407.20281982421875 - 350.9136962890625, 1e-12);
  EXPECT_NEAR(d.BoxArea(), d.BoxWidth() * d.BoxHeight(), 1e-9);
  EXPECT_EQ(file.frames().back().file_name, "0000000079949999999.png");
  const size_t counts[] = {19, 17, 15, 14, 18};
  for (size_t i = 0; i < 5; ++i) EXPECT_EQ(file.frames()[i].detections.size(), counts[i]) << i;
  // Lookup by basename, with or without a directory part.
  const FrameDetections* found = file.Find("/some/where/rgb/0000000000000000000.png");
  ASSERT_NE(found, nullptr);
  EXPECT_EQ(found, &file.frames().front());
  EXPECT_EQ(file.Find("0000000079949999999.png"), &file.frames().back());
  EXPECT_EQ(file.Find("0000000000000000001.png"), nullptr);
  EXPECT_EQ(file.Find(""), nullptr);
  for (const auto& f : file.frames()) {
    ASSERT_EQ(file.Find(f.file_name), &f);
    for (const auto& det : f.detections) {
      ASSERT_GE(det.category_id, 0);
      ASSERT_LE(det.category_id, 79);
      ASSERT_GE(det.score, 0.0);
      ASSERT_LE(det.score, 1.0);
      ASSERT_LE(det.x1, det.x2);
      ASSERT_LE(det.y1, det.y2);
    }
  }
}

TEST(DetectionFile, ReadsTheRealTumFileAndMatchesEveryFrame) {
  VOOM_REQUIRE_DATA(kTumDetections);
  const DetectionFile file = DetectionFile::Read(test::DataPath(kTumDetections));
  ASSERT_EQ(file.frames().size(), 150u);
  EXPECT_EQ(file.NumDetections(), 2301u);
  const size_t counts[] = {4, 6, 12, 9, 11};
  for (size_t i = 0; i < 5; ++i) EXPECT_EQ(file.frames()[i].detections.size(), counts[i]) << i;
  const Detection& d = file.frames()[0].detections[0];
  EXPECT_EQ(d.category_id, 62);
  EXPECT_DOUBLE_EQ(d.score, 0.2099);
  EXPECT_DOUBLE_EQ(d.x1, 209.12);
  EXPECT_DOUBLE_EQ(d.y2, 276.75);
  EXPECT_DOUBLE_EQ(d.ellipse_w, 220.58);
  EXPECT_EQ(d.ellipse_theta, 0.0);  // boxes only: box-inscribed ellipses
  size_t total = 0;
  for (const auto& f : file.frames()) {
    for (const auto& det : f.detections) {
      EXPECT_GE(det.score, 0.1 - 1e-12);
      EXPECT_EQ(det.ellipse_theta, 0.0);
      // The ellipse is inscribed in the box.
      EXPECT_NEAR(det.ellipse_cx, 0.5 * (det.x1 + det.x2), 0.02);
      EXPECT_NEAR(det.ellipse_w, det.x2 - det.x1, 0.02);
      ++total;
    }
  }
  EXPECT_EQ(total, 2301u);
  // Every frame of the sequence finds its detections through its image path.
  const std::string seq_dir = test::DataPath("tum_fr1_rpy_0_150");
  const TumSequence seq = TumSequence::Open(seq_dir);
  for (size_t i = 0; i < seq.size(); ++i) {
    const FrameDetections* f = file.Find(seq.RgbPath(i));
    ASSERT_NE(f, nullptr) << seq.RgbPath(i);
    EXPECT_EQ(f, &file.frames()[i]);
  }
}

// A valid file with three frames; the third frame's second detection is replaced by
// `bad_detection` so the messages must say entry 2, detection 1.
std::string FileWithBadDetection(const std::string& bad_detection) {
  const std::string good =
      R"({"category_id": 41, "detection_score": 0.5, "bbox": [10, 20, 30, 40], "ellipse": [20, 30, 20, 20, 0.1]})";
  return "[{\"file_name\": \"a.png\", \"detections\": [" + good + "]},\n" +
         "{\"file_name\": \"b.png\", \"detections\": []},\n" + "{\"file_name\": \"c.png\", \"detections\": [" + good +
         ", " + bad_detection + "]}]\n";
}

TEST(DetectionFile, MalformedDetectionsNameFileAndEntry) {
  const std::string dir = test::TempDir("det");
  const std::string path = dir + "/bad.json";
  struct Case {
    std::string detection, mentions;
  };
  const Case cases[] = {
      // Values that are not numbers (JSON has no NaN literal: strings and null stand in).
      {R"({"category_id": "62", "detection_score": 0.5, "bbox": [1, 2, 3, 4], "ellipse": [2, 3, 2, 2, 0]})", "category_id"},
      {R"({"category_id": 62, "detection_score": null, "bbox": [1, 2, 3, 4], "ellipse": [2, 3, 2, 2, 0]})", "detection_score"},
      {R"({"category_id": 62, "detection_score": "NaN", "bbox": [1, 2, 3, 4], "ellipse": [2, 3, 2, 2, 0]})", "detection_score"},
      {R"({"category_id": 62, "detection_score": 0.5, "bbox": [1, "nan", 3, 4], "ellipse": [2, 3, 2, 2, 0]})", "bbox"},
      {R"({"category_id": 62, "detection_score": 0.5, "bbox": [1, 2, 3, 4], "ellipse": [2, 3, null, 2, 0]})", "ellipse"},
      {R"({"category_id": 62, "detection_score": 0.5, "bbox": [1, 2, 3, 4], "ellipse": [2, 3, 2, 2, true]})", "ellipse"},
      // Out of range.
      {R"({"category_id": 80, "detection_score": 0.5, "bbox": [1, 2, 3, 4], "ellipse": [2, 3, 2, 2, 0]})", "category_id"},
      {R"({"category_id": -1, "detection_score": 0.5, "bbox": [1, 2, 3, 4], "ellipse": [2, 3, 2, 2, 0]})", "category_id"},
      {R"({"category_id": 1.5, "detection_score": 0.5, "bbox": [1, 2, 3, 4], "ellipse": [2, 3, 2, 2, 0]})", "category_id"},
      {R"({"category_id": 62, "detection_score": 1.5, "bbox": [1, 2, 3, 4], "ellipse": [2, 3, 2, 2, 0]})", "detection_score"},
      {R"({"category_id": 62, "detection_score": -0.01, "bbox": [1, 2, 3, 4], "ellipse": [2, 3, 2, 2, 0]})", "detection_score"},
      {R"({"category_id": 62, "detection_score": 0.5, "bbox": [30, 2, 3, 4], "ellipse": [2, 3, 2, 2, 0]})", "bbox"},
      {R"({"category_id": 62, "detection_score": 0.5, "bbox": [1, 40, 3, 4], "ellipse": [2, 3, 2, 2, 0]})", "bbox"},
      {R"({"category_id": 62, "detection_score": 0.5, "bbox": [1, 2, 3, 4], "ellipse": [2, 3, -2, 2, 0]})", "ellipse"},
      {R"({"category_id": 62, "detection_score": 0.5, "bbox": [1, 2, 3, 4], "ellipse": [2, 3, 2, -0.5, 0]})", "ellipse"},
      // Shapes.
      {R"({"category_id": 62, "detection_score": 0.5, "bbox": [1, 2, 3], "ellipse": [2, 3, 2, 2, 0]})", "bbox"},
      {R"({"category_id": 62, "detection_score": 0.5, "bbox": {"x": 1}, "ellipse": [2, 3, 2, 2, 0]})", "bbox"},
      {R"({"category_id": 62, "detection_score": 0.5, "bbox": [1, 2, 3, 4], "ellipse": [2, 3, 2, 2]})", "ellipse"},
      {R"([62, 0.5])", "must be an object"},
      // Missing keys.
      {R"({"detection_score": 0.5, "bbox": [1, 2, 3, 4], "ellipse": [2, 3, 2, 2, 0]})", "category_id"},
      {R"({"category_id": 62, "bbox": [1, 2, 3, 4], "ellipse": [2, 3, 2, 2, 0]})", "detection_score"},
      {R"({"category_id": 62, "detection_score": 0.5, "ellipse": [2, 3, 2, 2, 0]})", "bbox"},
      {R"({"category_id": 62, "detection_score": 0.5, "bbox": [1, 2, 3, 4]})", "ellipse"},
  };
  for (const auto& c : cases) {
    WriteText(path, FileWithBadDetection(c.detection));
    const std::string msg = InputErrorOf([&] { DetectionFile::Read(path); });
    EXPECT_TRUE(Contains(msg, path)) << msg;
    EXPECT_TRUE(Contains(msg, "entry 2")) << c.detection << " -> " << msg;
    EXPECT_TRUE(Contains(msg, "detection 1")) << c.detection << " -> " << msg;
    EXPECT_TRUE(Contains(msg, c.mentions)) << c.detection << " -> " << msg;
  }
  // Zero-size boxes and ellipses are real detector output and are kept.
  WriteText(path, FileWithBadDetection(
                      R"({"category_id": 0, "detection_score": 0, "bbox": [5, 5, 5, 5], "ellipse": [5, 5, 0, 0, 0]})"));
  const DetectionFile kept = DetectionFile::Read(path);
  EXPECT_EQ(kept.NumDetections(), 3u);
  EXPECT_EQ(kept.frames()[2].detections[1].BoxArea(), 0.0);
}

TEST(DetectionFile, ADirectoryIsAClearError) {
  const std::string dir = test::TempDir("detections_dir");
  try {
    DetectionFile::Read(dir);
    ADD_FAILURE() << "a directory was read as a detection file";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find(dir), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("is a directory"), std::string::npos) << e.what();
  }
}

TEST(DetectionFile, MalformedFilesNameTheFile) {
  const std::string dir = test::TempDir("det");
  const std::string path = dir + "/bad.json";
  struct Case {
    std::string text, mentions;
  };
  const Case cases[] = {
      {"this is not json", "not valid JSON"},
      {"[{\"file_name\": \"a.png\", \"detections\": [", "not valid JSON"},  // truncated
      {"[{\"file_name\": \"a.png\", \"detections\": [{\"category_id\": 1, \"detection_score\": NaN}]}]",
       "not valid JSON"},  // NaN is no JSON literal
      {"[{\"file_name\": \"a.png\", \"detections\": [{\"category_id\": 1, \"detection_score\": 1e400}]}]",
       "not valid JSON"},  // overflows a double
      {"", "not valid JSON"},
      {"{\"file_name\": \"a.png\", \"detections\": []}", "list"},
      {"42", "list"},
      {"[{\"detections\": []}]", "entry 0"},
      {"[{\"file_name\": 7, \"detections\": []}]", "entry 0"},
      {"[{\"file_name\": \"a.png\", \"detections\": []}, {\"file_name\": \"b.png\"}]", "entry 1"},
      {"[{\"file_name\": \"a.png\", \"detections\": {}}]", "entry 0"},
      {"[\"a.png\"]", "entry 0"},
      {"[{\"file_name\": \"rgb/a.png\", \"detections\": []}, {\"file_name\": \"a.png\", \"detections\": []}]",
       "appears twice"},
  };
  for (const auto& c : cases) {
    WriteText(path, c.text);
    const std::string msg = InputErrorOf([&] { DetectionFile::Read(path); });
    EXPECT_TRUE(Contains(msg, path)) << c.text << " -> " << msg;
    EXPECT_TRUE(Contains(msg, c.mentions)) << c.text << " -> " << msg;
  }
  const std::string missing = dir + "/missing.json";
  EXPECT_TRUE(Contains(InputErrorOf([&] { DetectionFile::Read(missing); }), missing));
  // An empty list is a valid (empty) file.
  WriteText(path, "[]");
  EXPECT_EQ(DetectionFile::Read(path).NumDetections(), 0u);
}

TEST(DetectionFile, WriteReadRoundTripIsExact) {
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> u(0.0, 640.0), s(0.0, 1.0), th(-3.2, 3.2);
  DetectionFile file;
  for (int f = 0; f < 30; ++f) {
    FrameDetections frame;
    frame.file_name = (f % 2 ? "rgb/" : "") + std::to_string(1305031229.5 + f * 0.033) + ".png";
    const int n = int(rng() % 6);
    for (int k = 0; k < n; ++k) {
      Detection d;
      d.category_id = int(rng() % 80);
      d.score = s(rng);
      d.x1 = u(rng);
      d.y1 = u(rng);
      d.x2 = d.x1 + u(rng);
      d.y2 = d.y1 + u(rng);
      d.ellipse_cx = u(rng);
      d.ellipse_cy = u(rng);
      d.ellipse_w = u(rng);
      d.ellipse_h = u(rng);
      d.ellipse_theta = th(rng);
      frame.detections.push_back(d);
    }
    file.Add(frame);
  }
  const std::string path = test::TempDir("det") + "/round.json";
  file.Write(path);
  const DetectionFile back = DetectionFile::Read(path);
  ASSERT_EQ(back.frames().size(), file.frames().size());
  EXPECT_EQ(back.NumDetections(), file.NumDetections());
  for (size_t f = 0; f < file.frames().size(); ++f) {
    const auto& a = file.frames()[f];
    const auto& b = back.frames()[f];
    EXPECT_EQ(a.file_name, b.file_name);
    ASSERT_EQ(a.detections.size(), b.detections.size());
    for (size_t k = 0; k < a.detections.size(); ++k) {
      const Detection &x = a.detections[k], &y = b.detections[k];
      EXPECT_EQ(x.category_id, y.category_id);
      EXPECT_EQ(x.score, y.score);
      EXPECT_EQ(x.x1, y.x1);
      EXPECT_EQ(x.y1, y.y1);
      EXPECT_EQ(x.x2, y.x2);
      EXPECT_EQ(x.y2, y.y2);
      EXPECT_EQ(x.ellipse_cx, y.ellipse_cx);
      EXPECT_EQ(x.ellipse_cy, y.ellipse_cy);
      EXPECT_EQ(x.ellipse_w, y.ellipse_w);
      EXPECT_EQ(x.ellipse_h, y.ellipse_h);
      EXPECT_EQ(x.ellipse_theta, y.ellipse_theta);
    }
    EXPECT_EQ(back.Find(a.file_name), &back.frames()[f]);
  }
}

TEST(DetectionFile, RoundTripOfTheRealFile) {
  VOOM_REQUIRE_DATA(kTumDetections);
  const DetectionFile file = DetectionFile::Read(test::DataPath(kTumDetections));
  const std::string path = test::TempDir("det") + "/copy.json";
  file.Write(path);
  const DetectionFile back = DetectionFile::Read(path);
  ASSERT_EQ(back.frames().size(), 150u);
  EXPECT_EQ(back.NumDetections(), 2301u);
  for (size_t f = 0; f < 150; ++f) {
    ASSERT_EQ(back.frames()[f].detections.size(), file.frames()[f].detections.size());
    for (size_t k = 0; k < file.frames()[f].detections.size(); ++k) {
      EXPECT_EQ(back.frames()[f].detections[k].score, file.frames()[f].detections[k].score);
      EXPECT_EQ(back.frames()[f].detections[k].x2, file.frames()[f].detections[k].x2);
    }
  }
}

TEST(DetectionFile, WriteIntoAMissingDirectoryFails) {
  DetectionFile file;
  EXPECT_THROW(file.Write(test::TempDir("det") + "/nope/x.json"), OutputError);
}

}  // namespace
}  // namespace voom
