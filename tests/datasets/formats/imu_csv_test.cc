#include "datasets/formats/imu_csv.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>

#include "core/error.h"
#include "core/rotation.h"
#include "test_util.h"

namespace vipcap {
namespace {

using testing::InputErrorOf;
using testing::ExpectContains;

using testing::TempDir;
using testing::WriteFileBytes;



const char* kHeader = "time_s,sensor,qw,qx,qy,qz,ax,ay,az\n";

ImuRecording RandomRecording(bool gyro, bool mag, uint32_t seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> normal(0.0, 1.0);
  ImuRecording rec;
  for (const char* name : {"imu_head", "imu_left_wrist"}) {
    ImuSensorData s;
    s.name = name;
    s.has_gyro = gyro;
    s.has_mag = mag;
    for (int i = 0; i < 50; ++i) {
      // Slightly different clocks per sensor so rows interleave non-trivially.
      const double t = 0.1 + i / 60.0 + (s.name == "imu_head" ? 0.0 : 1e-3 * (i % 3));
      const Eigen::Quaterniond q =
          Eigen::Quaterniond(normal(rng), normal(rng), normal(rng), normal(rng)).normalized();
      const Eigen::Vector3d acc(normal(rng), normal(rng), 9.81 + normal(rng));
      const Eigen::Vector3d g(normal(rng), normal(rng), normal(rng));
      const Eigen::Vector3d m(40 * normal(rng), 40 * normal(rng), 40 * normal(rng));
      s.Append(t, q, acc, g, m, /*is_valid=*/i != 7);
    }
    rec.sensors.push_back(s);
  }
  return rec;
}

void ExpectSameRecording(const ImuRecording& a, const ImuRecording& b) {
  ASSERT_EQ(a.num_sensors(), b.num_sensors());
  for (int s = 0; s < a.num_sensors(); ++s) {
    const ImuSensorData& x = a.sensors[s];
    const ImuSensorData& y = b.sensors[s];
    EXPECT_EQ(x.name, y.name);
    ASSERT_EQ(x.num_samples(), y.num_samples());
    EXPECT_EQ(x.has_gyro, y.has_gyro);
    EXPECT_EQ(x.has_mag, y.has_mag);
    for (int i = 0; i < x.num_samples(); ++i) {
      EXPECT_EQ(x.time_s[i], y.time_s[i]);
      ASSERT_EQ(x.valid[i], y.valid[i]) << x.name << " sample " << i;
      if (!x.valid[i]) continue;
      // Exact: shortest round-trip numbers; the reader's normalisation of an already unit
      // quaternion may change it by at most one ulp-level rounding.
      EXPECT_LT((x.inertial_from_sensor[i].coeffs() - y.inertial_from_sensor[i].coeffs())
                    .cwiseAbs()
                    .maxCoeff(),
                1e-15);
      EXPECT_EQ(x.acc_in_sensor[i], y.acc_in_sensor[i]);
      if (x.has_gyro) {
        EXPECT_EQ(x.gyro_in_sensor[i], y.gyro_in_sensor[i]);
      }
      if (x.has_mag) {
        EXPECT_EQ(x.mag_in_sensor[i], y.mag_in_sensor[i]);
      }
    }
  }
}

TEST(ImuCsv, RoundTripWithGyroAndMag) {
  TempDir dir;
  const ImuRecording rec = RandomRecording(true, true, 1);
  WriteImuCsv(dir.File("imu.csv"), rec);
  const ImuRecording back = ReadImuCsv(dir.File("imu.csv"), {"imu_head", "imu_left_wrist"});
  ExpectSameRecording(rec, back);
  EXPECT_EQ(back.num_invalid(), 2);  // sample 7 of each sensor
  EXPECT_EQ(back.source, dir.File("imu.csv"));
  std::string problem;
  EXPECT_TRUE(back.Check(&problem)) << problem;
}

TEST(ImuCsv, RoundTripEachColumnSet) {
  for (int set = 0; set < 4; ++set) {
    const bool gyro = set & 1, mag = set & 2;
    const ImuRecording rec = RandomRecording(gyro, mag, 10 + set);
    const std::string text = FormatImuCsv(rec);
    const ImuRecording back = ParseImuCsv(text, "mem.csv");
    ExpectSameRecording(rec, back);
    const std::string header = text.substr(0, text.find('\n'));
    EXPECT_EQ(header.find("gx") != std::string::npos, gyro) << header;
    EXPECT_EQ(header.find("mx") != std::string::npos, mag) << header;
  }
}

TEST(ImuCsv, ExpectedSensorsFixTheOrder) {
  const ImuRecording rec = RandomRecording(false, false, 2);
  const std::string text = FormatImuCsv(rec);
  const ImuRecording natural = ParseImuCsv(text, "mem.csv");
  EXPECT_EQ(natural.sensors[0].name, "imu_head");  // first appearance
  const ImuRecording ordered = ParseImuCsv(text, "mem.csv", {"imu_left_wrist", "imu_head"});
  EXPECT_EQ(ordered.sensors[0].name, "imu_left_wrist");
  EXPECT_EQ(ordered.Find("imu_head")->num_samples(), 50);
  EXPECT_EQ(ordered.Find("nope"), nullptr);
}

TEST(ImuCsv, WriterQuaternionOrderIsWxyz) {
  ImuRecording rec;
  ImuSensorData s;
  s.name = "a";
  // 90° about z: (w, x, y, z) = (cos 45°, 0, 0, sin 45°).
  const Eigen::Quaterniond q(Eigen::AngleAxisd(M_PI / 2, Eigen::Vector3d::UnitZ()));
  s.Append(0.0, q, Eigen::Vector3d(1, 2, 3));
  rec.sensors.push_back(s);
  const std::string text = FormatImuCsv(rec);
  const std::string row = text.substr(text.find('\n') + 1);
  double w, x, y, z;
  ASSERT_EQ(std::sscanf(row.c_str(), "0,a,%lf,%lf,%lf,%lf", &w, &x, &y, &z), 4);
  EXPECT_NEAR(w, std::sqrt(0.5), 1e-15);
  EXPECT_EQ(x, 0.0);
  EXPECT_EQ(y, 0.0);
  EXPECT_NEAR(z, std::sqrt(0.5), 1e-15);
}

TEST(ImuCsv, DegradedSamplesAreMaskedAndCounted) {
  const std::string text = std::string(kHeader) +
                           "0.00,a,1,0,0,0,0,0,9.81\n"
                           "0.01,a,1,0,0,0,nan,0,9.81\n"           // NaN acceleration
                           "0.02,a,1,0,0,0,0,,9.81\n"              // empty field
                           "0.03,a,0,0,0,0,0,0,9.81\n"             // all-zero quaternion (dropout)
                           "0.04,a,NaN,0,0,0,0,0,9.81\n"           // NaN quaternion
                           "0.05,a,1,0,0,0,inf,0,9.81\n"           // infinite
                           "0.06,a,0.99999,0.001,0,0,0,0,9.81\n";  // slightly off-unit: ok
  const ImuRecording rec = ParseImuCsv(text, "mem.csv");
  const ImuSensorData& a = rec.sensors[0];
  ASSERT_EQ(a.num_samples(), 7);
  const std::vector<bool> expected = {true, false, false, false, false, false, true};
  EXPECT_EQ(a.valid, expected);
  EXPECT_EQ(a.num_invalid(), 5);
  EXPECT_EQ(rec.num_invalid(), 5);
  EXPECT_TRUE(std::isnan(a.acc_in_sensor[1].x()));
  EXPECT_EQ(a.acc_in_sensor[1].z(), 9.81);                    // finite fields kept as read
  EXPECT_TRUE(std::isnan(a.inertial_from_sensor[3].w()));     // zero quaternion → NaN
  EXPECT_NEAR(a.inertial_from_sensor[6].norm(), 1.0, 1e-15);  // normalised
  ExpectContains(rec.Summary(), {"1 sensors", "7 samples", "5 masked", "a: 5"});
  std::string problem;
  EXPECT_TRUE(rec.Check(&problem)) << problem;
}

TEST(ImuCsv, NonFiniteGyroDoesNotMask) {
  const std::string text =
      "time_s,sensor,qw,qx,qy,qz,ax,ay,az,gx,gy,gz\n"
      "0,a,1,0,0,0,0,0,9.81,nan,0,0\n";
  const ImuRecording rec = ParseImuCsv(text, "mem.csv");
  EXPECT_TRUE(rec.sensors[0].valid[0]);
  EXPECT_TRUE(std::isnan(rec.sensors[0].gyro_in_sensor[0].x()));
}

TEST(ImuCsv, CommentsBlankLinesCrLfSpacesAndPlusSigns) {
  const std::string text =
      "# exported by a test\r\n"
      "time_s, sensor, qw, qx, qy, qz, ax, ay, az\r\n"
      "\r\n"
      " 0.5 , a , +1 , 0 , 0 , 0 , 1e-3 , -2 , 9.81 \r\n"
      "# a comment between rows\n"
      "0.6,a,1,0,0,0,0,0,9.81";  // no final newline
  const ImuRecording rec = ParseImuCsv(text, "mem.csv");
  ASSERT_EQ(rec.sensors.size(), 1u);
  ASSERT_EQ(rec.sensors[0].num_samples(), 2);
  EXPECT_EQ(rec.sensors[0].time_s[0], 0.5);
  EXPECT_EQ(rec.sensors[0].acc_in_sensor[0], Eigen::Vector3d(1e-3, -2, 9.81));
}

// The CSV's convention against real sensors: Xsens MTw exports (MT Manager) give Mat, the
// sensor-to-global rotation (column-major names Mat[row][col]), and Acc, the specific force in
// the sensor frame. Written through our CSV as inertial_from_sensor, a (nearly) still sensor
// must satisfy inertial_from_sensor · acc_in_sensor ≈ (0, 0, +|g|): +z_I is up. The transposed
// reading of Mat violates it by > 5° in every file, so the check discriminates.
TEST(ImuCsv, ConventionMatchesRealXsensMtw) {
  VIPCAP_REQUIRE_SHARED_DATA("xsens-mtw");
  int files = 0;
  for (const auto& entry : std::filesystem::directory_iterator(shared_data)) {
    if (entry.path().extension() != ".txt") continue;
    std::ifstream in(entry.path());
    std::string line;
    std::vector<std::string> header;
    ImuRecording rec;
    ImuSensorData sensor;
    sensor.name = entry.path().stem().string();
    std::vector<Eigen::Matrix3d> transposed;
    while (std::getline(in, line) && sensor.num_samples() < 200) {
      if (!line.empty() && line.back() == '\r') line.pop_back();  // CRLF files
      if (line.rfind("//", 0) == 0) continue;
      std::vector<std::string> fields;
      std::stringstream ss(line);
      std::string field;
      while (std::getline(ss, field, '\t')) fields.push_back(field);
      if (header.empty()) {
        header = fields;
        continue;
      }
      auto value = [&](const std::string& name) {
        const size_t k = std::find(header.begin(), header.end(), name) - header.begin();
        return k < fields.size() && !fields[k].empty() ? std::stod(fields[k]) : std::nan("");
      };
      Eigen::Matrix3d mat;
      for (int r = 0; r < 3; ++r) {
        for (int c = 0; c < 3; ++c) mat(r, c) = value(StrCat("Mat[", r + 1, "][", c + 1, "]"));
      }
      const Eigen::Vector3d acc(value("Acc_X"), value("Acc_Y"), value("Acc_Z"));
      if (!mat.allFinite() || !acc.allFinite()) continue;
      sensor.Append(0.01 * sensor.num_samples(), RotationMatrixToQuaternion(mat), acc);
      transposed.push_back(mat.transpose());
    }
    ASSERT_EQ(sensor.num_samples(), 200) << entry.path();
    rec.sensors.push_back(sensor);
    const ImuRecording back = ParseImuCsv(FormatImuCsv(rec), "mem.csv");
    double worst = 0.0;
    std::vector<double> wrong;
    for (int i = 0; i < 200; ++i) {
      const ImuSensorData& s = back.sensors[0];
      const Eigen::Vector3d up = s.inertial_from_sensor[i] * s.acc_in_sensor[i];
      worst = std::max(worst, std::acos(up.normalized().z()) * 180 / M_PI);
      const Eigen::Vector3d bad = transposed[i] * s.acc_in_sensor[i];
      wrong.push_back(std::acos(bad.normalized().z()) * 180 / M_PI);
      EXPECT_NEAR(up.norm(), 9.81, 0.3);
    }
    std::nth_element(wrong.begin(), wrong.begin() + 100, wrong.end());
    EXPECT_LT(worst, 3.0) << entry.path();
    EXPECT_GT(wrong[100], 3.0) << entry.path();
    ++files;
  }
  EXPECT_GE(files, 1);
}

// ---- Malformed input: every error names the file and the line ----------------------------

TEST(ImuCsvMalformed, TruncatedLastLine) {
  TempDir dir;
  const std::string path = dir.File("p0.csv");
  WriteFileBytes(path, std::string(kHeader) + "0,a,1,0,0,0,0,0,9.81\n0.01,a,1,0,0");
  ExpectContains(InputErrorOf([&] { ReadImuCsv(path); }),
                 {path, "line 3", "5 columns", "header has 9", "truncated"});
}

TEST(ImuCsvMalformed, WrongColumnCount) {
  const std::string text = std::string(kHeader) + "0,a,1,0,0,0,0,0,9.81,7\n";
  ExpectContains(InputErrorOf([&] { ParseImuCsv(text, "p0.csv"); }),
                 {"p0.csv", "line 2", "10 columns", "header has 9"});
}

TEST(ImuCsvMalformed, NonNumericText) {
  const std::string text =
      std::string(kHeader) + "0,a,1,0,0,0,0,0,9.81\n0.1,a,1,zero,0,0,0,0,9.81\n";
  ExpectContains(InputErrorOf([&] { ParseImuCsv(text, "p0.csv"); }),
                 {"p0.csv", "line 3", "'qx'", "'zero' is not a number"});
  ExpectContains(InputErrorOf([&] {
                   ParseImuCsv(std::string(kHeader) + "0,a,1,0,0,0,9.81abc,0,0\n", "p0.csv");
                 }),
                 {"line 2", "'ax'"});
}

TEST(ImuCsvMalformed, UnknownSensor) {
  const std::string text = std::string(kHeader) +
                           "0,imu_head,1,0,0,0,0,0,9.81\n"
                           "0,imu_hed,1,0,0,0,0,0,9.81\n";
  ExpectContains(InputErrorOf([&] {
                   ParseImuCsv(text, "p0.csv", {"imu_head", "imu_back"});
                 }),
                 {"p0.csv", "line 3", "unknown sensor 'imu_hed'", "imu_head, imu_back"});
}

TEST(ImuCsvMalformed, ExpectedSensorWithoutRows) {
  const std::string text = std::string(kHeader) + "0,imu_head,1,0,0,0,0,0,9.81\n";
  ExpectContains(InputErrorOf([&] {
                   ParseImuCsv(text, "p0.csv", {"imu_head", "imu_back"});
                 }),
                 {"p0.csv", "'imu_back'", "no rows"});
}

TEST(ImuCsvMalformed, NonMonotonicTime) {
  const std::string text = std::string(kHeader) +
                           "0.00,a,1,0,0,0,0,0,9.81\n"
                           "0.00,b,1,0,0,0,0,0,9.81\n"  // another sensor at the same time: fine
                           "0.02,a,1,0,0,0,0,0,9.81\n"
                           "0.01,a,1,0,0,0,0,0,9.81\n";
  ExpectContains(InputErrorOf([&] { ParseImuCsv(text, "p0.csv"); }),
                 {"p0.csv", "line 5", "0.01 s", "sensor 'a'", "0.02 s at line 4"});
}

TEST(ImuCsvMalformed, DuplicateTimeOfOneSensor) {
  const std::string text = std::string(kHeader) +
                           "0.5,a,1,0,0,0,0,0,9.81\n"
                           "0.5,a,1,0,0,0,0,0,9.81\n";
  ExpectContains(InputErrorOf([&] { ParseImuCsv(text, "p0.csv"); }),
                 {"p0.csv", "line 3", "not after"});
}

TEST(ImuCsvMalformed, NaNTimeIsStructural) {
  const std::string text = std::string(kHeader) + "nan,a,1,0,0,0,0,0,9.81\n";
  ExpectContains(InputErrorOf([&] { ParseImuCsv(text, "p0.csv"); }),
                 {"p0.csv", "line 2", "time_s", "not a finite number"});
}

TEST(ImuCsvMalformed, QuaternionNotUnit) {
  const std::string text = std::string(kHeader) + "0,a,2,0,0,0,0,0,9.81\n";
  ExpectContains(InputErrorOf([&] { ParseImuCsv(text, "p0.csv"); }),
                 {"p0.csv", "line 2", "norm 2"});
}

TEST(ImuCsvMalformed, BadHeaderEmptyFileEmptyName) {
  ExpectContains(InputErrorOf([&] { ParseImuCsv("time,sensor,qw,qx,qy,qz,ax,ay,az\n", "p0.csv"); }),
                 {"p0.csv", "line 1", "expected the header"});
  ExpectContains(InputErrorOf([&] {
                   ParseImuCsv("time_s,sensor,qw,qx,qy,qz,ax,ay,az,mx,my,mz,gx,gy,gz\n", "p0.csv");
                 }),
                 {"line 1", "in that order"});
  ExpectContains(InputErrorOf([&] { ParseImuCsv("", "p0.csv"); }), {"p0.csv", "empty file"});
  ExpectContains(
      InputErrorOf([&] { ParseImuCsv(std::string(kHeader) + "0,,1,0,0,0,0,0,9.81\n", "p0.csv"); }),
      {"line 2", "empty sensor name"});
  TempDir dir;
  ExpectContains(InputErrorOf([&] { ReadImuCsv(dir.File("missing.csv")); }), {"missing.csv"});
}

TEST(ImuCsv, CheckRejectsInconsistentData) {
  ImuSensorData s;
  s.name = "a";
  s.Append(1.0, Eigen::Quaterniond::Identity(), Eigen::Vector3d::Zero());
  s.Append(0.5, Eigen::Quaterniond::Identity(), Eigen::Vector3d::Zero());
  std::string problem;
  EXPECT_FALSE(s.Check(&problem));
  ExpectContains(problem, {"sensor 'a'", "sample 1", "not after"});
  ImuRecording rec;
  rec.sensors.push_back(s);
  EXPECT_THROW(FormatImuCsv(rec), Error);
}

}  // namespace
}  // namespace vipcap
