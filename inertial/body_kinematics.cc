#include "inertial/body_kinematics.h"

#include <algorithm>
#include <chrono>
#include <cstring>

#include "core/error.h"
#include "core/parallel.h"
#include "core/rotation.h"

namespace vipcap {

void ComputeFrameKinematics(const BodySetup& setup, const double* pose, const double* trans,
                            bool with_jacobians, FrameKinematics* out) {
  const BodyModel& model = *setup.model;
  const BodyModelData& d = model.data();
  const double* rest = setup.rest_joints.data();
  std::array<Eigen::Matrix3d, kBodyJoints> local;
  for (int j = 0; j < kBodyJoints; ++j) {
    const Eigen::Vector3d theta(pose[3 * j], pose[3 * j + 1], pose[3 * j + 2]);
    local[j] = ExpSO3(theta);
    const int p = model.parent(j);
    const Eigen::Vector3d rest_j(rest[3 * j], rest[3 * j + 1], rest[3 * j + 2]);
    if (p < 0) {
      out->world_rotation[j] = local[j];
      out->joint_position[j] = rest_j;
      if (trans != nullptr) out->joint_position[j] += Eigen::Vector3d(trans[0], trans[1], trans[2]);
    } else {
      const Eigen::Vector3d rest_p(rest[3 * p], rest[3 * p + 1], rest[3 * p + 2]);
      out->world_rotation[j] = out->world_rotation[p] * local[j];
      out->joint_position[j] = out->world_rotation[p] * (rest_j - rest_p) + out->joint_position[p];
    }
    if (with_jacobians && setup.active[j]) {
      out->rotation_jacobian[j] = out->world_rotation[j] * RightJacobianSO3(theta);
    }
  }
  const int S = setup.num_sensors();
  out->sites.resize(S);
  for (int s = 0; s < S; ++s) {
    const int v = setup.sensors[s].vertex;
    const std::vector<int>& blend = model.pose_blend_joints(v);
    Eigen::Vector3d blended = setup.shaped_vertex[s];
    for (int j : blend) {
      for (int r = 0; r < 3; ++r) {
        for (int c = 0; c < 3; ++c) {
          const double feature = local[j](r, c) - (r == c ? 1.0 : 0.0);
          for (int a = 0; a < 3; ++a) blended[a] += d.posedirs(3 * v + a, 9 * (j - 1) + 3 * r + c) * feature;
        }
      }
    }
    const std::vector<SkinInfluence>& influences = model.influences(v);
    SiteKinematics& site = out->sites[s];
    site.position.setZero();
    // x_k per influence (world position of the vertex moved rigidly with joint k).
    Eigen::Matrix<double, 3, Eigen::Dynamic> x(3, influences.size());
    for (size_t i = 0; i < influences.size(); ++i) {
      const int k = influences[i].joint;
      const Eigen::Vector3d rest_k(rest[3 * k], rest[3 * k + 1], rest[3 * k + 2]);
      x.col(i) = out->world_rotation[k] * (blended - rest_k) + out->joint_position[k];
      site.position += influences[i].weight * x.col(i);
    }
    if (!with_jacobians) continue;
    const std::vector<int>& joints = setup.vertex_joints[s];
    site.d_position.resize(joints.size());
    Eigen::Matrix3d blend_map = Eigen::Matrix3d::Zero();  // Σ_k w_k Rw_k
    if (!blend.empty()) {
      for (const SkinInfluence& inf : influences) blend_map += inf.weight * out->world_rotation[inf.joint];
    }
    for (size_t n = 0; n < joints.size(); ++n) {
      const int j = joints[n];
      Eigen::Vector3d lever = Eigen::Vector3d::Zero();  // Σ_{k below j} w_k (x_k − c_j)
      for (size_t i = 0; i < influences.size(); ++i) {
        if (model.IsAncestorOrSelf(j, influences[i].joint)) {
          lever += influences[i].weight * (x.col(i) - out->joint_position[j]);
        }
      }
      Eigen::Matrix3d D = -Hat(lever) * out->rotation_jacobian[j];
      if (std::find(blend.begin(), blend.end(), j) != blend.end()) {
        const Eigen::Vector3d theta(pose[3 * j], pose[3 * j + 1], pose[3 * j + 2]);
        const Eigen::Matrix3d jr = RightJacobianSO3(theta);
        for (int i = 0; i < 3; ++i) {
          const Eigen::Matrix3d dR = local[j] * Hat(Eigen::Vector3d(jr.col(i)));
          Eigen::Vector3d dv = Eigen::Vector3d::Zero();
          for (int r = 0; r < 3; ++r) {
            for (int c = 0; c < 3; ++c) {
              for (int a = 0; a < 3; ++a) dv[a] += d.posedirs(3 * v + a, 9 * (j - 1) + 3 * r + c) * dR(r, c);
            }
          }
          D.col(i) += blend_map * dv;
        }
      }
      site.d_position[n] = D;
    }
  }
  out->has_jacobians = with_jacobians;
}

KinematicsCache::KinematicsCache(const BodySetup& setup, const BodySequence* state,
                                 int num_threads)
    : setup_(setup), state_(state), num_threads_(std::max(1, num_threads)) {}

void KinematicsCache::PrepareForEvaluation(bool evaluate_jacobians, bool new_evaluation_point) {
  if (!new_evaluation_point && valid_ && (has_jacobians_ || !evaluate_jacobians)) return;
  Update(evaluate_jacobians);
}

void KinematicsCache::Update(bool with_jacobians) {
  const auto start = std::chrono::steady_clock::now();
  const int N = state_->num_frames;
  frames_.resize(N);
  pose_used_ = state_->pose;
  trans_used_ = state_->trans;
  ParallelFor(N, num_threads_, 64, [&](int t) {
    ComputeFrameKinematics(setup_, pose_used_.data() + 72 * t, trans_used_.data() + 3 * t,
                           with_jacobians, &frames_[t]);
  });
  valid_ = true;
  has_jacobians_ = with_jacobians;
  seconds_ += std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

const FrameKinematics& KinematicsCache::Get(int t, const std::vector<BlockRef>& refs,
                                            double const* const* parameters,
                                            bool need_jacobians,
                                            FrameKinematics* scratch) const {
  bool same = valid_ && (has_jacobians_ || !need_jacobians) &&
              t < static_cast<int>(frames_.size());
  for (size_t i = 0; same && i < refs.size(); ++i) {
    if (refs[i].frame != t) continue;
    const double* cached = refs[i].joint < 0 ? trans_used_.data() + 3 * t
                                             : pose_used_.data() + 72 * t + 3 * refs[i].joint;
    same = std::memcmp(cached, parameters[i], 3 * sizeof(double)) == 0;
  }
  if (same) return frames_[t];
  double pose[72], trans[3];
  std::memcpy(pose, state_->pose_at(t), sizeof(pose));
  std::memcpy(trans, state_->trans_at(t), sizeof(trans));
  for (size_t i = 0; i < refs.size(); ++i) {
    if (refs[i].frame != t) continue;
    double* dst = refs[i].joint < 0 ? trans : pose + 3 * refs[i].joint;
    std::memcpy(dst, parameters[i], 3 * sizeof(double));
  }
  ComputeFrameKinematics(setup_, pose, trans, need_jacobians, scratch);
  return *scratch;
}

}  // namespace vipcap
