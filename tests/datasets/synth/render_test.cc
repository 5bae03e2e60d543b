// AprilTag images and the synthetic-scene renderer: tags decode with libapriltag at the
// documented corners, rendered boards are detected where the board's 3D corners project,
// projection/occlusion/determinism, and enough texture for SfM.
#include "datasets/synth/render.h"

#include <apriltag/apriltag.h>
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <map>
#include <opencv2/imgproc.hpp>

#include "body/builtin_model.h"
#include "body/lbs.h"
#include "core/error.h"
#include "datasets/synth/apriltag_image.h"
#include "datasets/formats/board.h"

namespace vipcap {
namespace {

// libapriltag reports corners with pixel centres at (0.5, 0.5) (its quads are fitted to
// boundaries between pixels x and x+1 at x + 1); OpenCV's (and vipcap's) centre is (0, 0).
// Measured on ideal binary tags it also sits ~0.125 px inside the true edge (AprilRobotics/
// apriltag#334), hence the 0.25 px tolerance on perfect images.
constexpr double kAprilTagCenterOffset = 0.5;

struct Detection {
  int id;
  int hamming;
  std::array<Eigen::Vector2d, 4> corners;  // OpenCV pixel convention
};

std::vector<Detection> Detect(const cv::Mat& image, const std::string& family, float decimate = 1.0f) {
  cv::Mat gray;
  if (image.channels() == 3) {
    cv::cvtColor(image, gray, cv::COLOR_BGR2GRAY);
  } else {
    gray = image.clone();
  }
  // One detector per family for the whole test run. Error correction of 1 bit (0 for the
  // three big families, whose 2-bit tables take about a minute to build); every test asserts
  // hamming 0 anyway.
  struct FamilyDetector {
    AprilTagFamilyPtr family;
    apriltag_detector_t* detector = nullptr;
  };
  static std::map<std::string, FamilyDetector> detectors;
  FamilyDetector& fd = detectors[family];
  if (fd.detector == nullptr) {
    fd.family = MakeAprilTagFamily(family);
    fd.detector = apriltag_detector_create();
    const bool big = family == "tagStandard52h13" || family == "tagCustom48h12" || family == "tagCircle49h12";
    apriltag_detector_add_family_bits(fd.detector, fd.family.get(), big ? 0 : 1);
    fd.detector->nthreads = 1;
  }
  apriltag_detector_t* td = fd.detector;
  td->quad_decimate = decimate;
  image_u8_t im{gray.cols, gray.rows, static_cast<int32_t>(gray.step), gray.data};
  zarray_t* dets = apriltag_detector_detect(td, &im);
  std::vector<Detection> out;
  for (int i = 0; i < zarray_size(dets); ++i) {
    apriltag_detection_t* d;
    zarray_get(dets, i, &d);
    Detection det{d->id, d->hamming, {}};
    for (int k = 0; k < 4; ++k) {
      det.corners[k] = Eigen::Vector2d(d->p[k][0], d->p[k][1]) - Eigen::Vector2d::Constant(kAprilTagCenterOffset);
    }
    out.push_back(det);
  }
  apriltag_detections_destroy(dets);
  return out;
}

CameraIntrinsics SmallCamera() {
  CameraIntrinsics c;
  c.image_width = 320;
  c.image_height = 240;
  c.camera_matrix << 300, 0, 159.5, 0, 300, 119.5, 0, 0, 1;
  c.distortion = Eigen::VectorXd::Zero(5);
  return c;
}


// A 2×3 grid board (16 cm tags, 4 cm gaps) placed in the world, facing a viewer at the origin
// looking along +z, then tilted.
Board WorldBoard(const std::string& family = "tag36h11", int first_id = 0) {
  BoardGrid grid;
  grid.rows = 2;
  grid.cols = 3;
  grid.tag_size_m = 0.16;
  // Room for each tag's full image (data bits outside the border for tagStandard*) plus a
  // one-module quiet zone on each side.
  const AprilTagLayout layout = GetAprilTagLayout(family);
  grid.spacing_m = std::max(0.04, (layout.total_width - layout.width_at_border + 2) * 0.16 / layout.width_at_border);
  grid.first_id = first_id;
  Board board = MakeGridBoard(grid, family);
  // Board x (right) → world −x, board y (down) → world −y, z (into the board) → +z; then a tilt.
  const Eigen::Matrix3d facing = Eigen::Vector3d(-1, -1, 1).asDiagonal();
  const Eigen::Matrix3d tilt = (Eigen::AngleAxisd(0.45, Eigen::Vector3d::UnitY()) *
                                Eigen::AngleAxisd(-0.2, Eigen::Vector3d::UnitX()))
                                   .toRotationMatrix();
  const Eigen::Vector3d board_center_in_board(1.5 * grid.tag_size_m + grid.spacing_m,
                                              grid.tag_size_m + 0.5 * grid.spacing_m, 0);
  const Eigen::Vector3d where(0.05, 0.1, 1.3);
  for (BoardTag& tag : board.tags) {
    for (Eigen::Vector3d& c : tag.corners_in_board) c = tilt * facing * (c - board_center_in_board) + where;
  }
  return board;
}

struct CornerErrors {
  int found = 0;
  double max_px = 0, mean_px = 0;
};

CornerErrors CompareToBoard(const std::vector<Detection>& dets, const Board& board,
                            const CameraIntrinsics& intr, const Eigen::Matrix4d& cam_from_world) {
  CornerErrors e;
  int n = 0;
  for (const Detection& d : dets) {
    const BoardTag* tag = board.Find(d.id);
    EXPECT_NE(tag, nullptr) << "detected id " << d.id << " not on the board";
    if (tag == nullptr) continue;
    EXPECT_EQ(d.hamming, 0) << "tag " << d.id;
    ++e.found;
    for (int k = 0; k < 4; ++k) {
      Eigen::Vector2d expected;
      EXPECT_TRUE(ProjectPoint(intr, cam_from_world, tag->corners_in_board[k], &expected));
      const double err = (d.corners[k] - expected).norm();
      e.max_px = std::max(e.max_px, err);
      e.mean_px += err;
      ++n;
    }
  }
  if (n > 0) e.mean_px /= n;
  return e;
}

// ---------------------------------------------------------------------------------------------

TEST(AprilTagImage, DecodesAtTheDocumentedCorners) {
  const std::vector<std::pair<std::string, std::vector<int>>> cases = {
      {"tag36h11", {0, 1, 17, 586}},      {"tag25h9", {0, 34}},         {"tag16h5", {0, 29}},
      {"tagStandard41h12", {0, 2114}},    {"tagCircle21h7", {5}},       {"tagStandard52h13", {7}},
      {"tagCustom48h12", {11}},           {"tagCircle49h12", {3}}};
  for (const auto& [family, ids] : cases) {
    const AprilTagLayout layout = GetAprilTagLayout(family);
    for (int id : ids) {
      for (int ppb : {4, 7}) {
        const cv::Mat tag = AprilTagImage(family, id, ppb);
        ASSERT_EQ(tag.type(), CV_8UC1);
        ASSERT_EQ(tag.cols, layout.total_width * ppb);
        ASSERT_EQ(tag.rows, layout.total_width * ppb);
        const int pad = 3 * ppb;  // quiet zone for the reversed-border families
        cv::Mat image;
        cv::copyMakeBorder(tag, image, pad, pad, pad, pad, cv::BORDER_CONSTANT, cv::Scalar(255));
        const std::vector<Detection> dets = Detect(image, family);
        ASSERT_EQ(dets.size(), 1u) << family << " id " << id << " ppb " << ppb;
        EXPECT_EQ(dets[0].id, id) << family;
        EXPECT_EQ(dets[0].hamming, 0) << family << " id " << id;
        const auto expected = AprilTagImageCorners(family, ppb);
        for (int k = 0; k < 4; ++k) {
          const Eigen::Vector2d e(expected[k].x + pad, expected[k].y + pad);
          EXPECT_LT((dets[0].corners[k] - e).norm(), 0.25)
              << family << " id " << id << " ppb " << ppb << " corner " << k << ": " << dets[0].corners[k].transpose()
              << " vs " << e.transpose();
        }
      }
    }
  }
}

TEST(AprilTagImage, ClassicTagHasWhiteRingAndBlackBorder) {
  // tag36h11: 10 modules; ring 0 white (quiet zone), ring 1 black (the detected border, whose
  // outer edge is tag_size: 8 modules).
  const cv::Mat tag = AprilTagImage("tag36h11", 0, 1);
  ASSERT_EQ(tag.cols, 10);
  for (int i = 0; i < 10; ++i) {
    EXPECT_EQ(tag.at<uint8_t>(0, i), 255);
    EXPECT_EQ(tag.at<uint8_t>(9, i), 255);
    EXPECT_EQ(tag.at<uint8_t>(i, 0), 255);
  }
  for (int i = 1; i < 9; ++i) {
    EXPECT_EQ(tag.at<uint8_t>(1, i), 0);
    EXPECT_EQ(tag.at<uint8_t>(8, i), 0);
  }
  const AprilTagLayout layout = GetAprilTagLayout("tag36h11");
  EXPECT_EQ(layout.width_at_border, 8);
  EXPECT_EQ(layout.border_offset(), 1);
  EXPECT_EQ(layout.num_codes, 587);
}

TEST(AprilTagImage, RejectsBadArguments) {
  EXPECT_THROW(AprilTagImage("tag99h1", 0, 4), Error);
  EXPECT_THROW(AprilTagImage("tag36h11", 587, 4), Error);
  EXPECT_THROW(AprilTagImage("tag36h11", -1, 4), Error);
  EXPECT_THROW(AprilTagImage("tag36h11", 0, 0), Error);
}

// ---------------------------------------------------------------------------------------------

TEST(RenderFrame, BoardTagsDetectedAtProjectedCorners) {
  const Board board = WorldBoard();
  std::string problem;
  ASSERT_TRUE(board.Check(&problem)) << problem;
  SceneOptions so;
  so.floor_y = -1.165;  // these scenes were laid out around the model-frame floor
  so.texture_pixels = 256;  // fast; the background only has to be there
  const Scene scene = MakeSyntheticScene(so, board);
  const CameraIntrinsics intr = SmallCamera();
  for (const Eigen::Vector3d& eye : {Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(-0.3, 0.2, 0.1)}) {
    const Eigen::Matrix4d cam_from_world = CamFromWorldLookingAt(eye, Eigen::Vector3d(0.1, 0.05, 1.3));
    const cv::Mat image = RenderFrame(scene, {}, intr, cam_from_world);
    ASSERT_EQ(image.type(), CV_8UC3);
    ASSERT_EQ(image.cols, 320);
    for (float decimate : {1.0f, 2.0f}) {
      const CornerErrors e = CompareToBoard(Detect(image, board.family, decimate), board, intr, cam_from_world);
      EXPECT_EQ(e.found, 6) << "decimate " << decimate;
      EXPECT_LT(e.max_px, 0.6) << "decimate " << decimate;
      EXPECT_LT(e.mean_px, 0.35) << "decimate " << decimate;
      std::printf("board at eye (%.1f %.1f %.1f), decimate %.0f: %d tags, corner error mean %.3f max %.3f px\n",
                  eye.x(), eye.y(), eye.z(), decimate, e.found, e.mean_px, e.max_px);
    }
  }
}

TEST(RenderFrame, BoardOnAWallWithDistortion) {
  // Board flat on the +z wall (coplanar: the tag layers must win the depth ties), a distorted
  // camera; detections must match the *distorted* projection.
  SceneOptions so;
  so.floor_y = -1.165;  // these scenes were laid out around the model-frame floor
  so.texture_pixels = 256;
  so.wall_distance_m = 2.5;
  BoardGrid grid{2, 3, 0.2, 0.05, 10};
  Board board = MakeGridBoard(grid, "tag36h11");
  const Eigen::Matrix3d facing = Eigen::Vector3d(-1, -1, 1).asDiagonal();
  for (BoardTag& tag : board.tags) {
    for (Eigen::Vector3d& c : tag.corners_in_board) c = facing * (c - Eigen::Vector3d(0.35, 0.225, 0)) + Eigen::Vector3d(0, 0.2, 2.5);
  }
  const Scene scene = MakeSyntheticScene(so, board);
  CameraIntrinsics intr = SmallCamera();
  intr.distortion.resize(5);
  intr.distortion << -0.25, 0.08, 0.001, -0.0015, -0.01;
  // The board in the upper-left part of the image, where the distortion is strong.
  const Eigen::Matrix4d cam_from_world = CamFromWorldLookingAt(Eigen::Vector3d(0.3, 0.1, 0.6), Eigen::Vector3d(-0.4, -0.2, 2.5));
  const cv::Mat image = RenderFrame(scene, {}, intr, cam_from_world);
  const CornerErrors e = CompareToBoard(Detect(image, board.family), board, intr, cam_from_world);
  EXPECT_EQ(e.found, 6);
  EXPECT_LT(e.max_px, 0.6);
  EXPECT_LT(e.mean_px, 0.35);
  std::printf("distorted camera, board on a wall: %d tags, corner error mean %.3f max %.3f px\n", e.found,
              e.mean_px, e.max_px);
  // The undistorted projection is far off near the image border: the distortion is really applied.
  CameraIntrinsics pinhole = intr;
  pinhole.distortion.setZero();
  double max_shift = 0;
  for (const BoardTag& tag : board.tags) {
    for (const Eigen::Vector3d& c : tag.corners_in_board) {
      Eigen::Vector2d a, b;
      ProjectPoint(intr, cam_from_world, c, &a);
      ProjectPoint(pinhole, cam_from_world, c, &b);
      max_shift = std::max(max_shift, (a - b).norm());
    }
  }
  EXPECT_GT(max_shift, 3.0);
}

TEST(RenderFrame, OtherFamiliesOnBoards) {
  for (const std::string family : {"tag25h9", "tagStandard41h12"}) {
    const Board board = WorldBoard(family, 3);
    SceneOptions so;
    so.floor_y = -1.165;  // these scenes were laid out around the model-frame floor
    so.texture_pixels = 128;
    const Scene scene = MakeSyntheticScene(so, board);
    const CameraIntrinsics intr = SmallCamera();
    const Eigen::Matrix4d cam_from_world = CamFromWorldLookingAt(Eigen::Vector3d(0, 0, 0.2), Eigen::Vector3d(0.05, 0.1, 1.3));
    const CornerErrors e = CompareToBoard(Detect(RenderFrame(scene, {}, intr, cam_from_world), family), board, intr,
                                          cam_from_world);
    EXPECT_EQ(e.found, 6) << family;
    EXPECT_LT(e.max_px, 0.6) << family;
  }
}

// Weighted centroid of "red" pixels (R well above G and B).
Eigen::Vector2d RedCentroid(const cv::Mat& image, double* mass) {
  double sx = 0, sy = 0, sw = 0;
  for (int y = 0; y < image.rows; ++y) {
    for (int x = 0; x < image.cols; ++x) {
      const cv::Vec3b p = image.at<cv::Vec3b>(y, x);
      const double w = std::max(0, int(p[2]) - int(p[1]));
      sx += w * x;
      sy += w * y;
      sw += w;
    }
  }
  *mass = sw;
  return Eigen::Vector2d(sx / sw, sy / sw);
}

// 5×5 black texels with a red centre texel: after bilinear magnification a symmetric red
// "tent" centred on the quad's centre. (Texture edges are filtered continuously; the quad's own
// geometric outline is anti-aliased only to 1/supersample px, so the test measures the texture.)
cv::Mat RedDotTexture() {
  cv::Mat t(5, 5, CV_8UC3, cv::Scalar(0, 0, 0));
  t.at<cv::Vec3b>(2, 2) = cv::Vec3b(0, 0, 255);
  return t;
}

TEST(RenderFrame, SmallQuadAppearsAtItsProjection) {
  const CameraIntrinsics intr = SmallCamera();
  const Eigen::Matrix4d cam_from_world = CamFromWorldLookingAt(Eigen::Vector3d(0.4, 0.3, -0.5), Eigen::Vector3d(0.2, 0.1, 3));
  for (const Eigen::Vector3d& center : {Eigen::Vector3d(0.3, -0.2, 3), Eigen::Vector3d(-0.55, 0.4, 2.4)}) {
    Scene scene;
    TexturedQuad q;
    // A 10 cm square facing the camera (two-sided anyway).
    const Eigen::Matrix3d world_from_cam = cam_from_world.topLeftCorner<3, 3>().transpose();
    q.u_axis = 0.1 * world_from_cam.col(0);
    q.v_axis = 0.1 * world_from_cam.col(1);
    q.origin = center - 0.5 * (q.u_axis + q.v_axis);
    q.texture = RedDotTexture();
    scene.quads.push_back(q);
    const cv::Mat image = RenderFrame(scene, {}, intr, cam_from_world);
    Eigen::Vector2d expected;
    ASSERT_TRUE(ProjectPoint(intr, cam_from_world, center, &expected));
    // By hand: K (R X + t) / z.
    const Eigen::Vector3d xc = cam_from_world.topLeftCorner<3, 3>() * center + cam_from_world.topRightCorner<3, 1>();
    const Eigen::Vector3d h = intr.camera_matrix * xc;
    EXPECT_NEAR(expected.x(), h.x() / h.z(), 1e-9);
    EXPECT_NEAR(expected.y(), h.y() / h.z(), 1e-9);
    double mass;
    const Eigen::Vector2d c = RedCentroid(image, &mass);
    EXPECT_GT(mass, 0);
    EXPECT_NEAR(c.x(), expected.x(), 0.05);
    EXPECT_NEAR(c.y(), expected.y(), 0.05);
  }
}

TEST(RenderFrame, SupersamplingKeepsPixelCenters) {
  // The same red quad at supersample 1, 2, 3: the centroid must not move.
  const CameraIntrinsics intr = SmallCamera();
  const Eigen::Matrix4d cam_from_world = CamFromWorldLookingAt(Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(0.1, 0.05, 2));
  Scene scene;
  TexturedQuad q;
  q.origin = Eigen::Vector3d(0.13, 0.02, 2);
  q.u_axis = Eigen::Vector3d(-0.06, 0, 0);
  q.v_axis = Eigen::Vector3d(0, -0.05, 0.01);
  q.texture = RedDotTexture();
  scene.quads.push_back(q);
  Eigen::Vector2d expected;
  ProjectPoint(intr, cam_from_world, q.origin + 0.5 * (q.u_axis + q.v_axis), &expected);
  for (int s : {1, 2, 3}) {
    RenderOptions ro;
    ro.supersample = s;
    double mass;
    const Eigen::Vector2d c = RedCentroid(RenderFrame(scene, {}, intr, cam_from_world, ro), &mass);
    EXPECT_NEAR(c.x(), expected.x(), 0.05) << "supersample " << s;
    EXPECT_NEAR(c.y(), expected.y(), 0.05) << "supersample " << s;
  }
}

// Two triangles forming a square at depth z, facing −z (the camera).
RowMatrixX3i SquareFaces() {
  RowMatrixX3i f(2, 3);
  f << 0, 1, 2, 0, 2, 3;
  return f;
}
RenderMesh SquareMesh(double z, double half, const RowMatrixX3i* faces) {
  RenderMesh m;
  m.vertices_in_world.resize(4, 3);
  m.vertices_in_world << -half, -half, z, half, -half, z, half, half, z, -half, half, z;
  m.faces = faces;
  m.color_bgr = {255, 0, 0};
  return m;
}

TEST(RenderFrame, MeshesAndQuadsOccludeEachOther) {
  const CameraIntrinsics intr = SmallCamera();
  const Eigen::Matrix4d cam_from_world = CamFromWorldLookingAt(Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(0, 0, 1));
  Scene scene;
  TexturedQuad q;
  q.origin = Eigen::Vector3d(1, 1, 3);
  q.u_axis = Eigen::Vector3d(-2, 0, 0);
  q.v_axis = Eigen::Vector3d(0, -2, 0);
  q.texture = cv::Mat(8, 8, CV_8UC3, cv::Scalar(0, 255, 0));  // green
  scene.quads.push_back(q);
  const RowMatrixX3i faces = SquareFaces();
  const cv::Point center(160, 120), off_mesh(160 + 75, 120);  // mesh ±0.2 m at z = 2 → ±30 px
  RenderOptions ro;
  ro.ambient = 1.0;  // mesh colour exactly color_bgr
  // Mesh in front of the quad.
  cv::Mat image = RenderFrame(scene, {SquareMesh(2.0, 0.2, &faces)}, intr, cam_from_world, ro);
  EXPECT_EQ(image.at<cv::Vec3b>(center), cv::Vec3b(255, 0, 0));
  EXPECT_EQ(image.at<cv::Vec3b>(off_mesh), cv::Vec3b(0, 255, 0));
  // Mesh behind the quad: hidden.
  image = RenderFrame(scene, {SquareMesh(4.0, 0.4, &faces)}, intr, cam_from_world, ro);
  EXPECT_EQ(image.at<cv::Vec3b>(center), cv::Vec3b(0, 255, 0));
  // A second, nearer quad hides the first; a coplanar one of a higher layer wins the tie.
  TexturedQuad near = q;
  near.origin.z() = 2.5;
  near.texture = cv::Mat(8, 8, CV_8UC3, cv::Scalar(0, 0, 255));
  Scene two = scene;
  two.quads.push_back(near);
  image = RenderFrame(two, {}, intr, cam_from_world);
  EXPECT_EQ(image.at<cv::Vec3b>(center), cv::Vec3b(0, 0, 255));
  TexturedQuad tie = q;
  tie.texture = cv::Mat(8, 8, CV_8UC3, cv::Scalar(255, 255, 0));
  tie.layer = 1;
  for (bool tie_first : {false, true}) {
    Scene s;
    s.quads = tie_first ? std::vector<TexturedQuad>{tie, q} : std::vector<TexturedQuad>{q, tie};
    image = RenderFrame(s, {}, intr, cam_from_world);
    EXPECT_EQ(image.at<cv::Vec3b>(center), cv::Vec3b(255, 255, 0)) << "tie first " << tie_first;
  }
  // Nothing: sky (bright, bluish: B > R).
  image = RenderFrame(Scene{}, {}, intr, cam_from_world);
  const cv::Vec3b sky = image.at<cv::Vec3b>(10, 160);
  EXPECT_GT(sky[0], sky[2]);
  EXPECT_GT(sky[0], 150);
}

TEST(RenderFrame, OneSidedQuadShowsBackColorFromBehind) {
  const CameraIntrinsics intr = SmallCamera();
  const Eigen::Matrix4d cam_from_world = CamFromWorldLookingAt(Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(0, 0, 1));
  TexturedQuad q;
  // Seen from the camera u points left (world +x is image left) → front faces away.
  q.origin = Eigen::Vector3d(-1, 1, 3);
  q.u_axis = Eigen::Vector3d(2, 0, 0);
  q.v_axis = Eigen::Vector3d(0, -2, 0);
  q.texture = cv::Mat(8, 8, CV_8UC3, cv::Scalar(0, 255, 0));
  q.two_sided = false;
  q.back_color_bgr = {10, 20, 30};
  Scene scene;
  scene.quads.push_back(q);
  EXPECT_EQ(RenderFrame(scene, {}, intr, cam_from_world).at<cv::Vec3b>(120, 160), cv::Vec3b(10, 20, 30));
  // u pointing to the image's right (world −x), v down (world −y): u × v = +z, so the front
  // (−(u × v)) faces the camera.
  scene.quads[0].origin = Eigen::Vector3d(1, 1, 3);
  scene.quads[0].u_axis = Eigen::Vector3d(-2, 0, 0);
  scene.quads[0].v_axis = Eigen::Vector3d(0, -2, 0);
  EXPECT_EQ(RenderFrame(scene, {}, intr, cam_from_world).at<cv::Vec3b>(120, 160), cv::Vec3b(0, 255, 0));
}

TEST(RenderFrame, BuiltinBodyIsDrawnWhereItProjects) {
  const BodyModel& model = BuiltinBodyModel();
  const BodyEvaluation body = EvaluateBody(model, Eigen::VectorXd::Zero(72), Eigen::VectorXd::Zero(10),
                                           Eigen::Vector3d(0, 0, 0));
  RenderMesh mesh;
  mesh.vertices_in_world = body.vertices;
  mesh.faces = &model.data().faces;
  mesh.color_bgr = {255, 0, 255};
  const CameraIntrinsics intr = SmallCamera();
  const Eigen::Matrix4d cam_from_world = CamFromWorldLookingAt(Eigen::Vector3d(0, 0, 4), Eigen::Vector3d(0, 0, 0));
  SceneOptions so;
  so.floor_y = -1.165;  // these scenes were laid out around the model-frame floor
  so.texture_pixels = 128;
  const cv::Mat image = RenderFrame(MakeSyntheticScene(so), {mesh}, intr, cam_from_world);
  for (int j : {kPelvis, kSpine2, kHead, kLeftKnee}) {
    Eigen::Vector2d px;
    ASSERT_TRUE(ProjectPoint(intr, cam_from_world, body.joints.row(j).transpose(), &px));
    const cv::Vec3b p = image.at<cv::Vec3b>(cvRound(px.y()), cvRound(px.x()));
    EXPECT_EQ(p[1], 0) << "joint " << j;  // magenta shades only: G = 0
    EXPECT_GT(p[0], 50) << "joint " << j;
  }
}

TEST(RenderFrame, DeterministicAndSeeded) {
  SceneOptions so;
  so.floor_y = -1.165;  // these scenes were laid out around the model-frame floor
  so.texture_pixels = 128;
  const Board board = WorldBoard();
  const Scene a = MakeSyntheticScene(so, board), b = MakeSyntheticScene(so, board);
  so.seed = 2;
  const Scene c = MakeSyntheticScene(so, board);
  ASSERT_EQ(a.quads.size(), c.quads.size());
  const size_t num_background = 9 + 8;  // 3×3 ground tiles, 4 walls × 2 tiles
  EXPECT_EQ(a.quads.size(), num_background + 6 + 1);  // + 6 tags, 1 plate
  for (size_t i = 0; i < num_background; ++i) {
    EXPECT_EQ(cv::norm(a.quads[i].texture, b.quads[i].texture, cv::NORM_INF), 0) << i;
    EXPECT_GT(cv::norm(a.quads[i].texture, c.quads[i].texture, cv::NORM_L1) / a.quads[i].texture.total(), 30.0) << i;
  }
  for (size_t i = 1; i < num_background; ++i) {  // no two tiles alike
    const size_t ref = i < 9 ? 0 : 9;
    if (i == ref) continue;
    ASSERT_EQ(a.quads[ref].texture.size(), a.quads[i].texture.size());
    EXPECT_GT(cv::norm(a.quads[ref].texture, a.quads[i].texture, cv::NORM_L1) / a.quads[i].texture.total(), 30.0) << i;
  }
  const CameraIntrinsics intr = SmallCamera();
  const Eigen::Matrix4d cam_from_world = CamFromWorldLookingAt(Eigen::Vector3d(0.5, 0.3, -1), Eigen::Vector3d(0, -0.5, 3));
  const cv::Mat ia = RenderFrame(a, {}, intr, cam_from_world), ib = RenderFrame(b, {}, intr, cam_from_world);
  EXPECT_EQ(cv::norm(ia, ib, cv::NORM_INF), 0);
  EXPECT_GT(cv::norm(ia, RenderFrame(c, {}, intr, cam_from_world), cv::NORM_L1), 0);
}

TEST(MakeSyntheticScene, GeometryFacesTheOriginAndTagsSitOnTheBoard) {
  SceneOptions so;
  so.floor_y = -1.165;  // these scenes were laid out around the model-frame floor
  so.texture_pixels = 64;
  const Board board = WorldBoard();
  const Scene scene = MakeSyntheticScene(so, board);
  ASSERT_EQ(scene.quads.size(), 9u + 8u + 6u + 1u);
  double ground_area = 0;
  for (size_t i = 0; i < 17; ++i) {
    const TexturedQuad& q = scene.quads[i];
    const Eigen::Vector3d front = -q.u_axis.cross(q.v_axis).normalized();
    const Eigen::Vector3d center = q.origin + 0.5 * (q.u_axis + q.v_axis);
    if (i < 9) {  // ground: at floor_y, facing up, within ±ground_half_size_m
      EXPECT_NEAR(center.y(), so.floor_y, 1e-12);
      EXPECT_NEAR(front.y(), 1.0, 1e-12);
      EXPECT_LE(center.cwiseAbs().x(), so.ground_half_size_m);
      ground_area += q.u_axis.cross(q.v_axis).norm();
    } else {  // walls: facing the origin, at wall_distance_m, floor to wall_height_m
      EXPECT_GT(front.dot(-center), 0) << i;
      EXPECT_NEAR(std::max(std::abs(center.x()), std::abs(center.z())), so.wall_distance_m, 1e-12);
      EXPECT_NEAR(center.y(), so.floor_y + 0.5 * so.wall_height_m, 1e-12);
      EXPECT_NEAR(q.v_axis.norm(), so.wall_height_m, 1e-12);
    }
  }
  EXPECT_NEAR(ground_area, 4 * so.ground_half_size_m * so.ground_half_size_m, 1e-9);
  // Each tag quad's detected square is exactly the board tag's corners.
  const AprilTagLayout layout = GetAprilTagLayout(board.family);
  const double a = double(layout.border_offset()) / layout.total_width;
  const double b = double(layout.border_offset() + layout.width_at_border) / layout.total_width;
  for (size_t k = 0; k < board.tags.size(); ++k) {
    const TexturedQuad& q = scene.quads[17 + k];
    const auto& c = board.tags[k].corners_in_board;
    auto at = [&](double s, double t) { return Eigen::Vector3d(q.origin + s * q.u_axis + t * q.v_axis); };
    EXPECT_LT((at(a, b) - c[0]).norm(), 1e-12);  // bottom-left
    EXPECT_LT((at(b, b) - c[1]).norm(), 1e-12);
    EXPECT_LT((at(b, a) - c[2]).norm(), 1e-12);
    EXPECT_LT((at(a, a) - c[3]).norm(), 1e-12);  // top-left
    EXPECT_EQ(q.layer, 2);
    EXPECT_FALSE(q.two_sided);
  }
  EXPECT_EQ(scene.quads.back().layer, 1);  // the plate
}

int CountCorners(const cv::Mat& image) {
  cv::Mat gray;
  cv::cvtColor(image, gray, cv::COLOR_BGR2GRAY);
  std::vector<cv::Point2f> corners;
  cv::goodFeaturesToTrack(gray, corners, 5000, 0.01, 3);
  return static_cast<int>(corners.size());
}

TEST(RenderFrame, EnoughTextureForSfm) {
  // A smaller room with the default texel density (ground 12 m / 3 tiles / 1024 px ≈ 3.9 mm,
  // walls 5 m / 1024 px ≈ 4.9 mm), one tile per surface to keep the test fast.
  SceneOptions so;
  so.floor_y = -1.165;  // these scenes were laid out around the model-frame floor
  so.ground_half_size_m = 2;
  so.ground_tiles = 1;
  so.wall_distance_m = 2.5;
  so.wall_tiles = 1;
  const Scene scene = MakeSyntheticScene(so);
  const CameraIntrinsics intr = SmallCamera();
  const Eigen::Matrix4d wall = CamFromWorldLookingAt(Eigen::Vector3d(0.5, 0.3, -1), Eigen::Vector3d(1, 0, 2.5));
  const Eigen::Matrix4d ground = CamFromWorldLookingAt(Eigen::Vector3d(0, 0.5, -1), Eigen::Vector3d(0.3, -1.165, 0.8));
  const Eigen::Matrix4d corner = CamFromWorldLookingAt(Eigen::Vector3d(-1, 0.5, -1), Eigen::Vector3d(2.5, -0.5, 2.5));
  const int n_wall = CountCorners(RenderFrame(scene, {}, intr, wall));
  const int n_ground = CountCorners(RenderFrame(scene, {}, intr, ground));
  const int n_corner = CountCorners(RenderFrame(scene, {}, intr, corner));
  std::printf("corners (goodFeaturesToTrack, 320x240): wall %d, ground %d, room corner %d\n", n_wall, n_ground,
              n_corner);
  EXPECT_GT(n_wall, 300);
  EXPECT_GT(n_ground, 300);
  EXPECT_GT(n_corner, 300);
}

TEST(RenderFrame, DistortionModelMatchesOpenCVFormula) {
  // OpenCV: x'' = x' (1 + k1 r² + k2 r⁴ + k3 r⁶)/(1 + k4 r² + k5 r⁴ + k6 r⁶) + 2 p1 x'y' +
  // p2 (r² + 2x'²) + s1 r² + s2 r⁴; y'' likewise with p1 (r² + 2y'²) + 2 p2 x'y' + s3 r² + s4 r⁴.
  Eigen::VectorXd d(12);
  d << -0.3, 0.1, 0.002, -0.003, 0.02, 0.01, -0.02, 0.005, 0.001, -0.002, 0.003, 0.0015;
  const double x = 0.4, y = -0.25, r2 = x * x + y * y;
  const double radial = (1 - 0.3 * r2 + 0.1 * r2 * r2 + 0.02 * r2 * r2 * r2) /
                        (1 + 0.01 * r2 - 0.02 * r2 * r2 + 0.005 * r2 * r2 * r2);
  const double xd = x * radial + 2 * 0.002 * x * y - 0.003 * (r2 + 2 * x * x) + 0.001 * r2 - 0.002 * r2 * r2;
  const double yd = y * radial + 0.002 * (r2 + 2 * y * y) + 2 * -0.003 * x * y + 0.003 * r2 + 0.0015 * r2 * r2;
  const Eigen::Vector2d got = DistortNormalized(d, Eigen::Vector2d(x, y));
  EXPECT_NEAR(got.x(), xd, 1e-15);
  EXPECT_NEAR(got.y(), yd, 1e-15);
  Eigen::VectorXd tilted = Eigen::VectorXd::Zero(14);
  tilted[12] = 0.01;
  EXPECT_THROW(DistortNormalized(tilted, Eigen::Vector2d(x, y)), Error);
}

TEST(RenderFrame, RejectsBadInput) {
  const CameraIntrinsics intr = SmallCamera();
  const Eigen::Matrix4d pose = Eigen::Matrix4d::Identity();
  Scene scene;
  scene.quads.emplace_back();  // empty texture
  EXPECT_THROW(RenderFrame(scene, {}, intr, pose), Error);
  scene.quads[0].texture = cv::Mat(4, 4, CV_32FC1, cv::Scalar(0));
  EXPECT_THROW(RenderFrame(scene, {}, intr, pose), Error);
  RenderMesh no_faces;
  EXPECT_THROW(RenderFrame(Scene{}, {no_faces}, intr, pose), Error);
  const RowMatrixX3i faces = SquareFaces();
  RenderMesh bad = SquareMesh(2, 0.1, &faces);
  bad.vertices_in_world.conservativeResize(3, 3);
  EXPECT_THROW(RenderFrame(Scene{}, {bad}, intr, pose), Error);
  RenderOptions ro;
  ro.supersample = 0;
  EXPECT_THROW(RenderFrame(Scene{}, {}, intr, pose, ro), Error);
  CameraIntrinsics tilted = intr;
  tilted.distortion = Eigen::VectorXd::Zero(14);
  tilted.distortion[13] = 0.01;
  EXPECT_THROW(RenderFrame(Scene{}, {}, tilted, pose), Error);
  SceneOptions so;
  so.floor_y = -1.165;  // these scenes were laid out around the model-frame floor
  so.texture_pixels = 4;
  EXPECT_THROW(MakeSyntheticScene(so), Error);
  EXPECT_THROW(MakeSyntheticScene(SceneOptions{}, Board{}), Error);
}

}  // namespace
}  // namespace vipcap
