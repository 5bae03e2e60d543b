// camera_trajectory.json reader and writer (pipeline/camera_trajectory_io.h).
#include "pipeline/camera_trajectory_io.h"

#include <Eigen/Geometry>

#include <cmath>
#include <limits>
#include <Eigen/LU>
#include <nlohmann/json.hpp>

#include "core/error.h"
#include "core/file_util.h"

namespace vipcap {
namespace {

using nlohmann::json;

constexpr const char* kFormat = "vipcap-camera-trajectory";
constexpr int kVersion = 1;

bool KnownMethod(const std::string& m) {
  return m == "apriltag" || m == "colmap" || m == "reference";
}

const json& Get(const json& object, const char* key, const std::string& where,
                const std::string& path) {
  auto it = object.find(key);
  if (it == object.end()) throw InputError(path, where, key, ": missing");
  return *it;
}

double GetNumber(const json& value, const std::string& key, const std::string& path) {
  if (!value.is_number()) throw InputError(path, key, ": must be a number");
  return value.get<double>();
}

int GetInt(const json& value, const std::string& key, const std::string& path) {
  if (!value.is_number_integer()) throw InputError(path, key, ": must be an integer");
  const int64_t v = value.get<int64_t>();
  if (v < std::numeric_limits<int>::min() || v > std::numeric_limits<int>::max()) {
    throw InputError(path, key, ": out of range");
  }
  return static_cast<int>(v);
}

std::vector<double> GetNumbers(const json& value, const std::string& key, size_t size,
                               const std::string& path) {
  if (!value.is_array() || (size > 0 && value.size() != size)) {
    throw InputError(path, key, ": must be an array of ", size, " numbers");
  }
  std::vector<double> out;
  for (size_t i = 0; i < value.size(); ++i) {
    out.push_back(GetNumber(value[i], key + "[" + std::to_string(i) + "]", path));
  }
  return out;
}

void CheckKeys(const json& object, const std::vector<std::string>& allowed,
               const std::string& where, const std::string& path) {
  for (auto it = object.begin(); it != object.end(); ++it) {
    bool ok = false;
    for (const auto& a : allowed) ok = ok || a == it.key();
    if (!ok) throw InputError(path, where, it.key(), ": unknown key");
  }
}

}  // namespace

int CameraTrajectoryFile::num_valid() const {
  int n = 0;
  for (bool v : valid) n += v ? 1 : 0;
  return n;
}

bool CameraTrajectoryFile::Check(std::string* problem) const {
  auto fail = [&](const std::string& what) {
    if (problem) *problem = what;
    return false;
  };
  if (!KnownMethod(method)) return fail("method '" + method + "' must be apriltag, colmap or reference");
  if (image_width <= 0 || image_height <= 0) return fail("image_width/image_height must be > 0");
  if (!camera_matrix.allFinite() || !(camera_matrix(0, 0) > 0) || !(camera_matrix(1, 1) > 0) ||
      camera_matrix(1, 0) != 0 || camera_matrix(2, 0) != 0 || camera_matrix(2, 1) != 0 ||
      camera_matrix(2, 2) != 1) {
    return fail("camera_matrix must be finite with fx, fy > 0 and rows (0 fy cy), (0 0 1)");
  }
  if (!distortion.allFinite()) return fail("distortion_coefficients must be finite");
  const size_t n = cam_from_world.size();
  if (valid.size() != n || rms_px.size() != n || num_tags.size() != n) {
    return fail("valid, rms_px and num_tags must have one entry per frame");
  }
  for (size_t f = 0; f < n; ++f) {
    const Eigen::Matrix4d& T = cam_from_world[f];
    const std::string at = "frames[" + std::to_string(f) + "]";
    if (!T.allFinite()) return fail(at + ".cam_from_world must be finite");
    if (T.row(3) != Eigen::RowVector4d(0, 0, 0, 1)) {
      return fail(at + ".cam_from_world last row must be (0, 0, 0, 1)");
    }
    const Eigen::Matrix3d R = T.topLeftCorner<3, 3>();
    if ((R.transpose() * R - Eigen::Matrix3d::Identity()).norm() > 1e-6 || R.determinant() < 0) {
      return fail(at + ".cam_from_world must have a rotation (orthonormal, det +1)");
    }
    if (!valid[f] && !T.isIdentity(0.0)) return fail(at + ": an invalid frame carries the identity");
    if (num_tags[f] < 0) return fail(at + ".num_tags must be >= 0");
    if (!std::isnan(rms_px[f]) && !(rms_px[f] >= 0 && std::isfinite(rms_px[f]))) {
      return fail(at + ".rms_px must be >= 0 or null");
    }
  }
  return true;
}

void WriteCameraTrajectory(const std::string& path, const CameraTrajectoryFile& t) {
  std::string problem;
  VIPCAP_CHECK(t.Check(&problem), "camera trajectory: ", problem);
  json j = json::object();
  j["format"] = kFormat;
  j["version"] = kVersion;
  j["method"] = t.method;
  j["metric"] = t.metric;
  j["gravity_aligned"] = t.gravity_aligned;
  j["image_width"] = t.image_width;
  j["image_height"] = t.image_height;
  json K = json::array();
  for (int r = 0; r < 3; ++r) for (int c = 0; c < 3; ++c) K.push_back(t.camera_matrix(r, c));
  j["camera_matrix"] = K;
  json d = json::array();
  for (int i = 0; i < t.distortion.size(); ++i) d.push_back(t.distortion(i));
  j["distortion_coefficients"] = d;
  json frames = json::array();
  for (int f = 0; f < t.num_frames(); ++f) {
    json e = json::object();
    e["frame"] = f;
    e["valid"] = static_cast<bool>(t.valid[f]);
    json T = json::array();
    for (int r = 0; r < 4; ++r) for (int c = 0; c < 4; ++c) T.push_back(t.cam_from_world[f](r, c));
    e["cam_from_world"] = T;
    if (std::isnan(t.rms_px[f])) {
      e["rms_px"] = nullptr;
    } else {
      e["rms_px"] = t.rms_px[f];
    }
    e["num_tags"] = t.num_tags[f];
    frames.push_back(e);
  }
  j["frames"] = frames;
  // Keys in the documented order: nlohmann sorts object keys, so build the text by hand.
  std::string text = "{\n";
  const char* order[] = {"format", "version", "method", "metric", "gravity_aligned", "image_width",
                         "image_height", "camera_matrix", "distortion_coefficients"};
  for (const char* key : order) text += "  \"" + std::string(key) + "\": " + j[key].dump() + ",\n";
  text += "  \"frames\": [\n";
  for (size_t f = 0; f < frames.size(); ++f) {
    const json& e = frames[f];
    text += "    {\"frame\": " + e["frame"].dump() + ", \"valid\": " + e["valid"].dump() +
            ", \"cam_from_world\": " + e["cam_from_world"].dump() + ", \"rms_px\": " +
            e["rms_px"].dump() + ", \"num_tags\": " + e["num_tags"].dump() + "}";
    text += f + 1 < frames.size() ? ",\n" : "\n";
  }
  text += "  ]\n}\n";
  WriteTextAtomically(path, text);
}

CameraTrajectoryFile ReadCameraTrajectory(const std::string& path) {
  const std::string text = ReadFileText(path);
  json j;
  try {
    j = json::parse(text);
  } catch (const json::parse_error& e) {
    throw InputError(path, "invalid JSON: ", e.what());
  }
  if (!j.is_object()) throw InputError(path, "must be a JSON object");
  CheckKeys(j, {"format", "version", "method", "metric", "gravity_aligned", "image_width",
                "image_height", "camera_matrix", "distortion_coefficients", "frames"}, "", path);
  const json& format = Get(j, "format", "", path);
  if (!format.is_string() || format.get<std::string>() != kFormat) {
    throw InputError(path, "format: must be \"", kFormat, "\"");
  }
  if (GetInt(Get(j, "version", "", path), "version", path) != kVersion) {
    throw InputError(path, "version: only ", kVersion, " is supported");
  }
  CameraTrajectoryFile t;
  const json& method = Get(j, "method", "", path);
  if (!method.is_string() || !KnownMethod(method.get<std::string>())) {
    throw InputError(path, "method: must be \"apriltag\", \"colmap\" or \"reference\"");
  }
  t.method = method.get<std::string>();
  const json& metric = Get(j, "metric", "", path);
  if (!metric.is_boolean()) throw InputError(path, "metric: must be true or false");
  t.metric = metric.get<bool>();
  t.gravity_aligned = t.method == "reference";  // optional key; a reference is in F^G
  if (j.contains("gravity_aligned")) {
    if (!j["gravity_aligned"].is_boolean()) throw InputError(path, "gravity_aligned: must be true or false");
    t.gravity_aligned = j["gravity_aligned"].get<bool>();
  }
  t.image_width = GetInt(Get(j, "image_width", "", path), "image_width", path);
  t.image_height = GetInt(Get(j, "image_height", "", path), "image_height", path);
  const std::vector<double> K = GetNumbers(Get(j, "camera_matrix", "", path), "camera_matrix", 9, path);
  for (int i = 0; i < 9; ++i) t.camera_matrix(i / 3, i % 3) = K[i];
  const std::vector<double> d =
      GetNumbers(Get(j, "distortion_coefficients", "", path), "distortion_coefficients", 0, path);
  t.distortion = Eigen::Map<const Eigen::VectorXd>(d.data(), static_cast<Eigen::Index>(d.size()));
  const json& frames = Get(j, "frames", "", path);
  if (!frames.is_array()) throw InputError(path, "frames: must be an array");
  for (size_t f = 0; f < frames.size(); ++f) {
    const std::string at = "frames[" + std::to_string(f) + "].";
    const json& e = frames[f];
    if (!e.is_object()) throw InputError(path, "frames[", f, "]: must be an object");
    CheckKeys(e, {"frame", "valid", "cam_from_world", "rms_px", "num_tags"}, at, path);
    if (GetInt(Get(e, "frame", at, path), at + "frame", path) != static_cast<int>(f)) {
      throw InputError(path, at, "frame: must be ", f, " (frames in order, one per video frame)");
    }
    const json& v = Get(e, "valid", at, path);
    if (!v.is_boolean()) throw InputError(path, at, "valid: must be true or false");
    const std::vector<double> T =
        GetNumbers(Get(e, "cam_from_world", at, path), at + "cam_from_world", 16, path);
    Eigen::Matrix4d M;
    for (int i = 0; i < 16; ++i) M(i / 4, i % 4) = T[i];
    const json& rms = Get(e, "rms_px", at, path);
    t.valid.push_back(v.get<bool>());
    t.cam_from_world.push_back(M);
    t.rms_px.push_back(rms.is_null() ? std::numeric_limits<double>::quiet_NaN()
                                     : GetNumber(rms, at + "rms_px", path));
    t.num_tags.push_back(GetInt(Get(e, "num_tags", at, path), at + "num_tags", path));
  }
  std::string problem;
  if (!t.Check(&problem)) throw InputError(path, problem);
  return t;
}

}  // namespace vipcap
