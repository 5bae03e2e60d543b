#include "datasets/mocap/builtin_motions.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "body/builtin_model.h"
#include "body/lbs.h"
#include "core/error.h"
#include "core/rotation.h"

namespace vipcap {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kDeg = kPi / 180.0;

Eigen::Matrix3d Local(const Motion& m, int frame, int joint) {
  return ExpSO3(Eigen::Vector3d(m.poses.block<1, 3>(frame, 3 * joint).transpose()));
}
double Angle(const Eigen::Matrix3d& a, const Eigen::Matrix3d& b) {
  return LogSO3(Eigen::Matrix3d(a.transpose() * b)).norm();
}

TEST(BuiltinMotionsTest, NamesAndUnknownName) {
  EXPECT_EQ(BuiltinMotionNames(), (std::vector<std::string>{"walk", "turn", "squat", "arm_raise",
                                                           "crouch", "kneel", "arms_overhead"}));
  try {
    MakeBuiltinMotion("moonwalk", 30.0, 1.0);
    ADD_FAILURE();
  } catch (const Error& e) {
    EXPECT_STREQ(e.what(), "unknown built-in motion 'moonwalk' (known: walk, turn, squat, arm_raise, "
                 "crouch, kneel, arms_overhead)");
  }
  const Motion m = MakeBuiltinMotion("walk", 30.0, 2.0);
  EXPECT_EQ(m.num_frames(), 60);
  EXPECT_EQ(m.source, "builtin:walk");
  EXPECT_DOUBLE_EQ(m.fps, 30.0);
}

struct Rates {
  double max_w = 0.0;   // max angular speed of any joint's local rotation (rad/s)
  double max_dw = 0.0;  // max change of it per second (rad/s²)
  double max_v = 0.0;   // max root speed (m/s)
  double max_a = 0.0;   // max root acceleration (m/s²)
};

Rates FiniteDifferenceRates(const Motion& m) {
  const double fps = m.fps;
  Rates r;
  for (int i = 1; i + 1 < m.num_frames(); ++i) {
    for (int j = 0; j < kSmplNumJoints; ++j) {
      const double w0 = Angle(Local(m, i - 1, j), Local(m, i, j)) * fps;
      const double w1 = Angle(Local(m, i, j), Local(m, i + 1, j)) * fps;
      r.max_w = std::max(r.max_w, w1);
      r.max_dw = std::max(r.max_dw, std::abs(w1 - w0) * fps);
    }
    const Eigen::Vector3d v0 = (m.trans.row(i) - m.trans.row(i - 1)).transpose() * fps;
    const Eigen::Vector3d v1 = (m.trans.row(i + 1) - m.trans.row(i)).transpose() * fps;
    r.max_v = std::max(r.max_v, v1.norm());
    r.max_a = std::max(r.max_a, (v1 - v0).norm() * fps);
  }
  return r;
}

// Smooth: finite-difference angular speeds stay within human limits (joints peak around
// 6–10 rad/s in walking, the knee in swing), and so do their rates of change. The decisive
// check is the second: at a kink (a jump Δω in angular velocity) |Δω| · fps grows with the
// frame rate, while for a smooth (C²) motion it converges to the true angular acceleration;
// so the maximum at 480 Hz must match the one at 120 Hz.
TEST(BuiltinMotionsTest, SmoothAndValid) {
  for (const std::string& name : BuiltinMotionNames()) {
    SCOPED_TRACE(name);
    const double seconds = std::min(BuiltinMotionCycle(name), 4.0) + 0.5;
    const Motion m = MakeBuiltinMotion(name, 120.0, seconds);
    const Motion fine = MakeBuiltinMotion(name, 480.0, seconds);
    std::string problem;
    ASSERT_TRUE(m.Check(&problem)) << problem;
    const Rates r = FiniteDifferenceRates(m);
    const Rates f = FiniteDifferenceRates(fine);
    std::printf("[ %s ] max angular velocity %.2f rad/s, max |Δω|/dt %.1f rad/s² (at 480 Hz: "
                "%.1f), max speed %.2f m/s, max acceleration %.2f m/s² (at 480 Hz: %.2f)\n",
                name.c_str(), r.max_w, r.max_dw, f.max_dw, r.max_v, r.max_a, f.max_a);
    EXPECT_LT(r.max_w, 12.0);
    EXPECT_LT(r.max_dw, 500.0);
    EXPECT_LT(f.max_dw, 1.2 * r.max_dw + 1.0);
    EXPECT_LT(r.max_v, 2.0);
    EXPECT_LT(r.max_a, 15.0);
    EXPECT_LT(f.max_a, 1.2 * r.max_a + 0.1);
  }
}

TEST(BuiltinMotionsTest, Periodic) {
  const double fps = 60.0;
  for (const std::string& name : BuiltinMotionNames()) {
    SCOPED_TRACE(name);
    const double cycle = BuiltinMotionCycle(name);
    const int period = static_cast<int>(std::lround(cycle * fps));
    ASSERT_NEAR(period, cycle * fps, 1e-9);
    const Motion m = MakeBuiltinMotion(name, fps, 2.0 * cycle);
    const Eigen::RowVector3d shift = m.trans.row(period) - m.trans.row(0);
    for (int i = 0; i < period; i += 5) {
      for (int j = 0; j < kSmplNumJoints; ++j) {
        EXPECT_LT(Angle(Local(m, i, j), Local(m, i + period, j)), 1e-9) << "frame " << i << " joint " << j;
      }
      // The translation repeats up to a constant (the distance walked per cycle).
      EXPECT_LT((m.trans.row(i + period) - m.trans.row(i) - shift).norm(), 1e-9);
    }
    if (name == "walk") {
      EXPECT_NEAR(shift.x(), 0.0, 1e-9);
      EXPECT_NEAR(shift.y(), 0.0, 1e-9);
      EXPECT_GT(shift.z(), 0.5);  // a stride per cycle
    } else {
      EXPECT_LT(shift.norm(), 1e-9);  // turn closes its circle; the others stay in place
    }
  }
}

// Rotation angle of joint j, and its signed component about the joint's local x axis.
struct JointAngle {
  double angle, about_x;
};
JointAngle AngleOf(const Motion& m, int frame, int j) {
  const Eigen::Vector3d aa = m.poses.block<1, 3>(frame, 3 * j).transpose();
  return {aa.norm(), aa.x()};
}

TEST(BuiltinMotionsTest, JointAnglesInHumanRanges) {
  // Generous ranges of motion (AAOS): hip ≤ 120°, knee flexion 0–140° only (no
  // hyperextension, about +x = SMPL's flexion), ankle ≤ 45°, spine1 ≤ 40° (the crouch flexes
  // the lower back by 35°; AAOS thoracolumbar flexion is ≈ 80° in all), spine2/3 ≤ 30°, neck and
  // head ≤ 40°, collar ≤ 30°, shoulder ≤ 170°, elbow ≤ 145°, wrist and hand ≤ 60°.
  struct Limit {
    int joint;
    double max_deg;
  };
  const Limit limits[] = {{kLeftHip, 120},      {kRightHip, 120},      {kLeftKnee, 140},
                          {kRightKnee, 140},    {kLeftAnkle, 45},      {kRightAnkle, 45},
                          {kLeftFoot, 40},      {kRightFoot, 40},      {kSpine1, 40},
                          {kSpine2, 30},        {kSpine3, 30},         {kNeck, 40},
                          {kHead, 40},          {kLeftCollar, 30},     {kRightCollar, 30},
                          {kLeftShoulder, 170}, {kRightShoulder, 170}, {kLeftElbow, 145},
                          {kRightElbow, 145},   {kLeftWrist, 60},      {kRightWrist, 60},
                          {kLeftHand, 60},      {kRightHand, 60}};
  for (const std::string& name : BuiltinMotionNames()) {
    SCOPED_TRACE(name);
    const Motion m = MakeBuiltinMotion(name, 30.0, BuiltinMotionCycle(name));
    double max_knee = 0.0, min_knee = 1e9;
    for (int i = 0; i < m.num_frames(); ++i) {
      for (const Limit& l : limits) {
        EXPECT_LE(AngleOf(m, i, l.joint).angle, l.max_deg * kDeg) << SmplJointNames()[l.joint] << " frame " << i;
      }
      for (int knee : {kLeftKnee, kRightKnee}) {
        const JointAngle a = AngleOf(m, i, knee);
        max_knee = std::max(max_knee, a.angle);
        min_knee = std::min(min_knee, a.angle);
        EXPECT_GE(a.about_x, 0.98 * a.angle - 1e-12) << "knee bends only forward, frame " << i;
      }
    }
    if (name == "squat") {
      EXPECT_GT(max_knee, 70.0 * kDeg);
    }
    if (name == "walk" || name == "turn") {
      EXPECT_GT(max_knee, 40.0 * kDeg);  // swing-phase knee flexion
      EXPECT_LT(max_knee, 75.0 * kDeg);
      EXPECT_GT(min_knee, 5.0 * kDeg);   // never locked straight: the leg IK always reaches
    }
  }
}

TEST(BuiltinMotionsTest, WalkMovesForwardOnPlantedFeet) {
  const double fps = 120.0;
  const Motion m = MakeBuiltinMotion("walk", fps, 3.0);
  const RowMatrixX3d rest = BuiltinDesignJoints();
  // Speed: displacement over two whole cycles.
  const int two_cycles = static_cast<int>(2.0 * fps);
  const Eigen::RowVector3d d = m.trans.row(two_cycles) - m.trans.row(0);
  const double speed = d.norm() / 2.0;
  EXPECT_GT(d.z(), 0.99 * d.norm());  // along +z, the direction the body faces
  EXPECT_GT(speed, 0.7);
  EXPECT_LT(speed, 1.5);
  // Stance is 60% of the cycle: the toe (SMPL's "foot" joint) is planted (zero velocity, at its
  // rest height above the floor y = 0) for all of it; the ankle for the flat-foot part (45%)
  // and then rises with the heel. In swing the ankle lifts for clearance.
  struct Planted {
    int joint;
    double fraction;
  };
  for (const Planted& p : {Planted{kLeftFoot, 0.60}, Planted{kRightFoot, 0.60},
                           Planted{kLeftAnkle, 0.45}, Planted{kRightAnkle, 0.45}}) {
    SCOPED_TRACE(SmplJointNames()[p.joint]);
    const double rest_height = rest(p.joint, 1) - kBuiltinSoleY;
    int planted = 0;
    double max_height = 0.0;
    for (int i = 0; i < two_cycles; ++i) {
      const SkeletonPose a = PoseSkeleton(rest, m, i);
      const SkeletonPose b = PoseSkeleton(rest, m, i + 1);
      const double v = (b.joint_in_world.row(p.joint) - a.joint_in_world.row(p.joint)).norm() * fps;
      const double h = a.joint_in_world(p.joint, 1);
      max_height = std::max(max_height, h - rest_height);
      EXPECT_GT(h, rest_height - 1e-9);  // never below its standing height
      if (v < 1e-6) {
        ++planted;
        EXPECT_NEAR(h, rest_height, 1e-9);
      }
    }
    EXPECT_NEAR(planted / static_cast<double>(two_cycles), p.fraction, 0.02);
    EXPECT_GT(max_height, 0.05);  // swing clearance
    EXPECT_LT(max_height, 0.2);
  }
  // Pelvis height above the floor: a little below the standing height, bobbing a few cm.
  double lo = 1e9, hi = -1e9;
  for (int i = 0; i < two_cycles; ++i) {
    const double y = rest(kPelvis, 1) + m.trans(i, 1);
    lo = std::min(lo, y);
    hi = std::max(hi, y);
  }
  const double standing = rest(kPelvis, 1) - kBuiltinSoleY;
  EXPECT_LT(hi, standing);
  EXPECT_GT(lo, standing - 0.12);
  EXPECT_GT(hi - lo, 0.02);
  EXPECT_LT(hi - lo, 0.07);
}

TEST(BuiltinMotionsTest, TurnWalksACircle) {
  const double fps = 30.0;
  const double cycle = BuiltinMotionCycle("turn");
  const Motion m = MakeBuiltinMotion("turn", fps, cycle);
  const RowMatrixX3d rest = BuiltinDesignJoints();
  // The heading (the pelvis's forward axis) turns left through one revolution; the pelvis
  // follows a circle: its horizontal distance from the centre stays within the sway.
  double turned = 0.0;
  Eigen::Vector3d prev = Eigen::Vector3d::UnitZ();
  Eigen::Vector2d lo(1e9, 1e9), hi(-1e9, -1e9);
  for (int i = 0; i < m.num_frames(); ++i) {
    const Eigen::Matrix3d root = Local(m, i, kPelvis);
    Eigen::Vector3d fwd = root * Eigen::Vector3d::UnitZ();
    fwd.y() = 0.0;
    fwd.normalize();
    turned += std::atan2(prev.cross(fwd).y(), prev.dot(fwd));
    prev = fwd;
    const Eigen::Vector2d p(m.trans(i, 0), m.trans(i, 2));
    lo = lo.cwiseMin(p);
    hi = hi.cwiseMax(p);
  }
  EXPECT_NEAR(turned, 2.0 * kPi * (m.num_frames() - 1) / m.num_frames(), 0.15);
  // Positive turn about +y goes from +z towards +x: the circle lies at x > 0.
  const Eigen::Vector2d size = hi - lo;
  EXPECT_NEAR(size.x(), size.y(), 0.1);
  EXPECT_GT(size.x(), 1.5);  // diameter = 8 strides / π
  EXPECT_GT(hi.x(), 1.5);
  EXPECT_GT(lo.x(), -0.1);
}

TEST(BuiltinMotionsTest, SquatKeepsTheFeetPlanted) {
  const Motion m = MakeBuiltinMotion("squat", 60.0, BuiltinMotionCycle("squat"));
  const RowMatrixX3d rest = BuiltinDesignJoints();
  const SkeletonPose first = PoseSkeleton(rest, m, 0);
  double max_drop = 0.0;
  for (int i = 0; i < m.num_frames(); ++i) {
    const SkeletonPose sk = PoseSkeleton(rest, m, i);
    for (int j : {kLeftAnkle, kRightAnkle, kLeftFoot, kRightFoot}) {
      EXPECT_LT((sk.joint_in_world.row(j) - first.joint_in_world.row(j)).norm(), 1e-9) << "frame " << i;
    }
    max_drop = std::max(max_drop, first.joint_in_world(kPelvis, 1) - sk.joint_in_world(kPelvis, 1));
  }
  EXPECT_GT(max_drop, 0.2);
  EXPECT_LT(max_drop, 0.45);
  // Standing at frame 0: zero legs, feet at rest.
  EXPECT_LT((m.poses.block<1, 3>(0, 3 * kLeftKnee).norm()), 1e-9);
}

TEST(BuiltinMotionsTest, ArmRaiseGoesFromDownToOverhead) {
  const double cycle = BuiltinMotionCycle("arm_raise");
  const Motion m = MakeBuiltinMotion("arm_raise", 20.0, cycle);
  const RowMatrixX3d rest = BuiltinDesignJoints();
  auto arm_dir = [&](int frame, int shoulder, int elbow) {
    const SkeletonPose sk = PoseSkeleton(rest, m, frame);
    return Eigen::Vector3d((sk.joint_in_world.row(elbow) - sk.joint_in_world.row(shoulder)).transpose().normalized());
  };
  const int top = static_cast<int>(std::lround(0.5 * cycle * 20.0));
  const int arms[2][2] = {{kLeftShoulder, kLeftElbow}, {kRightShoulder, kRightElbow}};
  for (const auto& arm : arms) {
    EXPECT_LT(arm_dir(0, arm[0], arm[1]).y(), -0.85);   // hanging down (~72° below horizontal)
    EXPECT_GT(arm_dir(top, arm[0], arm[1]).y(), 0.95);  // overhead
  }
}

// With the built-in body model: the skinned feet stay on the floor (y = 0) in the squat and
// when standing.
TEST(BuiltinMotionsTest, SkinnedFeetStayOnTheFloor) {
  const BodyModel& model = BuiltinBodyModel();
  // Sole vertices: within 2 cm of the rest floor.
  std::vector<int> soles;
  for (int v = 0; v < model.num_vertices(); ++v) {
    if (model.data().v_template(v, 1) < kBuiltinSoleY + 0.02) soles.push_back(v);
  }
  ASSERT_GT(soles.size(), 10u);
  for (const char* name : {"squat", "arm_raise"}) {
    SCOPED_TRACE(name);
    const Motion m = MakeBuiltinMotion(name, 10.0, BuiltinMotionCycle(name));
    double worst_sole = 0.0, lowest = 1e9;
    for (int i = 0; i < m.num_frames(); i += 3) {
      const BodyEvaluation e = EvaluateBody(model, m.poses.row(i).transpose(), Eigen::VectorXd(),
                                            m.trans.row(i).transpose());
      lowest = std::min(lowest, e.vertices.col(1).minCoeff());
      for (int v : soles) {
        worst_sole = std::max(worst_sole, std::abs(e.vertices(v, 1) - (model.data().v_template(v, 1) - kBuiltinSoleY)));
      }
    }
    std::printf("[ %s ] skinned soles move vertically by at most %.3f m; lowest vertex y %.3f m\n",
                name, worst_sole, lowest);
    EXPECT_LT(worst_sole, 0.03);
    EXPECT_GT(lowest, -0.03);
  }
}

// crouch: while held (1.5 s … 6 s of the 8 s cycle) hip flexion 45–50° and knee flexion
// 70–78° on both legs, spine1 +35°, the ankles planted; it starts and ends standing.
TEST(BuiltinMotionsTest, CrouchHoldsTheStatedAngles) {
  const Motion m = MakeBuiltinMotion("crouch", 30.0, BuiltinMotionCycle("crouch"));
  EXPECT_DOUBLE_EQ(BuiltinMotionCycle("crouch"), 8.0);
  double min_hip = 1e9, max_hip = 0.0, min_knee = 1e9, max_knee = 0.0;
  for (int i = 45; i <= 180; ++i) {
    for (int k = 0; k < 2; ++k) {
      const double hip = AngleOf(m, i, k == 0 ? kLeftHip : kRightHip).angle / kDeg;
      const double knee = AngleOf(m, i, k == 0 ? kLeftKnee : kRightKnee).angle / kDeg;
      min_hip = std::min(min_hip, hip);
      max_hip = std::max(max_hip, hip);
      min_knee = std::min(min_knee, knee);
      max_knee = std::max(max_knee, knee);
    }
    EXPECT_NEAR(AngleOf(m, i, kSpine1).about_x / kDeg, 35.0, 1e-6);
  }
  std::printf("[ crouch ] held: hip %.1f–%.1f deg, knee %.1f–%.1f deg\n", min_hip, max_hip, min_knee,
              max_knee);
  EXPECT_GE(min_hip, 45.0);
  EXPECT_LE(max_hip, 50.0);
  EXPECT_GE(min_knee, 70.0);
  EXPECT_LE(max_knee, 78.0);
  EXPECT_LT(AngleOf(m, 0, kLeftKnee).angle, 1e-9);  // standing at the start
  // Planted: the ankle joints do not move over the cycle (posed by the built-in model).
  const BodyModel& model = BuiltinBodyModel();
  const BodyEvaluation first = EvaluateBody(model, m.poses.row(0).transpose(), Eigen::VectorXd(),
                                            m.trans.row(0).transpose());
  for (int i = 0; i < m.num_frames(); i += 10) {
    const BodyEvaluation e = EvaluateBody(model, m.poses.row(i).transpose(), Eigen::VectorXd(),
                                          m.trans.row(i).transpose());
    for (int ankle : {kLeftAnkle, kRightAnkle}) {
      EXPECT_LT((e.joints.row(ankle) - first.joints.row(ankle)).norm(), 1e-6) << "frame " << i;
    }
  }
}

// kneel: knees 7 cm above the floor, thighs about vertical, knee flexion ≈ 105°, held from the
// first frame; arms_overhead: both wrists above the head throughout.
TEST(BuiltinMotionsTest, KneelAndArmsOverheadAreHeldPostures) {
  const BodyModel& model = BuiltinBodyModel();
  const Motion kneel = MakeBuiltinMotion("kneel", 30.0, BuiltinMotionCycle("kneel"));
  for (int i = 0; i < kneel.num_frames(); i += 5) {
    const BodyEvaluation e = EvaluateBody(model, kneel.poses.row(i).transpose(), Eigen::VectorXd(),
                                          kneel.trans.row(i).transpose());
    for (int k = 0; k < 2; ++k) {
      const int knee = k == 0 ? kLeftKnee : kRightKnee, hip = k == 0 ? kLeftHip : kRightHip;
      EXPECT_NEAR(e.joints(knee, 1), 0.07, 0.01) << "frame " << i;
      EXPECT_NEAR(AngleOf(kneel, i, knee).angle / kDeg, 105.0, 3.0) << "frame " << i;
      const Eigen::Vector3d thigh = (e.joints.row(knee) - e.joints.row(hip)).transpose();
      EXPECT_GT(-thigh.normalized().y(), std::cos(15.0 * kDeg)) << "thigh about vertical, frame " << i;
    }
  }
  const Motion arms = MakeBuiltinMotion("arms_overhead", 30.0, BuiltinMotionCycle("arms_overhead"));
  for (int i = 0; i < arms.num_frames(); i += 5) {
    const BodyEvaluation e = EvaluateBody(model, arms.poses.row(i).transpose(), Eigen::VectorXd(),
                                          arms.trans.row(i).transpose());
    EXPECT_GT(e.joints(kLeftWrist, 1), e.joints(kHead, 1) + 0.1) << "frame " << i;
    EXPECT_GT(e.joints(kRightWrist, 1), e.joints(kHead, 1) + 0.1) << "frame " << i;
  }
}

}  // namespace
}  // namespace vipcap
