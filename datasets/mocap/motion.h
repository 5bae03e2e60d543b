// A motion in SMPL's parameterisation, in memory: what the mocap importers (BVH, AMASS) and the
// procedural motions produce, and what the capture synthesiser and the pose prior consume.
//
// Frames and units (docs/motion-import.md):
//  * pose: 24 joints × 3 axis-angle values (rad), the local rotation of each joint relative to
//    its parent, SMPL's joint order (body/body_model.h). Joint 0 is the root orientation,
//    world_from_pelvis.
//  * trans: root translation (m). SMPL rotates the root about the pelvis rest joint j0, so the
//    pelvis joint in the world is j0 + trans whatever the root orientation.
//  * world frame = SMPL's model frame: y up, the body faces +z at rest, x = the body's left.
//  * time of frame i is i / fps (s); the motion covers [0, (num_frames − 1) / fps].
#pragma once

#include <Eigen/Core>
#include <string>
#include <vector>

#include "body/body_model.h"

namespace vipcap {

using PoseMatrix = Eigen::Matrix<double, Eigen::Dynamic, kSmplNumPoseParams, Eigen::RowMajor>;

struct Motion {
  double fps = 0.0;         // frames per second (Hz), > 0
  PoseMatrix poses;         // N×72 axis-angle (rad), SMPL joint order
  RowMatrixX3d trans;       // N×3 root translation (m), SMPL world frame
  Eigen::VectorXd betas;    // shape coefficients the motion was captured with (may be empty)
  std::string gender;       // "male" / "female" / "neutral" when the source says so, else ""
  std::string source;       // where it came from: a path, "builtin:walk", ...

  int num_frames() const { return static_cast<int>(poses.rows()); }
  // Time of the last frame, (N − 1) / fps (s); 0 for fewer than two frames.
  double duration() const;
  // Valid: fps finite and > 0, poses and trans have the same number of rows, every value
  // finite. On failure returns false and, if `problem` is non-null, says what and where
  // ("trans: non-finite value at frame 12").
  bool Check(std::string* problem = nullptr) const;
};

// Resamples to `target_fps`: output frame k is at time k / target_fps, for every such time in
// [0, duration()] (so the output starts at frame 0 and never extrapolates). Each joint's
// rotation is slerped along the shortest arc between the two bracketing input frames (the
// output axis-angle is the principal one, angle ≤ π); translation is linear. Betas, gender and
// source are copied. Requires motion.Check() and target_fps > 0.
Motion ResampleMotion(const Motion& motion, double target_fps);

// Frames [begin, end) of the motion, 0 ≤ begin < end ≤ num_frames().
Motion SliceMotion(const Motion& motion, int begin, int end);

// Re-expresses the motion in a rotated world: new_world_from_old_world = R (about the origin).
// The root orientation becomes R · R_root and, because SMPL rotates the root about the pelvis
// rest joint j0 rather than the origin, trans' = R (trans + j0) − j0. Every point of the body
// (for this j0) then moves exactly by R. `pelvis_rest_joint` is J(β)[0] of the body model the
// motion will be evaluated with.
Motion RotateMotionWorld(const Motion& motion, const Eigen::Matrix3d& new_world_from_old_world,
                         const Eigen::Vector3d& pelvis_rest_joint);

// Forward kinematics of a bare skeleton in SMPL's tree (no body model needed): rest joint
// positions (J×3, m), the SMPL parents, one frame's pose and translation.
struct SkeletonPose {
  std::vector<Eigen::Matrix3d> world_from_joint;  // J global orientations
  RowMatrixX3d joint_in_world;                    // J×3 joint positions (m)
};
SkeletonPose PoseSkeleton(const RowMatrixX3d& rest_joints, const double* pose72,
                          const Eigen::Vector3d& trans);
// Frame `frame` of `motion`.
SkeletonPose PoseSkeleton(const RowMatrixX3d& rest_joints, const Motion& motion, int frame);

}  // namespace vipcap
