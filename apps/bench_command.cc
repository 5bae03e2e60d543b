// `vipcap bench sip-accuracy`: the SOP-vs-SIP accuracy table (pipeline/sip_accuracy.h).
// `vipcap bench vision-accuracy`: camera trajectory and association accuracy on synthetic
// captures (pipeline/vision_accuracy.h).
#include <algorithm>
#include <cstdio>
#include <filesystem>

#include "apps/commands.h"
#include "core/error.h"
#include "core/file_util.h"
#include "pipeline/demo.h"
#include "pipeline/sip_accuracy.h"
#include "pipeline/vision_accuracy.h"

namespace vipcap::apps {
namespace {

namespace fs = std::filesystem;

struct AccuracyArgs {
  std::vector<std::string> inputs;
  std::string out;
  SipAccuracyOptions options;
  bool quiet = false;
};

// BVH files and folders of them (sorted) → files.
std::vector<std::string> ExpandMotions(const std::vector<std::string>& inputs) {
  std::vector<std::string> motions;
  for (const std::string& input : inputs) {
    if (fs::is_directory(input)) {
      std::vector<std::string> files;
      for (const auto& e : fs::directory_iterator(input)) {
        if (e.path().extension() == ".bvh") files.push_back(e.path().string());
      }
      std::sort(files.begin(), files.end());
      if (files.empty()) throw InputError(input, "no .bvh files in this folder");
      motions.insert(motions.end(), files.begin(), files.end());
    } else if (fs::exists(input)) {
      motions.push_back(input);
    } else {
      throw InputError(input, "no such file or folder");
    }
  }
  return motions;
}

int RunAccuracy(const AccuracyArgs& args) {
  SipAccuracyOptions options = args.options;
  const std::vector<std::string> more = ExpandMotions(args.inputs);
  options.motions.insert(options.motions.end(), more.begin(), more.end());
  if (!args.out.empty()) CheckNotAnInput(args.out, options.motions);
  std::string problem;
  if (!options.Check(&problem)) throw InputError("vipcap bench sip-accuracy", problem);
  const std::vector<SipAccuracyRow> rows = RunSipAccuracy(options, args.quiet);
  const std::string table = FormatSipAccuracyTable(rows, options);
  std::fputs(table.c_str(), stdout);
  if (!args.out.empty()) WriteTextAtomically(args.out, table);
  return 0;
}

struct VisionArgs {
  std::string out;
  VisionAccuracyOptions options;
  bool quiet = false;
};

int RunVision(const VisionArgs& args) {
  std::string problem;
  if (!args.options.Check(&problem)) throw InputError("vipcap bench vision-accuracy", problem);
  const VisionAccuracyReport report = RunVisionAccuracy(args.options, args.quiet);
  const std::string table = FormatVisionAccuracyTable(report, args.options);
  std::fputs(table.c_str(), stdout);
  if (!args.out.empty()) {
    WriteTextAtomically(args.out, FormatVisionAccuracyJson(report, args.options));
  }
  return 0;
}

struct FusionArgs {
  std::vector<std::string> inputs;
  std::vector<std::string> captured;  // --motion: captured motions (prior from all inputs)
  std::string table;
  DemoOptions options;
};

int RunFusionBench(const FusionArgs& args) {
  const std::vector<std::string> motions = ExpandMotions(args.inputs);
  if (!args.table.empty()) CheckNotAnInput(args.table, motions);
  DemoOptions o = args.options;
  // The foreign profile captures postures the (walking) prior has not seen, unless --motion
  // names others; the prior is then fitted on all the inputs.
  std::vector<std::string> captured = args.captured;
  if (captured.empty() && o.profile == "foreign") captured = ForeignBenchMotions();
  o.motion = captured.empty() ? motions.at(0) : captured.at(0);  // checked per motion by RunDemo
  o.reference_row = true;    // the reference-calibrated upper bound next to the estimate
  std::string problem;
  if (!o.Check(&problem)) throw InputError("vipcap bench fusion-accuracy", problem);
  const FusionAccuracyResult result = RunFusionAccuracy(motions, o, captured);
  const std::string table = result.FormatTable();
  std::fputs(table.c_str(), stdout);
  if (!args.table.empty()) WriteTextAtomically(args.table, table);
  return 0;
}

}  // namespace

void RegisterBenchCommands(CLI::App& app, CommandRegistry& registry) {
  CLI::App* bench = app.add_subcommand("bench", "Accuracy experiments (speed: make bench)");
  bench->require_subcommand(1);
  auto args = std::make_shared<AccuracyArgs>();
  CLI::App* acc = bench->add_subcommand(
      "sip-accuracy", "SOP vs SIP on synthetic captures of real mocap (docs/sip.md, Accuracy)");
  acc->add_option("inputs", args->inputs, "BVH files or folders of them (CMU mocap)")->required();
  acc->add_option("--out", args->out, "also write the Markdown table here");
  acc->add_option("--profile", args->options.profile, "synth noise profile")
      ->capture_default_str();
  acc->add_option("--seed", args->options.seed, "synth seed")->capture_default_str();
  acc->add_option("--seconds", args->options.seconds, "capture length (s), 0 = whole motion")
      ->capture_default_str();
  acc->add_option("--iterations", args->options.iterations, "LM iterations per phase")
      ->capture_default_str();
  acc->add_option("--orientation-sigma", args->options.orientation_sigma_deg,
                  "orientation residual std (deg); 0 = SipOptions' default");
  acc->add_option("--acceleration-sigma", args->options.acceleration_sigma_mps2,
                  "acceleration residual std (m/s^2); 0 = SipOptions' default");
  acc->add_option("--prior-weight", args->options.prior_weight,
                  "prior weight; negative = SipOptions' default");
  acc->add_flag("!--no-acc-bias", args->options.estimate_acc_bias,
                "do not estimate accelerometer biases in the calibration");
  acc->add_flag("!--no-leave-one-out", args->options.leave_one_out,
                "use the default prior instead of leave-one-out priors");
  acc->add_option("--work", args->options.work_folder, "keep captures and priors here");
  acc->add_option("--calib-still", args->options.calibration_still_s,
                  "still T-pose before each motion, declared in capture.json (s)")
      ->capture_default_str();
  acc->add_flag("!--no-reference-rows", args->options.reference_rows,
                "leave out the reference-calibrated rows (the upper bound)");
  acc->add_flag("--quiet", args->quiet, "no progress on stderr");
  acc->callback([args, &registry] { registry.Select([args] { return RunAccuracy(*args); }); });

  auto v = std::make_shared<VisionArgs>();
  VisionAccuracyOptions& vo = v->options;
  CLI::App* vis = bench->add_subcommand(
      "vision-accuracy",
      "AprilTag / COLMAP camera trajectory and association accuracy on synthetic captures "
      "(docs/camera-trajectory.md, docs/association.md, Accuracy)");
  vis->add_option("--out", v->out, "also write the results as JSON here");
  vis->add_option("--motion", vo.motion, "synth motion of the wearers")->capture_default_str();
  vis->add_option("--profile", vo.profile, "synth noise profile")->capture_default_str();
  vis->add_option("--seed", vo.seed, "synth seed")->capture_default_str();
  vis->add_option("--people", vo.people, "IMU wearers")->capture_default_str();
  vis->add_option("--bystanders", vo.bystanders, "people without IMUs")->capture_default_str();
  vis->add_option("--seconds", vo.seconds, "main capture length (s): AprilTag, association")
      ->capture_default_str();
  vis->add_option("--fps", vo.video_rate_hz, "video frame rate (Hz)")->capture_default_str();
  vis->add_option("--width", vo.image_width, "image width (px)")->capture_default_str();
  vis->add_option("--height", vo.image_height, "image height (px)")->capture_default_str();
  vis->add_flag("!--no-association", vo.association, "skip the association rows");
  vis->add_flag("!--no-colmap", vo.colmap, "skip the COLMAP row (slow)");
  vis->add_option("--colmap-seconds", vo.colmap_seconds, "COLMAP capture length (s)")
      ->capture_default_str();
  vis->add_option("--colmap", vo.colmap_executable, "COLMAP executable")->capture_default_str();
  vis->add_option("--colmap-threads", vo.colmap_threads, "COLMAP threads per step, -1 = all")
      ->capture_default_str();
  vis->add_flag("--reference-calibration", vo.reference_calibration,
                "SIP calibrated from the reference motion (an upper bound) instead of the declared routine");
  vis->add_option("--sip-iterations", vo.sip_iterations, "LM iterations per SIP phase")
      ->capture_default_str();
  vis->add_option("--work", vo.work_folder, "keep the captures and COLMAP runs here");
  vis->add_flag("--quiet", v->quiet, "no progress on stderr");
  vis->callback([v, &registry] { registry.Select([v] { return RunVision(*v); }); });

  auto f = std::make_shared<FusionArgs>();
  DemoOptions& fo = f->options;
  fo.out = "";
  fo.seconds = 8.0;
  fo.image_width = 320;
  fo.image_height = 240;
  fo.camera = "reference";
  CLI::App* fus = bench->add_subcommand(
      "fusion-accuracy",
      "SOP vs SIP vs fusion on synthetic two-person captures of real mocap (docs/fusion.md)");
  fus->add_option("inputs", f->inputs,
                  "BVH files or folders of them (CMU mocap): the captured motions with leave-one-out "
                  "priors (≥ 2), or with --motion / --profile foreign the prior's training clips")
      ->required();
  fus->add_option("--profile", fo.profile,
                  "synth profile: realistic, or foreign (a generator unlike the solver's model: "
                  "sites off the landmarks, larger strap rotations, OpenPose-like keypoints; "
                  "captures builtin:crouch, squat, kneel, arms_overhead unless --motion)")
      ->capture_default_str()
      ->check(CLI::IsMember({"clean", "realistic", "harsh", "foreign"}));
  fus->add_option("--motion", f->captured,
                  "capture this motion instead (repeatable; builtin:NAME, .bvh or AMASS .npz); the "
                  "prior is then fitted on all the inputs")
      ->allow_extra_args(false);  // one value per --motion: the BVH inputs stay positional
  fus->add_option("--work", fo.out, "work folder (captures, runs, priors)")->required();
  fus->add_option("--table", f->table, "also write the table here");
  fus->add_option("--seconds", fo.seconds, "capture length (s)")->capture_default_str();
  fus->add_option("--people", fo.people, "IMU wearers")->capture_default_str();
  fus->add_option("--bystanders", fo.bystanders, "people without IMUs")->capture_default_str();
  fus->add_option("--width", fo.image_width, "image width (px)")->capture_default_str();
  fus->add_option("--height", fo.image_height, "image height (px)")->capture_default_str();
  fus->add_option("--fps", fo.video_rate_hz, "video rate (Hz)")->capture_default_str();
  fus->add_option("--seed", fo.seed, "synth seed")->capture_default_str();
  fus->add_option("--camera", fo.camera, "camera: reference, apriltag or colmap")->capture_default_str();
  fus->add_option("--config", fo.config, "run configuration JSON (vipcap run --print-config)");
  fus->add_flag("--quiet", fo.quiet, "no progress on stderr");
  fus->callback([f, &registry] { registry.Select([f] { return RunFusionBench(*f); }); });
}

}  // namespace vipcap::apps
