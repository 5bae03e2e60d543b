// Runs scripts/export_3dpw_pkl.py with Debian's /usr/bin/python3 and checks the pickle it writes
// against the npz, in Python: 3DPW's exact key set, per-person lists, dtypes, shapes, values.
#include <gtest/gtest.h>

#include <filesystem>

#include "core/npy.h"
#include "datasets/formats/result.h"
#include "test_util.h"

namespace vipcap {
namespace {

using testing::RunCommand;
using testing::TempDir;
using testing::WriteFileBytes;

using testing::kSystemPython;

std::string Script() { return std::string(VIPCAP_SOURCE_DIR) + "/scripts/export_3dpw_pkl.py"; }


#define REQUIRE_PYTHON_NUMPY()                                                      \
  if (!testing::HaveSystemPythonWithNumpy()) {                                       \
    GTEST_SKIP() << kSystemPython << " with numpy not available (Debian: python3-numpy)"; \
  }

// P = 2, N = 3 video frames, M = 6 frames at 60 Hz; values distinct so mix-ups show.
Result SmallResult() {
  const int p = 2, n = 3, m = 6;
  Result r;
  r.sequence = "downtown_walking_00";
  r.genders = {"m", "f"};
  r.betas.resize(p, 10);
  for (int i = 0; i < r.betas.size(); ++i) r.betas.data()[i] = 0.01 * i;
  double v = 0.0;
  for (int i = 0; i < p; ++i) {
    PoseMatrix poses(n, 72), poses60(m, 72), joints(n, 72);
    RowMatrixX3d trans(n, 3), trans60(m, 3);
    for (auto* mat : {&poses, &poses60, &joints}) {
      for (int k = 0; k < mat->size(); ++k) mat->data()[k] = (v += 0.001);
    }
    for (auto* mat : {&trans, &trans60}) {
      for (int k = 0; k < mat->size(); ++k) mat->data()[k] = (v += 0.001);
    }
    r.poses.push_back(poses);
    r.poses_60Hz.push_back(poses60);
    r.joint_positions.push_back(joints);
    r.trans.push_back(trans);
    r.trans_60Hz.push_back(trans60);
    std::vector<Pw3dKeypoints> kp(n);
    for (auto& k : kp) {
      for (int c = 0; c < 3; ++c) {
        for (int j = 0; j < 18; ++j) k(c, j) = 100 * c + j + 1000 * i;
      }
    }
    r.poses2d.push_back(kp);
    r.campose_valid.push_back({true, i == 0, true});
  }
  for (int f = 0; f < n; ++f) {
    Eigen::Matrix4d t = Eigen::Matrix4d::Identity();
    t(0, 3) = f;
    t(2, 3) = 4.5;
    r.cam_poses.push_back(t);
    r.img_frame_ids.push_back(2 * f);
  }
  r.cam_intrinsics << 1500, 0, 540, 0, 1500, 960, 0, 0, 1;
  r.sensor_names = {{"head", "back"}, {"head"}};
  r.frame_valid = {{true, true, false}, {true, true, true}};
  return r;
}

// Run in one Python process (numpy's import dominates the run time): checks SEQ.pkl (written by
// the command line) against RESULT.npz, runs the script's main() for --include-vipcap and the
// error cases, and prints OK or the first failure.
const char* kChecker = R"PY(
import io, os, pickle, sys, contextlib
import numpy as np
script, seq_pkl, npz_path, bad_npz, folder = sys.argv[1:6]
sys.dont_write_bytecode = True  # no __pycache__ in the source tree
sys.path.insert(0, os.path.dirname(script))
import export_3dpw_pkl

def check(ok, what):
    if not ok:
        print("FAIL:", what)
        sys.exit(1)

z = np.load(npz_path)
keys = {"sequence", "genders", "betas", "betas_clothed", "v_template_clothed", "texture_maps",
        "poses", "trans", "poses_60Hz", "trans_60Hz", "jointPositions", "poses2d",
        "campose_valid", "cam_poses", "cam_intrinsics", "img_frame_ids"}
vipcap = {k for k in z.files if k.startswith("vipcap_")}

def check_pickle(path, include_vipcap):
    raw = open(path, "rb").read()
    check(raw[:2] == b"\x80\x02", "pickle protocol 2")
    d = pickle.loads(raw, encoding="latin1")   # how every 3DPW loader opens the files
    pickle.loads(raw)                          # and it also loads without latin1
    check(isinstance(d, dict), "a dict")
    check(set(d) == (keys | vipcap if include_vipcap else keys), "keys %s" % sorted(d))
    check(type(d["sequence"]) is str and d["sequence"] == str(z["sequence"]), "sequence")
    P, N = z["poses"].shape[:2]
    check(d["genders"] == [str(g) for g in z["genders"]], "genders")
    for k, tail in [("betas", (10,)), ("poses", (N, 72)), ("trans", (N, 3)),
                    ("poses_60Hz", (6, 72)), ("trans_60Hz", (6, 3)), ("jointPositions", (N, 72)),
                    ("poses2d", (N, 3, 18))]:
        check(type(d[k]) is list and len(d[k]) == P, k + " is a list of P")
        for i in range(P):
            a = d[k][i]
            check(isinstance(a, np.ndarray) and a.dtype == np.float64 and a.shape == tail, k)
            check(np.array_equal(a, z[k][i]), k + " values")
    check(d["poses2d"][1][2, 1, 7] == 1000 + 100 + 7, "poses2d layout (frame, channel, joint)")
    for i in range(P):
        a = d["campose_valid"][i]
        check(a.dtype == np.uint8 and a.shape == (N,) and
              np.array_equal(a, z["campose_valid"][i]), "campose_valid")
        check(np.array_equal(d["betas_clothed"][i], d["betas"][i]), "betas_clothed = betas")
    check(d["v_template_clothed"] == [None] * P, "v_template_clothed")
    check(d["texture_maps"] == [], "texture_maps")
    check(isinstance(d["cam_poses"], np.ndarray) and d["cam_poses"].dtype == np.float64 and
          d["cam_poses"].shape == (N, 4, 4) and np.array_equal(d["cam_poses"], z["cam_poses"]),
          "cam_poses")
    check(d["cam_intrinsics"].shape == (3, 3) and
          np.array_equal(d["cam_intrinsics"], z["cam_intrinsics"]), "K")
    check(d["img_frame_ids"].dtype == np.uint16 and list(d["img_frame_ids"]) == [0, 2, 4], "ids")
    if include_vipcap:
        check(d["vipcap_sensor_names"] == [["head", "back"], ["head", ""]], "vipcap_sensor_names")
        check(d["vipcap_version"] == 1 and d["vipcap_format"] == "vipcap-result", "vipcap_version")
        check(np.array_equal(d["vipcap_frame_valid"], z["vipcap_frame_valid"]), "frame_valid")

def run(args):
    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        code = export_3dpw_pkl.main(args)
    return code, err.getvalue()

check_pickle(seq_pkl, False)
full = os.path.join(folder, "full.pkl")
check(run([npz_path, full, "--include-vipcap"])[0] == 0, "--include-vipcap export")
check_pickle(full, True)
# Errors name the file and key, write nothing, never touch the input.
out = os.path.join(folder, "out.pkl")
code, err = run([bad_npz, out])
check(code == 1 and "bad.npz: missing key(s) sequence, genders" in err, err)
check(not os.path.exists(out), "nothing written on error")
before = open(npz_path, "rb").read()
code, err = run([npz_path, npz_path])
check(code == 1 and "refusing to write over the input" in err, err)
check(open(npz_path, "rb").read() == before, "input untouched")
code, err = run([os.path.join(folder, "none.npz"), out])
check(code == 1 and "none.npz: file not found" in err, err)
print("OK")
)PY";

TEST(Export3dpwPkl, WritesThe3dpwStructureAndClearErrors) {
  REQUIRE_PYTHON_NUMPY();
  TempDir dir;
  WriteResult(dir.File("result.npz"), SmallResult());
  NpzFile bad(dir.File("bad.npz"));  // not a result: no 3DPW keys but poses
  bad.Set("poses", NpyArray::FromDouble(std::vector<double>(2 * 72), {1, 2, 72}));
  WriteNpz(dir.File("bad.npz"), bad);
  WriteFileBytes(dir.File("check.py"), kChecker);
  std::string out;
  // The command line, as a user runs it.
  ASSERT_EQ(RunCommand(std::string(kSystemPython) + " " + Script() + " " + dir.File("result.npz") + " " +
                           dir.File("seq.pkl"),
                       &out),
            0)
      << out;
  ASSERT_EQ(RunCommand(std::string(kSystemPython) + " " + dir.File("check.py") + " " + Script() + " " +
                           dir.File("seq.pkl") + " " + dir.File("result.npz") + " " +
                           dir.File("bad.npz") + " " + dir.path(),
                       &out),
            0)
      << out;
  EXPECT_NE(out.find("OK"), std::string::npos) << out;
}

}  // namespace
}  // namespace vipcap
