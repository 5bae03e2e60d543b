// Association of 2D detection tracklets to IMU wearers over a whole sequence, after Video
// Inertial Poser (von Marcard et al., ECCV 2018), docs/association.md.
//
// Evidence: for every wearer and frame, the caller predicts the 2D directions of a fixed set of
// limbs (AssociationLimbs(): upper/lower arms and legs, torso, shoulder and hip lines) from the
// wearer's IMU-only (SIP) joints projected with the camera — ProjectWearerFrame does that. The
// IMU-only pose's global translation is unknown (SIP's is metres off) and under perspective it
// bends the projected directions, so each (detection, wearer) pair first fits its own
// camera-frame translation (AlignWearerToDetection) and compares the directions of the moved
// joints. A detection gives the same directions from its keypoints (SMPL-joint order).
//
// Cost of (tracklet, wearer) = median over the tracklet's frames with evidence of the frame cost,
// where the frame cost is the confidence-weighted mean over limbs visible in both of the angular
// distance angle(d_detected, d_predicted) / π ∈ [0, 1] (+ position_weight × the capped,
// normalised 2D distance to the predicted joints when the caller gives positions). A frame where
// the wearer is predicted out of view costs out_of_view_cost. Random directions cost 0.5 on
// average; a correct wearer costs about (limb angle error) / π.
//
// Position consistency (docs/association.md): each fit's translation, as a world offset from
// the wearer's predicted trajectory, must stay nearly constant within a tracklet (a term added
// to its cost) and from one of the wearer's tracklets to the next (a penalty in the objective).
// A bystander who moves like the wearer but elsewhere moves relative to it: its offset does not.
//
// Assignment: each tracklet to at most one wearer; no two tracklets of one wearer share a frame
// (their spans [first, last] must not overlap); a tracklet whose cost is ≥ the wearer's threshold
// stays unassigned (bystander). Objective: maximise Σ frames(t) × (max_cost_w − cost(t, w)) over
// the chosen pairs — coverage of frames, weighted by how much better than the threshold each
// fits. This is interval scheduling on unrelated machines, NP-hard in general (Arkin &
// Silverberg 1987: machine-dependent eligibility alone makes it so), so there is no claim of
// global optimality for ≥ 2 wearers. We solve it by (1) a greedy over pairs by decreasing gain,
// then (2) block-coordinate ascent with exchange: each wearer in turn re-chooses its whole set
// of tracklets by an exact weighted-interval-scheduling DP over all tracklets, where taking a
// tracklet from another wearer is charged that wearer's gain. No step lowers the objective, so
// it ends at a point no single wearer can improve (this includes swaps through the unassigned
// pool). The ascent is run from the greedy and from the empty assignment with every order of
// the wearers (W! starts for W ≤ 5), keeping the best. For one wearer the DP alone is exact;
// tests compare with brute force on small instances.
//
// Threshold: a fixed max_cost cannot tell a bystander from a wearer when people pose alike (in
// tests/vision/association_test.cc unrelated people cost 0.11–0.21 against a wearer's own
// 0.03, i.e. ~20–38° against ~5°; real SIP poses fit worse than that). Pass 2 therefore
// sets each wearer's threshold to relative_max_cost × the frame-weighted median cost of the
// tracklets pass 1 gave it (clamped to [min_adaptive_max_cost, max_cost]) and re-solves: a
// tracklet must fit about as well as the wearer's own long tracklets do. This assumes pass 1
// got most of each wearer's frames right (true when the wearer is visible most of the time).
#pragma once

#include <Eigen/Core>
#include <array>
#include <string>
#include <vector>

#include "body/body_model.h"
#include "vision/tracklets.h"

namespace vipcap {

struct AssociationLimb {
  int from_joint;  // SmplJoint
  int to_joint;    // SmplJoint; direction = to − from in the image
  const char* name;
};

inline constexpr int kNumAssociationLimbs = 11;
// 0 left upper arm (16→18), 1 left lower arm (18→20), 2 right upper arm (17→19), 3 right lower
// arm (19→21), 4 left upper leg (1→4), 5 left lower leg (4→7), 6 right upper leg (2→5), 7 right
// lower leg (5→8), 8 torso (pelvis 0 → neck 12), 9 shoulder line (16→17), 10 hip line (1→2).
const std::array<AssociationLimb, kNumAssociationLimbs>& AssociationLimbs();

// What the caller predicts for one wearer at one frame.
struct WearerFrame2D {
  std::array<Eigen::Vector2d, kNumAssociationLimbs> limb_direction;  // unit, image frame
  std::array<bool, kNumAssociationLimbs> limb_visible{};             // false = no prediction
  // Optional position prior: predicted pixel positions of the SMPL joints.
  bool has_position = false;
  Eigen::Matrix<double, kSmplNumJoints, 2> joint_px =
      Eigen::Matrix<double, kSmplNumJoints, 2>::Zero();
  std::array<bool, kSmplNumJoints> joint_visible{};
  // The wearer's joints in the camera frame (m, OpenCV camera) and the pinhole K, for the
  // per-detection translation fit (AssociationOptions::align_translation). ProjectWearerFrame
  // fills them; a hand-made prediction without them is compared by limb_direction only.
  bool has_joints_in_cam = false;
  Eigen::Matrix<double, kSmplNumJoints, 3> joints_in_cam =
      Eigen::Matrix<double, kSmplNumJoints, 3>::Zero();  // rows non-finite = unknown joint
  Eigen::Matrix3d camera_matrix = Eigen::Matrix3d::Identity();
  // The rotation of cam_from_world (ProjectWearerFrame fills it): a camera-frame translation t
  // of the fit is the world offset Rᵀ t, which position consistency compares across frames.
  // Identity for a hand-made prediction: offsets are then compared in the camera frame.
  Eigen::Matrix3d cam_from_world_rotation = Eigen::Matrix3d::Identity();
  // World shift (m) from these joints to the wearer's own trajectory estimate at this frame
  // (FootContactTrajectory − the joints' pelvis): the offset compared over time is
  // o = Rᵀ t − trajectory_shift_in_world. Zero = the joints' own (SIP's) translation as is.
  Eigen::Vector3d trajectory_shift_in_world = Eigen::Vector3d::Zero();
  // False: nothing is known at this frame (no camera or no IMU pose there). The frame is then
  // no evidence either way, not "out of view"; a tracklet through it keeps its detection there.
  bool known = true;
  // Whether the wearer is predicted in view at all (any limb or joint visible) at the IMU-only
  // pose's own global translation (which SIP does not know well: see align_translation).
  bool InView() const;
  // Whether there is any prediction: InView(), or joints to fit to a detection.
  bool HasPrediction() const;
};

struct ProjectionOptions {
  double min_depth_m = 0.1;       // joints closer than this to the camera plane are not visible
  double min_limb_length_px = 4;  // shorter (foreshortened) limbs give no direction, px
  int image_width = 0;            // > 0: joints outside [0, width) × [0, height) are not visible
  int image_height = 0;           // px
  bool with_position = false;     // also fill the position prior (has_position, joint_px)
  bool Check() const;
};

// Projects the wearer's joints (joints_in_world: 24 × 3, SMPL order, metres) with the pinhole
// camera_matrix (3 × 3) and cam_from_world (4 × 4 [R t; 0 1], OpenCV camera: z forward) and
// returns the limb directions with visibility. Never throws on geometry (behind-camera joints
// are just invisible).
WearerFrame2D ProjectWearerFrame(const Eigen::Matrix<double, kSmplNumJoints, 3>& joints_in_world,
                                 const Eigen::Matrix3d& camera_matrix,
                                 const Eigen::Matrix4d& cam_from_world,
                                 const ProjectionOptions& options = {});

struct AssociationOptions {
  double max_cost = 0.25;          // tracklets costing ≥ this for every wearer stay unassigned
  double min_confidence = 0.0;     // keypoints with confidence ≤ this are missing
  double min_limb_length_px = 4;   // detected limbs shorter than this give no direction, px
  double out_of_view_cost = 1.0;   // frame cost when the wearer is predicted out of view
  double position_weight = 0.0;    // weight of the position term (used when has_position)
  double position_scale_px = 100;  // distance at which the position term saturates at 1, px
  int min_evidence_frames = 1;     // tracklets with fewer frames with evidence stay unassigned
  int max_exchange_rounds = 50;    // cap on coordinate-ascent sweeps over all wearers
  // Translation fit (docs/association.md, "Unknown global translation"): the IMU-only pose's
  // global translation is unknown (SIP holds frame 0 at the origin and follows a walk poorly:
  // metres off), and at a wrong translation perspective bends the projected limb directions.
  // With align_translation, each (detection, wearer) pair first gets the camera-frame
  // translation t that best puts the wearer's joints (WearerFrame2D::joints_in_cam) onto the
  // detection's keypoints (linear least squares with known rotation, then robust IRLS), and
  // the limb directions are those of the joints moved by t. Needs has_joints_in_cam; the wearer
  // then counts as in view whenever it has joints (its own translation says nothing).
  bool align_translation = true;
  int min_align_keypoints = 4;          // fewer shared keypoints: no evidence from this frame
  int align_iterations = 3;             // IRLS re-weightings after the first solve
  double align_robust_scale_px = 15.0;  // Cauchy scale of the reprojection residual, px
  // Tracklet cost = this quantile of its frames' costs (0.5 = the median). Robust to the odd
  // bad frame (a left/right swap, an occluded or merged detection), which a mean lets tip the
  // balance towards a lookalike bystander: docs/association.md, "Tracklet cost".
  double tracklet_cost_quantile = 0.5;  // in [0, 1]; < 0 = the plain mean
  // Adaptive threshold (pass 2, 0 disables): wearer w keeps max_cost_w = clamp(relative_max_cost
  // × its reference cost, min_adaptive_max_cost, max_cost), the reference being the
  // frame-weighted median cost of the tracklets pass 1 gave it; then the assignment is re-solved.
  double relative_max_cost = 2.5;       // multiple of the wearer's own typical cost
  double min_adaptive_max_cost = 0.05;  // floor of the adaptive threshold (0.05 = 9°)
  // Position consistency (docs/association.md, "Position consistency"; needs align_translation
  // and predictions with joints_in_cam). The offset o(f) = Rᵀ t − trajectory_shift of a
  // (detection, wearer) fit is the world shift that puts the wearer's predicted trajectory onto
  // the detection. For the wearer's own detections it is nearly constant (the trajectory's
  // unknown origin, plus slow drift); for anyone else it moves with their relative motion.
  //   within a tracklet: cost += translation_weight × (quantile over its frames of
  //     clamp((r − offset_tolerance_m − drift) / offset_scale_m, 0, 1)), r = the distance of
  //     o(f) from the median offset of its window of the tracklet (offset_window_s; the part
  //     along the camera axis divided by offset_depth_ratio), drift = offset_drift_mps × |time
  //     from the window's median time|;
  //   between consecutive tracklets of one wearer: the same clamp of the jump from the end
  //     offset of one to the start offset of the next (drift over the gap), times
  //     continuity_weight × the smaller of the two gains, is subtracted from the objective
  //     (with weight 2, a jump of half the scale cancels what the smaller tracklet adds).
  double translation_weight = 1.0;   // weight of the within-tracklet term (0 = off)
  double continuity_weight = 2.0;    // weight of the between-tracklet term (0 = off)
  double offset_tolerance_m = 0.1;   // offset change free of cost: fit noise (m)
  double offset_scale_m = 0.3;       // excess offset change at which a term reaches 1 (m)
  double offset_depth_ratio = 3.0;   // changes along the camera axis count 1/this (depth noise)
  double offset_drift_mps = 0.2;     // allowed drift of the wearer's trajectory estimate (m/s)
  // The within-tracklet term is judged in windows of about this length (s; 0 = one window), each
  // around its own median offset and median time: the wearer's trajectory estimate (foot
  // contacts, IMU heading) drifts by more over a long take than a cone from one centre allows
  // (measured: 0.3–0.5 m/s on harsh 8–20 s walks, whose only tracklet was rejected), while a
  // bystander's offset moves at the relative speed within every window.
  double offset_window_s = 3.0;
  int offset_end_frames = 5;         // fitted frames whose median is a tracklet's start/end offset
  double frame_rate_hz = 30.0;       // video frame rate (Hz): frame gaps → seconds for the drift
  // Gap filling (pass 3, docs/association.md, "Gap filling"): a wearer's short fragments, which
  // the tracker splits off where people cross and which a partial occlusion makes costly, are
  // given to the wearer by position. An unassigned tracklet of ≤ bridge_max_frames frames goes
  // to wearer w when
  //   - it fits between w's tracklets (no span overlap), one of them ≤ bridge_max_gap_frames
  //     away (the neighbours);
  //   - its limb cost, if it has one, is below the fixed max_cost and below every other
  //     wearer's cost for it;
  //   - its position agrees with the neighbours: its translation fit's OffsetJumpCost to each
  //     is ≤ bridge_max_jump_cost, or (no fit: too few keypoints; or a noisy one) the wearer
  //     placed at the neighbours' offset reprojects within bridge_max_px of the detection's
  //     keypoints in every frame.
  // A tracklet two wearers could take, or overlapping fragments of one wearer, stay unassigned.
  int bridge_max_frames = 15;     // longest fragment filled (passes 3 and 4; 0 = neither)
  // Pass 3 on (it needs metric positions: `vipcap run` turns it off for a trajectory without a
  // scale, and keeps pass 4, which is 2D only).
  bool bridge_by_position = true;
  int bridge_max_gap_frames = 3;  // frames between the fragment and the wearer's tracklet
  double bridge_max_jump_cost = 0.25;  // in [0, 1]: 0.25 = 0.075 m beyond the allowance (a fit)
  double bridge_max_px = 20.0;    // confidence-weighted mean keypoint distance, px (no fit)
  // Continuity filling (pass 4, docs/association.md, "Continuity filling"): 2D evidence alone,
  // for what pass 3 cannot take (a fragment inside the span of one of w's tracklets, frames
  // without a camera, a limb cost spoiled by a partial detection). An unassigned tracklet of
  // ≤ bridge_max_frames frames goes to wearer w when
  //   - w has no detection in any of its frames, and one within bridge_max_gap_frames + 1
  //     frames before and/or after it;
  //   - its end detections continue w's there: the confidence-weighted mean distance over the
  //     ≥ continuity_min_keypoints keypoints usable in both is ≤ continuity_max_px per frame of
  //     gap (a 1-frame fragment with neighbours on both sides: to their interpolation);
  //   - every other detection of that frame is further than continuity_ratio × that distance
  //     (+ 1 px) from the same continuation;
  //   - no other wearer qualifies, and no overlapping fragment qualifies for w.
  double continuity_max_px = 12.0;  // px per frame of gap (0 = off)
  double continuity_ratio = 2.0;    // > 1: how much nearer than any other detection
  int continuity_min_keypoints = 3;  // keypoints compared, ≥ 1
  bool Check() const;
};

struct AssociationSummary {
  int num_tracklets = 0;
  int num_wearers = 0;
  int num_assigned_tracklets = 0;
  double greedy_objective = 0.0;           // final pass, after the greedy
  double objective = 0.0;                  // final pass, after the exchange
  int num_exchange_rounds = 0;             // coordinate-ascent sweeps, all starts and passes
  std::vector<double> max_cost_of_wearer;  // thresholds used in the final pass
  int num_continued_tracklets = 0;         // of num_assigned_tracklets, by continuity (pass 4)
  int num_bridged_tracklets = 0;           // of num_assigned_tracklets, by gap filling (pass 3)
  std::string BriefReport() const;
};

// Where a (tracklet, wearer) pair puts the wearer, from the per-frame translation fits.
struct TrackletOffset {
  int num_fits = 0;                      // frames with a translation fit; 0 = no position evidence
  int first_frame = 0, last_frame = 0;   // first and last fitted frame
  Eigen::Vector3d first_in_world = Eigen::Vector3d::Zero();  // median offset of the first
  Eigen::Vector3d last_in_world = Eigen::Vector3d::Zero();   // / last offset_end_frames fits (m)
  Eigen::Vector3d first_view_axis = Eigen::Vector3d::UnitZ();  // camera optical axis in world at
  Eigen::Vector3d last_view_axis = Eigen::Vector3d::UnitZ();   // first_frame / last_frame
  double consistency = 0.0;  // the within-tracklet term in [0, 1] (before translation_weight)
  bool valid() const { return num_fits > 0; }
};

// Costs and offsets per (tracklet, wearer).
struct TrackletEvidence {
  Eigen::MatrixXd cost;                             // tracklets × wearers, +inf = no evidence
  std::vector<std::vector<TrackletOffset>> offset;  // [tracklet][wearer]
};

struct AssociationResult {
  // detection[w][f]: index into detections[f] of wearer w's detection, or -1.
  std::vector<std::vector<int>> detection;
  std::vector<int> wearer_of_tracklet;  // per tracklet: wearer or -1 (bystander / unassigned)
  Eigen::MatrixXd cost;                 // tracklets × wearers, +inf = no evidence
};

// Frame cost of one detection against one wearer prediction; NaN when there is no evidence
// (no limb visible in both and no position term). Exposed for tests and diagnostics.
double DetectionWearerCost(const DetectionKeypoints& detection, const WearerFrame2D& wearer,
                           const AssociationOptions& options = {});

// The camera-frame translation t (m) that best puts wearer.joints_in_cam + t onto the
// detection's keypoints (confidence-weighted, Cauchy-robust reprojection; see
// align_translation). False when the wearer has no joints or fewer than min_align_keypoints
// keypoints are shared. Exposed for tests and diagnostics.
bool AlignWearerToDetection(const DetectionKeypoints& detection, const WearerFrame2D& wearer,
                            const AssociationOptions& options, Eigen::Vector3d* t_in_cam);

// The within-tracklet position term in [0, 1] of offsets o_i (m, world) seen along camera axes
// view_axis_i (unit, world) at times time_s_i (s): the options.tracklet_cost_quantile of
// clamp((r_i − offset_tolerance_m − offset_drift_mps × |time_s_i − median time|) /
// offset_scale_m, 0, 1), r_i = |o_i − median offset| with the component along view_axis_i
// divided by offset_depth_ratio (the median offset is per coordinate). Median offset and median
// time are those of the offset's window: the time span is cut into max(1, round(span /
// offset_window_s)) equal windows (one when offset_window_s = 0). 0 for ≤ 1 offset.
double OffsetConsistencyCost(const std::vector<Eigen::Vector3d>& offsets,
                             const std::vector<Eigen::Vector3d>& view_axes,
                             const std::vector<double>& time_s,
                             const AssociationOptions& options = {});

// The between-tracklet term in [0, 1] for `after` following `before` in one wearer's chain:
// clamp((r − offset_tolerance_m − offset_drift_mps × gap) / offset_scale_m, 0, 1), r = the
// jump from before.last_in_world to after.first_in_world (component along after's
// first_view_axis / offset_depth_ratio), gap = (after.first_frame − before.last_frame) /
// frame_rate_hz. 0 when either has no fit.
double OffsetJumpCost(const TrackletOffset& before, const TrackletOffset& after,
                      const AssociationOptions& options = {});

// The wearer's own pelvis trajectory (world, m) from its joints alone, by foot contact: between
// frames the pelvis moves horizontally by the change of (pelvis − stance foot), the stance
// foot being the lower of the two (SMPL foot joints, y up; it changes only when the other foot
// is lower by more than stance_hysteresis_m); vertically it follows the joints' pelvis. SIP's
// own translation barely follows a walk (docs/association.md, "Position consistency"); this
// follows it to ~10 %. Across invalid frames (valid[f] false) the joints' own translation is
// used. Starts at the first valid frame's pelvis; invalid frames get NaN.
std::vector<Eigen::Vector3d> FootContactTrajectory(
    const std::vector<Eigen::Matrix<double, kSmplNumJoints, 3>>& joints_in_world,
    const std::vector<bool>& valid, double stance_hysteresis_m = 0.02);

// Costs (limb term + position consistency) and offsets per (tracklet, wearer).
// predicted[w][f] for every wearer and every frame.
TrackletEvidence TrackletWearerEvidence(const DetectionSequence& detections,
                                        const std::vector<Tracklet>& tracklets,
                                        const std::vector<std::vector<WearerFrame2D>>& predicted,
                                        const AssociationOptions& options = {});

// Costs per (tracklet, wearer): TrackletWearerEvidence(...).cost.
Eigen::MatrixXd TrackletWearerCosts(const DetectionSequence& detections,
                                    const std::vector<Tracklet>& tracklets,
                                    const std::vector<std::vector<WearerFrame2D>>& predicted,
                                    const AssociationOptions& options = {});

// Assignment from a precomputed cost matrix (tracklets × wearers); exposed for tests.
// Returns wearer_of_tracklet.
std::vector<int> AssignTracklets(const std::vector<Tracklet>& tracklets,
                                 const Eigen::MatrixXd& cost, const AssociationOptions& options,
                                 AssociationSummary* summary = nullptr);

// The same with position continuity: the objective also subtracts, for every pair of
// consecutive tracklets of one wearer, continuity_weight × OffsetJumpCost × the smaller of the
// two tracklets' gains.
std::vector<int> AssignTracklets(const std::vector<Tracklet>& tracklets,
                                 const TrackletEvidence& evidence,
                                 const AssociationOptions& options,
                                 AssociationSummary* summary = nullptr);

// The objective value of an assignment with the fixed threshold options.max_cost (see the
// header comment); for tests. The second form includes the continuity penalties.
double AssignmentObjective(const std::vector<Tracklet>& tracklets, const Eigen::MatrixXd& cost,
                           const std::vector<int>& wearer_of_tracklet,
                           const AssociationOptions& options);
double AssignmentObjective(const std::vector<Tracklet>& tracklets,
                           const TrackletEvidence& evidence,
                           const std::vector<int>& wearer_of_tracklet,
                           const AssociationOptions& options);

// The whole pipeline: costs, assignment, per-wearer per-frame detection indices.
// predicted.size() = number of wearers; predicted[w].size() = detections.size().
AssociationResult AssociateTracklets(const DetectionSequence& detections,
                                     const std::vector<Tracklet>& tracklets,
                                     const std::vector<std::vector<WearerFrame2D>>& predicted,
                                     const AssociationOptions& options = {},
                                     AssociationSummary* summary = nullptr);

}  // namespace vipcap
