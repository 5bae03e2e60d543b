// The inertial stage on synthetic capture folders (`vipcap synth` written with WriteSynthCapture,
// IMU only): calibration against the generator's truth, SIP poses against the reference, the
// result's layout, masked samples, video frame mapping, the calibration declarations.
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <nlohmann/json.hpp>

#include "core/npy.h"
#include "core/rotation.h"
#include "body/builtin_model.h"
#include "datasets/mocap/amass.h"
#include "datasets/mocap/builtin_motions.h"
#include "datasets/formats/capture.h"
#include "datasets/formats/imu_csv.h"
#include "datasets/mocap/motion.h"
#include "datasets/formats/result.h"
#include "datasets/synth/synth.h"
#include "inertial/calibration.h"
#include "pipeline/inertial_stage.h"
#include "test_util.h"

namespace vipcap {
namespace {

using testing::TempDir;

constexpr double kDeg = 180.0 / rotation_internal::kPi;

double AngleDeg(const Eigen::Matrix3d& a, const Eigen::Matrix3d& b) {
  return LogSO3(Eigen::Matrix3d(a.transpose() * b)).norm() * kDeg;
}

// The motion of the test captures, as an AMASS file (z up, as AMASS stores it): builtin:walk
// with a calibration segment on top over the first 2 s — the trunk, head, arms and legs swing
// about two axes each (sinusoids of 0.15–0.3 rad, fading out between 1.5 and 2 s). A plain gait
// does not calibrate by reference motion: the head and pelvis then rotate (almost) only about
// the vertical, and a rotation about the vertical cannot tell the heading ψ from the mounting
// yaw (R_y(α) S = C R_z(ψ) Q holds for every ψ with a matching S), so those sensors' headings
// are left to noise. That is the reason a calibration segment has to be declared motion.
std::string WriteCalibrationWalk(const TempDir& tmp, double seconds) {
  const double fps = 60.0;
  Motion m = MakeBuiltinMotion("walk", fps, seconds);
  struct Wiggle {
    int joint, axis;
    double amplitude_rad, frequency_hz, phase;
  };
  const Wiggle wiggles[] = {
      {0, 0, 0.25, 1.1, 0.0},  {0, 2, 0.2, 0.8, 1.0},   {0, 1, 0.3, 0.6, 0.5},
      {3, 0, 0.15, 1.3, 0.3},  {3, 2, 0.15, 0.9, 2.0},  {6, 0, 0.15, 1.2, 1.5},
      {6, 2, 0.15, 1.0, 0.7},  {9, 0, 0.15, 1.4, 2.5},  {9, 2, 0.15, 0.7, 0.2},
      {12, 0, 0.2, 1.5, 0.9},  {12, 2, 0.2, 1.1, 1.8},  {15, 0, 0.2, 0.9, 0.4},
      {15, 1, 0.3, 1.2, 2.2},  {16, 1, 0.3, 1.0, 0.1},  {16, 2, 0.3, 1.3, 1.2},
      {17, 1, 0.3, 1.1, 2.1},  {17, 2, 0.3, 0.8, 0.6},  {18, 1, 0.3, 1.6, 0.0},
      {19, 1, 0.3, 1.4, 1.0},  {1, 0, 0.3, 1.2, 0.3},   {1, 2, 0.2, 0.9, 1.4},
      {2, 0, 0.3, 1.0, 2.4},   {2, 2, 0.2, 1.3, 0.8},   {4, 0, 0.3, 1.5, 0.5},
      {5, 0, 0.3, 1.1, 1.9}};
  for (int k = 0; k < m.num_frames(); ++k) {
    const double t = k / fps;
    const double fade = t <= 1.5 ? 1.0 : t >= 2.0 ? 0.0 : std::pow(std::cos((t - 1.5) * M_PI), 2);
    for (const Wiggle& w : wiggles) {
      m.poses(k, 3 * w.joint + w.axis) +=
          fade * w.amplitude_rad * std::sin(2.0 * M_PI * w.frequency_hz * t + w.phase);
    }
  }
  const Eigen::Vector3d j0 = BuiltinDesignJoints().row(0).transpose();
  const Motion zup = RotateMotionWorld(m, YUpFromZUp().transpose(), j0);
  NpzFile npz;
  std::vector<double> poses(zup.poses.data(), zup.poses.data() + zup.poses.size());
  std::vector<double> trans(zup.trans.data(), zup.trans.data() + zup.trans.size());
  npz.Set("poses", NpyArray::FromDouble(poses, {zup.num_frames(), 72}));
  npz.Set("trans", NpyArray::FromDouble(trans, {zup.num_frames(), 3}));
  npz.Set("betas", NpyArray::FromDouble(std::vector<double>(10, 0.0), {10}));
  npz.Set("mocap_framerate", NpyArray::FromDouble({fps}, {}));
  const std::string path = tmp.File("calibration_walk.npz");
  WriteNpz(path, npz);
  return path;
}

// A short IMU-only capture of that motion, 5 s, written as `vipcap synth` writes it.
Capture WriteCapture(const TempDir& tmp, SynthProfile profile, uint64_t seed) {
  SynthOptions o;
  o.motion = WriteCalibrationWalk(tmp, 5.5);
  o.noise = MakeNoiseProfile(profile);
  o.seconds = 5.0;
  o.video = false;
  o.seed = seed;
  const SynthCapture synth = SynthesizeCapture(o);
  const std::string folder = tmp.File("capture");
  WriteSynthCapture(synth, folder);
  return ReadCapture(folder);
}

InertialStageOptions ReferenceCalibrated(SipMode mode) {
  InertialStageOptions o;
  o.calibration_source = CalibrationSource::kCaptureReference;
  o.sip.mode = mode;
  return o;
}

// Mean over frames and tracking sensors of the angle between the estimated and the reference
// global_from_bone at the sensor's bone (deg); frames where `use` is false are skipped.
double MeanBoneErrorDeg(const Result& pred, const Result& ref, const Capture& capture,
                        const std::vector<bool>& use = {}) {
  double sum = 0.0;
  int n = 0;
  for (int k = 0; k < pred.num_frames_60Hz(); ++k) {
    if (!use.empty() && !use[k]) continue;
    const auto est = GlobalFromBoneRotations(pred.poses_60Hz[0].row(k).transpose());
    const auto tru = GlobalFromBoneRotations(ref.poses_60Hz[0].row(k).transpose());
    for (const CaptureSensor& s : capture.persons[0].sensors) {
      if (s.role != SensorRole::kTracking) continue;
      sum += AngleDeg(est[s.bone_joint], tru[s.bone_joint]);
      ++n;
    }
  }
  return sum / n;
}

struct Truth {
  std::map<std::string, Eigen::Matrix3d> global_from_inertial, bone_from_sensor;
  std::map<std::string, double> mean_drift_deg;  // mean δ over the 2 s calibration segment
};
Truth TruthOf(const Result& ref) {
  Truth t;
  for (size_t s = 0; s < ref.sensor_names[0].size(); ++s) {
    const std::string& name = ref.sensor_names[0][s];
    t.global_from_inertial[name] = ref.global_from_inertial[0][s];
    t.bone_from_sensor[name] = ref.bone_from_sensor[0][s];
    double d = 0.0;
    for (int k = 0; k <= 120; ++k) d += ref.heading_drift[0](s, k);
    t.mean_drift_deg[name] = d / 121.0 * kDeg;
  }
  return t;
}

void ExpectCalibrationRecovered(const InertialStageOutput& out, const Result& ref) {
  const Truth truth = TruthOf(ref);
  double worst_g = 0.0, worst_s = 0.0;
  for (const SensorCalibration& c : out.calibration.sensors) {
    SCOPED_TRACE(c.name);
    // The heading drift δ(t) of the segment is part of what the sensor reports (the synthesiser
    // applies R_y(δ) on top of G), so what a calibration over the segment can find is
    // R_y(mean δ) · G; the mounting is unaffected. Realistic drift: 3° stationary std, τ = 30 s,
    // so a few tenths of a degree to ~1.5° after 2 s — the same order as the 1° tolerance, which
    // is why it is taken out rather than absorbed into a looser bound.
    const Eigen::Matrix3d drift = Eigen::AngleAxisd(truth.mean_drift_deg.at(c.name) / kDeg,
                                                    Eigen::Vector3d::UnitY()).toRotationMatrix();
    EXPECT_LT(AngleDeg(c.global_from_inertial, drift * truth.global_from_inertial.at(c.name)), 1.0);
    EXPECT_LT(AngleDeg(c.bone_from_sensor, truth.bone_from_sensor.at(c.name)), 1.0);
    worst_g = std::max(worst_g, AngleDeg(c.global_from_inertial,
                                         drift * truth.global_from_inertial.at(c.name)));
    worst_s = std::max(worst_s, AngleDeg(c.bone_from_sensor, truth.bone_from_sensor.at(c.name)));
  }
  std::printf("calibration: worst global_from_inertial %.3f deg, bone_from_sensor %.3f deg\n",
              worst_g, worst_s);
}

TEST(InertialStage, CleanCaptureCalibratesAndMatchesTheReference) {
  TempDir tmp;
  const Capture capture = WriteCapture(tmp, SynthProfile::kClean, 3);
  const Result ref = ReadResult(capture.Resolve(capture.reference));
  const InertialStageOutput out = RunInertialStage(capture, "", ReferenceCalibrated(SipMode::kSip));
  const Result& r = out.result;

  // Only the six tracking sensors, in manifest order; the four validation sensors are not used.
  std::vector<std::string> tracking;
  for (const CaptureSensor& s : capture.persons[0].sensors) {
    if (s.role == SensorRole::kTracking) tracking.push_back(s.name);
  }
  ASSERT_EQ(tracking.size(), 6u);
  EXPECT_EQ(out.sensors, tracking);
  EXPECT_EQ(r.sensor_names[0], tracking);
  ASSERT_EQ(out.calibration.sensors.size(), 6u);
  ExpectCalibrationRecovered(out, ref);

  // Layout: no video → N = M, frames 0..M−1 on the reference's 60 Hz clock (t0 = 0).
  ASSERT_EQ(r.num_frames_60Hz(), ref.num_frames_60Hz());
  ASSERT_EQ(r.num_frames(), r.num_frames_60Hz());
  EXPECT_DOUBLE_EQ(out.first_frame_time_s, 0.0);
  for (int f = 0; f < r.num_frames(); ++f) ASSERT_EQ(r.img_frame_ids[f], f);
  EXPECT_EQ(r.poses[0], r.poses_60Hz[0]);
  EXPECT_TRUE(r.poses_60Hz[0].allFinite());
  EXPECT_TRUE(r.joint_positions[0].allFinite());
  EXPECT_EQ(r.trans_60Hz[0].row(0).norm(), 0.0);  // SIP holds frame 0's translation at 0
  for (bool v : r.campose_valid[0]) EXPECT_FALSE(v);  // no camera yet
  for (bool v : r.frame_valid[0]) EXPECT_TRUE(v);     // clean: nothing masked
  EXPECT_EQ(out.masked_samples, 0);

  // The solver summary is in the result: SOP then SIP phases, final ≤ initial cost.
  auto stat = [&](const std::string& name) {
    for (size_t i = 0; i < r.residual_names.size(); ++i) {
      if (r.residual_names[i] == name) return r.residual_stats(0, i);
    }
    ADD_FAILURE() << "no residual stat " << name;
    return std::nan("");
  };
  EXPECT_GE(stat("sop_iterations"), 1);
  EXPECT_GE(stat("sip_iterations"), 1);
  EXPECT_LE(stat("sip_final_cost"), stat("sip_initial_cost"));
  EXPECT_LE(stat("sop_final_cost"), stat("sop_initial_cost"));
  EXPECT_GE(stat("solve_total_s"), stat("sip_total_s"));
  EXPECT_GE(stat("sip_total_s"), stat("sip_linear_solver_s"));
  EXPECT_EQ(stat("orientation_rms_deg"), out.residuals.orientation_rms_deg);
  // Exact measurements: the sensor bones follow them up to what the prior (weight 1 against
  // σ = 3° orientation terms) pulls away: well under one σ on average.
  EXPECT_LT(out.residuals.orientation_rms_deg, 3.0);
  EXPECT_LT(out.residuals.acceleration_rms_mps2, 2.0);  // below the 2 m/s² term σ

  // Mean bone angular error at the tracking sensors' bones. Clean data: the orientation RMS
  // above bounds the sensor-bone misfit plus the calibration error (< 1° each, checked above),
  // so the error against the truth is at most about their sum: 3°.
  const double err = MeanBoneErrorDeg(r, ref, capture);
  EXPECT_LT(err, 3.0);
  std::printf("clean: bone error %.3f deg, orientation RMS %.3f deg, acc RMS %.3f m/s2\n", err,
              out.residuals.orientation_rms_deg, out.residuals.acceleration_rms_mps2);

  // The output files' content.
  const nlohmann::json calib = nlohmann::json::parse(FormatCalibrationJson(out.calibration));
  ASSERT_EQ(calib["sensors"].size(), 6u);
  EXPECT_EQ(calib["heading_source"], HeadingSourceName(HeadingSource::kReferenceMotion));
  EXPECT_NEAR(calib["sensors"][0]["heading_deg"].get<double>(),
              out.calibration.sensors[0].heading_rad * kDeg, 1e-9);
  const nlohmann::json summary =
      nlohmann::json::parse(FormatStageSummaryJson(out, ReferenceCalibrated(SipMode::kSip).sip));
  ASSERT_EQ(summary["phases"].size(), 2u);
  EXPECT_EQ(summary["phases"][1]["name"], "sip");
  EXPECT_EQ(summary["num_frames"], r.num_frames_60Hz());
}

TEST(InertialStage, RealisticCaptureWithMaskedSamples) {
  TempDir tmp;
  const Capture capture = WriteCapture(tmp, SynthProfile::kRealistic, 4);
  const Result ref = ReadResult(capture.Resolve(capture.reference));

  // Mask a 0.25 s dropout of the left shin sensor and every 37th sample of the head sensor in
  // the IMU file (on top of the profile's own dropouts).
  const std::string csv = capture.Resolve(capture.persons[0].imu);
  ImuRecording imu = ReadCaptureImu(capture, 0);
  std::vector<bool> masked_frame(ref.num_frames_60Hz(), false);
  for (ImuSensorData& s : imu.sensors) {
    for (int k = 0; k < s.num_samples(); ++k) {
      const bool drop = (s.name == "left_shin" && k >= 180 && k < 195) ||
                        (s.name == "head" && k % 37 == 5);
      if (!drop) continue;
      s.valid[k] = false;
      s.acc_in_sensor[k].setConstant(std::nan(""));
      masked_frame[k] = true;
    }
  }
  ASSERT_NE(imu.Find("left_shin"), nullptr);
  ASSERT_NE(imu.Find("head"), nullptr);
  WriteImuCsv(csv, imu);

  const InertialStageOutput out = RunInertialStage(capture, "person0",
                                                   ReferenceCalibrated(SipMode::kSip));
  const Result& r = out.result;
  ExpectCalibrationRecovered(out, ref);
  EXPECT_GE(out.masked_samples, 15 + 8);
  EXPECT_TRUE(r.poses_60Hz[0].allFinite());
  EXPECT_TRUE(r.trans_60Hz[0].allFinite());
  EXPECT_TRUE(r.joint_positions[0].allFinite());
  for (int k = 0; k < r.num_frames(); ++k) {
    if (masked_frame[k]) {
      EXPECT_FALSE(r.frame_valid[0][k]) << k;
    }
  }
  // Realistic data: ~1° orientation noise, up to a few degrees of heading drift over 5 s
  // (3° stationary std, τ = 30 s), mountings recovered within 1°. The bone error is bounded by
  // noise + drift + calibration ≈ 1 + 1.5 + 1 ≈ 3.5°, plus the prior's pull (clean bound 3°):
  // 5° overall, and the masked frames (bridged by the neighbours and accelerations) stay within
  // the same bound.
  const double err = MeanBoneErrorDeg(r, ref, capture);
  const double err_masked = MeanBoneErrorDeg(r, ref, capture, masked_frame);
  EXPECT_LT(err, 5.0);
  EXPECT_LT(err_masked, 5.0);
  EXPECT_LT(out.residuals.orientation_rms_deg, 4.0);
  std::printf("realistic: bone error %.3f deg (masked frames %.3f), orientation RMS %.3f deg, "
              "acc RMS %.3f m/s2\n",
              err, err_masked, out.residuals.orientation_rms_deg,
              out.residuals.acceleration_rms_mps2);
}

// A video on the capture (its files are never read by this stage): poses at the video frames,
// img_frame_ids the nearest 60 Hz frame, frames outside the IMU recording invalid. SOP mode.
TEST(InertialStage, VideoFramesMapToTheNearestImuFrame) {
  TempDir tmp;
  Capture capture = WriteCapture(tmp, SynthProfile::kClean, 5);
  capture.video_rate_hz = 30.0;
  capture.video_time_offset_s = 0.1;
  CaptureVideo video;
  video.frames = "video/%06d.png";
  video.num_frames = 152;  // 0.1 + 151/30 = 5.13 s: the last frames are past the IMU's 5 s
  capture.video = video;
  const InertialStageOutput out = RunInertialStage(capture, "", ReferenceCalibrated(SipMode::kSop));
  const Result& r = out.result;
  ASSERT_EQ(r.num_frames(), 152);
  const int M = r.num_frames_60Hz();
  for (int f = 0; f < r.num_frames(); ++f) {
    const int64_t expected = std::min<int64_t>(6 + 2 * f, M - 1);
    ASSERT_EQ(r.img_frame_ids[f], expected) << f;
    EXPECT_EQ(r.poses[0].row(f), r.poses_60Hz[0].row(expected));
    const bool inside = capture.VideoFrameTime(f) <= (M - 1) / 60.0 + 0.5 / 60.0;
    EXPECT_EQ(r.frame_valid[0][f], inside) << f;
  }
  EXPECT_FALSE(r.frame_valid[0].back());
  // SOP: one phase, no translation.
  ASSERT_EQ(out.summary.phases.size(), 1u);
  EXPECT_EQ(out.summary.phases[0].name, "sop");
  EXPECT_EQ(r.trans_60Hz[0].norm(), 0.0);
  EXPECT_EQ(std::count(r.residual_names.begin(), r.residual_names.end(), "sip_iterations"), 0);
  // jointPositions are the SMPL joints of the pose at the mapped frame: the root is J_0(β) + 0.
  EXPECT_TRUE(r.joint_positions[0].allFinite());
}

TEST(InertialStage, InputErrors) {
  TempDir tmp;
  const Capture capture = WriteCapture(tmp, SynthProfile::kClean, 6);
  const InertialStageOptions o = ReferenceCalibrated(SipMode::kSop);
  testing::ExpectContains(testing::InputErrorOf([&] { RunInertialStage(capture, "nobody", o); }),
                          {"capture.json", "nobody", "person0"});
  Capture no_ref = capture;
  no_ref.reference.clear();
  testing::ExpectContains(testing::InputErrorOf([&] { RunInertialStage(no_ref, "", o); }),
                          {"capture.json", "no reference"});
  Capture no_tracking = capture;
  for (CaptureSensor& s : no_tracking.persons[0].sensors) s.role = SensorRole::kValidation;
  testing::ExpectContains(testing::InputErrorOf([&] { RunInertialStage(no_tracking, "", o); }),
                          {"person0", "tracking"});
  InertialStageOptions bad = o;
  bad.rate_hz = 0.0;
  EXPECT_THROW(RunInertialStage(capture, "", bad), Error);
}

TEST(InertialStage, CalibrationDeclarations) {
  ImuCalibrationOptions o;
  std::string why;
  ASSERT_TRUE(ParseHeadingSpec("aligned:pelvis@4.5", &o, &why)) << why;
  EXPECT_EQ(o.heading, HeadingSource::kSharedFrameAlignedSensor);
  EXPECT_EQ(o.aligned_sensor, "pelvis");
  EXPECT_DOUBLE_EQ(o.aligned_time_s, 4.5);
  ASSERT_TRUE(ParseHeadingSpec("forward:pelvis:0,0,2", &o, &why)) << why;
  EXPECT_EQ(o.heading, HeadingSource::kSharedFrameForwardAxis);
  EXPECT_EQ(o.forward_sensor, "pelvis");
  EXPECT_EQ(o.forward_axis_in_sensor, Eigen::Vector3d::UnitZ());
  for (const char* bad : {"north", "aligned:pelvis", "aligned:@1", "aligned:x@soon",
                          "forward:pelvis:1,0", "forward:pelvis:0,0,0", "forward:1,0,0",
                          "given:", "compass:pelvis"}) {
    ImuCalibrationOptions b;
    EXPECT_FALSE(ParseHeadingSpec(bad, &b, &why)) << bad;
    EXPECT_NE(why.find(bad), std::string::npos) << why;
  }

  TempDir tmp;
  testing::WriteFileBytes(tmp.File("given.json"),
                          R"({"a": {"heading_deg": 90}, "b": [[1,0,0],[0,0,1],[0,-1,0]]})");
  ASSERT_TRUE(ParseHeadingSpec("given:" + tmp.File("given.json"), &o, &why)) << why;
  EXPECT_EQ(o.heading, HeadingSource::kGiven);
  ASSERT_EQ(o.given_global_from_inertial.size(), 2u);
  EXPECT_LT(AngleDeg(o.given_global_from_inertial["a"], GlobalFromInertialAtHeading(M_PI / 2)),
            1e-9);
  EXPECT_LT(AngleDeg(o.given_global_from_inertial["b"], GlobalFromInertialAtHeading(0.0)), 1e-9);
  testing::WriteFileBytes(tmp.File("bad.json"), R"({"a": [[1,0,0],[0,1,0],[0,0,2]]})");
  EXPECT_FALSE(ParseHeadingSpec("given:" + tmp.File("bad.json"), &o, &why));
  testing::ExpectContains(why, {"bad.json", "a", "rotation"});
  // A calibration.json written by the stage reads back as given headings.
  ImuCalibration c;
  SensorCalibration s;
  s.name = "pelvis";
  s.global_from_inertial = GlobalFromInertialAtHeading(0.3);
  s.heading_rad = 0.3;
  c.sensors.push_back(s);
  testing::WriteFileBytes(tmp.File("calibration.json"), FormatCalibrationJson(c));
  const auto given = ReadGivenGlobalFromInertial(tmp.File("calibration.json"));
  ASSERT_EQ(given.count("pelvis"), 1u);
  EXPECT_LT(AngleDeg(given.at("pelvis"), s.global_from_inertial), 1e-9);

  ASSERT_TRUE(ParseCalibrationPose("apose", &o, &why));
  EXPECT_EQ(o.pose, ReferencePoseKind::kAPose);
  std::vector<double> pose(72, 0.0);
  pose[3 * 4] = 0.2;
  WriteNpy(tmp.File("pose.npy"), NpyArray::FromDouble(pose, {72}));
  ASSERT_TRUE(ParseCalibrationPose(tmp.File("pose.npy"), &o, &why)) << why;
  EXPECT_EQ(o.pose, ReferencePoseKind::kGiven);
  EXPECT_DOUBLE_EQ(o.reference_pose[12], 0.2);
  WriteNpy(tmp.File("short.npy"), NpyArray::FromDouble({0.0, 1.0}, {2}));
  EXPECT_FALSE(ParseCalibrationPose(tmp.File("short.npy"), &o, &why));
  testing::ExpectContains(why, {"short.npy", "72"});
  EXPECT_FALSE(ParseCalibrationPose("standing", &o, &why));
  testing::ExpectContains(why, {"standing", "tpose"});
}

}  // namespace
}  // namespace vipcap
