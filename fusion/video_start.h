// The start of video-only fitting (FusionOptions::use_imu = false), the baseline the fusion is
// compared with (docs/fusion.md, "Video-only fitting"): nothing from the IMUs, only the body
// shape, the camera (in F^G: link world) and the wearer's associated detections.
//
// Per video frame with a detection: the rest pose (every joint at zero) turned about gravity by
// a heading ψ from `headings` candidates over 360°; for each ψ the pelvis position in the camera
// is linear (PelvisInCamera, fusion/camera_alignment.h) and the candidate with the smallest 2D
// RMS wins (left/right labels tell front from back). Headings are unwrapped over time and
// median-filtered over ±smooth_window_s; positions likewise; frames between detections (and the
// state frames between video frames) are interpolated linearly, the ends held. The result is a
// BodySequence: root rotation Ry(ψ), other joints 0, trans = pelvis − J_0(β).
#pragma once

#include <Eigen/Core>
#include <string>
#include <vector>

#include "fusion/camera_alignment.h"
#include "inertial/body_sequence.h"

namespace vipcap {

struct VideoStartOptions {
  int headings = 24;              // candidates over 360°, ≥ 4
  double min_confidence = 0.2;    // keypoints below are ignored, in [0, 1)
  int min_joints = 6;             // confident joints a frame needs, ≥ 3
  double smooth_window_s = 0.25;  // median half window (s), ≥ 0
  bool Check(std::string* problem = nullptr) const;
};

struct VideoStart {
  BodySequence state;        // num_state_frames
  int frames_used = 0;       // video frames that gave a heading and position
  double rms_px = 0.0;       // mean over those of the winning candidate's 2D RMS (px)
};

// state_frame / keypoints: per video frame (as FusionPerson); cam_from_world: per video frame,
// metric, F^G to the camera; valid: per video frame. A wearer with no usable frame gets the
// rest pose at the origin (frames_used = 0).
VideoStart VideoOnlyStart(const BodySetup& setup, int num_state_frames,
                          const std::vector<int>& state_frame,
                          const std::vector<JointMatrix24>& keypoints,
                          const std::vector<Eigen::Matrix4d>& cam_from_world,
                          const std::vector<bool>& valid, const Eigen::Matrix3d& camera_matrix,
                          const Eigen::Matrix<double, 5, 1>& distortion, double video_rate_hz,
                          const VideoStartOptions& options = {});

}  // namespace vipcap
