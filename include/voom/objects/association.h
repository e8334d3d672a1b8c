#pragma once
// Per-frame data association between filtered detections and the objects visible from
// the tracked pose, one-to-one by the Hungarian algorithm on a method-specific score.
//
//  DA1 (OA-SLAM)   valid: same category and box IoU >= iou_threshold; score = IoU.
//  DA2             valid: box IoU >= iou_threshold, any category;     score = IoU.
//  DA3 (QISO-SLAM) score = IoU * S, S = Bhattacharyya coefficient of the two ellipses'
//                  centred Gaussians (shape: size, aspect, orientation; 1 iff equal);
//                  valid: IoU >= 0.1 for the same category, IoU >= iou_threshold otherwise.
//  DA4 (VOOM)      score = NWD = exp(-W2 / C) of the ellipses; valid: NWD > nwd_threshold,
//                  any category.
// Boxes are the detection's undistorted box and the projected ellipse's bounding box;
// ellipses are compared under the observation model (M1: box-inscribed ellipses on both
// sides, M2: contour ellipse vs projected ellipse).
#include <cstdint>
#include <string>
#include <vector>

#include "voom/core/config.h"
#include "voom/objects/detection_filter.h"
#include "voom/objects/ellipse.h"

namespace voom {

enum class AssociationMethod { kDA1, kDA2, kDA3, kDA4 };
// "da1".."da4"; throws ConfigError otherwise.
AssociationMethod ParseAssociationMethod(const std::string& name);
const char* AssociationMethodName(AssociationMethod method);

// DA3's IoU threshold for detections of the object's own category.
constexpr double kDa3SameCategoryIou = 0.1;

// An object as seen from the current pose (undistorted pixels).
struct ObjectProjection {
  int64_t object_id = -1;
  int category = 0;
  Ellipse ellipse;  // projected ellipsoid outline
  Box BoundingBox() const { return ellipse.BoundingBox(); }
};

// The estimated ellipse the observation model compares with: M2 the projected outline,
// M1 the ellipse inscribed in its bounding box.
Ellipse EstimatedEllipse(const Ellipse& projected, ObservationModel model);

struct PairScore {
  bool valid = false;
  double score = 0;
};
PairScore ScorePair(AssociationMethod method, const ObjectDetection& detection, const ObjectProjection& object,
                    ObservationModel model, const ObjectOptions& options);

// Per detection: index into `objects`, or -1 (unmatched). One-to-one, maximum total score.
std::vector<int> AssociateDetections(const std::vector<ObjectDetection>& detections,
                                     const std::vector<ObjectProjection>& objects, AssociationMethod method,
                                     ObservationModel model, const ObjectOptions& options);

}  // namespace voom
