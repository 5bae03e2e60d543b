// The stage loop of `vipcap run`: reuse only when the fingerprint matches and the outputs exist,
// recompute otherwise, bookkeeping in stages.json the same way for every stage.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "core/file_util.h"
#include "pipeline/stage_loop.h"
#include "test_util.h"

namespace vipcap {
namespace {

namespace fs = std::filesystem;

// A stage whose output is one file holding `value`; counts its computes and reloads.
struct CountingStage {
  CountingStage(const std::string& dir, const std::string& name) : output(dir + "/" + name + ".txt") {
    stage.name = name;
    stage.inputs = [this](Fingerprint* fp) { fp->Add(value); };
    stage.outputs = {output};
    stage.compute = [this] {
      ++computes;
      WriteTextAtomically(output, value);
      return "computed " + value;
    };
    stage.reload = [this] {
      ++reloads;
      return "reloaded " + ReadFileText(output);
    };
  }
  std::string output;
  std::string value = "a";
  int computes = 0, reloads = 0;
  Stage stage;
};

nlohmann::json ReadStages(const std::string& path) { return nlohmann::json::parse(ReadFileText(path)); }

TEST(StageLoop, ReusesOnlyWhatIsUnchangedAndPresent) {
  testing::TempDir dir;
  const std::string stages = dir.File("stages.json");
  CountingStage s(dir.path(), "one");
  StageLoop(stages, "build", false, true).Run(s.stage);
  EXPECT_EQ(s.computes, 1);
  StageLoop second(stages, "build", false, true);
  second.Run(s.stage);
  EXPECT_EQ(s.computes, 1);
  EXPECT_EQ(s.reloads, 1);
  ASSERT_EQ(second.records().size(), 1u);
  EXPECT_TRUE(second.records()[0].reused);
  EXPECT_EQ(second.records()[0].brief, "reloaded a");
  s.value = "b";  // an input changed
  StageLoop(stages, "build", false, true).Run(s.stage);
  EXPECT_EQ(s.computes, 2);
  fs::remove(s.output);  // an output is gone
  StageLoop(stages, "build", false, true).Run(s.stage);
  EXPECT_EQ(s.computes, 3);
  StageLoop(stages, "other build", false, true).Run(s.stage);  // another vipcap build
  EXPECT_EQ(s.computes, 4);
  StageLoop(stages, "other build", true, true).Run(s.stage);   // --force
  EXPECT_EQ(s.computes, 5);
  EXPECT_EQ(s.reloads, 1);
}

TEST(StageLoop, FingerprintsIncludeUpstreamStagesAndMergeIntoStagesJson) {
  testing::TempDir dir;
  const std::string stages = dir.File("stages.json");
  CountingStage up(dir.path(), "up"), down(dir.path(), "down");
  StageLoop* current = nullptr;
  down.stage.inputs = [&](Fingerprint* fp) { fp->Add(current->FingerprintOf("up")); };
  {
    StageLoop loop(stages, "build", false, true);
    current = &loop;
    loop.Run(up.stage);
    loop.Run(down.stage);
    EXPECT_FALSE(loop.FingerprintOf("up").empty());
    EXPECT_EQ(loop.FingerprintOf("never ran"), "");
  }
  up.value = "changed";
  {
    StageLoop loop(stages, "build", false, true);
    current = &loop;
    loop.Run(up.stage);
    loop.Run(down.stage);  // its own value is unchanged, its upstream's fingerprint is not
  }
  EXPECT_EQ(up.computes, 2);
  EXPECT_EQ(down.computes, 2);
  // A run of only the upstream stage keeps the downstream stage's entry.
  const nlohmann::json before = ReadStages(stages);
  {
    StageLoop loop(stages, "build", false, true);
    current = &loop;
    loop.Run(up.stage);
  }
  const nlohmann::json after = ReadStages(stages);
  EXPECT_EQ(after["down"], before["down"]);
  EXPECT_EQ(after["up"], before["up"]);
}

TEST(StageLoop, InactiveStagesDoNothingAndUnfingerprintedStagesAlwaysRun) {
  testing::TempDir dir;
  const std::string stages = dir.File("stages.json");
  CountingStage off(dir.path(), "off");
  off.stage.active = [] { return false; };
  CountingStage always(dir.path(), "always");
  always.stage.inputs = nullptr;
  int then_calls = 0;
  always.stage.then = [&] { ++then_calls; };
  for (int run = 0; run < 2; ++run) {
    StageLoop loop(stages, "build", false, true);
    loop.Run(off.stage);
    loop.Run(always.stage);
    ASSERT_EQ(loop.records().size(), 1u);
    EXPECT_FALSE(loop.records()[0].reused);
    EXPECT_TRUE(loop.ReportJson().contains("always"));
    EXPECT_FALSE(loop.ReportJson().contains("off"));
  }
  EXPECT_EQ(off.computes + off.reloads, 0);
  EXPECT_EQ(always.computes, 2);
  EXPECT_EQ(then_calls, 2);
  const nlohmann::json j = ReadStages(stages);
  EXPECT_FALSE(j.contains("off"));
  EXPECT_EQ(j["always"], "");
}

TEST(StageLoop, AFailedCheckComputesNothingAndRecordsNothing) {
  testing::TempDir dir;
  const std::string stages = dir.File("stages.json");
  CountingStage s(dir.path(), "checked");
  s.stage.check = [] { throw InputError("capture.json", "not this way"); };
  StageLoop loop(stages, "build", false, true);
  EXPECT_THROW(loop.Run(s.stage), InputError);
  EXPECT_EQ(s.computes, 0);
  EXPECT_TRUE(loop.records().empty());
  EXPECT_FALSE(fs::exists(stages));
}

TEST(Fingerprint, HashesFileContentInFolders) {
  testing::TempDir dir;
  fs::create_directories(dir.File("a"));
  WriteTextAtomically(dir.File("a/2.json"), "two");
  WriteTextAtomically(dir.File("a/1.json"), "one");
  auto folder = [&] {
    Fingerprint fp("build");
    fp.AddFile(dir.File("a"));
    return fp.Hex();
  };
  const std::string a0 = folder();
  EXPECT_EQ(a0, folder());
  WriteTextAtomically(dir.File("a/2.json"), "TWO");  // same names and sizes, other content
  EXPECT_NE(a0, folder());
  Fingerprint missing("build");
  missing.AddFile(dir.File("none"));
  Fingerprint empty_file("build");
  WriteTextAtomically(dir.File("none_but_empty"), "");
  empty_file.AddFile(dir.File("none_but_empty"));
  EXPECT_NE(missing.Hex(), empty_file.Hex());
  Fingerprint x("build"), y("build");
  x.Add("ab");
  x.Add("c");
  y.Add("a");
  y.Add("bc");
  EXPECT_NE(x.Hex(), y.Hex());  // the separator keeps fields apart
}

}  // namespace
}  // namespace vipcap
