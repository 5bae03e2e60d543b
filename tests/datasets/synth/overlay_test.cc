// The overlay outputs of `vipcap run --overlay`: per-frame reprojection RMS against a hand-built
// Result whose detections are the projected fitted joints plus known offsets, the residual
// plot PNG, and the overlay video (frame count, rate, the skeleton drawn in the person's colour
// at the projected joints, nothing drawn where the camera is invalid, the mesh).
#include "datasets/synth/overlay.h"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/videoio.hpp>

#include "body/builtin_model.h"
#include "body/lbs.h"
#include "core/error.h"
#include "datasets/formats/openpose.h"
#include "datasets/synth/render.h"
#include "tests/test_util.h"

namespace vipcap {
namespace {

using testing::TempDir;

constexpr int kWidth = 320, kHeight = 240;
constexpr int kFrames = 4;
const cv::Vec3b kBackground(128, 128, 128);

Eigen::Matrix3d TestK() {
  Eigen::Matrix3d K;
  K << 250, 0, 160, 0, 250, 120, 0, 0, 1;
  return K;
}

Eigen::Vector2d ProjectPinhole(const Eigen::Matrix4d& cam_from_world, const Eigen::Vector3d& x) {
  const Eigen::Vector3d c = cam_from_world.topLeftCorner<3, 3>() * x + cam_from_world.topRightCorner<3, 1>();
  const Eigen::Vector3d q = TestK() * (c / c.z());
  return q.head<2>();
}

// Known per-frame offset of every used detection from its projected joint (px), and the RMS
// that gives: frame 0 (12, 16) → 20; frame 1 alternating (0, ±6) → 6; frame 2: camera invalid;
// frame 3: no detection.
Eigen::Vector2d Offset(int frame, int keypoint) {
  if (frame == 1) return Eigen::Vector2d(0.0, keypoint % 2 == 0 ? 6.0 : -6.0);
  return Eigen::Vector2d(12.0, 16.0);
}

// One person of the builtin model in its rest pose, 3 m in front of a camera on +z looking at
// it (the body faces +z), moving 5 cm along x per frame; video frames are every second 60 Hz
// frame (30 Hz).
Result MakeTestResult() {
  const BodyModel& model = BuiltinBodyModel();
  Result r;
  r.sequence = "overlay_test";
  r.genders = {"n"};
  r.betas = Eigen::MatrixXd::Zero(1, kSmplNumBetas);
  PoseMatrix poses = PoseMatrix::Zero(kFrames, kSmplNumPoseParams);
  PoseMatrix poses60 = PoseMatrix::Zero(2 * kFrames, kSmplNumPoseParams);
  RowMatrixX3d trans(kFrames, 3), trans60(2 * kFrames, 3);
  JointPositionMatrix joints(kFrames, 3 * kSmplNumJoints);
  for (int f = 0; f < 2 * kFrames; ++f) trans60.row(f) << 0.025 * f, 0.0, 0.0;
  for (int i = 0; i < kFrames; ++i) {
    trans.row(i) = trans60.row(2 * i);
    const BodyEvaluation e = EvaluateBody(model, poses.row(i).transpose(),
                                          Eigen::VectorXd::Zero(kSmplNumBetas), trans.row(i).transpose());
    for (int j = 0; j < kSmplNumJoints; ++j) joints.row(i).segment<3>(3 * j) = e.joints.row(j);
    r.cam_poses.push_back(CamFromWorldLookingAt({0.0, 0.0, 3.0}, {0.0, 0.0, 0.0}));
    r.img_frame_ids.push_back(2 * i);
  }
  r.poses = {poses};
  r.trans = {trans};
  r.poses_60Hz = {poses60};
  r.trans_60Hz = {trans60};
  r.joint_positions = {joints};
  r.cam_intrinsics = TestK();
  std::vector<Pw3dKeypoints> kp(kFrames, Pw3dKeypoints::Zero());
  for (int i = 0; i < 3; ++i) {  // frame 3: no detection
    for (int k = 0; k < kPw3dNumKeypoints; ++k) {
      const int j = KeypointToSmplJoint(KeypointFormat::kCoco18, k);
      if (j < 0) {
        // Keypoints without an SMPL joint (nose, eyes, ears) must not count.
        kp[i].col(k) << 3.0, 3.0, 1.0;
        continue;
      }
      const Eigen::Vector2d px =
          ProjectPinhole(r.cam_poses[i], joints.row(i).segment<3>(3 * j).transpose()) + Offset(i, k);
      kp[i].col(k) << px.x(), px.y(), 0.9;
    }
  }
  // A keypoint (RWrist) below the confidence threshold, far off: ignored.
  kp[0].col(4) << 0.0, 0.0, 0.5 * kOverlayMinKeypointConfidence;
  r.poses2d = {kp};
  r.campose_valid = {{true, true, false, true}};
  std::string problem;
  EXPECT_TRUE(r.Check(&problem)) << problem;
  return r;
}

Eigen::Vector2d JointPixel(const Result& r, int frame, int joint) {
  return ProjectPinhole(r.cam_poses[frame], r.joint_positions[0].row(frame).segment<3>(3 * joint).transpose());
}

std::vector<std::string> WriteGreyFrames(const TempDir& dir, int n) {
  std::vector<std::string> paths;
  const cv::Mat grey(kHeight, kWidth, CV_8UC3, cv::Scalar(kBackground[0], kBackground[1], kBackground[2]));
  for (int i = 0; i < n; ++i) {
    paths.push_back(dir.File("frame" + std::to_string(i) + ".png"));
    EXPECT_TRUE(cv::imwrite(paths.back(), grey));
  }
  return paths;
}

std::vector<cv::Mat> ReadVideo(const std::string& path, double* fps = nullptr) {
  cv::VideoCapture cap(path);
  EXPECT_TRUE(cap.isOpened()) << path;
  if (fps) *fps = cap.get(cv::CAP_PROP_FPS);
  std::vector<cv::Mat> frames;
  cv::Mat f;
  while (cap.read(f)) frames.push_back(f.clone());
  return frames;
}

// Mean colour of the 3×3 pixels around a (rounded) pixel.
cv::Vec3d MeanAround(const cv::Mat& image, const Eigen::Vector2d& px) {
  const int x = static_cast<int>(std::lround(px.x())), y = static_cast<int>(std::lround(px.y()));
  const cv::Scalar m = cv::mean(image(cv::Rect(x - 1, y - 1, 3, 3)));
  return cv::Vec3d(m[0], m[1], m[2]);
}

double MaxChannelDiff(const cv::Vec3d& a, const std::array<int, 3>& b) {
  return std::max({std::abs(a[0] - b[0]), std::abs(a[1] - b[1]), std::abs(a[2] - b[2])});
}
std::array<int, 3> Bgr(const cv::Vec3b& v) { return {v[0], v[1], v[2]}; }

TEST(Overlay, PerFrameReprojectionRmsIsTheKnownOffsets) {
  const Result r = MakeTestResult();
  const auto rms = PerFrameReprojectionRms(r);
  ASSERT_EQ(rms.size(), 1u);
  ASSERT_EQ(rms[0].size(), static_cast<size_t>(kFrames));
  EXPECT_NEAR(rms[0][0], 20.0, 1e-9);  // |(12, 16)|, the nose/eyes/ears and the low-confidence one ignored
  EXPECT_NEAR(rms[0][1], 6.0, 1e-9);   // every offset has length 6
  EXPECT_TRUE(std::isnan(rms[0][2]));  // campose_valid = 0
  EXPECT_TRUE(std::isnan(rms[0][3]));  // no detection
  // With frame_valid = 0 the frame is undefined too.
  Result masked = r;
  masked.frame_valid = {{false, true, true, true}};
  EXPECT_TRUE(std::isnan(PerFrameReprojectionRms(masked)[0][0]));
  EXPECT_NEAR(PerFrameReprojectionRms(masked)[0][1], 6.0, 1e-9);
  // Threshold 0: the low-confidence keypoint (RWrist, at pixel (0, 0)) now counts.
  const auto all = PerFrameReprojectionRms(r, 0.0);
  EXPECT_GT(all[0][0], 25.0);
}

TEST(Overlay, VideoRateFromTheFrameIds) {
  Result r = MakeTestResult();
  EXPECT_DOUBLE_EQ(OverlayVideoRateHz(r), 30.0);  // every second 60 Hz frame
  r.img_frame_ids = {0, 1, 2, 3};
  EXPECT_DOUBLE_EQ(OverlayVideoRateHz(r), 60.0);
}

TEST(Overlay, OptionsCheck) {
  OverlayOptions o;
  std::string problem;
  EXPECT_TRUE(o.Check(&problem)) << problem;
  o.mesh_alpha = 1.5;
  EXPECT_FALSE(o.Check(&problem));
  EXPECT_NE(problem.find("mesh_alpha"), std::string::npos);
  o = OverlayOptions();
  o.video_codec = "MJPEG";
  EXPECT_FALSE(o.Check(&problem));
  o = OverlayOptions();
  o.distortion = {0.1, 0.0, 0.0};
  EXPECT_FALSE(o.Check(&problem));
  o = OverlayOptions();
  o.max_frames = -1;
  EXPECT_FALSE(o.Check(&problem));
}

TEST(Overlay, ResidualPlotIsAPngOfTheDocumentedSizeWithTheLine) {
  TempDir dir;
  const Result r = MakeTestResult();
  const std::string out = dir.File("residuals.png");
  WriteResidualPlot(r, out);
  const cv::Mat img = cv::imread(out, cv::IMREAD_COLOR);
  ASSERT_FALSE(img.empty());
  EXPECT_EQ(img.cols, kResidualPlotWidth);
  EXPECT_EQ(img.rows, kResidualPlotHeight);
  // The person's line (and legend) is drawn in its colour.
  const std::array<int, 3> c = OverlayPersonColorBgr(0);
  int n = 0;
  for (int y = 0; y < img.rows; ++y) {
    for (int x = 0; x < img.cols; ++x) n += MaxChannelDiff(cv::Vec3d(img.at<cv::Vec3b>(y, x)), c) < 10;
  }
  EXPECT_GT(n, 200);
  // Nothing defined at all still writes a plot.
  Result none = r;
  none.campose_valid[0].assign(kFrames, false);
  WriteResidualPlot(none, dir.File("none.png"));
  EXPECT_FALSE(cv::imread(dir.File("none.png")).empty());
  // No temporary files left behind.
  int files = 0;
  for (const auto& e : std::filesystem::directory_iterator(dir.path())) files += e.is_regular_file();
  EXPECT_EQ(files, 2);
}

TEST(Overlay, VideoHasTheFramesTheSkeletonInThePersonsColourAndNoBodyWithoutCamera) {
  TempDir dir;
  const Result r = MakeTestResult();
  const std::vector<std::string> frames = WriteGreyFrames(dir, kFrames);
  const std::string out = dir.File("overlay.avi");
  WriteOverlayVideo(frames, r, {&BuiltinBodyModel()}, out, OverlayOptions(), /*quiet=*/true);
  EXPECT_FALSE(std::filesystem::exists(out + ".tmp.avi"));
  double fps = 0;
  const std::vector<cv::Mat> video = ReadVideo(out, &fps);
  ASSERT_EQ(video.size(), static_cast<size_t>(kFrames));
  EXPECT_NEAR(fps, 30.0, 1e-6);
  EXPECT_EQ(video[0].cols, kWidth);
  EXPECT_EQ(video[0].rows, kHeight);
  const std::array<int, 3> color = OverlayPersonColorBgr(0);
  for (int joint : {kLeftWrist, kRightWrist, kLeftKnee, kRightAnkle}) {
    SCOPED_TRACE(SmplJointNames()[joint]);
    for (int i : {0, 1, 3}) {
      SCOPED_TRACE(i);
      // MJPG: lossy, chroma subsampled; the joint disc's centre stays near the colour.
      EXPECT_LT(MaxChannelDiff(MeanAround(video[i], JointPixel(r, i, joint)), color), 45);
    }
    // Frame 2 has no valid camera: the background shows at the joint.
    EXPECT_LT(MaxChannelDiff(MeanAround(video[2], JointPixel(r, 2, joint)), Bgr(kBackground)), 12);
  }
  // max_frames.
  OverlayOptions two;
  two.max_frames = 2;
  two.fps = 12.5;
  WriteOverlayVideo(frames, r, {&BuiltinBodyModel()}, dir.File("two.avi"), two, true);
  double fps2 = 0;
  EXPECT_EQ(ReadVideo(dir.File("two.avi"), &fps2).size(), 2u);
  EXPECT_NEAR(fps2, 12.5, 1e-6);
}

TEST(Overlay, MeshIsBlendedOverTheBodyOnly) {
  TempDir dir;
  const Result r = MakeTestResult();
  const std::vector<std::string> frames = WriteGreyFrames(dir, kFrames);
  OverlayOptions o;
  o.draw_skeleton = false;
  o.draw_detections = false;
  o.mesh_alpha = 0.6;
  WriteOverlayVideo(frames, r, {&BuiltinBodyModel()}, dir.File("mesh.avi"), o, true);
  const std::vector<cv::Mat> video = ReadVideo(dir.File("mesh.avi"));
  ASSERT_EQ(video.size(), static_cast<size_t>(kFrames));
  // The belly (between pelvis and spine1) is covered by the mesh: tinted away from grey, towards
  // the person's colour (red dominates: B, G lower than R).
  for (int i : {0, 1, 3}) {
    const Eigen::Vector2d belly = 0.5 * (JointPixel(r, i, kPelvis) + JointPixel(r, i, kSpine1));
    const cv::Vec3d c = MeanAround(video[i], belly);
    EXPECT_GT(MaxChannelDiff(c, Bgr(kBackground)), 25) << "frame " << i;
    EXPECT_GT(c[2], c[0] + 20) << "frame " << i;
    // Far from the body (the image corner below the text) the frame is unchanged.
    EXPECT_LT(MaxChannelDiff(MeanAround(video[i], {kWidth - 10.0, kHeight - 10.0}), Bgr(kBackground)), 12);
  }
  const Eigen::Vector2d belly2 = 0.5 * (JointPixel(r, 2, kPelvis) + JointPixel(r, 2, kSpine1));
  EXPECT_LT(MaxChannelDiff(MeanAround(video[2], belly2), Bgr(kBackground)), 12);
}

TEST(Overlay, VideoErrorsNameTheProblem) {
  TempDir dir;
  const Result r = MakeTestResult();
  std::vector<std::string> frames = WriteGreyFrames(dir, kFrames);
  frames[1] = dir.File("missing.png");
  const std::string out = dir.File("bad.avi");
  testing::ExpectContains(
      testing::InputErrorOf([&] { WriteOverlayVideo(frames, r, {&BuiltinBodyModel()}, out); }),
      {"missing.png", "frame 1"});
  EXPECT_FALSE(std::filesystem::exists(out));
  EXPECT_FALSE(std::filesystem::exists(out + ".tmp.avi"));
  EXPECT_THROW(WriteOverlayVideo(frames, r, {}, out), Error);  // one model per person
  EXPECT_THROW(WriteOverlayVideo({frames[0]}, r, {&BuiltinBodyModel()}, out), Error);  // too few
}

}  // namespace
}  // namespace vipcap
