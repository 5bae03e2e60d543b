// Procedural motions. Each motion is described per frame by targets in the world — the pelvis
// joint's position and orientation, each ankle's position and each foot's orientation — plus
// the local rotations of the upper body; the legs are then solved exactly by 2-link IK, so the
// ankles are exactly where the gait puts them (planted feet do not slide).
#include "datasets/mocap/builtin_motions.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <array>
#include <cmath>

#include "body/builtin_model.h"
#include "core/error.h"
#include "core/rotation.h"

namespace vipcap {

namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kDeg = kPi / 180.0;

// Gait constants (fractions of the leg reach L = rest hip → ankle distance).
constexpr double kDutyFactor = 0.6;          // stance fraction of a gait cycle per leg
constexpr double kStanceExcursion = 0.72;    // ankle travel relative to the pelvis in stance, ×L
constexpr double kMidStanceHeight = 0.975;   // hip → ankle height at mid stance, ×L
constexpr double kBob = 0.03;                // pelvis bob amplitude (twice per cycle), ×L
constexpr double kSwingClearance = 0.12;     // ankle lift at mid swing, ×L
constexpr double kHeelRise = 0.15;           // fraction of the cycle before toe-off with the heel rising
constexpr double kToeOffPitch = 30.0 * kDeg;  // foot pitch (heel up) at toe-off
constexpr double kSwingDorsiflexion = 10.0 * kDeg;  // toes up at mid swing
constexpr double kSway = 0.02;               // lateral pelvis sway toward the stance foot (m)
constexpr double kDefaultGaitCycle = 1.0;    // s (two steps: 120 steps / min)
constexpr int kGaitCyclesPerCircle = 8;      // turn: one revolution every 8 gait cycles
constexpr double kDefaultSquatCycle = 3.0;   // s
constexpr double kDefaultArmRaiseCycle = 4.0;  // s
constexpr double kArmDown = 72.0 * kDeg;     // shoulder rotation from the T-pose to arms down
// Postures away from walking (the foreign bench profile, docs/synthesis.md "Motions").
constexpr double kDefaultCrouchCycle = 8.0;  // s: 0.5 stand, 1 down, 5 hold, 1 up, 0.5 stand
constexpr double kCrouchStand = 0.5, kCrouchRamp = 1.0, kCrouchHold = 5.0;  // s
constexpr double kCrouchHipFlexion = 47.5 * kDeg;   // design hip flexion (pelvis → thigh)
constexpr double kCrouchKneeFlexion = 74.0 * kDeg;  // design knee flexion
constexpr double kCrouchPelvisTilt = 5.0 * kDeg;    // pelvis pitched forward
constexpr double kCrouchSpine1 = 35.0 * kDeg;       // lower-back flexion
constexpr double kDefaultKneelCycle = 4.0;          // s: one sway period
constexpr double kKneelKneeFlexion = 105.0 * kDeg;  // thighs vertical, shins back on the floor
constexpr double kKneelKneeHeight = 0.07;           // knee joint above the floor (m)
constexpr double kDefaultOverheadCycle = 4.0;       // s: one sway period

Eigen::Matrix3d Rx(double a) { return Eigen::AngleAxisd(a, Eigen::Vector3d::UnitX()).toRotationMatrix(); }
Eigen::Matrix3d Ry(double a) { return Eigen::AngleAxisd(a, Eigen::Vector3d::UnitY()).toRotationMatrix(); }
Eigen::Matrix3d Rz(double a) { return Eigen::AngleAxisd(a, Eigen::Vector3d::UnitZ()).toRotationMatrix(); }

Eigen::Matrix3d SlerpMatrix(const Eigen::Matrix3d& a, const Eigen::Matrix3d& b, double t) {
  return Slerp(Eigen::Quaterniond(a), Eigen::Quaterniond(b), t).toRotationMatrix();
}

// 0 → 1 with zero velocity and acceleration at both ends.
double MinimumJerk(double u) { return u * u * u * (10.0 + u * (-15.0 + 6.0 * u)); }
// 0 at both ends (with zero slope and curvature), 1 at u = 1/2.
double LiftProfile(double u) {
  const double w = u * (1.0 - u);
  return 64.0 * w * w * w;
}

constexpr int kHip[2] = {kLeftHip, kRightHip};
constexpr int kKnee[2] = {kLeftKnee, kRightKnee};
constexpr int kAnkle[2] = {kLeftAnkle, kRightAnkle};
constexpr int kToe[2] = {kLeftFoot, kRightFoot};  // SMPL's "foot" joint: the toe base

struct Body {
  RowMatrixX3d rest;   // 24×3 model frame
  double sole_y = 0.0;
  Eigen::Vector3d j0;  // pelvis rest joint
  double reach[2];     // rest hip → ankle distance per leg
  double leg = 0.0;    // mean reach L

  Eigen::Vector3d J(int j) const { return rest.row(j).transpose(); }
  // The floor point below the rest pelvis, in the world (floor at y = 0).
  Eigen::Vector3d Origin() const { return Eigen::Vector3d(j0.x(), 0.0, j0.z()); }
  // Rest joint relative to Origin(), in the world.
  Eigen::Vector3d RestInWorld(int j) const {
    return Eigen::Vector3d(rest(j, 0) - j0.x(), rest(j, 1) - sole_y, rest(j, 2) - j0.z());
  }
};

Body MakeBody(const BuiltinMotionOptions& options) {
  Body body;
  if (options.rest_joints.rows() == 0) {
    body.rest = BuiltinDesignJoints();
    body.sole_y = kBuiltinSoleY;
  } else {
    body.rest = options.rest_joints;
    body.sole_y = options.sole_y;
  }
  body.j0 = body.J(kPelvis);
  for (int k = 0; k < 2; ++k) body.reach[k] = (body.J(kAnkle[k]) - body.J(kHip[k])).norm();
  body.leg = 0.5 * (body.reach[0] + body.reach[1]);
  return body;
}

// Per-frame targets.
struct Targets {
  Eigen::Vector3d pelvis = Eigen::Vector3d::Zero();  // pelvis joint, world (m)
  Eigen::Matrix3d world_from_pelvis = Eigen::Matrix3d::Identity();
  double heading = 0.0;                               // rad about +y: the knees' forward
  Eigen::Vector3d ankle[2];                           // ankle joints, world (m)
  Eigen::Matrix3d world_from_foot[2] = {Eigen::Matrix3d::Identity(), Eigen::Matrix3d::Identity()};
  std::array<Eigen::Matrix3d, kSmplNumJoints> local;  // non-leg local rotations

  Targets() {
    for (Eigen::Matrix3d& r : local) r.setIdentity();
  }
};

// Knee flexion κ ≥ 0 (about the thigh's x axis, SMPL's knee flexion direction) with
// |thigh + Rx(κ) shin| = d; 0 when d is at or beyond the rest reach.
double KneeFlexion(const Eigen::Vector3d& thigh, const Eigen::Vector3d& shin, double d) {
  auto reach = [&](double k) { return (thigh + Rx(k) * shin).norm(); };
  if (d >= reach(0.0)) return 0.0;
  double lo = 0.0, hi = kPi;  // reach decreases from κ = 0 to κ = π for a straight-ish leg
  for (int i = 0; i < 60; ++i) {
    const double mid = 0.5 * (lo + hi);
    (reach(mid) > d ? lo : hi) = mid;
  }
  return 0.5 * (lo + hi);
}

// Solves the legs for the targets and writes one frame.
void WriteFrame(const Body& body, const Targets& targets, int frame, Motion* motion) {
  std::array<Eigen::Matrix3d, kSmplNumJoints> local = targets.local;
  local[kPelvis] = targets.world_from_pelvis;
  const Eigen::Matrix3d& g_pelvis = targets.world_from_pelvis;
  const Eigen::Matrix3d base = Ry(targets.heading);
  for (int k = 0; k < 2; ++k) {
    const Eigen::Vector3d hip_in_world =
        targets.pelvis + g_pelvis * (body.J(kHip[k]) - body.J(kPelvis));
    const Eigen::Vector3d thigh = body.J(kKnee[k]) - body.J(kHip[k]);
    const Eigen::Vector3d shin = body.J(kAnkle[k]) - body.J(kKnee[k]);
    const Eigen::Vector3d want = targets.ankle[k] - hip_in_world;
    const double kappa = KneeFlexion(thigh, shin, want.norm());
    const Eigen::Vector3d leg = thigh + Rx(kappa) * shin;  // hip → ankle, hip frame
    const Eigen::Matrix3d swing =
        Eigen::Quaterniond::FromTwoVectors(base * leg, want).toRotationMatrix();
    const Eigen::Matrix3d g_hip = swing * base;
    const Eigen::Matrix3d g_knee = g_hip * Rx(kappa);
    local[kHip[k]] = g_pelvis.transpose() * g_hip;
    local[kKnee[k]] = Rx(kappa);
    local[kAnkle[k]] = g_knee.transpose() * targets.world_from_foot[k];
  }
  for (int j = 0; j < kSmplNumJoints; ++j) {
    motion->poses.block<1, 3>(frame, 3 * j) = LogSO3(local[j]).transpose();
  }
  motion->trans.row(frame) = (targets.pelvis - body.j0).transpose();
}

// A walking path: position (on the floor, relative to the start) and heading at arc length s.
struct Path {
  double radius = 0.0;  // 0 = straight along +z; > 0 = circle turning left (towards +x)
  Eigen::Vector3d Position(double s) const {
    if (radius <= 0.0) return Eigen::Vector3d(0.0, 0.0, s);
    return Eigen::Vector3d(radius * (1.0 - std::cos(s / radius)), 0.0, radius * std::sin(s / radius));
  }
  double Heading(double s) const { return radius <= 0.0 ? 0.0 : s / radius; }
};

struct Gait {
  double cycle;   // s
  double speed;   // m/s
  double excursion;  // ankle travel relative to the pelvis during stance (m)
};

Gait MakeGait(const Body& body, double cycle) {
  Gait g;
  g.cycle = cycle;
  g.excursion = kStanceExcursion * body.leg;
  g.speed = g.excursion / (kDutyFactor * cycle);
  return g;
}

// Upper-body locals shared by walk and turn, at gait phase φ ∈ [0, 1) (left heel strike at 0).
void WalkUpperBody(double phi, Targets* t) {
  const double c = std::cos(2.0 * kPi * phi);
  const double pelvis_roll = 3.0 * kDeg * std::cos(2.0 * kPi * (phi - 0.5 * kDutyFactor));
  // The trunk counter-rotates against the pelvis (pelvis yaw −4° cos, thorax ≈ +3.5° cos) and
  // takes out the pelvic roll; the neck keeps the head facing the heading.
  for (int j : {kSpine1, kSpine2, kSpine3}) {
    t->local[j] = Ry(2.5 * kDeg * c) * Rz(-pelvis_roll / 3.0);
  }
  t->local[kNeck] = Ry(-3.5 * kDeg * c);
  // Arms down, swinging opposite the same-side leg (left arm forward at φ = 0.5).
  const double swing = 18.0 * kDeg;
  t->local[kLeftShoulder] = Rx(swing * c) * Rz(-kArmDown);
  t->local[kRightShoulder] = Rx(-swing * c) * Rz(kArmDown);
  t->local[kLeftElbow] = Ry(-(15.0 + 15.0 * 0.5 * (1.0 - c)) * kDeg);
  t->local[kRightElbow] = Ry((15.0 + 15.0 * 0.5 * (1.0 + c)) * kDeg);
}

Targets WalkTargets(const Body& body, const Gait& gait, const Path& path, double time) {
  Targets t;
  const double phi_total = time / gait.cycle;
  const double phi = phi_total - std::floor(phi_total);
  const double s = gait.speed * time;
  const double heading = path.Heading(s);
  const Eigen::Vector3d origin = body.Origin();

  // Pelvis: forward along the path, bobbing twice per cycle (highest at mid stance), swaying
  // toward the stance foot, rotating (yaw) with the legs and dropping on the swing side (roll).
  const double mid_stance = 0.5 * kDutyFactor;
  const double hip_height =
      body.leg * (kMidStanceHeight - kBob + kBob * std::cos(4.0 * kPi * (phi - mid_stance)));
  const double pelvis_y = (body.j0.y() - body.sole_y) - (body.leg - hip_height);
  const double sway = kSway * std::cos(2.0 * kPi * (phi - mid_stance));
  const double yaw = -4.0 * kDeg * std::cos(2.0 * kPi * phi);
  const double roll = 3.0 * kDeg * std::cos(2.0 * kPi * (phi - mid_stance));
  t.pelvis = origin + path.Position(s) + Ry(heading) * Eigen::Vector3d(sway, pelvis_y, 0.0);
  t.world_from_pelvis = Ry(heading + yaw) * Rz(roll);
  t.heading = heading + yaw;

  // Feet: footprint n of leg k is where the ankle sits at the mid stance of cycle n, i.e. the
  // rest ankle carried along the path to the arc length of that instant. Stance: flat, then
  // the heel rises about the pinned toe (forefoot rocker) until toe-off; swing: minimum jerk
  // from the toe-off pose to the next footprint, with clearance and the foot levelling out.
  for (int k = 0; k < 2; ++k) {
    const double offset = k == 0 ? 0.0 : 0.5;
    const double leg_phase = phi_total - offset;
    const double n = std::floor(leg_phase);
    const double psi = leg_phase - n;
    auto footprint_s = [&](double cycle_index) {
      return gait.speed * gait.cycle * (cycle_index + offset + mid_stance);
    };
    auto footprint = [&](double s_m) {
      return Eigen::Vector3d(origin + path.Position(s_m) +
                             Ry(path.Heading(s_m)) * body.RestInWorld(kAnkle[k]));
    };
    const double s0 = footprint_s(n);
    const double h0 = path.Heading(s0);
    const Eigen::Vector3d ankle_to_toe = body.J(kToe[k]) - body.J(kAnkle[k]);  // foot frame
    const Eigen::Vector3d toe = footprint(s0) + Ry(h0) * ankle_to_toe;
    // Heel raised by `pitch` about the planted toe: foot orientation and ankle position.
    auto rolled_foot = [&](double pitch) { return Eigen::Matrix3d(Ry(h0) * Rx(pitch)); };
    auto rolled_ankle = [&](double pitch) { return Eigen::Vector3d(toe - rolled_foot(pitch) * ankle_to_toe); };
    const double heel_off = kDutyFactor - kHeelRise;
    if (psi < heel_off) {  // flat and planted
      t.ankle[k] = footprint(s0);
      t.world_from_foot[k] = Ry(h0);
    } else if (psi < kDutyFactor) {  // heel rise, toe planted and the toes kept flat
      const double pitch = kToeOffPitch * MinimumJerk((psi - heel_off) / kHeelRise);
      t.ankle[k] = rolled_ankle(pitch);
      t.world_from_foot[k] = rolled_foot(pitch);
      t.local[kToe[k]] = Rx(-pitch);
    } else {  // swing
      const double s1 = footprint_s(n + 1.0);
      const double u = (psi - kDutyFactor) / (1.0 - kDutyFactor);
      const double m = MinimumJerk(u);
      t.ankle[k] = (1.0 - m) * rolled_ankle(kToeOffPitch) + m * footprint(s1);
      t.ankle[k].y() += kSwingClearance * body.leg * LiftProfile(u);
      // Pitch from toe-off back to flat, toes up (dorsiflexion) around mid swing.
      const double pitch = kToeOffPitch * (1.0 - m) - kSwingDorsiflexion * LiftProfile(u);
      t.world_from_foot[k] = Ry((1.0 - m) * h0 + m * path.Heading(s1)) * Rx(pitch);
      t.local[kToe[k]] = Rx(-kToeOffPitch * (1.0 - m));
    }
  }
  WalkUpperBody(phi, &t);
  return t;
}

// Standing still at rest height with both feet at their rest positions.
Targets StandingTargets(const Body& body) {
  Targets t;
  t.pelvis = body.Origin() + Eigen::Vector3d(0.0, body.j0.y() - body.sole_y, 0.0);
  for (int k = 0; k < 2; ++k) t.ankle[k] = body.Origin() + body.RestInWorld(kAnkle[k]);
  return t;
}

// Smooth 0 → 1 → 0 over one cycle.
double Raise(double time, double cycle) { return 0.5 * (1.0 - std::cos(2.0 * kPi * time / cycle)); }

Targets SquatTargets(const Body& body, double cycle, double time) {
  Targets t = StandingTargets(body);
  const double d = Raise(time, cycle);
  t.pelvis += Eigen::Vector3d(0.0, -0.36 * body.leg * d, -0.08 * body.leg * d);
  t.world_from_pelvis = Rx(20.0 * kDeg * d);  // trunk leans forward
  t.local[kSpine1] = Rx(8.0 * kDeg * d);
  t.local[kSpine2] = Rx(5.0 * kDeg * d);
  t.local[kNeck] = Rx(-12.0 * kDeg * d);      // keep the gaze roughly level
  t.local[kHead] = Rx(-10.0 * kDeg * d);
  // Arms from down at the sides to reaching forwards, for balance.
  t.local[kLeftShoulder] = SlerpMatrix(Rz(-kArmDown), Ry(-90.0 * kDeg), d);
  t.local[kRightShoulder] = SlerpMatrix(Rz(kArmDown), Ry(90.0 * kDeg), d);
  t.local[kLeftElbow] = Ry(-10.0 * kDeg);
  t.local[kRightElbow] = Ry(10.0 * kDeg);
  return t;  // feet stay flat (world_from_foot = I) and planted at rest
}

Targets ArmRaiseTargets(const Body& body, double cycle, double time) {
  Targets t = StandingTargets(body);
  const double d = Raise(time, cycle);
  // Elevation in the frontal plane: collar (shoulder girdle) 15°, glenohumeral 150°, from
  // 72° below horizontal to 90° above it.
  t.local[kLeftCollar] = Rz(15.0 * kDeg * d);
  t.local[kRightCollar] = Rz(-15.0 * kDeg * d);
  t.local[kLeftShoulder] = Rz(-kArmDown + (kArmDown + 75.0 * kDeg) * d);
  t.local[kRightShoulder] = Rz(kArmDown - (kArmDown + 75.0 * kDeg) * d);
  t.local[kLeftElbow] = Ry(-5.0 * kDeg);
  t.local[kRightElbow] = Ry(5.0 * kDeg);
  return t;
}

// 0 → 1 (minimum jerk) → held → 0 over one cycle: `stand` s at 0, `ramp` s up, `hold` s at 1,
// `ramp` s down, the rest of the cycle at 0.
double HoldProfile(double time, double cycle, double stand, double ramp, double hold) {
  const double u = time - cycle * std::floor(time / cycle);
  if (u < stand) return 0.0;
  if (u < stand + ramp) return MinimumJerk((u - stand) / ramp);
  if (u < stand + ramp + hold) return 1.0;
  if (u < stand + 2.0 * ramp + hold) return 1.0 - MinimumJerk((u - stand - ramp - hold) / ramp);
  return 0.0;
}

// crouch: the legs at hip flexion d·h, knee flexion d·κ (pelvis tilted d·tilt), the pelvis
// placed by forward kinematics so that both ankles stay at their rest positions (mean of the
// two legs; the IK then makes them exact), the trunk flexed (spine1 +35°), arms forward. d
// follows HoldProfile (phases scaled by cycle / 8 s); while held the pelvis sways (±1 cm
// sideways, ±0.5 cm fore-aft, ±1.5° roll, period cycle / 4), scaled by d.
Targets CrouchTargets(const Body& body, double cycle, double time) {
  Targets t = StandingTargets(body);
  const double scale = cycle / kDefaultCrouchCycle;
  const double d = HoldProfile(time, cycle, kCrouchStand * scale, kCrouchRamp * scale,
                               kCrouchHold * scale);
  const double s = std::sin(2.0 * kPi * time / (0.25 * cycle));
  const double c = std::cos(2.0 * kPi * time / (0.25 * cycle));
  const Eigen::Matrix3d pelvis_rot = Rx(kCrouchPelvisTilt * d) * Rz(1.5 * kDeg * d * s);
  const Eigen::Matrix3d thigh_rot = pelvis_rot * Rx(-kCrouchHipFlexion * d);
  const Eigen::Matrix3d shin_rot = thigh_rot * Rx(kCrouchKneeFlexion * d);
  Eigen::Vector3d pelvis = Eigen::Vector3d::Zero();
  for (int k = 0; k < 2; ++k) {
    const Eigen::Vector3d ankle_from_pelvis = pelvis_rot * (body.J(kHip[k]) - body.J(kPelvis)) +
                                              thigh_rot * (body.J(kKnee[k]) - body.J(kHip[k])) +
                                              shin_rot * (body.J(kAnkle[k]) - body.J(kKnee[k]));
    pelvis += 0.5 * (t.ankle[k] - ankle_from_pelvis);
  }
  t.pelvis = pelvis + d * Eigen::Vector3d(0.01 * s, 0.0, 0.005 * c);
  t.world_from_pelvis = pelvis_rot;
  t.local[kSpine1] = Rx(kCrouchSpine1 * d);
  t.local[kSpine2] = Rx(5.0 * kDeg * d) * Rz(-0.5 * kDeg * d * s);
  t.local[kNeck] = Rx(-20.0 * kDeg * d);  // the gaze stays roughly level
  t.local[kHead] = Rx(-15.0 * kDeg * d);
  t.local[kLeftShoulder] = SlerpMatrix(Rz(-kArmDown), Ry(-60.0 * kDeg) * Rz(-30.0 * kDeg), d);
  t.local[kRightShoulder] = SlerpMatrix(Rz(kArmDown), Ry(60.0 * kDeg) * Rz(30.0 * kDeg), d);
  t.local[kLeftElbow] = Ry(-(10.0 + 20.0 * d) * kDeg);
  t.local[kRightElbow] = Ry((10.0 + 20.0 * d) * kDeg);
  return t;  // feet flat and planted at rest
}

// kneel: kneeling on both knees from the first frame on (no transition: a capture's calibration
// blend goes from the T-pose straight into it): thighs vertical, knees kKneelKneeHeight above
// the floor, shins back (knee flexion 105°), feet on their toes; the trunk upright with arms
// down. A slow sway (period cycle / 2): pelvis ±1 cm sideways, spine roll ±2°, head ±3° yaw.
Targets KneelTargets(const Body& body, double cycle, double time) {
  Targets t;
  const double s = std::sin(2.0 * kPi * time / (0.5 * cycle));
  const double c = std::cos(2.0 * kPi * time / (0.5 * cycle));
  const double pelvis_y = kKneelKneeHeight - 0.5 * (body.J(kLeftKnee).y() + body.J(kRightKnee).y()) +
                          body.j0.y();
  t.pelvis = body.Origin() + Eigen::Vector3d(0.01 * s, pelvis_y, 0.0);
  t.world_from_pelvis = Rz(1.0 * kDeg * s);
  const Eigen::Matrix3d shin_rot = Rx(kKneelKneeFlexion);
  for (int k = 0; k < 2; ++k) {
    const Eigen::Vector3d knee = t.pelvis + t.world_from_pelvis * (body.J(kKnee[k]) - body.J(kPelvis));
    t.ankle[k] = knee + shin_rot * (body.J(kAnkle[k]) - body.J(kKnee[k]));
    t.world_from_foot[k] = shin_rot * Rx(-10.0 * kDeg);  // ankle 10° plantarflexed
    t.local[kToe[k]] = Rx(-35.0 * kDeg);                   // toes bent on the floor
  }
  for (int j : {kSpine1, kSpine2, kSpine3}) t.local[j] = Rz(-(1.0 + 2.0 * s) / 3.0 * kDeg);
  t.local[kHead] = Ry(3.0 * kDeg * c);
  t.local[kLeftShoulder] = Rz(-kArmDown + 5.0 * kDeg);
  t.local[kRightShoulder] = Rz(kArmDown - 5.0 * kDeg);
  t.local[kLeftElbow] = Ry(-15.0 * kDeg);
  t.local[kRightElbow] = Ry(15.0 * kDeg);
  return t;
}

// arms_overhead: standing with both arms held overhead from the first frame on (the end pose
// of arm_raise: collar 15°, shoulders 75° above horizontal, in the frontal plane), swaying
// slowly: arms ±4° fore-aft, trunk ±2° side bend (period cycle / 2). The pelvis stays put: a
// sideways shift would take the straight legs through full extension, where the knee IK is
// not smooth.
Targets ArmsOverheadTargets(const Body& body, double cycle, double time) {
  Targets t = StandingTargets(body);
  const double s = std::sin(2.0 * kPi * time / (0.5 * cycle));
  const double c = std::cos(2.0 * kPi * time / (0.5 * cycle));
  for (int j : {kSpine1, kSpine2, kSpine3}) t.local[j] = Rz(-2.0 / 3.0 * kDeg * s);
  t.local[kLeftCollar] = Rz(15.0 * kDeg);
  t.local[kRightCollar] = Rz(-15.0 * kDeg);
  t.local[kLeftShoulder] = Rx(4.0 * kDeg * c) * Rz(75.0 * kDeg);
  t.local[kRightShoulder] = Rx(-4.0 * kDeg * c) * Rz(-75.0 * kDeg);
  t.local[kLeftElbow] = Ry(-5.0 * kDeg);
  t.local[kRightElbow] = Ry(5.0 * kDeg);
  return t;
}

void CheckName(const std::string& name) {
  const std::vector<std::string> names = BuiltinMotionNames();
  if (std::find(names.begin(), names.end(), name) != names.end()) return;
  std::string list;
  for (const std::string& n : names) list += (list.empty() ? "" : ", ") + n;
  throw Error(StrCat("unknown built-in motion '", name, "' (known: ", list, ")"));
}

}  // namespace

bool BuiltinMotionOptions::Check() const {
  if (rest_joints.rows() != 0 && (rest_joints.rows() != kSmplNumJoints || !rest_joints.allFinite())) {
    return false;
  }
  return std::isfinite(sole_y) && std::isfinite(cycle_seconds) && cycle_seconds >= 0.0;
}

std::vector<std::string> BuiltinMotionNames() {
  return {"walk", "turn", "squat", "arm_raise", "crouch", "kneel", "arms_overhead"};
}

double BuiltinMotionCycle(const std::string& name, const BuiltinMotionOptions& options) {
  CheckName(name);
  const double c = options.cycle_seconds;
  if (name == "walk") return c > 0.0 ? c : kDefaultGaitCycle;
  if (name == "turn") return kGaitCyclesPerCircle * (c > 0.0 ? c : kDefaultGaitCycle);
  if (name == "squat") return c > 0.0 ? c : kDefaultSquatCycle;
  if (name == "crouch") return c > 0.0 ? c : kDefaultCrouchCycle;
  if (name == "kneel") return c > 0.0 ? c : kDefaultKneelCycle;
  if (name == "arms_overhead") return c > 0.0 ? c : kDefaultOverheadCycle;
  return c > 0.0 ? c : kDefaultArmRaiseCycle;
}

Motion MakeBuiltinMotion(const std::string& name, double fps, double seconds,
                         const BuiltinMotionOptions& options) {
  CheckName(name);
  VIPCAP_CHECK(options.Check(), "invalid BuiltinMotionOptions (rest_joints must be empty or "
                                "24×3 finite, cycle_seconds >= 0)");
  VIPCAP_CHECK(std::isfinite(fps) && fps > 0.0, "fps must be > 0, got ", fps);
  VIPCAP_CHECK(std::isfinite(seconds) && seconds >= 0.0, "seconds must be >= 0, got ", seconds);
  const Body body = MakeBody(options);
  const int frames = std::max(1, static_cast<int>(std::lround(seconds * fps)));
  Motion motion;
  motion.fps = fps;
  motion.source = "builtin:" + name;
  motion.poses.resize(frames, kSmplNumPoseParams);
  motion.trans.resize(frames, 3);

  const double cycle = BuiltinMotionCycle(name, options);
  Gait gait;
  Path path;
  if (name == "walk" || name == "turn") {
    gait = MakeGait(body, name == "walk" ? cycle : cycle / kGaitCyclesPerCircle);
    if (name == "turn") path.radius = gait.speed * cycle / (2.0 * kPi);
  }
  for (int i = 0; i < frames; ++i) {
    const double time = i / fps;
    Targets targets;
    if (name == "walk" || name == "turn") {
      targets = WalkTargets(body, gait, path, time);
    } else if (name == "squat") {
      targets = SquatTargets(body, cycle, time);
    } else if (name == "crouch") {
      targets = CrouchTargets(body, cycle, time);
    } else if (name == "kneel") {
      targets = KneelTargets(body, cycle, time);
    } else if (name == "arms_overhead") {
      targets = ArmsOverheadTargets(body, cycle, time);
    } else {
      targets = ArmRaiseTargets(body, cycle, time);
    }
    WriteFrame(body, targets, i, &motion);
  }
  return motion;
}

}  // namespace vipcap
