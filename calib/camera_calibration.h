// Camera intrinsic calibration from views of a planar board — a chessboard or a grid of
// AprilTags — in photos or video files (`vipcap calib camera`, docs/camera-calibration.md).
//
// Pipeline: each view is read as 8-bit grey (an image file, or a sampled frame of a video file
// through vision/frame_source.h). Chessboard: cv::findChessboardCorners finds the cols × rows
// inner corners, cv::cornerSubPix refines them. AprilTag grid: vision/apriltag_detector.h
// finds the tags; every detected tag of the board contributes its four corners, so a partly
// hidden or partly out-of-frame board still counts (at least min_tags tags). Views where the
// board is not found are rejected and named in the result with the reason (data quality: never
// an exception). cv::calibrateCamera
// (Zhang's method + Levenberg–Marquardt over all views) then estimates
//
//   K = [fx 0 cx; 0 fy cy; 0 0 1] (px),   distortion (k1, k2, p1, p2, k3) in OpenCV's model,
//
// and one cam_from_board pose per used view. Pixel coordinates are OpenCV's: (0, 0) is the
// centre of the top-left pixel (docs/capture-format.md, "Frames, units and time").
//
// Errors: a path that does not exist, a folder without images, a file that does not decode,
// or an image whose size differs from the first one throw InputError naming the file; too few
// views with a board throws Error naming every rejected view.
//
// This header is OpenCV-free so that apps/ can include it; OpenCV stays inside calib/*.cc.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <array>
#include <functional>
#include <map>
#include <string>
#include <vector>

namespace vipcap {

enum class CalibrationBoardKind {
  kChessboard,    // black/white squares; corners found by cv::findChessboardCorners
  kAprilTagGrid,  // AprilTags (a grid, or any planar layout, docs/capture-format.md
                  // "AprilTag board"); corners from vision/apriltag_detector.h
};

// Tag id → its four corners in the board frame (m), libapriltag's corner order
// (datasets/formats/board.h): the same map as vision/board_pose.h's BoardLayout.
using CalibrationTagLayout = std::map<int, std::array<Eigen::Vector3d, 4>>;

struct CameraCalibrationOptions {
  CalibrationBoardKind board = CalibrationBoardKind::kChessboard;
  // Chessboard (board = kChessboard):
  int cols = 9;                   // inner corners along a board row (squares per row − 1), ≥ 2
  int rows = 6;                   // inner corners along a board column (squares − 1), ≥ 2
  double square_size_m = 0.025;   // m, side of one square, in (0, 1] (25 mm is 0.025)
  // AprilTag grid (board = kAprilTagGrid): tag_cols × tag_rows tags, ids row-major from
  // tag_first_id, laid out as datasets/formats/board.h's BoardGrid (origin at the top-left corner of
  // the top-left tag, x along a row, y down the columns, z = 0 the board plane) — unless
  // tag_layout is given (e.g. read from a board.json), which then replaces the grid.
  std::string tag_family = "tag36h11";  // libapriltag family (vision/apriltag_family.h)
  int tag_cols = 6;                     // tags per row, ≥ 1
  int tag_rows = 6;                     // tags per column, ≥ 1
  double tag_size_m = 0.0;              // m, edge of a tag's outer black square, in (0, 1]
  double tag_spacing_m = 0.0;           // m, gap between neighbouring tags (edge to edge), ≥ 0
                                        // (Kalibr's tagSpacing is this gap / tag_size_m)
  int tag_first_id = 0;                 // id of the top-left tag, ≥ 0
  CalibrationTagLayout tag_layout;      // explicit layout; all corners on z = 0 (planar board)
  std::string tag_layout_source;        // where tag_layout came from ("board.json"), messages
  int min_tags = 4;                     // tags a view needs to be used, ≥ 1 (4 tags: 16 points)
  bool fix_aspect_ratio = false;  // estimate one focal length: fx = fy (CALIB_FIX_ASPECT_RATIO)
  bool zero_tangential = false;   // p1 = p2 = 0 (CALIB_ZERO_TANGENT_DIST)
  bool estimate_k3 = false;       // estimate k3 too; off: k3 = 0 (CALIB_FIX_K3, see the doc)
  int refine_half_window_px = 11;  // px, cornerSubPix half window (11 → 23×23); 0: no refining
  int min_views = 3;               // views with a found board needed, ≥ 2

  // On failure returns false and says which field (and, for a unit slip, what was meant).
  bool Check(std::string* problem = nullptr) const;
  // "chessboard 9×6 inner corners, 25 mm squares" / "AprilTag grid 6×5 tag36h11, 40 mm tags,
  // 10 mm gaps" / "AprilTag board board.json (30 tag36h11 tags)".
  std::string BoardDescription() const;
  // "chessboard" / "apriltag-grid" (the YAML's board_kind, the CLI's --board).
  std::string BoardKindName() const;
};

// Board corners in the board frame F^board (m): the chessboard's plane is z = 0, corner
// (i, j) (i along a row, j down the columns) at (i·s, j·s, 0), in findChessboardCorners' order.
std::vector<Eigen::Vector3d> ChessboardCornersInBoard(const CameraCalibrationOptions& options);

// The AprilTag board's tags: options.tag_layout if not empty, else the grid (tag centre of row
// r, column c at ((c + ½) pitch − gap/2, (r + ½) pitch − gap/2, 0), pitch = size + gap, as
// datasets/formats/board.h's MakeGridBoard).
CalibrationTagLayout AprilTagBoardLayout(const CameraCalibrationOptions& options);

// One view to examine: an image file, or one frame of a video file.
struct CalibrationImage {
  std::string path;      // the image or video file as given
  int video_frame = -1;  // ≥ 0: this frame of the video `path`; −1: `path` is an image
  std::string name;      // "left01.jpg" / "calib.avi#frame 120", for messages and the YAML
};

struct CalibrationInputOptions {
  int video_every = 0;   // frames, use every N-th frame of a video (0: automatic, see below)
  int max_video_views = 40;  // per video, at most this many frames, ≥ 1
  bool Check(std::string* problem = nullptr) const;
};

struct CalibrationView {
  std::string path;             // the image or video file as given
  int video_frame = -1;         // ≥ 0: the frame of the video `path`
  std::string name;             // file name (no folders), "calib.avi#frame 120" for a video
  bool board_found = false;     // false: rejected (see `rejection`)
  std::string rejection;        // why it was rejected; empty when used
  int num_tags = 0;             // AprilTag board: tags of the board detected
  // px, refined, in board order (chessboard) / tag by tag, 4 corners each (AprilTags); empty
  // if rejected.
  std::vector<Eigen::Vector2d> corners_in_image;
  std::vector<Eigen::Vector3d> corners_in_board;  // m, the board points of corners_in_image
  // Filled for used views after calibration:
  double rms_px = 0.0;  // sqrt(mean over its corners of ‖reprojection error‖²)
  Eigen::Isometry3d cam_from_board = Eigen::Isometry3d::Identity();  // metres
};

struct CameraCalibrationResult {
  int image_width = 0;                                          // px
  int image_height = 0;                                         // px
  Eigen::Matrix3d camera_matrix = Eigen::Matrix3d::Identity();  // K (px)
  Eigen::VectorXd distortion = Eigen::VectorXd::Zero(5);        // k1, k2, p1, p2, k3
  // 1σ of fx, fy, cx, cy, k1, k2, p1, p2, k3 (px / dimensionless) from calibrateCamera's
  // covariance; 0 for fixed parameters. A statistic of the fit, not a bound on the error.
  Eigen::VectorXd intrinsics_std = Eigen::VectorXd::Zero(9);
  double rms_px = 0.0;  // sqrt(mean over all used corners of ‖reprojection error‖²)
  std::vector<CalibrationView> views;  // every input image, in input order

  int num_used() const;
  std::vector<std::string> UsedNames() const;
  std::vector<std::string> RejectedNames() const;
  std::vector<double> PerViewRmsPx() const;  // used views, in order
  // "13/13 views, RMS 0.41 px, fx 536.1 fy 536.0 cx 342.4 cy 235.5 px, k1 -0.27 ...".
  std::string BriefReport() const;
};

// Expands inputs into image files: a file is taken as is; a folder contributes its *.png,
// *.jpg, *.jpeg, *.bmp, *.tif, *.tiff, *.pgm, *.ppm (any case), sorted by name, not recursing.
// InputError for a path that does not exist or a folder without images; Error if none at all.
std::vector<std::string> ListCalibrationImages(const std::vector<std::string>& inputs);

// Expands inputs into views: image files and folders as ListCalibrationImages; a video file
// (vision/frame_source.h IsVideoFileName: .avi, .mp4, .mov, .mkv, …) contributes frames
// 0, N, 2N, … with N = input.video_every, or, when that is 0, N = ceil(frames /
// max_video_views) (so the whole video is spread over at most max_video_views views); if
// more than max_video_views frames remain they are thinned evenly to max_video_views. The
// video is decoded once here to count its frames. InputError for a path that does not exist,
// a folder without images or a video that does not open; Error if !input.Check().
std::vector<CalibrationImage> ListCalibrationViews(const std::vector<std::string>& inputs,
                                                   const CalibrationInputOptions& input = {});

// Called after each view is examined: (index, total, the view so far).
using CalibrationProgress = std::function<void(int, int, const CalibrationView&)>;

// Detects the board in every view and calibrates (see the top of this file). Throws Error if
// !options.Check(); InputError for an unreadable image or video frame (naming it) or one whose
// size differs from the first; Error when fewer than options.min_views views have a board
// (the message names them).
CameraCalibrationResult CalibrateCamera(const std::vector<CalibrationImage>& views,
                                        const CameraCalibrationOptions& options,
                                        const CalibrationProgress& progress = {});
// The same for image files (each path a view named by its file name).
CameraCalibrationResult CalibrateCameraFromImages(const std::vector<std::string>& image_paths,
                                                  const CameraCalibrationOptions& options,
                                                  const CalibrationProgress& progress = {});

// Writes the result as OpenCV FileStorage YAML that datasets/formats/camera_yaml.h reads back as a
// capture's camera.yaml (image_width, image_height, camera_matrix, distortion_coefficients as
// float64 matrices), plus rms, per_view_errors, the board and the used/rejected view names
// (with each rejection's reason).
// Atomic (a temp file renamed over `path`). Throws InputError if `path` is one of the views'
// images: an input is never overwritten.
void WriteCameraCalibrationYaml(const std::string& path, const CameraCalibrationResult& result,
                                const CameraCalibrationOptions& options);

}  // namespace vipcap
