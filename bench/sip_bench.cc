// SIP speed (issue 4): 250, 1000 and 4000 frames, 6 sensors, exactly 20 Levenberg–Marquardt
// iterations of the full SIP energy (orientation + acceleration + prior + limits + translation
// smoothness), started from the SOP solution (computed once, outside the timing).
// Data: `vipcap synth` IMUs of builtin:walk at 60 Hz with the realistic profile, calibrated with
// the generator's own (true) calibration. The seed's single-core MATLAB SIP took 384 s for
// 1000 frames × 20 iterations; the counters give the split (s) of one solve:
//   kinematics  forward kinematics + hand-derived Jacobians (the evaluation callback)
//   jacobians   Ceres residual+Jacobian evaluations (includes kinematics)
//   residuals   Ceres residual-only evaluations (includes kinematics)
//   linear      Ceres linear solver (forming JᵀJ + sparse Cholesky)
//   seed_ratio  384 s / this solve's time, scaled to 1000 frames
// BM_SipCeres is the same solve through ceres::Solve (SPARSE_NORMAL_CHOLESKY with SuiteSparse)
// and BM_Sop the orientation-only solve (20 iterations) for comparison.
// Run: build/bench/vipcap_bench_sip (make bench runs every benchmark).
#include <benchmark/benchmark.h>

#include <map>
#include <memory>

#include "body/builtin_model.h"
#include "datasets/synth/synth.h"
#include "inertial/sip.h"

namespace vipcap {
namespace {

struct Case {
  BodySetup setup;
  SipMeasurements measurements;
  BodySequence sop;  // SOP solution: SIP's start
};

const Case& GetCase(int frames) {
  static std::map<int, std::unique_ptr<Case>> cases;
  auto it = cases.find(frames);
  if (it != cases.end()) return *it->second;
  SynthOptions o;
  o.motion = "builtin:walk";
  o.seconds = (frames - 0.5) / 60.0;
  o.imu_rate_hz = 60.0;
  o.video = false;
  o.validation_sensors = false;
  o.noise = MakeNoiseProfile(SynthProfile::kRealistic);
  const SynthCapture capture = SynthesizeCapture(o);
  const SynthPerson& person = capture.persons[0];
  auto c = std::make_unique<Case>();
  std::vector<BodySensor> sensors;
  std::vector<const ImuSensorData*> data;
  std::vector<SensorCalibration> calibration;
  for (size_t s = 0; s < person.sensors.size(); ++s) {
    const SynthSensor& ss = person.sensors[s];
    sensors.push_back({ss.spec.name, ss.spec.bone, ss.site_vertex});
    data.push_back(&person.imu.sensors[s]);
    SensorCalibration cal;
    cal.global_from_inertial = ss.global_from_inertial;
    cal.bone_from_sensor = ss.bone_from_sensor;
    cal.acc_bias_in_sensor = ss.acc_bias_in_sensor;
    calibration.push_back(cal);
  }
  std::vector<double> betas(person.betas.data(), person.betas.data() + person.betas.size());
  c->setup = MakeBodySetup(BuiltinBodyModel(), betas, sensors);
  c->measurements = MeasurementsFromImu(data, calibration);
  c->sop = BodySequence(c->measurements.num_frames);
  SipOptions sop;
  sop.mode = SipMode::kSop;
  sop.iterations = 20;
  SolveSip(c->setup, c->measurements, DefaultPosePrior(), sop, &c->sop);
  return *(cases[frames] = std::move(c));
}

void Report(benchmark::State& state, const SipSummary& summary, int frames) {
  const SipPhaseSummary& p = summary.phases.back();
  state.counters["frames"] = frames;
  state.counters["iterations"] = p.iterations;
  state.counters["kinematics"] = p.kinematics_s;
  state.counters["jacobians"] = p.jacobian_s;
  state.counters["residuals"] = p.residual_s;
  state.counters["linear"] = p.linear_solver_s;
  state.counters["preprocess"] = p.preprocessor_s;
  state.counters["total"] = p.total_s;
  state.counters["seed_ratio"] = 384.0 / (p.total_s * 1000.0 / frames);
  state.counters["cost_ratio"] = p.final_cost / p.initial_cost;
}

// 20 SIP iterations from the precomputed SOP solution with the given normal-equation strategy.
void RunSip(benchmark::State& state, SipSolver solver) {
  const int frames = static_cast<int>(state.range(0));
  const Case& c = GetCase(frames);
  SipOptions options;
  options.mode = SipMode::kSip;
  options.solver = solver;
  options.sop_iterations = 0;  // start from the precomputed SOP solution
  options.iterations = 20;
  options.run_all_iterations = true;
  SipSummary summary;
  for (auto _ : state) {
    BodySequence s = c.sop;
    summary = SolveSip(c.setup, c.measurements, DefaultPosePrior(), options, &s, false);
  }
  Report(state, summary, frames);
}

void BM_Sip(benchmark::State& state) { RunSip(state, SipSolver::kBanded); }

// The same solve with ceres::Solve (SPARSE_NORMAL_CHOLESKY, SuiteSparse): the reference.
void BM_SipCeres(benchmark::State& state) { RunSip(state, SipSolver::kCeres); }

void BM_Sop(benchmark::State& state) {
  const int frames = static_cast<int>(state.range(0));
  const Case& c = GetCase(frames);
  SipOptions options;
  options.mode = SipMode::kSop;
  options.iterations = 20;
  options.run_all_iterations = true;
  SipSummary summary;
  for (auto _ : state) {
    BodySequence s(c.measurements.num_frames);
    summary = SolveSip(c.setup, c.measurements, DefaultPosePrior(), options, &s, true);
  }
  Report(state, summary, frames);
}

BENCHMARK(BM_Sip)->Arg(250)->Arg(1000)->Arg(4000)->Iterations(1)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_SipCeres)->Arg(250)->Arg(1000)->Iterations(1)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_Sop)->Arg(1000)->Iterations(1)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace
}  // namespace vipcap
