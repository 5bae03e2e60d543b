// The hand-held camera and the AprilTag boards (docs/synthesis.md, "Camera" and "Boards").
//
// Camera at IMU-clock time t (all angles about the vertical y_G; (x, z) is the floor plane):
//   c(t)   smoothed centroid of the wearers' pelvis joints (Gaussian, σ = 0.7 s)
//   φ(t)   = φ_f + A sin(2π t / T + φ0)                       sweep around the subjects
//   r(t)   = r0 + ΔR sin(2π t / (0.61 T) + φ1)                distance
//   h(t)   = h0 + 0.06 sin(2π t / 7.3 s + φ2) + 0.012 sin(2π · 1.7 Hz · t + φ3)   height, bob
//   C(t)   = (c_x + r cos φ, h, c_z + r sin φ)
// looking at (c_x, pelvis height + 0.05 m, c_z), camera x level (no roll), then a hand-held
// wobble world_from_camera = R_look · Exp((tilt, pan, roll)) with each angle a sum of three
// sinusoids (random frequencies 0.15–1.2 Hz) of standard deviation camera_jitter_deg.
// φ_f, the "front", is perpendicular to the wearers' overall displacement when they travel
// more than 1 m (so walkers are filmed from the side), else the direction wearer 0 faces at
// t = 0; rotated by a random ±20°. r0 = max(camera_distance_m, what fits every wearer in the
// horizontal field of view, what keeps the nearest wearer fully in the vertical field of view
// at the nearest point of the distance variation).
//
// Boards: panels of board_rows × board_cols tag36h11 tags (MakeGridBoard, spacing = tag/4) on
// stands (centre 1.1 m above the floor), board_distance_m behind the subjects' smoothed path
// (opposite the front), four per base point at 2.1 m and 0.7 m left and right of it, each
// facing a point between the subjects and the middle of the camera sweep (±5° random). Base
// points: along the path every ≥ 2.8 m, plus two beyond each end of a travelled path. A panel
// closer than 0.6 m to a wearer's pelvis path, 0.9 m to the camera path, 1 m to another
// panel or half its width + 0.3 m to a sight line from the camera to a wearer (sampled every
// 0.25 s) is pushed 0.8 m further back (up to 3 times) or dropped; at most 48 panels. Ids run
// from 0, panel by panel.
#include <algorithm>
#include <cmath>
#include <limits>

#include "body/lbs.h"
#include "core/error.h"
#include "core/rotation.h"
#include "datasets/synth/apriltag_image.h"
#include "datasets/synth/synth_internal.h"

namespace vipcap::synth_internal {

CentroidPath::CentroidPath(const BodyModel& model, const std::vector<SynthPerson>& persons,
                           double sigma_s)
    : sigma_s_(sigma_s) {
  VIPCAP_CHECK(!persons.empty(), "no wearers");
  const int M = persons[0].motion.num_frames();
  rate_ = persons[0].motion.fps;
  centroid_.assign(M, Eigen::Vector2d::Zero());
  double sum_y = 0.0;
  for (const SynthPerson& person : persons) {
    const Eigen::Vector3d j0 = RestJointsOf(model, person.betas).row(0).transpose();
    std::vector<Eigen::Vector2d> xz(M);
    for (int k = 0; k < M; ++k) {
      const Eigen::Vector3d pelvis = j0 + person.motion.trans.row(k).transpose();
      xz[k] = Eigen::Vector2d(pelvis.x(), pelvis.z());
      centroid_[k] += xz[k] / static_cast<double>(persons.size());
      sum_y += pelvis.y();
    }
    pelvis_xz_.push_back(std::move(xz));
  }
  mean_pelvis_y_ = sum_y / (static_cast<double>(M) * persons.size());
}

Eigen::Vector2d CentroidPath::At(double t) const {
  const int M = num_samples();
  const double centre = std::clamp(t * rate_, 0.0, M - 1.0);
  const double radius = 3.0 * sigma_s_ * rate_;
  const int lo = std::max(0, static_cast<int>(std::floor(centre - radius)));
  const int hi = std::min(M - 1, static_cast<int>(std::ceil(centre + radius)));
  Eigen::Vector2d sum = Eigen::Vector2d::Zero();
  double weight = 0.0;
  for (int k = lo; k <= hi; ++k) {
    const double u = (k - centre) / (sigma_s_ * rate_);
    const double w = std::exp(-0.5 * u * u);
    sum += w * centroid_[k];
    weight += w;
  }
  return sum / weight;
}

namespace {

Eigen::Vector2d Rotate2(const Eigen::Vector2d& v, double angle) {
  // Rotation in the (x, z) plane by `angle` (counter-clockwise seen from above is +angle about
  // y_G: x → −z). RotY(a) maps (x, z) to (x cos a + z sin a, −x sin a + z cos a).
  return Eigen::Vector2d(std::cos(angle) * v.x() + std::sin(angle) * v.y(),
                         -std::sin(angle) * v.x() + std::cos(angle) * v.y());
}

struct Wobble {
  double amplitude[3], frequency[3], phase[3];
  double At(double t) const {
    double v = 0.0;
    for (int i = 0; i < 3; ++i) v += amplitude[i] * std::sin(2.0 * kPi * frequency[i] * t + phase[i]);
    return v;
  }
};

Wobble MakeWobble(SynthRandom* rng, double std_rad) {
  Wobble w;
  for (int i = 0; i < 3; ++i) {
    w.amplitude[i] = std_rad * std::sqrt(2.0 / 3.0);  // Σ a²/2 = std²
    w.frequency[i] = rng->Uniform(0.15, 1.2);
    w.phase[i] = rng->Uniform(0.0, 2.0 * kPi);
  }
  return w;
}

double MinDistance(const Eigen::Vector2d& q, const std::vector<Eigen::Vector2d>& points) {
  double d = std::numeric_limits<double>::infinity();
  for (const Eigen::Vector2d& p : points) d = std::min(d, (p - q).norm());
  return d;
}

// Distance from q to the nearest of the segments (a, b).
double MinDistance(const Eigen::Vector2d& q,
                   const std::vector<std::pair<Eigen::Vector2d, Eigen::Vector2d>>& segments) {
  double d = std::numeric_limits<double>::infinity();
  for (const auto& [a, b] : segments) {
    const Eigen::Vector2d ab = b - a;
    const double len2 = ab.squaredNorm();
    const double u = len2 > 0.0 ? std::clamp((q - a).dot(ab) / len2, 0.0, 1.0) : 0.0;
    d = std::min(d, (a + u * ab - q).norm());
  }
  return d;
}

}  // namespace

namespace {

// Intrinsics: no distortion, principal point at the image centre (pixel-centre convention).
void SetSynthIntrinsics(const SynthOptions& o, CameraIntrinsics* K) {
  K->image_width = o.image_width;
  K->image_height = o.image_height;
  const double f = o.focal_px > 0.0 ? o.focal_px : 0.9375 * o.image_width;
  K->camera_matrix << f, 0.0, 0.5 * (o.image_width - 1), 0.0, f, 0.5 * (o.image_height - 1), 0.0,
      0.0, 1.0;
  K->distortion = Eigen::VectorXd::Zero(5);
}

// The hand-held camera's path: an arc in front of the wearers' smoothed centroid, with a
// breathing distance and height and a wobble in every rotation axis.
struct CameraPath {
  const CentroidPath* centroid = nullptr;
  const SynthOptions* o = nullptr;
  Eigen::Vector2d front;  // from the wearers towards the camera (x, z)
  double phi_front = 0.0, r0 = 0.0, arc = 0.0, target_y = 0.0;
  double phase[4] = {0.0, 0.0, 0.0, 0.0};
  Wobble tilt, pan, roll;

  Eigen::Vector3d Centre(double t) const {
    const Eigen::Vector2d c = centroid->At(t);
    const double phi = phi_front + arc * std::sin(2.0 * kPi * t / o->camera_arc_period_s + phase[0]);
    const double r = r0 + o->camera_distance_variation_m *
                              std::sin(2.0 * kPi * t / (0.61 * o->camera_arc_period_s) + phase[1]);
    const double h = o->camera_height_m + 0.06 * std::sin(2.0 * kPi * t / 7.3 + phase[2]) +
                     0.012 * std::sin(2.0 * kPi * 1.7 * t + phase[3]);
    return Eigen::Vector3d(c.x() + r * std::cos(phi), h, c.y() + r * std::sin(phi));
  }

  // Looking at the centroid at pelvis height (+5 cm), y down, then the wobble.
  Eigen::Matrix4d CamFromWorld(double t) const {
    const Eigen::Vector3d C = Centre(t);
    const Eigen::Vector2d c = centroid->At(t);
    const Eigen::Vector3d target(c.x(), target_y, c.y());
    const Eigen::Vector3d z = (target - C).normalized();
    const Eigen::Vector3d down(0.0, -1.0, 0.0);
    const Eigen::Vector3d x = down.cross(z).normalized();
    const Eigen::Vector3d y = z.cross(x);
    Eigen::Matrix3d world_from_cam;
    world_from_cam << x, y, z;
    world_from_cam = world_from_cam * ExpSO3(Eigen::Vector3d(tilt.At(t), pan.At(t), roll.At(t)));
    Eigen::Matrix4d cam_from_world = Eigen::Matrix4d::Identity();
    cam_from_world.topLeftCorner<3, 3>() = world_from_cam.transpose();
    cam_from_world.topRightCorner<3, 1>() = -world_from_cam.transpose() * C;
    return cam_from_world;
  }
};

// The side the camera films from: across a travelled path, else where the first wearer faces;
// ±20°.
Eigen::Vector2d FrontDirection(const SynthCapture& capture, const CentroidPath& centroid,
                               SynthRandom* rng) {
  const double T = capture.duration_s;
  const Eigen::Vector2d start = centroid.At(0.0), end = centroid.At(T);
  Eigen::Vector2d front;
  const double side_sign = rng->Bernoulli(0.5) ? 1.0 : -1.0;
  if ((end - start).norm() > 1.0) {
    const Eigen::Vector2d d = (end - start).normalized();
    front = side_sign * Eigen::Vector2d(d.y(), -d.x());
  } else {
    const Eigen::Vector3d facing = ExpSO3(Eigen::Vector3d(
                                       capture.persons[0].motion.poses.block<1, 3>(0, 0).transpose())) *
                                   Eigen::Vector3d::UnitZ();
    front = Eigen::Vector2d(facing.x(), facing.z());
    front = front.norm() > 1e-6 ? Eigen::Vector2d(front.normalized()) : Eigen::Vector2d(0.0, 1.0);
  }
  return Rotate2(front, DegToRad(rng->Uniform(-20.0, 20.0)));
}

CameraPath PlanCameraPath(const SynthCapture& capture, const CentroidPath& centroid) {
  const SynthOptions& o = capture.options;
  const double f = capture.intrinsics.camera_matrix(0, 0);
  const double half_hfov = std::atan(0.5 * o.image_width / f);
  SynthRandom rng(SynthSubSeed(o.seed, kCamera));
  CameraPath path;
  path.centroid = &centroid;
  path.o = &o;
  path.front = FrontDirection(capture, centroid, &rng);
  path.phi_front = std::atan2(path.front.y(), path.front.x());
  // Distance that fits every wearer: lateral spread around the smoothed centroid.
  double spread = 0.0;
  const int M = centroid.num_samples();
  for (const auto& pelvis : centroid.pelvis_xz()) {
    for (int k = 0; k < M; k += std::max(1, M / 400)) {
      spread = std::max(spread, (pelvis[k] - centroid.At(k / centroid.rate())).norm());
    }
  }
  // Distance: every wearer fits the horizontal view (half width spread + 0.7 m), and the
  // nearest one, at r − spread, still fits vertically (0.9 m either side of the view centre).
  const double half_vfov = std::atan(0.5 * o.image_height / f);
  path.r0 = std::max({o.camera_distance_m, (spread + 0.7) / std::tan(half_hfov),
                      spread + o.camera_distance_variation_m + 0.9 / std::tan(half_vfov)});
  path.arc = DegToRad(o.camera_arc_deg);
  for (double& ph : path.phase) ph = rng.Uniform(0.0, 2.0 * kPi);
  const double jitter = DegToRad(o.camera_jitter_deg);
  path.tilt = MakeWobble(&rng, jitter);
  path.pan = MakeWobble(&rng, jitter);
  path.roll = MakeWobble(&rng, jitter);
  path.target_y = centroid.mean_pelvis_height() + 0.05;
  return path;
}

// What the boards must keep clear of: the camera's positions (at the frames and every 0.25 s:
// short captures) and the sight lines from the camera to every wearer.
struct KeepClear {
  std::vector<Eigen::Vector2d> camera_xz, wearer_xz;
  std::vector<std::pair<Eigen::Vector2d, Eigen::Vector2d>> sight_lines;
};

KeepClear CollectKeepClear(const CameraPath& path, const CentroidPath& centroid, double T,
                           const std::vector<Eigen::Vector2d>& camera_xz_at_frames) {
  KeepClear k;
  k.camera_xz = camera_xz_at_frames;
  const int M = centroid.num_samples();
  for (double t = 0.0; t <= T; t += 0.25) {
    const Eigen::Vector3d C = path.Centre(t);
    k.camera_xz.emplace_back(C.x(), C.z());
    const int i = std::min(M - 1, static_cast<int>(std::lround(t * centroid.rate())));
    for (const auto& pelvis : centroid.pelvis_xz()) {
      k.sight_lines.emplace_back(Eigen::Vector2d(C.x(), C.z()), pelvis[i]);
    }
  }
  for (const auto& pelvis : centroid.pelvis_xz()) {
    for (int i = 0; i < M; i += std::max(1, static_cast<int>(centroid.rate() / 10))) {
      k.wearer_xz.push_back(pelvis[i]);
    }
  }
  return k;
}

// Upright tag panels (board_rows × board_cols tags each) in one board, its corners in F^G.
struct PanelBuilder {
  BoardGrid grid;
  double width = 0.0, height = 0.0;
  int tags_per_panel = 0;
  std::vector<Eigen::Vector2d> centres;  // (x, z)

  explicit PanelBuilder(const SynthOptions& o) {
    grid.rows = o.board_rows;
    grid.cols = o.board_cols;
    grid.tag_size_m = o.tag_size_m;
    grid.spacing_m = 0.25 * o.tag_size_m;
    width = grid.cols * grid.tag_size_m + (grid.cols - 1) * grid.spacing_m;
    height = grid.rows * grid.tag_size_m + (grid.rows - 1) * grid.spacing_m;
    tags_per_panel = grid.rows * grid.cols;
  }
  // One panel centred at q (x, z), its front facing `normal` (x, z).
  void Add(const Eigen::Vector2d& q, const Eigen::Vector2d& normal, Board* board) {
    const Eigen::Vector3d z_b = -Eigen::Vector3d(normal.x(), 0.0, normal.y()).normalized();
    const Eigen::Vector3d y_b(0.0, -1.0, 0.0);  // into the board, down, and right = y × z
    const Eigen::Vector3d x_b = y_b.cross(z_b);
    const Eigen::Vector3d origin =
        Eigen::Vector3d(q.x(), 1.1, q.y()) - 0.5 * width * x_b - 0.5 * height * y_b;
    Eigen::Matrix3d world_from_board;
    world_from_board << x_b, y_b, z_b;
    grid.first_id = static_cast<int>(centres.size()) * tags_per_panel;
    for (const BoardTag& tag : MakeGridBoard(grid, "tag36h11").tags) {
      BoardTag world_tag;
      world_tag.id = tag.id;
      for (int i = 0; i < 4; ++i) {
        world_tag.corners_in_board[i] = origin + world_from_board * tag.corners_in_board[i];
      }
      board->tags.push_back(world_tag);
    }
    centres.push_back(q);
  }
};

// Base points along the smoothed path, ≥ 2.8 m apart, plus two beyond each end of a travelled
// path (the camera looks past the subjects along it near the ends).
std::vector<Eigen::Vector2d> PanelBases(const CentroidPath& centroid, double T) {
  std::vector<Eigen::Vector2d> bases;
  for (double t = 0.0; t <= T + 1e-9; t += 0.25) {
    const Eigen::Vector2d c = centroid.At(t);
    if (bases.empty() || (c - bases.back()).norm() >= 2.8) bases.push_back(c);
  }
  const Eigen::Vector2d start = centroid.At(0.0), end = centroid.At(T);
  if ((end - start).norm() > 1.0) {
    const double d = std::min(1.0, 0.5 * T);
    const Eigen::Vector2d head = (start - centroid.At(d)).normalized();
    const Eigen::Vector2d tail = (end - centroid.At(T - d)).normalized();
    for (int i = 1; i <= 2; ++i) {
      bases.push_back(start + 2.8 * i * head);
      bases.push_back(end + 2.8 * i * tail);
    }
  }
  return bases;
}

// Panels behind the wearers (seen from the camera) wherever they keep clear of the wearers,
// the camera, each other and the sight lines; their centres.
std::vector<Eigen::Vector2d> PlaceBoards(const SynthOptions& o, const CameraPath& path,
                                         const CentroidPath& centroid, double T,
                                         const KeepClear& clear, Board* board) {
  SynthRandom board_rng(SynthSubSeed(o.seed, kBoard));
  PanelBuilder panels(o);
  *board = Board();
  board->family = "tag36h11";
  board->tag_size_m = o.tag_size_m;
  board->up_in_board = Eigen::Vector3d::UnitY();  // the corners are in F^G: y is up
  const Eigen::Vector2d front = path.front, lateral(-front.y(), front.x());
  constexpr int kMaxPanels = 48;
  const int max_panels =
      std::min(kMaxPanels, GetAprilTagLayout("tag36h11").num_codes / panels.tags_per_panel);
  for (const Eigen::Vector2d& c : PanelBases(centroid, T)) {
    for (double offset : {-2.1, -0.7, 0.7, 2.1}) {
      if (static_cast<int>(panels.centres.size()) >= max_panels) break;
      for (int attempt = 0; attempt < 4; ++attempt) {
        const Eigen::Vector2d q =
            c - (o.board_distance_m + 0.8 * attempt) * front + offset * lateral;
        if (MinDistance(q, clear.wearer_xz) < 0.6 || MinDistance(q, clear.camera_xz) < 0.9 ||
            MinDistance(q, panels.centres) < 1.0 ||
            MinDistance(q, clear.sight_lines) < 0.5 * panels.width + 0.3) {
          continue;
        }
        // Facing a point between the subjects and the middle of the camera's sweep, ±5°.
        const Eigen::Vector2d aim = c + 0.5 * path.r0 * front;
        panels.Add(q, Rotate2((aim - q).normalized(), DegToRad(board_rng.Uniform(-5.0, 5.0))), board);
        break;
      }
    }
  }
  if (board->tags.empty()) {
    // Nowhere free: one panel far behind (never empty, the format needs ≥ 1 tag).
    panels.Add(centroid.At(0.5 * T) - (o.board_distance_m + 3.0) * front, front, board);
  }
  std::string problem;
  VIPCAP_CHECK(board->Check(&problem), "synthesised board is invalid: ", problem);
  return panels.centres;
}

}  // namespace

void PlanCameraAndBoards(const BodyModel& model, const CentroidPath& centroid,
                         SynthCapture* capture) {
  const SynthOptions& o = capture->options;
  SetSynthIntrinsics(o, &capture->intrinsics);
  const CameraPath path = PlanCameraPath(*capture, centroid);
  capture->cam_from_world.clear();
  std::vector<Eigen::Vector2d> camera_xz;
  for (int i = 0; i < capture->num_video_frames(); ++i) {
    const double t = capture->video_times[i];
    capture->cam_from_world.push_back(path.CamFromWorld(t));
    const Eigen::Vector3d C = path.Centre(t);
    camera_xz.emplace_back(C.x(), C.z());
  }
  const KeepClear clear = CollectKeepClear(path, centroid, capture->duration_s, camera_xz);
  const std::vector<Eigen::Vector2d> panels =
      PlaceBoards(o, path, centroid, capture->duration_s, clear, &capture->board);
  // Room: everything that must be inside the walls, plus a margin.
  double extent = 0.0;
  for (const auto* set : {&clear.wearer_xz, &clear.camera_xz, &panels}) {
    for (const Eigen::Vector2d& p : *set) extent = std::max(extent, p.cwiseAbs().maxCoeff());
  }
  capture->room_half_size_m = std::max(6.0, extent + 2.5);
  (void)model;
}

}  // namespace vipcap::synth_internal
