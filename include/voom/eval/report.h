#pragma once
// Human-readable and JSON forms of the evaluation results, shared by `voom eval` and the
// benchmarks. JSON keys:
//   ate     {pairs, rmse, mean, median, std, min, max, scale, rotation [qx,qy,qz,qw],
//            translation [x,y,z]}   (metres; rotation/translation/scale: gt_from_est)
//   rpe     {pairs, delta, unit, trans_rmse, trans_mean, trans_median, trans_std,
//            trans_min, trans_max, rot_rmse_deg, rot_mean_deg, rot_median_deg,
//            rot_std_deg, rot_min_deg, rot_max_deg}
//   objects {gt_count, est_count, matched, same_category_matches, mean_center_error,
//            mean_iou, precision, recall, min_iou, same_category,
//            per_category [{category, name, gt, est, matched, matched_same_class}],
//            matches [{gt_id, est_id, gt_category, est_category, iou, center_error}]}
#include <string>

#include <nlohmann/json.hpp>

#include "voom/eval/object_eval.h"
#include "voom/eval/trajectory_eval.h"

namespace voom {

nlohmann::json AteToJson(const AteResult& ate);
nlohmann::json RpeToJson(const RpeResult& rpe);
nlohmann::json ObjectEvalToJson(const eval::ObjectEvalResult& objects);

// Multi-line text blocks, TUM-script-like names and units, 6 decimals.
std::string FormatAte(const AteResult& ate, AlignmentMode mode);
std::string FormatRpe(const RpeResult& rpe);
std::string FormatObjectEval(const eval::ObjectEvalResult& objects);

}  // namespace voom
