#include "pipeline/demo.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>

#include "body/builtin_model.h"
#include "core/error.h"
#include "core/file_util.h"
#include "core/progress.h"
#include "datasets/eval/evaluate_result.h"
#include "datasets/synth/synth.h"
#include "pipeline/run_pipeline.h"
#include "pipeline/sip_accuracy.h"

namespace vipcap {

namespace fs = std::filesystem;

namespace {

// One multi-person result from single-person inertial results and a camera trajectory.
Result CombineWithCamera(const std::vector<Result>& persons, const CameraTrajectoryFile& camera) {
  Result r;
  r.sequence = persons.at(0).sequence;
  const int N = persons[0].num_frames();
  int num_betas = 1;
  for (const Result& p : persons) num_betas = std::max<int>(num_betas, p.betas.cols());
  r.betas = Eigen::MatrixXd::Zero(persons.size(), num_betas);
  r.img_frame_ids = persons[0].img_frame_ids;
  r.cam_poses = FillInvalidCameraPoses(camera.cam_from_world, camera.valid);
  r.cam_intrinsics = camera.camera_matrix;
  for (size_t p = 0; p < persons.size(); ++p) {
    const Result& in = persons[p];
    r.genders.push_back(in.genders.at(0));
    r.betas.block(p, 0, 1, in.betas.cols()) = in.betas;
    r.poses.push_back(in.poses.at(0));
    r.trans.push_back(in.trans.at(0));
    r.poses_60Hz.push_back(in.poses_60Hz.at(0));
    r.trans_60Hz.push_back(in.trans_60Hz.at(0));
    r.joint_positions.push_back(in.joint_positions.at(0));
    r.poses2d.push_back(std::vector<Pw3dKeypoints>(N, Pw3dKeypoints::Zero()));
    r.campose_valid.push_back(camera.valid);
  }
  std::string why;
  VIPCAP_CHECK(r.Check(&why), "demo: combined result: ", why);
  return r;
}

DemoRow EvaluateRow(const std::string& name, const Result& prediction, const Result& reference,
                    const std::string& reference_path) {
  const BodyModel& model = BuiltinBodyModel();
  ResultEvaluationOptions o;
  o.frame = EvaluationFrame::kCamera;
  const EvaluationReport report =
      EvaluateResult(prediction, name, model, reference, reference_path, model, o);
  DemoRow row;
  row.name = name;
  row.metrics = report.pooled;
  row.camera = report.camera_pooled;
  return row;
}

}  // namespace

bool DemoOptions::Check(std::string* problem) const {
  auto fail = [&](const std::string& what) {
    if (problem) *problem = what;
    return false;
  };
  if (out.empty()) return fail("out must not be empty");
  if (!(seconds >= 1.0 && seconds <= 600.0)) return fail("seconds must be in [1, 600]");
  if (!(video_rate_hz > 0.0)) return fail("video_rate_hz must be > 0");
  if (people < 1 || bystanders < 0) return fail("people >= 1, bystanders >= 0");
  if (image_width < 64 || image_height < 48) return fail("image at least 64 x 48 px");
  SynthProfile synth_profile;
  if (!ParseSynthProfile(profile, &synth_profile)) {
    return fail("profile must be clean, realistic, harsh or foreign");
  }
  RunCameraSource source;
  if (!ParseRunCameraSource(camera, &source) || source == RunCameraSource::kGiven) {
    return fail("camera must be apriltag, colmap or reference");
  }
  return true;
}

std::string DemoReport::FormatTable() const {
  std::string s;
  char line[256];
  std::snprintf(line, sizeof(line), "%-14s %10s %10s %10s %12s %12s %12s %10s\n", "", "MPJPE",
                "PA-MPJPE", "MPJAE", "angular err", "jitter", "camera ATE", "cam rot");
  s += line;
  std::snprintf(line, sizeof(line), "%-14s %10s %10s %10s %12s %12s %12s %10s\n", "", "(mm)", "(mm)",
                "(deg)", "(deg)", "(m/s^3)", "(cm)", "(deg)");
  s += line;
  for (const DemoRow& r : rows) {
    std::snprintf(line, sizeof(line), "%-14s %10.1f %10.1f %10.1f %12.1f %12.0f %12.2f %10.2f\n",
                  r.name.c_str(), r.metrics.mpjpe_mm, r.metrics.pa_mpjpe_mm, r.metrics.mpjae_deg,
                  r.metrics.angular_error_deg, r.metrics.jitter_m_s3, 100.0 * r.camera.ate_rmse_m,
                  r.camera.rotation_error_rmse_deg);
    s += line;
  }
  if (!rows.empty()) {
    std::snprintf(line, sizeof(line), "%-14s %10s %10s %10s %12s %12.0f\n", "ref", "", "", "", "",
                  rows[0].metrics.reference_jitter_m_s3);
    s += line;
  }
  return s;
}

DemoReport RunDemo(const DemoOptions& options) {
  std::string problem;
  if (!options.Check(&problem)) throw Error(StrCat("demo options: ", problem));
  const auto start = std::chrono::steady_clock::now();
  DemoReport report;
  const fs::path out(options.out);
  fs::create_directories(out);
  report.capture_folder = (out / "capture").string();
  report.work_folder = (out / "work").string();

  // 1. The capture.
  SynthOptions synth;
  synth.motion = options.motion;
  synth.people = options.people;
  synth.bystanders = options.bystanders;
  SynthProfile profile = SynthProfile::kRealistic;
  ParseSynthProfile(options.profile, &profile);  // checked above
  synth.noise = MakeNoiseProfile(profile);
  synth.seconds = options.seconds;
  synth.image_width = options.image_width;
  synth.image_height = options.image_height;
  synth.render_supersample = 1;
  synth.validation_sensors = false;
  synth.seed = options.seed;
  synth.video_rate_hz = options.video_rate_hz;
  synth.calibration_still_s = 1.0;  // every wearer's T-pose routine: the IMU calibration's input
  Progress::Message("demo", StrCat("synthesising ", options.people, " wearers + ",
                                   options.bystanders, " bystanders, ", options.seconds, " s of ",
                                   options.motion, " at ", options.image_width, "x",
                                   options.image_height),
                    options.quiet);
  WriteSynthCapture(SynthesizeCapture(synth), report.capture_folder,
                    SynthOverwrite::kReplacePrevious, options.quiet);

  // 2. The pipeline.
  RunConfig config = options.config.empty() ? RunConfig() : ReadRunConfig(options.config);
  ParseRunCameraSource(options.camera, &config.camera);
  // vipcap synth stores the board's corners in F^G (docs/synthesis.md): the AprilTag (and the
  // board-aligned COLMAP) trajectory is in the IMU world already. A real capture's board is
  // not, and `auto` (rigid) estimates that rotation.
  config.fusion.link = CameraLinkChoice::kWorld;
  config.inertial.prior = options.prior;
  config.fusion.prior = options.prior;
  RunOptions run;
  run.out = report.work_folder;
  run.quiet = options.quiet;
  run.force = true;  // the capture was just rewritten
  const RunReport run_report = RunPipeline(report.capture_folder, config, run);

  // 3. SOP (solved here), SIP (the pipeline's stage), fusion, against the reference.
  const Capture capture = ReadCapture(report.capture_folder);
  const std::string reference_path = capture.Resolve(capture.reference);
  const Result reference = ReadResult(reference_path);
  const CameraTrajectoryFile camera =
      ReadCameraTrajectory(report.work_folder + "/camera/camera_trajectory.json");
  std::vector<Result> sop, sip;
  std::vector<InertialStageOutput> sop_outputs;
  // SOP on the pipeline's own calibration (the declared routine + the headings it found from the
  // video, heading.json): nothing here reads the reference before the evaluation.
  const std::vector<PersonHeadingEstimate> headings = ParseHeadingJson(
      ReadFileText(report.work_folder + "/heading.json"), report.work_folder + "/heading.json");
  for (size_t p = 0; p < capture.persons.size(); ++p) {
    const CapturePerson& person = capture.persons[p];
    const auto estimate = std::find_if(headings.begin(), headings.end(),
                                       [&](const PersonHeadingEstimate& e) { return e.person == person.id; });
    VIPCAP_CHECK(estimate != headings.end(), "heading.json has no estimate for ", person.id);
    InertialStageOptions sop_options = config.inertial;
    sop_options.sip.mode = SipMode::kSop;
    sop_options.calibration_source = CalibrationSource::kDeclared;
    ApplyHeadingEstimate(capture, static_cast<int>(p), *estimate, &sop_options.calibration);
    sop_outputs.push_back(RunInertialStage(capture, person.id, sop_options, true));
    sop.push_back(sop_outputs.back().result);
    sip.push_back(ReadResult(RunSipResultPath(report.work_folder, person.id)));
  }
  // Video-only fitting: the fusion without its IMU terms, from VideoOnlyStart, on the same
  // camera and association (the association itself used SIP: docs/fusion.md).
  Progress::Message("demo", "video-only fitting (the fusion without IMU terms)", options.quiet);
  FusionStageOptions video_options = config.fusion;
  video_options.fusion.use_imu = false;
  std::vector<const InertialStageOutput*> wearers;
  for (const InertialStageOutput& o : sop_outputs) wearers.push_back(&o);
  const Result video =
      RunFusionStage(capture, wearers, camera,
                     ReadAssociation(report.work_folder + "/association.json"),
                     ReadCaptureDetections(capture), video_options, true)
          .result;
  Progress::Message("demo", "evaluating against the reference", options.quiet);
  report.rows.push_back(EvaluateRow("SOP", CombineWithCamera(sop, camera), reference, reference_path));
  report.rows.push_back(EvaluateRow("SIP", CombineWithCamera(sip, camera), reference, reference_path));
  report.rows.push_back(EvaluateRow("video", video, reference, reference_path));
  report.rows.push_back(EvaluateRow("fusion", ReadResult(run_report.result_path), reference, reference_path));
  if (options.reference_row) {
    Progress::Message("demo", "the upper bound: the fusion calibrated from the reference motion", options.quiet);
    RunConfig upper = config;
    upper.calibration = "reference";
    RunOptions upper_run = run;
    upper_run.out = (out / "work_reference").string();
    const RunReport r = RunPipeline(report.capture_folder, upper, upper_run);
    report.rows.push_back(EvaluateRow("fusion-refcal", ReadResult(r.result_path), reference, reference_path));
  }
  report.total_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();

  nlohmann::json json;
  for (const DemoRow& r : report.rows) {
    json["rows"][r.name] = {{"mpjpe_mm", r.metrics.mpjpe_mm},
                            {"pa_mpjpe_mm", r.metrics.pa_mpjpe_mm},
                            {"mpjae_deg", r.metrics.mpjae_deg},
                            {"angular_error_deg", r.metrics.angular_error_deg},
                            {"jitter_m_s3", r.metrics.jitter_m_s3},
                            {"camera_ate_rmse_m", r.camera.ate_rmse_m},
                            {"camera_rotation_rmse_deg", r.camera.rotation_error_rmse_deg}};
  }
  json["total_s"] = report.total_s;
  json["capture"] = report.capture_folder;
  json["work"] = report.work_folder;
  WriteTextAtomically((out / "demo_report.json").string(), json.dump(2) + "\n");
  return report;
}

namespace {
void AddMetrics(const PoseMetrics& m, double w, PoseMetrics* sum) {
  sum->mpjpe_mm += w * m.mpjpe_mm;
  sum->pa_mpjpe_mm += w * m.pa_mpjpe_mm;
  sum->mpjae_deg += w * m.mpjae_deg;
  sum->angular_error_deg += w * m.angular_error_deg;
  sum->jitter_m_s3 += w * m.jitter_m_s3;
  sum->reference_jitter_m_s3 += w * m.reference_jitter_m_s3;
}
}  // namespace

std::vector<std::string> ForeignBenchMotions() {
  return {"builtin:crouch", "builtin:squat", "builtin:kneel", "builtin:arms_overhead"};
}

namespace {
// A folder name for a motion spec: a file's stem, or builtin_NAME.
std::string MotionFolderName(const std::string& spec) {
  if (spec.rfind("builtin:", 0) == 0) return "builtin_" + spec.substr(8);
  return fs::path(spec).stem().string();
}
}  // namespace

FusionAccuracyResult RunFusionAccuracy(const std::vector<std::string>& motions,
                                       const DemoOptions& base,
                                       const std::vector<std::string>& captured) {
  const bool leave_one_out = captured.empty();
  if (leave_one_out && motions.size() < 2) {
    throw Error("fusion-accuracy: leave-one-out priors need 2+ motion files");
  }
  if (!leave_one_out && motions.empty()) throw Error("fusion-accuracy: the prior needs 1+ motion files");
  const std::vector<std::string>& runs = leave_one_out ? motions : captured;
  FusionAccuracyResult out;
  fs::create_directories(base.out);
  const std::string shared_prior = leave_one_out ? "" : WriteMotionsPrior(motions, base.out);
  Progress progress("fusion-accuracy", static_cast<int>(runs.size()), base.quiet, "motion");
  for (size_t m = 0; m < runs.size(); ++m) {
    DemoOptions o = base;
    const std::string name = MotionFolderName(runs[m]);
    o.motion = runs[m];
    o.out = (fs::path(base.out) / name).string();
    fs::create_directories(o.out);
    o.prior = leave_one_out ? WriteLeaveOneOutPrior(motions, m, o.out) : shared_prior;
    o.quiet = true;
    out.motions.push_back(name);
    out.reports.push_back(RunDemo(o));
    progress.Update(static_cast<int>(m + 1));
  }
  progress.Finish();
  // Mean rows.
  const double w = 1.0 / out.reports.size();
  for (size_t r = 0; r < out.reports[0].rows.size(); ++r) {
    DemoRow row;
    row.name = out.reports[0].rows[r].name;
    row.metrics.mpjpe_mm = row.metrics.pa_mpjpe_mm = row.metrics.mpjae_deg = 0.0;
    row.metrics.angular_error_deg = row.metrics.jitter_m_s3 = row.metrics.reference_jitter_m_s3 = 0.0;
    row.camera.ate_rmse_m = row.camera.rotation_error_rmse_deg = 0.0;
    for (const DemoReport& rep : out.reports) {
      AddMetrics(rep.rows[r].metrics, w, &row.metrics);
      row.camera.ate_rmse_m += w * rep.rows[r].camera.ate_rmse_m;
      row.camera.rotation_error_rmse_deg += w * rep.rows[r].camera.rotation_error_rmse_deg;
    }
    out.mean.rows.push_back(row);
  }
  for (const DemoReport& rep : out.reports) out.mean.total_s += rep.total_s;
  return out;
}

std::string FusionAccuracyResult::FormatTable() const {
  std::string s;
  for (size_t m = 0; m < motions.size(); ++m) {
    s += "== " + motions[m] + "\n" + reports[m].FormatTable();
  }
  s += "== mean over " + std::to_string(motions.size()) + " motions\n" + mean.FormatTable();
  return s;
}

}  // namespace vipcap
