#include "inertial/rotation_manifold.h"

#include <gtest/gtest.h>

#include <random>

#include "core/rotation.h"

namespace vipcap {
namespace {

using Mat3 = Eigen::Matrix<double, 3, 3, Eigen::RowMajor>;

std::vector<Eigen::Vector3d> Points() {
  std::mt19937 rng(11);
  std::normal_distribution<double> n(0.0, 1.0);
  std::vector<Eigen::Vector3d> out = {Eigen::Vector3d::Zero(), Eigen::Vector3d(1e-9, 0, 0),
                                      Eigen::Vector3d(0, 2.9, 0)};
  for (int i = 0; i < 20; ++i) {
    Eigen::Vector3d v(n(rng), n(rng), n(rng));
    out.push_back(v.normalized() * (0.05 + 2.8 * (i / 20.0)));  // |θ| up to ~2.85 rad
  }
  return out;
}

// Plus is right multiplication of the rotation by Exp(δ), Minus its inverse.
TEST(AxisAngleRightManifold, PlusIsRightMultiplicationAndMinusInvertsIt) {
  const AxisAngleRightManifold m;
  std::mt19937 rng(5);
  std::normal_distribution<double> n(0.0, 0.3);
  for (const Eigen::Vector3d& x : Points()) {
    const Eigen::Vector3d d(n(rng), n(rng), n(rng));
    Eigen::Vector3d y, back;
    ASSERT_TRUE(m.Plus(x.data(), d.data(), y.data()));
    EXPECT_LT((ExpSO3(y) - ExpSO3(x) * ExpSO3(d)).norm(), 1e-12) << x.transpose();
    ASSERT_TRUE(m.Minus(y.data(), x.data(), back.data()));
    EXPECT_LT((back - d).norm(), 1e-10) << x.transpose();
    // Plus(x, 0) = x (no re-wrapping inside (−π, π)).
    const Eigen::Vector3d zero = Eigen::Vector3d::Zero();
    ASSERT_TRUE(m.Plus(x.data(), zero.data(), y.data()));
    EXPECT_LT((y - x).norm(), 1e-12);
  }
}

// The Jacobians against central differences of Plus(x, ·) at 0 and of Minus(·, x) at x.
TEST(AxisAngleRightManifold, JacobiansMatchCentralDifferences) {
  const AxisAngleRightManifold m;
  const double h = 1e-6;
  for (const Eigen::Vector3d& x : Points()) {
    Mat3 plus_j, minus_j, plus_num, minus_num;
    ASSERT_TRUE(m.PlusJacobian(x.data(), plus_j.data()));
    ASSERT_TRUE(m.MinusJacobian(x.data(), minus_j.data()));
    for (int k = 0; k < 3; ++k) {
      Eigen::Vector3d e = Eigen::Vector3d::Zero();
      e[k] = h;
      Eigen::Vector3d a, b;
      Eigen::Vector3d neg = -e;
      m.Plus(x.data(), e.data(), a.data());
      m.Plus(x.data(), neg.data(), b.data());
      plus_num.col(k) = (a - b) / (2 * h);
      const Eigen::Vector3d xp = x + e, xm = x - e;
      m.Minus(xp.data(), x.data(), a.data());
      m.Minus(xm.data(), x.data(), b.data());
      minus_num.col(k) = (a - b) / (2 * h);
    }
    EXPECT_LT((plus_j - plus_num).norm(), 1e-6) << x.transpose();
    EXPECT_LT((minus_j - minus_num).norm(), 1e-6) << x.transpose();
    // Minus ∘ Plus = identity on the tangent space.
    EXPECT_LT((minus_j * plus_j - Mat3::Identity()).norm(), 1e-9) << x.transpose();
  }
}

// The reason for the manifold: a pair of joints whose product a sensor fixes. Moving along the
// valley of constant product (θ₁ → θ₁ ⊞ a, θ₂ → Exp(a)ᵀ-conjugated) is exact with multiplicative
// steps: Exp(θ₁) Exp(a) · Exp(−Ad a) Exp(θ₂) keeps the product, whereas the additive step of the
// same first-order direction leaves it by O(|a|²).
TEST(AxisAngleRightManifold, ValleyOfConstantProductIsStraight) {
  const AxisAngleRightManifold m;
  const Eigen::Vector3d t1(0.3, -1.1, 0.6), t2(0.9, 0.2, -0.4);
  const Eigen::Matrix3d product = ExpSO3(t1) * ExpSO3(t2);
  const Eigen::Vector3d a(0.0, 0.4, 0.0);
  // Exp(t1) Exp(a) Exp(b) Exp(t2) = product with Exp(b) = Exp(a)ᵀ: b = −a. In the second joint's
  // own frame (right multiplication) that is Exp(t2)ᵀ Exp(−a) Exp(t2) = Exp(−R₂ᵀ a).
  const Eigen::Vector3d b = -(ExpSO3(t2).transpose() * a);
  Eigen::Vector3d n1, n2;
  m.Plus(t1.data(), a.data(), n1.data());
  m.Plus(t2.data(), b.data(), n2.data());
  EXPECT_LT((ExpSO3(n1) * ExpSO3(n2) - product).norm(), 1e-12);
  // Additive steps along the same tangent direction (mapped to axis-angle increments).
  Mat3 j1, j2;
  m.PlusJacobian(t1.data(), j1.data());
  m.PlusJacobian(t2.data(), j2.data());
  const Eigen::Vector3d s1 = t1 + j1 * a, s2 = t2 + j2 * b;
  EXPECT_GT((ExpSO3(s1) * ExpSO3(s2) - product).norm(), 1e-3);
}

}  // namespace
}  // namespace vipcap
