#include "inertial/calibration.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>

#include "body/body_model.h"
#include "body/lbs.h"
#include "core/error.h"
#include "core/rotation.h"
#include "core/so3_distance.h"
#include "inertial/imu_resample.h"

namespace vipcap {

namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kDeg = kPi / 180.0;
constexpr double kTimeEps = 1e-9;  // s: times this close are the same instant
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
// kSharedFrameForwardAxis: the axis's (and the forward direction's) horizontal part must be at
// least this long (unit vectors), else the heading is ill-defined.
constexpr double kMinHorizontal = 0.2;

Eigen::Matrix3d Rz(double psi) {
  return Eigen::AngleAxisd(psi, Eigen::Vector3d::UnitZ()).toRotationMatrix();
}

// ψ maximising tr(Rz(ψ) · N): tr(Rz N) = c (N00 + N11) + s (N01 − N10) + N22.
double BestHeading(const Eigen::Matrix3d& n) {
  return std::atan2(n(0, 1) - n(1, 0), n(0, 0) + n(1, 1));
}

double AngleDeg(const Eigen::Matrix3d& a, const Eigen::Matrix3d& b) {
  return AngularDistance(a, b) / kDeg;
}

std::string SensorList(const ImuRecording& imu) {
  std::string out;
  for (const ImuSensorData& s : imu.sensors) out += (out.empty() ? "" : ", ") + s.name;
  return out.empty() ? "none" : out;
}

const ImuSensorData& FindSensor(const ImuRecording& imu, const std::string& name,
                                const std::string& role) {
  const ImuSensorData* s = imu.Find(name);
  if (s == nullptr) {
    throw Error(StrCat("calibration: ", role, " '", name, "' is not in the recording (sensors: ",
                       SensorList(imu), ")"));
  }
  return *s;
}

// Mean orientation over [t0, t0 + window] (window 0: the sample nearest t0).
struct WindowMean {
  Eigen::Matrix3d inertial_from_sensor = Eigen::Matrix3d::Identity();
  int samples = 0;
  double spread_deg = 0.0;  // RMS angle about the mean
};

WindowMean MeanOrientation(const ImuSensorData& s, double t0, double window_s,
                           const std::string& what) {
  const int n = s.num_samples();
  if (n == 0) throw Error(StrCat("calibration: sensor '", s.name, "' has no samples"));
  if (t0 < s.time_s.front() - kTimeEps || t0 > s.time_s.back() + kTimeEps) {
    throw Error(StrCat("calibration: ", what, " at t = ", t0, " s is outside sensor '", s.name,
                       "''s recording [", s.time_s.front(), ", ", s.time_s.back(), "] s"));
  }
  std::vector<Eigen::Matrix3d> rs;
  if (window_s <= 0.0) {
    const auto it = std::lower_bound(s.time_s.begin(), s.time_s.end(), t0);
    int i = static_cast<int>(it - s.time_s.begin());
    if (i == n || (i > 0 && t0 - s.time_s[i - 1] < s.time_s[i] - t0)) --i;
    if (s.valid[i]) rs.push_back(s.inertial_from_sensor[i].toRotationMatrix());
  } else {
    const auto it = std::lower_bound(s.time_s.begin(), s.time_s.end(), t0 - kTimeEps);
    for (int i = static_cast<int>(it - s.time_s.begin());
         i < n && s.time_s[i] <= t0 + window_s + kTimeEps; ++i) {
      if (s.valid[i]) rs.push_back(s.inertial_from_sensor[i].normalized().toRotationMatrix());
    }
  }
  if (rs.empty()) {
    throw Error(StrCat("calibration: ", what, ": sensor '", s.name, "' has no valid sample in [",
                       t0, ", ", t0 + std::max(window_s, 0.0), "] s"));
  }
  WindowMean m;
  m.inertial_from_sensor = ChordalMean(rs);
  m.samples = static_cast<int>(rs.size());
  double sum_sq = 0.0;
  for (const Eigen::Matrix3d& r : rs) {
    const double a = AngularDistance(r, m.inertial_from_sensor);
    sum_sq += a * a;
  }
  m.spread_deg = std::sqrt(sum_sq / rs.size()) / kDeg;
  return m;
}

// inertial_from_sensor at time t by slerp between the bracketing samples; false if t is outside
// the recording or a bracketing sample is masked.
bool OrientationAt(const ImuSensorData& s, double t, Eigen::Matrix3d* r) {
  const int n = s.num_samples();
  if (n == 0 || t < s.time_s.front() - kTimeEps || t > s.time_s.back() + kTimeEps) return false;
  const auto it = std::upper_bound(s.time_s.begin(), s.time_s.end(), t + kTimeEps);
  const int i = std::max(0, static_cast<int>(it - s.time_s.begin()) - 1);  // time_s[i] ≤ t
  if (std::abs(s.time_s[i] - t) <= kTimeEps || i + 1 >= n) {
    if (!s.valid[i]) return false;
    *r = s.inertial_from_sensor[i].normalized().toRotationMatrix();
    return true;
  }
  const int j = i + 1;
  if (!s.valid[i] || !s.valid[j]) return false;
  const double a = (t - s.time_s[i]) / (s.time_s[j] - s.time_s[i]);
  *r = Slerp(s.inertial_from_sensor[i], s.inertial_from_sensor[j], a).toRotationMatrix();
  return true;
}

bool IsRotation(const Eigen::Matrix3d& r) {
  return r.allFinite() && (r.transpose() * r - Eigen::Matrix3d::Identity()).norm() < 1e-6 &&
         r.determinant() > 0.0;
}

// Body frame of a pose (its root rotation) and its horizontal forward direction in F^G.
Eigen::Vector3d HorizontalForward(const Eigen::Matrix3d& global_from_root) {
  Eigen::Vector3d f = global_from_root * Eigen::Vector3d::UnitZ();
  f.y() = 0.0;
  const double len = f.norm();
  if (len < kMinHorizontal) {
    throw Error(StrCat("calibration: the reference pose's forward axis is nearly vertical (",
                       "horizontal part ", len, "): its heading is undefined"));
  }
  return f / len;
}

// Reference-motion fit of one sensor: pairs (R_t = global_from_bone, Q_t = inertial_from_sensor).
struct FitResult {
  double psi = 0.0;
  Eigen::Matrix3d bone_from_sensor = Eigen::Matrix3d::Identity();
  double rms_deg = 0.0;
};

FitResult FitHeadingAndMounting(const std::vector<Eigen::Matrix3d>& bone,
                                const std::vector<Eigen::Matrix3d>& inertial,
                                const ImuCalibrationOptions& options) {
  const Eigen::Matrix3d c = YUpFromZUp();
  // Rz(ψ) = E + cos ψ · A + sin ψ · B, so M(ψ) = Σ R_tᵀ C Rz(ψ) Q_t = M0 + cos ψ Mc + sin ψ Ms.
  Eigen::Matrix3d e = Eigen::Matrix3d::Zero(), a = Eigen::Matrix3d::Zero(),
                  b = Eigen::Matrix3d::Zero();
  e(2, 2) = 1.0;
  a(0, 0) = a(1, 1) = 1.0;
  b(0, 1) = -1.0;
  b(1, 0) = 1.0;
  Eigen::Matrix3d m0 = Eigen::Matrix3d::Zero(), mc = Eigen::Matrix3d::Zero(),
                  ms = Eigen::Matrix3d::Zero();
  for (size_t t = 0; t < bone.size(); ++t) {
    const Eigen::Matrix3d rc = bone[t].transpose() * c;
    m0 += rc * e * inertial[t];
    mc += rc * a * inertial[t];
    ms += rc * b * inertial[t];
  }
  // For fixed ψ the best S is ProjectToSO3(M(ψ)) and the cost is const − 2 tr(Sᵀ M(ψ)).
  auto score = [&](double psi, Eigen::Matrix3d* s) {
    const Eigen::Matrix3d m = m0 + std::cos(psi) * mc + std::sin(psi) * ms;
    *s = ProjectToSO3(m);
    return (s->transpose() * m).trace();
  };
  FitResult fit;
  double best = -std::numeric_limits<double>::infinity();
  for (int k = 0; k < options.heading_search_steps; ++k) {
    const double psi = -kPi + 2.0 * kPi * k / options.heading_search_steps;
    Eigen::Matrix3d s;
    const double v = score(psi, &s);
    if (v > best) {
      best = v;
      fit.psi = psi;
      fit.bone_from_sensor = s;
    }
  }
  // Alternating refinement (each step is an exact block minimiser: the cost never rises):
  // ψ ← argmax tr(Rz(ψ) Σ Q_t Sᵀ R_tᵀ C), S ← ProjectToSO3(M(ψ)).
  for (int it = 0; it < options.refine_iterations; ++it) {
    Eigen::Matrix3d n = Eigen::Matrix3d::Zero();
    for (size_t t = 0; t < bone.size(); ++t) {
      n += inertial[t] * fit.bone_from_sensor.transpose() * bone[t].transpose() * c;
    }
    const double psi = BestHeading(n);
    double step = std::remainder(psi - fit.psi, 2.0 * kPi);
    fit.psi = psi;
    score(psi, &fit.bone_from_sensor);
    if (std::abs(step) < options.refine_tolerance_rad) break;
  }
  const Eigen::Matrix3d g = GlobalFromInertialAtHeading(fit.psi);
  double sum_sq = 0.0;
  for (size_t t = 0; t < bone.size(); ++t) {
    const double d = AngularDistance(Eigen::Matrix3d(bone[t] * fit.bone_from_sensor),
                                     Eigen::Matrix3d(g * inertial[t]));
    sum_sq += d * d;
  }
  fit.rms_deg = std::sqrt(sum_sq / bone.size()) / kDeg;
  return fit;
}

void EstimateBias(const ImuSensorData& s, const ImuCalibrationOptions& options,
                  SensorCalibration* out) {
  out->still_windows = DetectStillWindows(s, options.still, options.gravity_mps2);
  if (out->still_windows.empty()) return;
  const Eigen::Vector3d up_in_inertial(0.0, 0.0, options.gravity_mps2);
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  std::vector<Eigen::Vector3d> diffs;
  for (const StillWindow& w : out->still_windows) {
    for (int i = w.first; i <= w.last; ++i) {
      if (!s.valid[i]) continue;
      // At rest f = Q⁻¹ · (0, 0, +g): the sensor's own orientation suffices (no G needed).
      const Eigen::Vector3d d =
          s.acc_in_sensor[i] - s.inertial_from_sensor[i].normalized().conjugate() * up_in_inertial;
      diffs.push_back(d);
      sum += d;
    }
  }
  if (diffs.empty()) return;
  out->has_acc_bias = true;
  out->bias_samples = static_cast<int>(diffs.size());
  out->acc_bias_in_sensor = sum / diffs.size();
  double sum_sq = 0.0;
  for (const Eigen::Vector3d& d : diffs) sum_sq += (d - out->acc_bias_in_sensor).squaredNorm();
  out->bias_residual_rms_mps2 = std::sqrt(sum_sq / diffs.size());
}

}  // namespace

// ---- Frames and poses ------------------------------------------------------------------------

Eigen::Matrix3d GlobalFromInertialAtHeading(double heading_rad) {
  return YUpFromZUp() * Rz(heading_rad);
}

double HeadingOfGlobalFromInertial(const Eigen::Matrix3d& global_from_inertial) {
  // max_ψ tr(Rᵀ C Rz(ψ)) = max_ψ tr(Rz(ψ) Rᵀ C).
  return BestHeading(global_from_inertial.transpose() * YUpFromZUp());
}

bool SampleInertialFromSensor(const ImuSensorData& sensor, double t, Eigen::Matrix3d* rotation) {
  return OrientationAt(sensor, t, rotation);
}

Eigen::Matrix3d MeanInertialFromSensor(const ImuSensorData& sensor, double t0, double window_s) {
  return MeanOrientation(sensor, t0, window_s, "pose window").inertial_from_sensor;
}

const char* ReferencePoseKindName(ReferencePoseKind kind) {
  switch (kind) {
    case ReferencePoseKind::kTPose: return "t-pose";
    case ReferencePoseKind::kAPose: return "a-pose";
    case ReferencePoseKind::kGiven: return "given";
    case ReferencePoseKind::kNPose: return "n-pose";
  }
  return "?";
}

const char* HeadingSourceName(HeadingSource source) {
  switch (source) {
    case HeadingSource::kGiven: return "given";
    case HeadingSource::kSharedFrameAlignedSensor: return "aligned-sensor";
    case HeadingSource::kSharedFrameForwardAxis: return "forward-axis";
    case HeadingSource::kReferenceMotion: return "reference-motion";
  }
  return "?";
}

Eigen::VectorXd ReferencePoseVector(ReferencePoseKind kind, double a_pose_arm_angle_deg,
                                    const Eigen::VectorXd& given) {
  Eigen::VectorXd pose = Eigen::VectorXd::Zero(kSmplNumPoseParams);
  switch (kind) {
    case ReferencePoseKind::kTPose:
      break;
    case ReferencePoseKind::kNPose:
      a_pose_arm_angle_deg = kNPoseArmAngleDeg;
      [[fallthrough]];
    case ReferencePoseKind::kAPose: {
      if (!std::isfinite(a_pose_arm_angle_deg)) {
        throw Error(StrCat("calibration: a_pose_arm_angle_deg = ", a_pose_arm_angle_deg));
      }
      // The left arm points along +x: Rz(−a) turns it down towards −y; the right arm (−x) needs
      // Rz(+a).
      const double a = a_pose_arm_angle_deg * kDeg;
      pose(3 * kLeftShoulder + 2) = -a;
      pose(3 * kRightShoulder + 2) = a;
      break;
    }
    case ReferencePoseKind::kGiven:
      if (given.size() != kSmplNumPoseParams || !given.allFinite()) {
        throw Error(StrCat("calibration: reference_pose needs ", kSmplNumPoseParams,
                           " finite values, got ", given.size(),
                           given.allFinite() ? "" : " (non-finite)"));
      }
      pose = given;
      break;
  }
  return pose;
}

std::vector<Eigen::Matrix3d> GlobalFromBoneRotations(const Eigen::VectorXd& pose) {
  VIPCAP_CHECK(pose.size() == kSmplNumPoseParams, "pose has ", pose.size(), " values, expected ",
               kSmplNumPoseParams);
  const std::array<int, kSmplNumJoints>& parents_array = SmplParents();
  const std::vector<int> parents(parents_array.begin(), parents_array.end());
  const std::vector<double> rest(3 * kSmplNumJoints, 0.0);  // rotations ignore the offsets
  std::vector<RigidTransform<double>> world(kSmplNumJoints);
  WorldFromJoints(parents, pose.data(), rest.data(), static_cast<const double*>(nullptr),
                  world.data());
  std::vector<Eigen::Matrix3d> out(kSmplNumJoints);
  for (int j = 0; j < kSmplNumJoints; ++j) out[j] = world[j].rotation;
  return out;
}

Eigen::Matrix3d ChordalMean(const std::vector<Eigen::Matrix3d>& rotations) {
  VIPCAP_CHECK(!rotations.empty(), "ChordalMean of no rotations");
  Eigen::Matrix3d sum = Eigen::Matrix3d::Zero();
  for (const Eigen::Matrix3d& r : rotations) sum += r;
  return ProjectToSO3(sum);
}

// ---- Still periods ---------------------------------------------------------------------------

bool StillDetectionOptions::Check(std::string* problem) const {
  auto fail = [problem](const std::string& what) {
    if (problem != nullptr) *problem = what;
    return false;
  };
  if (!(std::isfinite(window_s) && window_s > 0.0)) return fail(StrCat("still.window_s = ", window_s));
  if (!(acc_std_max_mps2 > 0.0)) return fail(StrCat("still.acc_std_max_mps2 = ", acc_std_max_mps2));
  if (!(acc_norm_tolerance_mps2 > 0.0)) {
    return fail(StrCat("still.acc_norm_tolerance_mps2 = ", acc_norm_tolerance_mps2));
  }
  if (!(gyro_max_radps > 0.0)) return fail(StrCat("still.gyro_max_radps = ", gyro_max_radps));
  if (!(min_valid_fraction > 0.0 && min_valid_fraction <= 1.0)) {
    return fail(StrCat("still.min_valid_fraction = ", min_valid_fraction, " (need (0, 1])"));
  }
  return true;
}

std::vector<StillWindow> DetectStillWindows(const ImuSensorData& s,
                                            const StillDetectionOptions& options,
                                            double gravity_mps2) {
  std::string problem;
  if (!options.Check(&problem)) throw Error("StillDetectionOptions: " + problem);
  VIPCAP_CHECK(std::isfinite(gravity_mps2) && gravity_mps2 > 0.0, "gravity_mps2 = ", gravity_mps2);
  std::vector<StillWindow> out;
  const int n = s.num_samples();
  const double period = MedianSamplePeriod(s);
  if (n < 2 || !(period > 0.0)) return out;
  const int w = std::max(2, static_cast<int>(std::lround(options.window_s / period)) + 1);
  if (n < w) return out;
  // Prefix sums over valid samples: count, Σf, Σf², and Σ|ω| over samples with a finite gyro.
  std::vector<int> cnt(n + 1, 0), gcnt(n + 1, 0);
  std::vector<Eigen::Vector3d> sf(n + 1, Eigen::Vector3d::Zero()), sf2(n + 1, Eigen::Vector3d::Zero());
  std::vector<double> sg(n + 1, 0.0);
  for (int i = 0; i < n; ++i) {
    const bool ok = s.valid[i];
    cnt[i + 1] = cnt[i] + (ok ? 1 : 0);
    sf[i + 1] = sf[i] + (ok ? s.acc_in_sensor[i] : Eigen::Vector3d::Zero());
    sf2[i + 1] = sf2[i] + (ok ? Eigen::Vector3d(s.acc_in_sensor[i].cwiseAbs2()) : Eigen::Vector3d::Zero());
    const bool g_ok = ok && s.has_gyro && s.gyro_in_sensor[i].allFinite();
    gcnt[i + 1] = gcnt[i] + (g_ok ? 1 : 0);
    sg[i + 1] = sg[i] + (g_ok ? s.gyro_in_sensor[i].norm() : 0.0);
  }
  // still[i]: the window [i, i + w) passes.
  std::vector<char> still(n - w + 1, 0);
  const int need = std::max(2, static_cast<int>(std::ceil(options.min_valid_fraction * w - 1e-9)));
  for (int i = 0; i + w <= n; ++i) {
    const int j = i + w;  // window [i, j)
    const int k = cnt[j] - cnt[i];
    if (k < need) continue;
    const Eigen::Vector3d mean = (sf[j] - sf[i]) / k;
    const Eigen::Vector3d var = ((sf2[j] - sf2[i]) / k - mean.cwiseAbs2()).cwiseMax(0.0);
    if (var.maxCoeff() > options.acc_std_max_mps2 * options.acc_std_max_mps2) continue;
    if (std::abs(mean.norm() - gravity_mps2) > options.acc_norm_tolerance_mps2) continue;
    const int gk = gcnt[j] - gcnt[i];
    if (gk > 0 && (sg[j] - sg[i]) / gk > options.gyro_max_radps) continue;
    still[i] = 1;
  }
  for (int i = 0; i < n; ++i) {
    const int start = std::clamp(i - w / 2, 0, n - w);  // the window centred on i
    if (!still[start]) continue;
    if (out.empty() || out.back().last != i - 1) {
      StillWindow win;
      win.first = i;
      out.push_back(win);
    }
    out.back().last = i;
    if (s.valid[i]) ++out.back().num_valid;
  }
  // Trim masked samples off both ends; an interval of masked samples only is dropped.
  std::vector<StillWindow> trimmed;
  for (StillWindow win : out) {
    if (win.num_valid == 0) continue;
    while (!s.valid[win.first]) ++win.first;
    while (!s.valid[win.last]) --win.last;
    win.begin_s = s.time_s[win.first];
    win.end_s = s.time_s[win.last];
    trimmed.push_back(win);
  }
  return trimmed;
}

// ---- Options -------------------------------------------------------------------------------

bool ImuCalibrationOptions::Check(std::string* problem) const {
  auto fail = [problem](const std::string& what) {
    if (problem != nullptr) *problem = what;
    return false;
  };
  if (heading != HeadingSource::kReferenceMotion) {
    if (pose == ReferencePoseKind::kAPose && !std::isfinite(a_pose_arm_angle_deg)) {
      return fail(StrCat("a_pose_arm_angle_deg = ", a_pose_arm_angle_deg));
    }
    if (pose == ReferencePoseKind::kGiven &&
        (reference_pose.size() != kSmplNumPoseParams || !reference_pose.allFinite())) {
      return fail(StrCat("reference_pose needs ", kSmplNumPoseParams, " finite values, got ",
                         reference_pose.size()));
    }
    if (!std::isfinite(pose_time_s)) return fail(StrCat("pose_time_s = ", pose_time_s));
    if (!(std::isfinite(pose_window_s) && pose_window_s >= 0.0)) {
      return fail(StrCat("pose_window_s = ", pose_window_s));
    }
  }
  switch (heading) {
    case HeadingSource::kGiven:
      for (const auto& [name, g] : given_global_from_inertial) {
        if (!IsRotation(g)) {
          return fail(StrCat("given_global_from_inertial['", name, "'] is not a rotation"));
        }
      }
      break;
    case HeadingSource::kSharedFrameAlignedSensor:
      if (aligned_sensor.empty()) return fail("aligned_sensor is empty");
      if (!std::isfinite(aligned_time_s)) return fail(StrCat("aligned_time_s = ", aligned_time_s));
      if (!(std::isfinite(aligned_window_s) && aligned_window_s >= 0.0)) {
        return fail(StrCat("aligned_window_s = ", aligned_window_s));
      }
      break;
    case HeadingSource::kSharedFrameForwardAxis:
      if (forward_sensor.empty()) return fail("forward_sensor is empty");
      if (!forward_axis_in_sensor.allFinite() ||
          std::abs(forward_axis_in_sensor.norm() - 1.0) > 1e-6) {
        return fail("forward_axis_in_sensor must be a unit vector");
      }
      break;
    case HeadingSource::kReferenceMotion: {
      const ReferenceMotion& m = reference_motion;
      if (m.poses.size() != m.time_s.size()) {
        return fail(StrCat("reference_motion: ", m.time_s.size(), " times but ", m.poses.size(),
                           " poses"));
      }
      if (!m.valid.empty() && m.valid.size() != m.time_s.size()) {
        return fail(StrCat("reference_motion: ", m.time_s.size(), " times but ", m.valid.size(),
                           " valid flags"));
      }
      for (size_t f = 0; f < m.time_s.size(); ++f) {
        if (!std::isfinite(m.time_s[f]) || (f > 0 && !(m.time_s[f] > m.time_s[f - 1]))) {
          return fail(StrCat("reference_motion: frame ", f, ": time ", m.time_s[f],
                             " not finite and increasing"));
        }
        const bool valid = m.valid.empty() || m.valid[f];
        if (valid && (m.poses[f].size() != kSmplNumPoseParams || !m.poses[f].allFinite())) {
          return fail(StrCat("reference_motion: frame ", f, ": pose needs ", kSmplNumPoseParams,
                             " finite values, got ", m.poses[f].size()));
        }
      }
      if (heading_search_steps < 4) {
        return fail(StrCat("heading_search_steps = ", heading_search_steps, " (need ≥ 4)"));
      }
      if (refine_iterations < 0) return fail(StrCat("refine_iterations = ", refine_iterations));
      if (!(refine_tolerance_rad > 0.0)) {
        return fail(StrCat("refine_tolerance_rad = ", refine_tolerance_rad));
      }
      break;
    }
  }
  if (!(std::isfinite(gravity_mps2) && gravity_mps2 > 0.0)) {
    return fail(StrCat("gravity_mps2 = ", gravity_mps2));
  }
  if (estimate_acc_bias && !still.Check(problem)) return false;
  return true;
}

// ---- Results ---------------------------------------------------------------------------------

const SensorCalibration* ImuCalibration::Find(const std::string& name) const {
  for (const SensorCalibration& s : sensors) {
    if (s.name == name) return &s;
  }
  return nullptr;
}

std::string ImuCalibration::BriefReport() const {
  std::ostringstream out;
  out.setf(std::ios::fixed);
  out.precision(2);
  out << sensors.size() << " sensors, heading from " << HeadingSourceName(heading);
  double worst = 0.0;
  int biased = 0;
  for (const SensorCalibration& s : sensors) {
    worst = std::max(worst, heading == HeadingSource::kReferenceMotion ? s.fit_rms_deg
                                                                        : s.pose_spread_deg);
    if (s.has_acc_bias) ++biased;
  }
  if (heading == HeadingSource::kReferenceMotion) {
    out << ", fit rms <= " << worst << " deg";
  } else {
    out << ", " << ReferencePoseKindName(pose) << " spread <= " << worst << " deg";
  }
  if (heading == HeadingSource::kSharedFrameAlignedSensor) {
    out << ", aligned sensor off by " << aligned_residual_deg << " deg";
  }
  out << ", acc bias " << biased << "/" << sensors.size();
  return out.str();
}

// ---- Calibration -----------------------------------------------------------------------------

ImuCalibration CalibrateImu(const ImuRecording& imu, const std::vector<CalibrationSensor>& sensors,
                            const ImuCalibrationOptions& options) {
  std::string problem;
  if (!options.Check(&problem)) throw Error("ImuCalibrationOptions: " + problem);
  if (sensors.empty()) throw Error("calibration: no sensors to calibrate");
  std::vector<const ImuSensorData*> data;
  for (size_t i = 0; i < sensors.size(); ++i) {
    const CalibrationSensor& cs = sensors[i];
    for (size_t k = 0; k < i; ++k) {
      if (sensors[k].name == cs.name) {
        throw Error(StrCat("calibration: sensor '", cs.name, "' listed twice"));
      }
    }
    if (cs.bone < 0 || cs.bone >= kSmplNumJoints) {
      throw Error(StrCat("calibration: sensor '", cs.name, "': bone ", cs.bone,
                         " is not an SMPL joint (0..", kSmplNumJoints - 1, ")"));
    }
    const ImuSensorData& s = FindSensor(imu, cs.name, "sensor");
    if (!s.Check(&problem)) throw Error(StrCat("calibration: sensor '", cs.name, "': ", problem));
    data.push_back(&s);
  }

  ImuCalibration result;
  result.heading = options.heading;
  result.pose = options.pose;
  result.sensors.resize(sensors.size());
  for (size_t i = 0; i < sensors.size(); ++i) {
    result.sensors[i].name = sensors[i].name;
    result.sensors[i].bone = sensors[i].bone;
  }

  if (options.heading == HeadingSource::kReferenceMotion) {
    const ReferenceMotion& m = options.reference_motion;
    std::vector<std::vector<Eigen::Matrix3d>> bones;  // per frame, all joints (valid frames)
    std::vector<int> frames;
    for (size_t f = 0; f < m.time_s.size(); ++f) {
      if (!m.valid.empty() && !m.valid[f]) continue;
      bones.push_back(GlobalFromBoneRotations(m.poses[f]));
      frames.push_back(static_cast<int>(f));
    }
    for (size_t i = 0; i < sensors.size(); ++i) {
      std::vector<Eigen::Matrix3d> r, q;
      for (size_t k = 0; k < frames.size(); ++k) {
        Eigen::Matrix3d qi;
        if (!OrientationAt(*data[i], m.time_s[frames[k]], &qi)) continue;
        r.push_back(bones[k][sensors[i].bone]);
        q.push_back(qi);
      }
      if (r.size() < 3) {
        throw Error(StrCat("calibration: sensor '", sensors[i].name, "': only ", r.size(),
                           " reference-motion frames fall on valid samples (need ≥ 3)"));
      }
      const FitResult fit = FitHeadingAndMounting(r, q, options);
      SensorCalibration& out = result.sensors[i];
      out.global_from_inertial = GlobalFromInertialAtHeading(fit.psi);
      out.bone_from_sensor = fit.bone_from_sensor;
      out.fit_frames = static_cast<int>(r.size());
      out.fit_rms_deg = fit.rms_deg;
    }
  } else {
    const Eigen::VectorXd pose =
        ReferencePoseVector(options.pose, options.a_pose_arm_angle_deg, options.reference_pose);
    const std::vector<Eigen::Matrix3d> bone = GlobalFromBoneRotations(pose);
    std::vector<WindowMean> means;
    for (size_t i = 0; i < sensors.size(); ++i) {
      means.push_back(MeanOrientation(*data[i], options.pose_time_s, options.pose_window_s,
                                      StrCat(ReferencePoseKindName(options.pose), " window")));
    }
    // The heading(s).
    std::vector<Eigen::Matrix3d> g(sensors.size());
    switch (options.heading) {
      case HeadingSource::kGiven:
        for (size_t i = 0; i < sensors.size(); ++i) {
          const auto it = options.given_global_from_inertial.find(sensors[i].name);
          if (it == options.given_global_from_inertial.end()) {
            throw Error(StrCat("calibration: given_global_from_inertial has no entry for sensor '",
                               sensors[i].name, "'"));
          }
          g[i] = it->second;
        }
        break;
      case HeadingSource::kSharedFrameAlignedSensor: {
        const ImuSensorData& s = FindSensor(imu, options.aligned_sensor, "aligned_sensor");
        const WindowMean held = MeanOrientation(s, options.aligned_time_s,
                                                options.aligned_window_s, "aligned-sensor window");
        // Want G · Q̄ = body frame T: maximise tr(Tᵀ C Rz Q̄) = tr(Rz Q̄ Tᵀ C).
        const Eigen::Matrix3d& body = bone[kPelvis];
        const double psi = BestHeading(held.inertial_from_sensor * body.transpose() *
                                       YUpFromZUp());
        const Eigen::Matrix3d shared = GlobalFromInertialAtHeading(psi);
        result.aligned_residual_deg = AngleDeg(shared * held.inertial_from_sensor, body);
        result.aligned_samples = held.samples;
        std::fill(g.begin(), g.end(), shared);
        break;
      }
      case HeadingSource::kSharedFrameForwardAxis: {
        size_t k = 0;
        while (k < sensors.size() && sensors[k].name != options.forward_sensor) ++k;
        if (k == sensors.size()) {
          throw Error(StrCat("calibration: forward_sensor '", options.forward_sensor,
                             "' is not among the sensors to calibrate"));
        }
        const Eigen::Vector3d forward = HorizontalForward(bone[kPelvis]);
        const Eigen::Vector3d w = means[k].inertial_from_sensor * options.forward_axis_in_sensor;
        if (w.head<2>().norm() < kMinHorizontal) {
          throw Error(StrCat("calibration: forward_sensor '", options.forward_sensor,
                             "': its forward axis is nearly vertical in the pose window ",
                             "(horizontal part ", w.head<2>().norm(), "): no heading"));
        }
        // Maximise forwardᵀ C Rz(ψ) w = tr(Rz(ψ) w forwardᵀ C).
        const double psi = BestHeading(w * forward.transpose() * YUpFromZUp());
        std::fill(g.begin(), g.end(), GlobalFromInertialAtHeading(psi));
        break;
      }
      case HeadingSource::kReferenceMotion:
        break;  // handled above
    }
    for (size_t i = 0; i < sensors.size(); ++i) {
      SensorCalibration& out = result.sensors[i];
      out.global_from_inertial = g[i];
      // R_j · S = G · Q̄  ⇒  S = R_jᵀ · G · Q̄.
      out.bone_from_sensor = ProjectToSO3(bone[sensors[i].bone].transpose() * g[i] *
                                          means[i].inertial_from_sensor);
      out.pose_samples = means[i].samples;
      out.pose_spread_deg = means[i].spread_deg;
    }
  }

  for (size_t i = 0; i < sensors.size(); ++i) {
    SensorCalibration& out = result.sensors[i];
    out.heading_rad = HeadingOfGlobalFromInertial(out.global_from_inertial);
    if (options.estimate_acc_bias) EstimateBias(*data[i], options, &out);
  }
  return result;
}

// ---- Applying ------------------------------------------------------------------------------

CalibratedSensorData ApplyCalibration(const ImuSensorData& s, const SensorCalibration& c,
                                      double gravity_mps2) {
  VIPCAP_CHECK(std::isfinite(gravity_mps2) && gravity_mps2 > 0.0, "gravity_mps2 = ", gravity_mps2);
  VIPCAP_CHECK(s.name == c.name, "sensor '", s.name, "' with the calibration of '", c.name, "'");
  const int n = s.num_samples();
  VIPCAP_CHECK(static_cast<int>(s.inertial_from_sensor.size()) == n &&
                   static_cast<int>(s.acc_in_sensor.size()) == n &&
                   static_cast<int>(s.valid.size()) == n,
               "sensor '", s.name, "': inconsistent sizes");
  CalibratedSensorData out;
  out.name = s.name;
  out.bone = c.bone;
  out.time_s = s.time_s;
  out.global_from_bone.resize(n);
  out.acc_in_global.resize(n);
  out.valid = s.valid;
  const Eigen::Vector3d g_in_global(0.0, -gravity_mps2, 0.0);
  const Eigen::Vector3d bias = c.has_acc_bias ? c.acc_bias_in_sensor : Eigen::Vector3d::Zero();
  const Eigen::Matrix3d sensor_from_bone = c.bone_from_sensor.transpose();
  for (int k = 0; k < n; ++k) {
    if (!s.valid[k]) {
      out.global_from_bone[k] = Eigen::Matrix3d::Constant(kNaN);
      out.acc_in_global[k] = Eigen::Vector3d::Constant(kNaN);
      continue;
    }
    const Eigen::Matrix3d global_from_sensor =
        c.global_from_inertial * s.inertial_from_sensor[k].normalized().toRotationMatrix();
    out.global_from_bone[k] = global_from_sensor * sensor_from_bone;
    out.acc_in_global[k] = global_from_sensor * (s.acc_in_sensor[k] - bias) + g_in_global;
  }
  return out;
}

std::vector<CalibratedSensorData> ApplyCalibration(const ImuRecording& imu,
                                                   const ImuCalibration& calibration,
                                                   double gravity_mps2) {
  std::vector<CalibratedSensorData> out;
  for (const SensorCalibration& c : calibration.sensors) {
    out.push_back(ApplyCalibration(FindSensor(imu, c.name, "calibrated sensor"), c, gravity_mps2));
  }
  return out;
}

}  // namespace vipcap
