// Surface keypoints on the built-in model: where each rule lands (the nose forward of the head
// joint on the midline, the eyes above it on their own side, the ears at the sides, the heels
// behind the ankles, the small toes forward and outward of the foot joints), names that are no
// surface keypoint, fallbacks, the dominant joint and the shaped rest vertex; SMPL's left/right
// joint pairs.
#include <gtest/gtest.h>

#include <string>
#include <vector>

#include "body/builtin_model.h"
#include "body/surface_keypoints.h"
#include "core/error.h"
#include "toy_model.h"

namespace vipcap {
namespace {

Eigen::Vector3d Rest(const BodyModel& m, int v) { return m.data().v_template.row(v).transpose(); }
Eigen::Vector3d Joint(const BodyModel& m, int j) { return m.joint_template().row(j).transpose(); }

TEST(SurfaceKeypoints, LandWhereTheRulesSay) {
  const BodyModel& m = BuiltinBodyModel();
  const Eigen::Vector3d head = Joint(m, kHead);
  const int nose = SurfaceKeypointVertex(m, "Nose");
  ASSERT_GE(nose, 0);
  EXPECT_EQ(DominantJoint(m, nose), kHead);
  EXPECT_GT(Rest(m, nose).z(), head.z() + 0.05);  // in front of the head joint (m)
  EXPECT_GT(Rest(m, nose).y(), head.y());
  EXPECT_LT(std::abs(Rest(m, nose).x()), 0.02);    // on the midline
  for (const std::string side : {"L", "R"}) {
    const double s = side == "L" ? 1.0 : -1.0;     // the body's left is +x
    const int eye = SurfaceKeypointVertex(m, side + "Eye");
    const int ear = SurfaceKeypointVertex(m, side + "Ear");
    const int heel = SurfaceKeypointVertex(m, side + "Heel");
    const int toe = SurfaceKeypointVertex(m, side + "SmallToe");
    ASSERT_TRUE(eye >= 0 && ear >= 0 && heel >= 0 && toe >= 0) << side;
    EXPECT_GT(s * Rest(m, eye).x(), 0.01) << side;
    EXPECT_GT(Rest(m, eye).y(), Rest(m, nose).y()) << side;  // eyes above the nose
    EXPECT_GT(s * Rest(m, ear).x(), s * Rest(m, eye).x()) << side;  // ears further out
    EXPECT_LT(Rest(m, ear).z(), Rest(m, eye).z()) << side;          // and further back
    const int ankle = s > 0 ? kLeftAnkle : kRightAnkle;
    const int foot = s > 0 ? kLeftFoot : kRightFoot;
    EXPECT_EQ(DominantJoint(m, heel), ankle);
    EXPECT_LT(Rest(m, heel).z(), Joint(m, ankle).z());  // behind the ankle
    EXPECT_LT(Rest(m, heel).y(), Joint(m, ankle).y());  // below it
    EXPECT_EQ(DominantJoint(m, toe), foot);
    EXPECT_GT(Rest(m, toe).z(), Joint(m, foot).z());                 // forward
    EXPECT_GT(s * (Rest(m, toe).x() - Joint(m, foot).x()), 0.0);     // outward
  }
  EXPECT_NE(SurfaceKeypointVertex(m, "LEye"), SurfaceKeypointVertex(m, "REye"));
}

TEST(SurfaceKeypoints, OtherNamesAndModelsWithoutTheSurface) {
  const BodyModel& m = BuiltinBodyModel();
  for (const char* name : {"Neck", "LWrist", "MidHip", "LBigToe", "nose", ""}) {
    EXPECT_EQ(SurfaceKeypointVertex(m, name), -1) << name;
    EXPECT_EQ(SurfaceKeypointFallbackJoint(name), -1) << name;
  }
  EXPECT_EQ(SurfaceKeypointFallbackJoint("Nose"), kHead);
  EXPECT_EQ(SurfaceKeypointFallbackJoint("REar"), kHead);
  EXPECT_EQ(SurfaceKeypointFallbackJoint("LHeel"), kLeftAnkle);
  EXPECT_EQ(SurfaceKeypointFallbackJoint("RSmallToe"), kRightFoot);
  // The 3-joint toy chain has no head at all: no vertex.
  const BodyModel toy(testing::ToyChainModelData());
  EXPECT_EQ(SurfaceKeypointVertex(toy, "Nose"), -1);
}

TEST(SurfaceKeypoints, ShapedRestVertex) {
  const BodyModel& m = BuiltinBodyModel();
  const int v = SurfaceKeypointVertex(m, "Nose");
  EXPECT_EQ(ShapedRestVertex(m, v, {}), Rest(m, v));
  std::vector<double> betas(m.num_betas(), 0.0);
  betas[1] = 2.0;
  const Eigen::Vector3d expected =
      Rest(m, v) + 2.0 * Eigen::Vector3d(m.data().shapedirs(3 * v, 1), m.data().shapedirs(3 * v + 1, 1),
                                         m.data().shapedirs(3 * v + 2, 1));
  EXPECT_LT((ShapedRestVertex(m, v, betas) - expected).norm(), 1e-12);
  EXPECT_THROW(ShapedRestVertex(m, m.num_vertices(), {}), Error);
  EXPECT_THROW(ShapedRestVertex(m, v, std::vector<double>(m.num_betas() + 1, 0.0)), Error);
}

TEST(SmplMirror, PairsAndCounterparts) {
  // Every pair is left then right by SMPL's names, and mirroring twice is the identity.
  for (const auto& [l, r] : SmplMirrorPairs()) {
    EXPECT_EQ(SmplJointNames()[l].rfind("left_", 0), 0u) << SmplJointNames()[l];
    EXPECT_EQ(SmplJointNames()[r], "right_" + SmplJointNames()[l].substr(5));
  }
  int centre = 0;
  for (int j = 0; j < kSmplNumJoints; ++j) {
    EXPECT_EQ(SmplMirroredJoint(SmplMirroredJoint(j)), j);
    centre += SmplMirroredJoint(j) == j;
  }
  EXPECT_EQ(centre, 6);  // pelvis, spine1-3, neck, head
  EXPECT_EQ(SmplMirroredJoint(kLeftWrist), kRightWrist);
  EXPECT_THROW(SmplMirroredJoint(kSmplNumJoints), Error);
}

}  // namespace
}  // namespace vipcap
