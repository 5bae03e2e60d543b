// The camera model and the 2D reprojection cost: projections computed by hand (pinhole, then
// OpenCV's distortion written out term by term), the hand/forward-mode Jacobian against the
// lbs.h autodiff twin and against finite differences (non-trivial sim, distortion, a chain
// joint near π), the behind-camera rule, ChainJoints, and the convenience builder.
#include <gtest/gtest.h>

#include <ceres/gradient_checker.h>

#include <memory>
#include <random>

#include "fusion/camera_model.h"
#include "fusion/reprojection_cost.h"
#include "inertial/sip_test_util.h"
#include "test_util.h"

namespace vipcap {
namespace {

using testing::SixSensorSetup;

CameraModel TestCamera(bool distorted) {
  CameraModel c;
  c.camera_matrix << 800.0, 2.0, 320.0,  //
      0.0, 780.0, 240.0,                  //
      0.0, 0.0, 1.0;
  if (distorted) c.distortion << -0.2, 0.05, 0.001, -0.002, 0.01;
  c.width = 640;
  c.height = 480;
  return c;
}

std::vector<double*> BlocksOf(const ReprojectionCost& cost, BodySequence* state, double* cam,
                              double* sim) {
  std::vector<double*> blocks;
  for (const auto& r : cost.blocks()) {
    blocks.push_back(r.joint < 0 ? state->trans_at(r.frame) : state->joint_at(r.frame, r.joint));
  }
  blocks.push_back(cam);
  blocks.push_back(sim);
  return blocks;
}

TEST(CameraModel, PinholeProjection) {
  const CameraModel c = TestCamera(false);
  const Eigen::Vector3d x(0.4, -0.2, 2.0);  // normalised (0.2, −0.1)
  const Eigen::Vector2d px = c.Project(x);
  EXPECT_NEAR(px[0], 800.0 * 0.2 + 2.0 * -0.1 + 320.0, 1e-12);  // 479.8
  EXPECT_NEAR(px[1], 780.0 * -0.1 + 240.0, 1e-12);              // 162
  // The principal point is the image of the optical axis.
  const Eigen::Vector2d centre = c.Project(Eigen::Vector3d(0.0, 0.0, 5.0));
  EXPECT_NEAR(centre[0], 320.0, 1e-12);
  EXPECT_NEAR(centre[1], 240.0, 1e-12);
}

TEST(CameraModel, OpenCvDistortionByHand) {
  const CameraModel c = TestCamera(true);
  // x = 0.2, y = −0.1: r² = 0.05, r⁴ = 0.0025, r⁶ = 0.000125.
  // radial = 1 − 0.2·0.05 + 0.05·0.0025 + 0.01·0.000125 = 0.99012625
  // x_d = 0.2·radial + 2·0.001·(0.2·−0.1) + (−0.002)(0.05 + 2·0.04)
  //     = 0.19802525 − 0.00004 − 0.00026 = 0.19772525
  // y_d = −0.1·radial + 0.001·(0.05 + 2·0.01) + 2·(−0.002)(−0.02)
  //     = −0.099012625 + 0.00007 + 0.00008 = −0.098862625
  const double xd = 0.19772525, yd = -0.098862625;
  const Eigen::Vector2d px = c.Project(Eigen::Vector3d(0.4, -0.2, 2.0));
  EXPECT_NEAR(px[0], 800.0 * xd + 2.0 * yd + 320.0, 1e-10);
  EXPECT_NEAR(px[1], 780.0 * yd + 240.0, 1e-10);
  // Jets flow through Project (its derivative against central differences).
  using Jet = ceres::Jet<double, 3>;
  const Eigen::Vector3d x(0.3, 0.25, 1.7);
  const Eigen::Matrix<Jet, 3, 1> xj(Jet(x[0], 0), Jet(x[1], 1), Jet(x[2], 2));
  const Eigen::Matrix<Jet, 2, 1> pj = c.Project(xj);
  for (int i = 0; i < 3; ++i) {
    Eigen::Vector3d d = Eigen::Vector3d::Zero();
    d[i] = 1e-6;
    const Eigen::Vector2d fd = (c.Project(Eigen::Vector3d(x + d)) - c.Project(Eigen::Vector3d(x - d))) / 2e-6;
    EXPECT_NEAR(pj[0].v[i], fd[0], 1e-5);
    EXPECT_NEAR(pj[1].v[i], fd[1], 1e-5);
  }
}

TEST(ReprojectionCost, ChainJointsOfAWrist) {
  const BodySetup& setup = SixSensorSetup();
  // Left wrist (20): pelvis, spine1-3, left collar, shoulder, elbow; not the wrist itself.
  EXPECT_EQ(ReprojectionCost::ChainJoints(setup, 20), (std::vector<int>{0, 3, 6, 9, 13, 16, 18}));
  EXPECT_EQ(ReprojectionCost::ChainJoints(setup, 18), (std::vector<int>{0, 3, 6, 9, 13, 16}));
  EXPECT_TRUE(ReprojectionCost::ChainJoints(setup, 0).empty());
  // Inactive ancestors are skipped: only the root and the left elbow active.
  std::vector<bool> active(24, false);
  active[0] = active[18] = true;
  const BodySetup sparse = MakeBodySetup(*setup.model, setup.betas, testing::SipSixSensors(*setup.model), active);
  EXPECT_EQ(ReprojectionCost::ChainJoints(sparse, 20), (std::vector<int>{0, 18}));
}

TEST(ReprojectionCost, HandComputedValue) {
  const BodySetup& setup = SixSensorSetup();
  const CameraModel camera = TestCamera(false);
  BodySequence state(2);
  const Eigen::Vector3d trans(0.1, -0.2, 0.3);
  Eigen::Map<Eigen::Vector3d>(state.trans_at(1)) = trans;
  KinematicsCache cache(setup, &state);
  const int joint = 20;
  // Zero pose: c_j = J_j(β) + trans.
  const Eigen::Vector3d c =
      Eigen::Map<const Eigen::Vector3d>(setup.rest_joints.data() + 3 * joint) + trans;
  // sim: s = 2, φ = 0, u = (0.1, 0, 0); cam: ω = 0, t = (0, 0, 4).
  double sim[7] = {std::log(2.0), 0, 0, 0, 0.1, 0.0, 0.0};
  double cam[6] = {0, 0, 0, 0, 0, 4.0};
  const Eigen::Vector3d x = 2.0 * c + Eigen::Vector3d(0.1, 0.0, 4.0);
  const Eigen::Vector2d expected(800.0 * x[0] / x[2] + 2.0 * x[1] / x[2] + 320.0,
                                 780.0 * x[1] / x[2] + 240.0);
  const Eigen::Vector2d observed(300.0, 200.0);
  const double weight = 0.64, sigma = 2.0;  // √w/σ = 0.4
  ReprojectionCost cost(&cache, 1, joint, observed, weight, sigma, &camera);
  ASSERT_EQ(cost.parameter_block_sizes().size(), 7u + 1u + 2u);
  EXPECT_EQ(cost.parameter_block_sizes().back(), 7);
  EXPECT_EQ(cost.parameter_block_sizes()[cost.blocks().size()], 6);
  std::vector<double*> blocks = BlocksOf(cost, &state, cam, sim);
  Eigen::Vector2d r;
  ASSERT_TRUE(cost.Evaluate(blocks.data(), r.data(), nullptr));
  EXPECT_LT((r - 0.4 * (expected - observed)).norm(), 1e-10);
  // The camera moved 8 m back along its axis: the point is behind it (z ≈ −4 m): zeros, also
  // for every Jacobian.
  double flipped[6] = {0, 0, 0, 0, 0, -4.0};
  blocks = BlocksOf(cost, &state, cam, sim);
  blocks[blocks.size() - 2] = flipped;
  std::vector<std::vector<double>> jac;
  std::vector<double*> jp;
  for (int size : cost.parameter_block_sizes()) jac.emplace_back(2 * size, 1.0);
  for (auto& j : jac) jp.push_back(j.data());
  r.setConstant(7.0);
  ASSERT_TRUE(cost.Evaluate(blocks.data(), r.data(), jp.data()));
  EXPECT_EQ(r, Eigen::Vector2d::Zero());
  for (const auto& j : jac) {
    for (double v : j) EXPECT_EQ(v, 0.0);
  }
}

TEST(ReprojectionCost, SurfacePointHandComputedValue) {
  const BodySetup& setup = SixSensorSetup();
  const CameraModel camera = TestCamera(false);
  BodySequence state(1);
  const int head = 15;
  ASSERT_TRUE(setup.active[head]);  // the head sensor
  // The head turned 90° about y (its +z offset goes to +x); every other joint at zero, trans 0:
  // p = J_head + R_y(90°) o.
  Eigen::Map<Eigen::Vector3d>(state.joint_at(0, head)) = Eigen::Vector3d(0, M_PI / 2, 0);
  KinematicsCache cache(setup, &state);
  const Eigen::Vector3d offset(0.0, 0.05, 0.1);
  const Eigen::Vector3d p =
      Eigen::Map<const Eigen::Vector3d>(setup.rest_joints.data() + 3 * head) +
      Eigen::Vector3d(0.1, 0.05, 0.0);
  double sim[7] = {0, 0, 0, 0, 0, 0, 0};
  double cam[6] = {0, 0, 0, 0, 0, 4.0};
  const Eigen::Vector3d x = p + Eigen::Vector3d(0, 0, 4.0);
  const Eigen::Vector2d expected(800.0 * x[0] / x[2] + 2.0 * x[1] / x[2] + 320.0,
                                 780.0 * x[1] / x[2] + 240.0);
  const Eigen::Vector2d observed(330.0, 150.0);
  ReprojectionCost cost(&cache, 0, head, observed, 1.0, 2.0, &camera, offset);
  // The head's own block is among the parameters (last before the translation).
  ASSERT_GE(cost.blocks().size(), 2u);
  EXPECT_EQ(cost.blocks()[cost.blocks().size() - 2].joint, head);
  std::vector<double*> blocks = BlocksOf(cost, &state, cam, sim);
  Eigen::Vector2d r;
  ASSERT_TRUE(cost.Evaluate(blocks.data(), r.data(), nullptr));
  EXPECT_LT((r - 0.5 * (expected - observed)).norm(), 1e-9) << r.transpose();
  // Without the offset the head's rotation is no parameter of its own joint's position.
  ReprojectionCost at_joint(&cache, 0, head, observed, 1.0, 2.0, &camera);
  for (const auto& b : at_joint.blocks()) EXPECT_NE(b.joint, head);
}

TEST(ReprojectionCost, JacobianMatchesTwinAndFiniteDifferences) {
  const BodySetup& setup = SixSensorSetup();
  const BodyModel& model = *setup.model;
  const CameraModel camera = TestCamera(true);
  std::mt19937 rng(43);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  // Trials 4 and 5: surface points fixed in the head's and the left wrist's frames (the joint's
  // own rotation then moves the point too).
  const int joints[] = {20, 15, 4, 0, 15, 20};
  const Eigen::Vector3d offsets[] = {Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero(),
                                     Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero(),
                                     Eigen::Vector3d(0.01, 0.09, 0.11),
                                     Eigen::Vector3d(0.07, -0.02, 0.03)};
  for (int trial = 0; trial < 6; ++trial) {
    const int joint = joints[trial];
    const Eigen::Vector3d& offset = offsets[trial];
    BodySequence state(3);
    const int t = 1;
    for (double& x : state.pose) x = 0.4 * u(rng);
    // One chain joint near π (the left shoulder for the wrist, spine for the head, ...).
    const int near_pi = trial == 0 || trial == 5 ? 16 : trial == 1 || trial == 4 ? 9 : trial == 2 ? 1 : 0;
    Eigen::Map<Eigen::Vector3d>(state.joint_at(t, near_pi)) = 3.1 * testing::RandomUnitVector(&rng);
    for (int c = 0; c < 3; ++c) state.trans_at(t)[c] = 0.3 * u(rng);
    KinematicsCache cache(setup, &state);
    // sim: s = 1.3, a 0.4 rad rotation, an offset; cam looks at the body from ~3 m.
    const Eigen::Vector3d phi = 0.4 * testing::RandomUnitVector(&rng);
    double sim[7] = {std::log(1.3), phi[0], phi[1], phi[2], 0.2, -0.1, 0.3};
    const Eigen::Vector3d omega = 0.2 * testing::RandomUnitVector(&rng);
    double cam[6] = {omega[0], omega[1], omega[2], 0.05, 0.1, 3.5};
    // Observation near the prediction (the residual is then a few pixels).
    FrameKinematics k;
    ComputeFrameKinematics(setup, state.pose_at(t), state.trans_at(t), false, &k);
    const Eigen::Vector3d point = k.joint_position[joint] + k.world_rotation[joint] * offset;
    const Eigen::Vector3d x_cam = CamFromWorldPoint(cam, sim, point);
    ASSERT_GT(x_cam.z(), 1.0);
    const Eigen::Vector2d observed = camera.Project(x_cam) + Eigen::Vector2d(3.0, -2.0);
    ReprojectionCost cost(&cache, t, joint, observed, 0.8, 1.5, &camera, offset);
    if (!offset.isZero() && setup.active[joint]) {
      EXPECT_EQ(cost.blocks()[cost.blocks().size() - 2].joint, joint);  // its own rotation too
    }
    std::vector<double*> blocks = BlocksOf(cost, &state, cam, sim);
    ceres::NumericDiffOptions nd;
    ceres::GradientChecker checker(&cost, static_cast<const std::vector<const ceres::Manifold*>*>(nullptr), nd);
    ceres::GradientChecker::ProbeResults results;
    EXPECT_TRUE(checker.Probe(blocks.data(), 1e-6, &results)) << "joint " << joint << "\n" << results.error_log;
    // Twin over (pose 72, trans 3, betas 10, cam 6, sim 7).
    ReprojectionTwin twin{&model, joint, static_cast<int>(setup.betas.size()), observed,
                          std::sqrt(0.8) / 1.5, &camera};
    twin.offset = offset;
    std::unique_ptr<ceres::CostFunction> twin_cost(ReprojectionTwin::Create(twin));
    const int B = static_cast<int>(setup.betas.size());
    std::vector<double> Jp(2 * 72), Jt(2 * 3), Jb(2 * B), Jc(2 * 6), Js(2 * 7);
    double* tj[] = {Jp.data(), Jt.data(), Jb.data(), Jc.data(), Js.data()};
    const double* tp[] = {state.pose_at(t), state.trans_at(t), setup.betas.data(), cam, sim};
    double r_twin[2];
    ASSERT_TRUE(twin_cost->Evaluate(tp, r_twin, tj));
    std::vector<std::vector<double>> jac;
    std::vector<double*> jp;
    for (int size : cost.parameter_block_sizes()) jac.emplace_back(2 * size);
    for (auto& j : jac) jp.push_back(j.data());
    double r[2];
    ASSERT_TRUE(cost.Evaluate(blocks.data(), r, jp.data()));
    EXPECT_NEAR(r[0], r_twin[0], 1e-9);
    EXPECT_NEAR(r[1], r_twin[1], 1e-9);
    const size_t n = cost.blocks().size();
    std::vector<bool> in_chain(24, false);
    for (size_t b = 0; b + 1 < n; ++b) in_chain[cost.blocks()[b].joint] = true;
    for (int row = 0; row < 2; ++row) {
      for (size_t b = 0; b + 1 < n; ++b) {
        const int j = cost.blocks()[b].joint;
        for (int c = 0; c < 3; ++c) {
          EXPECT_NEAR(jac[b][3 * row + c], Jp[72 * row + 3 * j + c], 1e-7 * (1.0 + std::abs(Jp[72 * row + 3 * j + c])))
              << "joint " << joint << " chain joint " << j;
        }
      }
      // No other active joint moves c_j (ChainJoints is complete).
      for (int j = 0; j < 24; ++j) {
        if (!setup.active[j] || in_chain[j]) continue;
        for (int c = 0; c < 3; ++c) EXPECT_EQ(Jp[72 * row + 3 * j + c], 0.0) << "joint " << j;
      }
      for (int c = 0; c < 3; ++c) EXPECT_NEAR(jac[n - 1][3 * row + c], Jt[3 * row + c], 1e-8 * (1.0 + std::abs(Jt[3 * row + c])));
      for (int c = 0; c < 6; ++c) EXPECT_NEAR(jac[n][6 * row + c], Jc[6 * row + c], 1e-8 * (1.0 + std::abs(Jc[6 * row + c])));
      for (int c = 0; c < 7; ++c) EXPECT_NEAR(jac[n + 1][7 * row + c], Js[7 * row + c], 1e-8 * (1.0 + std::abs(Js[7 * row + c])));
    }
    // The shape Jacobian exists (the rest joints move with β) and is finite.
    EXPECT_GT(Eigen::Map<Eigen::VectorXd>(Jb.data(), 2 * B).norm(), 0.0);
  }
}

TEST(ReprojectionCost, CachedPathAndBuilder) {
  const BodySetup& setup = SixSensorSetup();
  const CameraModel camera = TestCamera(true);
  BodySequence state = testing::SmoothMotion(setup, 4, 30.0, 47);
  KinematicsCache cache(setup, &state);
  ceres::Problem::Options po;
  po.evaluation_callback = &cache;
  ceres::Problem problem(po);
  double cam[6] = {0.05, -0.1, 0.02, 0.0, 0.2, 4.0};
  double sim[7] = {0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0};
  const Eigen::Vector2d observed(330.0, 250.0);
  ceres::ResidualBlockId id = AddReprojectionTerm(cache, 2, 20, observed, 1.0, 2.0, &camera,
                                                  new ceres::HuberLoss(3.0), &state, cam, sim,
                                                  &problem);
  ASSERT_NE(id, nullptr);
  std::vector<double*> params;
  problem.GetParameterBlocksForResidualBlock(id, &params);
  ASSERT_EQ(params.size(), 7u + 3u);
  EXPECT_EQ(params[0], state.joint_at(2, 0));
  EXPECT_EQ(params[6], state.joint_at(2, 18));
  EXPECT_EQ(params[7], state.trans_at(2));
  EXPECT_EQ(params[8], cam);
  EXPECT_EQ(params[9], sim);
  // The problem's residual (through the cache callback) is the hand value: Project − observed
  // at the lbs.h joint position, / σ.
  double cost_value = 0.0;
  std::vector<double> residuals;
  ceres::Problem::EvaluateOptions eo;
  eo.apply_loss_function = false;
  ASSERT_TRUE(problem.Evaluate(eo, &cost_value, &residuals, nullptr, nullptr));
  std::vector<RigidTransform<double>> world(24);
  WorldFromJoints(*setup.model, state.pose_at(2), setup.rest_joints.data(), state.trans_at(2), world.data());
  const Eigen::Vector2d px = camera.Project(CamFromWorldPoint(cam, sim, world[20].translation));
  ASSERT_EQ(residuals.size(), 2u);
  EXPECT_NEAR(residuals[0], (px[0] - observed[0]) / 2.0, 1e-9);
  EXPECT_NEAR(residuals[1], (px[1] - observed[1]) / 2.0, 1e-9);
}

}  // namespace
}  // namespace vipcap
