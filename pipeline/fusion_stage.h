// The fusion stage: the capture's wearers (their inertial-stage outputs), the camera trajectory
// (camera_trajectory.json) and the association (association.json) → SolveFusion
// (fusion/fusion.h) → one Result with every wearer, the metric camera and the 2D poses
// (docs/fusion.md).
//
//   * state frames: each wearer's inertial-stage frames (rate_hz from its t0); video frame f
//     maps to the state frame nearest capture.VideoFrameTime(f) (SampleVideoFrames), frames
//     outside the IMU recording get no 2D term;
//   * camera link (CameraLink): "reference" trajectories are in F^G (world); metric ones (the
//     AprilTag board, COLMAP aligned to it) are rigid; non-metric COLMAP is a similarity — or
//     as FusionStageOptions::link says;
//   * Result: poses/trans/jointPositions at the video frames, _60Hz at the state frames,
//     cam_poses = the refined metric cam_from_world, campose_valid = camera valid and the frame
//     inside the wearer's recording, poses2d = the associated detection in COCO-18, betas as
//     given (or estimated, below), vipcap_heading_drift per sensor and state frame, residual_stats (names in
//     FusionStatNames()), frame_valid as SIP's, vipcap_joint_std (fusion/uncertainty.h) unless
//     estimate_uncertainty is off or the covariance is rank deficient (report.json says why).
//   * shape (estimate_shape, docs/shape-estimation.md): a wearer without betas in capture.json
//     is solved with β = 0, β is then fitted to the detections with the poses held
//     (fusion/shape_fit.h), the wearer's BodySetup rebuilt with it, and the fusion solved again
//     from the first solution (every wearer warm-started; the estimated wearers' translations
//     moved by the fitted offset). Result.betas holds the estimate; residual_stats then count
//     both solves' iterations and time, with the first solve's initial cost and 2D RMS.
#pragma once

#include <string>
#include <vector>

#include "datasets/formats/capture.h"
#include "datasets/formats/openpose.h"
#include "datasets/formats/result.h"
#include "fusion/fusion.h"
#include "fusion/keypoint_offsets.h"
#include "fusion/shape_fit.h"
#include "fusion/time_offset.h"
#include "pipeline/associate_stage.h"
#include "pipeline/camera_trajectory_io.h"
#include "pipeline/inertial_stage.h"

namespace vipcap {

enum class CameraLinkChoice { kAuto, kWorld, kRigid, kSimilarity };
bool ParseCameraLinkChoice(const std::string& name, CameraLinkChoice* choice);  // auto/world/...
const char* CameraLinkChoiceName(CameraLinkChoice choice);

struct FusionStageOptions {
  FusionOptions fusion;                           // the solver
  CameraLinkChoice link = CameraLinkChoice::kAuto;  // see the header comment
  std::string prior = "default";                  // pose prior ("default" or a JSON file);
                                                  // `vipcap run` sets it to inertial.prior
  // Wearers without betas in capture.json: estimate β from the video (a shape fit and a second
  // fusion solve: about twice the fusion time). Off: β = 0 (the model's mean shape).
  bool estimate_shape = true;
  // Detected surface keypoints also reprojected, as points on the head and feet (comma-separated
  // OpenPose names: Nose, LEye, REye, LEar, REar, LHeel, RHeel, LSmallToe, RSmallToe;
  // body/surface_keypoints.h); their joints become active. Empty: none. The feet by default:
  // CMU bench 18.8 / 15.1 → 18.0 / 14.4 mm, demo 36.7 / 32.0 → 36.7 / 31.7. The face points
  // help on CMU (all nine: 16.3 / 13.7) but pull the demo's neck off (40.3 / 34.9), so they are
  // opt-in (docs/fusion.md, "Status").
  std::string surface_keypoints = "LHeel,RHeel,LSmallToe,RSmallToe";
  // Its size and priors; the reprojection σ, Huber threshold, keypoint confidence and threads are
  // taken from `fusion` (the same 2D term as the fusion's).
  ShapeFitOptions shape;
  // The keypoint model (fusion/keypoint_offsets.h): after the solve (and the shape fit), estimate
  // per wearer and joint the offset of the detector's keypoint from the joint, then solve again
  // with it. Off: every keypoint at its joint. Its reprojection σ, Huber threshold and keypoint
  // confidence are taken from `fusion`.
  bool estimate_keypoint_offsets = false;
  int keypoint_offset_rounds = 1;  // estimate-and-solve rounds, ≥ 1
  KeypointOffsetOptions keypoint_offsets;
  bool Check(std::string* problem = nullptr) const;
};

// Where a wearer's shape came from.
enum class ShapeSource {
  kCapture,    // capture.json's betas
  kEstimated,  // fitted to the video (estimate_shape)
  kZero,       // none given, not estimated (off, or too few detections): β = 0
};
const char* ShapeSourceName(ShapeSource source);  // "capture" / "estimated" / "zero"

// The link `auto` picks for a trajectory.
CameraLink AutoCameraLink(const CameraTrajectoryFile& trajectory);
// The link a choice gives for a trajectory (auto: AutoCameraLink).
CameraLink ResolveCameraLink(CameraLinkChoice choice, const CameraTrajectoryFile& trajectory);

struct FusionStageOutput {
  Result result;       // every wearer of `inertial`, in that order
  FusionOutput fusion;  // the final solve
  CameraLink link = CameraLink::kRigid;
  std::vector<ShapeSource> shape_source;  // per wearer
  // When a shape was fitted: the fit (wearers with kEstimated or a failed fit; ids say which)
  // and the summary of the first, β = 0, solve. Else empty / default.
  ShapeFitOutput shape;
  bool shape_fitted = false;
  bool solved_twice = false;  // a shape was estimated: `fusion` is the second solve
  FusionSummary first_solve;  // then: the first (β = 0) solve's summary
  std::vector<KeypointOffsetResult> keypoint_offsets;  // per wearer, when estimated (then
                                                       // `fusion` is the solve with them)
};

// inertial: one inertial-stage output per wearer (any subset of the capture's persons, each at
// most once); association must have an entry for each; frames = the capture's detections
// (ReadCaptureDetections), for poses2d. InputError naming the trajectory/association when their
// frame counts differ from the capture's video.
FusionStageOutput RunFusionStage(const Capture& capture,
                                 const std::vector<const InertialStageOutput*>& inertial,
                                 const CameraTrajectoryFile& trajectory,
                                 const AssociationFile& association,
                                 const std::vector<FrameDetections>& frames,
                                 const FusionStageOptions& options, bool quiet = true);

// The IMU-to-video offset of a capture from its data (fusion/time_offset.h): every wearer's limb
// tracking sensors (raw orientations: no calibration needed) against the tracklets of the
// detections (BuildTracklets on DetectionToSmplJoints), wearers unknown. Progress on stderr.
TimeOffsetResult EstimateCaptureTimeOffset(const Capture& capture,
                                           const TimeOffsetOptions& options = {},
                                           bool quiet = true);

// residual_stats names of a fusion result (per person).
const std::vector<std::string>& FusionStatNames();

}  // namespace vipcap
