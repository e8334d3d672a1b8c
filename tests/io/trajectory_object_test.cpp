// TUM trajectory files and the objects.json / objects_gt.json schema: round trips,
// real files, and malformed input (line / object index in the message).
#include <cmath>
#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>
#include <string>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "io/io_test_util.h"
#include "support/test_support.h"
#include "voom/core/coco.h"
#include "voom/core/error.h"
#include "voom/io/object_file.h"
#include "voom/io/trajectory.h"

namespace voom {
namespace {

namespace fs = std::filesystem;
using test::Contains;
using test::InputErrorOf;
using test::WriteText;

std::string ReadText(const std::string& path) {
  std::ifstream in(path);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

Eigen::Quaterniond RandomQuaternion(std::mt19937& rng) {
  std::normal_distribution<double> n(0, 1);
  return Eigen::Quaterniond(n(rng), n(rng), n(rng), n(rng)).normalized();
}

// ---- TUM trajectories ----------------------------------------------------------------

TEST(TumTrajectory, ReadsTheRealGroundTruth) {
  VOOM_REQUIRE_DATA("tum_fr1_rpy_0_150/groundtruth.txt");
  const auto poses = ReadTumTrajectory(test::DataPath("tum_fr1_rpy_0_150/groundtruth.txt"));
  ASSERT_EQ(poses.size(), 537u);  // 539 lines minus two comment lines
  EXPECT_DOUBLE_EQ(poses[0].timestamp, 1305031229.3331);
  EXPECT_DOUBLE_EQ(poses[0].world_from_cam.translation().x(), 1.3079);
  EXPECT_DOUBLE_EQ(poses[0].world_from_cam.translation().z(), 1.5853);
  // The file's quaternion (qx qy qz qw) = (-0.6606 -0.5119 -0.0688 0.5449), normalised.
  const Eigen::Quaterniond q(0.5449, -0.6606, -0.5119, -0.0688);
  EXPECT_NEAR(poses[0].world_from_cam.rotation().angularDistance(q.normalized()), 0.0, 1e-12);
  EXPECT_NEAR(poses[0].world_from_cam.rotation().w(), 0.5449 / q.norm(), 1e-12);
  for (size_t i = 1; i < poses.size(); ++i) EXPECT_GT(poses[i].timestamp, poses[i - 1].timestamp);
}

TEST(TumTrajectory, ReadsTheEvalFixtures) {
  VOOM_REQUIRE_DATA("eval_fixtures");
  const auto gt = ReadTumTrajectory(test::DataPath("eval_fixtures/freiburg1_xyz-groundtruth.txt"));
  const auto est = ReadTumTrajectory(test::DataPath("eval_fixtures/freiburg1_xyz-rgbdslam.txt"));
  EXPECT_GT(gt.size(), 786u);
  EXPECT_GT(est.size(), 786u);
  for (const auto& p : est) ASSERT_TRUE(p.world_from_cam.IsFinite());
}

TEST(TumTrajectory, WriteReadRoundTrip) {
  std::mt19937 rng(21);
  std::uniform_real_distribution<double> u(-10, 10);
  std::vector<StampedPose> poses;
  for (int i = 0; i < 200; ++i) {
    StampedPose p;
    p.timestamp = 1305031229.528748 + i * 0.033333;
    p.world_from_cam = Rigid3(RandomQuaternion(rng), Eigen::Vector3d(u(rng), u(rng), u(rng)));
    poses.push_back(p);
  }
  poses[3].world_from_cam = Rigid3::Identity();
  poses[4].world_from_cam = Rigid3(Eigen::Quaterniond::Identity(), Eigen::Vector3d(1e-12, -0.0, 123456.789));
  const std::string path = test::TempDir("traj") + "/t.txt";
  WriteTumTrajectory(path, poses);
  const auto back = ReadTumTrajectory(path);
  ASSERT_EQ(back.size(), poses.size());
  for (size_t i = 0; i < poses.size(); ++i) {
    // Timestamps with 6 decimals (TUM's precision), poses with 9 significant digits.
    EXPECT_NEAR(back[i].timestamp, poses[i].timestamp, 5e-7) << i;
    const auto& ta = poses[i].world_from_cam.translation();
    const auto& tb = back[i].world_from_cam.translation();
    for (int k = 0; k < 3; ++k) EXPECT_NEAR(tb[k], ta[k], 1e-8 * std::max(1.0, std::abs(ta[k]))) << i;
    EXPECT_LT(back[i].world_from_cam.rotation().angularDistance(poses[i].world_from_cam.rotation()), 1e-8) << i;
  }
  // Line format: 8 fields, timestamp first with 6 decimals.
  std::istringstream lines(ReadText(path));
  std::string first;
  std::getline(lines, first);
  std::istringstream fields(first);
  std::vector<std::string> f;
  std::string tok;
  while (fields >> tok) f.push_back(tok);
  ASSERT_EQ(f.size(), 8u);
  EXPECT_EQ(f[0], "1305031229.528748");
  // An empty trajectory is an empty file that reads back empty.
  WriteTumTrajectory(path, {});
  EXPECT_EQ(ReadText(path), "");
  EXPECT_TRUE(ReadTumTrajectory(path).empty());
}

TEST(TumTrajectory, MalformedLinesNameFileAndLine) {
  const std::string path = test::TempDir("traj") + "/bad.txt";
  const std::string good = "1.0 0 0 0 0 0 0 1\n";
  struct Case {
    std::string bad_line;
    std::string mentions;
  };
  const Case cases[] = {
      {"2.0 0 0 0 0 0 1\n", "expected 8 fields"},
      {"2.0 0 0 0 0 0 0 1 5\n", "expected 8 fields"},
      {"2.0 0 0 zero 0 0 0 1\n", "'zero'"},
      {"2.0 0 0 nan 0 0 0 1\n", "'nan'"},
      {"2.0 0 0 inf 0 0 0 1\n", "'inf'"},
      {"2.0 0 0 0 0 0 0 0\n", "zero quaternion"},
      {"2.0s 0 0 0 0 0 0 1\n", "'2.0s'"},
  };
  for (const auto& c : cases) {
    // Comment, good, blank, good, bad: the bad line is line 5.
    WriteText(path, "# timestamp tx ty tz qx qy qz qw\n" + good + "\n" + good + c.bad_line);
    const std::string msg = InputErrorOf([&] { ReadTumTrajectory(path); });
    EXPECT_TRUE(Contains(msg, path + ":5")) << c.bad_line << " -> " << msg;
    EXPECT_TRUE(Contains(msg, c.mentions)) << c.bad_line << " -> " << msg;
  }
  const std::string missing = test::TempDir("traj") + "/missing.txt";
  EXPECT_TRUE(Contains(InputErrorOf([&] { ReadTumTrajectory(missing); }), missing));
  // A directory passed by mistake is an error, not an empty trajectory.
  const std::string dir = test::TempDir("trajdir");
  EXPECT_TRUE(Contains(InputErrorOf([&] { ReadTumTrajectory(dir); }), dir));
  // Commas and tabs are accepted separators; unnormalised quaternions are normalised.
  WriteText(path, "1.5,1,2,3,0,0,0,2\n2.5\t1 2 3\t0 0 2 0\n");
  const auto poses = ReadTumTrajectory(path);
  ASSERT_EQ(poses.size(), 2u);
  EXPECT_EQ(poses[0].world_from_cam.RotationAngle(), 0.0);
  EXPECT_NEAR(poses[1].world_from_cam.RotationAngle(), M_PI, 1e-15);
  EXPECT_EQ(poses[1].world_from_cam.translation(), Eigen::Vector3d(1, 2, 3));
}

// ---- Object files --------------------------------------------------------------------

std::vector<ObjectRecord> RandomObjects(std::mt19937& rng, int n) {
  std::uniform_real_distribution<double> u(-5, 5), a(0.01, 2);
  std::vector<ObjectRecord> objects;
  for (int i = 0; i < n; ++i) {
    ObjectRecord r;
    r.id = 100 + 3 * i;
    r.category = int(rng() % 80);
    r.shape = i % 2 ? "box" : "ellipsoid";
    r.center = {u(rng), u(rng), u(rng)};
    r.axes = {a(rng), a(rng), a(rng)};
    r.rotation = RandomQuaternion(rng);
    r.observations = int(rng() % 50);
    r.score = a(rng) / 2;
    for (int k = 0; k < i; ++k) r.map_points.push_back(int64_t(1) << 40 | k);
    objects.push_back(r);
  }
  return objects;
}

TEST(ObjectFile, EstimatedRoundTripIsExact) {
  std::mt19937 rng(31);
  const auto objects = RandomObjects(rng, 12);
  const std::string path = test::TempDir("obj") + "/objects.json";
  WriteObjectFile(path, objects, true);
  const auto back = ReadObjectFile(path);
  ASSERT_EQ(back.size(), objects.size());
  for (size_t i = 0; i < objects.size(); ++i) {
    const auto &a = objects[i], &b = back[i];
    EXPECT_EQ(a.id, b.id);
    EXPECT_EQ(a.category, b.category);
    EXPECT_EQ(a.shape, b.shape);
    EXPECT_EQ(a.center, b.center);
    EXPECT_EQ(a.axes, b.axes);
    EXPECT_NEAR(a.rotation.angularDistance(b.rotation), 0.0, 1e-15);
    EXPECT_NEAR((a.rotation.coeffs() - b.rotation.coeffs()).norm(), 0.0, 1e-15);
    EXPECT_EQ(a.observations, b.observations);
    EXPECT_EQ(a.score, b.score);
    EXPECT_EQ(a.map_points, b.map_points);
  }
  // The schema the DESIGN contract names: category_name, rotation as [qx, qy, qz, qw].
  const nlohmann::json j = nlohmann::json::parse(ReadText(path));
  ASSERT_TRUE(j.contains("objects"));
  const auto& o = j["objects"][0];
  EXPECT_EQ(o["category_name"], CocoName(objects[0].category));
  EXPECT_EQ(o["rotation"][3].get<double>(), objects[0].rotation.w());
  EXPECT_EQ(o["rotation"][0].get<double>(), objects[0].rotation.x());
  EXPECT_TRUE(o.contains("observations"));
}

TEST(ObjectFile, GroundTruthFilesOmitEstimateFields) {
  std::mt19937 rng(37);
  auto objects = RandomObjects(rng, 4);
  const std::string path = test::TempDir("obj") + "/objects_gt.json";
  WriteObjectFile(path, objects, false);
  const nlohmann::json j = nlohmann::json::parse(ReadText(path));
  for (const auto& o : j["objects"]) {
    EXPECT_FALSE(o.contains("observations"));
    EXPECT_FALSE(o.contains("score"));
    EXPECT_FALSE(o.contains("map_points"));
  }
  const auto back = ReadObjectFile(path);
  ASSERT_EQ(back.size(), 4u);
  for (size_t i = 0; i < 4; ++i) {
    EXPECT_EQ(back[i].center, objects[i].center);
    EXPECT_EQ(back[i].observations, 0);
    EXPECT_EQ(back[i].score, 0.0);
    EXPECT_TRUE(back[i].map_points.empty());
  }
  // An empty map is a valid empty list.
  WriteObjectFile(path, {}, true);
  EXPECT_TRUE(ReadObjectFile(path).empty());
}

TEST(ObjectFile, MinimalObjectTakesDefaults) {
  const std::string path = test::TempDir("obj") + "/min.json";
  WriteText(path, R"({"objects": [{"id": 3, "category": 41, "center": [1, 2, 3], "axes": [0.1, 0.2, 0.3],
                                   "rotation": [0, 0, 0, 2]}]})");
  const auto objects = ReadObjectFile(path);
  ASSERT_EQ(objects.size(), 1u);
  EXPECT_EQ(objects[0].id, 3);
  EXPECT_EQ(objects[0].category, 41);
  EXPECT_EQ(objects[0].shape, "ellipsoid");
  EXPECT_EQ(objects[0].center, Eigen::Vector3d(1, 2, 3));
  EXPECT_EQ(objects[0].rotation.w(), 1.0);  // normalised
  EXPECT_EQ(objects[0].observations, 0);
}

TEST(ObjectFile, MalformedObjectsNameFileAndIndex) {
  const std::string path = test::TempDir("obj") + "/bad.json";
  const std::string good = R"({"id": 1, "category": 41, "center": [0, 0, 0], "axes": [1, 1, 1], "rotation": [0, 0, 0, 1]})";
  struct Case {
    std::string object, mentions;
  };
  const Case cases[] = {
      {R"({"category": 41, "center": [0, 0, 0], "axes": [1, 1, 1], "rotation": [0, 0, 0, 1]})", "'id'"},
      {R"({"id": 2, "center": [0, 0, 0], "axes": [1, 1, 1], "rotation": [0, 0, 0, 1]})", "'category'"},
      {R"({"id": 2, "category": 41, "axes": [1, 1, 1], "rotation": [0, 0, 0, 1]})", "'center'"},
      {R"({"id": 2, "category": 41, "center": [0, 0, 0], "rotation": [0, 0, 0, 1]})", "'axes'"},
      {R"({"id": 2, "category": 41, "center": [0, 0, 0], "axes": [1, 1, 1]})", "'rotation'"},
      {R"({"id": "2", "category": 41, "center": [0, 0, 0], "axes": [1, 1, 1], "rotation": [0, 0, 0, 1]})", "id"},
      {R"({"id": 2.5, "category": 41, "center": [0, 0, 0], "axes": [1, 1, 1], "rotation": [0, 0, 0, 1]})", "id"},
      {R"({"id": 99999999999, "category": 41, "center": [0, 0, 0], "axes": [1, 1, 1], "rotation": [0, 0, 0, 1]})", "id"},
      {R"({"id": 2, "category": 80, "center": [0, 0, 0], "axes": [1, 1, 1], "rotation": [0, 0, 0, 1]})", "category"},
      {R"({"id": 2, "category": -1, "center": [0, 0, 0], "axes": [1, 1, 1], "rotation": [0, 0, 0, 1]})", "category"},
      {R"({"id": 2, "category": 41, "center": [0, null, 0], "axes": [1, 1, 1], "rotation": [0, 0, 0, 1]})", "center"},
      {R"({"id": 2, "category": 41, "center": [0, 0], "axes": [1, 1, 1], "rotation": [0, 0, 0, 1]})", "center"},
      {R"({"id": 2, "category": 41, "center": [0, 0, 0], "axes": [1, 0, 1], "rotation": [0, 0, 0, 1]})", "axes"},
      {R"({"id": 2, "category": 41, "center": [0, 0, 0], "axes": [1, -1, 1], "rotation": [0, 0, 0, 1]})", "axes"},
      {R"({"id": 2, "category": 41, "center": [0, 0, 0], "axes": [1, 1, 1], "rotation": [0, 0, 0, 0]})", "rotation"},
      {R"({"id": 2, "category": 41, "center": [0, 0, 0], "axes": [1, 1, 1], "rotation": [0, 0, 1]})", "rotation"},
      {R"({"id": 2, "category": 41, "shape": "cylinder", "center": [0, 0, 0], "axes": [1, 1, 1], "rotation": [0, 0, 0, 1]})", "shape"},
      {R"({"id": 2, "category": 41, "shape": 7, "center": [0, 0, 0], "axes": [1, 1, 1], "rotation": [0, 0, 0, 1]})", "shape"},
      {R"({"id": 2, "category": 41, "center": [0, 0, 0], "axes": [1, 1, 1], "rotation": [0, 0, 0, 1], "observations": "many"})", "observations"},
      {R"({"id": 2, "category": 41, "center": [0, 0, 0], "axes": [1, 1, 1], "rotation": [0, 0, 0, 1], "observations": -3})", "observations"},
      {R"({"id": 2, "category": 41, "center": [0, 0, 0], "axes": [1, 1, 1], "rotation": [0, 0, 0, 1], "score": null})", "score"},
      {R"({"id": 2, "category": 41, "center": [0, 0, 0], "axes": [1, 1, 1], "rotation": [0, 0, 0, 1], "map_points": [1, "x"]})", "map_points"},
      {R"({"id": 2, "category": 41, "center": [0, 0, 0], "axes": [1, 1, 1], "rotation": [0, 0, 0, 1], "map_points": 5})", "map_points"},
      {R"([1, 2, 3])", "object 1"},
  };
  for (const auto& c : cases) {
    WriteText(path, "{\"objects\": [" + good + ", " + c.object + "]}");
    const std::string msg = InputErrorOf([&] { ReadObjectFile(path); });
    EXPECT_TRUE(Contains(msg, path)) << c.object << " -> " << msg;
    EXPECT_TRUE(Contains(msg, "object 1")) << c.object << " -> " << msg;
    EXPECT_TRUE(Contains(msg, c.mentions)) << c.object << " -> " << msg;
  }
  const std::pair<std::string, std::string> files[] = {
      {"not json", "not valid JSON"},
      {"{\"objects\": [{\"id\": 1e999}]}", "not valid JSON"},
      {"[]", "objects"},
      {"{\"objects\": {}}", "objects"},
      {"{}", "objects"},
  };
  for (const auto& [text, mentions] : files) {
    WriteText(path, text);
    const std::string msg = InputErrorOf([&] { ReadObjectFile(path); });
    EXPECT_TRUE(Contains(msg, path)) << text << " -> " << msg;
    EXPECT_TRUE(Contains(msg, mentions)) << text << " -> " << msg;
  }
  const std::string missing = test::TempDir("obj") + "/missing.json";
  EXPECT_TRUE(Contains(InputErrorOf([&] { ReadObjectFile(missing); }), missing));
}

}  // namespace
}  // namespace voom

namespace voom {
namespace {

TEST(PoseAt, InterpolatesBetweenNeighboursWithinMaxDt) {
  const Rigid3 a(Eigen::Quaterniond::Identity(), Eigen::Vector3d(0, 0, 0));
  const Rigid3 b(Eigen::Quaterniond(Eigen::AngleAxisd(0.2, Eigen::Vector3d::UnitZ())), Eigen::Vector3d(1, 0, 0));
  const std::vector<StampedPose> trajectory = {{1.00, a}, {1.01, b}, {2.00, b}};
  const auto mid = PoseAt(trajectory, 1.0025, 0.02);
  ASSERT_TRUE(mid.has_value());
  EXPECT_NEAR(mid->translation().x(), 0.25, 1e-9);
  EXPECT_NEAR(Eigen::AngleAxisd(mid->rotation()).angle(), 0.05, 1e-9);
  EXPECT_NEAR(PoseAt(trajectory, 1.01, 0.02)->translation().x(), 1.0, 1e-12);  // exact stamp
  // Only one neighbour within max_dt: that pose. None: nothing.
  EXPECT_NEAR(PoseAt(trajectory, 1.99, 0.02)->translation().x(), 1.0, 1e-12);
  EXPECT_NEAR(PoseAt(trajectory, 0.99, 0.02)->translation().x(), 0.0, 1e-12);
  EXPECT_FALSE(PoseAt(trajectory, 1.5, 0.02).has_value());
  EXPECT_FALSE(PoseAt(trajectory, 2.5, 0.02).has_value());
  EXPECT_FALSE(PoseAt({}, 1.0, 0.02).has_value());
}

}  // namespace
}  // namespace voom
