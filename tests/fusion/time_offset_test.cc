// Tests for fusion/time_offset.h on constructed signals: limbs rotating by smooth, non-periodic
// random rotations (sums of sinusoids at random frequencies), seen by an IMU at 60 Hz (through a
// random fixed frame and mounting, which the angular speed must not depend on) and by a 30 Hz
// "camera" as 2D segments (orthographic projection of the limb), with a known offset.
#include "fusion/time_offset.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "body/body_model.h"
#include "core/error.h"
#include "core/rotation.h"

namespace vipcap {
namespace {

constexpr double kImuRate = 60.0;
constexpr double kVideoRate = 30.0;
constexpr double kQuarterFrame = 0.25 / kVideoRate;

Eigen::Matrix3d RandomRotationMatrix(std::mt19937* rng) {
  std::normal_distribution<double> n(0.0, 1.0);
  Eigen::Quaterniond q(n(*rng), n(*rng), n(*rng), n(*rng));
  return q.normalized().toRotationMatrix();
}

// world_from_limb(t) = Exp(a(t)), a(t) = Σ_j amp_j ⊙ sin(2π f_j t + p_j), kTerms terms with
// random frequencies in [0.15, 2] Hz (so not periodic over the test span); the twist about the
// limb's own axis (x) is 0.3 × the swing, as for forearms and shanks. planar: only a_z (the limb
// turns in the image plane, so the 2D angle rate equals the 3D angular speed).
constexpr int kTerms = 10;
class LimbMotion {
 public:
  LimbMotion(uint32_t seed, bool planar, double amplitude_rad = 0.6) : planar_(planar) {
    std::mt19937 rng(seed);
    std::uniform_real_distribution<double> f(0.15, 2.0), p(0.0, 2.0 * M_PI), a(0.5, 1.0);
    for (int j = 0; j < kTerms; ++j) {
      terms_.push_back({Eigen::Vector3d(0.3 * a(rng), a(rng), a(rng)) * amplitude_rad /
                            std::sqrt(kTerms),
                        Eigen::Vector3d(f(rng), f(rng), f(rng)),
                        Eigen::Vector3d(p(rng), p(rng), p(rng))});
    }
  }
  Eigen::Matrix3d WorldFromLimb(double t) const {
    Eigen::Vector3d a = Eigen::Vector3d::Zero();
    for (const Term& term : terms_) {
      for (int c = 0; c < 3; ++c) {
        a[c] += term.amp[c] * std::sin(2.0 * M_PI * term.freq[c] * t + term.phase[c]);
      }
    }
    if (planar_) a.head<2>().setZero();
    return ExpSO3(a);
  }

 private:
  struct Term {
    Eigen::Vector3d amp, freq, phase;
  };
  bool planar_;
  std::vector<Term> terms_;
};

// IMU signal of a sensor on `bone` moving with `motion`: fixed_from_sensor = C · R(t) · S with
// random C, S, plus white orientation noise (deg per axis), over [0, seconds].
LimbImuSignal MakeImu(const LimbMotion& motion, int bone, double seconds, uint32_t seed,
                      double noise_deg = 0.0) {
  std::mt19937 rng(seed);
  const Eigen::Matrix3d C = RandomRotationMatrix(&rng), S = RandomRotationMatrix(&rng);
  std::normal_distribution<double> n(0.0, noise_deg * M_PI / 180.0);
  LimbImuSignal s;
  s.name = "imu" + std::to_string(bone);
  s.bone = bone;
  const int samples = static_cast<int>(std::round(seconds * kImuRate)) + 1;
  for (int k = 0; k < samples; ++k) {
    const double t = k / kImuRate;
    const Eigen::Matrix3d R =
        C * motion.WorldFromLimb(t) * S * ExpSO3(Eigen::Vector3d(n(rng), n(rng), n(rng)));
    s.time_s.push_back(t);
    s.fixed_from_sensor.push_back(Eigen::Quaterniond(R).normalized());
    s.valid.push_back(true);
  }
  return s;
}

// 2D keypoints at video frames [first, last]: for each (bone, motion), the proximal joint at a
// fixed pixel and the distal one 40 px along the limb's x axis projected orthographically
// (image x = world x, image y = world y), plus Gaussian pixel noise. Frame f is at IMU-clock time
// offset + f / kVideoRate.
struct LimbSpec {
  int bone;
  const LimbMotion* motion;
};
KeypointTrack MakeTrack(const std::vector<LimbSpec>& limbs, double offset_s, int first, int last,
                        uint32_t seed, double noise_px = 0.0, int wearer = -1) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> n(0.0, noise_px);
  KeypointTrack track;
  track.wearer = wearer;
  for (int f = first; f <= last; ++f) {
    TrackKeypoints k = TrackKeypoints::Zero(kSmplNumJoints, 3);
    const double t = offset_s + f / kVideoRate;
    for (size_t l = 0; l < limbs.size(); ++l) {
      int proximal, distal;
      EXPECT_TRUE(LimbSegmentOfBone(limbs[l].bone, &proximal, &distal));
      const Eigen::Vector2d base(100.0 + 60.0 * l, 120.0);
      const Eigen::Vector3d v = limbs[l].motion->WorldFromLimb(t) * Eigen::Vector3d(40, 0, 0);
      k.row(proximal) << base.x() + n(rng), base.y() + n(rng), 0.9;
      k.row(distal) << base.x() + v.x() + n(rng), base.y() + v.y() + n(rng), 0.9;
    }
    track.frames.push_back(f);
    track.keypoints.push_back(k);
  }
  return track;
}

TEST(TimeOffset, LimbSegments) {
  int p = -1, d = -1;
  ASSERT_TRUE(LimbSegmentOfBone(kLeftElbow, &p, &d));
  EXPECT_EQ(p, kLeftElbow);
  EXPECT_EQ(d, kLeftWrist);
  ASSERT_TRUE(LimbSegmentOfBone(kRightKnee, &p, &d));
  EXPECT_EQ(d, kRightAnkle);
  ASSERT_TRUE(LimbSegmentOfBone(kLeftShoulder, &p, &d));
  EXPECT_EQ(d, kLeftElbow);
  ASSERT_TRUE(LimbSegmentOfBone(kRightHip, &p, &d));
  EXPECT_EQ(d, kRightKnee);
  EXPECT_FALSE(LimbSegmentOfBone(kHead, &p, &d));
  EXPECT_FALSE(LimbSegmentOfBone(kPelvis, &p, &d));
  EXPECT_FALSE(LimbSegmentOfBone(-1, &p, &d));
}

// Constant rotation rate ω about a fixed axis: angle(q(t)⁻¹ q(t + d)) / d = |ω| exactly, in any
// fixed frame; masked samples and times outside the recording give NaN.
TEST(TimeOffset, ImuAngularSpeedOfConstantRotation) {
  std::mt19937 rng(3);
  const Eigen::Matrix3d C = RandomRotationMatrix(&rng);
  const Eigen::Vector3d axis = Eigen::Vector3d(1, 2, -0.5).normalized();
  const double omega = 2.0;  // rad/s
  LimbImuSignal s;
  s.bone = kLeftElbow;
  for (int k = 0; k <= 120; ++k) {
    const double t = k / kImuRate;
    s.time_s.push_back(t);
    s.fixed_from_sensor.push_back(Eigen::Quaterniond(C * ExpSO3(Eigen::Vector3d(omega * t * axis))));
    s.valid.push_back(k != 60);
  }
  const std::vector<double> speed =
      ImuAngularSpeed(s, {0.1, 0.5337, 0.99, 1.95, 1.99, -0.1}, 1.0 / kVideoRate, 0.1);
  EXPECT_NEAR(speed[0], omega, 1e-9);
  EXPECT_NEAR(speed[1], omega, 1e-9);  // between samples: slerp keeps a constant rate
  EXPECT_TRUE(std::isnan(speed[2]));   // [0.99, 1.023] touches masked sample 60 (t = 1)
  EXPECT_NEAR(speed[3], omega, 1e-9);
  EXPECT_TRUE(std::isnan(speed[4]));   // t + d > 2 s, past the last sample
  EXPECT_TRUE(std::isnan(speed[5]));   // before the first
}

// A segment turning at 1.5 rad/s in the image (through ±π) reads 1.5 rad/s as angle rate (and
// its chord rate as direction speed); a missing keypoint
// or a too short segment gives NaN; span 2 pairs frame f with f + 2; gaps pair nothing.
TEST(TimeOffset, VideoAngularSpeedOfTurningSegment) {
  KeypointTrack track;
  const double rate = 1.5;
  for (int f : {0, 1, 2, 3, 4, 5, 6, 8, 9}) {
    TrackKeypoints k = TrackKeypoints::Zero(kSmplNumJoints, 3);
    const double phi = 3.0 + rate * f / kVideoRate;  // crosses π at f = 3
    k.row(kLeftKnee) << 50, 50, 1.0;
    k.row(kLeftAnkle) << 50 + 30 * std::cos(phi), 50 + 30 * std::sin(phi), 1.0;
    if (f == 5) k(kLeftAnkle, 2) = 0.0;   // missing
    if (f == 9) k(kLeftAnkle, 2) = 0.1;   // low confidence
    track.frames.push_back(f);
    track.keypoints.push_back(k);
  }
  TimeOffsetOptions options;
  options.rate_span_s = 0.0;  // one frame
  std::vector<int> frames;
  // Direction speed: chord of the 30 px circle over one frame / (Δt · 30 px).
  std::vector<double> speed = VideoAngularSpeed(track, kLeftKnee, kVideoRate, options, &frames);
  ASSERT_EQ(frames, (std::vector<int>{0, 1, 2, 3, 4, 5, 8}));
  const double chord_rate = 2.0 * std::sin(rate / kVideoRate / 2.0) * kVideoRate;
  for (int i : {0, 1, 2, 3}) EXPECT_NEAR(speed[i], chord_rate, 1e-9) << i;
  EXPECT_TRUE(std::isnan(speed[4]));
  options.image_signal = ImageLimbSignal::kAngleRate;
  speed = VideoAngularSpeed(track, kLeftKnee, kVideoRate, options, &frames);
  ASSERT_EQ(frames, (std::vector<int>{0, 1, 2, 3, 4, 5, 8}));
  for (int i : {0, 1, 2, 3}) EXPECT_NEAR(speed[i], rate, 1e-9) << i;
  EXPECT_TRUE(std::isnan(speed[4]));  // 4 → 5: 5 missing
  EXPECT_TRUE(std::isnan(speed[5]));  // 5 → 6
  EXPECT_TRUE(std::isnan(speed[6]));  // 8 → 9: 9 below min_confidence
  options.rate_span_s = 2.0 / kVideoRate;
  speed = VideoAngularSpeed(track, kLeftKnee, kVideoRate, options, &frames);
  ASSERT_EQ(frames, (std::vector<int>{0, 1, 2, 3, 4, 6}));
  EXPECT_NEAR(speed[0], rate, 1e-9);
  EXPECT_TRUE(std::isnan(speed[3]));  // 3 → 5
  options.min_segment_px = 31.0;      // every segment is 30 px long
  speed = VideoAngularSpeed(track, kLeftKnee, kVideoRate, options, &frames);
  for (double s : speed) EXPECT_TRUE(std::isnan(s));
}

// Integer, fractional and negative shifts (in IMU samples: 30, 22.2, −48.74, 0) of a planar limb
// with pixel and orientation noise are recovered within a quarter video frame.
TEST(TimeOffset, RecoversKnownShifts) {
  const LimbMotion motion(11, /*planar=*/true);
  const std::vector<LimbImuSignal> limbs = {MakeImu(motion, kLeftElbow, 20.0, 1, 0.6)};
  for (double offset : {0.5, 0.37, -0.8123, 0.0}) {
    SCOPED_TRACE(offset);
    const int first = offset < 0 ? static_cast<int>(std::ceil(-offset * kVideoRate)) : 0;
    const int last = static_cast<int>((18.0 - std::max(offset, 0.0)) * kVideoRate);
    const std::vector<KeypointTrack> tracks = {
        MakeTrack({{kLeftElbow, &motion}}, offset, first, last, 2, 1.5, 0)};
    const TimeOffsetResult r = EstimateTimeOffset({{"p", limbs}}, tracks, kVideoRate);
    ASSERT_TRUE(r.combined.ok) << r.combined.BriefReport();
    EXPECT_NEAR(r.combined.offset_s, offset, kQuarterFrame);
    EXPECT_GT(r.combined.peak_correlation, 0.8);
    EXPECT_LT(r.combined.second_peak_ratio, 0.9);
    EXPECT_EQ(r.combined.pairs_used, 1);
    ASSERT_EQ(r.wearers.size(), 1u);
    EXPECT_TRUE(r.wearers[0].ok);
    EXPECT_DOUBLE_EQ(r.wearers[0].offset_s, r.combined.offset_s);
    // The grid is the IMU period over ±2 s.
    ASSERT_EQ(r.candidate_offsets_s.size(), 241u);
    EXPECT_NEAR(r.candidate_offsets_s[1] - r.candidate_offsets_s[0], 1.0 / kImuRate, 1e-12);
  }
}

// Limbs rotating in 3D (the image sees a projection, not |ω|), two limbs combined, realistic
// noise: still within a quarter frame, and both limbs are used.
TEST(TimeOffset, RecoversShiftFromProjected3dRotation) {
  const LimbMotion arm(21, false), leg(22, false);
  const std::vector<LimbImuSignal> limbs = {MakeImu(arm, kRightElbow, 15.0, 3, 0.6),
                                            MakeImu(leg, kLeftKnee, 15.0, 4, 0.6)};
  const double offset = 0.2371;
  const std::vector<KeypointTrack> tracks = {
      MakeTrack({{kRightElbow, &arm}, {kLeftKnee, &leg}}, offset, 0, 400, 5, 1.5, 0)};
  const TimeOffsetResult r = EstimateTimeOffset({{"p", limbs}}, tracks, kVideoRate);
  ASSERT_TRUE(r.combined.ok) << r.combined.BriefReport();
  EXPECT_NEAR(r.combined.offset_s, offset, kQuarterFrame);
  EXPECT_EQ(r.combined.pairs_used, 2);
  EXPECT_GT(r.combined.peak_correlation, 0.4);
}

// (Planar limb, so that the tolerance measures the masking, not the projection.) Masked IMU
// samples (dropouts) and unusable keypoints (missing, low confidence, too short)
// change nothing when their values are replaced by garbage: they are never read. And the offset
// is still found.
TEST(TimeOffset, MaskedSamplesAreIgnored) {
  const LimbMotion motion(31, true);
  LimbImuSignal imu = MakeImu(motion, kLeftElbow, 15.0, 6, 0.6);
  const double offset = 0.61;
  KeypointTrack track = MakeTrack({{kLeftElbow, &motion}}, offset, 0, 400, 7, 1.5, 0);
  std::mt19937 rng(8);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  // Dropouts: runs of 1–10 samples, ~5 % of the recording.
  for (int k = 0; k < static_cast<int>(imu.valid.size()); ++k) {
    if (u(rng) < 0.01) {
      const int len = 1 + static_cast<int>(u(rng) * 10);
      for (int j = k; j < std::min<int>(k + len, imu.valid.size()); ++j) imu.valid[j] = false;
      k += len;
    }
  }
  // Keypoints: 5 % missing (conf 0), 5 % low confidence, and 5 % of the frames not in the track.
  KeypointTrack masked;
  masked.wearer = 0;
  for (size_t i = 0; i < track.frames.size(); ++i) {
    if (u(rng) < 0.05) continue;  // not in the track
    TrackKeypoints k = track.keypoints[i];
    const double x = u(rng);
    if (x < 0.05) k(kLeftWrist, 2) = 0.0;
    else if (x < 0.1) k(kLeftElbow, 2) = 0.25;
    masked.frames.push_back(track.frames[i]);
    masked.keypoints.push_back(k);
  }
  const TimeOffsetResult clean = EstimateTimeOffset({{"p", {imu}}}, {masked}, kVideoRate);
  ASSERT_TRUE(clean.combined.ok) << clean.combined.BriefReport();
  EXPECT_NEAR(clean.combined.offset_s, offset, kQuarterFrame);
  // Garbage in every masked value.
  LimbImuSignal garbage_imu = imu;
  for (size_t k = 0; k < imu.valid.size(); ++k) {
    if (!imu.valid[k]) garbage_imu.fixed_from_sensor[k] = Eigen::Quaterniond(0.1, 7, -3, 2);
  }
  KeypointTrack garbage_track = masked;
  for (TrackKeypoints& k : garbage_track.keypoints) {
    for (int j = 0; j < k.rows(); ++j) {
      if (!(k(j, 2) > 0.3)) k.row(j).head<2>() << 1e6, -1e6;
    }
  }
  const TimeOffsetResult g = EstimateTimeOffset({{"p", {garbage_imu}}}, {garbage_track}, kVideoRate);
  EXPECT_EQ(g.combined.offset_s, clean.combined.offset_s);
  EXPECT_EQ(g.combined.peak_correlation, clean.combined.peak_correlation);
  EXPECT_EQ(g.combined.samples_used, clean.combined.samples_used);
  EXPECT_LT(clean.combined.samples_used, 400);  // the masks did remove samples
}

// No motion at all, or too few frames: ok = false with a reason, no exception.
TEST(TimeOffset, FlatOrShortSignalFails) {
  const LimbMotion still(41, false, /*amplitude_rad=*/0.0);
  const std::vector<LimbImuSignal> limbs = {MakeImu(still, kLeftElbow, 10.0, 9)};
  const TimeOffsetResult flat = EstimateTimeOffset(
      {{"p", limbs}}, {MakeTrack({{kLeftElbow, &still}}, 0.3, 0, 200, 10, 0.0, 0)}, kVideoRate);
  EXPECT_FALSE(flat.combined.ok);
  EXPECT_NE(flat.combined.reason.find("too little valid signal"), std::string::npos)
      << flat.combined.reason;
  EXPECT_TRUE(std::isnan(flat.combined.offset_s));
  EXPECT_FALSE(flat.wearers[0].ok);

  const LimbMotion motion(42, true);
  const std::vector<LimbImuSignal> moving = {MakeImu(motion, kLeftElbow, 10.0, 11)};
  const TimeOffsetResult short_track = EstimateTimeOffset(
      {{"p", moving}}, {MakeTrack({{kLeftElbow, &motion}}, 0.3, 0, 20, 12, 0.0, 0)}, kVideoRate);
  EXPECT_FALSE(short_track.combined.ok);
  EXPECT_EQ(short_track.track_wearer[0], -1);  // fewer than min_track_samples: ignored
  EXPECT_NE(short_track.combined.reason.find("too little valid signal"), std::string::npos);

  const TimeOffsetResult nothing = EstimateTimeOffset({{"p", moving}}, {}, kVideoRate);
  EXPECT_FALSE(nothing.combined.ok);
  EXPECT_FALSE(nothing.combined.reason.empty());
}

// A periodic motion (period 1 s, so |ω| repeats every 0.5 s) is ambiguous within ±2 s.
TEST(TimeOffset, PeriodicMotionIsAmbiguous) {
  LimbImuSignal imu;
  imu.bone = kLeftElbow;
  for (int k = 0; k <= 600; ++k) {
    const double t = k / kImuRate;
    imu.time_s.push_back(t);
    imu.fixed_from_sensor.push_back(Eigen::Quaterniond(
        ExpSO3(Eigen::Vector3d(0, 0, 0.8 * std::sin(2 * M_PI * t)))));
    imu.valid.push_back(true);
  }
  KeypointTrack track;
  track.wearer = 0;
  for (int f = 0; f <= 240; ++f) {
    const double phi = 0.8 * std::sin(2 * M_PI * (0.3 + f / kVideoRate));
    TrackKeypoints k = TrackKeypoints::Zero(kSmplNumJoints, 3);
    k.row(kLeftElbow) << 100, 100, 1;
    k.row(kLeftWrist) << 100 + 40 * std::cos(phi), 100 + 40 * std::sin(phi), 1;
    track.frames.push_back(f);
    track.keypoints.push_back(k);
  }
  const TimeOffsetResult r = EstimateTimeOffset({{"p", {imu}}}, {track}, kVideoRate);
  EXPECT_FALSE(r.combined.ok);
  EXPECT_GT(r.combined.second_peak_ratio, 0.95);
  EXPECT_NE(r.combined.reason.find("ambiguous"), std::string::npos) << r.combined.reason;
}

// Before association: tracklets of unknown wearer, scored against every wearer. Wearer 1 does
// wearer 0's motion 0.5 s later (as synthetic captures do), so each wearer's tracklets also fit
// the other wearer at offset ± 0.5 s; a bystander moves on its own. Only the true offset lets
// every tracklet find its wearer: the combined peak is there, each tracklet is given to its
// own wearer, and each wearer's own estimate agrees.
TEST(TimeOffset, TrackletsOfUnknownWearer) {
  const LimbMotion arm(51, false), leg(52, false), by_arm(53, false), by_leg(54, false);
  const double offset = 0.43;
  const double seconds = 16.0;
  // IMUs of wearer 1: LimbMotion at t + 0.5, built by sampling a shifted clock.
  auto shifted_imu = [&](const LimbMotion& m, int bone, uint32_t seed) {
    LimbImuSignal s = MakeImu(m, bone, seconds + 0.5, seed, 0.6);
    // Drop the first 0.5 s (30 samples) and re-time: sample k now holds R(k/60 + 0.5).
    LimbImuSignal out;
    out.name = s.name;
    out.bone = bone;
    for (size_t k = 30; k < s.time_s.size(); ++k) {
      out.time_s.push_back(s.time_s[k] - 0.5);
      out.fixed_from_sensor.push_back(s.fixed_from_sensor[k]);
      out.valid.push_back(true);
    }
    return out;
  };
  const TimeOffsetWearer w0{"w0", {MakeImu(arm, kLeftElbow, seconds, 61, 0.6),
                                   MakeImu(leg, kRightKnee, seconds, 62, 0.6)}};
  const TimeOffsetWearer w1{"w1", {shifted_imu(arm, kLeftElbow, 63),
                                   shifted_imu(leg, kRightKnee, 64)}};
  // Tracks: wearer 0 in three tracklets, wearer 1 (video times +0.5 s) in two, a bystander.
  std::vector<KeypointTrack> tracks;
  std::vector<int> truth;
  const std::vector<LimbSpec> spec = {{kLeftElbow, &arm}, {kRightKnee, &leg}};
  for (auto [a, b] : {std::pair{0, 120}, std::pair{125, 260}, std::pair{265, 400}}) {
    tracks.push_back(MakeTrack(spec, offset, a, b, 70 + a, 1.5));
    truth.push_back(0);
  }
  for (auto [a, b] : {std::pair{10, 200}, std::pair{205, 400}}) {
    tracks.push_back(MakeTrack(spec, offset + 0.5, a, b, 80 + a, 1.5));
    truth.push_back(1);
  }
  tracks.push_back(MakeTrack({{kLeftElbow, &by_arm}, {kRightKnee, &by_leg}}, offset, 0, 400, 90,
                             1.5));
  const TimeOffsetResult r = EstimateTimeOffset({w0, w1}, tracks, kVideoRate);
  ASSERT_TRUE(r.combined.ok) << r.combined.BriefReport();
  EXPECT_NEAR(r.combined.offset_s, offset, kQuarterFrame);
  for (size_t k = 0; k < truth.size(); ++k) EXPECT_EQ(r.track_wearer[k], truth[k]) << k;
  ASSERT_EQ(r.wearers.size(), 2u);
  for (int w = 0; w < 2; ++w) {
    EXPECT_TRUE(r.wearers[w].ok) << r.wearers[w].BriefReport();
    EXPECT_NEAR(r.wearers[w].offset_s, offset, kQuarterFrame);
  }
  // Wearer 0's tracklets alone, against wearer 0 alone, peak at the truth too; against wearer 1
  // alone, 0.5 s earlier (the confusion the shared offset resolves).
  std::vector<KeypointTrack> own(tracks.begin(), tracks.begin() + 3);
  const TimeOffsetResult other = EstimateTimeOffset({w1}, own, kVideoRate);
  ASSERT_TRUE(std::isfinite(other.combined.offset_s));
  EXPECT_NEAR(other.combined.offset_s, offset - 0.5, kQuarterFrame);
}

// A known wearer and the same track of unknown wearer give the same estimate for one wearer.
TEST(TimeOffset, KnownAndUnknownWearerAgreeForOneWearer) {
  const LimbMotion motion(71, false);
  const std::vector<LimbImuSignal> limbs = {MakeImu(motion, kLeftKnee, 12.0, 13, 0.6)};
  KeypointTrack track = MakeTrack({{kLeftKnee, &motion}}, 0.2, 0, 300, 14, 1.5, 0);
  const TimeOffsetResult known = EstimateTimeOffset({{"p", limbs}}, {track}, kVideoRate);
  track.wearer = -1;
  const TimeOffsetResult unknown = EstimateTimeOffset({{"p", limbs}}, {track}, kVideoRate);
  ASSERT_TRUE(known.combined.ok);
  EXPECT_EQ(known.combined.offset_s, unknown.combined.offset_s);
  EXPECT_EQ(unknown.track_wearer[0], 0);
}

// 3D limb rotations seen through a projection: the video signal is only correlated with |ω|,
// so a single limb over 13 s has a random offset error of a few ms. Over 20 seeds with realistic
// noise (0.6° orientation noise per axis, 1.5 px keypoint noise), the RMS error of the default
// signal is below a quarter frame and every estimate succeeds.
TEST(TimeOffset, ProjectedRotationErrorOverSeeds) {
  double sum2 = 0.0;
  int n = 0;
  for (uint32_t seed = 100; seed < 120; ++seed) {
    const LimbMotion arm(seed, false);
    const double offset = 0.43;
    const TimeOffsetWearer w{"w", {MakeImu(arm, kLeftElbow, 16, seed + 1000, 0.6)}};
    const KeypointTrack t = MakeTrack({{kLeftElbow, &arm}}, offset, 0, 400, seed + 2000, 1.5, 0);
    const TimeOffsetResult r = EstimateTimeOffset({w}, {t}, kVideoRate);
    EXPECT_TRUE(r.combined.ok) << seed << ": " << r.combined.BriefReport();
    if (!r.combined.ok) continue;
    sum2 += std::pow(r.combined.offset_s - offset, 2);
    ++n;
  }
  ASSERT_GT(n, 0);
  EXPECT_LT(std::sqrt(sum2 / n), kQuarterFrame);
}

TEST(TimeOffset, OptionsCheck) {
  std::string problem;
  EXPECT_TRUE(TimeOffsetOptions().Check(&problem)) << problem;
  auto bad = [](auto mutate, const std::string& key) {
    TimeOffsetOptions o;
    mutate(&o);
    std::string why;
    EXPECT_FALSE(o.Check(&why)) << key;
    EXPECT_NE(why.find(key), std::string::npos) << why;
  };
  bad([](TimeOffsetOptions* o) { o->search_max_s = o->search_min_s; }, "search_min_s");
  bad([](TimeOffsetOptions* o) { o->step_s = -1; }, "step_s");
  bad([](TimeOffsetOptions* o) { o->rate_span_s = -0.1; }, "rate_span_s");
  bad([](TimeOffsetOptions* o) { o->min_confidence = -0.1; }, "min_confidence");
  bad([](TimeOffsetOptions* o) { o->min_segment_px = NAN; }, "min_segment_px");
  bad([](TimeOffsetOptions* o) { o->max_imu_gap_s = 0; }, "max_imu_gap_s");
  bad([](TimeOffsetOptions* o) { o->min_pair_samples = 2; }, "min_pair_samples");
  bad([](TimeOffsetOptions* o) { o->min_total_samples = 0; }, "min_total_samples");
  bad([](TimeOffsetOptions* o) { o->peak_exclusion_s = -1; }, "peak_exclusion_s");
  bad([](TimeOffsetOptions* o) { o->max_second_peak_ratio = -1; }, "max_second_peak_ratio");
  TimeOffsetOptions o;
  o.rate_span_s = -1.0;
  EXPECT_THROW(EstimateTimeOffset({}, {}, kVideoRate, o), Error);
  EXPECT_THROW(EstimateTimeOffset({}, {}, 0.0), Error);
  KeypointTrack t;
  t.wearer = 3;
  EXPECT_THROW(EstimateTimeOffset({}, {t}, kVideoRate), Error);
  LimbImuSignal head;
  head.bone = kHead;
  EXPECT_THROW(EstimateTimeOffset({{"p", {head}}}, {}, kVideoRate), Error);
}

}  // namespace
}  // namespace vipcap
