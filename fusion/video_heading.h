// Each IMU's heading about gravity from the video, before any IMU-only solve: what a T-pose (or
// any declared still pose) cannot give (docs/calibration.md, "One pose cannot give the
// heading"), the camera does — it sees the limbs' directions while the IMUs report their
// rotations since the pose. VIP (von Marcard et al., ECCV 2018) estimates the headings jointly
// with the poses; vipcap finds them first from the 2D limb directions, so that SIP, the
// association and the fusion start from calibrated sensors, and the fusion's heading-drift
// terms refine what remains (docs/calibration.md, "Heading from the video").
//
// Model, for sensor s on bone j, with ψ_s its inertial frame's heading in the camera's world
// F^G and φ the person's facing during the calibration pose P (θ = P with the root turned by
// Ry(φ)):
//   global_from_bone_j(t) = Ry(ψ_s) · Δ_s(t) · Ry(φ − ψ_s) · R_j(P)
//   Δ_s(t) = C · Q_s(t) · Q̄_sᵀ · Cᵀ     (the sensor's rotation since the pose, C = YUpFromZUp)
// because G_s = C Rz(ψ_s) = Ry(ψ_s) C and bone_from_sensor_s = R_j(P_φ)ᵀ G_s Q̄_s (calibration.h).
// A limb j → c (c a child of j, or a pair of j's children) points along global_from_bone_j · o,
// o its rest offset. Its image direction at normalised image point m = K⁻¹ (u, v, 1) of the
// detected limb's midpoint is (fx (d_x − m_x d_z), fy (d_y − m_y d_z)) with d = R_cw · direction:
// independent of the depth, so no translation is needed.
//
// Cost over the frames f of one tracklet: Σ w · ρ(∠(predicted, detected)) (Cauchy ρ, w the
// keypoints' lower confidence) + a weak anatomical prior Σ ρ(yaw_s − yaw_root) for bones that
// face where the pelvis faces on average (shins, head): the only evidence for a bone no
// detected limb moves with (the head in BODY_25's SMPL-joint keypoints), and what breaks the
// mirror ambiguity of a limb seen from a camera that does not move around it.
// Search: a grid over (ψ_root, φ) with each other sensor's best ψ on its own grid, then a
// pattern search over every angle on all frames. "shared": one ψ for all sensors, then each
// sensor's own refinement pulled to it by shared_spread_deg.
#pragma once

#include <Eigen/Core>
#include <string>
#include <vector>

#include "body/body_model.h"

namespace vipcap {

// A limb whose 2D direction the detections show and that turns with one sensor's bone.
struct HeadingLimb {
  int from = -1, to = -1;                        // SMPL joints (rows of the detections)
  Eigen::Vector3d offset = Eigen::Vector3d::Zero();  // rest offset J_to − J_from, bone frame (m)
};

struct HeadingSensor {
  std::string name;
  int bone = -1;                            // SMPL joint
  std::vector<HeadingLimb> limbs;           // may be empty (then only the prior decides)
  double yaw_prior_deg = 0.0;               // std of the bone's yaw about the root's; 0 = none
  Eigen::Matrix3d bone_in_pose = Eigen::Matrix3d::Identity();  // R_j(P), facing +z
  std::vector<Eigen::Matrix3d> delta;       // per video frame: Δ_s(t_f)
  std::vector<bool> valid;                  // per video frame
};

// One video frame as the fit sees it (from a tracklet, or a wearer's associated detections).
struct HeadingFrame {
  bool valid = false;                       // a camera and a detection
  Eigen::Matrix3d cam_from_world = Eigen::Matrix3d::Identity();  // rotation R_cw
  Eigen::Matrix<double, kSmplNumJoints, 3> keypoints =
      Eigen::Matrix<double, kSmplNumJoints, 3>::Zero();  // SMPL-joint order: x px, y px, c
};

struct VideoHeadingOptions {
  bool shared = false;              // one heading for every sensor (magnetometer-synced IMUs)
  // "shared": each sensor's heading may deviate from the shared one by this std (deg; the
  // magnetometer sync of a suit holds a few degrees). After the shared fit, every sensor is
  // refined alone from there and its estimate combined with N(shared, spread²) by their
  // variances; 0 = exactly one heading.
  double shared_spread_deg = 3.0;
  int grid_steps = 24;              // grid over each angle before refinement (15°), ≥ 4
  int grid_max_frames = 60;         // frames the grid stage evaluates (evenly spread), ≥ 5
  double refine_tolerance_deg = 0.02;  // pattern search stops below this step (deg), > 0
  double robust_scale_deg = 15.0;   // Cauchy scale of the 2D direction residual (deg), > 0
  double prior_weight = 0.5;        // of one frame's yaw prior against one limb observation, ≥ 0
  double min_confidence = 0.3;      // keypoints below are not evidence, in [0, 1)
  double min_limb_px = 12.0;        // detected limbs shorter than this are skipped (px)
  double min_foreshortening = 0.2;  // skip where |projected direction| / f < this (a limb
                                    // pointing at the camera has no stable image direction)
  double correlation_time_s = 0.5;  // frames this close are one sample for the std (s), ≥ 0
  bool Check(std::string* problem = nullptr) const;
};

struct VideoHeadingResult {
  double facing_rad = 0.0;               // φ
  std::vector<double> heading_rad;       // ψ_s per sensor, in (−π, π]
  double shared_heading_rad = 0.0;       // "shared": the one heading before each sensor's
                                         // refinement (the spread's centre)
  std::vector<double> heading_std_deg;   // Gauss–Newton std with the correlation inflation
  std::vector<double> rms_deg;           // per sensor RMS 2D angle residual (|r| < 3 scales)
  std::vector<int> observations;         // limb observations per sensor
  double mean_cost = 0.0;                // total cost / observations (choosing a tracklet)
  int num_observations = 0;
  int num_frames = 0;                    // frames with at least one observation
};

// The rest offsets and the limbs of each sensor's bone: its children among the detected joints
// (the pelvis: the hip line), from the model's rest joints with `betas`.
std::vector<HeadingLimb> HeadingLimbsOfBone(const BodyModel& model, const Eigen::VectorXd& betas,
                                            int bone);
// Bones whose rotations since the pose show their sensor's heading in the limb directions: the
// forearms (elbows) and shins (knees) swing about horizontal axes. The pelvis and the head turn
// mostly about the vertical, where a heading does not show (the heading stage takes theirs from
// the accelerations).
bool HeadingShowsInLimbs(int bone);
// The yaw prior the fit gives a bone by default: shins/thighs 30°, head/neck 40°, else none.
double DefaultYawPriorDeg(int bone);

// `root` indexes the pelvis sensor in `sensors` (−1: none; then no yaw prior). Frames and every
// sensor's delta/valid have the same length. Error for inconsistent input or options.
VideoHeadingResult FitVideoHeadings(const std::vector<HeadingSensor>& sensors, int root,
                                    const Eigen::Matrix3d& camera_matrix,
                                    const std::vector<HeadingFrame>& frames, double video_rate_hz,
                                    const VideoHeadingOptions& options);

}  // namespace vipcap
