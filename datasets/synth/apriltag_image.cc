#include "datasets/synth/apriltag_image.h"

#include <apriltag/apriltag.h>

#include <cstring>
#include <opencv2/imgproc.hpp>

#include "core/error.h"

namespace vipcap {
AprilTagLayout GetAprilTagLayout(const std::string& family) {
  AprilTagFamilyPtr fam = MakeAprilTagFamily(family);
  AprilTagLayout layout;
  layout.total_width = fam->total_width;
  layout.width_at_border = fam->width_at_border;
  layout.reversed_border = fam->reversed_border;
  layout.num_codes = static_cast<int>(fam->ncodes);
  return layout;
}

cv::Mat AprilTagImage(const std::string& family, int id, int pixels_per_bit) {
  AprilTagFamilyPtr fam = MakeAprilTagFamily(family);
  if (id < 0 || id >= static_cast<int>(fam->ncodes)) {
    throw Error(StrCat("AprilTag id ", id, " outside [0, ", fam->ncodes, ") of family ", family));
  }
  if (pixels_per_bit < 1) throw Error(StrCat("pixels_per_bit must be >= 1, got ", pixels_per_bit));
  // As libapriltag's apriltag_to_image draws it: black everywhere, a one-module white ring
  // of width width_at_border (+ 2 for the classic families, i.e. the quiet ring outside the
  // black border), then the code's 1-bits white at (bit_x, bit_y) + border offset.
  const int total = fam->total_width;
  const int white_width = fam->width_at_border + (fam->reversed_border ? 0 : 2);
  const int white_start = (total - white_width) / 2;
  const int border_start = (total - fam->width_at_border) / 2;
  cv::Mat modules(total, total, CV_8UC1, cv::Scalar(0));
  for (int i = 0; i < white_width; ++i) {
    modules.at<uint8_t>(white_start, white_start + i) = 255;
    modules.at<uint8_t>(white_start + white_width - 1, white_start + i) = 255;
    modules.at<uint8_t>(white_start + i, white_start) = 255;
    modules.at<uint8_t>(white_start + i, white_start + white_width - 1) = 255;
  }
  const uint64_t code = fam->codes[id];
  for (uint32_t i = 0; i < fam->nbits; ++i) {
    if ((code >> (fam->nbits - i - 1)) & 1u) {
      // bit_x/bit_y are signed offsets stored as uint32 (negative outside the border).
      const int x = static_cast<int>(static_cast<int32_t>(fam->bit_x[i])) + border_start;
      const int y = static_cast<int>(static_cast<int32_t>(fam->bit_y[i])) + border_start;
      VIPCAP_CHECK(x >= 0 && x < total && y >= 0 && y < total, "bit ", i, " of ", family,
                   " outside the tag");
      modules.at<uint8_t>(y, x) = 255;
    }
  }
  cv::Mat image;
  cv::resize(modules, image, cv::Size(), pixels_per_bit, pixels_per_bit, cv::INTER_NEAREST);
  return image;
}

std::array<cv::Point2d, 4> AprilTagImageCorners(const std::string& family, int pixels_per_bit) {
  const AprilTagLayout layout = GetAprilTagLayout(family);
  const double a = layout.border_offset() * pixels_per_bit - 0.5;
  const double b = (layout.border_offset() + layout.width_at_border) * pixels_per_bit - 0.5;
  return {cv::Point2d(a, b), cv::Point2d(b, b), cv::Point2d(b, a), cv::Point2d(a, a)};
}

}  // namespace vipcap
