// 3DPW files: sequence pickles as results (built here in cPickle's layout, and written by
// scripts/export_3dpw_pkl.py when Debian's python3 + numpy are there), and 3DPW challenge
// predictions (joints, 9 orientations, camera frame) with metrics checked against closed forms
// of 3DPW's published formulas.
#include "datasets/eval/pw3d_files.h"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>

#include "body/builtin_model.h"
#include "body/lbs.h"
#include "core/rotation.h"
#include "datasets/mocap/builtin_motions.h"
#include "datasets/formats/pickle_builder.h"
#include "test_util.h"

namespace vipcap {
namespace {

using testing::ExpectContains;
using testing::InputErrorOf;
using testing::PickleBuilder;
using testing::RunCommand;
using testing::TempDir;

constexpr double kPi = 3.14159265358979323846;

// A result of P persons walking, N frames; camera rotated 30 deg about y and tilted, so that
// the camera frame differs from the world by more than axis flips.
Result MakeReference(int persons, int frames) {
  const BodyModel& model = BuiltinBodyModel();
  const Motion walk = MakeBuiltinMotion("walk", 30.0, frames / 30.0);
  EXPECT_EQ(walk.num_frames(), frames);
  Result r;
  r.sequence = "courtyard_test_00";
  for (int p = 0; p < persons; ++p) {
    r.genders.push_back(p % 2 ? "f" : "m");
    RowMatrixX3d trans = walk.trans;
    trans.col(0).array() += 0.8 * p;
    r.poses.push_back(walk.poses);
    r.trans.push_back(trans);
    r.poses_60Hz.push_back(walk.poses);
    r.trans_60Hz.push_back(trans);
    JointPositionMatrix joints(frames, 72);
    for (int i = 0; i < frames; ++i) {
      BodyEvaluation e = EvaluateBody(model, walk.poses.row(i).transpose(),
                                      Eigen::VectorXd::Zero(10), trans.row(i).transpose());
      for (int j = 0; j < 24; ++j) joints.row(i).segment<3>(3 * j) = e.joints.row(j);
    }
    r.joint_positions.push_back(joints);
    r.poses2d.push_back(std::vector<Pw3dKeypoints>(frames, Pw3dKeypoints::Constant(2.0)));
    r.campose_valid.push_back(std::vector<bool>(frames, true));
  }
  r.betas = Eigen::MatrixXd::Zero(persons, 10);
  for (int i = 0; i < frames; ++i) {
    Eigen::Matrix4d cam_from_world = Eigen::Matrix4d::Identity();
    const Eigen::Matrix3d R =
        (Eigen::AngleAxisd(kPi, Eigen::Vector3d::UnitX()) *
         Eigen::AngleAxisd(0.5236 + 0.01 * i, Eigen::Vector3d::UnitY()) *
         Eigen::AngleAxisd(0.1, Eigen::Vector3d::UnitX())).toRotationMatrix();
    cam_from_world.topLeftCorner<3, 3>() = R;
    cam_from_world.topRightCorner<3, 1>() = Eigen::Vector3d(0.2, 1.0, 4.0 + 0.01 * i);
    r.cam_poses.push_back(cam_from_world);
    r.img_frame_ids.push_back(i);
  }
  r.cam_intrinsics << 1000, 0, 540, 0, 1000, 960, 0, 0, 1;
  std::string problem;
  EXPECT_TRUE(r.Check(&problem)) << problem;
  return r;
}

// The reference's SMPL joints and global rotations in each image's camera frame: 3DPW's
// SMPL.update followed by apply_camera_transforms.
struct CameraTruth {
  std::vector<PointSequence> joints;          // P x N x (24 x 3)
  std::vector<RotationSequence> rotations;    // P x N x 24
};
CameraTruth TruthInCamera(const Result& r) {
  const BodyModel& model = BuiltinBodyModel();
  CameraTruth t;
  for (int p = 0; p < r.num_persons(); ++p) {
    t.joints.emplace_back();
    t.rotations.emplace_back();
    for (int i = 0; i < r.num_frames(); ++i) {
      BodyEvaluation e = EvaluateBody(model, r.poses[p].row(i).transpose(),
                                      r.betas.row(p).transpose(), r.trans[p].row(i).transpose());
      const Eigen::Matrix3d R = r.cam_poses[i].topLeftCorner<3, 3>();
      const Eigen::Vector3d c = r.cam_poses[i].topRightCorner<3, 1>();
      RowMatrixX3d joints(24, 3);
      std::vector<Eigen::Matrix3d> rotations(24);
      for (int j = 0; j < 24; ++j) {
        joints.row(j) = (R * e.joints.row(j).transpose() + c).transpose();
        rotations[j] = R * e.world_from_joint[j].topLeftCorner<3, 3>();
      }
      t.joints.back().push_back(joints);
      t.rotations.back().push_back(rotations);
    }
  }
  return t;
}

// ---- Sequence pickles -----------------------------------------------------------------------

// A Result as 3DPW's Python-2 files hold it: per-person lists of float64 arrays, str strings.
std::string Python2SequencePickle(const Result& r) {
  const int P = r.num_persons(), N = r.num_frames(), M = r.num_frames_60Hz();
  PickleBuilder b;
  b.Proto().Op('}').Put(0).Mark();
  auto per_person = [&](const char* key, auto&& bytes_of, std::vector<int> shape) {
    b.Str2(key).Op(']').Mark();
    for (int p = 0; p < P; ++p) b.Array("f8", "<", shape, bytes_of(p), true);
    b.Op('e');
  };
  auto rows = [](const auto& m) {  // row-major bytes of an Eigen matrix
    std::vector<double> v;
    for (int i = 0; i < m.rows(); ++i) {
      for (int k = 0; k < m.cols(); ++k) v.push_back(m(i, k));
    }
    return PickleBuilder::F8(v);
  };
  b.Str2("sequence").Str2(r.sequence);
  b.Str2("genders").Op(']').Mark();
  for (const std::string& g : r.genders) b.Str2(g);
  b.Op('e');
  per_person("betas", [&](int p) { return rows(r.betas.row(p)); }, {10});
  per_person("poses", [&](int p) { return rows(r.poses[p]); }, {N, 72});
  per_person("trans", [&](int p) { return rows(r.trans[p]); }, {N, 3});
  per_person("poses_60Hz", [&](int p) { return rows(r.poses_60Hz[p]); }, {M, 72});
  per_person("trans_60Hz", [&](int p) { return rows(r.trans_60Hz[p]); }, {M, 3});
  per_person("jointPositions", [&](int p) { return rows(r.joint_positions[p]); }, {N, 72});
  per_person("poses2d", [&](int p) {
    std::string s;
    for (const Pw3dKeypoints& k : r.poses2d[p]) s += rows(k);
    return s;
  }, {N, 3, 18});
  b.Str2("campose_valid").Op(']').Mark();
  for (int p = 0; p < P; ++p) {
    std::string s;
    for (bool v : r.campose_valid[p]) s.push_back(v ? 1 : 0);
    b.Array("b1", "|", {N}, s, true);
  }
  b.Op('e');
  std::string cams;
  for (const Eigen::Matrix4d& c : r.cam_poses) cams += rows(c);
  b.Str2("cam_poses").Array("f8", "<", {N, 4, 4}, cams, true);
  b.Str2("cam_intrinsics").Array("f8", "<", {3, 3}, rows(r.cam_intrinsics), true);
  std::vector<uint16_t> ids(r.img_frame_ids.begin(), r.img_frame_ids.end());
  b.Str2("img_frame_ids").Array("u2", "<", {N}, PickleBuilder::U2(ids), true);
  b.Str2("v_template_clothed").Op(']').Mark();
  for (int p = 0; p < P; ++p) b.None();
  b.Op('e').Str2("texture_maps").Op(']');
  b.Op('u').Stop();
  return b.bytes();
}

void ExpectSameResult(const Result& a, const Result& b) {
  EXPECT_EQ(a.sequence, b.sequence);
  EXPECT_EQ(a.genders, b.genders);
  EXPECT_EQ(a.betas, b.betas);
  EXPECT_EQ(a.poses, b.poses);
  EXPECT_EQ(a.trans, b.trans);
  EXPECT_EQ(a.poses_60Hz, b.poses_60Hz);
  EXPECT_EQ(a.trans_60Hz, b.trans_60Hz);
  EXPECT_EQ(a.joint_positions, b.joint_positions);
  EXPECT_EQ(a.cam_poses, b.cam_poses);
  EXPECT_EQ(a.cam_intrinsics, b.cam_intrinsics);
  ASSERT_EQ(a.poses2d.size(), b.poses2d.size());
  for (size_t p = 0; p < a.poses2d.size(); ++p) EXPECT_EQ(a.poses2d[p], b.poses2d[p]);
  EXPECT_EQ(a.campose_valid, b.campose_valid);
  EXPECT_EQ(a.img_frame_ids, b.img_frame_ids);
}

TEST(Pw3dFilesTest, Python2SequencePickleReadsAsTheResult) {
  Result r = MakeReference(2, 5);
  r.campose_valid[1][3] = false;
  r.poses2d[0][2](1, 7) = 123.5;
  TempDir dir;
  testing::WriteFileBytes(dir.File("seq.pkl"), Python2SequencePickle(r));
  const Result back = ReadResultOrPw3dPickle(dir.File("seq.pkl"));
  ExpectSameResult(back, r);
  EXPECT_TRUE(back.v_template_clothed.empty());  // [None, None] is an absent key
  // The same file is also a valid --pred: identical to the reference, zero error.
  const std::vector<const BodyModel*> models(2, &BuiltinBodyModel());
  EvaluationReport report =
      EvaluateResult(back, "seq.pkl", models, r, "ref.npz", models);
  EXPECT_NEAR(report.pooled.mpjpe_mm, 0.0, 1e-9);
  EXPECT_EQ(report.pooled.frames.used, 2 * 5 - 1);
}

TEST(Pw3dFilesTest, ListsThatDoNotStackNameTheKey) {
  PickleBuilder b;
  b.Proto().Op('}').Mark().Str2("betas").Op(']').Mark();
  b.Array("f8", "<", {10}, PickleBuilder::F8(std::vector<double>(10, 0.0)), true);
  b.Array("f8", "<", {11}, PickleBuilder::F8(std::vector<double>(11, 0.0)), true);
  b.Op('e');
  b.Str2("unknown_ragged").Op(']').Mark().Int(1).Op(']').Op('e');  // ignored: not read
  b.Op('u').Stop();
  TempDir dir;
  testing::WriteFileBytes(dir.File("ragged.pkl"), b.bytes());
  ExpectContains(InputErrorOf([&] { ReadResultArrays(dir.File("ragged.pkl")); }),
                 {"ragged.pkl[betas]", "item 1", "(11,)", "(10,)"});
  // A pickle that is not a dict, and a file that is neither zip nor pickle.
  testing::WriteFileBytes(dir.File("list.pkl"), PickleBuilder().Proto().Op(']').Stop().bytes());
  ExpectContains(InputErrorOf([&] { ReadResultArrays(dir.File("list.pkl")); }),
                 {"list.pkl", "expected a dict"});
  testing::WriteFileBytes(dir.File("text.pkl"), "hello");
  ExpectContains(InputErrorOf([&] { ReadResultArrays(dir.File("text.pkl")); }),
                 {"text.pkl", "unknown file kind"});
}

using testing::kSystemPython;

TEST(Pw3dFilesTest, RoundTripThroughTheExportScript) {
  if (!testing::HaveSystemPythonWithNumpy()) {
    GTEST_SKIP() << kSystemPython << " with numpy not available (Debian: python3-numpy): the export "
                 << "round trip needs scripts/export_3dpw_pkl.py to run";
  }
  Result r = MakeReference(2, 4);
  r.campose_valid[0][1] = false;
  r.sensor_names = {{"head", "back"}, {"head"}};
  r.frame_valid = {{true, false, true, true}, {true, true, true, true}};
  TempDir dir;
  WriteResult(dir.File("result.npz"), r);
  const std::string script = std::string(VIPCAP_SOURCE_DIR) + "/scripts/export_3dpw_pkl.py";
  std::string out;
  for (const std::string flag : {"", " --include-vipcap"}) {
    ASSERT_EQ(RunCommand(std::string(kSystemPython) + " " + script + " " + dir.File("result.npz") +
                             " " + dir.File("seq.pkl") + flag, &out), 0) << out;
    const Result back = ReadResultOrPw3dPickle(dir.File("seq.pkl"));
    ExpectSameResult(back, r);
    if (flag.empty()) {
      EXPECT_TRUE(back.sensor_names.empty());
    } else {
      EXPECT_EQ(back.sensor_names, r.sensor_names);
      EXPECT_EQ(back.frame_valid, r.frame_valid);
    }
  }
}

// ---- Challenge predictions ------------------------------------------------------------------

// Per frame, the known similarity pred = s Q x + t of the camera-frame truth; orientations
// Q * R_part (the body turned by Q as a whole).
JointPrediction SimilarPrediction(const CameraTruth& truth, double s, const Eigen::Matrix3d& Q,
                                  const Eigen::Vector3d& t, bool orientations) {
  JointPrediction pred;
  for (size_t p = 0; p < truth.joints.size(); ++p) {
    pred.joints.emplace_back();
    if (orientations) pred.orientations.emplace_back();
    for (size_t i = 0; i < truth.joints[p].size(); ++i) {
      RowMatrixX3d j = truth.joints[p][i];
      for (int k = 0; k < 24; ++k) j.row(k) = (s * Q * j.row(k).transpose() + t).transpose();
      pred.joints.back().push_back(j);
      if (!orientations) continue;
      std::vector<Eigen::Matrix3d> parts;
      for (int joint : {0, 1, 2, 4, 5, 16, 17, 18, 19}) {
        parts.push_back(Q * truth.rotations[p][i][joint]);
      }
      pred.orientations.back().push_back(parts);
    }
  }
  return pred;
}

// 3DPW's errors for pred = s Q x + t, by hand: root alignment leaves d_j = x_j - x_0 mapped to
// s Q d_j, and |s Q d - d|^2 = (s^2 + 1)|d|^2 - 2 s (|d|^2 cos(theta) + (1 - cos(theta)) (d.a)^2)
// for Q a rotation by theta about the unit axis a (Rodrigues).
std::vector<double> ClosedFormErrorsMm(const RowMatrixX3d& x, double s, double theta,
                                       const Eigen::Vector3d& a) {
  std::vector<double> e;
  for (int j = 0; j < 24; ++j) {
    const Eigen::Vector3d d = (x.row(j) - x.row(0)).transpose();
    const double dd = d.squaredNorm(), da = d.dot(a);
    const double c = std::cos(theta);
    const double sq = (s * s + 1) * dd - 2 * s * (dd * c + (1 - c) * da * da);
    e.push_back(1000.0 * std::sqrt(std::max(sq, 0.0)));
  }
  return e;
}

TEST(Pw3dFilesTest, ChallengePredictionMetricsMatchClosedForms) {
  const Result ref = MakeReference(2, 6);
  const CameraTruth truth = TruthInCamera(ref);
  const double s = 1.1, theta = 20.0 * kPi / 180.0;
  const Eigen::Vector3d axis = Eigen::Vector3d(0.3, 1.0, -0.2).normalized();
  const Eigen::Matrix3d Q = Eigen::AngleAxisd(theta, axis).toRotationMatrix();
  const JointPrediction pred = SimilarPrediction(truth, s, Q, {0.3, -0.2, 1.0}, true);
  const std::vector<const BodyModel*> models(2, &BuiltinBodyModel());
  EvaluationReport report = EvaluateJointPrediction(pred, "pred.pkl", ref, "ref.pkl", models);

  // Hand computation over all 2 x 6 frames (every frame valid).
  const std::vector<int> major = {1, 2, 4, 5, 7, 8, 16, 17, 18, 19, 20, 21};
  double mpjpe = 0.0;
  std::vector<double> major_errors;
  for (int p = 0; p < 2; ++p) {
    for (int i = 0; i < 6; ++i) {
      const std::vector<double> e = ClosedFormErrorsMm(truth.joints[p][i], s, theta, axis);
      for (double v : e) mpjpe += v / (24.0 * 12);
      for (int j : major) major_errors.push_back(e[j]);
    }
  }
  auto pck = [&](double t) {
    double n = 0;
    for (double e : major_errors) n += e <= t;
    return n / major_errors.size();
  };
  double auc = 0.0;  // trapezoid of PCK(t), t = 0..199 mm, on x = t / 199
  for (int k = 0; k < 199; ++k) auc += 0.5 * (pck(k) + pck(k + 1)) / 199.0;
  ASSERT_GT(mpjpe, 10.0);  // the test means something: the errors are not tiny
  EXPECT_EQ(report.pooled.frames.used, 12);
  EXPECT_NEAR(report.pooled.mpjpe_mm, mpjpe, 1e-9);
  EXPECT_NEAR(report.pooled.pa_mpjpe_mm, 0.0, 1e-9);  // a similarity is undone exactly
  EXPECT_NEAR(report.pooled.pck_percent, 100.0 * pck(50.0), 1e-9);
  EXPECT_NEAR(report.pooled.auc, auc, 1e-9);
  // Orientations turned by Q: every part is theta off; Procrustes (Q^T) removes it.
  EXPECT_NEAR(report.pooled.mpjae_deg, 20.0, 1e-7);
  EXPECT_NEAR(report.pooled.pa_mpjae_deg, 0.0, 1e-6);
  EXPECT_NEAR(report.pooled.sip_joint_angular_error_deg, 20.0, 1e-7);
  EXPECT_NEAR(report.pooled.position_error_cm, mpjpe / 10.0, 1e-9);
  // Not available from joints and 9 orientations: not faked.
  EXPECT_TRUE(std::isnan(report.pooled.angular_error_deg));
  EXPECT_TRUE(std::isnan(report.pooled.validation_position_error_cm));
  EXPECT_TRUE(report.cameras.empty());
  for (const auto& [name, m] : report.sequences) EXPECT_TRUE(std::isnan(m.angular_error_deg));

  // Without orientations: the same joint metrics, no angle metrics.
  EvaluationReport joints_only = EvaluateJointPrediction(
      SimilarPrediction(truth, s, Q, {0.3, -0.2, 1.0}, false), "pred.npz", ref, "ref.pkl", models);
  EXPECT_NEAR(joints_only.pooled.mpjpe_mm, mpjpe, 1e-9);
  EXPECT_TRUE(std::isnan(joints_only.pooled.mpjae_deg));
  EXPECT_TRUE(std::isnan(joints_only.pooled.pa_mpjae_deg));
}

TEST(Pw3dFilesTest, ChallengePredictionUsesThe3dpwFrameMask) {
  Result ref = MakeReference(1, 6);
  ref.campose_valid[0][1] = false;                     // camera not aligned
  ref.poses2d[0][4] = Pw3dKeypoints::Zero();           // fewer than 6 keypoints: zeroed
  const CameraTruth truth = TruthInCamera(ref);
  // A pure translation: root alignment removes it (MPJPE 0, PCK 100 %); NaN at the
  // masked frames is never read.
  JointPrediction pred = SimilarPrediction(truth, 1.0, Eigen::Matrix3d::Identity(),
                                           {1.0, 2.0, 3.0}, false);
  pred.joints[0][1].setConstant(std::nan(""));
  pred.joints[0][4].setConstant(std::nan(""));
  const std::vector<const BodyModel*> models = {&BuiltinBodyModel()};
  EvaluationReport report = EvaluateJointPrediction(pred, "pred.pkl", ref, "ref.pkl", models);
  EXPECT_EQ(report.pooled.frames.used, 4);
  EXPECT_EQ(report.pooled.frames.masked, 2);
  EXPECT_EQ(report.pooled.frames.nonfinite_prediction, 0);
  EXPECT_NEAR(report.pooled.mpjpe_mm, 0.0, 1e-9);
  EXPECT_NEAR(report.pooled.pck_percent, 100.0, 1e-12);
  // Rounding leaves errors in (0, 1e-9) mm, so PCK(t) = 1 for t >= 1 mm and only the first
  // trapezoid [0, 1/199] may lose (at most) half its area, as in 3DPW's code.
  EXPECT_LE(report.pooled.auc, 1.0);
  EXPECT_GE(report.pooled.auc, 1.0 - 0.5 / 199.0);
  // Mismatched persons / frames and the world frame are input errors naming the files.
  JointPrediction short_pred = pred;
  short_pred.joints[0].pop_back();
  ExpectContains(InputErrorOf([&] {
                   EvaluateJointPrediction(short_pred, "pred.pkl", ref, "ref.pkl", models);
                 }),
                 {"pred.pkl", "5 video frames", "ref.pkl", "6"});
  ResultEvaluationOptions world;
  world.frame = EvaluationFrame::kWorld;
  ExpectContains(InputErrorOf([&] {
                   EvaluateJointPrediction(pred, "pred.pkl", ref, "ref.pkl", models, world);
                 }),
                 {"pred.pkl", "camera frame"});
}

TEST(Pw3dFilesTest, ChallengePicklesAndNpzReadAsJointPredictions) {
  // Python-2 layout: {'jointPositions': [N x 24 x 3], 'orientations': [N x 9 x 3 x 3]}.
  const int N = 2;
  std::vector<double> jp(N * 24 * 3), ori(N * 9 * 9);
  for (size_t k = 0; k < jp.size(); ++k) jp[k] = 0.001 * k;
  for (size_t k = 0; k < ori.size(); ++k) ori[k] = (k % 9) / 10.0;
  PickleBuilder b;
  b.Proto().Op('}').Mark();
  b.Str2("jointPositions").Op(']').Mark().Array("f8", "<", {N, 24, 3}, PickleBuilder::F8(jp), true);
  b.Op('e').Str2("orientations").Op(']').Mark();
  b.Array("f8", "<", {N, 9, 3, 3}, PickleBuilder::F8(ori), true).Op('e').Op('u').Stop();
  TempDir dir;
  testing::WriteFileBytes(dir.File("pred.pkl"), b.bytes());
  const NpzFile arrays = ReadResultArrays(dir.File("pred.pkl"));
  ASSERT_TRUE(IsJointPrediction(arrays));
  const JointPrediction pred = JointPredictionFromArrays(arrays);
  ASSERT_EQ(pred.num_persons(), 1);
  ASSERT_EQ(pred.num_frames(), N);
  EXPECT_EQ(pred.joints[0][1](23, 2), 0.001 * ((24 + 23) * 3 + 2));
  EXPECT_EQ(pred.orientations[0][1][8](2, 1), 0.7);  // row 2, column 1: element 7 of 9
  // The same as an npz; a result's (P, N, 72) jointPositions without poses_60Hz is rejected
  // with what a challenge prediction needs.
  NpzFile npz;
  npz.Set("jointPositions", NpyArray::FromDouble(jp, {1, N, 24, 3}));
  WriteNpz(dir.File("pred.npz"), npz);
  EXPECT_EQ(JointPredictionFromArrays(ReadResultArrays(dir.File("pred.npz"))).joints[0][1],
            pred.joints[0][1]);
  NpzFile flat(dir.File("flat.npz"));
  flat.Set("jointPositions", NpyArray::FromDouble(jp, {1, N, 72}));
  ExpectContains(InputErrorOf([&] { JointPredictionFromArrays(flat); }),
                 {"flat.npz[jointPositions]", "(1, 2, 72)", "(P, N, 24, 3)"});
  NpzFile bad_ori = npz;
  bad_ori.Set("orientations", NpyArray::FromDouble(ori, {1, N, 3, 3, 9}));
  ExpectContains(InputErrorOf([&] { JointPredictionFromArrays(bad_ori); }),
                 {"[orientations]", "(P, N, 9, 3, 3)"});
}

}  // namespace
}  // namespace vipcap
