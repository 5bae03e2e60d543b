// The keypoint model (fusion/keypoint_offsets.h): offsets of a detector's keypoints from the
// joints, recovered from 2D detections of a known body seen by a known camera.
#include "fusion/keypoint_offsets.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "body/builtin_model.h"
#include "core/rotation.h"
#include "inertial/body_kinematics.h"
#include "inertial/sip_test_util.h"

namespace vipcap {
namespace {

constexpr int kFrames = 90;
constexpr int kLeftHip = 1, kRightHip = 2, kNeck = 12, kLeftKnee = 4;

const BodySetup& WalkerSetup() {
  static const BodySetup setup = [] {
    const BodyModel& model = BuiltinBodyModel();
    std::vector<bool> active(kSmplNumJoints, true);
    return MakeBodySetup(model, std::vector<double>(10, 0.0), testing::SipSixSensors(model), active);
  }();
  return setup;
}

// A body turning about gravity and bending hips and knees, so each joint frame is seen from many
// directions; a camera 4 m in front.
BodySequence Motion() {
  BodySequence s(kFrames);
  for (int t = 0; t < kFrames; ++t) {
    const double a = 2.0 * M_PI * t / kFrames;
    for (int i = 0; i < 72; ++i) s.pose_at(t)[i] = 0.0;
    s.pose_at(t)[1] = 1.2 * std::sin(a);                     // root yaw
    s.pose_at(t)[3 * kLeftHip] = -0.6 * (1 + std::sin(2 * a));  // hip flexion
    s.pose_at(t)[3 * kRightHip] = -0.6 * (1 + std::cos(2 * a));
    s.pose_at(t)[3 * kLeftKnee] = 0.8 * (1 + std::sin(3 * a));
    s.pose_at(t)[3 * 3] = 0.3 * std::sin(a);                 // spine1
    s.trans_at(t)[0] = 0.0;
    s.trans_at(t)[1] = 1.0;
    s.trans_at(t)[2] = 0.0;
  }
  return s;
}

ShapeFitCamera Camera() {
  ShapeFitCamera c;
  c.camera.camera_matrix << 500, 0, 320, 0, 500, 240, 0, 0, 1;
  c.camera.width = 640;
  c.camera.height = 480;
  Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
  const Eigen::Matrix3d r = ExpSO3(Eigen::Vector3d(M_PI, 0.0, 0.0));  // y down, z towards −z
  m.topLeftCorner<3, 3>() = r;
  m.topRightCorner<3, 1>() = -r * Eigen::Vector3d(0.0, 1.0, 4.0);
  c.cam_from_traj.assign(kFrames, m);
  c.valid.assign(kFrames, true);
  return c;
}

// Detections of c_j + Rw_j o_j with pixel noise of `noise_px`.
std::vector<JointMatrix24> Detect(const BodySequence& s, const ShapeFitCamera& cam,
                                  const std::vector<Eigen::Vector3d>& offsets, double noise_px) {
  std::mt19937 rng(5);
  std::normal_distribution<double> n(0.0, noise_px);
  std::vector<JointMatrix24> k(kFrames, JointMatrix24::Zero());
  FrameKinematics fk;
  for (int f = 0; f < kFrames; ++f) {
    ComputeFrameKinematics(WalkerSetup(), s.pose_at(f), s.trans_at(f), false, &fk);
    const Eigen::Matrix4d& m = cam.cam_from_traj[f];
    for (int j = 0; j < kAlignmentJoints; ++j) {
      const Eigen::Vector3d x = fk.joint_position[j] + fk.world_rotation[j] * offsets[j];
      const Eigen::Vector2d px = cam.camera.Project<double>(
          Eigen::Vector3d(m.topLeftCorner<3, 3>() * x + m.topRightCorner<3, 1>()));
      k[f].row(j) << px.x() + n(rng), px.y() + n(rng), 0.9;
    }
  }
  return k;
}

std::vector<int> Identity() {
  std::vector<int> v(kFrames);
  for (int f = 0; f < kFrames; ++f) v[f] = f;
  return v;
}

TEST(KeypointOffsets, RecoversOffsetsInTheJointFrame) {
  std::vector<Eigen::Vector3d> truth(kAlignmentJoints, Eigen::Vector3d::Zero());
  truth[kLeftHip] = Eigen::Vector3d(0.025, -0.05, 0.0);   // lower and wider (the body's left: +x)
  truth[kRightHip] = Eigen::Vector3d(-0.025, -0.05, 0.0);
  truth[kNeck] = Eigen::Vector3d(0.0, 0.02, 0.015);
  const BodySequence s = Motion();
  const ShapeFitCamera cam = Camera();
  KeypointOffsetOptions o;
  o.prior_sigma_m = 1.0;  // no pull towards 0: the data decide
  o.joints.clear();
  for (int j = 0; j < kAlignmentJoints; ++j) o.joints.push_back(j);  // every joint, not the default few
  const KeypointOffsetResult r = EstimateKeypointOffsets(WalkerSetup(), s, Identity(), Detect(s, cam, truth, 0.0), cam, o);
  for (int j = 0; j < kAlignmentJoints; ++j) {
    EXPECT_EQ(r.observations[j], kFrames) << j;
    EXPECT_LT((r.offsets[j] - truth[j]).norm(), 1e-3) << j << ": " << r.offsets[j].transpose();
  }
  // With pixel noise and the default prior (5 cm): still within 1 cm, and shrunk towards 0.
  const KeypointOffsetResult noisy =
      EstimateKeypointOffsets(WalkerSetup(), s, Identity(), Detect(s, cam, truth, 2.0), cam, KeypointOffsetOptions());
  EXPECT_LT((noisy.offsets[kLeftHip] - truth[kLeftHip]).norm(), 0.01);
  EXPECT_LT((noisy.offsets[kRightHip] - truth[kRightHip]).norm(), 0.01);
  EXPECT_EQ(noisy.observations[kLeftKnee], 0);  // not among the default joints: at the joint
  EXPECT_EQ(noisy.offsets[kLeftKnee], Eigen::Vector3d::Zero());
  EXPECT_EQ(noisy.observations[kNeck], kFrames);
  EXPECT_NE(noisy.BriefReport().find("cm"), std::string::npos);
}

TEST(KeypointOffsets, TooFewFramesInvalidCamerasAndLowConfidenceGiveNoOffset) {
  std::vector<Eigen::Vector3d> truth(kAlignmentJoints, Eigen::Vector3d(0.0, -0.05, 0.0));
  const BodySequence s = Motion();
  ShapeFitCamera cam = Camera();
  std::vector<JointMatrix24> k = Detect(s, cam, truth, 0.0);
  for (int f = 0; f < kFrames; ++f) k[f](kNeck, 2) = f < 20 ? 0.9 : 0.1;  // 20 confident frames
  for (int f = 0; f < 10; ++f) cam.valid[f] = false;                      // 10 of them without a camera
  KeypointOffsetOptions o;
  o.min_observations = 15;
  const KeypointOffsetResult r = EstimateKeypointOffsets(WalkerSetup(), s, Identity(), k, cam, o);
  EXPECT_EQ(r.observations[kNeck], 0);  // 10 left: below 15
  EXPECT_EQ(r.offsets[kNeck], Eigen::Vector3d::Zero());
  EXPECT_EQ(r.observations[kLeftHip], kFrames - 10);
  std::string problem;
  o.prior_sigma_m = 0.0;
  EXPECT_FALSE(o.Check(&problem));
  EXPECT_NE(problem.find("prior_sigma_m"), std::string::npos);
}

}  // namespace
}  // namespace vipcap
