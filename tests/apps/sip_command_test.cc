// `vipcap sip` as a user runs it: on a `vipcap synth --no-video` capture, then `vipcap eval`.
#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>

#include "datasets/formats/result.h"
#include "test_util.h"

namespace vipcap {
namespace {

using testing::RunCommand;
using testing::TempDir;

// Every file under `folder` with its bytes.
std::map<std::string, std::string> Snapshot(const std::string& folder) {
  std::map<std::string, std::string> files;
  for (const auto& e : std::filesystem::recursive_directory_iterator(folder)) {
    if (e.is_regular_file()) files[e.path().string()] = testing::ReadFileBytes(e.path().string());
  }
  return files;
}

int Lines(const std::string& text) {
  return static_cast<int>(std::count(text.begin(), text.end(), '\n'));
}

TEST(SipCommandTest, SynthThenSipThenEval) {
  VIPCAP_REQUIRE_BINARY();
  TempDir tmp;
  std::string out;
  const std::string capture = tmp.File("capture");
  ASSERT_EQ(RunCommand(vipcap + " synth --motion builtin:walk --seconds 4 --no-video --profile "
                                "realistic --seed 2 --quiet --out " + capture,
                       &out),
            0)
      << out;
  const auto before = Snapshot(capture);
  ASSERT_GE(before.size(), 3u);

  // An IMU-only capture with independent random headings declares no calibration (nothing could
  // give them): no silent reference — an error that names capture.json and the ways out.
  EXPECT_EQ(RunCommand(vipcap + " sip " + capture + " --out " + tmp.File("none") + " --quiet", &out), 1);
  EXPECT_EQ(Lines(out), 1) << out;
  testing::ExpectContains(out, {"capture.json", "no calibration declared", "--calib reference", "upper bound"});

  // The reference motion on request: the upper bound the CLI plumbing is tested with here.
  const std::string dir = tmp.File("sip");
  ASSERT_EQ(RunCommand(vipcap + " sip " + capture + " --out " + dir + " --quiet --calib reference", &out), 0) << out;
  // --quiet: no progress; the solver's full report (stderr) and the one-line summary (stdout).
  EXPECT_EQ(out.find("[sip]"), std::string::npos) << out;
  testing::ExpectContains(out, {"person0: ", "linear solver", "orientation RMS", "result.npz"});

  const Result r = ReadResult(dir + "/result.npz");
  ASSERT_EQ(r.num_persons(), 1);
  EXPECT_EQ(r.sensor_names[0].size(), 6u);  // tracking sensors only
  EXPECT_EQ(r.num_frames(), r.num_frames_60Hz());
  EXPECT_EQ(r.num_frames_60Hz(), 4 * 60 + 1);
  EXPECT_TRUE(r.poses_60Hz[0].allFinite());
  std::map<std::string, double> stats;
  for (size_t i = 0; i < r.residual_names.size(); ++i) stats[r.residual_names[i]] = r.residual_stats(0, i);
  for (const char* name : {"sop_iterations", "sip_iterations", "sip_initial_cost", "sip_final_cost",
                           "sip_total_s", "sip_linear_solver_s", "sip_jacobian_s",
                           "orientation_rms_deg", "acceleration_rms_mps2"}) {
    ASSERT_EQ(stats.count(name), 1u) << name;
    EXPECT_TRUE(std::isfinite(stats[name])) << name;
  }
  EXPECT_GE(stats["sip_iterations"], 1.0);
  EXPECT_LE(stats["sip_final_cost"], stats["sip_initial_cost"]);

  std::ifstream calib_in(dir + "/calibration.json");
  const nlohmann::json calib = nlohmann::json::parse(calib_in);
  ASSERT_EQ(calib["sensors"].size(), 6u);
  EXPECT_EQ(calib["sensors"][0]["bone_from_sensor"].size(), 3u);
  EXPECT_TRUE(calib["sensors"][0].contains("heading_deg"));
  std::ifstream summary_in(dir + "/summary.json");
  const nlohmann::json summary = nlohmann::json::parse(summary_in);
  ASSERT_EQ(summary["phases"].size(), 2u);
  EXPECT_EQ(summary["mode"], "sip");
  EXPECT_EQ(summary["phases"][1]["iterations"].get<double>(), stats["sip_iterations"]);

  // vipcap eval reads it (IMU-only: identity cameras on both sides, every frame evaluated).
  ASSERT_EQ(RunCommand(vipcap + " eval --quiet --pred " + dir + "/result.npz --ref " + capture +
                           "/reference/result.npz --out " + tmp.File("eval.json"),
                       &out),
            0)
      << out;
  EXPECT_NE(out.find("MPJPE"), std::string::npos) << out;
  std::ifstream eval_in(tmp.File("eval.json"));
  const nlohmann::json eval = nlohmann::json::parse(eval_in);
  EXPECT_GT(eval["pooled"]["frames"]["used"].get<int>(), 100) << eval["pooled"]["frames"];
  // SIP on a realistic capture: the hips/shoulders well below a random pose's ~60°.
  EXPECT_LT(eval["pooled"]["sip"]["sip_joint_angular_error_deg"].get<double>(), 30.0);

  // SOP into the same folder (its own outputs may be replaced).
  ASSERT_EQ(RunCommand(vipcap + " sip " + capture + " --out " + dir + " --mode sop --quiet --calib reference", &out),
            0)
      << out;
  const Result sop = ReadResult(dir + "/result.npz");
  EXPECT_EQ(std::count(sop.residual_names.begin(), sop.residual_names.end(), "sip_iterations"), 0);

  // Bad input: exit 1 and one line naming the flag and the value.
  struct Bad {
    std::string args;
    std::vector<std::string> parts;
  };
  const Bad bad[] = {
      {"--mode fast", {"--mode", "fast"}},
      {"--person nobody", {"nobody", "person0"}},
      {"--solver magic", {"--solver", "magic"}},
      {"--calib pose", {"--heading"}},
      {"--heading north", {"--heading", "north"}},
      {"--calib-pose standing --heading forward:back:0,0,1", {"--calib-pose", "standing"}},
      {"--calib reference --heading forward:back:0,0,1", {"--calib"}},
      {"--calib declared --heading forward:back:0,0,1", {"--calib", "declared"}},
      {"--calib reference --headings h.json", {"--headings"}},
      {"--rate -5", {"--rate", "-5"}},
      {"--iterations x", {"--iterations", "x"}},
      {"--calib-window soon --heading forward:back:0,0,1", {"--calib-window", "soon"}},
      {"--heading forward:nosuchsensor:0,0,1", {"nosuchsensor"}},
  };
  for (const Bad& b : bad) {
    SCOPED_TRACE(b.args);
    EXPECT_EQ(RunCommand(vipcap + " sip " + capture + " --out " + tmp.File("bad") + " --quiet " +
                             b.args,
                         &out),
              1);
    EXPECT_EQ(Lines(out), 1) << out;
    testing::ExpectContains(out, b.parts);
  }
  // --out inside the capture so that result.npz would replace the reference: refused.
  EXPECT_EQ(RunCommand(vipcap + " sip " + capture + " --out " + capture + "/reference --quiet --calib reference", &out),
            1);
  EXPECT_EQ(Lines(out), 1) << out;
  EXPECT_NE(out.find("result.npz"), std::string::npos) << out;

  // The capture's files are untouched (same set, same bytes).
  EXPECT_EQ(Snapshot(capture), before);
}

// An IMU-only suit with one inertial frame: synth declares the SIP routine (T-pose, the back
// sensor's z forward) and `vipcap sip` calibrates from it by default, reading no reference.
TEST(SipCommandTest, SharedFrameImuOnlyFromTheDeclaredRoutine) {
  VIPCAP_REQUIRE_BINARY();
  TempDir tmp;
  std::string out;
  const std::string capture = tmp.File("capture");
  ASSERT_EQ(RunCommand(vipcap + " synth --motion builtin:walk --seconds 4 --no-video --shared-heading "
                                "--profile realistic --seed 2 --quiet --out " + capture, &out), 0) << out;
  std::ifstream manifest_in(capture + "/capture.json");
  const nlohmann::json manifest = nlohmann::json::parse(manifest_in);
  EXPECT_EQ(manifest["persons"][0]["calibration"]["heading"], "forward:back:0,0,1");
  ASSERT_EQ(RunCommand(vipcap + " sip " + capture + " --out " + tmp.File("sip"), &out), 0) << out;
  EXPECT_EQ(out.find("upper bound"), std::string::npos) << out;  // not the reference
  std::ifstream calib_in(tmp.File("sip/calibration.json"));
  const nlohmann::json calib = nlohmann::json::parse(calib_in);
  EXPECT_NE(calib.dump().find("forward"), std::string::npos) << calib.dump();
  // Joint angles are free of the IMU-only heading gauge: SIP well below a random pose's ~60°.
  ASSERT_EQ(RunCommand(vipcap + " eval --quiet --pred " + tmp.File("sip/result.npz") + " --ref " +
                           capture + "/reference/result.npz --out " + tmp.File("eval.json"), &out), 0) << out;
  std::ifstream eval_in(tmp.File("eval.json"));
  const nlohmann::json eval = nlohmann::json::parse(eval_in);
  EXPECT_LT(eval["pooled"]["sip"]["sip_joint_angular_error_deg"].get<double>(), 30.0);
}

// A capture whose declaration says the headings come from the video: `vipcap sip` says how to get
// them, then takes them from the heading.json `vipcap run` wrote (the same calibration).
TEST(SipCommandTest, DeclaredVideoHeadingsFromARun) {
  VIPCAP_REQUIRE_BINARY();
  TempDir tmp;
  std::string out;
  const std::string capture = tmp.File("capture");
  ASSERT_EQ(RunCommand(vipcap + " synth --motion builtin:walk --seconds 4 --video-rate 15 --seed 3 "
                                "--no-validation-sensors --quiet --out " + capture, &out), 0) << out;
  EXPECT_EQ(RunCommand(vipcap + " sip " + capture + " --out " + tmp.File("s0") + " --quiet", &out), 1);
  testing::ExpectContains(out, {"capture.json", "heading", "video", "vipcap run", "--headings"});

  std::ofstream(tmp.File("config.json")) << R"({"fusion": {"link": "world"}})";
  ASSERT_EQ(RunCommand(vipcap + " run " + capture + " --camera reference --quiet --config " +
                           tmp.File("config.json") + " --out " + tmp.File("work"), &out), 0) << out;
  ASSERT_EQ(RunCommand(vipcap + " sip " + capture + " --out " + tmp.File("s1") + " --quiet --headings " +
                           tmp.File("work/heading.json"), &out), 0) << out;
  std::ifstream heading_in(tmp.File("work/heading.json")), calib_in(tmp.File("s1/calibration.json"));
  const nlohmann::json heading = nlohmann::json::parse(heading_in), calib = nlohmann::json::parse(calib_in);
  std::map<std::string, double> found;
  for (const auto& s : calib["sensors"]) found[s["name"].get<std::string>()] = s["heading_deg"].get<double>();
  ASSERT_EQ(heading["persons"][0]["sensors"].size(), found.size());
  for (const auto& s : heading["persons"][0]["sensors"]) {
    const std::string name = s["name"].get<std::string>();
    ASSERT_EQ(found.count(name), 1u) << name;
    const double d = std::remainder(found[name] - s["heading_deg"].get<double>(), 360.0);
    EXPECT_NEAR(d, 0.0, 1e-6) << name;
  }
}

}  // namespace
}  // namespace vipcap
