// Per-joint 3D position uncertainty of a solved body problem (SIP or the joint fusion stage).
//
// Model. Every vipcap cost is whitened: residual = error / σ (inertial/sip_terms.h: orientation
// Log(·)/σ_ori, acceleration (Δ²p·rate² − a)/σ_acc, smoothness Δtrans·rate/σ_v; the pose prior
// √w·L⁻¹(θ − μ − A(θ_p − μ_p)) with L the prior's Cholesky factor, i.e. a Gaussian tempered by
// prior_weight w; joint limits (excess)/σ_lim; fusion/reprojection_cost.h √conf·(px − obs)/σ_px).
// So the Gauss–Newton approximation of the posterior covariance of the free parameters at the
// solution x̂ is
//     Σ = (JᵀJ)⁻¹,   J = ∂r/∂x at x̂ (free blocks only; held blocks are not variables: zero),
// with robust losses applied as Ceres' solver applies them (Huber: rows of outliers scaled by
// √ρ′). No a-posteriori variance factor is applied; JointUncertaintySummary::variance_factor
// = 2·cost/(m − n) is reported so a caller can rescale (≈ 1 when the σ's are right).
//
// Per requested state frame t of a person, the parameter covariance Σ_t of that frame's free
// blocks (θ_j for the active joints, trans_t; the diagonal blocks and the cross blocks among
// them, marginalised over everything else) is propagated through the forward kinematics of that
// frame: joint positions c(θ_t, trans_t) (inertial/body_kinematics.h), with the exact Jacobian
//     ∂c_i/∂θ_k = −Hat(c_i − c_k) · W_k   (k an active proper ancestor of i; W_k = Rw_k J_r(θ_k)),
//     ∂c_i/∂trans = I,                     ∂c_i/∂θ_i = 0 (a joint's own rotation moves its
//                                          children, not itself),
// so Cov(c_i) = G_i Σ_t G_iᵀ (3×3, m²) and the reported std is √diag (x, y, z in F^G, m).
// Linearised: valid while the std of the rotations is small against 1 rad.
// Manifolds: J and (JᵀJ)⁻¹ are in the blocks' tangent coordinates δ (ceres::Problem::Evaluate);
// a person block with a ceres::Manifold (e.g. inertial/rotation_manifold.h's multiplicative
// steps) is mapped back with P = PlusJacobian(x̂): Σ_x = P Σ_δ Pᵀ, so Σ_t is always in the
// axis-angle / metre parameters and, to first order, independent of the step parameterisation.
//
// Algorithms (CovarianceAlgorithm):
//   kSelectedInverse  (default) J is evaluated once (ceres::Problem::Evaluate, which runs the
//        problem's EvaluationCallback), JᵀJ is assembled in dense blocks, one block ("node") per
//        person and state frame (that frame's free joint and translation blocks) plus one node
//        per other free parameter block (camera, similarity, heading knots, persons not
//        requested), ordered time-major (all persons' frame t, then t+1, ...), every other node
//        right after the latest frame it shares a residual with (a camera after its frame, the
//        similarity block after the last one; untouched ones at the end), so L stays
//        block-banded. A block Cholesky JᵀJ = LLᵀ is followed by the selected inversion
//        of Takahashi et al. (1973): for node columns j from last to first, with S the nodes
//        below j in column j of L and B = L_Sj L_jj⁻¹,
//            Σ_Sj = −Σ_SS B,    Σ_jj = L_jj⁻ᵀ L_jj⁻¹ − Bᵀ Σ_Sj,
//        which needs Σ only on the pattern of L (Σ_SS is on it: S is a clique of the filled
//        graph). Time and memory are linear in the number of frames (the system is block-banded
//        with a few dense rows) — exact, no approximation beyond the Gauss–Newton model.
//        Measured (Release, 2 shared cores; SIP terms + a shared block on every 2nd frame, 16
//        active joints): 6 s one person 0.16 s; 30 s 1.2 s (L 115 MB); 30 s × 2 persons 2.0 s
//        (L 229 MB). Requesting only the video frames saves the propagation, not the
//        factorisation (the whole L is needed).
//   kCeresSparseQr  ceres::Covariance (SPARSE_QR) with exactly the per-frame block pairs. Exact
//        too, but Ceres solves one full triangular system pair per requested column, O(n ·
//        nnz(R)): quadratic in the sequence length (a reference for tests and small problems;
//        measured 1.4 / 8 / 38–57 s for 1 / 2 / 4 s of one person, ≳ 1 h extrapolated to 30 s).
//
// Accuracy (tests/fusion/uncertainty_test.cc, 40 re-solves). In the small-noise limit the
// prediction matches a Monte Carlo (whitened frame parameters: 1.04 for an expected 1 ± 0.03;
// joint positions: 1.14 ± 0.12). At SIP's σ's, with noise drawn independently per frame on the
// prior's mean, the acceleration terms make the problem strongly nonlinear: the whitened
// parameter scatter rose to 1.53 (weakly observed rotation splits), while the joint-position
// statistic stayed at 1.15 (same draws). Treat the std as a linearised estimate, not a bound.
//
// Rank. A free parameter no residual touches (a zero Jacobian column; both algorithms), a
// Cholesky pivot below the tolerance × its diagonal entry of JᵀJ (a null direction, e.g. an
// unobserved translation gauge; JointUncertaintyOptions::rank_tolerance), or ceres::Covariance
// failing, returns false with a reason naming the parameter; never throws for those (programmer
// errors — a person with no block in the problem, a frame out of range — do throw Error).
#pragma once

#include <Eigen/Core>
#include <string>
#include <vector>

#include <ceres/ceres.h>

#include "inertial/body_sequence.h"

namespace vipcap {

enum class CovarianceAlgorithm { kSelectedInverse, kCeresSparseQr };
const char* CovarianceAlgorithmName(CovarianceAlgorithm a);  // "selected-inverse" / "ceres-sparse-qr"

struct JointUncertaintyOptions {
  CovarianceAlgorithm algorithm = CovarianceAlgorithm::kSelectedInverse;  // see header comment
  // kSelectedInverse: a Cholesky pivot < max(rank_tolerance, 10·ε·N) × its diag(JᵀJ) is a null
  // direction (unitless; N = number of nodes, ε = 2.2e-16). Measured: round-off on a true null
  // direction (SIP's translation gauge) |ratio| ≤ 0.5·ε·N, e.g. 5.6e-14 at 1800 frames; smallest
  // determined pivots 4e-8 with 2D-like anchors, 2.6e-10 for 30 s of SIP translation with frame
  // 0 held (std 3.5 m at the end: determined, but only just).
  double rank_tolerance = 1e-13;
  bool apply_loss_function = true;        // robust losses reweight J as in the solve
  bool keep_joint_covariance = false;     // also return the 3×3 covariance per joint (m²)
  bool keep_parameter_covariance = false; // also return the frame's parameter covariance
  int num_threads = 2;                    // Jacobian evaluation (and Ceres' covariance)
  bool Check(std::string* problem = nullptr) const;
};

// One person whose parameter blocks (setup->ActiveJoints() joint blocks and the translation of
// every frame of *state) are in the problem, and the state frames whose uncertainty is wanted.
struct JointUncertaintyRequest {
  const BodySetup* setup = nullptr;
  const BodySequence* state = nullptr;
  std::vector<int> frames;  // state frames, any order, each in [0, state->num_frames)
};

struct FrameJointUncertainty {
  int frame = -1;                                                    // state frame
  Eigen::Matrix<double, 24, 3> joint_std_m = Eigen::Matrix<double, 24, 3>::Zero();  // x y z (m)
  std::vector<Eigen::Matrix3d> joint_covariance;  // 24 (m²), if keep_joint_covariance
  // If keep_parameter_covariance: (3K + 3)², K = setup->num_active(), layout of
  // FrameParameterLayout, in the parameters (axis-angle rad², rad·m, m²; see "Manifolds");
  // rows/columns of held blocks are zero.
  Eigen::MatrixXd parameter_covariance;
};

struct JointUncertaintySummary {
  std::string algorithm;
  int num_parameters = 0;       // free tangent dimensions n
  int num_residuals = 0;        // m
  int num_nodes = 0;            // kSelectedInverse: dense blocks of the factorisation
  double factor_megabytes = 0;  // kSelectedInverse: storage of L (MB)
  double min_pivot_ratio = 0;   // kSelectedInverse: smallest Cholesky pivot / diag(JᵀJ)
  double cost = 0.0;            // ½ Σ ρ(r²) at the state
  double variance_factor = 0.0; // 2·cost / (m − n) (0 if m ≤ n): not applied
  double jacobian_s = 0.0;      // Problem::Evaluate
  double covariance_s = 0.0;    // assembly + factorisation + selected inverse (or Ceres)
  double propagation_s = 0.0;   // forward-kinematics Jacobians and G Σ Gᵀ
  double total_s = 0.0;
  std::string BriefReport() const;  // one line
};

// The uncertainty at the problem's current parameter values (call right after the solve, while
// the problem and everything its cost functions point to are alive). result[p][k] belongs to
// requests[p].frames[k]. Returns false (reason set, result cleared) if the covariance cannot be
// computed. The problem's values are not changed.
bool ComputeJointUncertainty(ceres::Problem* problem,
                             const std::vector<JointUncertaintyRequest>& requests,
                             const JointUncertaintyOptions& options,
                             std::vector<std::vector<FrameJointUncertainty>>* result,
                             JointUncertaintySummary* summary, std::string* reason);

// Joint positions of one frame (row i: joint i, m, F^G, translation included) and their exact
// Jacobian (72 × (3K + 3); row 3i + c: coordinate c of joint i) with respect to the frame's
// parameters in FrameParameterLayout: θ_j for j in setup.ActiveJoints() (3 columns each, in that
// order), then trans (3). pose: 72 values; trans: 3.
void JointPositionJacobian(const BodySetup& setup, const double* pose, const double* trans,
                           Eigen::Matrix<double, 24, 3>* positions,
                           Eigen::Matrix<double, 72, Eigen::Dynamic>* jacobian);

}  // namespace vipcap
