#include "test_util.h"

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <stdexcept>

namespace fs = std::filesystem;

namespace vipcap::testing {

TempDir::TempDir() {
  std::string pattern = (fs::temp_directory_path() / "vipcap_test_XXXXXX").string();
  if (mkdtemp(pattern.data()) == nullptr) throw std::runtime_error("mkdtemp failed");
  path_ = pattern;
}

TempDir::~TempDir() {
  std::error_code ec;
  fs::remove_all(path_, ec);
}

std::string SharedDataDir() {
  const char* env = std::getenv("VIPCAP_SHARED_DATA");
  std::string dir = (env && *env) ? env : VIPCAP_SHARED_DATA_DEFAULT;
  std::error_code ec;
  return fs::is_directory(dir, ec) ? dir : std::string();
}

std::string SharedDataPath(const std::string& sub) {
  std::string dir = SharedDataDir();
  if (dir.empty()) return dir;
  std::error_code ec;
  fs::path p = fs::path(dir) / sub;
  return fs::exists(p, ec) ? p.string() : std::string();
}

std::string VipcapBinary() {
  const char* env = std::getenv("VIPCAP_BINARY");
  return (env && *env) ? env : std::string();
}

bool HaveSystemPythonWithNumpy() {
  static const bool have = [] {
    std::string out;
    return std::filesystem::exists(kSystemPython) &&
           RunCommand(std::string(kSystemPython) + " -c 'import numpy'", &out) == 0;
  }();
  return have;
}

int RunCommand(const std::string& command, std::string* output) {
  std::string cmd = command + " 2>&1";
  FILE* pipe = popen(cmd.c_str(), "r");
  if (!pipe) return -1;
  std::string out;
  char buf[4096];
  size_t n;
  while ((n = fread(buf, 1, sizeof(buf), pipe)) > 0) out.append(buf, n);
  int status = pclose(pipe);
  if (output) *output = out;
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

void WriteFileBytes(const std::string& path, const std::string& bytes) {
  std::ofstream f(path, std::ios::binary);
  f.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
}

std::string ReadFileBytes(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

}  // namespace vipcap::testing
