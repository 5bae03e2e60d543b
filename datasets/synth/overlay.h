// `vipcap run --overlay`: what a researcher looks at first to trust a take.
//
//  * WriteOverlayVideo: every video frame with the fitted bodies drawn over it — a shaded,
//    translucent mesh, the SMPL skeleton (bones and joints) and the 2D detections with a thin
//    line from each detected keypoint to the fitted joint it was matched to (the residual the
//    fit saw) — each person in its own colour (OverlayPersonColorBgr), the frame number and
//    per person "P<id> <rms> px" written on the frame. An MJPG .avi by default.
//  * WriteResidualPlot: a PNG of the per-frame 2D reprojection RMS of each person (one line
//    each; x = video frame, y = px) with a strip under the axes marking, per person, the frames
//    without a detection and the frames without a valid camera, and a legend with each
//    person's median and the fused result's residual statistics (residual_stats).
//
// Geometry. The fitted joints are Result::joint_positions (F^G, m); a joint X is drawn at
// K · distort((R X + t) / z) with cam_from_world = [R t] = cam_poses[i] and K = cam_intrinsics
// (datasets/synth/render.h ProjectPoint; no distortion unless OverlayOptions::distortion is given:
// the Result stores K only, as 3DPW does). The mesh is the body model skinned with
// poses/betas/trans, so it and the skeleton agree exactly when joint_positions were computed
// with the same model.
//
// Residual (PerFrameReprojectionRms). For person p and video frame i: the COCO-18 keypoints k
// of poses2d[p][i] with confidence > min_confidence that have an SMPL joint j =
// KeypointToSmplJoint(COCO_18, k) (datasets/formats/openpose.h; nose, eyes and ears have none);
// rms = sqrt(mean_k |project(joint j) − keypoint k|²) in px, unweighted. NaN when the frame has
// no such keypoint (no detection), campose_valid[p][i] is 0, frame_valid[p][i] (if present) is
// 0, or a joint is non-finite / behind the camera. The Result holds no per-frame orientation
// residual (only per-person statistics), so the plot shows those statistics in its legend.
//
// Masking: a person whose camera is invalid at a frame (campose_valid = 0) gets no body drawn
// there — only its detections and "P<id> no camera"; frame_valid = 0 likewise ("invalid").
// Outputs are written atomically (the video to "<out>.tmp.avi", then renamed).
#pragma once

#include <Eigen/Core>
#include <array>
#include <string>
#include <vector>

#include "body/body_model.h"
#include "datasets/formats/result.h"

namespace vipcap {

inline constexpr int kResidualPlotWidth = 1200;   // px
inline constexpr int kResidualPlotHeight = 600;   // px
// The fusion's default keypoint threshold (fusion/fusion.h FusionOptions::min_keypoint_confidence):
// keypoints at or below it are not what the fit used, so they are not counted in the residual.
inline constexpr double kOverlayMinKeypointConfidence = 0.2;

struct OverlayOptions {
  bool draw_mesh = true;       // shaded translucent body mesh (skinned per frame)
  bool draw_skeleton = true;   // SMPL bones and joints
  bool draw_detections = true; // COCO-18 detections (+ a line to the matched fitted joint)
  double mesh_alpha = 0.5;     // mesh opacity, [0, 1]
  std::string video_codec = "MJPG";  // FourCC, 4 characters; MJPG in .avi is always available
  double fps = 0;              // output rate (Hz), ≥ 0; 0: the capture's video rate, derived
                               // from img_frame_ids (60 Hz / median id step; 30 if unknown)
  int max_frames = 0;          // write only the first max_frames frames, ≥ 0; 0 = all
  std::vector<double> distortion;  // OpenCV k1, k2, p1, p2[, k3, …] of the frames; empty = none
  double min_confidence = kOverlayMinKeypointConfidence;  // keypoint threshold, [0, 1)
  // On failure returns false and names the field.
  bool Check(std::string* problem = nullptr) const;
};

// Colour (B, G, R; 0–255) of person p in the video and the plot: a fixed palette of 8 distinct,
// saturated colours, repeated for p ≥ 8.
std::array<int, 3> OverlayPersonColorBgr(int person);

// The output video rate for `options.fps` = 0: kPw3dImuRateHz / (median step of
// result.img_frame_ids), or 30 Hz when there are fewer than two frames or the step is not > 0.
double OverlayVideoRateHz(const Result& result);

// [person][frame] 2D reprojection RMS (px), NaN where undefined (see the header comment).
// Throws Error if !result.Check().
std::vector<std::vector<double>> PerFrameReprojectionRms(
    const Result& result, double min_confidence = kOverlayMinKeypointConfidence,
    const std::vector<double>& distortion = {});

// frame_paths: one image per video frame (any format cv::imread decodes; e.g. FrameSource's
// ExportFrames for a video-file capture); there must be at least min(N, max_frames) of them.
// models: one body model per person (BuiltinBodyModel() for vipcap's own results); a null entry
// (or draw_mesh = false) draws no mesh for that person. The output size is the first frame's;
// a frame of another size is an InputError naming it. Progress "[overlay] frame x/N" on stderr
// unless quiet. Throws Error for invalid options, a Result that fails Check(), a model count
// that is not P, or an encoder that does not open; InputError naming the file for an image
// that cannot be read or an output that cannot be written.
void WriteOverlayVideo(const std::vector<std::string>& frame_paths, const Result& result,
                       const std::vector<const BodyModel*>& models, const std::string& out_path,
                       const OverlayOptions& options = {}, bool quiet = true);

// kResidualPlotWidth × kResidualPlotHeight PNG (see the header comment). Also fine for results
// with no frame or no defined residual (empty axes and a note). Atomic.
void WriteResidualPlot(const Result& result, const std::string& out_path, bool quiet = true,
                       double min_confidence = kOverlayMinKeypointConfidence);

}  // namespace vipcap
