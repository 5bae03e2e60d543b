// Per-joint position uncertainty (fusion/uncertainty.h) on a small real problem: SIP's
// orientation and acceleration terms (inertial/sip.h builders) on the built-in body with the six
// SIP sensors, a per-frame pose prior and translation smoothness, 20 frames at 60 Hz.
//
// Every term is written as a pseudo-observation whose noise the Monte Carlo test can draw:
// orientation measurements are rotated by Exp(σ n), accelerations shifted by σ n, the prior's
// mean of each (frame, joint) and the smoothness term's velocity shifted likewise (n ~ N(0, I)).
// With the noise-free observations the truth is the exact minimum (every residual 0), so the
// Gauss–Newton covariance at the truth is the covariance of the estimator to first order.
#include <gtest/gtest.h>

#include <Eigen/Cholesky>
#include <ceres/ceres.h>

#include <cmath>
#include <memory>
#include <random>

#include "body/lbs.h"
#include "core/rotation.h"
#include "fusion/uncertainty.h"
#include "inertial/body_kinematics.h"
#include "inertial/sip.h"
#include "inertial/sip_terms.h"
#include "inertial/sip_test_util.h"
#include "test_util.h"

namespace vipcap {
namespace {

constexpr double kRate = 60.0;
constexpr double kDeg = rotation_internal::kPi / 180.0;
constexpr int kFrames = 20;
// The Monte Carlo test's noise: Sigmas' SIP-like values × 1e-3. The Gauss–Newton covariance is
// the estimator's covariance to first order in the noise; with SIP's σ's and noise drawn
// independently per frame on the prior's mean, the acceleration terms (σ/rate² ≈ 0.06 mm per
// frame²) see the second-order position change of the rotations (~½ δθ² · lever) at tens of
// σ: the first Gauss–Newton step from the truth multiplies the cost by 100 and the scatter of
// the whitened parameters exceeds the prediction by ~25% (measured). Both effects scale with
// the noise; at 1e-3 GN converges in 2–3 steps and they are ~1e-3.
constexpr double kSmallNoise = 1e-3;

struct Sigmas {
  double orientation_rad = 0.5 * kDeg;
  double acceleration_mps2 = 0.2;
  double prior_rad = 0.15;
  double velocity_mps = 1.0;
  double anchor_m = 0.02;         // position observations of trans_t + u (shared block u)
  double anchor_prior_m = 0.05;   // prior of u around 0
  Sigmas Scaled(double f) const {
    return {orientation_rad * f, acceleration_mps2 * f, prior_rad * f, velocity_mps * f,
            anchor_m * f, anchor_prior_m * f};
  }
};

// Translation smoothness as a pseudo-observation: r = scale (b − a) − offset.
struct SmoothnessObservation {
  double scale;
  Eigen::Vector3d offset;
  template <typename T>
  bool operator()(const T* a, const T* b, T* r) const {
    for (int c = 0; c < 3; ++c) r[c] = scale * (b[c] - a[c]) - offset[c];
    return true;
  }
};

// A position observation of the root through a shared offset: r = (trans + u − obs) / σ (the
// shape of a camera-derived position: a per-frame term sharing one global block).
struct AnchorObservation {
  Eigen::Vector3d observed;
  double inv_sigma;
  template <typename T>
  bool operator()(const T* trans, const T* u, T* r) const {
    for (int c = 0; c < 3; ++c) r[c] = inv_sigma * (trans[c] + u[c] - observed[c]);
    return true;
  }
};

struct UPrior {
  Eigen::Vector3d observed;
  double inv_sigma;
  template <typename T>
  bool operator()(const T* u, T* r) const {
    for (int c = 0; c < 3; ++c) r[c] = inv_sigma * (u[c] - observed[c]);
    return true;
  }
};

struct ProblemConfig {
  Sigmas sigma;
  bool hold_first_translation = true;  // SIP's gauge
  std::vector<int> anchor_frames;      // frames with an AnchorObservation (shared block u)
  bool huber_anchors = false;          // Huber loss (threshold 1σ) on the anchors, and the
                                       // first anchor an outlier (10σ off)
  double first_anchor_sigma_factor = 1.0;  // multiplies the first anchor's σ
};

// One person's terms of the file comment around `truth`, its state started at `start`;
// noise == nullptr: exact observations. The cache must be (part of) the problem's evaluation
// callback; AddTo adds the terms, `anchor` is the shared block of the anchor terms.
class PersonTerms {
 public:
  PersonTerms(const BodySetup& setup, const BodySequence& truth, const BodySequence& start)
      : state(start), cache(setup, &state, 2), setup_(setup), truth_(truth) {}
  PersonTerms(const PersonTerms&) = delete;
  PersonTerms& operator=(const PersonTerms&) = delete;

  void AddTo(const ProblemConfig& config, std::mt19937* noise, double* anchor,
             ceres::Problem* problem) {
    const BodySetup& setup = setup_;
    const BodySequence& truth = truth_;
    const int F = truth.num_frames;
    std::normal_distribution<double> normal(0.0, 1.0);
    auto n3 = [&] {
      return noise ? Eigen::Vector3d(normal(*noise), normal(*noise), normal(*noise))
                   : Eigen::Vector3d::Zero().eval();
    };
    const Sigmas& sg = config.sigma;
    m_ = testing::MeasurementsOf(setup, truth, kRate,
                                 std::vector<Eigen::Matrix3d>(setup.num_sensors(),
                                                              Eigen::Matrix3d::Identity()));
    for (int s = 0; s < setup.num_sensors(); ++s) {
      for (int t = 0; t < F; ++t) {
        m_.global_from_sensor[s][t] =
            ExpSO3(Eigen::Vector3d(sg.orientation_rad * n3())) * m_.global_from_sensor[s][t];
        m_.acc_in_global[s][t] += sg.acceleration_mps2 * n3();
      }
    }
    for (int t = 0; t < F; ++t) {
      for (int j : setup.ActiveJoints()) problem->AddParameterBlock(state.joint_at(t, j), 3);
      problem->AddParameterBlock(state.trans_at(t), 3);
    }
    AddOrientationTerms(cache, m_, sg.orientation_rad, &state, problem);
    AddAccelerationTerms(cache, m_, sg.acceleration_mps2, true, &state, problem);
    for (int t = 0; t < F; ++t) {
      for (int j = 1; j < 24; ++j) {
        if (!setup.active[j]) continue;
        PosePriorJoint pj;
        pj.mean = Eigen::Map<const Eigen::Vector3d>(truth.joint_at(t, j)) + sg.prior_rad * n3();
        pj.sqrt_information = Eigen::Matrix3d::Identity() / sg.prior_rad;
        auto* term = new PosePriorTerm(pj, 1.0, 1.0);
        term->inv_limit_sigma = 0.0;  // no limit rows
        problem->AddResidualBlock(new ceres::AutoDiffCostFunction<PosePriorTerm, 6, 3, 3>(term),
                                  nullptr, state.joint_at(t, j), zero_);
      }
    }
    problem->SetParameterBlockConstant(zero_);
    const double scale = kRate / sg.velocity_mps;
    for (int t = 0; t + 1 < F; ++t) {
      const Eigen::Vector3d v = Eigen::Map<const Eigen::Vector3d>(truth.trans_at(t + 1)) -
                                Eigen::Map<const Eigen::Vector3d>(truth.trans_at(t));
      problem->AddResidualBlock(
          new ceres::AutoDiffCostFunction<SmoothnessObservation, 3, 3, 3>(
              new SmoothnessObservation{scale, scale * v + n3()}),
          nullptr, state.trans_at(t), state.trans_at(t + 1));
    }
    for (size_t k = 0; k < config.anchor_frames.size(); ++k) {
      const int t = config.anchor_frames[k];
      Eigen::Vector3d obs = Eigen::Map<const Eigen::Vector3d>(truth.trans_at(t)) + sg.anchor_m * n3();
      if (config.huber_anchors && k == 0) obs.x() += 10.0 * sg.anchor_m;
      const double sigma = sg.anchor_m * (k == 0 ? config.first_anchor_sigma_factor : 1.0);
      problem->AddResidualBlock(new ceres::AutoDiffCostFunction<AnchorObservation, 3, 3, 3>(
                                    new AnchorObservation{obs, 1.0 / sigma}),
                                config.huber_anchors ? new ceres::HuberLoss(1.0) : nullptr,
                                state.trans_at(t), anchor);
    }
    if (config.hold_first_translation) problem->SetParameterBlockConstant(state.trans_at(0));
  }

  BodySequence state;
  KinematicsCache cache;

 private:
  const BodySetup& setup_;
  const BodySequence& truth_;
  SipMeasurements m_;
  double zero_[3] = {0.0, 0.0, 0.0};
};

// A prior on the shared anchor block (once per problem, if any person has anchor terms).
void AddAnchorPrior(const Sigmas& sg, std::mt19937* noise, double* anchor,
                    ceres::Problem* problem) {
  std::normal_distribution<double> normal(0.0, 1.0);
  Eigen::Vector3d n = Eigen::Vector3d::Zero();
  if (noise) n = Eigen::Vector3d(normal(*noise), normal(*noise), normal(*noise));
  problem->AddResidualBlock(new ceres::AutoDiffCostFunction<UPrior, 3, 3>(
                                new UPrior{sg.anchor_prior_m * n, 1.0 / sg.anchor_prior_m}),
                            nullptr, anchor);
}

// One person in its own problem.
class TestProblem {
 public:
  TestProblem(const BodySetup& setup, const BodySequence& truth, const BodySequence& start,
              const ProblemConfig& config, std::mt19937* noise)
      : person_(setup, truth, start), state(person_.state) {
    ceres::Problem::Options options;
    options.evaluation_callback = &person_.cache;
    options.manifold_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
    problem = std::make_unique<ceres::Problem>(options);
    person_.AddTo(config, noise, anchor_, problem.get());
    if (!config.anchor_frames.empty()) AddAnchorPrior(config.sigma, noise, anchor_, problem.get());
  }
  TestProblem(const TestProblem&) = delete;
  TestProblem& operator=(const TestProblem&) = delete;

  void Solve() {
    ceres::Solver::Options o;
    o.linear_solver_type = ceres::SPARSE_NORMAL_CHOLESKY;
    o.max_num_iterations = 30;
    // From the truth the problem is nearly linear: start as Gauss–Newton. (The default radius
    // damps the weakly observed translation drift, ~1e-6 of its diagonal, for many steps.)
    o.initial_trust_region_radius = 1e12;
    o.function_tolerance = 1e-10;
    o.gradient_tolerance = 1e-12;
    o.parameter_tolerance = 1e-10;
    o.num_threads = 1;
    o.logging_type = ceres::SILENT;
    ceres::Solver::Summary summary;
    ceres::Solve(o, problem.get(), &summary);
    ASSERT_NE(summary.termination_type, ceres::FAILURE) << summary.message;
  }

 private:
  PersonTerms person_;
  double anchor_[3] = {0.0, 0.0, 0.0};

 public:
  BodySequence& state;
  std::unique_ptr<ceres::Problem> problem;
};

const BodySetup& BodyOf() { return testing::SixSensorSetup(); }
const BodySequence& Truth() {
  static const BodySequence truth = testing::SmoothMotion(BodyOf(), kFrames, kRate, 7);
  return truth;
}

std::vector<int> AllFrames() {
  std::vector<int> f(kFrames);
  for (int t = 0; t < kFrames; ++t) f[t] = t;
  return f;
}

// The uncertainty of `p`; fails the test if it cannot be computed.
std::vector<FrameJointUncertainty> Uncertainty(TestProblem* p, const std::vector<int>& frames,
                                               const JointUncertaintyOptions& options) {
  std::vector<std::vector<FrameJointUncertainty>> result;
  JointUncertaintySummary summary;
  std::string reason;
  const bool ok = ComputeJointUncertainty(p->problem.get(), {{&BodyOf(), &p->state, frames}},
                                          options, &result, &summary, &reason);
  EXPECT_TRUE(ok) << reason;
  if (!ok) return {};
  EXPECT_EQ(result.size(), 1u);
  return result[0];
}

// Frame parameters (FrameParameterLayout) of `s` at frame t.
Eigen::VectorXd FrameParameters(const BodySequence& s, int t) {
  const std::vector<int> active = BodyOf().ActiveJoints();
  Eigen::VectorXd x(3 * active.size() + 3);
  for (size_t k = 0; k < active.size(); ++k) {
    x.segment<3>(3 * k) = Eigen::Map<const Eigen::Vector3d>(s.joint_at(t, active[k]));
  }
  x.tail<3>() = Eigen::Map<const Eigen::Vector3d>(s.trans_at(t));
  return x;
}

Eigen::Matrix<double, 24, 3> JointPositions(const BodySequence& s, int t) {
  Eigen::Matrix<double, 24, 3> c;
  JointPositionJacobian(BodyOf(), s.pose_at(t), s.trans_at(t), &c, nullptr);
  return c;
}

TEST(Uncertainty, JointJacobianMatchesAutodiff) {
  std::mt19937 rng(3);
  const BodySetup& setup = BodyOf();
  std::vector<double> pose = testing::RandomPose(&rng, 0.8);
  // A chain joint near π, where J_r varies fastest.
  const Eigen::Vector3d axis = testing::RandomUnitVector(&rng);
  Eigen::Map<Eigen::Vector3d>(pose.data() + 3 * 9) = (rotation_internal::kPi - 0.05) * axis;
  const double trans[3] = {0.3, -0.2, 1.1};
  Eigen::Matrix<double, 24, 3> c;
  Eigen::Matrix<double, 72, Eigen::Dynamic> G;
  JointPositionJacobian(setup, pose.data(), trans, &c, &G);
  const std::vector<int> active = setup.ActiveJoints();
  ASSERT_EQ(G.cols(), 3 * static_cast<int>(active.size()) + 3);
  using Jet = ceres::Jet<double, 3>;
  std::vector<Jet> rest(setup.rest_joints.begin(), setup.rest_joints.end());
  for (size_t k = 0; k <= active.size(); ++k) {
    std::vector<Jet> jp(pose.begin(), pose.end());
    Jet jt[3] = {Jet(trans[0]), Jet(trans[1]), Jet(trans[2])};
    Jet* seeded = k < active.size() ? jp.data() + 3 * active[k] : jt;
    for (int a = 0; a < 3; ++a) seeded[a].v[a] = 1.0;
    std::vector<RigidTransform<Jet>> world(24);
    WorldFromJoints(*setup.model, jp.data(), rest.data(), jt, world.data());
    for (int i = 0; i < 24; ++i) {
      for (int r = 0; r < 3; ++r) {
        EXPECT_NEAR(c(i, r), world[i].translation[r].a, 1e-12);
        for (int a = 0; a < 3; ++a) {
          EXPECT_NEAR(G(3 * i + r, 3 * k + a), world[i].translation[r].v[a], 1e-10)
              << "joint " << i << " coordinate " << r << " block " << k << " component " << a;
        }
      }
    }
  }
}

// (a) The predicted covariance against the scatter of 40 noisy re-solves, at frame 10.
//   Whitened parameters: z = L⁻¹ e (Σ_t = LLᵀ, e = θ̂ − θ_true, d = 51 dof per sample) are
//   N(0, I) if Σ_t is right, so S₁ = Σ|z|² / (N d) has mean 1 and std √(2 / (N d)) = 0.031.
//   Joint positions: u = e_ia / σ_ia over the D joint axes with σ > 0; S₂ = Σ u² / (N D) has
//   mean 1 and variance 2 tr(Q²) / (N D²), Q = Cov(u) from the prediction (the joints move
//   together, so this is far above the iid 2 / (N D): std ≈ 0.12 here). Per joint i:
//   mean |e_i|² / tr C_i has mean 1 and std √(2 tr C_i²) / (tr C_i √N).
//   Tolerances: 4 std (a ~1e-4 two-sided tail each; 26 checks) plus 0.01 for the
//   linearisation (kSmallNoise: its effect is ~1e-3).
TEST(Uncertainty, MatchesMonteCarloScatter) {
  const int kSamples = 40, kFrame = 10;
  ProblemConfig config;
  config.sigma = config.sigma.Scaled(kSmallNoise);
  TestProblem exact(BodyOf(), Truth(), Truth(), config, nullptr);
  JointUncertaintyOptions options;
  options.keep_parameter_covariance = true;
  options.keep_joint_covariance = true;
  const std::vector<FrameJointUncertainty> u = Uncertainty(&exact, {kFrame}, options);
  ASSERT_EQ(u.size(), 1u);
  const Eigen::MatrixXd& sigma = u[0].parameter_covariance;
  const int d = static_cast<int>(sigma.rows());
  ASSERT_EQ(d, 3 * BodyOf().num_active() + 3);
  Eigen::LLT<Eigen::MatrixXd> llt(sigma);
  ASSERT_EQ(llt.info(), Eigen::Success);
  const double max_param_std = std::sqrt(sigma.diagonal().maxCoeff());
  EXPECT_LT(max_param_std, 1e-3) << "the test's linear regime (rad)";

  std::mt19937 rng(11);
  const Eigen::VectorXd x_true = FrameParameters(Truth(), kFrame);
  const Eigen::Matrix<double, 24, 3> c_true = JointPositions(Truth(), kFrame);
  double s1 = 0.0;
  std::vector<Eigen::Matrix<double, 24, 3>> position_errors;
  for (int n = 0; n < kSamples; ++n) {
    TestProblem noisy(BodyOf(), Truth(), Truth(), config, &rng);
    noisy.Solve();
    const Eigen::VectorXd e = FrameParameters(noisy.state, kFrame) - x_true;
    s1 += llt.matrixL().solve(e).squaredNorm();
    position_errors.push_back(JointPositions(noisy.state, kFrame) - c_true);
  }
  s1 /= kSamples * d;
  EXPECT_NEAR(s1, 1.0, 4.0 * std::sqrt(2.0 / (kSamples * d)) + 0.01) << "whitened parameters";

  // Joint positions: Q from the prediction, over the axes with σ > 0.
  Eigen::Matrix<double, 72, Eigen::Dynamic> G;
  JointPositionJacobian(BodyOf(), Truth().pose_at(kFrame), Truth().trans_at(kFrame), nullptr, &G);
  const Eigen::MatrixXd C = G * sigma * G.transpose();
  std::vector<int> axes;
  for (int i = 0; i < 24; ++i) {
    for (int a = 0; a < 3; ++a) {
      // The prediction's std is the root of the propagated variance.
      EXPECT_NEAR(u[0].joint_std_m(i, a), std::sqrt(C(3 * i + a, 3 * i + a)), 1e-12);
      if (u[0].joint_std_m(i, a) > 0.0) axes.push_back(3 * i + a);
    }
  }
  const int D = static_cast<int>(axes.size());
  ASSERT_EQ(D, 72);  // every joint moves with the free translation
  Eigen::MatrixXd Q(D, D);
  for (int a = 0; a < D; ++a) {
    for (int b = 0; b < D; ++b) {
      Q(a, b) = C(axes[a], axes[b]) / std::sqrt(C(axes[a], axes[a]) * C(axes[b], axes[b]));
    }
  }
  double s2 = 0.0;
  for (const auto& e : position_errors) {
    for (int a : axes) s2 += std::pow(e(a / 3, a % 3) / u[0].joint_std_m(a / 3, a % 3), 2);
  }
  s2 /= kSamples * D;
  const double s2_std = std::sqrt(2.0 * (Q * Q).trace() / (kSamples * double(D) * D));
  EXPECT_NEAR(s2, 1.0, 4.0 * s2_std + 0.01) << "pooled joint-axis statistic, std " << s2_std;
  for (int i = 0; i < 24; ++i) {
    const Eigen::Matrix3d& ci = u[0].joint_covariance[i];
    double mean_sq = 0.0;
    for (const auto& e : position_errors) mean_sq += e.row(i).squaredNorm();
    mean_sq /= kSamples;
    const double ratio = mean_sq / ci.trace();
    const double std = std::sqrt(2.0 * (ci * ci).trace() / kSamples) / ci.trace();
    EXPECT_NEAR(ratio, 1.0, 4.0 * std + 0.01)
        << "joint " << i << ": MC RMS " << std::sqrt(mean_sq) << " m, predicted "
        << std::sqrt(ci.trace()) << " m";
  }
}

// (b) Halving every σ (the prior's too) doubles every residual: the same minimum, J doubled, so
// every std halves (to round-off amplified by the conditioning of JᵀJ: 1e-7 relative). And the two algorithms (the selected inverse and ceres::Covariance) agree
// on a problem with a shared block (u of the anchor terms) and a free first translation.
TEST(Uncertainty, ScalesWithSigmaAndAgreesWithCeres) {
  ProblemConfig config;
  config.hold_first_translation = false;
  config.anchor_frames = {4, 15};
  TestProblem a(BodyOf(), Truth(), Truth(), config, nullptr);
  config.sigma = config.sigma.Scaled(0.5);
  TestProblem b(BodyOf(), Truth(), Truth(), config, nullptr);
  JointUncertaintyOptions options;
  options.keep_parameter_covariance = true;
  const auto ua = Uncertainty(&a, AllFrames(), options);
  const auto ub = Uncertainty(&b, AllFrames(), options);
  options.algorithm = CovarianceAlgorithm::kCeresSparseQr;
  const auto uc = Uncertainty(&a, AllFrames(), options);
  ASSERT_EQ(ua.size(), static_cast<size_t>(kFrames));
  ASSERT_EQ(ub.size(), ua.size());
  ASSERT_EQ(uc.size(), ua.size());
  double max_std = 0.0;
  for (int t = 0; t < kFrames; ++t) {
    EXPECT_EQ(ua[t].frame, t);
    const double scale = ua[t].joint_std_m.maxCoeff();
    max_std = std::max(max_std, scale);
    for (int i = 0; i < 24; ++i) {
      for (int c = 0; c < 3; ++c) {
        EXPECT_NEAR(ub[t].joint_std_m(i, c), 0.5 * ua[t].joint_std_m(i, c), 1e-7 * scale)
            << "frame " << t << " joint " << i;
        EXPECT_NEAR(uc[t].joint_std_m(i, c), ua[t].joint_std_m(i, c), 1e-6 * scale)
            << "frame " << t << " joint " << i;
      }
    }
    const double pscale = ua[t].parameter_covariance.cwiseAbs().maxCoeff();
    EXPECT_LT((uc[t].parameter_covariance - ua[t].parameter_covariance).cwiseAbs().maxCoeff(),
              1e-6 * pscale)
        << "frame " << t;
  }
  EXPECT_GT(max_std, 1e-3);  // something to compare: mm to cm here
  // A subset in any order gives exactly the full request's values.
  options.algorithm = CovarianceAlgorithm::kSelectedInverse;
  const auto subset = Uncertainty(&a, {17, 3}, options);
  ASSERT_EQ(subset.size(), 2u);
  EXPECT_EQ(subset[0].frame, 17);
  EXPECT_EQ(subset[1].frame, 3);
  EXPECT_EQ(subset[0].joint_std_m, ua[17].joint_std_m);
  EXPECT_EQ(subset[1].joint_std_m, ua[3].joint_std_m);
}

// Robust losses: J is reweighted as Ceres' solver does, the convention of ceres::Covariance too.
// Huber (threshold 1) at |r| = 10 (the outlier anchor): ρ′ = 1/|r| and ρ″ < 0, so Ceres scales
// the block's rows by √ρ′ (no curvature term): exactly a plain anchor with σ·√10.
TEST(Uncertainty, RobustLossReweightsLikeCeres) {
  ProblemConfig config;
  config.hold_first_translation = false;
  config.anchor_frames = {4, 15};
  config.huber_anchors = true;
  TestProblem p(BodyOf(), Truth(), Truth(), config, nullptr);
  config.huber_anchors = false;
  config.first_anchor_sigma_factor = std::sqrt(10.0);
  TestProblem equivalent(BodyOf(), Truth(), Truth(), config, nullptr);
  JointUncertaintyOptions options;
  const auto robust = Uncertainty(&p, {4, 10}, options);
  const auto expected = Uncertainty(&equivalent, {4, 10}, options);
  options.algorithm = CovarianceAlgorithm::kCeresSparseQr;
  const auto ceres_robust = Uncertainty(&p, {4, 10}, options);
  options.algorithm = CovarianceAlgorithm::kSelectedInverse;
  options.apply_loss_function = false;
  const auto plain = Uncertainty(&p, {4, 10}, options);
  ASSERT_EQ(robust.size(), 2u);
  ASSERT_EQ(expected.size(), 2u);
  ASSERT_EQ(ceres_robust.size(), 2u);
  ASSERT_EQ(plain.size(), 2u);
  for (int k = 0; k < 2; ++k) {
    const double scale = robust[k].joint_std_m.maxCoeff();
    // Two different roundings of the same JᵀJ: round-off amplified by its conditioning (pivot
    // ratios down to ~1e-8 here), as in the σ-scaling test.
    EXPECT_LT((robust[k].joint_std_m - expected[k].joint_std_m).cwiseAbs().maxCoeff(), 1e-7 * scale);
    EXPECT_LT((robust[k].joint_std_m - ceres_robust[k].joint_std_m).cwiseAbs().maxCoeff(),
              1e-6 * scale);
  }
  // Without the loss the outlier counts fully: the translation at frame 4 looks better known.
  EXPECT_LT(plain[0].joint_std_m(0, 0), 0.9 * robust[0].joint_std_m(0, 0));
}

// Right-multiplicative axis-angle steps, x ⊞ δ = Log(Exp(x) Exp(δ)) (the fusion's option).
class RightRotationManifold final : public ceres::Manifold {
 public:
  int AmbientSize() const override { return 3; }
  int TangentSize() const override { return 3; }
  bool Plus(const double* x, const double* delta, double* x_plus_delta) const override {
    const Eigen::Vector3d r = LogSO3(Eigen::Matrix3d(
        ExpSO3(Eigen::Vector3d(x[0], x[1], x[2])) * ExpSO3(Eigen::Vector3d(delta[0], delta[1], delta[2]))));
    for (int c = 0; c < 3; ++c) x_plus_delta[c] = r[c];
    return true;
  }
  bool PlusJacobian(const double* x, double* jacobian) const override {
    // ∂Log(Exp(x) Exp(δ))/∂δ at 0 = J_r(x)⁻¹ = J_l(−x)⁻¹.
    const Eigen::Matrix3d J = InverseLeftJacobianSO3(Eigen::Vector3d(-x[0], -x[1], -x[2]));
    Eigen::Map<Eigen::Matrix<double, 3, 3, Eigen::RowMajor>> out(jacobian);
    out = J;
    return true;
  }
  bool Minus(const double* y, const double* x, double* y_minus_x) const override {
    const Eigen::Vector3d r = LogSO3(Eigen::Matrix3d(
        ExpSO3(Eigen::Vector3d(x[0], x[1], x[2])).transpose() * ExpSO3(Eigen::Vector3d(y[0], y[1], y[2]))));
    for (int c = 0; c < 3; ++c) y_minus_x[c] = r[c];
    return true;
  }
  bool MinusJacobian(const double* x, double* jacobian) const override {
    Eigen::Map<Eigen::Matrix<double, 3, 3, Eigen::RowMajor>> out(jacobian);
    out = RightJacobianSO3(Eigen::Vector3d(x[0], x[1], x[2]));
    return true;
  }
};

// With a manifold J and Σ are in tangent coordinates; mapped back through PlusJacobian the
// covariance of the parameters is, to first order, the same as without (P invertible:
// P (Pᵀ JᵀJ P)⁻¹ Pᵀ = (JᵀJ)⁻¹). PlusJacobian here is far from I (joint angles up to ~0.5 rad):
// forgetting the mapping changes the std by tens of %.
TEST(Uncertainty, ManifoldStepsGiveTheSameCovariance) {
  static const RightRotationManifold manifold;
  ProblemConfig config;
  TestProblem plain(BodyOf(), Truth(), Truth(), config, nullptr);
  TestProblem stepped(BodyOf(), Truth(), Truth(), config, nullptr);
  for (int t = 0; t < kFrames; ++t) {
    for (int j : BodyOf().ActiveJoints()) {
      stepped.problem->SetManifold(stepped.state.joint_at(t, j),
                                   const_cast<RightRotationManifold*>(&manifold));
    }
  }
  for (CovarianceAlgorithm algorithm :
       {CovarianceAlgorithm::kSelectedInverse, CovarianceAlgorithm::kCeresSparseQr}) {
    JointUncertaintyOptions options;
    options.algorithm = algorithm;
    options.keep_parameter_covariance = true;
    const auto a = Uncertainty(&plain, {3, 12}, options);
    const auto b = Uncertainty(&stepped, {3, 12}, options);
    ASSERT_EQ(a.size(), 2u);
    ASSERT_EQ(b.size(), 2u);
    for (int k = 0; k < 2; ++k) {
      const double scale = a[k].joint_std_m.maxCoeff();
      EXPECT_LT((a[k].joint_std_m - b[k].joint_std_m).cwiseAbs().maxCoeff(), 1e-6 * scale)
          << CovarianceAlgorithmName(algorithm) << " frame " << a[k].frame;
      const double pscale = a[k].parameter_covariance.cwiseAbs().maxCoeff();
      EXPECT_LT((a[k].parameter_covariance - b[k].parameter_covariance).cwiseAbs().maxCoeff(),
                1e-6 * pscale)
          << CovarianceAlgorithmName(algorithm) << " frame " << a[k].frame;
    }
  }
}

// (c) Holding trans_10, θ_0 and θ_3 (spine1) at frame 10 fixes the positions of the pelvis,
// hips, spine1 and spine2 (their only parameters); spine3 (θ_6 free) and the knees (θ_1, θ_2
// free) still move, and so does frame 11. A frame with every block held has zero std.
TEST(Uncertainty, HeldBlocksGiveZeroStd) {
  const ProblemConfig config;
  TestProblem p(BodyOf(), Truth(), Truth(), config, nullptr);
  p.problem->SetParameterBlockConstant(p.state.trans_at(10));
  p.problem->SetParameterBlockConstant(p.state.joint_at(10, 0));
  p.problem->SetParameterBlockConstant(p.state.joint_at(10, 3));
  for (int j : BodyOf().ActiveJoints()) p.problem->SetParameterBlockConstant(p.state.joint_at(0, j));
  for (CovarianceAlgorithm algorithm :
       {CovarianceAlgorithm::kSelectedInverse, CovarianceAlgorithm::kCeresSparseQr}) {
    JointUncertaintyOptions options;
    options.algorithm = algorithm;
    const auto u = Uncertainty(&p, {0, 10, 11}, options);
    ASSERT_EQ(u.size(), 3u);
    const char* name = CovarianceAlgorithmName(algorithm);
    EXPECT_EQ(u[0].joint_std_m.maxCoeff(), 0.0) << name << ": frame 0 is held entirely";
    for (int j : {0, 1, 2, 3, 6}) {
      EXPECT_LT(u[1].joint_std_m.row(j).maxCoeff(), 1e-15) << name << " joint " << j;
    }
    // Free parents: their std is mm-scale here (θ std ~1e-3 rad times 0.1 m levers and more).
    for (int j : {4, 5, 9, 12, 15, 20, 21}) {
      EXPECT_GT(u[1].joint_std_m.row(j).minCoeff(), 1e-5) << name << " joint " << j;
    }
    EXPECT_GT(u[2].joint_std_m.row(0).minCoeff(), 1e-5) << name << ": frame 11 translation";
  }
}

// (d) Rank deficiency: a free block no residual touches, and the translation gauge left free
// (only velocities and accelerations observe it): both algorithms refuse, with a reason.
TEST(Uncertainty, RankDeficientProblemsReturnFalse) {
  for (CovarianceAlgorithm algorithm :
       {CovarianceAlgorithm::kSelectedInverse, CovarianceAlgorithm::kCeresSparseQr}) {
    JointUncertaintyOptions options;
    options.algorithm = algorithm;
    const char* name = CovarianceAlgorithmName(algorithm);
    std::vector<std::vector<FrameJointUncertainty>> result(1);
    std::string reason;
    {
      TestProblem p(BodyOf(), Truth(), Truth(), ProblemConfig(), nullptr);
      ASSERT_FALSE(BodyOf().active[22]);
      p.problem->AddParameterBlock(p.state.joint_at(5, 22), 3);  // inactive joint, no term
      EXPECT_FALSE(ComputeJointUncertainty(p.problem.get(), {{&BodyOf(), &p.state, {5}}}, options,
                                           &result, nullptr, &reason))
          << name;
      EXPECT_TRUE(result.empty()) << name;
      EXPECT_FALSE(reason.empty()) << name;
      if (algorithm == CovarianceAlgorithm::kSelectedInverse) {
        testing::ExpectContains(reason, {"person 0 frame 5 joint 22", "no residual"});
      }
    }
    {
      ProblemConfig config;
      config.hold_first_translation = false;
      TestProblem p(BodyOf(), Truth(), Truth(), config, nullptr);
      EXPECT_FALSE(ComputeJointUncertainty(p.problem.get(), {{&BodyOf(), &p.state, {5}}}, options,
                                           &result, nullptr, &reason))
          << name;
      EXPECT_FALSE(reason.empty()) << name;
      if (algorithm == CovarianceAlgorithm::kSelectedInverse) {
        testing::ExpectContains(reason, {"rank-deficient", "translation"});
      }
    }
  }
}

// Timings (not a test: no assertion on time; run with --gtest_also_run_disabled_tests):
// fusion-shaped problems with SIP's σ's, anchors (a shared block, like the 2D terms' camera
// link) on every second frame (30 Hz video), 1 or 2 persons, every frame or the video frames.
struct CompositeCallback : ceres::EvaluationCallback {
  std::vector<KinematicsCache*> caches;
  void PrepareForEvaluation(bool jacobians, bool new_point) override {
    for (KinematicsCache* c : caches) c->PrepareForEvaluation(jacobians, new_point);
  }
};

void TimeOne(int frames, int persons, bool video_only, CovarianceAlgorithm algorithm,
             bool sip_gauge = false) {
  ProblemConfig config;
  config.hold_first_translation = sip_gauge;
  if (sip_gauge) {  // SIP alone: SipOptions' σ's, frame 0's translation held, no anchors
    config.sigma.orientation_rad = 1.5 * kDeg;
    config.sigma.acceleration_mps2 = 0.5;
    config.sigma.velocity_mps = 5.0;
  } else {
    for (int t = 0; t < frames; t += 2) config.anchor_frames.push_back(t);
  }
  std::vector<BodySequence> truth;
  std::vector<std::unique_ptr<PersonTerms>> people;
  CompositeCallback callback;
  for (int p = 0; p < persons; ++p) {
    truth.push_back(testing::SmoothMotion(BodyOf(), frames, kRate, 20 + p));
  }
  for (int p = 0; p < persons; ++p) {
    people.push_back(std::make_unique<PersonTerms>(BodyOf(), truth[p], truth[p]));
    callback.caches.push_back(&people.back()->cache);
  }
  ceres::Problem::Options po;
  po.evaluation_callback = &callback;
  ceres::Problem problem(po);
  double anchor[3] = {0.0, 0.0, 0.0};
  for (auto& person : people) person->AddTo(config, nullptr, anchor, &problem);
  if (!sip_gauge) AddAnchorPrior(config.sigma, nullptr, anchor, &problem);
  std::vector<JointUncertaintyRequest> requests;
  for (auto& person : people) {
    JointUncertaintyRequest r{&BodyOf(), &person->state, {}};
    for (int t = 0; t < frames; t += video_only ? 2 : 1) r.frames.push_back(t);
    requests.push_back(r);
  }
  JointUncertaintyOptions options;
  options.algorithm = algorithm;
  std::vector<std::vector<FrameJointUncertainty>> result;
  JointUncertaintySummary summary;
  std::string reason;
  const bool ok = ComputeJointUncertainty(&problem, requests, options, &result, &summary, &reason);
  EXPECT_TRUE(ok) << reason;
  printf("%5d frames x %d person(s), %s frames%s: %s\n", frames, persons,
         video_only ? "video" : "all", sip_gauge ? " (SIP gauge)" : "",
         summary.BriefReport().c_str());
  if (ok && sip_gauge) {
    printf("  translation std at the last frame: %.3f m\n", result[0].back().joint_std_m.row(0).maxCoeff());
  }
  fflush(stdout);
}

// The smallest determined pivot ratio on 30 s of SIP alone (the rank tolerance's other side).
TEST(Uncertainty, DISABLED_TimingSipGauge) {
  TimeOne(1800, 1, false, CovarianceAlgorithm::kSelectedInverse, true);
}

TEST(Uncertainty, DISABLED_Timing) {
  for (int frames : {360, 1800}) {
    TimeOne(frames, 1, false, CovarianceAlgorithm::kSelectedInverse);
    TimeOne(frames, 1, true, CovarianceAlgorithm::kSelectedInverse);
  }
  TimeOne(1800, 2, false, CovarianceAlgorithm::kSelectedInverse);
  // ceres::Covariance grows at least quadratically (one full R solve per requested column):
  // measured 1.7 / 7.4 / 57 s for 60 / 120 / 240 frames, 86 s for 360 frames' video frames only.
  for (int frames : {60, 120, 240}) {
    TimeOne(frames, 1, false, CovarianceAlgorithm::kCeresSparseQr);
  }
}

TEST(Uncertainty, OptionsCheck) {
  JointUncertaintyOptions options;
  std::string problem;
  EXPECT_TRUE(options.Check(&problem));
  options.rank_tolerance = 0.0;
  EXPECT_FALSE(options.Check(&problem));
  EXPECT_NE(problem.find("rank_tolerance"), std::string::npos);
}

}  // namespace
}  // namespace vipcap
