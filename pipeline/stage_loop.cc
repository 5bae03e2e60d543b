#include "pipeline/stage_loop.h"

#include <algorithm>
#include <cstdio>
#include <filesystem>

#include "core/error.h"
#include "core/file_util.h"
#include "core/progress.h"

namespace vipcap {

namespace fs = std::filesystem;

Fingerprint::Fingerprint(const std::string& build_id) { Add(build_id); }

void Fingerprint::Add(const std::string& text) {
  for (unsigned char c : text) hash_ = (hash_ ^ c) * 1099511628211ULL;
  hash_ = (hash_ ^ 0xff) * 1099511628211ULL;  // separator
}

void Fingerprint::AddFile(const std::string& path) {
  Add(path);
  std::error_code ec;
  if (!fs::exists(path, ec)) {
    Add("<missing>");
    return;
  }
  if (fs::is_directory(path, ec)) {
    std::vector<std::string> names;
    for (const auto& e : fs::directory_iterator(path)) names.push_back(e.path().string());
    std::sort(names.begin(), names.end());
    for (const auto& n : names) AddFile(n);
    return;
  }
  const std::vector<uint8_t> bytes = ReadFileBytes(path);
  Add(std::string(bytes.begin(), bytes.end()));
}

std::string Fingerprint::Hex() const {
  char buf[17];
  std::snprintf(buf, sizeof(buf), "%016llx", static_cast<unsigned long long>(hash_));
  return buf;
}

nlohmann::json ReadJsonObjectOrEmpty(const std::string& path) {
  std::error_code ec;
  if (!fs::exists(path, ec)) return nlohmann::json::object();
  try {
    nlohmann::json j = nlohmann::json::parse(ReadFileText(path));
    return j.is_object() ? j : nlohmann::json::object();
  } catch (const std::exception&) {
    return nlohmann::json::object();
  }
}

StageLoop::StageLoop(std::string stages_path, std::string build_id, bool force, bool quiet)
    : stages_path_(std::move(stages_path)), build_id_(std::move(build_id)), quiet_(quiet) {
  previous_ = force ? nlohmann::json::object() : ReadJsonObjectOrEmpty(stages_path_);
}

bool StageLoop::Reusable(const std::string& name, const std::string& fp,
                         const std::vector<std::string>& outputs) const {
  if (!previous_.contains(name) || previous_[name] != fp) return false;
  std::error_code ec;
  for (const std::string& o : outputs) {
    if (!fs::exists(o, ec)) return false;
  }
  return true;
}

void StageLoop::Run(const Stage& stage) {
  if (stage.active && !stage.active()) return;
  const auto start = std::chrono::steady_clock::now();
  if (stage.check) stage.check();
  std::string fp;
  if (stage.inputs) {
    Fingerprint f(build_id_);
    stage.inputs(&f);
    fp = f.Hex();
  }
  const bool reused = stage.inputs && stage.reload && Reusable(stage.name, fp, stage.outputs);
  VIPCAP_CHECK(reused || stage.compute, "stage ", stage.name, " has no compute");
  const std::string brief = reused ? stage.reload() : stage.compute();
  if (stage.then) stage.then();
  // Merged into the last run's stages.json: stages this run skipped keep their entries.
  current_[stage.name] = fp;
  nlohmann::json merged = previous_;
  for (auto it = current_.begin(); it != current_.end(); ++it) merged[it.key()] = it.value();
  WriteTextAtomically(stages_path_, merged.dump(2) + "\n");
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  records_.push_back({stage.name, reused, seconds, brief});
  Progress::Message("run", StrCat(stage.name, reused ? ": unchanged, reused (" : ": done (", seconds,
                                  " s) ", brief),
                    quiet_);
}

std::string StageLoop::FingerprintOf(const std::string& name) const {
  return current_.contains(name) ? current_[name].get<std::string>() : std::string();
}

nlohmann::json StageLoop::ReportJson() const {
  nlohmann::json j = nlohmann::json::object();
  for (const StageRecord& r : records_) {
    j[r.name] = {{"reused", r.reused}, {"seconds", r.seconds}, {"brief", r.brief}};
  }
  return j;
}

}  // namespace vipcap
