// Subcommand registration. Each command file defines Register<Name>Command(parent, registry),
// which adds a CLI11 subcommand whose callback stores the function to run after parsing.
#pragma once

#include <CLI/CLI.hpp>
#include <functional>
#include <string>

namespace vipcap::apps {

class CommandRegistry {
 public:
  // Called from a subcommand's parse callback: remembers what to run.
  void Select(std::function<int()> run) { run_ = std::move(run); }
  int Run() const { return run_ ? run_() : 0; }

 private:
  std::function<int()> run_;
};

void RegisterAllCommands(CLI::App& app, CommandRegistry& registry);

// One per command file.
void RegisterBodyCommands(CLI::App& app, CommandRegistry& registry);
void RegisterDemoCommand(CLI::App& app, CommandRegistry& registry);
void RegisterSynthCommand(CLI::App& app, CommandRegistry& registry);
void RegisterEvalCommand(CLI::App& app, CommandRegistry& registry);
void RegisterImuCommands(CLI::App& app, CommandRegistry& registry);
void RegisterPriorCommands(CLI::App& app, CommandRegistry& registry);
void RegisterSipCommand(CLI::App& app, CommandRegistry& registry);
void RegisterBenchCommands(CLI::App& app, CommandRegistry& registry);
void RegisterCalibCommands(CLI::App& app, CommandRegistry& registry);
void RegisterCameraCommand(CLI::App& app, CommandRegistry& registry);
void RegisterAssociateCommand(CLI::App& app, CommandRegistry& registry);
void RegisterRunCommand(CLI::App& app, CommandRegistry& registry);
void RegisterCaptureCommands(CLI::App& app, CommandRegistry& registry);

// For commands that read a capture: throws an InputError saying how to make one (`vipcap capture
// init …`) when `path` is a folder without capture.json or a file other than a .json manifest
// (e.g. a video). Does nothing otherwise: ReadCapture reports a missing path itself.
void ThrowIfNotACapture(const std::string& path);

// A flag's value taken as text and parsed here, so that a bad value is one line naming the flag
// (CLI11's own conversion error adds a second line): InputError "FLAG: 'TEXT' is not a number"
// for empty, trailing or non-finite text.
double FlagNumber(const std::string& flag, const std::string& text);

}  // namespace vipcap::apps
