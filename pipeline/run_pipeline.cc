#include "pipeline/run_pipeline.h"

#include <algorithm>
#include <cctype>
#include <chrono>
#include <filesystem>
#include <optional>

#include "core/error.h"
#include "core/file_util.h"
#include "core/progress.h"
#include "body/builtin_model.h"
#include "body/model_io.h"
#include "datasets/synth/overlay.h"
#include "datasets/formats/result.h"
#include "pipeline/build_id.h"  // generated (pipeline/CMakeLists.txt)
#include "pipeline/stage_loop.h"
#include "vision/frame_source.h"

namespace vipcap {

namespace fs = std::filesystem;

namespace {

constexpr const char* kStage = "run";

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

// Everything the stages share: the run's inputs, the loop, and each stage's outputs in memory.
struct RunData {
  RunData(const RunOptions& o, const RunConfig& c, Capture cap, nlohmann::json c_json)
      : options(o), config(c), capture(std::move(cap)), config_json(std::move(c_json)), out(o.out),
        loop((out / "stages.json").string(), VIPCAP_BUILD_ID, o.force, o.quiet) {}
  std::string Work(const std::string& name) const { return (out / name).string(); }
  // The detections, read once, on first use (the heading stage, the association, the fusion).
  const std::vector<FrameDetections>& Frames() {
    if (!frames) frames = ReadCaptureDetections(capture);
    return *frames;
  }

  const RunOptions& options;
  RunConfig config;            // fusion.link "auto" may be resolved after the camera stage
  Capture capture;             // video_time_offset_s filled by the time-offset stage
  nlohmann::json config_json;  // config.json as written (what the fingerprints hash)
  fs::path out;
  StageLoop loop;
  nlohmann::json report_json = nlohmann::json::object();
  std::optional<std::vector<FrameDetections>> frames;
  CameraTrajectoryFile trajectory;                // camera
  std::vector<int> heading_persons;               // heading: persons with "video"/"shared"
  std::vector<PersonHeadingEstimate> headings;    // ... their estimates, in that order
  std::vector<InertialStageOptions> inertial;     // sip: per capture person
  std::vector<InertialStageOutput> sip;           // ... and the results
  AssociationFile association;                    // associate
  std::string result_path, report_path;           // fusion
};

std::string TrajectoryBrief(const CameraTrajectoryFile& t) {
  return StrCat(t.method, ", ", t.num_valid(), "/", t.num_frames(), " valid");
}

// ---- Camera: the trajectory (reference, given, AprilTag or COLMAP) → camera/camera_trajectory.json.
CameraTrajectoryFile ComputeTrajectory(RunData& d, std::string* brief) {
  const RunConfig& config = d.config;
  switch (config.camera) {
    case RunCameraSource::kReference: return TrajectoryFromReference(d.capture);
    case RunCameraSource::kGiven: return ReadCameraTrajectory(d.capture.Resolve(config.trajectory));
    case RunCameraSource::kAprilTag:
    case RunCameraSource::kColmap: break;
  }
  CameraStageOptions o = config.camera_stage;
  o.method = config.camera == RunCameraSource::kColmap ? CameraMethod::kColmap : CameraMethod::kAprilTag;
  o.work_folder = d.Work("camera/colmap");
  if (o.method == CameraMethod::kColmap && fs::exists(o.work_folder)) {
    fs::remove_all(o.work_folder);  // ours: a stale run of this work folder
  }
  o.colmap.quiet = d.options.quiet;
  std::string problem;
  if (!o.Check(&problem)) throw Error(StrCat("camera stage options: ", problem));
  const CameraStageOutput stage = RunCameraStage(d.capture, o, d.options.quiet);
  *brief = stage.summary.BriefReport();
  d.report_json["camera"] = {{"brief", *brief}, {"colmap", stage.summary.colmap_report}};
  return stage.trajectory;
}

Stage CameraStageOf(RunData& d) {
  const std::string path = d.Work("camera/camera_trajectory.json");
  Stage s;
  s.name = "camera";
  s.inputs = [&d](Fingerprint* fp) {
    const Capture& capture = d.capture;
    fp->Add("camera");
    fp->Add("camera v2: gravity_aligned");  // trajectories before it lack the key
    fp->Add(d.config_json["camera"].dump());
    fp->Add(d.config_json["camera_stage"].dump());
    AddCaptureBasics(capture, fp);
    if (d.config.camera == RunCameraSource::kGiven) fp->AddFile(capture.Resolve(d.config.trajectory));
    if (d.config.camera == RunCameraSource::kReference) fp->AddFile(capture.Resolve(capture.reference));
    if (d.config.camera == RunCameraSource::kAprilTag || d.config.camera == RunCameraSource::kColmap) {
      if (!capture.video->file.empty()) fp->AddFile(capture.Resolve(capture.video->file));
      else for (int f = 0; f < capture.video->num_frames; ++f) fp->AddFile(capture.VideoFramePath(f));
    }
  };
  s.outputs = {path};
  s.compute = [&d, path] {
    fs::create_directories(d.out / "camera");
    std::string brief;
    d.trajectory = ComputeTrajectory(d, &brief);
    if (d.trajectory.num_frames() != d.capture.video->num_frames) {
      throw InputError(d.config.camera == RunCameraSource::kGiven ? d.capture.Resolve(d.config.trajectory) : path,
                       "frames: ", d.trajectory.num_frames(), ", the capture has ", d.capture.video->num_frames);
    }
    WriteCameraTrajectory(path, d.trajectory);
    return brief.empty() ? TrajectoryBrief(d.trajectory) : brief;
  };
  s.reload = [&d, path] {
    d.trajectory = ReadCameraTrajectory(path);
    return TrajectoryBrief(d.trajectory);
  };
  // A gravity-aligned trajectory (a level board, the reference) is F^G itself when every
  // wearer's headings come from the video: they are estimated against its heading.
  s.then = [&d] {
    if (d.config.fusion.link == CameraLinkChoice::kAuto && d.trajectory.gravity_aligned &&
        d.config.calibration != "reference" && !d.capture.persons.empty() &&
        PersonsWithVideoHeading(d.capture).size() == d.capture.persons.size()) {
      d.config.fusion.link = CameraLinkChoice::kWorld;
    }
  };
  return s;
}

// ---- Time offset (capture.json: "video_time_offset_s": "estimate"); not fingerprinted: the
// later stages hash the offset it finds.
Stage TimeOffsetStageOf(RunData& d) {
  Stage s;
  s.name = "time-offset";
  s.active = [&d] { return d.capture.estimate_video_time_offset; };
  s.compute = [&d] {
    Capture& capture = d.capture;
    const TimeOffsetResult offset = EstimateCaptureTimeOffset(capture, d.config.time_offset, d.options.quiet);
    if (!offset.combined.ok) {
      throw InputError(capture.ManifestPath(), "video_time_offset_s: \"estimate\" failed (",
                       offset.combined.reason, "); give the offset in seconds, or narrow the "
                       "search (run configuration: time_offset.search_min_s, search_max_s)");
    }
    capture.video_time_offset_s = offset.combined.offset_s;
    capture.estimate_video_time_offset = false;
    d.report_json["time_offset"] = {{"offset_s", offset.combined.offset_s},
                                    {"peak_correlation", offset.combined.peak_correlation},
                                    {"second_peak_ratio", offset.combined.second_peak_ratio},
                                    {"brief", offset.combined.BriefReport()}};
    return offset.combined.BriefReport();
  };
  return s;
}

// ---- Headings from the video (capture.json calibration heading "video" / "shared") → heading.json.
void CheckHeadingTrajectory(const RunData& d) {
  const CameraLink link = ResolveCameraLink(d.config.fusion.link, d.trajectory);
  if (link == CameraLink::kWorld) return;
  const int p = d.heading_persons[0];
  throw InputError(d.capture.ManifestPath(), "key 'persons[", p, "].calibration.heading': \"",
                   d.capture.persons[p].calibration->heading, "\" needs a gravity-aligned ",
                   "camera trajectory (y up: a board.json with \"up\", the reference, or a given ",
                   "trajectory with \"gravity_aligned\": true; then fusion.link auto or world); this one is ",
                   d.trajectory.method, d.trajectory.gravity_aligned ? " (gravity-aligned)" : " (not gravity-aligned)",
                   ", link ", CameraLinkName(link), ": or declare aligned:, forward: or given:");
}

std::string HeadingBrief(const std::vector<PersonHeadingEstimate>& estimates) {
  std::string brief;
  for (const PersonHeadingEstimate& e : estimates) brief += (brief.empty() ? "" : "; ") + e.BriefReport();
  return brief;
}

Stage HeadingStageOf(RunData& d) {
  const std::string path = d.Work("heading.json");
  Stage s;
  s.name = "heading";
  s.active = [&d] { return !d.heading_persons.empty(); };
  s.check = [&d] { CheckHeadingTrajectory(d); };
  s.inputs = [&d](Fingerprint* fp) {
    const Capture& capture = d.capture;
    fp->Add("heading");
    fp->Add(d.config_json["heading"].dump());
    fp->Add(d.config_json["associate"]["tracklets"].dump());
    fp->Add(d.loop.FingerprintOf("camera"));
    AddCaptureBasics(capture, fp);
    fp->Add(nlohmann::json(capture.video_time_offset_s).dump());
    for (int p : d.heading_persons) {
      fp->AddFile(capture.Resolve(capture.persons[p].imu));
      AddCalibrationFiles(capture, p, fp);
    }
    fp->AddFile(capture.Resolve(capture.detections->folder));
  };
  s.outputs = {path};
  s.compute = [&d, path] {
    d.headings = EstimateVideoHeadings(d.capture, d.heading_persons, d.trajectory, d.Frames(),
                                       d.config.associate, d.config.heading, d.options.quiet);
    WriteTextAtomically(path, FormatHeadingJson(d.headings));
    return HeadingBrief(d.headings);
  };
  s.reload = [&d, path] {
    d.headings = ParseHeadingJson(ReadFileText(path), path);
    return HeadingBrief(d.headings);
  };
  s.then = [&d] { d.report_json["heading"] = nlohmann::json::parse(FormatHeadingJson(d.headings)); };
  return s;
}

// ---- SIP, one stage per person → sip/<person>.npz.
// A person's inertial options: the calibration from the video headings, the declared routine,
// or the reference (calibration = reference).
InertialStageOptions InertialOptionsFor(const RunData& d, int p) {
  const Capture& capture = d.capture;
  const bool use_reference = d.config.calibration == "reference";
  InertialStageOptions o = d.config.inertial;
  o.calibration_source = use_reference ? CalibrationSource::kCaptureReference : CalibrationSource::kDeclared;
  const auto it = std::find(d.heading_persons.begin(), d.heading_persons.end(), p);
  if (it != d.heading_persons.end()) {
    ApplyHeadingEstimate(capture, p, d.headings[it - d.heading_persons.begin()], &o.calibration);
  } else if (!use_reference && capture.persons[p].calibration) {
    ApplyDeclaredCalibration(capture, p, &o.calibration);
  } else if (!use_reference && o.calibration.heading == HeadingSource::kGiven &&
             o.calibration.given_global_from_inertial.empty()) {
    throw InputError(capture.ManifestPath(), "key 'persons[", p, "]': no calibration declared: add ",
                     "\"calibration\": {\"pose\": \"tpose\", \"start_s\": …, \"duration_s\": …, ",
                     "\"heading\": \"video\"} (docs/capture-format.md, \"Calibration\"), or declare it ",
                     "in the run configuration (inertial.pose, inertial.heading, inertial.pose_time_s, ",
                     "inertial.pose_window_s)");
  }
  return o;
}

std::string SipStageName(const RunData& d, int p) { return "sip:" + d.capture.persons[p].id; }

Stage SipStageOf(RunData& d, int p) {
  const std::string id = d.capture.persons[p].id;
  const std::string path = RunSipResultPath(d.options.out, id);
  Stage s;
  s.name = SipStageName(d, p);
  s.check = [&d, p] { d.inertial[p] = InertialOptionsFor(d, p); };
  s.inputs = [&d, p, name = s.name](Fingerprint* fp) {
    const Capture& capture = d.capture;
    fp->Add(name);
    fp->Add(d.config_json["inertial"].dump());
    fp->Add(d.config_json["calibration"].dump());
    fp->Add(d.loop.FingerprintOf("heading"));
    if (d.config.inertial.prior != "default") fp->AddFile(d.config.inertial.prior);  // its content
    AddCaptureBasics(capture, fp);
    // The video frames' IMU times: an estimated offset depends on time_offset's options, and
    // every later stage's fingerprint contains this one.
    fp->Add(nlohmann::json(capture.video_time_offset_s).dump());
    fp->AddFile(capture.Resolve(capture.persons[p].imu));
    AddCalibrationFiles(capture, p, fp);
    if (d.config.calibration == "reference") fp->AddFile(capture.Resolve(capture.reference));
  };
  s.outputs = {path};
  s.compute = [&d, p, id, path] {
    fs::create_directories(d.out / "sip");
    d.sip[p] = RunInertialStage(d.capture, id, d.inertial[p], d.options.quiet);
    WriteResult(path, d.sip[p].result);
    return d.sip[p].summary.BriefReport();
  };
  s.reload = [&d, p, id, path] {
    BodySequence state = StateFromResult(ReadResult(path));
    d.sip[p] = RunInertialStage(d.capture, id, d.inertial[p], true, &state);
    return d.sip[p].summary.BriefReport();
  };
  s.then = [&d, p, id] {
    d.report_json["sip"][id] = nlohmann::json::parse(FormatStageSummaryJson(d.sip[p], d.inertial[p].sip));
  };
  return s;
}

// ---- Association of the detections to the wearers → association.json.
// The association projects the SIP bodies with the camera, so it needs the camera's rotation in
// F^G. A trajectory that is not in F^G (COLMAP's gauge, a board's frame) gets it from a rotation
// search first (docs/association.md, "Trajectories not in F^G"); the identity is kept unless the
// search clearly fits better. Returns the note for the brief.
std::string RotateToWorld(RunData& d, const std::vector<WearerJoints>& wearers, AssociationCamera* cam,
                          AssociateStageOptions* associate_options) {
  if (ResolveCameraLink(d.config.fusion.link, d.trajectory) == CameraLink::kWorld) return "";
  Progress::Message(kStage, "rotation search: the trajectory is not known to be in F^G", d.options.quiet);
  const RotationSearchResult search = SearchWorldFromTrajectory(
      d.Frames(), d.capture.detections->format, wearers, *cam, {}, d.config.associate.association);
  const bool use = search.cost < 0.8 * search.identity_cost;
  if (use) *cam = RotatedAssociationCamera(*cam, search.world_from_traj);
  std::string note = StrCat("; ", search.BriefReport(), use ? ": used" : ": identity kept");
  Progress::Message(kStage, search.BriefReport() + (use ? ": used" : ": identity kept"), d.options.quiet);
  if (!d.trajectory.metric) {
    // Offsets need metric camera centres: without a scale the position terms would compare the
    // camera's motion, not the wearer's.
    associate_options->association.translation_weight = 0.0;
    associate_options->association.continuity_weight = 0.0;
    associate_options->association.bridge_by_position = false;  // pass 4 (2D) stays
    note += "; position consistency off (trajectory not metric)";
  }
  return note;
}

Stage AssociationStageOf(RunData& d) {
  const std::string path = d.Work(kAssociationFileName);
  Stage s;
  s.name = "associate";
  s.inputs = [&d](Fingerprint* fp) {
    fp->Add("associate");
    fp->Add(d.config_json["associate"].dump());
    fp->Add(d.config_json["fusion"]["link"].dump());  // decides the rotation search
    fp->Add(d.loop.FingerprintOf("camera"));
    std::string sip_all;
    for (size_t p = 0; p < d.capture.persons.size(); ++p) sip_all += d.loop.FingerprintOf(SipStageName(d, p));
    fp->Add(sip_all);
    fp->AddFile(d.capture.Resolve(d.capture.detections->folder));
  };
  s.outputs = {path};
  s.compute = [&d, path] {
    std::vector<WearerJoints> wearers;
    for (size_t p = 0; p < d.sip.size(); ++p) {
      wearers.push_back(WearerJointsFromResult(d.sip[p].result, d.capture.persons[p].id,
                                               d.capture.video->num_frames, "sip/" + d.capture.persons[p].id));
    }
    AssociationCamera cam = AssociationCameraFromTrajectory(d.trajectory);
    AssociateStageOptions associate_options = d.config.associate;
    const std::string note = RotateToWorld(d, wearers, &cam, &associate_options);
    const AssociateStageOutput a = AssociateDetections(d.Frames(), d.capture.detections->format, wearers, cam,
                                                       associate_options, d.options.quiet);
    d.association = a.association;
    WriteAssociation(path, d.association, &a.summary);
    return a.summary.BriefReport() + note;
  };
  s.reload = [&d, path] {
    d.association = ReadAssociation(path);
    return StrCat(d.association.wearers.size(), " wearers");
  };
  return s;
}

// ---- Fusion → result.npz and report.json's "fusion".
nlohmann::json FusionSummaryJson(const FusionStageOutput& f, const std::string& brief) {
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
  return {{"brief", brief}, {"alignment", s.alignment.BriefReport()},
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
}

// Each wearer's shape: where it came from and, when fitted, the fit.
nlohmann::json ShapeJson(const FusionStageOutput& f, const std::vector<InertialStageOutput>& sip) {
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
  return shape;
}

nlohmann::json FusionReportJson(const FusionStageOutput& f, const std::vector<InertialStageOutput>& sip,
                                const RunConfig& config, const std::string& brief) {
  nlohmann::json j = FusionSummaryJson(f, brief);
  j["shape"] = ShapeJson(f, sip);
  if (f.solved_twice) {
    j["first_solve"] = {{"brief", f.first_solve.BriefReport()}, {"solve_s", f.first_solve.solve_s},
                        {"final_cost", f.first_solve.final_cost}};
  }
  if (!f.keypoint_offsets.empty()) {  // per wearer: joint → offset in its frame (cm), frames used
    nlohmann::json offsets = nlohmann::json::array();
    for (size_t p = 0; p < f.keypoint_offsets.size(); ++p) {
      const KeypointOffsetResult& k = f.keypoint_offsets[p];
      nlohmann::json joints = nlohmann::json::object();
      for (size_t jn = 0; jn < k.offsets.size(); ++jn) {
        if (k.observations[jn] == 0) continue;
        const Eigen::Vector3d cm = 100.0 * k.offsets[jn];
        joints[SmplJointNames()[jn]] = {{"offset_cm", {cm.x(), cm.y(), cm.z()}}, {"frames", k.observations[jn]}};
      }
      offsets.push_back({{"id", sip[p].person}, {"brief", k.BriefReport()}, {"joints", joints}});
    }
    j["keypoint_offsets"] = offsets;
  }
  if (config.fusion.fusion.estimate_uncertainty) {
    const FusionSummary& s = f.fusion.summary;
    const JointUncertaintySummary& u = s.uncertainty;
    j["uncertainty"] = s.uncertainty_error.empty()
        ? nlohmann::json{{"brief", u.BriefReport()}, {"algorithm", u.algorithm},
                         {"variance_factor", u.variance_factor},
                         {"factor_megabytes", u.factor_megabytes}, {"total_s", u.total_s}}
        : nlohmann::json{{"error", s.uncertainty_error}};
  }
  return j;
}

Stage FusionStageOf(RunData& d) {
  Stage s;
  s.name = "fusion";
  s.inputs = [&d](Fingerprint* fp) {
    fp->Add("fusion");
    fp->Add(d.config_json["fusion"].dump());
    fp->Add(d.loop.FingerprintOf("associate"));
  };
  s.outputs = {d.result_path};
  s.compute = [&d] {
    std::vector<const InertialStageOutput*> ptrs;
    for (const auto& sip : d.sip) ptrs.push_back(&sip);
    // One pose prior for SIP and the fusion: inertial.prior.
    FusionStageOptions fusion_options = d.config.fusion;
    fusion_options.prior = d.config.inertial.prior;
    const FusionStageOutput f = RunFusionStage(d.capture, ptrs, d.trajectory, d.association, d.Frames(),
                                               fusion_options, d.options.quiet);
    WriteResult(d.result_path, f.result);
    std::string brief = f.fusion.summary.BriefReport();
    if (f.shape_fitted) brief += "; " + f.shape.BriefReport();
    d.report_json["fusion"] = FusionReportJson(f, d.sip, d.config, brief);
    return brief;
  };
  s.reload = [] { return std::string("result.npz unchanged"); };
  return s;
}

// ---- Overlay (--overlay; always rewritten: it is cheap and not an input of anything).
Stage OverlayStageOf(RunData& d) {
  Stage s;
  s.name = "overlay";
  s.active = [&d] { return d.options.overlay; };
  s.compute = [&d] {
    const Capture& capture = d.capture;
    const fs::path dir = d.out / "overlay";
    fs::create_directories(dir);
    std::vector<std::string> frame_paths;
    if (!capture.video->file.empty()) {
      FrameSource source = FrameSource::FromVideoFile(capture.Resolve(capture.video->file),
                                                      capture.video->num_frames);
      frame_paths = source.ExportFrames((dir / "frames").string());
    } else {
      for (int f = 0; f < capture.video->num_frames; ++f) frame_paths.push_back(capture.VideoFramePath(f));
    }
    const Result fused = ReadResult(d.result_path);
    std::vector<std::shared_ptr<const BodyModel>> owned;
    std::vector<const BodyModel*> models;
    for (const CapturePerson& person : capture.persons) {
      owned.push_back(LoadBodyModel(person.body_model == "builtin" ? person.body_model
                                                                   : capture.Resolve(person.body_model)));
      models.push_back(owned.back().get());
    }
    OverlayOptions overlay;
    overlay.distortion.assign(d.trajectory.distortion.data(),
                              d.trajectory.distortion.data() + d.trajectory.distortion.size());
    overlay.fps = capture.video_rate_hz;
    WriteOverlayVideo(frame_paths, fused, models, (dir / "overlay.avi").string(), overlay, d.options.quiet);
    WriteResidualPlot(fused, (dir / "residuals.png").string(), d.options.quiet);
    return (dir / "overlay.avi").string();
  };
  return s;
}

// report.json: the stages' sections, the stage list, the build; a reused fusion keeps the
// report of the run that made it.
void WriteRunReport(RunData& d, RunReport* report, double total_s) {
  for (const StageRecord& r : d.loop.records()) report->stages.push_back({r.name, r.reused, r.seconds, r.brief});
  report->total_s = total_s;
  nlohmann::json& j = d.report_json;
  j["stages"] = d.loop.ReportJson();
  j["total_s"] = total_s;
  j["vipcap_build"] = VIPCAP_BUILD_ID;
  j["capture"] = d.capture.folder;
  if (fs::exists(report->report_path) && !j.contains("fusion")) {
    nlohmann::json old = ReadJsonObjectOrEmpty(report->report_path);
    if (old.contains("fusion")) j["fusion"] = old["fusion"];
  }
  WriteTextAtomically(report->report_path, j.dump(2) + "\n");
}

}  // namespace

std::string RunSipResultPath(const std::string& work_folder, const std::string& person) {
  std::string name;
  for (char c : person) {
    name += (std::isalnum(static_cast<unsigned char>(c)) || c == '-' || c == '_') ? c : '_';
  }
  return (fs::path(work_folder) / "sip" / ((name.empty() ? "person" : name) + ".npz")).string();
}

RunReport RunPipeline(const std::string& capture_folder, const RunConfig& config_in,
                      const RunOptions& options) {
  const auto start = std::chrono::steady_clock::now();
  std::string problem;
  if (!config_in.Check(&problem)) throw Error(StrCat("run configuration: ", problem));
  Capture capture = ReadCapture(capture_folder);
  ApplyConfigCalibration(config_in, &capture);
  CheckRunInputs(capture, options);
  const nlohmann::json config_json = RunConfigToJson(config_in);
  WriteTextAtomically((fs::path(options.out) / "config.json").string(), config_json.dump(2) + "\n");

  RunData d(options, config_in, std::move(capture), config_json);
  const int num_persons = static_cast<int>(d.capture.persons.size());
  if (d.config.calibration != "reference") d.heading_persons = PersonsWithVideoHeading(d.capture);
  d.inertial.resize(num_persons);
  d.sip.resize(num_persons);
  d.result_path = d.Work("result.npz");
  d.report_json["calibration"] = d.config.calibration == "reference"
      ? "reference (ground truth's motion: an upper bound, not an estimate)" : "declared";

  // The stages, in order (docs/pipeline.md, "Stages").
  std::vector<Stage> stages = {CameraStageOf(d), TimeOffsetStageOf(d), HeadingStageOf(d)};
  for (int p = 0; p < num_persons; ++p) stages.push_back(SipStageOf(d, p));
  stages.push_back(AssociationStageOf(d));
  stages.push_back(FusionStageOf(d));
  stages.push_back(OverlayStageOf(d));
  for (const Stage& stage : stages) d.loop.Run(stage);

  RunReport report;
  report.result_path = d.result_path;
  report.report_path = d.Work("report.json");
  WriteRunReport(d, &report, std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count());
  return report;
}

}  // namespace vipcap
