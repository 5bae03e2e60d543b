// Evaluation of one result against a reference result (both in the result format of
// datasets/formats/result.h), following the 3DPW protocol of datasets/eval/evaluation.h:
//  * joints and global joint rotations come from each result's SMPL parameters (poses, trans,
//    betas) evaluated with its body model, at the video frames;
//  * each result is moved into its own camera frame with its cam_poses (3DPW compares in the
//    camera frame), unless options.frame = kWorld;
//  * a frame counts iff the reference's campose_valid and 2D pose say so (Pw3dValidFrames), and
//    the prediction's vipcap_frame_valid (when present) is set;
//  * persons are matched by index; the held-out validation sites are the body model's four
//    validation landmarks (docs/evaluation.md).
#pragma once

#include <string>
#include <vector>

#include "body/body_model.h"
#include "datasets/eval/evaluation.h"
#include "datasets/formats/result.h"

namespace vipcap {

enum class EvaluationFrame {
  kCamera,  // each result in its own camera frame (3DPW)
  kWorld,   // both in their world frames as stored
};

struct ResultEvaluationOptions {
  EvaluationFrame frame = EvaluationFrame::kCamera;  // where poses are compared
  EvaluationOptions metrics;                          // thresholds, joints, fps (set from data)
  bool Check() const { return metrics.Check(); }
};

// Throws InputError (naming the files) when the two results do not describe the same take:
// different person counts or video frame counts. The models are per person (3DPW evaluates
// each person with the SMPL model of their gender); see the overload for one model each.
EvaluationReport EvaluateResult(const Result& prediction, const std::string& prediction_path,
                                const std::vector<const BodyModel*>& prediction_models,
                                const Result& reference, const std::string& reference_path,
                                const std::vector<const BodyModel*>& reference_models,
                                const ResultEvaluationOptions& options = {});
// One model for every person of each result.
EvaluationReport EvaluateResult(const Result& prediction, const std::string& prediction_path,
                                const BodyModel& prediction_model, const Result& reference,
                                const std::string& reference_path,
                                const BodyModel& reference_model,
                                const ResultEvaluationOptions& options = {});

// A 3DPW challenge prediction: per person and video frame only joints and, optionally, the
// global orientations of the 9 MPJAE parts, both in the camera frame of that image, as 3DPW's
// evaluate.py reads `jointPositions` and `orientations` (it never moves predictions).
struct JointPrediction {
  std::vector<PointSequence> joints;           // P × N × (24 × 3): joint_in_camera (m)
  std::vector<RotationSequence> orientations;  // P × N × 9: camera_from_part, parts in
                                               // Pw3dOrientationJoints() order; empty = none
  int num_persons() const { return static_cast<int>(joints.size()); }
  int num_frames() const { return joints.empty() ? 0 : static_cast<int>(joints[0].size()); }
};

// Evaluates a JointPrediction against a reference result the way 3DPW's evaluate.py does: the
// reference's SMPL joints and rotations in its camera frames, its frame mask, the prediction
// compared as given. MPJPE, PA-MPJPE, PCK, AUC, the SIP joint error, positions and jitter come
// from the joints; (PA-)MPJAE and the SIP-joint angular error (hips and shoulders are among the
// 9 parts) from the orientations when given. What needs the other 15 orientations, the mesh or
// a camera (segment angular error over all joints, validation sensors, camera ATE) is NaN.
// options.frame must be kCamera; options.metrics.orientation_joints must be among the 9 parts.
// InputError (naming both files) when persons or frames differ.
EvaluationReport EvaluateJointPrediction(const JointPrediction& prediction,
                                         const std::string& prediction_path,
                                         const Result& reference,
                                         const std::string& reference_path,
                                         const std::vector<const BodyModel*>& reference_models,
                                         const ResultEvaluationOptions& options = {});

}  // namespace vipcap
