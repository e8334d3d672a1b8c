// Cloud / mesh comparison (see include/voom/export/compare.h): PCL's KD-tree for the
// nearest neighbours and its point-to-plane ICP.
#include "voom/export/compare.h"

#include <pcl/features/normal_3d.h>
#include <pcl/point_cloud.h>
#include <pcl/point_types.h>
#include <pcl/registration/icp.h>
#include <pcl/search/kdtree.h>

#include <flann/algorithms/dist.h>
#include <flann/algorithms/kdtree_single_index.h>
#include <flann/util/result_set.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <random>
#include <sstream>
#include <unordered_set>

#include "voom/core/atomic_file.h"
#include "voom/core/binary_io.h"
#include "voom/core/error.h"
#include "voom/export/readback.h"

namespace voom {

namespace fs = std::filesystem;

namespace {

pcl::PointCloud<pcl::PointXYZ>::Ptr ToPcl(const std::vector<Eigen::Vector3d>& points) {
  pcl::PointCloud<pcl::PointXYZ>::Ptr cloud(new pcl::PointCloud<pcl::PointXYZ>);
  cloud->resize(points.size());
  for (size_t i = 0; i < points.size(); ++i) (*cloud)[i].getVector3fMap() = points[i].cast<float>();
  cloud->width = uint32_t(points.size());
  cloud->height = 1;
  cloud->is_dense = true;
  return cloud;
}

// Number of faces a PLY header declares (0 for a point cloud). Throws InputError when the
// file is not PLY.
size_t PlyFaceCount(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(path + ": cannot open the file");
  std::string line;
  std::getline(in, line);
  if (!line.empty() && line.back() == '\r') line.pop_back();
  if (line != "ply") throw InputError(path + ": not a PLY file (the first line is not 'ply')");
  size_t faces = 0;
  for (int n = 0; std::getline(in, line) && n < 10000; ++n) {
    std::istringstream words(line);
    std::string keyword, element;
    words >> keyword;
    if (keyword == "end_header") return faces;
    if (keyword == "element" && (words >> element) && element == "face") {
      long long count = 0;
      if (!(words >> count) || count < 0) throw InputError(path + ": malformed PLY header line '" + line + "'");
      faces = size_t(count);
    }
  }
  throw InputError(path + ": PLY header has no end_header");
}

std::string LowerExtension(const std::string& path) {
  std::string ext = fs::path(path).extension().string();
  for (char& c : ext) c = char(std::tolower(static_cast<unsigned char>(c)));
  return ext;
}

void LoadCloud(const std::string& path, Geometry* g) {
  const CloudData cloud = ReadPointCloudFile(path);
  const bool colors = cloud.colors.size() == cloud.points.size();
  for (size_t i = 0; i < cloud.points.size(); ++i) {
    if (!cloud.points[i].allFinite()) {
      ++g->dropped_non_finite;
      continue;
    }
    g->points.push_back(cloud.points[i].cast<double>());
    if (colors) g->colors.push_back(cloud.colors[i]);
  }
}

// A mesh: keeps the triangles whose vertices are all finite. A file with vertices but no
// triangles (an OBJ point list) becomes a cloud.
void LoadMesh(const std::string& path, Geometry* g) {
  TriangleMeshData mesh = ReadTriangleMeshFile(path);
  std::vector<bool> finite(mesh.vertices.size());
  for (size_t i = 0; i < mesh.vertices.size(); ++i) {
    finite[i] = mesh.vertices[i].allFinite();
    g->dropped_non_finite += !finite[i];
  }
  if (mesh.triangles.empty()) {
    for (size_t i = 0; i < mesh.vertices.size(); ++i)
      if (finite[i]) g->points.push_back(mesh.vertices[i]);
    return;
  }
  std::vector<Eigen::Vector3i> kept;
  for (const Eigen::Vector3i& t : mesh.triangles) {
    bool ok = true;
    for (int k = 0; k < 3; ++k) ok = ok && t[k] >= 0 && size_t(t[k]) < finite.size() && finite[size_t(t[k])];
    if (ok) kept.push_back(t);
  }
  mesh.triangles = std::move(kept);
  g->is_mesh = true;
  g->mesh = std::move(mesh);
}

double TriangleArea(const TriangleMeshData& mesh, const Eigen::Vector3i& t) {
  const Eigen::Vector3d& a = mesh.vertices[size_t(t[0])];
  return 0.5 * (mesh.vertices[size_t(t[1])] - a).cross(mesh.vertices[size_t(t[2])] - a).norm();
}

double Quantile(const std::vector<double>& sorted, double q) {
  const double pos = q * double(sorted.size() - 1);
  const size_t lo = size_t(std::floor(pos));
  const size_t hi = std::min(lo + 1, sorted.size() - 1);
  return sorted[lo] + (pos - double(lo)) * (sorted[hi] - sorted[lo]);
}

// One point per occupied voxel (the first met): a thinning with no grid-size limit.
std::vector<Eigen::Vector3d> ThinPoints(const std::vector<Eigen::Vector3d>& points, double voxel) {
  std::unordered_set<uint64_t> occupied;
  std::vector<Eigen::Vector3d> kept;
  for (const Eigen::Vector3d& p : points) {
    const Eigen::Array3d cell = (p / voxel).array().floor();
    // 21 bits per axis: cells wrap every ~2 million voxels, far beyond any room-scale map.
    const auto key = [](double c) { return uint64_t(int64_t(c)) & ((uint64_t(1) << 21) - 1); };
    const uint64_t k = key(cell.x()) | (key(cell.y()) << 21) | (key(cell.z()) << 42);
    if (occupied.insert(k).second) kept.push_back(p);
  }
  return kept;
}

pcl::PointCloud<pcl::PointNormal>::Ptr WithNormals(const std::vector<Eigen::Vector3d>& points, int neighbours) {
  const pcl::PointCloud<pcl::PointXYZ>::Ptr xyz = ToPcl(points);
  pcl::PointCloud<pcl::Normal> normals;
  pcl::NormalEstimation<pcl::PointXYZ, pcl::Normal> estimation;
  estimation.setInputCloud(xyz);
  estimation.setSearchMethod(pcl::search::KdTree<pcl::PointXYZ>::Ptr(new pcl::search::KdTree<pcl::PointXYZ>));
  estimation.setKSearch(neighbours);
  estimation.compute(normals);
  pcl::PointCloud<pcl::PointNormal>::Ptr out(new pcl::PointCloud<pcl::PointNormal>);
  for (size_t i = 0; i < points.size(); ++i) {
    const pcl::Normal& n = normals[i];
    if (!std::isfinite(n.normal_x) || !std::isfinite(n.normal_y) || !std::isfinite(n.normal_z)) continue;
    pcl::PointNormal p;
    p.getVector3fMap() = (*xyz)[i].getVector3fMap();
    p.normal_x = n.normal_x;
    p.normal_y = n.normal_y;
    p.normal_z = n.normal_z;
    p.curvature = n.curvature;
    out->push_back(p);
  }
  out->width = uint32_t(out->size());
  out->height = 1;
  return out;
}

// FLANN's single KD-tree (exact search; the tree under PCL's KdTreeFLANN), searched
// through findNeighbors with a result set per query: PCL's per-query wrapper allocates a
// vector and enters an OpenMP region on every call, which cost half the time of a
// million-point comparison.
class FloatTree {
 public:
  // Coordinates are stored relative to the first point: float rounding then follows the
  // scene's size, not its distance from the origin.
  explicit FloatTree(const std::vector<Eigen::Vector3d>& points) : data_(3 * points.size()) {
    if (points.empty()) return;
    origin_ = points.front();
    for (size_t i = 0; i < points.size(); ++i)
      for (int d = 0; d < 3; ++d) data_[3 * i + size_t(d)] = float(points[i][d] - origin_[d]);
    tree_ = std::make_unique<Tree>(flann::Matrix<float>(data_.data(), points.size(), 3),
                                   flann::KDTreeSingleIndexParams(10, /*reorder=*/true));
    tree_->buildIndex();
  }
  bool empty() const { return !tree_; }
  // Index of the nearest point; -1 when empty.
  long Nearest(const Eigen::Vector3d& query) const {
    if (!tree_) return -1;
    const Eigen::Vector3f q = (query - origin_).cast<float>();
    flann::KNNSimpleResultSet<float> result(1);
    tree_->findNeighbors(result, q.data(), flann::SearchParams(flann::FLANN_CHECKS_UNLIMITED, 0, false));
    size_t index = 0;
    float squared = 0;
    result.copy(&index, &squared, 1, false);
    return long(index);
  }
 private:
  using Tree = flann::KDTreeSingleIndex<flann::L2_Simple<float>>;
  Eigen::Vector3d origin_ = Eigen::Vector3d::Zero();
  std::vector<float> data_;
  std::unique_ptr<Tree> tree_;
};

// Query order along a Morton (Z-order) curve over the queries' bounding box: consecutive
// queries then walk the same KD-tree nodes, which keeps them in cache (measured: about half
// the search time on a million surface points).
std::vector<uint32_t> SpatialOrder(const std::vector<Eigen::Vector3d>& points) {
  Eigen::AlignedBox3d box;
  for (const Eigen::Vector3d& p : points)
    if (p.allFinite()) box.extend(p);
  std::vector<std::pair<uint64_t, uint32_t>> keys(points.size());
  const Eigen::Vector3d scale = box.isEmpty() ? Eigen::Vector3d::Zero()
                                              : (2097151.0 / box.sizes().array().max(1e-12)).matrix().eval();
  const auto spread = [](uint64_t x) {  // 21 bits -> every third bit
    x &= 0x1fffff;
    x = (x | x << 32) & 0x1f00000000ffffULL;
    x = (x | x << 16) & 0x1f0000ff0000ffULL;
    x = (x | x << 8) & 0x100f00f00f00f00fULL;
    x = (x | x << 4) & 0x10c30c30c30c30c3ULL;
    x = (x | x << 2) & 0x1249249249249249ULL;
    return x;
  };
  for (size_t i = 0; i < points.size(); ++i) {
    uint64_t code = 0;
    if (points[i].allFinite()) {
      const Eigen::Vector3d c = (points[i] - box.min()).cwiseProduct(scale);
      code = spread(uint64_t(c.x())) | spread(uint64_t(c.y())) << 1 | spread(uint64_t(c.z())) << 2;
    }
    keys[i] = {code, uint32_t(i)};
  }
  std::sort(keys.begin(), keys.end());
  std::vector<uint32_t> order(points.size());
  for (size_t i = 0; i < keys.size(); ++i) order[i] = keys[i].second;
  return order;
}

}  // namespace

struct NearestNeighbourIndex::Impl {
  explicit Impl(const std::vector<Eigen::Vector3d>& p) : points(p), tree(p) {}
  std::vector<Eigen::Vector3d> points;
  FloatTree tree;
};

NearestNeighbourIndex::NearestNeighbourIndex(const std::vector<Eigen::Vector3d>& points)
    : impl_(std::make_unique<Impl>(points)) {}
NearestNeighbourIndex::~NearestNeighbourIndex() = default;
NearestNeighbourIndex::NearestNeighbourIndex(NearestNeighbourIndex&&) noexcept = default;
NearestNeighbourIndex& NearestNeighbourIndex::operator=(NearestNeighbourIndex&&) noexcept = default;

size_t NearestNeighbourIndex::size() const { return impl_->points.size(); }

double NearestNeighbourIndex::Distance(const Eigen::Vector3d& query) const {
  if (impl_->points.empty() || !query.allFinite()) return std::numeric_limits<double>::infinity();
  // The tree works in float; the distance to the neighbour it found is recomputed exactly.
  return (impl_->points[size_t(impl_->tree.Nearest(query))] - query).norm();
}

std::vector<double> NearestNeighbourIndex::Distances(const std::vector<Eigen::Vector3d>& queries) const {
  std::vector<double> distances(queries.size(), std::numeric_limits<double>::infinity());
  if (impl_->points.empty()) return distances;
  const std::vector<uint32_t> order = SpatialOrder(queries);
  const long n = long(queries.size());
#pragma omp parallel for schedule(static)
  for (long k = 0; k < n; ++k) distances[order[size_t(k)]] = Distance(queries[order[size_t(k)]]);
  return distances;
}

void SamplingOptions::Check() const {
  if (count == 0 && !(std::isfinite(density) && density > 0))
    throw ConfigError("compare: --density must be a positive number of samples per m^2");
  if (count > max_samples)
    throw ConfigError("compare: --samples " + std::to_string(count) + " is above the limit of " +
                      std::to_string(max_samples));
}

void SampleMesh(const SamplingOptions& options, Geometry* g) {
  options.Check();
  const TriangleMeshData& mesh = g->mesh;
  std::vector<double> cumulative(mesh.triangles.size());
  double total = 0;
  for (size_t i = 0; i < mesh.triangles.size(); ++i) {
    total += TriangleArea(mesh, mesh.triangles[i]);
    cumulative[i] = total;
  }
  g->area = total;
  g->points.clear();
  g->sample_triangle.clear();
  if (!(total > 0)) return;
  const double wanted = options.count > 0 ? double(options.count) : std::ceil(options.density * total);
  if (wanted > double(options.max_samples)) {
    std::ostringstream message;
    message << g->path << ": " << total << " m^2 at " << options.density << " samples per m^2 is "
            << size_t(wanted) << " samples, above the limit of " << options.max_samples
            << "; lower --density or give --samples";
    throw ConfigError(message.str());
  }
  const size_t n = size_t(wanted);
  std::mt19937_64 rng(options.seed);
  std::uniform_real_distribution<double> uniform(0.0, 1.0);
  g->points.reserve(n);
  g->sample_triangle.reserve(n);
  for (size_t s = 0; s < n; ++s) {
    const double pick = uniform(rng) * total;
    size_t t = size_t(std::upper_bound(cumulative.begin(), cumulative.end(), pick) - cumulative.begin());
    t = std::min(t, cumulative.size() - 1);
    const Eigen::Vector3i& tri = mesh.triangles[t];
    // p = (1 - sqrt(u)) a + sqrt(u) (1 - v) b + sqrt(u) v c is uniform over the triangle.
    const double r = std::sqrt(uniform(rng)), v = uniform(rng);
    g->points.push_back((1 - r) * mesh.vertices[size_t(tri[0])] + r * (1 - v) * mesh.vertices[size_t(tri[1])] +
                        r * v * mesh.vertices[size_t(tri[2])]);
    g->sample_triangle.push_back(int(t));
  }
}

Geometry LoadGeometry(const std::string& path, const SamplingOptions& sampling) {
  sampling.Check();
  std::error_code ec;
  if (!fs::is_regular_file(path, ec)) throw InputError(path + ": file not found");
  Geometry g;
  g.path = path;
  const std::string ext = LowerExtension(path);
  if (ext == ".pcd") {
    LoadCloud(path, &g);
  } else if (ext == ".ply") {
    if (PlyFaceCount(path) > 0) {
      LoadMesh(path, &g);
    } else {
      LoadCloud(path, &g);
    }
  } else if (ext == ".obj") {
    LoadMesh(path, &g);
  } else {
    throw InputError(path + ": unsupported format '" + ext +
                     "' (voom compare reads .ply, .pcd and .obj geometry, and .png images)");
  }
  if (g.is_mesh) {
    SampleMesh(sampling, &g);
    if (!(g.area > 0)) throw InputError(path + ": the mesh has no triangle of positive area");
  } else if (g.points.empty()) {
    throw InputError(path + ": no points (empty cloud" +
                     (g.dropped_non_finite > 0 ? ", every point is NaN or infinite)" : std::string(")")));
  }
  return g;
}

void TransformGeometry(const Eigen::Matrix4d& m, Geometry* g) {
  if (!m.allFinite()) throw ConfigError("compare: the transform is not finite");
  if (m.row(3) != Eigen::RowVector4d(0, 0, 0, 1)) throw ConfigError("compare: the transform's last row must be 0 0 0 1");
  const Eigen::Matrix3d a = m.topLeftCorner<3, 3>();
  const Eigen::Vector3d t = m.topRightCorner<3, 1>();
  for (Eigen::Vector3d& p : g->points) p = a * p + t;
  for (Eigen::Vector3d& v : g->mesh.vertices) v = a * v + t;
  const Eigen::Matrix3d normal_map = a.inverse().transpose();
  for (Eigen::Vector3d& n : g->mesh.normals) n = (normal_map * n).normalized();
  // Areas scale with the square of a similarity's scale.
  g->area *= std::pow(std::abs(a.determinant()), 2.0 / 3.0);
}

// Closest point on a triangle (Ericson, Real-Time Collision Detection, 5.1.5): the
// Voronoi region of p among the vertices, edges and face decides the closest feature.
double PointTriangleDistance(const Eigen::Vector3d& p, const Eigen::Vector3d& a, const Eigen::Vector3d& b,
                             const Eigen::Vector3d& c) {
  const Eigen::Vector3d ab = b - a, ac = c - a, ap = p - a;
  const double d1 = ab.dot(ap), d2 = ac.dot(ap);
  if (d1 <= 0 && d2 <= 0) return ap.norm();
  const Eigen::Vector3d bp = p - b;
  const double d3 = ab.dot(bp), d4 = ac.dot(bp);
  if (d3 >= 0 && d4 <= d3) return bp.norm();
  const double vc = d1 * d4 - d3 * d2;
  if (vc <= 0 && d1 >= 0 && d3 <= 0) return (p - (a + d1 / (d1 - d3) * ab)).norm();
  const Eigen::Vector3d cp = p - c;
  const double d5 = ab.dot(cp), d6 = ac.dot(cp);
  if (d6 >= 0 && d5 <= d6) return cp.norm();
  const double vb = d5 * d2 - d1 * d6;
  if (vb <= 0 && d2 >= 0 && d6 <= 0) return (p - (a + d2 / (d2 - d6) * ac)).norm();
  const double va = d3 * d6 - d5 * d4;
  if (va <= 0 && (d4 - d3) >= 0 && (d5 - d6) >= 0)
    return (p - (b + (d4 - d3) / ((d4 - d3) + (d5 - d6)) * (c - b))).norm();
  const double denom = va + vb + vc;
  if (!(std::abs(denom) > 0)) {  // degenerate triangle: its edges
    return std::min({(p - a).norm(), (p - b).norm(), (p - c).norm()});
  }
  const double v = vb / denom, w = vc / denom;
  return (p - (a + ab * v + ac * w)).norm();
}

std::vector<double> DistancesToSurface(const std::vector<Eigen::Vector3d>& queries, const Geometry& surface) {
  std::vector<double> distances(queries.size(), std::numeric_limits<double>::infinity());
  const long n = long(queries.size());
  if (!surface.is_mesh) return NearestNeighbourIndex(surface.points).Distances(queries);
  // The closest triangle from Open3D's BVH (float), its distance recomputed exactly.
  const TriangleMeshData& mesh = surface.mesh;
  const std::vector<long> closest = ClosestTriangles(mesh, queries);
#pragma omp parallel for schedule(static)
  for (long i = 0; i < n; ++i) {
    const long t = closest[size_t(i)];
    if (t < 0 || !queries[size_t(i)].allFinite()) continue;
    const Eigen::Vector3i& tri = mesh.triangles[size_t(t)];
    distances[size_t(i)] = PointTriangleDistance(queries[size_t(i)], mesh.vertices[size_t(tri[0])],
                                                 mesh.vertices[size_t(tri[1])], mesh.vertices[size_t(tri[2])]);
  }
  return distances;
}

DistanceStats SummariseDistances(std::vector<double> distances) {
  DistanceStats s;
  s.count = distances.size();
  if (distances.empty()) return s;
  std::sort(distances.begin(), distances.end());
  double sum = 0;
  for (double d : distances) sum += d;
  s.mean = sum / double(distances.size());
  s.median = Quantile(distances, 0.5);
  s.p90 = Quantile(distances, 0.9);
  s.max = distances.back();
  return s;
}

void CompareOptions::Check() const {
  if (taus.empty()) throw ConfigError("compare: --tau needs at least one distance");
  for (double tau : taus)
    if (!(std::isfinite(tau) && tau > 0)) throw ConfigError("compare: every --tau must be a positive distance in metres");
}

SurfaceComparison CompareSurfaces(const Geometry& ref, const Geometry& test, const CompareOptions& options) {
  options.Check();
  if (ref.points.empty() || test.points.empty())
    throw InputError((ref.points.empty() ? ref.path : test.path) + ": nothing to compare (no points)");
  SurfaceComparison c;
  c.test_to_ref = DistancesToSurface(test.points, ref);
  const std::vector<double> ref_to_test = DistancesToSurface(ref.points, test);
  c.accuracy = SummariseDistances(c.test_to_ref);
  c.completeness = SummariseDistances(ref_to_test);
  for (double tau : options.taus) {
    FScore f;
    f.tau = tau;
    const auto below = [tau](const std::vector<double>& d) {
      return double(std::count_if(d.begin(), d.end(), [tau](double x) { return x < tau; })) / double(d.size());
    };
    f.precision = below(c.test_to_ref);
    f.recall = below(ref_to_test);
    f.fscore = f.precision + f.recall > 0 ? 2 * f.precision * f.recall / (f.precision + f.recall) : 0;
    c.fscores.push_back(f);
  }
  c.chamfer = 0.5 * (c.accuracy.mean + c.completeness.mean);
  c.hausdorff = std::max(c.accuracy.max, c.completeness.max);
  return c;
}

void IcpOptions::Check() const {
  if (max_iterations < 1 || max_iterations > 1000) throw ConfigError("compare: --icp-iterations must be 1..1000");
  if (!(std::isfinite(max_correspondence_distance) && max_correspondence_distance > 0))
    throw ConfigError("compare: --icp-max-distance must be a positive distance");
  if (!(std::isfinite(voxel) && voxel > 0)) throw ConfigError("compare: --icp-voxel must be a positive distance");
  if (normal_neighbours < 3) throw ConfigError("compare: ICP normals need at least 3 neighbours");
}

IcpResult AlignIcp(const Geometry& ref, const Geometry& test, const IcpOptions& options,
                   const Eigen::Matrix4d& initial) {
  options.Check();
  if (!initial.allFinite()) throw ConfigError("compare: the initial transform is not finite");
  std::vector<Eigen::Vector3d> moved = test.points;
  const Eigen::Matrix3d a = initial.topLeftCorner<3, 3>();
  const Eigen::Vector3d t = initial.topRightCorner<3, 1>();
  for (Eigen::Vector3d& p : moved) p = a * p + t;
  const pcl::PointCloud<pcl::PointNormal>::Ptr target =
      WithNormals(ThinPoints(ref.points, options.voxel), options.normal_neighbours);
  const pcl::PointCloud<pcl::PointNormal>::Ptr source =
      WithNormals(ThinPoints(moved, options.voxel), options.normal_neighbours);
  IcpResult result;
  result.ref_points = target->size();
  result.test_points = source->size();
  constexpr size_t kMinPoints = 10;
  if (target->size() < kMinPoints || source->size() < kMinPoints) {
    throw InputError((target->size() < kMinPoints ? ref.path : test.path) + ": only " +
                     std::to_string(std::min(target->size(), source->size())) +
                     " points after thinning to --icp-voxel; too few for ICP");
  }
  // Point-to-plane (PCL's linear least-squares estimation on the target normals).
  pcl::IterativeClosestPointWithNormals<pcl::PointNormal, pcl::PointNormal> icp;
  icp.setInputSource(source);
  icp.setInputTarget(target);
  icp.setMaximumIterations(options.max_iterations);
  icp.setMaxCorrespondenceDistance(options.max_correspondence_distance);
  icp.setTransformationEpsilon(1e-10);
  icp.setEuclideanFitnessEpsilon(1e-12);
  pcl::PointCloud<pcl::PointNormal> aligned;
  icp.align(aligned);
  result.converged = icp.hasConverged();
  result.fitness = icp.getFitnessScore(options.max_correspondence_distance);
  result.ref_from_test = icp.getFinalTransformation().cast<double>() * initial;
  return result;
}

std::array<uint8_t, 3> DistanceColor(double distance, double max_distance) {
  const double t = std::isfinite(distance) && max_distance > 0 ? std::clamp(distance / max_distance, 0.0, 1.0) : 1.0;
  const auto byte = [](double x) { return uint8_t(std::lround(255 * std::clamp(x, 0.0, 1.0))); };
  if (t < 0.5) return {0, byte(2 * t), byte(1 - 2 * t)};
  return {byte(2 * t - 1), byte(2 - 2 * t), 0};
}

void WriteDistanceColoredPly(const std::string& path, const std::vector<Eigen::Vector3d>& points,
                             const std::vector<double>& distances, double max_distance) {
  if (points.size() != distances.size()) throw OutputError(path + ": one distance per point is needed");
  WriteFileAtomically(
      path,
      [&](std::ostream& out) {
        std::ostringstream scale;
        scale << max_distance;
        out << "ply\nformat binary_little_endian 1.0\n"
            << "comment voom compare: TEST coloured by distance to REF, blue 0 m, green " << max_distance / 2
            << " m, red >= " << scale.str() << " m\n"
            << "element vertex " << points.size() << "\n"
            << "property float x\nproperty float y\nproperty float z\n"
            << "property uchar red\nproperty uchar green\nproperty uchar blue\n"
            << "property float distance\nend_header\n";
        for (size_t i = 0; i < points.size(); ++i) {
          for (int d = 0; d < 3; ++d) PutLittleEndian<float>(out, float(points[i][d]));
          for (uint8_t c : DistanceColor(distances[i], max_distance)) PutLittleEndian<uint8_t>(out, c);
          PutLittleEndian<float>(out, float(distances[i]));
        }
      },
      /*binary=*/true);
}

}  // namespace voom
