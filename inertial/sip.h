// SOP and SIP (von Marcard et al., EG 2017): the poses of all frames optimised at once.
//
//   E(θ_1..N, trans_1..N) = Σ_t Σ_s |r_ori(t, s)|²                       orientation
//                         + Σ_t Σ_s |r_acc(t, s)|²        (SIP only)     acceleration, t−1..t+1
//                         + Σ_t Σ_j |r_prior(t, j)|²                     prior + joint limits
//                         + Σ_t |r_smooth(t)|²            (SIP only)     translation velocity
// (inertial/sip_terms.h for each residual; weights as standard deviations in SipOptions).
// SOP = orientation + prior: every frame is independent. SIP adds the acceleration terms, which
// couple three consecutive frames, so the normal equations are block-banded: the parameter
// blocks are per frame and joint (3-vectors inside BodySequence), only the joints on a sensor's
// chain are parameters, and Ceres' sparse Cholesky (SuiteSparse, AMD ordering) factorises the
// banded system with cost and memory linear in the number of frames. SIP starts from the SOP
// solution, which starts from a closed-form per-frame initialisation (InitializeFromOrientations).
//
// The measurements are calibrated (inertial/calibration.h): per sensor and frame the sensor's
// orientation global_from_sensor and its free acceleration in F^G, on one clock at `rate_hz`.
#pragma once

#include <Eigen/Core>
#include <string>
#include <vector>

#include <ceres/ceres.h>

#include "inertial/body_kinematics.h"
#include "inertial/body_sequence.h"
#include "inertial/calibration.h"
#include "inertial/heading_drift.h"
#include "inertial/imu_data.h"
#include "inertial/pose_prior.h"

namespace vipcap {

enum class SipMode { kSop, kSip };
// How the normal equations are solved inside Levenberg–Marquardt (docs/sip.md, "Speed"):
//  kBanded  vipcap's own LM (Ceres' trust-region rules) that eliminates each frame's block onto
//           the acceleration residuals and factorises the resulting 21-wide block-banded system:
//           exact steps, cost linear in frames (default);
//  kCeres   ceres::Solve with the same cost functions (linear_solver below): the reference.
enum class SipSolver { kBanded, kCeres };
const char* SipSolverName(SipSolver solver);        // "banded" / "ceres"
bool ParseSipSolver(const std::string& name, SipSolver* solver);
const char* SipModeName(SipMode mode);             // "sop" / "sip"
bool ParseSipMode(const std::string& name, SipMode* mode);

// Calibrated measurements of one person. Every per-sensor vector has num_frames entries.
struct SipMeasurements {
  double rate_hz = 60.0;                                       // frame rate (Hz)
  int num_frames = 0;
  std::vector<std::vector<Eigen::Matrix3d>> global_from_sensor;  // [s][t]
  std::vector<std::vector<Eigen::Vector3d>> acc_in_global;       // [s][t] free acc. (m/s²)
  std::vector<std::vector<bool>> valid;                          // [s][t]
  std::vector<Eigen::Matrix3d> bone_from_sensor;                 // [s]
  bool Check(int num_sensors, std::string* problem = nullptr) const;
};

struct SipOptions {
  SipMode mode = SipMode::kSip;
  // -- Energy (weights as noise standard deviations; defaults tuned on `vipcap synth`
  //    realistic captures of the CMU motions, seed 2, docs/sip.md "Accuracy")
  double orientation_sigma_deg = 1.5;     // orientation residual std (deg)
  double acceleration_sigma_mps2 = 0.5;   // acceleration residual std (m/s²)
  double prior_weight = 0.1;              // multiplies the prior's squared Mahalanobis distance
  // Joint-limit violation std (rad). A soft hinge: the limits of a prior fitted on other motions
  // (percentiles + margin) exclude real poses of a new take, and a stiff hinge (0.02 rad) then
  // both biases the pose and makes LM reject steps (docs/fusion.md, "Status": 0.02 → 1 rad took
  // the fusion on CMU captures from 36 to 21 mm MPJPE).
  double limit_sigma_rad = 1.0;
  double velocity_sigma_mps = 5.0;        // translation smoothness std (m/s), SIP only
  bool estimate_translation = true;       // SIP: root translation per frame (frame 0 held)
  // -- Solver
  SipSolver solver = SipSolver::kBanded;  // normal-equation strategy (see SipSolver)
  int iterations = 20;                    // LM iterations of the final phase
  int sop_iterations = 15;                // LM iterations of the SOP initialisation (SIP)
  bool run_all_iterations = false;        // ignore convergence tolerances (benchmarks)
  int num_threads = 2;                    // residual evaluation and kinematics
  ceres::LinearSolverType linear_solver = ceres::SPARSE_NORMAL_CHOLESKY;
  ceres::PreconditionerType preconditioner = ceres::JACOBI;  // iterative solvers only
  bool frame_ordering = true;             // eliminate frame by frame (banded Cholesky order)
  bool verbose = false;                   // Ceres' per-iteration log on stderr
  bool Check(std::string* problem = nullptr) const;
};

struct SipPhaseSummary {
  std::string name;                 // "sop" / "sip"
  int iterations = 0;               // LM iterations (successful + unsuccessful)
  double initial_cost = 0.0;        // ½ Σ r² at the start of the phase
  double final_cost = 0.0;
  double total_s = 0.0;             // wall time of the phase (s)
  double kinematics_s = 0.0;        // of which: forward kinematics + hand Jacobians (cache)
  double residual_s = 0.0;          // Ceres: residual-only evaluations (incl. cost functions)
  double jacobian_s = 0.0;          // Ceres: residual + Jacobian evaluations
  double linear_solver_s = 0.0;     // Ceres: linear solves (normal equations + factorisation)
  double preprocessor_s = 0.0;      // Ceres: problem setup (symbolic analysis, ordering)
  std::string termination;          // Ceres' message
  int num_parameters = 0;
  int num_residuals = 0;
};

struct SipSummary {
  std::vector<SipPhaseSummary> phases;
  int num_frames = 0;
  int num_sensors = 0;
  int num_active_joints = 0;
  double setup_s = 0.0;             // building the problems (s)
  std::string BriefReport() const;  // one line
  std::string FullReport() const;   // a line per phase with the time split
};

// Closed-form start: each frame, joints in tree order; a joint that carries a sensor gets the
// local rotation that makes its bone match the measurement, other joints the prior mean (not
// conditioned on the parent: see sip.cc).
// Translation 0. Frames whose sensors are masked copy the previous frame.
void InitializeFromOrientations(const BodySetup& setup, const SipMeasurements& measurements,
                                const PosePrior& prior, BodySequence* state);

// Builders (SIP and the fusion add the same terms to their own problem). The problem must have
// been created with cache as its evaluation callback. Return the number of residual blocks.
// heading (VIP, inertial/heading_drift.h): null = SIP's terms; else every term's measurement
// is corrected by the sensor's δ(t) and its knots (size-1 blocks inside *heading, which must
// outlive the problem) are parameters of the term (a sensor whose row is empty gets SIP's
// term); heading must cover m.num_frames frames and every sensor.
int AddOrientationTerms(const KinematicsCache& cache, const SipMeasurements& m,
                        double sigma_rad, BodySequence* state, ceres::Problem* problem,
                        HeadingDrift* heading = nullptr);
int AddAccelerationTerms(const KinematicsCache& cache, const SipMeasurements& m,
                         double sigma_mps2, bool with_translation, BodySequence* state,
                         ceres::Problem* problem, HeadingDrift* heading = nullptr);
// Per sensor: HeadingSmoothnessTerm on every three consecutive knots (σ = smooth_sigma_rad,
// > 0) and HeadingPriorTerm on every knot (σ = prior_sigma_rad; ≤ 0: no prior terms).
int AddHeadingDriftTerms(double smooth_sigma_rad, double prior_sigma_rad, HeadingDrift* drift,
                         ceres::Problem* problem);
int AddPosePriorTerms(const BodySetup& setup, const PosePrior& prior, double weight,
                      double limit_sigma_rad, BodySequence* state, ceres::Problem* problem);
// PoseAccelerationTerm on every active joint (the root too: the term is free of the
// axis-angle wrap) at every interior frame (σ = sigma_radps2 > 0).
int AddPoseAccelerationTerms(const BodySetup& setup, double rate_hz, double sigma_radps2,
                             BodySequence* state, ceres::Problem* problem);
int AddTranslationSmoothnessTerms(double rate_hz, double sigma_mps, BodySequence* state,
                                  ceres::Problem* problem);

// Solves in place. `state` must have measurements.num_frames frames; with initialize = true it
// is overwritten by InitializeFromOrientations first, else its values are the start.
SipSummary SolveSip(const BodySetup& setup, const SipMeasurements& measurements,
                    const PosePrior& prior, const SipOptions& options, BodySequence* state,
                    bool initialize = true);

}  // namespace vipcap

namespace vipcap {

inline constexpr double kStandardGravity = 9.81;  // m/s²: g_in_global = (0, −9.81, 0)

// SipMeasurements from IMU sensors sampled on one clock (ResampleImu): sensors[s] with
// calibration[s]; global_from_sensor = G · inertial_from_sensor, acc = global_from_sensor ·
// (f − b) + g. Frame t is sample t of every sensor; a sample masked in the recording stays
// masked. Throws Error if the sensors' sample counts or times differ.
SipMeasurements MeasurementsFromImu(const std::vector<const ImuSensorData*>& sensors,
                                    const std::vector<SensorCalibration>& calibration,
                                    double gravity_mps2 = kStandardGravity);

}  // namespace vipcap
