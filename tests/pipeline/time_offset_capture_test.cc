// End-to-end test of fusion/time_offset.h on synthetic captures (datasets/synth/synth.h) with a known
// video_time_offset_s: the IMU CSV as written and read back (orientations only: the angular
// speed needs no calibration) and the 2D detections of the synth's keypoint model (realistic
// noise, misses, outliers, left/right swaps, occlusion; no image is rendered), through
//  (a) the reference association: each wearer's own detection per frame, found from its true
//      projected joints, as a track of known wearer;
//  (b) tracklets (vision/tracklets.h) of unknown wearer, before any association.
// Both must recover the offset within one video frame.
//
// The motion is a walk made non-periodic (a builtin walk is exactly periodic: its offset would
// only be known modulo the gait cycle): the gait is time-warped (cadence ±25 %) and the arms
// and legs get extra swings at incommensurate frequencies. Wearer 1 performs the same motion
// 0.5 s later (SynthOptions::person_time_offset_s), so its detections also fit wearer 0's IMUs
// at offset + 0.5 s: the tracklet path has to resolve that confusion.
#include <gtest/gtest.h>

#include <cmath>
#include <iostream>
#include <limits>

#include "body/builtin_model.h"
#include "core/npy.h"
#include "core/rotation.h"
#include "datasets/mocap/builtin_motions.h"
#include "datasets/formats/imu_csv.h"
#include "datasets/mocap/motion.h"
#include "datasets/synth/synth.h"
#include "fusion/time_offset.h"
#include "pipeline/associate_stage.h"
#include "tests/test_util.h"
#include "vision/tracklets.h"

namespace vipcap {
namespace {

using testing::TempDir;

// The non-periodic walk as an AMASS .npz (z up, as AMASS stores it).
std::string WriteIrregularWalk(const TempDir& tmp, double seconds) {
  const double fps = 60.0;
  const Motion walk = MakeBuiltinMotion("walk", fps, seconds + 3.0);
  Motion m = walk;
  m.poses.resize(static_cast<int>(std::round(seconds * fps)) + 1, walk.poses.cols());
  m.trans.resize(m.poses.rows(), 3);
  struct Swing {
    int joint, axis;
    double amplitude_rad, frequency_hz, phase;
  };
  const Swing swings[] = {{kLeftElbow, 1, 0.35, 0.37, 0.0},  {kRightElbow, 1, 0.35, 0.53, 1.0},
                          {kLeftElbow, 2, 0.25, 0.83, 2.0},  {kRightElbow, 2, 0.25, 0.71, 0.4},
                          {kLeftShoulder, 2, 0.3, 0.29, 0.7}, {kRightShoulder, 2, 0.3, 0.43, 2.5},
                          {kLeftKnee, 0, 0.25, 0.61, 1.3},   {kRightKnee, 0, 0.25, 0.47, 0.2},
                          {kLeftHip, 0, 0.15, 0.31, 0.9},    {kRightHip, 0, 0.15, 0.67, 1.7}};
  for (int k = 0; k < m.poses.rows(); ++k) {
    const double t = k / fps;
    const double u = t + 0.15 * std::sin(2.0 * M_PI * t / 3.7) + 0.1 * std::sin(2.0 * M_PI * t / 2.3);
    Eigen::Vector3d trans;
    SampleMotion(walk, u, m.poses.row(k).data(), &trans);
    m.trans.row(k) = trans.transpose();
    for (const Swing& s : swings) {
      m.poses(k, 3 * s.joint + s.axis) +=
          s.amplitude_rad * std::sin(2.0 * M_PI * s.frequency_hz * t + s.phase);
    }
  }
  const Eigen::Vector3d j0 = BuiltinDesignJoints().row(0).transpose();
  const Motion zup = RotateMotionWorld(m, YUpFromZUp().transpose(), j0);
  NpzFile npz;
  std::vector<double> poses(zup.poses.data(), zup.poses.data() + zup.poses.size());
  std::vector<double> trans(zup.trans.data(), zup.trans.data() + zup.trans.size());
  npz.Set("poses", NpyArray::FromDouble(poses, {zup.num_frames(), 72}));
  npz.Set("trans", NpyArray::FromDouble(trans, {zup.num_frames(), 3}));
  npz.Set("betas", NpyArray::FromDouble(std::vector<double>(10, 0.0), {10}));
  npz.Set("mocap_framerate", NpyArray::FromDouble({fps}, {}));
  const std::string path = tmp.File("irregular_walk.npz");
  WriteNpz(path, npz);
  return path;
}

SynthCapture Synthesize(const std::string& motion, double video_offset_s, uint64_t seed) {
  SynthOptions o;
  o.motion = motion;
  o.people = 2;
  o.bystanders = 1;
  o.noise = MakeNoiseProfile(SynthProfile::kRealistic);
  o.seconds = 8.0;
  o.validation_sensors = false;
  o.video_time_offset_s = video_offset_s;
  o.render_supersample = 1;
  o.seed = seed;
  return SynthesizeCapture(o);
}

// The wearers' limb sensors from the IMU CSVs as written and read back.
std::vector<TimeOffsetWearer> WearersFromCsv(const SynthCapture& synth, const TempDir& tmp) {
  std::vector<TimeOffsetWearer> wearers;
  for (const SynthPerson& person : synth.persons) {
    const std::string path = tmp.File(person.id + ".csv");
    WriteImuCsv(path, person.imu);
    std::vector<std::string> names;
    for (const SynthSensor& s : person.sensors) names.push_back(s.spec.name);
    const ImuRecording imu = ReadImuCsv(path, names);
    TimeOffsetWearer w;
    w.person = person.id;
    for (size_t s = 0; s < person.sensors.size(); ++s) {
      const SynthSensorSpec& spec = person.sensors[s].spec;
      if (spec.role != SensorRole::kTracking || !LimbSegmentOfBone(spec.bone, nullptr, nullptr)) {
        continue;
      }
      w.limbs.push_back(LimbImuSignalFromSensor(imu.sensors[s], spec.bone));
    }
    EXPECT_EQ(w.limbs.size(), 4u);  // two forearms, two shanks
    wearers.push_back(w);
  }
  return wearers;
}

// Detections in SMPL-joint order, per frame.
DetectionSequence SmplDetections(const SynthCapture& synth) {
  DetectionSequence out(synth.num_video_frames());
  for (int f = 0; f < synth.num_video_frames(); ++f) {
    for (const PersonKeypoints& p : synth.detections[f].people) {
      out[f].push_back(DetectionToSmplJoints(p.keypoints, synth.options.keypoint_format));
    }
  }
  return out;
}

// (a) Each wearer's own detection per frame: the one whose confident keypoints lie nearest
// (mean, < 25 px) to the wearer's true projected joints.
std::vector<KeypointTrack> ReferenceTracks(const SynthCapture& synth,
                                           const DetectionSequence& detections) {
  std::vector<KeypointTrack> tracks(synth.persons.size());
  for (size_t p = 0; p < synth.persons.size(); ++p) {
    tracks[p].wearer = static_cast<int>(p);
    for (int f = 0; f < synth.num_video_frames(); ++f) {
      double best = 25.0;
      int best_d = -1;
      for (size_t d = 0; d < detections[f].size(); ++d) {
        double sum = 0.0;
        int n = 0;
        for (int j = 0; j < kSmplNumJoints; ++j) {
          Eigen::Vector2d px;
          if (detections[f][d](j, 2) <= 0.0 ||
              !ProjectSynthPoint(synth.intrinsics.camera_matrix, synth.cam_from_world[f],
                                 synth.reference.joint_positions[p].block<1, 3>(f, 3 * j).transpose(),
                                 &px)) {
            continue;
          }
          sum += (detections[f][d].row(j).head<2>().transpose() - px).norm();
          ++n;
        }
        if (n >= 4 && sum / n < best) {
          best = sum / n;
          best_d = static_cast<int>(d);
        }
      }
      if (best_d >= 0) {
        tracks[p].frames.push_back(f);
        tracks[p].keypoints.push_back(detections[f][best_d]);
      }
    }
    EXPECT_GT(tracks[p].frames.size(), 0.8 * synth.num_video_frames()) << p;
  }
  return tracks;
}

// (b) Tracklets of unknown wearer.
std::vector<KeypointTrack> TrackletTracks(const DetectionSequence& detections) {
  const std::vector<Tracklet> tracklets = BuildTracklets(detections);
  std::vector<KeypointTrack> tracks;
  for (const Tracklet& t : tracklets) {
    KeypointTrack track;
    for (int i = 0; i < t.size(); ++i) {
      track.frames.push_back(t.frames[i]);
      track.keypoints.push_back(detections[t.frames[i]][t.detections[i]]);
    }
    tracks.push_back(track);
  }
  return tracks;
}

class TimeOffsetCapture : public ::testing::TestWithParam<double> {};

TEST_P(TimeOffsetCapture, RecoversOffsetWithinOneFrame) {
  const double truth = GetParam();
  TempDir tmp;
  const SynthCapture synth = Synthesize(WriteIrregularWalk(tmp, 8.5), truth, 7);
  ASSERT_EQ(synth.manifest.video_time_offset_s, truth);
  const double frame = 1.0 / synth.options.video_rate_hz;
  const std::vector<TimeOffsetWearer> wearers = WearersFromCsv(synth, tmp);
  const DetectionSequence detections = SmplDetections(synth);

  const TimeOffsetResult ref = EstimateTimeOffset(wearers, ReferenceTracks(synth, detections),
                                                  synth.options.video_rate_hz);
  std::cout << "[time offset " << truth << " s] reference association: "
            << ref.combined.BriefReport() << ", error " << (ref.combined.offset_s - truth) * 1e3
            << " ms\n";
  ASSERT_TRUE(ref.combined.ok) << ref.combined.BriefReport();
  EXPECT_LT(std::abs(ref.combined.offset_s - truth), frame);
  for (size_t w = 0; w < wearers.size(); ++w) {
    std::cout << "  wearer " << w << ": " << ref.wearers[w].BriefReport() << ", error "
              << (ref.wearers[w].offset_s - truth) * 1e3 << " ms\n";
    EXPECT_TRUE(ref.wearers[w].ok) << ref.wearers[w].BriefReport();
    EXPECT_LT(std::abs(ref.wearers[w].offset_s - truth), frame) << w;
  }

  const std::vector<KeypointTrack> tracklets = TrackletTracks(detections);
  const TimeOffsetResult tr =
      EstimateTimeOffset(wearers, tracklets, synth.options.video_rate_hz);
  std::cout << "  " << tracklets.size() << " tracklets: " << tr.combined.BriefReport()
            << ", error " << (tr.combined.offset_s - truth) * 1e3 << " ms\n";
  ASSERT_TRUE(tr.combined.ok) << tr.combined.BriefReport();
  EXPECT_LT(std::abs(tr.combined.offset_s - truth), frame);
  EXPECT_GE(tr.combined.tracks_used, 2);
}

INSTANTIATE_TEST_SUITE_P(Offsets, TimeOffsetCapture, ::testing::Values(0.1, 0.37));

}  // namespace
}  // namespace vipcap
