#include "inertial/body_sequence.h"

#include <algorithm>

#include "body/lbs.h"
#include "body/surface_keypoints.h"
#include "core/error.h"

namespace vipcap {

int BodySetup::num_active() const {
  return static_cast<int>(std::count(active.begin(), active.end(), true));
}

std::vector<int> BodySetup::ActiveJoints() const {
  std::vector<int> joints;
  for (int j = 0; j < static_cast<int>(active.size()); ++j) {
    if (active[j]) joints.push_back(j);
  }
  return joints;
}

BodySetup MakeBodySetup(const BodyModel& model, const std::vector<double>& betas,
                        const std::vector<BodySensor>& sensors, const std::vector<bool>& active) {
  const int J = model.num_joints();
  VIPCAP_CHECK(J == 24, "the SIP terms need SMPL's 24-joint tree, model '", model.name(),
               "' has ", J);
  VIPCAP_CHECK(static_cast<int>(betas.size()) <= model.num_betas(), "model '", model.name(),
               "' has ", model.num_betas(), " betas, got ", betas.size());
  BodySetup setup;
  setup.model = &model;
  setup.betas = betas;
  setup.rest_joints.assign(3 * J, 0.0);
  RestJoints(model, betas.data(), static_cast<int>(betas.size()), setup.rest_joints.data());
  setup.sensors = sensors;
  if (!active.empty()) {
    VIPCAP_CHECK(static_cast<int>(active.size()) == J, "active: 24 flags, got ", active.size());
    setup.active = active;
  } else {
    setup.active.assign(J, false);
    for (const BodySensor& s : sensors) {
      VIPCAP_CHECK(s.bone >= 0 && s.bone < J, "sensor '", s.name, "': bone ", s.bone);
      for (int k : model.chain(s.bone)) setup.active[k] = true;
    }
  }
  for (const BodySensor& s : sensors) {
    VIPCAP_CHECK(s.bone >= 0 && s.bone < J, "sensor '", s.name, "': bone ", s.bone);
    VIPCAP_CHECK(s.vertex >= 0 && s.vertex < model.num_vertices(), "sensor '", s.name,
                 "': vertex ", s.vertex);
    setup.shaped_vertex.push_back(ShapedRestVertex(model, s.vertex, betas));
    std::vector<bool> depends(J, false);
    for (const SkinInfluence& inf : model.influences(s.vertex)) {
      for (int k : model.chain(inf.joint)) depends[k] = true;
    }
    for (int j : model.pose_blend_joints(s.vertex)) depends[j] = true;
    std::vector<int> vj, bj;
    for (int j = 0; j < J; ++j) {
      if (depends[j] && setup.active[j]) vj.push_back(j);
    }
    for (int k : model.chain(s.bone)) {
      if (setup.active[k]) bj.push_back(k);
    }
    setup.vertex_joints.push_back(vj);
    setup.bone_joints.push_back(bj);
  }
  return setup;
}

}  // namespace vipcap
