// Evaluation metrics: the 3DPW protocol exactly as its public evaluation code computes it, SIP's
// inertial-tracking metrics, jitter, and camera trajectory error. docs/evaluation.md says what
// the reference code does (with citations) and where this file had to choose.
//
// Inputs are plain arrays (this layer does not know how results are stored). Units in: metres,
// rotation matrices, frames per second. Units out are the ones the papers report, and every
// name carries its unit: mm and % and a [0, 1] AUC for 3DPW, degrees and cm for SIP, m/s^3 for
// jitter, m and degrees for the camera.
//
// Frames. The 3DPW protocol compares joints and global orientations in the CAMERA frame of each
// image (the reference code moves its ground truth there with cam_poses); root alignment removes
// translation only, so MPJPE, PCK, AUC and MPJAE depend on the frame's rotation. Put prediction
// and reference in the same frame first (TransformPoseSequence does the per-frame change).
//
// Masking (tier 3 of core/error.h: data quality is masked, never fatal). A frame is USED when
// both `valid` masks allow it and every array the prediction and the reference provide for it
// is finite. Masked frames are not looked at (3DPW allows any dummy there). A non-finite value
// in an unmasked frame excludes that frame from every metric and is COUNTED in FrameCounts;
// the table prints it as a warning, so it is never silently included nor silently dropped.
// Shape mismatches are programmer errors (VIPCAP_CHECK): readers validate files before this.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <array>
#include <limits>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "body/body_model.h"  // RowMatrixX3d, kSmplNumJoints
#include "core/similarity.h"

namespace vipcap {

// "Not computable": metrics default to NaN (written as null in JSON, n/a in the table).
inline constexpr double kMetricNaN = std::numeric_limits<double>::quiet_NaN();

// Per-frame arrays: [frame] -> (items x 3) points, or [frame][item] -> rotation.
using PointSequence = std::vector<RowMatrixX3d>;
using RotationSequence = std::vector<std::vector<Eigen::Matrix3d>>;

// ---- Protocol constants (3DPW evaluate.py) -------------------------------------------------
// SMPL_MAJOR_JOINTS, the PCK/AUC joints: hips, knees, ankles, shoulders, elbows, wrists.
const std::vector<int>& Pw3dPckJoints();      // {1, 2, 4, 5, 7, 8, 16, 17, 18, 19, 20, 21}
// SMPL_OR_JOINTS, the 9 MPJAE parts: root, upper legs (hips), lower legs (knees), upper arms
// (shoulders), lower arms (elbows); a part's orientation is its joint's global rotation.
const std::vector<int>& Pw3dOrientationJoints();  // {0, 1, 2, 4, 5, 16, 17, 18, 19}
// SIP's held-out validation segments (upper legs and upper arms, where TNT15's 4 validation
// IMUs sit); the joints whose global rotation orients them, as TransPose's "SIP error" uses.
const std::vector<int>& SipValidationJoints();    // {1, 2, 16, 17}

// The 3DPW frame mask of one person (check_valid_inds): frame f is evaluated iff
// campose_valid[f] and the 2D pose of row f is not all zeros (3DPW zeroes frames where fewer
// than 6 keypoints were detected). poses2d: one row per frame, any layout (e.g. 18 x 3 flat).
std::vector<bool> Pw3dValidFrames(const std::vector<bool>& campose_valid,
                                  const Eigen::MatrixXd& poses2d);

// ---- Geometry primitives -------------------------------------------------------------------
// Similarity3 (y = scale · rotation · x + translation) is core/similarity.h's.
// Each row of `points` mapped.
RowMatrixX3d ApplySimilarity(const Similarity3& s, const RowMatrixX3d& points);

// Least-squares similarity target ~ s R source + t (Umeyama 1991; the same algebra as 3DPW's
// compute_similarity_transform and Eigen::umeyama): R from the SVD of the cross-covariance with
// det(R) = +1 enforced (a mirrored prediction is NOT fitted by a reflection), s = tr(R K) /
// |centred source|^2, or s = 1 when !estimate_scale. Degenerate source (all points equal): like
// the reference code, s = 0, R = I, t = centroid(target), i.e. every point goes to the target
// centroid. Needs >= 1 row, equal row counts, finite values.
Similarity3 AlignSimilarity(const RowMatrixX3d& source, const RowMatrixX3d& target,
                            bool estimate_scale = true);

// Geodesic angle (radians, [0, pi]) between two rotations: |log(a b^T)|. The relative matrix is
// projected onto SO(3) first, as cv2.Rodrigues (used by 3DPW's joint_angle_error) does.
double GeodesicAngle(const Eigen::Matrix3d& a, const Eigen::Matrix3d& b);

// ---- Pose sequences ------------------------------------------------------------------------
// One person over N frames, all in one frame of reference ("eval frame"; camera for 3DPW).
struct PoseSequence {
  PointSequence joints;             // N x (J x 3): joint_in_eval (m); J = 24 SMPL joints
  RotationSequence orientations;    // N x J: eval_from_joint global rotations; empty if none
  PointSequence site_positions;     // N x (S x 3): validation sensor sites (m); empty if none
  RotationSequence site_orientations;  // N x S: eval_from_sensor; empty if none
  std::vector<bool> valid;          // N; empty = every frame valid

  int num_frames() const { return static_cast<int>(joints.size()); }
  int num_joints() const { return joints.empty() ? 0 : static_cast<int>(joints[0].rows()); }
  bool has_orientations() const { return !orientations.empty(); }
  bool has_site_positions() const { return !site_positions.empty(); }
  bool has_site_orientations() const { return !site_orientations.empty(); }
  // Throws vipcap::Error (VIPCAP_CHECK) naming the array whose shape is inconsistent.
  void CheckShapes() const;
};

// target = target_from_source[f] applied to frame f: points p -> R p + t, rotations Q -> R Q
// (e.g. camera_from_world for 3DPW). Needs one transform per frame. Masks are kept.
PoseSequence TransformPoseSequence(const PoseSequence& sequence,
                                   const std::vector<Eigen::Isometry3d>& target_from_source);

// How the frames of one comparison were used: total = masked + nonfinite_prediction +
// nonfinite_reference + used (each unmasked frame is counted once, prediction checked first).
struct FrameCounts {
  int total = 0;
  int masked = 0;                // valid = false in the prediction or the reference
  int nonfinite_prediction = 0;  // unmasked, NaN/inf in the prediction: excluded, reported
  int nonfinite_reference = 0;   // unmasked, prediction finite, NaN/inf in the reference
  int used = 0;

  FrameCounts& operator+=(const FrameCounts& other);
};

// Indices of the used frames of (prediction, reference); counts into *counts if given.
// Checks that both have the same number of frames and joints (VIPCAP_CHECK).
std::vector<int> UsedFrames(const PoseSequence& prediction, const PoseSequence& reference,
                            FrameCounts* counts = nullptr);

// ---- 3DPW metrics on one sequence pair (NaN if no frame is used) ----------------------------
// Root alignment subtracts joint `root_joint` (3DPW: 0, the pelvis) from both skeletons.
// Mean over used frames of the mean over all J joints of |pred - ref| after root alignment (mm).
double Mpjpe(const PoseSequence& prediction, const PoseSequence& reference, int root_joint = 0);
// Same after a per-frame similarity Procrustes of the prediction onto the reference (mm).
double PaMpjpe(const PoseSequence& prediction, const PoseSequence& reference,
               int root_joint = 0);
// Percentage of root-aligned joint errors <= threshold_mm over `joints` (default: 3DPW's 12).
double Pck(const PoseSequence& prediction, const PoseSequence& reference,
           double threshold_mm = 50.0, const std::vector<int>& joints = Pw3dPckJoints(),
           int root_joint = 0);
// Area under PCK(t) for t = 0, 1, ..., 199 mm, on x = t / 199: a fraction in [0, 1] (see
// AucFromErrors). Joints as Pck.
double PckAuc(const PoseSequence& prediction, const PoseSequence& reference,
              const std::vector<int>& joints = Pw3dPckJoints(), int root_joint = 0);
// Mean geodesic angle (deg) between predicted and reference global orientations of `parts`
// (default: 3DPW's 9), pooled over used frames and parts. Needs orientations on both (else NaN).
double Mpjae(const PoseSequence& prediction, const PoseSequence& reference,
             const std::vector<int>& parts = Pw3dOrientationJoints());
// Same after left-multiplying each predicted orientation by that frame's Procrustes rotation
// (the R of PaMpjpe): angle(R_pa * R_pred, R_ref).
double PaMpjae(const PoseSequence& prediction, const PoseSequence& reference,
               const std::vector<int>& parts = Pw3dOrientationJoints(), int root_joint = 0);

// PCK and AUC from pooled per-joint errors (mm), the way compute_pck / compute_auc do it:
// PCK(t) = fraction of errors <= t (inclusive). AUC: thresholds t_k = k * step_mm for
// t_k < max_mm (numpy arange: 0..199 for the defaults), x_k = t_k / t_last, AUC = trapezoid
// integral of PCK over x (exactly the integral of the piecewise-linear interpolant, which the
// reference approximates with scipy quad to ~1e-7). Empty errors -> NaN.
double PckFromErrors(const std::vector<double>& errors_mm, double threshold_mm);
double AucFromErrors(const std::vector<double>& errors_mm, double max_mm = 200.0,
                     double step_mm = 1.0);

// ---- SIP metrics and jitter on plain arrays ------------------------------------------------
// Mean geodesic angle (deg) between pred[f][k] and ref[f][k] over frames f with mask[f] (empty
// mask = all) and items k in `items` (empty = all). Frames where an involved rotation is
// non-finite are skipped and counted in *skipped_frames. NaN if nothing was compared.
double SegmentAngularError(const RotationSequence& prediction, const RotationSequence& reference,
                           const std::vector<bool>& mask = {}, const std::vector<int>& items = {},
                           int* skipped_frames = nullptr);
// Mean Euclidean distance (cm) between pred[f] row k and ref[f] row k, masked as above. If
// prediction_origin / reference_origin are given (one point per frame, e.g. the root joint),
// each is subtracted from its side first ("root-aligned"); empty = compare as given.
double SitePositionError(const PointSequence& prediction, const PointSequence& reference,
                         const std::vector<bool>& mask = {},
                         const std::vector<Eigen::Vector3d>& prediction_origin = {},
                         const std::vector<Eigen::Vector3d>& reference_origin = {},
                         int* skipped_frames = nullptr);
// Jitter (m/s^3): mean over every window of 4 consecutive usable frames (mask true and finite)
// and every point k of |p[t+3] - 3 p[t+2] + 3 p[t+1] - p[t]| * fps^3, the third finite
// difference (TransPose's articulate FullMotionEvaluator). Exact for cubics: p = a t^3 gives
// 6 |a|. Windows across a masked frame are skipped. *windows (if given) = windows used.
double Jitter(const PointSequence& points, double fps, const std::vector<bool>& mask = {},
              int* windows = nullptr);

// ---- Camera trajectory ---------------------------------------------------------------------
struct CameraTrajectory {
  std::vector<Eigen::Isometry3d> world_from_camera;  // N poses
  std::vector<bool> valid;                           // N; empty = all valid
};

// A trajectory from cam_from_world matrices (3DPW's cam_poses, camera_trajectory.json).
CameraTrajectory CameraTrajectoryFromCamFromWorld(const std::vector<Eigen::Matrix4d>& cam_from_world,
                                                  const std::vector<bool>& valid = {});

struct CameraTrajectoryMetrics {
  bool ok = false;                 // false: no usable frame (metrics NaN)
  bool degenerate_centres = false; // centres (nearly) collinear: alignment rotation from the
                                   // orientations instead (see CameraTrajectoryError)
  FrameCounts frames;
  Similarity3 reference_from_prediction;  // Sim(3) applied to the predicted trajectory
  double ate_rmse_m = kMetricNaN;        // sqrt(mean |S c_pred - c_ref|^2)
  double ate_mean_m = kMetricNaN;        // mean |S c_pred - c_ref|
  double rotation_error_mean_deg = kMetricNaN;  // mean angle(R_S * R_pred, R_ref)
  double rotation_error_rmse_deg = kMetricNaN;
  std::vector<int> frame_index;              // used frames
  std::vector<double> position_error_m;      // per used frame
  std::vector<double> rotation_error_deg;    // per used frame
};

// Umeyama Sim(3) (scale optional) of predicted camera centres onto reference centres over the
// used frames, then ATE (m) and rotation error (deg) with the alignment rotation applied to the
// predicted orientations. When the centred predicted or reference centres are (nearly)
// collinear — rank < 2 (static or straight-line camera; Umeyama's rotation is then undetermined
// about that line), or a second singular value below kNearlyCollinearRatio × the first (the
// rotation about the line is then set by the centres' noise: on the demo's arm_raise take,
// spread 0.73 / 0.05 m, Umeyama gave 1.7° for cameras 0.06° off) — the rotation is the chordal
// mean of R_ref R_pred^T instead, the scale the least-squares one given it (1 for a static
// camera) and degenerate_centres is set.
inline constexpr double kNearlyCollinearRatio = 0.1;
CameraTrajectoryMetrics CameraTrajectoryError(const CameraTrajectory& prediction,
                                              const CameraTrajectory& reference,
                                              bool estimate_scale = true);

// ---- Whole evaluation ----------------------------------------------------------------------
struct EvaluationOptions {
  double fps = 30.0;                // frame rate of the pose sequences (Hz); 3DPW images: 30
  int root_joint = 0;               // joint subtracted for root alignment (SMPL pelvis)
  double pck_threshold_mm = 50.0;   // PCK threshold (mm), inclusive
  double auc_max_mm = 200.0;        // AUC thresholds 0, step, ... < max (mm), as np.arange
  double auc_step_mm = 1.0;         // AUC threshold step (mm)
  std::vector<int> pck_joints = Pw3dPckJoints();  // joints for PCK/AUC; empty = not computed
  std::vector<int> orientation_joints = Pw3dOrientationJoints();  // (PA-)MPJAE parts; empty =
                                                                  // not computed
  std::vector<int> sip_segments;    // joints for SIP's angular error; empty = all joints
  bool sip_root_aligned = true;     // SIP position errors after subtracting the root joint
  bool jitter_root_relative = false;  // jitter of joint - root joint (no global motion)
  bool estimate_camera_scale = true;  // Sim(3) (true) or SE(3) (false) camera alignment
  bool Check() const;
};

// Every metric for one set of frames (one person-sequence, or all of them pooled). NaN = not
// computable (no used frame, or the input lacks that array); JSON writes it as null.
struct PoseMetrics {
  FrameCounts frames;
  int orientation_frames = 0;   // used frames that had orientations on both sides
  int site_frames = 0;          // used frames that had validation sites on both sides
  // 3DPW protocol
  double mpjpe_mm = kMetricNaN;
  double pa_mpjpe_mm = kMetricNaN;
  double pck_percent = kMetricNaN;
  double auc = kMetricNaN;            // fraction in [0, 1]
  double mpjae_deg = kMetricNaN;
  double pa_mpjae_deg = kMetricNaN;
  std::vector<double> joint_mpjpe_mm;  // J: root-aligned error per joint
  std::vector<double> part_mpjae_deg;  // per orientation part
  // SIP
  double angular_error_deg = kMetricNaN;       // body segments (sip_segments), geodesic
  double position_error_cm = kMetricNaN;       // all joints (root-aligned if sip_root_aligned)
  double validation_angular_error_deg = kMetricNaN;  // validation sensor orientations
  double validation_position_error_cm = kMetricNaN;  // validation sensor sites
  double sip_joint_angular_error_deg = kMetricNaN;   // the 4 SipValidationJoints (TransPose's SIP err)
  // Temporal
  double jitter_m_s3 = kMetricNaN;             // prediction, all joints, eval frame (or
                                               // root-relative: jitter_root_relative)
  double reference_jitter_m_s3 = kMetricNaN;   // the same on the reference
  int jitter_windows = 0;
  // Per used frame (sequence level; the pooled metrics leave these empty)
  std::vector<int> frame_index;
  std::vector<double> frame_mpjpe_mm;
  std::vector<double> frame_pa_mpjpe_mm;
  std::vector<double> frame_mpjae_deg;   // empty without orientations
};

struct PersonSequence {
  std::string name;                 // e.g. "downtown_walking_00/0"
  PoseSequence prediction;
  PoseSequence reference;
};
struct CameraSequence {
  std::string name;
  CameraTrajectory prediction;
  CameraTrajectory reference;
};

// Metrics of one person-sequence.
PoseMetrics EvaluatePoses(const PoseSequence& prediction, const PoseSequence& reference,
                          const EvaluationOptions& options = {});

// How well a prediction's reported per-joint position std (result.npz vipcap_joint_std, in world
// axes) describes its actual error: per joint, used frame and world axis, |prediction − reference|
// (world frames as stored) against σ. A calibrated Gaussian std puts 68.3 % of the errors within
// 1σ and 95.4 % within 2σ.
struct UncertaintyCoverage {
  int samples = 0;  // (joint, frame, axis) with a finite σ > 0 and finite errors, used frames only
  double within_1sigma = std::numeric_limits<double>::quiet_NaN();  // fraction in [0, 1]
  double within_2sigma = std::numeric_limits<double>::quiet_NaN();
  double median_std_mm = std::numeric_limits<double>::quiet_NaN();
  double median_abs_error_mm = std::numeric_limits<double>::quiet_NaN();
  bool available() const { return samples > 0; }
};

// The coverage over every sample of `predicted` vs `reference` (metres) where `std_m` is finite
// and > 0 (shapes equal; anything else is left out).
UncertaintyCoverage CoverageOf(const std::vector<double>& predicted, const std::vector<double>& reference,
                               const std::vector<double>& std_m);

struct EvaluationReport {
  EvaluationOptions options;
  // All used frames of all persons and sequences pooled, each frame weighing the same: what
  // 3DPW's evaluate.py reports (it concatenates every person's valid frames, then averages).
  PoseMetrics pooled;
  std::vector<std::pair<std::string, PoseMetrics>> sequences;
  // Cameras: each sequence aligned on its own; pooled = over all their used frames.
  CameraTrajectoryMetrics camera_pooled;  // reference_from_prediction left at identity
  std::vector<std::pair<std::string, CameraTrajectoryMetrics>> cameras;
  // The prediction's vipcap_joint_std against its actual error (EvaluateResult, when present).
  UncertaintyCoverage uncertainty;

  // Every metric with its unit in the key name; per-frame arrays if per_frame.
  nlohmann::json ToJson(bool per_frame = true) const;
  // Aligned human-readable table with units; non-finite frames appear as a warning line.
  std::string FormatTable() const;
};

EvaluationReport EvaluateSequences(const std::vector<PersonSequence>& people,
                                   const std::vector<CameraSequence>& cameras,
                                   const EvaluationOptions& options = {});

}  // namespace vipcap
