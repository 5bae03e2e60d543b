// A capture: what one recording session produced, described by a `capture.json` manifest in the
// capture folder (docs/capture-format.md is the reference for every field, frame and unit).
//
//   capture/
//   ├─ capture.json            this manifest
//   ├─ imu/<person>.csv        one canonical IMU CSV per person (datasets/formats/imu_csv.h)
//   ├─ video/000000.png …      frames (or one video file)
//   ├─ detections/*_keypoints.json   OpenPose JSON per frame (datasets/formats/openpose.h)
//   ├─ camera.yaml             OpenCV FileStorage intrinsics (datasets/formats/camera_yaml.h)
//   ├─ board.json              optional AprilTag board (datasets/formats/board.h)
//   └─ reference/result.npz    optional ground truth in the result format (datasets/formats/result.h)
//
// Paths in the manifest are relative to the capture folder (absolute paths are accepted but make
// the capture non-portable). Reading validates the manifest once: every error is an InputError
// naming capture.json and the key ("persons[0].sensors[2].bone: ..."); unknown keys are errors
// (typos must not be ignored silently) except top-level keys starting with "x_", which are
// reserved for users and ignored.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "datasets/formats/board.h"
#include "datasets/formats/camera_yaml.h"
#include "datasets/formats/imu_csv.h"
#include "datasets/formats/openpose.h"

namespace vipcap {

class BodyModel;

inline constexpr const char* kCaptureManifestName = "capture.json";
inline constexpr const char* kCaptureFormatName = "vipcap-capture";
inline constexpr int kCaptureFormatVersion = 1;

enum class SensorRole {
  kTracking,    // used by the solvers
  kValidation,  // held out: only compared against the estimate (SIP's validation IMUs)
};
const char* SensorRoleName(SensorRole role);  // "tracking" / "validation"

struct CaptureSensor {
  std::string name;      // unique within the person; the `sensor` column of the IMU CSV
  std::string site;      // landmark name (body/body_model.h landmarks), "" if site_vertex ≥ 0
  int site_vertex = -1;  // vertex id when the manifest gives a number, else −1
  std::string bone;      // SMPL joint whose frame the sensor moves rigidly with (SmplJointNames)
  int bone_joint = -1;   // index of `bone` in SMPL's joint order (derived on read)
  SensorRole role = SensorRole::kTracking;
};

// The calibration routine a wearer performed (capture.json persons[i].calibration): a pose held
// still from start_s for duration_s (IMU clock), from which each sensor's mounting
// (bone_from_sensor) follows, and where each sensor's heading about gravity comes from.
// docs/capture-format.md, "Calibration"; docs/calibration.md derives it.
struct CaptureCalibration {
  std::string pose = "tpose";  // "tpose" | "apose" | "npose" (arms down) | a .npy of 72 values
                               // (relative to the capture folder): the pose held still
  double start_s = 0.0;        // start of the still pose (IMU clock, s)
  double duration_s = 0.5;     // how long it is held (s), > 0
  // "video": every sensor's heading unknown, estimated from the video (needs video + camera);
  // "shared": the sensors share one inertial heading (magnetometer-synced systems), one heading
  //           per person estimated from the video;
  // "aligned:SENSOR@T", "forward:SENSOR:x,y,z", "given:FILE" (IMU-only declarations, as the
  //           flags of `vipcap sip` take them). Default: "video" when the capture has a video.
  std::string heading;
};
// "tpose" | "apose" | "npose" | ends in .npy; "video" | "shared" | aligned:/forward:/given: with
// a non-empty rest. False with the reason otherwise.
bool CheckCalibrationPoseSpec(const std::string& pose, std::string* problem = nullptr);
bool CheckCalibrationHeadingSpec(const std::string& heading, std::string* problem = nullptr);

struct CapturePerson {
  std::string id;                      // unique, non-empty
  std::string gender;                  // "male", "female" or "neutral"
  std::string body_model = "builtin";  // "builtin" or an SMPL-layout .npz (relative path)
  std::vector<double> betas;           // shape coefficients if known (else empty)
  std::optional<double> height_m;      // body height if known (m)
  std::string imu;                     // this person's IMU CSV (relative path)
  std::vector<CaptureSensor> sensors;  // ≥ 1
  std::optional<CaptureCalibration> calibration;  // the declared routine, if any

  std::vector<std::string> SensorNames() const;
};

struct CaptureVideo {
  std::string frames;   // printf-style pattern with one integer field ("video/%06d.png"), or ""
  std::string file;     // a video file, or "" (exactly one of frames/file is set)
  int num_frames = 0;   // N ≥ 1
  int first_index = 0;  // file index of video frame 0 in `frames` (e.g. 1 for 000001.png)
};

struct CaptureDetections {
  std::string folder = "detections";  // relative path of the folder holding the JSON files
  KeypointFormat format = KeypointFormat::kBody25;
  std::string pattern;  // file name pattern with one integer field: "video_%012d_keypoints.json"
  int first_index = 0;  // file index of video frame 0
};

struct Capture {
  std::string folder;  // the capture folder; relative paths resolve against it
  int version = kCaptureFormatVersion;
  std::string description;             // free text (may be empty)
  double imu_rate_hz = 0.0;            // nominal IMU sample rate (Hz), > 0
  double video_rate_hz = 0.0;          // video frame rate (Hz), > 0 when there is a video
  double video_time_offset_s = 0.0;    // time of video frame 0 on the IMU clock (s)
  bool estimate_video_time_offset = false;  // capture.json says "estimate": `vipcap run`
                                            // estimates it (fusion/time_offset.h) and sets
                                            // video_time_offset_s; other commands refuse it
  std::vector<CapturePerson> persons;  // ≥ 1
  std::optional<CaptureVideo> video;
  std::optional<CaptureDetections> detections;  // requires video
  std::string camera_intrinsics;  // camera.yaml (relative path), "" if none; requires video
  std::string board;              // board.json (relative path), "" if none; requires video
  std::string reference;          // reference result.npz (relative path), "" if none

  std::string ManifestPath() const;                        // folder/capture.json
  std::string Resolve(const std::string& relative) const;  // folder/relative (absolute: as is)
  // Time of video frame f on the IMU clock: video_time_offset_s + f / video_rate_hz (s).
  double VideoFrameTime(int frame) const;
  std::string VideoFramePath(int frame) const;  // requires video->frames
  std::string DetectionPath(int frame) const;   // requires detections
  // Structural validity of the in-memory form (what the reader enforces, without touching the
  // file system). On failure returns false and names the key.
  bool Check(std::string* problem = nullptr) const;
};

// Reads `folder/capture.json` (or the manifest itself if given a file), validates it and checks
// that every referenced file exists: the IMU files, body model files, camera, board, reference,
// the video file or the first and last frame files, and the detections folder (single detection
// files may be missing: that frame has no detections). A missing file is an InputError naming
// the manifest key and the resolved path.
Capture ReadCapture(const std::string& folder_or_manifest);
// Parses manifest text; `manifest_path` names it in errors, `folder` resolves paths. No file
// system checks unless `check_files`.
Capture ParseCaptureManifest(const std::string& text, const std::string& manifest_path,
                             const std::string& folder, bool check_files);
// Writes capture.ManifestPath() (pretty JSON, keys in documented order). Atomic. Throws Error if
// !capture.Check().
void WriteCaptureManifest(const Capture& capture);
std::string FormatCaptureManifest(const Capture& capture);

// The person's IMU CSV, read with the manifest's sensor names (unknown sensor = error).
ImuRecording ReadCaptureImu(const Capture& capture, int person);
// Detections of frames 0..N−1 (missing files masked, counted in *num_missing).
std::vector<FrameDetections> ReadCaptureDetections(const Capture& capture,
                                                   int* num_missing = nullptr);
CameraIntrinsics ReadCaptureCamera(const Capture& capture);  // requires camera_intrinsics
Board ReadCaptureBoard(const Capture& capture);              // requires board
// Checks the person's sensors against the body model they will be evaluated with: landmark
// names exist, vertex ids are in range, betas fit. InputError naming capture.json and the key.
void CheckCaptureBodyModel(const Capture& capture, int person, const BodyModel& model);

// Frame file patterns: exactly one integer conversion "%d", "%Nd" or "%0Nd" (N ≤ 20), "%%" for
// a literal percent sign, nothing else.
bool CheckFramePattern(const std::string& pattern, std::string* problem = nullptr);
std::string FormatFramePattern(const std::string& pattern, int index);

}  // namespace vipcap
