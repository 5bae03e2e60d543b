// `vipcap run`: a capture folder → camera → SIP per wearer → association → fusion → result,
// every stage's output kept in the work folder (docs/pipeline.md).
//
//   OUT/
//   ├─ config.json                 the effective configuration (every option, defaults filled)
//   ├─ stages.json                 per stage: the fingerprint of its inputs and options
//   ├─ camera/camera_trajectory.json  (+ camera/colmap/ for COLMAP)
//   ├─ sip/<person>.npz            SIP result per wearer (the fusion's start)
//   ├─ association.json
//   ├─ result.npz                  the fusion result (3DPW keys + vipcap_ extras)
//   ├─ report.json                 per stage: summaries, residual statistics, timings
//   └─ overlay/ (--overlay)        overlay.avi (fitted bodies over the frames), residuals.png
//
// Resuming: a stage's fingerprint hashes the vipcap build (version + git commit at configure
// time: pipeline/build_id.h.in), its section of the configuration, the contents of the input
// files it reads, and the fingerprints of the stages it depends on. A re-run skips every
// stage whose fingerprint matches stages.json and whose outputs exist, and recomputes from the
// first changed one (--force recomputes everything). Outputs are written atomically.
#pragma once

#include <nlohmann/json.hpp>
#include <string>

#include "fusion/time_offset.h"
#include "pipeline/associate_stage.h"
#include "pipeline/camera_stage.h"
#include "pipeline/fusion_stage.h"
#include "pipeline/heading_stage.h"
#include "pipeline/inertial_stage.h"

namespace vipcap {

// Where the camera trajectory comes from.
enum class RunCameraSource {
  kAprilTag,   // vipcap camera --method apriltag
  kColmap,     // vipcap camera --method colmap (aligned to the board when there is one)
  kGiven,      // a camera_trajectory.json the user gives (RunConfig::trajectory)
  kReference,  // the capture's reference cameras (synthetic experiments: the ideal camera)
};
const char* RunCameraSourceName(RunCameraSource source);
bool ParseRunCameraSource(const std::string& name, RunCameraSource* source);

struct RunConfig {
  RunCameraSource camera = RunCameraSource::kAprilTag;  // camera source
  std::string trajectory;             // kGiven: camera_trajectory.json (relative to the capture)
  // "declared" (default; "auto" is the same): each person's capture.json calibration, else
  // the configuration's declaration (declared_pose / declared_heading). "reference": the capture's reference motion — reads
  // the ground truth, an upper bound for experiments, never a result (labelled in report.json).
  std::string calibration = "declared";
  // For persons whose capture.json declares no calibration: the routine as the configuration
  // declares it (inertial.pose / inertial.heading, with inertial.pose_time_s and pose_window_s);
  // declared_heading "" = none (then such a person is an error).
  std::string declared_pose = "tpose";
  std::string declared_heading;
  CameraStageOptions camera_stage;    // detector, board pose, COLMAP
  InertialStageOptions inertial;      // calibration, SIP
  HeadingStageOptions heading;        // capture.json heading "video" / "shared"
  AssociateStageOptions associate;    // tracklets, association
  TimeOffsetOptions time_offset;      // capture.json "video_time_offset_s": "estimate"
  FusionStageOptions fusion;          // the joint stage
  bool Check(std::string* problem = nullptr) const;
};

// The configuration as JSON (every option, with its value) and back. FromJson starts from the
// defaults and overrides what the JSON has; an unknown key or a wrongly typed value is an
// InputError naming `path` and the key ("fusion.reprojection_sigma_px: expected a number").
nlohmann::json RunConfigToJson(const RunConfig& config);
RunConfig RunConfigFromJson(const nlohmann::json& json, const std::string& path);
// ReadRunConfig also resolves a relative inertial.prior against the file's folder.
RunConfig ReadRunConfig(const std::string& path);
// Documentation of every key (one line each: "fusion.reprojection_sigma_px = 4  # detection
// noise std (px) at confidence 1"), for --print-config and docs/pipeline.md.
std::string DescribeRunConfig(const RunConfig& config);

struct RunOptions {
  std::string out;       // work folder (created)
  bool force = false;    // recompute every stage
  bool overlay = false;  // also write overlay/overlay.avi (bodies over the frames) and
                         // overlay/residuals.png (per-frame 2D residuals), datasets/synth/overlay.h
  bool quiet = false;
};

struct RunStageReport {
  std::string name;      // camera, sip:<person>, associate, fusion
  bool reused = false;   // fingerprint matched: outputs loaded
  double seconds = 0.0;
  std::string brief;
};

struct RunReport {
  std::vector<RunStageReport> stages;
  std::string result_path, report_path;
  double total_s = 0.0;
};

// WORK/sip/<person>.npz (characters other than letters, digits, '-' and '_' become '_').
std::string RunSipResultPath(const std::string& work_folder, const std::string& person);

// Runs (or resumes) the pipeline. InputError for bad input (named), Error for failed stages.
RunReport RunPipeline(const std::string& capture_folder, const RunConfig& config,
                      const RunOptions& options);

}  // namespace vipcap
