// Pose-only optimisation: residual Jacobians against central differences, recovery of a perturbed
// pose under gross outliers, outlier classification, edge cases, timing.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <functional>
#include <limits>
#include <random>
#include <vector>

#include <gtest/gtest.h>

#include "support/test_support.h"
#include "voom/core/timing.h"
#include "voom/tracking/pose_optimizer.h"
#include "tracking/reprojection_residuals.h"

namespace voom {
namespace {

ProjectionIntrinsics TestIntrinsics() { return ProjectionIntrinsics{525.0, 523.0, 319.5, 239.5, 40.0}; }

Rigid3 TestCamFromWorld() {
  const Eigen::Quaterniond rotation(Eigen::AngleAxisd(0.3, Eigen::Vector3d(0.2, -1.0, 0.4).normalized()));
  return Rigid3(rotation, Eigen::Vector3d(0.4, -0.2, 1.1));
}

// Left perturbation of `translation_m` metres and `angle_rad` radians along fixed random axes.
Rigid3 Perturb(const Rigid3& cam_from_world, double translation_m, double angle_rad, std::mt19937& rng) {
  std::normal_distribution<double> normal(0.0, 1.0);
  const Eigen::Vector3d axis = Eigen::Vector3d(normal(rng), normal(rng), normal(rng)).normalized();
  const Eigen::Vector3d direction = Eigen::Vector3d(normal(rng), normal(rng), normal(rng)).normalized();
  Vector6d xi;
  xi << angle_rad * axis, translation_m * direction;
  return Rigid3::Exp(xi) * cam_from_world;
}

struct SyntheticMatches {
  std::vector<PoseObservation> observations;
  std::vector<bool> is_outlier;  // ground truth
};

// Points 1-6 m in front of the true camera; keypoint levels 0-7 (scale 1.2); inlier pixel noise
// 0.5 px times the level scale; a fraction of gross outliers displaced by 15-150 px.
SyntheticMatches MakeMatches(const Rigid3& cam_from_world, int count, double stereo_fraction,
                             double outlier_fraction, std::mt19937& rng) {
  const ProjectionIntrinsics intrinsics = TestIntrinsics();
  std::uniform_real_distribution<double> uniform(0.0, 1.0);
  std::normal_distribution<double> normal(0.0, 1.0);
  const Rigid3 world_from_cam = cam_from_world.Inverse();
  SyntheticMatches matches;
  for (int i = 0; i < count; ++i) {
    const double u = 10.0 + 620.0 * uniform(rng);
    const double v = 10.0 + 460.0 * uniform(rng);
    const double depth = 1.0 + 5.0 * uniform(rng);
    const Eigen::Vector3d point_cam((u - intrinsics.cx) / intrinsics.fx * depth,
                                    (v - intrinsics.cy) / intrinsics.fy * depth, depth);
    const int level = static_cast<int>(8.0 * uniform(rng)) % 8;
    const double scale = std::pow(1.2, level);
    PoseObservation observation;
    observation.point_world = world_from_cam * point_cam;
    observation.inv_sigma2 = 1.0 / (scale * scale);
    observation.pixel = Eigen::Vector2d(u + 0.5 * scale * normal(rng), v + 0.5 * scale * normal(rng));
    const bool stereo = uniform(rng) < stereo_fraction;
    if (stereo) {
      observation.u_right = u - intrinsics.bf / depth + 0.5 * scale * normal(rng);
    }
    const bool outlier = uniform(rng) < outlier_fraction;
    if (outlier) {
      const double angle = 2.0 * M_PI * uniform(rng);
      const double distance = 15.0 + 135.0 * uniform(rng);
      observation.pixel += distance * Eigen::Vector2d(std::cos(angle), std::sin(angle));
      if (stereo) {
        observation.u_right = observation.pixel.x() - intrinsics.bf / depth;
      }
    }
    matches.observations.push_back(observation);
    matches.is_outlier.push_back(outlier);
  }
  return matches;
}

double TranslationError(const Rigid3& a, const Rigid3& b) { return (a * b.Inverse()).TranslationNorm(); }
double RotationErrorDeg(const Rigid3& a, const Rigid3& b) {
  return (a * b.Inverse()).RotationAngle() * 180.0 / M_PI;
}

// ---------------------------------------------------------------------------------------------
// Jacobians

template <int kRows>
Eigen::Matrix<double, kRows, 1> EvaluatePoseOnly(const PoseOnlyReprojectionCost<kRows>& cost,
                                                 const Rigid3& cam_from_world) {
  double block[7];
  PoseToBlock(cam_from_world, block);
  const double* parameters[1] = {block};
  Eigen::Matrix<double, kRows, 1> residual;
  EXPECT_TRUE(cost.Evaluate(parameters, residual.data(), nullptr));
  return residual;
}

// Central differences of r(Exp(xi) * cam_from_world) in the six tangent directions.
template <int kRows>
Eigen::Matrix<double, kRows, 6> NumericPoseJacobian(const std::function<Eigen::Matrix<double, kRows, 1>(const Rigid3&)>& residual,
                                                    const Rigid3& cam_from_world) {
  const double step = 1e-6;
  Eigen::Matrix<double, kRows, 6> jacobian;
  for (int k = 0; k < 6; ++k) {
    Vector6d xi = Vector6d::Zero();
    xi(k) = step;
    jacobian.col(k) =
        (residual(Rigid3::Exp(xi) * cam_from_world) - residual(Rigid3::Exp(-xi) * cam_from_world)) /
        (2.0 * step);
  }
  return jacobian;
}

double RelativeError(const Eigen::MatrixXd& analytic, const Eigen::MatrixXd& numeric) {
  return (analytic - numeric).norm() / std::max(1e-12, numeric.norm());
}

template <int kRows>
void CheckPoseOnlyJacobian(std::mt19937& rng, double disparity_weight = 1.0) {
  ProjectionIntrinsics intrinsics = TestIntrinsics();
  intrinsics.disparity_weight = disparity_weight;
  std::uniform_real_distribution<double> uniform(-1.0, 1.0);
  for (int trial = 0; trial < 20; ++trial) {
    const Rigid3 cam_from_world = Perturb(TestCamFromWorld(), 0.3, 0.5, rng);
    const Eigen::Vector3d point_cam(uniform(rng), uniform(rng), 2.5 + 1.5 * uniform(rng));
    const Eigen::Vector3d point_world = cam_from_world.Inverse() * point_cam;
    const PoseOnlyReprojectionCost<kRows> cost(intrinsics, point_world, Eigen::Vector2d(300.0, 200.0),
                                               280.0, 0.7);
    double block[7];
    PoseToBlock(cam_from_world, block);
    const double* parameters[1] = {block};
    Eigen::Matrix<double, kRows, 1> residual;
    Eigen::Matrix<double, kRows, 7, Eigen::RowMajor> lifted;
    double* jacobians[1] = {lifted.data()};
    ASSERT_TRUE(cost.Evaluate(parameters, residual.data(), jacobians));
    EXPECT_EQ(lifted.col(6).norm(), 0.0);
    const Eigen::Matrix<double, kRows, 6> analytic = lifted.template leftCols<6>();
    const auto numeric = NumericPoseJacobian<kRows>(
        [&](const Rigid3& pose) { return EvaluatePoseOnly<kRows>(cost, pose); }, cam_from_world);
    EXPECT_LT(RelativeError(analytic, numeric), 1e-6) << "trial " << trial << "\n" << analytic << "\n\n" << numeric;
    // Columns separately, so a wrong small column cannot hide behind a large one.
    for (int k = 0; k < 6; ++k) {
      EXPECT_LT((analytic.col(k) - numeric.col(k)).norm(), 1e-6 * std::max(1.0, numeric.col(k).norm()));
    }
  }
}

TEST(ReprojectionResiduals, MonoPoseJacobianMatchesCentralDifferences) {
  std::mt19937 rng(1);
  CheckPoseOnlyJacobian<2>(rng);
}

TEST(ReprojectionResiduals, StereoPoseJacobianMatchesCentralDifferences) {
  std::mt19937 rng(2);
  CheckPoseOnlyJacobian<3>(rng);
}

template <int kRows>
void CheckBundleJacobians(std::mt19937& rng, double disparity_weight = 1.0) {
  ProjectionIntrinsics intrinsics = TestIntrinsics();
  intrinsics.disparity_weight = disparity_weight;
  std::uniform_real_distribution<double> uniform(-1.0, 1.0);
  for (int trial = 0; trial < 20; ++trial) {
    const Rigid3 cam_from_world = Perturb(TestCamFromWorld(), 0.3, 0.5, rng);
    const Eigen::Vector3d point_cam(uniform(rng), uniform(rng), 2.5 + 1.5 * uniform(rng));
    const Eigen::Vector3d point_world = cam_from_world.Inverse() * point_cam;
    const ReprojectionCost<kRows> cost(intrinsics, Eigen::Vector2d(310.0, 250.0), 290.0, 0.45);
    auto residual_at = [&](const Rigid3& pose, const Eigen::Vector3d& point) {
      double block[7];
      PoseToBlock(pose, block);
      const double* parameters[2] = {block, point.data()};
      Eigen::Matrix<double, kRows, 1> residual;
      EXPECT_TRUE(cost.Evaluate(parameters, residual.data(), nullptr));
      return residual;
    };
    double block[7];
    PoseToBlock(cam_from_world, block);
    const double* parameters[2] = {block, point_world.data()};
    Eigen::Matrix<double, kRows, 1> residual;
    Eigen::Matrix<double, kRows, 7, Eigen::RowMajor> lifted;
    Eigen::Matrix<double, kRows, 3, Eigen::RowMajor> point_jacobian;
    double* jacobians[2] = {lifted.data(), point_jacobian.data()};
    ASSERT_TRUE(cost.Evaluate(parameters, residual.data(), jacobians));

    const auto numeric_pose = NumericPoseJacobian<kRows>(
        [&](const Rigid3& pose) { return residual_at(pose, point_world); }, cam_from_world);
    EXPECT_LT(RelativeError(lifted.template leftCols<6>(), numeric_pose), 1e-6);

    Eigen::Matrix<double, kRows, 3> numeric_point;
    const double step = 1e-6;
    for (int k = 0; k < 3; ++k) {
      const Eigen::Vector3d offset = step * Eigen::Vector3d::Unit(k);
      numeric_point.col(k) = (residual_at(cam_from_world, point_world + offset) -
                              residual_at(cam_from_world, point_world - offset)) /
                             (2.0 * step);
    }
    EXPECT_LT(RelativeError(point_jacobian, numeric_point), 1e-6);

    // Only the point Jacobian requested (pose held constant by Ceres).
    Eigen::Matrix<double, kRows, 3, Eigen::RowMajor> point_only;
    double* point_jacobians[2] = {nullptr, point_only.data()};
    ASSERT_TRUE(cost.Evaluate(parameters, residual.data(), point_jacobians));
    EXPECT_EQ((point_only - point_jacobian).norm(), 0.0);
  }
}

TEST(ReprojectionResiduals, WeightedDisparityJacobiansMatchCentralDifferences) {
  std::mt19937 rng(14);
  CheckPoseOnlyJacobian<3>(rng, 4.0);
  CheckBundleJacobians<3>(rng, 4.0);
}

TEST(ReprojectionResiduals, DisparityWeightScalesOnlyTheRightRow) {
  ProjectionIntrinsics plain = TestIntrinsics(), weighted = TestIntrinsics();
  weighted.disparity_weight = 3.0;
  const Eigen::Vector3d point_world(0.2, -0.1, 2.0);
  const Eigen::Vector2d pixel(300.0, 200.0);
  const double u_right = 280.0, inv_sigma2 = 0.7;
  auto residual_of = [&](const ProjectionIntrinsics& intrinsics) {
    const PoseOnlyReprojectionCost<3> cost(intrinsics, point_world, pixel, u_right, inv_sigma2);
    double block[7];
    PoseToBlock(Rigid3::Identity(), block);
    const double* parameters[1] = {block};
    Eigen::Vector3d residual;
    EXPECT_TRUE(cost.Evaluate(parameters, residual.data(), nullptr));
    return residual;
  };
  const Eigen::Vector3d a = residual_of(plain), b = residual_of(weighted);
  EXPECT_DOUBLE_EQ(b.x(), a.x());
  EXPECT_DOUBLE_EQ(b.y(), a.y());
  EXPECT_NEAR(b.z(), 3.0 * a.z(), 1e-12);
  EXPECT_NE(a.z(), 0.0);
  // The chi2 of the outlier test is the squared norm of the same weighted residual.
  EXPECT_NEAR(ObservationChi2(weighted, point_world, pixel, u_right, inv_sigma2), b.squaredNorm(), 1e-9);
}

TEST(ReprojectionResiduals, MonoBundleJacobiansMatchCentralDifferences) {
  std::mt19937 rng(3);
  CheckBundleJacobians<2>(rng);
}

TEST(ReprojectionResiduals, StereoBundleJacobiansMatchCentralDifferences) {
  std::mt19937 rng(4);
  CheckBundleJacobians<3>(rng);
}

// End to end through Ceres: Problem::Evaluate applies the manifold, so the Jacobian it reports
// must be the tangent Jacobian d r / d xi.
TEST(ReprojectionResiduals, CeresTangentJacobianThroughManifold) {
  const ProjectionIntrinsics intrinsics = TestIntrinsics();
  const Rigid3 cam_from_world = TestCamFromWorld();
  const Eigen::Vector3d point_world = cam_from_world.Inverse() * Eigen::Vector3d(0.3, -0.2, 2.0);
  const Eigen::Vector2d pixel(330.0, 190.0);
  double block[7];
  PoseToBlock(cam_from_world, block);
  Eigen::Vector3d point = point_world;
  ceres::Problem::Options problem_options;
  problem_options.manifold_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  LeftRigidManifold manifold;
  ceres::Problem problem(problem_options);
  problem.AddParameterBlock(block, 7, &manifold);
  problem.AddResidualBlock(new ReprojectionCost<3>(intrinsics, pixel, 300.0, 1.0), nullptr, block,
                           point.data());
  ceres::CRSMatrix crs;
  ASSERT_TRUE(problem.Evaluate(ceres::Problem::EvaluateOptions(), nullptr, nullptr, nullptr, &crs));
  ASSERT_EQ(crs.num_rows, 3);
  ASSERT_EQ(crs.num_cols, 9);
  Eigen::Matrix<double, 3, 9> dense = Eigen::Matrix<double, 3, 9>::Zero();
  for (int row = 0; row < crs.num_rows; ++row) {
    for (int idx = crs.rows[row]; idx < crs.rows[row + 1]; ++idx) {
      dense(row, crs.cols[idx]) = crs.values[idx];
    }
  }
  const ReprojectionCost<3> cost(intrinsics, pixel, 300.0, 1.0);
  const auto numeric = NumericPoseJacobian<3>(
      [&](const Rigid3& pose) {
        double b[7];
        PoseToBlock(pose, b);
        const double* parameters[2] = {b, point_world.data()};
        Eigen::Vector3d r;
        EXPECT_TRUE(cost.Evaluate(parameters, r.data(), nullptr));
        return r;
      },
      cam_from_world);
  EXPECT_LT(RelativeError(dense.leftCols<6>(), numeric), 1e-6);
}

TEST(ReprojectionResiduals, ManifoldPlusMinusRoundTrip) {
  std::mt19937 rng(5);
  std::normal_distribution<double> normal(0.0, 0.3);
  LeftRigidManifold manifold;
  for (int trial = 0; trial < 50; ++trial) {
    const Rigid3 x = Perturb(TestCamFromWorld(), 1.0, 1.0, rng);
    Vector6d delta;
    for (int k = 0; k < 6; ++k) delta(k) = normal(rng);
    double x_block[7], y_block[7];
    PoseToBlock(x, x_block);
    ASSERT_TRUE(manifold.Plus(x_block, delta.data(), y_block));
    // Plus is the left perturbation Exp(delta) * x.
    const Rigid3 expected = Rigid3::Exp(delta) * x;
    EXPECT_LT(TranslationError(PoseFromBlock(y_block), expected), 1e-12);
    EXPECT_LT((PoseFromBlock(y_block) * expected.Inverse()).RotationAngle(), 1e-12);
    Vector6d recovered;
    ASSERT_TRUE(manifold.Minus(y_block, x_block, recovered.data()));
    EXPECT_LT((recovered - delta).norm(), 1e-10);
  }
}

TEST(ReprojectionResiduals, PointBehindCameraFailsEvaluation) {
  const Rigid3 cam_from_world = Rigid3::Identity();
  const PoseOnlyReprojectionCost<2> cost(TestIntrinsics(), Eigen::Vector3d(0.1, 0.1, -1.0),
                                         Eigen::Vector2d(300.0, 200.0), -1.0, 1.0);
  double block[7];
  PoseToBlock(cam_from_world, block);
  const double* parameters[1] = {block};
  double residual[2];
  EXPECT_FALSE(cost.Evaluate(parameters, residual, nullptr));
  EXPECT_TRUE(std::isinf(ObservationChi2(TestIntrinsics(), Eigen::Vector3d(0.1, 0.1, -1.0),
                                         Eigen::Vector2d(300.0, 200.0), -1.0, 1.0)));
}

// Batch items of the observations with the Huber kernel, except every `plain_every`-th (the last
// of each group), which is plain least squares.
std::vector<PoseOnlyBatchCost::Item> BatchItems(const std::vector<PoseObservation>& observations, size_t plain_every) {
  std::vector<PoseOnlyBatchCost::Item> items;
  for (size_t i = 0; i < observations.size(); ++i) {
    const PoseObservation& observation = observations[i];
    PoseOnlyBatchCost::Item item;
    item.point_world = observation.point_world;
    item.observed = Eigen::Vector3d(observation.pixel.x(), observation.pixel.y(), observation.u_right);
    item.sqrt_info = std::sqrt(observation.inv_sigma2);
    item.stereo = observation.u_right >= 0.0;
    item.huber_delta = (i % plain_every == plain_every - 1) ? 0.0 : std::sqrt(item.stereo ? 7.815 : 5.991);
    items.push_back(item);
  }
  return items;
}

// The batched cost: per item the squared norm is the Huber cost rho(chi2), the model gradient
// J^T r is the exact gradient of 0.5 sum rho (central differences of the cost), and where no
// kernel is active the Jacobian is the exact one.
TEST(ReprojectionResiduals, BatchCostRobustResidualAndGradient) {
  for (const double disparity_weight : {1.0, 2.5}) {
    SCOPED_TRACE(disparity_weight);
    std::mt19937 rng(6);
    ProjectionIntrinsics intrinsics = TestIntrinsics();
    intrinsics.disparity_weight = disparity_weight;
    const Rigid3 cam_from_world = TestCamFromWorld();
    SyntheticMatches matches = MakeMatches(cam_from_world, 40, 0.5, 0.5, rng);
    const std::vector<PoseOnlyBatchCost::Item> items = BatchItems(matches.observations, 4);  // some plain
    const PoseOnlyBatchCost cost(intrinsics, items);
    const int rows = cost.num_residuals();
    const Rigid3 at = Perturb(cam_from_world, 0.01, 0.01, rng);
    auto residual_at = [&](const Rigid3& pose) {
      double block[7];
      PoseToBlock(pose, block);
      const double* parameters[1] = {block};
      Eigen::VectorXd residual(rows);
      EXPECT_TRUE(cost.Evaluate(parameters, residual.data(), nullptr));
      return residual;
    };
    // 0.5 sum rho(chi2) evaluated independently of the cost function.
    auto robust_cost_at = [&](const Rigid3& pose) {
      double total = 0.0;
      for (size_t i = 0; i < items.size(); ++i) {
        const PoseObservation& observation = matches.observations[i];
        const double chi2 = ObservationChi2(intrinsics, pose * observation.point_world, observation.pixel,
                                            observation.u_right, observation.inv_sigma2);
        const double delta = items[i].huber_delta;
        total += 0.5 * ((delta > 0 && chi2 > delta * delta) ? 2.0 * delta * std::sqrt(chi2) - delta * delta : chi2);
      }
      return total;
    };
    const Eigen::VectorXd residual = residual_at(at);
    int row = 0, clipped = 0;
    for (size_t i = 0; i < items.size(); ++i) {
      const PoseObservation& observation = matches.observations[i];
      const int k = PoseOnlyBatchCost::RowsOf(items[i]);
      const double chi2 = ObservationChi2(intrinsics, at * observation.point_world, observation.pixel,
                                          observation.u_right, observation.inv_sigma2);
      const double delta = items[i].huber_delta;
      const bool is_clipped = delta > 0 && chi2 > delta * delta;
      const double expected = is_clipped ? 2.0 * delta * std::sqrt(chi2) - delta * delta : chi2;
      clipped += is_clipped;
      EXPECT_NEAR(residual.segment(row, k).squaredNorm(), expected, 1e-9 * std::max(1.0, expected));
      row += k;
    }
    EXPECT_EQ(row, rows);
    EXPECT_GT(clipped, 5);  // the robust branch is exercised
    EXPECT_NEAR(0.5 * residual.squaredNorm(), robust_cost_at(at), 1e-9 * robust_cost_at(at));

    double block[7];
    PoseToBlock(at, block);
    const double* parameters[1] = {block};
    Eigen::VectorXd dummy(rows);
    Eigen::Matrix<double, Eigen::Dynamic, 7, Eigen::RowMajor> lifted(rows, 7);
    double* jacobians[1] = {lifted.data()};
    ASSERT_TRUE(cost.Evaluate(parameters, dummy.data(), jacobians));
    EXPECT_EQ(lifted.col(6).norm(), 0.0);
    const Eigen::MatrixXd analytic = lifted.leftCols<6>();

    // Gradient of the robust cost in the tangent directions.
    const double step = 1e-6;
    Vector6d numeric_gradient;
    Eigen::MatrixXd numeric_jacobian(rows, 6);
    for (int k = 0; k < 6; ++k) {
      Vector6d xi = Vector6d::Zero();
      xi(k) = step;
      numeric_gradient(k) = (robust_cost_at(Rigid3::Exp(xi) * at) - robust_cost_at(Rigid3::Exp(-xi) * at)) / (2.0 * step);
      numeric_jacobian.col(k) = (residual_at(Rigid3::Exp(xi) * at) - residual_at(Rigid3::Exp(-xi) * at)) / (2.0 * step);
    }
    const Vector6d model_gradient = analytic.transpose() * residual;
    EXPECT_LT((model_gradient - numeric_gradient).norm(), 1e-6 * numeric_gradient.norm())
        << model_gradient.transpose() << "\n" << numeric_gradient.transpose();

    // Rows of items whose kernel is inactive carry the exact Jacobian.
    row = 0;
    int exact_rows = 0;
    for (size_t i = 0; i < items.size(); ++i) {
      const int k = PoseOnlyBatchCost::RowsOf(items[i]);
      const double n = residual.segment(row, items[i].stereo ? 3 : 2).norm();
      if (items[i].huber_delta <= 0.0 || n < items[i].huber_delta - 1e-3) {
        for (int r = row; r < row + (items[i].stereo ? 3 : 2); ++r) {
          EXPECT_LT((analytic.row(r) - numeric_jacobian.row(r)).norm(), 1e-6 * std::max(1.0, numeric_jacobian.row(r).norm()));
          ++exact_rows;
        }
      }
      row += k;
    }
    EXPECT_GT(exact_rows, 20);
  }
}

// The 7-row form: at a perturbed pose, the same cost, model gradient J^T r and Gauss-Newton
// matrix J^T J as the batch it folds (robust and plain, mono and stereo items), both through the
// Cholesky factor and, for a rank-deficient set, the eigen decomposition.
TEST(ReprojectionResiduals, NormalCostKeepsTheBatchCostGradientAndGaussNewtonMatrix) {
  std::mt19937 rng(61);
  const ProjectionIntrinsics intrinsics = TestIntrinsics();
  const Rigid3 cam_from_world = TestCamFromWorld();
  for (const int count : {60, 2, 3}) {  // 2 matches made mono below: 4 rows, H of rank 4
    SCOPED_TRACE(count);
    SyntheticMatches matches = MakeMatches(cam_from_world, count, 0.5, 0.3, rng);
    std::vector<PoseOnlyBatchCost::Item> items = BatchItems(matches.observations, 3);
    if (count == 2) {
      for (PoseOnlyBatchCost::Item& item : items) item.stereo = false;  // 4 rows: H of rank 4
    }
    const PoseOnlyBatchCost batch(intrinsics, items);
    const PoseOnlyNormalCost normal(intrinsics, items);
    ASSERT_EQ(normal.num_residuals(), 7);
    const Rigid3 at = Perturb(cam_from_world, 0.02, 0.02, rng);
    double block[7];
    PoseToBlock(at, block);
    const double* parameters[1] = {block};

    const int rows = batch.num_residuals();
    Eigen::VectorXd r(rows);
    Eigen::Matrix<double, Eigen::Dynamic, 7, Eigen::RowMajor> j(rows, 7);
    double* batch_jacobians[1] = {j.data()};
    ASSERT_TRUE(batch.Evaluate(parameters, r.data(), batch_jacobians));
    const Eigen::MatrixXd jt = j.leftCols<6>();
    const double cost = r.squaredNorm();
    const Vector6d gradient = jt.transpose() * r;
    const Eigen::Matrix<double, 6, 6> gauss_newton = jt.transpose() * jt;

    Eigen::Matrix<double, 7, 1> r7;
    Eigen::Matrix<double, 7, 7, Eigen::RowMajor> j7;
    double* normal_jacobians[1] = {j7.data()};
    ASSERT_TRUE(normal.Evaluate(parameters, r7.data(), normal_jacobians));
    EXPECT_EQ(j7.col(6).norm(), 0.0);
    EXPECT_EQ(j7.row(6).norm(), 0.0);
    const Eigen::Matrix<double, 7, 6> j76 = j7.leftCols<6>();
    EXPECT_NEAR(r7.squaredNorm(), cost, 1e-10 * cost);
    EXPECT_LT((j76.transpose() * r7 - gradient).norm(), 1e-9 * gradient.norm());
    EXPECT_LT((j76.transpose() * j76 - gauss_newton).norm(), 1e-10 * gauss_newton.norm());

    Eigen::Matrix<double, 7, 1> cost_only;
    ASSERT_TRUE(normal.Evaluate(parameters, cost_only.data(), nullptr));
    EXPECT_NEAR(cost_only.squaredNorm(), cost, 1e-12 * cost);
    // A point behind the camera fails the evaluation, as the batch's does.
    std::vector<PoseOnlyBatchCost::Item> behind = items;
    behind[0].point_world = at.Inverse() * Eigen::Vector3d(0.0, 0.0, -1.0);
    EXPECT_FALSE(PoseOnlyNormalCost(intrinsics, behind).Evaluate(parameters, cost_only.data(), nullptr));
  }
}

// ---------------------------------------------------------------------------------------------
// Pose optimisation

TEST(PoseOptimizer, RecoversPerturbedPoseAndFlagsGrossOutliers) {
  std::mt19937 rng(42);
  const Rigid3 true_cam_from_world = TestCamFromWorld();
  for (int trial = 0; trial < 5; ++trial) {
    SyntheticMatches matches = MakeMatches(true_cam_from_world, 500, 0.6, 0.2, rng);
    const Rigid3 initial = Perturb(true_cam_from_world, 0.05, 3.0 * M_PI / 180.0, rng);
    ASSERT_GT(TranslationError(initial, true_cam_from_world), 0.049);
    const PoseOptimizationResult result =
        OptimizePose(initial, TestIntrinsics(), matches.observations, PoseOptimizerOptions());
    ASSERT_TRUE(result.optimized);
    EXPECT_EQ(result.num_rounds, 4);
    const double t_error = TranslationError(result.cam_from_world, true_cam_from_world);
    const double r_error = RotationErrorDeg(result.cam_from_world, true_cam_from_world);
    EXPECT_LT(t_error, 0.01) << "trial " << trial;
    EXPECT_LT(r_error, 0.2) << "trial " << trial;

    int true_positive = 0, false_positive = 0, false_negative = 0, flagged = 0;
    for (size_t i = 0; i < matches.observations.size(); ++i) {
      const bool flag = matches.observations[i].outlier;
      flagged += flag;
      if (flag && matches.is_outlier[i]) ++true_positive;
      if (flag && !matches.is_outlier[i]) ++false_positive;
      if (!flag && matches.is_outlier[i]) ++false_negative;
    }
    const double recall = true_positive / double(true_positive + false_negative);
    const double precision = true_positive / double(std::max(1, true_positive + false_positive));
    EXPECT_GT(recall, 0.95) << "trial " << trial;
    EXPECT_GT(precision, 0.95) << "trial " << trial;
    EXPECT_EQ(result.num_outliers, flagged);
    EXPECT_EQ(result.num_inliers + result.num_outliers, 500);
    std::printf("[pose] trial %d: t_err %.2f mm, r_err %.4f deg, recall %.3f, precision %.3f, "
                "inliers %d, iterations %d, %.3f ms (cpu %.3f ms)\n",
                trial, 1000.0 * t_error, r_error, recall, precision, result.num_inliers,
                result.num_iterations, result.time_ms, result.cpu_ms);
  }
}

TEST(PoseOptimizer, MonoOnlyRecoversPose) {
  std::mt19937 rng(7);
  const Rigid3 true_cam_from_world = TestCamFromWorld();
  SyntheticMatches matches = MakeMatches(true_cam_from_world, 300, 0.0, 0.2, rng);
  const Rigid3 initial = Perturb(true_cam_from_world, 0.05, 3.0 * M_PI / 180.0, rng);
  const PoseOptimizationResult result = OptimizePose(initial, TestIntrinsics(), matches.observations);
  EXPECT_LT(TranslationError(result.cam_from_world, true_cam_from_world), 0.01);
  EXPECT_LT(RotationErrorDeg(result.cam_from_world, true_cam_from_world), 0.2);
  int wrong = 0;
  for (size_t i = 0; i < matches.observations.size(); ++i) {
    wrong += matches.observations[i].outlier != matches.is_outlier[i];
  }
  EXPECT_LE(wrong, 6);
}

// Without the robust kernel and outlier rejection (one plain round), the same data pulls the pose
// far off: the rounds and the kernel are what make the test above pass.
TEST(PoseOptimizer, PlainLeastSquaresIsBiasedByOutliers) {
  std::mt19937 rng(42);
  const Rigid3 true_cam_from_world = TestCamFromWorld();
  SyntheticMatches matches = MakeMatches(true_cam_from_world, 500, 0.6, 0.2, rng);
  const Rigid3 initial = Perturb(true_cam_from_world, 0.05, 3.0 * M_PI / 180.0, rng);
  PoseOptimizerOptions plain;
  plain.num_rounds = 1;
  plain.robust_rounds = 0;
  const PoseOptimizationResult result = OptimizePose(initial, TestIntrinsics(), matches.observations, plain);
  EXPECT_GT(TranslationError(result.cam_from_world, true_cam_from_world), 0.01);
}

TEST(PoseOptimizer, OutliersAreReEvaluatedAndCanComeBack) {
  std::mt19937 rng(9);
  const Rigid3 true_cam_from_world = TestCamFromWorld();
  SyntheticMatches matches = MakeMatches(true_cam_from_world, 200, 0.5, 0.0, rng);
  // Flag a third of the (all good) matches as outliers on input.
  for (size_t i = 0; i < matches.observations.size(); i += 3) {
    matches.observations[i].outlier = true;
  }
  PoseOptimizerOptions options;
  options.use_input_outliers = true;
  const PoseOptimizationResult result =
      OptimizePose(Perturb(true_cam_from_world, 0.02, 0.02, rng), TestIntrinsics(), matches.observations, options);
  EXPECT_EQ(result.num_outliers, 0);
  EXPECT_EQ(result.num_inliers, 200);
  for (const PoseObservation& observation : matches.observations) {
    EXPECT_FALSE(observation.outlier);
  }
}

TEST(PoseOptimizer, TooFewObservationsLeavesPoseUntouched) {
  std::mt19937 rng(10);
  const Rigid3 true_cam_from_world = TestCamFromWorld();
  SyntheticMatches matches = MakeMatches(true_cam_from_world, 2, 1.0, 0.0, rng);
  const Rigid3 initial = Perturb(true_cam_from_world, 0.05, 0.05, rng);
  const PoseOptimizationResult result = OptimizePose(initial, TestIntrinsics(), matches.observations);
  EXPECT_FALSE(result.optimized);
  EXPECT_EQ(result.cam_from_world.translation(), initial.translation());
  EXPECT_EQ(result.cam_from_world.rotation().coeffs(), initial.rotation().coeffs());
  std::vector<PoseObservation> none;
  EXPECT_FALSE(OptimizePose(initial, TestIntrinsics(), none).optimized);
}

TEST(PoseOptimizer, FewObservationsRunOneRound) {
  std::mt19937 rng(11);
  const Rigid3 true_cam_from_world = TestCamFromWorld();
  SyntheticMatches matches = MakeMatches(true_cam_from_world, 8, 1.0, 0.0, rng);
  const Rigid3 initial = Perturb(true_cam_from_world, 0.02, 0.02, rng);
  const PoseOptimizationResult result = OptimizePose(initial, TestIntrinsics(), matches.observations);
  EXPECT_TRUE(result.optimized);
  EXPECT_EQ(result.num_rounds, 1);
  EXPECT_LT(TranslationError(result.cam_from_world, true_cam_from_world), 0.01);
}

TEST(PoseOptimizer, PointsBehindTheCameraAreOutliersNotCrashes) {
  std::mt19937 rng(12);
  const Rigid3 true_cam_from_world = TestCamFromWorld();
  SyntheticMatches matches = MakeMatches(true_cam_from_world, 100, 0.5, 0.0, rng);
  const Rigid3 world_from_cam = true_cam_from_world.Inverse();
  for (int i = 0; i < 5; ++i) {
    matches.observations[i].point_world = world_from_cam * Eigen::Vector3d(0.1 * i, 0.2, -2.0);
  }
  const PoseOptimizationResult result =
      OptimizePose(Perturb(true_cam_from_world, 0.02, 0.02, rng), TestIntrinsics(), matches.observations);
  for (int i = 0; i < 5; ++i) {
    EXPECT_TRUE(matches.observations[i].outlier);
  }
  EXPECT_EQ(result.num_inliers, 95);
  EXPECT_LT(TranslationError(result.cam_from_world, true_cam_from_world), 0.01);
}

// The batched formulation and one Ceres block per observation with ceres::HuberLoss minimise the
// same cost: same pose, same classification.
TEST(PoseOptimizer, SingleBlockMatchesPerObservationBlocks) {
  std::mt19937 rng(14);
  const Rigid3 true_cam_from_world = TestCamFromWorld();
  for (int trial = 0; trial < 3; ++trial) {
    SyntheticMatches matches = MakeMatches(true_cam_from_world, 400, 0.6, 0.2, rng);
    std::vector<PoseObservation> reference_observations = matches.observations;
    const Rigid3 initial = Perturb(true_cam_from_world, 0.05, 3.0 * M_PI / 180.0, rng);
    PoseOptimizerOptions reference_options;
    reference_options.single_residual_block = false;
    // Tight tolerances so both runs converge fully and their optima can be compared.
    const PoseOptimizationResult fast = OptimizePose(initial, TestIntrinsics(), matches.observations);
    const PoseOptimizationResult reference =
        OptimizePose(initial, TestIntrinsics(), reference_observations, reference_options);
    EXPECT_LT(TranslationError(fast.cam_from_world, reference.cam_from_world), 1e-5);
    EXPECT_LT(RotationErrorDeg(fast.cam_from_world, reference.cam_from_world), 1e-4);
    EXPECT_EQ(fast.num_inliers, reference.num_inliers);
    for (size_t i = 0; i < matches.observations.size(); ++i) {
      EXPECT_EQ(matches.observations[i].outlier, reference_observations[i].outlier);
    }
    EXPECT_NEAR(fast.final_cost, reference.final_cost, 1e-4 * reference.final_cost);
    std::printf("[pose] single block %.3f ms cpu (%d iterations) vs per-observation blocks %.3f ms cpu (%d)\n",
                fast.cpu_ms, fast.num_iterations, reference.cpu_ms, reference.num_iterations);
  }
}

// The 7 folded rows and the full rows: the same Levenberg-Marquardt iterates up to round-off, so
// the same pose to 1e-9, the same classification and iteration count.
TEST(PoseOptimizer, NormalEquationRowsMatchTheFullRows) {
  std::mt19937 rng(62);
  const Rigid3 true_cam_from_world = TestCamFromWorld();
  for (int trial = 0; trial < 8; ++trial) {
    SyntheticMatches matches = MakeMatches(true_cam_from_world, trial < 2 ? 12 : 400, 0.6, 0.2, rng);
    std::vector<PoseObservation> full_observations = matches.observations;
    const Rigid3 initial = Perturb(true_cam_from_world, 0.05, 3.0 * M_PI / 180.0, rng);
    PoseOptimizerOptions full_options;
    full_options.normal_equation_rows = false;
    const PoseOptimizationResult folded = OptimizePose(initial, TestIntrinsics(), matches.observations);
    const PoseOptimizationResult full = OptimizePose(initial, TestIntrinsics(), full_observations, full_options);
    EXPECT_LT(TranslationError(folded.cam_from_world, full.cam_from_world), 1e-9);
    EXPECT_LT(RotationErrorDeg(folded.cam_from_world, full.cam_from_world) * M_PI / 180.0, 1e-9);
    EXPECT_EQ(folded.num_iterations, full.num_iterations);
    EXPECT_EQ(folded.num_inliers, full.num_inliers);
    for (size_t i = 0; i < matches.observations.size(); ++i) {
      EXPECT_EQ(matches.observations[i].outlier, full_observations[i].outlier) << i;
    }
    EXPECT_NEAR(folded.final_cost, full.final_cost, 1e-9 * std::max(1.0, full.final_cost));
    std::printf("[pose] folded rows %.3f ms cpu vs full rows %.3f ms cpu (%d iterations)\n", folded.cpu_ms,
                full.cpu_ms, full.num_iterations);
  }
}

TEST(PoseOptimizer, NonFiniteOrUnweightedMatchesAreOutliers) {
  std::mt19937 rng(15);
  const Rigid3 true_cam_from_world = TestCamFromWorld();
  SyntheticMatches matches = MakeMatches(true_cam_from_world, 100, 0.5, 0.0, rng);
  matches.observations[0].pixel.x() = std::numeric_limits<double>::quiet_NaN();
  matches.observations[1].point_world.z() = std::numeric_limits<double>::infinity();
  matches.observations[2].inv_sigma2 = 0.0;  // would otherwise have chi2 = 0 and look perfect
  matches.observations[3].u_right = std::numeric_limits<double>::quiet_NaN();
  const PoseOptimizationResult result =
      OptimizePose(Perturb(true_cam_from_world, 0.05, 0.05, rng), TestIntrinsics(), matches.observations);
  for (int i = 0; i < 4; ++i) {
    EXPECT_TRUE(matches.observations[i].outlier) << i;
  }
  EXPECT_EQ(result.num_inliers, 96);
  EXPECT_TRUE(result.cam_from_world.IsFinite());
  EXPECT_LT(TranslationError(result.cam_from_world, true_cam_from_world), 0.01);
}

TEST(PoseOptimizer, Timing) {
  std::mt19937 rng(13);
  const Rigid3 true_cam_from_world = TestCamFromWorld();
  for (int count : {300, 600}) {
    std::vector<double> times, cpu_times;
    for (int trial = 0; trial < 30; ++trial) {
      SyntheticMatches matches = MakeMatches(true_cam_from_world, count, 0.6, 0.2, rng);
      const Rigid3 initial = Perturb(true_cam_from_world, 0.05, 3.0 * M_PI / 180.0, rng);
      const PoseOptimizationResult result = OptimizePose(initial, TestIntrinsics(), matches.observations);
      times.push_back(result.time_ms);
      cpu_times.push_back(result.cpu_ms);
    }
    const double cpu_median = Percentile(cpu_times, 0.5);
    std::printf("[pose] %d observations: cpu median %.3f ms, p90 %.3f ms; wall median %.3f ms\n", count,
                cpu_median, Percentile(cpu_times, 0.9), Percentile(times, 0.5));
    // Generous bound: the machine is shared; the figure above is what to read.
    if (test::TimingAssertsEnabled()) { EXPECT_LT(cpu_median, 10.0); }
  }
}

}  // namespace
}  // namespace voom
