#pragma once
// Map snapshots: turns a MapData (plus optional trajectories and a dense PLY) into a
// scene, frames it automatically from a preset view and renders PNGs offscreen.
#include <string>
#include <vector>

#include <opencv2/core/mat.hpp>

#include "voom/io/trajectory.h"
#include "voom/map/map_data.h"
#include "voom/viewer/renderer.h"

namespace voom::viewer {

enum class ViewPreset {
  kTop,    // looking down the map's up axis, forward at the top of the image
  kFront,  // looking along the mean keyframe viewing direction, level
  kSide,   // level, 90 degrees to the right of front
  kIso,    // 45 degrees between front and side, 30 degrees down (default)
  kOrbit,  // orbit_frames images around the up axis, 30 degrees down
};
// "top" | "front" | "side" | "iso" | "orbit"; throws ConfigError.
ViewPreset ParseViewPreset(const std::string& name);

struct ShowFlags {
  bool points = true;
  bool objects = true;
  bool keyframes = true;
  bool trajectory = true;  // estimated, and ground truth when a file is given
  bool dense = true;       // only when a dense PLY is given
  bool legend = true;
};
// Comma-separated subset of points,objects,keyframes,trajectory,dense,legend; what is not
// listed is hidden. Throws ConfigError naming an unknown item.
ShowFlags ParseShowList(const std::string& list);

enum class Background { kWhite, kDark };
// "white" | "dark"; throws ConfigError.
Background ParseBackground(const std::string& name);

struct RenderOptions {
  int width = 1280;                 // image size, pixels
  int height = 960;
  ViewPreset view = ViewPreset::kIso;
  int orbit_frames = 36;            // images written by the orbit view
  ShowFlags show;
  double point_size = 3.0;          // map point diameter, pixels
  bool wireframe = false;           // ellipsoids as latitude/longitude lines
  Background background = Background::kWhite;
  double line_width = 2.0;          // trajectories and frustums, pixels at 960 rows (scaled with height)
  double fov_deg = 50.0;            // vertical field of view of the preset views
  double outlier_fraction = 0.02;   // framing ignores this fraction of the points at each end, per axis
  int samples = 4;                  // MSAA samples
  EglPlatform platform = EglPlatform::kAuto;
  std::string groundtruth_path;     // TUM file; SE(3)-aligned to the estimate when timestamps overlap
  std::string trajectory_path;      // TUM file of the estimate; empty = the keyframe path
  std::string dense_path;           // PLY: coloured cloud or triangle mesh

  // Throws ConfigError on an unusable value.
  void Check() const;
};

// Inputs beyond the map, already loaded (RenderSnapshot loads them from the paths).
struct SceneExtras {
  std::vector<StampedPose> trajectory;   // empty = keyframe path
  std::vector<StampedPose> groundtruth;  // empty = none
  TriangleMesh dense;                    // empty = none
};
SceneExtras LoadSceneExtras(const RenderOptions& options);

// Stable colour of a COCO category (same everywhere: legend, ellipsoids, exports).
Rgb CategoryColor(int category);

// The scene as drawn, with what framing and the legend need.
struct PreparedScene {
  SceneGeometry geometry;
  Eigen::Vector3d box_min = -Eigen::Vector3d::Ones(), box_max = Eigen::Vector3d::Ones();  // robust extent
  Eigen::Vector3d up = -Eigen::Vector3d::UnitY();   // world up (from the keyframes' camera -y)
  Eigen::Vector3d forward = Eigen::Vector3d::UnitZ();  // horizontal mean viewing direction
  struct LegendEntry {
    std::string label;
    Rgb color;
    bool line = false;  // drawn as a line swatch (trajectories) rather than a square
  };
  std::vector<LegendEntry> legend;
  std::string caption;  // counts, bottom-left
};
PreparedScene PrepareScene(const MapData& map, const RenderOptions& options, const SceneExtras& extras = {});

// The preset cameras framing the scene's robust box (one, or orbit_frames for kOrbit).
std::vector<ViewCamera> PresetViews(const PreparedScene& scene, const RenderOptions& options);

// Draws the legend and caption onto a rendered BGR image.
void DrawLegend(cv::Mat& image_bgr, const PreparedScene& scene, const RenderOptions& options);

// Renders the views of `options` (legend included when shown) into BGR images.
std::vector<cv::Mat> RenderMapViews(const MapData& map, const RenderOptions& options,
                                    const SceneExtras& extras = {});
// Renders from a given camera (its size overrides options.width/height); no legend.
cv::Mat RenderMapFromCamera(const MapData& map, const RenderOptions& options, const ViewCamera& camera,
                            const SceneExtras& extras = {});

struct SnapshotResult {
  std::vector<std::string> written;  // PNG paths
  double render_ms = 0;              // context + upload + draw + readback, all views
  double write_ms = 0;               // PNG encoding and writing
  std::string gl_renderer;           // GL_RENDERER of the context used
};
// The files RenderSnapshot writes for `out_path`: it (".png" added without an extension),
// or for the orbit view <stem>_000<ext> ... beside it.
std::vector<std::string> SnapshotPaths(const RenderOptions& options, const std::string& out_path);
// Loads the extras named in `options`, renders and writes `out_path` (or, for the orbit
// view, <stem>_000<ext> ... beside it), each PNG written to a temporary name and renamed.
// Throws InputError (inputs), ConfigError (options), RenderError (EGL/GL), OutputError.
SnapshotResult RenderSnapshot(const MapData& map, const RenderOptions& options, const std::string& out_path);

}  // namespace voom::viewer
