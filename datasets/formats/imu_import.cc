#include "datasets/formats/imu_import.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <set>

#include "body/body_model.h"
#include "core/error.h"
#include "core/file_util.h"
#include "datasets/formats/imu_csv.h"
#include "inertial/imu_resample.h"
#include "inertial/totalcapture.h"
#include "inertial/xsens_dot.h"
#include "inertial/xsens_mtm.h"

namespace fs = std::filesystem;

namespace vipcap {
namespace {

using nlohmann::json;

constexpr const char* kSensorMapFormat = "vipcap-sensor-map";
constexpr int kSensorMapVersion = 1;

// Files of `ext` in a folder, sorted.
std::vector<std::string> FilesIn(const std::string& folder, const std::string& ext) {
  std::vector<std::string> files;
  for (const fs::directory_entry& e : fs::directory_iterator(folder)) {
    if (e.is_regular_file() && e.path().extension() == ext) files.push_back(e.path().string());
  }
  std::sort(files.begin(), files.end());
  if (files.empty()) throw InputError(folder, "no *", ext, " files in this folder");
  return files;
}

ImuRecording ReadXsensInput(const std::string& input, const ImuImportOptions& o,
                            std::vector<std::string>* files) {
  const bool is_dir = fs::is_directory(input);
  ImuRecording rec;
  rec.source = input;
  if (o.format == "xsens-mtm") {
    if (is_dir) {
      *files = FilesIn(input, ".txt");
      return ReadXsensMtmFolder(input);
    }
    *files = {input};
    rec.sensors.push_back(ReadXsensMtmFile(input));
    return rec;
  }
  DotOptions dot;
  dot.rate_hz = o.input_rate_hz;
  *files = is_dir ? FilesIn(input, ".csv") : std::vector<std::string>{input};
  for (const std::string& f : *files) rec.sensors.push_back(ReadXsensDotCsv(f, "", dot));
  return rec;
}

}  // namespace

const std::vector<std::string>& ImuImportFormats() {
  static const std::vector<std::string> formats = {"xsens-mtm", "xsens-dot", "dip", "totalcapture",
                                                   "csv"};
  return formats;
}

std::string ImuImportFormatList() {
  std::string out;
  for (const std::string& f : ImuImportFormats()) out += (out.empty() ? "" : ", ") + f;
  return out;
}

ImuRecording ReadImuRecording(const std::string& input, const ImuImportOptions& o,
                              std::vector<std::string>* files_read) {
  std::vector<std::string> local;
  std::vector<std::string>* files = files_read ? files_read : &local;
  const auto& formats = ImuImportFormats();
  if (std::find(formats.begin(), formats.end(), o.format) == formats.end()) {
    throw InputError(input, "format '", o.format, "' is not one of ", ImuImportFormatList());
  }
  std::error_code ec;
  if (!fs::exists(input, ec)) throw InputError(input, "not found");
  if (o.format == "xsens-mtm" || o.format == "xsens-dot") return ReadXsensInput(input, o, files);
  if (fs::is_directory(input, ec)) {
    throw InputError(input, "is a folder; format ", o.format, " reads one file");
  }
  *files = {input};
  if (o.format == "dip") {
    DipOptions dip;
    if (o.input_rate_hz > 0.0) dip.rate_hz = o.input_rate_hz;
    dip.acc = o.dip_acc;
    dip.frame = o.dip_frame;
    return ReadDipNpz(input, dip).imu;
  }
  if (o.format == "totalcapture") {
    TotalCaptureOptions tc;
    if (o.input_rate_hz > 0.0) tc.rate_hz = o.input_rate_hz;
    return ReadTotalCaptureSensors(input, tc);
  }
  ImuRecording rec = ReadImuCsv(input);  // "csv"
  rec.source = input;
  return rec;
}

std::string DetectImuFormat(const std::string& input) {
  std::error_code ec;
  if (!fs::is_regular_file(input, ec)) return "";
  std::ifstream in(input, std::ios::binary);
  std::string line;
  for (int n = 0; n < 1000 && std::getline(in, line); ++n) {
    if (!line.empty() && line.back() == '\r') line.pop_back();
    const size_t first = line.find_first_not_of(" \t");
    if (first == std::string::npos || line[first] == '#') continue;
    std::string compact;
    for (char c : line) {
      if (c != ' ' && c != '\t') compact += c;
    }
    return compact.rfind("time_s,sensor,qw,qx,qy,qz,", 0) == 0 ? "csv" : "";
  }
  return "";
}

ImuRecording ResampleImuRecording(const ImuRecording& rec, double rate_hz) {
  double t0 = -1e300, t1 = 1e300;
  for (const ImuSensorData& s : rec.sensors) {
    if (s.num_samples() == 0) throw InputError(rec.source, "sensor '", s.name, "' has no samples");
    t0 = std::max(t0, s.time_s.front());
    t1 = std::min(t1, s.time_s.back());
  }
  if (!(t1 >= t0)) {
    throw InputError(rec.source, "the sensors' time spans do not overlap (latest start ", t0,
                     " s, earliest end ", t1, " s): nothing to resample onto one clock");
  }
  ImuRecording out;
  out.source = rec.source;
  out.sensors = ResampleImu(rec.sensors, rate_hz, t0, t1);
  return out;
}

double NominalImuRate(const ImuRecording& rec) {
  for (const ImuSensorData& s : rec.sensors) {
    const double period = MedianSamplePeriod(s);
    if (!(period > 0.0)) continue;
    const double rate = 1.0 / period;
    const double whole = std::round(rate);
    return whole > 0.0 && std::abs(rate - whole) <= 1e-3 * whole ? whole : rate;
  }
  return 0.0;
}

// ---- Sensor maps -----------------------------------------------------------------------------

namespace {

// The capture's own validation of a sensor list (names, sites, bones), with its
// "persons[0].sensors[k].key: what" message turned into the map's "sensors[k].key".
void CheckMapSensors(const SensorMap& map) {
  Capture c;
  c.imu_rate_hz = 1.0;
  CapturePerson person;
  person.id = "map";
  person.gender = "neutral";
  person.imu = "imu.csv";
  for (const SensorMapEntry& e : map.entries) person.sensors.push_back(e.sensor);
  c.persons.push_back(person);
  std::string problem;
  if (c.Check(&problem)) return;
  const std::string prefix = "persons[0].";
  if (problem.rfind(prefix, 0) == 0) problem = problem.substr(prefix.size());
  const size_t colon = problem.find(": ");
  throw InputError(map.path, "key '", problem.substr(0, colon), "': ", problem.substr(colon + 2));
}

void RejectUnknownKeys(const json& obj, const std::vector<std::string>& allowed,
                       const std::string& path, const std::string& where, bool allow_x) {
  for (auto it = obj.begin(); it != obj.end(); ++it) {
    if (allow_x && it.key().rfind("x_", 0) == 0) continue;
    if (std::find(allowed.begin(), allowed.end(), it.key()) != allowed.end()) continue;
    std::string list;
    for (const std::string& a : allowed) list += (list.empty() ? "" : ", ") + a;
    throw InputError(path, "unknown key '", where, it.key(), "' (allowed: ", list,
                     allow_x ? "; comments go in keys starting with x_" : "", ")");
  }
}

std::string StringKey(const json& obj, const std::string& key, const std::string& path,
                      const std::string& where, const std::string* fallback = nullptr) {
  const auto it = obj.find(key);
  if (it == obj.end()) {
    if (fallback) return *fallback;
    throw InputError(path, "missing key '", where, key, "'");
  }
  if (!it->is_string()) {
    throw InputError(path, "key '", where, key, "': expected a string, got ", it->dump());
  }
  return it->get<std::string>();
}

SensorMapEntry ParseEntry(const json& e, const std::string& path, const std::string& where) {
  if (!e.is_object()) throw InputError(path, "key '", where, "': expected an object, got ", e.dump());
  const std::string w = where + ".";
  RejectUnknownKeys(e, {"id", "name", "bone", "site", "role"}, path, w, false);
  SensorMapEntry entry;
  entry.id = StringKey(e, "id", path, w);
  if (entry.id.empty()) throw InputError(path, "key '", w, "id': must not be empty");
  entry.sensor.name = StringKey(e, "name", path, w, &entry.id);
  entry.sensor.bone = StringKey(e, "bone", path, w);
  const auto& joints = SmplJointNames();
  const auto joint = std::find(joints.begin(), joints.end(), entry.sensor.bone);
  entry.sensor.bone_joint = joint == joints.end() ? -1 : static_cast<int>(joint - joints.begin());
  const auto site = e.find("site");
  if (site == e.end()) throw InputError(path, "missing key '", w, "site'");
  if (site->is_string()) {
    entry.sensor.site = site->get<std::string>();
  } else if (site->is_number_integer() && site->get<long long>() >= 0 &&
             site->get<long long>() < (1LL << 31)) {
    entry.sensor.site_vertex = site->get<int>();
  } else {
    throw InputError(path, "key '", w, "site': expected a landmark name or a vertex id "
                     "(integer ≥ 0), got ", site->dump());
  }
  const std::string tracking = "tracking";
  const std::string role = StringKey(e, "role", path, w, &tracking);
  if (role != "tracking" && role != "validation") {
    throw InputError(path, "key '", w, "role': '", role, "' must be \"tracking\" or \"validation\"");
  }
  entry.sensor.role = role == "tracking" ? SensorRole::kTracking : SensorRole::kValidation;
  return entry;
}

}  // namespace

SensorMap ParseSensorMap(const std::string& text, const std::string& path) {
  json doc;
  try {
    doc = json::parse(text);
  } catch (const json::parse_error& e) {
    throw InputError(path, "not valid JSON (truncated file?): ", e.what());
  }
  if (!doc.is_object()) throw InputError(path, "top level must be a JSON object");
  RejectUnknownKeys(doc, {"format", "version", "description", "sensors"}, path, "", true);
  if (StringKey(doc, "format", path, "") != kSensorMapFormat) {
    throw InputError(path, "key 'format': must be \"", kSensorMapFormat, "\"");
  }
  const auto version = doc.find("version");
  if (version == doc.end()) throw InputError(path, "missing key 'version'");
  if (!version->is_number_integer() || version->get<long long>() != kSensorMapVersion) {
    throw InputError(path, "key 'version': ", version->dump(), " is not supported (this vipcap "
                     "reads version ", kSensorMapVersion, ")");
  }
  SensorMap map;
  map.path = path;
  const std::string none;
  map.description = StringKey(doc, "description", path, "", &none);
  const auto sensors = doc.find("sensors");
  if (sensors == doc.end()) throw InputError(path, "missing key 'sensors'");
  if (!sensors->is_array() || sensors->empty()) {
    throw InputError(path, "key 'sensors': expected a non-empty array of sensors, got ",
                     sensors->dump().substr(0, 80));
  }
  std::set<std::string> ids;
  for (size_t k = 0; k < sensors->size(); ++k) {
    const std::string where = StrCat("sensors[", k, "]");
    map.entries.push_back(ParseEntry((*sensors)[k], path, where));
    if (!ids.insert(map.entries.back().id).second) {
      throw InputError(path, "key '", where, ".id': '", map.entries.back().id, "' is listed twice");
    }
  }
  CheckMapSensors(map);
  return map;
}

SensorMap ReadSensorMap(const std::string& path) { return ParseSensorMap(ReadFileText(path), path); }

ImuRecording ApplySensorMap(const SensorMap& map, const ImuRecording& rec,
                            std::vector<std::string>* dropped) {
  ImuRecording out;
  out.source = rec.source;
  std::set<std::string> used;
  for (size_t k = 0; k < map.entries.size(); ++k) {
    const SensorMapEntry& e = map.entries[k];
    const ImuSensorData* s = rec.Find(e.id);
    if (!s) {
      std::string has;
      for (const ImuSensorData& r : rec.sensors) has += (has.empty() ? "" : ", ") + r.name;
      throw InputError(map.path, "key 'sensors[", k, "].id': sensor '", e.id, "' has no data in ",
                       rec.source, " (its sensors: ", has, ")");
    }
    out.sensors.push_back(*s);
    out.sensors.back().name = e.sensor.name;
    used.insert(e.id);
  }
  if (dropped) {
    dropped->clear();
    for (const ImuSensorData& r : rec.sensors) {
      if (!used.count(r.name)) dropped->push_back(r.name);
    }
  }
  return out;
}

std::string RemapImuCsvText(const std::string& text, const std::string& path, const SensorMap& map) {
  std::map<std::string, std::string> names;
  for (const SensorMapEntry& e : map.entries) names[e.id] = e.sensor.name;
  std::string out;
  bool header = true;
  size_t start = 0, line_no = 0;
  while (start < text.size()) {
    size_t end = text.find('\n', start);
    if (end == std::string::npos) end = text.size();
    std::string line = text.substr(start, end - start);
    start = end + 1;
    ++line_no;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    const size_t first = line.find_first_not_of(" \t");
    if (first == std::string::npos || line[first] == '#') continue;
    if (header) {
      out += line + "\n";
      header = false;
      continue;
    }
    const size_t c1 = line.find(',');
    const size_t c2 = c1 == std::string::npos ? std::string::npos : line.find(',', c1 + 1);
    if (c2 == std::string::npos) throw InputError(path, "line ", line_no, ": fewer than 3 fields");
    std::string sensor = line.substr(c1 + 1, c2 - c1 - 1);
    sensor.erase(0, sensor.find_first_not_of(" \t"));
    sensor.erase(sensor.find_last_not_of(" \t") + 1);
    const auto it = names.find(sensor);
    if (it == names.end()) continue;
    out += line.substr(0, c1 + 1) + it->second + line.substr(c2) + "\n";
  }
  return out;
}

}  // namespace vipcap
