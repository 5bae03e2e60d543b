// AprilTag detection with libapriltag (AprilRobotics, 3.x) on a grayscale cv::Mat.
//
// Pixel convention. vipcap uses OpenCV's: (0, 0) is the *centre* of the top-left pixel.
// libapriltag's coordinates put (0, 0) at the top-left pixel's *corner* (pixel centres at
// (0.5, 0.5)), so every coordinate it returns is 0.5 px too large in OpenCV's convention. This
// detector subtracts 0.5 px from every corner and centre it reports. Evidence: on frames rendered
// by datasets/synth/render.h, raw libapriltag corners are +0.48, +0.47 px (mean) from the exact
// projections in OpenCV's convention, 0.2 px after the shift (docs/synthesis.md, "A libapriltag
// pixel convention to know"); on synthetic tags with exactly known edges, at decimate 1 without
// edge refinement, the shifted corners are exact to < 0.01 px
// (tests/vision/apriltag_detector_test.cc). Edge refinement (default on) itself moves corners by
// up to ~0.21 px on such perfectly sharp edges; decimate 2 without refinement quantises them
// to ±0.5 px.
//
// Corner order is libapriltag's (datasets/formats/board.h explains it): corners[i] is the homography
// image of the ideal tag corner i = (−1, +1), (+1, +1), (+1, −1), (−1, −1), i.e. for an upright
// tag seen from the front bottom-left, bottom-right, top-right, top-left — the order in which a
// board file lists each tag's 3D corners, so detection corner i ↔ board corner i.
#pragma once

#include <Eigen/Core>
#include <array>
#include <memory>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "core/gray_image.h"

namespace vipcap {

struct AprilTagDetectorOptions {
  std::string family = "tag36h11";  // libapriltag family (KnownAprilTagFamilies(), vision/apriltag_family.h)
  // quad_decimate: quads found at 1/decimate resolution, ≥ 1; 0 = auto: 1 when the image's
  // shorter side is < 480 px (320×240: decimating loses small tags or their planar pose), else 2.
  double decimate = 0.0;
  double sigma = 0.0;               // quad_sigma: Gaussian blur before segmentation (px), ≥ 0
  bool refine = true;               // refine_edges: snap quad edges to strong gradients
  double decode_sharpening = 0.25;  // sharpening of the decoded payload image, ≥ 0
  int max_hamming = 2;              // bit errors corrected when decoding, 0–2 (3+: huge tables)
  int threads = 1;                  // libapriltag worker threads, ≥ 1
  // On failure returns false and says which field.
  bool Check(std::string* problem = nullptr) const;
  // The quad_decimate used for an image of that size.
  double DecimateFor(int width, int height) const;
};

struct AprilTagDetection {
  int id = 0;                    // tag id in the family
  int hamming = 0;               // bits corrected to decode it
  double decision_margin = 0.0;  // libapriltag's decoding margin (higher = more confident)
  // px, OpenCV convention (0.5 px already subtracted), libapriltag corner order.
  std::array<Eigen::Vector2d, 4> corners_in_image;
  Eigen::Vector2d center_in_image = Eigen::Vector2d::Zero();  // px, OpenCV convention
};

// Owns a libapriltag detector and family. Not thread-safe (libapriltag keeps per-frame state in
// the detector): use one instance per thread. Movable, not copyable.
class AprilTagDetector {
 public:
  // Throws Error if !options.Check().
  explicit AprilTagDetector(const AprilTagDetectorOptions& options = AprilTagDetectorOptions());
  ~AprilTagDetector();
  AprilTagDetector(AprilTagDetector&&) noexcept;
  AprilTagDetector& operator=(AprilTagDetector&&) noexcept;
  AprilTagDetector(const AprilTagDetector&) = delete;
  AprilTagDetector& operator=(const AprilTagDetector&) = delete;

  const AprilTagDetectorOptions& options() const;

  // Detections in `gray` (CV_8UC1, any step; Error otherwise), sorted by id, then by the first
  // corner (x, then y) so the order is deterministic. An empty image gives no detections.
  std::vector<AprilTagDetection> Detect(const cv::Mat& gray);
  // The same on an OpenCV-free grey image (core/gray_image.h; no copy). Error if its pixel
  // count is not width · height.
  std::vector<AprilTagDetection> Detect(const GrayImage& gray);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace vipcap
