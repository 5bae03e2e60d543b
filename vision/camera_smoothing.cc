#include "vision/camera_smoothing.h"

#include <cmath>

#include <Eigen/Geometry>
#include <ceres/ceres.h>

#include "core/error.h"
#include "core/rotation.h"

namespace vipcap {

namespace {

constexpr double kDeg = 3.14159265358979323846 / 180.0;

// x / σ for a valid frame's perturbation x (3): the rotation ω (σ_r) or the centre offset u (σ_c).
struct PerturbationPriorTerm {
  double inv_sigma;
  template <typename T>
  bool operator()(const T* omega, T* residual) const {
    for (int i = 0; i < 3; ++i) residual[i] = inv_sigma * omega[i];
    return true;
  }
};

// (c_{f−1} − 2 c_f + c_{f+1}) rate² / σ_a, c = ĉ + u (parameters: u_{f−1}, u_f, u_{f+1}).
struct CentreAccelerationTerm {
  Eigen::Vector3d measured_second_difference;  // ĉ_{f−1} − 2 ĉ_f + ĉ_{f+1}
  double scale;                                // rate² / σ_a
  template <typename T>
  bool operator()(const T* a, const T* b, const T* c, T* residual) const {
    for (int i = 0; i < 3; ++i) {
      residual[i] = scale * (measured_second_difference[i] + a[i] - 2.0 * b[i] + c[i]);
    }
    return true;
  }
};

// (Log(R_fᵀ R_{f+1}) − Log(R_{f−1}ᵀ R_f)) rate² / σ_α, R = R̂ Exp(ω) (parameters: ω_{f−1..f+1}).
struct AngularAccelerationTerm {
  Eigen::Matrix3d ra, rb, rc;  // R̂_{f−1}, R̂_f, R̂_{f+1} (world_from_camera)
  double scale;                // rate² / σ_α
  template <typename T>
  bool operator()(const T* a, const T* b, const T* c, T* residual) const {
    const Mat3<T> wa = ra.cast<T>() * ExpSO3(Eigen::Map<const Vec3<T>>(a));
    const Mat3<T> wb = rb.cast<T>() * ExpSO3(Eigen::Map<const Vec3<T>>(b));
    const Mat3<T> wc = rc.cast<T>() * ExpSO3(Eigen::Map<const Vec3<T>>(c));
    const Mat3<T> step0 = wa.transpose() * wb, step1 = wb.transpose() * wc;
    const Vec3<T> w0 = LogSO3(step0), w1 = LogSO3(step1);
    for (int i = 0; i < 3; ++i) residual[i] = scale * (w1[i] - w0[i]);
    return true;
  }
};

}  // namespace

std::vector<Eigen::Matrix4d> FillInvalidCameraPoses(const std::vector<Eigen::Matrix4d>& cam_from_world,
                                                    const std::vector<bool>& valid) {
  const int n = static_cast<int>(cam_from_world.size());
  std::vector<Eigen::Matrix4d> out = cam_from_world;
  std::vector<int> good;
  for (int f = 0; f < n; ++f) {
    if (f < static_cast<int>(valid.size()) && valid[f]) good.push_back(f);
  }
  if (good.empty()) {
    out.assign(n, Eigen::Matrix4d::Identity());
    return out;
  }
  size_t next = 0;
  for (int f = 0; f < n; ++f) {
    while (next < good.size() && good[next] < f) ++next;
    if (next < good.size() && good[next] == f) continue;
    const int a = next > 0 ? good[next - 1] : good[next];
    const int b = next < good.size() ? good[next] : good[next - 1];
    const double w = (a == b) ? 0.0 : static_cast<double>(f - a) / (b - a);
    const Eigen::Quaterniond qa(Eigen::Matrix3d(cam_from_world[a].topLeftCorner<3, 3>()));
    const Eigen::Quaterniond qb(Eigen::Matrix3d(cam_from_world[b].topLeftCorner<3, 3>()));
    const Eigen::Matrix3d r = qa.slerp(w, qb).normalized().toRotationMatrix();  // cam_from_world
    out[f] = CamFromWorldPose(r.transpose(),
                          (1.0 - w) * CameraCentre(cam_from_world[a]) + w * CameraCentre(cam_from_world[b]));
  }
  return out;
}

bool CameraSmoothingOptions::Check(std::string* problem) const {
  auto fail = [&](const std::string& what) {
    if (problem) *problem = what;
    return false;
  };
  if (!(position_sigma_m > 0.0)) return fail("position_sigma_m must be > 0");
  if (!(rotation_sigma_deg > 0.0)) return fail("rotation_sigma_deg must be > 0");
  if (!(acceleration_sigma_mps2 > 0.0)) return fail("acceleration_sigma_mps2 must be > 0");
  if (!(angular_acceleration_sigma_degps2 > 0.0)) {
    return fail("angular_acceleration_sigma_degps2 must be > 0");
  }
  if (max_iterations < 1) return fail("max_iterations must be >= 1");
  return true;
}

std::string CameraSmoothingSummary::BriefReport() const {
  return StrCat("smoothed ", valid, "/", frames, " poses: changed by ", 100.0 * position_change_rms_m,
                " cm / ", rotation_change_rms_deg, " deg RMS");
}

std::vector<Eigen::Matrix4d> SmoothCameraTrajectory(const std::vector<Eigen::Matrix4d>& cam_from_world,
                                                    const std::vector<bool>& valid, double rate_hz,
                                                    const CameraSmoothingOptions& options,
                                                    CameraSmoothingSummary* summary) {
  std::string why;
  VIPCAP_CHECK(options.Check(&why), "CameraSmoothingOptions: ", why);
  VIPCAP_CHECK(valid.size() == cam_from_world.size(), "SmoothCameraTrajectory: ",
               cam_from_world.size(), " poses but ", valid.size(), " valid flags");
  VIPCAP_CHECK(rate_hz > 0.0, "SmoothCameraTrajectory: rate ", rate_hz, " Hz");
  const int n = static_cast<int>(cam_from_world.size());
  int num_valid = 0;
  for (bool v : valid) num_valid += v ? 1 : 0;
  if (summary) {
    *summary = CameraSmoothingSummary();
    summary->frames = n;
    summary->valid = num_valid;
  }
  if (n < 3 || num_valid < 2) return cam_from_world;

  const std::vector<Eigen::Matrix4d> start = FillInvalidCameraPoses(cam_from_world, valid);
  std::vector<Eigen::Matrix3d> rotation(n);  // R̂_f = world_from_camera
  std::vector<Eigen::Vector3d> centre(n);
  for (int f = 0; f < n; ++f) {
    rotation[f] = start[f].topLeftCorner<3, 3>().transpose();
    centre[f] = CameraCentre(start[f]);
  }
  std::vector<Eigen::Vector3d> omega(n, Eigen::Vector3d::Zero()), offset(n, Eigen::Vector3d::Zero());
  ceres::Problem problem;
  const double rate2 = rate_hz * rate_hz;
  for (int f = 0; f < n; ++f) {
    if (!valid[f]) continue;
    problem.AddResidualBlock(new ceres::AutoDiffCostFunction<PerturbationPriorTerm, 3, 3>(
                                 new PerturbationPriorTerm{1.0 / (options.rotation_sigma_deg * kDeg)}),
                             nullptr, omega[f].data());
    problem.AddResidualBlock(new ceres::AutoDiffCostFunction<PerturbationPriorTerm, 3, 3>(
                                 new PerturbationPriorTerm{1.0 / options.position_sigma_m}),
                             nullptr, offset[f].data());
  }
  for (int f = 1; f + 1 < n; ++f) {
    problem.AddResidualBlock(
        new ceres::AutoDiffCostFunction<CentreAccelerationTerm, 3, 3, 3, 3>(new CentreAccelerationTerm{
            centre[f - 1] - 2.0 * centre[f] + centre[f + 1], rate2 / options.acceleration_sigma_mps2}),
        nullptr, offset[f - 1].data(), offset[f].data(), offset[f + 1].data());
    problem.AddResidualBlock(
        new ceres::AutoDiffCostFunction<AngularAccelerationTerm, 3, 3, 3, 3>(new AngularAccelerationTerm{
            rotation[f - 1], rotation[f], rotation[f + 1],
            rate2 / (options.angular_acceleration_sigma_degps2 * kDeg)}),
        nullptr, omega[f - 1].data(), omega[f].data(), omega[f + 1].data());
  }
  ceres::Solver::Options solver;
  solver.linear_solver_type = ceres::SPARSE_NORMAL_CHOLESKY;
  solver.max_num_iterations = options.max_iterations;
  solver.logging_type = ceres::SILENT;
  solver.num_threads = 1;  // deterministic
  ceres::Solver::Summary s;
  ceres::Solve(solver, &problem, &s);
  if (s.termination_type == ceres::FAILURE) {
    throw Error(StrCat("camera smoothing: Ceres failed: ", s.message));
  }

  std::vector<Eigen::Matrix4d> out(n);
  double pos2 = 0.0, rot2 = 0.0;
  for (int f = 0; f < n; ++f) {
    const Eigen::Matrix3d r = rotation[f] * ExpSO3(omega[f]);
    out[f] = CamFromWorldPose(r, centre[f] + offset[f]);
    if (valid[f]) {
      pos2 += offset[f].squaredNorm();
      rot2 += std::pow(omega[f].norm() / kDeg, 2);
    }
  }
  if (summary) {
    summary->position_change_rms_m = std::sqrt(pos2 / num_valid);
    summary->rotation_change_rms_deg = std::sqrt(rot2 / num_valid);
  }
  return out;
}

}  // namespace vipcap
