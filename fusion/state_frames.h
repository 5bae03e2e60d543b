// From values at video frames to the state frames (the IMU rate) they map to: linear in the
// state-frame index between consecutive mapped video frames, held before the first and after
// the last. Used for the fusion's translation start and the video-only start.
#pragma once

#include <vector>

namespace vipcap {

// State frame t takes (1 − weight) · value[first] + weight · value[second].
struct StateFrameBlend {
  int first = -1, second = -1;  // video frames (equal when held or exactly on a video frame)
  double weight = 0.0;          // of `second`, in [0, 1)
};

// state_frame: per video frame its state frame (−1 none); use (empty = all): which video frames
// carry a value. Video frames whose state frame does not increase are skipped. Returns
// num_state_frames blends, or an empty vector when no video frame is usable.
inline std::vector<StateFrameBlend> BlendVideoToStateFrames(const std::vector<int>& state_frame,
                                                            const std::vector<bool>& use,
                                                            int num_state_frames) {
  std::vector<std::pair<int, int>> anchors;  // (state frame, video frame), increasing
  for (int f = 0; f < static_cast<int>(state_frame.size()); ++f) {
    const int t = state_frame[f];
    if (!use.empty() && !use[f]) continue;
    if (t >= 0 && t < num_state_frames && (anchors.empty() || t > anchors.back().first)) {
      anchors.push_back({t, f});
    }
  }
  std::vector<StateFrameBlend> out;
  if (anchors.empty()) return out;
  out.resize(num_state_frames);
  size_t k = 0;
  for (int t = 0; t < num_state_frames; ++t) {
    while (k + 1 < anchors.size() && anchors[k + 1].first <= t) ++k;
    StateFrameBlend& b = out[t];
    b.first = b.second = anchors[k].second;
    if (t > anchors[k].first && k + 1 < anchors.size()) {
      b.second = anchors[k + 1].second;
      b.weight = static_cast<double>(t - anchors[k].first) / (anchors[k + 1].first - anchors[k].first);
    }
  }
  return out;
}

}  // namespace vipcap
