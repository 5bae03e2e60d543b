// The association stage: detections + IMU-only joints + camera → association.json.
#include "pipeline/associate_stage.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <limits>
#include <nlohmann/json.hpp>
#include <sstream>

#include "core/error.h"
#include "core/file_util.h"
#include "core/progress.h"

namespace vipcap {

WearerJoints WearerJointsFromResult(const Result& result, const std::string& person,
                                    int num_frames, const std::string& path) {
  if (result.num_persons() < 1 || result.joint_positions.empty()) {
    throw InputError(path, "jointPositions: no person in the result");
  }
  const JointPositionMatrix& jp = result.joint_positions[0];
  if (jp.rows() != num_frames || jp.cols() != 3 * kSmplNumJoints) {
    throw InputError(path, "jointPositions: ", jp.rows(), " × ", jp.cols(), ", expected ",
                     num_frames, " × ", 3 * kSmplNumJoints, " (the capture's video frames)");
  }
  WearerJoints w;
  w.person = person;
  w.joints_in_world.resize(num_frames);
  w.valid.assign(num_frames, true);
  for (int f = 0; f < num_frames; ++f) {
    for (int j = 0; j < kSmplNumJoints; ++j) {
      w.joints_in_world[f].row(j) = jp.block<1, 3>(f, 3 * j);
    }
    if (!w.joints_in_world[f].allFinite()) w.valid[f] = false;
    if (!result.frame_valid.empty() && !result.frame_valid[0][f]) w.valid[f] = false;
  }
  return w;
}

bool AssociateStageOptions::Check(std::string* problem) const {
  auto fail = [&](const char* what) {
    if (problem) *problem = what;
    return false;
  };
  if (!tracklets.Check()) return fail("tracklets: invalid options");
  if (!association.Check()) return fail("association: invalid options");
  if (!projection.Check()) return fail("projection: invalid options");
  return true;
}

DetectionKeypoints DetectionToSmplJoints(const KeypointMatrix& keypoints, KeypointFormat format,
                                         bool coco_pelvis_from_hips) {
  VIPCAP_CHECK(keypoints.rows() == NumKeypoints(format), "keypoints: ", keypoints.rows(),
               " rows, expected ", NumKeypoints(format));
  DetectionKeypoints out = DetectionKeypoints::Zero(kSmplNumJoints, 3);
  for (int k = 0; k < keypoints.rows(); ++k) {
    const int j = KeypointToSmplJoint(format, k);
    if (j >= 0) out.row(j) = keypoints.row(k);
  }
  if (format == KeypointFormat::kCoco18 && coco_pelvis_from_hips && out(kPelvis, 2) <= 0.0 &&
      out(kLeftHip, 2) > 0.0 && out(kRightHip, 2) > 0.0) {
    out(kPelvis, 0) = 0.5 * (out(kLeftHip, 0) + out(kRightHip, 0));
    out(kPelvis, 1) = 0.5 * (out(kLeftHip, 1) + out(kRightHip, 1));
    out(kPelvis, 2) = std::min(out(kLeftHip, 2), out(kRightHip, 2));
  }
  return out;
}

int WearerAssociation::num_assigned() const {
  int n = 0;
  for (int d : detection) n += d >= 0;
  return n;
}

std::string AssociateStageSummary::BriefReport() const {
  std::ostringstream s;
  s << num_frames << " frames (" << num_invalid_camera_frames << " without camera), "
    << num_detections << " detections (" << num_used_detections << " tracked, "
    << num_assigned_detections << " assigned), " << num_tracklets << " tracklets ("
    << num_assigned_tracklets << " assigned, " << num_unassigned_tracklets
    << " unassigned/bystander)";
  for (size_t w = 0; w < persons.size(); ++w) {
    s << "; " << persons[w] << ": " << wearer_assigned_frames[w] << " frames assigned, "
      << wearer_in_view_frames[w] << " predicted in view";
  }
  return s.str();
}

bool AssociationFile::Check(std::string* problem) const {
  auto fail = [&](const std::string& what) {
    if (problem) *problem = what;
    return false;
  };
  if (num_frames < 0) return fail("num_frames < 0");
  for (size_t w = 0; w < wearers.size(); ++w) {
    const WearerAssociation& a = wearers[w];
    const std::string key = StrCat("wearers[", w, "]");
    if (a.person.empty()) return fail(key + ".person: empty");
    if (static_cast<int>(a.detection.size()) != num_frames ||
        static_cast<int>(a.keypoints.size()) != num_frames) {
      return fail(StrCat(key, ": ", a.detection.size(), " detections, ", a.keypoints.size(),
                         " keypoint sets, expected num_frames = ", num_frames));
    }
    for (int f = 0; f < num_frames; ++f) {
      const int rows = a.detection[f] >= 0 ? kSmplNumJoints : 0;
      if (a.detection[f] < -1) return fail(StrCat(key, ".detection[", f, "] < -1"));
      if (a.keypoints[f].rows() != rows) {
        return fail(StrCat(key, ".keypoints[", f, "]: ", a.keypoints[f].rows(),
                           " joints, expected ", rows));
      }
      if (!a.keypoints[f].allFinite()) return fail(StrCat(key, ".keypoints[", f, "]: not finite"));
    }
  }
  return true;
}

void ThrowIfNoDetections(const std::vector<FrameDetections>& frames,
                         const std::string& detections_folder) {
  for (const FrameDetections& f : frames) {
    if (!f.people.empty()) return;
  }
  throw InputError(detections_folder, "no detections in any of the ", frames.size(),
                   " frames: nothing to associate");
}

namespace {

// InputError naming the camera or the wearer whose per-frame arrays are not num_frames long.
void CheckFrameCounts(int num_frames, const std::vector<WearerJoints>& wearers,
                      const AssociationCamera& camera) {
  if (static_cast<int>(camera.cam_from_world.size()) != num_frames ||
      static_cast<int>(camera.valid.size()) != num_frames) {
    throw InputError("camera", camera.cam_from_world.size(), " camera poses, expected ",
                     num_frames, " (one per video frame)");
  }
  for (const WearerJoints& w : wearers) {
    if (static_cast<int>(w.joints_in_world.size()) != num_frames ||
        static_cast<int>(w.valid.size()) != num_frames) {
      throw InputError(w.person, w.joints_in_world.size(), " frames of joints, expected ",
                       num_frames, " (one per video frame)");
    }
  }
}

}  // namespace

AssociateStageOutput AssociateDetections(const std::vector<FrameDetections>& frames,
                                         KeypointFormat format,
                                         const std::vector<WearerJoints>& wearers,
                                         const AssociationCamera& camera,
                                         const AssociateStageOptions& options, bool quiet) {
  std::string problem;
  VIPCAP_CHECK(options.Check(&problem), "AssociateStageOptions: ", problem);
  const int N = static_cast<int>(frames.size());
  const int W = static_cast<int>(wearers.size());
  CheckFrameCounts(N, wearers, camera);

  AssociateStageOutput out;
  AssociateStageSummary& summary = out.summary;
  summary.num_frames = N;
  // Detections in SMPL order. Frames without a valid camera keep theirs: the tracker links
  // through them (it works in the image alone), and they are no evidence for the costs.
  const DetectionSequence detections =
      DetectionsInSmplOrder(frames, format, options.coco_pelvis_from_hips);
  for (int f = 0; f < N; ++f) {
    if (!camera.valid[f]) ++summary.num_invalid_camera_frames;
    summary.num_detections += static_cast<int>(frames[f].people.size());
  }
  const std::vector<Tracklet> tracklets =
      BuildTracklets(detections, options.tracklets, &summary.tracklet_summary);
  summary.num_tracklets = static_cast<int>(tracklets.size());
  for (const Tracklet& t : tracklets) summary.num_used_detections += t.size();
  Progress::Message("associate", StrCat(summary.tracklet_summary.BriefReport()), quiet);

  // Predictions.
  ProjectionOptions projection = options.projection;
  if (camera.image_width > 0 && camera.image_height > 0 && projection.image_width == 0 &&
      projection.image_height == 0) {
    projection.image_width = camera.image_width;
    projection.image_height = camera.image_height;
  }
  std::vector<std::vector<WearerFrame2D>> predicted(W, std::vector<WearerFrame2D>(N));
  summary.wearer_in_view_frames.assign(W, 0);
  for (int w = 0; w < W; ++w) {
    std::vector<Eigen::Vector3d> trajectory;
    if (options.trajectory == WearerTrajectory::kFootContact) {
      trajectory = FootContactTrajectory(wearers[w].joints_in_world, wearers[w].valid);
    }
    for (int f = 0; f < N; ++f) {
      if (!camera.valid[f] || !wearers[w].valid[f]) {
        predicted[w][f].known = false;
        continue;
      }
      predicted[w][f] = ProjectWearerFrame(wearers[w].joints_in_world[f], camera.camera_matrix,
                                           camera.cam_from_world[f], projection);
      if (!trajectory.empty() && trajectory[f].allFinite()) {
        predicted[w][f].trajectory_shift_in_world =
            trajectory[f] - wearers[w].joints_in_world[f].row(kPelvis).transpose();
      }
      summary.wearer_in_view_frames[w] += predicted[w][f].InView();
    }
  }

  const AssociationResult result =
      AssociateTracklets(detections, tracklets, predicted, options.association,
                         &summary.association_summary);
  for (int t : result.wearer_of_tracklet) summary.num_assigned_tracklets += t >= 0;
  summary.num_unassigned_tracklets = summary.num_tracklets - summary.num_assigned_tracklets;

  AssociationFile& file = out.association;
  file.source_format = format;
  file.num_frames = N;
  file.wearers.resize(W);
  summary.wearer_assigned_frames.assign(W, 0);
  for (int w = 0; w < W; ++w) {
    WearerAssociation& a = file.wearers[w];
    a.person = wearers[w].person;
    summary.persons.push_back(a.person);
    a.detection = result.detection[w];
    a.keypoints.assign(N, DetectionKeypoints(0, 3));
    for (int f = 0; f < N; ++f) {
      if (a.detection[f] >= 0) a.keypoints[f] = detections[f][a.detection[f]];
    }
    summary.wearer_assigned_frames[w] = a.num_assigned();
    summary.num_assigned_detections += summary.wearer_assigned_frames[w];
  }
  Progress::Message("associate", summary.BriefReport(), quiet);
  return out;
}

AssociateStageOutput RunAssociation(const Capture& capture,
                                    const std::vector<WearerJoints>& wearers,
                                    const AssociationCamera& camera,
                                    const AssociateStageOptions& options, bool quiet) {
  if (!capture.video || !capture.detections) {
    throw InputError(capture.ManifestPath(), "detections: the capture has no 2D detections");
  }
  for (const WearerJoints& w : wearers) {
    bool found = false;
    for (const CapturePerson& p : capture.persons) found = found || p.id == w.person;
    if (!found) throw InputError(capture.ManifestPath(), "persons: no person '", w.person, "'");
  }
  int num_missing = 0;
  const std::vector<FrameDetections> frames = ReadCaptureDetections(capture, &num_missing);
  ThrowIfNoDetections(frames, (std::filesystem::path(capture.folder) / capture.detections->folder).string());
  Progress::Message("associate",
                    StrCat("read ", frames.size(), " detection frames (", num_missing,
                           " files missing)"),
                    quiet);
  AssociateStageOptions o = options;
  if (capture.video_rate_hz > 0.0) o.association.frame_rate_hz = capture.video_rate_hz;
  return AssociateDetections(frames, capture.detections->format, wearers, camera, o, quiet);
}

// ---- association.json ------------------------------------------------------------------------

std::string FormatAssociationJson(const AssociationFile& file,
                                  const AssociateStageSummary* summary) {
  std::string problem;
  VIPCAP_CHECK(file.Check(&problem), "AssociationFile: ", problem);
  // Hand-laid JSON: one line per frame's keypoints (a pretty dump would give one line per
  // number); every value through nlohmann's dump, whose doubles round-trip exactly.
  using nlohmann::ordered_json;
  std::ostringstream s;
  s << "{\n \"format\": " << ordered_json(kAssociationFormatName).dump()
    << ",\n \"version\": " << kAssociationFormatVersion
    << ",\n \"source_format\": " << ordered_json(KeypointFormatName(file.source_format)).dump()
    << ",\n \"num_frames\": " << file.num_frames;
  ordered_json names = ordered_json::array();
  for (const std::string& n : SmplJointNames()) names.push_back(n);
  s << ",\n \"joints\": " << names.dump() << ",\n \"wearers\": [";
  for (size_t w = 0; w < file.wearers.size(); ++w) {
    const WearerAssociation& a = file.wearers[w];
    s << (w ? "," : "") << "\n  {\"person\": " << ordered_json(a.person).dump()
      << ",\n   \"detection\": " << ordered_json(a.detection).dump()
      << ",\n   \"keypoints\": [";
    for (size_t f = 0; f < a.keypoints.size(); ++f) {
      const DetectionKeypoints& k = a.keypoints[f];
      ordered_json v = ordered_json::array();
      for (int r = 0; r < k.rows(); ++r) {
        for (int c = 0; c < 3; ++c) v.push_back(k(r, c));
      }
      s << (f ? "," : "") << "\n    " << v.dump();
    }
    s << (a.keypoints.empty() ? "]}" : "\n   ]}");
  }
  s << (file.wearers.empty() ? "]" : "\n ]");
  if (summary) {
    ordered_json j;
    j["invalid_camera_frames"] = summary->num_invalid_camera_frames;
    j["detections"] = summary->num_detections;
    j["used_detections"] = summary->num_used_detections;
    j["assigned_detections"] = summary->num_assigned_detections;
    j["tracklets"] = summary->num_tracklets;
    j["assigned_tracklets"] = summary->num_assigned_tracklets;
    j["unassigned_tracklets"] = summary->num_unassigned_tracklets;
    ordered_json cov = ordered_json::array();
    for (size_t w = 0; w < summary->persons.size(); ++w) {
      ordered_json c;
      c["person"] = summary->persons[w];
      c["in_view_frames"] = summary->wearer_in_view_frames[w];
      c["assigned_frames"] = summary->wearer_assigned_frames[w];
      cov.push_back(c);
    }
    j["wearers"] = cov;
    j["report"] = summary->BriefReport();
    s << ",\n \"summary\": " << j.dump();
  }
  s << "\n}\n";
  return s.str();
}

namespace {

using nlohmann::json;

const json& Member(const json& obj, const char* key, const std::string& path,
                   const std::string& where) {
  auto it = obj.find(key);
  if (it == obj.end()) throw InputError(path, where, key, ": missing");
  return *it;
}

int IntValue(const json& v, const std::string& path, const std::string& key) {
  if (!v.is_number_integer()) throw InputError(path, key, ": not an integer");
  const int64_t x = v.get<int64_t>();
  if (x < -1 || x > (int64_t{1} << 30)) throw InputError(path, key, ": ", x, " out of range");
  return static_cast<int>(x);
}

}  // namespace

AssociationFile ParseAssociationJson(const std::string& text, const std::string& path) {
  json j;
  try {
    j = json::parse(text);
  } catch (const json::parse_error& e) {
    throw InputError(path, "invalid JSON: ", e.what());
  }
  if (!j.is_object()) throw InputError(path, "top level: not an object");
  const json& format = Member(j, "format", path, "");
  if (!format.is_string() || format.get<std::string>() != kAssociationFormatName) {
    throw InputError(path, "format: expected \"", kAssociationFormatName, "\"");
  }
  const json& version = Member(j, "version", path, "");
  if (!version.is_number_integer() || version.get<int64_t>() != kAssociationFormatVersion) {
    throw InputError(path, "version: expected ", kAssociationFormatVersion);
  }
  AssociationFile file;
  const json& sf = Member(j, "source_format", path, "");
  if (!sf.is_string() || !ParseKeypointFormat(sf.get<std::string>(), &file.source_format)) {
    throw InputError(path, "source_format: expected \"BODY_25\" or \"COCO_18\"");
  }
  file.num_frames = IntValue(Member(j, "num_frames", path, ""), path, "num_frames");
  if (file.num_frames < 0) throw InputError(path, "num_frames: negative");
  const json& wearers = Member(j, "wearers", path, "");
  if (!wearers.is_array()) throw InputError(path, "wearers: not an array");
  for (size_t w = 0; w < wearers.size(); ++w) {
    const std::string key = StrCat("wearers[", w, "].");
    const json& jw = wearers[w];
    if (!jw.is_object()) throw InputError(path, "wearers[", w, "]: not an object");
    WearerAssociation a;
    const json& person = Member(jw, "person", path, key);
    if (!person.is_string() || person.get<std::string>().empty()) {
      throw InputError(path, key, "person: not a non-empty string");
    }
    a.person = person.get<std::string>();
    const json& det = Member(jw, "detection", path, key);
    const json& kps = Member(jw, "keypoints", path, key);
    if (!det.is_array() || static_cast<int>(det.size()) != file.num_frames) {
      throw InputError(path, key, "detection: expected an array of num_frames = ",
                       file.num_frames, " integers");
    }
    if (!kps.is_array() || static_cast<int>(kps.size()) != file.num_frames) {
      throw InputError(path, key, "keypoints: expected an array of num_frames = ",
                       file.num_frames, " arrays");
    }
    for (int f = 0; f < file.num_frames; ++f) {
      const int d = IntValue(det[f], path, StrCat(key, "detection[", f, "]"));
      a.detection.push_back(d);
      const json& k = kps[f];
      const size_t expected = d >= 0 ? 3 * kSmplNumJoints : 0;
      if (!k.is_array() || k.size() != expected) {
        throw InputError(path, key, "keypoints[", f, "]: expected ", expected,
                         " numbers (detection ", d, ")");
      }
      DetectionKeypoints m(d >= 0 ? kSmplNumJoints : 0, 3);
      for (size_t i = 0; i < expected; ++i) {
        if (!k[i].is_number()) {
          throw InputError(path, key, "keypoints[", f, "][", i, "]: not a number");
        }
        m(i / 3, i % 3) = k[i].get<double>();
      }
      a.keypoints.push_back(m);
    }
    file.wearers.push_back(std::move(a));
  }
  std::string problem;
  if (!file.Check(&problem)) throw InputError(path, problem);
  return file;
}

AssociationFile ReadAssociation(const std::string& path) {
  return ParseAssociationJson(ReadFileText(path), path);
}

void WriteAssociation(const std::string& path, const AssociationFile& file,
                      const AssociateStageSummary* summary) {
  WriteTextAtomically(path, FormatAssociationJson(file, summary));
}

namespace {
constexpr double kPi = 3.14159265358979323846;
}  // namespace

bool RotationSearchOptions::Check() const {
  return num_frames >= 1 && num_up_directions >= 1 && heading_step_deg > 0.0 &&
         heading_step_deg <= 180.0 && refine_rounds >= 0;
}

std::string RotationSearchResult::BriefReport() const {
  const double angle = Eigen::AngleAxisd(world_from_traj).angle() * 180.0 / kPi;
  return StrCat("rotation search over ", num_frames, " frames (", num_pairs,
                " wearer-frames): cost ", cost, " at ", angle, " deg from the identity (identity ",
                identity_cost, ")");
}

namespace {

// A rotation whose second column (F^G's up, y) is `up` in the trajectory frame, turned by
// `heading` about it: world_from_traj maps trajectory vectors into F^G, so its transpose's
// columns are F^G's axes in the trajectory frame.
Eigen::Matrix3d RotationWithUp(const Eigen::Vector3d& up, double heading) {
  const Eigen::Vector3d helper =
      std::abs(up.x()) < 0.9 ? Eigen::Vector3d::UnitX() : Eigen::Vector3d::UnitZ();
  const Eigen::Vector3d x0 = (helper - helper.dot(up) * up).normalized();
  const Eigen::Vector3d z0 = x0.cross(up);
  const Eigen::Vector3d x = std::cos(heading) * x0 + std::sin(heading) * z0;
  const Eigen::Vector3d z = x.cross(up);
  Eigen::Matrix3d traj_from_world;
  traj_from_world.col(0) = x;
  traj_from_world.col(1) = up;
  traj_from_world.col(2) = z;
  return traj_from_world.transpose();
}

}  // namespace

RotationSearchResult SearchWorldFromTrajectory(const std::vector<FrameDetections>& frames,
                                               KeypointFormat format,
                                               const std::vector<WearerJoints>& wearers,
                                               const AssociationCamera& camera,
                                               const RotationSearchOptions& options,
                                               const AssociationOptions& costs) {
  VIPCAP_CHECK(options.Check(), "invalid RotationSearchOptions");
  VIPCAP_CHECK(costs.Check(), "invalid AssociationOptions");
  const int N = static_cast<int>(frames.size());
  CheckFrameCounts(N, wearers, camera);
  // Frames with a camera, a detection and at least one wearer.
  std::vector<int> usable;
  for (int f = 0; f < N; ++f) {
    if (!camera.valid[f] || frames[f].people.empty()) continue;
    bool any = false;
    for (const WearerJoints& w : wearers) any = any || w.valid[f];
    if (any) usable.push_back(f);
  }
  if (usable.empty()) {
    throw InputError("camera", "rotation search: no frame has a camera pose, a detection and a "
                               "wearer's joints");
  }
  RotationSearchResult result;
  std::vector<int> sampled;
  const int k = std::min<int>(options.num_frames, usable.size());
  for (int i = 0; i < k; ++i) {
    const int at = k == 1 ? 0 : static_cast<int>(std::lround(i * (usable.size() - 1.0) / (k - 1)));
    if (sampled.empty() || sampled.back() != usable[at]) sampled.push_back(usable[at]);
  }
  std::vector<std::vector<DetectionKeypoints>> detections(sampled.size());
  for (size_t i = 0; i < sampled.size(); ++i) {
    for (const PersonKeypoints& p : frames[sampled[i]].people) {
      detections[i].push_back(DetectionToSmplJoints(p.keypoints, format));
    }
  }
  result.num_frames = static_cast<int>(sampled.size());
  ProjectionOptions projection;  // no image bounds: the translation is unknown here
  // The score: the camera rotation is R_cam · world_from_trajᵀ; the camera is put 5 m in front
  // of the wearer's pelvis, and the translation fit finds the rest.
  const auto score = [&](const Eigen::Matrix3d& world_from_traj, int* pairs) {
    double sum = 0.0;
    int n = 0;
    for (size_t i = 0; i < sampled.size(); ++i) {
      const int f = sampled[i];
      const Eigen::Matrix3d r = camera.cam_from_world[f].topLeftCorner<3, 3>() *
                                world_from_traj.transpose();
      for (const WearerJoints& w : wearers) {
        if (!w.valid[f]) continue;
        Eigen::Matrix4d cam_from_world = Eigen::Matrix4d::Identity();
        cam_from_world.topLeftCorner<3, 3>() = r;
        cam_from_world.topRightCorner<3, 1>() =
            Eigen::Vector3d(0, 0, 5) - r * w.joints_in_world[f].row(kPelvis).transpose();
        const WearerFrame2D predicted = ProjectWearerFrame(
            w.joints_in_world[f], camera.camera_matrix, cam_from_world, projection);
        double best = 1.0;  // nothing fits: the worst cost
        for (const DetectionKeypoints& d : detections[i]) {
          const double c = DetectionWearerCost(d, predicted, costs);
          if (c < best) best = c;
        }
        sum += best;
        ++n;
      }
    }
    if (pairs != nullptr) *pairs = n;
    return n > 0 ? sum / n : 1.0;
  };
  result.identity_cost = score(Eigen::Matrix3d::Identity(), &result.num_pairs);
  if (result.num_pairs == 0) {
    throw InputError("camera", "rotation search: no sampled frame has a wearer's joints");
  }
  // Global grid, in a fixed order (deterministic; ties keep the first).
  double best_cost = std::numeric_limits<double>::infinity();
  Eigen::Matrix3d best = Eigen::Matrix3d::Identity();
  const int num_up = options.num_up_directions;
  const double golden = kPi * (3.0 - std::sqrt(5.0));
  const int num_headings = std::max(1, static_cast<int>(std::lround(360.0 / options.heading_step_deg)));
  for (int u = 0; u < num_up; ++u) {
    const double y = num_up == 1 ? 1.0 : 1.0 - 2.0 * (u + 0.5) / num_up;
    const double radius = std::sqrt(std::max(0.0, 1.0 - y * y));
    const Eigen::Vector3d up(radius * std::cos(golden * u), y, radius * std::sin(golden * u));
    for (int h = 0; h < num_headings; ++h) {
      const Eigen::Matrix3d candidate = RotationWithUp(up, 2.0 * kPi * h / num_headings);
      const double c = score(candidate, nullptr);
      if (c < best_cost) {
        best_cost = c;
        best = candidate;
      }
    }
  }
  // Local refinement: ±step about each axis of F^G, step halved every round.
  double step = options.heading_step_deg * kPi / 180.0;
  for (int round = 0; round < options.refine_rounds; ++round) {
    for (bool improved = true; improved;) {
      improved = false;
      for (int axis = 0; axis < 3; ++axis) {
        for (double sign : {-1.0, 1.0}) {
          const Eigen::Matrix3d candidate =
              Eigen::AngleAxisd(sign * step, Eigen::Vector3d::Unit(axis)).toRotationMatrix() * best;
          const double c = score(candidate, nullptr);
          if (c < best_cost) {
            best_cost = c;
            best = candidate;
            improved = true;
          }
        }
      }
    }
    step *= 0.5;
  }
  result.world_from_traj = best;
  result.cost = best_cost;
  return result;
}

AssociationCamera RotatedAssociationCamera(const AssociationCamera& camera,
                                           const Eigen::Matrix3d& world_from_traj) {
  AssociationCamera out = camera;
  Eigen::Matrix4d traj_from_world = Eigen::Matrix4d::Identity();
  traj_from_world.topLeftCorner<3, 3>() = world_from_traj.transpose();
  for (Eigen::Matrix4d& m : out.cam_from_world) m = m * traj_from_world;
  return out;
}

DetectionSequence DetectionsInSmplOrder(const std::vector<FrameDetections>& frames,
                                        KeypointFormat format, bool coco_pelvis_from_hips) {
  DetectionSequence detections(frames.size());
  for (size_t f = 0; f < frames.size(); ++f) {
    for (const PersonKeypoints& p : frames[f].people) {
      detections[f].push_back(DetectionToSmplJoints(p.keypoints, format, coco_pelvis_from_hips));
    }
  }
  return detections;
}

AssociationCamera AssociationCameraFromTrajectory(const CameraTrajectoryFile& trajectory) {
  AssociationCamera camera;
  camera.camera_matrix = trajectory.camera_matrix;
  camera.image_width = trajectory.image_width;
  camera.image_height = trajectory.image_height;
  camera.cam_from_world = trajectory.cam_from_world;
  camera.valid = trajectory.valid;
  return camera;
}

}  // namespace vipcap
