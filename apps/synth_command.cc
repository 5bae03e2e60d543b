// vipcap synth: writes a synthetic capture folder plus its reference (docs/synthesis.md).
#include <memory>
#include <vector>

#include "apps/commands.h"
#include "core/error.h"
#include "core/progress.h"
#include "datasets/synth/synth.h"

namespace vipcap::apps {
namespace {

// Overrides of the foreign-model fields of the profile (negative / empty = the profile's).
struct ForeignOverrides {
  std::vector<double> site_offset_cm;  // MIN MAX
  double strap_deg = -1.0;
  double keypoint_offset_scale = -1.0;
  double keypoint_jitter_cm = -1.0;
  bool per_keypoint_noise = false;
};

struct SynthArgs {
  SynthOptions options;
  ForeignOverrides foreign;
  std::string profile = "realistic";
  std::string keypoints = "BODY_25";
  std::string out;
  bool no_video = false;
  bool no_validation = false;
  bool no_gyro = false;
  bool force = false;
  bool quiet = false;
};

int RunSynth(SynthArgs args) {
  SynthProfile profile;
  if (!ParseSynthProfile(args.profile, &profile)) {
    throw InputError("--profile", "'", args.profile, "' must be clean, realistic, harsh or foreign");
  }
  args.options.noise = MakeNoiseProfile(profile);
  // The foreign-model overrides (any of them makes the profile "custom").
  NoiseProfile& n = args.options.noise;
  const ForeignOverrides& f = args.foreign;
  if (f.site_offset_cm.size() == 2) {
    n.sensor_site_offset_min_m = 0.01 * f.site_offset_cm[0];
    n.sensor_site_offset_max_m = 0.01 * f.site_offset_cm[1];
  }
  if (f.strap_deg >= 0.0) n.sensor_offset_deg = f.strap_deg;
  if (f.keypoint_offset_scale >= 0.0) n.keypoint_offset_scale = f.keypoint_offset_scale;
  if (f.keypoint_jitter_cm >= 0.0) n.keypoint_offset_jitter_m = 0.01 * f.keypoint_jitter_cm;
  if (f.per_keypoint_noise) n.per_keypoint_noise = true;
  if (f.site_offset_cm.size() == 2 || f.strap_deg >= 0.0 || f.keypoint_offset_scale >= 0.0 ||
      f.keypoint_jitter_cm >= 0.0 || f.per_keypoint_noise) {
    n.name = "custom";
  }
  if (!ParseKeypointFormat(args.keypoints, &args.options.keypoint_format)) {
    throw InputError("--keypoints", "'", args.keypoints, "' must be BODY_25 or COCO_18");
  }
  args.options.video = !args.no_video;
  // The routine by default where its declaration can give the headings: a video (capture.json
  // calibration "video"/"shared") or a shared inertial frame (IMU-only: "forward:back:0,0,1");
  // IMU-only independent headings have none they could declare.
  if (args.options.calibration_still_s < 0.0) {
    args.options.calibration_still_s = args.no_video && !args.options.shared_inertial_heading ? 0.0 : 1.0;
  }
  args.options.validation_sensors = !args.no_validation;
  args.options.gyro = !args.no_gyro;
  std::string problem;
  if (!args.options.Check(&problem)) throw InputError("vipcap synth", "invalid options: ", problem);
  Progress::Message("synth", StrCat("synthesising ", args.options.motion, " (profile ",
                                    args.profile, ", seed ", args.options.seed, ")"),
                    args.quiet);
  const SynthCapture capture = SynthesizeCapture(args.options);
  WriteSynthCapture(capture, args.out,
                    args.force ? SynthOverwrite::kReplacePrevious : SynthOverwrite::kRefuse,
                    args.quiet);
  return 0;
}

}  // namespace

void RegisterSynthCommand(CLI::App& app, CommandRegistry& registry) {
  CLI::App* cmd = app.add_subcommand(
      "synth", "Write a synthetic capture (IMUs, video, detections) plus its ground truth");
  auto args = std::make_shared<SynthArgs>();
  SynthOptions& o = args->options;
  cmd->add_option("--motion", o.motion,
                  "builtin:NAME (walk, turn, squat, arm_raise, crouch, kneel, arms_overhead), an "
                  "AMASS .npz or a .bvh file")
      ->required();
  cmd->add_option("--out", args->out, "Capture folder to create (must not exist or be empty)")
      ->required();
  cmd->add_option("--people", o.people, "IMU wearers")->capture_default_str()->check(CLI::Range(1, 16));
  cmd->add_option("--bystanders", o.bystanders, "People without IMUs (video only)")
      ->capture_default_str()
      ->check(CLI::Range(0, 16));
  cmd->add_option("--profile", args->profile,
                  "Imperfections: clean, realistic, harsh, or foreign (realistic noise from a "
                  "generator unlike the solver's model; docs/synthesis.md)")
      ->capture_default_str()
      ->check(CLI::IsMember({"clean", "realistic", "harsh", "foreign"}));
  ForeignOverrides& fo = args->foreign;
  cmd->add_option("--site-offset", fo.site_offset_cm,
                  "Move each sensor's site to a vertex MIN..MAX cm from its landmark (foreign: 3 6)")
      ->expected(2);
  cmd->add_option("--strap-deg", fo.strap_deg,
                  "Mounting rotation bone_from_sensor: U(0.5, 1.5) × this (deg; realistic 8, foreign 30)");
  cmd->add_option("--keypoint-offset-scale", fo.keypoint_offset_scale,
                  "OpenPose-like keypoint offsets from the joints × this (0 = keypoint at the joint; "
                  "foreign 1)");
  cmd->add_option("--keypoint-jitter", fo.keypoint_jitter_cm,
                  "Plus a constant offset per person and keypoint, std per axis (cm; foreign 1)");
  cmd->add_flag("--per-keypoint-noise", fo.per_keypoint_noise,
                "Detector noise per keypoint (hips 1.8×, wrists 1.5×, face 0.8×, ...; foreign on)");
  cmd->add_option("--seed", o.seed, "Random seed (everything is deterministic for a seed)")
      ->capture_default_str();
  cmd->add_option("--seconds", o.seconds,
                  "Capture length (s); 0 = the whole motion file, 10 s for builtin motions")
      ->capture_default_str()
      ->check(CLI::NonNegativeNumber);
  cmd->add_option("--imu-rate", o.imu_rate_hz, "IMU sample rate (Hz)")->capture_default_str();
  cmd->add_option("--video-rate", o.video_rate_hz, "Video frame rate (Hz)")->capture_default_str();
  cmd->add_option("--video-offset", o.video_time_offset_s,
                  "IMU-clock time of video frame 0 (s)")
      ->capture_default_str();
  cmd->add_option("--width", o.image_width, "Image width (px)")->capture_default_str();
  cmd->add_option("--height", o.image_height, "Image height (px)")->capture_default_str();
  cmd->add_option("--focal", o.focal_px, "Focal length fx = fy (px); 0 = 0.9375 × width")
      ->capture_default_str();
  cmd->add_option("--keypoints", args->keypoints, "Detections format: BODY_25 or COCO_18")
      ->capture_default_str()
      ->check(CLI::IsMember({"BODY_25", "COCO_18"}));
  cmd->add_flag("--no-video", args->no_video,
                "IMU-only capture: no video, camera, board or detections (fast)");
  cmd->add_flag("--no-validation-sensors", args->no_validation,
                "Only the six SIP sensors (no upper-arm/thigh validation sensors)");
  cmd->add_flag("--no-gyro", args->no_gyro, "Leave out the gyroscope columns");
  o.calibration_still_s = -1.0;  // resolved after parsing: 1 s with video, 0 without
  cmd->add_option("--calib-still", o.calibration_still_s,
                  "Still T-pose at the start of every wearer's motion (s; 0 = no calibration routine; "
                  "default 1 with video or --shared-heading, else 0)");
  cmd->add_option("--calib-blend", o.calibration_blend_s, "Blend from the T-pose into the motion (s)")
      ->capture_default_str();
  cmd->add_flag("--shared-heading", o.shared_inertial_heading,
                "One inertial heading per wearer (magnetometer-synced suit; capture.json heading "
                "\"shared\", IMU-only \"forward:back:0,0,1\") instead of independent headings (\"video\")");
  cmd->add_flag("--force", args->force,
                "Replace a previous `vipcap synth` output in --out (other files are kept)");
  cmd->add_flag("--quiet", args->quiet, "No progress on stderr");
  cmd->callback([&registry, args] { registry.Select([=] { return RunSynth(*args); }); });
}

}  // namespace vipcap::apps
