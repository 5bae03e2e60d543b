#include "vision/apriltag_detector.h"
#include "vision/apriltag_family.h"

#include <apriltag/apriltag.h>

#include <algorithm>
#include <cmath>
#include <tuple>

#include "core/error.h"

namespace vipcap {
namespace {

// libapriltag's pixel centres are at (0.5, 0.5); OpenCV's at (0, 0). See the header.
constexpr double kApriltagToOpenCvPx = -0.5;


}  // namespace

bool AprilTagDetectorOptions::Check(std::string* problem) const {
  auto fail = [problem](const std::string& what) {
    if (problem != nullptr) *problem = what;
    return false;
  };
  const auto& known = KnownAprilTagFamilies();
  if (std::find(known.begin(), known.end(), family) == known.end()) {
    return fail(StrCat("unknown family '", family, "'"));
  }
  if (!(std::isfinite(decimate) && (decimate >= 1.0 || decimate == 0.0))) {
    return fail(StrCat("decimate ", decimate, ": must be ≥ 1, or 0 for auto"));
  }
  if (!(std::isfinite(sigma) && sigma >= 0.0)) return fail(StrCat("sigma ", sigma, " < 0"));
  if (!(std::isfinite(decode_sharpening) && decode_sharpening >= 0.0)) {
    return fail(StrCat("decode_sharpening ", decode_sharpening, " < 0"));
  }
  if (max_hamming < 0 || max_hamming > 2) {
    return fail(StrCat("max_hamming ", max_hamming, " not in 0–2"));
  }
  if (threads < 1) return fail(StrCat("threads ", threads, " < 1"));
  return true;
}

struct AprilTagDetector::Impl {
  AprilTagDetectorOptions options;
  AprilTagFamilyPtr family;  // outlives the detector (destroyed after ~Impl's body)
  apriltag_detector_t* detector = nullptr;

  ~Impl() {
    if (detector != nullptr) apriltag_detector_destroy(detector);
  }
};

double AprilTagDetectorOptions::DecimateFor(int width, int height) const {
  if (decimate >= 1.0) return decimate;
  return std::min(width, height) > 0 && std::min(width, height) < 480 ? 1.0 : 2.0;
}

AprilTagDetector::AprilTagDetector(const AprilTagDetectorOptions& options)
    : impl_(std::make_unique<Impl>()) {
  std::string problem;
  VIPCAP_CHECK(options.Check(&problem), "AprilTagDetectorOptions: ", problem);
  impl_->options = options;
  impl_->family = MakeAprilTagFamily(options.family);
  impl_->detector = apriltag_detector_create();
  VIPCAP_CHECK(impl_->detector != nullptr, "libapriltag could not create a detector");
  apriltag_detector_add_family_bits(impl_->detector, impl_->family.get(), options.max_hamming);
  impl_->detector->quad_decimate = static_cast<float>(options.DecimateFor(0, 0));
  impl_->detector->quad_sigma = static_cast<float>(options.sigma);
  impl_->detector->refine_edges = options.refine;
  impl_->detector->decode_sharpening = options.decode_sharpening;
  impl_->detector->nthreads = options.threads;
}

AprilTagDetector::~AprilTagDetector() = default;
AprilTagDetector::AprilTagDetector(AprilTagDetector&&) noexcept = default;
AprilTagDetector& AprilTagDetector::operator=(AprilTagDetector&&) noexcept = default;

const AprilTagDetectorOptions& AprilTagDetector::options() const { return impl_->options; }

std::vector<AprilTagDetection> AprilTagDetector::Detect(const cv::Mat& gray) {
  VIPCAP_CHECK(impl_ != nullptr, "use of a moved-from AprilTagDetector");
  if (gray.empty()) return {};
  VIPCAP_CHECK(gray.type() == CV_8UC1, "AprilTagDetector::Detect needs CV_8UC1, got type ",
               gray.type());
  VIPCAP_CHECK(gray.dims == 2, "AprilTagDetector::Detect needs a 2D image");
  // libapriltag only reads the buffer; image_u8_t has no const variant.
  image_u8_t image = {gray.cols, gray.rows, static_cast<int32_t>(gray.step[0]),
                      const_cast<uint8_t*>(gray.ptr<uint8_t>(0))};
  impl_->detector->quad_decimate = static_cast<float>(impl_->options.DecimateFor(gray.cols, gray.rows));
  zarray_t* raw = apriltag_detector_detect(impl_->detector, &image);
  VIPCAP_CHECK(raw != nullptr, "libapriltag detection failed");
  std::vector<AprilTagDetection> out;
  out.reserve(static_cast<size_t>(zarray_size(raw)));
  for (int i = 0; i < zarray_size(raw); ++i) {
    apriltag_detection_t* det = nullptr;
    zarray_get(raw, i, &det);
    AprilTagDetection d;
    d.id = det->id;
    d.hamming = det->hamming;
    d.decision_margin = det->decision_margin;
    for (int k = 0; k < 4; ++k) {
      d.corners_in_image[k] = Eigen::Vector2d(det->p[k][0] + kApriltagToOpenCvPx,
                                              det->p[k][1] + kApriltagToOpenCvPx);
    }
    d.center_in_image =
        Eigen::Vector2d(det->c[0] + kApriltagToOpenCvPx, det->c[1] + kApriltagToOpenCvPx);
    out.push_back(d);
  }
  apriltag_detections_destroy(raw);
  std::sort(out.begin(), out.end(), [](const AprilTagDetection& a, const AprilTagDetection& b) {
    return std::make_tuple(a.id, a.corners_in_image[0].x(), a.corners_in_image[0].y()) <
           std::make_tuple(b.id, b.corners_in_image[0].x(), b.corners_in_image[0].y());
  });
  return out;
}

std::vector<AprilTagDetection> AprilTagDetector::Detect(const GrayImage& gray) {
  if (gray.empty()) return {};
  VIPCAP_CHECK(gray.pixels.size() == static_cast<size_t>(gray.width) * gray.height,
               "GrayImage of ", gray.width, "x", gray.height, " holds ", gray.pixels.size(),
               " pixels");
  // A read-only view: Detect(cv::Mat) never writes to the buffer.
  const cv::Mat view(gray.height, gray.width, CV_8UC1, const_cast<uint8_t*>(gray.pixels.data()));
  return Detect(view);
}

}  // namespace vipcap
