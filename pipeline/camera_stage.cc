// The camera stage (pipeline/camera_stage.h).
#include "pipeline/camera_stage.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <limits>
#include <map>
#include <sstream>

#include <Eigen/Geometry>
#include <Eigen/LU>

#include "core/error.h"
#include "core/gray_image.h"
#include "core/progress.h"
#include "core/rotation.h"
#include "core/similarity.h"
#include "vision/camera_smoothing.h"
#include "vision/frame_source.h"

namespace vipcap {
namespace {

namespace fs = std::filesystem;
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

void RequireVideoAndCamera(const Capture& capture) {
  if (!capture.video) {
    throw InputError(capture.ManifestPath(), "no video: the camera stage needs video frames");
  }
  if (capture.camera_intrinsics.empty()) {
    throw InputError(capture.ManifestPath(),
                     "no camera_intrinsics (camera.yaml): the camera stage needs K and distortion");
  }
}

// The capture's video frames: its frame files (video.frames) or its video file (video.file,
// whose frame count must be at least video.num_frames; InputError naming it otherwise).
FrameSource OpenCaptureFrames(const Capture& capture) {
  const CaptureVideo& video = *capture.video;
  if (!video.file.empty()) {
    return FrameSource::FromVideoFile(capture.Resolve(video.file), video.num_frames);
  }
  std::vector<std::string> paths;
  paths.reserve(video.num_frames);
  for (int f = 0; f < video.num_frames; ++f) paths.push_back(capture.VideoFramePath(f));
  return FrameSource::FromImageFiles(paths);
}

CameraTrajectoryFile EmptyTrajectory(const Capture& capture, const CameraIntrinsics& cam,
                                     const std::string& method) {
  CameraTrajectoryFile t;
  t.method = method;
  t.image_width = cam.image_width;
  t.image_height = cam.image_height;
  t.camera_matrix = cam.camera_matrix;
  t.distortion = cam.distortion;
  const int n = capture.video->num_frames;
  t.cam_from_world.assign(n, Eigen::Matrix4d::Identity());
  t.valid.assign(n, false);
  t.rms_px.assign(n, kNaN);
  t.num_tags.assign(n, 0);
  return t;
}

double RmsOfValid(const CameraTrajectoryFile& t) {
  double sum = 0.0;
  int n = 0;
  for (int f = 0; f < t.num_frames(); ++f) {
    if (t.valid[f] && std::isfinite(t.rms_px[f])) {
      sum += t.rms_px[f] * t.rms_px[f];
      ++n;
    }
  }
  return n > 0 ? std::sqrt(sum / n) : kNaN;
}

// The registered images of a COLMAP run as a trajectory in COLMAP's gauge (metric = false).
CameraTrajectoryFile ColmapTrajectory(const Capture& capture, const CameraIntrinsics& cam,
                                      const ColmapRunSummary& run,
                                      const std::map<std::string, int>& frame_by_name) {
  CameraTrajectoryFile t = EmptyTrajectory(capture, cam, "colmap");
  for (const auto& entry : run.model.images) {
    const ColmapImage& image = entry.second;
    auto it = frame_by_name.find(fs::path(image.name).generic_string());
    if (it == frame_by_name.end()) continue;  // an image in the folder that is no video frame
    t.valid[it->second] = true;
    t.cam_from_world[it->second] = image.cam_from_world().matrix();
  }
  t.metric = false;
  return t;
}

// world_from_colmap fitted to the frames valid in both, and how well it fits.
struct BoardAlignment {
  Similarity3 world_from_colmap;
  double rmse_m = 0.0;  // RMS of the aligned COLMAP centres against the board's (m)
  double path_m = 0.0;  // extent of the board's centres: twice the largest distance to their mean
  bool no_scale = false;  // the centres gave scale <= 0 (rmse_m = inf): the model is unusable
  // A twisted COLMAP model (docs/camera-trajectory.md, "COLMAP in the test process") fits the
  // board's centres to a large fraction of the path; a good one to millimetres.
  bool Twisted(const CameraStageOptions& o) const {
    return rmse_m > o.twisted_min_rmse_m && rmse_m > o.twisted_path_fraction * path_m;
  }
  std::string Disagreement() const {
    return StrCat("COLMAP's model disagrees with the board (Sim(3) RMSE ", rmse_m,
                  " m on a path of ", path_m, " m)");
  }
};

// world_from_colmap: rotation from the orientations, scale and translation from the centres.
// Umeyama on the centres alone (UmeyamaAlignment) leaves the rotation about the path's
// direction to noise when the camera moves along a nearly straight arc: measured 124 deg
// orientation error on a 2 s synthetic clip with a 2.9 cm centre fit. The orientations fix it:
// R_colmap = R_apriltag · R_S for every frame, so R_S is the chordal mean of R_apriltagᵀ R_colmap
// (SVD projection of their sum onto SO(3)); then, with y = R_S c_colmap,
// s = Σ (y − ȳ)·(c − c̄) / Σ |y − ȳ|² and T = c̄ − s ȳ. InputError naming capture.json when
// fewer than 3 frames are valid in both or their centres coincide; no_scale when s <= 0.
BoardAlignment AlignToBoard(const CameraTrajectoryFile& t, const CameraTrajectoryFile& tags,
                            const Capture& capture) {
  std::vector<Eigen::Vector3d> src, dst;
  Eigen::Matrix3d rotation_sum = Eigen::Matrix3d::Zero();
  for (int f = 0; f < t.num_frames(); ++f) {
    if (!t.valid[f] || !tags.valid[f]) continue;
    const Eigen::Matrix4d& a = t.cam_from_world[f];
    const Eigen::Matrix4d& b = tags.cam_from_world[f];
    src.push_back(CameraCentre(a));
    dst.push_back(CameraCentre(b));
    rotation_sum += b.topLeftCorner<3, 3>().transpose() * a.topLeftCorner<3, 3>();
  }
  if (src.size() < 3) {
    throw InputError(capture.ManifestPath(), "colmap: only ", src.size(),
                     " frames have both a COLMAP and an AprilTag pose (need >= 3 to align)");
  }
  BoardAlignment fit;
  Similarity3& sim = fit.world_from_colmap;
  sim.rotation = ProjectToSO3(rotation_sum);
  Eigen::Matrix3Xd S(3, src.size()), D(3, dst.size());
  for (size_t i = 0; i < src.size(); ++i) {
    S.col(i) = sim.rotation * src[i];
    D.col(i) = dst[i];
  }
  const Eigen::Vector3d y_mean = S.rowwise().mean(), c_mean = D.rowwise().mean();
  double extent = 0.0;
  for (int i = 0; i < D.cols(); ++i) extent = std::max(extent, (D.col(i) - c_mean).norm());
  fit.path_m = 2.0 * extent;
  const double spread = (S.colwise() - y_mean).squaredNorm();
  if (!(spread > 0.0)) {
    throw InputError(capture.ManifestPath(),
                     "colmap: the registered camera centres coincide (no scale to align)");
  }
  sim.scale = ((S.colwise() - y_mean).cwiseProduct(D.colwise() - c_mean)).sum() / spread;
  if (!(sim.scale > 0.0)) {  // as bad as a model gets: the caller may map again
    fit.rmse_m = std::numeric_limits<double>::infinity();
    fit.no_scale = true;
    return fit;
  }
  sim.translation = c_mean - sim.scale * y_mean;
  for (size_t i = 0; i < src.size(); ++i) S.col(i) = src[i];
  fit.rmse_m = AlignmentRmse(sim, S, D);
  return fit;
}

// COLMAP poses into the world: x_c = R x_colmap + t, x_colmap = (x_w − T)/s R_Sᵀ  ⇒
// R' = R R_Sᵀ, t' = s t − R' T; metric = true.
void ApplyAlignment(const Similarity3& world_from_colmap, CameraTrajectoryFile* t) {
  for (int f = 0; f < t->num_frames(); ++f) {
    if (!t->valid[f]) continue;
    const Eigen::Matrix4d a = t->cam_from_world[f];
    const Eigen::Matrix3d R = a.topLeftCorner<3, 3>() * world_from_colmap.rotation.transpose();
    const Eigen::Vector3d tr =
        world_from_colmap.scale * a.topRightCorner<3, 1>() - R * world_from_colmap.translation;
    Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
    m.topLeftCorner<3, 3>() = R;
    m.topRightCorner<3, 1>() = tr;
    t->cam_from_world[f] = m;
  }
  t->metric = true;
}

}  // namespace

const char* CameraMethodName(CameraMethod method) {
  return method == CameraMethod::kAprilTag ? "apriltag" : "colmap";
}

bool ParseCameraMethod(const std::string& name, CameraMethod* method) {
  if (name == "apriltag") {
    *method = CameraMethod::kAprilTag;
  } else if (name == "colmap") {
    *method = CameraMethod::kColmap;
  } else {
    return false;
  }
  return true;
}

bool CameraStageOptions::Check(std::string* problem) const {
  std::string p;
  if (!detector.Check(&p)) {
    if (problem) *problem = "detector: " + p;
    return false;
  }
  if (!board_pose.Check(&p)) {
    if (problem) *problem = "board_pose: " + p;
    return false;
  }
  if (!smoothing.Check(&p)) {
    if (problem) *problem = "smoothing: " + p;
    return false;
  }
  if (method == CameraMethod::kColmap) {
    if (!colmap.Check()) {
      if (problem) *problem = "colmap: invalid runner options";
      return false;
    }
    if (work_folder.empty()) {
      if (problem) *problem = "work_folder: required for colmap";
      return false;
    }
    if (colmap_retries < 0 || !(twisted_min_rmse_m >= 0.0) || !(twisted_path_fraction >= 0.0)) {
      if (problem) *problem = "colmap_retries, twisted_min_rmse_m, twisted_path_fraction: >= 0";
      return false;
    }
  }
  return true;
}

std::string CameraStageSummary::BriefReport() const {
  std::ostringstream s;
  s.precision(3);
  s << num_valid << "/" << num_frames << " frames valid";
  if (std::isfinite(rms_px)) s << ", RMS " << rms_px << " px";
  if (colmap_registered > 0) {
    s << ", " << colmap_registered << " registered by COLMAP";
    if (colmap_mapper_runs > 1) s << " (best of " << colmap_mapper_runs << " mapper runs)";
  }
  if (std::isfinite(alignment_rmse_m)) {
    s << ", Sim(3) to AprilTag over " << apriltag_valid << " frames: RMSE " << alignment_rmse_m
      << " m, scale " << alignment_scale;
  }
  if (!smoothing.empty()) s << "; " << smoothing;
  if (!note.empty()) s << "; " << note;
  return s.str();
}

UnalignedTrajectoryError CompareUnaligned(const CameraTrajectoryFile& trajectory,
                                          const std::vector<Eigen::Matrix4d>& reference) {
  UnalignedTrajectoryError e;
  double sum_p = 0.0, sum_r = 0.0;
  const int n = std::min<int>(trajectory.num_frames(), static_cast<int>(reference.size()));
  for (int f = 0; f < n; ++f) {
    if (!trajectory.valid[f] || !reference[f].allFinite()) continue;
    const Eigen::Matrix4d& a = trajectory.cam_from_world[f];
    const Eigen::Matrix4d& b = reference[f];
    const Eigen::Vector3d c = CameraCentre(a);
    const Eigen::Vector3d c_ref = CameraCentre(b);
    const Eigen::Matrix3d dR = a.topLeftCorner<3, 3>() * b.topLeftCorner<3, 3>().transpose();
    const double p = (c - c_ref).norm();
    const double r = Eigen::AngleAxisd(Eigen::Quaterniond(dR).normalized()).angle() * 180.0 / M_PI;
    sum_p += p * p;
    sum_r += r * r;
    e.ate_max_m = std::max(e.ate_max_m, p);
    e.rotation_max_deg = std::max(e.rotation_max_deg, r);
    ++e.frames;
  }
  if (e.frames == 0) {
    e.ate_rmse_m = e.ate_max_m = e.rotation_rmse_deg = e.rotation_max_deg = kNaN;
  } else {
    e.ate_rmse_m = std::sqrt(sum_p / e.frames);
    e.rotation_rmse_deg = std::sqrt(sum_r / e.frames);
  }
  return e;
}

CameraTrajectoryFile RunAprilTagTrajectory(const Capture& capture,
                                           const CameraStageOptions& options, bool quiet) {
  RequireVideoAndCamera(capture);
  if (capture.board.empty()) {
    throw InputError(capture.ManifestPath(),
                     "no board (board.json): --method apriltag needs an AprilTag board; use "
                     "--method colmap");
  }
  const CameraIntrinsics cam = ReadCaptureCamera(capture);
  const Board board = ReadCaptureBoard(capture);
  BoardLayout layout;
  for (const BoardTag& tag : board.tags) layout[tag.id] = tag.corners_in_board;
  AprilTagDetectorOptions detector_options = options.detector;
  detector_options.family = board.family;
  AprilTagDetector detector(detector_options);

  CameraTrajectoryFile t = EmptyTrajectory(capture, cam, "apriltag");
  FrameSource frames = OpenCaptureFrames(capture);
  const int n = t.num_frames();
  Progress progress("camera", n, quiet);
  for (int f = 0; f < n; ++f) {
    const GrayImage gray = frames.ReadGrayOrThrow(f);  // InputError naming the file and frame
    if (gray.width != cam.image_width || gray.height != cam.image_height) {
      throw InputError(frames.FramePath(f), "frame ", f, ": image is ", gray.width, "x",
                       gray.height, " but camera.yaml says ", cam.image_width, "x",
                       cam.image_height);
    }
    const BoardPose pose = EstimateBoardPose(detector.Detect(gray), layout, cam.camera_matrix,
                                             cam.distortion, options.board_pose);
    t.num_tags[f] = pose.num_tags;
    if (pose.valid) {
      t.valid[f] = true;
      t.cam_from_world[f] = pose.cam_from_world;
      t.cam_from_world[f].row(3) << 0, 0, 0, 1;
      t.rms_px[f] = pose.rms_reprojection_px;
    }
    progress.Update(f + 1);
  }
  progress.Finish();
  return t;
}

namespace {

// A board mounted level ("up" in board.json): the trajectory turned from the board's frame into
// one whose +y is up (the smallest rotation taking `up` to +y; about x where they are opposite),
// so that it is F^G up to a heading the video-heading stage does not need. Invalid frames keep
// the identity.
void TurnBoardTrajectoryUp(const Board& board, CameraTrajectoryFile* t) {
  if (!board.up_in_board) return;
  const Eigen::Vector3d up = *board.up_in_board;
  const Eigen::Matrix3d world_from_board =
      up.dot(Eigen::Vector3d::UnitY()) < -1.0 + 1e-12
          ? Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitX()).toRotationMatrix()
          : Eigen::Quaterniond::FromTwoVectors(up, Eigen::Vector3d::UnitY()).toRotationMatrix();
  Eigen::Matrix4d board_from_world = Eigen::Matrix4d::Identity();
  board_from_world.topLeftCorner<3, 3>() = world_from_board.transpose();
  for (int f = 0; f < t->num_frames(); ++f) {
    if (t->valid[f]) t->cam_from_world[f] = t->cam_from_world[f] * board_from_world;
  }
  t->gravity_aligned = true;
}

}  // namespace

CameraStageOutput RunCameraStage(const Capture& capture, const CameraStageOptions& options,
                                 bool quiet) {
  std::string problem;
  VIPCAP_CHECK(options.Check(&problem), "camera stage options: ", problem);
  RequireVideoAndCamera(capture);
  CameraStageOutput out;
  CameraStageSummary& s = out.summary;
  s.alignment_rmse_m = kNaN;
  s.alignment_scale = kNaN;

  if (options.method == CameraMethod::kAprilTag) {
    out.trajectory = RunAprilTagTrajectory(capture, options, quiet);
    s.apriltag_valid = out.trajectory.num_valid();
    if (options.smoothing.enabled && s.apriltag_valid >= 2) {
      CameraSmoothingSummary smoothing;
      const std::vector<Eigen::Matrix4d> smoothed =
          SmoothCameraTrajectory(out.trajectory.cam_from_world, out.trajectory.valid,
                                 capture.video_rate_hz, options.smoothing, &smoothing);
      for (int f = 0; f < out.trajectory.num_frames(); ++f) {  // invalid frames stay invalid
        if (out.trajectory.valid[f]) out.trajectory.cam_from_world[f] = smoothed[f];
      }
      s.smoothing = smoothing.BriefReport();
    }
  } else {
    const CameraIntrinsics cam = ReadCaptureCamera(capture);
    ColmapRunnerOptions colmap = options.colmap;
    colmap.quiet = colmap.quiet || quiet;
    colmap.known_intrinsics = ColmapIntrinsicsFromOpenCv(
        cam.camera_matrix,
        std::vector<double>(cam.distortion.data(), cam.distortion.data() + cam.distortion.size()));
    // COLMAP reads image files: frame files are used where they are; a video file's frames
    // are first exported as PNGs into <work_folder>/images.
    std::string image_folder;
    std::map<std::string, int> frame_by_name;  // image name relative to image_folder → frame
    if (!capture.video->file.empty()) {
      image_folder = (fs::path(options.work_folder) / "images").string();
      std::error_code ec;
      if (fs::exists(image_folder, ec) && !fs::is_empty(image_folder, ec)) {
        throw InputError(image_folder, "already holds files; use an empty work folder");
      }
      Progress::Message("camera", StrCat("exporting video frames to ", image_folder), quiet);
      FrameSource frames = OpenCaptureFrames(capture);
      frames.ExportFrames(image_folder);
      for (int f = 0; f < capture.video->num_frames; ++f) {
        frame_by_name[FrameSource::ExportedFrameName(f)] = f;
      }
    } else {
      image_folder = fs::path(capture.VideoFramePath(0)).parent_path().string();
      for (int f = 0; f < capture.video->num_frames; ++f) {
        frame_by_name[fs::path(capture.VideoFramePath(f)).lexically_relative(image_folder)
                          .generic_string()] = f;
      }
    }
    ColmapRunSummary run = RunColmap(image_folder, options.work_folder, colmap);
    CameraTrajectoryFile t = ColmapTrajectory(capture, cam, run, frame_by_name);
    s.colmap_mapper_runs = 1;
    if (!capture.board.empty()) {
      const CameraTrajectoryFile tags = RunAprilTagTrajectory(capture, options, quiet);
      s.apriltag_valid = tags.num_valid();
      BoardAlignment fit = AlignToBoard(t, tags, capture);
      // A twisted model: the mapper again on the same database with other random seeds (another
      // initial pair); the best fit to the board is kept (docs/camera-trajectory.md).
      // Retry k: random seed + k and the initial pair's angle × 2^k up to 16° (COLMAP's
      // default), so that both the RANSAC draws and the pairs admitted change (a database whose
      // mapping stays twisted over three seeds at one angle was seen). A retry whose mapper
      // fails is skipped.
      for (int retry = 1; fit.Twisted(options) && retry <= options.colmap_retries; ++retry) {
        ColmapRunnerOptions again = colmap;
        again.random_seed = colmap.random_seed + retry;
        again.init_min_tri_angle_deg =
            std::min(colmap.init_min_tri_angle_deg * std::pow(2.0, retry),
                     std::max(colmap.init_min_tri_angle_deg, 16.0));
        Progress::Message("camera", StrCat(fit.Disagreement(), ": mapping again with random seed ",
                                           again.random_seed, ", initial pair angle ",
                                           again.init_min_tri_angle_deg, " deg"),
                          quiet);
        ++s.colmap_mapper_runs;
        try {
          ColmapRunSummary rerun = RemapColmap(image_folder, options.work_folder, run,
                                               StrCat("retry", retry), again);
          CameraTrajectoryFile t2 = ColmapTrajectory(capture, cam, rerun, frame_by_name);
          const BoardAlignment fit2 = AlignToBoard(t2, tags, capture);
          if (fit2.rmse_m < fit.rmse_m) {
            run = std::move(rerun);
            t = std::move(t2);
            fit = fit2;
          }
        } catch (const Error& e) {
          Progress::Message("camera", StrCat("retry ", retry, " failed: ", e.what()), quiet);
        }
      }
      if (fit.no_scale) {
        throw InputError(capture.ManifestPath(), "colmap: the COLMAP and AprilTag centres do not "
                         "agree (scale <= 0) in any of ", s.colmap_mapper_runs, " mapper runs");
      }
      s.alignment_rmse_m = fit.rmse_m;
      s.alignment_scale = fit.world_from_colmap.scale;
      if (fit.Twisted(options)) {
        s.note = StrCat("warning: ", fit.Disagreement(), " after ", s.colmap_mapper_runs,
                        " mapper runs: likely a twisted reconstruction; re-run with a fresh "
                        "--work folder");
        Progress::Message("camera", s.note, /*quiet=*/false);  // a warning: even when quiet
      }
      ApplyAlignment(fit.world_from_colmap, &t);
    } else {
      s.note = "not metric: poses in COLMAP's gauge (no board to align to)";
    }
    s.colmap_report = run.BriefReport();
    s.colmap_registered = t.num_valid();
    out.trajectory = std::move(t);
  }
  if (!capture.board.empty() && out.trajectory.metric) {  // AprilTag, or COLMAP aligned to it
    TurnBoardTrajectoryUp(ReadCaptureBoard(capture), &out.trajectory);
  }
  s.num_frames = out.trajectory.num_frames();
  s.num_valid = out.trajectory.num_valid();
  s.rms_px = RmsOfValid(out.trajectory);
  if (s.num_valid == 0) {
    throw InputError(capture.ManifestPath(), "no valid camera pose in any of the ", s.num_frames,
                     " frames (", CameraMethodName(options.method), ")");
  }
  return out;
}

}  // namespace vipcap
