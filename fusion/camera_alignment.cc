#include "fusion/camera_alignment.h"

#include <Eigen/Dense>
#include <Eigen/SVD>
#include <algorithm>
#include <cmath>

#include "core/error.h"
#include "core/rotation.h"

namespace vipcap {

namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kRadToDeg = 180.0 / kPi;

double AngleDeg(const Eigen::Matrix3d& a, const Eigen::Matrix3d& b) {
  return LogSO3(Eigen::Matrix3d(a * b.transpose())).norm() * kRadToDeg;
}

// Confident joints of an observation as (point relative to the pelvis, normalised, weight).
struct Correspondences {
  std::vector<Eigen::Vector3d> points;
  std::vector<Eigen::Vector2d> normalised;
  std::vector<double> weights;
};

Correspondences Collect(const AlignmentObservation& obs, const Eigen::Matrix3d& K,
                        const Eigen::Matrix<double, 5, 1>& dist, double min_confidence) {
  Correspondences c;
  const Eigen::Vector3d pelvis = obs.joints_in_world.row(0).transpose();
  for (int j = 0; j < kAlignmentJoints; ++j) {
    const double conf = obs.keypoints(j, 2);
    if (!(conf >= min_confidence) || !std::isfinite(conf)) continue;
    const Eigen::Vector2d px(obs.keypoints(j, 0), obs.keypoints(j, 1));
    const Eigen::Vector3d x = obs.joints_in_world.row(j).transpose();
    if (!px.allFinite() || !x.allFinite()) continue;
    c.points.push_back(x - pelvis);
    c.normalised.push_back(UndistortPixel(px, K, dist));
    c.weights.push_back(conf);
  }
  return c;
}

// Root (pelvis) position in the camera, metric, given camera_from_world rotation (step 2).
bool RootInCamera(const Correspondences& c, const Eigen::Matrix3d& cam_from_world,
                  Eigen::Vector3d* p) {
  Eigen::Matrix3d ata = Eigen::Matrix3d::Zero();
  Eigen::Vector3d atb = Eigen::Vector3d::Zero();
  for (size_t i = 0; i < c.points.size(); ++i) {
    const Eigen::Vector3d rd = cam_from_world * c.points[i];
    for (int axis = 0; axis < 2; ++axis) {
      Eigen::Vector3d row = Eigen::Vector3d::Zero();
      row[axis] = 1.0;
      row[2] = -c.normalised[i][axis];
      const double w = c.weights[i];
      ata += w * row * row.transpose();
      atb += w * row * (-row.dot(rd));
    }
  }
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(ata);
  if (svd.singularValues()[2] <= 1e-9 * std::max(1e-12, svd.singularValues()[0])) return false;
  *p = ata.ldlt().solve(atb);
  return p->allFinite() && p->z() > 0.1;
}

}  // namespace

bool PelvisInCamera(const AlignmentObservation& observation, const Eigen::Matrix3d& K,
                    const Eigen::Matrix<double, 5, 1>& dist, double min_confidence,
                    int min_joints, const Eigen::Matrix3d& cam_from_world,
                    Eigen::Vector3d* pelvis_in_cam, double* rms_px) {
  const Correspondences c = Collect(observation, K, dist, min_confidence);
  if (static_cast<int>(c.points.size()) < std::max(2, min_joints)) return false;
  if (!RootInCamera(c, cam_from_world, pelvis_in_cam)) return false;
  if (rms_px) {
    const double f = 0.5 * (K(0, 0) + K(1, 1));
    double sum = 0.0;
    for (size_t i = 0; i < c.points.size(); ++i) {
      const Eigen::Vector3d x = cam_from_world * c.points[i] + *pelvis_in_cam;
      sum += (x.head<2>() / x.z() - c.normalised[i]).squaredNorm();
    }
    *rms_px = f * std::sqrt(sum / c.points.size());
  }
  return true;
}

bool CameraAlignmentOptions::Check(std::string* problem) const {
  auto fail = [&](const char* what) {
    if (problem) *problem = what;
    return false;
  };
  if (!(min_confidence >= 0.0 && min_confidence < 1.0)) return fail("min_confidence must be in [0, 1)");
  if (min_joints < 6) return fail("min_joints must be >= 6 (the DLT needs 6 points)");
  if (max_frames < 1) return fail("max_frames must be >= 1");
  if (!(rotation_inlier_deg > 0.0)) return fail("rotation_inlier_deg must be > 0");
  if (!(huber_m > 0.0)) return fail("huber_m must be > 0");
  if (!(smooth_window_s >= 0.0)) return fail("smooth_window_s must be >= 0");
  return true;
}

std::string CameraAlignment::BriefReport() const {
  if (!ok) return StrCat("alignment failed: ", reason);
  int used = 0;
  for (int n : person_observations) used += n;
  return StrCat("alignment: scale ", traj_from_world.scale, ", rotation inliers ",
                rotation_inliers, "/", rotation_candidates, " (spread ", rotation_spread_deg,
                " deg), ", used, " observations, position RMS ", position_rms_m, " m");
}

Eigen::Vector2d UndistortPixel(const Eigen::Vector2d& pixel, const Eigen::Matrix3d& K,
                               const Eigen::Matrix<double, 5, 1>& d) {
  const double fx = K(0, 0), fy = K(1, 1), cx = K(0, 2), cy = K(1, 2), skew = K(0, 1);
  const double yd = (pixel.y() - cy) / fy;
  const double xd = (pixel.x() - cx - skew * yd) / fx;
  if (d.isZero(0.0)) return {xd, yd};
  double x = xd, y = yd;
  for (int it = 0; it < 20; ++it) {
    const double r2 = x * x + y * y;
    const double radial = 1.0 + r2 * (d[0] + r2 * (d[1] + r2 * d[4]));
    const double dx = 2.0 * d[2] * x * y + d[3] * (r2 + 2.0 * x * x);
    const double dy = d[2] * (r2 + 2.0 * y * y) + 2.0 * d[3] * x * y;
    x = (xd - dx) / radial;
    y = (yd - dy) / radial;
  }
  return {x, y};
}

bool DltPose(const std::vector<Eigen::Vector3d>& points,
             const std::vector<Eigen::Vector2d>& normalised, const std::vector<double>& weights,
             Eigen::Matrix3d* rotation, Eigen::Vector3d* translation) {
  const int n = static_cast<int>(points.size());
  if (n < 6 || normalised.size() != points.size() || weights.size() != points.size()) return false;
  // Condition the points: centred, unit RMS distance.
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const auto& p : points) mean += p;
  mean /= n;
  double rms = 0.0;
  for (const auto& p : points) rms += (p - mean).squaredNorm();
  rms = std::sqrt(rms / n);
  if (!(rms > 1e-9)) return false;
  Eigen::MatrixXd a(2 * n, 12);
  for (int i = 0; i < n; ++i) {
    Eigen::Vector4d x;
    x << (points[i] - mean) / rms, 1.0;
    const double w = std::sqrt(std::max(0.0, weights[i]));
    a.row(2 * i) << w * x.transpose(), Eigen::RowVector4d::Zero(), -w * normalised[i].x() * x.transpose();
    a.row(2 * i + 1) << Eigen::RowVector4d::Zero(), w * x.transpose(), -w * normalised[i].y() * x.transpose();
  }
  Eigen::JacobiSVD<Eigen::MatrixXd> svd(a, Eigen::ComputeFullV);
  const Eigen::VectorXd& s = svd.singularValues();
  if (!(s[10] > 1e-9 * s[0])) return false;  // the null space must be one-dimensional
  const Eigen::VectorXd v = svd.matrixV().col(11);
  Eigen::Matrix<double, 3, 4> pc;
  pc << v.segment<4>(0).transpose(), v.segment<4>(4).transpose(), v.segment<4>(8).transpose();
  // Undo the conditioning: P X = Pc [(X − m)/σ; 1].
  Eigen::Matrix<double, 3, 4> p;
  p.leftCols<3>() = pc.leftCols<3>() / rms;
  p.col(3) = pc.col(3) - pc.leftCols<3>() * mean / rms;
  // In front of the camera: the centroid's depth positive.
  if ((p.leftCols<3>() * mean + p.col(3)).z() < 0.0) p = -p;
  const Eigen::Matrix3d m = p.leftCols<3>();
  if (!(m.determinant() > 0.0)) return false;
  Eigen::JacobiSVD<Eigen::Matrix3d> msvd(m, Eigen::ComputeFullU | Eigen::ComputeFullV);
  const double alpha = msvd.singularValues().mean();
  if (!(alpha > 0.0)) return false;
  *rotation = msvd.matrixU() * msvd.matrixV().transpose();
  *translation = p.col(3) / alpha;
  return rotation->allFinite() && translation->allFinite();
}

namespace {

Eigen::Matrix3d CamRotation(const Eigen::Matrix4d& cam_from_traj) { return cam_from_traj.topLeftCorner<3, 3>(); }
Eigen::Vector3d CamTranslation(const Eigen::Matrix4d& cam_from_traj) { return cam_from_traj.topRightCorner<3, 1>(); }

// One detection's root (pelvis) position in the camera, in the terms of the offsets' fit.
struct RootInCameraObservation {
  int person, frame;
  Eigen::Vector3d lhs_c0;   // R_a c_0^SIP
  Eigen::Vector3d camera;   // R_cᵀ t_c (the λ column)
  Eigen::Vector3d rhs;      // R_cᵀ p_cam
  Eigen::Vector3d c0;       // c_0^SIP
};

// A detection with a valid camera and enough confident joints, and its correspondences.
struct UsableObservation {
  const AlignmentObservation* obs;
  Correspondences c;
};

// 1. The rotation traj_from_world: a DLT camera per sampled detection gives a candidate; the
// chordal mean of the largest consensus. False (out->reason said) where the detections disagree.
bool ConsensusRotation(const std::vector<UsableObservation>& usable,
                       const std::vector<Eigen::Matrix4d>& cam_from_traj,
                       const CameraAlignmentOptions& options, Eigen::Matrix3d* ra, CameraAlignment* out) {
  std::vector<Eigen::Matrix3d> candidates;
  const int n = static_cast<int>(usable.size());
  const int samples = std::min(n, options.max_frames);
  for (int k = 0; k < samples; ++k) {
    const UsableObservation& u = usable[static_cast<size_t>(static_cast<long>(k) * n / samples)];
    Eigen::Matrix3d r;
    Eigen::Vector3d t;
    if (!DltPose(u.c.points, u.c.normalised, u.c.weights, &r, &t)) continue;
    candidates.push_back(CamRotation(cam_from_traj[u.obs->video_frame]).transpose() * r);
  }
  out->rotation_candidates = static_cast<int>(candidates.size());
  if (candidates.empty()) {
    out->reason = "no detection gave a DLT pose (too few or coplanar confident joints)";
    return false;
  }
  int best = 0, best_count = -1;
  for (size_t i = 0; i < candidates.size(); ++i) {
    int count = 0;
    for (const auto& other : candidates) {
      if (AngleDeg(candidates[i], other) <= options.rotation_inlier_deg) ++count;
    }
    if (count > best_count) best = static_cast<int>(i), best_count = count;
  }
  Eigen::Matrix3d sum = Eigen::Matrix3d::Zero();
  std::vector<const Eigen::Matrix3d*> inliers;
  for (const auto& other : candidates) {
    if (AngleDeg(candidates[best], other) <= options.rotation_inlier_deg) {
      sum += other;
      inliers.push_back(&other);
    }
  }
  *ra = ProjectToSO3(sum);
  out->rotation_inliers = static_cast<int>(inliers.size());
  double spread = 0.0;
  for (const auto* r : inliers) spread += std::pow(AngleDeg(*r, *ra), 2);
  out->rotation_spread_deg = std::sqrt(spread / inliers.size());
  if (out->rotation_inliers < std::max(2, out->rotation_candidates / 3)) {
    out->reason = StrCat("the detections do not agree on the camera's orientation (",
                        out->rotation_inliers, " of ", out->rotation_candidates,
                        " candidates within ", options.rotation_inlier_deg, " deg)");
    return false;
  }
  return true;
}

// 2. Each usable detection's root position in the camera (those in front of it); counts them
// per person into out->person_observations.
std::vector<RootInCameraObservation> RootPositions(const std::vector<UsableObservation>& usable,
                                                   const std::vector<Eigen::Matrix4d>& cam_from_traj,
                                                   const Eigen::Matrix3d& ra, CameraAlignment* out) {
  std::vector<RootInCameraObservation> roots;
  for (const UsableObservation& u : usable) {
    const int f = u.obs->video_frame;
    Eigen::Vector3d p;
    if (!RootInCamera(u.c, CamRotation(cam_from_traj[f]) * ra, &p)) continue;
    RootInCameraObservation r;
    r.person = u.obs->person;
    r.frame = f;
    r.c0 = u.obs->joints_in_world.row(0).transpose();
    r.lhs_c0 = ra * r.c0;
    r.camera = CamRotation(cam_from_traj[f]).transpose() * CamTranslation(cam_from_traj[f]);
    r.rhs = CamRotation(cam_from_traj[f]).transpose() * p;
    roots.push_back(r);
    ++out->person_observations[u.obs->person];
  }
  return roots;
}

// 3. λ = 1/s and the constant offsets, by Huber-reweighted least squares; out->traj_from_world.
bool FitScale(const std::vector<RootInCameraObservation>& roots, const Eigen::Matrix3d& ra, int num_persons,
              bool estimate_scale, const CameraAlignmentOptions& options, double* lambda_out,
              CameraAlignment* out) {
  const int unknowns = 3 * num_persons + (estimate_scale ? 1 : 0);
  Eigen::VectorXd x = Eigen::VectorXd::Zero(unknowns);
  std::vector<double> w(roots.size(), 1.0);
  double lambda = 1.0;
  for (int round = 0; round < 3; ++round) {
    Eigen::MatrixXd ata = Eigen::MatrixXd::Zero(unknowns, unknowns);
    Eigen::VectorXd atb = Eigen::VectorXd::Zero(unknowns);
    for (size_t i = 0; i < roots.size(); ++i) {
      const RootInCameraObservation& r = roots[i];
      Eigen::MatrixXd a = Eigen::MatrixXd::Zero(3, unknowns);
      a.block<3, 3>(0, 3 * r.person) = ra;
      Eigen::Vector3d b = r.rhs - r.lhs_c0;
      if (estimate_scale) a.col(unknowns - 1) = r.camera;
      else b -= r.camera;
      ata += w[i] * a.transpose() * a;
      atb += w[i] * a.transpose() * b;
    }
    for (int p = 0; p < num_persons; ++p) {
      if (out->person_observations[p] == 0) ata.block<3, 3>(3 * p, 3 * p) += Eigen::Matrix3d::Identity();
    }
    Eigen::JacobiSVD<Eigen::MatrixXd> svd(ata);
    const auto& sv = svd.singularValues();
    if (!(sv[unknowns - 1] > 1e-9 * sv[0])) {
      out->reason = "scale and offsets are not determined (the camera centre barely moves relative "
                   "to the wearers: a static camera cannot fix a non-metric trajectory's scale)";
      return false;
    }
    x = ata.ldlt().solve(atb);
    lambda = estimate_scale ? x[unknowns - 1] : 1.0;
    double sum2 = 0.0;
    for (size_t i = 0; i < roots.size(); ++i) {
      const RootInCameraObservation& r = roots[i];
      const Eigen::Vector3d e = ra * x.segment<3>(3 * r.person) + lambda * r.camera - (r.rhs - r.lhs_c0);
      const double norm = e.norm();
      w[i] = norm <= options.huber_m ? 1.0 : options.huber_m / norm;
      sum2 += norm * norm;
    }
    out->position_rms_m = std::sqrt(sum2 / roots.size());
  }
  if (!(lambda > 0.0) || !std::isfinite(lambda)) {
    out->reason = StrCat("the fitted scale is not positive (1/s = ", lambda, ")");
    return false;
  }
  out->traj_from_world.scale = 1.0 / lambda;
  out->traj_from_world.rotation = ra;
  out->traj_from_world.translation.setZero();

  *lambda_out = lambda;
  return true;
}

// 4. Per-frame offsets per person: a windowed component-wise median, gaps interpolated, ends
// held, then a moving mean over the same window.
void SmoothedOffsets(const std::vector<RootInCameraObservation>& roots, const Eigen::Matrix3d& ra,
                     double lambda, int num_persons, int num_frames, double video_rate_hz,
                     const CameraAlignmentOptions& options, CameraAlignment* out) {
  const int half = static_cast<int>(std::round(options.smooth_window_s * video_rate_hz));
  for (int p = 0; p < num_persons; ++p) {
    std::vector<std::vector<Eigen::Vector3d>> at(num_frames);
    for (const RootInCameraObservation& r : roots) {
      if (r.person != p) continue;
      at[r.frame].push_back(ra.transpose() * (r.rhs - lambda * r.camera) - r.c0);
    }
    std::vector<Eigen::Vector3d>& off = out->person_offset[p];
    if (out->person_observations[p] == 0) {
      off.assign(num_frames, Eigen::Vector3d::Zero());
      continue;
    }
    std::vector<bool> have(num_frames, false);
    off.assign(num_frames, Eigen::Vector3d::Zero());
    for (int f = 0; f < num_frames; ++f) {
      if (at[f].empty()) continue;
      // Component-wise median over the window.
      std::vector<double> comp[3];
      for (int g = std::max(0, f - half); g <= std::min(num_frames - 1, f + half); ++g) {
        for (const auto& o : at[g]) for (int c = 0; c < 3; ++c) comp[c].push_back(o[c]);
      }
      for (int c = 0; c < 3; ++c) {
        auto mid = comp[c].begin() + comp[c].size() / 2;
        std::nth_element(comp[c].begin(), mid, comp[c].end());
        off[f][c] = *mid;
      }
      have[f] = true;
    }
    // Interpolate gaps, hold the ends.
    int prev = -1;
    for (int f = 0; f < num_frames; ++f) {
      if (!have[f]) continue;
      if (prev < 0) {
        for (int g = 0; g < f; ++g) off[g] = off[f];
      } else {
        for (int g = prev + 1; g < f; ++g) {
          const double a = static_cast<double>(g - prev) / (f - prev);
          off[g] = (1.0 - a) * off[prev] + a * off[f];
        }
      }
      prev = f;
    }
    for (int g = prev + 1; g < num_frames; ++g) off[g] = off[prev];
    // The median is robust but piecewise flat; a moving mean over the same window makes the
    // offsets smooth, so the start does not put acceleration spikes into the inertial terms.
    if (half > 0) {
      std::vector<Eigen::Vector3d> mean(num_frames);
      for (int f = 0; f < num_frames; ++f) {
        const int lo = std::max(0, f - half), hi = std::min(num_frames - 1, f + half);
        Eigen::Vector3d sum = Eigen::Vector3d::Zero();
        for (int g = lo; g <= hi; ++g) sum += off[g];
        mean[f] = sum / (hi - lo + 1);
      }
      off = std::move(mean);
    }
  }
}

}  // namespace

CameraAlignment AlignCameraToBodies(const std::vector<AlignmentObservation>& observations,
                                    int num_persons,
                                    const std::vector<Eigen::Matrix4d>& cam_from_traj,
                                    const std::vector<bool>& valid, const Eigen::Matrix3d& K,
                                    const Eigen::Matrix<double, 5, 1>& dist,
                                    bool estimate_rotation, bool estimate_scale,
                                    double video_rate_hz, const CameraAlignmentOptions& options) {
  std::string problem;
  VIPCAP_CHECK(options.Check(&problem), "CameraAlignmentOptions: ", problem);
  VIPCAP_CHECK(cam_from_traj.size() == valid.size(), "cam_from_traj and valid differ in size");
  VIPCAP_CHECK(num_persons >= 1 && video_rate_hz > 0.0, "bad persons / rate");
  const int num_frames = static_cast<int>(cam_from_traj.size());
  CameraAlignment out;
  out.person_offset.assign(num_persons, {});
  out.person_observations.assign(num_persons, 0);

  // Usable observations: a valid camera and enough confident joints.
  std::vector<UsableObservation> usable;
  for (const AlignmentObservation& obs : observations) {
    VIPCAP_CHECK(obs.person >= 0 && obs.person < num_persons, "observation person ", obs.person);
    if (obs.video_frame < 0 || obs.video_frame >= num_frames || !valid[obs.video_frame]) continue;
    Correspondences c = Collect(obs, K, dist, options.min_confidence);
    if (static_cast<int>(c.points.size()) < options.min_joints) continue;
    usable.push_back({&obs, std::move(c)});
  }
  if (usable.empty()) {
    out.reason = StrCat("no frame with a valid camera and a detection with ≥ ", options.min_joints,
                        " confident joints");
    return out;
  }
  Eigen::Matrix3d ra = Eigen::Matrix3d::Identity();
  if (estimate_rotation && !ConsensusRotation(usable, cam_from_traj, options, &ra, &out)) return out;
  const std::vector<RootInCameraObservation> roots = RootPositions(usable, cam_from_traj, ra, &out);
  if (roots.empty()) {
    out.reason = "no detection gave a body position in front of the camera";
    return out;
  }
  double lambda = 1.0;
  if (!FitScale(roots, ra, num_persons, estimate_scale, options, &lambda, &out)) return out;
  SmoothedOffsets(roots, ra, lambda, num_persons, num_frames, video_rate_hz, options, &out);
  out.ok = true;
  return out;
}

}  // namespace vipcap
