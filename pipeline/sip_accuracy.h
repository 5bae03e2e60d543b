// The SOP-vs-SIP accuracy experiment of issue 4 (docs/sip.md, "Accuracy"), as one command:
// `vipcap bench sip-accuracy --data ../shared/data/cmu-mocap`.
//
// For every motion file M (CMU BVH, retargeted): `vipcap synth` makes an IMU-only capture of M
// (6 tracking + 4 validation sensors, the chosen noise profile, seed), the inertial stage
// calibrates it from the first reference_seconds of its reference (the capture's declared
// calibration motion) and solves it in SOP and in SIP mode with a pose prior fitted on the
// *other* motion files (leave-one-out: the test motion is never in its prior). Then per frame,
// against the generator's true motion, as SIP's TNT15 protocol reports:
//   angular error  = geodesic angle between estimated and true global orientation of each
//                    sensor's bone (deg);
//   position error = distance between estimated and true sensor site, both relative to the
//                    root joint (cm).
// averaged over the 6 tracking sensors and, separately, over the 4 validation sites (which the
// solver never sees). Frames of the calibration segment are included.
#pragma once

#include <cstdint>
#include <string>
#include <utility>
#include <vector>

namespace vipcap {

struct SipAccuracyOptions {
  std::vector<std::string> motions;   // BVH files (≥ 2 for leave-one-out priors)
  std::string profile = "realistic";  // synth noise profile: clean | realistic | harsh
  uint64_t seed = 1;                  // synth seed (the same for every motion)
  double seconds = 0.0;               // capture length (s); 0 = the whole motion
  int iterations = 20;                // LM iterations per phase
  double orientation_sigma_deg = 0.0;    // > 0: overrides SipOptions' default
  double acceleration_sigma_mps2 = 0.0;  // > 0: overrides SipOptions' default
  double prior_weight = -1.0;            // ≥ 0: overrides SipOptions' default
  bool estimate_acc_bias = true;         // calibration estimates accelerometer biases
  bool leave_one_out = true;          // prior from the other motions (else the default prior)
  double calibration_still_s = 1.0;   // the still T-pose before each motion (s), ≥ 0.3
  bool reference_rows = true;         // also the reference-calibrated rows (an upper bound)
  std::string work_folder;            // where captures and priors are written ("" = a temp dir)
  bool Check(std::string* problem = nullptr) const;
};

// The rows' calibration: the declared routine (the estimate) or the reference (an upper bound).
inline constexpr const char* kSipBenchDeclared = "declared";
inline constexpr const char* kSipBenchReference = "reference (upper bound)";

struct SipAccuracyRow {
  std::string motion;   // file name
  std::string mode;     // "sop" / "sip"
  std::string calibration;  // kSipBenchDeclared or kSipBenchReference
  int frames = 0;
  double tracking_angle_deg = 0.0;
  double tracking_position_cm = 0.0;
  double validation_angle_deg = 0.0;
  double validation_position_cm = 0.0;
  std::vector<std::pair<std::string, double>> sensor_angle_deg;  // per sensor (motion rows)
  double calibration_deg = 0.0;  // mean over tracking sensors of the bone_from_sensor error
  double solve_s = 0.0;  // SolveSip wall time
};

// A pose prior fitted on the BVH files `motions` except motions[skip] (retargeted onto the
// built-in skeleton, 30 fps), written as folder/prior_without_<file>.json; returns its path.
std::string WriteLeaveOneOutPrior(const std::vector<std::string>& motions, size_t skip,
                                  const std::string& folder);
// A pose prior fitted on all the BVH files `motions` (as above), written as
// folder/prior_all_motions.json; returns its path. For captures of motions not among them.
std::string WriteMotionsPrior(const std::vector<std::string>& motions, const std::string& folder);

// Runs the experiment; progress on stderr unless quiet. Rows per motion (declared, then
// reference; sop, sip each), then the means over motions ("mean"). The motion is evaluated
// after the routine.
std::vector<SipAccuracyRow> RunSipAccuracy(const SipAccuracyOptions& options, bool quiet = true);
// Markdown tables with units in the header: the summary, then the angle per sensor.
std::string FormatSipAccuracyTable(const std::vector<SipAccuracyRow>& rows,
                                   const SipAccuracyOptions& options);

}  // namespace vipcap
