#include "datasets/mocap/retarget.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <functional>
#include <random>

#include "body/builtin_model.h"
#include "core/error.h"
#include "core/rotation.h"
#include "test_util.h"

namespace vipcap {
namespace {

using ::vipcap::testing::TempDir;
using ::vipcap::testing::WriteFileBytes;

constexpr double kPi = 3.14159265358979323846;
constexpr double kDeg = kPi / 180.0;

Eigen::Matrix3d Rx(double a) { return Eigen::AngleAxisd(a, Eigen::Vector3d::UnitX()).toRotationMatrix(); }
Eigen::Matrix3d Ry(double a) { return Eigen::AngleAxisd(a, Eigen::Vector3d::UnitY()).toRotationMatrix(); }
Eigen::Matrix3d Rz(double a) { return Eigen::AngleAxisd(a, Eigen::Vector3d::UnitZ()).toRotationMatrix(); }

double Angle(const Eigen::Matrix3d& a, const Eigen::Matrix3d& b) {
  return LogSO3(Eigen::Matrix3d(a.transpose() * b)).norm();
}
double AngleBetweenVectors(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return std::atan2(a.cross(b).norm(), a.dot(b));
}
Eigen::Matrix3d PoseRotation(const Motion& m, int frame, int joint) {
  return ExpSO3(Eigen::Vector3d(m.poses.block<1, 3>(frame, 3 * joint).transpose()));
}

// One frame of a synthetic BVH on SMPL's tree: root position (file units) and every joint's
// BVH-local rotation.
struct SyntheticFrame {
  Eigen::Vector3d root = Eigen::Vector3d::Zero();
  std::array<Eigen::Matrix3d, kSmplNumJoints> local;
  SyntheticFrame() {
    for (auto& r : local) r.setIdentity();
  }
};

// Writes a BVH whose joints are SMPL's (names `names`), with rest offsets `offsets` (row j =
// joint j relative to its SMPL parent, row 0 = root offset), root channels
// "Xposition Yposition Zposition Zrotation Yrotation Xrotation" and "Zrotation Yrotation
// Xrotation" elsewhere, joints declared depth first.
std::string SmplTreeBvh(const RowMatrixX3d& offsets, const std::array<std::string, kSmplNumJoints>& names,
                        const std::vector<SyntheticFrame>& frames) {
  std::vector<std::vector<int>> children(kSmplNumJoints);
  for (int j = 1; j < kSmplNumJoints; ++j) children[SmplParents()[j]].push_back(j);
  std::string text = "HIERARCHY\n";
  std::vector<int> order;
  std::function<void(int, int)> write = [&](int j, int depth) {
    const std::string pad(2 * depth, ' ');
    order.push_back(j);
    text += pad + (j == 0 ? "ROOT " : "JOINT ") + names[j] + "\n" + pad + "{\n";
    char offset[128];
    std::snprintf(offset, sizeof offset, "  OFFSET %.17g %.17g %.17g\n", offsets(j, 0), offsets(j, 1),
                  offsets(j, 2));
    text += pad + offset;
    text += pad + (j == 0 ? "  CHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation\n"
                          : "  CHANNELS 3 Zrotation Yrotation Xrotation\n");
    for (int c : children[j]) write(c, depth + 1);
    if (children[j].empty()) {  // SMPL's leaf directions: head up, toes forward, hands along the arm
      Eigen::Vector3d end(0.0, 0.0, 5.0);
      if (j == kHead) end = Eigen::Vector3d(0.0, 10.0, 0.0);
      if (j == kLeftHand || j == kRightHand) end = offsets.row(j).transpose();
      std::snprintf(offset, sizeof offset, "    OFFSET %.17g %.17g %.17g\n", end.x(), end.y(), end.z());
      text += pad + "  End Site\n" + pad + "  {\n" + pad + offset + pad + "  }\n";
    }
    text += pad + "}\n";
  };
  write(0, 0);
  text += StrCat("MOTION\nFrames: ", frames.size(), "\nFrame Time: 0.01\n");
  char buf[64];
  for (const SyntheticFrame& f : frames) {
    std::string row;
    for (int j : order) {
      if (j == 0) {
        for (int c = 0; c < 3; ++c) {
          std::snprintf(buf, sizeof buf, "%.17g ", f.root[c]);
          row += buf;
        }
      }
      const Eigen::Vector3d zyx = f.local[j].eulerAngles(2, 1, 0) / kDeg;  // R = Rz Ry Rx
      for (int c = 0; c < 3; ++c) {
        std::snprintf(buf, sizeof buf, "%.17g ", zyx[c]);
        row += buf;
      }
    }
    text += row + "\n";
  }
  return text;
}

RowMatrixX3d OffsetsOf(const RowMatrixX3d& joints) {
  RowMatrixX3d offsets = joints;
  for (int j = 1; j < kSmplNumJoints; ++j) offsets.row(j) = joints.row(j) - joints.row(SmplParents()[j]);
  return offsets;
}

BvhJointMap IdentityMap() {
  BvhJointMap map;
  for (int s = 0; s < kSmplNumJoints; ++s) map[s] = SmplJointNames()[s];
  return map;
}

// The target: the built-in rest joints with the arms made exactly straight along ±x, so that
// the hand-derived expectations below are exact.
RowMatrixX3d StraightArmTarget() {
  RowMatrixX3d j = BuiltinDesignJoints();
  for (int s : {kLeftElbow, kLeftWrist, kLeftHand}) j.block<1, 2>(s, 1) = j.block<1, 2>(kLeftShoulder, 1);
  for (int s : {kRightElbow, kRightWrist, kRightHand}) j.block<1, 2>(s, 1) = j.block<1, 2>(kRightShoulder, 1);
  return j;
}

constexpr double kUnit = 0.01;  // synthetic files are in centimetres

RetargetOptions SyntheticOptions(const RowMatrixX3d& target) {
  RetargetOptions o;
  o.target_rest_joints = target;
  o.joint_map = IdentityMap();
  o.metres_per_unit = kUnit;
  return o;
}

BvhMotion WriteAndRead(const TempDir& dir, const std::string& name, const std::string& text) {
  WriteFileBytes(dir.File(name), text);
  return ReadBvh(dir.File(name));
}

TEST(RetargetTest, TPoseBvhGivesZeroPoseAndTheRootMotion) {
  TempDir dir;
  const RowMatrixX3d target = BuiltinDesignJoints();
  // Same skeleton as the target (in cm); the root moves and turns, nothing else.
  std::mt19937 rng(3);
  std::normal_distribution<double> n(0.0, 1.0);
  std::vector<SyntheticFrame> frames(5);
  for (SyntheticFrame& f : frames) {
    f.root = Eigen::Vector3d(n(rng), 95.0 + n(rng), 30.0 * n(rng));
    f.local[0] = ExpSO3(Eigen::Vector3d(0.8 * n(rng), 0.8 * n(rng), 0.8 * n(rng)));
  }
  RowMatrixX3d offsets = OffsetsOf(target) / kUnit;
  offsets.row(0).setZero();
  const BvhMotion bvh = WriteAndRead(dir, "tpose.bvh", SmplTreeBvh(offsets, SmplJointNames(), frames));

  // The map comes through a JSON file (the user-facing route).
  WriteJointMap(dir.File("map.json"), IdentityMap());
  RetargetOptions options = SyntheticOptions(target);
  options.joint_map = ReadJointMap(dir.File("map.json"));
  RetargetInfo info;
  const Motion m = RetargetBvh(bvh, options, &info);
  EXPECT_LT((info.smpl_from_bvh - Eigen::Matrix3d::Identity()).norm(), 1e-12);
  EXPECT_NEAR(info.translation_scale, 1.0, 1e-9);
  ASSERT_EQ(m.num_frames(), 5);
  EXPECT_DOUBLE_EQ(m.fps, 100.0);
  for (int t = 0; t < m.num_frames(); ++t) {
    EXPECT_LT(Angle(PoseRotation(m, t, 0), frames[t].local[0]), 1e-9);
    EXPECT_LT((m.poses.block<1, 69>(t, 3).norm()), 1e-9) << "frame " << t;
    const Eigen::Vector3d want = kUnit * frames[t].root - target.row(kPelvis).transpose();
    EXPECT_LT((m.trans.row(t).transpose() - want).norm(), 1e-9);
  }
}

// A skeleton whose spine is straight (CMU's is): its rest pose is an upright posture like
// SMPL's, so the trunk's rest alignment is one rotation and the trunk's pose at the BVH rest is
// zero; a spine bend in the BVH lands on the SMPL spine joint that carries it. (Aligning bone by
// bone would have bent SMPL's zig-zag rest spine into the straight line: spine2 −25°, spine3
// +40°, neck −53°, head +38° on CMU subject 131.)
TEST(RetargetTest, StraightSpineRestGivesTheTrunksZeroPose) {
  TempDir dir;
  const RowMatrixX3d target = BuiltinDesignJoints();
  RowMatrixX3d offsets = OffsetsOf(target) / kUnit;
  offsets.row(0).setZero();
  for (int s : {kSpine1, kSpine2, kSpine3, kNeck, kHead}) {  // straight up, same lengths
    offsets.row(s) = Eigen::RowVector3d(0.0, offsets.row(s).norm(), 0.0);
  }
  std::vector<SyntheticFrame> frames(2);
  frames[0].root = frames[1].root = Eigen::Vector3d(0.0, 95.0, 0.0);
  frames[1].local[kSpine2] = Rx(0.3);  // the BVH's spine2 bends forward in frame 1
  const BvhMotion bvh = WriteAndRead(dir, "straight.bvh", SmplTreeBvh(offsets, SmplJointNames(), frames));
  RetargetInfo info;
  const Motion m = RetargetBvh(bvh, SyntheticOptions(target), &info);
  for (int s : {kSpine1, kSpine2, kSpine3, kNeck, kHead}) {
    EXPECT_LT(Angle(info.rest_alignment[s], info.rest_alignment[kPelvis]), 1e-12) << SmplJointNames()[s];
    EXPECT_LT(Angle(PoseRotation(m, 0, s), Eigen::Matrix3d::Identity()), 1e-9) << SmplJointNames()[s];
  }
  // The root carries the trunk's alignment: SMPL's pelvis → head line turned onto the BVH's
  // vertical (the built-in rest trunk leans by under 1°).
  EXPECT_LT(Angle(PoseRotation(m, 0, kPelvis), info.rest_alignment[kPelvis]), 1e-9);
  EXPECT_LT(Angle(info.rest_alignment[kPelvis], Eigen::Matrix3d::Identity()), 2.0 * kDeg);
  EXPECT_LT(Angle(PoseRotation(m, 1, kSpine2), Rx(0.3)), 1e-9);
  for (int s : {kSpine1, kSpine3, kNeck, kHead}) {
    EXPECT_LT(Angle(PoseRotation(m, 1, s), Eigen::Matrix3d::Identity()), 1e-9) << SmplJointNames()[s];
  }
}

TEST(RetargetTest, ZUpBvhIsDetectedAndConverted) {
  // The same T-pose skeleton in a z-up, −y-facing world: bvh_from_smpl maps SMPL's
  // (left, up, forward) = (x, y, z) to (x, z, −y).
  TempDir dir;
  const RowMatrixX3d target = BuiltinDesignJoints();
  Eigen::Matrix3d bvh_from_smpl;
  bvh_from_smpl << 1, 0, 0, 0, 0, -1, 0, 1, 0;
  std::vector<SyntheticFrame> smpl_frames(3), bvh_frames(3);
  for (int t = 0; t < 3; ++t) {
    smpl_frames[t].root = Eigen::Vector3d(10.0 * t, 95.0, 40.0 * t);
    smpl_frames[t].local[0] = Ry(0.4 * t) * Rx(0.1);
    smpl_frames[t].local[kLeftKnee] = Rx(0.5 * t);
    bvh_frames[t].root = bvh_from_smpl * smpl_frames[t].root;
    bvh_frames[t].local = smpl_frames[t].local;
    bvh_frames[t].local[0] = bvh_from_smpl * smpl_frames[t].local[0] * bvh_from_smpl.transpose();
  }
  RowMatrixX3d offsets = (OffsetsOf(target) / kUnit) * bvh_from_smpl.transpose();
  offsets.row(0).setZero();
  const BvhMotion bvh = WriteAndRead(dir, "zup.bvh", SmplTreeBvh(offsets, SmplJointNames(), bvh_frames));
  RetargetInfo info;
  const Motion m = RetargetBvh(bvh, SyntheticOptions(target), &info);
  EXPECT_LT((info.smpl_from_bvh - bvh_from_smpl.transpose()).norm(), 1e-12);
  for (int t = 0; t < 3; ++t) {
    EXPECT_LT(Angle(PoseRotation(m, t, 0), smpl_frames[t].local[0]), 1e-9);
    EXPECT_LT(Angle(PoseRotation(m, t, kLeftKnee), Rx(0.5 * t)), 1e-9);
    const Eigen::Vector3d want = kUnit * smpl_frames[t].root - target.row(kPelvis).transpose();
    EXPECT_LT((m.trans.row(t).transpose() - want).norm(), 1e-9);
  }
}

TEST(RetargetTest, ElbowBendOnATPoseSkeletonGoesToTheSmplElbow) {
  TempDir dir;
  const RowMatrixX3d target = BuiltinDesignJoints();
  std::vector<SyntheticFrame> frames(2);
  frames[1].local[kLeftElbow] = Ry(-60.0 * kDeg);  // SMPL's left elbow flexion direction
  frames[1].local[kRightKnee] = Rx(45.0 * kDeg);
  RowMatrixX3d offsets = OffsetsOf(target) / kUnit;
  const BvhMotion bvh = WriteAndRead(dir, "elbow.bvh", SmplTreeBvh(offsets, SmplJointNames(), frames));
  const Motion m = RetargetBvh(bvh, SyntheticOptions(target));
  for (int s = 0; s < kSmplNumJoints; ++s) {
    EXPECT_LT(Angle(PoseRotation(m, 1, s), frames[1].local[s]), 1e-9) << SmplJointNames()[s];
  }
}

// The retargeting proper: a BVH whose rest pose has the arms hanging down. Raising the arm to
// horizontal in the BVH (Rz(+90°) at the left shoulder) is SMPL's T-pose, so SMPL's shoulder
// gets zero; bending the BVH elbow forward (Rx(−90°) in the arm-down frame) becomes, by
// A = Rz(−90°) (SMPL arm +x → BVH arm −y): Rz(90°) Rx(−90°) Rz(−90°) = Ry(−90°), SMPL's left
// elbow flexion. Mirrored on the right: Rz(−90°) Rx(−90°) Rz(90°) = Ry(+90°).
TEST(RetargetTest, ArmsDownRestPoseIsAlignedToSmplsTPose) {
  TempDir dir;
  const RowMatrixX3d target = StraightArmTarget();
  RowMatrixX3d offsets = OffsetsOf(target) / kUnit;
  for (int s : {kLeftElbow, kLeftWrist, kLeftHand}) offsets.row(s) = (Rz(-90 * kDeg) * offsets.row(s).transpose()).transpose();
  for (int s : {kRightElbow, kRightWrist, kRightHand}) offsets.row(s) = (Rz(90 * kDeg) * offsets.row(s).transpose()).transpose();
  std::vector<SyntheticFrame> frames(2);
  frames[1].local[kLeftShoulder] = Rz(90.0 * kDeg);
  frames[1].local[kLeftElbow] = Rx(-90.0 * kDeg);
  frames[1].local[kRightShoulder] = Rz(-90.0 * kDeg);
  frames[1].local[kRightElbow] = Rx(-90.0 * kDeg);
  const BvhMotion bvh = WriteAndRead(dir, "apose.bvh", SmplTreeBvh(offsets, SmplJointNames(), frames));
  RetargetInfo info;
  const Motion m = RetargetBvh(bvh, SyntheticOptions(target), &info);
  EXPECT_LT(Angle(info.rest_alignment[kLeftShoulder], Rz(-90.0 * kDeg)), 1e-9);
  // Frame 0 (the BVH rest): SMPL's arms hang down too.
  EXPECT_LT(Angle(PoseRotation(m, 0, kLeftShoulder), Rz(-90.0 * kDeg)), 1e-9);
  EXPECT_LT(Angle(PoseRotation(m, 0, kRightShoulder), Rz(90.0 * kDeg)), 1e-9);
  EXPECT_LT(Angle(PoseRotation(m, 0, kLeftElbow), Eigen::Matrix3d::Identity()), 1e-9);
  // Frame 1.
  EXPECT_LT(Angle(PoseRotation(m, 1, kLeftShoulder), Eigen::Matrix3d::Identity()), 1e-9);
  EXPECT_LT(Angle(PoseRotation(m, 1, kRightShoulder), Eigen::Matrix3d::Identity()), 1e-9);
  EXPECT_LT(Angle(PoseRotation(m, 1, kLeftElbow), Ry(-90.0 * kDeg)), 1e-9);
  EXPECT_LT(Angle(PoseRotation(m, 1, kRightElbow), Ry(90.0 * kDeg)), 1e-9);
  for (int s : {kLeftWrist, kLeftHand, kRightWrist, kRightHand, kSpine3, kLeftCollar}) {
    EXPECT_LT(Angle(PoseRotation(m, 1, s), Eigen::Matrix3d::Identity()), 1e-9) << SmplJointNames()[s];
  }
}

TEST(RetargetTest, UnmappedJointsKeepZeroRotation) {
  TempDir dir;
  const RowMatrixX3d target = BuiltinDesignJoints();
  std::vector<SyntheticFrame> frames(1);
  frames[0].local[kLeftWrist] = Rx(0.7);
  frames[0].local[kLeftHand] = Rx(0.3);
  const BvhMotion bvh =
      WriteAndRead(dir, "hand.bvh", SmplTreeBvh(OffsetsOf(target) / kUnit, SmplJointNames(), frames));
  RetargetOptions options = SyntheticOptions(target);
  options.joint_map[kLeftHand] = "";
  const Motion m = RetargetBvh(bvh, options);
  EXPECT_LT(Angle(PoseRotation(m, 0, kLeftWrist), Rx(0.7)), 1e-9);
  EXPECT_TRUE((m.poses.block<1, 3>(0, 3 * kLeftHand).isZero(1e-12))) << m.poses.block<1, 3>(0, 3 * kLeftHand);
}

TEST(RetargetTest, DefaultJointMapRecognisesNamingSchemes) {
  TempDir dir;
  const RowMatrixX3d offsets = OffsetsOf(BuiltinDesignJoints()) / kUnit;
  std::vector<SyntheticFrame> frames(1);
  // cgspeed names on SMPL's tree (without cgspeed's extra joints): the hand joint is optional.
  const std::array<std::string, kSmplNumJoints> cgspeed = {
      "Hips", "LeftUpLeg", "RightUpLeg", "LowerBack", "LeftLeg", "RightLeg", "Spine",
      "LeftFoot", "RightFoot", "Spine1", "LeftToeBase", "RightToeBase", "Neck", "LeftShoulder",
      "RightShoulder", "Head", "LeftArm", "RightArm", "LeftForeArm", "RightForeArm", "LeftHand",
      "RightHand", "LeftHandIndex1", "RightHandIndex1"};
  const BvhMotion a = WriteAndRead(dir, "cg.bvh", SmplTreeBvh(offsets, cgspeed, frames));
  const BvhJointMap map = DefaultJointMap(a);
  EXPECT_EQ(map[kLeftShoulder], "LeftArm");
  EXPECT_EQ(map[kLeftCollar], "LeftShoulder");
  EXPECT_EQ(map[kLeftHand], "LeftHandIndex1");
  // Mixamo names with their prefix.
  std::array<std::string, kSmplNumJoints> mixamo = {
      "Hips", "LeftUpLeg", "RightUpLeg", "Spine", "LeftLeg", "RightLeg", "Spine1",
      "LeftFoot", "RightFoot", "Spine2", "LeftToeBase", "RightToeBase", "Neck", "LeftShoulder",
      "RightShoulder", "Head", "LeftArm", "RightArm", "LeftForeArm", "RightForeArm", "LeftHand",
      "RightHand", "LeftHandMiddle1", "RightHandMiddle1"};
  for (std::string& n : mixamo) n = "mixamorig:" + n;
  const BvhMotion b = WriteAndRead(dir, "mx.bvh", SmplTreeBvh(offsets, mixamo, frames));
  const BvhJointMap mx = DefaultJointMap(b);
  for (int s = 0; s < kSmplNumJoints; ++s) EXPECT_EQ(mx[s], mixamo[s]);
  // SMPL's own names fit none of the presets.
  const BvhMotion c = WriteAndRead(dir, "smpl.bvh", SmplTreeBvh(offsets, SmplJointNames(), frames));
  try {
    DefaultJointMap(c);
    ADD_FAILURE() << "expected an error";
  } catch (const InputError& e) {
    const std::string msg = e.what();
    EXPECT_EQ(msg.rfind(dir.File("smpl.bvh") + ": no built-in joint map fits", 0), 0u) << msg;
    EXPECT_NE(msg.find("lacks Hips"), std::string::npos) << msg;
  }
}

TEST(RetargetTest, ErrorsNameTheFileAndTheJoint) {
  TempDir dir;
  const RowMatrixX3d target = BuiltinDesignJoints();
  std::vector<SyntheticFrame> frames(1);
  const BvhMotion bvh =
      WriteAndRead(dir, "s.bvh", SmplTreeBvh(OffsetsOf(target) / kUnit, SmplJointNames(), frames));
  RetargetOptions options = SyntheticOptions(target);
  options.joint_map[kLeftKnee] = "LeftKnee";
  try {
    RetargetBvh(bvh, options);
    ADD_FAILURE();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find(dir.File("s.bvh") + ": the joint map sends SMPL joint "
                                         "'left_knee' to BVH joint 'LeftKnee'"),
              std::string::npos)
        << e.what();
  }
  options = SyntheticOptions(target);
  options.joint_map[kPelvis] = "";
  EXPECT_THROW(RetargetBvh(bvh, options), InputError);
  options = SyntheticOptions(target);
  options.target_rest_joints.resize(23, 3);
  EXPECT_FALSE(options.Check());
  EXPECT_THROW(RetargetBvh(bvh, options), Error);

  // Joint map files.
  auto expect_map_error = [&](const std::string& json, const std::string& what) {
    const std::string path = dir.File("bad_map.json");
    WriteFileBytes(path, json);
    try {
      ReadJointMap(path);
      ADD_FAILURE() << json;
    } catch (const InputError& e) {
      const std::string msg = e.what();
      EXPECT_EQ(msg.rfind(path + ": ", 0), 0u) << msg;
      EXPECT_NE(msg.find(what), std::string::npos) << msg;
    }
  };
  expect_map_error("{\"pelvis\": \"Hips\", \"left_elbo\": \"LeftElbow\"}", "key 'left_elbo': not an SMPL joint");
  expect_map_error("{\"pelvis\": 3}", "key 'pelvis': value must be a BVH joint name");
  expect_map_error("{\"pelvis\": ", "invalid JSON");
  expect_map_error("[\"Hips\"]", "expected a JSON object");
}

// ---- Real CMU files ----

struct CmuRetarget {
  BvhMotion bvh;
  Motion motion;
  RetargetInfo info;
  RowMatrixX3d target;
};

CmuRetarget RetargetCmu(const std::string& path) {
  CmuRetarget r;
  r.bvh = ReadBvh(path);
  r.target = BuiltinDesignJoints();
  RetargetOptions options;
  options.target_rest_joints = r.target;
  r.motion = RetargetBvh(r.bvh, options, &r.info);
  return r;
}

TEST(RetargetCmuTest, AxesAndJointMap) {
  VIPCAP_REQUIRE_SHARED_DATA("cmu-mocap");
  const BvhMotion bvh = ReadBvh(shared_data + "/131_01.bvh");
  // The CMU files are y up with the body facing +z and its left at +x at rest (the toes point
  // +z: LeftToe's End Site is at +z of the ankle; LeftHip is at +x of Hips): SMPL's frame.
  const BvhPose rest = BvhForwardKinematics(bvh, kBvhRestPose);
  const int toe = bvh.FindJoint("LeftToe");
  const Eigen::Vector3d toe_dir = rest.end_site_in_world[toe] - rest.joint_in_world[bvh.FindJoint("LeftAnkle")];
  EXPECT_GT(toe_dir.z(), 3.0 * std::abs(toe_dir.x()));
  EXPECT_GT(rest.joint_in_world[bvh.FindJoint("LeftHip")].x(), 0.0);
  EXPECT_GT(rest.joint_in_world[bvh.FindJoint("Head")].y(), 5.0);
  const BvhJointMap map = DefaultJointMap(bvh);
  EXPECT_EQ(map, CmuAsfJointMap());
  EXPECT_EQ(map[kLeftWrist], "lhand");
  EXPECT_EQ(map[kNeck], "Neck");
  EXPECT_EQ(map[kLeftHand], "LFingers");
  RetargetOptions options;
  options.target_rest_joints = BuiltinDesignJoints();
  RetargetInfo info;
  RetargetBvh(bvh, options, &info);
  EXPECT_LT((info.smpl_from_bvh - Eigen::Matrix3d::Identity()).norm(), 1e-12);
  EXPECT_GT(info.bvh_leg_length, 0.7);
  EXPECT_LT(info.bvh_leg_length, 0.95);
}

// Every SMPL bone (joint → child, or → the next mapped joint where a BVH joint of zero length
// sits between) against its BVH counterpart. Where the BVH segment is carried rigidly by the
// mapped joint (its direction is constant in that joint's frame), retargeting reproduces it
// exactly. The others differ by (a) the rest-shape of multi-child joints, which no rotation
// can fit for every child (CMU's hip joints sit 21° off SMPL's pelvis → hip directions, its
// shoulders 19.5° off SMPL's spine3 → shoulder directions: constant offsets), and (b) the
// rotation of a BVH joint SMPL lacks (lowerback carries Hips → Chest, lowerneck carries
// Chest2 → Neck).
TEST(RetargetCmuTest, BoneDirectionsFollowTheBvh) {
  VIPCAP_REQUIRE_SHARED_DATA("cmu-mocap");
  for (const char* name : {"131_01.bvh", "131_02.bvh", "131_03.bvh"}) {
    SCOPED_TRACE(name);
    const CmuRetarget r = RetargetCmu(shared_data + "/" + name);
    const std::vector<RetargetBone> bones = RetargetBones(r.bvh, r.info.joint_map);
    ASSERT_GE(bones.size(), 20u);
    const size_t nb = bones.size();
    std::vector<double> bone_sum(nb, 0.0), bone_max(nb, 0.0), bone_min(nb, 1e9), drift(nb, 0.0);
    std::vector<Eigen::Vector3d> local0(nb);  // BVH bone in the bvh_from joint's frame, frame 0
    int frames = 0;
    for (int t = 0; t < r.motion.num_frames(); t += 3, ++frames) {
      const SkeletonPose smpl = PoseSkeleton(r.target, r.motion, t);
      const BvhPose bvh = BvhForwardKinematics(r.bvh, t);
      for (size_t b = 0; b < nb; ++b) {
        const Eigen::Vector3d d_smpl = (smpl.joint_in_world.row(bones[b].smpl_to) -
                                        smpl.joint_in_world.row(bones[b].smpl_from)).transpose();
        const Eigen::Vector3d d_world =
            bvh.joint_in_world[bones[b].bvh_to] - bvh.joint_in_world[bones[b].bvh_from];
        const Eigen::Vector3d d_local = bvh.world_from_joint[bones[b].bvh_from].transpose() * d_world;
        if (t == 0) local0[b] = d_local;
        drift[b] = std::max(drift[b], (d_local - local0[b]).norm());
        const double a = AngleBetweenVectors(d_smpl, r.info.smpl_from_bvh * d_world);
        bone_sum[b] += a;
        bone_max[b] = std::max(bone_max[b], a);
        bone_min[b] = std::min(bone_min[b], a);
      }
    }
    const auto trunk = [](int s) {
      return s == kPelvis || s == kSpine1 || s == kSpine2 || s == kSpine3 || s == kNeck || s == kHead;
    };
    std::array<int, kSmplNumJoints> bones_from{};  // bones per SMPL joint
    for (const RetargetBone& b : bones) ++bones_from[b.smpl_from];
    double total = 0.0, worst_mean = 0.0;  // over the limbs (not the trunk, see below)
    int rigid = 0, limbs = 0;
    std::string table;
    for (size_t b = 0; b < nb; ++b) {
      const double mean = bone_sum[b] / frames;
      if (!trunk(bones[b].smpl_from)) {
        total += mean;
        worst_mean = std::max(worst_mean, mean);
        ++limbs;
      }
      const bool is_rigid = drift[b] < 1e-9 * local0[b].norm();
      if (is_rigid) {
        ++rigid;
        // A rigidly carried bone is followed exactly: with the joint's only bone the rest
        // alignment is exact, so the error is zero; with several, or along the trunk (one rest
        // alignment for the whole chain: the skeletons' different spine curvatures stay), it is
        // a constant offset.
        EXPECT_LT(bone_max[b] - bone_min[b], 1e-9) << SmplJointNames()[bones[b].smpl_from];
        if (bones_from[bones[b].smpl_from] == 1 && !trunk(bones[b].smpl_from)) {
          EXPECT_LT(bone_max[b], 1e-9) << SmplJointNames()[bones[b].smpl_from];
        }
      }
      table += StrCat("  ", SmplJointNames()[bones[b].smpl_from], "→", SmplJointNames()[bones[b].smpl_to],
                      " (", r.bvh.joints[bones[b].bvh_from].name, "→", r.bvh.joints[bones[b].bvh_to].name,
                      is_rigid ? ", rigid" : "", "): mean ", mean / kDeg, "°, max ", bone_max[b] / kDeg, "°\n");
    }
    const double mean_all = total / limbs;
    std::printf("[ %s ] %zu bones (%d carried rigidly): limbs' direction error mean %.2f°, worst "
                "limb bone mean %.2f°\n%s", name, nb, rigid, mean_all / kDeg, worst_mean / kDeg, table.c_str());
    EXPECT_GE(rigid, 20);
    EXPECT_LT(mean_all, 1e-6);  // the limbs' bones are all carried rigidly: followed exactly
    EXPECT_LT(worst_mean, 1e-6);
  }
}

TEST(RetargetCmuTest, WalkingTranslationIsPlausible) {
  VIPCAP_REQUIRE_SHARED_DATA("cmu-mocap");
  const CmuRetarget r = RetargetCmu(shared_data + "/131_01.bvh");
  // 131_01 walks forward (+z) from about 4.5 s to 6.0 s (frames 540–720).
  const int begin = 540, end = 720;
  const double dt = (end - begin) / r.motion.fps;
  const Eigen::Vector3d step = (r.motion.trans.row(end) - r.motion.trans.row(begin)).transpose();
  const double speed = std::hypot(step.x(), step.z()) / dt;
  std::vector<double> pelvis_above_feet;
  double facing = 0.0;
  for (int t = begin; t <= end; ++t) {
    const SkeletonPose sk = PoseSkeleton(r.target, r.motion, t);
    double feet = 1e9;
    for (int s : {kLeftAnkle, kRightAnkle, kLeftFoot, kRightFoot}) feet = std::min(feet, sk.joint_in_world(s, 1));
    pelvis_above_feet.push_back(sk.joint_in_world(kPelvis, 1) - feet);
    facing += (sk.world_from_joint[kPelvis] * Eigen::Vector3d::UnitZ()).dot(Eigen::Vector3d(step.x(), 0, step.z()).normalized());
  }
  facing /= end - begin + 1;
  std::nth_element(pelvis_above_feet.begin(), pelvis_above_feet.begin() + pelvis_above_feet.size() / 2,
                   pelvis_above_feet.end());
  const double median_height = pelvis_above_feet[pelvis_above_feet.size() / 2];
  std::printf("[ 131_01 walk ] speed %.2f m/s, pelvis %.3f m above the lowest foot joint, "
              "facing·direction %.2f, translation scale %.3f (legs: BVH %.3f m, target %.3f m)\n",
              speed, median_height, facing, r.info.translation_scale, r.info.bvh_leg_length,
              r.info.target_leg_length);
  EXPECT_GT(speed, 0.8);
  EXPECT_LT(speed, 1.8);
  EXPECT_GT(step.z(), 0.0);
  EXPECT_GT(median_height, 0.75);
  EXPECT_LT(median_height, 1.0);
  EXPECT_GT(facing, 0.9);  // the body faces where it walks
  // Standing at frame 0: the lowest foot joint is near the floor (y = 0 in the CMU world,
  // scaled with the legs): the ankle/toe joints sit a few cm above the sole.
  const SkeletonPose sk0 = PoseSkeleton(r.target, r.motion, 0);
  double lowest = 1e9;
  for (int s = 0; s < kSmplNumJoints; ++s) lowest = std::min(lowest, sk0.joint_in_world(s, 1));
  EXPECT_GT(lowest, -0.05);
  EXPECT_LT(lowest, 0.15);
}

}  // namespace
}  // namespace vipcap
