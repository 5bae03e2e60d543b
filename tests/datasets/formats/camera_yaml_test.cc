#include "datasets/formats/camera_yaml.h"

#include <gtest/gtest.h>

#include <opencv2/core.hpp>

#include "core/error.h"
#include "test_util.h"

namespace vipcap {
namespace {

using testing::InputErrorOf;
using testing::ExpectContains;

using testing::ReadFileBytes;
using testing::TempDir;
using testing::WriteFileBytes;



// Writes the file exactly as OpenCV's calibration sample does, with cv::FileStorage.
void WriteWithOpenCv(const std::string& path, const cv::Mat& k, const cv::Mat& d, int w, int h) {
  cv::FileStorage fs(path, cv::FileStorage::WRITE);
  ASSERT_TRUE(fs.isOpened());
  fs << "calibration_time"
     << "Thu Jan  1 00:00:00 1970";
  fs << "image_width" << w;
  fs << "image_height" << h;
  fs << "camera_matrix" << k;
  fs << "distortion_coefficients" << d;
  fs << "avg_reprojection_error" << 0.31;
}

cv::Mat TestK() {
  return (cv::Mat_<double>(3, 3) << 1961.852861035422, 0, 540.1, 0, 1969.2307692307693, 960.7, 0, 0,
          1);
}

TEST(CameraYaml, ReadsWhatOpenCvWrites) {
  TempDir dir;
  for (int n : {4, 5, 8}) {
    cv::Mat d(1, n, CV_64F);
    for (int i = 0; i < n; ++i) d.at<double>(i) = 0.01 * (i + 1) * (i % 2 ? -1 : 1);
    const std::string path = dir.File("camera.yaml");
    WriteWithOpenCv(path, TestK(), n == 8 ? cv::Mat(d.t()) : d, 1080, 1920);  // 8: n×1 column
    const CameraIntrinsics intr = ReadCameraYaml(path);
    EXPECT_EQ(intr.image_width, 1080);
    EXPECT_EQ(intr.image_height, 1920);
    EXPECT_EQ(intr.fx(), 1961.852861035422);
    EXPECT_EQ(intr.fy(), 1969.2307692307693);
    EXPECT_EQ(intr.cx(), 540.1);
    EXPECT_EQ(intr.cy(), 960.7);
    ASSERT_EQ(intr.distortion.size(), n);
    for (int i = 0; i < n; ++i) EXPECT_EQ(intr.distortion[i], d.at<double>(i));
  }
}

TEST(CameraYaml, OpenCvReadsWhatWeWrite) {
  TempDir dir;
  CameraIntrinsics intr;
  intr.image_width = 640;
  intr.image_height = 480;
  intr.camera_matrix << 536.07343019, 0, 342.37038789, 0, 536.01634475, 235.53685636, 0, 0, 1;
  intr.distortion.resize(5);
  intr.distortion << -0.26509010, -0.04674192, 0.00183301, -0.00031471, 0.25231076;
  const std::string path = dir.File("camera.yaml");
  WriteCameraYaml(path, intr);
  const std::string text = ReadFileBytes(path);
  EXPECT_EQ(text.rfind("%YAML:1.0", 0), 0u) << text;
  EXPECT_NE(text.find("!!opencv-matrix"), std::string::npos);

  cv::FileStorage fs(path, cv::FileStorage::READ);
  ASSERT_TRUE(fs.isOpened());
  EXPECT_EQ(static_cast<int>(fs["image_width"]), 640);
  EXPECT_EQ(static_cast<int>(fs["image_height"]), 480);
  cv::Mat k, d;
  fs["camera_matrix"] >> k;
  fs["distortion_coefficients"] >> d;
  ASSERT_EQ(k.rows, 3);
  ASSERT_EQ(k.type(), CV_64F);
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) EXPECT_EQ(k.at<double>(r, c), intr.camera_matrix(r, c));
  }
  ASSERT_EQ(d.total(), 5u);
  for (int i = 0; i < 5; ++i) EXPECT_EQ(d.at<double>(i), intr.distortion[i]);

  const CameraIntrinsics back = ReadCameraYaml(path);  // and our own round trip
  EXPECT_EQ(back.camera_matrix, intr.camera_matrix);
  EXPECT_EQ(back.distortion, intr.distortion);
}

// ---- Malformed input --------------------------------------------------------------------

const char* kValid =
    "%YAML:1.0\n"
    "---\n"
    "image_width: 640\n"
    "image_height: 480\n"
    "camera_matrix: !!opencv-matrix\n"
    "   rows: 3\n"
    "   cols: 3\n"
    "   dt: d\n"
    "   data: [ 500., 0., 320., 0., 500., 240., 0., 0., 1. ]\n"
    "distortion_coefficients: !!opencv-matrix\n"
    "   rows: 1\n"
    "   cols: 5\n"
    "   dt: d\n"
    "   data: [ 0.1, -0.2, 0., 0., 0.05 ]\n";

std::string Replace(std::string text, const std::string& from, const std::string& to) {
  const size_t at = text.find(from);
  EXPECT_NE(at, std::string::npos) << from;
  return text.replace(at, from.size(), to);
}

std::string ErrorForText(const std::string& text) {
  TempDir dir;
  const std::string path = dir.File("camera.yaml");
  WriteFileBytes(path, text);
  return InputErrorOf([&] { ReadCameraYaml(path); });
}

TEST(CameraYamlMalformed, ValidFixtureReads) {
  TempDir dir;
  WriteFileBytes(dir.File("c.yaml"), kValid);
  EXPECT_EQ(ReadCameraYaml(dir.File("c.yaml")).fx(), 500.0);
}

TEST(CameraYamlMalformed, MissingKeys) {
  ExpectContains(ErrorForText(Replace(kValid, "image_height: 480\n", "")),
                 {"camera.yaml", "missing key 'image_height'"});
  ExpectContains(
      ErrorForText(std::string(kValid).substr(0, std::string(kValid).find("distortion"))),
      {"camera.yaml", "missing key 'distortion_coefficients'"});
}

TEST(CameraYamlMalformed, WrongTypesAndShapes) {
  ExpectContains(ErrorForText(Replace(kValid, "image_width: 640", "image_width: wide")),
                 {"camera.yaml", "'image_width' must be an integer"});
  ExpectContains(ErrorForText(Replace(kValid,
                                      "camera_matrix: !!opencv-matrix\n   rows: 3\n"
                                      "   cols: 3\n   dt: d\n"
                                      "   data: [ 500., 0., 320., 0., 500., 240., 0., 0., "
                                      "1. ]\n",
                                      "camera_matrix: 500\n")),
                 {"camera.yaml", "'camera_matrix' must be an !!opencv-matrix"});
  ExpectContains(ErrorForText(Replace(kValid, "   rows: 3\n   cols: 3", "   rows: 1\n   cols: 9")),
                 {"camera.yaml", "'camera_matrix'", "1×9", "expected 3×3"});
  ExpectContains(
      ErrorForText(Replace(Replace(kValid, "cols: 5", "cols: 6"), "0.05 ]", "0.05, 0. ]")),
      {"camera.yaml", "6 values", "4, 5, 8, 12 or 14"});
}

TEST(CameraYamlMalformed, NonFiniteAndInvalidIntrinsics) {
  ExpectContains(ErrorForText(Replace(kValid, "500., 0., 320.", ".Nan, 0., 320.")),
                 {"camera.yaml", "camera_matrix has non-finite values"});
  ExpectContains(ErrorForText(Replace(kValid, "500., 0., 320.", "-500., 0., 320.")),
                 {"camera.yaml", "fx = -500"});
  ExpectContains(ErrorForText(Replace(kValid, "0., 0., 1. ]", "0., 0., 2. ]")),
                 {"camera.yaml", "camera_matrix must be"});
}

TEST(CameraYamlMalformed, TruncatedAndMissingFile) {
  const std::string text(kValid);
  const std::string truncated = text.substr(0, text.find("data: [ 500.") + 14);
  ExpectContains(ErrorForText(truncated), {"camera.yaml"});
  ExpectContains(ErrorForText("not yaml at all: [\n"), {"camera.yaml"});
  TempDir dir;
  ExpectContains(InputErrorOf([&] { ReadCameraYaml(dir.File("none.yaml")); }),
                 {"none.yaml", "not found"});
}

}  // namespace
}  // namespace vipcap
