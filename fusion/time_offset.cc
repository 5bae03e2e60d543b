#include "fusion/time_offset.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>

#include "body/body_model.h"
#include "core/error.h"

namespace vipcap {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kTwoPi = 6.283185307179586476925;

// Angle of a⁻¹ b (rad, in [0, π]).
double RelativeAngle(const Eigen::Quaterniond& a, const Eigen::Quaterniond& b) {
  const Eigen::Quaterniond d = a.conjugate() * b;
  return 2.0 * std::atan2(d.vec().norm(), std::abs(d.w()));
}

void CheckSignal(const LimbImuSignal& s) {
  const size_t n = s.time_s.size();
  VIPCAP_CHECK(s.fixed_from_sensor.size() == n && s.valid.size() == n, "limb signal '", s.name,
               "': ", n, " times, ", s.fixed_from_sensor.size(), " orientations, ", s.valid.size(),
               " mask entries");
  for (size_t k = 1; k < n; ++k) {
    VIPCAP_CHECK(s.time_s[k] > s.time_s[k - 1], "limb signal '", s.name,
                 "': times not strictly increasing at sample ", k);
  }
  int proximal, distal;
  VIPCAP_CHECK(LimbSegmentOfBone(s.bone, &proximal, &distal), "limb signal '", s.name,
               "': bone ", s.bone, " is not a limb bone (hip, knee, shoulder, elbow)");
}

// Slerped orientation at t; false outside the samples, in an interval with a masked end or one
// longer than max_gap_s.
bool OrientationAt(const LimbImuSignal& s, double t, double max_gap_s, Eigen::Quaterniond* q) {
  const std::vector<double>& ts = s.time_s;
  if (ts.size() < 2 || !(t >= ts.front()) || !(t <= ts.back())) return false;
  size_t k1 = static_cast<size_t>(std::upper_bound(ts.begin(), ts.end(), t) - ts.begin());
  if (k1 >= ts.size()) k1 = ts.size() - 1;
  const size_t k0 = k1 - 1;
  const double dt = ts[k1] - ts[k0];
  if (dt > max_gap_s || !s.valid[k0] || !s.valid[k1]) return false;
  const double a = (t - ts[k0]) / dt;
  *q = s.fixed_from_sensor[k0].slerp(a, s.fixed_from_sensor[k1]);
  return true;
}

// Orientations at t0 + i / rate, i = 0..count−1 (ok[i] = false where unavailable).
void SampleOrientations(const LimbImuSignal& s, double t0, double rate_hz, int count,
                        double max_gap_s, std::vector<Eigen::Quaterniond>* q,
                        std::vector<char>* ok) {
  q->resize(count);
  ok->assign(count, 0);
  for (int i = 0; i < count; ++i) {
    (*ok)[i] = OrientationAt(s, t0 + i / rate_hz, max_gap_s, &(*q)[i]) ? 1 : 0;
  }
}

double Median(std::vector<double> v) {
  if (v.empty()) return kNaN;
  const size_t m = v.size() / 2;
  std::nth_element(v.begin(), v.begin() + m, v.end());
  return v[m];
}

// A track's usable rate samples for one bone (NaNs dropped, outliers clipped).
struct BoneRates {
  int bone = -1;
  std::vector<int> frames;
  std::vector<double> rates;
};

BoneRates UsableRates(const KeypointTrack& track, int bone, double video_rate_hz,
                      const TimeOffsetOptions& options) {
  BoneRates out;
  out.bone = bone;
  std::vector<int> frames;
  const std::vector<double> rates = VideoAngularSpeed(track, bone, video_rate_hz, options, &frames);
  for (size_t i = 0; i < rates.size(); ++i) {
    if (std::isfinite(rates[i])) {
      out.frames.push_back(frames[i]);
      out.rates.push_back(rates[i]);
    }
  }
  if (options.outlier_mad > 0.0 && out.rates.size() >= 3) {
    const double median = Median(out.rates);
    std::vector<double> dev(out.rates.size());
    for (size_t i = 0; i < dev.size(); ++i) dev[i] = std::abs(out.rates[i] - median);
    const double mad = Median(dev);
    if (mad > 0.0) {
      const double clip = median + options.outlier_mad * 1.4826 * mad;
      for (double& r : out.rates) r = std::min(r, clip);
    }
  }
  return out;
}

// Sums of one (track, wearer) at one candidate: Σ n·r, Σ n, pairs.
struct Cell {
  double num = 0.0;
  double den = 0.0;
  int pairs = 0;
};

// Peak analysis of a score curve; counts[i] = the cell sums at candidate i (for the report).
struct CandidateCounts {
  int tracks = 0;
  int pairs = 0;
  int samples = 0;
};

TimeOffsetEstimate AnalyzePeak(const std::vector<double>& grid, const std::vector<double>& score,
                               const std::vector<CandidateCounts>& counts, double step_s,
                               const TimeOffsetOptions& options, int* peak_index) {
  TimeOffsetEstimate e;
  const int n = static_cast<int>(grid.size());
  int best = -1;
  for (int i = 0; i < n; ++i) {
    if (std::isfinite(score[i]) && (best < 0 || score[i] > score[best])) best = i;
  }
  if (peak_index) *peak_index = best;
  if (best < 0) {
    e.reason = StrCat("too little valid signal: no candidate offset has ", options.min_total_samples,
                      " samples from (track, limb) pairs with moving, overlapping signals (≥ ",
                      options.min_pair_samples, " samples, std ≥ ", options.min_signal_std_radps,
                      " rad/s)");
    return e;
  }
  // Parabolic refinement through the neighbours.
  double delta = 0.0, peak = score[best];
  if (best > 0 && best < n - 1 && std::isfinite(score[best - 1]) &&
      std::isfinite(score[best + 1])) {
    const double ym = score[best - 1], y0 = score[best], yp = score[best + 1];
    const double curvature = ym - 2.0 * y0 + yp;
    if (curvature < 0.0) {
      delta = std::clamp(0.5 * (ym - yp) / curvature, -0.5, 0.5);
      peak = y0 - 0.25 * (ym - yp) * delta;
    }
  }
  e.offset_s = grid[best] + delta * step_s;
  e.peak_correlation = peak;
  e.tracks_used = counts[best].tracks;
  e.pairs_used = counts[best].pairs;
  e.samples_used = counts[best].samples;
  // Second peak: the best local maximum (the range ends count when they rise towards them)
  // outside the exclusion window.
  double second = -std::numeric_limits<double>::infinity();
  int second_index = -1;
  for (int i = 0; i < n; ++i) {
    if (!std::isfinite(score[i]) || std::abs(grid[i] - grid[best]) <= options.peak_exclusion_s) {
      continue;
    }
    const bool left_ok = i == 0 || !std::isfinite(score[i - 1]) || score[i] >= score[i - 1];
    const bool right_ok = i == n - 1 || !std::isfinite(score[i + 1]) || score[i] >= score[i + 1];
    if (left_ok && right_ok && score[i] > second) {
      second = score[i];
      second_index = i;
    }
  }
  e.second_peak_ratio = (second_index >= 0 && peak > 0.0 && second > 0.0) ? second / peak : 0.0;
  if (best == 0 || best == n - 1) {
    e.reason = StrCat("peak at the search range boundary (", grid[best],
                      " s): widen search_min_s / search_max_s");
  } else if (!(peak >= options.min_peak_correlation)) {
    e.reason = StrCat("peak correlation ", peak, " is below min_peak_correlation ",
                      options.min_peak_correlation, " (too little or unrelated motion)");
  } else if (e.second_peak_ratio > options.max_second_peak_ratio) {
    e.reason = StrCat("ambiguous: a second peak at ", grid[second_index], " s reaches ",
                      e.second_peak_ratio, " × the peak (periodic motion?)");
  } else {
    e.ok = true;
  }
  return e;
}

}  // namespace

LimbImuSignal LimbImuSignalFromSensor(const ImuSensorData& sensor, int bone) {
  LimbImuSignal s;
  s.name = sensor.name;
  s.bone = bone;
  s.time_s = sensor.time_s;
  s.fixed_from_sensor = sensor.inertial_from_sensor;
  s.valid = sensor.valid;
  return s;
}

int RateSpanFrames(const TimeOffsetOptions& options, double video_rate_hz) {
  return std::max(1, static_cast<int>(std::lround(options.rate_span_s * video_rate_hz)));
}

bool LimbSegmentOfBone(int bone, int* proximal, int* distal) {
  int child = -1;
  switch (bone) {
    case kLeftHip: child = kLeftKnee; break;
    case kRightHip: child = kRightKnee; break;
    case kLeftKnee: child = kLeftAnkle; break;
    case kRightKnee: child = kRightAnkle; break;
    case kLeftShoulder: child = kLeftElbow; break;
    case kRightShoulder: child = kRightElbow; break;
    case kLeftElbow: child = kLeftWrist; break;
    case kRightElbow: child = kRightWrist; break;
    default: return false;
  }
  if (proximal) *proximal = bone;
  if (distal) *distal = child;
  return true;
}

bool TimeOffsetOptions::Check(std::string* problem) const {
  auto fail = [&](const std::string& what) {
    if (problem) *problem = what;
    return false;
  };
  if (!std::isfinite(search_min_s) || !std::isfinite(search_max_s) ||
      !(search_max_s > search_min_s)) {
    return fail("search_min_s < search_max_s, both finite");
  }
  if (!std::isfinite(step_s) || step_s < 0.0) return fail("step_s: must be ≥ 0 (0 = IMU period)");
  if (step_s > 0.0 && (search_max_s - search_min_s) / step_s > 1e6) {
    return fail("step_s: more than 10⁶ candidates");
  }
  if (!std::isfinite(rate_span_s) || rate_span_s < 0.0 || rate_span_s > 10.0) {
    return fail("rate_span_s: must be in [0, 10] s");
  }
  if (!std::isfinite(min_confidence) || min_confidence < 0.0) {
    return fail("min_confidence: must be ≥ 0");
  }
  if (!std::isfinite(min_segment_px) || min_segment_px < 0.0) {
    return fail("min_segment_px: must be ≥ 0");
  }
  if (!std::isfinite(outlier_mad) || outlier_mad < 0.0) return fail("outlier_mad: must be ≥ 0");
  if (!(max_imu_gap_s > 0.0)) return fail("max_imu_gap_s: must be > 0");
  if (min_pair_samples < 3) return fail("min_pair_samples: must be ≥ 3");
  if (min_track_samples < 0) return fail("min_track_samples: must be ≥ 0");
  if (min_total_samples < 1) return fail("min_total_samples: must be ≥ 1");
  if (!std::isfinite(min_signal_std_radps) || min_signal_std_radps < 0.0) {
    return fail("min_signal_std_radps: must be ≥ 0");
  }
  if (!std::isfinite(peak_exclusion_s) || peak_exclusion_s < 0.0) {
    return fail("peak_exclusion_s: must be ≥ 0");
  }
  if (!std::isfinite(min_peak_correlation) || min_peak_correlation > 1.0) {
    return fail("min_peak_correlation: must be ≤ 1");
  }
  if (!std::isfinite(max_second_peak_ratio) || max_second_peak_ratio < 0.0) {
    return fail("max_second_peak_ratio: must be ≥ 0");
  }
  return true;
}

std::string TimeOffsetEstimate::BriefReport() const {
  char buf[256];
  if (std::isfinite(offset_s)) {
    std::snprintf(buf, sizeof(buf),
                  "offset %.4f s (r %.3f, second peak %.2f, %d tracks, %d pairs, %d samples)",
                  offset_s, peak_correlation, second_peak_ratio, tracks_used, pairs_used,
                  samples_used);
  } else {
    std::snprintf(buf, sizeof(buf), "no offset");
  }
  std::string s = buf;
  if (!ok) s += ": " + reason;
  return s;
}

std::vector<double> ImuAngularSpeed(const LimbImuSignal& signal, const std::vector<double>& times_s,
                                    double span_s, double max_gap_s) {
  CheckSignal(signal);
  VIPCAP_CHECK(span_s > 0.0, "span_s ", span_s);
  std::vector<double> out(times_s.size(), kNaN);
  for (size_t i = 0; i < times_s.size(); ++i) {
    Eigen::Quaterniond a, b;
    if (OrientationAt(signal, times_s[i], max_gap_s, &a) &&
        OrientationAt(signal, times_s[i] + span_s, max_gap_s, &b)) {
      out[i] = RelativeAngle(a, b) / span_s;
    }
  }
  return out;
}

std::vector<double> VideoAngularSpeed(const KeypointTrack& track, int bone, double video_rate_hz,
                                      const TimeOffsetOptions& options, std::vector<int>* frames) {
  int proximal = -1, distal = -1;
  VIPCAP_CHECK(LimbSegmentOfBone(bone, &proximal, &distal), "bone ", bone, " has no segment");
  VIPCAP_CHECK(video_rate_hz > 0.0, "video_rate_hz ", video_rate_hz);
  VIPCAP_CHECK(track.frames.size() == track.keypoints.size(), "track: ", track.frames.size(),
               " frames, ", track.keypoints.size(), " keypoint sets");
  const size_t n = track.frames.size();
  // Segment per track frame (usable[i] = 0: a keypoint unusable or the segment too short).
  std::vector<Eigen::Vector2d> segment(n, Eigen::Vector2d::Zero());
  std::vector<char> usable(n, 0);
  std::vector<double> lengths;
  for (size_t i = 0; i < n; ++i) {
    const TrackKeypoints& k = track.keypoints[i];
    VIPCAP_CHECK(k.rows() >= kSmplNumJoints, "track frame ", track.frames[i], ": ", k.rows(),
                 " keypoints, expected ≥ ", kSmplNumJoints, " (SMPL order)");
    if (i > 0) {
      VIPCAP_CHECK(track.frames[i] > track.frames[i - 1], "track frames not increasing at ", i);
    }
    if (!(k(proximal, 2) > options.min_confidence) || !(k(distal, 2) > options.min_confidence)) {
      continue;
    }
    const Eigen::Vector2d d(k(distal, 0) - k(proximal, 0), k(distal, 1) - k(proximal, 1));
    const double length = d.norm();
    if (!std::isfinite(length) || length == 0.0 || length < options.min_segment_px) continue;
    segment[i] = d;
    usable[i] = 1;
    lengths.push_back(length);
  }
  // kDirectionSpeed's scale: the track's median segment length (a constant per track, so it
  // does not change the correlation; it only gives the signal rad/s-like units).
  const double scale = lengths.empty() ? 1.0 : Median(lengths);
  const int span = RateSpanFrames(options, video_rate_hz);
  std::vector<double> out;
  if (frames) frames->clear();
  size_t j = 0;
  for (size_t i = 0; i < n; ++i) {
    const int target = track.frames[i] + span;
    while (j < n && track.frames[j] < target) ++j;
    if (j >= n) break;
    if (track.frames[j] != target) continue;
    double rate = kNaN;
    if (usable[i] && usable[j]) {
      if (options.image_signal == ImageLimbSignal::kAngleRate) {
        const double a = std::atan2(segment[i].y(), segment[i].x());
        const double b = std::atan2(segment[j].y(), segment[j].x());
        rate = std::abs(std::remainder(b - a, kTwoPi)) * video_rate_hz / span;
      } else {
        rate = (segment[j] - segment[i]).norm() / scale * video_rate_hz / span;
      }
    }
    out.push_back(rate);
    if (frames) frames->push_back(track.frames[i]);
  }
  return out;
}

namespace {

void CheckTimeOffsetInputs(const std::vector<TimeOffsetWearer>& wearers,
                           const std::vector<KeypointTrack>& tracks, double video_rate_hz,
                           const TimeOffsetOptions& options) {
  std::string problem;
  VIPCAP_CHECK(options.Check(&problem), "TimeOffsetOptions: ", problem);
  VIPCAP_CHECK(video_rate_hz > 0.0 && std::isfinite(video_rate_hz), "video_rate_hz ",
               video_rate_hz);
  const int W = static_cast<int>(wearers.size());
  const int K = static_cast<int>(tracks.size());
  for (const TimeOffsetWearer& w : wearers) {
    for (const LimbImuSignal& s : w.limbs) CheckSignal(s);
  }
  for (int k = 0; k < K; ++k) {
    VIPCAP_CHECK(tracks[k].wearer >= -1 && tracks[k].wearer < W, "track ", k, ": wearer ",
                 tracks[k].wearer, " of ", W);
  }
}

// Grid step: options.step_s, or the median IMU sample interval (of the first wearer with one).
double GridStep(const std::vector<TimeOffsetWearer>& wearers, double video_rate_hz,
                const TimeOffsetOptions& options) {
  if (options.step_s != 0.0) return options.step_s;
  std::vector<double> dts;
  for (const TimeOffsetWearer& w : wearers) {
    for (const LimbImuSignal& s : w.limbs) {
      for (size_t k = 1; k < s.time_s.size(); ++k) dts.push_back(s.time_s[k] - s.time_s[k - 1]);
    }
    if (!dts.empty()) break;
  }
  return dts.empty() ? 0.5 / video_rate_hz : Median(dts);
}

// Video rates per track and bone (only the bones some allowed wearer has).
struct TrackRates {
  std::vector<std::vector<BoneRates>> rates;  // [track][bone]
  std::vector<bool> usable;                   // per track: enough samples
  int max_frame = -1;                         // the last video frame with a rate
};

TrackRates VideoRates(const std::vector<TimeOffsetWearer>& wearers,
                      const std::vector<KeypointTrack>& tracks, double video_rate_hz,
                      const TimeOffsetOptions& options) {
  const int W = static_cast<int>(wearers.size());
  const int K = static_cast<int>(tracks.size());
  TrackRates r;
  r.rates.resize(K);
  r.usable.assign(K, false);
  for (int k = 0; k < K; ++k) {
    std::vector<int> bones;
    for (int w = 0; w < W; ++w) {
      if (tracks[k].wearer >= 0 && tracks[k].wearer != w) continue;
      for (const LimbImuSignal& s : wearers[w].limbs) {
        if (std::find(bones.begin(), bones.end(), s.bone) == bones.end()) bones.push_back(s.bone);
      }
    }
    int usable = 0;
    for (int b : bones) {
      r.rates[k].push_back(UsableRates(tracks[k], b, video_rate_hz, options));
      usable += static_cast<int>(r.rates[k].back().rates.size());
      if (!r.rates[k].back().frames.empty()) {
        r.max_frame = std::max(r.max_frame, r.rates[k].back().frames.back());
      }
    }
    r.usable[k] = usable > 0 && usable >= options.min_track_samples;
  }
  return r;
}

// One (track bone, wearer limb) pair at one candidate: the Pearson correlation of the video
// rates with the IMU's angular speed over their common frames, weighted by the count, into c.
void AccumulatePair(const BoneRates& br, const std::vector<double>& imu_speed,
                    const TimeOffsetOptions& options, Cell* c) {
  double sa = 0, sb = 0, saa = 0, sbb = 0, sab = 0;
  int m = 0;
  for (size_t j = 0; j < br.frames.size(); ++j) {
    const double b = imu_speed[br.frames[j]];
    if (!std::isfinite(b)) continue;
    const double a = br.rates[j];
    sa += a;
    sb += b;
    saa += a * a;
    sbb += b * b;
    sab += a * b;
    ++m;
  }
  if (m < options.min_pair_samples) return;
  const double ma = sa / m, mb = sb / m;
  const double va = std::max(0.0, saa / m - ma * ma);
  const double vb = std::max(0.0, sbb / m - mb * mb);
  const double min_var = options.min_signal_std_radps * options.min_signal_std_radps;
  if (!(va >= min_var) || !(vb >= min_var) || va == 0.0 || vb == 0.0) return;
  const double r = (sab / m - ma * mb) / std::sqrt(va * vb);
  c->num += m * r;
  c->den += m;
  c->pairs += 1;
}

// The correlation sums per (candidate i, track k, wearer w), and the scores made of them.
class Correlations {
 public:
  Correlations(int n, const std::vector<KeypointTrack>& tracks, const std::vector<bool>& usable,
               int num_wearers, const TimeOffsetOptions& options)
      : n_(n), K_(static_cast<int>(tracks.size())), W_(num_wearers), tracks_(tracks),
        usable_(usable), options_(options), cells_(static_cast<size_t>(n) * K_ * W_) {}

  Cell& at(int i, int k, int w) { return cells_[(static_cast<size_t>(i) * K_ + k) * W_ + w]; }
  const Cell& at(int i, int k, int w) const {
    return cells_[(static_cast<size_t>(i) * K_ + k) * W_ + w];
  }

  // Every wearer's limbs against every usable track allowed to be theirs, at every candidate.
  void Fill(const std::vector<TimeOffsetWearer>& wearers, const TrackRates& rates,
            const std::vector<double>& candidates, double video_rate_hz) {
    const int span = RateSpanFrames(options_, video_rate_hz);
    const double span_s = span / video_rate_hz;
    const int max_frame = rates.max_frame;
    const int count = max_frame + span + 1;
    std::vector<Eigen::Quaterniond> q;
    std::vector<char> q_ok;
    std::vector<double> imu_speed;
    for (int i = 0; i < n_ && max_frame >= 0; ++i) {
      const double tau = candidates[i];
      for (int w = 0; w < W_; ++w) {
        for (const LimbImuSignal& s : wearers[w].limbs) {
          SampleOrientations(s, tau, video_rate_hz, count, options_.max_imu_gap_s, &q, &q_ok);
          imu_speed.assign(max_frame + 1, kNaN);
          for (int f = 0; f <= max_frame; ++f) {
            if (q_ok[f] && q_ok[f + span]) imu_speed[f] = RelativeAngle(q[f], q[f + span]) / span_s;
          }
          for (int k = 0; k < K_; ++k) {
            if (!usable_[k] || (tracks_[k].wearer >= 0 && tracks_[k].wearer != w)) continue;
            for (const BoneRates& br : rates.rates[k]) {
              if (br.bone == s.bone) AccumulatePair(br, imu_speed, options_, &at(i, k, w));
            }
          }
        }
      }
    }
  }

  // At candidate i: the wearer track k is counted with (known, or best correlated); −1: none.
  int BestWearer(int i, int k) const {
    if (!usable_[k]) return -1;
    if (tracks_[k].wearer >= 0) return at(i, k, tracks_[k].wearer).pairs > 0 ? tracks_[k].wearer : -1;
    int best = -1;
    double best_r = -std::numeric_limits<double>::infinity();
    for (int w = 0; w < W_; ++w) {
      const Cell& c = at(i, k, w);
      if (c.pairs > 0 && c.num / c.den > best_r) {
        best_r = c.num / c.den;
        best = w;
      }
    }
    return best;
  }

  // The score per candidate over the tracks (each with fixed_wearer[k], or its best wearer when
  // fixed_wearer is empty); NaN below min_total_samples.
  void ScoreCurve(const std::vector<int>& fixed_wearer, std::vector<double>* score,
                  std::vector<CandidateCounts>* counts) const {
    score->assign(n_, kNaN);
    counts->assign(n_, CandidateCounts{});
    for (int i = 0; i < n_; ++i) {
      double num = 0.0, den = 0.0;
      CandidateCounts& cc = (*counts)[i];
      for (int k = 0; k < K_; ++k) {
        const int w = fixed_wearer.empty() ? BestWearer(i, k) : fixed_wearer[k];
        if (w < 0) continue;
        const Cell& c = at(i, k, w);
        if (c.pairs == 0) continue;
        num += c.num;
        den += c.den;
        cc.tracks += 1;
        cc.pairs += c.pairs;
      }
      cc.samples = static_cast<int>(den);
      if (den >= options_.min_total_samples) (*score)[i] = num / den;
    }
  }

  // Track assignment at the combined grid peak: known, or the best positively correlated wearer.
  std::vector<int> AssignTracks(int peak) const {
    std::vector<int> wearer(K_, -1);
    for (int k = 0; k < K_; ++k) {
      if (!usable_[k]) continue;
      if (tracks_[k].wearer >= 0) {
        wearer[k] = tracks_[k].wearer;
      } else if (peak >= 0) {
        const int w = BestWearer(peak, k);
        if (w >= 0 && at(peak, k, w).num > 0.0) wearer[k] = w;
      }
    }
    return wearer;
  }

 private:
  const int n_, K_, W_;
  const std::vector<KeypointTrack>& tracks_;
  const std::vector<bool>& usable_;
  const TimeOffsetOptions& options_;
  std::vector<Cell> cells_;
};

// Wearer w's estimate from the tracks assigned to it alone.
TimeOffsetEstimate WearerEstimate(const Correlations& correlations, const TimeOffsetResult& result,
                                  int w, double step, const TimeOffsetOptions& options) {
  const int K = static_cast<int>(result.track_wearer.size());
  std::vector<int> fixed(K, -1);
  bool any = false;
  for (int k = 0; k < K; ++k) {
    if (result.track_wearer[k] == w) {
      fixed[k] = w;
      any = true;
    }
  }
  if (!any) {
    TimeOffsetEstimate e;
    e.reason = "no track of this wearer (none known, none matched at the combined peak)";
    return e;
  }
  std::vector<double> score;
  std::vector<CandidateCounts> counts;
  correlations.ScoreCurve(fixed, &score, &counts);
  return AnalyzePeak(result.candidate_offsets_s, score, counts, step, options, nullptr);
}

}  // namespace

TimeOffsetResult EstimateTimeOffset(const std::vector<TimeOffsetWearer>& wearers,
                                    const std::vector<KeypointTrack>& tracks,
                                    double video_rate_hz, const TimeOffsetOptions& options) {
  CheckTimeOffsetInputs(wearers, tracks, video_rate_hz, options);
  const int W = static_cast<int>(wearers.size());
  const double step = GridStep(wearers, video_rate_hz, options);
  const int n = static_cast<int>(
      std::floor((options.search_max_s - options.search_min_s) / step + 1e-9)) + 1;
  VIPCAP_CHECK(n >= 1 && n <= 1000000, "time offset grid of ", n, " candidates");

  TimeOffsetResult result;
  result.candidate_offsets_s.resize(n);
  for (int i = 0; i < n; ++i) result.candidate_offsets_s[i] = options.search_min_s + i * step;

  const TrackRates rates = VideoRates(wearers, tracks, video_rate_hz, options);
  Correlations correlations(n, tracks, rates.usable, W, options);
  correlations.Fill(wearers, rates, result.candidate_offsets_s, video_rate_hz);

  std::vector<CandidateCounts> counts;
  correlations.ScoreCurve({}, &result.combined_score, &counts);
  int peak = -1;
  result.combined =
      AnalyzePeak(result.candidate_offsets_s, result.combined_score, counts, step, options, &peak);
  result.track_wearer = correlations.AssignTracks(peak);
  for (int w = 0; w < W; ++w) {
    result.wearers.push_back(WearerEstimate(correlations, result, w, step, options));
  }
  return result;
}

}  // namespace vipcap
