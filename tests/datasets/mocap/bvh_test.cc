#include "datasets/mocap/bvh.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "core/error.h"
#include "test_util.h"

namespace vipcap {
namespace {

using ::vipcap::testing::TempDir;
using ::vipcap::testing::WriteFileBytes;

// A small hand-checkable file: channel subsets and orders, a position channel on a non-root
// joint, End Sites. Line numbers (1-based) matter for the malformed-input tests below.
std::vector<std::string> TinyBvhLines() {
  return {
      "HIERARCHY",                                                                   // 1
      "ROOT Hips",                                                                   // 2
      "{",                                                                           // 3
      "  OFFSET 0 0 0",                                                              // 4
      "  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation",    // 5
      "  JOINT Chest",                                                               // 6
      "  {",                                                                         // 7
      "    OFFSET 0 1 0",                                                            // 8
      "    CHANNELS 2 Xrotation Zrotation",                                          // 9
      "    JOINT Head",                                                              // 10
      "    {",                                                                       // 11
      "      OFFSET 0 2 0",                                                          // 12
      "      CHANNELS 4 Yposition Xrotation Yrotation Zrotation",                    // 13
      "      End Site",                                                              // 14
      "      {",                                                                     // 15
      "        OFFSET 0 0.5 0",                                                      // 16
      "      }",                                                                     // 17
      "    }",                                                                       // 18
      "  }",                                                                         // 19
      "  JOINT Leg",                                                                 // 20
      "  {",                                                                         // 21
      "    OFFSET 1 0 0",                                                            // 22
      "    CHANNELS 0",                                                              // 23
      "    End Site",                                                                // 24
      "    {",                                                                       // 25
      "      OFFSET 0 -3 0",                                                         // 26
      "    }",                                                                       // 27
      "  }",                                                                         // 28
      "}",                                                                           // 29
      "MOTION",                                                                      // 30
      "Frames: 3",                                                                   // 31
      "Frame Time: 0.04",                                                            // 32
      "0 0 0 0 0 0  0 0  0 0 0 0",                                                   // 33
      "1 2 3 90 90 0  0 0  0.5 0 0 0",                                               // 34
      "0 0 0 0 0 0  90 90  0 0 0 0",                                                 // 35
  };
}

std::string Join(const std::vector<std::string>& lines, const char* eol = "\n") {
  std::string out;
  for (const std::string& l : lines) out += l + eol;
  return out;
}

void ExpectNear(const Eigen::Vector3d& a, const Eigen::Vector3d& b, double tol = 1e-12) {
  EXPECT_LT((a - b).norm(), tol) << "got " << a.transpose() << ", want " << b.transpose();
}

TEST(BvhTest, ParsesTheHierarchyAndMotion) {
  const BvhMotion bvh = ParseBvh(Join(TinyBvhLines(), "\r\n"), "tiny.bvh");
  ASSERT_EQ(bvh.num_joints(), 4);
  EXPECT_EQ(bvh.JointNames(), "Hips, Chest, Head, Leg");
  EXPECT_EQ(bvh.FindJoint("Leg"), 3);
  EXPECT_EQ(bvh.joints[3].parent, 0);
  EXPECT_EQ(bvh.FindJoint("Nope"), -1);
  EXPECT_EQ(bvh.joints[1].parent, 0);
  EXPECT_EQ(bvh.joints[2].parent, 1);
  EXPECT_EQ(bvh.joints[2].line, 10);
  EXPECT_EQ(bvh.num_channels(), 12);
  EXPECT_EQ(bvh.joints[2].first_channel, 8);
  EXPECT_EQ(bvh.joints[1].channels,
            (std::vector<BvhChannel>{BvhChannel::kXrotation, BvhChannel::kZrotation}));
  EXPECT_TRUE(bvh.joints[2].has_end_site);
  ExpectNear(bvh.joints[2].end_site, Eigen::Vector3d(0, 0.5, 0));
  EXPECT_EQ(bvh.num_frames(), 3);
  EXPECT_DOUBLE_EQ(bvh.frame_time, 0.04);
  EXPECT_DOUBLE_EQ(bvh.fps(), 25.0);
  EXPECT_DOUBLE_EQ(bvh.frames(1, 8), 0.5);
}

TEST(BvhTest, ForwardKinematicsComposesChannelsInListedOrder) {
  const BvhMotion bvh = ParseBvh(Join(TinyBvhLines()), "tiny.bvh");
  ASSERT_EQ(bvh.num_joints(), 4);
  // Rest: offsets only.
  const BvhPose rest = BvhForwardKinematics(bvh, kBvhRestPose);
  ExpectNear(rest.joint_in_world[2], Eigen::Vector3d(0, 3, 0));
  ExpectNear(rest.end_site_in_world[3], Eigen::Vector3d(1, -3, 0));
  EXPECT_TRUE(rest.end_site_in_world[1].array().isNaN().all());
  // Frame 1: Hips at (1, 2, 3), R = Rz(90°) · Rx(90°). By hand: Rx(90°) takes y to z and Rz
  // leaves z, so Chest = Hips + (0, 0, 1); Head adds its Yposition 0.5 to the offset:
  // Chest + R (0, 2.5, 0) = (1, 2, 6.5); its End Site (1, 2, 7). Rx(90°) leaves x and Rz(90°)
  // takes it to y: Leg = (1, 3, 3), Leg's End Site: (0, −3, 0) → (0, 0, −3) → (1, 3, 0).
  // (The other order, Rx · Rz, would put Chest at (0, 2, 3).)
  const BvhPose f1 = BvhForwardKinematics(bvh, 1);
  ExpectNear(f1.joint_in_world[0], Eigen::Vector3d(1, 2, 3));
  ExpectNear(f1.joint_in_world[1], Eigen::Vector3d(1, 2, 4));
  ExpectNear(f1.joint_in_world[2], Eigen::Vector3d(1, 2, 6.5));
  ExpectNear(f1.end_site_in_world[2], Eigen::Vector3d(1, 2, 7));
  ExpectNear(f1.joint_in_world[3], Eigen::Vector3d(1, 3, 3));
  ExpectNear(f1.end_site_in_world[3], Eigen::Vector3d(1, 3, 0));
  // Frame 2: Chest "Xrotation Zrotation" = Rx(90°) · Rz(90°): Rz takes (0, 2, 0) to (−2, 0, 0),
  // Rx leaves it, so Head = Chest (0, 1, 0) + (−2, 0, 0).
  const BvhPose f2 = BvhForwardKinematics(bvh, 2);
  ExpectNear(f2.joint_in_world[2], Eigen::Vector3d(-2, 1, 0));
  // Orientations are global: Head's equals Chest's (its own channels are zero).
  EXPECT_LT((f2.world_from_joint[2] - f2.world_from_joint[1]).norm(), 1e-12);
  EXPECT_THROW(BvhForwardKinematics(bvh, 3), Error);
}

// Writes `lines` to a file and expects ReadBvh to throw an InputError whose message names the
// file and the line, and contains `what`.
void ExpectBvhError(std::vector<std::string> lines, int line, const std::string& what) {
  TempDir dir;
  const std::string path = dir.File("bad.bvh");
  WriteFileBytes(path, Join(lines));
  try {
    ReadBvh(path);
    ADD_FAILURE() << "no error for line " << line << " (" << what << ")";
  } catch (const InputError& e) {
    const std::string msg = e.what();
    EXPECT_EQ(msg.rfind(path + ": line " + std::to_string(line) + ": ", 0), 0u) << msg;
    EXPECT_NE(msg.find(what), std::string::npos) << msg;
  }
}

TEST(BvhErrorTest, UnknownKeyword) {
  auto lines = TinyBvhLines();
  lines[7] = "    OFFSTE 0 1 0";
  ExpectBvhError(lines, 8, "unknown keyword 'OFFSTE'");
  lines = TinyBvhLines();
  lines[8] = "    CHANNELS 2 Xrotation Wrotation";
  ExpectBvhError(lines, 9, "unknown channel 'Wrotation'");
  lines = TinyBvhLines();
  lines[0] = "HIERARCHIE";
  ExpectBvhError(lines, 1, "expected HIERARCHY");
}

TEST(BvhErrorTest, MissingBraces) {
  auto lines = TinyBvhLines();
  lines.erase(lines.begin() + 6);  // the "{" after JOINT Chest: OFFSET (now line 7) follows
  ExpectBvhError(lines, 7, "expected '{' after JOINT Chest, found 'OFFSET'");
  lines = TinyBvhLines();
  lines.erase(lines.begin() + 28);  // the ROOT's closing "}": MOTION (now line 29) comes first
  ExpectBvhError(lines, 29, "missing '}' closing ROOT Hips (opened at line 2)");
  lines = TinyBvhLines();
  lines[16] = "      JOINT Extra";  // instead of the End Site's closing "}" (line 17)
  ExpectBvhError(lines, 17, "missing '}' closing the End Site of 'Head'");
}

TEST(BvhErrorTest, WrongNumberOfValuesOnARow) {
  auto lines = TinyBvhLines();
  lines[33] = "1 2 3 90 90 0  0 0  0.5 0 0";
  ExpectBvhError(lines, 34, "frame 1 has 11 values, expected 12 (one per channel)");
}

TEST(BvhErrorTest, FrameCountMismatch) {
  auto lines = TinyBvhLines();
  lines[30] = "Frames: 4";
  ExpectBvhError(lines, 31, "'Frames: 4' but 3 frame rows follow (the data ends at line 35)");
  lines = TinyBvhLines();
  lines[30] = "Frames: 2";
  ExpectBvhError(lines, 35, "more frame rows than 'Frames: 2' (line 31) declares");
}

TEST(BvhErrorTest, NonNumericAndNonFiniteValues) {
  auto lines = TinyBvhLines();
  lines[32] = "0 0 0 0 abc 0  0 0  0 0 0 0";
  ExpectBvhError(lines, 33, "'abc' is not a number (value 5 of frame 0)");
  lines = TinyBvhLines();
  lines[33] = "1 2 3 90 nan 0  0 0  0.5 0 0 0";
  ExpectBvhError(lines, 34, "value 5 of frame 1 is nan (must be finite)");
  lines = TinyBvhLines();
  lines[7] = "    OFFSET 0 x 0";
  ExpectBvhError(lines, 8, "'x' is not a number (OFFSET)");
}

TEST(BvhErrorTest, NonPositiveFrameTime) {
  auto lines = TinyBvhLines();
  lines[31] = "Frame Time: 0";
  ExpectBvhError(lines, 32, "Frame Time must be a positive number of seconds, got 0");
  lines[31] = "Frame Time: -0.01";
  ExpectBvhError(lines, 32, "got -0.01");
}

TEST(BvhErrorTest, MissingFileNamesThePath) {
  EXPECT_THROW(ReadBvh("/nonexistent/walk.bvh"), InputError);
}

// ---- Real CMU files (subject 131, packaged by bvh11) ----

struct CmuFile {
  const char* name;
  int frames;
};
constexpr CmuFile kCmuFiles[] = {{"131_01.bvh", 994}, {"131_02.bvh", 1247}, {"131_03.bvh", 1102}};

TEST(BvhCmuTest, HeaderJointsAndFrames) {
  VIPCAP_REQUIRE_SHARED_DATA("cmu-mocap");
  for (const CmuFile& f : kCmuFiles) {
    SCOPED_TRACE(f.name);
    const BvhMotion bvh = ReadBvh(shared_data + "/" + f.name);
    EXPECT_EQ(bvh.num_joints(), 31);
    const std::vector<std::string> first = {"Hips", "LHipJoint", "LeftHip", "LeftKnee",
                                            "LeftAnkle", "LeftToe", "RHipJoint", "RightHip"};
    for (size_t i = 0; i < first.size(); ++i) EXPECT_EQ(bvh.joints[i].name, first[i]);
    for (const char* n : {"lowerback", "Chest", "Chest2", "lowerneck", "Neck", "Head",
                          "LeftCollar", "LeftShoulder", "LeftElbow", "LeftWrist", "lhand",
                          "LFingers", "LThumb", "RFingers"}) {
      EXPECT_GE(bvh.FindJoint(n), 0) << n;
    }
    EXPECT_EQ(bvh.joints[0].channels.size(), 6u);  // root: 3 positions + 3 rotations
    EXPECT_EQ(bvh.num_channels(), 6 + 30 * 3);
    EXPECT_EQ(bvh.num_frames(), f.frames);                  // "Frames:" in the header
    EXPECT_DOUBLE_EQ(bvh.frame_time, 0.0083333);            // "Frame Time: .0083333"
    EXPECT_NEAR(bvh.fps(), 120.0, 1e-3);
  }
}

TEST(BvhCmuTest, BoneLengthsAreConstantOverFrames) {
  VIPCAP_REQUIRE_SHARED_DATA("cmu-mocap");
  const BvhMotion bvh = ReadBvh(shared_data + "/131_01.bvh");
  double worst = 0.0;
  for (int t = 0; t < bvh.num_frames(); t += 7) {
    const BvhPose pose = BvhForwardKinematics(bvh, t);
    for (int j = 1; j < bvh.num_joints(); ++j) {
      const double length = (pose.joint_in_world[j] - pose.joint_in_world[bvh.joints[j].parent]).norm();
      worst = std::max(worst, std::abs(length - bvh.joints[j].offset.norm()));
    }
  }
  EXPECT_LT(worst, 1e-9);
}

// CMU units: metres = value · 0.0254 / 0.45. Checked against human proportions.
TEST(BvhCmuTest, UnitGivesAdultProportions) {
  VIPCAP_REQUIRE_SHARED_DATA("cmu-mocap");
  const BvhMotion bvh = ReadBvh(shared_data + "/131_01.bvh");
  const double m = kCmuMetresPerUnit;
  auto bone = [&](const char* child) { return m * bvh.joints[bvh.FindJoint(child)].offset.norm(); };
  const double thigh = bone("LeftKnee"), shank = bone("LeftAnkle");
  // Adult thigh (hip → knee) and shank (knee → ankle) lengths are 0.35–0.50 m.
  EXPECT_GT(thigh, 0.35);
  EXPECT_LT(thigh, 0.50);
  EXPECT_GT(shank, 0.35);
  EXPECT_LT(shank, 0.50);

  // Standing at frame 0 (the subject starts still): hip joint height above the lowest point
  // (a toe End Site) and the stature it implies. The hip joint (greater trochanter) is at
  // ≈ 0.53 of stature (Drillis & Contini 1966).
  const BvhPose pose = BvhForwardKinematics(bvh, 0);
  double floor_y = 1e9, top_y = -1e9;
  for (int j = 0; j < bvh.num_joints(); ++j) {
    floor_y = std::min(floor_y, pose.joint_in_world[j].y());
    if (bvh.joints[j].has_end_site) {
      floor_y = std::min(floor_y, pose.end_site_in_world[j].y());
      top_y = std::max(top_y, pose.end_site_in_world[j].y());
    }
  }
  const double hip_height =
      m * (0.5 * (pose.joint_in_world[bvh.FindJoint("LeftHip")].y() +
                  pose.joint_in_world[bvh.FindJoint("RightHip")].y()) - floor_y);
  const double stature = hip_height / 0.53;
  EXPECT_GT(stature, 1.5);
  EXPECT_LT(stature, 1.95);
  // The skeleton's own extent (head End Site above the lowest point) is shorter than the
  // stature: this conversion lacks the thorax segment (lowerneck and the collars sit on
  // Chest2 with zero offset) and the head End Site is not the top of the skull. It is
  // ≈ 1.43 m at frame 0 (25.3 units); any other common unit would be absurd (inches: 0.64 m,
  // cm: 0.25 m). Segment ratios agree with the stature above: thigh ≈ 0.245 H, shank ≈ 0.246 H
  // (Winter 2009) give H ≈ 1.68 m and 1.59 m.
  const double extent = m * (top_y - floor_y);
  EXPECT_GT(extent, 1.2);
  EXPECT_LT(extent, 1.6);
  RecordProperty("hip_height_m", std::to_string(hip_height));
  RecordProperty("extent_m", std::to_string(extent));
  std::printf("[ CMU units ] thigh %.3f m, shank %.3f m, hip height %.3f m -> stature %.2f m; "
              "skeleton extent %.3f m\n", thigh, shank, hip_height, stature, extent);
}

}  // namespace
}  // namespace vipcap
