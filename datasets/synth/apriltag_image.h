// AprilTags as images, with libapriltag's own codes and layout (libapriltag 3.3).
//
// Geometry, in modules (bit cells) of the family's layout (apriltag_family_t):
//   total_width       the full tag, every module that belongs to it (for the classic families
//                     tag36h11, tag25h9, tag16h5 this includes a one-module white ring outside
//                     the black border; for the "reversed border" families tagStandard*,
//                     tagCircle*, tagCustom* it includes the data bits outside the border);
//   width_at_border   the square whose corners libapriltag's detector returns (its homography
//                     maps tag coordinates (±1, ±1) to them). For the classic families that is
//                     the *outer edge of the black border*; for the reversed-border families it
//                     is the edge between the black ring and the white ring inside it. Both are
//                     what libapriltag calls the tag size and what datasets/formats/board.h's tag_size_m
//                     measures: module = tag_size_m / width_at_border.
// The square sits centred in the tag: border_offset = (total_width − width_at_border) / 2
// modules from the tag's left/top edge.
//
// Image convention (OpenCV's: (0, 0) is the centre of the top-left pixel): AprilTagImage() has
// total_width · pixels_per_bit pixels on a side, module (mx, my) covering pixels
// [mx·ppb, (mx+1)·ppb) × [my·ppb, (my+1)·ppb). The detected corners therefore lie at pixel
// coordinates a − 0.5 and b − 0.5 with a = border_offset·ppb and b = (border_offset +
// width_at_border)·ppb, in libapriltag's order (datasets/formats/board.h): p[0] = (a, b) bottom-left,
// p[1] = (b, b) bottom-right, p[2] = (b, a) top-right, p[3] = (a, a) top-left (each − 0.5).
// Shown upright (row 0 at the top) the image is the tag as printed, seen from the front.
//
// Pixel convention of libapriltag's *detector* (measured, tests/datasets/synth/render_test.cc):
// apriltag_detection_t::p puts pixel centres at (0.5, 0.5) — subtract 0.5 to get OpenCV
// coordinates. On these ideal binary images the result then lies ~0.125 px inside the true
// corner (AprilRobotics/apriltag#334); on rendered (anti-aliased) views within ~0.1–0.2 px.
#pragma once

#include <array>
#include <memory>
#include <opencv2/core.hpp>
#include <string>

#include "vision/apriltag_family.h"

namespace vipcap {

// Families: vision/apriltag_family.h (KnownAprilTagFamilies, MakeAprilTagFamily).

struct AprilTagLayout {
  int total_width = 0;           // modules, the whole tag image
  int width_at_border = 0;       // modules, the detected square (= tag_size_m)
  bool reversed_border = false;  // data bits outside the detected square (tagStandard* etc.)
  int num_codes = 0;             // valid ids are 0 … num_codes − 1
  int border_offset() const { return (total_width - width_at_border) / 2; }  // modules
};
// Throws Error for an unknown family.
AprilTagLayout GetAprilTagLayout(const std::string& family);

// The tag `id` of `family` (see the geometry above): CV_8UC1, values 0 (black) and 255 (white),
// total_width · pixels_per_bit pixels square. Rendered by libapriltag's own apriltag_to_image
// and enlarged with nearest-neighbour sampling, so the codes and bit layout are exactly the
// library's. Throws Error for an unknown family, an id outside [0, num_codes) or
// pixels_per_bit < 1.
cv::Mat AprilTagImage(const std::string& family, int id, int pixels_per_bit);

// The four detected-corner positions of AprilTagImage(family, id, pixels_per_bit) in pixels
// (OpenCV's convention), libapriltag's order p[0..3] (see above).
std::array<cv::Point2d, 4> AprilTagImageCorners(const std::string& family, int pixels_per_bit);

}  // namespace vipcap
