#include "pipeline/run_pipeline.h"

#include <cctype>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <functional>
#include <set>
#include <sstream>

#include "core/error.h"
#include "core/file_util.h"
#include "core/progress.h"
#include "body/builtin_model.h"
#include "body/model_io.h"
#include "datasets/synth/overlay.h"
#include "datasets/formats/result.h"
#include "pipeline/build_id.h"  // generated (pipeline/CMakeLists.txt)
#include "vision/frame_source.h"

namespace vipcap {

namespace fs = std::filesystem;

namespace {

constexpr const char* kStage = "run";

double Seconds(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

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

void BindConfig(Binder& b, RunConfig& c) {
  b.Enum("camera", c.camera, "camera trajectory source", RunCameraSourceName, ParseRunCameraSource,
         "apriltag, colmap, given, reference");
  b.Field("trajectory", c.trajectory, "camera = given: camera_trajectory.json (relative to the capture)");
  b.Field("calibration", c.calibration,
          "IMU calibration: declared (capture.json persons[i].calibration, else inertial.pose + inertial.heading), "
          "reference (the ground truth's motion: an upper bound, never a result); auto = declared");
  b.Section("camera_stage", [&](Binder& s) {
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
  });
  b.Section("inertial", [&](Binder& s) {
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
  });
  b.Section("associate", [&](Binder& s) {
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
  });
  b.Section("heading", [&](Binder& s) {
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
  });
  b.Section("time_offset", [&](Binder& s) {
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
  });
  b.Section("fusion", [&](Binder& s) {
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
  });
}

// ---- Fingerprints ------------------------------------------------------------------------------
class Fingerprint {
 public:
  // Every fingerprint starts with the build: another vipcap build recomputes every stage.
  Fingerprint() { Add(VIPCAP_BUILD_ID); }
  void Add(const std::string& text) {
    for (unsigned char c : text) hash_ = (hash_ ^ c) * 1099511628211ULL;
    hash_ = (hash_ ^ 0xff) * 1099511628211ULL;  // separator
  }
  void AddFile(const std::string& path) {
    Add(path);
    std::error_code ec;
    if (!fs::exists(path, ec)) {
      Add("<missing>");
      return;
    }
    if (fs::is_directory(path, ec)) {
      std::vector<std::string> names;
      for (const auto& e : fs::directory_iterator(path)) names.push_back(e.path().string());
      std::sort(names.begin(), names.end());
      for (const auto& n : names) AddFile(n);
      return;
    }
    const std::vector<uint8_t> bytes = ReadFileBytes(path);
    Add(std::string(bytes.begin(), bytes.end()));
  }
  std::string Hex() const {
    char buf[17];
    std::snprintf(buf, sizeof(buf), "%016llx", static_cast<unsigned long long>(hash_));
    return buf;
  }

 private:
  uint64_t hash_ = 1469598103934665603ULL;
};

// The capture files a stage reads.
// The files a person's capture.json calibration names (a .npy pose, a given: heading file):
// their content, not only the manifest's text, decides the calibration.
void AddCalibrationFiles(const Capture& capture, int person, Fingerprint* fp) {
  const auto& cal = capture.persons[person].calibration;
  if (!cal) return;
  // The declaration itself (capture.json's is in the manifest; the run configuration's is not).
  fp->Add(StrCat(cal->pose, "|", cal->start_s, "|", cal->duration_s, "|", cal->heading));
  if (cal->pose.size() > 4 && cal->pose.compare(cal->pose.size() - 4, 4, ".npy") == 0) {
    fp->AddFile(capture.Resolve(cal->pose));
  }
  if (cal->heading.rfind("given:", 0) == 0) fp->AddFile(capture.Resolve(cal->heading.substr(6)));
}

// Persons capture.json declares no calibration for take the run configuration's
// (inertial.pose / heading / pose_time_s / pose_window_s), in memory only.
void ApplyConfigCalibration(const RunConfig& config, Capture* capture) {
  if (config.declared_heading.empty()) return;
  std::string problem;
  if (!CheckCalibrationPoseSpec(config.declared_pose, &problem)) {
    throw InputError("run configuration", "inertial.pose: ", problem);
  }
  if (!CheckCalibrationHeadingSpec(config.declared_heading, &problem)) {
    throw InputError("run configuration", "inertial.heading: ", problem);
  }
  for (CapturePerson& p : capture->persons) {
    if (p.calibration) continue;
    CaptureCalibration cal;
    cal.pose = config.declared_pose;
    cal.start_s = config.inertial.calibration.pose_time_s;
    cal.duration_s = config.inertial.calibration.pose_window_s;
    cal.heading = config.declared_heading;
    p.calibration = cal;
  }
}

void AddCaptureBasics(const Capture& capture, Fingerprint* fp) {
  fp->AddFile(capture.ManifestPath());
  if (!capture.camera_intrinsics.empty()) fp->AddFile(capture.Resolve(capture.camera_intrinsics));
  if (!capture.board.empty()) fp->AddFile(capture.Resolve(capture.board));
}


nlohmann::json ReadJsonOrEmpty(const std::string& path) {
  std::error_code ec;
  if (!fs::exists(path, ec)) return nlohmann::json::object();
  try {
    return nlohmann::json::parse(ReadFileText(path));
  } catch (const std::exception&) {
    return nlohmann::json::object();  // a damaged stages.json only means recomputing
  }
}

// The heading stage and each person's inertial options (pipeline/heading_stage.h).
struct HeadingStageRun {
  std::vector<InertialStageOptions> inertial;  // per capture person
  std::vector<PersonHeadingEstimate> estimates;
  std::string fingerprint, brief;
  bool reused = false;
};

HeadingStageRun RunHeadingStage(const Capture& capture, const RunConfig& config,
                                const nlohmann::json& config_json,
                                const CameraTrajectoryFile& trajectory,
                                const std::vector<FrameDetections>& frames,
                                const std::string& camera_fp, const std::string& path,
                                const nlohmann::json& stages, bool quiet) {
  HeadingStageRun run;
  const bool use_reference = config.calibration == "reference";
  const std::vector<int> persons = use_reference ? std::vector<int>() : PersonsWithVideoHeading(capture);
  if (!persons.empty()) {
    if (ResolveCameraLink(config.fusion.link, trajectory) != CameraLink::kWorld) {
      throw InputError(capture.ManifestPath(), "key 'persons[", persons[0], "].calibration.heading': \"",
                       capture.persons[persons[0]].calibration->heading, "\" needs a gravity-aligned ",
                       "camera trajectory (y up: a board.json with \"up\", the reference, or a given ",
                       "trajectory with \"gravity_aligned\": true; then fusion.link auto or world); this one is ",
                       trajectory.method, trajectory.gravity_aligned ? " (gravity-aligned)" : " (not gravity-aligned)",
                       ", link ", CameraLinkName(ResolveCameraLink(config.fusion.link, trajectory)),
                       ": or declare aligned:, forward: or given:");
    }
    Fingerprint fp;
    fp.Add("heading");
    fp.Add(config_json["heading"].dump());
    fp.Add(config_json["associate"]["tracklets"].dump());
    fp.Add(camera_fp);
    AddCaptureBasics(capture, &fp);
    fp.Add(nlohmann::json(capture.video_time_offset_s).dump());
    for (int p : persons) {
      fp.AddFile(capture.Resolve(capture.persons[p].imu));
      AddCalibrationFiles(capture, p, &fp);
    }
    fp.AddFile(capture.Resolve(capture.detections->folder));
    run.fingerprint = fp.Hex();
    std::error_code ec;
    run.reused = stages.contains("heading") && stages["heading"] == run.fingerprint && fs::exists(path, ec);
    if (run.reused) {
      run.estimates = ParseHeadingJson(ReadFileText(path), path);
    } else {
      run.estimates = EstimateVideoHeadings(capture, persons, trajectory, frames,
                                            config.associate, config.heading, quiet);
      WriteTextAtomically(path, FormatHeadingJson(run.estimates));
    }
    for (const PersonHeadingEstimate& e : run.estimates) run.brief += (run.brief.empty() ? "" : "; ") + e.BriefReport();
  }
  for (size_t p = 0; p < capture.persons.size(); ++p) {
    InertialStageOptions o = config.inertial;
    o.calibration_source = use_reference ? CalibrationSource::kCaptureReference : CalibrationSource::kDeclared;
    const auto it = std::find(persons.begin(), persons.end(), static_cast<int>(p));
    if (it != persons.end()) {
      ApplyHeadingEstimate(capture, static_cast<int>(p), run.estimates[it - persons.begin()], &o.calibration);
    } else if (!use_reference && capture.persons[p].calibration) {
      ApplyDeclaredCalibration(capture, static_cast<int>(p), &o.calibration);
    } else if (!use_reference && o.calibration.heading == HeadingSource::kGiven &&
               o.calibration.given_global_from_inertial.empty()) {
      throw InputError(capture.ManifestPath(), "key 'persons[", p, "]': no calibration declared: add ",
                       "\"calibration\": {\"pose\": \"tpose\", \"start_s\": …, \"duration_s\": …, ",
                       "\"heading\": \"video\"} (docs/capture-format.md, \"Calibration\"), or declare it ",
                       "in the run configuration (inertial.pose, inertial.heading, inertial.pose_time_s, ",
                       "inertial.pose_window_s)");
    }
    run.inertial.push_back(o);
  }
  return run;
}

// BodySequence from a SIP result's 60 Hz arrays.
BodySequence StateFromResult(const Result& r) {
  const int M = r.num_frames_60Hz();
  BodySequence s(M);
  for (int t = 0; t < M; ++t) {
    for (int i = 0; i < 72; ++i) s.pose_at(t)[i] = r.poses_60Hz[0](t, i);
    for (int c = 0; c < 3; ++c) s.trans_at(t)[c] = r.trans_60Hz[0](t, c);
  }
  return s;
}

CameraTrajectoryFile TrajectoryFromReference(const Capture& capture) {
  if (capture.reference.empty()) {
    throw InputError(capture.ManifestPath(), "camera = reference needs a reference result");
  }
  const std::string path = capture.Resolve(capture.reference);
  const Result ref = ReadResult(path);
  const int N = capture.video ? capture.video->num_frames : 0;
  if (static_cast<int>(ref.cam_poses.size()) != N) {
    throw InputError(path, "cam_poses: ", ref.cam_poses.size(), " frames, the capture's video ", N);
  }
  const CameraIntrinsics cam = ReadCaptureCamera(capture);
  CameraTrajectoryFile t;
  t.method = "reference";
  t.metric = true;
  t.gravity_aligned = true;
  t.image_width = cam.image_width;
  t.image_height = cam.image_height;
  t.camera_matrix = cam.camera_matrix;
  t.distortion = cam.distortion;
  t.cam_from_world = ref.cam_poses;
  t.valid.assign(N, true);
  t.rms_px.assign(N, 0.0);
  t.num_tags.assign(N, 0);
  return t;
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

std::string RunSipResultPath(const std::string& work_folder, const std::string& person) {
  std::string name;
  for (char c : person) {
    name += (std::isalnum(static_cast<unsigned char>(c)) || c == '-' || c == '_') ? c : '_';
  }
  return (fs::path(work_folder) / "sip" / ((name.empty() ? "person" : name) + ".npz")).string();
}

namespace {

// The work folder's bookkeeping: stages.json (fingerprints), the report, progress.
struct RunContext {
  RunContext(const RunOptions& o, const nlohmann::json& config) : options(o), out(o.out), config_json(config) {
    stages_path = (out / "stages.json").string();
    stages = options.force ? nlohmann::json::object() : ReadJsonOrEmpty(stages_path);
  }
  // A stage finished: its fingerprint into stages.json (merged, atomically), the report, progress.
  void StageDone(const std::string& name, const std::string& fp, bool reused,
                 std::chrono::steady_clock::time_point t, const std::string& brief) {
    new_stages[name] = fp;
    nlohmann::json merged = stages;
    for (auto it = new_stages.begin(); it != new_stages.end(); ++it) merged[it.key()] = it.value();
    WriteTextAtomically(stages_path, merged.dump(2) + "\n");
    RunStageReport r{name, reused, Seconds(t), brief};
    Progress::Message(kStage, StrCat(name, reused ? ": unchanged, reused (" : ": done (", r.seconds,
                                     " s) ", brief),
                      options.quiet);
    report.stages.push_back(r);
    report_json["stages"][name] = {{"reused", reused}, {"seconds", r.seconds}, {"brief", brief}};
  }
  // The last run's outputs of this stage are valid for fingerprint `fp`.
  bool Reusable(const std::string& name, const std::string& fp, const std::vector<std::string>& outputs) const {
    if (!stages.contains(name) || stages[name] != fp) return false;
    std::error_code ec;
    for (const std::string& o : outputs) {
      if (!fs::exists(o, ec)) return false;
    }
    return true;
  }

  const RunOptions& options;
  fs::path out;
  const nlohmann::json& config_json;
  std::string stages_path;
  nlohmann::json stages, new_stages = nlohmann::json::object();
  RunReport report;
  nlohmann::json report_json = nlohmann::json::object();
};

// The capture can run and the work folder is usable (created; never the capture folder).
void CheckRunInputs(const Capture& capture, const RunOptions& options) {
  if (!capture.video) throw InputError(capture.ManifestPath(), "has no video: `vipcap run` needs one (use `vipcap sip` for IMU-only captures)");
  if (!capture.detections) throw InputError(capture.ManifestPath(), "has no detections: `vipcap run` needs 2D detections");
  if (options.out.empty()) throw InputError("--out", "a work folder is required");
  std::error_code ec;
  fs::create_directories(options.out, ec);
  if (ec || !fs::is_directory(options.out)) {
    throw InputError(options.out, "cannot create the work folder", ec ? ": " + ec.message() : "");
  }
  if (fs::equivalent(options.out, capture.folder, ec)) {
    throw InputError(options.out, "is the capture folder: give a separate work folder (--out), "
                     "vipcap never writes into the capture");
  }
}

// ---- Camera: the trajectory (reused when nothing it depends on changed); its fingerprint.
std::string CameraStage(RunContext& c, const Capture& capture, const RunConfig& config,
                        CameraTrajectoryFile* trajectory_out) {
  std::string problem;
  const std::string camera_dir = (c.out / "camera").string();
  const std::string trajectory_path = (c.out / "camera" / "camera_trajectory.json").string();
  std::string camera_fp;
  CameraTrajectoryFile& trajectory = *trajectory_out;
  {
    const auto t = std::chrono::steady_clock::now();
    Fingerprint fp;
    fp.Add("camera");
    fp.Add("camera v2: gravity_aligned");  // trajectories before it lack the key
    fp.Add(c.config_json["camera"].dump());
    fp.Add(c.config_json["camera_stage"].dump());
    AddCaptureBasics(capture, &fp);
    if (config.camera == RunCameraSource::kGiven) fp.AddFile(capture.Resolve(config.trajectory));
    if (config.camera == RunCameraSource::kReference) fp.AddFile(capture.Resolve(capture.reference));
    if (config.camera == RunCameraSource::kAprilTag || config.camera == RunCameraSource::kColmap) {
      if (!capture.video->file.empty()) fp.AddFile(capture.Resolve(capture.video->file));
      else for (int f = 0; f < capture.video->num_frames; ++f) fp.AddFile(capture.VideoFramePath(f));
    }
    camera_fp = fp.Hex();
    std::string brief;
    const bool reuse = c.Reusable("camera", camera_fp, {trajectory_path});
    if (reuse) {
      trajectory = ReadCameraTrajectory(trajectory_path);
      brief = StrCat(trajectory.method, ", ", trajectory.num_valid(), "/", trajectory.num_frames(), " valid");
    } else {
      fs::create_directories(camera_dir);
      switch (config.camera) {
        case RunCameraSource::kReference: trajectory = TrajectoryFromReference(capture); break;
        case RunCameraSource::kGiven: trajectory = ReadCameraTrajectory(capture.Resolve(config.trajectory)); break;
        case RunCameraSource::kAprilTag:
        case RunCameraSource::kColmap: {
          CameraStageOptions o = config.camera_stage;
          o.method = config.camera == RunCameraSource::kColmap ? CameraMethod::kColmap : CameraMethod::kAprilTag;
          o.work_folder = (c.out / "camera" / "colmap").string();
          if (o.method == CameraMethod::kColmap && fs::exists(o.work_folder)) {
            fs::remove_all(o.work_folder);  // ours: a stale run of this work folder
          }
          o.colmap.quiet = c.options.quiet;
          if (!o.Check(&problem)) throw Error(StrCat("camera stage options: ", problem));
          const CameraStageOutput stage = RunCameraStage(capture, o, c.options.quiet);
          trajectory = stage.trajectory;
          brief = stage.summary.BriefReport();
          c.report_json["camera"] = {{"brief", brief}, {"colmap", stage.summary.colmap_report}};
          break;
        }
      }
      if (trajectory.num_frames() != capture.video->num_frames) {
        throw InputError(config.camera == RunCameraSource::kGiven ? capture.Resolve(config.trajectory) : trajectory_path,
                         "frames: ", trajectory.num_frames(), ", the capture has ", capture.video->num_frames);
      }
      WriteCameraTrajectory(trajectory_path, trajectory);
      if (brief.empty()) brief = StrCat(trajectory.method, ", ", trajectory.num_valid(), "/", trajectory.num_frames(), " valid");
    }
    c.StageDone("camera", camera_fp, reuse, t, brief);
  }

  return camera_fp;
}

// ---- Time offset (capture.json: "video_time_offset_s": "estimate").
void TimeOffsetStage(RunContext& c, const RunConfig& config, Capture* capture_io) {
  Capture& capture = *capture_io;
  if (capture.estimate_video_time_offset) {
    const auto t = std::chrono::steady_clock::now();
    const TimeOffsetResult offset = EstimateCaptureTimeOffset(capture, config.time_offset, c.options.quiet);
    if (!offset.combined.ok) {
      throw InputError(capture.ManifestPath(), "video_time_offset_s: \"estimate\" failed (",
                       offset.combined.reason, "); give the offset in seconds, or narrow the "
                       "search (run configuration: time_offset.search_min_s, search_max_s)");
    }
    capture.video_time_offset_s = offset.combined.offset_s;
    capture.estimate_video_time_offset = false;
    c.report_json["time_offset"] = {{"offset_s", offset.combined.offset_s},
                                  {"peak_correlation", offset.combined.peak_correlation},
                                  {"second_peak_ratio", offset.combined.second_peak_ratio},
                                  {"brief", offset.combined.BriefReport()}};
    c.StageDone("time-offset", "", false, t, offset.combined.BriefReport());
  }

}

// ---- SIP per person (each reused when unchanged); *sip_fp_all: their fingerprints.
std::vector<InertialStageOutput> SipStage(RunContext& c, const Capture& capture, const RunConfig& config,
                                          const std::vector<InertialStageOptions>& inertial_of,
                                          const std::string& heading_fp, std::string* sip_fp_all) {
  const bool use_reference = config.calibration == "reference";
  fs::create_directories(c.out / "sip");
  std::vector<InertialStageOutput> sip(capture.persons.size());
  for (size_t p = 0; p < capture.persons.size(); ++p) {
    const auto t = std::chrono::steady_clock::now();
    const std::string name = "sip:" + capture.persons[p].id;
    const std::string path = RunSipResultPath(c.options.out, capture.persons[p].id);
    Fingerprint fp;
    fp.Add(name);
    fp.Add(c.config_json["inertial"].dump());
    fp.Add(c.config_json["calibration"].dump());
    fp.Add(heading_fp);
    if (config.inertial.prior != "default") fp.AddFile(config.inertial.prior);  // its content
    AddCaptureBasics(capture, &fp);
    // The video frames' IMU times: an estimated offset depends on time_offset's options, and
    // every later stage's fingerprint contains this one.
    fp.Add(nlohmann::json(capture.video_time_offset_s).dump());
    fp.AddFile(capture.Resolve(capture.persons[p].imu));
    AddCalibrationFiles(capture, static_cast<int>(p), &fp);
    if (use_reference) fp.AddFile(capture.Resolve(capture.reference));
    const std::string sip_fp = fp.Hex();
    *sip_fp_all += sip_fp;
    const bool reuse = c.Reusable(name, sip_fp, {path});
    if (reuse) {
      const Result r = ReadResult(path);
      BodySequence state = StateFromResult(r);
      sip[p] = RunInertialStage(capture, capture.persons[p].id, inertial_of[p], true, &state);
    } else {
      sip[p] = RunInertialStage(capture, capture.persons[p].id, inertial_of[p], c.options.quiet);
      WriteResult(path, sip[p].result);
    }
    c.report_json["sip"][capture.persons[p].id] = nlohmann::json::parse(FormatStageSummaryJson(sip[p], inertial_of[p].sip));
    c.StageDone(name, sip_fp, reuse, t, sip[p].summary.BriefReport());
  }

  return sip;
}

// ---- Association; *association_fp: its fingerprint.
AssociationFile AssociationStage(RunContext& c, const Capture& capture, const RunConfig& config,
                                 const CameraTrajectoryFile& trajectory,
                                 const std::vector<FrameDetections>& frames,
                                 const std::vector<InertialStageOutput>& sip, const std::string& camera_fp,
                                 const std::string& sip_fp_all, std::string* association_fp_out) {
  const std::string association_path = (c.out / kAssociationFileName).string();
  AssociationFile association;
  std::string& association_fp = *association_fp_out;
  {
    const auto t = std::chrono::steady_clock::now();
    Fingerprint fp;
    fp.Add("associate");
    fp.Add(c.config_json["associate"].dump());
    fp.Add(c.config_json["fusion"]["link"].dump());  // decides the rotation search below
    fp.Add(camera_fp);
    fp.Add(sip_fp_all);
    fp.AddFile(capture.Resolve(capture.detections->folder));
    association_fp = fp.Hex();
    const bool reuse = c.Reusable("associate", association_fp, {association_path});
    std::string brief;
    if (reuse) {
      association = ReadAssociation(association_path);
      brief = StrCat(association.wearers.size(), " wearers");
    } else {
      std::vector<WearerJoints> wearers;
      for (size_t p = 0; p < sip.size(); ++p) {
        wearers.push_back(WearerJointsFromResult(sip[p].result, capture.persons[p].id,
                                                 capture.video->num_frames, "sip/" + capture.persons[p].id));
      }
      AssociationCamera cam = AssociationCameraFromTrajectory(trajectory);
      AssociateStageOptions associate_options = config.associate;
      std::string rotation_note;
      if (ResolveCameraLink(config.fusion.link, trajectory) != CameraLink::kWorld) {
        // The association projects the SIP bodies with the camera, so it needs the camera's
        // rotation in F^G. A trajectory that is not in F^G (COLMAP's gauge, a board's frame)
        // gets it from a rotation search first (docs/association.md, "Trajectories not in
        // F^G"); the identity is kept unless the search clearly fits better.
        Progress::Message(kStage, "rotation search: the trajectory is not known to be in F^G",
                          c.options.quiet);
        const RotationSearchResult search = SearchWorldFromTrajectory(
            frames, capture.detections->format, wearers, cam, {}, config.associate.association);
        const bool use = search.cost < 0.8 * search.identity_cost;
        if (use) cam = RotatedAssociationCamera(cam, search.world_from_traj);
        rotation_note = StrCat("; ", search.BriefReport(), use ? ": used" : ": identity kept");
        Progress::Message(kStage, search.BriefReport() + (use ? ": used" : ": identity kept"),
                          c.options.quiet);
        if (!trajectory.metric) {
          // Offsets need metric camera centres: without a scale the position terms would
          // compare the camera's motion, not the wearer's.
          associate_options.association.translation_weight = 0.0;
          associate_options.association.continuity_weight = 0.0;
          associate_options.association.bridge_by_position = false;  // pass 4 (2D) stays
          rotation_note += "; position consistency off (trajectory not metric)";
        }
      }
      const AssociateStageOutput a = AssociateDetections(frames, capture.detections->format, wearers, cam,
                                                         associate_options, c.options.quiet);
      association = a.association;
      WriteAssociation(association_path, association, &a.summary);
      brief = a.summary.BriefReport() + rotation_note;
    }
    c.StageDone("associate", association_fp, reuse, t, brief);
  }

  return association;
}

// ---- Fusion: result.npz and report.json's "fusion".
void FusionStage(RunContext& c, const Capture& capture, const RunConfig& config,
                 const CameraTrajectoryFile& trajectory, const std::vector<FrameDetections>& frames,
                 const std::vector<InertialStageOutput>& sip, const AssociationFile& association,
                 const std::string& association_fp) {
  {
    const auto t = std::chrono::steady_clock::now();
    Fingerprint fp;
    fp.Add("fusion");
    fp.Add(c.config_json["fusion"].dump());
    fp.Add(association_fp);
    const std::string fusion_fp = fp.Hex();
    c.report.result_path = (c.out / "result.npz").string();
    c.report.report_path = (c.out / "report.json").string();
    const bool reuse = c.Reusable("fusion", fusion_fp, {c.report.result_path});
    std::string brief;
    if (reuse) {
      brief = "result.npz unchanged";
    } else {
      std::vector<const InertialStageOutput*> ptrs;
      for (const auto& s : sip) ptrs.push_back(&s);
      // One pose prior for SIP and the fusion: inertial.prior.
      FusionStageOptions fusion_options = config.fusion;
      fusion_options.prior = config.inertial.prior;
      const FusionStageOutput f = RunFusionStage(capture, ptrs, trajectory, association, frames,
                                                 fusion_options, c.options.quiet);
      WriteResult(c.report.result_path, f.result);
      brief = f.fusion.summary.BriefReport();
      if (f.shape_fitted) brief += "; " + f.shape.BriefReport();
      const FusionSummary& s = f.fusion.summary;
      nlohmann::json persons = nlohmann::json::array();
      for (const auto& p : s.persons) {
        persons.push_back({{"id", p.id}, {"reprojection_terms", p.reprojection_terms},
                           {"frames_with_detection", p.frames_with_detection},
                           {"reprojection_rms_px_initial", p.reprojection_rms_px_initial},
                           {"reprojection_rms_px", p.reprojection_rms_px},
                           {"reprojection_inlier_rms_px", p.reprojection_inlier_rms_px},
                           {"orientation_rms_deg", p.orientation_rms_deg},
                           {"heading_drift_max_deg", p.heading_drift_max_deg},
                           {"heading_sensors", p.heading_sensors}});
      }
      c.report_json["fusion"] = {{"brief", brief}, {"alignment", s.alignment.BriefReport()},
                               {"link", CameraLinkName(f.link)},
                               {"iterations", s.iterations}, {"initial_cost", s.initial_cost},
                               {"final_cost", s.final_cost}, {"setup_s", s.setup_s},
                               {"solve_s", s.solve_s}, {"residual_s", s.residual_s},
                               {"jacobian_s", s.jacobian_s}, {"linear_solver_s", s.linear_solver_s},
                               {"solver", s.solver}, {"termination", s.termination},
                               {"camera_rotation_change_rms_deg", s.camera_rotation_change_rms_deg},
                               {"camera_position_change_rms_m", s.camera_position_change_rms_m},
                               {"scale", f.fusion.traj_from_world.scale},
                               {"persons", persons}};
      {
        nlohmann::json shape = nlohmann::json::array();
        for (size_t p = 0; p < f.shape_source.size(); ++p) {
          std::vector<double> betas(f.result.betas.cols());
          for (size_t b = 0; b < betas.size(); ++b) betas[b] = f.result.betas(p, b);
          nlohmann::json entry = {{"id", sip[p].person},
                                  {"source", ShapeSourceName(f.shape_source[p])},
                                  {"betas", betas}};
          for (const ShapeFitPersonResult& r : f.shape.persons) {
            if (r.id != sip[p].person) continue;
            entry["fit"] = {{"brief", r.BriefReport()}, {"estimated", r.estimated},
                            {"reason", r.reason}, {"terms", r.terms}, {"frames", r.frames},
                            {"iterations", r.iterations}, {"initial_cost", r.initial_cost},
                            {"final_cost", r.final_cost}, {"rms_px_initial", r.rms_px_initial},
                            {"rms_px", r.rms_px}, {"offset_m", {r.offset[0], r.offset[1], r.offset[2]}},
                            {"solve_s", r.solve_s}};
          }
          shape.push_back(entry);
        }
        c.report_json["fusion"]["shape"] = shape;
        if (f.solved_twice) {
          c.report_json["fusion"]["first_solve"] = {{"brief", f.first_solve.BriefReport()},
                                                  {"solve_s", f.first_solve.solve_s},
                                                  {"final_cost", f.first_solve.final_cost}};
        }
      }
      if (config.fusion.fusion.estimate_uncertainty) {
        const JointUncertaintySummary& u = s.uncertainty;
        c.report_json["fusion"]["uncertainty"] =
            s.uncertainty_error.empty()
                ? nlohmann::json{{"brief", u.BriefReport()}, {"algorithm", u.algorithm},
                                 {"variance_factor", u.variance_factor},
                                 {"factor_megabytes", u.factor_megabytes}, {"total_s", u.total_s}}
                : nlohmann::json{{"error", s.uncertainty_error}};
      }
    }
    c.StageDone("fusion", fusion_fp, reuse, t, brief);
  }
}

// ---- Overlay (always rewritten when asked: it is cheap and not an input of anything).
void OverlayStage(RunContext& c, const Capture& capture, const CameraTrajectoryFile& trajectory) {
  if (c.options.overlay) {
    const auto t = std::chrono::steady_clock::now();
    const fs::path dir = c.out / "overlay";
    fs::create_directories(dir);
    std::vector<std::string> frame_paths;
    if (!capture.video->file.empty()) {
      FrameSource source = FrameSource::FromVideoFile(capture.Resolve(capture.video->file),
                                                      capture.video->num_frames);
      frame_paths = source.ExportFrames((dir / "frames").string());
    } else {
      for (int f = 0; f < capture.video->num_frames; ++f) frame_paths.push_back(capture.VideoFramePath(f));
    }
    const Result fused = ReadResult(c.report.result_path);
    std::vector<std::shared_ptr<const BodyModel>> owned;
    std::vector<const BodyModel*> models;
    for (const CapturePerson& person : capture.persons) {
      owned.push_back(LoadBodyModel(person.body_model == "builtin" ? person.body_model
                                                                   : capture.Resolve(person.body_model)));
      models.push_back(owned.back().get());
    }
    OverlayOptions overlay;
    overlay.distortion.assign(trajectory.distortion.data(),
                              trajectory.distortion.data() + trajectory.distortion.size());
    overlay.fps = capture.video_rate_hz;
    WriteOverlayVideo(frame_paths, fused, models, (dir / "overlay.avi").string(), overlay, c.options.quiet);
    WriteResidualPlot(fused, (dir / "residuals.png").string(), c.options.quiet);
    RunStageReport r{"overlay", false, Seconds(t), (dir / "overlay.avi").string()};
    c.report.stages.push_back(r);
    c.report_json["stages"]["overlay"] = {{"reused", false}, {"seconds", r.seconds}, {"brief", r.brief}};
  }
}

}  // namespace

RunReport RunPipeline(const std::string& capture_folder, const RunConfig& config_in,
                      const RunOptions& options) {
  const auto start = std::chrono::steady_clock::now();
  std::string problem;
  if (!config_in.Check(&problem)) throw Error(StrCat("run configuration: ", problem));
  RunConfig config = config_in;
  Capture capture = ReadCapture(capture_folder);
  ApplyConfigCalibration(config, &capture);
  CheckRunInputs(capture, options);
  const nlohmann::json config_json = RunConfigToJson(config);
  WriteTextAtomically((fs::path(options.out) / "config.json").string(), config_json.dump(2) + "\n");
  RunContext c(options, config_json);

  CameraTrajectoryFile trajectory;
  const std::string camera_fp = CameraStage(c, capture, config, &trajectory);
  // A gravity-aligned trajectory (a level board, the reference) is F^G itself when every wearer's
  // headings come from the video: they are estimated against its heading.
  if (config.fusion.link == CameraLinkChoice::kAuto && trajectory.gravity_aligned &&
      config.calibration != "reference" && !capture.persons.empty() &&
      PersonsWithVideoHeading(capture).size() == capture.persons.size()) {
    config.fusion.link = CameraLinkChoice::kWorld;
  }
  if (capture.estimate_video_time_offset) TimeOffsetStage(c, config, &capture);
  // The detections, read once for the heading stage and the association.
  const std::vector<FrameDetections> frames = ReadCaptureDetections(capture);

  // ---- Headings from the video (capture.json calibration heading "video" / "shared").
  const auto t = std::chrono::steady_clock::now();
  HeadingStageRun h = RunHeadingStage(capture, config, config_json, trajectory, frames, camera_fp,
                                      (c.out / "heading.json").string(), c.stages, options.quiet);
  if (!h.estimates.empty()) {
    c.report_json["heading"] = nlohmann::json::parse(FormatHeadingJson(h.estimates));
    c.StageDone("heading", h.fingerprint, h.reused, t, h.brief);
  }
  c.report_json["calibration"] = config.calibration == "reference"
      ? "reference (ground truth's motion: an upper bound, not an estimate)" : "declared";

  std::string sip_fp_all, association_fp;
  const std::vector<InertialStageOutput> sip = SipStage(c, capture, config, h.inertial, h.fingerprint, &sip_fp_all);
  const AssociationFile association =
      AssociationStage(c, capture, config, trajectory, frames, sip, camera_fp, sip_fp_all, &association_fp);
  FusionStage(c, capture, config, trajectory, frames, sip, association, association_fp);
  if (options.overlay) OverlayStage(c, capture, trajectory);

  RunReport& report = c.report;
  nlohmann::json& report_json = c.report_json;
  report.total_s = Seconds(start);
  report_json["total_s"] = report.total_s;
  report_json["vipcap_build"] = VIPCAP_BUILD_ID;
  report_json["capture"] = capture.folder;
  // A reused fusion keeps the report of the run that made it, plus this run's stage list.
  if (fs::exists(report.report_path) && !report_json.contains("fusion")) {
    nlohmann::json old = ReadJsonOrEmpty(report.report_path);
    if (old.contains("fusion")) report_json["fusion"] = old["fusion"];
  }
  WriteTextAtomically(report.report_path, report_json.dump(2) + "\n");
  return report;
}

}  // namespace vipcap
