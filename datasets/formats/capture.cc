#include "datasets/formats/capture.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <set>

#include "body/body_model.h"
#include "core/error.h"
#include "core/file_util.h"

namespace fs = std::filesystem;

namespace vipcap {
namespace {

using nlohmann::json;
using nlohmann::ordered_json;

// Heights outside this range are almost surely in the wrong unit (cm, mm).
constexpr double kMinHeightM = 0.5;
constexpr double kMaxHeightM = 2.6;

std::string Join(const std::vector<std::string>& names) {
  std::string out;
  for (size_t i = 0; i < names.size(); ++i) out += (i ? ", " : "") + names[i];
  return out;
}

std::string Dotted(const std::string& where, const std::string& key) {
  return where.empty() ? key : where + "." + key;
}

// Typed access to one JSON object, with errors naming the manifest and the full key.
class Fields {
 public:
  Fields(const json& obj, std::string path, std::string where)
      : obj_(obj), path_(std::move(path)), where_(std::move(where)) {}

  void RejectUnknown(const std::vector<std::string>& allowed, bool allow_x_prefix = false) const {
    for (auto it = obj_.begin(); it != obj_.end(); ++it) {
      if (allow_x_prefix && it.key().rfind("x_", 0) == 0) continue;
      if (std::find(allowed.begin(), allowed.end(), it.key()) == allowed.end()) {
        throw InputError(path_, "unknown key '", Dotted(where_, it.key()),
                         "' (allowed: ", Join(allowed),
                         allow_x_prefix ? "; user keys start with x_" : "", ")");
      }
    }
  }
  bool Has(const std::string& key) const { return obj_.contains(key); }
  std::string Key(const std::string& key) const { return Dotted(where_, key); }

  const json& Get(const std::string& key) const {
    auto it = obj_.find(key);
    if (it == obj_.end()) throw InputError(path_, "missing key '", Key(key), "'");
    return *it;
  }
  std::string String(const std::string& key) const {
    const json& v = Get(key);
    if (!v.is_string()) Wrong(key, "a string", v);
    return v.get<std::string>();
  }
  std::string String(const std::string& key, const std::string& fallback) const {
    return Has(key) ? String(key) : fallback;
  }
  double Number(const std::string& key) const {
    const json& v = Get(key);
    if (!v.is_number()) Wrong(key, "a number", v);
    const double d = v.get<double>();
    if (!std::isfinite(d)) throw InputError(path_, "key '", Key(key), "' is not finite");
    return d;
  }
  int Int(const std::string& key) const {
    const json& v = Get(key);
    if (!v.is_number_integer()) Wrong(key, "an integer", v);
    return v.get<int>();
  }
  int Int(const std::string& key, int fallback) const { return Has(key) ? Int(key) : fallback; }
  [[noreturn]] void Wrong(const std::string& key, const char* expected, const json& v) const {
    throw InputError(path_, "key '", Key(key), "' must be ", expected, ", got ", v.type_name(), " ",
                     v.dump());
  }
  [[noreturn]] void Fail(const std::string& key, const std::string& what) const {
    throw InputError(path_, "key '", Key(key), "': ", what);
  }
  const std::string& path() const { return path_; }

 private:
  const json& obj_;
  std::string path_;
  std::string where_;
};

const json& RequireObject(const json& v, const std::string& path, const std::string& key) {
  if (!v.is_object()) {
    throw InputError(path, "key '", key, "' must be an object, got ", v.type_name());
  }
  return v;
}

int SmplJointIndex(const std::string& name) {
  const auto& names = SmplJointNames();
  for (int j = 0; j < kSmplNumJoints; ++j) {
    if (names[j] == name) return j;
  }
  return -1;
}

bool ValidSensorName(const std::string& name) {
  if (name.empty() || name.front() == '#') return false;
  for (char c : name) {
    if (c == ',' || c == '\n' || c == '\r' || c == '"') return false;
  }
  return name.front() != ' ' && name.back() != ' ' && name.front() != '\t' && name.back() != '\t';
}

void RequireFile(const Capture& c, const std::string& manifest, const std::string& key,
                 const std::string& relative, bool folder = false) {
  const std::string resolved = c.Resolve(relative);
  std::error_code ec;
  const bool ok = folder ? fs::is_directory(resolved, ec) : fs::is_regular_file(resolved, ec);
  if (!ok) {
    throw InputError(manifest, "key '", key, "': ", folder ? "folder" : "file", " '", relative,
                     "' not found (looked for ", resolved, ")");
  }
}

// The one check shared by Check() and the parser: returns "" or a message "key: problem".
bool EndsWith(const std::string& s, const std::string& suffix) {
  return s.size() >= suffix.size() && s.compare(s.size() - suffix.size(), suffix.size(), suffix) == 0;
}

CaptureCalibration ParseCalibration(const Fields& person, const std::string& manifest_path,
                                    const std::string& where) {
  const std::string cw = where + ".calibration";
  const Fields f(RequireObject(person.Get("calibration"), manifest_path, cw), manifest_path, cw);
  f.RejectUnknown({"pose", "start_s", "duration_s", "heading"});
  CaptureCalibration cal;
  cal.pose = f.String("pose");
  std::string why;
  if (!CheckCalibrationPoseSpec(cal.pose, &why)) f.Fail("pose", why);
  cal.start_s = f.Number("start_s");
  if (f.Has("duration_s")) cal.duration_s = f.Number("duration_s");
  if (!(cal.duration_s > 0.0)) f.Fail("duration_s", StrCat(cal.duration_s, " must be > 0 (s)"));
  cal.heading = f.String("heading", "");
  if (!cal.heading.empty() && !CheckCalibrationHeadingSpec(cal.heading, &why)) f.Fail("heading", why);
  return cal;
}

// The default heading: from the video where there is one; an IMU-only capture must declare it.
void FillDefaultHeadings(const std::string& manifest_path, Capture* c) {
  for (size_t p = 0; p < c->persons.size(); ++p) {
    auto& cal = c->persons[p].calibration;
    if (!cal || !cal->heading.empty()) continue;
    if (!c->video) {
      throw InputError(manifest_path, "key 'persons[", p, "].calibration.heading': required for a "
                       "capture without video (aligned:SENSOR@T, forward:SENSOR:x,y,z or given:FILE)");
    }
    cal->heading = "video";
  }
}

std::string StructuralProblem(const Capture& c) {
  if (c.version != kCaptureFormatVersion) {
    return StrCat("version: ", c.version, " is not supported (this vipcap reads version ",
                  kCaptureFormatVersion, ")");
  }
  if (!(c.imu_rate_hz > 0.0) || !std::isfinite(c.imu_rate_hz)) {
    return StrCat("imu_rate_hz: ", c.imu_rate_hz, " must be a positive rate (Hz)");
  }
  if (c.persons.empty()) return "persons: at least one person is required";
  std::set<std::string> ids;
  for (size_t p = 0; p < c.persons.size(); ++p) {
    const CapturePerson& person = c.persons[p];
    const std::string where = StrCat("persons[", p, "]");
    if (person.id.empty()) return where + ".id: must not be empty";
    if (!ids.insert(person.id).second) {
      return StrCat(where, ".id: '", person.id, "' is used by two persons");
    }
    if (person.gender != "male" && person.gender != "female" && person.gender != "neutral") {
      return StrCat(where, ".gender: '", person.gender,
                    "' must be \"male\", \"female\" or \"neutral\"");
    }
    if (person.body_model.empty()) return where + ".body_model: must not be empty";
    for (size_t b = 0; b < person.betas.size(); ++b) {
      if (!std::isfinite(person.betas[b])) return StrCat(where, ".betas[", b, "]: not finite");
    }
    if (person.height_m && !(*person.height_m >= kMinHeightM && *person.height_m <= kMaxHeightM)) {
      return StrCat(where, ".height_m: ", *person.height_m, " is not a body height in metres (",
                    kMinHeightM, "..", kMaxHeightM, ")");
    }
    if (person.imu.empty()) return where + ".imu: must name the person's IMU CSV";
    if (person.calibration) {
      const CaptureCalibration& cal = *person.calibration;
      std::string why;
      if (!CheckCalibrationPoseSpec(cal.pose, &why)) return StrCat(where, ".calibration.pose: ", why);
      if (!std::isfinite(cal.start_s)) return where + ".calibration.start_s: not finite";
      if (!(cal.duration_s > 0.0) || !std::isfinite(cal.duration_s)) {
        return StrCat(where, ".calibration.duration_s: ", cal.duration_s, " must be > 0 (s)");
      }
      if (!cal.heading.empty() && !CheckCalibrationHeadingSpec(cal.heading, &why)) {
        return StrCat(where, ".calibration.heading: ", why);
      }
    }
    if (person.sensors.empty()) return where + ".sensors: at least one sensor is required";
    std::set<std::string> names;
    for (size_t s = 0; s < person.sensors.size(); ++s) {
      const CaptureSensor& sensor = person.sensors[s];
      const std::string sw = StrCat(where, ".sensors[", s, "]");
      if (!ValidSensorName(sensor.name)) {
        return StrCat(sw, ".name: '", sensor.name,
                      "' must be non-empty, without commas, quotes, line breaks or surrounding "
                      "spaces, and not start with '#' (it is a CSV field)");
      }
      if (!names.insert(sensor.name).second) {
        return StrCat(sw, ".name: '", sensor.name, "' is used twice for this person");
      }
      if (sensor.site_vertex < 0 && sensor.site.empty()) {
        return sw + ".site: a landmark name or a vertex id is required";
      }
      if (sensor.site_vertex >= 0 && !sensor.site.empty()) {
        return sw + ".site: either a landmark name or a vertex id, not both";
      }
      const int joint = SmplJointIndex(sensor.bone);
      if (joint < 0) {
        return StrCat(
            sw, ".bone: '", sensor.bone, "' is not an SMPL joint (one of: ",
            Join(std::vector<std::string>(SmplJointNames().begin(), SmplJointNames().end())), ")");
      }
      if (sensor.bone_joint != joint) {
        return StrCat(sw, ".bone: bone_joint ", sensor.bone_joint, " does not match '", sensor.bone,
                      "' (", joint, ")");
      }
    }
  }
  const bool needs_video =
      c.detections.has_value() || !c.camera_intrinsics.empty() || !c.board.empty();
  if (needs_video && !c.video) {
    return "video: required when detections, camera or board are given";
  }
  if (c.video) {
    const CaptureVideo& v = *c.video;
    if (v.frames.empty() == v.file.empty()) {
      return "video: exactly one of 'frames' (a file pattern) and 'file' is required";
    }
    std::string problem;
    if (!v.frames.empty() && !CheckFramePattern(v.frames, &problem)) {
      return "video.frames: " + problem;
    }
    if (v.num_frames < 1) return StrCat("video.num_frames: ", v.num_frames, " must be ≥ 1");
    if (v.first_index < 0) return StrCat("video.first_index: ", v.first_index, " must be ≥ 0");
    if (!(c.video_rate_hz > 0.0) || !std::isfinite(c.video_rate_hz)) {
      return StrCat("video_rate_hz: ", c.video_rate_hz, " must be a positive rate (Hz)");
    }
    if (!std::isfinite(c.video_time_offset_s)) return "video_time_offset_s: not finite";
  }
  if (c.detections) {
    const CaptureDetections& d = *c.detections;
    if (d.folder.empty()) return "detections.folder: must not be empty";
    std::string problem;
    if (!CheckFramePattern(d.pattern, &problem)) return "detections.pattern: " + problem;
    if (d.first_index < 0) {
      return StrCat("detections.first_index: ", d.first_index, " must be ≥ 0");
    }
  }
  for (size_t p = 0; p < c.persons.size(); ++p) {
    const auto& cal = c.persons[p].calibration;
    if (cal && (cal->heading == "video" || cal->heading == "shared") && !c.video) {
      return StrCat("persons[", p, "].calibration.heading: \"", cal->heading,
                    "\" estimates the heading from the video, and the capture has none");
    }
  }
  return "";
}

void CheckFiles(const Capture& c, const std::string& manifest) {
  for (size_t p = 0; p < c.persons.size(); ++p) {
    const CapturePerson& person = c.persons[p];
    const std::string where = StrCat("persons[", p, "]");
    RequireFile(c, manifest, where + ".imu", person.imu);
    if (person.body_model != "builtin") {
      RequireFile(c, manifest, where + ".body_model", person.body_model);
    }
    if (person.calibration && EndsWith(person.calibration->pose, ".npy")) {
      RequireFile(c, manifest, where + ".calibration.pose", person.calibration->pose);
    }
  }
  if (c.video) {
    if (!c.video->file.empty()) {
      RequireFile(c, manifest, "video.file", c.video->file);
    } else {
      for (int f : {0, c.video->num_frames - 1}) {
        const std::string rel = FormatFramePattern(c.video->frames, f + c.video->first_index);
        RequireFile(c, manifest, StrCat("video.frames (frame ", f, ")"), rel);
      }
    }
  }
  if (c.detections) RequireFile(c, manifest, "detections.folder", c.detections->folder, true);
  if (!c.camera_intrinsics.empty()) {
    RequireFile(c, manifest, "camera.intrinsics", c.camera_intrinsics);
  }
  if (!c.board.empty()) RequireFile(c, manifest, "board", c.board);
  if (!c.reference.empty()) RequireFile(c, manifest, "reference", c.reference);
}

}  // namespace

bool CheckCalibrationPoseSpec(const std::string& pose, std::string* problem) {
  if (pose == "tpose" || pose == "apose" || pose == "npose" ||
      (pose.size() > 4 && EndsWith(pose, ".npy"))) {
    return true;
  }
  if (problem) *problem = StrCat("'", pose, "' must be \"tpose\", \"apose\", \"npose\" or a .npy of 72 values");
  return false;
}

bool CheckCalibrationHeadingSpec(const std::string& heading, std::string* problem) {
  if (heading == "video" || heading == "shared") return true;
  for (const char* prefix : {"aligned:", "forward:", "given:"}) {
    const std::string p(prefix);
    if (heading.rfind(p, 0) == 0 && heading.size() > p.size()) return true;
  }
  if (problem) {
    *problem = StrCat("'", heading, "' must be \"video\", \"shared\", \"aligned:SENSOR@T\", "
                      "\"forward:SENSOR:x,y,z\" or \"given:FILE\"");
  }
  return false;
}

const char* SensorRoleName(SensorRole role) {
  return role == SensorRole::kTracking ? "tracking" : "validation";
}

std::vector<std::string> CapturePerson::SensorNames() const {
  std::vector<std::string> names;
  for (const CaptureSensor& s : sensors) names.push_back(s.name);
  return names;
}

// ---- Frame patterns ------------------------------------------------------------------------

bool CheckFramePattern(const std::string& pattern, std::string* problem) {
  auto fail = [&](const std::string& what) {
    if (problem) *problem = StrCat("'", pattern, "': ", what);
    return false;
  };
  int conversions = 0;
  for (size_t i = 0; i < pattern.size(); ++i) {
    if (pattern[i] != '%') continue;
    if (i + 1 < pattern.size() && pattern[i + 1] == '%') {
      ++i;
      continue;
    }
    size_t j = i + 1;
    if (j < pattern.size() && pattern[j] == '0') ++j;  // zero padding flag
    const size_t width_begin = j;
    while (j < pattern.size() && std::isdigit(static_cast<unsigned char>(pattern[j]))) ++j;
    const size_t digits = j - width_begin;
    if (digits > 2 || (digits > 0 && std::stoi(pattern.substr(width_begin, digits)) > 20)) {
      return fail("field width above 20");
    }
    if (j >= pattern.size() || pattern[j] != 'd') {
      return fail("only %d, %Nd or %0Nd conversions are allowed (use %% for a literal %)");
    }
    ++conversions;
    i = j;
  }
  if (conversions != 1) {
    return fail(StrCat("needs exactly one integer field such as %06d, has ", conversions));
  }
  return true;
}

std::string FormatFramePattern(const std::string& pattern, int index) {
  std::string problem;
  VIPCAP_CHECK(CheckFramePattern(pattern, &problem), problem);
  VIPCAP_CHECK(index >= 0, "negative frame index ", index);
  std::string out;
  for (size_t i = 0; i < pattern.size(); ++i) {
    if (pattern[i] != '%') {
      out += pattern[i];
      continue;
    }
    if (pattern[i + 1] == '%') {
      out += '%';
      ++i;
      continue;
    }
    size_t j = i + 1;
    const bool zero_pad = pattern[j] == '0';
    int width = 0;
    while (std::isdigit(static_cast<unsigned char>(pattern[j])))
      width = 10 * width + (pattern[j++] - '0');
    std::string digits = std::to_string(index);
    if (static_cast<int>(digits.size()) < width) {
      digits.insert(0, width - digits.size(), zero_pad ? '0' : ' ');
    }
    out += digits;
    i = j;  // at 'd'
  }
  return out;
}

// ---- Capture -------------------------------------------------------------------------------

std::string Capture::ManifestPath() const {
  return (fs::path(folder.empty() ? "." : folder) / kCaptureManifestName).string();
}

std::string Capture::Resolve(const std::string& relative) const {
  const fs::path p(relative);
  if (p.is_absolute()) return p.lexically_normal().string();
  return (fs::path(folder.empty() ? "." : folder) / p).lexically_normal().string();
}

double Capture::VideoFrameTime(int frame) const {
  VIPCAP_CHECK(video_rate_hz > 0.0, "capture has no video rate");
  return video_time_offset_s + frame / video_rate_hz;
}

std::string Capture::VideoFramePath(int frame) const {
  VIPCAP_CHECK(video && !video->frames.empty(), "capture has no video frame pattern");
  return Resolve(FormatFramePattern(video->frames, frame + video->first_index));
}

std::string Capture::DetectionPath(int frame) const {
  VIPCAP_CHECK(detections.has_value(), "capture has no detections");
  return (fs::path(Resolve(detections->folder)) /
          FormatFramePattern(detections->pattern, frame + detections->first_index))
      .string();
}

bool Capture::Check(std::string* problem) const {
  const std::string p = StructuralProblem(*this);
  if (p.empty()) return true;
  if (problem) *problem = p;
  return false;
}

Capture ParseCaptureManifest(const std::string& text, const std::string& manifest_path,
                             const std::string& folder, bool check_files) {
  json doc;
  try {
    doc = json::parse(text);
  } catch (const json::parse_error& e) {
    throw InputError(manifest_path, "not valid JSON (truncated file?): ", e.what());
  }
  if (!doc.is_object()) throw InputError(manifest_path, "top level must be a JSON object");
  const Fields top(doc, manifest_path, "");
  top.RejectUnknown(
      {"format", "version", "description", "imu_rate_hz", "video_rate_hz", "video_time_offset_s",
       "persons", "video", "detections", "camera", "board", "reference"},
      /*allow_x_prefix=*/true);
  if (top.String("format") != kCaptureFormatName) {
    top.Fail("format", StrCat("'", top.String("format"), "' must be \"", kCaptureFormatName, "\""));
  }
  Capture c;
  c.folder = folder;
  c.version = top.Int("version");
  if (c.version != kCaptureFormatVersion) {
    top.Fail(
        "version",
        StrCat(c.version, " is not supported: this vipcap reads version ", kCaptureFormatVersion,
               c.version > kCaptureFormatVersion ? " (written by a newer vipcap?)" : ""));
  }
  c.description = top.String("description", "");
  c.imu_rate_hz = top.Number("imu_rate_hz");

  const json& persons = top.Get("persons");
  if (!persons.is_array()) top.Wrong("persons", "an array", persons);
  for (size_t p = 0; p < persons.size(); ++p) {
    const std::string where = StrCat("persons[", p, "]");
    const Fields f(RequireObject(persons[p], manifest_path, where), manifest_path, where);
    f.RejectUnknown({"id", "gender", "body_model", "betas", "height_m", "imu", "sensors",
                     "calibration"});
    CapturePerson person;
    person.id = f.String("id");
    person.gender = f.String("gender");
    person.body_model = f.String("body_model", "builtin");
    if (f.Has("betas")) {
      const json& betas = f.Get("betas");
      if (!betas.is_array()) f.Wrong("betas", "an array of numbers", betas);
      for (size_t b = 0; b < betas.size(); ++b) {
        if (!betas[b].is_number()) f.Wrong(StrCat("betas[", b, "]"), "a number", betas[b]);
        person.betas.push_back(betas[b].get<double>());
      }
    }
    if (f.Has("height_m")) person.height_m = f.Number("height_m");
    person.imu = f.String("imu");
    if (f.Has("calibration")) person.calibration = ParseCalibration(f, manifest_path, where);
    const json& sensors = f.Get("sensors");
    if (!sensors.is_array()) f.Wrong("sensors", "an array", sensors);
    for (size_t s = 0; s < sensors.size(); ++s) {
      const std::string sw = StrCat(where, ".sensors[", s, "]");
      const Fields g(RequireObject(sensors[s], manifest_path, sw), manifest_path, sw);
      g.RejectUnknown({"name", "site", "bone", "role"});
      CaptureSensor sensor;
      sensor.name = g.String("name");
      const json& site = g.Get("site");
      if (site.is_string()) {
        sensor.site = site.get<std::string>();
      } else if (site.is_number_integer() && site.get<long long>() >= 0 &&
                 site.get<long long>() < (1LL << 31)) {
        sensor.site_vertex = site.get<int>();
      } else {
        g.Wrong("site", "a landmark name or a vertex id (integer ≥ 0)", site);
      }
      sensor.bone = g.String("bone");
      sensor.bone_joint = SmplJointIndex(sensor.bone);
      const std::string role = g.String("role", "tracking");
      if (role == "tracking") {
        sensor.role = SensorRole::kTracking;
      } else if (role == "validation") {
        sensor.role = SensorRole::kValidation;
      } else {
        g.Fail("role", StrCat("'", role, "' must be \"tracking\" or \"validation\""));
      }
      person.sensors.push_back(std::move(sensor));
    }
    c.persons.push_back(std::move(person));
  }

  if (top.Has("video")) {
    const Fields v(RequireObject(top.Get("video"), manifest_path, "video"), manifest_path, "video");
    v.RejectUnknown({"frames", "file", "num_frames", "first_index"});
    CaptureVideo video;
    video.frames = v.String("frames", "");
    video.file = v.String("file", "");
    video.num_frames = v.Int("num_frames");
    video.first_index = v.Int("first_index", 0);
    c.video = video;
    c.video_rate_hz = top.Number("video_rate_hz");
    if (top.Has("video_time_offset_s") && top.Get("video_time_offset_s").is_string()) {
      if (top.Get("video_time_offset_s").get<std::string>() != "estimate") {
        top.Fail("video_time_offset_s", "a number (s) or \"estimate\"");
      }
      c.estimate_video_time_offset = true;
      c.video_time_offset_s = 0.0;
    } else {
      c.video_time_offset_s = top.Number("video_time_offset_s");
    }
  } else {
    for (const char* key : {"video_rate_hz", "video_time_offset_s"}) {
      if (top.Has(key)) top.Fail(key, "given without a 'video'");
    }
  }
  if (top.Has("detections")) {
    const Fields d(RequireObject(top.Get("detections"), manifest_path, "detections"), manifest_path,
                   "detections");
    d.RejectUnknown({"folder", "format", "pattern", "first_index"});
    CaptureDetections det;
    det.folder = d.String("folder");
    const std::string format = d.String("format");
    if (!ParseKeypointFormat(format, &det.format)) {
      d.Fail("format", StrCat("'", format, "' must be \"BODY_25\" or \"COCO_18\""));
    }
    det.pattern = d.String("pattern");
    det.first_index = d.Int("first_index", 0);
    c.detections = det;
  }
  if (top.Has("camera")) {
    const Fields cam(RequireObject(top.Get("camera"), manifest_path, "camera"), manifest_path,
                     "camera");
    cam.RejectUnknown({"intrinsics"});
    c.camera_intrinsics = cam.String("intrinsics");
    if (c.camera_intrinsics.empty()) cam.Fail("intrinsics", "must not be empty");
  }
  if (top.Has("board")) {
    c.board = top.String("board");
    if (c.board.empty()) top.Fail("board", "must not be empty (omit the key instead)");
  }
  if (top.Has("reference")) {
    c.reference = top.String("reference");
    if (c.reference.empty()) top.Fail("reference", "must not be empty (omit the key instead)");
  }

  FillDefaultHeadings(manifest_path, &c);
  const std::string problem = StructuralProblem(c);
  if (!problem.empty()) {
    const size_t colon = problem.find(": ");  // "KEY: what"; keys never hold ": "
    throw InputError(manifest_path, "key '", problem.substr(0, colon),
                     "': ", problem.substr(colon + 2));
  }
  if (check_files) CheckFiles(c, manifest_path);
  return c;
}

Capture ReadCapture(const std::string& folder_or_manifest) {
  std::error_code ec;
  fs::path manifest(folder_or_manifest);
  if (fs::is_directory(manifest, ec)) manifest /= kCaptureManifestName;
  if (!fs::is_regular_file(manifest, ec)) {
    throw InputError(manifest.string(), "capture manifest not found (a capture folder holds ",
                     kCaptureManifestName, ")");
  }
  const std::string folder =
      manifest.has_parent_path() ? manifest.parent_path().string() : std::string(".");
  return ParseCaptureManifest(ReadFileText(manifest.string()), manifest.string(), folder,
                              /*check_files=*/true);
}

std::string FormatCaptureManifest(const Capture& c) {
  std::string problem;
  VIPCAP_CHECK(c.Check(&problem), "invalid capture: ", problem);
  ordered_json doc;
  doc["format"] = kCaptureFormatName;
  doc["version"] = c.version;
  if (!c.description.empty()) doc["description"] = c.description;
  doc["imu_rate_hz"] = c.imu_rate_hz;
  if (c.video) {
    doc["video_rate_hz"] = c.video_rate_hz;
    if (c.estimate_video_time_offset) {
      doc["video_time_offset_s"] = "estimate";
    } else {
      doc["video_time_offset_s"] = c.video_time_offset_s;
    }
  }
  doc["persons"] = ordered_json::array();
  for (const CapturePerson& person : c.persons) {
    ordered_json p;
    p["id"] = person.id;
    p["gender"] = person.gender;
    p["body_model"] = person.body_model;
    if (!person.betas.empty()) p["betas"] = person.betas;
    if (person.height_m) p["height_m"] = *person.height_m;
    p["imu"] = person.imu;
    if (person.calibration) {
      const CaptureCalibration& cal = *person.calibration;
      ordered_json jc;
      jc["pose"] = cal.pose;
      jc["start_s"] = cal.start_s;
      jc["duration_s"] = cal.duration_s;
      if (!cal.heading.empty()) jc["heading"] = cal.heading;
      p["calibration"] = std::move(jc);
    }
    p["sensors"] = ordered_json::array();
    for (const CaptureSensor& s : person.sensors) {
      ordered_json js;
      js["name"] = s.name;
      if (s.site_vertex >= 0) {
        js["site"] = s.site_vertex;
      } else {
        js["site"] = s.site;
      }
      js["bone"] = s.bone;
      js["role"] = SensorRoleName(s.role);
      p["sensors"].push_back(std::move(js));
    }
    doc["persons"].push_back(std::move(p));
  }
  if (c.video) {
    ordered_json v;
    if (!c.video->frames.empty()) v["frames"] = c.video->frames;
    if (!c.video->file.empty()) v["file"] = c.video->file;
    v["num_frames"] = c.video->num_frames;
    if (c.video->first_index != 0) v["first_index"] = c.video->first_index;
    doc["video"] = std::move(v);
  }
  if (c.detections) {
    ordered_json d;
    d["folder"] = c.detections->folder;
    d["format"] = KeypointFormatName(c.detections->format);
    d["pattern"] = c.detections->pattern;
    if (c.detections->first_index != 0) d["first_index"] = c.detections->first_index;
    doc["detections"] = std::move(d);
  }
  if (!c.camera_intrinsics.empty()) doc["camera"] = {{"intrinsics", c.camera_intrinsics}};
  if (!c.board.empty()) doc["board"] = c.board;
  if (!c.reference.empty()) doc["reference"] = c.reference;
  return doc.dump(2) + "\n";
}

void WriteCaptureManifest(const Capture& capture) {
  WriteTextAtomically(capture.ManifestPath(), FormatCaptureManifest(capture));
}

// ---- Reading the parts ---------------------------------------------------------------------

ImuRecording ReadCaptureImu(const Capture& capture, int person) {
  VIPCAP_CHECK(person >= 0 && person < static_cast<int>(capture.persons.size()), "person ", person,
               " out of range");
  const CapturePerson& p = capture.persons[person];
  return ReadImuCsv(capture.Resolve(p.imu), p.SensorNames());
}

std::vector<FrameDetections> ReadCaptureDetections(const Capture& capture, int* num_missing) {
  VIPCAP_CHECK(capture.detections && capture.video, "capture has no detections");
  std::vector<std::string> paths;
  for (int f = 0; f < capture.video->num_frames; ++f) paths.push_back(capture.DetectionPath(f));
  return ReadOpenPoseSequence(paths, capture.detections->format, num_missing);
}

CameraIntrinsics ReadCaptureCamera(const Capture& capture) {
  VIPCAP_CHECK(!capture.camera_intrinsics.empty(), "capture has no camera intrinsics");
  return ReadCameraYaml(capture.Resolve(capture.camera_intrinsics));
}

Board ReadCaptureBoard(const Capture& capture) {
  VIPCAP_CHECK(!capture.board.empty(), "capture has no board");
  return ReadBoardJson(capture.Resolve(capture.board));
}

void CheckCaptureBodyModel(const Capture& capture, int person, const BodyModel& model) {
  VIPCAP_CHECK(person >= 0 && person < static_cast<int>(capture.persons.size()), "person ", person,
               " out of range");
  const CapturePerson& p = capture.persons[person];
  const std::string manifest = capture.ManifestPath();
  const std::string where = StrCat("persons[", person, "]");
  if (static_cast<int>(p.betas.size()) > model.num_betas()) {
    throw InputError(manifest, "key '", where, ".betas': ", p.betas.size(), " values, body model '",
                     model.name(), "' has ", model.num_betas());
  }
  if (model.num_joints() != kSmplNumJoints) {
    throw InputError(manifest, "key '", where, ".body_model': '", model.name(), "' has ",
                     model.num_joints(), " joints, sensors name SMPL's ", kSmplNumJoints);
  }
  for (size_t s = 0; s < p.sensors.size(); ++s) {
    const CaptureSensor& sensor = p.sensors[s];
    const std::string key = StrCat(where, ".sensors[", s, "].site");
    if (sensor.site_vertex >= 0) {
      if (sensor.site_vertex >= model.num_vertices()) {
        throw InputError(manifest, "key '", key, "': vertex ", sensor.site_vertex,
                         " is out of range (body model '", model.name(), "' has ",
                         model.num_vertices(), " vertices)");
      }
    } else if (!model.HasLandmark(sensor.site)) {
      std::vector<std::string> known;
      for (const auto& [name, vertex] : model.data().landmarks) known.push_back(name);
      throw InputError(manifest, "key '", key, "': landmark '", sensor.site,
                       "' is not in body model '", model.name(), "' (has: ", Join(known), ")");
    }
  }
}

}  // namespace vipcap
