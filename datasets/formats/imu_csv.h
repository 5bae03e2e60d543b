// The canonical IMU CSV (docs/capture-format.md, "IMU CSV") for the in-memory form of
// inertial/imu_data.h (frames, units and masking are documented there).
#pragma once

#include "inertial/imu_data.h"

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <string>
#include <vector>

namespace vipcap {

// Reads the canonical IMU CSV:
//   time_s,sensor,qw,qx,qy,qz,ax,ay,az[,gx,gy,gz][,mx,my,mz]
// Header required (exactly one of the four column sets above); lines starting with '#' and
// blank lines are skipped; fields may be padded with spaces; numbers are parsed
// locale-independently. Rows of different sensors may interleave in any way.
//
// If `expected_sensors` is non-empty, the result lists exactly those sensors in that order, a
// row naming another sensor is an error (listing the expected names), and a listed sensor
// without any row is an error. Otherwise sensors appear in order of first appearance.
//
// InputError "PATH: line N: ..." for: missing/unknown header, wrong column count (e.g. a
// truncated last line), non-numeric text in a numeric field, an empty sensor name, an unknown
// sensor, a non-finite or empty time, time not strictly increasing per sensor (equal = a
// duplicate), and a finite quaternion whose norm is not 1 within 1e-2 (a scale or format
// error). Masked (valid = false, counted, not an error): NaN/inf/empty quaternion or
// acceleration fields and an all-zero quaternion; NaN/inf/empty gyro or magnetometer fields
// are stored as NaN without masking. Finite quaternions are normalised.
ImuRecording ReadImuCsv(const std::string& path,
                        const std::vector<std::string>& expected_sensors = {});
// Same, from text in memory; `path` names it in errors.
ImuRecording ParseImuCsv(const std::string& text, const std::string& path,
                         const std::vector<std::string>& expected_sensors = {});

// Writes recording.Check()-valid data (throws Error otherwise): the gyro/mag columns are written
// when every sensor has them (all or none must, else Error). Rows are sorted by time, ties in
// sensor order; numbers in shortest round-trip form, so ReadImuCsv returns exactly the same
// values. Masked samples are written with "nan" data fields (their values are not kept).
// Atomic.
void WriteImuCsv(const std::string& path, const ImuRecording& recording);
std::string FormatImuCsv(const ImuRecording& recording);

}  // namespace vipcap
