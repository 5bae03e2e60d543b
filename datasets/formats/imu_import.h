// IMU recordings in any supported format (docs/imu-formats.md) read into ImuRecording, and the
// sensor map that turns a recording's sensor ids into a capture's sensors (MAP.json,
// docs/capture-format.md, "Building a capture: vipcap capture init"). Shared by `vipcap imu
// import/info` and `vipcap capture init`.
#pragma once

#include <string>
#include <vector>

#include "datasets/formats/capture.h"
#include "inertial/dip_imu.h"
#include "inertial/imu_data.h"

namespace vipcap {

// The formats ReadImuRecording reads, in the order help texts list them:
// xsens-mtm, xsens-dot, dip, totalcapture, csv.
const std::vector<std::string>& ImuImportFormats();
std::string ImuImportFormatList();  // "xsens-mtm, xsens-dot, dip, totalcapture, csv"

struct ImuImportOptions {
  std::string format;         // one of ImuImportFormats()
  double input_rate_hz = 0.0;  // Hz where the file has no clock; 0 = the format's default
                               // (DIP / TotalCapture 60 Hz; DOT without SampleTimeFine: none)
  DipAccConvention dip_acc = DipAccConvention::kGravityRemoved;  // what a DIP imu_acc holds
  DipGlobalFrame dip_frame = DipGlobalFrame::kYUp;               // a DIP file's up axis
};

// Reads `input` (a file, or for xsens-mtm / xsens-dot a folder of one file per sensor) in
// options.format. *files_read (if given) gets every file read: what an output must never be.
// InputError naming the input for an unknown format, a folder where one file is read, an empty
// folder; the readers' own errors name the file and line/key.
ImuRecording ReadImuRecording(const std::string& input, const ImuImportOptions& options,
                              std::vector<std::string>* files_read = nullptr);

// "csv" when `input` is a file whose first line that is neither blank nor a '#' comment is the
// canonical IMU CSV header (time_s,sensor,qw,…; datasets/formats/imu_csv.h), else "".
std::string DetectImuFormat(const std::string& input);

// Every sensor on one clock at rate_hz over the span all sensors cover (ResampleImu: slerp /
// linear, masks carried through). InputError naming rec.source if a sensor has no samples or
// the spans do not overlap.
ImuRecording ResampleImuRecording(const ImuRecording& rec, double rate_hz);

// The nominal rate of a recording: 1 / the median sample spacing of its first sensor with two
// samples, rounded to a whole number of Hz when within 0.1 % of one (a 60 Hz clock whose
// spacing reads 0.016667 s is 60 Hz). 0 if no sensor has two samples.
double NominalImuRate(const ImuRecording& rec);

// ---- Sensor maps (MAP.json) ------------------------------------------------------------------

// One entry: the sensor id as the IMU file names it, and the capture sensor it becomes (name,
// site, bone, role exactly as capture.json's persons[i].sensors[k]).
struct SensorMapEntry {
  std::string id;
  CaptureSensor sensor;
};

struct SensorMap {
  std::string path;         // the file (names it in errors)
  std::string description;  // free text, may be empty
  std::vector<SensorMapEntry> entries;  // ≥ 1, in capture order; ids and names unique
};

// Reads / parses a MAP.json (docs/capture-format.md, "Building a capture"):
//   {"format": "vipcap-sensor-map", "version": 1, "description": "...",
//    "sensors": [{"id": "00B421E6", "name": "back", "bone": "pelvis", "site": "imu_back",
//                 "role": "tracking"}, ...]}
// "name" defaults to the id, "role" to "tracking"; top-level keys starting with "x_" are
// ignored. InputError naming the file and the key ("sensors[2].bone: ...") for bad JSON, an
// unknown or missing key, a wrong type, an unknown SMPL joint, a duplicate id or name, a name
// that cannot be a CSV sensor field.
SensorMap ReadSensorMap(const std::string& path);
SensorMap ParseSensorMap(const std::string& text, const std::string& path);

// The recording's mapped sensors, in map order, renamed to the map's names. Recording sensors
// the map does not list are left out (their ids in *dropped). A map id without data in the
// recording is an InputError naming the map file, the key and the id.
ImuRecording ApplySensorMap(const SensorMap& map, const ImuRecording& rec,
                            std::vector<std::string>* dropped = nullptr);

// The canonical IMU CSV `text` (from `path`, named in errors) with only the mapped sensors'
// rows, their sensor column renamed to the map's names; the header is kept, comment and blank
// lines are dropped. Every number stays exactly as written: reading and writing again
// (WriteImuCsv) would renormalise the quaternions and change their last bits.
std::string RemapImuCsvText(const std::string& text, const std::string& path, const SensorMap& map);

}  // namespace vipcap
