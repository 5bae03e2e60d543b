#include "datasets/mocap/motion.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "body/builtin_model.h"
#include "core/error.h"
#include "core/rotation.h"

namespace vipcap {
namespace {

constexpr double kPi = 3.14159265358979323846;

double AngleBetween(const Eigen::Matrix3d& a, const Eigen::Matrix3d& b) {
  return LogSO3(Eigen::Matrix3d(a.transpose() * b)).norm();
}

Eigen::Matrix3d JointRotation(const Motion& m, int frame, int joint) {
  return ExpSO3(Eigen::Vector3d(m.poses.block<1, 3>(frame, 3 * joint).transpose()));
}

Eigen::Vector3d RandomUnit(std::mt19937* rng) {
  std::normal_distribution<double> n(0.0, 1.0);
  Eigen::Vector3d v(n(*rng), n(*rng), n(*rng));
  return v.normalized();
}

// Joint j rotates as R0_j · Exp(ω_j t): a constant angular velocity (in the joint's frame)
// from a random start; the translation is linear in t. Both are what slerp / lerp reproduce
// exactly between any two samples, so resampling must land on the analytic values.
struct ConstantVelocityMotion {
  std::array<Eigen::Matrix3d, kSmplNumJoints> start;
  std::array<Eigen::Vector3d, kSmplNumJoints> omega;  // rad/s
  Eigen::Vector3d t0, velocity;

  explicit ConstantVelocityMotion(uint32_t seed) {
    std::mt19937 rng(seed);
    std::uniform_real_distribution<double> angle(0.0, 2.5);
    std::uniform_real_distribution<double> speed(0.2, 4.0);
    for (int j = 0; j < kSmplNumJoints; ++j) {
      start[j] = ExpSO3(Eigen::Vector3d(angle(rng) * RandomUnit(&rng)));
      omega[j] = speed(rng) * RandomUnit(&rng);
    }
    t0 = Eigen::Vector3d(0.3, 0.9, -1.0);
    velocity = Eigen::Vector3d(0.4, -0.05, 1.2);
  }
  Eigen::Matrix3d Rotation(int j, double t) const {
    return start[j] * ExpSO3(Eigen::Vector3d(omega[j] * t));
  }
  Eigen::Vector3d Translation(double t) const { return t0 + velocity * t; }
  Motion Sample(double fps, int frames) const {
    Motion m;
    m.fps = fps;
    m.poses.resize(frames, kSmplNumPoseParams);
    m.trans.resize(frames, 3);
    for (int i = 0; i < frames; ++i) {
      const double t = i / fps;
      for (int j = 0; j < kSmplNumJoints; ++j) {
        m.poses.block<1, 3>(i, 3 * j) = LogSO3(Rotation(j, t)).transpose();
      }
      m.trans.row(i) = Translation(t).transpose();
    }
    m.source = "test";
    return m;
  }
};

TEST(ResampleMotionTest, ConstantAngularVelocityLandsOnAnalyticValues) {
  const ConstantVelocityMotion truth(7);
  const Motion in = truth.Sample(120.0, 241);  // 2 s
  for (double target : {50.0, 30.0, 200.0, 47.3}) {
    SCOPED_TRACE(target);
    const Motion out = ResampleMotion(in, target);
    // Output covers [0, 2 s]: floor(2 · target) + 1 frames.
    EXPECT_EQ(out.num_frames(), static_cast<int>(std::floor(2.0 * target + 1e-9)) + 1);
    EXPECT_DOUBLE_EQ(out.fps, target);
    double worst_angle = 0.0, worst_trans = 0.0;
    for (int k = 0; k < out.num_frames(); ++k) {
      const double t = k / target;
      for (int j = 0; j < kSmplNumJoints; ++j) {
        worst_angle = std::max(worst_angle, AngleBetween(JointRotation(out, k, j), truth.Rotation(j, t)));
      }
      worst_trans = std::max(worst_trans, (out.trans.row(k).transpose() - truth.Translation(t)).norm());
    }
    EXPECT_LT(worst_angle, 1e-9);
    EXPECT_LT(worst_trans, 1e-12);
  }
}

// A motion that slerp does not reproduce exactly: each joint swings sinusoidally.
Motion SwingMotion(double fps, int frames) {
  std::mt19937 rng(11);
  std::array<Eigen::Vector3d, kSmplNumJoints> axis;
  for (auto& a : axis) a = RandomUnit(&rng);
  Motion m;
  m.fps = fps;
  m.poses.resize(frames, kSmplNumPoseParams);
  m.trans.resize(frames, 3);
  for (int i = 0; i < frames; ++i) {
    const double t = i / fps;
    for (int j = 0; j < kSmplNumJoints; ++j) {
      // 1 rad amplitude at 1 Hz about an axis that itself turns slowly.
      const Eigen::Vector3d ax =
          (axis[j] + 0.3 * Eigen::Vector3d(std::sin(t), std::cos(t), 0.0)).normalized();
      m.poses.block<1, 3>(i, 3 * j) = (std::sin(2.0 * kPi * t + j) * ax).transpose();
    }
    m.trans.row(i) << std::sin(t), 0.9 + 0.02 * std::cos(4.0 * t), 1.1 * t;
  }
  return m;
}

TEST(ResampleMotionTest, RoundTrip120To60To120) {
  const Motion in = SwingMotion(120.0, 361);  // 3 s
  const Motion half = ResampleMotion(in, 60.0);
  ASSERT_EQ(half.num_frames(), 181);
  const Motion back = ResampleMotion(half, 120.0);
  ASSERT_EQ(back.num_frames(), 361);
  double worst_even = 0.0, worst_odd = 0.0, worst_trans = 0.0;
  for (int i = 0; i < back.num_frames(); ++i) {
    double& worst = i % 2 == 0 ? worst_even : worst_odd;
    for (int j = 0; j < kSmplNumJoints; ++j) {
      worst = std::max(worst, AngleBetween(JointRotation(back, i, j), JointRotation(in, i, j)));
    }
    worst_trans = std::max(worst_trans, (back.trans.row(i) - in.trans.row(i)).norm());
  }
  // Even frames are 60 Hz samples themselves: exact.
  EXPECT_LT(worst_even, 1e-9);
  // Odd frames are slerp midpoints: the error is bounded by the second-order term
  // h²/8 · max|θ''| with h = 1/60 s and |θ''| ≤ (2π)² · 1 rad (+ the slow axis turn):
  // ≈ 1.4e-3 rad.
  EXPECT_LT(worst_odd, 2.0e-3);
  EXPECT_GT(worst_odd, 1e-6);  // and it is a real interpolation, not a copy
  // Translation: linear interpolation error ≤ h²/8 · max|trans''| = (1/60)²/8 · (1 + 0.32) m
  // ≈ 4.6e-5 m.
  EXPECT_LT(worst_trans, 4.6e-5);
}

TEST(ResampleMotionTest, DownsampleTo30HzKeepsEveryFourthFrame) {
  const Motion in = SwingMotion(120.0, 243);  // (243 − 1) / 4 = 60.5 → 61 output frames
  const Motion out = ResampleMotion(in, 30.0);
  ASSERT_EQ(out.num_frames(), 61);
  for (int k = 0; k < out.num_frames(); ++k) {
    for (int j = 0; j < kSmplNumJoints; ++j) {
      EXPECT_LT(AngleBetween(JointRotation(out, k, j), JointRotation(in, 4 * k, j)), 1e-12);
    }
    EXPECT_LT((out.trans.row(k) - in.trans.row(4 * k)).norm(), 1e-12);
  }
}

TEST(ResampleMotionTest, SlerpTakesTheShortestArc) {
  // 170° and −170° about z are 20° apart: the midpoint is 180°, not 0°.
  Motion in;
  in.fps = 1.0;
  in.poses.setZero(2, kSmplNumPoseParams);
  in.trans.setZero(2, 3);
  in.poses(0, 5) = 170.0 * kPi / 180.0;
  in.poses(1, 5) = -170.0 * kPi / 180.0;
  const Motion out = ResampleMotion(in, 2.0);
  ASSERT_EQ(out.num_frames(), 3);
  const Eigen::Matrix3d half_turn =
      Eigen::AngleAxisd(kPi, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  EXPECT_LT(AngleBetween(JointRotation(out, 1, 1), half_turn), 1e-9);
}

TEST(ResampleMotionTest, CopiesMetadataAndRejectsBadInput) {
  Motion in = SwingMotion(100.0, 11);
  in.betas = Eigen::VectorXd::LinSpaced(10, -1.0, 1.0);
  in.gender = "female";
  in.source = "x.npz";
  const Motion out = ResampleMotion(in, 25.0);
  EXPECT_EQ(out.betas, in.betas);
  EXPECT_EQ(out.gender, "female");
  EXPECT_EQ(out.source, "x.npz");
  EXPECT_THROW(ResampleMotion(in, 0.0), Error);
  in.trans(3, 1) = std::nan("");
  EXPECT_THROW(ResampleMotion(in, 25.0), Error);
}

TEST(MotionTest, CheckFindsTheProblem) {
  Motion m = SwingMotion(60.0, 20);
  std::string problem;
  EXPECT_TRUE(m.Check(&problem)) << problem;
  EXPECT_DOUBLE_EQ(m.duration(), 19.0 / 60.0);
  m.trans(12, 2) = std::numeric_limits<double>::infinity();
  EXPECT_FALSE(m.Check(&problem));
  EXPECT_EQ(problem, "trans: non-finite value at frame 12");
  m = SwingMotion(60.0, 20);
  m.poses(4, 70) = std::nan("");
  EXPECT_FALSE(m.Check(&problem));
  EXPECT_EQ(problem, "poses: non-finite value at frame 4");
  m = SwingMotion(60.0, 20);
  m.trans.conservativeResize(19, 3);
  EXPECT_FALSE(m.Check(&problem));
  EXPECT_NE(problem.find("20 frames but trans has 19"), std::string::npos) << problem;
  m = SwingMotion(60.0, 20);
  m.fps = 0.0;
  EXPECT_FALSE(m.Check(&problem));
}

TEST(SliceMotionTest, TakesTheFramesAndChecksBounds) {
  const Motion m = SwingMotion(60.0, 30);
  const Motion s = SliceMotion(m, 5, 12);
  ASSERT_EQ(s.num_frames(), 7);
  EXPECT_EQ(s.poses, m.poses.middleRows(5, 7));
  EXPECT_EQ(s.trans, m.trans.middleRows(5, 7));
  EXPECT_DOUBLE_EQ(s.fps, 60.0);
  EXPECT_THROW(SliceMotion(m, 5, 5), Error);
  EXPECT_THROW(SliceMotion(m, -1, 3), Error);
  EXPECT_THROW(SliceMotion(m, 0, 31), Error);
}

TEST(PoseSkeletonTest, ZeroPoseIsTheRestSkeletonPlusTranslation) {
  const RowMatrixX3d rest = BuiltinDesignJoints();
  double pose[kSmplNumPoseParams] = {0.0};
  const Eigen::Vector3d trans(0.1, 1.2, -0.3);
  const SkeletonPose sk = PoseSkeleton(rest, pose, trans);
  for (int j = 0; j < kSmplNumJoints; ++j) {
    EXPECT_LT((sk.joint_in_world.row(j) - rest.row(j) - trans.transpose()).norm(), 1e-15);
    EXPECT_LT((sk.world_from_joint[j] - Eigen::Matrix3d::Identity()).norm(), 1e-15);
  }
}

TEST(PoseSkeletonTest, RootRotatesAboutThePelvis) {
  const RowMatrixX3d rest = BuiltinDesignJoints();
  double pose[kSmplNumPoseParams] = {0.0};
  pose[1] = kPi / 2;  // root: 90° about y
  const SkeletonPose sk = PoseSkeleton(rest, pose, Eigen::Vector3d::Zero());
  // The pelvis stays; the left hip (at +x of the pelvis) goes to −z (Ry(90°) x = −z).
  EXPECT_LT((sk.joint_in_world.row(kPelvis) - rest.row(kPelvis)).norm(), 1e-15);
  const Eigen::Vector3d hip_offset = (rest.row(kLeftHip) - rest.row(kPelvis)).transpose();
  const Eigen::Vector3d want = Eigen::Vector3d(hip_offset.z(), hip_offset.y(), -hip_offset.x());
  EXPECT_LT((sk.joint_in_world.row(kLeftHip).transpose() - rest.row(kPelvis).transpose() - want).norm(), 1e-12);
}

TEST(RotateMotionWorldTest, EveryJointMovesExactlyByTheRotation) {
  const RowMatrixX3d rest = BuiltinDesignJoints();
  const Eigen::Vector3d j0 = rest.row(kPelvis).transpose();
  const Motion in = SwingMotion(30.0, 15);
  const Eigen::Matrix3d r = ExpSO3(Eigen::Vector3d(0.3, -1.2, 2.0));
  const Motion out = RotateMotionWorld(in, r, j0);
  for (int i = 0; i < in.num_frames(); ++i) {
    const SkeletonPose a = PoseSkeleton(rest, in, i);
    const SkeletonPose b = PoseSkeleton(rest, out, i);
    for (int j = 0; j < kSmplNumJoints; ++j) {
      EXPECT_LT((b.joint_in_world.row(j).transpose() - r * a.joint_in_world.row(j).transpose()).norm(), 1e-12);
      EXPECT_LT(AngleBetween(b.world_from_joint[j], r * a.world_from_joint[j]), 1e-9);
    }
    // Non-root joints are untouched.
    EXPECT_EQ((out.poses.block<1, 69>(i, 3)), (in.poses.block<1, 69>(i, 3)));
  }
  EXPECT_THROW(RotateMotionWorld(in, 2.0 * r, j0), Error);
}

}  // namespace
}  // namespace vipcap
