// The camera of the fusion stage: a pinhole with OpenCV's distortion model, templated so Ceres
// Jets flow through. Plain data: the calibration arrives from calib/ or vision/ as numbers
// (fusion links no OpenCV).
//
// Projection of x_in_cam = (X, Y, Z) (m, camera frame: x right, y down, z forward), OpenCV's
// distortion model (k1, k2, p1, p2, k3) followed by the full K:
//   x = X/Z, y = Y/Z, r² = x² + y²,  radial = 1 + k1 r² + k2 r⁴ + k3 r⁶
//   x_d = x·radial + 2 p1 x y + p2 (r² + 2x²),   y_d = y·radial + p1 (r² + 2y²) + 2 p2 x y
//   (u, v) = (K00 x_d + K01 y_d + K02,  K11 y_d + K12)       (px; K's last row is (0, 0, 1))
// (K10 is taken as 0, as OpenCV's K has it; K01 is the skew.) No depth check: callers test Z.
// With zero skew this equals cv::projectPoints to rounding (checked against OpenCV 4.6 at 50
// points: 1e-13 px). cv::projectPoints ignores K01; here the skew is applied, as K · (x_d, y_d, 1)
// — the same convention as vision/board_pose.h and fusion/camera_alignment.cc's undistortion.
#pragma once

#include <Eigen/Core>

namespace vipcap {

struct CameraModel {                 // pinhole + OpenCV distortion (k1, k2, p1, p2, k3)
  Eigen::Matrix3d camera_matrix = Eigen::Matrix3d::Identity();   // K (px), skew allowed
  Eigen::Matrix<double, 5, 1> distortion = Eigen::Matrix<double, 5, 1>::Zero();  // unitless
  int width = 0, height = 0;                                     // image size (px)

  // Distorted pixel of a point in the camera frame (OpenCV's model); no depth check.
  template <typename T>
  Eigen::Matrix<T, 2, 1> Project(const Eigen::Matrix<T, 3, 1>& x_in_cam) const {
    const T x = x_in_cam[0] / x_in_cam[2];
    const T y = x_in_cam[1] / x_in_cam[2];
    const double k1 = distortion[0], k2 = distortion[1], p1 = distortion[2],
                 p2 = distortion[3], k3 = distortion[4];
    const T r2 = x * x + y * y;
    const T radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3));
    const T xy = x * y;
    const T xd = x * radial + 2.0 * p1 * xy + p2 * (r2 + 2.0 * x * x);
    const T yd = y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * xy;
    const Eigen::Matrix3d& K = camera_matrix;
    return Eigen::Matrix<T, 2, 1>(K(0, 0) * xd + K(0, 1) * yd + K(0, 2), K(1, 1) * yd + K(1, 2));
  }
};

}  // namespace vipcap
