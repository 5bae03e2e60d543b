// `vipcap calib camera` as a user runs it: OpenCV's real chessboard photos in, a camera.yaml
// out that datasets/formats/camera_yaml.h (and a capture manifest pointing at it) reads back; one-line
// errors for a wrong board, a unit slip and an --out that is an input; an AprilTag grid
// (options and board.json) on rendered views and a video of them; errors for a missing video and
// board option mistakes.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

#include "datasets/formats/board.h"
#include "datasets/formats/camera_yaml.h"
#include "datasets/formats/capture.h"
#include "datasets/synth/render.h"
#include "test_util.h"

namespace fs = std::filesystem;

namespace vipcap {
namespace {

using testing::ExpectContains;
using testing::RunCommand;
using testing::TempDir;

int CountLines(const std::string& s) { return static_cast<int>(std::count(s.begin(), s.end(), '\n')); }

TEST(CalibCliTest, CalibratesRealPhotosIntoACaptureCameraYaml) {
  VIPCAP_REQUIRE_BINARY();
  VIPCAP_REQUIRE_SHARED_DATA("opencv-calib");
  TempDir tmp;
  const std::string yaml = tmp.File("camera.yaml");
  std::string out;
  ASSERT_EQ(RunCommand(vipcap + " calib camera " + shared_data +
                           " --board chessboard --cols 9 --rows 6 --square 0.025 --out " + yaml,
                       &out),
            0)
      << out;
  // Progress: one line per image, naming it, then the summary and the output.
  ExpectContains(out, {"image 1/13 left01.jpg: board found (54 corners)",
                       "image 13/13 left14.jpg: board found", "13/13 views, RMS 0.",
                       "[calib] wrote " + yaml});

  // Read back with the capture reader of camera.yaml.
  const CameraIntrinsics intr = ReadCameraYaml(yaml);
  EXPECT_EQ(intr.image_width, 640);
  EXPECT_EQ(intr.image_height, 480);
  EXPECT_GT(intr.fx(), 500.0);  // OpenCV's published ≈ 535 px for these photos
  EXPECT_LT(intr.fx(), 570.0);
  EXPECT_NEAR(intr.cx(), 320.0, 64.0);
  EXPECT_NEAR(intr.cy(), 240.0, 48.0);
  ASSERT_EQ(intr.distortion.size(), 5);
  EXPECT_LT(intr.distortion[0], -0.1);
  const std::string text = testing::ReadFileBytes(yaml);
  ExpectContains(text, {"%YAML:1.0", "rms: ", "per_view_errors: !!opencv-matrix", "rows: 13",
                        "used_views:", "left14.jpg"});

  // The same file as a capture's camera.yaml, through the manifest.
  const std::string cap = tmp.File("capture");
  fs::create_directories(cap + "/imu");
  fs::create_directories(cap + "/video");
  fs::copy_file(yaml, cap + "/camera.yaml");
  testing::WriteFileBytes(cap + "/imu/p0.csv", "placeholder: only its existence is checked\n");
  testing::WriteFileBytes(cap + "/video/000000.png", "x");
  testing::WriteFileBytes(cap + "/video/000001.png", "x");
  testing::WriteFileBytes(cap + "/capture.json", R"({
  "format": "vipcap-capture", "version": 1, "imu_rate_hz": 60,
  "video_rate_hz": 30, "video_time_offset_s": 0,
  "persons": [{"id": "p0", "gender": "neutral", "imu": "imu/p0.csv",
               "sensors": [{"name": "head", "site": "imu_head", "bone": "head"}]}],
  "video": {"frames": "video/%06d.png", "num_frames": 2},
  "camera": {"intrinsics": "camera.yaml"}
})");
  const Capture capture = ReadCapture(cap);
  const CameraIntrinsics from_capture = ReadCaptureCamera(capture);
  EXPECT_EQ(from_capture.camera_matrix, intr.camera_matrix);  // exact: float64 round trip
  EXPECT_EQ(from_capture.distortion, intr.distortion);

  // --quiet: nothing on stderr/stdout; the output is rewritten (atomically) the same.
  ASSERT_EQ(RunCommand(vipcap + " calib camera " + shared_data +
                           " --cols 9 --rows 6 --square 0.025 --quiet --out " + yaml,
                       &out),
            0)
      << out;
  EXPECT_TRUE(out.empty()) << out;
  EXPECT_EQ(testing::ReadFileBytes(yaml), text);  // deterministic
}

TEST(CalibCliTest, OneLineErrors) {
  VIPCAP_REQUIRE_BINARY();
  VIPCAP_REQUIRE_SHARED_DATA("opencv-calib");
  TempDir tmp;
  const std::string yaml = tmp.File("camera.yaml");
  const std::string two = shared_data + "/left01.jpg " + shared_data + "/left02.jpg ";
  std::string out;

  // Squares counted instead of inner corners: no view has a 10×7 corner grid.
  EXPECT_NE(RunCommand(vipcap + " calib camera " + two + "--cols 10 --rows 7 --square 0.025 " +
                           "--quiet --out " + yaml,
                       &out),
            0);
  EXPECT_EQ(CountLines(out), 1) << out;
  ExpectContains(out, {"vipcap: error:", "found it in 0 of 2", "left01.jpg, left02.jpg",
                       "inner corners"});
  EXPECT_FALSE(fs::exists(yaml));

  // Millimetres instead of metres.
  EXPECT_NE(RunCommand(vipcap + " calib camera " + two + "--cols 9 --rows 6 --square 25 --out " +
                           yaml,
                       &out),
            0);
  EXPECT_EQ(CountLines(out), 1) << out;
  ExpectContains(out, {"vipcap: error:", "metres", "0.025"});

  // --out is one of the photos: refused, photo untouched.
  TempDir photos;
  fs::copy_file(shared_data + "/left01.jpg", photos.File("left01.jpg"));
  const std::string before = testing::ReadFileBytes(photos.File("left01.jpg"));
  EXPECT_NE(RunCommand(vipcap + " calib camera " + photos.path() +
                           " --cols 9 --rows 6 --square 0.025 --out " + photos.File("left01.jpg"),
                       &out),
            0);
  EXPECT_EQ(CountLines(out), 1) << out;
  ExpectContains(out, {"left01.jpg", "refusing to overwrite an input"});
  EXPECT_EQ(testing::ReadFileBytes(photos.File("left01.jpg")), before);

  // Unknown board kind: CLI11's own message.
  EXPECT_NE(RunCommand(vipcap + " calib camera " + two + "--board circles --cols 9 --rows 6 " +
                           "--square 0.025 --out " + yaml,
                       &out),
            0);
  ExpectContains(out, {"--board"});
}

// Six views of a 6×5 tag36h11 grid (40 mm tags, 10 mm gaps) on a white plate, rendered by
// datasets/synth/render.h through a known pinhole K (tests/pipeline/calib_apriltag_grid_test.cc has
// the full accuracy test; this one checks the command's plumbing).
struct TagViews {
  CameraIntrinsics camera;
  std::vector<cv::Mat> frames;  // grey
};

TagViews RenderTagViews() {
  BoardGrid g;
  g.cols = 6;
  g.rows = 5;
  g.tag_size_m = 0.04;
  g.spacing_m = 0.01;
  const Board board = MakeGridBoard(g);
  Scene scene;
  for (const BoardTag& tag : board.tags) {
    scene.quads.push_back(TagQuad(board.family, tag.id, tag.corners_in_board, 8));
  }
  TexturedQuad plate;
  plate.origin = Eigen::Vector3d(-0.01, -0.01, 0.0);
  plate.u_axis = Eigen::Vector3d(0.31, 0, 0);
  plate.v_axis = Eigen::Vector3d(0, 0.26, 0);
  plate.texture = cv::Mat(8, 8, CV_8UC1, cv::Scalar(255));
  plate.layer = 1;
  plate.two_sided = false;
  scene.quads.push_back(plate);
  for (TexturedQuad& q : scene.quads) BuildMipmaps(&q);

  TagViews v;
  v.camera.image_width = 640;
  v.camera.image_height = 480;
  v.camera.camera_matrix << 520.0, 0.0, 322.0, 0.0, 515.0, 238.0, 0.0, 0.0, 1.0;
  const Eigen::Vector3d centre(0.145, 0.12, 0.0);
  const double angles[6][2] = {{30, 0}, {-30, 5}, {0, 32}, {5, -32}, {22, 22}, {-24, -24}};
  RenderOptions ro;
  ro.supersample = 1;
  for (const auto& a : angles) {
    const Eigen::Matrix3d r =
        (Eigen::AngleAxisd(a[0] * M_PI / 180, Eigen::Vector3d::UnitX()) *
         Eigen::AngleAxisd(a[1] * M_PI / 180, Eigen::Vector3d::UnitY()))
            .toRotationMatrix();
    Eigen::Matrix4d cam_from_board = Eigen::Matrix4d::Identity();
    cam_from_board.topLeftCorner<3, 3>() = r;
    cam_from_board.topRightCorner<3, 1>() = Eigen::Vector3d(0, 0, 0.5) - r * centre;
    cv::Mat gray;
    cv::cvtColor(RenderFrame(scene, {}, v.camera, cam_from_board, ro), gray, cv::COLOR_BGR2GRAY);
    v.frames.push_back(gray);
  }
  return v;
}

TEST(CalibCliTest, AprilTagGridFromImagesBoardJsonAndVideo) {
  VIPCAP_REQUIRE_BINARY();
  TempDir tmp;
  const TagViews views = RenderTagViews();
  fs::create_directories(tmp.File("views"));
  for (size_t i = 0; i < views.frames.size(); ++i) {
    cv::imwrite(tmp.File("views/v" + std::to_string(i) + ".png"), views.frames[i]);
  }
  // A board-less image among them: rejected by name, with the reason.
  cv::imwrite(tmp.File("views/w_blank.png"), cv::Mat(480, 640, CV_8UC1, cv::Scalar(128)));
  const std::string grid = " --board apriltag-grid --tag-cols 6 --tag-rows 5 --tag-size 0.04 "
                           "--tag-spacing 0.01 ";
  std::string out;
  const std::string yaml = tmp.File("camera.yaml");
  ASSERT_EQ(RunCommand(vipcap + " calib camera " + tmp.File("views") + grid + "--out " + yaml,
                       &out),
            0)
      << out;
  ExpectContains(out, {"AprilTag grid 6×5 tag36h11, 40 mm tags, 10 mm gaps",
                       "image 1/7 v0.png: board found (120 corners, 30 tags)",
                       "w_blank.png: no tag36h11 tag of the board found, rejected",
                       "6/7 views", "[calib] wrote"});
  const CameraIntrinsics intr = ReadCameraYaml(yaml);
  // 6 clean views: K to 1 % (the pipeline test derives the tolerance; measured ≈ 0.1 %).
  EXPECT_NEAR(intr.fx(), 520.0, 5.2) << out;
  EXPECT_NEAR(intr.fy(), 515.0, 5.2) << out;
  EXPECT_NEAR(intr.cx(), 322.0, 5.2) << out;
  EXPECT_NEAR(intr.cy(), 238.0, 5.2) << out;
  ExpectContains(testing::ReadFileBytes(yaml),
                 {"board_kind: apriltag-grid", "tag_size: 4.0000000000000001e-02",
                  "rejection_reasons"});

  // The same board as a board.json: the same calibration.
  BoardGrid g;
  g.cols = 6;
  g.rows = 5;
  g.tag_size_m = 0.04;
  g.spacing_m = 0.01;
  WriteBoardJson(tmp.File("board.json"), MakeGridBoard(g));
  const std::string yaml2 = tmp.File("camera2.yaml");
  ASSERT_EQ(RunCommand(vipcap + " calib camera " + tmp.File("views") +
                           " --board apriltag-grid --board-json " + tmp.File("board.json") +
                           " --quiet --out " + yaml2,
                       &out),
            0)
      << out;
  const CameraIntrinsics intr2 = ReadCameraYaml(yaml2);
  EXPECT_NEAR(intr2.fx(), intr.fx(), 1e-6);
  EXPECT_NEAR(intr2.cy(), intr.cy(), 1e-6);
  ExpectContains(testing::ReadFileBytes(yaml2), {"tag_layout:", "board.json", "num_tags: 30"});

  // The views as a video (MJPG/AVI), every frame: views named by frame.
  const std::string video = tmp.File("calib.avi");
  {
    cv::VideoWriter writer(video, cv::VideoWriter::fourcc('M', 'J', 'P', 'G'), 10.0,
                           cv::Size(640, 480), true);
    ASSERT_TRUE(writer.isOpened());
    for (const cv::Mat& f : views.frames) {
      cv::Mat bgr;
      cv::cvtColor(f, bgr, cv::COLOR_GRAY2BGR);
      writer.write(bgr);
    }
  }
  const std::string yaml3 = tmp.File("camera3.yaml");
  ASSERT_EQ(RunCommand(vipcap + " calib camera " + video + grid + "--every 1 --out " + yaml3,
                       &out),
            0)
      << out;
  ExpectContains(out, {"6 views", "image 6/6 calib.avi#frame 5: board found", "6/6 views"});
  EXPECT_NEAR(ReadCameraYaml(yaml3).fx(), 520.0, 5.2) << out;
}

TEST(CalibCliTest, VideoAndBoardOptionErrors) {
  VIPCAP_REQUIRE_BINARY();
  TempDir tmp;
  const std::string yaml = tmp.File("camera.yaml");
  std::string out;
  // A video that does not exist: one line naming it.
  EXPECT_NE(RunCommand(vipcap + " calib camera " + tmp.File("nope.mp4") +
                           " --cols 9 --rows 6 --square 0.025 --out " + yaml,
                       &out),
            0);
  EXPECT_EQ(CountLines(out), 1) << out;
  ExpectContains(out, {"vipcap: error:", "nope.mp4", "no such video file"});
  // A file with a video name that is no video (OpenCV's backends may log their own lines too).
  testing::WriteFileBytes(tmp.File("junk.avi"), "not a video");
  EXPECT_NE(RunCommand(vipcap + " calib camera " + tmp.File("junk.avi") +
                           " --cols 9 --rows 6 --square 0.025 --out " + yaml,
                       &out),
            0);
  ExpectContains(out, {"vipcap: error: " + tmp.File("junk.avi") + ": "});

  cv::imwrite(tmp.File("a.png"), cv::Mat(48, 64, CV_8UC1, cv::Scalar(128)));
  const std::string in = tmp.File("a.png") + " ";
  struct Case {
    std::string args;
    std::vector<std::string> expected;
  };
  const std::vector<Case> cases = {
      {"--board apriltag-grid --tag-cols 6 --tag-rows 5", {"--tag-size is missing"}},
      {"--board apriltag-grid --tag-cols 6 --tag-rows 5 --tag-size 40",
       {"tag size 40 m", "metres"}},
      {"--board apriltag-grid --cols 9 --tag-cols 6 --tag-rows 5 --tag-size 0.04",
       {"--cols", "belong to --board chessboard"}},
      {"--cols 9 --rows 6 --square 0.025 --tag-size 0.04",
       {"--tag-size", "belong to --board apriltag-grid"}},
      {"--cols 9 --rows 6", {"a chessboard needs --cols, --rows", "--square"}},
      {"--board apriltag-grid --tag-cols 6 --tag-rows 6 --tag-size 0.04 --family tag16h5",
       {"ids up to 35", "30 codes"}},
      {"--board apriltag-grid --board-json " + tmp.File("missing.json"), {"missing.json"}},
      {"--board apriltag-grid --board-json " + tmp.File("x.json") + " --tag-cols 3",
       {"either --board-json or --tag-cols"}},
  };
  testing::WriteFileBytes(tmp.File("x.json"), "{}");
  for (const Case& c : cases) {
    EXPECT_NE(RunCommand(vipcap + " calib camera " + in + c.args + " --out " + yaml, &out), 0)
        << c.args;
    EXPECT_EQ(CountLines(out), 1) << c.args << ": " << out;
    ExpectContains(out, c.expected);
    ExpectContains(out, {"vipcap: error:"});
  }
  EXPECT_FALSE(fs::exists(yaml));
}

}  // namespace
}  // namespace vipcap
