// Export products against the ground truth of a rendered scene (tests/export/synthetic_room.h):
// every file is read back with the library that wrote it and checked for geometry.
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <sstream>

#include <gtest/gtest.h>

#include "export/geometry_compare.h"
#include "export/synthetic_room.h"
#include "support/test_support.h"
#include "voom/core/error.h"
#include "voom/export/compare.h"
#include "voom/export/ellipsoid_mesh.h"
#include "voom/export/export.h"
#include "voom/export/keyframe_depth.h"
#include "voom/export/readback.h"

namespace voom::test {
namespace {

namespace fs = std::filesystem;

double Quantile(std::vector<double> values, double q) {
  if (values.empty()) return std::nan("");
  const size_t k = std::min(values.size() - 1, size_t(q * double(values.size() - 1) + 0.5));
  std::nth_element(values.begin(), values.begin() + k, values.end());
  return values[k];
}

// One rendering and one export at default settings (plus labels) for the whole suite:
// rendering and TSDF fusion are the slow parts.
class ExportSynthetic : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    root_ = new std::string(TempDir("export_synthetic_suite"));
    room_ = new SyntheticRoom();
    frames_ = new std::vector<SyntheticFrame>();
    map_ = new MapData(BuildSyntheticMap(*room_, SyntheticCamera(), SyntheticKeyframePoses(5),
                                         *root_ + "/sequence", frames_));
    ExportOptions options;
    options.label_objects = true;
    options.show_progress = false;
    reports_ = new std::vector<ProductReport>(
        ExportMap(*map_, map_->sequence_dir, *root_ + "/out", AllExportProducts(), options));
  }
  static void TearDownTestSuite() {
    delete root_;
    delete room_;
    delete frames_;
    delete map_;
    delete reports_;
  }
  static std::string Out(const std::string& name) { return *root_ + "/out/" + name; }
  // Ground-truth surface samples seen by the keyframes within the default depth range.
  static std::vector<Eigen::Vector3d> SurfaceSamples() {
    std::vector<Eigen::Vector3d> samples;
    for (const SyntheticFrame& f : *frames_) {
      for (const Eigen::Vector3d& p : f.surface_points) {
        const double z = (f.world_from_cam.Inverse() * p).z();
        if (z >= 0.3 && z <= 4.0) samples.push_back(p);
      }
    }
    return samples;
  }

  static std::string* root_;
  static SyntheticRoom* room_;
  static std::vector<SyntheticFrame>* frames_;
  static MapData* map_;
  static std::vector<ProductReport>* reports_;
};
std::string* ExportSynthetic::root_ = nullptr;
SyntheticRoom* ExportSynthetic::room_ = nullptr;
std::vector<SyntheticFrame>* ExportSynthetic::frames_ = nullptr;
MapData* ExportSynthetic::map_ = nullptr;
std::vector<ProductReport>* ExportSynthetic::reports_ = nullptr;

TEST_F(ExportSynthetic, WritesEveryProductAndNoTemporaryFile) {
  ASSERT_EQ(reports_->size(), 5u);
  std::set<std::string> names;
  for (const auto& entry : fs::directory_iterator(*root_ + "/out")) {
    names.insert(entry.path().filename().string());
  }
  const std::set<std::string> expected = {"sparse.pcd", "sparse.ply", "dense.pcd", "dense.ply",
                                          "octomap.bt", "octomap_color.ot", "ellipsoids.ply",
                                          "ellipsoids.obj", "ellipsoids.mtl", "tsdf_mesh.ply"};
  EXPECT_EQ(names, expected);  // in particular no ".<name>.tmp..." left behind
  for (const ProductReport& r : *reports_) {
    EXPECT_GE(r.seconds, 0.0);
    EXPECT_FALSE(r.summary.empty());
  }
}

TEST_F(ExportSynthetic, SparseCloudHoldsTheMapPointsWithTheirColours) {
  for (const char* name : {"sparse.pcd", "sparse.ply"}) {
    const CloudData cloud = ReadPointCloudFile(Out(name));
    ASSERT_EQ(cloud.points.size(), map_->points.size()) << name;
    ASSERT_EQ(cloud.colors.size(), map_->points.size()) << name;
    for (size_t i = 0; i < cloud.points.size(); ++i) {
      EXPECT_LT((cloud.points[i].cast<double>() - map_->points[i].position).norm(), 1e-6) << name << " " << i;
      EXPECT_EQ(cloud.colors[i], map_->points[i].color) << name << " " << i;
    }
  }
}

TEST_F(ExportSynthetic, DenseCloudLiesOnTheSurfacesWithTheRightColours) {
  for (const char* name : {"dense.pcd", "dense.ply"}) {
    const CloudData cloud = ReadPointCloudFile(Out(name));
    ASSERT_GT(cloud.points.size(), 20000u) << name;
    ASSERT_EQ(cloud.colors.size(), cloud.points.size());
    std::vector<double> distance, color_error;
    for (size_t i = 0; i < cloud.points.size(); ++i) {
      const Eigen::Vector3d p = cloud.points[i].cast<double>();
      distance.push_back(room_->DistanceToSurface(p));
      const auto truth = room_->ColorAt(p, room_->DistanceToEllipsoid(p) < 0.02);
      double e = 0;
      for (int c = 0; c < 3; ++c) e = std::max(e, std::abs(double(truth[c]) - cloud.colors[i][c]));
      color_error.push_back(e);
    }
    // Exact depth (0.2 mm steps): a wrong undistortion bends the side walls by
    // centimetres at the image borders, which the 95th percentile sees.
    EXPECT_LT(Quantile(distance, 0.5), 0.002) << name;
    EXPECT_LT(Quantile(distance, 0.95), 0.006) << name;
    // Voxels straddling a checker edge mix two colours; most do not. A BGR/RGB swap
    // puts the median error above 100.
    EXPECT_LT(Quantile(color_error, 0.5), 3.0) << name;
  }
}

TEST_F(ExportSynthetic, DenseCloudCoversWhatTheKeyframesSaw) {
  const CloudData cloud = ReadPointCloudFile(Out("dense.pcd"));
  std::vector<Eigen::Vector3d> points;
  for (const auto& p : cloud.points) points.push_back(p.cast<double>());
  const NearestNeighbourIndex nn(points);
  size_t covered = 0;
  const auto samples = SurfaceSamples();
  for (const Eigen::Vector3d& s : samples) covered += nn.Distance(s) < 0.02;
  EXPECT_GT(double(covered) / samples.size(), 0.98);
}

TEST_F(ExportSynthetic, DenseLabelsMarkTheObjectPoints) {
  const CloudData cloud = ReadPointCloudFile(Out("dense.ply"));
  ASSERT_EQ(cloud.labels.size(), cloud.points.size());
  size_t near_object = 0, near_object_labelled = 0, labelled = 0;
  for (size_t i = 0; i < cloud.points.size(); ++i) {
    const Eigen::Vector3d p = cloud.points[i].cast<double>();
    const uint32_t label = cloud.labels[i];
    EXPECT_TRUE(label == 0 || label == 1) << "label " << label << " at " << p.transpose();
    if (label == 1) {
      ++labelled;
      EXPECT_LT(room_->DistanceToEllipsoid(p), 0.03);
    }
    if (room_->DistanceToEllipsoid(p) < 0.005) {
      ++near_object;
      near_object_labelled += label == 1;
    }
  }
  EXPECT_GT(near_object, 500u);
  EXPECT_GE(double(near_object_labelled) / near_object, 0.99);
  // Labels are not handed out to the walls behind the object.
  EXPECT_LT(labelled, size_t(1.2 * near_object) + 50);
}

TEST_F(ExportSynthetic, OctomapOccupiedVoxelsCoverTheSurfacesAndTheCameraPathIsFree) {
  for (const char* name : {"octomap.bt", "octomap_color.ot"}) {
    const OctreeFile tree(Out(name));
    EXPECT_EQ(tree.tree_type(), std::string(name) == "octomap.bt" ? "OcTree" : "ColorOcTree");
    EXPECT_DOUBLE_EQ(tree.resolution(), 0.05);
    const auto occupied = tree.OccupiedLeaves();
    ASSERT_GT(occupied.size(), 1000u);
    // Every occupied voxel holds a surface: its centre is within half a voxel diagonal
    // (plus the depth quantisation) of the scene.
    size_t on_surface = 0;
    for (const auto& leaf : occupied) {
      on_surface += room_->DistanceToSurface(leaf.center) < 0.5 * std::sqrt(3.0) * leaf.size + 0.002;
    }
    EXPECT_GT(double(on_surface) / occupied.size(), 0.995) << name;
    // The surfaces are covered: a surface point's voxel (or a face neighbour, for a point
    // on a voxel boundary) is occupied.
    const auto samples = SurfaceSamples();
    size_t covered = 0;
    for (const Eigen::Vector3d& s : samples) {
      bool hit = false;
      for (const Eigen::Vector3d& offset :
           {Eigen::Vector3d::Zero().eval(), Eigen::Vector3d(0.01, 0, 0), Eigen::Vector3d(-0.01, 0, 0),
            Eigen::Vector3d(0, 0.01, 0), Eigen::Vector3d(0, -0.01, 0), Eigen::Vector3d(0, 0, 0.01),
            Eigen::Vector3d(0, 0, -0.01)}) {
        const auto occ = tree.Occupancy(s + offset);
        hit |= occ && *occ > 0.5;
      }
      covered += hit;
    }
    EXPECT_GT(double(covered) / samples.size(), 0.98) << name;
    // Free space: every keyframe's own position (rays start there), and the path
    // between keyframes carried 0.5 m ahead into what the cameras saw.
    for (size_t k = 0; k < map_->keyframes.size(); ++k) {
      const Eigen::Vector3d origin = map_->keyframes[k].world_from_cam.translation();
      const auto occ = tree.Occupancy(origin);
      ASSERT_TRUE(occ.has_value()) << name << " keyframe " << k << " position unknown";
      EXPECT_LT(*occ, 0.5) << name << " keyframe " << k;
      if (k + 1 == map_->keyframes.size()) continue;
      for (double s : {0.25, 0.5, 0.75}) {
        const Eigen::Vector3d p = Rigid3::Interpolate(map_->keyframes[k].world_from_cam,
                                                      map_->keyframes[k + 1].world_from_cam, s) *
                                  Eigen::Vector3d(0, 0, 0.5);
        const auto ahead = tree.Occupancy(p);
        ASSERT_TRUE(ahead.has_value()) << name << " path point " << p.transpose() << " unknown";
        EXPECT_LT(*ahead, 0.5) << name << " path point " << p.transpose();
      }
    }
    EXPECT_GT(tree.NumFreeLeaves(), occupied.size());
  }
}

TEST_F(ExportSynthetic, ColorOctomapCarriesSceneColours) {
  const OctreeFile tree(Out("octomap_color.ot"));
  std::vector<double> red_minus_blue_on_object;
  for (const auto& leaf : tree.OccupiedLeaves()) {
    if (room_->DistanceToEllipsoid(leaf.center) < 0.01 && room_->DistanceToSurface(leaf.center) ==
                                                                 room_->DistanceToEllipsoid(leaf.center)) {
      red_minus_blue_on_object.push_back(double(leaf.color[0]) - double(leaf.color[2]));
    }
  }
  ASSERT_GT(red_minus_blue_on_object.size(), 20u);
  // The object is red (230, 50, 30) or its dark checker (126, 27, 16).
  EXPECT_GT(Quantile(red_minus_blue_on_object, 0.5), 80.0);
}

TEST(EllipsoidMesh, VerticesSatisfyTheQuadricAndTheMeshIsClosed) {
  const Eigen::Vector3d center(0.3, -1.2, 2.5), axes(0.05, 0.4, 0.13);
  const Eigen::Quaterniond rotation(Eigen::AngleAxisd(2.1, Eigen::Vector3d(-1, 0.4, 2).normalized()));
  for (const auto& [slices, stacks] : std::vector<std::pair<int, int>>{{3, 2}, {8, 5}, {32, 16}}) {
    const TriangleMeshData mesh = MakeEllipsoidMesh(center, axes, rotation, slices, stacks);
    ASSERT_EQ(mesh.vertices.size(), size_t(2 + (stacks - 1) * slices));
    ASSERT_EQ(mesh.triangles.size(), size_t(2 * slices * (stacks - 1)));
    const Eigen::Matrix3d r_t = rotation.toRotationMatrix().transpose();
    for (size_t i = 0; i < mesh.vertices.size(); ++i) {
      const Eigen::Vector3d s = (r_t * (mesh.vertices[i] - center)).cwiseQuotient(axes);
      EXPECT_NEAR(s.squaredNorm(), 1.0, 1e-12);
      // The normal is the quadric's gradient direction.
      const Eigen::Vector3d gradient = rotation * (r_t * (mesh.vertices[i] - center)).cwiseQuotient(axes.cwiseProduct(axes));
      EXPECT_NEAR(mesh.normals[i].dot(gradient.normalized()), 1.0, 1e-9);
    }
    // Closed 2-manifold: every undirected edge in exactly two triangles, once each way.
    std::map<std::pair<int, int>, int> directed;
    double volume = 0;
    for (const Eigen::Vector3i& t : mesh.triangles) {
      for (int e = 0; e < 3; ++e) directed[{t[e], t[(e + 1) % 3]}]++;
      volume += (mesh.vertices[t[0]] - center).dot((mesh.vertices[t[1]] - center).cross(mesh.vertices[t[2]] - center)) / 6;
    }
    for (const auto& [edge, count] : directed) {
      EXPECT_EQ(count, 1);
      EXPECT_EQ(directed.count({edge.second, edge.first}), 1u) << "open edge " << edge.first << "-" << edge.second;
    }
    EXPECT_EQ(int(mesh.vertices.size()) - int(directed.size() / 2) + int(mesh.triangles.size()), 2);
    // Outward winding: positive signed volume, approaching 4/3 pi abc as the mesh refines.
    const double exact = 4.0 / 3.0 * M_PI * axes.prod();
    EXPECT_GT(volume, 0.0);
    EXPECT_LE(volume, exact * (1 + 1e-9));
    if (slices == 32) {
      EXPECT_GT(volume, 0.95 * exact);
    }
  }
}

TEST_F(ExportSynthetic, EllipsoidFilesHoldOneClosedMeshPerObject) {
  const int per_object = 2 + 15 * 32;
  const auto worst_quadric_error = [&](const std::vector<Eigen::Vector3d>& vertices, size_t k) {
    const ObjectData& object = map_->objects[k];
    const Eigen::Matrix3d r_t = object.rotation.toRotationMatrix().transpose();
    double worst = 0;
    for (int i = 0; i < per_object; ++i) {
      const Eigen::Vector3d& v = vertices[k * per_object + i];
      worst = std::max(worst, std::abs((r_t * (v - object.center)).cwiseQuotient(object.axes).squaredNorm() - 1));
    }
    return worst;
  };
  for (const char* name : {"ellipsoids.ply", "ellipsoids.obj"}) {
    const TriangleMeshData mesh = ReadTriangleMeshFile(Out(name));
    ASSERT_EQ(mesh.vertices.size(), size_t(per_object) * map_->objects.size()) << name;
    ASSERT_EQ(mesh.triangles.size(), size_t(2 * 32 * 15) * map_->objects.size()) << name;
    ASSERT_EQ(mesh.colors.size(), mesh.vertices.size()) << name;
    for (size_t k = 0; k < map_->objects.size(); ++k) {
      for (int i = 0; i < per_object; ++i) {
        ASSERT_EQ(mesh.colors[k * per_object + i], CategoryColor(map_->objects[k].category)) << name;
      }
      // The PLY holds doubles; Open3D's OBJ reader (tinyobjloader) parses floats, which
      // limits what it can show for a 1 cm axis to ~1e-5.
      EXPECT_LT(worst_quadric_error(mesh.vertices, k), std::string(name) == "ellipsoids.ply" ? 1e-6 : 1e-4)
          << name << " object " << map_->objects[k].id;
    }
  }
  // Groups and materials.
  std::ifstream obj(Out("ellipsoids.obj"));
  std::vector<std::string> groups;
  std::string line;
  bool mtllib = false;
  std::vector<Eigen::Vector3d> obj_vertices;  // parsed in double precision
  while (std::getline(obj, line)) {
    if (line.rfind("g ", 0) == 0) groups.push_back(line.substr(2));
    if (line.rfind("v ", 0) == 0) {
      std::istringstream v(line.substr(2));
      Eigen::Vector3d p;
      v >> p.x() >> p.y() >> p.z();
      obj_vertices.push_back(p);
    }
    mtllib |= line == "mtllib ellipsoids.mtl";
  }
  EXPECT_TRUE(mtllib);
  ASSERT_EQ(obj_vertices.size(), size_t(per_object) * map_->objects.size());
  for (size_t k = 0; k < map_->objects.size(); ++k) {
    EXPECT_LT(worst_quadric_error(obj_vertices, k), 1e-6) << "ellipsoids.obj object " << map_->objects[k].id;
  }
  EXPECT_EQ(groups, (std::vector<std::string>{"object_0_cup", "object_5_cell_phone"}));
  std::ifstream mtl(Out("ellipsoids.mtl"));
  std::stringstream mtl_text;
  mtl_text << mtl.rdbuf();
  EXPECT_NE(mtl_text.str().find("newmtl category_cup"), std::string::npos);
  EXPECT_NE(mtl_text.str().find("newmtl category_cell_phone"), std::string::npos);
}

TEST_F(ExportSynthetic, TsdfMeshLiesOnTheScene) {
  const TriangleMeshData mesh = ReadTriangleMeshFile(Out("tsdf_mesh.ply"));
  ASSERT_GT(mesh.vertices.size(), 10000u);
  ASSERT_GT(mesh.triangles.size(), 10000u);
  ASSERT_EQ(mesh.colors.size(), mesh.vertices.size());
  std::vector<double> distance;
  for (const Eigen::Vector3d& v : mesh.vertices) distance.push_back(room_->DistanceToSurface(v));
  // TSDF voxel 0.01 m: within 1.5 voxels at the median, and no far-off surface.
  EXPECT_LT(Quantile(distance, 0.5), 0.015);
  EXPECT_LT(Quantile(distance, 0.99), 0.04);
  const NearestNeighbourIndex nn(mesh.vertices);
  size_t covered = 0;
  const auto samples = SurfaceSamples();
  for (const Eigen::Vector3d& s : samples) covered += nn.Distance(s) < 0.02;
  EXPECT_GT(double(covered) / samples.size(), 0.95);
  // Colours: the object's vertices are red.
  std::vector<double> red_minus_blue;
  for (size_t i = 0; i < mesh.vertices.size(); ++i) {
    if (room_->DistanceToEllipsoid(mesh.vertices[i]) < 0.005 && room_->InsideRoom(mesh.vertices[i])) {
      red_minus_blue.push_back(double(mesh.colors[i][0]) - mesh.colors[i][2]);
    }
  }
  ASSERT_GT(red_minus_blue.size(), 100u);
  EXPECT_GT(Quantile(red_minus_blue, 0.5), 80.0);
}

TEST_F(ExportSynthetic, MissingImageIsACleanErrorAndWritesNothing) {
  MapData broken = *map_;
  broken.keyframes.back().depth_path = "depth/missing.png";
  const std::string out = *root_ + "/out_broken";
  ExportOptions options;
  options.show_progress = false;
  try {
    ExportMap(broken, broken.sequence_dir, out, {ExportProduct::kSparse, ExportProduct::kDense}, options);
    FAIL() << "no error for a missing depth image";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("depth/missing.png"), std::string::npos) << e.what();
  }
  // Checked before anything is written: not even the sparse cloud.
  EXPECT_FALSE(fs::exists(out + "/sparse.pcd"));
}

TEST(ExportOptionsTest, ProductsAndOptionsAreValidated) {
  EXPECT_EQ(ParseExportProducts("all").size(), 5u);
  EXPECT_EQ(ParseExportProducts("tsdf, sparse,tsdf"),
            (std::vector<ExportProduct>{ExportProduct::kTsdf, ExportProduct::kSparse}));
  EXPECT_THROW(ParseExportProducts("sparse,mesh"), ConfigError);
  EXPECT_THROW(ParseExportProducts(""), ConfigError);
  ExportOptions options;
  EXPECT_NO_THROW(options.Check());
  options.max_depth = 0.2;
  EXPECT_THROW(options.Check(), ConfigError);
  options = ExportOptions();
  options.dense_voxel = std::nan("");
  EXPECT_THROW(options.Check(), ConfigError);
  options = ExportOptions();
  options.pixel_stride = 0;
  EXPECT_THROW(options.Check(), ConfigError);
  // Cell budgets: grids that would run for minutes or exhaust memory are refused by name.
  auto message = [](const ExportOptions& o) {
    try {
      o.Check();
    } catch (const ConfigError& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  options = ExportOptions();
  options.octomap_resolution = 1e-3;
  EXPECT_NE(message(options).find("--octomap-resolution"), std::string::npos);
  options.octomap_max_range = 1.0;  // 1000 cells: within the budget
  EXPECT_EQ(message(options), "");
  options = ExportOptions();
  options.tsdf_voxel = 1e-5;
  options.tsdf_sdf_trunc = 1e-4;
  EXPECT_NE(message(options).find("--tsdf-voxel"), std::string::npos);
  options = ExportOptions();
  options.ellipsoid_slices = options.ellipsoid_stacks = 100000;
  EXPECT_NE(message(options).find("--ellipsoid-slices"), std::string::npos);
}

TEST(UndistortionLookupTest, MatchesTheCameraModel) {
  const PinholeCamera camera = SyntheticCamera(64, 48);
  const UndistortionLookup lookup(camera, 3);
  ASSERT_EQ(lookup.cols(), 22);
  ASSERT_EQ(lookup.rows(), 16);
  for (int r = 0; r < lookup.rows(); ++r) {
    for (int c = 0; c < lookup.cols(); ++c) {
      const Eigen::Vector2f ray = lookup.Ray(r, c);
      // Re-distorting the ray lands on the pixel it came from.
      const Eigen::Vector2d pixel = camera.Project(Eigen::Vector3d(ray.x(), ray.y(), 1.0));
      EXPECT_NEAR(pixel.x(), 3.0 * c, 1e-3);
      EXPECT_NEAR(pixel.y(), 3.0 * r, 1e-3);
    }
  }
}

}  // namespace
}  // namespace voom::test
