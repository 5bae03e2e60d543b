// vipcap prior fit / info: fit the anthropometric pose prior from mocap, show a prior
// (docs/pose-prior.md).
#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <filesystem>
#include <iostream>
#include <memory>

#include "apps/commands.h"
#include "body/body_model.h"
#include "body/builtin_model.h"
#include "core/error.h"
#include "core/file_util.h"
#include "core/progress.h"
#include "datasets/mocap/amass.h"
#include "datasets/mocap/bvh.h"
#include "datasets/mocap/motion.h"
#include "datasets/mocap/retarget.h"
#include "inertial/pose_prior.h"

namespace fs = std::filesystem;

namespace vipcap::apps {
namespace {

constexpr double kDegPerRad = 180.0 / 3.14159265358979323846;

struct PriorFitArgs {
  std::vector<std::string> inputs;
  std::string out;
  double fps = 30.0;
  int stride = 1;
  PosePriorFitOptions options;
  bool quiet = false;
};

std::string Lower(std::string s) {
  for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

bool IsMotionFile(const fs::path& path) {
  const std::string ext = Lower(path.extension().string());
  return ext == ".bvh" || ext == ".npz";
}

// Every motion file the inputs name: files as given, folders searched recursively for .bvh
// and .npz (sorted by path, so the result does not depend on the file system's order).
std::vector<std::string> MotionFiles(const std::vector<std::string>& inputs) {
  std::vector<std::string> files;
  for (const std::string& input : inputs) {
    std::error_code ec;
    if (fs::is_directory(input, ec)) {
      std::vector<std::string> found;
      for (const auto& entry : fs::recursive_directory_iterator(input, ec)) {
        if (entry.is_regular_file() && IsMotionFile(entry.path())) {
          found.push_back(entry.path().generic_string());
        }
      }
      if (ec) throw InputError(input, "cannot list the folder: ", ec.message());
      if (found.empty()) throw InputError(input, "no .bvh or .npz motion files in this folder");
      std::sort(found.begin(), found.end());
      files.insert(files.end(), found.begin(), found.end());
    } else if (fs::is_regular_file(input, ec)) {
      if (!IsMotionFile(input)) {
        throw InputError(input, "not a motion file: expected a .bvh (retargeted to SMPL), an "
                                "AMASS .npz or a folder of them");
      }
      files.push_back(input);
    } else {
      throw InputError(input, "not found");
    }
  }
  return files;
}

// One input's poses, in SMPL's parameterisation at the file's own rate.
Motion ReadMotion(const std::string& path) {
  if (Lower(fs::path(path).extension().string()) == ".npz") {
    // Only the joints' parent-relative rotations matter to the prior: the root (global
    // orientation) is unused, so AMASS's z-up world can stay as stored.
    AmassOptions options;
    options.up_axis = AmassUpAxis::kKeepZUp;
    return ReadAmass(path, options);
  }
  RetargetOptions options;
  options.target_rest_joints = BuiltinDesignJoints();
  return RetargetBvh(ReadBvh(path), options);
}

std::string Number(double v) {
  char buffer[64];
  std::snprintf(buffer, sizeof(buffer), "%.10g", v);
  return buffer;
}

// The date of the fit, UTC; $SOURCE_DATE_EPOCH (the reproducible-builds convention) overrides
// the clock so that a regenerated file can be identical byte for byte.
std::string FitDate() {
  std::time_t t = std::time(nullptr);
  if (const char* epoch = std::getenv("SOURCE_DATE_EPOCH")) {
    char* end = nullptr;
    const long long v = std::strtoll(epoch, &end, 10);
    if (end != epoch && *end == '\0') t = static_cast<std::time_t>(v);
  }
  std::tm tm{};
  gmtime_r(&t, &tm);
  char buffer[32];
  std::strftime(buffer, sizeof(buffer), "%Y-%m-%d %H:%M:%S UTC", &tm);
  return buffer;
}

int RunPriorFit(const PriorFitArgs& args) {
  std::string problem;
  if (!args.options.Check(&problem)) throw InputError("vipcap prior fit", "invalid options: ", problem);
  if (!(args.fps >= 0.0 && std::isfinite(args.fps))) {
    throw InputError("--fps", args.fps, " must be >= 0 (0 = each file's own rate)");
  }
  if (args.stride < 1) throw InputError("--stride", args.stride, " must be >= 1");
  const std::vector<std::string> files = MotionFiles(args.inputs);
  CheckNotAnInput(args.out, files);
  for (const std::string& input : args.inputs) CheckNotAnInput(args.out, {input});

  // The command with every option explicit: rerunning it reproduces the numbers.
  std::string command = "vipcap prior fit";
  for (const std::string& input : args.inputs) command += " " + input;
  command += StrCat(" --fps ", Number(args.fps), " --stride ", args.stride, " --limit-percentile ",
                    Number(args.options.limit_percentile), " --limit-margin ",
                    Number(args.options.limit_margin_rad), " --regularization ",
                    Number(args.options.regularization_rad2), " --out ", args.out);
  std::string source = StrCat(
      "vipcap pose prior (docs/pose-prior.md): tree-structured Gaussian + joint limits\n",
      "command: ", command, "\n", "date: ", FitDate(), "\n",
      "options: fps ", args.fps > 0 ? Number(args.fps) + " Hz (resampled)" : "as recorded",
      ", stride ", args.stride, ", limit_percentile ", Number(args.options.limit_percentile),
      " %, limit_margin ", Number(args.options.limit_margin_rad), " rad, regularization ",
      Number(args.options.regularization_rad2), " rad^2\n",
      "poses: BVH retargeted to SMPL (datasets/mocap/retarget.h, default joint map, builtin body's "
      "rest joints = SMPL neutral layout); AMASS .npz as stored (SMPL-H/X: body joints, hands "
      "zero)");

  std::vector<std::vector<double>> poses;
  Progress progress("prior", static_cast<int>(files.size()), args.quiet, "file");
  for (size_t f = 0; f < files.size(); ++f) {
    const Motion native = ReadMotion(files[f]);
    if (!native.Check(&problem)) throw InputError(files[f], problem);
    const bool resample = args.fps > 0.0 && std::abs(native.fps - args.fps) > 1e-9;
    const Motion motion = resample ? ResampleMotion(native, args.fps) : native;
    int used = 0;
    for (int i = 0; i < motion.num_frames(); i += args.stride, ++used) {
      poses.emplace_back(motion.poses.row(i).data(),
                         motion.poses.row(i).data() + kSmplNumPoseParams);
    }
    source += StrCat("\nfile: ", files[f], ": ", native.num_frames(), " frames at ",
                     Number(native.fps), " Hz", resample ? StrCat(" -> ", motion.num_frames(),
                                                                  " at ", Number(args.fps), " Hz")
                                                         : "",
                     ", ", used, " poses used");
    progress.Update(static_cast<int>(f + 1));
  }
  progress.Finish();
  source += StrCat("\ntotal: ", poses.size(), " poses from ", files.size(), " files");

  const std::vector<int> parents(SmplParents().begin(), SmplParents().end());
  const PosePrior prior = FitPosePrior(poses, parents, source, args.options);
  WritePosePrior(args.out, prior);
  Progress::Message("prior", StrCat("wrote ", args.out, " (", poses.size(), " poses from ",
                                    files.size(), " files)"),
                    args.quiet);
  return 0;
}

std::string Triple(const Eigen::Vector3d& v) {
  char buffer[96];
  std::snprintf(buffer, sizeof(buffer), "%7.1f %7.1f %7.1f", v(0), v(1), v(2));
  return buffer;
}

int RunPriorInfo(const std::string& spec) {
  const PosePrior prior = LoadPosePrior(spec);
  std::cout << "prior: "
            << (spec == "default" ? "default (embedded inertial/data/default_pose_prior.json)"
                                  : spec)
            << "\n";
  std::cout << "source:\n";
  std::string line;
  for (char c : prior.source + "\n") {
    if (c == '\n') {
      std::cout << "  " << line << "\n";
      line.clear();
    } else {
      line += c;
    }
  }
  std::cout << "samples: " << prior.num_samples << "\n";
  std::cout << "joints: " << prior.num_joints() << " (joint 0, the root, has no prior)\n";
  std::cout << "per dof (axis-angle x y z, parent-relative), degrees; std is given the parent\n";
  char header[256];
  std::snprintf(header, sizeof(header), "%-3s %-15s %-15s %-23s %-23s %-23s %-23s\n", "j",
                "joint", "parent", "   mean", "   std", "   lower", "   upper");
  std::cout << header;
  const bool smpl = prior.num_joints() == kSmplNumJoints &&
                    std::equal(prior.parents.begin(), prior.parents.end(), SmplParents().begin());
  auto name = [&](int j) {
    return j < 0 ? std::string("-") : smpl ? SmplJointNames()[j] : StrCat("joint_", j);
  };
  for (int j = 1; j < prior.num_joints(); ++j) {
    const PosePriorJoint& jt = prior.joints[j];
    const Eigen::Vector3d std_deg = jt.Covariance().diagonal().cwiseSqrt() * kDegPerRad;
    char row[256];
    std::snprintf(row, sizeof(row), "%-3d %-15s %-15s %-23s %-23s %-23s %-23s\n", j,
                  name(j).c_str(), name(prior.parents[j]).c_str(),
                  Triple(jt.mean * kDegPerRad).c_str(), Triple(std_deg).c_str(),
                  Triple(jt.lower * kDegPerRad).c_str(), Triple(jt.upper * kDegPerRad).c_str());
    std::cout << row;
  }
  return 0;
}

}  // namespace

void RegisterPriorCommands(CLI::App& app, CommandRegistry& registry) {
  CLI::App* prior = app.add_subcommand("prior", "Fit or show the anthropometric pose prior");
  prior->require_subcommand(1);

  CLI::App* fit = prior->add_subcommand(
      "fit", "Fit a pose prior (tree Gaussian + joint limits) from mocap: BVH files (retargeted "
             "to SMPL), AMASS .npz files, or folders of them");
  auto args = std::make_shared<PriorFitArgs>();
  fit->add_option("inputs", args->inputs, "BVH / AMASS .npz files or folders (searched recursively)")
      ->required();
  fit->add_option("--out", args->out, "Prior JSON to write")->required();
  fit->add_option("--fps", args->fps,
                  "Resample every motion to this rate first (Hz); 0 = each file's own rate")
      ->capture_default_str();
  fit->add_option("--stride", args->stride, "Use every N-th frame (after resampling)")
      ->capture_default_str();
  fit->add_option("--limit-percentile", args->options.limit_percentile,
                  "Joint limits from the [P, 100 - P] percentiles of each dof (%)")
      ->capture_default_str();
  fit->add_option("--limit-margin", args->options.limit_margin_rad,
                  "... widened by this on both sides (rad)")
      ->capture_default_str();
  fit->add_option("--regularization", args->options.regularization_rad2,
                  "Added to each joint covariance's diagonal (rad^2)")
      ->capture_default_str();
  fit->add_flag("--quiet", args->quiet, "No progress on stderr");
  fit->callback([&registry, args] { registry.Select([=] { return RunPriorFit(*args); }); });

  CLI::App* info = prior->add_subcommand(
      "info", "Show a prior: provenance, samples, per-joint mean, std and limits (degrees)");
  auto spec = std::make_shared<std::string>("default");
  info->add_option("prior", *spec, "Prior JSON, or 'default' (the one built into vipcap)")
      ->capture_default_str();
  info->callback([&registry, spec] { registry.Select([=] { return RunPriorInfo(*spec); }); });
}

}  // namespace vipcap::apps
