// Synthetic SIP problems for the inertial tests: the six SIP sensors on the built-in model, a
// smooth random motion, exact measurements derived from it, and a simple prior.
#pragma once

#include <Eigen/Core>
#include <cmath>
#include <random>
#include <vector>

#include "body/body_model.h"
#include "body/builtin_model.h"
#include "core/rotation.h"
#include "inertial/body_kinematics.h"
#include "inertial/pose_prior.h"
#include "inertial/sip.h"

namespace vipcap::testing {

inline std::vector<BodySensor> SipSixSensors(const BodyModel& model) {
  return {{"lw", 18, model.Landmark(landmarks::kLeftWristImu)},
          {"rw", 19, model.Landmark(landmarks::kRightWristImu)},
          {"ll", 4, model.Landmark(landmarks::kLeftShinImu)},
          {"rl", 5, model.Landmark(landmarks::kRightShinImu)},
          {"head", 15, model.Landmark(landmarks::kHeadImu)},
          {"back", 0, model.Landmark(landmarks::kBackImu)}};
}

// Zero-mean prior with std `sigma_rad` per dof, no parent coupling, wide limits.
inline PosePrior SimplePrior(double sigma_rad = 0.5) {
  PosePrior prior;
  prior.source = "test";
  prior.num_samples = 100;
  const auto& parents = SmplParents();
  prior.parents.assign(parents.begin(), parents.end());
  prior.joints.resize(24);
  for (PosePriorJoint& j : prior.joints) j.sqrt_information = Eigen::Matrix3d::Identity() / sigma_rad;
  return prior;
}

// A smooth motion: active joints swing sinusoidally (amplitude ~0.3 rad), the root turns
// slowly and translates along a curve.
inline BodySequence SmoothMotion(const BodySetup& setup, int frames, double rate_hz,
                                 unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  BodySequence s(frames);
  for (int j = 0; j < 24; ++j) {
    if (!setup.active[j]) continue;
    for (int c = 0; c < 3; ++c) {
      const double amp = (j == 0 ? 0.6 : 0.3) * u(rng), freq = 0.3 + 0.5 * std::abs(u(rng));
      const double phase = 3.0 * u(rng), offset = 0.2 * u(rng);
      for (int t = 0; t < frames; ++t) {
        s.joint_at(t, j)[c] = offset + amp * std::sin(2.0 * rotation_internal::kPi * freq * t / rate_hz + phase);
      }
    }
  }
  for (int t = 0; t < frames; ++t) {
    const double x = t / rate_hz;
    s.trans_at(t)[0] = 0.5 * std::sin(0.7 * x);
    s.trans_at(t)[1] = 0.05 * std::sin(4.0 * x);
    s.trans_at(t)[2] = 0.3 * x * x / (1.0 + x);
  }
  return s;
}

// Exact measurements of `truth` with mounting offsets bone_from_sensor.
inline SipMeasurements MeasurementsOf(const BodySetup& setup, const BodySequence& truth,
                                      double rate_hz,
                                      const std::vector<Eigen::Matrix3d>& bone_from_sensor) {
  SipMeasurements m;
  m.rate_hz = rate_hz;
  m.num_frames = truth.num_frames;
  const int S = setup.num_sensors();
  m.bone_from_sensor = bone_from_sensor;
  m.global_from_sensor.assign(S, std::vector<Eigen::Matrix3d>(m.num_frames));
  m.acc_in_global.assign(S, std::vector<Eigen::Vector3d>(m.num_frames, Eigen::Vector3d::Zero()));
  m.valid.assign(S, std::vector<bool>(m.num_frames, true));
  std::vector<FrameKinematics> k(m.num_frames);
  for (int t = 0; t < m.num_frames; ++t) {
    ComputeFrameKinematics(setup, truth.pose_at(t), truth.trans_at(t), false, &k[t]);
  }
  for (int s = 0; s < S; ++s) {
    for (int t = 0; t < m.num_frames; ++t) {
      m.global_from_sensor[s][t] = k[t].world_rotation[setup.sensors[s].bone] * bone_from_sensor[s];
      if (t > 0 && t + 1 < m.num_frames) {
        m.acc_in_global[s][t] = (k[t - 1].sites[s].position - 2.0 * k[t].sites[s].position +
                                 k[t + 1].sites[s].position) * rate_hz * rate_hz;
      }
    }
  }
  return m;
}

// A pose with every value ~ U(−scale, scale) (rad).
inline std::vector<double> RandomPose(std::mt19937* rng, double scale) {
  std::uniform_real_distribution<double> u(-scale, scale);
  std::vector<double> pose(72);
  for (double& x : pose) x = u(*rng);
  return pose;
}

// The six SIP sensors on the built-in model with a fixed non-zero shape (built once).
inline const BodySetup& SixSensorSetup() {
  static const BodySetup setup = [] {
    const BodyModel& model = BuiltinBodyModel();
    std::vector<double> betas = {0.5, -0.3, 0.2, 0.0, 0.1, 0.0, 0.0, 0.0, 0.0, 0.0};
    return MakeBodySetup(model, betas, SipSixSensors(model));
  }();
  return setup;
}

}  // namespace vipcap::testing
