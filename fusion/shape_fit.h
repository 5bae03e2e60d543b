// Per-person body shape β from the video, with the fusion's poses held (docs/shape-estimation.md):
// one block-coordinate step between two fusion solves (pipeline/fusion_stage.cc).
//
// Given a wearer's solved poses θ_t and translations trans_t (SolveFusion's, solved with some
// shape β₀, usually 0), the camera of every video frame and the detections associated to the
// wearer, find
//
//   β*, o* = argmin  Σ_f Σ_j ρ(|r_fj(β, o)|²)  +  |β / σ_β|²  +  |o / σ_o|²
//
//   r_fj = √w_fj (Project(x_in_cam) − observed_fj) / σ_px          (2 rows: u, v; unitless)
//   x_in_cam = M_f c_j(θ_t, trans_t + o, β) + b_f,   M_f = s R_c(f) R_φ,  b_f = R_c(f) u + t_c(f)
//
// exactly the fusion's reprojection term (fusion/reprojection_cost.h: same σ_px, confidence
// weight w = min(1, conf), Huber ρ with threshold in σ units, same camera model and depth rule)
// with only β (the first K of the model's) and a per-person constant translation o (m, F^G) free.
// t = state_frame[f]. σ_β = 1 is SMPL's own β scale (the β are PCA coefficients of unit
// variance over the training bodies), so the prior is the shape space's Gaussian.
//
// Pose held ⇒ the posed joints are *affine* in β: with R_k the world rotation of joint k,
//   c_j(β) = trans + J_0(β) + Σ_{k ∈ chain(j), k ≠ 0} R_{parent(k)} (J_k(β) − J_{parent(k)}(β))
// and J(β) = joint_template + joint_shapedirs · β (body/body_model.h), so c_j(β) = a_j + A_j β with
// a_j (3) and A_j (3×K) computed once per (frame, joint) (PosedJointsAffineInShape). The cost
// functor is then a projection of an affine map; Ceres autodiffs it over (β, o), ≤ 13 dof.
//
// Why one constant offset o, not a translation per frame: β moves the rest pelvis J_0(β), which
// every frame's root position contains, by the same amount in the body frame; poses held, that
// is a near-constant shift in F^G for an upright walker, and a constant o absorbs it. Per-frame
// translations would also absorb the overall size: from one camera per frame, a bigger body
// further away projects the same (scale–depth ambiguity), so β's size directions would be
// decided by the prior alone. With o constant, the metric camera trajectory and the IMU-driven
// translations (held) fix the depth, and the size becomes observable from the moving camera.
//
// What is observable: only the joint positions enter, so β directions that hardly move a joint
// (built-in model: head size, chest depth, belly, limb thickness, ≤ 1.2 mm per unit β) stay near
// the prior mean. A joint with no keypoint (spine, collars) is constrained only through its
// children.
// Known limitation (docs/shape-estimation.md, "Numbers"): with the fusion's poses held, β also
// absorbs the poses' errors; on vipcap's synthetic walk the result improves the posed joints
// (MPJPE) but not the rest skeleton. Exact poses give the shape to a few mm.
// The IMU acceleration term's dependence on β is not used (not attempted): with poses held and
// a constant offset, β changes the predicted site accelerations only through the sites' lever
// arms about the joints (a few cm per unit β), a weak signal next to the accelerometer noise
// (σ 0.5 m/s²) compared with the 2D joints.
#pragma once

#include <Eigen/Core>
#include <string>
#include <vector>

#include <ceres/ceres.h>

#include "body/body_model.h"
#include "core/similarity.h"
#include "fusion/camera_alignment.h"
#include "fusion/camera_model.h"
#include "fusion/fusion.h"
#include "fusion/reprojection_cost.h"
#include "inertial/body_sequence.h"

namespace vipcap {

struct ShapeFitOptions {
  int num_betas = -1;                    // β estimated: the first K; −1 = all the model's
  double beta_prior_sigma = 1.0;         // std of the Gaussian prior on each β (unitless)
  double offset_prior_sigma_m = 0.5;     // std of the prior on the constant translation o (m)
  // The reprojection term: keep equal to the fusion's (the fusion stage copies FusionOptions').
  double reprojection_sigma_px = 4.0;    // detection noise std at confidence 1 (px)
  double reprojection_huber = 2.0;       // Huber threshold in σ units (> 0)
  double min_keypoint_confidence = 0.2;  // keypoints below are not used, in [0, 1)
  int min_terms = 30;                    // fewer (frame, joint) terms: β is not estimated
  int iterations = 50;                   // LM iterations
  int num_threads = 2;
  bool Check(std::string* problem = nullptr) const;
};

// One wearer: the solved state, what it was solved with, and the detections.
struct ShapeFitPerson {
  std::string id;
  const BodyModel* model = nullptr;
  const BodySequence* state = nullptr;  // poses and translations at the state frames (held)
  std::vector<double> initial_betas;    // the shape `state` was solved with (empty = 0); the start
  std::vector<int> state_frame;         // per video frame: state frame (−1: none)
  std::vector<JointMatrix24> keypoints; // per video frame, SMPL joint order (x px, y px, conf)
};

// The camera side, held: intrinsics, per-frame cam_from_traj and validity, the trajectory link.
struct ShapeFitCamera {
  CameraModel camera;
  std::vector<Eigen::Matrix4d> cam_from_traj;  // per video frame
  std::vector<bool> valid;                     // per video frame
  Similarity3 traj_from_world;                 // x_in_traj = s R x_in_world + u
};

struct ShapeFitPersonResult {
  std::string id;
  bool estimated = false;          // false: too few terms (reason), betas = initial
  std::string reason;
  std::vector<double> betas;       // the model's num_betas() values (those not estimated: initial)
  Eigen::Vector3d offset = Eigen::Vector3d::Zero();  // o: add to every trans_t (m, F^G)
  int terms = 0;                   // (frame, joint) reprojection terms
  int frames = 0;                  // video frames with ≥ 1 term
  int iterations = 0;
  double initial_cost = 0.0, final_cost = 0.0;  // Ceres' ½ Σ ρ (incl. priors)
  double rms_px_initial = 0.0, rms_px = 0.0;    // reprojection RMS over the terms (px)
  double solve_s = 0.0;
  std::string BriefReport() const;
};

struct ShapeFitOutput {
  std::vector<ShapeFitPersonResult> persons;
  std::string BriefReport() const;
};

// Posed joints of one frame as affine functions of β (pose and translation held):
// c_j(β) = at_zero[j] + jacobian[j] · β[0..K) (m, F^G). K = num_betas ≤ model.num_betas().
struct PosedJointsInShape {
  std::vector<Eigen::Vector3d> at_zero;   // J: c_j(0)
  std::vector<Eigen::Matrix3Xd> jacobian; // J: 3×K, ∂c_j/∂β
};
PosedJointsInShape PosedJointsAffineInShape(const BodyModel& model, const double* pose,
                                            const double* trans, int num_betas);

// The reprojection residual of one (frame, joint) over (β (K), o (3)), the header's r_fj.
// Never throws: a point with z_in_cam ≤ min_depth gives r = 0.
struct ShapeReprojectionCost {
  Eigen::Vector3d joint_at_zero;          // a_j (m, F^G)
  Eigen::Matrix3Xd joint_jacobian;        // A_j (3×K, m per unit β)
  Eigen::Matrix3d cam_linear;             // M_f = s R_c R_φ
  Eigen::Vector3d cam_offset;             // b_f = R_c u + t_c
  Eigen::Vector2d observed;               // px
  double scale = 1.0;                     // √w / σ_px
  const CameraModel* camera = nullptr;    // must outlive the cost
  double min_depth = kDefaultMinDepthM;

  template <typename T>
  bool operator()(const T* betas, const T* offset, T* residual) const {
    Vec3<T> x_in_world;
    for (int c = 0; c < 3; ++c) x_in_world[c] = joint_at_zero[c] + offset[c];
    for (int b = 0; b < joint_jacobian.cols(); ++b) {
      for (int c = 0; c < 3; ++c) x_in_world[c] += joint_jacobian(c, b) * betas[b];
    }
    Vec3<T> x_in_cam;
    for (int r = 0; r < 3; ++r) {
      x_in_cam[r] = T(cam_offset[r]);
      for (int c = 0; c < 3; ++c) x_in_cam[r] += cam_linear(r, c) * x_in_world[c];
    }
    if (!(x_in_cam[2] > min_depth)) {
      residual[0] = T(0.0);
      residual[1] = T(0.0);
      return true;
    }
    const Eigen::Matrix<T, 2, 1> px = camera->Project(x_in_cam);
    residual[0] = scale * (px[0] - observed[0]);
    residual[1] = scale * (px[1] - observed[1]);
    return true;
  }
  template <typename T>
  bool operator()(T const* const* parameters, T* residual) const {
    return (*this)(parameters[0], parameters[1], residual);
  }
  // A DynamicAutoDiffCostFunction over (β: joint_jacobian.cols() ≥ 1, o: 3), 2 residuals.
  static ceres::CostFunction* Create(const ShapeReprojectionCost& cost);
};

// M_f, b_f of the header for one frame: x_in_cam = M x_in_world + b.
void CamFromWorldAffine(const Eigen::Matrix4d& cam_from_traj, const Similarity3& traj_from_world,
                        Eigen::Matrix3d* linear, Eigen::Vector3d* offset);

// Fits each person independently (one small dense problem each). Throws Error for invalid
// options or inconsistent inputs (array sizes, null model/state); a person with too few
// terms comes back with estimated = false.
ShapeFitOutput FitShapes(const std::vector<ShapeFitPerson>& persons, const ShapeFitCamera& camera,
                         const ShapeFitOptions& options);

// The same after a fusion solve: each FusionPerson's setup (model, betas), detections and state
// frames, the solution's states, refined cameras and traj_from_world.
ShapeFitOutput FitShapesAfterFusion(const std::vector<FusionPerson>& persons,
                                    const FusionCamera& camera, const FusionOutput& solution,
                                    const ShapeFitOptions& options);

}  // namespace vipcap
