// Generation of the built-in body model. Pipeline (docs/body-model.md has the details):
//   1. rest joints: SMPL's published neutral layout, symmetrised (BuiltinDesignJoints);
//   2. body solid: smooth union of primitives around those joints (builtin_shape.cc);
//   3. mesh: marching tetrahedra on a grid, relaxed onto the surface (builtin_mesh.cc);
//   4. part labels: each vertex takes the joint of the primitive it came from (by height band
//      on the trunk, by position along the limb on arms and legs); islands are cleaned up;
//   5. skinning weights: labels diffused on the mesh graph, small weights dropped;
//   6. joint regressor: per joint, a kernel weighting of a ring of nearby surface vertices,
//      corrected (minimum weighted norm) so that it sums to 1 and reproduces the joint exactly;
//   7. shape space: 10 displacement fields of the template (see builtin_model.h);
//   8. pose correctives: outward push at knees and elbows, linear in (R − I);
//   9. landmarks: IMU sites picked on the surface by rule.
#include "body/builtin_model.h"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <map>
#include <set>

#include "body/builtin_mesh.h"
#include "body/builtin_shape.h"
#include "core/error.h"

namespace vipcap {
namespace {

using builtin_internal::BodyShape;
using builtin_internal::PartRule;
using builtin_internal::Primitive;
using builtin_internal::TriMesh;
using Eigen::Vector3d;

// SMPL's neutral rest joints at β = 0, as parent-relative offsets (row 0: the pelvis's absolute
// position), metres, SMPL frame and joint order, rounded to 0.1 mm. Source: the body `pos`
// attributes of ZhengyiLuo/PHC, phc/data/assets/mjcf/smpl_humanoid.xml (commit 557d6c06),
// generated from SMPL's neutral model at zero shape; the same 72 numbers are published as
// SMPL_BODY_BONES in HybrIK-derived code. These are facts about SMPL's joint layout (needed
// for SMPL pose parameters to mean the same here), not SMPL model data.
constexpr double kSmplNeutralJointOffsets[kSmplNumJoints][3] = {
    {-0.0018, -0.2233, 0.0282}, {0.0695, -0.0914, -0.0068},  {-0.0677, -0.0905, -0.0043},
    {-0.0025, 0.1090, -0.0267}, {0.0343, -0.3752, -0.0045},  {-0.0383, -0.3826, -0.0089},
    {0.0055, 0.1352, 0.0011},   {-0.0136, -0.3980, -0.0437}, {0.0158, -0.3984, -0.0423},
    {0.0015, 0.0529, 0.0254},   {0.0264, -0.0558, 0.1193},   {-0.0254, -0.0481, 0.1233},
    {-0.0028, 0.2139, -0.0429}, {0.0788, 0.1217, -0.0341},   {-0.0818, 0.1188, -0.0386},
    {0.0052, 0.0650, 0.0513},   {0.0910, 0.0305, -0.0089},   {-0.0960, 0.0326, -0.0091},
    {0.2596, -0.0128, -0.0275}, {-0.2537, -0.0133, -0.0214}, {0.2492, 0.0090, -0.0012},
    {-0.2553, 0.0078, -0.0056}, {0.0840, -0.0082, -0.0149},  {-0.0846, -0.0061, -0.0103},
};

double SmoothStep(double e0, double e1, double x) {
  const double t = std::clamp((x - e0) / (e1 - e0), 0.0, 1.0);
  return t * t * (3.0 - 2.0 * t);
}

Vector3d Joint(const RowMatrixX3d& joints, int j) { return joints.row(j).transpose(); }

// ---------------------------------------------------------------------------------------------
// Part labels.

int TrunkLabel(const Vector3d& p, const RowMatrixX3d& J) {
  const bool left = p.x() >= 0.0;
  const double ax = std::abs(p.x());
  if (p.y() < J(kSpine1, 1)) return kPelvis;
  if (p.y() < J(kSpine2, 1)) return kSpine1;
  if (p.y() < J(kSpine3, 1)) return kSpine2;
  if (ax >= J(kLeftShoulder, 0)) return left ? kLeftShoulder : kRightShoulder;
  if (ax > 0.09 && p.y() > 0.14) return left ? kLeftCollar : kRightCollar;
  return kSpine3;
}

int LabelOfPoint(const Primitive& prim, const Vector3d& p, const RowMatrixX3d& J) {
  const bool left = prim.side > 0;
  const double ax = std::abs(p.x());
  switch (prim.rule) {
    case PartRule::kHead:
      return kHead;
    case PartRule::kNeck:
      return p.y() < J(kNeck, 1) ? kSpine3 : kNeck;
    case PartRule::kTrunk:
      return TrunkLabel(p, J);
    case PartRule::kGirdle:
      if (ax < J(kLeftShoulder, 0)) return left ? kLeftCollar : kRightCollar;
      return left ? kLeftShoulder : kRightShoulder;
    case PartRule::kArm:
      // Boundaries at the joints (planes ⊥ x: the arm lies along ±x in the rest pose).
      if (ax < J(kLeftShoulder, 0)) return left ? kLeftCollar : kRightCollar;
      if (ax < J(kLeftElbow, 0)) return left ? kLeftShoulder : kRightShoulder;
      if (ax < J(kLeftWrist, 0)) return left ? kLeftElbow : kRightElbow;
      if (ax < J(kLeftHand, 0)) return left ? kLeftWrist : kRightWrist;
      return left ? kLeftHand : kRightHand;
    case PartRule::kLeg:
      if (p.y() > J(kLeftKnee, 1)) {
        // The crotch, where the two thighs meet, belongs to the pelvis.
        if (p.y() > J(kLeftHip, 1) - 0.13 && ax < 0.045) return kPelvis;
        return left ? kLeftHip : kRightHip;
      }
      if (p.y() > J(kLeftAnkle, 1)) return left ? kLeftKnee : kRightKnee;
      if (p.z() > J(kLeftFoot, 2)) return left ? kLeftFoot : kRightFoot;
      return left ? kLeftAnkle : kRightAnkle;
  }
  return kPelvis;
}

// Every label keeps only its largest connected region; smaller islands take the most common
// label around them.
void CleanLabels(const std::vector<std::vector<int>>& nb, std::vector<int>* labels) {
  const int V = static_cast<int>(labels->size());
  for (int round = 0; round < 8; ++round) {
    std::vector<int> comp(V, -1), comp_size;
    std::vector<int> comp_label;
    for (int v = 0; v < V; ++v) {
      if (comp[v] >= 0) continue;
      const int id = static_cast<int>(comp_size.size());
      const int label = (*labels)[v];
      std::vector<int> stack = {v};
      comp[v] = id;
      int size = 0;
      while (!stack.empty()) {
        int u = stack.back();
        stack.pop_back();
        ++size;
        for (int w : nb[u]) {
          if (comp[w] < 0 && (*labels)[w] == label) {
            comp[w] = id;
            stack.push_back(w);
          }
        }
      }
      comp_size.push_back(size);
      comp_label.push_back(label);
    }
    std::map<int, int> largest;  // label → component id
    for (int c = 0; c < static_cast<int>(comp_size.size()); ++c) {
      auto it = largest.find(comp_label[c]);
      if (it == largest.end() || comp_size[c] > comp_size[it->second]) largest[comp_label[c]] = c;
    }
    bool changed = false;
    std::vector<int> next = *labels;
    for (int v = 0; v < V; ++v) {
      if (largest[(*labels)[v]] == comp[v]) continue;
      std::map<int, int> votes;
      for (int w : nb[v]) {
        if ((*labels)[w] != (*labels)[v]) ++votes[(*labels)[w]];
      }
      if (votes.empty()) continue;  // interior of an island: resolved in a later round
      int best = votes.begin()->first;
      for (const auto& [label, count] : votes) {
        if (count > votes[best]) best = label;
      }
      next[v] = best;
      changed = true;
    }
    labels->swap(next);
    if (!changed) break;
  }
}

// ---------------------------------------------------------------------------------------------
// Joint regressor.

struct RegressorSite {
  Vector3d axis;             // normal of the cross-section through the joint
  double radius;             // vertices farther than this from the joint are ignored (m)
  std::vector<int> labels;   // part labels the ring may use
  double min_side_x = -1.0;  // ignore vertices with side·x below this (m; hips: not the crotch)
};

RegressorSite SiteOf(int j, const RowMatrixX3d& J) {
  const Vector3d y = Vector3d::UnitY(), x = Vector3d::UnitX(), z = Vector3d::UnitZ();
  auto dir = [&](int a, int b) { return (Joint(J, b) - Joint(J, a)).normalized(); };
  const std::vector<int> trunk = {kPelvis, kSpine1, kSpine2, kSpine3, kLeftCollar, kRightCollar};
  switch (j) {
    case kPelvis:
    case kSpine1:
    case kSpine2:
    case kSpine3:
      return {y, 0.25, trunk};
    case kLeftHip:
      return {dir(kLeftHip, kLeftKnee), 0.16, {kPelvis, kLeftHip}, 0.02};
    case kRightHip:
      return {dir(kRightHip, kRightKnee), 0.16, {kPelvis, kRightHip}, 0.02};
    case kLeftKnee:
      return {dir(kLeftKnee, kLeftAnkle), 0.09, {kLeftHip, kLeftKnee}};
    case kRightKnee:
      return {dir(kRightKnee, kRightAnkle), 0.09, {kRightHip, kRightKnee}};
    case kLeftAnkle:
      return {y, 0.07, {kLeftKnee, kLeftAnkle}};
    case kRightAnkle:
      return {y, 0.07, {kRightKnee, kRightAnkle}};
    case kLeftFoot:
      return {z, 0.07, {kLeftAnkle, kLeftFoot}};
    case kRightFoot:
      return {z, 0.07, {kRightAnkle, kRightFoot}};
    case kNeck:
      return {y, 0.09, {kSpine3, kNeck, kHead}};
    case kHead:
      return {y, 0.12, {kNeck, kHead}};
    case kLeftCollar:
      return {x, 0.14, {kSpine2, kSpine3, kNeck, kLeftCollar}};
    case kRightCollar:
      return {x, 0.14, {kSpine2, kSpine3, kNeck, kRightCollar}};
    case kLeftShoulder:
      return {x, 0.10, {kSpine3, kLeftCollar, kLeftShoulder}};
    case kRightShoulder:
      return {x, 0.10, {kSpine3, kRightCollar, kRightShoulder}};
    case kLeftElbow:
      return {x, 0.07, {kLeftShoulder, kLeftElbow}};
    case kRightElbow:
      return {x, 0.07, {kRightShoulder, kRightElbow}};
    case kLeftWrist:
      return {x, 0.06, {kLeftElbow, kLeftWrist}};
    case kRightWrist:
      return {x, 0.06, {kRightElbow, kRightWrist}};
    case kLeftHand:
      return {x, 0.07, {kLeftWrist, kLeftHand}};
    case kRightHand:
      return {x, 0.07, {kRightWrist, kRightHand}};
    default:
      break;
  }
  VIPCAP_CHECK(false, "no regressor site for joint ", j);
  return {};
}

// Row of the regressor for joint j: a Gaussian weighting w0 of the ring of vertices cut by the
// plane through the joint ⊥ site.axis, corrected by the smallest change (in the norm
// Σ Δw_i² / w0_i, which keeps the correction proportional to each weight) that makes Σ w = 1
// and Σ w·v = joint hold exactly. Vertices whose corrected weight would be negative are
// dropped and the correction is redone (a few rounds), so the row is non-negative.
Eigen::VectorXd RegressorRow(int j, const RowMatrixX3d& J, const TriMesh& mesh,
                             const std::vector<int>& labels, double slab) {
  const RegressorSite site = SiteOf(j, J);
  const Vector3d joint = Joint(J, j);
  const int V = static_cast<int>(mesh.vertices.size());
  std::vector<int> ids;
  for (double half = slab; ids.size() < 12 && half < 8 * slab; half *= 1.5) {
    ids.clear();
    for (int v = 0; v < V; ++v) {
      const Vector3d d = mesh.vertices[v] - joint;
      if (std::abs(d.dot(site.axis)) > half || d.norm() > site.radius) continue;
      if ((joint.x() >= 0 ? 1.0 : -1.0) * mesh.vertices[v].x() < site.min_side_x) continue;
      if (std::find(site.labels.begin(), site.labels.end(), labels[v]) == site.labels.end()) {
        continue;
      }
      ids.push_back(v);
    }
  }
  VIPCAP_CHECK(ids.size() >= 4, "joint ", j, ": only ", ids.size(), " vertices in its ring");
  const int n = static_cast<int>(ids.size());
  const double sigma = 0.5 * site.radius;
  Eigen::VectorXd w0(n);
  Eigen::MatrixXd A(4, n);
  for (int i = 0; i < n; ++i) {
    const Vector3d& v = mesh.vertices[ids[i]];
    w0[i] = std::exp(-(v - joint).squaredNorm() / (2 * sigma * sigma));
    A.col(i) << 1.0, v;
  }
  Eigen::Vector4d target;
  target << 1.0, joint;
  Eigen::VectorXd w, best;
  for (int round = 0; round < 20; ++round) {
    const Eigen::VectorXd prior = w0 / w0.sum();
    const Eigen::MatrixXd AD = A * prior.asDiagonal();
    const Eigen::Matrix4d M = AD * A.transpose();
    const Eigen::Vector4d lambda = M.ldlt().solve(target - A * prior);
    w = prior + AD.transpose() * lambda;
    if ((A * w - target).norm() > 1e-9) break;  // too few vertices left: keep the last good row
    best = w;
    if (w.minCoeff() >= 0.0) break;
    for (int i = 0; i < n; ++i) {
      if (w[i] < 0.0) w0[i] = 0.0;
    }
  }
  VIPCAP_CHECK(best.size() == n, "joint ", j, ": regressor correction failed");
  Eigen::VectorXd row = Eigen::VectorXd::Zero(V);
  for (int i = 0; i < n; ++i) row[ids[i]] = best[i];
  return row;
}

// ---------------------------------------------------------------------------------------------
// Landmarks.

// Vertex maximising score among those with the given part label and passing `keep`.
template <typename Keep, typename Score>
int PickVertex(const TriMesh& mesh, const std::vector<int>& labels, int label, Keep keep,
               Score score, const char* what) {
  int best = -1;
  double best_score = -1e300;
  for (int v = 0; v < static_cast<int>(mesh.vertices.size()); ++v) {
    if (labels[v] != label || !keep(mesh.vertices[v])) continue;
    const double s = score(mesh.vertices[v]);
    if (s > best_score) {
      best_score = s;
      best = v;
    }
  }
  VIPCAP_CHECK(best >= 0, "no vertex for landmark ", what);
  return best;
}

}  // namespace

bool BuiltinBodyModelOptions::Check() const {
  return grid_spacing >= 0.005 && grid_spacing <= 0.04 && collapse_length >= 0.0 &&
         collapse_length <= 0.9 && relax_iterations >= 0 && weight_diffusion_iterations >= 0 &&
         min_weight >= 0.0 && min_weight < 0.25;
}

RowMatrixX3d BuiltinDesignJoints() {
  RowMatrixX3d J(kSmplNumJoints, 3);
  const auto& parents = SmplParents();
  for (int j = 0; j < kSmplNumJoints; ++j) {
    Vector3d offset(kSmplNeutralJointOffsets[j][0], kSmplNeutralJointOffsets[j][1],
                    kSmplNeutralJointOffsets[j][2]);
    if (parents[j] >= 0) offset += Joint(J, parents[j]);
    J.row(j) = offset.transpose();
  }
  // Exact left-right symmetry: average each pair with its mirror; centre joints get x = 0.
  for (int j : {kPelvis, kSpine1, kSpine2, kSpine3, kNeck, kHead}) J(j, 0) = 0.0;
  for (const auto& pair : SmplMirrorPairs()) {
    const Vector3d l = Joint(J, pair[0]), r = Joint(J, pair[1]);
    const Vector3d m(0.5 * (l.x() - r.x()), 0.5 * (l.y() + r.y()), 0.5 * (l.z() + r.z()));
    J.row(pair[0]) = m.transpose();
    J.row(pair[1]) << -m.x(), m.y(), m.z();
  }
  return J;
}

BodyModelData MakeBuiltinBodyModelData() { return MakeBuiltinBodyModelData({}); }

namespace {

// The template mesh: the body shape's zero set polygonised on a grid, cleaned and relaxed.
TriMesh BuildMesh(const BodyShape& shape, const BuiltinBodyModelOptions& options) {
  const auto f = [&shape](const Vector3d& p) { return shape.Evaluate(p); };
  const double h = options.grid_spacing;
  Eigen::AlignedBox3d box = shape.Bounds();
  box.min().array() -= 2.5 * h;
  box.max().array() += 2.5 * h;
  // Offset the grid by a fraction of a cell so that no sample plane coincides with the sole,
  // and put a sample plane on the midline x = 0: the sampling is then left-right symmetric,
  // and wherever the midline is outside the body (between the thighs below the crotch) a
  // sample sees it, so the legs cannot be bridged by the polygonisation.
  box.min().y() = kBuiltinSoleY - 1.37 * h;
  box.min().x() = -h * std::ceil(std::max(-box.min().x(), box.max().x()) / h);
  TriMesh mesh =
      builtin_internal::MarchingTetrahedra(f, box, h,
                                           [&shape](const Vector3d& origin, double spacing, int nx,
                                                    int ny, int nz, std::vector<double>* values) {
                                             shape.SampleGrid(origin, spacing, nx, ny, nz, values);
                                           });
  builtin_internal::KeepLargestComponent(&mesh);
  builtin_internal::CollapseShortEdges(options.collapse_length * h, &mesh);
  builtin_internal::RelaxOntoSurface(f, options.relax_iterations, &mesh);
  return mesh;
}

// Each vertex's part (the joint whose segment owns it), cleaned of isolated labels.
std::vector<int> PartLabels(const TriMesh& mesh, const BodyShape& shape, const RowMatrixX3d& J,
                            const std::vector<std::vector<int>>& nb) {
  const int V = static_cast<int>(mesh.vertices.size());
  std::vector<int> labels(V);
  for (int v = 0; v < V; ++v) {
    const Vector3d& p = mesh.vertices[v];
    labels[v] = LabelOfPoint(shape.primitives[shape.Owner(p)], p, J);
  }
  CleanLabels(nb, &labels);

  return labels;
}

// Skinning weights: the one-hot labels diffused on the mesh graph (w ← ½ w + ½ mean of the
// neighbours' w), then weights below min_weight dropped and each row normalised.
Eigen::MatrixXd SkinningWeights(const std::vector<int>& labels, const std::vector<std::vector<int>>& nb,
                                const BuiltinBodyModelOptions& options) {
  const int V = static_cast<int>(labels.size());
  const double h = options.grid_spacing;
  constexpr int kJ = kSmplNumJoints;
  std::vector<double> w(static_cast<size_t>(V) * kJ, 0.0), w_next(w.size());
  for (int v = 0; v < V; ++v) w[static_cast<size_t>(v) * kJ + labels[v]] = 1.0;
  // Diffusion spreads ∝ √rounds graph steps: scale the rounds so that the blend width in metres
  // does not depend on the grid spacing.
  const double kReferenceSpacing = 0.016;
  const int rounds = static_cast<int>(
      std::lround(options.weight_diffusion_iterations * std::pow(kReferenceSpacing / h, 2)));
  for (int it = 0; it < rounds; ++it) {
    for (int v = 0; v < V; ++v) {
      double* out = &w_next[static_cast<size_t>(v) * kJ];
      const double* self = &w[static_cast<size_t>(v) * kJ];
      const double scale = 0.5 / static_cast<double>(std::max<size_t>(1, nb[v].size()));
      for (int j = 0; j < kJ; ++j) out[j] = 0.5 * self[j];
      for (int u : nb[v]) {
        const double* other = &w[static_cast<size_t>(u) * kJ];
        for (int j = 0; j < kJ; ++j) out[j] += scale * other[j];
      }
    }
    w.swap(w_next);
  }
  Eigen::MatrixXd W(V, kJ);
  for (int v = 0; v < V; ++v) {
    const double* row = &w[static_cast<size_t>(v) * kJ];
    const int strongest = static_cast<int>(std::max_element(row, row + kJ) - row);
    double sum = 0.0;
    for (int j = 0; j < kJ; ++j) {
      const double x = (row[j] < options.min_weight && j != strongest) ? 0.0 : row[j];
      W(v, j) = x;
      sum += x;
    }
    W.row(v) /= sum;
  }

  return W;
}

Eigen::MatrixXd JointRegressor(const RowMatrixX3d& J, const TriMesh& mesh, const std::vector<int>& labels,
                               double h) {
  const int V = static_cast<int>(mesh.vertices.size());
  Eigen::MatrixXd regressor(kSmplNumJoints, V);
  const double slab = std::max(0.012, 0.8 * h);
  for (int j = 0; j < kSmplNumJoints; ++j) {
    regressor.row(j) = RegressorRow(j, J, mesh, labels, slab).transpose();
  }

  return regressor;
}

// The shape space (3V×10): displacement fields of the template T, one per named β.
Eigen::MatrixXd ShapeSpace(const RowMatrixX3d& T, const Eigen::MatrixXd& W,
                           const std::vector<Vector3d>& normals, const RowMatrixX3d& J) {
  const int V = static_cast<int>(T.rows());
  const double y_min = T.col(1).minCoeff(), y_max = T.col(1).maxCoeff();
  const double height = y_max - y_min;
  const double x_tip_left = T.col(0).maxCoeff(), x_tip_right = -T.col(0).minCoeff();
  Eigen::MatrixXd S = Eigen::MatrixXd::Zero(3 * V, kSmplNumBetas);
  auto set = [&S](int v, int b, const Vector3d& d) { S.block<3, 1>(3 * v, b) = d; };
  std::array<double, kSmplNumJoints> girth{}, limb{};
  for (int j : {kPelvis, kSpine1, kSpine2, kSpine3}) girth[j] = kBuiltinGirthPerBeta;
  for (int j : {kLeftCollar, kRightCollar, kLeftHip, kRightHip})
    girth[j] = 0.75 * kBuiltinGirthPerBeta;
  for (int j : {kNeck, kLeftShoulder, kRightShoulder}) girth[j] = 0.5 * kBuiltinGirthPerBeta;
  for (int j : {kLeftKnee, kRightKnee}) girth[j] = 0.42 * kBuiltinGirthPerBeta;
  for (int j : {kLeftElbow, kRightElbow}) girth[j] = 0.33 * kBuiltinGirthPerBeta;
  for (int j : {kHead, kLeftAnkle, kRightAnkle, kLeftFoot, kRightFoot}) {
    girth[j] = 0.12 * kBuiltinGirthPerBeta;
  }
  for (int j : {kLeftWrist, kRightWrist, kLeftHand, kRightHand})
    girth[j] = 0.08 * kBuiltinGirthPerBeta;
  for (int j : {kLeftHip, kRightHip, kLeftKnee, kRightKnee}) limb[j] = kBuiltinLimbThicknessPerBeta;
  for (int j : {kLeftShoulder, kRightShoulder, kLeftElbow, kRightElbow}) {
    limb[j] = 0.8 * kBuiltinLimbThicknessPerBeta;
  }
  for (int j : {kLeftAnkle, kRightAnkle, kLeftWrist, kRightWrist}) {
    limb[j] = 0.25 * kBuiltinLimbThicknessPerBeta;
  }
  const Vector3d floor_point(0.0, y_min, 0.0);
  const double hip_y = J(kLeftHip, 1);
  const double trunk_top_y = 0.15;  // below the armpits: the arms are not moved by β2
  const double shoulder_x = J(kLeftShoulder, 0);
  const Vector3d neck_point = Joint(J, kNeck);
  for (int v = 0; v < V; ++v) {
    const Vector3d p = T.row(v).transpose();
    const double sx = p.x() >= 0.0 ? 1.0 : -1.0;
    const double ax = std::abs(p.x());
    double g = 0.0, t = 0.0;
    for (int j = 0; j < kSmplNumJoints; ++j) {
      g += W(v, j) * girth[j];
      t += W(v, j) * limb[j];
    }
    // β0 height: uniform scale about the floor point.
    set(v, 0, (p - floor_point) * (kBuiltinHeightPerBeta / height));
    // β1 girth: along the normal.
    set(v, 1, g * normals[v]);
    // β2 legs longer, trunk shorter by as much (piecewise linear in y, continuous at the hip).
    double dy = 0.0;
    if (p.y() < hip_y) {
      dy = kBuiltinLegLengthPerBeta * (p.y() - y_min) / (hip_y - y_min);
    } else if (p.y() < trunk_top_y) {
      dy = kBuiltinLegLengthPerBeta * (trunk_top_y - p.y()) / (trunk_top_y - hip_y);
    }
    set(v, 2, Vector3d(0.0, dy, 0.0));
    // β3 arm length: stretch along x beyond the shoulder joint.
    const double x_tip = sx > 0 ? x_tip_left : x_tip_right;
    set(v, 3,
        Vector3d(
            sx * kBuiltinArmLengthPerBeta * std::max(0.0, ax - shoulder_x) / (x_tip - shoulder_x),
            0.0, 0.0));
    // β4 shoulder width: upper trunk widens, arms move out rigidly.
    set(v, 4,
        Vector3d(sx * kBuiltinShoulderWidthPerBeta * SmoothStep(0.03, shoulder_x, ax) *
                     SmoothStep(0.0, 0.14, p.y()),
                 0.0, 0.0));
    // β5 hip width: hips widen, legs move out (smooth odd profile in x).
    set(v, 5,
        Vector3d(kBuiltinHipWidthPerBeta * p.x() / std::sqrt(p.x() * p.x() + 0.012 * 0.012) *
                     (1.0 - SmoothStep(-0.25, -0.08, p.y())),
                 0.0, 0.0));
    // β6 head size: scale about the neck joint, fading in between neck and head joints.
    set(v, 6,
        kBuiltinHeadScalePerBeta * SmoothStep(J(kNeck, 1), J(kHead, 1), p.y()) * (p - neck_point));
    // β7 chest depth: scale z about the rib cage's centre plane.
    const double chest_band =
        SmoothStep(-0.05, 0.05, p.y()) * (1.0 - SmoothStep(0.22, 0.30, p.y()));
    set(v, 7,
        Vector3d(
            0.0, 0.0,
            kBuiltinChestDepthPerBeta * p.z() * chest_band * (1.0 - SmoothStep(0.13, 0.19, ax))));
    // β8 belly: push the front of the abdomen forwards around the navel.
    const double by = (p.y() + 0.09) / 0.09, bx = p.x() / 0.11;
    set(v, 8,
        Vector3d(
            0.0, 0.0,
            kBuiltinBellyPerBeta * std::exp(-by * by - bx * bx) * SmoothStep(-0.02, 0.08, p.z())));
    // β9 limb thickness: along the normal on arms and legs.
    set(v, 9, t * normals[v]);
  }

  return S;
}

// Pose correctives (3V×207): at knees and elbows push the skin out along its normal by
// c·(1 − cos θ)·exp(−(d − r)²/2σ²), with θ the joint's rotation angle, d the vertex's distance
// to the joint and r the skin's smallest distance to it (so the push is c where the skin is
// closest to the joint). 1 − cos θ = −½ tr(R − I): linear in the pose features, as SMPL's
// pose blend shapes are. It counteracts the volume loss of linear blend skinning at bends.
Eigen::MatrixXd PoseCorrectives(const RowMatrixX3d& T, const Eigen::MatrixXd& W,
                                const std::vector<Vector3d>& normals, const RowMatrixX3d& J) {
  const int V = static_cast<int>(T.rows());
  const auto& parents = SmplParents();
  Eigen::MatrixXd P = Eigen::MatrixXd::Zero(3 * V, kSmplNumPoseFeatures);
  const double sigma = 0.04;
  for (const auto& [j, c] :
       std::vector<std::pair<int, double>>{{kLeftKnee, kBuiltinKneeCorrective},
                                           {kRightKnee, kBuiltinKneeCorrective},
                                           {kLeftElbow, kBuiltinElbowCorrective},
                                           {kRightElbow, kBuiltinElbowCorrective}}) {
    const Vector3d joint = Joint(J, j);
    auto on_limb = [&](int v) { return W(v, j) + W(v, parents[j]) >= 0.5; };
    double r = 1e9;
    for (int v = 0; v < V; ++v) {
      if (on_limb(v)) r = std::min(r, (T.row(v).transpose() - joint).norm());
    }
    for (int v = 0; v < V; ++v) {
      if (!on_limb(v)) continue;  // only this limb's skin near the joint
      const double d = (T.row(v).transpose() - joint).norm() - r;
      const double a = c * std::exp(-d * d / (2 * sigma * sigma));
      if (a < 0.02 * c) continue;
      for (int diag : {0, 4, 8}) {
        P.block<3, 1>(3 * v, 9 * (j - 1) + diag) = -0.5 * a * normals[v];
      }
    }
  }

  return P;
}

// The sensor-site landmarks (docs/body-model.md), picked on the template by part and position.
std::map<std::string, int> Landmarks(const TriMesh& mesh, const std::vector<int>& labels,
                                     const RowMatrixX3d& J) {
  std::map<std::string, int> marks;
  auto near_x = [](double x0) {
    return [x0](const Vector3d& p) { return std::abs(p.x() - x0) < 0.01; };
  };
  auto near_y = [](double y0) {
    return [y0](const Vector3d& p) { return std::abs(p.y() - y0) < 0.01; };
  };
  for (int s : {+1, -1}) {
    const bool left = s > 0;
    const int wrist = left ? kLeftWrist : kRightWrist, elbow = left ? kLeftElbow : kRightElbow;
    const int shoulder = left ? kLeftShoulder : kRightShoulder;
    const int hip = left ? kLeftHip : kRightHip, knee = left ? kLeftKnee : kRightKnee;
    const int ankle = left ? kLeftAnkle : kRightAnkle;
    // Back of the forearm 5 cm from the wrist (palms face down: the back is +y).
    marks[left ? landmarks::kLeftWristImu : landmarks::kRightWristImu] = PickVertex(
        mesh, labels, elbow, near_x(J(wrist, 0) - s * 0.05),
        [](const Vector3d& p) { return p.y(); }, "wrist");
    // Outer side (top, in the rest pose) of the upper arm, 55% of the way to the elbow.
    marks[left ? landmarks::kLeftUpperArmImu : landmarks::kRightUpperArmImu] = PickVertex(
        mesh, labels, shoulder, near_x(J(shoulder, 0) + 0.55 * (J(elbow, 0) - J(shoulder, 0))),
        [](const Vector3d& p) { return p.y(); }, "upper arm");
    // Front of the shin, 40% of the way from knee to ankle.
    marks[left ? landmarks::kLeftShinImu : landmarks::kRightShinImu] = PickVertex(
        mesh, labels, knee, near_y(J(knee, 1) + 0.4 * (J(ankle, 1) - J(knee, 1))),
        [](const Vector3d& p) { return p.z(); }, "shin");
    // Front-outer thigh (30° out from straight ahead), 45% of the way from hip to knee.
    const Vector3d out_front(s * 0.5, 0.0, std::sqrt(0.75));
    const double thigh_y = J(hip, 1) + 0.45 * (J(knee, 1) - J(hip, 1));
    const Vector3d axis_point = Joint(J, hip) + 0.45 * (Joint(J, knee) - Joint(J, hip));
    marks[left ? landmarks::kLeftThighImu : landmarks::kRightThighImu] = PickVertex(
        mesh, labels, hip, near_y(thigh_y),
        [&](const Vector3d& p) { return (p - axis_point).dot(out_front); }, "thigh");
  }
  // Forehead: most forward head vertex at 12 cm above the head joint.
  marks[landmarks::kHeadImu] = PickVertex(
      mesh, labels, kHead, near_y(J(kHead, 1) + 0.12), [](const Vector3d& p) { return p.z(); },
      "head");
  // Lower back: most backward trunk vertex 3 cm above the pelvis joint, on the midline.
  marks[landmarks::kBackImu] = PickVertex(
      mesh, labels, kPelvis,
      [&](const Vector3d& p) { return std::abs(p.y() - (J(kPelvis, 1) + 0.03)) < 0.01; },
      [](const Vector3d& p) { return -p.z() - 0.2 * std::abs(p.x()); }, "back");

  return marks;
}

}  // namespace

BodyModelData MakeBuiltinBodyModelData(const BuiltinBodyModelOptions& options) {
  VIPCAP_CHECK(options.Check(), "invalid BuiltinBodyModelOptions");
  const RowMatrixX3d J = BuiltinDesignJoints();
  const auto& parents = SmplParents();
  const BodyShape shape = builtin_internal::MakeBodyShape(J, kBuiltinSoleY);
  const double h = options.grid_spacing;
  const TriMesh mesh = BuildMesh(shape, options);
  const int V = static_cast<int>(mesh.vertices.size());
  const std::vector<std::vector<int>> nb = builtin_internal::VertexNeighbors(mesh);
  const std::vector<Vector3d> normals = builtin_internal::VertexNormals(mesh);
  const std::vector<int> labels = PartLabels(mesh, shape, J, nb);
  Eigen::MatrixXd W = SkinningWeights(labels, nb, options);
  Eigen::MatrixXd regressor = JointRegressor(J, mesh, labels, h);
  RowMatrixX3d T(V, 3);
  for (int v = 0; v < V; ++v) T.row(v) = mesh.vertices[v].transpose();
  Eigen::MatrixXd S = ShapeSpace(T, W, normals, J);
  Eigen::MatrixXd P = PoseCorrectives(T, W, normals, J);
  std::map<std::string, int> marks = Landmarks(mesh, labels, J);

  // --- Assemble.
  BodyModelData d;
  d.name = "builtin";
  d.v_template = std::move(T);
  d.shapedirs = std::move(S);
  d.posedirs = std::move(P);
  d.j_regressor = std::move(regressor);
  d.weights = std::move(W);
  d.parents.assign(parents.begin(), parents.end());
  d.faces.resize(static_cast<Eigen::Index>(mesh.faces.size()), 3);
  for (size_t i = 0; i < mesh.faces.size(); ++i) {
    for (int c = 0; c < 3; ++c) d.faces(static_cast<Eigen::Index>(i), c) = mesh.faces[i][c];
  }
  d.joint_names.assign(SmplJointNames().begin(), SmplJointNames().end());
  d.landmarks = std::move(marks);
  d.beta_names = {"height",    "girth",     "leg_length",  "arm_length", "shoulder_width",
                  "hip_width", "head_size", "chest_depth", "belly",      "limb_thickness"};
  return d;
}

const BodyModel& BuiltinBodyModel() {
  static const BodyModel model(MakeBuiltinBodyModelData());
  return model;
}

}  // namespace vipcap
