#pragma once
// Object frontend: turns raw detections (distorted image) into observations the object
// map uses (undistorted pixels), rejecting the unusable ones with a reason.
#include <string>
#include <vector>

#include "voom/core/camera.h"
#include "voom/core/config.h"
#include "voom/io/detections.h"
#include "voom/objects/ellipse.h"

namespace voom {

// Which ellipse stands for a detection: M1 = inscribed in the box (OA-SLAM), M2 = the
// instance-contour ellipse from the JSON (VOOM).
enum class ObservationModel { kM1, kM2 };
// "m1" | "m2"; throws ConfigError otherwise.
ObservationModel ParseObservationModel(const std::string& name);
const char* ObservationModelName(ObservationModel model);

enum class RejectReason {
  kNone = 0,
  kNonFinite,          // NaN / inf anywhere
  kZeroSize,           // box with zero (or negative) width or height
  kDegenerateEllipse,  // ellipse axes zero / negative (box fine)
  kOutsideImage,       // box (mostly) outside the image
  kLowScore,           // score < min_score
  kTooSmall,           // box area < min_box_area
  kTooLarge,           // box area > max_box_area_fraction * image area
  kInconsistent,       // ellipse does not belong to the box
  kDuplicate,          // overlaps a kept, higher-scoring detection
};
const char* RejectReasonName(RejectReason reason);

// A kept detection, in undistorted pixels.
struct ObjectDetection {
  int index = -1;        // in the frame's detection list
  int category = 0;
  double score = 0;
  Box raw_box;           // as detected (distorted image)
  Box box;               // undistorted
  Ellipse ellipse;       // M2: the JSON ellipse, undistorted
  Ellipse box_ellipse;   // M1: ellipse inscribed in the undistorted box
  bool truncated = false;  // raw box within Objects.borderMargin of the image border

  const Ellipse& Observed(ObservationModel model) const {
    return model == ObservationModel::kM1 ? box_ellipse : ellipse;
  }
};

struct RejectedDetection {
  int index = -1;
  RejectReason reason = RejectReason::kNone;
};

struct FilterResult {
  std::vector<ObjectDetection> kept;      // in input order
  std::vector<RejectedDetection> rejected;
};

// One detection's own checks (everything but duplicates), in the order the enum lists
// them; kNone when usable. `camera` is the (distorted) image camera.
//  - outside image: less than 50% of the box inside the image, or ellipse centre outside it;
//  - consistent: ellipse centre inside the box grown by 25% of its size on each side, and
//    the ellipse's bounding box overlapping the box with IoU >= 0.25.
RejectReason CheckDetection(const Detection& detection, const PinholeCamera& camera, const ObjectOptions& options);

// Checks every detection, then drops duplicates greedily by decreasing score: a detection
// overlapping an already kept one with box IoU > duplicate_iou_same (same category) or
// > duplicate_iou_other (different categories) is rejected as kDuplicate.
FilterResult FilterDetections(const std::vector<Detection>& detections, const PinholeCamera& camera,
                              const ObjectOptions& options);

}  // namespace voom
