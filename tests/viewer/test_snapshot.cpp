// Golden images of a small fixed scene, automatic framing, PLY and font, and the CLI.
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <limits>

#include <gtest/gtest.h>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "support/test_support.h"
#include "test_scenes.h"
#include "voom/core/coco.h"
#include "voom/eval/image_compare.h"
#include "voom/viewer/bitmap_font.h"
#include "voom/viewer/ply_reader.h"
#include "voom/viewer/snapshot.h"

namespace voom::viewer {
namespace {

namespace fs = std::filesystem;

// Golden comparison: llvmpipe is deterministic, but allow tiny differences (other Mesa
// builds round a few edge samples differently): |diff| <= 2 on at least 99.9% of pixels.
constexpr int kGoldenMaxAbsDiff = 2;
constexpr double kGoldenMinFraction = 0.999;

void CompareWithGolden(const cv::Mat& image, const std::string& name) {
  const std::string golden_path = test::SourceDir() + "/tests/golden/viewer/" + name + ".png";
  const char* update = std::getenv("VOOM_UPDATE_GOLDEN");
  if (update != nullptr && std::string(update) == "1") {
    ASSERT_TRUE(cv::imwrite(golden_path, image));
    std::printf("updated golden %s\n", golden_path.c_str());
    return;
  }
  const cv::Mat golden = cv::imread(golden_path, cv::IMREAD_COLOR);
  ASSERT_FALSE(golden.empty()) << "missing golden " << golden_path << " (regenerate: VOOM_UPDATE_GOLDEN=1)";
  ASSERT_EQ(golden.size(), image.size());
  // The metric of `voom compare A.png B.png` (voom/eval/image_compare.h).
  ImageCompareOptions compare;
  compare.tolerance = kGoldenMaxAbsDiff;
  compare.min_match = kGoldenMinFraction;
  const ImageComparison c = CompareImages(image, golden, compare);
  const double good_fraction = c.match_fraction;
  if (good_fraction < kGoldenMinFraction) {
    const std::string dir = test::BinaryDir() + "/viewer_failures";
    fs::create_directories(dir);
    const std::string rendered_path = dir + "/" + name + "_rendered.png";
    const std::string diff_path = dir + "/" + name + "_diff.png";
    cv::imwrite(rendered_path, image);
    cv::imwrite(diff_path, AmplifiedDifference(c));
    ADD_FAILURE() << name << ": only " << 100.0 * good_fraction << "% of pixels within " << kGoldenMaxAbsDiff
                  << " of the golden (need " << 100.0 * kGoldenMinFraction << "%)\n  rendered: " << rendered_path
                  << "\n  diff (x16): " << diff_path << "\n  golden: " << golden_path
                  << "\n  the same check by hand: voom compare " << golden_path << " " << rendered_path
                  << "\n  regenerate with VOOM_UPDATE_GOLDEN=1 if the change is intended";
  }
}

RenderOptions SmallOptions(ViewPreset view) {
  RenderOptions options;
  options.width = 320;
  options.height = 240;
  options.view = view;
  return options;
}

TEST(Snapshot, GoldenIsoView) {
  const std::vector<cv::Mat> images = RenderMapViews(test::SmallFixedMap(), SmallOptions(ViewPreset::kIso));
  ASSERT_EQ(images.size(), 1u);
  CompareWithGolden(images[0], "small_scene_iso");
}

TEST(Snapshot, GoldenTopViewWireframeDark) {
  RenderOptions options = SmallOptions(ViewPreset::kTop);
  options.wireframe = true;
  options.background = Background::kDark;
  const std::vector<cv::Mat> images = RenderMapViews(test::SmallFixedMap(), options);
  ASSERT_EQ(images.size(), 1u);
  CompareWithGolden(images[0], "small_scene_top_wireframe_dark");
}

TEST(Snapshot, LayersCanBeHidden) {
  RenderOptions options = SmallOptions(ViewPreset::kFront);
  options.show = ParseShowList("points");
  const cv::Mat points_only = RenderMapViews(test::SmallFixedMap(), options)[0];
  options.show = ParseShowList("points,objects");
  const cv::Mat with_objects = RenderMapViews(test::SmallFixedMap(), options)[0];
  const Rgb white = {255, 255, 255};
  EXPECT_GT(cv::countNonZero(test::ForegroundMask(with_objects, white)),
            cv::countNonZero(test::ForegroundMask(points_only, white)) + 500);
  // The legend lists the categories only when objects are shown.
  auto has_chair = [](const PreparedScene& scene) {
    for (const auto& e : scene.legend) {
      if (e.label == "chair x1") return true;
    }
    return false;
  };
  EXPECT_TRUE(has_chair(PrepareScene(test::SmallFixedMap(), options)));
  options.show = ParseShowList("points");
  EXPECT_FALSE(has_chair(PrepareScene(test::SmallFixedMap(), options)));
  EXPECT_THROW(ParseShowList("points,clouds"), ConfigError);
}

TEST(Snapshot, FramingIgnoresOutlierPoints) {
  MapData map;
  for (int i = 0; i < 2000; ++i) {
    MapPointData p;
    p.position = Eigen::Vector3d(std::sin(i * 0.7), 0.3 * std::cos(i * 1.1), 2.0 + std::sin(i * 0.37));
    map.points.push_back(p);
  }
  for (int i = 0; i < 6; ++i) {
    MapPointData p;
    p.position = Eigen::Vector3d(500.0 * (i % 2 ? 1 : -1), -300.0 * i, 800.0);
    map.points.push_back(p);
  }
  RenderOptions options = SmallOptions(ViewPreset::kFront);
  const PreparedScene scene = PrepareScene(map, options);
  const std::vector<ViewCamera> views = PresetViews(scene, options);
  ASSERT_EQ(views.size(), 1u);
  double min_u = 1e9, max_u = -1e9;
  for (size_t i = 0; i + 6 < map.points.size(); ++i) {
    const Eigen::Vector3d pc = views[0].cam_from_world * map.points[i].position;
    ASSERT_GT(pc.z(), views[0].near_plane);
    const Eigen::Vector2d uv = views[0].Project(map.points[i].position);
    min_u = std::min(min_u, uv.x());
    max_u = std::max(max_u, uv.x());
    EXPECT_GE(uv.x(), 0);
    EXPECT_LE(uv.x(), options.width - 1);
    EXPECT_GE(uv.y(), 0);
    EXPECT_LE(uv.y(), options.height - 1);
  }
  EXPECT_GT(max_u - min_u, 0.5 * options.width) << "the inlier cloud must fill the view, not shrink to a dot";
}

TEST(Snapshot, OrbitGivesDistinctViewsAtOneDistance) {
  RenderOptions options = SmallOptions(ViewPreset::kOrbit);
  options.orbit_frames = 4;
  const PreparedScene scene = PrepareScene(test::SmallFixedMap(), options);
  const std::vector<ViewCamera> views = PresetViews(scene, options);
  ASSERT_EQ(views.size(), 4u);
  const Eigen::Vector3d centre = 0.5 * (scene.box_min + scene.box_max);
  const double d0 = (views[0].cam_from_world.Inverse().translation() - centre).norm();
  for (const auto& v : views) {
    EXPECT_NEAR((v.cam_from_world.Inverse().translation() - centre).norm(), d0, 1e-9);
  }
  EXPECT_GT((views[0].cam_from_world.Inverse().translation() - views[2].cam_from_world.Inverse().translation()).norm(),
            d0);
}

TEST(Snapshot, GroundTruthIsAlignedToTheEstimate) {
  MapData map = test::SmallFixedMap();
  // Ground truth = keyframe poses in another frame (rotated and shifted by 5 m).
  const Rigid3 gt_from_map(Eigen::Quaterniond(Eigen::AngleAxisd(1.0, Eigen::Vector3d::UnitZ())),
                           Eigen::Vector3d(5, -3, 2));
  SceneExtras extras;
  for (const auto& kf : map.keyframes) extras.groundtruth.push_back({kf.timestamp, gt_from_map * kf.world_from_cam});
  const PreparedScene scene = PrepareScene(map, SmallOptions(ViewPreset::kIso), extras);
  const Polyline* gt = nullptr;
  for (const auto& l : scene.geometry.lines) {
    if (l.color == Rgb{20, 150, 60}) gt = &l;
  }
  ASSERT_NE(gt, nullptr);
  ASSERT_EQ(gt->vertices.size(), map.keyframes.size());
  for (size_t i = 0; i < map.keyframes.size(); ++i) {
    EXPECT_LT((gt->vertices[i].cast<double>() - map.keyframes[i].world_from_cam.translation()).norm(), 1e-4);
  }
}

TEST(Ply, ReadsAsciiWithColoursAndPolygons) {
  const std::string dir = test::TempDir("ply");
  const std::string path = dir + "/quad.ply";
  std::ofstream(path) << "ply\nformat ascii 1.0\ncomment test\nelement vertex 4\nproperty float x\nproperty float y\n"
                         "property float z\nproperty float nx\nproperty uchar red\nproperty uchar green\n"
                         "property uchar blue\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n"
                         "0 0 0 1 255 0 0\n1 0 0 1 0 255 0\n1 1 0 1 0 0 255\n0 1 0.5 1 10 20 30\n4 0 1 2 3\n";
  const TriangleMesh mesh = ReadPly(path);
  ASSERT_EQ(mesh.vertices.size(), 4u);
  ASSERT_EQ(mesh.colors.size(), 4u);
  ASSERT_EQ(mesh.triangles.size(), 2u);
  EXPECT_FLOAT_EQ(mesh.vertices[3].z(), 0.5f);
  EXPECT_EQ(mesh.colors[3], (Rgb{10, 20, 30}));
  EXPECT_EQ(mesh.triangles[1], (std::array<uint32_t, 3>{0, 2, 3}));
}

TEST(Ply, ReadsBinaryLittleEndianAndSkipsOtherProperties) {
  const std::string dir = test::TempDir("ply");
  const std::string path = dir + "/tri.ply";
  {
    std::ofstream out(path, std::ios::binary);
    out << "ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty double x\nproperty double y\n"
           "property double z\nproperty float red\nproperty float green\nproperty float blue\nproperty int extra\n"
           "element face 1\nproperty uchar flags\nproperty list int uint vertex_index\n"
           "element junk 1\nproperty list uchar float stuff\nend_header\n";
    for (int i = 0; i < 3; ++i) {
      const double xyz[3] = {1.0 * i, 2.0 * i, -1.0};
      const float rgb[3] = {1.0f, 0.5f, 0.0f};
      const int32_t extra = 77;
      out.write(reinterpret_cast<const char*>(xyz), sizeof xyz);
      out.write(reinterpret_cast<const char*>(rgb), sizeof rgb);
      out.write(reinterpret_cast<const char*>(&extra), sizeof extra);
    }
    const uint8_t flags = 9;
    const int32_t n = 3;
    const uint32_t idx[3] = {2, 1, 0};
    out.write(reinterpret_cast<const char*>(&flags), 1);
    out.write(reinterpret_cast<const char*>(&n), 4);
    out.write(reinterpret_cast<const char*>(idx), sizeof idx);
    const uint8_t m = 2;
    const float stuff[2] = {1, 2};
    out.write(reinterpret_cast<const char*>(&m), 1);
    out.write(reinterpret_cast<const char*>(stuff), sizeof stuff);
  }
  const TriangleMesh mesh = ReadPly(path);
  ASSERT_EQ(mesh.vertices.size(), 3u);
  EXPECT_FLOAT_EQ(mesh.vertices[2].y(), 4.0f);
  EXPECT_EQ(mesh.colors[0], (Rgb{255, 128, 0}));
  ASSERT_EQ(mesh.triangles.size(), 1u);
  EXPECT_EQ(mesh.triangles[0], (std::array<uint32_t, 3>{2, 1, 0}));
}

TEST(Ply, BadFilesGiveInputErrorsNamingTheFile) {
  const std::string dir = test::TempDir("ply");
  auto expect_error = [&](const std::string& name, const std::string& content, const std::string& needle) {
    const std::string path = dir + "/" + name;
    std::ofstream(path, std::ios::binary) << content;
    try {
      ReadPly(path);
      ADD_FAILURE() << name << " should not load";
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find(path), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
    }
  };
  const std::string header = "ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\n"
                             "property float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n";
  expect_error("notply.ply", "hello\n", "not a PLY");
  expect_error("bigendian.ply", "ply\nformat binary_big_endian 1.0\nend_header\n", "binary_big_endian");
  expect_error("truncated.ply", header + "0 0 0\n", "truncated");
  expect_error("badindex.ply", header + "0 0 0\n1 1 1\n3 0 1 5\n", "vertex 5");
  expect_error("nan.ply", header + "0 zero 0\n1 1 1\n3 0 1 1\n", ":10:");
  EXPECT_THROW(ReadPly(dir + "/missing.ply"), InputError);
}

TEST(Ply, CraftedCountsAndValuesAreRefusedOrSafe) {
  const std::string dir = test::TempDir("ply_crafted");
  const auto write = [&](const std::string& name, const std::string& content) {
    const std::string path = dir + "/" + name;
    std::ofstream(path, std::ios::binary) << content;
    return path;
  };
  const auto error_of = [](const std::string& path) -> std::string {
    try {
      ReadPly(path);
    } catch (const InputError& e) {
      return e.what();
    }
    return "(loaded)";
  };
  // A count far beyond the body: refused before reserving (was a length_error / 10^18 loop).
  std::string path = write("huge.ply", "ply\nformat binary_little_endian 1.0\nelement vertex 1000000000000000000\n"
                                       "property float x\nproperty float y\nproperty float z\nend_header\n");
  std::string msg = error_of(path);
  EXPECT_NE(msg.find(path), std::string::npos) << msg;
  EXPECT_NE(msg.find("claims 1000000000000000000 entries"), std::string::npos) << msg;
  // Entries without properties would loop without reading a byte.
  path = write("empty_element.ply", "ply\nformat ascii 1.0\nelement junk 1000000000000\nend_header\n");
  msg = error_of(path);
  EXPECT_NE(msg.find("no properties"), std::string::npos) << msg;
  // A NaN face index passed the range check (then a cast to uint32_t, undefined).
  const std::string header = "ply\nformat ascii 1.0\nelement vertex 3\nproperty double x\nproperty double y\n"
                             "property double z\nelement face 1\nproperty list uchar double vertex_indices\nend_header\n";
  path = write("nan_index.ply", header + "0 0 0\n1 0 0\n0 1 0\n3 0 1 nan\n");
  msg = error_of(path);
  EXPECT_NE(msg.find("refers to vertex nan"), std::string::npos) << msg;
  // Coordinates beyond float's range load as infinities (a plain cast is undefined).
  path = write("huge_coordinate.ply", header + "1e300 0 0\n-1e300 0 0\n0 1 0\n3 0 1 2\n");
  const TriangleMesh mesh = ReadPly(path);
  ASSERT_EQ(mesh.vertices.size(), 3u);
  EXPECT_EQ(mesh.vertices[0].x(), std::numeric_limits<float>::infinity());
  EXPECT_EQ(mesh.vertices[1].x(), -std::numeric_limits<float>::infinity());
}

// Inputs bench/fuzz.sh found (tests/viewer/fuzz_regressions/): each loads or is an
// InputError naming the file.
TEST(Ply, FuzzRegressionsLoadOrAreInputErrors) {
  const std::string dir = test::SourceDir() + "/tests/viewer/fuzz_regressions";
  if (!fs::is_directory(dir)) GTEST_SKIP() << "no fuzz regressions";
  for (const auto& entry : fs::directory_iterator(dir)) {
    const std::string path = entry.path().string();
    try {
      ReadPly(path);
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find(path), std::string::npos) << e.what();
    }
  }
}

TEST(BitmapFont, CoversEveryCocoNameAndGlyphsAreDistinct) {
  for (int c = 0; c < kNumCocoCategories; ++c) {
    for (char ch : CocoName(c)) EXPECT_TRUE(HasGlyph(ch)) << "'" << ch << "' in " << CocoName(c);
  }
  const std::string chars = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789.,:;-_()/+=";
  for (size_t i = 0; i < chars.size(); ++i) {
    for (size_t j = i + 1; j < chars.size(); ++j) {
      bool same = true;
      for (int y = 0; y < kGlyphHeight && same; ++y) {
        for (int x = 0; x < kGlyphWidth && same; ++x) same = GlyphPixel(chars[i], x, y) == GlyphPixel(chars[j], x, y);
      }
      EXPECT_FALSE(same) << "'" << chars[i] << "' and '" << chars[j] << "' look the same";
    }
  }
  cv::Mat image(20, 40, CV_8UC3, cv::Scalar(255, 255, 255));
  EXPECT_EQ(DrawText(image, "Hi", 1, 1, 2, cv::Vec3b(0, 0, 0)), TextWidth("Hi", 2));
  // 'H' has a full left column: 7 rows x 2 scale of ink at x = 1..2.
  for (int y = 1; y < 15; ++y) EXPECT_EQ(image.at<cv::Vec3b>(y, 1), cv::Vec3b(0, 0, 0));
  EXPECT_EQ(image.at<cv::Vec3b>(16, 1), cv::Vec3b(255, 255, 255));
}

TEST(CategoryColorTest, StableAndDistinctForNeighbours) {
  EXPECT_EQ(CategoryColor(41), CategoryColor(41));
  for (int c = 0; c + 1 < kNumCocoCategories; ++c) {
    const Rgb a = CategoryColor(c), b = CategoryColor(c + 1);
    const int d = std::abs(a[0] - b[0]) + std::abs(a[1] - b[1]) + std::abs(a[2] - b[2]);
    EXPECT_GT(d, 60) << c;
  }
}

// --- CLI ---------------------------------------------------------------------------

std::string SaveSmallMap(const std::string& dir) {
  const std::string path = dir + "/map.voom";
  SaveMapFile(path, test::SmallFixedMap());
  return path;
}

bool HasTempFiles(const std::string& dir) {
  for (const auto& entry : fs::directory_iterator(dir)) {
    if (entry.path().filename().string().find(".tmp") != std::string::npos) return true;
  }
  return false;
}

TEST(RenderCli, WritesAPngOfTheRequestedSize) {
  const std::string dir = test::TempDir("cli");
  const std::string map = SaveSmallMap(dir);
  const auto r = test::RunVoom("render --map " + map + " --out " + dir + "/snap.png --width 320 --height 200 --view top");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const cv::Mat image = cv::imread(dir + "/snap.png");
  ASSERT_FALSE(image.empty()) << r.output;
  EXPECT_EQ(image.cols, 320);
  EXPECT_EQ(image.rows, 200);
  EXPECT_GT(cv::countNonZero(test::ForegroundMask(image, {255, 255, 255})), 1000);
  EXPECT_FALSE(HasTempFiles(dir));
}

TEST(RenderCli, OrbitWritesNumberedFramesAndExtrasLoad) {
  const std::string dir = test::TempDir("cli");
  const std::string map = SaveSmallMap(dir);
  std::ofstream(dir + "/gt.txt") << "1.0 5 0 0 0 0 0 1\n2.0 5.4 0 0 0 0 0 1\n3.0 5.8 0 0 0 0 0 1\n";
  std::ofstream(dir + "/dense.ply") << "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
                                       "property float z\nelement face 1\nproperty list uchar int vertex_indices\n"
                                       "end_header\n-1 0.5 1\n1 0.5 1\n0 0.5 3\n3 0 1 2\n";
  const auto r = test::RunVoom("render --map " + map + " --out " + dir + "/orbit.png --width 160 --height 120 " +
                               "--view orbit --orbit-frames 3 --groundtruth " + dir + "/gt.txt --dense " + dir +
                               "/dense.ply --point-size 4 --wireframe");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  for (const char* name : {"orbit_000.png", "orbit_001.png", "orbit_002.png"}) {
    EXPECT_TRUE(fs::exists(dir + "/" + name)) << name << "\n" << r.output;
  }
  EXPECT_FALSE(fs::exists(dir + "/orbit_003.png"));
  EXPECT_FALSE(fs::exists(dir + "/orbit.png"));
  // The images are written as one set (a staging folder swapped in): none of it stays behind,
  // and the output lists the final paths.
  for (const auto& entry : fs::directory_iterator(dir))
    EXPECT_NE(entry.path().filename().string()[0], '.') << entry.path();
  EXPECT_NE(r.output.find(dir + "/orbit_000.png"), std::string::npos) << r.output;
}

TEST(RenderCli, BadEglPlatformFailsCleanly) {
  const std::string dir = test::TempDir("cli");
  const std::string map = SaveSmallMap(dir);
  auto r = test::RunVoom("render --map " + map + " --out " + dir + "/a.png --egl-platform invalid");
  EXPECT_EQ(r.exit_code, 1) << r.output;
  EXPECT_NE(r.output.find("EGL unavailable"), std::string::npos) << r.output;
  r = test::RunCommand("VOOM_EGL_PLATFORM=invalid '" + test::VoomBinary() + "' render --map " + map + " --out " +
                       dir + "/b.png");
  EXPECT_EQ(r.exit_code, 1) << r.output;
  EXPECT_NE(r.output.find("EGL unavailable"), std::string::npos) << r.output;
  r = test::RunVoom("render --map " + map + " --out " + dir + "/c.png --egl-platform x11");
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.output.find("unknown EGL platform"), std::string::npos) << r.output;
  EXPECT_FALSE(fs::exists(dir + "/a.png") || fs::exists(dir + "/b.png") || fs::exists(dir + "/c.png"));
  EXPECT_FALSE(HasTempFiles(dir));
}

TEST(RenderCli, MissingOrCorruptMapGivesAClearError) {
  const std::string dir = test::TempDir("cli");
  auto r = test::RunVoom("render --map " + dir + "/nothing.voom --out " + dir + "/a.png");
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.output.find("nothing.voom"), std::string::npos) << r.output;
  std::ofstream(dir + "/corrupt.voom") << "VOOMMAP1 this is not really a map";
  r = test::RunVoom("render --map " + dir + "/corrupt.voom --out " + dir + "/a.png");
  EXPECT_EQ(r.exit_code, 1) << r.output;
  EXPECT_NE(r.output.find("corrupt.voom"), std::string::npos) << r.output;
  EXPECT_EQ(r.output.find("internal error"), std::string::npos) << r.output;
  const std::string map = SaveSmallMap(dir);
  r = test::RunVoom("render --map " + map + " --out " + dir + "/a.png --view diagonal");
  EXPECT_EQ(r.exit_code, 1) << r.output;
  EXPECT_NE(r.output.find("unknown view"), std::string::npos) << r.output;
  std::ofstream(dir + "/bad.ply") << "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nend_header\n1\n";
  r = test::RunVoom("render --map " + map + " --out " + dir + "/a.png --dense " + dir + "/bad.ply");
  EXPECT_EQ(r.exit_code, 1) << r.output;
  EXPECT_NE(r.output.find("bad.ply"), std::string::npos) << r.output;
  EXPECT_FALSE(fs::exists(dir + "/a.png"));

  // An existing directory as --out is refused (it used to write DIR.png beside it).
  fs::create_directories(dir + "/shots");
  r = test::RunVoom("render --map " + map + " --out " + dir + "/shots");
  EXPECT_EQ(r.exit_code, 1) << r.output;
  EXPECT_NE(r.output.find("is a directory"), std::string::npos) << r.output;
  EXPECT_FALSE(fs::exists(dir + "/shots.png"));
  // An empty ground-truth file is an error, not a snapshot without it.
  std::ofstream(dir + "/empty_gt.txt") << "# timestamp tx ty tz qx qy qz qw\n";
  r = test::RunVoom("render --map " + map + " --out " + dir + "/a.png --groundtruth " + dir + "/empty_gt.txt");
  EXPECT_EQ(r.exit_code, 1) << r.output;
  EXPECT_NE(r.output.find("empty_gt.txt"), std::string::npos) << r.output;
  EXPECT_FALSE(fs::exists(dir + "/a.png"));
  std::ofstream(dir + "/zero_gt.txt");  // not even a comment
  r = test::RunVoom("render --map " + map + " --out " + dir + "/a.png --groundtruth " + dir + "/zero_gt.txt");
  EXPECT_EQ(r.exit_code, 1) << r.output;
  EXPECT_NE(r.output.find("zero_gt.txt"), std::string::npos) << r.output;
  EXPECT_FALSE(fs::exists(dir + "/a.png"));
  // Nothing of a refused render is left in the folder (no staging folder, no temporaries).
  for (const auto& entry : fs::directory_iterator(dir))
    EXPECT_NE(entry.path().filename().string()[0], '.') << entry.path();
}

}  // namespace
}  // namespace voom::viewer
