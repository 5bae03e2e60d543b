// An 8-bit grey image without OpenCV, for passing frames across layers that must not include
// OpenCV (pipeline/, apps/). Pixel (x, y) — OpenCV's convention, (0, 0) the centre of the
// top-left pixel — is pixels[y · width + x].
#pragma once

#include <cstdint>
#include <vector>

namespace vipcap {

struct GrayImage {
  int width = 0;                // px
  int height = 0;               // px
  std::vector<uint8_t> pixels;  // row-major, width · height values, no padding

  bool empty() const { return width <= 0 || height <= 0; }
  uint8_t at(int x, int y) const { return pixels[static_cast<size_t>(y) * width + x]; }
};

}  // namespace vipcap
