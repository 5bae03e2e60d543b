// Writing a synthesised capture: folder safety, the marker, rendering, every file
// (docs/synthesis.md, "Files").
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <set>

#include "body/builtin_model.h"
#include "body/lbs.h"
#include "core/error.h"
#include "core/file_util.h"
#include "core/npy.h"
#include "core/progress.h"
#include "datasets/synth/synth_internal.h"

namespace fs = std::filesystem;

namespace vipcap {

using namespace synth_internal;  // NOLINT

namespace {

using nlohmann::ordered_json;

constexpr int kMarkerVersion = 1;

// Every file a capture writes, relative to the folder (the marker first).
std::vector<std::string> PlannedFiles(const SynthCapture& cap) {
  std::vector<std::string> files = {kSynthMarkerPath};
  for (const CapturePerson& p : cap.manifest.persons) files.push_back(p.imu);
  if (cap.options.video) {
    files.push_back(cap.manifest.camera_intrinsics);
    files.push_back(cap.manifest.board);
    for (int f = 0; f < cap.num_video_frames(); ++f) {
      files.push_back((fs::path(cap.manifest.detections->folder) /
                       FormatFramePattern(cap.manifest.detections->pattern, f))
                          .string());
    }
    for (int f = 0; f < cap.num_video_frames(); ++f) {
      files.push_back(FormatFramePattern(cap.manifest.video->frames, f));
    }
  }
  files.push_back(cap.manifest.reference);
  if (!cap.bystanders.empty()) files.push_back("reference/bystanders.npz");
  files.push_back(kCaptureManifestName);
  return files;
}

const std::vector<std::string>& SynthFolders() {
  static const std::vector<std::string> folders = {"imu", "video", "detections", "reference"};
  return folders;
}

bool SafeRelative(const std::string& rel) {
  const fs::path p(rel);
  if (rel.empty() || p.is_absolute()) return false;
  for (const fs::path& part : p) {
    if (part == "..") return false;
  }
  return true;
}

// The files listed by a previous run's marker; throws InputError if `folder` is not one.
std::vector<std::string> PreviousSynthFiles(const std::string& folder) {
  const fs::path marker = fs::path(folder) / kSynthMarkerPath;
  std::error_code ec;
  if (!fs::is_regular_file(marker, ec)) {
    throw InputError(folder, "exists, is not empty and is not a previous `vipcap synth` output (no ",
                     kSynthMarkerPath, "); refusing to replace anything in it");
  }
  ordered_json doc;
  try {
    doc = ordered_json::parse(ReadFileText(marker.string()));
  } catch (const ordered_json::exception& e) {
    throw InputError(marker.string(), "not a valid synth marker: ", e.what());
  }
  if (!doc.is_object() || doc.value("generator", "") != kSynthGenerator || !doc.contains("files") ||
      !doc["files"].is_array()) {
    throw InputError(marker.string(), "not a `vipcap synth` marker (generator/files missing); "
                                      "refusing to replace anything in ", folder);
  }
  std::vector<std::string> files;
  for (const auto& f : doc["files"]) {
    if (!f.is_string() || !SafeRelative(f.get<std::string>())) {
      throw InputError(marker.string(), "files: entry ", f.dump(),
                       " is not a relative path inside the folder");
    }
    files.push_back(f.get<std::string>());
  }
  return files;
}

void PrepareFolder(const std::string& folder, SynthOverwrite overwrite,
                   const std::vector<std::string>& planned, bool quiet) {
  std::error_code ec;
  if (fs::exists(folder, ec) && !fs::is_directory(folder, ec)) {
    throw InputError(folder, "exists and is not a folder");
  }
  if (fs::is_directory(folder, ec) && !fs::is_empty(folder, ec)) {
    if (overwrite == SynthOverwrite::kRefuse) {
      throw InputError(folder, "exists and is not empty; choose a new --out (or --force to "
                               "replace a previous `vipcap synth` output there)");
    }
    const std::vector<std::string> previous = PreviousSynthFiles(folder);
    int removed = 0;
    for (const std::string& rel : previous) {
      const fs::path p = fs::path(folder) / rel;
      if (fs::is_regular_file(p, ec) && fs::remove(p, ec)) ++removed;
    }
    for (const std::string& sub : SynthFolders()) {
      const fs::path p = fs::path(folder) / sub;
      if (fs::is_directory(p, ec) && fs::is_empty(p, ec)) fs::remove(p, ec);
    }
    Progress::Message("synth", StrCat("replaced the previous synth output in ", folder, " (",
                                      removed, " files removed)"),
                      quiet);
  }
  for (const std::string& rel : planned) {
    if (fs::exists(fs::path(folder) / rel, ec)) {
      throw InputError((fs::path(folder) / rel).string(),
                       "exists and was not written by `vipcap synth`; refusing to overwrite it");
    }
  }
  fs::create_directories(folder, ec);
  if (ec) throw InputError(folder, "cannot create the folder: ", ec.message());
}

ordered_json NoiseJson(const NoiseProfile& n) {
  ordered_json j;
  j["name"] = n.name;
  j["orientation_noise_deg"] = n.orientation_noise_deg;
  j["heading_drift_deg"] = n.heading_drift_deg;
  j["heading_drift_time_constant_s"] = n.heading_drift_time_constant_s;
  j["heading_jump_rate_hz"] = n.heading_jump_rate_hz;
  j["heading_jump_deg"] = n.heading_jump_deg;
  j["heading_drift_rate_deg_per_s"] = n.heading_drift_rate_deg_per_s;
  j["sensor_offset_deg"] = n.sensor_offset_deg;
  j["random_inertial_heading"] = n.random_inertial_heading;
  j["acc_noise_mps2"] = n.acc_noise_mps2;
  j["acc_bias_mps2"] = n.acc_bias_mps2;
  j["gyro_noise_radps"] = n.gyro_noise_radps;
  j["gyro_bias_radps"] = n.gyro_bias_radps;
  j["dropout_rate_hz"] = n.dropout_rate_hz;
  j["dropout_mean_samples"] = n.dropout_mean_samples;
  j["keypoint_noise_px"] = n.keypoint_noise_px;
  j["keypoint_outlier_prob"] = n.keypoint_outlier_prob;
  j["keypoint_outlier_px"] = n.keypoint_outlier_px;
  j["left_right_swap_prob"] = n.left_right_swap_prob;
  j["missed_joint_prob"] = n.missed_joint_prob;
  j["missed_frame_prob"] = n.missed_frame_prob;
  j["confidence_min"] = n.confidence_min;
  j["confidence_max"] = n.confidence_max;
  j["occlusion"] = n.occlusion;
  j["occlusion_margin_m"] = n.occlusion_margin_m;
  j["self_occlusion_margin_m"] = n.self_occlusion_margin_m;
  j["occluded_miss_prob"] = n.occluded_miss_prob;
  j["poor_confidence_max"] = n.poor_confidence_max;
  j["occluded_noise_factor"] = n.occluded_noise_factor;
  j["min_keypoints"] = n.min_keypoints;
  return j;
}

std::string MarkerText(const SynthCapture& cap, const std::vector<std::string>& files) {
  const SynthOptions& o = cap.options;
  ordered_json j;
  j["generator"] = kSynthGenerator;
  j["version"] = kMarkerVersion;
  j["motion"] = o.motion;
  j["seed"] = o.seed;
  j["people"] = o.people;
  j["bystanders"] = o.bystanders;
  j["seconds"] = cap.duration_s;
  j["imu_rate_hz"] = o.imu_rate_hz;
  j["gravity_mps2"] = kSynthGravity;
  j["video"] = o.video;
  if (o.video) {
    j["video_rate_hz"] = o.video_rate_hz;
    j["video_time_offset_s"] = o.video_time_offset_s;
    j["image_size"] = {o.image_width, o.image_height};
    j["keypoint_format"] = KeypointFormatName(o.keypoint_format);
  }
  j["noise"] = NoiseJson(o.noise);
  j["stats"] = cap.stats.Summary();
  j["files"] = files;
  return j.dump(2) + "\n";
}

// Stacks per-bystander matrices into one (K, rows, cols) array.
template <typename Matrix>
NpyArray StackRows(const std::vector<const Matrix*>& items, int64_t rows, int64_t cols) {
  std::vector<double> v;
  v.reserve(items.size() * rows * cols);
  for (const Matrix* m : items) {
    for (int64_t r = 0; r < rows; ++r) {
      for (int64_t c = 0; c < cols; ++c) v.push_back((*m)(r, c));
    }
  }
  return NpyArray::FromDouble(v, {static_cast<int64_t>(items.size()), rows, cols});
}

void WriteBystanders(const SynthCapture& cap, const std::string& path) {
  const BodyModel& model = BuiltinBodyModel();
  const int64_t K = static_cast<int64_t>(cap.bystanders.size()), N = cap.num_video_frames();
  NpzFile npz(path);
  std::vector<double> betas, joints, poses2d;
  std::vector<const PoseMatrix*> poses;
  std::vector<const RowMatrixX3d*> trans;
  for (const SynthBystander& b : cap.bystanders) {
    for (int i = 0; i < b.betas.size(); ++i) betas.push_back(b.betas[i]);
    poses.push_back(&b.video_poses);
    trans.push_back(&b.video_trans);
    for (int f = 0; f < N; ++f) {
      const RowMatrixX3d j = PosedJoints(model, b.video_poses.row(f).data(), b.betas,
                                         b.video_trans.row(f).transpose());
      for (int k = 0; k < kSmplNumJoints; ++k) {
        for (int c = 0; c < 3; ++c) joints.push_back(j(k, c));
      }
      for (int r = 0; r < 3; ++r) {
        for (int c = 0; c < kPw3dNumKeypoints; ++c) poses2d.push_back(b.poses2d[f](r, c));
      }
    }
  }
  npz.Set("betas", NpyArray::FromDouble(betas, {K, kSmplNumBetas}));
  npz.Set("poses", StackRows(poses, N, kSmplNumPoseParams));
  npz.Set("trans", StackRows(trans, N, 3));
  npz.Set("jointPositions", NpyArray::FromDouble(joints, {K, N, 3 * kSmplNumJoints}));
  npz.Set("poses2d", NpyArray::FromDouble(poses2d, {K, N, 3, kPw3dNumKeypoints}));
  npz.Set("img_frame_ids", NpyArray::FromInt64(cap.reference.img_frame_ids, {N}));
  WriteNpz(path, npz);
}

Eigen::Vector3d PersonColor(uint64_t seed, int index) {
  SynthRandom rng(SynthSubSeed(seed, kColors, static_cast<uint64_t>(index)));
  return Eigen::Vector3d(rng.Uniform(40.0, 220.0), rng.Uniform(40.0, 220.0),
                         rng.Uniform(40.0, 220.0));
}

}  // namespace

Scene MakeSynthScene(const SynthCapture& capture) {
  const SynthOptions& o = capture.options;
  VIPCAP_CHECK(o.video, "MakeSynthScene: the capture has no video");
  SceneOptions so;
  so.seed = static_cast<uint32_t>(SynthSubSeed(o.seed, kScene) & 0xffffffffu);
  so.floor_y = 0.0;  // every synthesised motion stands on y = 0 (also the default)
  so.wall_distance_m = capture.room_half_size_m;
  so.ground_half_size_m = capture.room_half_size_m + 0.5;
  so.texture_pixels =
      o.scene_texture_pixels > 0
          ? o.scene_texture_pixels
          : std::clamp(static_cast<int>(std::lround(1024.0 * capture.room_half_size_m / 6.0)),
                       1024, 2048);
  return MakeSyntheticScene(so, capture.board);
}

std::vector<uint8_t> RenderSynthFramePng(const SynthCapture& capture, const Scene& scene,
                                         int frame) {
  VIPCAP_CHECK(frame >= 0 && frame < capture.num_video_frames(), "frame ", frame, " out of range");
  const BodyModel& model = BuiltinBodyModel();
  std::vector<RenderMesh> meshes;
  for (size_t p = 0; p < capture.persons.size(); ++p) {
    const SynthPerson& person = capture.persons[p];
    RenderMesh mesh;
    mesh.vertices_in_world = PosedVertices(model, person.video_poses.row(frame).data(),
                                           person.betas, person.video_trans.row(frame).transpose());
    mesh.faces = &model.data().faces;
    mesh.color_bgr = PersonColor(capture.options.seed, static_cast<int>(p));
    meshes.push_back(std::move(mesh));
  }
  for (size_t b = 0; b < capture.bystanders.size(); ++b) {
    const SynthBystander& by = capture.bystanders[b];
    RenderMesh mesh;
    mesh.vertices_in_world = PosedVertices(model, by.video_poses.row(frame).data(), by.betas,
                                           by.video_trans.row(frame).transpose());
    mesh.faces = &model.data().faces;
    mesh.color_bgr = PersonColor(capture.options.seed, kBystanderBase + static_cast<int>(b));
    meshes.push_back(std::move(mesh));
  }
  RenderOptions ro;
  ro.supersample = capture.options.render_supersample;
  const cv::Mat image = RenderFrame(scene, meshes, capture.intrinsics, capture.cam_from_world[frame], ro);
  std::vector<uint8_t> png;
  VIPCAP_CHECK(cv::imencode(".png", image, png, {cv::IMWRITE_PNG_COMPRESSION, 3}),
               "PNG encoding failed for frame ", frame);
  return png;
}

void WriteSynthCapture(const SynthCapture& cap, const std::string& folder,
                       SynthOverwrite overwrite, bool quiet) {
  const std::vector<std::string> files = PlannedFiles(cap);
  PrepareFolder(folder, overwrite, files, quiet);
  auto path = [&](const std::string& rel) { return (fs::path(folder) / rel).string(); };
  for (const std::string& sub : SynthFolders()) {
    if (sub == "video" || sub == "detections") {
      if (!cap.options.video) continue;
    }
    fs::create_directories(path(sub));
  }
  // The marker first: an interrupted run can still be replaced with --force.
  WriteTextAtomically(path(kSynthMarkerPath), MarkerText(cap, files));

  for (size_t p = 0; p < cap.persons.size(); ++p) {
    WriteImuCsv(path(cap.manifest.persons[p].imu), cap.persons[p].imu);
  }
  if (cap.options.video) {
    WriteCameraYaml(path(cap.manifest.camera_intrinsics), cap.intrinsics);
    WriteBoardJson(path(cap.manifest.board), cap.board);
    Capture located = cap.manifest;
    located.folder = folder;
    for (int f = 0; f < cap.num_video_frames(); ++f) {
      WriteOpenPoseJson(located.DetectionPath(f), cap.detections[f], cap.options.keypoint_format);
    }
    const Scene scene = MakeSynthScene(cap);
    Progress progress("synth", cap.num_video_frames(), quiet);
    for (int f = 0; f < cap.num_video_frames(); ++f) {
      WriteBytesAtomically(located.VideoFramePath(f), RenderSynthFramePng(cap, scene, f));
      progress.Update(f + 1);
    }
    progress.Finish();
  }
  WriteResult(path(cap.manifest.reference), cap.reference);
  if (!cap.bystanders.empty()) WriteBystanders(cap, path("reference/bystanders.npz"));
  Capture located = cap.manifest;
  located.folder = folder;
  WriteCaptureManifest(located);
  Progress::Message("synth", StrCat("wrote ", folder, ": ", cap.manifest.description), quiet);
  Progress::Message("synth", cap.stats.Summary(), quiet);
}

}  // namespace vipcap
