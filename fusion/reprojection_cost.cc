#include "fusion/reprojection_cost.h"

#include <ceres/dynamic_autodiff_cost_function.h>

#include "core/error.h"

namespace vipcap {

std::vector<int> ReprojectionCost::ChainJoints(const BodySetup& setup, int joint,
                                               bool with_self) {
  VIPCAP_CHECK(joint >= 0 && joint < setup.model->num_joints(), "joint ", joint, " of ",
               setup.model->num_joints());
  std::vector<int> chain;
  for (int k : setup.model->chain(joint)) {
    if ((k != joint || with_self) && setup.active[k]) chain.push_back(k);
  }
  return chain;
}

ReprojectionCost::ReprojectionCost(const KinematicsCache* cache, int frame, int joint,
                                   const Eigen::Vector2d& observed_px, double weight,
                                   double sigma_px, const CameraModel* camera,
                                   const Eigen::Vector3d& offset_in_joint, double min_depth)
    : cache_(cache), frame_(frame), joint_(joint), observed_(observed_px),
      offset_(offset_in_joint), scale_(std::sqrt(weight) / sigma_px), camera_(camera),
      min_depth_(min_depth) {
  VIPCAP_CHECK(weight >= 0.0 && sigma_px > 0.0, "ReprojectionCost: weight ", weight,
               ", sigma_px ", sigma_px);
  VIPCAP_CHECK(camera != nullptr, "ReprojectionCost: null camera");
  set_num_residuals(2);
  VIPCAP_CHECK(offset_in_joint.allFinite(), "ReprojectionCost: non-finite offset");
  for (int k : ChainJoints(cache->setup(), joint, !offset_in_joint.isZero(0.0))) {
    refs_.push_back({frame, k});
    mutable_parameter_block_sizes()->push_back(3);
  }
  refs_.push_back({frame, -1});
  mutable_parameter_block_sizes()->push_back(3);
  mutable_parameter_block_sizes()->push_back(6);
  mutable_parameter_block_sizes()->push_back(7);
}

bool ReprojectionCost::Evaluate(double const* const* parameters, double* residuals,
                                double** jacobians) const {
  const size_t n = refs_.size();
  const double* cam = parameters[n];
  const double* sim = parameters[n + 1];
  bool need_body_j = false, need_j = false;
  if (jacobians != nullptr) {
    for (size_t i = 0; i < n + 2; ++i) {
      if (jacobians[i] == nullptr) continue;
      need_j = true;
      if (i + 1 < n) need_body_j = true;  // a joint block (the translation needs no W)
    }
  }
  FrameKinematics scratch;
  const FrameKinematics& k = cache_->Get(frame_, refs_, parameters, need_body_j, &scratch);
  const Eigen::Vector3d c = k.joint_position[joint_] + k.world_rotation[joint_] * offset_;
  if (!need_j) {
    ReprojectWorldPoint(*camera_, cam, sim, c, observed_, scale_, min_depth_, residuals);
    return true;
  }
  // Forward-mode derivatives of the residual w.r.t. (c_j 0..2, cam 3..8, sim 9..15).
  using Jet = ceres::Jet<double, 16>;
  Vec3<Jet> cj;
  Jet camj[6], simj[7];
  for (int i = 0; i < 3; ++i) cj[i] = Jet(c[i], i);
  for (int i = 0; i < 6; ++i) camj[i] = Jet(cam[i], 3 + i);
  for (int i = 0; i < 7; ++i) simj[i] = Jet(sim[i], 9 + i);
  Jet r[2];
  ReprojectWorldPoint(*camera_, camj, simj, cj, observed_, scale_, min_depth_, r);
  Eigen::Matrix<double, 2, 16> D;
  for (int row = 0; row < 2; ++row) {
    residuals[row] = r[row].a;
    D.row(row) = r[row].v.transpose();  // all zero when the point is not in front
  }
  const Eigen::Matrix<double, 2, 3> dr_dc = D.leftCols<3>();
  for (size_t i = 0; i < n; ++i) {
    if (jacobians[i] == nullptr) continue;
    Eigen::Map<Eigen::Matrix<double, 2, 3, Eigen::RowMajor>> J(jacobians[i]);
    const int joint = refs_[i].joint;
    if (joint < 0) {
      J = dr_dc;
    } else {
      J = dr_dc * PointDerivativeWrtJoint(k, c, joint);
    }
  }
  if (jacobians[n] != nullptr) {
    Eigen::Map<Eigen::Matrix<double, 2, 6, Eigen::RowMajor>> J(jacobians[n]);
    J = D.middleCols<6>(3);
  }
  if (jacobians[n + 1] != nullptr) {
    Eigen::Map<Eigen::Matrix<double, 2, 7, Eigen::RowMajor>> J(jacobians[n + 1]);
    J = D.rightCols<7>();
  }
  return true;
}

ceres::ResidualBlockId AddReprojectionTerm(const KinematicsCache& cache, int frame, int joint,
                                           const Eigen::Vector2d& observed_px, double weight,
                                           double sigma_px, const CameraModel* camera,
                                           ceres::LossFunction* loss, BodySequence* state,
                                           double* cam, double* sim, ceres::Problem* problem,
                                           const Eigen::Vector3d& offset_in_joint) {
  VIPCAP_CHECK(frame >= 0 && frame < state->num_frames, "frame ", frame, " of ",
               state->num_frames);
  auto* cost = new ReprojectionCost(&cache, frame, joint, observed_px, weight, sigma_px, camera,
                                    offset_in_joint);
  std::vector<double*> blocks;
  for (const KinematicsCache::BlockRef& r : cost->blocks()) {
    blocks.push_back(r.joint < 0 ? state->trans_at(r.frame) : state->joint_at(r.frame, r.joint));
  }
  blocks.push_back(cam);
  blocks.push_back(sim);
  return problem->AddResidualBlock(cost, loss, blocks);
}

ceres::CostFunction* ReprojectionTwin::Create(const ReprojectionTwin& twin) {
  VIPCAP_CHECK(twin.num_betas >= 1, "ReprojectionTwin::Create needs num_betas >= 1, got ",
               twin.num_betas);
  auto* cost = new ceres::DynamicAutoDiffCostFunction<ReprojectionTwin, 4>(new ReprojectionTwin(twin));
  cost->AddParameterBlock(72);
  cost->AddParameterBlock(3);
  cost->AddParameterBlock(twin.num_betas);
  cost->AddParameterBlock(6);
  cost->AddParameterBlock(7);
  cost->SetNumResiduals(2);
  return cost;
}

}  // namespace vipcap
