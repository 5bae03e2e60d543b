// Small synthetic captures for the pipeline tests that run `vipcap run` end to end.
#pragma once

#include <cstdint>

#include "datasets/synth/synth.h"

namespace vipcap::testing {

// 320×240, cheap rendering (no supersampling, a small scene texture), no validation sensors.
inline SynthOptions CheapSmallCapture(uint64_t seed) {
  SynthOptions o;
  o.image_width = 320;
  o.image_height = 240;
  o.render_supersample = 1;
  o.scene_texture_pixels = 128;
  o.validation_sensors = false;
  o.seed = seed;
  return o;
}

// One wearer, 2 s of builtin:walk at 15 Hz, no bystanders.
inline SynthOptions SmallWalkCapture(uint64_t seed) {
  SynthOptions o = CheapSmallCapture(seed);
  o.motion = "builtin:walk";
  o.people = 1;
  o.bystanders = 0;
  o.seconds = 2.0;
  o.video_rate_hz = 15.0;
  return o;
}

}  // namespace vipcap::testing
