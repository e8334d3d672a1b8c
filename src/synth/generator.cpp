#include "voom/synth/generator.h"

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <future>
#include <iomanip>
#include <opencv2/imgcodecs.hpp>
#include <sstream>
#include <thread>

#include "random.h"
#include "voom/core/atomic_file.h"
#include "voom/core/error.h"
#include "voom/core/output_set.h"
#include "voom/core/progress.h"
#include "voom/core/timing.h"
#include "voom/io/object_file.h"
#include "voom/synth/scene_mesh.h"

namespace voom::synth {

namespace fs = std::filesystem;

SynthOptions PresetOptions(Preset preset) {
  SynthOptions o;
  o.preset = preset;
  if (preset == Preset::kEasy) {
    o.frames = 300;
    o.depth_noise.enabled = false;
    o.detection.box_jitter_px = 1.0;
    o.detection.miss_rate = 0.03;
    o.detection.false_positives = 0.1;
    o.detection.class_flip_rate = 0.02;
    o.detection.score_min = 0.5;
    o.detection.score_max = 0.95;
    o.detection.fp_score_min = 0.1;
    o.detection.fp_score_max = 0.4;
  } else if (preset == Preset::kRevisit) {
    o.frames = 720;
    o.depth_noise.enabled = true;
    o.detection.box_jitter_px = 2.0;
    o.detection.miss_rate = 0.08;
    o.detection.false_positives = 0.3;
    o.detection.class_flip_rate = 0.05;
    o.detection.score_min = 0.4;
    o.detection.score_max = 0.92;
    o.detection.fp_score_min = 0.1;
    o.detection.fp_score_max = 0.45;
  } else {
    o.frames = 900;
    o.depth_noise.enabled = true;
    o.detection.box_jitter_px = 3.0;
    o.detection.miss_rate = 0.15;
    o.detection.false_positives = 0.8;
    o.detection.class_flip_rate = 0.1;
    o.detection.score_min = 0.3;
    o.detection.score_max = 0.9;
    o.detection.fp_score_min = 0.1;
    o.detection.fp_score_max = 0.5;
  }
  return o;
}

void SynthOptions::Check() const {
  if (out_dir.empty()) throw ConfigError("synth: --out is required");
  if (frames < 1 || frames > 1000000)
    throw ConfigError("synth: --frames must be in [1, 1000000], got " + std::to_string(frames));
  if (width < 16 || height < 16 || width > 8192 || height > 8192)
    throw ConfigError("synth: --width/--height must be in [16, 8192], got " + std::to_string(width) + "x" +
                      std::to_string(height));
  if (threads < 0 || threads > 1024) throw ConfigError("synth: --threads must be in [0, 1024]");
  if (!(fps > 0) || fps > 1000) throw ConfigError("synth: fps must be in (0, 1000]");
  if (texture_loss && preset != Preset::kRevisit)
    throw ConfigError("synth: --texture-loss needs --preset revisit");
  if (!(texture_residual >= 0 && texture_residual <= 1))
    throw ConfigError("synth: --texture-residual must be in [0, 1]");
  // Below one frame interval (and the camera file's limit of 1 s): rows of consecutive
  // frames must not overlap in time.
  const double max_readout = std::min(1.0, 1.0 / fps);
  if (!(readout >= 0 && readout < max_readout)) {
    char buffer[160];
    std::snprintf(buffer, sizeof(buffer), "synth: --readout must be in [0, %g) seconds (one frame interval), got %g",
                  max_readout, readout);
    throw ConfigError(buffer);
  }
  detection.Check();
}

PinholeCamera SynthCamera(int width, int height) {
  PinholeCamera camera;
  const double sx = width / 640.0, sy = height / 480.0;
  camera.fx = 517.3 * sx;
  camera.fy = 516.5 * sy;
  // Pixel centres at integers: the image edge is at -0.5, so scale about that.
  camera.cx = (318.6 + 0.5) * sx - 0.5;
  camera.cy = (255.3 + 0.5) * sy - 0.5;
  camera.width = width;
  camera.height = height;
  return camera;
}

SystemConfig SynthConfig(const PinholeCamera& camera, double fps, double readout) {
  SystemConfig config;
  config.camera = camera;
  config.fps = fps;
  config.rgb = 1;
  config.bf = 40.0;
  config.th_depth = 40.0;
  config.depth_map_factor = 5000.0;
  config.source = "voom synth";
  config.tracking.rolling_shutter_readout = readout;
  return config;
}

double FrameTimestamp(int index, double fps) { return 1000.0 + index / fps; }

std::string FrameName(double timestamp) {
  char buffer[64];
  std::snprintf(buffer, sizeof(buffer), "%.6f.png", timestamp);
  return buffer;
}

SynthSetup BuildSynthSetup(Preset preset, uint64_t seed, int frames, int width, int height, double fps) {
  SynthSetup setup;
  setup.scene = BuildDefaultScene(seed);
  setup.camera = SynthCamera(width, height);
  const std::vector<Rigid3> path = CameraPath(preset, seed, frames, fps);
  for (int i = 0; i < frames; ++i) setup.trajectory.push_back({FrameTimestamp(i, fps), path[i]});
  return setup;
}

namespace {

void WritePng(const std::string& path, const cv::Mat& image) {
  AtomicPath atomic(path);
  bool ok = false;
  try {
    // Level 1: a third of the default's encoding time for ~10% larger files.
    ok = cv::imwrite(atomic.temp(), image, {cv::IMWRITE_PNG_COMPRESSION, 1});
  } catch (const cv::Exception& e) {
    throw OutputError("cannot write " + path + ": " + e.what());
  }
  if (!ok) throw OutputError("cannot write " + path);
  atomic.Commit();
}

// Frame i at path time i / fps; with a rolling shutter every row from its own pose.
RenderedFrame RenderSynthFrame(const SynthSetup& setup, const SynthOptions& options, int i,
                               const RenderOptions& render_options) {
  if (options.readout == 0)
    return RenderFrame(setup.scene, setup.camera, setup.trajectory[size_t(i)].world_from_cam, render_options);
  const std::vector<Rigid3> rows =
      RowPoses(options.preset, options.seed, i / options.fps, options.readout, setup.camera.height);
  return RenderFrameRowPoses(setup.scene, setup.camera, rows, render_options);
}

void WriteList(const std::string& path, const std::string& header, const std::vector<std::string>& lines) {
  WriteFileAtomically(path, [&](std::ostream& out) {
    out << header;
    for (const auto& line : lines) out << line << "\n";
  });
}

}  // namespace

SynthReport GenerateSequence(const SynthOptions& options) {
  options.Check();
  const auto start = std::chrono::steady_clock::now();
  const int threads =
      options.threads > 0 ? options.threads : std::max(1u, std::thread::hardware_concurrency());

  const std::string out = options.out_dir;
  // Before any work: a folder voom can write, with room for the images (PNG colour and
  // depth, roughly 2 bytes a pixel together). Temporaries of a killed run go first.
  CheckOutputFolder(out, std::uintmax_t(options.frames) * std::uintmax_t(options.width) * options.height * 2);
  RemoveStrayTemporaries(out, [](const std::string& target) {
    for (const char* name : {"associations.txt", "rgb.txt", "depth.txt", "groundtruth.txt", "camera.yaml",
                             "objects_gt.json", "detections.json", "scene_gt.ply", "scene_gt_seen.ply"}) {
      if (target == name) return true;
    }
    return false;
  });
  for (const char* images : {"/rgb", "/depth"}) {
    RemoveStrayTemporaries(out + images, [](const std::string& target) {
      return fs::path(target).extension() == ".png";
    });
  }
  // Lists go last; remove old ones first so a crash never leaves a complete-looking folder.
  for (const char* name : {"associations.txt", "rgb.txt", "depth.txt"}) {
    std::error_code ec;
    fs::remove(fs::path(out) / name, ec);
    if (ec) throw OutputError("cannot remove stale " + (fs::path(out) / name).string() + ": " + ec.message());
  }
  EnsureDirectory(out + "/rgb");
  EnsureDirectory(out + "/depth");

  const SynthSetup setup = BuildSynthSetup(options.preset, options.seed, options.frames, options.width,
                                           options.height, options.fps);
  const SystemConfig config = SynthConfig(setup.camera, options.fps, options.readout);

  std::vector<int> categories;
  for (const auto& object : setup.scene.objects()) categories.push_back(object.category);

  DetectionFile detections;
  std::vector<std::string> rgb_lines, depth_lines, association_lines;
  std::vector<double> render_ms, write_ms;
  std::future<double> pending_write;

  // The true surface, and the part of it the camera sees within voom export's default
  // depth range (0.3-4 m), against which dense products are measured (voom compare).
  // Visibility is decided per triangle, so the seen mesh uses 2 cm cells; the full mesh
  // keeps flat faces coarse (the distances to it are exact either way).
  const SceneMesh scene_mesh = BuildSceneMesh(setup.scene, RoomBounds(), CoarseSceneMeshOptions());
  const SceneMesh fine_mesh = BuildSceneMesh(setup.scene, RoomBounds());
  constexpr double kSeenMinDepth = 0.3, kSeenMaxDepth = 4.0;
  SeenTriangles seen(fine_mesh, kSeenMinDepth, kSeenMaxDepth);

  Progress progress("synth", size_t(options.frames));
  for (int i = 0; i < options.frames; ++i) {
    const StampedPose& stamped = setup.trajectory[i];
    const std::string name = FrameName(stamped.timestamp);
    const auto render_start = std::chrono::steady_clock::now();
    RenderOptions render_options;
    render_options.threads = threads;
    render_options.depth_noise = options.depth_noise;
    render_options.noise_seed = HashCombine(options.seed, 0xde9a7, uint64_t(i));
    if (options.texture_loss)
      render_options.surface_texture =
          1.0 - RevisitTextureLoss(i / options.fps) * (1.0 - options.texture_residual);
    const RenderedFrame frame = RenderSynthFrame(setup, options, i, render_options);
    // The detector takes no pose: it reads the rendered mask, so with a rolling shutter its
    // detections show the shear as a real detector's would.
    const std::vector<InstanceDetection> truth =
        DetectInstances(frame.instances, setup.scene, options.detection.min_visible_pixels);
    FrameDetections frame_detections;
    frame_detections.file_name = name;
    frame_detections.detections = ApplyDetectionNoise(truth, options.detection, categories, options.width,
                                                      options.height, options.seed, i);
    detections.Add(std::move(frame_detections));
    render_ms.push_back(MillisecondsSince(render_start));

    // PNG encoding of this frame overlaps the ray casting of the next one.
    if (pending_write.valid()) write_ms.push_back(pending_write.get());
    cv::Mat depth16 = DepthToU16(frame.depth, config.depth_map_factor);
    cv::Mat color = frame.color;
    // The visibility test of the ground-truth surface rides along (one task at a time). With a
    // rolling shutter it uses the middle row's pose: a triangle whose own row moved it off
    // the tolerance (1 cm + 1% depth) is left to another frame.
    const cv::Mat true_depth = frame.true_depth;
    const Rigid3 world_from_cam = stamped.world_from_cam;
    pending_write = std::async(std::launch::async, [out, name, color, depth16, true_depth, world_from_cam, &seen,
                                                    &setup] {
      seen.AddView(setup.camera, world_from_cam, true_depth);
      const auto write_start = std::chrono::steady_clock::now();
      WritePng(out + "/rgb/" + name, color);
      WritePng(out + "/depth/" + name, depth16);
      return MillisecondsSince(write_start);
    });

    std::ostringstream t;
    t << std::fixed << std::setprecision(6) << stamped.timestamp;
    rgb_lines.push_back(t.str() + " rgb/" + name);
    depth_lines.push_back(t.str() + " depth/" + name);
    association_lines.push_back(t.str() + " rgb/" + name + " " + t.str() + " depth/" + name);
    progress.Update(size_t(i + 1));
  }
  if (pending_write.valid()) write_ms.push_back(pending_write.get());
  progress.Finish();

  WriteSceneMeshPly(out + "/scene_gt.ply", scene_mesh,
                    "voom synth scene_gt: the true surface of every primitive, world frame, metres");
  WriteSceneMeshPly(out + "/scene_gt_seen.ply", seen.SeenPart(),
                    "voom synth scene_gt_seen: the triangles of scene_gt.ply seen by a frame at 0.3-4 m depth");
  WriteTumTrajectory(out + "/groundtruth.txt", setup.trajectory);
  config.Save(out + "/camera.yaml");
  WriteObjectFile(out + "/objects_gt.json", setup.scene.ObjectRecords(), false);
  detections.Write(out + "/detections.json");
  const std::string note = std::string("# voom synth, preset ") + PresetName(options.preset) + ", seed " +
                           std::to_string(options.seed) + "\n";
  WriteList(out + "/rgb.txt", note + "# timestamp filename\n", rgb_lines);
  WriteList(out + "/depth.txt", note + "# timestamp filename\n", depth_lines);
  WriteList(out + "/associations.txt", "", association_lines);

  SynthReport report;
  report.frames = options.frames;
  report.detections = detections.NumDetections();
  report.seconds = MillisecondsSince(start) / 1000.0;
  report.frames_per_second = report.seconds > 0 ? options.frames / report.seconds : 0;
  report.render_ms_median = Percentile(render_ms, 0.5);
  report.write_ms_median = Percentile(write_ms, 0.5);
  return report;
}

}  // namespace voom::synth
