// scene_gt.ply / scene_gt_seen.ply of `voom synth` against the generator's ray-cast depth,
// measured with voom compare's distances.
#include <algorithm>
#include <cmath>
#include <vector>

#include <gtest/gtest.h>

#include "support/test_support.h"
#include "voom/export/compare.h"
#include "voom/synth/generator.h"
#include "voom/synth/render.h"
#include "voom/synth/scene_mesh.h"

namespace voom::test {
namespace {

using namespace voom::synth;

double Quantile(std::vector<double> v, double q) {
  std::sort(v.begin(), v.end());
  return v[size_t(q * double(v.size() - 1))];
}

// Every pixel with depth in [min_z, max_z], back-projected to the world.
std::vector<Eigen::Vector3d> BackProject(const PinholeCamera& camera, const Rigid3& world_from_cam, const cv::Mat& depth,
                                         double min_z = 0, double max_z = 1e9) {
  std::vector<Eigen::Vector3d> points;
  for (int v = 0; v < depth.rows; ++v) {
    for (int u = 0; u < depth.cols; ++u) {
      const double z = depth.at<float>(v, u);
      if (!(z > 0) || z < min_z || z > max_z) continue;
      points.push_back(world_from_cam * Eigen::Vector3d((u - camera.cx) / camera.fx * z, (v - camera.cy) / camera.fy * z, z));
    }
  }
  return points;
}

class SceneGroundTruth : public ::testing::Test {
 protected:
  void SetUp() override {
    setup_ = BuildSynthSetup(Preset::kEasy, 4, 300, 160, 120);
    root_ = TempDir("scene_gt");
  }
  SynthSetup setup_;
  std::string root_;
};

TEST_F(SceneGroundTruth, MeshVerticesLieOnThePrimitives) {
  const SceneMesh mesh = BuildSceneMesh(setup_.scene, RoomBounds(), CoarseSceneMeshOptions());
  ASSERT_EQ(mesh.triangle_primitive.size(), mesh.triangles.size());
  std::vector<bool> covered(setup_.scene.primitives().size(), false);
  for (int p : mesh.triangle_primitive) covered[size_t(p)] = true;
  for (size_t p = 0; p < covered.size(); ++p) EXPECT_TRUE(covered[p]) << setup_.scene.primitives()[p].name;
  double worst = 0;
  for (size_t i = 0; i < mesh.vertices.size(); i += 5)
    worst = std::max(worst, setup_.scene.DistanceToSurface(mesh.vertices[i]));
  EXPECT_LT(worst, 1e-9);
}

TEST_F(SceneGroundTruth, RayCastDepthLiesOnSceneGt) {
  // scene_gt.ply (float vertices) read back as voom compare reads it.
  const SceneMesh mesh = BuildSceneMesh(setup_.scene, RoomBounds(), CoarseSceneMeshOptions());
  WriteSceneMeshPly(root_ + "/scene_gt.ply", mesh, "test");
  const Geometry gt = LoadGeometry(root_ + "/scene_gt.ply", SamplingOptions());
  ASSERT_TRUE(gt.is_mesh);
  RenderOptions render;
  render.threads = 2;
  for (int frame : {0, 150, 299}) {
    const Rigid3& world_from_cam = setup_.trajectory[size_t(frame)].world_from_cam;
    const RenderedFrame view = RenderFrame(setup_.scene, setup_.camera, world_from_cam, render);
    const std::vector<Eigen::Vector3d> points = BackProject(setup_.camera, world_from_cam, view.depth);
    ASSERT_GT(points.size(), 15000u);
    const std::vector<double> d = DistancesToSurface(points, gt);
    // Stated tolerance 0.1 mm: ellipsoid facets lie within 0.04 mm of the true surface
    // (128 x 64 UV spheres, largest semi-axis 12 cm), float vertices and depth add ~1e-6 m.
    EXPECT_LT(*std::max_element(d.begin(), d.end()), 1e-4) << "frame " << frame;
    EXPECT_LT(Quantile(d, 0.5), 1e-5) << "frame " << frame;
  }
}

TEST_F(SceneGroundTruth, SeenPartCoversWhatTheFramesSee) {
  const SceneMesh fine = BuildSceneMesh(setup_.scene, RoomBounds());
  SeenTriangles seen(fine, 0.3, 4.0);
  RenderOptions render;
  render.threads = 2;
  render.depth_noise.enabled = true;  // visibility follows the noise-free depth
  std::vector<Eigen::Vector3d> measured;
  for (int frame : {0, 100, 200}) {
    const Rigid3& world_from_cam = setup_.trajectory[size_t(frame)].world_from_cam;
    const RenderedFrame view = RenderFrame(setup_.scene, setup_.camera, world_from_cam, render);
    ASSERT_FALSE(view.true_depth.data == view.depth.data);
    seen.AddView(setup_.camera, world_from_cam, view.true_depth);
    const auto points = BackProject(setup_.camera, world_from_cam, view.true_depth, 0.3, 4.0);
    measured.insert(measured.end(), points.begin(), points.end());
  }
  const SceneMesh part = seen.SeenPart();
  ASSERT_EQ(part.triangles.size(), seen.NumSeen());
  EXPECT_GT(part.triangles.size(), fine.triangles.size() / 50);
  EXPECT_LT(part.triangles.size(), fine.triangles.size() / 2);
  WriteSceneMeshPly(root_ + "/seen.ply", part, "test");
  const Geometry seen_gt = LoadGeometry(root_ + "/seen.ply", SamplingOptions());
  // Every depth point of the views is on the seen part: within 0.1 mm, but for points on a
  // triangle whose centroid fell on an occluded pixel (silhouettes): stated bound 1% of the
  // points beyond 0.1 mm, none beyond one 2 cm cell.
  const std::vector<double> d = DistancesToSurface(measured, seen_gt);
  EXPECT_LT(Quantile(d, 0.99), 1e-4);
  EXPECT_LT(*std::max_element(d.begin(), d.end()), 0.03);
  // And the seen part is what the views see: its area samples are near the depth points.
  Geometry cloud;
  cloud.path = "views";
  cloud.points = measured;
  const std::vector<double> back = DistancesToSurface(seen_gt.points, cloud);
  // At 160 x 120 the depth points on the far walls are up to ~4 cm apart, hence 5 cm.
  const double near = double(std::count_if(back.begin(), back.end(), [](double x) { return x < 0.05; })) / back.size();
  EXPECT_GT(near, 0.99);
}

}  // namespace
}  // namespace voom::test
