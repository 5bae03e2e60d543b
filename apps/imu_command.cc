// vipcap imu {import, info}: real IMU recordings (Xsens MT Manager / DOT exports, DIP-IMU npz,
// TotalCapture .sensors, the canonical CSV itself) into the canonical IMU CSV
// (docs/imu-formats.md). The readers are datasets/formats/imu_import.h's, shared with `capture init`.
#include <algorithm>
#include <cstdio>
#include <iostream>
#include <memory>

#include "apps/commands.h"
#include "core/error.h"
#include "core/file_util.h"
#include "core/progress.h"
#include "datasets/formats/imu_csv.h"
#include "datasets/formats/imu_import.h"
#include "inertial/imu_resample.h"

namespace vipcap::apps {
namespace {

struct ImuReadArgs {
  std::string input, format;
  double input_rate = 0.0;  // Hz; 0 = the format's default (DIP/TotalCapture 60, DOT: none)
  std::string dip_acc = "gravity-removed", dip_frame = "y-up";
};

struct ImuImportArgs {
  ImuReadArgs read;
  std::string out, sensors;
  double rate = 0.0;  // Hz; 0 = keep the input's clock
  bool quiet = false;
};

// The input's format: --format, else the canonical CSV recognised by its header; otherwise one
// error listing the formats.
std::string ResolveFormat(const ImuReadArgs& a) {
  if (!a.format.empty()) return a.format;
  const std::string detected = DetectImuFormat(a.input);
  if (!detected.empty()) return detected;
  throw InputError(a.input, "not the canonical IMU CSV (header time_s,sensor,qw,...): give its "
                   "format with --format (one of ", ImuImportFormatList(), ")");
}

// Reads INPUT in its format; *inputs gets every file read (never to be overwritten).
ImuRecording ReadImuInput(const ImuReadArgs& a, const std::string& format,
                          std::vector<std::string>* inputs) {
  ImuImportOptions o;
  o.format = format;
  o.input_rate_hz = a.input_rate;
  o.dip_acc = a.dip_acc == "gravity-included" ? DipAccConvention::kGravityIncluded
                                              : DipAccConvention::kGravityRemoved;
  o.dip_frame = a.dip_frame == "z-up" ? DipGlobalFrame::kZUp : DipGlobalFrame::kYUp;
  return ReadImuRecording(a.input, o, inputs);
}

// "a,b=c": keep a and b (in that order), b renamed to c. Empty: keep all.
ImuRecording SelectSensors(ImuRecording rec, const std::string& spec) {
  if (spec.empty()) return rec;
  std::string available;
  for (const ImuSensorData& s : rec.sensors) available += (available.empty() ? "" : ", ") + s.name;
  ImuRecording out;
  out.source = rec.source;
  size_t start = 0;
  while (start <= spec.size()) {
    const size_t comma = std::min(spec.find(',', start), spec.size());
    const std::string item = spec.substr(start, comma - start);
    start = comma + 1;
    const size_t eq = item.find('=');
    const std::string from = item.substr(0, eq);
    const std::string to = eq == std::string::npos ? from : item.substr(eq + 1);
    if (from.empty() || to.empty()) {
      throw InputError("--sensors", "'", item, "' must be NAME or NAME=NEWNAME (in '", spec, "')");
    }
    const ImuSensorData* s = rec.Find(from);
    if (!s) throw InputError("--sensors", "no sensor '", from, "' in ", rec.source, " (has: ", available, ")");
    if (out.Find(to)) throw InputError("--sensors", "sensor name '", to, "' given twice");
    out.sensors.push_back(*s);
    out.sensors.back().name = to;
  }
  return out;
}

int RunImport(const ImuImportArgs& a) {
  std::vector<std::string> inputs;
  // Refuse an --out that is the input before reading anything; a folder's files after.
  CheckNotAnInput(a.out, {a.read.input});
  ImuRecording rec = ReadImuInput(a.read, ResolveFormat(a.read), &inputs);
  CheckNotAnInput(a.out, inputs);
  rec = SelectSensors(std::move(rec), a.sensors);
  if (a.rate > 0.0) rec = ResampleImuRecording(rec, a.rate);
  std::string problem;
  if (!rec.Check(&problem)) throw InputError(a.read.input, problem);
  Progress::Message("imu", rec.Summary(), a.quiet);
  WriteImuCsv(a.out, rec);
  Progress::Message("imu", StrCat("wrote ", a.out), a.quiet);
  return 0;
}

int RunInfo(const ImuReadArgs& a) {
  std::vector<std::string> inputs;
  const std::string format = ResolveFormat(a);
  const ImuRecording rec = ReadImuInput(a, format, &inputs);
  std::cout << a.input << " (" << format << "): " << rec.Summary() << "\n";
  std::printf("%-24s %9s %9s %8s %12s %12s\n", "sensor", "samples", "rate_hz", "masked",
              "t_first_s", "t_last_s");
  for (const ImuSensorData& s : rec.sensors) {
    const double period = MedianSamplePeriod(s);
    std::printf("%-24s %9d %9.3f %8d %12.4f %12.4f\n", s.name.c_str(), s.num_samples(),
                period > 0.0 ? 1.0 / period : 0.0, s.num_invalid(),
                s.num_samples() ? s.time_s.front() : 0.0, s.num_samples() ? s.time_s.back() : 0.0);
  }
  std::fflush(stdout);
  return 0;
}

void AddReadOptions(CLI::App* cmd, ImuReadArgs* a) {
  cmd->add_option("INPUT", a->input,
                  "Recording: an MT Manager .txt or folder of them, a DOT .csv or folder, a DIP "
                  ".npz (scripts/dip_pkl_to_npz.py), a TotalCapture .sensors file, a canonical "
                  "IMU CSV")
      ->required()
      ->check(CLI::ExistingPath);
  cmd->add_option("--format", a->format,
                  "Input format; without it the canonical IMU CSV is recognised by its header")
      ->check(CLI::IsMember(ImuImportFormats()));
  cmd->add_option("--input-rate", a->input_rate,
                  "Input sample rate (Hz) where the file has no clock: DIP and TotalCapture "
                  "(default 60), DOT without SampleTimeFine")
      ->check(CLI::NonNegativeNumber);
  cmd->add_option("--dip-acc", a->dip_acc, "What a DIP imu_acc holds")
      ->check(CLI::IsMember({"gravity-removed", "gravity-included"}))
      ->capture_default_str();
  cmd->add_option("--dip-frame", a->dip_frame, "Up axis of a DIP file's global frame")
      ->check(CLI::IsMember({"y-up", "z-up"}))
      ->capture_default_str();
}

}  // namespace

void RegisterImuCommands(CLI::App& app, CommandRegistry& registry) {
  CLI::App* imu = app.add_subcommand("imu", "IMU recordings: import into the IMU CSV, describe");
  imu->require_subcommand(1);

  CLI::App* imp = imu->add_subcommand(
      "import", "Convert an IMU recording into the canonical IMU CSV (docs/imu-formats.md)");
  auto args = std::make_shared<ImuImportArgs>();
  AddReadOptions(imp, &args->read);
  imp->add_option("--out", args->out, "Output IMU CSV (never one of the inputs)")->required();
  imp->add_option("--rate", args->rate,
                  "Resample every sensor onto one clock at this rate (Hz), over the time span "
                  "all sensors cover")
      ->check(CLI::PositiveNumber);
  imp->add_option("--sensors", args->sensors,
                  "Keep these sensors, in this order; NAME=NEWNAME renames (e.g. "
                  "head,pelvis=back)");
  imp->add_flag("--quiet", args->quiet, "No progress on stderr");
  imp->callback([&registry, args] { registry.Select([=] { return RunImport(*args); }); });

  CLI::App* info = imu->add_subcommand(
      "info", "Print per-sensor samples, rate, masked samples and time span of a recording");
  auto info_args = std::make_shared<ImuReadArgs>();
  AddReadOptions(info, info_args.get());
  info->callback([&registry, info_args] { registry.Select([=] { return RunInfo(*info_args); }); });
}

}  // namespace vipcap::apps
