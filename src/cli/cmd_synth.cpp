// `voom synth`: writes a synthetic RGB-D sequence with ground truth and detections.
#include <cmath>
#include <cstdio>
#include <memory>
#include <string>

#include "cli/commands.h"
#include "voom/synth/generator.h"

namespace voom::cli {

namespace {

struct SynthArgs {
  std::string out;
  std::string preset = "easy";
  int frames = 0;
  uint64_t seed = 1;
  int width = 640, height = 480;
  int threads = 0;
  double fps = 30.0;
  double box_jitter = 0, miss_rate = 0, false_positives = 0, class_flip = 0;
  int class_flip_run = 1;
  double score_min = 0, score_max = 0, fp_score_min = 0, fp_score_max = 0;
  int min_pixels = 0;
  bool exact_depth = false, noisy_depth = false;
  bool texture_loss = false;
  double texture_residual = 0.15;
  double readout = 0;
};

}  // namespace

void AddSynthCommand(CLI::App& app, CommandAction& action) {
  auto args = std::make_shared<SynthArgs>();
  CLI::App* sub = app.add_subcommand(
      "synth",
      "Generate a synthetic RGB-D sequence (TUM layout) of a desk scene with ground-truth trajectory,\n"
      "objects (objects_gt.json) and detector-like detections (detections.json).\n"
      "Preset defaults:\n"
      "  easy: 300 frames, ~0.45 m/s loop in front of the desk, exact depth; box jitter 1 px,\n"
      "        miss rate 0.03, 0.1 false positives/frame, class flips 0.02, scores 0.5-0.95 (FP 0.1-0.4)\n"
      "  hard: 900 frames, orbit around the desk with stronger shake, Kinect-like depth noise;\n"
      "        box jitter 3 px, miss rate 0.15, 0.8 false positives/frame, class flips 0.1,\n"
      "        scores 0.3-0.9 (FP 0.1-0.5)\n"
      "  revisit: 720 frames (24 s): 4 s at the desk, one full turn of the view over the walls\n"
      "        (no object in view for ~8 s, up to ~47 deg/s), back to the first views of the desk;\n"
      "        Kinect-like depth noise; box jitter 2 px, miss rate 0.08, 0.3 false positives/frame,\n"
      "        class flips 0.05, scores 0.4-0.92 (FP 0.1-0.45).\n"
      "        --texture-loss: once the desk is back in view (18.5-19.5 s) the room and table fade\n"
      "        to their mean colour (--texture-residual of the contrast left), objects keep theirs");
  sub->add_option("--out", args->out, "Output sequence folder")->required();
  sub->add_option("--preset", args->preset, "easy | hard | revisit")->default_val("easy");
  auto* frames = sub->add_option("--frames", args->frames, "Number of frames (default: the preset's duration)");
  sub->add_option("--seed", args->seed, "Random seed (scene jitter, textures, hand shake, noise)")
      ->default_val(1);
  sub->add_option("--width", args->width, "Image width (intrinsics scale with it)")->default_val(640);
  sub->add_option("--height", args->height, "Image height")->default_val(480);
  sub->add_option("--threads", args->threads, "Ray-casting threads (0 = all cores)")->default_val(0);
  sub->add_option("--fps", args->fps, "Frame rate; the path is a function of time, so a lower rate samples the "
                                      "same path with fewer frames (default 30)")
      ->default_val(30.0);
  auto* jitter = sub->add_option("--box-jitter", args->box_jitter, "Box edge noise sigma, px");
  auto* miss = sub->add_option("--miss-rate", args->miss_rate, "Probability of missing a visible object");
  auto* fp = sub->add_option("--false-positives", args->false_positives, "Mean false positives per frame");
  auto* flip = sub->add_option("--class-flip", args->class_flip, "Probability of a wrong category");
  sub->add_option("--class-flip-run", args->class_flip_run,
                  "Frames an object's wrong category persists (1: independent per detection)")
      ->default_val(1);
  auto* smin = sub->add_option("--score-min", args->score_min, "Lowest score of a true detection");
  auto* smax = sub->add_option("--score-max", args->score_max, "Highest score of a true detection");
  auto* fmin = sub->add_option("--fp-score-min", args->fp_score_min, "Lowest false-positive score");
  auto* fmax = sub->add_option("--fp-score-max", args->fp_score_max, "Highest false-positive score");
  auto* pixels = sub->add_option("--min-pixels", args->min_pixels,
                                 "Smallest visible mask (px) that is detected (default 150)");
  auto* exact = sub->add_flag("--exact-depth", args->exact_depth, "No depth noise, whatever the preset");
  auto* noisy =
      sub->add_flag("--noisy-depth", args->noisy_depth, "Kinect-like depth noise, whatever the preset");
  exact->excludes(noisy);
  sub->add_flag("--texture-loss", args->texture_loss,
                "Revisit preset: room and table lose their texture in phase C (objects keep theirs)");
  sub->add_option("--texture-residual", args->texture_residual,
                  "Contrast the lost textures keep, 0 (flat) to 1 (no loss)")
      ->default_val(0.15);
  sub->add_option("--readout", args->readout,
                  "Rolling shutter: seconds from the first image row's exposure to the last (colour and "
                  "depth), below 1/fps; 0 = global shutter. camera.yaml states it, groundtruth.txt is "
                  "the middle row's pose")
      ->default_val(0.0);

  sub->callback([&action, args, frames, jitter, miss, fp, flip, smin, smax, fmin, fmax, pixels] {
    action = [args, frames, jitter, miss, fp, flip, smin, smax, fmin, fmax, pixels] {
      synth::SynthOptions options = synth::PresetOptions(synth::ParsePreset(args->preset));
      options.out_dir = args->out;
      if (frames->count()) {
        options.frames = args->frames;
      } else {
        options.frames = int(std::lround(options.frames * args->fps / options.fps));  // the preset's duration
      }
      options.seed = args->seed;
      options.width = args->width;
      options.height = args->height;
      options.threads = args->threads;
      options.fps = args->fps;
      if (jitter->count()) options.detection.box_jitter_px = args->box_jitter;
      if (miss->count()) options.detection.miss_rate = args->miss_rate;
      if (fp->count()) options.detection.false_positives = args->false_positives;
      if (flip->count()) options.detection.class_flip_rate = args->class_flip;
      options.detection.class_flip_run = args->class_flip_run;
      if (smin->count()) options.detection.score_min = args->score_min;
      if (smax->count()) options.detection.score_max = args->score_max;
      if (fmin->count()) options.detection.fp_score_min = args->fp_score_min;
      if (fmax->count()) options.detection.fp_score_max = args->fp_score_max;
      if (pixels->count()) options.detection.min_visible_pixels = args->min_pixels;
      if (args->exact_depth) options.depth_noise.enabled = false;
      if (args->noisy_depth) options.depth_noise.enabled = true;
      options.texture_loss = args->texture_loss;
      options.texture_residual = args->texture_residual;
      options.readout = args->readout;
      const synth::SynthReport report = synth::GenerateSequence(options);
      std::fprintf(stderr,
                   "voom synth: %d frames, %zu detections -> %s (%.1f s, %.1f frames/s; median ray casting "
                   "%.1f ms, PNG writing %.1f ms per frame)\n",
                   report.frames, report.detections, options.out_dir.c_str(), report.seconds,
                   report.frames_per_second, report.render_ms_median, report.write_ms_median);
      return 0;
    };
  });
}

}  // namespace voom::cli
