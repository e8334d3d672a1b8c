// `voom export`: a saved map to open formats (PCL clouds, OctoMap, ellipsoid meshes,
// Open3D TSDF mesh). See include/voom/export/export.h for what each product holds.
#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <string>

#include "cli/commands.h"
#include "voom/core/error.h"
#include "voom/core/output_set.h"
#include "voom/export/export.h"
#include "voom/io/trajectory.h"
#include "voom/io/tum_sequence.h"
#include "voom/map/map_data.h"

namespace voom::cli {

namespace {

struct ExportArgs {
  std::string map_path;
  std::string sequence;
  std::string poses;        // TUM trajectory replacing voom's poses
  std::string config;       // camera file of --sequence without --map
  double max_dt = 0.02;     // pose lookup tolerance, seconds
  std::string frames = "keyframes";  // with --map: what the depth products fuse, keyframes or all
  int frame_step = 1;       // every N-th frame (--frames all, or --sequence without --map)
  std::string out;
  std::string what = "all";
  ExportOptions options;
  bool quiet = false;
};

// With --poses only the products fused from depth images follow the trajectory: without
// --map there are no map points or objects, and with it they stay in the map's own frame,
// so "all" means dense, octomap, tsdf and asking for sparse / ellipsoids is refused.
std::vector<ExportProduct> DepthProducts(const std::string& what, bool has_map) {
  if (what == "all") return {ExportProduct::kDense, ExportProduct::kOctomap, ExportProduct::kTsdf};
  const std::vector<ExportProduct> products = ParseExportProducts(what);
  for (ExportProduct p : products) {
    if (p != ExportProduct::kSparse && p != ExportProduct::kEllipsoids) continue;
    throw InputError(std::string("voom export: --what ") + ExportProductName(p) +
                     (has_map ? " is in the map's own frame, which --poses does not move; export it without --poses"
                              : " needs a map (--map); from --sequence and --poses alone only dense, octomap and "
                                "tsdf exist"));
  }
  return products;
}

// "every frame", "every 2nd frame", "every 3rd frame", "every 5th frame", ...
std::string EveryNth(int n, const std::string& what) {
  if (n == 1) return "every " + what;
  const int tens = n % 100, units = n % 10;
  const char* suffix = (tens >= 11 && tens <= 13) ? "th" : units == 1 ? "st" : units == 2 ? "nd" : units == 3 ? "rd" : "th";
  return "every " + std::to_string(n) + suffix + " " + what;
}

int RunExport(const ExportArgs& args) {
  // Parse everything that can be wrong on the command line before reading the map.
  const bool from_sequence = args.map_path.empty();
  if (from_sequence && (args.sequence.empty() || args.poses.empty()))
    throw InputError("voom export: give --map MAP, or --sequence DIR with --poses TRAJ (a dense map of every frame)");
  if (!(args.max_dt > 0)) throw InputError("voom export: --max-dt must be positive");
  const bool every_frame = from_sequence || args.frames == "all";
  if (!from_sequence && args.frames != "all" && args.frame_step != 1)
    throw InputError("voom export: --frame-step picks among every frame; with --map it needs --frames all");
  const std::vector<ExportProduct> products =
      args.poses.empty() ? ParseExportProducts(args.what) : DepthProducts(args.what, !from_sequence);
  args.options.Check();
  std::vector<StampedPose> trajectory;
  if (!args.poses.empty()) trajectory = ReadTumTrajectory(args.poses);
  MapData map;
  std::string source = args.map_path;
  PoseSubstitution substitution;
  if (from_sequence) {
    const TumSequence sequence = TumSequence::Open(args.sequence);
    if (sequence.size() == 0) throw InputError(args.sequence + ": the sequence has no frames");
    const std::string config_path = args.config.empty() ? args.sequence + "/camera.yaml" : args.config;
    const SystemConfig config = SystemConfig::Load(config_path);
    map = MapFromSequence(sequence, config, trajectory, args.poses, args.max_dt, args.frame_step, &substitution);
    map.camera.Check(config_path + " (the camera)");
    source = args.sequence + " (" + EveryNth(args.frame_step, "frame") + ")";
  } else {
    FinishPendingOutputs(args.map_path);
    map = LoadMapFile(args.map_path);
    map.camera.Check(args.map_path + " (the map's camera)");
    if (every_frame) {
      UseTrackedFrames(args.frame_step, &map);
      source += " (" + EveryNth(args.frame_step, "tracked frame") + ")";
    }
    if (!args.poses.empty()) substitution = ReplaceKeyframePoses(trajectory, args.poses, args.max_dt, &map);
  }
  bool needs_images = false;
  for (ExportProduct p : products) {
    needs_images |= p == ExportProduct::kDense || p == ExportProduct::kOctomap || p == ExportProduct::kTsdf;
  }
  const std::string sequence_dir = needs_images ? ResolveSequenceDir(map, args.sequence) : args.sequence;
  ExportOptions options = args.options;
  options.show_progress = !args.quiet;
  std::fprintf(stderr, "voom export: %s: %zu %s, %zu map points, %zu objects -> %s\n", source.c_str(),
               map.keyframes.size(), every_frame ? "frames" : "keyframes", map.points.size(), map.objects.size(), args.out.c_str());
  if (!args.poses.empty()) {
    std::fprintf(stderr, "voom export: poses from %s (%zu %s, %zu without a pose within %.3g s left out)\n",
                 args.poses.c_str(), substitution.replaced, every_frame ? "frames" : "keyframes", substitution.dropped,
                 args.max_dt);
  }
  // The products' files replace the previous export's together; other products' files stay.
  std::vector<std::string> files, other_files;
  for (ExportProduct p : AllExportProducts()) {
    const bool chosen = std::find(products.begin(), products.end(), p) != products.end();
    for (const std::string& name : ExportProductFiles(p)) (chosen ? files : other_files).push_back(name);
  }
  OutputSet outputs(args.out, files, EstimateExportBytes(map, products, options), other_files);
  std::vector<ProductReport> reports = ExportMap(map, sequence_dir, outputs.staging_dir(), products, options);
  outputs.Commit();
  double total = 0;
  std::printf("%-11s %9s %9s  %s\n", "product", "time (s)", "cpu (s)", "result");
  for (const ProductReport& r : reports) {
    total += r.seconds;
    std::printf("%-11s %9.2f %9.2f  %s\n", ExportProductName(r.product), r.seconds, r.cpu_seconds,
                r.summary.c_str());
    for (const std::string& file : r.files) {
      const std::string path = (std::filesystem::path(args.out) / std::filesystem::path(file).filename()).string();
      std::printf("%-11s %9s %9s    %s\n", "", "", "", path.c_str());
    }
  }
  std::printf("%-11s %9.2f\n", "total", total);
  return 0;
}

}  // namespace

void AddExportCommand(CLI::App& app, CommandAction& action) {
  auto args = std::make_shared<ExportArgs>();
  ExportOptions& o = args->options;
  // One OpenMP thread by default: measured on the 150-frame fr1_rpy map, the TSDF took
  // 10 s with 1 thread and 68 s with one per core (2) on a machine with other jobs
  // running, where OpenMP's spinning threads stall each other. --threads 0 = per core.
  o.threads = 1;
  CLI::App* sub = app.add_subcommand("export", kExportDescription);
  sub->add_option("--map", args->map_path,
                  "map file written by `voom run` (OUT/map.voom); may be left out with --sequence and --poses")
      ->check(CLI::ExistingFile);
  sub->add_option("--sequence", args->sequence,
                  "sequence folder with the keyframe images (default: the one stored in the map); without --map, "
                  "every frame of it is fused at the --poses");
  sub->add_option("--poses", args->poses,
                  "TUM trajectory (e.g. groundtruth.txt or another system's estimate) whose poses replace voom's; "
                  "looked up at each frame's colour timestamp, interpolated; for dense, octomap, tsdf (all = these)")
      ->check(CLI::ExistingFile);
  sub->add_option("--max-dt", args->max_dt, "--poses: largest time gap to a trajectory pose, seconds")
      ->capture_default_str();
  sub->add_option("--frames", args->frames,
                  "with --map: what dense, octomap and tsdf fuse: the keyframes, or all tracked frames at their final "
                  "poses (as in trajectory.txt; more complete, slower)")
      ->check(CLI::IsMember({"keyframes", "all"}))
      ->capture_default_str();
  sub->add_option("--frame-step", args->frame_step,
                  "use every N-th frame (--frames all, or --sequence without --map)")
      ->capture_default_str();
  sub->add_option("--config", args->config,
                  "--sequence without --map: camera file (default: DIR/camera.yaml)")
      ->check(CLI::ExistingFile);
  sub->add_option("--out", args->out, "output folder (created when missing)")->required();
  sub->add_option("--what", args->what,
                  "comma-separated products: sparse, dense, octomap, ellipsoids, tsdf, all")
      ->capture_default_str();
  sub->add_option("--voxel", o.dense_voxel, "dense cloud voxel size, metres")->capture_default_str();
  sub->add_option("--min-depth", o.min_depth, "ignore depth below this, metres")->capture_default_str();
  sub->add_option("--max-depth", o.max_depth, "ignore depth above this (dense, tsdf), metres")
      ->capture_default_str();
  sub->add_option("--stride", o.pixel_stride, "use every N-th pixel in u and v (dense, octomap)")
      ->capture_default_str();
  sub->add_flag("--label-objects", o.label_objects,
                "dense cloud as PointXYZRGBL: label = object id + 1 of the ellipsoid a point lies in, 0 = none");
  sub->add_option("--label-margin", o.label_margin,
                  "grow each ellipsoid by this much (metres) when labelling")
      ->capture_default_str();
  sub->add_option("--octomap-resolution", o.octomap_resolution, "OctoMap leaf size, metres")
      ->capture_default_str();
  sub->add_option("--octomap-max-range", o.octomap_max_range,
                  "OctoMap ray length limit from the sensor, metres")
      ->capture_default_str();
  sub->add_option("--tsdf-voxel", o.tsdf_voxel, "TSDF voxel size, metres")->capture_default_str();
  sub->add_option("--tsdf-trunc", o.tsdf_sdf_trunc, "TSDF truncation distance, metres")->capture_default_str();
  sub->add_option("--ellipsoid-slices", o.ellipsoid_slices, "ellipsoid mesh meridians")->capture_default_str();
  sub->add_option("--ellipsoid-stacks", o.ellipsoid_stacks, "ellipsoid mesh bands")->capture_default_str();
  sub->add_option("--threads", o.threads, "OpenMP threads for TSDF and OctoMap (0 = one per core)")
      ->capture_default_str();
  sub->add_flag("--quiet", args->quiet, "no progress bars");
  sub->callback([args, &action] { action = [args] { return RunExport(*args); }; });
}

}  // namespace voom::cli
