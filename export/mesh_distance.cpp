// Closest triangles through Open3D's RaycastingScene (an Embree BVH), kept apart from
// compare.cpp so the tensor headers stay in one translation unit.
#include <open3d/core/Tensor.h>
#include <open3d/t/geometry/RaycastingScene.h>

#include <algorithm>
#include <limits>

#include "voom/export/compare.h"

namespace voom {

std::vector<long> ClosestTriangles(const TriangleMeshData& mesh, const std::vector<Eigen::Vector3d>& queries) {
  namespace core = open3d::core;
  std::vector<long> closest(queries.size(), -1);
  if (mesh.triangles.empty() || queries.empty()) return closest;
  // Embree works in float: coordinates relative to the mesh's first vertex keep the
  // rounding at the scale of the scene, not of its distance from the origin.
  const Eigen::Vector3d origin = mesh.vertices.front();
  std::vector<float> vertices(3 * mesh.vertices.size());
  for (size_t i = 0; i < mesh.vertices.size(); ++i)
    for (int d = 0; d < 3; ++d) vertices[3 * i + size_t(d)] = float(mesh.vertices[i][d] - origin[d]);
  // Degenerate triangles are left out: Open3D's closest-point query divides by their
  // squared edge lengths and normal length in float, and a 0/0 there aborts it (an Eigen
  // assertion in the library). Marching cubes makes slivers whose vertices coincide in
  // float; any triangle with an edge under 1 um or a float area under 1e-12 m^2 is skipped.
  // Their points lie within that of their neighbours' edges in the meshes voom reads.
  std::vector<uint32_t> triangles;
  std::vector<long> kept;
  triangles.reserve(3 * mesh.triangles.size());
  const auto at = [&](int index) {
    return Eigen::Vector3f(vertices[3 * size_t(index)], vertices[3 * size_t(index) + 1], vertices[3 * size_t(index) + 2]);
  };
  for (size_t i = 0; i < mesh.triangles.size(); ++i) {
    const Eigen::Vector3i& t = mesh.triangles[i];
    const Eigen::Vector3f a = at(t[0]), b = at(t[1]), c = at(t[2]);
    const float min_edge = std::min({(b - a).squaredNorm(), (c - b).squaredNorm(), (a - c).squaredNorm()});
    const float doubled_area = (b - a).cross(c - a).norm();
    if (!(min_edge >= 1e-12f && doubled_area >= 2e-12f)) continue;
    kept.push_back(long(i));
    for (int d = 0; d < 3; ++d) triangles.push_back(uint32_t(t[d]));
  }
  if (kept.empty()) return closest;
  std::vector<float> points(3 * queries.size());
  // Non-finite queries would reach Embree as NaN: they are asked at the origin and dropped.
  for (size_t i = 0; i < queries.size(); ++i)
    for (int d = 0; d < 3; ++d)
      points[3 * i + size_t(d)] = queries[i].allFinite() ? float(queries[i][d] - origin[d]) : 0.0f;
  open3d::t::geometry::RaycastingScene scene;
  scene.AddTriangles(core::Tensor(vertices, {long(mesh.vertices.size()), 3}, core::Float32),
                     core::Tensor(triangles, {long(kept.size()), 3}, core::UInt32));
  const auto result =
      scene.ComputeClosestPoints(core::Tensor(points, {long(queries.size()), 3}, core::Float32));
  const core::Tensor ids = result.at("primitive_ids").Contiguous();
  const uint32_t* id = ids.GetDataPtr<uint32_t>();
  for (size_t i = 0; i < queries.size(); ++i) {
    if (id[i] < kept.size() && queries[i].allFinite()) closest[i] = kept[id[i]];
  }
  return closest;
}

}  // namespace voom
