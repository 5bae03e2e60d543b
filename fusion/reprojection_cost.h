// 2D reprojection of an SMPL joint into one video frame's detection (VIP's keypoint term).
//
// Frames: F^G = "world" (the body state's frame, y up), "traj" (the frame the vision stage's
// camera trajectory lives in, e.g. COLMAP's), "cam" (OpenCV camera: x right, y down, z forward).
// Parameter blocks of the camera side:
//   cam[6] = (ω, t):           cam_from_traj = (Exp(ω), t)        x_in_cam  = Exp(ω) x_in_traj + t
//   sim[7] = (log s, φ, u):    traj_from_world (similarity)       x_in_traj = s Exp(φ) x_in_world + u
//   (identity = zeros; for a metric trajectory the caller holds log s constant, or the block.)
// Residual (2 rows: u, v; unitless = px / σ_px):
//   r = √w · (Project(x_in_cam) − observed_px) / σ_px,
//   x_in_cam = Exp(ω) (s Exp(φ) c_j + u) + t,   c_j = FrameKinematics::joint_position[joint] (m,
//   F^G, translation included), Project = CameraModel::Project (fusion/camera_model.h).
//   A surface point instead of the joint: p = c_j + Rw_j o (o fixed in joint j's frame); it moves
//   rigidly with joint j, so ∂p/∂θ_k = −Hat(p − c_k) W_k for k on the chain *including* j.
// Body Jacobian (inertial/body_kinematics.h): perturbing θ_k rotates the joints below k about
// c_k by ω_k = W_k δ, so ∂c_j/∂θ_k = −Hat(c_j − c_k) W_k for the active proper ancestors k of
// joint (θ_joint itself does not move c_j), ∂c_j/∂trans = I. The 2×16 derivative of the pixel
// w.r.t. (c_j, cam, sim) is evaluated exactly by forward-mode autodiff (ceres::Jet<double, 16>)
// of the same templated function the twin uses, and chained with ∂c_j/∂θ_k.
// Depth: if z_in_cam ≤ min_depth the residual and every Jacobian are 0 (never throws; the
// caller decides what to do with such detections). Robust loss: the caller's.
#pragma once

#include <Eigen/Core>
#include <cmath>
#include <vector>

#include <ceres/ceres.h>

#include "body/lbs.h"
#include "core/rotation.h"
#include "fusion/camera_model.h"
#include "inertial/body_kinematics.h"
#include "inertial/body_sequence.h"

namespace vipcap {

inline constexpr double kDefaultMinDepthM = 0.05;  // m: nearer (or behind) points give r = 0

// x_in_cam = Exp(ω) (s Exp(φ) x_in_world + u) + t for cam = (ω, t), sim = (log s, φ, u).
template <typename T>
Vec3<T> CamFromWorldPoint(const T* cam, const T* sim, const Vec3<T>& x_in_world) {
  using std::exp;
  const Vec3<T> omega(cam[0], cam[1], cam[2]);
  const Vec3<T> t(cam[3], cam[4], cam[5]);
  const Vec3<T> phi(sim[1], sim[2], sim[3]);
  const Vec3<T> u(sim[4], sim[5], sim[6]);
  const T s = exp(sim[0]);
  const Vec3<T> x_in_traj = s * (ExpSO3(phi) * x_in_world) + u;
  return ExpSO3(omega) * x_in_traj + t;
}

// The residual of the header comment for a point x_in_world; returns false (residual 0) when the
// point is not in front (z ≤ min_depth).
template <typename T>
bool ReprojectWorldPoint(const CameraModel& camera, const T* cam, const T* sim,
                         const Vec3<T>& x_in_world, const Eigen::Vector2d& observed_px,
                         double scale, double min_depth, T* residual) {
  const Vec3<T> x_in_cam = CamFromWorldPoint(cam, sim, x_in_world);
  if (!(x_in_cam[2] > min_depth)) {
    residual[0] = T(0.0);
    residual[1] = T(0.0);
    return false;
  }
  const Eigen::Matrix<T, 2, 1> px = camera.Project(x_in_cam);
  residual[0] = scale * (px[0] - observed_px[0]);
  residual[1] = scale * (px[1] - observed_px[1]);
  return true;
}

class ReprojectionCost : public ceres::CostFunction {
 public:
  // weight: w ≥ 0 (e.g. the detection's confidence); sigma_px > 0. camera must outlive the cost.
  // offset_in_joint (m): the point observed is c_joint + Rw_joint · offset, a point moving
  // rigidly with joint's frame (a surface keypoint, body/surface_keypoints.h); zero: the joint.
  ReprojectionCost(const KinematicsCache* cache, int frame, int joint,
                   const Eigen::Vector2d& observed_px, double weight, double sigma_px,
                   const CameraModel* camera,
                   const Eigen::Vector3d& offset_in_joint = Eigen::Vector3d::Zero(),
                   double min_depth = kDefaultMinDepthM);
  // Parameter blocks, in order: the joint blocks of ChainJoints(setup, joint, with offset) at
  // `frame` (3 each), the frame's translation (3), cam (6), sim (7).
  bool Evaluate(double const* const* parameters, double* residuals,
                double** jacobians) const override;
  // The kinematics blocks (chain joints, then translation as joint −1), in parameter order;
  // KinematicsCache::Get() is fed these with the leading parameters; cam and sim follow them.
  const std::vector<KinematicsCache::BlockRef>& blocks() const { return refs_; }
  // The active proper ancestors of joint (root first): the joints whose rotation moves c_j;
  // and joint itself when active and `with_self` (a point offset from c_j also turns with θ_j).
  static std::vector<int> ChainJoints(const BodySetup& setup, int joint, bool with_self = false);

 private:
  const KinematicsCache* cache_;
  int frame_, joint_;
  Eigen::Vector2d observed_;
  Eigen::Vector3d offset_;  // in joint_'s frame (m)
  double scale_;  // √w / σ_px
  const CameraModel* camera_;
  double min_depth_;
  std::vector<KinematicsCache::BlockRef> refs_;
};

// Adds a ReprojectionCost with the blocks from the state (the frame's chain joints and
// translation), cam (6) and sim (7). The problem must have the cache as evaluation callback
// (or the state must not move between Get() calls; see KinematicsCache).
// offset_in_joint as in ReprojectionCost.
ceres::ResidualBlockId AddReprojectionTerm(const KinematicsCache& cache, int frame, int joint,
                                           const Eigen::Vector2d& observed_px, double weight,
                                           double sigma_px, const CameraModel* camera,
                                           ceres::LossFunction* loss, BodySequence* state,
                                           double* cam, double* sim, ceres::Problem* problem,
                                           const Eigen::Vector3d& offset_in_joint =
                                               Eigen::Vector3d::Zero());

// Autodiff twin over (pose 72, trans 3, betas num_betas, cam 6, sim 7), evaluating the body with
// body/lbs.h (RestJoints from betas, WorldFromJoint): for the tests and for shape (β) steps.
// scale = √w / σ_px.
struct ReprojectionTwin {
  const BodyModel* model;
  int joint;
  int num_betas;
  Eigen::Vector2d observed;
  double scale;
  const CameraModel* camera;
  double min_depth = kDefaultMinDepthM;
  Eigen::Vector3d offset = Eigen::Vector3d::Zero();  // in joint's frame (ReprojectionCost's)

  template <typename T>
  bool operator()(const T* pose, const T* trans, const T* betas, const T* cam, const T* sim,
                  T* residual) const {
    std::vector<T> rest(3 * model->num_joints());
    RestJoints(*model, betas, num_betas, rest.data());
    const RigidTransform<T> w = WorldFromJoint(*model, joint, pose, rest.data(), trans);
    const Vec3<T> point = w.translation + w.rotation * offset.cast<T>();
    ReprojectWorldPoint(*camera, cam, sim, point, observed, scale, min_depth, residual);
    return true;
  }
  // The form ceres::DynamicAutoDiffCostFunction calls.
  template <typename T>
  bool operator()(T const* const* parameters, T* residual) const {
    return (*this)(parameters[0], parameters[1], parameters[2], parameters[3], parameters[4],
                   residual);
  }
  // A DynamicAutoDiffCostFunction over (pose 72, trans 3, betas num_betas ≥ 1, cam 6, sim 7).
  static ceres::CostFunction* Create(const ReprojectionTwin& twin);
};

}  // namespace vipcap
