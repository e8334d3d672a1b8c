// Golden outputs (tests/golden/export/, small fixed scene), the comparison helper itself,
// and the `voom export` command line.
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <random>

#include <gtest/gtest.h>

#include "export/geometry_compare.h"
#include "voom/export/compare.h"
#include "export/synthetic_room.h"
#include "support/test_support.h"
#include "voom/export/export.h"
#include "voom/export/readback.h"

namespace voom::test {
namespace {

namespace fs = std::filesystem;

TEST(GeometryCompare, NearestNeighbourIsExact) {
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(-1, 1);
  std::vector<Eigen::Vector3d> points(500);
  for (auto& p : points) p = {u(rng), 0.3 * u(rng), 2 * u(rng)};
  const NearestNeighbourIndex nn(points);
  for (int i = 0; i < 200; ++i) {
    const Eigen::Vector3d q(3 * u(rng), 3 * u(rng), 3 * u(rng));
    double brute = 1e9;
    for (const auto& p : points) brute = std::min(brute, (p - q).norm());
    // The KD-tree searches in float; the distance is recomputed in double from the
    // neighbour found, so only a near-tie could pick another point.
    ASSERT_NEAR(nn.Distance(q), brute, 1e-6);
  }
  EXPECT_TRUE(std::isinf(NearestNeighbourIndex({}).Distance({0, 0, 0})));
}

TEST(GeometryCompare, ReportsWhatDiffers) {
  std::vector<Eigen::Vector3d> a;
  for (int i = 0; i < 40; ++i) {
    for (int j = 0; j < 40; ++j) a.emplace_back(0.01 * i, 0.01 * j, 0);
  }
  GeometryTolerance tol;
  const GeometryComparison same = ComparePointSets(a, a, tol);
  EXPECT_TRUE(same.ok) << same.report;
  EXPECT_EQ(same.chamfer, 0.0);
  EXPECT_EQ(same.hausdorff, 0.0);

  std::vector<Eigen::Vector3d> shifted = a;
  for (auto& p : shifted) p.z() += 0.005;
  const GeometryComparison moved = ComparePointSets(shifted, a, tol);
  EXPECT_FALSE(moved.ok);
  EXPECT_NEAR(moved.chamfer, 0.005, 1e-12);
  EXPECT_NEAR(moved.hausdorff, 0.005, 1e-12);
  EXPECT_NE(moved.report.find("chamfer distance"), std::string::npos) << moved.report;

  std::vector<Eigen::Vector3d> outlier = a;
  outlier.emplace_back(0.2, 0.2, 0.5);  // one stray point: Hausdorff and bbox, not Chamfer
  const GeometryComparison stray = ComparePointSets(outlier, a, tol);
  EXPECT_FALSE(stray.ok);
  EXPECT_LT(stray.chamfer, tol.chamfer);
  EXPECT_NEAR(stray.hausdorff, 0.5, 1e-9);
  EXPECT_NE(stray.report.find("hausdorff distance"), std::string::npos);
  EXPECT_NE(stray.report.find("bounding box"), std::string::npos);

  const std::vector<Eigen::Vector3d> half(a.begin(), a.begin() + 800);
  const GeometryComparison fewer = ComparePointSets(half, a, tol);
  EXPECT_FALSE(fewer.ok);
  EXPECT_NE(fewer.report.find("point count"), std::string::npos);
}

// The golden scene: 3 keyframes at 160 x 120 and coarse settings, so every golden file
// stays small. VOOM_UPDATE_GOLDEN=1 rewrites them (review the diff of the report).
TEST(ExportGolden, MatchesGoldenOutputs) {
  const std::string root = TempDir("golden");
  const SyntheticRoom room;
  const MapData map = BuildSyntheticMap(room, SyntheticCamera(160, 120), SyntheticKeyframePoses(3),
                                        root + "/sequence");
  ExportOptions options;
  options.dense_voxel = 0.04;
  options.octomap_resolution = 0.1;
  options.tsdf_voxel = 0.08;
  options.tsdf_sdf_trunc = 0.24;
  options.ellipsoid_slices = 12;
  options.ellipsoid_stacks = 6;
  options.show_progress = false;
  ExportMap(map, map.sequence_dir, root + "/out", AllExportProducts(), options);

  const fs::path golden = fs::path(SourceDir()) / "tests/golden/export";
  const std::vector<std::string> files = {"sparse.ply", "dense.pcd", "ellipsoids.ply", "tsdf_mesh.ply",
                                          "octomap.bt"};
  const char* update = std::getenv("VOOM_UPDATE_GOLDEN");
  if (update && std::string(update) == "1") {
    fs::create_directories(golden);
    for (const auto& f : files) fs::copy_file(root + "/out/" + f, golden / f, fs::copy_options::overwrite_existing);
    GTEST_SKIP() << "golden files rewritten in " << golden;
  }
  for (const auto& f : files) {
    ASSERT_TRUE(fs::exists(golden / f)) << (golden / f) << " missing; run with VOOM_UPDATE_GOLDEN=1";
    EXPECT_LT(fs::file_size(golden / f), 200u * 1024u) << f;
  }
  const auto out = [&](const std::string& f) { return root + "/out/" + f; };
  const auto gold = [&](const std::string& f) { return (golden / f).string(); };

  GeometryTolerance exact;  // written from the same inputs: only float rounding may differ
  exact.count_relative = 0;
  exact.bbox = 1e-6;
  exact.chamfer = 1e-6;
  exact.hausdorff = 1e-6;
  exact.triangles_relative = 0;
  auto c = CompareGeometryFiles(out("sparse.ply"), gold("sparse.ply"), false, exact);
  EXPECT_TRUE(c.ok) << c.report;
  c = CompareGeometryFiles(out("ellipsoids.ply"), gold("ellipsoids.ply"), true, exact);
  EXPECT_TRUE(c.ok) << c.report;

  // Fused products: a changed library version may reorder or shift a few voxels.
  GeometryTolerance fused;
  fused.count_relative = 0.01;
  fused.bbox = 0.04;
  fused.chamfer = 0.001;
  fused.hausdorff = 0.05;
  c = CompareGeometryFiles(out("dense.pcd"), gold("dense.pcd"), false, fused);
  EXPECT_TRUE(c.ok) << c.report;
  fused.triangles_relative = 0.01;
  c = CompareGeometryFiles(out("tsdf_mesh.ply"), gold("tsdf_mesh.ply"), true, fused);
  EXPECT_TRUE(c.ok) << c.report;

  const auto centers = [](const std::string& path) {
    std::vector<Eigen::Vector3d> points;
    for (const auto& leaf : OctreeFile(path).OccupiedLeaves()) points.push_back(leaf.center);
    return points;
  };
  GeometryTolerance voxels;  // leaf centres sit on the 0.1 m grid: equal or a voxel apart
  voxels.count_relative = 0.01;
  voxels.bbox = 0.1001;
  voxels.chamfer = 0.002;
  voxels.hausdorff = 0.1001;
  c = ComparePointSets(centers(out("octomap.bt")), centers(gold("octomap.bt")), voxels);
  EXPECT_TRUE(c.ok) << "octomap.bt occupied leaves:\n" << c.report;
}

class ExportCli : public ::testing::Test {
 protected:
  void SetUp() override {
    root_ = TempDir("cli");
    map_ = BuildSyntheticMap(SyntheticRoom(), SyntheticCamera(160, 120), SyntheticKeyframePoses(2),
                             root_ + "/sequence");
    SaveMapFile(root_ + "/map.voom", map_);
  }
  std::string root_;
  MapData map_;
};

TEST_F(ExportCli, ExportsTheChosenProductsAndPrintsTimings) {
  const auto r = RunVoom("export --map " + root_ + "/map.voom --out " + root_ + "/out --what sparse,ellipsoids,octomap --quiet");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  for (const char* f : {"sparse.pcd", "sparse.ply", "ellipsoids.ply", "ellipsoids.obj", "ellipsoids.mtl",
                        "octomap.bt", "octomap_color.ot"}) {
    EXPECT_TRUE(fs::exists(root_ + "/out/" + f)) << f;
  }
  EXPECT_FALSE(fs::exists(root_ + "/out/dense.pcd"));
  EXPECT_NE(r.output.find("sparse"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("total"), std::string::npos) << r.output;
  EXPECT_EQ(ReadPointCloudFile(root_ + "/out/sparse.pcd").points.size(), map_.points.size());
  // OctoMap's own tools read both files too (octomap-tools is a dependency; its
  // compare_octrees only takes .ot files, convert_octree reads .bt and .ot).
  if (fs::exists("/usr/bin/convert_octree")) {
    for (const char* f : {"octomap.bt", "octomap_color.ot"}) {
      const auto conv = RunCommand("/usr/bin/convert_octree " + root_ + "/out/" + f + " " + root_ + "/converted_" + f +
                                   (std::string(f) == "octomap.bt" ? ".ot" : ".bt"));
      EXPECT_EQ(conv.exit_code, 0) << conv.output;
      EXPECT_NE(conv.output.find("Finished writing"), std::string::npos) << f << ": " << conv.output;
      EXPECT_EQ(conv.output.find("ERROR"), std::string::npos) << f << ": " << conv.output;
    }
  }
}

TEST_F(ExportCli, SequenceOverrideAndCleanErrors) {
  // The map's own sequence folder moved: --sequence points at the new place.
  fs::rename(root_ + "/sequence", root_ + "/moved");
  auto r = RunVoom("export --map " + root_ + "/map.voom --out " + root_ + "/out --what dense --quiet");
  EXPECT_EQ(r.exit_code, 1) << r.output;
  EXPECT_NE(r.output.find(root_ + "/sequence"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("--sequence"), std::string::npos) << r.output;
  r = RunVoom("export --map " + root_ + "/map.voom --sequence " + root_ + "/moved --out " + root_ +
              "/out --what dense --quiet");
  EXPECT_EQ(r.exit_code, 0) << r.output;
  EXPECT_GT(ReadPointCloudFile(root_ + "/out/dense.pcd").points.size(), 1000u);

  fs::remove(root_ + "/moved/" + map_.keyframes[1].rgb_path);
  r = RunVoom("export --map " + root_ + "/map.voom --sequence " + root_ + "/moved --out " + root_ +
              "/out2 --what tsdf --quiet");
  EXPECT_EQ(r.exit_code, 1) << r.output;
  EXPECT_NE(r.output.find(map_.keyframes[1].rgb_path), std::string::npos) << r.output;
  EXPECT_FALSE(fs::exists(root_ + "/out2/tsdf_mesh.ply"));

  r = RunVoom("export --map " + root_ + "/map.voom --out " + root_ + "/out --what sparse,mesh");
  EXPECT_EQ(r.exit_code, 1) << r.output;
  EXPECT_NE(r.output.find("unknown product 'mesh'"), std::string::npos) << r.output;
  r = RunVoom("export --map " + root_ + "/map.voom --out " + root_ + "/out --voxel -1");
  EXPECT_EQ(r.exit_code, 1) << r.output;
  EXPECT_NE(r.output.find("--voxel"), std::string::npos) << r.output;

  // A map whose camera is out of range (INT_MAX x INT_MAX overflowed in the depth back-projection):
  // one message naming the map file and the key, nothing written.
  MapData huge = map_;
  huge.camera.width = huge.camera.height = 2147483647;
  SaveMapFile(root_ + "/huge.voom", huge);
  r = RunVoom("export --map " + root_ + "/huge.voom --out " + root_ + "/out3 --what sparse --quiet");
  EXPECT_EQ(r.exit_code, 1) << r.output;
  EXPECT_NE(r.output.find(root_ + "/huge.voom"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("Camera.width"), std::string::npos) << r.output;
  EXPECT_FALSE(fs::exists(root_ + "/out3/sparse.ply"));
}

}  // namespace
}  // namespace voom::test
