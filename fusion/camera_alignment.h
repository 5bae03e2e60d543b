// Initial link between the camera trajectory and the IMU world F^G, from the IMU-only (SIP)
// bodies seen in the 2D detections (docs/fusion.md, "Initialisation").
//
// The vision stage gives cam_from_traj per video frame in its own frame F^T: the board's frame
// (AprilTag: metric, but gravity and heading relative to F^G unknown on a real capture), or
// COLMAP's gauge (unknown scale too). The fusion models
//
//   x_in_traj = s · R_a · x_in_world + u        (traj_from_world, a Similarity3),
//
// and needs a start for (s, R_a, u) and for each wearer's root translation, which SIP knows only
// up to drift and an arbitrary origin (frame 0 at 0). Everything here is closed form:
//
//  1. Rotation (unless given): for up to max_frames sampled (person, frame) observations, the
//     body's joints relative to its pelvis (SIP, F^G) and the undistorted detections give a
//     DLT camera [R_cb | p] (≥ 6 confident joints, normalised coordinates), R_cb projected on
//     SO(3); each gives a candidate R_a = R_cᵀ R_cb. The candidate with most others within
//     rotation_inlier_deg wins; R_a is the chordal mean of its inliers.
//  2. Root position in the camera per observation, linear in p_cam (3 unknowns) once the
//     rotation camera_from_world = R_c R_a is known: each joint j with normalised detection
//     (a, b) gives (e_x − a e_z)ᵀ (R d_j + p) = 0 and (e_y − b e_z)ᵀ (R d_j + p) = 0,
//     d_j = c_j − c_0, weighted by confidence.
//  3. Scale and origin: u = 0 fixes the gauge of the world origin (F^G's origin becomes F^T's);
//     with the metric camera coordinates p_cam = R_c R_a X + (R_c u + t_c) / s, the pelvis
//     X(f) = c_0^SIP(f) + Δ_p and λ = 1/s solve the linear least squares
//         R_a Δ_p + λ R_cᵀ t_c = R_cᵀ p_cam − R_a c_0^SIP       (λ fixed at 1 when metric),
//     with two rounds of Huber reweighting.
//  4. Per observation, the pelvis offset X(f) − c_0^SIP(f) with λ fixed, median-filtered over
//     ±smooth_window_s, interpolated over frames without an observation, then averaged over the
//     same window (a smooth start: no acceleration spikes for the inertial terms): each wearer's
//     translation start for the joint solve (the SIP drift is removed frame by frame).
//
// With world_from_traj known (a synthetic capture whose board lives in F^G, or a trajectory
// already expressed in F^G: CameraTrajectory "reference") steps 1 and 3 are skipped (s = 1,
// R_a = I, u = 0) and only the offsets are estimated.
#pragma once

#include <Eigen/Core>
#include <string>
#include <vector>

#include "core/similarity.h"

namespace vipcap {

inline constexpr int kAlignmentJoints = 24;
using JointMatrix24 = Eigen::Matrix<double, kAlignmentJoints, 3>;

// One wearer at one video frame: the IMU-only joints and the associated detection.
struct AlignmentObservation {
  int person = 0;
  int video_frame = 0;
  JointMatrix24 joints_in_world = JointMatrix24::Zero();  // SIP, F^G (m); row 0 the pelvis
  JointMatrix24 keypoints = JointMatrix24::Zero();        // x px, y px, confidence (SMPL order)
};

struct CameraAlignmentOptions {
  double min_confidence = 0.2;      // keypoints below are ignored, in [0, 1)
  int min_joints = 6;               // confident joints an observation needs (DLT: ≥ 6)
  int max_frames = 80;              // observations sampled for the rotation (evenly), ≥ 1
  double rotation_inlier_deg = 15;  // candidate agreement radius (deg), > 0
  double huber_m = 0.3;             // step 3 reweighting scale (m), > 0
  double smooth_window_s = 0.5;     // step 4 half window (s), ≥ 0
  bool Check(std::string* problem = nullptr) const;
};

struct CameraAlignment {
  bool ok = false;
  std::string reason;                                   // why not ok
  Similarity3 traj_from_world;                          // (s, R_a, u)
  // Per person, per video frame: pelvis offset X − c_0^SIP (m, F^G) to add to the SIP
  // translation; every frame filled (interpolated / held) when the person has any observation.
  std::vector<std::vector<Eigen::Vector3d>> person_offset;
  std::vector<int> person_observations;                 // usable observations per person
  int rotation_candidates = 0, rotation_inliers = 0;    // step 1 (0 when the rotation is given)
  double rotation_spread_deg = 0.0;                     // RMS angle of the inliers to the mean
  double position_rms_m = 0.0;                          // step 3 residual RMS (m)
  std::string BriefReport() const;
};

// cam_from_traj: per video frame (N); valid: N. camera_matrix K, distortion OpenCV (k1, k2, p1,
// p2, k3). estimate_rotation / estimate_scale: see the header comment (both false = world_from_
// traj known). video_rate_hz for the smoothing window.
CameraAlignment AlignCameraToBodies(const std::vector<AlignmentObservation>& observations,
                                    int num_persons,
                                    const std::vector<Eigen::Matrix4d>& cam_from_traj,
                                    const std::vector<bool>& valid,
                                    const Eigen::Matrix3d& camera_matrix,
                                    const Eigen::Matrix<double, 5, 1>& distortion,
                                    bool estimate_rotation, bool estimate_scale,
                                    double video_rate_hz, const CameraAlignmentOptions& options);

// Step 2 for one observation: the pelvis position in the camera (metric) given the camera_from_
// world rotation, from the detection's confident joints (≥ min_joints); false when too few or
// degenerate. rms (optional): the RMS reprojection error of those joints, in pixels.
bool PelvisInCamera(const AlignmentObservation& observation, const Eigen::Matrix3d& camera_matrix,
                    const Eigen::Matrix<double, 5, 1>& distortion, double min_confidence,
                    int min_joints, const Eigen::Matrix3d& cam_from_world,
                    Eigen::Vector3d* pelvis_in_cam, double* rms_px = nullptr);

// Normalised, undistorted coordinates of a pixel (OpenCV's model inverted by fixed-point
// iteration, 20 rounds): what K⁻¹ gives for zero distortion.
Eigen::Vector2d UndistortPixel(const Eigen::Vector2d& pixel, const Eigen::Matrix3d& camera_matrix,
                               const Eigen::Matrix<double, 5, 1>& distortion);

// DLT pose from ≥ 6 non-coplanar points: cam_from_points rotation (SO(3)) and translation, from
// normalised coordinates. False when degenerate (rank, or points behind the camera).
bool DltPose(const std::vector<Eigen::Vector3d>& points, const std::vector<Eigen::Vector2d>& normalised,
             const std::vector<double>& weights, Eigen::Matrix3d* rotation,
             Eigen::Vector3d* translation);

}  // namespace vipcap
