#include "export/geometry_compare.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>

#include "voom/export/compare.h"
#include "voom/export/readback.h"

namespace voom::test {

namespace {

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
    Geometry geometry_a, geometry_b;
    geometry_a.points = a;
    geometry_b.points = b;
    const SurfaceComparison s = CompareSurfaces(geometry_b, geometry_a, CompareOptions());
    c.mean_a_to_b = s.accuracy.mean;
    c.max_a_to_b = s.accuracy.max;
    c.mean_b_to_a = s.completeness.mean;
    c.max_b_to_a = s.completeness.max;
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
