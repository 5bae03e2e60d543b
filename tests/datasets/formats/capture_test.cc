#include "datasets/formats/capture.h"

#include <gtest/gtest.h>

#include <filesystem>

#include "body/body_model.h"
#include "body/toy_model.h"
#include "core/error.h"
#include "test_util.h"

namespace vipcap {
namespace {

using testing::InputErrorOf;
using testing::ExpectContains;

namespace fs = std::filesystem;
using testing::ReadFileBytes;
using testing::TempDir;
using testing::WriteFileBytes;



// The example manifest of docs/capture-format.md (kept in sync by hand: if you change one, change
// both).
const char* kDocExample = R"({
  "format": "vipcap-capture",
  "version": 1,
  "description": "walking in the courtyard",
  "imu_rate_hz": 60,
  "video_rate_hz": 30,
  "video_time_offset_s": 0.25,
  "persons": [
    {
      "id": "p0",
      "gender": "female",
      "body_model": "builtin",
      "height_m": 1.68,
      "imu": "imu/p0.csv",
      "calibration": {"pose": "tpose", "start_s": 0.5, "duration_s": 1.0, "heading": "video"},
      "sensors": [
        {"name": "head",        "site": "imu_head",        "bone": "head",        "role": "tracking"},
        {"name": "back",        "site": "imu_back",        "bone": "pelvis",      "role": "tracking"},
        {"name": "left_wrist",  "site": "imu_left_wrist",  "bone": "left_elbow",  "role": "tracking"},
        {"name": "right_wrist", "site": "imu_right_wrist", "bone": "right_elbow", "role": "tracking"},
        {"name": "left_shin",   "site": "imu_left_shin",   "bone": "left_knee",   "role": "tracking"},
        {"name": "right_shin",  "site": "imu_right_shin",  "bone": "right_knee",  "role": "tracking"},
        {"name": "left_thigh",  "site": 1234,              "bone": "left_hip",    "role": "validation"}
      ]
    }
  ],
  "video": {"frames": "video/%06d.png", "num_frames": 3},
  "detections": {"folder": "detections", "format": "BODY_25",
                 "pattern": "video_%012d_keypoints.json"},
  "camera": {"intrinsics": "camera.yaml"},
  "board": "board.json",
  "reference": "reference/result.npz",
  "x_lab_notes": "ignored by vipcap"
})";

// Creates the files kDocExample references (contents are irrelevant to the manifest reader).
void MakeCaptureFiles(const std::string& dir) {
  for (const char* sub : {"imu", "video", "detections", "reference"}) {
    fs::create_directories(fs::path(dir) / sub);
  }
  WriteFileBytes(dir + "/imu/p0.csv", "time_s,sensor,qw,qx,qy,qz,ax,ay,az\n");
  for (int f = 0; f < 3; ++f) {
    WriteFileBytes(dir + "/video/" + FormatFramePattern("%06d.png", f), "png");
  }
  WriteFileBytes(dir + "/camera.yaml", "%YAML:1.0\n");
  WriteFileBytes(dir + "/board.json", "{}");
  WriteFileBytes(dir + "/reference/result.npz", "npz");
}

TEST(Capture, ReadsTheDocumentedExample) {
  TempDir dir;
  MakeCaptureFiles(dir.path());
  WriteFileBytes(dir.File("capture.json"), kDocExample);
  const Capture c = ReadCapture(dir.path());
  EXPECT_EQ(c.folder, dir.path());
  EXPECT_EQ(c.description, "walking in the courtyard");
  EXPECT_EQ(c.imu_rate_hz, 60.0);
  EXPECT_EQ(c.video_rate_hz, 30.0);
  EXPECT_EQ(c.video_time_offset_s, 0.25);
  ASSERT_EQ(c.persons.size(), 1u);
  const CapturePerson& p = c.persons[0];
  EXPECT_EQ(p.id, "p0");
  EXPECT_EQ(p.gender, "female");
  EXPECT_EQ(p.body_model, "builtin");
  EXPECT_TRUE(p.betas.empty());
  ASSERT_TRUE(p.height_m.has_value());
  EXPECT_EQ(*p.height_m, 1.68);
  ASSERT_TRUE(p.calibration.has_value());
  EXPECT_EQ(p.calibration->pose, "tpose");
  EXPECT_EQ(p.calibration->start_s, 0.5);
  EXPECT_EQ(p.calibration->duration_s, 1.0);
  EXPECT_EQ(p.calibration->heading, "video");
  ASSERT_EQ(p.sensors.size(), 7u);
  EXPECT_EQ(p.sensors[2].name, "left_wrist");
  EXPECT_EQ(p.sensors[2].site, landmarks::kLeftWristImu);
  EXPECT_EQ(p.sensors[2].bone_joint, kLeftElbow);
  EXPECT_EQ(p.sensors[6].site_vertex, 1234);
  EXPECT_TRUE(p.sensors[6].site.empty());
  EXPECT_EQ(p.sensors[6].role, SensorRole::kValidation);
  ASSERT_TRUE(c.video && c.detections);
  EXPECT_EQ(c.video->num_frames, 3);
  EXPECT_EQ(c.detections->format, KeypointFormat::kBody25);
  EXPECT_EQ(c.camera_intrinsics, "camera.yaml");
  EXPECT_EQ(c.board, "board.json");
  EXPECT_EQ(c.reference, "reference/result.npz");
  // Derived paths and times.
  EXPECT_EQ(c.VideoFramePath(2), (fs::path(dir.path()) / "video/000002.png").string());
  EXPECT_EQ(c.DetectionPath(5),
            (fs::path(dir.path()) / "detections/video_000000000005_keypoints.json").string());
  EXPECT_DOUBLE_EQ(c.VideoFrameTime(3), 0.25 + 3 / 30.0);
  EXPECT_EQ(c.Resolve("/abs/file"), "/abs/file");
  // Reading the manifest path directly is the same.
  EXPECT_EQ(ReadCapture(dir.File("capture.json")).persons[0].sensors.size(), 7u);
}

TEST(Capture, WriteReadRoundTrip) {
  TempDir dir;
  MakeCaptureFiles(dir.path());
  WriteFileBytes(dir.File("capture.json"), kDocExample);
  Capture c = ReadCapture(dir.path());
  c.persons[0].betas = {0.5, -1.25, 0.0};
  c.video->first_index = 0;
  WriteCaptureManifest(c);
  const std::string text = ReadFileBytes(dir.File("capture.json"));
  EXPECT_LT(text.find("\"format\""), text.find("\"persons\""));  // documented key order
  const Capture back = ReadCapture(dir.path());
  EXPECT_EQ(FormatCaptureManifest(back), FormatCaptureManifest(c));
  EXPECT_EQ(back.persons[0].betas, c.persons[0].betas);
  EXPECT_EQ(back.persons[0].sensors[6].site_vertex, 1234);
}

TEST(Capture, MinimalImuOnlyCapture) {
  TempDir dir;
  fs::create_directories(dir.File("imu"));
  WriteFileBytes(dir.File("imu/a.csv"),
                 "time_s,sensor,qw,qx,qy,qz,ax,ay,az\n0,s0,1,0,0,0,0,0,9.81\n"
                 "0.01,s0,1,0,0,0,0,0,9.81\n");
  WriteFileBytes(dir.File("capture.json"), R"({"format": "vipcap-capture", "version": 1,
      "imu_rate_hz": 100, "persons": [{"id": "a", "gender": "neutral", "imu": "imu/a.csv",
      "sensors": [{"name": "s0", "site": "imu_back", "bone": "pelvis"}]}]})");
  const Capture c = ReadCapture(dir.path());
  EXPECT_FALSE(c.video.has_value());
  EXPECT_EQ(c.persons[0].sensors[0].role, SensorRole::kTracking);  // default
  const ImuRecording imu = ReadCaptureImu(c, 0);
  ASSERT_EQ(imu.num_sensors(), 1);
  EXPECT_EQ(imu.sensors[0].num_samples(), 2);
}

TEST(Capture, ImuAndDetectionsThroughTheManifest) {
  TempDir dir;
  MakeCaptureFiles(dir.path());
  WriteFileBytes(dir.File("capture.json"), kDocExample);
  const Capture c = ReadCapture(dir.path());
  // A CSV naming a sensor the manifest does not list: error naming the CSV and its line.
  WriteFileBytes(dir.File("imu/p0.csv"),
                 "time_s,sensor,qw,qx,qy,qz,ax,ay,az\n0,head,1,0,0,0,0,0,9.81\n"
                 "0,chest,1,0,0,0,0,0,9.81\n");
  ExpectContains(InputErrorOf([&] { ReadCaptureImu(c, 0); }),
                 {"imu/p0.csv", "line 3", "unknown sensor 'chest'", "left_wrist"});
  // Detections: frame 1 of 3 has a file, the others are masked.
  FrameDetections one;
  one.people.push_back({-1, KeypointMatrix::Zero(25, 3)});
  WriteOpenPoseJson(c.DetectionPath(1), one, KeypointFormat::kBody25);
  int missing = 0;
  const auto frames = ReadCaptureDetections(c, &missing);
  ASSERT_EQ(frames.size(), 3u);
  EXPECT_EQ(missing, 2);
  EXPECT_TRUE(frames[1].file_present);
  EXPECT_EQ(frames[1].people.size(), 1u);
}

TEST(Capture, SensorsAgainstTheBodyModel) {
  TempDir dir;
  MakeCaptureFiles(dir.path());
  WriteFileBytes(dir.File("capture.json"), kDocExample);
  Capture c = ReadCapture(dir.path());
  BodyModelData data = testing::RandomSmplTreeModelData(2000, 10, 7);
  for (const char* name :
       {landmarks::kHeadImu, landmarks::kBackImu, landmarks::kLeftWristImu,
        landmarks::kRightWristImu, landmarks::kLeftShinImu, landmarks::kRightShinImu}) {
    data.landmarks[name] = 10;
  }
  const BodyModel model(data);
  CheckCaptureBodyModel(c, 0, model);  // all sites known, vertex 1234 < 2000

  c.persons[0].sensors[0].site = "imu_forehead";
  ExpectContains(InputErrorOf([&] { CheckCaptureBodyModel(c, 0, model); }),
                 {"capture.json", "persons[0].sensors[0].site", "'imu_forehead'", "imu_head"});
  c.persons[0].sensors[0].site = landmarks::kHeadImu;
  c.persons[0].sensors[6].site_vertex = 5000;
  ExpectContains(InputErrorOf([&] { CheckCaptureBodyModel(c, 0, model); }),
                 {"persons[0].sensors[6].site", "vertex 5000", "2000 vertices"});
  c.persons[0].sensors[6].site_vertex = 1;
  c.persons[0].betas.assign(11, 0.0);
  ExpectContains(InputErrorOf([&] { CheckCaptureBodyModel(c, 0, model); }),
                 {"persons[0].betas", "11 values"});
}

TEST(Capture, FramePatterns) {
  EXPECT_EQ(FormatFramePattern("video/%06d.png", 12), "video/000012.png");
  EXPECT_EQ(FormatFramePattern("%d.jpg", 12), "12.jpg");
  EXPECT_EQ(FormatFramePattern("%4d", 12), "  12");
  EXPECT_EQ(FormatFramePattern("100%%_%03d", 7), "100%_007");
  EXPECT_EQ(FormatFramePattern("img_%012d_keypoints.json", 1234567),
            "img_000001234567_keypoints.json");
  std::string problem;
  EXPECT_FALSE(CheckFramePattern("video/%s.png", &problem));
  EXPECT_FALSE(CheckFramePattern("video/frame.png", &problem));
  ExpectContains(problem, {"exactly one", "has 0"});
  EXPECT_FALSE(CheckFramePattern("%d_%d", &problem));
  EXPECT_FALSE(CheckFramePattern("%099d", &problem));
  EXPECT_FALSE(CheckFramePattern("%06", &problem));
}

// ---- Malformed manifests ------------------------------------------------------------------

// Replaces the first `from` in the example by `to`.
std::string Example(const std::string& from, const std::string& to) {
  std::string text = kDocExample;
  const size_t at = text.find(from);
  EXPECT_NE(at, std::string::npos) << from;
  return text.replace(at, from.size(), to);
}

std::string ManifestError(const std::string& text, bool make_files = true) {
  TempDir dir;
  if (make_files) MakeCaptureFiles(dir.path());
  WriteFileBytes(dir.File("capture.json"), text);
  return InputErrorOf([&] { ReadCapture(dir.path()); });
}

TEST(CaptureMalformed, TruncatedAndInvalidJson) {
  const std::string text = kDocExample;
  ExpectContains(ManifestError(text.substr(0, text.size() / 2)),
                 {"capture.json", "not valid JSON", "line "});
  ExpectContains(ManifestError("[]"), {"capture.json", "JSON object"});
  TempDir empty;
  ExpectContains(InputErrorOf([&] { ReadCapture(empty.path()); }),
                 {"capture.json", "manifest not found"});
}

TEST(CaptureMalformed, VideoTimeOffsetEstimateOrNumber) {
  // "estimate" is the one string accepted; it round-trips.
  {
    TempDir dir;
    MakeCaptureFiles(dir.path());
    WriteFileBytes(dir.File("capture.json"),
                   Example(R"("video_time_offset_s": 0.25,)", R"("video_time_offset_s": "estimate",)"));
    const Capture c = ReadCapture(dir.path());
    EXPECT_TRUE(c.estimate_video_time_offset);
    EXPECT_NE(FormatCaptureManifest(c).find(R"("video_time_offset_s": "estimate")"), std::string::npos);
  }
  ExpectContains(ManifestError(Example(R"("video_time_offset_s": 0.25,)", R"("video_time_offset_s": "soon",)")),
                 {"capture.json", "video_time_offset_s", "estimate"});
}

TEST(CaptureMalformed, MissingKeys) {
  ExpectContains(ManifestError(Example(R"("imu": "imu/p0.csv",)", "")),
                 {"capture.json", "missing key 'persons[0].imu'"});
  ExpectContains(ManifestError(Example(R"("imu_rate_hz": 60,)", "")),
                 {"missing key 'imu_rate_hz'"});
  ExpectContains(ManifestError(Example(R"("video_time_offset_s": 0.25,)", "")),
                 {"missing key 'video_time_offset_s'"});
  ExpectContains(ManifestError(Example(R"("bone": "head", )", "")),
                 {"missing key 'persons[0].sensors[0].bone'"});
}

TEST(CaptureMalformed, WrongTypes) {
  ExpectContains(ManifestError(Example(R"("imu_rate_hz": 60)", R"("imu_rate_hz": "60")")),
                 {"capture.json", "'imu_rate_hz' must be a number", "string"});
  ExpectContains(ManifestError(Example(R"("num_frames": 3)", R"("num_frames": 3.5)")),
                 {"'video.num_frames' must be an integer"});
  ExpectContains(ManifestError(Example(R"("site": 1234)", R"("site": -3)")),
                 {"'persons[0].sensors[6].site' must be a landmark name or a vertex id"});
  ExpectContains(ManifestError(Example(R"("height_m": 1.68)", R"("height_m": [1.68])")),
                 {"'persons[0].height_m' must be a number"});
  ExpectContains(ManifestError(Example(R"("persons": [)", R"("persons": {"a": [)")),
                 {"capture.json"});  // invalid JSON now: still names the file
}

TEST(CaptureMalformed, CalibrationDeclaration) {
  const std::string cal = R"("pose": "tpose", "start_s": 0.5, "duration_s": 1.0, "heading": "video")";
  auto with = [&](const std::string& replacement) {
    return ManifestError(Example(cal, replacement));
  };
  ExpectContains(with(R"("pose": "kpose", "start_s": 0.5)"),
                 {"capture.json", "'persons[0].calibration.pose'", "'kpose'", "npose"});
  ExpectContains(with(R"("pose": "tpose")"), {"missing key 'persons[0].calibration.start_s'"});
  ExpectContains(with(R"("pose": "tpose", "start_s": 0.5, "duration_s": 0)"),
                 {"'persons[0].calibration.duration_s'", "must be > 0"});
  ExpectContains(with(R"("pose": "tpose", "start_s": 0.5, "heading": "magnetic")"),
                 {"'persons[0].calibration.heading'", "'magnetic'", "shared"});
  ExpectContains(with(R"("pose": "tpose", "start_s": 0.5, "heading": "aligned:")"),
                 {"'persons[0].calibration.heading'"});
  ExpectContains(with(R"("pose": "tpose", "start_s": 0.5, "held": 1)"),
                 {"unknown key 'persons[0].calibration.held'"});
  ExpectContains(with(R"("pose": "calib/pose.npy", "start_s": 0.5)"),
                 {"'persons[0].calibration.pose'", "calib/pose.npy"});  // the file is missing
}

TEST(Capture, CalibrationHeadingDefaultsToTheVideo) {
  TempDir dir;
  MakeCaptureFiles(dir.path());
  WriteFileBytes(dir.File("capture.json"),
                 Example(R"(, "heading": "video")", ""));
  const Capture c = ReadCapture(dir.path());
  ASSERT_TRUE(c.persons[0].calibration);
  EXPECT_EQ(c.persons[0].calibration->heading, "video");
  // A shared declaration survives a write/read round trip.
  Capture shared = c;
  shared.persons[0].calibration->heading = "shared";
  WriteCaptureManifest(shared);
  EXPECT_EQ(ReadCapture(dir.path()).persons[0].calibration->heading, "shared");
}

TEST(CaptureMalformed, UnknownKeysAndValues) {
  ExpectContains(ManifestError(Example(R"("imu_rate_hz")", R"("imu_rate")")),
                 {"capture.json", "unknown key 'imu_rate'", "imu_rate_hz"});
  ExpectContains(
      ManifestError(Example(R"("gender": "female",)", R"("gender": "female", "weight_kg": 60,)")),
      {"unknown key 'persons[0].weight_kg'"});
  ExpectContains(
      ManifestError(Example(R"("bone": "left_elbow")", R"("bone": "left_elbw")")),
      {"'persons[0].sensors[2].bone'", "'left_elbw' is not an SMPL joint", "left_elbow"});
  ExpectContains(ManifestError(Example(R"("role": "validation")", R"("role": "held_out")")),
                 {"'persons[0].sensors[6].role'", "'held_out'"});
  ExpectContains(ManifestError(Example(R"("gender": "female")", R"("gender": "f")")),
                 {"'persons[0].gender'", "'f'"});
  ExpectContains(ManifestError(Example(R"("name": "back")", R"("name": "head")")),
                 {"'persons[0].sensors[1].name'", "'head' is used twice"});
  ExpectContains(ManifestError(Example(R"("name": "back")", R"("name": "back,upper")")),
                 {"'persons[0].sensors[1].name'", "commas"});
  ExpectContains(ManifestError(Example(R"("format": "BODY_25")", R"("format": "BODY25")")),
                 {"'detections.format'", "'BODY25'"});
  ExpectContains(ManifestError(Example(R"("version": 1)", R"("version": 2)")),
                 {"'version'", "2 is not supported", "newer vipcap"});
  ExpectContains(ManifestError(Example(R"("format": "vipcap-capture")", R"("format": "capture")")),
                 {"'format'", "vipcap-capture"});
  ExpectContains(ManifestError(Example(R"("height_m": 1.68)", R"("height_m": 168)")),
                 {"'persons[0].height_m'", "168 is not a body height in metres"});
  ExpectContains(
      ManifestError(Example(R"("frames": "video/%06d.png")", R"("frames": "video/%s.png")")),
      {"'video.frames'", "only %d"});
  ExpectContains(ManifestError(Example(R"("imu_rate_hz": 60)", R"("imu_rate_hz": 0)")),
                 {"'imu_rate_hz'", "positive"});
}

TEST(CaptureMalformed, MissingReferencedFiles) {
  TempDir dir;
  MakeCaptureFiles(dir.path());
  WriteFileBytes(dir.File("capture.json"), kDocExample);
  auto error_after_removing = [&](const std::string& relative) {
    const std::string path = dir.File(relative);
    const std::string saved = ReadFileBytes(path);
    fs::remove(path);
    const std::string error = InputErrorOf([&] { ReadCapture(dir.path()); });
    WriteFileBytes(path, saved);
    return error;
  };
  ExpectContains(error_after_removing("imu/p0.csv"),
                 {"capture.json", "'persons[0].imu'", "'imu/p0.csv' not found",
                  (fs::path(dir.path()) / "imu/p0.csv").string()});
  ExpectContains(error_after_removing("camera.yaml"), {"'camera.intrinsics'", "camera.yaml"});
  ExpectContains(error_after_removing("board.json"), {"'board'", "board.json"});
  ExpectContains(error_after_removing("reference/result.npz"), {"'reference'"});
  ExpectContains(error_after_removing("video/000002.png"),
                 {"'video.frames (frame 2)'", "video/000002.png"});
  fs::remove_all(dir.File("detections"));
  ExpectContains(InputErrorOf([&] { ReadCapture(dir.path()); }),
                 {"'detections.folder'", "folder 'detections' not found"});
}

TEST(CaptureMalformed, InconsistentSections) {
  // Detections without a video.
  std::string text = kDocExample;
  for (const char* key : {R"("video": {)", R"("video_rate_hz")", R"("video_time_offset_s")"}) {
    const size_t from = text.find(key);
    ASSERT_NE(from, std::string::npos) << key;
    text.erase(from, text.find("\n", from) - from + 1);
  }
  ExpectContains(ManifestError(text), {"capture.json", "'video'", "required when detections"});
  // No persons.
  ExpectContains(ManifestError(R"({"format": "vipcap-capture", "version": 1, "imu_rate_hz": 60,
                                   "persons": []})"),
                 {"'persons'", "at least one person"});
  // Both a frame pattern and a file.
  ExpectContains(
      ManifestError(Example(R"("num_frames": 3)", R"("num_frames": 3, "file": "v.mp4")")),
      {"'video'", "exactly one of 'frames'"});
}

}  // namespace
}  // namespace vipcap
