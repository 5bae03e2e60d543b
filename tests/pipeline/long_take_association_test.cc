// A long one-wearer take with harsh IMU noise through `vipcap run`: the wearer's foot-contact
// trajectory drifts by more than the position consistency's cone from one centre allows, so
// judged over the whole tracklet its only tracklet (the wearer's own) was rejected and the run
// stopped at the fusion. Judged in windows (AssociationOptions::offset_window_s) it is assigned.
#include <gtest/gtest.h>

#include <string>

#include <nlohmann/json.hpp>

#include "core/file_util.h"
#include "datasets/synth/synth.h"
#include "pipeline/run_pipeline.h"
#include "tests/pipeline/small_capture.h"
#include "tests/test_util.h"

namespace vipcap {
namespace {

using testing::TempDir;

TEST(LongTakeAssociation, DriftingWearerKeepsItsTracklet) {
  SynthOptions o = testing::CheapSmallCapture(1);
  o.motion = "builtin:walk";
  o.people = 1;
  o.bystanders = 0;
  o.seconds = 8.0;
  o.noise = MakeNoiseProfile(SynthProfile::kHarsh);
  TempDir dir;
  const std::string folder = dir.File("capture");
  WriteSynthCapture(SynthesizeCapture(o), folder);

  RunConfig config;

  config.calibration = "reference";  // a controlled input here (the upper bound): this test is about later stages
  config.camera = RunCameraSource::kReference;
  config.fusion.fusion.estimate_uncertainty = false;
  config.fusion.estimate_shape = false;
  RunOptions options;
  options.quiet = true;
  options.out = dir.File("windows");
  const RunReport run = RunPipeline(folder, config, options);
  const nlohmann::json summary =
      nlohmann::json::parse(ReadFileText(options.out + "/association.json"))["summary"];
  const int detections = summary["detections"];
  const int assigned = summary["wearers"][0]["assigned_frames"];
  std::printf("[measured] windows of %.0f s: %d of %d detections assigned\n",
              config.associate.association.offset_window_s, assigned, detections);
  EXPECT_GT(detections, 200);  // 8 s at 30 Hz, the wearer in view nearly throughout
  EXPECT_GE(assigned, 0.95 * detections);
  EXPECT_FALSE(ReadFileText(run.result_path).empty());

  // One window over the whole tracklet (the rule before 2026-12-23): nothing is assigned, and
  // the fusion has no detection to link the camera with.
  config.associate.association.offset_window_s = 0.0;
  options.out = dir.File("whole");
  testing::ExpectContains(testing::ErrorOf([&] { RunPipeline(folder, config, options); }),
                          {"cannot link the camera"});
}

}  // namespace
}  // namespace vipcap
