// Tests for vision/association.h: hand-computed costs, projection, the assignment against brute
// force, and a synthetic capture (2 wearers, 2 bystanders, noise, missed frames, a crossing, an
// occlusion) run end to end through BuildTracklets and AssociateTracklets.
#include "vision/association.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <limits>
#include <random>

#include "core/error.h"

namespace vipcap {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr double kPi = 3.14159265358979323846;

using Joints3 = Eigen::Matrix<double, kSmplNumJoints, 3>;

WearerFrame2D OneLimb(int limb, const Eigen::Vector2d& direction) {
  WearerFrame2D w;
  w.limb_direction.fill(Eigen::Vector2d::Zero());
  w.limb_direction[limb] = direction.normalized();
  w.limb_visible[limb] = true;
  return w;
}

TEST(AssociationTest, DetectionWearerCostByHand) {
  DetectionKeypoints d = DetectionKeypoints::Zero(kSmplNumJoints, 3);
  // Left upper arm (limb 0, 16 -> 18) pointing +x; torso (limb 8, 0 -> 12) pointing -y (up).
  d.row(kLeftShoulder) << 100, 100, 1.0;
  d.row(kLeftElbow) << 150, 100, 0.5;
  d.row(kPelvis) << 100, 300, 1.0;
  d.row(kNeck) << 100, 200, 1.0;
  // Predicted upper arm pointing +y: 90° → 0.5.
  EXPECT_NEAR(DetectionWearerCost(d, OneLimb(0, {0, 1})), 0.5, 1e-12);
  // Same direction → 0; opposite → 1; 45° → 0.25.
  EXPECT_NEAR(DetectionWearerCost(d, OneLimb(0, {1, 0})), 0.0, 1e-12);
  EXPECT_NEAR(DetectionWearerCost(d, OneLimb(0, {-1, 0})), 1.0, 1e-12);
  EXPECT_NEAR(DetectionWearerCost(d, OneLimb(0, {1, 1})), 0.25, 1e-12);
  // Two limbs, confidence-weighted: arm weight min(1, 0.5) = 0.5 at 0.5, torso weight 1 at 0.
  WearerFrame2D two = OneLimb(0, {0, 1});
  two.limb_direction[8] = {0, -1};
  two.limb_visible[8] = true;
  EXPECT_NEAR(DetectionWearerCost(d, two), (0.5 * 0.5 + 1.0 * 0.0) / 1.5, 1e-12);
  // A limb the detection lacks gives no evidence (NaN); a wearer out of view costs the maximum.
  EXPECT_TRUE(std::isnan(DetectionWearerCost(d, OneLimb(3, {1, 0}))));
  EXPECT_EQ(DetectionWearerCost(d, WearerFrame2D()), AssociationOptions().out_of_view_cost);
  // Position prior: all predicted joints 50 px off, scale 100 → 0.5; weight 1 averages it in.
  WearerFrame2D pos = OneLimb(0, {1, 0});
  pos.has_position = true;
  pos.joint_px.col(0) = d.col(0) + Eigen::VectorXd::Constant(kSmplNumJoints, 50.0);
  pos.joint_px.col(1) = d.col(1);
  pos.joint_visible.fill(true);
  AssociationOptions with_pos;
  with_pos.position_weight = 1.0;
  EXPECT_NEAR(DetectionWearerCost(d, pos, with_pos), (0.0 + 0.5) / 2.0, 1e-12);
}

TEST(AssociationTest, ProjectWearerFrameByHand) {
  Joints3 joints = Joints3::Zero();
  for (int j = 0; j < kSmplNumJoints; ++j) joints.row(j) << 0.0, 0.0, 5.0;
  joints.row(kLeftShoulder) << 0.0, 0.0, 5.0;
  joints.row(kLeftElbow) << 0.3, 0.4, 5.0;  // image direction (0.6, 0.8)
  joints.row(kRightShoulder) << 0.0, 0.0, 5.0;
  joints.row(kRightElbow) << 0.0, 0.0, -1.0;  // behind the camera
  Eigen::Matrix3d k;
  k << 1000, 0, 640, 0, 1000, 360, 0, 0, 1;
  // World shifted by (1, 0, 0) in the camera: a translation never changes directions at equal
  // depth.
  Eigen::Matrix4d cam_from_world = Eigen::Matrix4d::Identity();
  cam_from_world(0, 3) = 1.0;
  ProjectionOptions options;
  options.with_position = true;
  const WearerFrame2D w = ProjectWearerFrame(joints, k, cam_from_world, options);
  ASSERT_TRUE(w.limb_visible[0]);
  EXPECT_NEAR(w.limb_direction[0].x(), 0.6, 1e-12);
  EXPECT_NEAR(w.limb_direction[0].y(), 0.8, 1e-12);
  EXPECT_FALSE(w.limb_visible[2]);  // elbow behind the camera
  EXPECT_FALSE(w.joint_visible[kRightElbow]);
  EXPECT_NEAR(w.joint_px(kLeftElbow, 0), 640 + 1000 * 1.3 / 5.0, 1e-9);
  EXPECT_FALSE(w.limb_visible[4]);  // zero-length limb: no direction
  EXPECT_TRUE(w.InView());
  // A camera rotated by 90° about its optical axis rotates the image direction by 90°.
  Eigen::Matrix4d rolled = Eigen::Matrix4d::Identity();
  rolled.topLeftCorner<3, 3>() = Eigen::AngleAxisd(kPi / 2, Eigen::Vector3d::UnitZ()).matrix();
  const WearerFrame2D r = ProjectWearerFrame(joints, k, rolled);
  EXPECT_NEAR(r.limb_direction[0].x(), -0.8, 1e-12);
  EXPECT_NEAR(r.limb_direction[0].y(), 0.6, 1e-12);
  // Image bounds: everything projects to the right of a 100-px-wide image.
  options.image_width = 100;
  options.image_height = 100;
  EXPECT_FALSE(ProjectWearerFrame(joints, k, cam_from_world, options).InView());
}

// Brute force over all feasible assignments of tracklets to wearers (or none): the best
// objective(owner), eligibility from cost.
template <typename Objective>
double BestOver(const std::vector<Tracklet>& tracklets, const Eigen::MatrixXd& cost,
                const AssociationOptions& options, const Objective& objective,
                std::vector<int>* owner, int t) {
  if (t == static_cast<int>(tracklets.size())) return objective(*owner);
  double best = -kInf;
  for (int w = -1; w < cost.cols(); ++w) {
    if (w >= 0) {
      if (!(cost(t, w) < options.max_cost)) continue;
      bool clash = false;
      for (int o = 0; o < t; ++o) {
        clash = clash ||
                ((*owner)[o] == w && !(tracklets[o].last_frame() < tracklets[t].first_frame() ||
                                       tracklets[t].last_frame() < tracklets[o].first_frame()));
      }
      if (clash) continue;
    }
    (*owner)[t] = w;
    best = std::max(best, BestOver(tracklets, cost, options, objective, owner, t + 1));
  }
  (*owner)[t] = -1;
  return best;
}

double BestObjective(const std::vector<Tracklet>& tracklets, const Eigen::MatrixXd& cost,
                     const AssociationOptions& options, std::vector<int>* owner, int t) {
  const auto objective = [&](const std::vector<int>& o) {
    return AssignmentObjective(tracklets, cost, o, options);
  };
  return BestOver(tracklets, cost, options, objective, owner, t);
}

void ExpectFeasible(const std::vector<Tracklet>& tracklets, const Eigen::MatrixXd& cost,
                    const std::vector<int>& owner, const AssociationOptions& options) {
  for (int a = 0; a < static_cast<int>(tracklets.size()); ++a) {
    if (owner[a] < 0) continue;
    EXPECT_LT(cost(a, owner[a]), options.max_cost);
    for (int b = a + 1; b < static_cast<int>(tracklets.size()); ++b) {
      if (owner[b] != owner[a]) continue;
      EXPECT_TRUE(tracklets[a].last_frame() < tracklets[b].first_frame() ||
                  tracklets[b].last_frame() < tracklets[a].first_frame());
    }
  }
}

TEST(AssociationTest, AssignmentAgainstBruteForce) {
  std::mt19937 rng(99);
  std::uniform_int_distribution<int> start(0, 30), length(1, 12);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  AssociationOptions options;
  options.relative_max_cost = 0.0;  // the fixed-threshold problem the brute force solves
  int optimal = 0, trials = 0;
  for (int trial = 0; trial < 300; ++trial) {
    const int num_wearers = 1 + trial % 3;
    const int num_tracklets = 1 + trial % 8;
    std::vector<Tracklet> tracklets(num_tracklets);
    for (Tracklet& tr : tracklets) {
      const int s = start(rng), n = length(rng);
      for (int f = s; f < s + n; ++f) {
        tr.frames.push_back(f);
        tr.detections.push_back(0);
      }
    }
    Eigen::MatrixXd cost(num_tracklets, num_wearers);
    for (int t = 0; t < num_tracklets; ++t) {
      for (int w = 0; w < num_wearers; ++w) cost(t, w) = unit(rng) < 0.1 ? kInf : 0.4 * unit(rng);
    }
    AssociationSummary summary;
    const std::vector<int> owner = AssignTracklets(tracklets, cost, options, &summary);
    ExpectFeasible(tracklets, cost, owner, options);
    std::vector<int> scratch(num_tracklets, -1);
    const double best = BestObjective(tracklets, cost, options, &scratch, 0);
    const double got = AssignmentObjective(tracklets, cost, owner, options);
    EXPECT_NEAR(got, summary.objective, 1e-9);
    EXPECT_GE(got, summary.greedy_objective - 1e-9);  // the exchange never loses
    EXPECT_LE(got, best + 1e-9);
    if (num_wearers == 1) {
      EXPECT_NEAR(got, best, 1e-9) << "one wearer: the DP is exact";
    }
    ++trials;
    optimal += got >= best - 1e-9;
  }
  // Not guaranteed for ≥ 2 wearers (NP-hard in general), but on these small instances the
  // local optimum is almost always the global one.
  EXPECT_GE(optimal, 0.98 * trials) << optimal << " of " << trials << " optimal";
}

// ---- Synthetic capture ------------------------------------------------------------------------

// A 3D stick person in world coordinates (camera-like axes: x right, y down, z forward):
// per-frame pelvis position and unit bone directions that random-walk around nominal ones.
struct Person3D {
  std::vector<Joints3> joints;  // per frame
};

Eigen::Vector3d RandomUnit(std::mt19937* rng) {
  std::normal_distribution<double> n(0.0, 1.0);
  return Eigen::Vector3d(n(*rng), n(*rng), n(*rng)).normalized();
}

Person3D MakePerson(std::mt19937* rng, int num_frames, const Eigen::Vector3d& start,
                    const Eigen::Vector3d& end) {
  // Bones: 0..3 arms (LU, LL, RU, RL), 4..7 legs (LU, LL, RU, RL), 8 torso up, 9 lateral.
  const Eigen::Vector3d down(0, 1, 0), up(0, -1, 0), lateral(1, 0, 0);
  std::array<Eigen::Vector3d, 10> nominal = {down, down, down, down, down,
                                             down, down, down, up,   lateral};
  std::array<Eigen::Vector3d, 10> dir;
  for (int b = 0; b < 10; ++b) dir[b] = (nominal[b] + 0.8 * RandomUnit(rng)).normalized();
  std::normal_distribution<double> step(0.0, 0.07);
  Person3D p;
  for (int f = 0; f < num_frames; ++f) {
    for (int b = 0; b < 10; ++b) {
      const Eigen::Vector3d kick(step(*rng), step(*rng), step(*rng));
      dir[b] = (dir[b] + kick + 0.01 * (nominal[b] - dir[b])).normalized();
    }
    Eigen::Vector3d side = dir[9] - dir[9].dot(dir[8]) * dir[8];
    side.normalize();
    const double s = num_frames > 1 ? static_cast<double>(f) / (num_frames - 1) : 0.0;
    const Eigen::Vector3d pelvis = (1 - s) * start + s * end;
    Joints3 j;
    auto set = [&j](int joint, const Eigen::Vector3d& x) { j.row(joint) = x.transpose(); };
    set(kPelvis, pelvis);
    set(kLeftHip, pelvis - 0.12 * side);
    set(kRightHip, pelvis + 0.12 * side);
    set(kLeftKnee, j.row(kLeftHip).transpose() + 0.42 * dir[4]);
    set(kLeftAnkle, j.row(kLeftKnee).transpose() + 0.42 * dir[5]);
    set(kRightKnee, j.row(kRightHip).transpose() + 0.42 * dir[6]);
    set(kRightAnkle, j.row(kRightKnee).transpose() + 0.42 * dir[7]);
    const Eigen::Vector3d neck = pelvis + 0.55 * dir[8];
    set(kSpine1, pelvis + 0.15 * dir[8]);
    set(kSpine2, pelvis + 0.3 * dir[8]);
    set(kSpine3, pelvis + 0.42 * dir[8]);
    set(kNeck, neck);
    set(kHead, neck + 0.2 * dir[8]);
    set(kLeftCollar, neck - 0.08 * side);
    set(kRightCollar, neck + 0.08 * side);
    set(kLeftShoulder, neck - 0.19 * side);
    set(kRightShoulder, neck + 0.19 * side);
    set(kLeftElbow, j.row(kLeftShoulder).transpose() + 0.28 * dir[0]);
    set(kLeftWrist, j.row(kLeftElbow).transpose() + 0.25 * dir[1]);
    set(kRightElbow, j.row(kRightShoulder).transpose() + 0.28 * dir[2]);
    set(kRightWrist, j.row(kRightElbow).transpose() + 0.25 * dir[3]);
    set(kLeftHand, j.row(kLeftWrist).transpose() + 0.08 * dir[1]);
    set(kRightHand, j.row(kRightWrist).transpose() + 0.08 * dir[3]);
    set(kLeftFoot, j.row(kLeftAnkle).transpose() + Eigen::Vector3d(0, 0.05, -0.12));
    set(kRightFoot, j.row(kRightAnkle).transpose() + Eigen::Vector3d(0, 0.05, -0.12));
    p.joints.push_back(j);
  }
  return p;
}

struct Capture {
  Eigen::Matrix3d camera_matrix;
  std::vector<Eigen::Matrix4d> cam_from_world;
  DetectionSequence detections;
  std::vector<std::vector<int>> person_of_detection;  // ground truth; wearers are 0 and 1
  std::vector<std::vector<WearerFrame2D>> predicted;  // per wearer
};

constexpr int kWidth = 1280, kHeight = 720;

Capture MakeCapture(int num_frames, uint32_t seed) {
  std::mt19937 rng(seed);
  Capture c;
  c.camera_matrix << 1000, 0, kWidth / 2.0, 0, 1000, kHeight / 2.0, 0, 0, 1;
  // A slowly panning, moving camera.
  for (int f = 0; f < num_frames; ++f) {
    Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
    m.topLeftCorner<3, 3>() =
        Eigen::AngleAxisd(0.1 * std::sin(0.02 * f), Eigen::Vector3d::UnitY()).matrix();
    m.topRightCorner<3, 1>() = Eigen::Vector3d(0.2 * std::sin(0.01 * f), 0.0, 0.3);
    c.cam_from_world.push_back(m);
  }
  // Wearers 0 and 1 walk towards each other and cross half-way (nearby image positions, swapped
  // afterwards); bystander 2 stands behind, bystander 3 walks near wearer 1's start.
  std::vector<Person3D> people = {MakePerson(&rng, num_frames, {-2.0, 0.0, 6.0}, {2.0, 0.0, 6.0}),
                                  MakePerson(&rng, num_frames, {2.0, 0.0, 6.3}, {-2.0, 0.0, 6.3}),
                                  MakePerson(&rng, num_frames, {-1.2, 0.0, 9.0}, {-1.0, 0.0, 9.0}),
                                  MakePerson(&rng, num_frames, {2.2, 0.0, 7.0}, {0.8, 0.0, 7.0})};
  // Wearer 0 is occluded for 20 frames late in long captures.
  const int occluded_begin = num_frames >= 60 ? num_frames * 2 / 3 : num_frames;
  const int occluded_end = occluded_begin + 20;

  std::normal_distribution<double> pixel_noise(0.0, 1.5), joint_noise(0.0, 0.02);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  c.detections.resize(num_frames);
  c.person_of_detection.resize(num_frames);
  c.predicted.assign(2, {});
  ProjectionOptions projection;
  projection.image_width = kWidth;
  projection.image_height = kHeight;
  // The IMU-only pose has its own, wrong global translation: directions hardly care.
  const std::array<Eigen::Vector3d, 2> translation_error = {Eigen::Vector3d(0.4, 0.1, 0.3),
                                                            Eigen::Vector3d(-0.3, 0.0, -0.4)};
  for (int f = 0; f < num_frames; ++f) {
    const Eigen::Matrix3d r = c.cam_from_world[f].topLeftCorner<3, 3>();
    const Eigen::Vector3d t = c.cam_from_world[f].topRightCorner<3, 1>();
    std::vector<int> order = {0, 1, 2, 3};
    std::shuffle(order.begin(), order.end(), rng);
    for (int p : order) {
      if (p == 0 && f >= occluded_begin && f < occluded_end) continue;  // occlusion
      // Bystander 2 is seen only while wearer 0 is hidden: nothing but the cost threshold keeps
      // it from filling wearer 0's gap.
      if (p == 2 && !(f >= occluded_begin && f < occluded_end)) continue;
      if (unit(rng) < 0.03) continue;  // missed detection
      DetectionKeypoints d(kSmplNumJoints, 3);
      for (int j = 0; j < kSmplNumJoints; ++j) {
        const Eigen::Vector3d x = r * people[p].joints[f].row(j).transpose() + t;
        const Eigen::Vector3d h = c.camera_matrix * (x / x.z());
        d.row(j) << h.x() + pixel_noise(rng), h.y() + pixel_noise(rng), 0.4 + 0.6 * unit(rng);
        if (unit(rng) < 0.1) d.row(j).setZero();  // keypoint not found
      }
      c.detections[f].push_back(d);
      c.person_of_detection[f].push_back(p);
    }
    for (int w = 0; w < 2; ++w) {
      Joints3 sip = people[w].joints[f];
      for (int j = 0; j < kSmplNumJoints; ++j) {
        sip.row(j) += (translation_error[w] +
                       Eigen::Vector3d(joint_noise(rng), joint_noise(rng), joint_noise(rng)))
                          .transpose();
      }
      c.predicted[w].push_back(
          ProjectWearerFrame(sip, c.camera_matrix, c.cam_from_world[f], projection));
    }
  }
  return c;
}

int Find(const std::vector<int>& v, int x) {
  for (int i = 0; i < static_cast<int>(v.size()); ++i) {
    if (v[i] == x) return i;
  }
  return -1;
}

TEST(AssociationTest, SyntheticCaptureTwoWearersTwoBystanders) {
  const int num_frames = 300;
  for (uint32_t seed : {2018u, 1u, 2u, 3u, 4u, 5u, 6u, 7u}) {
    SCOPED_TRACE(::testing::Message() << "seed " << seed);
    const Capture c = MakeCapture(num_frames, seed);
    TrackletSummary tracklet_summary;
    const std::vector<Tracklet> tracklets = BuildTracklets(c.detections, {}, &tracklet_summary);
    AssociationSummary summary;
    const AssociationResult result =
        AssociateTracklets(c.detections, tracklets, c.predicted, {}, &summary);
    ASSERT_EQ(result.detection.size(), 2u);
    for (int w = 0; w < 2; ++w) {
      ASSERT_EQ(result.detection[w].size(), static_cast<size_t>(num_frames));
      int visible = 0, correct = 0, wrong = 0, given_while_absent = 0;
      for (int f = 0; f < num_frames; ++f) {
        const int own = Find(c.person_of_detection[f], w);
        const int got = result.detection[w][f];
        if (own >= 0) {
          ++visible;
          correct += got == own;
        } else {
          given_while_absent += got >= 0;  // occluded / missed: must get nothing
        }
        if (got >= 0) {
          ASSERT_LT(got, static_cast<int>(c.detections[f].size()));
          wrong += c.person_of_detection[f][got] != w;  // other wearer or a bystander
        }
      }
      EXPECT_GE(correct, 0.99 * visible)
          << "wearer " << w << ": " << correct << " of " << visible << "; "
          << tracklet_summary.BriefReport() << "; " << summary.BriefReport();
      EXPECT_EQ(wrong, 0) << "wearer " << w;
      EXPECT_EQ(given_while_absent, 0) << "wearer " << w;
      EXPECT_LT(visible, num_frames);  // the occlusion and missed frames are really there
    }
    // Bystanders' tracklets are never assigned.
    const auto tracklet_of = TrackletOfDetection(c.detections, tracklets);
    for (int t = 0; t < static_cast<int>(tracklets.size()); ++t) {
      const int person = c.person_of_detection[tracklets[t].frames[0]][tracklets[t].detections[0]];
      if (person >= 2) {
        EXPECT_EQ(result.wearer_of_tracklet[t], -1) << "bystander tracklet " << t;
      }
    }
    EXPECT_GE(summary.objective, summary.greedy_objective);
    // Without position consistency the scenario needs the adaptive threshold: with the fixed one
    // alone, bystander 2 (seen only while wearer 0 is hidden, posing vaguely like everyone else)
    // would fill wearer 0's gap. Position consistency alone also keeps it out: it stands 3 m
    // behind where wearer 0's own tracklets put wearer 0.
    if (seed == 2018u) {
      const auto bystander_frames_of_wearer0 = [&](const AssociationOptions& o) {
        const AssociationResult r = AssociateTracklets(c.detections, tracklets, c.predicted, o);
        int n = 0;
        for (int f = 0; f < num_frames; ++f) {
          const int got = r.detection[0][f];
          n += got >= 0 && c.person_of_detection[f][got] >= 2;
        }
        return n;
      };
      AssociationOptions fixed;
      fixed.relative_max_cost = 0.0;
      EXPECT_EQ(bystander_frames_of_wearer0(fixed), 0);
      // It is the continuity between tracklets that does it: bystander 2 barely moves during
      // its 20 frames (consistent within its tracklet), but sits metres from where wearer 0's
      // tracklets before and after put wearer 0.
      AssociationOptions no_continuity = fixed;
      no_continuity.continuity_weight = 0.0;
      EXPECT_GT(bystander_frames_of_wearer0(no_continuity), 0);
      AssociationOptions no_within = fixed;
      no_within.translation_weight = 0.0;
      EXPECT_EQ(bystander_frames_of_wearer0(no_within), 0);
      fixed.translation_weight = 0.0;
      fixed.continuity_weight = 0.0;
      EXPECT_GT(bystander_frames_of_wearer0(fixed), 0);
    }
  }
}

TEST(AssociationTest, FragmentedTrackletsStillAssociate) {
  // A tracker that splits eagerly (no gaps bridged, wide ambiguity test) leaves many short
  // tracklets; the sequence-level assignment must still put them together.
  const int num_frames = 300;
  const Capture c = MakeCapture(num_frames, 2018);
  TrackletOptions eager;
  eager.max_gap_frames = 0;
  eager.ambiguity_ratio = 4.0;
  eager.ambiguity_margin_px = 10.0;
  TrackletSummary tracklet_summary;
  const std::vector<Tracklet> tracklets = BuildTracklets(c.detections, eager, &tracklet_summary);
  EXPECT_GT(tracklet_summary.num_tracklets, 50) << tracklet_summary.BriefReport();
  const AssociationResult result = AssociateTracklets(c.detections, tracklets, c.predicted);
  for (int w = 0; w < 2; ++w) {
    int visible = 0, correct = 0, wrong = 0;
    for (int f = 0; f < num_frames; ++f) {
      const int own = Find(c.person_of_detection[f], w);
      const int got = result.detection[w][f];
      visible += own >= 0;
      correct += own >= 0 && got == own;
      wrong += got >= 0 && c.person_of_detection[f][got] != w;
    }
    EXPECT_GE(correct, 0.99 * visible) << "wearer " << w << ": " << correct << " of " << visible
                                       << "; " << tracklet_summary.BriefReport();
    EXPECT_EQ(wrong, 0) << "wearer " << w;
  }
}

TEST(AssociationTest, CostsInRangeOwnCheaperAndPositionWeightInertWithoutPositions) {
  Capture c = MakeCapture(120, 7);
  AssociationOptions options;
  options.position_weight = 0.5;
  options.position_scale_px = 200.0;
  const std::vector<Tracklet> tracklets = BuildTracklets(c.detections);
  // Without has_position the weight has no effect: same costs.
  const Eigen::MatrixXd plain = TrackletWearerCosts(c.detections, tracklets, c.predicted);
  const Eigen::MatrixXd weighted =
      TrackletWearerCosts(c.detections, tracklets, c.predicted, options);
  EXPECT_TRUE(plain.isApprox(weighted));
  EXPECT_GE(plain.minCoeff(), 0.0);
  EXPECT_LE(plain.maxCoeff(), 1.0);
  // The wearer's own tracklets are cheaper than the other wearer's and the bystanders'.
  for (int t = 0; t < static_cast<int>(tracklets.size()); ++t) {
    const int person = c.person_of_detection[tracklets[t].frames[0]][tracklets[t].detections[0]];
    if (person < 2 && tracklets[t].size() >= 5) {
      EXPECT_LT(plain(t, person), plain(t, 1 - person));
    }
  }
}

TEST(AssociationTest, EdgeCases) {
  // No frames at all.
  const AssociationResult none = AssociateTracklets({}, {}, {{}, {}});
  ASSERT_EQ(none.detection.size(), 2u);
  EXPECT_TRUE(none.detection[0].empty());
  // Frames without detections: every wearer gets -1 everywhere.
  const Capture c = MakeCapture(1, 5);
  const AssociationResult empty = AssociateTracklets(DetectionSequence(1), {}, c.predicted);
  EXPECT_EQ(empty.detection[0], std::vector<int>{-1});
  // One frame: the own detection still wins on limb directions alone.
  const std::vector<Tracklet> tracklets = BuildTracklets(c.detections);
  const AssociationResult one = AssociateTracklets(c.detections, tracklets, c.predicted);
  for (int w = 0; w < 2; ++w) {
    const int own = Find(c.person_of_detection[0], w);
    EXPECT_EQ(one.detection[w][0], own) << "wearer " << w;
  }
  // No wearers: nothing is assigned, no crash.
  const AssociationResult nobody = AssociateTracklets(c.detections, tracklets, {});
  for (int o : nobody.wearer_of_tracklet) EXPECT_EQ(o, -1);
  // A wearer predicted out of view all the time gets nothing.
  std::vector<std::vector<WearerFrame2D>> unseen = {std::vector<WearerFrame2D>(1)};
  const AssociationResult away = AssociateTracklets(c.detections, tracklets, unseen);
  EXPECT_EQ(away.detection[0], std::vector<int>{-1});
  // Mismatched frame counts are a programmer error.
  EXPECT_THROW(AssociateTracklets(DetectionSequence(2), {}, c.predicted), Error);
}

// ---- Position consistency ------------------------------------------------------------------

TEST(AssociationTest, OffsetConsistencyCostByHand) {
  AssociationOptions o;  // tolerance 0.1 m, scale 0.3 m, depth ratio 3, drift 0.2 m/s, median
  const Eigen::Vector3d z = Eigen::Vector3d::UnitZ();
  // One offset, or all equal: no spread, no cost.
  EXPECT_EQ(OffsetConsistencyCost({{1, 2, 3}}, {z}, {0.0}, o), 0.0);
  EXPECT_EQ(OffsetConsistencyCost({{1, 2, 3}, {1, 2, 3}, {1, 2, 3}}, {z, z, z}, {0, 0, 0}, o), 0.0);
  // Three offsets at one time, sideways (across the camera axis) at x = 0, 0.4, 1.0: median
  // offset x = 0.4; r = 0.4, 0, 0.6 → terms clamp((r − 0.1) / 0.3) = 1, 0, 1 → median 1.
  EXPECT_NEAR(OffsetConsistencyCost({{0, 0, 0}, {0.4, 0, 0}, {1.0, 0, 0}}, {z, z, z}, {0, 0, 0}, o),
              1.0, 1e-12);
  // x = 0, 0.25, 0.5: r = 0.25, 0, 0.25 → terms 0.5, 0, 0.5 → median 0.5; the mean 1/3.
  const std::vector<Eigen::Vector3d> side = {{0, 0, 0}, {0.25, 0, 0}, {0.5, 0, 0}};
  EXPECT_NEAR(OffsetConsistencyCost(side, {z, z, z}, {0, 0, 0}, o), 0.5, 1e-12);
  AssociationOptions mean = o;
  mean.tracklet_cost_quantile = -1.0;
  EXPECT_NEAR(OffsetConsistencyCost(side, {z, z, z}, {0, 0, 0}, mean), 1.0 / 3.0, 1e-12);
  // The same spread along the camera axis counts a third: r = 0.25 / 3 < 0.1 → 0.
  const std::vector<Eigen::Vector3d> depth = {{0, 0, 0}, {0, 0, 0.25}, {0, 0, 0.5}};
  EXPECT_EQ(OffsetConsistencyCost(depth, {z, z, z}, {0, 0, 0}, o), 0.0);
  // Seen along x instead, that spread is along the axis too: 0; the sideways one is not.
  const Eigen::Vector3d x = Eigen::Vector3d::UnitX();
  EXPECT_EQ(OffsetConsistencyCost(side, {x, x, x}, {0, 0, 0}, o), 0.0);
  EXPECT_NEAR(OffsetConsistencyCost(depth, {x, x, x}, {0, 0, 0}, o), 0.5, 1e-12);
  // Drift: at times −0.5, 0, 0.5 s from the median the allowance is 0.1 + 0.2 × 0.5 = 0.2 m:
  // terms (0.25 − 0.2) / 0.3 = 1/6, 0, 1/6 → median 1/6.
  EXPECT_NEAR(OffsetConsistencyCost(side, {z, z, z}, {1.0, 1.5, 2.0}, o), 1.0 / 6.0, 1e-12);
  EXPECT_THROW(OffsetConsistencyCost(side, {z}, {0, 0, 0}, o), Error);
}

// A long tracklet is judged in windows (offset_window_s): the wearer's trajectory estimate
// may drift by more over a long take than the cone from one centre allows.
TEST(AssociationTest, OffsetConsistencyCostInWindows) {
  AssociationOptions o;  // tolerance 0.1 m, scale 0.3 m, drift 0.2 m/s, median
  o.offset_window_s = 4.0;
  const Eigen::Vector3d z = Eigen::Vector3d::UnitZ();
  // Sideways offsets drifting at 0.4 m/s, seen at 0, 1, 2 s and 10, 11, 12 s: span 12 s → 3
  // windows [0, 4), [4, 8), [8, 12]; the first holds 0–2 s (median time 1 s, offset 0.4 m):
  // r = 0.4, 0, 0.4 against 0.3, 0.1, 0.3 → terms 1/3, 0, 1/3; the last alike → median 1/3.
  const std::vector<double> times = {0, 1, 2, 10, 11, 12};
  std::vector<Eigen::Vector3d> drifting, bystander;
  for (const double t : times) {
    drifting.push_back({0.4 * t, 0, 0});
    bystander.push_back({1.2 * t, 0, 0});  // moving relative to the wearer at 1.2 m/s
  }
  const std::vector<Eigen::Vector3d> axes(times.size(), z);
  EXPECT_NEAR(OffsetConsistencyCost(drifting, axes, times, o), 1.0 / 3.0, 1e-12);
  // One window (the earlier rule): median time 6 s, offset 2.4 m; every term clamps to 1.
  AssociationOptions whole = o;
  whole.offset_window_s = 0.0;
  EXPECT_NEAR(OffsetConsistencyCost(drifting, axes, times, whole), 1.0, 1e-12);
  // Someone moving relative to the wearer still costs 1 within the windows: r = 1.2, 0, 1.2
  // against 0.3, 0.1, 0.3 → terms 1, 0, 1 per window → median 1.
  EXPECT_NEAR(OffsetConsistencyCost(bystander, axes, times, o), 1.0, 1e-12);
  AssociationOptions bad = o;
  bad.offset_window_s = -1.0;
  EXPECT_FALSE(bad.Check());
}

TEST(AssociationTest, OffsetJumpCostByHand) {
  AssociationOptions o;
  o.frame_rate_hz = 10.0;
  TrackletOffset a, b;
  a.num_fits = b.num_fits = 5;
  a.last_frame = 10;
  b.first_frame = 15;  // gap 0.5 s: allowance 0.1 + 0.2 × 0.5 = 0.2 m
  a.last_in_world = {1.0, 0.0, 2.0};
  b.first_in_world = {1.35, 0.0, 2.0};  // 0.35 m sideways (camera axis z): (0.35 − 0.2) / 0.3
  EXPECT_NEAR(OffsetJumpCost(a, b, o), 0.5, 1e-12);
  b.first_in_world = {1.0, 0.0, 2.45};  // 0.45 m along the axis counts 0.15: below 0.2
  EXPECT_EQ(OffsetJumpCost(a, b, o), 0.0);
  b.first_in_world = {3.0, 0.0, 2.0};  // far: saturates at 1
  EXPECT_EQ(OffsetJumpCost(a, b, o), 1.0);
  b.first_frame = 115;  // 10.5 s later a 2 m jump is within the drift allowance (2.2 m)
  EXPECT_EQ(OffsetJumpCost(a, b, o), 0.0);
  b.num_fits = 0;  // no fit: no evidence
  b.first_frame = 15;
  EXPECT_EQ(OffsetJumpCost(a, b, o), 0.0);
}

TEST(AssociationTest, FootContactTrajectoryFollowsAWalkThatTheJointsDoNotFollow) {
  // A walk along +x at 1 m/s sampled at 10 Hz; steps of 0.5 s. The stance foot stays on the
  // ground (y = 0) while the swing foot moves at 2 m/s, 0.1 m up. The "SIP" joints keep the
  // pelvis at x = 0: their feet slide backwards instead (a translation that does not follow).
  const int n = 21;
  std::vector<Joints3> joints(n);
  std::vector<double> true_x(n);
  for (int f = 0; f < n; ++f) {
    const double t = f / 10.0;
    const double pelvis_x = t;
    const int step = static_cast<int>(std::floor(t / 0.5 + 1e-9));
    const double ts = t - 0.5 * step;  // time into the step
    // Step k: foot (k % 2 == 0 ? right : left) is on the ground at 0.5 k + 0.25.
    const double stance_x = 0.5 * step + 0.25;
    const double swing_x = stance_x - 0.5 + 2.0 * ts;  // from the last stance to the next
    const bool right_stance = step % 2 == 0;
    Joints3 j = Joints3::Zero();
    j.row(kPelvis) << 0.0, 0.9, 0.0;
    const double lift = ts > 1e-9 ? 0.1 : 0.0;  // both feet down at the switch
    const double stance_z = right_stance ? -0.1 : 0.1;  // the left foot is at +z
    j.row(right_stance ? kRightFoot : kLeftFoot) << stance_x - pelvis_x, 0.0, stance_z;
    j.row(right_stance ? kLeftFoot : kRightFoot) << swing_x - pelvis_x, lift, -stance_z;
    joints[f] = j;
    true_x[f] = pelvis_x;
  }
  const std::vector<Eigen::Vector3d> traj = FootContactTrajectory(joints, std::vector<bool>(n, true));
  ASSERT_EQ(traj.size(), static_cast<size_t>(n));
  for (int f = 0; f < n; ++f) {
    EXPECT_NEAR(traj[f].x(), true_x[f], 1e-9) << "frame " << f;
    EXPECT_NEAR(traj[f].y(), 0.9, 1e-12);
    EXPECT_NEAR(traj[f].z(), 0.0, 1e-12);
  }
  // An invalid frame is NaN; across it the joints' own translation is used (here: none), so
  // the trajectory loses the 0.2 m walked over the gap of two frame steps.
  std::vector<bool> valid(n, true);
  valid[5] = false;
  const std::vector<Eigen::Vector3d> gap = FootContactTrajectory(joints, valid);
  EXPECT_TRUE(std::isnan(gap[5].x()));
  EXPECT_NEAR(gap[4].x(), 0.4, 1e-9);
  EXPECT_NEAR(gap[6].x(), 0.4, 1e-9);
  EXPECT_NEAR(gap[20].x(), 2.0 - 0.2, 1e-9);
  // Standing still with both feet down, noise-free: stays put.
  std::vector<Joints3> still(5, joints[0]);
  still[0].row(kLeftFoot) << -0.1, 0.0, 0.0;
  still[0].row(kRightFoot) << 0.1, 0.0, 0.0;
  for (auto& j : still) j = still[0];
  for (const Eigen::Vector3d& p : FootContactTrajectory(still, std::vector<bool>(5, true))) {
    EXPECT_NEAR((p - Eigen::Vector3d(0, 0.9, 0)).norm(), 0.0, 1e-12);
  }
}

// Brute force over all assignments, with the continuity penalties.
double BestObjectiveWithContinuity(const std::vector<Tracklet>& tracklets,
                                   const TrackletEvidence& evidence,
                                   const AssociationOptions& options, std::vector<int>* owner,
                                   int t) {
  const auto objective = [&](const std::vector<int>& o) {
    return AssignmentObjective(tracklets, evidence, o, options);
  };
  return BestOver(tracklets, evidence.cost, options, objective, owner, t);
}

TEST(AssociationTest, AssignmentWithContinuityAgainstBruteForce) {
  std::mt19937 rng(7);
  std::uniform_int_distribution<int> start(0, 30), length(1, 12);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  AssociationOptions options;
  options.relative_max_cost = 0.0;
  options.frame_rate_hz = 10.0;
  int optimal = 0, trials = 0, penalised = 0;
  for (int trial = 0; trial < 300; ++trial) {
    const int num_wearers = 1 + trial % 2;
    const int num_tracklets = 1 + trial % 8;
    std::vector<Tracklet> tracklets(num_tracklets);
    for (Tracklet& tr : tracklets) {
      const int s = start(rng), n = length(rng);
      for (int f = s; f < s + n; ++f) {
        tr.frames.push_back(f);
        tr.detections.push_back(0);
      }
    }
    TrackletEvidence evidence;
    evidence.cost.resize(num_tracklets, num_wearers);
    evidence.offset.assign(num_tracklets, std::vector<TrackletOffset>(num_wearers));
    for (int t = 0; t < num_tracklets; ++t) {
      for (int w = 0; w < num_wearers; ++w) {
        evidence.cost(t, w) = unit(rng) < 0.1 ? kInf : 0.2 * unit(rng);
        TrackletOffset& o = evidence.offset[t][w];
        o.num_fits = unit(rng) < 0.1 ? 0 : tracklets[t].size();
        o.first_frame = tracklets[t].first_frame();
        o.last_frame = tracklets[t].last_frame();
        // Two places 1 m apart (a wearer and a lookalike), with a little noise.
        const double x = unit(rng) < 0.5 ? 0.0 : 1.0;
        o.first_in_world = {x + 0.1 * unit(rng), 0.0, 0.0};
        o.last_in_world = {x + 0.1 * unit(rng), 0.0, 0.0};
      }
    }
    AssociationSummary summary;
    const std::vector<int> owner = AssignTracklets(tracklets, evidence, options, &summary);
    ExpectFeasible(tracklets, evidence.cost, owner, options);
    std::vector<int> scratch(num_tracklets, -1);
    const double best = BestObjectiveWithContinuity(tracklets, evidence, options, &scratch, 0);
    const double got = AssignmentObjective(tracklets, evidence, owner, options);
    penalised += got < AssignmentObjective(tracklets, evidence.cost, owner, options) - 1e-9;
    EXPECT_NEAR(got, summary.objective, 1e-9);
    EXPECT_GE(got, summary.greedy_objective - 1e-9);
    EXPECT_LE(got, best + 1e-9);
    if (num_wearers == 1) {
      EXPECT_NEAR(got, best, 1e-9) << "one wearer: the DP with transitions is exact";
    }
    ++trials;
    optimal += got >= best - 1e-9;
  }
  EXPECT_GE(optimal, 0.95 * trials) << optimal << " of " << trials << " optimal";
  EXPECT_GT(penalised, 0);  // some chosen chains do pay for a jump: the term is exercised
}

// A wearer walking sideways and a bystander doing exactly the same limb motion nearby, walking
// another way (towards the camera), both seen by a static camera. The wearer is occluded twice,
// so its own detections form three tracklets, while the lookalike's form one long one: on limb
// directions alone the lookalike fits as well and covers more frames.
struct LookalikeScene {
  DetectionSequence detections;
  std::vector<std::vector<int>> person_of_detection;  // 0 = wearer, 1 = lookalike
  std::vector<std::vector<WearerFrame2D>> predicted;   // one wearer
};

LookalikeScene MakeLookalikeScene(uint32_t seed) {
  const int n = 60;  // 2 s at 30 Hz
  std::mt19937 rng(seed);
  const Person3D wearer = MakePerson(&rng, n, {-1.0, 0.0, 6.0}, {1.0, 0.0, 6.0});
  std::vector<Joints3> lookalike(n);
  for (int f = 0; f < n; ++f) {
    const double s = static_cast<double>(f) / (n - 1);
    const Eigen::RowVector3d pelvis(-1.6, 0.0, 7.0 - 2.0 * s);  // 1 m/s towards the camera
    lookalike[f] = wearer.joints[f].rowwise() - wearer.joints[f].row(kPelvis);
    lookalike[f].rowwise() += pelvis;
  }
  Eigen::Matrix3d k;
  k << 1000, 0, kWidth / 2.0, 0, 1000, kHeight / 2.0, 0, 0, 1;
  const Eigen::Matrix4d cam_from_world = Eigen::Matrix4d::Identity();
  std::normal_distribution<double> pixel_noise(0.0, 1.5), joint_noise(0.0, 0.02);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  ProjectionOptions projection;
  projection.image_width = kWidth;
  projection.image_height = kHeight;
  LookalikeScene scene;
  scene.detections.resize(n);
  scene.person_of_detection.resize(n);
  scene.predicted.assign(1, {});
  const Eigen::RowVector3d translation_error(0.4, 0.1, 0.3);  // the IMU-only pose's, constant
  for (int f = 0; f < n; ++f) {
    for (int p = 0; p < 2; ++p) {
      if (p == 0 && ((f >= 18 && f < 22) || (f >= 38 && f < 42))) continue;  // occluded
      const Joints3& joints = p == 0 ? wearer.joints[f] : lookalike[f];
      DetectionKeypoints d(kSmplNumJoints, 3);
      for (int j = 0; j < kSmplNumJoints; ++j) {
        const Eigen::Vector3d h = k * (joints.row(j).transpose() / joints(j, 2));
        d.row(j) << h.x() + pixel_noise(rng), h.y() + pixel_noise(rng), 0.4 + 0.6 * unit(rng);
        if (unit(rng) < 0.1) d.row(j).setZero();
      }
      scene.detections[f].push_back(d);
      scene.person_of_detection[f].push_back(p);
    }
    Joints3 sip = wearer.joints[f].rowwise() + translation_error;
    for (int j = 0; j < kSmplNumJoints; ++j) {
      sip.row(j) += Eigen::RowVector3d(joint_noise(rng), joint_noise(rng), joint_noise(rng));
    }
    scene.predicted[0].push_back(ProjectWearerFrame(sip, k, cam_from_world, projection));
  }
  return scene;
}

TEST(AssociationTest, LookalikeBystanderWalkingTheSameMotionNearby) {
  for (uint32_t seed : {1u, 2u, 3u}) {
    SCOPED_TRACE(::testing::Message() << "seed " << seed);
    const LookalikeScene scene = MakeLookalikeScene(seed);
    const std::vector<Tracklet> tracklets = BuildTracklets(scene.detections);
    int wearer_tracklets = 0;
    for (const Tracklet& t : tracklets) {
      wearer_tracklets += scene.person_of_detection[t.first_frame()][t.detections[0]] == 0;
    }
    ASSERT_EQ(wearer_tracklets, 3);  // the two occlusions split the wearer
    const auto score = [&](const AssociationOptions& o, int* own, int* wrong) {
      const AssociationResult r = AssociateTracklets(scene.detections, tracklets, scene.predicted, o);
      *own = *wrong = 0;
      for (int f = 0; f < static_cast<int>(scene.detections.size()); ++f) {
        const int got = r.detection[0][f];
        if (got < 0) continue;
        (scene.person_of_detection[f][got] == 0 ? *own : *wrong)++;
      }
    };
    int own = 0, wrong = 0;
    // Limb directions alone: the lookalike wins (the failure this test reproduces).
    AssociationOptions limbs_only;
    limbs_only.translation_weight = 0.0;
    limbs_only.continuity_weight = 0.0;
    score(limbs_only, &own, &wrong);
    EXPECT_GT(wrong, 30) << own << " own";
    // With position consistency (the defaults): all 52 visible frames are the wearer's own.
    score(AssociationOptions(), &own, &wrong);
    EXPECT_EQ(own, 52);
    EXPECT_EQ(wrong, 0);
    // The within-tracklet term alone is enough here: the lookalike's offset moves by 2 m within
    // its tracklet. (Continuity alone is not: the lookalike's single tracklet has no
    // neighbour to jump from.)
    AssociationOptions within;
    within.continuity_weight = 0.0;
    score(within, &own, &wrong);
    EXPECT_EQ(own, 52);
    EXPECT_EQ(wrong, 0);
  }
}

// One wearer walking sideways at 6 m (from x = −1 to +1 m) in front of a static camera
// (f = 1000 px): detections with 1.5 px noise and confidence 0.9, and IMU-only predictions
// offset by a constant (0.4, 0.1, 0.3) m with 2 cm joint noise.
struct SidewaysWalkScene {
  SidewaysWalkScene(int n, uint32_t seed) : rng(seed) {
    wearer = MakePerson(&rng, n, {-1.0, 0.0, 6.0}, {1.0, 0.0, 6.0});
    k << 1000, 0, kWidth / 2.0, 0, 1000, kHeight / 2.0, 0, 0, 1;
    projection.image_width = kWidth;
    projection.image_height = kHeight;
  }
  // The keypoints in `keep` (empty: all) of a body.
  DetectionKeypoints Detect(const Joints3& joints, const std::vector<int>& keep) {
    DetectionKeypoints d = DetectionKeypoints::Zero(kSmplNumJoints, 3);
    for (int j = 0; j < kSmplNumJoints; ++j) {
      if (!keep.empty() && std::find(keep.begin(), keep.end(), j) == keep.end()) continue;
      const Eigen::Vector3d h = k * (joints.row(j).transpose() / joints(j, 2));
      d.row(j) << h.x() + pixel_noise(rng), h.y() + pixel_noise(rng), 0.9;
    }
    return d;
  }
  WearerFrame2D Predicted(int f) {
    Joints3 sip = wearer.joints[f].rowwise() + Eigen::RowVector3d(0.4, 0.1, 0.3);
    for (int j = 0; j < kSmplNumJoints; ++j) {
      sip.row(j) += Eigen::RowVector3d(joint_noise(rng), joint_noise(rng), joint_noise(rng));
    }
    return ProjectWearerFrame(sip, k, Eigen::Matrix4d::Identity(), projection);
  }
  std::mt19937 rng;
  Person3D wearer;
  Eigen::Matrix3d k;
  ProjectionOptions projection;
  std::normal_distribution<double> pixel_noise{0.0, 1.5}, joint_noise{0.0, 0.02};
};

TEST(AssociationTest, GapFillingGivesShortFragmentsToTheWearerByPosition) {
  // One wearer walking sideways at 6 m, split by hand into long tracklets and two fragments the
  // limb cost cannot judge: frames 20–21 keep 3 keypoints (no translation fit: the reprojection
  // test), frames 40–42 keep 5 keypoints that form no limb (a fit, no limb cost: the jump test).
  // The wearer is occluded in frames 30–33, where a bystander with the same motion 1.5 m to its
  // side is seen, once whole and once with 3 keypoints: neither may fill the gap.
  const int n = 60;
  SidewaysWalkScene scene(n, 7);
  const Person3D& wearer = scene.wearer;
  const auto detect = [&](const Joints3& joints, const std::vector<int>& keep) {
    return scene.Detect(joints, keep);
  };
  const std::vector<int> three = {kLeftKnee, kLeftAnkle, kRightAnkle};
  const std::vector<int> no_limb = {kPelvis, kLeftKnee, kLeftElbow, kRightWrist, kHead};
  DetectionSequence detections(n);
  std::vector<std::vector<int>> person(n);  // 0 wearer, 1 bystander
  std::vector<std::vector<WearerFrame2D>> predicted(1);
  std::vector<Tracklet> tracklets;
  const auto track = [&tracklets](int first, int last, int detection) {
    Tracklet t;
    for (int f = first; f <= last; ++f) {
      t.frames.push_back(f);
      t.detections.push_back(detection);
    }
    tracklets.push_back(t);
  };
  for (int f = 0; f < n; ++f) {
    if (f < 30 || f > 33) {
      const bool partial = f == 20 || f == 21, no_limbs = f >= 40 && f <= 42;
      detections[f].push_back(
          detect(wearer.joints[f], partial ? three : no_limbs ? no_limb : std::vector<int>{}));
      person[f].push_back(0);
    } else {
      Joints3 bystander = wearer.joints[f];
      bystander.col(0).array() += 1.5;
      detections[f].push_back(detect(bystander, {}));
      detections[f].push_back(detect(bystander, three));
      person[f].push_back(1);
      person[f].push_back(1);
    }
    predicted[0].push_back(scene.Predicted(f));
  }
  track(0, 19, 0);
  track(20, 21, 0);  // 3 keypoints
  track(22, 29, 0);
  track(30, 33, 0);  // the bystander, whole
  track(30, 33, 1);  // the bystander, 3 keypoints
  track(34, 39, 0);
  track(40, 42, 0);  // no limb
  track(43, 59, 0);

  const auto score = [&](const AssociationOptions& o, int* own, int* wrong,
                         AssociationSummary* summary) {
    const AssociationResult r = AssociateTracklets(detections, tracklets, predicted, o, summary);
    *own = *wrong = 0;
    for (int f = 0; f < n; ++f) {
      const int got = r.detection[0][f];
      if (got >= 0) (person[f][got] == 0 ? *own : *wrong)++;
    }
    return r;
  };
  int own = 0, wrong = 0;
  AssociationSummary summary;
  AssociationOptions no_filling;
  no_filling.bridge_max_frames = 0;
  const AssociationResult before = score(no_filling, &own, &wrong, &summary);
  // Neither fragment has a limb cost: without gap filling both stay unassigned.
  EXPECT_TRUE(std::isinf(before.cost(1, 0)));
  EXPECT_TRUE(std::isinf(before.cost(6, 0)));
  EXPECT_EQ(own, 56 - 5);
  EXPECT_EQ(wrong, 0);
  EXPECT_EQ(summary.num_bridged_tracklets, 0);
  // With it (the default): all 56 own frames, the bystander still kept out.
  const AssociationResult after = score(AssociationOptions(), &own, &wrong, &summary);
  EXPECT_EQ(own, 56);
  EXPECT_EQ(wrong, 0);
  EXPECT_EQ(summary.num_bridged_tracklets, 2) << summary.BriefReport();
  EXPECT_EQ(after.wearer_of_tracklet[3], -1);
  EXPECT_EQ(after.wearer_of_tracklet[4], -1);
  // A tighter reprojection gate refuses the 3-keypoint fragment (its noise is 1.5 px plus the
  // SIP joints' 2 cm ≈ 3 px): only the jump-tested one is filled.
  AssociationOptions tight;
  tight.bridge_max_px = 0.5;
  tight.continuity_max_px = 0.0;  // pass 3 alone (pass 4 would take it by 2D continuity)
  score(tight, &own, &wrong, &summary);
  EXPECT_EQ(own, 56 - 2);
  EXPECT_EQ(summary.num_bridged_tracklets, 1);
  // bridge_by_position off: no fragment by position.
  AssociationOptions no_position;
  no_position.bridge_by_position = false;
  no_position.continuity_max_px = 0.0;
  score(no_position, &own, &wrong, &summary);
  EXPECT_EQ(own, 56 - 5);
  EXPECT_EQ(summary.num_bridged_tracklets, 0);
  // Fragments longer than bridge_max_frames are left to the assignment.
  AssociationOptions shorter;
  shorter.bridge_max_frames = 1;  // both fragments are longer (for pass 4 too)
  score(shorter, &own, &wrong, &summary);
  EXPECT_EQ(own, 56 - 5);
}

TEST(AssociationTest, ContinuityFillingTakesFragmentsInsideTheWearersSpan) {
  // One wearer walking sideways at 6 m, one long tracklet over frames 0–59 that skips frames
  // 10, 25 and 45 (the tracker split there). Frame 25: the wearer's detection mirrored left/
  // right, a 1-frame fragment (its limb cost is spoiled): continuity gives it to the wearer.
  // Frame 10: a detection 60 px off the wearer's path: no. Frame 45: the wearer's detection and
  // a near copy (1.5 px away), two fragments: ambiguous, neither.
  const int n = 60;
  SidewaysWalkScene scene(n, 11);
  const Person3D& wearer = scene.wearer;
  const auto detect = [&](const Joints3& joints) { return scene.Detect(joints, {}); };
  DetectionSequence detections(n);
  std::vector<std::vector<WearerFrame2D>> predicted(1);
  std::vector<Tracklet> tracklets(1);
  for (int f = 0; f < n; ++f) {
    DetectionKeypoints d = detect(wearer.joints[f]);
    if (f == 25) {
      for (const auto& [l, r] : SmplMirrorPairs()) d.row(l).swap(d.row(r));
    }
    if (f == 10) d.col(0).array() += 60.0;
    detections[f].push_back(d);
    if (f == 45) {
      DetectionKeypoints copy = d;
      copy.col(0).array() += 1.5;
      detections[f].push_back(copy);
    }
    if (f != 10 && f != 25 && f != 45) {
      tracklets[0].frames.push_back(f);
      tracklets[0].detections.push_back(0);
    }
    predicted[0].push_back(scene.Predicted(f));
  }
  const auto fragment = [&tracklets](int f, int d) {
    Tracklet t;
    t.frames = {f};
    t.detections = {d};
    tracklets.push_back(t);
  };
  fragment(10, 0);  // tracklet 1: off the path
  fragment(25, 0);  // 2: mirrored
  fragment(45, 0);  // 3, 4: the ambiguous pair
  fragment(45, 1);

  AssociationSummary summary;
  const AssociationResult r = AssociateTracklets(detections, tracklets, predicted, {}, &summary);
  EXPECT_EQ(r.wearer_of_tracklet[0], 0);
  EXPECT_EQ(r.wearer_of_tracklet[1], -1);
  EXPECT_EQ(r.wearer_of_tracklet[2], 0) << summary.BriefReport();
  EXPECT_EQ(r.wearer_of_tracklet[3], -1);
  EXPECT_EQ(r.wearer_of_tracklet[4], -1);
  EXPECT_EQ(summary.num_continued_tracklets, 1);
  EXPECT_NE(summary.BriefReport().find("1 by 2D continuity"), std::string::npos);
  EXPECT_EQ(r.detection[0][25], 0);
  EXPECT_EQ(r.detection[0][10], -1);
  EXPECT_EQ(r.detection[0][45], -1);
  // Off: the mirrored fragment stays unassigned (nothing else can take it: it lies inside the
  // wearer's tracklet span).
  AssociationOptions off;
  off.continuity_max_px = 0.0;
  const AssociationResult without = AssociateTracklets(detections, tracklets, predicted, off, &summary);
  EXPECT_EQ(without.wearer_of_tracklet[2], -1);
  EXPECT_EQ(summary.num_continued_tracklets, 0);
  // Pass 3 off (what `vipcap run` does for a trajectory without a scale): pass 4 still fills.
  AssociationOptions no_position;
  no_position.bridge_by_position = false;
  const AssociationResult only_2d = AssociateTracklets(detections, tracklets, predicted, no_position, &summary);
  EXPECT_EQ(only_2d.wearer_of_tracklet[2], 0);
  EXPECT_EQ(summary.num_continued_tracklets, 1);
  AssociationOptions bad;
  bad.continuity_ratio = 1.0;  // must be > 1
  EXPECT_FALSE(bad.Check());
}

}  // namespace
}  // namespace vipcap
