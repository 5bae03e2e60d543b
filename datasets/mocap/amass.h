// AMASS motions (Mahmood et al. 2019): one .npz per sequence.
//
// Keys read:
//   poses            N×72 (SMPL), N×156 (SMPL-H: 52 joints) or N×165 (SMPL-X: 55 joints),
//                    axis-angle (rad). SMPL-H/X → SMPL: the 22 body joints (first 66 values)
//                    are SMPL's joints 0..21; SMPL's hand joints 22, 23 (which SMPL-H/X
//                    replace by finger chains) are set to zero.
//   trans            N×3 (m)
//   betas            any length (AMASS: 16); the first ≤ 10 are kept
//   mocap_framerate  scalar (Hz); "mocap_frame_rate" (AMASS's SMPL-X release) is accepted too
//   gender           optional string ("male", "female", "neutral")
//
// Frames: AMASS's world is z up. By default the motion is re-expressed in SMPL's y-up frame by
// R = rotation about x by −90° (R·e_z = e_y, R·e_y = −e_z): root orientation R·R_root and,
// because SMPL rotates the root about the pelvis rest joint j0 while R rotates about the
// origin, trans' = R (trans + j0) − j0 (RotateMotionWorld in motion.h). Every body point then
// moves exactly by R. j0 depends on the shape: pass J(β)[0] of the model you will use.
//
// Non-finite values are rejected (InputError naming the key and the frame): an AMASS file is
// processed data, so NaN means a broken file rather than a dropout to mask.
#pragma once

#include <Eigen/Core>
#include <cmath>
#include <string>

#include "core/npy.h"
#include "core/rotation.h"
#include "datasets/mocap/motion.h"

namespace vipcap {

enum class AmassUpAxis {
  kConvertToYUp,  // re-express in SMPL's y-up frame (what the rest of vipcap expects)
  kKeepZUp,       // leave AMASS's z-up world as stored
};

struct AmassOptions {
  AmassUpAxis up_axis = AmassUpAxis::kConvertToYUp;  // world frame of the result
  // Pelvis rest joint j0 = J(β)[0] of the target model (m), needed for the exact y-up
  // conversion; NaN (the default) is an error unless up_axis == kKeepZUp.
  Eigen::Vector3d pelvis_rest_joint = Eigen::Vector3d::Constant(std::nan(""));
  int max_betas = 10;  // betas kept (AMASS stores 16; SMPL models have 10)

  bool Check() const;
};

// YUpFromZUp() (core/rotation.h) maps AMASS's z-up world to vipcap's y-up world.

// Reads an AMASS .npz; errors name the file and key ("walk.npz: poses: expected N×72, N×156
// (SMPL-H) or N×165 (SMPL-X), found (100, 69)").
Motion ReadAmass(const std::string& path, const AmassOptions& options);
// Same, from an archive already in memory (npz.path() is used in messages).
Motion AmassFromNpz(const NpzFile& npz, const AmassOptions& options);

}  // namespace vipcap
