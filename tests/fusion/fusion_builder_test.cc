// The fusion problem's families of terms, one test each, on a tiny capture built with the
// builder of fusion/fusion_builder.h (internal): one wearer with SIP's six sensors on the
// built-in body (ankles and feet active, as the pipeline makes them where detected), 12 state
// frames at 60 Hz, exact IMU measurements of a smooth motion, and 6 video frames at 30 Hz from a
// static pinhole camera 4 m in front, whose detections are the exact projections of the joints
// and of two heel points. So at the truth every data term is ~0.
//
// Each test runs the steps up to the family, adds the family and looks only at the residual
// blocks it added: their number (computed here from the inputs by the rules of
// fusion/fusion.h), their cost at the state the measurements came from and at a perturbed one,
// and what the options that switch the family off leave.
#include <gtest/gtest.h>

#include <ceres/ceres.h>

#include <algorithm>
#include <cmath>
#include <memory>
#include <set>
#include <string>
#include <vector>

#include "body/body_model.h"
#include "body/builtin_model.h"
#include "body/surface_keypoints.h"
#include "core/rotation.h"
#include "fusion/fusion.h"
#include "fusion/fusion_builder.h"
#include "inertial/body_kinematics.h"
#include "inertial/sip_test_util.h"
#include "test_util.h"

namespace vipcap {
namespace {

using internal::FusionBuilder;

constexpr int kFrames = 12;          // state frames
constexpr double kRate = 60.0;       // Hz
constexpr int kVideo = 6;            // video frames
constexpr double kVideoRate = 30.0;  // Hz: video frame f is state frame 2f
constexpr int kInvalidCamera = 4;    // camera.valid false
constexpr int kNoStateFrame = 5;     // state_frame −1
constexpr int kLowConfFrame = 1, kLowConfJoint = 10;  // confidence below min_keypoint_confidence

// SIP's six sensors, the chains' joints plus ankles and feet active.
const BodySetup& TinySetup() {
  static const BodySetup setup = [] {
    const BodyModel& model = BuiltinBodyModel();
    const std::vector<double> betas = {0.5, -0.3, 0.2, 0.0, 0.1, 0.0, 0.0, 0.0, 0.0, 0.0};
    std::vector<bool> active = MakeBodySetup(model, betas, testing::SipSixSensors(model)).active;
    for (int j : {7, 8, 10, 11}) active[j] = true;
    return MakeBodySetup(model, betas, testing::SipSixSensors(model), active);
  }();
  return setup;
}

// Looking at the body (facing +z) from 4 m in front and 2 m up, 17° down (a rotation of
// π + 0.3 about x: away from π, where the camera block's Log would lose digits).
Eigen::Matrix4d CamFromWorld(int f) {
  Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
  const Eigen::Matrix3d r = ExpSO3(Eigen::Vector3d(rotation_internal::kPi + 0.3, 0.0, 0.0));
  m.topLeftCorner<3, 3>() = r;
  m.topRightCorner<3, 1>() = -r * Eigen::Vector3d(0.01 * f, 2.0, 4.0);
  return m;
}

Eigen::Vector2d Pixel(const CameraModel& cam, const Eigen::Matrix4d& cam_from_world,
                      const Eigen::Vector3d& x_in_world) {
  const Eigen::Vector3d x = cam_from_world.topLeftCorner<3, 3>() * x_in_world +
                            cam_from_world.topRightCorner<3, 1>();
  return cam.Project<double>(x);
}

// The heel points as the fusion models them: rigid in their dominant joint's frame.
Eigen::Vector3d HeelInWorld(const BodySetup& setup, const FrameKinematics& fk, int vertex) {
  const int j = DominantJoint(*setup.model, vertex);
  const Eigen::Vector3d rest_joint(setup.rest_joints[3 * j], setup.rest_joints[3 * j + 1],
                                   setup.rest_joints[3 * j + 2]);
  return fk.joint_position[j] +
         fk.world_rotation[j] * (ShapedRestVertex(*setup.model, vertex, setup.betas) - rest_joint);
}

class FusionBuilderTest : public ::testing::Test {
 protected:
  void SetUp() override {
    const BodySetup& setup = TinySetup();
    truth_ = testing::SmoothMotion(setup, kFrames, kRate, 7);
    const std::vector<Eigen::Matrix3d> mounts(setup.num_sensors(), Eigen::Matrix3d::Identity());
    FusionPerson person;
    person.id = "p0";
    person.setup = &setup;
    person.measurements = testing::MeasurementsOf(setup, truth_, kRate, mounts);
    person.measurements.valid[1][3] = false;  // dropouts: no terms there
    person.measurements.valid[2][0] = false;
    person.initial = truth_;
    camera_.camera.camera_matrix << 500, 0, 320, 0, 500, 240, 0, 0, 1;
    camera_.camera.width = 640;
    camera_.camera.height = 480;
    camera_.link = CameraLink::kWorld;
    camera_.video_rate_hz = kVideoRate;
    camera_.traj_from_world = Similarity3();  // warm start: no alignment on 6 frames
    person.surface_vertices = {SurfaceKeypointVertex(*setup.model, "LHeel"),
                               SurfaceKeypointVertex(*setup.model, "RHeel")};
    for (int f = 0; f < kVideo; ++f) {
      camera_.cam_from_traj.push_back(CamFromWorld(f));
      camera_.valid.push_back(f != kInvalidCamera);
      const int t = f == kNoStateFrame ? -1 : 2 * f;
      person.state_frame.push_back(t);
      FrameKinematics fk;
      ComputeFrameKinematics(setup, truth_.pose_at(std::max(t, 0)), truth_.trans_at(std::max(t, 0)),
                             false, &fk);
      JointMatrix24 k;
      for (int j = 0; j < kAlignmentJoints; ++j) {
        k.row(j) << Pixel(camera_.camera, CamFromWorld(f), fk.joint_position[j]).transpose(), 1.0;
      }
      k(22, 2) = k(23, 2) = 0.0;  // hands never detected
      if (f == kLowConfFrame) k(kLowConfJoint, 2) = 0.1;
      person.keypoints.push_back(k);
      Eigen::Matrix<double, Eigen::Dynamic, 3> surface(2, 3);
      for (int s = 0; s < 2; ++s) {
        const Eigen::Vector3d x = HeelInWorld(setup, fk, person.surface_vertices[s]);
        surface.row(s) << Pixel(camera_.camera, CamFromWorld(f), x).transpose(), 1.0;
      }
      person.surface_keypoints.push_back(surface);
    }
    persons_ = {person};
    prior_ = testing::SimplePrior(0.5);
  }

  // A builder run up to (not including) AddPersonTerms, with the pose blocks (its first family)
  // unless with_pose_blocks is false.
  FusionBuilder& Build(bool with_pose_blocks = true) {
    builder_ = std::make_unique<FusionBuilder>(persons_, camera_, prior_, options_, true);
    FusionBuilder& b = *builder_;
    if (options_.use_imu) {
      b.StartStates();
    } else {
      b.out.states = {truth_};  // StartStates would fit a video-only start
    }
    b.LinkCamera();
    b.CreateProblem();
    b.PrepareHeadingDrift();
    b.PrepareCameraBlocks();
    b.PrepareSurfacePoints();
    b.CollectReprojectionRecords();
    if (with_pose_blocks) b.AddPoseBlocks(0);
    return b;
  }

  // The residual blocks step() adds, in the order they were added.
  template <typename Step>
  std::vector<ceres::ResidualBlockId> Added(Step&& step) {
    ceres::Problem& problem = *builder_->problem;
    std::vector<ceres::ResidualBlockId> before, after, added;
    problem.GetResidualBlocks(&before);
    step();
    problem.GetResidualBlocks(&after);
    const std::set<ceres::ResidualBlockId> old(before.begin(), before.end());
    for (ceres::ResidualBlockId id : after) {
      if (!old.count(id)) added.push_back(id);
    }
    return added;
  }

  // ½ Σ |r|² over blocks (after their loss) at the current state.
  double Cost(const std::vector<ceres::ResidualBlockId>& blocks) {
    ceres::Problem::EvaluateOptions eval;
    eval.residual_blocks = blocks;
    double cost = 0.0;
    EXPECT_TRUE(builder_->problem->Evaluate(eval, &cost, nullptr, nullptr, nullptr));
    return cost;
  }

  BodySequence& State() { return builder_->out.states[0]; }
  const FusionPerson& Person() const { return persons_[0]; }

  // Joint keypoints that get a term: valid camera, a state frame, confidence ≥ the minimum.
  int ExpectedJointRecords() const {
    int n = 0;
    for (int f = 0; f < kVideo; ++f) {
      if (!camera_.valid[f] || Person().state_frame[f] < 0) continue;
      for (int j = 0; j < kAlignmentJoints; ++j) {
        const double c = Person().keypoints[f](j, 2);
        n += c > 0.0 && c >= options_.min_keypoint_confidence;
      }
    }
    return n;
  }
  int ExpectedSurfaceRecords() const {
    int n = 0;
    for (int f = 0; f < kVideo; ++f) {
      if (!camera_.valid[f] || Person().state_frame[f] < 0) continue;
      const auto& s = Person().surface_keypoints[f];
      for (int k = 0; k < s.rows(); ++k) n += s(k, 2) > 0.0 && s(k, 2) >= options_.min_keypoint_confidence;
    }
    return n;
  }
  int FramesWithRecords() const {
    int n = 0;
    for (int f = 0; f < kVideo; ++f) n += camera_.valid[f] && Person().state_frame[f] >= 0;
    return n;
  }

  BodySequence truth_;
  std::vector<FusionPerson> persons_;
  FusionCamera camera_;
  PosePrior prior_;
  FusionOptions options_;
  std::unique_ptr<FusionBuilder> builder_;
};

TEST_F(FusionBuilderTest, InertialTermsPerValidSampleZeroAtTruth) {
  options_.estimate_heading_drift = false;
  FusionBuilder& b = Build();
  b.SelectHeadingSensors(0);
  const auto added = Added([&] { b.AddInertialTerms(0); });
  const SipMeasurements& m = Person().measurements;
  int orientation = 0, acceleration = 0;
  for (int s = 0; s < TinySetup().num_sensors(); ++s) {
    for (int t = 0; t < kFrames; ++t) {
      orientation += m.valid[s][t] && !TinySetup().bone_joints[s].empty();
      acceleration += m.valid[s][t] && t > 0 && t + 1 < kFrames;
    }
  }
  EXPECT_EQ(static_cast<int>(added.size()), orientation + acceleration);
  EXPECT_LT(Cost(added), 1e-16);
  State().joint_at(5, 4)[0] += 0.05;  // the left knee at one frame
  EXPECT_GT(Cost(added), 1.0);

  options_.use_imu = false;  // video-only fitting: no inertial terms
  FusionBuilder& v = Build();
  v.SelectHeadingSensors(0);
  EXPECT_TRUE(Added([&] { v.AddInertialTerms(0); }).empty());
}

TEST_F(FusionBuilderTest, ReprojectionOfJointsPerDetectionZeroAtTruth) {
  for (FusionPerson& p : persons_) {
    p.surface_vertices.clear();
    p.surface_keypoints.clear();
  }
  FusionBuilder& b = Build();
  const auto added = Added([&] { b.AddReprojectionTerms(); });
  EXPECT_EQ(static_cast<int>(added.size()), ExpectedJointRecords());
  EXPECT_EQ(b.reprojection_ids.size(), added.size());
  for (int f = 0; f < kVideo; ++f) {
    EXPECT_EQ(b.cam_used[f], camera_.valid[f] && Person().state_frame[f] >= 0) << "frame " << f;
  }
  EXPECT_LT(Cost(added), 1e-12);
  State().trans_at(2)[0] += 0.05;  // 5 cm at video frame 1: ~6 px, 1.5 σ per joint
  EXPECT_GT(Cost(added), 10.0);
}

TEST_F(FusionBuilderTest, SurfacePointsTurnWithTheirJoint) {
  for (FusionPerson& p : persons_) {
    for (JointMatrix24& k : p.keypoints) k.col(2).setZero();  // the heels only
  }
  FusionBuilder& b = Build();
  ASSERT_EQ(b.surface_points[0].size(), 2u);
  for (size_t s = 0; s < 2; ++s) {
    EXPECT_EQ(b.surface_points[0][s].joint,
              DominantJoint(*TinySetup().model, Person().surface_vertices[s]));
    EXPECT_GT(b.surface_points[0][s].offset.norm(), 0.02);  // a heel is not at the ankle
  }
  const auto added = Added([&] { b.AddReprojectionTerms(); });
  EXPECT_EQ(static_cast<int>(added.size()), ExpectedSurfaceRecords());
  EXPECT_LT(Cost(added), 1e-12);
  // Turning the heel's joint moves the heel but not the joint itself: only the offset sees it.
  const int ankle = b.surface_points[0][0].joint;
  ASSERT_TRUE(TinySetup().active[ankle]);
  State().joint_at(2, ankle)[0] += 0.5;
  EXPECT_GT(Cost(added), 0.01);
}

TEST_F(FusionBuilderTest, HeadingDriftOnlyForSelectedSensorsAnchoredAtFirstKnot) {
  options_.heading_sensors = "ll,head";
  FusionBuilder& b = Build();
  b.SelectHeadingSensors(0);
  const std::vector<std::string> selected = {"ll", "head"};
  EXPECT_EQ(b.heading_estimated[0], selected);
  HeadingDrift& drift = b.out.heading[0];
  int expected = 0;
  for (int s = 0; s < TinySetup().num_sensors(); ++s) {
    const bool on = std::count(selected.begin(), selected.end(), TinySetup().sensors[s].name) > 0;
    EXPECT_EQ(drift.knots[s].empty(), !on) << TinySetup().sensors[s].name;
    if (on) expected += (kFrames - 2) + kFrames;  // smoothness per 3 knots, prior per knot
  }
  b.AddInertialTerms(0);
  for (int s = 0; s < TinySetup().num_sensors(); ++s) {
    if (!drift.knots[s].empty()) {
      EXPECT_TRUE(b.problem->HasParameterBlock(&drift.knots[s][5]));
    }
  }
  const auto added = Added([&] { b.AddHeadingDriftTerms(0); });
  EXPECT_EQ(static_cast<int>(added.size()), expected);
  EXPECT_EQ(Cost(added), 0.0);  // δ = 0: smooth and at the prior's mean
  for (int s = 0; s < TinySetup().num_sensors(); ++s) {
    if (drift.knots[s].empty()) continue;
    EXPECT_TRUE(b.problem->IsParameterBlockConstant(&drift.knots[s][0]));
    EXPECT_FALSE(b.problem->IsParameterBlockConstant(&drift.knots[s][1]));
  }
  drift.knots[2][5] = 0.02;  // "ll" is sensor 2: a kink of ~1°
  EXPECT_GT(Cost(added), 1.0);

  options_.heading_anchor_first_knot = false;
  FusionBuilder& free = Build();
  free.SelectHeadingSensors(0);
  free.AddInertialTerms(0);
  free.AddHeadingDriftTerms(0);
  EXPECT_FALSE(free.problem->IsParameterBlockConstant(&free.out.heading[0].knots[2][0]));

  options_.estimate_heading_drift = false;
  FusionBuilder& off = Build();
  off.SelectHeadingSensors(0);
  EXPECT_TRUE(off.heading_estimated[0].empty());
  EXPECT_TRUE(Added([&] { off.AddHeadingDriftTerms(0); }).empty());
}

TEST_F(FusionBuilderTest, ObservedHeadingsAreTheShins) {
  // Hands undetected: a wrist sensor has only the wrist keypoint below it; the head has none;
  // the back sensor is on the root. The shins have ankle and foot below them.
  FusionBuilder& b = Build();
  b.SelectHeadingSensors(0);
  EXPECT_EQ(b.heading_estimated[0], (std::vector<std::string>{"ll", "rl"}));
  for (int s = 0; s < TinySetup().num_sensors(); ++s) {
    const std::string& name = TinySetup().sensors[s].name;
    EXPECT_EQ(b.out.heading[0].knots[s].empty(), name != "ll" && name != "rl") << name;
  }
}

TEST_F(FusionBuilderTest, CameraPriorPerUsedFrameOrHeldCameras) {
  options_.refine_camera = true;
  FusionBuilder& b = Build();
  b.AddReprojectionTerms();
  const auto added = Added([&] { b.AddCameraTerms(); });
  EXPECT_EQ(static_cast<int>(added.size()), FramesWithRecords());
  EXPECT_LT(Cost(added), 1e-20);  // at the vision estimate
  b.cam_blocks[0][3] += 0.03;   // 3 cm: 1 σ of the centre
  EXPECT_NEAR(Cost(added), 0.5, 1e-9);
  EXPECT_TRUE(b.problem->IsParameterBlockConstant(b.sim_block.data()));  // link world

  options_.refine_camera = false;
  FusionBuilder& held = Build();
  held.AddReprojectionTerms();
  EXPECT_TRUE(Added([&] { held.AddCameraTerms(); }).empty());
  for (int f = 0; f < kVideo; ++f) {
    if (held.cam_used[f]) {
      EXPECT_TRUE(held.problem->IsParameterBlockConstant(held.cam_blocks[f].data()));
    }
  }

  for (auto [link, free] : {std::pair{CameraLink::kRigid, 3}, std::pair{CameraLink::kSimilarity, 4}}) {
    camera_.link = link;
    FusionBuilder& l = Build();
    l.AddReprojectionTerms();
    l.AddCameraTerms();
    EXPECT_EQ(l.problem->ParameterBlockTangentSize(l.sim_block.data()), free) << CameraLinkName(link);
  }
}

TEST_F(FusionBuilderTest, PosePriorPerJointWithAnActiveEnd) {
  constexpr double kGain = 0.5;  // θ_j's mean follows its parent's deviation (not the root's)
  for (int j = 1; j < kBodyJoints; ++j) {
    if (prior_.parents[j] > 0) prior_.joints[j].parent_gain = kGain * Eigen::Matrix3d::Identity();
  }
  FusionBuilder& b = Build();
  const auto added = Added([&] { b.AddPriorTerms(0); });
  const auto& parents = SmplParents();
  int per_frame = 0;  // a term where the joint or (not the root) its parent is a parameter
  for (int j = 1; j < kBodyJoints; ++j) {
    per_frame += TinySetup().active[j] || (parents[j] > 0 && TinySetup().active[parents[j]]);
  }
  EXPECT_EQ(static_cast<int>(added.size()), kFrames * per_frame);
  for (int j = 1; j < kBodyJoints; ++j) {  // a held joint below an active one is constant
    if (!TinySetup().active[j] && TinySetup().active[parents[j]]) {
      EXPECT_TRUE(b.problem->IsParameterBlockConstant(State().joint_at(3, j))) << j;
    }
  }
  std::fill(State().pose.begin(), State().pose.end(), 0.0);  // the prior's mean
  EXPECT_EQ(Cost(added), 0.0);
  // The left knee (4) at one frame: its own term, ½ w (0.3 / σ)², σ = 0.5, and its child's (the
  // ankle, 7, active), whose mean moves by gain · 0.3.
  ASSERT_TRUE(TinySetup().active[7] && parents[7] == 4);
  State().joint_at(3, 4)[1] = 0.3;
  EXPECT_NEAR(Cost(added),
              0.5 * options_.prior_weight * (std::pow(0.3 / 0.5, 2) + std::pow(kGain * 0.3 / 0.5, 2)),
              1e-12);
}

TEST_F(FusionBuilderTest, TranslationSmoothnessMatchesHandValue) {
  FusionBuilder& b = Build();
  const auto added = Added([&] { b.AddSmoothnessTerms(0); });
  EXPECT_EQ(static_cast<int>(added.size()), kFrames - 1);
  double expected = 0.0;
  for (int t = 0; t + 1 < kFrames; ++t) {
    const Eigen::Vector3d v = (Eigen::Map<const Eigen::Vector3d>(State().trans_at(t + 1)) -
                               Eigen::Map<const Eigen::Vector3d>(State().trans_at(t))) * kRate;
    expected += 0.5 * (v / options_.velocity_sigma_mps).squaredNorm();
  }
  EXPECT_GT(expected, 0.0);
  EXPECT_NEAR(Cost(added), expected, 1e-12 * expected);
  for (int t = 0; t < kFrames; ++t) std::fill(State().trans_at(t), State().trans_at(t) + 3, 0.2);
  EXPECT_EQ(Cost(added), 0.0);
}

TEST_F(FusionBuilderTest, PoseAccelerationPerInteriorFrameAndActiveJoint) {
  FusionBuilder& b = Build();
  const auto added = Added([&] { b.AddPoseAccelerationTerms(0); });
  EXPECT_EQ(static_cast<int>(added.size()), (kFrames - 2) * TinySetup().num_active());
  EXPECT_GT(Cost(added), 0.0);  // the motion swings
  for (int t = 1; t < kFrames; ++t) {  // a constant pose: no acceleration
    std::copy(State().pose_at(0), State().pose_at(0) + 72, State().pose_at(t));
  }
  EXPECT_LT(Cost(added), 1e-20);
  State().joint_at(6, 1)[2] += 0.01;
  EXPECT_GT(Cost(added), 1e-3);

  options_.pose_acceleration_sigma_radps2 = 0.0;  // off
  FusionBuilder& off = Build();
  EXPECT_TRUE(Added([&] { off.AddPoseAccelerationTerms(0); }).empty());
}

// AddPersonTerms adds what the families add one by one in the documented order: the same
// sequence of (residuals, parameter blocks) per residual block.
TEST_F(FusionBuilderTest, PersonTermsAreTheFamiliesInTheirOrder) {
  auto shape = [](const ceres::Problem& problem, ceres::ResidualBlockId id) {
    std::vector<double*> blocks;
    problem.GetParameterBlocksForResidualBlock(id, &blocks);
    return std::pair{problem.GetCostFunctionForResidualBlock(id)->num_residuals(),
                     static_cast<int>(blocks.size())};
  };
  std::vector<std::pair<int, int>> whole_shapes, parts_shapes;
  {
    FusionBuilder& whole = Build(false);
    for (ceres::ResidualBlockId id : Added([&] { whole.AddPersonTerms(); })) {
      whole_shapes.push_back(shape(*whole.problem, id));
    }
    EXPECT_FALSE(whole.problem->IsParameterBlockConstant(whole.out.states[0].trans_at(0)));
  }
  FusionBuilder& parts = Build(false);
  int families = 0;
  for (auto step : {&FusionBuilder::AddPoseBlocks, &FusionBuilder::SelectHeadingSensors,
                    &FusionBuilder::AddInertialTerms, &FusionBuilder::AddPriorTerms,
                    &FusionBuilder::AddSmoothnessTerms, &FusionBuilder::AddPoseAccelerationTerms,
                    &FusionBuilder::AddHeadingDriftTerms, &FusionBuilder::HoldTranslationGauge}) {
    const auto added = Added([&] { (parts.*step)(0); });
    families += !added.empty();
    for (ceres::ResidualBlockId id : added) parts_shapes.push_back(shape(*parts.problem, id));
  }
  EXPECT_EQ(families, 5);  // inertial, prior, smoothness, pose acceleration, heading drift
  EXPECT_EQ(whole_shapes, parts_shapes);
}

TEST_F(FusionBuilderTest, WearerWithoutDetectionsKeepsTranslationGauge) {
  for (FusionPerson& p : persons_) {
    for (JointMatrix24& k : p.keypoints) k.col(2).setZero();
    p.surface_keypoints.clear();
    p.surface_vertices.clear();
  }
  FusionBuilder& b = Build();
  EXPECT_TRUE(b.records.empty());
  EXPECT_TRUE(Added([&] { b.HoldTranslationGauge(0); }).empty());
  EXPECT_TRUE(b.problem->IsParameterBlockConstant(State().trans_at(0)));
  EXPECT_FALSE(b.problem->IsParameterBlockConstant(State().trans_at(1)));
}

}  // namespace
}  // namespace vipcap
