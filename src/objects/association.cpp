#include "voom/objects/association.h"

#include "voom/core/error.h"
#include "voom/objects/hungarian.h"
#include "voom/objects/wasserstein.h"

namespace voom {

AssociationMethod ParseAssociationMethod(const std::string& name) {
  if (name == "da1" || name == "DA1") return AssociationMethod::kDA1;
  if (name == "da2" || name == "DA2") return AssociationMethod::kDA2;
  if (name == "da3" || name == "DA3") return AssociationMethod::kDA3;
  if (name == "da4" || name == "DA4") return AssociationMethod::kDA4;
  throw ConfigError("Objects.association: '" + name + "' is not one of da1, da2, da3, da4");
}

const char* AssociationMethodName(AssociationMethod method) {
  switch (method) {
    case AssociationMethod::kDA1: return "da1";
    case AssociationMethod::kDA2: return "da2";
    case AssociationMethod::kDA3: return "da3";
    case AssociationMethod::kDA4: return "da4";
  }
  return "unknown";
}

Ellipse EstimatedEllipse(const Ellipse& projected, ObservationModel model) {
  return model == ObservationModel::kM1 ? Ellipse::InscribedInBox(projected.BoundingBox()) : projected;
}

PairScore ScorePair(AssociationMethod method, const ObjectDetection& detection, const ObjectProjection& object,
                    ObservationModel model, const ObjectOptions& options) {
  PairScore result;
  const bool same = detection.category == object.category;
  switch (method) {
    case AssociationMethod::kDA1:
    case AssociationMethod::kDA2: {
      if (method == AssociationMethod::kDA1 && !same) return result;
      const double iou = BoxIoU(detection.box, object.BoundingBox());
      result.valid = iou >= options.iou_threshold;
      result.score = iou;
      return result;
    }
    case AssociationMethod::kDA3: {
      const double iou = BoxIoU(detection.box, object.BoundingBox());
      const double threshold = same ? kDa3SameCategoryIou : options.iou_threshold;
      const double shape = ShapeSimilarity(detection.Observed(model), EstimatedEllipse(object.ellipse, model));
      result.valid = iou >= threshold && iou > 0;
      result.score = iou * shape;
      return result;
    }
    case AssociationMethod::kDA4: {
      const double nwd = NormalisedWasserstein(detection.Observed(model), EstimatedEllipse(object.ellipse, model),
                                               options.nwd_constant);
      result.valid = nwd > options.nwd_threshold;
      result.score = nwd;
      return result;
    }
  }
  return result;
}

std::vector<int> AssociateDetections(const std::vector<ObjectDetection>& detections,
                                     const std::vector<ObjectProjection>& objects, AssociationMethod method,
                                     ObservationModel model, const ObjectOptions& options) {
  const int n = int(detections.size()), m = int(objects.size());
  if (n == 0 || m == 0) return std::vector<int>(n, -1);
  Eigen::MatrixXd score = Eigen::MatrixXd::Zero(n, m);
  Eigen::Matrix<bool, Eigen::Dynamic, Eigen::Dynamic> valid(n, m);
  for (int i = 0; i < n; ++i) {
    for (int j = 0; j < m; ++j) {
      const PairScore s = ScorePair(method, detections[i], objects[j], model, options);
      valid(i, j) = s.valid;
      score(i, j) = s.valid ? s.score : 0.0;
    }
  }
  return MaxScoreMatching(score, valid);
}

}  // namespace voom
