// Camera prior and smoothness terms: values built by hand from known rotations and centres, and
// their autodiff Jacobians against finite differences (ceres::GradientChecker), near π too.
#include <gtest/gtest.h>

#include <ceres/gradient_checker.h>

#include <array>
#include <memory>
#include <random>

#include "fusion/camera_terms.h"
#include "test_util.h"

namespace vipcap {
namespace {

// A cam block (ω, t) with rotation R and centre c: t = −R c.
std::array<double, 6> CamOf(const Eigen::Matrix3d& R, const Eigen::Vector3d& c) {
  const Eigen::Vector3d omega = LogSO3(R), t = -R * c;
  return {omega[0], omega[1], omega[2], t[0], t[1], t[2]};
}

TEST(CameraPriorTerm, HandComputedValue) {
  std::mt19937 rng(53);
  const Eigen::Matrix3d Ri = testing::RandomRotation(&rng);
  const Eigen::Vector3d ci(0.5, 1.5, -2.0);
  const std::array<double, 6> initial = CamOf(Ri, ci);
  EXPECT_LT((CameraCentreInTraj(initial.data()) - ci).norm(), 1e-12);
  std::unique_ptr<ceres::CostFunction> cost(CameraPriorTerm::Create(initial.data(), 0.1, 0.05));
  double r[6];
  const double* p0[] = {initial.data()};
  ASSERT_TRUE(cost->Evaluate(p0, r, nullptr));
  for (double x : r) EXPECT_NEAR(x, 0.0, 1e-12);
  // R = Exp(a) Rᵢ → Log(R Rᵢᵀ) = a; c = cᵢ + d.
  const Eigen::Vector3d a(0.03, -0.02, 0.05), d(0.01, 0.0, -0.02);
  const std::array<double, 6> moved = CamOf(ExpSO3(a) * Ri, ci + d);
  const double* p1[] = {moved.data()};
  ASSERT_TRUE(cost->Evaluate(p1, r, nullptr));
  for (int i = 0; i < 3; ++i) {
    EXPECT_NEAR(r[i], a[i] / 0.1, 1e-10);
    EXPECT_NEAR(r[3 + i], d[i] / 0.05, 1e-10);
  }
  // The matrix form of Create gives the same term.
  std::unique_ptr<ceres::CostFunction> same(CameraPriorTerm::Create(Ri, -Ri * ci, 0.1, 0.05));
  double r2[6];
  ASSERT_TRUE(same->Evaluate(p1, r2, nullptr));
  for (int i = 0; i < 6; ++i) EXPECT_NEAR(r2[i], r[i], 1e-10);
}

TEST(CameraPriorTerm, JacobianMatchesFiniteDifferences) {
  std::mt19937 rng(59);
  for (double angle : {0.3, 2.0, 3.05}) {  // |ω| and the residual angle both near π last
    const Eigen::Matrix3d Ri = ExpSO3(Eigen::Vector3d(angle * testing::RandomUnitVector(&rng)));
    const std::array<double, 6> initial = CamOf(Ri, Eigen::Vector3d(1.0, -0.5, 2.0));
    std::unique_ptr<ceres::CostFunction> cost(CameraPriorTerm::Create(initial.data(), 0.1, 0.05));
    std::array<double, 6> cam = CamOf(
        ExpSO3(Eigen::Vector3d(angle * testing::RandomUnitVector(&rng))) * Ri,
        Eigen::Vector3d(0.7, 0.2, 1.5));
    const double* params[] = {cam.data()};
    ceres::NumericDiffOptions nd;
    nd.ridders_relative_initial_step_size = 1e-4;  // stay on one side of π (Log jumps there)
    ceres::GradientChecker checker(cost.get(), static_cast<const std::vector<const ceres::Manifold*>*>(nullptr), nd);
    ceres::GradientChecker::ProbeResults results;
    EXPECT_TRUE(checker.Probe(params, 1e-6, &results)) << angle << "\n" << results.error_log;
  }
}

TEST(CameraSmoothnessTerm, HandComputedValue) {
  std::mt19937 rng(61);
  const Eigen::Matrix3d Ra = testing::RandomRotation(&rng);
  const Eigen::Vector3d a(0.02, 0.01, -0.03), b(0.025, 0.0, -0.02);
  const Eigen::Matrix3d Rb = ExpSO3(a) * Ra, Rc = ExpSO3(b) * Rb;
  const Eigen::Vector3d ca(0.0, 1.0, 2.0), cb(0.1, 1.0, 2.1), cc(0.25, 0.95, 2.2);
  const std::array<double, 6> A = CamOf(Ra, ca), B = CamOf(Rb, cb), C = CamOf(Rc, cc);
  std::unique_ptr<ceres::CostFunction> cost(CameraSmoothnessTerm::Create(0.01, 0.02));
  const double* params[] = {A.data(), B.data(), C.data()};
  double r[6];
  ASSERT_TRUE(cost->Evaluate(params, r, nullptr));
  const Eigen::Vector3d dd = ca - 2.0 * cb + cc;  // (0.05, −0.05, 0)
  for (int i = 0; i < 3; ++i) {
    EXPECT_NEAR(r[i], (b[i] - a[i]) / 0.01, 1e-9);
    EXPECT_NEAR(r[3 + i], dd[i] / 0.02, 1e-9);
  }
  // Constant angular velocity and constant-velocity centres: zero.
  const std::array<double, 6> C2 = CamOf(ExpSO3(a) * Rb, 2.0 * cb - ca);
  const double* smooth[] = {A.data(), B.data(), C2.data()};
  ASSERT_TRUE(cost->Evaluate(smooth, r, nullptr));
  for (double x : r) EXPECT_NEAR(x, 0.0, 1e-9);
}

TEST(CameraSmoothnessTerm, JacobianMatchesFiniteDifferences) {
  std::mt19937 rng(67);
  for (double angle : {0.2, 3.1}) {  // camera rotations near π in the second case
    std::array<std::array<double, 6>, 3> cams;
    Eigen::Matrix3d R = ExpSO3(Eigen::Vector3d(angle * testing::RandomUnitVector(&rng)));
    for (int i = 0; i < 3; ++i) {
      // Centres with a non-zero second difference in every axis: a residual at exactly 0 differs
      // by rounding between the Jet and double evaluations, which GradientChecker flags.
      cams[i] = CamOf(R, Eigen::Vector3d(0.1 * i + 0.03 * i * i, 1.0 + 0.02 * i * i,
                                         2.0 - 0.05 * i - 0.01 * i * i));
      R = ExpSO3(Eigen::Vector3d(0.05 * testing::RandomUnitVector(&rng))) * R;
    }
    std::unique_ptr<ceres::CostFunction> cost(CameraSmoothnessTerm::Create(0.01, 0.02));
    const double* params[] = {cams[0].data(), cams[1].data(), cams[2].data()};
    ceres::NumericDiffOptions nd;
    nd.ridders_relative_initial_step_size = 1e-4;  // ω near π: do not step across it
    ceres::GradientChecker checker(cost.get(), static_cast<const std::vector<const ceres::Manifold*>*>(nullptr), nd);
    ceres::GradientChecker::ProbeResults results;
    EXPECT_TRUE(checker.Probe(params, 1e-6, &results)) << angle << "\n" << results.error_log;
  }
}

}  // namespace
}  // namespace vipcap
