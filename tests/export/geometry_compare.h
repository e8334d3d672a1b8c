#pragma once
// Comparison of exported clouds and meshes (reusable by any test): point counts,
// bounding boxes, Chamfer and Hausdorff distances between vertex sets, each against a
// stated tolerance, with a readable report of what differs.
//
// The distances are voom compare's (voom/export/compare.h, PCL KD-tree):
//   d(x, B)   = distance from x to its nearest point of B
//   Chamfer   = (mean_{a in A} d(a, B) + mean_{b in B} d(b, A)) / 2
//   Hausdorff = max(max_{a in A} d(a, B), max_{b in B} d(b, A))
#include <cstddef>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace voom::test {

struct GeometryTolerance {
  double count_relative = 0.02;  // |n_a - n_b| / n_b
  double bbox = 0.01;            // metres, per corner coordinate
  double chamfer = 0.002;        // metres
  double hausdorff = 0.02;       // metres
  double triangles_relative = 0.02;  // meshes only
};

struct GeometryComparison {
  size_t count_a = 0, count_b = 0;
  size_t triangles_a = 0, triangles_b = 0;
  Eigen::AlignedBox3d box_a, box_b;
  double mean_a_to_b = 0, mean_b_to_a = 0, max_a_to_b = 0, max_b_to_a = 0;
  double chamfer = 0, hausdorff = 0;
  bool ok = true;
  std::string report;  // every measure, and which ones fail
};

GeometryComparison ComparePointSets(const std::vector<Eigen::Vector3d>& a,
                                    const std::vector<Eigen::Vector3d>& b,
                                    const GeometryTolerance& tolerance);

// Reads two files of the same kind with the exporters' reference readers (PCL for .pcd
// and point-cloud .ply, Open3D for meshes) and compares them. `mesh` selects the Open3D
// mesh reader and adds the triangle count to the comparison.
GeometryComparison CompareGeometryFiles(const std::string& a, const std::string& b, bool mesh,
                                        const GeometryTolerance& tolerance);

}  // namespace voom::test
