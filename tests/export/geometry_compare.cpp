#include "export/geometry_compare.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>

#include "voom/export/readback.h"

namespace voom::test {

NearestNeighbour::NearestNeighbour(const std::vector<Eigen::Vector3d>& points, double cell_size)
    : points_(points), cell_(cell_size) {
  Eigen::AlignedBox3d box;
  for (size_t i = 0; i < points_.size(); ++i) {
    cells_[Key(points_[i])].push_back(int(i));
    box.extend(points_[i]);
  }
  if (!points_.empty()) max_ring_ = int(std::ceil(box.diagonal().maxCoeff() / cell_)) + 2;
}

Eigen::Vector3i NearestNeighbour::Key(const Eigen::Vector3d& p) const {
  return (p / cell_).array().floor().cast<int>();
}

double NearestNeighbour::Distance(const Eigen::Vector3d& query) const {
  double best_sq = std::numeric_limits<double>::infinity();
  if (points_.empty()) return best_sq;
  const Eigen::Vector3i center = Key(query);
  // Cells in ring r (Chebyshev cell distance r) are at least (r - 1) * cell away, so
  // once that exceeds the best distance found, no later ring can improve it. Beyond
  // max_ring_ the rings have left the points' bounding box.
  const int far_ring = max_ring_ + int(std::ceil(
                                       (query - points_.front()).cwiseAbs().maxCoeff() / cell_));
  // Far from the points the rings hold more (empty) cells than there are points: from
  // there a linear scan is cheaper and just as exact.
  size_t cells_scanned = 0;
  for (int r = 0; r <= far_ring; ++r) {
    if (r > 0 && (r - 1) * cell_ > std::sqrt(best_sq)) break;
    cells_scanned += size_t(24) * r * r + 2;
    if (cells_scanned > 4 * points_.size() + 64) {
      for (const Eigen::Vector3d& p : points_) best_sq = std::min(best_sq, (p - query).squaredNorm());
      break;
    }
    for (int dx = -r; dx <= r; ++dx) {
      for (int dy = -r; dy <= r; ++dy) {
        const bool face = std::abs(dx) == r || std::abs(dy) == r;
        for (int dz = -r; dz <= r; dz += (face ? 1 : std::max(1, 2 * r))) {
          const auto it = cells_.find(center + Eigen::Vector3i(dx, dy, dz));
          if (it == cells_.end()) continue;
          for (int i : it->second) best_sq = std::min(best_sq, (points_[i] - query).squaredNorm());
        }
      }
    }
  }
  return std::sqrt(best_sq);
}

namespace {

void Directed(const std::vector<Eigen::Vector3d>& from, const NearestNeighbour& to, double* mean,
              double* max) {
  double sum = 0;
  *max = 0;
  for (const Eigen::Vector3d& p : from) {
    const double d = to.Distance(p);
    sum += d;
    *max = std::max(*max, d);
  }
  *mean = from.empty() ? 0 : sum / double(from.size());
}

std::string BoxText(const Eigen::AlignedBox3d& box) {
  if (box.isEmpty()) return "(empty)";
  std::ostringstream s;
  s.precision(4);
  s << "[" << box.min().transpose() << "] - [" << box.max().transpose() << "]";
  return s.str();
}

}  // namespace

GeometryComparison ComparePointSets(const std::vector<Eigen::Vector3d>& a,
                                    const std::vector<Eigen::Vector3d>& b,
                                    const GeometryTolerance& tol) {
  GeometryComparison c;
  c.count_a = a.size();
  c.count_b = b.size();
  for (const auto& p : a) c.box_a.extend(p);
  for (const auto& p : b) c.box_b.extend(p);
  std::ostringstream report;
  report.precision(5);
  std::vector<std::string> failures;
  const double count_diff = std::abs(double(c.count_a) - double(c.count_b)) / std::max<double>(1, c.count_b);
  report << "points " << c.count_a << " vs " << c.count_b << " (relative " << count_diff << ", tol "
         << tol.count_relative << ")\n";
  if (count_diff > tol.count_relative) failures.push_back("point count");
  report << "bbox a " << BoxText(c.box_a) << "\nbbox b " << BoxText(c.box_b) << "\n";
  if (c.box_a.isEmpty() != c.box_b.isEmpty()) {
    failures.push_back("bounding box (one set empty)");
  } else if (!c.box_a.isEmpty()) {
    const double corner = std::max((c.box_a.min() - c.box_b.min()).cwiseAbs().maxCoeff(),
                                   (c.box_a.max() - c.box_b.max()).cwiseAbs().maxCoeff());
    report << "bbox corner difference " << corner << " m (tol " << tol.bbox << ")\n";
    if (corner > tol.bbox) failures.push_back("bounding box");
  }
  if (!a.empty() && !b.empty()) {
    // Cells of about the expected spacing keep the rings short.
    const double cell = std::max(1e-3, std::max(c.box_b.diagonal().norm(), 1e-3) /
                                           std::cbrt(double(std::max<size_t>(b.size(), 1))) / 2);
    const NearestNeighbour nn_b(b, cell), nn_a(a, cell);
    Directed(a, nn_b, &c.mean_a_to_b, &c.max_a_to_b);
    Directed(b, nn_a, &c.mean_b_to_a, &c.max_b_to_a);
    c.chamfer = 0.5 * (c.mean_a_to_b + c.mean_b_to_a);
    c.hausdorff = std::max(c.max_a_to_b, c.max_b_to_a);
    report << "chamfer " << c.chamfer << " m (a->b " << c.mean_a_to_b << ", b->a " << c.mean_b_to_a
           << "; tol " << tol.chamfer << ")\nhausdorff " << c.hausdorff << " m (a->b " << c.max_a_to_b
           << ", b->a " << c.max_b_to_a << "; tol " << tol.hausdorff << ")\n";
    if (c.chamfer > tol.chamfer) failures.push_back("chamfer distance");
    if (c.hausdorff > tol.hausdorff) failures.push_back("hausdorff distance");
  }
  c.ok = failures.empty();
  report << (c.ok ? "OK" : "DIFFERS in:");
  for (const auto& f : failures) report << " " << f << ";";
  c.report = report.str();
  return c;
}

GeometryComparison CompareGeometryFiles(const std::string& a, const std::string& b, bool mesh,
                                        const GeometryTolerance& tol) {
  if (!mesh) {
    const auto to_double = [](const CloudData& cloud) {
      std::vector<Eigen::Vector3d> points;
      for (const auto& p : cloud.points) points.push_back(p.cast<double>());
      return points;
    };
    GeometryComparison c =
        ComparePointSets(to_double(ReadPointCloudFile(a)), to_double(ReadPointCloudFile(b)), tol);
    c.report = a + " vs " + b + ":\n" + c.report;
    return c;
  }
  const TriangleMeshData mesh_a = ReadTriangleMeshFile(a), mesh_b = ReadTriangleMeshFile(b);
  GeometryComparison c = ComparePointSets(mesh_a.vertices, mesh_b.vertices, tol);
  c.triangles_a = mesh_a.triangles.size();
  c.triangles_b = mesh_b.triangles.size();
  const double diff = std::abs(double(c.triangles_a) - double(c.triangles_b)) /
                      std::max<double>(1, c.triangles_b);
  std::ostringstream extra;
  extra << "\ntriangles " << c.triangles_a << " vs " << c.triangles_b << " (relative " << diff << ", tol "
        << tol.triangles_relative << ")";
  if (diff > tol.triangles_relative) {
    c.ok = false;
    extra << " DIFFERS in: triangle count;";
  }
  c.report = a + " vs " + b + ":\n" + c.report + extra.str();
  return c;
}

}  // namespace voom::test
