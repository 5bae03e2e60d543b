// Heading drift through `vipcap run` (fusion.estimate_heading_drift): on a capture whose IMUs
// drift about the vertical, the fusion recovers the drift of the sensors whose heading the video
// observes and holds the others at 0.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>

#include <nlohmann/json.hpp>

#include "body/builtin_model.h"
#include "core/file_util.h"
#include "datasets/eval/evaluate_result.h"
#include "datasets/formats/result.h"
#include "datasets/synth/synth.h"
#include "pipeline/run_pipeline.h"
#include "tests/pipeline/small_capture.h"
#include "tests/test_util.h"

namespace vipcap {
namespace {

using testing::TempDir;

constexpr double kDeg = 3.14159265358979323846 / 180.0;

double Mpjpe(const std::string& result_path, const std::string& reference_path) {
  const BodyModel& model = BuiltinBodyModel();
  return EvaluateResult(ReadResult(result_path), result_path, model, ReadResult(reference_path),
                        reference_path, model, ResultEvaluationOptions())
      .pooled.mpjpe_mm;
}

// RMS over frames of δ_est − δ_true and of δ_true (deg) for one sensor, matched by name.
struct DriftError {
  double error_deg = 0.0, truth_deg = 0.0, estimate_max_deg = 0.0;
};
DriftError CompareDrift(const Result& estimate, const Result& truth, const std::string& sensor) {
  const auto row = [&](const Result& r) {
    const auto& names = r.sensor_names.at(0);
    const auto it = std::find(names.begin(), names.end(), sensor);
    EXPECT_NE(it, names.end()) << sensor;
    return static_cast<int>(it - names.begin());
  };
  const Eigen::VectorXd e = estimate.heading_drift.at(0).row(row(estimate)).transpose();
  const Eigen::VectorXd g = truth.heading_drift.at(0).row(row(truth)).transpose();
  EXPECT_EQ(e.size(), g.size());
  DriftError d;
  d.error_deg = std::sqrt((e - g).squaredNorm() / e.size()) / kDeg;
  d.truth_deg = std::sqrt(g.squaredNorm() / g.size()) / kDeg;
  d.estimate_max_deg = e.cwiseAbs().maxCoeff() / kDeg;
  return d;
}

TEST(HeadingDriftPipeline, RecoversTheDriftOfObservedSensors) {
  // 4 s of walking, one wearer, every sensor drifting: a ramp of N(0, 3²) deg/s per sensor (the
  // slow drift of magnetometer-free heading) plus a small wander (OU, 2°, τ = 10 s); keypoint
  // noise 1 px and nothing else that would blur the comparison.
  SynthOptions o = testing::SmallWalkCapture(11);
  o.seconds = 4.0;
  o.noise = MakeNoiseProfile(SynthProfile::kClean);
  o.noise.heading_drift_rate_deg_per_s = 3.0;
  o.noise.heading_drift_deg = 2.0;
  o.noise.heading_drift_time_constant_s = 10.0;
  o.noise.keypoint_noise_px = 1.0;
  TempDir dir;
  const std::string folder = dir.File("capture");
  WriteSynthCapture(SynthesizeCapture(o), folder);
  const std::string reference_path = folder + "/reference/result.npz";
  const Result truth = ReadResult(reference_path);

  RunConfig config;

  config.calibration = "reference";  // a controlled input here (the upper bound): this test is about later stages
  config.camera = RunCameraSource::kReference;
  config.fusion.fusion.estimate_uncertainty = false;
  RunOptions options;
  options.quiet = true;
  config.fusion.fusion.estimate_heading_drift = false;
  options.out = dir.File("off");
  const RunReport off = RunPipeline(folder, config, options);
  config.fusion.fusion.estimate_heading_drift = true;  // the default
  options.out = dir.File("on");
  const RunReport on = RunPipeline(folder, config, options);

  // The default "observed" rule: the shins (ankle, toes, heels below them); not the back on the
  // pelvis (the root: its heading is the body's), the wrists (only the wrist keypoint below a
  // forearm) nor the head (no face points by default).
  const nlohmann::json report = nlohmann::json::parse(ReadFileText(on.report_path))["fusion"];
  EXPECT_EQ(report["solver"], "banded");  // the per-frame drift keeps the band
  const std::vector<std::string> expected = {"left_shin", "right_shin"};
  EXPECT_EQ(report["persons"][0]["heading_sensors"].get<std::vector<std::string>>(), expected);

  const Result estimate = ReadResult(on.result_path);
  int drifting = 0;
  for (const std::string& sensor : expected) {
    const DriftError d = CompareDrift(estimate, truth, sensor);
    std::printf("[measured] %s: drift RMS %.1f deg, estimate error RMS %.1f deg\n", sensor.c_str(),
                d.truth_deg, d.error_deg);
    EXPECT_LT(d.error_deg, 3.0) << sensor;  // measured 0.6 and 2.0°
    if (d.truth_deg > 3.0) {
      EXPECT_LT(d.error_deg, 0.5 * d.truth_deg) << sensor;  // right shin: truth 5.9°
      ++drifting;
    }
  }
  EXPECT_GE(drifting, 1);  // the capture really drifts
  for (const std::string sensor : {"left_wrist", "right_wrist", "head", "back"}) {
    EXPECT_EQ(CompareDrift(estimate, truth, sensor).estimate_max_deg, 0.0) << sensor;
  }
  // The joints get better (MPJPE 33.4 → 32.8 mm; with the back sensor on the pelvis estimated
  // too, as the rule did before 2026-12-23, they got worse: 38.0 → 39.4 mm before the prior refit).
  const double mpjpe_off = Mpjpe(off.result_path, reference_path);
  const double mpjpe_on = Mpjpe(on.result_path, reference_path);
  std::printf("[measured] MPJPE without drift estimation %.1f mm, with %.1f mm\n", mpjpe_off, mpjpe_on);
  EXPECT_LT(mpjpe_on, mpjpe_off);

  // "all" estimates every sensor; a name that is no sensor is one clear error.
  config.fusion.fusion.heading_sensors = "all";
  options.out = dir.File("all");
  const RunReport all = RunPipeline(folder, config, options);
  EXPECT_EQ(nlohmann::json::parse(ReadFileText(all.report_path))["fusion"]["persons"][0]["heading_sensors"].size(), 6u);
  config.fusion.fusion.heading_sensors = "left_shin, left_knee";
  options.out = dir.File("bad");
  testing::ExpectContains(testing::ErrorOf([&] { RunPipeline(folder, config, options); }),
                          {"'left_knee' is no wearer's sensor"});
}

}  // namespace
}  // namespace vipcap
