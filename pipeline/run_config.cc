#include "pipeline/run_config.h"

#include <cstdio>
#include <filesystem>
#include <functional>
#include <set>

#include "core/error.h"
#include "core/file_util.h"

namespace vipcap {

namespace fs = std::filesystem;

namespace {

// ---- Configuration binding ---------------------------------------------------------------------
// One visitor over every option: to JSON, from JSON (unknown keys rejected), and described.
class Binder {
 public:
  enum class Mode { kToJson, kFromJson, kDescribe };
  Binder(Mode mode, nlohmann::json* json, std::string path, std::string prefix, std::string* doc)
      : mode_(mode), json_(json), path_(std::move(path)), prefix_(std::move(prefix)), doc_(doc) {}

  template <typename T>
  void Field(const char* key, T& value, const char* comment) {
    known_.insert(key);
    const std::string full = prefix_ + key;
    switch (mode_) {
      case Mode::kToJson: (*json_)[key] = value; break;
      case Mode::kDescribe: Describe(full, nlohmann::json(value).dump(), comment); break;
      case Mode::kFromJson:
        if (json_->contains(key)) {
          const nlohmann::json& v = (*json_)[key];
          if constexpr (std::is_same_v<T, bool>) {
            if (!v.is_boolean()) throw InputError(path_, full, ": expected true or false");
            value = v.get<bool>();
          } else if constexpr (std::is_integral_v<T>) {
            if (!v.is_number_integer()) throw InputError(path_, full, ": expected an integer");
            value = v.get<T>();
          } else if constexpr (std::is_floating_point_v<T>) {
            if (!v.is_number()) throw InputError(path_, full, ": expected a number");
            value = v.get<T>();
          } else {
            if (!v.is_string()) throw InputError(path_, full, ": expected a string");
            value = v.get<std::string>();
          }
        }
        break;
    }
  }

  // An enum through its name and parser.
  template <typename E>
  void Enum(const char* key, E& value, const char* comment, const char* (*name)(E),
            bool (*parse)(const std::string&, E*), const char* choices) {
    known_.insert(key);
    const std::string full = prefix_ + key;
    switch (mode_) {
      case Mode::kToJson: (*json_)[key] = name(value); break;
      case Mode::kDescribe:
        Describe(full, StrCat("\"", name(value), "\""), StrCat(comment, " (", choices, ")").c_str());
        break;
      case Mode::kFromJson:
        if (json_->contains(key)) {
          const nlohmann::json& v = (*json_)[key];
          if (!v.is_string() || !parse(v.get<std::string>(), &value)) {
            throw InputError(path_, full, ": expected one of ", choices);
          }
        }
        break;
    }
  }

  // A nested section: fn(Binder&) binds its fields.
  void Section(const char* key, const std::function<void(Binder&)>& fn) {
    known_.insert(key);
    nlohmann::json child = nlohmann::json::object();
    if (mode_ == Mode::kFromJson) {
      if (!json_->contains(key)) return;
      child = (*json_)[key];
      if (!child.is_object()) throw InputError(path_, prefix_ + key, ": expected an object");
    }
    Binder sub(mode_, &child, path_, prefix_ + key + ".", doc_);
    fn(sub);
    sub.Finish();
    if (mode_ == Mode::kToJson) (*json_)[key] = child;
  }

  void Finish() const {
    if (mode_ != Mode::kFromJson) return;
    for (auto it = json_->begin(); it != json_->end(); ++it) {
      if (!known_.count(it.key())) {
        std::string list;
        for (const std::string& k : known_) list += (list.empty() ? "" : ", ") + k;
        throw InputError(path_, prefix_ + it.key(), ": unknown key (known here: ", list, ")");
      }
    }
  }

 private:
  void Describe(const std::string& key, const std::string& value, const char* comment) {
    char line[512];
    std::snprintf(line, sizeof(line), "%-52s # %s\n", (key + " = " + value).c_str(), comment);
    *doc_ += line;
  }
  Mode mode_;
  nlohmann::json* json_;
  std::string path_, prefix_;
  std::string* doc_;
  std::set<std::string> known_;
};

const char* MatcherName(ColmapMatcher m) { return m == ColmapMatcher::kSequential ? "sequential" : "exhaustive"; }
bool ParseMatcher(const std::string& s, ColmapMatcher* m) {
  if (s == "sequential") *m = ColmapMatcher::kSequential;
  else if (s == "exhaustive") *m = ColmapMatcher::kExhaustive;
  else return false;
  return true;
}
const char* PnpName(AbsolutePoseMethod m) { return m == AbsolutePoseMethod::kP3PKneip ? "p3p" : "epnp"; }
bool ParsePnp(const std::string& s, AbsolutePoseMethod* m) {
  if (s == "p3p") *m = AbsolutePoseMethod::kP3PKneip;
  else if (s == "epnp") *m = AbsolutePoseMethod::kEPnP;
  else return false;
  return true;
}

// The "camera_stage" section.
void BindCameraStage(Binder& s, RunConfig& c) {
  s.Section("detector", [&](Binder& d) {
    AprilTagDetectorOptions& o = c.camera_stage.detector;
    d.Field("decimate", o.decimate, "AprilTag quad decimation (1 = full resolution, 0 = auto: 1 below 480 px, else 2)");
    d.Field("sigma", o.sigma, "Gaussian blur before segmentation (px)");
    d.Field("refine", o.refine, "snap quad edges to gradients");
    d.Field("decode_sharpening", o.decode_sharpening, "payload sharpening");
    d.Field("max_hamming", o.max_hamming, "bit errors corrected (0-2)");
    d.Field("threads", o.threads, "libapriltag threads");
  });
  s.Section("board_pose", [&](Binder& d) {
    BoardPoseOptions& o = c.camera_stage.board_pose;
    d.Field("min_tags", o.min_tags, "tags a frame needs for a pose");
    d.Field("max_hamming", o.max_hamming, "detections with more corrected bits ignored");
    d.Field("min_decision_margin", o.min_decision_margin, "detections below ignored");
    d.Enum("method", o.method, "RANSAC minimal solver", PnpName, ParsePnp, "p3p, epnp");
    d.Field("ransac_threshold_px", o.ransac_threshold_px, "inlier reprojection error (px)");
    d.Field("ransac_max_iterations", o.ransac_max_iterations, "RANSAC iteration cap");
    d.Field("huber_px", o.huber_px, "refinement Huber scale (px)");
    d.Field("max_rms_px", o.max_rms_px, "refined RMS above -> frame invalid (px)");
  });
  s.Section("smoothing", [&](Binder& d) {
    CameraSmoothingOptions& o = c.camera_stage.smoothing;
    d.Field("enabled", o.enabled, "smooth the AprilTag poses in time");
    d.Field("position_sigma_m", o.position_sigma_m, "measured centre noise (m)");
    d.Field("rotation_sigma_deg", o.rotation_sigma_deg, "measured rotation noise (deg)");
    d.Field("acceleration_sigma_mps2", o.acceleration_sigma_mps2, "camera acceleration std (m/s^2)");
    d.Field("angular_acceleration_sigma_degps2", o.angular_acceleration_sigma_degps2,
            "camera angular acceleration std (deg/s^2)");
    d.Field("max_iterations", o.max_iterations, "LM iterations");
  });
  s.Section("colmap", [&](Binder& d) {
    ColmapRunnerOptions& o = c.camera_stage.colmap;
    d.Field("colmap", o.colmap, "COLMAP executable (name on $PATH or a path)");
    d.Field("max_image_size", o.max_image_size, "longest image side for SIFT (px)");
    d.Enum("matcher", o.matcher, "feature matching", MatcherName, ParseMatcher, "sequential, exhaustive");
    d.Field("sequential_overlap", o.sequential_overlap, "successors matched (sequential)");
    d.Field("init_min_tri_angle_deg", o.init_min_tri_angle_deg, "initial pair min triangulation angle (deg)");
    d.Field("init_min_num_inliers", o.init_min_num_inliers, "initial pair min inliers");
    d.Field("abs_pose_min_num_inliers", o.abs_pose_min_num_inliers, "2D-3D inliers to register an image");
    d.Field("min_registered_fraction", o.min_registered_fraction, "registered fraction below -> error");
    d.Field("num_threads", o.num_threads, "threads per COLMAP step (-1 = all cores)");
    d.Field("random_seed", o.random_seed, "mapper RANSAC seed");
    d.Field("retries", c.camera_stage.colmap_retries, "mapper re-runs of a twisted model (seed + k, angle x 2^k up to 16 deg)");
    d.Field("twisted_min_rmse_m", c.camera_stage.twisted_min_rmse_m, "board fit above this and ...");
    d.Field("twisted_path_fraction", c.camera_stage.twisted_path_fraction, "... above this fraction of the path -> twisted");
  });
}

// The "inertial" section.
void BindInertial(Binder& s, RunConfig& c) {
  InertialStageOptions& o = c.inertial;
  s.Field("rate_hz", o.rate_hz, "solver and _60Hz output rate (Hz)");
  s.Field("reference_seconds", o.reference_seconds, "calibration = reference: segment length (s)");
  s.Field("prior", o.prior, "pose prior of SIP and the fusion: default or a prior JSON");
  s.Field("pose", c.declared_pose, "for persons capture.json declares no calibration: the still pose (tpose, apose, npose, FILE.npy)");
  s.Field("heading", c.declared_heading, "... and its heading (video, shared, aligned:S@T, forward:S:x,y,z, given:FILE; \"\" = none)");
  s.Field("pose_time_s", o.calibration.pose_time_s, "... start of the still pose (IMU clock, s)");
  s.Field("pose_window_s", o.calibration.pose_window_s, "... averaging window (s)");
  s.Field("estimate_acc_bias", o.calibration.estimate_acc_bias, "accelerometer bias from still windows");
  s.Section("sip", [&](Binder& d) {
    SipOptions& p = o.sip;
    d.Enum("mode", p.mode, "inertial solver", SipModeName, ParseSipMode, "sop, sip");
    d.Enum("solver", p.solver, "normal equations", SipSolverName, ParseSipSolver, "banded, ceres");
    d.Field("orientation_sigma_deg", p.orientation_sigma_deg, "orientation residual std (deg)");
    d.Field("acceleration_sigma_mps2", p.acceleration_sigma_mps2, "acceleration residual std (m/s^2)");
    d.Field("prior_weight", p.prior_weight, "pose prior weight");
    d.Field("limit_sigma_rad", p.limit_sigma_rad, "joint-limit violation std (rad)");
    d.Field("velocity_sigma_mps", p.velocity_sigma_mps, "translation smoothness std (m/s)");
    d.Field("iterations", p.iterations, "LM iterations (SIP phase)");
    d.Field("sop_iterations", p.sop_iterations, "LM iterations (SOP start)");
    d.Field("num_threads", p.num_threads, "threads");
  });
}

// The "associate" section.
void BindAssociate(Binder& s, RunConfig& c) {
  s.Section("tracklets", [&](Binder& d) {
    TrackletOptions& o = c.associate.tracklets;
    d.Field("min_confidence", o.min_confidence, "keypoints usable above this confidence");
    d.Field("min_keypoints", o.min_keypoints, "detections with fewer usable keypoints ignored");
    d.Field("max_distance_px", o.max_distance_px, "link gate: mean keypoint distance (px)");
    d.Field("max_gap_frames", o.max_gap_frames, "frames a tracklet may skip");
    d.Field("ambiguity_ratio", o.ambiguity_ratio, "competitor within ratio splits the tracklet");
  });
  s.Section("association", [&](Binder& d) {
    AssociationOptions& o = c.associate.association;
    d.Field("max_cost", o.max_cost, "tracklets costing more for every wearer stay unassigned");
    d.Field("relative_max_cost", o.relative_max_cost, "multiple of the wearer's typical cost");
    d.Field("min_adaptive_max_cost", o.min_adaptive_max_cost, "floor of the adaptive threshold");
    d.Field("out_of_view_cost", o.out_of_view_cost, "cost when the wearer is predicted out of view");
    d.Field("min_evidence_frames", o.min_evidence_frames, "tracklets with fewer frames stay unassigned");
    d.Field("translation_weight", o.translation_weight,
            "position consistency within a tracklet (0 = off)");
    d.Field("continuity_weight", o.continuity_weight,
            "position continuity between a wearer's tracklets (0 = off)");
    d.Field("offset_tolerance_m", o.offset_tolerance_m, "position change free of cost (m)");
    d.Field("offset_scale_m", o.offset_scale_m, "excess position change at which a term is 1 (m)");
    d.Field("offset_drift_mps", o.offset_drift_mps, "allowed drift of the wearer trajectory (m/s)");
    d.Field("offset_window_s", o.offset_window_s,
            "position consistency judged in windows of this length (s; 0 = whole tracklet)");
    d.Field("bridge_max_frames", o.bridge_max_frames,
            "gap filling: longest fragment given by position (0 = off)");
    d.Field("bridge_by_position", o.bridge_by_position,
            "gap filling by position (pass 3; off for trajectories without a scale)");
    d.Field("bridge_max_gap_frames", o.bridge_max_gap_frames,
            "gap filling: frames to the wearer's neighbouring tracklet");
    d.Field("bridge_max_jump_cost", o.bridge_max_jump_cost,
            "gap filling: position jump allowed, in [0, 1]");
    d.Field("bridge_max_px", o.bridge_max_px, "gap filling: reprojection gate (px)");
    d.Field("continuity_max_px", o.continuity_max_px, "2D continuity filling: gate per frame of gap (px; 0 = off)");
    d.Field("continuity_ratio", o.continuity_ratio, "2D continuity: other detections this much further");
    d.Field("continuity_min_keypoints", o.continuity_min_keypoints, "2D continuity: keypoints compared");
  });
}

// The "heading" section.
void BindHeading(Binder& s, RunConfig& c) {
  HeadingStageOptions& o = c.heading;
  s.Field("min_tracklet_frames", o.min_tracklet_frames, "shorter tracklets are no candidates for a wearer");
  s.Field("join_cost_ratio", o.join_cost_ratio, "further tracklets join when they fit this well");
  s.Field("grid_steps", o.fit.grid_steps, "grid over each angle before refinement");
  s.Field("grid_max_frames", o.fit.grid_max_frames, "frames the grid evaluates");
  s.Field("robust_scale_deg", o.fit.robust_scale_deg, "Cauchy scale of the limb direction residual (deg)");
  s.Field("shared_spread_deg", o.fit.shared_spread_deg, "shared: std of each sensor's heading about the suit's (deg; 0 = one heading)");
  s.Field("prior_weight", o.fit.prior_weight, "weight of the anatomical yaw prior per frame");
  s.Field("min_confidence", o.fit.min_confidence, "keypoints usable above this confidence");
  s.Field("min_limb_px", o.fit.min_limb_px, "shorter detected limbs are no evidence (px)");
  s.Field("warn_rms_deg", o.warn_rms_deg, "warn above this limb residual RMS (deg)");
  s.Field("warn_spread_deg", o.warn_spread_deg, "shared: warn when single-sensor fits disagree by more (deg)");
}

// The "time_offset" section.
void BindTimeOffset(Binder& s, RunConfig& c) {
  TimeOffsetOptions& o = c.time_offset;
  s.Field("search_min_s", o.search_min_s, "smallest candidate offset (s)");
  s.Field("search_max_s", o.search_max_s, "largest candidate offset (s)");
  s.Field("step_s", o.step_s, "grid step (s; 0 = the IMU's sample interval)");
  s.Field("rate_span_s", o.rate_span_s, "angular speed over this span (s)");
  s.Field("min_confidence", o.min_confidence, "keypoints usable above this confidence");
  s.Field("min_segment_px", o.min_segment_px, "shorter 2D limb segments give no direction (px)");
  s.Field("min_peak_correlation", o.min_peak_correlation, "lower peaks fail");
  s.Field("peak_exclusion_s", o.peak_exclusion_s, "second peak searched farther than this (s)");
  s.Field("max_second_peak_ratio", o.max_second_peak_ratio,
          "higher second peaks fail as ambiguous (periodic motion)");
}

// The "fusion" section.
void BindFusion(Binder& s, RunConfig& c) {
  FusionOptions& o = c.fusion.fusion;
  s.Enum("link", c.fusion.link, "camera trajectory to IMU world", CameraLinkChoiceName,
         ParseCameraLinkChoice, "auto, world, rigid, similarity");
  s.Field("orientation_sigma_deg", o.orientation_sigma_deg, "orientation residual std (deg)");
  s.Field("acceleration_sigma_mps2", o.acceleration_sigma_mps2, "acceleration residual std (m/s^2)");
  s.Field("prior_weight", o.prior_weight, "pose prior weight");
  s.Field("limit_sigma_rad", o.limit_sigma_rad, "joint-limit violation std (rad)");
  s.Field("velocity_sigma_mps", o.velocity_sigma_mps, "translation smoothness std (m/s)");
  s.Field("pose_acceleration_sigma_radps2", o.pose_acceleration_sigma_radps2,
          "joint angular-acceleration prior std (rad/s^2), <= 0: none");
  s.Field("reprojection_sigma_px", o.reprojection_sigma_px, "detection noise std at confidence 1 (px)");
  s.Field("reprojection_huber", o.reprojection_huber, "Huber threshold (in sigmas)");
  s.Field("min_keypoint_confidence", o.min_keypoint_confidence, "keypoints below are not used");
  s.Field("estimate_heading_drift", o.estimate_heading_drift, "estimate per-sensor heading drift");
  s.Field("heading_smoothness_interval_s", o.heading_smoothness_interval_s,
          "interval h of the heading smoothness prior (s)");
  s.Field("heading_smoothness_deg", o.heading_smoothness_deg, "std of the drift's second difference over h (deg)");
  s.Field("heading_prior_deg", o.heading_prior_deg, "std of the drift around 0, per h (deg)");
  s.Field("heading_anchor_first_knot", o.heading_anchor_first_knot, "hold each sensor's drift at frame 0 at 0 (the calibration's heading)");
  s.Field("heading_per_person", o.heading_per_person, "one heading drift per person instead of per sensor");
  s.Field("heading_sensors", o.heading_sensors,
          "sensors whose heading drift is estimated: observed (the video sees their heading), "
          "all, or comma-separated sensor names");
  s.Field("heading_min_detected_fraction", o.heading_min_detected_fraction,
          "observed: each point detected in at least this fraction of the wearer's frames");
  s.Field("refine_camera", o.refine_camera, "camera poses are parameters");
  s.Field("camera_rotation_sigma_deg", o.camera_rotation_sigma_deg, "camera prior std (deg)");
  s.Field("camera_position_sigma_m", o.camera_position_sigma_m, "camera centre prior std (m)");
  s.Field("estimate_uncertainty", o.estimate_uncertainty, "per-joint position std (vipcap_joint_std)");
  s.Field("use_imu", o.use_imu, "IMU terms (false: video-only fitting, link world)");
  s.Field("video_start_headings", o.video_start.headings, "video-only start: heading candidates");
  s.Field("iterations", o.iterations, "LM iterations");
  s.Enum("solver", o.solver, "normal equations (banded falls back to ceres with "
         "refine_camera)", SipSolverName, ParseSipSolver, "banded, ceres");
  s.Field("num_threads", o.num_threads, "threads");
  s.Field("multiplicative_rotation_steps", o.multiplicative_rotation_steps,
          "joint rotations step as Log(Exp(theta) Exp(delta))");
  s.Field("verbose", o.verbose, "one line per LM iteration on stderr");
  s.Field("surface_keypoints", c.fusion.surface_keypoints,
          "surface keypoints also reprojected (comma-separated OpenPose names; empty: none)");
  s.Field("estimate_shape", c.fusion.estimate_shape,
          "wearers without betas: estimate them from the video (a second solve)");
  s.Field("shape_num_betas", c.fusion.shape.num_betas, "betas estimated: the first K (-1 = all)");
  s.Field("shape_prior_sigma", c.fusion.shape.beta_prior_sigma, "std of the Gaussian prior on each beta");
  s.Field("estimate_keypoint_offsets", c.fusion.estimate_keypoint_offsets,
          "keypoint model: estimate each detector keypoint's offset from its joint, then solve again");
  s.Field("keypoint_offset_rounds", c.fusion.keypoint_offset_rounds,
          "keypoint model: estimate-and-solve rounds (each one more solve)");
  s.Field("keypoint_offset_sigma_m", c.fusion.keypoint_offsets.prior_sigma_m,
          "std of each keypoint offset component around 0 (m)");
  s.Field("keypoint_offset_min_frames", c.fusion.keypoint_offsets.min_observations,
          "frames a keypoint needs for an offset (fewer: at its joint)");
}

// Every option of the run configuration, in config.json's order.
void BindConfig(Binder& b, RunConfig& c) {
  b.Enum("camera", c.camera, "camera trajectory source", RunCameraSourceName, ParseRunCameraSource,
         "apriltag, colmap, given, reference");
  b.Field("trajectory", c.trajectory, "camera = given: camera_trajectory.json (relative to the capture)");
  b.Field("calibration", c.calibration,
          "IMU calibration: declared (capture.json persons[i].calibration, else inertial.pose + inertial.heading), "
          "reference (the ground truth's motion: an upper bound, never a result); auto = declared");
  b.Section("camera_stage", [&](Binder& s) { BindCameraStage(s, c); });
  b.Section("inertial", [&](Binder& s) { BindInertial(s, c); });
  b.Section("associate", [&](Binder& s) { BindAssociate(s, c); });
  b.Section("heading", [&](Binder& s) { BindHeading(s, c); });
  b.Section("time_offset", [&](Binder& s) { BindTimeOffset(s, c); });
  b.Section("fusion", [&](Binder& s) { BindFusion(s, c); });
}

}  // namespace

const char* RunCameraSourceName(RunCameraSource source) {
  switch (source) {
    case RunCameraSource::kAprilTag: return "apriltag";
    case RunCameraSource::kColmap: return "colmap";
    case RunCameraSource::kGiven: return "given";
    case RunCameraSource::kReference: return "reference";
  }
  return "?";
}

bool ParseRunCameraSource(const std::string& name, RunCameraSource* source) {
  if (name == "apriltag") *source = RunCameraSource::kAprilTag;
  else if (name == "colmap") *source = RunCameraSource::kColmap;
  else if (name == "given") *source = RunCameraSource::kGiven;
  else if (name == "reference") *source = RunCameraSource::kReference;
  else return false;
  return true;
}

bool RunConfig::Check(std::string* problem) const {
  auto fail = [&](const std::string& what) {
    if (problem) *problem = what;
    return false;
  };
  std::string sub;
  if (camera == RunCameraSource::kGiven && trajectory.empty()) {
    return fail("camera = given needs trajectory (a camera_trajectory.json)");
  }
  if (calibration != "auto" && calibration != "reference" && calibration != "declared") {
    return fail("calibration must be auto, reference or declared");
  }
  if (!inertial.Check(&sub)) return fail("inertial." + sub);
  if (!associate.Check(&sub)) return fail("associate." + sub);
  if (!heading.Check(&sub)) return fail("heading." + sub);
  if (!time_offset.Check(&sub)) return fail("time_offset." + sub);
  if (!fusion.Check(&sub)) return fail("fusion." + sub);
  return true;
}

nlohmann::json RunConfigToJson(const RunConfig& config) {
  RunConfig copy = config;
  nlohmann::json json = nlohmann::json::object();
  Binder b(Binder::Mode::kToJson, &json, "", "", nullptr);
  BindConfig(b, copy);
  return json;
}

RunConfig RunConfigFromJson(const nlohmann::json& json, const std::string& path) {
  if (!json.is_object()) throw InputError(path, "expected a JSON object");
  RunConfig config;
  nlohmann::json copy = json;
  Binder b(Binder::Mode::kFromJson, &copy, path, "", nullptr);
  BindConfig(b, config);
  b.Finish();
  std::string problem;
  if (!config.Check(&problem)) throw InputError(path, problem);
  return config;
}

RunConfig ReadRunConfig(const std::string& path) {
  std::error_code ec;
  if (!fs::exists(path, ec)) throw InputError(path, "no such file (--config)");
  nlohmann::json json;
  try {
    json = nlohmann::json::parse(ReadFileText(path));
  } catch (const nlohmann::json::parse_error& e) {
    throw InputError(path, "not valid JSON: ", e.what());
  }
  RunConfig config = RunConfigFromJson(json, path);
  // File paths in a configuration file are relative to its folder (as capture.json's are to
  // the capture's), so a run.json next to its prior works from any working directory.
  if (config.inertial.prior != "default" && fs::path(config.inertial.prior).is_relative()) {
    config.inertial.prior = (fs::path(path).parent_path() / config.inertial.prior).lexically_normal().string();
  }
  return config;
}

std::string DescribeRunConfig(const RunConfig& config) {
  RunConfig copy = config;
  std::string doc;
  nlohmann::json unused;
  Binder b(Binder::Mode::kDescribe, &unused, "", "", &doc);
  BindConfig(b, copy);
  return doc;
}

}  // namespace vipcap
