// Camera intrinsics from an AprilTag grid (calib/camera_calibration.h, board kAprilTagGrid) on
// views rendered by datasets/synth/render.h: a 6×5 tag36h11 grid (datasets/formats/board.h MakeGridBoard) on
// a white plate, seen through a known K with mild barrel distortion from 8 poses, plus one
// view with the board partly out of the frame (used: partial boards are the point of tag grids)
// and one with the board almost entirely out of the frame (rejected, with the reason). Here in
// tests/pipeline because it needs datasets' renderer, which calib cannot link.
#include <gtest/gtest.h>

#include <cmath>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "calib/camera_calibration.h"
#include "datasets/formats/board.h"
#include "datasets/formats/camera_yaml.h"
#include "datasets/synth/render.h"
#include "test_util.h"

namespace vipcap {
namespace {

using testing::ExpectContains;
using testing::TempDir;

constexpr double kDegToRad = M_PI / 180.0;

BoardGrid Grid() {
  BoardGrid g;
  g.cols = 6;
  g.rows = 5;
  g.tag_size_m = 0.04;
  g.spacing_m = 0.01;
  return g;
}

CameraCalibrationOptions TagOptions() {
  CameraCalibrationOptions o;
  o.board = CalibrationBoardKind::kAprilTagGrid;
  o.tag_cols = 6;
  o.tag_rows = 5;
  o.tag_size_m = 0.04;
  o.tag_spacing_m = 0.01;
  return o;
}

CameraIntrinsics TrueCamera() {
  CameraIntrinsics c;
  c.image_width = 640;
  c.image_height = 480;
  c.camera_matrix << 520.0, 0.0, 322.0, 0.0, 515.0, 238.0, 0.0, 0.0, 1.0;
  c.distortion = Eigen::VectorXd::Zero(5);
  c.distortion[0] = -0.08;  // mild barrel distortion
  c.distortion[1] = 0.02;
  return c;
}

// The world is the board frame (x along a row, y down, z into the board): tags, and a white
// one-sided plate behind them (2 modules of margin), all facing −z.
Scene BoardScene(const Board& board) {
  Scene scene;
  for (const BoardTag& tag : board.tags) {
    scene.quads.push_back(TagQuad(board.family, tag.id, tag.corners_in_board, 8));
  }
  const double margin = 2 * board.tag_size_m / 8.0;  // tag36h11: 8 modules at the border
  const BoardGrid g = Grid();
  const double w = g.cols * g.tag_size_m + (g.cols - 1) * g.spacing_m;
  const double h = g.rows * g.tag_size_m + (g.rows - 1) * g.spacing_m;
  TexturedQuad plate;
  plate.origin = Eigen::Vector3d(-margin, -margin, 0.0);
  plate.u_axis = Eigen::Vector3d(w + 2 * margin, 0, 0);
  plate.v_axis = Eigen::Vector3d(0, h + 2 * margin, 0);
  plate.texture = cv::Mat(8, 8, CV_8UC1, cv::Scalar(255));
  plate.layer = 1;
  plate.two_sided = false;
  scene.quads.push_back(plate);
  for (TexturedQuad& q : scene.quads) BuildMipmaps(&q);
  return scene;
}

// cam_from_board: rotation Rx(ax) Ry(ay) Rz(az) (deg), the board centre at (ox, oy, d) in the
// camera (m).
Eigen::Matrix4d Pose(double ax, double ay, double az, double ox, double oy, double d) {
  const BoardGrid g = Grid();
  const Eigen::Vector3d centre(0.5 * (g.cols * (g.tag_size_m + g.spacing_m) - g.spacing_m),
                               0.5 * (g.rows * (g.tag_size_m + g.spacing_m) - g.spacing_m), 0.0);
  const Eigen::Matrix3d r = (Eigen::AngleAxisd(ax * kDegToRad, Eigen::Vector3d::UnitX()) *
                             Eigen::AngleAxisd(ay * kDegToRad, Eigen::Vector3d::UnitY()) *
                             Eigen::AngleAxisd(az * kDegToRad, Eigen::Vector3d::UnitZ()))
                                .toRotationMatrix();
  Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
  m.topLeftCorner<3, 3>() = r;
  m.topRightCorner<3, 1>() = Eigen::Vector3d(ox, oy, d) - r * centre;
  return m;
}

// Renders the view as grey with σ = 1.5 grey levels of seeded Gaussian noise.
std::string RenderView(const Scene& scene, const Eigen::Matrix4d& cam_from_board, uint32_t seed,
                       const std::string& path) {
  RenderOptions ro;
  ro.supersample = 1;  // tag edges are texture edges (filtered continuously), not quad edges
  const cv::Mat bgr = RenderFrame(scene, {}, TrueCamera(), cam_from_board, ro);
  cv::Mat gray, noisy;
  cv::cvtColor(bgr, gray, cv::COLOR_BGR2GRAY);
  cv::Mat noise(gray.size(), CV_32F);
  cv::RNG rng(seed);
  rng.fill(noise, cv::RNG::NORMAL, 0.0, 1.5);
  gray.convertTo(noisy, CV_32F);
  noisy += noise;
  noisy.convertTo(gray, CV_8U);
  cv::imwrite(path, gray);
  return path;
}

// The calib grid layout is datasets' grid board, corner for corner.
TEST(CalibAprilTagGridTest, LayoutMatchesDatasetsGridBoard) {
  const Board board = MakeGridBoard(Grid());
  const CalibrationTagLayout layout = AprilTagBoardLayout(TagOptions());
  ASSERT_EQ(layout.size(), board.tags.size());
  for (const BoardTag& tag : board.tags) {
    ASSERT_EQ(layout.count(tag.id), 1u) << tag.id;
    for (int i = 0; i < 4; ++i) {
      EXPECT_NEAR((layout.at(tag.id)[i] - tag.corners_in_board[i]).norm(), 0.0, 1e-12)
          << "tag " << tag.id << " corner " << i;
    }
  }
}

// Tolerances. The detector's corners on rendered views are within ~0.1–0.2 px of the true
// projections (vision/apriltag_detector.h), here with σ = 1.5 grey-level noise on top; with
// ~8 views × up to 120 corners the least-squares intrinsics carry an error of that noise over
// √(number of corners) times a geometry factor of a few hundred px/px — well under 1 px, i.e.
// < 0.2 % of the focal length. We assert 1 % for fx, fy and 1 % of f for cx, cy (a wrong
// corner order or pixel convention gives several %), an RMS < 0.5 px, and that the fit's
// own 1σ is consistent (error < 5σ + 0.5 px).
TEST(CalibAprilTagGridTest, RecoversIntrinsicsAndRejectsAnOutOfFrameView) {
  TempDir tmp;
  const Board board = MakeGridBoard(Grid());
  const Scene scene = BoardScene(board);
  struct ViewPose {
    double ax, ay, az, ox, oy, d;
  };
  const std::vector<ViewPose> poses = {
      {30, 0, 0, 0.00, 0.00, 0.50},    {-30, 5, 5, 0.02, -0.01, 0.48},
      {0, 32, -5, -0.02, 0.01, 0.50},  {5, -32, 0, 0.01, 0.02, 0.52},
      {22, 22, 10, 0.00, 0.00, 0.47},  {-20, 25, -12, 0.03, 0.00, 0.55},
      {25, -22, 3, -0.03, 0.02, 0.50}, {-24, -24, 15, 0.00, -0.02, 0.53},
      {10, 15, 0, 0.14, 0.05, 0.42},   // partly out of frame (25 of 30 tags): still used
      {0, 0, 0, 0.36, 0.27, 0.45},     // a corner of the board only: rejected
  };
  std::vector<std::string> images;
  for (size_t i = 0; i < poses.size(); ++i) {
    const ViewPose& p = poses[i];
    images.push_back(RenderView(scene, Pose(p.ax, p.ay, p.az, p.ox, p.oy, p.d),
                                static_cast<uint32_t>(100 + i),
                                tmp.File("view" + std::to_string(i) + ".png")));
  }

  const CameraCalibrationOptions o = TagOptions();
  const CameraCalibrationResult r = CalibrateCameraFromImages(images, o);
  ASSERT_EQ(r.views.size(), poses.size());
  EXPECT_EQ(r.num_used(), 9) << r.BriefReport();
  for (int i = 0; i < 8; ++i) {
    EXPECT_TRUE(r.views[i].board_found) << r.views[i].name << ": " << r.views[i].rejection;
    EXPECT_GE(r.views[i].num_tags, 28) << r.views[i].name;  // whole board in view
  }
  // Partial board: fewer tags, still used; corners and board points pair up four per tag.
  EXPECT_TRUE(r.views[8].board_found) << r.views[8].rejection;
  EXPECT_LT(r.views[8].num_tags, 30);
  EXPECT_GE(r.views[8].num_tags, o.min_tags);
  EXPECT_EQ(r.views[8].corners_in_image.size(), 4u * r.views[8].num_tags);
  EXPECT_EQ(r.views[8].corners_in_board.size(), r.views[8].corners_in_image.size());
  // Out of frame: rejected by name, with the reason.
  EXPECT_EQ(r.RejectedNames(), std::vector<std::string>{"view9.png"});
  EXPECT_LT(r.views[9].num_tags, o.min_tags);
  EXPECT_FALSE(r.views[9].rejection.empty());
  EXPECT_TRUE(r.views[9].rejection.find("need 4") != std::string::npos ||
              r.views[9].rejection.find("no tag36h11 tag") != std::string::npos)
      << r.views[9].rejection;

  const CameraIntrinsics truth = TrueCamera();
  EXPECT_LT(r.rms_px, 0.5) << r.BriefReport();
  const double f = truth.fx();
  EXPECT_NEAR(r.camera_matrix(0, 0), truth.fx(), 0.01 * truth.fx()) << r.BriefReport();
  EXPECT_NEAR(r.camera_matrix(1, 1), truth.fy(), 0.01 * truth.fy()) << r.BriefReport();
  EXPECT_NEAR(r.camera_matrix(0, 2), truth.cx(), 0.01 * f) << r.BriefReport();
  EXPECT_NEAR(r.camera_matrix(1, 2), truth.cy(), 0.01 * f) << r.BriefReport();
  const double truth_k[4] = {truth.fx(), truth.fy(), truth.cx(), truth.cy()};
  const double est_k[4] = {r.camera_matrix(0, 0), r.camera_matrix(1, 1), r.camera_matrix(0, 2),
                           r.camera_matrix(1, 2)};
  for (int i = 0; i < 4; ++i) {
    EXPECT_LT(std::abs(est_k[i] - truth_k[i]), 5.0 * r.intrinsics_std[i] + 0.5)
        << "parameter " << i << " σ " << r.intrinsics_std[i];
  }
  EXPECT_NEAR(r.distortion[0], -0.08, 0.02) << r.BriefReport();
  std::cerr << "[ measured ] " << r.BriefReport() << "; partial view " << r.views[8].num_tags
            << " tags; rejected: " << r.views[9].rejection << "\n";

  // The YAML describes the tag board and is readable as a capture's camera.yaml.
  WriteCameraCalibrationYaml(tmp.File("camera.yaml"), r, o);
  const CameraIntrinsics back = ReadCameraYaml(tmp.File("camera.yaml"));
  EXPECT_EQ(back.camera_matrix, r.camera_matrix);
  ExpectContains(testing::ReadFileBytes(tmp.File("camera.yaml")),
                 {"board_kind: apriltag-grid", "tag_family: tag36h11", "tag_cols: 6",
                  "rejected_views:", "view9.png"});
}

}  // namespace
}  // namespace vipcap
