// vipcap run: the whole pipeline on a capture folder (docs/pipeline.md).
#include <iostream>
#include <memory>

#include "apps/commands.h"
#include "core/error.h"
#include "pipeline/run_pipeline.h"

namespace vipcap::apps {
namespace {

struct RunArgs {
  std::string capture, out, camera, config, trajectory;
  bool print_config = false, force = false, overlay = false, quiet = false;
};

int RunRun(const RunArgs& a) {
  RunConfig config = a.config.empty() ? RunConfig() : ReadRunConfig(a.config);
  if (!a.camera.empty() && !ParseRunCameraSource(a.camera, &config.camera)) {
    throw InputError("--camera", "'", a.camera, "' must be apriltag, colmap, given or reference");
  }
  if (!a.trajectory.empty()) config.trajectory = a.trajectory;
  std::string problem;
  if (!config.Check(&problem)) throw InputError(a.config.empty() ? "vipcap run" : a.config, problem);
  if (a.print_config) {
    std::cout << "# vipcap run configuration (JSON keys; a --config file overrides any of them)\n"
              << DescribeRunConfig(config) << "\n# as JSON:\n"
              << RunConfigToJson(config).dump(2) << "\n";
    return 0;
  }
  if (a.capture.empty()) throw InputError("vipcap run", "CAPTURE is required");
  if (a.out.empty()) throw InputError("vipcap run", "--out is required");
  ThrowIfNotACapture(a.capture);
  RunOptions options;
  options.out = a.out;
  options.force = a.force;
  options.overlay = a.overlay;
  options.quiet = a.quiet;
  const RunReport report = RunPipeline(a.capture, config, options);
  for (const RunStageReport& s : report.stages) {
    std::cout << s.name << (s.reused ? " (reused)" : "") << ": " << s.brief << "\n";
  }
  std::cout << "wrote " << report.result_path << ", " << report.report_path << " in "
            << report.total_s << " s\n";
  return 0;
}

}  // namespace

void RegisterRunCommand(CLI::App& app, CommandRegistry& registry) {
  CLI::App* cmd = app.add_subcommand(
      "run", "The whole pipeline: camera, SIP per wearer, association, fusion -> result.npz");
  auto a = std::make_shared<RunArgs>();
  cmd->add_option("CAPTURE", a->capture, "Capture folder (or its capture.json)");
  cmd->add_option("--out", a->out, "Work folder: every stage's output, result.npz, report.json");
  cmd->add_option("--camera", a->camera,
                  "Camera source: apriltag (default), colmap, given (--trajectory), reference");
  cmd->add_option("--trajectory", a->trajectory, "--camera given: a camera_trajectory.json");
  cmd->add_option("--config", a->config, "JSON configuration (see --print-config)");
  cmd->add_flag("--print-config", a->print_config, "Print every option with its value and exit");
  cmd->add_flag("--force", a->force, "Recompute every stage (ignore stages.json)");
  cmd->add_flag("--overlay", a->overlay,
                "Also write overlay/overlay.avi (fitted bodies over the frames) and residuals.png");
  cmd->add_flag("--quiet", a->quiet, "No progress on stderr");
  cmd->callback([&registry, a] { registry.Select([=] { return RunRun(*a); }); });
}

}  // namespace vipcap::apps
