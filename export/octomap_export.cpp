// OctoMap export (OcTree .bt + ColorOcTree .ot) and the octree reader.
#include <octomap/ColorOcTree.h>
#include <octomap/OcTree.h>

#include <cmath>
#include <filesystem>
#include <limits>
#include <optional>
#include <unordered_map>

#include "voom/core/atomic_file.h"
#include "voom/core/error.h"
#include "voom/core/progress.h"
#include "voom/export/export.h"
#include "voom/export/keyframe_depth.h"
#include "voom/export/readback.h"

namespace voom {

namespace fs = std::filesystem;

namespace {
struct ColorSum {
  uint64_t r = 0, g = 0, b = 0, n = 0;
};
}  // namespace

std::string ExportOctomap(const MapData& map, const std::string& sequence_dir,
                          const std::string& out_dir, const ExportOptions& options) {
  const double resolution = options.octomap_resolution;
  octomap::OcTree tree(resolution);
  octomap::ColorOcTree color_tree(resolution);
  const UndistortionLookup lookup(map.camera, options.pixel_stride);
  std::unordered_map<octomap::OcTreeKey, ColorSum, octomap::OcTreeKey::KeyHash> colors;

  std::optional<Progress> progress;
  if (options.show_progress) progress.emplace("octomap", map.keyframes.size());
  std::vector<ColoredPoint> points;
  octomap::Pointcloud scan;
  octomap::KeySet free_cells, occupied_cells;
  cv::Mat color, depth;
  size_t num_points = 0;
  for (size_t k = 0; k < map.keyframes.size(); ++k) {
    const KeyframeData& keyframe = map.keyframes[k];
    LoadKeyframeImages(map, sequence_dir, keyframe, &color, &depth);
    points.clear();
    // No far cut here: a reading beyond the ray length limit still clears the space in
    // front of it (octomap truncates the ray at max range and marks no endpoint).
    BackprojectKeyframe(depth, color, lookup, options.min_depth, std::numeric_limits<double>::max(),
                        keyframe.world_from_cam, &points);
    num_points += points.size();
    const Eigen::Vector3d origin_w = keyframe.world_from_cam.translation();
    const octomap::point3d origin(float(origin_w.x()), float(origin_w.y()), float(origin_w.z()));
    scan.clear();
    scan.reserve(points.size());
    for (const ColoredPoint& p : points) {
      scan.push_back(p.position.x(), p.position.y(), p.position.z());
      if ((p.position.cast<double>() - origin_w).norm() > options.octomap_max_range) continue;
      octomap::OcTreeKey key;
      if (!tree.coordToKeyChecked(p.position.x(), p.position.y(), p.position.z(), key)) continue;
      ColorSum& sum = colors[key];
      sum.r += p.rgb[0];
      sum.g += p.rgb[1];
      sum.b += p.rgb[2];
      ++sum.n;
    }
    // One ray cast per occupied voxel instead of per pixel (discretised update: many
    // pixels end in the same 5 cm voxel), shared by both trees: same resolution, same
    // keys. This is what insertPointCloud(..., discretize = true) does internally.
    free_cells.clear();
    occupied_cells.clear();
    tree.computeDiscreteUpdate(scan, origin, free_cells, occupied_cells, options.octomap_max_range);
    for (const octomap::OcTreeKey& key : free_cells) {
      tree.updateNode(key, false, /*lazy_eval=*/true);
      color_tree.updateNode(key, false, true);
    }
    for (const octomap::OcTreeKey& key : occupied_cells) {
      tree.updateNode(key, true, true);
      color_tree.updateNode(key, true, true);
    }
    if (progress) progress->Update(k + 1);
  }
  if (progress) progress->Finish();
  for (const auto& [key, sum] : colors) {
    octomap::ColorOcTreeNode* node = color_tree.search(key);
    if (node == nullptr || !color_tree.isNodeOccupied(node)) continue;
    color_tree.setNodeColor(key, uint8_t(sum.r / sum.n), uint8_t(sum.g / sum.n), uint8_t(sum.b / sum.n));
  }
  tree.updateInnerOccupancy();
  tree.prune();
  // ColorOcTree::updateInnerOccupancy also averages the children's colours upwards.
  color_tree.updateInnerOccupancy();
  color_tree.prune();

  {
    AtomicPath bt((fs::path(out_dir) / "octomap.bt").string());
    if (!tree.writeBinary(bt.temp())) throw OutputError(bt.target() + ": OctoMap write failed");
    bt.Commit();
  }
  {
    AtomicPath ot((fs::path(out_dir) / "octomap_color.ot").string());
    if (!color_tree.write(ot.temp())) throw OutputError(ot.target() + ": OctoMap write failed");
    ot.Commit();
  }
  size_t occupied = 0, free = 0;
  for (auto it = tree.begin_leafs(), end = tree.end_leafs(); it != end; ++it) {
    (tree.isNodeOccupied(*it) ? occupied : free)++;
  }
  return std::to_string(num_points) + " depth points -> " + std::to_string(occupied) + " occupied + " +
         std::to_string(free) + " free leaves of " + std::to_string(resolution) + " m";
}

struct OctreeFile::Impl {
  std::unique_ptr<octomap::OcTree> tree;
  std::unique_ptr<octomap::ColorOcTree> color_tree;

  template <typename F>
  auto Visit(F&& f) const {
    return tree ? f(*tree) : f(*color_tree);
  }
};

OctreeFile::OctreeFile(const std::string& path) : impl_(std::make_unique<Impl>()) {
  std::error_code ec;
  if (!fs::is_regular_file(path, ec)) throw InputError(path + ": OctoMap file not found");
  if (fs::path(path).extension() == ".bt") {
    impl_->tree = std::make_unique<octomap::OcTree>(0.1);
    if (!impl_->tree->readBinary(path)) throw InputError(path + ": not a readable OctoMap binary (.bt) file");
    return;
  }
  std::unique_ptr<octomap::AbstractOcTree> tree(octomap::AbstractOcTree::read(path));
  if (!tree) throw InputError(path + ": not a readable OctoMap (.ot) file");
  if (auto* t = dynamic_cast<octomap::ColorOcTree*>(tree.get())) {
    tree.release();
    impl_->color_tree.reset(t);
  } else if (auto* t2 = dynamic_cast<octomap::OcTree*>(tree.get())) {
    tree.release();
    impl_->tree.reset(t2);
  } else {
    throw InputError(path + ": unsupported OctoMap tree type " + tree->getTreeType());
  }
}

OctreeFile::~OctreeFile() = default;
OctreeFile::OctreeFile(OctreeFile&&) noexcept = default;

std::string OctreeFile::tree_type() const {
  return impl_->Visit([](const auto& t) { return t.getTreeType(); });
}
double OctreeFile::resolution() const {
  return impl_->Visit([](const auto& t) { return t.getResolution(); });
}
size_t OctreeFile::num_leaf_nodes() const {
  return impl_->Visit([](const auto& t) { return t.getNumLeafNodes(); });
}

std::optional<double> OctreeFile::Occupancy(const Eigen::Vector3d& point) const {
  return impl_->Visit([&](const auto& t) -> std::optional<double> {
    const auto* node = t.search(point.x(), point.y(), point.z());
    if (node == nullptr) return std::nullopt;
    return node->getOccupancy();
  });
}

std::vector<OctreeFile::Leaf> OctreeFile::OccupiedLeaves() const {
  std::vector<Leaf> leaves;
  if (impl_->tree) {
    const auto& t = *impl_->tree;
    for (auto it = t.begin_leafs(), end = t.end_leafs(); it != end; ++it) {
      if (!t.isNodeOccupied(*it)) continue;
      leaves.push_back({{it.getX(), it.getY(), it.getZ()}, it.getSize(), it->getOccupancy(), {}});
    }
  } else {
    const auto& t = *impl_->color_tree;
    for (auto it = t.begin_leafs(), end = t.end_leafs(); it != end; ++it) {
      if (!t.isNodeOccupied(*it)) continue;
      const octomap::ColorOcTreeNode::Color c = it->getColor();
      leaves.push_back({{it.getX(), it.getY(), it.getZ()}, it.getSize(), it->getOccupancy(), {c.r, c.g, c.b}});
    }
  }
  return leaves;
}

size_t OctreeFile::NumFreeLeaves() const {
  return impl_->Visit([](const auto& t) {
    size_t n = 0;
    for (auto it = t.begin_leafs(), end = t.end_leafs(); it != end; ++it) n += !t.isNodeOccupied(*it);
    return n;
  });
}

}  // namespace voom
