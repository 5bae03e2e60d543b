#include "pipeline/sip_accuracy.h"

#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <sstream>
#include <unistd.h>

#include "body/builtin_model.h"
#include "core/error.h"
#include "core/progress.h"
#include "core/rotation.h"
#include "datasets/mocap/bvh.h"
#include "datasets/formats/capture.h"
#include "datasets/mocap/retarget.h"
#include "datasets/synth/synth.h"
#include "inertial/body_kinematics.h"
#include "inertial/pose_prior.h"
#include "pipeline/heading_stage.h"
#include "pipeline/inertial_stage.h"

namespace vipcap {
namespace {

namespace fs = std::filesystem;

std::vector<std::vector<double>> PriorPoses(const std::string& bvh_path) {
  RetargetOptions options;
  options.target_rest_joints = BuiltinDesignJoints();
  const Motion motion = ResampleMotion(RetargetBvh(ReadBvh(bvh_path), options), 30.0);
  std::vector<std::vector<double>> poses;
  for (int i = 0; i < motion.num_frames(); ++i) {
    poses.emplace_back(motion.poses.row(i).data(), motion.poses.row(i).data() + 72);
  }
  return poses;
}

struct SiteErrors {
  double angle_deg = 0.0, position_cm = 0.0;
  int n = 0;
};

}  // namespace

namespace {

// A prior fitted on every motion but motions[skip] (skip ≥ size: all), written to `path`.
std::string FitAndWritePrior(const std::vector<std::string>& motions, size_t skip, std::string source,
                             const std::string& path) {
  std::vector<std::vector<double>> poses;
  for (size_t g = 0; g < motions.size(); ++g) {
    if (g == skip) continue;
    std::vector<std::vector<double>> more = PriorPoses(motions[g]);
    poses.insert(poses.end(), more.begin(), more.end());
    source += " " + fs::path(motions[g]).filename().string();
  }
  const std::vector<int> parents(SmplParents().begin(), SmplParents().end());
  WritePosePrior(path, FitPosePrior(poses, parents, source));
  return path;
}

}  // namespace

std::string WriteLeaveOneOutPrior(const std::vector<std::string>& motions, size_t skip,
                                  const std::string& folder) {
  VIPCAP_CHECK(skip < motions.size() && motions.size() >= 2, "leave-one-out needs 2+ motions");
  const std::string name = fs::path(motions[skip]).filename().string();
  return FitAndWritePrior(motions, skip, "leave-one-out prior without " + name + ":",
                          (fs::path(folder) / StrCat("prior_without_", name, ".json")).string());
}

std::string WriteMotionsPrior(const std::vector<std::string>& motions, const std::string& folder) {
  VIPCAP_CHECK(!motions.empty(), "a prior needs 1+ motions");
  return FitAndWritePrior(motions, motions.size(), "prior fitted on:",
                          (fs::path(folder) / "prior_all_motions.json").string());
}

bool SipAccuracyOptions::Check(std::string* problem) const {
  auto fail = [&](const std::string& what) {
    if (problem != nullptr) *problem = what;
    return false;
  };
  if (motions.empty()) return fail("no motion files");
  if (leave_one_out && motions.size() < 2) {
    return fail("leave-one-out priors need at least 2 motion files");
  }
  SynthProfile p;
  if (!ParseSynthProfile(profile, &p)) return fail(StrCat("unknown profile '", profile, "'"));
  if (seconds < 0.0) return fail("seconds must be >= 0");
  if (iterations < 1) return fail("iterations must be >= 1");
  if (!(calibration_still_s >= 0.3)) return fail("calibration_still_s must be >= 0.3 (s)");
  return true;
}

namespace {

// One capture of the bench with what its evaluation needs.
struct BenchCapture {
  SynthCapture synth;
  Capture capture;
  std::vector<BodySensor> sites;  // every sensor (tracking and validation) as an evaluation site
  std::vector<bool> is_tracking;
  BodySetup eval_setup;
};

BenchCapture MakeBenchCapture(const SipAccuracyOptions& options, const std::string& motion,
                              const std::string& folder) {
  SynthProfile profile;
  ParseSynthProfile(options.profile, &profile);
  SynthOptions so;
  so.motion = motion;
  so.seconds = options.seconds;
  so.video = false;
  so.validation_sensors = true;
  so.seed = options.seed;
  so.noise = MakeNoiseProfile(profile);
  // The SIP setup: one magnetometer-synced inertial frame (2° spread), a still T-pose first,
  // declared as the back sensor's z pointing forward (synth's RoutineDeclaration).
  so.calibration_still_s = options.calibration_still_s;
  so.shared_inertial_heading = true;
  BenchCapture b{SynthesizeCapture(so), Capture(), {}, {}, BodySetup()};
  fs::remove_all(folder);
  WriteSynthCapture(b.synth, folder);
  b.capture = ReadCapture(folder);
  const SynthPerson& person = b.synth.persons[0];
  for (const SynthSensor& s : person.sensors) {
    b.sites.push_back({s.spec.name, s.spec.bone, s.site_vertex});
    b.is_tracking.push_back(s.spec.role == SensorRole::kTracking);
  }
  std::vector<double> betas(person.betas.data(), person.betas.data() + person.betas.size());
  b.eval_setup = MakeBodySetup(BuiltinBodyModel(), betas, b.sites);
  return b;
}

// The IMU-only gauge: the estimate's world is the declared pose's facing, the reference's the
// motion's; one rotation about gravity for the whole take (the circular mean of the root's yaw
// difference) maps one onto the other. ≈ 0 with the reference calibration.
double GaugeYaw(const std::vector<FrameKinematics>& est, const std::vector<FrameKinematics>& ref) {
  double sx = 0.0, sz = 0.0;
  for (size_t i = 0; i < est.size(); ++i) {
    const Eigen::Matrix3d d = ref[i].world_rotation[0] * est[i].world_rotation[0].transpose();
    const Eigen::Vector3d z = d.col(2);  // where the estimate's +z goes
    sx += z.x();
    sz += z.z();
  }
  return std::atan2(sx, sz);
}

SipAccuracyRow EvaluateSipRun(const BenchCapture& b, const InertialStageOutput& out) {
  const SynthPerson& person = b.synth.persons[0];
  const Result& r = out.result;
  const int M = r.num_frames_60Hz();
  const int offset = static_cast<int>(std::lround(out.first_frame_time_s * person.motion.fps));
  const int routine = static_cast<int>(std::lround(b.synth.routine_s * person.motion.fps));
  std::vector<FrameKinematics> est, ref;
  for (int i = 0; i < M; ++i) {
    const int k = offset + i;
    if (k < routine || k >= person.motion.num_frames()) continue;  // the motion, not the routine
    if (!r.frame_valid.empty() && !r.frame_valid[0].empty() &&
        static_cast<int>(r.frame_valid[0].size()) == M && !r.frame_valid[0][i]) {
      continue;
    }
    est.emplace_back();
    ref.emplace_back();
    ComputeFrameKinematics(b.eval_setup, r.poses_60Hz[0].row(i).data(), r.trans_60Hz[0].row(i).data(),
                           false, &est.back());
    ComputeFrameKinematics(b.eval_setup, person.motion.poses.row(k).data(),
                           person.motion.trans.row(k).data(), false, &ref.back());
  }
  const Eigen::Matrix3d gauge = Eigen::AngleAxisd(GaugeYaw(est, ref), Eigen::Vector3d::UnitY()).toRotationMatrix();
  SiteErrors tracking, validation;
  std::vector<double> per_sensor(b.sites.size(), 0.0);
  for (size_t i = 0; i < est.size(); ++i) {
    for (size_t s = 0; s < b.sites.size(); ++s) {
      const int bone = b.sites[s].bone;
      const double angle =
          LogSO3(Eigen::Matrix3d((gauge * est[i].world_rotation[bone]).transpose() * ref[i].world_rotation[bone])).norm();
      const double dist = (gauge * (est[i].sites[s].position - est[i].joint_position[0]) -
                           (ref[i].sites[s].position - ref[i].joint_position[0])).norm();
      per_sensor[s] += angle;
      SiteErrors& e = b.is_tracking[s] ? tracking : validation;
      e.angle_deg += angle * 180.0 / rotation_internal::kPi;
      e.position_cm += 100.0 * dist;
      ++e.n;
    }
  }
  SipAccuracyRow row;
  row.frames = static_cast<int>(est.size());
  for (size_t s = 0; s < b.sites.size(); ++s) {
    row.sensor_angle_deg.emplace_back(
        b.sites[s].name, per_sensor[s] / std::max(1, row.frames) * 180.0 / rotation_internal::kPi);
  }
  row.tracking_angle_deg = tracking.angle_deg / std::max(1, tracking.n);
  row.tracking_position_cm = tracking.position_cm / std::max(1, tracking.n);
  row.validation_angle_deg = validation.angle_deg / std::max(1, validation.n);
  row.validation_position_cm = validation.position_cm / std::max(1, validation.n);
  double calibration = 0.0;
  int calibrated = 0;
  for (const SynthSensor& truth : person.sensors) {
    const SensorCalibration* c = out.calibration.Find(truth.spec.name);
    if (c == nullptr) continue;
    calibration += LogSO3(Eigen::Matrix3d(c->bone_from_sensor.transpose() * truth.bone_from_sensor)).norm();
    ++calibrated;
  }
  row.calibration_deg = calibration / std::max(1, calibrated) * 180.0 / rotation_internal::kPi;
  for (const SipPhaseSummary& p : out.summary.phases) row.solve_s += p.total_s;
  return row;
}

InertialStageOptions StageOptions(const SipAccuracyOptions& options, const Capture& capture,
                                  SipMode mode, const std::string& prior, bool reference) {
  InertialStageOptions stage;
  if (!reference) ApplyDeclaredCalibration(capture, 0, &stage.calibration);
  stage.calibration_source = reference ? CalibrationSource::kCaptureReference : CalibrationSource::kDeclared;
  stage.sip.mode = mode;
  stage.sip.iterations = options.iterations;
  stage.sip.sop_iterations = options.iterations;
  stage.prior = prior;
  stage.calibration.estimate_acc_bias = options.estimate_acc_bias;
  if (options.orientation_sigma_deg > 0.0) stage.sip.orientation_sigma_deg = options.orientation_sigma_deg;
  if (options.acceleration_sigma_mps2 > 0.0) stage.sip.acceleration_sigma_mps2 = options.acceleration_sigma_mps2;
  if (options.prior_weight >= 0.0) stage.sip.prior_weight = options.prior_weight;
  return stage;
}

// Means over motions, per calibration and mode.
void AddMeans(std::vector<SipAccuracyRow>* rows) {
  const std::vector<SipAccuracyRow> motions = *rows;
  for (const char* calibration : {kSipBenchDeclared, kSipBenchReference}) {
    for (const char* mode : {"sop", "sip"}) {
      SipAccuracyRow mean;
      mean.motion = "mean";
      mean.mode = mode;
      mean.calibration = calibration;
      int n = 0;
      for (const SipAccuracyRow& r : motions) {
        if (r.mode != mode || r.calibration != calibration) continue;
        mean.frames += r.frames;
        mean.tracking_angle_deg += r.tracking_angle_deg;
        mean.tracking_position_cm += r.tracking_position_cm;
        mean.validation_angle_deg += r.validation_angle_deg;
        mean.validation_position_cm += r.validation_position_cm;
        mean.solve_s += r.solve_s;
        mean.calibration_deg += r.calibration_deg;
        ++n;
      }
      if (n == 0) continue;
      for (double* v : {&mean.tracking_angle_deg, &mean.tracking_position_cm, &mean.validation_angle_deg,
                        &mean.validation_position_cm, &mean.solve_s, &mean.calibration_deg}) {
        *v /= n;
      }
      rows->push_back(mean);
    }
  }
}

}  // namespace

std::vector<SipAccuracyRow> RunSipAccuracy(const SipAccuracyOptions& options, bool quiet) {
  std::string problem;
  if (!options.Check(&problem)) throw Error(StrCat("sip-accuracy: ", problem));
  const fs::path work = options.work_folder.empty()
                            ? fs::temp_directory_path() / StrCat("vipcap_sip_accuracy_", ::getpid())
                            : fs::path(options.work_folder);
  fs::create_directories(work);
  std::vector<SipAccuracyRow> rows;
  Progress progress("sip-accuracy", static_cast<int>(options.motions.size()), quiet, "motion");
  for (size_t f = 0; f < options.motions.size(); ++f) {
    const std::string& path = options.motions[f];
    const std::string name = fs::path(path).filename().string();
    const std::string prior = options.leave_one_out
                                  ? WriteLeaveOneOutPrior(options.motions, f, work.string())
                                  : std::string("default");
    const BenchCapture b = MakeBenchCapture(options, path, (work / StrCat("capture_", name)).string());
    for (bool reference : {false, true}) {
      if (reference && !options.reference_rows) continue;
      for (SipMode mode : {SipMode::kSop, SipMode::kSip}) {
        const InertialStageOutput out =
            RunInertialStage(b.capture, "", StageOptions(options, b.capture, mode, prior, reference), true);
        SipAccuracyRow row = EvaluateSipRun(b, out);
        row.motion = name;
        row.mode = SipModeName(mode);
        row.calibration = reference ? kSipBenchReference : kSipBenchDeclared;
        rows.push_back(row);
      }
    }
    progress.Update(static_cast<int>(f + 1));
  }
  progress.Finish();
  if (options.work_folder.empty()) fs::remove_all(work);
  AddMeans(&rows);
  return rows;
}

std::string FormatSipAccuracyTable(const std::vector<SipAccuracyRow>& rows,
                                   const SipAccuracyOptions& options) {
  std::ostringstream out;
  out << "| motion | calibration | mode | frames | tracking angle (deg) | tracking position (cm) | "
         "validation angle (deg) | validation position (cm) | bone-from-sensor error (deg) | solve (s) |\n"
      << "|---|---|---|---:|---:|---:|---:|---:|---:|---:|\n";
  char line[512];
  for (const SipAccuracyRow& r : rows) {
    std::snprintf(line, sizeof(line),
                  "| %s | %s | %s | %d | %.2f | %.2f | %.2f | %.2f | %.2f | %.2f |\n",
                  r.motion.c_str(), r.calibration.c_str(), r.mode.c_str(), r.frames, r.tracking_angle_deg,
                  r.tracking_position_cm, r.validation_angle_deg, r.validation_position_cm,
                  r.calibration_deg, r.solve_s);
    out << line;
  }
  // Per sensor (bone orientation error, deg), motions × modes.
  if (!rows.empty() && !rows[0].sensor_angle_deg.empty()) {
    out << "\n| motion | calibration | mode |";
    for (const auto& [sensor, angle] : rows[0].sensor_angle_deg) out << " " << sensor << " (deg) |";
    out << "\n|---|---|---|";
    for (size_t i = 0; i < rows[0].sensor_angle_deg.size(); ++i) out << "---:|";
    out << "\n";
    for (const SipAccuracyRow& r : rows) {
      if (r.sensor_angle_deg.empty()) continue;
      out << "| " << r.motion << " | " << r.calibration << " | " << r.mode << " |";
      for (const auto& [sensor, angle] : r.sensor_angle_deg) {
        std::snprintf(line, sizeof(line), " %.2f |", angle);
        out << line;
      }
      out << "\n";
    }
  }
  out << "\nprofile " << options.profile << ", seed " << options.seed << ", "
      << options.iterations << " LM iterations per phase, prior "
      << (options.leave_one_out ? "leave-one-out (fitted on the other motions)" : "default")
      << "; the motion after a " << options.calibration_still_s << " s still T-pose (+ 1 s blend), "
         "one magnetometer-synced inertial frame (2 deg spread); positions relative to the root "
         "joint, after one rotation about gravity per take (IMU-only: the world's heading is a "
         "gauge). \"" << kSipBenchDeclared << "\": the T-pose and the back sensor's z declared "
         "forward (capture.json; its strap's mounting offset makes that as wrong as a real "
         "one's). \"" << kSipBenchReference << "\": the first 2 s of the reference motion — an "
         "upper bound, not an estimate.\n";
  return out.str();
}

}  // namespace vipcap
