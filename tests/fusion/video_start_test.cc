#include "fusion/video_start.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "core/rotation.h"
#include "fusion/camera_model.h"
#include "inertial/body_kinematics.h"
#include "../inertial/sip_test_util.h"

namespace vipcap {
namespace {

constexpr double kPi = 3.14159265358979323846;

// A wearer walking past a fixed camera, turning; true poses: a mild swing of every joint, so the
// rest-pose start is an approximation (as on real detections). 2D = projected joints + noise.
struct Scene {
  CameraModel camera;
  std::vector<Eigen::Matrix4d> cam_from_world;
  std::vector<bool> valid;
  std::vector<int> state_frame;
  std::vector<JointMatrix24> keypoints;
  std::vector<double> heading;           // true root heading per video frame (rad)
  std::vector<Eigen::Vector3d> pelvis;   // true pelvis per video frame (F^G)
};

Scene MakeScene(const BodySetup& setup, int video_frames, double heading0, double noise_px) {
  Scene s;
  s.camera.camera_matrix << 500, 0, 320, 0, 500, 240, 0, 0, 1;
  s.camera.width = 640;
  s.camera.height = 480;
  std::mt19937 rng(3);
  std::normal_distribution<double> n(0.0, noise_px);
  // Camera at (0, 1.5, −5) looking along +z_G (x right = −x_G, y down = −y_G).
  Eigen::Matrix4d cw = Eigen::Matrix4d::Identity();
  cw.topLeftCorner<3, 3>() << -1, 0, 0, 0, -1, 0, 0, 0, 1;
  cw.topRightCorner<3, 1>() = -cw.topLeftCorner<3, 3>() * Eigen::Vector3d(0.0, 1.5, -5.0);
  FrameKinematics fk;
  for (int f = 0; f < video_frames; ++f) {
    const int t = 2 * f;  // 60 Hz state, 30 Hz video
    std::vector<double> pose(72, 0.0);
    for (int j = 1; j < 24; ++j) pose[3 * j] = 0.15 * std::sin(0.2 * f + j);
    const double psi = heading0 + 0.02 * f;
    pose[1] = psi;
    const Eigen::Vector3d trans(-1.0 + 0.03 * f, 0.0, 0.5);
    ComputeFrameKinematics(setup, pose.data(), trans.data(), false, &fk);
    JointMatrix24 kp = JointMatrix24::Zero();
    for (int j = 0; j < 24; ++j) {
      const Eigen::Vector3d xc = cw.topLeftCorner<3, 3>() * fk.joint_position[j] + cw.topRightCorner<3, 1>();
      const Eigen::Vector2d px = s.camera.Project(xc);
      kp.row(j) << px.x() + n(rng), px.y() + n(rng), 0.8;
    }
    s.cam_from_world.push_back(cw);
    s.valid.push_back(true);
    s.state_frame.push_back(t);
    s.keypoints.push_back(kp);
    s.heading.push_back(psi);
    s.pelvis.push_back(fk.joint_position[0]);
  }
  return s;
}

double HeadingOf(const BodySequence& state, int t) {
  const Eigen::Matrix3d r = ExpSO3(Eigen::Vector3d(Eigen::Map<const Eigen::Vector3d>(state.joint_at(t, 0))));
  return std::atan2(r(0, 2), r(2, 2));  // Ry(ψ) · z = (sin ψ, 0, cos ψ)
}

double AngleDiff(double a, double b) {
  double d = a - b;
  return std::abs(d - 2.0 * kPi * std::round(d / (2.0 * kPi)));
}

class VideoOnlyStartTest : public ::testing::TestWithParam<double> {};

// Facing the camera, sideways and away: the heading within the candidate spacing plus the pose
// mismatch; the pelvis within 25 cm at ~6 m (its depth comes from the rest pose's 2D size, which
// the swung true pose shrinks by a few %: the joint solve fixes it).
TEST_P(VideoOnlyStartTest, RecoversHeadingAndPelvis) {
  const BodySetup& setup = testing::SixSensorSetup();
  const Scene s = MakeScene(setup, 20, GetParam(), 1.0);
  const int M = 2 * 20;
  const VideoStart v = VideoOnlyStart(setup, M, s.state_frame, s.keypoints, s.cam_from_world,
                                      s.valid, s.camera.camera_matrix, s.camera.distortion, 30.0);
  EXPECT_EQ(v.frames_used, 20);
  EXPECT_LT(v.rms_px, 15.0);
  FrameKinematics fk;
  for (int f = 2; f < 18; ++f) {
    const int t = s.state_frame[f];
    EXPECT_LT(AngleDiff(HeadingOf(v.state, t), s.heading[f]), 20.0 * kPi / 180.0) << "frame " << f;
    ComputeFrameKinematics(setup, v.state.pose_at(t), v.state.trans_at(t), false, &fk);
    EXPECT_LT((fk.joint_position[0] - s.pelvis[f]).norm(), 0.25) << "frame " << f;
    // Non-root joints start at zero.
    for (int k = 3; k < 72; ++k) EXPECT_EQ(v.state.pose_at(t)[k], 0.0);
  }
  // State frames between video frames are interpolated: the pelvis moves smoothly.
  for (int t = 4; t < 34; t += 2) {
    const Eigen::Vector3d a = Eigen::Map<const Eigen::Vector3d>(v.state.trans_at(t));
    const Eigen::Vector3d b = Eigen::Map<const Eigen::Vector3d>(v.state.trans_at(t + 1));
    const Eigen::Vector3d c = Eigen::Map<const Eigen::Vector3d>(v.state.trans_at(t + 2));
    EXPECT_NEAR((b - 0.5 * (a + c)).norm(), 0.0, 1e-9);
  }
}

INSTANTIATE_TEST_SUITE_P(Headings, VideoOnlyStartTest, ::testing::Values(0.3, 1.6, 3.4));

TEST(VideoOnlyStart, NoDetectionsGivesRestPoseAtOrigin) {
  const BodySetup& setup = testing::SixSensorSetup();
  Scene s = MakeScene(setup, 5, 0.0, 0.0);
  for (JointMatrix24& k : s.keypoints) k.setZero();
  const VideoStart v = VideoOnlyStart(setup, 10, s.state_frame, s.keypoints, s.cam_from_world,
                                      s.valid, s.camera.camera_matrix, s.camera.distortion, 30.0);
  EXPECT_EQ(v.frames_used, 0);
  for (double x : v.state.pose) EXPECT_EQ(x, 0.0);
  for (double x : v.state.trans) EXPECT_EQ(x, 0.0);
}

TEST(VideoOnlyStart, InvalidCameraFramesAreSkipped) {
  const BodySetup& setup = testing::SixSensorSetup();
  Scene s = MakeScene(setup, 10, 0.5, 0.5);
  for (int f = 0; f < 10; f += 2) s.valid[f] = false;
  const VideoStart v = VideoOnlyStart(setup, 20, s.state_frame, s.keypoints, s.cam_from_world,
                                      s.valid, s.camera.camera_matrix, s.camera.distortion, 30.0);
  EXPECT_EQ(v.frames_used, 5);
}

}  // namespace
}  // namespace vipcap
