#include "pipeline/vision_accuracy.h"

#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <limits>
#include <sstream>

#include <Eigen/Geometry>
#include <nlohmann/json.hpp>

#include "core/error.h"
#include "core/file_util.h"
#include "core/progress.h"
#include "core/similarity.h"
#include "datasets/formats/capture.h"
#include "datasets/eval/evaluation.h"
#include "datasets/formats/openpose.h"
#include "pipeline/associate_stage.h"
#include "pipeline/camera_stage.h"
#include "pipeline/heading_stage.h"
#include "pipeline/inertial_stage.h"
#include "vision/camera_smoothing.h"
#include "vision/colmap_runner.h"

namespace vipcap {
namespace {

namespace fs = std::filesystem;
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kRadToDeg = 180.0 / 3.14159265358979323846;


TrajectoryErrorMetrics NaNMetrics(int frames, const std::string& note) {
  TrajectoryErrorMetrics m;
  m.frames = frames;
  m.ate_rmse_m = m.ate_max_m = m.rotation_rmse_deg = m.rotation_max_deg = m.scale = kNaN;
  m.note = note;
  return m;
}

// COCO-18 left/right mirror: nose, neck, R/L shoulder–elbow–wrist, R/L hip–knee–ankle, eyes, ears.
constexpr int kCocoMirror[kCoco18NumKeypoints] = {0,  1,  5,  6,  7,  2,  3,  4,  11,
                                                  12, 13, 8,  9,  10, 15, 14, 17, 16};

// Median over keypoints both have of |detection − clean|; the smaller of direct and mirrored.
double MedianDistance(const KeypointMatrix& coco, const Pw3dKeypoints& clean) {
  double best = std::numeric_limits<double>::infinity();
  for (const bool mirrored : {false, true}) {
    std::vector<double> d;
    for (int c = 0; c < kCoco18NumKeypoints; ++c) {
      const int k = mirrored ? kCocoMirror[c] : c;
      if (!(coco(c, 2) > 0.0) || !(clean(2, k) > 0.0)) continue;
      d.push_back((coco.row(c).head<2>().transpose() - clean.block<2, 1>(0, k)).norm());
    }
    if (d.size() < 3) continue;
    std::nth_element(d.begin(), d.begin() + d.size() / 2, d.end());
    best = std::min(best, d[d.size() / 2]);
  }
  return best;
}

std::string CaptureLabel(const SynthCapture& s) {
  std::ostringstream out;
  out << s.options.seconds << " s, " << s.num_video_frames() << " frames, "
      << s.options.image_width << "x" << s.options.image_height;
  return out.str();
}

double Seconds(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

TrajectoryRow ScoreTrajectory(const std::string& method, const SynthCapture& synth,
                              const CameraTrajectoryFile& t, double target_m, double target_deg) {
  TrajectoryRow row;
  row.method = method;
  row.capture = CaptureLabel(synth);
  row.frames = t.num_frames();
  row.valid = t.num_valid();
  row.unaligned = TrajectoryError(t.cam_from_world, t.valid, synth.cam_from_world,
                                  TrajectoryAlignment::kNone);
  row.sim3 = TrajectoryError(t.cam_from_world, t.valid, synth.cam_from_world,
                             TrajectoryAlignment::kSim3);
  row.target_m = target_m;
  row.target_deg = target_deg;
  row.met = row.sim3.ate_rmse_m <= target_m && row.sim3.rotation_rmse_deg <= target_deg;
  return row;
}

// routine_s: the wearers' still T-pose first (s; the main capture's SIP calibrates from it).
SynthOptions MakeSynthOptions(const VisionAccuracyOptions& o, double seconds, double routine_s = 0.0) {
  SynthOptions so;
  so.calibration_still_s = routine_s;
  so.motion = o.motion;
  so.people = o.people;
  so.bystanders = o.bystanders;
  SynthProfile profile;
  ParseSynthProfile(o.profile, &profile);
  so.noise = MakeNoiseProfile(profile);
  so.seed = o.seed;
  so.seconds = seconds;
  so.video_rate_hz = o.video_rate_hz;
  so.image_width = o.image_width;
  so.image_height = o.image_height;
  so.validation_sensors = false;
  return so;
}

// The generator's camera as a trajectory file (where the bench's own camera failed).
CameraTrajectoryFile SynthTrajectory(const SynthCapture& synth) {
  CameraTrajectoryFile t;
  t.method = "reference";
  t.image_width = synth.intrinsics.image_width;
  t.image_height = synth.intrinsics.image_height;
  t.camera_matrix = synth.intrinsics.camera_matrix;
  t.cam_from_world = synth.cam_from_world;
  t.valid.assign(synth.cam_from_world.size(), true);
  t.rms_px.assign(synth.cam_from_world.size(), std::numeric_limits<double>::quiet_NaN());
  t.num_tags.assign(synth.cam_from_world.size(), 0);
  return t;
}

// SIP per wearer for the association: the declared T-pose and the headings from the video (on
// `heading_camera`: the AprilTag one, the reference only where AprilTag failed) — no reference
// in the estimate; or, with options.reference_calibration, the reference's first 2 s (an upper
// bound). `keep_folder` non-empty: the SIP results are written there.
std::vector<WearerJoints> SipWearers(const VisionAccuracyOptions& options, const Capture& capture,
                                     const SynthCapture& synth, const CameraTrajectoryFile& heading_camera,
                                     const std::string& keep_folder, bool quiet) {
  const std::vector<PersonHeadingEstimate> headings =
      options.reference_calibration
          ? std::vector<PersonHeadingEstimate>()
          : EstimateVideoHeadings(capture, PersonsWithVideoHeading(capture), heading_camera,
                                  ReadCaptureDetections(capture), AssociateStageOptions(),
                                  HeadingStageOptions(), true);
  VIPCAP_CHECK(options.reference_calibration || headings.size() == capture.persons.size(),
               "vision-accuracy: headings for ", headings.size(), " of ", capture.persons.size(),
               " wearers");
  std::vector<WearerJoints> wearers;
  for (size_t i = 0; i < capture.persons.size(); ++i) {
    const CapturePerson& p = capture.persons[i];
    Progress::Message("vision-accuracy", "SIP for " + p.id, quiet);
    InertialStageOptions sip;
    if (options.reference_calibration) {
      sip.calibration_source = CalibrationSource::kCaptureReference;
    } else {
      sip.calibration_source = CalibrationSource::kDeclared;
      ApplyHeadingEstimate(capture, static_cast<int>(i), headings[i], &sip.calibration);
    }
    sip.sip.iterations = options.sip_iterations;
    sip.sip.sop_iterations = options.sip_iterations;
    const InertialStageOutput stage = RunInertialStage(capture, p.id, sip, true);
    if (!keep_folder.empty()) {
      WriteResult((fs::path(keep_folder) / StrCat("sip_", p.id, ".npz")).string(), stage.result);
    }
    wearers.push_back(WearerJointsFromResult(stage.result, p.id, synth.num_video_frames(),
                                             "SIP result of " + p.id));
  }
  return wearers;
}

}  // namespace

TrajectoryErrorMetrics TrajectoryError(const std::vector<Eigen::Matrix4d>& estimate,
                                       const std::vector<bool>& valid,
                                       const std::vector<Eigen::Matrix4d>& reference,
                                       TrajectoryAlignment alignment) {
  VIPCAP_CHECK(valid.empty() || valid.size() == estimate.size(), "valid has ", valid.size(),
               " entries for ", estimate.size(), " poses");
  VIPCAP_CHECK(reference.size() >= estimate.size(), "reference has ", reference.size(),
               " poses for ", estimate.size());
  std::vector<int> frames;
  for (size_t f = 0; f < estimate.size(); ++f) {
    if ((valid.empty() || valid[f]) && estimate[f].allFinite() && reference[f].allFinite()) {
      frames.push_back(static_cast<int>(f));
    }
  }
  const int n = static_cast<int>(frames.size());
  if (n == 0) return NaNMetrics(0, "no frame to compare");
  Similarity3 ref_from_est;
  if (alignment == TrajectoryAlignment::kSim3) {
    if (n < 3) return NaNMetrics(n, StrCat("Sim(3) needs >= 3 frames, ", n, " valid"));
    // The evaluation's alignment (datasets/eval/evaluation.h): Umeyama, or the orientations' rotation
    // when the centres are (nearly) collinear.
    std::vector<Eigen::Matrix4d> est, ref;
    for (const int f : frames) {
      est.push_back(estimate[f]);
      ref.push_back(reference[f]);
    }
    const CameraTrajectoryMetrics fit = CameraTrajectoryError(
        CameraTrajectoryFromCamFromWorld(est), CameraTrajectoryFromCamFromWorld(ref), true);
    if (!fit.ok) return NaNMetrics(n, "Sim(3) fit failed");
    ref_from_est = fit.reference_from_prediction;
  }
  TrajectoryErrorMetrics m;
  m.frames = n;
  m.scale = ref_from_est.scale;
  double sum_p = 0.0, sum_r = 0.0;
  for (const int f : frames) {
    const double p = (ref_from_est * CameraCentre(estimate[f]) - CameraCentre(reference[f])).norm();
    // Aligned orientation: world_from_cam' = R_S world_from_cam, so cam_from_world' = R R_Sᵀ.
    const Eigen::Matrix3d dR = estimate[f].topLeftCorner<3, 3>() *
                               ref_from_est.rotation.transpose() *
                               reference[f].topLeftCorner<3, 3>().transpose();
    const double r = Eigen::AngleAxisd(Eigen::Quaterniond(dR).normalized()).angle() * kRadToDeg;
    sum_p += p * p;
    sum_r += r * r;
    m.ate_max_m = std::max(m.ate_max_m, p);
    m.rotation_max_deg = std::max(m.rotation_max_deg, r);
  }
  m.ate_rmse_m = std::sqrt(sum_p / n);
  m.rotation_rmse_deg = std::sqrt(sum_r / n);
  return m;
}

std::vector<std::vector<int>> LabelSynthDetections(const SynthCapture& synth,
                                                   double max_median_px) {
  const int N = synth.num_video_frames();
  const int P = static_cast<int>(synth.persons.size());
  const int B = static_cast<int>(synth.bystanders.size());
  VIPCAP_CHECK(static_cast<int>(synth.detections.size()) == N, "detections for ",
               synth.detections.size(), " of ", N, " frames");
  VIPCAP_CHECK(static_cast<int>(synth.reference.poses2d.size()) == P, "reference poses2d for ",
               synth.reference.poses2d.size(), " of ", P, " wearers");
  std::vector<std::vector<int>> labels(N);
  for (int f = 0; f < N; ++f) {
    const auto& people = synth.detections[f].people;
    labels[f].assign(people.size(), -1);
    for (size_t d = 0; d < people.size(); ++d) {
      const KeypointMatrix coco = synth.options.keypoint_format == KeypointFormat::kBody25
                                      ? Body25ToCoco18(people[d].keypoints)
                                      : people[d].keypoints;
      double best = std::numeric_limits<double>::infinity();
      double second = best;
      int best_body = -1;
      for (int q = 0; q < P + B; ++q) {
        const Pw3dKeypoints& clean =
            q < P ? synth.reference.poses2d[q][f] : synth.bystanders[q - P].poses2d[f];
        const double m = MedianDistance(coco, clean);
        if (m < best) {
          second = best;
          best = m;
          best_body = q;
        } else if (m < second) {
          second = m;
        }
      }
      if (best < max_median_px && best < 0.5 * second) labels[f][d] = best_body;
    }
  }
  return labels;
}

double AssociationScore::own_fraction() const {
  return visible_frames > 0 ? static_cast<double>(own_frames) / visible_frames : kNaN;
}

std::vector<AssociationScore> ScoreAssociation(const AssociationFile& association,
                                               const std::vector<std::vector<int>>& labels,
                                               const std::vector<bool>& camera_valid) {
  const int N = association.num_frames;
  VIPCAP_CHECK(static_cast<int>(labels.size()) == N, "labels for ", labels.size(), " of ", N,
               " frames");
  VIPCAP_CHECK(camera_valid.empty() || static_cast<int>(camera_valid.size()) == N,
               "camera_valid has ", camera_valid.size(), " of ", N, " frames");
  const int P = static_cast<int>(association.wearers.size());
  std::vector<AssociationScore> scores;
  for (int w = 0; w < P; ++w) {
    const WearerAssociation& a = association.wearers[w];
    AssociationScore s;
    s.person = a.person;
    for (int f = 0; f < N; ++f) {
      const std::vector<int>& l = labels[f];
      const bool visible = std::find(l.begin(), l.end(), w) != l.end();
      const int got = a.detection[f];
      if (visible) {
        ++s.visible_frames;
        if (!camera_valid.empty() && !camera_valid[f]) ++s.camera_invalid_visible;
        if (got < 0) ++s.unassigned_frames;
      }
      if (got < 0) continue;
      const int owner = got < static_cast<int>(l.size()) ? l[got] : -1;
      if (owner == w) {
        ++s.own_frames;
      } else {
        ++s.wrong_frames;
        if (owner >= P) ++s.bystander_frames;
      }
    }
    scores.push_back(s);
  }
  return scores;
}

bool VisionAccuracyOptions::Check(std::string* problem) const {
  auto fail = [&](const std::string& what) {
    if (problem != nullptr) *problem = what;
    return false;
  };
  SynthProfile p;
  if (!ParseSynthProfile(profile, &p)) return fail(StrCat("unknown profile '", profile, "'"));
  if (people < 1) return fail("people must be >= 1");
  if (bystanders < 0) return fail("bystanders must be >= 0");
  if (!(seconds > 0.0)) return fail("seconds must be > 0");
  if (!(video_rate_hz > 0.0)) return fail("video_rate_hz must be > 0");
  if (image_width < 64 || image_height < 48) return fail("image must be at least 64x48");
  if (association && !apriltag) return fail("association needs the apriltag row (its camera)");
  if (!(colmap_seconds > 0.0)) return fail("colmap_seconds must be > 0");
  if (colmap && colmap_executable.empty()) return fail("colmap_executable is empty");
  if (colmap_threads != -1 && colmap_threads < 1) return fail("colmap_threads must be -1 or >= 1");
  if (sip_iterations < 1) return fail("sip_iterations must be >= 1");
  return true;
}

VisionAccuracyReport RunVisionAccuracy(const VisionAccuracyOptions& options, bool quiet) {
  std::string problem;
  if (!options.Check(&problem)) throw Error(StrCat("vision-accuracy: ", problem));
  const fs::path work = options.work_folder.empty()
                            ? fs::temp_directory_path() /
                                  StrCat("vipcap_vision_accuracy_", ::getpid())
                            : fs::path(options.work_folder);
  fs::create_directories(work);
  const bool keep = !options.work_folder.empty();  // also keep SIP results, labels, associations
  VisionAccuracyReport report;
  constexpr const char* kStage = "vision-accuracy";

  if (options.apriltag) {
    // (a) AprilTag on the main capture.
    Progress::Message(kStage, "synthesising the main capture", quiet);
    const SynthCapture synth = SynthesizeCapture(MakeSynthOptions(options, options.seconds, 1.0));
    const std::string folder = (work / "capture").string();
    WriteSynthCapture(synth, folder, SynthOverwrite::kReplacePrevious, quiet);
    const Capture capture = ReadCapture(folder);
    // Runs the AprilTag stage; a stage error (no valid frame at all) becomes the row's note.
    const auto apriltag_row = [&](const std::string& method, const CameraStageOptions& o,
                                  CameraStageOutput* out) {
      const auto start = std::chrono::steady_clock::now();
      TrajectoryRow row;
      try {
        *out = RunCameraStage(capture, o, quiet);
        row = ScoreTrajectory(method, synth, out->trajectory, 0.02, 0.5);
        row.note = out->summary.BriefReport();
      } catch (const Error& e) {
        row.method = method;
        row.capture = CaptureLabel(synth);
        row.frames = synth.num_video_frames();
        row.target_m = 0.02;
        row.target_deg = 0.5;
        row.unaligned = row.sim3 = NaNMetrics(0, "AprilTag stage failed");
        row.note = StrCat("failed: ", e.what());
      }
      row.seconds = Seconds(start);
      report.trajectories.push_back(row);
      return row.frames > 0 && row.valid > 0;
    };
    CameraStageOutput camera;
    const bool camera_ok = apriltag_row("apriltag", CameraStageOptions(), &camera);
    if (options.apriltag_without_conditioning) {
      CameraStageOptions o;
      o.board_pose.max_position_std_m = std::numeric_limits<double>::infinity();
      o.board_pose.max_rotation_std_deg = std::numeric_limits<double>::infinity();
      CameraStageOutput unconditioned;
      apriltag_row("apriltag, no conditioning test", o, &unconditioned);
    }

    if (options.association) {
      // (c) SIP per wearer, then the association with two cameras.
      const std::vector<WearerJoints> wearers = SipWearers(
          options, capture, synth, camera_ok ? camera.trajectory : SynthTrajectory(synth),
          keep ? work.string() : std::string(), quiet);
      const std::vector<std::vector<int>> labels = LabelSynthDetections(synth);
      int labelled = 0, unlabelled = 0;
      for (const auto& frame : labels) {
        for (int l : frame) (l >= 0 ? labelled : unlabelled)++;
      }
      if (keep) {
        // labels[f][d] for diagnostics (association.json's detection indices are the same d).
        WriteTextAtomically((work / "labels.json").string(),
                            nlohmann::json({{"labels", labels}}).dump() + "\n");
        if (camera_ok) {
          WriteCameraTrajectory((work / "camera_apriltag.json").string(), camera.trajectory);
        }
      }
      report.detections_note = StrCat(labelled, " detections labelled, ", unlabelled,
                                      " unlabelled (no body within 25 px median or two bodies "
                                      "alike)");
      if (!camera_ok) {
        report.detections_note += "; AprilTag gave no camera: reference-camera rows only (and "
                                  "the headings from the reference camera)";
      }
      for (const bool use_reference : {false, true}) {
        if (!use_reference && !camera_ok) continue;
        AssociationCamera cam;
        cam.camera_matrix = synth.intrinsics.camera_matrix;
        cam.image_width = synth.intrinsics.image_width;
        cam.image_height = synth.intrinsics.image_height;
        if (use_reference) {
          cam.cam_from_world = synth.cam_from_world;
          cam.valid.assign(synth.cam_from_world.size(), true);
        } else {
          cam.cam_from_world = camera.trajectory.cam_from_world;
          cam.valid = camera.trajectory.valid;
        }
        const AssociateStageOutput out = RunAssociation(capture, wearers, cam, {}, true);
        if (keep) {
          WriteAssociation((work / StrCat("association_", use_reference ? "reference" : "apriltag",
                                          ".json")).string(),
                           out.association, &out.summary);
        }
        for (const AssociationScore& s : ScoreAssociation(out.association, labels, cam.valid)) {
          AssociationRow r;
          r.camera = use_reference ? "reference" : "apriltag";
          r.score = s;
          r.met = s.own_fraction() >= 0.99 && s.wrong_frames == 0;
          report.associations.push_back(r);
        }
      }
    }
  }

  // (b) COLMAP on a short capture of its own.
  TrajectoryRow colmap_row;
  colmap_row.method = "colmap";
  colmap_row.target_m = 0.05;
  colmap_row.target_deg = 1.0;
  if (!options.colmap) {
    colmap_row.skipped = true;
    colmap_row.note = "skipped (--no-colmap)";
  } else if (FindExecutable(options.colmap_executable).empty()) {
    colmap_row.skipped = true;
    colmap_row.note = StrCat("skipped: colmap executable '", options.colmap_executable,
                             "' not found");
    Progress::Message(kStage, colmap_row.note, quiet);
  } else {
    Progress::Message(kStage, "synthesising the COLMAP capture", quiet);
    const SynthCapture synth =
        SynthesizeCapture(MakeSynthOptions(options, options.colmap_seconds));
    const std::string folder = (work / "colmap_capture").string();
    WriteSynthCapture(synth, folder, SynthOverwrite::kReplacePrevious, quiet);
    const Capture capture = ReadCapture(folder);
    CameraStageOptions o;
    o.method = CameraMethod::kColmap;
    o.colmap.colmap = options.colmap_executable;
    o.colmap.num_threads = options.colmap_threads;
    o.work_folder = (work / "colmap_work").string();
    fs::remove_all(o.work_folder);
    const auto start = std::chrono::steady_clock::now();
    try {
      const CameraStageOutput out = RunCameraStage(capture, o, quiet);
      colmap_row = ScoreTrajectory("colmap", synth, out.trajectory, 0.05, 1.0);
      colmap_row.note = out.summary.BriefReport();
    } catch (const Error& e) {
      colmap_row.capture = CaptureLabel(synth);
      colmap_row.frames = synth.num_video_frames();
      colmap_row.unaligned = colmap_row.sim3 = NaNMetrics(0, "COLMAP failed");
      colmap_row.note = StrCat("failed: ", e.what());
    }
    colmap_row.seconds = Seconds(start);
  }
  report.trajectories.push_back(colmap_row);
  if (options.work_folder.empty()) fs::remove_all(work);
  return report;
}

namespace {

std::string Num(double v, const char* format) {
  if (!std::isfinite(v)) return "—";
  char buffer[64];
  std::snprintf(buffer, sizeof(buffer), format, v);
  return buffer;
}

nlohmann::json JsonNum(double v) { return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(); }

nlohmann::json MetricsJson(const TrajectoryErrorMetrics& m) {
  return {{"frames", m.frames},
          {"ate_rmse_m", JsonNum(m.ate_rmse_m)},
          {"ate_max_m", JsonNum(m.ate_max_m)},
          {"rotation_rmse_deg", JsonNum(m.rotation_rmse_deg)},
          {"rotation_max_deg", JsonNum(m.rotation_max_deg)},
          {"scale", JsonNum(m.scale)},
          {"note", m.note}};
}

std::string Settings(const VisionAccuracyOptions& o) {
  std::ostringstream out;
  out << "motion " << o.motion << ", profile " << o.profile << ", seed " << o.seed << ", "
      << o.people << " wearers + " << o.bystanders << " bystanders, " << o.image_width << "x"
      << o.image_height << " at " << o.video_rate_hz << " Hz; main capture " << o.seconds
      << " s, COLMAP capture " << o.colmap_seconds << " s; SIP " << o.sip_iterations
      << " LM iterations per phase, calibrated "
      << (o.reference_calibration
              ? "from the reference's first 2 s (an upper bound, not an estimate)."
              : "from the declared T-pose (1 s, first) with the headings from the video (heading "
                "stage on the AprilTag camera): no reference in the estimate.");
  return out.str();
}

}  // namespace

std::string FormatVisionAccuracyTable(const VisionAccuracyReport& report,
                                      const VisionAccuracyOptions& options) {
  std::ostringstream out;
  out << "| method | capture | valid/frames | Sim(3) ATE RMSE / max (cm) | Sim(3) rotation RMSE / "
         "max (deg) | unaligned ATE RMSE / max (cm) | unaligned rotation RMSE / max (deg) | "
         "target | met | time (s) |\n"
      << "|---|---|---:|---:|---:|---:|---:|---|---|---:|\n";
  for (const TrajectoryRow& r : report.trajectories) {
    if (r.skipped) {
      out << "| " << r.method << " | — | — | — | — | — | — | " << Num(100 * r.target_m, "%.0f")
          << " cm / " << Num(r.target_deg, "%.1f") << "° | " << r.note << " | — |\n";
      continue;
    }
    out << "| " << r.method << " | " << r.capture << " | " << r.valid << "/" << r.frames << " | "
        << Num(100 * r.sim3.ate_rmse_m, "%.2f") << " / " << Num(100 * r.sim3.ate_max_m, "%.2f")
        << " | " << Num(r.sim3.rotation_rmse_deg, "%.3f") << " / "
        << Num(r.sim3.rotation_max_deg, "%.3f") << " | "
        << Num(100 * r.unaligned.ate_rmse_m, "%.2f") << " / "
        << Num(100 * r.unaligned.ate_max_m, "%.2f") << " | "
        << Num(r.unaligned.rotation_rmse_deg, "%.3f") << " / "
        << Num(r.unaligned.rotation_max_deg, "%.3f") << " | " << Num(100 * r.target_m, "%.0f")
        << " cm / " << Num(r.target_deg, "%.1f") << "° | " << (r.met ? "yes" : "**no**")
        << " | " << Num(r.seconds, "%.0f") << " |\n";
  }
  if (!report.associations.empty()) {
    out << "\n| camera | wearer | visible frames | own detection | own (%) | wrong | of which "
           "bystander | unassigned visible | visible with invalid camera | met (≥ 99 %, 0 "
           "wrong) |\n"
        << "|---|---|---:|---:|---:|---:|---:|---:|---:|---|\n";
    for (const AssociationRow& r : report.associations) {
      const AssociationScore& s = r.score;
      out << "| " << r.camera << " | " << s.person << " | " << s.visible_frames << " | "
          << s.own_frames << " | " << Num(100 * s.own_fraction(), "%.1f") << " | "
          << s.wrong_frames << " | " << s.bystander_frames << " | " << s.unassigned_frames
          << " | " << s.camera_invalid_visible << " | " << (r.met ? "yes" : "**no**") << " |\n";
    }
  }
  out << "\n" << Settings(options) << "\n";
  for (const TrajectoryRow& r : report.trajectories) {
    if (!r.skipped && !r.note.empty()) out << "- " << r.method << ": " << r.note << "\n";
  }
  if (!report.detections_note.empty()) out << "- labels: " << report.detections_note << "\n";
  return out.str();
}

std::string FormatVisionAccuracyJson(const VisionAccuracyReport& report,
                                     const VisionAccuracyOptions& options) {
  nlohmann::json j;
  j["settings"] = Settings(options);
  j["seed"] = options.seed;
  j["trajectories"] = nlohmann::json::array();
  for (const TrajectoryRow& r : report.trajectories) {
    j["trajectories"].push_back({{"method", r.method},
                                 {"capture", r.capture},
                                 {"frames", r.frames},
                                 {"valid", r.valid},
                                 {"skipped", r.skipped},
                                 {"unaligned", MetricsJson(r.unaligned)},
                                 {"sim3", MetricsJson(r.sim3)},
                                 {"target_m", r.target_m},
                                 {"target_deg", r.target_deg},
                                 {"met", r.met},
                                 {"seconds", r.seconds},
                                 {"note", r.note}});
  }
  j["associations"] = nlohmann::json::array();
  for (const AssociationRow& r : report.associations) {
    const AssociationScore& s = r.score;
    j["associations"].push_back({{"camera", r.camera},
                                 {"person", s.person},
                                 {"visible_frames", s.visible_frames},
                                 {"own_frames", s.own_frames},
                                 {"own_fraction", JsonNum(s.own_fraction())},
                                 {"wrong_frames", s.wrong_frames},
                                 {"bystander_frames", s.bystander_frames},
                                 {"unassigned_frames", s.unassigned_frames},
                                 {"camera_invalid_visible", s.camera_invalid_visible},
                                 {"met", r.met}});
  }
  j["detections_note"] = report.detections_note;
  return j.dump(2) + "\n";
}

}  // namespace vipcap
