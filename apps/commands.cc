#include "apps/commands.h"

namespace vipcap::apps {

void RegisterAllCommands(CLI::App& app, CommandRegistry& registry) {
  RegisterBodyCommands(app, registry);
  RegisterDemoCommand(app, registry);
  RegisterSynthCommand(app, registry);
  RegisterEvalCommand(app, registry);
  RegisterImuCommands(app, registry);
  RegisterPriorCommands(app, registry);
  RegisterSipCommand(app, registry);
  RegisterBenchCommands(app, registry);
  RegisterCalibCommands(app, registry);
  RegisterCameraCommand(app, registry);
  RegisterAssociateCommand(app, registry);
  RegisterRunCommand(app, registry);
  RegisterCaptureCommands(app, registry);
}

}  // namespace vipcap::apps
