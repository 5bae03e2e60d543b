// IMU recordings in memory: what every IMU reader (inertial/, datasets/formats/imu_csv.h) produces and
// the inertial stage consumes.
//
// Frames and units (docs/capture-format.md, "Frames"):
//  * F^S, the sensor's own frame (its case axes); F^I, the sensor's inertial frame as the
//    sensor reports it: z_I up (gravity is −9.81 m/s² · z_I), x_I the sensor's own heading
//    reference (magnetic north, or arbitrary), possibly different for every sensor.
//  * inertial_from_sensor(t) maps vectors in F^S to F^I: v_in_inertial = q · v_in_sensor.
//  * acc_in_sensor: the accelerometer's specific force f = a − g in F^S (m/s²), gravity
//    included, exactly what an IMU measures: a sensor at rest reads
//    inertial_from_sensor⁻¹ · (0, 0, +9.81).
//  * gyro_in_sensor: angular velocity of F^S relative to an inertial frame, in F^S (rad/s).
//  * mag_in_sensor: magnetic field in F^S, in the unit the device uses (not normalised here).
//  * time_s: seconds on the IMU clock (the clock capture.json's video_time_offset_s refers to).
//
// The relation to the world F^G (y up, SMPL's frame) is global_from_inertial per sensor,
// estimated by calibration: R_global_bone(t) = global_from_inertial · inertial_from_sensor(t) ·
// sensor_from_bone.
//
// Masking (tier 3 of core/error.h): `valid` covers what the solvers use, the orientation and
// the specific force. A sample whose quaternion or acceleration has a non-finite or empty
// field, or whose quaternion is all zeros (a dropout as some loggers write it), is kept with
// valid = false and counted; its finite fields are kept as read, the others (and an all-zero
// quaternion) are NaN. A non-finite gyro or magnetometer field is stored as NaN without masking
// the sample. Structural problems are InputErrors naming the file and line: see ReadImuCsv.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <string>
#include <vector>

namespace vipcap {

// One sensor's samples; every per-sample vector has num_samples() entries.
struct ImuSensorData {
  std::string name;                                      // as in capture.json and the CSV
  std::vector<double> time_s;                            // IMU clock (s), strictly increasing
  std::vector<Eigen::Quaterniond> inertial_from_sensor;  // unit quaternions, F^S → F^I
  std::vector<Eigen::Vector3d> acc_in_sensor;            // specific force in F^S (m/s²)
  bool has_gyro = false;                                 // gyro_in_sensor filled?
  std::vector<Eigen::Vector3d> gyro_in_sensor;           // rad/s in F^S (empty if !has_gyro)
  bool has_mag = false;                                  // mag_in_sensor filled?
  std::vector<Eigen::Vector3d> mag_in_sensor;            // device units in F^S (empty if !has_mag)
  std::vector<bool> valid;                               // false: masked sample (dropout/NaN)

  int num_samples() const { return static_cast<int>(time_s.size()); }
  int num_invalid() const;
  // Appends one sample (gyro/mag ignored unless has_gyro/has_mag).
  void Append(double t, const Eigen::Quaterniond& q, const Eigen::Vector3d& acc,
              const Eigen::Vector3d& gyro = Eigen::Vector3d::Zero(),
              const Eigen::Vector3d& mag = Eigen::Vector3d::Zero(), bool is_valid = true);
  // Sizes consistent, times finite and strictly increasing, valid samples finite with unit
  // quaternions (|1 − |q|| ≤ 1e-6). On failure returns false and says what and where.
  bool Check(std::string* problem = nullptr) const;
};

// All sensors of one IMU file (one person).
struct ImuRecording {
  std::string source;                  // the file it was read from ("" if built in memory)
  std::vector<ImuSensorData> sensors;  // manifest order when read with expected names

  int num_sensors() const { return static_cast<int>(sensors.size()); }
  // nullptr if there is no sensor of that name.
  const ImuSensorData* Find(const std::string& name) const;
  int num_invalid() const;  // masked samples over all sensors
  bool Check(std::string* problem = nullptr) const;
  // One line: "6 sensors, 3600 samples each (60.0 Hz), 12 masked (imu_head: 12)".
  std::string Summary() const;
};

}  // namespace vipcap
