// A small one-wearer synthetic capture for the pipeline tests that run `vipcap run` end to end:
// 2 s of builtin:walk, no bystanders, 320×240 at 15 Hz, cheap rendering, no validation sensors.
#pragma once

#include "datasets/synth.h"

namespace vipcap::testing {

inline SynthOptions SmallWalkCapture(unsigned seed) {
  SynthOptions o;
  o.motion = "builtin:walk";
  o.people = 1;
  o.bystanders = 0;
  o.seconds = 2.0;
  o.video_rate_hz = 15.0;
  o.image_width = 320;
  o.image_height = 240;
  o.render_supersample = 1;
  o.scene_texture_pixels = 128;
  o.validation_sensors = false;
  o.seed = seed;
  return o;
}

}  // namespace vipcap::testing
