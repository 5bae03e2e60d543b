// The camera stage on a synthetic capture with rendered AprilTag boards (datasets/synth/synth.h):
// trajectory vs the reference cam_from_world, masked frames, the trajectory file round trip.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <memory>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "core/error.h"
#include "datasets/formats/board.h"
#include "datasets/formats/capture.h"
#include "datasets/eval/evaluation.h"
#include "datasets/formats/result.h"
#include "datasets/synth/synth.h"
#include "pipeline/camera_stage.h"
#include "pipeline/camera_trajectory_io.h"
#include "test_util.h"

namespace vipcap {
namespace {

using testing::TempDir;

// One synthetic capture for the whole suite (rendering is the slow part): 2 s at 10 Hz.
class CameraStageTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    tmp_ = new TempDir();
    SynthOptions o;
    o.noise = MakeNoiseProfile(SynthProfile::kClean);
    o.seconds = 2.0;
    o.video_rate_hz = 10.0;
    o.image_width = 640;
    o.image_height = 480;
    o.validation_sensors = false;
    o.seed = 3;
    const SynthCapture synth = SynthesizeCapture(o);
    folder_ = new std::string(tmp_->File("capture"));
    WriteSynthCapture(synth, *folder_);
  }
  static void TearDownTestSuite() {
    delete folder_;
    delete tmp_;
  }
  static TempDir* tmp_;
  static std::string* folder_;
};
TempDir* CameraStageTest::tmp_ = nullptr;
std::string* CameraStageTest::folder_ = nullptr;

TEST_F(CameraStageTest, AprilTagTrajectoryMatchesReference) {
  const Capture capture = ReadCapture(*folder_);
  const CameraStageOutput out = RunCameraStage(capture, CameraStageOptions(), true);
  const CameraTrajectoryFile& t = out.trajectory;
  ASSERT_EQ(t.num_frames(), capture.video->num_frames);
  EXPECT_EQ(t.method, "apriltag");
  EXPECT_TRUE(t.metric);
  EXPECT_GE(t.num_valid(), t.num_frames() * 8 / 10) << out.summary.BriefReport();
  const Result ref = ReadResult(capture.Resolve(capture.reference));
  ASSERT_EQ(static_cast<int>(ref.cam_poses.size()), t.num_frames());
  // The board corners are in the world frame: the trajectory is compared as is (no alignment).
  const UnalignedTrajectoryError direct = CompareUnaligned(t, ref.cam_poses);
  // For reference, SE(3)-aligned (datasets/eval/evaluation.h). Over a 2 s arc the Umeyama rotation
  // fitted to mm-level centre noise tilts by ~0.5 deg, which lands in every orientation: this
  // is an artefact of aligning a short trajectory, so only its ATE is asserted.
  const CameraTrajectoryMetrics m = CameraTrajectoryError(
      CameraTrajectoryFromCamFromWorld(t.cam_from_world, t.valid), CameraTrajectoryFromCamFromWorld(ref.cam_poses, {}), false);
  ASSERT_TRUE(m.ok);
  std::cout << "[measured] apriltag " << out.summary.BriefReport() << "; unaligned over "
            << direct.frames << " frames: ATE RMSE " << direct.ate_rmse_m << " m (max "
            << direct.ate_max_m << "), rotation RMSE " << direct.rotation_rmse_deg << " deg (max "
            << direct.rotation_max_deg << "); SE(3)-aligned: ATE RMSE " << m.ate_rmse_m
            << " m, rotation RMSE " << m.rotation_error_rmse_deg << " deg\n";
  EXPECT_EQ(direct.frames, t.num_valid());
  EXPECT_LE(direct.ate_rmse_m, 0.02);          // the target
  EXPECT_LE(direct.rotation_rmse_deg, 0.5);    // the target
  EXPECT_LE(direct.ate_max_m, 0.05);
  EXPECT_LE(m.ate_rmse_m, 0.02);
  for (int f = 0; f < t.num_frames(); ++f) {
    if (t.valid[f]) {
      EXPECT_GE(t.num_tags[f], 2);
      EXPECT_LE(t.rms_px[f], 2.0);
    }
  }
  // The smoothing in time (on by default) against the per-frame board poses: same frames valid,
  // smaller error.
  EXPECT_NE(out.summary.smoothing.find("smoothed"), std::string::npos) << out.summary.BriefReport();
  CameraStageOptions raw_options;
  raw_options.smoothing.enabled = false;
  const CameraStageOutput raw = RunCameraStage(capture, raw_options, true);
  EXPECT_EQ(raw.trajectory.valid, t.valid);
  EXPECT_TRUE(raw.summary.smoothing.empty());
  const UnalignedTrajectoryError raw_error = CompareUnaligned(raw.trajectory, ref.cam_poses);
  std::cout << "[measured] per-frame poses: ATE RMSE " << raw_error.ate_rmse_m << " m, rotation RMSE "
            << raw_error.rotation_rmse_deg << " deg; smoothed " << direct.ate_rmse_m << " m, "
            << direct.rotation_rmse_deg << " deg\n";
  EXPECT_LT(direct.ate_rmse_m, raw_error.ate_rmse_m);  // 7.5 vs 8.0 mm: 20 frames at 10 Hz (the
  // demo at 30 Hz: 0.79 -> 0.38 cm; tests/vision/camera_smoothing_test.cc: 0.99 -> 0.42 cm)
  EXPECT_LT(direct.rotation_rmse_deg, raw_error.rotation_rmse_deg);
}

// A real board's corners are in its own frame, not F^G. Written in a tilted frame with the
// matching "up", the trajectory comes out gravity-aligned: the up direction seen from every
// camera is the reference's (its heading about gravity may differ; nothing needs it).
TEST_F(CameraStageTest, ABoardWithUpGivesAGravityAlignedTrajectory) {
  Capture capture = ReadCapture(*folder_);
  Board board = ReadCaptureBoard(capture);
  const Eigen::Matrix3d board_from_world =
      (Eigen::AngleAxisd(0.7, Eigen::Vector3d(0.3, 0.5, -0.8).normalized())).toRotationMatrix();
  for (BoardTag& tag : board.tags) {
    for (Eigen::Vector3d& c : tag.corners_in_board) c = board_from_world * c;
  }
  board.up_in_board = board_from_world * Eigen::Vector3d::UnitY();
  WriteBoardJson(tmp_->File("tilted_board.json"), board);
  capture.board = tmp_->File("tilted_board.json");
  const CameraTrajectoryFile t = RunCameraStage(capture, CameraStageOptions(), true).trajectory;
  EXPECT_TRUE(t.gravity_aligned);
  const Result ref = ReadResult(capture.Resolve(capture.reference));
  double worst_deg = 0.0;
  int n = 0;
  for (int f = 0; f < t.num_frames(); ++f) {
    if (!t.valid[f]) continue;
    const Eigen::Vector3d up = t.cam_from_world[f].topLeftCorner<3, 3>() * Eigen::Vector3d::UnitY();
    const Eigen::Vector3d truth = ref.cam_poses[f].topLeftCorner<3, 3>() * Eigen::Vector3d::UnitY();
    worst_deg = std::max(worst_deg, std::acos(std::min(1.0, up.dot(truth))) * 180.0 / M_PI);
    ++n;
  }
  EXPECT_GT(n, t.num_frames() / 2);
  EXPECT_LT(worst_deg, 1.0);
  // Without "up" the same frame stays the board's: tilted, and not claimed to be aligned.
  board.up_in_board.reset();
  WriteBoardJson(tmp_->File("tilted_board.json"), board);
  const CameraTrajectoryFile raw = RunCameraStage(capture, CameraStageOptions(), true).trajectory;
  EXPECT_FALSE(raw.gravity_aligned);
}

TEST_F(CameraStageTest, BlankFrameIsInvalid) {
  // A copy of the capture with frame 3 blanked (no tags): that frame invalid, the others not.
  TempDir tmp;
  const std::string copy = tmp.File("capture");
  std::filesystem::copy(*folder_, copy, std::filesystem::copy_options::recursive);
  const Capture capture = ReadCapture(copy);
  const cv::Mat blank(480, 640, CV_8UC1, cv::Scalar(128));
  ASSERT_TRUE(cv::imwrite(capture.VideoFramePath(3), blank));
  const CameraTrajectoryFile t = RunAprilTagTrajectory(capture, CameraStageOptions(), true);
  EXPECT_FALSE(t.valid[3]);
  EXPECT_EQ(t.num_tags[3], 0);
  EXPECT_TRUE(std::isnan(t.rms_px[3]));
  EXPECT_TRUE(t.cam_from_world[3].isIdentity(0.0));
  EXPECT_GE(t.num_valid(), 1);
}

TEST_F(CameraStageTest, ErrorsNameTheProblem) {
  TempDir tmp;
  const std::string copy = tmp.File("capture");
  std::filesystem::copy(*folder_, copy, std::filesystem::copy_options::recursive);
  Capture capture = ReadCapture(copy);
  Capture no_board = capture;
  no_board.board.clear();
  try {
    RunCameraStage(no_board, CameraStageOptions(), true);
    FAIL() << "no error";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("board"), std::string::npos) << e.what();
  }
  Capture no_camera = capture;
  no_camera.camera_intrinsics.clear();
  try {
    RunCameraStage(no_camera, CameraStageOptions(), true);
    FAIL() << "no error";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("camera"), std::string::npos) << e.what();
  }
  Capture no_video = capture;
  no_video.video.reset();
  EXPECT_THROW(RunCameraStage(no_video, CameraStageOptions(), true), InputError);
  // Every frame blank: no valid frame is an error, not an empty trajectory.
  const cv::Mat blank(480, 640, CV_8UC1, cv::Scalar(0));
  for (int f = 0; f < capture.video->num_frames; ++f) {
    ASSERT_TRUE(cv::imwrite(capture.VideoFramePath(f), blank));
  }
  try {
    RunCameraStage(capture, CameraStageOptions(), true);
    FAIL() << "no error";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("no valid camera pose"), std::string::npos) << e.what();
  }
}

// Failure modes a user meets, each one clear error naming the file.
TEST_F(CameraStageTest, TagsAbsentFromTheBoardIsNoValidFrame) {
  // board.json lists ids the video never shows (every id + 300): no frame has a usable tag.
  TempDir tmp;
  const std::string copy = tmp.File("capture");
  std::filesystem::copy(*folder_, copy, std::filesystem::copy_options::recursive);
  const Capture capture = ReadCapture(copy);
  Board board = ReadBoardJson(capture.Resolve(capture.board));
  for (BoardTag& tag : board.tags) tag.id += 300;
  WriteBoardJson(capture.Resolve(capture.board), board);
  try {
    RunCameraStage(capture, CameraStageOptions(), true);
    FAIL() << "no error";
  } catch (const InputError& e) {
    ::vipcap::testing::ExpectContains(e.what(),
                                      {capture.ManifestPath(), "no valid camera pose", "apriltag"});
  }
}

TEST_F(CameraStageTest, ColmapMissingIsAClearError) {
  TempDir tmp;
  const Capture capture = ReadCapture(*folder_);
  CameraStageOptions o;
  o.method = CameraMethod::kColmap;
  o.work_folder = tmp.File("colmap");
  o.colmap.colmap = tmp.File("no/such/colmap");
  try {
    RunCameraStage(capture, o, true);
    FAIL() << "no error";
  } catch (const Error& e) {
    ::vipcap::testing::ExpectContains(e.what(), {tmp.File("no/such/colmap"), "not found"});
  }
  // A colmap that fails at its first step: the step, its exit code and its log are named.
  const std::string fake = tmp.File("bin/colmap");
  std::filesystem::create_directories(tmp.File("bin"));
  std::ofstream(fake) << "#!/bin/sh\necho broken >&2\nexit 2\n";
  std::filesystem::permissions(fake, std::filesystem::perms::owner_all);
  o.colmap.colmap = fake;
  try {
    RunCameraStage(capture, o, true);
    FAIL() << "no error";
  } catch (const Error& e) {
    ::vipcap::testing::ExpectContains(
        e.what(), {"feature_extractor failed", "exit code 2", tmp.File("colmap/logs")});
  }
}

CameraTrajectoryFile MakeTrajectory() {
  CameraTrajectoryFile t;
  t.method = "colmap";
  t.metric = false;
  t.image_width = 640;
  t.image_height = 480;
  t.camera_matrix << 600.1, 0.25, 319.5, 0, 601.3, 239.5, 0, 0, 1;
  t.distortion.resize(5);
  t.distortion << 0.1, -0.01, 1e-4, -2e-4, 1.0 / 3.0;
  for (int f = 0; f < 3; ++f) {
    Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
    if (f != 1) {
      m.topLeftCorner<3, 3>() =
          Eigen::AngleAxisd(0.3 + f / 7.0, Eigen::Vector3d(1, 2, 3).normalized()).matrix();
      m.topRightCorner<3, 1>() << 0.1 * f + 1.0 / 3.0, -2.0 / 7.0, 3.5;
    }
    t.cam_from_world.push_back(m);
    t.valid.push_back(f != 1);
    t.rms_px.push_back(f == 1 ? std::nan("") : 0.1 + f / 3.0);
    t.num_tags.push_back(f == 1 ? 0 : 4 + f);
  }
  return t;
}

TEST(CameraTrajectoryIoTest, RoundTripIsExact) {
  TempDir tmp;
  CameraTrajectoryFile t = MakeTrajectory();
  t.gravity_aligned = true;
  const std::string path = tmp.File("camera_trajectory.json");
  WriteCameraTrajectory(path, t);
  const CameraTrajectoryFile r = ReadCameraTrajectory(path);
  EXPECT_EQ(r.method, t.method);
  EXPECT_EQ(r.metric, t.metric);
  EXPECT_TRUE(r.gravity_aligned);
  EXPECT_EQ(r.image_width, t.image_width);
  EXPECT_EQ(r.image_height, t.image_height);
  EXPECT_EQ(r.camera_matrix, t.camera_matrix);
  EXPECT_EQ(r.distortion, t.distortion);
  ASSERT_EQ(r.num_frames(), t.num_frames());
  for (int f = 0; f < t.num_frames(); ++f) {
    EXPECT_EQ(r.cam_from_world[f], t.cam_from_world[f]) << f;
    EXPECT_EQ(r.valid[f], t.valid[f]);
    EXPECT_EQ(r.num_tags[f], t.num_tags[f]);
    if (std::isnan(t.rms_px[f])) {
      EXPECT_TRUE(std::isnan(r.rms_px[f]));
    } else {
      EXPECT_EQ(r.rms_px[f], t.rms_px[f]);
    }
  }
  EXPECT_EQ(r.num_valid(), 2);
}

void ExpectReadError(const std::string& text, const std::string& needle) {
  TempDir tmp;
  const std::string path = tmp.File("t.json");
  std::ofstream(path) << text;
  try {
    ReadCameraTrajectory(path);
    FAIL() << "no error for " << needle;
  } catch (const InputError& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find(path), std::string::npos) << what;
    EXPECT_NE(what.find(needle), std::string::npos) << what;
  }
}

TEST(CameraTrajectoryIoTest, MalformedNamesTheKey) {
  TempDir tmp;
  const std::string path = tmp.File("ok.json");
  WriteCameraTrajectory(path, MakeTrajectory());
  std::ifstream in(path);
  const std::string good((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  auto replace = [&](const std::string& from, const std::string& to) {
    std::string s = good;
    const size_t at = s.find(from);
    EXPECT_NE(at, std::string::npos) << from;
    return s.replace(at, from.size(), to);
  };
  ExpectReadError(replace("\"method\": \"colmap\"", "\"method\": \"sfm\""), "method");
  ExpectReadError(replace("\"image_width\": 640", "\"image_width\": \"640\""), "image_width");
  ExpectReadError(replace("\"num_tags\": 0", "\"num_tags\": 0.5"), "frames[1].num_tags");
  ExpectReadError(replace("\"metric\": false,", "\"metric\": false, \"metrc\": 1,"), "metrc");
  ExpectReadError(replace("\"gravity_aligned\": false", "\"gravity_aligned\": \"yes\""), "gravity_aligned");
  ExpectReadError(replace("\"frame\": 2", "\"frame\": 5"), "frames[2].frame");
  ExpectReadError(replace("\"format\": \"vipcap-camera-trajectory\",", ""), "format");
  ExpectReadError(good.substr(0, good.size() / 2), "invalid JSON");
}

// A text model of the capture's frames as COLMAP would give it in its own gauge: world_from_colmap
// = (scale 1/0.07, a rotation, an offset), and, when `twist_deg` != 0, every orientation turned
// by that angle about one camera axis while the centres stay (a "twisted" model).
void WriteGaugeModel(const Capture& capture, const std::vector<Eigen::Matrix4d>& cam_from_world,
                     double twist_deg, const std::string& folder) {
  const double s = 1.0 / 0.07;  // metres per COLMAP unit
  const Eigen::Matrix3d Rg = Eigen::AngleAxisd(0.7, Eigen::Vector3d(0.2, -1, 0.4).normalized())
                                 .matrix();
  const Eigen::Vector3d T(0.3, -1.2, 2.0);
  const Eigen::Matrix3d Q =
      Eigen::AngleAxisd(twist_deg * M_PI / 180.0, Eigen::Vector3d(0.3, 1, 0.1).normalized())
          .matrix();
  std::filesystem::create_directories(folder);
  std::ofstream(folder + "/cameras.txt") << "1 PINHOLE 640 480 500 500 320 240\n";
  std::ofstream(folder + "/points3D.txt");
  std::ofstream images(folder + "/images.txt");
  images.precision(17);
  const std::string image_folder =
      std::filesystem::path(capture.VideoFramePath(0)).parent_path().string();
  for (int f = 0; f < static_cast<int>(cam_from_world.size()); ++f) {
    const Eigen::Matrix3d R = cam_from_world[f].topLeftCorner<3, 3>();
    const Eigen::Vector3d t = cam_from_world[f].topRightCorner<3, 1>();
    const Eigen::Matrix3d R1 = R * Rg;  // cam_from_colmap: x = R (s Rg y + T) + t, over s
    const Eigen::Vector3d c = -R1.transpose() * ((R * T + t) / s);
    const Eigen::Matrix3d R2 = Q * R1;
    const Eigen::Quaterniond q(R2);
    const Eigen::Vector3d t2 = -R2 * c;
    images << f + 1 << " " << q.w() << " " << q.x() << " " << q.y() << " " << q.z() << " "
           << t2.x() << " " << t2.y() << " " << t2.z() << " 1 "
           << std::filesystem::path(capture.VideoFramePath(f)).lexically_relative(image_folder)
                  .generic_string()
           << "\n\n";
  }
}

TEST_F(CameraStageTest, TwistedColmapModelIsMappedAgain) {
  // A fake colmap: the extractor creates the database, the mapper copies models/seed<N> (its
  // --random_seed) into the output. Seeds 0 and 1 give twisted models, seed 2 the right one.
  TempDir tmp;
  const Capture capture = ReadCapture(*folder_);
  const Result ref = ReadResult(capture.Resolve(capture.reference));
  WriteGaugeModel(capture, ref.cam_poses, 125.0, tmp.File("models/seed0"));
  WriteGaugeModel(capture, ref.cam_poses, 60.0, tmp.File("models/seed1"));
  WriteGaugeModel(capture, ref.cam_poses, 0.0, tmp.File("models/seed2"));
  const std::string fake = tmp.File("bin/colmap");
  std::filesystem::create_directories(tmp.File("bin"));
  std::ofstream(fake) << "#!/bin/sh\nprev=''; out=''; db=''; seed=0\n"
                         "for a in \"$@\"; do\n"
                         "  [ \"$prev\" = --output_path ] && out=\"$a\"\n"
                         "  [ \"$prev\" = --database_path ] && db=\"$a\"\n"
                         "  [ \"$prev\" = --random_seed ] && seed=\"$a\"\n"
                         "  prev=\"$a\"\n"
                         "done\n"
                         "[ \"$1\" = feature_extractor ] && : > \"$db\"\n"
                         "[ \"$1\" = mapper ] || exit 0\n"
                         "[ -d '" << tmp.File("models") << "'/seed$seed ] || exit 3\n"
                         "mkdir -p \"$out/0\" && cp '" << tmp.File("models") << "'/seed$seed/* \"$out/0/\"\n";
  std::filesystem::permissions(fake, std::filesystem::perms::owner_all);
  CameraStageOptions o;
  o.method = CameraMethod::kColmap;
  o.colmap.colmap = fake;

  // No retry: the 125 deg twist leaves no positive scale: an error naming the capture.
  o.colmap_retries = 0;
  o.work_folder = tmp.File("work0");
  try {
    RunCameraStage(capture, o, true);
    FAIL() << "no error";
  } catch (const InputError& e) {
    ::vipcap::testing::ExpectContains(e.what(), {"capture.json", "scale <= 0", "1 mapper runs"});
  }

  // Two retries: seed 1 is twisted too, seed 2 fits; it is the one kept.
  o.colmap_retries = 2;
  o.work_folder = tmp.File("work2");
  const CameraStageOutput out = RunCameraStage(capture, o, true);
  EXPECT_EQ(out.summary.colmap_mapper_runs, 3) << out.summary.BriefReport();
  EXPECT_LT(out.summary.alignment_rmse_m, 0.015) << out.summary.BriefReport();  // board noise
  EXPECT_EQ(out.summary.note, "");
  EXPECT_TRUE(out.trajectory.metric);
  EXPECT_EQ(out.trajectory.num_valid(), out.trajectory.num_frames());
  const UnalignedTrajectoryError direct = CompareUnaligned(out.trajectory, ref.cam_poses);
  EXPECT_LT(direct.ate_rmse_m, 0.015);  // the board poses' own error (~6 mm on this clip)
  EXPECT_LT(direct.rotation_rmse_deg, 0.5);
  // Retry k: seed + k, initial-pair angle 4° × 2^k.
  ::vipcap::testing::ExpectContains(::vipcap::testing::ReadFileBytes(tmp.File("work2/logs/3_mapper_retry2.log")),
                                    {"--random_seed 2", "--Mapper.init_min_tri_angle 16",
                                     tmp.File("work2/retry2/sparse")});
  ::vipcap::testing::ExpectContains(::vipcap::testing::ReadFileBytes(tmp.File("work2/logs/3_mapper_retry1.log")),
                                    {"--random_seed 1", "--Mapper.init_min_tri_angle 8"});
  EXPECT_TRUE(std::filesystem::exists(tmp.File("work2/retry1/sparse/0/images.txt")));
  // A retry whose mapper fails (seed 1: exit 3) is skipped; the next one fits.
  std::filesystem::rename(tmp.File("models/seed1"), tmp.File("models/seed1_off"));
  o.work_folder = tmp.File("work2b");
  const CameraStageOutput skipped = RunCameraStage(capture, o, true);
  EXPECT_EQ(skipped.summary.colmap_mapper_runs, 3);
  EXPECT_LT(skipped.summary.alignment_rmse_m, 0.015) << skipped.summary.BriefReport();
  std::filesystem::rename(tmp.File("models/seed1_off"), tmp.File("models/seed1"));
  // One retry: both models twisted; the one that fits at all (60 deg) is kept, with a warning.
  o.colmap_retries = 1;
  o.work_folder = tmp.File("work1");
  const CameraStageOutput best = RunCameraStage(capture, o, true);
  EXPECT_EQ(best.summary.colmap_mapper_runs, 2);
  EXPECT_GT(best.summary.alignment_rmse_m, 0.05) << best.summary.BriefReport();
  ::vipcap::testing::ExpectContains(best.summary.note, {"twisted", "after 2 mapper runs"});
}

// COLMAP takes ~75-140 s on these 20 frames with 2 cores, and on this clip it sometimes
// reconstructs a twisted model (orientations ~125° off, centre fit 0.25 m; COLMAP's multi-
// threaded matching is not deterministic), which the stage maps again
// (docs/camera-trajectory.md, "COLMAP in the test process").
TEST_F(CameraStageTest, ColmapAlignedToAprilTag) {
  // 80–600 s. COLMAP's matching is multi-threaded and not deterministic; a twisted model of this
  // clip (up to half the mappings of some databases) is mapped again (CameraStageOptions::colmap_retries).
  // Gated again (2026-12-22): in a fresh clone's `make test` all 6 mapper runs of one database
  // were twisted (608 s, 0.25 m / 126°), so in the default suite it made CI fail at random. The
  // retry logic itself is tested deterministically by TwistedColmapModelIsMappedAgain (a fake
  // colmap); the real COLMAP runs in CI on the Lund photos (ColmapRunnerTest).
  if (std::getenv("VIPCAP_SLOW_TESTS") == nullptr || FindExecutable("colmap").empty()) {
    GTEST_SKIP() << "slow and not deterministic (COLMAP may end twisted on this clip after every "
                    "retry): set VIPCAP_SLOW_TESTS=1 (needs colmap on PATH)";
  }
  TempDir tmp;
  const Capture capture = ReadCapture(*folder_);
  CameraStageOptions o;
  o.method = CameraMethod::kColmap;
  o.work_folder = tmp.File("colmap");
  // On some databases of this clip up to half the mappings are twisted (4 of 8 on one): five
  // retries make a failure of the test unlikely (~1.5 % on such a database) where the default
  // three leave ~6 %.
  o.colmap_retries = 5;
  const CameraStageOutput out = RunCameraStage(capture, o, true);
  EXPECT_TRUE(out.trajectory.metric);
  const Result ref = ReadResult(capture.Resolve(capture.reference));
  const CameraTrajectoryMetrics m =
      CameraTrajectoryError(CameraTrajectoryFromCamFromWorld(out.trajectory.cam_from_world, out.trajectory.valid),
                            CameraTrajectoryFromCamFromWorld(ref.cam_poses, {}), false);
  ASSERT_TRUE(m.ok);
  const UnalignedTrajectoryError direct = CompareUnaligned(out.trajectory, ref.cam_poses);
  std::cout << "[measured] colmap " << out.summary.BriefReport() << "; unaligned ATE RMSE "
            << direct.ate_rmse_m << " m, rotation RMSE " << direct.rotation_rmse_deg
            << " deg; SE(3)-aligned ATE RMSE " << m.ate_rmse_m << " m, rotation RMSE "
            << m.rotation_error_rmse_deg << " deg\n";
  EXPECT_LE(direct.ate_rmse_m, 0.05);
  EXPECT_LE(direct.rotation_rmse_deg, 1.0);
  EXPECT_LE(m.ate_rmse_m, 0.05);
  EXPECT_LE(m.rotation_error_rmse_deg, 1.0);
}

}  // namespace
}  // namespace vipcap
