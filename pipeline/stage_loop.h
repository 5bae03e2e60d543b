// The stage loop of `vipcap run` (docs/pipeline.md, "Stages"): every stage is a small unit that
// declares what it depends on (its fingerprint), what it writes (the outputs whose presence lets a
// re-run reuse them) and how it is computed or reloaded; one loop runs them all and handles
// resume, progress, stages.json and the report's stage list the same way for each.
#pragma once

#include <chrono>
#include <cstdint>
#include <functional>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

namespace vipcap {

// FNV-1a over everything a stage's outputs depend on. Every fingerprint starts with the build
// (`build_id`, VIPCAP_BUILD_ID in the pipeline): another vipcap build recomputes every stage.
class Fingerprint {
 public:
  explicit Fingerprint(const std::string& build_id);
  void Add(const std::string& text);
  // A file's path and content; a folder's files in name order; a missing one as "<missing>".
  void AddFile(const std::string& path);
  std::string Hex() const;

 private:
  uint64_t hash_ = 1469598103934665603ULL;
};

// The JSON object in `path`, or {} when it is missing, damaged or not an object (a damaged
// stages.json or report.json only means recomputing).
nlohmann::json ReadJsonObjectOrEmpty(const std::string& path);

// One stage. Unset `inputs` means "not fingerprinted": computed every time it is active.
struct Stage {
  std::string name;                                // stages.json key, progress and report name
  std::function<bool()> active;                    // unset: always active
  std::function<void()> check;                     // preconditions (throw), before anything else
  std::function<void(Fingerprint*)> inputs;        // options, files and upstream fingerprints
  std::vector<std::string> outputs;                // the files a reuse needs
  std::function<std::string()> compute;            // computes and writes outputs; returns brief
  std::function<std::string()> reload;             // reads the outputs back; returns brief
  std::function<void()> then;                      // after compute or reload (derived state)
};

struct StageRecord {
  std::string name;
  bool reused = false;  // fingerprint matched and the outputs exist: reloaded
  double seconds = 0.0;
  std::string brief;
};

// The work folder's bookkeeping: stages.json (the fingerprints of the last run, merged and
// written atomically after every stage), the report's "stages" and the progress lines.
class StageLoop {
 public:
  // `stages_path`: WORK/stages.json; `force`: ignore it (recompute every stage).
  StageLoop(std::string stages_path, std::string build_id, bool force, bool quiet);

  // Runs one stage: active? → check → fingerprint → reuse or compute → then → bookkeeping.
  void Run(const Stage& stage);
  // The fingerprint a stage had in this run ("" if it did not run or is not fingerprinted).
  std::string FingerprintOf(const std::string& name) const;

  const std::vector<StageRecord>& records() const { return records_; }
  // {"<name>": {"reused", "seconds", "brief"}} for report.json.
  nlohmann::json ReportJson() const;
  // The fingerprints read from stages.json at the start (empty with force).
  const nlohmann::json& previous() const { return previous_; }

 private:
  bool Reusable(const std::string& name, const std::string& fp,
                const std::vector<std::string>& outputs) const;

  std::string stages_path_, build_id_;
  bool quiet_;
  nlohmann::json previous_, current_ = nlohmann::json::object();
  std::vector<StageRecord> records_;
};

}  // namespace vipcap
