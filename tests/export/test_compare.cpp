// `voom compare` maths on cases with known answers, ICP, and the command line.
#include <cmath>
#include <filesystem>
#include <fstream>
#include <random>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "export/synthetic_room.h"
#include "support/test_support.h"
#include "voom/core/error.h"
#include "voom/export/compare.h"
#include "voom/export/ellipsoid_mesh.h"
#include "voom/export/export.h"
#include "voom/export/readback.h"
#include "voom/map/map_data.h"

namespace voom::test {
namespace {

namespace fs = std::filesystem;

Geometry Cloud(std::vector<Eigen::Vector3d> points) {
  Geometry g;
  g.path = "cloud";
  g.points = std::move(points);
  return g;
}

Geometry Mesh(TriangleMeshData mesh, const SamplingOptions& sampling = SamplingOptions()) {
  Geometry g;
  g.path = "mesh";
  g.is_mesh = true;
  g.mesh = std::move(mesh);
  SampleMesh(sampling, &g);
  return g;
}

// A 1 m x 1 m grid of points at 1 cm spacing in the plane z = 0.
std::vector<Eigen::Vector3d> PlaneGrid() {
  std::vector<Eigen::Vector3d> points;
  for (int i = 0; i <= 100; ++i)
    for (int j = 0; j <= 100; ++j) points.emplace_back(0.01 * i, 0.01 * j, 0);
  return points;
}

// Axis-aligned cube [0, side]^3 as 12 triangles (outward winding).
TriangleMeshData Cube(double side) {
  TriangleMeshData m;
  for (int i = 0; i < 8; ++i) m.vertices.emplace_back(side * (i & 1), side * ((i >> 1) & 1), side * ((i >> 2) & 1));
  const int faces[6][4] = {{0, 2, 3, 1}, {4, 5, 7, 6}, {0, 1, 5, 4}, {2, 6, 7, 3}, {0, 4, 6, 2}, {1, 3, 7, 5}};
  for (const auto& f : faces) {
    m.triangles.emplace_back(f[0], f[1], f[2]);
    m.triangles.emplace_back(f[0], f[2], f[3]);
  }
  return m;
}

TriangleMeshData Square(double side) {  // z = 0, [0, side]^2, two triangles
  TriangleMeshData m;
  m.vertices = {{0, 0, 0}, {side, 0, 0}, {side, side, 0}, {0, side, 0}};
  m.triangles = {{0, 1, 2}, {0, 2, 3}};
  return m;
}

TEST(Compare, CloudAgainstItselfIsZeroWithFScoreOne) {
  const Geometry a = Cloud(PlaneGrid());
  const SurfaceComparison c = CompareSurfaces(a, a, CompareOptions());
  EXPECT_EQ(c.accuracy.max, 0.0);
  EXPECT_EQ(c.completeness.max, 0.0);
  EXPECT_EQ(c.chamfer, 0.0);
  EXPECT_EQ(c.hausdorff, 0.0);
  ASSERT_EQ(c.fscores.size(), 3u);
  for (const FScore& f : c.fscores) {
    EXPECT_EQ(f.precision, 1.0);
    EXPECT_EQ(f.recall, 1.0);
    EXPECT_EQ(f.fscore, 1.0);
  }
}

TEST(Compare, ShiftedCopyIsAtTheShiftEverywhere) {
  const double d = 0.03;
  std::vector<Eigen::Vector3d> shifted = PlaneGrid();
  for (auto& p : shifted) p.z() += d;
  CompareOptions options;
  options.taus = {0.005, 0.02, 0.029, 0.031, 0.05};
  const SurfaceComparison c = CompareSurfaces(Cloud(PlaneGrid()), Cloud(shifted), options);
  for (const DistanceStats& s : {c.accuracy, c.completeness}) {
    EXPECT_NEAR(s.mean, d, 1e-6);
    EXPECT_NEAR(s.median, d, 1e-6);
    EXPECT_NEAR(s.p90, d, 1e-6);
    EXPECT_NEAR(s.max, d, 1e-6);
    EXPECT_EQ(s.count, 101u * 101u);
  }
  EXPECT_NEAR(c.chamfer, d, 1e-6);
  EXPECT_NEAR(c.hausdorff, d, 1e-6);
  for (const FScore& f : c.fscores) {
    const double expected = f.tau > d ? 1.0 : 0.0;
    EXPECT_EQ(f.precision, expected) << f.tau;
    EXPECT_EQ(f.recall, expected) << f.tau;
    EXPECT_EQ(f.fscore, expected) << f.tau;
  }
}

TEST(Compare, PointsAtKnownHeightsAboveAPlaneMesh) {
  // Distances to a mesh are exact point-to-triangle distances: heights 0..0.099 m.
  std::vector<Eigen::Vector3d> points;
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> u(0.05, 0.95);
  for (int i = 0; i < 100; ++i) points.emplace_back(u(rng), u(rng), 0.001 * i);
  const SurfaceComparison c = CompareSurfaces(Mesh(Square(1.0)), Cloud(points), CompareOptions());
  EXPECT_NEAR(c.accuracy.mean, 0.0495, 1e-9);
  EXPECT_NEAR(c.accuracy.median, 0.0495, 1e-9);
  EXPECT_NEAR(c.accuracy.p90, 0.0891, 1e-9);  // numpy.percentile(0.001 * arange(100), 90)
  EXPECT_NEAR(c.accuracy.max, 0.099, 1e-9);
  // Precision at 2 cm: heights 0 .. 0.019 are below it.
  EXPECT_NEAR(c.fscores[1].precision, 0.20, 1e-12);
}

TEST(Compare, SphereSampledAtKnownRadii) {
  // REF: a UV-sphere mesh of radius 1 (512 x 256); its facets lie inside the sphere by at
  // most the sagitta 1 - cos(pi / 256) = 7.5e-5 m, so a point at radius r is within
  // [|r - 1|, |r - 1| + 1e-4] of the mesh.
  const TriangleMeshData sphere =
      MakeEllipsoidMesh(Eigen::Vector3d(0.2, -0.1, 0.3), Eigen::Vector3d::Ones(), Eigen::Quaterniond::Identity(), 512, 256);
  const Geometry ref = Mesh(sphere);
  std::mt19937 rng(9);
  std::normal_distribution<double> n(0, 1);
  std::vector<Eigen::Vector3d> points;
  std::vector<double> expected;
  for (int i = 0; i < 400; ++i) {
    const double r = 1.0 + (i % 2 ? 1 : -1) * 0.0005 * (i % 40);  // radii 0.98 .. 1.0195
    const Eigen::Vector3d dir = Eigen::Vector3d(n(rng), n(rng), n(rng)).normalized();
    points.push_back(Eigen::Vector3d(0.2, -0.1, 0.3) + r * dir);
    expected.push_back(std::abs(r - 1.0));
  }
  const std::vector<double> d = DistancesToSurface(points, ref);
  for (size_t i = 0; i < points.size(); ++i) {
    EXPECT_GE(d[i], expected[i] - 1e-4) << i;
    EXPECT_LE(d[i], expected[i] + 1e-4) << i;
  }
  // A plane tangent at the sphere's top against the sphere: the plane is at distance 0 at
  // the touching point and |p - c| - 1 elsewhere (here within the 1e-4 facet bound).
  std::vector<Eigen::Vector3d> plane;
  std::vector<double> plane_expected;
  for (int i = -5; i <= 5; ++i) {
    for (int j = -5; j <= 5; ++j) {
      const Eigen::Vector3d p(0.2 + 0.1 * i, -0.1 + 0.1 * j, 1.3);
      plane.push_back(p);
      plane_expected.push_back((p - Eigen::Vector3d(0.2, -0.1, 0.3)).norm() - 1.0);
    }
  }
  const std::vector<double> dp = DistancesToSurface(plane, ref);
  for (size_t i = 0; i < plane.size(); ++i) EXPECT_NEAR(dp[i], plane_expected[i], 1e-4) << i;
}

TEST(Compare, MeshAgainstItsOwnSamplesAtSeveralDensities) {
  // A cube of side 1 (closed: no border effects). Accuracy of the samples against the mesh
  // is exact (0 up to rounding). Completeness measures the sampling itself: the mean
  // nearest-neighbour distance of a Poisson sampling of density rho is 0.5 / sqrt(rho);
  // the stated bound is 0.6 / sqrt(rho) for the mean and 2 / sqrt(rho) for the p90.
  SamplingOptions ref_sampling;
  ref_sampling.density = 20000;
  const Geometry ref = Mesh(Cube(1.0), ref_sampling);
  EXPECT_NEAR(ref.area, 6.0, 1e-12);
  EXPECT_EQ(ref.points.size(), 120000u);
  for (double density : {1000.0, 4000.0, 16000.0}) {
    SamplingOptions s;
    s.density = density;
    s.seed = 77;
    Geometry samples = Mesh(Cube(1.0), s);
    EXPECT_EQ(samples.points.size(), size_t(6 * density));
    const Geometry test = Cloud(samples.points);
    const SurfaceComparison c = CompareSurfaces(ref, test, CompareOptions());
    EXPECT_LT(c.accuracy.max, 1e-12) << density;
    const double spacing = 1.0 / std::sqrt(density);
    EXPECT_GT(c.completeness.mean, 0.4 * spacing) << density;
    EXPECT_LT(c.completeness.mean, 0.6 * spacing) << density;
    EXPECT_LT(c.completeness.p90, 2.0 * spacing) << density;
  }
  // Mesh against the same mesh sampled with another seed: distances are to triangles both
  // ways, so all zero whatever the density.
  SamplingOptions other;
  other.density = 500;
  other.seed = 3;
  const SurfaceComparison same = CompareSurfaces(ref, Mesh(Cube(1.0), other), CompareOptions());
  EXPECT_LT(same.hausdorff, 1e-12);
  EXPECT_EQ(same.fscores[0].fscore, 1.0);
}

TEST(Compare, DegenerateTrianglesAreSkipped) {
  // Slivers as marching cubes makes them: a zero-length edge, vertices that coincide in
  // float, a zero-area triangle. Open3D's closest-point query would divide 0 by 0 on them.
  TriangleMeshData m = Square(1.0);
  m.vertices.push_back({0.5, 0.5, 0});
  m.vertices.push_back({0.5 + 1e-9, 0.5, 0});
  m.vertices.push_back({0.5, 0.5 + 1e-9, 1e-9});
  m.vertices.push_back({0.7, 0.5, 0});
  m.triangles.emplace_back(4, 4, 0);   // repeated vertex
  m.triangles.emplace_back(4, 5, 6);   // all three within 1e-9
  m.triangles.emplace_back(4, 7, 1);   // collinear: zero area
  const std::vector<Eigen::Vector3d> queries = {{0.5, 0.5, 0.3}, {0.2, 0.9, -0.1}, {2, 2, 0}};
  const std::vector<double> d = DistancesToSurface(queries, Mesh(m));
  EXPECT_NEAR(d[0], 0.3, 1e-9);
  EXPECT_NEAR(d[1], 0.1, 1e-9);
  EXPECT_NEAR(d[2], std::sqrt(2.0), 1e-9);
}

TEST(Compare, SamplingIsUniformByArea) {
  // Two triangles of areas 1 and 3 (a 1 x 2 and a 3 x 2 right triangle) get 1/4 and 3/4.
  TriangleMeshData m;
  m.vertices = {{0, 0, 0}, {1, 0, 0}, {0, 2, 0}, {10, 0, 0}, {13, 0, 0}, {10, 2, 0}};
  m.triangles = {{0, 1, 2}, {3, 4, 5}};
  SamplingOptions s;
  s.count = 40000;
  const Geometry g = Mesh(m, s);
  ASSERT_EQ(g.points.size(), 40000u);
  size_t first = 0;
  for (int t : g.sample_triangle) first += t == 0;
  EXPECT_NEAR(double(first) / 40000, 0.25, 0.01);
  // Inside its triangle, the mean of a uniform sample is the centroid.
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (size_t i = 0; i < g.points.size(); ++i)
    if (g.sample_triangle[i] == 1) mean += g.points[i];
  mean /= double(40000 - first);
  EXPECT_NEAR(mean.x(), 11.0, 0.02);
  EXPECT_NEAR(mean.y(), 2.0 / 3.0, 0.01);
}

TEST(Compare, PointTriangleDistanceMatchesBruteForce) {
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> u(-1, 1);
  for (int trial = 0; trial < 200; ++trial) {
    const Eigen::Vector3d a(u(rng), u(rng), u(rng)), b(u(rng), u(rng), u(rng)), c(u(rng), u(rng), u(rng));
    const Eigen::Vector3d p(2 * u(rng), 2 * u(rng), 2 * u(rng));
    double brute = 1e9;
    for (int i = 0; i <= 400; ++i) {
      for (int j = 0; i + j <= 400; ++j) {
        const double s = i / 400.0, t = j / 400.0;
        brute = std::min(brute, (p - (a + s * (b - a) + t * (c - a))).norm());
      }
    }
    const double d = PointTriangleDistance(p, a, b, c);
    EXPECT_LE(d, brute + 1e-12);
    EXPECT_GT(d, brute - 0.01);
  }
}

// Three walls of a room corner and a ball: every rigid motion changes the distances.
TriangleMeshData CornerScene() {
  TriangleMeshData scene;
  const auto append = [&](const TriangleMeshData& part, const Eigen::Matrix3d& r, const Eigen::Vector3d& t) {
    const int offset = int(scene.vertices.size());
    for (const auto& v : part.vertices) scene.vertices.push_back(r * v + t);
    for (const auto& tri : part.triangles) scene.triangles.push_back(tri + Eigen::Vector3i::Constant(offset));
  };
  const Eigen::Matrix3d id = Eigen::Matrix3d::Identity();
  append(Square(1.0), id, Eigen::Vector3d::Zero());                                            // floor z = 0
  append(Square(1.0), Eigen::AngleAxisd(M_PI / 2, Eigen::Vector3d::UnitX()).toRotationMatrix(), {0, 0, 0});   // y = 0 wall
  append(Square(1.0), Eigen::AngleAxisd(-M_PI / 2, Eigen::Vector3d::UnitY()).toRotationMatrix(), {0, 0, 0});  // x = 0 wall
  append(MakeEllipsoidMesh({0.6, 0.5, 0.2}, {0.15, 0.1, 0.2}, Eigen::Quaterniond::Identity(), 64, 32), id,
         Eigen::Vector3d::Zero());
  return scene;
}

TEST(Compare, IcpRecoversAKnownSmallTransform) {
  SamplingOptions s;
  s.density = 20000;
  const Geometry ref = Mesh(CornerScene(), s);
  // TEST = REF moved by test_from_ref (2 degrees about an oblique axis, 2-3 cm).
  Eigen::Matrix4d test_from_ref = Eigen::Matrix4d::Identity();
  test_from_ref.topLeftCorner<3, 3>() =
      Eigen::AngleAxisd(2.0 * M_PI / 180, Eigen::Vector3d(0.3, -0.5, 0.8).normalized()).toRotationMatrix();
  test_from_ref.topRightCorner<3, 1>() = Eigen::Vector3d(0.02, -0.03, 0.025);
  SamplingOptions other = s;
  other.seed = 2;
  Geometry test = Mesh(CornerScene(), other);
  test = Cloud(test.points);
  TransformGeometry(test_from_ref, &test);
  const SurfaceComparison before = CompareSurfaces(ref, test, CompareOptions());
  EXPECT_GT(before.accuracy.median, 0.01);

  IcpOptions options;
  const IcpResult r = AlignIcp(ref, test, options);
  EXPECT_TRUE(r.converged);
  const Eigen::Matrix4d error = r.ref_from_test * test_from_ref;  // identity when exact
  const double angle_deg =
      Eigen::AngleAxisd(Eigen::Matrix3d(error.topLeftCorner<3, 3>())).angle() * 180 / M_PI;
  EXPECT_LT(angle_deg, 0.05);
  const Eigen::Vector3d translation_error = error.topRightCorner<3, 1>();
  EXPECT_LT(translation_error.norm(), 0.001);

  TransformGeometry(r.ref_from_test, &test);
  const SurfaceComparison after = CompareSurfaces(ref, test, CompareOptions());
  EXPECT_LT(after.accuracy.median, 0.001);
}

TEST(Compare, TransformMustBeFiniteAndAffine) {
  Geometry g = Cloud(PlaneGrid());
  Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
  m(0, 3) = std::nan("");
  EXPECT_THROW(TransformGeometry(m, &g), ConfigError);
  m = Eigen::Matrix4d::Identity();
  m(3, 0) = 1;
  EXPECT_THROW(TransformGeometry(m, &g), ConfigError);
}

TEST(Compare, DistanceColourScale) {
  using C = std::array<uint8_t, 3>;
  EXPECT_EQ(DistanceColor(0.0, 0.02), (C{0, 0, 255}));
  EXPECT_EQ(DistanceColor(0.01, 0.02), (C{0, 255, 0}));
  EXPECT_EQ(DistanceColor(0.02, 0.02), (C{255, 0, 0}));
  EXPECT_EQ(DistanceColor(5.0, 0.02), (C{255, 0, 0}));
  EXPECT_EQ(DistanceColor(0.005, 0.02), (C{0, 128, 128}));
}

// Files: the formats voom writes (PLY binary / ascii, PCD, OBJ) and bad input.
class CompareFiles : public ::testing::Test {
 protected:
  void SetUp() override { root_ = TempDir("compare"); }
  std::string Path(const std::string& name) const { return root_ + "/" + name; }
  void WriteText(const std::string& name, const std::string& text) const {
    std::ofstream(Path(name)) << text;
  }
  void WriteAsciiCloud(const std::string& name, const std::vector<Eigen::Vector3d>& points) const {
    std::ofstream out(Path(name));
    out << "ply\nformat ascii 1.0\nelement vertex " << points.size()
        << "\nproperty float x\nproperty float y\nproperty float z\nend_header\n";
    for (const auto& p : points) out << p.x() << " " << p.y() << " " << p.z() << "\n";
  }
  std::string root_;
};

TEST_F(CompareFiles, ReadsEveryFormatAndReportsBadInput) {
  // A cube mesh as OBJ and as an ascii PLY mesh; its corners as an ascii PLY cloud.
  const TriangleMeshData cube = Cube(1.0);
  {
    std::ofstream obj(Path("cube.obj"));
    for (const auto& v : cube.vertices) obj << "v " << v.x() << " " << v.y() << " " << v.z() << "\n";
    for (const auto& t : cube.triangles) obj << "f " << t[0] + 1 << " " << t[1] + 1 << " " << t[2] + 1 << "\n";
    std::ofstream ply(Path("cube.ply"));
    ply << "ply\nformat ascii 1.0\nelement vertex 8\nproperty float x\nproperty float y\nproperty float z\n"
        << "element face 12\nproperty list uchar int vertex_indices\nend_header\n";
    for (const auto& v : cube.vertices) ply << v.x() << " " << v.y() << " " << v.z() << "\n";
    for (const auto& t : cube.triangles) ply << "3 " << t[0] << " " << t[1] << " " << t[2] << "\n";
  }
  WriteAsciiCloud("corners.ply", cube.vertices);
  WriteAsciiCloud("CORNERS.PLY", cube.vertices);  // extensions in any case
  EXPECT_EQ(LoadGeometry(Path("CORNERS.PLY"), SamplingOptions()).points.size(), 8u);
  const Geometry obj = LoadGeometry(Path("cube.obj"), SamplingOptions());
  const Geometry ply = LoadGeometry(Path("cube.ply"), SamplingOptions());
  const Geometry corners = LoadGeometry(Path("corners.ply"), SamplingOptions());
  EXPECT_TRUE(obj.is_mesh);
  EXPECT_TRUE(ply.is_mesh);
  EXPECT_FALSE(corners.is_mesh);
  EXPECT_NEAR(obj.area, 6.0, 1e-9);
  EXPECT_NEAR(ply.area, 6.0, 1e-9);
  EXPECT_EQ(obj.points.size(), 60000u);  // default density 10000 per m^2
  EXPECT_EQ(corners.points.size(), 8u);
  EXPECT_LT(CompareSurfaces(obj, ply, CompareOptions()).hausdorff, 1e-6);
  EXPECT_LT(CompareSurfaces(obj, corners, CompareOptions()).accuracy.max, 1e-6);

  // Bad input: a clear InputError naming the file.
  const auto expect_error = [&](const std::string& name, const std::string& words) {
    try {
      LoadGeometry(Path(name), SamplingOptions());
      ADD_FAILURE() << name << ": no error";
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find(Path(name)), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find(words), std::string::npos) << e.what();
    }
  };
  expect_error("missing.ply", "not found");
  WriteAsciiCloud("empty.ply", {});
  expect_error("empty.ply", "no points");
  WriteText("cloud.xyz", "0 0 0\n");
  expect_error("cloud.xyz", "unsupported format");
  WriteText("garbage.ply", "not a ply file\n");
  expect_error("garbage.ply", "not a PLY file");
  WriteAsciiCloud("nan.ply", {Eigen::Vector3d::Constant(std::nan(""))});
  expect_error("nan.ply", "NaN");
}

TEST_F(CompareFiles, CommandLineThresholdsJsonAndExitCodes) {
  std::vector<Eigen::Vector3d> shifted = PlaneGrid();
  for (auto& p : shifted) p.z() += 0.004;
  WriteAsciiCloud("ref.ply", PlaneGrid());
  WriteAsciiCloud("test.ply", shifted);
  const std::string files = Path("ref.ply") + " " + Path("test.ply");
  auto r = RunVoom("compare " + files);
  EXPECT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("accuracy (TEST -> REF)"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("F-score 1.0000"), std::string::npos) << r.output;

  r = RunVoom("compare " + files + " --json --tau 0.002,0.01 --max-accuracy 0.005 --min-fscore 0.5 2>/dev/null");
  EXPECT_EQ(r.exit_code, 2) << r.output;  // F-score 0 at 2 mm
  const nlohmann::json j = nlohmann::json::parse(r.output);
  EXPECT_NEAR(j["accuracy"]["median"].get<double>(), 0.004, 1e-6);
  EXPECT_NEAR(j["completeness"]["max"].get<double>(), 0.004, 1e-6);
  EXPECT_EQ(j["fscores"][0]["fscore"].get<double>(), 0.0);
  EXPECT_EQ(j["fscores"][1]["fscore"].get<double>(), 1.0);
  EXPECT_FALSE(j["pass"].get<bool>());
  EXPECT_EQ(j["thresholds"].size(), 3u);  // accuracy median + F-score at each tau
  EXPECT_EQ(RunVoom("compare " + files + " --tau 0.01 --max-accuracy 0.005 --min-fscore 0.9").exit_code, 0);
  EXPECT_EQ(RunVoom("compare " + files + " --max-accuracy 0.003").exit_code, 2);
  EXPECT_EQ(RunVoom("compare " + files + " --max-hausdorff 0.0039").exit_code, 2);

  // --transform moves TEST into REF's frame: the 4 mm shift undone, all distances 0.
  WriteText("back.txt", "1 0 0 0\n0 1 0 0\n0 0 1 -0.004\n0 0 0 1\n");
  r = RunVoom("compare " + files + " --transform " + Path("back.txt") + " --max-hausdorff 1e-6");
  EXPECT_EQ(r.exit_code, 0) << r.output;
  // --align finds a shift too (on a scene that fixes all six degrees of freedom).
  SamplingOptions sampling;
  sampling.density = 5000;
  std::vector<Eigen::Vector3d> corner = Mesh(CornerScene(), sampling).points;
  WriteAsciiCloud("corner_ref.ply", corner);
  for (auto& p : corner) p += Eigen::Vector3d(0.01, -0.02, 0.004);
  WriteAsciiCloud("corner_test.ply", corner);
  r = RunVoom("compare " + Path("corner_ref.ply") + " " + Path("corner_test.ply") +
              " --align --max-hausdorff 1e-4 --json 2>/dev/null");
  EXPECT_EQ(r.exit_code, 0) << r.output;
  const nlohmann::json aligned = nlohmann::json::parse(r.output);
  EXPECT_NEAR(aligned["ref_from_test"][0][3].get<double>(), -0.01, 1e-4) << r.output;
  EXPECT_NEAR(aligned["ref_from_test"][1][3].get<double>(), 0.02, 1e-4) << r.output;
  EXPECT_NEAR(aligned["ref_from_test"][2][3].get<double>(), -0.004, 1e-4) << r.output;

  // Bad input: message naming the file, exit code 1.
  const auto expect_error = [&](const std::string& args, const std::string& words) {
    const auto e = RunVoom("compare " + args);
    EXPECT_EQ(e.exit_code, 1) << args << ": " << e.output;
    EXPECT_NE(e.output.find(words), std::string::npos) << e.output;
  };
  expect_error(Path("ref.ply") + " " + Path("nothing.pcd"), Path("nothing.pcd") + ": file not found");
  WriteAsciiCloud("empty.ply", {});
  expect_error(files.substr(0, files.find(' ')) + " " + Path("empty.ply"), Path("empty.ply") + ": no points");
  WriteText("cloud.stl", "solid\n");
  expect_error(Path("ref.ply") + " " + Path("cloud.stl"), "unsupported format");
  WriteText("nan.txt", "1 0 0 nan\n0 1 0 0\n0 0 1 0\n0 0 0 1\n");
  expect_error(files + " --transform " + Path("nan.txt"), Path("nan.txt") + ": 'nan' is not a finite number");
  WriteText("short.txt", "1 0 0 0\n0 1 0 0\n");
  expect_error(files + " --transform " + Path("short.txt"), "expected 16 numbers");
  expect_error(files + " --tau 0.01,-1", "--tau");
  expect_error(Path("ref.ply") + " " + Path("image.png"), "is an image");
}

// The distance-coloured TEST from a real export, drawn by `voom render`.
TEST_F(CompareFiles, ColouredOutputOfAnExportRendersWithVoomRender) {
  const MapData map = BuildSyntheticMap(SyntheticRoom(), SyntheticCamera(160, 120), SyntheticKeyframePoses(2),
                                        Path("sequence"));
  SaveMapFile(Path("map.voom"), map);
  ExportOptions options;
  options.show_progress = false;
  options.dense_voxel = 0.03;
  ExportMap(map, map.sequence_dir, Path("out"), {ExportProduct::kDense}, options);
  auto r = RunVoom("compare " + Path("out/dense.ply") + " " + Path("out/dense.pcd") + " --colored " +
                   Path("colored.ply") + " --color-max 0.01 --max-hausdorff 1e-5");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const CloudData colored = ReadPointCloudFile(Path("colored.ply"));
  ASSERT_EQ(colored.points.size(), ReadPointCloudFile(Path("out/dense.pcd")).points.size());
  for (const auto& c : colored.colors) ASSERT_EQ(c, (std::array<uint8_t, 3>{0, 0, 255}));  // distance 0: blue
  r = RunVoom("render --map " + Path("map.voom") + " --dense " + Path("colored.ply") + " --out " +
              Path("colored.png") + " --width 160 --height 120 --show dense --samples 0");
  EXPECT_EQ(r.exit_code, 0) << r.output;
  EXPECT_TRUE(fs::exists(Path("colored.png")));
}

}  // namespace
}  // namespace voom::test
