// `voom eval`: trajectory accuracy (ATE / RPE with the TUM benchmark's semantics) and
// object-map accuracy (3D IoU matching against ground-truth objects).
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <iterator>
#include <memory>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

#include <Eigen/SVD>

#include <nlohmann/json.hpp>

#include "cli/commands.h"
#include "voom/core/error.h"
#include "voom/core/output_set.h"
#include "voom/eval/object_eval.h"
#include "voom/eval/report.h"
#include "voom/eval/trajectory_eval.h"
#include "voom/eval/transform_file.h"
#include "voom/io/object_file.h"
#include "voom/io/trajectory.h"

namespace voom::cli {

namespace {

struct EvalArgs {
  std::string groundtruth;
  std::vector<std::string> estimates;  // several: runs of one sequence, with the error they share
  std::string align = "se3";
  double max_dt = 0.02;
  double offset = 0.0;
  std::string rpe_delta = "1s";
  bool no_rpe = false;
  std::string objects_gt, objects;
  std::string transform;   // 4x4 gt_from_est matrix for the objects
  std::string write_alignment;  // writes the trajectory alignment gt_from_est as a 4x4 file
  bool no_align = false;   // the objects already share the ground truth's frame
  double min_iou = 0.0;
  bool match_category = false;
  bool json = false;
};

AteOptions AteOptionsOf(const EvalArgs& args) {
  AteOptions options;
  options.max_dt = args.max_dt;
  options.offset = args.offset;
  options.align = ParseAlignmentMode(args.align);
  return options;
}

// ATE (and RPE unless --no-rpe) of one estimate: the report's fields, the text, the alignment.
struct TrajectoryReport {
  nlohmann::json json;
  std::string text;
  Sim3Alignment gt_from_est;
};

TrajectoryReport EvaluateTrajectory(const EvalArgs& args, const std::vector<StampedPose>& gt, const std::string& path,
                                    const RpeOptions& rpe_delta, std::vector<StampedPose>* poses) {
  const AlignmentMode mode = ParseAlignmentMode(args.align);
  FinishPendingOutputs(path);  // a run killed while swapping its outputs in is finished first
  *poses = ReadTumTrajectory(path);
  if (poses->empty()) throw InputError(path + ": no poses in the estimated trajectory");
  const AteResult ate = ComputeAte(gt, *poses, AteOptionsOf(args));
  TrajectoryReport out;
  out.gt_from_est = ate.gt_from_est;
  out.json["align"] = AlignmentModeName(mode);
  out.json["ate"] = AteToJson(ate);
  out.text = FormatAte(ate, mode);
  if (!args.no_rpe) {
    RpeOptions rpe_options = rpe_delta;
    rpe_options.offset = args.offset;
    // Under Sim(3) the estimate's scale is unknown: its relative motions are rescaled by
    // the ATE scale, as evaluate_rpe.py --scale would.
    rpe_options.scale = ate.gt_from_est.scale;
    RpeResult rpe;
    try {
      rpe = ComputeRpe(gt, *poses, rpe_options);
    } catch (const InputError& e) {
      throw InputError(path + ": " + e.what() + " (a shorter --rpe-delta or --no-rpe avoids this)");
    }
    out.json["rpe"] = RpeToJson(rpe);
    out.text += FormatRpe(rpe);
  }
  return out;
}

int RunEval(const EvalArgs& args) {
  const bool trajectory = !args.groundtruth.empty() || !args.estimates.empty();
  const bool objects = !args.objects_gt.empty() || !args.objects.empty();
  const bool several = args.estimates.size() > 1;
  if (!trajectory && !objects)
    throw InputError("voom eval: give --groundtruth and --estimate, or --objects-gt and --objects (or both)");
  if (trajectory && (args.groundtruth.empty() || args.estimates.empty()))
    throw InputError("voom eval: --groundtruth and --estimate go together");
  if (objects && (args.objects_gt.empty() || args.objects.empty()))
    throw InputError("voom eval: --objects-gt and --objects go together");
  if (several && (objects || !args.write_alignment.empty()))
    throw InputError("voom eval: --objects and --write-alignment take one --estimate, got " +
                     std::to_string(args.estimates.size()));
  if (!(args.max_dt > 0)) throw InputError("voom eval: --max-dt must be positive");
  if (!args.transform.empty() && args.no_align) throw InputError("voom eval: --transform and --no-align exclude each other");
  if (objects && !trajectory && args.transform.empty() && !args.no_align)
    throw InputError(
        "voom eval: the estimated objects are in the estimate's own frame (its first camera) and the ground truth "
        "in the world frame, so they cannot be compared as they are; add --groundtruth GT --estimate TRAJECTORY "
        "(aligned by the trajectory), --transform FILE (a 4x4 gt_from_est matrix), or --no-align when both files "
        "already share one frame");
  if (!(args.min_iou >= 0 && args.min_iou < 1)) throw InputError("voom eval: --min-iou must be in [0, 1)");

  nlohmann::json report = nlohmann::json::object();
  std::string text;
  // The estimate lives in its own world frame (the first camera); with a trajectory given,
  // the estimated objects are brought into the ground-truth frame by the ATE alignment.
  std::optional<Sim3Alignment> gt_from_est;
  if (trajectory) {
    // Parse the alignment and the delta before reading files so a typo fails fast.
    const AlignmentMode mode = ParseAlignmentMode(args.align);
    RpeOptions rpe_delta;
    if (!args.no_rpe) rpe_delta = ParseRpeDelta(args.rpe_delta);
    const auto gt = ReadTumTrajectory(args.groundtruth);
    if (gt.empty()) throw InputError(args.groundtruth + ": no poses in the ground-truth trajectory");
    std::vector<std::vector<StampedPose>> runs(args.estimates.size());
    for (size_t k = 0; k < args.estimates.size(); ++k) {
      const std::string& path = args.estimates[k];
      TrajectoryReport one = EvaluateTrajectory(args, gt, path, rpe_delta, &runs[k]);
      if (!several) {
        gt_from_est = one.gt_from_est;
        report.update(one.json);
        text += one.text;
        continue;
      }
      one.json["estimate"] = path;
      report["runs"].push_back(one.json);
      text += "run " + std::to_string(k + 1) + ": " + path + "\n" + one.text;
    }
    if (several) {
      const SharedErrorResult shared = ComputeSharedError(gt, runs, AteOptionsOf(args));
      report["shared"] = {{"runs", shared.runs},
                          {"stamps", shared.stamps},
                          {"run_rmse", shared.run_rmse},
                          {"shared_rmse", shared.shared_rmse},
                          {"own_rmse", shared.own_rmse}};
      char line[256];
      std::snprintf(line, sizeof line,
                    "shared error of the %zu runs (over the %zu ground-truth stamps all of them associate with):\n"
                    "  shared_rmse %f m\n  own_rmse %f m\n",
                    shared.runs, shared.stamps, shared.shared_rmse, shared.own_rmse);
      text += line;
    }
    if (!args.write_alignment.empty()) {
      WriteTransformFile(args.write_alignment, *gt_from_est,
                         "gt_from_est of voom eval (" + std::string(AlignmentModeName(mode)) + " ATE alignment of " +
                             args.estimates.front() + " to " + args.groundtruth + ")");
      text += "alignment gt_from_est written to " + args.write_alignment + "\n";
      report["alignment_file"] = args.write_alignment;
    }
  }
  if (objects) {
    eval::ObjectEvalOptions options;
    options.min_iou = args.min_iou;
    options.same_category = args.match_category;
    const auto gt = ReadObjectFile(args.objects_gt);
    auto est = ReadObjectFile(args.objects);
    std::string source = "trajectory";
    if (!args.transform.empty()) {
      gt_from_est = ReadTransformFile(args.transform);
      source = "transform";
    } else if (args.no_align) {
      gt_from_est = Sim3Alignment();
      source = "none";
    }
    for (ObjectRecord& o : est) {
      o.center = gt_from_est->Apply(o.center);
      o.axes *= gt_from_est->scale;
      o.rotation = Eigen::Quaterniond(gt_from_est->rotation) * o.rotation;
    }
    const Eigen::Quaterniond q(gt_from_est->rotation);
    const Eigen::Vector3d& t = gt_from_est->translation;
    report["objects_alignment"] = {{"source", source},
                                   {"rotation", {q.x(), q.y(), q.z(), q.w()}},
                                   {"translation", {t.x(), t.y(), t.z()}},
                                   {"scale", gt_from_est->scale}};
    if (!args.transform.empty()) report["objects_alignment"]["file"] = args.transform;
    if (source == "trajectory") text += "objects aligned to the ground truth by the trajectory alignment\n";
    if (source == "transform") text += "objects aligned to the ground truth by " + args.transform + "\n";
    if (source == "none") text += "objects compared without alignment (--no-align)\n";
    const eval::ObjectEvalResult result = eval::EvaluateObjects(gt, est, options);
    report["objects"] = ObjectEvalToJson(result);
    text += FormatObjectEval(result);
  }
  if (args.json) {
    std::printf("%s\n", report.dump(2).c_str());
  } else {
    std::fputs(text.c_str(), stdout);
  }
  return 0;
}

}  // namespace

void AddEvalCommand(CLI::App& app, CommandAction& action) {
  auto args = std::make_shared<EvalArgs>();
  CLI::App* sub = app.add_subcommand(
      "eval",
      "Evaluate a trajectory (ATE / RPE, as the TUM RGB-D benchmark tools) and/or an object map (3D IoU matching)");
  sub->add_option("--groundtruth", args->groundtruth, "ground-truth trajectory (TUM: t tx ty tz qx qy qz qw)");
  sub->add_option("--estimate", args->estimates,
                  "estimated trajectory (TUM format); several: runs of one sequence (e.g. a perturbation set), each "
                  "evaluated, then the error they share and each run's own");
  sub->add_option("--align", args->align, "ATE alignment: se3 (rotation + translation) or sim3 (+ scale; RPE then uses that scale)")
      ->capture_default_str();
  sub->add_option("--max-dt", args->max_dt, "maximum timestamp difference for association (s)")
      ->capture_default_str();
  sub->add_option("--offset", args->offset, "time offset added to the estimate's timestamps (s)")
      ->capture_default_str();
  sub->add_option("--rpe-delta", args->rpe_delta,
                  "RPE fixed delta with unit: s (seconds), f (frames), m, rad or deg, e.g. 1s or 10f")
      ->capture_default_str();
  sub->add_flag("--no-rpe", args->no_rpe, "skip the relative pose error");
  sub->add_option("--objects-gt", args->objects_gt, "ground-truth objects (objects_gt.json)");
  sub->add_option("--objects", args->objects, "estimated objects (objects.json)");
  sub->add_option("--write-alignment", args->write_alignment,
                  "write the trajectory alignment gt_from_est as a 4x4 matrix file (for voom compare --transform or "
                  "voom eval --transform)");
  sub->add_option("--transform", args->transform,
                  "objects: 4x4 gt_from_est matrix file (16 numbers) instead of the trajectory alignment");
  sub->add_flag("--no-align", args->no_align, "objects: compare as they are (both files in one frame)");
  sub->add_option("--min-iou", args->min_iou, "a match needs 3D IoU above this (0: any overlap)")
      ->capture_default_str();
  sub->add_flag("--match-category", args->match_category, "only match objects of the same category");
  sub->add_flag("--json", args->json, "print one JSON object instead of text");
  sub->callback([&action, args] { action = [args] { return RunEval(*args); }; });
}

}  // namespace voom::cli
