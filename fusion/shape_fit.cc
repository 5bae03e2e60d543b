#include "fusion/shape_fit.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <memory>

#include <ceres/dynamic_autodiff_cost_function.h>
#include <ceres/normal_prior.h>

#include "body/lbs.h"
#include "core/error.h"

namespace vipcap {

namespace {

struct ShapeTerm {
  int video_frame;
  ShapeReprojectionCost cost;
};

// Reprojection RMS (px, before the loss) of the terms at (β, o).
double TermsRmsPx(const std::vector<ShapeTerm>& terms, const double* betas, const double* offset) {
  double sum = 0.0;
  int n = 0;
  for (const ShapeTerm& t : terms) {
    double r[2];
    t.cost(betas, offset, r);
    Eigen::Vector3d x = t.cost.joint_at_zero + Eigen::Map<const Eigen::Vector3d>(offset);
    for (int b = 0; b < t.cost.joint_jacobian.cols(); ++b) x += t.cost.joint_jacobian.col(b) * betas[b];
    if (!((t.cost.cam_linear * x + t.cost.cam_offset)[2] > t.cost.min_depth)) continue;  // r = 0
    sum += (r[0] * r[0] + r[1] * r[1]) / (t.cost.scale * t.cost.scale);
    ++n;
  }
  return n ? std::sqrt(sum / n) : 0.0;
}

ShapeFitPersonResult FitOne(const ShapeFitPerson& person, const ShapeFitCamera& camera,
                            const ShapeFitOptions& options) {
  const BodyModel& model = *person.model;
  const int B = model.num_betas();
  const int K = options.num_betas < 0 ? B : std::min(options.num_betas, B);
  ShapeFitPersonResult out;
  out.id = person.id;
  out.betas.assign(B, 0.0);
  for (int b = 0; b < B && b < static_cast<int>(person.initial_betas.size()); ++b) {
    out.betas[b] = person.initial_betas[b];
  }
  const int num_video = static_cast<int>(camera.cam_from_traj.size());
  const BodySequence& state = *person.state;

  // Terms: every usable keypoint of a frame with a valid camera and a state frame. The joints'
  // affine expansion in β is computed once per state frame used.
  std::vector<ShapeTerm> terms;
  std::vector<bool> frame_used(num_video, false);
  // β beyond K stay at their initial values: fold them into a_j.
  std::vector<double> fixed_tail(B, 0.0);
  for (int b = K; b < B; ++b) fixed_tail[b] = out.betas[b];
  for (int f = 0; f < num_video; ++f) {
    const int t = person.state_frame[f];
    if (!camera.valid[f] || t < 0 || t >= state.num_frames) continue;
    const JointMatrix24& kp = person.keypoints[f];
    bool any = false;
    for (int j = 0; j < kAlignmentJoints; ++j) {
      const double conf = kp(j, 2);
      any = any || (conf >= options.min_keypoint_confidence && conf > 0.0 &&
                    std::isfinite(kp(j, 0)) && std::isfinite(kp(j, 1)));
    }
    if (!any) continue;
    const PosedJointsInShape joints = PosedJointsAffineInShape(model, state.pose_at(t), state.trans_at(t), B);
    Eigen::Matrix3d linear;
    Eigen::Vector3d offset;
    CamFromWorldAffine(camera.cam_from_traj[f], camera.traj_from_world, &linear, &offset);
    for (int j = 0; j < kAlignmentJoints && j < model.num_joints(); ++j) {
      const double conf = kp(j, 2);
      if (!(conf >= options.min_keypoint_confidence) || conf <= 0.0) continue;
      const Eigen::Vector2d px(kp(j, 0), kp(j, 1));
      if (!px.allFinite()) continue;
      ShapeTerm term;
      term.video_frame = f;
      ShapeReprojectionCost& c = term.cost;
      c.joint_at_zero = joints.at_zero[j];
      for (int b = K; b < B; ++b) c.joint_at_zero += joints.jacobian[j].col(b) * fixed_tail[b];
      c.joint_jacobian = joints.jacobian[j].leftCols(std::max(K, 1));
      if (K == 0) c.joint_jacobian.setZero();
      c.cam_linear = linear;
      c.cam_offset = offset;
      c.observed = px;
      c.scale = std::sqrt(std::min(1.0, conf)) / options.reprojection_sigma_px;
      c.camera = &camera.camera;
      terms.push_back(std::move(term));
      frame_used[f] = true;
    }
  }
  out.terms = static_cast<int>(terms.size());
  out.frames = static_cast<int>(std::count(frame_used.begin(), frame_used.end(), true));
  if (K == 0) {
    out.reason = "no betas to estimate (num_betas 0)";
    return out;
  }
  if (out.terms < options.min_terms) {
    out.reason = StrCat(out.terms, " 2D terms (< min_terms ", options.min_terms, ")");
    return out;
  }

  std::vector<double> beta(out.betas.begin(), out.betas.begin() + K);
  double offset[3] = {0.0, 0.0, 0.0};
  out.rms_px_initial = TermsRmsPx(terms, beta.data(), offset);

  ceres::Problem::Options problem_options;
  problem_options.loss_function_ownership = ceres::TAKE_OWNERSHIP;
  ceres::Problem problem(problem_options);
  for (const ShapeTerm& t : terms) {
    problem.AddResidualBlock(ShapeReprojectionCost::Create(t.cost),
                             new ceres::HuberLoss(options.reprojection_huber), beta.data(), offset);
  }
  // Priors: |β / σ_β|², |o / σ_o|² (NormalPrior: A (x − b)).
  problem.AddResidualBlock(
      new ceres::NormalPrior(Eigen::MatrixXd::Identity(K, K) / options.beta_prior_sigma,
                             Eigen::VectorXd::Zero(K)),
      nullptr, beta.data());
  problem.AddResidualBlock(
      new ceres::NormalPrior(Eigen::MatrixXd::Identity(3, 3) / options.offset_prior_sigma_m,
                             Eigen::VectorXd::Zero(3)),
      nullptr, offset);

  ceres::Solver::Options solver;
  solver.minimizer_type = ceres::TRUST_REGION;
  solver.trust_region_strategy_type = ceres::LEVENBERG_MARQUARDT;
  solver.linear_solver_type = ceres::DENSE_QR;
  solver.max_num_iterations = options.iterations;
  solver.num_threads = options.num_threads;
  solver.logging_type = ceres::SILENT;
  solver.function_tolerance = 1e-10;
  solver.parameter_tolerance = 1e-10;
  ceres::Solver::Summary summary;
  const auto start = std::chrono::steady_clock::now();
  ceres::Solve(solver, &problem, &summary);
  out.solve_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  if (summary.termination_type == ceres::FAILURE || !summary.IsSolutionUsable()) {
    out.reason = StrCat("Ceres failed: ", summary.message);
    out.rms_px = out.rms_px_initial;
    return out;
  }
  out.estimated = true;
  for (int b = 0; b < K; ++b) out.betas[b] = beta[b];
  out.offset = Eigen::Vector3d(offset[0], offset[1], offset[2]);
  out.iterations = summary.num_successful_steps + summary.num_unsuccessful_steps;
  out.initial_cost = summary.initial_cost;
  out.final_cost = summary.final_cost;
  out.rms_px = TermsRmsPx(terms, beta.data(), offset);
  return out;
}

}  // namespace

bool ShapeFitOptions::Check(std::string* problem) const {
  auto fail = [&](const char* what) {
    if (problem) *problem = what;
    return false;
  };
  if (num_betas < -1) return fail("num_betas must be >= 0, or -1 (all)");
  if (!(beta_prior_sigma > 0)) return fail("beta_prior_sigma must be > 0");
  if (!(offset_prior_sigma_m > 0)) return fail("offset_prior_sigma_m must be > 0");
  if (!(reprojection_sigma_px > 0)) return fail("reprojection_sigma_px must be > 0");
  if (!(reprojection_huber > 0)) return fail("reprojection_huber must be > 0");
  if (!(min_keypoint_confidence >= 0 && min_keypoint_confidence < 1))
    return fail("min_keypoint_confidence must be in [0, 1)");
  if (min_terms < 0) return fail("min_terms must be >= 0");
  if (iterations < 0) return fail("iterations must be >= 0");
  if (num_threads < 1) return fail("num_threads must be >= 1");
  return true;
}

std::string ShapeFitPersonResult::BriefReport() const {
  if (!estimated) return StrCat(id, ": shape not estimated (", reason, ")");
  double norm = 0.0;
  for (double b : betas) norm += b * b;
  return StrCat(id, ": shape from ", terms, " 2D terms in ", frames, " frames, |beta| ",
                std::sqrt(norm), ", offset ", offset.norm() * 100.0, " cm, 2D RMS ", rms_px_initial,
                " -> ", rms_px, " px, ", iterations, " iterations");
}

std::string ShapeFitOutput::BriefReport() const {
  std::string s;
  for (const ShapeFitPersonResult& p : persons) s += (s.empty() ? "" : "; ") + p.BriefReport();
  return s;
}

PosedJointsInShape PosedJointsAffineInShape(const BodyModel& model, const double* pose,
                                            const double* trans, int num_betas) {
  VIPCAP_CHECK(num_betas >= 0 && num_betas <= model.num_betas(), "model '", model.name(), "' has ",
               model.num_betas(), " betas, got ", num_betas);
  const int J = model.num_joints();
  const RowMatrixX3d& tpl = model.joint_template();
  const Eigen::MatrixXd& dirs = model.joint_shapedirs();
  // World rotations: the pose alone decides them (rest joints only move the origins).
  std::vector<RigidTransform<double>> world(J);
  std::vector<double> rest(3 * J);
  for (int j = 0; j < J; ++j) {
    for (int c = 0; c < 3; ++c) rest[3 * j + c] = tpl(j, c);
  }
  WorldFromJoints(model, pose, rest.data(), trans, world.data());
  PosedJointsInShape out;
  out.at_zero.resize(J);
  out.jacobian.assign(J, Eigen::Matrix3Xd::Zero(3, num_betas));
  for (int j = 0; j < J; ++j) {
    out.at_zero[j] = world[j].translation;
    const int p = model.parent(j);
    // c_j = c_p + R_p (J_j − J_p): ∂c_j/∂β = ∂c_p/∂β + R_p (D_j − D_p); the root: D_0.
    if (p < 0) {
      out.jacobian[j] = dirs.block(3 * j, 0, 3, num_betas);
    } else {
      out.jacobian[j] = out.jacobian[p] + world[p].rotation * (dirs.block(3 * j, 0, 3, num_betas) -
                                                               dirs.block(3 * p, 0, 3, num_betas));
    }
  }
  return out;
}

void CamFromWorldAffine(const Eigen::Matrix4d& cam_from_traj, const Similarity3& traj_from_world,
                        Eigen::Matrix3d* linear, Eigen::Vector3d* offset) {
  const Eigen::Matrix3d rc = cam_from_traj.topLeftCorner<3, 3>();
  *linear = traj_from_world.scale * rc * traj_from_world.rotation;
  *offset = rc * traj_from_world.translation + cam_from_traj.topRightCorner<3, 1>();
}

ceres::CostFunction* ShapeReprojectionCost::Create(const ShapeReprojectionCost& cost) {
  VIPCAP_CHECK(cost.joint_jacobian.cols() >= 1, "ShapeReprojectionCost needs >= 1 beta");
  VIPCAP_CHECK(cost.camera != nullptr, "ShapeReprojectionCost: no camera");
  auto* f = new ceres::DynamicAutoDiffCostFunction<ShapeReprojectionCost, 4>(
      new ShapeReprojectionCost(cost));
  f->AddParameterBlock(static_cast<int>(cost.joint_jacobian.cols()));
  f->AddParameterBlock(3);
  f->SetNumResiduals(2);
  return f;
}

ShapeFitOutput FitShapes(const std::vector<ShapeFitPerson>& persons, const ShapeFitCamera& camera,
                         const ShapeFitOptions& options) {
  std::string why;
  VIPCAP_CHECK(options.Check(&why), "ShapeFitOptions: ", why);
  const size_t num_video = camera.cam_from_traj.size();
  VIPCAP_CHECK(camera.valid.size() == num_video, "shape fit: camera valid has ", camera.valid.size(),
               " entries, cam_from_traj ", num_video);
  VIPCAP_CHECK(camera.traj_from_world.scale > 0.0, "shape fit: traj_from_world scale <= 0");
  ShapeFitOutput out;
  for (const ShapeFitPerson& p : persons) {
    VIPCAP_CHECK(p.model != nullptr && p.state != nullptr, p.id, ": shape fit needs a model and a state");
    VIPCAP_CHECK(p.state_frame.size() == num_video && p.keypoints.size() == num_video, p.id,
                 ": per-video-frame arrays must have ", num_video, " entries");
    VIPCAP_CHECK(static_cast<int>(p.initial_betas.size()) <= p.model->num_betas(), p.id, ": ",
                 p.initial_betas.size(), " initial betas, the model has ", p.model->num_betas());
    out.persons.push_back(FitOne(p, camera, options));
  }
  return out;
}

ShapeFitOutput FitShapesAfterFusion(const std::vector<FusionPerson>& persons,
                                    const FusionCamera& camera, const FusionOutput& solution,
                                    const ShapeFitOptions& options) {
  VIPCAP_CHECK(solution.states.size() == persons.size(), "shape fit: ", solution.states.size(),
               " solved states for ", persons.size(), " persons");
  ShapeFitCamera cam;
  cam.camera = camera.camera;
  cam.cam_from_traj = solution.cam_from_traj.size() == camera.cam_from_traj.size()
                          ? solution.cam_from_traj
                          : camera.cam_from_traj;
  cam.valid = camera.valid;
  cam.traj_from_world = solution.traj_from_world;
  std::vector<ShapeFitPerson> fit(persons.size());
  for (size_t p = 0; p < persons.size(); ++p) {
    VIPCAP_CHECK(persons[p].setup != nullptr && persons[p].setup->model != nullptr, persons[p].id,
                 ": no setup");
    fit[p].id = persons[p].id;
    fit[p].model = persons[p].setup->model;
    fit[p].state = &solution.states[p];
    fit[p].initial_betas = persons[p].setup->betas;
    fit[p].state_frame = persons[p].state_frame;
    fit[p].keypoints = persons[p].keypoints;
  }
  return FitShapes(fit, cam, options);
}

}  // namespace vipcap
