// `vipcap eval` as a user runs it on a synthetic capture's reference.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "core/npy.h"
#include "test_util.h"

namespace vipcap {
namespace {

using testing::RunCommand;
using testing::TempDir;

TEST(EvalCliTest, ReferenceAgainstItselfAndAPerturbedCopy) {
  VIPCAP_REQUIRE_BINARY();
  TempDir tmp;
  std::string out;
  const std::string capture = tmp.File("capture");
  ASSERT_EQ(RunCommand(vipcap + " synth --motion builtin:walk --seconds 1 --width 160 --height 120"
                                " --profile clean --quiet --out " + capture,
                       &out),
            0)
      << out;
  const std::string ref = capture + "/reference/result.npz";
  ASSERT_EQ(RunCommand(vipcap + " eval --quiet --pred " + ref + " --ref " + ref + " --out " +
                           tmp.File("self.json"),
                       &out),
            0)
      << out;
  EXPECT_NE(out.find("MPJPE"), std::string::npos) << out;
  std::ifstream in(tmp.File("self.json"));
  nlohmann::json report = nlohmann::json::parse(in);
  ASSERT_TRUE(report.contains("pooled")) << report.dump(1).substr(0, 2000);
  EXPECT_NEAR(report["pooled"]["pw3d"]["mpjpe_mm"].get<double>(), 0.0, 1e-6) << report["pooled"].dump(1);

  // A copy shifted 10 cm with one wrong elbow angle: errors appear (root alignment removes the
  // shift; the elbow does not go away).
  NpzFile npz = ReadNpz(ref);
  std::vector<double> trans = npz.At("trans").ToDouble();
  for (size_t i = 0; i < trans.size(); i += 3) trans[i] += 0.1;
  npz.Set("trans", NpyArray::FromDouble(trans, npz.At("trans").shape));
  std::vector<double> poses = npz.At("poses").ToDouble();
  poses[3 * 18 + 1] += 0.5;  // person 0, frame 0, left elbow: one wrong joint angle
  npz.Set("poses", NpyArray::FromDouble(poses, npz.At("poses").shape));
  WriteNpz(tmp.File("pred.npz"), npz);
  ASSERT_EQ(RunCommand(vipcap + " eval --quiet --pred " + tmp.File("pred.npz") + " --ref " + ref +
                           " --out " + tmp.File("pred.json"),
                       &out),
            0)
      << out;
  std::ifstream in2(tmp.File("pred.json"));
  nlohmann::json pred = nlohmann::json::parse(in2);
  EXPECT_GT(pred["pooled"]["pw3d"]["mpjae_deg"].get<double>(), 0.0);
  EXPECT_GT(pred["pooled"]["pw3d"]["mpjpe_mm"].get<double>(), 0.0);

  // Bad input: one clear error naming the file.
  testing::WriteFileBytes(tmp.File("junk.npz"), "junk");
  EXPECT_EQ(RunCommand(vipcap + " eval --pred " + tmp.File("junk.npz") + " --ref " + ref, &out), 1);
  EXPECT_NE(out.find("junk.npz"), std::string::npos) << out;
}

// A synthetic capture's reference (result.npz), made once per test.
std::string MakeReference(const TempDir& tmp, const std::string& vipcap) {
  std::string out;
  const std::string capture = tmp.File("capture");
  EXPECT_EQ(RunCommand(vipcap + " synth --motion builtin:walk --seconds 1 --width 160 --height 120"
                                " --profile clean --quiet --out " + capture,
                       &out),
            0)
      << out;
  return capture + "/reference/result.npz";
}

// The reference's jointPositions (world, N x 72) moved into each image's camera frame with
// cam_poses: a 3DPW challenge prediction (P, N, 24, 3); joint 5 moved by `shift_m` along x.
NpyArray CameraJoints(const NpzFile& ref, double shift_m) {
  const std::vector<double> jp = ref.At("jointPositions").ToDouble();
  const std::vector<double> cams = ref.At("cam_poses").ToDouble();
  const int64_t p = ref.At("jointPositions").shape[0], n = ref.At("jointPositions").shape[1];
  std::vector<double> out(jp.size());
  for (int64_t i = 0; i < p; ++i) {
    for (int64_t f = 0; f < n; ++f) {
      const double* T = &cams[f * 16];
      for (int j = 0; j < 24; ++j) {
        const double* x = &jp[((i * n + f) * 24 + j) * 3];
        for (int r = 0; r < 3; ++r) {
          out[((i * n + f) * 24 + j) * 3 + r] = T[4 * r] * x[0] + T[4 * r + 1] * x[1] +
                                                 T[4 * r + 2] * x[2] + T[4 * r + 3] +
                                                 (j == 5 && r == 0 ? shift_m : 0.0);
        }
      }
    }
  }
  return NpyArray::FromDouble(out, {p, n, 24, 3});
}

int CountLines(const std::string& text, const std::string& part) {
  std::istringstream in(text);
  int count = 0;
  for (std::string line; std::getline(in, line);) count += line.find(part) != std::string::npos;
  return count;
}

TEST(EvalCliTest, ChallengePredictionNpzAndBadPickles) {
  VIPCAP_REQUIRE_BINARY();
  TempDir tmp;
  const std::string ref = MakeReference(tmp, vipcap);
  const NpzFile ref_npz = ReadNpz(ref);
  NpzFile pred(tmp.File("pred.npz"));
  pred.Set("jointPositions", CameraJoints(ref_npz, 0.1));
  WriteNpz(tmp.File("pred.npz"), pred);
  std::string out;
  ASSERT_EQ(RunCommand(vipcap + " eval --quiet --pred " + tmp.File("pred.npz") + " --ref " + ref +
                           " --out " + tmp.File("pred.json"),
                       &out),
            0)
      << out;
  EXPECT_NE(out.find("MPJPE"), std::string::npos) << out;
  std::ifstream in(tmp.File("pred.json"));
  const nlohmann::json report = nlohmann::json::parse(in);
  // One of 24 joints 100 mm off in every frame: MPJPE = 100 / 24 mm; no orientations: no MPJAE.
  EXPECT_NEAR(report["pooled"]["pw3d"]["mpjpe_mm"].get<double>(), 100.0 / 24.0, 1e-6)
      << report["pooled"].dump(1);
  EXPECT_TRUE(report["pooled"]["pw3d"]["mpjae_deg"].is_null()) << report["pooled"].dump(1);

  // A truncated pickle and a pickle calling os.system: exit 1, one error line naming the file.
  testing::WriteFileBytes(tmp.File("bad.pkl"), std::string("\x80\x02}q\x00(X\x05\x00\x00", 10));
  const char evil[] = "\x80\x02" "cos\nsystem\nX\x04\x00\x00\x00true\x85R.";
  testing::WriteFileBytes(tmp.File("evil.pkl"), std::string(evil, sizeof evil - 1));
  for (const std::string bad : {"bad.pkl", "evil.pkl"}) {
    for (const std::string role : {"--pred", "--ref"}) {
      const std::string other = role == "--pred" ? " --ref " + ref : " --pred " + ref;
      EXPECT_EQ(RunCommand(vipcap + " eval " + role + " " + tmp.File(bad) + other, &out), 1);
      EXPECT_EQ(CountLines(out, "vipcap: error:"), 1) << out;
      EXPECT_EQ(CountLines(out, "vipcap: error: " + tmp.File(bad) + ": byte "), 1) << out;
    }
  }
}

TEST(EvalCliTest, Pw3dSequencePickleAsReferenceAndChallengePicklePrediction) {
  VIPCAP_REQUIRE_BINARY();
  const char* python = testing::kSystemPython;
  std::string out;
  if (!testing::HaveSystemPythonWithNumpy()) {
    GTEST_SKIP() << python << " with numpy not available (Debian: python3-numpy): needed to write "
                 << "the 3DPW pickles with scripts/export_3dpw_pkl.py";
  }
  TempDir tmp;
  const std::string ref = MakeReference(tmp, vipcap);
  const std::string script = std::string(VIPCAP_SOURCE_DIR) + "/scripts/export_3dpw_pkl.py";
  ASSERT_EQ(RunCommand(std::string(python) + " " + script + " " + ref + " " + tmp.File("ref.pkl"),
                       &out),
            0)
      << out;
  // A challenge prediction as Python writes one: {'jointPositions': [N x 24 x 3 per person]}.
  NpzFile joints(tmp.File("joints.npz"));
  joints.Set("j", CameraJoints(ReadNpz(ref), 0.0));
  WriteNpz(tmp.File("joints.npz"), joints);
  testing::WriteFileBytes(tmp.File("make_pred.py"),
                          "import pickle, sys\nimport numpy as np\n"
                          "j = np.load(sys.argv[1])['j']\n"
                          "pickle.dump({'jointPositions': [p for p in j]}, open(sys.argv[2], 'wb'),"
                          " protocol=2)\n");
  ASSERT_EQ(RunCommand(std::string(python) + " " + tmp.File("make_pred.py") + " " +
                           tmp.File("joints.npz") + " " + tmp.File("pred.pkl"),
                       &out),
            0)
      << out;
  ASSERT_EQ(RunCommand(vipcap + " eval --quiet --pred " + tmp.File("pred.pkl") + " --ref " +
                           tmp.File("ref.pkl") + " --out " + tmp.File("pkl.json"),
                       &out),
            0)
      << out;
  EXPECT_NE(out.find("MPJPE"), std::string::npos) << out;
  std::ifstream in(tmp.File("pkl.json"));
  const nlohmann::json report = nlohmann::json::parse(in);
  EXPECT_GT(report["pooled"]["frames"]["used"].get<int>(), 0) << report["pooled"].dump(1);
  EXPECT_NEAR(report["pooled"]["pw3d"]["mpjpe_mm"].get<double>(), 0.0, 1e-6)
      << report["pooled"].dump(1);
  // The sequence pickle is also a full prediction (SMPL parameters): against the npz, zero.
  ASSERT_EQ(RunCommand(vipcap + " eval --quiet --pred " + tmp.File("ref.pkl") + " --ref " + ref,
                       &out),
            0)
      << out;
  EXPECT_NE(out.find("MPJPE"), std::string::npos) << out;
}

}  // namespace
}  // namespace vipcap
