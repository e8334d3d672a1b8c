#pragma once
// Geometry comparison behind `voom compare`: point clouds and triangle meshes against a
// reference, the Tanks and Temples measures (Knapitsch et al., SIGGRAPH 2017).
//
//   d(x, S)        distance from x to the surface S: to the nearest point of a cloud; to
//                  the nearest triangle of a mesh (found by Open3D's RaycastingScene, an
//                  Embree BVH, in float; the distance to it recomputed in double)
//   accuracy       d(t, REF) over the points t of TEST (mesh: its area samples)
//   completeness   d(r, TEST) over the points r of REF (mesh: its area samples)
//   precision(tau) fraction of TEST with d(t, REF) < tau
//   recall(tau)    fraction of REF with d(r, TEST) < tau
//   F(tau)         2 P R / (P + R), 0 when both are 0
//   Chamfer        (mean accuracy + mean completeness) / 2
//   Hausdorff      max(max accuracy, max completeness)
//
// Nearest neighbours come from FLANN's KD-tree (exact search; the tree behind PCL's
// KdTreeFLANN, used directly to search without per-query allocations); distances are then
// recomputed in double precision from the neighbour found. Only Eigen and the standard
// library appear here: PCL and FLANN stay in export/compare.cpp, Open3D in
// export/mesh_distance.cpp.
#include <array>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "voom/export/ellipsoid_mesh.h"

namespace voom {

// Nearest neighbours in a fixed point set (FLANN's exact single KD-tree, PCL's backend).
class NearestNeighbourIndex {
 public:
  explicit NearestNeighbourIndex(const std::vector<Eigen::Vector3d>& points);
  ~NearestNeighbourIndex();
  NearestNeighbourIndex(NearestNeighbourIndex&&) noexcept;
  NearestNeighbourIndex& operator=(NearestNeighbourIndex&&) noexcept;

  size_t size() const;
  // Distance to the nearest point; +inf for an empty set.
  double Distance(const Eigen::Vector3d& query) const;
  // Distance of every query (OpenMP-parallel); +inf for non-finite queries.
  std::vector<double> Distances(const std::vector<Eigen::Vector3d>& queries) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// Points per square metre, or a fixed count, for area sampling of meshes.
struct SamplingOptions {
  double density = 10000;  // samples per m^2 (mean spacing ~1 cm); used when count == 0
  size_t count = 0;        // exact number of samples when > 0
  uint64_t seed = 1;       // samples are a pure function of (mesh, options)
  size_t max_samples = 20'000'000;  // refuse larger requests (memory) with a clear message
  void Check() const;      // throws ConfigError
};

// A cloud, or a mesh with its area samples. `points` is what distances are measured
// from: the cloud's points, or the mesh samples.
struct Geometry {
  std::string path;
  bool is_mesh = false;
  TriangleMeshData mesh;                  // meshes only (vertices, triangles)
  std::vector<Eigen::Vector3d> points;    // cloud points or mesh samples
  std::vector<int> sample_triangle;       // meshes: triangle of each sample
  std::vector<std::array<uint8_t, 3>> colors;  // clouds: per point RGB when the file has them
  double area = 0;                        // meshes: total triangle area, m^2
  size_t dropped_non_finite = 0;          // cloud points / mesh vertices that were NaN or inf
};

// Samples a mesh uniformly by area: a triangle is picked with probability proportional
// to its area, the point uniformly inside it (sqrt-warped barycentrics). Degenerate
// (zero-area) triangles get no samples. Fills points and sample_triangle.
void SampleMesh(const SamplingOptions& options, Geometry* geometry);

// Reads .ply (ascii or binary; a mesh when it has faces, else a cloud), .pcd (cloud) or
// .obj (mesh) and samples meshes. Non-finite points are dropped (counted). Throws
// InputError naming the file: missing, unreadable, unsupported extension, no points, a
// mesh of zero area.
Geometry LoadGeometry(const std::string& path, const SamplingOptions& sampling);

// x' = M x for every point, vertex and sample (M: 4x4 rigid or similarity, last row
// 0 0 0 1). Throws ConfigError when M is not finite or its last row is not 0 0 0 1.
void TransformGeometry(const Eigen::Matrix4d& transform, Geometry* geometry);

// Distances from every query point to `surface` (see d(x, S) above), OpenMP-parallel.
std::vector<double> DistancesToSurface(const std::vector<Eigen::Vector3d>& queries, const Geometry& surface);

// Index of the closest triangle of `mesh` for every query (-1 for an empty mesh), by
// Open3D's RaycastingScene (Embree BVH, float coordinates relative to the first vertex).
// Degenerate triangles (an edge under 1 um or an area under 1e-12 m^2 in float) are never
// returned: Open3D cannot measure them, and their points lie on their neighbours' edges.
std::vector<long> ClosestTriangles(const TriangleMeshData& mesh, const std::vector<Eigen::Vector3d>& queries);

// Exact distance from p to the triangle (a, b, c) (closest point by Voronoi regions).
double PointTriangleDistance(const Eigen::Vector3d& p, const Eigen::Vector3d& a, const Eigen::Vector3d& b,
                             const Eigen::Vector3d& c);

struct DistanceStats {
  size_t count = 0;
  double mean = 0, median = 0, p90 = 0, max = 0;
};
// Quantiles by linear interpolation between order statistics (numpy's default).
DistanceStats SummariseDistances(std::vector<double> distances);

struct FScore {
  double tau = 0;
  double precision = 0, recall = 0, fscore = 0;
};

struct CompareOptions {
  std::vector<double> taus = {0.01, 0.02, 0.05};  // metres, each > 0
  void Check() const;                             // throws ConfigError
};

struct SurfaceComparison {
  DistanceStats accuracy;      // TEST -> REF
  DistanceStats completeness;  // REF -> TEST
  std::vector<FScore> fscores;  // one per tau, in the given order
  double chamfer = 0, hausdorff = 0;
  std::vector<double> test_to_ref;  // per TEST point (for the coloured output)
};

// Both geometries must be non-empty (LoadGeometry guarantees it).
SurfaceComparison CompareSurfaces(const Geometry& ref, const Geometry& test, const CompareOptions& options);

// Point-to-plane ICP (PCL) of TEST onto REF, both first thinned by a voxel grid.
struct IcpOptions {
  int max_iterations = 50;                 // bounded
  double max_correspondence_distance = 0.10;  // metres: pairs further apart are ignored
  double voxel = 0.01;                     // thinning before ICP, metres
  int normal_neighbours = 20;              // REF cloud normals from this many neighbours (PCA)
  void Check() const;                      // throws ConfigError
};
struct IcpResult {
  Eigen::Matrix4d ref_from_test = Eigen::Matrix4d::Identity();
  bool converged = false;
  double fitness = 0;  // PCL's mean squared correspondence distance after alignment, m^2
  size_t ref_points = 0, test_points = 0;  // after thinning
};
// `initial` is applied first (e.g. from --transform). Throws InputError when too few
// points remain for ICP.
IcpResult AlignIcp(const Geometry& ref, const Geometry& test, const IcpOptions& options,
                   const Eigen::Matrix4d& initial = Eigen::Matrix4d::Identity());

// Colour scale of the distance-coloured output: 0 -> blue (0, 0, 255), max/2 -> green
// (0, 255, 0), >= max -> red (255, 0, 0), linear in between.
std::array<uint8_t, 3> DistanceColor(double distance, double max_distance);

// TEST's points coloured by their distance to REF: binary little-endian PLY with float
// x, y, z, uchar red, green, blue and float distance (metres) per vertex. Written atomically.
void WriteDistanceColoredPly(const std::string& path, const std::vector<Eigen::Vector3d>& points,
                             const std::vector<double>& distances, double max_distance);

}  // namespace voom
