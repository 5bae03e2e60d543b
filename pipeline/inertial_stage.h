// The inertial stage: one person of a capture folder → SOP/SIP poses in the result format.
//
//   capture.json + imu/<person>.csv
//     → the person's tracking sensors (validation sensors are never given to the solver)
//     → ResampleImu onto one clock t_k = t0 + k / rate_hz, t0 = the first IMU sample of those
//       sensors (synthetic captures: t0 = 0), k = 0..M−1 up to their last sample
//     → CalibrateImu (inertial/calibration.h): declared pose + heading, or the capture's
//       reference motion (CalibrationSource)
//     → MeasurementsFromImu → BodySetup (the person's body model, betas, sensor sites) → SolveSip
//     → Result (datasets/formats/result.h): poses_60Hz / trans_60Hz at the M IMU frames; poses, trans,
//       jointPositions at the video frames (img_frame_ids = the frame nearest to
//       capture.VideoFrameTime(f)), or at the M frames when there is no video (N = M).
//
// There is no camera yet: cam_poses are identity, campose_valid 0, cam_intrinsics identity,
// poses2d zero. Compare such a result in the world frame (`vipcap eval --frame world`) unless
// the reference has identity cameras as well (IMU-only synthetic captures).
//
// The "_60Hz" arrays are at rate_hz (60 Hz by default: 3DPW's rate). Translation: SIP estimates
// it with frame 0 held at 0 (trans_60Hz[0] = 0, the root joint at J_0(β)); SOP leaves it at 0.
//
// vipcap_ extras written: sensor names (tracking sensors, in manifest order),
// global_from_inertial and bone_from_sensor from the calibration, residual_stats (names below)
// and frame_valid (every tracking sensor had a valid sample at that frame's IMU frame, and the
// frame's time lies inside the IMU recording).
//   residual names, per solver phase P ∈ {sop, sip} that ran:
//     P_iterations, P_initial_cost, P_final_cost, P_total_s, P_linear_solver_s, P_jacobian_s
//   then solve_total_s (setup + phases), orientation_rms_deg, acceleration_rms_mps2 (of the final
//   state against the calibrated measurements: see SipResidualStats).
#pragma once

#include <map>
#include <memory>
#include <string>
#include <vector>

#include "datasets/formats/capture.h"
#include "datasets/formats/result.h"
#include "inertial/body_sequence.h"
#include "inertial/calibration.h"
#include "inertial/imu_resample.h"
#include "inertial/sip.h"

namespace vipcap {

enum class CalibrationSource {
  kDeclared,          // InertialStageOptions::calibration as given: the user declared the pose
                      // held (time, window) and where the heading comes from
  kCaptureReference,  // heading kReferenceMotion from the capture's reference result: the first
                      // reference_seconds of its poses_60Hz, taken as the declared motion of a
                      // calibration segment (frame k at t0 + k / 60 s on the IMU clock)
};
const char* CalibrationSourceName(CalibrationSource source);  // "declared" / "reference"

struct InertialStageOptions {
  double rate_hz = kPw3dImuRateHz;    // output and solver rate (Hz), > 0
  CalibrationSource calibration_source = CalibrationSource::kDeclared;  // see above
  double reference_seconds = 2.0;     // kCaptureReference: segment length from t0 (s), > 0
  // kDeclared: everything; kCaptureReference: heading/reference_motion are overwritten, the
  // rest (bias estimation, still detection, search/refinement settings) is used as given.
  ImuCalibrationOptions calibration;
  SipOptions sip;                     // mode, weights, iterations, solver
  std::string prior = "default";      // pose prior: "default" or a prior JSON (docs/pose-prior.md)
  ResampleOptions resample;           // gap handling when resampling to rate_hz
  bool Check(std::string* problem = nullptr) const;
};

// Diagnostics of a solved state against its measurements.
struct SipResidualStats {
  double orientation_rms_deg = 0.0;    // RMS over valid (sensor, frame) of the angle between
                                       // global_from_bone(θ_t) · bone_from_sensor and the
                                       // measured global_from_sensor (deg)
  double acceleration_rms_mps2 = 0.0;  // RMS over valid (sensor, frame 1..M−2) of
                                       // |(p_{t−1} − 2 p_t + p_{t+1}) rate² − acc_in_global| of the
                                       // skinned site p (m/s²); in SOP mode translation is 0, so
                                       // this includes the unmodelled root acceleration
  int orientation_samples = 0;
  int acceleration_samples = 0;
};
SipResidualStats ComputeSipResidualStats(const BodySetup& setup, const SipMeasurements& m,
                                         const BodySequence& state);

struct InertialStageOutput {
  Result result;                       // one person (P = 1)
  // What the solve ran on, for the stages after it (the fusion solves the same state again):
  std::shared_ptr<const BodyModel> model;  // keeps setup.model alive
  BodySetup setup;                     // tracking sensors, the person's betas
  SipMeasurements measurements;        // calibrated, at rate_hz
  BodySequence state;                  // the solution at the M frames
  SipSummary summary;                  // the solver's phases and timings
  ImuCalibration calibration;          // per tracking sensor
  SipResidualStats residuals;          // of the final state
  std::string person;                  // the person's id
  std::vector<std::string> sensors;    // tracking sensors used, manifest order
  double first_frame_time_s = 0.0;     // t0: IMU-clock time of 60 Hz frame 0 (s)
  double rate_hz = 0.0;                // of the _60Hz arrays (Hz)
  int masked_samples = 0;              // masked (sensor, frame) samples after resampling
};

// Index of the person with this id; "" = the only person (InputError naming capture.json when
// the id is unknown, listing the ids, or when "" is ambiguous).
int FindCapturePerson(const Capture& capture, const std::string& person_id);

// Runs the stage for one person ("" = the only one). Progress ("[sip] ...") on stderr unless
// quiet. Throws InputError for bad input (unknown person, no tracking sensor, missing reference
// for kCaptureReference, reference too short) and Error for invalid options or a failed solve.
// With `given_state` (a state of the M frames this stage would solve, e.g. a saved SIP result
// being resumed), the solve is skipped and that state is used as the solution.
InertialStageOutput RunInertialStage(const Capture& capture, const std::string& person_id,
                                     const InertialStageOptions& options, bool quiet = true,
                                     const BodySequence* given_state = nullptr);

// ---- Sampling a state at the video frames (shared by the inertial and fusion stages) ----------

// Per video frame f: the state frame nearest to capture.VideoFrameTime(f) (clamped to [0, M)),
// and whether that time lies inside the recording (± half a state frame). Without a video the
// M state frames themselves (ids 0..M−1, all inside).
struct VideoSampling {
  std::vector<int64_t> img_frame_ids;
  std::vector<bool> inside;
};
VideoSampling SampleVideoFrames(const Capture& capture, double t0, double rate_hz, int num_states);

// The result arrays of one person from a state: poses/trans at the M state frames ("_60Hz"),
// and poses/trans/jointPositions at the frames `ids` (progress "[stage] frame x/N").
struct PersonArrays {
  PoseMatrix poses60, poses;
  RowMatrixX3d trans60, trans;
  JointPositionMatrix joints;
};
PersonArrays StateArrays(const BodySetup& setup, const BodySequence& state,
                         const std::vector<int64_t>& ids, const char* stage, bool quiet);

// ---- Calibration declarations (the CLI's flags; each returns false and says why) ----------

// "tpose" | "apose" | PATH.npy (72 values, axis-angle, SMPL order, root included): sets pose
// and, for a file, reference_pose. Reads the file.
bool ParseCalibrationPose(const std::string& spec, ImuCalibrationOptions* options,
                          std::string* problem);
// "aligned:SENSOR@TIME" | "forward:SENSOR:X,Y,Z" | "given:FILE.json" (ReadGivenGlobalFromInertial)
bool ParseHeadingSpec(const std::string& spec, ImuCalibrationOptions* options,
                      std::string* problem);
// global_from_inertial per sensor from JSON: either a calibration.json written by `vipcap sip`
// ({"sensors": [{"name": ..., "global_from_inertial": 3×3 rows}, ...]}) or an object mapping a
// sensor name to a 3×3 row-major matrix or to {"heading_deg": ψ} (G = C · Rz(ψ)). InputError
// naming the file and key; matrices must be rotations (|RᵀR − I| < 1e-6, det > 0).
std::map<std::string, Eigen::Matrix3d> ReadGivenGlobalFromInertial(const std::string& path);

// ---- Output files ----------------------------------------------------------------------------

// calibration.json: heading source, pose, per sensor ψ (deg), global_from_inertial,
// bone_from_sensor (3×3 rows), acc bias (m/s²), pose/fit spreads and sample counts.
std::string FormatCalibrationJson(const ImuCalibration& calibration);
// summary.json: mode, solver, frames, sensors, setup and per-phase iterations, costs and times,
// the residual stats, t0 and rate.
std::string FormatStageSummaryJson(const InertialStageOutput& output, const SipOptions& options);

}  // namespace vipcap
