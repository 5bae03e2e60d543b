// vipcap capture init: a capture folder (capture.json + the canonical IMU CSV) built from a real
// recording's parts — an IMU export, a sensor map, and optionally a video, detections,
// intrinsics, a board and the calibration routine performed (docs/capture-format.md,
// "Building a capture: vipcap capture init"). Inputs are referred to, never copied or moved.
#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <iostream>
#include <map>
#include <memory>

#include "apps/commands.h"
#include "core/error.h"
#include "core/file_util.h"
#include "core/progress.h"
#include "datasets/formats/board.h"
#include "datasets/formats/camera_yaml.h"
#include "datasets/formats/capture.h"
#include "datasets/formats/imu_import.h"
#include "datasets/formats/openpose.h"
#include "vision/frame_source.h"

namespace fs = std::filesystem;

namespace vipcap::apps {
namespace {

struct CaptureInitArgs {
  std::string out, imu, imu_format, sensors;
  double input_rate = 0.0;  // Hz; 0 = the format's default
  double rate = 0.0;        // Hz; resample onto one clock; 0 = keep the input's clock
  std::string person = "p0", gender = "neutral", body_model = "builtin", betas, height;
  std::string video, video_rate, video_offset, num_frames;
  std::string detections, keypoints;  // keypoints "": detected from the files
  std::string intrinsics, board, reference;
  std::string calibration, heading, description;
  bool force = false, quiet = false;
};

// capture.json's way of naming a file: relative to OUT when it is inside OUT, else absolute.
std::string CapturePath(const std::string& out, const std::string& path) {
  const fs::path abs = fs::weakly_canonical(fs::absolute(path));
  const fs::path rel = abs.lexically_relative(fs::weakly_canonical(fs::absolute(out)));
  if (!rel.empty() && *rel.begin() != "..") return rel.generic_string();
  return abs.string();
}

void RequireExisting(const std::string& flag, const std::string& path, bool folder = false) {
  std::error_code ec;
  if (folder ? !fs::is_directory(path, ec) : !fs::is_regular_file(path, ec)) {
    throw InputError(path, folder ? "folder" : "file", " not found (", flag, ")");
  }
}

// Files in `folder` named PREFIX<digits>SUFFIX for which keep(name) holds, grouped by
// (prefix, suffix): the largest group becomes a frame pattern with its first index and count.
// Indices must be consecutive (a gap is an error naming the missing file).
struct NumberedFiles {
  std::string pattern;  // file name pattern, "%06d.png" / "frame_%d.jpg"
  int first_index = 0, count = 0;
};
NumberedFiles FindNumberedFiles(const std::string& folder, const std::string& what,
                                bool (*keep)(const std::string& name)) {
  std::map<std::pair<std::string, std::string>, std::vector<std::pair<long, size_t>>> groups;
  for (const fs::directory_entry& e : fs::directory_iterator(folder)) {
    const std::string name = e.path().filename().string();
    if (!e.is_regular_file() || !keep(name)) continue;
    const size_t end = name.find_last_of("0123456789");
    if (end == std::string::npos) continue;
    const size_t start = name.find_last_not_of("0123456789", end) + 1;  // npos + 1 = 0
    if (end - start + 1 > 9) continue;
    groups[{name.substr(0, start), name.substr(end + 1)}].push_back(
        {std::stol(name.substr(start, end - start + 1)), end - start + 1});
  }
  if (groups.empty()) throw InputError(folder, "no numbered ", what, " files in this folder");
  auto best = std::max_element(groups.begin(), groups.end(), [](const auto& a, const auto& b) {
    return a.second.size() < b.second.size();
  });
  std::vector<std::pair<long, size_t>>& files = best->second;
  std::sort(files.begin(), files.end());
  const bool fixed_width = std::all_of(files.begin(), files.end(),
                                       [&](const auto& f) { return f.second == files[0].second; });
  NumberedFiles found;
  found.pattern = best->first.first + (fixed_width ? StrCat("%0", files[0].second, "d") : "%d") +
                  best->first.second;
  found.first_index = static_cast<int>(files[0].first);
  for (size_t i = 0; i < files.size(); ++i) {
    if (files[i].first != files[0].first + static_cast<long>(i)) {
      throw InputError(folder, what, " files are not numbered consecutively: ",
                       FormatFramePattern(found.pattern, found.first_index + static_cast<int>(i)),
                       " is missing");
    }
  }
  found.count = static_cast<int>(files.size());
  return found;
}

bool IsImageName(const std::string& name) {
  std::string ext = fs::path(name).extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return std::tolower(c); });
  for (const char* e : {".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".ppm", ".pgm"}) {
    if (ext == e) return true;
  }
  return false;
}
bool IsDetectionName(const std::string& name) {
  const std::string suffix = "_keypoints.json";
  return name.size() > suffix.size() && name.compare(name.size() - suffix.size(), suffix.size(), suffix) == 0;
}

// A printf pattern's frames: the first existing index among 0..9, then consecutive files.
NumberedFiles ProbePattern(const std::string& pattern) {
  std::string problem;
  if (!CheckFramePattern(pattern, &problem)) throw InputError(pattern, "--video: ", problem);
  NumberedFiles found;
  found.pattern = pattern;
  std::error_code ec;
  found.first_index = -1;
  for (int i = 0; i < 10 && found.first_index < 0; ++i) {
    if (fs::is_regular_file(FormatFramePattern(pattern, i), ec)) found.first_index = i;
  }
  if (found.first_index < 0) {
    throw InputError(pattern, "--video: no frame file ", FormatFramePattern(pattern, 0), " … ",
                     FormatFramePattern(pattern, 9));
  }
  while (fs::is_regular_file(FormatFramePattern(pattern, found.first_index + found.count), ec)) {
    ++found.count;
  }
  return found;
}

// --video as capture.json's video: a printf pattern, a folder of numbered frames, or a file.
CaptureVideo DescribeVideo(const CaptureInitArgs& a) {
  CaptureVideo video;
  std::error_code ec;
  NumberedFiles frames;
  if (a.video.find('%') != std::string::npos) {
    frames = ProbePattern(a.video);
  } else if (fs::is_directory(a.video, ec)) {
    frames = FindNumberedFiles(a.video, "image", IsImageName);
    frames.pattern = (fs::path(a.video) / frames.pattern).string();
  } else {
    RequireExisting("--video", a.video);
    video.file = a.video;
    video.num_frames = FrameSource::FromVideoFile(a.video).num_frames();  // decodes it once
  }
  if (video.file.empty()) {
    video.frames = CapturePath(a.out, frames.pattern);
    video.first_index = frames.first_index;
    video.num_frames = frames.count;
  } else {
    video.file = CapturePath(a.out, a.video);
  }
  if (!a.num_frames.empty()) {
    const double n = FlagNumber("--num-frames", a.num_frames);
    if (n < 1 || n != std::floor(n) || n > 1e9) {
      throw InputError("--num-frames", "'", a.num_frames, "' must be a whole number >= 1");
    }
    if (n > video.num_frames) {
      throw InputError(a.video, "--num-frames ", a.num_frames, ": only ", video.num_frames,
                       video.file.empty() ? " consecutive frame files" : " frames", " found");
    }
    video.num_frames = static_cast<int>(n);
  }
  return video;
}

// --detections DIR: the OpenPose files' pattern and first index, and their keypoint format
// (BODY_25 or COCO_18, from the first file that holds a person unless --keypoints says).
CaptureDetections DescribeDetections(const CaptureInitArgs& a) {
  RequireExisting("--detections", a.detections, /*folder=*/true);
  const NumberedFiles files = FindNumberedFiles(a.detections, "*_keypoints.json", IsDetectionName);
  CaptureDetections det;
  det.folder = CapturePath(a.out, a.detections);
  det.pattern = files.pattern;
  det.first_index = files.first_index;
  if (!a.keypoints.empty()) {
    if (!ParseKeypointFormat(a.keypoints, &det.format)) {
      throw InputError("--keypoints", "'", a.keypoints, "' must be BODY_25 or COCO_18");
    }
    return det;
  }
  for (int i = 0; i < files.count; ++i) {
    const std::string path =
        (fs::path(a.detections) / FormatFramePattern(files.pattern, files.first_index + i)).string();
    for (KeypointFormat format : {KeypointFormat::kBody25, KeypointFormat::kCoco18}) {
      try {
        if (ReadOpenPoseJson(path, format).people.empty()) break;
        det.format = format;
        return det;
      } catch (const InputError&) {
        if (format == KeypointFormat::kCoco18) throw;
      }
    }
  }
  return det;  // no file holds a person: BODY_25, OpenPose's default
}

// --calibration POSE@START[:DURATION] and --heading.
CaptureCalibration ParseCalibrationFlag(const CaptureInitArgs& a, bool has_video) {
  const size_t at = a.calibration.rfind('@');
  if (at == std::string::npos || at == 0) {
    throw InputError("--calibration", "'", a.calibration,
                     "' must be POSE@START[:DURATION] (e.g. tpose@0.5:1; POSE tpose, apose, npose "
                     "or a .npy of 72 values)");
  }
  CaptureCalibration cal;
  cal.pose = a.calibration.substr(0, at);
  std::string why;
  if (!CheckCalibrationPoseSpec(cal.pose, &why)) throw InputError("--calibration", why);
  if (fs::path(cal.pose).extension() == ".npy") {
    RequireExisting("--calibration", cal.pose);
    cal.pose = CapturePath(a.out, cal.pose);
  }
  const std::string window = a.calibration.substr(at + 1);
  const size_t colon = window.find(':');
  cal.start_s = FlagNumber("--calibration (start)", window.substr(0, colon));
  if (colon != std::string::npos) cal.duration_s = FlagNumber("--calibration (duration)", window.substr(colon + 1));
  if (!(cal.duration_s > 0.0)) throw InputError("--calibration", "duration ", cal.duration_s, " must be > 0 (s)");
  cal.heading = a.heading.empty() && has_video ? "video" : a.heading;
  if (cal.heading.empty()) {
    throw InputError("--heading", "required without --video (aligned:SENSOR@T, "
                     "forward:SENSOR:x,y,z or given:FILE; docs/capture-format.md, \"Calibration\")");
  }
  if (!CheckCalibrationHeadingSpec(cal.heading, &why)) throw InputError("--heading", why);
  if ((cal.heading == "video" || cal.heading == "shared") && !has_video) {
    throw InputError("--heading", "\"", cal.heading, "\" estimates the heading from the video: "
                     "give --video, or an IMU-only heading (aligned:, forward:, given:)");
  }
  if (cal.heading.rfind("given:", 0) == 0) {
    RequireExisting("--heading given:", cal.heading.substr(6));
    cal.heading = "given:" + CapturePath(a.out, cal.heading.substr(6));
  }
  return cal;
}

// The person: id, gender, body model, betas/height, the IMU file, the map's sensors.
CapturePerson DescribePerson(const CaptureInitArgs& a, const SensorMap& map) {
  CapturePerson person;
  person.id = a.person;
  person.gender = a.gender;
  person.body_model = a.body_model;
  if (a.body_model != "builtin") {
    RequireExisting("--body-model", a.body_model);
    person.body_model = CapturePath(a.out, a.body_model);
  }
  for (size_t start = 0; !a.betas.empty() && start <= a.betas.size();) {
    const size_t comma = std::min(a.betas.find(',', start), a.betas.size());
    person.betas.push_back(FlagNumber("--betas", a.betas.substr(start, comma - start)));
    start = comma + 1;
  }
  if (!a.height.empty()) person.height_m = FlagNumber("--height", a.height);
  person.imu = "imu/" + a.person + ".csv";
  for (const SensorMapEntry& e : map.entries) person.sensors.push_back(e.sensor);
  return person;
}

// The IMU recording, mapped (unlisted ids dropped with a note) and optionally resampled, and
// for a canonical CSV kept on its clock the text to write (its numbers carried over exactly).
struct MappedImu {
  ImuRecording rec;
  std::string csv_text;  // "": write rec with WriteImuCsv
};
MappedImu ReadMappedImu(const CaptureInitArgs& a, const SensorMap& map,
                        std::vector<std::string>* inputs) {
  ImuImportOptions o;
  o.format = a.imu_format.empty() ? DetectImuFormat(a.imu) : a.imu_format;
  if (o.format.empty()) {
    throw InputError(a.imu, "not the canonical IMU CSV: give its format with --imu-format (one "
                     "of ", ImuImportFormatList(), ")");
  }
  o.input_rate_hz = a.input_rate;
  std::vector<std::string> files;
  const ImuRecording raw = ReadImuRecording(a.imu, o, &files);
  inputs->insert(inputs->end(), files.begin(), files.end());
  std::vector<std::string> dropped;
  ImuRecording rec = ApplySensorMap(map, raw, &dropped);
  for (const std::string& id : dropped) {
    if (!a.quiet) std::cerr << "note: sensor '" << id << "' of " << a.imu << " is not in " << map.path << ": left out\n";
  }
  if (a.rate > 0.0) rec = ResampleImuRecording(rec, a.rate);
  std::string problem;
  if (!rec.Check(&problem)) throw InputError(a.imu, problem);
  MappedImu mapped;
  if (o.format == "csv" && !(a.rate > 0.0)) mapped.csv_text = RemapImuCsvText(ReadFileText(a.imu), a.imu, map);
  mapped.rec = std::move(rec);
  return mapped;
}

// The optional parts: video (+ rate, offset), detections, intrinsics, board, reference.
void DescribeVideoParts(const CaptureInitArgs& a, Capture* c, std::vector<std::string>* inputs) {
  for (const auto& [flag, value] : {std::pair<const char*, const std::string&>{"--detections", a.detections},
                                    {"--intrinsics", a.intrinsics}, {"--board", a.board},
                                    {"--video-offset", a.video_offset}, {"--video-rate", a.video_rate}}) {
    if (a.video.empty() && !value.empty()) throw InputError(flag, "needs --video");
  }
  if (a.video.empty()) return;
  c->video = DescribeVideo(a);
  if (a.video_rate.empty()) throw InputError("--video-rate", "required with --video (frames per second)");
  c->video_rate_hz = FlagNumber("--video-rate", a.video_rate);
  if (a.video_offset.empty()) {
    throw InputError("--video-offset", "required with --video: the IMU-clock time of video frame 0 "
                     "(s), or 'estimate' (vipcap run estimates it from limb motion)");
  }
  c->estimate_video_time_offset = a.video_offset == "estimate";
  if (!c->estimate_video_time_offset) c->video_time_offset_s = FlagNumber("--video-offset", a.video_offset);
  if (c->video->file.empty()) {
    for (int f = 0; f < c->video->num_frames; ++f) inputs->push_back(c->Resolve(c->VideoFramePath(f)));
  } else {
    inputs->push_back(c->Resolve(c->video->file));
  }
  if (!a.detections.empty()) c->detections = DescribeDetections(a);
  if (!a.intrinsics.empty()) {
    ReadCameraYaml(a.intrinsics);  // validates: an error names the file and key
    c->camera_intrinsics = CapturePath(a.out, a.intrinsics);
    inputs->push_back(a.intrinsics);
  }
  if (!a.board.empty()) {
    ReadBoardJson(a.board);
    c->board = CapturePath(a.out, a.board);
    inputs->push_back(a.board);
  }
}

// What `vipcap run` / `vipcap sip` still need, one line each ("" items: nothing missing).
std::vector<std::string> MissingForRun(const Capture& c) {
  std::vector<std::string> missing;
  if (!c.video) {
    missing.push_back("no video: an IMU-only capture (vipcap sip only; vipcap run needs --video)");
  } else {
    if (!c.detections) missing.push_back("no detections: vipcap run needs OpenPose JSON per frame (--detections DIR)");
    if (c.camera_intrinsics.empty()) {
      missing.push_back("no intrinsics: vipcap run needs the camera's (vipcap calib camera, then --intrinsics camera.yaml)");
    }
    if (c.board.empty()) {
      missing.push_back("no AprilTag board: vipcap run's default camera (apriltag) needs --board; "
                        "otherwise run with --camera colmap or --camera given");
    }
    if (c.estimate_video_time_offset) {
      missing.push_back("video offset 'estimate': only vipcap run estimates it (from limb motion)");
    }
  }
  const auto& cal = c.persons[0].calibration;
  if (!cal) {
    missing.push_back("no calibration declared: vipcap run / sip then need it in their configuration or "
                      "flags (--calibration POSE@START:DURATION)");
  } else if ((cal->heading == "video" || cal->heading == "shared") && c.board.empty()) {
    missing.push_back(StrCat("heading \"", cal->heading, "\" needs a camera trajectory with gravity along "
                             "y: a board (--board) or a given trajectory in F^G"));
  }
  return missing;
}

int RunCaptureInit(const CaptureInitArgs& a) {
  std::error_code ec;
  if (fs::exists(a.out, ec) && !fs::is_directory(a.out, ec)) throw InputError(a.out, "exists and is not a folder");
  if (fs::is_directory(a.out, ec) && !fs::is_empty(a.out, ec) && !a.force) {
    throw InputError(a.out, "exists and is not empty: give a new folder, or --force to write "
                     "capture.json and imu/ into it (inputs are never overwritten)");
  }
  const SensorMap map = ReadSensorMap(a.sensors);
  std::vector<std::string> inputs = {a.sensors, a.imu};
  const MappedImu imu = ReadMappedImu(a, map, &inputs);
  Capture c;
  c.folder = a.out;
  c.description = a.description.empty() ? StrCat("vipcap capture init: ", a.imu) : a.description;
  c.imu_rate_hz = a.rate > 0.0 ? a.rate : NominalImuRate(imu.rec);
  c.persons.push_back(DescribePerson(a, map));
  if (!a.body_model.empty() && a.body_model != "builtin") inputs.push_back(a.body_model);
  DescribeVideoParts(a, &c, &inputs);
  if (!a.reference.empty()) {
    RequireExisting("--reference", a.reference);
    c.reference = CapturePath(a.out, a.reference);
    inputs.push_back(a.reference);
  }
  if (!a.calibration.empty()) {
    c.persons[0].calibration = ParseCalibrationFlag(a, c.video.has_value());
  } else if (!a.heading.empty()) {
    throw InputError("--heading", "needs --calibration (the pose the heading calibration starts from)");
  }
  std::string problem;
  if (!c.Check(&problem)) throw InputError(c.ManifestPath(), problem);
  const std::string imu_path = c.Resolve(c.persons[0].imu);
  CheckNotAnInput(imu_path, inputs);
  CheckNotAnInput(c.ManifestPath(), inputs);
  fs::create_directories(fs::path(imu_path).parent_path());
  if (imu.csv_text.empty()) {
    WriteImuCsv(imu_path, imu.rec);
  } else {
    WriteTextAtomically(imu_path, imu.csv_text);
  }
  WriteCaptureManifest(c);
  // Read back exactly as every command will.
  const Capture back = ReadCapture(a.out);
  const ImuRecording imu_back = ReadCaptureImu(back, 0);
  Progress::Message("capture", StrCat("wrote ", back.ManifestPath(), " and ", imu_path), a.quiet);
  std::cout << back.ManifestPath() << ": person '" << back.persons[0].id << "', "
            << imu_back.Summary() << ", imu_rate_hz " << back.imu_rate_hz;
  if (back.video) std::cout << ", " << back.video->num_frames << " video frames";
  std::cout << "\n";
  const std::vector<std::string> missing = MissingForRun(back);
  if (missing.empty()) std::cout << "ready for vipcap run\n";
  for (const std::string& m : missing) std::cout << "missing: " << m << "\n";
  return 0;
}

void AddInitOptions(CLI::App* cmd, CaptureInitArgs* a) {
  cmd->add_option("OUT", a->out, "Capture folder to create (new or empty; --force to reuse)")->required();
  cmd->add_option("--imu", a->imu, "IMU recording (file or folder, as `vipcap imu import` reads it)")
      ->required()->check(CLI::ExistingPath);
  cmd->add_option("--imu-format", a->imu_format, "Its format; without it the canonical IMU CSV is "
                  "recognised by its header")->check(CLI::IsMember(ImuImportFormats()));
  cmd->add_option("--sensors", a->sensors, "MAP.json: sensor id -> name, bone, site, role "
                  "(docs/capture-format.md; examples in datasets/sensor_maps/)")->required();
  cmd->add_option("--input-rate", a->input_rate, "Input sample rate (Hz) where the file has no clock")
      ->check(CLI::NonNegativeNumber);
  cmd->add_option("--rate", a->rate, "Resample every sensor onto one clock at this rate (Hz)")
      ->check(CLI::PositiveNumber);
  cmd->add_option("--person", a->person, "The wearer's id")->capture_default_str();
  cmd->add_option("--gender", a->gender, "male, female or neutral")
      ->check(CLI::IsMember({"male", "female", "neutral"}))->capture_default_str();
  cmd->add_option("--body-model", a->body_model, "builtin or an SMPL-layout .npz")->capture_default_str();
  cmd->add_option("--betas", a->betas, "Shape coefficients if known: b0,b1,...");
  cmd->add_option("--height", a->height, "Body height if known (m)");
  cmd->add_option("--video", a->video, "A video file, a frame pattern (frame_%05d.png) or a folder of frames");
  cmd->add_option("--video-rate", a->video_rate, "Video frame rate (Hz); required with --video");
  cmd->add_option("--video-offset", a->video_offset, "IMU-clock time of video frame 0 (s), or "
                  "estimate; required with --video");
  cmd->add_option("--num-frames", a->num_frames, "Use only the first N video frames");
  cmd->add_option("--detections", a->detections, "Folder of OpenPose *_keypoints.json files");
  cmd->add_option("--keypoints", a->keypoints, "Their format: BODY_25 or COCO_18 (default: detected)");
  cmd->add_option("--intrinsics", a->intrinsics, "Camera intrinsics (OpenCV YAML, vipcap calib camera)");
  cmd->add_option("--board", a->board, "AprilTag board JSON");
  cmd->add_option("--reference", a->reference, "Ground truth in the result format (for evaluation)");
  cmd->add_option("--calibration", a->calibration, "The routine performed: POSE@START[:DURATION] "
                  "(POSE tpose|apose|npose|file.npy; s on the IMU clock; duration default 0.5)");
  cmd->add_option("--heading", a->heading, "Heading source: video (default with --video), shared, "
                  "aligned:SENSOR@T, forward:SENSOR:x,y,z, given:FILE");
  cmd->add_option("--description", a->description, "Free text for capture.json");
  cmd->add_flag("--force", a->force, "Write into a non-empty OUT (capture.json and imu/ are replaced)");
  cmd->add_flag("--quiet", a->quiet, "No progress or notes on stderr");
}

}  // namespace

void ThrowIfNotACapture(const std::string& path) {
  std::error_code ec;
  const fs::path p(path);
  const bool folder = fs::is_directory(p, ec);
  if (folder ? fs::exists(p / kCaptureManifestName, ec)
             : (!fs::is_regular_file(p, ec) || p.extension() == ".json")) {
    return;  // a capture, a manifest, or nothing there: ReadCapture says what is wrong
  }
  throw InputError(path, folder ? "is a folder without capture.json" : "is a file, not a capture folder",
                   ": make a capture first with `vipcap capture init OUT --imu IMU --imu-format FORMAT "
                   "--sensors MAP.json", folder || IsVideoFileName(path) ? " --video " + path : "",
                   " ...` (docs/capture-format.md, \"Building a capture: vipcap capture init\")");
}

void RegisterCaptureCommands(CLI::App& app, CommandRegistry& registry) {
  CLI::App* capture = app.add_subcommand("capture", "Capture folders: build one from a recording's parts");
  capture->require_subcommand(1);
  CLI::App* init = capture->add_subcommand(
      "init", "Write a capture folder (capture.json + IMU CSV) from an IMU export, a sensor map and "
              "optionally a video, detections, intrinsics, board and calibration routine");
  auto args = std::make_shared<CaptureInitArgs>();
  AddInitOptions(init, args.get());
  init->callback([&registry, args] { registry.Select([=] { return RunCaptureInit(*args); }); });
}

}  // namespace vipcap::apps
