#include "datasets/synth/overlay.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <limits>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

#include "body/lbs.h"
#include "core/error.h"
#include "core/file_util.h"
#include "datasets/formats/openpose.h"
#include "datasets/synth/render.h"  // DistortNormalized

namespace vipcap {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kNearM = 0.05;  // mesh triangles with a vertex nearer than this are dropped (m)
constexpr int kFillShift = 4;    // sub-pixel bits for cv::fillConvexPoly / cv::line

cv::Scalar ToScalar(const std::array<int, 3>& bgr) { return cv::Scalar(bgr[0], bgr[1], bgr[2]); }
// The person's colour mixed with white (t = 0: colour, 1: white).
cv::Scalar Tint(const std::array<int, 3>& bgr, double t) {
  return cv::Scalar(bgr[0] + t * (255 - bgr[0]), bgr[1] + t * (255 - bgr[1]),
                    bgr[2] + t * (255 - bgr[2]));
}

// The Result's camera: K, optional distortion.
struct Camera {
  Eigen::Matrix3d K;
  Eigen::VectorXd distortion;  // empty = pinhole

  // Pixel of a point in the camera frame; false if not in front (z ≤ 1e-9) or non-finite.
  bool Project(const Eigen::Vector3d& x_in_cam, Eigen::Vector2d* pixel) const {
    if (!(x_in_cam.z() > 1e-9) || !x_in_cam.allFinite()) return false;
    Eigen::Vector2d xy = x_in_cam.head<2>() / x_in_cam.z();
    if (distortion.size() > 0) xy = DistortNormalized(distortion, xy);
    const Eigen::Vector3d q = K * Eigen::Vector3d(xy.x(), xy.y(), 1.0);
    *pixel = q.head<2>();
    return pixel->allFinite();
  }
};

Camera MakeCamera(const Result& result, const std::vector<double>& distortion) {
  Camera cam;
  cam.K = result.cam_intrinsics;
  if (!distortion.empty() &&
      std::any_of(distortion.begin(), distortion.end(), [](double d) { return d != 0.0; })) {
    cam.distortion = Eigen::Map<const Eigen::VectorXd>(distortion.data(),
                                                       static_cast<Eigen::Index>(distortion.size()));
  }
  return cam;
}

Eigen::Vector3d ToCam(const Eigen::Matrix4d& cam_from_world, const Eigen::Vector3d& x_in_world) {
  return cam_from_world.topLeftCorner<3, 3>() * x_in_world + cam_from_world.topRightCorner<3, 1>();
}

void CheckResult(const Result& result, const char* who) {
  std::string problem;
  if (!result.Check(&problem)) throw Error(StrCat(who, ": invalid result: ", problem));
}

// Why a person has no residual at a frame (for the plot's strip and the frame's text).
enum class FrameStatus { kOk, kNoCamera, kInvalid, kNoDetection };

FrameStatus StatusOf(const Result& r, int p, int i, double min_confidence) {
  if (!r.campose_valid[p][i]) return FrameStatus::kNoCamera;
  if (!r.frame_valid.empty() && !r.frame_valid[p][i]) return FrameStatus::kInvalid;
  const Pw3dKeypoints& kp = r.poses2d[p][i];
  for (int k = 0; k < kPw3dNumKeypoints; ++k) {
    if (kp(2, k) > min_confidence && KeypointToSmplJoint(KeypointFormat::kCoco18, k) >= 0) {
      return FrameStatus::kOk;
    }
  }
  return FrameStatus::kNoDetection;
}

Eigen::Vector3d JointInWorld(const Result& r, int p, int i, int j) {
  return r.joint_positions[p].row(i).segment<3>(3 * j).transpose();
}

bool HasFiniteBody(const Result& r, int p, int i) {
  return r.joint_positions[p].row(i).allFinite();
}

// One person's reprojection RMS at one frame (NaN if undefined); see the header.
double FrameRms(const Result& r, const Camera& cam, int p, int i, double min_confidence) {
  if (StatusOf(r, p, i, min_confidence) != FrameStatus::kOk) return kNaN;
  const Pw3dKeypoints& kp = r.poses2d[p][i];
  double sum = 0.0;
  int n = 0;
  for (int k = 0; k < kPw3dNumKeypoints; ++k) {
    const int j = KeypointToSmplJoint(KeypointFormat::kCoco18, k);
    if (j < 0 || !(kp(2, k) > min_confidence)) continue;
    Eigen::Vector2d px;
    if (!cam.Project(ToCam(r.cam_poses[i], JointInWorld(r, p, i, j)), &px)) return kNaN;
    sum += (px - kp.col(k).head<2>()).squaredNorm();
    ++n;
  }
  return n > 0 ? std::sqrt(sum / n) : kNaN;
}

std::string FormatNumber(double v, int decimals) {
  char buf[64];
  std::snprintf(buf, sizeof(buf), "%.*f", decimals, v);
  return buf;
}

// Text with a dark outline, readable on any background.
void PutOutlinedText(cv::Mat* image, const std::string& text, cv::Point origin, double scale,
                     const cv::Scalar& color) {
  const int thick = std::max(1, static_cast<int>(std::lround(scale * 1.5)));
  cv::putText(*image, text, origin, cv::FONT_HERSHEY_SIMPLEX, scale, cv::Scalar(0, 0, 0),
              thick + 2, cv::LINE_AA);
  cv::putText(*image, text, origin, cv::FONT_HERSHEY_SIMPLEX, scale, color, thick, cv::LINE_AA);
}

cv::Point ToFixed(const Eigen::Vector2d& px) {
  constexpr double s = 1 << kFillShift;
  return cv::Point(static_cast<int>(std::lround(px.x() * s)),
                   static_cast<int>(std::lround(px.y() * s)));
}

// Pixels far outside the image are not drawn (cv's fixed-point coordinates would overflow).
bool Drawable(const Eigen::Vector2d& px, const cv::Size& size) {
  const double margin = 4.0 * std::max(size.width, size.height);
  return px.x() > -margin && px.y() > -margin && px.x() < size.width + margin &&
         px.y() < size.height + margin;
}

struct ShadedTriangle {
  double depth;  // mean camera z (m)
  std::array<cv::Point, 3> corners;
  cv::Scalar color;
};

// Appends the visible (front-facing, in front of the near plane) triangles of one posed body.
void CollectMeshTriangles(const BodyModel& model, const Result& r, int p, int i,
                          const Camera& cam, const cv::Size& size,
                          const std::array<int, 3>& color_bgr,
                          std::vector<ShadedTriangle>* triangles) {
  Eigen::VectorXd pose = r.poses[p].row(i).transpose();
  if (pose.size() != 3 * model.num_joints()) return;  // a model of another joint count: no mesh
  const Eigen::Vector3d trans = r.trans[p].row(i).transpose();
  if (!pose.allFinite() || !trans.allFinite()) return;
  const int num_betas = std::min<int>(model.num_betas(), static_cast<int>(r.betas.cols()));
  Eigen::VectorXd betas = r.betas.row(p).head(num_betas).transpose();
  const int V = model.num_vertices();
  RowMatrixX3d vertices(V, 3);
  SkinVertices(model, pose.data(), betas.data(), num_betas, trans.data(), vertices.data());
  const Eigen::Matrix4d& T = r.cam_poses[i];
  RowMatrixX3d in_cam = (vertices * T.topLeftCorner<3, 3>().transpose()).rowwise() +
                        T.topRightCorner<3, 1>().transpose();
  std::vector<Eigen::Vector2d> pixels(V);
  std::vector<char> ok(V);
  for (int v = 0; v < V; ++v) {
    const Eigen::Vector3d x = in_cam.row(v).transpose();
    ok[v] = x.z() > kNearM && cam.Project(x, &pixels[v]) && Drawable(pixels[v], size);
  }
  const RowMatrixX3i& faces = model.data().faces;
  constexpr double kAmbient = 0.3;
  for (int f = 0; f < faces.rows(); ++f) {
    const int a = faces(f, 0), b = faces(f, 1), c = faces(f, 2);
    if (!ok[a] || !ok[b] || !ok[c]) continue;
    const Eigen::Vector3d xa = in_cam.row(a).transpose(), xb = in_cam.row(b).transpose(),
                          xc = in_cam.row(c).transpose();
    const Eigen::Vector3d n = (xb - xa).cross(xc - xa);  // outward (faces are CCW from outside)
    const double facing = -n.dot(xa);                    // > 0: front face (camera at origin)
    if (!(facing > 0.0)) continue;
    // Headlight shading: cosine between the normal and the view ray.
    const double cosine = facing / (n.norm() * xa.norm());
    const double shade = kAmbient + (1.0 - kAmbient) * std::clamp(cosine, 0.0, 1.0);
    ShadedTriangle t;
    t.depth = (xa.z() + xb.z() + xc.z()) / 3.0;
    t.corners = {ToFixed(pixels[a]), ToFixed(pixels[b]), ToFixed(pixels[c])};
    // Lighten towards white a little so dark palette colours still show shape.
    const cv::Scalar base = Tint(color_bgr, 0.25);
    t.color = cv::Scalar(base[0] * shade, base[1] * shade, base[2] * shade);
    triangles->push_back(t);
  }
}

// The SMPL bones (joint → parent) of the 24 joints.
void DrawSkeleton(cv::Mat* image, const std::vector<Eigen::Vector2d>& joints,
                  const std::vector<char>& ok, const std::array<int, 3>& color_bgr) {
  const auto& parents = SmplParents();
  const cv::Scalar color = ToScalar(color_bgr);
  const int thickness = std::max(2, image->cols / 320);
  for (int j = 1; j < kSmplNumJoints; ++j) {
    const int q = parents[j];
    if (!ok[j] || !ok[q]) continue;
    cv::line(*image, ToFixed(joints[j]), ToFixed(joints[q]), cv::Scalar(0, 0, 0), thickness + 2,
             cv::LINE_AA, kFillShift);
    cv::line(*image, ToFixed(joints[j]), ToFixed(joints[q]), color, thickness, cv::LINE_AA,
             kFillShift);
  }
  const int radius = std::max(4, image->cols / 160);
  for (int j = 0; j < kSmplNumJoints; ++j) {
    if (!ok[j]) continue;
    cv::circle(*image, ToFixed(joints[j]), (radius + 1) << kFillShift, cv::Scalar(0, 0, 0), -1,
               cv::LINE_AA, kFillShift);
    cv::circle(*image, ToFixed(joints[j]), radius << kFillShift, color, -1, cv::LINE_AA,
               kFillShift);
  }
}

std::string StatusText(FrameStatus s) {
  switch (s) {
    case FrameStatus::kNoCamera: return "no camera";
    case FrameStatus::kInvalid: return "invalid";
    case FrameStatus::kNoDetection: return "no detection";
    case FrameStatus::kOk: break;
  }
  return "";
}

// The persons drawn at one frame and their projected fitted joints.
struct FrameBodies {
  std::vector<char> body;                            // per person: a body is drawn
  std::vector<std::vector<Eigen::Vector2d>> joints;  // [person][joint] pixels
  std::vector<std::vector<char>> joint_ok;           // ... in front of the camera, drawable
};

FrameBodies ProjectBodies(const Result& r, int i, const Camera& cam, const cv::Size& size,
                          double min_confidence) {
  const int P = r.num_persons();
  FrameBodies b;
  b.body.resize(P);
  for (int p = 0; p < P; ++p) {
    const FrameStatus s = StatusOf(r, p, i, min_confidence);
    b.body[p] = s != FrameStatus::kNoCamera && s != FrameStatus::kInvalid && HasFiniteBody(r, p, i);
  }
  b.joints.assign(P, std::vector<Eigen::Vector2d>(kSmplNumJoints));
  b.joint_ok.assign(P, std::vector<char>(kSmplNumJoints, 0));
  for (int p = 0; p < P; ++p) {
    if (!b.body[p]) continue;
    for (int j = 0; j < kSmplNumJoints; ++j) {
      b.joint_ok[p][j] = cam.Project(ToCam(r.cam_poses[i], JointInWorld(r, p, i, j)),
                                     &b.joints[p][j]) &&
                         Drawable(b.joints[p][j], size);
    }
  }
  return b;
}

// 1. Meshes of all persons, depth-sorted together (painter's algorithm, far to near), drawn
// opaque into a layer that is then blended with mesh_alpha where it covers.
void DrawMeshes(cv::Mat* image, const Result& r, int i, const std::vector<const BodyModel*>& models,
                const Camera& cam, const std::vector<char>& body, const OverlayOptions& o) {
  const int P = r.num_persons();
  const cv::Size size = image->size();
  std::vector<ShadedTriangle> triangles;
  for (int p = 0; p < P; ++p) {
    if (body[p] && models[p] != nullptr) {
      CollectMeshTriangles(*models[p], r, p, i, cam, size, OverlayPersonColorBgr(p), &triangles);
    }
  }
  if (!triangles.empty()) {
    std::sort(triangles.begin(), triangles.end(),
              [](const ShadedTriangle& a, const ShadedTriangle& b) { return a.depth > b.depth; });
    cv::Mat layer = image->clone();
    cv::Mat mask(size, CV_8UC1, cv::Scalar(0));
    for (const ShadedTriangle& t : triangles) {
      cv::fillConvexPoly(layer, t.corners.data(), 3, t.color, cv::LINE_8, kFillShift);
      cv::fillConvexPoly(mask, t.corners.data(), 3, cv::Scalar(255), cv::LINE_8, kFillShift);
    }
    cv::Mat blended;
    cv::addWeighted(layer, o.mesh_alpha, *image, 1.0 - o.mesh_alpha, 0.0, blended);
    blended.copyTo(*image, mask);
  }
}

// 2. Residual lines detection → matched fitted joint (under the skeleton).
void DrawResidualLines(cv::Mat* image, const Result& r, int i, const FrameBodies& b,
                       const OverlayOptions& o) {
  const int P = r.num_persons();
  const cv::Size size = image->size();
  const std::vector<char>& body = b.body;
  const auto& joints = b.joints;
  const auto& joint_ok = b.joint_ok;
  for (int p = 0; p < P; ++p) {
    if (!body[p]) continue;
    const Pw3dKeypoints& kp = r.poses2d[p][i];
    for (int k = 0; k < kPw3dNumKeypoints; ++k) {
      const int j = KeypointToSmplJoint(KeypointFormat::kCoco18, k);
      if (j < 0 || !(kp(2, k) > o.min_confidence) || !joint_ok[p][j]) continue;
      const Eigen::Vector2d d = kp.col(k).head<2>();
      if (!Drawable(d, size)) continue;
      cv::line(*image, ToFixed(d), ToFixed(joints[p][j]), Tint(OverlayPersonColorBgr(p), 0.5), 1,
               cv::LINE_AA, kFillShift);
    }
  }
}

// 3. Detections: hollow squares in the tinted colour (keypoints below the threshold thinner).
void DrawDetections(cv::Mat* image, const Result& r, int i, const OverlayOptions& o) {
  const int P = r.num_persons();
  const cv::Size size = image->size();
  const int half = std::max(3, size.width / 213);
  for (int p = 0; p < P; ++p) {
    const Pw3dKeypoints& kp = r.poses2d[p][i];
    const cv::Scalar tint = Tint(OverlayPersonColorBgr(p), 0.55);
    for (int k = 0; k < kPw3dNumKeypoints; ++k) {
      if (!(kp(2, k) > 0.0)) continue;
      const Eigen::Vector2d d = kp.col(k).head<2>();
      if (!d.allFinite() || !Drawable(d, size)) continue;
      const cv::Point c(static_cast<int>(std::lround(d.x())), static_cast<int>(std::lround(d.y())));
      const bool used = kp(2, k) > o.min_confidence;
      cv::rectangle(*image, c - cv::Point(half + 1, half + 1), c + cv::Point(half + 1, half + 1),
                    cv::Scalar(0, 0, 0), used ? 3 : 1, cv::LINE_8);
      cv::rectangle(*image, c - cv::Point(half, half), c + cv::Point(half, half), tint,
                    used ? 2 : 1, cv::LINE_8);
    }
  }
}

// 5. Text: frame number, per person status/RMS at the top left, id at the head.
void DrawFrameText(cv::Mat* image, const Result& r, int i, const Camera& cam, const FrameBodies& b,
                   const OverlayOptions& o) {
  const int P = r.num_persons();
  const cv::Size size = image->size();
  const std::vector<char>& body = b.body;
  const auto& joints = b.joints;
  const auto& joint_ok = b.joint_ok;
  const double scale = std::max(0.45, size.height / 900.0);
  const int line_h = static_cast<int>(std::lround(32 * scale));
  PutOutlinedText(image, StrCat("frame ", i), cv::Point(8, line_h), scale, cv::Scalar(255, 255, 255));
  for (int p = 0; p < P; ++p) {
    const FrameStatus s = StatusOf(r, p, i, o.min_confidence);
    const double rms = FrameRms(r, cam, p, i, o.min_confidence);
    std::string text = StrCat("P", p, "  ");
    if (s != FrameStatus::kOk) {
      text += StatusText(s);
    } else if (std::isfinite(rms)) {
      text += FormatNumber(rms, 1) + " px";
    } else {
      text += "joint behind camera";
    }
    PutOutlinedText(image, text, cv::Point(8, line_h * (p + 2)), scale,
                    ToScalar(OverlayPersonColorBgr(p)));
    if (body[p] && joint_ok[p][kHead]) {
      const Eigen::Vector2d h = joints[p][kHead];
      PutOutlinedText(image, StrCat("P", p),
                      cv::Point(static_cast<int>(h.x()) + 10, static_cast<int>(h.y()) - 10), scale,
                      ToScalar(OverlayPersonColorBgr(p)));
    }
  }
}

// Draws one frame's overlay onto `image` (BGR).
void DrawOverlayFrame(cv::Mat* image, const Result& r, int i,
                      const std::vector<const BodyModel*>& models, const Camera& cam,
                      const OverlayOptions& o) {
  const FrameBodies b = ProjectBodies(r, i, cam, image->size(), o.min_confidence);
  if (o.draw_mesh && o.mesh_alpha > 0.0) DrawMeshes(image, r, i, models, cam, b.body, o);
  if (o.draw_detections) DrawResidualLines(image, r, i, b, o);
  if (o.draw_detections) DrawDetections(image, r, i, o);
  // 4. Skeletons, on top: the fit is what is judged.
  if (o.draw_skeleton) {
    for (int p = 0; p < r.num_persons(); ++p) {
      if (b.body[p]) DrawSkeleton(image, b.joints[p], b.joint_ok[p], OverlayPersonColorBgr(p));
    }
  }
  DrawFrameText(image, r, i, cam, b, o);
}

// "Nice" tick step (1, 2 or 5 × 10^k) for about `target` ticks over `range`.
double NiceStep(double range, int target) {
  if (!(range > 0.0)) return 1.0;
  const double raw = range / target;
  const double mag = std::pow(10.0, std::floor(std::log10(raw)));
  const double f = raw / mag;
  return (f < 1.5 ? 1.0 : f < 3.5 ? 2.0 : f < 7.5 ? 5.0 : 10.0) * mag;
}

double Median(std::vector<double> v) {
  if (v.empty()) return kNaN;
  std::sort(v.begin(), v.end());
  const size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

double Quantile(std::vector<double> v, double q) {
  if (v.empty()) return kNaN;
  std::sort(v.begin(), v.end());
  const size_t k = std::min(v.size() - 1, static_cast<size_t>(q * (v.size() - 1) + 0.5));
  return v[k];
}

}  // namespace

bool OverlayOptions::Check(std::string* problem) const {
  auto fail = [&](const std::string& what) {
    if (problem) *problem = what;
    return false;
  };
  if (!(mesh_alpha >= 0.0 && mesh_alpha <= 1.0)) return fail("mesh_alpha must be in [0, 1]");
  if (video_codec.size() != 4) return fail("video_codec must be a 4-character FourCC (e.g. MJPG)");
  if (!(fps >= 0.0) || !std::isfinite(fps)) return fail("fps must be finite and >= 0 (0 = video rate)");
  if (max_frames < 0) return fail("max_frames must be >= 0 (0 = all)");
  if (!(min_confidence >= 0.0 && min_confidence < 1.0)) return fail("min_confidence must be in [0, 1)");
  const size_t nd = distortion.size();
  if (nd != 0 && nd != 4 && nd != 5 && nd != 8 && nd != 12 && nd != 14) {
    return fail(StrCat("distortion: ", nd, " values, expected 0, 4, 5, 8, 12 or 14"));
  }
  for (double d : distortion) {
    if (!std::isfinite(d)) return fail("distortion must be finite");
  }
  if (nd == 14 && (distortion[12] != 0.0 || distortion[13] != 0.0)) {
    return fail("distortion: tilt terms must be zero");
  }
  return true;
}

std::array<int, 3> OverlayPersonColorBgr(int person) {
  // BGR; distinct hues, saturated, none close to grey, white or black.
  static const std::array<std::array<int, 3>, 8> kPalette = {{
      {40, 40, 230},   // red
      {230, 140, 30},  // blue
      {40, 200, 40},   // green
      {20, 190, 240},  // yellow-orange
      {200, 60, 200},  // magenta
      {210, 210, 20},  // cyan
      {30, 110, 255},  // orange
      {160, 90, 120},  // purple-grey
  }};
  VIPCAP_CHECK(person >= 0, "person ", person);
  return kPalette[person % kPalette.size()];
}

double OverlayVideoRateHz(const Result& result) {
  const auto& ids = result.img_frame_ids;
  if (ids.size() < 2) return 30.0;
  std::vector<double> steps;
  for (size_t i = 1; i < ids.size(); ++i) steps.push_back(static_cast<double>(ids[i] - ids[i - 1]));
  const double step = Median(steps);
  if (!(step > 0.0)) return 30.0;
  return kPw3dImuRateHz / step;
}

std::vector<std::vector<double>> PerFrameReprojectionRms(const Result& result,
                                                         double min_confidence,
                                                         const std::vector<double>& distortion) {
  CheckResult(result, "PerFrameReprojectionRms");
  const Camera cam = MakeCamera(result, distortion);
  std::vector<std::vector<double>> out(result.num_persons(),
                                       std::vector<double>(result.num_frames(), kNaN));
  for (int p = 0; p < result.num_persons(); ++p) {
    for (int i = 0; i < result.num_frames(); ++i) {
      out[p][i] = FrameRms(result, cam, p, i, min_confidence);
    }
  }
  return out;
}

void WriteOverlayVideo(const std::vector<std::string>& frame_paths, const Result& result,
                       const std::vector<const BodyModel*>& models, const std::string& out_path,
                       const OverlayOptions& options, bool quiet) {
  std::string problem;
  if (!options.Check(&problem)) throw Error("WriteOverlayVideo: invalid OverlayOptions: " + problem);
  CheckResult(result, "WriteOverlayVideo");
  const int P = result.num_persons();
  if (static_cast<int>(models.size()) != P) {
    throw Error(StrCat("WriteOverlayVideo: ", models.size(), " body models for ", P, " persons"));
  }
  int n = result.num_frames();
  if (options.max_frames > 0) n = std::min(n, options.max_frames);
  if (n == 0) throw Error("WriteOverlayVideo: the result has no video frame");
  if (static_cast<int>(frame_paths.size()) < n) {
    throw Error(StrCat("WriteOverlayVideo: ", frame_paths.size(), " frame images for ", n,
                       " video frames"));
  }
  CheckNotAnInput(out_path, frame_paths);
  const Camera cam = MakeCamera(result, options.distortion);
  const double fps = options.fps > 0.0 ? options.fps : OverlayVideoRateHz(result);

  namespace fs = std::filesystem;
  const fs::path target(out_path);
  const fs::path dir = target.has_parent_path() ? target.parent_path() : fs::path(".");
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) {
    throw InputError(out_path, "cannot write: folder '", dir.string(), "' does not exist");
  }
  // The container is chosen by the extension, so the temporary file keeps ".avi".
  const std::string tmp = out_path + ".tmp.avi";
  cv::VideoWriter writer;
  cv::Size frame_size;
  try {
    const auto start = std::chrono::steady_clock::now();
    for (int i = 0; i < n; ++i) {
      cv::Mat image = cv::imread(frame_paths[i], cv::IMREAD_COLOR);
      if (image.empty()) {
        throw InputError(frame_paths[i], "frame ", i, ": cannot read the image (missing or not decodable)");
      }
      if (i == 0) {
        const std::string& c = options.video_codec;
        const int fourcc = cv::VideoWriter::fourcc(c[0], c[1], c[2], c[3]);
        if (!writer.open(tmp, fourcc, fps, image.size(), true)) {
          throw InputError(out_path, "cannot open a video encoder for codec '", c, "' at ",
                           image.cols, "x", image.rows, " (", fps, " Hz)");
        }
        frame_size = image.size();
      } else if (image.size() != frame_size) {
        throw InputError(frame_paths[i], "frame ", i, ": ", image.cols, "x", image.rows,
                         " px, but frame 0 is ", frame_size.width, "x", frame_size.height);
      }
      DrawOverlayFrame(&image, result, i, models, cam, options);
      writer.write(image);
      if (!quiet && (i + 1 == n || (i + 1) % 10 == 0)) {
        const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
        std::cerr << "[overlay] frame " << (i + 1) << "/" << n << " ("
                  << FormatNumber(1000.0 * s / (i + 1), 1) << " ms/frame)\n";
      }
    }
    writer.release();
    if (!fs::exists(tmp, ec)) throw InputError(out_path, "the video encoder wrote no file");
    fs::rename(tmp, out_path, ec);
    if (ec) throw InputError(out_path, "cannot write: ", ec.message());
  } catch (...) {
    writer.release();
    fs::remove(tmp, ec);
    throw;
  }
}

namespace {

// The residual plot's layout: plot area, a status strip (one row per person) under it, the
// legend on the right; the axes' ranges and the data → pixel maps.
struct ResidualPlotLayout {
  int W = kResidualPlotWidth, H = kResidualPlotHeight;
  int left = 80, right = kResidualPlotWidth - 290, top = 50;
  int strip_row_h = 10, bottom = 0, strip_top = 0;
  double y_max = 10.0, y_step = 1.0, x_min = 0.0, x_max = 1.0;
  bool clipped = false;  // values above y_max are drawn as triangles at the top edge
  double X(double f) const { return left + (f - x_min) / (x_max - x_min) * (right - left); }
  double Y(double v) const { return bottom - v / y_max * (bottom - top); }
};

// y range: [0, y_max]; an outlier far above the bulk is clipped (drawn at the top edge as a
// triangle) so the bulk stays readable.
ResidualPlotLayout PlotLayout(const std::vector<double>& all, int P, int N) {
  ResidualPlotLayout l;
  const int strip_h = std::max(1, P) * l.strip_row_h;
  const int x_label_h = 55;
  l.bottom = l.H - x_label_h - strip_h - 12;  // bottom of the plot area
  l.strip_top = l.bottom + 30;                // under the x tick labels
  double y_max = all.empty() ? 10.0 : *std::max_element(all.begin(), all.end());
  if (!all.empty()) {
    const double q95 = Quantile(all, 0.95);
    if (y_max > 3.0 * q95 && q95 > 0.0) {
      y_max = 1.5 * q95;
      l.clipped = true;
    }
  }
  if (!(y_max > 0.0)) y_max = 1.0;
  l.y_step = NiceStep(y_max, 6);
  l.y_max = std::ceil(y_max / l.y_step) * l.y_step;
  l.x_max = std::max(1.0, static_cast<double>(N - 1));
  return l;
}

// Grid, ticks, tick labels, axis labels and the title.
void DrawPlotAxes(const ResidualPlotLayout& l, const Result& result, cv::Mat* image) {
  cv::Mat& img = *image;
  const int left = l.left, right = l.right, top = l.top, bottom = l.bottom, H = l.H;
  const double y_max = l.y_max, y_step = l.y_step, x_min = l.x_min, x_max = l.x_max;
  auto X = [&](double f) { return l.X(f); };
  auto Y = [&](double v) { return l.Y(v); };
  const cv::Scalar black(0, 0, 0), grid(225, 225, 225);
  const auto font = cv::FONT_HERSHEY_SIMPLEX;
  // Grid, ticks and tick labels.
  for (double v = 0.0; v <= y_max + 1e-9 * y_max; v += y_step) {
    const int y = static_cast<int>(std::lround(Y(v)));
    cv::line(img, {left, y}, {right, y}, grid, 1);
    cv::line(img, {left - 5, y}, {left, y}, black, 1);
    const std::string label = FormatNumber(v, y_step < 1.0 ? (y_step < 0.1 ? 2 : 1) : 0);
    int base = 0;
    const cv::Size ts = cv::getTextSize(label, font, 0.45, 1, &base);
    cv::putText(img, label, {left - 9 - ts.width, y + ts.height / 2}, font, 0.45, black, 1, cv::LINE_AA);
  }
  const double x_step = std::max(1.0, NiceStep(x_max - x_min, 10));
  for (double f = 0.0; f <= x_max + 1e-9; f += x_step) {
    const int x = static_cast<int>(std::lround(X(f)));
    cv::line(img, {x, top}, {x, bottom}, grid, 1);
    cv::line(img, {x, bottom}, {x, bottom + 5}, black, 1);
    const std::string label = FormatNumber(f, 0);
    int base = 0;
    const cv::Size ts = cv::getTextSize(label, font, 0.45, 1, &base);
    cv::putText(img, label, {x - ts.width / 2, bottom + 8 + ts.height}, font, 0.45, black, 1, cv::LINE_AA);
  }
  cv::rectangle(img, {left, top}, {right, bottom}, black, 1);

  // Axis labels and title.
  {
    const std::string xl = "video frame";
    int base = 0;
    const cv::Size ts = cv::getTextSize(xl, font, 0.55, 1, &base);
    cv::putText(img, xl, {(left + right) / 2 - ts.width / 2, H - 12}, font, 0.55, black, 1, cv::LINE_AA);
    // Vertical y label: draw horizontally into a small image and rotate.
    const std::string yl = "2D reprojection RMS (px)";
    const cv::Size ys = cv::getTextSize(yl, font, 0.55, 1, &base);
    cv::Mat label(ys.height + base + 4, ys.width + 4, CV_8UC3, cv::Scalar(255, 255, 255));
    cv::putText(label, yl, {2, ys.height + 1}, font, 0.55, black, 1, cv::LINE_AA);
    cv::Mat rotated;
    cv::rotate(label, rotated, cv::ROTATE_90_COUNTERCLOCKWISE);
    const int y0 = std::max(0, (top + bottom) / 2 - rotated.rows / 2);
    if (y0 + rotated.rows <= H && rotated.cols + 8 <= left) {
      rotated.copyTo(img(cv::Rect(8, y0, rotated.cols, rotated.rows)));
    }
    std::string title = StrCat("per-frame 2D reprojection RMS of the fitted joints vs the COCO-18 detections",
                               result.sequence.empty() ? "" : " - " + result.sequence);
    cv::putText(img, title, {left, 30}, font, 0.55, black, 1, cv::LINE_AA);
  }

}

cv::Point PlotPoint(double x, double y) {
  return cv::Point(static_cast<int>(std::lround(x * 16)), static_cast<int>(std::lround(y * 16)));
}

// One line per person; gaps where undefined; isolated defined frames as dots.
void DrawRmsLines(const ResidualPlotLayout& l, const std::vector<std::vector<double>>& rms, cv::Mat* image) {
  cv::Mat& img = *image;
  const int P = static_cast<int>(rms.size());
  const int N = P > 0 ? static_cast<int>(rms[0].size()) : 0;
  const int top = l.top;
  const double y_max = l.y_max;
  auto X = [&](double f) { return l.X(f); };
  auto Y = [&](double v) { return l.Y(v); };
  auto P2 = PlotPoint;
  for (int p = 0; p < P; ++p) {
    const cv::Scalar color = ToScalar(OverlayPersonColorBgr(p));
    for (int i = 0; i < N; ++i) {
      const double v = rms[p][i];
      if (!std::isfinite(v)) continue;
      const bool clip = v > y_max;
      const cv::Point a = P2(X(i), Y(std::min(v, y_max)));
      const bool prev = i > 0 && std::isfinite(rms[p][i - 1]);
      const bool next = i + 1 < N && std::isfinite(rms[p][i + 1]);
      if (next) {
        const cv::Point b = P2(X(i + 1), Y(std::min(rms[p][i + 1], y_max)));
        cv::line(img, a, b, color, 2, cv::LINE_AA, 4);
      }
      if ((!prev && !next) || N == 1) cv::circle(img, a, 3 * 16, color, -1, cv::LINE_AA, 4);
      if (clip) {
        const int x = static_cast<int>(std::lround(X(i)));
        std::vector<cv::Point> tri = {{x, top + 1}, {x - 4, top + 8}, {x + 4, top + 8}};
        cv::fillConvexPoly(img, tri, color, cv::LINE_AA);
      }
    }
  }
}

// Status strip: per person a row; red = no valid camera, grey = no detection, orange = the
// estimate is marked invalid (frame_valid = 0).
const cv::Scalar kNoCameraColor(60, 60, 220), kNoDetectionColor(170, 170, 170), kInvalidColor(0, 150, 255);

void DrawStatusStrip(const ResidualPlotLayout& l, const Result& result, double min_confidence, cv::Mat* image) {
  cv::Mat& img = *image;
  const int P = result.num_persons(), N = result.num_frames();
  const int left = l.left, right = l.right, strip_top = l.strip_top, strip_row_h = l.strip_row_h;
  const double x_min = l.x_min, x_max = l.x_max;
  auto X = [&](double f) { return l.X(f); };
  const cv::Scalar grid(225, 225, 225);
  const cv::Scalar &no_camera = kNoCameraColor, &no_detection = kNoDetectionColor, &invalid = kInvalidColor;
  for (int p = 0; p < P; ++p) {
    const int y0 = strip_top + p * strip_row_h;
    cv::rectangle(img, {left - 20, y0 + 1}, {left - 8, y0 + strip_row_h - 2},
                  ToScalar(OverlayPersonColorBgr(p)), -1);
    for (int i = 0; i < N; ++i) {
      const FrameStatus s = StatusOf(result, p, i, min_confidence);
      if (s == FrameStatus::kOk) continue;
      const cv::Scalar c = s == FrameStatus::kNoCamera ? no_camera
                           : s == FrameStatus::kInvalid ? invalid : no_detection;
      const double half = 0.5 * (right - left) / std::max(1.0, x_max - x_min);
      int x0 = static_cast<int>(std::floor(X(i) - half)), x1 = static_cast<int>(std::ceil(X(i) + half));
      x0 = std::clamp(x0, left, right);
      x1 = std::clamp(std::max(x1, x0 + 1), left, right);
      cv::rectangle(img, {x0, y0 + 1}, {x1, y0 + strip_row_h - 2}, c, -1);
    }
    cv::rectangle(img, {left, y0}, {right, y0 + strip_row_h - 1}, grid, 1);
  }

}

// Per person its median and residual statistics; the strip's colours.
void DrawPlotLegend(const ResidualPlotLayout& l, const Result& result,
                    const std::vector<std::vector<double>>& rms, cv::Mat* image) {
  cv::Mat& img = *image;
  const int P = result.num_persons(), N = result.num_frames();
  const int right = l.right, top = l.top, bottom = l.bottom;
  const bool clipped = l.clipped;
  const cv::Scalar black(0, 0, 0), grey(120, 120, 120);
  const auto font = cv::FONT_HERSHEY_SIMPLEX;
  const cv::Scalar &no_camera = kNoCameraColor, &no_detection = kNoDetectionColor, &invalid = kInvalidColor;
  int ly = top + 10;
  const int lx = right + 20;
  auto legend_text = [&](const std::string& s, const cv::Scalar& c, double scale = 0.45) {
    cv::putText(img, s, {lx, ly}, font, scale, c, 1, cv::LINE_AA);
    ly += static_cast<int>(40 * scale);
  };
  for (int p = 0; p < P; ++p) {
    const cv::Scalar color = ToScalar(OverlayPersonColorBgr(p));
    std::vector<double> v;
    int undefined = 0;
    for (double x : rms[p]) {
      if (std::isfinite(x)) v.push_back(x);
      else ++undefined;
    }
    cv::line(img, {lx, ly - 5}, {lx + 24, ly - 5}, color, 3, cv::LINE_AA);
    const std::string median = v.empty() ? "no residual" : "median " + FormatNumber(Median(v), 1) + " px";
    cv::putText(img, StrCat("P", p, "  ", median), {lx + 32, ly}, font, 0.5, black, 1, cv::LINE_AA);
    ly += 20;
    legend_text(StrCat("   ", undefined, "/", N, " frames undefined"), grey);
    if (result.residual_stats.rows() == P) {
      for (int s = 0; s < static_cast<int>(result.residual_names.size()) &&
                      s < result.residual_stats.cols() && ly < bottom - 60;
           ++s) {
        legend_text(StrCat("   ", result.residual_names[s], " ",
                           FormatNumber(result.residual_stats(p, s), 2)),
                    grey, 0.4);
      }
    }
    ly += 6;
    if (ly > bottom - 60) break;
  }
  ly = std::max(ly, bottom - 60);
  auto swatch = [&](const cv::Scalar& c, const std::string& s) {
    cv::rectangle(img, {lx, ly - 9}, {lx + 14, ly}, c, -1);
    cv::putText(img, s, {lx + 22, ly}, font, 0.42, black, 1, cv::LINE_AA);
    ly += 17;
  };
  swatch(no_camera, "strip: no valid camera");
  swatch(no_detection, "strip: no detection");
  swatch(invalid, "strip: estimate invalid");
  if (clipped) {
    cv::putText(img, "triangle at top: value above the axis", {lx, ly}, font, 0.42, black, 1, cv::LINE_AA);
  }

}

}  // namespace

void WriteResidualPlot(const Result& result, const std::string& out_path, bool quiet,
                       double min_confidence) {
  const std::vector<std::vector<double>> rms = PerFrameReprojectionRms(result, min_confidence);
  std::vector<double> all;
  for (const auto& row : rms) {
    for (double v : row) {
      if (std::isfinite(v)) all.push_back(v);
    }
  }
  const ResidualPlotLayout l = PlotLayout(all, result.num_persons(), result.num_frames());
  cv::Mat img(l.H, l.W, CV_8UC3, cv::Scalar(255, 255, 255));
  DrawPlotAxes(l, result, &img);
  DrawRmsLines(l, rms, &img);
  if (all.empty()) {
    cv::putText(img, "no frame with a valid camera and a detection", {l.left + 20, (l.top + l.bottom) / 2},
                cv::FONT_HERSHEY_SIMPLEX, 0.6, cv::Scalar(120, 120, 120), 1, cv::LINE_AA);
  }
  DrawStatusStrip(l, result, min_confidence, &img);
  DrawPlotLegend(l, result, rms, &img);
  std::vector<uint8_t> png;
  if (!cv::imencode(".png", img, png)) throw Error(StrCat(out_path, ": PNG encoding failed"));
  WriteBytesAtomically(out_path, png);
  if (!quiet) std::cerr << "[overlay] wrote " << out_path << "\n";
}

}  // namespace vipcap
