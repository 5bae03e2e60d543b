// Keypoints that lie on the body's surface rather than at a joint: the face points (nose, eyes,
// ears) and the foot points (heels, small toes) a 2D detector such as OpenPose (BODY_25) gives
// where SMPL has no joint. Each is one vertex of the rest mesh, picked by a geometric rule that
// works on any model with SMPL's joint tree and axes (y up, the body facing +z, its left at +x):
//   Nose   head-dominant vertices 15–50 % of the way from the head joint to the crown, within
//          15 % of the half width of the midline: the most forward (max z);
//   L/REye 35–60 % of the way up, 25–60 % of the half width to that side: the most forward;
//   L/REar 25–55 % of the way up: the most lateral, penalised by the distance from the head's
//          mean depth (the side of the head, not the cheek);
//   L/RHeel ankle-dominant: the most backward and lowest (max −z − (y − y_min));
//   L/RSmallToe foot-dominant: the most forward, lateral and lowest.
// Synthesis renders detections at these vertices (datasets/synth/synth.h); the fusion reprojects the
// same points as rigid offsets in their dominant joint's frame (fusion/fusion.h).
#pragma once

#include <string>
#include <vector>

#include <Eigen/Core>

#include "body/body_model.h"

namespace vipcap {

// The joint with the largest skinning weight of vertex v.
int DominantJoint(const BodyModel& model, int vertex);

// The vertex of the surface keypoint named as in OpenPose ("Nose", "LEye", "REye", "LEar",
// "REar", "LHeel", "RHeel", "LSmallToe", "RSmallToe"); −1 for another name, or when the model has
// no vertex that fits the rule.
int SurfaceKeypointVertex(const BodyModel& model, const std::string& name);

// The joint a surface keypoint falls back to on a model without such a vertex (kHead for the
// face, the ankle for a heel, the foot for a small toe); −1 for another name.
int SurfaceKeypointFallbackJoint(const std::string& name);

// Rest position of vertex v for shape β (the first betas.size() of the model's): T̄_v + B_S(β)_v
// (m, no pose blend).
Eigen::Vector3d ShapedRestVertex(const BodyModel& model, int vertex,
                                 const std::vector<double>& betas);

}  // namespace vipcap
