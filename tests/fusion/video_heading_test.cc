#include "fusion/video_heading.h"

#include <gtest/gtest.h>

#include <cmath>
#include <iostream>
#include <random>

#include "body/builtin_model.h"
#include "body/lbs.h"
#include "core/error.h"
#include "inertial/calibration.h"

namespace vipcap {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kDeg = kPi / 180.0;
constexpr double kRate = 30.0;

Eigen::Matrix3d Ry(double a) {
  return Eigen::AngleAxisd(a, Eigen::Vector3d::UnitY()).toRotationMatrix();
}
double AngleDiffDeg(double a, double b) { return std::abs(std::remainder(a - b, 2 * kPi)) / kDeg; }

// A 4 s walk-like motion: the root turns slowly about its facing `facing`, hips, knees,
// shoulders and elbows swing with the gait phase `phase`.
Eigen::VectorXd MotionPose(double t, double facing, double phase, double head_nod = 0.0) {
  Eigen::VectorXd p = Eigen::VectorXd::Zero(72);
  const double w = 2 * kPi / 1.1, s = std::sin(w * t + phase), c = std::cos(w * t + phase);
  p(1) = facing + 0.6 * std::sin(0.5 * t);  // root yaw
  p(0) = 0.05 * s;
  p(3 * kLeftHip) = -0.5 * s;
  p(3 * kRightHip) = 0.5 * s;
  p(3 * kLeftKnee) = 0.5 + 0.4 * c;
  p(3 * kRightKnee) = 0.5 - 0.4 * c;
  p(3 * kLeftShoulder + 2) = -1.2 + 0.2 * s;
  p(3 * kRightShoulder + 2) = 1.2 + 0.2 * s;
  p(3 * kLeftShoulder) = 0.5 * s;
  p(3 * kRightShoulder) = -0.5 * s;
  p(3 * kLeftElbow + 1) = -0.4 - 0.3 * c;
  p(3 * kRightElbow + 1) = 0.4 + 0.3 * c;
  p(3 * kHead + 1) = 0.2 * std::sin(0.9 * t);
  p(3 * kHead) = head_nod * std::sin(1.3 * t);
  p(3 * kSpine2) = 0.1 * c;
  return p;
}

// OpenCV camera looking at `target` from `centre` (world y up): rows x right, y down, z forward.
Eigen::Matrix3d LookAt(const Eigen::Vector3d& centre, const Eigen::Vector3d& target) {
  const Eigen::Vector3d z = (target - centre).normalized();
  const Eigen::Vector3d x = (-Eigen::Vector3d::UnitY()).cross(z).normalized();
  const Eigen::Vector3d y = z.cross(x);
  Eigen::Matrix3d r;
  r.row(0) = x;
  r.row(1) = y;
  r.row(2) = z;
  return r;
}

struct Scene {
  std::vector<HeadingSensor> sensors;
  std::vector<HeadingFrame> frames;
  Eigen::Matrix3d k;
  std::vector<double> psi;
  double phi = 0.0;
};

const std::vector<int>& SensorBones() {
  static const std::vector<int> bones = {kPelvis, kHead, kLeftElbow, kRightElbow, kLeftKnee, kRightKnee};
  return bones;
}

// The sensors' Δ from the true motion with headings `psi`, facing `phi` during a T-pose; the
// frames from the keypoints of a motion with gait phase `seen_phase` (the wearer's own: 0).
Scene MakeScene(const std::vector<double>& psi, double phi, double seen_phase, double noise_px = 0.0,
                double head_nod = 0.0) {
  const BodyModel& model = BuiltinBodyModel();
  const Eigen::VectorXd betas = Eigen::VectorXd::Zero(10);
  Scene scene;
  scene.psi = psi;
  scene.phi = phi;
  scene.k << 500, 0, 320, 0, 500, 240, 0, 0, 1;
  const int n = static_cast<int>(4.0 * kRate);
  const std::vector<Eigen::Matrix3d> pose_bones = GlobalFromBoneRotations(Eigen::VectorXd::Zero(72));
  for (size_t s = 0; s < SensorBones().size(); ++s) {
    HeadingSensor h;
    h.name = StrCat("s", s);
    h.bone = SensorBones()[s];
    h.limbs = HeadingLimbsOfBone(model, betas, h.bone);
    h.yaw_prior_deg = DefaultYawPriorDeg(h.bone);
    h.bone_in_pose = pose_bones[h.bone];
    scene.sensors.push_back(h);
  }
  std::mt19937 rng(3);
  std::normal_distribution<double> gauss(0.0, 1.0);
  for (int f = 0; f < n; ++f) {
    const double t = f / kRate;
    const std::vector<Eigen::Matrix3d> w = GlobalFromBoneRotations(MotionPose(t, phi, 0.0, head_nod));
    for (size_t s = 0; s < scene.sensors.size(); ++s) {
      HeadingSensor& h = scene.sensors[s];
      h.delta.push_back(Ry(-psi[s]) * w[h.bone] * h.bone_in_pose.transpose() * Ry(psi[s] - phi));
      h.valid.push_back(true);
    }
    const BodyEvaluation body =
        EvaluateBody(model, MotionPose(t, phi, seen_phase, head_nod), betas, Eigen::Vector3d::Zero());
    const double azimuth = 0.7 * std::sin(0.4 * t);
    const Eigen::Vector3d centre(3.2 * std::sin(azimuth), 1.4, 3.2 * std::cos(azimuth));
    HeadingFrame frame;
    frame.valid = true;
    frame.cam_from_world = LookAt(centre, Eigen::Vector3d(0, 0.0, 0));
    for (int j = 0; j < kSmplNumJoints; ++j) {
      const Eigen::Vector3d x = scene.k * (frame.cam_from_world * (body.joints.row(j).transpose() - centre));
      frame.keypoints.row(j) << x.x() / x.z() + noise_px * gauss(rng),
          x.y() / x.z() + noise_px * gauss(rng), 1.0;
    }
    scene.frames.push_back(frame);
  }
  return scene;
}

TEST(VideoHeading, RecoversIndependentHeadingsOnCleanData) {
  const std::vector<double> psi = {0.3, -2.4, 1.9, -0.8, 2.9, -1.6};  // rad, one per sensor
  const Scene scene = MakeScene(psi, 0.7, 0.0);
  const VideoHeadingResult r =
      FitVideoHeadings(scene.sensors, 0, scene.k, scene.frames, kRate, VideoHeadingOptions());
  ASSERT_EQ(r.heading_rad.size(), psi.size());
  EXPECT_LT(AngleDiffDeg(r.facing_rad, 0.7), 1.0);
  for (size_t s = 0; s < psi.size(); ++s) {
    const int bone = SensorBones()[s];
    if (bone == kHead || bone == kPelvis) {
      // Their rotations since the pose are (nearly) about the vertical, where a heading does not
      // show: the limbs leave them undetermined, and the std says so (the heading stage takes
      // them from the accelerations).
      EXPECT_GT(r.heading_std_deg[s], 5.0) << scene.sensors[s].name;
      if (r.observations[s] == 0) {
        // Only the yaw prior (40°) holds the head: its std is on the prior's scale, not the
        // limbs' 0.5° noise floor (which once called a 100°-wrong head heading determined to 1°).
        EXPECT_GT(r.heading_std_deg[s], 20.0) << scene.sensors[s].name;
      }
      continue;
    }
    EXPECT_LT(AngleDiffDeg(r.heading_rad[s], psi[s]), 1.0) << scene.sensors[s].name;
    EXPECT_GT(r.heading_std_deg[s], 0.0);
    EXPECT_LT(r.heading_std_deg[s], 2.0);
  }
  EXPECT_LT(r.rms_deg[4], 1.0);  // exact keypoints: the knee's limb fits
  EXPECT_EQ(r.num_frames, static_cast<int>(scene.frames.size()));
}

// A head that nods gives the yaw prior (its only evidence: no limb below it) some curvature in
// ψ. Its std must still be on the prior's scale: the limbs' 0.5° noise floor once made such a
// heading, 100° wrong on a dance, look determined to 1–3°.
TEST(VideoHeading, APriorOnlyHeadingKeepsThePriorsUncertainty) {
  const std::vector<double> psi = {0.3, -2.4, 1.9, -0.8, 2.9, -1.6};
  const Scene scene = MakeScene(psi, 0.7, 0.0, 0.0, /*head_nod=*/0.5);
  const VideoHeadingResult r =
      FitVideoHeadings(scene.sensors, 0, scene.k, scene.frames, kRate, VideoHeadingOptions());
  ASSERT_EQ(r.observations[1], 0);  // the head
  EXPECT_GT(r.heading_std_deg[1], 10.0);
}

TEST(VideoHeading, SharedHeadingAndNoise) {
  const std::vector<double> psi(6, -1.1);
  const Scene scene = MakeScene(psi, 2.2, 0.0, /*noise_px=*/3.0);
  VideoHeadingOptions options;
  options.shared = true;
  options.shared_spread_deg = 0.0;  // exactly one heading
  const VideoHeadingResult r = FitVideoHeadings(scene.sensors, 0, scene.k, scene.frames, kRate, options);
  for (size_t s = 0; s < psi.size(); ++s) {
    EXPECT_DOUBLE_EQ(r.heading_rad[s], r.heading_rad[0]);
  }
  EXPECT_LT(AngleDiffDeg(r.heading_rad[0], -1.1), 2.0);
  EXPECT_LT(AngleDiffDeg(r.facing_rad, 2.2), 2.0);
  // The std is on the scale of the error, not absurdly small or large.
  EXPECT_GT(r.heading_std_deg[0], 0.05);
  EXPECT_LT(r.heading_std_deg[0], 10.0);
  EXPECT_DOUBLE_EQ(r.shared_heading_rad, r.heading_rad[0]);

  // With the default sync spread (3°) every sensor is refined alone from the shared heading:
  // they may now differ, each stays near the truth, with a std on the scale of the error.
  options.shared_spread_deg = 3.0;
  const VideoHeadingResult spread = FitVideoHeadings(scene.sensors, 0, scene.k, scene.frames, kRate, options);
  EXPECT_LT(AngleDiffDeg(spread.shared_heading_rad, -1.1), 2.0);
  for (size_t s = 0; s < psi.size(); ++s) {
    EXPECT_LT(AngleDiffDeg(spread.heading_rad[s], -1.1), 3.0) << scene.sensors[s].name;
    EXPECT_GT(spread.heading_std_deg[s], 0.05) << scene.sensors[s].name;
    EXPECT_LT(spread.heading_std_deg[s], 10.0) << scene.sensors[s].name;
  }
}

TEST(VideoHeading, SomeoneElsesDetectionsFitWorse) {
  const std::vector<double> psi = {0.3, -2.4, 1.9, -0.8, 2.9, -1.6};
  const Scene own = MakeScene(psi, 0.7, 0.0);
  const Scene other = MakeScene(psi, 0.7, 2.0);  // the same walk, out of phase: a bystander
  const VideoHeadingResult a = FitVideoHeadings(own.sensors, 0, own.k, own.frames, kRate, {});
  const VideoHeadingResult b = FitVideoHeadings(own.sensors, 0, own.k, other.frames, kRate, {});
  EXPECT_GT(b.mean_cost, 5.0 * a.mean_cost);
}

TEST(VideoHeading, Errors) {
  Scene scene = MakeScene(std::vector<double>(6, 0.0), 0.0, 0.0);
  scene.sensors[2].delta.pop_back();
  EXPECT_THROW(FitVideoHeadings(scene.sensors, 0, scene.k, scene.frames, kRate, {}), Error);
  VideoHeadingOptions bad;
  bad.grid_steps = 2;
  std::string why;
  EXPECT_FALSE(bad.Check(&why));
  EXPECT_NE(why.find("grid_steps"), std::string::npos);
}

TEST(VideoHeading, LimbsOfBones) {
  const BodyModel& model = BuiltinBodyModel();
  const Eigen::VectorXd betas = Eigen::VectorXd::Zero(10);
  const std::vector<HeadingLimb> knee = HeadingLimbsOfBone(model, betas, kLeftKnee);
  ASSERT_EQ(knee.size(), 1u);
  EXPECT_EQ(knee[0].to, kLeftAnkle);
  EXPECT_LT(knee[0].offset.y(), -0.2);  // the shin hangs down in the rest pose
  const std::vector<HeadingLimb> pelvis = HeadingLimbsOfBone(model, betas, kPelvis);
  ASSERT_EQ(pelvis.size(), 1u);
  EXPECT_EQ(pelvis[0].from, kLeftHip);
  EXPECT_LT(pelvis[0].offset.x(), -0.1);  // left hip (+x) to right hip (−x)
  EXPECT_TRUE(HeadingLimbsOfBone(model, betas, kHead).empty());
  EXPECT_EQ(DefaultYawPriorDeg(kLeftElbow), 0.0);
  EXPECT_GT(DefaultYawPriorDeg(kRightKnee), 0.0);
}

}  // namespace
}  // namespace vipcap
