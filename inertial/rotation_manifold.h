// Multiplicative updates of an axis-angle joint rotation (a ceres::Manifold on R³):
//
//   Plus(θ, δ) = Log(Exp(θ) · Exp(δ)),   Minus(y, θ) = Log(Exp(θ)ᵀ · Exp(y)),
//
// δ in the joint's own frame. The state keeps SMPL's axis-angle numbers (SIP, the fusion, the
// prior and result.npz all read them as they are); only the step changes. Why: when a sensor fixes
// the orientation of a bone two joints down the chain (the forearm IMU: shoulder · elbow; the
// head IMU: neck · head) the split between the joints is a valley of constant product. Additive
// steps on axis-angle leave that curved valley at every Gauss–Newton step (LM then crawls: ~100
// iterations on docs/fusion.md's captures); with multiplicative steps the valley is straight to
// first order (Exp(a) Exp(−a) = I), so each step follows it.
// PlusJacobian = J_r(θ)⁻¹, MinusJacobian = J_r(θ) (core/rotation.h); J_r⁻¹ is singular at |θ| = π,
// where Log is discontinuous: joint rotations stay well inside, the root is observed by a sensor.
#pragma once

#include <ceres/manifold.h>

#include <Eigen/Core>

#include "core/rotation.h"

namespace vipcap {

class AxisAngleRightManifold final : public ceres::Manifold {
 public:
  int AmbientSize() const override { return 3; }
  int TangentSize() const override { return 3; }
  bool Plus(const double* x, const double* delta, double* x_plus_delta) const override {
    const Eigen::Map<const Eigen::Vector3d> t(x), d(delta);
    Eigen::Map<Eigen::Vector3d> out(x_plus_delta);
    out = LogSO3(Eigen::Matrix3d(ExpSO3(t) * ExpSO3(d)));
    return true;
  }
  bool PlusJacobian(const double* x, double* jacobian) const override {
    // J_r(θ)⁻¹ = J_l(−θ)⁻¹.
    Eigen::Map<Eigen::Matrix<double, 3, 3, Eigen::RowMajor>> j(jacobian);
    j = InverseLeftJacobianSO3(-Eigen::Vector3d(x[0], x[1], x[2]));
    return true;
  }
  bool Minus(const double* y, const double* x, double* y_minus_x) const override {
    const Eigen::Map<const Eigen::Vector3d> a(y), b(x);
    Eigen::Map<Eigen::Vector3d> out(y_minus_x);
    out = LogSO3(Eigen::Matrix3d(ExpSO3(b).transpose() * ExpSO3(a)));
    return true;
  }
  bool MinusJacobian(const double* x, double* jacobian) const override {
    Eigen::Map<Eigen::Matrix<double, 3, 3, Eigen::RowMajor>> j(jacobian);
    j = RightJacobianSO3(Eigen::Vector3d(x[0], x[1], x[2]));
    return true;
  }
};

}  // namespace vipcap
