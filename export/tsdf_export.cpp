// Dense TSDF mesh through Open3D's ScalableTSDFVolume, and the mesh reader.
#include <open3d/camera/PinholeCameraIntrinsic.h>
#include <open3d/geometry/Image.h>
#include <open3d/geometry/RGBDImage.h>
#include <open3d/geometry/TriangleMesh.h>
#include <open3d/io/TriangleMeshIO.h>
#include <open3d/pipelines/integration/ScalableTSDFVolume.h>
#include <open3d/utility/Logging.h>

#include <opencv2/imgproc.hpp>

#include <cmath>
#include <cstring>
#include <filesystem>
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

// Open3D prints warnings (e.g. on an empty volume) on stdout; ours go through errors.
void QuietOpen3D() { open3d::utility::SetVerbosityLevel(open3d::utility::VerbosityLevel::Error); }

void CopyToOpen3D(const cv::Mat& image, int channels, int bytes, open3d::geometry::Image* out) {
  out->Prepare(image.cols, image.rows, channels, bytes);
  const size_t row_bytes = size_t(image.cols) * channels * bytes;
  for (int v = 0; v < image.rows; ++v) {
    std::memcpy(out->data_.data() + v * row_bytes, image.ptr(v), row_bytes);
  }
}

}  // namespace

std::string ExportTsdfMesh(const MapData& map, const std::string& sequence_dir,
                           const std::string& out_dir, const ExportOptions& options) {
  QuietOpen3D();
  namespace integration = open3d::pipelines::integration;
  integration::ScalableTSDFVolume volume(options.tsdf_voxel, options.tsdf_sdf_trunc,
                                         integration::TSDFVolumeColorType::RGB8);
  const PinholeCamera& camera = map.camera;
  // Open3D integrates an ideal pinhole image, so colour and depth are first resampled
  // onto the undistorted grid (same K): bilinear for colour, nearest for depth, since
  // blending depth across an object edge would invent surfaces between fore- and
  // background.
  cv::Mat map_u, map_v;
  const bool distorted = camera.HasDistortion();
  if (distorted) UndistortRemapMaps(camera, &map_u, &map_v);
  const open3d::camera::PinholeCameraIntrinsic intrinsic(camera.width, camera.height, camera.fx, camera.fy,
                                                         camera.cx, camera.cy);

  std::optional<Progress> progress;
  if (options.show_progress) progress.emplace("tsdf", map.keyframes.size());
  cv::Mat color, depth, color_ideal, depth_ideal, rgb;
  open3d::geometry::Image o3d_color, o3d_depth;
  for (size_t k = 0; k < map.keyframes.size(); ++k) {
    const KeyframeData& keyframe = map.keyframes[k];
    LoadKeyframeImages(map, sequence_dir, keyframe, &color, &depth);
    if (distorted) {
      cv::remap(color, color_ideal, map_u, map_v, cv::INTER_LINEAR, cv::BORDER_CONSTANT);
      cv::remap(depth, depth_ideal, map_u, map_v, cv::INTER_NEAREST, cv::BORDER_CONSTANT);
    } else {
      color_ideal = color;
      depth_ideal = depth.clone();
    }
    // Open3D cuts only far readings (depth_trunc); the near cut is ours.
    cv::Mat too_near = depth_ideal < options.min_depth;
    depth_ideal.setTo(0.0f, too_near);
    cv::cvtColor(color_ideal, rgb, cv::COLOR_BGR2RGB);
    CopyToOpen3D(rgb, 3, 1, &o3d_color);
    CopyToOpen3D(depth_ideal, 1, 4, &o3d_depth);
    // Float depth is already in metres: depth_scale 1.
    const auto rgbd = open3d::geometry::RGBDImage::CreateFromColorAndDepth(
        o3d_color, o3d_depth, /*depth_scale=*/1.0, /*depth_trunc=*/options.max_depth,
        /*convert_rgb_to_intensity=*/false);
    volume.Integrate(*rgbd, intrinsic, keyframe.world_from_cam.Inverse().Matrix());
    if (progress) progress->Update(k + 1);
  }
  if (progress) progress->Finish();

  std::shared_ptr<open3d::geometry::TriangleMesh> mesh = volume.ExtractTriangleMesh();
  mesh->ComputeVertexNormals();
  AtomicPath ply((fs::path(out_dir) / "tsdf_mesh.ply").string());
  // Open3D picks the format from the extension; AtomicPath keeps ".ply" on the temp name.
  if (!open3d::io::WriteTriangleMesh(ply.temp(), *mesh, /*write_ascii=*/false, /*compressed=*/false,
                                     /*write_vertex_normals=*/true, /*write_vertex_colors=*/true,
                                     /*write_triangle_uvs=*/false)) {
    throw OutputError(ply.target() + ": Open3D mesh write failed");
  }
  ply.Commit();
  return std::to_string(mesh->vertices_.size()) + " vertices, " + std::to_string(mesh->triangles_.size()) +
         " triangles (voxel " + std::to_string(options.tsdf_voxel) + " m)";
}

TriangleMeshData ReadTriangleMeshFile(const std::string& path) {
  QuietOpen3D();
  std::error_code ec;
  if (!fs::is_regular_file(path, ec)) throw InputError(path + ": mesh file not found");
  open3d::geometry::TriangleMesh mesh;
  if (!open3d::io::ReadTriangleMesh(path, mesh)) throw InputError(path + ": Open3D cannot read the mesh");
  TriangleMeshData data;
  data.vertices = mesh.vertices_;
  data.normals = mesh.vertex_normals_;
  for (const Eigen::Vector3d& c : mesh.vertex_colors_) {
    data.colors.push_back({uint8_t(std::lround(255 * std::clamp(c.x(), 0.0, 1.0))),
                           uint8_t(std::lround(255 * std::clamp(c.y(), 0.0, 1.0))),
                           uint8_t(std::lround(255 * std::clamp(c.z(), 0.0, 1.0)))});
  }
  data.triangles = mesh.triangles_;
  return data;
}

}  // namespace voom
