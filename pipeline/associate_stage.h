// The association stage (`vipcap associate`, docs/association.md, "`vipcap associate` and
// association.json"): which 2D detection of each video frame belongs to which IMU wearer.
//
//   detections (OpenPose JSON per frame, datasets/formats/openpose.h)
//     → SMPL-joint order (DetectionToSmplJoints: KeypointToSmplJoint's table; COCO-18 gets its
//       pelvis from the hip midpoint)
//     → frames whose camera pose is invalid keep their detections but are no evidence
//       (WearerFrame2D::known false): a wearer's tracklet through them keeps its detection
//     → BuildTracklets (vision/tracklets.h)
//     → per wearer and frame: ProjectWearerFrame of the wearer's IMU-only (SIP) joints with
//       cam_from_world and K (frames where the wearer's joints are invalid predict nothing),
//       and the shift to the wearer's foot-contact trajectory (position consistency)
//     → AssociateTracklets (vision/association.h)
//     → per wearer per frame the detection index (−1 = none) and its SMPL-order keypoints.
#pragma once

#include <Eigen/Core>
#include <string>
#include <vector>

#include "body/body_model.h"
#include "datasets/formats/capture.h"
#include "datasets/formats/openpose.h"
#include "datasets/formats/result.h"
#include "pipeline/camera_trajectory_io.h"
#include "vision/association.h"
#include "vision/tracklets.h"

namespace vipcap {

inline constexpr const char* kAssociationFormatName = "vipcap-association";
inline constexpr int kAssociationFormatVersion = 1;
inline constexpr const char* kAssociationFileName = "association.json";

using SmplJoints3 = Eigen::Matrix<double, kSmplNumJoints, 3>;

// One wearer's IMU-only joints at the video frames (world F^G, m).
struct WearerJoints {
  std::string person;                        // capture.json person id
  std::vector<SmplJoints3> joints_in_world;  // N, SMPL joint order
  std::vector<bool> valid;                   // N; false = no prediction at that frame
};

// From a `vipcap sip` result (one person, jointPositions at the video frames; frames that
// vipcap_frame_valid marks invalid, or with non-finite joints, are invalid). InputError naming
// `path` when it has no person or its frame count is not num_frames.
WearerJoints WearerJointsFromResult(const Result& result, const std::string& person,
                                    int num_frames, const std::string& path);

// The camera as the association needs it, per video frame.
struct AssociationCamera {
  Eigen::Matrix3d camera_matrix = Eigen::Matrix3d::Identity();  // K (px)
  int image_width = 0, image_height = 0;                       // px (0 = no bounds test)
  std::vector<Eigen::Matrix4d> cam_from_world;                 // N, OpenCV camera
  std::vector<bool> valid;                                     // N
};

// The camera of a camera_trajectory.json as the association sees it.
AssociationCamera AssociationCameraFromTrajectory(const CameraTrajectoryFile& trajectory);

// A trajectory that is not in the IMU world F^G (a COLMAP gauge, a board whose axes are not
// F^G's) makes the projected limb directions wrong by the unknown rotation between the two.
// SearchWorldFromTrajectory finds it from the data before any association: every candidate
// rotation world_from_traj is scored by the mean, over sampled (frame, wearer) pairs, of the
// best detection's frame cost (DetectionWearerCost with the translation fit, which absorbs the
// unknown translation and scale) — the wearer's own detection fits only at the right rotation.
// Candidates: F^G's up axis on a Fibonacci sphere in the trajectory frame × headings about it,
// then local refinement of the best.
struct RotationSearchOptions {
  int num_frames = 12;             // frames sampled evenly among those with a camera, a detection
                                   // and a wearer
  int num_up_directions = 400;     // Fibonacci-sphere samples of F^G's up axis (~10° apart)
  double heading_step_deg = 10.0;  // heading samples about it
  int refine_rounds = 4;           // local search rounds (±step per axis, step halved each round)
  bool Check() const;
};

struct RotationSearchResult {
  Eigen::Matrix3d world_from_traj = Eigen::Matrix3d::Identity();  // the best rotation found
  double cost = 0.0;           // its score (mean best frame cost, [0, 1]; lower is better)
  double identity_cost = 0.0;  // the score of the identity (the trajectory taken as F^G)
  int num_frames = 0;          // frames sampled
  int num_pairs = 0;           // (frame, wearer) pairs scored
  std::string BriefReport() const;
};

// frames, wearers and camera as for AssociateDetections (the same InputError on mismatched
// frame counts). InputError when no frame has a camera, a detection and a wearer to score.
RotationSearchResult SearchWorldFromTrajectory(const std::vector<FrameDetections>& frames,
                                               KeypointFormat format,
                                               const std::vector<WearerJoints>& wearers,
                                               const AssociationCamera& camera,
                                               const RotationSearchOptions& options = {},
                                               const AssociationOptions& costs = {});

// The camera with its poses taken to F^G by the rotation: cam_from_world' = cam_from_traj ·
// [world_from_trajᵀ 0; 0 1]. The translation and scale between the two stay unknown.
AssociationCamera RotatedAssociationCamera(const AssociationCamera& camera,
                                           const Eigen::Matrix3d& world_from_traj);

// The wearer trajectory the association's position consistency compares the fitted offsets
// against (docs/association.md, "Position consistency").
enum class WearerTrajectory {
  kJoints,       // the joints' own translation (SIP's: barely follows a walk)
  kFootContact,  // FootContactTrajectory of the joints (stance foot fixed): ~10 % of a walk
};

struct AssociateStageOptions {
  TrackletOptions tracklets;      // linking of detections into tracklets
  AssociationOptions association; // costs, thresholds, assignment. RunAssociation sets its
                                  // frame_rate_hz from the capture; AssociateDetections uses
                                  // it as given (the detections carry no times)
  ProjectionOptions projection;   // image bounds are taken from the camera when it has them
  bool coco_pelvis_from_hips = true;  // COCO-18: pelvis = midpoint of the hips (conf = min of both)
  WearerTrajectory trajectory = WearerTrajectory::kFootContact;  // for position consistency
  bool Check(std::string* problem = nullptr) const;
};

// One detected person (K × 3 in `format`'s order) → 24 × 3 in SMPL-joint order; joints without
// an OpenPose counterpart get (0, 0, 0).
DetectionKeypoints DetectionToSmplJoints(const KeypointMatrix& keypoints, KeypointFormat format,
                                         bool coco_pelvis_from_hips = true);

// Every frame's detections (file order) in SMPL-joint order (DetectionToSmplJoints).
DetectionSequence DetectionsInSmplOrder(const std::vector<FrameDetections>& frames,
                                        KeypointFormat format, bool coco_pelvis_from_hips = true);

struct WearerAssociation {
  std::string person;                           // capture.json person id
  std::vector<int> detection;                   // N: index into the frame's people, or −1
  std::vector<DetectionKeypoints> keypoints;    // N: 24 × 3 SMPL order; 0 × 3 where −1
  int num_assigned() const;                     // frames with a detection
};

struct AssociateStageSummary {
  int num_frames = 0;
  int num_invalid_camera_frames = 0;  // no evidence there (tracklets run through them)
  int num_detections = 0;             // in all frames
  int num_used_detections = 0;        // in some tracklet
  int num_assigned_detections = 0;    // given to a wearer
  int num_tracklets = 0;
  int num_assigned_tracklets = 0;
  int num_unassigned_tracklets = 0;   // bystanders, or wearers that fit no prediction
  std::vector<std::string> persons;
  std::vector<int> wearer_in_view_frames;   // per wearer: frames predicted in view (valid camera)
  std::vector<int> wearer_assigned_frames;  // per wearer: frames with a detection
  TrackletSummary tracklet_summary;
  AssociationSummary association_summary;
  std::string BriefReport() const;  // one line
};

struct AssociationFile {
  KeypointFormat source_format = KeypointFormat::kBody25;  // the detections' OpenPose layout
  int num_frames = 0;
  std::vector<WearerAssociation> wearers;
  bool Check(std::string* problem = nullptr) const;
};

struct AssociateStageOutput {
  AssociationFile association;
  AssociateStageSummary summary;
};

// The core, on detections in memory (frames[f].people in file order). wearers[w].joints and
// camera.cam_from_world must have frames.size() entries (InputError naming the wearer / camera
// otherwise). Progress ("[associate] ...") on stderr unless quiet.
AssociateStageOutput AssociateDetections(const std::vector<FrameDetections>& frames,
                                         KeypointFormat format,
                                         const std::vector<WearerJoints>& wearers,
                                         const AssociationCamera& camera,
                                         const AssociateStageOptions& options, bool quiet = true);

// InputError naming detections_folder ("no detections in any of the N frames: nothing to
// associate") when no frame has a detected person at all: a capture whose detector found
// nobody (or whose files are all missing or empty) is a broken input, not an empty result.
// Frames with no one, among others that have people, are normal (misses, occlusion).
void ThrowIfNoDetections(const std::vector<FrameDetections>& frames,
                         const std::string& detections_folder);

// Reads the capture's detections (ReadCaptureDetections), fails with ThrowIfNoDetections when
// no frame has any detection, and runs AssociateDetections. wearers must name capture persons
// (InputError naming capture.json otherwise).
AssociateStageOutput RunAssociation(const Capture& capture,
                                    const std::vector<WearerJoints>& wearers,
                                    const AssociationCamera& camera,
                                    const AssociateStageOptions& options, bool quiet = true);

// association.json (docs/association.md). Writing is atomic; reading throws InputError naming
// the file and key.
std::string FormatAssociationJson(const AssociationFile& file,
                                  const AssociateStageSummary* summary = nullptr);
AssociationFile ParseAssociationJson(const std::string& text, const std::string& path);
AssociationFile ReadAssociation(const std::string& path);
void WriteAssociation(const std::string& path, const AssociationFile& file,
                      const AssociateStageSummary* summary = nullptr);

}  // namespace vipcap
