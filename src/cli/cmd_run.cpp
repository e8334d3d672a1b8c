// `voom run`: tracks and maps an RGB-D sequence, writes trajectory, keyframes, map,
// objects and statistics.
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <random>

#include <nlohmann/json.hpp>
#include <spdlog/spdlog.h>

#include "cli/commands.h"
#include "voom/core/atomic_file.h"
#include "voom/core/error.h"
#include "voom/core/output_set.h"
#include "voom/core/progress.h"
#include "voom/io/tum_sequence.h"
#include "voom/system.h"
#include "voom/viewer/snapshot.h"


namespace voom::cli {

namespace fs = std::filesystem;

namespace {

struct RunArgs {
  std::string sequence;
  std::string config;       // default: SEQUENCE/camera.yaml
  std::string detections;   // default: SEQUENCE/detections.json when present; "none" disables
  std::string out = "out";
  std::string objects;      // off | odometry | mapping | full (default from config: full)
  std::string association;  // da1..da4 (default from config: da4)
  std::string observation;  // m1 | m2 (default from config: m2)
  int max_frames = 0;       // 0 = all
  bool sequential = false;
  bool free_mapping = false;
  bool snapshot = false;
  std::vector<std::string> overrides;  // Key=Value
};

// Every file a run may write; the set replaces the previous run's together (OutputSet).
const std::vector<std::string> kRunOutputs = {"trajectory.txt", "keyframes.txt", "map.voom", "objects.json",
                                              "stats.json", "snapshot.png"};

// A rough size of a run's outputs, for the free-space check before any work: about twice
// what the real TUM chunk needs (1.2 MB map for 150 frames, 8 KB a frame); the snapshot
// an RGBA image at most.
std::uintmax_t RunOutputEstimate(size_t frames, bool snapshot) {
  const std::uintmax_t per_frame = 16 * 1024;
  return frames * per_frame + (snapshot ? std::uintmax_t(1280) * 960 * 4 : 0) + (1u << 20);
}

// Identifies the run in stats.json, so a folder's files can be told apart run by run.
std::string NewRunId() {
  std::random_device random;
  char id[17];
  std::snprintf(id, sizeof id, "%08x%08x", random(), random());
  return id;
}

void WriteStats(const std::string& path, const RunStats& stats, double wall_seconds, double sequence_seconds,
                const SystemConfig& config, bool objects_enabled) {
  nlohmann::json timing = nlohmann::json::object();
  for (const auto& [stage, s] : stats.timing) {
    timing[stage] = {{"count", s.count}, {"median_ms", s.median_ms}, {"p90_ms", s.p90_ms}, {"mean_ms", s.mean_ms},
                     {"total_ms", s.total_ms}};
  }
  nlohmann::json j = {{"run_id", NewRunId()},
                      {"frames", stats.frames},
                      {"tracked_frames", stats.tracked},
                      {"lost_frames", stats.lost},
                      {"relocalised", stats.relocalised},
                      {"descriptor_recoveries", stats.descriptor_recoveries},
                      {"keyframes", stats.keyframes},
                      {"map_points", stats.map_points},
                      {"objects", stats.objects},
                      {"guided", {{"matches", stats.guided_matches},
                                  {"frames", stats.guided_frames},
                                  {"median_per_frame", stats.guided_median_per_frame},
                                  {"inliers_after_first_optimisation", stats.guided_inliers},
                                  {"median_age_keyframes", stats.guided_median_age_keyframes},
                                  {"drift_frames", stats.guided_drift_frames},
                                  {"snaps", stats.guided_snaps},
                                  {"snaps_refused", stats.guided_snaps_refused}}},
                      {"local_map", {{"object_keyframes", stats.local_map_object_keyframes},
                                     {"object_keyframes_median_per_frame", stats.local_map_object_keyframes_median}}},
                      {"local_ba", {{"windows", stats.local_ba_windows},
                                    {"object_keyframes", stats.local_ba_object_keyframes},
                                    {"object_keyframes_median_per_window", stats.local_ba_object_keyframes_median},
                                    {"object_keyframes_max_per_window", stats.local_ba_object_keyframes_max}}},
                      {"object_fusion", {{"keyframes", stats.object_fusion_keyframes},
                                         {"points", stats.object_fusion_points},
                                         {"drift_corrections", stats.drift_corrections},
                                         {"drift_correction_median_mm", stats.drift_correction_median_mm},
                                         {"drift_correction_max_mm", stats.drift_correction_max_mm},
                                         {"corrected_window_fused", stats.corrected_window_fused},
                                         {"drift_corrections_refused", stats.drift_corrections_refused}}},
                      {"objects_mode", objects_enabled ? config.objects.mode : std::string("none")},
                      {"association", config.objects.association},
                      {"observation", config.objects.observation},
                      {"wall_time_s", wall_seconds},
                      {"sequence_duration_s", sequence_seconds},
                      {"real_time_factor", wall_seconds > 0 ? sequence_seconds / wall_seconds : 0.0},
                      {"timing_ms", timing}};
  WriteFileAtomically(path, [&](std::ostream& out) { out << j.dump(2) << "\n"; });
}

int Run(const RunArgs& args) {
  const auto start = std::chrono::steady_clock::now();
  const TumSequence sequence = TumSequence::Open(args.sequence);
  const std::string config_path =
      args.config.empty() ? (fs::path(args.sequence) / "camera.yaml").string() : args.config;
  SystemConfig config = SystemConfig::Load(config_path);
  for (const auto& kv : args.overrides) {
    const auto eq = kv.find('=');
    if (eq == std::string::npos) throw ConfigError("--set " + kv + ": expected Key=Value");
    config.Set(kv.substr(0, eq), kv.substr(eq + 1));
  }
  SystemOptions options;
  options.objects_mode = args.objects;
  options.association = args.association;
  options.observation = args.observation;
  config = System::Configured(std::move(config), options);  // checked before the detections are read

  std::unique_ptr<DetectionFile> detections;
  std::string detections_path = args.detections;
  if (detections_path.empty()) {
    const fs::path candidate = fs::path(args.sequence) / "detections.json";
    if (fs::exists(candidate)) detections_path = candidate.string();
  }
  if (!detections_path.empty() && detections_path != "none") {
    detections = std::make_unique<DetectionFile>(DetectionFile::Read(detections_path));
    spdlog::info("detections: {} ({} frames, {} detections)", detections_path, detections->frames().size(),
                 detections->NumDetections());
  }
  options.objects = detections != nullptr;

  const size_t total = args.max_frames > 0 ? std::min<size_t>(args.max_frames, sequence.size()) : sequence.size();
  // Before any work: the folder must take the outputs, which replace the previous run's together.
  OutputSet outputs(args.out, kRunOutputs, RunOutputEstimate(total, args.snapshot));
  spdlog::info("sequence: {} ({} frames), config: {}", args.sequence, total, config_path);

  // --sequential: one thread. Default: frames are read and their features extracted on a
  // prefetch thread while tracking and local mapping run in lockstep (same results).
  options.mapping =
      args.sequential ? MappingMode::kSequential : (args.free_mapping ? MappingMode::kFree : MappingMode::kLockstep);
  System system(config, options);
  Progress progress("voom run", total);
  SequenceOptions run;
  run.max_frames = total;
  run.detections = detections.get();
  run.progress = [&progress](size_t done, size_t) { progress.Update(done); };
  system.RunSequence(sequence, run);
  progress.Finish();
  system.Shutdown();
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  const double duration =
      total > 1 ? sequence.entry(total - 1).rgb_time - sequence.entry(0).rgb_time + 1.0 / config.fps : 1.0 / config.fps;

  WriteTumTrajectory(outputs.Path("trajectory.txt"), system.Trajectory());
  WriteTumTrajectory(outputs.Path("keyframes.txt"), system.KeyframeTrajectory());
  const MapData map = system.ExportMap();
  SaveMapFile(outputs.Path("map.voom"), map);
  WriteObjectFile(outputs.Path("objects.json"), system.Objects(), true);
  const RunStats stats = system.Stats();
  WriteStats(outputs.Path("stats.json"), stats, wall, duration, config, system.objects_enabled());
  if (args.snapshot) {
    viewer::RenderOptions render;
    render.trajectory_path = outputs.Path("trajectory.txt");
    if (fs::exists(sequence.GroundTruthPath())) render.groundtruth_path = sequence.GroundTruthPath();
    render.Check();
    viewer::RenderSnapshot(map, render, outputs.Path("snapshot.png"));
  }
  outputs.Commit();

  std::printf("frames %zu, tracked %zu, lost %zu, relocalised %zu, keyframes %zu, map points %zu, objects %zu\n",
              stats.frames, stats.tracked, stats.lost, stats.relocalised, stats.keyframes, stats.map_points,
              stats.objects);
  std::printf("wall time %.2f s for %.2f s of sequence (%.2fx real time); outputs in %s\n", wall, duration,
              duration / wall, args.out.c_str());
  return 0;
}

}  // namespace

void AddRunCommand(CLI::App& app, CommandAction& action) {
  auto args = std::make_shared<RunArgs>();
  CLI::App* sub = app.add_subcommand("run", "Track and map an RGB-D sequence (TUM layout)");
  sub->add_option("--sequence", args->sequence, "Sequence folder (TUM layout)")->required();
  sub->add_option("--config", args->config, "Camera/system YAML (default: SEQUENCE/camera.yaml)");
  sub->add_option("--detections", args->detections,
                  "VOOM detection JSON (default: SEQUENCE/detections.json when present; 'none' disables objects)");
  sub->add_option("--out", args->out, "Output folder")->capture_default_str();
  sub->add_option("--objects", args->objects, "How objects are used: off|odometry|mapping|full (default full)")
      ->check(CLI::IsMember({"off", "odometry", "mapping", "full"}));
  sub->add_option("--association", args->association, "Object data association: da1|da2|da3|da4 (default da4)")
      ->check(CLI::IsMember({"da1", "da2", "da3", "da4"}));
  sub->add_option("--observation", args->observation, "Observed ellipse model: m1 (box) | m2 (contour) (default m2)")
      ->check(CLI::IsMember({"m1", "m2"}));
  sub->add_option("--max-frames", args->max_frames, "Process at most N frames (0 = all)")->check(CLI::NonNegativeNumber);
  sub->add_flag("--sequential", args->sequential,
                "One thread: read, extract, track and map each frame in turn (same results as the default)");
  sub->add_flag("--free-mapping", args->free_mapping,
                "Local mapping runs freely beside tracking, never waited for, as with a live camera "
                "(ORB-SLAM2 behaviour; results depend on timing)")
      ->excludes("--sequential");
  sub->add_flag("--snapshot", args->snapshot, "Also render OUT/snapshot.png");
  sub->add_option("--set", args->overrides, "Override a config key: --set Key=Value (repeatable)");
  sub->callback([args, &action] { action = [args] { return Run(*args); }; });
}

}  // namespace voom::cli
