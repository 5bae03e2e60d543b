// Smoothing of a per-frame camera trajectory (AprilTag board poses are estimated frame by frame:
// their noise is independent from frame to frame, a hand-held camera's motion is not).
//
// Per video frame f the camera body pose world_from_camera = (R_f, c_f) is estimated as
//   R_f = R̂_f Exp(ω_f),  c_f = ĉ_f + u_f            (R̂, ĉ: the measured pose, or for an invalid
//                                                      frame the interpolated one)
// minimising, over the (ω_f, u_f) of every frame,
//   Σ_valid f  |ω_f|² / σ_r² + |u_f|² / σ_c²                         measurement prior
//   + Σ_f  |(c_{f−1} − 2 c_f + c_{f+1}) rate²|² / σ_a²                 centre acceleration
//   + Σ_f  |(Log(R_fᵀ R_{f+1}) − Log(R_{f−1}ᵀ R_f)) rate²|² / σ_α²     angular acceleration
// (a smoothing spline: it removes the frame-to-frame noise and keeps motion whose acceleration
// is well inside σ_a, σ_α). Invalid frames get no prior; they follow their neighbours. Ceres,
// sparse normal Cholesky (the problem is banded in time).
#pragma once

#include <string>
#include <vector>

#include <Eigen/Core>

namespace vipcap {

// The camera centre in the world, c = −Rᵀ t, of a cam_from_world pose.
inline Eigen::Vector3d CameraCentre(const Eigen::Matrix4d& cam_from_world) {
  return -cam_from_world.topLeftCorner<3, 3>().transpose() * cam_from_world.topRightCorner<3, 1>();
}
// Its inverse: the cam_from_world pose of a camera with body rotation world_from_camera and
// centre c (m, world).
inline Eigen::Matrix4d CamFromWorldPose(const Eigen::Matrix3d& world_from_camera,
                                        const Eigen::Vector3d& centre) {
  Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
  m.topLeftCorner<3, 3>() = world_from_camera.transpose();
  m.topRightCorner<3, 1>() = -world_from_camera.transpose() * centre;
  return m;
}

// cam_from_world for every frame: invalid frames (no pose) get the pose interpolated between the
// nearest valid frames before and after (camera centre linearly, rotation by slerp), or the
// nearest valid one at the ends; all identity when no frame is valid. For outputs that need a
// camera in every frame (3DPW's cam_poses) and as the smoother's start; the valid flags stay
// what they were.
std::vector<Eigen::Matrix4d> FillInvalidCameraPoses(const std::vector<Eigen::Matrix4d>& cam_from_world,
                                                    const std::vector<bool>& valid);

struct CameraSmoothingOptions {
  bool enabled = true;
  // The measured poses' noise: the AprilTag stage's per-frame error on vipcap's synthetic
  // captures is ~0.5–0.8 cm and ~0.1° RMS (docs/camera-trajectory.md, "Smoothing").
  double position_sigma_m = 0.01;      // σ_c (m), > 0
  double rotation_sigma_deg = 0.15;    // σ_r (deg), > 0
  // The camera's motion: a hand-held camera's centre accelerates by a few m/s² (an operator's
  // walking bob: 2–4 cm at ~2 Hz), its orientation by ~100°/s². Larger: less smoothing.
  double acceleration_sigma_mps2 = 4.0;          // σ_a (m/s²), > 0
  double angular_acceleration_sigma_degps2 = 120.0;  // σ_α (deg/s²), > 0
  int max_iterations = 20;
  bool Check(std::string* problem = nullptr) const;
};

struct CameraSmoothingSummary {
  int frames = 0, valid = 0;
  double position_change_rms_m = 0.0;      // over valid frames: |c_smoothed − c_measured|
  double rotation_change_rms_deg = 0.0;
  std::string BriefReport() const;
};

// cam_from_world per frame (4×4) and valid flags; rate_hz the video rate (> 0). Returns the
// smoothed cam_from_world for every frame (invalid frames: the smoothed interpolation; the
// caller decides whether to use them). Fewer than 3 frames or fewer than 2 valid ones: returned
// unchanged. Throws Error for mismatched sizes or invalid options.
std::vector<Eigen::Matrix4d> SmoothCameraTrajectory(const std::vector<Eigen::Matrix4d>& cam_from_world,
                                                    const std::vector<bool>& valid, double rate_hz,
                                                    const CameraSmoothingOptions& options,
                                                    CameraSmoothingSummary* summary = nullptr);

}  // namespace vipcap
