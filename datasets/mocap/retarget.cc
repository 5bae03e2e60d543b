#include "datasets/mocap/retarget.h"

#include <Eigen/Geometry>
#include <Eigen/SVD>
#include <cmath>
#include <functional>
#include <nlohmann/json.hpp>

#include "core/error.h"
#include "core/file_util.h"
#include "core/rotation.h"

namespace vipcap {

namespace {

// A preset lists, per SMPL joint, alternatives separated by '|' (the first that exists wins);
// a leading '?' marks the joint optional (left unmapped when no alternative exists).
using JointMapPreset = std::array<const char*, kSmplNumJoints>;

// CMU ASF-style names (bvh11's CMU files). Segment-driving choices: the SMPL wrist maps to
// lhand (which sits on LeftWrist and carries the hand segment to LFingers); the SMPL neck to
// Neck, which carries the upper half of CMU's two-bone neck (lowerneck carries the lower half):
// on subject 131 this places the head 2.5–3° (mean direction pelvis → head) from the BVH's,
// against 5.5–9° with lowerneck.
constexpr JointMapPreset kCmuAsfPreset = {
    "Hips",        "LeftHip",      "RightHip",      "lowerback",     "LeftKnee",   "RightKnee",
    "Chest",       "LeftAnkle",    "RightAnkle",    "Chest2",        "LeftToe",    "RightToe",
    "Neck",   "LeftCollar",   "RightCollar",   "Head",          "LeftShoulder",
    "RightShoulder", "LeftElbow",  "RightElbow",    "lhand|LeftWrist", "rhand|RightWrist",
    "?LFingers",   "?RFingers"};

// cgspeed's CMU conversion (Hips, LHipJoint, LeftUpLeg, ..., LowerBack, Spine, Spine1, Neck,
// Neck1, Head; LeftShoulder is the clavicle, LeftArm the upper arm).
constexpr JointMapPreset kCmuCgspeedPreset = {
    "Hips",         "LeftUpLeg",     "RightUpLeg",   "LowerBack",     "LeftLeg",     "RightLeg",
    "Spine",        "LeftFoot",      "RightFoot",    "Spine1",        "LeftToeBase", "RightToeBase",
    "Neck",         "LeftShoulder",  "RightShoulder", "Head",         "LeftArm",     "RightArm",
    "LeftForeArm",  "RightForeArm",  "LeftHand",     "RightHand",
    "?LeftFingerBase|LeftHandIndex1", "?RightFingerBase|RightHandIndex1"};

// Mixamo (names usually prefixed "mixamorig:"): Spine, Spine1, Spine2 above Hips.
constexpr JointMapPreset kMixamoPreset = {
    "Hips",         "LeftUpLeg",     "RightUpLeg",   "Spine",         "LeftLeg",     "RightLeg",
    "Spine1",       "LeftFoot",      "RightFoot",    "Spine2",        "LeftToeBase", "RightToeBase",
    "Neck",         "LeftShoulder",  "RightShoulder", "Head",         "LeftArm",     "RightArm",
    "LeftForeArm",  "RightForeArm",  "LeftHand",     "RightHand",
    "?LeftHandMiddle1|LeftHandIndex1", "?RightHandMiddle1|RightHandIndex1"};

std::vector<std::string> Split(const std::string& s, char sep) {
  std::vector<std::string> out(1);
  for (char c : s) {
    if (c == sep) {
      out.emplace_back();
    } else {
      out.back() += c;
    }
  }
  return out;
}

// Resolves a preset against the file (names get `prefix` prepended). Returns false and the
// missing names when a required joint has no alternative in the file.
bool ResolvePreset(const JointMapPreset& preset, const BvhMotion& bvh, const std::string& prefix,
                   BvhJointMap* map, std::string* missing) {
  bool ok = true;
  for (int s = 0; s < kSmplNumJoints; ++s) {
    std::string spec = preset[s];
    const bool optional = !spec.empty() && spec[0] == '?';
    if (optional) spec = spec.substr(1);
    (*map)[s].clear();
    for (const std::string& name : Split(spec, '|')) {
      if (bvh.FindJoint(prefix + name) >= 0) {
        (*map)[s] = prefix + name;
        break;
      }
    }
    if ((*map)[s].empty() && !optional) {
      ok = false;
      *missing += StrCat(missing->empty() ? "" : ", ", prefix, spec);
    }
  }
  return ok;
}

BvhJointMap PresetNames(const JointMapPreset& preset) {
  BvhJointMap map;
  for (int s = 0; s < kSmplNumJoints; ++s) {
    std::string spec = preset[s];
    if (!spec.empty() && spec[0] == '?') spec = spec.substr(1);
    map[s] = Split(spec, '|').front();
  }
  return map;
}

int SmplJointIndex(const std::string& name) {
  const auto& names = SmplJointNames();
  for (int s = 0; s < kSmplNumJoints; ++s) {
    if (names[s] == name) return s;
  }
  return -1;
}

std::string SmplNamesList() {
  std::string out;
  for (const std::string& n : SmplJointNames()) out += (out.empty() ? "" : ", ") + n;
  return out;
}

std::vector<std::vector<int>> SmplChildren() {
  std::vector<std::vector<int>> children(kSmplNumJoints);
  for (int j = 1; j < kSmplNumJoints; ++j) children[SmplParents()[j]].push_back(j);
  return children;
}

// BVH joint indices of the map (−1 = unmapped); throws when a name is not in the file.
std::array<int, kSmplNumJoints> ResolveMap(const BvhMotion& bvh, const BvhJointMap& map) {
  std::array<int, kSmplNumJoints> index;
  for (int s = 0; s < kSmplNumJoints; ++s) {
    index[s] = -1;
    if (map[s].empty()) continue;
    index[s] = bvh.FindJoint(map[s]);
    if (index[s] < 0) {
      throw InputError(bvh.path, "the joint map sends SMPL joint '", SmplJointNames()[s],
                       "' to BVH joint '", map[s], "', which the file does not have (joints: ",
                       bvh.JointNames(), ")");
    }
  }
  if (index[kPelvis] < 0) {
    throw InputError(bvh.path, "the joint map must map SMPL's pelvis (the root) to a BVH joint");
  }
  return index;
}

// Rotation R with R û_k ≈ v̂_k, weighted least squares (Kabsch), or the minimal rotation when
// there is one direction (or all are parallel). With weights |u_k|² this minimises the
// displacement of the child joints, Σ |R u_k − |u_k| v̂_k|².
Eigen::Matrix3d AlignDirections(const std::vector<Eigen::Vector3d>& from,
                                const std::vector<Eigen::Vector3d>& to,
                                const std::vector<double>& weight) {
  Eigen::Matrix3d h = Eigen::Matrix3d::Zero();
  Eigen::Vector3d sum_from = Eigen::Vector3d::Zero(), sum_to = Eigen::Vector3d::Zero();
  for (size_t k = 0; k < from.size(); ++k) {
    h += weight[k] * to[k] * from[k].transpose();
    sum_from += weight[k] * from[k];
    sum_to += weight[k] * to[k];
  }
  const Eigen::JacobiSVD<Eigen::Matrix3d> svd(h, Eigen::ComputeFullU | Eigen::ComputeFullV);
  const Eigen::Vector3d sv = svd.singularValues();
  if (from.size() >= 2 && sv(1) > 1e-3 * sv(0)) {
    const Eigen::Matrix3d& u = svd.matrixU();
    const Eigen::Matrix3d& v = svd.matrixV();
    const double d = (u * v.transpose()).determinant() < 0.0 ? -1.0 : 1.0;
    return u * Eigen::Vector3d(1.0, 1.0, d).asDiagonal() * v.transpose();
  }
  // All directions (nearly) parallel: the minimal rotation of their mean.
  if (sum_from.norm() < 1e-12 || sum_to.norm() < 1e-12) return Eigen::Matrix3d::Identity();
  return Eigen::Quaterniond::FromTwoVectors(sum_from, sum_to).toRotationMatrix();
}

// The rotation R with R p_from ∥ p_to exactly and, about that axis, R l_from as close to l_to as
// possible (TRIAD): p the primary direction, l a secondary one (not parallel to p).
Eigen::Matrix3d AlignPrimaryThenSecondary(const Eigen::Vector3d& p_from, const Eigen::Vector3d& l_from,
                                          const Eigen::Vector3d& p_to, const Eigen::Vector3d& l_to) {
  auto frame = [](const Eigen::Vector3d& p, const Eigen::Vector3d& l) {
    const Eigen::Vector3d a = p.normalized();
    const Eigen::Vector3d b = (l - l.dot(a) * a).normalized();
    Eigen::Matrix3d f;
    f.col(0) = a;
    f.col(1) = b;
    f.col(2) = a.cross(b);
    return f;
  };
  return frame(p_to, l_to) * frame(p_from, l_from).transpose();
}

bool IsTrunkJoint(int s) {
  return s == kPelvis || s == kSpine1 || s == kSpine2 || s == kSpine3 || s == kNeck || s == kHead;
}

// SMPL's leaves (head, feet = toes, hands) have no child joint. Their rest directions are taken
// as: head straight up, toes straight forward, hands continuing wrist → hand. Zero if s is not
// a leaf.
Eigen::Vector3d SmplLeafDirection(int s, const RowMatrixX3d& target) {
  switch (s) {
    case kHead: return Eigen::Vector3d::UnitY();
    case kLeftFoot:
    case kRightFoot: return Eigen::Vector3d::UnitZ();
    case kLeftHand:
    case kRightHand: {
      const int p = SmplParents()[s];
      return (target.row(s) - target.row(p)).transpose();
    }
    default: return Eigen::Vector3d::Zero();
  }
}

// The rest direction of a BVH joint's own segment when no mapped joint lies below it: its End
// Site, else the mean of its children's offsets (BVH world = joint frame at rest). Zero if none.
Eigen::Vector3d BvhLeafDirection(const BvhMotion& bvh, int b) {
  const BvhJoint& joint = bvh.joints[b];
  if (joint.has_end_site && joint.end_site.norm() > 0.0) return joint.end_site;
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  for (const BvhJoint& child : bvh.joints) {
    if (child.parent == b) sum += child.offset;
  }
  return sum;
}

// Signed axis (±e_i) closest to v among the axes not in `used`.
Eigen::Vector3d SnapToAxis(const Eigen::Vector3d& v, int* axis, int used) {
  int best = -1;
  for (int i = 0; i < 3; ++i) {
    if (i == used) continue;
    if (best < 0 || std::abs(v[i]) > std::abs(v[best])) best = i;
  }
  *axis = best;
  Eigen::Vector3d e = Eigen::Vector3d::Zero();
  e[best] = v[best] >= 0.0 ? 1.0 : -1.0;
  return e;
}

Eigen::Matrix3d EstimateSmplFromBvh(const BvhMotion& bvh, const std::array<int, kSmplNumJoints>& m,
                                    const BvhPose& rest) {
  auto pos = [&](int s) { return rest.joint_in_world[m[s]]; };
  auto first_mapped = [&](std::initializer_list<int> joints) {
    for (int s : joints) {
      if (m[s] >= 0) return s;
    }
    return -1;
  };
  const int top = first_mapped({kHead, kNeck, kSpine3, kSpine2, kSpine1});
  const int left_low = first_mapped({kLeftAnkle, kLeftKnee, kLeftFoot});
  const int right_low = first_mapped({kRightAnkle, kRightKnee, kRightFoot});
  const int left_side = first_mapped({kLeftHip, kLeftShoulder, kLeftCollar});
  const int right_side = first_mapped({kRightHip, kRightShoulder, kRightCollar});
  if (top < 0 || left_low < 0 || right_low < 0 || left_side < 0 || right_side < 0) {
    throw InputError(bvh.path, "cannot find the BVH's up axis and facing from the joint map "
                               "(needs a mapped head/neck/spine, both legs and both hips); pass "
                               "RetargetOptions::axes = kCustom with smpl_from_bvh");
  }
  const Eigen::Vector3d up_raw = pos(top) - 0.5 * (pos(left_low) + pos(right_low));
  const Eigen::Vector3d left_raw = pos(left_side) - pos(right_side);
  if (up_raw.norm() < 1e-9 || left_raw.norm() < 1e-9) {
    throw InputError(bvh.path, "degenerate rest pose: cannot tell up or left; pass "
                               "RetargetOptions::axes = kCustom with smpl_from_bvh");
  }
  int up_axis = -1, left_axis = -1;
  const Eigen::Vector3d up = SnapToAxis(up_raw, &up_axis, -1);
  const Eigen::Vector3d left = SnapToAxis(left_raw, &left_axis, up_axis);
  const Eigen::Vector3d forward = left.cross(up);
  Eigen::Matrix3d smpl_from_bvh;
  smpl_from_bvh.row(0) = left.transpose();     // BVH left    → SMPL +x
  smpl_from_bvh.row(1) = up.transpose();       // BVH up      → SMPL +y
  smpl_from_bvh.row(2) = forward.transpose();  // BVH forward → SMPL +z
  return smpl_from_bvh;
}

// Collects, for SMPL joint s mapped to BVH joint m[s], the bone pairs through SMPL child c:
// the first mapped joint down each branch whose BVH position differs from m[s]'s.
void CollectBones(int s, int c, const std::array<int, kSmplNumJoints>& m, const BvhPose& rest,
                  const std::vector<std::vector<int>>& children, double tiny,
                  std::vector<RetargetBone>* bones) {
  if (m[c] >= 0 && (rest.joint_in_world[m[c]] - rest.joint_in_world[m[s]]).norm() > tiny) {
    bones->push_back(RetargetBone{s, c, m[s], m[c]});
    return;
  }
  for (int g : children[c]) CollectBones(s, g, m, rest, children, tiny, bones);
}

std::vector<RetargetBone> BonesOf(const BvhMotion& bvh, const std::array<int, kSmplNumJoints>& m,
                                  const BvhPose& rest) {
  double longest = 0.0;
  for (const BvhJoint& j : bvh.joints) longest = std::max(longest, j.offset.norm());
  const double tiny = 1e-9 * std::max(1.0, longest);
  const std::vector<std::vector<int>> children = SmplChildren();
  std::vector<RetargetBone> bones;
  for (int s = 0; s < kSmplNumJoints; ++s) {
    if (m[s] < 0) continue;
    for (int c : children[s]) CollectBones(s, c, m, rest, children, tiny, &bones);
  }
  return bones;
}

double LegLength(const std::function<Eigen::Vector3d(int)>& pos) {
  double sum = 0.0;
  for (const auto& leg : {std::array<int, 3>{kLeftHip, kLeftKnee, kLeftAnkle},
                          std::array<int, 3>{kRightHip, kRightKnee, kRightAnkle}}) {
    sum += (pos(leg[0]) - pos(leg[1])).norm() + (pos(leg[1]) - pos(leg[2])).norm();
  }
  return 0.5 * sum;
}

}  // namespace

BvhJointMap CmuAsfJointMap() { return PresetNames(kCmuAsfPreset); }
BvhJointMap CmuCgspeedJointMap() { return PresetNames(kCmuCgspeedPreset); }

BvhJointMap DefaultJointMap(const BvhMotion& bvh) {
  VIPCAP_CHECK(bvh.num_joints() > 0, "empty BVH skeleton");
  // Exporters such as Mixamo prefix every name ("mixamorig:Hips"): take the root's prefix.
  std::string prefix;
  const std::string& root = bvh.joints[0].name;
  if (root.size() > 4 && root.compare(root.size() - 4, 4, "Hips") == 0) {
    prefix = root.substr(0, root.size() - 4);
  }
  struct Named {
    const char* name;
    const JointMapPreset* preset;
  };
  const Named presets[] = {{"CMU (ASF names)", &kCmuAsfPreset},
                           {"CMU (cgspeed names)", &kCmuCgspeedPreset},
                           {"Mixamo", &kMixamoPreset}};
  std::string report;
  for (const Named& p : presets) {
    BvhJointMap map;
    std::string missing;
    if (ResolvePreset(*p.preset, bvh, prefix, &map, &missing)) return map;
    report += StrCat("; ", p.name, " lacks ", missing);
  }
  throw InputError(bvh.path, "no built-in joint map fits this skeleton", report,
                   "; pass a joint map (JSON: SMPL joint name → BVH joint name). Joints: ",
                   bvh.JointNames());
}

BvhJointMap ReadJointMap(const std::string& path) {
  const std::string text = ReadFileText(path);
  nlohmann::json json;
  try {
    json = nlohmann::json::parse(text);
  } catch (const nlohmann::json::exception& e) {
    throw InputError(path, "invalid JSON: ", e.what());
  }
  if (!json.is_object()) {
    throw InputError(path, "expected a JSON object {\"SMPL joint\": \"BVH joint\", ...}");
  }
  BvhJointMap map;
  for (auto it = json.begin(); it != json.end(); ++it) {
    const int s = SmplJointIndex(it.key());
    if (s < 0) {
      throw InputError(path, "key '", it.key(), "': not an SMPL joint (SMPL joints: ",
                       SmplNamesList(), ")");
    }
    if (!it.value().is_string()) {
      throw InputError(path, "key '", it.key(), "': value must be a BVH joint name (a string), "
                       "found ", it.value().dump());
    }
    map[s] = it.value().get<std::string>();
  }
  return map;
}

void WriteJointMap(const std::string& path, const BvhJointMap& map) {
  nlohmann::ordered_json json = nlohmann::ordered_json::object();
  for (int s = 0; s < kSmplNumJoints; ++s) {
    if (!map[s].empty()) json[SmplJointNames()[s]] = map[s];
  }
  WriteTextAtomically(path, json.dump(2) + "\n");
}

bool RetargetOptions::Check() const {
  if (target_rest_joints.rows() != kSmplNumJoints || !target_rest_joints.allFinite()) return false;
  if (!std::isfinite(metres_per_unit) || metres_per_unit <= 0.0) return false;
  if (axes == BvhAxes::kCustom) {
    if (!smpl_from_bvh.allFinite()) return false;
    if ((smpl_from_bvh * smpl_from_bvh.transpose() - Eigen::Matrix3d::Identity()).norm() > 1e-6 ||
        smpl_from_bvh.determinant() <= 0.0) {
      return false;
    }
  }
  return true;
}

std::vector<RetargetBone> RetargetBones(const BvhMotion& bvh, const BvhJointMap& map) {
  return BonesOf(bvh, ResolveMap(bvh, map), BvhForwardKinematics(bvh, kBvhRestPose));
}

Motion RetargetBvh(const BvhMotion& bvh, const RetargetOptions& options, RetargetInfo* info) {
  VIPCAP_CHECK(options.Check(),
               "invalid RetargetOptions (target_rest_joints must be 24×3 and finite, "
               "metres_per_unit > 0, smpl_from_bvh a rotation)");
  bool map_empty = true;
  for (const std::string& name : options.joint_map) map_empty = map_empty && name.empty();
  const BvhJointMap map = map_empty ? DefaultJointMap(bvh) : options.joint_map;
  const std::array<int, kSmplNumJoints> m = ResolveMap(bvh, map);
  const BvhPose rest = BvhForwardKinematics(bvh, kBvhRestPose);
  const RowMatrixX3d& target = options.target_rest_joints;
  auto target_pos = [&](int s) -> Eigen::Vector3d { return target.row(s).transpose(); };

  const Eigen::Matrix3d c = options.axes == BvhAxes::kCustom
                                ? options.smpl_from_bvh
                                : EstimateSmplFromBvh(bvh, m, rest);

  // Rest alignment A_s (step 3).
  const std::vector<RetargetBone> bones = BonesOf(bvh, m, rest);
  std::array<Eigen::Matrix3d, kSmplNumJoints> align;
  // The trunk (pelvis, spine1–3, neck, head) gets one rest alignment: the chain's overall
  // direction (pelvis → the topmost mapped trunk joint) aligned exactly, the hips' left − right
  // vector fixing the turn about it. Both rests are upright postures; the bones' directions
  // along the trunk are each skeleton's geometry, not posture: CMU's spine is straight, SMPL's
  // rest joints zig-zag (spine2 → spine3 25° forward, spine3 → neck 11° back, neck → head 38°
  // forward), and aligning bone by bone bent SMPL's rest spine into CMU's straight line
  // (spine2 −25°, spine3 +40°, neck −53°, head +38° at the BVH rest pose: offsets the default
  // pose prior then carried into every fit).
  Eigen::Matrix3d torso = Eigen::Matrix3d::Identity();
  bool torso_ok = false;
  {
    int top = -1;
    for (int s : {kHead, kNeck, kSpine3, kSpine2, kSpine1}) {
      if (top < 0 && m[s] >= 0 && m[s] != m[kPelvis]) top = s;
    }
    if (top >= 0 && m[kLeftHip] >= 0 && m[kRightHip] >= 0) {
      const Eigen::Vector3d up_from = target_pos(top) - target_pos(kPelvis);
      const Eigen::Vector3d up_to = c * (rest.joint_in_world[m[top]] - rest.joint_in_world[m[kPelvis]]);
      const Eigen::Vector3d side_from = target_pos(kLeftHip) - target_pos(kRightHip);
      const Eigen::Vector3d side_to = c * (rest.joint_in_world[m[kLeftHip]] - rest.joint_in_world[m[kRightHip]]);
      if (up_from.norm() > 1e-9 && up_to.norm() > 1e-9 && side_from.norm() > 1e-9 &&
          side_to.norm() > 1e-9) {
        torso = AlignPrimaryThenSecondary(up_from, side_from, up_to, side_to);
        torso_ok = true;
      }
    }
  }
  for (int s = 0; s < kSmplNumJoints; ++s) {
    if (torso_ok && IsTrunkJoint(s)) {  // the trunk: one rotation (see torso above)
      align[s] = torso;
      continue;
    }
    std::vector<Eigen::Vector3d> from, to;
    std::vector<double> weight;
    for (const RetargetBone& b : bones) {
      if (b.smpl_from != s) continue;
      const Eigen::Vector3d u = target_pos(b.smpl_to) - target_pos(s);
      const Eigen::Vector3d v = c * (rest.joint_in_world[b.bvh_to] - rest.joint_in_world[b.bvh_from]);
      if (u.norm() < 1e-9) continue;  // coincident target joints carry no direction
      from.push_back(u.normalized());
      to.push_back(v.normalized());
      weight.push_back(u.squaredNorm());
    }
    const int p = SmplParents()[s];
    if (!from.empty()) {
      align[s] = AlignDirections(from, to, weight);
      continue;
    }
    // No mapped joint below s: a leaf's own segment (End Site), if both sides have one.
    const Eigen::Vector3d u = SmplLeafDirection(s, target);
    const Eigen::Vector3d v = m[s] >= 0 ? Eigen::Vector3d(c * BvhLeafDirection(bvh, m[s]))
                                        : Eigen::Vector3d::Zero();
    if (u.norm() > 1e-9 && v.norm() > 1e-9) {
      align[s] = Eigen::Quaterniond::FromTwoVectors(u, v).toRotationMatrix();
    } else {
      align[s] = p >= 0 ? align[p] : Eigen::Matrix3d::Identity();  // as its parent
    }
  }

  // Translation scale (step 5).
  double scale = 1.0;
  double bvh_leg = 0.0, target_leg = 0.0;
  const bool legs_mapped = m[kLeftHip] >= 0 && m[kLeftKnee] >= 0 && m[kLeftAnkle] >= 0 &&
                           m[kRightHip] >= 0 && m[kRightKnee] >= 0 && m[kRightAnkle] >= 0;
  if (legs_mapped) {
    bvh_leg = options.metres_per_unit *
              LegLength([&](int s) { return rest.joint_in_world[m[s]]; });
    target_leg = LegLength(target_pos);
  }
  if (options.scale_to_target_legs) {
    if (!legs_mapped) {
      throw InputError(bvh.path, "scale_to_target_legs needs both hips, knees and ankles mapped");
    }
    if (!(bvh_leg > 0.0) || !(target_leg > 0.0)) {
      throw InputError(bvh.path, "zero leg length (BVH ", bvh_leg, " m, target ", target_leg,
                       " m): cannot scale the translation");
    }
    scale = target_leg / bvh_leg;
  }

  Motion out;
  out.fps = bvh.fps();
  out.source = bvh.path;
  out.poses.resize(bvh.num_frames(), kSmplNumPoseParams);
  out.trans.resize(bvh.num_frames(), 3);
  const Eigen::Vector3d j0 = target_pos(kPelvis);
  std::array<Eigen::Matrix3d, kSmplNumJoints> world_from_smpl;
  for (int t = 0; t < bvh.num_frames(); ++t) {
    const BvhPose pose = BvhForwardKinematics(bvh, t);
    for (int s = 0; s < kSmplNumJoints; ++s) {
      const int p = SmplParents()[s];
      if (m[s] >= 0) {
        world_from_smpl[s] = c * pose.world_from_joint[m[s]] * c.transpose() * align[s];
      } else {
        world_from_smpl[s] = world_from_smpl[p];  // unmapped: zero local rotation
      }
      const Eigen::Matrix3d local =
          p < 0 ? world_from_smpl[s] : Eigen::Matrix3d(world_from_smpl[p].transpose() * world_from_smpl[s]);
      out.poses.block<1, 3>(t, 3 * s) = LogSO3(local).transpose();
    }
    const Eigen::Vector3d root = scale * options.metres_per_unit * (c * pose.joint_in_world[m[kPelvis]]);
    out.trans.row(t) = (root - j0).transpose();
  }

  if (info != nullptr) {
    info->joint_map = map;
    info->smpl_from_bvh = c;
    info->translation_scale = scale;
    info->bvh_leg_length = bvh_leg;
    info->target_leg_length = target_leg;
    info->rest_alignment = align;
  }
  return out;
}

}  // namespace vipcap
