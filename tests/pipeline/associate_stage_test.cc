// Tests for pipeline/associate_stage.h: a synthetic capture (2 wearers, 2 bystanders, realistic
// detections with misses, occlusion and left/right swaps) associated end to end from the
// detection files, with stand-in SIP joints (reference joints + a wrong global translation +
// noise) and the reference cameras; the association.json round trip and malformed files.
#include "pipeline/associate_stage.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>

#include <cmath>
#include <limits>
#include <random>

#include "core/error.h"
#include "core/file_util.h"
#include "datasets/synth/synth.h"
#include "pipeline/inertial_stage.h"
#include "pipeline/vision_accuracy.h"
#include "tests/test_util.h"

namespace vipcap {
namespace {

using testing::TempDir;

SynthOptions SceneOptions(uint64_t seed, double seconds, double video_rate_hz) {
  SynthOptions o;
  o.people = 2;
  o.bystanders = 2;
  o.noise = MakeNoiseProfile(SynthProfile::kRealistic);
  o.seconds = seconds;
  o.video_rate_hz = video_rate_hz;
  o.render_supersample = 1;
  o.validation_sensors = false;
  o.seed = seed;
  return o;
}

AssociationCamera CameraOf(const SynthCapture& synth) {
  AssociationCamera c;
  c.camera_matrix = synth.intrinsics.camera_matrix;
  c.image_width = synth.intrinsics.image_width;
  c.image_height = synth.intrinsics.image_height;
  c.cam_from_world = synth.cam_from_world;
  c.valid.assign(synth.cam_from_world.size(), true);
  return c;
}

// Stand-in SIP joints: the reference joints, shifted by a wrong global translation (SIP's is
// unknown) plus 2 cm noise per coordinate.
std::vector<WearerJoints> StandInWearers(const SynthCapture& synth, uint64_t seed) {
  std::mt19937 rng(static_cast<uint32_t>(seed));
  std::normal_distribution<double> noise(0.0, 0.02);
  const int N = synth.num_video_frames();
  std::vector<WearerJoints> wearers;
  for (size_t p = 0; p < synth.persons.size(); ++p) {
    const Eigen::RowVector3d offset(0.4 * (p ? -1 : 1), 0.05, -0.3);
    WearerJoints w;
    w.person = synth.persons[p].id;
    w.joints_in_world.resize(N);
    w.valid.assign(N, true);
    for (int f = 0; f < N; ++f) {
      for (int j = 0; j < kSmplNumJoints; ++j) {
        w.joints_in_world[f].row(j) =
            synth.reference.joint_positions[p].block<1, 3>(f, 3 * j) + offset +
            Eigen::RowVector3d(noise(rng), noise(rng), noise(rng));
      }
    }
    wearers.push_back(w);
  }
  return wearers;
}

// Mean pixel distance of a detection (SMPL order) to projected joints, over confident joints;
// the smaller of the distances as detected and with left and right swapped (the generator swaps
// left/right in some detections: those are still the person's own).
double MeanDistance(const DetectionKeypoints& d, const Eigen::Matrix<double, 24, 2>& px,
                    const std::vector<bool>& ok) {
  static const int kMirror[kSmplNumJoints] = {0,  2,  1,  3,  5,  4,  6,  8,  7,  9,  11, 10,
                                              12, 14, 13, 15, 17, 16, 19, 18, 21, 20, 23, 22};
  double best = std::numeric_limits<double>::infinity();
  for (bool mirrored : {false, true}) {
    double sum = 0.0;
    int n = 0;
    for (int j = 0; j < kSmplNumJoints; ++j) {
      const int t = mirrored ? kMirror[j] : j;
      if (d(j, 2) <= 0.0 || !ok[t]) continue;
      sum += (d.row(j).head<2>() - px.row(t)).norm();
      ++n;
    }
    if (n >= 3) best = std::min(best, sum / n);
  }
  return best;
}

// truth[w][f]: the detection of frame f that is wearer w's own (the one nearest to the wearer's
// true projected joints, within 30 px and at most half the distance to the other wearer's
// projection), or −1 when none is (occluded, missed, out of view).
std::vector<std::vector<int>> TruthDetections(const SynthCapture& synth) {
  const int N = synth.num_video_frames();
  const int W = static_cast<int>(synth.persons.size());
  const KeypointFormat format = synth.options.keypoint_format;
  std::vector<std::vector<int>> truth(W, std::vector<int>(N, -1));
  for (int f = 0; f < N; ++f) {
    std::vector<Eigen::Matrix<double, 24, 2>> px(W);
    std::vector<std::vector<bool>> ok(W, std::vector<bool>(kSmplNumJoints, false));
    for (int w = 0; w < W; ++w) {
      for (int j = 0; j < kSmplNumJoints; ++j) {
        Eigen::Vector2d p;
        ok[w][j] = ProjectSynthPoint(
            synth.intrinsics.camera_matrix, synth.cam_from_world[f],
            synth.reference.joint_positions[w].block<1, 3>(f, 3 * j).transpose(), &p);
        px[w].row(j) = p.transpose();
      }
    }
    const auto& people = synth.detections[f].people;
    for (int w = 0; w < W; ++w) {
      double best = std::numeric_limits<double>::infinity();
      int best_d = -1;
      for (size_t d = 0; d < people.size(); ++d) {
        const DetectionKeypoints k = DetectionToSmplJoints(people[d].keypoints, format);
        const double own = MeanDistance(k, px[w], ok[w]);
        double other = std::numeric_limits<double>::infinity();
        for (int v = 0; v < W; ++v) {
          if (v != w) other = std::min(other, MeanDistance(k, px[v], ok[v]));
        }
        if (own < 30.0 && own < 0.5 * other && own < best) {
          best = own;
          best_d = static_cast<int>(d);
        }
      }
      truth[w][f] = best_d;
    }
  }
  return truth;
}

// ≥ min_fraction of each wearer's visible frames (an own detection exists, the camera is valid)
// get its own detection, and no frame gets a detection that is not the wearer's own (so
// bystanders are never assigned).
void ExpectCorrect(const SynthCapture& synth, const AssociationFile& file,
                   double min_fraction = 0.99) {
  const std::vector<std::vector<int>> truth = TruthDetections(synth);
  ASSERT_EQ(file.wearers.size(), synth.persons.size());
  for (size_t w = 0; w < file.wearers.size(); ++w) {
    int visible = 0, own = 0, wrong = 0;
    for (int f = 0; f < file.num_frames; ++f) {
      const int got = file.wearers[w].detection[f];
      if (truth[w][f] >= 0) ++visible;
      if (got >= 0 && got == truth[w][f]) ++own;
      if (got >= 0 && got != truth[w][f]) {
        ++wrong;
        ADD_FAILURE() << "frame " << f << " got " << got << " truth " << truth[w][f];
      }
    }
    SCOPED_TRACE(StrCat("wearer ", w, ": ", own, "/", visible, " own, ", wrong, " wrong"));
    ASSERT_GT(visible, file.num_frames / 2);  // the scene shows the wearer most of the time
    EXPECT_GE(own, min_fraction * visible);
    EXPECT_EQ(wrong, 0);
  }
}

TEST(AssociateStageTest, SynthCaptureFromFiles) {
  TempDir tmp;
  // Short (the images are rendered too): 20 frames, so 99 % would mean all; at most one
  // visible frame per wearer may go without its detection here, the long runs below assert 99 %.
  const SynthCapture synth = SynthesizeCapture(SceneOptions(7, 2.0, 10.0));
  const std::string folder = tmp.File("capture");
  WriteSynthCapture(synth, folder);
  const Capture capture = ReadCapture(folder);
  const AssociateStageOutput out =
      RunAssociation(capture, StandInWearers(synth, 11), CameraOf(synth), {}, true);
  EXPECT_EQ(out.association.num_frames, synth.num_video_frames());
  ExpectCorrect(synth, out.association, 0.94);
  // Bystanders exist in the detections, so some tracklets stay unassigned.
  EXPECT_GT(out.summary.num_unassigned_tracklets, 0);
  EXPECT_EQ(out.summary.num_assigned_tracklets + out.summary.num_unassigned_tracklets,
            out.summary.num_tracklets);
  // The keypoints written are the detection's, in SMPL order.
  for (const WearerAssociation& a : out.association.wearers) {
    for (int f = 0; f < out.association.num_frames; ++f) {
      if (a.detection[f] < 0) {
        EXPECT_EQ(a.keypoints[f].rows(), 0);
        continue;
      }
      const DetectionKeypoints expected = DetectionToSmplJoints(
          synth.detections[f].people[a.detection[f]].keypoints, synth.options.keypoint_format);
      EXPECT_NEAR((a.keypoints[f] - expected).cwiseAbs().maxCoeff(), 0.0, 1e-9);
    }
  }
  // Wearer joints from actual SIP results (RunInertialStage, calibrated with the reference's
  // first second): SIP's translation starts at 0, so its joints are off by the wearer's start
  // position (up to ~1 m here); limb directions still identify the wearers.
  {
    InertialStageOptions sip;
    sip.calibration_source = CalibrationSource::kCaptureReference;
    sip.reference_seconds = 1.0;
    std::vector<WearerJoints> from_sip;
    for (const CapturePerson& p : capture.persons) {
      const InertialStageOutput stage = RunInertialStage(capture, p.id, sip, true);
      from_sip.push_back(WearerJointsFromResult(stage.result, p.id, synth.num_video_frames(),
                                                "result.npz"));
    }
    const AssociateStageOutput with_sip =
        RunAssociation(capture, from_sip, CameraOf(synth), {}, true);
    ExpectCorrect(synth, with_sip.association, 0.94);
  }
  // Round trip through association.json.
  const std::string path = tmp.File(kAssociationFileName);
  WriteAssociation(path, out.association, &out.summary);
  const AssociationFile back = ReadAssociation(path);
  ASSERT_EQ(back.wearers.size(), out.association.wearers.size());
  EXPECT_EQ(back.source_format, out.association.source_format);
  for (size_t w = 0; w < back.wearers.size(); ++w) {
    EXPECT_EQ(back.wearers[w].person, out.association.wearers[w].person);
    EXPECT_EQ(back.wearers[w].detection, out.association.wearers[w].detection);
    for (int f = 0; f < back.num_frames; ++f) {
      EXPECT_EQ(back.wearers[w].keypoints[f], out.association.wearers[w].keypoints[f]);
    }
  }
}

TEST(AssociateStageTest, LongCapturesInMemory) {
  // 12 s at 15 Hz: 180 frames, so 99 % allows one or two misses per wearer.
  for (uint64_t seed : {3, 8, 13}) {
    SCOPED_TRACE(StrCat("seed ", seed));
    const SynthCapture synth = SynthesizeCapture(SceneOptions(seed, 12.0, 15.0));
    const AssociateStageOutput out =
        AssociateDetections(synth.detections, synth.options.keypoint_format,
                            StandInWearers(synth, seed + 100), CameraOf(synth), {});
    ExpectCorrect(synth, out.association);
  }
}

TEST(AssociateStageTest, InvalidCameraFrames) {
  const SynthCapture synth = SynthesizeCapture(SceneOptions(21, 4.0, 12.0));
  AssociationCamera camera = CameraOf(synth);
  const AssociateStageOutput all = AssociateDetections(
      synth.detections, synth.options.keypoint_format, StandInWearers(synth, 5), camera, {});
  ExpectCorrect(synth, all.association, 0.97);
  // Frames with an invalid camera are no evidence, but the wearers' tracklets run through
  // them: they keep their own detections there, and the whole capture stays correct.
  for (int f = 10; f < 15; ++f) camera.valid[f] = false;
  const AssociateStageOutput some = AssociateDetections(
      synth.detections, synth.options.keypoint_format, StandInWearers(synth, 5), camera, {});
  EXPECT_EQ(some.summary.num_invalid_camera_frames, 5);
  int carried = 0;
  for (const WearerAssociation& a : some.association.wearers) {
    for (int f = 10; f < 15; ++f) carried += a.detection[f] >= 0;
  }
  EXPECT_GE(carried, 8);  // of 2 × 5
  ExpectCorrect(synth, some.association, 0.97);
  // A camera invalid everywhere gives no evidence at all: nothing is assigned.
  std::fill(camera.valid.begin(), camera.valid.end(), false);
  const AssociateStageOutput none = AssociateDetections(
      synth.detections, synth.options.keypoint_format, StandInWearers(synth, 5), camera, {});
  for (const WearerAssociation& a : none.association.wearers) {
    EXPECT_EQ(std::count(a.detection.begin(), a.detection.end(), -1),
              static_cast<long>(a.detection.size()));
  }
  // Mismatched frame counts are input errors.
  camera.valid.pop_back();
  EXPECT_THROW(AssociateDetections(synth.detections, synth.options.keypoint_format,
                                   StandInWearers(synth, 5), camera, {}),
               InputError);
}

TEST(AssociateStageTest, RotationSearchTakesAForeignGaugeToTheImuWorld) {
  // The camera in a similarity gauge (as COLMAP without a board gives it): rotated by 70° about
  // a tilted axis, scaled by 3 and shifted. Taken as F^G its frame costs are 5× the true
  // camera's; the rotation search recovers the rotation, and the association in the rotated
  // camera is right (position consistency off: the scale is unknown).
  const SynthCapture synth = SynthesizeCapture(SceneOptions(21, 4.0, 12.0));
  const AssociationCamera truth = CameraOf(synth);
  const Eigen::Matrix3d world_from_traj =
      Eigen::AngleAxisd(70.0 * M_PI / 180.0, Eigen::Vector3d(0.3, 1.0, -0.4).normalized())
          .toRotationMatrix();
  const double scale = 3.0;  // m per trajectory unit
  const Eigen::Vector3d shift(4.0, -1.0, 2.0);
  AssociationCamera gauge = truth;
  for (Eigen::Matrix4d& m : gauge.cam_from_world) {
    // x_w = s R x_t + T: cam_from_traj = [R_c R, (R_c T + t_c) / s].
    const Eigen::Matrix3d rc = m.topLeftCorner<3, 3>();
    const Eigen::Vector3d tc = m.topRightCorner<3, 1>();
    m.topLeftCorner<3, 3>() = rc * world_from_traj;
    m.topRightCorner<3, 1>() = (rc * shift + tc) / scale;
  }
  const std::vector<WearerJoints> wearers = StandInWearers(synth, 5);
  const RotationSearchResult found =
      SearchWorldFromTrajectory(synth.detections, synth.options.keypoint_format, wearers, gauge);
  const double error_deg =
      Eigen::AngleAxisd(found.world_from_traj * world_from_traj.transpose()).angle() * 180.0 / M_PI;
  // The minimum is broad (limb directions hardly change for a few degrees of rotation about
  // axes across the view): measured 4.8° here, enough for the association; the fusion
  // estimates the link again from the associated detections.
  EXPECT_LT(error_deg, 8.0) << found.BriefReport();
  EXPECT_LT(found.cost, 0.3 * found.identity_cost) << found.BriefReport();
  // On the true camera the search stays near the identity, and gains next to nothing.
  const RotationSearchResult same =
      SearchWorldFromTrajectory(synth.detections, synth.options.keypoint_format, wearers, truth);
  EXPECT_LT(Eigen::AngleAxisd(same.world_from_traj).angle() * 180.0 / M_PI, 8.0)
      << same.BriefReport();
  EXPECT_LE(same.cost, same.identity_cost);
  EXPECT_GT(same.cost, 0.9 * same.identity_cost);

  AssociateStageOptions no_position;
  no_position.association.translation_weight = 0.0;
  no_position.association.continuity_weight = 0.0;
  no_position.association.bridge_max_frames = 0;
  const AssociateStageOutput rotated = AssociateDetections(
      synth.detections, synth.options.keypoint_format, wearers,
      RotatedAssociationCamera(gauge, found.world_from_traj), no_position);
  ExpectCorrect(synth, rotated.association, 0.97);
}

TEST(AssociateStageTest, Coco18PelvisFromHips) {
  KeypointMatrix k = KeypointMatrix::Zero(kCoco18NumKeypoints, 3);
  // COCO-18 hips: RHip 8, LHip 11.
  k.row(8) << 100, 200, 0.8;
  k.row(11) << 140, 210, 0.6;
  const DetectionKeypoints d = DetectionToSmplJoints(k, KeypointFormat::kCoco18);
  EXPECT_EQ(d.rows(), kSmplNumJoints);
  EXPECT_DOUBLE_EQ(d(kPelvis, 0), 120);
  EXPECT_DOUBLE_EQ(d(kPelvis, 1), 205);
  EXPECT_DOUBLE_EQ(d(kPelvis, 2), 0.6);
  EXPECT_DOUBLE_EQ(d(kRightHip, 0), 100);
  EXPECT_DOUBLE_EQ(d(kLeftHip, 2), 0.6);
  const DetectionKeypoints off = DetectionToSmplJoints(k, KeypointFormat::kCoco18, false);
  EXPECT_EQ(off(kPelvis, 2), 0.0);
}

AssociationFile SmallFile() {
  AssociationFile f;
  f.source_format = KeypointFormat::kCoco18;
  f.num_frames = 2;
  WearerAssociation a;
  a.person = "p0";
  a.detection = {-1, 1};
  DetectionKeypoints k = DetectionKeypoints::Zero(kSmplNumJoints, 3);
  k(3, 0) = 0.1;  // not exactly representable: exercises the exact round trip
  k(5, 1) = 123.456789012345678;
  k(7, 2) = 1.0 / 3.0;
  a.keypoints = {DetectionKeypoints(0, 3), k};
  f.wearers.push_back(a);
  return f;
}

TEST(AssociateStageTest, JsonRoundTripExact) {
  const AssociationFile f = SmallFile();
  const AssociationFile back = ParseAssociationJson(FormatAssociationJson(f), "a.json");
  ASSERT_EQ(back.wearers.size(), 1u);
  EXPECT_EQ(back.source_format, KeypointFormat::kCoco18);
  EXPECT_EQ(back.wearers[0].detection, f.wearers[0].detection);
  EXPECT_EQ(back.wearers[0].keypoints[0].rows(), 0);
  EXPECT_EQ(back.wearers[0].keypoints[1], f.wearers[0].keypoints[1]);
}

void ExpectInputError(const std::string& text, const std::string& needle) {
  try {
    ParseAssociationJson(text, "assoc.json");
    ADD_FAILURE() << "no error for " << needle;
  } catch (const InputError& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("assoc.json"), std::string::npos) << what;
    EXPECT_NE(what.find(needle), std::string::npos) << what;
  }
}

TEST(AssociateStageTest, MalformedJson) {
  const std::string good = FormatAssociationJson(SmallFile());
  auto replace = [&](const std::string& from, const std::string& to) {
    std::string t = good;
    const size_t at = t.find(from);
    EXPECT_NE(at, std::string::npos) << from;
    return at == std::string::npos ? t : t.replace(at, from.size(), to);
  };
  ExpectInputError("{\"format\": ", "invalid JSON");
  ExpectInputError("[1, 2]", "top level");
  ExpectInputError(replace("vipcap-association", "something-else"), "format");
  ExpectInputError(replace("\"version\": 1", "\"version\": 2"), "version");
  ExpectInputError(replace("COCO_18", "COCO_17"), "source_format");
  ExpectInputError(replace("\"num_frames\": 2", "\"num_frames\": 3"), "wearers[0].detection");
  ExpectInputError(replace("\"person\": \"p0\"", "\"person\": 5"), "wearers[0].person");
  ExpectInputError(replace("\"keypoints\"", "\"keypointz\""), "wearers[0].keypoints");
  ExpectInputError(replace("-1", "-2"), "out of range");
  ExpectInputError(replace("-1", "0"), "keypoints[0]");
  ExpectInputError(replace("0.1", "\"x\""), "not a number");
  std::string no_frames = good;
  no_frames.replace(no_frames.find("\"num_frames\""), 12, "\"nframes\"");
  ExpectInputError(no_frames, "num_frames: missing");
  // A missing file names the path.
  TempDir tmp;
  EXPECT_THROW(ReadAssociation(tmp.File("none.json")), Error);
}


// Frames where the wearer's own detection shares at least one association limb (both
// keypoints detected): only there can limb directions say anything.
bool HasLimb(const DetectionKeypoints& d) {
  for (const AssociationLimb& l : AssociationLimbs()) {
    if (d(l.from_joint, 2) > 0.0 && d(l.to_joint, 2) > 0.0) return true;
  }
  return false;
}

// The vision-accuracy benchmark's scene (seed 1, 2 s at 10 Hz, 640×480, 2 wearers + 2
// bystanders, realistic), with the wearers' joints from actual SIP (RunInertialStage,
// calibrated from the reference's first 2 s, 10 LM iterations) and the reference camera. SIP
// puts the pelvis at the origin, 1.1 m below the true one, and hardly follows the walk:
// without the per-detection translation fit, perspective bends the projected limbs and wearer 0
// got bystander 1's detections in 18 of 19 frames (and with a mean tracklet cost, one bad frame
// still tipped it to the bystander).
TEST(AssociateStageTest, RealisticSipJointsBenchmarkScene) {
  SynthOptions o = SceneOptions(1, 2.0, 10.0);
  o.image_width = 640;
  o.image_height = 480;
  const SynthCapture synth = SynthesizeCapture(o);
  TempDir tmp;
  const std::string folder = tmp.File("capture");
  WriteSynthCapture(synth, folder);
  const Capture capture = ReadCapture(folder);
  InertialStageOptions sip;
  sip.calibration_source = CalibrationSource::kCaptureReference;
  sip.sip.iterations = 10;
  sip.sip.sop_iterations = 10;
  std::vector<WearerJoints> from_sip;
  for (const CapturePerson& p : capture.persons) {
    const InertialStageOutput stage = RunInertialStage(capture, p.id, sip, true);
    from_sip.push_back(
        WearerJointsFromResult(stage.result, p.id, synth.num_video_frames(), "result.npz"));
  }
  const AssociateStageOutput out = RunAssociation(capture, from_sip, CameraOf(synth), {}, true);
  const std::vector<std::vector<int>> truth = TruthDetections(synth);
  const std::vector<std::vector<int>> labels = LabelSynthDetections(synth);
  const int N = synth.num_video_frames();
  for (int w = 0; w < 2; ++w) {
    int visible = 0, with_limb = 0, own = 0, own_with_limb = 0, wrong = 0;
    for (int f = 0; f < N; ++f) {
      const int got = out.association.wearers[w].detection[f];
      const int t = truth[w][f];
      // The benchmark's labels agree with this truth wherever both name the wearer.
      if (t >= 0 && labels[f][t] >= 0) {
        EXPECT_EQ(labels[f][t], w) << "frame " << f;
      }
      if (got >= 0 && got != t) ++wrong;
      if (t < 0) continue;
      ++visible;
      const bool limb = HasLimb(DetectionToSmplJoints(synth.detections[f].people[t].keypoints,
                                                       synth.options.keypoint_format));
      with_limb += limb;
      own += got == t;
      own_with_limb += limb && got == t;
    }
    SCOPED_TRACE(StrCat("wearer ", w, ": ", own, "/", visible, " own (", own_with_limb, "/",
                        with_limb, " with a limb), ", wrong, " wrong"));
    ASSERT_GE(visible, 15);
    EXPECT_EQ(wrong, 0);                           // < 1 % of 20 frames
    EXPECT_GE(own_with_limb, 0.99 * with_limb);    // every frame the cost can see
    EXPECT_GE(own, 0.8 * visible);                 // the rest: limb-less fragments (see docs)
  }
}

TEST(AssociateStageTest, NoDetectionsAnywhereIsAnInputError) {
  std::vector<FrameDetections> frames(7);
  try {
    ThrowIfNoDetections(frames, "cap/detections");
    ADD_FAILURE() << "no error";
  } catch (const InputError& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("cap/detections"), std::string::npos) << what;
    EXPECT_NE(what.find("no detections in any of the 7 frames"), std::string::npos) << what;
  }
  frames[3].people.emplace_back();
  EXPECT_NO_THROW(ThrowIfNoDetections(frames, "cap/detections"));
  // Through RunAssociation: a capture whose detection files all list nobody.
  SynthOptions o = SceneOptions(2, 1.0, 5.0);
  o.people = 1;
  o.bystanders = 0;
  o.image_width = 160;
  o.image_height = 120;
  const SynthCapture synth = SynthesizeCapture(o);
  TempDir tmp;
  const std::string folder = tmp.File("capture");
  WriteSynthCapture(synth, folder);
  const Capture capture = ReadCapture(folder);
  for (int f = 0; f < synth.num_video_frames(); ++f) {
    WriteTextAtomically(capture.DetectionPath(f), "{\"version\": 1.3, \"people\": []}\n");
  }
  try {
    RunAssociation(capture, StandInWearers(synth, 1), CameraOf(synth), {}, true);
    ADD_FAILURE() << "no error";
  } catch (const InputError& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("detections"), std::string::npos) << what;
    EXPECT_NE(what.find(StrCat("any of the ", synth.num_video_frames(), " frames")),
              std::string::npos)
        << what;
  }
}

}  // namespace
}  // namespace vipcap
