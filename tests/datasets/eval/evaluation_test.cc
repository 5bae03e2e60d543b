// Tests for datasets/eval/evaluation.h. Every expected number is derived by hand in the comment next
// to it (tiny inputs; binary-exact offsets where a threshold is tested for inclusiveness).
#include "datasets/eval/evaluation.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <random>

#include "core/error.h"

namespace vipcap {
namespace {

constexpr double kPi = 3.14159265358979323846;

Eigen::Matrix3d Rot(double deg, const Eigen::Vector3d& axis) {
  return Eigen::AngleAxisd(deg * kPi / 180.0, axis.normalized()).toRotationMatrix();
}

// A fixed, non-coplanar 24-joint "skeleton" (m); the values only need to be generic.
RowMatrixX3d Skeleton24() {
  RowMatrixX3d s(24, 3);
  for (int j = 0; j < 24; ++j) {
    s.row(j) << 0.07 * j - 0.8, 0.3 * std::sin(1.3 * j), 0.2 * std::cos(0.7 * j + 0.4);
  }
  return s;
}

// A sequence of n copies of `joints`, optionally with orientations (identity).
PoseSequence Constant(const RowMatrixX3d& joints, int n, bool orientations = false) {
  PoseSequence s;
  s.joints.assign(n, joints);
  if (orientations) {
    s.orientations.assign(n, std::vector<Eigen::Matrix3d>(joints.rows(),
                                                          Eigen::Matrix3d::Identity()));
  }
  return s;
}

// ---- AlignSimilarity ------------------------------------------------------------------------

TEST(AlignSimilarity, RecoversAScaledRotatedTranslatedCopy) {
  const RowMatrixX3d source = Skeleton24();
  Similarity3 truth;
  truth.scale = 2.5;
  truth.rotation = Rot(90.0, Eigen::Vector3d::UnitZ()) * Rot(20.0, Eigen::Vector3d(1, 1, 0));
  truth.translation = Eigen::Vector3d(0.3, -1.0, 2.0);
  const Similarity3 s = AlignSimilarity(source, ApplySimilarity(truth, source));
  EXPECT_NEAR(s.scale, 2.5, 1e-12);
  EXPECT_LT((s.rotation - truth.rotation).norm(), 1e-12);
  EXPECT_LT((s.translation - truth.translation).norm(), 1e-12);
  // Without scale the rotation is the same (the scale does not change the SVD's vectors).
  const Similarity3 rigid = AlignSimilarity(source, ApplySimilarity(truth, source), false);
  EXPECT_EQ(rigid.scale, 1.0);
  EXPECT_LT((rigid.rotation - truth.rotation).norm(), 1e-12);
}

TEST(AlignSimilarity, AgreesWithEigenUmeyamaOnNoisyData) {
  std::mt19937 rng(7);
  std::normal_distribution<double> noise(0.0, 0.05);
  const RowMatrixX3d source = Skeleton24();
  RowMatrixX3d target = (0.9 * source * Rot(-35.0, Eigen::Vector3d(0.2, 1, -0.4)).transpose());
  for (int i = 0; i < target.rows(); ++i) {
    target.row(i) += Eigen::RowVector3d(noise(rng), noise(rng), noise(rng));
  }
  const Similarity3 s = AlignSimilarity(source, target);
  const Eigen::Matrix4d u = Eigen::umeyama(source.transpose(), target.transpose(), true);
  EXPECT_LT((s.scale * s.rotation - u.topLeftCorner<3, 3>()).norm(), 1e-10);
  EXPECT_LT((s.translation - u.topRightCorner<3, 1>()).norm(), 1e-10);
}

// Mirror image: source = the six points (+-1,0,0), (0,+-2,0), (0,0,+-3); target flips x.
// K = sum source target^T = diag(-2, 8, 18). Best PROPER rotation: R = I (tr(RK) = 24; the
// half-turns give 12 and -8); scale = tr(RK) / sum|source|^2 = 24 / 28 = 6/7; t = 0.
// Residuals: x points |(6/7) + 1| = 13/7, y points |12/7 - 2| = 2/7, z points |18/7 - 3| = 3/7,
// mean = (2 * 13 + 2 * 2 + 2 * 3) / 7 / 6 = 6/7 m.
RowMatrixX3d SixPoints(double x_sign) {
  RowMatrixX3d p(6, 3);
  p << x_sign, 0, 0, -x_sign, 0, 0, 0, 2, 0, 0, -2, 0, 0, 0, 3, 0, 0, -3;
  return p;
}

TEST(AlignSimilarity, DoesNotFitAReflection) {
  const Similarity3 s = AlignSimilarity(SixPoints(1.0), SixPoints(-1.0));
  EXPECT_NEAR(s.rotation.determinant(), 1.0, 1e-12);
  EXPECT_LT((s.rotation - Eigen::Matrix3d::Identity()).norm(), 1e-12);
  EXPECT_NEAR(s.scale, 6.0 / 7.0, 1e-12);
  EXPECT_LT(s.translation.norm(), 1e-12);
  // The same through PA-MPJPE (translation-invariant, so root alignment does not matter).
  EXPECT_NEAR(PaMpjpe(Constant(SixPoints(1.0), 1), Constant(SixPoints(-1.0), 1)),
              6.0 / 7.0 * 1000.0, 1e-9);
}

// 3DPW's compute_similarity_transform: an all-zero (root-aligned) prediction is sent to the
// reference centroid. Reference (0,0,0), (0.3,0,0), (0,0.3,0): centroid (0.1, 0.1, 0); distances
// sqrt(0.02), sqrt(0.05), sqrt(0.05).
TEST(AlignSimilarity, DegeneratePredictionGoesToTheReferenceCentroid) {
  RowMatrixX3d ref(3, 3);
  ref << 0, 0, 0, 0.3, 0, 0, 0, 0.3, 0;
  const RowMatrixX3d pred = RowMatrixX3d::Constant(3, 3, 0.7);  // all joints at one point
  const Similarity3 s = AlignSimilarity(pred, ref);
  EXPECT_EQ(s.scale, 0.0);
  EXPECT_TRUE(s.rotation.isIdentity());
  const double expected = (std::sqrt(0.02) + 2.0 * std::sqrt(0.05)) / 3.0 * 1000.0;
  EXPECT_NEAR(PaMpjpe(Constant(pred, 1), Constant(ref, 1)), expected, 1e-9);
}

// ---- 3DPW position metrics -----------------------------------------------------------------

// 2 frames, 3 joints (root 0). Frame 0: joint 1 off by (0.03, 0.04, 0) = 50 mm, joint 2 off by
// 0.12 m in z = 120 mm -> mean 170/3. Frame 1: the whole prediction translated by (1, 2, 3)
// (removed by root alignment) and joint 2 off by 0.03 m -> errors 0, 0, 30 -> mean 10.
// MPJPE = (170/3 + 10) / 2 = 100/3 mm.
TEST(Mpjpe, RootAlignedMeanOfKnownOffsets) {
  RowMatrixX3d ref(3, 3);
  ref << 0, 1, 0, 0.2, 0.8, 0.1, -0.2, 0.5, 0.3;
  PoseSequence r = Constant(ref, 2);
  PoseSequence p = r;
  p.joints[0].row(1) += Eigen::RowVector3d(0.03, 0.04, 0.0);
  p.joints[0].row(2) += Eigen::RowVector3d(0.0, 0.0, 0.12);
  p.joints[1].rowwise() += Eigen::RowVector3d(1.0, 2.0, 3.0);
  p.joints[1].row(2) += Eigen::RowVector3d(0.0, 0.03, 0.0);
  EXPECT_NEAR(Mpjpe(p, r), 100.0 / 3.0, 1e-9);
  EvaluationOptions o;
  o.pck_joints = {1, 2};  // a 3-joint skeleton: the default 3DPW joint lists do not fit
  const PoseMetrics m = EvaluatePoses(p, r, o);
  ASSERT_EQ(m.frame_mpjpe_mm.size(), 2u);
  EXPECT_NEAR(m.frame_mpjpe_mm[0], 170.0 / 3.0, 1e-9);
  EXPECT_NEAR(m.frame_mpjpe_mm[1], 10.0, 1e-9);
  // Per joint over the 2 frames: joint 1 (50 + 0)/2, joint 2 (120 + 30)/2.
  EXPECT_NEAR(m.joint_mpjpe_mm[0], 0.0, 1e-9);
  EXPECT_NEAR(m.joint_mpjpe_mm[1], 25.0, 1e-9);
  EXPECT_NEAR(m.joint_mpjpe_mm[2], 75.0, 1e-9);
  // SIP's joint position error (root-aligned) is the same number in cm.
  EXPECT_NEAR(m.position_error_cm, 10.0 / 3.0, 1e-9);
}

// prediction = 0.5 ref + t: root-aligned prediction is 0.5 (r_j - r_0), so joint j's error is
// 0.5 |r_j - r_0|; PA-MPJPE is 0 (a similarity fits exactly). With a rotation as well, PA-MPJPE
// stays 0 while MPJPE grows.
TEST(PaMpjpe, ZeroForASimilarityCopyWhileMpjpeIsNot) {
  const RowMatrixX3d ref = Skeleton24();
  Similarity3 half;
  half.scale = 0.5;
  half.translation = Eigen::Vector3d(0.4, 0.0, -2.0);
  const PoseSequence r = Constant(ref, 1);
  const PoseSequence p = Constant(ApplySimilarity(half, ref), 1);
  double expected = 0.0;
  for (int j = 0; j < 24; ++j) expected += 0.5 * (ref.row(j) - ref.row(0)).norm();
  expected = expected / 24.0 * 1000.0;
  EXPECT_NEAR(Mpjpe(p, r), expected, 1e-9);
  EXPECT_NEAR(PaMpjpe(p, r), 0.0, 1e-9);

  Similarity3 full = half;
  full.rotation = Rot(30.0, Eigen::Vector3d::UnitY());
  const PoseSequence q = Constant(ApplySimilarity(full, ref), 1);
  EXPECT_NEAR(PaMpjpe(q, r), 0.0, 1e-9);
  EXPECT_GT(Mpjpe(q, r), expected);
}

// 24 joints, 2 frames, default 12 PCK joints {1,2,4,5,7,8,16,...,21}. Errors along x with
// binary-exact sizes (reference at the origin, so |p - r| is exact). Frame 0: joints 1,2,4,5 at
// 31.25 mm (<= 50, correct), 7,8,16,17 at 62.5 mm (wrong), 18..21 exact; the non-PCK joints
// 3, 6, 9 are 1 m off and must not count. Frame 1: all exact. PCK = (8/12 + 12/12)/2 = 5/6.
// With threshold 62.5 mm (inclusive) frame 0 is 12/12: 100 %.
TEST(Pck, CountsTheProtocolJointsWithAnInclusiveThreshold) {
  const PoseSequence r = Constant(RowMatrixX3d::Zero(24, 3), 2);
  PoseSequence p = r;
  for (int j : {1, 2, 4, 5}) p.joints[0](j, 0) = 0.03125;
  for (int j : {7, 8, 16, 17}) p.joints[0](j, 0) = 0.0625;
  for (int j : {3, 6, 9}) p.joints[0](j, 1) = 1.0;
  EXPECT_NEAR(Pck(p, r), 100.0 * 5.0 / 6.0, 1e-9);
  EXPECT_NEAR(Pck(p, r, 62.5), 100.0, 1e-9);
  EXPECT_NEAR(Pck(p, r, 62.4999), 100.0 * 5.0 / 6.0, 1e-9);
}

// AUC over t = 0..199 mm on x = t/199 (numpy arange(0, 200) and its max).
//  {0, 300}: PCK(t) = 1/2 for every t -> AUC = 1/2.
//  {10.5}:   PCK = 0 for t <= 10, 1 for t >= 11: the [10, 11] step contributes 1/2 interval,
//            [11, 199] 188 intervals, each 1/199 wide: (188 + 0.5) / 199.
//  {10}:     inclusive, PCK(10) = 1: the step moves one interval left, [9, 10] is the half
//            one and [10, 199] gives 189 full ones -> 189.5 / 199.
TEST(Auc, TrapezoidOverTheReferenceThresholds) {
  EXPECT_NEAR(AucFromErrors({0.0, 300.0}), 0.5, 1e-12);
  EXPECT_NEAR(AucFromErrors({10.5}), 188.5 / 199.0, 1e-12);
  EXPECT_NEAR(AucFromErrors({10.0}), 189.5 / 199.0, 1e-12);
  EXPECT_NEAR(AucFromErrors({0.0}), 1.0, 1e-12);
  EXPECT_TRUE(std::isnan(AucFromErrors({})));
  EXPECT_NEAR(PckFromErrors({1.0, 50.0, 50.5, 80.0}, 50.0), 0.5, 1e-15);
  // Through a sequence: a perfect prediction has AUC 1 (PCK(0) = 1, errors 0 <= 0).
  const PoseSequence r = Constant(Skeleton24(), 3);
  EXPECT_NEAR(PckAuc(r, r), 1.0, 1e-12);
}

// ---- 3DPW orientation metrics --------------------------------------------------------------

// Reference orientations identity. Frame 0: part 0 (root) off by 90 deg, part 16 by 30 deg, and
// joint 3 (not one of the 9 parts) by 170 deg, which must not count: (90 + 30) / 9. Frame 1:
// part 1 off by 180 deg: 180 / 9. Pooled over 18 (frame, part) pairs: 300 / 18 deg.
TEST(Mpjae, GeodesicAnglesOfTheNineParts) {
  const PoseSequence r = Constant(Skeleton24(), 2, true);
  PoseSequence p = r;
  p.orientations[0][0] = Rot(90.0, Eigen::Vector3d::UnitX());
  p.orientations[0][16] = Rot(30.0, Eigen::Vector3d(1, 2, 3));
  p.orientations[0][3] = Rot(170.0, Eigen::Vector3d::UnitZ());
  p.orientations[1][1] = Rot(180.0, Eigen::Vector3d::UnitY());
  EXPECT_NEAR(Mpjae(p, r), 300.0 / 18.0, 1e-9);
  const PoseMetrics m = EvaluatePoses(p, r);
  ASSERT_EQ(m.part_mpjae_deg.size(), 9u);
  EXPECT_NEAR(m.part_mpjae_deg[0], 45.0, 1e-9);  // root: (90 + 0) / 2
  EXPECT_NEAR(m.part_mpjae_deg[1], 90.0, 1e-9);  // left hip: (0 + 180) / 2
  EXPECT_NEAR(m.part_mpjae_deg[5], 15.0, 1e-9);  // left shoulder (joint 16): (30 + 0) / 2
  ASSERT_EQ(m.frame_mpjae_deg.size(), 2u);
  EXPECT_NEAR(m.frame_mpjae_deg[0], 120.0 / 9.0, 1e-9);
  // The joints are identical, so the Procrustes rotation is I and PA-MPJAE = MPJAE.
  EXPECT_NEAR(m.pa_mpjae_deg, m.mpjae_deg, 1e-9);
}

// The whole prediction (joints and orientations) is the reference turned by Q, 40 deg about an
// oblique axis: angle(Q R, R) = angle(Q) = 40 deg for every part, so MPJAE = 40. The per-frame
// Procrustes finds R_pa = Q^T, so PA-MPJAE = angle(Q^T Q R, R) = 0 and PA-MPJPE = 0.
TEST(PaMpjae, AppliesTheProcrustesRotationToTheOrientations) {
  const Eigen::Matrix3d q = Rot(40.0, Eigen::Vector3d(1, -1, 2));
  PoseSequence r = Constant(Skeleton24(), 2, true);
  for (int j = 0; j < 24; ++j) {
    r.orientations[0][j] = Rot(7.0 * j, Eigen::Vector3d(0.3, 1, j));
    r.orientations[1][j] = Rot(-5.0 * j, Eigen::Vector3d(1, j, 0.5));
  }
  PoseSequence p = r;
  for (int f = 0; f < 2; ++f) {
    p.joints[f] = r.joints[f] * q.transpose();
    for (auto& o : p.orientations[f]) o = q * o;
  }
  const PoseMetrics m = EvaluatePoses(p, r);
  EXPECT_NEAR(m.mpjae_deg, 40.0, 1e-9);
  EXPECT_NEAR(m.pa_mpjae_deg, 0.0, 1e-6);
  EXPECT_NEAR(m.pa_mpjpe_mm, 0.0, 1e-9);
  EXPECT_GT(m.mpjpe_mm, 1.0);
  // SIP's segment error over all 24 joints: also 40; over the 4 SIP joints: 40.
  EXPECT_NEAR(m.angular_error_deg, 40.0, 1e-9);
  EXPECT_NEAR(m.sip_joint_angular_error_deg, 40.0, 1e-9);
}

TEST(GeodesicAngle, AccurateNearZeroAndPi) {
  const Eigen::Vector3d axis(0.2, -0.5, 1.0);
  EXPECT_NEAR(GeodesicAngle(Rot(1e-6 * 180.0 / kPi, axis), Eigen::Matrix3d::Identity()), 1e-6,
              1e-15);
  EXPECT_NEAR(GeodesicAngle(Rot(180.0, axis), Eigen::Matrix3d::Identity()), kPi, 1e-9);
  EXPECT_NEAR(GeodesicAngle(Rot(179.9, axis) * Rot(10, axis), Rot(10, axis)),
              179.9 * kPi / 180.0, 1e-9);
  // Slightly non-orthonormal input is projected first (as cv2.Rodrigues does).
  EXPECT_NEAR(GeodesicAngle(1.001 * Rot(30.0, axis), Eigen::Matrix3d::Identity()),
              30.0 * kPi / 180.0, 1e-9);
}

// ---- Masking -------------------------------------------------------------------------------

// 4 frames, 3 joints. Frame 0: joint 1 off by 10 mm -> frame MPJPE 10/3. Frame 1: 1 m off but
// masked in the reference (campose invalid), and frame 1's prediction is NaN, which must not
// matter there. Frame 2: NaN in the prediction (unmasked) -> excluded, counted. Frame 3:
// joint 2 off by 20 mm -> 20/3. MPJPE = (10/3 + 20/3) / 2 = 5 mm over 2 used frames.
TEST(Masking, MaskedAndNonFiniteFramesAreExcludedAndCounted) {
  RowMatrixX3d ref(3, 3);
  ref << 0, 0, 0, 0.1, 0.2, 0.3, -0.3, 0.1, 0.0;
  PoseSequence r = Constant(ref, 5);
  PoseSequence p = r;
  r.valid = {true, false, true, true, true};
  p.joints[0](1, 0) += 0.01;
  p.joints[1].array() += 1.0;
  p.joints[1](0, 0) = std::nan("");
  p.joints[2](2, 1) = std::nan("");
  p.joints[3](2, 2) += 0.02;
  r.joints[4](0, 0) = std::numeric_limits<double>::infinity();  // reference degraded
  FrameCounts c;
  const std::vector<int> used = UsedFrames(p, r, &c);
  EXPECT_EQ(used, (std::vector<int>{0, 3}));
  EXPECT_EQ(c.total, 5);
  EXPECT_EQ(c.masked, 1);
  EXPECT_EQ(c.nonfinite_prediction, 1);
  EXPECT_EQ(c.nonfinite_reference, 1);
  EXPECT_EQ(c.used, 2);
  EvaluationOptions o;
  o.pck_joints = {1, 2};
  const PoseMetrics m = EvaluatePoses(p, r, o);
  EXPECT_NEAR(m.mpjpe_mm, 5.0, 1e-9);
  EXPECT_EQ(m.frame_index, (std::vector<int>{0, 3}));
  EXPECT_TRUE(std::isfinite(m.pa_mpjpe_mm));
  // A NaN orientation also excludes its frame.
  PoseSequence po = Constant(ref, 2, true), ro = Constant(ref, 2, true);
  po.orientations[1][2](0, 0) = std::nan("");
  FrameCounts co;
  EXPECT_EQ(UsedFrames(po, ro, &co).size(), 1u);
  EXPECT_EQ(co.nonfinite_prediction, 1);
}

TEST(Masking, NoUsedFrameGivesNaNNotACrash) {
  PoseSequence r = Constant(Skeleton24(), 2, true);
  r.valid = {false, false};
  const PoseMetrics m = EvaluatePoses(r, r);
  EXPECT_EQ(m.frames.used, 0);
  EXPECT_TRUE(std::isnan(m.mpjpe_mm));
  EXPECT_TRUE(std::isnan(m.pa_mpjae_deg));
  EXPECT_TRUE(std::isnan(m.auc));
  EXPECT_TRUE(std::isnan(m.jitter_m_s3));
}

// 3DPW check_valid_inds: valid iff campose_valid and the 2D pose row is not all zeros.
TEST(Masking, Pw3dValidFramesCombinesCamposeAndDetections) {
  Eigen::MatrixXd poses2d = Eigen::MatrixXd::Zero(4, 54);
  poses2d(0, 5) = 120.0;  // detected
  poses2d(1, 0) = 3.0;    // detected, but campose invalid
  // row 2: no detection (zeros)
  poses2d(3, 53) = 0.4;   // only a confidence is nonzero: not all zeros -> detected
  const std::vector<bool> valid = Pw3dValidFrames({true, false, true, true}, poses2d);
  EXPECT_EQ(valid, (std::vector<bool>{true, false, false, true}));
}

// ---- SIP metrics ---------------------------------------------------------------------------

// 2 frames x 2 segments, reference identity, errors 10, 20 / 30, 40 deg -> mean 25; segment 1
// only: (20 + 40) / 2 = 30. A third frame with a NaN is skipped and counted; a masked frame
// with 90 deg errors is ignored.
TEST(SegmentAngularError, MeanGeodesicDegrees) {
  const Eigen::Vector3d a(0.3, 0.4, -1.0);
  const Eigen::Matrix3d i = Eigen::Matrix3d::Identity();
  RotationSequence pred = {{Rot(10, a), Rot(20, a)},
                           {Rot(30, a), Rot(40, a)},
                           {Rot(5, a), Eigen::Matrix3d::Constant(std::nan(""))},
                           {Rot(90, a), Rot(90, a)}};
  RotationSequence ref(4, {i, i});
  int skipped = -1;
  EXPECT_NEAR(SegmentAngularError(pred, ref, {true, true, true, false}, {}, &skipped), 25.0,
              1e-9);
  EXPECT_EQ(skipped, 1);
  EXPECT_NEAR(SegmentAngularError(pred, ref, {true, true, false, false}, {1}), 30.0, 1e-9);
}

// Validation sites off by (0.03, 0.04, 0) = 5 cm; then the whole prediction also shifted by
// (1, 2, 3): 5 cm again only with the origins subtracted.
TEST(SitePositionError, CentimetresWithAndWithoutOrigin) {
  RowMatrixX3d ref(2, 3);
  ref << 0.1, 1.2, 0.0, -0.1, 1.2, 0.05;
  const RowMatrixX3d pred = ref.rowwise() + Eigen::RowVector3d(0.03, 0.04, 0.0);
  EXPECT_NEAR(SitePositionError({pred, pred}, {ref, ref}), 5.0, 1e-9);
  const RowMatrixX3d shifted = pred.rowwise() + Eigen::RowVector3d(1.0, 2.0, 3.0);
  const std::vector<Eigen::Vector3d> po(1, Eigen::Vector3d(1.0, 2.0, 3.0)),
      ro(1, Eigen::Vector3d::Zero());
  EXPECT_NEAR(SitePositionError({shifted}, {ref}, {}, po, ro), 5.0, 1e-9);
  const double global = (Eigen::Vector3d(1.03, 2.04, 3.0)).norm() * 100.0;
  EXPECT_NEAR(SitePositionError({shifted}, {ref}), global, 1e-9);
}

// Validation sensors through EvaluatePoses: the prediction is the reference moved by (1, 0, 0)
// (joints and sites) and its site orientations turned by 12 deg. Root-aligned site error 0,
// global 100 cm; site angular error 12 deg.
TEST(EvaluatePoses, ValidationSensorSites) {
  PoseSequence r = Constant(Skeleton24(), 2, true);
  RowMatrixX3d sites(4, 3);
  sites << 0.1, 1, 0, -0.1, 1, 0, 0.1, 0.5, 0.1, -0.1, 0.5, 0.1;
  r.site_positions.assign(2, sites);
  r.site_orientations.assign(2, std::vector<Eigen::Matrix3d>(4, Rot(33, Eigen::Vector3d(1, 1, 1))));
  PoseSequence p = r;
  for (int f = 0; f < 2; ++f) {
    p.joints[f].col(0).array() += 1.0;
    p.site_positions[f].col(0).array() += 1.0;
    for (auto& o : p.site_orientations[f]) o = Rot(12, Eigen::Vector3d(0, 1, 0)) * o;
  }
  EvaluationOptions o;
  PoseMetrics m = EvaluatePoses(p, r, o);
  EXPECT_NEAR(m.validation_position_error_cm, 0.0, 1e-9);
  EXPECT_NEAR(m.validation_angular_error_deg, 12.0, 1e-9);
  EXPECT_EQ(m.site_frames, 2);
  o.sip_root_aligned = false;
  m = EvaluatePoses(p, r, o);
  EXPECT_NEAR(m.validation_position_error_cm, 100.0, 1e-9);
  EXPECT_NEAR(m.position_error_cm, 100.0, 1e-9);  // every joint 1 m off, unaligned
}

// ---- Jitter --------------------------------------------------------------------------------

// p(t) = a t^3 + b t^2 + c t + d, t = f / fps: the third difference of a cubic with step h is
// exactly 6 a h^3, times fps^3 = 6 a. |6 a| = 6 sqrt(1 + 4 + 0.25). 10 frames -> 7 windows;
// masking frame 5 leaves windows starting at 0, 1 and 6: 3.
TEST(Jitter, KnownCubicTrajectory) {
  const double fps = 30.0;
  const Eigen::RowVector3d a(1.0, -2.0, 0.5), b(0.3, 0.0, -1.0), c(2.0, 1.0, 0.0), d(0, 1, 2);
  PointSequence pts;
  for (int f = 0; f < 10; ++f) {
    const double t = f / fps;
    RowMatrixX3d p(2, 3);
    p.row(0) = a * t * t * t + b * t * t + c * t + d;
    p.row(1) = 2.0 * a * t * t * t + c;  // second point: |6 * 2a|
    pts.push_back(p);
  }
  const double six_a = 6.0 * a.norm();
  int windows = 0;
  EXPECT_NEAR(Jitter(pts, fps, {}, &windows), (six_a + 2.0 * six_a) / 2.0, 1e-6 * six_a);
  EXPECT_EQ(windows, 7);
  std::vector<bool> mask(10, true);
  mask[5] = false;
  EXPECT_NEAR(Jitter(pts, fps, mask, &windows), 1.5 * six_a, 1e-6 * six_a);
  EXPECT_EQ(windows, 3);
  // A NaN frame acts like a masked one.
  pts[5](0, 0) = std::nan("");
  EXPECT_NEAR(Jitter(pts, fps, {}, &windows), 1.5 * six_a, 1e-6 * six_a);
  EXPECT_EQ(windows, 3);
}

TEST(Jitter, ThroughEvaluatePosesUsesPredictionAndReference) {
  const double fps = 60.0;
  PoseSequence r = Constant(Skeleton24(), 6);
  PoseSequence p = r;
  const Eigen::RowVector3d a(0.0, 0.0, 3.0);  // prediction: every joint moves by a t^3
  for (int f = 0; f < 6; ++f) {
    const double t = f / fps;
    p.joints[f].rowwise() += a * t * t * t;
  }
  EvaluationOptions o;
  o.fps = fps;
  const PoseMetrics m = EvaluatePoses(p, r, o);
  EXPECT_NEAR(m.jitter_m_s3, 18.0, 1e-6);  // 6 * 3
  EXPECT_NEAR(m.reference_jitter_m_s3, 0.0, 1e-9);
  EXPECT_EQ(m.jitter_windows, 3);
  // The motion is a rigid translation: relative to the root joint nothing moves.
  o.jitter_root_relative = true;
  EXPECT_NEAR(EvaluatePoses(p, r, o).jitter_m_s3, 0.0, 1e-6);
}

// ---- Camera trajectory ---------------------------------------------------------------------

// Reference: six cameras at (+-L, 0, 0), (0, +-L, 0), (0, 0, +-L), L = 2 (centroid 0), each
// with its own orientation. Prediction = the reference seen through an unknown Sim(3)^-1.
std::vector<Eigen::Isometry3d> ReferenceCameras() {
  std::vector<Eigen::Isometry3d> cams;
  const RowMatrixX3d centres = 2.0 * SixPoints(1.0).array().sign().matrix();
  for (int i = 0; i < 6; ++i) {
    Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
    t.linear() = Rot(15.0 * i, Eigen::Vector3d(1, i, 2));
    t.translation() = centres.row(i).transpose();
    cams.push_back(t);
  }
  return cams;
}

TEST(CameraTrajectoryError, SimilarityCopyAlignsToZeroAndRecoversTheSim3) {
  CameraTrajectory ref, pred;
  ref.world_from_camera = ReferenceCameras();
  Similarity3 s;  // reference_from_prediction
  s.scale = 1.7;
  s.rotation = Rot(-50.0, Eigen::Vector3d(2, 1, 0));
  s.translation = Eigen::Vector3d(5.0, -1.0, 0.5);
  for (const Eigen::Isometry3d& r : ref.world_from_camera) {
    Eigen::Isometry3d p = Eigen::Isometry3d::Identity();
    p.linear() = s.rotation.transpose() * r.linear();
    p.translation() = s.rotation.transpose() * (r.translation() - s.translation) / s.scale;
    pred.world_from_camera.push_back(p);
  }
  const CameraTrajectoryMetrics m = CameraTrajectoryError(pred, ref);
  ASSERT_TRUE(m.ok);
  EXPECT_FALSE(m.degenerate_centres);
  EXPECT_NEAR(m.ate_rmse_m, 0.0, 1e-12);
  EXPECT_NEAR(m.rotation_error_mean_deg, 0.0, 1e-6);
  EXPECT_NEAR(m.reference_from_prediction.scale, 1.7, 1e-12);
  EXPECT_LT((m.reference_from_prediction.rotation - s.rotation).norm(), 1e-12);
  EXPECT_LT((m.reference_from_prediction.translation - s.translation).norm(), 1e-12);
  EXPECT_EQ(m.frames.used, 6);
}

// Known noise. (a) Predicted centres = 1.1 x the reference's (radial, centroid 0): SE(3)
// alignment finds R = I (K = 1.1 sum x x^T is symmetric positive) and t = 0, so every centre is
// 0.1 L = 0.2 m off: ATE RMSE = 0.2; Sim(3) absorbs it (scale 1/1.1, ATE 0).
// (b) Each predicted orientation turned by 3 deg about its own z: the centres fix the alignment,
// so every rotation error is exactly 3 deg.
TEST(CameraTrajectoryError, NoiseOfKnownSize) {
  CameraTrajectory ref, pred;
  ref.world_from_camera = ReferenceCameras();
  pred = ref;
  for (auto& p : pred.world_from_camera) {
    p.translation() *= 1.1;
    p.linear() = p.linear() * Rot(3.0, Eigen::Vector3d::UnitZ());
  }
  const CameraTrajectoryMetrics rigid = CameraTrajectoryError(pred, ref, false);
  EXPECT_NEAR(rigid.ate_rmse_m, 0.2, 1e-12);
  EXPECT_NEAR(rigid.ate_mean_m, 0.2, 1e-12);
  EXPECT_NEAR(rigid.reference_from_prediction.scale, 1.0, 0.0);
  EXPECT_NEAR(rigid.rotation_error_mean_deg, 3.0, 1e-9);
  EXPECT_NEAR(rigid.rotation_error_rmse_deg, 3.0, 1e-9);
  const CameraTrajectoryMetrics sim = CameraTrajectoryError(pred, ref, true);
  EXPECT_NEAR(sim.ate_rmse_m, 0.0, 1e-12);
  EXPECT_NEAR(sim.reference_from_prediction.scale, 1.0 / 1.1, 1e-12);
  EXPECT_NEAR(sim.rotation_error_mean_deg, 3.0, 1e-9);
}

// A static camera (all centres equal) and a camera on a straight line: Umeyama's rotation is
// undetermined, so it comes from the orientations. Prediction = reference in a world turned by
// Q^T and shifted: after alignment both errors are 0.
TEST(CameraTrajectoryError, DegenerateCentresUseTheOrientations) {
  const Eigen::Matrix3d q = Rot(70.0, Eigen::Vector3d(0, 0, 1));
  for (double speed : {0.0, 0.5}) {
    CameraTrajectory ref, pred;
    for (int i = 0; i < 5; ++i) {
      Eigen::Isometry3d r = Eigen::Isometry3d::Identity();
      r.linear() = Rot(10.0 * i, Eigen::Vector3d(0, 1, 0.2));
      r.translation() = Eigen::Vector3d(1.0 + speed * i, 2.0, 0.0);
      ref.world_from_camera.push_back(r);
      Eigen::Isometry3d p = Eigen::Isometry3d::Identity();
      p.linear() = q.transpose() * r.linear();
      p.translation() = q.transpose() * r.translation() + Eigen::Vector3d(0.0, 0.0, 4.0);
      pred.world_from_camera.push_back(p);
    }
    const CameraTrajectoryMetrics m = CameraTrajectoryError(pred, ref);
    ASSERT_TRUE(m.ok) << speed;
    EXPECT_TRUE(m.degenerate_centres) << speed;
    EXPECT_NEAR(m.ate_rmse_m, 0.0, 1e-9) << speed;
    EXPECT_NEAR(m.rotation_error_mean_deg, 0.0, 1e-6) << speed;
    EXPECT_LT((m.reference_from_prediction.rotation - q).norm(), 1e-9) << speed;
    EXPECT_NEAR(m.reference_from_prediction.scale, 1.0, 1e-9) << speed;
  }
}

// A nearly straight path (1.2 m long, ±3 cm sideways) with 4 mm of centre noise and exact
// orientations: Umeyama would turn the prediction about the path by the noise's whim; the
// orientations give the rotation instead, so the rotation error stays 0.
TEST(CameraTrajectoryError, NearlyCollinearCentresUseTheOrientations) {
  const Eigen::Matrix3d q = Rot(40.0, Eigen::Vector3d(0, 0, 1));
  CameraTrajectory ref, pred;
  for (int i = 0; i < 40; ++i) {
    Eigen::Isometry3d r = Eigen::Isometry3d::Identity();
    r.linear() = Rot(2.0 * i, Eigen::Vector3d(0, 1, 0.2));
    r.translation() = Eigen::Vector3d(0.03 * i, 0.03 * std::sin(0.3 * i), 1.5);
    ref.world_from_camera.push_back(r);
    Eigen::Isometry3d p = Eigen::Isometry3d::Identity();
    p.linear() = q.transpose() * r.linear();
    const Eigen::Vector3d noise(0.0, 0.004 * std::cos(1.7 * i), 0.004 * std::sin(2.3 * i));
    p.translation() = q.transpose() * (r.translation() + noise);
    pred.world_from_camera.push_back(p);
  }
  const CameraTrajectoryMetrics m = CameraTrajectoryError(pred, ref, false);
  ASSERT_TRUE(m.ok);
  EXPECT_TRUE(m.degenerate_centres);
  EXPECT_NEAR(m.rotation_error_mean_deg, 0.0, 1e-6);
  EXPECT_LT((m.reference_from_prediction.rotation - q).norm(), 1e-9);
  EXPECT_LT(m.ate_rmse_m, 0.006);  // the noise (≈ 4 mm RMS)
}

TEST(CameraTrajectoryError, MaskedAndNonFinitePosesAreCounted) {
  CameraTrajectory ref, pred;
  ref.world_from_camera = ReferenceCameras();
  pred = ref;
  pred.valid = {true, true, true, true, true, false};
  pred.world_from_camera[5].translation().setConstant(std::nan(""));  // masked anyway
  pred.world_from_camera[4].translation()(0) = std::nan("");
  const CameraTrajectoryMetrics m = CameraTrajectoryError(pred, ref);
  EXPECT_EQ(m.frames.masked, 1);
  EXPECT_EQ(m.frames.nonfinite_prediction, 1);
  EXPECT_EQ(m.frames.used, 4);
  EXPECT_NEAR(m.ate_rmse_m, 0.0, 1e-12);
  EXPECT_EQ(m.frame_index, (std::vector<int>{0, 1, 2, 3}));
  pred.valid.assign(6, false);
  EXPECT_FALSE(CameraTrajectoryError(pred, ref).ok);
}

// ---- Frames, pooling, report ---------------------------------------------------------------

// Joint (1, 0, 0) under Rz(90) + (0, 0, 1) -> (0, 1, 1); orientation I -> Rz(90).
TEST(TransformPoseSequence, MovesPointsAndRotations) {
  RowMatrixX3d j(1, 3);
  j << 1, 0, 0;
  PoseSequence s = Constant(j, 1, true);
  s.site_positions.assign(1, j);
  Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
  t.linear() = Rot(90.0, Eigen::Vector3d::UnitZ());
  t.translation() = Eigen::Vector3d(0, 0, 1);
  const PoseSequence out = TransformPoseSequence(s, {t});
  EXPECT_LT((out.joints[0].row(0) - Eigen::RowVector3d(0, 1, 1)).norm(), 1e-15);
  EXPECT_LT((out.site_positions[0].row(0) - Eigen::RowVector3d(0, 1, 1)).norm(), 1e-15);
  EXPECT_LT((out.orientations[0][0] - t.linear()).norm(), 1e-15);
}

// Person A: 1 used frame with MPJPE 10 mm; person B: 3 frames with 30 mm each. 3DPW pools
// frames: (10 + 3 * 30) / 4 = 25 mm (not the per-sequence average 20).
TEST(EvaluateSequences, PoolsFramesLikeThe3dpwCode) {
  RowMatrixX3d ref(3, 3);
  ref << 0, 0, 0, 0.1, 0.2, 0.3, -0.3, 0.1, 0.0;
  PersonSequence a{"a", Constant(ref, 1), Constant(ref, 1)};
  a.prediction.joints[0](1, 0) += 0.03;  // 30 mm on one of 3 joints -> 10
  PersonSequence b{"b", Constant(ref, 3), Constant(ref, 3)};
  for (auto& j : b.prediction.joints) j.row(2) += Eigen::RowVector3d(0, 0.09, 0);  // -> 30
  EvaluationOptions o;
  o.pck_joints = {1, 2};
  const EvaluationReport report = EvaluateSequences({a, b}, {}, o);
  ASSERT_EQ(report.sequences.size(), 2u);
  EXPECT_NEAR(report.sequences[0].second.mpjpe_mm, 10.0, 1e-9);
  EXPECT_NEAR(report.sequences[1].second.mpjpe_mm, 30.0, 1e-9);
  EXPECT_NEAR(report.pooled.mpjpe_mm, 25.0, 1e-9);
  EXPECT_EQ(report.pooled.frames.used, 4);
  // PCK@50 on joints {1, 2}: every error (30, 0, 0, 90 x3 on joint 2) -> joint 2 in B fails:
  // 8 errors, 3 > 50 mm: 5/8.
  EXPECT_NEAR(report.pooled.pck_percent, 62.5, 1e-9);
}

TEST(EvaluationReport, JsonAndTableContainEveryMetric) {
  PersonSequence person{"seq/0", Constant(Skeleton24(), 8, true), Constant(Skeleton24(), 8, true)};
  RowMatrixX3d sites = Skeleton24().topRows(4);
  for (PoseSequence* s : {&person.prediction, &person.reference}) {
    s->site_positions.assign(8, sites);
    s->site_orientations.assign(8, std::vector<Eigen::Matrix3d>(4, Eigen::Matrix3d::Identity()));
  }
  person.prediction.joints[2](5, 1) += 0.02;
  person.prediction.joints[6](0, 0) = std::nan("");  // one non-finite frame -> warning
  CameraSequence camera{"seq", {}, {}};
  camera.reference.world_from_camera = ReferenceCameras();
  camera.prediction.world_from_camera = ReferenceCameras();
  const EvaluationReport report = EvaluateSequences({person}, {camera});
  const nlohmann::json j = report.ToJson();
  const nlohmann::json& pooled = j.at("pooled");
  for (const char* key : {"mpjpe_mm", "pa_mpjpe_mm", "pck_percent", "auc", "mpjae_deg",
                          "pa_mpjae_deg", "joint_mpjpe_mm", "part_mpjae_deg"}) {
    EXPECT_TRUE(pooled.at("pw3d").contains(key)) << key;
  }
  EXPECT_NEAR(pooled.at("pw3d").at("mpjpe_mm").get<double>(), report.pooled.mpjpe_mm, 1e-12);
  for (const char* key : {"angular_error_deg", "sip_joint_angular_error_deg", "position_error_cm",
                          "validation_angular_error_deg", "validation_position_error_cm"}) {
    EXPECT_TRUE(pooled.at("sip").at(key).is_number()) << key;
  }
  for (const char* key : {"jitter_m_s3", "reference_jitter_m_s3", "jitter_windows"}) {
    EXPECT_TRUE(pooled.at("temporal").at(key).is_number()) << key;
  }
  EXPECT_EQ(pooled.at("frames").at("nonfinite_prediction").get<int>(), 1);
  EXPECT_EQ(pooled.at("frames").at("used").get<int>(), 7);
  EXPECT_EQ(j.at("sequences").at(0).at("per_frame").at("frame_index").size(), 7u);
  EXPECT_TRUE(j.at("camera").at("pooled").at("ate_rmse_m").is_number());
  EXPECT_TRUE(j.at("camera").at("pooled").at("rotation_error_mean_deg").is_number());
  EXPECT_TRUE(j.at("camera").at("sequences").at(0).contains("reference_from_prediction"));
  EXPECT_FALSE(report.ToJson(false).at("sequences").at(0).contains("per_frame"));

  const std::string table = report.FormatTable();
  for (const char* text :
       {"MPJPE", "PA-MPJPE", "PCK@50 mm (12 joints)", "AUC (PCK over 0..199 mm)", "MPJAE (9 parts)",
        "PA-MPJAE", "segment angular error", "SIP-joint angular error", "joint position error",
        "validation-sensor angular error", "validation-sensor position error",
        "jitter, prediction", "jitter, reference", "ATE RMSE", "rotation error (mean)",
        "WARNING: 1 unmasked frame(s) have NaN/inf in the prediction", "seq/0", "m/s^3"}) {
    EXPECT_NE(table.find(text), std::string::npos) << text << "\n" << table;
  }
}

TEST(EvaluationReport, UnavailableMetricsAreNullInJsonAndNaInTheTable) {
  PersonSequence person{"p", Constant(Skeleton24(), 2), Constant(Skeleton24(), 2)};  // no rots
  const EvaluationReport report = EvaluateSequences({person}, {});
  const nlohmann::json j = report.ToJson();
  EXPECT_TRUE(j.at("pooled").at("pw3d").at("mpjae_deg").is_null());
  EXPECT_TRUE(j.at("pooled").at("sip").at("validation_position_error_cm").is_null());
  EXPECT_TRUE(j.at("pooled").at("pw3d").at("mpjpe_mm").is_number());
  EXPECT_NE(report.FormatTable().find("n/a"), std::string::npos);
}

TEST(EvaluationOptions, CheckAndShapeErrors) {
  EvaluationOptions o;
  EXPECT_TRUE(o.Check());
  o.fps = 0.0;
  EXPECT_FALSE(o.Check());
  const PoseSequence a = Constant(Skeleton24(), 2);
  const PoseSequence b = Constant(Skeleton24(), 3);
  EXPECT_THROW(EvaluatePoses(a, b), Error);
  PoseSequence c = a;
  c.orientations.resize(1);  // wrong frame count
  EXPECT_THROW(EvaluatePoses(c, a), Error);
  EXPECT_THROW(EvaluatePoses(a, a, o), Error);  // invalid options
}

}  // namespace
}  // namespace vipcap
