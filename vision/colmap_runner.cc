#include "vision/colmap_runner.h"

#include <fcntl.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <set>
#include <sstream>

#include "core/error.h"
#include "core/progress.h"

extern char** environ;

namespace vipcap {
namespace fs = std::filesystem;

namespace {

constexpr const char* kStage = "colmap";

std::string Lower(std::string s) {
  for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

// Shell-style quoting, only for the command line written at the top of each log (the command
// itself is run with posix_spawn and an argv array, so no shell ever parses the paths).
std::string Quote(const std::string& arg) {
  if (!arg.empty() && arg.find_first_not_of("abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ"
                                            "0123456789_-./=,:+") == std::string::npos) {
    return arg;
  }
  std::string out = "'";
  for (char c : arg) out += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return out + "'";
}

std::string JoinParams(const std::vector<double>& params) {
  std::ostringstream out;
  out << std::setprecision(17);
  for (size_t i = 0; i < params.size(); ++i) out << (i ? "," : "") << params[i];
  return out.str();
}

// Runs `exe args...` with stdout and stderr appended to `log_path` and QT_QPA_PLATFORM=offscreen
// in the environment; returns the wait status.
int SpawnLogged(const std::string& exe, const std::vector<std::string>& args,
                const std::string& log_path) {
  {
    std::ofstream log(log_path, std::ios::trunc);
    if (!log) throw InputError(log_path, "cannot create the log file");
    log << "# QT_QPA_PLATFORM=offscreen " << Quote(exe);
    for (const std::string& a : args) log << ' ' << Quote(a);
    log << "\n";
  }
  std::vector<std::string> env_strings;
  for (char** e = environ; e && *e; ++e) {
    if (std::strncmp(*e, "QT_QPA_PLATFORM=", 16) != 0) env_strings.emplace_back(*e);
  }
  env_strings.emplace_back("QT_QPA_PLATFORM=offscreen");
  std::vector<char*> envp;
  for (std::string& s : env_strings) envp.push_back(s.data());
  envp.push_back(nullptr);

  std::vector<std::string> argv_strings;
  argv_strings.push_back(exe);
  argv_strings.insert(argv_strings.end(), args.begin(), args.end());
  std::vector<char*> argv;
  for (std::string& s : argv_strings) argv.push_back(s.data());
  argv.push_back(nullptr);

  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  posix_spawn_file_actions_addopen(&actions, STDIN_FILENO, "/dev/null", O_RDONLY, 0);
  posix_spawn_file_actions_addopen(&actions, STDOUT_FILENO, log_path.c_str(),
                                   O_WRONLY | O_APPEND | O_CREAT, 0644);
  posix_spawn_file_actions_adddup2(&actions, STDOUT_FILENO, STDERR_FILENO);
  pid_t pid = 0;
  const int rc = posix_spawn(&pid, exe.c_str(), &actions, nullptr, argv.data(), envp.data());
  posix_spawn_file_actions_destroy(&actions);
  if (rc != 0) {
    throw Error(StrCat("colmap: cannot start ", exe, ": ", std::strerror(rc)));
  }
  int status = 0;
  while (waitpid(pid, &status, 0) < 0) {
    if (errno != EINTR) throw Error(StrCat("colmap: waitpid failed: ", std::strerror(errno)));
  }
  return status;
}

std::string DescribeStatus(int status) {
  if (WIFEXITED(status)) return StrCat("exit code ", WEXITSTATUS(status));
  if (WIFSIGNALED(status)) return StrCat("killed by signal ", WTERMSIG(status));
  return StrCat("wait status ", status);
}

// Runs one step; returns its wall time (s). Throws naming the step, status and log.
double RunStep(const std::string& exe, const std::string& step, const std::vector<std::string>& args,
               const std::string& log_path, bool quiet) {
  Progress::Message(kStage, StrCat(step, " (log: ", log_path, ")"), quiet);
  const auto start = std::chrono::steady_clock::now();
  std::vector<std::string> full{step};
  full.insert(full.end(), args.begin(), args.end());
  const int status = SpawnLogged(exe, full, log_path);
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  if (!(WIFEXITED(status) && WEXITSTATUS(status) == 0)) {
    throw Error(StrCat("colmap ", step, " failed (", DescribeStatus(status), ") after ",
                       std::lround(seconds), " s; see its log ", log_path));
  }
  std::ostringstream msg;
  msg << step << " done in " << std::fixed << std::setprecision(1) << seconds << " s";
  Progress::Message(kStage, msg.str(), quiet);
  return seconds;
}

}  // namespace

bool ColmapKnownIntrinsics::Check() const {
  if (params.size() != static_cast<size_t>(ColmapCameraModelNumParams(model))) return false;
  for (double p : params) {
    if (!std::isfinite(p)) return false;
  }
  return params[0] > 0.0;
}

ColmapKnownIntrinsics ColmapIntrinsicsFromOpenCv(const Eigen::Matrix3d& K,
                                                 const std::vector<double>& distortion) {
  const size_t n = distortion.size();
  if (n != 0 && n != 4 && n != 5 && n != 8) {
    throw Error(StrCat("OpenCV distortion with ", n, " coefficients has no COLMAP model (need 0, "
                       "4, 5 or 8)"));
  }
  if (!K.allFinite() || K(0, 1) != 0.0 || K(1, 0) != 0.0 || K(2, 0) != 0.0 || K(2, 1) != 0.0 ||
      K(2, 2) != 1.0 || !(K(0, 0) > 0.0) || !(K(1, 1) > 0.0)) {
    throw Error("OpenCV camera matrix must be [fx 0 cx; 0 fy cy; 0 0 1] with fx, fy > 0");
  }
  std::vector<double> d = distortion;
  d.resize(8, 0.0);
  for (double v : d) {
    if (!std::isfinite(v)) throw Error("OpenCV distortion has a non-finite coefficient");
  }
  const std::vector<double> pinhole = {K(0, 0), K(1, 1), K(0, 2) + 0.5, K(1, 2) + 0.5};
  ColmapKnownIntrinsics out;
  out.params = pinhole;
  if (std::all_of(d.begin(), d.end(), [](double v) { return v == 0.0; })) {
    out.model = ColmapCameraModel::kPinhole;
  } else if (std::all_of(d.begin() + 4, d.end(), [](double v) { return v == 0.0; })) {
    out.model = ColmapCameraModel::kOpenCv;
    out.params.insert(out.params.end(), d.begin(), d.begin() + 4);
  } else {
    out.model = ColmapCameraModel::kFullOpenCv;
    out.params.insert(out.params.end(), d.begin(), d.end());
  }
  return out;
}

bool ColmapRunnerOptions::Check() const {
  return !colmap.empty() && max_image_size > 0 && sequential_overlap > 0 &&
         (!known_intrinsics || known_intrinsics->Check()) && init_min_tri_angle_deg > 0.0 &&
         tri_min_angle_deg > 0.0 && filter_min_tri_angle_deg > 0.0 &&
         init_min_num_inliers > 0 && abs_pose_min_num_inliers > 0 &&
         min_registered_fraction >= 0.0 && min_registered_fraction <= 1.0 &&
         (num_threads == -1 || num_threads > 0) &&
         (mapper_num_threads == -1 || mapper_num_threads > 0);
}

std::string ColmapRunSummary::BriefReport() const {
  std::ostringstream out;
  out << registered.size() << "/" << num_input_images << " images registered (model "
      << fs::path(model_folder).filename().string() << " of " << num_models << "), "
      << model.num_points() << " points, mean track length " << std::fixed
      << std::setprecision(2) << model.MeanTrackLength() << std::setprecision(1) << "; extract "
      << extract_seconds << " s, match " << match_seconds << " s, map " << map_seconds << " s";
  return out.str();
}

std::string FindExecutable(const std::string& name) {
  if (name.empty()) return "";
  if (name.find('/') != std::string::npos) {
    return access(name.c_str(), X_OK) == 0 && !fs::is_directory(name) ? name : "";
  }
  const char* path_env = std::getenv("PATH");
  const std::string path = path_env ? path_env : "";
  size_t begin = 0;
  while (begin <= path.size()) {
    size_t end = path.find(':', begin);
    if (end == std::string::npos) end = path.size();
    const std::string dir = end > begin ? path.substr(begin, end - begin) : ".";
    const std::string candidate = dir + "/" + name;
    std::error_code ec;
    if (access(candidate.c_str(), X_OK) == 0 && !fs::is_directory(candidate, ec)) {
      return candidate;
    }
    begin = end + 1;
  }
  return "";
}

std::vector<std::string> ListImageFiles(const std::string& folder) {
  static const std::set<std::string> kExtensions = {".jpg", ".jpeg", ".png", ".tif", ".tiff",
                                                    ".bmp"};
  std::vector<std::string> out;
  std::error_code ec;
  for (fs::recursive_directory_iterator it(folder, ec), end; !ec && it != end; it.increment(ec)) {
    if (!it->is_regular_file(ec)) continue;
    if (kExtensions.count(Lower(it->path().extension().string())) == 0) continue;
    out.push_back(fs::relative(it->path(), folder, ec).generic_string());
  }
  std::sort(out.begin(), out.end());
  return out;
}

namespace {

// The colmap executable, or an Error saying where it was looked for.
std::string ColmapExecutableOrThrow(const ColmapRunnerOptions& options) {
  const std::string exe = FindExecutable(options.colmap);
  if (exe.empty()) {
    const char* path = std::getenv("PATH");
    throw Error(StrCat("colmap executable '", options.colmap, "' not found",
                       options.colmap.find('/') == std::string::npos
                           ? StrCat(" on PATH (", path ? path : "", ")")
                           : std::string(),
                       ": install COLMAP (Debian: apt install colmap) or set "
                       "ColmapRunnerOptions::colmap to its path"));
  }
  return exe;
}

// The images of `image_folder`, or an InputError naming it.
std::vector<std::string> InputImagesOrThrow(const std::string& image_folder) {
  std::error_code ec;
  if (!fs::is_directory(image_folder, ec)) {
    throw InputError(image_folder, "image folder does not exist");
  }
  std::vector<std::string> images = ListImageFiles(image_folder);
  if (images.empty()) {
    throw InputError(image_folder, "no images (.jpg, .jpeg, .png, .tif, .tiff, .bmp) found");
  }
  return images;
}

// Step 3, incremental mapping of `database` into `sparse` (known intrinsics held fixed in every
// bundle adjustment), then the largest model read back into `summary` with the registration
// check of RunColmap.
void MapAndRead(const std::string& exe, const std::string& database,
                const std::string& image_folder, const std::string& sparse,
                const std::string& map_log, const std::vector<std::string>& images,
                const ColmapRunnerOptions& options, ColmapRunSummary* summary) {
  const auto num = [](double v) {
    std::ostringstream out;
    out << v;
    return out.str();
  };
  std::vector<std::string> map = {
      "--random_seed", std::to_string(options.random_seed),
      "--database_path", database, "--image_path", image_folder, "--output_path", sparse,
      "--Mapper.num_threads", std::to_string(options.mapper_num_threads),
      "--Mapper.init_min_tri_angle", num(options.init_min_tri_angle_deg),
      "--Mapper.init_min_num_inliers", std::to_string(options.init_min_num_inliers),
      "--Mapper.abs_pose_min_num_inliers", std::to_string(options.abs_pose_min_num_inliers),
      "--Mapper.tri_min_angle", num(options.tri_min_angle_deg),
      "--Mapper.filter_min_tri_angle", num(options.filter_min_tri_angle_deg)};
  if (options.known_intrinsics) {
    map.insert(map.end(), {"--Mapper.ba_refine_focal_length", "0",
                           "--Mapper.ba_refine_principal_point", "0",
                           "--Mapper.ba_refine_extra_params", "0"});
  }
  summary->map_seconds = RunStep(exe, "mapper", map, map_log, options.quiet);

  const std::vector<std::string> models = ListColmapModels(sparse);
  if (models.empty()) {
    throw Error(StrCat("colmap mapper reconstructed no model from ", images.size(),
                       " images; see its log ", map_log));
  }
  summary->num_input_images = static_cast<int>(images.size());
  summary->num_models = static_cast<int>(models.size());
  summary->model = ReadLargestColmapModel(sparse);
  summary->model_folder = summary->model.path;
  summary->registered = summary->model.RegisteredImageNames();
  summary->unregistered.clear();
  const std::set<std::string> registered(summary->registered.begin(),
                                         summary->registered.end());
  for (const std::string& name : images) {
    if (registered.count(name) == 0) summary->unregistered.push_back(name);
  }
  Progress::Message(kStage, summary->BriefReport(), options.quiet);

  const double fraction =
      static_cast<double>(summary->registered.size()) / static_cast<double>(images.size());
  if (fraction < options.min_registered_fraction) {
    std::string missing;
    for (size_t i = 0; i < summary->unregistered.size() && i < 10; ++i) {
      missing += (i ? ", " : "") + summary->unregistered[i];
    }
    if (summary->unregistered.size() > 10) missing += ", ...";
    throw Error(StrCat("colmap registered only ", summary->registered.size(), " of ",
                       images.size(), " images (", std::lround(100.0 * fraction), "% < minimum ",
                       std::lround(100.0 * options.min_registered_fraction),
                       "%); not registered: ", missing, "; see ", map_log));
  }
}

}  // namespace

ColmapRunSummary RunColmap(const std::string& image_folder, const std::string& work_folder,
                           const ColmapRunnerOptions& options) {
  VIPCAP_CHECK(options.Check(), "invalid ColmapRunnerOptions");
  const std::string exe = ColmapExecutableOrThrow(options);
  const std::vector<std::string> images = InputImagesOrThrow(image_folder);
  std::error_code ec;
  const std::string database = work_folder + "/database.db";
  const std::string sparse = work_folder + "/sparse";
  const std::string logs = work_folder + "/logs";
  if (fs::exists(database, ec) || (fs::exists(sparse, ec) && !fs::is_empty(sparse, ec))) {
    throw InputError(work_folder, "already holds a COLMAP run (database.db or sparse/); use an "
                                  "empty work folder");
  }
  fs::create_directories(sparse, ec);
  fs::create_directories(logs, ec);
  if (ec || !fs::is_directory(sparse) || !fs::is_directory(logs)) {
    throw InputError(work_folder, "cannot create the work folder: ", ec.message());
  }
  const std::string threads = std::to_string(options.num_threads);
  Progress::Message(kStage, StrCat(images.size(), " images from ", image_folder, ", work folder ",
                                   work_folder, ", colmap ", exe),
                    options.quiet);

  ColmapRunSummary summary;
  summary.num_input_images = static_cast<int>(images.size());

  // 1. Features: one shared camera (one moving camera), CPU SIFT.
  std::vector<std::string> extract = {
      "--database_path", database, "--image_path", image_folder,
      "--ImageReader.single_camera", "1", "--SiftExtraction.use_gpu", "0",
      "--SiftExtraction.max_image_size", std::to_string(options.max_image_size),
      "--SiftExtraction.num_threads", threads};
  if (options.known_intrinsics) {
    extract.insert(extract.end(),
                   {"--ImageReader.camera_model",
                    ColmapCameraModelName(options.known_intrinsics->model),
                    "--ImageReader.camera_params", JoinParams(options.known_intrinsics->params)});
  }
  summary.extract_seconds =
      RunStep(exe, "feature_extractor", extract, logs + "/1_feature_extractor.log", options.quiet);

  // 2. Matching.
  const bool sequential = options.matcher == ColmapMatcher::kSequential;
  const std::string matcher = sequential ? "sequential_matcher" : "exhaustive_matcher";
  std::vector<std::string> match = {"--database_path", database, "--SiftMatching.use_gpu", "0",
                                    "--SiftMatching.num_threads", threads};
  if (sequential) {
    match.insert(match.end(),
                 {"--SequentialMatching.overlap", std::to_string(options.sequential_overlap)});
  }
  summary.match_seconds =
      RunStep(exe, matcher, match, logs + "/2_" + matcher + ".log", options.quiet);

  // 3. Incremental mapping.
  MapAndRead(exe, database, image_folder, sparse, logs + "/3_mapper.log", images, options,
             &summary);
  return summary;
}

ColmapRunSummary RemapColmap(const std::string& image_folder, const std::string& work_folder,
                             const ColmapRunSummary& previous, const std::string& name,
                             const ColmapRunnerOptions& options) {
  VIPCAP_CHECK(options.Check(), "invalid ColmapRunnerOptions");
  VIPCAP_CHECK(!name.empty() && name.find('/') == std::string::npos, "RemapColmap: bad name '",
               name, "'");
  const std::string exe = ColmapExecutableOrThrow(options);
  const std::vector<std::string> images = InputImagesOrThrow(image_folder);
  const std::string database = work_folder + "/database.db";
  std::error_code ec;
  if (!fs::is_regular_file(database, ec)) {
    throw InputError(work_folder, "holds no COLMAP database.db to map again");
  }
  const std::string sparse = work_folder + "/" + name + "/sparse";
  if (fs::exists(sparse, ec) && !fs::is_empty(sparse, ec)) {
    throw InputError(sparse, "already holds a model; use another name");
  }
  fs::create_directories(sparse, ec);
  if (ec || !fs::is_directory(sparse)) {
    throw InputError(sparse, "cannot create the folder: ", ec.message());
  }
  ColmapRunSummary summary;
  summary.extract_seconds = previous.extract_seconds;
  summary.match_seconds = previous.match_seconds;
  MapAndRead(exe, database, image_folder, sparse, work_folder + "/logs/3_mapper_" + name + ".log",
             images, options, &summary);
  return summary;
}

}  // namespace vipcap
