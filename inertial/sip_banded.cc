#include "inertial/sip_banded.h"

#include <Eigen/Cholesky>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <memory>

#include "core/error.h"
#include "core/parallel.h"
#include "inertial/banded_lm.h"
#include "inertial/sip_terms.h"

namespace vipcap::sip_internal {
namespace {

using Clock = std::chrono::steady_clock;
double Since(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }

// Block-banded SPD matrix: n diagonal blocks of size b, two sub-diagonal blocks per row.
// Factorised in place into its lower Cholesky factor.
class BandedMatrix {
 public:
  void Resize(int n, int b) {
    n_ = n;
    b_ = b;
    blocks_.assign(3 * n, Eigen::MatrixXd::Zero(b, b));
  }
  void SetZero() {
    for (auto& m : blocks_) m.setZero();
  }
  // Block (i, i − k), k = 0, 1, 2.
  Eigen::MatrixXd& At(int i, int k) { return blocks_[3 * i + k]; }
  bool Factorize() {
    for (int i = 0; i < n_; ++i) {
      for (int k = 2; k >= 1; --k) {
        const int j = i - k;
        if (j < 0) continue;
        Eigen::MatrixXd& Lij = At(i, k);
        // Lij = (A_ij − Σ_{m=i−2}^{j−1} L_im L_jmᵀ) L_jj⁻ᵀ
        for (int mm = std::max(0, i - 2); mm < j; ++mm) {
          Lij.noalias() -= At(i, i - mm) * At(j, j - mm).transpose();
        }
        At(j, 0).triangularView<Eigen::Lower>().transpose().solveInPlace<Eigen::OnTheRight>(Lij);
      }
      Eigen::MatrixXd& Lii = At(i, 0);
      for (int mm = std::max(0, i - 2); mm < i; ++mm) {
        Lii.selfadjointView<Eigen::Lower>().rankUpdate(At(i, i - mm), -1.0);
      }
      Eigen::LLT<Eigen::Ref<Eigen::MatrixXd>> llt(Lii);
      if (llt.info() != Eigen::Success) return false;
      Lii.triangularView<Eigen::StrictlyUpper>().setZero();
    }
    return true;
  }
  // Solves L Lᵀ x = rhs in place (rhs: n blocks of b).
  void Solve(std::vector<Eigen::VectorXd>* x) {
    std::vector<Eigen::VectorXd>& v = *x;
    for (int i = 0; i < n_; ++i) {
      for (int k = 1; k <= 2 && i - k >= 0; ++k) v[i].noalias() -= At(i, k) * v[i - k];
      At(i, 0).triangularView<Eigen::Lower>().solveInPlace(v[i]);
    }
    for (int i = n_ - 1; i >= 0; --i) {
      At(i, 0).triangularView<Eigen::Lower>().transpose().solveInPlace(v[i]);
      for (int k = 1; k <= 2 && i - k >= 0; ++k) v[i - k].noalias() -= At(i, k).transpose() * v[i];
    }
  }

 private:
  int n_ = 0, b_ = 0;
  std::vector<Eigen::MatrixXd> blocks_;
};

struct FrameSystem {
  Eigen::MatrixXd H;       // d × d: J_tᵀ J_t (local residuals, undamped)
  Eigen::VectorXd g;       // d: full gradient Jᵀ r (local + coupled)
  Eigen::VectorXd diag;    // d: diag(JᵀJ) (local + coupled)
  Eigen::MatrixXd Q;       // m × d
  Eigen::LLT<Eigen::MatrixXd> llt;  // of H + D/μ
  Eigen::MatrixXd HinvQt;  // d × m
  Eigen::MatrixXd G;       // m × m
  Eigen::VectorXd y, delta, u;
  double local_cost = 0.0;
};

class BandedSip {
 public:
  BandedSip(const BodySetup& setup, const SipMeasurements& m, const PosePrior& prior,
            const SipOptions& options, bool with_acceleration, BodySequence* state)
      : setup_(setup), m_(m), prior_(prior), options_(options), acc_(with_acceleration),
        state_(state), cache_(setup, state, options.num_threads) {
    N_ = m.num_frames;
    S_ = setup.num_sensors();
    active_ = setup.ActiveJoints();
    offset_.assign(kBodyJoints, -1);
    for (size_t i = 0; i < active_.size(); ++i) offset_[active_[i]] = 3 * static_cast<int>(i);
    trans_ = acc_ && options.estimate_translation;
    d_ = 3 * static_cast<int>(active_.size()) + (trans_ ? 3 : 0);
    m_rows_ = acc_ ? 3 * S_ + (trans_ ? 3 : 0) : 0;
    const double deg = rotation_internal::kPi / 180.0;
    // Orientation costs (shared with the Ceres path).
    orientation_.resize(N_);
    for (int t = 0; t < N_; ++t) {
      for (int s = 0; s < S_; ++s) {
        if (!m.valid[s][t] || setup.bone_joints[s].empty()) continue;
        orientation_[t].emplace_back(std::make_unique<OrientationCost>(
            &cache_, t, s, m.global_from_sensor[s][t], m.bone_from_sensor[s],
            options.orientation_sigma_deg * deg));
      }
    }
    // Prior terms: one cost function per joint (the same for every frame).
    for (int j = 1; j < kBodyJoints; ++j) {
      const int p = prior.parents[j];
      const bool parent_matters = p > 0 && !prior.joints[j].parent_gain.isZero(0.0);
      const bool parent_active = parent_matters && setup.active[p];
      if (!setup.active[j] && !parent_active) continue;
      PriorJoint pj;
      pj.joint = j;
      pj.parent = parent_matters ? p : -1;
      pj.child_active = setup.active[j];
      pj.parent_active = parent_active;
      pj.cost.reset(PosePriorTerm::Create(prior, j, options.prior_weight, options.limit_sigma_rad,
                                          setup.active[j]));
      prior_terms_.push_back(std::move(pj));
    }
    acc_scale_ = m.rate_hz * m.rate_hz / options.acceleration_sigma_mps2;
    smooth_scale_ = m.rate_hz / options.velocity_sigma_mps;
    frames_.resize(N_);
    for (FrameSystem& f : frames_) {
      f.H.resize(d_, d_);
      f.g.resize(d_);
      f.diag.resize(d_);
      f.Q.setZero(m_rows_, d_);
      f.HinvQt.resize(d_, m_rows_);
      f.G.resize(m_rows_, m_rows_);
    }
    if (acc_) band_.Resize(N_, m_rows_);
  }

  SipPhaseSummary Run(const std::string& name, int iterations) {
    const auto start = Clock::now();
    SipPhaseSummary out;
    out.name = name;
    out.num_parameters = N_ * d_ - (trans_ ? 3 : 0);
    double eval_s = 0.0, solve_s = 0.0, residual_s = 0.0;
    auto t0 = Clock::now();
    double cost = Linearize();
    eval_s += Since(t0);
    out.initial_cost = cost;
    out.num_residuals = num_residuals_;
    LmTrustRegion region;  // Ceres' defaults
    int it = 0;
    std::string termination = "maximum number of iterations";
    std::vector<double> saved_pose, saved_trans;
    for (; it < iterations; ++it) {
      t0 = Clock::now();
      const bool ok = SolveStep(region.radius);
      solve_s += Since(t0);
      if (!ok) {
        region.Shrink();
        continue;
      }
      const double model_change = ModelCostChange();
      saved_pose = state_->pose;
      saved_trans = state_->trans;
      ApplyStep();
      t0 = Clock::now();
      const double new_cost = Cost();
      residual_s += Since(t0);
      const double rho = (cost - new_cost) / std::max(model_change, 1e-300);
      if (options_.verbose) {
        std::fprintf(stderr, "[%s] iter %3d  cost %.6e -> %.6e  rho %.3f  radius %.2e\n",
                     name.c_str(), it + 1, cost, new_cost, rho, region.radius);
      }
      if (region.Update(model_change, rho, std::isfinite(new_cost))) {
        const double relative = (cost - new_cost) / cost;
        t0 = Clock::now();
        cost = Linearize();
        eval_s += Since(t0);
        if (!options_.run_all_iterations && relative <= 1e-6) {
          termination = "function tolerance reached";
          ++it;
          break;
        }
      } else {
        state_->pose = saved_pose;
        state_->trans = saved_trans;
      }
    }
    // The cache must describe the returned state (Linearize() did after an accepted step).
    out.iterations = it;
    out.final_cost = cost;
    out.total_s = Since(start);
    out.kinematics_s = cache_.seconds();
    out.jacobian_s = eval_s;
    out.residual_s = residual_s;
    out.linear_solver_s = solve_s;
    out.termination = termination;
    return out;
  }

 private:
  struct PriorJoint {
    int joint, parent;
    bool child_active, parent_active;
    std::unique_ptr<ceres::CostFunction> cost;
  };

  // Evaluates every residual with Jacobians at the state; fills frames_ and coupled_; returns
  // the cost ½ Σ r².
  double Linearize() {
    cache_.Update(true);
    num_residuals_ = 0;
    ParallelFor(N_, options_.num_threads, 32, [&](int t) { LinearizeLocal(t); });
    double cost = 0.0;
    for (int t = 0; t < N_; ++t) cost += frames_[t].local_cost;
    for (int t = 0; t < N_; ++t) {
      num_residuals_ += 3 * static_cast<int>(orientation_[t].size()) + 6 * static_cast<int>(prior_terms_.size());
    }
    if (acc_) cost += LinearizeCoupled();
    return cost;
  }

  void LinearizeLocal(int t) {
    FrameSystem& f = frames_[t];
    f.H.setZero();
    f.g.setZero();
    f.local_cost = 0.0;
    // Block-sparse accumulation: each residual touches a few 3-column blocks.
    std::vector<int> cols;
    std::vector<Eigen::Matrix<double, 6, 3>> blocks;
    auto accumulate = [&](int rows, const double* r) {
      for (size_t a = 0; a < cols.size(); ++a) {
        f.g.segment<3>(cols[a]).noalias() += blocks[a].topRows(rows).transpose() *
                                              Eigen::Map<const Eigen::VectorXd>(r, rows);
        for (size_t b = 0; b < cols.size(); ++b) {
          if (cols[b] > cols[a]) continue;  // lower triangle (row block ≥ column block)
          f.H.block<3, 3>(cols[a], cols[b]).noalias() +=
              blocks[a].topRows(rows).transpose() * blocks[b].topRows(rows);
        }
      }
      for (int i = 0; i < rows; ++i) f.local_cost += 0.5 * r[i] * r[i];
    };
    double jac[8][18];
    double* jp[8];
    const double* params[8];
    for (const auto& cost : orientation_[t]) {
      const auto& refs = cost->blocks();
      for (size_t i = 0; i < refs.size(); ++i) {
        params[i] = state_->joint_at(t, refs[i].joint);
        jp[i] = jac[i];
      }
      double r[3];
      cost->Evaluate(params, r, jp);
      cols.clear();
      blocks.resize(refs.size());
      for (size_t i = 0; i < refs.size(); ++i) {
        cols.push_back(offset_[refs[i].joint]);
        blocks[i].topRows<3>() = Eigen::Map<const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>>(jac[i]);
      }
      accumulate(3, r);
    }
    static const double kZero[3] = {0.0, 0.0, 0.0};
    for (const PriorJoint& pj : prior_terms_) {
      const double* pp[2] = {state_->joint_at(t, pj.joint),
                             pj.parent >= 0 ? state_->joint_at(t, pj.parent) : kZero};
      double* jj[2] = {pj.child_active ? jac[0] : nullptr, pj.parent_active ? jac[1] : nullptr};
      double r[6];
      pj.cost->Evaluate(pp, r, jj);
      cols.clear();
      blocks.clear();
      if (pj.child_active) {
        cols.push_back(offset_[pj.joint]);
        blocks.push_back(Eigen::Map<const Eigen::Matrix<double, 6, 3, Eigen::RowMajor>>(jac[0]));
      }
      if (pj.parent_active) {
        cols.push_back(offset_[pj.parent]);
        blocks.push_back(Eigen::Map<const Eigen::Matrix<double, 6, 3, Eigen::RowMajor>>(jac[1]));
      }
      accumulate(6, r);
    }
    f.diag = f.H.diagonal();
    if (!acc_) return;
    // Q_t: site position derivatives and the translation selector.
    const FrameKinematics& k = CachedFrame(t);
    f.Q.setZero();
    for (int s = 0; s < S_; ++s) {
      const std::vector<int>& joints = setup_.vertex_joints[s];
      for (size_t n = 0; n < joints.size(); ++n) {
        f.Q.block<3, 3>(3 * s, offset_[joints[n]]) = k.sites[s].d_position[n];
      }
      if (trans_ && t > 0) f.Q.block<3, 3>(3 * s, d_ - 3).setIdentity();
    }
    if (trans_ && t > 0) f.Q.block<3, 3>(3 * S_, d_ - 3).setIdentity();
  }

  const FrameKinematics& CachedFrame(int t) {
    static const std::vector<KinematicsCache::BlockRef> kNone;
    return cache_.Get(t, kNone, nullptr, true, nullptr);
  }

  // β(row-frame t, frame k) per coupled row (m values); returns false if all zero.
  void Beta(int t, int k, Eigen::VectorXd* beta) const {
    beta->setZero(m_rows_);
    const int i = k - t + 1;  // acc: k ∈ {t−1, t, t+1}
    static constexpr double kC[3] = {1.0, -2.0, 1.0};
    if (t >= 1 && t + 1 < N_ && i >= 0 && i <= 2) {
      for (int s = 0; s < S_; ++s) {
        if (!m_.valid[s][t]) continue;
        for (int c = 0; c < 3; ++c) (*beta)[3 * s + c] = kC[i] * acc_scale_;
      }
    }
    if (trans_ && t + 1 < N_) {
      const double v = k == t ? -smooth_scale_ : (k == t + 1 ? smooth_scale_ : 0.0);
      for (int c = 0; c < 3; ++c) (*beta)[3 * S_ + c] = v;
    }
  }

  // Coupled residuals at the state (cache positions), their gradient and diagonal into frames_.
  double LinearizeCoupled() {
    coupled_.assign(N_, Eigen::VectorXd::Zero(m_rows_));
    std::vector<Eigen::VectorXd> u(N_);
    for (int t = 0; t < N_; ++t) u[t] = SiteVector(t);
    double cost = 0.0;
    Eigen::VectorXd beta;
    for (int t = 0; t < N_; ++t) {
      Eigen::VectorXd& r = coupled_[t];
      for (int k = t - 1; k <= t + 1; ++k) {
        if (k < 0 || k >= N_) continue;
        Beta(t, k, &beta);
        r += beta.cwiseProduct(u[k]);
      }
      if (t >= 1 && t + 1 < N_) {
        for (int s = 0; s < S_; ++s) {
          if (m_.valid[s][t]) {
            r.segment<3>(3 * s) -= m_.acc_in_global[s][t] / options_.acceleration_sigma_mps2;
            num_residuals_ += 3;
          }
        }
      }
      if (trans_ && t + 1 < N_) num_residuals_ += 3;
      cost += 0.5 * r.squaredNorm();
    }
    // Gradient Aᵀ r and diag(AᵀA), per frame k: Q_kᵀ Σ_t β(t,k) ∘ r_t and Σ_q w_q Q_k(q,:)².
    for (int k = 0; k < N_; ++k) {
      Eigen::VectorXd v = Eigen::VectorXd::Zero(m_rows_), w = Eigen::VectorXd::Zero(m_rows_);
      for (int t = k - 1; t <= k + 1; ++t) {
        if (t < 0 || t >= N_) continue;
        Beta(t, k, &beta);
        v += beta.cwiseProduct(coupled_[t]);
        w += beta.cwiseAbs2();
      }
      FrameSystem& f = frames_[k];
      f.g.noalias() += f.Q.transpose() * v;
      f.diag.noalias() += (f.Q.array().square().colwise() * w.array()).colwise().sum().matrix().transpose();
    }
    return cost;
  }

  // u_t: the site positions (m) and the translation, in coupled-row order.
  Eigen::VectorXd SiteVector(int t) {
    Eigen::VectorXd u(m_rows_);
    const FrameKinematics& k = CachedFrame(t);
    for (int s = 0; s < S_; ++s) u.segment<3>(3 * s) = k.sites[s].position;
    if (trans_) u.segment<3>(3 * S_) = Eigen::Map<const Eigen::Vector3d>(state_->trans_at(t));
    return u;
  }

  bool SolveStep(double radius) {
    bool ok = true;
    std::vector<char> frame_ok(N_, 1);
    ParallelFor(N_, options_.num_threads, 32, [&](int t) {
      FrameSystem& f = frames_[t];
      Eigen::MatrixXd Hd = f.H.selfadjointView<Eigen::Lower>();
      for (int i = 0; i < d_; ++i) Hd(i, i) += std::clamp(f.diag[i], 1e-6, 1e32) / radius;
      if (trans_ && t == 0) {  // frame 0's translation is held: δ = 0 there
        Hd.block(d_ - 3, 0, 3, d_).setZero();
        Hd.block(0, d_ - 3, d_, 3).setZero();
        Hd.block<3, 3>(d_ - 3, d_ - 3).setIdentity();
      }
      f.llt.compute(Hd);
      if (f.llt.info() != Eigen::Success) {
        frame_ok[t] = 0;
        return;
      }
      Eigen::VectorXd g = f.g;
      if (trans_ && t == 0) g.tail<3>().setZero();
      f.y = f.llt.solve(-g);
      if (acc_) {
        f.HinvQt = f.llt.solve(f.Q.transpose());
        f.G.noalias() = f.Q * f.HinvQt;
        f.u.noalias() = f.Q * f.y;
      }
    });
    for (char c : frame_ok) ok = ok && c;
    if (!ok) return false;
    if (!acc_) {
      for (FrameSystem& f : frames_) f.delta = f.y;
      return true;
    }
    // M = I + B G Bᵀ, banded over row-frames.
    band_.SetZero();
    Eigen::VectorXd b1, b2;
    for (int k = 0; k < N_; ++k) {
      const Eigen::MatrixXd& G = frames_[k].G;
      for (int t1 = k - 1; t1 <= k + 1; ++t1) {
        if (t1 < 0 || t1 >= N_) continue;
        Beta(t1, k, &b1);
        for (int t2 = k - 1; t2 <= t1; ++t2) {
          if (t2 < 0) continue;
          Beta(t2, k, &b2);
          band_.At(t1, t1 - t2).noalias() += b1.asDiagonal() * G * b2.asDiagonal();
        }
      }
    }
    for (int t = 0; t < N_; ++t) band_.At(t, 0).diagonal().array() += 1.0;
    // z = A y
    std::vector<Eigen::VectorXd> z(N_, Eigen::VectorXd::Zero(m_rows_));
    for (int t = 0; t < N_; ++t) {
      for (int k = t - 1; k <= t + 1; ++k) {
        if (k < 0 || k >= N_) continue;
        Beta(t, k, &b1);
        z[t] += b1.cwiseProduct(frames_[k].u);
      }
    }
    if (!band_.Factorize()) return false;
    band_.Solve(&z);  // z := w
    ParallelFor(N_, options_.num_threads, 32, [&](int k) {
      Eigen::VectorXd v = Eigen::VectorXd::Zero(m_rows_), beta;
      for (int t = k - 1; t <= k + 1; ++t) {
        if (t < 0 || t >= N_) continue;
        Beta(t, k, &beta);
        v += beta.cwiseProduct(z[t]);
      }
      FrameSystem& f = frames_[k];
      f.delta = f.y - f.HinvQt * v;
    });
    return true;
  }

  // −(gᵀδ + ½ |Jδ|²), Ceres' model cost change.
  double ModelCostChange() {
    double lin = 0.0, quad = 0.0;
    for (int t = 0; t < N_; ++t) {
      FrameSystem& f = frames_[t];
      lin += f.g.dot(f.delta) - (trans_ && t == 0 ? f.g.tail<3>().dot(f.delta.tail<3>()) : 0.0);
      quad += f.delta.dot(f.H.selfadjointView<Eigen::Lower>() * f.delta);
    }
    if (acc_) {
      std::vector<Eigen::VectorXd> u(N_);
      for (int t = 0; t < N_; ++t) u[t] = frames_[t].Q * frames_[t].delta;
      Eigen::VectorXd beta;
      for (int t = 0; t < N_; ++t) {
        Eigen::VectorXd r = Eigen::VectorXd::Zero(m_rows_);
        for (int k = t - 1; k <= t + 1; ++k) {
          if (k < 0 || k >= N_) continue;
          Beta(t, k, &beta);
          r += beta.cwiseProduct(u[k]);
        }
        quad += r.squaredNorm();
      }
    }
    return -(lin + 0.5 * quad);
  }

  void ApplyStep() {
    for (int t = 0; t < N_; ++t) {
      const Eigen::VectorXd& d = frames_[t].delta;
      for (size_t i = 0; i < active_.size(); ++i) {
        double* x = state_->joint_at(t, active_[i]);
        for (int c = 0; c < 3; ++c) x[c] += d[3 * i + c];
      }
      if (trans_ && t > 0) {
        double* x = state_->trans_at(t);
        for (int c = 0; c < 3; ++c) x[c] += d[d_ - 3 + c];
      }
    }
  }

  // ½ Σ r² at the state, residuals only.
  double Cost() {
    cache_.Update(false);
    std::vector<double> per_frame(N_, 0.0);
    static const double kZero[3] = {0.0, 0.0, 0.0};
    ParallelFor(N_, options_.num_threads, 32, [&](int t) {
      double c = 0.0;
      for (const auto& cost : orientation_[t]) {
        std::vector<const double*> params;
        for (const auto& ref : cost->blocks()) params.push_back(state_->joint_at(t, ref.joint));
        double r[3];
        cost->Evaluate(params.data(), r, nullptr);
        c += 0.5 * (r[0] * r[0] + r[1] * r[1] + r[2] * r[2]);
      }
      for (const PriorJoint& pj : prior_terms_) {
        const double* params[2] = {state_->joint_at(t, pj.joint),
                                   pj.parent >= 0 ? state_->joint_at(t, pj.parent) : kZero};
        double r[6];
        pj.cost->Evaluate(params, r, nullptr);
        for (double x : r) c += 0.5 * x * x;
      }
      per_frame[t] = c;
    });
    double cost = 0.0;
    for (double c : per_frame) cost += c;
    if (acc_) {
      std::vector<Eigen::VectorXd> u(N_);
      for (int t = 0; t < N_; ++t) {
        const FrameKinematics& k = cache_.Get(t, {}, nullptr, false, nullptr);
        u[t].resize(m_rows_);
        for (int s = 0; s < S_; ++s) u[t].segment<3>(3 * s) = k.sites[s].position;
        if (trans_) u[t].segment<3>(3 * S_) = Eigen::Map<const Eigen::Vector3d>(state_->trans_at(t));
      }
      Eigen::VectorXd beta;
      for (int t = 0; t < N_; ++t) {
        Eigen::VectorXd r = Eigen::VectorXd::Zero(m_rows_);
        for (int k = t - 1; k <= t + 1; ++k) {
          if (k < 0 || k >= N_) continue;
          Beta(t, k, &beta);
          r += beta.cwiseProduct(u[k]);
        }
        if (t >= 1 && t + 1 < N_) {
          for (int s = 0; s < S_; ++s) {
            if (m_.valid[s][t]) r.segment<3>(3 * s) -= m_.acc_in_global[s][t] / options_.acceleration_sigma_mps2;
          }
        }
        cost += 0.5 * r.squaredNorm();
      }
    }
    return cost;
  }

  const BodySetup& setup_;
  const SipMeasurements& m_;
  const PosePrior& prior_;
  const SipOptions& options_;
  bool acc_;
  BodySequence* state_;
  KinematicsCache cache_;
  int N_ = 0, S_ = 0, d_ = 0, m_rows_ = 0;
  bool trans_ = false;
  std::vector<int> active_, offset_;
  std::vector<std::vector<std::unique_ptr<OrientationCost>>> orientation_;
  std::vector<PriorJoint> prior_terms_;
  double acc_scale_ = 0.0, smooth_scale_ = 0.0;
  std::vector<FrameSystem> frames_;
  std::vector<Eigen::VectorXd> coupled_;
  BandedMatrix band_;
  int num_residuals_ = 0;
};

}  // namespace

SipPhaseSummary SolveBandedPhase(const std::string& name, const BodySetup& setup,
                                 const SipMeasurements& m, const PosePrior& prior,
                                 const SipOptions& options, bool with_acceleration,
                                 int iterations, BodySequence* state) {
  BandedSip solver(setup, m, prior, options, with_acceleration, state);
  return solver.Run(name, iterations);
}

}  // namespace vipcap::sip_internal
