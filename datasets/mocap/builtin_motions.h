// Procedural motions for the demo and for tests: smooth, periodic, physically plausible SMPL
// poses, generated without any data.
//
//   walk       straight walk along +z: planted feet (footprints, minimum-jerk swing with
//              clearance), 2-link leg IK, pelvis bob / sway / rotation, counter-rotating
//              trunk, arms swinging opposite the legs. ~0.9 m/s for an adult.
//   turn       the same gait on a circle turning left (towards +x), one revolution per
//              8 gait cycles.
//   squat      knees and hips flex (knee ≈ 90°) with the feet flat and planted; the pelvis
//              drops and moves back, the trunk leans forward, the arms reach forwards.
//   arm_raise  standing; both arms from down at the sides to overhead and back, through the
//              frontal plane (collar + shoulder).
// Postures unlike walking (the foreign bench profile, docs/synthesis.md "Motions"):
//   crouch     a static crouch hold: 0.5 s standing, 1 s down (minimum jerk), 5 s held, 1 s up,
//              0.5 s standing (cycle 8 s). Held: hip flexion ≈ 47.5° (45–50°), knee ≈ 74°
//              (70–78°), pelvis tilted 5° forward, spine1 +35°, arms forward; feet flat and
//              planted; small sway (±1 cm sideways, ±0.5 cm fore-aft, ±1.5° pelvis roll, 2 s).
//   kneel      kneeling on both knees from the first frame on: thighs vertical, knee joints
//              7 cm above the floor, knee flexion ≈ 105°, on the toes; upright trunk, arms
//              down; sway ±1 cm / ±2° / head ±3° (period 2 s, cycle 4 s).
//   arms_overhead  standing with both arms held overhead from the first frame on (arm_raise's
//              top pose), arms ±4° fore-aft, trunk ±2° sway (period 2 s, cycle 4 s).
//
// Frames: SMPL's (y up, facing +z at the start) with the floor at y = 0: the rest body stands
// with its soles at y = 0 (trans.y = −sole_y when standing), so these motions share the floor
// convention of the BVH (CMU) and AMASS imports. Time of frame i is i / fps; every motion is
// periodic with period BuiltinMotionCycle() (pose, and for walk/turn the translation repeats
// up to the distance travelled).
#pragma once

#include <string>
#include <vector>

#include "body/body_model.h"
#include "datasets/mocap/motion.h"

namespace vipcap {

struct BuiltinMotionOptions {
  RowMatrixX3d rest_joints;      // 24×3 rest joints J(β) of the body (m); empty = the built-in
                                 // model's (BuiltinDesignJoints())
  double sole_y = 0.0;           // model-frame y of the soles at rest (m); used only with
                                 // rest_joints (the built-in model's is kBuiltinSoleY)
  double cycle_seconds = 0.0;    // period (s); 0 = the motion's default (walk/turn 1.0 gait
                                 // cycle, squat 3.0, arm_raise 4.0, crouch 8.0, kneel 4.0,
                                 // arms_overhead 4.0; turn: 8 gait cycles/circle)

  bool Check() const;
};

// {"walk", "turn", "squat", "arm_raise", "crouch", "kneel", "arms_overhead"}.
std::vector<std::string> BuiltinMotionNames();

// The period of the motion (s): walk = one gait cycle (two steps), turn = one full circle.
double BuiltinMotionCycle(const std::string& name, const BuiltinMotionOptions& options = {});

// round(seconds · fps) frames (at least 1), frame i at t = i / fps. Throws Error listing the
// names for an unknown name. source = "builtin:<name>"; betas empty.
Motion MakeBuiltinMotion(const std::string& name, double fps, double seconds,
                         const BuiltinMotionOptions& options = {});

}  // namespace vipcap
