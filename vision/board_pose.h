// Camera pose of one frame from AprilTag detections of a known board.
//
// Frames. The layout gives each tag's four corners in one fixed frame F^W ("world": the board
// frame, or the world when board corners are stored in world coordinates, as vipcap's synthetic
// captures do). The result is cam_from_world: x_in_cam = R · x_in_world + t, camera frame as
// OpenCV's (x right, y down, z forward). Pixels are OpenCV's ((0, 0) = centre of the top-left
// pixel), as AprilTagDetector reports them.
//
// Pipeline (EstimateBoardPose):
//  1. Keep detections of tags in the layout with hamming ≤ max_hamming and decision margin
//     ≥ min_decision_margin; an id detected twice is ambiguous and dropped entirely.
//  2. Undistort the corners (OpenCV's model, coefficients in OpenCV's order) to normalised
//     coordinates; bearing vectors for OpenGV, and the same points re-imaged by the ideal pinhole
//     camera K (the "undistorted image") for the refinement.
//  3. OpenGV absolute pose (P3P Kneip or EPnP) in RANSAC over all corners (fixed seed), with the
//     inlier threshold ransac_threshold_px converted to OpenGV's angular score 1 − cos θ,
//     θ = atan(threshold / f).
//  4. A tag is used only if all four of its corners are RANSAC inliers (a detection is one
//     measurement: one bad corner means a bad quad).
//  5. Ceres refinement of cam_from_world over all corners of the used tags: one
//     BoardCornerReprojectionError per corner, Huber loss (huber_px), quaternion on Eigen's
//     quaternion manifold. The used tags are then re-evaluated against the refined pose (all four
//     corners within ransac_threshold_px) and the pose refined again until the set is stable
//     (≤ 4 rounds): a minimal sample of noisy corners can misjudge a good tag.
//  6. Planar two-fold ambiguity. When the used corners are (nearly) coplanar (smallest over
//     largest singular value of the centred corners ≤ coplanar_tolerance), a small or distant
//     board seen nearly fronto-parallel has two poses that fit the corners almost equally well: the true one and its "mirror", the
//     plane normal reflected about the viewing ray to the corners' centroid (the two solutions
//     of IPPE, Collins & Bartoli 2014). The mirror start is built from the refined pose — rotate
//     the plane about the centroid so that its normal n becomes 2 (n·v) v − n, v the unit ray
//     to the centroid — and refined over the same corners. If it is not the same solution
//     (rotation apart > ambiguity_same_pose_deg) and neither RMS is ambiguity_rms_ratio times
//     the other, the frame is invalid ("ambiguous planar pose: ..."); otherwise the better of
//     the two is kept (RANSAC may have started in the mirror's basin). When the refined mirror
//     falls back onto the pose itself, the cost is flat along the flip: the unrefined mirror
//     start is judged instead (it fits far worse on a well-conditioned board).
//  7. Checks; any failure leaves valid = false with a reason — the pose is never guessed:
//     ≥ min_tags used tags, a usable Ceres solution, every used corner in front of the
//     camera, RMS reprojection ≤ max_rms_px and every corner's error ≤ ransac_threshold_px.
//  8. Conditioning. The first-order covariance of the pose from the corner residuals,
//     Σ = σ² (JᵀJ)⁻¹, J the Jacobian (2N × 6) of the N used corners' residuals (undistorted px)
//     with respect to δ = (ω, δc): cam_from_world rotation R = Exp(ω) R̂ (ω in the camera frame,
//     rad) and camera centre c = ĉ + δc (world, m), x_in_cam = R (X − c). σ (px, per
//     coordinate) = max(corner_sigma_px, √(SSR / (2N − 6))): the assumed corner noise, raised
//     when the residuals show more. Reported as the 1σ along the worst axis (√ of the largest
//     eigenvalue) of the centre block (position_std_m) and of the rotation block
//     (rotation_std_deg). Above max_position_std_m or max_rotation_std_deg the frame is
//     invalid ("poorly conditioned: ..."): a few small or distant tags give a pose that fits
//     its corners but whose centre is centimetres off along the viewing direction, which no
//     residual test can see. Checked against the empirical scatter of a seeded noise sweep
//     (tests: within a factor 1.5). Limits: first order and local (a planar mirror far away
//     is step 6's job); Gaussian, independent corner noise (detector errors on rendered or
//     real images are partly systematic, so the true error can exceed the prediction).
//
// Limits. The residual lives in the undistorted image (ideal pinhole with the same K), so the
// RMS is in undistorted pixels — equal to image pixels for zero distortion and close to them for
// mild distortion. The ambiguity test compares RMS values, so it needs more than the minimum of
// corners to be meaningful: with a single tag (4 corners, 8 coordinates for 6 unknowns) both
// solutions often fit to noise level and the frame is declared ambiguous.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <array>
#include <map>
#include <string>
#include <vector>

#include <ceres/ceres.h>

#include "vision/apriltag_detector.h"

namespace vipcap {

// tag id → its four corners in F^W (m), libapriltag corner order (datasets/formats/board.h).
using BoardLayout = std::map<int, std::array<Eigen::Vector3d, 4>>;

enum class AbsolutePoseMethod {
  kP3PKneip,  // minimal 3-point solver (Kneip et al. 2011), sample of 3 corners
  kEPnP,      // EPnP (Lepetit et al. 2009), sample of 6 corners; needs non-coplanar corners
              // (OpenGV's EPnP fails on a planar board: the frame is then invalid)
};

struct BoardPoseOptions {
  int min_tags = 2;                         // fewer used tags → invalid, ≥ 1
  int max_hamming = 2;                      // detections with more corrected bits ignored, ≥ 0
  double min_decision_margin = 0.0;         // detections below ignored, ≥ 0
  AbsolutePoseMethod method = AbsolutePoseMethod::kP3PKneip;  // RANSAC minimal solver
  double ransac_threshold_px = 3.0;         // inlier reprojection error (px), > 0
  int ransac_max_iterations = 500;          // RANSAC iterations cap, ≥ 1
  double ransac_probability = 0.999;        // RANSAC success probability, in (0, 1)
  double huber_px = 1.0;                    // Huber loss scale in refinement (px), > 0
  double max_rms_px = 2.0;                  // refined RMS reprojection above → invalid (px), > 0
  int max_solver_iterations = 50;           // Ceres iterations, ≥ 1
  double undistort_tolerance = 1e-10;       // undistortion iteration tolerance (normalised), > 0
  // Planar ambiguity (step 6). The RMS of the worse of the two planar solutions must be at
  // least this many times the better one's, else the frame is invalid; ≥ 1 (1 = never
  // invalid: the better one is always taken). Measured (PlanarAmbiguityIsInvalidNeverTheMirror,
  // 8–16 px tags, 0.5 px noise): every wrong pick had a ratio ≤ 1.15; a well-conditioned
  // board gives ratios ≫ 5.
  double ambiguity_rms_ratio = 1.5;
  double ambiguity_same_pose_deg = 0.5;     // solutions closer than this are one (deg), ≥ 0
  double coplanar_tolerance = 0.1;          // σ₃/σ₁ of the centred used corners below this:
                                            // planar enough for step 6 (panels a few degrees
                                            // apart keep the ambiguity), ≥ 0
  // Conditioning (step 8). Defaults from issue 5's AprilTag targets (trajectory ATE ≤ 2 cm,
  // rotation ≤ 0.5°) and a threshold sweep on `vipcap bench vision-accuracy` captures
  // (realistic, 640×480, seed 1; docs/camera-trajectory.md, Accuracy): the σ floor of 0.5 px
  // is conservative (the detector's corner RMS there is ~0.2 px), so 5 cm at 0.5 px is ~2 cm
  // at the observed noise; 5 cm / 0.5° kept 15/20 frames (2 s) and 52/60 (6 s) with
  // unaligned ATE RMSE 1.0 and 0.8 cm, rotation 0.12° and 0.11°; 1 cm / 0.3° kept 0/20.
  // Use infinity to disable either test.
  double corner_sigma_px = 0.5;             // assumed corner noise per coordinate (px): the
                                            // floor of the σ used, > 0
  double max_position_std_m = 0.05;         // predicted 1σ camera centre (worst axis) above →
                                            // invalid (m), > 0
  double max_rotation_std_deg = 0.5;        // predicted 1σ rotation (worst axis) above →
                                            // invalid (deg), > 0
  // On failure returns false and says which field.
  bool Check(std::string* problem = nullptr) const;
};

struct BoardPose {
  bool valid = false;  // false: no pose (cam_from_world is identity), see `reason`
  Eigen::Matrix4d cam_from_world = Eigen::Matrix4d::Identity();  // m
  int num_tags = 0;                   // tags used in the refinement
  int num_corners = 0;                // corners used (4 × num_tags)
  double rms_reprojection_px = 0.0;   // RMS of the refined corner errors (undistorted px)
  std::vector<int> tag_ids;           // ids of the used tags, ascending
  bool planar = false;                // the used corners are coplanar (step 6 ran)
  double mirror_rms_px = -1.0;        // planar: RMS of the refined mirror solution (px),
                                      // −1 when not evaluated or it failed (behind the camera)
  double mirror_angle_deg = -1.0;     // planar: rotation between the two solutions (deg), or −1
  // Conditioning (step 8; −1 / zero when not reached). Evaluated for every pose that passed
  // step 7, so an invalid "poorly conditioned" frame still reports them.
  double noise_sigma_px = -1.0;       // σ used: max(corner_sigma_px, residual estimate) (px)
  double position_std_m = -1.0;       // predicted 1σ of the camera centre, worst axis (m)
  double rotation_std_deg = -1.0;     // predicted 1σ of the rotation, worst axis (deg)
  // Σ = σ² (JᵀJ)⁻¹ of δ = (ω (rad, camera frame, R = Exp(ω) R̂), δc (m, world)), in that order.
  Eigen::Matrix<double, 6, 6> covariance = Eigen::Matrix<double, 6, 6>::Zero();
  std::string reason;                 // why invalid (empty when valid)
};

// The pose of one frame. camera_matrix: K (px), last row (0, 0, 1), skew allowed; distortion:
// 0, 4, 5, 8, 12 or 14 coefficients in OpenCV's order (tilt terms must be zero). Throws Error
// for invalid options, a bad K or distortion count (programmer errors); bad data gives
// valid = false.
BoardPose EstimateBoardPose(const std::vector<AprilTagDetection>& detections,
                            const BoardLayout& layout, const Eigen::Matrix3d& camera_matrix,
                            const Eigen::VectorXd& distortion,
                            const BoardPoseOptions& options = BoardPoseOptions());

// Reprojection of one known board corner into an ideal pinhole camera.
//
//   x_in_cam = R(q) · X + t,   X = corner_in_world (m), q = cam_from_world rotation,
//   u = K · (x/z, y/z, 1)ᵀ (px, K with skew),   residual = u − observed (px), order (u, v).
//
// Parameters: q as Eigen's quaternion coefficients (x, y, z, w) (use
// ceres::EigenQuaternionManifold), t (3, m). A corner at depth z ≤ 1e-9 m (behind the camera)
// gives a zero residual: the functor never throws; callers check depths.
struct BoardCornerReprojectionError {
  BoardCornerReprojectionError(const Eigen::Vector2d& observed_px,
                               const Eigen::Vector3d& corner_in_world,
                               const Eigen::Matrix3d& camera_matrix)
      : observed_px(observed_px), corner_in_world(corner_in_world), camera_matrix(camera_matrix) {}

  template <typename T>
  bool operator()(const T* const cam_from_world_q, const T* const cam_from_world_t,
                  T* residual) const {
    const Eigen::Map<const Eigen::Quaternion<T>> q(cam_from_world_q);
    const Eigen::Map<const Eigen::Matrix<T, 3, 1>> t(cam_from_world_t);
    // Rotate by the unit quaternion (the manifold keeps it unit; normalise for robustness of
    // finite-difference probes off the manifold).
    const Eigen::Matrix<T, 3, 1> x_in_cam =
        q.normalized() * corner_in_world.cast<T>() + t;
    if (!(x_in_cam.z() > T(1e-9))) {
      residual[0] = T(0);
      residual[1] = T(0);
      return true;
    }
    const T xn = x_in_cam.x() / x_in_cam.z();
    const T yn = x_in_cam.y() / x_in_cam.z();
    residual[0] = camera_matrix(0, 0) * xn + camera_matrix(0, 1) * yn + camera_matrix(0, 2) -
                  observed_px.x();
    residual[1] = camera_matrix(1, 1) * yn + camera_matrix(1, 2) - observed_px.y();
    return true;
  }

  static ceres::CostFunction* Create(const Eigen::Vector2d& observed_px,
                                     const Eigen::Vector3d& corner_in_world,
                                     const Eigen::Matrix3d& camera_matrix) {
    return new ceres::AutoDiffCostFunction<BoardCornerReprojectionError, 2, 4, 3>(
        new BoardCornerReprojectionError(observed_px, corner_in_world, camera_matrix));
  }

  const Eigen::Vector2d observed_px;
  const Eigen::Vector3d corner_in_world;
  const Eigen::Matrix3d camera_matrix;
};

}  // namespace vipcap
