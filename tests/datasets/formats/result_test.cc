#include "datasets/formats/result.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <limits>
#include <random>

#include "core/error.h"
#include "core/npy.h"
#include "test_util.h"

namespace vipcap {
namespace {

using testing::InputErrorOf;
using testing::ExpectContains;

using testing::ReadFileBytes;
using testing::TempDir;
using testing::WriteFileBytes;



// P = 2 persons (3 and 2 sensors), N = 5 video frames at 30 Hz, M = 10 frames at 60 Hz.
Result MakeResult(uint32_t seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> n01(0.0, 1.0);
  auto fill = [&](auto& m) {
    for (int i = 0; i < m.size(); ++i) m.data()[i] = n01(rng);
  };
  const int p = 2, n = 5, m = 10;
  Result r;
  r.sequence = "courtyard_test_00";
  r.genders = {"f", "m"};
  r.betas.resize(p, 10);
  fill(r.betas);
  for (int i = 0; i < p; ++i) {
    PoseMatrix poses(n, 72), poses60(m, 72), joints(n, 72);
    RowMatrixX3d trans(n, 3), trans60(m, 3);
    fill(poses60);
    fill(trans60);
    fill(joints);
    for (int f = 0; f < n; ++f) {  // 3DPW: the video-rate arrays are the 60 Hz ones subsampled
      poses.row(f) = poses60.row(2 * f);
      trans.row(f) = trans60.row(2 * f);
    }
    r.poses.push_back(poses);
    r.trans.push_back(trans);
    r.poses_60Hz.push_back(poses60);
    r.trans_60Hz.push_back(trans60);
    r.joint_positions.push_back(joints);
    std::vector<Pw3dKeypoints> kp(n);
    for (auto& k : kp) fill(k);
    kp[3].setZero();  // 3DPW: a frame without a 2D pose is all zeros
    r.poses2d.push_back(kp);
    r.campose_valid.push_back({true, true, i == 0, true, false});
    r.frame_valid.push_back({true, false, true, true, true});
    JointPositionMatrix joint_std(n, 72);
    for (Eigen::Index k = 0; k < joint_std.size(); ++k) joint_std.data()[k] = 0.001 * (1 + k % 17);
    joint_std.row(1).setConstant(std::numeric_limits<double>::quiet_NaN());  // no state there
    r.joint_std.push_back(joint_std);
  }
  for (int f = 0; f < n; ++f) {
    Eigen::Matrix4d t = Eigen::Matrix4d::Identity();
    t.topLeftCorner<3, 3>() =
        Eigen::Quaterniond(n01(rng), n01(rng), n01(rng), n01(rng)).normalized().toRotationMatrix();
    t.topRightCorner<3, 1>() << n01(rng), n01(rng), 5 + n01(rng);
    r.cam_poses.push_back(t);
    r.img_frame_ids.push_back(2 * f);
  }
  r.cam_intrinsics << 1961.85, 0, 540, 0, 1969.23, 960, 0, 0, 1;
  r.betas_clothed = r.betas * 1.01;
  r.sensor_names = {{"head", "left_wrist", "back"}, {"head", "back"}};
  for (int i = 0; i < p; ++i) {
    std::vector<Eigen::Matrix3d> gi, bs;
    for (size_t s = 0; s < r.sensor_names[i].size(); ++s) {
      Eigen::Matrix3d a, b;
      fill(a);
      fill(b);
      gi.push_back(a);
      bs.push_back(b);
    }
    r.global_from_inertial.push_back(gi);
    r.bone_from_sensor.push_back(bs);
    Eigen::MatrixXd drift(r.sensor_names[i].size(), m);
    fill(drift);
    r.heading_drift.push_back(drift);
  }
  r.residual_names = {"orientation_rms_deg", "acceleration_rms_mps2", "reprojection_rms_px"};
  r.residual_stats.resize(p, 3);
  fill(r.residual_stats);
  return r;
}

void ExpectSameResult(const Result& a, const Result& b) {
  EXPECT_EQ(a.sequence, b.sequence);
  EXPECT_EQ(a.genders, b.genders);
  EXPECT_EQ(a.betas, b.betas);
  ASSERT_EQ(a.num_persons(), b.num_persons());
  for (int i = 0; i < a.num_persons(); ++i) {
    EXPECT_EQ(a.poses[i], b.poses[i]);
    EXPECT_EQ(a.trans[i], b.trans[i]);
    EXPECT_EQ(a.poses_60Hz[i], b.poses_60Hz[i]);
    EXPECT_EQ(a.trans_60Hz[i], b.trans_60Hz[i]);
    EXPECT_EQ(a.joint_positions[i], b.joint_positions[i]);
    ASSERT_EQ(a.poses2d[i].size(), b.poses2d[i].size());
    for (size_t f = 0; f < a.poses2d[i].size(); ++f) EXPECT_EQ(a.poses2d[i][f], b.poses2d[i][f]);
    EXPECT_EQ(a.campose_valid[i], b.campose_valid[i]);
  }
  ASSERT_EQ(a.cam_poses.size(), b.cam_poses.size());
  for (size_t f = 0; f < a.cam_poses.size(); ++f) EXPECT_EQ(a.cam_poses[f], b.cam_poses[f]);
  EXPECT_EQ(a.cam_intrinsics, b.cam_intrinsics);
  EXPECT_EQ(a.img_frame_ids, b.img_frame_ids);
  EXPECT_EQ(a.betas_clothed, b.betas_clothed);
  EXPECT_EQ(a.sensor_names, b.sensor_names);
  ASSERT_EQ(a.global_from_inertial.size(), b.global_from_inertial.size());
  for (size_t i = 0; i < a.global_from_inertial.size(); ++i) {
    ASSERT_EQ(a.global_from_inertial[i].size(), b.global_from_inertial[i].size());
    for (size_t s = 0; s < a.global_from_inertial[i].size(); ++s) {
      EXPECT_EQ(a.global_from_inertial[i][s], b.global_from_inertial[i][s]);
      EXPECT_EQ(a.bone_from_sensor[i][s], b.bone_from_sensor[i][s]);
    }
    EXPECT_EQ(a.heading_drift[i], b.heading_drift[i]);
  }
  EXPECT_EQ(a.residual_names, b.residual_names);
  EXPECT_EQ(a.residual_stats, b.residual_stats);
  EXPECT_EQ(a.frame_valid, b.frame_valid);
  ASSERT_EQ(a.joint_std.size(), b.joint_std.size());
  for (size_t i = 0; i < a.joint_std.size(); ++i) {
    ASSERT_EQ(a.joint_std[i].rows(), b.joint_std[i].rows());
    for (Eigen::Index k = 0; k < a.joint_std[i].size(); ++k) {
      const double x = a.joint_std[i].data()[k], y = b.joint_std[i].data()[k];
      EXPECT_TRUE(x == y || (std::isnan(x) && std::isnan(y))) << i << " " << k;
    }
  }
}

TEST(Result, RoundTripIsExact) {
  TempDir dir;
  const Result r = MakeResult(1);
  std::string problem;
  ASSERT_TRUE(r.Check(&problem)) << problem;
  WriteResult(dir.File("result.npz"), r);
  ExpectSameResult(r, ReadResult(dir.File("result.npz")));
}

TEST(Result, NpzHasThe3dpwKeysShapesAndDtypes) {
  TempDir dir;
  const Result r = MakeResult(2);
  WriteResult(dir.File("result.npz"), r);
  const NpzFile npz = ReadNpz(dir.File("result.npz"));
  auto shape = [&](const std::string& key) { return npz.At(key).ShapeString(); };
  EXPECT_EQ(shape("sequence"), "()");
  EXPECT_EQ(npz.At("sequence").ToStrings()[0], "courtyard_test_00");
  EXPECT_EQ(shape("genders"), "(2,)");
  EXPECT_EQ(npz.At("genders").Descr(), "<U1");
  EXPECT_EQ(shape("betas"), "(2, 10)");
  EXPECT_EQ(shape("poses"), "(2, 5, 72)");
  EXPECT_EQ(shape("trans"), "(2, 5, 3)");
  EXPECT_EQ(shape("poses_60Hz"), "(2, 10, 72)");
  EXPECT_EQ(shape("trans_60Hz"), "(2, 10, 3)");
  EXPECT_EQ(shape("jointPositions"), "(2, 5, 72)");
  EXPECT_EQ(shape("cam_poses"), "(5, 4, 4)");
  EXPECT_EQ(shape("cam_intrinsics"), "(3, 3)");
  EXPECT_EQ(shape("poses2d"), "(2, 5, 3, 18)");
  EXPECT_EQ(shape("campose_valid"), "(2, 5)");
  EXPECT_EQ(npz.At("campose_valid").Descr(), "|u1");  // 3DPW stores uint8
  EXPECT_EQ(shape("img_frame_ids"), "(5,)");
  EXPECT_EQ(npz.At("poses").Descr(), "<f8");
  EXPECT_EQ(shape("vipcap_sensor_names"), "(2, 3)");  // padded to the largest sensor count
  EXPECT_EQ(npz.At("vipcap_sensor_names").ToStrings()[5], "");
  EXPECT_EQ(shape("vipcap_global_from_inertial"), "(2, 3, 3, 3)");
  EXPECT_EQ(shape("vipcap_heading_drift"), "(2, 3, 10)");
  EXPECT_TRUE(std::isnan(npz.At("vipcap_heading_drift").ToDouble()[(1 * 3 + 2) * 10]));
  EXPECT_EQ(shape("vipcap_residual_stats"), "(2, 3)");
  EXPECT_EQ(shape("vipcap_frame_valid"), "(2, 5)");
  EXPECT_EQ(shape("vipcap_joint_std"), "(2, 5, 72)");
  EXPECT_EQ(npz.At("vipcap_format").ToStrings()[0], "vipcap-result");
  // Element order: poses2d[p, f, c, j] = keypoint j's channel c (x, y, confidence).
  const std::vector<double> p2d = npz.At("poses2d").ToDouble();
  EXPECT_EQ(p2d[((1 * 5 + 2) * 3 + 1) * 18 + 7], r.poses2d[1][2](1, 7));
  const std::vector<double> cams = npz.At("cam_poses").ToDouble();
  EXPECT_EQ(cams[(4 * 4 + 0) * 4 + 3], r.cam_poses[4](0, 3));  // row-major 4×4: t_x
}

TEST(Result, ReadsA3dpwConversionWithoutVipcapKeys) {
  TempDir dir;
  WriteResult(dir.File("full.npz"), MakeResult(3));
  const NpzFile full = ReadNpz(dir.File("full.npz"));
  NpzFile plain(dir.File("plain.npz"));
  for (const auto& [key, array] : full.arrays()) {
    if (key.rfind("vipcap_", 0) != 0) plain.Set(key, array);
  }
  // 3DPW's own dtypes: float32 keypoints would also do; campose_valid as bool too.
  plain.Set(
      "campose_valid",
      NpyArray::FromBool({true, true, false, true, false, true, true, true, true, true}, {2, 5}));
  WriteNpz(dir.File("plain.npz"), plain);
  const Result r = ReadResult(dir.File("plain.npz"));
  EXPECT_TRUE(r.sensor_names.empty());
  EXPECT_TRUE(r.frame_valid.empty());
  EXPECT_TRUE(r.residual_names.empty());
  EXPECT_EQ(r.campose_valid[0], (std::vector<bool>{true, true, false, true, false}));
}

TEST(Result, NaNInPosesIsMaskedDataNotAnError) {
  TempDir dir;
  Result r = MakeResult(4);
  r.poses[0](1, 5) = std::numeric_limits<double>::quiet_NaN();
  r.cam_poses[4].setConstant(std::numeric_limits<double>::quiet_NaN());
  WriteResult(dir.File("r.npz"), r);
  const Result back = ReadResult(dir.File("r.npz"));
  EXPECT_TRUE(std::isnan(back.poses[0](1, 5)));
}

// ---- Malformed input --------------------------------------------------------------------

// Writes MakeResult with one member changed by `edit`, returns ReadResult's error.
template <typename Edit>
std::string ErrorWith(Edit&& edit) {
  TempDir dir;
  WriteResult(dir.File("result.npz"), MakeResult(5));
  NpzFile npz = ReadNpz(dir.File("result.npz"));
  edit(npz);
  WriteNpz(dir.File("result.npz"), npz);
  return InputErrorOf([&] { ReadResult(dir.File("result.npz")); });
}

NpzFile Without(const NpzFile& npz, const std::string& key) {
  NpzFile out(npz.path());
  for (const auto& [k, a] : npz.arrays()) {
    if (k != key) out.Set(k, a);
  }
  return out;
}

TEST(ResultMalformed, MissingKey) {
  ExpectContains(ErrorWith([](NpzFile& npz) { npz = Without(npz, "poses"); }),
                 {"result.npz", "missing key 'poses'"});
  ExpectContains(ErrorWith([](NpzFile& npz) { npz = Without(npz, "vipcap_residual_stats"); }),
                 {"result.npz[vipcap_residual_names]", "come together"});
}

TEST(ResultMalformed, WrongShape) {
  ExpectContains(
      ErrorWith([](NpzFile& npz) {
        npz.Set("poses", NpyArray::FromDouble(std::vector<double>(2 * 5 * 71), {2, 5, 71}));
      }),
      {"result.npz[poses]", "shape (2, 5, 71)", "expected (P, N, 72) = (2, 5, 72)"});
  ExpectContains(ErrorWith([](NpzFile& npz) {
                   npz.Set("poses2d", NpyArray::FromDouble(std::vector<double>(2 * 5 * 18 * 3),
                                                           {2, 5, 18, 3}));
                 }),
                 {"result.npz[poses2d]", "expected (P, N, 3, 18)"});
  ExpectContains(
      ErrorWith([](NpzFile& npz) {
        npz.Set("cam_poses", NpyArray::FromDouble(std::vector<double>(4 * 16), {4, 4, 4}));
      }),
      {"result.npz[cam_poses]", "expected (N, 4, 4) = (5, 4, 4)"});
}

TEST(ResultMalformed, WrongDtypeAndValues) {
  ExpectContains(ErrorWith([](NpzFile& npz) {
                   npz.Set("genders", NpyArray::FromInt64({0, 1}, {2}));
                 }),
                 {"result.npz[genders]", "unicode"});
  ExpectContains(ErrorWith([](NpzFile& npz) {
                   npz.Set("genders", NpyArray::FromStrings({"female", "m"}, {2}));
                 }),
                 {"result.npz[genders]", "'female' must be 'm', 'f' or 'n'"});
  ExpectContains(
      ErrorWith([](NpzFile& npz) {
        npz.Set("campose_valid", NpyArray::FromInt64({1, 1, 2, 1, 0, 1, 1, 1, 1, 1}, {2, 5}));
      }),
      {"result.npz[campose_valid]", "value 2 at [0, 2]"});
  ExpectContains(ErrorWith([](NpzFile& npz) {
                   npz.Set("img_frame_ids", NpyArray::FromInt64({0, 2, 4, 6, 10}, {5}));
                 }),
                 {"result.npz[img_frame_ids]", "img_frame_ids[4]: 10", "M = 10"});
  ExpectContains(ErrorWith([](NpzFile& npz) {
                   npz.Set("img_frame_ids", NpyArray::FromStrings({"a", "b", "c", "d", "e"}, {5}));
                 }),
                 {"result.npz[img_frame_ids]", "integer"});
  ExpectContains(ErrorWith([](NpzFile& npz) {
                   std::vector<double> b = npz.At("betas").ToDouble();
                   b[3] = std::numeric_limits<double>::quiet_NaN();
                   npz.Set("betas", NpyArray::FromDouble(b, {2, 10}));
                 }),
                 {"result.npz[betas]", "non-finite"});
  ExpectContains(ErrorWith([](NpzFile& npz) {
                   npz.Set("vipcap_sensor_names",
                           NpyArray::FromStrings({"head", "", "back", "head", "back", ""}, {2, 3}));
                 }),
                 {"result.npz[vipcap_sensor_names]", "person 0", "after an empty"});
  ExpectContains(ErrorWith([](NpzFile& npz) {
                   std::vector<double> v = npz.At("vipcap_joint_std").ToDouble();
                   v[7] = -0.01;
                   npz.Set("vipcap_joint_std", NpyArray::FromDouble(v, {2, 5, 72}));
                 }),
                 {"result.npz[vipcap_joint_std]", "negative"});
  ExpectContains(
      ErrorWith([](NpzFile& npz) { npz.Set("vipcap_version", NpyArray::FromInt64({2}, {})); }),
      {"result.npz[vipcap_version]", "2 is not supported"});
}

TEST(ResultMalformed, TruncatedAndMissingFile) {
  TempDir dir;
  WriteResult(dir.File("result.npz"), MakeResult(6));
  const std::string bytes = ReadFileBytes(dir.File("result.npz"));
  WriteFileBytes(dir.File("cut.npz"), bytes.substr(0, bytes.size() / 2));
  ExpectContains(InputErrorOf([&] { ReadResult(dir.File("cut.npz")); }), {"cut.npz"});
  ExpectContains(InputErrorOf([&] { ReadResult(dir.File("none.npz")); }), {"none.npz"});
}

TEST(Result, CheckNamesTheInconsistentKey) {
  Result r = MakeResult(7);
  r.trans[1].conservativeResize(4, 3);
  std::string problem;
  EXPECT_FALSE(r.Check(&problem));
  ExpectContains(problem, {"trans[1]", "4 frames", "N = 5"});
  EXPECT_THROW(WriteResult("/tmp/never_written.npz", r), Error);
  r = MakeResult(7);
  r.heading_drift[0].conservativeResize(3, 9);
  EXPECT_FALSE(r.Check(&problem));
  ExpectContains(problem, {"vipcap_heading_drift[0]"});
}

}  // namespace
}  // namespace vipcap
