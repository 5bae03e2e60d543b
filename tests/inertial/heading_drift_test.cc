// Heading drift (inertial/heading_drift.h) and its use in the SIP costs: knot layout and
// interpolation, hand-computed residuals with a known δ, the hand-derived heading Jacobians
// against autodiff twins and finite differences (rotations near π included), SIP's costs
// unchanged without heading, and a small solve that recovers a known δ from measurements that
// carry it while the poses are known.
#include <gtest/gtest.h>

#include <ceres/gradient_checker.h>

#include <memory>
#include <random>

#include "core/error.h"
#include "inertial/heading_drift.h"
#include "inertial/sip.h"
#include "inertial/sip_terms.h"
#include "sip_test_util.h"
#include "test_util.h"

namespace vipcap {
namespace {

using testing::RandomPose;
using testing::SipSixSensors;
using testing::SixSensorSetup;

std::vector<double*> KinematicBlocks(const std::vector<KinematicsCache::BlockRef>& refs,
                                     BodySequence* state) {
  std::vector<double*> blocks;
  for (const auto& r : refs) {
    blocks.push_back(r.joint < 0 ? state->trans_at(r.frame) : state->joint_at(r.frame, r.joint));
  }
  return blocks;
}

template <typename Cost>
std::vector<double*> AllBlocks(const Cost& cost, BodySequence* state) {
  std::vector<double*> blocks = KinematicBlocks(cost.blocks(), state);
  for (double* k : cost.heading_blocks()) blocks.push_back(k);
  return blocks;
}

TEST(HeadingDrift, KnotLayoutAndInterpolation) {
  EXPECT_EQ(HeadingDrift::NumKnots(0, 60), 0);
  EXPECT_EQ(HeadingDrift::NumKnots(1, 60), 1);
  EXPECT_EQ(HeadingDrift::NumKnots(61, 60), 2);   // frames 0..60: knots at 0 and 60
  EXPECT_EQ(HeadingDrift::NumKnots(62, 60), 3);   // frame 61 needs a knot at 120
  EXPECT_EQ(HeadingDrift::NumKnots(10, 1), 10);   // a knot per frame
  HeadingDrift d = HeadingDrift::Zero(2, 25, 10);  // knots at 0, 10, 20, 30
  ASSERT_EQ(d.num_knots(), 4);
  ASSERT_EQ(d.num_sensors(), 2);
  EXPECT_TRUE(d.Check());
  d.knots[1] = {0.1, 0.3, -0.2, 0.6};
  EXPECT_DOUBLE_EQ(d.At(1, 0), 0.1);
  EXPECT_DOUBLE_EQ(d.At(1, 10), 0.3);
  EXPECT_NEAR(d.At(1, 5), 0.2, 1e-15);               // halfway between 0.1 and 0.3
  EXPECT_NEAR(d.At(1, 12), 0.8 * 0.3 + 0.2 * -0.2, 1e-15);
  EXPECT_NEAR(d.At(1, 24), 0.6 * -0.2 + 0.4 * 0.6, 1e-15);  // last frame uses the last knot
  EXPECT_DOUBLE_EQ(d.At(0, 13), 0.0);
  const HeadingRef at_knot = MakeHeadingRef(&d, 1, 20);
  EXPECT_EQ(at_knot.knot0, &d.knots[1][2]);
  EXPECT_EQ(at_knot.knot1, nullptr);
  EXPECT_EQ(at_knot.weight1, 0.0);
  const HeadingRef between = MakeHeadingRef(&d, 1, 24);
  EXPECT_EQ(between.knot0, &d.knots[1][2]);
  EXPECT_EQ(between.knot1, &d.knots[1][3]);
  EXPECT_DOUBLE_EQ(between.weight1, 0.4);
  d.knots[0].pop_back();
  EXPECT_FALSE(d.Check());
}

// An empty row: that sensor's drift is not estimated (the fusion's heading_sensors): δ = 0,
// no knots to reference, and the sizes still check.
TEST(HeadingDrift, EmptyRowIsNotEstimated) {
  HeadingDrift d = HeadingDrift::Zero(2, 25, 10);
  d.knots[0].clear();
  d.knots[1] = {0.1, 0.3, -0.2, 0.6};
  EXPECT_TRUE(d.Check());
  EXPECT_FALSE(d.Estimated(0));
  EXPECT_TRUE(d.Estimated(1));
  EXPECT_EQ(d.At(0, 12), 0.0);
  EXPECT_NEAR(d.At(1, 5), 0.2, 1e-15);
  EXPECT_THROW(MakeHeadingRef(&d, 0, 3), Error);
}

TEST(HeadingDrift, OneRowIsSharedByEverySensor) {
  HeadingDrift d = HeadingDrift::Zero(1, 25, 10);  // per person (FusionOptions::heading_per_person)
  d.knots[0] = {0.1, 0.3, -0.2, 0.6};
  for (int s : {0, 3, 5}) {
    EXPECT_EQ(d.Row(s), 0);
    EXPECT_NEAR(d.At(s, 5), 0.2, 1e-15);
    EXPECT_EQ(MakeHeadingRef(&d, s, 24).knot1, &d.knots[0][3]);
  }
  EXPECT_THROW(d.Row(-1), Error);
  const HeadingDrift two = HeadingDrift::Zero(2, 25, 10);  // per sensor: no sharing
  EXPECT_EQ(two.Row(1), 1);
  EXPECT_THROW(two.Row(2), Error);
}

TEST(HeadingTerms, HandComputedValues) {
  std::unique_ptr<ceres::CostFunction> smooth(HeadingSmoothnessTerm::Create(0.5));
  const double a = 0.1, b = 0.4, c = 0.2;
  const double* p3[] = {&a, &b, &c};
  double r;
  ASSERT_TRUE(smooth->Evaluate(p3, &r, nullptr));
  EXPECT_NEAR(r, (0.1 - 0.8 + 0.2) / 0.5, 1e-15);
  std::unique_ptr<ceres::CostFunction> prior(HeadingPriorTerm::Create(2.0));
  const double* p1[] = {&b};
  ASSERT_TRUE(prior->Evaluate(p1, &r, nullptr));
  EXPECT_NEAR(r, 0.2, 1e-15);
  // Ry turns z towards x (right-handed about +y).
  EXPECT_LT((RotationAboutY(0.5 * rotation_internal::kPi) * Eigen::Vector3d::UnitZ() -
             Eigen::Vector3d::UnitX()).norm(), 1e-15);
  EXPECT_LT((RotationAboutY(0.7) - ExpSO3(Eigen::Vector3d(0.0, 0.7, 0.0))).norm(), 1e-15);
}

TEST(OrientationCostHeading, HandComputedValue) {
  // Zero pose: every bone is aligned with F^G, B = I. A measurement that drifted by δ,
  // global_from_sensor = Ry(δ)ᵀ, is corrected back to I: r = 0. An undrifted measurement I
  // corrected by δ gives r = Log(Ry(δ)ᵀ)/σ = (0, −δ, 0)/σ.
  const BodySetup& setup = SixSensorSetup();
  BodySequence state(30);
  KinematicsCache cache(setup, &state);
  HeadingDrift drift = HeadingDrift::Zero(setup.num_sensors(), 30, 10);
  drift.knots[4] = {0.1, 0.3, 0.0, 0.0};
  const int t = 5;  // w = 0.5: δ = 0.2
  const double delta = 0.2, sigma = 0.05;
  const HeadingRef ref = MakeHeadingRef(&drift, 4, t);
  const Eigen::Matrix3d I = Eigen::Matrix3d::Identity();
  OrientationCost drifted(&cache, t, 4, RotationAboutY(delta).transpose(), I, sigma, &ref);
  ASSERT_EQ(drifted.parameter_block_sizes().size(), drifted.blocks().size() + 2);
  std::vector<double*> blocks = AllBlocks(drifted, &state);
  Eigen::Vector3d r;
  ASSERT_TRUE(drifted.Evaluate(blocks.data(), r.data(), nullptr));
  EXPECT_LT(r.norm(), 1e-14);
  OrientationCost clean(&cache, t, 4, I, I, sigma, &ref);
  ASSERT_TRUE(clean.Evaluate(blocks.data(), r.data(), nullptr));
  EXPECT_LT((r - Eigen::Vector3d(0.0, -delta / sigma, 0.0)).norm(), 1e-12);
  // At a knot only knot0 is a parameter.
  const HeadingRef at_knot = MakeHeadingRef(&drift, 4, 10);
  OrientationCost k(&cache, 10, 4, I, I, sigma, &at_knot);
  EXPECT_EQ(k.parameter_block_sizes().size(), k.blocks().size() + 1);
  blocks = AllBlocks(k, &state);
  ASSERT_TRUE(k.Evaluate(blocks.data(), r.data(), nullptr));
  EXPECT_LT((r - Eigen::Vector3d(0.0, -0.3 / sigma, 0.0)).norm(), 1e-12);
}

TEST(OrientationCostHeading, ZeroHeadingIsSipsCost) {
  const BodySetup& setup = SixSensorSetup();
  std::mt19937 rng(17);
  BodySequence state(1);
  std::vector<double> pose = RandomPose(&rng, 0.8);
  std::copy(pose.begin(), pose.end(), state.pose_at(0));
  KinematicsCache cache(setup, &state);
  HeadingDrift drift = HeadingDrift::Zero(setup.num_sensors(), 1, 10);
  for (int s = 0; s < setup.num_sensors(); ++s) {
    const Eigen::Matrix3d B = testing::RandomRotation(&rng), G = testing::RandomRotation(&rng);
    const HeadingRef ref = MakeHeadingRef(&drift, s, 0);
    OrientationCost plain(&cache, 0, s, G, B, 0.1), with(&cache, 0, s, G, B, 0.1, &ref);
    EXPECT_EQ(plain.parameter_block_sizes().size(), plain.blocks().size());
    std::vector<double*> bp = KinematicBlocks(plain.blocks(), &state), bw = AllBlocks(with, &state);
    std::vector<std::vector<double>> jp(bp.size(), std::vector<double>(9)), jw(bw.size(), std::vector<double>(9));
    std::vector<double*> pp, pw;
    for (auto& j : jp) pp.push_back(j.data());
    for (auto& j : jw) pw.push_back(j.data());
    double rp[3], rw[3];
    ASSERT_TRUE(plain.Evaluate(bp.data(), rp, pp.data()));
    ASSERT_TRUE(with.Evaluate(bw.data(), rw, pw.data()));
    for (int c = 0; c < 3; ++c) EXPECT_EQ(rp[c], rw[c]);
    for (size_t b = 0; b < bp.size(); ++b) EXPECT_EQ(jp[b], jw[b]);
  }
}

TEST(OrientationCostHeading, JacobianMatchesTwinAndFiniteDifferences) {
  const BodySetup& setup = SixSensorSetup();
  std::mt19937 rng(19);
  for (int trial = 0; trial < 3; ++trial) {
    BodySequence state(20);
    std::vector<double> pose = RandomPose(&rng, trial == 2 ? 3.1 : 0.8);
    const int t = 7;
    std::copy(pose.begin(), pose.end(), state.pose_at(t));
    KinematicsCache cache(setup, &state);
    HeadingDrift drift = HeadingDrift::Zero(setup.num_sensors(), 20, 5);  // t = 7: w = 0.4
    for (auto& k : drift.knots) {
      for (double& x : k) x = std::uniform_real_distribution<double>(-1.0, 1.0)(rng);
    }
    for (int s = 0; s < setup.num_sensors(); ++s) {
      FrameKinematics k;
      ComputeFrameKinematics(setup, state.pose_at(t), nullptr, false, &k);
      const Eigen::Matrix3d B = testing::RandomRotation(&rng);
      const double delta = drift.At(s, t);
      // Residual angle ~0.5 rad, or ~3.0 rad (near π) in the last trial.
      const double angle = trial == 2 ? 3.0 : 0.5;
      const Eigen::Vector3d e = angle * testing::RandomUnitVector(&rng);
      const Eigen::Matrix3d meas =
          RotationAboutY(delta).transpose() * k.world_rotation[setup.sensors[s].bone] * ExpSO3(e) * B;
      const HeadingRef ref = MakeHeadingRef(&drift, s, t);
      OrientationCost cost(&cache, t, s, meas, B, 0.1, &ref);
      std::vector<double*> blocks = AllBlocks(cost, &state);
      // GradientChecker differentiates with Ridders' method, whose first step (1e-2 relative)
      // would carry a residual at 3.0 rad across π, where Log jumps: start smaller.
      ceres::NumericDiffOptions nd;
      nd.ridders_relative_initial_step_size = 1e-4;
      ceres::GradientChecker checker(&cost, static_cast<const std::vector<const ceres::Manifold*>*>(nullptr), nd);
      ceres::GradientChecker::ProbeResults results;
      EXPECT_TRUE(checker.Probe(blocks.data(), 1e-6, &results)) << results.error_log;
      // Twin over (pose 72, knot0, knot1).
      auto* twin = new ceres::AutoDiffCostFunction<OrientationHeadingTwin, 3, 72, 1, 1>(
          new OrientationHeadingTwin{{&setup, setup.sensors[s].bone, B * meas.transpose(), 10.0},
                                     ref.weight1});
      std::unique_ptr<ceres::CostFunction> owner(twin);
      double r_twin[3], J_pose[3 * 72], J_k0[3], J_k1[3];
      double* jt[] = {J_pose, J_k0, J_k1};
      const double* tp[] = {state.pose_at(t), ref.knot0, ref.knot1};
      ASSERT_TRUE(twin->Evaluate(tp, r_twin, jt));
      std::vector<std::vector<double>> jac(blocks.size(), std::vector<double>(9));
      std::vector<double*> jp;
      for (auto& j : jac) jp.push_back(j.data());
      double r[3];
      ASSERT_TRUE(cost.Evaluate(blocks.data(), r, jp.data()));
      for (int c = 0; c < 3; ++c) EXPECT_NEAR(r[c], r_twin[c], 1e-10);
      const size_t n = cost.blocks().size();
      for (int row = 0; row < 3; ++row) {
        EXPECT_NEAR(jac[n][row], J_k0[row], 1e-8 * (1.0 + std::abs(J_k0[row]))) << "s " << s;
        EXPECT_NEAR(jac[n + 1][row], J_k1[row], 1e-8 * (1.0 + std::abs(J_k1[row]))) << "s " << s;
        for (size_t b = 0; b < n; ++b) {
          const int j = cost.blocks()[b].joint;
          for (int c = 0; c < 3; ++c) {
            EXPECT_NEAR(jac[b][3 * row + c], J_pose[72 * row + 3 * j + c], 1e-7);
          }
        }
      }
    }
  }
}

TEST(AccelerationCostHeading, HandComputedValue) {
  // Constant pose, translation with constant acceleration a: Δ²p·rate² = a exactly. A
  // measurement drifted by δ, a_meas = Ry(δ)ᵀ(a − g) + g, is corrected back: r = 0. An
  // undrifted a with δ = π/2 is compared with Ry(π/2) a = (a_z, a_y, −a_x).
  const BodySetup& setup = SixSensorSetup();
  const double rate = 60.0, sigma = 0.5;
  const Eigen::Vector3d a(0.4, -1.0, 2.0), g(0.0, -kStandardGravity, 0.0);
  BodySequence state(3);
  std::mt19937 rng(23);
  std::vector<double> pose = RandomPose(&rng, 0.5);
  for (int t = 0; t < 3; ++t) {
    std::copy(pose.begin(), pose.end(), state.pose_at(t));
    Eigen::Map<Eigen::Vector3d>(state.trans_at(t)) = 0.5 * a * (t / rate) * (t / rate);
  }
  KinematicsCache cache(setup, &state);
  cache.Update(false);
  HeadingDrift drift = HeadingDrift::Zero(setup.num_sensors(), 3, 1);  // a knot per frame
  const double delta = 0.7;
  drift.knots[2][1] = delta;
  HeadingRef ref = MakeHeadingRef(&drift, 2, 1);
  const Eigen::Vector3d drifted = RotationAboutY(delta).transpose() * (a - g) + g;
  AccelerationCost cost(&cache, 1, 2, drifted, rate, sigma, true, &ref);
  std::vector<double*> blocks = AllBlocks(cost, &state);
  ASSERT_EQ(blocks.size(), cost.blocks().size() + 1);
  Eigen::Vector3d r;
  ASSERT_TRUE(cost.Evaluate(blocks.data(), r.data(), nullptr));
  EXPECT_LT(r.norm(), 1e-6);
  drift.knots[2][1] = 0.5 * rotation_internal::kPi;
  AccelerationCost clean(&cache, 1, 2, a, rate, sigma, true, &ref);
  ASSERT_TRUE(clean.Evaluate(blocks.data(), r.data(), nullptr));
  EXPECT_LT((r - (a - Eigen::Vector3d(a.z(), a.y(), -a.x())) / sigma).norm(), 1e-6);
}

TEST(AccelerationCostHeading, JacobianMatchesTwinAndFiniteDifferences) {
  const BodySetup& setup = SixSensorSetup();
  std::mt19937 rng(29);
  const double rate = 60.0;
  for (int trial = 0; trial < 2; ++trial) {
    BodySequence state(9);
    const int t = 6;  // spacing 4: knots 4 and 8, w = 0.5
    for (int f = t - 1; f <= t + 1; ++f) {
      std::vector<double> pose = RandomPose(&rng, trial == 1 ? 3.1 : 0.8);
      std::copy(pose.begin(), pose.end(), state.pose_at(f));
      for (int c = 0; c < 3; ++c) state.trans_at(f)[c] = 0.1 * f + 0.01 * c;
    }
    KinematicsCache cache(setup, &state);
    cache.Update(true);
    HeadingDrift drift = HeadingDrift::Zero(setup.num_sensors(), 9, 4);
    for (auto& k : drift.knots) {
      for (double& x : k) x = std::uniform_real_distribution<double>(-2.0, 2.0)(rng);
    }
    for (int s = 0; s < setup.num_sensors(); ++s) {
      const Eigen::Vector3d meas(1.0, -2.0, 0.5);
      const HeadingRef ref = MakeHeadingRef(&drift, s, t);
      AccelerationCost cost(&cache, t, s, meas, rate, 1.0, true, &ref);
      std::vector<double*> blocks = AllBlocks(cost, &state);
      ceres::NumericDiffOptions nd;
      nd.relative_step_size = 1e-7;
      ceres::GradientChecker checker(&cost, static_cast<const std::vector<const ceres::Manifold*>*>(nullptr), nd);
      ceres::GradientChecker::ProbeResults results;
      EXPECT_TRUE(checker.Probe(blocks.data(), 1e-5, &results)) << results.error_log;
      auto* twin = new ceres::AutoDiffCostFunction<AccelerationHeadingTwin, 3, 72, 3, 72, 3, 72, 3, 1, 1>(
          new AccelerationHeadingTwin{{&setup, setup.sensors[s].vertex, meas, rate * rate, 1.0},
                                      ref.weight1, kStandardGravity});
      std::unique_ptr<ceres::CostFunction> owner(twin);
      std::vector<std::vector<double>> tj(8);
      std::vector<double*> tjp;
      for (int i = 0; i < 8; ++i) {
        tj[i].resize(i >= 6 ? 3 : (i % 2 == 0 ? 3 * 72 : 9));
        tjp.push_back(tj[i].data());
      }
      const double* tp[] = {state.pose_at(t - 1), state.trans_at(t - 1), state.pose_at(t),
                            state.trans_at(t),     state.pose_at(t + 1), state.trans_at(t + 1),
                            ref.knot0,             ref.knot1};
      double r_twin[3];
      ASSERT_TRUE(twin->Evaluate(tp, r_twin, tjp.data()));
      std::vector<std::vector<double>> jac(blocks.size(), std::vector<double>(9));
      std::vector<double*> jp;
      for (auto& j : jac) jp.push_back(j.data());
      double r[3];
      ASSERT_TRUE(cost.Evaluate(blocks.data(), r, jp.data()));
      for (int c = 0; c < 3; ++c) EXPECT_NEAR(r[c], r_twin[c], 1e-7 * (1.0 + std::abs(r[c])));
      const size_t n = cost.blocks().size();
      for (int row = 0; row < 3; ++row) {
        EXPECT_NEAR(jac[n][row], tj[6][row], 1e-9 * (1.0 + std::abs(tj[6][row])));
        EXPECT_NEAR(jac[n + 1][row], tj[7][row], 1e-9 * (1.0 + std::abs(tj[7][row])));
      }
      for (size_t b = 0; b < n; ++b) {
        const auto& ref_b = cost.blocks()[b];
        const int i = ref_b.frame - (t - 1);
        for (int row = 0; row < 3; ++row) {
          for (int c = 0; c < 3; ++c) {
            const double expected = ref_b.joint < 0 ? tj[2 * i + 1][3 * row + c]
                                                    : tj[2 * i][72 * row + 3 * ref_b.joint + c];
            EXPECT_NEAR(jac[b][3 * row + c], expected, 1e-6 * (1.0 + std::abs(expected)));
          }
        }
      }
    }
  }
}

// Measurements of known poses drifted by a known δ_s(t) (constant, or a ramp the piecewise
// linear knots represent exactly); poses and translations held: the knots recover δ.
TEST(HeadingDriftSolve, KnotsRecoverTheDrift) {
  const BodySetup& setup = SixSensorSetup();
  const double rate = 60.0;
  const int N = 25, S = setup.num_sensors();
  const BodySequence truth = testing::SmoothMotion(setup, N, rate, 31);
  std::mt19937 rng(37);
  std::vector<Eigen::Matrix3d> B;
  for (int s = 0; s < S; ++s) B.push_back(testing::RandomRotation(&rng));
  const SipMeasurements clean = testing::MeasurementsOf(setup, truth, rate, B);
  for (int ramp = 0; ramp < 2; ++ramp) {
    auto true_delta = [&](int s, int t) {
      return (0.15 * s - 0.4) + (ramp ? 0.01 * (s + 1) * t : 0.0);
    };
    SipMeasurements m = clean;
    const Eigen::Vector3d g(0.0, -kStandardGravity, 0.0);
    for (int s = 0; s < S; ++s) {
      for (int t = 0; t < N; ++t) {
        const Eigen::Matrix3d Ryt = RotationAboutY(true_delta(s, t)).transpose();
        m.global_from_sensor[s][t] = Ryt * clean.global_from_sensor[s][t];
        m.acc_in_global[s][t] = Ryt * (clean.acc_in_global[s][t] - g) + g;
      }
    }
    BodySequence state = truth;
    HeadingDrift drift = HeadingDrift::Zero(S, N, 8);  // knots at 0, 8, 16, 24
    KinematicsCache cache(setup, &state);
    ceres::Problem::Options po;
    po.evaluation_callback = &cache;
    ceres::Problem problem(po);
    const int n_ori = AddOrientationTerms(cache, m, 0.02, &state, &problem, &drift);
    const int n_acc = AddAccelerationTerms(cache, m, 0.5, true, &state, &problem, &drift);
    const int n_head = AddHeadingDriftTerms(0.05, 10.0, &drift, &problem);
    EXPECT_EQ(n_ori, S * N);
    EXPECT_EQ(n_acc, S * (N - 2));
    EXPECT_EQ(n_head, S * (2 + 4));  // 2 second differences + 4 priors per sensor
    for (int t = 0; t < N; ++t) {
      for (int j = 0; j < 24; ++j) {
        if (problem.HasParameterBlock(state.joint_at(t, j))) {
          problem.SetParameterBlockConstant(state.joint_at(t, j));
        }
      }
      if (problem.HasParameterBlock(state.trans_at(t))) {
        problem.SetParameterBlockConstant(state.trans_at(t));
      }
    }
    ceres::Solver::Options options;
    options.linear_solver_type = ceres::DENSE_QR;
    options.max_num_iterations = 20;
    options.function_tolerance = 1e-14;
    options.gradient_tolerance = 1e-14;
    options.parameter_tolerance = 1e-14;
    ceres::Solver::Summary summary;
    ceres::Solve(options, &problem, &summary);
    ASSERT_TRUE(summary.IsSolutionUsable()) << summary.BriefReport();
    // The priors (σ = 10 rad) and, for the ramp, nothing else pull away from δ: recovery to the
    // prior's bias, |δ| · (0.02/10)² ≲ 1e-5 rad.
    for (int s = 0; s < S; ++s) {
      for (int k = 0; k < drift.num_knots(); ++k) {
        EXPECT_NEAR(drift.knots[s][k], true_delta(s, 8 * k), 1e-4) << "ramp " << ramp << " s " << s;
      }
    }
    // The poses did not move.
    EXPECT_EQ(state.pose, truth.pose);
  }
}

// Builders without heading add exactly SIP's blocks (the banded solver and SolveSip rely on it).
TEST(HeadingDriftBuilders, NullHeadingKeepsSipsBlocks) {
  const BodySetup& setup = SixSensorSetup();
  const int N = 5;
  const BodySequence truth = testing::SmoothMotion(setup, N, 60.0, 41);
  std::vector<Eigen::Matrix3d> B(setup.num_sensors(), Eigen::Matrix3d::Identity());
  const SipMeasurements m = testing::MeasurementsOf(setup, truth, 60.0, B);
  BodySequence state = truth;
  KinematicsCache cache(setup, &state);
  ceres::Problem::Options po;
  po.evaluation_callback = &cache;
  ceres::Problem plain(po);
  AddOrientationTerms(cache, m, 0.02, &state, &plain);
  AddAccelerationTerms(cache, m, 0.5, true, &state, &plain);
  const int expected_blocks = N * (setup.num_active() + 1);  // active joints + translation
  EXPECT_EQ(plain.NumParameterBlocks(), expected_blocks);
  HeadingDrift drift = HeadingDrift::Zero(setup.num_sensors(), N, 2);
  KinematicsCache cache2(setup, &state);
  ceres::Problem::Options po2;
  po2.evaluation_callback = &cache2;
  ceres::Problem with(po2);
  AddOrientationTerms(cache2, m, 0.02, &state, &with, &drift);
  AddAccelerationTerms(cache2, m, 0.5, true, &state, &with, &drift);
  EXPECT_EQ(with.NumParameterBlocks(), expected_blocks + setup.num_sensors() * drift.num_knots());
  EXPECT_EQ(with.NumResidualBlocks(), plain.NumResidualBlocks());
  double cost_plain = 0.0, cost_with = 0.0;
  plain.Evaluate(ceres::Problem::EvaluateOptions(), &cost_plain, nullptr, nullptr, nullptr);
  with.Evaluate(ceres::Problem::EvaluateOptions(), &cost_with, nullptr, nullptr, nullptr);
  EXPECT_NEAR(cost_plain, cost_with, 1e-9 * (1.0 + cost_plain));
}

}  // namespace
}  // namespace vipcap
