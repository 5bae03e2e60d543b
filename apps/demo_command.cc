// vipcap demo: what `make demo` runs on a fresh clone — a synthetic two-person capture through
// the whole pipeline and the SOP / SIP / fusion comparison table (pipeline/demo.h).
#include <cstdio>
#include <memory>

#include "apps/commands.h"
#include "pipeline/demo.h"

namespace vipcap::apps {
namespace {

int RunDemoCommand(const DemoOptions& options) {
  const DemoReport report = RunDemo(options);
  std::printf("vipcap demo — %d IMU wearers + %d bystanders, %s, %.0f s, %dx%d, camera %s\n\n",
              options.people, options.bystanders, options.motion.c_str(), options.seconds,
              options.image_width, options.image_height, options.camera.c_str());
  std::printf("%s\n", report.FormatTable().c_str());
  std::printf("3DPW protocol in the camera frame (root-aligned MPJPE, per-frame Procrustes), SIP's\n"
              "segment angular error, jitter of the joints in the camera frame (it includes the per-frame\n"
              "noise of the camera poses), camera error after Sim(3) alignment.\n");
  std::printf("capture %s, work folder %s (result.npz, report.json), %s/demo_report.json; %.0f s\n",
              report.capture_folder.c_str(), report.work_folder.c_str(), options.out.c_str(),
              report.total_s);
  return 0;
}

}  // namespace

void RegisterDemoCommand(CLI::App& app, CommandRegistry& registry) {
  CLI::App* demo = app.add_subcommand(
      "demo", "Synthetic two-person capture through the whole pipeline: SOP vs SIP vs fusion");
  auto o = std::make_shared<DemoOptions>();
  demo->add_option("--out", o->out, "Output folder")->capture_default_str();
  demo->add_option("--motion", o->motion, "Motion: builtin:NAME, AMASS .npz or .bvh")
      ->capture_default_str();
  demo->add_option("--seconds", o->seconds, "Capture length (s)")
      ->capture_default_str()
      ->check(CLI::Range(1.0, 600.0));
  demo->add_option("--people", o->people, "IMU wearers")->capture_default_str();
  demo->add_option("--bystanders", o->bystanders, "People without IMUs")->capture_default_str();
  demo->add_option("--width", o->image_width, "Image width (px)")->capture_default_str();
  demo->add_option("--height", o->image_height, "Image height (px)")->capture_default_str();
  demo->add_option("--seed", o->seed, "Random seed")->capture_default_str();
  demo->add_option("--camera", o->camera, "Camera source: apriltag, colmap or reference")
      ->capture_default_str();
  demo->add_option("--config", o->config, "Run configuration JSON (vipcap run --print-config)");
  demo->add_flag("--quiet", o->quiet, "No progress on stderr");
  demo->callback([&registry, o] { registry.Select([=] { return RunDemoCommand(*o); }); });
}

}  // namespace vipcap::apps
