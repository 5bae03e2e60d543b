// The heading stage of `vipcap run`: for every wearer whose capture.json calibration says
// "heading": "video" or "shared", each IMU's heading about gravity from the video, before SIP
// (fusion/video_heading.h has the model; docs/calibration.md, "Heading from the video").
//
//   capture.json persons[i].calibration (pose, start_s, duration_s) + imu/<person>.csv
//     → Q̄_s: chordal mean of each tracking sensor's orientation over the still pose
//     → Δ_s(t_f) = C Q_s(t_f) Q̄_sᵀ Cᵀ at the video frames (slerp; masked where a side is invalid)
//   detections → SMPL-joint order → BuildTracklets (the association's options, so a wearer's
//   tracklets here are the association's)
//     → per wearer and tracklet of ≥ min_tracklet_frames frames: FitVideoHeadings
//     → each wearer gets the tracklet it fits best (an assignment: two wearers never share one)
//     → refit on that tracklet plus every other tracklet, not overlapping it in time, whose
//       frames fit the found headings about as well (mean cost ≤ join_cost_ratio × the best)
//   → per wearer: ψ_s, φ, their std, the tracklets used; warnings for what looks wrong.
// The camera must be in F^G (link world): its gravity is the IMUs'.
//
// The inertial stage then calibrates with heading kGiven (G_s = C Rz(ψ_s)) and the declared pose
// turned by Ry(φ) (ApplyHeadingEstimate): no reference is read anywhere.
#pragma once

#include <string>
#include <vector>

#include "datasets/formats/capture.h"
#include "datasets/formats/openpose.h"
#include "fusion/video_heading.h"
#include "inertial/calibration.h"
#include "pipeline/associate_stage.h"
#include "pipeline/camera_trajectory_io.h"

namespace vipcap {

struct HeadingStageOptions {
  VideoHeadingOptions fit;          // the fit (its `shared` is set per person from capture.json)
  int min_tracklet_frames = 20;     // shorter tracklets are not candidates, ≥ 2
  double join_cost_ratio = 1.5;     // a further tracklet joins when it fits this well, ≥ 1
  double warn_rms_deg = 20.0;       // warn when a sensor's 2D residual RMS exceeds this (deg)
  double warn_spread_deg = 10.0;    // "shared": warn when the per-sensor fits disagree by more
  bool Check(std::string* problem = nullptr) const;
};

struct PersonHeadingEstimate {
  std::string person;
  bool shared = false;
  double facing_rad = 0.0;                // φ: the person's facing during the pose in F^G
  std::vector<std::string> sensors;       // tracking sensors, manifest order
  std::vector<double> heading_rad;        // ψ_s
  std::vector<double> heading_std_deg;
  std::vector<double> rms_deg;
  std::vector<int> observations;
  int tracklets_used = 0;
  int frames_used = 0;
  double mean_cost = 0.0;
  std::vector<std::string> warnings;      // also printed as "[heading] warning: …"
  std::string BriefReport() const;        // one line
};

// The persons whose calibration asks for the video ("video" or "shared").
std::vector<int> PersonsWithVideoHeading(const Capture& capture);

// Runs the stage for `persons` (indices into capture.persons). InputError where the data cannot
// decide (no tracklet long enough for a wearer, a pose window without valid samples), naming
// capture.json and the person.
std::vector<PersonHeadingEstimate> EstimateVideoHeadings(
    const Capture& capture, const std::vector<int>& persons,
    const CameraTrajectoryFile& trajectory, const std::vector<FrameDetections>& frames,
    const AssociateStageOptions& associate, const HeadingStageOptions& options, bool quiet);

// The declared pose (capture.json `pose`, turned by Ry(φ)) and heading kGiven with
// G_s = GlobalFromInertialAtHeading(ψ_s); the pose window from start_s/duration_s.
void ApplyHeadingEstimate(const Capture& capture, int person, const PersonHeadingEstimate& estimate,
                          ImuCalibrationOptions* calibration);
// A capture.json declaration that needs no video (aligned:/forward:/given:) into the options.
// InputError naming capture.json and the key when it does not parse.
void ApplyDeclaredCalibration(const Capture& capture, int person, ImuCalibrationOptions* calibration);

// heading.json: per person the estimate (degrees), written by `vipcap run`.
std::string FormatHeadingJson(const std::vector<PersonHeadingEstimate>& estimates);
std::vector<PersonHeadingEstimate> ParseHeadingJson(const std::string& text, const std::string& path);

}  // namespace vipcap
