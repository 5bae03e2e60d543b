// The energy terms of SOP/SIP, shared by the fusion stage. One small cost per measurement.
//
// Frames: F^G (y up, SMPL's frame), bone frames (SMPL joint frames), F^S (sensor).
// Residual order: x, y, z components as written below. Units as noted per term.
//
// Orientation (one sensor s at frame t; rad / σ):
//   r = Log(Rw_b(θ_t) · bone_from_sensor · global_from_sensorᵀ) / σ_ori
//   Rw_b: world rotation of the sensor's bone; global_from_sensor: the calibrated measurement
//   (global_from_inertial · inertial_from_sensor). ∂r/∂θ_j = J_l(r)⁻¹ · W_j / σ for the active j
//   on the bone's chain (inertial/body_kinematics.h for W_j).
// Acceleration (sensor s, frames t−1, t, t+1; m/s² / σ):
//   r = ((p_{t−1} − 2 p_t + p_{t+1}) · rate² − a_t) / σ_acc
//   p: the skinned site vertex (translation included), a_t = global_from_sensor · (f − b) + g,
//   the measured free acceleration in F^G (g = (0, −9.81, 0), f the specific force).
// Pose prior + joint limits (joint j ≥ 1, frame t; inertial/pose_prior.h; unitless):
//   r[0..2] = √w · L_j⁻¹ (θ_j − μ_j − A_j (θ_p − μ_p)),
//   r[3..5] = (max(0, θ_j − hi) − max(0, lo − θ_j)) / σ_lim  per dof.
// Translation smoothness (frames t, t+1; (m/s) / σ): r = (trans_{t+1} − trans_t) · rate / σ_v,
//   the weak term that fixes the velocity an acceleration term cannot see.
//
// Heading drift (VIP; inertial/heading_drift.h), optional on both hand-derived costs: with a
// HeadingRef the measurement is corrected by Ry(δ), δ = (1 − w)·knot0 + w·knot1 (rad):
//   orientation:  r = Log(Rw_b · bone_from_sensor · global_from_sensorᵀ · Ry(δ)ᵀ) / σ_ori.
//     δ → δ + ε right-multiplies the argument by Ry(ε)ᵀ = Exp(−ε e_y), and
//     Log(Exp(r) Exp(v)) ≈ r + J_r(r)⁻¹ v, so ∂r/∂δ = −J_r(r)⁻¹ e_y / σ_ori (J_r⁻¹(r) = J_l⁻¹(−r));
//     the joint Jacobians are unchanged (a joint perturbation multiplies from the left).
//   acceleration (δ at the centre frame t): a' = Ry(δ)(a − g) + g = Ry(δ) a since g ∥ e_y, so
//     r = (Δ²p · rate² − Ry(δ) a_t) / σ_acc and ∂r/∂δ = −e_y × (Ry(δ) a_t) / σ_acc.
//   ∂/∂knot0 = (1 − w) ∂/∂δ, ∂/∂knot1 = w ∂/∂δ. The knot blocks (size 1) come after the
//   kinematics blocks: blocks() lists the kinematics blocks only, and Evaluate hands
//   KinematicsCache::Get() the leading blocks() .size() parameters (Get reads only as many
//   parameters as refs), then reads δ from parameters[blocks().size()] (and [+1]).
// Without a HeadingRef the costs and their blocks are exactly SIP's.
//
// The orientation and acceleration costs are hand-derived for speed and read the frame's
// kinematics from a KinematicsCache; their autodiff twins (OrientationTwin, AccelerationTwin,
// templated on the scalar, evaluating the body with body/lbs.h) are kept and the tests check
// the two agree. Costs never throw; a non-finite measurement must not be added (mask it).
#pragma once

#include <Eigen/Core>
#include <vector>

#include <ceres/ceres.h>

#include "body/lbs.h"
#include "core/rotation.h"
#include "inertial/body_kinematics.h"
#include "inertial/heading_drift.h"
#include "inertial/pose_prior.h"

namespace vipcap {

// ---- Hand-derived costs over the cache ---------------------------------------------------------

class OrientationCost : public ceres::CostFunction {
 public:
  // Parameter blocks: the frame-t joint blocks of setup.bone_joints[sensor], in that order;
  // then, with heading, heading->knot0 (1) and, if non-null, heading->knot1 (1). The HeadingRef
  // is copied (its pointers are what the builder passes to Ceres).
  OrientationCost(const KinematicsCache* cache, int frame, int sensor,
                  const Eigen::Matrix3d& global_from_sensor, const Eigen::Matrix3d& bone_from_sensor,
                  double sigma_rad, const HeadingRef* heading = nullptr);
  bool Evaluate(double const* const* parameters, double* residuals,
                double** jacobians) const override;
  // The kinematics blocks (joint refs), in parameter order; heading blocks follow them.
  const std::vector<KinematicsCache::BlockRef>& blocks() const { return refs_; }
  // The heading knots after blocks(): knot0 (and knot1) pointers, or nothing without heading.
  const std::vector<double*>& heading_blocks() const { return heading_blocks_; }

 private:
  const KinematicsCache* cache_;
  int frame_, sensor_;
  Eigen::Matrix3d target_;  // bone_from_sensor · global_from_sensorᵀ
  double inv_sigma_;
  std::vector<KinematicsCache::BlockRef> refs_;
  std::vector<double*> heading_blocks_;
  double heading_weight1_ = 0.0;  // w of knot1
};

class AccelerationCost : public ceres::CostFunction {
 public:
  // Parameter blocks: for k = t−1, t, t+1: the frame-k joint blocks of
  // setup.vertex_joints[sensor], then (with_translation) the frame-k translation; then, with
  // heading (δ at frame t), heading->knot0 (1) and, if non-null, heading->knot1 (1).
  AccelerationCost(const KinematicsCache* cache, int frame, int sensor,
                   const Eigen::Vector3d& acc_in_global, double rate_hz, double sigma_mps2,
                   bool with_translation, const HeadingRef* heading = nullptr);
  bool Evaluate(double const* const* parameters, double* residuals,
                double** jacobians) const override;
  // The kinematics blocks (joint and translation refs), in parameter order; heading follows.
  const std::vector<KinematicsCache::BlockRef>& blocks() const { return refs_; }
  const std::vector<double*>& heading_blocks() const { return heading_blocks_; }

 private:
  const KinematicsCache* cache_;
  int frame_, sensor_;
  Eigen::Vector3d acc_;
  double rate2_, inv_sigma_;
  std::vector<KinematicsCache::BlockRef> refs_;
  std::vector<double*> heading_blocks_;
  double heading_weight1_ = 0.0;
};

// ---- Autodiff functors ------------------------------------------------------------------------

// Prior + limits of joint j. Parameters: θ_j (3) and θ_p (3); either may be held constant by
// the caller (then its value is what the state holds).
struct PosePriorTerm {
  PosePriorTerm(const PosePriorJoint& joint, double weight, double limit_sigma_rad)
      : mean(joint.mean), gain(joint.parent_gain), sqrt_information(joint.sqrt_information),
        lower(joint.lower), upper(joint.upper), sqrt_weight(std::sqrt(weight)),
        inv_limit_sigma(1.0 / limit_sigma_rad) {}
  Eigen::Vector3d mean;
  Eigen::Matrix3d gain, sqrt_information;
  Eigen::Vector3d lower, upper;
  Eigen::Vector3d parent_mean = Eigen::Vector3d::Zero();  // μ_p (set by Create)
  double sqrt_weight, inv_limit_sigma;

  template <typename T>
  bool operator()(const T* theta, const T* parent_theta, T* residual) const {
    Vec3<T> dp;
    for (int c = 0; c < 3; ++c) dp[c] = parent_theta[c] - parent_mean[c];
    Vec3<T> e;
    for (int c = 0; c < 3; ++c) e[c] = theta[c] - mean[c];
    e -= gain.cast<T>() * dp;
    const Vec3<T> r = sqrt_information.cast<T>() * e;
    for (int c = 0; c < 3; ++c) {
      residual[c] = sqrt_weight * r[c];
      T over(0.0);
      if (theta[c] > upper[c]) over = theta[c] - upper[c];
      if (theta[c] < lower[c]) over = theta[c] - lower[c];
      residual[3 + c] = inv_limit_sigma * over;
    }
    return true;
  }
  // with_limits = false drops the limit rows' values (kept as zeros): for a joint held
  // constant they are a constant, not information.
  static ceres::CostFunction* Create(const PosePrior& prior, int joint, double weight,
                                     double limit_sigma_rad, bool with_limits = true) {
    auto* term = new PosePriorTerm(prior.joints[joint], weight, limit_sigma_rad);
    if (!with_limits) term->inv_limit_sigma = 0.0;
    const int p = prior.parents[joint];
    if (p >= 0) term->parent_mean = prior.joints[p].mean;
    return new ceres::AutoDiffCostFunction<PosePriorTerm, 6, 3, 3>(term);
  }
};

struct TranslationSmoothnessTerm {
  TranslationSmoothnessTerm(double rate_hz, double sigma_mps) : scale(rate_hz / sigma_mps) {}
  double scale;
  template <typename T>
  bool operator()(const T* a, const T* b, T* residual) const {
    for (int c = 0; c < 3; ++c) residual[c] = scale * (b[c] - a[c]);
    return true;
  }
  static ceres::CostFunction* Create(double rate_hz, double sigma_mps) {
    return new ceres::AutoDiffCostFunction<TranslationSmoothnessTerm, 3, 3, 3>(
        new TranslationSmoothnessTerm(rate_hz, sigma_mps));
  }
};

// Angular-acceleration prior of one joint over frames t−1, t, t+1 (3 rows):
//   r = (Log(R_tᵀ R_{t+1}) − Log(R_{t−1}ᵀ R_t)) · rate² / σ_α,  R = Exp(θ),
// the change of the joint's frame-to-frame rotation (its local angular velocity × dt) as the
// angular acceleration (rad/s²). Exact for a fixed axis, zero for any constant-rate rotation,
// and free of the axis-angle's wrap at π (a second difference of θ is neither).
struct PoseAccelerationTerm {
  PoseAccelerationTerm(double rate_hz, double sigma_radps2) : scale(rate_hz * rate_hz / sigma_radps2) {}
  double scale;
  template <typename T>
  bool operator()(const T* a, const T* b, const T* c, T* residual) const {
    const Mat3<T> ra = ExpSO3(Eigen::Map<const Vec3<T>>(a));
    const Mat3<T> rb = ExpSO3(Eigen::Map<const Vec3<T>>(b));
    const Mat3<T> rc = ExpSO3(Eigen::Map<const Vec3<T>>(c));
    const Mat3<T> step0 = ra.transpose() * rb, step1 = rb.transpose() * rc;
    const Vec3<T> w0 = LogSO3(step0), w1 = LogSO3(step1);
    for (int i = 0; i < 3; ++i) residual[i] = scale * (w1[i] - w0[i]);
    return true;
  }
  static ceres::CostFunction* Create(double rate_hz, double sigma_radps2) {
    return new ceres::AutoDiffCostFunction<PoseAccelerationTerm, 3, 3, 3, 3>(
        new PoseAccelerationTerm(rate_hz, sigma_radps2));
  }
};

// ---- Autodiff twins of the hand-derived costs (tests, benchmarks) --------------------------

// Orientation over the whole 72-vector pose of one frame (one parameter block of 72).
struct OrientationTwin {
  const BodySetup* setup;
  int bone;
  Eigen::Matrix3d target;  // bone_from_sensor · global_from_sensorᵀ
  double inv_sigma;
  template <typename T>
  bool operator()(const T* pose, T* residual) const {
    std::vector<T> rest(setup->rest_joints.begin(), setup->rest_joints.end());
    const RigidTransform<T> w = WorldFromJoint(*setup->model, bone, pose, rest.data(),
                                               static_cast<const T*>(nullptr));
    const Mat3<T> e = w.rotation * target.cast<T>();
    const Vec3<T> r = LogSO3(e);
    for (int c = 0; c < 3; ++c) residual[c] = inv_sigma * r[c];
    return true;
  }
};

// Orientation with heading over (pose 72, knot0 1, knot1 1): δ = (1 − weight1) knot0 +
// weight1 knot1 (pass weight1 = 0 for a single knot; knot1 then only needs to be readable).
struct OrientationHeadingTwin {
  OrientationTwin base;
  double weight1;
  template <typename T>
  bool operator()(const T* pose, const T* knot0, const T* knot1, T* residual) const {
    std::vector<T> rest(base.setup->rest_joints.begin(), base.setup->rest_joints.end());
    const RigidTransform<T> w = WorldFromJoint(*base.setup->model, base.bone, pose, rest.data(),
                                               static_cast<const T*>(nullptr));
    const T delta = (1.0 - weight1) * knot0[0] + weight1 * knot1[0];
    const Mat3<T> e = w.rotation * base.target.cast<T>() * RotationAboutY(delta).transpose();
    const Vec3<T> r = LogSO3(e);
    for (int c = 0; c < 3; ++c) residual[c] = base.inv_sigma * r[c];
    return true;
  }
};

// Acceleration over three frames' 72-pose and 3-translation blocks (pose₀, trans₀, pose₁, …).
struct AccelerationTwin {
  const BodySetup* setup;
  int vertex;
  Eigen::Vector3d acc;
  double rate2, inv_sigma;
  template <typename T>
  bool operator()(const T* pose0, const T* trans0, const T* pose1, const T* trans1,
                  const T* pose2, const T* trans2, T* residual) const {
    std::vector<T> betas(setup->betas.begin(), setup->betas.end());
    const int nb = static_cast<int>(betas.size());
    const Vec3<T> p0 = SkinVertex(*setup->model, vertex, pose0, betas.data(), nb, trans0);
    const Vec3<T> p1 = SkinVertex(*setup->model, vertex, pose1, betas.data(), nb, trans1);
    const Vec3<T> p2 = SkinVertex(*setup->model, vertex, pose2, betas.data(), nb, trans2);
    for (int c = 0; c < 3; ++c) {
      residual[c] = inv_sigma * ((p0[c] - 2.0 * p1[c] + p2[c]) * rate2 - acc[c]);
    }
    return true;
  }
};

// Acceleration with heading: AccelerationTwin's blocks, then knot0 (1), knot1 (1); the
// measurement is corrected as Ry(δ)(a − g) + g with g = (0, −gravity, 0) (written out, not
// simplified, so the test checks the simplification the hand cost uses).
struct AccelerationHeadingTwin {
  AccelerationTwin base;
  double weight1;
  double gravity = 9.81;
  template <typename T>
  bool operator()(const T* pose0, const T* trans0, const T* pose1, const T* trans1,
                  const T* pose2, const T* trans2, const T* knot0, const T* knot1,
                  T* residual) const {
    std::vector<T> betas(base.setup->betas.begin(), base.setup->betas.end());
    const int nb = static_cast<int>(betas.size());
    const BodyModel& model = *base.setup->model;
    const Vec3<T> p0 = SkinVertex(model, base.vertex, pose0, betas.data(), nb, trans0);
    const Vec3<T> p1 = SkinVertex(model, base.vertex, pose1, betas.data(), nb, trans1);
    const Vec3<T> p2 = SkinVertex(model, base.vertex, pose2, betas.data(), nb, trans2);
    const T delta = (1.0 - weight1) * knot0[0] + weight1 * knot1[0];
    const Vec3<T> g(T(0), T(-gravity), T(0));
    const Vec3<T> a = RotationAboutY(delta) * (base.acc.cast<T>() - g) + g;
    for (int c = 0; c < 3; ++c) {
      residual[c] = base.inv_sigma * ((p0[c] - 2.0 * p1[c] + p2[c]) * base.rate2 - a[c]);
    }
    return true;
  }
};

}  // namespace vipcap
