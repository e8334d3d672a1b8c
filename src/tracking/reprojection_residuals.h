#pragma once
// Ceres pieces shared by the pose-only optimiser and local bundle adjustment:
// the pose manifold and the mono / stereo reprojection residuals with analytic Jacobians.
// A private header of the optimisation files (it pulls in Ceres): src/tracking/pose_optimizer.cpp,
// src/mapping/local_ba.cpp and their tests include it as "tracking/reprojection_residuals.h";
// callers use pose_optimizer.h / local_ba.h.
//
// Pose block: 7 doubles [qx, qy, qz, qw, tx, ty, tz] holding cam_from_world (Eigen quaternion order).
// Tangent: xi = [omega; rho] in R^6, applied on the left exactly as Rigid3::Exp(xi) * cam_from_world:
//   R' = Exp(omega) R,   t' = Exp(omega) t + rho.
// A camera point x_c = R x_w + t then moves as x_c' = Exp(omega) x_c + rho, so at xi = 0
//   d x_c / d xi = [ -[x_c]_x | I_3 ].
//
// Jacobian convention ("lifted" tangent Jacobians): Ceres multiplies the cost function's
// Jacobian w.r.t. the 7 ambient coordinates by the manifold's PlusJacobian (7x6). Here
// PlusJacobian = [I_6; 0], and the cost functions write the *tangent* Jacobian into the first six
// columns and zero into the seventh, so the product Ceres forms is exactly d r / d xi. The
// 7-column matrix is therefore not the derivative w.r.t. the raw quaternion coordinates; only its
// product with PlusJacobian is meaningful (tests check that product against central differences
// of r(Exp(xi) * cam_from_world)).
//
// Residual (ORB-SLAM2 / g2o sign and weighting): r = sqrt(w) * (observed - predicted) with
//   predicted = [u, v]            u = fx X/Z + cx, v = fy Y/Z + cy             (mono, 2 rows)
//   predicted = [u, v, u_right]   u_right = u - bf / Z                         (stereo, 3 rows)
// and w = 1 / sigma^2 of the keypoint's pyramid level, so |r|^2 is the chi2 that the outlier test
// compares against 5.991 (2 DoF) or 7.815 (3 DoF). The u_right row is further multiplied by
// ProjectionIntrinsics::disparity_weight (1 / its own sigma; 1 in ORB-SLAM2).
#include <algorithm>
#include <cmath>
#include <limits>
#include <utility>
#include <vector>

#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>
#include <ceres/ceres.h>

#include "voom/core/rigid3.h"
#include "voom/tracking/pose_optimizer.h"

namespace voom {

// Points closer than this (metres, camera z) make a residual evaluation fail, so Ceres rejects
// the step that put them there; the optimisers treat them as outliers.
constexpr double kMinResidualDepth = 1e-6;

inline Rigid3 PoseFromBlock(const double* block) {
  return Rigid3(Eigen::Quaterniond(block[3], block[0], block[1], block[2]),
                Eigen::Vector3d(block[4], block[5], block[6]));
}

inline void PoseToBlock(const Rigid3& cam_from_world, double* block) {
  const Eigen::Quaterniond& q = cam_from_world.rotation();
  block[0] = q.x();
  block[1] = q.y();
  block[2] = q.z();
  block[3] = q.w();
  block[4] = cam_from_world.translation().x();
  block[5] = cam_from_world.translation().y();
  block[6] = cam_from_world.translation().z();
}

// SO(3) x R^3 with the left increment above: Plus(x, xi) = Exp(xi) * x.
class LeftRigidManifold final : public ceres::Manifold {
 public:
  int AmbientSize() const override { return 7; }
  int TangentSize() const override { return 6; }

  bool Plus(const double* x, const double* delta, double* x_plus_delta) const override {
    const Vector6d xi = Eigen::Map<const Vector6d>(delta);
    PoseToBlock(Rigid3::Exp(xi) * PoseFromBlock(x), x_plus_delta);
    return true;
  }
  // [I_6; 0], row-major 7x6 (see the lifted-Jacobian convention above).
  bool PlusJacobian(const double* x, double* jacobian) const override {
    Eigen::Map<Eigen::Matrix<double, 7, 6, Eigen::RowMajor>> j(jacobian);
    j.setZero();
    j.topRows<6>().setIdentity();
    return true;
  }
  bool RightMultiplyByPlusJacobian(const double* x, const int num_rows, const double* ambient_matrix,
                                   double* tangent_matrix) const override {
    for (int row = 0; row < num_rows; ++row) {
      for (int col = 0; col < 6; ++col) {
        tangent_matrix[row * 6 + col] = ambient_matrix[row * 7 + col];
      }
    }
    return true;
  }
  // Log(y * x^-1): the left increment that takes x to y.
  bool Minus(const double* y, const double* x, double* y_minus_x) const override {
    Eigen::Map<Vector6d> tangent(y_minus_x);
    tangent = (PoseFromBlock(y) * PoseFromBlock(x).Inverse()).Log();
    return true;
  }
  // [I_6 | 0], row-major 6x7.
  bool MinusJacobian(const double* x, double* jacobian) const override {
    Eigen::Map<Eigen::Matrix<double, 6, 7, Eigen::RowMajor>> j(jacobian);
    j.setZero();
    j.leftCols<6>().setIdentity();
    return true;
  }
};

// Stereo-style pinhole projection of a camera-frame point and its derivative:
//   d[u, v]/d x_c   = [[fx/Z, 0, -fx X/Z^2], [0, fy/Z, -fy Y/Z^2]]
//   d u_right/d x_c = d u/d x_c + [0, 0, bf/Z^2].
// kRows = 2 (mono) or 3 (stereo). Returns false when Z < kMinResidualDepth.
template <int kRows>
inline bool ProjectStereo(const ProjectionIntrinsics& intrinsics, const Eigen::Vector3d& point_cam,
                          Eigen::Matrix<double, kRows, 1>* predicted,
                          Eigen::Matrix<double, kRows, 3>* d_predicted_d_point_cam) {
  static_assert(kRows == 2 || kRows == 3, "mono (2) or stereo (3) rows");
  const double z = point_cam.z();
  if (!(z >= kMinResidualDepth)) {
    return false;
  }
  const double inv_z = 1.0 / z;
  const double x_n = point_cam.x() * inv_z;
  const double y_n = point_cam.y() * inv_z;
  (*predicted)(0) = intrinsics.fx * x_n + intrinsics.cx;
  (*predicted)(1) = intrinsics.fy * y_n + intrinsics.cy;
  if constexpr (kRows == 3) {
    (*predicted)(2) = (*predicted)(0) - intrinsics.bf * inv_z;
  }
  if (d_predicted_d_point_cam != nullptr) {
    auto& j = *d_predicted_d_point_cam;
    j(0, 0) = intrinsics.fx * inv_z;
    j(0, 1) = 0.0;
    j(0, 2) = -intrinsics.fx * x_n * inv_z;
    j(1, 0) = 0.0;
    j(1, 1) = intrinsics.fy * inv_z;
    j(1, 2) = -intrinsics.fy * y_n * inv_z;
    if constexpr (kRows == 3) {
      j(2, 0) = j(0, 0);
      j(2, 1) = 0.0;
      j(2, 2) = j(0, 2) + intrinsics.bf * inv_z * inv_z;
    }
  }
  return true;
}

// Weighted squared error (chi2) of one observation, +infinity when the point is not in front of
// the camera. `u_right` < 0 selects the mono model.
inline double ObservationChi2(const ProjectionIntrinsics& intrinsics, const Eigen::Vector3d& point_cam,
                              const Eigen::Vector2d& pixel, double u_right, double inv_sigma2) {
  if (u_right < 0.0) {
    Eigen::Vector2d predicted;
    if (!ProjectStereo<2>(intrinsics, point_cam, &predicted, nullptr)) {
      return std::numeric_limits<double>::infinity();
    }
    return inv_sigma2 * (pixel - predicted).squaredNorm();
  }
  Eigen::Vector3d predicted;
  if (!ProjectStereo<3>(intrinsics, point_cam, &predicted, nullptr)) {
    return std::numeric_limits<double>::infinity();
  }
  Eigen::Vector3d error = Eigen::Vector3d(pixel.x(), pixel.y(), u_right) - predicted;
  error.z() *= intrinsics.disparity_weight;
  return inv_sigma2 * error.squaredNorm();
}

namespace internal {

// Per-row sqrt information: sqrt(w) for u, v and sqrt(w) * disparity_weight for u_right.
template <int kRows>
inline Eigen::Matrix<double, kRows, 1> RowWeights(const ProjectionIntrinsics& intrinsics, double sqrt_info) {
  Eigen::Matrix<double, kRows, 1> weights = Eigen::Matrix<double, kRows, 1>::Constant(sqrt_info);
  if constexpr (kRows == 3) {
    weights(2) *= intrinsics.disparity_weight;
  }
  return weights;
}

template <int kRows>
inline Eigen::Matrix<double, kRows, 1> ObservedVector(const Eigen::Vector2d& pixel, double u_right) {
  Eigen::Matrix<double, kRows, 1> observed;
  observed(0) = pixel.x();
  observed(1) = pixel.y();
  if constexpr (kRows == 3) {
    observed(2) = u_right;
  }
  return observed;
}

}  // namespace internal

// Pose-only residual: the world point is a constant. Parameter block: the 7-double pose.
template <int kRows>
class PoseOnlyReprojectionCost final : public ceres::SizedCostFunction<kRows, 7> {
 public:
  PoseOnlyReprojectionCost(const ProjectionIntrinsics& intrinsics, const Eigen::Vector3d& point_world,
                           const Eigen::Vector2d& pixel, double u_right, double inv_sigma2)
      : intrinsics_(intrinsics),
        point_world_(point_world),
        observed_(internal::ObservedVector<kRows>(pixel, u_right)),
        sqrt_info_(internal::RowWeights<kRows>(intrinsics, std::sqrt(inv_sigma2))) {}

  bool Evaluate(double const* const* parameters, double* residuals, double** jacobians) const override {
    const double* pose = parameters[0];
    const Eigen::Map<const Eigen::Quaterniond> rotation(pose);
    const Eigen::Map<const Eigen::Vector3d> translation(pose + 4);
    const Eigen::Vector3d point_cam = rotation * point_world_ + translation;
    Eigen::Matrix<double, kRows, 1> predicted;
    Eigen::Matrix<double, kRows, 3> d_pred;
    const bool want_jacobian = jacobians != nullptr && jacobians[0] != nullptr;
    if (!ProjectStereo<kRows>(intrinsics_, point_cam, &predicted, want_jacobian ? &d_pred : nullptr)) {
      return false;
    }
    Eigen::Map<Eigen::Matrix<double, kRows, 1>> residual(residuals);
    residual = sqrt_info_.cwiseProduct(observed_ - predicted);
    if (want_jacobian) {
      // d r / d xi = -sqrt(w) d_pred [ -[x_c]_x | I ]
      Eigen::Map<Eigen::Matrix<double, kRows, 7, Eigen::RowMajor>> j(jacobians[0]);
      const Eigen::Matrix<double, kRows, 3> a = -(sqrt_info_.asDiagonal() * d_pred);
      j.template leftCols<3>().noalias() = -a * SkewMatrix(point_cam);
      j.template middleCols<3>(3) = a;
      j.col(6).setZero();
    }
    return true;
  }

  static Eigen::Matrix3d SkewMatrix(const Eigen::Vector3d& v) {
    Eigen::Matrix3d s;
    s << 0.0, -v.z(), v.y(), v.z(), 0.0, -v.x(), -v.y(), v.x(), 0.0;
    return s;
  }

 private:
  ProjectionIntrinsics intrinsics_;
  Eigen::Vector3d point_world_;
  Eigen::Matrix<double, kRows, 1> observed_;
  Eigen::Matrix<double, kRows, 1> sqrt_info_;
};

// Bundle-adjustment residual. Parameter blocks: the 7-double pose and the 3-double world point.
//   d r / d x_w = -sqrt(w) d_pred R.
template <int kRows>
class ReprojectionCost final : public ceres::SizedCostFunction<kRows, 7, 3> {
 public:
  ReprojectionCost(const ProjectionIntrinsics& intrinsics, const Eigen::Vector2d& pixel, double u_right,
                   double inv_sigma2)
      : intrinsics_(intrinsics),
        observed_(internal::ObservedVector<kRows>(pixel, u_right)),
        sqrt_info_(internal::RowWeights<kRows>(intrinsics, std::sqrt(inv_sigma2))) {}

  bool Evaluate(double const* const* parameters, double* residuals, double** jacobians) const override {
    const double* pose = parameters[0];
    const Eigen::Map<const Eigen::Quaterniond> rotation(pose);
    const Eigen::Map<const Eigen::Vector3d> translation(pose + 4);
    const Eigen::Map<const Eigen::Vector3d> point_world(parameters[1]);
    const Eigen::Vector3d point_cam = rotation * point_world + translation;
    const bool want_pose = jacobians != nullptr && jacobians[0] != nullptr;
    const bool want_point = jacobians != nullptr && jacobians[1] != nullptr;
    Eigen::Matrix<double, kRows, 1> predicted;
    Eigen::Matrix<double, kRows, 3> d_pred;
    if (!ProjectStereo<kRows>(intrinsics_, point_cam, &predicted,
                              (want_pose || want_point) ? &d_pred : nullptr)) {
      return false;
    }
    Eigen::Map<Eigen::Matrix<double, kRows, 1>> residual(residuals);
    residual = sqrt_info_.cwiseProduct(observed_ - predicted);
    if (want_pose || want_point) {
      const Eigen::Matrix<double, kRows, 3> a = -(sqrt_info_.asDiagonal() * d_pred);
      if (want_pose) {
        Eigen::Map<Eigen::Matrix<double, kRows, 7, Eigen::RowMajor>> j(jacobians[0]);
        j.template leftCols<3>().noalias() = -a * PoseOnlyReprojectionCost<kRows>::SkewMatrix(point_cam);
        j.template middleCols<3>(3) = a;
        j.col(6).setZero();
      }
      if (want_point) {
        Eigen::Map<Eigen::Matrix<double, kRows, 3, Eigen::RowMajor>> j(jacobians[1]);
        j.noalias() = a * rotation.toRotationMatrix();
      }
    }
    return true;
  }

 private:
  ProjectionIntrinsics intrinsics_;
  Eigen::Matrix<double, kRows, 1> observed_;
  Eigen::Matrix<double, kRows, 1> sqrt_info_;
};

// All observations of one pose-only round in a single residual block: per-observation residual
// blocks cost Ceres ~100 ns of bookkeeping each per evaluation, which dominated the pose
// optimiser.
//
// The Huber kernel is applied inside, the way ceres::Corrector treats a Huber-wrapped block (IRLS:
// Huber has rho'' <= 0, so Ceres scales residual and Jacobian by sqrt(rho') and drops the Triggs
// term), but with the cost still equal to 0.5 sum rho(chi2). For an observation with
// r = sqrt(w)(z - pi(x_c)), s = |r|^2, n = |r| > delta (rho(s) = 2 delta n - delta^2, rho' = delta / n):
//   rows      sqrt(rho') r                  model Jacobian  sqrt(rho') J
//   extra row sqrt(rho(s) - rho' s)         model Jacobian  0          (= sqrt(delta (n - delta)))
// so the block's squared norm is rho(s), the model gradient J~^T r~ = rho' J^T r is the exact
// gradient of rho(s) / 2, and the Gauss-Newton matrix is rho' J^T J, as with ceres::HuberLoss.
// The extra row is 0 for unclipped observations and for items without a kernel. The Jacobian is
// therefore a model Jacobian (exact only where the kernel is inactive); tests check the gradient.
class PoseOnlyBatchCost final : public ceres::CostFunction {
 public:
  struct Item {
    Eigen::Vector3d point_world = Eigen::Vector3d::Zero();
    Eigen::Vector3d observed = Eigen::Vector3d::Zero();  // [u, v, u_right]; u_right unused for mono
    double sqrt_info = 1.0;
    bool stereo = false;
    double huber_delta = 0.0;  // <= 0: plain least squares (no extra row)
  };

  PoseOnlyBatchCost(const ProjectionIntrinsics& intrinsics, std::vector<Item> items)
      : intrinsics_(intrinsics), items_(std::move(items)) {
    int rows = 0;
    for (const Item& item : items_) {
      rows += RowsOf(item);
    }
    set_num_residuals(rows);
    mutable_parameter_block_sizes()->push_back(7);
  }

  static int RowsOf(const Item& item) { return (item.stereo ? 3 : 2) + (item.huber_delta > 0.0 ? 1 : 0); }

  bool Evaluate(double const* const* parameters, double* residuals, double** jacobians) const override {
    const double* pose = parameters[0];
    const Eigen::Matrix3d rotation = Eigen::Map<const Eigen::Quaterniond>(pose).toRotationMatrix();
    const Eigen::Map<const Eigen::Vector3d> translation(pose + 4);
    double* jacobian = (jacobians != nullptr) ? jacobians[0] : nullptr;
    int row = 0;
    for (const Item& item : items_) {
      const Eigen::Vector3d point_cam = rotation * item.point_world + translation;
      double* jacobian_rows = jacobian ? jacobian + 7 * row : nullptr;
      const bool ok = item.stereo ? EvaluateItem<3>(item, point_cam, residuals + row, jacobian_rows)
                                  : EvaluateItem<2>(item, point_cam, residuals + row, jacobian_rows);
      if (!ok) {
        return false;
      }
      row += RowsOf(item);
    }
    return true;
  }

  const std::vector<Item>& items() const { return items_; }

  // One item's rows (RowsOf(item) of them: the measurement rows and, with a kernel, the extra
  // row) and, when `jacobian_out` is given, their lifted Jacobian (row-major, 7 columns).
  bool EvaluateItemRows(const Item& item, const Eigen::Matrix3d& rotation, const Eigen::Vector3d& translation,
                        double* residual_out, double* jacobian_out) const {
    const Eigen::Vector3d point_cam = rotation * item.point_world + translation;
    return item.stereo ? EvaluateItem<3>(item, point_cam, residual_out, jacobian_out)
                       : EvaluateItem<2>(item, point_cam, residual_out, jacobian_out);
  }

 private:
  template <int kRows>
  bool EvaluateItem(const Item& item, const Eigen::Vector3d& point_cam, double* residual_out,
                    double* jacobian_out) const {
    Eigen::Matrix<double, kRows, 1> predicted;
    Eigen::Matrix<double, kRows, 3> d_pred;
    if (!ProjectStereo<kRows>(intrinsics_, point_cam, &predicted, jacobian_out ? &d_pred : nullptr)) {
      return false;
    }
    const Eigen::Matrix<double, kRows, 1> weights = internal::RowWeights<kRows>(intrinsics_, item.sqrt_info);
    const Eigen::Matrix<double, kRows, 1> r = weights.cwiseProduct(item.observed.template head<kRows>() - predicted);
    const double delta = item.huber_delta;
    const bool robust = delta > 0.0;
    double scale = 1.0;  // sqrt(rho')
    double extra = 0.0;  // sqrt(rho(s) - rho' s)
    if (robust) {
      const double n = r.norm();
      if (n > delta) {
        scale = std::sqrt(delta / n);
        extra = std::sqrt(delta * (n - delta));
      }
    }
    Eigen::Map<Eigen::Matrix<double, kRows, 1>> residual(residual_out);
    residual = scale * r;
    if (robust) {
      residual_out[kRows] = extra;
    }
    if (jacobian_out != nullptr) {
      Eigen::Map<Eigen::Matrix<double, kRows, 7, Eigen::RowMajor>> j(jacobian_out);
      // d r / d xi = -sqrt(w) d_pred [ -[x_c]_x | I ], scaled by sqrt(rho').
      const Eigen::Matrix<double, kRows, 3> a = -scale * (weights.asDiagonal() * d_pred);
      j.template leftCols<3>().noalias() = -a * PoseOnlyReprojectionCost<kRows>::SkewMatrix(point_cam);
      j.template middleCols<3>(3) = a;
      j.col(6).setZero();
      if (robust) {
        std::fill(jacobian_out + 7 * kRows, jacobian_out + 7 * (kRows + 1), 0.0);
      }
    }
    return true;
  }

  ProjectionIntrinsics intrinsics_;
  std::vector<Item> items_;
};

// PoseOnlyBatchCost folded into 7 rows that Levenberg-Marquardt cannot tell from the full ones.
// With the batch's rows r (n of them) and tangent Jacobian J at the current pose,
//   H = J^T J (6x6) = L L^T (Cholesky),   g = J^T r,   c = |r|^2,
// the rows are
//   r' = [L^-1 g ; sqrt(c - |L^-1 g|^2)],   J' = [L^T ; 0]   (7 x 6, lifted to 7 columns),
// so |r'|^2 = c (the same cost), J'^T r' = g (the same gradient) and J'^T J' = H (the same
// Gauss-Newton matrix, column norms and so Jacobi scaling and LM damping): LM's step, model
// decrease and acceptance are those of the full rows, up to round-off. Without a Jacobian only
// the cost is needed: r' = [sqrt(c), 0, ..., 0]. Why: Ceres spent about 3x the cost evaluation
// per row on bookkeeping (perf of the tracking thread on tum_fr1_rpy_0_150: validating residuals
// and Jacobians, the manifold's Jacobian product, the dense Jacobian's scaling and normal
// product); here it handles 7 rows instead of 2-4 per match. A singular H (too few independent
// rows) takes the eigen decomposition instead of L.
class PoseOnlyNormalCost final : public ceres::CostFunction {
 public:
  static constexpr int kRows = 7;

  PoseOnlyNormalCost(const ProjectionIntrinsics& intrinsics, std::vector<PoseOnlyBatchCost::Item> items)
      : batch_(intrinsics, std::move(items)) {
    set_num_residuals(kRows);
    mutable_parameter_block_sizes()->push_back(7);
  }

  bool Evaluate(double const* const* parameters, double* residuals, double** jacobians) const override {
    const double* pose = parameters[0];
    const Eigen::Matrix3d rotation = Eigen::Map<const Eigen::Quaterniond>(pose).toRotationMatrix();
    const Eigen::Map<const Eigen::Vector3d> translation(pose + 4);
    double* jacobian = (jacobians != nullptr) ? jacobians[0] : nullptr;
    Eigen::Matrix<double, 6, 6> h = Eigen::Matrix<double, 6, 6>::Zero();
    Vector6d g = Vector6d::Zero();
    double c = 0.0;
    double rows[4];
    Eigen::Matrix<double, 4, 7, Eigen::RowMajor> item_jacobian;
    for (const PoseOnlyBatchCost::Item& item : batch_.items()) {
      if (!batch_.EvaluateItemRows(item, rotation, translation, rows, jacobian ? item_jacobian.data() : nullptr)) {
        return false;
      }
      const int k = PoseOnlyBatchCost::RowsOf(item);
      for (int i = 0; i < k; ++i) c += rows[i] * rows[i];
      // The kernel's extra row has a zero Jacobian: only the measurement rows enter H and g.
      if (jacobian != nullptr) {
        if (item.stereo) {
          Accumulate<3>(rows, item_jacobian, &h, &g);
        } else {
          Accumulate<2>(rows, item_jacobian, &h, &g);
        }
      }
    }
    Eigen::Map<Eigen::Matrix<double, kRows, 1>> out(residuals);
    if (jacobian == nullptr) {
      out.setZero();
      out(0) = std::sqrt(c);
      return true;
    }
    Eigen::Map<Eigen::Matrix<double, kRows, 7, Eigen::RowMajor>> j_out(jacobian);
    j_out.setZero();
    Vector6d r_top;
    const Eigen::LLT<Eigen::Matrix<double, 6, 6>> llt(h);
    // A rank-deficient H can factor with tiny positive pivots (round-off); |L^-1 g| is then
    // meaningless, so such an H takes the eigen decomposition too.
    const Vector6d pivots = Eigen::Matrix<double, 6, 6>(llt.matrixL()).diagonal();
    if (llt.info() == Eigen::Success && pivots.minCoeff() > 1e-6 * pivots.maxCoeff()) {
      const Eigen::Matrix<double, 6, 6> l = llt.matrixL();
      r_top = llt.matrixL().solve(g);
      j_out.topLeftCorner<6, 6>() = l.transpose();
    } else {
      // H = V diag(lambda) V^T: J' = diag(sqrt lambda) V^T, r' = diag(1 / sqrt lambda) V^T g on the
      // non-zero eigenvalues (g lies in their span, the range of J^T).
      const Eigen::SelfAdjointEigenSolver<Eigen::Matrix<double, 6, 6>> eigen(h);
      const Vector6d lambda = eigen.eigenvalues();
      const double floor = 1e-12 * std::max(lambda.maxCoeff(), 0.0);
      const Vector6d projected = eigen.eigenvectors().transpose() * g;
      for (int i = 0; i < 6; ++i) {
        const bool kept = lambda(i) > floor && lambda(i) > 0.0;
        const double root = kept ? std::sqrt(lambda(i)) : 0.0;
        j_out.row(i).head<6>() = root * eigen.eigenvectors().col(i).transpose();
        r_top(i) = kept ? projected(i) / root : 0.0;
      }
    }
    out.head<6>() = r_top;
    out(6) = std::sqrt(std::max(0.0, c - r_top.squaredNorm()));
    return true;
  }

  const PoseOnlyBatchCost& batch() const { return batch_; }

 private:
  template <int kMeasurementRows>
  static void Accumulate(const double* rows, const Eigen::Matrix<double, 4, 7, Eigen::RowMajor>& jacobian,
                         Eigen::Matrix<double, 6, 6>* h, Vector6d* g) {
    const Eigen::Map<const Eigen::Matrix<double, kMeasurementRows, 1>> r(rows);
    const Eigen::Matrix<double, kMeasurementRows, 6> j = jacobian.topLeftCorner<kMeasurementRows, 6>();
    h->noalias() += j.transpose() * j;
    g->noalias() += j.transpose() * r;
  }

  PoseOnlyBatchCost batch_;
};

}  // namespace voom
