// `vipcap imu info` / `imu import` on the canonical IMU CSV: recognised by its header without
// --format, `--format csv` accepted, and any other input without --format one error listing the
// formats.
#include <gtest/gtest.h>

#include <cmath>

#include "datasets/formats/imu_csv.h"
#include "test_util.h"

namespace vipcap {
namespace {

using testing::ExpectContains;
using testing::RunCommand;
using testing::TempDir;

// Two sensors at 50 Hz with different sample counts, one masked sample.
ImuRecording SmallRecording() {
  ImuRecording rec;
  for (const auto& [name, n] : {std::pair<const char*, int>{"left_shin", 11}, {"head", 7}}) {
    ImuSensorData s;
    s.name = name;
    for (int i = 0; i < n; ++i) {
      s.time_s.push_back(0.5 + i * 0.02);
      s.inertial_from_sensor.push_back(Eigen::Quaterniond(Eigen::AngleAxisd(0.1 * i, Eigen::Vector3d::UnitZ())));
      s.acc_in_sensor.push_back(Eigen::Vector3d(0.1 * i, 0.0, 9.81));
      s.valid.push_back(i != 3);
    }
    rec.sensors.push_back(s);
  }
  return rec;
}

TEST(ImuInfoCsvTest, ReadsTheCanonicalCsvWithoutFormat) {
  VIPCAP_REQUIRE_BINARY();
  TempDir tmp;
  const ImuRecording rec = SmallRecording();
  const std::string csv = tmp.File("imu.csv");
  WriteImuCsv(csv, rec);
  std::string out;
  for (const std::string& format : {std::string(), std::string(" --format csv")}) {
    ASSERT_EQ(RunCommand(vipcap + " imu info " + csv + format, &out), 0) << out;
    ExpectContains(out, {csv + " (csv)", rec.Summary(), "left_shin", "head", "50.000"});
    // One line per sensor with its sample count and masked count.
    for (const ImuSensorData& s : rec.sensors) {
      char line[128];
      std::snprintf(line, sizeof(line), "%-24s %9d %9.3f %8d", s.name.c_str(), s.num_samples(), 50.0,
                    s.num_invalid());
      ExpectContains(out, {line});
    }
  }
  // A comment line before the header is skipped, as the reader skips it.
  const std::string commented = tmp.File("commented.csv");
  testing::WriteFileBytes(commented, "# exported by hand\n\n" + FormatImuCsv(rec));
  ASSERT_EQ(RunCommand(vipcap + " imu info " + commented, &out), 0) << out;
  ExpectContains(out, {"(csv)", rec.Summary()});

  // imu import reads it too (select + rename).
  const std::string renamed = tmp.File("renamed.csv");
  ASSERT_EQ(RunCommand(vipcap + " imu import " + csv + " --format csv --sensors head=forehead --quiet --out " +
                           renamed, &out), 0) << out;
  const ImuRecording back = ReadImuCsv(renamed);
  ASSERT_EQ(back.num_sensors(), 1);
  EXPECT_EQ(back.sensors[0].name, "forehead");
  EXPECT_EQ(back.sensors[0].time_s, rec.sensors[1].time_s);
}

TEST(ImuInfoCsvTest, OtherInputsWithoutFormatListTheFormats) {
  VIPCAP_REQUIRE_BINARY();
  TempDir tmp;
  std::string out;
  // An MT Manager-like text file and a CSV with another header: neither is guessed.
  testing::WriteFileBytes(tmp.File("mt.txt"), "// Update Rate: 100.0Hz\nPacketCounter\tAcc_X\n1\t0.1\n");
  testing::WriteFileBytes(tmp.File("other.csv"), "time,sensor,w,x,y,z\n0,a,1,0,0,0\n");
  for (const char* name : {"mt.txt", "other.csv"}) {
    EXPECT_NE(RunCommand(vipcap + " imu info " + tmp.File(name), &out), 0) << name;
    ExpectContains(out, {tmp.File(name), "--format", "xsens-mtm, xsens-dot, dip, totalcapture, csv"});
  }
  // --format csv on a file that is not one: the CSV reader's error, naming the file and line.
  EXPECT_NE(RunCommand(vipcap + " imu info " + tmp.File("other.csv") + " --format csv", &out), 0);
  ExpectContains(out, {"other.csv", "line 1"});
}

}  // namespace
}  // namespace vipcap
