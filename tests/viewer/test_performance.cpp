// End-to-end timing of `voom render` on a map of the size issue 6 names (100k points,
// 50 ellipsoids, 1280x960). The target is < 2 s from process start to PNG on an idle
// machine; the assertion here is looser because the test suite shares its cores.
#include <chrono>
#include <cmath>
#include <random>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>

#include "support/test_support.h"
#include "voom/map/map_data.h"

namespace voom {
namespace {

MapData LargeMap() {
  MapData map;
  map.camera.fx = map.camera.fy = 525;
  map.camera.cx = 319.5;
  map.camera.cy = 239.5;
  map.camera.width = 640;
  map.camera.height = 480;
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  std::normal_distribution<double> noise(0.0, 0.01);
  // Points on the walls and floor of a 6 x 2.5 x 5 m room (y down), plus 1% far outliers.
  map.points.resize(100000);
  for (size_t i = 0; i < map.points.size(); ++i) {
    MapPointData& p = map.points[i];
    p.id = static_cast<int64_t>(i);
    const double a = unit(rng), b = unit(rng);
    switch (i % 5) {
      case 0: p.position = {-3 + 6 * a, 1.25 + noise(rng), 5 * b}; break;
      case 1: p.position = {-3 + noise(rng), -1.25 + 2.5 * a, 5 * b}; break;
      case 2: p.position = {3 + noise(rng), -1.25 + 2.5 * a, 5 * b}; break;
      default: p.position = {-3 + 6 * a, -1.25 + 2.5 * b, 5 + noise(rng)}; break;
    }
    if (i % 100 == 0) p.position *= 20.0;
    p.color = {static_cast<uint8_t>(255 * a), static_cast<uint8_t>(255 * b), 128};
  }
  for (int k = 0; k < 50; ++k) {
    ObjectData o;
    o.id = k;
    o.category = (k * 7) % 80;
    o.center = {-2.5 + 5.0 * unit(rng), 0.5 + 0.6 * unit(rng), 0.5 + 4.0 * unit(rng)};
    o.axes = {0.1 + 0.2 * unit(rng), 0.1 + 0.2 * unit(rng), 0.1 + 0.2 * unit(rng)};
    o.rotation = Eigen::Quaterniond(Eigen::AngleAxisd(6.28 * unit(rng), Eigen::Vector3d::UnitY()));
    map.objects.push_back(o);
  }
  for (int k = 0; k < 200; ++k) {
    KeyframeData kf;
    kf.id = k;
    kf.timestamp = 0.1 * k;
    const double t = 0.03 * k;
    kf.world_from_cam = Rigid3(Eigen::Quaterniond(Eigen::AngleAxisd(0.5 * std::sin(t), Eigen::Vector3d::UnitY())),
                               Eigen::Vector3d(1.5 * std::sin(t), -0.2, 1.0 + 0.5 * std::cos(t)));
    map.keyframes.push_back(kf);
  }
  return map;
}

TEST(RenderPerformance, LargeMapEndToEnd) {
  const std::string dir = test::TempDir("perf");
  const std::string map_path = dir + "/large.voom";
  SaveMapFile(map_path, LargeMap());
  const auto start = std::chrono::steady_clock::now();
  const auto r = test::RunVoom("render --map " + map_path + " --out " + dir + "/large.png --width 1280 --height 960");
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  ASSERT_EQ(r.exit_code, 0) << r.output;
  std::printf("voom render, 100k points + 50 ellipsoids, 1280x960: %.2f s end to end\n%s", seconds, r.output.c_str());
  const cv::Mat image = cv::imread(dir + "/large.png");
  EXPECT_EQ(image.cols, 1280);
  EXPECT_EQ(image.rows, 960);
  // 2 s on an idle machine; allow for a loaded CI box but catch order-of-magnitude slips.
  if (test::TimingAssertsEnabled()) { EXPECT_LT(seconds, 8.0); }
}

}  // namespace
}  // namespace voom
