#include "datasets/formats/imu_csv.h"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <limits>
#include <map>
#include <unordered_map>

#include "core/error.h"
#include "core/file_util.h"
#include "core/rotation.h"

namespace vipcap {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
// A finite quaternion further than this from unit norm is a format error, not noise: files
// with 4 decimals are within ~2e-4.
constexpr double kQuaternionNormTolerance = 1e-2;
// Below this norm a quaternion is a dropout marker (all zeros).
constexpr double kZeroQuaternionNorm = 1e-6;

const std::vector<std::string> kBaseColumns = {"time_s", "sensor", "qw", "qx", "qy",
                                               "qz",     "ax",     "ay", "az"};
const std::vector<std::string> kGyroColumns = {"gx", "gy", "gz"};
const std::vector<std::string> kMagColumns = {"mx", "my", "mz"};

std::string_view Trim(std::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t')) s.remove_prefix(1);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t' || s.back() == '\r')) {
    s.remove_suffix(1);
  }
  return s;
}

void SplitFields(std::string_view line, std::vector<std::string_view>* fields) {
  fields->clear();
  size_t start = 0;
  while (true) {
    const size_t comma = line.find(',', start);
    if (comma == std::string_view::npos) {
      fields->push_back(Trim(line.substr(start)));
      return;
    }
    fields->push_back(Trim(line.substr(start, comma - start)));
    start = comma + 1;
  }
}

enum class ParseStatus { kOk, kEmpty, kBad };

// Locale-independent; accepts a leading '+', "nan", "inf". Whole field must be consumed.
ParseStatus ParseDouble(std::string_view field, double* value) {
  if (field.empty()) {
    *value = kNaN;
    return ParseStatus::kEmpty;
  }
  if (field.front() == '+') field.remove_prefix(1);
  const char* end = field.data() + field.size();
  const auto result = std::from_chars(field.data(), end, *value);
  if (result.ec == std::errc::result_out_of_range) {
    // Overflow/underflow: from_chars leaves value unchanged; treat as non-finite data.
    *value = kNaN;
    return result.ptr == end ? ParseStatus::kOk : ParseStatus::kBad;
  }
  if (result.ec != std::errc() || result.ptr != end) return ParseStatus::kBad;
  return ParseStatus::kOk;
}

std::string JoinNames(const std::vector<std::string>& names) {
  std::string out;
  for (size_t i = 0; i < names.size(); ++i) {
    if (i) out += ", ";
    out += names[i];
  }
  return out;
}

std::string FormatDouble(double v) {
  if (std::isnan(v)) return "nan";
  if (std::isinf(v)) return v > 0 ? "inf" : "-inf";
  char buf[64];
  const auto result = std::to_chars(buf, buf + sizeof(buf), v);
  return std::string(buf, result.ptr);
}

}  // namespace

// ---- Reading -------------------------------------------------------------------------------

ImuRecording ParseImuCsv(const std::string& text, const std::string& path,
                         const std::vector<std::string>& expected_sensors) {
  ImuRecording rec;
  rec.source = path;
  std::unordered_map<std::string, int> index;
  std::vector<int> last_line;  // per sensor, line of its previous sample
  const bool fixed_sensors = !expected_sensors.empty();
  for (const std::string& name : expected_sensors) {
    if (index.count(name)) {
      throw InputError(path, "sensor '", name, "' is expected twice (duplicate in the manifest)");
    }
    index[name] = static_cast<int>(rec.sensors.size());
    rec.sensors.emplace_back();
    rec.sensors.back().name = name;
    last_line.push_back(0);
  }

  bool have_header = false;
  bool has_gyro = false, has_mag = false;
  size_t num_columns = 0;
  std::vector<std::string> header_names;
  int gyro_col = -1, mag_col = -1;
  std::vector<std::string_view> fields;
  size_t pos = 0;
  int line_no = 0;
  while (pos < text.size()) {
    size_t eol = text.find('\n', pos);
    if (eol == std::string::npos) eol = text.size();
    std::string_view line(text.data() + pos, eol - pos);
    pos = eol + 1;
    ++line_no;
    const std::string_view trimmed = Trim(line);
    if (trimmed.empty() || trimmed.front() == '#') continue;
    SplitFields(trimmed, &fields);

    if (!have_header) {
      std::vector<std::string> names(fields.begin(), fields.end());
      const size_t base = kBaseColumns.size();
      bool ok = names.size() >= base &&
                std::equal(kBaseColumns.begin(), kBaseColumns.end(), names.begin());
      size_t col = base;
      if (ok && names.size() >= col + 3 &&
          std::equal(kGyroColumns.begin(), kGyroColumns.end(), names.begin() + col)) {
        has_gyro = true;
        gyro_col = static_cast<int>(col);
        col += 3;
      }
      if (ok && names.size() >= col + 3 &&
          std::equal(kMagColumns.begin(), kMagColumns.end(), names.begin() + col)) {
        has_mag = true;
        mag_col = static_cast<int>(col);
        col += 3;
      }
      if (!ok || col != names.size()) {
        throw InputError(path, "line ", line_no, ": expected the header '", JoinNames(kBaseColumns),
                         "' optionally followed by 'gx, gy, gz' and/or 'mx, my, mz' (in that "
                         "order, comma-separated), got '",
                         std::string(trimmed), "'");
      }
      num_columns = names.size();
      header_names = names;
      have_header = true;
      for (ImuSensorData& s : rec.sensors) {
        s.has_gyro = has_gyro;
        s.has_mag = has_mag;
      }
      continue;
    }

    if (fields.size() != num_columns) {
      throw InputError(path, "line ", line_no, ": ", fields.size(), " columns, the header has ",
                       num_columns, pos > text.size() ? " (truncated last line?)" : "");
    }
    double t;
    if (ParseDouble(fields[0], &t) != ParseStatus::kOk || !std::isfinite(t)) {
      throw InputError(path, "line ", line_no, ": time_s '", std::string(fields[0]),
                       "' is not a finite number (time is structural and cannot be masked)");
    }
    const std::string name(fields[1]);
    if (name.empty()) throw InputError(path, "line ", line_no, ": empty sensor name");
    auto it = index.find(name);
    if (it == index.end()) {
      if (fixed_sensors) {
        throw InputError(path, "line ", line_no, ": unknown sensor '", name,
                         "' (the manifest lists: ", JoinNames(expected_sensors), ")");
      }
      it = index.emplace(name, static_cast<int>(rec.sensors.size())).first;
      rec.sensors.emplace_back();
      rec.sensors.back().name = name;
      rec.sensors.back().has_gyro = has_gyro;
      rec.sensors.back().has_mag = has_mag;
      last_line.push_back(0);
    }
    ImuSensorData& sensor = rec.sensors[it->second];
    if (!sensor.time_s.empty() && !(t > sensor.time_s.back())) {
      throw InputError(path, "line ", line_no, ": time ", FormatDouble(t), " s of sensor '", name,
                       "' is not after its previous sample (", FormatDouble(sensor.time_s.back()),
                       " s at line ", last_line[it->second],
                       "); time must increase strictly per sensor");
    }

    double v[7];
    bool data_finite = true;  // quaternion and acceleration
    auto parse_field = [&](size_t col, double* out) {
      if (ParseDouble(fields[col], out) == ParseStatus::kBad) {
        throw InputError(path, "line ", line_no, ": column '", header_names[col], "': '",
                         std::string(fields[col]), "' is not a number");
      }
      if (!std::isfinite(*out)) *out = kNaN;
    };
    for (size_t c = 2; c < kBaseColumns.size(); ++c) {
      parse_field(c, &v[c - 2]);
      if (std::isnan(v[c - 2])) data_finite = false;
    }
    Eigen::Quaterniond q = QuaternionFromWxyz(v[0], v[1], v[2], v[3]);
    const Eigen::Vector3d acc(v[4], v[5], v[6]);
    if (q.coeffs().allFinite()) {
      const double norm = q.norm();
      if (norm < kZeroQuaternionNorm) {
        q = QuaternionFromWxyz(kNaN, kNaN, kNaN, kNaN);
        data_finite = false;
      } else if (std::abs(norm - 1.0) > kQuaternionNormTolerance) {
        throw InputError(path, "line ", line_no, ": quaternion (qw, qx, qy, qz) has norm ",
                         FormatDouble(norm), ", expected 1 (a scaled or mis-ordered column?)");
      } else {
        q.normalize();
      }
    }
    Eigen::Vector3d gyro = Eigen::Vector3d::Constant(kNaN), mag = gyro;
    if (has_gyro) {
      for (int k = 0; k < 3; ++k) parse_field(gyro_col + k, &gyro[k]);
    }
    if (has_mag) {
      for (int k = 0; k < 3; ++k) parse_field(mag_col + k, &mag[k]);
    }
    sensor.Append(t, q, acc, gyro, mag, data_finite);
    last_line[it->second] = line_no;
  }
  if (!have_header) {
    throw InputError(path, "empty file: no header line '", JoinNames(kBaseColumns), "'");
  }
  for (const ImuSensorData& s : rec.sensors) {
    if (s.time_s.empty()) {
      throw InputError(path, "sensor '", s.name,
                       "' is listed in the manifest but has no rows in this file (remove it from "
                       "the manifest if it recorded nothing)");
    }
  }
  return rec;
}

ImuRecording ReadImuCsv(const std::string& path, const std::vector<std::string>& expected_sensors) {
  return ParseImuCsv(ReadFileText(path), path, expected_sensors);
}

// ---- Writing -------------------------------------------------------------------------------

std::string FormatImuCsv(const ImuRecording& recording) {
  std::string problem;
  VIPCAP_CHECK(recording.Check(&problem), "cannot write an invalid IMU recording: ", problem);
  bool has_gyro = !recording.sensors.empty() && recording.sensors.front().has_gyro;
  bool has_mag = !recording.sensors.empty() && recording.sensors.front().has_mag;
  for (const ImuSensorData& s : recording.sensors) {
    VIPCAP_CHECK(s.has_gyro == has_gyro && s.has_mag == has_mag,
                 "all sensors of one IMU CSV must have the same optional columns; sensor '", s.name,
                 "' differs");
  }
  std::vector<std::string> header = kBaseColumns;
  if (has_gyro) header.insert(header.end(), kGyroColumns.begin(), kGyroColumns.end());
  if (has_mag) header.insert(header.end(), kMagColumns.begin(), kMagColumns.end());

  struct Row {
    double t;
    int sensor;
    int sample;
  };
  std::vector<Row> rows;
  for (int s = 0; s < recording.num_sensors(); ++s) {
    for (int i = 0; i < recording.sensors[s].num_samples(); ++i) {
      rows.push_back({recording.sensors[s].time_s[i], s, i});
    }
  }
  std::stable_sort(rows.begin(), rows.end(), [](const Row& a, const Row& b) {
    return a.t < b.t || (a.t == b.t && a.sensor < b.sensor);
  });

  std::string out;
  out.reserve(rows.size() * 96 + 128);
  for (size_t i = 0; i < header.size(); ++i) out += (i ? "," : "") + header[i];
  out += '\n';
  for (const Row& row : rows) {
    const ImuSensorData& s = recording.sensors[row.sensor];
    const bool ok = s.valid[row.sample];
    out += FormatDouble(row.t);
    out += ',';
    out += s.name;
    auto put = [&](double v) {
      out += ',';
      out += FormatDouble(ok ? v : kNaN);
    };
    const Eigen::Vector4d wxyz = QuaternionToWxyz(s.inertial_from_sensor[row.sample]);
    for (int k = 0; k < 4; ++k) put(wxyz[k]);
    for (int k = 0; k < 3; ++k) put(s.acc_in_sensor[row.sample][k]);
    if (has_gyro) {
      for (int k = 0; k < 3; ++k) put(s.gyro_in_sensor[row.sample][k]);
    }
    if (has_mag) {
      for (int k = 0; k < 3; ++k) put(s.mag_in_sensor[row.sample][k]);
    }
    out += '\n';
  }
  return out;
}

void WriteImuCsv(const std::string& path, const ImuRecording& recording) {
  WriteTextAtomically(path, FormatImuCsv(recording));
}

}  // namespace vipcap
