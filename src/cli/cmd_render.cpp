// `voom render`: offscreen PNG snapshots of a saved map (EGL, no display needed).
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include "cli/commands.h"
#include "voom/core/error.h"
#include "voom/core/output_set.h"
#include "voom/core/timing.h"
#include "voom/io/trajectory.h"
#include "voom/map/map_data.h"
#include "voom/viewer/snapshot.h"

namespace voom::cli {

namespace {

namespace fs = std::filesystem;

struct RenderArgs {
  std::string map_path;
  std::string out_path;
  std::string view = "iso";
  int width = 1280;
  int height = 960;
  std::string show = "points,objects,keyframes,trajectory,dense,legend";
  std::string groundtruth;
  std::string trajectory;
  std::string dense;
  int orbit_frames = 36;
  double point_size = 3.0;
  double line_width = 2.0;
  double fov = 50.0;
  bool wireframe = false;
  bool no_legend = false;
  std::string background = "white";
  int samples = 4;
  std::string egl_platform;
};

int RunRender(const RenderArgs& args) {
  const auto start = std::chrono::steady_clock::now();
  viewer::RenderOptions options;
  options.width = args.width;
  options.height = args.height;
  options.view = viewer::ParseViewPreset(args.view);
  options.orbit_frames = args.orbit_frames;
  options.show = viewer::ParseShowList(args.show);
  if (args.no_legend) options.show.legend = false;
  options.point_size = args.point_size;
  options.line_width = args.line_width;
  options.fov_deg = args.fov;
  options.wireframe = args.wireframe;
  options.background = viewer::ParseBackground(args.background);
  options.samples = args.samples;
  // The environment variable lets scripts and tests pick the EGL platform without
  // touching every command line; the option wins when both are given.
  std::string platform = args.egl_platform;
  if (platform.empty()) {
    const char* env = std::getenv("VOOM_EGL_PLATFORM");
    platform = env != nullptr && *env != '\0' ? env : "auto";
  }
  options.platform = viewer::ParseEglPlatform(platform);
  options.groundtruth_path = args.groundtruth;
  options.trajectory_path = args.trajectory;
  options.dense_path = args.dense;
  options.Check();
  if (fs::is_directory(args.out_path))
    throw InputError(args.out_path + ": is a directory; --out takes the PNG file to write (e.g. " +
                     (fs::path(args.out_path) / "snapshot.png").string() + ")");
  // A run killed while swapping its outputs in is finished first (OutputSet).
  FinishPendingOutputs(args.map_path);
  if (!args.trajectory.empty()) FinishPendingOutputs(args.trajectory);
  for (const std::string& trajectory : {args.groundtruth, args.trajectory}) {
    if (!trajectory.empty() && ReadTumTrajectory(trajectory).empty())
      throw InputError(trajectory + ": no poses in the trajectory file");
  }

  const MapData map = LoadMapFile(args.map_path);
  // The orbit's images replace an earlier orbit's together (OutputSet), like a run's files.
  const fs::path out_path(args.out_path);
  std::vector<std::string> names;
  for (const std::string& path : viewer::SnapshotPaths(options, args.out_path))
    names.push_back(fs::path(path).filename().string());
  const std::uintmax_t image_bytes = std::uintmax_t(options.width) * options.height * 4;
  OutputSet outputs(out_path.has_parent_path() ? out_path.parent_path().string() : ".", names,
                    image_bytes * names.size());
  viewer::SnapshotResult result =
      viewer::RenderSnapshot(map, options, (fs::path(outputs.staging_dir()) / out_path.filename()).string());
  outputs.Commit();
  for (std::string& path : result.written) path = (out_path.parent_path() / fs::path(path).filename()).string();
  const double total_ms = MillisecondsSince(start);
  if (result.written.size() == 1) {
    std::printf("voom render: wrote %s (%dx%d)\n", result.written.front().c_str(), options.width, options.height);
  } else {
    std::printf("voom render: wrote %zu images %s ... %s (%dx%d)\n", result.written.size(),
                result.written.front().c_str(), result.written.back().c_str(), options.width, options.height);
  }
  std::printf("voom render: %.0f ms total (render %.0f ms, png %.0f ms) on %s\n", total_ms, result.render_ms,
              result.write_ms, result.gl_renderer.c_str());
  return 0;
}

}  // namespace

void AddRenderCommand(CLI::App& app, CommandAction& action) {
  auto args = std::make_shared<RenderArgs>();
  CLI::App* sub = app.add_subcommand(
      "render", "Render offscreen PNG snapshots of a map (EGL surfaceless, no display needed)");
  sub->add_option("--map", args->map_path, "map file written by `voom run` (OUT/map.voom)")
      ->required()
      ->check(CLI::ExistingFile);
  sub->add_option("--out", args->out_path, "output PNG; the orbit view writes <stem>_000.png ...")->required();
  sub->add_option("--view", args->view, "top | front | side | iso | orbit")->capture_default_str();
  sub->add_option("--width", args->width, "image width in pixels")->capture_default_str();
  sub->add_option("--height", args->height, "image height in pixels")->capture_default_str();
  sub->add_option("--show", args->show,
                  "comma-separated layers: points,objects,keyframes,trajectory,dense,legend")
      ->capture_default_str();
  sub->add_option("--groundtruth", args->groundtruth,
                  "TUM ground-truth trajectory, drawn in green (aligned to the estimate by timestamps)")
      ->check(CLI::ExistingFile);
  sub->add_option("--trajectory", args->trajectory,
                  "TUM estimated trajectory (e.g. OUT/trajectory.txt); default: the keyframe path")
      ->check(CLI::ExistingFile);
  sub->add_option("--dense", args->dense, "dense cloud or TSDF mesh as PLY (ascii or binary little-endian)")
      ->check(CLI::ExistingFile);
  sub->add_option("--orbit-frames", args->orbit_frames, "images in the orbit view")->capture_default_str();
  sub->add_option("--point-size", args->point_size, "map point diameter in pixels")->capture_default_str();
  sub->add_option("--line-width", args->line_width, "trajectory/frustum width in pixels at 960 rows")
      ->capture_default_str();
  sub->add_option("--fov", args->fov, "vertical field of view of the views, degrees")->capture_default_str();
  sub->add_flag("--wireframe", args->wireframe, "draw ellipsoids as wireframes");
  sub->add_flag("--no-legend", args->no_legend, "leave out the category legend and caption");
  sub->add_option("--background", args->background, "white | dark")->capture_default_str();
  sub->add_option("--samples", args->samples, "MSAA samples (0 = no anti-aliasing)")->capture_default_str();
  sub->add_option("--egl-platform", args->egl_platform,
                  "auto | surfaceless | device | invalid (default: $VOOM_EGL_PLATFORM, else auto; "
                  "'invalid' simulates a machine without EGL)");
  sub->callback([&action, args] { action = [args] { return RunRender(*args); }; });
}

}  // namespace voom::cli
