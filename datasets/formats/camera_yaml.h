// Camera intrinsics in OpenCV's FileStorage YAML, the layout OpenCV's calibration sample writes
// (docs/capture-format.md, "Camera intrinsics"):
//
//   %YAML:1.0
//   ---
//   image_width: 1920
//   image_height: 1080
//   camera_matrix: !!opencv-matrix
//      rows: 3
//      cols: 3
//      dt: d
//      data: [ fx, 0., cx, 0., fy, cy, 0., 0., 1. ]
//   distortion_coefficients: !!opencv-matrix
//      rows: 1
//      cols: 5
//      dt: d
//      data: [ k1, k2, p1, p2, k3 ]
//
// Units: pixels for fx, fy, cx, cy and the image size; the distortion coefficients are
// dimensionless, in OpenCV's order (k1, k2, p1, p2[, k3[, k4, k5, k6[, s1, s2, s3, s4[, τx,
// τy]]]]), i.e. 4, 5, 8, 12 or 14 values, 1×n or n×1. Pixel coordinates are OpenCV's: (0, 0)
// is the centre of the top-left pixel. Other keys in the file are ignored. cv::FileStorage also
// reads its XML and JSON forms of the same nodes.
#pragma once

#include <Eigen/Core>
#include <string>

namespace vipcap {

struct CameraIntrinsics {
  int image_width = 0;                                          // px, > 0
  int image_height = 0;                                         // px, > 0
  Eigen::Matrix3d camera_matrix = Eigen::Matrix3d::Identity();  // K (px); last row (0, 0, 1)
  Eigen::VectorXd distortion = Eigen::VectorXd::Zero(5);        // 4, 5, 8, 12 or 14 values

  double fx() const { return camera_matrix(0, 0); }
  double fy() const { return camera_matrix(1, 1); }
  double cx() const { return camera_matrix(0, 2); }
  double cy() const { return camera_matrix(1, 2); }
  // Sizes > 0; K finite with fx, fy > 0 and last row (0, 0, 1), K(1, 0) = 0; distortion
  // finite with an OpenCV-supported count. Skew K(0, 1) is allowed (OpenCV's calibration never
  // estimates it). On failure returns false and says which field.
  bool Check(std::string* problem = nullptr) const;
};

// InputError naming the file and the key for: a file cv::FileStorage cannot open or parse
// (OpenCV's message, with its line, is included), a missing key, a key of the wrong type (e.g.
// camera_matrix not a 3×3 matrix), a distortion count OpenCV does not support, non-finite
// values, and values Check() rejects.
CameraIntrinsics ReadCameraYaml(const std::string& path);

// Writes with cv::FileStorage (YAML, float64 matrices, exact round trip). Atomic. Throws Error
// if !intrinsics.Check().
void WriteCameraYaml(const std::string& path, const CameraIntrinsics& intrinsics);

}  // namespace vipcap
