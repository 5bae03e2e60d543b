// `vipcap run` and `vipcap demo` as a user runs them: the AprilTag pipeline on a tiny synthetic
// capture (every output file, numpy-loadable result), --print-config, and the errors.
#include <gtest/gtest.h>

#include <filesystem>

#include "datasets/formats/result.h"
#include "test_util.h"

namespace vipcap {
namespace {

using testing::RunCommand;
using testing::TempDir;

TEST(RunCommandTest, AprilTagPipelineOnSynthCapture) {
  VIPCAP_REQUIRE_BINARY();
  TempDir tmp;
  std::string out;
  const std::string capture = tmp.File("capture");
  ASSERT_EQ(RunCommand(vipcap + " synth --motion builtin:walk --seconds 1.5 --video-rate 10 --width 640 "
                                "--height 480 --people 2 --profile realistic --no-validation-sensors "
                                "--seed 5 --quiet --out " + capture,
                       &out),
            0)
      << out;
  const std::string work = tmp.File("work");
  // vipcap synth's boards are in F^G (docs/synthesis.md): the trajectory is in the IMU world, as
  // the headings from the video (capture.json calibration "video") need.
  testing::WriteFileBytes(tmp.File("run.json"), R"({"fusion": {"link": "world"}})");
  ASSERT_EQ(RunCommand(vipcap + " run " + capture + " --out " + work + " --config " +
                           tmp.File("run.json") + " --overlay --quiet", &out),
            0)
      << out;
  EXPECT_EQ(out.find("[run]"), std::string::npos) << out;  // --quiet
  EXPECT_GT(std::filesystem::file_size(work + "/overlay/overlay.avi"), 1000u);
  EXPECT_GT(std::filesystem::file_size(work + "/overlay/residuals.png"), 1000u);
  testing::ExpectContains(out, {"camera: ", "heading: ", "sip:person0", "sip:person1", "associate: ", "fusion: ",
                                "result.npz"});
  for (const char* f : {"config.json", "stages.json", "camera/camera_trajectory.json", "sip/person0.npz",
                        "sip/person1.npz", "association.json", "result.npz", "report.json"}) {
    EXPECT_TRUE(std::filesystem::exists(work + "/" + f)) << f;
  }
  const Result r = ReadResult(work + "/result.npz");
  EXPECT_EQ(r.num_persons(), 2);
  EXPECT_EQ(r.num_frames(), 35);  // 2 s of calibration routine + 1.5 s of motion at 10 Hz
  // The capture folder as the work folder: refused, nothing written.
  EXPECT_NE(RunCommand(vipcap + " run " + capture + " --out " + capture + " --quiet", &out), 0);
  testing::ExpectContains(out, {"is the capture folder"});
  EXPECT_FALSE(std::filesystem::exists(capture + "/stages.json"));
  // Again: every stage reused.
  ASSERT_EQ(RunCommand(vipcap + " run " + capture + " --out " + work + " --config " +
                           tmp.File("run.json") + " --quiet", &out),
            0)
      << out;
  testing::ExpectContains(out, {"camera (reused)", "associate (reused)", "fusion (reused)"});
}

TEST(RunCommandTest, PrintConfigAndErrors) {
  VIPCAP_REQUIRE_BINARY();
  TempDir tmp;
  std::string out;
  ASSERT_EQ(RunCommand(vipcap + " run --print-config", &out), 0) << out;
  testing::ExpectContains(out, {"fusion.reprojection_sigma_px = 4", "camera = \"apriltag\"",
                                "inertial.sip.mode = \"sip\"", "\"fusion\": {"});
  // A config with an unknown key: one error naming the file and key.
  const std::string config = tmp.File("run.json");
  testing::WriteFileBytes(config, "{\"fusion\": {\"iteratons\": 3}}");
  EXPECT_NE(RunCommand(vipcap + " run --print-config --config " + config, &out), 0);
  testing::ExpectContains(out, {"run.json", "fusion.iteratons", "unknown key"});
  // A relative prior path is relative to the configuration file's folder, not the working
  // directory: --print-config shows it resolved.
  std::filesystem::create_directories(tmp.File("cfg"));
  const std::string relative = tmp.File("cfg/run.json");
  testing::WriteFileBytes(relative, "{\"inertial\": {\"prior\": \"priors/mine.json\"}}");
  ASSERT_EQ(RunCommand(vipcap + " run --print-config --config " + relative, &out), 0) << out;
  testing::ExpectContains(out, {"\"prior\": \"" + tmp.File("cfg/priors/mine.json") + "\""});
  // A capture that does not exist.
  EXPECT_NE(RunCommand(vipcap + " run " + tmp.File("nope") + " --out " + tmp.File("w"), &out), 0);
  testing::ExpectContains(out, {"nope"});
  // --camera given without a trajectory; an unknown camera source.
  EXPECT_NE(RunCommand(vipcap + " run x --out y --camera given", &out), 0);
  testing::ExpectContains(out, {"trajectory"});
  EXPECT_NE(RunCommand(vipcap + " run x --out y --camera kinect", &out), 0);
  testing::ExpectContains(out, {"--camera", "kinect"});
}

}  // namespace
}  // namespace vipcap
