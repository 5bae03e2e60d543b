#include "fusion/keypoint_offsets.h"

#include <algorithm>
#include <cmath>

#include "core/error.h"
#include "inertial/body_kinematics.h"

namespace vipcap {

bool KeypointOffsetOptions::Check(std::string* problem) const {
  auto fail = [&](const std::string& what) {
    if (problem) *problem = what;
    return false;
  };
  if (!(prior_sigma_m > 0.0)) return fail("prior_sigma_m must be > 0");
  if (!(reprojection_sigma_px > 0.0)) return fail("reprojection_sigma_px must be > 0");
  if (!(huber_px > 0.0)) return fail("huber_px must be > 0");
  if (!(min_keypoint_confidence >= 0.0 && min_keypoint_confidence < 1.0)) {
    return fail("min_keypoint_confidence must be in [0, 1)");
  }
  if (min_observations < 1) return fail("min_observations must be >= 1");
  if (iterations < 1) return fail("iterations must be >= 1");
  if (!(max_offset_m > 0.0)) return fail("max_offset_m must be > 0");
  for (int j : joints) {
    if (j < 0 || j >= kAlignmentJoints) return fail(StrCat("joints: ", j, " is no joint"));
  }
  return true;
}

std::string KeypointOffsetResult::BriefReport() const {
  std::vector<std::pair<double, int>> by_length;
  int estimated = 0;
  for (size_t j = 0; j < offsets.size(); ++j) {
    if (observations[j] == 0) continue;
    ++estimated;
    by_length.push_back({offsets[j].norm(), static_cast<int>(j)});
  }
  std::sort(by_length.rbegin(), by_length.rend());
  std::string s = StrCat("keypoint offsets for ", estimated, " joints");
  for (size_t i = 0; i < by_length.size() && i < 3; ++i) {
    s += StrCat(i == 0 ? ": " : ", ", SmplJointNames()[by_length[i].second], " ",
                std::round(1000.0 * by_length[i].first) / 10.0, " cm");
  }
  return s;
}

namespace {

// One observation of joint j's keypoint: the solved joint, its rotation, the camera, the pixel.
struct OffsetObservation {
  Eigen::Vector3d joint;       // c_j in F^G (m)
  Eigen::Matrix3d rotation;    // Rw_j
  Eigen::Matrix4d cam_from_world;
  Eigen::Vector2d pixel;
  double confidence;
};

// One Gauss–Newton step on o (prior around 0 included); false if nothing was in front of the camera.
bool OffsetStep(const std::vector<OffsetObservation>& obs, const CameraModel& camera,
                const KeypointOffsetOptions& o, Eigen::Vector3d* offset) {
  const double w_prior = 1.0 / (o.prior_sigma_m * o.prior_sigma_m);
  Eigen::Matrix3d A = w_prior * Eigen::Matrix3d::Identity();
  Eigen::Vector3d b = -w_prior * *offset;
  int used = 0;
  for (const OffsetObservation& ob : obs) {
    const Eigen::Matrix3d R = ob.cam_from_world.topLeftCorner<3, 3>();
    const Eigen::Vector3d x = R * (ob.joint + ob.rotation * *offset) + ob.cam_from_world.topRightCorner<3, 1>();
    if (!(x.z() > 0.1)) continue;
    const Eigen::Vector2d r = ob.pixel - camera.Project(x);
    // ∂π/∂x by central differences (the distortion model is smooth at this scale).
    Eigen::Matrix<double, 2, 3> Jp;
    for (int a = 0; a < 3; ++a) {
      Eigen::Vector3d h = Eigen::Vector3d::Zero();
      h[a] = 1e-6 * std::max(1.0, x.z());
      Jp.col(a) = (camera.Project(Eigen::Vector3d(x + h)) - camera.Project(Eigen::Vector3d(x - h))) / (2.0 * h[a]);
    }
    const Eigen::Matrix<double, 2, 3> J = Jp * R * ob.rotation;
    const double norm = r.norm();
    const double huber = norm > o.huber_px ? o.huber_px / norm : 1.0;
    const double w = ob.confidence * huber / (o.reprojection_sigma_px * o.reprojection_sigma_px);
    A += w * J.transpose() * J;
    b += w * J.transpose() * r;
    ++used;
  }
  if (used == 0) return false;
  *offset += A.ldlt().solve(b);
  return true;
}

}  // namespace

KeypointOffsetResult EstimateKeypointOffsets(const BodySetup& setup, const BodySequence& state,
                                             const std::vector<int>& state_frame,
                                             const std::vector<JointMatrix24>& keypoints,
                                             const ShapeFitCamera& camera,
                                             const KeypointOffsetOptions& options) {
  std::string problem;
  VIPCAP_CHECK(options.Check(&problem), "KeypointOffsetOptions: ", problem);
  const int F = static_cast<int>(keypoints.size());
  VIPCAP_CHECK(static_cast<int>(state_frame.size()) == F && static_cast<int>(camera.cam_from_traj.size()) == F &&
                   static_cast<int>(camera.valid.size()) == F,
               "EstimateKeypointOffsets: ", F, " keypoint frames, ", state_frame.size(), " state frames, ",
               camera.cam_from_traj.size(), " cameras");
  std::vector<std::vector<OffsetObservation>> obs(kAlignmentJoints);
  FrameKinematics fk;
  for (int f = 0; f < F; ++f) {
    const int t = state_frame[f];
    if (!camera.valid[f] || t < 0 || t >= state.num_frames) continue;
    if (!(keypoints[f].col(2).maxCoeff() >= options.min_keypoint_confidence)) continue;
    ComputeFrameKinematics(setup, state.pose_at(t), state.trans_at(t), false, &fk);
    const Eigen::Matrix4d cam = MetricCamFromWorld(camera.cam_from_traj[f], camera.traj_from_world);
    for (int j = 0; j < kAlignmentJoints; ++j) {
      const double conf = keypoints[f](j, 2);
      const Eigen::Vector2d px(keypoints[f](j, 0), keypoints[f](j, 1));
      if (!(conf >= options.min_keypoint_confidence) || conf <= 0.0 || !px.allFinite()) continue;
      obs[j].push_back({fk.joint_position[j], fk.world_rotation[j], cam, px, std::min(1.0, conf)});
    }
  }
  KeypointOffsetResult result;
  result.offsets.assign(kAlignmentJoints, Eigen::Vector3d::Zero());
  result.observations.assign(kAlignmentJoints, 0);
  for (int j : options.joints) {
    if (static_cast<int>(obs[j].size()) < options.min_observations) continue;
    Eigen::Vector3d o = Eigen::Vector3d::Zero();
    bool ok = true;
    for (int it = 0; it < options.iterations && ok; ++it) ok = OffsetStep(obs[j], camera.camera, options, &o);
    if (!ok || !o.allFinite()) continue;
    if (o.norm() > options.max_offset_m) o *= options.max_offset_m / o.norm();
    result.offsets[j] = o;
    result.observations[j] = static_cast<int>(obs[j].size());
  }
  return result;
}

}  // namespace vipcap
