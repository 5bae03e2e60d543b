#include "datasets/formats/camera_yaml.h"

#include <cctype>
#include <cmath>
#include <filesystem>
#include <opencv2/core.hpp>

#include "core/error.h"
#include "core/file_util.h"

namespace vipcap {
namespace {

bool SupportedDistortionCount(int n) { return n == 4 || n == 5 || n == 8 || n == 12 || n == 14; }

int ReadImageSize(const cv::FileStorage& fs, const std::string& path, const char* key) {
  const cv::FileNode node = fs[key];
  if (node.empty() || node.isNone()) throw InputError(path, "missing key '", key, "'");
  if (node.isInt()) return static_cast<int>(node);
  if (node.isReal()) {
    const double v = static_cast<double>(node);
    if (std::isfinite(v) && v == std::floor(v) && std::abs(v) < 1e9) return static_cast<int>(v);
  }
  throw InputError(path, "key '", key, "' must be an integer (pixels)");
}

cv::Mat ReadMatrix(const cv::FileStorage& fs, const std::string& path, const char* key) {
  const cv::FileNode node = fs[key];
  if (node.empty() || node.isNone()) throw InputError(path, "missing key '", key, "'");
  if (!node.isMap() || node["data"].empty()) {
    throw InputError(path, "key '", key, "' must be an !!opencv-matrix (rows, cols, dt, data)");
  }
  cv::Mat m;
  try {
    node >> m;
  } catch (const cv::Exception& e) {
    std::string what = e.what();
    while (!what.empty() && std::isspace(static_cast<unsigned char>(what.back()))) what.pop_back();
    throw InputError(path, "key '", key, "': cannot read the matrix: ", what);
  }
  if (m.empty()) throw InputError(path, "key '", key, "': empty or malformed matrix");
  if (m.channels() != 1) {
    throw InputError(path, "key '", key, "': ", m.channels(), "-channel matrix, expected 1");
  }
  cv::Mat d;
  m.convertTo(d, CV_64F);
  return d;
}

}  // namespace

bool CameraIntrinsics::Check(std::string* problem) const {
  auto fail = [&](const std::string& what) {
    if (problem) *problem = what;
    return false;
  };
  if (image_width <= 0 || image_height <= 0) {
    return fail(StrCat("image size ", image_width, "×", image_height, " must be positive"));
  }
  if (!camera_matrix.allFinite()) return fail("camera_matrix has non-finite values");
  if (!(fx() > 0.0) || !(fy() > 0.0)) {
    return fail(StrCat("camera_matrix: fx = ", fx(), ", fy = ", fy(), " must be positive"));
  }
  if (camera_matrix(1, 0) != 0.0 || camera_matrix(2, 0) != 0.0 || camera_matrix(2, 1) != 0.0 ||
      camera_matrix(2, 2) != 1.0) {
    return fail(StrCat("camera_matrix must be [fx s cx; 0 fy cy; 0 0 1], got\n", camera_matrix));
  }
  if (!SupportedDistortionCount(static_cast<int>(distortion.size()))) {
    return fail(StrCat("distortion_coefficients: ", distortion.size(),
                       " values; OpenCV supports 4, 5, 8, 12 or 14"));
  }
  if (!distortion.allFinite()) return fail("distortion_coefficients has non-finite values");
  return true;
}

CameraIntrinsics ReadCameraYaml(const std::string& path) {
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec)) {
    throw InputError(path, "camera intrinsics file not found");
  }
  cv::FileStorage fs;
  try {
    if (!fs.open(path, cv::FileStorage::READ)) {
      throw InputError(path, "cv::FileStorage cannot open this file");
    }
  } catch (const cv::Exception& e) {
    // OpenCV's parser message names the line, e.g. "... (line 9) ...".
    std::string what = e.what();  // OpenCV ends it with a newline
    while (!what.empty() && std::isspace(static_cast<unsigned char>(what.back()))) what.pop_back();
    throw InputError(path, "not a valid OpenCV FileStorage file (truncated?): ", what);
  }
  CameraIntrinsics intr;
  intr.image_width = ReadImageSize(fs, path, "image_width");
  intr.image_height = ReadImageSize(fs, path, "image_height");
  const cv::Mat k = ReadMatrix(fs, path, "camera_matrix");
  if (k.rows != 3 || k.cols != 3) {
    throw InputError(path, "key 'camera_matrix': ", k.rows, "×", k.cols, " matrix, expected 3×3");
  }
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) intr.camera_matrix(r, c) = k.at<double>(r, c);
  }
  const cv::Mat d = ReadMatrix(fs, path, "distortion_coefficients");
  if (d.rows != 1 && d.cols != 1) {
    throw InputError(path, "key 'distortion_coefficients': ", d.rows, "×", d.cols,
                     " matrix, expected 1×n or n×1");
  }
  const int n = static_cast<int>(d.total());
  intr.distortion.resize(n);
  for (int i = 0; i < n; ++i) intr.distortion[i] = d.at<double>(i);
  std::string problem;
  if (!intr.Check(&problem)) throw InputError(path, problem);
  return intr;
}

void WriteCameraYaml(const std::string& path, const CameraIntrinsics& intrinsics) {
  std::string problem;
  VIPCAP_CHECK(intrinsics.Check(&problem), "invalid camera intrinsics: ", problem);
  cv::FileStorage fs(
      ".yaml", cv::FileStorage::WRITE | cv::FileStorage::MEMORY | cv::FileStorage::FORMAT_YAML);
  fs << "image_width" << intrinsics.image_width;
  fs << "image_height" << intrinsics.image_height;
  cv::Mat k(3, 3, CV_64F);
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) k.at<double>(r, c) = intrinsics.camera_matrix(r, c);
  }
  fs << "camera_matrix" << k;
  cv::Mat d(1, static_cast<int>(intrinsics.distortion.size()), CV_64F);
  for (int i = 0; i < d.cols; ++i) d.at<double>(0, i) = intrinsics.distortion[i];
  fs << "distortion_coefficients" << d;
  WriteTextAtomically(path, fs.releaseAndGetString());
}

}  // namespace vipcap
