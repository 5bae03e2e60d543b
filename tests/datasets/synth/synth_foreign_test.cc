// The foreign generator model (NoiseProfile's sensor_site_offset_*, keypoint_offset_*,
// per_keypoint_noise; the "foreign" profile): each option does what it says, and all of them are
// off in the other profiles and the defaults.
#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "body/builtin_model.h"
#include "body/lbs.h"
#include "datasets/formats/openpose.h"
#include "datasets/synth/synth.h"
#include "datasets/synth/synth_test_util.h"

namespace vipcap {
namespace {

using testing::SmallSynthOptions;

constexpr int kNeck25 = 1, kRHip25 = 9, kLHip25 = 12;

bool ForeignOff(const NoiseProfile& n) {
  return n.sensor_site_offset_min_m == 0.0 && n.sensor_site_offset_max_m == 0.0 &&
         n.keypoint_offset_scale == 0.0 && n.keypoint_offset_jitter_m == 0.0 && !n.per_keypoint_noise;
}

TEST(SynthForeignTest, ProfileValuesAndDefaultsOff) {
  for (SynthProfile p : {SynthProfile::kClean, SynthProfile::kRealistic, SynthProfile::kHarsh}) {
    EXPECT_TRUE(ForeignOff(MakeNoiseProfile(p))) << SynthProfileName(p);
  }
  EXPECT_TRUE(ForeignOff(SynthOptions().noise));
  EXPECT_TRUE(ForeignOff(NoiseProfile()));
  SynthProfile p;
  ASSERT_TRUE(ParseSynthProfile("foreign", &p));
  EXPECT_EQ(p, SynthProfile::kForeign);
  const NoiseProfile f = MakeNoiseProfile(SynthProfile::kForeign);
  const NoiseProfile real = MakeNoiseProfile(SynthProfile::kRealistic);
  EXPECT_EQ(f.name, "foreign");
  EXPECT_TRUE(f.Check());
  EXPECT_EQ(f.sensor_site_offset_min_m, 0.03);
  EXPECT_EQ(f.sensor_site_offset_max_m, 0.06);
  EXPECT_GT(f.sensor_offset_deg, 3.0 * real.sensor_offset_deg);  // straps rotated more
  EXPECT_EQ(f.keypoint_offset_scale, 1.0);
  EXPECT_GT(f.keypoint_offset_jitter_m, 0.0);
  EXPECT_TRUE(f.per_keypoint_noise);
  EXPECT_TRUE(f.random_inertial_heading);  // a heading per sensor, found by the calibration
  EXPECT_EQ(f.keypoint_noise_px, real.keypoint_noise_px);  // otherwise the realistic noise
  EXPECT_EQ(f.acc_noise_mps2, real.acc_noise_mps2);
  NoiseProfile bad = f;
  bad.sensor_site_offset_min_m = 0.07;  // > max
  EXPECT_FALSE(bad.Check());
}

// The offset table: hips lower by 5 cm and wider by 2.5 cm (outward = away from the pelvis in x),
// neck up and forward, shoulders outward, ankles lower.
TEST(SynthForeignTest, KeypointOffsetTable) {
  const RowMatrixX3d rest = BuiltinDesignJoints();
  const double left_x = rest(kLeftHip, 0) - rest(kPelvis, 0);
  ASSERT_GT(left_x, 0.0);  // SMPL: the body's left is +x
  EXPECT_EQ(SynthKeypointOffset(kLHip25), Eigen::Vector3d(0.025, -0.05, 0.0));
  EXPECT_EQ(SynthKeypointOffset(kRHip25), Eigen::Vector3d(-0.025, -0.05, 0.0));
  EXPECT_GT(SynthKeypointOffset(kNeck25).y(), 0.0);
  EXPECT_GT(SynthKeypointOffset(kNeck25).z(), 0.0);
  EXPECT_GT(SynthKeypointOffset(5).x(), 0.0);   // LShoulder
  EXPECT_LT(SynthKeypointOffset(2).x(), 0.0);   // RShoulder
  EXPECT_LT(SynthKeypointOffset(14).y(), 0.0);  // LAnkle
  EXPECT_EQ(SynthKeypointOffset(4), Eigen::Vector3d::Zero());  // RWrist
  EXPECT_EQ(SynthKeypointNoiseFactor(kLHip25), 1.8);
  EXPECT_EQ(SynthKeypointNoiseFactor(kNeck25), 1.0);
}

// Sites: each sensor moved to a vertex 3–6 cm from its landmark on the rest template (not the
// landmark), on the landmark's dominant joint; capture.json still declares the landmark; the
// reported orientations do not depend on the site (bit-identical), the accelerations do.
TEST(SynthForeignTest, SiteOffsetsWithinTheStatedDistance) {
  const BodyModel& model = BuiltinBodyModel();
  SynthOptions base = SmallSynthOptions(SynthProfile::kClean, 1.0, /*video=*/false);
  const SynthCapture plain = SynthesizeCapture(base);
  for (const SynthSensor& s : plain.persons[0].sensors) {
    EXPECT_EQ(s.site_vertex, model.Landmark(s.spec.site)) << s.spec.name;  // default: the landmark
  }
  for (uint64_t seed : {1, 2, 3}) {
    SynthOptions o = base;
    o.seed = seed;
    o.noise.sensor_site_offset_min_m = 0.03;
    o.noise.sensor_site_offset_max_m = 0.06;
    const SynthCapture moved = SynthesizeCapture(o);
    const SynthCapture same_seed_plain = [&] {
      SynthOptions q = base;
      q.seed = seed;
      return SynthesizeCapture(q);
    }();
    const std::vector<SynthSensor>& sensors = moved.persons[0].sensors;
    ASSERT_EQ(sensors.size(), 10u);
    for (size_t i = 0; i < sensors.size(); ++i) {
      const SynthSensor& s = sensors[i];
      SCOPED_TRACE(s.spec.name + " seed " + std::to_string(seed));
      const int landmark = model.Landmark(s.spec.site);
      EXPECT_NE(s.site_vertex, landmark);
      const double d = (model.data().v_template.row(s.site_vertex) - model.data().v_template.row(landmark)).norm();
      EXPECT_GE(d, 0.03);
      EXPECT_LE(d, 0.06);
      Eigen::Index j_site = 0, j_landmark = 0;
      model.data().weights.row(s.site_vertex).maxCoeff(&j_site);
      model.data().weights.row(landmark).maxCoeff(&j_landmark);
      EXPECT_EQ(j_site, j_landmark);
      EXPECT_EQ(moved.manifest.persons[0].sensors[i].site, s.spec.site);
      const ImuSensorData& a = moved.persons[0].imu.sensors[i];
      const ImuSensorData& b = same_seed_plain.persons[0].imu.sensors[i];
      double max_acc_diff = 0.0;
      for (int k = 0; k < a.num_samples(); ++k) {
        EXPECT_EQ(a.inertial_from_sensor[k].coeffs(), b.inertial_from_sensor[k].coeffs());
        max_acc_diff = std::max(max_acc_diff, (a.acc_in_sensor[k] - b.acc_in_sensor[k]).norm());
      }
      EXPECT_GT(max_acc_diff, 1e-3);  // a different point of the body accelerates differently
    }
  }
}

// Pixel of x in the capture's camera at frame f.
Eigen::Vector2d Project(const SynthCapture& cap, int f, const Eigen::Vector3d& x) {
  Eigen::Vector2d uv;
  EXPECT_TRUE(ProjectSynthPoint(cap.intrinsics.camera_matrix, cap.cam_from_world[f], x, &uv));
  return uv;
}

// On a clean profile with keypoint_offset_scale = 1: the detected hips are the projections of
// p_hip + R_hip · SynthKeypointOffset (to 1e-6 px), not of the joint; the reference's poses2d
// are still the joints' projections.
TEST(SynthForeignTest, HipKeypointsAreTheStatedOffsetFromTheHipJoint) {
  const BodyModel& model = BuiltinBodyModel();
  SynthOptions o = SmallSynthOptions(SynthProfile::kClean, 1.0, /*video=*/true);
  o.noise.keypoint_offset_scale = 1.0;
  const SynthCapture cap = SynthesizeCapture(o);
  const SynthPerson& person = cap.persons[0];
  std::vector<double> rest(3 * model.num_joints());
  RestJoints(model, person.betas.data(), static_cast<int>(person.betas.size()), rest.data());
  int checked = 0;
  double min_shift_px = 1e9;
  for (int f = 0; f < cap.num_video_frames(); ++f) {
    ASSERT_EQ(cap.detections[f].people.size(), 1u);
    const KeypointMatrix& kp = cap.detections[f].people[0].keypoints;
    std::vector<RigidTransform<double>> world(model.num_joints());
    const Eigen::Vector3d trans = person.video_trans.row(f).transpose();
    WorldFromJoints(model, person.video_poses.row(f).data(), rest.data(), trans.data(), world.data());
    for (auto [k, joint] : {std::pair{kLHip25, kLeftHip}, std::pair{kRHip25, kRightHip}}) {
      if (kp(k, 2) <= 0.0) continue;
      const RigidTransform<double>& g = world[joint];
      const Eigen::Vector2d expected = Project(cap, f, g.translation + g.rotation * SynthKeypointOffset(k));
      const Eigen::Vector2d at_joint = Project(cap, f, g.translation);
      EXPECT_NEAR((kp.row(k).head<2>().transpose() - expected).norm(), 0.0, 1e-6) << "frame " << f;
      min_shift_px = std::min(min_shift_px, (expected - at_joint).norm());
      // The reference keeps the joint (COCO-18: RHip 8, LHip 11).
      const int coco = k == kRHip25 ? 8 : 11;
      const Pw3dKeypoints& clean = cap.reference.poses2d[0][f];
      EXPECT_NEAR((Eigen::Vector2d(clean(0, coco), clean(1, coco)) - at_joint).norm(), 0.0, 1e-6);
      ++checked;
    }
  }
  EXPECT_GT(checked, 40);
  // 5.6 cm at ≈ 3 m with f = 150 px: ≈ 2–3 px; never zero.
  std::printf("[ foreign ] hip keypoints %.2f px or more from the projected hip joints\n", min_shift_px);
  EXPECT_GT(min_shift_px, 0.5);
}

// per_keypoint_noise: the same draws scaled by SynthKeypointNoiseFactor(k) — each keypoint's
// error is exactly factor × its error without (clean, 1 px noise, same seed).
TEST(SynthForeignTest, PerKeypointNoiseScalesEachKeypointsError) {
  SynthOptions o = SmallSynthOptions(SynthProfile::kClean, 1.0, /*video=*/true);
  o.noise.keypoint_noise_px = 1.0;
  const SynthCapture plain = SynthesizeCapture(o);
  o.noise.per_keypoint_noise = true;
  const SynthCapture scaled = SynthesizeCapture(o);
  int checked = 0;
  for (int f = 0; f < plain.num_video_frames(); ++f) {
    const Pw3dKeypoints& clean = plain.reference.poses2d[0][f];
    const KeypointMatrix& a = plain.detections[f].people.at(0).keypoints;
    const KeypointMatrix& b = scaled.detections[f].people.at(0).keypoints;
    const std::vector<int>& coco_to_25 = Body25FromCoco18();
    for (int c = 0; c < kCoco18NumKeypoints; ++c) {
      const int k = coco_to_25[c];
      if (clean(2, c) <= 0.0) continue;
      const Eigen::Vector2d truth(clean(0, c), clean(1, c));
      const Eigen::Vector2d ea = a.row(k).head<2>().transpose() - truth;
      const Eigen::Vector2d eb = b.row(k).head<2>().transpose() - truth;
      const Eigen::Vector2d pa = a.row(k).head<2>().transpose(), pb = b.row(k).head<2>().transpose();
      const bool clamped = pa.minCoeff() <= 0.0 || pb.minCoeff() <= 0.0 || pa.x() >= 159.0 ||
                           pb.x() >= 159.0 || pa.y() >= 119.0 || pb.y() >= 119.0;
      if (clamped) continue;
      EXPECT_NEAR((eb - SynthKeypointNoiseFactor(k) * ea).norm(), 0.0, 1e-6) << "frame " << f << " keypoint " << k;
      ++checked;
    }
  }
  EXPECT_GT(checked, 200);
}

}  // namespace
}  // namespace vipcap
