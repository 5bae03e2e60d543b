// Tests for pipeline/run_pipeline.h and pipeline/fusion_stage.h: a small synthetic capture
// (2 wearers, 2 bystanders, realistic noise incl. heading drift) through camera → SIP →
// association → fusion; the fusion must beat SIP against the reference; re-runs resume; the
// configuration round-trips and rejects unknown keys.
#include "pipeline/run_pipeline.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <limits>

#include <nlohmann/json.hpp>

#include "body/builtin_model.h"
#include "core/error.h"
#include "core/file_util.h"
#include "datasets/formats/capture.h"
#include "datasets/eval/evaluate_result.h"
#include "datasets/synth/synth.h"
#include "inertial/pose_prior.h"
#include "tests/test_util.h"
#include "tests/pipeline/small_capture.h"

namespace vipcap {
namespace {

namespace fs = std::filesystem;
using testing::TempDir;

// Wearers raise their arms while the bystanders walk: with the wearers on builtin:walk too, the
// association cannot tell a wearer from a bystander doing the same walk (docs/association.md,
// "Limits"), and this file tests the fusion, not that.
SynthOptions SmallTwoPersonCapture(uint64_t seed) {
  SynthOptions o = testing::CheapSmallCapture(seed);
  o.motion = "builtin:arm_raise";
  o.people = 2;
  o.bystanders = 2;
  o.noise = MakeNoiseProfile(SynthProfile::kRealistic);
  o.seconds = 2.5;
  o.video_rate_hz = 30.0;
  return o;
}

struct Errors {
  double mpjpe_mm = 0, pa_mpjpe_mm = 0;
};

Errors Evaluate(const std::string& result_path, const std::string& reference_path) {
  const Result pred = ReadResult(result_path);
  const Result ref = ReadResult(reference_path);
  const BodyModel& model = BuiltinBodyModel();
  ResultEvaluationOptions o;
  o.frame = EvaluationFrame::kWorld;
  const EvaluationReport report = EvaluateResult(pred, result_path, model, ref, reference_path, model, o);
  Errors e;
  e.mpjpe_mm = report.pooled.mpjpe_mm;
  e.pa_mpjpe_mm = report.pooled.pa_mpjpe_mm;
  return e;
}

// A person's residual statistic by name (vipcap_residual_stats); NaN (fails any comparison)
// and a test failure when the result has no such column.
double Stat(const Result& result, int person, const std::string& name) {
  const auto& names = result.residual_names;
  const auto it = std::find(names.begin(), names.end(), name);
  if (it == names.end()) {
    ADD_FAILURE() << "no residual statistic " << name;
    return std::numeric_limits<double>::quiet_NaN();
  }
  return result.residual_stats(person, static_cast<int>(it - names.begin()));
}

class RunPipelineTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new TempDir();
    folder_ = new std::string(dir_->File("capture"));
    WriteSynthCapture(SynthesizeCapture(SmallTwoPersonCapture(3)), *folder_);
  }
  static void TearDownTestSuite() {
    delete folder_;
    delete dir_;
  }
  static TempDir* dir_;
  static std::string* folder_;
};
TempDir* RunPipelineTest::dir_ = nullptr;
std::string* RunPipelineTest::folder_ = nullptr;

TEST_F(RunPipelineTest, FusionBeatsSipAndResumes) {
  TempDir tmp;
  const std::string out = tmp.File("work");
  const std::string reference = *folder_ + "/reference/result.npz";
  RunConfig config;
  config.calibration = "reference";  // a controlled input here (the upper bound): this test is about later stages
  config.camera = RunCameraSource::kReference;
  RunOptions options;
  options.out = out;
  options.quiet = true;
  // The start of the joint solve (SIP poses, translations from the camera alignment).
  config.fusion.fusion.iterations = 0;
  const RunReport start = RunPipeline(*folder_, config, options);
  ASSERT_EQ(start.stages.size(), 5u);  // camera, sip ×2, associate, fusion
  for (const auto& s : start.stages) EXPECT_FALSE(s.reused) << s.name;
  const Errors sip = Evaluate(start.result_path, reference);

  // The joint solve: only the fusion stage recomputes.
  config.fusion.fusion.iterations = 30;
  const RunReport fused = RunPipeline(*folder_, config, options);
  for (const auto& s : fused.stages) EXPECT_EQ(s.reused, s.name != "fusion") << s.name;
  const Errors fusion = Evaluate(fused.result_path, reference);
  EXPECT_LT(fusion.pa_mpjpe_mm, sip.pa_mpjpe_mm - 2.0);
  const Result result = ReadResult(fused.result_path);
  ASSERT_EQ(result.num_persons(), 2);
  for (int p = 0; p < 2; ++p) {
    EXPECT_LT(Stat(result, p, "reprojection_rms_px"),
              0.8 * Stat(result, p, "reprojection_rms_px_initial")) << p;
  }
  std::printf("start MPJPE %.1f PA %.1f mm; fusion MPJPE %.1f PA %.1f mm\n", sip.mpjpe_mm,
              sip.pa_mpjpe_mm, fusion.mpjpe_mm, fusion.pa_mpjpe_mm);
  // Per-joint uncertainty (vipcap_joint_std): present, finite where the state is, positive.
  // It is the noise-propagated (Gauss–Newton) std and knows nothing of the bias the prior and the
  // model leave: on this capture the actual error is several times larger (docs/fusion.md,
  // "Uncertainty"), so the test asks for 0 < std ≤ error, and for the chain's ordering (a wrist,
  // five rotations from the root, is less certain than a hip, one rotation away).
  ASSERT_EQ(result.joint_std.size(), 2u);
  const Result ref = ReadResult(reference);
  for (int p = 0; p < 2; ++p) {
    double err2 = 0.0, var = 0.0, wrist = 0.0, hip = 0.0;
    int count = 0, frames = 0;
    for (int f = 0; f < result.num_frames(); ++f) {
      if (!result.joint_std[p].row(f).allFinite()) continue;
      ++frames;
      EXPECT_GT(result.joint_std[p](f, 0), 0.0) << "pelvis x, frame " << f;
      for (int j : {4, 5, 18, 19}) {  // knees, elbows: active, seen by the camera
        for (int c = 0; c < 3; ++c) {
          const double e = result.joint_positions[p](f, 3 * j + c) - ref.joint_positions[p](f, 3 * j + c);
          err2 += e * e;
          var += std::pow(result.joint_std[p](f, 3 * j + c), 2);
          ++count;
        }
      }
      for (int c = 0; c < 3; ++c) {
        wrist += result.joint_std[p](f, 3 * 20 + c) + result.joint_std[p](f, 3 * 21 + c);
        hip += result.joint_std[p](f, 3 * 1 + c) + result.joint_std[p](f, 3 * 2 + c);
      }
    }
    ASSERT_GT(frames, result.num_frames() / 2) << p;
    const double rms_err = std::sqrt(err2 / count), rms_std = std::sqrt(var / count);
    std::printf("person %d: %g 2D terms, knees/elbows RMS error %.1f mm, RMS predicted std %.1f mm\n",
                p, Stat(result, p, "reprojection_terms"), 1000 * rms_err, 1000 * rms_std);
    EXPECT_GT(rms_std, 1e-4) << p;
    EXPECT_LT(rms_std, rms_err) << p;
    EXPECT_GT(wrist, hip) << p;
  }

  // Re-run unchanged: every stage reused, result untouched.
  const auto before = fs::last_write_time(fused.result_path);
  const RunReport again = RunPipeline(*folder_, config, options);
  for (const auto& s : again.stages) EXPECT_TRUE(s.reused) << s.name;
  EXPECT_EQ(fs::last_write_time(fused.result_path), before);
  EXPECT_TRUE(fs::exists(out + "/report.json"));
  EXPECT_TRUE(fs::exists(out + "/association.json"));
  EXPECT_TRUE(fs::exists(out + "/camera/camera_trajectory.json"));
}

// inertial.prior is the pose prior of SIP and of the fusion (the fusion used to keep the
// default whatever the configuration said).
TEST_F(RunPipelineTest, OnePriorForSipAndFusion) {
  TempDir tmp;
  PosePrior prior = LoadPosePrior("default");
  prior.joints[4].mean.x() += 0.3;  // the left knee's mean flexion, +17°
  prior.joints[5].mean.x() += 0.3;
  const std::string prior_path = tmp.File("prior.json");
  WritePosePrior(prior_path, prior);
  RunConfig config;
  config.calibration = "reference";  // a controlled input here (the upper bound): this test is about later stages
  config.camera = RunCameraSource::kReference;
  config.fusion.fusion.estimate_uncertainty = false;
  RunOptions options;
  options.quiet = true;
  options.out = tmp.File("default");
  const RunReport base = RunPipeline(*folder_, config, options);
  config.inertial.prior = prior_path;
  options.out = tmp.File("custom");
  const RunReport custom = RunPipeline(*folder_, config, options);
  const auto final_cost = [](const RunReport& r) {
    return nlohmann::json::parse(ReadFileText(r.report_path))["fusion"]["final_cost"].get<double>();
  };
  const double a = final_cost(base), b = final_cost(custom);
  std::printf("fusion final cost: default prior %.6g, shifted knee prior %.6g\n", a, b);
  EXPECT_GT(std::abs(a - b), 1e-3 * a);  // the fusion's own prior terms changed
  // The fused knees follow the shifted mean.
  const Result ra = ReadResult(base.result_path), rb = ReadResult(custom.result_path);
  double flex_a = 0.0, flex_b = 0.0;
  for (int f = 0; f < static_cast<int>(ra.poses[0].rows()); ++f) {
    flex_a += ra.poses[0](f, 3 * 4);
    flex_b += rb.poses[0](f, 3 * 4);
  }
  EXPECT_GT(flex_b, flex_a);
}

// A manifest written by hand from docs/capture-format.md alone: other ids, the data files of
// the synthetic capture reached by relative paths ("../capture/..."), no board, no betas (the
// built-in mean shape), sensors named as in the CSV. `vipcap run` must take it as it is.
TEST_F(RunPipelineTest, HandWrittenManifestFollowingTheDocsRuns) {
  const std::string folder = dir_->File("handmade");
  fs::create_directories(folder);
  const Capture synth = ReadCapture(*folder_);
  const std::string sensors = R"([
      {"name": "left_wrist", "site": "imu_left_wrist", "bone": "left_elbow"},
      {"name": "right_wrist", "site": "imu_right_wrist", "bone": "right_elbow"},
      {"name": "left_shin", "site": "imu_left_shin", "bone": "left_knee"},
      {"name": "right_shin", "site": "imu_right_shin", "bone": "right_knee"},
      {"name": "head", "site": "imu_head", "bone": "head"},
      {"name": "back", "site": "imu_back", "bone": "pelvis", "role": "tracking"}])";
  WriteTextAtomically(folder + "/capture.json", StrCat(R"({
  "format": "vipcap-capture",
  "version": 1,
  "imu_rate_hz": 60,
  "video_rate_hz": 30,
  "video_time_offset_s": )", synth.video_time_offset_s, R"(,
  "persons": [
    {"id": "alice", "gender": "female", "imu": "../capture/imu/person0.csv", "sensors": )", sensors, R"(},
    {"id": "bob", "gender": "male", "imu": "../capture/imu/person1.csv", "sensors": )", sensors, R"(}
  ],
  "video": {"frames": "../capture/video/%06d.png", "num_frames": )", synth.video->num_frames, R"(},
  "detections": {"folder": "../capture/detections", "format": "BODY_25",
                 "pattern": "%06d_keypoints.json"},
  "camera": {"intrinsics": "../capture/camera.yaml"},
  "reference": "../capture/reference/result.npz",
  "x_operator": "written by hand"
}
)"));
  TempDir tmp;
  RunConfig config;
  config.calibration = "reference";  // a controlled input here (the upper bound): this test is about later stages
  config.camera = RunCameraSource::kReference;
  RunOptions options;
  options.out = tmp.File("work");
  options.quiet = true;
  const RunReport run = RunPipeline(folder, config, options);
  const Result result = ReadResult(run.result_path);
  ASSERT_EQ(result.num_persons(), 2);
  EXPECT_EQ(result.num_frames(), synth.video->num_frames);
  EXPECT_EQ(result.genders, (std::vector<std::string>{"f", "m"}));
  EXPECT_TRUE(fs::exists(RunSipResultPath(options.out, "alice")));
  EXPECT_TRUE(fs::exists(RunSipResultPath(options.out, "bob")));
  for (int p = 0; p < 2; ++p) {
    EXPECT_TRUE(result.poses[p].allFinite()) << p;
    EXPECT_LT(Stat(result, p, "reprojection_rms_px"), Stat(result, p, "reprojection_rms_px_initial")) << p;
  }
  // The same data as the synthetic capture, only the mean shape: comparable accuracy (the
  // capture's own run, with its betas, gets ~64 mm PA-MPJPE; this one ~60 mm).
  const Errors e = Evaluate(run.result_path, *folder_ + "/reference/result.npz");
  std::printf("hand-written manifest: MPJPE %.1f PA %.1f mm\n", e.mpjpe_mm, e.pa_mpjpe_mm);
  EXPECT_LT(e.pa_mpjpe_mm, 90.0);
}

// fusion.use_imu = false: video-only fitting from VideoOnlyStart, the baseline of the demo's
// table. It must be a real fit (2D residuals down, poses far better than the rest-pose start)
// and worse than the fusion with its IMU terms; it needs a trajectory in F^G.
TEST_F(RunPipelineTest, VideoOnlyFittingIsTheBaseline) {
  TempDir tmp;
  const std::string reference = *folder_ + "/reference/result.npz";
  RunConfig config;
  config.calibration = "reference";  // a controlled input here (the upper bound): this test is about later stages
  config.camera = RunCameraSource::kReference;
  RunOptions options;
  options.out = tmp.File("work");
  options.quiet = true;
  const Errors fusion = Evaluate(RunPipeline(*folder_, config, options).result_path, reference);
  config.fusion.fusion.use_imu = false;
  config.fusion.fusion.iterations = 0;
  const Errors start = Evaluate(RunPipeline(*folder_, config, options).result_path, reference);
  config.fusion.fusion.iterations = 30;
  const RunReport video_run = RunPipeline(*folder_, config, options);
  for (const auto& s : video_run.stages) EXPECT_EQ(s.reused, s.name != "fusion") << s.name;
  const Errors video = Evaluate(video_run.result_path, reference);
  std::printf("video-only start %.1f / %.1f mm, fit %.1f / %.1f mm; fusion %.1f / %.1f mm\n",
              start.mpjpe_mm, start.pa_mpjpe_mm, video.mpjpe_mm, video.pa_mpjpe_mm,
              fusion.mpjpe_mm, fusion.pa_mpjpe_mm);
  EXPECT_LT(video.pa_mpjpe_mm, start.pa_mpjpe_mm - 10.0);
  EXPECT_GT(video.mpjpe_mm, fusion.mpjpe_mm);
  const Result result = ReadResult(video_run.result_path);
  for (int p = 0; p < 2; ++p) {
    EXPECT_LT(Stat(result, p, "reprojection_rms_px"),
              0.5 * Stat(result, p, "reprojection_rms_px_initial")) << p;
  }
  // A metric trajectory whose link to F^G is unknown: video alone cannot tell gravity.
  config.fusion.link = CameraLinkChoice::kRigid;
  try {
    RunPipeline(*folder_, config, options);
    ADD_FAILURE() << "video-only fitting with a rigid link must fail";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("link world"), std::string::npos) << e.what();
  }
}

// fusion.solver: the banded LM (inertial/banded_lm.h) and Ceres' sparse Cholesky run the same
// LM on the same terms, so they must land on the same solution — with the 7-block free (a rigid
// link: the banded solver's border) and held (world link), and with heading drift (one value
// per sensor and frame, in the frame's block).
TEST_F(RunPipelineTest, BandedSolverMatchesCeres) {
  TempDir tmp;
  RunConfig config;
  config.calibration = "reference";  // a controlled input here (the upper bound): this test is about later stages
  config.camera = RunCameraSource::kReference;
  config.fusion.fusion.estimate_uncertainty = false;
  // First the links without heading drift (default on; tested on its own below): with the rigid
  // link's 7-block free and the drift too, the two solvers' equal final costs (to 1e-6) sit 2.3 mm
  // apart in the joints, the flat valley below.
  config.fusion.fusion.estimate_heading_drift = false;
  RunOptions options;
  options.out = tmp.File("work");
  options.quiet = true;
  auto fusion_report = [&](const RunReport& run) {
    return nlohmann::json::parse(ReadFileText(run.report_path))["fusion"];
  };
  for (CameraLinkChoice link : {CameraLinkChoice::kWorld, CameraLinkChoice::kRigid}) {
    config.fusion.link = link;
    config.fusion.fusion.solver = SipSolver::kCeres;
    const RunReport ceres_run = RunPipeline(*folder_, config, options);
    const nlohmann::json c = fusion_report(ceres_run);
    const Result ceres_result = ReadResult(ceres_run.result_path);
    config.fusion.fusion.solver = SipSolver::kBanded;
    const RunReport banded_run = RunPipeline(*folder_, config, options);
    const nlohmann::json b = fusion_report(banded_run);
    const Result banded_result = ReadResult(banded_run.result_path);
    const std::string name = CameraLinkChoiceName(link);
    EXPECT_EQ(c["solver"], "ceres") << name;
    EXPECT_EQ(b["solver"], "banded") << name;
    const double cc = c["final_cost"], bc = b["final_cost"];
    EXPECT_NEAR(bc, cc, 1e-4 * cc) << name;
    EXPECT_LT(bc, 0.5 * static_cast<double>(b["initial_cost"])) << name;
    double max_mm = 0.0;
    for (int p = 0; p < 2; ++p) {
      max_mm = std::max(max_mm, 1000.0 * (banded_result.joint_positions[p] -
                                          ceres_result.joint_positions[p]).cwiseAbs().maxCoeff());
    }
    // Equal costs to 1e-4, and joints within 2 mm: the rigid link's free 7-block leaves a flat
    // valley where 30 iterations of the two linear solvers stop apart (measured 0.23 mm world,
    // 1.27 mm rigid, with the angular-acceleration prior on).
    EXPECT_LT(max_mm, 2.0) << name;
    std::printf("%s link: final cost ceres %.6g banded %.6g, max joint difference %.3g mm\n",
                name.c_str(), cc, bc, max_mm);
  }
  config.fusion.link = CameraLinkChoice::kWorld;
  config.fusion.fusion.estimate_heading_drift = true;
  config.fusion.fusion.heading_sensors = "all";
  config.fusion.fusion.iterations = 5;
  config.fusion.fusion.solver = SipSolver::kCeres;
  const RunReport drift_ceres = RunPipeline(*folder_, config, options);  // the same work folder:
  const nlohmann::json dc = fusion_report(drift_ceres);                  // read before the next run
  const Result drift_c = ReadResult(drift_ceres.result_path);
  config.fusion.fusion.solver = SipSolver::kBanded;
  const RunReport drift_run = RunPipeline(*folder_, config, options);
  const nlohmann::json db = fusion_report(drift_run);
  EXPECT_EQ(dc["solver"], "ceres");
  EXPECT_EQ(db["solver"], "banded");
  const double dcc = dc["final_cost"], dbc = db["final_cost"];
  EXPECT_NEAR(dbc, dcc, 1e-3 * dcc);
  const Result drift_b = ReadResult(drift_run.result_path);
  ASSERT_EQ(drift_c.heading_drift.size(), 2u);
  ASSERT_EQ(drift_b.heading_drift.size(), 2u);
  for (int p = 0; p < 2; ++p) {
    EXPECT_LT((drift_c.heading_drift[p] - drift_b.heading_drift[p]).cwiseAbs().maxCoeff(), 0.2 * 3.14159265358979323846 / 180.0) << p;
  }
  // Each sensor's first knot is held at 0 (heading_anchor_first_knot): the drift at frame 0 is
  // exactly 0; without the anchor it moves.
  const auto first_frame_drift = [](const Result& r) {
    double max_abs = 0.0;
    for (const Eigen::MatrixXd& h : r.heading_drift) max_abs = std::max(max_abs, h.col(0).cwiseAbs().maxCoeff());
    return max_abs;
  };
  const Result anchored = ReadResult(drift_run.result_path);
  ASSERT_EQ(anchored.heading_drift.size(), 2u);
  EXPECT_EQ(first_frame_drift(anchored), 0.0);
  EXPECT_GT(anchored.heading_drift[0].cwiseAbs().maxCoeff(), 0.0);  // the other knots move
  config.fusion.fusion.heading_anchor_first_knot = false;
  EXPECT_GT(first_frame_drift(ReadResult(RunPipeline(*folder_, config, options).result_path)), 0.0);
}

// capture.json "video_time_offset_s": "estimate": `vipcap run` estimates the offset from limb
// motion (real, non-periodic mocap: CMU 131_03) to within one video frame; other stages refuse.
TEST(RunTimeOffsetTest, EstimatesTheOffsetWhenAsked) {
  VIPCAP_REQUIRE_SHARED_DATA("cmu-mocap");
  TempDir tmp;
  SynthOptions o = SmallTwoPersonCapture(2);
  o.motion = testing::SharedDataPath("cmu-mocap") + "/131_03.bvh";
  o.seconds = 8.0;
  o.bystanders = 1;
  o.video_time_offset_s = 0.37;
  const std::string folder = tmp.File("capture");
  WriteSynthCapture(SynthesizeCapture(o), folder);
  Capture capture = ReadCapture(folder);
  capture.estimate_video_time_offset = true;
  capture.video_time_offset_s = 0.0;
  WriteCaptureManifest(capture);
  EXPECT_NE(ReadFileText(capture.ManifestPath()).find("\"video_time_offset_s\": \"estimate\""),
            std::string::npos);
  // `vipcap sip` (the inertial stage alone) refuses to guess.
  EXPECT_NE(testing::InputErrorOf([&] { RunInertialStage(ReadCapture(folder), "person0", {}); })
                .find("only `vipcap run` estimates it"),
            std::string::npos);
  const TimeOffsetResult r = EstimateCaptureTimeOffset(ReadCapture(folder));
  ASSERT_TRUE(r.combined.ok) << r.combined.reason;
  EXPECT_NEAR(r.combined.offset_s, 0.37, 1.0 / o.video_rate_hz);
}

// A periodic motion (the built-in walk) leaves the offset known only modulo its period: the
// default search (±2 s) fails as ambiguous, naming the way out; the run configuration's
// time_offset section narrows it, and the offset comes back to within one video frame.
TEST(RunTimeOffsetTest, PeriodicWalkNeedsANarrowerSearch) {
  TempDir tmp;
  SynthOptions o = SmallTwoPersonCapture(1);
  o.motion = "builtin:walk";
  o.seconds = 5.0;
  o.bystanders = 1;
  o.video_time_offset_s = 0.3;
  const std::string folder = tmp.File("capture");
  WriteSynthCapture(SynthesizeCapture(o), folder);
  const TimeOffsetResult wide = EstimateCaptureTimeOffset(ReadCapture(folder));
  EXPECT_FALSE(wide.combined.ok);
  EXPECT_NE(wide.combined.reason.find("ambiguous"), std::string::npos) << wide.combined.reason;

  const RunConfig config = RunConfigFromJson(
      nlohmann::json::parse(R"({"calibration": "reference", "time_offset": {"search_min_s": 0.0, "search_max_s": 0.6}})"),
      "run.json");
  EXPECT_EQ(config.time_offset.search_min_s, 0.0);
  EXPECT_EQ(config.time_offset.search_max_s, 0.6);
  const TimeOffsetResult narrow = EstimateCaptureTimeOffset(ReadCapture(folder), config.time_offset);
  ASSERT_TRUE(narrow.combined.ok) << narrow.combined.reason;
  EXPECT_NEAR(narrow.combined.offset_s, 0.3, 1.0 / o.video_rate_hz);

  // Through `vipcap run`, the failure names both ways out.
  Capture capture = ReadCapture(folder);
  capture.estimate_video_time_offset = true;
  capture.video_time_offset_s = 0.0;
  WriteCaptureManifest(capture);
  RunConfig defaults;
  defaults.calibration = "reference";  // a controlled input here: this test is about the offset
  defaults.camera = RunCameraSource::kReference;
  RunOptions options;
  options.out = tmp.File("work");
  options.quiet = true;
  const std::string message = testing::InputErrorOf([&] { RunPipeline(folder, defaults, options); });
  testing::ExpectContains(message, {"capture.json", "video_time_offset_s", "ambiguous",
                                    "give the offset", "time_offset.search_min_s"});
  // With the narrow search it runs; another search that moves the estimate recomputes the
  // stages after it (their fingerprints hold the offset), the same one reuses them.
  RunConfig narrow_config = defaults;
  narrow_config.time_offset = config.time_offset;
  narrow_config.fusion.fusion.estimate_uncertainty = false;
  const auto sip_reused = [](const RunReport& r) {
    for (const RunStageReport& s : r.stages) {
      if (s.name.rfind("sip:", 0) == 0) return s.reused;
    }
    ADD_FAILURE() << "no sip stage";
    return false;
  };
  const RunReport first = RunPipeline(folder, narrow_config, options);
  EXPECT_FALSE(sip_reused(first));
  EXPECT_TRUE(sip_reused(RunPipeline(folder, narrow_config, options)));
  narrow_config.time_offset.step_s = 0.05;  // a coarser grid: another sub-step peak
  EXPECT_FALSE(sip_reused(RunPipeline(folder, narrow_config, options)));
  RunConfig bad;
  bad.time_offset.search_min_s = 1.0;
  bad.time_offset.search_max_s = 0.0;
  std::string problem;
  EXPECT_FALSE(bad.Check(&problem));
  EXPECT_EQ(problem.rfind("time_offset.", 0), 0u) << problem;
}

TEST(RunTimeOffsetTest, NoUsableMotionIsAClearError) {
  // Without any detection the estimate cannot be made: one error naming capture.json and the key.
  TempDir tmp;
  SynthOptions o = SmallTwoPersonCapture(4);
  o.seconds = 2.0;
  const std::string folder = tmp.File("capture");
  WriteSynthCapture(SynthesizeCapture(o), folder);
  Capture capture = ReadCapture(folder);
  capture.estimate_video_time_offset = true;
  WriteCaptureManifest(capture);
  for (const auto& e : fs::directory_iterator(capture.Resolve(capture.detections->folder))) {
    fs::remove(e.path());
  }
  RunConfig config;
  config.calibration = "reference";  // a controlled input here (the upper bound): this test is about later stages
  config.camera = RunCameraSource::kReference;
  RunOptions options;
  options.out = tmp.File("work");
  options.quiet = true;
  const std::string message = testing::InputErrorOf([&] { RunPipeline(folder, config, options); });
  testing::ExpectContains(message, {"capture.json", "video_time_offset_s", "estimate", "failed",
                                    "give the offset"});
}

TEST(RunConfigTest, RoundTripsAndRejectsUnknownKeys) {
  RunConfig c;
  c.calibration = "reference";  // a controlled input here (the upper bound): this test is about later stages
  c.fusion.fusion.reprojection_sigma_px = 7.5;
  c.camera = RunCameraSource::kColmap;
  c.inertial.sip.mode = SipMode::kSop;
  const nlohmann::json j = RunConfigToJson(c);
  const RunConfig back = RunConfigFromJson(j, "config.json");
  EXPECT_EQ(back.fusion.fusion.reprojection_sigma_px, 7.5);
  EXPECT_EQ(back.camera, RunCameraSource::kColmap);
  EXPECT_EQ(back.inertial.sip.mode, SipMode::kSop);
  EXPECT_EQ(RunConfigToJson(back), j);

  nlohmann::json bad = j;
  bad["fusion"]["reprojection_sigma"] = 3;
  try {
    RunConfigFromJson(bad, "my.json");
    FAIL() << "unknown key accepted";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("my.json: fusion.reprojection_sigma: unknown key"),
              std::string::npos)
        << e.what();
  }
  nlohmann::json wrong = j;
  wrong["fusion"]["iterations"] = "many";
  EXPECT_THROW(RunConfigFromJson(wrong, "my.json"), InputError);
  nlohmann::json bad_enum = j;
  bad_enum["camera"] = "kinect";
  EXPECT_THROW(RunConfigFromJson(bad_enum, "my.json"), InputError);
  // The description lists every key with its default.
  const std::string doc = DescribeRunConfig(RunConfig());
  EXPECT_NE(doc.find("fusion.reprojection_sigma_px = 4"), std::string::npos) << doc;
  EXPECT_NE(doc.find("camera_stage.colmap.max_image_size = 1600"), std::string::npos);
}

}  // namespace
}  // namespace vipcap
