// Bit-identity of the whole chain: a small demo (synthesis → camera → headings → SIP →
// association → fusion → the demo's table) compared array by array with the digests recorded in
// tests/golden/demo_small.json. A refactoring must leave every digest unchanged; a change that is
// meant to change results re-records them on purpose:
//   VIPCAP_UPDATE_GOLDEN=1 build/tests/vipcap_pipeline_tests --gtest_filter='Golden*'
// and the commit says why the results changed (docs/pipeline.md, "Bit-identity").
#include <gtest/gtest.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <nlohmann/json.hpp>

#include "core/file_util.h"
#include "core/npy.h"
#include "pipeline/demo.h"
#include "pipeline/stage_loop.h"  // Fingerprint: FNV-1a
#include "test_util.h"

namespace vipcap {
namespace {

namespace fs = std::filesystem;

// vipcap_residual_stats without its timing columns (names ending in "_s": wall-clock seconds).
std::vector<uint8_t> WithoutTimings(const NpzFile& npz) {
  const NpyArray& stats = npz.At("vipcap_residual_stats");
  const std::vector<std::string> names = npz.At("vipcap_residual_names").ToStrings();
  std::vector<double> v = stats.ToDouble();
  const size_t cols = names.size();
  for (size_t c = 0; c < cols; ++c) {
    const std::string& n = names[c];
    if (n.size() < 2 || n.compare(n.size() - 2, 2, "_s") != 0) continue;
    for (size_t at = c; at < v.size(); at += cols) v[at] = 0.0;
  }
  const uint8_t* bytes = reinterpret_cast<const uint8_t*>(v.data());
  return std::vector<uint8_t>(bytes, bytes + v.size() * sizeof(double));
}

// Every array of every .npz under `root` ("work/result.npz[poses]" → digest of shape, dtype
// and bytes; timings left out), plus the demo table's numbers printed exactly.
nlohmann::json Digests(const std::string& root, const DemoReport& report) {
  nlohmann::json arrays = nlohmann::json::object();
  for (const auto& e : fs::recursive_directory_iterator(root)) {
    if (e.path().extension() != ".npz") continue;
    const std::string rel = fs::relative(e.path(), root).generic_string();
    const NpzFile npz = ReadNpz(e.path().string());
    for (const auto& [key, a] : npz.arrays()) {
      std::vector<uint8_t> bytes = key == "vipcap_residual_stats" ? WithoutTimings(npz) : a.data;
      const std::string head = a.Descr() + a.ShapeString();
      bytes.insert(bytes.end(), head.begin(), head.end());
      Fingerprint digest("");
      digest.Add(std::string(bytes.begin(), bytes.end()));
      arrays[rel + "[" + key + "]"] = digest.Hex();
    }
  }
  nlohmann::json table = nlohmann::json::object();
  for (const DemoRow& row : report.rows) {
    char buf[64];
    std::snprintf(buf, sizeof(buf), "%.17g %.17g", row.metrics.mpjpe_mm, row.metrics.pa_mpjpe_mm);
    table[row.name] = buf;
  }
  return {{"arrays", arrays}, {"table", table}};
}

TEST(Golden, SmallDemoIsBitIdenticalToTheRecordedDigests) {
  const std::string golden = std::string(VIPCAP_SOURCE_DIR) + "/tests/golden/demo_small.json";
  testing::TempDir dir;
  DemoOptions o;
  o.out = dir.File("demo");
  o.seconds = 3.0;
  o.bystanders = 1;
  o.image_width = 320;
  o.image_height = 240;
  o.seed = 7;
  o.quiet = true;
  const DemoReport report = RunDemo(o);
  const nlohmann::json now = Digests(o.out, report);
  if (const char* update = std::getenv("VIPCAP_UPDATE_GOLDEN"); update && std::string(update) == "1") {
    nlohmann::json doc = now;
    doc["how"] = "tests/pipeline/golden_test.cc: RunDemo, 3 s, 320x240, 1 bystander, seed 7";
    WriteTextAtomically(golden, doc.dump(2) + "\n");
    GTEST_SKIP() << "recorded " << golden;
  }
  ASSERT_TRUE(fs::exists(golden)) << golden << " is missing: record it with VIPCAP_UPDATE_GOLDEN=1";
  const nlohmann::json recorded = nlohmann::json::parse(ReadFileText(golden));
  int changed = 0;
  for (const auto& [name, digest] : recorded["arrays"].items()) {
    if (!now["arrays"].contains(name)) {
      ADD_FAILURE() << name << ": no longer written";
      ++changed;
    } else if (now["arrays"][name] != digest) {
      ADD_FAILURE() << name << ": changed";
      ++changed;
    }
  }
  for (const auto& [name, digest] : now["arrays"].items()) {
    EXPECT_TRUE(recorded["arrays"].contains(name)) << name << ": new, not in " << golden;
  }
  EXPECT_EQ(now["table"], recorded["table"]) << "the demo table changed";
  EXPECT_GT(recorded["arrays"].size(), 20u);  // the capture, SIP, the fusion and the reference rows
  EXPECT_EQ(changed, 0) << "re-record with VIPCAP_UPDATE_GOLDEN=1 only if the change is meant";
}

}  // namespace
}  // namespace vipcap
