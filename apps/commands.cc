#include "apps/commands.h"

#include <cmath>
#include <cstdlib>

#include "core/error.h"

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

double FlagNumber(const std::string& flag, const std::string& text) {
  char* end = nullptr;
  const double v = std::strtod(text.c_str(), &end);
  if (text.empty() || end != text.c_str() + text.size() || !std::isfinite(v)) {
    throw InputError(flag, "'", text, "' is not a number");
  }
  return v;
}

}  // namespace vipcap::apps
