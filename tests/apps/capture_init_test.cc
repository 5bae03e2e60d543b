// `vipcap capture init` as a user runs it: a synth capture's manifest rebuilt from its parts
// (same parsed capture, same `vipcap run` result), an IMU-only capture that `vipcap sip` runs on,
// the real Xsens MTw export with the shipped sensor map, the errors (MAP.json id without data,
// malformed MAP.json, a non-empty OUT, an input as output), and the hint `vipcap run` / `vipcap
// sip` give when handed something that is not a capture.
#include <gtest/gtest.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <opencv2/core.hpp>
#include <opencv2/videoio.hpp>

#include "datasets/formats/capture.h"
#include "datasets/formats/imu_csv.h"
#include "datasets/formats/imu_import.h"
#include "datasets/formats/result.h"
#include "inertial/xsens_mtm.h"
#include "test_util.h"

namespace fs = std::filesystem;

namespace vipcap {
namespace {

using testing::ExpectContains;
using testing::RunCommand;
using testing::TempDir;

std::string Exact(double v) {
  char buf[40];
  std::snprintf(buf, sizeof(buf), "%.17g", v);
  return buf;
}

// A MAP.json listing these sensors, each under its own name as the id.
std::string MapFor(const std::vector<CaptureSensor>& sensors) {
  std::string out = "{\"format\": \"vipcap-sensor-map\", \"version\": 1, \"sensors\": [";
  for (size_t k = 0; k < sensors.size(); ++k) {
    const CaptureSensor& s = sensors[k];
    const std::string site = s.site_vertex >= 0 ? std::to_string(s.site_vertex) : "\"" + s.site + "\"";
    out += std::string(k ? ", " : "") + "{\"id\": \"" + s.name + "\", \"bone\": \"" + s.bone +
           "\", \"site\": " + site + ", \"role\": \"" + SensorRoleName(s.role) + "\"}";
  }
  return out + "]}";
}

void ExpectSameSensors(const std::vector<CaptureSensor>& a, const std::vector<CaptureSensor>& b) {
  ASSERT_EQ(a.size(), b.size());
  for (size_t k = 0; k < a.size(); ++k) {
    EXPECT_EQ(a[k].name, b[k].name) << k;
    EXPECT_EQ(a[k].site, b[k].site) << k;
    EXPECT_EQ(a[k].site_vertex, b[k].site_vertex) << k;
    EXPECT_EQ(a[k].bone, b[k].bone) << k;
    EXPECT_EQ(a[k].bone_joint, b[k].bone_joint) << k;
    EXPECT_EQ(a[k].role, b[k].role) << k;
  }
}

// Field by field; paths compared resolved (the rebuilt capture names the originals absolutely).
void ExpectSameCapture(const Capture& a, const Capture& b) {
  EXPECT_EQ(a.imu_rate_hz, b.imu_rate_hz);
  EXPECT_EQ(a.video_rate_hz, b.video_rate_hz);
  EXPECT_EQ(a.video_time_offset_s, b.video_time_offset_s);
  EXPECT_EQ(a.estimate_video_time_offset, b.estimate_video_time_offset);
  ASSERT_EQ(a.persons.size(), 1u);
  ASSERT_EQ(b.persons.size(), 1u);
  const CapturePerson &p = a.persons[0], &q = b.persons[0];
  EXPECT_EQ(p.id, q.id);
  EXPECT_EQ(p.gender, q.gender);
  EXPECT_EQ(p.body_model, q.body_model);
  EXPECT_EQ(p.betas, q.betas);
  EXPECT_EQ(p.height_m, q.height_m);
  ExpectSameSensors(p.sensors, q.sensors);
  ASSERT_TRUE(p.calibration && q.calibration);
  EXPECT_EQ(p.calibration->pose, q.calibration->pose);
  EXPECT_EQ(p.calibration->start_s, q.calibration->start_s);
  EXPECT_EQ(p.calibration->duration_s, q.calibration->duration_s);
  EXPECT_EQ(p.calibration->heading, q.calibration->heading);
  ASSERT_TRUE(a.video && b.video);
  EXPECT_EQ(a.video->num_frames, b.video->num_frames);
  EXPECT_EQ(a.video->file, b.video->file);
  for (int f : {0, a.video->num_frames - 1}) {
    EXPECT_EQ(fs::weakly_canonical(a.VideoFramePath(f)), fs::weakly_canonical(b.VideoFramePath(f)));
  }
  ASSERT_TRUE(a.detections && b.detections);
  EXPECT_EQ(a.detections->format, b.detections->format);
  EXPECT_EQ(fs::weakly_canonical(a.DetectionPath(0)), fs::weakly_canonical(b.DetectionPath(0)));
  for (const auto& [x, y] : {std::pair{a.camera_intrinsics, b.camera_intrinsics},
                             {a.board, b.board}, {a.reference, b.reference}}) {
    ASSERT_FALSE(x.empty());
    EXPECT_EQ(fs::weakly_canonical(a.Resolve(x)), fs::weakly_canonical(b.Resolve(y)));
  }
}

void ExpectSameImu(const ImuRecording& a, const ImuRecording& b) {
  ASSERT_EQ(a.num_sensors(), b.num_sensors());
  for (int s = 0; s < a.num_sensors(); ++s) {
    const ImuSensorData &x = a.sensors[s], &y = b.sensors[s];
    EXPECT_EQ(x.name, y.name);
    ASSERT_EQ(x.num_samples(), y.num_samples()) << x.name;
    EXPECT_EQ(x.time_s, y.time_s) << x.name;
    EXPECT_EQ(x.valid, y.valid) << x.name;
    for (int i = 0; i < x.num_samples(); ++i) {
      if (!x.valid[i]) continue;
      ASSERT_EQ(x.acc_in_sensor[i], y.acc_in_sensor[i]) << x.name << " sample " << i;
      ASSERT_EQ(x.inertial_from_sensor[i].coeffs(), y.inertial_from_sensor[i].coeffs()) << x.name;
    }
  }
}

TEST(CaptureInitTest, RebuildsSynthCaptureAndRunGivesTheSameResult) {
  VIPCAP_REQUIRE_BINARY();
  TempDir tmp;
  std::string out;
  const std::string cap = tmp.File("synth");
  // 25 frames at 640×480: the fewest in which the board is found and the wearer's tracklet is
  // long enough (20 frames) for the headings from the video.
  ASSERT_EQ(RunCommand(vipcap + " synth --motion builtin:walk --seconds 1.5 --video-rate 10 --width 640 "
                                "--height 480 --people 1 --no-validation-sensors --calib-still 0.6 "
                                "--calib-blend 0.4 --seed 5 --quiet --out " + cap, &out), 0) << out;
  const Capture original = ReadCapture(cap);
  const CapturePerson& person = original.persons[0];
  ASSERT_TRUE(person.calibration.has_value());
  // The shipped SIP map describes exactly the sensors vipcap synth writes.
  const SensorMap sip6 = ReadSensorMap(std::string(VIPCAP_SOURCE_DIR) + "/datasets/sensor_maps/sip6.json");
  std::vector<CaptureSensor> sip6_sensors;
  for (const SensorMapEntry& e : sip6.entries) sip6_sensors.push_back(e.sensor);
  ExpectSameSensors(sip6_sensors, person.sensors);

  testing::WriteFileBytes(tmp.File("map.json"), MapFor(person.sensors));
  std::string betas;
  for (double b : person.betas) betas += (betas.empty() ? "" : ",") + Exact(b);
  const CaptureCalibration& cal = *person.calibration;
  const std::string rebuilt = tmp.File("rebuilt");
  const std::string init =
      vipcap + " capture init " + rebuilt + " --imu " + cap + "/" + person.imu + " --imu-format csv" +
      " --sensors " + tmp.File("map.json") + " --person " + person.id + " --gender " + person.gender +
      " --betas " + betas + " --height " + Exact(*person.height_m) + " --video " + cap + "/video" +
      " --video-rate " + Exact(original.video_rate_hz) + " --video-offset " +
      Exact(original.video_time_offset_s) + " --detections " + cap + "/detections --intrinsics " + cap +
      "/camera.yaml --board " + cap + "/board.json --reference " + cap + "/reference/result.npz" +
      " --calibration " + cal.pose + "@" + Exact(cal.start_s) + ":" + Exact(cal.duration_s) +
      " --heading " + cal.heading + " --quiet";
  ASSERT_EQ(RunCommand(init, &out), 0) << out;
  ExpectContains(out, {"capture.json", "ready for vipcap run"});
  EXPECT_EQ(out.find("missing:"), std::string::npos) << out;
  const Capture copy = ReadCapture(rebuilt);
  ExpectSameCapture(original, copy);
  ExpectSameImu(ReadCaptureImu(original, 0), ReadCaptureImu(copy, 0));
  EXPECT_EQ(copy.persons[0].imu, "imu/" + person.id + ".csv");  // inside OUT: relative
  EXPECT_TRUE(fs::path(copy.camera_intrinsics).is_absolute());  // outside OUT: absolute

  // The same pipeline result on both.
  testing::WriteFileBytes(tmp.File("run.json"), R"({"fusion": {"link": "world"}})");
  for (const std::string& c : {cap, rebuilt}) {
    ASSERT_EQ(RunCommand(vipcap + " run " + c + " --out " + c + "-work --config " + tmp.File("run.json") +
                             " --quiet", &out), 0) << out;
  }
  const Result r0 = ReadResult(cap + "-work/result.npz");
  const Result r1 = ReadResult(rebuilt + "-work/result.npz");
  ASSERT_EQ(r0.num_persons(), 1);
  ASSERT_EQ(r1.num_persons(), 1);
  ASSERT_GT(r0.num_frames(), 0);
  EXPECT_EQ(r0.poses[0], r1.poses[0]);
  EXPECT_EQ(r0.trans[0], r1.trans[0]);
}

// A small IMU-only synth capture: its IMU CSV is the input of the tests below.
std::string MakeImuOnlySynth(const std::string& vipcap, const TempDir& tmp) {
  const std::string cap = tmp.File("imu_only");
  std::string out;
  EXPECT_EQ(RunCommand(vipcap + " synth --motion builtin:walk --seconds 1 --people 1 --no-video "
                                "--no-validation-sensors --calib-still 0.5 --seed 3 --quiet --out " + cap,
                       &out), 0) << out;
  return cap;
}

TEST(CaptureInitTest, ImuOnlyCaptureForSip) {
  VIPCAP_REQUIRE_BINARY();
  TempDir tmp;
  const std::string cap = MakeImuOnlySynth(vipcap, tmp);
  const Capture original = ReadCapture(cap);
  const std::string csv = cap + "/" + original.persons[0].imu;
  // Only five of the six sensors mapped: the sixth is left out with a note on stderr.
  std::vector<CaptureSensor> five(original.persons[0].sensors.begin(), original.persons[0].sensors.end() - 1);
  testing::WriteFileBytes(tmp.File("map.json"), MapFor(five));
  std::string out;
  const std::string imu_only = tmp.File("out");
  // IMU-only: the heading must be declared.
  EXPECT_NE(RunCommand(vipcap + " capture init " + imu_only + " --imu " + csv + " --sensors " +
                           tmp.File("map.json") + " --calibration tpose@0:0.5", &out), 0);
  ExpectContains(out, {"--heading", "required without --video"});
  EXPECT_FALSE(fs::exists(imu_only + "/capture.json"));
  const std::string dropped = original.persons[0].sensors.back().name;
  ASSERT_EQ(RunCommand(vipcap + " capture init " + imu_only + " --imu " + csv + " --sensors " +
                           tmp.File("map.json") + " --calibration tpose@0:0.5 --heading aligned:" +
                           five[0].name + "@0.25", &out), 0) << out;
  ExpectContains(out, {"note: sensor '" + dropped + "'", "map.json", "missing: no video", "vipcap sip only"});
  const Capture c = ReadCapture(imu_only);
  ExpectSameSensors(c.persons[0].sensors, five);
  EXPECT_EQ(c.imu_rate_hz, original.imu_rate_hz);  // the CSV's clock, recovered from its spacing
  EXPECT_FALSE(c.video.has_value());
  EXPECT_EQ(c.persons[0].calibration->heading, "aligned:" + five[0].name + "@0.25");
  EXPECT_EQ(ReadCaptureImu(c, 0).sensors[0].num_samples(),
            ReadCaptureImu(original, 0).sensors[0].num_samples());
  // `vipcap sip` runs on it (the declaration repeated as flags: sip's own reading of
  // persons[i].calibration is not what this test is about).
  ASSERT_EQ(RunCommand(vipcap + " sip " + imu_only + " --out " + tmp.File("sip") + " --calib pose "
                           "--calib-pose tpose --calib-time 0 --calib-window 0.5 --heading aligned:" +
                           five[0].name + "@0.25 --quiet", &out), 0)
      << out;
  EXPECT_TRUE(fs::exists(tmp.File("sip/result.npz")));
}

TEST(CaptureInitTest, VideoAsFilePatternOrFolder) {
  VIPCAP_REQUIRE_BINARY();
  TempDir tmp;
  const std::string cap = MakeImuOnlySynth(vipcap, tmp);
  const Capture original = ReadCapture(cap);
  testing::WriteFileBytes(tmp.File("map.json"), MapFor(original.persons[0].sensors));
  const std::string base = vipcap + " capture init --imu " + cap + "/" + original.persons[0].imu +
                           " --sensors " + tmp.File("map.json") + " --video-rate 30 --video-offset 0.5 ";
  std::string out;
  // A video file (MJPG/AVI), decoded once to count its frames.
  const int written = 7;
  const std::string video = tmp.File("clip.avi");
  {
    cv::VideoWriter writer(video, cv::VideoWriter::fourcc('M', 'J', 'P', 'G'), 30.0, cv::Size(64, 48), true);
    ASSERT_TRUE(writer.isOpened());
    for (int f = 0; f < written; ++f) writer.write(cv::Mat(48, 64, CV_8UC3, cv::Scalar(10 * f, 50, 90)));
  }
  ASSERT_EQ(RunCommand(base + tmp.File("from_file") + " --video " + video, &out), 0) << out;
  ExpectContains(out, {"missing: no detections", "missing: no intrinsics", "missing: no AprilTag board"});
  Capture c = ReadCapture(tmp.File("from_file"));
  ASSERT_TRUE(c.video.has_value());
  EXPECT_EQ(c.video->file, fs::weakly_canonical(video).string());
  EXPECT_EQ(c.video->num_frames, written);
  EXPECT_EQ(c.video_time_offset_s, 0.5);
  EXPECT_EQ(c.persons[0].calibration, std::nullopt);
  ExpectContains(out, {"missing: no calibration declared"});
  ASSERT_EQ(RunCommand(base + tmp.File("first3") + " --video " + video + " --num-frames 3", &out), 0) << out;
  EXPECT_EQ(ReadCapture(tmp.File("first3")).video->num_frames, 3);
  EXPECT_NE(RunCommand(base + tmp.File("too_many") + " --video " + video + " --num-frames 9", &out), 0);
  ExpectContains(out, {"clip.avi", "--num-frames 9"});

  // Frames numbered from 1, as a printf pattern and as a folder: the same video.
  fs::create_directories(tmp.File("frames"));
  for (int f = 1; f <= 4; ++f) testing::WriteFileBytes(tmp.File("frames/frame_" + std::to_string(f) + ".png"), "x");
  ASSERT_EQ(RunCommand(base + tmp.File("pattern") + " --video " + tmp.File("frames/frame_%d.png"), &out), 0) << out;
  ASSERT_EQ(RunCommand(base + tmp.File("folder") + " --video " + tmp.File("frames"), &out), 0) << out;
  for (const char* name : {"pattern", "folder"}) {
    c = ReadCapture(tmp.File(name));
    ASSERT_TRUE(c.video.has_value()) << name;
    EXPECT_EQ(c.video->num_frames, 4) << name;
    EXPECT_EQ(c.video->first_index, 1) << name;
    EXPECT_EQ(fs::weakly_canonical(c.VideoFramePath(3)), fs::weakly_canonical(tmp.File("frames/frame_4.png")));
  }
  // A gap in a folder's numbering is an error naming the missing file.
  testing::WriteFileBytes(tmp.File("frames/frame_6.png"), "x");
  EXPECT_NE(RunCommand(base + tmp.File("gap") + " --video " + tmp.File("frames"), &out), 0);
  ExpectContains(out, {"frames", "frame_5.png is missing"});
  // Without the video's rate or offset: refused.
  EXPECT_NE(RunCommand(vipcap + " capture init " + tmp.File("no_offset") + " --imu " + cap + "/" +
                           original.persons[0].imu + " --sensors " + tmp.File("map.json") +
                           " --video-rate 30 --video " + video, &out), 0);
  ExpectContains(out, {"--video-offset", "required with --video"});
}

TEST(CaptureInitTest, ErrorsNameTheFileAndKey) {
  VIPCAP_REQUIRE_BINARY();
  TempDir tmp;
  const std::string cap = MakeImuOnlySynth(vipcap, tmp);
  const Capture original = ReadCapture(cap);
  const std::string csv = cap + "/" + original.persons[0].imu;
  const std::string base = vipcap + " capture init " + tmp.File("out") + " --imu " + csv +
                           " --calibration tpose@0:0.5 --heading aligned:back@0.2 --sensors ";
  std::string out;
  // A map id the IMU file has no data for.
  std::vector<CaptureSensor> sensors = original.persons[0].sensors;
  sensors.push_back(sensors.back());
  sensors.back().name = "left_foot";
  testing::WriteFileBytes(tmp.File("missing.json"), MapFor(sensors));
  EXPECT_NE(RunCommand(base + tmp.File("missing.json"), &out), 0);
  ExpectContains(out, {"missing.json", "sensors[6].id", "'left_foot'", "has no data"});
  // Malformed maps: each error names the file and the key.
  const std::vector<std::pair<std::string, std::vector<std::string>>> bad = {
      {R"({"format": "vipcap-sensor-map", "version": 1, "sensors": [{"id": "head", "bone": "hed", "site": "imu_head"}]})",
       {"sensors[0].bone", "'hed' is not an SMPL joint"}},
      {R"({"format": "vipcap-sensor-map", "version": 1, "sensors": [{"id": "head", "site": "imu_head"}]})",
       {"missing key 'sensors[0].bone'"}},
      {R"({"format": "vipcap-sensor-map", "version": 1, "sensors": [{"id": "head", "bone": "head", "site": -3}]})",
       {"sensors[0].site"}},
      {R"({"format": "vipcap-sensor-map", "version": 1, "sensors": [{"id": "head", "bone": "head", "site": "imu_head", "rol": "x"}]})",
       {"unknown key 'sensors[0].rol'"}},
      {R"({"format": "vipcap-sensor-map", "version": 1, "sensors": [{"id": "a", "name": "x", "bone": "head", "site": 1}, {"id": "b", "name": "x", "bone": "head", "site": 2}]})",
       {"sensors[1].name", "used twice"}},
      {R"({"format": "vipcap-sensor-map", "version": 1, "sensors": [)", {"not valid JSON"}},
      {R"({"version": 1, "sensors": []})", {"missing key 'format'"}},
  };
  for (size_t i = 0; i < bad.size(); ++i) {
    const std::string map = tmp.File("bad" + std::to_string(i) + ".json");
    testing::WriteFileBytes(map, bad[i].first);
    EXPECT_NE(RunCommand(base + map, &out), 0) << bad[i].first;
    ExpectContains(out, bad[i].second);
    ExpectContains(out, {map});
  }
  EXPECT_FALSE(fs::exists(tmp.File("out")));  // nothing written by a failed init

  // An existing, non-empty OUT is refused; with --force an input is still never overwritten.
  testing::WriteFileBytes(tmp.File("map.json"), MapFor(original.persons[0].sensors));
  const std::string before = testing::ReadFileBytes(csv);
  EXPECT_NE(RunCommand(vipcap + " capture init " + cap + " --imu " + csv + " --sensors " +
                           tmp.File("map.json") + " --person " + original.persons[0].id, &out), 0);
  ExpectContains(out, {cap, "exists and is not empty", "--force"});
  EXPECT_NE(RunCommand(vipcap + " capture init " + cap + " --force --imu " + csv + " --sensors " +
                           tmp.File("map.json") + " --person " + original.persons[0].id, &out), 0);
  ExpectContains(out, {"refusing to overwrite an input file"});
  EXPECT_EQ(testing::ReadFileBytes(csv), before);
  // A --video folder without numbered frames.
  EXPECT_NE(RunCommand(base + tmp.File("map.json") + " --video " + cap, &out), 0);
  ExpectContains(out, {"no numbered image files"});
}

TEST(CaptureInitTest, RunAndSipSayHowToMakeACapture) {
  VIPCAP_REQUIRE_BINARY();
  TempDir tmp;
  std::string out;
  testing::WriteFileBytes(tmp.File("clip.mp4"), "not really a video");
  EXPECT_NE(RunCommand(vipcap + " run " + tmp.File("clip.mp4") + " --out " + tmp.File("work"), &out), 0);
  ExpectContains(out, {"clip.mp4", "is a file, not a capture folder", "vipcap capture init",
                       "--video " + tmp.File("clip.mp4")});
  fs::create_directories(tmp.File("frames"));
  testing::WriteFileBytes(tmp.File("frames/000000.png"), "x");
  EXPECT_NE(RunCommand(vipcap + " sip " + tmp.File("frames") + " --out " + tmp.File("sip"), &out), 0);
  ExpectContains(out, {"frames", "without capture.json", "vipcap capture init"});
  EXPECT_FALSE(fs::exists(tmp.File("work")));
}

TEST(CaptureInitTest, RealXsensMtwExportWithTheShippedMap) {
  VIPCAP_REQUIRE_BINARY();
  VIPCAP_REQUIRE_SHARED_DATA("xsens-mtw");
  TempDir tmp;
  const std::string map_path = std::string(VIPCAP_SOURCE_DIR) + "/datasets/sensor_maps/xsens-mtw-shared-data.json";
  const SensorMap map = ReadSensorMap(map_path);
  ASSERT_EQ(map.entries.size(), 6u);
  std::string out;
  const std::string cap = tmp.File("mtw");
  ASSERT_EQ(RunCommand(vipcap + " capture init " + cap + " --imu " + shared_data +
                           " --imu-format xsens-mtm --sensors " + map_path +
                           " --calibration npose@0:1 --heading aligned:pelvis@0.5", &out), 0) << out;
  ExpectContains(out, {"note: sensor '00B421E6'", "note: sensor '00B421EF'", "missing: no video"});
  const Capture c = ReadCapture(cap);
  std::vector<CaptureSensor> expected;
  for (const SensorMapEntry& e : map.entries) expected.push_back(e.sensor);
  ExpectSameSensors(c.persons[0].sensors, expected);
  EXPECT_NEAR(c.imu_rate_hz, 100.0, 1e-9);  // the export's "Update Rate: 100.0Hz"
  const ImuRecording rec = ReadCaptureImu(c, 0);
  ASSERT_EQ(rec.num_sensors(), 6);
  for (size_t k = 0; k < map.entries.size(); ++k) {
    const ImuSensorData direct =
        ReadXsensMtmFile(shared_data + "/MT_012005D6_009-001_" + map.entries[k].id + ".txt");
    EXPECT_EQ(rec.sensors[k].name, map.entries[k].sensor.name);
    EXPECT_EQ(rec.sensors[k].num_samples(), direct.num_samples()) << map.entries[k].id;
    EXPECT_EQ(rec.sensors[k].time_s.back(), direct.time_s.back()) << map.entries[k].id;
  }
}

}  // namespace
}  // namespace vipcap
