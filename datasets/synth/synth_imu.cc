// IMU synthesis (header comment of datasets/synth/synth.h; docs/synthesis.md, "IMU").
//
// Per sensor s of wearer p, at IMU samples k = 0 … M − 1 (t_k = k / rate, dt = 1 / rate):
//   R_gb[k]  = WorldFromJoint(bone_s) rotation          global_from_bone
//   R_gs[k]  = R_gb[k] · B_s                             global_from_sensor (true)
//   p[k]     = SkinVertex(site_s)                        site in the world (m); site_s the
//                                                        landmark, or a vertex 3–6 cm off it
//                                                        (noise.sensor_site_offset_*)
//   p̈[k]     = (p[k+1] − 2 p[k] + p[k−1]) / dt²          k = 1 … M − 2; p̈[0] = p̈[1] and
//                                                        p̈[M−1] = p̈[M−2] (first order there)
//   acc[k]   = R_gs[k]ᵀ (p̈[k] − g) + b_s + e_k           g = (0, −9.81, 0)
//   R_is[k]  = G_sᵀ · Ry(δ_k)ᵀ · R_gs[k] · Exp(n_k)      reported inertial_from_sensor
//   ω[k]     = (Log(R_gs[k−1]ᵀ R_gs[k]) + Log(R_gs[k]ᵀ R_gs[k+1])) / (2 dt), one-sided at the
//              ends, + gyro bias + noise                 (rad/s in F^S)
//   δ_k      = u_k + r t_k,  u_k = a u_{k−1} + σ_δ √(1 − a²) ξ_k + jumps,   a = exp(−dt / τ),
//              u_0 = 0, r ~ N(0, heading_drift_rate²) per sensor
// Dropouts: starts with probability rate_hz · dt per sample, geometric lengths; those samples
// are masked (valid = false; NaN fields in the CSV).
#include <cmath>
#include <vector>

#include "body/lbs.h"
#include "core/error.h"
#include "core/rotation.h"
#include "datasets/mocap/amass.h"
#include "datasets/synth/synth_internal.h"

namespace vipcap::synth_internal {

namespace {

Eigen::Matrix3d RotZ(double angle) {
  return Eigen::AngleAxisd(angle, Eigen::Vector3d::UnitZ()).toRotationMatrix();
}

Eigen::Vector3d NormalVector(SynthRandom* rng, double std_dev) {
  Eigen::Vector3d v;
  for (int c = 0; c < 3; ++c) v[c] = rng->Normal() * std_dev;  // fixed order: x, y, z
  return v;
}

}  // namespace

namespace {

// Mounting, inertial heading and biases: one stream, fixed draw order.
void DrawMounting(const SynthOptions& options, int person_index, uint64_t index, SynthSensor* sensor_out) {
  const NoiseProfile& noise = options.noise;
  SynthSensor& sensor = *sensor_out;
  SynthRandom mount(SynthSubSeed(options.seed, kMount, index));
  const double psi = mount.Uniform(-kPi, kPi);
  const Eigen::Vector3d axis = mount.UnitVector();
  const double angle = DegToRad(noise.sensor_offset_deg) * (0.5 + mount.Uniform());
  const Eigen::Vector3d acc_bias = NormalVector(&mount, noise.acc_bias_mps2);
  const Eigen::Vector3d gyro_bias = NormalVector(&mount, noise.gyro_bias_radps);
  double heading = noise.random_inertial_heading ? psi : 0.0;
  if (options.shared_inertial_heading) {
    // One heading per wearer, each sensor a little off it (own streams: the draws above stay).
    SynthRandom person_stream(SynthSubSeed(options.seed, kMount, 100000 + person_index));
    SynthRandom spread(SynthSubSeed(options.seed, kMount, 200000 + index));
    heading = person_stream.Uniform(-kPi, kPi) +
              DegToRad(options.shared_heading_spread_deg) * spread.Normal();
  }
  sensor.global_from_inertial = YUpFromZUp() * RotZ(heading);
  sensor.bone_from_sensor =
      angle > 0.0 ? Eigen::Matrix3d(ExpSO3(Eigen::Vector3d(angle * axis)))
                  : Eigen::Matrix3d::Identity();
  sensor.acc_bias_in_sensor = acc_bias;
  sensor.gyro_bias_in_sensor = gyro_bias;
}

// The sensor's site: its landmark, or (noise.sensor_site_offset_max_m > 0, the foreign model)
// a vertex whose rest-template distance from the landmark is in [min, max], preferring those
// whose dominant skinning joint is the landmark's (the strap stays on the same segment); one
// uniform pick from its own stream.
int SiteVertex(const BodyModel& model, const SynthOptions& options, uint64_t index, int landmark) {
  const NoiseProfile& noise = options.noise;
  if (!(noise.sensor_site_offset_max_m > 0.0)) return landmark;
  const RowMatrixX3d& v = model.data().v_template;
  const Eigen::MatrixXd& weights = model.data().weights;
  Eigen::Index dominant = 0;
  weights.row(landmark).maxCoeff(&dominant);
  std::vector<int> same_joint, in_band;
  for (int i = 0; i < model.num_vertices(); ++i) {
    const double d = (v.row(i) - v.row(landmark)).norm();
    if (d < noise.sensor_site_offset_min_m || d > noise.sensor_site_offset_max_m) continue;
    in_band.push_back(i);
    Eigen::Index joint = 0;
    weights.row(i).maxCoeff(&joint);
    if (joint == dominant) same_joint.push_back(i);
  }
  const std::vector<int>& candidates = same_joint.empty() ? in_band : same_joint;
  if (candidates.empty()) return landmark;
  SynthRandom pick(SynthSubSeed(options.seed, kSiteOffset, index));
  return candidates[pick.UniformInt(static_cast<int>(candidates.size()))];
}

// Heading drift (OU + jumps + a constant rate), rad, per sample.
std::vector<double> SimulateHeadingDrift(const SynthOptions& options, uint64_t index, int M, double dt) {
  const NoiseProfile& noise = options.noise;
  std::vector<double> heading_drift(M, 0.0);
  SynthRandom drift(SynthSubSeed(options.seed, kHeadingDrift, index));
  SynthRandom jumps(SynthSubSeed(options.seed, kHeadingJumps, index));
  const double a = std::exp(-dt / noise.heading_drift_time_constant_s);
  const double step = DegToRad(noise.heading_drift_deg) * std::sqrt(1.0 - a * a);
  const double jump_p = noise.heading_jump_rate_hz * dt;
  const double jump_std = DegToRad(noise.heading_jump_deg);
  double rate = 0.0;  // rad/s
  if (noise.heading_drift_rate_deg_per_s > 0.0) {
    SynthRandom rates(SynthSubSeed(options.seed, kHeadingRate, index));
    rate = DegToRad(noise.heading_drift_rate_deg_per_s) * rates.Normal();
  }
  double d = 0.0;
  for (int k = 1; k < M; ++k) {
    d = a * d + step * drift.Normal();
    if (jump_p > 0.0 && jumps.Bernoulli(jump_p)) d += jumps.Normal() * jump_std;
    heading_drift[k] = d + rate * k * dt;
  }
  return heading_drift;
}

// A sensor's true motion: orientation, site position, acceleration (second differences) and
// rotation increments.
struct SensorTruth {
  std::vector<Eigen::Matrix3d> global_from_sensor;
  std::vector<Eigen::Vector3d> acc_in_global;
  std::vector<Eigen::Vector3d> increments;  // Log(R_kᵀ R_{k+1}) (rad)
};

SensorTruth TrueSensorMotion(const BodyModel& model, const Motion& motion, const Eigen::VectorXd& betas,
                             const std::vector<std::vector<RigidTransform<double>>>& world, double rate,
                             SynthSensor* sensor_out) {
  SynthSensor& sensor = *sensor_out;
  const int M = motion.num_frames();
  const int num_betas = static_cast<int>(betas.size());
  SensorTruth truth;
  std::vector<Eigen::Matrix3d>& global_from_sensor = truth.global_from_sensor;
  global_from_sensor.resize(M);
  sensor.site_in_world.resize(M);
  for (int k = 0; k < M; ++k) {
    global_from_sensor[k] = world[k][sensor.spec.bone].rotation * sensor.bone_from_sensor;
    const Eigen::Vector3d trans = motion.trans.row(k).transpose();
    sensor.site_in_world[k] = SkinVertex(model, sensor.site_vertex, motion.poses.row(k).data(),
                                         betas.data(), num_betas, trans.data());
  }
  std::vector<Eigen::Vector3d>& acc_in_global = truth.acc_in_global;
  acc_in_global.resize(M);
  for (int k = 1; k + 1 < M; ++k) {
    acc_in_global[k] = (sensor.site_in_world[k + 1] - 2.0 * sensor.site_in_world[k] +
                        sensor.site_in_world[k - 1]) *
                       (rate * rate);
  }
  acc_in_global[0] = acc_in_global[1];
  acc_in_global[M - 1] = acc_in_global[M - 2];
  std::vector<Eigen::Vector3d>& increments = truth.increments;
  increments.resize(M - 1);
  for (int k = 0; k + 1 < M; ++k) {
    increments[k] = LogSO3(Eigen::Matrix3d(global_from_sensor[k].transpose() * global_from_sensor[k + 1]));
  }

  return truth;
}

// Dropouts: starts at dropout_rate_hz, geometric lengths; false = masked.
std::vector<bool> SimulateDropouts(const SynthOptions& options, uint64_t index, int M, double dt,
                                   int* num_dropouts) {
  const NoiseProfile& noise = options.noise;
  std::vector<bool> valid(M, true);
  SynthRandom drop(SynthSubSeed(options.seed, kDropouts, index));
  const double start_p = noise.dropout_rate_hz * dt;
  const double mean = noise.dropout_mean_samples;
  int k = 0;
  while (start_p > 0.0 && k < M) {
    if (!drop.Bernoulli(start_p)) {
      ++k;
      continue;
    }
    // Geometric length ≥ 1 with the given mean: P(L = n) = (1 − q) q^(n − 1), q = 1 − 1/mean.
    int length = 1;
    if (mean > 1.0) {
      const double q = 1.0 - 1.0 / mean;
      length += static_cast<int>(std::floor(std::log(1.0 - drop.Uniform()) / std::log(q)));
    }
    for (int i = k; i < std::min(M, k + length); ++i) valid[i] = false;
    ++*num_dropouts;
    k += length;
  }
  return valid;
}

// The reported samples: orientation in F^I with drift and noise, acc and gyro in the sensor
// frame with bias and noise; masked (NaN) where dropped out.
ImuSensorData ReportedSamples(const SynthOptions& options, uint64_t index, const SynthSensor& sensor,
                              const SensorTruth& truth, const std::vector<bool>& valid, double rate,
                              SynthStats* stats) {
  const NoiseProfile& noise = options.noise;
  const int M = static_cast<int>(valid.size());
  const Eigen::Vector3d g_in_global(0.0, -kSynthGravity, 0.0);
  const std::vector<Eigen::Matrix3d>& global_from_sensor = truth.global_from_sensor;
  const std::vector<Eigen::Vector3d>& acc_in_global = truth.acc_in_global;
  const std::vector<Eigen::Vector3d>& increments = truth.increments;
  const Eigen::Vector3d& acc_bias = sensor.acc_bias_in_sensor;
  const Eigen::Vector3d& gyro_bias = sensor.gyro_bias_in_sensor;
  SynthRandom orient_noise(SynthSubSeed(options.seed, kOrientationNoise, index));
  SynthRandom acc_noise(SynthSubSeed(options.seed, kAccNoise, index));
  SynthRandom gyro_noise(SynthSubSeed(options.seed, kGyroNoise, index));
  const double orient_std = DegToRad(noise.orientation_noise_deg);
  ImuSensorData data;
  data.name = sensor.spec.name;
  data.has_gyro = options.gyro;
  const Eigen::Matrix3d inertial_from_global = sensor.global_from_inertial.transpose();
  const double nan = std::nan("");
  for (int k = 0; k < M; ++k) {
    // Noise is drawn for every sample (masked or not), so dropouts do not shift the streams.
    const Eigen::Vector3d n = NormalVector(&orient_noise, orient_std);
    const Eigen::Vector3d e = NormalVector(&acc_noise, noise.acc_noise_mps2);
    const Eigen::Vector3d e_gyro = NormalVector(&gyro_noise, noise.gyro_noise_radps);
    Eigen::Matrix3d reported = inertial_from_global * RotY(sensor.heading_drift[k]).transpose() *
                               global_from_sensor[k];
    if (orient_std > 0.0) reported = reported * ExpSO3(n);
    const Eigen::Vector3d acc =
        global_from_sensor[k].transpose() * (acc_in_global[k] - g_in_global) + acc_bias + e;
    Eigen::Vector3d gyro;
    if (k == 0) {
      gyro = increments[0] * rate;
    } else if (k == M - 1) {
      gyro = increments[M - 2] * rate;
    } else {
      gyro = 0.5 * (increments[k - 1] + increments[k]) * rate;
    }
    gyro += gyro_bias + e_gyro;
    if (valid[k]) {
      data.Append(k / rate, RotationMatrixToQuaternion(reported), acc, gyro,
                  Eigen::Vector3d::Zero(), true);
    } else {
      data.Append(k / rate, Eigen::Quaterniond(nan, nan, nan, nan), Eigen::Vector3d::Constant(nan),
                  Eigen::Vector3d::Constant(nan), Eigen::Vector3d::Zero(), false);
      ++stats->masked_samples;
    }
  }
  return data;
}

}  // namespace

void SynthesizeImu(const BodyModel& model, const SynthOptions& options, int person_index,
                   SynthPerson* person, SynthStats* stats) {
  const Motion& motion = person->motion;
  const int M = motion.num_frames();
  VIPCAP_CHECK(M >= 3, "IMU synthesis needs ≥ 3 samples, got ", M);
  const double rate = options.imu_rate_hz;
  const double dt = 1.0 / rate;
  const Eigen::VectorXd& betas = person->betas;
  const int num_betas = static_cast<int>(betas.size());
  const int J = model.num_joints();
  std::vector<double> rest(3 * J);
  RestJoints(model, betas.data(), num_betas, rest.data());

  const std::vector<SynthSensorSpec> layout = SynthSensorLayout(options.validation_sensors);
  person->sensors.clear();
  person->imu = ImuRecording();

  // Joint transforms per frame (all sensors share them).
  std::vector<std::vector<RigidTransform<double>>> world(M, std::vector<RigidTransform<double>>(J));
  for (int k = 0; k < M; ++k) {
    const Eigen::Vector3d trans = motion.trans.row(k).transpose();
    WorldFromJoints(model, motion.poses.row(k).data(), rest.data(), trans.data(), world[k].data());
  }

  for (size_t s = 0; s < layout.size(); ++s) {
    const uint64_t index = SensorIndex(person_index, static_cast<int>(s));
    SynthSensor sensor;
    sensor.spec = layout[s];
    sensor.site_vertex = SiteVertex(model, options, index, model.Landmark(sensor.spec.site));
    DrawMounting(options, person_index, index, &sensor);
    sensor.heading_drift = SimulateHeadingDrift(options, index, M, dt);
    const SensorTruth truth = TrueSensorMotion(model, motion, betas, world, rate, &sensor);
    const std::vector<bool> valid = SimulateDropouts(options, index, M, dt, &sensor.num_dropouts);
    ImuSensorData data = ReportedSamples(options, index, sensor, truth, valid, rate, stats);
    stats->dropout_events += sensor.num_dropouts;
    person->imu.sensors.push_back(std::move(data));
    person->sensors.push_back(std::move(sensor));
  }
  std::string problem;
  VIPCAP_CHECK(person->imu.Check(&problem), "synthesised IMU data is inconsistent: ", problem);
}

}  // namespace vipcap::synth_internal
