#include "vision/apriltag_detector.h"
#include "vision/apriltag_family.h"

#include <apriltag/apriltag.h>
#include <apriltag/tag36h11.h>

#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <limits>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <string>
#include <vector>

#include "test_util.h"

namespace vipcap {
namespace {

// The reference detections of libapriltag's own test suite (test/test_detection.c): one line
// per tag, "id, (x y), (x y), (x y), (x y)", raw libapriltag coordinates (pixel centres at
// +0.5), produced with the default detector (tag36h11, decimate 2, sigma 0, refine on).
struct ExpectedTag {
  int id = 0;
  std::array<Eigen::Vector2d, 4> corners_raw;
};

std::vector<ExpectedTag> ReadExpected(const std::string& path) {
  std::ifstream in(path);
  EXPECT_TRUE(in.good()) << path;
  std::vector<ExpectedTag> out;
  std::string line;
  while (std::getline(in, line)) {
    if (line.empty()) continue;
    ExpectedTag t;
    double v[8];
    const int n = std::sscanf(line.c_str(), "%d, (%lf %lf), (%lf %lf), (%lf %lf), (%lf %lf)", &t.id,
                              &v[0], &v[1], &v[2], &v[3], &v[4], &v[5], &v[6], &v[7]);
    EXPECT_EQ(n, 9) << path << ": " << line;
    for (int k = 0; k < 4; ++k) t.corners_raw[k] = Eigen::Vector2d(v[2 * k], v[2 * k + 1]);
    out.push_back(t);
  }
  return out;
}

double MaxCornerDistance(const AprilTagDetection& d, const std::array<Eigen::Vector2d, 4>& c) {
  double worst = 0;
  for (int k = 0; k < 4; ++k) worst = std::max(worst, (d.corners_in_image[k] - c[k]).norm());
  return worst;
}

// The reference files were written by a newer libapriltag than Debian 12's 3.3.0, whose quad
// fitting differs: with 3.3.0 (OpenCV's JPEG decoder; libapriltag's pjpeg moves corners by only
// ~0.01 px) 34 of the 47 reference tags are found (the rest are tiny, oblique cube faces), the
// mean corner difference is 0.40 px, 132 of 136 corners differ by < 1 px, the worst by 1.9 px
// (15 px tags). So the test asserts what holds across these versions: every tag we detect is a
// reference tag with the same id (corners within 2.5 px, after converting the reference to
// OpenCV's convention by −0.5 px), ≥ 90 % of corners are sub-pixel, the mean is < 0.5 px, and
// ≥ 70 % of the reference tags are found.
TEST(AprilTagDetector, RealPhotosMatchLibapriltagReferenceDetections) {
  VIPCAP_REQUIRE_SHARED_DATA("apriltag-photos");
  const std::vector<std::string> stems = {"33369213973_9d9bb4cc96_c", "34085369442_304b6bafd9_c",
                                          "34139872896_defdb2f8d9_c"};
  AprilTagDetector detector;  // defaults = the reference's settings
  int found = 0, total = 0;
  double sum_error = 0;
  int corners = 0, subpixel = 0;
  for (const std::string& stem : stems) {
    SCOPED_TRACE(stem);
    const cv::Mat gray = cv::imread(shared_data + "/" + stem + ".jpg", cv::IMREAD_GRAYSCALE);
    ASSERT_FALSE(gray.empty());
    const std::vector<ExpectedTag> expected = ReadExpected(shared_data + "/" + stem + ".txt");
    ASSERT_FALSE(expected.empty());
    total += static_cast<int>(expected.size());
    const std::vector<AprilTagDetection> detections = detector.Detect(gray);
    EXPECT_LE(detections.size(), expected.size());
    std::vector<bool> used(expected.size(), false);
    for (const AprilTagDetection& d : detections) {
      EXPECT_GE(d.hamming, 0);
      EXPECT_LE(d.hamming, 2);
      EXPECT_GT(d.decision_margin, 0.0);
      int best = -1;
      double best_distance = std::numeric_limits<double>::infinity();
      for (size_t i = 0; i < expected.size(); ++i) {
        if (used[i] || expected[i].id != d.id) continue;
        // Our corners are in OpenCV's convention: the reference's raw corners minus 0.5 px.
        std::array<Eigen::Vector2d, 4> want;
        for (int k = 0; k < 4; ++k) {
          want[k] = expected[i].corners_raw[k] - Eigen::Vector2d(0.5, 0.5);
        }
        const double distance = MaxCornerDistance(d, want);
        if (distance < best_distance) {
          best_distance = distance;
          best = static_cast<int>(i);
        }
      }
      ASSERT_GE(best, 0) << "detected id " << d.id << " is not in the reference";
      EXPECT_LT(best_distance, 2.5) << "tag " << d.id << " at "
                                    << d.corners_in_image[0].transpose();
      used[best] = true;
      ++found;
      for (int k = 0; k < 4; ++k) {
        const double error = (d.corners_in_image[k] + Eigen::Vector2d(0.5, 0.5) -
                              expected[best].corners_raw[k]).norm();
        sum_error += error;
        if (error < 1.0) ++subpixel;
        ++corners;
      }
      // The centre lies well inside the quad.
      Eigen::Vector2d mean = Eigen::Vector2d::Zero();
      for (const auto& c : d.corners_in_image) mean += c / 4.0;
      EXPECT_LT((d.center_in_image - mean).norm(),
                0.5 * (d.corners_in_image[0] - d.corners_in_image[2]).norm());
    }
  }
  EXPECT_GE(found, (7 * total) / 10) << found << " of " << total << " reference tags found";
  ASSERT_GT(corners, 0);
  EXPECT_LT(sum_error / corners, 0.5) << "mean corner error (px)";
  EXPECT_GE(subpixel, (9 * corners) / 10) << subpixel << " of " << corners << " corners < 1 px";
}

// A synthetic tag with exactly known geometry: libapriltag's own apriltag_to_image (one pixel
// per module) scaled up by `s` with nearest-neighbour, so module (mx, my) covers pixels
// [mx·s, (mx+1)·s) × [my·s, (my+1)·s) (plus a white margin). In OpenCV's convention (pixel
// centres at integers) a pixel-index edge e lies at e − 0.5, so the outer black square's corners
// are at (a − 0.5, b − 0.5) with a = offset + border·s, b = a + width_at_border·s.
//
// Measured with Debian's libapriltag 3.3.0: at full resolution without edge refinement
// (decimate 1, refine off) the shifted corners are exact to < 0.01 px, sharp or blurred — the
// 0.5 px convention offset and nothing else; unshifted they would be 0.5 px off in x and y.
// With edge refinement (the default) libapriltag's refinement itself moves corners by up to
// ~0.16 px on these synthetic edges (and decimate 2 without refinement quantises to ±0.5 px).
cv::Mat SyntheticTagImage(int id, int s, int margin, double blur_sigma, double* a, double* b) {
  apriltag_family_t* family = tag36h11_create();
  image_u8_t* tag = apriltag_to_image(family, id);
  const int width = family->width_at_border;
  const int border = (family->total_width - width) / 2;
  cv::Mat modules(tag->height, tag->width, CV_8UC1);
  for (int y = 0; y < tag->height; ++y) {
    for (int x = 0; x < tag->width; ++x) modules.at<uint8_t>(y, x) = tag->buf[y * tag->stride + x];
  }
  // image_u8_destroy is not exported by Debian's libapriltag; image_u8_create callocs both.
  free(tag->buf);
  free(tag);
  tag36h11_destroy(family);
  cv::Mat scaled;
  cv::resize(modules, scaled, cv::Size(), s, s, cv::INTER_NEAREST);
  cv::Mat gray(scaled.rows + 2 * margin, scaled.cols + 2 * margin, CV_8UC1, cv::Scalar(255));
  scaled.copyTo(gray(cv::Rect(margin, margin, scaled.cols, scaled.rows)));
  if (blur_sigma > 0) cv::GaussianBlur(gray, gray, cv::Size(0, 0), blur_sigma);
  *a = margin + border * s - 0.5;
  *b = margin + (border + width) * s - 0.5;
  return gray;
}

void ExpectCornersNear(const AprilTagDetection& d, double a, double b, double tolerance) {
  // libapriltag's order: bottom-left, bottom-right, top-right, top-left (y down).
  const std::array<Eigen::Vector2d, 4> want = {Eigen::Vector2d(a, b), Eigen::Vector2d(b, b),
                                               Eigen::Vector2d(b, a), Eigen::Vector2d(a, a)};
  for (int k = 0; k < 4; ++k) {
    EXPECT_LT((d.corners_in_image[k] - want[k]).lpNorm<Eigen::Infinity>(), tolerance)
        << "corner " << k << ": " << d.corners_in_image[k].transpose() << " vs "
        << want[k].transpose();
  }
}

TEST(AprilTagDetector, CornersAreInOpenCvPixelConvention) {
  AprilTagDetectorOptions exact;
  exact.decimate = 1.0;
  exact.refine = false;
  AprilTagDetector exact_detector(exact);
  AprilTagDetector default_detector;
  for (const int s : {6, 12, 13}) {
    for (const double blur : {0.0, 1.0}) {
      SCOPED_TRACE(::testing::Message() << "module " << s << " px, blur " << blur);
      double a = 0, b = 0;
      const cv::Mat gray = SyntheticTagImage(7, s, 37, blur, &a, &b);
      std::vector<AprilTagDetection> detections = exact_detector.Detect(gray);
      ASSERT_EQ(detections.size(), 1u);
      EXPECT_EQ(detections[0].id, 7);
      EXPECT_EQ(detections[0].hamming, 0);
      ExpectCornersNear(detections[0], a, b, 0.05);
      EXPECT_LT((detections[0].center_in_image - Eigen::Vector2d(0.5 * (a + b), 0.5 * (a + b)))
                    .lpNorm<Eigen::Infinity>(),
                0.05);
      // Defaults on this small image: decimate 1 (auto) with edge refinement, which moves
      // corners on perfectly sharp edges by up to ~0.21 px.
      EXPECT_EQ(default_detector.options().DecimateFor(gray.cols, gray.rows), 1.0);
      detections = default_detector.Detect(gray);
      ASSERT_EQ(detections.size(), 1u);
      EXPECT_EQ(detections[0].id, 7);
      ExpectCornersNear(detections[0], a, b, 0.25);
    }
  }
}

TEST(AprilTagDetectorOptions, AutoDecimateFollowsTheImageSize) {
  AprilTagDetectorOptions o;
  EXPECT_EQ(o.decimate, 0.0);
  EXPECT_TRUE(o.Check());
  EXPECT_EQ(o.DecimateFor(320, 240), 1.0);
  EXPECT_EQ(o.DecimateFor(640, 480), 2.0);
  EXPECT_EQ(o.DecimateFor(1920, 1080), 2.0);
  o.decimate = 3.0;
  EXPECT_EQ(o.DecimateFor(320, 240), 3.0);
  o.decimate = 0.5;
  std::string why;
  EXPECT_FALSE(o.Check(&why));
  EXPECT_NE(why.find("0 for auto"), std::string::npos) << why;
}

TEST(AprilTagDetector, EmptyAndBlankImagesGiveNoDetections) {
  AprilTagDetector detector;
  EXPECT_TRUE(detector.Detect(cv::Mat()).empty());
  EXPECT_TRUE(detector.Detect(cv::Mat(120, 160, CV_8UC1, cv::Scalar(128))).empty());
}

TEST(AprilTagDetector, RejectsWrongImageTypeAndBadOptions) {
  AprilTagDetector detector;
  EXPECT_THROW(detector.Detect(cv::Mat(10, 10, CV_8UC3, cv::Scalar(0, 0, 0))), Error);
  AprilTagDetectorOptions options;
  std::string problem;
  EXPECT_TRUE(options.Check(&problem));
  options.family = "tag37h11";
  EXPECT_FALSE(options.Check(&problem));
  ::vipcap::testing::ExpectContains(problem, {"tag37h11"});
  EXPECT_THROW(AprilTagDetector{options}, Error);
  options = AprilTagDetectorOptions();
  options.decimate = 0.5;
  EXPECT_FALSE(options.Check(&problem));
  options = AprilTagDetectorOptions();
  options.sigma = -1;
  EXPECT_FALSE(options.Check(&problem));
  options = AprilTagDetectorOptions();
  options.max_hamming = 3;
  EXPECT_FALSE(options.Check(&problem));
  for (const std::string& family : KnownAprilTagFamilies()) {
    options = AprilTagDetectorOptions();
    options.family = family;
    EXPECT_TRUE(options.Check(&problem)) << family;
  }
}

}  // namespace
}  // namespace vipcap
