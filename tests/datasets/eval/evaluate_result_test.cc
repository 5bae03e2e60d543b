// Evaluating a result against a reference: identity, the camera-frame protocol, masking.
#include "datasets/eval/evaluate_result.h"

#include <gtest/gtest.h>

#include <random>

#include "body/builtin_model.h"
#include "body/lbs.h"
#include "core/error.h"
#include "datasets/mocap/builtin_motions.h"
#include "datasets/mocap/motion.h"

namespace vipcap {
namespace {

// A one-person result of a built-in walk, camera 3 m in front of the start position.
Result MakeResult(const Motion& motion) {
  const BodyModel& model = BuiltinBodyModel();
  const int N = motion.num_frames();
  Result r;
  r.sequence = "walk_test";
  r.genders = {"n"};
  r.betas = Eigen::MatrixXd::Zero(1, 10);
  r.poses = {motion.poses};
  r.trans = {motion.trans};
  r.poses_60Hz = {motion.poses};
  r.trans_60Hz = {motion.trans};
  JointPositionMatrix joints(N, 72);
  for (int i = 0; i < N; ++i) {
    BodyEvaluation e = EvaluateBody(model, motion.poses.row(i).transpose(),
                                    Eigen::VectorXd::Zero(10), motion.trans.row(i).transpose());
    for (int j = 0; j < 24; ++j) joints.row(i).segment<3>(3 * j) = e.joints.row(j);
  }
  r.joint_positions = {joints};
  // Camera at (0, 1.5, 4) looking back along −z: x_cam = R (x − c) with rows of R the camera
  // axes in the world (x right = world −x, y down = world −y, z forward = world −z).
  Eigen::Matrix4d cam_from_world = Eigen::Matrix4d::Identity();
  Eigen::Matrix3d R = Eigen::Vector3d(-1, -1, -1).asDiagonal();
  cam_from_world.topLeftCorner<3, 3>() = R;
  cam_from_world.topRightCorner<3, 1>() = -R * Eigen::Vector3d(0, 1.5, 4);
  r.cam_poses.assign(N, cam_from_world);
  r.cam_intrinsics << 300, 0, 160, 0, 300, 120, 0, 0, 1;
  r.poses2d = {std::vector<Pw3dKeypoints>(N, Pw3dKeypoints::Constant(1.0))};
  r.campose_valid = {std::vector<bool>(N, true)};
  for (int i = 0; i < N; ++i) r.img_frame_ids.push_back(i);
  std::string problem;
  EXPECT_TRUE(r.Check(&problem)) << problem;
  return r;
}

Motion Walk() { return MakeBuiltinMotion("walk", 30.0, 1.0); }

TEST(EvaluateResultTest, IdenticalResultsHaveZeroError) {
  Result ref = MakeResult(Walk());
  const BodyModel& model = BuiltinBodyModel();
  EvaluationReport report = EvaluateResult(ref, "pred.npz", model, ref, "ref.npz", model);
  EXPECT_EQ(report.pooled.frames.used, ref.num_frames());
  EXPECT_NEAR(report.pooled.mpjpe_mm, 0.0, 1e-9);
  EXPECT_NEAR(report.pooled.pa_mpjpe_mm, 0.0, 1e-6);
  EXPECT_NEAR(report.pooled.mpjae_deg, 0.0, 1e-6);
  EXPECT_NEAR(report.pooled.pck_percent, 100.0, 1e-9);
  EXPECT_NEAR(report.pooled.validation_position_error_cm, 0.0, 1e-9);
}

// A prediction whose world is rotated and shifted (with its camera) is the same take seen from
// the same camera: zero error in the camera frame (3DPW), non-zero in the world frame.
TEST(EvaluateResultTest, ComparesInEachResultsCameraFrame) {
  Motion motion = Walk();
  Result ref = MakeResult(motion);
  const BodyModel& model = BuiltinBodyModel();
  Eigen::Matrix3d new_from_old =
      Eigen::AngleAxisd(0.7, Eigen::Vector3d::UnitY()).toRotationMatrix();
  Motion rotated =
      RotateMotionWorld(motion, new_from_old, model.joint_template().row(0).transpose());
  Result pred = MakeResult(rotated);
  Eigen::Matrix4d old_from_new = Eigen::Matrix4d::Identity();
  old_from_new.topLeftCorner<3, 3>() = new_from_old.transpose();
  for (auto& cam : pred.cam_poses) cam = ref.cam_poses[0] * old_from_new;

  EvaluationReport camera = EvaluateResult(pred, "pred.npz", model, ref, "ref.npz", model);
  EXPECT_NEAR(camera.pooled.mpjpe_mm, 0.0, 1e-6);
  EXPECT_NEAR(camera.pooled.mpjae_deg, 0.0, 1e-6);
  ResultEvaluationOptions world;
  world.frame = EvaluationFrame::kWorld;
  EvaluationReport in_world = EvaluateResult(pred, "pred.npz", model, ref, "ref.npz", model, world);
  EXPECT_GT(in_world.pooled.mpjae_deg, 30.0);  // every part is off by the 0.7 rad world turn
  EXPECT_GT(in_world.pooled.mpjpe_mm, 10.0);
  EXPECT_NEAR(in_world.pooled.pa_mpjpe_mm, 0.0, 1e-6);  // Procrustes removes the turn
  // The camera trajectories differ by a rigid transform: zero after Sim(3) alignment.
  EXPECT_NEAR(camera.camera_pooled.ate_rmse_m, 0.0, 1e-9);
}

TEST(EvaluateResultTest, MasksFramesLikeThe3dpwProtocol) {
  Result ref = MakeResult(Walk());
  Result pred = ref;
  const BodyModel& model = BuiltinBodyModel();
  ref.campose_valid[0][3] = false;              // camera not aligned
  ref.poses2d[0][5].setZero();                  // no 2D detection
  pred.poses[0].row(7).setConstant(std::nan(""));  // a broken prediction: counted, excluded
  pred.poses[0](9, 3 * kLeftElbow + 1) += 0.5;     // one wrong elbow
  EvaluationReport report = EvaluateResult(pred, "pred.npz", model, ref, "ref.npz", model);
  EXPECT_EQ(report.pooled.frames.total, ref.num_frames());
  EXPECT_EQ(report.pooled.frames.masked, 2);
  EXPECT_EQ(report.pooled.frames.nonfinite_prediction, 1);
  EXPECT_EQ(report.pooled.frames.used, ref.num_frames() - 3);
  EXPECT_GT(report.pooled.mpjpe_mm, 0.0);
  // The elbow rotation changes only the frame-9 orientation of part 18 (left elbow) by 0.5 rad:
  // MPJAE = 0.5 rad in degrees / (used frames · 9 parts).
  EXPECT_NEAR(report.pooled.mpjae_deg, 0.5 * 180.0 / M_PI / (9.0 * report.pooled.frames.used),
              1e-6);
}

// The reported std against the actual error: Gaussian errors of std σ put 68.3 % within the
// reported σ when it is right, fewer when it is too small; masked frames and σ ≤ 0 are left out.
TEST(EvaluateResultTest, JointStdCoverageMeasuresCalibration) {
  const Result ref = MakeResult(MakeBuiltinMotion("walk", 30.0, 4.0));
  const BodyModel& model = BuiltinBodyModel();
  Result pred = ref;
  std::mt19937 rng(3);
  std::normal_distribution<double> noise(0.0, 0.02);  // 2 cm per axis
  for (int i = 0; i < pred.num_frames(); ++i) {
    for (int k = 0; k < 72; ++k) pred.joint_positions[0](i, k) += noise(rng);
  }
  EXPECT_FALSE(EvaluateResult(pred, "pred.npz", model, ref, "ref.npz", model).uncertainty.available());
  pred.joint_std = {JointPositionMatrix::Constant(pred.num_frames(), 72, 0.02)};
  pred.joint_std[0].row(0).setZero();  // held: exact, left out
  Result masked_ref = ref;
  masked_ref.campose_valid[0][1] = false;  // masked by the protocol: left out
  const EvaluationReport calibrated = EvaluateResult(pred, "pred.npz", model, masked_ref, "ref.npz", model);
  const UncertaintyCoverage& c = calibrated.uncertainty;
  EXPECT_EQ(c.samples, (pred.num_frames() - 2) * 72);
  EXPECT_NEAR(c.within_1sigma, 0.683, 0.02);
  EXPECT_NEAR(c.within_2sigma, 0.954, 0.01);
  EXPECT_NEAR(c.median_std_mm, 20.0, 1e-9);
  EXPECT_NEAR(c.median_abs_error_mm, 0.6745 * 20.0, 1.0);  // median |N(0, σ)| = 0.6745 σ
  pred.joint_std[0] *= 0.5;  // over-confident by 2x: 1σ holds only P(|z| ≤ 0.5) = 38 %
  const UncertaintyCoverage small = EvaluateResult(pred, "pred.npz", model, masked_ref, "ref.npz", model).uncertainty;
  EXPECT_NEAR(small.within_1sigma, 0.383, 0.02);
  EXPECT_NEAR(small.within_2sigma, 0.683, 0.02);
  const nlohmann::json j = calibrated.ToJson(false);
  ASSERT_TRUE(j.contains("joint_std_coverage"));
  EXPECT_EQ(j["joint_std_coverage"]["samples"], c.samples);
  EXPECT_NE(calibrated.FormatTable().find("errors within 1 sigma"), std::string::npos);
}

// An IMU-only reference (no camera, no 2D poses anywhere) has no 3DPW mask: every frame counts.
TEST(EvaluateResultTest, ImuOnlyReferencesUseEveryFrame) {
  Result ref = MakeResult(Walk());
  ref.campose_valid[0].assign(ref.num_frames(), false);
  for (auto& k : ref.poses2d[0]) k.setZero();
  Result pred = ref;
  pred.poses[0](4, 3 * kLeftElbow + 1) += 0.5;
  const BodyModel& model = BuiltinBodyModel();
  EvaluationReport report = EvaluateResult(pred, "pred.npz", model, ref, "ref.npz", model);
  EXPECT_EQ(report.pooled.frames.used, ref.num_frames());
  EXPECT_GT(report.pooled.mpjpe_mm, 0.0);
  // One frame without a camera still follows the 3DPW rule when the others have one.
  ref.campose_valid[0][0] = true;
  ref.poses2d[0][0].setConstant(1.0);
  report = EvaluateResult(pred, "pred.npz", model, ref, "ref.npz", model);
  EXPECT_EQ(report.pooled.frames.used, 1);
}

// Each person is evaluated with its own model: a taller model for the prediction's person
// changes the joints (root-aligned error > 0); the same model on both sides gives zero.
TEST(EvaluateResultTest, UsesOneModelPerPerson) {
  Result ref = MakeResult(Walk());
  const BodyModel& model = BuiltinBodyModel();
  BodyModelData taller_data = model.data();
  taller_data.v_template *= 1.1;
  BodyModel taller(taller_data);
  EvaluationReport same = EvaluateResult(ref, "pred.npz", {&taller}, ref, "ref.npz", {&taller});
  EXPECT_NEAR(same.pooled.mpjpe_mm, 0.0, 1e-9);
  EvaluationReport mixed = EvaluateResult(ref, "pred.npz", {&taller}, ref, "ref.npz", {&model});
  EXPECT_GT(mixed.pooled.mpjpe_mm, 20.0);  // a 10 % taller skeleton: tens of mm at the limbs
  EXPECT_NEAR(mixed.pooled.mpjae_deg, 0.0, 1e-6);  // same rotations
}

TEST(EvaluateResultTest, RejectsDifferentTakes) {
  Result ref = MakeResult(Walk());
  Result pred = MakeResult(MakeBuiltinMotion("walk", 30.0, 0.5));
  const BodyModel& model = BuiltinBodyModel();
  try {
    EvaluateResult(pred, "pred.npz", model, ref, "ref.npz", model);
    ADD_FAILURE() << "no error";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("pred.npz"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("frames"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace vipcap
