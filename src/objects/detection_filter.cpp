#include "voom/objects/detection_filter.h"

#include <algorithm>
#include <cmath>
#include <numeric>

#include "voom/core/error.h"

namespace voom {

ObservationModel ParseObservationModel(const std::string& name) {
  if (name == "m1" || name == "M1") return ObservationModel::kM1;
  if (name == "m2" || name == "M2") return ObservationModel::kM2;
  throw ConfigError("Objects.observation: '" + name + "' is not one of m1, m2");
}

const char* ObservationModelName(ObservationModel model) { return model == ObservationModel::kM1 ? "m1" : "m2"; }

const char* RejectReasonName(RejectReason reason) {
  switch (reason) {
    case RejectReason::kNone: return "kept";
    case RejectReason::kNonFinite: return "non-finite number";
    case RejectReason::kZeroSize: return "zero-size box";
    case RejectReason::kDegenerateEllipse: return "degenerate ellipse";
    case RejectReason::kOutsideImage: return "outside the image";
    case RejectReason::kLowScore: return "score below threshold";
    case RejectReason::kTooSmall: return "box too small";
    case RejectReason::kTooLarge: return "box too large";
    case RejectReason::kInconsistent: return "ellipse inconsistent with box";
    case RejectReason::kDuplicate: return "duplicate";
  }
  return "unknown";
}

namespace {
Box RawBox(const Detection& d) { return {d.x1, d.y1, d.x2, d.y2}; }
Ellipse RawEllipse(const Detection& d) {
  return Ellipse::FromVoom(d.ellipse_cx, d.ellipse_cy, d.ellipse_w, d.ellipse_h, d.ellipse_theta);
}
}  // namespace

RejectReason CheckDetection(const Detection& d, const PinholeCamera& camera, const ObjectOptions& options) {
  for (double v : {d.score, d.x1, d.y1, d.x2, d.y2, d.ellipse_cx, d.ellipse_cy, d.ellipse_w, d.ellipse_h,
                   d.ellipse_theta}) {
    if (!std::isfinite(v)) return RejectReason::kNonFinite;
  }
  const Box box = RawBox(d);
  if (!(box.Width() > 0) || !(box.Height() > 0)) return RejectReason::kZeroSize;
  if (!(d.ellipse_w > 0) || !(d.ellipse_h > 0)) return RejectReason::kDegenerateEllipse;
  const Box image{0.0, 0.0, double(camera.width), double(camera.height)};
  const Ellipse ellipse = RawEllipse(d);
  if (Box::Intersection(box, image).Area() < 0.5 * box.Area() || !image.Contains(ellipse.center)) {
    return RejectReason::kOutsideImage;
  }
  if (d.score < options.min_score) return RejectReason::kLowScore;
  if (box.Area() < options.min_box_area) return RejectReason::kTooSmall;
  if (box.Area() > options.max_box_area_fraction * image.Area()) return RejectReason::kTooLarge;
  const double gw = 0.25 * box.Width(), gh = 0.25 * box.Height();
  const Box grown{box.x1 - gw, box.y1 - gh, box.x2 + gw, box.y2 + gh};
  if (!grown.Contains(ellipse.center) || BoxIoU(ellipse.BoundingBox(), box) < 0.25) {
    return RejectReason::kInconsistent;
  }
  return RejectReason::kNone;
}

FilterResult FilterDetections(const std::vector<Detection>& detections, const PinholeCamera& camera,
                              const ObjectOptions& options) {
  FilterResult result;
  std::vector<int> candidates;
  for (int i = 0; i < int(detections.size()); ++i) {
    const RejectReason reason = CheckDetection(detections[i], camera, options);
    if (reason == RejectReason::kNone) {
      candidates.push_back(i);
    } else {
      result.rejected.push_back({i, reason});
    }
  }
  // Greedy non-maximum suppression, highest score first (stable for equal scores).
  std::stable_sort(candidates.begin(), candidates.end(),
                   [&](int a, int b) { return detections[a].score > detections[b].score; });
  std::vector<int> kept;
  for (int i : candidates) {
    const Box box = RawBox(detections[i]);
    bool duplicate = false;
    for (int k : kept) {
      const double iou = BoxIoU(box, RawBox(detections[k]));
      const bool same = detections[k].category_id == detections[i].category_id;
      if (iou > (same ? options.duplicate_iou_same : options.duplicate_iou_other)) {
        duplicate = true;
        break;
      }
    }
    if (duplicate) {
      result.rejected.push_back({i, RejectReason::kDuplicate});
    } else {
      kept.push_back(i);
    }
  }
  std::sort(kept.begin(), kept.end());
  std::sort(result.rejected.begin(), result.rejected.end(),
            [](const RejectedDetection& a, const RejectedDetection& b) { return a.index < b.index; });
  for (int i : kept) {
    const Detection& d = detections[i];
    ObjectDetection o;
    o.index = i;
    o.category = d.category_id;
    o.score = d.score;
    o.raw_box = RawBox(d);
    o.box = UndistortBox(o.raw_box, camera);
    o.ellipse = UndistortEllipse(RawEllipse(d), camera);
    o.box_ellipse = Ellipse::InscribedInBox(o.box);
    const double m = options.border_margin;
    o.truncated = o.raw_box.x1 <= m || o.raw_box.y1 <= m || o.raw_box.x2 >= camera.width - m ||
                  o.raw_box.y2 >= camera.height - m;
    result.kept.push_back(o);
  }
  return result;
}

}  // namespace voom
