#include "vision/association.h"

#include <algorithm>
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
         align_robust_scale_px > 0.0 && tracklet_cost_quantile <= 1.0;
}

std::string AssociationSummary::BriefReport() const {
  return StrCat("association: ", num_assigned_tracklets, " of ", num_tracklets,
                " tracklets assigned to ", num_wearers, " wearers, objective ", greedy_objective,
                " (greedy) -> ", objective, " after ", num_exchange_rounds, " exchange rounds");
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

double DetectionWearerCost(const DetectionKeypoints& detection, const WearerFrame2D& wearer,
                           const AssociationOptions& options) {
  VIPCAP_CHECK(detection.rows() == kSmplNumJoints, "detections need ", kSmplNumJoints,
               " keypoints in SMPL-joint order, got ", detection.rows());
  const bool align = options.align_translation && wearer.has_joints_in_cam;
  if (!align && !wearer.InView()) return options.out_of_view_cost;
  WearerFrame2D moved;
  if (align) {
    Eigen::Vector3d t;
    if (!AlignWearerToDetection(detection, wearer, options, &t)) {
      return std::numeric_limits<double>::quiet_NaN();
    }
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

Eigen::MatrixXd TrackletWearerCosts(const DetectionSequence& detections,
                                    const std::vector<Tracklet>& tracklets,
                                    const std::vector<std::vector<WearerFrame2D>>& predicted,
                                    const AssociationOptions& options) {
  VIPCAP_CHECK(options.Check(), "invalid AssociationOptions");
  const int num_wearers = static_cast<int>(predicted.size());
  for (int w = 0; w < num_wearers; ++w) {
    VIPCAP_CHECK(predicted[w].size() == detections.size(), "wearer ", w, ": ", predicted[w].size(),
                 " predicted frames for ", detections.size(), " detection frames");
  }
  Eigen::MatrixXd cost(tracklets.size(), num_wearers);
  for (int t = 0; t < static_cast<int>(tracklets.size()); ++t) {
    const Tracklet& tr = tracklets[t];
    for (int w = 0; w < num_wearers; ++w) {
      double sum = 0.0;
      int n = 0;
      std::vector<double> frame_costs;
      for (int i = 0; i < tr.size(); ++i) {
        const int f = tr.frames[i];
        VIPCAP_CHECK(f >= 0 && f < static_cast<int>(detections.size()) && tr.detections[i] >= 0 &&
                         tr.detections[i] < static_cast<int>(detections[f].size()),
                     "tracklet ", t, " refers to a detection that does not exist");
        const double c =
            DetectionWearerCost(detections[f][tr.detections[i]], predicted[w][f], options);
        if (std::isnan(c)) continue;
        sum += c;
        ++n;
        frame_costs.push_back(c);
      }
      if (n < options.min_evidence_frames) {
        cost(t, w) = kInf;
      } else if (options.tracklet_cost_quantile < 0.0) {
        cost(t, w) = sum / n;
      } else {
        // Linear interpolation between order statistics (the median of 2 is their mean).
        std::sort(frame_costs.begin(), frame_costs.end());
        const double at = options.tracklet_cost_quantile * (n - 1);
        const int lo = static_cast<int>(std::floor(at));
        const int hi = std::min(n - 1, lo + 1);
        cost(t, w) = frame_costs[lo] + (at - lo) * (frame_costs[hi] - frame_costs[lo]);
      }
    }
  }
  return cost;
}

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

namespace {

// Block-coordinate ascent from *owner: each wearer in `order` re-chooses its whole set by exact
// weighted interval scheduling, with adjusted weight gain(t, w) − gain(t, owner) for tracklets
// owned by another wearer (taking one from it costs that wearer its gain). A wearer's set is
// replaced only on a strict improvement, so the objective never decreases and the loop ends.
// Returns the number of sweeps made.
int Ascend(const std::vector<Tracklet>& tracklets, const Eigen::MatrixXd& gain,
           const std::vector<int>& order, int max_rounds, std::vector<int>* owner_io) {
  std::vector<int>& owner = *owner_io;
  const int num_tracklets = static_cast<int>(tracklets.size());
  int rounds = 0;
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
      const int n = static_cast<int>(cand.size());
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
      if (!(best[n] > current + kEps * (1.0 + std::abs(current)))) continue;
      std::vector<int> chosen;
      for (int j = n; j > 0;) {
        if (weight[cand[j - 1]] + best[prev[j - 1]] > best[j - 1]) {
          chosen.push_back(cand[j - 1]);
          j = prev[j - 1];
        } else {
          --j;
        }
      }
      for (int t = 0; t < num_tracklets; ++t) {
        if (owner[t] == w) owner[t] = -1;
      }
      for (int t : chosen) owner[t] = w;  // taken from another wearer if it had it
      changed = true;
    }
    if (!changed) break;
  }
  return rounds;
}

double Objective(const Eigen::MatrixXd& gain, const std::vector<int>& owner) {
  double total = 0.0;
  for (int t = 0; t < static_cast<int>(owner.size()); ++t) {
    if (owner[t] >= 0) total += gain(t, owner[t]);
  }
  return total;
}

}  // namespace

namespace {

// The assignment for fixed per-wearer thresholds max_cost[w]: greedy, then exchange.
std::vector<int> SolveFixed(const std::vector<Tracklet>& tracklets, const Eigen::MatrixXd& cost,
                            const std::vector<double>& max_cost, int max_rounds,
                            AssociationSummary* summary) {
  const int num_tracklets = static_cast<int>(tracklets.size());
  const int num_wearers = static_cast<int>(cost.cols());
  Eigen::MatrixXd gain(num_tracklets, num_wearers);
  for (int t = 0; t < num_tracklets; ++t) {
    for (int w = 0; w < num_wearers; ++w) gain(t, w) = Gain(tracklets, cost, t, w, max_cost[w]);
  }

  // 1. Greedy over eligible pairs by decreasing gain (ties: lower tracklet, then wearer index).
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
  const double greedy_objective = Objective(gain, owner);

  // 2. Exchange: coordinate ascent from the greedy, and restarts from the empty assignment with
  // every order of the wearers (all W! orders for W ≤ 5, else identity and reverse); the best
  // local optimum wins (ties: the earliest start, so the greedy start first).
  std::vector<int> order(num_wearers);
  std::iota(order.begin(), order.end(), 0);
  int rounds = Ascend(tracklets, gain, order, max_rounds, &owner);
  double best_objective = Objective(gain, owner);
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
    const int r = Ascend(tracklets, gain, start_order, max_rounds, &candidate);
    const double value = Objective(gain, candidate);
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

}  // namespace

std::vector<int> AssignTracklets(const std::vector<Tracklet>& tracklets,
                                 const Eigen::MatrixXd& cost, const AssociationOptions& options,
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
  std::vector<int> owner =
      SolveFixed(tracklets, cost, s.max_cost_of_wearer, options.max_exchange_rounds, &s);
  if (options.relative_max_cost > 0.0) {
    // Pass 2: per-wearer thresholds from how well the wearer's own tracklets fit.
    for (int w = 0; w < num_wearers; ++w) {
      const double reference = ReferenceCost(tracklets, cost, owner, w);
      if (std::isnan(reference)) continue;
      s.max_cost_of_wearer[w] =
          std::min(options.max_cost,
                   std::max(options.min_adaptive_max_cost, options.relative_max_cost * reference));
    }
    owner = SolveFixed(tracklets, cost, s.max_cost_of_wearer, options.max_exchange_rounds, &s);
  }
  s.num_assigned_tracklets =
      static_cast<int>(std::count_if(owner.begin(), owner.end(), [](int o) { return o >= 0; }));
  if (summary != nullptr) *summary = s;
  return owner;
}

AssociationResult AssociateTracklets(const DetectionSequence& detections,
                                     const std::vector<Tracklet>& tracklets,
                                     const std::vector<std::vector<WearerFrame2D>>& predicted,
                                     const AssociationOptions& options,
                                     AssociationSummary* summary) {
  AssociationResult result;
  result.cost = TrackletWearerCosts(detections, tracklets, predicted, options);
  result.wearer_of_tracklet = AssignTracklets(tracklets, result.cost, options, summary);
  const int num_wearers = static_cast<int>(predicted.size());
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
