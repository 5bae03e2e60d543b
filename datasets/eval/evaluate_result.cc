#include "datasets/eval/evaluate_result.h"

#include <algorithm>

#include <cmath>

#include "body/lbs.h"
#include "core/error.h"

namespace vipcap {
namespace {

const char* const kValidationSites[] = {landmarks::kLeftUpperArmImu, landmarks::kRightUpperArmImu,
                                        landmarks::kLeftThighImu, landmarks::kRightThighImu};

bool FiniteCamera(const Eigen::Matrix4d& m) { return m.allFinite(); }

// The person's joints, joint rotations and validation sites per video frame, in the camera
// frame (or world frame) of `result`.
PoseSequence PersonPoses(const Result& result, int person, const BodyModel& model,
                         EvaluationFrame frame) {
  const int N = result.num_frames();
  PoseSequence seq;
  Eigen::VectorXd betas = result.betas.row(person).transpose();
  if (betas.size() > model.num_betas()) betas.conservativeResize(model.num_betas());
  std::vector<int> sites;
  for (const char* site : kValidationSites) {
    if (model.HasLandmark(site)) sites.push_back(model.Landmark(site));
  }
  seq.valid.assign(N, true);
  for (int i = 0; i < N; ++i) {
    Eigen::VectorXd pose = result.poses[person].row(i).transpose();
    Eigen::Vector3d trans = result.trans[person].row(i).transpose();
    Eigen::Isometry3d to_eval = Eigen::Isometry3d::Identity();
    if (frame == EvaluationFrame::kCamera) {
      if (!FiniteCamera(result.cam_poses[i])) seq.valid[i] = false;
      else to_eval.matrix() = result.cam_poses[i];
    }
    if (!pose.allFinite() || !trans.allFinite()) {
      // Keep NaN so the metrics count the frame as a non-finite prediction, not a silent mask.
      seq.joints.push_back(RowMatrixX3d::Constant(model.num_joints(), 3, std::nan("")));
      seq.orientations.push_back(std::vector<Eigen::Matrix3d>(
          model.num_joints(), Eigen::Matrix3d::Constant(std::nan(""))));
      seq.site_positions.push_back(RowMatrixX3d::Constant(sites.size(), 3, std::nan("")));
      continue;
    }
    BodyEvaluation e = EvaluateBody(model, pose, betas, trans);
    RowMatrixX3d joints(model.num_joints(), 3);
    std::vector<Eigen::Matrix3d> rotations(model.num_joints());
    for (int j = 0; j < model.num_joints(); ++j) {
      joints.row(j) = (to_eval * e.joints.row(j).transpose()).transpose();
      rotations[j] = to_eval.linear() * e.world_from_joint[j].topLeftCorner<3, 3>();
    }
    RowMatrixX3d site_positions(sites.size(), 3);
    for (size_t s = 0; s < sites.size(); ++s) {
      site_positions.row(s) = (to_eval * e.vertices.row(sites[s]).transpose()).transpose();
    }
    seq.joints.push_back(joints);
    seq.orientations.push_back(rotations);
    seq.site_positions.push_back(site_positions);
  }
  if (!result.frame_valid.empty()) {
    for (int i = 0; i < N; ++i) seq.valid[i] = seq.valid[i] && result.frame_valid[person][i];
  }
  return seq;
}

// The reference person as PersonPoses gives it, with 3DPW's frame mask applied.
PoseSequence ReferencePoses(const Result& reference, int p, const BodyModel& model,
                            EvaluationFrame frame) {
  PoseSequence seq = PersonPoses(reference, p, model, frame);
  Eigen::MatrixXd poses2d(reference.num_frames(), 3 * kPw3dNumKeypoints);
  for (int i = 0; i < reference.num_frames(); ++i) {
    poses2d.row(i) = Eigen::Map<const Eigen::RowVectorXd>(reference.poses2d[p][i].data(),
                                                          3 * kPw3dNumKeypoints);
  }
  std::vector<bool> protocol = Pw3dValidFrames(reference.campose_valid[p], poses2d);
  // An IMU-only reference (no frame has a valid camera or any 2D pose: `vipcap synth
  // --no-video`, `vipcap sip` on an IMU capture) has no 3DPW mask to apply: every frame is
  // evaluated (the per-frame validity of both sides still applies).
  const bool imu_only = std::none_of(reference.campose_valid[p].begin(),
                                     reference.campose_valid[p].end(),
                                     [](bool v) { return v; }) &&
                        poses2d.isZero(0.0);
  if (imu_only) protocol.assign(reference.num_frames(), true);
  for (int i = 0; i < reference.num_frames(); ++i) seq.valid[i] = seq.valid[i] && protocol[i];
  return seq;
}

CameraTrajectory Trajectory(const Result& result) {
  CameraTrajectory trajectory;
  for (int i = 0; i < result.num_frames(); ++i) {
    Eigen::Isometry3d cam_from_world;
    cam_from_world.matrix() = result.cam_poses[i];
    bool valid = FiniteCamera(result.cam_poses[i]);
    bool any_person = result.campose_valid.empty();
    for (const auto& person : result.campose_valid) any_person = any_person || person[i];
    trajectory.world_from_camera.push_back(valid ? cam_from_world.inverse()
                                                 : Eigen::Isometry3d::Identity());
    trajectory.valid.push_back(valid && any_person);
  }
  return trajectory;
}

bool AmongParts(const std::vector<int>& joints) {
  const std::vector<int>& parts = Pw3dOrientationJoints();
  return std::all_of(joints.begin(), joints.end(), [&](int j) {
    return std::find(parts.begin(), parts.end(), j) != parts.end();
  });
}

// A challenge prediction as a PoseSequence: its joints, and its 9 part orientations placed at
// their joint indices. The other 15 joints get the identity; no metric reads them (the caller
// checks the joint lists, and clears the segment error that would).
PoseSequence JointPredictionPoses(const JointPrediction& prediction, int person) {
  PoseSequence seq;
  seq.joints = prediction.joints[person];
  seq.valid.assign(seq.joints.size(), true);
  if (prediction.orientations.empty()) return seq;
  const std::vector<int>& parts = Pw3dOrientationJoints();
  for (const std::vector<Eigen::Matrix3d>& frame : prediction.orientations[person]) {
    VIPCAP_CHECK(frame.size() == parts.size(), "9 orientations per frame, got ", frame.size());
    std::vector<Eigen::Matrix3d> all(kSmplNumJoints, Eigen::Matrix3d::Identity());
    for (size_t k = 0; k < parts.size(); ++k) all[parts[k]] = frame[k];
    seq.orientations.push_back(std::move(all));
  }
  return seq;
}

}  // namespace

EvaluationReport EvaluateJointPrediction(const JointPrediction& prediction,
                                         const std::string& prediction_path,
                                         const Result& reference,
                                         const std::string& reference_path,
                                         const std::vector<const BodyModel*>& reference_models,
                                         const ResultEvaluationOptions& options) {
  VIPCAP_CHECK(options.Check(), "invalid evaluation options");
  VIPCAP_CHECK(static_cast<int>(reference_models.size()) == reference.num_persons(),
               "one body model per person");
  VIPCAP_CHECK(AmongParts(options.metrics.orientation_joints),
               "a joint prediction has orientations of the 9 3DPW parts only");
  if (options.frame != EvaluationFrame::kCamera) {
    throw InputError(prediction_path, "a 3DPW challenge prediction (joints, no SMPL parameters) "
                     "is in the camera frame; the world frame needs a result with SMPL parameters");
  }
  if (prediction.num_persons() != reference.num_persons()) {
    throw InputError(prediction_path, "has ", prediction.num_persons(), " persons, reference ",
                     reference_path, " has ", reference.num_persons());
  }
  std::vector<PersonSequence> people;
  for (int p = 0; p < reference.num_persons(); ++p) {
    if (static_cast<int>(prediction.joints[p].size()) != reference.num_frames()) {
      throw InputError(prediction_path, "person ", p, " has ", prediction.joints[p].size(),
                       " video frames, reference ", reference_path, " has ",
                       reference.num_frames());
    }
    PersonSequence person;
    person.name = StrCat(reference.sequence, "/", p);
    person.prediction = JointPredictionPoses(prediction, p);
    person.reference = ReferencePoses(reference, p, *reference_models[p], options.frame);
    people.push_back(std::move(person));
  }
  EvaluationReport report = EvaluateSequences(people, {}, options.metrics);
  // The segment error over all joints would read the 15 orientations the prediction lacks.
  const std::vector<int>& segments = options.metrics.sip_segments;
  if (segments.empty() || !AmongParts(segments)) {
    report.pooled.angular_error_deg = kMetricNaN;
    for (auto& [name, metrics] : report.sequences) metrics.angular_error_deg = kMetricNaN;
  }
  return report;
}

namespace {

// The prediction's vipcap_joint_std against its world-frame joint error (jointPositions of both
// results as stored), over the frames both sides use; none without vipcap_joint_std.
UncertaintyCoverage JointStdCoverage(const Result& prediction, const Result& reference,
                                     const std::vector<PersonSequence>& people) {
  if (prediction.joint_std.empty()) return UncertaintyCoverage();
  std::vector<double> predicted, expected, stds;
  for (int p = 0; p < prediction.num_persons(); ++p) {
    const std::vector<bool>& a = people[p].prediction.valid;
    const std::vector<bool>& b = people[p].reference.valid;
    for (int i = 0; i < prediction.num_frames(); ++i) {
      if ((!a.empty() && !a[i]) || (!b.empty() && !b[i])) continue;
      for (int k = 0; k < 3 * kSmplNumJoints; ++k) {
        predicted.push_back(prediction.joint_positions[p](i, k));
        expected.push_back(reference.joint_positions[p](i, k));
        stds.push_back(prediction.joint_std[p](i, k));
      }
    }
  }
  return CoverageOf(predicted, expected, stds);
}

}  // namespace

EvaluationReport EvaluateResult(const Result& prediction, const std::string& prediction_path,
                                const BodyModel& prediction_model, const Result& reference,
                                const std::string& reference_path,
                                const BodyModel& reference_model,
                                const ResultEvaluationOptions& options) {
  return EvaluateResult(
      prediction, prediction_path,
      std::vector<const BodyModel*>(prediction.num_persons(), &prediction_model), reference,
      reference_path, std::vector<const BodyModel*>(reference.num_persons(), &reference_model),
      options);
}

EvaluationReport EvaluateResult(const Result& prediction, const std::string& prediction_path,
                                const std::vector<const BodyModel*>& prediction_models,
                                const Result& reference, const std::string& reference_path,
                                const std::vector<const BodyModel*>& reference_models,
                                const ResultEvaluationOptions& options) {
  VIPCAP_CHECK(options.Check(), "invalid evaluation options");
  VIPCAP_CHECK(static_cast<int>(prediction_models.size()) == prediction.num_persons() &&
                   static_cast<int>(reference_models.size()) == reference.num_persons(),
               "one body model per person");
  if (prediction.num_persons() != reference.num_persons()) {
    throw InputError(prediction_path, "has ", prediction.num_persons(), " persons, reference ",
                     reference_path, " has ", reference.num_persons());
  }
  if (prediction.num_frames() != reference.num_frames()) {
    throw InputError(prediction_path, "has ", prediction.num_frames(),
                     " video frames, reference ", reference_path, " has ",
                     reference.num_frames());
  }
  std::vector<PersonSequence> people;
  for (int p = 0; p < reference.num_persons(); ++p) {
    PersonSequence person;
    person.name = StrCat(reference.sequence, "/", p);
    person.prediction = PersonPoses(prediction, p, *prediction_models[p], options.frame);
    person.reference = ReferencePoses(reference, p, *reference_models[p], options.frame);
    people.push_back(std::move(person));
  }
  std::vector<CameraSequence> cameras = {
      {reference.sequence, Trajectory(prediction), Trajectory(reference)}};
  EvaluationReport report = EvaluateSequences(people, cameras, options.metrics);
  report.uncertainty = JointStdCoverage(prediction, reference, people);
  return report;
}

}  // namespace vipcap
