#include "pipeline/fusion_stage.h"

#include <algorithm>
#include <cmath>
#include <filesystem>

#include "body/surface_keypoints.h"
#include "core/name_list.h"
#include "core/error.h"
#include "core/progress.h"
#include "inertial/pose_prior.h"

namespace vipcap {

namespace {

constexpr const char* kStage = "fusion";

// 3DPW's poses2d layout (3 × 18, COCO-18) from one detection in the capture's format.
Pw3dKeypoints ToPw3dKeypoints(const KeypointMatrix& keypoints, KeypointFormat format) {
  const KeypointMatrix coco = format == KeypointFormat::kBody25 ? Body25ToCoco18(keypoints) : keypoints;
  Pw3dKeypoints out = Pw3dKeypoints::Zero();
  for (int k = 0; k < kPw3dNumKeypoints && k < coco.rows(); ++k) {
    for (int c = 0; c < 3; ++c) out(c, k) = coco(k, c);
  }
  return out;
}

}  // namespace

bool ParseCameraLinkChoice(const std::string& name, CameraLinkChoice* choice) {
  if (name == "auto") *choice = CameraLinkChoice::kAuto;
  else if (name == "world") *choice = CameraLinkChoice::kWorld;
  else if (name == "rigid") *choice = CameraLinkChoice::kRigid;
  else if (name == "similarity") *choice = CameraLinkChoice::kSimilarity;
  else return false;
  return true;
}

const char* CameraLinkChoiceName(CameraLinkChoice choice) {
  switch (choice) {
    case CameraLinkChoice::kAuto: return "auto";
    case CameraLinkChoice::kWorld: return "world";
    case CameraLinkChoice::kRigid: return "rigid";
    case CameraLinkChoice::kSimilarity: return "similarity";
  }
  return "?";
}

bool FusionStageOptions::Check(std::string* problem) const {
  std::string sub;
  if (!fusion.Check(&sub)) {
    if (problem) *problem = "fusion." + sub;
    return false;
  }
  if (prior.empty()) {
    if (problem) *problem = "prior must be \"default\" or a file";
    return false;
  }
  if (!shape.Check(&sub)) {
    if (problem) *problem = "shape." + sub;
    return false;
  }
  if (keypoint_offset_rounds < 1) {
    if (problem) *problem = "keypoint_offset_rounds must be >= 1";
    return false;
  }
  if (!keypoint_offsets.Check(&sub)) {
    if (problem) *problem = "keypoint_offsets." + sub;
    return false;
  }
  for (const std::string& name : SplitNameList(surface_keypoints)) {
    if (SurfaceKeypointFallbackJoint(name) < 0) {
      if (problem) *problem = "surface_keypoints: '" + name + "' is no surface keypoint";
      return false;
    }
  }
  return true;
}

const char* ShapeSourceName(ShapeSource source) {
  switch (source) {
    case ShapeSource::kCapture: return "capture";
    case ShapeSource::kEstimated: return "estimated";
    case ShapeSource::kZero: return "zero";
  }
  return "?";
}

CameraLink AutoCameraLink(const CameraTrajectoryFile& trajectory) {
  if (trajectory.method == "reference") return CameraLink::kWorld;
  return trajectory.metric ? CameraLink::kRigid : CameraLink::kSimilarity;
}

CameraLink ResolveCameraLink(CameraLinkChoice choice, const CameraTrajectoryFile& trajectory) {
  switch (choice) {
    case CameraLinkChoice::kAuto: return AutoCameraLink(trajectory);
    case CameraLinkChoice::kWorld: return CameraLink::kWorld;
    case CameraLinkChoice::kRigid: return CameraLink::kRigid;
    case CameraLinkChoice::kSimilarity: return CameraLink::kSimilarity;
  }
  return CameraLink::kWorld;
}

const std::vector<std::string>& FusionStatNames() {
  static const std::vector<std::string> names = {
      "fusion_iterations",        "fusion_initial_cost",     "fusion_final_cost",
      "fusion_solve_s",           "reprojection_terms",      "reprojection_rms_px_initial",
      "reprojection_rms_px",      "reprojection_inlier_rms_px", "orientation_rms_deg",
      "heading_drift_max_deg",    "camera_scale"};
  return names;
}

namespace {

// The wearers as the fusion takes them (persons[p].setup points into setups: never resized
// after the wearers are added).
struct FusionInputs {
  std::vector<FusionPerson> persons;
  std::vector<VideoSampling> samplings;
  std::vector<BodySetup> setups;
  std::vector<const WearerAssociation*> wearers;
  std::vector<std::vector<bool>> actives;  // per wearer: the fusion's active joints
};

FusionCamera MakeFusionCamera(const CameraTrajectoryFile& trajectory, CameraLink link, double video_rate_hz) {
  FusionCamera camera;
  camera.camera.camera_matrix = trajectory.camera_matrix;
  camera.camera.distortion.setZero();
  for (int i = 0; i < 5 && i < trajectory.distortion.size(); ++i) {
    camera.camera.distortion[i] = trajectory.distortion[i];
  }
  camera.camera.width = trajectory.image_width;
  camera.camera.height = trajectory.image_height;
  camera.cam_from_traj = trajectory.cam_from_world;
  camera.valid = trajectory.valid;
  camera.link = link;
  camera.video_rate_hz = video_rate_hz;

  return camera;
}

// One wearer's fusion input: its association, the setup with every joint the detections move
// active (SIP's plus the ancestors of detected joints and surface points), its video sampling.
void AddFusionPerson(const Capture& capture, const InertialStageOutput* in,
                     const AssociationFile& association, const std::vector<FrameDetections>& frames,
                     const std::vector<std::pair<int, std::string>>& surface_rows, FusionInputs* in_out,
                     FusionStageOutput* out) {
  const int N = capture.video->num_frames;
  const WearerAssociation* wa = nullptr;
  for (const WearerAssociation& w : association.wearers) {
    if (w.person == in->person) wa = &w;
  }
  if (wa == nullptr) {
    throw InputError(kAssociationFileName, "has no wearer '", in->person, "'");
  }
  in_out->wearers.push_back(wa);
  std::vector<bool> active = in->setup.active;
  const BodyModel& model = *in->setup.model;
  for (int f = 0; f < N; ++f) {
    if (wa->detection[f] < 0 || wa->keypoints[f].rows() != kAlignmentJoints) continue;
    for (int j = 0; j < kAlignmentJoints; ++j) {
      if (!(wa->keypoints[f](j, 2) > 0.0)) continue;
      for (int a = model.parent(j); a >= 0; a = model.parent(a)) active[a] = true;
    }
  }
  // Surface keypoints the model has a vertex for; their joints become active where detected.
  std::vector<int> surface_vertices, surface_rows_used;
  for (const auto& [row, name] : surface_rows) {
    const int v = SurfaceKeypointVertex(model, name);
    if (v < 0) continue;
    surface_vertices.push_back(v);
    surface_rows_used.push_back(row);
  }
  std::vector<Eigen::Matrix<double, Eigen::Dynamic, 3>> surface_keypoints;
  for (int f = 0; f < N && !surface_vertices.empty(); ++f) {
    const int d = wa->detection[f];
    if (d < 0 || d >= static_cast<int>(frames[f].people.size())) continue;
    const KeypointMatrix& kp = frames[f].people[d].keypoints;
    Eigen::Matrix<double, Eigen::Dynamic, 3> rows =
        Eigen::Matrix<double, Eigen::Dynamic, 3>::Zero(surface_vertices.size(), 3);
    bool any = false;
    for (size_t i = 0; i < surface_vertices.size(); ++i) {
      const int row = surface_rows_used[i];
      if (row >= kp.rows() || !(kp(row, 2) > 0.0)) continue;
      rows.row(i) = kp.row(row);
      any = true;
      for (int a = DominantJoint(model, surface_vertices[i]); a >= 0; a = model.parent(a)) {
        active[a] = true;
      }
    }
    if (!any) continue;
    if (surface_keypoints.empty()) surface_keypoints.resize(N);
    surface_keypoints[f] = rows;
  }
  in_out->setups.push_back(MakeBodySetup(*in->setup.model, in->setup.betas, in->setup.sensors, active));
  in_out->actives.push_back(active);
  const int capture_index = FindCapturePerson(capture, in->person);
  const bool has_betas = !capture.persons[capture_index].betas.empty();
  out->shape_source.push_back(has_betas ? ShapeSource::kCapture : ShapeSource::kZero);
  FusionPerson p;
  p.id = in->person;
  p.setup = &in_out->setups.back();
  p.measurements = in->measurements;
  p.initial = in->state;
  const VideoSampling sampling =
      SampleVideoFrames(capture, in->first_frame_time_s, in->rate_hz, in->state.num_frames);
  p.surface_vertices = std::move(surface_vertices);
  p.surface_keypoints = std::move(surface_keypoints);
  p.state_frame.assign(N, -1);
  p.keypoints.assign(N, JointMatrix24::Zero());
  for (int f = 0; f < N; ++f) {
    if (sampling.inside[f]) p.state_frame[f] = static_cast<int>(sampling.img_frame_ids[f]);
    if (wa->detection[f] >= 0 && wa->keypoints[f].rows() == kAlignmentJoints) {
      p.keypoints[f] = wa->keypoints[f];
    }
  }
  in_out->samplings.push_back(sampling);
  in_out->persons.push_back(std::move(p));
}

// The camera as the last solve left it (refined poses, its link to the IMU world).
ShapeFitCamera SolvedCamera(const FusionCamera& camera, const FusionOutput& solved) {
  ShapeFitCamera c;
  c.camera = camera.camera;
  c.cam_from_traj = solved.cam_from_traj;
  c.valid = camera.valid;
  c.traj_from_world = solved.traj_from_world;
  return c;
}

// Another solve from the inputs' starts, warm: no second alignment on the solved states.
void SolveAgain(const FusionInputs& in, const FusionCamera& camera, const PosePrior& prior,
                const FusionStageOptions& options, bool quiet, FusionStageOutput* out) {
  FusionCamera warm = camera;
  warm.traj_from_world = out->fusion.traj_from_world;
  out->fusion = SolveFusion(in.persons, warm, prior, options.fusion, quiet);
}

// Shape: fit β of the wearers without betas to the solution, rebuild their setups, solve again
// from it.
void FitShapesAndSolveAgain(const FusionStageOptions& options, const FusionCamera& camera,
                            const PosePrior& prior, bool quiet, FusionInputs* inputs,
                            FusionStageOutput* out) {
  FusionInputs& in = *inputs;
  std::vector<int> to_fit;
  for (size_t p = 0; p < in.persons.size(); ++p) {
    if (options.estimate_shape && out->shape_source[p] == ShapeSource::kZero) to_fit.push_back(static_cast<int>(p));
  }
  if (!to_fit.empty()) {
    ShapeFitOptions so = options.shape;
    so.reprojection_sigma_px = options.fusion.reprojection_sigma_px;
    so.reprojection_huber = options.fusion.reprojection_huber;
    so.min_keypoint_confidence = options.fusion.min_keypoint_confidence;
    so.num_threads = options.fusion.num_threads;
    const ShapeFitCamera shape_camera = SolvedCamera(camera, out->fusion);
    std::vector<ShapeFitPerson> fit;
    for (int p : to_fit) {
      ShapeFitPerson f;
      f.id = in.persons[p].id;
      f.model = in.setups[p].model;
      f.state = &out->fusion.states[p];
      f.initial_betas = in.setups[p].betas;
      f.state_frame = in.persons[p].state_frame;
      f.keypoints = in.persons[p].keypoints;
      fit.push_back(std::move(f));
    }
    out->shape = FitShapes(fit, shape_camera, so);
    out->shape_fitted = true;
    Progress::Message(kStage, out->shape.BriefReport(), quiet);
    bool any = false;
    for (size_t i = 0; i < to_fit.size(); ++i) {
      const ShapeFitPersonResult& r = out->shape.persons[i];
      if (!r.estimated) continue;
      const int p = to_fit[i];
      // In place: in.persons[p].setup points at in.setups[p].
      in.setups[p] = MakeBodySetup(*in.setups[p].model, r.betas, in.setups[p].sensors, in.actives[p]);
      out->shape_source[p] = ShapeSource::kEstimated;
      any = true;
    }
    if (any) {
      out->first_solve = out->fusion.summary;
      out->solved_twice = true;
      for (size_t p = 0; p < in.persons.size(); ++p) in.persons[p].initial = out->fusion.states[p];
      for (size_t i = 0; i < to_fit.size(); ++i) {
        const ShapeFitPersonResult& r = out->shape.persons[i];
        if (!r.estimated) continue;
        BodySequence& initial = in.persons[to_fit[i]].initial;
        for (int t = 0; t < initial.num_frames; ++t) {
          Eigen::Map<Eigen::Vector3d>(initial.trans_at(t)) += r.offset;
        }
      }
      Progress::Message(kStage, "solving again with the estimated shape(s)", quiet);
      SolveAgain(in, camera, prior, options, quiet, out);
    }
  }
}

// The keypoint model: per wearer the offsets of the detector's keypoints from the joints of the
// solution, then a warm second solve with them in the reprojection terms.
void EstimateKeypointOffsetsAndSolveAgain(const FusionStageOptions& options, const FusionCamera& camera,
                                          const PosePrior& prior, bool quiet, FusionInputs* inputs,
                                          FusionStageOutput* out) {
  if (!options.estimate_keypoint_offsets) return;
  FusionInputs& in = *inputs;
  KeypointOffsetOptions ko = options.keypoint_offsets;
  ko.reprojection_sigma_px = options.fusion.reprojection_sigma_px;
  ko.huber_px = options.fusion.reprojection_huber * options.fusion.reprojection_sigma_px;
  ko.min_keypoint_confidence = options.fusion.min_keypoint_confidence;
  if (!out->solved_twice) {
    out->first_solve = out->fusion.summary;
    out->solved_twice = true;
  }
  for (int round = 0; round < options.keypoint_offset_rounds; ++round) {
    const ShapeFitCamera solved = SolvedCamera(camera, out->fusion);
    out->keypoint_offsets.clear();
    for (size_t p = 0; p < in.persons.size(); ++p) {
      FusionPerson& person = in.persons[p];
      out->keypoint_offsets.push_back(EstimateKeypointOffsets(*person.setup, out->fusion.states[p],
                                                              person.state_frame, person.keypoints,
                                                              solved, ko));
      person.keypoint_offsets = out->keypoint_offsets.back().offsets;
      person.initial = out->fusion.states[p];
      Progress::Message(kStage, StrCat(person.id, ": ", out->keypoint_offsets.back().BriefReport()), quiet);
    }
    Progress::Message(kStage, StrCat("solving again with the keypoint offsets (round ", round + 1, ")"), quiet);
    SolveAgain(in, camera, prior, options, quiet, out);
  }
}

// The result in 3DPW's keys from the solution (every wearer on the first one's clock).
void FillFusionResult(const Capture& capture, const std::vector<const InertialStageOutput*>& inertial,
                      const CameraTrajectoryFile& trajectory, const AssociationFile& association,
                      const std::vector<FrameDetections>& frames, const FusionInputs& fi, bool quiet,
                      FusionStageOutput* out) {
  std::string why;
  Result& r = out->result;
  const int N = capture.video->num_frames;
  r.sequence = std::filesystem::path(capture.folder).lexically_normal().filename().string();
  const int P = static_cast<int>(inertial.size());
  int num_betas = 1;
  for (const InertialStageOutput* in : inertial) num_betas = std::max<int>(num_betas, in->result.betas.cols());
  for (const BodySetup& setup : fi.setups) num_betas = std::max<int>(num_betas, setup.betas.size());
  r.betas = Eigen::MatrixXd::Zero(P, num_betas);
  r.img_frame_ids = fi.samplings[0].img_frame_ids;
  r.cam_poses = FillInvalidCameraPoses(out->fusion.cam_from_world, trajectory.valid);
  r.cam_intrinsics = trajectory.camera_matrix;
  r.residual_names = FusionStatNames();
  r.residual_stats = Eigen::MatrixXd::Zero(P, r.residual_names.size());
  for (int p = 0; p < P; ++p) {
    const InertialStageOutput& in = *inertial[p];
    r.genders.push_back(in.result.genders.at(0));
    r.betas.block(p, 0, 1, in.result.betas.cols()) = in.result.betas;
    if (out->shape_source[p] == ShapeSource::kEstimated) {
      for (size_t b = 0; b < fi.setups[p].betas.size(); ++b) r.betas(p, b) = fi.setups[p].betas[b];
    }
    // The 60 Hz arrays of every person share one clock in 3DPW: vipcap keeps each wearer's own
    // frames and the first wearer's img_frame_ids (same t0 and rate in practice; checked).
    if (fi.samplings[p].img_frame_ids != r.img_frame_ids ||
        in.state.num_frames != inertial[0]->state.num_frames) {
      throw Error(StrCat("fusion stage: wearer '", in.person, "' has a different IMU clock (t0 ",
                         in.first_frame_time_s, " s, ", in.state.num_frames,
                         " frames) from the first wearer's; resample to one clock first"));
    }
    PersonArrays a = StateArrays(fi.setups[p], out->fusion.states[p], r.img_frame_ids, kStage, quiet);
    r.poses.push_back(a.poses);
    r.trans.push_back(a.trans);
    r.poses_60Hz.push_back(a.poses60);
    r.trans_60Hz.push_back(a.trans60);
    r.joint_positions.push_back(a.joints);
    std::vector<Pw3dKeypoints> p2d(N, Pw3dKeypoints::Zero());
    std::vector<bool> campose(N, false);
    for (int f = 0; f < N; ++f) {
      campose[f] = trajectory.valid[f] && fi.samplings[p].inside[f];
      const int d = fi.wearers[p]->detection[f];
      if (d >= 0 && d < static_cast<int>(frames[f].people.size())) {
        p2d[f] = ToPw3dKeypoints(frames[f].people[d].keypoints, association.source_format);
      }
    }
    r.poses2d.push_back(p2d);
    r.campose_valid.push_back(campose);
    r.sensor_names.push_back(in.result.sensor_names.at(0));
    r.global_from_inertial.push_back(in.result.global_from_inertial.at(0));
    r.bone_from_sensor.push_back(in.result.bone_from_sensor.at(0));
    const HeadingDrift& h = out->fusion.heading[p];
    Eigen::MatrixXd drift(in.setup.num_sensors(), in.state.num_frames);
    for (int s = 0; s < in.setup.num_sensors(); ++s) {
      for (int t = 0; t < in.state.num_frames; ++t) drift(s, t) = h.At(s, t);
    }
    r.heading_drift.push_back(drift);
    r.frame_valid.push_back(in.result.frame_valid.at(0));
    if (!out->fusion.joint_std_m.empty()) {
      JointPositionMatrix std_m(N, 3 * kBodyJoints);
      for (int f = 0; f < N; ++f) {
        const JointMatrix24& j = out->fusion.joint_std_m[p][f];
        for (int k = 0; k < kBodyJoints; ++k) std_m.block<1, 3>(f, 3 * k) = j.row(k);
      }
      r.joint_std.push_back(std_m);
    }
    const FusionPersonStats& st = out->fusion.summary.persons[p];
    // Solved twice (shape): iterations and time of both solves, the initial cost and 2D RMS of
    // the first (the stage's start), the final ones of the second.
    const FusionSummary* first = out->solved_twice ? &out->first_solve : nullptr;
    const double values[] = {static_cast<double>(out->fusion.summary.iterations + (first ? first->iterations : 0)),
                             first ? first->initial_cost : out->fusion.summary.initial_cost,
                             out->fusion.summary.final_cost,
                             out->fusion.summary.solve_s + (first ? first->solve_s : 0.0),
                             static_cast<double>(st.reprojection_terms),
                             first ? first->persons[p].reprojection_rms_px_initial : st.reprojection_rms_px_initial,
                             st.reprojection_rms_px,
                             st.reprojection_inlier_rms_px,
                             st.orientation_rms_deg,
                             st.heading_drift_max_deg,
                             out->fusion.traj_from_world.scale};
    for (size_t i = 0; i < r.residual_names.size(); ++i) r.residual_stats(p, i) = values[i];
  }
  VIPCAP_CHECK(r.Check(&why), "fusion stage built an inconsistent result: ", why);
}

}  // namespace

FusionStageOutput RunFusionStage(const Capture& capture,
                                 const std::vector<const InertialStageOutput*>& inertial,
                                 const CameraTrajectoryFile& trajectory,
                                 const AssociationFile& association,
                                 const std::vector<FrameDetections>& frames,
                                 const FusionStageOptions& options, bool quiet) {
  std::string why;
  if (!options.Check(&why)) throw Error(StrCat("fusion stage options: ", why));
  if (!capture.video) throw InputError(capture.ManifestPath(), "has no video: nothing to fuse");
  const int N = capture.video->num_frames;
  if (trajectory.num_frames() != N) {
    throw InputError("camera_trajectory.json", "has ", trajectory.num_frames(),
                     " frames, the capture's video ", N);
  }
  if (association.num_frames != N) {
    throw InputError(kAssociationFileName, "has ", association.num_frames,
                     " frames, the capture's video ", N);
  }
  VIPCAP_CHECK(static_cast<int>(frames.size()) == N, "detections: ", frames.size(), " frames");
  VIPCAP_CHECK(!inertial.empty(), "fusion stage needs at least one wearer");

  FusionStageOutput out;
  out.link = ResolveCameraLink(options.link, trajectory);
  const FusionCamera camera = MakeFusionCamera(trajectory, out.link, capture.video_rate_hz);
  // Surface keypoints of the detections' format: (row in the detection, name).
  std::vector<std::pair<int, std::string>> surface_rows;
  const std::vector<std::string> wanted = SplitNameList(options.surface_keypoints);
  const std::vector<std::string>& names = KeypointNames(association.source_format);
  for (int k = 0; k < static_cast<int>(names.size()); ++k) {
    if (std::find(wanted.begin(), wanted.end(), names[k]) != wanted.end()) {
      surface_rows.push_back({k, names[k]});
    }
  }
  FusionInputs in;
  in.setups.reserve(inertial.size());
  for (const InertialStageOutput* wearer : inertial) {
    AddFusionPerson(capture, wearer, association, frames, surface_rows, &in, &out);
  }
  const PosePrior prior = LoadPosePrior(options.prior);
  Progress::Message(kStage, StrCat(in.persons.size(), " wearer(s), ", N, " video frames, camera link ",
                                   CameraLinkName(out.link), " (trajectory: ", trajectory.method,
                                   trajectory.metric ? ", metric" : ", not metric", ")"),
                    quiet);
  out.fusion = SolveFusion(in.persons, camera, prior, options.fusion, quiet);
  FitShapesAndSolveAgain(options, camera, prior, quiet, &in, &out);
  EstimateKeypointOffsetsAndSolveAgain(options, camera, prior, quiet, &in, &out);
  FillFusionResult(capture, inertial, trajectory, association, frames, in, quiet, &out);
  return out;
}

TimeOffsetResult EstimateCaptureTimeOffset(const Capture& capture, const TimeOffsetOptions& options,
                                           bool quiet) {
  if (!capture.video || !capture.detections) {
    throw InputError(capture.ManifestPath(), "video_time_offset_s: estimating it needs the video's detections");
  }
  std::vector<TimeOffsetWearer> wearers;
  for (size_t p = 0; p < capture.persons.size(); ++p) {
    const CapturePerson& person = capture.persons[p];
    const ImuRecording imu = ReadCaptureImu(capture, static_cast<int>(p));
    TimeOffsetWearer w;
    w.person = person.id;
    for (const CaptureSensor& s : person.sensors) {
      int proximal = -1, distal = -1;
      if (s.role != SensorRole::kTracking || !LimbSegmentOfBone(s.bone_joint, &proximal, &distal)) continue;
      const ImuSensorData* d = imu.Find(s.name);
      if (d != nullptr && d->num_samples() > 1) w.limbs.push_back(LimbImuSignalFromSensor(*d, s.bone_joint));
    }
    wearers.push_back(w);
  }
  const std::vector<FrameDetections> frames = ReadCaptureDetections(capture);
  DetectionSequence detections(frames.size());
  for (size_t f = 0; f < frames.size(); ++f) {
    for (const PersonKeypoints& k : frames[f].people) {
      detections[f].push_back(DetectionToSmplJoints(k.keypoints, capture.detections->format));
    }
  }
  std::vector<KeypointTrack> tracks;
  for (const Tracklet& t : BuildTracklets(detections)) {
    KeypointTrack track;
    for (int i = 0; i < t.size(); ++i) {
      track.frames.push_back(t.frames[i]);
      track.keypoints.push_back(detections[t.frames[i]][t.detections[i]]);
    }
    tracks.push_back(std::move(track));
  }
  Progress::Message(kStage, StrCat("estimating the video time offset from ", tracks.size(),
                                   " tracklets and ", wearers.size(), " wearer(s)"),
                    quiet);
  return EstimateTimeOffset(wearers, tracks, capture.video_rate_hz, options);
}

}  // namespace vipcap
