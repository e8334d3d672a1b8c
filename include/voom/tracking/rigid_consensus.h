#pragma once
// Pose consensus of object-guided matches (old map point <-> keypoint with depth). Used to
// check them: in tracking (do the old points an object offers agree with the predicted pose,
// or with a pose centimetres away, i.e. has the map drifted?) and in mapping's object-guided
// fusion (which pose do they give the keyframe?).
//
// Hypotheses: rigid fits (Umeyama, no scale) of minimal 3-point samples of the 3D-3D pairs
// (camera-frame points from depth), scored by the summed weights of the pairs within a loose 3D
// distance (depth noise). The best is refined by the pose optimiser (pose_optimizer.h) on those
// pairs, and the final inliers are those within its chi2 thresholds (reprojection plus virtual
// stereo u_right = u - bf / z): the test tracking itself applies. In 3D a map point's depth
// error dominates (it is the sensor's, growing with z^2), in the image it is small, so only the
// reprojection test separates two versions of a map a few centimetres apart.
#include <cstdint>
#include <vector>

#include <Eigen/Core>

#include "voom/core/camera.h"
#include "voom/core/rigid3.h"
#include "voom/features/frame_features.h"
#include "voom/tracking/pose_optimizer.h"

namespace voom {

struct PointPair {
  Eigen::Vector3d world, camera;  // map point; keypoint back-projected with its depth
  Eigen::Vector2d pixel;          // undistorted keypoint
  double u_right = 0;             // keypoint's virtual right coordinate (u - bf / depth)
  double inv_sigma2 = 1;          // 1 / sigma^2 of the keypoint's pyramid level
  double weight = 1;              // a hypothesis scores the weights of its inliers
};

// The pair of keypoint `i` of `f` (it needs depth) and a map point.
PointPair MakePointPair(const FrameFeatures& f, size_t i, const Eigen::Vector3d& world, const PinholeCamera& camera,
                        double weight);

struct RigidConsensus {
  std::vector<size_t> inliers;  // ascending indices into the pairs (chi2 inliers of the pose)
  Rigid3 cam_from_world;
  double support = 0;           // summed weight of the inliers
};

// Least-squares rigid transform b_from_a from >= 3 point pairs (Umeyama, no scale).
Rigid3 FitRigid(const std::vector<Eigen::Vector3d>& a, const std::vector<Eigen::Vector3d>& b);

class PoseConsensus {
 public:
  PoseConsensus(const ProjectionIntrinsics& intrinsics, const PoseOptimizerOptions& options)
      : intrinsics_(intrinsics), options_(options) {}

  // Pairs within the chi2 thresholds under cam_from_world, ascending.
  std::vector<size_t> Inliers(const Rigid3& cam_from_world, const std::vector<PointPair>& pairs) const;

  // Best-supported hypothesis over `iterations` samples (seeded: repeatable), refined; empty
  // inliers when there are fewer than 3 pairs or no hypothesis holds.
  RigidConsensus Find(const std::vector<PointPair>& pairs, int iterations, uint32_t seed) const;

  // The inliers of `consensus` that are also inliers of `cam_from_world` (e.g. the pose the
  // map gives the frame), ascending.
  std::vector<size_t> Agreeing(const RigidConsensus& consensus, const Rigid3& cam_from_world,
                               const std::vector<PointPair>& pairs) const;

 private:
  ProjectionIntrinsics intrinsics_;
  PoseOptimizerOptions options_;
};

}  // namespace voom
