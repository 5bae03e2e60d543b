// The capture generator: options, randomness, motions, people, and the assembly of the
// in-memory capture (the IMU, camera and detection parts live in synth_imu.cc,
// synth_camera.cc and synth_detections.cc; writing in synth_write.cc).
#include "datasets/synth/synth.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <filesystem>
#include <limits>
#include <sstream>

#include "body/builtin_model.h"
#include "body/lbs.h"
#include "core/error.h"
#include "core/rotation.h"
#include "datasets/mocap/amass.h"
#include "datasets/mocap/builtin_motions.h"
#include "datasets/mocap/bvh.h"
#include "datasets/mocap/retarget.h"
#include "datasets/synth/synth_internal.h"

namespace fs = std::filesystem;

namespace vipcap {

using namespace synth_internal;  // NOLINT: the internals of this module

// ---- Randomness ------------------------------------------------------------------------------

uint64_t SynthSubSeed(uint64_t seed, uint64_t component, uint64_t index) {
  // SplitMix64 finaliser applied to a combination of the three words (each mixed separately,
  // so (seed, component, index) triples cannot collide by simple addition).
  auto mix = [](uint64_t z) {
    z += 0x9E3779B97F4A7C15ULL;
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
    return z ^ (z >> 31);
  };
  return mix(mix(mix(seed) ^ component) + index);
}

SynthRandom::SynthRandom(uint64_t seed) : engine_(seed) {}

double SynthRandom::Uniform() {
  return static_cast<double>(engine_() >> 11) * 0x1.0p-53;  // exactly representable, [0, 1)
}

double SynthRandom::Uniform(double lo, double hi) { return lo + (hi - lo) * Uniform(); }

double SynthRandom::Normal() {
  if (has_spare_) {
    has_spare_ = false;
    return spare_;
  }
  // Box–Muller: u1 in (0, 1] so the log is finite.
  const double u1 = 1.0 - Uniform();
  const double u2 = Uniform();
  const double r = std::sqrt(-2.0 * std::log(u1));
  spare_ = r * std::sin(2.0 * kPi * u2);
  has_spare_ = true;
  return r * std::cos(2.0 * kPi * u2);
}

int SynthRandom::UniformInt(int n) {
  VIPCAP_CHECK(n >= 1, "UniformInt needs n ≥ 1, got ", n);
  const int k = static_cast<int>(Uniform() * n);
  return std::min(k, n - 1);
}

Eigen::Vector3d SynthRandom::UnitVector() {
  // Uniform on the sphere: z uniform in [−1, 1], azimuth uniform (Archimedes).
  const double z = Uniform(-1.0, 1.0);
  const double phi = Uniform(0.0, 2.0 * kPi);
  const double r = std::sqrt(std::max(0.0, 1.0 - z * z));
  return Eigen::Vector3d(r * std::cos(phi), r * std::sin(phi), z);
}

// ---- Profiles and options -----------------------------------------------------------------

const char* SynthProfileName(SynthProfile profile) {
  switch (profile) {
    case SynthProfile::kClean: return "clean";
    case SynthProfile::kRealistic: return "realistic";
    case SynthProfile::kHarsh: return "harsh";
    case SynthProfile::kForeign: return "foreign";
  }
  return "?";
}

bool ParseSynthProfile(const std::string& name, SynthProfile* profile) {
  for (SynthProfile p : {SynthProfile::kClean, SynthProfile::kRealistic, SynthProfile::kHarsh,
                         SynthProfile::kForeign}) {
    if (name == SynthProfileName(p)) {
      *profile = p;
      return true;
    }
  }
  return false;
}

NoiseProfile MakeNoiseProfile(SynthProfile profile) {
  NoiseProfile n;
  n.name = SynthProfileName(profile);
  if (profile == SynthProfile::kClean) return n;  // the defaults are "nothing"
  // realistic: Xsens MTw (data sheet: roll/pitch ≈ 0.5°, heading ≈ 1° RMS dynamic; accelerometer
  // noise 200 µg/√Hz ≈ 0.01 m/s² at 60 Hz, here raised to 0.05 for soft-tissue motion; gyro
  // 0.01 °/s/√Hz) and OpenPose on a 320×240 image (1–2 px, a few % missed keypoints).
  n.orientation_noise_deg = 0.6;  // ≈ 1° RMS total angle (√3 × 0.6)
  n.heading_drift_deg = 3.0;
  n.heading_drift_time_constant_s = 30.0;
  n.sensor_offset_deg = 8.0;
  n.acc_noise_mps2 = 0.05;
  n.acc_bias_mps2 = 0.05;
  n.gyro_noise_radps = 0.002;
  n.gyro_bias_radps = 0.005;
  n.dropout_rate_hz = 0.02;
  n.dropout_mean_samples = 6.0;
  n.keypoint_noise_px = 1.5;
  n.keypoint_outlier_prob = 0.01;
  n.keypoint_outlier_px = 15.0;
  n.left_right_swap_prob = 0.005;
  n.missed_joint_prob = 0.03;
  n.missed_frame_prob = 0.01;
  n.confidence_min = 0.6;
  n.confidence_max = 0.95;
  n.occlusion = true;
  n.occluded_miss_prob = 0.7;
  if (profile == SynthProfile::kRealistic) return n;
  if (profile == SynthProfile::kForeign) {
    // realistic noise, but a generator unlike the solver's model: sites 3–6 cm off the
    // landmarks, straps rotated U(15°, 45°), OpenPose-like keypoints with their own noise.
    n.sensor_offset_deg = 30.0;
    n.sensor_site_offset_min_m = 0.03;
    n.sensor_site_offset_max_m = 0.06;
    n.keypoint_offset_scale = 1.0;
    n.keypoint_offset_jitter_m = 0.01;
    n.per_keypoint_noise = true;
    return n;
  }
  // harsh: 2–3× realistic, magnetic disturbances, more swaps and misses.
  n.orientation_noise_deg = 1.5;
  n.heading_drift_deg = 8.0;
  n.heading_drift_time_constant_s = 20.0;
  n.heading_jump_rate_hz = 0.05;
  n.heading_jump_deg = 10.0;
  n.sensor_offset_deg = 20.0;
  n.acc_noise_mps2 = 0.15;
  n.acc_bias_mps2 = 0.15;
  n.gyro_noise_radps = 0.006;
  n.gyro_bias_radps = 0.015;
  n.dropout_rate_hz = 0.1;
  n.dropout_mean_samples = 20.0;
  n.keypoint_noise_px = 4.0;
  n.keypoint_outlier_prob = 0.04;
  n.keypoint_outlier_px = 30.0;
  n.left_right_swap_prob = 0.03;
  n.missed_joint_prob = 0.1;
  n.missed_frame_prob = 0.05;
  n.confidence_min = 0.4;
  n.confidence_max = 0.9;
  n.occluded_miss_prob = 0.85;
  return n;
}

bool NoiseProfile::Check(std::string* problem) const {
  auto fail = [&](const std::string& what) {
    if (problem) *problem = what;
    return false;
  };
  const std::pair<const char*, double> non_negative[] = {
      {"orientation_noise_deg", orientation_noise_deg},
      {"heading_drift_deg", heading_drift_deg},
      {"heading_jump_rate_hz", heading_jump_rate_hz},
      {"heading_jump_deg", heading_jump_deg},
      {"heading_drift_rate_deg_per_s", heading_drift_rate_deg_per_s},
      {"sensor_offset_deg", sensor_offset_deg},
      {"acc_noise_mps2", acc_noise_mps2},
      {"acc_bias_mps2", acc_bias_mps2},
      {"gyro_noise_radps", gyro_noise_radps},
      {"gyro_bias_radps", gyro_bias_radps},
      {"dropout_rate_hz", dropout_rate_hz},
      {"keypoint_noise_px", keypoint_noise_px},
      {"keypoint_outlier_px", keypoint_outlier_px},
      {"occlusion_margin_m", occlusion_margin_m},
      {"self_occlusion_margin_m", self_occlusion_margin_m},
      {"occluded_noise_factor", occluded_noise_factor},
      {"sensor_site_offset_min_m", sensor_site_offset_min_m},
      {"sensor_site_offset_max_m", sensor_site_offset_max_m},
      {"keypoint_offset_scale", keypoint_offset_scale},
      {"keypoint_offset_jitter_m", keypoint_offset_jitter_m}};
  for (const auto& [key, value] : non_negative) {
    if (!std::isfinite(value) || value < 0.0) return fail(StrCat(key, ": ", value, " must be ≥ 0"));
  }
  const std::pair<const char*, double> probabilities[] = {
      {"keypoint_outlier_prob", keypoint_outlier_prob},
      {"left_right_swap_prob", left_right_swap_prob},
      {"missed_joint_prob", missed_joint_prob},
      {"missed_frame_prob", missed_frame_prob},
      {"occluded_miss_prob", occluded_miss_prob},
      {"confidence_min", confidence_min},
      {"confidence_max", confidence_max},
      {"poor_confidence_max", poor_confidence_max}};
  for (const auto& [key, value] : probabilities) {
    if (!(value >= 0.0 && value <= 1.0)) return fail(StrCat(key, ": ", value, " must be in [0, 1]"));
  }
  if (!(heading_drift_time_constant_s > 0.0) || !std::isfinite(heading_drift_time_constant_s)) {
    return fail("heading_drift_time_constant_s: must be > 0");
  }
  if (!(dropout_mean_samples >= 1.0) || !std::isfinite(dropout_mean_samples)) {
    return fail("dropout_mean_samples: must be ≥ 1");
  }
  if (confidence_min > confidence_max || confidence_min <= 0.0) {
    return fail("confidence_min/max: need 0 < min ≤ max ≤ 1");
  }
  if (poor_confidence_max < 0.05) return fail("poor_confidence_max: must be ≥ 0.05");
  if (min_keypoints < 1) return fail("min_keypoints: must be ≥ 1");
  if (sensor_site_offset_min_m > sensor_site_offset_max_m || sensor_site_offset_max_m > 0.2) {
    return fail("sensor_site_offset_min_m/max_m: need 0 ≤ min ≤ max ≤ 0.2 (m)");
  }
  if (keypoint_offset_scale > 5.0 || keypoint_offset_jitter_m > 0.2) {
    return fail("keypoint_offset_scale ≤ 5, keypoint_offset_jitter_m ≤ 0.2 (m)");
  }
  return true;
}

bool SynthOptions::Check(std::string* problem) const {
  auto fail = [&](const std::string& what) {
    if (problem) *problem = what;
    return false;
  };
  std::string noise_problem;
  if (!noise.Check(&noise_problem)) return fail("noise." + noise_problem);
  if (motion.empty()) return fail("motion: must not be empty");
  if (!(calibration_still_s >= 0.0) || !(calibration_blend_s >= 0.0)) {
    return fail("calibration_still_s, calibration_blend_s: must be ≥ 0 (s)");
  }
  if (calibration_still_s > 0.0 && calibration_still_s < 0.3) {
    return fail(StrCat("calibration_still_s: ", calibration_still_s, " s is too short to hold a pose (≥ 0.3 s, or 0)"));
  }
  if (!(shared_heading_spread_deg >= 0.0)) return fail("shared_heading_spread_deg: must be ≥ 0");
  if (people < 1) return fail(StrCat("people: ", people, " must be ≥ 1"));
  if (people > 16) return fail(StrCat("people: ", people, " is more than 16"));
  if (bystanders < 0 || bystanders > 16) {
    return fail(StrCat("bystanders: ", bystanders, " must be in 0..16"));
  }
  if (bystanders > 0 && !video) {
    return fail("bystanders: they appear only in the video (drop the bystanders or enable video)");
  }
  if (!(seconds >= 0.0) || !std::isfinite(seconds)) return fail("seconds: must be ≥ 0");
  if (!(imu_rate_hz > 0.0) || imu_rate_hz > 2000.0) return fail("imu_rate_hz: must be in (0, 2000]");
  if (!(person_spacing_m >= 0.0) || !std::isfinite(person_spacing_m)) {
    return fail("person_spacing_m: must be ≥ 0");
  }
  if (!(person_time_offset_s >= 0.0) || !std::isfinite(person_time_offset_s)) {
    return fail("person_time_offset_s: must be ≥ 0");
  }
  if (!(betas_std >= 0.0) || betas_std > 3.0) return fail("betas_std: must be in [0, 3]");
  if (video) {
    if (!(video_rate_hz > 0.0) || video_rate_hz > 1000.0) {
      return fail("video_rate_hz: must be in (0, 1000]");
    }
    if (!(video_time_offset_s >= 0.0) || !std::isfinite(video_time_offset_s)) {
      return fail("video_time_offset_s: must be ≥ 0");
    }
    if (image_width < 16 || image_height < 16 || image_width > 8192 || image_height > 8192) {
      return fail(StrCat("image size ", image_width, "×", image_height, " must be 16..8192 px"));
    }
    if (!(focal_px >= 0.0) || !std::isfinite(focal_px)) return fail("focal_px: must be ≥ 0");
    if (!(camera_distance_m >= 0.5) || !std::isfinite(camera_distance_m)) {
      return fail("camera_distance_m: must be ≥ 0.5");
    }
    if (!(camera_distance_variation_m >= 0.0) ||
        camera_distance_variation_m > 0.5 * camera_distance_m) {
      return fail("camera_distance_variation_m: must be in [0, camera_distance_m / 2]");
    }
    if (!(camera_height_m > 0.1) || camera_height_m > 10.0) {
      return fail("camera_height_m: must be in (0.1, 10]");
    }
    if (!(camera_arc_deg >= 0.0) || camera_arc_deg > 180.0) {
      return fail("camera_arc_deg: must be in [0, 180]");
    }
    if (!(camera_arc_period_s > 0.0) || !std::isfinite(camera_arc_period_s)) {
      return fail("camera_arc_period_s: must be > 0");
    }
    if (!(camera_jitter_deg >= 0.0) || camera_jitter_deg > 20.0) {
      return fail("camera_jitter_deg: must be in [0, 20]");
    }
    if (!(tag_size_m > 0.01) || tag_size_m > 2.0) return fail("tag_size_m: must be in (0.01, 2]");
    if (board_rows < 1 || board_cols < 1 || board_rows * board_cols > 48) {
      return fail("board_rows × board_cols: 1..48 tags per panel");
    }
    if (!(board_distance_m > 0.3) || !std::isfinite(board_distance_m)) {
      return fail("board_distance_m: must be > 0.3");
    }
    if (render_supersample < 1 || render_supersample > 8) {
      return fail("render_supersample: must be in 1..8");
    }
    if (scene_texture_pixels != 0 && (scene_texture_pixels < 16 || scene_texture_pixels > 8192)) {
      return fail("scene_texture_pixels: 0 (automatic) or 16..8192");
    }
  }
  return true;
}

std::vector<SynthSensorSpec> SynthSensorLayout(bool validation_sensors) {
  std::vector<SynthSensorSpec> layout = {
      {"left_wrist", landmarks::kLeftWristImu, kLeftElbow, SensorRole::kTracking},
      {"right_wrist", landmarks::kRightWristImu, kRightElbow, SensorRole::kTracking},
      {"left_shin", landmarks::kLeftShinImu, kLeftKnee, SensorRole::kTracking},
      {"right_shin", landmarks::kRightShinImu, kRightKnee, SensorRole::kTracking},
      {"head", landmarks::kHeadImu, kHead, SensorRole::kTracking},
      {"back", landmarks::kBackImu, kPelvis, SensorRole::kTracking},
  };
  if (validation_sensors) {
    layout.push_back({"left_upper_arm", landmarks::kLeftUpperArmImu, kLeftShoulder,
                      SensorRole::kValidation});
    layout.push_back({"right_upper_arm", landmarks::kRightUpperArmImu, kRightShoulder,
                      SensorRole::kValidation});
    layout.push_back({"left_thigh", landmarks::kLeftThighImu, kLeftHip, SensorRole::kValidation});
    layout.push_back({"right_thigh", landmarks::kRightThighImu, kRightHip,
                      SensorRole::kValidation});
  }
  return layout;
}

std::string SynthStats::Summary() const {
  return StrCat(imu_samples, " IMU samples per sensor, ", dropout_events, " dropouts (",
                masked_samples, " samples masked), ", video_frames, " video frames (",
                missed_frames, " without detections), keypoints: ", keypoints_in_view,
                " in view, ", keypoints_missed, " missed, ", keypoints_occluded, " occluded; ",
                people_dropped, " person-frames dropped");
}

void SampleMotion(const Motion& motion, double t, double* pose72, Eigen::Vector3d* trans) {
  const int n = motion.num_frames();
  VIPCAP_CHECK(n >= 1 && motion.fps > 0.0, "SampleMotion needs a non-empty motion");
  const double s = std::clamp(t * motion.fps, 0.0, static_cast<double>(n - 1));
  const double nearest = std::round(s);
  if (std::abs(s - nearest) <= 1e-9 * std::max(1.0, s)) {
    const int i = static_cast<int>(nearest);
    for (int c = 0; c < kSmplNumPoseParams; ++c) pose72[c] = motion.poses(i, c);
    *trans = motion.trans.row(i).transpose();
    return;
  }
  const int i0 = std::min(static_cast<int>(std::floor(s)), n - 2);
  const double a = s - i0;
  for (int j = 0; j < kSmplNumJoints; ++j) {
    const Eigen::Quaterniond q0 =
        AxisAngleToQuaternion(Eigen::Vector3d(motion.poses.block<1, 3>(i0, 3 * j).transpose()));
    const Eigen::Quaterniond q1 = AxisAngleToQuaternion(
        Eigen::Vector3d(motion.poses.block<1, 3>(i0 + 1, 3 * j).transpose()));
    Eigen::Map<Eigen::Vector3d>(pose72 + 3 * j) = QuaternionToAxisAngle(Slerp(q0, q1, a));
  }
  *trans = ((1.0 - a) * motion.trans.row(i0) + a * motion.trans.row(i0 + 1)).transpose();
}

// ---- Internals shared with the other synth files ------------------------------------------

namespace synth_internal {

RowMatrixX3d RestJointsOf(const BodyModel& model, const Eigen::VectorXd& betas) {
  RowMatrixX3d joints(model.num_joints(), 3);
  RestJoints(model, betas.data(), static_cast<int>(betas.size()), joints.data());
  return joints;
}

namespace {
RowMatrixX3d ShapedRest(const BodyModel& model, const Eigen::VectorXd& betas) {
  const BodyModelData& d = model.data();
  Eigen::VectorXd offsets = d.shapedirs.leftCols(betas.size()) * betas;
  RowMatrixX3d v = d.v_template;
  v += Eigen::Map<const RowMatrixX3d>(offsets.data(), v.rows(), 3);
  return v;
}
}  // namespace

double RestSoleY(const BodyModel& model, const Eigen::VectorXd& betas) {
  return ShapedRest(model, betas).col(1).minCoeff();
}

double RestHeight(const BodyModel& model, const Eigen::VectorXd& betas) {
  const RowMatrixX3d v = ShapedRest(model, betas);
  return v.col(1).maxCoeff() - v.col(1).minCoeff();
}

Eigen::Matrix3d RotY(double angle) {
  return Eigen::AngleAxisd(angle, Eigen::Vector3d::UnitY()).toRotationMatrix();
}

RowMatrixX3d PosedJoints(const BodyModel& model, const double* pose72,
                         const Eigen::VectorXd& betas, const Eigen::Vector3d& trans) {
  const int J = model.num_joints();
  std::vector<double> rest(3 * J);
  RestJoints(model, betas.data(), static_cast<int>(betas.size()), rest.data());
  std::vector<RigidTransform<double>> world(J);
  WorldFromJoints(model, pose72, rest.data(), trans.data(), world.data());
  RowMatrixX3d joints(J, 3);
  for (int j = 0; j < J; ++j) joints.row(j) = world[j].translation.transpose();
  return joints;
}

RowMatrixX3d PosedVertices(const BodyModel& model, const double* pose72,
                           const Eigen::VectorXd& betas, const Eigen::Vector3d& trans) {
  RowMatrixX3d v(model.num_vertices(), 3);
  SkinVertices(model, pose72, betas.data(), static_cast<int>(betas.size()), trans.data(),
               v.data());
  return v;
}

}  // namespace synth_internal

// ---- Motions ---------------------------------------------------------------------------------

namespace {

enum class MotionKind { kBuiltin, kAmass, kBvh };

struct MotionSpec {
  MotionKind kind = MotionKind::kBuiltin;
  std::string name;  // builtin name or path
};

std::string Lower(std::string s) {
  for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

MotionSpec ParseMotionSpec(const std::string& spec) {
  MotionSpec out;
  if (spec.rfind("builtin:", 0) == 0) {
    out.kind = MotionKind::kBuiltin;
    out.name = spec.substr(8);
    const std::vector<std::string> names = BuiltinMotionNames();
    if (std::find(names.begin(), names.end(), out.name) == names.end()) {
      std::string known;
      for (const std::string& n : names) known += (known.empty() ? "builtin:" : ", builtin:") + n;
      throw InputError(spec, "unknown built-in motion '", out.name, "' (known: ", known, ")");
    }
    return out;
  }
  const std::string ext = Lower(fs::path(spec).extension().string());
  if (ext == ".npz") {
    out.kind = MotionKind::kAmass;
  } else if (ext == ".bvh") {
    out.kind = MotionKind::kBvh;
  } else {
    throw InputError(spec, "not a motion: expected builtin:NAME (",
                     [] {
                       std::string k;
                       for (const std::string& n : BuiltinMotionNames()) k += (k.empty() ? "" : ", ") + n;
                       return k;
                     }(),
                     "), an AMASS .npz or a .bvh file");
  }
  std::error_code ec;
  if (!fs::is_regular_file(spec, ec)) throw InputError(spec, "motion file not found");
  out.name = spec;
  return out;
}

// A source motion, read once; per-person versions follow from the person's rest joints.
struct SourceMotion {
  MotionSpec spec;
  Motion amass_zup;  // kAmass: as stored (z up)
  BvhMotion bvh;     // kBvh
  double duration_s = 0.0;  // of the file motion
};

SourceMotion LoadSource(const MotionSpec& spec) {
  SourceMotion src;
  src.spec = spec;
  if (spec.kind == MotionKind::kAmass) {
    AmassOptions ao;
    ao.up_axis = AmassUpAxis::kKeepZUp;
    src.amass_zup = ReadAmass(spec.name, ao);
    src.duration_s = src.amass_zup.duration();
  } else if (spec.kind == MotionKind::kBvh) {
    src.bvh = ReadBvh(spec.name);
    src.duration_s = src.bvh.num_frames() > 1 ? (src.bvh.num_frames() - 1) * src.bvh.frame_time : 0.0;
  }
  return src;
}

// The person's motion at the IMU rate over [start, start + (M − 1) / rate].
Motion PersonMotion(const BodyModel& model, const SourceMotion& src, const SynthOptions& options,
                    const Eigen::VectorXd& betas, double start_s, int num_samples) {
  const double rate = options.imu_rate_hz;
  const RowMatrixX3d rest = RestJointsOf(model, betas);
  Motion m;
  if (src.spec.kind == MotionKind::kBuiltin) {
    BuiltinMotionOptions bo;
    bo.rest_joints = rest;
    bo.sole_y = RestSoleY(model, betas);
    // One extra second so the slice never runs short through rounding.
    m = MakeBuiltinMotion(src.spec.name, rate, start_s + num_samples / rate + 1.0, bo);
  } else {
    Motion native;
    if (src.spec.kind == MotionKind::kAmass) {
      native = RotateMotionWorld(src.amass_zup, YUpFromZUp(), rest.row(0).transpose());
    } else {
      RetargetOptions ro;
      ro.target_rest_joints = rest;
      native = RetargetBvh(src.bvh, ro);
    }
    m = ResampleMotion(native, rate);
  }
  const int begin = static_cast<int>(std::llround(start_s * rate));
  VIPCAP_CHECK(begin + num_samples <= m.num_frames(), "motion too short: ", m.num_frames(),
               " frames, need ", begin + num_samples);
  Motion out = SliceMotion(m, begin, begin + num_samples);
  out.betas = betas;
  out.gender = "neutral";
  out.source = options.motion;
  return out;
}

Eigen::VectorXd RandomBetas(SynthRandom* rng, double std_dev) {
  Eigen::VectorXd b(kSmplNumBetas);
  for (int i = 0; i < kSmplNumBetas; ++i) {
    b[i] = std::clamp(rng->Normal() * std_dev, -3.0 * std_dev, 3.0 * std_dev);
  }
  return b;
}

// Facing direction (x, z) of the root at frame `i`.
Eigen::Vector2d Facing(const Motion& m, int i) {
  const Eigen::Vector3d f =
      ExpSO3(Eigen::Vector3d(m.poses.block<1, 3>(i, 0).transpose())) * Eigen::Vector3d::UnitZ();
  Eigen::Vector2d h(f.x(), f.z());
  return h.norm() > 1e-6 ? Eigen::Vector2d(h.normalized()) : Eigen::Vector2d(0.0, 1.0);
}

std::string SequenceName(const SynthOptions& o) {
  std::string base = o.motion.rfind("builtin:", 0) == 0 ? o.motion.substr(8)
                                                          : fs::path(o.motion).stem().string();
  for (char& c : base) {
    if (!std::isalnum(static_cast<unsigned char>(c)) && c != '_' && c != '-') c = '_';
  }
  return StrCat("synth_", base, "_", o.noise.name, "_seed", o.seed);
}

Pw3dKeypoints ZeroKeypoints() { return Pw3dKeypoints::Zero(); }

// 60 Hz versions of a quantity sampled at the IMU rate (linear interpolation, clamped).
std::vector<double> ResampleLinear(const std::vector<double>& values, double rate, int m60) {
  std::vector<double> out(m60);
  for (int i = 0; i < m60; ++i) {
    const double s = std::clamp(i / kPw3dImuRateHz * rate, 0.0, values.size() - 1.0);
    const int i0 = std::min(static_cast<int>(std::floor(s)), static_cast<int>(values.size()) - 1);
    const int i1 = std::min(i0 + 1, static_cast<int>(values.size()) - 1);
    const double a = s - i0;
    out[i] = (1.0 - a) * values[i0] + a * values[i1];
  }
  return out;
}

}  // namespace

// ---- The calibration routine ------------------------------------------------------------------

int RoutineFrames(const SynthOptions& o) {
  if (!(o.calibration_still_s > 0.0)) return 0;
  return static_cast<int>(std::llround((o.calibration_still_s + o.calibration_blend_s) * o.imu_rate_hz));
}

// A still T-pose facing the motion's first facing, feet on the floor, then a C¹ blend (per-joint
// slerp, smoothstep) into the motion's first frame; the motion follows unchanged.
Motion PrependCalibrationRoutine(const BodyModel& model, const Eigen::VectorXd& betas,
                                 const SynthOptions& o, const Motion& motion) {
  const int total = RoutineFrames(o);
  if (total == 0) return motion;
  const int still = static_cast<int>(std::llround(o.calibration_still_s * o.imu_rate_hz));
  const Eigen::Vector2d facing = Facing(motion, 0);
  Eigen::VectorXd tpose = Eigen::VectorXd::Zero(kSmplNumPoseParams);
  tpose(1) = std::atan2(facing.x(), facing.y());
  const Eigen::Vector3d t0 = motion.trans.row(0).transpose();
  const Eigen::Vector3d ttpose(t0.x(), -RestSoleY(model, betas), t0.z());
  Motion out = motion;
  const int M = motion.num_frames();
  out.poses.resize(total + M, kSmplNumPoseParams);
  out.trans.resize(total + M, 3);
  for (int k = 0; k < total; ++k) {
    const double x = k < still ? 0.0 : (k - still + 1.0) / (total - still + 1.0);
    const double a = x * x * (3.0 - 2.0 * x);
    for (int j = 0; j < kSmplNumJoints; ++j) {
      const Eigen::Quaterniond q0 = AxisAngleToQuaternion(Eigen::Vector3d(tpose.segment<3>(3 * j)));
      const Eigen::Quaterniond q1 =
          AxisAngleToQuaternion(Eigen::Vector3d(motion.poses.block<1, 3>(0, 3 * j).transpose()));
      out.poses.block<1, 3>(k, 3 * j) = QuaternionToAxisAngle(q0.slerp(a, q1)).transpose();
    }
    out.trans.row(k) = ((1.0 - a) * ttpose + a * t0).transpose();
  }
  out.poses.bottomRows(M) = motion.poses;
  out.trans.bottomRows(M) = motion.trans;
  return out;
}

// The routine before every wearer's motion (the same length for all); sets the capture's length
// and routine_s. Returns the frames added.
int AddCalibrationRoutine(const BodyModel& model, const SynthOptions& options, SynthCapture* cap) {
  const int routine = RoutineFrames(options);
  for (SynthPerson& person : cap->persons) {
    person.motion = PrependCalibrationRoutine(model, person.betas, options, person.motion);
  }
  cap->duration_s = (cap->persons.front().motion.num_frames() - 1) / options.imu_rate_hz;
  cap->routine_s = routine / options.imu_rate_hz;
  return routine;
}

// capture.json's declaration of the routine (none without one). With video: "video" or
// "shared". IMU-only: a shared inertial frame is declared as the back sensor's z axis pointing
// forward in the pose (its bone's forward axis; the mounting offset makes that declaration as
// wrong as a real strap's), independent headings not at all (nothing could give them).
std::optional<CaptureCalibration> RoutineDeclaration(const SynthOptions& o) {
  if (RoutineFrames(o) == 0 || (!o.video && !o.shared_inertial_heading)) return std::nullopt;
  CaptureCalibration cal;
  cal.pose = "tpose";
  cal.start_s = 0.1;  // inside the still T-pose, away from its ends
  cal.duration_s = std::max(0.05, o.calibration_still_s - 0.2);
  if (o.video) {
    cal.heading = o.shared_inertial_heading ? "shared" : "video";
    return cal;
  }
  for (const SynthSensorSpec& s : SynthSensorLayout(o.validation_sensors)) {
    if (s.bone == kPelvis && s.role == SensorRole::kTracking) cal.heading = StrCat("forward:", s.name, ":0,0,1");
  }
  return cal;
}

// The reference's campose_valid: the frames after the routine (evaluation covers the motion).
std::vector<bool> MotionFrames(const std::vector<double>& frame_times, double routine_s, bool video) {
  std::vector<bool> valid(frame_times.size(), video);
  for (size_t f = 0; f < frame_times.size(); ++f) valid[f] = valid[f] && frame_times[f] >= routine_s;
  return valid;
}

// ---- The capture -----------------------------------------------------------------------------

namespace {

// The capture's length in IMU samples M and the wearers' start offset (s) in a file motion.
int CaptureSamples(const MotionSpec& spec, const SourceMotion& src, const SynthOptions& options,
                   double* offset_out) {
  const int P = options.people;
  const double rate = options.imu_rate_hz;
  double length = 0.0, offset = options.person_time_offset_s;
  if (spec.kind == MotionKind::kBuiltin) {
    length = options.seconds > 0.0 ? options.seconds : kSynthDefaultBuiltinSeconds;
  } else {
    const double d = src.duration_s;
    length = options.seconds > 0.0 ? std::min(options.seconds, d) : d;
    if (P > 1 && (P - 1) * offset > d - length) offset = std::max(0.0, (d - length) / (P - 1));
    // Round the offset to whole IMU samples so every slice stays inside the file.
    offset = std::floor(offset * rate) / rate;
  }
  const int M = static_cast<int>(std::floor(length * rate + 1e-9)) + 1;
  if (M < 3) {
    throw InputError(options.motion, "motion too short: ", length, " s gives ", M,
                     " IMU samples at ", rate, " Hz (need ≥ 3)");
  }
  *offset_out = offset;
  return M;
}

// The wearers: betas, motions (M samples each, started `offset` apart in a file motion).
void AddWearers(const BodyModel& model, const MotionSpec& spec, const SourceMotion& src,
                const SynthOptions& options, double offset, int M, SynthCapture* cap_out) {
  SynthCapture& cap = *cap_out;
  const int P = options.people;
  const double rate = options.imu_rate_hz;
  for (int p = 0; p < P; ++p) {
    SynthPerson person;
    person.id = StrCat("person", p);
    SynthRandom rng(SynthSubSeed(options.seed, kBetas, p));
    person.betas = RandomBetas(&rng, options.betas_std);
    double start = p * offset;
    if (spec.kind != MotionKind::kBuiltin) {
      // Clamp so the slice fits the resampled file motion (frames k / rate ≤ duration).
      const int available = static_cast<int>(std::floor(src.duration_s * rate + 1e-9)) + 1;
      const int begin = std::min(static_cast<int>(std::llround(start * rate)), available - M);
      start = std::max(0, begin) / rate;
    }
    person.motion = PersonMotion(model, src, options, person.betas, start, M);
    cap.persons.push_back(std::move(person));
  }
}

// File motions: each wearer's lowest vertex (over ≤ 40 sampled frames) on the floor y = 0.
void PutOnTheFloor(const BodyModel& model, int M, SynthCapture* cap) {
  for (SynthPerson& person : cap->persons) {
    double min_y = std::numeric_limits<double>::infinity();
    const int samples = std::min(M, 40);
    for (int i = 0; i < samples; ++i) {
      const int k = samples == 1 ? 0 : static_cast<int>(std::llround(i * (M - 1.0) / (samples - 1)));
      const RowMatrixX3d v =
          PosedVertices(model, person.motion.poses.row(k).data(), person.betas,
                        person.motion.trans.row(k).transpose());
      min_y = std::min(min_y, v.col(1).minCoeff());
    }
    person.motion.trans.col(1).array() -= min_y;
  }
}

// Side by side, perpendicular to wearer 0's initial facing; then the pelvis paths' bounding box
// (x, z) centred on the origin.
void PlaceSideBySide(const BodyModel& model, const SynthOptions& options, int M, SynthCapture* cap_out) {
  SynthCapture& cap = *cap_out;
  const int P = options.people;
  const Eigen::Vector2d forward = Facing(cap.persons[0].motion, 0);
  const Eigen::Vector2d left(forward.y(), -forward.x());  // up × forward, in (x, z)
  for (int p = 0; p < P; ++p) {
    const double s = (p - 0.5 * (P - 1)) * options.person_spacing_m;
    cap.persons[p].motion.trans.col(0).array() += s * left.x();
    cap.persons[p].motion.trans.col(2).array() += s * left.y();
  }
  Eigen::Vector2d lo = Eigen::Vector2d::Constant(std::numeric_limits<double>::infinity());
  Eigen::Vector2d hi = -lo;
  for (const SynthPerson& person : cap.persons) {
    const Eigen::Vector3d j0 = RestJointsOf(model, person.betas).row(0).transpose();
    for (int k = 0; k < M; ++k) {
      const Eigen::Vector2d xz(j0.x() + person.motion.trans(k, 0), j0.z() + person.motion.trans(k, 2));
      lo = lo.cwiseMin(xz);
      hi = hi.cwiseMax(xz);
    }
  }
  const Eigen::Vector2d centre = 0.5 * (lo + hi);
  for (SynthPerson& person : cap.persons) {
    person.motion.trans.col(0).array() -= centre.x();
    person.motion.trans.col(2).array() -= centre.y();
  }
}

// Bystander b walks a straight line past the subjects (builtin:walk, own betas and pace).
SynthBystander MakeBystander(const BodyModel& model, const SynthOptions& options, const CentroidPath& centroid,
                             const SynthCapture& cap, int b) {
  const double rate = options.imu_rate_hz;
  SynthRandom rng(SynthSubSeed(options.seed, kBystander, b));
  SynthBystander by;
  by.betas = RandomBetas(&rng, options.betas_std);
  const double heading = rng.Uniform(0.0, 2.0 * kPi);
  const double t_cross = rng.Uniform(0.2, 0.8) * cap.duration_s;
  const double miss = rng.Uniform(0.8, 2.5) * (rng.Bernoulli(0.5) ? 1.0 : -1.0);
  const double cycle = rng.Uniform(0.9, 1.2);  // gait cycle (s): a different pace each
  BuiltinMotionOptions bo;
  bo.rest_joints = RestJointsOf(model, by.betas);
  bo.sole_y = RestSoleY(model, by.betas);
  bo.cycle_seconds = cycle;
  Motion walk = MakeBuiltinMotion("walk", rate, cap.duration_s + 1.0, bo);
  const Eigen::Vector3d j0 = bo.rest_joints.row(0).transpose();
  walk = RotateMotionWorld(walk, RotY(heading), j0);
  const Eigen::Vector3d dir = RotY(heading) * Eigen::Vector3d::UnitZ();
  const Eigen::Vector2d side(dir.z(), -dir.x());
  const Eigen::Vector2d target = centroid.At(t_cross) + miss * side;
  double pose[kSmplNumPoseParams];
  Eigen::Vector3d tr;
  SampleMotion(walk, t_cross, pose, &tr);
  const Eigen::Vector3d pelvis = j0 + tr;
  walk.trans.col(0).array() += target.x() - pelvis.x();
  walk.trans.col(2).array() += target.y() - pelvis.z();
  const int N = cap.num_video_frames();
  by.video_poses.resize(N, kSmplNumPoseParams);
  by.video_trans.resize(N, 3);
  for (int f = 0; f < N; ++f) {
    SampleMotion(walk, cap.video_times[f], by.video_poses.row(f).data(), &tr);
    by.video_trans.row(f) = tr.transpose();
  }
  return by;
}

// Video: frame times, poses at the frames, camera, boards, bystanders, detections.
void SynthesizeVideo(const BodyModel& model, const SynthOptions& options, SynthCapture* cap_out,
                     std::vector<std::vector<Pw3dKeypoints>>* wearer_poses2d,
                     std::vector<std::vector<Pw3dKeypoints>>* bystander_poses2d) {
  SynthCapture& cap = *cap_out;
  const double span = cap.duration_s - options.video_time_offset_s;
  if (span < 0.0) {
    throw InputError(options.motion, "capture of ", cap.duration_s,
                     " s is shorter than the video time offset ", options.video_time_offset_s,
                     " s");
  }
  const int N = static_cast<int>(std::floor(span * options.video_rate_hz + 1e-9)) + 1;
  for (int f = 0; f < N; ++f) {
    cap.video_times.push_back(options.video_time_offset_s + f / options.video_rate_hz);
  }
  for (SynthPerson& person : cap.persons) {
    person.video_poses.resize(N, kSmplNumPoseParams);
    person.video_trans.resize(N, 3);
    for (int f = 0; f < N; ++f) {
      Eigen::Vector3d t;
      SampleMotion(person.motion, cap.video_times[f], person.video_poses.row(f).data(), &t);
      person.video_trans.row(f) = t.transpose();
    }
  }
  const CentroidPath centroid(model, cap.persons, /*sigma_s=*/0.7);
  PlanCameraAndBoards(model, centroid, &cap);

  for (int b = 0; b < options.bystanders; ++b) {
    cap.bystanders.push_back(MakeBystander(model, options, centroid, cap, b));
  }
  SynthesizeDetections(model, &cap, wearer_poses2d, bystander_poses2d);
  cap.stats.video_frames = N;
}

// The reference (result.npz) of the synthesised truth.
void BuildReference(const BodyModel& model, const SynthOptions& options, int M,
                    const std::vector<std::vector<Pw3dKeypoints>>& wearer_poses2d, SynthCapture* cap_out) {
  SynthCapture& cap = *cap_out;
  const int P = options.people;
  const double rate = options.imu_rate_hz;
  Result& r = cap.reference;
  r.sequence = SequenceName(options);
  const bool rate60 = std::abs(rate - kPw3dImuRateHz) < 1e-9;
  std::vector<Motion> motions60;
  for (const SynthPerson& person : cap.persons) {
    motions60.push_back(rate60 ? person.motion : ResampleMotion(person.motion, kPw3dImuRateHz));
  }
  const int M60 = motions60[0].num_frames();
  std::vector<double> frame_times = cap.video_times;
  if (!options.video) {
    for (int k = 0; k < M; ++k) frame_times.push_back(k / rate);
  }
  const int N = static_cast<int>(frame_times.size());
  for (double t : frame_times) {
    r.img_frame_ids.push_back(std::clamp<int64_t>(std::llround(t * kPw3dImuRateHz), 0, M60 - 1));
  }
  r.betas.resize(P, kSmplNumBetas);
  for (int p = 0; p < P; ++p) {
    const SynthPerson& person = cap.persons[p];
    r.genders.push_back("n");
    r.betas.row(p) = person.betas.transpose();
    PoseMatrix poses(N, kSmplNumPoseParams);
    RowMatrixX3d trans(N, 3);
    if (options.video) {
      poses = person.video_poses;
      trans = person.video_trans;
    } else {
      poses = person.motion.poses;
      trans = person.motion.trans;
    }
    JointPositionMatrix joints(N, 3 * kSmplNumJoints);
    for (int f = 0; f < N; ++f) {
      const RowMatrixX3d j = PosedJoints(model, poses.row(f).data(), person.betas,
                                         trans.row(f).transpose());
      for (int k = 0; k < kSmplNumJoints; ++k) joints.block<1, 3>(f, 3 * k) = j.row(k);
    }
    r.poses.push_back(poses);
    r.trans.push_back(trans);
    r.poses_60Hz.push_back(motions60[p].poses);
    r.trans_60Hz.push_back(motions60[p].trans);
    r.joint_positions.push_back(joints);
    r.poses2d.push_back(options.video ? wearer_poses2d[p]
                                      : std::vector<Pw3dKeypoints>(N, ZeroKeypoints()));
    r.campose_valid.push_back(MotionFrames(frame_times, cap.routine_s, options.video));
    std::vector<std::string> names;
    std::vector<Eigen::Matrix3d> gfi, bfs;
    Eigen::MatrixXd drift(person.sensors.size(), M60);
    for (size_t s = 0; s < person.sensors.size(); ++s) {
      const SynthSensor& sensor = person.sensors[s];
      names.push_back(sensor.spec.name);
      gfi.push_back(sensor.global_from_inertial);
      bfs.push_back(sensor.bone_from_sensor);
      const std::vector<double> d =
          rate60 ? sensor.heading_drift : ResampleLinear(sensor.heading_drift, rate, M60);
      for (int k = 0; k < M60; ++k) drift(s, k) = d[k];
    }
    r.sensor_names.push_back(names);
    r.global_from_inertial.push_back(gfi);
    r.bone_from_sensor.push_back(bfs);
    r.heading_drift.push_back(drift);
  }
  if (options.video) {
    r.cam_poses = cap.cam_from_world;
    r.cam_intrinsics = cap.intrinsics.camera_matrix;
  } else {
    r.cam_poses.assign(N, Eigen::Matrix4d::Identity());
    r.cam_intrinsics = Eigen::Matrix3d::Identity();
  }
  {
    std::string why;
    VIPCAP_CHECK(r.Check(&why), "synthesised reference is inconsistent: ", why);
  }

}

// capture.json (the folder is set by the writer).
void BuildManifest(const BodyModel& model, const SynthOptions& options, SynthCapture* cap_out) {
  SynthCapture& cap = *cap_out;
  const int P = options.people;
  const double rate = options.imu_rate_hz;
  Capture& c = cap.manifest;
  c.description = StrCat("vipcap synth: ", options.motion, ", ", P, P == 1 ? " wearer" : " wearers",
                         ", ", cap.bystanders.size(), " bystanders, profile ", options.noise.name,
                         ", seed ", options.seed, ", ", cap.duration_s, " s");
  c.imu_rate_hz = rate;
  for (const SynthPerson& person : cap.persons) {
    CapturePerson cp;
    cp.id = person.id;
    cp.gender = "neutral";
    cp.body_model = "builtin";
    cp.betas.assign(person.betas.data(), person.betas.data() + person.betas.size());
    cp.height_m = RestHeight(model, person.betas);
    cp.imu = StrCat("imu/", person.id, ".csv");
    cp.calibration = RoutineDeclaration(options);
    for (const SynthSensor& s : person.sensors) {
      CaptureSensor cs;
      cs.name = s.spec.name;
      cs.site = s.spec.site;
      cs.bone = SmplJointNames()[s.spec.bone];
      cs.bone_joint = s.spec.bone;
      cs.role = s.spec.role;
      cp.sensors.push_back(cs);
    }
    c.persons.push_back(std::move(cp));
  }
  if (options.video) {
    c.video_rate_hz = options.video_rate_hz;
    c.video_time_offset_s = options.video_time_offset_s;
    CaptureVideo v;
    v.frames = "video/%06d.png";
    v.num_frames = cap.num_video_frames();
    c.video = v;
    CaptureDetections d;
    d.folder = "detections";
    d.format = options.keypoint_format;
    d.pattern = "%06d_keypoints.json";
    c.detections = d;
    c.camera_intrinsics = "camera.yaml";
    c.board = "board.json";
  }
  c.reference = "reference/result.npz";
  {
    std::string why;
    VIPCAP_CHECK(c.Check(&why), "synthesised manifest is inconsistent: ", why);
  }
}

}  // namespace

SynthCapture SynthesizeCapture(const SynthOptions& options) {
  std::string problem;
  VIPCAP_CHECK(options.Check(&problem), "invalid synth options: ", problem);
  const MotionSpec spec = ParseMotionSpec(options.motion);  // fail fast on a bad spec
  const SourceMotion src = LoadSource(spec);
  const BodyModel& model = BuiltinBodyModel();
  SynthCapture cap;
  cap.options = options;
  double offset = 0.0;
  int M = CaptureSamples(spec, src, options, &offset);
  AddWearers(model, spec, src, options, offset, M, &cap);
  M += AddCalibrationRoutine(model, options, &cap);
  if (spec.kind != MotionKind::kBuiltin) PutOnTheFloor(model, M, &cap);
  PlaceSideBySide(model, options, M, &cap);
  cap.stats.imu_samples = M;
  for (int p = 0; p < options.people; ++p) SynthesizeImu(model, options, p, &cap.persons[p], &cap.stats);
  std::vector<std::vector<Pw3dKeypoints>> wearer_poses2d, bystander_poses2d;
  if (options.video) SynthesizeVideo(model, options, &cap, &wearer_poses2d, &bystander_poses2d);
  BuildReference(model, options, M, wearer_poses2d, &cap);
  BuildManifest(model, options, &cap);
  for (size_t b = 0; b < cap.bystanders.size(); ++b) {
    cap.bystanders[b].poses2d = std::move(bystander_poses2d[b]);
  }
  return cap;
}

}  // namespace vipcap
