// Camera intrinsic calibration: OpenCV's real chessboard photos, a synthetic chessboard rendered
// through a known K (cv::projectPoints + polygon drawing), rejected views, and input errors.
#include "calib/camera_calibration.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>
#include <random>

#include "core/error.h"
#include "test_util.h"

namespace fs = std::filesystem;

namespace vipcap {
namespace {

using testing::ExpectContains;
using testing::InputErrorOf;
using testing::TempDir;

std::string ErrorOf(const std::function<void()>& f) {
  try {
    f();
  } catch (const Error& e) {
    return e.what();
  }
  return "<no Error thrown>";
}

// ---------------------------------------------------------------------------------------------
// Synthetic views: a 9×6-inner-corner chessboard (10×7 squares of 25 mm, one white square of
// margin) seen by a camera with known K and distortion. Every square's four corners go through
// cv::projectPoints (so the corners are exactly where the model puts them) and the square is
// filled as an anti-aliased polygon with 1/256 px vertex precision. A distorted square's edges
// are slightly curved, the drawn ones straight; at ≤ 40 px squares and |k1| = 0.1 the sag is
// < 0.05 px and the corners themselves (where cornerSubPix converges) are exact.
struct SyntheticCamera {
  cv::Matx33d k{600.0, 0.0, 322.0, 0.0, 606.0, 236.0, 0.0, 0.0, 1.0};
  cv::Mat dist = (cv::Mat_<double>(1, 5) << -0.10, 0.05, 0.0, 0.0, 0.0);
  cv::Size size{640, 480};
};

std::vector<cv::Point2f> Project(const SyntheticCamera& cam, const cv::Vec3d& rvec,
                                 const cv::Vec3d& tvec, const std::vector<cv::Point3f>& pts) {
  std::vector<cv::Point2f> out;
  cv::projectPoints(pts, rvec, tvec, cam.k, cam.dist, out);
  return out;
}

void FillQuad(cv::Mat* img, const std::vector<cv::Point2f>& quad, int value) {
  constexpr int kShift = 8;
  std::vector<cv::Point> p;
  for (const cv::Point2f& q : quad) {
    // fillConvexPoly's vertices are pixel centres at integer positions (OpenCV's convention).
    p.emplace_back(cvRound(q.x * (1 << kShift)), cvRound(q.y * (1 << kShift)));
  }
  cv::fillConvexPoly(*img, p, cv::Scalar(value), cv::LINE_AA, kShift);
}

// Renders one view; false if the board (with its margin) is not fully inside the image.
bool RenderBoard(const SyntheticCamera& cam, const cv::Vec3d& rvec, const cv::Vec3d& tvec,
                 const CameraCalibrationOptions& o, uint32_t noise_seed, cv::Mat* img) {
  const float s = static_cast<float>(o.square_size_m);
  auto rect = [&](float x0, float y0, float x1, float y1) {
    return std::vector<cv::Point3f>{{x0, y0, 0}, {x1, y0, 0}, {x1, y1, 0}, {x0, y1, 0}};
  };
  // Inner corner (i, j) is at (i s, j s); squares run from −1 to cols (rows); margin one more.
  const std::vector<cv::Point2f> margin =
      Project(cam, rvec, tvec, rect(-2 * s, -2 * s, (o.cols + 1) * s, (o.rows + 1) * s));
  for (const cv::Point2f& m : margin) {
    if (m.x < 5 || m.y < 5 || m.x > cam.size.width - 6 || m.y > cam.size.height - 6) return false;
  }
  *img = cv::Mat(cam.size, CV_8U, cv::Scalar(90));
  FillQuad(img, margin, 235);
  for (int b = -1; b < o.rows; ++b) {
    for (int a = -1; a < o.cols; ++a) {
      if ((a + b) % 2 != 0) continue;
      FillQuad(img, Project(cam, rvec, tvec, rect(a * s, b * s, (a + 1) * s, (b + 1) * s)), 25);
    }
  }
  cv::GaussianBlur(*img, *img, cv::Size(0, 0), 0.6);
  cv::Mat noise(cam.size, CV_32F);
  cv::RNG rng(noise_seed);
  rng.fill(noise, cv::RNG::NORMAL, 0.0, 2.0);  // grey levels
  cv::Mat f;
  img->convertTo(f, CV_32F);
  f += noise;
  f.convertTo(*img, CV_8U);
  return true;
}

struct SyntheticViews {
  std::vector<std::string> paths;
  std::vector<cv::Vec3d> rvecs, tvecs;  // true cam_from_board per view
};

// Writes `n` views at seeded random poses (tilts up to ±40°, 0.45–0.75 m away) as PNGs.
SyntheticViews WriteSyntheticViews(const SyntheticCamera& cam, const CameraCalibrationOptions& o,
                                   int n, const std::string& folder) {
  std::mt19937 rng(20261212);
  std::uniform_real_distribution<double> tilt(-40.0, 40.0), roll(-20.0, 20.0),
      depth(0.45, 0.75), offset(-0.06, 0.06);
  const cv::Vec3d centre_in_board((o.cols - 1) * o.square_size_m / 2,
                                  (o.rows - 1) * o.square_size_m / 2, 0.0);
  SyntheticViews views;
  int tries = 0;
  while (static_cast<int>(views.paths.size()) < n) {
    EXPECT_LT(++tries, 1000) << "cannot place the board in the image";
    if (tries >= 1000) break;
    const double d2r = M_PI / 180.0;
    cv::Matx33d rx, ry, rz;
    cv::Rodrigues(cv::Vec3d(tilt(rng) * d2r, 0, 0), rx);
    cv::Rodrigues(cv::Vec3d(0, tilt(rng) * d2r, 0), ry);
    cv::Rodrigues(cv::Vec3d(0, 0, roll(rng) * d2r), rz);
    const cv::Matx33d r = rx * ry * rz;
    cv::Vec3d rvec;
    cv::Rodrigues(r, rvec);
    const cv::Vec3d centre_in_cam(offset(rng), offset(rng), depth(rng));
    const cv::Vec3d tvec = centre_in_cam - r * centre_in_board;
    cv::Mat img;
    if (!RenderBoard(cam, rvec, tvec, o, 100 + tries, &img)) continue;
    char name[32];
    std::snprintf(name, sizeof(name), "view%02d.png", static_cast<int>(views.paths.size()));
    views.paths.push_back(folder + "/" + name);
    views.rvecs.push_back(rvec);
    views.tvecs.push_back(tvec);
    cv::imwrite(views.paths.back(), img);
  }
  return views;
}

// A board-less image of the same size: smooth shading plus noise.
std::string WriteNoBoardImage(const std::string& path, cv::Size size) {
  cv::Mat img(size, CV_8U);
  for (int y = 0; y < size.height; ++y) {
    for (int x = 0; x < size.width; ++x) img.at<uint8_t>(y, x) = static_cast<uint8_t>(60 + x / 8 + y / 10);
  }
  cv::Mat noise(size, CV_8U);
  cv::RNG rng(7);
  rng.fill(noise, cv::RNG::UNIFORM, 0, 20);
  img += noise;
  cv::imwrite(path, img);
  return path;
}

// ---------------------------------------------------------------------------------------------

TEST(CameraCalibrationOptionsTest, ChecksEveryField) {
  CameraCalibrationOptions o;
  std::string problem;
  EXPECT_TRUE(o.Check(&problem)) << problem;
  EXPECT_EQ(o.BoardDescription(), "chessboard 9×6 inner corners, 25 mm squares");

  CameraCalibrationOptions bad = o;
  bad.cols = 1;
  EXPECT_FALSE(bad.Check(&problem));
  ExpectContains(problem, {"1×6", "inner corners"});
  bad = o;
  bad.square_size_m = 25.0;  // millimetres by mistake
  EXPECT_FALSE(bad.Check(&problem));
  ExpectContains(problem, {"metres", "0.025"});
  bad = o;
  bad.square_size_m = 0.0;
  EXPECT_FALSE(bad.Check(&problem));
  bad = o;
  bad.square_size_m = std::nan("");
  EXPECT_FALSE(bad.Check(&problem));
  bad = o;
  bad.refine_half_window_px = -1;
  EXPECT_FALSE(bad.Check(&problem));
  ExpectContains(problem, {"half window"});
  bad = o;
  bad.min_views = 1;
  EXPECT_FALSE(bad.Check(&problem));
  // AprilTag grid: the tag size must be given, in metres; the ids must exist in the family.
  bad = o;
  bad.board = CalibrationBoardKind::kAprilTagGrid;
  EXPECT_FALSE(bad.Check(&problem));
  ExpectContains(problem, {"tag size", "--tag-size"});
  CameraCalibrationOptions grid = bad;
  grid.tag_size_m = 0.04;
  grid.tag_spacing_m = 0.01;
  EXPECT_TRUE(grid.Check(&problem)) << problem;
  EXPECT_EQ(grid.BoardDescription(), "AprilTag grid 6×6 tag36h11, 40 mm tags, 10 mm gaps");
  bad = grid;
  bad.tag_size_m = 40.0;
  EXPECT_FALSE(bad.Check(&problem));
  ExpectContains(problem, {"metres", "0.04"});
  bad = grid;
  bad.tag_spacing_m = 3.0;  // over 1 m: a unit slip
  EXPECT_FALSE(bad.Check(&problem));
  ExpectContains(problem, {"gap", "Kalibr"});
  bad = grid;
  bad.tag_family = "tag16h5";  // 30 codes: a 6×6 grid needs ids 0 … 35
  EXPECT_FALSE(bad.Check(&problem));
  ExpectContains(problem, {"ids up to 35", "tag16h5", "30 codes"});
  bad = grid;
  bad.tag_family = "tag99h9";
  EXPECT_FALSE(bad.Check(&problem));
  ExpectContains(problem, {"tag99h9", "tag36h11"});
  bad = grid;
  bad.min_tags = 37;
  EXPECT_FALSE(bad.Check(&problem));
  bad = grid;  // an explicit layout off the z = 0 plane
  bad.tag_layout[0] = {Eigen::Vector3d(0, 0, 0.1), Eigen::Vector3d(1, 0, 0.1),
                       Eigen::Vector3d(1, 1, 0.1), Eigen::Vector3d(0, 1, 0.1)};
  bad.tag_layout_source = "board.json";
  bad.min_tags = 1;
  EXPECT_FALSE(bad.Check(&problem));
  ExpectContains(problem, {"board.json", "tag 0", "planar", "z = 0"});
  // Invalid options are a programmer error in the library call.
  EXPECT_THROW(CalibrateCameraFromImages({"x.png"}, bad), Error);
}

// The grid's tags: ids row-major, libapriltag's corner order (bottom-left, bottom-right,
// top-right, top-left with y down), pitch = size + gap.
TEST(CameraCalibrationTest, AprilTagGridLayout) {
  CameraCalibrationOptions o;
  o.board = CalibrationBoardKind::kAprilTagGrid;
  o.tag_cols = 3;
  o.tag_rows = 2;
  o.tag_size_m = 0.04;
  o.tag_spacing_m = 0.01;
  o.tag_first_id = 5;
  const CalibrationTagLayout layout = AprilTagBoardLayout(o);
  ASSERT_EQ(layout.size(), 6u);
  EXPECT_EQ(layout.begin()->first, 5);
  EXPECT_EQ(layout.rbegin()->first, 10);
  const auto& first = layout.at(5);
  EXPECT_NEAR((first[3] - Eigen::Vector3d(0, 0, 0)).norm(), 0.0, 1e-15);        // top-left
  EXPECT_NEAR((first[0] - Eigen::Vector3d(0, 0.04, 0)).norm(), 0.0, 1e-15);     // bottom-left
  EXPECT_NEAR((first[1] - Eigen::Vector3d(0.04, 0.04, 0)).norm(), 0.0, 1e-15);  // bottom-right
  EXPECT_NEAR((layout.at(6)[3] - Eigen::Vector3d(0.05, 0, 0)).norm(), 0.0, 1e-15);  // next in row
  EXPECT_NEAR((layout.at(8)[3] - Eigen::Vector3d(0, 0.05, 0)).norm(), 0.0, 1e-15);  // next row
}

TEST(CameraCalibrationTest, BoardCornersAreInFindChessboardOrder) {
  CameraCalibrationOptions o;
  const std::vector<Eigen::Vector3d> p = ChessboardCornersInBoard(o);
  ASSERT_EQ(p.size(), 54u);
  EXPECT_EQ(p[0], Eigen::Vector3d::Zero());
  EXPECT_NEAR((p[1] - Eigen::Vector3d(0.025, 0, 0)).norm(), 0.0, 1e-15);   // along a row
  EXPECT_NEAR((p[9] - Eigen::Vector3d(0, 0.025, 0)).norm(), 0.0, 1e-15);   // next row
  EXPECT_NEAR((p[53] - Eigen::Vector3d(0.2, 0.125, 0)).norm(), 0.0, 1e-15);
}

// OpenCV's sample photos (samples/data/left*.jpg): 640×480, 9×6 inner corners. OpenCV's own
// calibration sample and tutorial report an RMS of about 0.4 px on them with fx ≈ fy ≈ 535 px
// and the principal point near (340, 235). We assert the RMS in (0.1, 0.6): below 0.6 px is
// what a correct detection + refinement gives on these sharp photos (a missed cornerSubPix or
// a wrong corner order gives > 1 px), above 0.1 px because the photos are real (JPEG, a
// printed board that is not perfectly flat).
TEST(CameraCalibrationTest, CalibratesOpenCvSamplePhotos) {
  VIPCAP_REQUIRE_SHARED_DATA("opencv-calib");
  const std::vector<std::string> images = ListCalibrationImages({shared_data});
  ASSERT_EQ(images.size(), 13u);  // left01..left14 without left10 (data README)
  EXPECT_EQ(fs::path(images.front()).filename(), "left01.jpg");  // sorted

  CameraCalibrationOptions o;  // 9×6, 25 mm, k3 fixed
  int calls = 0;
  const CameraCalibrationResult r = CalibrateCameraFromImages(
      images, o, [&](int k, int total, const CalibrationView& v) {
        EXPECT_EQ(k, calls++);
        EXPECT_EQ(total, 13);
        EXPECT_EQ(v.path, images[k]);
      });
  EXPECT_EQ(calls, 13);
  EXPECT_EQ(r.image_width, 640);
  EXPECT_EQ(r.image_height, 480);
  ASSERT_EQ(r.views.size(), 13u);
  EXPECT_EQ(r.num_used(), 13) << "not found in: " << ::testing::PrintToString(r.RejectedNames());
  EXPECT_GT(r.rms_px, 0.1);
  EXPECT_LT(r.rms_px, 0.6) << r.BriefReport();
  // The overall RMS is the corner-weighted quadratic mean of the per-view RMS (equal weights
  // here: every view has 54 corners).
  // Per view: 12 of the 13 views are 0.16–0.46 px; left02.jpg stands out at ~1.2 px (measured
  // with this code; it does not move with the flags), hence 1.5 px per view and a median < 0.3.
  std::vector<double> per_view = r.PerViewRmsPx();
  double sum_sq = 0.0;
  for (double e : per_view) {
    EXPECT_GT(e, 0.0);
    EXPECT_LT(e, 1.5);
    sum_sq += e * e;
  }
  EXPECT_NEAR(std::sqrt(sum_sq / 13.0), r.rms_px, 1e-6);
  std::nth_element(per_view.begin(), per_view.begin() + 6, per_view.end());
  EXPECT_LT(per_view[6], 0.3);
  // K plausible: square pixels, principal point within 10 % of the image size of the centre,
  // focal length near OpenCV's published ~535 px (horizontal field of view ≈ 62°).
  const double fx = r.camera_matrix(0, 0), fy = r.camera_matrix(1, 1);
  EXPECT_GT(fx, 500.0);
  EXPECT_LT(fx, 570.0);
  EXPECT_NEAR(fy / fx, 1.0, 0.01);
  EXPECT_NEAR(r.camera_matrix(0, 2), 320.0, 64.0);
  EXPECT_NEAR(r.camera_matrix(1, 2), 240.0, 48.0);
  EXPECT_EQ(r.camera_matrix(0, 1), 0.0);
  EXPECT_EQ(r.camera_matrix.row(2), Eigen::RowVector3d(0, 0, 1));
  // Visible barrel distortion of that lens: k1 clearly negative; k3 fixed at 0 by default.
  EXPECT_LT(r.distortion[0], -0.1);
  EXPECT_EQ(r.distortion[4], 0.0);
  EXPECT_GT(r.intrinsics_std[0], 0.0);
  EXPECT_LT(r.intrinsics_std[0], 0.02 * fx);  // fx is well determined by 13 tilted views
  EXPECT_EQ(r.intrinsics_std[8], 0.0);        // k3 fixed
  // Boards are in front of the camera, at a plausible distance for a hand-held A4 print.
  for (const CalibrationView& v : r.views) {
    EXPECT_GT(v.cam_from_board.translation().z(), 0.1) << v.name;
    EXPECT_LT(v.cam_from_board.translation().z(), 2.0) << v.name;
  }

  // Estimating k3 as well fits at least as well (one more free parameter, same data).
  CameraCalibrationOptions o3 = o;
  o3.estimate_k3 = true;
  const CameraCalibrationResult r3 = CalibrateCameraFromImages(images, o3);
  EXPECT_LE(r3.rms_px, r.rms_px + 1e-9);
  EXPECT_NE(r3.distortion[4], 0.0);
  // fix_aspect_ratio gives fx = fy exactly; zero_tangential gives p1 = p2 = 0.
  CameraCalibrationOptions oa = o;
  oa.fix_aspect_ratio = true;
  oa.zero_tangential = true;
  const CameraCalibrationResult ra = CalibrateCameraFromImages(images, oa);
  EXPECT_NEAR(ra.camera_matrix(0, 0), ra.camera_matrix(1, 1), 1e-9);
  EXPECT_EQ(ra.distortion[2], 0.0);
  EXPECT_EQ(ra.distortion[3], 0.0);
  EXPECT_NEAR(ra.camera_matrix(0, 0), fx, 0.02 * fx);
}

TEST(CameraCalibrationTest, WritesFileStorageYamlAndNeverOverwritesAnInput) {
  VIPCAP_REQUIRE_SHARED_DATA("opencv-calib");
  const std::vector<std::string> images =
      ListCalibrationImages({shared_data + "/left01.jpg", shared_data + "/left02.jpg",
                             shared_data + "/left03.jpg", shared_data + "/left04.jpg"});
  CameraCalibrationOptions o;
  const CameraCalibrationResult r = CalibrateCameraFromImages(images, o);
  TempDir tmp;
  const std::string out = tmp.File("camera.yaml");
  WriteCameraCalibrationYaml(out, r, o);
  cv::FileStorage fs(out, cv::FileStorage::READ);
  ASSERT_TRUE(fs.isOpened());
  EXPECT_EQ(static_cast<int>(fs["image_width"]), 640);
  EXPECT_EQ(static_cast<int>(fs["image_height"]), 480);
  cv::Mat k, d, pv;
  fs["camera_matrix"] >> k;
  fs["distortion_coefficients"] >> d;
  fs["per_view_errors"] >> pv;
  ASSERT_EQ(k.type(), CV_64F);
  ASSERT_EQ(k.rows, 3);
  ASSERT_EQ(k.cols, 3);
  for (int a = 0; a < 3; ++a) {
    for (int b = 0; b < 3; ++b) EXPECT_EQ(k.at<double>(a, b), r.camera_matrix(a, b));  // exact
  }
  ASSERT_EQ(d.total(), 5u);
  for (int i = 0; i < 5; ++i) EXPECT_EQ(d.at<double>(i), r.distortion[i]);
  EXPECT_EQ(static_cast<double>(fs["rms"]), r.rms_px);
  ASSERT_EQ(pv.total(), 4u);
  EXPECT_EQ(pv.at<double>(2), r.views[2].rms_px);
  EXPECT_EQ(static_cast<int>(fs["board_width"]), 9);
  std::vector<std::string> used;
  fs["used_views"] >> used;
  EXPECT_EQ(used, (std::vector<std::string>{"left01.jpg", "left02.jpg", "left03.jpg",
                                            "left04.jpg"}));

  // --out pointing at one of the photos is refused before anything is written.
  const std::string msg = InputErrorOf([&] { WriteCameraCalibrationYaml(images[1], r, o); });
  ExpectContains(msg, {"left02.jpg"});
}

// Ground truth → render → detect → calibrate → compare, with a board-less image mixed in.
TEST(CameraCalibrationTest, RecoversKnownIntrinsicsFromSyntheticViewsAndRejectsNoBoardImage) {
  TempDir tmp;
  const SyntheticCamera cam;
  CameraCalibrationOptions o;
  const SyntheticViews truth = WriteSyntheticViews(cam, o, 12, tmp.path());
  std::vector<std::string> images = truth.paths;
  ASSERT_EQ(images.size(), 12u);
  images.insert(images.begin() + 5, WriteNoBoardImage(tmp.File("empty_wall.png"), cam.size));

  const CameraCalibrationResult r = CalibrateCameraFromImages(images, o);
  EXPECT_EQ(r.num_used(), 12);
  EXPECT_EQ(r.RejectedNames(), std::vector<std::string>{"empty_wall.png"});
  ASSERT_EQ(r.views.size(), 13u);
  EXPECT_FALSE(r.views[5].board_found);
  ExpectContains(r.views[5].rejection, {"9×6", "chessboard"});
  EXPECT_TRUE(r.views[5].corners_in_image.empty());

  // < 1 % on each of fx, fy, cx, cy (the brief's tolerance; a correct pipeline does ~0.1 %).
  EXPECT_NEAR(r.camera_matrix(0, 0), cam.k(0, 0), 0.01 * cam.k(0, 0)) << r.BriefReport();
  EXPECT_NEAR(r.camera_matrix(1, 1), cam.k(1, 1), 0.01 * cam.k(1, 1)) << r.BriefReport();
  EXPECT_NEAR(r.camera_matrix(0, 2), cam.k(0, 2), 0.01 * cam.k(0, 2)) << r.BriefReport();
  EXPECT_NEAR(r.camera_matrix(1, 2), cam.k(1, 2), 0.01 * cam.k(1, 2)) << r.BriefReport();
  EXPECT_NEAR(r.distortion[0], cam.dist.at<double>(0), 0.02) << r.BriefReport();
  // Rendering noise (σ = 2 grey levels, anti-aliased edges) leaves a small residual.
  EXPECT_LT(r.rms_px, 0.3) << r.BriefReport();
  // The first view's board pose: the rendering put the board centre 0.45–0.75 m in front.
  const CalibrationView& v0 = r.views[0];
  const Eigen::Vector3d centre_in_cam =
      v0.cam_from_board * Eigen::Vector3d(4 * 0.025, 2.5 * 0.025, 0.0);
  EXPECT_GT(centre_in_cam.z(), 0.44);
  EXPECT_LT(centre_in_cam.z(), 0.76);
  EXPECT_LT(std::abs(centre_in_cam.x()), 0.061);
  EXPECT_LT(std::abs(centre_in_cam.y()), 0.061);

  // The corners found are where projectPoints put them (detection accuracy, apart from the
  // fit). findChessboardCorners may start at either end of the board: compare both orders.
  std::vector<cv::Point3f> board;
  for (const Eigen::Vector3d& p : ChessboardCornersInBoard(o)) {
    board.emplace_back(static_cast<float>(p.x()), static_cast<float>(p.y()), 0.0f);
  }
  const std::vector<cv::Point2f> expected = Project(cam, truth.rvecs[0], truth.tvecs[0], board);
  ASSERT_EQ(v0.corners_in_image.size(), expected.size());
  double max_fwd = 0.0, max_rev = 0.0;
  const size_t n = expected.size();
  for (size_t i = 0; i < n; ++i) {
    const Eigen::Vector2d e(expected[i].x, expected[i].y), e_rev(expected[n - 1 - i].x,
                                                                  expected[n - 1 - i].y);
    max_fwd = std::max(max_fwd, (v0.corners_in_image[i] - e).norm());
    max_rev = std::max(max_rev, (v0.corners_in_image[i] - e_rev).norm());
  }
  EXPECT_LT(std::min(max_fwd, max_rev), 0.2);  // px
}

// Writes images (grey or colour) as an MJPG/AVI video, 10 fps.
void WriteVideo(const std::string& path, const std::vector<cv::Mat>& frames) {
  cv::VideoWriter writer(path, cv::VideoWriter::fourcc('M', 'J', 'P', 'G'), 10.0,
                         frames.front().size(), true);
  ASSERT_TRUE(writer.isOpened()) << "OpenCV cannot write MJPG/AVI";
  for (const cv::Mat& f : frames) {
    cv::Mat bgr;
    if (f.channels() == 1) {
      cv::cvtColor(f, bgr, cv::COLOR_GRAY2BGR);
    } else {
      bgr = f;
    }
    writer.write(bgr);
  }
}

// The synthetic views of CalibratesSyntheticBoard, as frames of one MJPG video with two
// board-less frames among them (frames 3 and 7). The tolerance is that test's 1 %: its
// measured errors are ≤ 0.06 % at 0.05 px RMS; MJPG at quality 95 adds compression noise of
// a few hundredths of a pixel to the corners (RMS asserted < 0.3 px), and the intrinsics'
// error grows linearly with corner noise, so 1 % keeps a margin of more than 5×.
TEST(CameraCalibrationTest, CalibratesFromAVideo) {
  TempDir tmp;
  const SyntheticCamera cam;
  CameraCalibrationOptions o;
  const SyntheticViews truth = WriteSyntheticViews(cam, o, 10, tmp.path());
  ASSERT_EQ(truth.paths.size(), 10u);
  std::vector<cv::Mat> frames;
  for (size_t i = 0; i < truth.paths.size(); ++i) {
    if (frames.size() == 3 || frames.size() == 7) {
      frames.push_back(cv::imread(WriteNoBoardImage(tmp.File("none.png"), cam.size),
                                  cv::IMREAD_GRAYSCALE));
    }
    frames.push_back(cv::imread(truth.paths[i], cv::IMREAD_GRAYSCALE));
  }
  ASSERT_EQ(frames.size(), 12u);
  const std::string video = tmp.File("calib.avi");
  WriteVideo(video, frames);

  CalibrationInputOptions every;
  every.video_every = 1;
  const std::vector<CalibrationImage> views = ListCalibrationViews({video}, every);
  ASSERT_EQ(views.size(), 12u);
  EXPECT_EQ(views[5].name, "calib.avi#frame 5");
  EXPECT_EQ(views[5].video_frame, 5);
  const CameraCalibrationResult r = CalibrateCamera(views, o);
  EXPECT_EQ(r.num_used(), 10) << r.BriefReport();
  EXPECT_EQ(r.RejectedNames(),
            (std::vector<std::string>{"calib.avi#frame 3", "calib.avi#frame 7"}));
  EXPECT_EQ(r.views[3].rejection, "no 9×6 chessboard found");
  EXPECT_LT(r.rms_px, 0.3) << r.BriefReport();
  EXPECT_NEAR(r.camera_matrix(0, 0), cam.k(0, 0), 0.01 * cam.k(0, 0)) << r.BriefReport();
  EXPECT_NEAR(r.camera_matrix(1, 1), cam.k(1, 1), 0.01 * cam.k(1, 1));
  EXPECT_NEAR(r.camera_matrix(0, 2), cam.k(0, 2), 0.01 * cam.k(0, 0));
  EXPECT_NEAR(r.camera_matrix(1, 2), cam.k(1, 2), 0.01 * cam.k(1, 1));
  EXPECT_NEAR(r.distortion[0], -0.10, 0.02);

  // The YAML names the frames, and the rejection reasons.
  WriteCameraCalibrationYaml(tmp.File("camera.yaml"), r, o);
  ExpectContains(testing::ReadFileBytes(tmp.File("camera.yaml")),
                 {"\"calib.avi#frame 3\"", "rejection_reasons", "no 9×6 chessboard found"});
}

// Sampling: every N-th frame, or automatically at most max_video_views frames spread evenly.
TEST(CameraCalibrationTest, VideoSampling) {
  TempDir tmp;
  std::vector<cv::Mat> frames(25, cv::Mat(48, 64, CV_8UC3, cv::Scalar(100, 100, 100)));
  const std::string video = tmp.File("v.mp4.avi");
  WriteVideo(video, frames);
  auto frames_of = [&](int every, int max_views) {
    CalibrationInputOptions in;
    in.video_every = every;
    in.max_video_views = max_views;
    std::vector<int> f;
    for (const CalibrationImage& v : ListCalibrationViews({video}, in)) f.push_back(v.video_frame);
    return f;
  };
  EXPECT_EQ(frames_of(10, 40), (std::vector<int>{0, 10, 20}));
  EXPECT_EQ(frames_of(0, 5), (std::vector<int>{0, 5, 10, 15, 20}));      // N = ceil(25 / 5)
  EXPECT_EQ(frames_of(0, 40).size(), 25u);                                  // N = 1
  EXPECT_EQ(frames_of(1, 3), (std::vector<int>{0, 12, 24}));              // thinned evenly
  // A missing video names the file; images and videos mix.
  ExpectContains(InputErrorOf([&] { ListCalibrationViews({tmp.File("gone.mov")}); }),
                 {"gone.mov", "no such video file"});
  const std::string png = WriteNoBoardImage(tmp.File("a.png"), cv::Size(64, 48));
  CalibrationInputOptions in;
  in.max_video_views = 2;
  const std::vector<CalibrationImage> mixed = ListCalibrationViews({png, video}, in);
  ASSERT_EQ(mixed.size(), 3u);
  EXPECT_EQ(mixed[0].name, "a.png");
  EXPECT_EQ(mixed[0].video_frame, -1);
  EXPECT_EQ(mixed[2].name, "v.mp4.avi#frame 13");  // N = ceil(25 / 2)
}

TEST(CameraCalibrationTest, NoUsableViewsIsAnErrorNamingTheImages) {
  TempDir tmp;
  const cv::Size size(320, 240);
  const std::vector<std::string> images = {WriteNoBoardImage(tmp.File("a.png"), size),
                                           WriteNoBoardImage(tmp.File("b.png"), size)};
  const std::string msg = ErrorOf([&] { CalibrateCameraFromImages(images, {}); });
  ExpectContains(msg, {"at least 3 views", "in 0 of 2", "a.png, b.png", "inner corners"});

  // Two boards but min_views 3: still an error, naming the one rejected image.
  const SyntheticCamera cam;
  CameraCalibrationOptions o;
  std::vector<std::string> few = WriteSyntheticViews(cam, o, 2, tmp.path()).paths;
  few.push_back(WriteNoBoardImage(tmp.File("c.png"), cam.size));
  const std::string msg2 = ErrorOf([&] { CalibrateCameraFromImages(few, o); });
  ExpectContains(msg2, {"found it in 2 of 3", "c.png"});
}

TEST(CameraCalibrationTest, InputErrorsNameTheFile) {
  TempDir tmp;
  // A path that does not exist; a folder without images.
  ExpectContains(InputErrorOf([&] { ListCalibrationImages({tmp.File("nope.png")}); }),
                 {"nope.png", "no such"});
  fs::create_directory(tmp.File("empty"));
  testing::WriteFileBytes(tmp.File("empty/notes.txt"), "not an image");
  ExpectContains(InputErrorOf([&] { ListCalibrationImages({tmp.File("empty")}); }),
                 {"empty", "no images"});
  // A folder lists its images only, sorted; files are kept as given.
  WriteNoBoardImage(tmp.File("empty/b.PNG"), cv::Size(64, 48));
  WriteNoBoardImage(tmp.File("empty/a.jpg"), cv::Size(64, 48));
  const std::vector<std::string> listed = ListCalibrationImages({tmp.File("empty")});
  ASSERT_EQ(listed.size(), 2u);
  EXPECT_EQ(fs::path(listed[0]).filename(), "a.jpg");
  EXPECT_EQ(fs::path(listed[1]).filename(), "b.PNG");

  // A file that does not decode.
  testing::WriteFileBytes(tmp.File("broken.png"), "\x89PNG\r\n\x1a\n truncated");
  const std::string ok = WriteNoBoardImage(tmp.File("ok.png"), cv::Size(320, 240));
  ExpectContains(InputErrorOf([&] { CalibrateCameraFromImages({ok, tmp.File("broken.png")}, {}); }),
                 {"broken.png", "cannot read or decode"});
  // Two resolutions: both sizes and both files named.
  const std::string big = WriteNoBoardImage(tmp.File("big.png"), cv::Size(640, 480));
  ExpectContains(InputErrorOf([&] { CalibrateCameraFromImages({ok, big}, {}); }),
                 {"big.png", "640×480", "ok.png", "320×240", "one camera"});
}

}  // namespace
}  // namespace vipcap
