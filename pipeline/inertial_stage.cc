#include "pipeline/inertial_stage.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <limits>
#include <sstream>

#include <nlohmann/json.hpp>

#include "body/model_io.h"
#include "core/error.h"
#include "core/npy.h"
#include "core/progress.h"
#include "core/rotation.h"
#include "core/file_util.h"
#include "inertial/body_kinematics.h"
#include "inertial/pose_prior.h"

namespace vipcap {

namespace {

constexpr double kRadToDeg = 180.0 / rotation_internal::kPi;
constexpr const char* kStage = "sip";

double AngleDeg(const Eigen::Matrix3d& a, const Eigen::Matrix3d& b) {
  return LogSO3(Eigen::Matrix3d(a.transpose() * b)).norm() * kRadToDeg;
}

std::string GenderCode(const std::string& gender) {
  if (gender == "male") return "m";
  if (gender == "female") return "f";
  return "n";
}

nlohmann::json MatrixJson(const Eigen::Matrix3d& m) {
  nlohmann::json rows = nlohmann::json::array();
  for (int r = 0; r < 3; ++r) rows.push_back({m(r, 0), m(r, 1), m(r, 2)});
  return rows;
}

bool ParseDouble(const std::string& text, double* value) {
  if (text.empty()) return false;
  char* end = nullptr;
  *value = std::strtod(text.c_str(), &end);
  return end == text.c_str() + text.size() && std::isfinite(*value);
}

// The reference's first `seconds` as a calibration segment (frame k at t0 + k / 60 s).
ReferenceMotion ReferenceSegment(const Capture& capture, int person, double t0, double seconds) {
  const std::string path = capture.Resolve(capture.reference);
  const Result ref = ReadResult(path);
  if (person >= ref.num_persons()) {
    throw InputError(path, "has ", ref.num_persons(), " person(s); the reference motion of person ",
                     person, " (manifest order) is needed for --calib reference");
  }
  const PoseMatrix& poses = ref.poses_60Hz[person];
  ReferenceMotion motion;
  for (int k = 0; k < poses.rows(); ++k) {
    const double t = t0 + k / kPw3dImuRateHz;
    if (t > t0 + seconds + 1e-9) break;
    Eigen::VectorXd pose = poses.row(k).transpose();
    motion.time_s.push_back(t);
    motion.valid.push_back(pose.allFinite());
    motion.poses.push_back(pose.allFinite() ? pose : Eigen::VectorXd::Zero(kSmplNumPoseParams));
  }
  if (motion.time_s.size() < 2) {
    throw InputError(path, "poses_60Hz: ", poses.rows(), " frames; a calibration segment of ",
                     seconds, " s needs at least 2");
  }
  return motion;
}

}  // namespace

const char* CalibrationSourceName(CalibrationSource source) {
  return source == CalibrationSource::kDeclared ? "declared" : "reference";
}

bool InertialStageOptions::Check(std::string* problem) const {
  auto fail = [&](const std::string& what) {
    if (problem != nullptr) *problem = what;
    return false;
  };
  if (!(rate_hz > 0.0) || !std::isfinite(rate_hz)) return fail(StrCat("rate_hz = ", rate_hz));
  if (calibration_source == CalibrationSource::kCaptureReference &&
      !(reference_seconds > 0.0 && std::isfinite(reference_seconds))) {
    return fail(StrCat("reference_seconds = ", reference_seconds, " must be > 0"));
  }
  std::string why;
  if (calibration_source == CalibrationSource::kDeclared && !calibration.Check(&why)) {
    return fail(StrCat("calibration: ", why));
  }
  if (!sip.Check(&why)) return fail(StrCat("sip: ", why));
  if (prior.empty()) return fail("prior: empty (\"default\" or a prior JSON)");
  if (!resample.Check()) return fail("resample: max_gap_periods must be > 0");
  return true;
}

SipResidualStats ComputeSipResidualStats(const BodySetup& setup, const SipMeasurements& m,
                                         const BodySequence& state) {
  SipResidualStats stats;
  const int S = setup.num_sensors();
  std::vector<FrameKinematics> k(m.num_frames);
  for (int t = 0; t < m.num_frames; ++t) {
    ComputeFrameKinematics(setup, state.pose_at(t), state.trans_at(t), false, &k[t]);
  }
  double ori = 0.0, acc = 0.0;
  const double rate2 = m.rate_hz * m.rate_hz;
  for (int s = 0; s < S; ++s) {
    const int bone = setup.sensors[s].bone;
    for (int t = 0; t < m.num_frames; ++t) {
      if (!m.valid[s][t]) continue;
      const double a = AngleDeg(k[t].world_rotation[bone] * m.bone_from_sensor[s],
                                m.global_from_sensor[s][t]);
      ori += a * a;
      ++stats.orientation_samples;
      if (t == 0 || t + 1 == m.num_frames) continue;
      const Eigen::Vector3d predicted = (k[t - 1].sites[s].position - 2.0 * k[t].sites[s].position +
                                         k[t + 1].sites[s].position) * rate2;
      acc += (predicted - m.acc_in_global[s][t]).squaredNorm();
      ++stats.acceleration_samples;
    }
  }
  if (stats.orientation_samples > 0) stats.orientation_rms_deg = std::sqrt(ori / stats.orientation_samples);
  if (stats.acceleration_samples > 0) {
    stats.acceleration_rms_mps2 = std::sqrt(acc / stats.acceleration_samples);
  }
  return stats;
}

int FindCapturePerson(const Capture& capture, const std::string& person_id) {
  std::string ids;
  for (size_t p = 0; p < capture.persons.size(); ++p) {
    if (capture.persons[p].id == person_id) return static_cast<int>(p);
    ids += (p ? ", " : "") + capture.persons[p].id;
  }
  if (person_id.empty()) {
    if (capture.persons.size() == 1) return 0;
    throw InputError(capture.ManifestPath(), capture.persons.size(),
                     " persons (", ids, "): say which one (--person ID)");
  }
  throw InputError(capture.ManifestPath(), "no person '", person_id, "' (persons: ", ids, ")");
}

namespace {

// The person's body model and tracking sensors (out->sensors: their names, manifest order).
std::shared_ptr<const BodyModel> TrackingSensors(const Capture& capture, int p,
                                                 std::vector<BodySensor>* body_sensors,
                                                 std::vector<CalibrationSensor>* calib_sensors,
                                                 InertialStageOutput* out) {
  const CapturePerson& person = capture.persons[p];
  const std::string model_spec =
      person.body_model == "builtin" ? person.body_model : capture.Resolve(person.body_model);
  std::shared_ptr<const BodyModel> model = LoadBodyModel(model_spec);
  CheckCaptureBodyModel(capture, p, *model);
  for (const CaptureSensor& s : person.sensors) {
    if (s.role != SensorRole::kTracking) continue;
    BodySensor b;
    b.name = s.name;
    b.bone = s.bone_joint;
    b.vertex = s.site_vertex >= 0 ? s.site_vertex : model->Landmark(s.site);
    body_sensors->push_back(b);
    calib_sensors->push_back({s.name, s.bone_joint});
    out->sensors.push_back(s.name);
  }
  if (body_sensors->empty()) {
    throw InputError(capture.ManifestPath(), "person '", person.id,
                     "' has no sensor with role tracking");
  }

  return model;
}

// The tracking sensors' IMU data resampled onto one clock from their first sample (t0 and the
// masked count into *out).
ImuRecording ReadTrackingImu(const Capture& capture, int p, const InertialStageOptions& options, bool quiet,
                             InertialStageOutput* out) {
  const CapturePerson& person = capture.persons[p];
  Progress::Message(kStage, StrCat("person '", person.id, "': reading ", person.imu), quiet);
  const ImuRecording raw = ReadCaptureImu(capture, p);
  std::vector<ImuSensorData> tracking;
  double t0 = std::numeric_limits<double>::infinity(), t1 = -t0;
  for (const std::string& name : out->sensors) {
    const ImuSensorData* d = raw.Find(name);
    if (d == nullptr || d->num_samples() == 0) {
      throw InputError(capture.Resolve(person.imu), "no samples for tracking sensor '", name, "'");
    }
    tracking.push_back(*d);
    t0 = std::min(t0, d->time_s.front());
    t1 = std::max(t1, d->time_s.back());
  }
  ImuRecording imu;
  imu.source = raw.source;
  imu.sensors = ResampleImu(tracking, options.rate_hz, t0, t1, options.resample);
  const int M = imu.sensors[0].num_samples();
  if (M < 3) {
    throw InputError(capture.Resolve(person.imu), "only ", M, " samples at ", options.rate_hz,
                     " Hz over [", t0, ", ", t1, "] s; SIP needs at least 3");
  }
  out->first_frame_time_s = t0;
  out->masked_samples = imu.num_invalid();
  Progress::Message(kStage, StrCat(out->sensors.size(), " tracking sensors, ", M, " frames at ",
                                   options.rate_hz, " Hz from t0 = ", t0, " s, ",
                                   out->masked_samples, " masked samples"),
                    quiet);

  return imu;
}

// The calibration's options: the declared ones, or the reference motion's segment from t0.
ImuCalibrationOptions CalibrationFor(const Capture& capture, int p, const InertialStageOptions& options,
                                     double t0, bool quiet) {
  std::string why;
  ImuCalibrationOptions calib = options.calibration;
  if (options.calibration_source == CalibrationSource::kCaptureReference) {
    if (capture.reference.empty()) {
      throw InputError(capture.ManifestPath(),
                       "has no reference: declare the calibration (pose and heading) instead");
    }
    calib.heading = HeadingSource::kReferenceMotion;
    calib.reference_motion = ReferenceSegment(capture, p, t0, options.reference_seconds);
    if (!calib.Check(&why)) throw Error(StrCat("calibration options: ", why));
  }
  Progress::Message(kStage, StrCat("calibrating (heading from ", HeadingSourceName(calib.heading),
                                   calib.heading == HeadingSource::kReferenceMotion
                                       ? std::string()
                                       : StrCat(", ", ReferencePoseKindName(calib.pose), " at ",
                                                calib.pose_time_s, " s"),
                                   ")"),
                    quiet);
  return calib;
}

// The person's result in 3DPW's keys (identity cameras: no video fitted here).
void FillInertialResult(const Capture& capture, const CapturePerson& person, const BodyModel& model,
                        const BodySetup& setup, const SipMeasurements& m, const BodySequence& state,
                        const InertialStageOptions& options, double t0, bool quiet,
                        InertialStageOutput* out) {
  std::string why;
  const int M = state.num_frames;
  Result& r = out->result;
  r.sequence = std::filesystem::path(capture.folder).lexically_normal().filename().string();
  if (r.sequence.empty()) r.sequence = person.id;
  r.genders = {GenderCode(person.gender)};
  r.betas = Eigen::MatrixXd::Zero(1, std::max(1, model.num_betas()));
  for (size_t b = 0; b < person.betas.size() && static_cast<int>(b) < r.betas.cols(); ++b) {
    r.betas(0, b) = person.betas[b];
  }
  std::vector<bool> all_valid(M, true);
  for (int t = 0; t < M; ++t) {
    for (int s = 0; s < setup.num_sensors(); ++s) all_valid[t] = all_valid[t] && m.valid[s][t];
  }
  // Video frames (or the IMU frames themselves).
  const VideoSampling sampling = SampleVideoFrames(capture, t0, options.rate_hz, M);
  const int N = static_cast<int>(sampling.img_frame_ids.size());
  r.img_frame_ids = sampling.img_frame_ids;
  std::vector<bool> frame_valid(N);
  for (int f = 0; f < N; ++f) frame_valid[f] = sampling.inside[f] && all_valid[r.img_frame_ids[f]];
  PersonArrays arrays = StateArrays(setup, state, r.img_frame_ids, kStage, quiet);
  r.poses = {arrays.poses};
  r.trans = {arrays.trans};
  r.poses_60Hz = {arrays.poses60};
  r.trans_60Hz = {arrays.trans60};
  r.joint_positions = {arrays.joints};
  r.cam_poses.assign(N, Eigen::Matrix4d::Identity());
  r.cam_intrinsics = Eigen::Matrix3d::Identity();
  r.poses2d = {std::vector<Pw3dKeypoints>(N, Pw3dKeypoints::Zero())};
  r.campose_valid = {std::vector<bool>(N, false)};
  r.sensor_names = {out->sensors};
  std::vector<Eigen::Matrix3d> gfi, bfs;
  for (const SensorCalibration& c : out->calibration.sensors) {
    gfi.push_back(c.global_from_inertial);
    bfs.push_back(c.bone_from_sensor);
  }
  r.global_from_inertial = {gfi};
  r.bone_from_sensor = {bfs};
  std::vector<double> stats;
  double total = out->summary.setup_s;
  for (const SipPhaseSummary& ph : out->summary.phases) {
    const std::pair<const char*, double> values[] = {
        {"iterations", ph.iterations},        {"initial_cost", ph.initial_cost},
        {"final_cost", ph.final_cost},        {"total_s", ph.total_s},
        {"linear_solver_s", ph.linear_solver_s}, {"jacobian_s", ph.jacobian_s}};
    for (const auto& [name, value] : values) {
      r.residual_names.push_back(StrCat(ph.name, "_", name));
      stats.push_back(value);
    }
    total += ph.total_s;
  }
  r.residual_names.push_back("solve_total_s");
  stats.push_back(total);
  r.residual_names.push_back("orientation_rms_deg");
  stats.push_back(out->residuals.orientation_rms_deg);
  r.residual_names.push_back("acceleration_rms_mps2");
  stats.push_back(out->residuals.acceleration_rms_mps2);
  r.residual_stats = Eigen::Map<const Eigen::MatrixXd>(stats.data(), 1, stats.size());
  r.frame_valid = {frame_valid};
  VIPCAP_CHECK(r.Check(&why), "inertial stage built an inconsistent result: ", why);
}

}  // namespace

InertialStageOutput RunInertialStage(const Capture& capture, const std::string& person_id,
                                     const InertialStageOptions& options, bool quiet,
                                     const BodySequence* given_state) {
  std::string why;
  if (!options.Check(&why)) throw Error(StrCat("inertial stage options: ", why));
  if (capture.video && capture.estimate_video_time_offset) {
    throw InputError(capture.ManifestPath(), "video_time_offset_s is \"estimate\": only `vipcap run` "
                     "estimates it; give the offset in seconds for this command");
  }
  const int p = FindCapturePerson(capture, person_id);
  const CapturePerson& person = capture.persons[p];
  InertialStageOutput out;
  out.person = person.id;
  out.rate_hz = options.rate_hz;

  std::vector<BodySensor> body_sensors;
  std::vector<CalibrationSensor> calib_sensors;
  std::shared_ptr<const BodyModel> model = TrackingSensors(capture, p, &body_sensors, &calib_sensors, &out);
  const ImuRecording imu = ReadTrackingImu(capture, p, options, quiet, &out);
  const int M = imu.sensors[0].num_samples();
  const double t0 = out.first_frame_time_s;
  const ImuCalibrationOptions calib = CalibrationFor(capture, p, options, t0, quiet);
  out.calibration = CalibrateImu(imu, calib_sensors, calib);
  Progress::Message(kStage, out.calibration.BriefReport(), quiet);

  // Measurements, setup, solve.
  std::vector<const ImuSensorData*> sensor_ptrs;
  for (const ImuSensorData& d : imu.sensors) sensor_ptrs.push_back(&d);
  const SipMeasurements m =
      MeasurementsFromImu(sensor_ptrs, out.calibration.sensors, calib.gravity_mps2);
  const BodySetup setup = MakeBodySetup(*model, person.betas, body_sensors);
  const PosePrior prior = LoadPosePrior(options.prior);
  Progress::Message(kStage, StrCat("solving ", SipModeName(options.sip.mode), " (",
                                   SipSolverName(options.sip.solver), "): ", M, " frames, ",
                                   setup.num_active(), " active joints"),
                    quiet);
  BodySequence state(M);
  if (given_state != nullptr) {
    if (given_state->num_frames != M) {
      throw Error(StrCat("person '", person.id, "': the given state has ", given_state->num_frames,
                         " frames, the IMU ", M));
    }
    state = *given_state;
    out.summary.num_frames = M;
    out.summary.num_sensors = setup.num_sensors();
    out.summary.num_active_joints = setup.num_active();
  } else {
    out.summary = SolveSip(setup, m, prior, options.sip, &state, /*initialize=*/true);
  }
  out.residuals = ComputeSipResidualStats(setup, m, state);
  Progress::Message(kStage, StrCat("orientation RMS ", out.residuals.orientation_rms_deg,
                                   " deg, acceleration RMS ", out.residuals.acceleration_rms_mps2,
                                   " m/s²"),
                    quiet);

  FillInertialResult(capture, person, *model, setup, m, state, options, t0, quiet, &out);
  out.model = model;
  out.setup = setup;
  out.measurements = m;
  out.state = std::move(state);
  return out;
}

VideoSampling SampleVideoFrames(const Capture& capture, double t0, double rate_hz, int M) {
  VideoSampling s;
  const bool video = capture.video.has_value();
  const int N = video ? capture.video->num_frames : M;
  const double t_last = t0 + (M - 1) / rate_hz;
  for (int f = 0; f < N; ++f) {
    int64_t id = f;
    bool inside = true;
    if (video) {
      const double t = capture.VideoFrameTime(f);
      inside = t >= t0 - 0.5 / rate_hz && t <= t_last + 0.5 / rate_hz;
      id = std::clamp<int64_t>(std::llround((t - t0) * rate_hz), 0, M - 1);
    }
    s.img_frame_ids.push_back(id);
    s.inside.push_back(inside);
  }
  return s;
}

PersonArrays StateArrays(const BodySetup& setup, const BodySequence& state,
                         const std::vector<int64_t>& ids, const char* stage, bool quiet) {
  const int M = state.num_frames;
  const int N = static_cast<int>(ids.size());
  PersonArrays a;
  a.poses60.resize(M, kSmplNumPoseParams);
  a.trans60.resize(M, 3);
  for (int t = 0; t < M; ++t) {
    for (int i = 0; i < kSmplNumPoseParams; ++i) a.poses60(t, i) = state.pose_at(t)[i];
    for (int c = 0; c < 3; ++c) a.trans60(t, c) = state.trans_at(t)[c];
  }
  a.poses.resize(N, kSmplNumPoseParams);
  a.trans.resize(N, 3);
  a.joints.resize(N, 3 * kSmplNumJoints);
  Progress progress(stage, N, quiet);
  FrameKinematics k;
  for (int f = 0; f < N; ++f) {
    const int id = static_cast<int>(ids[f]);
    a.poses.row(f) = a.poses60.row(id);
    a.trans.row(f) = a.trans60.row(id);
    ComputeFrameKinematics(setup, state.pose_at(id), state.trans_at(id), false, &k);
    for (int j = 0; j < kSmplNumJoints; ++j) a.joints.block<1, 3>(f, 3 * j) = k.joint_position[j].transpose();
    progress.Update(f + 1);
  }
  progress.Finish();
  return a;
}

// ---- Calibration declarations ------------------------------------------------------------------

bool ParseCalibrationPose(const std::string& spec, ImuCalibrationOptions* options,
                          std::string* problem) {
  if (spec == "tpose" || spec == "t-pose") {
    options->pose = ReferencePoseKind::kTPose;
    return true;
  }
  if (spec == "apose" || spec == "a-pose") {
    options->pose = ReferencePoseKind::kAPose;
    return true;
  }
  if (spec == "npose" || spec == "n-pose") {
    options->pose = ReferencePoseKind::kNPose;
    return true;
  }
  if (spec.size() < 4 || spec.substr(spec.size() - 4) != ".npy") {
    *problem = StrCat("'", spec, "' must be tpose, apose, npose or a .npy file of 72 values");
    return false;
  }
  std::vector<double> values;
  try {
    values = ReadNpy(spec).ToDouble(spec);
  } catch (const std::exception& e) {
    *problem = e.what();
    return false;
  }
  if (values.size() != static_cast<size_t>(kSmplNumPoseParams)) {
    *problem = StrCat(spec, ": ", values.size(), " values, expected 72 (SMPL axis-angle)");
    return false;
  }
  for (double v : values) {
    if (!std::isfinite(v)) {
      *problem = StrCat(spec, ": non-finite value");
      return false;
    }
  }
  options->pose = ReferencePoseKind::kGiven;
  options->reference_pose = Eigen::Map<const Eigen::VectorXd>(values.data(), values.size());
  return true;
}

bool ParseHeadingSpec(const std::string& spec, ImuCalibrationOptions* options,
                      std::string* problem) {
  const std::string usage =
      "aligned:SENSOR@TIME, forward:SENSOR:X,Y,Z or given:FILE.json";
  const size_t colon = spec.find(':');
  if (colon == std::string::npos) {
    *problem = StrCat("'", spec, "' must be ", usage);
    return false;
  }
  const std::string kind = spec.substr(0, colon), rest = spec.substr(colon + 1);
  if (kind == "aligned") {
    const size_t at = rest.rfind('@');
    double time = 0.0;
    if (at == std::string::npos || at == 0 || !ParseDouble(rest.substr(at + 1), &time)) {
      *problem = StrCat("'", spec, "' must be aligned:SENSOR@TIME (TIME in s, IMU clock)");
      return false;
    }
    options->heading = HeadingSource::kSharedFrameAlignedSensor;
    options->aligned_sensor = rest.substr(0, at);
    options->aligned_time_s = time;
    return true;
  }
  if (kind == "forward") {
    const size_t sep = rest.rfind(':');
    Eigen::Vector3d axis;
    bool ok = sep != std::string::npos && sep > 0;
    if (ok) {
      std::stringstream in(rest.substr(sep + 1));
      std::string item;
      int n = 0;
      while (ok && std::getline(in, item, ',')) ok = n < 3 && ParseDouble(item, &axis[n++]);
      ok = ok && n == 3 && axis.norm() > 1e-9;
    }
    if (!ok) {
      *problem = StrCat("'", spec, "' must be forward:SENSOR:X,Y,Z (a non-zero axis in the "
                        "sensor's frame)");
      return false;
    }
    options->heading = HeadingSource::kSharedFrameForwardAxis;
    options->forward_sensor = rest.substr(0, sep);
    options->forward_axis_in_sensor = axis.normalized();
    return true;
  }
  if (kind == "given") {
    if (rest.empty()) {
      *problem = StrCat("'", spec, "' must be given:FILE.json");
      return false;
    }
    try {
      options->given_global_from_inertial = ReadGivenGlobalFromInertial(rest);
    } catch (const std::exception& e) {
      *problem = e.what();
      return false;
    }
    options->heading = HeadingSource::kGiven;
    return true;
  }
  *problem = StrCat("'", spec, "': unknown kind '", kind, "'; use ", usage);
  return false;
}

std::map<std::string, Eigen::Matrix3d> ReadGivenGlobalFromInertial(const std::string& path) {
  nlohmann::json json;
  try {
    json = nlohmann::json::parse(ReadFileText(path));
  } catch (const nlohmann::json::exception& e) {
    throw InputError(path, "not valid JSON: ", e.what());
  }
  auto matrix = [&](const nlohmann::json& v, const std::string& key) {
    Eigen::Matrix3d m;
    if (v.is_object() && v.contains("heading_deg") && v.size() == 1) {
      if (!v["heading_deg"].is_number()) throw InputError(path, key, ".heading_deg: not a number");
      return GlobalFromInertialAtHeading(v["heading_deg"].get<double>() / kRadToDeg);
    }
    if (!v.is_array() || v.size() != 3) {
      throw InputError(path, key, ": expected a 3×3 matrix (3 rows of 3 numbers) or "
                       "{\"heading_deg\": x}");
    }
    for (int r = 0; r < 3; ++r) {
      if (!v[r].is_array() || v[r].size() != 3) {
        throw InputError(path, key, "[", r, "]: expected a row of 3 numbers");
      }
      for (int c = 0; c < 3; ++c) {
        if (!v[r][c].is_number()) throw InputError(path, key, "[", r, "][", c, "]: not a number");
        m(r, c) = v[r][c].get<double>();
      }
    }
    if ((m.transpose() * m - Eigen::Matrix3d::Identity()).norm() > 1e-6 || m.determinant() <= 0) {
      throw InputError(path, key, ": not a rotation matrix");
    }
    return m;
  };
  std::map<std::string, Eigen::Matrix3d> out;
  if (!json.is_object()) throw InputError(path, "expected a JSON object");
  if (json.contains("sensors") && json["sensors"].is_array()) {
    for (size_t i = 0; i < json["sensors"].size(); ++i) {
      const nlohmann::json& s = json["sensors"][i];
      const std::string key = StrCat("sensors[", i, "]");
      if (!s.is_object() || !s.contains("name") || !s["name"].is_string() ||
          !s.contains("global_from_inertial")) {
        throw InputError(path, key, ": needs \"name\" and \"global_from_inertial\"");
      }
      out[s["name"].get<std::string>()] =
          matrix(s["global_from_inertial"], key + ".global_from_inertial");
    }
  } else {
    for (const auto& [name, v] : json.items()) out[name] = matrix(v, name);
  }
  if (out.empty()) throw InputError(path, "no sensor in the file");
  return out;
}

// ---- Output files ------------------------------------------------------------------------------

std::string FormatCalibrationJson(const ImuCalibration& c) {
  nlohmann::json json;
  json["heading_source"] = HeadingSourceName(c.heading);
  json["pose"] = ReferencePoseKindName(c.pose);
  json["brief"] = c.BriefReport();
  json["aligned_residual_deg"] = c.aligned_residual_deg;
  json["aligned_samples"] = c.aligned_samples;
  nlohmann::json sensors = nlohmann::json::array();
  for (const SensorCalibration& s : c.sensors) {
    nlohmann::json j;
    j["name"] = s.name;
    j["bone"] = s.bone;
    j["bone_name"] = s.bone >= 0 && s.bone < kSmplNumJoints ? SmplJointNames()[s.bone] : "";
    j["heading_deg"] = s.heading_rad * kRadToDeg;
    j["global_from_inertial"] = MatrixJson(s.global_from_inertial);
    j["bone_from_sensor"] = MatrixJson(s.bone_from_sensor);
    j["bone_from_sensor_angle_deg"] = LogSO3(s.bone_from_sensor).norm() * kRadToDeg;
    j["pose_samples"] = s.pose_samples;
    j["pose_spread_deg"] = s.pose_spread_deg;
    j["fit_frames"] = s.fit_frames;
    j["fit_rms_deg"] = s.fit_rms_deg;
    j["has_acc_bias"] = s.has_acc_bias;
    j["acc_bias_in_sensor"] = {s.acc_bias_in_sensor.x(), s.acc_bias_in_sensor.y(),
                               s.acc_bias_in_sensor.z()};
    j["bias_samples"] = s.bias_samples;
    j["bias_residual_rms_mps2"] = s.bias_residual_rms_mps2;
    nlohmann::json windows = nlohmann::json::array();
    for (const StillWindow& w : s.still_windows) windows.push_back({w.begin_s, w.end_s});
    j["still_windows_s"] = windows;
    sensors.push_back(j);
  }
  json["sensors"] = sensors;
  return json.dump(2) + "\n";
}

std::string FormatStageSummaryJson(const InertialStageOutput& o, const SipOptions& options) {
  const SipSummary& s = o.summary;
  nlohmann::json json;
  json["person"] = o.person;
  json["mode"] = SipModeName(options.mode);
  json["solver"] = SipSolverName(options.solver);
  json["brief"] = s.BriefReport();
  json["num_frames"] = s.num_frames;
  json["num_sensors"] = s.num_sensors;
  json["num_active_joints"] = s.num_active_joints;
  json["sensors"] = o.sensors;
  json["rate_hz"] = o.rate_hz;
  json["first_frame_time_s"] = o.first_frame_time_s;
  json["masked_samples"] = o.masked_samples;
  json["setup_s"] = s.setup_s;
  double total = s.setup_s;
  nlohmann::json phases = nlohmann::json::array();
  for (const SipPhaseSummary& p : s.phases) {
    phases.push_back({{"name", p.name},
                      {"iterations", p.iterations},
                      {"initial_cost", p.initial_cost},
                      {"final_cost", p.final_cost},
                      {"total_s", p.total_s},
                      {"kinematics_s", p.kinematics_s},
                      {"residual_s", p.residual_s},
                      {"jacobian_s", p.jacobian_s},
                      {"linear_solver_s", p.linear_solver_s},
                      {"preprocessor_s", p.preprocessor_s},
                      {"termination", p.termination},
                      {"num_parameters", p.num_parameters},
                      {"num_residuals", p.num_residuals}});
    total += p.total_s;
  }
  json["phases"] = phases;
  json["solve_total_s"] = total;
  json["orientation_rms_deg"] = o.residuals.orientation_rms_deg;
  json["acceleration_rms_mps2"] = o.residuals.acceleration_rms_mps2;
  json["orientation_samples"] = o.residuals.orientation_samples;
  json["acceleration_samples"] = o.residuals.acceleration_samples;
  return json.dump(2) + "\n";
}

}  // namespace vipcap
