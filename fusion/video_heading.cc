#include "fusion/video_heading.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "body/lbs.h"
#include "core/error.h"
#include "core/rotation.h"

namespace vipcap {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kDegree = kPi / 180.0;

Eigen::Matrix3d Ry(double a) {
  return Eigen::AngleAxisd(a, Eigen::Vector3d::UnitY()).toRotationMatrix();
}

double Wrap(double a) { return std::remainder(a, 2.0 * kPi); }

// ρ(x) = log(1 + x²): Cauchy.
double Cauchy(double x) { return std::log1p(x * x); }

// One limb seen in one frame.
struct Observation {
  int frame = 0;
  Eigen::Vector3d offset;        // rest offset (bone frame)
  Eigen::Vector2d detected;      // unit image direction (px space)
  Eigen::Vector2d midpoint;      // normalised image coordinates m
  double weight = 0.0;
};

struct SensorData {
  std::vector<Observation> obs;
  const HeadingSensor* sensor = nullptr;
};

// The angles of the search: ψ per sensor and φ.
struct Angles {
  std::vector<double> psi;
  double phi = 0.0;
};

class Problem {
 public:
  Problem(const std::vector<HeadingSensor>& sensors, int root, const Eigen::Matrix3d& k,
          const std::vector<HeadingFrame>& frames, const VideoHeadingOptions& o)
      : sensors_(sensors), root_(root), k_(k), frames_(frames), o_(o) {
    const Eigen::Matrix3d k_inv = k.inverse();
    for (const HeadingSensor& s : sensors) {
      SensorData d;
      d.sensor = &s;
      for (size_t f = 0; f < frames.size(); ++f) {
        if (!frames[f].valid || !s.valid[f]) continue;
        for (const HeadingLimb& limb : s.limbs) AddObservation(frames[f], static_cast<int>(f), limb, k_inv, &d);
      }
      data_.push_back(std::move(d));
    }
  }

  int num_sensors() const { return static_cast<int>(sensors_.size()); }
  const SensorData& data(int s) const { return data_[s]; }
  const HeadingSensor& sensor(int s) const { return sensors_[s]; }

  Eigen::Matrix3d BoneInWorld(int s, int f, double psi, double phi) const {
    const HeadingSensor& h = sensors_[s];
    return Ry(psi) * h.delta[f] * Ry(phi - psi) * h.bone_in_pose;
  }

  // The data cost of sensor s (every observation, or those whose frame `use` marks).
  double DataCost(int s, double psi, double phi, const std::vector<bool>* use, int* n = nullptr) const {
    double cost = 0.0;
    int count = 0;
    for (const Observation& ob : data_[s].obs) {
      if (use && !(*use)[ob.frame]) continue;
      double residual = 0.0, weight = 0.0;
      if (!Residual(s, ob, psi, phi, &residual, &weight)) continue;
      cost += weight * Cauchy(residual / (o_.robust_scale_deg * kDegree));
      ++count;
    }
    if (n) *n = count;
    return cost;
  }

  // The residual angle of one observation (rad) and its weight; false where it is no evidence.
  bool Residual(int s, const Observation& ob, double psi, double phi, double* residual,
                double* weight) const {
    const Eigen::Vector3d d =
        frames_[ob.frame].cam_from_world * BoneInWorld(s, ob.frame, psi, phi) * ob.offset;
    const Eigen::Vector2d planar(d.x() - ob.midpoint.x() * d.z(), d.y() - ob.midpoint.y() * d.z());
    const double foreshortening = planar.norm() / std::max(d.norm(), 1e-12);
    if (foreshortening < 0.5 * o_.min_foreshortening) return false;
    const Eigen::Vector2d p(k_(0, 0) * planar.x(), k_(1, 1) * planar.y());
    const double cross = p.x() * ob.detected.y() - p.y() * ob.detected.x();
    *residual = std::atan2(cross, p.dot(ob.detected));
    *weight = ob.weight * std::min(1.0, foreshortening / o_.min_foreshortening);
    return true;
  }

  // Yaw of the bone's forward axis (its z) about gravity, per frame (NaN where invalid).
  // Only the frames `use` marks (all without it): the grid stage evaluates a subset.
  std::vector<double> Yaws(int s, double psi, double phi, const std::vector<bool>* use) const {
    std::vector<double> yaw(frames_.size(), std::numeric_limits<double>::quiet_NaN());
    for (size_t f = 0; f < frames_.size(); ++f) {
      if (!sensors_[s].valid[f] || (use && !(*use)[f])) continue;
      const Eigen::Vector3d z = BoneInWorld(s, static_cast<int>(f), psi, phi).col(2);
      if (std::hypot(z.x(), z.z()) > 0.2) yaw[f] = std::atan2(z.x(), z.z());
    }
    return yaw;
  }

  double PriorCost(int s, double psi, double phi, const std::vector<double>& root_yaw,
                   const std::vector<bool>* use) const {
    const double sigma = sensors_[s].yaw_prior_deg * kDegree;
    if (s == root_ || root_ < 0 || !(sigma > 0.0) || o_.prior_weight <= 0.0) return 0.0;
    const std::vector<double> yaw = Yaws(s, psi, phi, use);
    double cost = 0.0;
    for (size_t f = 0; f < yaw.size(); ++f) {
      if ((use && !(*use)[f]) || std::isnan(yaw[f]) || std::isnan(root_yaw[f])) continue;
      cost += o_.prior_weight * Cauchy(2.0 * std::sin(0.5 * Wrap(yaw[f] - root_yaw[f])) / sigma);
    }
    return cost;
  }

  double SensorCost(int s, double psi, double phi, const std::vector<double>& root_yaw,
                    const std::vector<bool>* use) const {
    return DataCost(s, psi, phi, use) + PriorCost(s, psi, phi, root_yaw, use);
  }

  std::vector<double> RootYaws(const Angles& a, const std::vector<bool>* use) const {
    if (root_ < 0) return std::vector<double>(frames_.size(), std::numeric_limits<double>::quiet_NaN());
    return Yaws(root_, a.psi[root_], a.phi, use);
  }

  double Total(const Angles& a, const std::vector<bool>* use) const {
    const std::vector<double> root_yaw = RootYaws(a, use);
    double cost = 0.0;
    for (int s = 0; s < num_sensors(); ++s) cost += SensorCost(s, a.psi[s], a.phi, root_yaw, use);
    return cost;
  }

 private:
  void AddObservation(const HeadingFrame& frame, int f, const HeadingLimb& limb,
                      const Eigen::Matrix3d& k_inv, SensorData* d) const {
    const auto a = frame.keypoints.row(limb.from), b = frame.keypoints.row(limb.to);
    const double weight = std::min(a(2), b(2));
    if (!(weight > o_.min_confidence)) return;
    const Eigen::Vector2d delta(b(0) - a(0), b(1) - a(1));
    if (!(delta.norm() >= o_.min_limb_px)) return;
    const Eigen::Vector3d mid = k_inv * Eigen::Vector3d(0.5 * (a(0) + b(0)), 0.5 * (a(1) + b(1)), 1.0);
    Observation ob;
    ob.frame = f;
    ob.offset = limb.offset;
    ob.detected = delta.normalized();
    ob.midpoint = mid.head<2>() / mid.z();
    ob.weight = weight;
    d->obs.push_back(ob);
  }

  const std::vector<HeadingSensor>& sensors_;
  int root_;
  Eigen::Matrix3d k_;
  const std::vector<HeadingFrame>& frames_;
  const VideoHeadingOptions& o_;
  std::vector<SensorData> data_;
};

// Frames the grid stage evaluates: at most `max` frames with observations, evenly spread.
std::vector<bool> GridFrames(const Problem& problem, int num_frames, int max) {
  std::vector<bool> has(num_frames, false);
  for (int s = 0; s < problem.num_sensors(); ++s) {
    for (const Observation& ob : problem.data(s).obs) has[ob.frame] = true;
  }
  std::vector<int> frames;
  for (int f = 0; f < num_frames; ++f) {
    if (has[f]) frames.push_back(f);
  }
  std::vector<bool> use(num_frames, false);
  const int n = static_cast<int>(frames.size());
  for (int i = 0; i < std::min(n, max); ++i) {
    use[frames[static_cast<size_t>(std::llround(i * (n - 1.0) / std::max(1, std::min(n, max) - 1)))]] = true;
  }
  return use;
}

double GridAngle(int i, int steps) { return -kPi + (i + 0.5) * 2.0 * kPi / steps; }

// The grid stage: per (ψ_root, φ) every other sensor's best ψ on its own grid ("shared": one ψ).
Angles GridSearch(const Problem& problem, int root, const std::vector<bool>& use,
                  const VideoHeadingOptions& o) {
  const int S = problem.num_sensors(), G = o.grid_steps;
  Angles best;
  best.psi.assign(S, 0.0);
  double best_cost = std::numeric_limits<double>::infinity();
  for (int i = 0; i < G; ++i) {
    for (int k = 0; k < G; ++k) {
      Angles a;
      a.psi.assign(S, GridAngle(i, G));
      a.phi = GridAngle(k, G);
      double cost = 0.0;
      if (o.shared) {
        cost = problem.Total(a, &use);
      } else {
        const std::vector<double> root_yaw = problem.RootYaws(a, &use);
        for (int s = 0; s < S; ++s) {
          if (s == root) {
            cost += problem.SensorCost(s, a.psi[s], a.phi, root_yaw, &use);
            continue;
          }
          double sensor_best = std::numeric_limits<double>::infinity();
          for (int g = 0; g < G; ++g) {
            const double c = problem.SensorCost(s, GridAngle(g, G), a.phi, root_yaw, &use);
            if (c < sensor_best) {
              sensor_best = c;
              a.psi[s] = GridAngle(g, G);
            }
          }
          cost += sensor_best;
        }
      }
      if (cost < best_cost) {
        best_cost = cost;
        best = a;
      }
    }
  }
  return best;
}

// Pattern search on every angle (all frames): ±step per variable, the step halved when nothing
// improves.
Angles Refine(const Problem& problem, Angles a, const VideoHeadingOptions& o, double step) {
  const int S = problem.num_sensors();
  double cost = problem.Total(a, nullptr);
  // Variables: φ, then ψ_s (shared: one ψ for all).
  const int num_vars = o.shared ? 2 : S + 1;
  auto apply = [&](Angles* x, int v, double delta) {
    if (v == 0) x->phi += delta;
    else if (o.shared) for (double& p : x->psi) p += delta;
    else x->psi[v - 1] += delta;
  };
  while (step > o.refine_tolerance_deg * kDegree) {
    bool improved = false;
    for (int v = 0; v < num_vars; ++v) {
      for (double sign : {1.0, -1.0}) {
        Angles trial = a;
        apply(&trial, v, sign * step);
        const double c = problem.Total(trial, nullptr);
        if (c < cost) {
          cost = c;
          a = trial;
          improved = true;
          break;
        }
      }
    }
    if (!improved) step *= 0.5;
  }
  return a;
}

// Gauss–Newton std of ψ_s: the cost's curvature about the optimum read as that of Σ (r/scale)²,
// the residuals' robust spread as the noise, and the frames within correlation_time_s counted
// as one sample.
double HeadingStd(const Problem& problem, const Angles& a, int s, double rms_deg, double rate_hz,
                  const VideoHeadingOptions& o) {
  const double h = 0.5 * kDegree;
  auto total = [&](double delta) {
    Angles x = a;
    if (o.shared) for (double& p : x.psi) p += delta;
    else x.psi[s] += delta;
    return problem.Total(x, nullptr);
  };
  const double curvature = (total(h) - 2.0 * total(0.0) + total(-h)) / (h * h);
  if (!(curvature > 0.0)) return std::numeric_limits<double>::infinity();
  // A sensor no limb observes is held by the yaw prior alone: its residual is in units of the
  // prior's σ, and so is its noise (not the 0.5° floor of limb directions, which made a heading
  // the prior barely constrains look determined to a degree).
  const bool prior_only = !o.shared && problem.data(s).obs.empty();
  const double prior_sigma = problem.sensor(s).yaw_prior_deg * kDegree;
  if (prior_only && !(prior_sigma > 0.0)) return std::numeric_limits<double>::infinity();
  const double scale = prior_only ? prior_sigma : o.robust_scale_deg * kDegree;
  const double noise = prior_only ? prior_sigma : std::max(rms_deg * kDegree, 0.5 * kDegree);
  const double variance = 2.0 * noise * noise / (curvature * scale * scale);
  const double per_sample = std::max(1.0, o.correlation_time_s * rate_hz);
  return std::sqrt(variance * per_sample) / kDegree;
}

// RMS of sensor s's inlier residuals (deg; those within 3 robust scales).
double InlierRmsDeg(const Problem& problem, const Angles& a, int s, const VideoHeadingOptions& o) {
  double sum2 = 0.0;
  int inliers = 0;
  for (const Observation& ob : problem.data(s).obs) {
    double res = 0.0, w = 0.0;
    if (!problem.Residual(s, ob, a.psi[s], a.phi, &res, &w)) continue;
    if (std::abs(res) < 3.0 * o.robust_scale_deg * kDegree) {
      sum2 += res * res;
      ++inliers;
    }
  }
  return inliers > 0 ? std::sqrt(sum2 / inliers) / kDegree : 0.0;
}

// "shared" with a spread: from the shared solution *a, each sensor refined alone (a local
// search, steps from 4 spreads down: the shared fit chose the mode), its estimate ψ_s ± σ_s
// combined with the shared ψ̄ ± √(spread² + σ̄²) by inverse variances. Returns each sensor's combined std.
std::vector<double> RefineSharedSensors(const Problem& problem, double rate_hz,
                                        const VideoHeadingOptions& o, Angles* a) {
  const int S = problem.num_sensors();
  VideoHeadingOptions free = o;
  free.shared = false;
  const double spread = o.shared_spread_deg * kDegree;
  double shared_rms = 0.0;  // the shared heading's own std adds to the spread
  for (int s = 0; s < S; ++s) shared_rms = std::max(shared_rms, InlierRmsDeg(problem, *a, s, o));
  const double shared_sigma = HeadingStd(problem, *a, 0, shared_rms, rate_hz, o) * kDegree;
  const double prior_var = spread * spread + (std::isfinite(shared_sigma) ? shared_sigma * shared_sigma : 0.0);
  const Angles alone = Refine(problem, *a, free, std::min(4.0 * spread, 2.0 * kPi / o.grid_steps));
  std::vector<double> std_deg(S);
  for (int s = 0; s < S; ++s) {
    const double sigma =
        HeadingStd(problem, alone, s, InlierRmsDeg(problem, alone, s, free), rate_hz, free) * kDegree;
    const double w_data = std::isfinite(sigma) ? 1.0 / (sigma * sigma) : 0.0;
    const double w_prior = 1.0 / prior_var;
    a->psi[s] += w_data * Wrap(alone.psi[s] - a->psi[s]) / (w_data + w_prior);
    std_deg[s] = 1.0 / std::sqrt(w_data + w_prior) / kDegree;
  }
  return std_deg;
}

}  // namespace

bool VideoHeadingOptions::Check(std::string* problem) const {
  auto fail = [&](const std::string& why) {
    if (problem) *problem = why;
    return false;
  };
  if (grid_steps < 4) return fail(StrCat("grid_steps = ", grid_steps, " (≥ 4)"));
  if (grid_max_frames < 5) return fail(StrCat("grid_max_frames = ", grid_max_frames, " (≥ 5)"));
  if (!(refine_tolerance_deg > 0.0)) return fail("refine_tolerance_deg must be > 0");
  if (!(robust_scale_deg > 0.0)) return fail("robust_scale_deg must be > 0");
  if (!(prior_weight >= 0.0)) return fail("prior_weight must be ≥ 0");
  if (!(min_confidence >= 0.0 && min_confidence < 1.0)) return fail("min_confidence must be in [0, 1)");
  if (!(min_limb_px >= 0.0)) return fail("min_limb_px must be ≥ 0");
  if (!(min_foreshortening > 0.0 && min_foreshortening < 1.0)) {
    return fail("min_foreshortening must be in (0, 1)");
  }
  if (!(correlation_time_s >= 0.0)) return fail("correlation_time_s must be ≥ 0");
  if (!(shared_spread_deg >= 0.0)) return fail("shared_spread_deg must be ≥ 0");
  return true;
}

std::vector<HeadingLimb> HeadingLimbsOfBone(const BodyModel& model, const Eigen::VectorXd& betas,
                                            int bone) {
  std::vector<double> rest(3 * model.num_joints());
  RestJoints(model, betas.data(), static_cast<int>(betas.size()), rest.data());
  auto joint = [&](int j) { return Eigen::Vector3d(rest[3 * j], rest[3 * j + 1], rest[3 * j + 2]); };
  std::vector<HeadingLimb> limbs;
  auto add = [&](int from, int to) {
    HeadingLimb limb;
    limb.from = from;
    limb.to = to;
    limb.offset = joint(to) - joint(from);
    limbs.push_back(limb);
  };
  if (bone == kPelvis) {
    add(kLeftHip, kRightHip);  // both children of the pelvis: the hip line turns with it
    return limbs;
  }
  // The detected children (OpenPose has no spine, collar, hand or foot-joint keypoints in the
  // SMPL-joint order the association uses: knees, ankles, elbows, wrists, shoulders, hips, neck).
  for (int c = 0; c < model.num_joints(); ++c) {
    if (model.parent(c) != bone) continue;
    if (c == kLeftKnee || c == kRightKnee || c == kLeftAnkle || c == kRightAnkle ||
        c == kLeftElbow || c == kRightElbow || c == kLeftWrist || c == kRightWrist) {
      add(bone, c);
    }
  }
  return limbs;
}

bool HeadingShowsInLimbs(int bone) {
  return bone == kLeftElbow || bone == kRightElbow || bone == kLeftKnee || bone == kRightKnee;
}

double DefaultYawPriorDeg(int bone) {
  switch (bone) {
    case kLeftKnee: case kRightKnee: case kLeftHip: case kRightHip:
    case kLeftAnkle: case kRightAnkle:
      return 30.0;
    case kHead: case kNeck:
      return 40.0;
    default:
      return 0.0;
  }
}

VideoHeadingResult FitVideoHeadings(const std::vector<HeadingSensor>& sensors, int root,
                                    const Eigen::Matrix3d& camera_matrix,
                                    const std::vector<HeadingFrame>& frames, double video_rate_hz,
                                    const VideoHeadingOptions& options) {
  std::string why;
  if (!options.Check(&why)) throw Error(StrCat("VideoHeadingOptions: ", why));
  if (sensors.empty()) throw Error("FitVideoHeadings: no sensor");
  if (root >= static_cast<int>(sensors.size())) throw Error("FitVideoHeadings: root out of range");
  for (const HeadingSensor& s : sensors) {
    if (s.delta.size() != frames.size() || s.valid.size() != frames.size()) {
      throw Error(StrCat("FitVideoHeadings: sensor '", s.name, "' has ", s.delta.size(),
                         " frames, the video ", frames.size()));
    }
  }
  const Problem problem(sensors, root, camera_matrix, frames, options);
  const std::vector<bool> use = GridFrames(problem, static_cast<int>(frames.size()), options.grid_max_frames);
  Angles a = Refine(problem, GridSearch(problem, root, use, options), options,
                    2.0 * kPi / options.grid_steps);
  std::vector<double> spread_std;  // "shared" with a spread: each sensor's combined std
  const double shared_heading = Wrap(a.psi[0]);
  if (options.shared && options.shared_spread_deg > 0.0) {
    spread_std = RefineSharedSensors(problem, video_rate_hz, options, &a);
  }

  VideoHeadingResult r;
  r.facing_rad = Wrap(a.phi);
  if (options.shared) r.shared_heading_rad = shared_heading;
  std::vector<bool> frame_used(frames.size(), false);
  double total = 0.0;
  for (int s = 0; s < problem.num_sensors(); ++s) {
    r.heading_rad.push_back(Wrap(a.psi[s]));
    int n = 0;
    total += problem.DataCost(s, a.psi[s], a.phi, nullptr, &n);
    double sum2 = 0.0;
    int inliers = 0;
    for (const Observation& ob : problem.data(s).obs) {
      double res = 0.0, w = 0.0;
      if (!problem.Residual(s, ob, a.psi[s], a.phi, &res, &w)) continue;
      frame_used[ob.frame] = true;
      if (std::abs(res) < 3.0 * options.robust_scale_deg * kDegree) {
        sum2 += res * res;
        ++inliers;
      }
    }
    r.observations.push_back(n);
    r.num_observations += n;
    r.rms_deg.push_back(inliers > 0 ? std::sqrt(sum2 / inliers) / kDegree : 0.0);
  }
  for (int s = 0; s < problem.num_sensors(); ++s) {
    r.heading_std_deg.push_back(spread_std.empty()
                                    ? HeadingStd(problem, a, s, r.rms_deg[s], video_rate_hz, options)
                                    : spread_std[s]);
  }
  r.num_frames = static_cast<int>(std::count(frame_used.begin(), frame_used.end(), true));
  r.mean_cost = r.num_observations > 0 ? total / r.num_observations
                                       : std::numeric_limits<double>::infinity();
  return r;
}

}  // namespace vipcap
