// Camera trajectory smoothing (vision/camera_smoothing.h).
#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <vector>

#include "core/error.h"
#include "core/rotation.h"
#include "vision/camera_smoothing.h"

namespace vipcap {
namespace {

constexpr double kDeg = 3.14159265358979323846 / 180.0;
constexpr double kRate = 30.0;

// A hand-held-like motion: the centre on a slow arc with a 1.7 Hz bob, the orientation
// sweeping and wobbling; world_from_camera at frame f.
Eigen::Matrix3d TrueRotation(int f) {
  const double t = f / kRate;
  return ExpSO3(Eigen::Vector3d(0.05 * std::sin(2.1 * t), 0.4 * t + 0.03 * std::sin(5.0 * t),
                                0.02 * std::cos(3.3 * t)));
}
Eigen::Vector3d TrueCentre(int f) {
  const double t = f / kRate;
  return Eigen::Vector3d(3.0 * std::cos(0.2 * t), 1.5 + 0.012 * std::sin(2.0 * 3.14159265358979323846 * 1.7 * t),
                         3.0 * std::sin(0.2 * t));
}

double AngleDeg(const Eigen::Matrix4d& m, const Eigen::Matrix3d& world_from_camera) {
  return LogSO3(Eigen::Matrix3d(m.topLeftCorner<3, 3>() * world_from_camera)).norm() / kDeg;
}

struct Errors {
  double position_m = 0.0, rotation_deg = 0.0;
};
Errors RmsError(const std::vector<Eigen::Matrix4d>& poses, const std::vector<bool>& valid) {
  Errors e;
  int n = 0;
  for (size_t f = 0; f < poses.size(); ++f) {
    if (!valid[f]) continue;
    e.position_m += (CameraCentre(poses[f]) - TrueCentre(static_cast<int>(f))).squaredNorm();
    e.rotation_deg += std::pow(AngleDeg(poses[f], TrueRotation(static_cast<int>(f))), 2);
    ++n;
  }
  e.position_m = std::sqrt(e.position_m / n);
  e.rotation_deg = std::sqrt(e.rotation_deg / n);
  return e;
}

TEST(CameraSmoothing, RemovesPerFrameNoiseAndKeepsTheMotion) {
  const int n = 180;
  std::mt19937 rng(5);
  std::normal_distribution<double> noise(0.0, 1.0);
  std::vector<Eigen::Matrix4d> measured(n);
  std::vector<bool> valid(n, true);
  for (int f = 0; f < n; ++f) {
    const Eigen::Vector3d dc(noise(rng), noise(rng), noise(rng));
    const Eigen::Vector3d dr(noise(rng), noise(rng), noise(rng));
    measured[f] = CamFromWorldPose(TrueRotation(f) * ExpSO3(Eigen::Vector3d(0.1 * kDeg * dr)),
                               TrueCentre(f) + 0.006 * dc);
  }
  for (int f = 80; f < 86; ++f) {  // a gap: no pose (identity, as the camera stage stores it)
    valid[f] = false;
    measured[f] = Eigen::Matrix4d::Identity();
  }
  CameraSmoothingSummary summary;
  const std::vector<Eigen::Matrix4d> smoothed =
      SmoothCameraTrajectory(measured, valid, kRate, CameraSmoothingOptions(), &summary);
  ASSERT_EQ(smoothed.size(), measured.size());
  const Errors before = RmsError(measured, valid), after = RmsError(smoothed, valid);
  std::printf("[measured] per-frame noise %.2f cm / %.3f deg -> smoothed %.2f cm / %.3f deg; %s\n",
              100 * before.position_m, before.rotation_deg, 100 * after.position_m,
              after.rotation_deg, summary.BriefReport().c_str());
  EXPECT_LT(after.position_m, 0.6 * before.position_m);
  EXPECT_LT(after.rotation_deg, 0.6 * before.rotation_deg);
  EXPECT_EQ(summary.valid, n - 6);
  EXPECT_GT(summary.position_change_rms_m, 0.002);
  // The gap is bridged along the motion, not left at the identity.
  for (int f = 80; f < 86; ++f) {
    EXPECT_LT((CameraCentre(smoothed[f]) - TrueCentre(f)).norm(), 0.02) << f;
    EXPECT_LT(AngleDeg(smoothed[f], TrueRotation(f)), 0.5) << f;
  }
}

TEST(CameraSmoothing, ExactConstantVelocityMotionIsKept) {
  // No noise and no acceleration (a dolly shot turning at a constant rate): nothing to remove.
  const int n = 40;
  std::vector<Eigen::Matrix4d> poses(n);
  for (int f = 0; f < n; ++f) {
    const double t = f / kRate;
    poses[f] = CamFromWorldPose(ExpSO3(Eigen::Vector3d(0.0, 0.3 * t, 0.0)), Eigen::Vector3d(0.5 * t, 1.4, 2.0));
  }
  const std::vector<Eigen::Matrix4d> out =
      SmoothCameraTrajectory(poses, std::vector<bool>(n, true), kRate, CameraSmoothingOptions());
  for (int f = 0; f < n; ++f) EXPECT_LT((out[f] - poses[f]).cwiseAbs().maxCoeff(), 1e-6) << f;
}

TEST(CameraSmoothing, TooFewPosesAreReturnedAndBadInputThrows) {
  std::vector<Eigen::Matrix4d> two(2, Eigen::Matrix4d::Identity());
  two[1](0, 3) = 1.0;
  EXPECT_EQ(SmoothCameraTrajectory(two, {true, true}, kRate, CameraSmoothingOptions())[1], two[1]);
  EXPECT_THROW(SmoothCameraTrajectory(two, {true}, kRate, CameraSmoothingOptions()), Error);
  CameraSmoothingOptions bad;
  bad.acceleration_sigma_mps2 = 0.0;
  std::string why;
  EXPECT_FALSE(bad.Check(&why));
  EXPECT_NE(why.find("acceleration_sigma_mps2"), std::string::npos);
  EXPECT_THROW(SmoothCameraTrajectory(two, {true, true}, kRate, bad), Error);
}

}  // namespace
}  // namespace vipcap
