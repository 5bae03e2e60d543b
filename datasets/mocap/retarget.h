// Retargeting a BVH skeleton's motion onto SMPL's 24-joint tree (docs/motion-import.md).
//
// 1. Joint map: SMPL joint → the BVH joint whose rotation drives the same body segment (the
//    segment from the SMPL joint to its child). Built-in maps for CMU's two common BVH
//    conversions and Mixamo; users pass their own as JSON. Unmapped SMPL joints keep a zero
//    local rotation.
// 2. Axes: smpl_from_bvh, a rotation from the BVH world to SMPL's (y up, body faces +z, x = the
//    body's left), found from the rest pose (up: ankles → head; left: right hip → left hip;
//    snapped to the nearest signed axes) or given.
// 3. Rest alignment: for each SMPL joint s, A_s = the rotation that best maps SMPL's rest bone
//    directions (s → each SMPL child, from the target's rest joints) onto the BVH's rest bone
//    directions between the mapped joints: the minimal rotation for one bone; for several
//    (pelvis, spine3) Kabsch weighted by the squared SMPL bone length, i.e. the rotation that
//    least displaces the child joints. A BVH bone of zero length (e.g. CMU's
//    lowerneck sits on Chest2) is skipped for the next mapped joint down the SMPL tree.
//    SMPL's leaves (head, toes, hands) have no child joint: their rest directions are taken as
//    head up, toes forward, hands continuing the forearm, and aligned to the BVH joint's End
//    Site (or children); without one a leaf takes its parent's A.
// 4. Per frame t, with G_b(t) the global orientation of BVH joint b (G_b = I at the BVH rest
//    pose, where every channel is zero):
//        world_from_s(t) = C · G_b(t) · Cᵀ · A_s,      C = smpl_from_bvh, b = map(s)
//        pose_s(t)       = Log(world_from_parent(s)(t)ᵀ · world_from_s(t))
//    For a joint with one bone, A_s d_smpl = C d_bvh_rest exactly, so world_from_s(t) d_smpl =
//    C G_b(t) d_bvh_rest: the SMPL bone follows the BVH bone exactly whenever b carries it
//    rigidly (with several bones, up to the constant rest-shape residual of the fit). A BVH
//    rest pose identical to SMPL's (a T-pose with SMPL's bone directions) gives the zero pose.
// 5. Translation: the mapped root's position p(t) (file units), in metres in SMPL's frame,
//    optionally scaled by the leg-length ratio k, placed so that the pelvis joint follows it:
//        trans(t) = k · metres_per_unit · C p(t) − j0,     j0 = target pelvis rest joint.
#pragma once

#include <Eigen/Core>
#include <array>
#include <string>

#include "body/body_model.h"
#include "datasets/mocap/bvh.h"
#include "datasets/mocap/motion.h"

namespace vipcap {

// SMPL joint (index) → BVH joint name; "" = not mapped.
using BvhJointMap = std::array<std::string, kSmplNumJoints>;

// The map for CMU BVH files with ASF-style names, as in subject 131 packaged by bvh11
// (Hips, LHipJoint, LeftHip, LeftKnee, LeftAnkle, LeftToe, lowerback, Chest, Chest2,
// lowerneck, Neck, Head, LeftCollar, LeftShoulder, LeftElbow, LeftWrist, lhand, LFingers, …).
BvhJointMap CmuAsfJointMap();
// The map for the cgspeed / Bruce Hahne CMU conversion and Mixamo-style names (Hips,
// LeftUpLeg, LeftLeg, LeftFoot, LeftToeBase, LowerBack, Spine, Spine1, Neck, Neck1, Head,
// LeftShoulder (= clavicle), LeftArm, LeftForeArm, LeftHand, LeftHandIndex1 / LeftFingerBase).
BvhJointMap CmuCgspeedJointMap();
// The first built-in map all of whose names exist in `bvh`: CMU ASF-style, then cgspeed, then
// Mixamo (a prefix of the root's name before "Hips", e.g. "mixamorig:", is applied to all).
// Where a preset lists alternatives (cgspeed's hand: LeftFingerBase or LeftHandIndex1) the
// first present wins; the SMPL hand joints are optional. Throws InputError(bvh.path, ...)
// listing what each preset lacks when none fits.
BvhJointMap DefaultJointMap(const BvhMotion& bvh);
// Reads a JSON object {"pelvis": "Hips", "left_hip": "LeftUpLeg", ...}: SMPL joint name →
// BVH joint name. SMPL joints not listed are unmapped. Throws InputError(path, ...) for
// invalid JSON, an unknown SMPL joint name or a non-string value.
BvhJointMap ReadJointMap(const std::string& path);
// Writes a map in the same format (atomically).
void WriteJointMap(const std::string& path, const BvhJointMap& map);

enum class BvhAxes {
  kAuto,    // from the rest pose, snapped to signed axes (CMU: identity, it is y up, +z facing)
  kCustom,  // RetargetOptions::smpl_from_bvh
};

struct RetargetOptions {
  RowMatrixX3d target_rest_joints;  // 24×3 rest joints J(β) of the target body (m), SMPL frame
  BvhJointMap joint_map;            // SMPL → BVH names; all empty = DefaultJointMap(bvh)
  double metres_per_unit = kCmuMetresPerUnit;  // BVH length unit (m per file unit)
  bool scale_to_target_legs = true;  // scale root translation by target / BVH leg length
                                     // (hip → knee → ankle) so strides and pelvis height fit
                                     // the target body; false: metres as recorded
  BvhAxes axes = BvhAxes::kAuto;     // how smpl_from_bvh is found
  Eigen::Matrix3d smpl_from_bvh = Eigen::Matrix3d::Identity();  // rotation, for kCustom

  bool Check() const;
};

// What the retargeting decided, for logs and checks.
struct RetargetInfo {
  BvhJointMap joint_map;                          // the map used
  Eigen::Matrix3d smpl_from_bvh;                  // axes used
  double translation_scale = 1.0;                 // k (leg-length ratio or 1)
  double bvh_leg_length = 0.0;                    // m (after metres_per_unit), mean of both legs
  double target_leg_length = 0.0;                 // m
  std::array<Eigen::Matrix3d, kSmplNumJoints> rest_alignment;  // A_s, SMPL world frame
};

// Retargets every frame. The motion's fps is 1 / frame_time and its source the BVH path.
// Throws InputError(bvh.path, ...) when a mapped name is not in the file, or the map cannot
// drive SMPL (pelvis unmapped; legs unmapped while scale_to_target_legs).
Motion RetargetBvh(const BvhMotion& bvh, const RetargetOptions& options,
                   RetargetInfo* info = nullptr);

// A bone of the retargeted skeleton and the BVH joints it corresponds to (the pairs of step 3
// of the header comment, for every SMPL joint with a mapped descendant): SMPL joints
// smpl_from → smpl_to, BVH joints bvh_from → bvh_to.
struct RetargetBone {
  int smpl_from, smpl_to;
  int bvh_from, bvh_to;
};
std::vector<RetargetBone> RetargetBones(const BvhMotion& bvh, const BvhJointMap& map);

}  // namespace vipcap
