#include "calib/camera_calibration.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <filesystem>
#include <iomanip>
#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <map>
#include <memory>
#include <set>
#include <sstream>

#include <apriltag/apriltag.h>

#include "core/error.h"
#include "core/file_util.h"
#include "vision/apriltag_detector.h"
#include "vision/apriltag_family.h"
#include "vision/frame_source.h"

namespace fs = std::filesystem;

namespace vipcap {
namespace {

std::string Lower(std::string s) {
  for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

bool IsImageFile(const fs::path& p) {
  static const std::set<std::string> kExt = {".png", ".jpg", ".jpeg", ".bmp", ".tif",
                                             ".tiff", ".pgm", ".ppm"};
  return kExt.count(Lower(p.extension().string())) > 0;
}

std::string JoinNames(const std::vector<std::string>& names) {
  std::string out;
  for (const std::string& n : names) out += (out.empty() ? "" : ", ") + n;
  return out;
}

int CalibrationFlags(const CameraCalibrationOptions& o) {
  int flags = 0;
  if (o.fix_aspect_ratio) flags |= cv::CALIB_FIX_ASPECT_RATIO;
  if (o.zero_tangential) flags |= cv::CALIB_ZERO_TANGENT_DIST;
  if (!o.estimate_k3) flags |= cv::CALIB_FIX_K3;
  return flags;
}

// Finds the inner corners of the chessboard in a grey image; false if not found.
bool DetectChessboard(const cv::Mat& gray, const CameraCalibrationOptions& o,
                      std::vector<cv::Point2f>* corners) {
  const cv::Size pattern(o.cols, o.rows);
  // The flags of OpenCV's calibration sample: adaptive threshold + normalised histogram for
  // uneven light; FAST_CHECK rejects board-less images quickly.
  const int find_flags =
      cv::CALIB_CB_ADAPTIVE_THRESH | cv::CALIB_CB_NORMALIZE_IMAGE | cv::CALIB_CB_FAST_CHECK;
  if (!cv::findChessboardCorners(gray, pattern, *corners, find_flags)) return false;
  if (static_cast<int>(corners->size()) != o.cols * o.rows) return false;
  if (o.refine_half_window_px > 0) {
    const int w = o.refine_half_window_px;
    cv::cornerSubPix(gray, *corners, cv::Size(w, w), cv::Size(-1, -1),
                     cv::TermCriteria(cv::TermCriteria::EPS + cv::TermCriteria::COUNT, 30, 1e-3));
  }
  return true;
}

// The board's tag corners in `gray`: every detected tag whose id is in `layout` (an id seen
// twice in one image is ambiguous and dropped) adds its four corners, libapriltag's order.
int DetectAprilTagBoard(const cv::Mat& gray, const CalibrationTagLayout& layout,
                        AprilTagDetector* detector, CalibrationView* view) {
  const std::vector<AprilTagDetection> detections = detector->Detect(gray);
  std::map<int, int> seen;
  for (const AprilTagDetection& d : detections) ++seen[d.id];
  int tags = 0;
  for (const AprilTagDetection& d : detections) {
    auto it = layout.find(d.id);
    if (it == layout.end() || seen[d.id] != 1) continue;
    for (int i = 0; i < 4; ++i) {
      view->corners_in_image.push_back(d.corners_in_image[i]);
      view->corners_in_board.push_back(it->second[i]);
    }
    ++tags;
  }
  return tags;
}

// Number of codes (valid ids 0 … n − 1) of a libapriltag family.
int FamilyCodes(const std::string& family) {
  const AprilTagFamilyPtr f = MakeAprilTagFamily(family);
  return static_cast<int>(f->ncodes);
}

}  // namespace

bool CalibrationInputOptions::Check(std::string* problem) const {
  if (video_every < 0) {
    if (problem) *problem = StrCat("video_every ", video_every, " must be ≥ 0 (0: automatic)");
    return false;
  }
  if (max_video_views < 1) {
    if (problem) *problem = StrCat("max_video_views ", max_video_views, " must be ≥ 1");
    return false;
  }
  return true;
}

bool CameraCalibrationOptions::Check(std::string* problem) const {
  auto fail = [&](const std::string& what) {
    if (problem) *problem = what;
    return false;
  };
  if (board == CalibrationBoardKind::kAprilTagGrid) {
    const auto& known = KnownAprilTagFamilies();
    if (std::find(known.begin(), known.end(), tag_family) == known.end()) {
      std::string names;
      for (const std::string& k : known) names += (names.empty() ? "" : ", ") + k;
      return fail(StrCat("tag family '", tag_family, "' is unknown (one of: ", names, ")"));
    }
    if (min_tags < 1) return fail(StrCat("min_tags ", min_tags, " must be ≥ 1"));
    if (tag_layout.empty()) {
      if (tag_cols < 1 || tag_rows < 1) {
        return fail(StrCat("AprilTag grid ", tag_cols, "×", tag_rows,
                           " tags: need at least 1×1 (--tag-cols, --tag-rows)"));
      }
      if (!std::isfinite(tag_size_m) || tag_size_m <= 0.0) {
        return fail(StrCat("tag size ", tag_size_m, " m must be positive (--tag-size)"));
      }
      if (tag_size_m > 1.0) {
        return fail(StrCat("tag size ", tag_size_m,
                           " m is over 1 m: the unit is metres (40 mm is 0.04)"));
      }
      if (!std::isfinite(tag_spacing_m) || tag_spacing_m < 0.0) {
        return fail(StrCat("tag spacing ", tag_spacing_m, " m must be ≥ 0 (--tag-spacing)"));
      }
      if (tag_spacing_m > 1.0) {
        return fail(StrCat("tag spacing ", tag_spacing_m,
                           " m is over 1 m: it is the gap between tags in metres (10 mm is "
                           "0.01), not Kalibr's ratio"));
      }
      if (tag_first_id < 0) return fail(StrCat("first tag id ", tag_first_id, " must be ≥ 0"));
      const long last = static_cast<long>(tag_first_id) + static_cast<long>(tag_cols) * tag_rows - 1;
      const int codes = FamilyCodes(tag_family);
      if (last >= codes) {
        return fail(StrCat("AprilTag grid ", tag_cols, "×", tag_rows, " from id ", tag_first_id,
                           " needs ids up to ", last, " but ", tag_family, " has only ", codes,
                           " codes"));
      }
      if (min_tags > tag_cols * tag_rows) {
        return fail(StrCat("min_tags ", min_tags, " is more than the ", tag_cols * tag_rows,
                           " tags of the board"));
      }
    } else {
      const std::string src = tag_layout_source.empty() ? "tag layout" : tag_layout_source;
      for (const auto& [id, corners] : tag_layout) {
        for (int i = 0; i < 4; ++i) {
          if (!corners[i].allFinite() || std::abs(corners[i].z()) > 1e-6) {
            return fail(StrCat(src, ": tag ", id, " corner ", i, " has z = ", corners[i].z(),
                               ": intrinsic calibration needs a planar board, all corners on "
                               "z = 0"));
          }
        }
      }
      if (min_tags > static_cast<int>(tag_layout.size())) {
        return fail(StrCat("min_tags ", min_tags, " is more than the ", tag_layout.size(),
                           " tags of ", src));
      }
    }
  } else if (board == CalibrationBoardKind::kChessboard) {
    if (cols < 2 || rows < 2) {
      return fail(StrCat("board: ", cols, "×", rows,
                         " inner corners; need at least 2×2 (count inner corners, not squares)"));
    }
    if (!std::isfinite(square_size_m) || square_size_m <= 0.0) {
      return fail(StrCat("square size ", square_size_m, " m must be positive"));
    }
    if (square_size_m > 1.0) {
      return fail(StrCat("square size ", square_size_m,
                         " m is over 1 m: the unit is metres (25 mm is 0.025)"));
    }
  } else {
    return fail("board: unknown board kind");
  }
  if (refine_half_window_px < 0 || refine_half_window_px > 100) {
    return fail(StrCat("corner refinement half window ", refine_half_window_px,
                       " px must be in 0 … 100 (0: no refinement)"));
  }
  if (min_views < 2) return fail(StrCat("min_views ", min_views, " must be ≥ 2"));
  return true;
}

std::string CameraCalibrationOptions::BoardDescription() const {
  if (board == CalibrationBoardKind::kAprilTagGrid) {
    if (!tag_layout.empty()) {
      return StrCat("AprilTag board ", tag_layout_source.empty() ? "(layout)" : tag_layout_source,
                    " (", tag_layout.size(), " ", tag_family, " tags)");
    }
    return StrCat("AprilTag grid ", tag_cols, "×", tag_rows, " ", tag_family, ", ",
                  tag_size_m * 1000.0, " mm tags, ", tag_spacing_m * 1000.0, " mm gaps");
  }
  return StrCat("chessboard ", cols, "×", rows, " inner corners, ", square_size_m * 1000.0,
                " mm squares");
}

std::string CameraCalibrationOptions::BoardKindName() const {
  return board == CalibrationBoardKind::kAprilTagGrid ? "apriltag-grid" : "chessboard";
}

CalibrationTagLayout AprilTagBoardLayout(const CameraCalibrationOptions& o) {
  if (!o.tag_layout.empty()) return o.tag_layout;
  CalibrationTagLayout layout;
  const double s = o.tag_size_m, pitch = o.tag_size_m + o.tag_spacing_m;
  // libapriltag's corner order (datasets/formats/board.h): (−s/2, +s/2), (+s/2, +s/2), (+s/2, −s/2),
  // (−s/2, −s/2) about the tag centre, y down the board.
  const double dx[4] = {-0.5, 0.5, 0.5, -0.5}, dy[4] = {0.5, 0.5, -0.5, -0.5};
  for (int r = 0; r < o.tag_rows; ++r) {
    for (int c = 0; c < o.tag_cols; ++c) {
      const Eigen::Vector3d centre((c + 0.5) * pitch - 0.5 * o.tag_spacing_m,
                                   (r + 0.5) * pitch - 0.5 * o.tag_spacing_m, 0.0);
      std::array<Eigen::Vector3d, 4>& corners = layout[o.tag_first_id + r * o.tag_cols + c];
      for (int i = 0; i < 4; ++i) corners[i] = centre + Eigen::Vector3d(dx[i] * s, dy[i] * s, 0);
    }
  }
  return layout;
}

std::vector<Eigen::Vector3d> ChessboardCornersInBoard(const CameraCalibrationOptions& o) {
  std::vector<Eigen::Vector3d> points;
  points.reserve(static_cast<size_t>(o.cols) * o.rows);
  for (int j = 0; j < o.rows; ++j) {
    for (int i = 0; i < o.cols; ++i) {
      points.emplace_back(i * o.square_size_m, j * o.square_size_m, 0.0);
    }
  }
  return points;
}

int CameraCalibrationResult::num_used() const {
  return static_cast<int>(std::count_if(views.begin(), views.end(),
                                        [](const CalibrationView& v) { return v.board_found; }));
}

std::vector<std::string> CameraCalibrationResult::UsedNames() const {
  std::vector<std::string> names;
  for (const CalibrationView& v : views) {
    if (v.board_found) names.push_back(v.name);
  }
  return names;
}

std::vector<std::string> CameraCalibrationResult::RejectedNames() const {
  std::vector<std::string> names;
  for (const CalibrationView& v : views) {
    if (!v.board_found) names.push_back(v.name);
  }
  return names;
}

std::vector<double> CameraCalibrationResult::PerViewRmsPx() const {
  std::vector<double> rms;
  for (const CalibrationView& v : views) {
    if (v.board_found) rms.push_back(v.rms_px);
  }
  return rms;
}

std::string CameraCalibrationResult::BriefReport() const {
  std::ostringstream out;
  out.setf(std::ios::fixed);
  out.precision(2);
  out << num_used() << "/" << views.size() << " views, RMS " << rms_px << " px; fx "
      << camera_matrix(0, 0) << " fy " << camera_matrix(1, 1) << " cx " << camera_matrix(0, 2)
      << " cy " << camera_matrix(1, 2) << " px; k1 " << std::setprecision(4) << distortion[0]
      << " k2 " << distortion[1] << " p1 " << distortion[2] << " p2 " << distortion[3] << " k3 "
      << distortion[4];
  const CalibrationView* worst = nullptr;
  for (const CalibrationView& v : views) {
    if (v.board_found && (!worst || v.rms_px > worst->rms_px)) worst = &v;
  }
  if (worst) out << std::setprecision(2) << "; worst view " << worst->name << " " << worst->rms_px << " px";
  return out.str();
}

std::vector<std::string> ListCalibrationImages(const std::vector<std::string>& inputs) {
  std::vector<std::string> images;
  for (const std::string& in : inputs) {
    std::error_code ec;
    if (fs::is_directory(in, ec)) {
      std::vector<std::string> found;
      for (const fs::directory_entry& e : fs::directory_iterator(in)) {
        if (e.is_regular_file() && IsImageFile(e.path())) found.push_back(e.path().string());
      }
      if (found.empty()) {
        throw InputError(in, "folder holds no images (*.png, *.jpg, *.jpeg, *.bmp, *.tif, "
                             "*.tiff, *.pgm, *.ppm)");
      }
      std::sort(found.begin(), found.end());
      images.insert(images.end(), found.begin(), found.end());
    } else if (fs::is_regular_file(in, ec)) {
      images.push_back(in);
    } else {
      throw InputError(in, "no such image file or folder");
    }
  }
  if (images.empty()) throw Error("no calibration images given");
  return images;
}

std::vector<CalibrationImage> ListCalibrationViews(const std::vector<std::string>& inputs,
                                                   const CalibrationInputOptions& input) {
  std::string problem;
  if (!input.Check(&problem)) throw Error(StrCat("calibration inputs: ", problem));
  std::vector<CalibrationImage> views;
  for (const std::string& in : inputs) {
    std::error_code ec;
    if (IsVideoFileName(in) && !fs::is_directory(in, ec)) {
      const FrameSource video = FrameSource::FromVideoFile(in);  // InputError naming it
      const int n = video.num_frames();
      const int every = input.video_every > 0
                            ? input.video_every
                            : std::max(1, (n + input.max_video_views - 1) / input.max_video_views);
      std::vector<int> frames;
      for (int f = 0; f < n; f += every) frames.push_back(f);
      if (static_cast<int>(frames.size()) > input.max_video_views) {
        // Thin evenly: m of the c candidates, first and last kept.
        const int c = static_cast<int>(frames.size()), m = input.max_video_views;
        std::vector<int> kept;
        for (int i = 0; i < m; ++i) {
          kept.push_back(frames[m == 1 ? 0 : static_cast<int>(std::lround(
                                                   static_cast<double>(i) * (c - 1) / (m - 1)))]);
        }
        frames = kept;
      }
      for (int f : frames) views.push_back({in, f, video.FrameLabel(f)});
    } else {
      for (const std::string& image : ListCalibrationImages({in})) {
        views.push_back({image, -1, fs::path(image).filename().string()});
      }
    }
  }
  if (views.empty()) throw Error("no calibration images given");
  return views;
}

CameraCalibrationResult CalibrateCameraFromImages(const std::vector<std::string>& image_paths,
                                                  const CameraCalibrationOptions& options,
                                                  const CalibrationProgress& progress) {
  std::vector<CalibrationImage> views;
  for (const std::string& p : image_paths) {
    views.push_back({p, -1, fs::path(p).filename().string()});
  }
  return CalibrateCamera(views, options, progress);
}

namespace {

// What finds the board in a view: the AprilTag grid's detector and layout, or the chessboard.
struct BoardFinder {
  explicit BoardFinder(const CameraCalibrationOptions& options)
      : tags(options.board == CalibrationBoardKind::kAprilTagGrid) {
    if (tags) {
      layout = AprilTagBoardLayout(options);
      AprilTagDetectorOptions d;
      d.family = options.tag_family;
      d.decimate = 1.0;  // full resolution: corner accuracy matters more than speed here
      d.refine = true;
      detector = std::make_unique<AprilTagDetector>(d);
    } else {
      chessboard = ChessboardCornersInBoard(options);
    }
  }
  bool tags;
  CalibrationTagLayout layout;
  std::unique_ptr<AprilTagDetector> detector;
  std::vector<Eigen::Vector3d> chessboard;
};

// One view's grey image: a video frame (`frame` owns its pixels) or an image file.
cv::Mat ReadCalibrationGray(const CalibrationView& view, std::map<std::string, FrameSource>* videos_in,
                            GrayImage* frame_out) {
  std::map<std::string, FrameSource>& videos = *videos_in;
  GrayImage& frame = *frame_out;
  cv::Mat gray;
  if (view.video_frame >= 0) {
    auto it = videos.find(view.path);
    if (it == videos.end()) {
      it = videos.emplace(view.path, FrameSource::FromVideoFile(view.path)).first;
    }
    frame = it->second.ReadGrayOrThrow(view.video_frame);  // InputError naming file + frame
    gray = cv::Mat(frame.height, frame.width, CV_8UC1, frame.pixels.data());
  } else {
    try {
      gray = cv::imread(view.path, cv::IMREAD_GRAYSCALE);
    } catch (const cv::Exception& e) {
      throw InputError(view.path, "cannot decode the image: ", e.msg);
    }
    if (gray.empty()) throw InputError(view.path, "cannot read or decode this image");
  }
  return gray;
}

// The board's corners in one view, or the reason it was rejected.
void FindBoard(const cv::Mat& gray, const CameraCalibrationOptions& options, BoardFinder* finder,
               CalibrationView* view_out) {
  CalibrationView& view = *view_out;
  const bool tags = finder->tags;
  const CalibrationTagLayout& layout = finder->layout;
  if (tags) {
    view.num_tags = DetectAprilTagBoard(gray, layout, finder->detector.get(), &view);
    if (view.num_tags >= options.min_tags) {
      view.board_found = true;
    } else {
      view.rejection = view.num_tags == 0
                           ? StrCat("no ", options.tag_family, " tag of the board found")
                           : StrCat(view.num_tags, " of ", layout.size(),
                                    " tags found, need ", options.min_tags);
      view.corners_in_image.clear();
      view.corners_in_board.clear();
    }
  } else {
    std::vector<cv::Point2f> corners;
    if (DetectChessboard(gray, options, &corners)) {
      view.board_found = true;
      for (const cv::Point2f& c : corners) view.corners_in_image.emplace_back(c.x, c.y);
      view.corners_in_board = finder->chessboard;
    } else {
      view.rejection = StrCat("no ", options.cols, "×", options.rows, " chessboard found");
    }
  }
}

// Too few views with the board: one error that names the rejected images and why.
void CheckEnoughViews(const CameraCalibrationResult& result, const CameraCalibrationOptions& options,
                      int total) {
  const bool tags = options.board == CalibrationBoardKind::kAprilTagGrid;
  const int used = result.num_used();
  if (used < options.min_views) {
    const std::vector<std::string> rejected = result.RejectedNames();
    if (tags) {
      std::string why;
      for (const CalibrationView& v : result.views) {
        if (!v.board_found) why += StrCat(why.empty() ? "" : ", ", v.name, " (", v.rejection, ")");
      }
      throw Error(StrCat("camera calibration needs at least ", options.min_views,
                         " views with the board, found it in ", used, " of ", total,
                         " images (", options.BoardDescription(), "); rejected: ", why,
                         " (check --family, the tag ids and --min-tags)"));
    }
    throw Error(StrCat("camera calibration needs at least ", options.min_views,
                       " views with the board, found it in ", used, " of ", total,
                       " images; no ", options.cols, "×", options.rows, " chessboard in: ",
                       JoinNames(rejected),
                       " (--cols/--rows count inner corners: a board of 10×7 squares has 9×6)"));
  }
}

// The corners of every view with the board, as cv::calibrateCamera takes them.
void CornerLists(const CameraCalibrationResult& result, std::vector<std::vector<cv::Point3f>>* object_points_out,
                 std::vector<std::vector<cv::Point2f>>* image_points_out) {
  std::vector<std::vector<cv::Point3f>>& object_points = *object_points_out;
  std::vector<std::vector<cv::Point2f>>& image_points = *image_points_out;
  for (const CalibrationView& v : result.views) {
    if (!v.board_found) continue;
    std::vector<cv::Point3f> obj;
    for (const Eigen::Vector3d& p : v.corners_in_board) {
      obj.emplace_back(static_cast<float>(p.x()), static_cast<float>(p.y()),
                       static_cast<float>(p.z()));
    }
    object_points.push_back(std::move(obj));
    std::vector<cv::Point2f> pts;
    for (const Eigen::Vector2d& c : v.corners_in_image) {
      pts.emplace_back(static_cast<float>(c.x()), static_cast<float>(c.y()));
    }
    image_points.push_back(std::move(pts));
  }
}

// Each used view's RMS and board pose from cv::calibrateCamera's outputs.
void FillViewPoses(const cv::Mat& per_view, const std::vector<cv::Mat>& rvecs,
                   const std::vector<cv::Mat>& tvecs, CameraCalibrationResult* result_out) {
  CameraCalibrationResult& result = *result_out;
  int u = 0;
  for (CalibrationView& v : result.views) {
    if (!v.board_found) continue;
    v.rms_px = per_view.at<double>(u);
    cv::Mat rot;
    cv::Rodrigues(rvecs[u], rot);
    Eigen::Matrix3d r;
    for (int a = 0; a < 3; ++a) {
      for (int b = 0; b < 3; ++b) r(a, b) = rot.at<double>(a, b);
    }
    v.cam_from_board.linear() = r;
    v.cam_from_board.translation() << tvecs[u].at<double>(0), tvecs[u].at<double>(1),
        tvecs[u].at<double>(2);
    ++u;
  }
}

}  // namespace

CameraCalibrationResult CalibrateCamera(const std::vector<CalibrationImage>& inputs,
                                        const CameraCalibrationOptions& options,
                                        const CalibrationProgress& progress) {
  std::string problem;
  VIPCAP_CHECK(options.Check(&problem), "invalid calibration options: ", problem);
  VIPCAP_CHECK(!inputs.empty(), "no calibration images");
  BoardFinder finder(options);
  std::map<std::string, FrameSource> videos;  // open videos, read in increasing frame order

  CameraCalibrationResult result;
  cv::Size size;
  std::string first_name;
  const int total = static_cast<int>(inputs.size());
  for (int k = 0; k < total; ++k) {
    CalibrationView view;
    view.path = inputs[k].path;
    view.video_frame = inputs[k].video_frame;
    view.name = inputs[k].name.empty() ? fs::path(view.path).filename().string() : inputs[k].name;
    GrayImage frame;  // owns the pixels of a video frame while `gray` views them
    const cv::Mat gray = ReadCalibrationGray(view, &videos, &frame);
    if (k == 0) {
      size = gray.size();
      first_name = view.video_frame >= 0 ? view.name : view.path;
    } else if (gray.size() != size) {
      throw InputError(view.video_frame >= 0 ? view.name : view.path, "image is ", gray.cols,
                       "×", gray.rows, " px but ", first_name, " is ", size.width, "×",
                       size.height,
                       ": all calibration images must come from one camera at one resolution");
    }
    FindBoard(gray, options, &finder, &view);
    result.views.push_back(std::move(view));
    if (progress) progress(k, total, result.views.back());
  }
  result.image_width = size.width;
  result.image_height = size.height;
  CheckEnoughViews(result, options, total);
  const int used = result.num_used();
  std::vector<std::vector<cv::Point3f>> object_points;
  std::vector<std::vector<cv::Point2f>> image_points;
  CornerLists(result, &object_points, &image_points);
  // With CALIB_FIX_ASPECT_RATIO OpenCV keeps the input's fx/fy: identity means fx = fy.
  cv::Mat k = cv::Mat::eye(3, 3, CV_64F);
  cv::Mat dist = cv::Mat::zeros(1, 5, CV_64F);
  std::vector<cv::Mat> rvecs, tvecs;
  cv::Mat std_intrinsics, std_extrinsics, per_view;
  double rms = 0.0;
  try {
    rms = cv::calibrateCamera(object_points, image_points, size, k, dist, rvecs, tvecs,
                              std_intrinsics, std_extrinsics, per_view, CalibrationFlags(options));
  } catch (const cv::Exception& e) {
    throw Error(StrCat("cv::calibrateCamera failed on ", used, " views: ", e.msg));
  }
  if (!std::isfinite(rms) || !cv::checkRange(k) || !cv::checkRange(dist)) {
    throw Error(StrCat("camera calibration diverged on ", used,
                       " views (non-finite result); use more views with the board tilted"));
  }

  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) result.camera_matrix(r, c) = k.at<double>(r, c);
  }
  // calibrateCamera never estimates skew; keep K's structural zeros exact for the YAML reader.
  result.camera_matrix(0, 1) = result.camera_matrix(1, 0) = 0.0;
  result.camera_matrix.row(2) << 0.0, 0.0, 1.0;
  result.distortion.resize(5);
  for (int i = 0; i < 5; ++i) result.distortion[i] = dist.at<double>(i);
  if (options.zero_tangential) result.distortion[2] = result.distortion[3] = 0.0;
  if (!options.estimate_k3) result.distortion[4] = 0.0;
  result.intrinsics_std = Eigen::VectorXd::Zero(9);
  for (int i = 0; i < 9 && i < static_cast<int>(std_intrinsics.total()); ++i) {
    result.intrinsics_std[i] = std_intrinsics.at<double>(i);
  }
  result.rms_px = rms;

  FillViewPoses(per_view, rvecs, tvecs, &result);
  return result;
}

void WriteCameraCalibrationYaml(const std::string& path, const CameraCalibrationResult& result,
                                const CameraCalibrationOptions& options) {
  std::vector<std::string> inputs;
  for (const CalibrationView& v : result.views) inputs.push_back(v.path);
  CheckNotAnInput(path, inputs);
  VIPCAP_CHECK(result.image_width > 0 && result.image_height > 0, "calibration has no image size");
  VIPCAP_CHECK(result.distortion.size() == 5, "distortion must have 5 coefficients");

  cv::FileStorage fs(".yaml", cv::FileStorage::WRITE | cv::FileStorage::MEMORY |
                                  cv::FileStorage::FORMAT_YAML);
  fs.writeComment(" Camera intrinsics from `vipcap calib camera` (docs/camera-calibration.md);"
                  " readable as a capture's camera.yaml (datasets/formats/camera_yaml.h).");
  fs << "image_width" << result.image_width;
  fs << "image_height" << result.image_height;
  cv::Mat k(3, 3, CV_64F);
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) k.at<double>(r, c) = result.camera_matrix(r, c);
  }
  fs << "camera_matrix" << k;
  cv::Mat d(1, 5, CV_64F);
  for (int i = 0; i < 5; ++i) d.at<double>(0, i) = result.distortion[i];
  fs << "distortion_coefficients" << d;
  cv::Mat sd(1, 9, CV_64F);
  for (int i = 0; i < 9; ++i) sd.at<double>(0, i) = result.intrinsics_std[i];
  fs.writeComment(" 1-sigma of fx, fy, cx, cy, k1, k2, p1, p2, k3 (0: fixed)");
  fs << "intrinsics_std_deviations" << sd;
  fs.writeComment(" RMS reprojection error (px) over all corners, and per used view");
  fs << "rms" << result.rms_px;
  const std::vector<double> per_view = result.PerViewRmsPx();
  cv::Mat pv(static_cast<int>(per_view.size()), 1, CV_64F);
  for (size_t i = 0; i < per_view.size(); ++i) pv.at<double>(static_cast<int>(i)) = per_view[i];
  fs << "per_view_errors" << pv;
  fs << "board_kind" << options.BoardKindName();
  if (options.board == CalibrationBoardKind::kAprilTagGrid) {
    fs << "tag_family" << options.tag_family;
    fs << "min_tags" << options.min_tags;
    if (!options.tag_layout.empty()) {
      fs << "tag_layout" << options.tag_layout_source;
      fs << "num_tags" << static_cast<int>(options.tag_layout.size());
    } else {
      fs << "tag_cols" << options.tag_cols;
      fs << "tag_rows" << options.tag_rows;
      fs << "tag_size" << options.tag_size_m;
      fs << "tag_spacing" << options.tag_spacing_m;
      fs << "tag_first_id" << options.tag_first_id;
    }
  } else {
    fs << "board_width" << options.cols;
    fs << "board_height" << options.rows;
    fs << "square_size" << options.square_size_m;
  }
  fs << "fix_aspect_ratio" << static_cast<int>(options.fix_aspect_ratio);
  fs << "zero_tangential" << static_cast<int>(options.zero_tangential);
  fs << "estimate_k3" << static_cast<int>(options.estimate_k3);
  fs << "used_views" << "[";
  for (const std::string& n : result.UsedNames()) fs << n;
  fs << "]";
  fs << "rejected_views" << "[";
  for (const std::string& n : result.RejectedNames()) fs << n;
  fs << "]";
  fs.writeComment(" why each rejected view was rejected, in rejected_views order");
  fs << "rejection_reasons" << "[";
  for (const CalibrationView& v : result.views) {
    if (!v.board_found) fs << v.rejection;
  }
  fs << "]";
  WriteTextAtomically(path, fs.releaseAndGetString());
}

}  // namespace vipcap
