#include "inertial/sip.h"

#include <chrono>
#include <cmath>
#include <iostream>
#include <memory>
#include <sstream>

#include "core/error.h"
#include "core/rotation.h"
#include "inertial/sip_banded.h"
#include "inertial/sip_terms.h"

namespace vipcap {

namespace {

constexpr double kDegToRad = rotation_internal::kPi / 180.0;

double Seconds(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

// Prints Ceres' iterations to stderr (the CLI's stdout stays clean).
class StderrIterationLog : public ceres::IterationCallback {
 public:
  explicit StderrIterationLog(std::string phase) : phase_(std::move(phase)) {}
  ceres::CallbackReturnType operator()(const ceres::IterationSummary& s) override {
    std::fprintf(stderr, "[%s] iter %3d  cost %.6e  |step| %.2e  tr %.2e  %s  %.3f s\n",
                 phase_.c_str(), s.iteration, s.cost, s.step_norm, s.trust_region_radius,
                 s.step_is_successful ? "ok " : "rej", s.cumulative_time_in_seconds);
    return ceres::SOLVER_CONTINUE;
  }

 private:
  std::string phase_;
};

}  // namespace

const char* SipModeName(SipMode mode) { return mode == SipMode::kSop ? "sop" : "sip"; }

bool ParseSipMode(const std::string& name, SipMode* mode) {
  if (name == "sop") {
    *mode = SipMode::kSop;
  } else if (name == "sip") {
    *mode = SipMode::kSip;
  } else {
    return false;
  }
  return true;
}

const char* SipSolverName(SipSolver solver) {
  return solver == SipSolver::kBanded ? "banded" : "ceres";
}

bool ParseSipSolver(const std::string& name, SipSolver* solver) {
  if (name == "banded") {
    *solver = SipSolver::kBanded;
  } else if (name == "ceres") {
    *solver = SipSolver::kCeres;
  } else {
    return false;
  }
  return true;
}

bool SipMeasurements::Check(int num_sensors, std::string* problem) const {
  auto fail = [&](const std::string& what) {
    if (problem != nullptr) *problem = what;
    return false;
  };
  if (!(rate_hz > 0.0)) return fail(StrCat("rate_hz must be > 0, got ", rate_hz));
  if (num_frames < 3) return fail(StrCat("need at least 3 frames, got ", num_frames));
  const size_t S = static_cast<size_t>(num_sensors);
  if (global_from_sensor.size() != S || acc_in_global.size() != S || valid.size() != S ||
      bone_from_sensor.size() != S) {
    return fail(StrCat("measurements for ", num_sensors, " sensors expected"));
  }
  for (size_t s = 0; s < S; ++s) {
    if (static_cast<int>(global_from_sensor[s].size()) != num_frames ||
        static_cast<int>(acc_in_global[s].size()) != num_frames ||
        static_cast<int>(valid[s].size()) != num_frames) {
      return fail(StrCat("sensor ", s, ": ", num_frames, " frames expected"));
    }
    for (int t = 0; t < num_frames; ++t) {
      if (valid[s][t] && !(global_from_sensor[s][t].allFinite() && acc_in_global[s][t].allFinite())) {
        return fail(StrCat("sensor ", s, " frame ", t, ": valid but not finite"));
      }
    }
  }
  return true;
}

bool SipOptions::Check(std::string* problem) const {
  auto fail = [&](const std::string& what) {
    if (problem != nullptr) *problem = what;
    return false;
  };
  if (!(orientation_sigma_deg > 0.0)) return fail("orientation_sigma_deg must be > 0");
  if (!(acceleration_sigma_mps2 > 0.0)) return fail("acceleration_sigma_mps2 must be > 0");
  if (!(prior_weight >= 0.0)) return fail("prior_weight must be >= 0");
  if (!(limit_sigma_rad > 0.0)) return fail("limit_sigma_rad must be > 0");
  if (!(velocity_sigma_mps > 0.0)) return fail("velocity_sigma_mps must be > 0");
  if (iterations < 0 || sop_iterations < 0) return fail("iterations must be >= 0");
  if (num_threads < 1) return fail("num_threads must be >= 1");
  return true;
}

std::string SipSummary::BriefReport() const {
  std::ostringstream out;
  out << num_frames << " frames, " << num_sensors << " sensors, " << num_active_joints
      << " active joints";
  for (const SipPhaseSummary& p : phases) {
    out << "; " << p.name << ": " << p.iterations << " it, cost " << p.initial_cost << " -> "
        << p.final_cost << ", " << p.total_s << " s";
  }
  return out.str();
}

std::string SipSummary::FullReport() const {
  std::ostringstream out;
  out << BriefReport() << "\n";
  char line[512];
  for (const SipPhaseSummary& p : phases) {
    std::snprintf(line, sizeof(line),
                  "  %-4s %3d iterations  %d params  %d residuals  total %.3f s: setup %.3f, "
                  "residuals %.3f, jacobians %.3f (kinematics %.3f), linear solver %.3f  [%s]\n",
                  p.name.c_str(), p.iterations, p.num_parameters, p.num_residuals, p.total_s,
                  p.preprocessor_s, p.residual_s, p.jacobian_s, p.kinematics_s,
                  p.linear_solver_s, p.termination.c_str());
    out << line;
  }
  return out.str();
}

void InitializeFromOrientations(const BodySetup& setup, const SipMeasurements& m,
                                const PosePrior& prior, BodySequence* state) {
  const BodyModel& model = *setup.model;
  VIPCAP_CHECK(state->num_frames == m.num_frames, "state has ", state->num_frames,
               " frames, measurements ", m.num_frames);
  VIPCAP_CHECK(prior.num_joints() == kBodyJoints, "prior has ", prior.num_joints(), " joints");
  std::vector<int> sensor_of_bone(kBodyJoints, -1);
  for (int s = 0; s < setup.num_sensors(); ++s) {
    if (sensor_of_bone[setup.sensors[s].bone] < 0) sensor_of_bone[setup.sensors[s].bone] = s;
  }
  for (int t = 0; t < m.num_frames; ++t) {
    std::array<Eigen::Matrix3d, kBodyJoints> world;
    double* pose = state->pose_at(t);
    for (int j = 0; j < kBodyJoints; ++j) {
      const int p = model.parent(j);
      const Eigen::Matrix3d parent_world = p < 0 ? Eigen::Matrix3d::Identity() : world[p];
      const int s = sensor_of_bone[j];
      Eigen::Vector3d theta;
      if (s >= 0 && m.valid[s][t]) {
        const Eigen::Matrix3d bone = m.global_from_sensor[s][t] * m.bone_from_sensor[s].transpose();
        theta = LogSO3(Eigen::Matrix3d(parent_world.transpose() * bone));
      } else if (s >= 0 && t > 0) {
        theta = Eigen::Map<const Eigen::Vector3d>(state->joint_at(t - 1, j));
      } else if (j == 0) {
        theta.setZero();
      } else {
        const PosePriorJoint& pj = prior.joints[j];
        // The prior's mean, not its mean conditioned on the parent: the regression gain is
        // ill-conditioned where the parent barely moves in the training data (CMU's right
        // elbow twist: gains of 5), so a forearm twist from the wrist sensor drove an inactive
        // wrist to ~π and the hand 10 cm off (docs/fusion.md, "Status").
        theta = pj.mean;
      }
      Eigen::Map<Eigen::Vector3d>(pose + 3 * j) = theta;
      world[j] = parent_world * ExpSO3(theta);
    }
    Eigen::Map<Eigen::Vector3d>(state->trans_at(t)).setZero();
  }
}

namespace {

void CheckHeadingCovers(const HeadingDrift* heading, int num_sensors, int num_frames) {
  if (heading == nullptr) return;
  std::string problem;
  VIPCAP_CHECK(heading->Check(&problem), "HeadingDrift: ", problem);
  VIPCAP_CHECK((heading->num_sensors() == num_sensors || heading->num_sensors() == 1) &&
                   heading->num_frames == num_frames,
               "HeadingDrift has ", heading->num_sensors(), " sensors and ", heading->num_frames,
               " frames; measurements ", num_sensors, " and ", num_frames,
               " (one row: shared by every sensor)");
}

}  // namespace

int AddOrientationTerms(const KinematicsCache& cache, const SipMeasurements& m,
                        double sigma_rad, BodySequence* state, ceres::Problem* problem,
                        HeadingDrift* heading) {
  const BodySetup& setup = cache.setup();
  CheckHeadingCovers(heading, setup.num_sensors(), m.num_frames);
  int added = 0;
  for (int s = 0; s < setup.num_sensors(); ++s) {
    const bool with_heading = heading != nullptr && heading->Estimated(s);
    // With heading the knots are observed even when the bone's chain has no active joint.
    if (setup.bone_joints[s].empty() && !with_heading) continue;
    for (int t = 0; t < m.num_frames; ++t) {
      if (!m.valid[s][t]) continue;
      HeadingRef ref;
      if (with_heading) ref = MakeHeadingRef(heading, s, t);
      auto* cost = new OrientationCost(&cache, t, s, m.global_from_sensor[s][t],
                                       m.bone_from_sensor[s], sigma_rad,
                                       with_heading ? &ref : nullptr);
      std::vector<double*> blocks;
      for (const KinematicsCache::BlockRef& r : cost->blocks()) {
        blocks.push_back(state->joint_at(r.frame, r.joint));
      }
      for (double* knot : cost->heading_blocks()) blocks.push_back(knot);
      problem->AddResidualBlock(cost, nullptr, blocks);
      ++added;
    }
  }
  return added;
}

int AddAccelerationTerms(const KinematicsCache& cache, const SipMeasurements& m,
                         double sigma_mps2, bool with_translation, BodySequence* state,
                         ceres::Problem* problem, HeadingDrift* heading) {
  const BodySetup& setup = cache.setup();
  CheckHeadingCovers(heading, setup.num_sensors(), m.num_frames);
  int added = 0;
  for (int s = 0; s < setup.num_sensors(); ++s) {
    const bool with_heading = heading != nullptr && heading->Estimated(s);
    if (setup.vertex_joints[s].empty() && !with_translation && !with_heading) continue;
    for (int t = 1; t + 1 < m.num_frames; ++t) {
      if (!m.valid[s][t]) continue;
      HeadingRef ref;
      if (with_heading) ref = MakeHeadingRef(heading, s, t);
      auto* cost = new AccelerationCost(&cache, t, s, m.acc_in_global[s][t], m.rate_hz,
                                        sigma_mps2, with_translation,
                                        with_heading ? &ref : nullptr);
      std::vector<double*> blocks;
      for (const KinematicsCache::BlockRef& r : cost->blocks()) {
        blocks.push_back(r.joint < 0 ? state->trans_at(r.frame) : state->joint_at(r.frame, r.joint));
      }
      for (double* knot : cost->heading_blocks()) blocks.push_back(knot);
      problem->AddResidualBlock(cost, nullptr, blocks);
      ++added;
    }
  }
  return added;
}

int AddPosePriorTerms(const BodySetup& setup, const PosePrior& prior, double weight,
                      double limit_sigma_rad, BodySequence* state, ceres::Problem* problem) {
  VIPCAP_CHECK(prior.num_joints() == kBodyJoints, "prior has ", prior.num_joints(), " joints");
  // Children of the root have no parent gain: their parent block is one shared constant.
  static double zero_block[3] = {0.0, 0.0, 0.0};
  int added = 0;
  for (int t = 0; t < state->num_frames; ++t) {
    for (int j = 1; j < kBodyJoints; ++j) {
      const int p = prior.parents[j];
      const bool parent_matters = p > 0 && !prior.joints[j].parent_gain.isZero(0.0);
      const bool parent_active = parent_matters && setup.active[p];
      if (!setup.active[j] && !parent_active) continue;
      double* child = state->joint_at(t, j);
      double* parent = parent_matters ? state->joint_at(t, p) : zero_block;
      problem->AddResidualBlock(
          PosePriorTerm::Create(prior, j, weight, limit_sigma_rad, setup.active[j]), nullptr,
          child, parent);
      if (!setup.active[j]) problem->SetParameterBlockConstant(child);
      if (!parent_active) problem->SetParameterBlockConstant(parent);
      ++added;
    }
  }
  return added;
}

int AddPoseAccelerationTerms(const BodySetup& setup, double rate_hz, double sigma_radps2,
                             BodySequence* state, ceres::Problem* problem) {
  VIPCAP_CHECK(rate_hz > 0.0 && sigma_radps2 > 0.0, "AddPoseAccelerationTerms: rate ", rate_hz,
               ", sigma ", sigma_radps2);
  int added = 0;
  for (int t = 1; t + 1 < state->num_frames; ++t) {
    for (int j : setup.ActiveJoints()) {
      problem->AddResidualBlock(PoseAccelerationTerm::Create(rate_hz, sigma_radps2), nullptr,
                                state->joint_at(t - 1, j), state->joint_at(t, j),
                                state->joint_at(t + 1, j));
      ++added;
    }
  }
  return added;
}

int AddTranslationSmoothnessTerms(double rate_hz, double sigma_mps, BodySequence* state,
                                  ceres::Problem* problem) {
  int added = 0;
  for (int t = 0; t + 1 < state->num_frames; ++t) {
    problem->AddResidualBlock(TranslationSmoothnessTerm::Create(rate_hz, sigma_mps), nullptr,
                              state->trans_at(t), state->trans_at(t + 1));
    ++added;
  }
  return added;
}

int AddHeadingDriftTerms(double smooth_sigma_rad, double prior_sigma_rad, HeadingDrift* drift,
                         ceres::Problem* problem) {
  VIPCAP_CHECK(drift != nullptr, "AddHeadingDriftTerms: null drift");
  VIPCAP_CHECK(smooth_sigma_rad > 0.0, "smooth_sigma_rad must be > 0, got ", smooth_sigma_rad);
  std::string why;
  VIPCAP_CHECK(drift->Check(&why), "HeadingDrift: ", why);
  int added = 0;
  for (std::vector<double>& k : drift->knots) {
    const int K = static_cast<int>(k.size());
    for (int i = 1; i + 1 < K; ++i) {
      problem->AddResidualBlock(HeadingSmoothnessTerm::Create(smooth_sigma_rad), nullptr,
                                &k[i - 1], &k[i], &k[i + 1]);
      ++added;
    }
    if (prior_sigma_rad > 0.0) {
      for (int i = 0; i < K; ++i) {
        problem->AddResidualBlock(HeadingPriorTerm::Create(prior_sigma_rad), nullptr, &k[i]);
        ++added;
      }
    }
  }
  return added;
}

namespace {

SipPhaseSummary RunPhase(const std::string& name, const BodySetup& setup,
                         const SipMeasurements& m, const PosePrior& prior,
                         const SipOptions& options, bool with_acceleration, int iterations,
                         BodySequence* state) {
  if (options.solver == SipSolver::kBanded) {
    return sip_internal::SolveBandedPhase(name, setup, m, prior, options, with_acceleration,
                                          iterations, state);
  }
  const auto start = std::chrono::steady_clock::now();
  KinematicsCache cache(setup, state, options.num_threads);
  ceres::Problem::Options problem_options;
  problem_options.evaluation_callback = &cache;
  ceres::Problem problem(problem_options);
  // Parameter blocks frame-major, so the natural order is already banded.
  for (int t = 0; t < m.num_frames; ++t) {
    for (int j : setup.ActiveJoints()) problem.AddParameterBlock(state->joint_at(t, j), 3);
    if (with_acceleration && options.estimate_translation) {
      problem.AddParameterBlock(state->trans_at(t), 3);
    }
  }
  AddOrientationTerms(cache, m, options.orientation_sigma_deg * kDegToRad, state, &problem);
  AddPosePriorTerms(setup, prior, options.prior_weight, options.limit_sigma_rad, state, &problem);
  if (with_acceleration) {
    AddAccelerationTerms(cache, m, options.acceleration_sigma_mps2, options.estimate_translation,
                         state, &problem);
    if (options.estimate_translation) {
      AddTranslationSmoothnessTerms(m.rate_hz, options.velocity_sigma_mps, state, &problem);
      problem.SetParameterBlockConstant(state->trans_at(0));
    }
  }
  ceres::Solver::Options solver;
  solver.minimizer_type = ceres::TRUST_REGION;
  solver.trust_region_strategy_type = ceres::LEVENBERG_MARQUARDT;
  solver.linear_solver_type = options.linear_solver;
  solver.preconditioner_type = options.preconditioner;
  solver.sparse_linear_algebra_library_type = ceres::SUITE_SPARSE;
  solver.num_threads = options.num_threads;
  solver.max_num_iterations = iterations;
  solver.logging_type = ceres::SILENT;
  solver.minimizer_progress_to_stdout = false;
  if (options.run_all_iterations) {
    solver.function_tolerance = 0.0;
    solver.gradient_tolerance = 0.0;
    solver.parameter_tolerance = 0.0;
  }
  // Frames in time order (each frame one group; within a frame CAMD picks the order): the
  // elimination follows the band instead of AMD's global choice.
  if (options.frame_ordering) {
    auto ordering = std::make_shared<ceres::ParameterBlockOrdering>();
    for (int t = 0; t < m.num_frames; ++t) {
      for (int j : setup.ActiveJoints()) ordering->AddElementToGroup(state->joint_at(t, j), t);
      if (with_acceleration && options.estimate_translation) {
        ordering->AddElementToGroup(state->trans_at(t), t);
      }
    }
    solver.linear_solver_ordering = ordering;
  }
  StderrIterationLog log(name);
  if (options.verbose) solver.callbacks.push_back(&log);
  const double kinematics_before = cache.seconds();
  ceres::Solver::Summary summary;
  ceres::Solve(solver, &problem, &summary);
  SipPhaseSummary phase;
  phase.name = name;
  phase.iterations = summary.num_successful_steps + summary.num_unsuccessful_steps;
  phase.initial_cost = summary.initial_cost;
  phase.final_cost = summary.final_cost;
  phase.total_s = Seconds(start);
  phase.kinematics_s = cache.seconds() - kinematics_before;
  phase.residual_s = summary.residual_evaluation_time_in_seconds;
  phase.jacobian_s = summary.jacobian_evaluation_time_in_seconds;
  phase.linear_solver_s = summary.linear_solver_time_in_seconds;
  phase.preprocessor_s = summary.preprocessor_time_in_seconds;
  phase.termination = summary.message;
  phase.num_parameters = summary.num_effective_parameters;
  phase.num_residuals = summary.num_residuals;
  if (summary.termination_type == ceres::FAILURE) {
    throw Error(StrCat(name, ": Ceres failed: ", summary.message));
  }
  return phase;
}

}  // namespace

SipSummary SolveSip(const BodySetup& setup, const SipMeasurements& m, const PosePrior& prior,
                    const SipOptions& options, BodySequence* state, bool initialize) {
  std::string problem;
  VIPCAP_CHECK(options.Check(&problem), "SipOptions: ", problem);
  VIPCAP_CHECK(m.Check(setup.num_sensors(), &problem), "SipMeasurements: ", problem);
  std::string prior_problem;
  VIPCAP_CHECK(prior.Check(&prior_problem), "PosePrior: ", prior_problem);
  VIPCAP_CHECK(state->num_frames == m.num_frames, "state has ", state->num_frames,
               " frames, measurements ", m.num_frames);
  SipSummary summary;
  summary.num_frames = m.num_frames;
  summary.num_sensors = setup.num_sensors();
  summary.num_active_joints = setup.num_active();
  const auto start = std::chrono::steady_clock::now();
  if (initialize) InitializeFromOrientations(setup, m, prior, state);
  summary.setup_s = Seconds(start);
  if (options.mode == SipMode::kSop) {
    summary.phases.push_back(
        RunPhase("sop", setup, m, prior, options, false, options.iterations, state));
  } else {
    if (options.sop_iterations > 0) {
      summary.phases.push_back(
          RunPhase("sop", setup, m, prior, options, false, options.sop_iterations, state));
    }
    summary.phases.push_back(
        RunPhase("sip", setup, m, prior, options, true, options.iterations, state));
  }
  return summary;
}

}  // namespace vipcap

namespace vipcap {

SipMeasurements MeasurementsFromImu(const std::vector<const ImuSensorData*>& sensors,
                                    const std::vector<SensorCalibration>& calibration,
                                    double gravity_mps2) {
  VIPCAP_CHECK(!sensors.empty() && sensors.size() == calibration.size(),
               "MeasurementsFromImu: ", sensors.size(), " sensors, ", calibration.size(),
               " calibrations");
  const ImuSensorData& first = *sensors[0];
  const int N = first.num_samples();
  VIPCAP_CHECK(N >= 3, "sensor '", first.name, "' has ", N, " samples; SIP needs >= 3");
  SipMeasurements m;
  m.num_frames = N;
  m.rate_hz = (N - 1) / (first.time_s.back() - first.time_s.front());
  const Eigen::Vector3d g(0.0, -gravity_mps2, 0.0);
  for (size_t s = 0; s < sensors.size(); ++s) {
    const ImuSensorData& d = *sensors[s];
    if (d.num_samples() != N) {
      throw Error(StrCat("sensor '", d.name, "' has ", d.num_samples(), " samples, sensor '",
                         first.name, "' ", N, ": resample them onto one clock first"));
    }
    for (int t = 0; t < N; ++t) {
      if (std::abs(d.time_s[t] - first.time_s[t]) > 1e-6) {
        throw Error(StrCat("sensor '", d.name, "' sample ", t, " is at ", d.time_s[t],
                           " s, sensor '", first.name, "' at ", first.time_s[t],
                           " s: resample them onto one clock first"));
      }
    }
    const SensorCalibration& c = calibration[s];
    m.bone_from_sensor.push_back(c.bone_from_sensor);
    std::vector<Eigen::Matrix3d> R(N);
    std::vector<Eigen::Vector3d> a(N, Eigen::Vector3d::Zero());
    std::vector<bool> valid(N, false);
    for (int t = 0; t < N; ++t) {
      if (!d.valid[t]) {
        R[t].setIdentity();
        continue;
      }
      R[t] = c.global_from_inertial * d.inertial_from_sensor[t].normalized().toRotationMatrix();
      a[t] = R[t] * (d.acc_in_sensor[t] - c.acc_bias_in_sensor) + g;
      valid[t] = R[t].allFinite() && a[t].allFinite();
    }
    m.global_from_sensor.push_back(std::move(R));
    m.acc_in_global.push_back(std::move(a));
    m.valid.push_back(std::move(valid));
  }
  return m;
}

}  // namespace vipcap
