// `vipcap camera` as a user runs it: on a tiny `vipcap synth` capture, and its errors.
#include <gtest/gtest.h>

#include <algorithm>

#include <filesystem>

#include "pipeline/camera_trajectory_io.h"
#include "test_util.h"

namespace vipcap {
namespace {

using testing::RunCommand;
using testing::TempDir;

TEST(CameraCommandTest, AprilTagOnSynthCapture) {
  VIPCAP_REQUIRE_BINARY();
  TempDir tmp;
  std::string out;
  const std::string capture = tmp.File("capture");
  ASSERT_EQ(RunCommand(vipcap + " synth --motion builtin:walk --seconds 1 --video-rate 5 --width 640 --height 480 "
                                "--profile clean --no-validation-sensors --seed 4 --quiet --out " +
                           capture,
                       &out),
            0)
      << out;
  const std::string dir = tmp.File("cam");
  ASSERT_EQ(RunCommand(vipcap + " camera " + capture + " --out " + dir + " --quiet", &out), 0)
      << out;
  EXPECT_EQ(out.find("[camera]"), std::string::npos) << out;  // --quiet: no progress
  testing::ExpectContains(out, {"apriltag: ", "frames valid", "RMS", "camera_trajectory.json",
                                "vs reference: unaligned", "SE(3)-aligned", "ATE RMSE", "rotation RMSE"});
  const CameraTrajectoryFile t = ReadCameraTrajectory(dir + "/camera_trajectory.json");
  EXPECT_EQ(t.method, "apriltag");
  EXPECT_TRUE(t.metric);
  EXPECT_GE(t.num_frames(), 5);
  EXPECT_GE(t.num_valid(), t.num_frames() / 2);

  EXPECT_NE(out.find("smoothed "), std::string::npos) << out;  // smoothing in time: the default

  // Without --quiet the progress goes to stderr. --no-smoothing keeps the per-frame poses: the
  // same frames valid, other poses.
  const std::string dir2 = tmp.File("cam2");
  ASSERT_EQ(RunCommand(vipcap + " camera " + capture + " --out " + dir2 + " --no-smoothing", &out), 0) << out;
  testing::ExpectContains(out, {"[camera]", "frame"});
  EXPECT_EQ(out.find("smoothed "), std::string::npos) << out;
  const CameraTrajectoryFile raw = ReadCameraTrajectory(dir2 + "/camera_trajectory.json");
  EXPECT_EQ(raw.valid, t.valid);
  double max_change = 0.0;
  for (int f = 0; f < t.num_frames(); ++f) {
    max_change = std::max(max_change, (raw.cam_from_world[f] - t.cam_from_world[f]).cwiseAbs().maxCoeff());
  }
  EXPECT_GT(max_change, 1e-6);
}

TEST(CameraCommandTest, Errors) {
  VIPCAP_REQUIRE_BINARY();
  TempDir tmp;
  std::string out;
  const std::string capture = tmp.File("capture");
  ASSERT_EQ(RunCommand(vipcap + " synth --motion builtin:walk --seconds 1 --no-video --quiet --out " + capture, &out), 0)
      << out;
  EXPECT_NE(RunCommand(vipcap + " camera " + capture + " --out " + tmp.File("a") + " --quiet",
                       &out),
            0);
  testing::ExpectContains(out, {"capture.json", "no video"});
  EXPECT_FALSE(std::filesystem::exists(tmp.File("a/camera_trajectory.json")));

  EXPECT_NE(RunCommand(vipcap + " camera " + capture + " --out " + tmp.File("b") +
                           " --method sfm --quiet",
                       &out),
            0);
  testing::ExpectContains(out, {"--method", "sfm"});
  EXPECT_NE(RunCommand(vipcap + " camera " + tmp.File("missing") + " --out " + tmp.File("c"),
                       &out),
            0);
}

}  // namespace
}  // namespace vipcap
