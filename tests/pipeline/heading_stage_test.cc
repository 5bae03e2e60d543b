// `vipcap run` on a capture with no calibration but the declared T-pose routine: the headings
// come from the video (docs/calibration.md, "Heading from the video"); the reference is read by
// the test only, to judge the estimate.
#include "pipeline/heading_stage.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <limits>

#include "body/builtin_model.h"
#include "core/file_util.h"
#include "core/npy.h"
#include "datasets/eval/evaluate_result.h"
#include "datasets/formats/result.h"
#include "datasets/synth/synth.h"
#include "pipeline/camera_trajectory_io.h"
#include "pipeline/run_pipeline.h"
#include "tests/pipeline/small_capture.h"
#include "tests/test_util.h"

namespace vipcap {
namespace {

using testing::TempDir;
constexpr double kPi = 3.14159265358979323846;

SynthOptions RoutineCapture(uint64_t seed, bool shared) {
  SynthOptions o = testing::CheapSmallCapture(seed);
  o.motion = "builtin:walk";
  o.people = 1;
  o.bystanders = 1;
  o.seconds = 5.0;
  o.video_rate_hz = 15.0;
  o.calibration_still_s = 1.0;
  o.shared_inertial_heading = shared;
  return o;
}

// 2 s, one wearer, no bystander: for the tests of the plumbing.
SynthOptions ShortRoutineCapture(uint64_t seed) {
  SynthOptions o = RoutineCapture(seed, false);
  o.bystanders = 0;
  o.seconds = 2.0;
  return o;
}

double Mpjpe(const std::string& result_path, const std::string& reference_path) {
  const BodyModel& model = BuiltinBodyModel();
  return EvaluateResult(ReadResult(result_path), result_path, model, ReadResult(reference_path),
                        reference_path, model, ResultEvaluationOptions())
      .pooled.mpjpe_mm;
}

// Worst heading error (deg) of the estimate against the synthesised truth, for the sensors
// `pick` selects.
template <typename Pick>
double WorstHeadingErrorDeg(const SynthCapture& truth, const PersonHeadingEstimate& e, Pick pick) {
  double worst = 0.0;
  for (const SynthSensor& s : truth.persons[0].sensors) {
    if (s.spec.role != SensorRole::kTracking || !pick(s.spec.bone)) continue;
    const auto it = std::find(e.sensors.begin(), e.sensors.end(), s.spec.name);
    EXPECT_NE(it, e.sensors.end()) << s.spec.name;
    if (it == e.sensors.end()) continue;
    const double psi = HeadingOfGlobalFromInertial(s.global_from_inertial);
    const double d = std::abs(std::remainder(e.heading_rad[it - e.sensors.begin()] - psi, 2 * kPi));
    worst = std::max(worst, d * 180.0 / kPi);
  }
  return worst;
}

bool IsLimb(int bone) {
  return bone == kLeftElbow || bone == kRightElbow || bone == kLeftKnee || bone == kRightKnee;
}

RunReport RunCapture(const std::string& folder, const std::string& out, const std::string& calibration) {
  RunConfig config;
  config.calibration = calibration;
  config.camera = RunCameraSource::kReference;
  RunOptions options;
  options.quiet = true;
  options.out = out;
  return RunPipeline(folder, config, options);
}

TEST(HeadingStagePipeline, IndependentHeadingsFromTheVideoMatchReferenceCalibration) {
  TempDir dir;
  const std::string folder = dir.File("capture");
  const SynthCapture truth = SynthesizeCapture(RoutineCapture(3, false));
  WriteSynthCapture(truth, folder);
  const Capture capture = ReadCapture(folder);
  ASSERT_TRUE(capture.persons[0].calibration);
  EXPECT_EQ(capture.persons[0].calibration->heading, "video");

  const RunReport declared = RunCapture(folder, dir.File("declared"), "declared");
  const std::vector<PersonHeadingEstimate> h =
      ParseHeadingJson(ReadFileText(dir.File("declared/heading.json")), "heading.json");
  ASSERT_EQ(h.size(), 1u);
  const double limbs = WorstHeadingErrorDeg(truth, h[0], IsLimb);
  const double trunk = WorstHeadingErrorDeg(truth, h[0], [](int b) { return !IsLimb(b); });
  const RunReport reference = RunCapture(folder, dir.File("reference"), "reference");
  const double a = Mpjpe(declared.result_path, folder + "/reference/result.npz");
  const double b = Mpjpe(reference.result_path, folder + "/reference/result.npz");
  std::printf("[measured] headings: limbs <= %.2f deg, pelvis/head <= %.2f deg; MPJPE declared "
              "%.1f mm, reference-calibrated (upper bound) %.1f mm\n", limbs, trunk, a, b);
  // Measured here (realistic profile, 320×240, 15 Hz, 5 s): limbs 8.2°, pelvis/head 39°; the
  // truth's own heading drifts (3° std) and the 3° target is that of clean data (CleanHeadings
  // below). These bounds pin today's behaviour; the MPJPE bound is issue 15's.
  EXPECT_LT(limbs, 12.0);
  EXPECT_LT(trunk, 50.0);
  EXPECT_LE(a, 1.15 * b + 5.0);
  // report.json says which calibration each run used.
  EXPECT_NE(ReadFileText(reference.report_path).find("upper bound"), std::string::npos);
}

// Clean data (no noise, drift or mounting offset; random headings): every sensor's heading within
// 3° — independent headings ("video"), and a suit's one heading ("shared") with a perfect sync.
// With the default 2° sync spread the limbs still find their own heading within 3°; the pelvis
// and head, whose heading the limbs do not show, keep the suit's ± the spread, and the std they
// report says so (the error lies within 2 of their std).
struct CleanCase {
  const char* name;
  bool shared;
  double spread_deg;
};

class CleanHeadings : public ::testing::TestWithParam<CleanCase> {};

TEST_P(CleanHeadings, EverySensorWithinThreeDegrees) {
  const CleanCase c = GetParam();
  TempDir dir;
  const std::string folder = dir.File("capture");
  SynthOptions o = RoutineCapture(c.shared ? 8 : 7, c.shared);
  o.noise = MakeNoiseProfile(SynthProfile::kClean);
  o.shared_heading_spread_deg = c.spread_deg;
  const SynthCapture truth = SynthesizeCapture(o);
  WriteSynthCapture(truth, folder);
  RunCapture(folder, dir.File("run"), "declared");
  const std::vector<PersonHeadingEstimate> h =
      ParseHeadingJson(ReadFileText(dir.File("run/heading.json")), "heading.json");
  ASSERT_EQ(h.size(), 1u);
  EXPECT_EQ(h[0].shared, c.shared);
  const double limbs = WorstHeadingErrorDeg(truth, h[0], IsLimb);
  const double trunk = WorstHeadingErrorDeg(truth, h[0], [](int b) { return !IsLimb(b); });
  double trunk_std = 0.0;
  for (size_t s = 0; s < h[0].sensors.size(); ++s) {
    if (h[0].observations[s] == 0) trunk_std = std::max(trunk_std, h[0].heading_std_deg[s]);
  }
  std::printf("[measured] clean, %s: limbs <= %.2f deg, pelvis/head <= %.2f deg (std <= %.2f)\n",
              c.name, limbs, trunk, trunk_std);
  EXPECT_LT(limbs, 3.0);
  if (c.spread_deg <= 0.0) {
    EXPECT_LT(trunk, 3.0);
  } else {
    EXPECT_LT(trunk, 2.0 * trunk_std);
  }
}

INSTANTIATE_TEST_SUITE_P(HeadingStagePipeline, CleanHeadings,
                         ::testing::Values(CleanCase{"Video", false, 0.0},
                                           CleanCase{"SharedPerfectSync", true, 0.0},
                                           CleanCase{"SharedSpread2Deg", true, 2.0}),
                         [](const ::testing::TestParamInfo<CleanCase>& i) {
                           return std::string(i.param.name);
                         });

TEST(HeadingStagePipeline, SharedHeadingAndAWrongDeclaration) {
  TempDir dir;
  const std::string folder = dir.File("shared");
  const SynthCapture shared = SynthesizeCapture(RoutineCapture(4, true));
  WriteSynthCapture(shared, folder);
  EXPECT_EQ(ReadCapture(folder).persons[0].calibration->heading, "shared");
  RunCapture(folder, dir.File("run_shared"), "declared");
  const std::vector<PersonHeadingEstimate> h =
      ParseHeadingJson(ReadFileText(dir.File("run_shared/heading.json")), "heading.json");
  ASSERT_EQ(h.size(), 1u);
  EXPECT_TRUE(h[0].shared);
  // The sensors sit within 2° (std) of the shared heading: the one estimate is near each.
  EXPECT_LT(WorstHeadingErrorDeg(shared, h[0], [](int) { return true; }), 6.0);

  // Independent headings declared as shared: a warning that names the way out.
  const std::string wrong = dir.File("wrong");
  WriteSynthCapture(SynthesizeCapture(RoutineCapture(3, false)), wrong);
  Capture c = ReadCapture(wrong);
  c.persons[0].calibration->heading = "shared";
  WriteCaptureManifest(c);
  RunCapture(wrong, dir.File("run_wrong"), "declared");
  const std::string text = ReadFileText(dir.File("run_wrong/heading.json"));
  EXPECT_NE(text.find("declare \\\"video\\\""), std::string::npos) << text;
}

TEST(HeadingStagePipeline, ADeclaredPoseFileIsPartOfTheFingerprint) {
  TempDir dir;
  const std::string folder = dir.File("capture");
  WriteSynthCapture(SynthesizeCapture(ShortRoutineCapture(6)), folder);
  std::vector<double> pose(72, 0.0);
  WriteNpy(folder + "/pose.npy", NpyArray::FromDouble(pose, {72}));
  Capture c = ReadCapture(folder);
  c.persons[0].calibration->pose = "pose.npy";  // the T-pose, given as a file
  WriteCaptureManifest(c);
  const std::string work = dir.File("w");
  RunCapture(folder, work, "declared");
  const RunReport same = RunCapture(folder, work, "declared");
  for (const RunStageReport& s : same.stages) EXPECT_TRUE(s.reused) << s.name;
  // The same manifest, another pose in the file: the calibration is recomputed.
  pose[3 * kLeftShoulder + 2] = -0.5;
  WriteNpy(folder + "/pose.npy", NpyArray::FromDouble(pose, {72}));
  const RunReport changed = RunCapture(folder, work, "declared");
  for (const RunStageReport& s : changed.stages) {
    EXPECT_EQ(s.reused, s.name == "camera") << s.name;
  }
}

TEST(HeadingJson, RoundTripAndMalformedFiles) {
  PersonHeadingEstimate e;
  e.person = "p0";
  e.shared = true;
  e.facing_rad = 0.5;
  e.sensors = {"a", "b"};
  e.heading_rad = {0.25, -1.0};
  e.heading_std_deg = {1.5, std::numeric_limits<double>::infinity()};  // written as null
  e.rms_deg = {2.0, 3.0};
  e.observations = {10, 0};
  e.tracklets_used = 2;
  e.frames_used = 40;
  e.mean_cost = 0.1;
  e.warnings = {"w"};
  const std::vector<PersonHeadingEstimate> back = ParseHeadingJson(FormatHeadingJson({e}), "h.json");
  ASSERT_EQ(back.size(), 1u);
  EXPECT_TRUE(back[0].shared);
  EXPECT_NEAR(back[0].facing_rad, 0.5, 1e-12);
  EXPECT_NEAR(back[0].heading_rad[1], -1.0, 1e-12);
  EXPECT_TRUE(std::isinf(back[0].heading_std_deg[1]));
  EXPECT_EQ(back[0].warnings, e.warnings);
  const std::string truncated = FormatHeadingJson({e}).substr(0, 40);
  for (const std::string& text : {truncated, std::string(R"({"persons": [{"person": "p0"}]})")}) {
    const std::string error = testing::InputErrorOf([&] { ParseHeadingJson(text, "work/heading.json"); });
    EXPECT_NE(error.find("work/heading.json"), std::string::npos) << error;
  }
}

// Headings from the video need to know which way is up in the camera's world: a given trajectory
// that does not say it is gravity-aligned is refused with the way out. Saying so, the capture
// runs with its reference deleted (a real recording), and the result, evaluated afterwards
// against the reference kept aside, is within 15 % (+5 mm) of the reference-calibrated run.
TEST(HeadingStagePipeline, AReferenceFreeCaptureWithAGivenCamera) {
  TempDir dir;
  const std::string full = dir.File("full"), bare = dir.File("bare");
  WriteSynthCapture(SynthesizeCapture(RoutineCapture(9, false)), full);
  WriteSynthCapture(SynthesizeCapture(RoutineCapture(9, false)), bare);
  Capture c = ReadCapture(bare);
  c.reference.clear();
  WriteCaptureManifest(c);
  std::filesystem::remove_all(bare + "/reference");
  RunConfig config;
  config.camera = RunCameraSource::kReference;
  RunOptions options;
  options.quiet = true;
  options.out = dir.File("upper");
  config.calibration = "reference";
  const RunReport upper = RunPipeline(full, config, options);
  CameraTrajectoryFile t = ReadCameraTrajectory(dir.File("upper/camera/camera_trajectory.json"));
  EXPECT_TRUE(t.gravity_aligned);  // the reference is F^G
  t.method = "apriltag";           // as a user's own trajectory file would come
  t.gravity_aligned = false;
  WriteCameraTrajectory(dir.File("given.json"), t);
  config.calibration = "declared";
  config.camera = RunCameraSource::kGiven;
  config.trajectory = dir.File("given.json");
  options.out = dir.File("given");
  const std::string error = testing::InputErrorOf([&] { RunPipeline(bare, config, options); });
  testing::ExpectContains(error, {"capture.json", "calibration.heading", "gravity-aligned", "\"up\""});
  t.gravity_aligned = true;
  WriteCameraTrajectory(dir.File("given.json"), t);
  const RunReport run = RunPipeline(bare, config, options);
  const double a = Mpjpe(run.result_path, full + "/reference/result.npz");
  const double b = Mpjpe(upper.result_path, full + "/reference/result.npz");
  std::printf("[measured] reference deleted, given camera: MPJPE %.1f mm; reference-calibrated "
              "(upper bound) %.1f mm\n", a, b);
  EXPECT_LE(a, 1.15 * b + 5.0);
}

// A capture without the key takes the run configuration's declaration: the same headings as the
// same declaration in capture.json; a malformed one names the configuration key.
TEST(HeadingStagePipeline, TheRunConfigurationDeclaresWhatTheCaptureDoesNot) {
  TempDir dir;
  const std::string folder = dir.File("capture");
  WriteSynthCapture(SynthesizeCapture(ShortRoutineCapture(10)), folder);
  Capture c = ReadCapture(folder);
  const CaptureCalibration declared = *c.persons[0].calibration;
  RunCapture(folder, dir.File("in_capture"), "declared");
  c.persons[0].calibration.reset();
  WriteCaptureManifest(c);
  RunConfig config;
  config.camera = RunCameraSource::kReference;
  config.declared_pose = declared.pose;
  config.declared_heading = declared.heading;
  config.inertial.calibration.pose_time_s = declared.start_s;
  config.inertial.calibration.pose_window_s = declared.duration_s;
  RunOptions options;
  options.quiet = true;
  options.out = dir.File("in_config");
  RunPipeline(folder, config, options);
  const auto a = ParseHeadingJson(ReadFileText(dir.File("in_capture/heading.json")), "a");
  const auto b = ParseHeadingJson(ReadFileText(dir.File("in_config/heading.json")), "b");
  ASSERT_EQ(a.size(), 1u);
  ASSERT_EQ(b.size(), 1u);
  EXPECT_EQ(a[0].heading_rad, b[0].heading_rad);
  config.declared_heading = "north";
  options.out = dir.File("bad");
  testing::ExpectContains(testing::InputErrorOf([&] { RunPipeline(folder, config, options); }),
                          {"run configuration", "inertial.heading"});
}

TEST(HeadingStagePipeline, NoDeclarationIsAnErrorNotTheReference) {
  TempDir dir;
  const std::string folder = dir.File("capture");
  SynthOptions o = testing::SmallWalkCapture(5);  // no routine, no calibration key
  WriteSynthCapture(SynthesizeCapture(o), folder);
  const std::string error = testing::InputErrorOf([&] { RunCapture(folder, dir.File("w"), "declared"); });
  EXPECT_NE(error.find("no calibration declared"), std::string::npos) << error;
  EXPECT_NE(error.find("capture.json"), std::string::npos) << error;
}

}  // namespace
}  // namespace vipcap
