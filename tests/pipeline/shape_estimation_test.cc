// Shape estimation in the fusion stage (fusion.estimate_shape, docs/shape-estimation.md): a small
// synthetic capture whose capture.json lost its betas runs through vipcap run; the result's
// betas are estimated (non-zero, in Result.betas and report.json), the posed joints (MPJPE) are
// better than the β = 0 run's, and report.json says where each wearer's shape came from.
// What is NOT asserted, because it does not hold on this capture (docs/shape-estimation.md,
// "Status"): that the rest skeleton (or the stature) is closer to the truth than the mean
// shape's. With the fusion's poses held, β absorbs the poses' errors; both are printed.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>

#include <nlohmann/json.hpp>

#include "body/builtin_model.h"
#include "body/lbs.h"
#include "core/file_util.h"
#include "datasets/formats/capture.h"
#include "datasets/eval/evaluate_result.h"
#include "datasets/formats/result.h"
#include "datasets/synth/synth.h"
#include "pipeline/run_pipeline.h"
#include "tests/pipeline/small_capture.h"
#include "tests/test_util.h"

namespace vipcap {
namespace {

using testing::TempDir;

// Rest joints relative to the pelvis (the skeleton's shape; the pelvis' own rest position trades
// off against the translation).
double RootRelativeRestJointRmsM(const Eigen::VectorXd& a, const Eigen::VectorXd& b) {
  const BodyModel& model = BuiltinBodyModel();
  std::vector<double> ra(72), rb(72);
  RestJoints(model, a.data(), static_cast<int>(a.size()), ra.data());
  RestJoints(model, b.data(), static_cast<int>(b.size()), rb.data());
  double sum = 0.0;
  for (int j = 1; j < 24; ++j) {
    for (int c = 0; c < 3; ++c) {
      const double d = (ra[3 * j + c] - ra[c]) - (rb[3 * j + c] - rb[c]);
      sum += d * d;
    }
  }
  return std::sqrt(sum / 24.0);
}

// Stature of shape β: max − min of the rest mesh's y (m).
double Stature(const Eigen::VectorXd& betas) {
  const BodyModel& model = BuiltinBodyModel();
  const BodyEvaluation e = EvaluateBody(model, Eigen::VectorXd::Zero(72), betas, Eigen::Vector3d::Zero());
  return e.vertices.col(1).maxCoeff() - e.vertices.col(1).minCoeff();
}

double MpjpeMm(const std::string& result_path, const std::string& reference_path) {
  const BodyModel& model = BuiltinBodyModel();
  ResultEvaluationOptions o;
  o.frame = EvaluationFrame::kWorld;
  return EvaluateResult(ReadResult(result_path), result_path, model, ReadResult(reference_path),
                        reference_path, model, o)
      .pooled.mpjpe_mm;
}

TEST(ShapeEstimationPipeline, CaptureWithoutBetasGetsEstimatedBetas) {
  SynthOptions o = testing::SmallWalkCapture(5);
  o.betas_std = 1.0;
  TempDir dir;
  const std::string folder = dir.File("capture");
  WriteSynthCapture(SynthesizeCapture(o), folder);
  // The truth, then the manifest without it.
  nlohmann::json manifest = nlohmann::json::parse(ReadFileText(folder + "/capture.json"));
  ASSERT_TRUE(manifest["persons"][0].contains("betas"));
  const std::vector<double> truth_v = manifest["persons"][0]["betas"].get<std::vector<double>>();
  const Eigen::VectorXd truth = Eigen::Map<const Eigen::VectorXd>(truth_v.data(), truth_v.size());
  manifest["persons"][0].erase("betas");
  WriteTextAtomically(folder + "/capture.json", manifest.dump(2) + "\n");

  RunConfig config;

  config.calibration = "reference";  // a controlled input here (the upper bound): this test is about later stages
  config.camera = RunCameraSource::kReference;
  RunOptions options;
  options.out = dir.File("work");
  options.quiet = true;
  const RunReport run = RunPipeline(folder, config, options);
  const Result result = ReadResult(run.result_path);
  ASSERT_EQ(result.num_persons(), 1);
  const Eigen::VectorXd estimated = result.betas.row(0).transpose();
  ASSERT_EQ(estimated.size(), truth.size());
  EXPECT_GT(estimated.norm(), 0.1);  // really estimated, not the zeros of "no betas"
  const Eigen::VectorXd zero = Eigen::VectorXd::Zero(truth.size());
  const double stature_error_estimated = std::abs(Stature(estimated) - Stature(truth));
  const double stature_error_zero = std::abs(Stature(zero) - Stature(truth));
  std::printf("rest-joint RMS: estimated %.1f mm, zero %.1f mm; stature error %.1f vs %.1f mm\n",
              1e3 * RootRelativeRestJointRmsM(estimated, truth), 1e3 * RootRelativeRestJointRmsM(zero, truth),
              1e3 * stature_error_estimated, 1e3 * stature_error_zero);

  // report.json: the source, the betas, the fit and the first (β = 0) solve.
  const nlohmann::json report = nlohmann::json::parse(ReadFileText(run.report_path));
  ASSERT_TRUE(report["fusion"].contains("shape")) << report.dump(2);
  const nlohmann::json& shape = report["fusion"]["shape"];
  ASSERT_EQ(shape.size(), 1u);
  EXPECT_EQ(shape[0]["source"], "estimated");
  EXPECT_TRUE(shape[0]["fit"]["estimated"].get<bool>());
  EXPECT_NEAR(shape[0]["betas"][0].get<double>(), estimated[0], 1e-12);
  EXPECT_LT(shape[0]["fit"]["rms_px"].get<double>(), shape[0]["fit"]["rms_px_initial"].get<double>());
  EXPECT_TRUE(report["fusion"].contains("first_solve"));

  // Off: the mean shape, said so.
  config.fusion.estimate_shape = false;
  const std::string reference = folder + "/reference/result.npz";
  const double mpjpe_estimated = MpjpeMm(run.result_path, reference);
  const RunReport off = RunPipeline(folder, config, options);
  EXPECT_EQ(ReadResult(off.result_path).betas.norm(), 0.0);
  const double mpjpe_zero = MpjpeMm(off.result_path, reference);
  std::printf("MPJPE: estimated shape %.1f mm, beta = 0 %.1f mm\n", mpjpe_estimated, mpjpe_zero);
  EXPECT_LT(mpjpe_estimated, mpjpe_zero);
  const nlohmann::json off_report = nlohmann::json::parse(ReadFileText(off.report_path));
  EXPECT_EQ(off_report["fusion"]["shape"][0]["source"], "zero");
  EXPECT_FALSE(off_report["fusion"].contains("first_solve"));
}

}  // namespace
}  // namespace vipcap

