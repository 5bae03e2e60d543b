#include "inertial/heading_drift.h"

#include "core/error.h"

namespace vipcap {

int HeadingDrift::NumKnots(int num_frames, int knot_spacing_frames) {
  VIPCAP_CHECK(knot_spacing_frames >= 1, "knot_spacing_frames must be >= 1, got ",
               knot_spacing_frames);
  VIPCAP_CHECK(num_frames >= 0, "num_frames must be >= 0, got ", num_frames);
  if (num_frames == 0) return 0;
  return (num_frames - 1 + knot_spacing_frames - 1) / knot_spacing_frames + 1;
}

HeadingDrift HeadingDrift::Zero(int num_sensors, int num_frames, int knot_spacing_frames) {
  VIPCAP_CHECK(num_sensors >= 0, "num_sensors must be >= 0, got ", num_sensors);
  HeadingDrift d;
  d.num_frames = num_frames;
  d.knot_spacing_frames = knot_spacing_frames;
  d.knots.assign(num_sensors, std::vector<double>(NumKnots(num_frames, knot_spacing_frames), 0.0));
  return d;
}

int HeadingDrift::Row(int sensor) const {
  VIPCAP_CHECK(sensor >= 0 && (num_sensors() == 1 || sensor < num_sensors()), "sensor ", sensor,
               " of ", num_sensors());
  return num_sensors() == 1 ? 0 : sensor;
}

double HeadingDrift::At(int sensor, int frame) const {
  VIPCAP_CHECK(frame >= 0 && frame < num_frames, "frame ", frame, " of ", num_frames);
  const std::vector<double>& k = knots[Row(sensor)];
  if (k.empty()) return 0.0;
  const int i = frame / knot_spacing_frames;
  const int rem = frame % knot_spacing_frames;
  if (rem == 0) return k[i];
  const double w = static_cast<double>(rem) / knot_spacing_frames;
  return (1.0 - w) * k[i] + w * k[i + 1];
}

bool HeadingDrift::Check(std::string* problem) const {
  auto fail = [&](const std::string& what) {
    if (problem != nullptr) *problem = what;
    return false;
  };
  if (knot_spacing_frames < 1) return fail(StrCat("knot_spacing_frames ", knot_spacing_frames, " < 1"));
  if (num_frames < 0) return fail(StrCat("num_frames ", num_frames, " < 0"));
  const size_t K = static_cast<size_t>(num_knots());
  for (size_t s = 0; s < knots.size(); ++s) {
    if (knots[s].size() != K && !knots[s].empty()) {
      return fail(StrCat("sensor ", s, ": ", knots[s].size(), " knots, ", K, " expected"));
    }
    for (size_t k = 0; k < knots[s].size(); ++k) {
      if (!std::isfinite(knots[s][k])) return fail(StrCat("sensor ", s, " knot ", k, " not finite"));
    }
  }
  return true;
}

HeadingRef MakeHeadingRef(HeadingDrift* drift, int sensor, int frame) {
  VIPCAP_CHECK(drift != nullptr, "MakeHeadingRef: null drift");
  VIPCAP_CHECK(frame >= 0 && frame < drift->num_frames, "frame ", frame, " of ", drift->num_frames);
  std::vector<double>& k = drift->knots[drift->Row(sensor)];
  VIPCAP_CHECK(!k.empty(), "MakeHeadingRef: sensor ", sensor, "'s drift is not estimated");
  VIPCAP_CHECK(static_cast<int>(k.size()) == drift->num_knots(), "sensor ", sensor, " has ",
               k.size(), " knots, ", drift->num_knots(), " expected");
  const int i = frame / drift->knot_spacing_frames;
  const int rem = frame % drift->knot_spacing_frames;
  HeadingRef ref;
  ref.knot0 = &k[i];
  if (rem != 0) {
    ref.knot1 = &k[i + 1];
    ref.weight1 = static_cast<double>(rem) / drift->knot_spacing_frames;
  }
  return ref;
}

}  // namespace vipcap
