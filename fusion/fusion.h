// The joint stage of Video Inertial Poser (von Marcard et al., ECCV 2018): every wearer's poses
// and translations at all IMU frames, their IMU heading drift, the camera of every video frame
// and the link of the camera trajectory to the IMU world, optimised at once (docs/fusion.md).
//
//   E = Σ_p [ E_ori(θ_p, δ_p) + E_acc(θ_p, trans_p, δ_p) + E_prior(θ_p) + E_smooth(trans_p) ]   SIP's terms
//     + Σ_p Σ_f Σ_j ρ(|r_2D(p, f, j)|²)        reprojection of SMPL joint j into the detection
//                                              associated to p at video frame f (Huber ρ)
//     + Σ_p Σ_s [ E_drift-smooth(δ_ps) + E_drift-prior(δ_ps) ]   heading drift, per frame
//     + Σ_f E_camera-prior(cam_f)              the vision stage's pose as a prior
//
// One state: BodySequence per person (the same arrays SIP solves), HeadingDrift per person
// (inertial/heading_drift.h), a 6-block (ω, t) per video frame: x_in_cam = Exp(ω) x_in_traj + t,
// and one 7-block (log s, φ, u): x_in_traj = s Exp(φ) x_in_world + u (fusion/reprojection_cost.h).
// The orientation, acceleration, prior and smoothness costs are SIP's own (inertial/sip_terms.h,
// added by inertial/sip.h's builders), the orientation and acceleration ones with the heading
// correction Ry(δ_s(t)).
//
// What the camera link leaves free (CameraLink):
//   kWorld       the trajectory is in F^G already (a synthetic board in F^G, a reference
//                trajectory): the 7-block is constant identity;
//   kRigid       metric (AprilTag board of a real capture): rotation φ free; s = 1; u = 0 fixes
//                the origin gauge (F^G's origin is arbitrary: IMUs have no position);
//   kSimilarity  COLMAP without a board: s and φ free, u = 0.
// The heading prior (σ = heading_prior_deg) fixes the remaining gauge: a rotation of the world
// about gravity that every heading offset could absorb.
//
// Stages (SolveFusion):
//   1. start: each person's SIP state (poses and translations) and zero heading drift
//      (video-only fitting: VideoOnlyStart instead);
//   2. AlignCameraToBodies (fusion/camera_alignment.h): traj_from_world and each wearer's
//      translation offset per frame from the detections (skipped on a warm start:
//      FusionCamera::traj_from_world);
//   3. one Levenberg–Marquardt solve over everything: BandedLm (inertial/banded_lm.h; the
//      persons' frames, with their heading values, as chains, the 7-block as border) or Ceres'
//      SPARSE_NORMAL_CHOLESKY (time-major order) when refined cameras couple more.
// Frames with no detection keep only the IMU terms; a person with no detection at all keeps SIP's
// translation gauge (frame 0 held).
#pragma once

#include <Eigen/Core>
#include <optional>
#include <string>
#include <vector>

#include "core/similarity.h"
#include "fusion/camera_alignment.h"
#include "fusion/camera_model.h"
#include "fusion/uncertainty.h"
#include "fusion/video_start.h"
#include "inertial/body_sequence.h"
#include "inertial/heading_drift.h"
#include "inertial/pose_prior.h"
#include "inertial/sip.h"

namespace vipcap {

enum class CameraLink { kWorld, kRigid, kSimilarity };
const char* CameraLinkName(CameraLink link);  // "world" / "rigid" / "similarity"

// One wearer.
struct FusionPerson {
  std::string id;
  const BodySetup* setup = nullptr;   // tracking sensors, shape
  SipMeasurements measurements;       // calibrated, at the state rate (M frames)
  BodySequence initial;               // SIP's solution (M frames)
  std::vector<int> state_frame;       // per video frame: state frame at that time (−1: none)
  std::vector<JointMatrix24> keypoints;  // per video frame: the associated detection in SMPL
                                         // joint order (x px, y px, conf); conf 0 = none
  // Surface keypoints (nose, eyes, ears, heels, small toes; body/surface_keypoints.h): the K
  // vertices observed, and per video frame their detections (K × 3: x px, y px, conf; conf 0 =
  // none), or empty (no frame has one). Each is reprojected as a point fixed in its vertex's
  // dominant joint frame at the setup's shape: c_j + Rw_j (v(β) − J_j(β)); that joint must be
  // active for the point to turn it (the head for the face).
  std::vector<int> surface_vertices;
  std::vector<Eigen::Matrix<double, Eigen::Dynamic, 3>> surface_keypoints;
  // The keypoint model (fusion/keypoint_offsets.h): per joint (kAlignmentJoints) the offset of the
  // detector's keypoint in the joint's frame, c_j + Rw_j o_j; empty = every keypoint at its joint.
  std::vector<Eigen::Vector3d> keypoint_offsets;
};

struct FusionCamera {
  CameraModel camera;                          // K, distortion, image size
  std::vector<Eigen::Matrix4d> cam_from_traj;  // per video frame (N)
  std::vector<bool> valid;                     // per video frame
  CameraLink link = CameraLink::kRigid;
  double video_rate_hz = 30.0;                 // Hz
  // Warm start: a previous solve's traj_from_world, with FusionPerson::initial that solve's
  // states. Stage 2 (the alignment and its translation offsets) is then skipped.
  std::optional<Similarity3> traj_from_world;
};

struct FusionOptions {
  // -- SIP's terms (same meaning and defaults as SipOptions)
  double orientation_sigma_deg = 1.5;     // deg
  double acceleration_sigma_mps2 = 0.5;   // m/s²
  double prior_weight = 0.1;              // multiplies the prior's squared Mahalanobis distance
  double limit_sigma_rad = 1.0;           // rad (a soft hinge: see SipOptions)
  double velocity_sigma_mps = 5.0;        // translation smoothness (m/s)
  // Joint angular-acceleration prior (rad/s², PoseAccelerationTerm on every active joint); ≤ 0:
  // none (SIP has none). 200: CMU bench 19.6 / 15.6 → 18.8 / 15.1 mm, jitter 460 → 204 m/s³
  // (the reference's 190); docs/fusion.md, "Status".
  double pose_acceleration_sigma_radps2 = 200.0;
  // -- Video
  double reprojection_sigma_px = 4.0;     // detection noise std (px) at confidence 1
  double reprojection_huber = 2.0;        // Huber threshold in σ units (> 0): outlier detections
  double min_keypoint_confidence = 0.2;   // keypoints below are not used, in [0, 1)
  // -- Heading drift δ_s(t): one value per sensor and state frame, a block of that frame (so
  // the banded solver keeps its band), with a curvature prior: the second difference of δ over
  // heading_smoothness_interval_s (h) has std heading_smoothness_deg — per frame (Δ = 1/rate)
  // σ (Δ/h)^{3/2}, the same ∫δ''² energy as knots every h seconds — and a weak prior around 0,
  // heading_prior_deg per h seconds (per frame σ_p √(h/Δ)).
  // On by default since 2026-12-23 for the "observed" sensors (below): neutral on realistic
  // takes (CMU bench 18.4 / 14.6 either way, demo 32.8 → 32.7 mm), better on harsh ones
  // (0.2–0.4 mm on five harsh 8–20 s walks); docs/fusion.md, "Status".
  bool estimate_heading_drift = true;
  double heading_smoothness_interval_s = 2.0;  // h (s), > 0
  double heading_smoothness_deg = 1.0;    // std of δ's second difference over h (deg)
  double heading_prior_deg = 30.0;        // std of δ around 0 (deg), per h: the gauge
  // Hold each sensor's δ at frame 0 at 0: the calibration (SIP's, at the start of the take)
  // defines the headings there, so drift is measured from it. Without the anchor a constant
  // offset per sensor is nearly free (measured: −42..−25° where the truth was −16..4°).
  bool heading_anchor_first_knot = true;
  // One drift per person (every sensor turned alike: a disturbed magnetic field around the whole
  // body) instead of one per sensor.
  bool heading_per_person = false;
  // Sensors whose drift is estimated (per-sensor drift only); the others keep δ = 0:
  //   "observed": those whose heading the video observes — at least two detected points (joint
  //     keypoints, surface keypoints) move when the sensor's bone turns about the vertical, each
  //     detected in ≥ heading_min_detected_fraction of the wearer's frames with detections; not
  //     a sensor on the root (pelvis): its heading is the whole body's, which the solve trades
  //     against the hips' twist (measured: 12° where the truth was 1.6°). With BODY_25 and the
  //     default foot points: shins, thighs, upper arms and spine; not a forearm's wrist sensor
  //     (only the wrist keypoint lies below it: a hanging forearm's heading is its twist), the
  //     head (unless the face points are on) nor the back sensor on the pelvis. Estimating an
  //     unobserved heading lets its knots absorb the prior's pull instead of drift (measured:
  //     wrist knots at −42° where the truth was −7..3°);
  //   "all": every sensor;
  //   else a comma-separated list of sensor names.
  std::string heading_sensors = "observed";
  double heading_min_detected_fraction = 0.2;  // in [0, 1], for "observed"
  // -- Camera
  // Off by default: on the demo capture refining moved the AprilTag cameras away from the
  // truth (1.5 cm / 0.2° → 4 cm / 2°) without improving the bodies (docs/fusion.md, "Status").
  bool refine_camera = false;             // camera poses are parameters (else held)
  double camera_rotation_sigma_deg = 0.5; // prior std around the vision estimate (deg)
  double camera_position_sigma_m = 0.03;  // prior std of the centre (m; COLMAP: scaled by s)
  // -- Video-only fitting (the baseline of docs/fusion.md): false drops the orientation and
  // acceleration terms and starts from VideoOnlyStart (fusion/video_start.h) instead of SIP;
  // needs the trajectory in F^G (link world). Heading drift is then meaningless (ignored).
  bool use_imu = true;
  VideoStartOptions video_start;          // the video-only start
  // -- Uncertainty (fusion/uncertainty.h): Gauss–Newton (JᵀJ)⁻¹ at the solution propagated to
  // the joint positions, at the state frames the video frames map to (~1 s per person per 30 s).
  bool estimate_uncertainty = true;
  JointUncertaintyOptions uncertainty;    // algorithm, rank tolerance
  // -- Solver
  // Joint rotations step multiplicatively, θ ← Log(Exp(θ) Exp(δ)) (inertial/rotation_manifold.h).
  // Off by default: measured mixed (CMU bench, docs/fusion.md "Status": better at 100 iterations,
  // worse at 30 with soft joint limits).
  bool multiplicative_rotation_steps = false;
  // kBanded: inertial/banded_lm.h (the frames' block-banded normal equations, ~5× faster than
  // CHOLMOD here); it needs the persons to be coupled only through the 7-block, so with
  // refined cameras the solve falls back to kCeres (SPARSE_NORMAL_CHOLESKY). Heading drift
  // (one value per frame, in the frame's block) keeps the band.
  SipSolver solver = SipSolver::kBanded;
  int iterations = 30;                    // LM iterations
  int num_threads = 2;
  bool verbose = false;                   // Ceres' per-iteration log on stderr
  CameraAlignmentOptions alignment;       // stage 2
  bool Check(std::string* problem = nullptr) const;
};

struct FusionPersonStats {
  std::string id;
  int reprojection_terms = 0;        // (frame, joint) residuals
  int frames_with_detection = 0;     // video frames with ≥ 1 term
  double reprojection_rms_px_initial = 0.0;  // over the terms, at the start of stage 3 (px)
  double reprojection_rms_px = 0.0;          // at the solution (px)
  double reprojection_inlier_rms_px = 0.0;   // terms within the Huber threshold (px)
  double orientation_rms_deg = 0.0;          // with the estimated heading correction
  double heading_drift_max_deg = 0.0;        // max |δ| over sensors and knots
  std::vector<std::string> heading_sensors;  // the sensors whose drift was estimated
};

struct FusionSummary {
  CameraAlignment alignment;
  int iterations = 0;
  double initial_cost = 0.0, final_cost = 0.0;
  double setup_s = 0.0, solve_s = 0.0;
  // Ceres' split of solve_s (s): residuals, Jacobians (incl. the kinematics callback), linear solves.
  double residual_s = 0.0, jacobian_s = 0.0, linear_solver_s = 0.0;
  std::string termination;
  std::string solver;                // "banded" or "ceres" (what ran: see FusionOptions::solver)
  int num_parameters = 0, num_residuals = 0;
  double camera_rotation_change_rms_deg = 0.0;  // refined vs vision estimate
  double camera_position_change_rms_m = 0.0;    // (metric)
  std::vector<FusionPersonStats> persons;
  JointUncertaintySummary uncertainty;
  std::string uncertainty_error;                // why it is missing (empty: computed or off)
  std::string BriefReport() const;
  std::string FullReport() const;
};

struct FusionOutput {
  std::vector<BodySequence> states;             // per person, M frames
  std::vector<HeadingDrift> heading;            // per person
  std::vector<Eigen::Matrix4d> cam_from_traj;   // refined, per video frame
  Similarity3 traj_from_world;
  std::vector<Eigen::Matrix4d> cam_from_world;  // metric, per video frame (F^G to camera)
  // Per person, per video frame: joint position std (m, F^G; rows SMPL joints, columns x y z)
  // at the frame's state frame; NaN where the frame has no state frame. Empty when not
  // estimated (options, or summary.uncertainty_error). Held (inactive) joints contribute no
  // variance: a hand at the prior mean shows only its ancestors' uncertainty.
  std::vector<std::vector<JointMatrix24>> joint_std_m;
  FusionSummary summary;
};

// Throws Error for invalid options/inputs (programmer errors) and when the alignment fails
// (its reason in the message). Progress "[fusion] ..." on stderr unless quiet.
FusionOutput SolveFusion(const std::vector<FusionPerson>& persons, const FusionCamera& camera,
                         const PosePrior& prior, const FusionOptions& options, bool quiet = true);

// cam_from_world (metric) of one frame: [R_c R_a | (R_c u + t_c) / s].
Eigen::Matrix4d MetricCamFromWorld(const Eigen::Matrix4d& cam_from_traj,
                                   const Similarity3& traj_from_world);

}  // namespace vipcap
