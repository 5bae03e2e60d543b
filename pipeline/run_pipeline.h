// `vipcap run`: a capture folder → camera → SIP per wearer → association → fusion → result,
// every stage's output kept in the work folder (docs/pipeline.md).
//
//   OUT/
//   ├─ config.json                 the effective configuration (every option, defaults filled)
//   ├─ stages.json                 per stage: the fingerprint of its inputs and options
//   ├─ camera/camera_trajectory.json  (+ camera/colmap/ for COLMAP)
//   ├─ sip/<person>.npz            SIP result per wearer (the fusion's start)
//   ├─ association.json
//   ├─ result.npz                  the fusion result (3DPW keys + vipcap_ extras)
//   ├─ report.json                 per stage: summaries, residual statistics, timings
//   └─ overlay/ (--overlay)        overlay.avi (fitted bodies over the frames), residuals.png
//
// Resuming: a stage's fingerprint hashes the vipcap build (version + git commit at configure
// time: pipeline/build_id.h.in), its section of the configuration, the contents of the input
// files it reads, and the fingerprints of the stages it depends on. A re-run skips every
// stage whose fingerprint matches stages.json and whose outputs exist, and recomputes from the
// first changed one (--force recomputes everything). Outputs are written atomically.
#pragma once

#include <string>
#include <vector>

#include "pipeline/run_config.h"

namespace vipcap {

struct RunOptions {
  std::string out;       // work folder (created)
  bool force = false;    // recompute every stage
  bool overlay = false;  // also write overlay/overlay.avi (bodies over the frames) and
                         // overlay/residuals.png (per-frame 2D residuals), datasets/synth/overlay.h
  bool quiet = false;
};

struct RunStageReport {
  std::string name;      // camera, sip:<person>, associate, fusion
  bool reused = false;   // fingerprint matched: outputs loaded
  double seconds = 0.0;
  std::string brief;
};

struct RunReport {
  std::vector<RunStageReport> stages;
  std::string result_path, report_path;
  double total_s = 0.0;
};

// WORK/sip/<person>.npz (characters other than letters, digits, '-' and '_' become '_').
std::string RunSipResultPath(const std::string& work_folder, const std::string& person);

// Runs (or resumes) the pipeline. InputError for bad input (named), Error for failed stages.
RunReport RunPipeline(const std::string& capture_folder, const RunConfig& config,
                      const RunOptions& options);

}  // namespace vipcap
