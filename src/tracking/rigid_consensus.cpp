#include "voom/tracking/rigid_consensus.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <iterator>
#include <random>

namespace voom {

Rigid3 FitRigid(const std::vector<Eigen::Vector3d>& a, const std::vector<Eigen::Vector3d>& b) {
  Eigen::Matrix3Xd src(3, a.size()), dst(3, b.size());
  for (size_t i = 0; i < a.size(); ++i) {
    src.col(Eigen::Index(i)) = a[i];
    dst.col(Eigen::Index(i)) = b[i];
  }
  const Eigen::Matrix4d t = Eigen::umeyama(src, dst, false);
  return Rigid3(Eigen::Matrix3d(t.block<3, 3>(0, 0)), Eigen::Vector3d(t.block<3, 1>(0, 3)));
}

PointPair MakePointPair(const FrameFeatures& f, size_t i, const Eigen::Vector3d& world, const PinholeCamera& camera,
                        double weight) {
  const cv::KeyPoint& kp = f.keypoints_undistorted[i];
  PointPair pair;
  pair.world = world;
  pair.camera = f.UnprojectKeypoint(i, camera);
  pair.pixel = Eigen::Vector2d(kp.pt.x, kp.pt.y);
  pair.u_right = f.u_right[i];
  pair.inv_sigma2 = f.scales.inv_level_sigma2[size_t(kp.octave)];
  pair.weight = weight;
  return pair;
}

namespace {

// Loose 3D distance for the hypotheses, for a point measured at `depth` by an RGB-D camera:
// 3 sigma of the depth noise (Kinect: sigma_z = 1.425e-3 z^2, Khoshelham & Elberink 2012) plus
// 1 cm for the map point's own error.
double DepthInlierThreshold(double depth) { return 0.01 + 3 * 1.425e-3 * depth * depth; }

std::vector<size_t> Inliers3d(const Rigid3& cam_from_world, const std::vector<PointPair>& pairs) {
  std::vector<size_t> inliers;
  for (size_t k = 0; k < pairs.size(); ++k)
    if ((cam_from_world * pairs[k].world - pairs[k].camera).norm() < DepthInlierThreshold(pairs[k].camera.z()))
      inliers.push_back(k);
  return inliers;
}

double Support(const std::vector<PointPair>& pairs, const std::vector<size_t>& inliers) {
  double s = 0;
  for (size_t k : inliers) s += pairs[k].weight;
  return s;
}

}  // namespace

std::vector<size_t> PoseConsensus::Inliers(const Rigid3& cam_from_world, const std::vector<PointPair>& pairs) const {
  std::vector<size_t> inliers;
  for (size_t k = 0; k < pairs.size(); ++k) {
    const PointPair& p = pairs[k];
    const Eigen::Vector3d pc = cam_from_world * p.world;
    if (pc.z() <= 0) continue;
    const double u = intrinsics_.fx * pc.x() / pc.z() + intrinsics_.cx;
    const double v = intrinsics_.fy * pc.y() / pc.z() + intrinsics_.cy;
    const double ur_error = intrinsics_.disparity_weight * (u - intrinsics_.bf / pc.z() - p.u_right);
    const double e2 = (u - p.pixel.x()) * (u - p.pixel.x()) + (v - p.pixel.y()) * (v - p.pixel.y()) + ur_error * ur_error;
    if (e2 * p.inv_sigma2 <= options_.chi2_stereo) inliers.push_back(k);
  }
  return inliers;
}

RigidConsensus PoseConsensus::Find(const std::vector<PointPair>& pairs, int iterations, uint32_t seed) const {
  RigidConsensus best;
  if (pairs.size() < 3) return best;
  std::mt19937 rng(seed);
  std::uniform_int_distribution<size_t> pick(0, pairs.size() - 1);
  std::vector<size_t> hypothesis_inliers;
  Rigid3 hypothesis;
  double hypothesis_support = 0;
  for (int it = 0; it < iterations; ++it) {
    const size_t i0 = pick(rng), i1 = pick(rng), i2 = pick(rng);
    if (i0 == i1 || i0 == i2 || i1 == i2) continue;
    const Rigid3 t = FitRigid({pairs[i0].world, pairs[i1].world, pairs[i2].world},
                              {pairs[i0].camera, pairs[i1].camera, pairs[i2].camera});
    std::vector<size_t> inliers = Inliers3d(t, pairs);
    const double support = Support(pairs, inliers);
    if (support > hypothesis_support) {
      hypothesis_inliers = std::move(inliers);
      hypothesis_support = support;
      hypothesis = t;
    }
  }
  if (hypothesis_inliers.size() < 3) return best;
  // Refined as tracking optimises a pose, on the hypothesis's pairs.
  std::vector<PoseObservation> observations;
  for (size_t k : hypothesis_inliers) {
    PoseObservation o;
    o.point_world = pairs[k].world;
    o.pixel = pairs[k].pixel;
    o.u_right = pairs[k].u_right;
    o.inv_sigma2 = pairs[k].inv_sigma2;
    observations.push_back(o);
  }
  const PoseOptimizationResult refined = OptimizePose(hypothesis, intrinsics_, observations, options_);
  best.cam_from_world = refined.cam_from_world;
  best.inliers = Inliers(best.cam_from_world, pairs);
  best.support = Support(pairs, best.inliers);
  return best;
}

std::vector<size_t> PoseConsensus::Agreeing(const RigidConsensus& consensus, const Rigid3& cam_from_world,
                                            const std::vector<PointPair>& pairs) const {
  const std::vector<size_t> as_is = Inliers(cam_from_world, pairs);
  std::vector<size_t> agreed;
  std::set_intersection(consensus.inliers.begin(), consensus.inliers.end(), as_is.begin(), as_is.end(),
                        std::back_inserter(agreed));
  return agreed;
}

}  // namespace voom
