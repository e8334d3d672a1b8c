#pragma once
// Offscreen OpenGL 3.3 renderer: points, shaded ellipsoids, polylines and triangle meshes
// into a multisampled framebuffer object, resolved and read back as an image.
// Cameras follow the OpenCV/pinhole convention used everywhere in voom: x right, y down,
// z forward, pixel (u, v) with the origin at the centre of the top-left pixel, so a scene
// point X_c projects to exactly u = fx X/Z + cx, v = fy Y/Z + cy in the rendered image.
#include <array>
#include <cstdint>
#include <memory>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <opencv2/core/mat.hpp>

#include "voom/core/rigid3.h"
#include "voom/viewer/egl_context.h"

namespace voom::viewer {

using Rgb = std::array<uint8_t, 3>;

// A pinhole view: intrinsics, image size, pose and depth range (metres along z).
struct ViewCamera {
  double fx = 500, fy = 500, cx = 319.5, cy = 239.5;
  int width = 640, height = 480;
  Rigid3 cam_from_world;
  double near_plane = 0.05, far_plane = 100.0;

  // OpenGL clip-from-camera matrix of this pinhole (see renderer.cpp for the derivation).
  Eigen::Matrix4f ClipFromCamera() const;
  // Ideal pixel of a world point (no distortion); z <= 0 gives non-finite values.
  Eigen::Vector2d Project(const Eigen::Vector3d& point_world) const;
};

struct EllipsoidInstance {
  Rigid3 world_from_object;
  Eigen::Vector3d axes = Eigen::Vector3d::Ones();  // semi-axes along the object's x, y, z
  Rgb color = {200, 80, 80};
};

struct Polyline {
  std::vector<Eigen::Vector3f> vertices;
  Rgb color = {0, 0, 0};
  float width_px = 2.0f;
  bool strip = true;  // true: v0-v1-v2-...; false: independent segments (v0 v1), (v2 v3), ...
};

struct TriangleMesh {
  std::vector<Eigen::Vector3f> vertices;
  std::vector<Rgb> colors;                       // one per vertex, or empty (grey)
  std::vector<std::array<uint32_t, 3>> triangles;  // empty: draw the vertices as points
};

// Everything one frame shows, in world coordinates.
struct SceneGeometry {
  std::vector<Eigen::Vector3f> points;
  std::vector<Rgb> point_colors;  // one per point
  float point_size_px = 2.0f;
  std::vector<EllipsoidInstance> ellipsoids;
  bool ellipsoid_wireframe = false;  // latitude/longitude lines instead of shaded surfaces
  std::vector<Polyline> lines;
  std::vector<TriangleMesh> meshes;
  Rgb background = {255, 255, 255};
};

struct RendererOptions {
  int width = 1280, height = 960;
  int samples = 4;  // MSAA samples, clamped to GL_MAX_SAMPLES; 0 or 1 = no anti-aliasing
  EglPlatform platform = EglPlatform::kAuto;
  int sphere_slices = 64;  // ellipsoid tessellation: longitude segments (stacks = half); silhouette within 0.12%
};

// Owns the EGL context, framebuffers, shaders and the uploaded scene. Geometry is
// uploaded once by SetScene and can be rendered from many views (orbit).
class OffscreenRenderer {
 public:
  // Throws RenderError when EGL/GL cannot be had, ConfigError on bad options.
  explicit OffscreenRenderer(const RendererOptions& options = {});
  ~OffscreenRenderer();
  OffscreenRenderer(const OffscreenRenderer&) = delete;
  OffscreenRenderer& operator=(const OffscreenRenderer&) = delete;

  void SetScene(const SceneGeometry& scene);
  // Renders the scene from `view` (its width/height must match the renderer's) and
  // returns an 8-bit BGR image (OpenCV order), row 0 at the top.
  cv::Mat Render(const ViewCamera& view);

  int width() const;
  int height() const;
  int samples() const;  // actual MSAA samples
  const EglContext& context() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace voom::viewer
