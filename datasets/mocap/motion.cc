#include "datasets/mocap/motion.h"

#include "body/lbs.h"

#include <algorithm>
#include <array>
#include <cmath>

#include "core/error.h"
#include "core/rotation.h"

namespace vipcap {

double Motion::duration() const {
  if (num_frames() < 2 || !(fps > 0.0)) return 0.0;
  return (num_frames() - 1) / fps;
}

bool Motion::Check(std::string* problem) const {
  auto fail = [&](std::string what) {
    if (problem != nullptr) *problem = std::move(what);
    return false;
  };
  if (!std::isfinite(fps) || fps <= 0.0) return fail(StrCat("fps must be > 0, got ", fps));
  if (trans.rows() != poses.rows()) {
    return fail(StrCat("poses has ", poses.rows(), " frames but trans has ", trans.rows()));
  }
  for (int i = 0; i < num_frames(); ++i) {
    if (!poses.row(i).allFinite()) return fail(StrCat("poses: non-finite value at frame ", i));
    if (!trans.row(i).allFinite()) return fail(StrCat("trans: non-finite value at frame ", i));
  }
  if (!betas.allFinite()) return fail("betas: non-finite value");
  return true;
}

namespace {

void CheckMotion(const Motion& motion, const char* what) {
  std::string problem;
  VIPCAP_CHECK(motion.Check(&problem), what, ": invalid motion '", motion.source, "': ", problem);
}

Motion EmptyLike(const Motion& motion, int frames, double fps) {
  Motion out;
  out.fps = fps;
  out.poses.resize(frames, kSmplNumPoseParams);
  out.trans.resize(frames, 3);
  out.betas = motion.betas;
  out.gender = motion.gender;
  out.source = motion.source;
  return out;
}

}  // namespace

Motion ResampleMotion(const Motion& motion, double target_fps) {
  CheckMotion(motion, "ResampleMotion");
  VIPCAP_CHECK(std::isfinite(target_fps) && target_fps > 0.0, "target fps must be > 0, got ",
               target_fps);
  const int n = motion.num_frames();
  if (n == 0) return EmptyLike(motion, 0, target_fps);
  // Output frame k at t = k / target_fps for t ≤ duration. A relative tolerance keeps the last
  // frame when duration · target_fps is an integer up to rounding (e.g. 120 → 30 Hz).
  const double last = motion.duration() * target_fps;
  const int frames = static_cast<int>(std::floor(last + 1e-9 * std::max(1.0, last))) + 1;
  Motion out = EmptyLike(motion, frames, target_fps);

  // Quaternions of every input frame and joint, computed once.
  std::vector<Eigen::Quaterniond> quats(static_cast<size_t>(n) * kSmplNumJoints);
  for (int i = 0; i < n; ++i) {
    for (int j = 0; j < kSmplNumJoints; ++j) {
      quats[i * kSmplNumJoints + j] =
          AxisAngleToQuaternion(Eigen::Vector3d(motion.poses.block<1, 3>(i, 3 * j).transpose()));
    }
  }
  for (int k = 0; k < frames; ++k) {
    // Position in input frames; the exact ratio avoids drift of accumulated time steps.
    const double s = std::min(static_cast<double>(n - 1), k * motion.fps / target_fps);
    int i0 = static_cast<int>(std::floor(s));
    if (i0 >= n - 1) i0 = std::max(0, n - 2);
    const int i1 = std::min(i0 + 1, n - 1);
    const double a = (i1 == i0) ? 0.0 : s - i0;
    for (int j = 0; j < kSmplNumJoints; ++j) {
      const Eigen::Quaterniond q =
          Slerp(quats[i0 * kSmplNumJoints + j], quats[i1 * kSmplNumJoints + j], a);
      out.poses.block<1, 3>(k, 3 * j) = QuaternionToAxisAngle(q).transpose();
    }
    out.trans.row(k) = (1.0 - a) * motion.trans.row(i0) + a * motion.trans.row(i1);
  }
  return out;
}

Motion SliceMotion(const Motion& motion, int begin, int end) {
  VIPCAP_CHECK(0 <= begin && begin < end && end <= motion.num_frames(), "slice [", begin, ", ",
               end, ") out of range for a motion of ", motion.num_frames(), " frames");
  VIPCAP_CHECK(motion.trans.rows() == motion.poses.rows(), "poses and trans differ in length");
  Motion out = EmptyLike(motion, end - begin, motion.fps);
  out.poses = motion.poses.middleRows(begin, end - begin);
  out.trans = motion.trans.middleRows(begin, end - begin);
  return out;
}

Motion RotateMotionWorld(const Motion& motion, const Eigen::Matrix3d& new_world_from_old_world,
                         const Eigen::Vector3d& pelvis_rest_joint) {
  const Eigen::Matrix3d& r = new_world_from_old_world;
  VIPCAP_CHECK(r.allFinite() && (r * r.transpose() - Eigen::Matrix3d::Identity()).norm() < 1e-9 &&
                   r.determinant() > 0.0,
               "new_world_from_old_world is not a rotation:\n", r);
  VIPCAP_CHECK(pelvis_rest_joint.allFinite(), "pelvis rest joint must be finite");
  VIPCAP_CHECK(motion.trans.rows() == motion.poses.rows(), "poses and trans differ in length");
  Motion out = motion;
  for (int i = 0; i < motion.num_frames(); ++i) {
    const Eigen::Matrix3d world_from_pelvis =
        ExpSO3(Eigen::Vector3d(motion.poses.block<1, 3>(i, 0).transpose()));
    out.poses.block<1, 3>(i, 0) = LogSO3(Eigen::Matrix3d(r * world_from_pelvis)).transpose();
    const Eigen::Vector3d t = motion.trans.row(i).transpose();
    out.trans.row(i) = (r * (t + pelvis_rest_joint) - pelvis_rest_joint).transpose();
  }
  return out;
}

SkeletonPose PoseSkeleton(const RowMatrixX3d& rest_joints, const double* pose72,
                          const Eigen::Vector3d& trans) {
  VIPCAP_CHECK(rest_joints.rows() == kSmplNumJoints, "rest joints must be 24×3, got ",
               rest_joints.rows(), " rows");
  static const std::vector<int> parents(SmplParents().begin(), SmplParents().end());
  std::vector<RigidTransform<double>> world(kSmplNumJoints);
  WorldFromJoints(parents, pose72, rest_joints.data(), trans.data(), world.data());
  SkeletonPose out;
  out.joint_in_world.resize(kSmplNumJoints, 3);
  for (int j = 0; j < kSmplNumJoints; ++j) {
    out.world_from_joint.push_back(world[j].rotation);
    out.joint_in_world.row(j) = world[j].translation.transpose();
  }
  return out;
}

SkeletonPose PoseSkeleton(const RowMatrixX3d& rest_joints, const Motion& motion, int frame) {
  VIPCAP_CHECK(frame >= 0 && frame < motion.num_frames() && motion.trans.rows() > frame,
               "frame ", frame, " out of range (", motion.num_frames(), " frames)");
  return PoseSkeleton(rest_joints, motion.poses.row(frame).data(),
                      Eigen::Vector3d(motion.trans.row(frame).transpose()));
}

}  // namespace vipcap
