// BVH (Biovision Hierarchy) motion files: reader and forward kinematics.
//
// Format (as written by CMU's and most exporters' converters):
//   HIERARCHY
//   ROOT Hips { OFFSET x y z  CHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation
//               JOINT LeftHip { OFFSET ... CHANNELS 3 ... End Site { OFFSET ... } } ... }
//   MOTION
//   Frames: N
//   Frame Time: dt
//   N rows, one value per channel, channels in the order the joints are declared.
// Keywords are case-sensitive, as every writer emits them. Several ROOTs are allowed.
//
// Semantics (what BVH writers mean, and what this reader implements):
//  * OFFSET is the joint's position in its parent's frame at rest (file length units).
//  * Any subset of X/Y/Zposition and X/Y/Zrotation channels, in any order, on any joint.
//    Position channels add to the OFFSET: parent_from_joint translation = OFFSET + (Xp, Yp, Zp).
//  * Rotation channels are in degrees and compose intrinsically in the order listed:
//    "Zrotation Yrotation Xrotation" means parent_from_joint = Rz(z) · Ry(y) · Rx(x).
//  * The rest pose is every channel zero: the skeleton laid out by its offsets, every global
//    orientation the identity.
//  * No length unit is stored in the file; CMU's conversions use 1 unit = 1/0.45 inch (see
//    kCmuMetresPerUnit).
//
// Errors: InputError naming the file and line: "walk.bvh: line 190: frame 3 has 95 values,
// expected 96 (one per channel)".
#pragma once

#include <Eigen/Core>
#include <string>
#include <vector>

namespace vipcap {

// CMU mocap length unit: 1 unit = 1/0.45 inch = 0.0254 / 0.45 m ≈ 0.05644 m.
inline constexpr double kCmuMetresPerUnit = 0.0254 / 0.45;

enum class BvhChannel { kXposition, kYposition, kZposition, kXrotation, kYrotation, kZrotation };

// "Xrotation" etc.
const char* BvhChannelName(BvhChannel channel);

struct BvhJoint {
  std::string name;
  int parent = -1;                          // index into BvhMotion::joints, −1 for a ROOT
  Eigen::Vector3d offset = Eigen::Vector3d::Zero();  // in the parent's frame (file units)
  std::vector<BvhChannel> channels;         // in the order listed in the file
  int first_channel = 0;                    // column of channels[0] in BvhMotion::frames
  bool has_end_site = false;                // an "End Site" child (a leaf's tip)
  Eigen::Vector3d end_site = Eigen::Vector3d::Zero();  // its offset, in this joint's frame
  int line = 0;                             // line of the ROOT/JOINT keyword (1-based)
};

struct BvhMotion {
  std::string path;                         // for messages
  std::vector<BvhJoint> joints;             // declaration order: parents before children
  double frame_time = 0.0;                  // s, > 0
  // num_frames × num_channels values, file units for positions and degrees for rotations.
  Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> frames;

  int num_joints() const { return static_cast<int>(joints.size()); }
  int num_frames() const { return static_cast<int>(frames.rows()); }
  int num_channels() const;
  double fps() const { return 1.0 / frame_time; }
  // Index of the joint called `name`, or −1.
  int FindJoint(const std::string& name) const;
  // The names, in order, joined by ", " (for messages).
  std::string JointNames() const;
};

// Reads and validates a BVH file; throws InputError(path, "line ", n, ": ...") on malformed
// input (unknown keyword, missing brace, wrong number of values on a row, frame count
// mismatch, non-numeric or non-finite value, Frame Time ≤ 0).
BvhMotion ReadBvh(const std::string& path);
// Same, from text already in memory; `path` is used in messages only.
BvhMotion ParseBvh(const std::string& text, const std::string& path);

// Frame index meaning "the rest pose" (every channel zero).
inline constexpr int kBvhRestPose = -1;

// Global pose of every joint at one frame, in the BVH world and file units.
struct BvhPose {
  std::vector<Eigen::Matrix3d> world_from_joint;  // global orientation of each joint
  std::vector<Eigen::Vector3d> joint_in_world;    // global position of each joint
  std::vector<Eigen::Vector3d> end_site_in_world; // tip of each joint's End Site; NaN if none
};

// parent_from_joint rotation of `joint` from one row of channel values (nullptr = rest).
Eigen::Matrix3d BvhLocalRotation(const BvhJoint& joint, const double* row);
// parent_from_joint translation: OFFSET plus the position channels (nullptr = rest).
Eigen::Vector3d BvhLocalTranslation(const BvhJoint& joint, const double* row);

// Forward kinematics at `frame` (0 ≤ frame < num_frames, or kBvhRestPose).
BvhPose BvhForwardKinematics(const BvhMotion& bvh, int frame);

}  // namespace vipcap
