// The SIP energy terms: hand-computed values, hand-derived Jacobians against their autodiff
// twins and against finite differences (ceres::GradientChecker), rotations near π included.
#include <gtest/gtest.h>

#include <ceres/gradient_checker.h>

#include <random>

#include "body/lbs.h"
#include "inertial/sip_terms.h"
#include "sip_test_util.h"
#include "test_util.h"

namespace vipcap {
namespace {

using testing::RandomPose;
using testing::SipSixSensors;
using testing::SixSensorSetup;

TEST(BodySetup, ActiveJointsAreTheSensorChains) {
  const BodySetup& setup = SixSensorSetup();
  // Pelvis, hips, knees, spine1-3, neck, collars, shoulders, elbows, head: 16 joints.
  EXPECT_EQ(setup.ActiveJoints(),
            (std::vector<int>{0, 1, 2, 3, 4, 5, 6, 9, 12, 13, 14, 15, 16, 17, 18, 19}));
  EXPECT_EQ(setup.bone_joints[0], (std::vector<int>{0, 3, 6, 9, 13, 16, 18}));
  EXPECT_EQ(setup.bone_joints[5], (std::vector<int>{0}));
}

TEST(FrameKinematics, MatchesTheBodyLayer) {
  const BodySetup& setup = SixSensorSetup();
  const BodyModel& model = *setup.model;
  std::mt19937 rng(3);
  for (int trial = 0; trial < 5; ++trial) {
    std::vector<double> pose = RandomPose(&rng, 1.0);
    const double trans[3] = {0.3, -0.2, 1.1};
    FrameKinematics k;
    ComputeFrameKinematics(setup, pose.data(), trans, true, &k);
    std::vector<RigidTransform<double>> world(24);
    WorldFromJoints(model, pose.data(), setup.rest_joints.data(), trans, world.data());
    for (int j = 0; j < 24; ++j) {
      EXPECT_LT((k.world_rotation[j] - world[j].rotation).norm(), 1e-12);
      EXPECT_LT((k.joint_position[j] - world[j].translation).norm(), 1e-12);
    }
    for (int s = 0; s < setup.num_sensors(); ++s) {
      const Vec3<double> p = SkinVertex(model, setup.sensors[s].vertex, pose.data(),
                                        setup.betas.data(), 10, trans);
      EXPECT_LT((k.sites[s].position - p).norm(), 1e-12) << "sensor " << s;
    }
  }
}

// The site Jacobian against autodiff of body/lbs.h SkinVertex over the 72-vector.
TEST(FrameKinematics, SiteJacobianMatchesAutodiff) {
  const BodySetup& setup = SixSensorSetup();
  std::mt19937 rng(5);
  using Jet = ceres::Jet<double, 3>;
  for (int trial = 0; trial < 3; ++trial) {
    std::vector<double> pose = RandomPose(&rng, trial == 2 ? 3.1 : 1.0);  // near π too
    FrameKinematics k;
    ComputeFrameKinematics(setup, pose.data(), nullptr, true, &k);
    for (int s = 0; s < setup.num_sensors(); ++s) {
      const std::vector<int>& joints = setup.vertex_joints[s];
      for (size_t n = 0; n < joints.size(); ++n) {
        std::vector<Jet> jp(72), betas(setup.betas.begin(), setup.betas.end());
        for (int i = 0; i < 72; ++i) jp[i] = Jet(pose[i]);
        for (int c = 0; c < 3; ++c) jp[3 * joints[n] + c].v[c] = 1.0;
        const Vec3<Jet> p = SkinVertex(*setup.model, setup.sensors[s].vertex, jp.data(),
                                       betas.data(), 10, static_cast<const Jet*>(nullptr));
        Eigen::Matrix3d expected;
        for (int r = 0; r < 3; ++r) expected.row(r) = p[r].v.transpose();
        EXPECT_LT((k.sites[s].d_position[n] - expected).norm(), 1e-9)
            << "sensor " << s << " joint " << joints[n];
      }
    }
  }
}

// A cost with its blocks pointing into `state`, for probing.
std::vector<double*> BlocksOf(const std::vector<KinematicsCache::BlockRef>& refs,
                              BodySequence* state) {
  std::vector<double*> blocks;
  for (const auto& r : refs) {
    blocks.push_back(r.joint < 0 ? state->trans_at(r.frame) : state->joint_at(r.frame, r.joint));
  }
  return blocks;
}

TEST(OrientationCost, HandComputedValue) {
  // Zero pose: every bone is aligned with F^G. A measurement global_from_sensor = Exp(a) with
  // bone_from_sensor = I gives r = Log(I · Exp(a)ᵀ) / σ = −a / σ.
  const BodySetup& setup = SixSensorSetup();
  BodySequence state(1);
  KinematicsCache cache(setup, &state);
  const Eigen::Vector3d a(0.1, -0.2, 0.3);
  const double sigma = 0.05;
  OrientationCost cost(&cache, 0, 4, ExpSO3(a), Eigen::Matrix3d::Identity(), sigma);
  std::vector<double*> blocks = BlocksOf(cost.blocks(), &state);
  Eigen::Vector3d r;
  ASSERT_TRUE(cost.Evaluate(blocks.data(), r.data(), nullptr));
  EXPECT_LT((r - (-a / sigma)).norm(), 1e-12);
  // A mounting offset cancels when the measurement carries it: R_gs = R_gb · B.
  const Eigen::Matrix3d B = ExpSO3(Eigen::Vector3d(0.4, 0.1, -0.7));
  OrientationCost mounted(&cache, 0, 4, B, B, sigma);
  ASSERT_TRUE(mounted.Evaluate(blocks.data(), r.data(), nullptr));
  EXPECT_LT(r.norm(), 1e-12);
}

TEST(OrientationCost, JacobianMatchesTwinAndFiniteDifferences) {
  const BodySetup& setup = SixSensorSetup();
  std::mt19937 rng(7);
  for (int trial = 0; trial < 4; ++trial) {
    BodySequence state(1);
    std::vector<double> pose = RandomPose(&rng, trial == 3 ? 3.1 : 0.8);
    std::copy(pose.begin(), pose.end(), state.pose_at(0));
    KinematicsCache cache(setup, &state);
    for (int s = 0; s < setup.num_sensors(); ++s) {
      // A measurement 0.5 rad away from the current bone, so the residual is well inside (0, π).
      FrameKinematics k;
      ComputeFrameKinematics(setup, state.pose_at(0), nullptr, false, &k);
      const Eigen::Matrix3d B = testing::RandomRotation(&rng);
      const Eigen::Matrix3d meas =
          k.world_rotation[setup.sensors[s].bone] * ExpSO3(Eigen::Vector3d(0.3, -0.2, 0.3)) * B;
      OrientationCost cost(&cache, 0, s, meas, B, 0.1);
      std::vector<double*> blocks = BlocksOf(cost.blocks(), &state);
      // Finite differences.
      ceres::NumericDiffOptions nd;
      ceres::GradientChecker checker(&cost, static_cast<const std::vector<const ceres::Manifold*>*>(nullptr), nd);
      ceres::GradientChecker::ProbeResults results;
      EXPECT_TRUE(checker.Probe(blocks.data(), 1e-6, &results)) << results.error_log;
      // The twin (autodiff over the 72-vector) on the active columns.
      auto* twin = new ceres::AutoDiffCostFunction<OrientationTwin, 3, 72>(
          new OrientationTwin{&setup, setup.sensors[s].bone, B * meas.transpose(), 1.0 / 0.1});
      std::unique_ptr<ceres::CostFunction> twin_owner(twin);
      double r_twin[3], J_twin[3 * 72];
      double* jt[] = {J_twin};
      const double* tp[] = {state.pose_at(0)};
      ASSERT_TRUE(twin->Evaluate(tp, r_twin, jt));
      std::vector<std::vector<double>> jac(blocks.size(), std::vector<double>(9));
      std::vector<double*> jp;
      for (auto& j : jac) jp.push_back(j.data());
      double r[3];
      ASSERT_TRUE(cost.Evaluate(blocks.data(), r, jp.data()));
      for (int c = 0; c < 3; ++c) EXPECT_NEAR(r[c], r_twin[c], 1e-10);
      for (size_t b = 0; b < blocks.size(); ++b) {
        const int j = cost.blocks()[b].joint;
        for (int row = 0; row < 3; ++row) {
          for (int c = 0; c < 3; ++c) {
            EXPECT_NEAR(jac[b][3 * row + c], J_twin[72 * row + 3 * j + c], 1e-8)
                << "sensor " << s << " joint " << j;
          }
        }
      }
    }
  }
}

TEST(AccelerationCost, HandComputedValue) {
  // Constant pose, translation moving with constant acceleration a·(t/rate)²/2: the site's
  // second difference is exactly a, so the residual is (a − a_meas) / σ.
  const BodySetup& setup = SixSensorSetup();
  const double rate = 60.0, sigma = 0.5;
  const Eigen::Vector3d a(0.4, -1.0, 2.0), meas(0.1, 0.2, 0.3);
  BodySequence state(3);
  std::mt19937 rng(9);
  std::vector<double> pose = RandomPose(&rng, 0.5);
  for (int t = 0; t < 3; ++t) {
    std::copy(pose.begin(), pose.end(), state.pose_at(t));
    Eigen::Map<Eigen::Vector3d>(state.trans_at(t)) = 0.5 * a * (t / rate) * (t / rate);
  }
  KinematicsCache cache(setup, &state);
  cache.Update(false);  // the cached path this time
  AccelerationCost cost(&cache, 1, 0, meas, rate, sigma, true);
  std::vector<double*> blocks = BlocksOf(cost.blocks(), &state);
  Eigen::Vector3d r;
  ASSERT_TRUE(cost.Evaluate(blocks.data(), r.data(), nullptr));
  EXPECT_LT((r - (a - meas) / sigma).norm(), 1e-7);
}

TEST(AccelerationCost, JacobianMatchesTwinAndFiniteDifferences) {
  const BodySetup& setup = SixSensorSetup();
  std::mt19937 rng(11);
  const double rate = 60.0;
  for (int trial = 0; trial < 2; ++trial) {
    BodySequence state(3);
    for (int t = 0; t < 3; ++t) {
      std::vector<double> pose = RandomPose(&rng, trial == 1 ? 3.1 : 0.8);
      std::copy(pose.begin(), pose.end(), state.pose_at(t));
      for (int c = 0; c < 3; ++c) state.trans_at(t)[c] = 0.1 * t + 0.01 * c;
    }
    KinematicsCache cache(setup, &state);
    cache.Update(true);
    for (int s = 0; s < setup.num_sensors(); ++s) {
      const Eigen::Vector3d meas(1.0, -2.0, 0.5);
      AccelerationCost cost(&cache, 1, s, meas, rate, 1.0, true);
      std::vector<double*> blocks = BlocksOf(cost.blocks(), &state);
      ceres::NumericDiffOptions nd;
      nd.relative_step_size = 1e-7;
      ceres::GradientChecker checker(&cost, static_cast<const std::vector<const ceres::Manifold*>*>(nullptr), nd);
      ceres::GradientChecker::ProbeResults results;
      EXPECT_TRUE(checker.Probe(blocks.data(), 1e-5, &results)) << results.error_log;
      // Twin.
      auto* twin = new ceres::AutoDiffCostFunction<AccelerationTwin, 3, 72, 3, 72, 3, 72, 3>(
          new AccelerationTwin{&setup, setup.sensors[s].vertex, meas, rate * rate, 1.0});
      std::unique_ptr<ceres::CostFunction> twin_owner(twin);
      std::vector<std::vector<double>> tj(6);
      std::vector<double*> tjp;
      for (int i = 0; i < 6; ++i) {
        tj[i].resize(i % 2 == 0 ? 3 * 72 : 9);
        tjp.push_back(tj[i].data());
      }
      const double* tp[] = {state.pose_at(0), state.trans_at(0), state.pose_at(1),
                            state.trans_at(1), state.pose_at(2), state.trans_at(2)};
      double r_twin[3];
      ASSERT_TRUE(twin->Evaluate(tp, r_twin, tjp.data()));
      std::vector<std::vector<double>> jac(blocks.size(), std::vector<double>(9));
      std::vector<double*> jp;
      for (auto& j : jac) jp.push_back(j.data());
      double r[3];
      ASSERT_TRUE(cost.Evaluate(blocks.data(), r, jp.data()));
      for (int c = 0; c < 3; ++c) EXPECT_NEAR(r[c], r_twin[c], 1e-7 * (1.0 + std::abs(r[c])));
      for (size_t b = 0; b < blocks.size(); ++b) {
        const auto& ref = cost.blocks()[b];
        for (int row = 0; row < 3; ++row) {
          for (int c = 0; c < 3; ++c) {
            const double expected =
                ref.joint < 0 ? tj[2 * ref.frame + 1][3 * row + c]
                              : tj[2 * ref.frame][72 * row + 3 * ref.joint + c];
            EXPECT_NEAR(jac[b][3 * row + c], expected, 1e-6 * (1.0 + std::abs(expected)))
                << "sensor " << s << " frame " << ref.frame << " joint " << ref.joint;
          }
        }
      }
    }
  }
}

TEST(PosePriorTerm, HandComputedValueAndJacobian) {
  PosePrior prior = testing::SimplePrior(0.5);
  PosePriorJoint& knee = prior.joints[4];  // parent: left hip (1)
  knee.mean = Eigen::Vector3d(0.5, 0.0, 0.0);
  knee.parent_gain = Eigen::Matrix3d::Identity() * 0.5;
  knee.sqrt_information = Eigen::Vector3d(2.0, 4.0, 8.0).asDiagonal();
  knee.lower = Eigen::Vector3d(-0.1, -0.2, -0.3);
  knee.upper = Eigen::Vector3d(2.0, 0.2, 0.3);
  prior.joints[1].mean = Eigen::Vector3d(0.2, 0.0, 0.0);
  std::unique_ptr<ceres::CostFunction> cost(PosePriorTerm::Create(prior, 4, 4.0, 0.1));
  const double theta[3] = {0.7, 0.3, -0.1}, parent[3] = {0.4, 0.0, 0.2};
  const double* params[] = {theta, parent};
  double r[6];
  ASSERT_TRUE(cost->Evaluate(params, r, nullptr));
  // e = θ − μ − A(θ_p − μ_p) = (0.7 − 0.5 − 0.1, 0.3, −0.1 − 0.1) = (0.1, 0.3, −0.2); √w = 2.
  EXPECT_NEAR(r[0], 2.0 * 2.0 * 0.1, 1e-12);
  EXPECT_NEAR(r[1], 2.0 * 4.0 * 0.3, 1e-12);
  EXPECT_NEAR(r[2], 2.0 * 8.0 * -0.2, 1e-12);
  // Limits: dof 1 is 0.1 above its upper bound 0.2 → 0.1 / 0.1 = 1; others inside.
  EXPECT_NEAR(r[3], 0.0, 1e-12);
  EXPECT_NEAR(r[4], 1.0, 1e-12);
  EXPECT_NEAR(r[5], 0.0, 1e-12);
  ceres::NumericDiffOptions nd;
  ceres::GradientChecker checker(cost.get(), static_cast<const std::vector<const ceres::Manifold*>*>(nullptr), nd);
  ceres::GradientChecker::ProbeResults results;
  EXPECT_TRUE(checker.Probe(params, 1e-7, &results)) << results.error_log;
}

TEST(TranslationSmoothnessTerm, HandComputedValue) {
  std::unique_ptr<ceres::CostFunction> cost(TranslationSmoothnessTerm::Create(60.0, 2.0));
  const double a[3] = {0.0, 0.0, 0.0}, b[3] = {0.02, -0.01, 0.0};
  const double* params[] = {a, b};
  double r[3];
  ASSERT_TRUE(cost->Evaluate(params, r, nullptr));
  EXPECT_NEAR(r[0], 0.02 * 60.0 / 2.0, 1e-12);
  EXPECT_NEAR(r[1], -0.01 * 60.0 / 2.0, 1e-12);
}

// A joint turning about a fixed axis with angle 0.1 + 0.2 t + 0.5 α t²/2 at 60 Hz: the second
// difference is α Δt², so the residual is α / σ along the axis; a constant rate gives 0.
TEST(PoseAccelerationTerm, HandComputedValue) {
  std::unique_ptr<ceres::CostFunction> cost(PoseAccelerationTerm::Create(60.0, 50.0));
  const Eigen::Vector3d axis = Eigen::Vector3d(1, 2, 2) / 3.0;
  const double dt = 1.0 / 60.0, alpha = 30.0;  // rad/s²
  Eigen::Vector3d th[3];
  for (int k = 0; k < 3; ++k) {
    const double t = k * dt;
    th[k] = (0.1 + 0.2 * t + 0.5 * alpha * t * t) * axis;
  }
  const double* params[] = {th[0].data(), th[1].data(), th[2].data()};
  Eigen::Vector3d r;
  ASSERT_TRUE(cost->Evaluate(params, r.data(), nullptr));
  EXPECT_LT((r - alpha / 50.0 * axis).norm(), 1e-9);
  for (int k = 0; k < 3; ++k) th[k] = (0.1 + 0.2 * k * dt) * axis;
  ASSERT_TRUE(cost->Evaluate(params, r.data(), nullptr));
  EXPECT_LT(r.norm(), 1e-12);
  // A constant-rate rotation about another axis, on top of a fixed rotation near π: R_k =
  // R_0 Exp(k ω dt). The axis-angle vectors of R_k are far from a straight line (and wrap at
  // π), but the relative steps are equal: no acceleration.
  const Eigen::Matrix3d r0 = ExpSO3(Eigen::Vector3d(0.0, 3.1, 0.0));
  const Eigen::Vector3d omega(2.0, -1.0, 0.5);  // rad/s
  for (int k = 0; k < 3; ++k) th[k] = LogSO3(Eigen::Matrix3d(r0 * ExpSO3(Eigen::Vector3d(k * dt * omega))));
  ASSERT_TRUE(cost->Evaluate(params, r.data(), nullptr));
  EXPECT_LT(r.norm(), 1e-7);
  EXPECT_GT((th[0] - 2.0 * th[1] + th[2]).norm() * 3600.0 / 50.0, 0.05);  // a θ second difference: 0.075
  // Its Jacobians agree with central differences.
  double jacobian[3][9];
  double* jacobians[] = {jacobian[0], jacobian[1], jacobian[2]};
  ASSERT_TRUE(cost->Evaluate(params, r.data(), jacobians));
  for (int block = 0; block < 3; ++block) {
    for (int i = 0; i < 3; ++i) {
      Eigen::Vector3d plus[3] = {th[0], th[1], th[2]}, minus[3] = {th[0], th[1], th[2]};
      plus[block][i] += 1e-6;
      minus[block][i] -= 1e-6;
      const double* p_params[] = {plus[0].data(), plus[1].data(), plus[2].data()};
      const double* m_params[] = {minus[0].data(), minus[1].data(), minus[2].data()};
      Eigen::Vector3d rp, rm;
      ASSERT_TRUE(cost->Evaluate(p_params, rp.data(), nullptr));
      ASSERT_TRUE(cost->Evaluate(m_params, rm.data(), nullptr));
      const Eigen::Vector3d numeric = (rp - rm) / 2e-6;
      for (int row = 0; row < 3; ++row) {
        EXPECT_NEAR(jacobian[block][row * 3 + i], numeric[row], 1e-4 * (1.0 + std::abs(numeric[row])));
      }
    }
  }
}

TEST(SoSo3Jacobians, MatchFiniteDifferences) {
  std::mt19937 rng(13);
  for (double angle : {1e-5, 0.3, 2.0, 3.0}) {
    const Eigen::Vector3d phi = angle * testing::RandomUnitVector(&rng);
    const Eigen::Matrix3d jr = RightJacobianSO3(phi), jl_inv = InverseLeftJacobianSO3(phi);
    for (int i = 0; i < 3; ++i) {
      const double h = 1e-6;
      Eigen::Vector3d d = Eigen::Vector3d::Zero();
      d[i] = h;
      // Exp(φ)ᵀ Exp(φ + d) ≈ Exp(J_r d)
      const Eigen::Vector3d right = LogSO3(Eigen::Matrix3d(ExpSO3(phi).transpose() * ExpSO3(phi + d)));
      EXPECT_LT((right / h - jr.col(i)).norm(), 1e-5) << angle;
      // Log(Exp(d) Exp(φ)) ≈ φ + J_l⁻¹ d
      const Eigen::Vector3d left = LogSO3(Eigen::Matrix3d(ExpSO3(d) * ExpSO3(phi)));
      EXPECT_LT(((left - phi) / h - jl_inv.col(i)).norm(), 1e-4) << angle;
    }
  }
}

}  // namespace
}  // namespace vipcap
