// The configuration of `vipcap run`: every stage's options in one struct, as JSON (config.json,
// --config) and back, described key by key (--print-config, docs/pipeline.md).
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

}  // namespace vipcap
