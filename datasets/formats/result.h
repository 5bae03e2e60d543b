// The result of a capture: `result.npz` with 3DPW's keys, shapes and conventions, plus vipcap's
// own keys (prefix `vipcap_`). docs/capture-format.md ("Result") is the reference; the table
// there lists every key with shape, dtype, frame and unit. scripts/export_3dpw_pkl.py turns it
// into a pickle with exactly the structure of 3DPW's sequenceFiles/*.pkl.
//
// P persons, N video frames, M frames at 60 Hz (3DPW's IMU rate; vipcap resamples to it).
//  * poses, trans: SMPL parameters at the video frames (axis-angle rad, m) in the world F^G
//    (y up; SMPL's model frame at zero root rotation). 3DPW's world is y-up too.
//  * poses_60Hz, trans_60Hz: the same at 60 Hz; poses[p][i] = poses_60Hz[p][img_frame_ids[i]]
//    in 3DPW (vipcap writes it so; the reader does not enforce it).
//  * jointPositions: the 24 SMPL joints at the video frames, x, y, z in F^G (m), N × 72.
//  * cam_poses: cam_from_world per video frame, 4×4 [R t; 0 0 0 1], OpenCV camera frame
//    (x right, y down, z forward): x_in_cam = R · x_in_world + t (m).
//  * cam_intrinsics: K (px). poses2d: COCO-18 keypoints per person and frame as 3×18 (rows x px,
//    y px, confidence; columns the COCO-18 joints of datasets/formats/openpose.h); all zeros = none.
//  * campose_valid: per person and frame, 1 if the camera pose is aligned for that person.
//  * img_frame_ids: per video frame, its index in the 60 Hz arrays.
//
// Masking: pose values of frames that vipcap_frame_valid (or campose_valid) marks invalid may be
// anything, NaN included; the reader does not reject NaN there. Structural problems (missing
// keys, wrong shapes or dtypes, ids out of range, non-finite betas or intrinsics) are
// InputErrors naming the file and key.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <string>
#include <vector>

#include "datasets/mocap/motion.h"  // PoseMatrix

namespace vipcap {

class NpzFile;

inline constexpr const char* kResultFormatName = "vipcap-result";
inline constexpr int kResultFormatVersion = 1;
inline constexpr int kPw3dNumKeypoints = 18;  // COCO-18
inline constexpr double kPw3dImuRateHz = 60.0;

// One frame's 2D keypoints in 3DPW's layout: rows (x px, y px, confidence), COCO-18 columns.
using Pw3dKeypoints = Eigen::Matrix<double, 3, kPw3dNumKeypoints>;
// N × 72 joint positions: row i = (x0, y0, z0, x1, ...) of the 24 SMPL joints (m).
using JointPositionMatrix = PoseMatrix;

struct Result {
  // ---- 3DPW keys -----------------------------------------------------------------------------
  std::string sequence;                              // sequence name
  std::vector<std::string> genders;                  // P: "m", "f" (3DPW) or "n" (neutral)
  Eigen::MatrixXd betas;                             // P × B shape coefficients (3DPW: B = 10)
  std::vector<PoseMatrix> poses;                     // P × (N × 72), axis-angle (rad)
  std::vector<RowMatrixX3d> trans;                   // P × (N × 3) root translation (m), F^G
  std::vector<PoseMatrix> poses_60Hz;                // P × (M × 72)
  std::vector<RowMatrixX3d> trans_60Hz;              // P × (M × 3)
  std::vector<JointPositionMatrix> joint_positions;  // P × (N × 72), F^G (m): "jointPositions"
  std::vector<Eigen::Matrix4d> cam_poses;            // N cam_from_world
  Eigen::Matrix3d cam_intrinsics = Eigen::Matrix3d::Identity();  // K (px)
  std::vector<std::vector<Pw3dKeypoints>> poses2d;               // P × N
  std::vector<std::vector<bool>> campose_valid;                  // P × N
  std::vector<int64_t> img_frame_ids;                            // N, indices into the 60 Hz arrays
  // Optional 3DPW keys (empty = absent).
  Eigen::MatrixXd betas_clothed;                 // P × B or 0 × 0
  std::vector<RowMatrixX3d> v_template_clothed;  // P × (V × 3) or empty

  // ---- vipcap extras (each optional: empty = absent) ----------------------------------------
  // Sensors per person (S_p may differ; the npz pads to S = max S_p with "" names and NaN).
  std::vector<std::vector<std::string>> sensor_names;              // P × S_p
  std::vector<std::vector<Eigen::Matrix3d>> global_from_inertial;  // P × S_p, F^I → F^G
  std::vector<std::vector<Eigen::Matrix3d>> bone_from_sensor;      // P × S_p, F^S → bone
  std::vector<Eigen::MatrixXd> heading_drift;  // P × (S_p × M): heading correction (rad) about
                                               // y_G applied on top of global_from_inertial
  std::vector<std::string> residual_names;     // R statistic names ("orientation_rms_deg", …)
  Eigen::MatrixXd residual_stats;              // P × R
  std::vector<std::vector<bool>> frame_valid;  // P × N, the estimate is trustworthy at frame i
  // P × (N × 72), like jointPositions: per joint the std of x, y, z (m, F^G) from the fusion's
  // Gauss–Newton covariance (fusion/uncertainty.h); NaN = not known. "vipcap_joint_std".
  std::vector<JointPositionMatrix> joint_std;

  int num_persons() const { return static_cast<int>(genders.size()); }
  int num_frames() const { return static_cast<int>(img_frame_ids.size()); }
  int num_frames_60Hz() const {
    return poses_60Hz.empty() ? 0 : static_cast<int>(poses_60Hz[0].rows());
  }
  // Every array consistent with P, N, M (see the header comment); ids in [0, M); genders
  // m/f/n; finite betas and intrinsics; the optional groups complete when present. On failure
  // returns false and names the key ("poses[1]: 299 frames, expected N = 300").
  bool Check(std::string* problem = nullptr) const;
};

// Reads result.npz: the 3DPW keys are required (a converted 3DPW sequence without vipcap_ keys
// reads fine), vipcap_ keys optional. Accepts float32/float64 for numbers, any integer or bool
// dtype for ids and masks (mask values must be 0/1). Unknown keys are ignored.
Result ReadResult(const std::string& path);
// The same from arrays already read (npz.path() names them in errors), e.g. a 3DPW sequence
// pickle converted by datasets/eval/pw3d_files.h.
Result ResultFromArrays(const NpzFile& npz);
// Writes float64 arrays, uint8 masks (3DPW's dtype), int64 ids, unicode strings, plus
// vipcap_format and vipcap_version. Exact round trip. Throws Error if !result.Check(). Atomic.
void WriteResult(const std::string& path, const Result& result);

}  // namespace vipcap
