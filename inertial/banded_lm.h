// Levenberg–Marquardt for a ceres::Problem that is banded in time (docs/fusion.md, "Speed").
//
// The problem's residual blocks (the same cost functors Ceres would evaluate, with their loss
// functions and manifolds) are evaluated directly; only the linear algebra differs. The varying
// parameter blocks must be laid out as
//   * chains: chain c (a person) has frames t = 0..N_c−1, each with a few blocks x_ct;
//   * border: a few blocks z that may enter any residual (the camera link's 7-block);
// and every residual block may touch one chain's frames t..t+B only (B = max_band; SIP's
// acceleration spans t−1..t+1: B = 2), plus border blocks. Then the Gauss–Newton matrix is
//   [ A  C ]   A = blockdiag over chains of a block-banded matrix (frame blocks, B off-diagonal),
//   [ Cᵀ E ]   C = chain × border, E = border × border (small),
// and each step solves (A + D_A/μ) y = −g_x with W = (A + D_A/μ)⁻¹ C by a block-banded Cholesky per
// chain (chains in parallel), then the border by its Schur complement
//   (E + D_E/μ − Cᵀ W) δz = −g_z − Cᵀ y,   δx = y − W δz.
// Time and memory are linear in the number of frames (CHOLMOD on the same problem costs ~5× more:
// it does not know the frame blocks are dense and small).
//
// Trust region: Ceres' LEVENBERG_MARQUARDT rules (initial radius 1e4, D = clamp(diag(JᵀJ),
// 1e-6, 1e32), step accepted when the actual/model cost ratio > 1e-3, radius ×1/max(1/3,
// 1−(2ρ−1)³) on success, ÷2, ÷4, ... on failure; function and parameter tolerances), without
// Ceres' Jacobian column scaling. Robust losses are applied with Ceres' corrector (Triggs et al.),
// manifolds through their Plus and PlusJacobian. Deterministic: the same input gives the same
// result for any thread count.
#pragma once

#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include <ceres/ceres.h>

namespace vipcap {

// Ceres' LEVENBERG_MARQUARDT radius rules, shared by BandedLm and SIP's banded solver.
struct LmTrustRegion {
  double radius = 1e4;            // μ: the damping is D / μ
  double decrease_factor = 2.0;
  static constexpr double kMinRelativeDecrease = 1e-3;  // accept a step when ρ exceeds this
  // After a step: model_change = the decrease the linear model predicted, rho = actual / model
  // decrease, finite = the new cost is finite. True if the step is accepted (the region widens),
  // false if rejected (it shrinks).
  bool Update(double model_change, double rho, bool finite) {
    if (model_change > 0.0 && finite && rho > kMinRelativeDecrease) {
      radius = std::min(1e16, radius / std::max(1.0 / 3.0, 1.0 - std::pow(2.0 * rho - 1.0, 3)));
      decrease_factor = 2.0;
      return true;
    }
    Shrink();
    return false;
  }
  void Shrink() {  // a rejected step or a failed factorisation
    radius /= decrease_factor;
    decrease_factor *= 2.0;
  }
};

struct BandedLayout {
  // chains[c][t]: the parameter blocks of chain c at frame t (constant ones are allowed and
  // ignored). Every varying block of the problem must be in exactly one frame or the border.
  std::vector<std::vector<std::vector<double*>>> chains;
  std::vector<double*> border;  // blocks that couple everything: keep them few (tangent dims)
};

struct BandedLmOptions {
  int max_iterations = 30;            // LM iterations (successful or not), ≥ 0
  int max_band = 2;                   // frames a residual may span beyond its first, ≥ 0
  int max_border_dims = 64;           // the border's tangent size limit (dense Schur), ≥ 0
  double function_tolerance = 1e-6;   // stop when |Δcost| / cost ≤ this (Ceres' default)
  double parameter_tolerance = 1e-8;  // stop when |δ| ≤ tol (|x| + tol) (Ceres' default)
  double initial_radius = 1e4;        // trust-region radius μ (Ceres' default)
  int num_threads = 2;
  bool verbose = false;               // one line per iteration on stderr
  bool Check(std::string* problem = nullptr) const;
};

struct BandedLmSummary {
  int iterations = 0;                 // successful + unsuccessful steps
  int successful_steps = 0;
  double initial_cost = 0.0, final_cost = 0.0;  // ½ Σ ρ(|r|²)
  double residual_s = 0.0;            // cost-only evaluations (s)
  double jacobian_s = 0.0;            // evaluations with Jacobians and the normal equations (s)
  double linear_solver_s = 0.0;       // factorisations and solves (s)
  double total_s = 0.0;
  int num_parameters = 0;             // tangent dims of the varying blocks
  int num_residuals = 0;
  std::string termination;            // why it stopped
};

// A problem analysed once against a layout; Solve() may be called on it.
class BandedLm {
 public:
  // callback: the problem's evaluation callback (or nullptr); called like Ceres calls it.
  BandedLm(ceres::Problem* problem, ceres::EvaluationCallback* callback,
           const BandedLayout& layout, const BandedLmOptions& options);
  ~BandedLm();
  BandedLm(const BandedLm&) = delete;
  BandedLm& operator=(const BandedLm&) = delete;

  // False when the problem does not have the layout (a varying block outside it, a residual on
  // two chains or spanning more than max_band + 1 frames, too big a border); why() says which.
  bool ok() const;
  const std::string& why() const;
  // Runs LM from the problem's current parameter values and leaves the solution in them. The
  // callback last saw the returned state. VIPCAP_CHECK-fails unless ok().
  BandedLmSummary Solve();

 private:
  struct Impl;
  Impl* impl_;
};

}  // namespace vipcap
