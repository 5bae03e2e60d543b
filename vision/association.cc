#include "vision/association.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <numeric>

#include <Eigen/Cholesky>
#include <Eigen/LU>

#include "core/error.h"

namespace vipcap {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr double kPi = 3.14159265358979323846;
constexpr double kEps = 1e-9;

bool Usable(const DetectionKeypoints& d, int k, double min_confidence) {
  return d(k, 2) > min_confidence && std::isfinite(d(k, 0)) && std::isfinite(d(k, 1));
}

bool SpansOverlap(const Tracklet& a, const Tracklet& b) {
  return !(a.last_frame() < b.first_frame() || b.last_frame() < a.first_frame());
}

// gain(t, w) = frames(t) · (max_cost − cost); -inf when not eligible.
double Gain(const std::vector<Tracklet>& tracklets, const Eigen::MatrixXd& cost, int t, int w,
            double max_cost) {
  const double c = cost(t, w);
  if (!std::isfinite(c) || !(c < max_cost)) return -kInf;
  return tracklets[t].size() * (max_cost - c);
}

// Limb directions (unit, image) of projected joints px where both ends are visible and the limb
// is at least min_limb_length_px long; the others are zero and not visible.
void SetLimbDirections(const Eigen::Matrix<double, kSmplNumJoints, 2>& px,
                       const std::array<bool, kSmplNumJoints>& visible, double min_limb_length_px,
                       WearerFrame2D* out) {
  const auto& limbs = AssociationLimbs();
  for (int l = 0; l < kNumAssociationLimbs; ++l) {
    out->limb_direction[l].setZero();
    out->limb_visible[l] = false;
    const int a = limbs[l].from_joint, b = limbs[l].to_joint;
    if (!visible[a] || !visible[b]) continue;
    const Eigen::Vector2d d = (px.row(b) - px.row(a)).transpose();
    const double len = d.norm();
    if (!(len >= min_limb_length_px) || len <= 0.0) continue;
    out->limb_direction[l] = d / len;
    out->limb_visible[l] = true;
  }
}

}  // namespace

const std::array<AssociationLimb, kNumAssociationLimbs>& AssociationLimbs() {
  static const std::array<AssociationLimb, kNumAssociationLimbs> limbs = {{
      {kLeftShoulder, kLeftElbow, "left upper arm"},
      {kLeftElbow, kLeftWrist, "left lower arm"},
      {kRightShoulder, kRightElbow, "right upper arm"},
      {kRightElbow, kRightWrist, "right lower arm"},
      {kLeftHip, kLeftKnee, "left upper leg"},
      {kLeftKnee, kLeftAnkle, "left lower leg"},
      {kRightHip, kRightKnee, "right upper leg"},
      {kRightKnee, kRightAnkle, "right lower leg"},
      {kPelvis, kNeck, "torso"},
      {kLeftShoulder, kRightShoulder, "shoulder line"},
      {kLeftHip, kRightHip, "hip line"},
  }};
  return limbs;
}

bool WearerFrame2D::InView() const {
  for (bool v : limb_visible) {
    if (v) return true;
  }
  if (has_position) {
    for (bool v : joint_visible) {
      if (v) return true;
    }
  }
  return false;
}

bool WearerFrame2D::HasPrediction() const { return has_joints_in_cam || InView(); }

bool ProjectionOptions::Check() const {
  return min_depth_m > 0.0 && min_limb_length_px >= 0.0 && image_width >= 0 && image_height >= 0;
}

bool AssociationOptions::Check() const {
  return max_cost > 0.0 && min_confidence >= 0.0 && min_limb_length_px >= 0.0 &&
         out_of_view_cost >= 0.0 && position_weight >= 0.0 && position_scale_px > 0.0 &&
         min_evidence_frames >= 1 && max_exchange_rounds >= 0 && relative_max_cost >= 0.0 &&
         min_adaptive_max_cost >= 0.0 && min_align_keypoints >= 3 && align_iterations >= 0 &&
         align_robust_scale_px > 0.0 && tracklet_cost_quantile <= 1.0 &&
         translation_weight >= 0.0 && continuity_weight >= 0.0 && offset_tolerance_m >= 0.0 &&
         offset_scale_m > 0.0 && offset_depth_ratio >= 1.0 && offset_drift_mps >= 0.0 &&
         offset_window_s >= 0.0 &&
         offset_end_frames >= 1 && frame_rate_hz > 0.0 && bridge_max_frames >= 0 &&
         bridge_max_gap_frames >= 0 && bridge_max_jump_cost >= 0.0 &&
         bridge_max_jump_cost <= 1.0 && bridge_max_px > 0.0 && continuity_max_px >= 0.0 &&
         continuity_ratio > 1.0 && continuity_min_keypoints >= 1;
}

std::string AssociationSummary::BriefReport() const {
  return StrCat("association: ", num_assigned_tracklets, " of ", num_tracklets,
                " tracklets assigned to ", num_wearers, " wearers, objective ", greedy_objective,
                " (greedy) -> ", objective, " after ", num_exchange_rounds, " exchange rounds",
                num_bridged_tracklets > 0
                    ? StrCat(", ", num_bridged_tracklets, " short tracklets by gap filling")
                    : std::string(),
                num_continued_tracklets > 0
                    ? StrCat(", ", num_continued_tracklets, " by 2D continuity")
                    : std::string());
}

WearerFrame2D ProjectWearerFrame(const Eigen::Matrix<double, kSmplNumJoints, 3>& joints_in_world,
                                 const Eigen::Matrix3d& camera_matrix,
                                 const Eigen::Matrix4d& cam_from_world,
                                 const ProjectionOptions& options) {
  VIPCAP_CHECK(options.Check(), "invalid ProjectionOptions");
  WearerFrame2D out;
  const Eigen::Matrix3d rotation = cam_from_world.topLeftCorner<3, 3>();
  const Eigen::Vector3d translation = cam_from_world.topRightCorner<3, 1>();
  std::array<bool, kSmplNumJoints> visible{};
  Eigen::Matrix<double, kSmplNumJoints, 2> px;
  for (int j = 0; j < kSmplNumJoints; ++j) {
    const Eigen::Vector3d joint_in_cam =
        rotation * joints_in_world.row(j).transpose() + translation;
    px.row(j).setZero();
    if (!joint_in_cam.allFinite() || !(joint_in_cam.z() > options.min_depth_m)) continue;
    const Eigen::Vector3d h = camera_matrix * (joint_in_cam / joint_in_cam.z());
    px.row(j) = h.head<2>().transpose();
    bool ok = h.head<2>().allFinite();
    if (options.image_width > 0 && options.image_height > 0) {
      ok = ok && h.x() >= 0.0 && h.x() < options.image_width && h.y() >= 0.0 &&
           h.y() < options.image_height;
    }
    visible[j] = ok;
  }
  SetLimbDirections(px, visible, options.min_limb_length_px, &out);
  out.camera_matrix = camera_matrix;
  out.cam_from_world_rotation = rotation;
  for (int j = 0; j < kSmplNumJoints; ++j) {
    const Eigen::Vector3d joint_in_cam =
        rotation * joints_in_world.row(j).transpose() + translation;
    if (joint_in_cam.allFinite()) {
      out.joints_in_cam.row(j) = joint_in_cam.transpose();
      out.has_joints_in_cam = true;
    } else {
      out.joints_in_cam.row(j).setConstant(std::numeric_limits<double>::quiet_NaN());
    }
  }
  if (options.with_position) {
    out.has_position = true;
    out.joint_px = px;
    out.joint_visible = visible;
  }
  return out;
}

bool AlignWearerToDetection(const DetectionKeypoints& detection, const WearerFrame2D& wearer,
                            const AssociationOptions& options, Eigen::Vector3d* t_in_cam) {
  VIPCAP_CHECK(detection.rows() == kSmplNumJoints, "detections need ", kSmplNumJoints,
               " keypoints in SMPL-joint order, got ", detection.rows());
  if (!wearer.has_joints_in_cam) return false;
  const Eigen::Matrix3d& k = wearer.camera_matrix;
  const Eigen::Matrix3d k_inv = k.inverse();
  if (!k_inv.allFinite()) return false;
  // Shared keypoints: P_j (camera frame, m) and the detection's normalised image point (a, b).
  std::vector<int> joints;
  std::vector<Eigen::Vector2d> ray;
  for (int j = 0; j < kSmplNumJoints; ++j) {
    if (!Usable(detection, j, options.min_confidence) || !wearer.joints_in_cam.row(j).allFinite())
      continue;
    const Eigen::Vector3d m = k_inv * Eigen::Vector3d(detection(j, 0), detection(j, 1), 1.0);
    if (!m.allFinite() || std::abs(m.z()) < kEps) continue;
    joints.push_back(j);
    ray.emplace_back(m.x() / m.z(), m.y() / m.z());
  }
  const int n = static_cast<int>(joints.size());
  if (n < options.min_align_keypoints) return false;
  // (P + t)_x = a (P + t)_z and (P + t)_y = b (P + t)_z: linear in t,
  //   t_x − a t_z = a P_z − P_x,   t_y − b t_z = b P_z − P_y.
  std::vector<double> weight(n);
  for (int i = 0; i < n; ++i) weight[i] = detection(joints[i], 2);
  Eigen::Vector3d t = Eigen::Vector3d::Zero();
  for (int iteration = 0; iteration <= options.align_iterations; ++iteration) {
    Eigen::Matrix3d normal = Eigen::Matrix3d::Zero();
    Eigen::Vector3d rhs = Eigen::Vector3d::Zero();
    for (int i = 0; i < n; ++i) {
      const Eigen::Vector3d p = wearer.joints_in_cam.row(joints[i]).transpose();
      const double a = ray[i].x(), b = ray[i].y();
      const Eigen::Vector3d row_x(1.0, 0.0, -a), row_y(0.0, 1.0, -b);
      normal += weight[i] * (row_x * row_x.transpose() + row_y * row_y.transpose());
      rhs += weight[i] * (row_x * (a * p.z() - p.x()) + row_y * (b * p.z() - p.y()));
    }
    const Eigen::Vector3d next = normal.ldlt().solve(rhs);
    if (!next.allFinite()) return false;
    t = next;
    if (iteration == options.align_iterations) break;
    // Cauchy re-weighting by the reprojection error (px): outliers, swapped sides.
    for (int i = 0; i < n; ++i) {
      const Eigen::Vector3d q = wearer.joints_in_cam.row(joints[i]).transpose() + t;
      if (!(q.z() > kEps)) {
        weight[i] = 0.0;
        continue;
      }
      const Eigen::Vector3d h = k * (q / q.z());
      const double e = std::hypot(h.x() - detection(joints[i], 0), h.y() - detection(joints[i], 1));
      const double r = e / options.align_robust_scale_px;
      weight[i] = detection(joints[i], 2) / (1.0 + r * r);
    }
  }
  *t_in_cam = t;
  return true;
}

namespace {

// The wearer's prediction with its joints moved by t (camera frame): limb directions of the
// re-projected joints; a joint is usable when it is in front of the camera.
WearerFrame2D MovedPrediction(const WearerFrame2D& wearer, const Eigen::Vector3d& t,
                              double min_depth_m, double min_limb_length_px) {
  WearerFrame2D out;
  std::array<bool, kSmplNumJoints> visible{};
  Eigen::Matrix<double, kSmplNumJoints, 2> px = Eigen::Matrix<double, kSmplNumJoints, 2>::Zero();
  for (int j = 0; j < kSmplNumJoints; ++j) {
    const Eigen::Vector3d q = wearer.joints_in_cam.row(j).transpose() + t;
    if (!q.allFinite() || !(q.z() > min_depth_m)) continue;
    const Eigen::Vector3d h = wearer.camera_matrix * (q / q.z());
    px.row(j) = h.head<2>().transpose();
    visible[j] = h.head<2>().allFinite();
  }
  SetLimbDirections(px, visible, min_limb_length_px, &out);
  out.joint_px = px;
  out.joint_visible = visible;
  return out;
}

}  // namespace

namespace {

// DetectionWearerCost, also returning the fitted camera-frame translation (*fitted = whether
// there is one).
double FrameCost(const DetectionKeypoints& detection, const WearerFrame2D& wearer,
                 const AssociationOptions& options, Eigen::Vector3d* t_in_cam, bool* fitted) {
  VIPCAP_CHECK(detection.rows() == kSmplNumJoints, "detections need ", kSmplNumJoints,
               " keypoints in SMPL-joint order, got ", detection.rows());
  *fitted = false;
  if (!wearer.known) return std::numeric_limits<double>::quiet_NaN();
  const bool align = options.align_translation && wearer.has_joints_in_cam;
  if (!align && !wearer.InView()) return options.out_of_view_cost;
  WearerFrame2D moved;
  if (align) {
    Eigen::Vector3d& t = *t_in_cam;
    if (!AlignWearerToDetection(detection, wearer, options, &t)) {
      return std::numeric_limits<double>::quiet_NaN();
    }
    *fitted = true;
    moved = MovedPrediction(wearer, t, /*min_depth_m=*/1e-3, options.min_limb_length_px);
  }
  const WearerFrame2D& prediction = align ? moved : wearer;
  const auto& limbs = AssociationLimbs();
  double limb_sum = 0.0, limb_weight = 0.0;
  for (int l = 0; l < kNumAssociationLimbs; ++l) {
    if (!prediction.limb_visible[l]) continue;
    const int a = limbs[l].from_joint, b = limbs[l].to_joint;
    if (!Usable(detection, a, options.min_confidence) ||
        !Usable(detection, b, options.min_confidence)) {
      continue;
    }
    const Eigen::Vector2d d(detection(b, 0) - detection(a, 0), detection(b, 1) - detection(a, 1));
    const double len = d.norm();
    if (!(len >= options.min_limb_length_px) || len <= 0.0) continue;
    const Eigen::Vector2d u = d / len;
    const Eigen::Vector2d& p = prediction.limb_direction[l];
    const double cross = u.x() * p.y() - u.y() * p.x();
    const double angle = std::atan2(std::abs(cross), u.dot(p));  // [0, π]
    const double w = std::min(detection(a, 2), detection(b, 2));
    limb_sum += w * angle / kPi;
    limb_weight += w;
  }
  double pos_sum = 0.0, pos_weight = 0.0;
  if (wearer.has_position && options.position_weight > 0.0) {
    for (int j = 0; j < kSmplNumJoints; ++j) {
      if (!wearer.joint_visible[j] || !Usable(detection, j, options.min_confidence)) continue;
      const double dist = std::hypot(detection(j, 0) - wearer.joint_px(j, 0),
                                     detection(j, 1) - wearer.joint_px(j, 1));
      pos_sum += detection(j, 2) * std::min(1.0, dist / options.position_scale_px);
      pos_weight += detection(j, 2);
    }
  }
  const bool has_limbs = limb_weight > 0.0, has_pos = pos_weight > 0.0;
  if (has_limbs && has_pos) {
    return (limb_sum / limb_weight + options.position_weight * pos_sum / pos_weight) /
           (1.0 + options.position_weight);
  }
  if (has_limbs) return limb_sum / limb_weight;
  if (has_pos) return pos_sum / pos_weight;
  return std::numeric_limits<double>::quiet_NaN();
}

// r of OffsetConsistencyCost / OffsetJumpCost: |d| with its component along the camera axis
// divided by offset_depth_ratio.
double OffsetDistance(const Eigen::Vector3d& d, const Eigen::Vector3d& view_axis,
                      const AssociationOptions& options) {
  const double along = d.dot(view_axis);
  const Eigen::Vector3d across = d - along * view_axis;
  return std::sqrt(across.squaredNorm() + std::pow(along / options.offset_depth_ratio, 2));
}

double Clamp01(double x) { return std::min(1.0, std::max(0.0, x)); }

// Quantile q ∈ [0, 1] of v (linear interpolation between order statistics); q < 0 = the mean.
double Quantile(std::vector<double> v, double q) {
  VIPCAP_CHECK(!v.empty(), "quantile of nothing");
  const int n = static_cast<int>(v.size());
  if (q < 0.0) return std::accumulate(v.begin(), v.end(), 0.0) / n;
  std::sort(v.begin(), v.end());
  const double at = q * (n - 1);
  const int lo = static_cast<int>(std::floor(at));
  const int hi = std::min(n - 1, lo + 1);
  return v[lo] + (at - lo) * (v[hi] - v[lo]);
}

// Per-coordinate median of points[begin, end).
Eigen::Vector3d MedianPoint(const std::vector<Eigen::Vector3d>& points, int begin, int end) {
  Eigen::Vector3d m;
  for (int k = 0; k < 3; ++k) {
    std::vector<double> c;
    for (int i = begin; i < end; ++i) c.push_back(points[i](k));
    m(k) = Quantile(c, 0.5);
  }
  return m;
}

}  // namespace

double DetectionWearerCost(const DetectionKeypoints& detection, const WearerFrame2D& wearer,
                           const AssociationOptions& options) {
  Eigen::Vector3d t;
  bool fitted;
  return FrameCost(detection, wearer, options, &t, &fitted);
}

double OffsetConsistencyCost(const std::vector<Eigen::Vector3d>& offsets,
                             const std::vector<Eigen::Vector3d>& view_axes,
                             const std::vector<double>& time_s,
                             const AssociationOptions& options) {
  const int n = static_cast<int>(offsets.size());
  VIPCAP_CHECK(view_axes.size() == offsets.size() && time_s.size() == offsets.size(),
               "offsets, view axes and times differ in length");
  if (n <= 1) return 0.0;
  // Windows of about offset_window_s in time, each judged around its own median: over a long
  // take the wearer's trajectory estimate drifts by more than any cone from one centre allows.
  const auto [lo, hi] = std::minmax_element(time_s.begin(), time_s.end());
  const double span = *hi - *lo;
  const int windows =
      options.offset_window_s > 0.0
          ? std::max(1, static_cast<int>(std::lround(span / options.offset_window_s)))
          : 1;
  std::vector<std::vector<int>> members(windows);
  for (int i = 0; i < n; ++i) {
    const int w =
        span > 0.0 ? std::min(windows - 1, static_cast<int>((time_s[i] - *lo) / span * windows))
                   : 0;
    members[w].push_back(i);
  }
  std::vector<double> terms;
  terms.reserve(n);
  for (const std::vector<int>& m : members) {
    if (m.empty()) continue;
    std::vector<Eigen::Vector3d> points;
    std::vector<double> times;
    for (const int i : m) {
      points.push_back(offsets[i]);
      times.push_back(time_s[i]);
    }
    const Eigen::Vector3d centre = MedianPoint(points, 0, static_cast<int>(points.size()));
    const double mid_time = Quantile(times, 0.5);
    for (const int i : m) {
      const double r = OffsetDistance(offsets[i] - centre, view_axes[i], options);
      const double allowed =
          options.offset_tolerance_m + options.offset_drift_mps * std::abs(time_s[i] - mid_time);
      terms.push_back(Clamp01((r - allowed) / options.offset_scale_m));
    }
  }
  return Quantile(terms, options.tracklet_cost_quantile);
}

double OffsetJumpCost(const TrackletOffset& before, const TrackletOffset& after,
                      const AssociationOptions& options) {
  if (!before.valid() || !after.valid()) return 0.0;
  const double r =
      OffsetDistance(after.first_in_world - before.last_in_world, after.first_view_axis, options);
  const double gap_s = std::abs(after.first_frame - before.last_frame) / options.frame_rate_hz;
  return Clamp01((r - options.offset_tolerance_m - options.offset_drift_mps * gap_s) /
                 options.offset_scale_m);
}

std::vector<Eigen::Vector3d> FootContactTrajectory(
    const std::vector<Eigen::Matrix<double, kSmplNumJoints, 3>>& joints_in_world,
    const std::vector<bool>& valid, double stance_hysteresis_m) {
  VIPCAP_CHECK(valid.size() == joints_in_world.size(), "valid has ", valid.size(),
               " entries for ", joints_in_world.size(), " frames");
  const int n = static_cast<int>(joints_in_world.size());
  const double nan = std::numeric_limits<double>::quiet_NaN();
  std::vector<Eigen::Vector3d> out(n, Eigen::Vector3d::Constant(nan));
  constexpr int kFeet[2] = {kLeftFoot, kRightFoot};
  int prev = -1;    // last valid frame
  int stance = -1;  // 0 / 1: index into kFeet
  for (int f = 0; f < n; ++f) {
    const auto& j = joints_in_world[f];
    if (!valid[f] || !j.row(kPelvis).allFinite() || !j.row(kLeftFoot).allFinite() ||
        !j.row(kRightFoot).allFinite()) {
      continue;
    }
    const Eigen::Vector3d pelvis = j.row(kPelvis).transpose();
    if (prev < 0) {
      out[f] = pelvis;
    } else {
      const auto& p = joints_in_world[prev];
      // The stance foot: the lower one over both frames, kept unless the other is clearly lower.
      double height[2];
      for (int k = 0; k < 2; ++k) height[k] = std::max(p(kFeet[k], 1), j(kFeet[k], 1));
      const int lower = height[0] <= height[1] ? 0 : 1;
      if (stance < 0 || (lower != stance && height[lower] < height[stance] - stance_hysteresis_m)) {
        stance = lower;
      }
      Eigen::Vector3d step = pelvis - p.row(kPelvis).transpose();  // the joints' own motion
      if (prev == f - 1) {
        const Eigen::Vector3d now = pelvis - j.row(kFeet[stance]).transpose();
        const Eigen::Vector3d before =
            p.row(kPelvis).transpose() - p.row(kFeet[stance]).transpose();
        step.x() = now.x() - before.x();
        step.z() = now.z() - before.z();
      }
      out[f] = out[prev] + step;
    }
    prev = f;
  }
  return out;
}

TrackletEvidence TrackletWearerEvidence(const DetectionSequence& detections,
                                        const std::vector<Tracklet>& tracklets,
                                        const std::vector<std::vector<WearerFrame2D>>& predicted,
                                        const AssociationOptions& options) {
  VIPCAP_CHECK(options.Check(), "invalid AssociationOptions");
  const int num_wearers = static_cast<int>(predicted.size());
  for (int w = 0; w < num_wearers; ++w) {
    VIPCAP_CHECK(predicted[w].size() == detections.size(), "wearer ", w, ": ", predicted[w].size(),
                 " predicted frames for ", detections.size(), " detection frames");
  }
  TrackletEvidence evidence;
  evidence.cost.resize(tracklets.size(), num_wearers);
  evidence.offset.assign(tracklets.size(), std::vector<TrackletOffset>(num_wearers));
  for (int t = 0; t < static_cast<int>(tracklets.size()); ++t) {
    const Tracklet& tr = tracklets[t];
    for (int w = 0; w < num_wearers; ++w) {
      std::vector<double> frame_costs;
      // Offsets o(f) = Rᵀ t − shift of the frames with a fit, their camera axes and times.
      std::vector<Eigen::Vector3d> offsets, axes;
      std::vector<double> times;
      std::vector<int> fit_frames;
      for (int i = 0; i < tr.size(); ++i) {
        const int f = tr.frames[i];
        VIPCAP_CHECK(f >= 0 && f < static_cast<int>(detections.size()) && tr.detections[i] >= 0 &&
                         tr.detections[i] < static_cast<int>(detections[f].size()),
                     "tracklet ", t, " refers to a detection that does not exist");
        const WearerFrame2D& wearer = predicted[w][f];
        Eigen::Vector3d t_in_cam;
        bool fitted = false;
        const double c =
            FrameCost(detections[f][tr.detections[i]], wearer, options, &t_in_cam, &fitted);
        if (!std::isnan(c)) frame_costs.push_back(c);
        // A fit without limb evidence (no limb in both) still says where the wearer would be.
        if (!fitted) continue;
        const Eigen::Matrix3d world_from_cam = wearer.cam_from_world_rotation.transpose();
        const Eigen::Vector3d o = world_from_cam * t_in_cam - wearer.trajectory_shift_in_world;
        if (!o.allFinite()) continue;
        offsets.push_back(o);
        axes.push_back(world_from_cam.col(2));
        times.push_back(f / options.frame_rate_hz);
        fit_frames.push_back(f);
      }
      TrackletOffset& off = evidence.offset[t][w];
      off.num_fits = static_cast<int>(offsets.size());
      if (off.valid()) {
        const int k = std::min(off.num_fits, options.offset_end_frames);
        off.first_frame = fit_frames.front();
        off.last_frame = fit_frames.back();
        off.first_in_world = MedianPoint(offsets, 0, k);
        off.last_in_world = MedianPoint(offsets, off.num_fits - k, off.num_fits);
        off.first_view_axis = axes.front();
        off.last_view_axis = axes.back();
        off.consistency = OffsetConsistencyCost(offsets, axes, times, options);
      }
      const int n = static_cast<int>(frame_costs.size());
      if (n < options.min_evidence_frames) {
        evidence.cost(t, w) = kInf;
        continue;
      }
      const double limb = Quantile(frame_costs, options.tracklet_cost_quantile);
      double cost = limb;
      // Capped at 1 (or the limb cost when it is above): anything that high is ineligible.
      if (off.valid() && off.consistency > 0.0) {
        cost = std::min(limb + options.translation_weight * off.consistency, std::max(1.0, limb));
      }
      evidence.cost(t, w) = cost;
    }
  }
  return evidence;
}

Eigen::MatrixXd TrackletWearerCosts(const DetectionSequence& detections,
                                    const std::vector<Tracklet>& tracklets,
                                    const std::vector<std::vector<WearerFrame2D>>& predicted,
                                    const AssociationOptions& options) {
  return TrackletWearerEvidence(detections, tracklets, predicted, options).cost;
}

namespace {

// The continuity penalties between consecutive tracklets of one wearer (AssignTracklets with
// evidence). Inactive (all zero) without offsets or with continuity_weight = 0.
class Continuity {
 public:
  // gain: the pairs' gains at the thresholds in use (the penalty is a fraction of them).
  Continuity(const std::vector<Tracklet>& tracklets, const TrackletEvidence* evidence,
             const Eigen::MatrixXd& gain, const AssociationOptions& options)
      : tracklets_(tracklets), evidence_(evidence), gain_(gain), options_(options) {
    active_ = evidence != nullptr && options.continuity_weight > 0.0;
    if (active_) {
      VIPCAP_CHECK(evidence->offset.size() == tracklets.size(), "evidence has ",
                   evidence->offset.size(), " offset rows for ", tracklets.size(), " tracklets");
    }
  }
  bool active() const { return active_; }
  // Penalty for wearer w taking `after` right after `before` (before ends before after starts).
  double Penalty(int before, int after, int w) const {
    if (!active_) return 0.0;
    const double jump =
        OffsetJumpCost(evidence_->offset[before][w], evidence_->offset[after][w], options_);
    if (!(jump > 0.0)) return 0.0;
    return options_.continuity_weight * jump *
           std::max(0.0, std::min(gain_(before, w), gain_(after, w)));
  }
  // Σ over wearers of the penalties of their consecutive tracklets.
  double Total(const std::vector<int>& owner, int num_wearers) const {
    if (!active_) return 0.0;
    double total = 0.0;
    for (int w = 0; w < num_wearers; ++w) {
      std::vector<int> chain;
      for (int t = 0; t < static_cast<int>(owner.size()); ++t) {
        if (owner[t] == w) chain.push_back(t);
      }
      std::sort(chain.begin(), chain.end(), [&](int a, int b) {
        return tracklets_[a].first_frame() < tracklets_[b].first_frame();
      });
      for (size_t k = 1; k < chain.size(); ++k) total += Penalty(chain[k - 1], chain[k], w);
    }
    return total;
  }

 private:
  const std::vector<Tracklet>& tracklets_;
  const TrackletEvidence* evidence_;
  const Eigen::MatrixXd& gain_;
  AssociationOptions options_;
  bool active_ = false;
};

double Objective(const Eigen::MatrixXd& gain, const std::vector<int>& owner,
                 const Continuity& continuity) {
  double total = 0.0;
  for (int t = 0; t < static_cast<int>(owner.size()); ++t) {
    if (owner[t] >= 0) total += gain(t, owner[t]);
  }
  return total - continuity.Total(owner, static_cast<int>(gain.cols()));
}

// gain matrix for per-wearer thresholds.
Eigen::MatrixXd GainMatrix(const std::vector<Tracklet>& tracklets, const Eigen::MatrixXd& cost,
                           const std::vector<double>& max_cost) {
  Eigen::MatrixXd gain(tracklets.size(), cost.cols());
  for (int t = 0; t < static_cast<int>(tracklets.size()); ++t) {
    for (int w = 0; w < cost.cols(); ++w) gain(t, w) = Gain(tracklets, cost, t, w, max_cost[w]);
  }
  return gain;
}

}  // namespace

double AssignmentObjective(const std::vector<Tracklet>& tracklets, const Eigen::MatrixXd& cost,
                           const std::vector<int>& wearer_of_tracklet,
                           const AssociationOptions& options) {
  double total = 0.0;
  for (int t = 0; t < static_cast<int>(tracklets.size()); ++t) {
    if (wearer_of_tracklet[t] >= 0)
      total += Gain(tracklets, cost, t, wearer_of_tracklet[t], options.max_cost);
  }
  return total;
}

double AssignmentObjective(const std::vector<Tracklet>& tracklets,
                           const TrackletEvidence& evidence,
                           const std::vector<int>& wearer_of_tracklet,
                           const AssociationOptions& options) {
  const Eigen::MatrixXd gain = GainMatrix(
      tracklets, evidence.cost, std::vector<double>(evidence.cost.cols(), options.max_cost));
  const Continuity continuity(tracklets, &evidence, gain, options);
  return AssignmentObjective(tracklets, evidence.cost, wearer_of_tracklet, options) -
         continuity.Total(wearer_of_tracklet, static_cast<int>(evidence.cost.cols()));
}

namespace {

// Wearer w's best set of pairwise span-disjoint candidates (sorted by last frame) for the
// weights: exact weighted interval scheduling. Without continuity: predecessor by binary
// search, O(n log n). With it: the state is the last chosen tracklet and a transition from i to
// j pays Penalty(i, j, w), O(n²). Returns the value; *chosen gets the set.
double BestChain(const std::vector<Tracklet>& tracklets, const std::vector<int>& cand,
                 const std::vector<double>& weight, const Continuity& continuity, int w,
                 std::vector<int>* chosen) {
  const int n = static_cast<int>(cand.size());
  chosen->clear();
  if (!continuity.active()) {
    std::vector<double> best(n + 1, 0.0);  // best[j]: best value using cand[0..j)
    std::vector<int> prev(n, 0);           // candidates ending before cand[j] starts
    for (int j = 0; j < n; ++j) {
      const int first = tracklets[cand[j]].first_frame();
      int lo = 0, hi = j;  // sorted by last frame: binary search
      while (lo < hi) {
        const int mid = (lo + hi) / 2;
        if (tracklets[cand[mid]].last_frame() < first) {
          lo = mid + 1;
        } else {
          hi = mid;
        }
      }
      prev[j] = lo;
      best[j + 1] = std::max(best[j], weight[cand[j]] + best[lo]);
    }
    for (int j = n; j > 0;) {
      if (weight[cand[j - 1]] + best[prev[j - 1]] > best[j - 1]) {
        chosen->push_back(cand[j - 1]);
        j = prev[j - 1];
      } else {
        --j;
      }
    }
    return best[n];
  }
  std::vector<double> end(n);   // best value of a chain ending with cand[j]
  std::vector<int> from(n, -1);  // its predecessor (index into cand), −1 = first
  double best = 0.0;
  int best_j = -1;
  for (int j = 0; j < n; ++j) {
    const int first = tracklets[cand[j]].first_frame();
    double base = 0.0;
    for (int i = 0; i < j; ++i) {
      if (!(tracklets[cand[i]].last_frame() < first)) continue;
      const double v = end[i] - continuity.Penalty(cand[i], cand[j], w);
      if (v > base) {
        base = v;
        from[j] = i;
      }
    }
    end[j] = weight[cand[j]] + base;
    if (end[j] > best) {
      best = end[j];
      best_j = j;
    }
  }
  for (int j = best_j; j >= 0; j = from[j]) chosen->push_back(cand[j]);
  return best;
}

// Block-coordinate ascent from *owner: each wearer in `order` re-chooses its whole set by
// BestChain, with adjusted weight gain(t, w) − gain(t, owner) for tracklets owned by another
// wearer (taking one from it costs that wearer its gain). A wearer's set is replaced only on a
// strict improvement of the objective (with continuity: recomputed in full, since taking a
// tracklet also changes the other wearer's chain), so the objective never decreases and the
// loop ends. Returns the number of sweeps made.
int Ascend(const std::vector<Tracklet>& tracklets, const Eigen::MatrixXd& gain,
           const Continuity& continuity, const std::vector<int>& order, int max_rounds,
           std::vector<int>* owner_io) {
  std::vector<int>& owner = *owner_io;
  const int num_tracklets = static_cast<int>(tracklets.size());
  int rounds = 0;
  double objective = Objective(gain, owner, continuity);
  for (; rounds < max_rounds; ++rounds) {
    bool changed = false;
    for (int w : order) {
      std::vector<int> cand;
      std::vector<double> weight(num_tracklets, 0.0);
      double current = 0.0;
      for (int t = 0; t < num_tracklets; ++t) {
        const double g = gain(t, w);
        if (owner[t] == w) current += g;
        if (!(g > 0.0)) continue;
        const double a = (owner[t] >= 0 && owner[t] != w) ? g - gain(t, owner[t]) : g;
        if (a > kEps) {
          weight[t] = a;
          cand.push_back(t);
        }
      }
      std::sort(cand.begin(), cand.end(), [&](int a, int b) {
        if (tracklets[a].last_frame() != tracklets[b].last_frame()) {
          return tracklets[a].last_frame() < tracklets[b].last_frame();
        }
        return a < b;
      });
      std::vector<int> chosen;
      const double value = BestChain(tracklets, cand, weight, continuity, w, &chosen);
      std::vector<int> next = owner;
      for (int t = 0; t < num_tracklets; ++t) {
        if (next[t] == w) next[t] = -1;
      }
      for (int t : chosen) next[t] = w;  // taken from another wearer if it had it
      if (continuity.active()) {
        const double next_objective = Objective(gain, next, continuity);
        if (!(next_objective > objective + kEps * (1.0 + std::abs(objective)))) continue;
        objective = next_objective;
      } else if (!(value > current + kEps * (1.0 + std::abs(current)))) {
        continue;
      }
      owner = next;
      changed = true;
    }
    if (!changed) break;
  }
  return rounds;
}

// The assignment for fixed per-wearer thresholds max_cost[w]: greedy, then exchange.
std::vector<int> SolveFixed(const std::vector<Tracklet>& tracklets, const Eigen::MatrixXd& cost,
                            const TrackletEvidence* evidence, const AssociationOptions& options,
                            const std::vector<double>& max_cost, AssociationSummary* summary) {
  const int num_tracklets = static_cast<int>(tracklets.size());
  const int num_wearers = static_cast<int>(cost.cols());
  const int max_rounds = options.max_exchange_rounds;
  const Eigen::MatrixXd gain = GainMatrix(tracklets, cost, max_cost);
  const Continuity continuity(tracklets, evidence, gain, options);

  // 1. Greedy over eligible pairs by decreasing gain (ties: lower tracklet, then wearer index);
  // it ignores continuity, which the exchange then accounts for.
  std::vector<int> owner(num_tracklets, -1);
  {
    std::vector<std::vector<int>> owned(num_wearers);
    struct Pair {
      double gain;
      int t, w;
    };
    std::vector<Pair> pairs;
    for (int t = 0; t < num_tracklets; ++t) {
      for (int w = 0; w < num_wearers; ++w) {
        if (gain(t, w) > 0.0) pairs.push_back({gain(t, w), t, w});
      }
    }
    std::sort(pairs.begin(), pairs.end(), [](const Pair& a, const Pair& b) {
      if (a.gain != b.gain) return a.gain > b.gain;
      if (a.t != b.t) return a.t < b.t;
      return a.w < b.w;
    });
    for (const Pair& p : pairs) {
      if (owner[p.t] >= 0) continue;
      bool free = true;
      for (int o : owned[p.w]) free = free && !SpansOverlap(tracklets[o], tracklets[p.t]);
      if (!free) continue;
      owner[p.t] = p.w;
      owned[p.w].push_back(p.t);
    }
  }
  const double greedy_objective = Objective(gain, owner, continuity);

  // 2. Exchange: coordinate ascent from the greedy, and restarts from the empty assignment with
  // every order of the wearers (all W! orders for W ≤ 5, else identity and reverse); the best
  // local optimum wins (ties: the earliest start, so the greedy start first).
  std::vector<int> order(num_wearers);
  std::iota(order.begin(), order.end(), 0);
  int rounds = Ascend(tracklets, gain, continuity, order, max_rounds, &owner);
  double best_objective = Objective(gain, owner, continuity);
  std::vector<std::vector<int>> restarts;
  if (num_wearers <= 5) {
    do {
      restarts.push_back(order);
    } while (std::next_permutation(order.begin(), order.end()));
  } else {
    restarts.push_back(order);
    restarts.emplace_back(order.rbegin(), order.rend());
  }
  for (const std::vector<int>& start_order : restarts) {
    std::vector<int> candidate(num_tracklets, -1);
    const int r = Ascend(tracklets, gain, continuity, start_order, max_rounds, &candidate);
    const double value = Objective(gain, candidate, continuity);
    rounds += r;
    if (value > best_objective + kEps * (1.0 + std::abs(best_objective))) {
      best_objective = value;
      owner = candidate;
    }
  }

  summary->greedy_objective = greedy_objective;
  summary->objective = best_objective;
  summary->num_exchange_rounds += rounds;
  return owner;
}

// Frame-weighted median of the costs of wearer w's tracklets; NaN when it has none.
double ReferenceCost(const std::vector<Tracklet>& tracklets, const Eigen::MatrixXd& cost,
                     const std::vector<int>& owner, int w) {
  std::vector<std::pair<double, int>> costs;
  int total = 0;
  for (int t = 0; t < static_cast<int>(owner.size()); ++t) {
    if (owner[t] != w) continue;
    costs.emplace_back(cost(t, w), tracklets[t].size());
    total += tracklets[t].size();
  }
  if (costs.empty()) return std::numeric_limits<double>::quiet_NaN();
  std::sort(costs.begin(), costs.end());
  int seen = 0;
  for (const auto& [c, n] : costs) {
    seen += n;
    if (2 * seen >= total) return c;
  }
  return costs.back().first;
}

std::vector<int> Assign(const std::vector<Tracklet>& tracklets, const Eigen::MatrixXd& cost,
                        const TrackletEvidence* evidence, const AssociationOptions& options,
                        AssociationSummary* summary) {
  VIPCAP_CHECK(options.Check(), "invalid AssociationOptions");
  const int num_tracklets = static_cast<int>(tracklets.size());
  const int num_wearers = static_cast<int>(cost.cols());
  VIPCAP_CHECK(cost.rows() == num_tracklets, "cost has ", cost.rows(), " rows for ", num_tracklets,
               " tracklets");
  for (const Tracklet& tr : tracklets) VIPCAP_CHECK(tr.size() > 0, "empty tracklet");
  AssociationSummary s;
  s.num_tracklets = num_tracklets;
  s.num_wearers = num_wearers;
  s.max_cost_of_wearer.assign(num_wearers, options.max_cost);
  std::vector<int> owner = SolveFixed(tracklets, cost, evidence, options, s.max_cost_of_wearer, &s);
  if (options.relative_max_cost > 0.0) {
    // Pass 2: per-wearer thresholds from how well the wearer's own tracklets fit.
    for (int w = 0; w < num_wearers; ++w) {
      const double reference = ReferenceCost(tracklets, cost, owner, w);
      if (std::isnan(reference)) continue;
      s.max_cost_of_wearer[w] =
          std::min(options.max_cost,
                   std::max(options.min_adaptive_max_cost, options.relative_max_cost * reference));
    }
    owner = SolveFixed(tracklets, cost, evidence, options, s.max_cost_of_wearer, &s);
  }
  s.num_assigned_tracklets =
      static_cast<int>(std::count_if(owner.begin(), owner.end(), [](int o) { return o >= 0; }));
  if (summary != nullptr) *summary = s;
  return owner;
}

}  // namespace

std::vector<int> AssignTracklets(const std::vector<Tracklet>& tracklets,
                                 const Eigen::MatrixXd& cost, const AssociationOptions& options,
                                 AssociationSummary* summary) {
  return Assign(tracklets, cost, nullptr, options, summary);
}

std::vector<int> AssignTracklets(const std::vector<Tracklet>& tracklets,
                                 const TrackletEvidence& evidence,
                                 const AssociationOptions& options,
                                 AssociationSummary* summary) {
  return Assign(tracklets, evidence.cost, &evidence, options, summary);
}

namespace {

// The confidence-weighted mean distance (px) between the detection's usable keypoints and the
// wearer's joints placed at world offset `offset` (o = Rᵀ t − shift, so t = R (o + shift));
// +inf when they share no keypoint.
double PlacedKeypointDistance(const DetectionKeypoints& detection, const WearerFrame2D& wearer,
                              const Eigen::Vector3d& offset, const AssociationOptions& options) {
  if (!wearer.has_joints_in_cam) return kInf;
  const Eigen::Vector3d t =
      wearer.cam_from_world_rotation * (offset + wearer.trajectory_shift_in_world);
  const WearerFrame2D placed =
      MovedPrediction(wearer, t, /*min_depth_m=*/1e-3, options.min_limb_length_px);
  double sum = 0.0, weight = 0.0;
  for (int j = 0; j < kSmplNumJoints; ++j) {
    if (!placed.joint_visible[j] || !Usable(detection, j, options.min_confidence)) continue;
    sum += detection(j, 2) * std::hypot(detection(j, 0) - placed.joint_px(j, 0),
                                        detection(j, 1) - placed.joint_px(j, 1));
    weight += detection(j, 2);
  }
  return weight > 0.0 ? sum / weight : kInf;
}

// Gives each tracklet with exactly one candidate wearer to it, unless another tracklet whose
// span overlaps it has that wearer as its only candidate too (passes 3 and 4). Returns how many.
int AssignUnambiguous(const std::vector<Tracklet>& tracklets,
                      const std::vector<std::vector<int>>& candidates, std::vector<int>* owner) {
  const int num_tracklets = static_cast<int>(tracklets.size());
  int assigned = 0;
  for (int t = 0; t < num_tracklets; ++t) {
    if (candidates[t].size() != 1) continue;
    const int w = candidates[t][0];
    bool clash = false;
    for (int u = 0; u < num_tracklets && !clash; ++u) {
      clash = u != t && candidates[u].size() == 1 && candidates[u][0] == w &&
              SpansOverlap(tracklets[u], tracklets[t]);
    }
    if (clash) continue;
    (*owner)[t] = w;
    ++assigned;
  }
  return assigned;
}

// Pass 3 (AssociationOptions::bridge_*): gives unassigned short tracklets to the wearer whose
// gap they fill by position. Repeats while it fills something (a filled fragment is a neighbour
// for the next). Returns the number of tracklets filled.
int FillGaps(const DetectionSequence& detections, const std::vector<Tracklet>& tracklets,
             const std::vector<std::vector<WearerFrame2D>>& predicted,
             const TrackletEvidence& evidence, const AssociationOptions& options,
             std::vector<int>* owner_io) {
  std::vector<int>& owner = *owner_io;
  const int num_tracklets = static_cast<int>(tracklets.size());
  const int num_wearers = static_cast<int>(predicted.size());
  if (!options.bridge_by_position || options.bridge_max_frames <= 0 || num_wearers == 0) return 0;
  int filled = 0;
  for (bool changed = true; changed;) {
    changed = false;
    // candidates[t]: the wearers that could take t.
    std::vector<std::vector<int>> candidates(num_tracklets);
    for (int t = 0; t < num_tracklets; ++t) {
      const Tracklet& tr = tracklets[t];
      if (owner[t] >= 0 || tr.size() > options.bridge_max_frames) continue;
      for (int w = 0; w < num_wearers; ++w) {
        // A limb cost, where there is one, must be below the fixed threshold and lower than
        // every other wearer's (people who cross are at one place: position alone is not
        // enough then).
        const double cost = evidence.cost(t, w);
        if (std::isfinite(cost)) {
          bool best = cost < options.max_cost;
          for (int v = 0; v < num_wearers && best; ++v) best = v == w || cost < evidence.cost(t, v);
          if (!best) continue;
        }
        // w's nearest tracklets before and after t; none may overlap it.
        int before = -1, after = -1;
        bool overlaps = false;
        for (int u = 0; u < num_tracklets && !overlaps; ++u) {
          if (owner[u] != w) continue;
          const Tracklet& other = tracklets[u];
          if (SpansOverlap(other, tr)) {
            overlaps = true;
          } else if (other.last_frame() < tr.first_frame()) {
            if (before < 0 || other.last_frame() > tracklets[before].last_frame()) before = u;
          } else if (after < 0 || other.first_frame() < tracklets[after].first_frame()) {
            after = u;
          }
        }
        if (overlaps) continue;
        const int reach = options.bridge_max_gap_frames + 1;
        if (before >= 0 && (tr.first_frame() - tracklets[before].last_frame() > reach ||
                            !evidence.offset[before][w].valid())) {
          before = -1;
        }
        if (after >= 0 && (tracklets[after].first_frame() - tr.last_frame() > reach ||
                           !evidence.offset[after][w].valid())) {
          after = -1;
        }
        if (before < 0 && after < 0) continue;
        // Position: the fit's offset does not jump from the neighbours', or (with no fit, or a
        // fit too noisy for that) the wearer placed at the neighbours' offset, interpolated
        // between both, reprojects onto the detection's keypoints.
        const TrackletOffset& mine = evidence.offset[t][w];
        const double max_jump = options.bridge_max_jump_cost;
        bool agrees =
            mine.valid() &&
            (before < 0 || OffsetJumpCost(evidence.offset[before][w], mine, options) <= max_jump) &&
            (after < 0 || OffsetJumpCost(mine, evidence.offset[after][w], options) <= max_jump);
        for (int i = 0; i < tr.size() && !agrees; ++i) {
          const int f = tr.frames[i];
          Eigen::Vector3d offset;
          if (before >= 0 && after >= 0) {
            const TrackletOffset& a = evidence.offset[before][w];
            const TrackletOffset& b = evidence.offset[after][w];
            const double s = static_cast<double>(f - a.last_frame) /
                             std::max(1, b.first_frame - a.last_frame);
            offset = (1.0 - s) * a.last_in_world + s * b.first_in_world;
          } else if (before >= 0) {
            offset = evidence.offset[before][w].last_in_world;
          } else {
            offset = evidence.offset[after][w].first_in_world;
          }
          if (PlacedKeypointDistance(detections[f][tr.detections[i]], predicted[w][f], offset,
                                     options) > options.bridge_max_px) {
            break;  // one frame off: the fragment does not agree
          }
          agrees = i + 1 == tr.size();
        }
        if (agrees) candidates[t].push_back(w);
      }
    }
    const int n = AssignUnambiguous(tracklets, candidates, &owner);
    filled += n;
    changed = n > 0;
  }
  return filled;
}

// Median distance (px) between detection `a`'s keypoints and `b`'s (or, with `c`, the
// interpolation (1 − s) b + s c), over the keypoints usable in all of them, taking `a` as it is
// or mirrored left/right, whichever is nearer (OpenPose swaps the sides of a whole person);
// kInf with fewer than `min_common` such keypoints. The median ignores a few outliers.
double ContinuationDistance(const DetectionKeypoints& a, const DetectionKeypoints& b,
                            const DetectionKeypoints* c, double s, int min_common,
                            double min_confidence) {
  double best = kInf;
  for (bool mirrored : {false, true}) {
    std::vector<double> d;
    for (int j = 0; j < kSmplNumJoints && j < a.rows(); ++j) {
      const int k = mirrored ? SmplMirroredJoint(j) : j;  // a's keypoint k is compared with joint j
      if (!Usable(a, k, min_confidence) || !Usable(b, j, min_confidence)) continue;
      if (c != nullptr && !Usable(*c, j, min_confidence)) continue;
      double x = b(j, 0), y = b(j, 1);
      if (c != nullptr) {
        x = (1.0 - s) * x + s * (*c)(j, 0);
        y = (1.0 - s) * y + s * (*c)(j, 1);
      }
      d.push_back(std::hypot(a(k, 0) - x, a(k, 1) - y));
    }
    if (static_cast<int>(d.size()) < min_common) continue;
    std::nth_element(d.begin(), d.begin() + d.size() / 2, d.end());
    best = std::min(best, d[d.size() / 2]);
  }
  return best;
}

// Pass 4 (AssociationOptions::continuity_*): gives unassigned short tracklets to the wearer whose
// own detections they continue in the image, frame-disjoint from the wearer's (also inside the
// span of one of its tracklets, which pass 3 excludes), with or without a camera. Repeats while
// it fills something. Returns the number of tracklets filled.
int FillByContinuity(const DetectionSequence& detections, const std::vector<Tracklet>& tracklets,
                     int num_wearers, const AssociationOptions& options,
                     std::vector<int>* owner_io) {
  std::vector<int>& owner = *owner_io;
  const int num_tracklets = static_cast<int>(tracklets.size());
  const int num_frames = static_cast<int>(detections.size());
  if (options.continuity_max_px <= 0.0 || options.bridge_max_frames <= 0 || num_wearers == 0) {
    return 0;
  }
  const int reach = options.bridge_max_gap_frames + 1;
  const int min_common = options.continuity_min_keypoints;
  int filled = 0;
  for (bool changed = true; changed;) {
    changed = false;
    // Each wearer's detection per frame (−1: none).
    std::vector<std::vector<int>> mine(num_wearers, std::vector<int>(num_frames, -1));
    for (int t = 0; t < num_tracklets; ++t) {
      if (owner[t] < 0) continue;
      for (int i = 0; i < tracklets[t].size(); ++i) {
        mine[owner[t]][tracklets[t].frames[i]] = tracklets[t].detections[i];
      }
    }
    // Whether detection (f, d) continues wearer w's detection at frame g (and h, when both:
    // interpolated): +1 it does, unambiguously; 0 no evidence (too few keypoints in common);
    // −1 it does not, or another detection of frame f continues it about as well.
    const auto continues = [&](int w, int f, int d, int g, int h) {
      const DetectionKeypoints& a = detections[f][d];
      const DetectionKeypoints& b = detections[g][mine[w][g]];
      const DetectionKeypoints* c = h >= 0 ? &detections[h][mine[w][h]] : nullptr;
      const double s = h >= 0 ? static_cast<double>(f - g) / (h - g) : 0.0;
      const int gap = h >= 0 ? std::min(f - g, h - f) : std::abs(f - g);
      const double dist =
          ContinuationDistance(a, b, c, s, min_common, options.min_confidence);
      if (!std::isfinite(dist)) return 0;
      if (!(dist <= options.continuity_max_px * gap)) return -1;
      for (int e = 0; e < static_cast<int>(detections[f].size()); ++e) {
        if (e == d) continue;
        const double other =
            ContinuationDistance(detections[f][e], b, c, s, min_common, options.min_confidence);
        if (other <= options.continuity_ratio * dist + 1.0) return -1;  // ambiguous
      }
      return 1;
    };
    std::vector<std::vector<int>> candidates(num_tracklets);
    for (int t = 0; t < num_tracklets; ++t) {
      const Tracklet& tr = tracklets[t];
      if (owner[t] >= 0 || tr.size() > options.bridge_max_frames) continue;
      for (int w = 0; w < num_wearers; ++w) {
        bool disjoint = true;
        for (int f : tr.frames) disjoint = disjoint && mine[w][f] < 0;
        if (!disjoint) continue;
        int before = -1, after = -1;
        for (int g = tr.first_frame() - 1; g >= 0 && g >= tr.first_frame() - reach; --g) {
          if (mine[w][g] >= 0) {
            before = g;
            break;
          }
        }
        for (int h = tr.last_frame() + 1; h < num_frames && h <= tr.last_frame() + reach; ++h) {
          if (mine[w][h] >= 0) {
            after = h;
            break;
          }
        }
        if (before < 0 && after < 0) continue;
        // At least one end continues w, and neither end contradicts it.
        bool agrees;
        if (tr.size() == 1 && before >= 0 && after >= 0) {
          agrees = continues(w, tr.frames[0], tr.detections[0], before, after) > 0;
        } else {
          // From each side, the nearest of the tracklet's detections that shares enough
          // keypoints with w's (a partial detection at the end gives no evidence).
          int first = 0, last = 0;
          for (int i = 0; before >= 0 && i < tr.size() && first == 0; ++i) {
            first = continues(w, tr.frames[i], tr.detections[i], before, -1);
          }
          for (int i = tr.size() - 1; after >= 0 && i >= 0 && last == 0; --i) {
            last = continues(w, tr.frames[i], tr.detections[i], after, -1);
          }
          agrees = first >= 0 && last >= 0 && first + last > 0;
        }
        if (agrees) candidates[t].push_back(w);
      }
    }
    const int n = AssignUnambiguous(tracklets, candidates, &owner);
    filled += n;
    changed = n > 0;
  }
  return filled;
}

}  // namespace

AssociationResult AssociateTracklets(const DetectionSequence& detections,
                                     const std::vector<Tracklet>& tracklets,
                                     const std::vector<std::vector<WearerFrame2D>>& predicted,
                                     const AssociationOptions& options,
                                     AssociationSummary* summary) {
  AssociationResult result;
  const TrackletEvidence evidence =
      TrackletWearerEvidence(detections, tracklets, predicted, options);
  result.cost = evidence.cost;
  result.wearer_of_tracklet = AssignTracklets(tracklets, evidence, options, summary);
  const int bridged =
      FillGaps(detections, tracklets, predicted, evidence, options, &result.wearer_of_tracklet);
  const int num_wearers = static_cast<int>(predicted.size());
  const int continued = FillByContinuity(detections, tracklets, num_wearers, options,
                                         &result.wearer_of_tracklet);
  if (summary != nullptr) {
    summary->num_bridged_tracklets = bridged;
    summary->num_continued_tracklets = continued;
    summary->num_assigned_tracklets += bridged + continued;
  }
  result.detection.assign(num_wearers, std::vector<int>(detections.size(), -1));
  for (int t = 0; t < static_cast<int>(tracklets.size()); ++t) {
    const int w = result.wearer_of_tracklet[t];
    if (w < 0) continue;
    for (int i = 0; i < tracklets[t].size(); ++i) {
      int& slot = result.detection[w][tracklets[t].frames[i]];
      VIPCAP_CHECK(slot < 0, "wearer ", w, " got two detections at frame ", tracklets[t].frames[i]);
      slot = tracklets[t].detections[i];
    }
  }
  return result;
}

}  // namespace vipcap
