#pragma once
// Readers for the exported files through the libraries that wrote them (PCL, OctoMap,
// Open3D), returning plain data, so tests and tools check the files with the
// reference readers without seeing PCL / OctoMap / Open3D headers themselves.
#include <array>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "voom/export/ellipsoid_mesh.h"

namespace voom {

struct CloudData {
  std::vector<Eigen::Vector3f> points;
  std::vector<std::array<uint8_t, 3>> colors;  // RGB; empty when the file has none
  std::vector<uint32_t> labels;                // empty when the file has no label field
  std::vector<std::string> fields;             // field names as PCL reports them
};

// .pcd or .ply through pcl::io. Throws InputError naming the file.
CloudData ReadPointCloudFile(const std::string& path);

// .ply / .obj through open3d::io::ReadTriangleMesh. Colours are converted to 0..255.
// Throws InputError naming the file.
TriangleMeshData ReadTriangleMeshFile(const std::string& path);

// An OctoMap file: .bt (binary OcTree) or .ot (any tree, e.g. ColorOcTree).
class OctreeFile {
 public:
  // Throws InputError naming the file.
  explicit OctreeFile(const std::string& path);
  ~OctreeFile();
  OctreeFile(OctreeFile&&) noexcept;

  std::string tree_type() const;  // "OcTree", "ColorOcTree"
  double resolution() const;
  size_t num_leaf_nodes() const;
  // Occupancy probability of the leaf holding `point`, nullopt when unknown.
  std::optional<double> Occupancy(const Eigen::Vector3d& point) const;

  struct Leaf {
    Eigen::Vector3d center;
    double size = 0;
    double occupancy = 0;
    std::array<uint8_t, 3> color{};  // ColorOcTree only
  };
  // Leaves whose occupancy is above the tree's threshold.
  std::vector<Leaf> OccupiedLeaves() const;
  size_t NumFreeLeaves() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace voom
