#pragma once
// `voom synth`: the default desk scene rendered along a preset camera path into a
// TUM-layout sequence with exact ground truth and detector-like detections.
#include <cstdint>
#include <string>
#include <vector>

#include "voom/core/camera.h"
#include "voom/core/config.h"
#include "voom/io/trajectory.h"
#include "voom/synth/camera_path.h"
#include "voom/synth/detector.h"
#include "voom/synth/render.h"
#include "voom/synth/scene.h"

namespace voom::synth {

struct SynthOptions {
  std::string out_dir;
  Preset preset = Preset::kEasy;
  int frames = 300;  // easy 300 (10 s), hard 900 (30 s), revisit 720 (24 s)
  uint64_t seed = 1;
  int width = 640, height = 480;
  int threads = 0;  // 0 = std::thread::hardware_concurrency()
  double fps = 30.0;
  DepthNoiseOptions depth_noise;    // hard: Kinect-like noise on
  DetectionNoiseOptions detection;  // see PresetOptions for the per-preset values
  // Revisit preset only: in phase C the room and table lose their texture (RevisitTextureLoss
  // schedule), fading to their mean albedo with this much contrast left; objects keep theirs.
  bool texture_loss = false;
  double texture_residual = 0.15;
  // Rolling shutter of the colour and depth images, seconds from the first row to the last
  // (RowPoses); 0 = global shutter. Must be below one frame interval (1 / fps). The ground
  // truth stays the middle row's pose; camera.yaml states it as Tracking.rollingShutterReadout.
  double readout = 0;
  // Throws ConfigError naming the option.
  void Check() const;
};

// Defaults of a preset:
//   easy: 300 frames, exact depth; detections: box jitter 1 px, miss 0.03, false
//         positives 0.1 per frame, class flips 0.02, scores 0.5-0.95 (FP 0.1-0.4).
//   hard: 900 frames, Kinect-like depth; detections: box jitter 3 px, miss 0.15, false
//         positives 0.8 per frame, class flips 0.1, scores 0.3-0.9 (FP 0.1-0.5).
//   revisit: 720 frames (24 s), Kinect-like depth; detections: box jitter 2 px, miss 0.08,
//         false positives 0.3 per frame, class flips 0.05, scores 0.4-0.92 (FP 0.1-0.45).
SynthOptions PresetOptions(Preset preset);

// TUM fr1 intrinsics (fx 517.3, fy 516.5, cx 318.6, cy 255.3 at 640x480) scaled to the
// image size, no distortion.
PinholeCamera SynthCamera(int width = 640, int height = 480);
// camera.yaml contents: the camera, fps, DepthMapFactor 5000, bf 40, ThDepth 40, the
// rolling-shutter readout (s).
SystemConfig SynthConfig(const PinholeCamera& camera, double fps = 30.0, double readout = 0.0);

// Timestamp of frame i (s) and the image file basename it gets ("%.6f.png").
double FrameTimestamp(int index, double fps);
std::string FrameName(double timestamp);

// Everything needed to regenerate ground truth without files.
struct SynthSetup {
  SynthScene scene;
  PinholeCamera camera;
  std::vector<StampedPose> trajectory;  // world_from_cam per frame
};
SynthSetup BuildSynthSetup(Preset preset, uint64_t seed, int frames, int width = 640, int height = 480,
                           double fps = 30.0);

struct SynthReport {
  int frames = 0;
  size_t detections = 0;
  double seconds = 0;  // wall time of the whole generation
  double frames_per_second = 0;
  double render_ms_median = 0;  // ray casting per frame
  double write_ms_median = 0;   // PNG encoding + writing per frame
};

// Writes the sequence to options.out_dir: rgb/, depth/, groundtruth.txt, camera.yaml,
// objects_gt.json, detections.json, scene_gt.ply (the true surface of every primitive,
// world frame: room clipped to its walls, boxes, ellipsoids; see scene_mesh.h),
// scene_gt_seen.ply (its triangles seen by some frame at 0.3-4 m depth), then rgb.txt,
// depth.txt and associations.txt last
// (stale lists are removed first, so an interrupted run never looks complete).
// Throws ConfigError / OutputError.
SynthReport GenerateSequence(const SynthOptions& options);

}  // namespace voom::synth
