// The vision-stage accuracy experiment of issue 5 (docs/camera-trajectory.md and
// docs/association.md, "Accuracy"), as one command: `vipcap bench vision-accuracy`.
//
// Synthetic captures from `vipcap synth` (datasets/synth/synth.h: the chosen noise profile, wearers
// with IMUs, bystanders, rendered AprilTag panels, hand-held camera path):
//   (a) AprilTag: RunCameraStage (apriltag) on the main capture, against the reference cameras
//       (reference/result.npz cam_poses): unaligned (the board corners are in the world, so a
//       metric AprilTag trajectory must match as is) and after a Sim(3) fit of the camera
//       centres (Umeyama). Targets 2 cm / 0.5°.
//   (a') The same with BoardPoseOptions' conditioning test off (apriltag_without_conditioning).
//       A stage that finds no valid frame at all gives a row with NaN metrics and the error as
//       its note, not an exception; the association then has only its reference-camera rows.
//   (b) COLMAP metric from the board: RunCameraStage (colmap) on a short capture of its own
//       (colmap_seconds; COLMAP is slow), same metrics. Targets 5 cm / 1°. Skipped with a
//       note when disabled or the colmap executable is absent.
//   (c) Association: RunInertialStage (SIP, calibrated from the capture's reference segment)
//       for every wearer, then RunAssociation with the AprilTag camera of (a) and, as a
//       separate row, the reference camera. Scored against ground-truth labels of the
//       detections (LabelSynthDetections). Target ≥ 99 % of a wearer's visible frames.
// Everything is deterministic for a seed.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <string>
#include <vector>

#include "datasets/synth/synth.h"
#include "pipeline/associate_stage.h"

namespace vipcap {

// ---- Metrics (exposed for tests) -------------------------------------------------------------

enum class TrajectoryAlignment {
  kNone,  // compared as is (same world frame)
  kSim3,  // the evaluation's Sim(3) (CameraTrajectoryError, datasets/eval/evaluation.h): Umeyama of
          // the centres, or the orientations' rotation when they are (nearly) collinear
};

struct TrajectoryErrorMetrics {
  int frames = 0;                  // frames compared (valid estimate, finite reference)
  double ate_rmse_m = 0.0;         // sqrt(mean |S(c) − c_ref|²), c = −Rᵀ t (m)
  double ate_max_m = 0.0;          // (m)
  double rotation_rmse_deg = 0.0;  // sqrt(mean angle(R R_Sᵀ R_refᵀ)²) (deg)
  double rotation_max_deg = 0.0;   // (deg)
  double scale = 1.0;              // Sim(3) scale (1 for kNone)
  std::string note;                // why metrics are NaN (too few frames, degenerate fit)
};

// Errors of cam_from_world `estimate` (frames where valid[f]; valid empty = all) against
// `reference` (same length or longer). NaN metrics with a note when no frame (kNone) or fewer
// than 3 frames (kSim3) are available.
TrajectoryErrorMetrics TrajectoryError(const std::vector<Eigen::Matrix4d>& estimate,
                                       const std::vector<bool>& valid,
                                       const std::vector<Eigen::Matrix4d>& reference,
                                       TrajectoryAlignment alignment);

// Ground-truth identity of every detection of a synthetic capture: labels[f][d] = wearer index
// p (0 … P−1), P + b for bystander b, or −1 when no body explains it. A detection belongs to
// the body whose clean COCO-18 projection (reference poses2d for wearers, SynthBystander
// poses2d) is nearest: median pixel distance over the keypoints both have, the smaller of
// as-detected and left/right mirrored (the generator swaps sides), below max_median_px and
// below half the runner-up's (else −1: two bodies overlap too much to say).
std::vector<std::vector<int>> LabelSynthDetections(const SynthCapture& synth,
                                                   double max_median_px = 25.0);

struct AssociationScore {
  std::string person;
  int visible_frames = 0;   // frames where the wearer's own detection exists
  int own_frames = 0;       // of those, the wearer got its own detection
  int wrong_frames = 0;     // frames where the wearer got a detection that is not its own
  int bystander_frames = 0; // of the wrong ones, a bystander's detection
  int unassigned_frames = 0;  // visible frames without any detection assigned
  int camera_invalid_visible = 0;  // visible frames whose camera pose is invalid (never
                                   // associated by the stage)
  double own_fraction() const;     // own / visible (NaN without visible frames)
};

// Per wearer: association.wearers[w].detection against labels (LabelSynthDetections), with
// the camera validity used (empty = all valid).
std::vector<AssociationScore> ScoreAssociation(const AssociationFile& association,
                                               const std::vector<std::vector<int>>& labels,
                                               const std::vector<bool>& camera_valid = {});

// ---- The experiment --------------------------------------------------------------------------

struct VisionAccuracyOptions {
  std::string motion = "builtin:walk";  // synth motion of the wearers
  std::string profile = "realistic";    // synth noise profile: clean | realistic | harsh
  uint64_t seed = 1;                    // synth seed
  int people = 2;                       // wearers, ≥ 1
  int bystanders = 2;                   // ≥ 0
  double seconds = 12.0;                // main capture (AprilTag, association) length (s), > 0
  double video_rate_hz = 15.0;          // frame rate of both captures (Hz), > 0
  int image_width = 640;                // px, ≥ 64
  int image_height = 480;               // px, ≥ 48
  bool apriltag = true;                 // row (a)
  bool apriltag_without_conditioning = true;  // row (a'), after (a): the same capture with
                                              // EstimateBoardPose's conditioning test off
                                              // (max_position_std_m, max_rotation_std_deg =
                                              // ∞), to show what the test removes
  bool association = true;              // rows (c); needs apriltag for its camera row
  bool colmap = true;                   // row (b)
  double colmap_seconds = 2.0;          // COLMAP capture length (s), > 0
  std::string colmap_executable = "colmap";  // bare name ($PATH) or path
  int colmap_threads = -1;              // COLMAP threads per step; −1 = all cores
  int sip_iterations = 20;              // LM iterations per SIP phase, ≥ 1
  bool reference_calibration = false;   // SIP calibrated from the reference motion (an upper
                                        // bound) instead of the declared T-pose + video headings
  std::string work_folder;              // captures, COLMAP runs and, for diagnostics, the SIP
                                        // results, labels.json, camera_apriltag.json and
                                        // association_{apriltag,reference}.json ("" = a temp
                                        // dir, removed)
  bool Check(std::string* problem = nullptr) const;
};

struct TrajectoryRow {
  std::string method;     // "apriltag" / "colmap"
  std::string capture;    // e.g. "12 s, 180 frames, 640x480"
  int frames = 0;         // total
  int valid = 0;          // frames with a pose
  TrajectoryErrorMetrics unaligned, sim3;
  double target_m = 0.0, target_deg = 0.0;  // the targets
  bool skipped = false;   // not run (note says why)
  bool met = false;       // sim3 ATE RMSE ≤ target_m and rotation RMSE ≤ target_deg
  double seconds = 0.0;   // wall time of the stage (s)
  std::string note;
};

struct AssociationRow {
  std::string camera;  // "apriltag" / "reference"
  AssociationScore score;
  bool met = false;    // own_fraction ≥ 0.99 and no wrong frame
};

struct VisionAccuracyReport {
  std::vector<TrajectoryRow> trajectories;
  std::vector<AssociationRow> associations;
  std::string detections_note;  // labelling stats (detections labelled / unlabelled)
};

// Runs the experiment; progress on stderr unless quiet. Throws Error for invalid options;
// stage errors propagate (COLMAP failures are caught into the colmap row's note).
VisionAccuracyReport RunVisionAccuracy(const VisionAccuracyOptions& options, bool quiet = true);
// Markdown tables with units in the header, then one line of settings.
std::string FormatVisionAccuracyTable(const VisionAccuracyReport& report,
                                      const VisionAccuracyOptions& options);
// The same as JSON (NaN as null).
std::string FormatVisionAccuracyJson(const VisionAccuracyReport& report,
                                     const VisionAccuracyOptions& options);

}  // namespace vipcap
