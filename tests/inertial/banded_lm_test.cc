// BandedLm against ceres::Solve on a problem with every feature the fusion uses: two chains of
// frames, residuals spanning t..t+2, a nonlinear local term, a manifold block (quaternion), a
// Huber loss with outliers, a border block with a SubsetManifold, a border-only prior and a
// constant block. Both must reach the same minimum.
#include "inertial/banded_lm.h"

#include <gtest/gtest.h>

#include <cmath>
#include <memory>
#include <random>

namespace vipcap {
namespace {

struct Point3Cost {  // r = w (x + z − obs), z optional
  Eigen::Vector3d obs;
  double w;
  template <typename T>
  bool operator()(const T* x, const T* z, T* r) const {
    for (int i = 0; i < 3; ++i) r[i] = T(w) * (x[i] + z[i] - T(obs[i]));
    return true;
  }
};

struct LocalCost {  // r = x − obs (3) and sin(x0) x1 − a (1)
  Eigen::Vector3d obs;
  double a;
  template <typename T>
  bool operator()(const T* x, T* r) const {
    using std::sin;
    for (int i = 0; i < 3; ++i) r[i] = x[i] - T(obs[i]);
    r[3] = sin(x[0]) * x[1] - T(a);
    return true;
  }
};

struct SecondDifferenceCost {  // r = w (x_{t−1} − 2 x_t + x_{t+1})
  double w;
  template <typename T>
  bool operator()(const T* a, const T* b, const T* c, T* r) const {
    for (int i = 0; i < 3; ++i) r[i] = T(w) * (a[i] - T(2.0) * b[i] + c[i]);
    return true;
  }
};

struct RotationCost {  // r = (q ⊗ v − obs + 0.1 x, q ⊗ e_z − e_y), q = (x, y, z, w) Eigen order
  Eigen::Vector3d v, obs;
  template <typename T>
  bool operator()(const T* q, const T* x, T* r) const {
    const Eigen::Quaternion<T> qq(q[3], q[0], q[1], q[2]);
    const Eigen::Matrix<T, 3, 1> p = qq * v.cast<T>();
    const Eigen::Matrix<T, 3, 1> e = qq * Eigen::Matrix<T, 3, 1>(T(0), T(0), T(1));
    for (int i = 0; i < 3; ++i) r[i] = p[i] - T(obs[i]) + T(0.1) * x[i];
    r[3] = e[0];
    r[4] = e[1] - T(1.0);
    r[5] = e[2];
    return true;
  }
};

struct PriorCost {  // r = z − z0
  template <typename T>
  bool operator()(const T* z, T* r) const {
    r[0] = z[0] - T(0.3);
    r[1] = z[1] + T(0.2);
    r[2] = z[2] - T(0.5);
    return true;
  }
};

struct Scene {
  static constexpr int kChains = 2, kFrames = 40;
  std::vector<std::vector<Eigen::Vector3d>> x;
  std::vector<std::vector<Eigen::Vector4d>> q;
  Eigen::Vector3d z = Eigen::Vector3d::Zero();
  ceres::EigenQuaternionManifold quaternion;
  std::unique_ptr<ceres::Problem> problem;
  BandedLayout layout;

  // extra: 0 none, 1 a residual spanning 4 frames, 2 a residual on two chains, 3 a varying
  // block outside the layout.
  explicit Scene(int extra = 0) {
    std::mt19937 rng(7);
    std::normal_distribution<double> n(0.0, 1.0);
    ceres::Problem::Options po;
    po.manifold_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
    problem = std::make_unique<ceres::Problem>(po);
    x.assign(kChains, std::vector<Eigen::Vector3d>(kFrames));
    q.assign(kChains, std::vector<Eigen::Vector4d>(kFrames));
    for (int c = 0; c < kChains; ++c) {
      for (int t = 0; t < kFrames; ++t) {
        x[c][t] = Eigen::Vector3d(std::sin(0.2 * t + c), 0.5 + 0.1 * t, c) + 0.3 * Eigen::Vector3d(n(rng), n(rng), n(rng));
        Eigen::Quaterniond qq(Eigen::AngleAxisd(0.05 * t + 0.3 * n(rng), Eigen::Vector3d(n(rng), n(rng), 1.0).normalized()));
        q[c][t] = qq.coeffs();
      }
    }
    ceres::Problem& p = *problem;
    for (int c = 0; c < kChains; ++c) {
      for (int t = 0; t < kFrames; ++t) {
        double* xt = x[c][t].data();
        const Eigen::Vector3d target(std::sin(0.2 * t + c), 0.5 + 0.1 * t, c);
        const bool outlier = t % 9 == 4;
        p.AddResidualBlock(new ceres::AutoDiffCostFunction<LocalCost, 4, 3>(
                               new LocalCost{target + (outlier ? Eigen::Vector3d(3, -2, 1) : Eigen::Vector3d::Zero()), 0.3}),
                           new ceres::HuberLoss(0.5), xt);
        if (t % 3 == 0) {
          p.AddResidualBlock(new ceres::AutoDiffCostFunction<Point3Cost, 3, 3, 3>(
                                 new Point3Cost{target + Eigen::Vector3d(0.3, -0.2, 0.5), 2.0}),
                             t % 6 == 0 ? new ceres::CauchyLoss(1.0) : nullptr, xt, z.data());
        }
        p.AddParameterBlock(q[c][t].data(), 4, &quaternion);
        p.AddResidualBlock(new ceres::AutoDiffCostFunction<RotationCost, 6, 4, 3>(
                               new RotationCost{Eigen::Vector3d(1, 0.5, -0.2), Eigen::Vector3d(0.8, 0.7, 0.1 * c)}),
                           nullptr, q[c][t].data(), xt);
        if (t >= 1 && t + 1 < kFrames) {
          p.AddResidualBlock(new ceres::AutoDiffCostFunction<SecondDifferenceCost, 3, 3, 3, 3>(
                                 new SecondDifferenceCost{3.0}),
                             nullptr, x[c][t - 1].data(), xt, x[c][t + 1].data());
        }
      }
    }
    p.AddResidualBlock(new ceres::AutoDiffCostFunction<PriorCost, 3, 3>(new PriorCost), nullptr, z.data());
    p.SetManifold(z.data(), new ceres::SubsetManifold(3, {1}));
    p.SetParameterBlockConstant(x[1][0].data());
    if (extra == 1) {
      p.AddResidualBlock(new ceres::AutoDiffCostFunction<SecondDifferenceCost, 3, 3, 3, 3>(
                             new SecondDifferenceCost{1.0}),
                         nullptr, x[0][5].data(), x[0][6].data(), x[0][8].data());
    } else if (extra == 2) {
      p.AddResidualBlock(new ceres::AutoDiffCostFunction<SecondDifferenceCost, 3, 3, 3, 3>(
                             new SecondDifferenceCost{1.0}),
                         nullptr, x[0][5].data(), x[1][5].data(), x[0][6].data());
    }
    layout.chains.assign(kChains, std::vector<std::vector<double*>>(kFrames));
    for (int c = 0; c < kChains; ++c) {
      for (int t = 0; t < kFrames; ++t) {
        if (extra == 3 && c == 1 && t == 7) continue;
        layout.chains[c][t] = {q[c][t].data(), x[c][t].data()};
      }
    }
    layout.border = {z.data()};
  }
  std::vector<double> Values() const {
    std::vector<double> v;
    for (int c = 0; c < kChains; ++c) {
      for (int t = 0; t < kFrames; ++t) {
        v.insert(v.end(), x[c][t].data(), x[c][t].data() + 3);
        v.insert(v.end(), q[c][t].data(), q[c][t].data() + 4);
      }
    }
    v.insert(v.end(), z.data(), z.data() + 3);
    return v;
  }
};

BandedLmOptions Tight(int threads) {
  BandedLmOptions o;
  o.max_iterations = 200;
  o.function_tolerance = 1e-15;
  o.parameter_tolerance = 1e-14;
  o.num_threads = threads;
  return o;
}

TEST(BandedLm, ReachesCeresMinimum) {
  Scene ceres_scene, banded_scene;
  ceres::Solver::Options so;
  so.linear_solver_type = ceres::SPARSE_NORMAL_CHOLESKY;
  so.max_num_iterations = 200;
  so.function_tolerance = 1e-15;
  so.gradient_tolerance = 1e-15;
  so.parameter_tolerance = 1e-14;
  ceres::Solver::Summary summary;
  const std::vector<double> start = ceres_scene.Values();
  ceres::Solve(so, ceres_scene.problem.get(), &summary);
  ASSERT_TRUE(summary.IsSolutionUsable()) << summary.FullReport();

  BandedLm lm(banded_scene.problem.get(), nullptr, banded_scene.layout, Tight(2));
  ASSERT_TRUE(lm.ok()) << lm.why();
  const BandedLmSummary s = lm.Solve();
  EXPECT_NEAR(s.initial_cost, summary.initial_cost, 1e-9 * summary.initial_cost);
  EXPECT_NEAR(s.final_cost, summary.final_cost, 1e-9 * summary.final_cost) << s.termination;
  EXPECT_LT(s.final_cost, 0.5 * s.initial_cost);
  // Tangent dims: 2 chains × 40 frames × (3 + 3) − the constant 3 + the border's 2.
  EXPECT_EQ(s.num_parameters, 2 * 40 * 6 - 3 + 2);
  EXPECT_EQ(s.num_residuals, summary.num_residuals);
  const std::vector<double> a = ceres_scene.Values(), b = banded_scene.Values();
  double max_diff = 0.0, moved = 0.0;
  for (size_t i = 0; i < a.size(); ++i) {
    max_diff = std::max(max_diff, std::abs(a[i] - b[i]));
    moved = std::max(moved, std::abs(a[i] - start[i]));
  }
  EXPECT_LT(max_diff, 1e-6);
  EXPECT_GT(moved, 0.1);  // the problem was not solved at the start
  // The constant block and the SubsetManifold's held coordinate did not move.
  EXPECT_EQ(b[start.size() - 3 + 1], 0.0);
  EXPECT_EQ(banded_scene.x[1][0], Scene().x[1][0]);
  // Quaternions stay unit (the manifold's Plus).
  EXPECT_NEAR(banded_scene.q[0][17].norm(), 1.0, 1e-12);
}

TEST(BandedLm, DeterministicForAnyThreadCount) {
  Scene one, two;
  BandedLm a(one.problem.get(), nullptr, one.layout, Tight(1));
  BandedLm b(two.problem.get(), nullptr, two.layout, Tight(2));
  const BandedLmSummary sa = a.Solve(), sb = b.Solve();
  EXPECT_EQ(sa.final_cost, sb.final_cost);
  EXPECT_EQ(one.Values(), two.Values());
}

TEST(BandedLm, RefusesProblemsWithoutTheLayout) {
  {
    Scene s(1);
    BandedLm lm(s.problem.get(), nullptr, s.layout, BandedLmOptions());
    EXPECT_FALSE(lm.ok());
    EXPECT_NE(lm.why().find("spans frames 5..8"), std::string::npos) << lm.why();
    BandedLmOptions wide;
    wide.max_band = 3;
    EXPECT_TRUE(BandedLm(s.problem.get(), nullptr, s.layout, wide).ok());
  }
  {
    Scene s(2);
    BandedLm lm(s.problem.get(), nullptr, s.layout, BandedLmOptions());
    EXPECT_FALSE(lm.ok());
    EXPECT_NE(lm.why().find("two chains"), std::string::npos) << lm.why();
  }
  {
    Scene s(3);
    BandedLm lm(s.problem.get(), nullptr, s.layout, BandedLmOptions());
    EXPECT_FALSE(lm.ok());
    EXPECT_NE(lm.why().find("in no frame"), std::string::npos) << lm.why();
  }
  {
    Scene s;
    BandedLmOptions small;
    small.max_border_dims = 1;
    BandedLm lm(s.problem.get(), nullptr, s.layout, small);
    EXPECT_FALSE(lm.ok());
    EXPECT_NE(lm.why().find("border has 2 dims"), std::string::npos) << lm.why();
  }
}

TEST(BandedLm, ZeroIterationsLeavesTheStateAndReportsTheCost) {
  Scene s;
  const std::vector<double> before = s.Values();
  BandedLmOptions o;
  o.max_iterations = 0;
  BandedLm lm(s.problem.get(), nullptr, s.layout, o);
  const BandedLmSummary sum = lm.Solve();
  EXPECT_EQ(s.Values(), before);
  double cost = 0.0;
  s.problem->Evaluate(ceres::Problem::EvaluateOptions(), &cost, nullptr, nullptr, nullptr);
  EXPECT_NEAR(sum.initial_cost, cost, 1e-12 * cost);
  EXPECT_EQ(sum.final_cost, sum.initial_cost);
}

TEST(BandedLmOptions, Check) {
  BandedLmOptions o;
  EXPECT_TRUE(o.Check());
  o.max_band = -1;
  std::string why;
  EXPECT_FALSE(o.Check(&why));
  EXPECT_NE(why.find("max_band"), std::string::npos);
}

}  // namespace
}  // namespace vipcap
