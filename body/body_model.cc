#include "body/body_model.h"

#include <algorithm>
#include <cmath>
#include <set>

#include "core/error.h"

namespace vipcap {

const std::array<int, kSmplNumJoints>& SmplParents() {
  static const std::array<int, kSmplNumJoints> parents = {
      -1, 0, 0, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 9, 9, 12, 13, 14, 16, 17, 18, 19, 20, 21};
  return parents;
}

const std::array<std::string, kSmplNumJoints>& SmplJointNames() {
  static const std::array<std::string, kSmplNumJoints> names = {
      "pelvis",         "left_hip",       "right_hip",      "spine1",     "left_knee",
      "right_knee",     "spine2",         "left_ankle",     "right_ankle", "spine3",
      "left_foot",      "right_foot",     "neck",           "left_collar", "right_collar",
      "head",           "left_shoulder",  "right_shoulder", "left_elbow", "right_elbow",
      "left_wrist",     "right_wrist",    "left_hand",      "right_hand"};
  return names;
}

const std::array<std::array<int, 2>, 9>& SmplMirrorPairs() {
  static const std::array<std::array<int, 2>, 9> pairs = {{
      {kLeftHip, kRightHip},     {kLeftKnee, kRightKnee},     {kLeftAnkle, kRightAnkle},
      {kLeftFoot, kRightFoot},   {kLeftCollar, kRightCollar}, {kLeftShoulder, kRightShoulder},
      {kLeftElbow, kRightElbow}, {kLeftWrist, kRightWrist},   {kLeftHand, kRightHand}}};
  return pairs;
}

int SmplMirroredJoint(int joint) {
  VIPCAP_CHECK(joint >= 0 && joint < kSmplNumJoints, "joint ", joint, " of ", kSmplNumJoints);
  for (const auto& pair : SmplMirrorPairs()) {
    if (pair[0] == joint) return pair[1];
    if (pair[1] == joint) return pair[0];
  }
  return joint;
}

namespace {

std::string Shape(Eigen::Index rows, Eigen::Index cols) {
  return StrCat("(", rows, ", ", cols, ")");
}

void ExpectShape(const std::string& model, const char* array, Eigen::Index rows,
                 Eigen::Index cols, Eigen::Index want_rows, Eigen::Index want_cols) {
  if (rows != want_rows || cols != want_cols) {
    throw Error(StrCat("body model '", model, "': array '", array, "' has shape ",
                       Shape(rows, cols), ", expected ", Shape(want_rows, want_cols)));
  }
}

template <typename Matrix>
void ExpectFinite(const std::string& model, const char* array, const Matrix& m) {
  if (!m.allFinite()) {
    throw Error(StrCat("body model '", model, "': array '", array, "' has NaN or Inf values"));
  }
}

}  // namespace

BodyModel::BodyModel(BodyModelData data) : data_(std::move(data)) {
  const std::string& name = data_.name;
  const Eigen::Index V = data_.v_template.rows();
  const Eigen::Index J = static_cast<Eigen::Index>(data_.parents.size());
  if (V == 0) throw Error(StrCat("body model '", name, "': no vertices"));
  if (J == 0) throw Error(StrCat("body model '", name, "': no joints"));

  ExpectShape(name, "shapedirs", data_.shapedirs.rows(), data_.shapedirs.cols(), 3 * V,
              data_.shapedirs.cols());
  if (data_.posedirs.size() == 0) data_.posedirs.setZero(3 * V, 9 * (J - 1));
  ExpectShape(name, "posedirs", data_.posedirs.rows(), data_.posedirs.cols(), 3 * V,
              9 * (J - 1));
  ExpectShape(name, "J_regressor", data_.j_regressor.rows(), data_.j_regressor.cols(), J, V);
  ExpectShape(name, "weights", data_.weights.rows(), data_.weights.cols(), V, J);
  ExpectFinite(name, "v_template", data_.v_template);
  ExpectFinite(name, "shapedirs", data_.shapedirs);
  ExpectFinite(name, "posedirs", data_.posedirs);
  ExpectFinite(name, "J_regressor", data_.j_regressor);
  ExpectFinite(name, "weights", data_.weights);

  if (data_.parents[0] != -1) {
    throw Error(StrCat("body model '", name, "': kintree_table: joint 0 must be the root"));
  }
  for (Eigen::Index j = 1; j < J; ++j) {
    if (data_.parents[j] < 0 || data_.parents[j] >= j) {
      throw Error(StrCat("body model '", name, "': kintree_table: parent of joint ", j, " is ",
                         data_.parents[j], ", expected a joint id in [0, ", j, ")"));
    }
  }
  for (Eigen::Index v = 0; v < V; ++v) {
    double sum = data_.weights.row(v).sum();
    if (std::abs(sum - 1.0) > 1e-3 || data_.weights.row(v).minCoeff() < -1e-6) {
      throw Error(StrCat("body model '", name, "': weights of vertex ", v, " sum to ", sum,
                         " (min ", data_.weights.row(v).minCoeff(),
                         "), expected non-negative weights summing to 1"));
    }
  }
  if (data_.faces.size() > 0 &&
      (data_.faces.minCoeff() < 0 || data_.faces.maxCoeff() >= V)) {
    throw Error(StrCat("body model '", name, "': faces index vertices outside [0, ", V, ")"));
  }
  for (const auto& [landmark, vertex] : data_.landmarks) {
    if (vertex < 0 || vertex >= V) {
      throw Error(StrCat("body model '", name, "': landmark '", landmark, "' is vertex ", vertex,
                         ", outside [0, ", V, ")"));
    }
  }
  if (data_.joint_names.empty()) {
    for (Eigen::Index j = 0; j < J; ++j) {
      data_.joint_names.push_back(J == kSmplNumJoints ? SmplJointNames()[j]
                                                      : StrCat("joint_", j));
    }
  } else if (static_cast<Eigen::Index>(data_.joint_names.size()) != J) {
    throw Error(StrCat("body model '", name, "': ", data_.joint_names.size(),
                       " joint names for ", J, " joints"));
  }

  // Derived data.
  joint_template_ = data_.j_regressor * data_.v_template;
  const Eigen::Index B = data_.shapedirs.cols();
  joint_shapedirs_.setZero(3 * J, B);
  for (Eigen::Index c = 0; c < 3; ++c) {
    Eigen::MatrixXd dirs_c(V, B);  // shape directions of coordinate c of every vertex
    for (Eigen::Index v = 0; v < V; ++v) dirs_c.row(v) = data_.shapedirs.row(3 * v + c);
    Eigen::MatrixXd joint_dirs_c = data_.j_regressor * dirs_c;  // J×B
    for (Eigen::Index j = 0; j < J; ++j) joint_shapedirs_.row(3 * j + c) = joint_dirs_c.row(j);
  }

  chains_.resize(J);
  for (Eigen::Index j = 0; j < J; ++j) {
    for (int k = static_cast<int>(j); k >= 0; k = data_.parents[k]) chains_[j].push_back(k);
    std::reverse(chains_[j].begin(), chains_[j].end());
  }

  influences_.resize(V);
  for (Eigen::Index v = 0; v < V; ++v) {
    for (Eigen::Index j = 0; j < J; ++j) {
      double w = data_.weights(v, j);
      if (w != 0.0) influences_[v].push_back({static_cast<int>(j), w});
    }
  }
  // Non-zero posedirs entries, walked column by column (posedirs is column-major).
  std::vector<char> blends(static_cast<size_t>(V) * J, 0);
  for (Eigen::Index k = 0; k < data_.posedirs.cols(); ++k) {
    const double* column = data_.posedirs.col(k).data();
    for (Eigen::Index row = 0; row < 3 * V; ++row) {
      if (column[row] != 0.0) blends[(row / 3) * J + 1 + k / 9] = 1;
    }
  }
  pose_blend_joints_.resize(V);
  for (Eigen::Index v = 0; v < V; ++v) {
    for (Eigen::Index j = 1; j < J; ++j) {
      if (blends[v * J + j]) pose_blend_joints_[v].push_back(static_cast<int>(j));
    }
  }
}

int BodyModel::Landmark(const std::string& landmark) const {
  auto it = data_.landmarks.find(landmark);
  if (it == data_.landmarks.end()) {
    std::string known;
    for (const auto& kv : data_.landmarks) known += (known.empty() ? "" : ", ") + kv.first;
    throw Error(StrCat("body model '", data_.name, "' has no landmark '", landmark,
                       "' (has: ", known.empty() ? "none" : known, ")"));
  }
  return it->second;
}

double BodyModel::RestHeight() const {
  return data_.v_template.col(1).maxCoeff() - data_.v_template.col(1).minCoeff();
}

}  // namespace vipcap
