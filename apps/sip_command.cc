// vipcap sip: the inertial stage (SOP/SIP) on one person of a capture folder (docs/sip.md).
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <iostream>
#include <memory>

#include "apps/commands.h"
#include "core/error.h"
#include "core/file_util.h"
#include "core/progress.h"
#include "datasets/formats/capture.h"
#include "datasets/formats/result.h"
#include "pipeline/heading_stage.h"
#include "pipeline/inertial_stage.h"

namespace vipcap::apps {
namespace {

// Numbers are taken as text and parsed here, so that a bad value is one line naming the flag
// (CLI11's own conversion error adds a second line).
struct SipArgs {
  std::string capture, out, mode = "sip", person, solver = "banded", prior = "default";
  std::string iterations;  // "": SipOptions' default
  std::string rate_hz = "60";
  std::string calib;       // "declared" | "pose" | "reference" | "" (chosen from the other flags)
  std::string headings;    // --calib declared, "video"/"shared": a `vipcap run` heading.json
  std::string calib_seconds = "2";
  std::string calib_pose = "tpose", heading;
  std::string calib_time = "0", calib_window = "1";
  bool calib_pose_given = false, calib_time_given = false, calib_window_given = false;
  bool no_acc_bias = false, quiet = false, verbose = false;
};

// The reference motion: an upper bound, on request only.
void UseReferenceCalibration(const SipArgs& a, const Capture& capture, bool declared_flags,
                             InertialStageOptions* options) {
  if (declared_flags) {
    throw InputError("--calib", "reference uses the capture's reference motion: drop "
                     "--calib-pose/--calib-time/--calib-window/--heading, or use --calib pose");
  }
  if (capture.reference.empty()) {
    throw InputError("--calib", "reference: ", capture.ManifestPath(),
                     " has no reference; declare the calibration (--calib declared or pose)");
  }
  options->reference_seconds = FlagNumber("--calib-seconds", a.calib_seconds);
  if (!(options->reference_seconds > 0.0)) {
    throw InputError("--calib-seconds", a.calib_seconds, " must be > 0 (s)");
  }
  options->calibration_source = CalibrationSource::kCaptureReference;
  Progress::Message("sip", "calibration from the reference motion: an upper bound, not an estimate",
                    a.quiet);
}

// The flags' pose and heading.
void UsePoseFlags(const SipArgs& a, const Capture& capture, InertialStageOptions* options,
                  std::vector<std::string>* inputs) {
  if (a.heading.empty()) {
    throw InputError("--heading", "required with --calib pose",
                     capture.reference.empty() ? " (the capture has no reference)" : "",
                     ": aligned:SENSOR@TIME, forward:SENSOR:X,Y,Z or given:FILE.json");
  }
  std::string problem;
  if (!ParseCalibrationPose(a.calib_pose, &options->calibration, &problem)) {
    throw InputError("--calib-pose", problem);
  }
  if (!ParseHeadingSpec(a.heading, &options->calibration, &problem)) {
    throw InputError("--heading", problem);
  }
  options->calibration.pose_time_s = FlagNumber("--calib-time", a.calib_time);
  options->calibration.pose_window_s = FlagNumber("--calib-window", a.calib_window);
  if (!(options->calibration.pose_window_s >= 0.0)) {
    throw InputError("--calib-window", a.calib_window, " must be >= 0 (s)");
  }
  options->calibration_source = CalibrationSource::kDeclared;
  if (options->calibration.pose == ReferencePoseKind::kGiven) inputs->push_back(a.calib_pose);
  if (a.heading.rfind("given:", 0) == 0) inputs->push_back(a.heading.substr(6));
}

// capture.json's persons[i].calibration; "video"/"shared" headings from a `vipcap run`
// heading.json (--headings): the video fit is the run's heading stage.
void UseDeclaredCalibration(const SipArgs& a, const Capture& capture, int person,
                            InertialStageOptions* options, std::vector<std::string>* inputs) {
  const CapturePerson& p = capture.persons[person];
  const std::string key = StrCat("persons[", person, "].calibration");
  if (!p.calibration) {
    throw InputError(capture.ManifestPath(), "no calibration declared for person '", p.id,
                     "' (key '", key, "'): declare it there (docs/capture-format.md), or give ",
                     "--calib-pose/--calib-time/--heading; --calib reference uses the reference ",
                     "motion (an upper bound, not an estimate)");
  }
  const CaptureCalibration& cal = *p.calibration;
  if (cal.pose.size() > 4 && cal.pose.substr(cal.pose.size() - 4) == ".npy") {
    inputs->push_back(capture.Resolve(cal.pose));
  }
  if (cal.heading.rfind("given:", 0) == 0) inputs->push_back(capture.Resolve(cal.heading.substr(6)));
  options->calibration_source = CalibrationSource::kDeclared;
  if (cal.heading != "video" && cal.heading != "shared") {
    ApplyDeclaredCalibration(capture, person, &options->calibration);
    return;
  }
  if (a.headings.empty()) {
    throw InputError(capture.ManifestPath(), "key '", key, ".heading' is \"", cal.heading,
                     "\": the headings come from the video — run `vipcap run ", capture.folder,
                     " --out WORK` and give --headings WORK/heading.json, or declare aligned:, ",
                     "forward: or given: there");
  }
  inputs->push_back(a.headings);
  const std::vector<PersonHeadingEstimate> estimates = ParseHeadingJson(ReadFileText(a.headings), a.headings);
  for (const PersonHeadingEstimate& e : estimates) {
    if (e.person != p.id) continue;
    ApplyHeadingEstimate(capture, person, e, &options->calibration);
    return;
  }
  throw InputError(a.headings, "no headings for person '", p.id, "'");
}

// Calibration: declared in capture.json (default), the flags' pose + heading, or — on request —
// the capture's reference motion.
void ChooseCalibration(const SipArgs& a, const Capture& capture, int person,
                       InertialStageOptions* options, std::vector<std::string>* inputs) {
  const bool declared_flags =
      !a.heading.empty() || a.calib_pose_given || a.calib_time_given || a.calib_window_given;
  const std::string calib = !a.calib.empty() ? a.calib : declared_flags ? "pose" : "declared";
  if (!a.headings.empty() && calib != "declared") {
    throw InputError("--headings", "only with --calib declared (the capture's \"video\"/\"shared\" headings)");
  }
  if (calib == "reference") {
    UseReferenceCalibration(a, capture, declared_flags, options);
  } else if (calib == "pose") {
    UsePoseFlags(a, capture, options, inputs);
  } else if (calib == "declared") {
    if (declared_flags) {
      throw InputError("--calib", "declared reads capture.json: drop --calib-pose/--calib-time/"
                       "--calib-window/--heading, or use --calib pose");
    }
    UseDeclaredCalibration(a, capture, person, options, inputs);
  } else {
    throw InputError("--calib", "'", calib, "' must be declared, pose or reference");
  }
}

int RunSip(const SipArgs& a) {
  InertialStageOptions options;
  if (!ParseSipMode(a.mode, &options.sip.mode)) {
    throw InputError("--mode", "'", a.mode, "' must be sop or sip");
  }
  if (!ParseSipSolver(a.solver, &options.sip.solver)) {
    throw InputError("--solver", "'", a.solver, "' must be banded or ceres");
  }
  if (!a.iterations.empty()) {
    const double n = FlagNumber("--iterations", a.iterations);
    if (n < 1 || n != std::floor(n) || n > 1e6) {
      throw InputError("--iterations", "'", a.iterations, "' must be a whole number >= 1");
    }
    options.sip.iterations = static_cast<int>(n);
  }
  options.rate_hz = FlagNumber("--rate", a.rate_hz);
  if (!(options.rate_hz > 0.0)) throw InputError("--rate", a.rate_hz, " must be > 0 (Hz)");
  options.sip.verbose = a.verbose;
  options.prior = a.prior;
  options.calibration.estimate_acc_bias = !a.no_acc_bias;

  ThrowIfNotACapture(a.capture);
  const Capture capture = ReadCapture(a.capture);
  const int person = FindCapturePerson(capture, a.person);
  std::vector<std::string> inputs = {capture.ManifestPath(),
                                     capture.Resolve(capture.persons[person].imu)};
  if (!capture.reference.empty()) inputs.push_back(capture.Resolve(capture.reference));
  if (capture.persons[person].body_model != "builtin") {
    inputs.push_back(capture.Resolve(capture.persons[person].body_model));
  }
  if (a.prior != "default") inputs.push_back(a.prior);

  ChooseCalibration(a, capture, person, &options, &inputs);
  std::string problem;
  if (!options.Check(&problem)) throw InputError("vipcap sip", "invalid options: ", problem);

  // Outputs: never an input, written atomically.
  const std::string result_path = a.out + "/result.npz";
  const std::string calib_path = a.out + "/calibration.json";
  const std::string summary_path = a.out + "/summary.json";
  for (const std::string& path : {result_path, calib_path, summary_path}) {
    CheckNotAnInput(path, inputs);
  }
  std::error_code ec;
  std::filesystem::create_directories(a.out, ec);
  if (ec || !std::filesystem::is_directory(a.out)) {
    throw InputError("--out", a.out, ": cannot create the folder", ec ? ": " + ec.message() : "");
  }

  const InertialStageOutput output =
      RunInertialStage(capture, capture.persons[person].id, options, a.quiet);
  WriteResult(result_path, output.result);
  WriteTextAtomically(calib_path, FormatCalibrationJson(output.calibration));
  WriteTextAtomically(summary_path, FormatStageSummaryJson(output, options.sip));
  std::cerr << output.summary.FullReport();
  Progress::Message("sip", StrCat("wrote ", result_path, ", ", calib_path, ", ", summary_path),
                    a.quiet);
  std::cout << output.person << ": " << output.summary.BriefReport() << "; orientation RMS "
            << output.residuals.orientation_rms_deg << " deg, acceleration RMS "
            << output.residuals.acceleration_rms_mps2 << " m/s² -> " << result_path << "\n";
  return 0;
}

}  // namespace

void RegisterSipCommand(CLI::App& app, CommandRegistry& registry) {
  CLI::App* cmd = app.add_subcommand(
      "sip", "Inertial poses (SOP/SIP) of one person of a capture: result.npz + calibration");
  auto a = std::make_shared<SipArgs>();
  cmd->add_option("CAPTURE", a->capture, "Capture folder (or its capture.json)")->required();
  cmd->add_option("--out", a->out, "Output folder: result.npz, calibration.json, summary.json")
      ->required();
  cmd->add_option("--mode", a->mode, "sop (orientations only) or sip (plus accelerations)")
      ->capture_default_str();
  cmd->add_option("--person", a->person, "Person id (default: the only person)");
  cmd->add_option("--iterations", a->iterations,
                  "LM iterations of the final phase (default 20)");
  cmd->add_option("--solver", a->solver, "Normal equations: banded (own LM) or ceres")
      ->capture_default_str();
  cmd->add_option("--prior", a->prior, "Pose prior: default or a prior JSON")
      ->capture_default_str();
  cmd->add_option("--rate", a->rate_hz, "Output and solver rate (Hz), 3DPW's 60 by default")
      ->capture_default_str();
  cmd->add_option("--calib", a->calib,
                  "declared (capture.json's persons[i].calibration; the default), pose (--calib-pose "
                  "+ --heading) or reference (the reference motion: an upper bound, on request only)");
  cmd->add_option("--headings", a->headings,
                  "--calib declared with heading video/shared: the heading.json `vipcap run` wrote");
  cmd->add_option("--calib-seconds", a->calib_seconds,
                  "--calib reference: length of the calibration segment from the start (s)")
      ->capture_default_str();
  cmd->add_option("--calib-pose", a->calib_pose,
                  "--calib pose: the pose held still: tpose, apose or FILE.npy (72 values)")
      ->capture_default_str()
      ->each([a](const std::string&) { a->calib_pose_given = true; });
  cmd->add_option("--calib-time", a->calib_time,
                  "--calib pose: start of the still pose (s, IMU clock)")
      ->capture_default_str()
      ->each([a](const std::string&) { a->calib_time_given = true; });
  cmd->add_option("--calib-window", a->calib_window,
                  "--calib pose: orientations averaged over this long (s)")
      ->capture_default_str()
      ->each([a](const std::string&) { a->calib_window_given = true; });
  cmd->add_option("--heading", a->heading,
                  "--calib pose: aligned:SENSOR@TIME, forward:SENSOR:X,Y,Z or given:FILE.json");
  cmd->add_flag("--no-acc-bias", a->no_acc_bias, "Do not estimate accelerometer biases");
  cmd->add_flag("--quiet", a->quiet, "No progress on stderr (the solver report stays)");
  cmd->add_flag("--verbose", a->verbose, "Ceres' per-iteration log on stderr");
  cmd->callback([&registry, a] { registry.Select([=] { return RunSip(*a); }); });
}

}  // namespace vipcap::apps
