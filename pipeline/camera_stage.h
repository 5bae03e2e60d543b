// The camera stage (`vipcap camera`): one cam_from_world per video frame of a capture, from the
// AprilTag board (metric, in the board's frame F^W) or from COLMAP (docs/camera-trajectory.md).
//
//  * apriltag: each frame is read as grayscale, tags detected (vision/apriltag_detector.h) and
//    the pose estimated against the capture's board with its camera.yaml K and distortion
//    (vision/board_pose.h). A frame without enough good tags is invalid (identity, valid = false).
//  * colmap: COLMAP on the frames folder with the known intrinsics held fixed
//    (vision/colmap_runner.h); registered images map to their video frames. With a board, the
//    COLMAP poses are brought into F^W by a Sim(3) fitted to the frames valid in the AprilTag
//    trajectory too: rotation from the orientations (chordal mean), scale and translation from
//    the centres (metric = true). Centres alone (Umeyama) leave the rotation about a nearly
//    straight camera path undetermined. Without a board the poses stay in COLMAP's gauge
//    (metric = false: unknown origin, orientation and scale).
#pragma once

#include <string>
#include <vector>

#include "datasets/formats/capture.h"
#include "pipeline/camera_trajectory_io.h"
#include "vision/apriltag_detector.h"
#include "vision/board_pose.h"
#include "vision/colmap_runner.h"

namespace vipcap {

enum class CameraMethod { kAprilTag, kColmap };
const char* CameraMethodName(CameraMethod method);  // "apriltag" / "colmap"
bool ParseCameraMethod(const std::string& name, CameraMethod* method);

struct CameraStageOptions {
  CameraMethod method = CameraMethod::kAprilTag;  // how poses are found
  AprilTagDetectorOptions detector;               // tag detection (family taken from the board)
  BoardPoseOptions board_pose;                    // per-frame pose from the tags
  ColmapRunnerOptions colmap;                     // COLMAP runner (known intrinsics set here)
  std::string work_folder;                        // COLMAP work folder (must not hold a run);
                                                  // required for kColmap
  // COLMAP with a board: a model whose Sim(3) fit to the board's centres is worse than both
  // twisted_min_rmse_m and twisted_path_fraction of the path's extent is "twisted" (a wrong
  // initial pair: orientations ~125° off, docs/camera-trajectory.md). The mapper is then run
  // again on the same database, retry k with random seed + k and the initial-pair angle × 2^k
  // up to 16° (RemapColmap, folders <work>/retry<k>), up to colmap_retries times, until a model
  // fits; the best fit is kept, and a retry whose mapper fails is skipped.
  int colmap_retries = 3;
  double twisted_min_rmse_m = 0.02;    // m
  double twisted_path_fraction = 0.05;  // of the path's extent
  // AprilTag: the per-frame board poses smoothed in time (vision/camera_smoothing.h; on by
  // default: it halves the synthetic captures' camera error and the fused joints' jitter). The
  // valid flags stay; COLMAP's bundle-adjusted poses are not smoothed.
  CameraSmoothingOptions smoothing;
  bool Check(std::string* problem = nullptr) const;
};

struct CameraStageSummary {
  int num_frames = 0;
  int num_valid = 0;
  double rms_px = 0.0;          // RMS over valid frames of the per-frame RMS (px); NaN if none
  int apriltag_valid = 0;       // valid AprilTag frames (apriltag, or colmap with a board)
  int colmap_registered = 0;    // colmap: images in the model
  int colmap_mapper_runs = 0;   // colmap: mapper runs (1 + retries of a twisted model)
  double alignment_rmse_m = 0;  // colmap with a board: Sim(3) centre residual (m), else NaN
  double alignment_scale = 0;   // colmap with a board: metres per COLMAP unit, else NaN
  std::string colmap_report;    // ColmapRunSummary::BriefReport() (colmap only)
  std::string note;             // e.g. "not metric: COLMAP's gauge (no board)"
  std::string smoothing;        // CameraSmoothingSummary::BriefReport() (apriltag, when on)
  std::string BriefReport() const;  // one line
};

struct CameraStageOutput {
  CameraTrajectoryFile trajectory;
  CameraStageSummary summary;
};

// Error of a trajectory against reference cam_from_world poses in the same world frame, with no
// alignment (what a metric AprilTag trajectory promises: the board corners are in the world).
// Over frames valid in `trajectory` with a finite reference; NaN metrics when there is none.
struct UnalignedTrajectoryError {
  int frames = 0;                  // frames compared
  double ate_rmse_m = 0.0;         // sqrt(mean |c − c_ref|²), c = −Rᵀ t (m)
  double ate_max_m = 0.0;          // max |c − c_ref| (m)
  double rotation_rmse_deg = 0.0;  // sqrt(mean angle(R R_refᵀ)²) (deg)
  double rotation_max_deg = 0.0;   // (deg)
};
UnalignedTrajectoryError CompareUnaligned(const CameraTrajectoryFile& trajectory,
                                          const std::vector<Eigen::Matrix4d>& reference);

// The AprilTag trajectory of the capture (requires video frames, camera.yaml and board.json;
// InputError naming capture.json otherwise; an unreadable frame file is an InputError naming it).
// Progress "[camera] frame x/N" on stderr unless quiet.
CameraTrajectoryFile RunAprilTagTrajectory(const Capture& capture,
                                           const CameraStageOptions& options, bool quiet);

// The whole stage. Throws InputError for a capture without video frames or camera.yaml, a
// missing board for apriltag, or no valid frame; COLMAP failures propagate the runner's Error.
CameraStageOutput RunCameraStage(const Capture& capture, const CameraStageOptions& options,
                                 bool quiet);

}  // namespace vipcap
