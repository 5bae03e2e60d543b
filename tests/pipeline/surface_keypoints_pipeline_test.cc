// Surface keypoints in the fusion (fusion.surface_keypoints, body/surface_keypoints.h): a small
// synthetic walk through `vipcap run` with the default (heels and small toes) and with none.
// With them the feet (no IMU sees the ankles and feet; the detections' big toes alone leave
// their roll free) and the body after Procrustes come out closer to the truth, MPJPE no worse,
// and report.json counts more 2D terms. The option's parsing and checking.
#include <gtest/gtest.h>

#include <cstdio>

#include <nlohmann/json.hpp>

#include "body/builtin_model.h"
#include "core/file_util.h"
#include "core/name_list.h"
#include "datasets/eval/evaluate_result.h"
#include "datasets/formats/result.h"
#include "datasets/synth/synth.h"
#include "pipeline/fusion_stage.h"
#include "pipeline/run_pipeline.h"
#include "tests/pipeline/small_capture.h"
#include "tests/test_util.h"

namespace vipcap {
namespace {

using testing::TempDir;

PoseMetrics Evaluate(const std::string& result_path, const std::string& reference_path) {
  const BodyModel& model = BuiltinBodyModel();
  ResultEvaluationOptions o;
  return EvaluateResult(ReadResult(result_path), result_path, model, ReadResult(reference_path),
                        reference_path, model, o)
      .pooled;
}

int ReprojectionTerms(const std::string& report_path) {
  const nlohmann::json report = nlohmann::json::parse(ReadFileText(report_path));
  return report["fusion"]["persons"][0]["reprojection_terms"].get<int>();
}

TEST(SurfaceKeypointsPipeline, FootPointsImproveTheFit) {
  SynthOptions o = testing::SmallWalkCapture(7);
  TempDir dir;
  const std::string folder = dir.File("capture");
  WriteSynthCapture(SynthesizeCapture(o), folder);
  const std::string reference = folder + "/reference/result.npz";

  RunConfig config;

  config.calibration = "reference";  // a controlled input here (the upper bound): this test is about later stages
  config.camera = RunCameraSource::kReference;
  RunOptions options;
  options.quiet = true;
  options.out = dir.File("with");
  const RunReport with = RunPipeline(folder, config, options);
  config.fusion.surface_keypoints = "";
  options.out = dir.File("without");
  const RunReport without = RunPipeline(folder, config, options);

  const PoseMetrics a = Evaluate(with.result_path, reference);
  const PoseMetrics b = Evaluate(without.result_path, reference);
  ASSERT_EQ(a.joint_mpjpe_mm.size(), 24u);
  const double feet_a = 0.5 * (a.joint_mpjpe_mm[kLeftFoot] + a.joint_mpjpe_mm[kRightFoot]);
  const double feet_b = 0.5 * (b.joint_mpjpe_mm[kLeftFoot] + b.joint_mpjpe_mm[kRightFoot]);
  std::printf("[measured] with surface keypoints: MPJPE %.1f mm, PA %.1f mm, feet %.1f mm; "
              "without: %.1f, %.1f, %.1f mm\n",
              a.mpjpe_mm, a.pa_mpjpe_mm, feet_a, b.mpjpe_mm, b.pa_mpjpe_mm, feet_b);
  EXPECT_LT(feet_a, feet_b - 1.0);  // measured 45.3 vs 47.8 mm
  EXPECT_LT(a.pa_mpjpe_mm, b.pa_mpjpe_mm);  // 32.9 vs 33.7 mm
  EXPECT_LE(a.mpjpe_mm, b.mpjpe_mm + 0.5);  // 38.1 vs 38.3 mm
  EXPECT_GT(ReprojectionTerms(with.report_path), ReprojectionTerms(without.report_path));
}

TEST(SurfaceKeypointsPipeline, OptionParsingAndCheck) {
  EXPECT_EQ(SplitNameList(" Nose, LHeel,,RSmallToe "),
            (std::vector<std::string>{"Nose", "LHeel", "RSmallToe"}));
  EXPECT_TRUE(SplitNameList("").empty());
  FusionStageOptions o;
  EXPECT_TRUE(o.Check());
  o.surface_keypoints = "";
  EXPECT_TRUE(o.Check());
  o.surface_keypoints = "Nose,Neck";
  std::string problem;
  EXPECT_FALSE(o.Check(&problem));
  ::vipcap::testing::ExpectContains(problem, {"surface_keypoints", "'Neck'"});
}

}  // namespace
}  // namespace vipcap
