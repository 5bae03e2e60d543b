// A keypoint model, not keypoint = joint (issue 17): each detector keypoint associated with SMPL
// joint j is the point c_j + Rw_j · o_j, with o_j a constant offset in joint j's frame per person
// (a detector's hips sit lower and wider than SMPL's hip joints, its neck in front of SMPL's).
// Estimated from the capture itself after a first fusion solve: per person and joint, the offset
// that best explains the 2D residuals of the solved bodies over every frame with that keypoint
// (Gauss–Newton on the reprojection residual in o_j, Huber-weighted, with a Gaussian prior
// around 0 of std prior_sigma_m); the fusion then solves again with the offsets in its
// reprojection terms (FusionPerson::keypoint_offsets). The offsets absorb what the first solve's
// joints get wrong too: the prior and the minimum evidence keep them from explaining noise.
#pragma once

#include <Eigen/Core>
#include <string>
#include <vector>

#include "fusion/fusion.h"
#include "fusion/shape_fit.h"  // ShapeFitCamera: the solved camera

namespace vipcap {

struct KeypointOffsetOptions {
  double prior_sigma_m = 0.05;           // std of each offset component around 0 (m), > 0
  double reprojection_sigma_px = 4.0;    // detection noise at confidence 1 (px), > 0
  double huber_px = 8.0;                 // residuals beyond are down-weighted (px), > 0
  double min_keypoint_confidence = 0.2;  // keypoints below are not used, in [0, 1)
  int min_observations = 30;             // fewer frames with the keypoint: offset 0, ≥ 1
  int iterations = 3;                    // Gauss–Newton steps, ≥ 1
  double max_offset_m = 0.15;            // longer estimates are shortened to this (m), > 0
  // The joints whose keypoints get an offset: where detectors and SMPL disagree by construction
  // (hips, neck, shoulders, ankles). Elsewhere an offset would only absorb the first solve's pose
  // error (on the foreign crouch, estimating all 16 detected joints gave wrists 8 cm "offsets"
  // and 87.7 mm against 81.1 mm without).
  std::vector<int> joints = {1, 2, 7, 8, 12, 16, 17};
  bool Check(std::string* problem = nullptr) const;
};

struct KeypointOffsetResult {
  std::vector<Eigen::Vector3d> offsets;  // per joint (kAlignmentJoints), in the joint's frame (m)
  std::vector<int> observations;         // per joint: frames used (0 = not estimated)
  std::string BriefReport() const;       // the largest offsets, in cm
};

// One person: its solved state, the video frames' state frames and keypoints (FusionPerson's),
// the solved camera.
KeypointOffsetResult EstimateKeypointOffsets(const BodySetup& setup, const BodySequence& state,
                                             const std::vector<int>& state_frame,
                                             const std::vector<JointMatrix24>& keypoints,
                                             const ShapeFitCamera& camera,
                                             const KeypointOffsetOptions& options);

}  // namespace vipcap
