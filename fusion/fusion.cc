#include "fusion/fusion.h"

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <limits>
#include <memory>

#include <ceres/ceres.h>

#include "core/error.h"
#include "core/name_list.h"
#include "core/progress.h"
#include "core/rotation.h"
#include "body/surface_keypoints.h"
#include "fusion/camera_terms.h"
#include "fusion/fusion_builder.h"
#include "fusion/reprojection_cost.h"
#include "fusion/state_frames.h"
#include "inertial/banded_lm.h"
#include "inertial/body_kinematics.h"
#include "inertial/rotation_manifold.h"
#include "inertial/sip_terms.h"

namespace vipcap {

namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kDeg = kPi / 180.0;

double Seconds(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

void SetCameraBlock(const Eigen::Matrix4d& cam_from_traj, double* block) {
  const Eigen::Matrix3d r = cam_from_traj.topLeftCorner<3, 3>();
  Eigen::Map<Eigen::Vector3d> omega(block), t(block + 3);
  omega = LogSO3(r);
  t = cam_from_traj.topRightCorner<3, 1>();
}

Eigen::Matrix4d CameraFromBlock(const double* block) {
  Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
  m.topLeftCorner<3, 3>() = ExpSO3(Eigen::Vector3d(Eigen::Map<const Eigen::Vector3d>(block)));
  m.topRightCorner<3, 1>() = Eigen::Map<const Eigen::Vector3d>(block + 3);
  return m;
}

void SetSimBlock(const Similarity3& s, double* block) {
  block[0] = std::log(s.scale);
  Eigen::Map<Eigen::Vector3d> phi(block + 1), u(block + 4);
  phi = LogSO3(s.rotation);
  u = s.translation;
}

Similarity3 SimFromBlock(const double* block) {
  Similarity3 s;
  s.scale = std::exp(block[0]);
  s.rotation = ExpSO3(Eigen::Vector3d(Eigen::Map<const Eigen::Vector3d>(block + 1)));
  s.translation = Eigen::Map<const Eigen::Vector3d>(block + 4);
  return s;
}

// Pixel of a world point through (cam, sim); false if behind the camera.
bool ProjectWorld(const CameraModel& model, const double* cam, const double* sim,
                  const Eigen::Vector3d& x_in_world, Eigen::Vector2d* pixel) {
  const Similarity3 s = SimFromBlock(sim);
  const Eigen::Matrix4d c = CameraFromBlock(cam);
  const Eigen::Vector3d x_cam = c.topLeftCorner<3, 3>() * (s * x_in_world) + c.topRightCorner<3, 1>();
  if (!(x_cam.z() > 1e-6)) return false;
  *pixel = model.Project<double>(x_cam);
  return true;
}

double OrientationRmsDeg(const BodySetup& setup, const SipMeasurements& m, const BodySequence& state,
                         const HeadingDrift* heading) {
  double sum = 0.0;
  int n = 0;
  FrameKinematics fk;
  for (int t = 0; t < m.num_frames; ++t) {
    ComputeFrameKinematics(setup, state.pose_at(t), state.trans_at(t), false, &fk);
    for (int s = 0; s < setup.num_sensors(); ++s) {
      if (!m.valid[s][t]) continue;
      Eigen::Matrix3d measured = m.global_from_sensor[s][t];
      if (heading) {
        measured = ExpSO3(Eigen::Vector3d(0.0, heading->At(s, t), 0.0)) * measured;
      }
      const Eigen::Matrix3d est = fk.world_rotation[setup.sensors[s].bone] * m.bone_from_sensor[s];
      sum += std::pow(LogSO3(Eigen::Matrix3d(est * measured.transpose())).norm() / kDeg, 2);
      ++n;
    }
  }
  return n ? std::sqrt(sum / n) : 0.0;
}

// FusionOptions::verbose: one line per LM iteration on stderr.
class StderrIterationLog final : public ceres::IterationCallback {
 public:
  ceres::CallbackReturnType operator()(const ceres::IterationSummary& s) override {
    std::fprintf(stderr,
                 "[fusion] iteration %3d  cost %.6e  decrease %+.3e  |gradient| %.3e  |step| %.3e  "
                 "rho %.3f  radius %.2e  %s\n",
                 s.iteration, s.cost, s.cost_change, s.gradient_max_norm, s.step_norm,
                 s.relative_decrease, s.trust_region_radius, s.step_is_successful ? "" : "(rejected)");
    return ceres::SOLVER_CONTINUE;
  }
};

}  // namespace

const char* CameraLinkName(CameraLink link) {
  switch (link) {
    case CameraLink::kWorld: return "world";
    case CameraLink::kRigid: return "rigid";
    case CameraLink::kSimilarity: return "similarity";
  }
  return "?";
}

bool FusionOptions::Check(std::string* problem) const {
  auto fail = [&](const std::string& what) {
    if (problem) *problem = what;
    return false;
  };
  if (!(orientation_sigma_deg > 0)) return fail("orientation_sigma_deg must be > 0");
  if (!(acceleration_sigma_mps2 > 0)) return fail("acceleration_sigma_mps2 must be > 0");
  if (!(prior_weight >= 0)) return fail("prior_weight must be >= 0");
  if (!(limit_sigma_rad > 0)) return fail("limit_sigma_rad must be > 0");
  if (!(velocity_sigma_mps > 0)) return fail("velocity_sigma_mps must be > 0");
  if (!(reprojection_sigma_px > 0)) return fail("reprojection_sigma_px must be > 0");
  if (!(reprojection_huber > 0)) return fail("reprojection_huber must be > 0");
  if (!(min_keypoint_confidence >= 0 && min_keypoint_confidence < 1))
    return fail("min_keypoint_confidence must be in [0, 1)");
  if (!(heading_smoothness_interval_s > 0)) return fail("heading_smoothness_interval_s must be > 0");
  if (!(heading_smoothness_deg > 0)) return fail("heading_smoothness_deg must be > 0");
  if (!(heading_prior_deg > 0)) return fail("heading_prior_deg must be > 0");
  if (heading_sensors.empty()) return fail("heading_sensors must be observed, all or sensor names");
  if (!(heading_min_detected_fraction >= 0 && heading_min_detected_fraction <= 1))
    return fail("heading_min_detected_fraction must be in [0, 1]");
  if (!(camera_rotation_sigma_deg > 0)) return fail("camera_rotation_sigma_deg must be > 0");
  if (!(camera_position_sigma_m > 0)) return fail("camera_position_sigma_m must be > 0");
  if (iterations < 0) return fail("iterations must be >= 0");
  if (num_threads < 1) return fail("num_threads must be >= 1");
  std::string sub;
  if (!alignment.Check(&sub)) return fail("alignment." + sub);
  if (!video_start.Check(&sub)) return fail("video_start." + sub);
  if (!uncertainty.Check(&sub)) return fail("uncertainty." + sub);
  return true;
}

std::string FusionSummary::BriefReport() const {
  std::string s = StrCat("fusion: ", iterations, " iterations (", solver, "), cost ", initial_cost,
                         " -> ", final_cost, ", ", solve_s, " s");
  for (const auto& p : persons) {
    s += StrCat("; ", p.id, ": 2D RMS ", p.reprojection_rms_px_initial, " -> ",
                p.reprojection_rms_px, " px");
  }
  return s;
}

std::string FusionSummary::FullReport() const {
  std::string s = alignment.BriefReport() + "\n" + BriefReport() + "\n";
  s += StrCat("  ", termination, "; parameters ", num_parameters, ", residuals ", num_residuals,
              ", setup ", setup_s, " s\n");
  s += StrCat("  camera change: ", camera_rotation_change_rms_deg, " deg, ",
              camera_position_change_rms_m, " m RMS\n");
  for (const auto& p : persons) {
    s += StrCat("  ", p.id, ": ", p.reprojection_terms, " 2D terms in ", p.frames_with_detection,
                " frames, inlier RMS ", p.reprojection_inlier_rms_px, " px, orientation RMS ",
                p.orientation_rms_deg, " deg, heading drift max ", p.heading_drift_max_deg,
                " deg");
    if (!p.heading_sensors.empty()) {
      s += " (";
      for (size_t k = 0; k < p.heading_sensors.size(); ++k) s += (k ? ", " : "") + p.heading_sensors[k];
      s += ")";
    }
    s += "\n";
  }
  return s;
}

Eigen::Matrix4d MetricCamFromWorld(const Eigen::Matrix4d& cam_from_traj,
                                   const Similarity3& traj_from_world) {
  Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
  const Eigen::Matrix3d rc = cam_from_traj.topLeftCorner<3, 3>();
  m.topLeftCorner<3, 3>() = rc * traj_from_world.rotation;
  m.topRightCorner<3, 1>() =
      (rc * traj_from_world.translation + cam_from_traj.topRightCorner<3, 1>()) /
      traj_from_world.scale;
  return m;
}

// The builder of fusion/fusion_builder.h (internal): the steps SolveFusion calls, in its order.
namespace internal {

// Per sensor of person p: does the video observe its heading? A turn of the sensor's bone about
// the vertical moves the points below it (a joint keypoint below the bone, a surface point of the
// bone or below). One such point fixes the segment's direction but not its twist about it, and a
// hanging forearm's or a head's heading is mostly that twist; so the heading counts as observed
// when at least two distinct points below the bone are detected, each in at least
// `min_fraction` of the frames the person has any detection in (the wrist keypoint alone does
// not observe a forearm sensor's heading; ankle + heel + toes observe a shin's).
std::vector<bool> HeadingObservedSensors(const BodySetup& setup,
                                         const std::vector<ReprojectionRecord>& records, int p,
                                         double min_fraction) {
  std::vector<int> point_joint, point_frames;  // by point: its joint (−1 unseen), frames seen
  std::vector<int> last_frame;
  int num_frames = 0, last_any = -1;
  for (const ReprojectionRecord& r : records) {
    if (r.person != p) continue;
    if (r.point >= static_cast<int>(point_joint.size())) {
      point_joint.resize(r.point + 1, -1);
      point_frames.resize(r.point + 1, 0);
      last_frame.resize(r.point + 1, -1);
    }
    point_joint[r.point] = r.joint;
    if (last_frame[r.point] != r.video_frame) {
      last_frame[r.point] = r.video_frame;
      ++point_frames[r.point];
    }
    if (last_any != r.video_frame) {
      last_any = r.video_frame;
      ++num_frames;
    }
  }
  const BodyModel& model = *setup.model;
  std::vector<bool> observed(setup.num_sensors(), false);
  for (int s = 0; s < setup.num_sensors(); ++s) {
    const int bone = setup.sensors[s].bone;
    // The root's heading is the whole body's: every detected point lies below it, but turning
    // the root also turns all of them, and the hips' twist and the free translation let the
    // solve trade it against the legs' (measured on the demo: the pelvis sensor's estimate went
    // to 12° where the truth was 1.6°, costing 1.3 mm). Named explicitly, it is still estimated.
    if (model.parent(bone) < 0) continue;
    int count = 0;
    for (size_t k = 0; k < point_joint.size(); ++k) {
      const int j = point_joint[k];
      if (j < 0 || point_frames[k] < min_fraction * num_frames) continue;
      const bool surface = static_cast<int>(k) >= kAlignmentJoints;  // turns with its own joint
      const bool moves = model.IsAncestorOrSelf(bone, j) && (surface || j != bone);
      if (moves) ++count;
    }
    observed[s] = count >= 2;
  }
  return observed;
}

void FusionBuilder::StartStates() {
  out.states.reserve(P);
  if (options.use_imu) {
    for (const FusionPerson& p : persons) out.states.push_back(p.initial);
  } else {
    if (camera.link != CameraLink::kWorld) {
      throw Error(StrCat("fusion: video-only fitting (use_imu = false) needs the camera trajectory "
                         "in F^G (link world), not ", CameraLinkName(camera.link),
                         ": video alone cannot tell gravity; set fusion.link to \"world\" if the "
                         "trajectory is in the IMU world (vipcap synth's boards, reference cameras)"));
    }
    for (const FusionPerson& p : persons) {
      const VideoStart v = VideoOnlyStart(*p.setup, p.initial.num_frames, p.state_frame, p.keypoints,
                                          camera.cam_from_traj, camera.valid,
                                          camera.camera.camera_matrix, camera.camera.distortion,
                                          camera.video_rate_hz, options.video_start);
      Progress::Message("fusion", StrCat(p.id, ": video-only start from ", v.frames_used,
                                         " frames, 2D RMS ", v.rms_px, " px"), quiet);
      out.states.push_back(v.state);
    }
  }
}

// Stage 2: the camera's link to the IMU world and each person's translation offsets.
void FusionBuilder::LinkCamera() {
  std::vector<AlignmentObservation> observations;
  std::vector<std::vector<JointMatrix24>> sip_joints(P);
  for (int p = 0; p < P; ++p) {
    const FusionPerson& person = persons[p];
    FrameKinematics fk;
    sip_joints[p].assign(num_video, JointMatrix24::Zero());
    for (int f = 0; f < num_video; ++f) {
      const int t = person.state_frame[f];
      if (t < 0 || t >= person.initial.num_frames) continue;
      ComputeFrameKinematics(*person.setup, out.states[p].pose_at(t), out.states[p].trans_at(t),
                             false, &fk);
      for (int j = 0; j < kAlignmentJoints; ++j) sip_joints[p][f].row(j) = fk.joint_position[j].transpose();
      if (!(person.keypoints[f].col(2).maxCoeff() > 0.0)) continue;
      AlignmentObservation obs;
      obs.person = p;
      obs.video_frame = f;
      obs.joints_in_world = sip_joints[p][f];
      obs.keypoints = person.keypoints[f];
      observations.push_back(obs);
    }
  }
  const bool estimate_rotation = camera.link != CameraLink::kWorld;
  const bool estimate_scale = camera.link == CameraLink::kSimilarity;
  if (camera.traj_from_world) {  // warm start: the states are already aligned
    summary.alignment.ok = true;
    summary.alignment.traj_from_world = *camera.traj_from_world;
    summary.alignment.person_observations.assign(P, 0);
  } else {
    summary.alignment = AlignCameraToBodies(observations, P, camera.cam_from_traj, camera.valid,
                                            camera.camera.camera_matrix, camera.camera.distortion,
                                            estimate_rotation, estimate_scale, camera.video_rate_hz,
                                            options.alignment);
  }
  if (!summary.alignment.ok) {
    throw Error(StrCat("fusion: cannot link the camera to the IMU wearers: ",
                       summary.alignment.reason));
  }
  Progress::Message("fusion", camera.traj_from_world ? std::string("warm start: no alignment")
                                                     : summary.alignment.BriefReport(), quiet);
  // Offsets per video frame → per state frame: linear in state time between the state frames
  // that video frames map to, held before the first and after the last.
  for (int p = 0; p < P; ++p) {
    const FusionPerson& person = persons[p];
    const auto& off = summary.alignment.person_offset[p];
    if (summary.alignment.person_observations[p] == 0) continue;
    const std::vector<StateFrameBlend> blend =
        BlendVideoToStateFrames(person.state_frame, {}, person.initial.num_frames);
    for (int t = 0; t < static_cast<int>(blend.size()); ++t) {
      const StateFrameBlend& b = blend[t];
      const Eigen::Vector3d o = (1.0 - b.weight) * off[b.first] + b.weight * off[b.second];
      Eigen::Map<Eigen::Vector3d>(out.states[p].trans_at(t)) += o;
    }
  }
}

// Stage 3: the kinematics caches and the Ceres problem they serve.
void FusionBuilder::CreateProblem() {
  for (int p = 0; p < P; ++p) {
    caches.push_back(std::make_unique<KinematicsCache>(*persons[p].setup, &out.states[p],
                                                       options.num_threads));
    cache_ptrs.push_back(caches.back().get());
  }
  callback = std::make_unique<CompositeCallback>(cache_ptrs);
  ceres::Problem::Options problem_options;
  problem_options.evaluation_callback = callback.get();
  problem_options.loss_function_ownership = ceres::TAKE_OWNERSHIP;
  problem_options.manifold_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  problem = std::make_unique<ceres::Problem>(problem_options);
}

// The heading-drift knots and the sensors heading_sensors names.
void FusionBuilder::PrepareHeadingDrift() {
  out.heading.clear();
  for (int p = 0; p < P; ++p) {
    out.heading.push_back(HeadingDrift::Zero(options.heading_per_person ? 1 : persons[p].setup->num_sensors(),
                                             persons[p].measurements.num_frames, 1));
  }
  // "observed" and "all" are keywords; anything else lists sensors by name.
  heading_all = options.heading_sensors == "all";
  heading_observed = options.heading_sensors == "observed";
  heading_sensors = heading_all || heading_observed ? std::vector<std::string>{}
                                                    : SplitNameList(options.heading_sensors);
  std::vector<std::string> known;  // every wearer's sensor names, once each
  for (const FusionPerson& person : persons) {
    for (const BodySensor& sensor : person.setup->sensors) {
      if (std::find(known.begin(), known.end(), sensor.name) == known.end()) known.push_back(sensor.name);
    }
  }
  for (const std::string& name : heading_sensors) {
    if (std::find(known.begin(), known.end(), name) != known.end()) continue;
    std::string list;
    for (const std::string& k : known) list += (list.empty() ? "" : ", ") + k;
    throw Error(StrCat("fusion.heading_sensors: '", name, "' is no wearer's sensor (", list,
                       "; or \"observed\", \"all\")"));
  }
}

// The camera (6 per frame) and similarity (7) blocks.
void FusionBuilder::PrepareCameraBlocks() {
  cam_blocks.resize(num_video);
  for (int f = 0; f < num_video; ++f) SetCameraBlock(camera.cam_from_traj[f], cam_blocks[f].data());
  SetSimBlock(summary.alignment.traj_from_world, sim_block.data());
}

// Surface keypoints as points fixed in their dominant joint's frame, at each person's shape.
void FusionBuilder::PrepareSurfacePoints() {
  surface_points.resize(P);
  for (int p = 0; p < P; ++p) {
    const BodySetup& setup = *persons[p].setup;
    for (int v : persons[p].surface_vertices) {
      const int j = DominantJoint(*setup.model, v);
      const Eigen::Vector3d rest_joint(setup.rest_joints[3 * j], setup.rest_joints[3 * j + 1],
                                       setup.rest_joints[3 * j + 2]);
      surface_points[p].push_back({j, ShapedRestVertex(*setup.model, v, setup.betas) - rest_joint});
    }
  }
}

// The 2D observations: joints, then surface points, per person and video frame.
void FusionBuilder::CollectReprojectionRecords() {
  for (int p = 0; p < P; ++p) {
    const FusionPerson& person = persons[p];
    for (int f = 0; f < num_video; ++f) {
      const int t = person.state_frame[f];
      if (!camera.valid[f] || t < 0 || t >= person.initial.num_frames) continue;
      for (int j = 0; j < kAlignmentJoints; ++j) {
        const double conf = person.keypoints[f](j, 2);
        if (!(conf >= options.min_keypoint_confidence) || conf <= 0.0) continue;
        const Eigen::Vector2d px(person.keypoints[f](j, 0), person.keypoints[f](j, 1));
        if (!px.allFinite()) continue;
        // Joints whose position no parameter moves are still informative (translation, camera).
        const Eigen::Vector3d offset =
            person.keypoint_offsets.empty() ? Eigen::Vector3d::Zero() : person.keypoint_offsets[j];
        records.push_back({p, f, t, j, px, std::min(1.0, conf), offset, j});
      }
      if (f >= static_cast<int>(person.surface_keypoints.size())) continue;
      const auto& surface = person.surface_keypoints[f];
      for (int k = 0; k < surface.rows(); ++k) {
        const double conf = surface(k, 2);
        if (!(conf >= options.min_keypoint_confidence) || conf <= 0.0) continue;
        const Eigen::Vector2d px(surface(k, 0), surface(k, 1));
        if (!px.allFinite()) continue;
        records.push_back({p, f, t, surface_points[p][k].joint, px, std::min(1.0, conf),
                           surface_points[p][k].offset, kAlignmentJoints + k});
      }
    }
  }
}

// Per person, the families of terms in this order (the residual blocks' order is the solver's:
// keep it). A new family: one function and one line here.
void FusionBuilder::AddPersonTerms() {
  for (int p = 0; p < P; ++p) {
    AddPoseBlocks(p);
    SelectHeadingSensors(p);
    AddInertialTerms(p);
    AddPriorTerms(p);
    AddSmoothnessTerms(p);
    AddPoseAccelerationTerms(p);
    AddHeadingDriftTerms(p);
    HoldTranslationGauge(p);
  }
}

HeadingDrift* FusionBuilder::DriftOf(int p) {
  return options.estimate_heading_drift && options.use_imu ? &out.heading[p] : nullptr;
}

// Every active joint's rotation (on the multiplicative manifold by option) and the translation,
// per frame.
void FusionBuilder::AddPoseBlocks(int p) {
  BodySequence* state = &out.states[p];
  for (int t = 0; t < persons[p].measurements.num_frames; ++t) {
    for (int j : persons[p].setup->ActiveJoints()) {
      problem->AddParameterBlock(state->joint_at(t, j), 3,
                                 options.multiplicative_rotation_steps ? &rotation_manifold : nullptr);
    }
    problem->AddParameterBlock(state->trans_at(t), 3);
  }
}

// heading_sensors: the sensors not estimated lose their knots (δ = 0: no heading blocks, no
// terms); the estimated ones' names go to heading_estimated[p]. One drift per person keeps its row.
void FusionBuilder::SelectHeadingSensors(int p) {
  // Sized here, after the knots exist: an allocation before them would move them in memory,
  // and the uncertainty's order of the blocks it does not own follows their addresses.
  heading_estimated.resize(P);
  HeadingDrift* drift = DriftOf(p);
  if (!drift || options.heading_per_person) return;
  const BodySetup& setup = *persons[p].setup;
  const std::vector<bool> observed =
      heading_observed ? HeadingObservedSensors(setup, records, p, options.heading_min_detected_fraction)
                       : std::vector<bool>();
  for (int s = 0; s < drift->num_sensors(); ++s) {
    const std::string& name = setup.sensors[s].name;
    const bool estimated =
        heading_all || (heading_observed && observed[s]) ||
        std::find(heading_sensors.begin(), heading_sensors.end(), name) != heading_sensors.end();
    if (estimated) {
      heading_estimated[p].push_back(name);
    } else {
      drift->knots[s].clear();
    }
  }
}

// SIP's orientation and acceleration terms, with the heading correction (use_imu).
void FusionBuilder::AddInertialTerms(int p) {
  if (!options.use_imu) return;
  const FusionPerson& person = persons[p];
  HeadingDrift* drift = DriftOf(p);
  AddOrientationTerms(*caches[p], person.measurements, options.orientation_sigma_deg * kDeg,
                      &out.states[p], problem.get(), drift);
  AddAccelerationTerms(*caches[p], person.measurements, options.acceleration_sigma_mps2, true,
                       &out.states[p], problem.get(), drift);
}

// The pose prior and the soft joint limits.
void FusionBuilder::AddPriorTerms(int p) {
  AddPosePriorTerms(*persons[p].setup, prior, options.prior_weight, options.limit_sigma_rad,
                    &out.states[p], problem.get());
}

// Translation smoothness between consecutive frames.
void FusionBuilder::AddSmoothnessTerms(int p) {
  AddTranslationSmoothnessTerms(persons[p].measurements.rate_hz, options.velocity_sigma_mps,
                                &out.states[p], problem.get());
}

// The joints' angular-acceleration prior (pose_acceleration_sigma_radps2 > 0).
void FusionBuilder::AddPoseAccelerationTerms(int p) {
  if (!(options.pose_acceleration_sigma_radps2 > 0.0)) return;
  vipcap::AddPoseAccelerationTerms(*persons[p].setup, persons[p].measurements.rate_hz,
                                   options.pose_acceleration_sigma_radps2, &out.states[p],
                                   problem.get());
}

// Per frame: the curvature and gauge priors of FusionOptions, scaled from h to Δ; each
// estimated sensor's first knot held (heading_anchor_first_knot).
void FusionBuilder::AddHeadingDriftTerms(int p) {
  HeadingDrift* drift = DriftOf(p);
  if (!drift) return;
  const double frames_per_interval =
      std::max(1.0, options.heading_smoothness_interval_s * persons[p].measurements.rate_hz);
  vipcap::AddHeadingDriftTerms(
      options.heading_smoothness_deg * kDeg * std::pow(frames_per_interval, -1.5),
      options.heading_prior_deg * kDeg * std::sqrt(frames_per_interval), drift, problem.get());
  if (!options.heading_anchor_first_knot) return;
  for (auto& knots : drift->knots) {
    if (!knots.empty() && problem->HasParameterBlock(&knots[0])) {
      problem->SetParameterBlockConstant(&knots[0]);
    }
  }
}

// A person without any 2D term keeps SIP's translation gauge: frame 0 held.
void FusionBuilder::HoldTranslationGauge(int p) {
  const bool has_2d = std::any_of(records.begin(), records.end(),
                                  [p](const ReprojectionRecord& r) { return r.person == p; });
  if (!has_2d) problem->SetParameterBlockConstant(out.states[p].trans_at(0));
}

// One Huber-robust reprojection term per record, weighted by confidence.
void FusionBuilder::AddReprojectionTerms() {
  cam_used.assign(num_video, false);
  for (const ReprojectionRecord& r : records) {
    // Weight by confidence: σ_eff = σ / √conf.
    ceres::ResidualBlockId id = AddReprojectionTerm(
        *caches[r.person], r.state_frame, r.joint, r.observed, r.confidence,
        options.reprojection_sigma_px, &camera.camera, new ceres::HuberLoss(huber),
        &out.states[r.person], cam_blocks[r.video_frame].data(), sim_block.data(), problem.get(),
        r.offset);
    reprojection_ids.push_back(id);
    cam_used[r.video_frame] = true;
  }
}

// Camera priors (refine_camera) or constant cameras; the similarity's free part by link.
void FusionBuilder::AddCameraTerms() {
  const double scale = summary.alignment.traj_from_world.scale;
  for (int f = 0; f < num_video; ++f) {
    if (!cam_used[f]) continue;
    double* block = cam_blocks[f].data();
    if (options.refine_camera) {
      problem->AddResidualBlock(
          CameraPriorTerm::Create(block, options.camera_rotation_sigma_deg * kDeg,
                                  options.camera_position_sigma_m * scale),
          nullptr, block);
    } else {
      problem->SetParameterBlockConstant(block);
    }
  }
  if (!records.empty()) {
    switch (camera.link) {
      case CameraLink::kWorld:
        problem->SetParameterBlockConstant(sim_block.data());
        break;
      case CameraLink::kRigid:
        problem->SetManifold(sim_block.data(), new ceres::SubsetManifold(7, {0, 4, 5, 6}));
        break;
      case CameraLink::kSimilarity:
        problem->SetManifold(sim_block.data(), new ceres::SubsetManifold(7, {4, 5, 6}));
        break;
    }
  }
}

// Elimination order: the frames in time order (a frame's heading values with it), then the 7-block.
void FusionBuilder::MakeOrdering() {
  ordering = std::make_shared<ceres::ParameterBlockOrdering>();
  int max_group = 0;
  for (int p = 0; p < P; ++p) {
    BodySequence* state = &out.states[p];
    for (int t = 0; t < state->num_frames; ++t) {
      for (int j : persons[p].setup->ActiveJoints()) ordering->AddElementToGroup(state->joint_at(t, j), t);
      ordering->AddElementToGroup(state->trans_at(t), t);
    }
    max_group = std::max(max_group, state->num_frames);
  }
  for (int f = 0; f < num_video; ++f) {
    if (!cam_used[f]) continue;
    int group = 0;
    for (int p = 0; p < P; ++p) group = std::max(group, persons[p].state_frame[f]);
    ordering->AddElementToGroup(cam_blocks[f].data(), std::max(0, group));
  }
  const int last_group = max_group + 1;
  if (options.estimate_heading_drift) {  // one value per frame: in the frame's group
    for (int p = 0; p < P; ++p) {
      for (auto& knots : out.heading[p].knots) {
        for (size_t t = 0; t < knots.size(); ++t) {
          if (problem->HasParameterBlock(&knots[t])) ordering->AddElementToGroup(&knots[t], static_cast<int>(t));
        }
      }
    }
  }
  if (!records.empty()) ordering->AddElementToGroup(sim_block.data(), last_group);
}

// RMS of the reprojection residuals in pixels (before the loss), per person (and of the
// inliers, within the Huber threshold). Records are grouped by (person, video frame): the
// frame's kinematics are computed once.
void FusionBuilder::ReprojectionRms(std::vector<double>* per_person, std::vector<double>* per_person_inlier) const {
  std::vector<double> sum(P, 0.0), sum_in(P, 0.0);
  std::vector<int> n(P, 0), n_in(P, 0);
  FrameKinematics fk;
  int fk_person = -1, fk_frame = -1;
  for (const ReprojectionRecord& r : records) {
    if (r.person != fk_person || r.state_frame != fk_frame) {
      ComputeFrameKinematics(*persons[r.person].setup, out.states[r.person].pose_at(r.state_frame),
                             out.states[r.person].trans_at(r.state_frame), false, &fk);
      fk_person = r.person;
      fk_frame = r.state_frame;
    }
    Eigen::Vector2d px;
    if (!ProjectWorld(camera.camera, cam_blocks[r.video_frame].data(), sim_block.data(),
                      fk.joint_position[r.joint] + fk.world_rotation[r.joint] * r.offset,
                      &px)) {
      continue;
    }
    const double e2 = (px - r.observed).squaredNorm();
    sum[r.person] += e2;
    ++n[r.person];
    const double sigma = options.reprojection_sigma_px / std::sqrt(r.confidence);
    if (std::sqrt(e2) <= huber * sigma) {
      sum_in[r.person] += e2;
      ++n_in[r.person];
    }
  }
  per_person->assign(P, 0.0);
  if (per_person_inlier) per_person_inlier->assign(P, 0.0);
  for (int p = 0; p < P; ++p) {
    (*per_person)[p] = n[p] ? std::sqrt(sum[p] / n[p]) : 0.0;
    if (per_person_inlier) (*per_person_inlier)[p] = n_in[p] ? std::sqrt(sum_in[p] / n_in[p]) : 0.0;
  }
}

// The banded solver where the problem has its layout, else Ceres' sparse Cholesky.
void FusionBuilder::Solve() {
  ReprojectionRms(&rms_initial, nullptr);
  summary.setup_s = Seconds(start);
  Progress::Message("fusion", StrCat(records.size(), " 2D terms over ", P, " person(s), ",
                                     problem->NumParameterBlocks(), " parameter blocks; solving"),
                    quiet);

  BandedLayout layout;
  for (int p = 0; p < P; ++p) {
    BodySequence* state = &out.states[p];
    layout.chains.emplace_back(state->num_frames);
    for (int t = 0; t < state->num_frames; ++t) {
      for (int j : persons[p].setup->ActiveJoints()) layout.chains[p][t].push_back(state->joint_at(t, j));
      layout.chains[p][t].push_back(state->trans_at(t));
      if (options.estimate_heading_drift) {
        for (auto& knots : out.heading[p].knots) {
          if (!knots.empty() && problem->HasParameterBlock(&knots[t])) {
            layout.chains[p][t].push_back(&knots[t]);
          }
        }
      }
    }
  }
  if (!records.empty()) layout.border.push_back(sim_block.data());
  std::unique_ptr<BandedLm> banded;
  if (options.solver == SipSolver::kBanded) {
    BandedLmOptions bo;
    bo.max_iterations = options.iterations;
    bo.num_threads = options.num_threads;
    bo.verbose = options.verbose;
    banded = std::make_unique<BandedLm>(problem.get(), callback.get(), layout, bo);
    if (!banded->ok()) {
      Progress::Message("fusion", StrCat("banded solver not applicable (", banded->why(),
                                         "): using Ceres' sparse Cholesky"), quiet);
      banded.reset();
    }
  }

  ceres::Solver::Options solver;
  solver.minimizer_type = ceres::TRUST_REGION;
  solver.trust_region_strategy_type = ceres::LEVENBERG_MARQUARDT;
  solver.linear_solver_type = ceres::SPARSE_NORMAL_CHOLESKY;
  solver.sparse_linear_algebra_library_type = ceres::SUITE_SPARSE;
  solver.linear_solver_ordering = ordering;
  solver.num_threads = options.num_threads;
  solver.max_num_iterations = options.iterations;
  solver.logging_type = ceres::SILENT;
  StderrIterationLog iteration_log;
  if (options.verbose) solver.callbacks.push_back(&iteration_log);
  const auto solve_start = std::chrono::steady_clock::now();
  if (banded) {
    const BandedLmSummary b = banded->Solve();
    summary.solver = "banded";
    summary.iterations = b.iterations;
    summary.initial_cost = b.initial_cost;
    summary.final_cost = b.final_cost;
    summary.termination = b.termination;
    summary.num_parameters = b.num_parameters;
    summary.num_residuals = b.num_residuals;
    summary.residual_s = b.residual_s;
    summary.jacobian_s = b.jacobian_s;
    summary.linear_solver_s = b.linear_solver_s;
  } else {
    ceres::Solver::Summary ceres_summary;
    ceres::Solve(solver, problem.get(), &ceres_summary);
    if (ceres_summary.termination_type == ceres::FAILURE) {
      throw Error(StrCat("fusion: Ceres failed: ", ceres_summary.message));
    }
    summary.solver = "ceres";
    summary.iterations = ceres_summary.num_successful_steps + ceres_summary.num_unsuccessful_steps;
    summary.initial_cost = ceres_summary.initial_cost;
    summary.final_cost = ceres_summary.final_cost;
    summary.termination = ceres_summary.message;
    summary.num_parameters = ceres_summary.num_effective_parameters;
    summary.num_residuals = ceres_summary.num_residuals;
    summary.residual_s = ceres_summary.residual_evaluation_time_in_seconds;
    summary.jacobian_s = ceres_summary.jacobian_evaluation_time_in_seconds;
    summary.linear_solver_s = ceres_summary.linear_solver_time_in_seconds;
  }
  summary.solve_s = Seconds(solve_start);
}

// Joint uncertainty at the state frames the video frames map to (the problem is alive).
void FusionBuilder::EstimateUncertainty() {
  if (options.estimate_uncertainty) {
    std::vector<JointUncertaintyRequest> requests(P);
    for (int p = 0; p < P; ++p) {
      requests[p].setup = persons[p].setup;
      requests[p].state = &out.states[p];
      const int M = out.states[p].num_frames;
      std::vector<char> seen(M, 0);
      for (int t : persons[p].state_frame) {
        if (t >= 0 && t < M && !seen[t]) {
          seen[t] = 1;
          requests[p].frames.push_back(t);
        }
      }
      std::sort(requests[p].frames.begin(), requests[p].frames.end());
    }
    JointUncertaintyOptions uo = options.uncertainty;
    uo.num_threads = options.num_threads;
    std::vector<std::vector<FrameJointUncertainty>> unc;
    std::string why;
    if (ComputeJointUncertainty(problem.get(), requests, uo, &unc, &summary.uncertainty, &why)) {
      out.joint_std_m.assign(P, {});
      for (int p = 0; p < P; ++p) {
        std::vector<const JointMatrix24*> at_state(out.states[p].num_frames, nullptr);
        for (const FrameJointUncertainty& f : unc[p]) at_state[f.frame] = &f.joint_std_m;
        out.joint_std_m[p].assign(num_video, JointMatrix24::Constant(std::numeric_limits<double>::quiet_NaN()));
        for (int f = 0; f < num_video; ++f) {
          const int t = persons[p].state_frame[f];
          if (t >= 0 && t < out.states[p].num_frames && at_state[t]) out.joint_std_m[p][f] = *at_state[t];
        }
      }
      Progress::Message("fusion", summary.uncertainty.BriefReport(), quiet);
    } else {
      summary.uncertainty_error = why;
      Progress::Message("fusion", "no joint uncertainty: " + why, quiet);
    }
  }
}

// Cameras, similarity and per-person statistics into the output.
void FusionBuilder::WriteOutputs() {
  out.traj_from_world = SimFromBlock(sim_block.data());
  out.cam_from_traj.resize(num_video);
  out.cam_from_world.resize(num_video);
  double rot2 = 0.0, pos2 = 0.0;
  int changed = 0;
  for (int f = 0; f < num_video; ++f) {
    out.cam_from_traj[f] = cam_used[f] ? CameraFromBlock(cam_blocks[f].data()) : camera.cam_from_traj[f];
    out.cam_from_world[f] = MetricCamFromWorld(out.cam_from_traj[f], out.traj_from_world);
    if (cam_used[f]) {
      const Eigen::Matrix3d r0 = camera.cam_from_traj[f].topLeftCorner<3, 3>();
      const Eigen::Matrix3d r1 = out.cam_from_traj[f].topLeftCorner<3, 3>();
      rot2 += std::pow(LogSO3(Eigen::Matrix3d(r1 * r0.transpose())).norm() / kDeg, 2);
      const Eigen::Vector3d c0 = -r0.transpose() * camera.cam_from_traj[f].topRightCorner<3, 1>();
      const Eigen::Vector3d c1 = -r1.transpose() * out.cam_from_traj[f].topRightCorner<3, 1>();
      pos2 += ((c1 - c0) / out.traj_from_world.scale).squaredNorm();
      ++changed;
    }
  }
  if (changed) {
    summary.camera_rotation_change_rms_deg = std::sqrt(rot2 / changed);
    summary.camera_position_change_rms_m = std::sqrt(pos2 / changed);
  }
  std::vector<double> rms_final, rms_inlier;
  ReprojectionRms(&rms_final, &rms_inlier);
  for (int p = 0; p < P; ++p) {
    FusionPersonStats st;
    st.id = persons[p].id;
    std::vector<bool> frame_seen(num_video, false);
    for (const auto& r : records) {
      if (r.person != p) continue;
      ++st.reprojection_terms;
      frame_seen[r.video_frame] = true;
    }
    st.frames_with_detection = static_cast<int>(std::count(frame_seen.begin(), frame_seen.end(), true));
    st.reprojection_rms_px_initial = rms_initial[p];
    st.reprojection_rms_px = rms_final[p];
    st.reprojection_inlier_rms_px = rms_inlier[p];
    st.orientation_rms_deg = OrientationRmsDeg(*persons[p].setup, persons[p].measurements,
                                               out.states[p],
                                               options.estimate_heading_drift ? &out.heading[p] : nullptr);
    double max_drift = 0.0;
    for (const auto& knots : out.heading[p].knots) {
      for (double k : knots) max_drift = std::max(max_drift, std::abs(k));
    }
    st.heading_drift_max_deg = max_drift / kDeg;
    st.heading_sensors = heading_estimated[p];
    summary.persons.push_back(st);
  }
  Progress::Message("fusion", summary.BriefReport(), quiet);
}

}  // namespace internal

void CheckFusionInputs(const std::vector<FusionPerson>& persons, const FusionCamera& camera,
                       const FusionOptions& options) {
  std::string problem_text;
  VIPCAP_CHECK(options.Check(&problem_text), "FusionOptions: ", problem_text);
  VIPCAP_CHECK(!persons.empty(), "fusion needs at least one person");
  const int num_video = static_cast<int>(camera.cam_from_traj.size());
  VIPCAP_CHECK(static_cast<int>(camera.valid.size()) == num_video, "camera valid size");
  VIPCAP_CHECK(camera.video_rate_hz > 0.0, "video rate");
  for (const FusionPerson& p : persons) {
    VIPCAP_CHECK(p.setup != nullptr, p.id, ": no setup");
    VIPCAP_CHECK(p.measurements.Check(p.setup->num_sensors(), &problem_text), p.id, ": ", problem_text);
    VIPCAP_CHECK(p.initial.num_frames == p.measurements.num_frames, p.id, ": initial frames");
    VIPCAP_CHECK(static_cast<int>(p.state_frame.size()) == num_video &&
                     static_cast<int>(p.keypoints.size()) == num_video,
                 p.id, ": per-video-frame arrays must have ", num_video, " entries");
    VIPCAP_CHECK(p.surface_keypoints.empty() ||
                     static_cast<int>(p.surface_keypoints.size()) == num_video,
                 p.id, ": surface_keypoints must be empty or have ", num_video, " entries");
    for (const auto& k : p.surface_keypoints) {
      VIPCAP_CHECK(k.rows() == 0 || k.rows() == static_cast<int>(p.surface_vertices.size()),
                   p.id, ": surface_keypoints rows must match surface_vertices");
    }
    VIPCAP_CHECK(p.keypoint_offsets.empty() || static_cast<int>(p.keypoint_offsets.size()) == kAlignmentJoints,
                 p.id, ": keypoint_offsets must be empty or one per joint");
    for (int v : p.surface_vertices) {
      VIPCAP_CHECK(v >= 0 && v < p.setup->model->num_vertices(), p.id, ": surface vertex ", v);
    }
  }
}

FusionOutput SolveFusion(const std::vector<FusionPerson>& persons, const FusionCamera& camera,
                         const PosePrior& prior, const FusionOptions& options, bool quiet) {
  CheckFusionInputs(persons, camera, options);
  internal::FusionBuilder b(persons, camera, prior, options, quiet);
  b.StartStates();
  b.LinkCamera();
  b.CreateProblem();
  b.PrepareHeadingDrift();
  b.PrepareCameraBlocks();
  b.PrepareSurfacePoints();
  b.CollectReprojectionRecords();
  b.AddPersonTerms();
  b.AddReprojectionTerms();
  b.AddCameraTerms();
  b.MakeOrdering();
  b.Solve();
  b.EstimateUncertainty();
  b.WriteOutputs();
  return b.TakeOutput();
}

}  // namespace vipcap