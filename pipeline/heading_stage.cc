#include "pipeline/heading_stage.h"

#include <algorithm>
#include <cmath>
#include <complex>
#include <limits>

#include <nlohmann/json.hpp>

#include "body/lbs.h"
#include "body/model_io.h"
#include "core/error.h"
#include "core/progress.h"
#include "core/rotation.h"
#include "pipeline/associate_stage.h"
#include "pipeline/inertial_stage.h"
#include "vision/hungarian.h"

namespace vipcap {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kDegree = kPi / 180.0;

// The sensor's mean orientation over the declared still pose; InputError naming capture.json.
Eigen::Matrix3d PoseMean(const Capture& capture, int person, const ImuSensorData& s) {
  const CaptureCalibration& cal = *capture.persons[person].calibration;
  try {
    return MeanInertialFromSensor(s, cal.start_s, cal.duration_s);
  } catch (const Error& e) {
    throw InputError(capture.ManifestPath(), "key 'persons[", person, "].calibration': ", e.what());
  }
}

Eigen::VectorXd DeclaredPose(const Capture& capture, int person) {
  ImuCalibrationOptions o;
  ApplyDeclaredCalibration(capture, person, &o);
  return ReferencePoseVector(o.pose, o.a_pose_arm_angle_deg, o.reference_pose);
}

// The fit's sensors for one person: Δ_s at the video frames, the declared pose's bones, limbs.
std::vector<HeadingSensor> PersonSensors(const Capture& capture, int p, int* root,
                                         std::vector<std::string>* names, ImuRecording* imu_out) {
  const CapturePerson& person = capture.persons[p];
  *imu_out = ReadCaptureImu(capture, p);
  const ImuRecording& imu = *imu_out;
  const std::string spec = person.body_model == "builtin" ? person.body_model : capture.Resolve(person.body_model);
  const std::shared_ptr<const BodyModel> model = LoadBodyModel(spec);
  Eigen::VectorXd betas = Eigen::VectorXd::Zero(model->num_betas());
  for (size_t b = 0; b < person.betas.size() && static_cast<int>(b) < betas.size(); ++b) betas(b) = person.betas[b];
  const std::vector<Eigen::Matrix3d> pose_bones = GlobalFromBoneRotations(DeclaredPose(capture, p));
  const Eigen::Matrix3d c = YUpFromZUp();
  const int N = capture.video->num_frames;
  std::vector<HeadingSensor> sensors;
  *root = -1;
  for (const CaptureSensor& cs : person.sensors) {
    if (cs.role != SensorRole::kTracking) continue;
    const ImuSensorData* s = imu.Find(cs.name);
    if (s == nullptr) continue;  // ReadCaptureImu checked the names; a sensor may be absent
    HeadingSensor h;
    h.name = cs.name;
    h.bone = cs.bone_joint;
    h.limbs = HeadingLimbsOfBone(*model, betas, h.bone);
    h.yaw_prior_deg = DefaultYawPriorDeg(h.bone);
    h.bone_in_pose = pose_bones[h.bone];
    const Eigen::Matrix3d mean_t = PoseMean(capture, p, *s).transpose();
    for (int f = 0; f < N; ++f) {
      Eigen::Matrix3d q;
      const bool ok = SampleInertialFromSensor(*s, capture.VideoFrameTime(f), &q);
      h.valid.push_back(ok);
      h.delta.push_back(ok ? Eigen::Matrix3d(c * q * mean_t * c.transpose()) : Eigen::Matrix3d::Identity());
    }
    if (h.bone == kPelvis) *root = static_cast<int>(sensors.size());
    names->push_back(cs.name);
    sensors.push_back(std::move(h));
  }
  if (sensors.empty()) {
    throw InputError(capture.ManifestPath(), "person '", person.id, "' has no tracking sensor in ",
                     capture.Resolve(person.imu));
  }
  return sensors;
}

std::vector<HeadingFrame> TrackletFrames(const DetectionSequence& detections,
                                         const std::vector<const Tracklet*>& tracklets,
                                         const CameraTrajectoryFile& trajectory) {
  std::vector<HeadingFrame> frames(detections.size());
  for (const Tracklet* t : tracklets) {
    for (int i = 0; i < t->size(); ++i) {
      const int f = t->frames[i];
      if (!trajectory.valid[f]) continue;
      HeadingFrame& h = frames[f];
      h.valid = true;
      h.cam_from_world = trajectory.cam_from_world[f].topLeftCorner<3, 3>();
      h.keypoints = detections[f][t->detections[i]];
    }
  }
  return frames;
}

bool Overlaps(const Tracklet& a, const Tracklet& b) {
  return a.first_frame() <= b.last_frame() && b.first_frame() <= a.last_frame();
}

struct PersonInput {
  ImuRecording imu;
  std::vector<HeadingSensor> sensors;
  std::vector<std::string> names;
  int root = -1;
  VideoHeadingOptions fit;
};

// Horizontal free acceleration (x, z as a complex number) in the sensor's heading-0 world,
// averaged over `window_s` around each sample of a common grid (NaN where too few valid).
std::vector<std::complex<double>> LowPassAcc(const ImuSensorData& s, const std::vector<double>& grid,
                                             double window_s) {
  const Eigen::Matrix3d c = YUpFromZUp();
  std::vector<std::complex<double>> out(grid.size(), std::complex<double>(NAN, NAN));
  size_t lo = 0;
  for (size_t g = 0; g < grid.size(); ++g) {
    while (lo < s.time_s.size() && s.time_s[lo] < grid[g] - 0.5 * window_s) ++lo;
    std::complex<double> sum(0.0, 0.0);
    int n = 0;
    for (size_t i = lo; i < s.time_s.size() && s.time_s[i] <= grid[g] + 0.5 * window_s; ++i) {
      if (!s.valid[i]) continue;
      const Eigen::Vector3d a = c * (s.inertial_from_sensor[i] * s.acc_in_sensor[i]);
      sum += std::complex<double>(a.x(), a.z());
      ++n;
    }
    if (n > 5) out[g] = sum / static_cast<double>(n);
  }
  return out;
}

// A sensor the limb directions leave undetermined (the pelvis and head, whose rotations since
// the pose are mostly about the vertical, where the heading does not show): its heading from its
// low-passed horizontal acceleration against the determined sensors' (the whole body shares
// its slow accelerations: starting to walk, turning). Ry(ψ) turns (x, z) by e^{−iψ}.
void HeadingsFromAcceleration(const PersonInput& in, double max_std_deg, PersonHeadingEstimate* e) {
  std::vector<double> grid;
  const ImuSensorData& first = in.imu.sensors.front();
  for (double t = first.time_s.front(); t <= first.time_s.back(); t += 0.1) grid.push_back(t);
  std::vector<std::complex<double>> reference(grid.size(), 0.0);
  std::vector<int> count(grid.size(), 0);
  std::vector<int> weak;
  for (size_t s = 0; s < in.sensors.size(); ++s) {
    if (!HeadingShowsInLimbs(in.sensors[s].bone) && !(e->heading_std_deg[s] < max_std_deg)) {
      weak.push_back(static_cast<int>(s));
      continue;
    }
    if (!(e->heading_std_deg[s] < max_std_deg)) continue;  // no reference either
    const std::vector<std::complex<double>> a = LowPassAcc(*in.imu.Find(in.names[s]), grid, 1.0);
    const std::complex<double> turn = std::polar(1.0, -e->heading_rad[s]);
    for (size_t g = 0; g < grid.size(); ++g) {
      if (std::isnan(a[g].real())) continue;
      reference[g] += turn * a[g];
      ++count[g];
    }
  }
  if (weak.empty() || weak.size() == in.sensors.size()) return;
  for (int s : weak) {
    const std::vector<std::complex<double>> a = LowPassAcc(*in.imu.Find(in.names[s]), grid, 1.0);
    std::complex<double> corr(0.0, 0.0);
    double energy = 0.0, ref_energy = 0.0;
    for (size_t g = 0; g < grid.size(); ++g) {
      if (count[g] == 0 || std::isnan(a[g].real())) continue;
      const std::complex<double> r = reference[g] / static_cast<double>(count[g]);
      corr += a[g] * std::conj(r);
      energy += std::norm(a[g]);
      ref_energy += std::norm(r);
    }
    if (!(energy > 0.0 && ref_energy > 0.0)) continue;
    const double coherence = std::abs(corr) / std::sqrt(energy * ref_energy);
    e->heading_rad[s] = std::arg(corr);
    // The angle of a sum of n noisy phasors: std ≈ √((1 − C²)/(2 n_eff C²)), n_eff one per second.
    const double n_eff = std::max(1.0, grid.size() / 10.0);
    e->heading_std_deg[s] = std::sqrt(std::max(0.0, 1.0 - coherence * coherence) /
                                      (2.0 * n_eff * std::max(coherence * coherence, 1e-6))) / kDegree;
    e->warnings.push_back(StrCat("sensor '", e->sensors[s], "': heading from its slow acceleration ",
                                 "against the other sensors' (coherence ", coherence, ")"));
  }
}

// "shared": the sensors the limbs leave undetermined kept the shared heading ± the spread; their
// slow accelerations (HeadingsFromAcceleration) are a second estimate, combined by variances.
void CombineSharedWithAcceleration(const PersonInput& in, double max_std_deg, PersonHeadingEstimate* e) {
  PersonHeadingEstimate acc = *e;
  acc.warnings.clear();
  for (size_t s = 0; s < in.sensors.size(); ++s) {
    if (!HeadingShowsInLimbs(in.sensors[s].bone)) acc.heading_std_deg[s] = std::numeric_limits<double>::infinity();
  }
  HeadingsFromAcceleration(in, max_std_deg, &acc);
  for (size_t s = 0; s < e->sensors.size(); ++s) {
    // Only the sensors the accelerations gave a heading (those left at infinity got none).
    if (HeadingShowsInLimbs(in.sensors[s].bone) || !std::isfinite(acc.heading_std_deg[s])) continue;
    const double w_acc = 1.0 / std::pow(acc.heading_std_deg[s], 2);
    const double w_shared = 1.0 / std::pow(e->heading_std_deg[s], 2);
    e->heading_rad[s] += w_acc * std::remainder(acc.heading_rad[s] - e->heading_rad[s], 2 * kPi) / (w_acc + w_shared);
    e->heading_std_deg[s] = 1.0 / std::sqrt(w_acc + w_shared);
  }
}

void AddWarnings(const HeadingStageOptions& o, PersonHeadingEstimate* e) {
  for (size_t s = 0; s < e->sensors.size(); ++s) {
    if (e->rms_deg[s] > o.warn_rms_deg) {
      e->warnings.push_back(StrCat("sensor '", e->sensors[s], "': the limb directions fit with ",
                                   e->rms_deg[s], " deg RMS (> ", o.warn_rms_deg,
                                   "): is the declared pose, bone or heading right?"));
    }
    if (!std::isfinite(e->heading_std_deg[s]) || e->heading_std_deg[s] > 10.0) {
      e->warnings.push_back(StrCat("sensor '", e->sensors[s], "': heading poorly determined by the ",
                                   "video (std ", e->heading_std_deg[s], " deg)"));
    }
  }
}

// "shared" declared: do the sensors agree when each is fitted alone? If not, the declaration
// is wrong (independent headings) and the shared fit is a compromise.
void CheckSharedDeclaration(const PersonInput& in, const std::vector<HeadingFrame>& frames,
                            const CameraTrajectoryFile& trajectory, double rate, double shared_heading,
                            const HeadingStageOptions& o, PersonHeadingEstimate* e) {
  VideoHeadingOptions free = in.fit;
  free.shared = false;
  const VideoHeadingResult r = FitVideoHeadings(in.sensors, in.root, trajectory.camera_matrix, frames, rate, free);
  double worst = 0.0;
  std::string which;
  for (size_t s = 0; s < in.sensors.size(); ++s) {
    if (in.sensors[s].limbs.empty() || !(r.heading_std_deg[s] < 5.0)) continue;
    const double d = std::abs(std::remainder(r.heading_rad[s] - shared_heading, 2 * kPi)) / kDegree;
    if (d > worst) {
      worst = d;
      which = in.sensors[s].name;
    }
  }
  if (worst > o.warn_spread_deg) {
    e->warnings.push_back(StrCat("heading \"shared\" declared, but sensor '", which, "' alone fits ",
                                 worst, " deg away from the shared heading: if the sensors' ",
                                 "headings are independent, declare \"video\""));
  }
}

PersonHeadingEstimate ToEstimate(const Capture& capture, int p, const PersonInput& in,
                                 const VideoHeadingResult& r, int tracklets) {
  PersonHeadingEstimate e;
  e.person = capture.persons[p].id;
  e.shared = in.fit.shared;
  e.facing_rad = r.facing_rad;
  e.sensors = in.names;
  e.heading_rad = r.heading_rad;
  e.heading_std_deg = r.heading_std_deg;
  e.rms_deg = r.rms_deg;
  e.observations = r.observations;
  e.tracklets_used = tracklets;
  e.frames_used = r.num_frames;
  e.mean_cost = r.mean_cost;
  return e;
}

}  // namespace

bool HeadingStageOptions::Check(std::string* problem) const {
  if (!fit.Check(problem)) return false;
  auto fail = [&](const std::string& why) {
    if (problem) *problem = why;
    return false;
  };
  if (min_tracklet_frames < 2) return fail("min_tracklet_frames must be ≥ 2");
  if (!(join_cost_ratio >= 1.0)) return fail("join_cost_ratio must be ≥ 1");
  if (!(warn_rms_deg > 0.0) || !(warn_spread_deg > 0.0)) return fail("warn_* must be > 0");
  return true;
}

std::string PersonHeadingEstimate::BriefReport() const {
  double worst = 0.0;
  for (double s : heading_std_deg) worst = std::max(worst, s);
  return StrCat(person, ": ", shared ? "shared heading" : StrCat(sensors.size(), " headings"),
                " from ", frames_used, " frames (", tracklets_used, " tracklets), facing ",
                facing_rad / kDegree, " deg, std <= ", worst, " deg",
                warnings.empty() ? "" : StrCat(", ", warnings.size(), " warnings"));
}

std::vector<int> PersonsWithVideoHeading(const Capture& capture) {
  std::vector<int> persons;
  for (size_t p = 0; p < capture.persons.size(); ++p) {
    const auto& cal = capture.persons[p].calibration;
    if (cal && (cal->heading == "video" || cal->heading == "shared")) persons.push_back(static_cast<int>(p));
  }
  return persons;
}

std::vector<PersonHeadingEstimate> EstimateVideoHeadings(
    const Capture& capture, const std::vector<int>& persons,
    const CameraTrajectoryFile& trajectory, const std::vector<FrameDetections>& frames,
    const AssociateStageOptions& associate, const HeadingStageOptions& options, bool quiet) {
  std::string why;
  VIPCAP_CHECK(options.Check(&why), "HeadingStageOptions: ", why);
  if (persons.empty()) return {};
  const double rate = capture.video_rate_hz;
  const DetectionSequence detections =
      DetectionsInSmplOrder(frames, capture.detections->format, associate.coco_pelvis_from_hips);
  const std::vector<Tracklet> tracklets = BuildTracklets(detections, associate.tracklets);
  std::vector<int> candidates;
  for (size_t t = 0; t < tracklets.size(); ++t) {
    if (tracklets[t].size() >= options.min_tracklet_frames) candidates.push_back(static_cast<int>(t));
  }
  // Per person: inputs, and the cost of every candidate tracklet.
  std::vector<PersonInput> inputs(persons.size());
  const int P = static_cast<int>(persons.size()), T = static_cast<int>(candidates.size());
  Eigen::MatrixXd cost = Eigen::MatrixXd::Constant(P, std::max(T, 1), std::numeric_limits<double>::infinity());
  for (int i = 0; i < P; ++i) {
    PersonInput& in = inputs[i];
    in.sensors = PersonSensors(capture, persons[i], &in.root, &in.names, &in.imu);
    in.fit = options.fit;
    in.fit.shared = capture.persons[persons[i]].calibration->heading == "shared";
    for (int k = 0; k < T; ++k) {
      Progress::Message("heading", StrCat(capture.persons[persons[i]].id, ": tracklet ", k + 1, "/", T), quiet);
      const std::vector<HeadingFrame> hf = TrackletFrames(detections, {&tracklets[candidates[k]]}, trajectory);
      const VideoHeadingResult r = FitVideoHeadings(in.sensors, in.root, trajectory.camera_matrix, hf, rate, in.fit);
      if (r.num_observations > 0) cost(i, k) = r.mean_cost;
    }
  }
  const AssignmentResult assignment = SolveAssignment(cost);
  std::vector<PersonHeadingEstimate> out;
  for (int i = 0; i < P; ++i) {
    const int k = T > 0 ? assignment.col_of_row[i] : -1;
    if (k < 0 || !std::isfinite(cost(i, k))) {
      throw InputError(capture.ManifestPath(), "key 'persons[", persons[i], "].calibration.heading': no ",
                       "tracklet of ≥ ", options.min_tracklet_frames, " frames fits person '",
                       capture.persons[persons[i]].id, "' (", T, " candidates): the video cannot give ",
                       "the headings; declare aligned:, forward: or given:");
    }
    // Join further tracklets that fit as well and do not overlap the chosen ones.
    std::vector<const Tracklet*> used = {&tracklets[candidates[k]]};
    for (int j = 0; j < T; ++j) {
      if (j == k || !(cost(i, j) <= options.join_cost_ratio * cost(i, k))) continue;
      bool overlap = false;
      for (const Tracklet* u : used) overlap = overlap || Overlaps(*u, tracklets[candidates[j]]);
      if (!overlap) used.push_back(&tracklets[candidates[j]]);
    }
    const std::vector<HeadingFrame> hf = TrackletFrames(detections, used, trajectory);
    const VideoHeadingResult r = FitVideoHeadings(inputs[i].sensors, inputs[i].root, trajectory.camera_matrix, hf, rate, inputs[i].fit);
    PersonHeadingEstimate e = ToEstimate(capture, persons[i], inputs[i], r, static_cast<int>(used.size()));
    if (e.shared) CombineSharedWithAcceleration(inputs[i], 5.0, &e);
    else HeadingsFromAcceleration(inputs[i], 5.0, &e);
    AddWarnings(options, &e);
    if (e.shared) CheckSharedDeclaration(inputs[i], hf, trajectory, rate, r.shared_heading_rad, options, &e);
    for (const std::string& w : e.warnings) Progress::Message("heading", StrCat("warning: ", e.person, ": ", w), false);
    Progress::Message("heading", e.BriefReport(), quiet);
    out.push_back(std::move(e));
  }
  return out;
}

void ApplyDeclaredCalibration(const Capture& capture, int person, ImuCalibrationOptions* calibration) {
  const CaptureCalibration& cal = *capture.persons[person].calibration;
  const std::string key = StrCat("persons[", person, "].calibration");
  std::string problem;
  const std::string pose = cal.pose.size() > 4 && cal.pose.substr(cal.pose.size() - 4) == ".npy"
                               ? capture.Resolve(cal.pose) : cal.pose;
  if (!ParseCalibrationPose(pose, calibration, &problem)) {
    throw InputError(capture.ManifestPath(), "key '", key, ".pose': ", problem);
  }
  calibration->pose_time_s = cal.start_s;
  calibration->pose_window_s = cal.duration_s;
  if (cal.heading == "video" || cal.heading == "shared") return;  // ApplyHeadingEstimate
  std::string heading = cal.heading;
  if (heading.rfind("given:", 0) == 0) heading = "given:" + capture.Resolve(heading.substr(6));
  if (!ParseHeadingSpec(heading, calibration, &problem)) {
    throw InputError(capture.ManifestPath(), "key '", key, ".heading': ", problem);
  }
}

void ApplyHeadingEstimate(const Capture& capture, int person, const PersonHeadingEstimate& estimate,
                          ImuCalibrationOptions* calibration) {
  ApplyDeclaredCalibration(capture, person, calibration);
  Eigen::VectorXd pose = ReferencePoseVector(calibration->pose, calibration->a_pose_arm_angle_deg,
                                             calibration->reference_pose);
  const Eigen::Matrix3d root = Eigen::AngleAxisd(estimate.facing_rad, Eigen::Vector3d::UnitY()) *
                               ExpSO3(Eigen::Vector3d(pose.head<3>()));
  pose.head<3>() = LogSO3(root);
  calibration->pose = ReferencePoseKind::kGiven;
  calibration->reference_pose = pose;
  calibration->heading = HeadingSource::kGiven;
  calibration->given_global_from_inertial.clear();
  for (size_t s = 0; s < estimate.sensors.size(); ++s) {
    calibration->given_global_from_inertial[estimate.sensors[s]] =
        GlobalFromInertialAtHeading(estimate.heading_rad[s]);
  }
}

std::string FormatHeadingJson(const std::vector<PersonHeadingEstimate>& estimates) {
  nlohmann::ordered_json doc;
  doc["format"] = "vipcap-heading";
  doc["version"] = 1;
  doc["persons"] = nlohmann::ordered_json::array();
  for (const PersonHeadingEstimate& e : estimates) {
    nlohmann::ordered_json p;
    p["person"] = e.person;
    p["mode"] = e.shared ? "shared" : "video";
    p["facing_deg"] = e.facing_rad / kDegree;
    p["tracklets_used"] = e.tracklets_used;
    p["frames_used"] = e.frames_used;
    p["mean_cost"] = e.mean_cost;
    p["sensors"] = nlohmann::ordered_json::array();
    for (size_t s = 0; s < e.sensors.size(); ++s) {
      p["sensors"].push_back({{"name", e.sensors[s]},
                              {"heading_deg", e.heading_rad[s] / kDegree},
                              {"std_deg", std::isfinite(e.heading_std_deg[s]) ? nlohmann::json(e.heading_std_deg[s]) : nlohmann::json()},
                              {"rms_deg", e.rms_deg[s]},
                              {"observations", e.observations[s]}});
    }
    p["warnings"] = e.warnings;
    doc["persons"].push_back(std::move(p));
  }
  return doc.dump(2) + "\n";
}

std::vector<PersonHeadingEstimate> ParseHeadingJson(const std::string& text, const std::string& path) {
  nlohmann::json doc;
  try {
    doc = nlohmann::json::parse(text);
  } catch (const nlohmann::json::exception& e) {
    throw InputError(path, "not valid JSON: ", e.what());
  }
  std::vector<PersonHeadingEstimate> out;
  try {
    for (const auto& p : doc.at("persons")) {
      PersonHeadingEstimate e;
      e.person = p.at("person").get<std::string>();
      e.shared = p.at("mode").get<std::string>() == "shared";
      e.facing_rad = p.at("facing_deg").get<double>() * kDegree;
      e.tracklets_used = p.at("tracklets_used").get<int>();
      e.frames_used = p.at("frames_used").get<int>();
      e.mean_cost = p.at("mean_cost").get<double>();
      for (const auto& s : p.at("sensors")) {
        e.sensors.push_back(s.at("name").get<std::string>());
        e.heading_rad.push_back(s.at("heading_deg").get<double>() * kDegree);
        e.heading_std_deg.push_back(s.at("std_deg").is_null() ? std::numeric_limits<double>::infinity()
                                                              : s.at("std_deg").get<double>());
        e.rms_deg.push_back(s.at("rms_deg").get<double>());
        e.observations.push_back(s.at("observations").get<int>());
      }
      e.warnings = p.at("warnings").get<std::vector<std::string>>();
      out.push_back(std::move(e));
    }
  } catch (const nlohmann::json::exception& e) {
    throw InputError(path, "not a heading file: ", e.what());
  }
  return out;
}

}  // namespace vipcap
