// The noise models of the capture generator: each imperfection appears at the configured size
// and rate (statistics over many samples, tolerances from the sampling error), and the
// realistic/harsh profiles produce them.
#include <gtest/gtest.h>

#include <cmath>
#include <numeric>

#include "body/builtin_model.h"
#include "core/rotation.h"
#include "datasets/synth/synth.h"
#include "datasets/synth/synth_test_util.h"
#include "test_util.h"

namespace vipcap {
namespace {

using testing::ReferenceGlobalFromBone;
using testing::RotYForTest;
using testing::SmallSynthOptions;
using testing::TempDir;

// A profile with exactly one kind of imperfection switched on.
NoiseProfile Only(const std::function<void(NoiseProfile*)>& set) {
  NoiseProfile n = MakeNoiseProfile(SynthProfile::kClean);
  n.name = "custom";
  set(&n);
  return n;
}

// Rotation error Log(truthᵀ · measured) in the sensor frame, per sample and sensor of person 0.
std::vector<Eigen::Vector3d> OrientationErrors(const SynthCapture& cap, bool remove_drift) {
  std::vector<Eigen::Vector3d> errors;
  const SynthPerson& person = cap.persons[0];
  for (size_t s = 0; s < person.sensors.size(); ++s) {
    const SynthSensor& sensor = person.sensors[s];
    const ImuSensorData& data = person.imu.sensors[s];
    for (int k = 0; k < data.num_samples(); ++k) {
      if (!data.valid[k]) continue;
      const Eigen::Matrix3d truth =
          ReferenceGlobalFromBone(cap.reference, 0, sensor.spec.bone, k) * sensor.bone_from_sensor;
      const double drift = remove_drift ? sensor.heading_drift[k] : 0.0;
      const Eigen::Matrix3d measured =
          RotYForTest(drift) * sensor.global_from_inertial * data.inertial_from_sensor[k].toRotationMatrix();
      errors.push_back(LogSO3(Eigen::Matrix3d(truth.transpose() * measured)));
    }
  }
  return errors;
}

TEST(SynthNoiseTest, OrientationWhiteNoiseHasTheConfiguredStd) {
  SynthOptions o = SmallSynthOptions(SynthProfile::kClean, 20.0, false);
  o.noise = Only([](NoiseProfile* n) { n->orientation_noise_deg = 1.0; });
  const SynthCapture cap = SynthesizeCapture(o);
  const std::vector<Eigen::Vector3d> e = OrientationErrors(cap, true);
  ASSERT_EQ(e.size(), 10u * 1201u);
  Eigen::Vector3d mean = Eigen::Vector3d::Zero(), sq = Eigen::Vector3d::Zero();
  for (const Eigen::Vector3d& v : e) {
    mean += v / e.size();
    sq += v.cwiseAbs2() / e.size();
  }
  const double sigma = 1.0 * M_PI / 180.0;
  for (int c = 0; c < 3; ++c) {
    EXPECT_NEAR(std::sqrt(sq[c]), sigma, 0.03 * sigma) << "axis " << c;  // n = 12010: ±0.6 % 1σ
    EXPECT_NEAR(mean[c], 0.0, 4.0 * sigma / std::sqrt(e.size()));
  }
  // White: consecutive errors are uncorrelated.
  double corr = 0.0;
  for (size_t i = 1; i < e.size(); ++i) corr += e[i].dot(e[i - 1]);
  EXPECT_NEAR(corr / (e.size() * 3 * sigma * sigma), 0.0, 0.05);
}

TEST(SynthNoiseTest, HeadingDriftWandersOverTensOfSecondsAndIsInTheData) {
  SynthOptions o = SmallSynthOptions(SynthProfile::kClean, 120.0, false);
  o.noise = Only([](NoiseProfile* n) {
    n->heading_drift_deg = 3.0;
    n->heading_drift_time_constant_s = 30.0;
  });
  o.validation_sensors = false;
  const SynthCapture cap = SynthesizeCapture(o);
  const double sigma = 3.0 * M_PI / 180.0;
  double pooled = 0.0, max_abs = 0.0;
  int count = 0;
  for (const SynthSensor& s : cap.persons[0].sensors) {
    const std::vector<double>& d = s.heading_drift;
    ASSERT_EQ(d.size(), 7201u);
    EXPECT_EQ(d[0], 0.0);  // starts calibrated
    // Smooth: one-second changes are small next to the excursions (OU: std of a 1 s change is
    // σ √(2 (1 − e^(−1/30))) ≈ 0.26 σ), 30 s changes are of the order of σ.
    double step1 = 0.0, step30 = 0.0;
    for (size_t k = 60; k < d.size(); ++k) step1 = std::max(step1, std::abs(d[k] - d[k - 60]));
    for (size_t k = 1800; k < d.size(); ++k) step30 = std::max(step30, std::abs(d[k] - d[k - 1800]));
    EXPECT_LT(step1, 1.5 * sigma);
    EXPECT_GT(step30, 0.5 * sigma);
    for (double v : d) {
      pooled += v * v;
      max_abs = std::max(max_abs, std::abs(v));
      ++count;
    }
  }
  // Pooled over 6 sensors × 2 minutes (≈ 24 correlation times): std of the order of σ, and
  // bounded (an OU process rarely leaves ±5σ).
  const double std_dev = std::sqrt(pooled / count);
  EXPECT_GT(std_dev, 0.4 * sigma);
  EXPECT_LT(std_dev, 1.6 * sigma);
  EXPECT_LT(max_abs, 5.0 * sigma);
  // The reported orientations carry it: without the drift correction the error is a rotation
  // about the vertical of exactly δ.
  const std::vector<Eigen::Vector3d> raw = OrientationErrors(cap, false);
  const std::vector<Eigen::Vector3d> corrected = OrientationErrors(cap, true);
  double raw_max = 0.0, corrected_max = 0.0;
  for (size_t i = 0; i < raw.size(); ++i) {
    raw_max = std::max(raw_max, raw[i].norm());
    corrected_max = std::max(corrected_max, corrected[i].norm());
  }
  EXPECT_NEAR(raw_max, max_abs, 1e-9);
  EXPECT_LT(corrected_max, 1e-9);
}

TEST(SynthNoiseTest, HarshHeadingJumps) {
  SynthOptions o = SmallSynthOptions(SynthProfile::kClean, 60.0, false);
  o.noise = Only([](NoiseProfile* n) {
    n->heading_jump_rate_hz = 0.2;
    n->heading_jump_deg = 10.0;
  });
  const SynthCapture cap = SynthesizeCapture(o);
  int jumps = 0;
  for (const SynthSensor& s : cap.persons[0].sensors) {
    for (size_t k = 1; k < s.heading_drift.size(); ++k) {
      // Without OU noise the drift only decays smoothly, except at a jump.
      if (std::abs(s.heading_drift[k] - s.heading_drift[k - 1]) > 1e-3) ++jumps;
    }
  }
  // Expected 10 sensors × 60 s × 0.2 Hz = 120 (a few jumps < 1e-3 rad are not counted).
  EXPECT_GT(jumps, 80);
  EXPECT_LT(jumps, 160);
}

TEST(SynthNoiseTest, HeadingDriftRate) {
  // Only the ramp: δ_k = r_s t_k exactly, one rate per sensor, of the order of the given std.
  SynthOptions o = SmallSynthOptions(SynthProfile::kClean, 20.0, false);
  o.noise = Only([](NoiseProfile* n) { n->heading_drift_rate_deg_per_s = 1.0; });
  const SynthCapture cap = SynthesizeCapture(o);
  double pooled = 0.0;
  int count = 0;
  for (const SynthSensor& s : cap.persons[0].sensors) {
    const int M = static_cast<int>(s.heading_drift.size());
    ASSERT_GT(M, 2);
    const double rate = s.heading_drift[1] * o.imu_rate_hz;  // rad/s
    for (int k = 0; k < M; ++k) EXPECT_NEAR(s.heading_drift[k], rate * k / o.imu_rate_hz, 1e-12);
    pooled += rate * rate;
    ++count;
  }
  const double std_deg = std::sqrt(pooled / count) * 180.0 / 3.14159265358979323846;
  EXPECT_GT(std_deg, 0.3);
  EXPECT_LT(std_deg, 2.5);
}

TEST(SynthNoiseTest, AccelerometerNoiseAndBias) {
  SynthOptions clean_o = SmallSynthOptions(SynthProfile::kClean, 20.0, false);
  SynthOptions o = clean_o;
  o.noise = Only([](NoiseProfile* n) {
    n->acc_noise_mps2 = 0.1;
    n->acc_bias_mps2 = 0.2;
  });
  const SynthCapture clean = SynthesizeCapture(clean_o);
  const SynthCapture noisy = SynthesizeCapture(o);
  double pooled = 0.0;
  int count = 0;
  double bias_sq = 0.0;
  for (size_t s = 0; s < noisy.persons[0].sensors.size(); ++s) {
    const ImuSensorData& a = clean.persons[0].imu.sensors[s];
    const ImuSensorData& b = noisy.persons[0].imu.sensors[s];
    const Eigen::Vector3d& bias = noisy.persons[0].sensors[s].acc_bias_in_sensor;
    Eigen::Vector3d mean = Eigen::Vector3d::Zero();
    for (int k = 0; k < a.num_samples(); ++k) mean += (b.acc_in_sensor[k] - a.acc_in_sensor[k]) / a.num_samples();
    EXPECT_LT((mean - bias).norm(), 4.0 * 0.1 * std::sqrt(3.0 / a.num_samples())) << s;
    for (int k = 0; k < a.num_samples(); ++k) {
      pooled += (b.acc_in_sensor[k] - a.acc_in_sensor[k] - bias).squaredNorm();
      count += 3;
    }
    bias_sq += bias.squaredNorm();
  }
  EXPECT_NEAR(std::sqrt(pooled / count), 0.1, 0.003);
  EXPECT_NEAR(std::sqrt(bias_sq / 30.0), 0.2, 0.08);  // 30 bias values of std 0.2
}

TEST(SynthNoiseTest, DropoutsAtTheConfiguredRateAreMaskedInTheCsv) {
  SynthOptions o = SmallSynthOptions(SynthProfile::kClean, 60.0, false);
  o.noise = Only([](NoiseProfile* n) {
    n->dropout_rate_hz = 0.5;
    n->dropout_mean_samples = 5.0;
  });
  const SynthCapture cap = SynthesizeCapture(o);
  // 10 sensors × 60 s × 0.5 Hz = 300 expected starts (fewer: samples inside a dropout cannot
  // start one; the rate per *valid* sample is exact): Poisson ± 4 √300.
  EXPECT_NEAR(cap.stats.dropout_events, 300, 4.0 * std::sqrt(300.0) + 300 * 0.05);
  const double mean_length = static_cast<double>(cap.stats.masked_samples) / cap.stats.dropout_events;
  EXPECT_NEAR(mean_length, 5.0, 0.8);
  TempDir tmp;
  WriteSynthCapture(cap, tmp.File("cap"));
  const Capture c = ReadCapture(tmp.File("cap"));
  const ImuRecording imu = ReadCaptureImu(c, 0);
  EXPECT_EQ(imu.num_invalid(), cap.stats.masked_samples);
  for (size_t s = 0; s < imu.sensors.size(); ++s) {
    EXPECT_EQ(imu.sensors[s].valid, cap.persons[0].imu.sensors[s].valid);
    EXPECT_EQ(imu.sensors[s].num_samples(), 3601);  // masked rows are kept (NaN fields)
  }
}

TEST(SynthNoiseTest, MountingOffsetsHaveTheConfiguredSize) {
  SynthOptions o = SmallSynthOptions(SynthProfile::kClean, 1.0, false);
  o.people = 16;
  o.noise = Only([](NoiseProfile* n) { n->sensor_offset_deg = 10.0; });
  const SynthCapture cap = SynthesizeCapture(o);
  double sum = 0.0, lo = 1e9, hi = 0.0;
  int n = 0;
  for (const SynthPerson& p : cap.persons) {
    for (const SynthSensor& s : p.sensors) {
      const double deg = LogSO3(s.bone_from_sensor).norm() * 180.0 / M_PI;
      sum += deg;
      lo = std::min(lo, deg);
      hi = std::max(hi, deg);
      ++n;
    }
  }
  EXPECT_NEAR(sum / n, 10.0, 0.6);  // U(5°, 15°): mean 10, std 2.9 / √160
  EXPECT_GE(lo, 5.0 - 1e-9);
  EXPECT_LE(hi, 15.0 + 1e-9);
}

TEST(SynthNoiseTest, DetectionMissesAndPixelNoise) {
  SynthOptions o = SmallSynthOptions(SynthProfile::kClean, 20.0, true);
  o.noise = Only([](NoiseProfile* n) {
    n->missed_joint_prob = 0.1;
    n->missed_frame_prob = 0.2;
    n->keypoint_noise_px = 2.0;
    n->confidence_min = 0.6;
    n->confidence_max = 0.95;
  });
  const SynthCapture cap = SynthesizeCapture(o);
  const int N = cap.num_video_frames();
  ASSERT_EQ(N, 598);
  int empty = 0, in_view = 0, missed = 0;
  double sq = 0.0;
  int noisy = 0;
  for (int f = 0; f < N; ++f) {
    const FrameDetections& d = cap.detections[f];
    EXPECT_TRUE(d.file_present);
    const Pw3dKeypoints& clean = cap.reference.poses2d[0][f];
    if (d.people.empty()) {
      ++empty;
      continue;
    }
    ASSERT_EQ(d.people.size(), 1u);
    const KeypointMatrix coco = Body25ToCoco18(d.people[0].keypoints);
    for (int c = 0; c < 18; ++c) {
      if (clean(2, c) == 0.0) {
        EXPECT_EQ(coco(c, 2), 0.0);  // out of view is never detected
        continue;
      }
      ++in_view;
      if (coco(c, 2) == 0.0) {
        ++missed;
        continue;
      }
      EXPECT_GE(coco(c, 2), 0.6);
      EXPECT_LT(coco(c, 2), 0.95);
      const Eigen::Vector2d e(coco(c, 0) - clean(0, c), coco(c, 1) - clean(1, c));
      if (clean(0, c) > 10 && clean(0, c) < 150 && clean(1, c) > 10 && clean(1, c) < 110) {
        sq += e.squaredNorm();  // away from the border (no clamping)
        noisy += 2;
      }
    }
  }
  // Frames: Binomial(598, 0.2) → 119.6 ± 4 × 9.8.
  EXPECT_NEAR(empty, 0.2 * N, 40.0);
  EXPECT_EQ(empty, cap.stats.missed_frames);
  const double miss_rate = static_cast<double>(missed) / in_view;
  EXPECT_NEAR(miss_rate, 0.1, 4.0 * std::sqrt(0.09 / in_view));
  EXPECT_NEAR(std::sqrt(sq / noisy), 2.0, 0.1);
}

TEST(SynthNoiseTest, RealisticVideoHasOcclusionAndUnlabelledBystanders) {
  SynthOptions o = SmallSynthOptions(SynthProfile::kRealistic, 5.0, true);
  o.people = 2;
  o.bystanders = 2;
  o.seed = 3;
  const SynthCapture cap = SynthesizeCapture(o);
  ASSERT_EQ(cap.bystanders.size(), 2u);
  EXPECT_EQ(cap.manifest.persons.size(), 2u);  // bystanders are not capture persons
  EXPECT_EQ(cap.reference.num_persons(), 2);
  EXPECT_GT(cap.stats.keypoints_occluded, 0);
  EXPECT_GT(cap.stats.keypoints_missed, 0);
  int more_than_wearers = 0, bystander_matches = 0;
  for (int f = 0; f < cap.num_video_frames(); ++f) {
    const FrameDetections& d = cap.detections[f];
    if (d.people.size() > 2) ++more_than_wearers;
    for (const PersonKeypoints& p : d.people) {
      EXPECT_EQ(p.person_id, -1);  // never labelled
      // Is it a bystander? Its neck is near a bystander's clean neck projection.
      for (const SynthBystander& b : cap.bystanders) {
        const Pw3dKeypoints& clean = b.poses2d[f];
        if (clean(2, 1) > 0 && p.keypoints(1, 2) > 0 &&
            std::hypot(p.keypoints(1, 0) - clean(0, 1), p.keypoints(1, 1) - clean(1, 1)) < 3.0) {
          ++bystander_matches;
        }
      }
    }
  }
  EXPECT_GT(more_than_wearers, 0);
  EXPECT_GT(bystander_matches, 0);
}

TEST(SynthNoiseTest, ChangingBystandersOrVideoKeepsTheWearersImu) {
  SynthOptions a = SmallSynthOptions(SynthProfile::kRealistic, 2.0, true);
  SynthOptions b = a;
  b.bystanders = 2;
  SynthOptions c = a;
  c.video = false;
  const SynthCapture ca = SynthesizeCapture(a), cb = SynthesizeCapture(b), cc = SynthesizeCapture(c);
  EXPECT_EQ(FormatImuCsv(ca.persons[0].imu), FormatImuCsv(cb.persons[0].imu));
  EXPECT_EQ(FormatImuCsv(ca.persons[0].imu), FormatImuCsv(cc.persons[0].imu));
  EXPECT_EQ(ca.persons[0].betas, cb.persons[0].betas);
  SynthOptions d = a;
  d.seed = 2;
  EXPECT_NE(FormatImuCsv(ca.persons[0].imu), FormatImuCsv(SynthesizeCapture(d).persons[0].imu));
}

}  // namespace
}  // namespace vipcap
