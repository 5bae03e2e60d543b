// Forward kinematics of one frame with hand-derived Jacobians, and a per-sequence cache of it
// that Ceres fills once per evaluation point (ceres::EvaluationCallback) so every energy term
// of that frame reads it instead of re-running the skeleton.
//
// Derivation (double precision; the autodiff twins in inertial/sip_terms.h check it):
//   R_j = Exp(θ_j) (local), world rotation Rw_j = Rw_p R_j, joint position c_j = Rw_p (J_j − J_p)
//   + c_p, c_0 = J_0 + trans.  Perturbing θ_j by δ rotates every descendant about c_j by the
//   world-frame angle ω = W_j δ with  W_j = Rw_j · J_r(θ_j)  (core/rotation.h: Exp(θ + δ) ≈
//   Exp(θ) Exp(J_r δ)), so for a bone b below j:  Rw_b(θ_j + δ) ≈ Exp(W_j δ) · Rw_b.
//   A site vertex p = Σ_k w_k (Rw_k (v' − J_k) + c_k), v' = T̄_v + B_S(β)_v + B_P(θ)_v:
//     ∂p/∂θ_j = −Hat(Σ_{k below j} w_k (x_k − c_j)) · W_j  +  (Σ_k w_k Rw_k) · ∂v'/∂θ_j,
//   x_k = Rw_k (v' − J_k) + c_k, ∂v'/∂θ_j,i = Σ_rs posedirs(v, 9(j−1)+3r+s) · (R_j Hat(J_r e_i))_rs;
//   ∂p/∂trans = I.
#pragma once

#include <Eigen/Core>
#include <array>
#include <vector>

#include <ceres/evaluation_callback.h>

#include "core/rotation.h"
#include "inertial/body_sequence.h"

namespace vipcap {

inline constexpr int kBodyJoints = 24;

struct SiteKinematics {
  Eigen::Vector3d position = Eigen::Vector3d::Zero();  // p in F^G (m), translation included
  std::vector<Eigen::Matrix3d> d_position;  // ∂p/∂θ_j for j in setup.vertex_joints[s]
};

struct FrameKinematics {
  std::array<Eigen::Matrix3d, kBodyJoints> world_rotation;     // Rw_j (F^G from joint j)
  std::array<Eigen::Vector3d, kBodyJoints> joint_position;     // c_j (m)
  std::array<Eigen::Matrix3d, kBodyJoints> rotation_jacobian;  // W_j (active joints only)
  std::vector<SiteKinematics> sites;                           // per setup sensor
  bool has_jacobians = false;
};

// Evaluates one frame. pose: 72 values; trans: 3 (nullptr = 0).
void ComputeFrameKinematics(const BodySetup& setup, const double* pose, const double* trans,
                            bool with_jacobians, FrameKinematics* out);

// ∂c_i/∂θ_k of a point c_i that moves rigidly with joint k's frame (a joint position below k,
// or any point on a descendant bone), from a FrameKinematics with Jacobians (k active):
// −Hat(c_i − c_k) · W_k. Joint k's own position does not depend on θ_k.
inline Eigen::Matrix3d PointDerivativeWrtJoint(const FrameKinematics& fk, const Eigen::Vector3d& point,
                                               int k) {
  return -Hat(Eigen::Vector3d(point - fk.joint_position[k])) * fk.rotation_jacobian[k];
}

// FrameKinematics of every frame of a BodySequence at its current values. As Ceres' evaluation
// callback it recomputes all frames (in parallel) whenever Ceres moves to a new point; cost
// functions then call Get(), which returns the cached frame when the parameter values it is
// handed are those the cache was computed at, and otherwise (a GradientChecker probing a
// perturbed copy, or no callback installed) computes that frame into the caller's scratch.
class KinematicsCache : public ceres::EvaluationCallback {
 public:
  KinematicsCache(const BodySetup& setup, const BodySequence* state, int num_threads = 2);

  void PrepareForEvaluation(bool evaluate_jacobians, bool new_evaluation_point) override;
  // Recomputes every frame now (what PrepareForEvaluation does).
  void Update(bool with_jacobians);

  // One block of a cost function's parameters: frame t and joint j, or the translation (j < 0).
  struct BlockRef {
    int frame;
    int joint;  // −1: translation
  };
  // Kinematics of frame t where the blocks of `refs` belonging to frame t take the values in
  // `parameters` (same order as refs) and every other value is the state's.
  const FrameKinematics& Get(int t, const std::vector<BlockRef>& refs,
                             double const* const* parameters, bool need_jacobians,
                             FrameKinematics* scratch) const;

  const BodySetup& setup() const { return setup_; }
  const BodySequence& state() const { return *state_; }
  bool valid() const { return valid_; }
  // Every PrepareForEvaluation call's work, summed (s): the kinematics part of each evaluation.
  double seconds() const { return seconds_; }

 private:
  const BodySetup& setup_;
  const BodySequence* state_;
  int num_threads_;
  bool valid_ = false;
  bool has_jacobians_ = false;
  std::vector<double> pose_used_, trans_used_;  // copies of the state the frames were computed at
  std::vector<FrameKinematics> frames_;
  double seconds_ = 0.0;
};

}  // namespace vipcap
