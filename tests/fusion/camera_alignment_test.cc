#include "fusion/camera_alignment.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "core/rotation.h"

namespace vipcap {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kDeg = kPi / 180.0;

// A person-sized cloud of 24 "joints" around a pelvis at `pelvis` (non-planar).
JointMatrix24 Body(const Eigen::Vector3d& pelvis, double phase, std::mt19937* rng) {
  std::uniform_real_distribution<double> u(-0.25, 0.25);
  JointMatrix24 j;
  j.row(0) = pelvis.transpose();
  for (int k = 1; k < kAlignmentJoints; ++k) {
    const double height = -0.9 + 1.5 * k / kAlignmentJoints;
    j.row(k) = (pelvis + Eigen::Vector3d(0.3 * std::sin(k + phase) + u(*rng), height,
                                         0.2 * std::cos(2 * k) + u(*rng)))
                   .transpose();
  }
  return j;
}

// SIP's translation drift in the scene. Not along the camera's path: a drift along it is
// indistinguishable from a scale change in the closed form (the joint solve's accelerations
// separate them), see camera_alignment.h.
Eigen::Vector3d Drift(int f) { return Eigen::Vector3d(0.0, 0.0005 * f, -0.002 * f); }

struct Scene {
  Eigen::Matrix3d K;
  Eigen::Matrix<double, 5, 1> dist;
  std::vector<Eigen::Matrix4d> cam_from_traj;
  std::vector<bool> valid;
  std::vector<AlignmentObservation> observations;
  std::vector<Eigen::Vector3d> true_offset;  // per person: true pelvis − SIP pelvis
};

// Camera walking along x looking at two people; traj_from_world = sim; SIP joints offset by
// `offset` from the truth (SIP's arbitrary origin) plus a slow drift.
Scene MakeScene(const Similarity3& traj_from_world, double noise_px, uint32_t seed) {
  Scene s;
  s.K << 600, 0, 320, 0, 600, 240, 0, 0, 1;
  s.dist << -0.1, 0.01, 0.0005, -0.0003, 0.0;
  std::mt19937 rng(seed);
  std::normal_distribution<double> n(0.0, noise_px);
  const int frames = 60;
  s.true_offset = {Eigen::Vector3d(0.5, 0.0, -1.0), Eigen::Vector3d(-2.0, 0.0, 0.7)};
  for (int f = 0; f < frames; ++f) {
    // World camera: centre moving along x at z = −4, y = 1.4 (y up world, OpenCV camera y down).
    const Eigen::Vector3d centre(-1.0 + 0.05 * f, 1.4, -4.0);
    Eigen::Matrix3d cam_from_world;
    cam_from_world << -1, 0, 0, 0, -1, 0, 0, 0, 1;  // y down = −y_G, looking along +z_G
    cam_from_world = Eigen::Matrix3d(Eigen::AngleAxisd(0.02 * std::sin(0.3 * f), Eigen::Vector3d::UnitX())) *
                     cam_from_world;
    // cam_from_traj = cam_from_world · world_from_traj (metric camera coordinates scaled by s).
    // x_cam(traj units) = s · R_cw (X − C), X = (R_aᵀ (x_traj − u)) / s.
    Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
    const Eigen::Vector3d t_metric = -cam_from_world * centre;
    m.topLeftCorner<3, 3>() = cam_from_world * traj_from_world.rotation.transpose();
    m.topRightCorner<3, 1>() =
        traj_from_world.scale * t_metric - m.topLeftCorner<3, 3>() * traj_from_world.translation;
    s.cam_from_traj.push_back(m);
    s.valid.push_back(f % 17 != 5);
    for (int p = 0; p < 2; ++p) {
      const Eigen::Vector3d pelvis(p == 0 ? -0.5 + 0.02 * f : 1.0, 0.95, p == 0 ? 1.0 : 2.0);
      const JointMatrix24 truth = Body(pelvis, 0.1 * f + p, &rng);
      AlignmentObservation obs;
      obs.person = p;
      obs.video_frame = f;
      const Eigen::Vector3d drift = Drift(f);
      for (int j = 0; j < kAlignmentJoints; ++j) {
        obs.joints_in_world.row(j) =
            truth.row(j) - s.true_offset[p].transpose() - drift.transpose();
        const Eigen::Vector3d xc = cam_from_world * (truth.row(j).transpose() - centre);
        const double x = xc.x() / xc.z(), y = xc.y() / xc.z();
        const double r2 = x * x + y * y;
        const double radial = 1 + s.dist[0] * r2 + s.dist[1] * r2 * r2;
        const double xd = x * radial + 2 * s.dist[2] * x * y + s.dist[3] * (r2 + 2 * x * x);
        const double yd = y * radial + s.dist[2] * (r2 + 2 * y * y) + 2 * s.dist[3] * x * y;
        obs.keypoints(j, 0) = s.K(0, 0) * xd + s.K(0, 2) + n(rng);
        obs.keypoints(j, 1) = s.K(1, 1) * yd + s.K(1, 2) + n(rng);
        obs.keypoints(j, 2) = (j == 7 && f % 3 == 0) ? 0.05 : 0.9;  // some low-confidence joints
      }
      if (!(p == 1 && f > 40)) s.observations.push_back(obs);  // person 1 leaves the view
    }
  }
  return s;
}

TEST(UndistortPixel, InvertsOpenCvsModel) {
  Eigen::Matrix3d K;
  K << 500, 0.5, 300, 0, 510, 200, 0, 0, 1;
  Eigen::Matrix<double, 5, 1> d;
  d << -0.2, 0.05, 0.001, -0.002, 0.01;
  const Eigen::Vector2d xn(0.3, -0.2);
  const double r2 = xn.squaredNorm();
  const double radial = 1 + d[0] * r2 + d[1] * r2 * r2 + d[4] * r2 * r2 * r2;
  const double xd = xn.x() * radial + 2 * d[2] * xn.x() * xn.y() + d[3] * (r2 + 2 * xn.x() * xn.x());
  const double yd = xn.y() * radial + d[2] * (r2 + 2 * xn.y() * xn.y()) + 2 * d[3] * xn.x() * xn.y();
  const Eigen::Vector2d px(K(0, 0) * xd + K(0, 1) * yd + K(0, 2), K(1, 1) * yd + K(1, 2));
  EXPECT_LT((UndistortPixel(px, K, d) - xn).norm(), 1e-9);
}

TEST(DltPose, RecoversAKnownPose) {
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  const Eigen::Matrix3d r = ExpSO3(Eigen::Vector3d(0.3, -1.2, 0.4));
  const Eigen::Vector3d t(0.2, -0.1, 5.0);
  std::vector<Eigen::Vector3d> pts;
  std::vector<Eigen::Vector2d> nrm;
  for (int i = 0; i < 12; ++i) {
    pts.emplace_back(u(rng), u(rng), u(rng));
    const Eigen::Vector3d x = r * pts.back() + t;
    nrm.emplace_back(x.x() / x.z(), x.y() / x.z());
  }
  Eigen::Matrix3d r_est;
  Eigen::Vector3d t_est;
  ASSERT_TRUE(DltPose(pts, nrm, std::vector<double>(12, 1.0), &r_est, &t_est));
  EXPECT_LT(LogSO3(Eigen::Matrix3d(r_est * r.transpose())).norm(), 1e-8);
  EXPECT_LT((t_est - t).norm(), 1e-8);
  // Coplanar points: the DLT's null space is not unique.
  for (auto& p : pts) p.z() = 0.0;
  EXPECT_FALSE(DltPose(pts, nrm, std::vector<double>(12, 1.0), &r_est, &t_est));
}

TEST(AlignCameraToBodies, RecoversSimilarityAndOffsets) {
  Similarity3 truth;
  truth.scale = 0.37;
  truth.rotation = ExpSO3(Eigen::Vector3d(0.4, 2.0, -0.3));
  truth.translation.setZero();  // the gauge the alignment picks (u = 0)
  const Scene s = MakeScene(truth, 1.0, 7);
  const CameraAlignment a = AlignCameraToBodies(s.observations, 2, s.cam_from_traj, s.valid, s.K,
                                                s.dist, true, true, 30.0, CameraAlignmentOptions());
  ASSERT_TRUE(a.ok) << a.reason;
  // A start for the joint solve, not its result: the per-frame DLTs of 24 noisy joints leave
  // about a degree of rotation error, which 5 m away is ~10–20 cm of position.
  const double rotation_error =
      LogSO3(Eigen::Matrix3d(a.traj_from_world.rotation * truth.rotation.transpose())).norm();
  EXPECT_LT(rotation_error, 1.5 * kDeg);
  EXPECT_NEAR(a.traj_from_world.scale / truth.scale, 1.0, 0.02);
  // Offsets: the SIP pelvis plus the offset is the true pelvis (drift included).
  for (int p = 0; p < 2; ++p) {
    for (int f : {0, 20, 40}) {
      const Eigen::Vector3d expected = s.true_offset[p] + Drift(f);
      EXPECT_LT((a.person_offset[p][f] - expected).norm(), 0.15) << "person " << p << " frame " << f;
    }
  }
  // Person 1 is held after leaving the view (frame 40): beyond the smoothing window (±15 frames)
  // the offset is constant.
  EXPECT_LT((a.person_offset[1][59] - a.person_offset[1][56]).norm(), 1e-12);
  // Smooth (median, then a moving mean): no frame-to-frame steps that would put acceleration
  // spikes into the joint solve's start. 1 cm of second difference at 30 Hz is 9 m/s².
  for (int p = 0; p < 2; ++p) {
    for (int f = 1; f + 1 < 60; ++f) {
      const Eigen::Vector3d d2 =
          a.person_offset[p][f + 1] - 2.0 * a.person_offset[p][f] + a.person_offset[p][f - 1];
      EXPECT_LT(d2.norm(), 0.01) << "person " << p << " frame " << f;
    }
  }
}

TEST(AlignCameraToBodies, RecoveryImprovesWithLessNoise) {
  // With exact detections the closed form is exact up to the DLT's conditioning.
  Similarity3 truth;
  truth.scale = 2.5;
  truth.rotation = ExpSO3(Eigen::Vector3d(-1.0, 0.5, 0.8));
  const Scene s = MakeScene(truth, 0.0, 5);
  const CameraAlignment a = AlignCameraToBodies(s.observations, 2, s.cam_from_traj, s.valid, s.K,
                                                s.dist, true, true, 30.0, CameraAlignmentOptions());
  ASSERT_TRUE(a.ok) << a.reason;
  EXPECT_LT(LogSO3(Eigen::Matrix3d(a.traj_from_world.rotation * truth.rotation.transpose())).norm(),
            1e-6);
  EXPECT_NEAR(a.traj_from_world.scale / truth.scale, 1.0, 1e-6);
  EXPECT_LT((a.person_offset[0][10] - (s.true_offset[0] + Drift(10))).norm(),
            0.01);
}

TEST(AlignCameraToBodies, WorldLinkEstimatesOffsetsOnly) {
  const Scene s = MakeScene(Similarity3(), 0.5, 11);
  const CameraAlignment a = AlignCameraToBodies(s.observations, 2, s.cam_from_traj, s.valid, s.K,
                                                s.dist, false, false, 30.0, CameraAlignmentOptions());
  ASSERT_TRUE(a.ok) << a.reason;
  EXPECT_EQ(a.rotation_candidates, 0);
  EXPECT_DOUBLE_EQ(a.traj_from_world.scale, 1.0);
  EXPECT_LT((a.person_offset[0][30] - (s.true_offset[0] + Drift(30))).norm(),
            0.05);
}

TEST(AlignCameraToBodies, FailsWithAReasonWithoutDetections) {
  const Scene s = MakeScene(Similarity3(), 0.5, 11);
  std::vector<AlignmentObservation> none;
  const CameraAlignment a = AlignCameraToBodies(none, 2, s.cam_from_traj, s.valid, s.K, s.dist,
                                                true, true, 30.0, CameraAlignmentOptions());
  EXPECT_FALSE(a.ok);
  EXPECT_NE(a.reason.find("no frame"), std::string::npos) << a.reason;
}

}  // namespace
}  // namespace vipcap
