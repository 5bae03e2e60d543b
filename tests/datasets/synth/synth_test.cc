// The capture generator: options, randomness, building blocks, and the exact consistency of a
// clean capture with its reference, checked through the files and their documented relations.
#include "datasets/synth/synth.h"

#include <gtest/gtest.h>

#include <cmath>
#include <set>

#include "body/builtin_model.h"
#include "body/lbs.h"
#include "core/rotation.h"
#include "datasets/mocap/amass.h"
#include "datasets/mocap/builtin_motions.h"
#include "datasets/formats/capture.h"
#include "datasets/formats/result.h"
#include "datasets/synth/synth_test_util.h"
#include "test_util.h"

namespace vipcap {
namespace {

using testing::ReferenceGlobalFromBone;
using testing::ReferenceVertex;
using testing::RotYForTest;
using testing::SmallSynthOptions;
using testing::TempDir;

// ---- Options and randomness -----------------------------------------------------------------

TEST(SynthOptionsTest, ProfilesAndChecks) {
  SynthProfile p;
  ASSERT_TRUE(ParseSynthProfile("harsh", &p));
  EXPECT_EQ(p, SynthProfile::kHarsh);
  EXPECT_FALSE(ParseSynthProfile("noisy", &p));
  const NoiseProfile clean = MakeNoiseProfile(SynthProfile::kClean);
  EXPECT_EQ(clean.name, "clean");
  EXPECT_EQ(clean.orientation_noise_deg, 0.0);
  EXPECT_EQ(clean.sensor_offset_deg, 0.0);
  EXPECT_EQ(clean.acc_noise_mps2 + clean.acc_bias_mps2 + clean.dropout_rate_hz, 0.0);
  EXPECT_EQ(clean.confidence_min, 1.0);
  EXPECT_FALSE(clean.occlusion);
  EXPECT_TRUE(clean.random_inertial_heading);  // calibration must still find the heading
  const NoiseProfile real = MakeNoiseProfile(SynthProfile::kRealistic);
  const NoiseProfile harsh = MakeNoiseProfile(SynthProfile::kHarsh);
  EXPECT_TRUE(real.Check());
  EXPECT_TRUE(harsh.Check());
  EXPECT_GT(harsh.orientation_noise_deg, 2.0 * real.orientation_noise_deg);
  EXPECT_GT(harsh.heading_drift_deg, 2.0 * real.heading_drift_deg);
  EXPECT_GT(harsh.heading_jump_rate_hz, 0.0);
  EXPECT_EQ(real.heading_jump_rate_hz, 0.0);

  SynthOptions o;
  EXPECT_TRUE(o.Check());
  std::string problem;
  o.people = 0;
  EXPECT_FALSE(o.Check(&problem));
  EXPECT_NE(problem.find("people"), std::string::npos) << problem;
  o = SynthOptions();
  o.video = false;
  o.bystanders = 1;
  EXPECT_FALSE(o.Check(&problem));
  EXPECT_NE(problem.find("bystanders"), std::string::npos) << problem;
  o = SynthOptions();
  o.noise.missed_joint_prob = 1.5;
  EXPECT_FALSE(o.Check(&problem));
  EXPECT_NE(problem.find("noise.missed_joint_prob"), std::string::npos) << problem;
  o = SynthOptions();
  o.noise.dropout_mean_samples = 0.5;
  EXPECT_FALSE(o.Check(&problem));
}

TEST(SynthRandomTest, DeterministicAndDistributed) {
  SynthRandom a(7), b(7), c(8);
  std::vector<double> xa, xb, xc;
  for (int i = 0; i < 10; ++i) {
    xa.push_back(a.Normal());
    xb.push_back(b.Normal());
    xc.push_back(c.Normal());
  }
  EXPECT_EQ(xa, xb);
  EXPECT_NE(xa, xc);
  // Moments over many draws: mean 0 ± 4σ/√n, variance 1 ± 5 %.
  SynthRandom r(123);
  const int n = 200000;
  double sum = 0.0, sum2 = 0.0, usum = 0.0;
  double umin = 1.0, umax = 0.0;
  for (int i = 0; i < n; ++i) {
    const double x = r.Normal();
    sum += x;
    sum2 += x * x;
    const double u = r.Uniform();
    usum += u;
    umin = std::min(umin, u);
    umax = std::max(umax, u);
  }
  EXPECT_NEAR(sum / n, 0.0, 4.0 / std::sqrt(n));
  EXPECT_NEAR(sum2 / n, 1.0, 0.05);
  EXPECT_NEAR(usum / n, 0.5, 4.0 * 0.29 / std::sqrt(n));
  EXPECT_GE(umin, 0.0);
  EXPECT_LT(umax, 1.0);
  // Unit vectors are unit and centred.
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (int i = 0; i < 20000; ++i) {
    const Eigen::Vector3d v = r.UnitVector();
    EXPECT_NEAR(v.norm(), 1.0, 1e-12);
    mean += v / 20000.0;
  }
  EXPECT_LT(mean.norm(), 0.03);
  // Sub-seeds differ per component and index.
  std::set<uint64_t> seeds;
  for (uint64_t comp = 0; comp < 20; ++comp) {
    for (uint64_t idx = 0; idx < 50; ++idx) seeds.insert(SynthSubSeed(1, comp, idx));
  }
  EXPECT_EQ(seeds.size(), 1000u);
  // Shuffle is a permutation.
  std::vector<int> items = {0, 1, 2, 3, 4, 5, 6, 7};
  r.Shuffle(&items);
  std::vector<int> sorted = items;
  std::sort(sorted.begin(), sorted.end());
  EXPECT_EQ(sorted, (std::vector<int>{0, 1, 2, 3, 4, 5, 6, 7}));
}

// ---- Building blocks ----------------------------------------------------------------------

TEST(SynthLayoutTest, SitesFollowTheirBones) {
  const BodyModel& model = BuiltinBodyModel();
  const std::vector<SynthSensorSpec> six = SynthSensorLayout(false);
  const std::vector<SynthSensorSpec> ten = SynthSensorLayout(true);
  ASSERT_EQ(six.size(), 6u);
  ASSERT_EQ(ten.size(), 10u);
  for (size_t s = 0; s < ten.size(); ++s) {
    if (s < 6) {
      EXPECT_EQ(ten[s].name, six[s].name);  // the validation sensors are appended
      EXPECT_EQ(ten[s].role, SensorRole::kTracking);
    } else {
      EXPECT_EQ(ten[s].role, SensorRole::kValidation);
    }
    // The documented bone is the joint that skins the site vertex most.
    const int v = model.Landmark(ten[s].site);
    int best = -1;
    double w = 0.0;
    for (const SkinInfluence& inf : model.influences(v)) {
      if (inf.weight > w) {
        w = inf.weight;
        best = inf.joint;
      }
    }
    EXPECT_EQ(best, ten[s].bone) << ten[s].name;
  }
}

TEST(SynthKeypointsTest, VertexKeypointsWhereOpenPosePutsThem) {
  const BodyModel& model = BuiltinBodyModel();
  const std::vector<KeypointSource> src = SynthKeypointSources(model, KeypointFormat::kBody25);
  ASSERT_EQ(src.size(), 25u);
  const std::vector<std::string>& names = KeypointNames(KeypointFormat::kBody25);
  const RowMatrixX3d& T = model.data().v_template;
  const RowMatrixX3d& J = model.joint_template();
  auto at = [&](const std::string& name) -> Eigen::Vector3d {
    for (int k = 0; k < 25; ++k) {
      if (names[k] == name) {
        EXPECT_LT(src[k].joint, 0) << name << " should come from a vertex";
        return T.row(src[k].vertex).transpose();
      }
    }
    ADD_FAILURE() << name;
    return Eigen::Vector3d::Zero();
  };
  for (int k = 0; k < 25; ++k) {
    EXPECT_EQ(src[k].joint >= 0, KeypointToSmplJoint(KeypointFormat::kBody25, k) >= 0) << names[k];
  }
  const Eigen::Vector3d head = J.row(kHead).transpose();
  const Eigen::Vector3d nose = at("Nose"), leye = at("LEye"), reye = at("REye");
  const Eigen::Vector3d lear = at("LEar"), rear = at("REar");
  // Face in front (+z), eyes above the nose and left of right (the body's left is +x), ears
  // lateral and behind the eyes.
  EXPECT_GT(nose.z(), head.z() + 0.05);
  EXPECT_NEAR(nose.x(), 0.0, 0.02);
  EXPECT_GT(leye.y(), nose.y());
  EXPECT_GT(leye.x(), 0.01);
  EXPECT_LT(reye.x(), -0.01);
  EXPECT_GT(lear.x(), leye.x() + 0.02);
  EXPECT_LT(rear.x(), reye.x() - 0.02);
  EXPECT_LT(lear.z(), leye.z() - 0.03);
  // Heels behind the ankles, small toes in front of them, all near the sole.
  const Eigen::Vector3d lheel = at("LHeel"), ltoe = at("LSmallToe"), rheel = at("RHeel");
  EXPECT_LT(lheel.z(), J(kLeftAnkle, 2) - 0.03);
  EXPECT_GT(ltoe.z(), J(kLeftAnkle, 2) + 0.08);
  EXPECT_GT(ltoe.x(), 0.0);
  EXPECT_LT(rheel.x(), 0.0);
  EXPECT_LT(lheel.y(), J(kLeftAnkle, 1));
  // COCO-18 picks the same sources.
  const std::vector<KeypointSource> coco = SynthKeypointSources(model, KeypointFormat::kCoco18);
  ASSERT_EQ(coco.size(), 18u);
  for (int c = 0; c < 18; ++c) {
    EXPECT_EQ(coco[c].joint, src[Body25FromCoco18()[c]].joint);
    EXPECT_EQ(coco[c].vertex, src[Body25FromCoco18()[c]].vertex);
  }
}

TEST(SynthMotionTest, SampleMotionIsExactOnSamplesAndInterpolatesBetween) {
  Motion m = MakeBuiltinMotion("walk", 60.0, 1.0);
  double pose[72];
  Eigen::Vector3d trans;
  SampleMotion(m, 0.1 + 4.0 / 30.0, pose, &trans);  // 14 samples at 60 Hz, up to rounding
  for (int c = 0; c < 72; ++c) EXPECT_EQ(pose[c], m.poses(14, c));
  EXPECT_EQ(trans, Eigen::Vector3d(m.trans.row(14).transpose()));
  SampleMotion(m, 14.5 / 60.0, pose, &trans);
  EXPECT_LT((trans - 0.5 * (m.trans.row(14) + m.trans.row(15)).transpose()).norm(), 1e-12);
  // Between two samples the pelvis rotation lies between theirs (slerp midpoint).
  const Eigen::Matrix3d r = ExpSO3(Eigen::Vector3d(pose[0], pose[1], pose[2]));
  const Eigen::Matrix3d r0 = ExpSO3(Eigen::Vector3d(m.poses.block<1, 3>(14, 0).transpose()));
  const Eigen::Matrix3d r1 = ExpSO3(Eigen::Vector3d(m.poses.block<1, 3>(15, 0).transpose()));
  const double a0 = LogSO3(Eigen::Matrix3d(r0.transpose() * r)).norm();
  const double a1 = LogSO3(Eigen::Matrix3d(r.transpose() * r1)).norm();
  EXPECT_NEAR(a0, a1, 1e-9);
}

TEST(SynthMotionTest, BadMotionSpecsAreInputErrors) {
  SynthOptions o = SmallSynthOptions(SynthProfile::kClean, 1.0, false);
  o.motion = "builtin:moonwalk";
  try {
    SynthesizeCapture(o);
    FAIL() << "expected an InputError";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("builtin:walk"), std::string::npos) << e.what();
  }
  o.motion = "/no/such/file.npz";
  EXPECT_THROW(SynthesizeCapture(o), InputError);
  o.motion = "walk.txt";
  EXPECT_THROW(SynthesizeCapture(o), InputError);
}

// ---- Clean profile: exact consistency through the files --------------------------------------

class CleanCaptureTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new TempDir();
    SynthOptions o = SmallSynthOptions(SynthProfile::kClean, 3.0, false);
    o.people = 2;
    o.seed = 11;
    WriteSynthCapture(SynthesizeCapture(o), dir_->File("cap"));
    capture_ = new Capture(ReadCapture(dir_->File("cap")));
    ref_ = new Result(ReadResult(capture_->Resolve(capture_->reference)));
  }
  static void TearDownTestSuite() {
    delete ref_;
    delete capture_;
    delete dir_;
  }
  static TempDir* dir_;
  static Capture* capture_;
  static Result* ref_;
};
TempDir* CleanCaptureTest::dir_ = nullptr;
Capture* CleanCaptureTest::capture_ = nullptr;
Result* CleanCaptureTest::ref_ = nullptr;

// Index of `name` in the reference's sensor list of person p.
int RefSensor(const Result& ref, int p, const std::string& name) {
  for (size_t s = 0; s < ref.sensor_names[p].size(); ++s) {
    if (ref.sensor_names[p][s] == name) return static_cast<int>(s);
  }
  ADD_FAILURE() << "sensor " << name << " not in the reference";
  return -1;
}

TEST_F(CleanCaptureTest, LayoutAndClock) {
  ASSERT_EQ(capture_->persons.size(), 2u);
  EXPECT_FALSE(capture_->video.has_value());
  const int M = ref_->num_frames_60Hz();
  EXPECT_EQ(M, 181);  // 3 s at 60 Hz, both ends included
  for (int p = 0; p < 2; ++p) {
    const ImuRecording imu = ReadCaptureImu(*capture_, p);
    ASSERT_EQ(imu.num_sensors(), 10);
    EXPECT_EQ(imu.num_invalid(), 0);
    for (const ImuSensorData& s : imu.sensors) {
      ASSERT_EQ(s.num_samples(), M);
      EXPECT_TRUE(s.has_gyro);
      for (int k = 0; k < M; ++k) EXPECT_EQ(s.time_s[k], k / 60.0);
    }
    // Clean: identity mounting, but a random heading of each inertial frame (z_I → y_G).
    std::set<double> headings;
    for (size_t s = 0; s < ref_->sensor_names[p].size(); ++s) {
      EXPECT_TRUE(ref_->bone_from_sensor[p][s].isIdentity(0.0));
      const Eigen::Matrix3d& g = ref_->global_from_inertial[p][s];
      EXPECT_LT((g * Eigen::Vector3d::UnitZ() - Eigen::Vector3d::UnitY()).norm(), 1e-12);
      headings.insert(std::atan2(g(0, 0), g(2, 0)));
      EXPECT_EQ(ref_->heading_drift[p].row(s).cwiseAbs().maxCoeff(), 0.0);
    }
    EXPECT_EQ(headings.size(), ref_->sensor_names[p].size());
  }
  // Wearers stand apart and on the floor.
  const Eigen::Vector3d a = ref_->joint_positions[0].block<1, 3>(0, 0).transpose();
  const Eigen::Vector3d b = ref_->joint_positions[1].block<1, 3>(0, 0).transpose();
  EXPECT_GT((a - b).norm(), 0.9);
}

// (a) global_from_inertial · inertial_from_sensor(t) · sensor_from_bone = world_from_bone(t).
TEST_F(CleanCaptureTest, OrientationEqualsReferenceBoneOrientation) {
  double worst = 0.0;
  for (int p = 0; p < 2; ++p) {
    const ImuRecording imu = ReadCaptureImu(*capture_, p);
    for (size_t s = 0; s < imu.sensors.size(); ++s) {
      const CaptureSensor& cs = capture_->persons[p].sensors[s];
      const int r = RefSensor(*ref_, p, cs.name);
      const Eigen::Matrix3d& G = ref_->global_from_inertial[p][r];
      const Eigen::Matrix3d& B = ref_->bone_from_sensor[p][r];
      for (int k = 0; k < imu.sensors[s].num_samples(); ++k) {
        const Eigen::Matrix3d predicted = RotYForTest(ref_->heading_drift[p](r, k)) * G *
                                          imu.sensors[s].inertial_from_sensor[k].toRotationMatrix() *
                                          B.transpose();
        const Eigen::Matrix3d truth = ReferenceGlobalFromBone(*ref_, p, cs.bone_joint, k);
        worst = std::max(worst, (predicted - truth).cwiseAbs().maxCoeff());
      }
    }
  }
  EXPECT_LT(worst, 1e-9);
}

// (b) global_from_sensor · acc_in_sensor + g = second difference of the site vertex.
TEST_F(CleanCaptureTest, AccelerationEqualsSecondDifferenceOfTheSite) {
  const BodyModel& model = BuiltinBodyModel();
  const Eigen::Vector3d g(0.0, -kSynthGravity, 0.0);
  double worst = 0.0, largest = 0.0;
  for (int p = 0; p < 2; ++p) {
    const ImuRecording imu = ReadCaptureImu(*capture_, p);
    for (size_t s = 0; s < imu.sensors.size(); ++s) {
      const CaptureSensor& cs = capture_->persons[p].sensors[s];
      const int r = RefSensor(*ref_, p, cs.name);
      const int v = model.Landmark(cs.site);
      const int M = imu.sensors[s].num_samples();
      std::vector<Eigen::Vector3d> site(M);
      for (int k = 0; k < M; ++k) site[k] = ReferenceVertex(*ref_, p, v, k);
      for (int k = 0; k < M; ++k) {
        const int c = std::clamp(k, 1, M - 2);  // the ends repeat their neighbour's value
        const Eigen::Vector3d fd = (site[c + 1] - 2.0 * site[c] + site[c - 1]) * 3600.0;
        const Eigen::Matrix3d global_from_sensor =
            RotYForTest(ref_->heading_drift[p](r, k)) * ref_->global_from_inertial[p][r] *
            imu.sensors[s].inertial_from_sensor[k].toRotationMatrix();
        const Eigen::Vector3d acc = global_from_sensor * imu.sensors[s].acc_in_sensor[k] + g;
        worst = std::max(worst, (acc - fd).cwiseAbs().maxCoeff());
        largest = std::max(largest, fd.norm());
      }
    }
  }
  EXPECT_LT(worst, 1e-9);
  EXPECT_GT(largest, 2.0);  // the sites really accelerate (a walk), so the check is not vacuous
}

// (c) Integrating the synthetic IMU reproduces the site trajectory. Central second differences
// and leapfrog (Störmer–Verlet) integration are exact inverses: from p_0 and the initial
// half-step velocity v_½ = (p_1 − p_0)/dt, v_{k+½} = v_{k−½} + a_k dt, p_{k+1} = p_k + v_{k+½} dt
// gives p_k up to rounding, which grows like k² · eps · |a| dt² ≲ 1e-9 m over 180 steps.
TEST_F(CleanCaptureTest, IntegratingTheImuReproducesTheMotion) {
  const BodyModel& model = BuiltinBodyModel();
  const Eigen::Vector3d g(0.0, -kSynthGravity, 0.0);
  const double dt = 1.0 / 60.0;
  double worst = 0.0, travelled = 0.0;
  for (int p = 0; p < 2; ++p) {
    const ImuRecording imu = ReadCaptureImu(*capture_, p);
    for (size_t s = 0; s < imu.sensors.size(); ++s) {
      const CaptureSensor& cs = capture_->persons[p].sensors[s];
      const int r = RefSensor(*ref_, p, cs.name);
      const int v = model.Landmark(cs.site);
      const ImuSensorData& data = imu.sensors[s];
      const int M = data.num_samples();
      Eigen::Vector3d pos = ReferenceVertex(*ref_, p, v, 0);
      Eigen::Vector3d vel = (ReferenceVertex(*ref_, p, v, 1) - pos) / dt;
      pos += vel * dt;  // p_1
      for (int k = 1; k + 1 < M; ++k) {
        const Eigen::Vector3d acc =
            RotYForTest(ref_->heading_drift[p](r, k)) * ref_->global_from_inertial[p][r] *
                data.inertial_from_sensor[k].toRotationMatrix() * data.acc_in_sensor[k] +
            g;
        vel += acc * dt;
        pos += vel * dt;
        const Eigen::Vector3d truth = ReferenceVertex(*ref_, p, v, k + 1);
        worst = std::max(worst, (pos - truth).norm());
      }
      travelled = std::max(travelled, (pos - ReferenceVertex(*ref_, p, v, 0)).norm());
    }
  }
  EXPECT_LT(worst, 1e-9);
  EXPECT_GT(travelled, 1.5);  // 3 s of walking
}

// Gyro: the body-frame rate of the sensor, consistent with consecutive orientations.
TEST_F(CleanCaptureTest, GyroMatchesOrientationIncrements) {
  double worst = 0.0;
  const ImuRecording imu = ReadCaptureImu(*capture_, 0);
  for (const ImuSensorData& s : imu.sensors) {
    for (int k = 1; k + 1 < s.num_samples(); ++k) {
      const Eigen::Matrix3d r0 = s.inertial_from_sensor[k - 1].toRotationMatrix();
      const Eigen::Matrix3d r1 = s.inertial_from_sensor[k].toRotationMatrix();
      const Eigen::Matrix3d r2 = s.inertial_from_sensor[k + 1].toRotationMatrix();
      const Eigen::Vector3d w =
          30.0 * (LogSO3(Eigen::Matrix3d(r0.transpose() * r1)) + LogSO3(Eigen::Matrix3d(r1.transpose() * r2)));
      worst = std::max(worst, (w - s.gyro_in_sensor[k]).cwiseAbs().maxCoeff());
    }
  }
  EXPECT_LT(worst, 1e-9);
}

// (d) Clean detections and poses2d are the exact projections of the reference.
TEST(SynthCleanVideoTest, DetectionsAreExactProjections) {
  const BodyModel& model = BuiltinBodyModel();
  SynthOptions o = SmallSynthOptions(SynthProfile::kClean, 1.5, true);
  o.people = 2;
  o.seed = 5;
  const SynthCapture cap = SynthesizeCapture(o);
  const Result& ref = cap.reference;
  const int N = cap.num_video_frames();
  ASSERT_EQ(N, 43);  // (1.5 − 0.1) s × 30 Hz + 1
  ASSERT_EQ(ref.num_frames(), N);
  const std::vector<KeypointSource> src = SynthKeypointSources(model, KeypointFormat::kBody25);
  const Eigen::Matrix3d& K = ref.cam_intrinsics;
  EXPECT_EQ(K(0, 0), 150.0);
  EXPECT_EQ(K(0, 2), 79.5);
  int matched = 0, pelvis_in_view = 0;
  for (int f = 0; f < N; ++f) {
    // The 3DPW relations of the reference.
    EXPECT_EQ(ref.img_frame_ids[f], 6 + 2 * f);
    for (int p = 0; p < 2; ++p) {
      EXPECT_EQ(ref.poses[p].row(f), ref.poses_60Hz[p].row(ref.img_frame_ids[f]));
    }
    const Eigen::Matrix3d R = ref.cam_poses[f].topLeftCorner<3, 3>();
    const Eigen::Vector3d t = ref.cam_poses[f].topRightCorner<3, 1>();
    EXPECT_LT((R * R.transpose() - Eigen::Matrix3d::Identity()).norm(), 1e-12);
    std::vector<KeypointMatrix> expected(2);
    for (int p = 0; p < 2; ++p) {
      expected[p] = KeypointMatrix::Zero(25, 3);
      const Eigen::VectorXd betas = ref.betas.row(p).transpose();
      for (int k = 0; k < 25; ++k) {
        Eigen::Vector3d x;
        if (src[k].joint >= 0) {
          x = ref.joint_positions[p].block<1, 3>(f, 3 * src[k].joint).transpose();
        } else {
          const Eigen::Vector3d trans = ref.trans[p].row(f).transpose();
          x = SkinVertex(model, src[k].vertex, ref.poses[p].row(f).data(), betas.data(), 10,
                         trans.data());
        }
        const Eigen::Vector3d xc = R * x + t;
        const Eigen::Vector3d uvw = K * xc;
        const double u = uvw.x() / uvw.z(), v = uvw.y() / uvw.z();
        if (xc.z() > 0.05 && u >= 0 && u <= 159 && v >= 0 && v <= 119) expected[p].row(k) << u, v, 1.0;
        if (k == 8 && expected[p](k, 2) > 0) ++pelvis_in_view;
      }
      // poses2d = the COCO-18 rows of the same projections.
      const KeypointMatrix coco = Body25ToCoco18(expected[p]);
      for (int c = 0; c < 18; ++c) {
        for (int r = 0; r < 3; ++r) EXPECT_NEAR(ref.poses2d[p][f](r, c), coco(c, r), 1e-9);
      }
    }
    // Detections: the wearers (no bystanders), in any order, every in-view keypoint exact.
    for (const PersonKeypoints& person : cap.detections[f].people) {
      EXPECT_EQ(person.person_id, -1);
      int which = -1;
      for (int p = 0; p < 2; ++p) {
        if ((person.keypoints - expected[p]).cwiseAbs().maxCoeff() < 1e-9) which = p;
      }
      EXPECT_GE(which, 0) << "frame " << f << ": a detection matches no wearer";
      ++matched;
    }
  }
  EXPECT_GT(matched, 2 * N * 9 / 10);
  EXPECT_GT(pelvis_in_view, 2 * N * 9 / 10);  // the camera keeps the wearers in view
}

}  // namespace
}  // namespace vipcap

namespace vipcap {
namespace {

// Another IMU rate: the 60 Hz reference is resampled from the IMU-rate motion; at 120 Hz every
// second IMU sample coincides with a 60 Hz sample and the documented relation holds there.
TEST(SynthRatesTest, ImuRateOtherThan60Hz) {
  SynthOptions o = testing::SmallSynthOptions(SynthProfile::kClean, 1.0, false);
  o.imu_rate_hz = 120.0;
  const SynthCapture cap = SynthesizeCapture(o);
  const Result& ref = cap.reference;
  ASSERT_EQ(cap.persons[0].imu.sensors[0].num_samples(), 121);
  ASSERT_EQ(ref.num_frames_60Hz(), 61);
  ASSERT_EQ(ref.heading_drift[0].cols(), 61);
  double worst = 0.0;
  for (size_t s = 0; s < cap.persons[0].sensors.size(); ++s) {
    const SynthSensor& sensor = cap.persons[0].sensors[s];
    for (int m = 0; m < 61; ++m) {
      const Eigen::Matrix3d predicted =
          ref.global_from_inertial[0][s] *
          cap.persons[0].imu.sensors[s].inertial_from_sensor[2 * m].toRotationMatrix() *
          ref.bone_from_sensor[0][s].transpose();
      worst = std::max(worst, (predicted - testing::ReferenceGlobalFromBone(ref, 0, sensor.spec.bone, m))
                                  .cwiseAbs()
                                  .maxCoeff());
    }
  }
  EXPECT_LT(worst, 1e-9);
}

TEST(SynthRatesTest, Coco18DetectionsAndOtherVideoRate) {
  SynthOptions o = testing::SmallSynthOptions(SynthProfile::kRealistic, 1.0, true);
  o.keypoint_format = KeypointFormat::kCoco18;
  o.video_rate_hz = 25.0;
  o.video_time_offset_s = 0.0;
  const SynthCapture cap = SynthesizeCapture(o);
  ASSERT_EQ(cap.num_video_frames(), 26);
  EXPECT_EQ(cap.manifest.detections->format, KeypointFormat::kCoco18);
  int people = 0;
  for (const FrameDetections& f : cap.detections) {
    for (const PersonKeypoints& p : f.people) {
      EXPECT_EQ(p.keypoints.rows(), 18);
      ++people;
    }
  }
  EXPECT_GT(people, 20);
  // Video frames between 60 Hz samples: img_frame_ids is the nearest sample.
  for (int f = 0; f < 26; ++f) {
    EXPECT_EQ(cap.reference.img_frame_ids[f], std::llround(f / 25.0 * 60.0));
  }
}

}  // namespace
}  // namespace vipcap
