// The IMU-to-video time offset (docs/fusion.md, "Time offset"): the time of video frame 0 on the
// IMU clock (capture.json's video_time_offset_s: frame f is at offset + f / video_rate_hz),
// estimated when the capture does not give it, by correlating limb angular speed seen by the
// IMUs with limb rotation seen in the 2D detections.
//
// Signals (both in rad/s, both over the same time span d = k / video_rate_hz, k = the
// rate_span_s in whole video frames, ≥ 1; a span of a few frames averages keypoint noise, which
// a one-frame difference turns into several rad/s on a 30 px forearm):
//  * IMU side, per limb sensor s on SMPL bone b: the rotation angle of the sensor between two
//    instants, |ω_s| = angle(q(t)⁻¹ · q(t + d)) / d, with q = fixed_from_sensor slerped at the
//    requested IMU-clock times. The angle of a relative rotation does not depend on the fixed
//    frame (inertial or global: unknown heading and calibration cancel) nor on the mounting
//    (bone_from_sensor is a conjugation), so raw inertial_from_sensor is enough.
//  * Video side, per track and the same bone b: the 2D segment p(f) = distal − proximal keypoint
//    of bone → its child (LimbSegmentOfBone: hip→knee, knee→ankle, shoulder→elbow, elbow→wrist),
//    and with k frames of span (ImageLimbSignal):
//      kDirectionSpeed (default)  |p(f + k) − p(f)| / (d · L), L = the track's median |p| — the
//                                 image speed of the limb's far end: the projection of the swing
//                                 ω × v, in-plane AND towards/away from the camera;
//      kAngleRate                 |wrap(φ(f + k) − φ(f))| / d, φ = atan2 of p — in-plane only.
//    Both are projections of the limb's 3D rotation (rotation about the limb's own axis is
//    invisible; camera roll adds a small common part), so they are *correlated* with |ω|, not
//    equal: hence a correlation, not a fit. On constructed 3D limb rotations (orthographic,
//    1.5 px noise, 13 s, one limb) kDirectionSpeed gave 6 ms RMS offset error vs 9 ms for
//    kAngleRate (tests/fusion/time_offset_test.cc). A sample needs both keypoints of both
//    frames with confidence > min_confidence and segments ≥ min_segment_px long (a limb pointing
//    at the camera has no reliable direction); rates above median + outlier_mad × 1.4826 × MAD
//    of the track's limb are clipped there (keypoint outliers and left/right swaps make spikes).
//
// Score. For every candidate offset τ on a grid over [search_min_s, search_max_s] (step_s; 0 =
// the IMU's median sample interval), the IMU speed is evaluated at the video sample times
// τ + f / video_rate_hz, and per (track, limb) pair the Pearson correlation r of the two signals
// over the samples valid in both (zero mean, unit variance over that overlap: the scale of a
// projection does not matter) — pairs with fewer than min_pair_samples samples or a signal std
// below min_signal_std_radps are left out at that τ. A track's score for a wearer is the
// sample-weighted mean r over that wearer's limbs. The combined score is the sample-weighted
// mean over tracks, each track counted with its known wearer, or — for a track of unknown
// wearer (a tracklet, before association) — with the wearer it correlates best with at that τ.
// All wearers share one video, so one offset: the τ where most tracks find their wearer is the
// best supported one (a bystander, or a wearer doing the same motion some time later, supports
// other offsets with fewer tracks).
//
// Peak. The best grid score (candidates with ≥ min_total_samples samples), refined by a parabola
// through its neighbours (sub-step offset). Confidence: peak_correlation and
// second_peak_ratio = best local maximum farther than peak_exclusion_s from the peak / peak
// (periodic motion, e.g. a treadmill gait, gives ratios near 1: the offset is then only known
// modulo the period). ok = false with a reason when: no pair has enough moving overlap (flat
// signals, too few frames), the peak lies on the search range boundary, the peak correlation is
// below min_peak_correlation, or second_peak_ratio exceeds max_second_peak_ratio.
//
// Per-wearer results use only that wearer's tracks: known ones, and tracks of unknown wearer
// that correlate best (and positively) with it at the combined peak grid offset.
//
// No OpenCV and no datasets types: keypoints are plain K × 3 rows (x px, y px, confidence) in
// SMPL-joint order (what pipeline/associate_stage.h's DetectionToSmplJoints and
// vision/tracklets.h's DetectionKeypoints hold: the same Eigen type).
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <limits>
#include <string>
#include <vector>

#include "inertial/imu_data.h"

namespace vipcap {

// One sensor's orientations on the IMU clock, and the SMPL bone it moves with.
struct LimbImuSignal {
  std::string name;                                  // for reports (sensor name)
  int bone = -1;                                     // SMPL joint (LimbSegmentOfBone must know it)
  std::vector<double> time_s;                        // IMU clock (s), strictly increasing
  std::vector<Eigen::Quaterniond> fixed_from_sensor;  // unit quaternions, any fixed frame
  std::vector<bool> valid;                           // false = masked (dropout)
};

// From a recording's sensor (inertial_from_sensor, its mask and times).
LimbImuSignal LimbImuSignalFromSensor(const ImuSensorData& sensor, int bone);

// One wearer: its limb sensors (others, e.g. head or pelvis, are not used).
struct TimeOffsetWearer {
  std::string person;                 // for reports
  std::vector<LimbImuSignal> limbs;   // bones must be LimbSegmentOfBone bones
};

// K × 3 keypoints (x px, y px, confidence; confidence 0 = missing), SMPL-joint order.
using TrackKeypoints = Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>;

// One person in the video over some frames: a wearer's associated detections, or a tracklet.
struct KeypointTrack {
  std::vector<int> frames;                // increasing video frame indices (≥ 0)
  std::vector<TrackKeypoints> keypoints;  // one per frame, ≥ 24 rows (SMPL order)
  int wearer = -1;                        // index into the wearers when known, −1 = unknown
};

// What the video side measures of a 2D limb segment (see the file comment).
enum class ImageLimbSignal {
  kDirectionSpeed,  // |Δp| / (Δt · median |p|): swing in the image plane and in depth
  kAngleRate,       // |Δφ| / Δt: in-plane rotation of the segment only
};

struct TimeOffsetOptions {
  double search_min_s = -2.0;          // smallest candidate offset (s)
  double search_max_s = 2.0;           // largest candidate offset (s)
  double step_s = 0.0;                 // grid step (s); 0 = median IMU sample interval
  ImageLimbSignal image_signal = ImageLimbSignal::kDirectionSpeed;  // video-side signal
  double rate_span_s = 0.1;            // angular speed over this span (s), rounded to whole
                                       // video frames (at least one)
  double min_confidence = 0.3;         // keypoint usable when its confidence > this
  double min_segment_px = 6.0;         // shorter 2D limb segments give no direction (px)
  double outlier_mad = 5.0;            // clip video rates above median + this × σ_MAD (0 = off)
  double max_imu_gap_s = 0.1;          // no slerp across IMU sample intervals longer than this (s)
  int min_pair_samples = 15;           // a (track, limb) pair needs this many samples at τ
  int min_track_samples = 30;          // tracks with fewer usable video rate samples are ignored
  int min_total_samples = 60;          // candidates with fewer samples in total are not scored
  double min_signal_std_radps = 0.05;  // flatter signals (std over the overlap) are skipped (rad/s)
  double peak_exclusion_s = 0.25;      // second peak searched farther than this from the peak (s)
  double min_peak_correlation = 0.2;   // lower peaks: ok = false
  double max_second_peak_ratio = 0.9;  // higher second peaks: ok = false (ambiguous)
  bool Check(std::string* problem = nullptr) const;
};

struct TimeOffsetEstimate {
  bool ok = false;
  double offset_s = std::numeric_limits<double>::quiet_NaN();  // video frame 0 on the IMU clock
  double peak_correlation = 0.0;   // score at the (refined) peak, sample-weighted mean r
  double second_peak_ratio = 0.0;  // best other local maximum / peak (0 = none)
  int tracks_used = 0;             // tracks contributing at the peak
  int pairs_used = 0;              // (track, limb) pairs contributing at the peak
  int samples_used = 0;            // sample pairs at the peak
  std::string reason;              // why !ok ("" when ok)
  std::string BriefReport() const;  // one line
};

struct TimeOffsetResult {
  TimeOffsetEstimate combined;               // all tracks, all wearers
  std::vector<TimeOffsetEstimate> wearers;   // per wearer, its tracks only
  std::vector<int> track_wearer;             // per track: wearer at the combined peak, −1 = none
  std::vector<double> candidate_offsets_s;   // the grid
  std::vector<double> combined_score;        // per candidate; NaN = too few samples
};

// options.rate_span_s in whole video frames: max(1, round(rate_span_s · video_rate_hz)).
int RateSpanFrames(const TimeOffsetOptions& options, double video_rate_hz);

// Segment of a limb bone: hips → knees, knees → ankles, shoulders → elbows, elbows → wrists
// (SMPL joints). False for any other bone.
bool LimbSegmentOfBone(int bone, int* proximal, int* distal);

// IMU angular speed (rad/s) over [t, t + span_s] for each t in times_s: angle(q(t)⁻¹ q(t + span))
// / span; NaN where either instant is outside the samples, in a masked sample's interval or in
// an interval longer than max_gap_s.
std::vector<double> ImuAngularSpeed(const LimbImuSignal& signal, const std::vector<double>& times_s,
                                    double span_s, double max_gap_s);

// Video angular speed of bone's segment (options.image_signal, ~rad/s): per track frame f with
// frame f + k also in the track (k = RateSpanFrames), e.g. |wrap(φ(f + k) − φ(f))| ×
// video_rate_hz / k (NaN where a keypoint is unusable or a segment too short); no outlier
// clipping. *frames gets the f's.
std::vector<double> VideoAngularSpeed(const KeypointTrack& track, int bone, double video_rate_hz,
                                      const TimeOffsetOptions& options, std::vector<int>* frames);

// The estimator (see the file comment). Every wearer's limbs are scored against every track
// (or only its own when track.wearer ≥ 0). Throws Error for invalid options, a non-positive
// video rate, a bone without a segment, inconsistent sizes or a track.wearer out of range.
TimeOffsetResult EstimateTimeOffset(const std::vector<TimeOffsetWearer>& wearers,
                                    const std::vector<KeypointTrack>& tracks,
                                    double video_rate_hz, const TimeOffsetOptions& options = {});

}  // namespace vipcap
