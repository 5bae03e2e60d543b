// `vipcap demo` (what `make demo` runs): a two-person synthetic capture with bystanders from a
// built-in motion, the whole pipeline on it (AprilTag camera, SIP, association, fusion), and a
// table of SOP, SIP and the fusion against the reference (docs/pipeline.md, "Demo").
#pragma once

#include <string>

#include "datasets/eval/evaluation.h"

namespace vipcap {

struct DemoOptions {
  std::string out = "out/demo";      // folder: capture/, work/, sop/, demo_report.json
  std::string motion = "builtin:walk";
  std::string profile = "realistic";  // synth noise profile (clean, realistic, harsh, foreign)
  double seconds = 6.0;              // capture length (s)
  int people = 2;                    // IMU wearers
  int bystanders = 2;
  int image_width = 640, image_height = 480;  // px
  uint64_t seed = 1;
  std::string camera = "apriltag";   // run's camera source (apriltag, colmap, reference)
  std::string prior = "default";     // pose prior of SIP and the fusion (file or "default")
  double video_rate_hz = 30.0;       // Hz
  std::string config;                // run configuration JSON (vipcap run --config), "" = defaults;
                                     // camera source, camera link and priors are the demo's own
  bool quiet = false;
  // Also the fusion calibrated from the reference motion (work_reference/): an upper bound, not
  // an estimate, in its own row ("fusion-refcal").
  bool reference_row = false;
  bool Check(std::string* problem = nullptr) const;
};

struct DemoRow {
  std::string name;  // "SOP", "SIP", "video", "fusion" (and "fusion-refcal": an upper bound)
  PoseMetrics metrics;
  CameraTrajectoryMetrics camera;  // the camera the row's result carries
};

struct DemoReport {
  std::vector<DemoRow> rows;
  std::string capture_folder, work_folder;
  double total_s = 0.0;
  std::string FormatTable() const;
};

DemoReport RunDemo(const DemoOptions& options);

// `vipcap bench fusion-accuracy`: the demo's comparison on captures of real mocap (CMU BVH),
// one per motion, each with a pose prior fitted on the *other* motions (leave-one-out), then the
// mean over motions. With `captured` given, the captures are of those motions instead (any synth
// motion spec, e.g. builtin:crouch) and the prior is fitted on all of `motions` (none of which is
// captured). base: everything but motion / prior / out (out = work folder root).
struct FusionAccuracyResult {
  std::vector<std::string> motions;
  std::vector<DemoReport> reports;  // per motion
  DemoReport mean;                  // rows averaged over motions (camera metrics too)
  std::string FormatTable() const;
};
FusionAccuracyResult RunFusionAccuracy(const std::vector<std::string>& motions,
                                       const DemoOptions& base,
                                       const std::vector<std::string>& captured = {});

// The foreign profile's default motions: builtin:crouch, builtin:squat, builtin:kneel,
// builtin:arms_overhead (postures a walking prior has not seen).
std::vector<std::string> ForeignBenchMotions();

}  // namespace vipcap
