// IMU calibration: per sensor s, the alignment global_from_inertial_s (F^I_s → F^G) and the
// mounting rotation bone_from_sensor_s (F^S_s → F^B), plus an accelerometer bias from still
// periods. docs/calibration.md derives every step; docs/capture-format.md defines the frames.
//
// Model (capture-format.md, "From the sensor to the body"), for sensor s on bone j:
//   global_from_bone_j(t) · bone_from_sensor_s = G_s · inertial_from_sensor_s(t)
//   G_s = global_from_inertial_s = C · Rz(ψ_s),  C = YUpFromZUp = Rx(−90°)
// F^I is z-up by definition (gravity fixes its tilt), so G_s has one unknown, the heading ψ_s.
//
// Calibration pose (SIP/DIP/TransPose): the subject holds a known pose P (T-pose, A-pose or a
// given 72-vector) still over [t_k, t_k + window]. With Q̄_s the chordal mean of the valid
// inertial_from_sensor samples in that window and R_j = global_from_bone_j(P):
//   bone_from_sensor_s = R_jᵀ · G_s · Q̄_s
// Any ψ fits this one equation exactly (the sensor's mounting yaw absorbs it), so ψ comes from
// HeadingSource:
//   kGiven                   G_s given per sensor.
//   kSharedFrameAlignedSensor  all sensors share F^I (Xsens/DIP), and `aligned_sensor` was held
//                            with its axes along the body frame of the pose's root (x left, y
//                            up, z forward; F^G itself for the T/A-pose) over
//                            [aligned_time_s, + aligned_window_s] (TransPose's first step).
//   kSharedFrameForwardAxis  shared F^I, and `forward_axis_in_sensor` of `forward_sensor`
//                            points to the body's forward direction during the pose window.
//   kReferenceMotion         per-sensor ψ_s and bone_from_sensor_s from a reference sequence
//                            of poses (mocap, vision): least squares of
//                            Σ_t ‖R_j(t) · S − C Rz(ψ) Q_s(t)‖²_F (AX = YB with Y a heading).
//
// Accelerometer bias (F^S, m/s²): mean of f − Q(t)ᵀ · (0, 0, g) over the still samples
// (DetectStillWindows). The expected specific force needs only the sensor's own orientation.
// No still period → no bias (has_acc_bias = false), not an error.
//
// Errors: bad options, an unknown sensor name, a time outside a sensor's recording, a window
// without a valid sample → vipcap::Error naming the sensor / option and the times.
// Masked samples are skipped everywhere and passed through ApplyCalibration as invalid.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <map>
#include <string>
#include <vector>

#include "inertial/imu_data.h"

namespace vipcap {

inline constexpr double kCalibrationGravity = 9.81;  // m/s²: g_in_global = (0, −9.81, 0)

// G = YUpFromZUp · Rz(ψ) = [[c, −s, 0], [0, 0, 1], [−s, −c, 0]]: F^I (z up) → F^G (y up).
// At ψ = 0 this is core/rotation.h's YUpFromZUp() = Rx(−90°).
Eigen::Matrix3d GlobalFromInertialAtHeading(double heading_rad);
// ψ of the GlobalFromInertialAtHeading(ψ) nearest to R in the chordal metric (R any rotation).
double HeadingOfGlobalFromInertial(const Eigen::Matrix3d& global_from_inertial);

// ---- Reference poses -----------------------------------------------------------------------

enum class ReferencePoseKind {
  kTPose,  // SMPL's zero pose: θ = 0 (arms horizontal along ±x, facing +z)
  kAPose,  // zero pose, arms lowered by a_pose_arm_angle_deg in the frontal plane:
           // θ_16 (left shoulder) = (0, 0, −a), θ_17 (right shoulder) = (0, 0, +a)
  kGiven,  // ImuCalibrationOptions::reference_pose (72 values, root orientation included)
  kNPose,  // "arms down": the A-pose construction with kNPoseArmAngleDeg (arms at the sides)
};
const char* ReferencePoseKindName(ReferencePoseKind kind);  // "t-pose", "a-pose", "given", "n-pose"
inline constexpr double kNPoseArmAngleDeg = 85.0;  // arms this far below horizontal (deg)

// The 72-vector of a reference pose (given: `given`, checked to have 72 finite values).
Eigen::VectorXd ReferencePoseVector(ReferencePoseKind kind, double a_pose_arm_angle_deg = 45.0,
                                    const Eigen::VectorXd& given = Eigen::VectorXd());

// Rotation of global_from_bone for each of the 24 SMPL joints of a 72-vector pose (SMPL tree,
// body/lbs.h's chain; rotations do not depend on shape or translation).
std::vector<Eigen::Matrix3d> GlobalFromBoneRotations(const Eigen::VectorXd& pose);

// Chordal L2 mean (Hartley et al. 2013): ProjectToSO3(Σ R_i). Requires ≥ 1 rotation.
Eigen::Matrix3d ChordalMean(const std::vector<Eigen::Matrix3d>& rotations);

// One sensor's inertial_from_sensor at time t (IMU clock): slerp between the bracketing samples;
// false outside the recording or where a bracketing sample is masked.
bool SampleInertialFromSensor(const ImuSensorData& sensor, double t, Eigen::Matrix3d* rotation);
// The chordal mean of a sensor's valid inertial_from_sensor over [t0, t0 + window_s] (window 0:
// the sample nearest t0), as the calibration pose window uses it. Error naming the sensor and
// the window when t0 is outside the recording or no valid sample is inside.
Eigen::Matrix3d MeanInertialFromSensor(const ImuSensorData& sensor, double t0, double window_s);

// ---- Still periods ---------------------------------------------------------------------------

struct StillDetectionOptions {
  double window_s = 0.5;           // sliding window length (s), > 0
  double acc_std_max_mps2 = 0.4;   // still if every axis's acc std in the window ≤ this (m/s²)
  double acc_norm_tolerance_mps2 = 1.0;  // and | |mean f| − g | ≤ this (m/s²; > |bias|)
  double gyro_max_radps = 0.2;     // and, with gyro, mean |ω| in the window ≤ this (rad/s)
  double min_valid_fraction = 0.8; // a window needs this fraction of valid samples, in (0, 1]
  bool Check(std::string* problem = nullptr) const;
};

// A still interval of one sensor: samples [first, last] (inclusive), their times.
struct StillWindow {
  double begin_s = 0.0;  // time of the first sample (IMU clock, s)
  double end_s = 0.0;    // time of the last sample (s)
  int first = 0;         // sample index
  int last = 0;          // sample index (inclusive)
  int num_valid = 0;     // valid samples inside
};

// Sample i is still when the window of window_s centred on it (window_s converted with the
// median sample period; shifted inside the recording at its ends) passes all thresholds and
// has enough valid samples. Still samples are merged into disjoint intervals in time order,
// trimmed to begin and end at valid samples; masked samples inside are not counted. Motion
// too gentle to fail the thresholds is not detected. Empty when nothing is still.
std::vector<StillWindow> DetectStillWindows(const ImuSensorData& sensor,
                                            const StillDetectionOptions& options = {},
                                            double gravity_mps2 = kCalibrationGravity);

// ---- Calibration ---------------------------------------------------------------------------

enum class HeadingSource {
  kGiven,                     // ImuCalibrationOptions::given_global_from_inertial per sensor
  kSharedFrameAlignedSensor,  // shared F^I; aligned_sensor held along the body axes
  kSharedFrameForwardAxis,    // shared F^I; forward_sensor's axis points forward in the pose
  kReferenceMotion,           // per-sensor ψ_s from ImuCalibrationOptions::reference_motion
};
const char* HeadingSourceName(HeadingSource source);  // "given", "aligned-sensor", ...

// A reference sequence of poses on the IMU clock (mocap, or a vision estimate).
struct ReferenceMotion {
  std::vector<double> time_s;          // IMU clock (s), strictly increasing
  std::vector<Eigen::VectorXd> poses;  // 72 values each: SMPL axis-angle, root in F^G
  std::vector<bool> valid;             // per frame; empty = all valid
};

// Which bone each sensor to calibrate moves with.
struct CalibrationSensor {
  std::string name;  // ImuSensorData::name
  int bone = -1;     // SMPL joint id, 0..23 (SmplJoint)
};

struct ImuCalibrationOptions {
  HeadingSource heading = HeadingSource::kGiven;  // where ψ comes from (set it: see above)
  // -- Calibration pose (not used with kReferenceMotion)
  ReferencePoseKind pose = ReferencePoseKind::kTPose;  // the pose held still
  double a_pose_arm_angle_deg = 45.0;  // kAPose: arms this far below horizontal (deg)
  Eigen::VectorXd reference_pose;      // kGiven: 72 values (rad), root orientation in F^G
  double pose_time_s = 0.0;            // t_k: start of the still pose (IMU clock, s)
  double pose_window_s = 1.0;          // average orientations over [t_k, t_k + this] (s), ≥ 0
  // -- kGiven
  std::map<std::string, Eigen::Matrix3d> given_global_from_inertial;  // per sensor name, F^I→F^G
  // -- kSharedFrameAlignedSensor
  std::string aligned_sensor;          // sensor held along the body axes (need not be calibrated)
  double aligned_time_s = 0.0;         // start of the holding period (IMU clock, s)
  double aligned_window_s = 0.5;       // averaged over [aligned_time_s, + this] (s), ≥ 0
  // -- kSharedFrameForwardAxis
  std::string forward_sensor;          // one of the calibrated sensors (e.g. the back/pelvis one)
  Eigen::Vector3d forward_axis_in_sensor = Eigen::Vector3d::UnitZ();  // unit, F^S; its
                                       // horizontal part must be ≥ 0.2 in the pose window
  // -- kReferenceMotion
  ReferenceMotion reference_motion;    // ≥ 2 usable frames per sensor; must rotate the bone
                                       // about ≥ 2 axes for ψ and S to be separable
  int heading_search_steps = 72;       // 1-D grid over ψ ∈ [−π, π) before refinement, ≥ 4
  int refine_iterations = 100;         // alternating ψ / S refinement, max rounds, ≥ 0
  double refine_tolerance_rad = 1e-12; // stop when ψ changes less than this (rad), > 0
  // -- Accelerometer bias
  bool estimate_acc_bias = true;       // from still windows (DetectStillWindows)
  StillDetectionOptions still;         // still-period detection
  double gravity_mps2 = kCalibrationGravity;  // |g| (m/s²), > 0

  bool Check(std::string* problem = nullptr) const;
};

// One sensor's result. Residual statistics are diagnostics, in the units their names carry.
struct SensorCalibration {
  std::string name;
  int bone = -1;                                                    // SMPL joint id
  Eigen::Matrix3d global_from_inertial = Eigen::Matrix3d::Identity();  // F^I → F^G
  Eigen::Matrix3d bone_from_sensor = Eigen::Matrix3d::Identity();      // F^S → F^B
  double heading_rad = 0.0;            // ψ: HeadingOfGlobalFromInertial(global_from_inertial)
  // Calibration pose window (kReferenceMotion: 0 samples, spread 0)
  int pose_samples = 0;                // valid samples averaged
  double pose_spread_deg = 0.0;        // RMS angle of those samples about their mean (deg)
  // kReferenceMotion fit: RMS angle between R_j(t) · S and G · Q(t) over the frames used
  int fit_frames = 0;                  // reference frames used
  double fit_rms_deg = 0.0;            // (deg)
  // Accelerometer bias
  bool has_acc_bias = false;           // false: no still period (or disabled)
  Eigen::Vector3d acc_bias_in_sensor = Eigen::Vector3d::Zero();  // F^S (m/s²); 0 if none
  std::vector<StillWindow> still_windows;  // the windows used
  int bias_samples = 0;                // valid still samples averaged
  double bias_residual_rms_mps2 = 0.0; // RMS |f − expected − bias| over them (m/s²)
};

struct ImuCalibration {
  HeadingSource heading = HeadingSource::kGiven;
  ReferencePoseKind pose = ReferencePoseKind::kTPose;
  std::vector<SensorCalibration> sensors;  // in the order of the `sensors` argument
  // kSharedFrameAlignedSensor: angle between G · Q̄_aligned and the body frame (deg): how well
  // the sensor was held (its tilt error; the heading part is fitted away). Else 0.
  double aligned_residual_deg = 0.0;
  int aligned_samples = 0;                 // valid samples averaged for it

  const SensorCalibration* Find(const std::string& name) const;  // nullptr if absent
  // One line: "6 sensors, heading from forward-axis, t-pose spread <= 0.91 deg, acc bias 6/6"
  // (kReferenceMotion: "fit rms <= … deg"; the worst sensor is reported).
  std::string BriefReport() const;
};

// Calibrates `sensors` of `imu`. Throws vipcap::Error on bad options or input (see above).
ImuCalibration CalibrateImu(const ImuRecording& imu, const std::vector<CalibrationSensor>& sensors,
                            const ImuCalibrationOptions& options);

// ---- Applying a calibration ------------------------------------------------------------------

// Per sample k of one sensor:
//   global_from_bone(t_k)  = G · Q(t_k) · bone_from_sensorᵀ
//   acc_in_global(t_k)     = G · Q(t_k) · (f(t_k) − bias) + (0, −g, 0)     (free acceleration)
// Masked samples: valid = false, NaN fields.
struct CalibratedSensorData {
  std::string name;
  int bone = -1;
  std::vector<double> time_s;                     // the sensor's clock (s)
  std::vector<Eigen::Matrix3d> global_from_bone;  // F^B → F^G
  std::vector<Eigen::Vector3d> acc_in_global;     // free acceleration of the sensor, F^G (m/s²)
  std::vector<bool> valid;

  int num_samples() const { return static_cast<int>(time_s.size()); }
};

CalibratedSensorData ApplyCalibration(const ImuSensorData& sensor,
                                      const SensorCalibration& calibration,
                                      double gravity_mps2 = kCalibrationGravity);
// Every sensor of `calibration`, found by name in `imu` (Error naming a missing one).
std::vector<CalibratedSensorData> ApplyCalibration(const ImuRecording& imu,
                                                   const ImuCalibration& calibration,
                                                   double gravity_mps2 = kCalibrationGravity);

}  // namespace vipcap
