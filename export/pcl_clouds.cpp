// Sparse and dense point clouds through PCL (PCD binary + PLY), and the cloud reader.
#include <pcl/filters/voxel_grid.h>
#include <pcl/io/pcd_io.h>
#include <pcl/io/ply_io.h>
#include <pcl/point_cloud.h>
#include <pcl/point_types.h>
#include <pcl/common/common.h>
#include <pcl/conversions.h>

#include <cctype>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <optional>

#include "voom/core/atomic_file.h"
#include "voom/core/error.h"
#include "voom/core/progress.h"
#include "voom/export/export.h"
#include "voom/export/keyframe_depth.h"
#include "voom/export/readback.h"

namespace voom {

namespace fs = std::filesystem;

namespace {

using CloudRGB = pcl::PointCloud<pcl::PointXYZRGB>;
using CloudRGBL = pcl::PointCloud<pcl::PointXYZRGBL>;

// PCL's writers refuse an empty cloud ("no data"), yet a map without points is valid
// input: write the empty files by hand so every product still exists.
void WriteEmptyCloudFiles(const std::string& pcd_path, const std::string& ply_path, bool labels) {
  WriteFileAtomically(pcd_path, [&](std::ostream& out) {
    out << "# .PCD v0.7 - Point Cloud Data file format\nVERSION 0.7\n"
        << (labels ? "FIELDS x y z rgb label\nSIZE 4 4 4 4 4\nTYPE F F F U U\nCOUNT 1 1 1 1 1\n"
                   : "FIELDS x y z rgb\nSIZE 4 4 4 4\nTYPE F F F U\nCOUNT 1 1 1 1\n")
        << "WIDTH 0\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS 0\nDATA binary\n";
  });
  WriteFileAtomically(ply_path, [&](std::ostream& out) {
    out << "ply\nformat binary_little_endian 1.0\nelement vertex 0\n"
        << "property float x\nproperty float y\nproperty float z\n"
        << "property uchar red\nproperty uchar green\nproperty uchar blue\n"
        << (labels ? "property uint label\n" : "") << "end_header\n";
  });
}

template <typename Cloud>
void SaveCloudFiles(const Cloud& cloud, const std::string& pcd_path, const std::string& ply_path,
                    bool labels) {
  if (cloud.empty()) {
    WriteEmptyCloudFiles(pcd_path, ply_path, labels);
    return;
  }
  {
    AtomicPath pcd(pcd_path);
    if (pcl::io::savePCDFileBinary(pcd.temp(), cloud) != 0) throw OutputError(pcd_path + ": PCD write failed");
    pcd.Commit();
  }
  {
    AtomicPath ply(ply_path);
    // No "camera" element: PCL's own reader warns about it and other tools ignore it.
    pcl::PLYWriter writer;
    if (writer.write(ply.temp(), cloud, /*binary=*/true, /*use_camera=*/false) != 0) {
      throw OutputError(ply_path + ": PLY write failed");
    }
    ply.Commit();
  }
}

// pcl::VoxelGrid with a guard: PCL indexes voxels with 32-bit integers and silently
// returns the input unfiltered when the grid would overflow (a 1 cm grid over a 20 m
// scene does). Larger clouds are split at a voxel boundary of their longest axis, so a
// voxel never straddles two halves, and filtered piecewise.
void VoxelFilter(const CloudRGB& input, double leaf, CloudRGB* output) {
  output->clear();
  if (input.empty()) return;
  pcl::PointXYZRGB min_p, max_p;
  pcl::getMinMax3D(input, min_p, max_p);
  const Eigen::Array3d extent =
      ((max_p.getVector3fMap() - min_p.getVector3fMap()).cast<double>().array() / leaf).floor() + 1;
  if (extent.prod() < 0.5 * double(std::numeric_limits<int32_t>::max())) {
    pcl::VoxelGrid<pcl::PointXYZRGB> grid;
    grid.setInputCloud(input.makeShared());
    grid.setLeafSize(float(leaf), float(leaf), float(leaf));
    grid.filter(*output);
    return;
  }
  int axis = 0;
  extent.maxCoeff(&axis);
  const float split = float(leaf * std::floor(0.5 * (min_p.getVector3fMap()[axis] +
                                                     max_p.getVector3fMap()[axis]) / leaf));
  CloudRGB low, high, low_out, high_out;
  for (const pcl::PointXYZRGB& p : input) (p.getVector3fMap()[axis] < split ? low : high).push_back(p);
  if (low.empty() || high.empty()) {  // cannot split further (degenerate); keep as is
    *output = input;
    return;
  }
  VoxelFilter(low, leaf, &low_out);
  VoxelFilter(high, leaf, &high_out);
  *output = low_out;
  *output += high_out;
}

}  // namespace

std::string ExportSparseCloud(const MapData& map, const std::string& out_dir) {
  CloudRGB cloud;
  cloud.reserve(map.points.size());
  for (const MapPointData& point : map.points) {
    if (!point.position.allFinite()) continue;
    pcl::PointXYZRGB p(point.color[0], point.color[1], point.color[2]);
    p.getVector3fMap() = point.position.cast<float>();
    cloud.push_back(p);
  }
  cloud.width = uint32_t(cloud.size());
  cloud.height = 1;
  cloud.is_dense = true;
  SaveCloudFiles(cloud, (fs::path(out_dir) / "sparse.pcd").string(),
                 (fs::path(out_dir) / "sparse.ply").string(), false);
  return std::to_string(cloud.size()) + " points";
}

std::string ExportDenseCloud(const MapData& map, const std::string& sequence_dir,
                             const std::string& out_dir, const ExportOptions& options) {
  const UndistortionLookup lookup(map.camera, options.pixel_stride);
  // Raw points are filtered per keyframe (so each keyframe counts once per voxel), then
  // the accumulated cloud is re-fused whenever it grows past this size, which bounds
  // memory for long sequences; voxel centroids stay inside their voxel either way.
  constexpr size_t kRefuseAbove = 4'000'000;
  CloudRGB fused, frame_cloud, frame_filtered, refused;
  std::vector<ColoredPoint> points;
  size_t raw_points = 0;
  std::optional<Progress> progress;
  if (options.show_progress) progress.emplace("dense cloud", map.keyframes.size());
  cv::Mat color, depth;
  for (size_t k = 0; k < map.keyframes.size(); ++k) {
    const KeyframeData& keyframe = map.keyframes[k];
    LoadKeyframeImages(map, sequence_dir, keyframe, &color, &depth);
    points.clear();
    BackprojectKeyframe(depth, color, lookup, options.min_depth, options.max_depth,
                        keyframe.world_from_cam, &points);
    raw_points += points.size();
    frame_cloud.clear();
    frame_cloud.reserve(points.size());
    for (const ColoredPoint& cp : points) {
      pcl::PointXYZRGB p(cp.rgb[0], cp.rgb[1], cp.rgb[2]);
      p.getVector3fMap() = cp.position;
      frame_cloud.push_back(p);
    }
    VoxelFilter(frame_cloud, options.dense_voxel, &frame_filtered);
    fused += frame_filtered;
    if (fused.size() > kRefuseAbove) {
      VoxelFilter(fused, options.dense_voxel, &refused);
      fused.swap(refused);
    }
    if (progress) progress->Update(k + 1);
  }
  VoxelFilter(fused, options.dense_voxel, &refused);
  fused.swap(refused);
  fused.width = uint32_t(fused.size());
  fused.height = 1;
  fused.is_dense = true;
  if (progress) progress->Finish();

  const std::string pcd_path = (fs::path(out_dir) / "dense.pcd").string();
  const std::string ply_path = (fs::path(out_dir) / "dense.ply").string();
  std::string summary = std::to_string(raw_points) + " depth points -> " + std::to_string(fused.size()) +
                        " voxels of " + std::to_string(options.dense_voxel) + " m";
  if (!options.label_objects) {
    SaveCloudFiles(fused, pcd_path, ply_path, false);
    return summary;
  }

  // Labels: object id + 1 of the ellipsoid (grown by label_margin) a point lies in; where
  // ellipsoids overlap, the one with the smallest normalised radius |R^T (x - c) / axes|.
  struct Shape {
    Eigen::Matrix3f object_from_world;
    Eigen::Vector3f center, inv_axes;
    float bound_sq;
    uint32_t label;
  };
  std::vector<Shape> shapes;
  for (const ObjectData& object : map.objects) {
    if (!object.center.allFinite() || !object.axes.allFinite() || !(object.axes.minCoeff() > 0)) continue;
    const Eigen::Vector3f axes = (object.axes.array() + options.label_margin).matrix().cast<float>();
    shapes.push_back({object.rotation.normalized().toRotationMatrix().transpose().cast<float>(),
                      object.center.cast<float>(), axes.cwiseInverse(), axes.maxCoeff() * axes.maxCoeff(),
                      uint32_t(object.id + 1)});
  }
  CloudRGBL labelled;
  labelled.reserve(fused.size());
  size_t num_labelled = 0;
  for (const pcl::PointXYZRGB& p : fused) {
    pcl::PointXYZRGBL q;
    q.getVector3fMap() = p.getVector3fMap();
    q.r = p.r;
    q.g = p.g;
    q.b = p.b;
    q.a = 255;
    q.label = 0;
    float best = 1.0f;
    for (const Shape& shape : shapes) {
      const Eigen::Vector3f d = p.getVector3fMap() - shape.center;
      if (d.squaredNorm() > shape.bound_sq) continue;
      const float radius = (shape.object_from_world * d).cwiseProduct(shape.inv_axes).squaredNorm();
      if (radius <= best) {
        best = radius;
        q.label = shape.label;
      }
    }
    num_labelled += q.label != 0;
    labelled.push_back(q);
  }
  labelled.width = uint32_t(labelled.size());
  labelled.height = 1;
  labelled.is_dense = true;
  SaveCloudFiles(labelled, pcd_path, ply_path, true);
  return summary + ", " + std::to_string(num_labelled) + " labelled";
}

CloudData ReadPointCloudFile(const std::string& path) {
  std::error_code ec;
  if (!fs::is_regular_file(path, ec)) throw InputError(path + ": cloud file not found");
  pcl::PCLPointCloud2 blob;
  std::string ext = fs::path(path).extension().string();
  for (char& c : ext) c = char(std::tolower(static_cast<unsigned char>(c)));  // CLOUD.PCD too
  int status = -1;
  if (ext == ".pcd") {
    status = pcl::io::loadPCDFile(path, blob);
  } else if (ext == ".ply") {
    status = pcl::io::loadPLYFile(path, blob);
  } else {
    throw InputError(path + ": not a .pcd or .ply file");
  }
  if (status < 0) throw InputError(path + ": PCL cannot read it");
  CloudData data;
  bool has_rgb = false, has_label = false;
  for (const pcl::PCLPointField& field : blob.fields) {
    data.fields.push_back(field.name);
    has_rgb |= field.name == "rgb" || field.name == "rgba";
    has_label |= field.name == "label";
  }
  if (blob.width * blob.height == 0) return data;
  pcl::PointCloud<pcl::PointXYZ> xyz;
  pcl::fromPCLPointCloud2(blob, xyz);
  for (const auto& p : xyz) data.points.push_back(p.getVector3fMap());
  if (has_rgb) {
    CloudRGB rgb;
    pcl::fromPCLPointCloud2(blob, rgb);
    for (const auto& p : rgb) data.colors.push_back({p.r, p.g, p.b});
  }
  if (has_label) {
    pcl::PointCloud<pcl::PointXYZL> labels;
    pcl::fromPCLPointCloud2(blob, labels);
    for (const auto& p : labels) data.labels.push_back(p.label);
  }
  return data;
}

}  // namespace voom
