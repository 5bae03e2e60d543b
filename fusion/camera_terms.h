// Priors on the per-video-frame camera blocks cam[6] = (ω, t), cam_from_traj = (Exp(ω), t)
// (fusion/reprojection_cost.h). R = Exp(ω); the camera centre in traj is c = −Rᵀ t (m).
//
// CameraPriorTerm (one block; residual order: rotation x, y, z, then centre x, y, z):
//   r = [ Log(R · Rᵢᵀ) / σ_rot ;  (c − cᵢ) / σ_pos ]        σ_rot in rad, σ_pos in m
//   (Rᵢ, cᵢ) the initial camera from the vision stage. R Rᵢᵀ = cam_from_cam_initial.
// CameraSmoothnessTerm (blocks a, b, c of three consecutive video frames; same order):
//   r = [ (Log(R_c R_bᵀ) − Log(R_b R_aᵀ)) / σ_rot ;  (c_a − 2 c_b + c_c) / σ_pos ]
//   R_b R_aᵀ = cam_b_from_cam_a: a rotation leaves its own axis fixed, so both increments are
//   expressed in camera b's axes and their difference is the rotational second difference.
// Both are autodiff (Create()); rotations near π are handled by core/rotation.h's LogSO3.
#pragma once

#include <Eigen/Core>

#include <ceres/ceres.h>

#include "core/rotation.h"

namespace vipcap {

// c = −Exp(ω)ᵀ t of a cam block.
template <typename T>
Vec3<T> CameraCentreInTraj(const T* cam) {
  const Mat3<T> R = ExpSO3(Vec3<T>(cam[0], cam[1], cam[2]));
  return -(R.transpose() * Vec3<T>(cam[3], cam[4], cam[5]));
}

struct CameraPriorTerm {
  // initial_cam: the 6 values (ω, t) of the initial camera.
  CameraPriorTerm(const double* initial_cam, double sigma_rot_rad, double sigma_pos_m)
      : initial_rotation_t(ExpSO3(Eigen::Vector3d(initial_cam[0], initial_cam[1], initial_cam[2]))
                               .transpose()),
        initial_centre(CameraCentreInTraj(initial_cam)),
        inv_sigma_rot(1.0 / sigma_rot_rad), inv_sigma_pos(1.0 / sigma_pos_m) {}
  Eigen::Matrix3d initial_rotation_t;  // Rᵢᵀ
  Eigen::Vector3d initial_centre;      // cᵢ (m, traj)
  double inv_sigma_rot, inv_sigma_pos;

  template <typename T>
  bool operator()(const T* cam, T* residual) const {
    const Mat3<T> R = ExpSO3(Vec3<T>(cam[0], cam[1], cam[2]));
    const Vec3<T> r_rot = LogSO3(Mat3<T>(R * initial_rotation_t.cast<T>()));
    const Vec3<T> c = -(R.transpose() * Vec3<T>(cam[3], cam[4], cam[5]));
    for (int i = 0; i < 3; ++i) {
      residual[i] = inv_sigma_rot * r_rot[i];
      residual[3 + i] = inv_sigma_pos * (c[i] - initial_centre[i]);
    }
    return true;
  }
  static ceres::CostFunction* Create(const double* initial_cam, double sigma_rot_rad,
                                     double sigma_pos_m) {
    return new ceres::AutoDiffCostFunction<CameraPriorTerm, 6, 6>(
        new CameraPriorTerm(initial_cam, sigma_rot_rad, sigma_pos_m));
  }
  // From cam_from_traj as a rotation matrix and translation.
  static ceres::CostFunction* Create(const Eigen::Matrix3d& cam_from_traj_rotation,
                                     const Eigen::Vector3d& cam_from_traj_translation,
                                     double sigma_rot_rad, double sigma_pos_m) {
    const Eigen::Vector3d omega = LogSO3(cam_from_traj_rotation);
    const double cam[6] = {omega[0], omega[1], omega[2], cam_from_traj_translation[0],
                           cam_from_traj_translation[1], cam_from_traj_translation[2]};
    return Create(cam, sigma_rot_rad, sigma_pos_m);
  }
};

struct CameraSmoothnessTerm {
  CameraSmoothnessTerm(double sigma_rot_rad, double sigma_pos_m)
      : inv_sigma_rot(1.0 / sigma_rot_rad), inv_sigma_pos(1.0 / sigma_pos_m) {}
  double inv_sigma_rot, inv_sigma_pos;

  template <typename T>
  bool operator()(const T* cam_a, const T* cam_b, const T* cam_c, T* residual) const {
    const Mat3<T> Ra = ExpSO3(Vec3<T>(cam_a[0], cam_a[1], cam_a[2]));
    const Mat3<T> Rb = ExpSO3(Vec3<T>(cam_b[0], cam_b[1], cam_b[2]));
    const Mat3<T> Rc = ExpSO3(Vec3<T>(cam_c[0], cam_c[1], cam_c[2]));
    const Vec3<T> d_ab = LogSO3(Mat3<T>(Rb * Ra.transpose()));
    const Vec3<T> d_bc = LogSO3(Mat3<T>(Rc * Rb.transpose()));
    const Vec3<T> ca = -(Ra.transpose() * Vec3<T>(cam_a[3], cam_a[4], cam_a[5]));
    const Vec3<T> cb = -(Rb.transpose() * Vec3<T>(cam_b[3], cam_b[4], cam_b[5]));
    const Vec3<T> cc = -(Rc.transpose() * Vec3<T>(cam_c[3], cam_c[4], cam_c[5]));
    for (int i = 0; i < 3; ++i) {
      residual[i] = inv_sigma_rot * (d_bc[i] - d_ab[i]);
      residual[3 + i] = inv_sigma_pos * (ca[i] - 2.0 * cb[i] + cc[i]);
    }
    return true;
  }
  static ceres::CostFunction* Create(double sigma_rot_rad, double sigma_pos_m) {
    return new ceres::AutoDiffCostFunction<CameraSmoothnessTerm, 6, 6, 6, 6>(
        new CameraSmoothnessTerm(sigma_rot_rad, sigma_pos_m));
  }
};

}  // namespace vipcap
