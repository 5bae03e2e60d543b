#include "fusion/video_start.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "core/error.h"
#include "fusion/state_frames.h"
#include "inertial/body_kinematics.h"
#include "inertial/heading_drift.h"

namespace vipcap {

namespace {

constexpr double kPi = 3.14159265358979323846;

double Median(std::vector<double> v) {
  auto mid = v.begin() + v.size() / 2;
  std::nth_element(v.begin(), mid, v.end());
  return *mid;
}

}  // namespace

bool VideoStartOptions::Check(std::string* problem) const {
  auto fail = [&](const char* what) {
    if (problem) *problem = what;
    return false;
  };
  if (headings < 4) return fail("headings must be >= 4");
  if (!(min_confidence >= 0.0 && min_confidence < 1.0)) return fail("min_confidence must be in [0, 1)");
  if (min_joints < 3) return fail("min_joints must be >= 3");
  if (!(smooth_window_s >= 0.0)) return fail("smooth_window_s must be >= 0");
  return true;
}

VideoStart VideoOnlyStart(const BodySetup& setup, int num_state_frames,
                          const std::vector<int>& state_frame,
                          const std::vector<JointMatrix24>& keypoints,
                          const std::vector<Eigen::Matrix4d>& cam_from_world,
                          const std::vector<bool>& valid, const Eigen::Matrix3d& K,
                          const Eigen::Matrix<double, 5, 1>& dist, double video_rate_hz,
                          const VideoStartOptions& options) {
  std::string problem;
  VIPCAP_CHECK(options.Check(&problem), "VideoStartOptions: ", problem);
  const int N = static_cast<int>(state_frame.size());
  VIPCAP_CHECK(static_cast<int>(keypoints.size()) == N && static_cast<int>(cam_from_world.size()) == N &&
                   static_cast<int>(valid.size()) == N,
               "VideoOnlyStart: per-video-frame arrays differ in size");
  VIPCAP_CHECK(num_state_frames >= 1 && video_rate_hz > 0.0, "VideoOnlyStart: frames / rate");
  VideoStart out;
  out.state = BodySequence(num_state_frames);

  // Rest joints (zero pose, zero translation) relative to the pelvis.
  FrameKinematics fk;
  const std::vector<double> zero_pose(72, 0.0);
  const double zero_trans[3] = {0.0, 0.0, 0.0};
  ComputeFrameKinematics(setup, zero_pose.data(), zero_trans, false, &fk);
  const Eigen::Vector3d rest_pelvis = fk.joint_position[0];

  // Per video frame: the best heading and the pelvis in F^G.
  std::vector<bool> have(N, false);
  std::vector<double> heading(N, 0.0);
  std::vector<Eigen::Vector3d> pelvis(N, Eigen::Vector3d::Zero());
  double rms_sum = 0.0;
  for (int f = 0; f < N; ++f) {
    const int t = state_frame[f];
    if (!valid[f] || t < 0 || t >= num_state_frames) continue;
    if (!(keypoints[f].col(2).maxCoeff() > 0.0)) continue;
    const Eigen::Matrix3d rc = cam_from_world[f].topLeftCorner<3, 3>();
    const Eigen::Vector3d tc = cam_from_world[f].topRightCorner<3, 1>();
    double best = std::numeric_limits<double>::infinity();
    for (int h = 0; h < options.headings; ++h) {
      const double psi = 2.0 * kPi * h / options.headings;
      AlignmentObservation obs;
      obs.keypoints = keypoints[f];
      const Eigen::Matrix3d r = RotationAboutY(psi);
      for (int j = 0; j < kAlignmentJoints; ++j) {
        obs.joints_in_world.row(j) = (r * (fk.joint_position[j] - rest_pelvis)).transpose();
      }
      Eigen::Vector3d p_cam;
      double rms = 0.0;
      if (!PelvisInCamera(obs, K, dist, options.min_confidence, options.min_joints, rc, &p_cam, &rms)) {
        continue;
      }
      if (rms < best) {
        best = rms;
        heading[f] = psi;
        pelvis[f] = rc.transpose() * (p_cam - tc);
        have[f] = true;
      }
    }
    if (have[f]) {
      ++out.frames_used;
      rms_sum += best;
    }
  }
  if (out.frames_used == 0) return out;
  out.rms_px = rms_sum / out.frames_used;

  // Unwrap the headings over the frames that have one, then median filters.
  std::vector<int> used;
  for (int f = 0; f < N; ++f) if (have[f]) used.push_back(f);
  for (size_t i = 1; i < used.size(); ++i) {
    double d = heading[used[i]] - heading[used[i - 1]];
    d -= 2.0 * kPi * std::round(d / (2.0 * kPi));
    heading[used[i]] = heading[used[i - 1]] + d;
  }
  const int half = static_cast<int>(std::lround(options.smooth_window_s * video_rate_hz));
  std::vector<double> heading_s(N, 0.0);
  std::vector<Eigen::Vector3d> pelvis_s(N, Eigen::Vector3d::Zero());
  for (size_t i = 0; i < used.size(); ++i) {
    const int f = used[i];
    std::vector<double> h, c[3];
    for (size_t k = 0; k < used.size(); ++k) {
      if (std::abs(used[k] - f) > half) continue;
      h.push_back(heading[used[k]]);
      for (int a = 0; a < 3; ++a) c[a].push_back(pelvis[used[k]][a]);
    }
    heading_s[f] = Median(h);
    for (int a = 0; a < 3; ++a) pelvis_s[f][a] = Median(c[a]);
  }

  // To state frames: linear between the state frames of used video frames, ends held.
  const std::vector<StateFrameBlend> blend = BlendVideoToStateFrames(state_frame, have, num_state_frames);
  for (int t = 0; t < num_state_frames; ++t) {
    const StateFrameBlend& b = blend[t];
    double psi = (1.0 - b.weight) * heading_s[b.first] + b.weight * heading_s[b.second];
    const Eigen::Vector3d x = (1.0 - b.weight) * pelvis_s[b.first] + b.weight * pelvis_s[b.second];
    psi -= 2.0 * kPi * std::round(psi / (2.0 * kPi));  // axis-angle within (−π, π]
    out.state.joint_at(t, 0)[1] = psi;
    Eigen::Map<Eigen::Vector3d>(out.state.trans_at(t)) = x - rest_pelvis;
  }
  return out;
}

}  // namespace vipcap
