#include "vision/board_pose.h"

#include <opengv/absolute_pose/CentralAbsoluteAdapter.hpp>
#include <opengv/sac/Ransac.hpp>
#include <opengv/sac_problems/absolute_pose/AbsolutePoseSacProblem.hpp>

#include <Eigen/Eigenvalues>
#include <Eigen/SVD>
#include <ceres/rotation.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <memory>
#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>

#include "core/error.h"

namespace vipcap {
namespace {

bool Fail(std::string* problem, const std::string& what) {
  if (problem != nullptr) *problem = what;
  return false;
}

BoardPose Invalid(BoardPose pose, const std::string& reason) {
  pose.valid = false;
  pose.cam_from_world = Eigen::Matrix4d::Identity();
  pose.reason = reason;
  return pose;
}

// One observed corner: its world point, its undistorted normalised coordinates and pixels.
struct Corner {
  int tag = 0;                   // index into the candidate tags
  Eigen::Vector3d in_world;      // m
  Eigen::Vector2d normalised;    // undistorted, z = 1 plane
  Eigen::Vector2d undistorted_px;  // K · (normalised, 1)
};

// Undistorted normalised coordinates of pixels. K⁻¹ (with skew) gives the distorted
// normalised point; OpenCV then inverts its distortion model iteratively (identity K).
std::vector<Eigen::Vector2d> Undistort(const std::vector<Eigen::Vector2d>& pixels,
                                       const Eigen::Matrix3d& K, const Eigen::VectorXd& distortion,
                                       double tolerance) {
  const Eigen::Matrix3d K_inv = K.inverse();
  std::vector<Eigen::Vector2d> out(pixels.size());
  for (size_t i = 0; i < pixels.size(); ++i) {
    out[i] = (K_inv * pixels[i].homogeneous()).hnormalized();
  }
  if (distortion.size() == 0 || distortion.isZero(0.0)) return out;
  std::vector<cv::Point2d> src(out.size()), dst;
  for (size_t i = 0; i < out.size(); ++i) src[i] = cv::Point2d(out[i].x(), out[i].y());
  std::vector<double> coefficients(distortion.data(), distortion.data() + distortion.size());
  const cv::Matx33d identity = cv::Matx33d::eye();
  cv::undistortPoints(src, dst, identity, coefficients, cv::noArray(), cv::noArray(),
                      cv::TermCriteria(cv::TermCriteria::COUNT + cv::TermCriteria::EPS, 100,
                                       tolerance));
  for (size_t i = 0; i < out.size(); ++i) out[i] = Eigen::Vector2d(dst[i].x, dst[i].y);
  return out;
}

Eigen::Vector2d Project(const Eigen::Matrix3d& K, const Eigen::Matrix3d& R,
                        const Eigen::Vector3d& t, const Eigen::Vector3d& x_in_world,
                        double* depth) {
  const Eigen::Vector3d x_in_cam = R * x_in_world + t;
  *depth = x_in_cam.z();
  return (K * (x_in_cam / x_in_cam.z())).head<2>();
}

// Refines cam_from_world (q, t) over the corners `used` (Huber, quaternion manifold). False if
// Ceres gives no usable solution (message in *why).
bool Refine(const std::vector<Corner>& corners, const std::vector<int>& used,
            const Eigen::Matrix3d& K, const BoardPoseOptions& options, Eigen::Quaterniond* q,
            Eigen::Vector3d* t, std::string* why) {
  ceres::Solver::Options solver_options;
  solver_options.linear_solver_type = ceres::DENSE_QR;
  solver_options.max_num_iterations = options.max_solver_iterations;
  solver_options.function_tolerance = 1e-12;
  solver_options.gradient_tolerance = 1e-14;
  solver_options.parameter_tolerance = 1e-14;
  solver_options.num_threads = 1;
  solver_options.logging_type = ceres::SILENT;
  ceres::Problem problem;
  for (const int i : used) {
    problem.AddResidualBlock(
        BoardCornerReprojectionError::Create(corners[i].undistorted_px, corners[i].in_world, K),
        new ceres::HuberLoss(options.huber_px), q->coeffs().data(), t->data());
  }
  problem.SetManifold(q->coeffs().data(), new ceres::EigenQuaternionManifold);
  ceres::Solver::Summary summary;
  ceres::Solve(solver_options, &problem, &summary);
  q->normalize();
  if (!summary.IsSolutionUsable()) {
    *why = summary.message;
    return false;
  }
  return true;
}

// RMS and worst reprojection error (px) of `used` corners; false if one is behind the camera.
bool Reprojection(const std::vector<Corner>& corners, const std::vector<int>& used,
                  const Eigen::Matrix3d& K, const Eigen::Matrix3d& R, const Eigen::Vector3d& t,
                  double* rms, double* worst) {
  double sum_squared = 0;
  *worst = 0;
  for (const int i : used) {
    double depth = 0;
    const Eigen::Vector2d u = Project(K, R, t, corners[i].in_world, &depth);
    if (!(depth > 1e-9)) return false;
    const double error = (u - corners[i].undistorted_px).norm();
    sum_squared += error * error;
    *worst = std::max(*worst, error);
  }
  *rms = std::sqrt(sum_squared / static_cast<double>(used.size()));
  return true;
}

// Unit normal of the plane through `used` corners (world frame), or false when they are not
// coplanar within tolerance × their extent.
bool PlaneNormal(const std::vector<Corner>& corners, const std::vector<int>& used,
                 double tolerance, Eigen::Vector3d* normal, Eigen::Vector3d* centroid) {
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const int i : used) mean += corners[i].in_world;
  mean /= static_cast<double>(used.size());
  Eigen::Matrix3Xd X(3, used.size());
  for (size_t k = 0; k < used.size(); ++k) X.col(k) = corners[used[k]].in_world - mean;
  const Eigen::JacobiSVD<Eigen::Matrix3Xd> svd(X, Eigen::ComputeFullU);
  const Eigen::Vector3d sigma = svd.singularValues();
  if (!(sigma(0) > 0.0) || sigma(2) > tolerance * sigma(0)) return false;
  *normal = svd.matrixU().col(2);
  *centroid = mean;
  return true;
}

// One corner's residual about a fixed pose (R̂, ĉ) for the covariance (step 8):
// x_in_cam = Exp(ω) R̂ (X − ĉ − δc), residual = K π(x_in_cam) − observed (px, order u, v).
// Parameters ω (3, rad, camera frame) and δc (3, m, world); evaluated at δ = 0 only.
struct CornerAboutPose {
  template <typename T>
  bool operator()(const T* const omega, const T* const delta_centre, T* residual) const {
    const Eigen::Matrix<T, 3, 1> p =
        R.cast<T>() * (corner_in_world.cast<T>() - centre.cast<T>() -
                       Eigen::Map<const Eigen::Matrix<T, 3, 1>>(delta_centre));
    T x[3];
    ceres::AngleAxisRotatePoint(omega, p.data(), x);
    if (!(x[2] > T(1e-9))) {
      residual[0] = residual[1] = T(0);
      return true;
    }
    const T xn = x[0] / x[2], yn = x[1] / x[2];
    residual[0] = K(0, 0) * xn + K(0, 1) * yn + K(0, 2) - observed_px.x();
    residual[1] = K(1, 1) * yn + K(1, 2) - observed_px.y();
    return true;
  }
  const Eigen::Vector2d observed_px;
  const Eigen::Vector3d corner_in_world;
  const Eigen::Matrix3d R;
  const Eigen::Vector3d centre;
  const Eigen::Matrix3d K;
};

// JᵀJ (6 × 6, order ω, δc) and the sum of squared residuals of `used` corners at (R, t).
Eigen::Matrix<double, 6, 6> PoseInformation(const std::vector<Corner>& corners,
                                            const std::vector<int>& used,
                                            const Eigen::Matrix3d& K, const Eigen::Matrix3d& R,
                                            const Eigen::Vector3d& t, double* ssr) {
  const Eigen::Vector3d centre = -R.transpose() * t;
  Eigen::Matrix<double, 6, 6> JtJ = Eigen::Matrix<double, 6, 6>::Zero();
  *ssr = 0;
  const double zero[3] = {0, 0, 0};
  const double* parameters[2] = {zero, zero};
  for (const int i : used) {
    ceres::AutoDiffCostFunction<CornerAboutPose, 2, 3, 3> cost(
        new CornerAboutPose{corners[i].undistorted_px, corners[i].in_world, R, centre, K});
    double residual[2];
    Eigen::Matrix<double, 2, 3, Eigen::RowMajor> J_omega, J_centre;
    double* jacobians[2] = {J_omega.data(), J_centre.data()};
    cost.Evaluate(parameters, residual, jacobians);
    Eigen::Matrix<double, 2, 6> J;
    J << J_omega, J_centre;
    JtJ += J.transpose() * J;
    *ssr += residual[0] * residual[0] + residual[1] * residual[1];
  }
  return JtJ;
}

}  // namespace

bool BoardPoseOptions::Check(std::string* problem) const {
  if (min_tags < 1) return Fail(problem, StrCat("min_tags ", min_tags, " < 1"));
  if (max_hamming < 0) return Fail(problem, StrCat("max_hamming ", max_hamming, " < 0"));
  if (!(min_decision_margin >= 0.0)) {
    return Fail(problem, StrCat("min_decision_margin ", min_decision_margin, " < 0"));
  }
  if (!(ransac_threshold_px > 0.0 && std::isfinite(ransac_threshold_px))) {
    return Fail(problem, StrCat("ransac_threshold_px ", ransac_threshold_px, " not > 0"));
  }
  if (ransac_max_iterations < 1) {
    return Fail(problem, StrCat("ransac_max_iterations ", ransac_max_iterations, " < 1"));
  }
  if (!(ransac_probability > 0.0 && ransac_probability < 1.0)) {
    return Fail(problem, StrCat("ransac_probability ", ransac_probability, " not in (0, 1)"));
  }
  if (!(huber_px > 0.0 && std::isfinite(huber_px))) {
    return Fail(problem, StrCat("huber_px ", huber_px, " not > 0"));
  }
  if (!(max_rms_px > 0.0)) return Fail(problem, StrCat("max_rms_px ", max_rms_px, " not > 0"));
  if (max_solver_iterations < 1) {
    return Fail(problem, StrCat("max_solver_iterations ", max_solver_iterations, " < 1"));
  }
  if (!(undistort_tolerance > 0.0)) {
    return Fail(problem, StrCat("undistort_tolerance ", undistort_tolerance, " not > 0"));
  }
  if (!(ambiguity_rms_ratio >= 1.0 && std::isfinite(ambiguity_rms_ratio))) {
    return Fail(problem, StrCat("ambiguity_rms_ratio ", ambiguity_rms_ratio, " not >= 1"));
  }
  if (!(ambiguity_same_pose_deg >= 0.0)) {
    return Fail(problem, StrCat("ambiguity_same_pose_deg ", ambiguity_same_pose_deg, " < 0"));
  }
  if (!(coplanar_tolerance >= 0.0)) {
    return Fail(problem, StrCat("coplanar_tolerance ", coplanar_tolerance, " < 0"));
  }
  if (!(corner_sigma_px > 0.0 && std::isfinite(corner_sigma_px))) {
    return Fail(problem, StrCat("corner_sigma_px ", corner_sigma_px, " not > 0"));
  }
  if (!(max_position_std_m > 0.0)) {
    return Fail(problem, StrCat("max_position_std_m ", max_position_std_m, " not > 0"));
  }
  if (!(max_rotation_std_deg > 0.0)) {
    return Fail(problem, StrCat("max_rotation_std_deg ", max_rotation_std_deg, " not > 0"));
  }
  return true;
}

namespace {

void CheckCamera(const Eigen::Matrix3d& camera_matrix, const Eigen::VectorXd& distortion) {
  const Eigen::Matrix3d& K = camera_matrix;
  VIPCAP_CHECK(K.allFinite() && K(0, 0) > 0 && K(1, 1) > 0 && K(1, 0) == 0 && K(2, 0) == 0 &&
                   K(2, 1) == 0 && K(2, 2) == 1,
               "camera matrix must be finite with fx, fy > 0 and rows (·,·,·), (0,·,·), (0,0,1)");
  const Eigen::Index n_dist = distortion.size();
  VIPCAP_CHECK(n_dist == 0 || n_dist == 4 || n_dist == 5 || n_dist == 8 || n_dist == 12 ||
                   n_dist == 14,
               "distortion needs 0, 4, 5, 8, 12 or 14 coefficients, got ", n_dist);
  VIPCAP_CHECK(distortion.allFinite(), "distortion coefficients must be finite");
  VIPCAP_CHECK(n_dist < 14 || (distortion(12) == 0 && distortion(13) == 0),
               "tilted-sensor distortion terms are not supported");

}

// 1. Candidate tags: known, decoded well enough, detected once; sorted by id.
std::vector<const AprilTagDetection*> CandidateTags(const std::vector<AprilTagDetection>& detections,
                                                    const BoardLayout& layout, const BoardPoseOptions& options) {
  std::map<int, int> count_by_id;
  for (const AprilTagDetection& d : detections) {
    if (layout.count(d.id) != 0 && d.hamming <= options.max_hamming &&
        d.decision_margin >= options.min_decision_margin) {
      ++count_by_id[d.id];
    }
  }
  std::vector<const AprilTagDetection*> tags;
  for (const AprilTagDetection& d : detections) {
    auto it = count_by_id.find(d.id);
    if (it == count_by_id.end() || it->second != 1) continue;
    if (d.hamming > options.max_hamming || d.decision_margin < options.min_decision_margin) {
      continue;
    }
    bool finite = true;
    for (const Eigen::Vector2d& c : d.corners_in_image) finite = finite && c.allFinite();
    if (finite) tags.push_back(&d);
  }
  std::sort(tags.begin(), tags.end(),
            [](const AprilTagDetection* a, const AprilTagDetection* b) { return a->id < b->id; });

  return tags;
}

// 2. Every corner undistorted, with its board point and bearing.
bool UndistortCorners(const std::vector<const AprilTagDetection*>& tags, const BoardLayout& layout,
                      const Eigen::Matrix3d& K, const Eigen::VectorXd& distortion,
                      const BoardPoseOptions& options, std::vector<Corner>* corners,
                      opengv::bearingVectors_t* bearings, opengv::points_t* points, std::string* why) {
  std::vector<Eigen::Vector2d> pixels;
  for (const AprilTagDetection* d : tags) {
    for (const Eigen::Vector2d& c : d->corners_in_image) pixels.push_back(c);
  }
  const std::vector<Eigen::Vector2d> normalised =
      Undistort(pixels, K, distortion, options.undistort_tolerance);
  corners->resize(pixels.size());
  for (size_t i = 0; i < corners->size(); ++i) {
    Corner& c = (*corners)[i];
    c.tag = static_cast<int>(i / 4);
    c.in_world = layout.at(tags[i / 4]->id)[i % 4];
    c.normalised = normalised[i];
    c.undistorted_px = (K * normalised[i].homogeneous()).head<2>();
    if (!c.normalised.allFinite()) return Fail(why, "undistortion gave non-finite corners");
    bearings->push_back(c.normalised.homogeneous().normalized());
    points->push_back(c.in_world);
  }
  const int sample_size = options.method == AbsolutePoseMethod::kEPnP ? 6 : 3;
  if (static_cast<int>(corners->size()) < std::max(sample_size, 4)) {
    return Fail(why, StrCat(corners->size(), " corners, too few for the absolute-pose solver"));
  }

  return true;
}

// The corners of the tags all four of whose corners `per_tag` counts.
std::vector<int> CornersOfCompleteTags(const std::vector<Corner>& corners, const std::vector<int>& per_tag) {
  std::vector<int> used;  // corner indices
  for (size_t i = 0; i < corners.size(); ++i) {
    if (per_tag[corners[i].tag] == 4) used.push_back(static_cast<int>(i));
  }
  return used;
}

// 3. RANSAC (OpenGV: model = world_from_cam [R | t]; score 1 − cos of the bearing angle), then
// 4. the tags whose four corners are all inliers.
bool RansacPose(const std::vector<Corner>& corners, const opengv::bearingVectors_t& bearings,
                const opengv::points_t& points, int num_tags, const Eigen::Matrix3d& K,
                const BoardPoseOptions& options, Eigen::Quaterniond* q, Eigen::Vector3d* t,
                std::vector<int>* used, std::string* why) {
  opengv::absolute_pose::CentralAbsoluteAdapter adapter(bearings, points);
  using Problem = opengv::sac_problems::absolute_pose::AbsolutePoseSacProblem;
  auto sac_problem = std::make_shared<Problem>(
      adapter, options.method == AbsolutePoseMethod::kEPnP ? Problem::EPNP : Problem::KNEIP,
      /*randomSeed=*/false);
  opengv::sac::Ransac<Problem> ransac;
  ransac.sac_model_ = sac_problem;
  const double focal = 0.5 * (K(0, 0) + K(1, 1));
  ransac.threshold_ = 1.0 - std::cos(std::atan(options.ransac_threshold_px / focal));
  ransac.max_iterations_ = options.ransac_max_iterations;
  ransac.probability_ = options.ransac_probability;
  if (!ransac.computeModel(0) || ransac.inliers_.empty()) {
    return Fail(why, "RANSAC found no absolute pose");
  }
  const opengv::transformation_t world_from_cam = ransac.model_coefficients_;
  if (!world_from_cam.allFinite()) return Fail(why, "RANSAC gave a non-finite pose");
  const Eigen::Matrix3d R0 = world_from_cam.leftCols<3>().transpose();
  *t = -R0 * world_from_cam.col(3);
  *q = Eigen::Quaterniond(R0);
  q->normalize();

  // 4. Tags whose four corners are all inliers.
  std::vector<int> inlier_corners_per_tag(num_tags, 0);
  for (const int i : ransac.inliers_) ++inlier_corners_per_tag[corners[i].tag];
  *used = CornersOfCompleteTags(corners, inlier_corners_per_tag);

  return true;
}

// 5. Ceres refinement of all used corners, then the consensus re-evaluated with the refined pose
// (a minimal sample of noisy corners can misjudge a good tag) and refined again, until the set of
// used tags no longer changes (at most 4 rounds).
bool RefineConsensus(const std::vector<Corner>& corners, int num_tags, const Eigen::Matrix3d& K,
                     const BoardPoseOptions& options, std::vector<int>* used, Eigen::Quaterniond* q,
                     Eigen::Vector3d* t, std::string* why) {
  for (int round = 0; round < 4; ++round) {
    if (static_cast<int>(used->size() / 4) < options.min_tags) {
      return Fail(why, StrCat(used->size() / 4, " tags consistent with one pose, min_tags is ",
                                  options.min_tags));
    }
    std::string refine_why;
    if (!Refine(corners, *used, K, options, q, t, &refine_why)) {
      return Fail(why, "refinement failed: " + refine_why);
    }
    // Re-evaluate every candidate corner against the refined pose.
    const Eigen::Matrix3d R = q->toRotationMatrix();
    std::vector<int> good_corners_per_tag(num_tags, 0);
    for (const Corner& c : corners) {
      double depth = 0;
      const Eigen::Vector2d u = Project(K, R, *t, c.in_world, &depth);
      if (depth > 1e-9 && (u - c.undistorted_px).norm() <= options.ransac_threshold_px) {
        ++good_corners_per_tag[c.tag];
      }
    }
    std::vector<int> next = CornersOfCompleteTags(corners, good_corners_per_tag);
    if (next == *used) break;
    *used = std::move(next);
  }
  const int used_tags = static_cast<int>(used->size() / 4);
  if (used_tags < options.min_tags) {
    return Fail(why, StrCat(used_tags, " tags consistent with one pose, min_tags is ",
                                options.min_tags));
  }

  return true;
}

// 6. Planar two-fold ambiguity: the mirror solution refined and compared.
bool ResolvePlanarAmbiguity(const std::vector<Corner>& corners, const std::vector<int>& used,
                            const Eigen::Matrix3d& K, const BoardPoseOptions& options, int used_tags,
                            BoardPose* pose, Eigen::Quaterniond* q, Eigen::Vector3d* t, std::string* why) {
  Eigen::Vector3d normal_in_world, centroid_in_world;
  if (PlaneNormal(corners, used, options.coplanar_tolerance, &normal_in_world,
                  &centroid_in_world)) {
    pose->planar = true;
    const Eigen::Matrix3d R = q->toRotationMatrix();
    const Eigen::Vector3d n = R * normal_in_world;
    const Eigen::Vector3d c = R * centroid_in_world + *t;
    const Eigen::Vector3d v = c.normalized();
    const Eigen::Vector3d n_mirror = 2.0 * n.dot(v) * v - n;
    const Eigen::Quaterniond flip = Eigen::Quaterniond::FromTwoVectors(n, n_mirror);
    // x' = flip (x − c) + c for every point x of the plane in the camera frame.
    Eigen::Quaterniond q_mirror = (flip * *q).normalized();
    Eigen::Vector3d t_mirror = flip * (*t - c) + c;
    double rms = 0, worst = 0, rms_start = 0, rms_mirror = 0, worst_mirror = 0;
    const bool ok = Reprojection(corners, used, K, R, *t, &rms, &worst);
    const double start_angle_deg = q->angularDistance(q_mirror) * 180.0 / M_PI;
    const bool start_ok = ok && Reprojection(corners, used, K, q_mirror.toRotationMatrix(),
                                             t_mirror, &rms_start, &worst_mirror);
    std::string mirror_why;
    if (start_ok && start_angle_deg > options.ambiguity_same_pose_deg &&
        Refine(corners, used, K, options, &q_mirror, &t_mirror, &mirror_why) &&
        Reprojection(corners, used, K, q_mirror.toRotationMatrix(), t_mirror, &rms_mirror,
                     &worst_mirror)) {
      pose->mirror_rms_px = rms_mirror;
      pose->mirror_angle_deg = q->angularDistance(q_mirror) * 180.0 / M_PI;
      // Refined back onto the same pose: the cost is flat along the flip, so the unrefined
      // mirror start is the alternative to judge (it fits about as well when the flip is
      // undetermined, far worse when the pose is well conditioned).
      if (!(pose->mirror_angle_deg > options.ambiguity_same_pose_deg)) {
        pose->mirror_rms_px = rms_mirror = rms_start;
        pose->mirror_angle_deg = start_angle_deg;
        q_mirror = *q;  // never swap to it
        t_mirror = *t;
      }
      const double better = std::min(rms, rms_mirror), worse = std::max(rms, rms_mirror);
      if (!(worse >= options.ambiguity_rms_ratio * better)) {
        return Fail(why, StrCat("ambiguous planar pose: ", used_tags,
                                    " coplanar tags fit two poses ", pose->mirror_angle_deg,
                                    " deg apart with RMS ", rms, " px and ", rms_mirror,
                                    " px (ratio ", worse / std::max(better, 1e-300),
                                    " < ambiguity_rms_ratio ", options.ambiguity_rms_ratio, ")"));
      }
      if (rms_mirror < rms) {
        // The mirror is clearly better: RANSAC started in its basin. Swap, keeping the
        // other's RMS as the mirror's.
        pose->mirror_rms_px = rms;
        *q = q_mirror;
        *t = t_mirror;
      }
    }
  }
  return true;
}

// 7. Checks on the refined pose.
bool CheckRefinedPose(const std::vector<Corner>& corners, const std::vector<int>& used,
                      const Eigen::Matrix3d& K, const Eigen::Matrix3d& R, const Eigen::Vector3d& t,
                      const BoardPoseOptions& options, BoardPose* pose, std::string* why) {
  double sum_squared = 0, worst = 0;
  for (const int i : used) {
    double depth = 0;
    const Eigen::Vector2d u = Project(K, R, t, corners[i].in_world, &depth);
    if (!(depth > 1e-9)) return Fail(why, "a used corner is behind the camera");
    const double error = (u - corners[i].undistorted_px).norm();
    sum_squared += error * error;
    worst = std::max(worst, error);
  }
  pose->rms_reprojection_px = std::sqrt(sum_squared / static_cast<double>(used.size()));
  if (!(pose->rms_reprojection_px <= options.max_rms_px)) {
    return Fail(why, StrCat("RMS reprojection ", pose->rms_reprojection_px, " px > max_rms_px ",
                                options.max_rms_px));
  }
  if (!(worst <= options.ransac_threshold_px)) {
    return Fail(why, StrCat("a corner reprojects ", worst, " px off after refinement"));
  }

  return true;
}

// 8. Conditioning: first-order covariance of (rotation, camera centre).
bool CheckConditioning(const std::vector<Corner>& corners, const std::vector<int>& used,
                       const Eigen::Matrix3d& K, const Eigen::Matrix3d& R, const Eigen::Vector3d& t,
                       const BoardPoseOptions& options, int used_tags, BoardPose* pose, std::string* why) {
  double ssr = 0;
  const Eigen::Matrix<double, 6, 6> information = PoseInformation(corners, used, K, R, t, &ssr);
  const int dof = 2 * static_cast<int>(used.size()) - 6;
  pose->noise_sigma_px = std::max(options.corner_sigma_px,
                                 dof > 0 ? std::sqrt(ssr / dof) : options.corner_sigma_px);
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix<double, 6, 6>> eigen(information);
  const double largest = eigen.eigenvalues().maxCoeff();
  if (eigen.info() != Eigen::Success || !(eigen.eigenvalues().minCoeff() > 1e-12 * largest)) {
    pose->position_std_m = pose->rotation_std_deg = std::numeric_limits<double>::infinity();
    return Fail(why, StrCat("poorly conditioned: the corners do not determine the pose "
                                "(JᵀJ singular, ", used_tags, " tags)"));
  }
  const double variance = pose->noise_sigma_px * pose->noise_sigma_px;
  pose->covariance = variance * eigen.eigenvectors() *
                    eigen.eigenvalues().cwiseInverse().asDiagonal() *
                    eigen.eigenvectors().transpose();
  const auto worst_axis_std = [](const Eigen::Matrix3d& block) {
    return std::sqrt(std::max(0.0, Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(
                                       block, Eigen::EigenvaluesOnly)
                                       .eigenvalues()
                                       .maxCoeff()));
  };
  pose->rotation_std_deg = worst_axis_std(pose->covariance.topLeftCorner<3, 3>()) * 180.0 / M_PI;
  pose->position_std_m = worst_axis_std(pose->covariance.bottomRightCorner<3, 3>());
  if (!(pose->position_std_m <= options.max_position_std_m) ||
      !(pose->rotation_std_deg <= options.max_rotation_std_deg)) {
    return Fail(why, StrCat("poorly conditioned: predicted 1-sigma camera centre ",
                                pose->position_std_m * 100.0, " cm (max_position_std_m ",
                                options.max_position_std_m * 100.0, " cm), rotation ",
                                pose->rotation_std_deg, " deg (max_rotation_std_deg ",
                                options.max_rotation_std_deg, ") from ", used_tags, " tags, ",
                                pose->noise_sigma_px, " px corner noise"));
  }

  return true;
}

}  // namespace

BoardPose EstimateBoardPose(const std::vector<AprilTagDetection>& detections,
                            const BoardLayout& layout, const Eigen::Matrix3d& camera_matrix,
                            const Eigen::VectorXd& distortion, const BoardPoseOptions& options) {
  std::string problem;
  VIPCAP_CHECK(options.Check(&problem), "BoardPoseOptions: ", problem);
  CheckCamera(camera_matrix, distortion);
  const Eigen::Matrix3d& K = camera_matrix;
  BoardPose pose;
  const std::vector<const AprilTagDetection*> tags = CandidateTags(detections, layout, options);
  if (static_cast<int>(tags.size()) < options.min_tags) {
    return Invalid(pose, StrCat(tags.size(), " usable board tags, min_tags is ", options.min_tags));
  }
  std::vector<Corner> corners;
  opengv::bearingVectors_t bearings;
  opengv::points_t points;
  std::vector<int> used;
  Eigen::Quaterniond q;
  Eigen::Vector3d t;
  std::string why;
  const int num_tags = static_cast<int>(tags.size());
  if (!UndistortCorners(tags, layout, K, distortion, options, &corners, &bearings, &points, &why) ||
      !RansacPose(corners, bearings, points, num_tags, K, options, &q, &t, &used, &why) ||
      !RefineConsensus(corners, num_tags, K, options, &used, &q, &t, &why)) {
    return Invalid(pose, why);
  }
  const int used_tags = static_cast<int>(used.size() / 4);
  pose.num_tags = used_tags;
  pose.num_corners = static_cast<int>(used.size());
  for (size_t k = 0; k < used.size(); k += 4) {
    pose.tag_ids.push_back(tags[corners[used[k]].tag]->id);
  }
  if (!ResolvePlanarAmbiguity(corners, used, K, options, used_tags, &pose, &q, &t, &why)) {
    return Invalid(pose, why);
  }
  const Eigen::Matrix3d R = q.toRotationMatrix();
  if (!CheckRefinedPose(corners, used, K, R, t, options, &pose, &why) ||
      !CheckConditioning(corners, used, K, R, t, options, used_tags, &pose, &why)) {
    return Invalid(pose, why);
  }
  pose.cam_from_world.topLeftCorner<3, 3>() = R;
  pose.cam_from_world.topRightCorner<3, 1>() = t;
  pose.valid = true;
  pose.reason.clear();
  return pose;
}

}  // namespace vipcap
