#include "vision/board_pose.h"

#include <apriltag/apriltag.h>
#include <apriltag/tag36h11.h>
#include <ceres/gradient_checker.h>

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>

#include <cstdlib>
#include <opencv2/imgproc.hpp>

#include <cmath>
#include <opencv2/calib3d.hpp>
#include <iostream>
#include <limits>
#include <random>

#include "test_util.h"

namespace vipcap {
namespace {

constexpr double kPi = 3.14159265358979323846;

// A rows × cols grid of tags in the z = 0 plane of F^W (x right, y down, z into the board), tag
// centres at ((c + ½) pitch, (r + ½) pitch), corners in libapriltag's order (datasets/formats/board.h):
// centre + (−s/2, +s/2), (+s/2, +s/2), (+s/2, −s/2), (−s/2, −s/2). Ids row-major from first_id.
BoardLayout GridLayout(int rows, int cols, double size, double spacing, int first_id = 0) {
  BoardLayout layout;
  const double pitch = size + spacing, h = size / 2;
  for (int r = 0; r < rows; ++r) {
    for (int c = 0; c < cols; ++c) {
      const Eigen::Vector3d centre((c + 0.5) * pitch, (r + 0.5) * pitch, 0.0);
      layout[first_id + r * cols + c] = {centre + Eigen::Vector3d(-h, h, 0),
                                         centre + Eigen::Vector3d(h, h, 0),
                                         centre + Eigen::Vector3d(h, -h, 0),
                                         centre + Eigen::Vector3d(-h, -h, 0)};
    }
  }
  return layout;
}

// Two perpendicular grids: GridLayout(rows, cols) in the z = 0 plane, plus the same grid (ids
// from 100) turned into the floor plane y = rows · pitch, reaching towards the camera (−z).
BoardLayout TwoPlaneLayout(int rows, int cols, double size, double spacing) {
  BoardLayout layout = GridLayout(rows, cols, size, spacing);
  const double floor_y = rows * (size + spacing);
  for (const auto& [id, corners] : GridLayout(rows, cols, size, spacing, 100)) {
    std::array<Eigen::Vector3d, 4> floor;
    for (int k = 0; k < 4; ++k) {
      floor[k] = Eigen::Vector3d(corners[k].x(), floor_y, -corners[k].y());
    }
    layout[id] = floor;
  }
  return layout;
}

Eigen::Matrix3d TestK() {
  Eigen::Matrix3d K;
  K << 800, 0, 639.5, 0, 790, 359.5, 0, 0, 1;
  return K;
}

// A camera `distance` m from `target`, looking at it from a direction within `max_tilt_deg` of
// the board normal (from the −z side), with a random roll.
Eigen::Matrix4d RandomCamFromWorld(const Eigen::Vector3d& target, double distance,
                                   double max_tilt_deg, std::mt19937* rng) {
  std::uniform_real_distribution<double> uniform(0.0, 1.0);
  const double tilt = max_tilt_deg * kPi / 180 * std::sqrt(uniform(*rng));
  const double azimuth = 2 * kPi * uniform(*rng);
  const Eigen::Vector3d from_target(std::sin(tilt) * std::cos(azimuth),
                                    std::sin(tilt) * std::sin(azimuth), -std::cos(tilt));
  const Eigen::Vector3d centre = target + distance * from_target;
  const Eigen::Vector3d z = (target - centre).normalized();
  const double roll = (uniform(*rng) - 0.5) * kPi / 2;
  Eigen::Vector3d x = Eigen::Vector3d::UnitX() - z * z.x();
  x = Eigen::AngleAxisd(roll, z) * x.normalized();
  const Eigen::Vector3d y = z.cross(x);
  Eigen::Matrix3d world_from_cam_R;
  world_from_cam_R << x, y, z;
  Eigen::Matrix4d cam_from_world = Eigen::Matrix4d::Identity();
  cam_from_world.topLeftCorner<3, 3>() = world_from_cam_R.transpose();
  cam_from_world.topRightCorner<3, 1>() = -world_from_cam_R.transpose() * centre;
  return cam_from_world;
}

// Projects every tag with OpenCV's model (distortion in OpenCV's order, may be empty).
std::vector<AprilTagDetection> Project(const BoardLayout& layout, const Eigen::Matrix4d& T,
                                       const Eigen::Matrix3d& K, const Eigen::VectorXd& dist) {
  std::vector<AprilTagDetection> out;
  cv::Matx33d cv_K;
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) cv_K(r, c) = K(r, c);
  }
  std::vector<double> cv_dist(dist.data(), dist.data() + dist.size());
  for (const auto& [id, corners] : layout) {
    std::vector<cv::Point3d> in_cam;
    for (const Eigen::Vector3d& X : corners) {
      const Eigen::Vector3d x = T.topLeftCorner<3, 3>() * X + T.topRightCorner<3, 1>();
      in_cam.emplace_back(x.x(), x.y(), x.z());
    }
    std::vector<cv::Point2d> pixels;
    cv::projectPoints(in_cam, cv::Vec3d(0, 0, 0), cv::Vec3d(0, 0, 0), cv_K, cv_dist, pixels);
    AprilTagDetection d;
    d.id = id;
    d.decision_margin = 100;
    for (int k = 0; k < 4; ++k) d.corners_in_image[k] = Eigen::Vector2d(pixels[k].x, pixels[k].y);
    out.push_back(d);
  }
  return out;
}

double RotationErrorDeg(const Eigen::Matrix4d& a, const Eigen::Matrix4d& b) {
  const Eigen::Matrix3d d = a.topLeftCorner<3, 3>() * b.topLeftCorner<3, 3>().transpose();
  return Eigen::AngleAxisd(d).angle() * 180 / kPi;
}

// Camera centre distance (m): centre = −Rᵀ t.
double CentreError(const Eigen::Matrix4d& a, const Eigen::Matrix4d& b) {
  const Eigen::Vector3d ca = -a.topLeftCorner<3, 3>().transpose() * a.topRightCorner<3, 1>();
  const Eigen::Vector3d cb = -b.topLeftCorner<3, 3>().transpose() * b.topRightCorner<3, 1>();
  return (ca - cb).norm();
}

const Eigen::Vector3d kBoardCentre(0.3, 0.225, 0.0);  // centre of GridLayout(3, 4, 0.12, 0.03)

// Options with the conditioning test (step 8) off, for tests of the other steps in isolation.
BoardPoseOptions WithoutConditioning(BoardPoseOptions options = BoardPoseOptions()) {
  options.max_position_std_m = std::numeric_limits<double>::infinity();
  options.max_rotation_std_deg = std::numeric_limits<double>::infinity();
  return options;
}

TEST(BoardPose, NoiseFreeRecoversThePoseExactly) {
  const Eigen::Matrix3d K = TestK();
  Eigen::VectorXd distortion(5);
  distortion << -0.25, 0.08, 0.001, -0.0005, -0.01;
  // OpenGV's EPnP needs non-coplanar points: it runs on the two-plane board only.
  struct Case {
    BoardLayout layout;
    Eigen::Vector3d target;
    std::vector<AbsolutePoseMethod> methods;
  };
  const std::vector<Case> cases = {
      {GridLayout(3, 4, 0.12, 0.03), kBoardCentre, {AbsolutePoseMethod::kP3PKneip}},
      {TwoPlaneLayout(3, 4, 0.12, 0.03), Eigen::Vector3d(0.3, 0.45, -0.2),
       {AbsolutePoseMethod::kP3PKneip, AbsolutePoseMethod::kEPnP}}};
  std::mt19937 rng(11);
  for (const Case& c : cases) {
    for (int trial = 0; trial < 5; ++trial) {
      SCOPED_TRACE(::testing::Message() << c.layout.size() << " tags, trial " << trial);
      const Eigen::Matrix4d truth = RandomCamFromWorld(c.target, 1.2 + 0.2 * trial, 40, &rng);
      for (const bool distorted : {false, true}) {
        const Eigen::VectorXd dist = distorted ? distortion : Eigen::VectorXd();
        for (const AbsolutePoseMethod method : c.methods) {
          SCOPED_TRACE(::testing::Message() << "distorted " << distorted << ", EPnP "
                                            << (method == AbsolutePoseMethod::kEPnP));
          BoardPoseOptions options;
          options.method = method;
          const BoardPose pose =
              EstimateBoardPose(Project(c.layout, truth, K, dist), c.layout, K, dist, options);
          ASSERT_TRUE(pose.valid) << pose.reason;
          EXPECT_EQ(pose.num_tags, static_cast<int>(c.layout.size()));
          EXPECT_EQ(pose.num_corners, 4 * static_cast<int>(c.layout.size()));
          EXPECT_EQ(pose.tag_ids.size(), c.layout.size());
          EXPECT_LT(pose.rms_reprojection_px, 1e-6);
          EXPECT_LT(CentreError(pose.cam_from_world, truth), 1e-6);
          EXPECT_LT(RotationErrorDeg(pose.cam_from_world, truth), 1e-6);
          EXPECT_TRUE(pose.reason.empty());
        }
      }
    }
  }
}

// Ground truth → 0.3 px Gaussian noise per coordinate on every corner, one tag's corner set
// wrong → solve → compare. Returns the worst camera-centre (m) and rotation (deg) errors.
void NoisyTrials(const BoardLayout& layout, const Eigen::Vector3d& target, double distance,
                 double max_tilt_deg, AbsolutePoseMethod method, uint32_t seed,
                 double* worst_centre, double* worst_rotation) {
  const Eigen::Matrix3d K = TestK();
  std::mt19937 rng(seed);
  std::normal_distribution<double> noise(0.0, 0.3);
  *worst_centre = 0;
  *worst_rotation = 0;
  const int n = static_cast<int>(layout.size());
  for (int trial = 0; trial < 8; ++trial) {
    SCOPED_TRACE(trial);
    const Eigen::Matrix4d truth =
        RandomCamFromWorld(target, distance * (1 + 0.05 * trial), max_tilt_deg, &rng);
    std::vector<AprilTagDetection> detections = Project(layout, truth, K, Eigen::VectorXd());
    for (AprilTagDetection& d : detections) {
      for (Eigen::Vector2d& c : d.corners_in_image) c += Eigen::Vector2d(noise(rng), noise(rng));
    }
    // One tag's corner set is wrong: a plausible quad 25 px away (a mis-decoded neighbour).
    const int outlier = (7 * trial) % n;
    for (Eigen::Vector2d& c : detections[outlier].corners_in_image) c += Eigen::Vector2d(25, -18);
    BoardPoseOptions options;
    options.method = method;
    const BoardPose pose = EstimateBoardPose(detections, layout, K, Eigen::VectorXd(), options);
    ASSERT_TRUE(pose.valid) << pose.reason;
    EXPECT_EQ(pose.num_tags, n - 1);
    EXPECT_EQ(pose.num_corners, 4 * (n - 1));
    EXPECT_EQ(std::count(pose.tag_ids.begin(), pose.tag_ids.end(), detections[outlier].id), 0);
    // The RMS of the per-corner error norm is ≈ 0.3 · √2 = 0.42 px (a little less after fitting
    // 6 dof to 8 (n − 1) coordinates).
    EXPECT_GT(pose.rms_reprojection_px, 0.3);
    EXPECT_LT(pose.rms_reprojection_px, 0.5);
    *worst_centre = std::max(*worst_centre, CentreError(pose.cam_from_world, truth));
    *worst_rotation = std::max(*worst_rotation, RotationErrorDeg(pose.cam_from_world, truth));
  }
}

TEST(BoardPose, NoisyCornersAndOneOutlierTagPlanarBoard) {
  // 5 × 7 tags of 10 cm (0.875 m × 0.625 m) seen from about 1 m, tilted up to 30°.
  double centre = 0, rotation = 0;
  NoisyTrials(GridLayout(5, 7, 0.1, 0.025), Eigen::Vector3d(0.4375, 0.3125, 0), 0.9, 30,
              AbsolutePoseMethod::kP3PKneip, 5, &centre, &rotation);
  EXPECT_LT(centre, 0.002);
  EXPECT_LT(rotation, 0.1);
}

TEST(BoardPose, NoisyCornersAndOneOutlierTagTwoPlaneBoard) {
  for (const AbsolutePoseMethod method :
       {AbsolutePoseMethod::kP3PKneip, AbsolutePoseMethod::kEPnP}) {
    double centre = 0, rotation = 0;
    NoisyTrials(TwoPlaneLayout(3, 4, 0.12, 0.03), Eigen::Vector3d(0.3, 0.45, -0.2), 1.2, 35,
                method, 6, &centre, &rotation);
    EXPECT_LT(centre, 0.002);
    EXPECT_LT(rotation, 0.1);
  }
}

// End to end: the 3 × 4 board drawn into a 1280 × 720 image by warping libapriltag's own tag
// images (apriltag_to_image, 12 px per module) so that each outer black square's corners land
// exactly on the projected layout corners (cv::warpPerspective, OpenCV's pixel convention on
// both sides), then AprilTagDetector → EstimateBoardPose. Errors come only from resampling and
// the detector (edge refinement, ≲ 0.2 px), so the pose is close, not exact.
TEST(BoardPose, RenderedBoardEndToEnd) {
  const BoardLayout layout = GridLayout(3, 4, 0.12, 0.03);
  const Eigen::Matrix3d K = TestK();
  std::mt19937 rng(17);
  apriltag_family_t* family = tag36h11_create();
  const int width = family->width_at_border;
  const int border = (family->total_width - width) / 2;
  const int s = 12;
  AprilTagDetector detector;
  for (int trial = 0; trial < 3; ++trial) {
    SCOPED_TRACE(trial);
    const Eigen::Matrix4d truth = RandomCamFromWorld(kBoardCentre, 1.0 + 0.2 * trial, 30, &rng);
    const std::vector<AprilTagDetection> projected = Project(layout, truth, K, Eigen::VectorXd());
    cv::Mat image(720, 1280, CV_8UC1, cv::Scalar(255));
    for (const AprilTagDetection& p : projected) {
      image_u8_t* tag = apriltag_to_image(family, p.id);
      cv::Mat modules(tag->height, tag->width, CV_8UC1);
      for (int y = 0; y < tag->height; ++y) {
        for (int x = 0; x < tag->width; ++x) {
          modules.at<uint8_t>(y, x) = tag->buf[y * tag->stride + x];
        }
      }
      free(tag->buf);  // image_u8_destroy is not exported by Debian's libapriltag
      free(tag);
      cv::Mat texture;
      cv::resize(modules, texture, cv::Size(), s, s, cv::INTER_NEAREST);
      const float a = border * s - 0.5f, b = (border + width) * s - 0.5f;
      const std::vector<cv::Point2f> from = {{a, b}, {b, b}, {b, a}, {a, a}};
      std::vector<cv::Point2f> to;
      for (const Eigen::Vector2d& c : p.corners_in_image) {
        to.emplace_back(static_cast<float>(c.x()), static_cast<float>(c.y()));
      }
      // Warp only into the tag's bounding box (the whole tag image, white border included).
      const float w = static_cast<float>(texture.cols) - 0.5f;
      std::vector<cv::Point2f> outline = {{-0.5f, -0.5f}, {w, -0.5f}, {w, w}, {-0.5f, w}};
      const cv::Mat H = cv::getPerspectiveTransform(from, to);
      cv::perspectiveTransform(outline, outline, H);
      const cv::Rect box = (cv::boundingRect(outline) + cv::Size(4, 4) - cv::Point(2, 2)) &
                           cv::Rect(0, 0, image.cols, image.rows);
      cv::Mat shift = (cv::Mat_<double>(3, 3) << 1, 0, -box.x, 0, 1, -box.y, 0, 0, 1);
      const cv::Mat H_box = shift * H;
      cv::Mat warped, mask;
      cv::warpPerspective(texture, warped, H_box, box.size(), cv::INTER_LINEAR);
      cv::warpPerspective(cv::Mat(texture.size(), CV_8UC1, cv::Scalar(255)), mask, H_box,
                          box.size(), cv::INTER_NEAREST);
      warped.copyTo(image(box), mask);
    }
    const std::vector<AprilTagDetection> detections = detector.Detect(image);
    ASSERT_EQ(detections.size(), 12u);
    double worst_corner = 0;
    for (const AprilTagDetection& d : detections) {
      for (int k = 0; k < 4; ++k) {
        worst_corner = std::max(
            worst_corner, (d.corners_in_image[k] - projected[d.id].corners_in_image[k]).norm());
      }
    }
    EXPECT_LT(worst_corner, 0.5);

    const BoardPose pose = EstimateBoardPose(detections, layout, K, Eigen::VectorXd());
    ASSERT_TRUE(pose.valid) << pose.reason;
    EXPECT_EQ(pose.num_tags, 12);
    // Measured: RMS ≤ 0.14 px, centre ≤ 1.6 mm, rotation ≤ 0.07°.
    EXPECT_LT(pose.rms_reprojection_px, 0.25);
    EXPECT_LT(CentreError(pose.cam_from_world, truth), 0.003);
    EXPECT_LT(RotationErrorDeg(pose.cam_from_world, truth), 0.15);
  }
  tag36h11_destroy(family);
}

// The planar two-fold ambiguity. The mirror of a pose: the board plane (z = 0 of F^W) rotated
// about the centroid c of its corners, in the camera frame, so that its normal n becomes
// 2 (n·v) v − n with v = c / |c|: both poses image the corners almost alike when the board is
// small in the image (weak perspective).
Eigen::Matrix4d MirrorPose(const Eigen::Matrix4d& cam_from_world, const BoardLayout& layout) {
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  for (const auto& [id, corners] : layout) {
    for (const Eigen::Vector3d& X : corners) centroid += X;
  }
  centroid /= 4.0 * layout.size();
  const Eigen::Matrix3d R = cam_from_world.topLeftCorner<3, 3>();
  const Eigen::Vector3d t = cam_from_world.topRightCorner<3, 1>();
  const Eigen::Vector3d n = R * Eigen::Vector3d::UnitZ();
  const Eigen::Vector3d c = R * centroid + t;
  const Eigen::Vector3d v = c.normalized();
  const Eigen::Matrix3d flip =
      Eigen::Quaterniond::FromTwoVectors(n, 2.0 * n.dot(v) * v - n).toRotationMatrix();
  Eigen::Matrix4d out = Eigen::Matrix4d::Identity();
  out.topLeftCorner<3, 3>() = flip * R;
  out.topRightCorner<3, 1>() = flip * (t - c) + c;
  return out;
}

struct AmbiguitySweep {
  int trials = 0, valid = 0, ambiguous = 0, mirror = 0;
  double worst_valid_rotation_deg = 0;  // over valid estimates
};

// 2 × 3 tags of 8 cm, 1.5–3 m from a 320 × 240 camera (f = 300 px: each tag 8–16 px), within
// 30° of fronto-parallel, 0.5 px corner noise (a small board in a small image, as in
// `vipcap synth`'s default renders): the two planar solutions often fit alike.
AmbiguitySweep RunAmbiguitySweep(const BoardPoseOptions& options, uint32_t seed, int trials) {
  const BoardLayout layout = GridLayout(2, 3, 0.08, 0.02);
  Eigen::Matrix3d K;
  K << 300, 0, 159.5, 0, 300, 119.5, 0, 0, 1;
  std::mt19937 rng(seed);
  std::normal_distribution<double> noise(0.0, 0.5);
  std::uniform_real_distribution<double> distance(1.5, 3.0);
  AmbiguitySweep sweep;
  for (int trial = 0; trial < trials; ++trial) {
    const Eigen::Matrix4d truth =
        RandomCamFromWorld(Eigen::Vector3d(0.15, 0.1, 0), distance(rng), 30, &rng);
    const Eigen::Matrix4d mirror = MirrorPose(truth, layout);
    std::vector<AprilTagDetection> detections = Project(layout, truth, K, Eigen::VectorXd());
    for (AprilTagDetection& d : detections) {
      for (Eigen::Vector2d& c : d.corners_in_image) c += Eigen::Vector2d(noise(rng), noise(rng));
    }
    const BoardPose pose = EstimateBoardPose(detections, layout, K, Eigen::VectorXd(), options);
    ++sweep.trials;
    if (!pose.valid) {
      if (pose.reason.find("ambiguous planar pose") != std::string::npos) ++sweep.ambiguous;
      continue;
    }
    ++sweep.valid;
    const double to_truth = RotationErrorDeg(pose.cam_from_world, truth);
    if (to_truth > RotationErrorDeg(pose.cam_from_world, mirror)) ++sweep.mirror;
    sweep.worst_valid_rotation_deg = std::max(sweep.worst_valid_rotation_deg, to_truth);
  }
  return sweep;
}

TEST(BoardPose, PlanarAmbiguityIsInvalidNeverTheMirror) {
  // Without the test (ratio 1: the better-fitting solution is always taken) the sweep does
  // return mirror poses: the case exhibits the ambiguity.
  // The conditioning test (step 8) is off here: this is step 6 in isolation.
  BoardPoseOptions take_better = WithoutConditioning();
  take_better.ambiguity_rms_ratio = 1.0;
  const AmbiguitySweep before = RunAmbiguitySweep(take_better, 31, 200);
  // With the default ratio: every valid pose is the true one, never the mirror.
  const AmbiguitySweep after = RunAmbiguitySweep(WithoutConditioning(), 31, 200);
  // Both tests (the defaults): the valid poses that step 6 lets through poorly conditioned
  // (up to several degrees off) are rejected by step 8.
  const AmbiguitySweep both = RunAmbiguitySweep(BoardPoseOptions(), 31, 200);
  std::cout << "[measured] ambiguity sweep, ratio 1: " << before.valid << "/" << before.trials
            << " valid, " << before.mirror << " mirror; ratio test only: " << after.valid << "/"
            << after.trials << " valid, " << after.ambiguous << " ambiguous, " << after.mirror
            << " mirror, worst valid rotation " << after.worst_valid_rotation_deg
            << " deg; both tests: " << both.valid << " valid, " << both.ambiguous
            << " ambiguous, worst valid rotation " << both.worst_valid_rotation_deg << " deg\n";
  EXPECT_GT(before.mirror, 0);
  EXPECT_EQ(after.mirror, 0);
  EXPECT_GT(after.ambiguous, 0);
  EXPECT_GT(after.valid, 0);
  EXPECT_EQ(after.valid + after.ambiguous, after.trials);
  EXPECT_EQ(both.mirror, 0);
  EXPECT_LE(both.valid, after.valid);
  EXPECT_LT(both.worst_valid_rotation_deg, 1.0);
}

TEST(BoardPose, WellConditionedPlanarBoardStaysValid) {
  // A well-conditioned board (3 × 4 tags of 12 cm at 1.2 m, 1280 × 720, 0.3 px noise): the
  // mirror fits far worse, the frame stays valid with the true pose.
  const BoardLayout layout = GridLayout(3, 4, 0.12, 0.03);
  const Eigen::Matrix3d K = TestK();
  std::mt19937 rng(41);
  std::normal_distribution<double> noise(0.0, 0.3);
  for (int trial = 0; trial < 5; ++trial) {
    SCOPED_TRACE(trial);
    const Eigen::Matrix4d truth = RandomCamFromWorld(kBoardCentre, 1.2, 35, &rng);
    std::vector<AprilTagDetection> detections = Project(layout, truth, K, Eigen::VectorXd());
    for (AprilTagDetection& d : detections) {
      for (Eigen::Vector2d& c : d.corners_in_image) c += Eigen::Vector2d(noise(rng), noise(rng));
    }
    const BoardPose pose = EstimateBoardPose(detections, layout, K, Eigen::VectorXd());
    ASSERT_TRUE(pose.valid) << pose.reason;
    EXPECT_TRUE(pose.planar);
    EXPECT_LT(RotationErrorDeg(pose.cam_from_world, truth), 0.3);
    // The mirror fits far worse than the noise: ≥ 5× the RMS here.
    if (pose.mirror_angle_deg > 0.5) {
      EXPECT_GT(pose.mirror_rms_px, 5 * pose.rms_reprojection_px);
    }
  }
  // A two-plane board is not planar: no mirror is evaluated.
  const BoardLayout two = TwoPlaneLayout(3, 4, 0.12, 0.03);
  const Eigen::Matrix4d truth = RandomCamFromWorld(Eigen::Vector3d(0.3, 0.45, -0.2), 1.2, 30, &rng);
  const BoardPose pose = EstimateBoardPose(Project(two, truth, K, Eigen::VectorXd()), two, K,
                                           Eigen::VectorXd());
  ASSERT_TRUE(pose.valid) << pose.reason;
  EXPECT_FALSE(pose.planar);
  EXPECT_EQ(pose.mirror_rms_px, -1.0);
}

TEST(BoardPose, IsDeterministic) {
  const BoardLayout layout = GridLayout(2, 3, 0.1, 0.02);
  const Eigen::Matrix3d K = TestK();
  std::mt19937 rng(3);
  std::normal_distribution<double> noise(0.0, 0.5);
  const Eigen::Matrix4d truth = RandomCamFromWorld(Eigen::Vector3d(0.18, 0.12, 0), 1.0, 30, &rng);
  std::vector<AprilTagDetection> detections = Project(layout, truth, K, Eigen::VectorXd());
  for (AprilTagDetection& d : detections) {
    for (Eigen::Vector2d& c : d.corners_in_image) c += Eigen::Vector2d(noise(rng), noise(rng));
  }
  // (2 × 3 tags of 10 cm at 1 m with 0.5 px noise: ~1 cm / 0.6° predicted, so the
  // conditioning test is off to compare poses.)
  const BoardPose a =
      EstimateBoardPose(detections, layout, K, Eigen::VectorXd(), WithoutConditioning());
  const BoardPose b =
      EstimateBoardPose(detections, layout, K, Eigen::VectorXd(), WithoutConditioning());
  ASSERT_TRUE(a.valid) << a.reason;
  EXPECT_EQ(a.cam_from_world, b.cam_from_world);
  EXPECT_EQ(a.rms_reprojection_px, b.rms_reprojection_px);
  EXPECT_EQ(a.covariance, b.covariance);
}

TEST(BoardPose, TooFewTagsIsInvalid) {
  const BoardLayout layout = GridLayout(3, 4, 0.12, 0.03);
  const Eigen::Matrix3d K = TestK();
  std::mt19937 rng(2);
  const Eigen::Matrix4d truth = RandomCamFromWorld(kBoardCentre, 1.2, 20, &rng);
  const std::vector<AprilTagDetection> all = Project(layout, truth, K, Eigen::VectorXd());

  // One tag with min_tags = 2 (default): invalid, not guessed.
  const std::vector<AprilTagDetection> one = {all[5]};
  BoardPose pose = EstimateBoardPose(one, layout, K, Eigen::VectorXd());
  EXPECT_FALSE(pose.valid);
  EXPECT_EQ(pose.cam_from_world, Eigen::Matrix4d::Identity());
  ::vipcap::testing::ExpectContains(pose.reason, {"min_tags"});
  // The same tag with min_tags = 1 is enough (noise-free, P3P).
  // (One 80 px tag: ~5 cm predicted 1σ at the assumed 0.5 px corner noise, so the
  // conditioning test is off.)
  BoardPoseOptions one_tag = WithoutConditioning();
  one_tag.min_tags = 1;
  pose = EstimateBoardPose(one, layout, K, Eigen::VectorXd(), one_tag);
  EXPECT_TRUE(pose.valid) << pose.reason;
  EXPECT_LT(CentreError(pose.cam_from_world, truth), 1e-6);

  // Nothing detected; only unknown ids; a known id detected twice (ambiguous, dropped) plus one.
  EXPECT_FALSE(EstimateBoardPose({}, layout, K, Eigen::VectorXd()).valid);
  std::vector<AprilTagDetection> unknown = all;
  for (AprilTagDetection& d : unknown) d.id += 100;
  EXPECT_FALSE(EstimateBoardPose(unknown, layout, K, Eigen::VectorXd()).valid);
  std::vector<AprilTagDetection> duplicated = {all[0], all[1], all[1]};
  duplicated[2].corners_in_image[0].x() += 40;
  pose = EstimateBoardPose(duplicated, layout, K, Eigen::VectorXd());
  EXPECT_FALSE(pose.valid);
  // Too many corrected bits.
  std::vector<AprilTagDetection> noisy_bits = {all[0], all[1]};
  noisy_bits[1].hamming = 2;
  BoardPoseOptions strict = WithoutConditioning();
  strict.max_hamming = 1;
  EXPECT_FALSE(EstimateBoardPose(noisy_bits, layout, K, Eigen::VectorXd(), strict).valid);
  EXPECT_TRUE(
      EstimateBoardPose(noisy_bits, layout, K, Eigen::VectorXd(), WithoutConditioning()).valid);
}

TEST(BoardPose, InconsistentTagsAreInvalid) {
  // Two tags, each drawn from a different camera pose: no single pose explains both.
  const BoardLayout layout = GridLayout(1, 2, 0.12, 0.03);
  const Eigen::Matrix3d K = TestK();
  std::mt19937 rng(9);
  const Eigen::Vector3d target(0.15, 0.075, 0);
  const std::vector<AprilTagDetection> a =
      Project(layout, RandomCamFromWorld(target, 1.0, 30, &rng), K, Eigen::VectorXd());
  Eigen::Matrix4d other = RandomCamFromWorld(target, 1.0, 30, &rng);
  other.topRightCorner<3, 1>() += Eigen::Vector3d(0.2, 0.1, 0.3);
  const std::vector<AprilTagDetection> b = Project(layout, other, K, Eigen::VectorXd());
  const BoardPose pose = EstimateBoardPose({a[0], b[1]}, layout, K, Eigen::VectorXd());
  EXPECT_FALSE(pose.valid);
  EXPECT_FALSE(pose.reason.empty());
}

TEST(BoardPose, OptionsCheck) {
  std::string problem;
  EXPECT_TRUE(BoardPoseOptions().Check(&problem));
  BoardPoseOptions o;
  o.min_tags = 0;
  EXPECT_FALSE(o.Check(&problem));
  ::vipcap::testing::ExpectContains(problem, {"min_tags"});
  o = BoardPoseOptions();
  o.ransac_threshold_px = 0;
  EXPECT_FALSE(o.Check(&problem));
  ::vipcap::testing::ExpectContains(problem, {"ransac_threshold_px"});
  o = BoardPoseOptions();
  o.ransac_probability = 1.0;
  EXPECT_FALSE(o.Check(&problem));
  o = BoardPoseOptions();
  o.ambiguity_rms_ratio = 0.9;
  EXPECT_FALSE(o.Check(&problem));
  ::vipcap::testing::ExpectContains(problem, {"ambiguity_rms_ratio"});
  o = BoardPoseOptions();
  o.ambiguity_same_pose_deg = -1;
  EXPECT_FALSE(o.Check(&problem));
  o = BoardPoseOptions();
  o.coplanar_tolerance = -1;
  EXPECT_FALSE(o.Check(&problem));
  o = BoardPoseOptions();
  o.corner_sigma_px = 0;
  EXPECT_FALSE(o.Check(&problem));
  ::vipcap::testing::ExpectContains(problem, {"corner_sigma_px"});
  o = BoardPoseOptions();
  o.max_position_std_m = 0;
  EXPECT_FALSE(o.Check(&problem));
  ::vipcap::testing::ExpectContains(problem, {"max_position_std_m"});
  o = BoardPoseOptions();
  o.max_rotation_std_deg = -1;
  EXPECT_FALSE(o.Check(&problem));
  ::vipcap::testing::ExpectContains(problem, {"max_rotation_std_deg"});
  EXPECT_TRUE(WithoutConditioning().Check(&problem));
  o = BoardPoseOptions();
  o.huber_px = -1;
  EXPECT_FALSE(o.Check(&problem));
  EXPECT_THROW(EstimateBoardPose({}, {}, TestK(), Eigen::VectorXd(), o), Error);
  Eigen::VectorXd three(3);
  three.setZero();
  EXPECT_THROW(EstimateBoardPose({}, {}, TestK(), three), Error);
}

// Rotation error as a camera-frame rotation vector: R_est = Exp(ω) R_true (rad).
Eigen::Vector3d RotationVectorError(const Eigen::Matrix4d& estimate, const Eigen::Matrix4d& truth) {
  const Eigen::AngleAxisd d(estimate.topLeftCorner<3, 3>() *
                            truth.topLeftCorner<3, 3>().transpose());
  return d.angle() * d.axis();
}

Eigen::Vector3d Centre(const Eigen::Matrix4d& cam_from_world) {
  return -cam_from_world.topLeftCorner<3, 3>().transpose() * cam_from_world.topRightCorner<3, 1>();
}

// √ of the largest eigenvalue of a 3 × 3 covariance block: the 1σ along the worst axis.
double WorstAxisStd(const Eigen::Matrix3d& covariance) {
  return std::sqrt(
      Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(covariance).eigenvalues().maxCoeff());
}

// Ground truth → seeded Gaussian corner noise σ → solve, many times at one pose: the
// predicted covariance (step 8) against the empirical scatter of the errors.
TEST(BoardPose, PredictedStdMatchesEmpiricalScatter) {
  struct Case {
    BoardLayout layout;
    Eigen::Vector3d target;
    double distance, sigma_px;
  };
  const std::vector<Case> cases = {
      {GridLayout(3, 4, 0.12, 0.03), kBoardCentre, 1.2, 0.5},         // flat board
      {GridLayout(5, 7, 0.1, 0.025), Eigen::Vector3d(0.4375, 0.3125, 0), 1.0, 0.3},
      {TwoPlaneLayout(3, 4, 0.12, 0.03), Eigen::Vector3d(0.3, 0.45, -0.2), 1.4, 0.5}};
  const Eigen::Matrix3d K = TestK();
  std::mt19937 rng(51);
  for (size_t k = 0; k < cases.size(); ++k) {
    SCOPED_TRACE(k);
    const Case& c = cases[k];
    const Eigen::Matrix4d truth = RandomCamFromWorld(c.target, c.distance, 30, &rng);
    const std::vector<AprilTagDetection> clean = Project(c.layout, truth, K, Eigen::VectorXd());
    BoardPoseOptions options;
    options.corner_sigma_px = c.sigma_px;  // the true noise: the prediction's assumption
    std::normal_distribution<double> noise(0.0, c.sigma_px);
    const int trials = 300;
    Eigen::Matrix<double, 6, 6> scatter = Eigen::Matrix<double, 6, 6>::Zero();
    Eigen::Matrix<double, 6, 6> predicted = Eigen::Matrix<double, 6, 6>::Zero();
    double mahalanobis = 0;
    for (int trial = 0; trial < trials; ++trial) {
      std::vector<AprilTagDetection> detections = clean;
      for (AprilTagDetection& d : detections) {
        for (Eigen::Vector2d& x : d.corners_in_image) x += Eigen::Vector2d(noise(rng), noise(rng));
      }
      const BoardPose pose = EstimateBoardPose(detections, c.layout, K, Eigen::VectorXd(), options);
      ASSERT_TRUE(pose.valid) << pose.reason;  // well conditioned: passes the defaults
      Eigen::Matrix<double, 6, 1> e;
      e << RotationVectorError(pose.cam_from_world, truth),
          Centre(pose.cam_from_world) - Centre(truth);
      scatter += e * e.transpose();
      predicted += pose.covariance;
      mahalanobis += e.dot(pose.covariance.ldlt().solve(e));
    }
    scatter /= trials;
    predicted /= trials;
    mahalanobis /= trials;
    const double centre_ratio = WorstAxisStd(predicted.bottomRightCorner<3, 3>()) /
                                WorstAxisStd(scatter.bottomRightCorner<3, 3>());
    const double rotation_ratio = WorstAxisStd(predicted.topLeftCorner<3, 3>()) /
                                  WorstAxisStd(scatter.topLeftCorner<3, 3>());
    std::cout << "[measured] case " << k << ": predicted centre "
              << 1000 * WorstAxisStd(predicted.bottomRightCorner<3, 3>()) << " mm, empirical "
              << 1000 * WorstAxisStd(scatter.bottomRightCorner<3, 3>()) << " mm; rotation "
              << WorstAxisStd(predicted.topLeftCorner<3, 3>()) * 180 / kPi << " deg vs "
              << WorstAxisStd(scatter.topLeftCorner<3, 3>()) * 180 / kPi
              << " deg; mean Mahalanobis² " << mahalanobis << " (6 expected)\n";
    EXPECT_GT(centre_ratio, 1 / 1.5);
    EXPECT_LT(centre_ratio, 1.5);
    EXPECT_GT(rotation_ratio, 1 / 1.5);
    EXPECT_LT(rotation_ratio, 1.5);
    // The whole 6 × 6 shape, not only the worst axes: E[eᵀ Σ⁻¹ e] = 6 for a right Σ.
    EXPECT_GT(mahalanobis, 6 / 1.5 / 1.5);
    EXPECT_LT(mahalanobis, 6 * 1.5 * 1.5);
  }
}

TEST(BoardPose, TinyFarBoardIsPoorlyConditioned) {
  // 2 × 3 tags of 8 cm (28 × 18 cm): at 4 m each tag is 16 px wide in the f = 800 px camera.
  // Noise-free corners: the RMS and ambiguity tests pass, only the conditioning (at the
  // assumed 0.5 px corner noise) says the pose is centimetres uncertain.
  const BoardLayout layout = GridLayout(2, 3, 0.08, 0.02);
  const Eigen::Vector3d target(0.15, 0.1, 0);
  const Eigen::Matrix3d K = TestK();
  std::mt19937 rng(61);
  const Eigen::Matrix4d far = RandomCamFromWorld(target, 4.0, 20, &rng);
  const std::vector<AprilTagDetection> detections = Project(layout, far, K, Eigen::VectorXd());
  const BoardPose pose = EstimateBoardPose(detections, layout, K, Eigen::VectorXd());
  EXPECT_FALSE(pose.valid);
  EXPECT_EQ(pose.cam_from_world, Eigen::Matrix4d::Identity());
  ::vipcap::testing::ExpectContains(pose.reason,
                                    {"poorly conditioned", "camera centre", "max_position_std_m"});
  EXPECT_GT(pose.position_std_m, BoardPoseOptions().max_position_std_m);
  EXPECT_EQ(pose.noise_sigma_px, 0.5);  // the floor: noise-free residuals
  // The same frame without the test: valid, exact (noise-free), the same std reported.
  const BoardPose unchecked =
      EstimateBoardPose(detections, layout, K, Eigen::VectorXd(), WithoutConditioning());
  ASSERT_TRUE(unchecked.valid) << unchecked.reason;
  EXPECT_LT(CentreError(unchecked.cam_from_world, far), 1e-6);
  EXPECT_EQ(unchecked.position_std_m, pose.position_std_m);
  // The std scales with the assumed noise (first order: linearly).
  BoardPoseOptions half = WithoutConditioning();
  half.corner_sigma_px = 0.25;
  EXPECT_NEAR(EstimateBoardPose(detections, layout, K, Eigen::VectorXd(), half).position_std_m,
              0.5 * pose.position_std_m, 1e-9);
  // The same board at 0.6 m (107 px tags) is well conditioned at the defaults.
  const Eigen::Matrix4d near = RandomCamFromWorld(target, 0.6, 20, &rng);
  const BoardPose close =
      EstimateBoardPose(Project(layout, near, K, Eigen::VectorXd()), layout, K, Eigen::VectorXd());
  EXPECT_TRUE(close.valid) << close.reason;
  EXPECT_LT(close.position_std_m, pose.position_std_m / 4);
  EXPECT_GT(close.position_std_m, 0.0);
}

// ---- The reprojection functor ----

TEST(BoardCornerReprojectionError, HandComputedValues) {
  Eigen::Matrix3d K;
  K << 500, 2, 320, 0, 400, 240, 0, 0, 1;
  // Identity rotation: x_in_cam = (0.3, 0.4, 0) + (0.1, −0.2, 2) = (0.4, 0.2, 2), so
  // (x/z, y/z) = (0.2, 0.1), u = 500·0.2 + 2·0.1 + 320 = 420.2, v = 400·0.1 + 240 = 280.
  const double q_identity[4] = {0, 0, 0, 1};  // Eigen order (x, y, z, w)
  const double t1[3] = {0.1, -0.2, 2.0};
  double r[2];
  BoardCornerReprojectionError f1(Eigen::Vector2d(420, 281), Eigen::Vector3d(0.3, 0.4, 0), K);
  ASSERT_TRUE(f1(q_identity, t1, r));
  EXPECT_NEAR(r[0], 0.2, 1e-12);
  EXPECT_NEAR(r[1], -1.0, 1e-12);
  // 90° about z maps (0.3, 0, 0) to (0, 0.3, 0); with t = (0, 0, 1.5): (x/z, y/z) = (0, 0.2),
  // u = 2·0.2 + 320 = 320.4, v = 400·0.2 + 240 = 320.
  const double s = std::sqrt(0.5);
  const double q_z90[4] = {0, 0, s, s};
  const double t2[3] = {0, 0, 1.5};
  BoardCornerReprojectionError f2(Eigen::Vector2d(320, 320), Eigen::Vector3d(0.3, 0, 0), K);
  ASSERT_TRUE(f2(q_z90, t2, r));
  EXPECT_NEAR(r[0], 0.4, 1e-12);
  EXPECT_NEAR(r[1], 0.0, 1e-12);
  // Behind the camera: zero residual, no failure.
  const double t3[3] = {0, 0, -5};
  ASSERT_TRUE(f2(q_z90, t3, r));
  EXPECT_EQ(r[0], 0.0);
  EXPECT_EQ(r[1], 0.0);
}

TEST(BoardCornerReprojectionError, JacobianMatchesFiniteDifferences) {
  Eigen::Matrix3d K;
  K << 700, 1.5, 330, 0, 690, 250, 0, 0, 1;
  std::mt19937 rng(21);
  std::uniform_real_distribution<double> uniform(-1.0, 1.0);
  ceres::EigenQuaternionManifold quaternion_manifold;
  const std::vector<const ceres::Manifold*> manifolds = {&quaternion_manifold, nullptr};
  for (int trial = 0; trial < 12; ++trial) {
    SCOPED_TRACE(trial);
    // Rotations: random, and near π for a third of the trials.
    Eigen::Quaterniond q;
    if (trial % 3 == 0) {
      q = Eigen::AngleAxisd(kPi - 1e-3 * (trial + 1), ::vipcap::testing::RandomUnitVector(&rng));
    } else {
      q = ::vipcap::testing::RandomQuaternion(&rng);
    }
    const Eigen::Vector3d X(uniform(rng), uniform(rng), uniform(rng));
    // Choose t so the corner sits 2–3 m in front of the camera, off-axis.
    const Eigen::Vector3d t =
        Eigen::Vector3d(0.3 * uniform(rng), 0.3 * uniform(rng), 2.5 + 0.5 * uniform(rng)) - q * X;
    const Eigen::Vector2d observed(300 + 50 * uniform(rng), 260 + 50 * uniform(rng));
    std::unique_ptr<ceres::CostFunction> cost(BoardCornerReprojectionError::Create(observed, X, K));
    ceres::NumericDiffOptions numeric;
    ceres::GradientChecker checker(cost.get(), &manifolds, numeric);
    ceres::GradientChecker::ProbeResults results;
    const double* parameters[2] = {q.coeffs().data(), t.data()};
    EXPECT_TRUE(checker.Probe(parameters, 1e-6, &results)) << results.error_log;
    EXPECT_LT(results.maximum_relative_error, 1e-6);
  }
}

}  // namespace
}  // namespace vipcap
