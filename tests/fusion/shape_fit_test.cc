// Shape from video with poses held (fusion/shape_fit.h): the affine expansion of the posed joints
// in β by hand and against the body model's own forward kinematics (body/lbs.h, through the
// fusion's autodiff reprojection twin), the cost functor against finite differences, and the
// fit on synthetic bodies of random shape (β ~ N(0, 1)) seen by a camera moving around them:
// it recovers the rest skeleton to a few mm from β = 0, with pixel noise and with outliers.
#include <gtest/gtest.h>

#include <ceres/gradient_checker.h>

#include <cmath>
#include <memory>
#include <random>

#include "body/builtin_model.h"
#include "body/lbs.h"
#include "core/rotation.h"
#include "fusion/shape_fit.h"

namespace vipcap {
namespace {

constexpr double kPi = 3.14159265358979323846;

CameraModel TestCamera(bool distorted) {
  CameraModel c;
  c.camera_matrix << 900.0, 0.0, 640.0,  //
      0.0, 900.0, 360.0,                  //
      0.0, 0.0, 1.0;
  if (distorted) c.distortion << -0.1, 0.02, 0.0005, -0.0005, 0.0;
  c.width = 1280;
  c.height = 720;
  return c;
}

// cam_from_world of a camera at `centre` looking at `target` (OpenCV axes, y down, world y up).
Eigen::Matrix4d LookAt(const Eigen::Vector3d& centre, const Eigen::Vector3d& target) {
  const Eigen::Vector3d z = (target - centre).normalized();
  const Eigen::Vector3d x = z.cross(Eigen::Vector3d::UnitY()).normalized();  // right
  const Eigen::Vector3d y = z.cross(x);                                       // down
  Eigen::Matrix3d world_from_cam;
  world_from_cam << x, y, z;
  Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
  m.topLeftCorner<3, 3>() = world_from_cam.transpose();
  m.topRightCorner<3, 1>() = -world_from_cam.transpose() * centre;
  return m;
}

// Rest joints relative to the pelvis, J_j(β) − J_0(β): the skeleton's shape (the pelvis' own
// rest position trades off against the translation and is not observable).
RowMatrixX3d RootRelativeRestJoints(const BodyModel& model, const std::vector<double>& betas) {
  std::vector<double> rest(3 * model.num_joints());
  RestJoints(model, betas.data(), static_cast<int>(betas.size()), rest.data());
  RowMatrixX3d out(model.num_joints(), 3);
  for (int j = 0; j < model.num_joints(); ++j) {
    for (int c = 0; c < 3; ++c) out(j, c) = rest[3 * j + c] - rest[c];
  }
  return out;
}

double RestJointRmsM(const BodyModel& model, const std::vector<double>& a, const std::vector<double>& b) {
  const RowMatrixX3d d = RootRelativeRestJoints(model, a) - RootRelativeRestJoints(model, b);
  return std::sqrt(d.rowwise().squaredNorm().mean());
}

// A synthetic take: one body of random shape in a few different poses (each held for a few
// frames while the camera moves on a circle around it), its exact 2D joints plus noise, and the
// state a fusion with β = 0 would hold: the true poses, translations that put the β = 0 pelvis
// where the true one is, plus a constant error.
struct SyntheticTake {
  std::vector<double> betas;  // truth
  BodySequence state;         // poses (true) and translations (β = 0 pelvis at the true one)
  ShapeFitCamera camera;
  ShapeFitPerson person;
};

SyntheticTake MakeTake(unsigned seed, double noise_px, int num_outliers = 0) {
  const BodyModel& model = BuiltinBodyModel();
  std::mt19937 rng(seed);
  std::normal_distribution<double> n01(0.0, 1.0);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  SyntheticTake take;
  take.betas.resize(model.num_betas());
  for (double& b : take.betas) b = n01(rng);

  constexpr int kPoses = 5, kFramesPerPose = 8;
  const int M = kPoses;  // one state frame per pose
  const int N = kPoses * kFramesPerPose;
  BodySequence truth(M);
  for (int t = 0; t < M; ++t) {
    // Limbs swing and bend; the root turns about y; the spine and head move a little.
    double* pose = truth.pose_at(t);
    pose[1] = 2.0 * kPi * t / kPoses + 0.3 * u(rng);  // root heading
    for (int j : {kLeftHip, kRightHip}) pose[3 * j] = 0.5 * u(rng);
    for (int j : {kLeftKnee, kRightKnee}) pose[3 * j] = 0.6 * std::abs(u(rng));
    for (int j : {kLeftShoulder, kRightShoulder}) pose[3 * j + 2] = (j == kLeftShoulder ? -1 : 1) * (0.8 + 0.4 * u(rng));
    for (int j : {kLeftElbow, kRightElbow}) pose[3 * j + 1] = 0.8 * u(rng);
    for (int j : {kSpine1, kSpine2, kNeck}) pose[3 * j] = 0.1 * u(rng);
    truth.trans_at(t)[0] = 0.3 * u(rng);
    truth.trans_at(t)[1] = 0.02 * u(rng);
    truth.trans_at(t)[2] = 0.3 * u(rng);
  }
  // The state: β = 0 pelvis at the true pelvis, plus a constant 3 cm error.
  std::vector<double> rest_true(72), rest_zero(72, 0.0);
  RestJoints(model, take.betas.data(), model.num_betas(), rest_true.data());
  const Eigen::Vector3d pelvis_shift = Eigen::Map<const Eigen::Vector3d>(rest_true.data()) -
                                       model.joint_template().row(0).transpose();
  const Eigen::Vector3d error(0.02, -0.01, 0.02);
  take.state = truth;
  for (int t = 0; t < M; ++t) Eigen::Map<Eigen::Vector3d>(take.state.trans_at(t)) += pelvis_shift + error;

  take.camera.camera = TestCamera(true);
  take.person.id = "p";
  take.person.model = &model;
  take.person.state = &take.state;
  take.person.state_frame.resize(N);
  take.person.keypoints.assign(N, JointMatrix24::Zero());
  std::normal_distribution<double> noise(0.0, noise_px);
  std::vector<RigidTransform<double>> world(24);
  int outliers_left = num_outliers;
  for (int f = 0; f < N; ++f) {
    const int t = f / kFramesPerPose;
    const double angle = 2.0 * kPi * f / N;
    const Eigen::Vector3d centre(3.5 * std::sin(angle), 1.4 + 0.2 * std::sin(3.0 * angle), 3.5 * std::cos(angle));
    take.camera.cam_from_traj.push_back(LookAt(centre, Eigen::Vector3d(0.0, 0.0, 0.0)));
    take.camera.valid.push_back(true);
    take.person.state_frame[f] = t;
    WorldFromJoints(model, truth.pose_at(t), rest_true.data(), truth.trans_at(t), world.data());
    const Eigen::Matrix4d& m = take.camera.cam_from_traj.back();
    for (int j = 0; j < 24; ++j) {
      // Joints a body-keypoint detector does not see (spine, collars) get no keypoint.
      if (j == kSpine1 || j == kSpine2 || j == kSpine3 || j == kLeftCollar || j == kRightCollar) continue;
      const Eigen::Vector3d x = m.topLeftCorner<3, 3>() * world[j].translation + m.topRightCorner<3, 1>();
      Eigen::Vector2d px = take.camera.camera.Project(x);
      px += Eigen::Vector2d(noise(rng), noise(rng));
      if (outliers_left > 0 && f % 7 == 3 && j == kLeftWrist) {
        px += Eigen::Vector2d(60.0, -45.0);  // a gross detector error
        --outliers_left;
      }
      take.person.keypoints[f].row(j) << px[0], px[1], 0.9;
    }
  }
  return take;
}

// ---- The affine expansion --------------------------------------------------------------------

TEST(PosedJointsAffineInShape, ByHandAtZeroPoseAndAtARootTurn) {
  const BodyModel& model = BuiltinBodyModel();
  const int B = model.num_betas();
  std::vector<double> pose(72, 0.0);
  const double trans[3] = {0.1, -0.2, 0.3};
  // Zero pose: c_j = J_j(β) + trans, so a_j = template_j + trans and A_j = the joint's shapedirs.
  PosedJointsInShape e = PosedJointsAffineInShape(model, pose.data(), trans, B);
  for (int j = 0; j < 24; ++j) {
    EXPECT_NEAR((e.at_zero[j] - model.joint_template().row(j).transpose() -
                 Eigen::Vector3d(0.1, -0.2, 0.3)).norm(), 0.0, 1e-12);
    EXPECT_NEAR((e.jacobian[j] - model.joint_shapedirs().block(3 * j, 0, 3, B)).norm(), 0.0, 1e-12);
  }
  // The root turned by 90° about y, nothing else: c_j = Ry (J_j − J_0) + J_0 + trans.
  pose[1] = kPi / 2.0;
  e = PosedJointsAffineInShape(model, pose.data(), trans, 3);
  Eigen::Matrix3d ry;
  ry << 0, 0, 1, 0, 1, 0, -1, 0, 0;
  const Eigen::MatrixXd& D = model.joint_shapedirs();
  for (int j = 1; j < 24; ++j) {
    const Eigen::Matrix3Xd expected = ry * (D.block(3 * j, 0, 3, 3) - D.block(0, 0, 3, 3)) + D.block(0, 0, 3, 3);
    EXPECT_NEAR((e.jacobian[j] - expected).norm(), 0.0, 1e-12) << "joint " << j;
  }
}

TEST(ShapeReprojectionCost, EqualsTheBodyModelTwinAtARandomState) {
  // The affine expansion + CamFromWorldAffine against ReprojectionTwin, which evaluates the body
  // with body/lbs.h (RestJoints, WorldFromJoint) and the camera with CamFromWorldPoint.
  const BodyModel& model = BuiltinBodyModel();
  const int B = model.num_betas();
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  std::vector<double> pose(72), betas(B);
  for (double& p : pose) p = 0.6 * u(rng);
  pose[3 * kLeftKnee] = 2.9;  // a joint near π
  for (double& b : betas) b = 1.5 * u(rng);
  const double trans[3] = {0.2, 0.1, -0.3};
  const double offset[3] = {0.03, -0.02, 0.05};
  const double trans_plus_offset[3] = {trans[0] + offset[0], trans[1] + offset[1], trans[2] + offset[2]};
  // cam = (ω, t), sim = (log s, φ, u): a non-trivial similarity.
  const double cam[6] = {0.1, 3.0, -0.05, 0.2, -0.4, 4.0};
  const double sim[7] = {std::log(1.7), 0.05, -0.2, 0.1, 0.3, 0.2, -0.1};
  const CameraModel camera = TestCamera(true);
  Similarity3 traj_from_world;
  traj_from_world.scale = 1.7;
  traj_from_world.rotation = ExpSO3(Eigen::Vector3d(sim[1], sim[2], sim[3]));
  traj_from_world.translation = Eigen::Vector3d(sim[4], sim[5], sim[6]);
  Eigen::Matrix4d cam_from_traj = Eigen::Matrix4d::Identity();
  cam_from_traj.topLeftCorner<3, 3>() = ExpSO3(Eigen::Vector3d(cam[0], cam[1], cam[2]));
  cam_from_traj.topRightCorner<3, 1>() = Eigen::Vector3d(cam[3], cam[4], cam[5]);

  const PosedJointsInShape e = PosedJointsAffineInShape(model, pose.data(), trans, B);
  int compared = 0;
  for (int j = 0; j < 24; ++j) {
    const Eigen::Vector2d observed(600.0 + 3.0 * j, 300.0 - 2.0 * j);
    const double scale = std::sqrt(0.8) / 4.0;
    ShapeReprojectionCost c;
    c.joint_at_zero = e.at_zero[j];
    c.joint_jacobian = e.jacobian[j];
    CamFromWorldAffine(cam_from_traj, traj_from_world, &c.cam_linear, &c.cam_offset);
    c.observed = observed;
    c.scale = scale;
    c.camera = &camera;
    double r_shape[2];
    ASSERT_TRUE(c(betas.data(), offset, r_shape));
    ReprojectionTwin twin{&model, j, B, observed, scale, &camera};
    double r_twin[2];
    twin(pose.data(), trans_plus_offset, betas.data(), cam, sim, r_twin);
    if (r_twin[0] == 0.0 && r_twin[1] == 0.0) continue;  // behind the camera in this state
    EXPECT_NEAR(r_shape[0], r_twin[0], 1e-9) << "joint " << j;
    EXPECT_NEAR(r_shape[1], r_twin[1], 1e-9) << "joint " << j;
    ++compared;
  }
  EXPECT_GE(compared, 20);
}

TEST(ShapeReprojectionCost, HandValueAndJacobianAgainstFiniteDifferences) {
  const CameraModel camera = TestCamera(true);
  // Hand value: A = 0, camera identity: x_in_cam = a + o = (0.2, −0.1, 2) → pinhole (0.1, −0.05),
  // r² = 0.0125, radial = 1 − 0.1·0.0125 + 0.02·0.0125² = 0.998753125,
  // x_d = 0.1 radial + 2·0.0005·(−0.005) + (−0.0005)(0.0125 + 0.02) = 0.0998753125 − 0.000005 − 0.00001625
  // y_d = −0.05 radial + 0.0005 (0.0125 + 0.005) + 2 (−0.0005)(−0.005) = −0.04993765625 + 0.00000875 + 0.000005
  ShapeReprojectionCost c;
  c.joint_at_zero = Eigen::Vector3d(0.15, -0.1, 1.9);
  c.joint_jacobian = Eigen::Matrix3Xd::Zero(3, 2);
  c.cam_linear.setIdentity();
  c.cam_offset.setZero();
  c.observed = Eigen::Vector2d(700.0, 300.0);
  c.scale = 0.5;
  c.camera = &camera;
  const double beta0[2] = {0.7, -0.3};
  const double offset0[3] = {0.05, 0.0, 0.1};
  double r[2];
  c(beta0, offset0, r);
  const double xd = 0.0998753125 - 0.000005 - 0.00001625;
  const double yd = -0.04993765625 + 0.00000875 + 0.000005;
  EXPECT_NEAR(r[0], 0.5 * (900.0 * xd + 640.0 - 700.0), 1e-9);
  EXPECT_NEAR(r[1], 0.5 * (900.0 * yd + 360.0 - 300.0), 1e-9);

  // Jacobian: a random affine map, a rotated and scaled camera, against central differences.
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (int trial = 0; trial < 3; ++trial) {
    const int K = trial == 0 ? 1 : 10;
    ShapeReprojectionCost g;
    g.joint_at_zero = Eigen::Vector3d(0.3 * u(rng), 0.3 * u(rng), 0.3 * u(rng));
    g.joint_jacobian = 0.03 * Eigen::Matrix3Xd::Random(3, K);
    g.cam_linear = 1.3 * ExpSO3(Eigen::Vector3d(0.2 * u(rng), kPi - 0.01, 0.1 * u(rng)));
    g.cam_offset = Eigen::Vector3d(0.1, 0.2, 3.5);
    g.observed = Eigen::Vector2d(640.0 + 50.0 * u(rng), 360.0 + 50.0 * u(rng));
    g.scale = 0.25;
    g.camera = &camera;
    std::unique_ptr<ceres::CostFunction> cost(ShapeReprojectionCost::Create(g));
    std::vector<double> beta(K), offset(3);
    for (double& b : beta) b = u(rng);
    for (double& o : offset) o = 0.05 * u(rng);
    std::vector<const double*> params = {beta.data(), offset.data()};
    ceres::NumericDiffOptions nd;
    const std::vector<const ceres::Manifold*>* no_manifolds = nullptr;
    ceres::GradientChecker checker(cost.get(), no_manifolds, nd);
    ceres::GradientChecker::ProbeResults results;
    EXPECT_TRUE(checker.Probe(params.data(), 1e-6, &results)) << results.error_log;
  }
}

TEST(ShapeReprojectionCost, BehindTheCameraGivesZero) {
  const CameraModel camera = TestCamera(false);
  ShapeReprojectionCost c;
  c.joint_at_zero = Eigen::Vector3d(0.0, 0.0, -1.0);
  c.joint_jacobian = Eigen::Matrix3Xd::Zero(3, 1);
  c.cam_linear.setIdentity();
  c.cam_offset.setZero();
  c.observed = Eigen::Vector2d(1.0, 2.0);
  c.camera = &camera;
  const double beta = 0.0, offset[3] = {0.0, 0.0, 0.0};
  double r[2] = {1.0, 1.0};
  EXPECT_TRUE(c(&beta, offset, r));
  EXPECT_EQ(r[0], 0.0);
  EXPECT_EQ(r[1], 0.0);
}

// ---- The fit ------------------------------------------------------------------------------------

TEST(FitShapes, RecoversTheRestSkeletonOfRandomBodies) {
  const BodyModel& model = BuiltinBodyModel();
  for (unsigned seed : {11u, 12u, 13u}) {
    SyntheticTake take = MakeTake(seed, 1.5);
    const ShapeFitOutput out = FitShapes({take.person}, take.camera, ShapeFitOptions());
    ASSERT_EQ(out.persons.size(), 1u);
    const ShapeFitPersonResult& r = out.persons[0];
    ASSERT_TRUE(r.estimated) << r.reason;
    const double err_fit = RestJointRmsM(model, r.betas, take.betas);
    const double err_zero = RestJointRmsM(model, std::vector<double>(model.num_betas(), 0.0), take.betas);
    SCOPED_TRACE(r.BriefReport());
    EXPECT_LT(err_fit, 0.004) << "seed " << seed << ": " << err_fit << " m vs " << err_zero << " m at 0";
    EXPECT_LT(err_fit, 0.25 * err_zero) << "seed " << seed;
    // The 2D residual drops to the noise (1.5 px per coordinate: RMS of the 2-vector ≈ 2.1 px).
    EXPECT_LT(r.rms_px, 2.6);
    EXPECT_GT(r.rms_px_initial, r.rms_px);
    EXPECT_LT(r.final_cost, r.initial_cost);
    // The offset undoes the pelvis shift the state was given (J_0(β) − J_0(0) + error): the
    // pelvis then lands where it is, to a few mm.
    std::vector<double> rest_fit(72), rest_true(72);
    RestJoints(model, r.betas.data(), model.num_betas(), rest_fit.data());
    RestJoints(model, take.betas.data(), model.num_betas(), rest_true.data());
    const Eigen::Vector3d pelvis_fit = Eigen::Map<const Eigen::Vector3d>(rest_fit.data()) + r.offset +
                                       Eigen::Map<const Eigen::Vector3d>(take.state.trans_at(0));
    const Eigen::Vector3d pelvis_zero_state =
        model.joint_template().row(0).transpose() + Eigen::Map<const Eigen::Vector3d>(take.state.trans_at(0));
    const Eigen::Vector3d pelvis_true = pelvis_zero_state - Eigen::Vector3d(0.02, -0.01, 0.02);
    EXPECT_LT((pelvis_fit - pelvis_true).norm(), 0.01) << "seed " << seed;
  }
}

TEST(FitShapes, RobustToOutlierKeypoints) {
  const BodyModel& model = BuiltinBodyModel();
  SyntheticTake clean = MakeTake(21, 1.0, 0);
  SyntheticTake dirty = MakeTake(21, 1.0, 4);  // same body and noise, 4 wrists off by 75 px
  const ShapeFitOutput a = FitShapes({clean.person}, clean.camera, ShapeFitOptions());
  const ShapeFitOutput b = FitShapes({dirty.person}, dirty.camera, ShapeFitOptions());
  ASSERT_TRUE(a.persons[0].estimated && b.persons[0].estimated);
  const double err_clean = RestJointRmsM(model, a.persons[0].betas, clean.betas);
  const double err_dirty = RestJointRmsM(model, b.persons[0].betas, dirty.betas);
  EXPECT_LT(err_dirty, 0.004);
  EXPECT_LT(err_dirty, err_clean + 0.0015);
  // Without the robust loss the same outliers pull the arms (a real effect to guard against).
  ShapeFitOptions no_huber;
  no_huber.reprojection_huber = 1e6;
  const ShapeFitOutput c = FitShapes({dirty.person}, dirty.camera, no_huber);
  EXPECT_GT(RestJointRmsM(model, c.persons[0].betas, dirty.betas), err_dirty);
}

TEST(FitShapes, SubsetOfBetasAndTooFewTerms) {
  const BodyModel& model = BuiltinBodyModel();
  SyntheticTake take = MakeTake(31, 1.0);
  take.person.initial_betas.assign(model.num_betas(), 0.0);
  take.person.initial_betas[9] = 0.4;  // not estimated below: must come back unchanged
  ShapeFitOptions o;
  o.num_betas = 3;
  const ShapeFitPersonResult r = FitShapes({take.person}, take.camera, o).persons[0];
  ASSERT_TRUE(r.estimated);
  ASSERT_EQ(static_cast<int>(r.betas.size()), model.num_betas());
  for (int b = 3; b < model.num_betas(); ++b) EXPECT_EQ(r.betas[b], take.person.initial_betas[b]);
  EXPECT_NE(r.betas[0], 0.0);
  // The first three betas move joints (height, leg length...): closer to the truth than zero.
  std::vector<double> zero3 = take.person.initial_betas;
  EXPECT_LT(RestJointRmsM(model, r.betas, take.betas), RestJointRmsM(model, zero3, take.betas));

  // No usable keypoint: not estimated, the initial betas back, a reason.
  for (auto& k : take.person.keypoints) k.col(2).setConstant(0.1);  // below min confidence 0.2
  const ShapeFitPersonResult none = FitShapes({take.person}, take.camera, ShapeFitOptions()).persons[0];
  EXPECT_FALSE(none.estimated);
  EXPECT_EQ(none.terms, 0);
  EXPECT_EQ(none.betas, take.person.initial_betas);
  EXPECT_NE(none.reason.find("min_terms"), std::string::npos) << none.reason;
}

TEST(ShapeFitOptions, Check) {
  ShapeFitOptions o;
  std::string why;
  EXPECT_TRUE(o.Check(&why));
  o.beta_prior_sigma = 0.0;
  EXPECT_FALSE(o.Check(&why));
  EXPECT_NE(why.find("beta_prior_sigma"), std::string::npos);
  o = ShapeFitOptions();
  o.num_betas = -2;
  EXPECT_FALSE(o.Check(&why));
}

}  // namespace
}  // namespace vipcap
