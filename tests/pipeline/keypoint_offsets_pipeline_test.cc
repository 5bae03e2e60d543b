// The keypoint model in `vipcap run` (fusion.estimate_keypoint_offsets): on a capture whose
// detector puts the hips 5 cm below and 2.5 cm outside SMPL's hip joints (vipcap synth's foreign
// keypoint offsets), the estimated hip offsets point down and out, report.json lists them, and
// the option off leaves the run as it was.
#include <gtest/gtest.h>

#include <filesystem>
#include <nlohmann/json.hpp>

#include "core/file_util.h"
#include "datasets/formats/result.h"
#include "pipeline/run_pipeline.h"
#include "tests/pipeline/small_capture.h"
#include "tests/test_util.h"

namespace vipcap {
namespace {

TEST(KeypointOffsetsPipeline, EstimatesTheDetectorsHipOffsets) {
  testing::TempDir dir;
  SynthOptions s = testing::SmallWalkCapture(11);
  s.noise = MakeNoiseProfile(SynthProfile::kClean);
  s.noise.keypoint_offset_scale = 1.0;  // SynthKeypointOffset: hips (±0.025, −0.05, 0) m
  s.seconds = 3.0;
  const std::string capture = dir.File("capture");
  WriteSynthCapture(SynthesizeCapture(s), capture);
  RunConfig config;
  config.calibration = "reference";  // a controlled input: this test is about the keypoint model
  config.camera = RunCameraSource::kReference;
  config.fusion.estimate_keypoint_offsets = true;
  config.fusion.keypoint_offsets.min_observations = 10;
  RunOptions options;
  options.out = dir.File("work");
  options.quiet = true;
  const RunReport report = RunPipeline(capture, config, options);
  const nlohmann::json j = nlohmann::json::parse(ReadFileText(report.report_path));
  ASSERT_TRUE(j["fusion"].contains("keypoint_offsets")) << j["fusion"].dump();
  const nlohmann::json& joints = j["fusion"]["keypoint_offsets"][0]["joints"];
  ASSERT_TRUE(joints.contains("left_hip") && joints.contains("right_hip")) << joints.dump();
  const auto left = joints["left_hip"]["offset_cm"], right = joints["right_hip"]["offset_cm"];
  EXPECT_LT(left[1].get<double>(), -2.0) << left.dump();    // down (truth −5 cm)
  EXPECT_LT(right[1].get<double>(), -2.0) << right.dump();
  EXPECT_GT(left[0].get<double>() - right[0].get<double>(), 1.0);  // apart (truth +5 cm)
  EXPECT_TRUE(j["fusion"]["first_solve"].is_object());  // the solve before the offsets is reported
  // Off (the default): no offsets, one solve.
  config.fusion.estimate_keypoint_offsets = false;
  const RunReport off = RunPipeline(capture, config, options);
  const nlohmann::json k = nlohmann::json::parse(ReadFileText(off.report_path));
  EXPECT_FALSE(k["fusion"].contains("keypoint_offsets"));
}

}  // namespace
}  // namespace vipcap
