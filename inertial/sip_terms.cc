#include "inertial/sip_terms.h"

#include <cstdint>

#include "core/error.h"

namespace vipcap {

namespace {

void AppendHeadingBlocks(const HeadingRef& heading, std::vector<double*>* blocks,
                         double* weight1, std::vector<int32_t>* sizes) {
  VIPCAP_CHECK(heading.knot0 != nullptr, "HeadingRef without knot0");
  VIPCAP_CHECK(heading.knot1 != nullptr || heading.weight1 == 0.0,
               "HeadingRef: weight1 = ", heading.weight1, " without knot1");
  VIPCAP_CHECK(heading.weight1 >= 0.0 && heading.weight1 < 1.0, "HeadingRef: weight1 = ",
               heading.weight1, " outside [0, 1)");
  blocks->push_back(heading.knot0);
  sizes->push_back(1);
  if (heading.knot1 != nullptr) {
    blocks->push_back(heading.knot1);
    sizes->push_back(1);
  }
  *weight1 = heading.weight1;
}

// δ from the heading parameters starting at parameters[first].
double HeadingOf(double const* const* parameters, size_t first, size_t count, double weight1) {
  if (count == 0) return 0.0;
  if (count == 1) return parameters[first][0];
  return (1.0 - weight1) * parameters[first][0] + weight1 * parameters[first + 1][0];
}

// Writes ∂r/∂knot = weight · d (3×1) into the heading Jacobians that Ceres asks for.
void WriteHeadingJacobians(const Eigen::Vector3d& d, size_t first, size_t count, double weight1,
                           double** jacobians) {
  if (count == 0) return;
  const double w[2] = {count == 1 ? 1.0 : 1.0 - weight1, weight1};
  for (size_t i = 0; i < count; ++i) {
    if (jacobians[first + i] == nullptr) continue;
    Eigen::Map<Eigen::Vector3d> jac(jacobians[first + i]);
    jac = w[i] * d;
  }
}

}  // namespace

OrientationCost::OrientationCost(const KinematicsCache* cache, int frame, int sensor,
                                 const Eigen::Matrix3d& global_from_sensor,
                                 const Eigen::Matrix3d& bone_from_sensor, double sigma_rad,
                                 const HeadingRef* heading)
    : cache_(cache), frame_(frame), sensor_(sensor),
      target_(bone_from_sensor * global_from_sensor.transpose()), inv_sigma_(1.0 / sigma_rad) {
  set_num_residuals(3);
  for (int j : cache->setup().bone_joints[sensor]) {
    refs_.push_back({frame, j});
    mutable_parameter_block_sizes()->push_back(3);
  }
  if (heading != nullptr) {
    AppendHeadingBlocks(*heading, &heading_blocks_, &heading_weight1_,
                        mutable_parameter_block_sizes());
  }
}

bool OrientationCost::Evaluate(double const* const* parameters, double* residuals,
                               double** jacobians) const {
  FrameKinematics scratch;
  const bool need_j = jacobians != nullptr;
  const FrameKinematics& k = cache_->Get(frame_, refs_, parameters, need_j, &scratch);
  const int bone = cache_->setup().sensors[sensor_].bone;
  const size_t nh = heading_blocks_.size();
  Eigen::Vector3d r;
  if (nh == 0) {
    r = LogSO3(Eigen::Matrix3d(k.world_rotation[bone] * target_));
  } else {
    const double delta = HeadingOf(parameters, refs_.size(), nh, heading_weight1_);
    r = LogSO3(Eigen::Matrix3d(k.world_rotation[bone] * target_ *
                               RotationAboutY(delta).transpose()));
  }
  Eigen::Map<Eigen::Vector3d> out(residuals);
  out = inv_sigma_ * r;
  if (!need_j) return true;
  const Eigen::Matrix3d jl_inv = inv_sigma_ * InverseLeftJacobianSO3(r);
  for (size_t i = 0; i < refs_.size(); ++i) {
    if (jacobians[i] == nullptr) continue;
    Eigen::Map<Eigen::Matrix<double, 3, 3, Eigen::RowMajor>> jac(jacobians[i]);
    jac = jl_inv * k.rotation_jacobian[refs_[i].joint];
  }
  if (nh > 0) {
    // ∂r/∂δ = −J_r(r)⁻¹ e_y / σ, J_r(r)⁻¹ = J_l(−r)⁻¹.
    const Eigen::Vector3d d = -inv_sigma_ * InverseLeftJacobianSO3(Eigen::Vector3d(-r)).col(1);
    WriteHeadingJacobians(d, refs_.size(), nh, heading_weight1_, jacobians);
  }
  return true;
}

AccelerationCost::AccelerationCost(const KinematicsCache* cache, int frame, int sensor,
                                   const Eigen::Vector3d& acc_in_global, double rate_hz,
                                   double sigma_mps2, bool with_translation,
                                   const HeadingRef* heading)
    : cache_(cache), frame_(frame), sensor_(sensor), acc_(acc_in_global),
      rate2_(rate_hz * rate_hz), inv_sigma_(1.0 / sigma_mps2) {
  set_num_residuals(3);
  for (int t = frame - 1; t <= frame + 1; ++t) {
    for (int j : cache->setup().vertex_joints[sensor]) {
      refs_.push_back({t, j});
      mutable_parameter_block_sizes()->push_back(3);
    }
    if (with_translation) {
      refs_.push_back({t, -1});
      mutable_parameter_block_sizes()->push_back(3);
    }
  }
  if (heading != nullptr) {
    AppendHeadingBlocks(*heading, &heading_blocks_, &heading_weight1_,
                        mutable_parameter_block_sizes());
  }
}

bool AccelerationCost::Evaluate(double const* const* parameters, double* residuals,
                                double** jacobians) const {
  const bool need_j = jacobians != nullptr;
  FrameKinematics scratch[3];
  const FrameKinematics* k[3];
  for (int i = 0; i < 3; ++i) {
    k[i] = &cache_->Get(frame_ - 1 + i, refs_, parameters, need_j, &scratch[i]);
  }
  static constexpr double kCoefficient[3] = {1.0, -2.0, 1.0};
  Eigen::Vector3d fd = Eigen::Vector3d::Zero();
  for (int i = 0; i < 3; ++i) fd += kCoefficient[i] * k[i]->sites[sensor_].position;
  const size_t nh = heading_blocks_.size();
  // Corrected measurement Ry(δ)(a − g) + g = Ry(δ) a (g ∥ e_y).
  const Eigen::Vector3d acc =
      nh == 0 ? acc_
              : Eigen::Vector3d(RotationAboutY(HeadingOf(parameters, refs_.size(), nh,
                                                         heading_weight1_)) * acc_);
  Eigen::Map<Eigen::Vector3d> out(residuals);
  out = inv_sigma_ * (fd * rate2_ - acc);
  if (!need_j) return true;
  if (nh > 0) {
    const Eigen::Vector3d d = -inv_sigma_ * Eigen::Vector3d::UnitY().cross(acc);
    WriteHeadingJacobians(d, refs_.size(), nh, heading_weight1_, jacobians);
  }
  const int nj = static_cast<int>(cache_->setup().vertex_joints[sensor_].size());
  for (size_t b = 0; b < refs_.size(); ++b) {
    if (jacobians[b] == nullptr) continue;
    const int i = refs_[b].frame - (frame_ - 1);
    const double scale = kCoefficient[i] * rate2_ * inv_sigma_;
    Eigen::Map<Eigen::Matrix<double, 3, 3, Eigen::RowMajor>> J(jacobians[b]);
    if (refs_[b].joint < 0) {
      J = scale * Eigen::Matrix3d::Identity();
    } else {
      // Position of this joint in vertex_joints: blocks are laid out per frame.
      const int stride = static_cast<int>(refs_.size()) / 3;
      const int n = static_cast<int>(b) - i * stride;
      VIPCAP_CHECK(n >= 0 && n < nj, "block layout");
      J = scale * k[i]->sites[sensor_].d_position[n];
    }
  }
  return true;
}

}  // namespace vipcap
