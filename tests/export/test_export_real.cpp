// Real data: every frame of tum_fr1_rpy_0_150 as a keyframe at its ground-truth pose,
// all five products at default settings. Prints the per-product timing figures.
#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <filesystem>

#include <gtest/gtest.h>

#include "support/test_support.h"
#include "voom/core/config.h"
#include "voom/export/export.h"
#include "voom/export/readback.h"
#include "voom/io/trajectory.h"
#include "voom/io/tum_sequence.h"

namespace voom::test {
namespace {

namespace fs = std::filesystem;

// Ground truth at time t: slerp/lerp between the bracketing motion-capture poses
// (100 Hz, so frames fall at most 5 ms from a sample), clamped at the ends.
Rigid3 InterpolatePose(const std::vector<StampedPose>& gt, double t) {
  const auto it = std::lower_bound(gt.begin(), gt.end(), t,
                                   [](const StampedPose& p, double time) { return p.timestamp < time; });
  if (it == gt.begin()) return gt.front().world_from_cam;
  if (it == gt.end()) return gt.back().world_from_cam;
  const StampedPose& b = *it;
  const StampedPose& a = *(it - 1);
  return Rigid3::Interpolate(a.world_from_cam, b.world_from_cam, (t - a.timestamp) / (b.timestamp - a.timestamp));
}

TEST(ExportRealData, AllProductsOnEveryFrameOfFr1Rpy) {
  VOOM_REQUIRE_DATA("tum_fr1_rpy_0_150");
  const std::string dir = DataPath("tum_fr1_rpy_0_150");
  const SystemConfig config = SystemConfig::Load(dir + "/camera.yaml");
  const TumSequence sequence = TumSequence::Open(dir);
  const auto gt = ReadTumTrajectory(sequence.GroundTruthPath());
  ASSERT_EQ(sequence.size(), 150u);
  MapData map;
  map.camera = config.camera;
  map.depth_map_factor = config.depth_map_factor;
  map.sequence_dir = dir;
  for (size_t i = 0; i < sequence.size(); ++i) {
    KeyframeData keyframe;
    keyframe.id = int64_t(i);
    keyframe.timestamp = sequence.entry(i).rgb_time;
    keyframe.world_from_cam = InterpolatePose(gt, keyframe.timestamp);
    keyframe.rgb_path = sequence.entry(i).rgb_path;
    keyframe.depth_path = sequence.entry(i).depth_path;
    map.keyframes.push_back(keyframe);
  }
  // A few map points and an object so the sparse and ellipsoid products are not empty.
  for (size_t i = 0; i < 150; ++i) {
    MapPointData point;
    point.id = int64_t(i);
    point.position = map.keyframes[i].world_from_cam * Eigen::Vector3d(0, 0, 1.5);
    map.points.push_back(point);
  }
  ObjectData monitor;
  monitor.id = 1;
  monitor.category = 62;
  monitor.center = map.keyframes[0].world_from_cam * Eigen::Vector3d(0, 0, 1.2);
  monitor.axes = Eigen::Vector3d(0.25, 0.2, 0.05);
  map.objects.push_back(monitor);
  const std::string out = TempDir("real");
  SaveMapFile(out + "/map.voom", map);  // kept for `voom export` timing runs by hand

  ExportOptions options;
  options.show_progress = false;
  options.threads = 1;  // the test machine is shared: see ExportOptions::threads
  // VOOM_EXPORT_REAL_WHAT=tsdf (say) times one product by hand.
  const char* what = std::getenv("VOOM_EXPORT_REAL_WHAT");
  const auto products = what ? ParseExportProducts(what) : AllExportProducts();
  const auto reports = ExportMap(map, dir, out, products, options);
  double total = 0;
  for (const ProductReport& r : reports) {
    total += r.seconds;
    std::printf("[ figures ] %-10s %6.2f s (cpu %6.2f s)  %s\n", ExportProductName(r.product), r.seconds,
                r.cpu_seconds, r.summary.c_str());
  }
  std::printf("[ figures ] total      %6.2f s\n", total);
  if (test::TimingAssertsEnabled()) { EXPECT_LT(total, 60.0); }
  if (what) return;

  // Outputs are non-empty and lie in the room around the trajectory (an office: a few
  // metres across; a 4 m reading at the image corner is 5 m from the camera). A wrong
  // pose convention would throw points tens of metres away.
  Eigen::AlignedBox3d path;
  for (const auto& k : map.keyframes) path.extend(k.world_from_cam.translation());
  const auto inside = [&](const Eigen::Vector3d& p) {
    return (p - path.center()).cwiseAbs().maxCoeff() < 5.2 + path.sizes().maxCoeff();
  };
  const CloudData dense = ReadPointCloudFile(out + "/dense.pcd");
  EXPECT_GT(dense.points.size(), 100000u);
  size_t in = 0;
  for (const auto& p : dense.points) in += inside(p.cast<double>());
  EXPECT_EQ(in, dense.points.size());
  const TriangleMeshData mesh = ReadTriangleMeshFile(out + "/tsdf_mesh.ply");
  EXPECT_GT(mesh.triangles.size(), 100000u);
  const OctreeFile tree(out + "/octomap.bt");
  EXPECT_GT(tree.OccupiedLeaves().size(), 5000u);
  // The camera path is free space.
  size_t free = 0;
  for (const auto& k : map.keyframes) {
    const auto occ = tree.Occupancy(k.world_from_cam.translation());
    free += occ && *occ < 0.5;
  }
  EXPECT_GT(free, 140u);
}

}  // namespace
}  // namespace voom::test
