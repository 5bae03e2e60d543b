// Shared helpers for the test suite: temporary folders, the real-data folder, seeded RNG.
#pragma once

#include <gtest/gtest.h>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstdint>
#include <random>
#include <string>
#include <vector>

#include "core/error.h"

namespace vipcap::testing {

// A fresh, empty folder under the system temp dir, removed when the object dies.
class TempDir {
 public:
  TempDir();
  ~TempDir();
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;
  const std::string& path() const { return path_; }
  std::string File(const std::string& name) const { return path_ + "/" + name; }

 private:
  std::string path_;
};

// The folder with real data (../shared/data), from $VIPCAP_SHARED_DATA or the configure-time
// default; empty if it does not exist.
std::string SharedDataDir();
// SharedDataDir()/sub if that exists, else empty. Use through VIPCAP_REQUIRE_SHARED_DATA.
std::string SharedDataPath(const std::string& sub);

// Path of the built `vipcap` binary (from $VIPCAP_BINARY, set by CTest); empty if unknown.
std::string VipcapBinary();

// Runs a shell command, returns its exit status; stdout+stderr captured into *output.
int RunCommand(const std::string& command, std::string* output);

// Debian's system Python (the python3 first on PATH may be another interpreter), and whether
// it is there with numpy (checked once): the script tests skip with a message without it.
inline constexpr const char* kSystemPython = "/usr/bin/python3";
bool HaveSystemPythonWithNumpy();

// Writes bytes to a file (for malformed-input fixtures).
void WriteFileBytes(const std::string& path, const std::string& bytes);
std::string ReadFileBytes(const std::string& path);

// The message of the InputError that f() throws, or "<no InputError thrown>".
template <typename F>
std::string InputErrorOf(F&& f) {
  try {
    f();
  } catch (const InputError& e) {
    return e.what();
  }
  return "<no InputError thrown>";
}

// The message of the Error (InputError included) that f() throws, or "<no Error thrown>".
template <typename F>
std::string ErrorOf(F&& f) {
  try {
    f();
  } catch (const Error& e) {
    return e.what();
  }
  return "<no Error thrown>";
}

// Expects every part to occur in the message (an error must name file, key, line, ...).
inline void ExpectContains(const std::string& message, const std::vector<std::string>& parts) {
  for (const std::string& part : parts) {
    EXPECT_NE(message.find(part), std::string::npos) << "'" << part << "' not in: " << message;
  }
}

// Seeded random geometry: a uniform unit vector; a uniform rotation (normalised 4D Gaussian).
inline Eigen::Vector3d RandomUnitVector(std::mt19937* rng) {
  std::normal_distribution<double> normal(0.0, 1.0);
  Eigen::Vector3d v;
  do {
    v = Eigen::Vector3d(normal(*rng), normal(*rng), normal(*rng));
  } while (v.norm() < 1e-3);
  return v.normalized();
}
inline Eigen::Quaterniond RandomQuaternion(std::mt19937* rng) {
  std::normal_distribution<double> normal(0.0, 1.0);
  Eigen::Quaterniond q(normal(*rng), normal(*rng), normal(*rng), normal(*rng));
  return q.normalized();
}
inline Eigen::Matrix3d RandomRotation(std::mt19937* rng) {
  return RandomQuaternion(rng).toRotationMatrix();
}

}  // namespace vipcap::testing

// Declares `const std::string shared_data` = ../shared/data/<sub>, or skips the current test
// with a clear message when it is absent (a fresh clone has no ../shared).
#define VIPCAP_REQUIRE_SHARED_DATA(sub)                                                    \
  const std::string shared_data = ::vipcap::testing::SharedDataPath(sub);                  \
  if (shared_data.empty()) {                                                               \
    GTEST_SKIP() << "real data '" << (sub) << "' not found: set VIPCAP_SHARED_DATA to the " \
                 << "folder holding it (../shared/data)";                                  \
  }

// Declares `const std::string vipcap` = the built binary, or skips when run outside ctest.
#define VIPCAP_REQUIRE_BINARY()                                   \
  const std::string vipcap = ::vipcap::testing::VipcapBinary();   \
  if (vipcap.empty()) GTEST_SKIP() << "VIPCAP_BINARY not set (run the test through ctest)"
