#include "voom/eval/report.h"

#include <cstdarg>
#include <cstdio>

#include <Eigen/Geometry>

#include "voom/core/coco.h"

namespace voom {

using nlohmann::json;

namespace {

std::string Line(const char* format, ...) __attribute__((format(printf, 1, 2)));
std::string Line(const char* format, ...) {
  char buffer[512];
  va_list args;
  va_start(args, format);
  std::vsnprintf(buffer, sizeof(buffer), format, args);
  va_end(args);
  return std::string(buffer) + "\n";
}

}  // namespace

json AteToJson(const AteResult& ate) {
  const Eigen::Quaterniond q(ate.gt_from_est.rotation);
  const auto& s = ate.stats;
  return json{{"pairs", s.count},
              {"rmse", s.rmse},
              {"mean", s.mean},
              {"median", s.median},
              {"std", s.std},
              {"min", s.min},
              {"max", s.max},
              {"scale", ate.gt_from_est.scale},
              {"rotation", {q.x(), q.y(), q.z(), q.w()}},
              {"translation",
               {ate.gt_from_est.translation.x(), ate.gt_from_est.translation.y(), ate.gt_from_est.translation.z()}}};
}

json RpeToJson(const RpeResult& rpe) {
  const auto& t = rpe.trans;
  const auto& r = rpe.rot_deg;
  return json{{"pairs", t.count},
              {"delta", rpe.options.delta},
              {"unit", DeltaUnitName(rpe.options.unit)},
              {"trans_rmse", t.rmse},
              {"trans_mean", t.mean},
              {"trans_median", t.median},
              {"trans_std", t.std},
              {"trans_min", t.min},
              {"trans_max", t.max},
              {"rot_rmse_deg", r.rmse},
              {"rot_mean_deg", r.mean},
              {"rot_median_deg", r.median},
              {"rot_std_deg", r.std},
              {"rot_min_deg", r.min},
              {"rot_max_deg", r.max}};
}

json ObjectEvalToJson(const eval::ObjectEvalResult& o) {
  json per_category = json::array();
  for (const auto& c : o.per_category) {
    per_category.push_back({{"category", c.category},
                            {"name", CocoName(c.category)},
                            {"gt", c.gt},
                            {"est", c.est},
                            {"matched", c.matched},
                            {"matched_same_class", c.matched_same_class}});
  }
  json matches = json::array();
  for (const auto& m : o.matches) {
    matches.push_back({{"gt_id", m.gt_id},
                       {"est_id", m.est_id},
                       {"gt_category", m.gt_category},
                       {"est_category", m.est_category},
                       {"iou", m.iou},
                       {"center_error", m.center_error}});
  }
  return json{{"gt_count", o.gt_count},
              {"est_count", o.est_count},
              {"matched", o.matches.size()},
              {"same_category_matches", o.same_category_matches},
              {"mean_center_error", o.mean_center_error},
              {"mean_iou", o.mean_iou},
              {"precision", o.precision},
              {"recall", o.recall},
              {"min_iou", o.options.min_iou},
              {"same_category", o.options.same_category},
              {"per_category", per_category},
              {"matches", matches}};
}

std::string FormatAte(const AteResult& ate, AlignmentMode mode) {
  const auto& s = ate.stats;
  std::string out;
  out += Line("absolute trajectory error (alignment %s%s)", AlignmentModeName(mode),
              mode == AlignmentMode::kSim3 ? (", scale " + std::to_string(ate.gt_from_est.scale)).c_str() : "");
  out += Line("  compared_pose_pairs %zu pairs", s.count);
  out += Line("  absolute_translational_error.rmse   %.6f m", s.rmse);
  out += Line("  absolute_translational_error.mean   %.6f m", s.mean);
  out += Line("  absolute_translational_error.median %.6f m", s.median);
  out += Line("  absolute_translational_error.std    %.6f m", s.std);
  out += Line("  absolute_translational_error.min    %.6f m", s.min);
  out += Line("  absolute_translational_error.max    %.6f m", s.max);
  return out;
}

std::string FormatRpe(const RpeResult& rpe) {
  const auto& t = rpe.trans;
  const auto& r = rpe.rot_deg;
  std::string out;
  out += Line("relative pose error (fixed delta %g %s)", rpe.options.delta, DeltaUnitName(rpe.options.unit));
  out += Line("  compared_pose_pairs %zu pairs", t.count);
  out += Line("  translational_error.rmse   %.6f m", t.rmse);
  out += Line("  translational_error.mean   %.6f m", t.mean);
  out += Line("  translational_error.median %.6f m", t.median);
  out += Line("  translational_error.std    %.6f m", t.std);
  out += Line("  translational_error.min    %.6f m", t.min);
  out += Line("  translational_error.max    %.6f m", t.max);
  out += Line("  rotational_error.rmse      %.6f deg", r.rmse);
  out += Line("  rotational_error.mean      %.6f deg", r.mean);
  out += Line("  rotational_error.median    %.6f deg", r.median);
  out += Line("  rotational_error.std       %.6f deg", r.std);
  out += Line("  rotational_error.min       %.6f deg", r.min);
  out += Line("  rotational_error.max       %.6f deg", r.max);
  return out;
}

std::string FormatObjectEval(const eval::ObjectEvalResult& o) {
  std::string out;
  out += Line("object map (match: 3D IoU > %g%s)", o.options.min_iou,
              o.options.same_category ? ", same category" : "");
  out += Line("  ground-truth objects  %zu", o.gt_count);
  out += Line("  estimated objects     %zu", o.est_count);
  out += Line("  matched               %zu (same category %zu)", o.matches.size(), o.same_category_matches);
  out += Line("  precision             %.4f", o.precision);
  out += Line("  recall                %.4f", o.recall);
  if (o.matches.empty()) {
    out += Line("  mean centre error     n/a (no match)");
    out += Line("  mean 3D IoU           n/a (no match)");
  } else {
    out += Line("  mean centre error     %.6f m", o.mean_center_error);
    out += Line("  mean 3D IoU           %.6f", o.mean_iou);
  }
  out += Line("  per category (gt / est / matched / matched with the same class):");
  for (const auto& c : o.per_category) {
    out += Line("    %3d %-16s %4zu %4zu %4zu %4zu", c.category, CocoName(c.category).c_str(), c.gt, c.est, c.matched,
                c.matched_same_class);
  }
  return out;
}

}  // namespace voom
