#include "datasets/mocap/amass.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <random>

#include "body/builtin_model.h"
#include "core/error.h"
#include "core/npy.h"
#include "core/rotation.h"
#include "test_util.h"

namespace vipcap {
namespace {

using ::vipcap::testing::TempDir;

constexpr double kPi = 3.14159265358979323846;

struct AmassArrays {
  int frames = 0;
  int pose_cols = 156;
  std::vector<double> poses, trans, betas;
  double fps = 120.0;
};

// A SMPL-H-like sequence: random smooth-ish poses; the root stands upright in AMASS's z-up
// world (Rx(+90°) takes SMPL's body up, +y, to +z) and turns about z.
AmassArrays MakeArrays(int frames, int pose_cols, uint32_t seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> n(0.0, 0.3);
  AmassArrays a;
  a.frames = frames;
  a.pose_cols = pose_cols;
  for (int i = 0; i < frames; ++i) {
    const Eigen::Matrix3d root =
        Eigen::AngleAxisd(0.1 * i, Eigen::Vector3d::UnitZ()).toRotationMatrix() *
        Eigen::AngleAxisd(kPi / 2, Eigen::Vector3d::UnitX()).toRotationMatrix();
    const Eigen::Vector3d aa = LogSO3(root);
    for (int c = 0; c < 3; ++c) a.poses.push_back(aa[c]);
    for (int k = 3; k < pose_cols; ++k) a.poses.push_back(n(rng));
    a.trans.push_back(0.5 * i);      // x
    a.trans.push_back(-0.2 * i);     // y
    a.trans.push_back(0.9 + n(rng) * 0.01);  // z: height
  }
  for (int b = 0; b < 16; ++b) a.betas.push_back(0.1 * b - 0.5);
  return a;
}

NpzFile ToNpz(const AmassArrays& a) {
  NpzFile npz;
  npz.Set("poses", NpyArray::FromDouble(a.poses, {a.frames, a.pose_cols}));
  npz.Set("trans", NpyArray::FromDouble(a.trans, {a.frames, 3}));
  npz.Set("betas", NpyArray::FromDouble(a.betas, {static_cast<int64_t>(a.betas.size())}));
  npz.Set("mocap_framerate", NpyArray::FromDouble({a.fps}, {}));
  npz.Set("gender", NpyArray::FromStrings({"female"}, {}));
  return npz;
}

std::string WriteAmass(const TempDir& dir, const std::string& name, const NpzFile& npz) {
  const std::string path = dir.File(name);
  WriteNpz(path, npz);
  return path;
}

AmassOptions Options() {
  AmassOptions o;
  o.pelvis_rest_joint = BuiltinDesignJoints().row(kPelvis).transpose();
  return o;
}

TEST(AmassTest, ReadsSmplHKeepingTheBodyJoints) {
  TempDir dir;
  const AmassArrays a = MakeArrays(20, 156, 1);
  const std::string path = WriteAmass(dir, "seq.npz", ToNpz(a));
  AmassOptions options = Options();
  options.up_axis = AmassUpAxis::kKeepZUp;
  const Motion m = ReadAmass(path, options);
  ASSERT_EQ(m.num_frames(), 20);
  EXPECT_DOUBLE_EQ(m.fps, 120.0);
  EXPECT_EQ(m.source, path);
  EXPECT_EQ(m.gender, "female");
  ASSERT_EQ(m.betas.size(), 10);  // 16 in the file, SMPL's 10 kept
  for (int b = 0; b < 10; ++b) EXPECT_DOUBLE_EQ(m.betas[b], a.betas[b]);
  for (int i = 0; i < 20; ++i) {
    for (int k = 0; k < 66; ++k) ASSERT_DOUBLE_EQ(m.poses(i, k), a.poses[i * 156 + k]);
    for (int k = 66; k < 72; ++k) ASSERT_EQ(m.poses(i, k), 0.0);  // SMPL hands 22, 23: zero
    for (int c = 0; c < 3; ++c) ASSERT_DOUBLE_EQ(m.trans(i, c), a.trans[i * 3 + c]);
  }
  std::string problem;
  EXPECT_TRUE(m.Check(&problem)) << problem;
}

TEST(AmassTest, ReadsSmplAndSmplXLayouts) {
  TempDir dir;
  AmassOptions options = Options();
  options.up_axis = AmassUpAxis::kKeepZUp;
  const AmassArrays smpl = MakeArrays(5, 72, 2);
  const Motion m = ReadAmass(WriteAmass(dir, "smpl.npz", ToNpz(smpl)), options);
  for (int k = 0; k < 72; ++k) EXPECT_DOUBLE_EQ(m.poses(4, k), smpl.poses[4 * 72 + k]);
  // SMPL-X (55 joints) with AMASS's SMPL-X key spelling "mocap_frame_rate".
  const AmassArrays smplx = MakeArrays(5, 165, 3);
  NpzFile npz = ToNpz(smplx);
  NpzFile renamed;
  for (const auto& [key, array] : npz.arrays()) renamed.Set(key == "mocap_framerate" ? "mocap_frame_rate" : key, array);
  const Motion x = ReadAmass(WriteAmass(dir, "smplx.npz", renamed), options);
  EXPECT_DOUBLE_EQ(x.poses(2, 65), smplx.poses[2 * 165 + 65]);
  EXPECT_EQ(x.poses(2, 66), 0.0);
}

TEST(AmassTest, ZUpBodyStandsUpright) {
  TempDir dir;
  const AmassArrays a = MakeArrays(8, 156, 4);
  const Motion m = ReadAmass(WriteAmass(dir, "seq.npz", ToNpz(a)), Options());
  const Eigen::Matrix3d r = YUpFromZUp();
  // R takes AMASS up (+z) to SMPL up (+y).
  EXPECT_LT((r * Eigen::Vector3d::UnitZ() - Eigen::Vector3d::UnitY()).norm(), 1e-15);
  for (int i = 0; i < m.num_frames(); ++i) {
    const Eigen::Matrix3d root = ExpSO3(Eigen::Vector3d(m.poses.block<1, 3>(i, 0).transpose()));
    // Upright: the body's up stays +y; only the heading turns (about y, by 0.1 i).
    EXPECT_LT((root * Eigen::Vector3d::UnitY() - Eigen::Vector3d::UnitY()).norm(), 1e-12);
    EXPECT_LT((root - Eigen::AngleAxisd(0.1 * i, Eigen::Vector3d::UnitY()).toRotationMatrix()).norm(), 1e-12);
    // The body height (AMASS z ≈ 0.9) is now y.
    EXPECT_NEAR(m.trans(i, 1) + Options().pelvis_rest_joint.y(),
                a.trans[3 * i + 2] + Options().pelvis_rest_joint.z(), 1e-12);
  }
}

TEST(AmassTest, PelvisAndEveryJointMoveExactlyByTheFrameChange) {
  TempDir dir;
  const AmassArrays a = MakeArrays(12, 156, 5);
  const std::string path = WriteAmass(dir, "seq.npz", ToNpz(a));
  AmassOptions keep = Options();
  keep.up_axis = AmassUpAxis::kKeepZUp;
  const Motion z_up = ReadAmass(path, keep);
  const Motion y_up = ReadAmass(path, Options());
  const RowMatrixX3d rest = BuiltinDesignJoints();
  const Eigen::Vector3d j0 = rest.row(kPelvis).transpose();
  const Eigen::Matrix3d r = YUpFromZUp();
  for (int i = 0; i < z_up.num_frames(); ++i) {
    // Own FK of the pelvis: pelvis_world = R_root · 0 + j0 + trans.
    const Eigen::Vector3d pelvis_z = j0 + z_up.trans.row(i).transpose();
    const Eigen::Vector3d pelvis_y = j0 + y_up.trans.row(i).transpose();
    EXPECT_LT((pelvis_y - r * pelvis_z).norm(), 1e-12);
    const SkeletonPose before = PoseSkeleton(rest, z_up, i);
    const SkeletonPose after = PoseSkeleton(rest, y_up, i);
    for (int j = 0; j < kSmplNumJoints; ++j) {
      EXPECT_LT((after.joint_in_world.row(j).transpose() - r * before.joint_in_world.row(j).transpose()).norm(), 1e-12);
    }
  }
}

// Expects ReadAmass to throw an InputError starting with the path and containing `what`.
void ExpectAmassError(const TempDir& dir, const NpzFile& npz, const std::string& what) {
  const std::string path = WriteAmass(dir, "bad.npz", npz);
  try {
    ReadAmass(path, Options());
    ADD_FAILURE() << "no error, expected: " << what;
  } catch (const InputError& e) {
    const std::string msg = e.what();
    EXPECT_EQ(msg.rfind(path, 0), 0u) << msg;
    EXPECT_NE(msg.find(what), std::string::npos) << msg;
  }
}

TEST(AmassTest, ErrorsNameTheFileAndTheKey) {
  TempDir dir;
  const AmassArrays a = MakeArrays(100, 156, 6);
  {
    NpzFile npz = ToNpz(a);
    std::vector<double> bad(100 * 69, 0.0);
    npz.Set("poses", NpyArray::FromDouble(bad, {100, 69}));
    ExpectAmassError(dir, npz, "poses: expected N×72 (SMPL), N×156 (SMPL-H) or N×165 (SMPL-X), found (100, 69)");
  }
  {
    NpzFile npz;
    const NpzFile full = ToNpz(a);
    for (const auto& [key, array] : full.arrays()) {
      if (key != "trans") npz.Set(key, array);
    }
    ExpectAmassError(dir, npz, "missing key 'trans'");
  }
  {
    NpzFile npz = ToNpz(a);
    npz.Set("trans", NpyArray::FromDouble(std::vector<double>(99 * 3, 0.0), {99, 3}));
    ExpectAmassError(dir, npz, "trans: expected (100, 3) to match poses, found (99, 3)");
  }
  {
    AmassArrays b = a;
    b.poses[37 * 156 + 40] = std::nan("");
    ExpectAmassError(dir, ToNpz(b), "poses: non-finite value at frame 37");
    b = a;
    b.trans[3 * 81 + 1] = std::numeric_limits<double>::infinity();
    ExpectAmassError(dir, ToNpz(b), "trans: non-finite value at frame 81");
  }
  {
    NpzFile npz;
    const NpzFile full = ToNpz(a);
    for (const auto& [key, array] : full.arrays()) {
      if (key != "mocap_framerate") npz.Set(key, array);
    }
    ExpectAmassError(dir, npz, "missing key 'mocap_framerate'");
    npz.Set("mocap_framerate", NpyArray::FromDouble({-30.0}, {}));
    ExpectAmassError(dir, npz, "mocap_framerate: must be a positive frame rate, found -30");
  }
  // y-up conversion needs the pelvis rest joint: a programmer error, not a file error.
  const std::string path = WriteAmass(dir, "ok.npz", ToNpz(a));
  EXPECT_THROW(ReadAmass(path, AmassOptions()), Error);
  AmassOptions keep;
  keep.up_axis = AmassUpAxis::kKeepZUp;
  EXPECT_NO_THROW(ReadAmass(path, keep));
}

}  // namespace
}  // namespace vipcap
