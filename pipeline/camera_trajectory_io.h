// The camera trajectory file the vision stage writes and the fusion reads:
// `camera_trajectory.json` (docs/camera-trajectory.md, "Trajectory file").
//
//   { "format": "vipcap-camera-trajectory", "version": 1,
//     "method": "apriltag" | "colmap" | "reference",
//     "metric": true,                   // false: COLMAP up to an unknown Sim(3)
//     "image_width": W, "image_height": H,
//     "camera_matrix": [9 row-major], "distortion_coefficients": [k1, k2, p1, p2, k3],
//     "frames": [ {"frame": f, "valid": true, "cam_from_world": [16 row-major],
//                  "rms_px": r, "num_tags": n}, ... ] }   // one entry per video frame
// cam_from_world is OpenCV's camera frame (x right, y down, z forward) from F^G; invalid
// frames carry the identity and valid = false (never a guessed pose).
#pragma once

#include <Eigen/Core>
#include <string>
#include <vector>

#include "vision/camera_smoothing.h"

namespace vipcap {

struct CameraTrajectoryFile {
  std::string method;                       // "apriltag", "colmap", "reference"
  bool metric = true;                       // false: up to an unknown similarity
  // The world's +y points up (against gravity): a board with "up" (its trajectory turned so), the
  // reference, or a given trajectory that says so. Its heading about gravity is arbitrary.
  bool gravity_aligned = false;
  int image_width = 0, image_height = 0;
  Eigen::Matrix3d camera_matrix = Eigen::Matrix3d::Identity();
  Eigen::VectorXd distortion = Eigen::VectorXd::Zero(5);
  std::vector<Eigen::Matrix4d> cam_from_world;  // per video frame
  std::vector<bool> valid;                      // per video frame
  std::vector<double> rms_px;                   // per video frame (NaN if unknown)
  std::vector<int> num_tags;                    // per video frame (0 if not AprilTag)
  int num_frames() const { return static_cast<int>(cam_from_world.size()); }
  int num_valid() const;
  bool Check(std::string* problem = nullptr) const;
};

// FillInvalidCameraPoses: vision/camera_smoothing.h.

// InputError naming the file and key on malformed input; writing is atomic.
CameraTrajectoryFile ReadCameraTrajectory(const std::string& path);
void WriteCameraTrajectory(const std::string& path, const CameraTrajectoryFile& trajectory);

}  // namespace vipcap
