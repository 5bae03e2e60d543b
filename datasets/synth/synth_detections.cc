// 2D detections (docs/synthesis.md, "Detections").
//
// Keypoints: the BODY_25 keypoints of every person (wearers and bystanders) at each video frame,
// from SMPL joints (datasets/formats/openpose.h's table) or, where SMPL has no joint (nose, eyes, ears,
// small toes, heels), from vertices picked on the rest mesh by rule (SynthKeypointSources).
// Projection: pinhole K (R X + t) / z, no distortion; a keypoint is in view when z > 0.05 m and
// its pixel lies in [0, W − 1] × [0, H − 1] (pixel centres).
// Occlusion (noise.occlusion): all people's meshes are z-buffered at the image resolution
// (perspective-correct depth, pixel centres); a keypoint is occluded when the nearest surface at
// its pixel belongs to another person and is > occlusion_margin_m nearer, or to the same person
// and is > self_occlusion_margin_m nearer (a joint lies inside its own body).
// Per person and frame, in BODY_25 order: out of view → (0, 0, 0); occluded → missed with
// occluded_miss_prob else "poor"; else missed with missed_joint_prob; else an outlier (poor +
// gross error) with keypoint_outlier_prob; else good. Good: N(0, σ) pixel noise, confidence
// U(confidence_min, confidence_max). Poor: N(0, occluded_noise_factor σ), confidence
// U(0.05, poor_confidence_max). Noisy pixels are clamped into the image. Then left/right may be
// swapped (left_right_swap_prob); a person with < min_keypoints detected keypoints is dropped;
// a whole frame is empty with missed_frame_prob; people are shuffled; person_id = −1.
// Foreign model (off unless set): the detector sees keypoint k of a joint source at
// p_j + R_j · (keypoint_offset_scale · SynthKeypointOffset(k) + b_k) (b_k per person and keypoint,
// keypoint_offset_jitter_m) instead of p_j — projection, occlusion and noise then apply to that
// point; with per_keypoint_noise σ is × SynthKeypointNoiseFactor(k). The reference's poses2d
// stay the projections of the unshifted keypoints.
#include <algorithm>
#include <cmath>
#include <limits>

#include "body/lbs.h"
#include "body/surface_keypoints.h"
#include "core/error.h"
#include "datasets/synth/synth_internal.h"

namespace vipcap {

using namespace synth_internal;  // NOLINT

namespace {

// Pairs (right, left) of BODY_25 keypoints, by name.
std::vector<std::pair<int, int>> Body25LeftRightPairs() {
  const std::vector<std::string>& names = KeypointNames(KeypointFormat::kBody25);
  std::vector<std::pair<int, int>> pairs;
  for (size_t i = 0; i < names.size(); ++i) {
    if (names[i].size() < 2 || names[i][0] != 'R') continue;
    const std::string left = "L" + names[i].substr(1);
    for (size_t j = 0; j < names.size(); ++j) {
      if (names[j] == left) pairs.emplace_back(static_cast<int>(i), static_cast<int>(j));
    }
  }
  return pairs;
}

// Z-buffer of the people's meshes: depth (camera z, m) and person of the nearest surface.
class DepthRaster {
 public:
  DepthRaster(int width, int height)
      : width_(width), height_(height),
        depth_(static_cast<size_t>(width) * height, std::numeric_limits<float>::infinity()),
        id_(static_cast<size_t>(width) * height, -1) {}

  void Draw(const RowMatrixX3d& vertices_in_world, const RowMatrixX3i& faces,
            const Eigen::Matrix3d& K, const Eigen::Matrix4d& cam_from_world, int id) {
    const Eigen::Matrix3d R = cam_from_world.topLeftCorner<3, 3>();
    const Eigen::Vector3d t = cam_from_world.topRightCorner<3, 1>();
    const int V = static_cast<int>(vertices_in_world.rows());
    std::vector<Eigen::Vector3d> screen(V);  // (u, v, z)
    for (int v = 0; v < V; ++v) {
      const Eigen::Vector3d x = R * vertices_in_world.row(v).transpose() + t;
      screen[v] = Eigen::Vector3d(K(0, 0) * x.x() / x.z() + K(0, 1) * x.y() / x.z() + K(0, 2),
                                  K(1, 1) * x.y() / x.z() + K(1, 2), x.z());
    }
    for (Eigen::Index f = 0; f < faces.rows(); ++f) {
      const Eigen::Vector3d& a = screen[faces(f, 0)];
      const Eigen::Vector3d& b = screen[faces(f, 1)];
      const Eigen::Vector3d& c = screen[faces(f, 2)];
      if (a.z() < kNear || b.z() < kNear || c.z() < kNear) continue;
      const double area = (b.x() - a.x()) * (c.y() - a.y()) - (b.y() - a.y()) * (c.x() - a.x());
      if (std::abs(area) < 1e-12) continue;
      const int x0 = std::max(0, static_cast<int>(std::ceil(std::min({a.x(), b.x(), c.x()}))));
      const int x1 = std::min(width_ - 1, static_cast<int>(std::floor(std::max({a.x(), b.x(), c.x()}))));
      const int y0 = std::max(0, static_cast<int>(std::ceil(std::min({a.y(), b.y(), c.y()}))));
      const int y1 = std::min(height_ - 1, static_cast<int>(std::floor(std::max({a.y(), b.y(), c.y()}))));
      for (int py = y0; py <= y1; ++py) {
        for (int px = x0; px <= x1; ++px) {
          const double w0 = ((c.x() - b.x()) * (py - b.y()) - (c.y() - b.y()) * (px - b.x())) / area;
          const double w1 = ((a.x() - c.x()) * (py - c.y()) - (a.y() - c.y()) * (px - c.x())) / area;
          const double w2 = 1.0 - w0 - w1;
          if (w0 < 0.0 || w1 < 0.0 || w2 < 0.0) continue;
          const double z = 1.0 / (w0 / a.z() + w1 / b.z() + w2 / c.z());
          const size_t i = static_cast<size_t>(py) * width_ + px;
          if (z < depth_[i]) {
            depth_[i] = static_cast<float>(z);
            id_[i] = id;
          }
        }
      }
    }
  }

  // Nearest surface at the pixel nearest to (u, v); false if none.
  bool At(const Eigen::Vector2d& uv, double* depth, int* id) const {
    const int px = static_cast<int>(std::lround(uv.x())), py = static_cast<int>(std::lround(uv.y()));
    if (px < 0 || py < 0 || px >= width_ || py >= height_) return false;
    const size_t i = static_cast<size_t>(py) * width_ + px;
    if (id_[i] < 0) return false;
    *depth = depth_[i];
    *id = id_[i];
    return true;
  }

 private:
  static constexpr double kNear = 0.05;
  int width_, height_;
  std::vector<float> depth_;
  std::vector<int> id_;
};

}  // namespace

std::vector<KeypointSource> SynthKeypointSources(const BodyModel& model, KeypointFormat format) {
  std::vector<KeypointSource> body25(kBody25NumKeypoints);
  const std::vector<std::string>& names = KeypointNames(KeypointFormat::kBody25);
  for (int k = 0; k < kBody25NumKeypoints; ++k) {
    body25[k].joint = KeypointToSmplJoint(KeypointFormat::kBody25, k);
    if (body25[k].joint >= 0) continue;
    const int v = SurfaceKeypointVertex(model, names[k]);  // body/surface_keypoints.h
    if (v >= 0) {
      body25[k].vertex = v;
    } else {
      // a model without such a surface: the nearest joint
      body25[k].joint = SurfaceKeypointFallbackJoint(names[k]);
    }
  }
  if (format == KeypointFormat::kBody25) return body25;
  std::vector<KeypointSource> coco;
  for (int b : Body25FromCoco18()) coco.push_back(body25[b]);
  return coco;
}

RowMatrixX3d KeypointsInWorld(const std::vector<KeypointSource>& sources,
                              const RowMatrixX3d& joints, const RowMatrixX3d& vertices) {
  RowMatrixX3d out(sources.size(), 3);
  for (size_t k = 0; k < sources.size(); ++k) {
    if (sources[k].joint >= 0) {
      out.row(k) = joints.row(sources[k].joint);
    } else {
      VIPCAP_CHECK(sources[k].vertex < vertices.rows(), "vertex ", sources[k].vertex,
                   " not in the given vertices");
      out.row(k) = vertices.row(sources[k].vertex);
    }
  }
  return out;
}

Eigen::Vector3d SynthKeypointOffset(int k) {
  VIPCAP_CHECK(k >= 0 && k < kBody25NumKeypoints, "BODY_25 keypoint ", k, " out of range");
  // x = the body's left (SMPL's left joints have x > 0), y = up, z = forward; m.
  switch (k) {
    case 1: return Eigen::Vector3d(0.0, 0.02, 0.015);     // Neck: up and forward
    case 2: return Eigen::Vector3d(-0.02, 0.0, 0.0);      // RShoulder: outward
    case 5: return Eigen::Vector3d(0.02, 0.0, 0.0);       // LShoulder: outward
    case 8: return Eigen::Vector3d(0.0, -0.05, 0.0);      // MidHip: the hips' mean, lower
    case 9: return Eigen::Vector3d(-0.025, -0.05, 0.0);   // RHip: lower and wider
    case 12: return Eigen::Vector3d(0.025, -0.05, 0.0);   // LHip: lower and wider
    case 11: case 14: return Eigen::Vector3d(0.0, -0.015, 0.0);  // ankles: lower
    default: return Eigen::Vector3d::Zero();
  }
}

double SynthKeypointNoiseFactor(int k) {
  VIPCAP_CHECK(k >= 0 && k < kBody25NumKeypoints, "BODY_25 keypoint ", k, " out of range");
  switch (k) {
    case 0: case 15: case 16: case 17: case 18: return 0.8;   // face
    case 1: case 2: case 5: return 1.0;                        // neck, shoulders
    case 3: case 6: case 10: case 13: return 1.2;              // elbows, knees
    case 11: case 14: return 1.3;                              // ankles
    case 9: case 12: return 1.8;                               // hips
    default: return 1.5;                                       // wrists, MidHip, feet
  }
}

bool ProjectSynthPoint(const Eigen::Matrix3d& K, const Eigen::Matrix4d& cam_from_world,
                       const Eigen::Vector3d& x_in_world, Eigen::Vector2d* pixel, double near_m) {
  const Eigen::Vector3d x =
      cam_from_world.topLeftCorner<3, 3>() * x_in_world + cam_from_world.topRightCorner<3, 1>();
  if (!(x.z() > near_m)) return false;
  const double u = x.x() / x.z(), v = x.y() / x.z();
  *pixel = Eigen::Vector2d(K(0, 0) * u + K(0, 1) * v + K(0, 2), K(1, 1) * v + K(1, 2));
  return true;
}

namespace synth_internal {

namespace {

// A body in the scene: a wearer or a bystander, at the video frames.
struct SceneBody {
  const Eigen::VectorXd* betas;
  const PoseMatrix* poses;
  const RowMatrixX3d* trans;
  int seed_index;  // wearers p, bystanders kBystanderBase + b
};

std::vector<SceneBody> SceneBodies(const SynthCapture& capture) {
  std::vector<SceneBody> bodies;
  for (const SynthPerson& s : capture.persons) {
    bodies.push_back({&s.betas, &s.video_poses, &s.video_trans, static_cast<int>(bodies.size())});
  }
  for (size_t b = 0; b < capture.bystanders.size(); ++b) {
    const SynthBystander& s = capture.bystanders[b];
    bodies.push_back({&s.betas, &s.video_poses, &s.video_trans, kBystanderBase + static_cast<int>(b)});
  }
  return bodies;
}

// Every body's BODY_25 keypoints in the world at frame f; with occlusion on, every body is drawn
// into the depth raster too.
std::vector<RowMatrixX3d> FrameKeypointsInWorld(const BodyModel& model, const std::vector<SceneBody>& bodies,
                                                const std::vector<KeypointSource>& sources, int f,
                                                const NoiseProfile& noise, const Eigen::Matrix3d& K,
                                                const Eigen::Matrix4d& cam_from_world, DepthRaster* raster) {
  const int num_bodies = static_cast<int>(bodies.size());
  std::vector<RowMatrixX3d> keypoints(num_bodies);
  for (int q = 0; q < num_bodies; ++q) {
    const SceneBody& body = bodies[q];
    const double* pose = body.poses->row(f).data();
    const Eigen::Vector3d trans = body.trans->row(f).transpose();
    const RowMatrixX3d joints = PosedJoints(model, pose, *body.betas, trans);
    RowMatrixX3d vertices;
    if (noise.occlusion) {
      vertices = PosedVertices(model, pose, *body.betas, trans);
      raster->Draw(vertices, model.data().faces, K, cam_from_world, q);
    } else {
      vertices.resize(model.num_vertices(), 3);  // only the source vertices are filled
      for (const KeypointSource& s : sources) {
        if (s.vertex < 0) continue;
        vertices.row(s.vertex) =
            SkinVertex(model, s.vertex, pose, body.betas->data(),
                       static_cast<int>(body.betas->size()), trans.data())
                .transpose();
      }
    }
    keypoints[q] = KeypointsInWorld(sources, joints, vertices);
  }
  return keypoints;
}

// The foreign model's keypoints: every joint-sourced keypoint moved by R_j · (scale · table +
// b_k) at frame f (bodies' rest joints and per-keypoint offsets b_k given).
std::vector<RowMatrixX3d> OffsetKeypoints(const BodyModel& model, const std::vector<SceneBody>& bodies,
                                          const std::vector<std::vector<double>>& rest_joints,
                                          const std::vector<RowMatrixX3d>& offsets_in_joint,
                                          const std::vector<KeypointSource>& sources, int f,
                                          std::vector<RowMatrixX3d> keypoints) {
  std::vector<RigidTransform<double>> world(model.num_joints());
  for (size_t q = 0; q < bodies.size(); ++q) {
    const SceneBody& body = bodies[q];
    const Eigen::Vector3d trans = body.trans->row(f).transpose();
    WorldFromJoints(model, body.poses->row(f).data(), rest_joints[q].data(), trans.data(), world.data());
    for (size_t k = 0; k < sources.size(); ++k) {
      if (sources[k].joint < 0) continue;
      const Eigen::Vector3d d = offsets_in_joint[q].row(k).transpose();
      keypoints[q].row(k) += (world[sources[k].joint].rotation * d).transpose();
    }
  }
  return keypoints;
}

// Per body: scale · SynthKeypointOffset(k) + b_k (K × 3, joint frame), b_k from the body's
// kKeypointBias stream (3 normals per keypoint in BODY_25 order, x y z).
std::vector<RowMatrixX3d> KeypointOffsetsInJoint(const std::vector<SceneBody>& bodies, const NoiseProfile& noise,
                                                 uint64_t seed) {
  std::vector<RowMatrixX3d> out;
  for (const SceneBody& body : bodies) {
    SynthRandom rng(SynthSubSeed(seed, kKeypointBias, static_cast<uint64_t>(body.seed_index)));
    RowMatrixX3d d(kBody25NumKeypoints, 3);
    for (int k = 0; k < kBody25NumKeypoints; ++k) {
      Eigen::Vector3d b;
      for (int c = 0; c < 3; ++c) b[c] = rng.Normal() * noise.keypoint_offset_jitter_m;
      d.row(k) = (noise.keypoint_offset_scale * SynthKeypointOffset(k) + b).transpose();
    }
    out.push_back(d);
  }
  return out;
}

// One body's keypoints in the image: pixels, camera depth, inside the image.
struct ProjectedKeypoints {
  std::vector<Eigen::Vector2d> pixel;
  std::vector<double> depth;
  std::vector<bool> in_view;
};

ProjectedKeypoints ProjectKeypoints(const RowMatrixX3d& keypoints_in_world, const Eigen::Matrix3d& K,
                                    const Eigen::Matrix4d& cam_from_world, int W, int H) {
  ProjectedKeypoints pk;
  std::vector<Eigen::Vector2d>& pixel = pk.pixel;
  std::vector<double>& depth = pk.depth;
  std::vector<bool>& in_view = pk.in_view;
  pixel.resize(kBody25NumKeypoints);
  depth.assign(kBody25NumKeypoints, 0.0);
  in_view.assign(kBody25NumKeypoints, false);
  for (int k = 0; k < kBody25NumKeypoints; ++k) {
    const Eigen::Vector3d x = keypoints_in_world.row(k).transpose();
    const Eigen::Vector3d x_cam =
        cam_from_world.topLeftCorner<3, 3>() * x + cam_from_world.topRightCorner<3, 1>();
    depth[k] = x_cam.z();
    in_view[k] = ProjectSynthPoint(K, cam_from_world, x, &pixel[k]) && pixel[k].x() >= 0.0 &&
                 pixel[k].x() <= W - 1.0 && pixel[k].y() >= 0.0 && pixel[k].y() <= H - 1.0;
  }
  return pk;
}

// The clean COCO-18 keypoints (the reference's poses2d): every one in view, confidence 1.
Pw3dKeypoints CleanCoco18(const ProjectedKeypoints& pk, const std::vector<int>& coco_rows) {
  const std::vector<Eigen::Vector2d>& pixel = pk.pixel;
  const std::vector<bool>& in_view = pk.in_view;
  Pw3dKeypoints clean = Pw3dKeypoints::Zero();
  for (int c = 0; c < kCoco18NumKeypoints; ++c) {
    const int k = coco_rows[c];
    if (!in_view[k]) continue;
    clean(0, c) = pixel[k].x();
    clean(1, c) = pixel[k].y();
    clean(2, c) = 1.0;
  }
  return clean;
}

// The detector on one body at one frame: occlusion, misses, outliers, noise, confidences, a
// left-right swap. false: too few keypoints (no detection).
bool SimulateDetector(const ProjectedKeypoints& pk, int q, const DepthRaster& raster,
                      const NoiseProfile& noise, const std::vector<std::pair<int, int>>& lr_pairs,
                      int W, int H, SynthRandom* rng_in, SynthStats* stats, KeypointMatrix* kp_out) {
  SynthRandom& rng = *rng_in;
  const std::vector<Eigen::Vector2d>& pixel = pk.pixel;
  const std::vector<double>& depth = pk.depth;
  const std::vector<bool>& in_view = pk.in_view;
  KeypointMatrix kp = KeypointMatrix::Zero(kBody25NumKeypoints, 3);
  int detected = 0, in_view_count = 0, missed = 0, occluded = 0;
  for (int k = 0; k < kBody25NumKeypoints; ++k) {
    // Fixed draw count per keypoint, so one keypoint's fate does not shift the others'.
    const double u_occ = rng.Uniform(), u_miss = rng.Uniform(), u_out = rng.Uniform();
    const double n_x = rng.Normal(), n_y = rng.Normal();
    const double o_x = rng.Normal(), o_y = rng.Normal();
    const double u_conf = rng.Uniform();
    if (!in_view[k]) continue;
    ++in_view_count;
    bool poor = false, outlier = false;
    if (noise.occlusion) {
      double d = 0.0;
      int id = -1;
      if (raster.At(pixel[k], &d, &id) &&
          ((id != q && d < depth[k] - noise.occlusion_margin_m) ||
           (id == q && d < depth[k] - noise.self_occlusion_margin_m))) {
        ++occluded;
        if (u_occ < noise.occluded_miss_prob) continue;
        poor = true;
      }
    }
    if (!poor && u_miss < noise.missed_joint_prob) {
      ++missed;
      continue;
    }
    if (!poor && u_out < noise.keypoint_outlier_prob) outlier = poor = true;
    double sigma = noise.keypoint_noise_px * (poor ? noise.occluded_noise_factor : 1.0);
    if (noise.per_keypoint_noise) sigma *= SynthKeypointNoiseFactor(k);
    Eigen::Vector2d uv = pixel[k] + sigma * Eigen::Vector2d(n_x, n_y);
    if (outlier) uv += noise.keypoint_outlier_px * Eigen::Vector2d(o_x, o_y);
    uv.x() = std::clamp(uv.x(), 0.0, W - 1.0);
    uv.y() = std::clamp(uv.y(), 0.0, H - 1.0);
    const double conf =
        poor ? 0.05 + (noise.poor_confidence_max - 0.05) * u_conf
             : noise.confidence_min + (noise.confidence_max - noise.confidence_min) * u_conf;
    kp.row(k) << uv.x(), uv.y(), conf;
    ++detected;
  }
  if (rng.Bernoulli(noise.left_right_swap_prob)) {
    for (const auto& [r, l] : lr_pairs) kp.row(r).swap(kp.row(l));
  }
  stats->keypoints_in_view += in_view_count;
  stats->keypoints_missed += missed;
  stats->keypoints_occluded += occluded;
  if (detected < noise.min_keypoints) {
    if (in_view_count > 0) ++stats->people_dropped;
    return false;
  }
  *kp_out = kp;
  return true;
}

}  // namespace

void SynthesizeDetections(const BodyModel& model, SynthCapture* capture,
                          std::vector<std::vector<Pw3dKeypoints>>* wearer_poses2d,
                          std::vector<std::vector<Pw3dKeypoints>>* bystander_poses2d) {
  const SynthOptions& o = capture->options;
  const NoiseProfile& noise = o.noise;
  const int N = capture->num_video_frames();
  const int P = static_cast<int>(capture->persons.size());
  const int B = static_cast<int>(capture->bystanders.size());
  const int W = o.image_width, H = o.image_height;
  const Eigen::Matrix3d& K = capture->intrinsics.camera_matrix;
  const std::vector<KeypointSource> sources = SynthKeypointSources(model, KeypointFormat::kBody25);
  const std::vector<std::pair<int, int>> lr_pairs = Body25LeftRightPairs();
  const std::vector<int>& coco_rows = Body25FromCoco18();

  wearer_poses2d->assign(P, std::vector<Pw3dKeypoints>(N, Pw3dKeypoints::Zero()));
  bystander_poses2d->assign(B, std::vector<Pw3dKeypoints>(N, Pw3dKeypoints::Zero()));
  capture->detections.assign(N, FrameDetections());
  const std::vector<SceneBody> bodies = SceneBodies(*capture);
  const int num_bodies = static_cast<int>(bodies.size());
  // The foreign keypoint model (off: the detector sees the joints themselves).
  const bool shifted = noise.keypoint_offset_scale > 0.0 || noise.keypoint_offset_jitter_m > 0.0;
  std::vector<RowMatrixX3d> offsets_in_joint;
  std::vector<std::vector<double>> rest_joints;
  if (shifted) {
    offsets_in_joint = KeypointOffsetsInJoint(bodies, noise, o.seed);
    for (const SceneBody& body : bodies) {
      rest_joints.emplace_back(3 * model.num_joints());
      RestJoints(model, body.betas->data(), static_cast<int>(body.betas->size()), rest_joints.back().data());
    }
  }

  for (int f = 0; f < N; ++f) {
    const Eigen::Matrix4d& cam_from_world = capture->cam_from_world[f];
    SynthRandom frame_rng(SynthSubSeed(o.seed, kDetectionFrame, f));
    const bool missed_frame = frame_rng.Bernoulli(noise.missed_frame_prob);
    DepthRaster raster(noise.occlusion ? W : 1, noise.occlusion ? H : 1);
    const std::vector<RowMatrixX3d> keypoints =
        FrameKeypointsInWorld(model, bodies, sources, f, noise, K, cam_from_world, &raster);
    std::vector<RowMatrixX3d> detector_keypoints;
    if (shifted) {
      detector_keypoints =
          OffsetKeypoints(model, bodies, rest_joints, offsets_in_joint, sources, f, keypoints);
    }
    FrameDetections& frame = capture->detections[f];
    frame.file_present = true;
    if (missed_frame) ++capture->stats.missed_frames;
    for (int q = 0; q < num_bodies; ++q) {
      const ProjectedKeypoints pk = ProjectKeypoints(keypoints[q], K, cam_from_world, W, H);
      const ProjectedKeypoints pk_detector =
          shifted ? ProjectKeypoints(detector_keypoints[q], K, cam_from_world, W, H) : pk;
      const Pw3dKeypoints clean = CleanCoco18(pk, coco_rows);
      if (q < P) {
        (*wearer_poses2d)[q][f] = clean;
      } else {
        (*bystander_poses2d)[q - P][f] = clean;
      }
      if (missed_frame) continue;
      SynthRandom rng(SynthSubSeed(o.seed, kDetectionPerson, DetectionIndex(f, bodies[q].seed_index)));
      KeypointMatrix kp;
      if (!SimulateDetector(pk_detector, q, raster, noise, lr_pairs, W, H, &rng, &capture->stats, &kp)) continue;
      PersonKeypoints person;
      person.person_id = -1;
      person.keypoints = o.keypoint_format == KeypointFormat::kBody25 ? kp : Body25ToCoco18(kp);
      frame.people.push_back(std::move(person));
    }
    frame_rng.Shuffle(&frame.people);
  }
}

}  // namespace synth_internal
}  // namespace vipcap
