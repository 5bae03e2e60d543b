// vipcap camera: the camera trajectory of a capture from its AprilTag board or from COLMAP
// (docs/camera-trajectory.md, "Trajectory file and `vipcap camera`").
#include <filesystem>
#include <iostream>
#include <memory>

#include "apps/commands.h"
#include "core/error.h"
#include "core/file_util.h"
#include "core/progress.h"
#include "datasets/formats/capture.h"
#include "datasets/eval/evaluation.h"
#include "datasets/formats/result.h"
#include "pipeline/camera_stage.h"
#include "pipeline/camera_trajectory_io.h"

namespace vipcap::apps {
namespace {

struct CameraArgs {
  std::string capture, out, method = "apriltag", work, colmap = "colmap";
  int min_tags = 2;
  double decimate = 0.0;  // AprilTagDetectorOptions: 0 = auto
  bool quiet = false;
  bool no_smoothing = false;
};

int RunCamera(const CameraArgs& a) {
  CameraStageOptions options;
  if (!ParseCameraMethod(a.method, &options.method)) {
    throw InputError("--method", "'", a.method, "' must be apriltag or colmap");
  }
  options.board_pose.min_tags = a.min_tags;
  options.detector.decimate = a.decimate;
  options.smoothing.enabled = !a.no_smoothing;
  options.colmap.colmap = a.colmap;
  options.work_folder = a.work.empty() ? a.out + "/colmap" : a.work;
  std::string problem;
  if (!options.Check(&problem)) throw InputError("vipcap camera", "invalid options: ", problem);

  const Capture capture = ReadCapture(a.capture);
  std::vector<std::string> inputs = {capture.ManifestPath()};
  for (const std::string* p : {&capture.camera_intrinsics, &capture.board, &capture.reference}) {
    if (!p->empty()) inputs.push_back(capture.Resolve(*p));
  }
  if (capture.video && !capture.video->frames.empty()) {
    for (int f = 0; f < capture.video->num_frames; ++f) inputs.push_back(capture.VideoFramePath(f));
  }
  const std::string out_path = a.out + "/camera_trajectory.json";
  CheckNotAnInput(out_path, inputs);
  std::error_code ec;
  std::filesystem::create_directories(a.out, ec);
  if (ec || !std::filesystem::is_directory(a.out)) {
    throw InputError("--out", a.out, ": cannot create the folder", ec ? ": " + ec.message() : "");
  }

  const CameraStageOutput output = RunCameraStage(capture, options, a.quiet);
  WriteCameraTrajectory(out_path, output.trajectory);
  if (!output.summary.colmap_report.empty()) {
    Progress::Message("camera", "COLMAP: " + output.summary.colmap_report, a.quiet);
  }
  std::cout << output.trajectory.method << ": " << output.summary.BriefReport() << " -> "
            << out_path << "\n";

  if (!capture.reference.empty()) {
    const Result ref = ReadResult(capture.Resolve(capture.reference));
    if (static_cast<int>(ref.cam_poses.size()) == output.trajectory.num_frames()) {
      const bool sim3 = !output.trajectory.metric;
      const CameraTrajectoryMetrics m = CameraTrajectoryError(
          CameraTrajectoryFromCamFromWorld(output.trajectory.cam_from_world, output.trajectory.valid),
          CameraTrajectoryFromCamFromWorld(ref.cam_poses, {}), sim3);
      std::cout << "vs reference:";
      if (output.trajectory.metric) {
        // Metric poses are in the world frame: the unaligned error is what the fusion sees.
        const UnalignedTrajectoryError d = CompareUnaligned(output.trajectory, ref.cam_poses);
        std::cout << " unaligned (" << d.frames << " frames) ATE RMSE " << d.ate_rmse_m
                  << " m, rotation RMSE " << d.rotation_rmse_deg << " deg;";
      }
      if (m.ok) {
        std::cout << " " << (sim3 ? "Sim(3)" : "SE(3)") << "-aligned (" << m.frames.used
                  << " frames) ATE RMSE " << m.ate_rmse_m << " m, rotation RMSE "
                  << m.rotation_error_rmse_deg << " deg";
      }
      std::cout << "\n";
    } else if (!ref.cam_poses.empty()) {
      std::cout << "reference has " << ref.cam_poses.size() << " camera poses for "
                << output.trajectory.num_frames() << " frames: not compared\n";
    }
  }
  return 0;
}

}  // namespace

void RegisterCameraCommand(CLI::App& app, CommandRegistry& registry) {
  CLI::App* cmd = app.add_subcommand(
      "camera", "Camera trajectory of a capture (AprilTag board or COLMAP): camera_trajectory.json");
  auto a = std::make_shared<CameraArgs>();
  cmd->add_option("CAPTURE", a->capture, "Capture folder (or its capture.json)")->required();
  cmd->add_option("--out", a->out, "Output folder: camera_trajectory.json")->required();
  cmd->add_option("--method", a->method, "apriltag (needs board.json) or colmap")
      ->capture_default_str();
  cmd->add_option("--work", a->work, "COLMAP work folder (default OUT/colmap; must not hold a run)");
  cmd->add_option("--colmap", a->colmap, "COLMAP executable")->capture_default_str();
  cmd->add_option("--min-tags", a->min_tags, "Tags a frame needs for a pose")
      ->capture_default_str()
      ->check(CLI::Range(1, 1000));
  cmd->add_option("--decimate", a->decimate, "AprilTag quad decimation (1 = full resolution, 0 = auto: 1 below 480 px, else 2)")
      ->capture_default_str()
      ->check(CLI::Range(0.0, 8.0));
  cmd->add_flag("--no-smoothing", a->no_smoothing,
                "AprilTag: keep the per-frame board poses (no smoothing in time)");
  cmd->add_flag("--quiet", a->quiet, "No progress on stderr");
  cmd->callback([&registry, a] { registry.Select([=] { return RunCamera(*a); }); });
}

}  // namespace vipcap::apps
