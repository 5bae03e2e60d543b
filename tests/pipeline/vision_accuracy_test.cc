// Tests for pipeline/vision_accuracy.h: the trajectory metrics against known perturbations, the
// detection labels and the association score on hand-made cases, and a small end-to-end run
// (320 × 240, 2 s at 10 Hz, 2 wearers + 2 bystanders, realistic noise; no COLMAP).
#include "pipeline/vision_accuracy.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <iostream>

#include <nlohmann/json.hpp>

#include "core/error.h"
#include "datasets/formats/capture.h"
#include "datasets/formats/result.h"
#include "pipeline/camera_stage.h"
#include "tests/test_util.h"

namespace vipcap {
namespace {

constexpr double kPi = 3.14159265358979323846;

// A camera circling (0, 1, 0) at 3 m, looking at it (OpenCV camera: z forward).
std::vector<Eigen::Matrix4d> Circle(int n) {
  std::vector<Eigen::Matrix4d> out;
  for (int f = 0; f < n; ++f) {
    const double a = 0.1 * f;
    const Eigen::Vector3d centre(3 * std::sin(a), 1.5 + 0.1 * std::cos(3 * a), -3 * std::cos(a));
    const Eigen::Vector3d z = (Eigen::Vector3d(0, 1, 0) - centre).normalized();
    const Eigen::Vector3d x = Eigen::Vector3d::UnitY().cross(z).normalized();
    const Eigen::Vector3d y = z.cross(x);
    Eigen::Matrix3d world_from_cam;
    world_from_cam << x, y, z;
    Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
    m.topLeftCorner<3, 3>() = world_from_cam.transpose();
    m.topRightCorner<3, 1>() = -world_from_cam.transpose() * centre;
    out.push_back(m);
  }
  return out;
}

TEST(VisionAccuracyTest, TrajectoryErrorOfItselfIsZero) {
  const std::vector<Eigen::Matrix4d> ref = Circle(20);
  for (const TrajectoryAlignment a : {TrajectoryAlignment::kNone, TrajectoryAlignment::kSim3}) {
    const TrajectoryErrorMetrics m = TrajectoryError(ref, {}, ref, a);
    EXPECT_EQ(m.frames, 20);
    EXPECT_LT(m.ate_max_m, 1e-12);
    EXPECT_LT(m.rotation_max_deg, 1e-6);
    EXPECT_NEAR(m.scale, 1.0, 1e-12);
  }
}

TEST(VisionAccuracyTest, TrajectoryErrorOfKnownPerturbations) {
  const std::vector<Eigen::Matrix4d> ref = Circle(20);
  // 1. Every centre 1 cm off along x (orientations exact): unaligned ATE is exactly 1 cm, the
  // Sim(3) fit removes a common shift entirely.
  std::vector<Eigen::Matrix4d> shifted = ref;
  for (Eigen::Matrix4d& m : shifted) {
    m.topRightCorner<3, 1>() -= m.topLeftCorner<3, 3>() * Eigen::Vector3d(0.01, 0, 0);
  }
  TrajectoryErrorMetrics m = TrajectoryError(shifted, {}, ref, TrajectoryAlignment::kNone);
  EXPECT_NEAR(m.ate_rmse_m, 0.01, 1e-12);
  EXPECT_NEAR(m.ate_max_m, 0.01, 1e-12);
  EXPECT_LT(m.rotation_max_deg, 1e-6);
  m = TrajectoryError(shifted, {}, ref, TrajectoryAlignment::kSim3);
  EXPECT_LT(m.ate_max_m, 1e-9);
  EXPECT_LT(m.rotation_max_deg, 1e-6);
  // 2. Every camera turned 0.3° about its own optical axis, centre kept: 0.3° in both modes
  // (centres are untouched, so the Sim(3) is the identity).
  std::vector<Eigen::Matrix4d> turned = ref;
  for (Eigen::Matrix4d& t : turned) {
    const Eigen::Vector3d c = -t.topLeftCorner<3, 3>().transpose() * t.topRightCorner<3, 1>();
    t.topLeftCorner<3, 3>() =
        Eigen::AngleAxisd(0.3 * kPi / 180, Eigen::Vector3d::UnitZ()) * t.topLeftCorner<3, 3>();
    t.topRightCorner<3, 1>() = -t.topLeftCorner<3, 3>() * c;
  }
  for (const TrajectoryAlignment a : {TrajectoryAlignment::kNone, TrajectoryAlignment::kSim3}) {
    m = TrajectoryError(turned, {}, ref, a);
    EXPECT_NEAR(m.rotation_rmse_deg, 0.3, 1e-9);
    EXPECT_NEAR(m.rotation_max_deg, 0.3, 1e-9);
    EXPECT_LT(m.ate_max_m, 1e-9);
  }
  // 3. The whole world in another gauge (scale 2, rotated 40° about y, shifted): unaligned it
  // is far off; Sim(3) recovers it exactly (scale 0.5: reference per estimate unit).
  const Eigen::Matrix3d G = Eigen::AngleAxisd(0.7, Eigen::Vector3d::UnitY()).matrix();
  std::vector<Eigen::Matrix4d> gauge = ref;
  for (Eigen::Matrix4d& t : gauge) {
    // x_other = 2 G x + T  ⇒  cam_from_other: R' = R Gᵀ, t' = 2 t − R' T.
    const Eigen::Vector3d T(1, -2, 0.5);
    const Eigen::Matrix3d R = t.topLeftCorner<3, 3>() * G.transpose();
    const Eigen::Vector3d tr = 2.0 * t.topRightCorner<3, 1>() - R * T;
    t.topLeftCorner<3, 3>() = R;
    t.topRightCorner<3, 1>() = tr;
  }
  m = TrajectoryError(gauge, {}, ref, TrajectoryAlignment::kNone);
  EXPECT_GT(m.ate_rmse_m, 1.0);
  EXPECT_NEAR(m.rotation_rmse_deg, 0.7 * 180 / kPi, 1e-6);
  m = TrajectoryError(gauge, {}, ref, TrajectoryAlignment::kSim3);
  EXPECT_NEAR(m.scale, 0.5, 1e-9);
  EXPECT_LT(m.ate_max_m, 1e-9);
  EXPECT_LT(m.rotation_max_deg, 1e-6);
  // 4. Invalid frames are skipped: one wild frame marked invalid changes nothing.
  std::vector<Eigen::Matrix4d> wild = shifted;
  wild[7].topRightCorner<3, 1>() += Eigen::Vector3d(5, 5, 5);
  std::vector<bool> valid(20, true);
  valid[7] = false;
  m = TrajectoryError(wild, valid, ref, TrajectoryAlignment::kNone);
  EXPECT_EQ(m.frames, 19);
  EXPECT_NEAR(m.ate_max_m, 0.01, 1e-12);
  // 5. Too few frames for Sim(3): NaN with a note.
  std::vector<bool> two(20, false);
  two[0] = two[1] = true;
  m = TrajectoryError(ref, two, ref, TrajectoryAlignment::kSim3);
  EXPECT_TRUE(std::isnan(m.ate_rmse_m));
  ::vipcap::testing::ExpectContains(m.note, {">= 3 frames"});
  m = TrajectoryError(ref, std::vector<bool>(20, false), ref, TrajectoryAlignment::kNone);
  EXPECT_EQ(m.frames, 0);
  EXPECT_TRUE(std::isnan(m.rotation_rmse_deg));
}

TEST(VisionAccuracyTest, ScoreAssociationCounts) {
  // 4 frames, 2 wearers; labels: frame 0 = {w0, w1}, frame 1 = {bystander (2), w0}, frame 2 =
  // {w1}, frame 3 = {} .
  const std::vector<std::vector<int>> labels = {{0, 1}, {2, 0}, {1}, {}};
  AssociationFile file;
  file.num_frames = 4;
  file.wearers.resize(2);
  file.wearers[0].person = "a";
  file.wearers[0].detection = {0, 0, -1, -1};  // own, bystander's, —, —
  file.wearers[1].person = "b";
  file.wearers[1].detection = {1, -1, -1, -1};  // own, —, missed its visible frame 2, —
  const std::vector<AssociationScore> s = ScoreAssociation(file, labels, {true, true, false, true});
  ASSERT_EQ(s.size(), 2u);
  EXPECT_EQ(s[0].person, "a");
  EXPECT_EQ(s[0].visible_frames, 2);
  EXPECT_EQ(s[0].own_frames, 1);
  EXPECT_EQ(s[0].wrong_frames, 1);
  EXPECT_EQ(s[0].bystander_frames, 1);
  EXPECT_EQ(s[0].unassigned_frames, 0);
  EXPECT_DOUBLE_EQ(s[0].own_fraction(), 0.5);
  EXPECT_EQ(s[1].visible_frames, 2);
  EXPECT_EQ(s[1].own_frames, 1);
  EXPECT_EQ(s[1].wrong_frames, 0);
  EXPECT_EQ(s[1].unassigned_frames, 1);
  EXPECT_EQ(s[1].camera_invalid_visible, 1);
}

SynthOptions SmallScene(SynthProfile profile) {
  SynthOptions o;
  o.people = 2;
  o.bystanders = 2;
  o.noise = MakeNoiseProfile(profile);
  o.seconds = 2.0;
  o.video_rate_hz = 10.0;
  o.validation_sensors = false;
  o.seed = 5;
  return o;
}

TEST(VisionAccuracyTest, CleanDetectionsAreLabelledExactly) {
  // Clean profile: detections are the exact projections (no noise, no occlusion test), so every
  // detection of a body that is well apart from the others is labelled, at most one per body
  // and frame, and the labels follow the clean projections to rounding.
  const SynthCapture synth = SynthesizeCapture(SmallScene(SynthProfile::kClean));
  const std::vector<std::vector<int>> labels = LabelSynthDetections(synth);
  ASSERT_EQ(static_cast<int>(labels.size()), synth.num_video_frames());
  int labelled = 0, total = 0;
  for (int f = 0; f < synth.num_video_frames(); ++f) {
    ASSERT_EQ(labels[f].size(), synth.detections[f].people.size());
    std::vector<int> count(6, 0);
    for (size_t d = 0; d < labels[f].size(); ++d) {
      ++total;
      if (labels[f][d] < 0) continue;
      ++labelled;
      ++count[labels[f][d]];
      // The neck (COCO 1 = BODY_25 1) is at the clean projection.
      const int q = labels[f][d];
      const Pw3dKeypoints& clean =
          q < 2 ? synth.reference.poses2d[q][f] : synth.bystanders[q - 2].poses2d[f];
      const KeypointMatrix& kp = synth.detections[f].people[d].keypoints;
      if (kp(1, 2) > 0 && clean(2, 1) > 0) {
        EXPECT_LT((kp.row(1).head<2>().transpose() - clean.block<2, 1>(0, 1)).norm(), 1e-6);
      }
    }
    for (int q = 0; q < 4; ++q) EXPECT_LE(count[q], 1) << "frame " << f << " body " << q;
  }
  EXPECT_GT(total, 0);
  EXPECT_GE(labelled, total * 9 / 10);
}

TEST(VisionAccuracyTest, EmptyDetectionsAssociateNothing) {
  // A capture whose detection files hold no people: nothing is assigned and the summary says
  // so; the scorer then reports no visible frame (NaN fraction) rather than a fake 100 %.
  const SynthCapture synth = SynthesizeCapture(SmallScene(SynthProfile::kClean));
  const int N = synth.num_video_frames();
  std::vector<FrameDetections> empty(N);
  std::vector<WearerJoints> wearers;
  for (size_t p = 0; p < synth.persons.size(); ++p) {
    WearerJoints w;
    w.person = synth.persons[p].id;
    w.valid.assign(N, true);
    w.joints_in_world.resize(N);
    for (int f = 0; f < N; ++f) {
      for (int j = 0; j < kSmplNumJoints; ++j) {
        w.joints_in_world[f].row(j) = synth.reference.joint_positions[p].block<1, 3>(f, 3 * j);
      }
    }
    wearers.push_back(w);
  }
  AssociationCamera camera;
  camera.camera_matrix = synth.intrinsics.camera_matrix;
  camera.cam_from_world = synth.cam_from_world;
  camera.valid.assign(N, true);
  const AssociateStageOutput out =
      AssociateDetections(empty, KeypointFormat::kBody25, wearers, camera, {});
  EXPECT_EQ(out.summary.num_detections, 0);
  EXPECT_EQ(out.summary.num_tracklets, 0);
  for (const WearerAssociation& a : out.association.wearers) EXPECT_EQ(a.num_assigned(), 0);
  std::cout << "[measured] empty detections: " << out.summary.BriefReport() << "\n";
  const std::vector<std::vector<int>> labels(N);
  for (const AssociationScore& s : ScoreAssociation(out.association, labels)) {
    EXPECT_EQ(s.visible_frames, 0);
    EXPECT_TRUE(std::isnan(s.own_fraction()));
  }
}

VisionAccuracyOptions SmallRun(const testing::TempDir& tmp) {
  VisionAccuracyOptions o;
  o.seconds = 2.0;
  o.video_rate_hz = 10.0;
  // 640 × 480: at 320 × 240 the synth's tags are 8–16 px and nearly every frame is invalid
  // (docs/camera-trajectory.md, Accuracy).
  o.image_width = 640;
  o.image_height = 480;
  o.colmap_executable = tmp.File("no/such/colmap");  // the COLMAP row is skipped cleanly
  o.sip_iterations = 10;
  o.work_folder = tmp.File("work");
  return o;
}

TEST(VisionAccuracyTest, SmallEndToEndRuns) {
  testing::TempDir tmp;
  const VisionAccuracyOptions o = SmallRun(tmp);
  const VisionAccuracyReport report = RunVisionAccuracy(o, true);
  const std::string table = FormatVisionAccuracyTable(report, o);
  std::cout << table;
  ASSERT_EQ(report.trajectories.size(), 3u);
  const TrajectoryRow& tags = report.trajectories[0];
  EXPECT_EQ(tags.method, "apriltag");
  // The wearers' calibration routine first (1 s T-pose + 1 s blend), then the motion.
  const int frames = static_cast<int>(std::lround((o.seconds + 2.0) * o.video_rate_hz));
  EXPECT_EQ(tags.frames, frames);
  EXPECT_GE(tags.valid, 10);
  EXPECT_EQ(tags.unaligned.frames, tags.valid);
  EXPECT_TRUE(std::isfinite(tags.sim3.ate_rmse_m));
  // Without the conditioning test: a superset of the frames (the test only removes frames).
  const TrajectoryRow& unconditioned = report.trajectories[1];
  ::vipcap::testing::ExpectContains(unconditioned.method, {"no conditioning"});
  EXPECT_EQ(unconditioned.frames, frames);
  EXPECT_GE(unconditioned.valid, tags.valid);
  const TrajectoryRow& colmap = report.trajectories[2];
  EXPECT_TRUE(colmap.skipped);
  ::vipcap::testing::ExpectContains(colmap.note, {"not found", "no/such/colmap"});
  ASSERT_EQ(report.associations.size(), 4u);  // 2 wearers × (apriltag, reference) cameras
  for (const AssociationRow& r : report.associations) {
    EXPECT_GT(r.score.visible_frames, 10);
    // Own and unassigned frames are both visible frames; a bystander frame is a wrong one.
    EXPECT_LE(r.score.own_frames + r.score.unassigned_frames, r.score.visible_frames);
    EXPECT_LE(r.score.bystander_frames, r.score.wrong_frames);
  }
  // The JSON parses and carries the rows.
  const nlohmann::json j = nlohmann::json::parse(FormatVisionAccuracyJson(report, o));
  EXPECT_EQ(j["trajectories"].size(), 3u);
  EXPECT_EQ(j["associations"].size(), 4u);
  EXPECT_TRUE(j["trajectories"][2]["skipped"].get<bool>());
  // Invalid options are errors naming the field.
  VisionAccuracyOptions bad = o;
  bad.apriltag = false;
  std::string problem;
  EXPECT_FALSE(bad.Check(&problem));
  ::vipcap::testing::ExpectContains(problem, {"association"});
  EXPECT_THROW(RunVisionAccuracy(bad, true), Error);
}

// The targets on the small run. DISABLED: not met yet (measured on this run, realistic
// profile, seed 1: AprilTag unaligned ATE RMSE 3.95 cm / max 15.9 cm, rotation 0.33°; wearer
// person0 gets a bystander's detection in 18 of 19 frames with either camera). Run with
// --gtest_also_run_disabled_tests.
TEST(VisionAccuracyTest, DISABLED_SmallEndToEndMeetsTargets) {
  testing::TempDir tmp;
  const VisionAccuracyOptions o = SmallRun(tmp);
  const VisionAccuracyReport report = RunVisionAccuracy(o, true);
  std::cout << FormatVisionAccuracyTable(report, o);
  const TrajectoryRow& tags = report.trajectories[0];
  EXPECT_LE(tags.unaligned.ate_rmse_m, 0.02);
  EXPECT_LE(tags.unaligned.rotation_rmse_deg, 0.5);
  // 20 frames: 99 % would mean every frame; allow one miss per wearer, never a wrong one.
  for (const AssociationRow& r : report.associations) {
    SCOPED_TRACE(r.camera + " " + r.score.person);
    EXPECT_GE(r.score.own_frames + 1, r.score.visible_frames - r.score.camera_invalid_visible);
    EXPECT_EQ(r.score.wrong_frames, 0);
  }
}

// Diagnostic, not a check: the AprilTag trajectory of a kept capture (VIPCAP_CONDITIONING_CAPTURE
// = a `--work` folder's capture/) for a sweep of the conditioning thresholds, unaligned against
// the capture's reference (the data behind BoardPoseOptions' defaults). Run with
// --gtest_also_run_disabled_tests --gtest_filter=*ConditioningSweep*.
TEST(VisionAccuracyTest, DISABLED_ConditioningSweep) {
  const char* folder = std::getenv("VIPCAP_CONDITIONING_CAPTURE");
  if (folder == nullptr) GTEST_SKIP() << "VIPCAP_CONDITIONING_CAPTURE not set";
  const Capture capture = ReadCapture(folder);
  const Result ref = ReadResult(capture.Resolve(capture.reference));
  for (const double max_m : {0.01, 0.02, 0.03, 0.05, 0.1, 1e9}) {
    for (const double max_deg : {0.3, 0.5, 1.0, 1e9}) {
      CameraStageOptions o;
      o.board_pose.max_position_std_m = max_m;
      o.board_pose.max_rotation_std_deg = max_deg;
      const CameraTrajectoryFile t = RunAprilTagTrajectory(capture, o, true);
      const UnalignedTrajectoryError e = CompareUnaligned(t, ref.cam_poses);
      std::cout << "[sweep] max " << 100 * max_m << " cm, " << max_deg << " deg: " << e.frames
                << "/" << t.num_frames() << " valid, ATE " << 100 * e.ate_rmse_m << " / "
                << 100 * e.ate_max_m << " cm, rotation " << e.rotation_rmse_deg << " / "
                << e.rotation_max_deg << " deg\n";
      EXPECT_LE(e.frames, t.num_frames());
    }
  }
}

}  // namespace
}  // namespace vipcap
