// `vipcap synth` as a user runs it: a fast IMU-only capture, one clear error for a bad motion,
// a refused non-empty --out, --force over a previous output, --help.
#include <gtest/gtest.h>

#include <filesystem>

#include "datasets/formats/capture.h"
#include "datasets/formats/result.h"
#include "test_util.h"

namespace fs = std::filesystem;

namespace vipcap {
namespace {

using testing::RunCommand;
using testing::TempDir;

int Lines(const std::string& s) {
  int n = 0;
  for (char c : s) n += c == '\n';
  return n;
}

TEST(SynthCliTest, ImuOnlyCapture) {
  VIPCAP_REQUIRE_BINARY();
  TempDir tmp;
  std::string out;
  ASSERT_EQ(RunCommand(vipcap + " synth --motion builtin:walk --seconds 1 --no-video --out " +
                           tmp.File("cap") + " --quiet",
                       &out),
            0)
      << out;
  EXPECT_TRUE(out.empty()) << "--quiet printed: " << out;
  const Capture c = ReadCapture(tmp.File("cap"));
  EXPECT_EQ(c.persons.size(), 1u);
  EXPECT_FALSE(c.video.has_value());
  EXPECT_EQ(ReadCaptureImu(c, 0).sensors[0].num_samples(), 61);
  EXPECT_EQ(ReadResult(c.Resolve(c.reference)).num_frames_60Hz(), 61);
  // Without --quiet: progress and a summary on stderr, prefixed [synth].
  ASSERT_EQ(RunCommand(vipcap + " synth --motion builtin:squat --seconds 1 --no-video --people 2 "
                                "--profile harsh --seed 3 --out " + tmp.File("cap2"),
                       &out),
            0)
      << out;
  EXPECT_NE(out.find("[synth] wrote"), std::string::npos) << out;
  EXPECT_EQ(ReadCapture(tmp.File("cap2")).persons.size(), 2u);
}

TEST(SynthCliTest, BadMotionIsOneClearError) {
  VIPCAP_REQUIRE_BINARY();
  TempDir tmp;
  std::string out;
  EXPECT_EQ(RunCommand(vipcap + " synth --motion builtin:moonwalk --no-video --out " +
                           tmp.File("cap"),
                       &out),
            1);
  EXPECT_EQ(Lines(out), 2) << out;  // the "synthesising" line and one error line
  EXPECT_NE(out.find("vipcap: error: builtin:moonwalk: unknown built-in motion"), std::string::npos)
      << out;
  EXPECT_NE(out.find("builtin:walk"), std::string::npos) << out;  // says what is allowed
  EXPECT_FALSE(fs::exists(tmp.File("cap")));
  EXPECT_EQ(RunCommand(vipcap + " synth --motion " + tmp.File("none.bvh") + " --quiet --out " +
                           tmp.File("cap"),
                       &out),
            1);
  EXPECT_EQ(Lines(out), 1) << out;
  EXPECT_NE(out.find("motion file not found"), std::string::npos) << out;
}

TEST(SynthCliTest, RefusesNonEmptyOutAndForceReplacesOnlyASynthOutput) {
  VIPCAP_REQUIRE_BINARY();
  TempDir tmp;
  std::string out;
  const std::string base = vipcap + " synth --motion builtin:walk --seconds 1 --no-video --quiet ";
  ASSERT_EQ(RunCommand(base + "--out " + tmp.File("cap"), &out), 0) << out;
  EXPECT_EQ(RunCommand(base + "--out " + tmp.File("cap"), &out), 1);
  EXPECT_NE(out.find("is not empty"), std::string::npos) << out;
  EXPECT_NE(out.find("--force"), std::string::npos) << out;
  EXPECT_EQ(RunCommand(base + "--seed 2 --force --out " + tmp.File("cap"), &out), 0) << out;
  EXPECT_NE(ReadCapture(tmp.File("cap")).description.find("seed 2"), std::string::npos);
  fs::create_directories(tmp.File("mine"));
  testing::WriteFileBytes(tmp.File("mine/data.txt"), "x");
  EXPECT_EQ(RunCommand(base + "--force --out " + tmp.File("mine"), &out), 1);
  EXPECT_NE(out.find("not a previous `vipcap synth` output"), std::string::npos) << out;
  EXPECT_EQ(testing::ReadFileBytes(tmp.File("mine/data.txt")), "x");
}

TEST(SynthCliTest, Help) {
  VIPCAP_REQUIRE_BINARY();
  std::string out;
  ASSERT_EQ(RunCommand(vipcap + " synth --help", &out), 0) << out;
  for (const char* opt : {"--motion", "--people", "--bystanders", "--profile", "--seed",
                          "--seconds", "--no-video", "--force", "--out"}) {
    EXPECT_NE(out.find(opt), std::string::npos) << opt;
  }
  EXPECT_NE(RunCommand(vipcap + " synth --motion builtin:walk --profile noisy --out x", &out), 0);
}

}  // namespace
}  // namespace vipcap
