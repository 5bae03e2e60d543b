// `vipcap imu import/info` as a user runs them: the real Xsens MTw export into the IMU CSV and
// back, a DIP npz (and the pkl converter script), --sensors/--rate, refusal to overwrite input.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <random>

#include "core/npy.h"
#include "datasets/formats/imu_csv.h"
#include "inertial/xsens_mtm.h"
#include "test_util.h"

namespace fs = std::filesystem;

namespace vipcap {
namespace {

using testing::RunCommand;
using testing::TempDir;

TEST(ImuCliTest, ImportsRealXsensMtwExportAndReadsItBack) {
  VIPCAP_REQUIRE_BINARY();
  VIPCAP_REQUIRE_SHARED_DATA("xsens-mtw");
  TempDir tmp;
  const std::string csv = tmp.File("imu.csv");
  std::string out;
  ASSERT_EQ(RunCommand(vipcap + " imu import " + shared_data +
                           " --format xsens-mtm --quiet --sensors 00B421E6=pelvis,00B4227D --out " +
                           csv,
                       &out),
            0)
      << out;
  EXPECT_TRUE(out.empty()) << out;
  const ImuRecording rec = ReadImuCsv(csv);
  ASSERT_EQ(rec.num_sensors(), 2);
  EXPECT_EQ(rec.sensors[0].name, "pelvis");
  EXPECT_EQ(rec.sensors[1].name, "00B4227D");
  // The same sample read directly from the export.
  const ImuSensorData direct =
      ReadXsensMtmFile(shared_data + "/MT_012005D6_009-001_00B421E6.txt", "pelvis");
  const ImuSensorData& d = rec.sensors[0];
  ASSERT_EQ(d.num_samples(), direct.num_samples());
  const int k = d.num_samples() / 2;
  ASSERT_TRUE(d.valid[k]);
  EXPECT_EQ(d.time_s[k], direct.time_s[k]);
  EXPECT_LT((d.acc_in_sensor[k] - direct.acc_in_sensor[k]).norm(), 1e-9);
  EXPECT_LT(d.inertial_from_sensor[k].angularDistance(direct.inertial_from_sensor[k]), 1e-9);
  // The first 200 samples are still (docs/capture-format.md): the specific force points up.
  ASSERT_TRUE(d.valid[100]);
  const Eigen::Vector3d up = d.inertial_from_sensor[100] * d.acc_in_sensor[100];
  EXPECT_GT(up.normalized().z(), std::cos(3.0 * M_PI / 180.0));

  // --rate: all 8 sensors on one clock; info reports it.
  const std::string csv50 = tmp.File("imu50.csv");
  ASSERT_EQ(RunCommand(vipcap + " imu import " + shared_data + " --format xsens-mtm --rate 50 --out " +
                           csv50,
                       &out),
            0)
      << out;
  EXPECT_NE(out.find("[imu] wrote"), std::string::npos) << out;
  const ImuRecording r50 = ReadImuCsv(csv50);
  ASSERT_EQ(r50.num_sensors(), 8);
  for (const ImuSensorData& s : r50.sensors) {
    ASSERT_GE(s.num_samples(), 2);
    EXPECT_NEAR(s.time_s[1] - s.time_s[0], 0.02, 1e-9);
    EXPECT_EQ(s.num_samples(), r50.sensors[0].num_samples());
  }
  ASSERT_EQ(RunCommand(vipcap + " imu info " + shared_data + " --format xsens-mtm", &out), 0) << out;
  EXPECT_NE(out.find("8 sensors"), std::string::npos) << out;
  EXPECT_NE(out.find("00B421E6"), std::string::npos) << out;
  EXPECT_NE(out.find("100.000"), std::string::npos) << out;  // the export's rate
}

TEST(ImuCliTest, ImportsDipNpzAndRefusesToOverwriteTheInput) {
  VIPCAP_REQUIRE_BINARY();
  TempDir tmp;
  const int n = 6, s = 17;
  std::mt19937 rng(31);
  std::vector<double> ori, acc;
  for (int i = 0; i < n * s; ++i) {
    Eigen::Matrix<double, 3, 3, Eigen::RowMajor> r = testing::RandomRotation(&rng);
    ori.insert(ori.end(), r.data(), r.data() + 9);
    acc.insert(acc.end(), {0.0, 0.0, 0.0});
  }
  for (int i = 0; i < 9; ++i) ori[(2 * s + 0) * 9 + i] = std::nan("");  // head, frame 2
  const std::string npz_path = tmp.File("s_01_01.npz");
  NpzFile npz(npz_path);
  npz.Set("imu_ori", NpyArray::FromDouble(ori, {n, s, 3, 3}));
  npz.Set("imu_acc", NpyArray::FromDouble(acc, {n, s, 3}));
  WriteNpz(npz_path, npz);

  std::string out;
  const std::string csv = tmp.File("dip.csv");
  ASSERT_EQ(RunCommand(vipcap + " imu import " + npz_path +
                           " --format dip --sensors head,pelvis --quiet --out " + csv,
                       &out),
            0)
      << out;
  const ImuRecording rec = ReadImuCsv(csv);
  ASSERT_EQ(rec.num_sensors(), 2);
  EXPECT_EQ(rec.sensors[1].name, "pelvis");
  EXPECT_EQ(rec.sensors[0].num_invalid(), 1);
  EXPECT_NEAR(rec.sensors[0].time_s[5], 5.0 / 60.0, 1e-12);
  // No free acceleration: the sensor reads +g up in F^I.
  const ImuSensorData& p = rec.sensors[1];
  EXPECT_LT((p.inertial_from_sensor[3] * p.acc_in_sensor[3] - Eigen::Vector3d(0, 0, 9.8707)).norm(),
            1e-9);

  ASSERT_EQ(RunCommand(vipcap + " imu info " + npz_path + " --format dip", &out), 0) << out;
  EXPECT_NE(out.find("17 sensors"), std::string::npos) << out;
  EXPECT_NE(out.find("llowerarm"), std::string::npos) << out;
  EXPECT_NE(out.find("60.000"), std::string::npos) << out;

  // Never over the input; an unknown sensor is one clear error.
  const auto before = fs::file_size(npz_path);
  EXPECT_EQ(RunCommand(vipcap + " imu import " + npz_path + " --format dip --quiet --out " + npz_path,
                       &out),
            1);
  EXPECT_NE(out.find("vipcap: error:"), std::string::npos) << out;
  EXPECT_EQ(fs::file_size(npz_path), before);
  EXPECT_EQ(RunCommand(vipcap + " imu import " + npz_path +
                           " --format dip --quiet --sensors nose --out " + tmp.File("x.csv"),
                       &out),
            1);
  EXPECT_NE(out.find("no sensor 'nose'"), std::string::npos) << out;
  EXPECT_NE(out.find("rfoot"), std::string::npos) << out;  // lists what there is
  EXPECT_FALSE(fs::exists(tmp.File("x.csv")));
}

TEST(ImuCliTest, DipPickleConverterFeedsTheImporter) {
  VIPCAP_REQUIRE_BINARY();
  const std::string python = "/usr/bin/python3";
  std::string out;
  if (RunCommand(python + " -c 'import numpy'", &out) != 0) {
    GTEST_SKIP() << "Debian's /usr/bin/python3 with numpy is needed: " << out;
  }
  TempDir tmp;
  const std::string pkl = tmp.File("01.pkl");
  const std::string make_pkl =
      "import numpy as np, pickle\n"
      "n = 4\n"
      "ori = np.tile(np.eye(3, dtype=np.float32), (n, 17, 1, 1))\n"
      "ori[1, 7] = np.nan\n"
      "acc = np.zeros((n, 17, 3), np.float32)\n"
      "acc[:, :, 0] = 1.0\n"
      "pickle.dump({'imu_ori': ori, 'imu_acc': acc, 'gt': np.zeros((n, 72)),"
      " 'sop': np.zeros((n, 72))}, open('" + pkl + "', 'wb'), protocol=2)\n";
  testing::WriteFileBytes(tmp.File("make.py"), make_pkl);
  ASSERT_EQ(RunCommand(python + " " + tmp.File("make.py"), &out), 0) << out;
  const std::string script = std::string(VIPCAP_SOURCE_DIR) + "/scripts/dip_pkl_to_npz.py";
  ASSERT_EQ(RunCommand(python + " " + script + " " + pkl + " " + tmp.File("sip.npz") + " --sip-only",
                       &out),
            0)
      << out;
  EXPECT_EQ(RunCommand(python + " " + script + " " + pkl + " " + pkl, &out), 1);
  EXPECT_NE(out.find("refusing to overwrite the input"), std::string::npos) << out;
  ASSERT_EQ(RunCommand(vipcap + " imu import " + tmp.File("sip.npz") + " --format dip --quiet --out " +
                           tmp.File("sip.csv"),
                       &out),
            0)
      << out;
  const ImuRecording rec = ReadImuCsv(tmp.File("sip.csv"));
  ASSERT_EQ(rec.num_sensors(), 6);
  EXPECT_EQ(rec.sensors[0].name, "llowerarm");  // sensor_names written by the script
  EXPECT_EQ(rec.sensors[5].name, "pelvis");
  EXPECT_EQ(rec.sensors[0].num_invalid(), 1);   // the NaN frame
  // Identity bone orientation, free acceleration (1, 0, 0) in F^D: f_S = (1, g, 0).
  EXPECT_LT((rec.sensors[4].acc_in_sensor[2] - Eigen::Vector3d(1.0, 9.8707, 0.0)).norm(), 1e-6);
}

}  // namespace
}  // namespace vipcap
