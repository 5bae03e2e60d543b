// The body model: immutable data in SMPL's layout and parameterisation (Loper et al. 2015).
//
// Model frame (SMPL's): metres, y up, z forward (the body faces +z), x towards the body's left.
// A model is loaded or built once and passed by const reference; evaluation is the set of pure,
// scalar-templated free functions in body/lbs.h. Nothing here changes after construction.
#pragma once

#include <Eigen/Core>
#include <array>
#include <map>
#include <string>
#include <vector>

namespace vipcap {

inline constexpr int kSmplNumJoints = 24;
inline constexpr int kSmplNumPoseParams = 3 * kSmplNumJoints;       // 72, axis-angle per joint
inline constexpr int kSmplNumBetas = 10;                             // 3DPW / SMPL default
inline constexpr int kSmplNumPoseFeatures = 9 * (kSmplNumJoints - 1);  // 207

// SMPL's joint order.
enum SmplJoint : int {
  kPelvis = 0, kLeftHip = 1, kRightHip = 2, kSpine1 = 3, kLeftKnee = 4, kRightKnee = 5,
  kSpine2 = 6, kLeftAnkle = 7, kRightAnkle = 8, kSpine3 = 9, kLeftFoot = 10, kRightFoot = 11,
  kNeck = 12, kLeftCollar = 13, kRightCollar = 14, kHead = 15, kLeftShoulder = 16,
  kRightShoulder = 17, kLeftElbow = 18, kRightElbow = 19, kLeftWrist = 20, kRightWrist = 21,
  kLeftHand = 22, kRightHand = 23,
};

// SMPL's kinematic tree: parent of each joint (-1 for the pelvis).
const std::array<int, kSmplNumJoints>& SmplParents();
// SMPL's joint names ("pelvis", "left_hip", ...), as smplx names them.
const std::array<std::string, kSmplNumJoints>& SmplJointNames();
// SMPL's nine left/right joint pairs (left first: hip, knee, ankle, foot, collar, shoulder,
// elbow, wrist, hand).
const std::array<std::array<int, 2>, 9>& SmplMirrorPairs();
// A joint's left/right counterpart (itself for the pelvis, spine, neck and head).
int SmplMirroredJoint(int joint);

// Landmark names for the six SIP sensor sites and the four TNT15-style validation sites.
namespace landmarks {
inline constexpr const char* kLeftWristImu = "imu_left_wrist";     // back of left forearm
inline constexpr const char* kRightWristImu = "imu_right_wrist";   // back of right forearm
inline constexpr const char* kLeftShinImu = "imu_left_shin";       // front of left shin
inline constexpr const char* kRightShinImu = "imu_right_shin";     // front of right shin
inline constexpr const char* kHeadImu = "imu_head";                // forehead
inline constexpr const char* kBackImu = "imu_back";                // lower back / pelvis
inline constexpr const char* kLeftUpperArmImu = "imu_left_upper_arm";    // validation
inline constexpr const char* kRightUpperArmImu = "imu_right_upper_arm";  // validation
inline constexpr const char* kLeftThighImu = "imu_left_thigh";           // validation
inline constexpr const char* kRightThighImu = "imu_right_thigh";         // validation
}  // namespace landmarks

using RowMatrixX3d = Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>;
using RowMatrixX3i = Eigen::Matrix<int, Eigen::Dynamic, 3, Eigen::RowMajor>;

// The raw arrays, exactly SMPL's (smplx's) content with V vertices, J joints, B betas.
struct BodyModelData {
  std::string name;                 // "builtin", or the file it came from
  RowMatrixX3d v_template;          // V×3 rest vertices T̄ (m)
  Eigen::MatrixXd shapedirs;        // 3V×B; row 3v+c: d(vertex v, coord c)/d(beta b) (m)
  Eigen::MatrixXd posedirs;         // 3V×9(J−1); column 9(j−1)+3r+c multiplies (R_j − I)(r,c)
  Eigen::MatrixXd j_regressor;      // J×V; rest joints J(β) = j_regressor · (T̄ + B_S(β))
  Eigen::MatrixXd weights;          // V×J skinning weights, rows sum to 1
  std::vector<int> parents;         // J; parents[0] = −1 and parents[j] < j
  RowMatrixX3i faces;               // F×3 vertex ids, counter-clockwise seen from outside
  std::vector<std::string> joint_names;          // J names (may be empty: SMPL's are used)
  std::map<std::string, int> landmarks;          // name → vertex id (sensor sites, markers)
  std::vector<std::string> beta_names;           // meaning of each beta, if known (may be empty)
};

// One skinning influence of a vertex.
struct SkinInfluence {
  int joint;
  double weight;
};

class BodyModel {
 public:
  // Validates shapes and invariants (throws Error naming the array and the shapes found vs
  // expected) and derives the data the forward functions need.
  explicit BodyModel(BodyModelData data);

  const BodyModelData& data() const { return data_; }
  const std::string& name() const { return data_.name; }
  int num_vertices() const { return static_cast<int>(data_.v_template.rows()); }
  int num_joints() const { return static_cast<int>(data_.parents.size()); }
  int num_betas() const { return static_cast<int>(data_.shapedirs.cols()); }
  int num_faces() const { return static_cast<int>(data_.faces.rows()); }
  int parent(int joint) const { return data_.parents[joint]; }
  // True if `ancestor` is `joint` or on its chain to the root.
  bool IsAncestorOrSelf(int ancestor, int joint) const {
    for (int k = joint; k >= 0; k = data_.parents[k]) {
      if (k == ancestor) return true;
    }
    return false;
  }
  const std::string& joint_name(int joint) const { return data_.joint_names[joint]; }

  // Landmark vertex id; throws Error listing the known landmarks if `name` is unknown.
  int Landmark(const std::string& name) const;
  bool HasLandmark(const std::string& name) const { return data_.landmarks.count(name) > 0; }

  // --- Derived (exact consequences of the data, computed once) ---
  // Rest joints at β = 0: j_regressor · T̄ (J×3), and their shape directions
  // j_regressor · shapedirs (3J×B), so J(β) = joint_template + joint_shapedirs · β exactly.
  const RowMatrixX3d& joint_template() const { return joint_template_; }
  const Eigen::MatrixXd& joint_shapedirs() const { return joint_shapedirs_; }
  // Non-zero skinning weights of vertex v.
  const std::vector<SkinInfluence>& influences(int v) const { return influences_[v]; }
  // Joints (ids 1..J−1) whose pose feature has a non-zero posedirs entry for vertex v.
  const std::vector<int>& pose_blend_joints(int v) const { return pose_blend_joints_[v]; }
  // Joint j and its ancestors, root first.
  const std::vector<int>& chain(int joint) const { return chains_[joint]; }
  // Height at β = 0: max − min of the template's y (m).
  double RestHeight() const;

 private:
  BodyModelData data_;
  RowMatrixX3d joint_template_;
  Eigen::MatrixXd joint_shapedirs_;
  std::vector<std::vector<SkinInfluence>> influences_;
  std::vector<std::vector<int>> pose_blend_joints_;
  std::vector<std::vector<int>> chains_;
};

}  // namespace vipcap
