#include "inertial/calibration.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <functional>
#include <random>
#include <tuple>
#include <string>
#include <vector>

#include "body/body_model.h"
#include "body/builtin_model.h"
#include "body/lbs.h"
#include "core/rotation.h"
#include "core/so3_distance.h"
#include "test_util.h"

namespace vipcap {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kDeg = kPi / 180.0;
constexpr double kG = kCalibrationGravity;

double AngleDeg(const Eigen::Matrix3d& a, const Eigen::Matrix3d& b) {
  return AngularDistance(a, b) / kDeg;
}

std::string ErrorOf(const std::function<void()>& f) {
  try {
    f();
  } catch (const Error& e) {
    return e.what();
  }
  return "<no Error thrown>";
}

// ---- A synthetic recording -------------------------------------------------------------------
//
// The same generative model as datasets/synth/synth.h (which this layer may not include):
//   global_from_sensor(t)   = global_from_bone(t) · bone_from_sensor
//   inertial_from_sensor(t) = global_from_inertialᵀ · global_from_sensor(t) · Exp(n_k)
//   acc_in_sensor(t)        = global_from_sensor(t)ᵀ · (p̈(t) − g_in_global) + b + e_k
// with p the skinned site vertex of the built-in model and p̈ its central second difference.
// The pose is still (= the reference pose) until still_end_s, then a random smooth motion ramps
// in over 0.5 s with a C² ramp (so the acceleration starts from zero).

struct Scenario {
  Eigen::VectorXd reference_pose = Eigen::VectorXd::Zero(kSmplNumPoseParams);
  bool shared_heading = false;         // one ψ for all sensors (Xsens/DIP)
  double rate_hz = 60.0;
  double duration_s = 4.0;
  double still_end_s = 1.5;            // < 0: moving from the start
  double orientation_noise_deg = 0.5;  // per axis of n_k
  double acc_noise_mps2 = 0.05;        // per axis
  double acc_bias_mps2 = 0.2;          // std per axis of b ...
  double acc_bias_norm_mps2 = 0.0;     // ... or, if > 0, |b| exactly (random direction)
  double gyro_noise_radps = 0.005;
  bool gyro = true;
  std::string held_sensor;             // this sensor is held along the body axes until ...
  double held_end_s = 0.45;            // ... this time (then strapped on its bone)
  uint32_t seed = 1;
};

struct TrueSensor {
  CalibrationSensor cs;
  Eigen::Matrix3d global_from_inertial;
  Eigen::Matrix3d bone_from_sensor;
  Eigen::Vector3d acc_bias;
};

struct Synthetic {
  Scenario scenario;
  ImuRecording imu;
  std::vector<TrueSensor> truth;
  std::vector<CalibrationSensor> sensors;
  // Motion parameters: pose(t) = reference + ramp(t) · Σ amp sin(2π f t + φ) per parameter.
  Eigen::VectorXd amp, freq, phase;
  std::vector<std::vector<Eigen::Vector3d>> acc_in_global;  // true p̈ per sensor and sample

  double Ramp(double t) const {
    if (scenario.still_end_s < 0.0) return 1.0;
    const double u = std::clamp((t - scenario.still_end_s) / 0.5, 0.0, 1.0);
    return u * u * u * (10.0 - 15.0 * u + 6.0 * u * u);  // C² smootherstep
  }
  Eigen::VectorXd Pose(double t) const {
    Eigen::VectorXd p = scenario.reference_pose;
    for (int i = 0; i < p.size(); ++i) p[i] += Ramp(t) * amp[i] * std::sin(2 * kPi * freq[i] * t + phase[i]);
    return p;
  }
  Eigen::Vector3d Trans(double t) const {
    return Ramp(t) * Eigen::Vector3d(0.2 * std::sin(1.3 * t), 0.05 * std::sin(2.1 * t),
                                     0.2 * std::sin(0.9 * t));
  }
  Eigen::Matrix3d GlobalFromBone(int bone, double t) const {
    return GlobalFromBoneRotations(Pose(t))[bone];
  }
  const TrueSensor& Truth(const std::string& name) const {
    for (const TrueSensor& s : truth) {
      if (s.cs.name == name) return s;
    }
    throw Error("no true sensor " + name);
  }
};

Eigen::Matrix3d RandomMounting(std::mt19937* rng) {  // 10–40° about a random axis
  std::uniform_real_distribution<double> angle(10.0, 40.0);
  return ExpSO3(Eigen::Vector3d(angle(*rng) * kDeg * testing::RandomUnitVector(rng)));
}

Synthetic MakeSynthetic(const Scenario& sc) {
  Synthetic syn;
  syn.scenario = sc;
  std::mt19937 rng(sc.seed);
  std::uniform_real_distribution<double> uni(0.0, 1.0);
  std::normal_distribution<double> normal(0.0, 1.0);
  syn.amp = syn.freq = syn.phase = Eigen::VectorXd::Zero(kSmplNumPoseParams);
  // Moving joints: root, spine, neck/head, shoulders, elbows, hips, knees.
  for (int j : {kPelvis, kSpine1, kSpine3, kNeck, kHead, kLeftShoulder, kRightShoulder, kLeftElbow,
                kRightElbow, kLeftHip, kRightHip, kLeftKnee, kRightKnee}) {
    for (int c = 0; c < 3; ++c) {
      syn.amp[3 * j + c] = 0.2 + 0.3 * uni(rng);
      syn.freq[3 * j + c] = 0.5 + 0.7 * uni(rng);
      syn.phase[3 * j + c] = 2 * kPi * uni(rng);
    }
  }
  const BodyModel& model = BuiltinBodyModel();
  const std::vector<std::pair<CalibrationSensor, std::string>> layout = {
      {{"head", kHead}, landmarks::kHeadImu},
      {{"back", kPelvis}, landmarks::kBackImu},
      {{"left_wrist", kLeftElbow}, landmarks::kLeftWristImu},
      {{"right_wrist", kRightElbow}, landmarks::kRightWristImu},
      {{"left_shin", kLeftKnee}, landmarks::kLeftShinImu},
      {{"right_shin", kRightKnee}, landmarks::kRightShinImu}};
  const double shared_psi = 2 * kPi * uni(rng) - kPi;
  const double h = 1.0 / sc.rate_hz;
  const int n = static_cast<int>(std::lround(sc.duration_s * sc.rate_hz)) + 1;
  const Eigen::Matrix3d body_frame = GlobalFromBoneRotations(sc.reference_pose)[kPelvis];
  for (const auto& [cs, site] : layout) {
    TrueSensor ts;
    ts.cs = cs;
    const double psi = sc.shared_heading ? shared_psi : 2 * kPi * uni(rng) - kPi;
    ts.global_from_inertial = GlobalFromInertialAtHeading(psi);
    ts.bone_from_sensor = RandomMounting(&rng);
    ts.acc_bias = sc.acc_bias_mps2 * Eigen::Vector3d(normal(rng), normal(rng), normal(rng));
    if (sc.acc_bias_norm_mps2 > 0.0) ts.acc_bias = sc.acc_bias_norm_mps2 * testing::RandomUnitVector(&rng);
    syn.truth.push_back(ts);
    syn.sensors.push_back(cs);

    const int v = model.Landmark(site);
    auto site_at = [&](double t) {
      const Eigen::VectorXd pose = syn.Pose(t);
      const Eigen::Vector3d trans = syn.Trans(t);
      return SkinVertex(model, v, pose.data(), static_cast<const double*>(nullptr), 0,
                        trans.data());
    };
    auto global_from_sensor = [&](double t) {
      if (cs.name == sc.held_sensor && t < sc.held_end_s) return body_frame;
      return Eigen::Matrix3d(syn.GlobalFromBone(cs.bone, t) * ts.bone_from_sensor);
    };
    ImuSensorData s;
    s.name = cs.name;
    s.has_gyro = sc.gyro;
    std::vector<Eigen::Vector3d> acc_true;
    Eigen::Vector3d p_prev = site_at(-h), p = site_at(0.0);
    for (int k = 0; k < n; ++k) {
      const double t = k * h;
      const Eigen::Vector3d p_next = site_at(t + h);
      Eigen::Vector3d a = (p_next - 2.0 * p + p_prev) / (h * h);
      if (cs.name == sc.held_sensor && t < sc.held_end_s) a.setZero();  // held still in a hand
      acc_true.push_back(a);
      p_prev = p;
      p = p_next;
      const Eigen::Matrix3d r = global_from_sensor(t);
      const Eigen::Vector3d noise_rot =
          sc.orientation_noise_deg * kDeg * Eigen::Vector3d(normal(rng), normal(rng), normal(rng));
      const Eigen::Matrix3d q = ts.global_from_inertial.transpose() * r * ExpSO3(noise_rot);
      const Eigen::Vector3d f = r.transpose() * (a - Eigen::Vector3d(0.0, -kG, 0.0)) + ts.acc_bias +
                                sc.acc_noise_mps2 * Eigen::Vector3d(normal(rng), normal(rng), normal(rng));
      const Eigen::Vector3d w = LogSO3(Eigen::Matrix3d(r.transpose() * global_from_sensor(t + h))) / h +
                                sc.gyro_noise_radps * Eigen::Vector3d(normal(rng), normal(rng), normal(rng));
      s.Append(t, Eigen::Quaterniond(q), f, w);
    }
    syn.acc_in_global.push_back(acc_true);
    syn.imu.sensors.push_back(std::move(s));
  }
  return syn;
}

ImuCalibrationOptions PoseOptions(HeadingSource heading, double pose_time_s = 0.5) {
  ImuCalibrationOptions o;
  o.heading = heading;
  o.pose_time_s = pose_time_s;
  o.pose_window_s = 0.8;
  return o;
}

void ExpectRecovered(const Synthetic& syn, const ImuCalibration& calib, double tol_deg = 1.0) {
  ASSERT_EQ(calib.sensors.size(), syn.truth.size());
  for (const TrueSensor& ts : syn.truth) {
    SCOPED_TRACE(ts.cs.name);
    const SensorCalibration* c = calib.Find(ts.cs.name);
    ASSERT_NE(c, nullptr);
    EXPECT_EQ(c->bone, ts.cs.bone);
    EXPECT_LT(AngleDeg(c->bone_from_sensor, ts.bone_from_sensor), tol_deg);
    EXPECT_LT(AngleDeg(c->global_from_inertial, ts.global_from_inertial), tol_deg);
    EXPECT_NEAR(std::remainder(c->heading_rad -
                                   HeadingOfGlobalFromInertial(ts.global_from_inertial), 2 * kPi),
                0.0, tol_deg * kDeg);
  }
}

// ---- Frames, poses, means ------------------------------------------------------------------

TEST(Calibration, GlobalFromInertialIsYUpFromZUpTimesHeading) {
  Eigen::Matrix3d c;  // core/rotation.h's YUpFromZUp() = Rx(−90°), written out
  c << 1, 0, 0, 0, 0, 1, 0, -1, 0;
  EXPECT_LT((GlobalFromInertialAtHeading(0.0) - c).norm(), 1e-15);
  EXPECT_LT((c - Eigen::AngleAxisd(-kPi / 2, Eigen::Vector3d::UnitX()).toRotationMatrix()).norm(),
            1e-15);
  for (double psi : {-3.0, -1.0, 0.3, 2.0, 3.1}) {
    const Eigen::Matrix3d g = GlobalFromInertialAtHeading(psi);
    // Gravity direction: z_I up maps to y_G up for every heading.
    EXPECT_LT((g * Eigen::Vector3d::UnitZ() - Eigen::Vector3d::UnitY()).norm(), 1e-15);
    // = Ry(ψ) · C (the heading is a rotation about the world vertical).
    EXPECT_LT((g - Eigen::AngleAxisd(psi, Eigen::Vector3d::UnitY()).toRotationMatrix() * c).norm(),
              1e-14);
    EXPECT_NEAR(HeadingOfGlobalFromInertial(g), psi, 1e-12);
    // A slightly tilted G still gives its heading (the tilt about x_G leaves ψ unchanged).
    const Eigen::Matrix3d tilted =
        Eigen::AngleAxisd(0.05, Eigen::Vector3d::UnitX()).toRotationMatrix() *
        Eigen::AngleAxisd(psi, Eigen::Vector3d::UnitY()).toRotationMatrix() * c;
    EXPECT_NEAR(std::remainder(HeadingOfGlobalFromInertial(tilted) - psi, 2 * kPi), 0.0, 0.01);
  }
}

TEST(Calibration, ReferencePosesTAndA) {
  EXPECT_EQ(ReferencePoseVector(ReferencePoseKind::kTPose), Eigen::VectorXd::Zero(72));
  for (const Eigen::Matrix3d& r : GlobalFromBoneRotations(Eigen::VectorXd::Zero(72))) {
    EXPECT_LT((r - Eigen::Matrix3d::Identity()).norm(), 1e-15);
  }
  // A-pose on the built-in model: each upper arm points 45° below horizontal, outwards, in the
  // frontal plane (z unchanged), and the forearm continues it.
  const BodyModel& model = BuiltinBodyModel();
  const Eigen::VectorXd a_pose = ReferencePoseVector(ReferencePoseKind::kAPose, 45.0);
  const BodyEvaluation e = EvaluateBody(model, a_pose, Eigen::VectorXd(), Eigen::Vector3d::Zero());
  for (auto [shoulder, elbow, wrist, side] :
       {std::tuple{kLeftShoulder, kLeftElbow, kLeftWrist, 1.0},
        std::tuple{kRightShoulder, kRightElbow, kRightWrist, -1.0}}) {
    const Eigen::Vector3d upper = (e.joints.row(elbow) - e.joints.row(shoulder)).transpose();
    const Eigen::Vector3d fore = (e.joints.row(wrist) - e.joints.row(elbow)).transpose();
    const Eigen::Vector3d rest_upper =
        (model.joint_template().row(elbow) - model.joint_template().row(shoulder)).transpose();
    const Eigen::Vector3d rest_dir = rest_upper.normalized();
    // The rest arm is (nearly) along ±x; lowering by 45° rotates it about z towards −y.
    const Eigen::Vector3d expected =
        Eigen::AngleAxisd(-side * kPi / 4, Eigen::Vector3d::UnitZ()).toRotationMatrix() * rest_dir;
    EXPECT_LT((upper.normalized() - expected).norm(), 1e-9);
    EXPECT_LT(upper.y(), -0.6 * upper.norm());          // points down ...
    EXPECT_GT(side * upper.x(), 0.6 * upper.norm());    // ... and outwards
    EXPECT_LT(fore.y(), -0.6 * fore.norm());
  }
  // The arm bones' frames are Rz(∓45°); everything else is the identity.
  const std::vector<Eigen::Matrix3d> r = GlobalFromBoneRotations(a_pose);
  EXPECT_LT(AngleDeg(r[kLeftElbow],
                     Eigen::AngleAxisd(-kPi / 4, Eigen::Vector3d::UnitZ()).toRotationMatrix()),
            1e-9);
  EXPECT_LT(AngleDeg(r[kRightShoulder],
                     Eigen::AngleAxisd(kPi / 4, Eigen::Vector3d::UnitZ()).toRotationMatrix()),
            1e-9);
  EXPECT_LT(AngleDeg(r[kHead], Eigen::Matrix3d::Identity()), 1e-12);
  // Given pose: passed through; wrong length is an error naming the count.
  Eigen::VectorXd given = Eigen::VectorXd::LinSpaced(72, -0.3, 0.3);
  EXPECT_EQ(ReferencePoseVector(ReferencePoseKind::kGiven, 45.0, given), given);
  testing::ExpectContains(
      ErrorOf([] { ReferencePoseVector(ReferencePoseKind::kGiven, 45.0, Eigen::VectorXd(69)); }),
      {"reference_pose", "72", "69"});
}

TEST(Calibration, ChordalMeanOfSymmetricSpreadIsTheCentre) {
  std::mt19937 rng(3);
  const Eigen::Matrix3d centre = testing::RandomRotation(&rng);
  std::vector<Eigen::Matrix3d> rs;
  for (int i = 0; i < 10; ++i) {
    const Eigen::Vector3d v = 0.3 * testing::RandomUnitVector(&rng);
    rs.push_back(centre * ExpSO3(v));
    rs.push_back(centre * ExpSO3(Eigen::Vector3d(-v)));
  }
  // Σ centre (Exp(v) + Exp(−v)) = centre · symmetric positive matrix: projects to centre.
  EXPECT_LT(AngleDeg(ChordalMean(rs), centre), 1e-9);
  EXPECT_LT(AngleDeg(ChordalMean({centre}), centre), 1e-12);
}

// ---- Each heading source recovers the mounting to < 1° --------------------------------------

TEST(Calibration, GivenHeadingTPose) {
  const Synthetic syn = MakeSynthetic(Scenario{});
  ImuCalibrationOptions o = PoseOptions(HeadingSource::kGiven);
  for (const TrueSensor& ts : syn.truth) o.given_global_from_inertial[ts.cs.name] = ts.global_from_inertial;
  const ImuCalibration calib = CalibrateImu(syn.imu, syn.sensors, o);
  ExpectRecovered(syn, calib);
  for (const SensorCalibration& c : calib.sensors) {
    // [0.5, 1.3] s at 60 Hz: 49 samples. The spread is the noise's RMS angle, σ√3 = 0.87°.
    EXPECT_EQ(c.pose_samples, 49);
    EXPECT_GT(c.pose_spread_deg, 0.6);
    EXPECT_LT(c.pose_spread_deg, 1.2);
    EXPECT_EQ(c.fit_frames, 0);
  }
  EXPECT_NE(calib.BriefReport().find("6 sensors, heading from given, t-pose"), std::string::npos)
      << calib.BriefReport();
}

TEST(Calibration, AlignedSensorAPoseSharedFrame) {
  Scenario sc;
  sc.reference_pose = ReferencePoseVector(ReferencePoseKind::kAPose);
  sc.shared_heading = true;
  sc.held_sensor = "left_wrist";
  sc.seed = 2;
  const Synthetic syn = MakeSynthetic(sc);
  ImuCalibrationOptions o = PoseOptions(HeadingSource::kSharedFrameAlignedSensor);
  o.pose = ReferencePoseKind::kAPose;
  o.aligned_sensor = "left_wrist";
  o.aligned_time_s = 0.0;
  o.aligned_window_s = 0.4;
  const ImuCalibration calib = CalibrateImu(syn.imu, syn.sensors, o);
  ExpectRecovered(syn, calib);
  EXPECT_EQ(calib.aligned_samples, 25);
  EXPECT_LT(calib.aligned_residual_deg, 0.5);  // the mean of 25 noisy samples
  // The same data read as a T-pose puts the arm sensors 45° off: the pose matters.
  o.pose = ReferencePoseKind::kTPose;
  const ImuCalibration wrong = CalibrateImu(syn.imu, syn.sensors, o);
  EXPECT_NEAR(AngleDeg(wrong.Find("left_wrist")->bone_from_sensor,
                       syn.Truth("left_wrist").bone_from_sensor),
              45.0, 1.0);
  EXPECT_LT(AngleDeg(wrong.Find("head")->bone_from_sensor, syn.Truth("head").bone_from_sensor), 1.0);
}

TEST(Calibration, ForwardAxisGivenPoseWithRootRotation) {
  Scenario sc;
  sc.reference_pose = Eigen::VectorXd::Zero(72);
  sc.reference_pose.head<3>() = Eigen::Vector3d(0.05, 0.7, -0.03);  // facing 40° off +z
  sc.reference_pose.segment<3>(3 * kLeftKnee) = Eigen::Vector3d(0.3, 0.0, 0.0);
  sc.reference_pose.segment<3>(3 * kRightElbow) = Eigen::Vector3d(0.0, 0.6, 0.2);
  sc.shared_heading = true;
  sc.seed = 4;
  const Synthetic syn = MakeSynthetic(sc);
  ImuCalibrationOptions o = PoseOptions(HeadingSource::kSharedFrameForwardAxis);
  o.pose = ReferencePoseKind::kGiven;
  o.reference_pose = sc.reference_pose;
  o.forward_sensor = "back";
  // The back sensor's axis that points along the pelvis's forward (+z) axis.
  o.forward_axis_in_sensor = syn.Truth("back").bone_from_sensor.transpose() * Eigen::Vector3d::UnitZ();
  const ImuCalibration calib = CalibrateImu(syn.imu, syn.sensors, o);
  ExpectRecovered(syn, calib);
}

TEST(Calibration, ReferenceMotionPerSensorHeadings) {
  Scenario sc;
  sc.seed = 5;
  const Synthetic syn = MakeSynthetic(sc);
  ImuCalibrationOptions o;
  o.heading = HeadingSource::kReferenceMotion;
  std::mt19937 rng(17);
  std::normal_distribution<double> noise(0.0, 0.005);  // a mocap/vision estimate: 0.3° per angle
  for (int k = 0; k < syn.imu.sensors[0].num_samples(); ++k) {  // at the IMU rate
    const double t = k / sc.rate_hz;
    Eigen::VectorXd pose = syn.Pose(t);
    for (int i = 0; i < pose.size(); ++i) pose[i] += noise(rng);
    o.reference_motion.time_s.push_back(t);
    o.reference_motion.poses.push_back(pose);
    o.reference_motion.valid.push_back(k % 10 != 3);
  }
  // A frame past the end of the recording is not used, and a masked frame may hold anything.
  o.reference_motion.time_s.push_back(sc.duration_s + 1.0);
  o.reference_motion.poses.push_back(Eigen::VectorXd::Zero(72));
  o.reference_motion.valid.push_back(true);
  o.reference_motion.poses[3] = Eigen::VectorXd::Constant(72, std::nan(""));
  const ImuCalibration calib = CalibrateImu(syn.imu, syn.sensors, o);
  ExpectRecovered(syn, calib);
  const int used = static_cast<int>(o.reference_motion.time_s.size()) - 1 -
                   static_cast<int>(std::count(o.reference_motion.valid.begin(),
                                               o.reference_motion.valid.end(), false));
  for (const SensorCalibration& c : calib.sensors) {
    EXPECT_EQ(c.fit_frames, used) << c.name;
    EXPECT_GT(c.fit_rms_deg, 0.3) << c.name;  // the noise is there ...
    EXPECT_LT(c.fit_rms_deg, 3.0) << c.name;  // ... and nothing else
    EXPECT_EQ(c.pose_samples, 0);
  }
  // The headings really differ per sensor (the test would be void otherwise).
  EXPECT_GT(AngleDeg(calib.sensors[0].global_from_inertial, calib.sensors[1].global_from_inertial),
            5.0);
}

// One pose cannot separate ψ from the mounting yaw: any ψ fits it exactly, the motion then
// tells the true one from the wrong one.
TEST(Calibration, OnePoseFitsEveryHeading) {
  const Synthetic syn = MakeSynthetic(Scenario{});
  ImuCalibrationOptions o = PoseOptions(HeadingSource::kGiven);
  for (const TrueSensor& ts : syn.truth) o.given_global_from_inertial[ts.cs.name] = ts.global_from_inertial;
  const ImuCalibration right = CalibrateImu(syn.imu, syn.sensors, o);
  for (auto& [name, g] : o.given_global_from_inertial) {
    g = GlobalFromInertialAtHeading(HeadingOfGlobalFromInertial(g) + 1.0);  // 57° off
  }
  const ImuCalibration wrong = CalibrateImu(syn.imu, syn.sensors, o);
  for (size_t i = 0; i < syn.truth.size(); ++i) {
    SCOPED_TRACE(syn.truth[i].cs.name);
    const ImuSensorData& s = syn.imu.sensors[i];
    EXPECT_GT(AngleDeg(right.sensors[i].bone_from_sensor, wrong.sensors[i].bone_from_sensor), 20.0);
    const CalibratedSensorData a = ApplyCalibration(s, right.sensors[i]);
    const CalibratedSensorData b = ApplyCalibration(s, wrong.sensors[i]);
    // Both reproduce the T-pose (identity bones) exactly: the window's mean of
    // G Q Sᵀ = G Q̄ Sᵀ = R_j for either G.
    std::vector<Eigen::Matrix3d> wa, wb;
    double late_a = 0.0, late_b = 0.0;
    int late = 0;
    for (int k = 0; k < s.num_samples(); ++k) {
      const double t = s.time_s[k];
      if (t >= 0.5 - 1e-9 && t <= 1.3 + 1e-9) {
        wa.push_back(a.global_from_bone[k]);
        wb.push_back(b.global_from_bone[k]);
      }
      if (t > 2.5) {
        const Eigen::Matrix3d truth = syn.GlobalFromBone(syn.truth[i].cs.bone, t);
        late_a = std::max(late_a, AngleDeg(a.global_from_bone[k], truth));
        late_b += AngleDeg(b.global_from_bone[k], truth);
        ++late;
      }
    }
    EXPECT_LT(AngleDeg(ChordalMean(wa), Eigen::Matrix3d::Identity()), 1e-9);
    EXPECT_LT(AngleDeg(ChordalMean(wb), Eigen::Matrix3d::Identity()), 1e-9);
    // In motion the true heading tracks the bone (noise only), the wrong one does not.
    EXPECT_LT(late_a, 4.0);
    EXPECT_GT(late_b / late, 10.0);
  }
}

// ---- Bias and still periods ------------------------------------------------------------------

TEST(Calibration, AccBiasFromStillPeriod) {
  for (bool gyro : {true, false}) {
    SCOPED_TRACE(gyro ? "with gyro" : "acc only");
    Scenario sc;
    sc.gyro = gyro;
    sc.acc_bias_norm_mps2 = 0.3;
    sc.seed = 6;
    const Synthetic syn = MakeSynthetic(sc);
    ImuCalibrationOptions o = PoseOptions(HeadingSource::kGiven);
    for (const TrueSensor& ts : syn.truth) o.given_global_from_inertial[ts.cs.name] = ts.global_from_inertial;
    const ImuCalibration calib = CalibrateImu(syn.imu, syn.sensors, o);
    for (const TrueSensor& ts : syn.truth) {
      SCOPED_TRACE(ts.cs.name);
      const SensorCalibration& c = *calib.Find(ts.cs.name);
      ASSERT_TRUE(c.has_acc_bias);
      ASSERT_FALSE(c.still_windows.empty());
      // The still period [0, 1.5] s is found: a sample is still when the 0.5 s window centred
      // on it is, so the interval ends about 0.25 s before the motion starts (a little later
      // while the ramp is gentle), and nothing reaches into the motion.
      EXPECT_EQ(c.still_windows.front().begin_s, 0.0);
      EXPECT_GE(c.still_windows.front().end_s, 1.15);
      for (const StillWindow& w : c.still_windows) EXPECT_LT(w.end_s, 1.6);
      EXPECT_GE(c.bias_samples, 70);
      // Per axis the error of one sample is acc noise plus g × orientation noise (f × n), at
      // most sqrt(σa² + (g σθ)²); the mean of N samples: / √N. 4σ:
      const double sigma = std::hypot(sc.acc_noise_mps2, kG * sc.orientation_noise_deg * kDeg);
      const double tol = 4.0 * sigma / std::sqrt(static_cast<double>(c.bias_samples));
      for (int a = 0; a < 3; ++a) EXPECT_NEAR(c.acc_bias_in_sensor[a], ts.acc_bias[a], tol) << a;
      EXPECT_LT(c.bias_residual_rms_mps2, 2.0 * std::sqrt(3.0) * sigma);
      // The bias is well above that tolerance: the test would catch an estimate of zero.
      EXPECT_GT(ts.acc_bias.norm(), 3 * tol);
    }
  }
}

TEST(Calibration, NoStillPeriodMeansNoBiasNotAnError) {
  Scenario sc;
  sc.still_end_s = -1.0;  // moving all the time
  sc.seed = 7;
  const Synthetic syn = MakeSynthetic(sc);
  ImuCalibrationOptions o;
  o.heading = HeadingSource::kReferenceMotion;
  for (int k = 0; k < syn.imu.sensors[0].num_samples(); k += 2) {
    o.reference_motion.time_s.push_back(syn.imu.sensors[0].time_s[k]);
    o.reference_motion.poses.push_back(syn.Pose(syn.imu.sensors[0].time_s[k]));
  }
  const ImuCalibration calib = CalibrateImu(syn.imu, syn.sensors, o);
  ExpectRecovered(syn, calib);
  for (const SensorCalibration& c : calib.sensors) {
    EXPECT_FALSE(c.has_acc_bias) << c.name;
    EXPECT_TRUE(c.still_windows.empty()) << c.name;
    EXPECT_EQ(c.acc_bias_in_sensor, Eigen::Vector3d::Zero());
  }
  EXPECT_NE(calib.BriefReport().find("acc bias 0/6"), std::string::npos) << calib.BriefReport();
}

TEST(Calibration, StillDetectionThresholdsAndMasks) {
  ImuSensorData s;
  s.name = "x";
  s.has_gyro = true;
  const Eigen::Vector3d f(0.0, 0.0, kG);
  for (int k = 0; k < 300; ++k) {  // 100 Hz: still 0–1 s, shaking 1–2 s, still 2–3 s
    const double t = k / 100.0;
    const bool shaking = t >= 1.0 && t < 2.0;
    s.Append(t, Eigen::Quaterniond::Identity(),
             f + (shaking ? Eigen::Vector3d(2.0 * std::sin(40.0 * t), 0.0, 0.0) : Eigen::Vector3d::Zero()),
             Eigen::Vector3d(0.0, 0.0, shaking ? 1.0 : 0.0));
  }
  StillDetectionOptions opt;  // 0.5 s: windows of w = 51 samples, sample i's is [i − 25, i + 25]
  std::vector<StillWindow> w = DetectStillWindows(s, opt);
  ASSERT_EQ(w.size(), 2u);
  // A window with a few shaking samples still passes (4 samples of ±2 m/s² in 51 give a std
  // ≈ 0.4 m/s²): the first interval ends when sample i's window reaches ~4 samples past
  // sample 100, i.e. i ≈ 79; the second starts at i ≈ 200 + 25 − 4.
  EXPECT_EQ(w[0].first, 0);
  EXPECT_GE(w[0].end_s, 0.74);
  EXPECT_LE(w[0].end_s, 0.80);
  EXPECT_GE(w[1].begin_s, 2.20);
  EXPECT_LE(w[1].begin_s, 2.26);
  EXPECT_EQ(w[1].last, 299);
  EXPECT_EQ(w[0].num_valid, w[0].last - w[0].first + 1);
  // A rotation about the vertical leaves acc unchanged: only the gyro sees it.
  for (int k = 100; k < 200; ++k) s.acc_in_sensor[k] = f;
  EXPECT_EQ(DetectStillWindows(s, opt).size(), 2u);
  s.has_gyro = false;
  s.gyro_in_sensor.clear();
  w = DetectStillWindows(s, opt);
  ASSERT_EQ(w.size(), 1u);  // acc only: all still
  EXPECT_EQ(w[0].first, 0);
  EXPECT_EQ(w[0].last, 299);
  // A sensor accelerating steadily (constant f ≠ g: a lift, a car) is not still.
  for (int k = 0; k < 300; ++k) s.acc_in_sensor[k] = f + Eigen::Vector3d(0.0, 0.0, 1.5);
  EXPECT_TRUE(DetectStillWindows(s, opt).empty());
  for (int k = 0; k < 300; ++k) s.acc_in_sensor[k] = f;
  // Masked samples make no window still: a window needs 80% valid samples (41 of 51), so
  // with samples 140–199 masked, sample i is still while [i − 25, i + 25] holds ≤ 10 of them:
  // i ≤ 124 or i ≥ 215. Masked samples inside an interval are not counted.
  for (int k = 140; k < 200; ++k) s.valid[k] = false;
  s.valid[20] = false;
  w = DetectStillWindows(s, opt);
  ASSERT_EQ(w.size(), 2u);
  EXPECT_EQ(w[0].last, 124);
  EXPECT_EQ(w[1].first, 215);
  EXPECT_EQ(w[0].num_valid, 124);
  // An interval is trimmed to valid samples: with 115–119 masked too, sample i ≤ 119 has
  // 5 + (i − 114) ≤ 10 masked samples in its window, so samples up to 119 are still, but
  // 115–119 are masked: the interval ends at 114.
  for (int k = 115; k < 120; ++k) s.valid[k] = false;
  w = DetectStillWindows(s, opt);
  ASSERT_EQ(w.size(), 2u);
  EXPECT_EQ(w[0].last, 114);
  EXPECT_EQ(w[0].end_s, s.time_s[114]);
  opt.window_s = -1.0;
  EXPECT_NE(ErrorOf([&] { DetectStillWindows(s, opt); }).find("still.window_s"), std::string::npos);
}

// ---- Masks, application, errors --------------------------------------------------------------

TEST(Calibration, MaskedSamplesAreSkippedAndPassedThrough) {
  Synthetic syn = MakeSynthetic(Scenario{});
  ImuCalibrationOptions o = PoseOptions(HeadingSource::kGiven);
  for (const TrueSensor& ts : syn.truth) o.given_global_from_inertial[ts.cs.name] = ts.global_from_inertial;
  ImuSensorData& head = syn.imu.sensors[0];
  const double nan = std::nan("");
  int masked_in_window = 0;
  for (int k = 0; k < head.num_samples(); k += 3) {  // a third of everything, garbage inside
    head.valid[k] = false;
    head.inertial_from_sensor[k] = Eigen::Quaterniond(nan, nan, nan, nan);
    head.acc_in_sensor[k] = Eigen::Vector3d::Constant(nan);
    if (head.time_s[k] >= 0.5 - 1e-9 && head.time_s[k] <= 1.3 + 1e-9) ++masked_in_window;
  }
  // With the default 80% a window with every third sample masked is never still.
  EXPECT_TRUE(DetectStillWindows(head, o.still).empty());
  o.still.min_valid_fraction = 0.5;
  const ImuCalibration calib = CalibrateImu(syn.imu, syn.sensors, o);
  ExpectRecovered(syn, calib);
  const SensorCalibration& c = *calib.Find("head");
  EXPECT_EQ(c.pose_samples, 49 - masked_in_window);
  ASSERT_TRUE(c.has_acc_bias);
  EXPECT_TRUE(c.acc_bias_in_sensor.allFinite());
  EXPECT_LT((c.acc_bias_in_sensor - syn.Truth("head").acc_bias).norm(), 0.1);
  int valid_still = 0;
  for (const StillWindow& w : c.still_windows) {
    for (int k = w.first; k <= w.last; ++k) valid_still += head.valid[k] ? 1 : 0;
  }
  EXPECT_EQ(c.bias_samples, valid_still);
  const CalibratedSensorData a = ApplyCalibration(head, c);
  ASSERT_EQ(a.num_samples(), head.num_samples());
  for (int k = 0; k < a.num_samples(); ++k) {
    EXPECT_EQ(a.valid[k], head.valid[k]);
    EXPECT_EQ(a.global_from_bone[k].allFinite(), bool(head.valid[k]));
    EXPECT_EQ(a.acc_in_global[k].allFinite(), bool(head.valid[k]));
  }
  // A window with nothing valid is an error naming the sensor and the window.
  for (int k = 0; k < head.num_samples(); ++k) {
    if (head.time_s[k] >= 0.5 - 1e-9 && head.time_s[k] <= 1.3 + 1e-9) head.valid[k] = false;
  }
  testing::ExpectContains(ErrorOf([&] { CalibrateImu(syn.imu, syn.sensors, o); }),
                          {"'head'", "no valid sample", "0.5", "1.3"});
}

TEST(Calibration, ApplyExactCalibrationReproducesBonesAndFreeAcceleration) {
  Scenario sc;
  sc.orientation_noise_deg = sc.acc_noise_mps2 = sc.gyro_noise_radps = 0.0;
  sc.seed = 8;
  const Synthetic syn = MakeSynthetic(sc);
  ImuCalibration calib;
  for (const TrueSensor& ts : syn.truth) {
    SensorCalibration c;
    c.name = ts.cs.name;
    c.bone = ts.cs.bone;
    c.global_from_inertial = ts.global_from_inertial;
    c.bone_from_sensor = ts.bone_from_sensor;
    c.has_acc_bias = true;
    c.acc_bias_in_sensor = ts.acc_bias;
    calib.sensors.push_back(c);
  }
  const std::vector<CalibratedSensorData> out = ApplyCalibration(syn.imu, calib);
  ASSERT_EQ(out.size(), syn.truth.size());
  for (size_t i = 0; i < out.size(); ++i) {
    SCOPED_TRACE(out[i].name);
    EXPECT_EQ(out[i].bone, syn.truth[i].cs.bone);
    for (int k = 0; k < out[i].num_samples(); k += 7) {
      const double t = out[i].time_s[k];
      EXPECT_LT(AngleDeg(out[i].global_from_bone[k], syn.GlobalFromBone(syn.truth[i].cs.bone, t)),
                1e-6);
      EXPECT_LT((out[i].acc_in_global[k] - syn.acc_in_global[i][k]).norm(), 1e-9);
    }
  }
  // With the calibration estimated from noisy data, the free acceleration is right to noise.
  Scenario noisy;
  noisy.seed = 8;
  const Synthetic syn2 = MakeSynthetic(noisy);
  ImuCalibrationOptions o = PoseOptions(HeadingSource::kGiven);
  for (const TrueSensor& ts : syn2.truth) o.given_global_from_inertial[ts.cs.name] = ts.global_from_inertial;
  const std::vector<CalibratedSensorData> est = ApplyCalibration(syn2.imu, CalibrateImu(syn2.imu, syn2.sensors, o));
  for (size_t i = 0; i < est.size(); ++i) {
    Eigen::Vector3d mean_error = Eigen::Vector3d::Zero();
    for (int k = 0; k < est[i].num_samples(); ++k) {
      mean_error += est[i].acc_in_global[k] - syn2.acc_in_global[i][k];
    }
    mean_error /= est[i].num_samples();
    EXPECT_LT(mean_error.norm(), 0.1) << est[i].name;  // no leftover bias or gravity leak
  }
}

TEST(Calibration, BadInputIsAnErrorNamingIt) {
  const Synthetic syn = MakeSynthetic(Scenario{});
  ImuCalibrationOptions o = PoseOptions(HeadingSource::kSharedFrameForwardAxis);
  o.forward_sensor = "back";
  EXPECT_NO_THROW(CalibrateImu(syn.imu, syn.sensors, o));
  // Unknown sensor.
  std::vector<CalibrationSensor> sensors = syn.sensors;
  sensors.push_back({"left_thigh", kLeftHip});
  testing::ExpectContains(ErrorOf([&] { CalibrateImu(syn.imu, sensors, o); }),
                          {"'left_thigh'", "not in the recording", "head, back"});
  sensors = syn.sensors;
  sensors[2].bone = 24;
  testing::ExpectContains(ErrorOf([&] { CalibrateImu(syn.imu, sensors, o); }),
                          {"'left_wrist'", "bone 24"});
  sensors = syn.sensors;
  sensors.push_back(syn.sensors[0]);
  testing::ExpectContains(ErrorOf([&] { CalibrateImu(syn.imu, sensors, o); }), {"'head'", "twice"});
  // Time outside the recording.
  ImuCalibrationOptions late = o;
  late.pose_time_s = 10.0;
  testing::ExpectContains(ErrorOf([&] { CalibrateImu(syn.imu, syn.sensors, late); }),
                          {"t = 10", "outside", "'head'", "[0, 4]"});
  // Forward sensor not calibrated / vertical axis.
  ImuCalibrationOptions fwd = o;
  fwd.forward_sensor = "nose";
  testing::ExpectContains(ErrorOf([&] { CalibrateImu(syn.imu, syn.sensors, fwd); }),
                          {"forward_sensor 'nose'"});
  fwd.forward_sensor = "back";
  fwd.forward_axis_in_sensor =
      syn.Truth("back").bone_from_sensor.transpose() * Eigen::Vector3d::UnitY();  // points up
  testing::ExpectContains(ErrorOf([&] { CalibrateImu(syn.imu, syn.sensors, fwd); }),
                          {"'back'", "vertical"});
  // Aligned sensor missing from the recording.
  ImuCalibrationOptions al = o;
  al.heading = HeadingSource::kSharedFrameAlignedSensor;
  al.aligned_sensor = "hand_held";
  testing::ExpectContains(ErrorOf([&] { CalibrateImu(syn.imu, syn.sensors, al); }),
                          {"aligned_sensor 'hand_held'", "not in the recording"});
  // Given heading missing for a sensor.
  ImuCalibrationOptions given = o;
  given.heading = HeadingSource::kGiven;
  given.given_global_from_inertial["head"] = Eigen::Matrix3d::Identity();
  testing::ExpectContains(ErrorOf([&] { CalibrateImu(syn.imu, syn.sensors, given); }),
                          {"given_global_from_inertial", "'back'"});
  given.given_global_from_inertial["back"] = 2.0 * Eigen::Matrix3d::Identity();
  testing::ExpectContains(ErrorOf([&] { CalibrateImu(syn.imu, syn.sensors, given); }),
                          {"given_global_from_inertial['back']", "not a rotation"});
  // Options.
  ImuCalibrationOptions bad = o;
  bad.pose_window_s = -1.0;
  EXPECT_FALSE(bad.Check());
  testing::ExpectContains(ErrorOf([&] { CalibrateImu(syn.imu, syn.sensors, bad); }),
                          {"ImuCalibrationOptions", "pose_window_s"});
  bad = o;
  bad.forward_axis_in_sensor = Eigen::Vector3d(0, 0, 2);
  EXPECT_FALSE(bad.Check());
  bad = o;
  bad.pose = ReferencePoseKind::kGiven;  // no reference_pose
  EXPECT_FALSE(bad.Check());
  bad = o;
  bad.heading = HeadingSource::kReferenceMotion;  // empty motion: the Check passes, the fit not
  EXPECT_TRUE(bad.Check());
  testing::ExpectContains(ErrorOf([&] { CalibrateImu(syn.imu, syn.sensors, bad); }),
                          {"'head'", "reference-motion frames", "0"});
  bad.reference_motion.time_s = {0.0, 0.0};
  bad.reference_motion.poses = {Eigen::VectorXd::Zero(72), Eigen::VectorXd::Zero(72)};
  std::string problem;
  EXPECT_FALSE(bad.Check(&problem));
  EXPECT_NE(problem.find("frame 1"), std::string::npos) << problem;
  EXPECT_TRUE(ImuCalibrationOptions().Check());
  EXPECT_TRUE(StillDetectionOptions().Check());
}

}  // namespace
}  // namespace vipcap
