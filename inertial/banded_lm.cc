#include "inertial/banded_lm.h"

#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <limits>
#include <unordered_map>

#include "core/error.h"
#include "core/parallel.h"

namespace vipcap {

bool BandedLmOptions::Check(std::string* problem) const {
  auto fail = [&](const std::string& m) {
    if (problem) *problem = m;
    return false;
  };
  if (max_iterations < 0) return fail(StrCat("max_iterations ", max_iterations, " < 0"));
  if (max_band < 0) return fail(StrCat("max_band ", max_band, " < 0"));
  if (max_border_dims < 0) return fail(StrCat("max_border_dims ", max_border_dims, " < 0"));
  if (!(function_tolerance >= 0.0)) return fail("function_tolerance must be ≥ 0");
  if (!(parameter_tolerance >= 0.0)) return fail("parameter_tolerance must be ≥ 0");
  if (!(initial_radius > 0.0)) return fail("initial_radius must be > 0");
  if (num_threads < 1) return fail("num_threads must be ≥ 1");
  return true;
}

namespace {

using Clock = std::chrono::steady_clock;
double Since(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }
using Mat = Eigen::MatrixXd;
using Vec = Eigen::VectorXd;
using RowMat = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

struct BlockInfo {
  double* values = nullptr;
  int ambient = 0, tangent = 0;
  const ceres::Manifold* manifold = nullptr;
  int chain = -1;   // −1: border
  int frame = 0;
  int offset = 0;   // in the frame's (or the border's) tangent vector
  RowMat plus_jacobian;  // ambient × tangent at the linearisation point (manifolds only)
};

struct ResidualInfo {
  const ceres::CostFunction* cost = nullptr;
  const ceres::LossFunction* loss = nullptr;
  std::vector<double*> params;
  std::vector<int> block;  // per parameter: index into blocks, −1 = constant
  int rows = 0;
  int chain = -1;          // −1: border blocks only
  size_t storage = 0;      // offset of [r (rows), J_k (rows × tangent, row-major) ...]
};

struct Chain {
  int frames = 0;
  std::vector<int> dim;     // per frame: tangent dims
  std::vector<int> residuals;
  std::vector<Mat> H, L;    // (t, k) at [t (B + 1) + k]: block (t, t − k); H undamped
  std::vector<Mat> C;       // per frame: dim × border
  std::vector<Vec> g;       // per frame
  Mat E;                    // border × border (this chain's residuals)
  Vec gz;
  std::vector<Mat> R;       // per frame: dim × (1 + border): [y, W] after the solve
  std::vector<Vec> delta;
};

}  // namespace

struct BandedLm::Impl {
  ceres::Problem* problem;
  ceres::EvaluationCallback* callback;
  BandedLmOptions options;
  std::string why;
  bool ok = false;
  int B = 0, border_dims = 0, num_residual_rows = 0, num_parameters = 0;
  std::vector<BlockInfo> blocks;
  std::vector<ResidualInfo> residuals;
  std::vector<Chain> chains;
  std::vector<int> border_residuals;
  std::vector<double> storage;
  Mat E0;  // border-only residuals
  Vec gz0;
  Vec delta_z;
  double residual_s = 0.0, jacobian_s = 0.0, linear_s = 0.0;

  Impl(ceres::Problem* p, ceres::EvaluationCallback* cb, const BandedLayout& layout,
       const BandedLmOptions& o)
      : problem(p), callback(cb), options(o) {
    std::string problem_text;
    VIPCAP_CHECK(options.Check(&problem_text), "BandedLmOptions: ", problem_text);
    B = options.max_band;
    Analyse(layout);
  }

  bool Fail(const std::string& m) {
    why = m;
    return false;
  }

  bool Varying(double* values) const {
    return problem->HasParameterBlock(values) && !problem->IsParameterBlockConstant(values) &&
           problem->ParameterBlockTangentSize(values) > 0;
  }

  void Analyse(const BandedLayout& layout) {
    std::unordered_map<const double*, int> index;
    auto add = [&](double* values, int chain, int frame, int* offset) {
      if (!Varying(values) || index.count(values)) return;
      BlockInfo b;
      b.values = values;
      b.ambient = problem->ParameterBlockSize(values);
      b.tangent = problem->ParameterBlockTangentSize(values);
      b.manifold = problem->GetManifold(values);
      b.chain = chain;
      b.frame = frame;
      b.offset = *offset;
      *offset += b.tangent;
      index[values] = static_cast<int>(blocks.size());
      blocks.push_back(std::move(b));
    };
    chains.resize(layout.chains.size());
    for (size_t c = 0; c < layout.chains.size(); ++c) {
      Chain& ch = chains[c];
      ch.frames = static_cast<int>(layout.chains[c].size());
      ch.dim.assign(ch.frames, 0);
      for (int t = 0; t < ch.frames; ++t) {
        for (double* v : layout.chains[c][t]) add(v, static_cast<int>(c), t, &ch.dim[t]);
        num_parameters += ch.dim[t];
      }
    }
    for (double* v : layout.border) add(v, -1, 0, &border_dims);
    num_parameters += border_dims;
    if (border_dims > options.max_border_dims) {
      Fail(StrCat("the border has ", border_dims, " dims (limit ", options.max_border_dims, ")"));
      return;
    }
    std::vector<double*> all;
    problem->GetParameterBlocks(&all);
    for (double* v : all) {
      if (Varying(v) && !index.count(v)) {
        Fail(StrCat("a varying parameter block of size ", problem->ParameterBlockSize(v),
                    " is in no frame of the layout and not in the border"));
        return;
      }
    }
    std::vector<ceres::ResidualBlockId> ids;
    problem->GetResidualBlocks(&ids);
    size_t offset = 0;
    for (ceres::ResidualBlockId id : ids) {
      ResidualInfo r;
      r.cost = problem->GetCostFunctionForResidualBlock(id);
      r.loss = problem->GetLossFunctionForResidualBlock(id);
      problem->GetParameterBlocksForResidualBlock(id, &r.params);
      r.rows = r.cost->num_residuals();
      int tmin = std::numeric_limits<int>::max(), tmax = -1, width = 0;
      for (double* v : r.params) {
        const auto it = index.find(v);
        const int b = it == index.end() ? -1 : it->second;
        r.block.push_back(b);
        if (b < 0) continue;
        width += blocks[b].tangent;
        if (blocks[b].chain < 0) continue;
        if (r.chain >= 0 && r.chain != blocks[b].chain) {
          Fail("a residual block couples two chains");
          return;
        }
        r.chain = blocks[b].chain;
        tmin = std::min(tmin, blocks[b].frame);
        tmax = std::max(tmax, blocks[b].frame);
      }
      if (tmax >= 0 && tmax - tmin > B) {
        Fail(StrCat("a residual block spans frames ", tmin, "..", tmax, " (max band ", B, ")"));
        return;
      }
      // A residual on constant blocks only adds a constant to the cost: kept for the cost.
      r.storage = offset;
      offset += static_cast<size_t>(r.rows) * (1 + width);
      num_residual_rows += r.rows;
      const int i = static_cast<int>(residuals.size());
      if (r.chain >= 0) {
        chains[r.chain].residuals.push_back(i);
      } else {
        border_residuals.push_back(i);
      }
      residuals.push_back(std::move(r));
    }
    storage.assign(offset, 0.0);
    for (Chain& ch : chains) {
      ch.H.assign(static_cast<size_t>(ch.frames) * (B + 1), Mat());
      ch.L = ch.H;
      ch.C.resize(ch.frames);
      ch.g.resize(ch.frames);
      ch.R.resize(ch.frames);
      ch.delta.resize(ch.frames);
      for (int t = 0; t < ch.frames; ++t) {
        for (int k = 0; k <= B && t - k >= 0; ++k) At(ch.H, t, k).setZero(ch.dim[t], ch.dim[t - k]);
        ch.C[t].setZero(ch.dim[t], border_dims);
        ch.g[t].setZero(ch.dim[t]);
      }
    }
    ok = true;
  }

  Mat& At(std::vector<Mat>& m, int t, int k) const { return m[static_cast<size_t>(t) * (B + 1) + k]; }

  // ---- Evaluation

  // Residual i's cost ½ ρ(|r|²) at the current values; with `linearize` also the corrected
  // residual and tangent Jacobians into storage. False if the cost function failed or is not finite.
  bool EvaluateResidual(int i, bool linearize, double* cost) {
    const ResidualInfo& r = residuals[i];
    thread_local std::vector<double> residual, jac;
    thread_local std::vector<double*> jac_ptrs;
    residual.assign(r.rows, 0.0);
    jac_ptrs.assign(r.params.size(), nullptr);
    if (linearize) {
      size_t size = 0;
      for (size_t k = 0; k < r.params.size(); ++k) {
        if (r.block[k] >= 0) size += static_cast<size_t>(r.rows) * blocks[r.block[k]].ambient;
      }
      jac.assign(size, 0.0);
      size = 0;
      for (size_t k = 0; k < r.params.size(); ++k) {
        if (r.block[k] < 0) continue;
        jac_ptrs[k] = jac.data() + size;
        size += static_cast<size_t>(r.rows) * blocks[r.block[k]].ambient;
      }
    }
    if (!r.cost->Evaluate(r.params.data(), residual.data(), linearize ? jac_ptrs.data() : nullptr)) {
      return false;
    }
    Eigen::Map<Vec> res(residual.data(), r.rows);
    if (!res.allFinite()) return false;
    const double s = res.squaredNorm();
    double rho[3] = {s, 1.0, 0.0};
    if (r.loss) r.loss->Evaluate(s, rho);
    *cost = 0.5 * rho[0];
    if (!linearize) return true;
    // Ceres' corrector: J ← √ρ' (J − (α/s) r rᵀ J), r ← √ρ' / (1 − α) r.
    const double sqrt_rho1 = std::sqrt(std::max(rho[1], 0.0));
    double alpha = 0.0;
    if (r.loss && s > 0.0 && rho[2] > 0.0 && rho[1] > 0.0) {
      alpha = 1.0 - std::sqrt(std::max(0.0, 1.0 + 2.0 * s * rho[2] / rho[1]));
    }
    double* out = storage.data() + r.storage;
    Eigen::Map<Vec> out_r(out, r.rows);
    out += r.rows;
    for (size_t k = 0; k < r.params.size(); ++k) {
      if (r.block[k] < 0) continue;
      const BlockInfo& b = blocks[r.block[k]];
      Eigen::Map<const RowMat> ja(jac_ptrs[k], r.rows, b.ambient);
      Eigen::Map<RowMat> jt(out, r.rows, b.tangent);
      if (b.manifold) {
        jt.noalias() = ja * b.plus_jacobian;
      } else {
        jt = ja;
      }
      if (r.loss) {
        if (alpha != 0.0) {
          const Eigen::RowVectorXd rt_j = res.transpose() * jt;
          jt -= (alpha / s) * res * rt_j;
        }
        jt *= sqrt_rho1;
      }
      out += static_cast<size_t>(r.rows) * b.tangent;
    }
    out_r = res * (r.loss ? sqrt_rho1 / (1.0 - alpha) : 1.0);
    if (!std::isfinite(*cost)) return false;
    return true;
  }

  // Σ cost over the residuals (fixed order: deterministic); +∞ if any evaluation failed.
  double Evaluate(bool linearize) {
    if (callback) callback->PrepareForEvaluation(linearize, true);
    if (linearize) {
      ParallelFor(static_cast<int>(blocks.size()), options.num_threads, 256, [&](int i) {
        BlockInfo& b = blocks[i];
        if (!b.manifold) return;
        b.plus_jacobian.resize(b.ambient, b.tangent);
        b.manifold->PlusJacobian(b.values, b.plus_jacobian.data());
      });
    }
    const int n = static_cast<int>(residuals.size());
    std::vector<double> costs(n, 0.0);
    std::vector<char> good(n, 1);
    ParallelFor(n, options.num_threads, 256, [&](int i) {
      good[i] = EvaluateResidual(i, linearize, &costs[i]) ? 1 : 0;
    });
    double total = 0.0;
    for (int i = 0; i < n; ++i) {
      if (!good[i]) return std::numeric_limits<double>::infinity();
      total += costs[i];
    }
    return total;
  }

  // target(row.., col..) += Aᵀ Q for R × 3 row-major A, Q: fixed sizes (unrolled).
  template <int R>
  static void AddBlock3(const double* a, const double* q, Mat* target, int row, int col) {
    using M = Eigen::Matrix<double, R, 3, Eigen::RowMajor>;
    target->block<3, 3>(row, col).noalias() += Eigen::Map<const M>(a).transpose() * Eigen::Map<const M>(q);
  }

  // Adds residual i's (stored) normal-equation contributions to H/C/g of its chain, or to E/gz:
  // one dense JᵀJ of the residual's columns, scattered block by block.
  void Accumulate(int i, Chain* ch, Mat* E, Vec* gz) {
    const ResidualInfo& r = residuals[i];
    const double* base = storage.data() + r.storage;
    Eigen::Map<const Vec> res(base, r.rows);
    struct Part {
      const BlockInfo* b;
      int col;
      const double* j;  // rows × tangent, row-major, in storage
    };
    thread_local std::vector<Part> parts;
    thread_local Mat J;
    thread_local Vec Jtr;
    parts.clear();
    int width = 0;
    for (size_t k = 0; k < r.params.size(); ++k) {
      if (r.block[k] < 0) continue;
      parts.push_back({&blocks[r.block[k]], width, nullptr});
      width += blocks[r.block[k]].tangent;
    }
    if (width == 0) return;
    J.resize(r.rows, width);
    const double* p = base + r.rows;
    for (Part& a : parts) {
      a.j = p;
      J.middleCols(a.col, a.b->tangent) = Eigen::Map<const RowMat>(p, r.rows, a.b->tangent);
      p += static_cast<size_t>(r.rows) * a.b->tangent;
    }
    // Few rows (2–6): coefficient-wise products beat GEMM's packing here, and only the blocks
    // the band stores (frame(a) ≥ frame(q)) are formed.
    Jtr.noalias() = J.transpose().lazyProduct(res);
    for (const Part& a : parts) {
      const int ta = a.b->tangent;
      const bool a_border = a.b->chain < 0;
      if (a_border) {
        gz->segment(a.b->offset, ta) += Jtr.segment(a.col, ta);
      } else {
        ch->g[a.b->frame].segment(a.b->offset, ta) += Jtr.segment(a.col, ta);
      }
      for (const Part& q : parts) {
        const int tq = q.b->tangent;
        const bool q_border = q.b->chain < 0;
        Mat* target = nullptr;
        if (a_border && q_border) {
          target = E;
        } else if (!a_border && q_border) {
          target = &ch->C[a.b->frame];
        } else if (!a_border && !q_border && a.b->frame >= q.b->frame) {
          target = &At(ch->H, a.b->frame, a.b->frame - q.b->frame);
        } else {
          continue;
        }
        const int row = a.b->offset, col = q.b->offset;
        if (ta == 3 && tq == 3 && r.rows == 2) {
          AddBlock3<2>(a.j, q.j, target, row, col);
        } else if (ta == 3 && tq == 3 && r.rows == 3) {
          AddBlock3<3>(a.j, q.j, target, row, col);
        } else if (ta == 3 && tq == 3 && r.rows == 6) {
          AddBlock3<6>(a.j, q.j, target, row, col);
        } else {
          target->block(a.b->offset, q.b->offset, ta, tq).noalias() +=
              J.middleCols(a.col, ta).transpose().lazyProduct(J.middleCols(q.col, tq));
        }
      }
    }
  }

  double Linearize() {
    const auto t0 = Clock::now();
    const double cost = Evaluate(true);
    if (!std::isfinite(cost)) {
      jacobian_s += Since(t0);
      return cost;
    }
    ParallelFor(static_cast<int>(chains.size()), options.num_threads, 1, [&](int c) {
      Chain& ch = chains[c];
      for (Mat& m : ch.H) m.setZero();
      for (int t = 0; t < ch.frames; ++t) {
        ch.C[t].setZero();
        ch.g[t].setZero();
      }
      ch.E.setZero(border_dims, border_dims);
      ch.gz.setZero(border_dims);
      for (int i : ch.residuals) Accumulate(i, &ch, &ch.E, &ch.gz);
    });
    E0.setZero(border_dims, border_dims);
    gz0.setZero(border_dims);
    for (int i : border_residuals) Accumulate(i, nullptr, &E0, &gz0);
    for (const Chain& ch : chains) {
      E0 += ch.E;
      gz0 += ch.gz;
    }
    jacobian_s += Since(t0);
    return cost;
  }

  // ---- Linear algebra

  static double Damping(double d, double radius) { return std::clamp(d, 1e-6, 1e32) / radius; }

  bool FactorChain(Chain& ch, double radius) {
    for (int t = 0; t < ch.frames; ++t) {
      for (int k = 0; k <= B && t - k >= 0; ++k) At(ch.L, t, k) = At(ch.H, t, k);
      Mat& d = At(ch.L, t, 0);
      for (int i = 0; i < ch.dim[t]; ++i) d(i, i) += Damping(At(ch.H, t, 0)(i, i), radius);
    }
    for (int t = 0; t < ch.frames; ++t) {
      if (ch.dim[t] == 0) continue;
      for (int k = B; k >= 1; --k) {
        const int j = t - k;
        if (j < 0 || ch.dim[j] == 0) continue;
        Mat& Ltj = At(ch.L, t, k);
        for (int m = std::max(0, t - B); m < j; ++m) {
          if (ch.dim[m] == 0) continue;
          Ltj.noalias() -= At(ch.L, t, t - m) * At(ch.L, j, j - m).transpose();
        }
        At(ch.L, j, 0).triangularView<Eigen::Lower>().transpose().solveInPlace<Eigen::OnTheRight>(Ltj);
      }
      Mat& Ltt = At(ch.L, t, 0);
      for (int m = std::max(0, t - B); m < t; ++m) {
        if (ch.dim[m] == 0) continue;
        Ltt.selfadjointView<Eigen::Lower>().rankUpdate(At(ch.L, t, t - m), -1.0);
      }
      Eigen::LLT<Eigen::Ref<Mat>> llt(Ltt);
      if (llt.info() != Eigen::Success) return false;
      Ltt.triangularView<Eigen::StrictlyUpper>().setZero();
    }
    return true;
  }

  // R_t := (L Lᵀ)⁻¹ [−g, C] per frame.
  void SolveChain(Chain& ch) {
    for (int t = 0; t < ch.frames; ++t) {
      ch.R[t].resize(ch.dim[t], 1 + border_dims);
      ch.R[t].col(0) = -ch.g[t];
      ch.R[t].rightCols(border_dims) = ch.C[t];
    }
    for (int t = 0; t < ch.frames; ++t) {
      if (ch.dim[t] == 0) continue;
      for (int k = 1; k <= B && t - k >= 0; ++k) {
        if (ch.dim[t - k]) ch.R[t].noalias() -= At(ch.L, t, k) * ch.R[t - k];
      }
      At(ch.L, t, 0).triangularView<Eigen::Lower>().solveInPlace(ch.R[t]);
    }
    for (int t = ch.frames - 1; t >= 0; --t) {
      if (ch.dim[t] == 0) continue;
      At(ch.L, t, 0).triangularView<Eigen::Lower>().transpose().solveInPlace(ch.R[t]);
      for (int k = 1; k <= B && t - k >= 0; ++k) {
        if (ch.dim[t - k]) ch.R[t - k].noalias() -= At(ch.L, t, k).transpose() * ch.R[t];
      }
    }
  }

  bool SolveStep(double radius) {
    const auto t0 = Clock::now();
    std::vector<char> good(chains.size(), 1);
    ParallelFor(static_cast<int>(chains.size()), options.num_threads, 1, [&](int c) {
      if (!FactorChain(chains[c], radius)) {
        good[c] = 0;
        return;
      }
      SolveChain(chains[c]);
    });
    bool ok_all = std::all_of(good.begin(), good.end(), [](char g) { return g != 0; });
    if (ok_all) {
      delta_z.setZero(border_dims);
      if (border_dims > 0) {
        Mat S = E0;
        for (int i = 0; i < border_dims; ++i) S(i, i) += Damping(E0(i, i), radius);
        Vec rhs = -gz0;
        for (const Chain& ch : chains) {
          for (int t = 0; t < ch.frames; ++t) {
            if (ch.dim[t] == 0) continue;
            S.noalias() -= ch.C[t].transpose() * ch.R[t].rightCols(border_dims);
            rhs.noalias() -= ch.C[t].transpose() * ch.R[t].col(0);
          }
        }
        Eigen::LLT<Mat> llt(S);
        if (llt.info() != Eigen::Success) {
          ok_all = false;
        } else {
          delta_z = llt.solve(rhs);
        }
      }
      if (ok_all) {
        for (Chain& ch : chains) {
          for (int t = 0; t < ch.frames; ++t) {
            ch.delta[t] = ch.R[t].col(0);
            if (border_dims > 0 && ch.dim[t] > 0) ch.delta[t].noalias() -= ch.R[t].rightCols(border_dims) * delta_z;
          }
        }
      }
    }
    linear_s += Since(t0);
    return ok_all;
  }

  // −(gᵀδ + ½ δᵀ JᵀJ δ): the decrease the linear model predicts.
  double ModelCostChange() const {
    double lin = gz0.dot(delta_z), quad = delta_z.dot(E0 * delta_z);
    for (const Chain& ch : chains) {
      for (int t = 0; t < ch.frames; ++t) {
        if (ch.dim[t] == 0) continue;
        const Vec& d = ch.delta[t];
        lin += ch.g[t].dot(d);
        quad += d.dot(ch.H[static_cast<size_t>(t) * (B + 1)] * d);
        for (int k = 1; k <= B && t - k >= 0; ++k) {
          if (ch.dim[t - k]) quad += 2.0 * d.dot(ch.H[static_cast<size_t>(t) * (B + 1) + k] * ch.delta[t - k]);
        }
        if (border_dims > 0) quad += 2.0 * d.dot(ch.C[t] * delta_z);
      }
    }
    return -(lin + 0.5 * quad);
  }

  // ---- State

  void Save(std::vector<double>* x) const {
    x->clear();
    for (const BlockInfo& b : blocks) x->insert(x->end(), b.values, b.values + b.ambient);
  }
  void Restore(const std::vector<double>& x) {
    size_t o = 0;
    for (BlockInfo& b : blocks) {
      std::copy(x.begin() + o, x.begin() + o + b.ambient, b.values);
      o += b.ambient;
    }
  }
  // x ← x ⊞ δ; returns |δ|.
  double ApplyStep() {
    double norm2 = 0.0;
    std::vector<double> tmp;
    for (BlockInfo& b : blocks) {
      const double* d = b.chain < 0 ? delta_z.data() + b.offset
                                    : chains[b.chain].delta[b.frame].data() + b.offset;
      for (int i = 0; i < b.tangent; ++i) norm2 += d[i] * d[i];
      if (b.manifold) {
        tmp.assign(b.values, b.values + b.ambient);
        b.manifold->Plus(tmp.data(), d, b.values);
      } else {
        for (int i = 0; i < b.ambient; ++i) b.values[i] += d[i];
      }
    }
    return std::sqrt(norm2);
  }
  double StateNorm() const {
    double n2 = 0.0;
    for (const BlockInfo& b : blocks) {
      for (int i = 0; i < b.ambient; ++i) n2 += b.values[i] * b.values[i];
    }
    return std::sqrt(n2);
  }

  BandedLmSummary Solve() {
    VIPCAP_CHECK(ok, "BandedLm::Solve on a problem without the banded layout: ", why);
    const auto start = Clock::now();
    residual_s = jacobian_s = linear_s = 0.0;
    BandedLmSummary out;
    out.num_parameters = num_parameters;
    out.num_residuals = num_residual_rows;
    double cost = Linearize();
    out.initial_cost = cost;
    if (!std::isfinite(cost)) {
      throw Error("banded LM: the cost is not finite at the start");
    }
    LmTrustRegion region;
    region.radius = options.initial_radius;
    std::string termination = "maximum number of iterations";
    bool callback_at_state = true;
    std::vector<double> saved;
    int it = 0;
    for (; it < options.max_iterations; ++it) {
      if (region.radius < 1e-32) {
        termination = "trust region radius too small";
        break;
      }
      if (!SolveStep(region.radius)) {
        region.Shrink();
        continue;
      }
      const double model_change = ModelCostChange();
      Save(&saved);
      const double x_norm = StateNorm();
      const double step_norm = ApplyStep();
      if (step_norm <= options.parameter_tolerance * (x_norm + options.parameter_tolerance)) {
        Restore(saved);
        termination = "parameter tolerance reached";
        ++it;
        break;
      }
      const auto t0 = Clock::now();
      const double new_cost = Evaluate(false);
      residual_s += Since(t0);
      callback_at_state = false;
      const double rho = (cost - new_cost) / std::max(model_change, 1e-300);
      if (options.verbose) {
        std::fprintf(stderr, "[banded lm] iter %3d  cost %.6e -> %.6e  rho %.3f  radius %.2e\n", it + 1,
                     cost, new_cost, rho, region.radius);
      }
      if (region.Update(model_change, rho, std::isfinite(new_cost))) {
        ++out.successful_steps;
        const double relative = (cost - new_cost) / cost;
        cost = Linearize();
        callback_at_state = true;
        if (!std::isfinite(cost)) {
          throw Error("banded LM: a Jacobian evaluation failed at an accepted point");
        }
        if (relative <= options.function_tolerance) {
          termination = "function tolerance reached";
          ++it;
          break;
        }
      } else {
        Restore(saved);
      }
    }
    if (!callback_at_state && callback) callback->PrepareForEvaluation(true, true);
    out.iterations = it;
    out.final_cost = cost;
    out.termination = termination;
    out.residual_s = residual_s;
    out.jacobian_s = jacobian_s;
    out.linear_solver_s = linear_s;
    out.total_s = Since(start);
    return out;
  }
};

BandedLm::BandedLm(ceres::Problem* problem, ceres::EvaluationCallback* callback,
                   const BandedLayout& layout, const BandedLmOptions& options)
    : impl_(new Impl(problem, callback, layout, options)) {}
BandedLm::~BandedLm() { delete impl_; }
bool BandedLm::ok() const { return impl_->ok; }
const std::string& BandedLm::why() const { return impl_->why; }
BandedLmSummary BandedLm::Solve() { return impl_->Solve(); }

}  // namespace vipcap
