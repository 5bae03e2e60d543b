#include "fusion/uncertainty.h"

#include <Eigen/Cholesky>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <set>
#include <tuple>
#include <unordered_map>
#include <unordered_set>
#include <utility>

#include <ceres/covariance.h>

#include "core/error.h"
#include "core/parallel.h"
#include "core/rotation.h"
#include "inertial/body_kinematics.h"

namespace vipcap {

namespace {

using Clock = std::chrono::steady_clock;
double Seconds(Clock::time_point start) {
  return std::chrono::duration<double>(Clock::now() - start).count();
}

// A free parameter block of the problem.
struct FreeBlock {
  double* values = nullptr;
  int size = 0;         // tangent size
  int column = 0;       // first column in J
  int person = -1;      // −1: not a requested person's block
  int frame = -1;
  int joint = -2;       // −1: translation
  int layout = -1;      // offset in FrameParameterLayout (person blocks)
  // Person blocks: ∂x/∂δ at δ = 0 (3 × size): the manifold's PlusJacobian, or I without one.
  // J and Σ are in tangent coordinates δ; Σ_x = P Σ_δ Pᵀ (first order).
  Eigen::MatrixXd plus_jacobian;
};

// Σ_ab in tangent coordinates → the (layout_a, layout_b) 3×3 block of the frame's covariance
// in the parameters themselves.
void PlaceBlock(const FreeBlock& a, const FreeBlock& b, const Eigen::MatrixXd& tangent_ab,
                Eigen::MatrixXd* full) {
  full->block<3, 3>(a.layout, b.layout) = a.plus_jacobian * tangent_ab * b.plus_jacobian.transpose();
}

std::string Describe(const FreeBlock& b, int index,
                     const std::vector<JointUncertaintyRequest>& requests) {
  if (b.person >= 0) {
    return b.joint < 0 ? StrCat("person ", b.person, " frame ", b.frame, " translation")
                       : StrCat("person ", b.person, " frame ", b.frame, " joint ", b.joint);
  }
  // Memory of a requested state that is not one of its parameters (an inactive joint)?
  for (size_t p = 0; p < requests.size(); ++p) {
    const std::vector<double>& pose = requests[p].state->pose;
    if (b.values >= pose.data() && b.values < pose.data() + pose.size()) {
      const long offset = b.values - pose.data();
      return StrCat("person ", p, " frame ", offset / 72, " joint ", (offset % 72) / 3,
                    " (not an active joint of the setup)");
    }
  }
  return StrCat("parameter block #", index, " (tangent size ", b.size,
                ", not a requested person's)");
}

// The free blocks: every requested person's frame blocks first (frame-major, layout order), then
// every other free block in the problem's order. frame_blocks[p][t] lists indices into blocks.
struct Variables {
  std::vector<FreeBlock> blocks;
  std::vector<std::vector<std::vector<int>>> frame_blocks;
  int num_columns = 0;
};

// Every parameter block in the order the problem's residual blocks first use it (the order the
// problem was built in), then any block no residual uses. Problem::GetParameterBlocks alone
// orders by address, which changes from run to run, and with it the covariance's last digits.
std::vector<double*> OtherBlocksInProblemOrder(ceres::Problem* problem) {
  std::vector<double*> ordered;
  std::unordered_set<const double*> seen;
  std::vector<ceres::ResidualBlockId> residuals;
  problem->GetResidualBlocks(&residuals);
  std::vector<double*> blocks;
  for (ceres::ResidualBlockId id : residuals) {
    problem->GetParameterBlocksForResidualBlock(id, &blocks);
    for (double* b : blocks) {
      if (seen.insert(b).second) ordered.push_back(b);
    }
  }
  std::vector<double*> all;
  problem->GetParameterBlocks(&all);
  for (double* b : all) {
    if (seen.insert(b).second) ordered.push_back(b);
  }
  return ordered;
}

Variables CollectVariables(ceres::Problem* problem,
                           const std::vector<JointUncertaintyRequest>& requests) {
  Variables v;
  std::unordered_map<const double*, int> claimed;
  const int P = static_cast<int>(requests.size());
  v.frame_blocks.resize(P);
  auto add = [&](double* values, int size, int person, int frame, int joint, int layout) {
    FreeBlock b;
    b.values = values;
    b.size = size;
    b.column = v.num_columns;
    b.person = person;
    b.frame = frame;
    b.joint = joint;
    b.layout = layout;
    v.num_columns += size;
    v.blocks.push_back(b);
    return static_cast<int>(v.blocks.size()) - 1;
  };
  for (int p = 0; p < P; ++p) {
    const JointUncertaintyRequest& r = requests[p];
    VIPCAP_CHECK(r.setup != nullptr && r.state != nullptr, "uncertainty request ", p,
                 ": null setup or state");
    VIPCAP_CHECK(static_cast<int>(r.setup->active.size()) == kBodyJoints, "uncertainty request ",
                 p, ": setup has ", r.setup->active.size(), " active flags");
    const BodySequence& s = *r.state;
    for (int t : r.frames) {
      VIPCAP_CHECK(t >= 0 && t < s.num_frames, "uncertainty request ", p, ": frame ", t,
                   " outside [0, ", s.num_frames, ")");
    }
    const std::vector<int> active = r.setup->ActiveJoints();
    v.frame_blocks[p].resize(s.num_frames);
    int present = 0;
    for (int t = 0; t < s.num_frames; ++t) {
      for (size_t k = 0; k <= active.size(); ++k) {
        const int joint = k < active.size() ? active[k] : -1;
        // The problem holds non-const pointers to the same memory.
        double* values = const_cast<double*>(joint >= 0 ? s.joint_at(t, joint) : s.trans_at(t));
        if (!problem->HasParameterBlock(values)) continue;
        ++present;
        VIPCAP_CHECK(claimed.emplace(values, p).second, "uncertainty request ", p,
                     ": its state is also another request's");
        if (problem->IsParameterBlockConstant(values)) continue;
        VIPCAP_CHECK(problem->ParameterBlockSize(values) == 3, "person ", p, " frame ", t,
                     ": block of size ", problem->ParameterBlockSize(values), " (expected 3)");
        const int size = problem->ParameterBlockTangentSize(values);
        if (size == 0) continue;
        const int b = add(values, size, p, t, joint, 3 * static_cast<int>(k));
        Eigen::MatrixXd& plus = v.blocks[b].plus_jacobian;
        if (const ceres::Manifold* m = problem->GetManifold(values)) {
          Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> J(3, size);
          VIPCAP_CHECK(m->PlusJacobian(values, J.data()), "person ", p, " frame ", t,
                       ": the manifold's PlusJacobian failed");
          plus = J;
        } else {
          plus = Eigen::MatrixXd::Identity(3, 3);
        }
        v.frame_blocks[p][t].push_back(b);
      }
    }
    VIPCAP_CHECK(present > 0, "uncertainty request ", p,
                 ": none of its parameter blocks is in the problem");
  }
  for (double* values : OtherBlocksInProblemOrder(problem)) {
    if (claimed.count(values) || problem->IsParameterBlockConstant(values)) continue;
    const int size = problem->ParameterBlockTangentSize(values);
    if (size == 0) continue;
    add(values, size, -1, -1, -2, -1);
  }
  return v;
}

// ---- Block Cholesky + selected inverse --------------------------------------------------------

// JᵀJ in dense node blocks, factorised in place and selectively inverted (header comment).
class SelectedInverse {
 public:
  // node_of_column: node (elimination position) of each column of J; local_of_column: offset in
  // that node; node_size: columns per node.
  SelectedInverse(std::vector<int> node_size, std::vector<int> node_of_column,
                  std::vector<int> local_of_column)
      : size_(std::move(node_size)), node_of_(std::move(node_of_column)),
        local_of_(std::move(local_of_column)) {}

  // Pattern of L from J's rows.
  void Analyze(const ceres::CRSMatrix& J) {
    const int N = static_cast<int>(size_.size());
    std::vector<std::vector<int>> lower(N);
    std::vector<int> nodes, previous;
    for (int r = 0; r < J.num_rows; ++r) {
      RowNodes(J, r, &nodes);
      if (nodes == previous) continue;  // the rows of one residual block: same nodes
      for (size_t a = 0; a < nodes.size(); ++a) {
        for (size_t b = a + 1; b < nodes.size(); ++b) lower[nodes[a]].push_back(nodes[b]);
      }
      previous = nodes;
    }
    below_.assign(N, {});
    std::vector<std::vector<int>> children(N);
    std::vector<int> mark(N, -1);
    for (int j = 0; j < N; ++j) {
      std::vector<int>& s = below_[j];
      mark[j] = j;
      auto take = [&](int a) {
        if (mark[a] != j) {
          mark[a] = j;
          s.push_back(a);
        }
      };
      for (int a : lower[j]) take(a);
      for (int c : children[j]) {
        for (int a : below_[c]) take(a);
      }
      std::sort(s.begin(), s.end());
      if (!s.empty()) children[s.front()].push_back(j);
      std::vector<int>().swap(lower[j]);
    }
    diag_.resize(N);
    off_.resize(N);
    double doubles = 0.0;
    for (int j = 0; j < N; ++j) {
      diag_[j].setZero(size_[j], size_[j]);
      off_[j].resize(below_[j].size());
      for (size_t k = 0; k < below_[j].size(); ++k) {
        off_[j][k].setZero(size_[below_[j][k]], size_[j]);
        doubles += static_cast<double>(size_[below_[j][k]]) * size_[j];
      }
      doubles += static_cast<double>(size_[j]) * size_[j];
    }
    megabytes_ = doubles * sizeof(double) / 1e6;
  }

  // Adds JᵀJ; keeps diag(JᵀJ) per node (local order).
  void Assemble(const ceres::CRSMatrix& J) {
    scale_.resize(size_.size());
    for (size_t k = 0; k < size_.size(); ++k) scale_[k].setZero(size_[k]);
    struct Entry {
      int node, local;
      double value;
    };
    std::vector<Entry> e;
    for (int r = 0; r < J.num_rows; ++r) {
      e.clear();
      for (int idx = J.rows[r]; idx < J.rows[r + 1]; ++idx) {
        const int c = J.cols[idx];
        const double value = J.values[idx];
        if (value == 0.0) continue;
        e.push_back({node_of_[c], local_of_[c], value});
        scale_[node_of_[c]][local_of_[c]] += value * value;
      }
      std::sort(e.begin(), e.end(), [](const Entry& x, const Entry& y) { return x.node < y.node; });
      for (size_t a = 0; a < e.size();) {
        size_t a_end = a;
        while (a_end < e.size() && e[a_end].node == e[a].node) ++a_end;
        // Diagonal block of node e[a].node.
        Eigen::MatrixXd& d = diag_[e[a].node];
        for (size_t i = a; i < a_end; ++i) {
          for (size_t k = a; k < a_end; ++k) d(e[i].local, e[k].local) += e[i].value * e[k].value;
        }
        // Blocks (later node, this node).
        for (size_t b = a_end; b < e.size();) {
          size_t b_end = b;
          while (b_end < e.size() && e[b_end].node == e[b].node) ++b_end;
          Eigen::MatrixXd& m = off_[e[a].node][Position(e[a].node, e[b].node)];
          for (size_t i = b; i < b_end; ++i) {
            for (size_t k = a; k < a_end; ++k) m(e[i].local, e[k].local) += e[i].value * e[k].value;
          }
          b = b_end;
        }
        a = a_end;
      }
    }
  }

  // In place: diag_ ← L_jj, off_ ← L_ij. On a null direction (pivot < tolerance × diag(JᵀJ))
  // returns false with the node, the offset in it of the failing pivot, and the pivot ratio.
  bool Factorize(double tolerance, int* bad_node, int* bad_local, double* bad_ratio) {
    const int N = static_cast<int>(size_.size());
    min_pivot_ratio_ = std::numeric_limits<double>::infinity();
    for (int j = 0; j < N; ++j) {
      const int q = CholeskyInPlace(&diag_[j], scale_[j], tolerance, bad_ratio);
      if (q >= 0) {
        *bad_node = j;
        *bad_local = q;
        return false;
      }
      std::vector<Eigen::MatrixXd>& col = off_[j];
      const auto Lt = diag_[j].transpose().triangularView<Eigen::Upper>();
      for (Eigen::MatrixXd& m : col) Lt.solveInPlace<Eigen::OnTheRight>(m);  // A L⁻ᵀ
      // Schur complement: A_ik −= L_ij L_kjᵀ for i ≥ k in below_[j]. below_[j] beyond k is a
      // subset of below_[k] (clique property): one merge walk per k.
      const std::vector<int>& S = below_[j];
      for (size_t b = 0; b < S.size(); ++b) {
        const int k = S[b];
        diag_[k].noalias() -= col[b] * col[b].transpose();
        const std::vector<int>& Sk = below_[k];
        size_t pos = 0;
        for (size_t a = b + 1; a < S.size(); ++a) {
          while (pos < Sk.size() && Sk[pos] < S[a]) ++pos;
          VIPCAP_CHECK(pos < Sk.size() && Sk[pos] == S[a], "selected inverse: pattern");
          off_[k][pos].noalias() -= col[a] * col[b].transpose();
        }
      }
    }
    return true;
  }

  // Σ = (LLᵀ)⁻¹ on the pattern, columns last to first; hands the diagonal block of each wanted
  // node to keep(j, Σ_jj) as soon as it is known and releases what no later step needs.
  template <typename Keep>
  void Invert(const std::vector<char>& wanted, const Keep& keep) {
    const int N = static_cast<int>(size_.size());
    // Σ's column k is read while processing column j iff k ∈ below_[j]: last needed at the
    // smallest such j.
    std::vector<int> last_use(N);
    for (int k = 0; k < N; ++k) last_use[k] = k;
    for (int j = 0; j < N; ++j) {
      for (int k : below_[j]) last_use[k] = std::min(last_use[k], j);
    }
    std::vector<std::vector<int>> release(N);
    for (int k = 0; k < N; ++k) release[last_use[k]].push_back(k);
    zdiag_.assign(N, Eigen::MatrixXd());
    zoff_.assign(N, {});
    for (int j = N - 1; j >= 0; --j) {
      const std::vector<int>& S = below_[j];
      const int sj = size_[j];
      Eigen::MatrixXd U = Eigen::MatrixXd::Identity(sj, sj);
      diag_[j].triangularView<Eigen::Lower>().solveInPlace(U);  // L_jj⁻¹
      std::vector<Eigen::MatrixXd> B(S.size());
      for (size_t a = 0; a < S.size(); ++a) B[a].noalias() = off_[j][a] * U;
      std::vector<Eigen::MatrixXd> Z(S.size());
      for (size_t a = 0; a < S.size(); ++a) {
        Z[a].setZero(size_[S[a]], sj);
        for (size_t b = 0; b < S.size(); ++b) {
          if (a == b) {
            Z[a].noalias() -= zdiag_[S[a]] * B[b];
          } else if (S[a] > S[b]) {
            Z[a].noalias() -= zoff_[S[b]][Position(S[b], S[a])] * B[b];
          } else {
            Z[a].noalias() -= zoff_[S[a]][Position(S[a], S[b])].transpose() * B[b];
          }
        }
      }
      Eigen::MatrixXd D;
      D.noalias() = U.transpose() * U;
      for (size_t a = 0; a < S.size(); ++a) D.noalias() -= B[a].transpose() * Z[a];
      zdiag_[j] = 0.5 * (D + D.transpose());
      zoff_[j] = std::move(Z);
      if (wanted[j]) keep(j, zdiag_[j]);
      // L's column j is not needed again.
      Eigen::MatrixXd().swap(diag_[j]);
      std::vector<Eigen::MatrixXd>().swap(off_[j]);
      for (int k : release[j]) {
        Eigen::MatrixXd().swap(zdiag_[k]);
        std::vector<Eigen::MatrixXd>().swap(zoff_[k]);
      }
    }
  }

  double megabytes() const { return megabytes_; }
  double min_pivot_ratio() const { return min_pivot_ratio_; }

 private:
  // Dense lower Cholesky of A in place (upper part zeroed). Returns −1, or the first index
  // whose pivot / scale is below the tolerance (its ratio in *ratio).
  int CholeskyInPlace(Eigen::MatrixXd* A, const Eigen::VectorXd& scale, double tolerance,
                      double* ratio) {
    Eigen::MatrixXd& a = *A;
    const int n = static_cast<int>(a.rows());
    for (int k = 0; k < n; ++k) {
      const double d = a(k, k) - a.row(k).head(k).squaredNorm();
      const double r = d / scale[k];
      if (!(r >= tolerance) || !std::isfinite(r)) {
        *ratio = r;
        return k;
      }
      min_pivot_ratio_ = std::min(min_pivot_ratio_, r);
      const double l = std::sqrt(d);
      a(k, k) = l;
      const int m = n - k - 1;
      if (m > 0) {
        a.col(k).tail(m) -= a.block(k + 1, 0, m, k) * a.row(k).head(k).transpose();
        a.col(k).tail(m) /= l;
      }
    }
    a.triangularView<Eigen::StrictlyUpper>().setZero();
    return -1;
  }

  // Sorted unique nodes of row r of J.
  void RowNodes(const ceres::CRSMatrix& J, int r, std::vector<int>* nodes) const {
    nodes->clear();
    for (int idx = J.rows[r]; idx < J.rows[r + 1]; ++idx) nodes->push_back(node_of_[J.cols[idx]]);
    std::sort(nodes->begin(), nodes->end());
    nodes->erase(std::unique(nodes->begin(), nodes->end()), nodes->end());
  }
  // Index of node i (> j) in below_[j].
  int Position(int j, int i) const {
    const std::vector<int>& s = below_[j];
    const auto it = std::lower_bound(s.begin(), s.end(), i);
    VIPCAP_CHECK(it != s.end() && *it == i, "selected inverse: node ", i, " not below ", j);
    return static_cast<int>(it - s.begin());
  }

  std::vector<int> size_, node_of_, local_of_;
  std::vector<std::vector<int>> below_;
  std::vector<Eigen::MatrixXd> diag_;
  std::vector<std::vector<Eigen::MatrixXd>> off_;
  std::vector<Eigen::MatrixXd> zdiag_;
  std::vector<std::vector<Eigen::MatrixXd>> zoff_;
  std::vector<Eigen::VectorXd> scale_;
  double megabytes_ = 0.0;
  double min_pivot_ratio_ = 0.0;
};

// J at the current values over the free blocks (columns in v's order), the cost, and the check
// that every free column is touched by some residual.
bool EvaluateJacobian(ceres::Problem* problem, const Variables& v,
                      const std::vector<JointUncertaintyRequest>& requests,
                      const JointUncertaintyOptions& options, ceres::CRSMatrix* J,
                      JointUncertaintySummary* summary, std::string* reason) {
  const auto start = Clock::now();
  ceres::Problem::EvaluateOptions eval;
  for (const FreeBlock& b : v.blocks) eval.parameter_blocks.push_back(b.values);
  eval.apply_loss_function = options.apply_loss_function;
  // One thread: Ceres' multi-threaded Evaluate is not bitwise reproducible (its per-thread
  // accumulation order varies); with several threads identical runs gave joint stds that differed
  // in the 9th digit (tests/pipeline/golden_test.cc compares them bit for bit).
  eval.num_threads = 1;
  double cost = 0.0;
  if (!problem->Evaluate(eval, &cost, nullptr, nullptr, J)) {
    *reason = "ceres::Problem::Evaluate failed at the solution (a cost function returned false)";
    return false;
  }
  VIPCAP_CHECK(J->num_cols == v.num_columns, "Jacobian has ", J->num_cols,
               " columns, expected ", v.num_columns);
  summary->cost = cost;
  summary->num_residuals = J->num_rows;
  std::vector<char> touched(J->num_cols, 0);
  for (size_t idx = 0; idx < J->cols.size(); ++idx) {
    if (J->values[idx] != 0.0) touched[J->cols[idx]] = 1;
  }
  for (int b = 0; b < static_cast<int>(v.blocks.size()); ++b) {
    for (int c = 0; c < v.blocks[b].size; ++c) {
      if (touched[v.blocks[b].column + c]) continue;
      *reason = StrCat("rank-deficient Jacobian: ", Describe(v.blocks[b], b, requests),
                       " component ", c,
                       " is free but no residual depends on it here (hold it constant or "
                       "observe it)");
      return false;
    }
  }
  summary->jacobian_s = Seconds(start);
  return true;
}

// The elimination's nodes: one per (person, frame) with free blocks, one per other free block.
struct NodeGraph {
  std::vector<int> node_of_block;            // per free block
  std::vector<std::vector<int>> node_blocks;  // per node: its free blocks
  std::vector<int> node_time;                 // state frame of a frame node, else −1
  std::vector<int> node_person;               // person of a frame node, else −1
  std::vector<std::vector<int>> frame_node;   // [p][t]: the frame's node, or −1
  std::vector<int> column_block;              // per column of J: its free block
  int max_frames = 0;
  int size() const { return static_cast<int>(node_blocks.size()); }
};

NodeGraph BuildNodes(const Variables& v, const std::vector<JointUncertaintyRequest>& requests,
                     int num_columns) {
  const int P = static_cast<int>(requests.size());
  const int nb = static_cast<int>(v.blocks.size());
  NodeGraph g;
  g.node_of_block.assign(nb, -1);
  g.frame_node.resize(P);
  for (int p = 0; p < P; ++p) {
    g.frame_node[p].assign(requests[p].state->num_frames, -1);
    g.max_frames = std::max(g.max_frames, requests[p].state->num_frames);
  }
  for (int p = 0; p < P; ++p) {
    for (int t = 0; t < requests[p].state->num_frames; ++t) {
      if (v.frame_blocks[p][t].empty()) continue;
      g.frame_node[p][t] = static_cast<int>(g.node_blocks.size());
      for (int b : v.frame_blocks[p][t]) g.node_of_block[b] = g.frame_node[p][t];
      g.node_blocks.push_back(v.frame_blocks[p][t]);
      g.node_time.push_back(t);
      g.node_person.push_back(p);
    }
  }
  for (int b = 0; b < nb; ++b) {
    if (g.node_of_block[b] >= 0) continue;
    g.node_of_block[b] = static_cast<int>(g.node_blocks.size());
    g.node_blocks.push_back({b});
    g.node_time.push_back(-1);
    g.node_person.push_back(-1);
  }
  g.column_block.resize(num_columns);
  for (int b = 0; b < nb; ++b) {
    for (int c = 0; c < v.blocks[b].size; ++c) g.column_block[v.blocks[b].column + c] = b;
  }
  return g;
}

// Elimination order (the node at each position): time-major; every other node right after the
// latest frame it shares a residual with (a camera after its video frame's state frames, the
// similarity block last), nodes tied to no frame at the very end. This keeps L block-banded: a
// node eliminated late but touched early would stay in the pattern of every column in between.
std::vector<int> EliminationOrder(const ceres::CRSMatrix& J, const NodeGraph& g) {
  const int N = g.size();
  std::vector<int> key(N, -1);
  for (int n = 0; n < N; ++n) key[n] = g.node_time[n];
  std::vector<int> nodes;
  for (int r = 0; r < J.num_rows; ++r) {
    nodes.clear();
    int latest = -1;
    for (int idx = J.rows[r]; idx < J.rows[r + 1]; ++idx) {
      const int n = g.node_of_block[g.column_block[J.cols[idx]]];
      nodes.push_back(n);
      latest = std::max(latest, g.node_time[n]);
    }
    for (int n : nodes) {
      if (g.node_time[n] < 0) key[n] = std::max(key[n], latest);
    }
  }
  std::vector<int> order(N);
  for (int n = 0; n < N; ++n) order[n] = n;
  auto sort_key = [&](int n) {
    const bool other = g.node_time[n] < 0;
    const long long t = other && key[n] < 0 ? static_cast<long long>(g.max_frames) + 1 : key[n];
    return std::make_tuple(t, other ? 1 : 0, other ? n : g.node_person[n]);
  };
  std::sort(order.begin(), order.end(), [&](int a, int b) { return sort_key(a) < sort_key(b); });
  return order;
}

// Where each column of J goes once the nodes are in elimination order.
struct NodeLayout {
  std::vector<int> node_size;                     // per position: columns
  std::vector<int> node_of_column, local_of_column;  // per column of J: position, local offset
  std::vector<std::vector<int>> block_local;      // per position: local offset of each block
  std::vector<std::vector<int>> column_of_local;  // per position: column of J of each offset
};

NodeLayout LayOutNodes(const Variables& v, const NodeGraph& g, const std::vector<int>& order,
                       int num_columns) {
  const int N = g.size();
  NodeLayout l;
  l.node_size.assign(N, 0);
  l.node_of_column.resize(num_columns);
  l.local_of_column.resize(num_columns);
  l.block_local.resize(N);
  for (int k = 0; k < N; ++k) {
    const int n = order[k];
    for (int b : g.node_blocks[n]) {
      l.block_local[k].push_back(l.node_size[k]);
      for (int c = 0; c < v.blocks[b].size; ++c) {
        l.node_of_column[v.blocks[b].column + c] = k;
        l.local_of_column[v.blocks[b].column + c] = l.node_size[k] + c;
      }
      l.node_size[k] += v.blocks[b].size;
    }
  }
  // Column index (in J) of each node's local offset q: for the pivot diagnostics.
  l.column_of_local.resize(N);
  for (int c = 0; c < num_columns; ++c) {
    std::vector<int>& m = l.column_of_local[l.node_of_column[c]];
    if (static_cast<int>(m.size()) <= l.local_of_column[c]) m.resize(l.local_of_column[c] + 1);
    m[l.local_of_column[c]] = c;
  }
  return l;
}

// The Cholesky of JᵀJ (J freed first); false with the reason naming the undetermined column.
bool FactorizeNormalEquations(ceres::CRSMatrix* J, const Variables& v, const NodeGraph& g,
                              const NodeLayout& l,
                              const std::vector<JointUncertaintyRequest>& requests,
                              const JointUncertaintyOptions& options, SelectedInverse* si,
                              JointUncertaintySummary* summary, std::string* reason) {
  si->Analyze(*J);
  si->Assemble(*J);
  // Free the Jacobian before the factorisation.
  std::vector<int>().swap(J->cols);
  std::vector<int>().swap(J->rows);
  std::vector<double>().swap(J->values);
  summary->factor_megabytes = si->megabytes();
  // Round-off on a true null direction grows with the elimination chain: measured |ratio| ≈
  // (0.1–0.5)·ε·N on SIP's translation gauge for N = 20..7200 frame nodes (e.g. 5.6e-14 at
  // 1800); 10·ε·N keeps a ≥ 20× margin over it.
  const double tolerance =
      std::max(options.rank_tolerance, 10.0 * std::numeric_limits<double>::epsilon() * g.size());
  int bad_node = -1, bad_local = -1;
  double bad_ratio = 0.0;
  if (!si->Factorize(tolerance, &bad_node, &bad_local, &bad_ratio)) {
    const int c = l.column_of_local[bad_node][bad_local];
    const int b = g.column_block[c];
    *reason = StrCat("rank-deficient Jacobian: ", Describe(v.blocks[b], b, requests), " component ",
                     c - v.blocks[b].column,
                     " is not determined once the parameters before it are (Cholesky pivot / "
                     "diag(JᵀJ) = ", bad_ratio, " < tolerance ", tolerance,
                     "): a gauge freedom or an unobserved combination, e.g. a translation "
                     "nothing anchors");
    return false;
  }
  summary->min_pivot_ratio = si->min_pivot_ratio();
  return true;
}

// The requested frames' covariances out of the selected inverse, in the full (joints, trans)
// layout of each person's frame.
void InvertRequestedFrames(SelectedInverse* si, const Variables& v, const NodeGraph& g,
                           const NodeLayout& l, const std::vector<int>& order,
                           const std::vector<JointUncertaintyRequest>& requests,
                           std::vector<std::vector<Eigen::MatrixXd>>* frame_cov) {
  const int P = static_cast<int>(requests.size());
  const int N = g.size();
  std::vector<int> position(N);
  for (int k = 0; k < N; ++k) position[order[k]] = k;
  std::vector<char> wanted(N, 0);
  for (int p = 0; p < P; ++p) {
    for (int t : requests[p].frames) {
      if (g.frame_node[p][t] >= 0) wanted[position[g.frame_node[p][t]]] = 1;
    }
  }
  frame_cov->assign(P, {});
  for (int p = 0; p < P; ++p) frame_cov->at(p).resize(requests[p].state->num_frames);
  si->Invert(wanted, [&](int k, const Eigen::MatrixXd& cov) {
    const int n = order[k];
    const int p = g.node_person[n], t = g.node_time[n];
    const int L = 3 * (requests[p].setup->num_active() + 1);
    Eigen::MatrixXd full = Eigen::MatrixXd::Zero(L, L);
    const std::vector<int>& blocks = g.node_blocks[n];
    for (size_t a = 0; a < blocks.size(); ++a) {
      for (size_t b = 0; b < blocks.size(); ++b) {
        const FreeBlock& ba = v.blocks[blocks[a]];
        const FreeBlock& bb = v.blocks[blocks[b]];
        PlaceBlock(ba, bb, cov.block(l.block_local[k][a], l.block_local[k][b], ba.size, bb.size),
                   &full);
      }
    }
    (*frame_cov)[p][t] = std::move(full);
  });
}

// Every requested frame's variances finite and ≥ 0.
bool CheckFrameVariances(const std::vector<JointUncertaintyRequest>& requests,
                         const std::vector<std::vector<Eigen::MatrixXd>>& frame_cov,
                         std::string* reason) {
  const int P = static_cast<int>(requests.size());
  for (int p = 0; p < P; ++p) {
    std::vector<char> frame_wanted(requests[p].state->num_frames, 0);
    for (int t : requests[p].frames) frame_wanted[t] = 1;
    for (int t = 0; t < requests[p].state->num_frames; ++t) {
      if (!frame_wanted[t]) continue;
      const Eigen::MatrixXd& c = frame_cov[p][t];
      for (int q = 0; q < c.rows(); ++q) {
        if (!std::isfinite(c(q, q)) || c(q, q) < 0.0) {
          *reason = StrCat("person ", p, " frame ", t, ": non-finite or negative variance (",
                           c(q, q), "): the normal equations are numerically singular");
          return false;
        }
      }
    }
  }
  return true;
}

// Frame parameter covariances [p][t] (only requested frames filled; empty = no free block) by
// the selected inverse.
bool CovarianceBySelectedInverse(ceres::Problem* problem, const Variables& v,
                                 const std::vector<JointUncertaintyRequest>& requests,
                                 const JointUncertaintyOptions& options,
                                 std::vector<std::vector<Eigen::MatrixXd>>* frame_cov,
                                 JointUncertaintySummary* summary, std::string* reason) {
  ceres::CRSMatrix J;
  if (!EvaluateJacobian(problem, v, requests, options, &J, summary, reason)) return false;
  const auto start = Clock::now();
  const NodeGraph g = BuildNodes(v, requests, J.num_cols);
  const std::vector<int> order = EliminationOrder(J, g);
  const NodeLayout l = LayOutNodes(v, g, order, J.num_cols);
  summary->num_nodes = g.size();
  SelectedInverse si(l.node_size, l.node_of_column, l.local_of_column);
  if (!FactorizeNormalEquations(&J, v, g, l, requests, options, &si, summary, reason)) return false;
  InvertRequestedFrames(&si, v, g, l, order, requests, frame_cov);
  if (!CheckFrameVariances(requests, *frame_cov, reason)) return false;
  summary->covariance_s = Seconds(start);
  return true;
}

bool CovarianceByCeres(ceres::Problem* problem, const Variables& v,
                       const std::vector<JointUncertaintyRequest>& requests,
                       const JointUncertaintyOptions& options,
                       std::vector<std::vector<Eigen::MatrixXd>>* frame_cov,
                       JointUncertaintySummary* summary, std::string* reason) {
  {
    ceres::CRSMatrix J;  // for the cost and the untouched-column check only
    if (!EvaluateJacobian(problem, v, requests, options, &J, summary, reason)) return false;
  }
  const auto start = Clock::now();
  const int P = static_cast<int>(requests.size());
  std::set<std::pair<const double*, const double*>> pairs;
  for (int p = 0; p < P; ++p) {
    for (int t : requests[p].frames) {
      const std::vector<int>& f = v.frame_blocks[p][t];
      for (size_t a = 0; a < f.size(); ++a) {
        for (size_t b = a; b < f.size(); ++b) pairs.emplace(v.blocks[f[a]].values, v.blocks[f[b]].values);
      }
    }
  }
  ceres::Covariance::Options co;
  co.algorithm_type = ceres::SPARSE_QR;
  co.num_threads = options.num_threads;
  co.apply_loss_function = options.apply_loss_function;
  ceres::Covariance covariance(co);
  const std::vector<std::pair<const double*, const double*>> list(pairs.begin(), pairs.end());
  if (!covariance.Compute(list, problem)) {
    *reason = "ceres::Covariance::Compute (SPARSE_QR) failed: the Jacobian is rank deficient "
              "or the QR factorisation failed (Ceres' log names the rank)";
    return false;
  }
  frame_cov->assign(P, {});
  for (int p = 0; p < P; ++p) {
    frame_cov->at(p).resize(requests[p].state->num_frames);
    const int L = 3 * (requests[p].setup->num_active() + 1);
    for (int t : requests[p].frames) {
      Eigen::MatrixXd full = Eigen::MatrixXd::Zero(L, L);
      const std::vector<int>& f = v.frame_blocks[p][t];
      for (size_t a = 0; a < f.size(); ++a) {
        for (size_t b = a; b < f.size(); ++b) {
          const FreeBlock& ba = v.blocks[f[a]];
          const FreeBlock& bb = v.blocks[f[b]];
          Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> m(ba.size, bb.size);
          covariance.GetCovarianceBlockInTangentSpace(ba.values, bb.values, m.data());
          PlaceBlock(ba, bb, m, &full);
          if (a != b) PlaceBlock(bb, ba, m.transpose(), &full);
        }
      }
      (*frame_cov)[p][t] = std::move(full);
    }
  }
  summary->covariance_s = Seconds(start);
  return true;
}

}  // namespace

const char* CovarianceAlgorithmName(CovarianceAlgorithm a) {
  return a == CovarianceAlgorithm::kSelectedInverse ? "selected-inverse" : "ceres-sparse-qr";
}

bool JointUncertaintyOptions::Check(std::string* problem) const {
  auto fail = [&](const std::string& what) {
    if (problem != nullptr) *problem = what;
    return false;
  };
  if (!(rank_tolerance > 0.0 && rank_tolerance < 1.0)) return fail("rank_tolerance must be in (0, 1)");
  if (num_threads < 1) return fail("num_threads must be >= 1");
  return true;
}

std::string JointUncertaintySummary::BriefReport() const {
  return StrCat("uncertainty (", algorithm, "): ", num_parameters, " parameters, ", num_residuals,
                " residuals, ", num_nodes, " nodes, L ", factor_megabytes, " MB, min pivot ratio ",
                min_pivot_ratio, ", variance factor ",
                variance_factor, "; ", total_s, " s (jacobian ", jacobian_s, ", covariance ",
                covariance_s, ", propagation ", propagation_s, ")");
}

void JointPositionJacobian(const BodySetup& setup, const double* pose, const double* trans,
                           Eigen::Matrix<double, 24, 3>* positions,
                           Eigen::Matrix<double, 72, Eigen::Dynamic>* jacobian) {
  FrameKinematics fk;
  ComputeFrameKinematics(setup, pose, trans, true, &fk);
  const BodyModel& model = *setup.model;
  const std::vector<int> active = setup.ActiveJoints();
  const int K = static_cast<int>(active.size());
  if (positions != nullptr) {
    for (int i = 0; i < kBodyJoints; ++i) positions->row(i) = fk.joint_position[i].transpose();
  }
  if (jacobian == nullptr) return;
  jacobian->setZero(72, 3 * K + 3);
  for (int i = 0; i < kBodyJoints; ++i) {
    for (int a = 0; a < K; ++a) {
      const int k = active[a];
      if (k == i || !model.IsAncestorOrSelf(k, i)) continue;
      jacobian->block<3, 3>(3 * i, 3 * a) = PointDerivativeWrtJoint(fk, fk.joint_position[i], k);
    }
    jacobian->block<3, 3>(3 * i, 3 * K).setIdentity();
  }
}

bool ComputeJointUncertainty(ceres::Problem* problem,
                             const std::vector<JointUncertaintyRequest>& requests,
                             const JointUncertaintyOptions& options,
                             std::vector<std::vector<FrameJointUncertainty>>* result,
                             JointUncertaintySummary* summary, std::string* reason) {
  VIPCAP_CHECK(problem != nullptr && result != nullptr && reason != nullptr,
               "ComputeJointUncertainty: null argument");
  std::string why;
  VIPCAP_CHECK(options.Check(&why), "JointUncertaintyOptions: ", why);
  const auto start = Clock::now();
  JointUncertaintySummary local_summary;
  JointUncertaintySummary& s = summary != nullptr ? *summary : local_summary;
  s = JointUncertaintySummary();
  s.algorithm = CovarianceAlgorithmName(options.algorithm);
  result->clear();
  reason->clear();

  const Variables v = CollectVariables(problem, requests);
  s.num_parameters = v.num_columns;
  std::vector<std::vector<Eigen::MatrixXd>> frame_cov;
  const bool ok =
      options.algorithm == CovarianceAlgorithm::kSelectedInverse
          ? CovarianceBySelectedInverse(problem, v, requests, options, &frame_cov, &s, reason)
          : CovarianceByCeres(problem, v, requests, options, &frame_cov, &s, reason);
  if (!ok) {
    s.total_s = Seconds(start);
    return false;
  }
  const int dof = s.num_residuals - s.num_parameters;
  s.variance_factor = dof > 0 ? 2.0 * s.cost / dof : 0.0;

  const auto propagation_start = Clock::now();
  const int P = static_cast<int>(requests.size());
  result->resize(P);
  for (int p = 0; p < P; ++p) {
    const JointUncertaintyRequest& r = requests[p];
    std::vector<FrameJointUncertainty>& out = (*result)[p];
    out.resize(r.frames.size());
    const int L = 3 * (r.setup->num_active() + 1);
    ParallelFor(static_cast<int>(r.frames.size()), options.num_threads, 16, [&](int k) {
      const int t = r.frames[k];
      FrameJointUncertainty& f = out[k];
      f.frame = t;
      const Eigen::MatrixXd& cov = frame_cov[p][t];
      const bool has = cov.size() > 0;
      if (options.keep_parameter_covariance) {
        f.parameter_covariance = has ? cov : Eigen::MatrixXd::Zero(L, L);
      }
      if (options.keep_joint_covariance) f.joint_covariance.assign(24, Eigen::Matrix3d::Zero());
      if (!has) return;  // every block of the frame held: exact, zero
      Eigen::Matrix<double, 72, Eigen::Dynamic> G;
      JointPositionJacobian(*r.setup, r.state->pose_at(t), r.state->trans_at(t), nullptr, &G);
      const Eigen::Matrix<double, 72, Eigen::Dynamic> GS = G * cov;
      for (int i = 0; i < kBodyJoints; ++i) {
        Eigen::Matrix3d c = GS.middleRows<3>(3 * i) * G.middleRows<3>(3 * i).transpose();
        c = 0.5 * (c + c.transpose());
        for (int a = 0; a < 3; ++a) f.joint_std_m(i, a) = std::sqrt(std::max(0.0, c(a, a)));
        if (options.keep_joint_covariance) f.joint_covariance[i] = c;
      }
    });
  }
  s.propagation_s = Seconds(propagation_start);
  s.total_s = Seconds(start);
  return true;
}

}  // namespace vipcap
