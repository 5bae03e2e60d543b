// Helpers shared by the synth tests: small options, and the ground truth recomputed from a
// reference result (the way a consumer of the documented format would).
#pragma once

#include <Eigen/Core>
#include <string>
#include <vector>

#include "body/builtin_model.h"
#include "body/lbs.h"
#include "datasets/mocap/amass.h"
#include "datasets/formats/result.h"
#include "datasets/synth/synth.h"

namespace vipcap::testing {

// Fast options: IMU only unless `video`; a tiny camera and scene when video is on.
inline SynthOptions SmallSynthOptions(SynthProfile profile, double seconds, bool video) {
  SynthOptions o;
  o.noise = MakeNoiseProfile(profile);
  o.seconds = seconds;
  o.video = video;
  o.image_width = 160;
  o.image_height = 120;
  o.render_supersample = 1;
  o.scene_texture_pixels = 128;
  return o;
}

// world_from_joint rotation of `joint` at 60 Hz sample k of person p.
inline Eigen::Matrix3d ReferenceGlobalFromBone(const Result& ref, int p, int joint, int k) {
  const BodyModel& model = BuiltinBodyModel();
  const Eigen::VectorXd betas = ref.betas.row(p).transpose();
  std::vector<double> rest(3 * model.num_joints());
  RestJoints(model, betas.data(), static_cast<int>(betas.size()), rest.data());
  const Eigen::Vector3d trans = ref.trans_60Hz[p].row(k).transpose();
  return WorldFromJoint(model, joint, ref.poses_60Hz[p].row(k).data(), rest.data(), trans.data())
      .rotation;
}

// The skinned vertex at 60 Hz sample k of person p.
inline Eigen::Vector3d ReferenceVertex(const Result& ref, int p, int vertex, int k) {
  const BodyModel& model = BuiltinBodyModel();
  const Eigen::VectorXd betas = ref.betas.row(p).transpose();
  const Eigen::Vector3d trans = ref.trans_60Hz[p].row(k).transpose();
  return SkinVertex(model, vertex, ref.poses_60Hz[p].row(k).data(), betas.data(),
                    static_cast<int>(betas.size()), trans.data());
}

// Rotation about y_G.
inline Eigen::Matrix3d RotYForTest(double angle) {
  return Eigen::AngleAxisd(angle, Eigen::Vector3d::UnitY()).toRotationMatrix();
}

}  // namespace vipcap::testing
