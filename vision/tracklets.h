// 2D detection tracklets: per-frame person detections linked frame to frame (docs/association.md).
//
// Input: detections[f][p] is person p of frame f, a K × 3 matrix of keypoints (x px, y px,
// confidence), already mapped to SMPL-joint order by the caller (K = kSmplNumJoints; the layer
// above, datasets/formats/openpose.h, has the OpenPose → SMPL table). Confidence ≤ min_confidence means
// "missing" (OpenPose writes 0 there); a detection with fewer than min_keypoints usable keypoints
// is ignored (belongs to no tracklet).
//
// Linking, frame by frame: the active tracklets (last seen at most max_gap_frames + 1 frames ago)
// are matched to the frame's detections by a Hungarian assignment (vision/hungarian.h) on the
// keypoint distance (confidence-weighted mean Euclidean distance over the keypoints usable in
// both, px), gated at max_distance_px × (1 + frames skipped). A match is *ambiguous* when a
// competing gated candidate — another detection for the same tracklet, or another tracklet for
// the same detection — lies within ambiguity_ratio × the matched distance (+ ambiguity_margin_px);
// then the tracklet is ended and the detection starts a new one: tracklets are meant to be
// short and pure (one person each), and the association over the whole sequence
// (vision/association.h) joins them. Unmatched detections start new tracklets.
#pragma once

#include <Eigen/Core>
#include <string>
#include <vector>

namespace vipcap {

// One detection: K × 3 rows (x px, y px, confidence), K in SMPL-joint order.
using DetectionKeypoints = Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>;
// detections[frame][person].
using DetectionSequence = std::vector<std::vector<DetectionKeypoints>>;

struct TrackletOptions {
  double min_confidence = 0.0;    // a keypoint is usable when its confidence is > this
  int min_keypoints = 3;          // detections with fewer usable keypoints are ignored
  int min_common_keypoints = 3;   // pairs sharing fewer usable keypoints are not linked
  double max_distance_px = 40.0;  // gate on the mean keypoint distance for consecutive frames, px
  int max_gap_frames = 2;         // a tracklet may skip up to this many frames (0 = none)
  double ambiguity_ratio = 1.5;   // competitor within ratio × matched distance (+ margin) splits
  double ambiguity_margin_px = 2.0;  // absolute slack added to the ambiguity test, px
  bool Check() const;
};

struct Tracklet {
  std::vector<int> frames;      // increasing frame indices
  std::vector<int> detections;  // detections[i] = index into detections[frames[i]]
  int first_frame() const { return frames.front(); }
  int last_frame() const { return frames.back(); }
  int size() const { return static_cast<int>(frames.size()); }
};

struct TrackletSummary {
  int num_frames = 0;
  int num_detections = 0;          // detections used (enough usable keypoints)
  int num_ignored_detections = 0;  // too few usable keypoints
  int num_tracklets = 0;
  int num_links = 0;             // frame-to-frame links made
  int num_ambiguity_splits = 0;  // links refused as ambiguous
  std::string BriefReport() const;
};

// Confidence-weighted mean distance (px) between the keypoints usable in both a and b (weight
// min(c_a, c_b)); +infinity when fewer than min_common_keypoints are shared. a and b must have
// the same number of rows.
double KeypointDistance(const DetectionKeypoints& a, const DetectionKeypoints& b,
                        const TrackletOptions& options);

// Tracklets ordered by first frame (then by detection index). Every used detection is in exactly
// one tracklet. All detections must have the same number of rows (checked).
std::vector<Tracklet> BuildTracklets(const DetectionSequence& detections,
                                     const TrackletOptions& options = {},
                                     TrackletSummary* summary = nullptr);

// tracklet_of[f][p]: the tracklet holding detection p of frame f, or -1 (ignored detection).
std::vector<std::vector<int>> TrackletOfDetection(const DetectionSequence& detections,
                                                  const std::vector<Tracklet>& tracklets);

}  // namespace vipcap
