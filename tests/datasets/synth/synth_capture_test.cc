// Synthesised capture folders: determinism, reading back with the format's readers (and with
// Python/numpy by the documented format alone), the three motion sources, and folder safety.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <opencv2/imgcodecs.hpp>

#include "body/builtin_model.h"
#include "body/lbs.h"
#include "core/npy.h"
#include "core/rotation.h"
#include "datasets/mocap/amass.h"
#include "datasets/mocap/builtin_motions.h"
#include "datasets/synth/synth.h"
#include "datasets/synth/synth_test_util.h"
#include "test_util.h"

namespace fs = std::filesystem;

namespace vipcap {
namespace {

using testing::ReferenceGlobalFromBone;
using testing::ReferenceVertex;
using testing::RotYForTest;
using testing::SmallSynthOptions;
using testing::TempDir;

// Every regular file under `dir`, relative path → bytes.
std::map<std::string, std::string> FolderContents(const std::string& dir) {
  std::map<std::string, std::string> out;
  for (const auto& e : fs::recursive_directory_iterator(dir)) {
    if (!e.is_regular_file()) continue;
    out[fs::relative(e.path(), dir).string()] = testing::ReadFileBytes(e.path().string());
  }
  return out;
}

// A tiny capture with everything: 2 wearers, 1 bystander, video 160×120, 13 frames.
SynthOptions TinyVideoOptions(SynthProfile profile, uint64_t seed) {
  SynthOptions o = SmallSynthOptions(profile, 0.5, true);
  o.people = 2;
  o.bystanders = 1;
  o.seed = seed;
  return o;
}

TEST(SynthCaptureTest, SameSeedGivesByteIdenticalFolders) {
  TempDir tmp;
  WriteSynthCapture(SynthesizeCapture(TinyVideoOptions(SynthProfile::kRealistic, 4)), tmp.File("a"));
  WriteSynthCapture(SynthesizeCapture(TinyVideoOptions(SynthProfile::kRealistic, 4)), tmp.File("b"));
  WriteSynthCapture(SynthesizeCapture(TinyVideoOptions(SynthProfile::kRealistic, 5)), tmp.File("c"));
  const auto a = FolderContents(tmp.File("a")), b = FolderContents(tmp.File("b")),
             c = FolderContents(tmp.File("c"));
  ASSERT_EQ(a.size(), b.size());
  // capture.json, synth.json, 2 IMU CSVs, camera.yaml, board.json, 13 + 13 frames, 2 npz.
  EXPECT_EQ(a.size(), 2u + 2u + 2u + 13u + 13u + 2u);
  for (const auto& [name, bytes] : a) {
    ASSERT_TRUE(b.count(name)) << name;
    EXPECT_TRUE(bytes == b.at(name)) << name << " differs between two runs with the same seed";
  }
  EXPECT_NE(a.at("imu/person0.csv"), c.at("imu/person0.csv"));
  EXPECT_NE(a.at("detections/000005_keypoints.json"), c.at("detections/000005_keypoints.json"));
  EXPECT_NE(a.at("video/000005.png"), c.at("video/000005.png"));
}

TEST(SynthCaptureTest, ReadsBackWithTheFormatReaders) {
  TempDir tmp;
  const SynthCapture cap = SynthesizeCapture(TinyVideoOptions(SynthProfile::kRealistic, 9));
  WriteSynthCapture(cap, tmp.File("cap"));
  const Capture c = ReadCapture(tmp.File("cap"));
  ASSERT_EQ(c.persons.size(), 2u);
  ASSERT_TRUE(c.video.has_value());
  EXPECT_EQ(c.video->num_frames, 13);
  EXPECT_EQ(c.video_time_offset_s, 0.1);
  EXPECT_EQ(c.VideoFrameTime(3), cap.video_times[3]);
  for (int p = 0; p < 2; ++p) {
    CheckCaptureBodyModel(c, p, BuiltinBodyModel());
    const ImuRecording imu = ReadCaptureImu(c, p);
    EXPECT_EQ(imu.num_sensors(), 10);
    // The CSV round trip: exact numbers (the reader re-normalises quaternions: ~1 ulp).
    double worst_q = 0.0;
    for (int s = 0; s < imu.num_sensors(); ++s) {
      const ImuSensorData& a = imu.sensors[s];
      const ImuSensorData& b = cap.persons[p].imu.sensors[s];
      ASSERT_EQ(a.num_samples(), b.num_samples());
      EXPECT_EQ(a.time_s, b.time_s);
      EXPECT_EQ(a.valid, b.valid);
      for (int k = 0; k < a.num_samples(); ++k) {
        if (!b.valid[k]) continue;
        EXPECT_EQ(a.acc_in_sensor[k], b.acc_in_sensor[k]);
        EXPECT_EQ(a.gyro_in_sensor[k], b.gyro_in_sensor[k]);
        worst_q = std::max(worst_q, (a.inertial_from_sensor[k].coeffs() -
                                     b.inertial_from_sensor[k].coeffs()).cwiseAbs().maxCoeff());
      }
    }
    EXPECT_LT(worst_q, 1e-15);
    EXPECT_EQ(c.persons[p].betas.size(), 10u);
    EXPECT_EQ(c.persons[p].sensors[6].role, SensorRole::kValidation);
  }
  int missing = -1;
  const std::vector<FrameDetections> det = ReadCaptureDetections(c, &missing);
  EXPECT_EQ(missing, 0);
  ASSERT_EQ(det.size(), 13u);
  for (int f = 0; f < 13; ++f) {
    ASSERT_EQ(det[f].people.size(), cap.detections[f].people.size());
    for (size_t i = 0; i < det[f].people.size(); ++i) {
      EXPECT_EQ(det[f].people[i].keypoints, cap.detections[f].people[i].keypoints);
    }
  }
  const CameraIntrinsics k = ReadCaptureCamera(c);
  EXPECT_EQ(k.camera_matrix, cap.intrinsics.camera_matrix);
  EXPECT_EQ(k.image_width, 160);
  const Board board = ReadCaptureBoard(c);
  EXPECT_EQ(board.family, "tag36h11");
  EXPECT_EQ(board.tags.size(), cap.board.tags.size());
  EXPECT_GE(board.tags.size(), 12u);  // at least one pair of 2×3 panels
  const Result ref = ReadResult(c.Resolve(c.reference));
  EXPECT_EQ(ref.num_frames(), 13);
  EXPECT_EQ(ref.poses_60Hz[0], cap.reference.poses_60Hz[0]);
  EXPECT_EQ(ref.sensor_names[1], cap.reference.sensor_names[1]);
  const cv::Mat frame = cv::imread(c.VideoFramePath(12));
  ASSERT_FALSE(frame.empty());
  EXPECT_EQ(frame.cols, 160);
  EXPECT_EQ(frame.rows, 120);
  const NpzFile by = ReadNpz(tmp.File("cap/reference/bystanders.npz"));
  EXPECT_EQ(by.At("poses").shape, (std::vector<int64_t>{1, 13, 72}));
  EXPECT_EQ(by.At("poses2d").shape, (std::vector<int64_t>{1, 13, 3, 18}));
  EXPECT_EQ(by.At("betas").shape, (std::vector<int64_t>{1, 10}));
}

// "Other programs can read it by the documented format alone": Debian's python3 + numpy
// reads capture.json, the IMU CSV (csv module), result.npz and a detection file, and checks
// the documented orientation relation and the 2D projection.
TEST(SynthCaptureTest, PythonReadsItByTheDocumentedFormat) {
  const std::string python = "/usr/bin/python3";
  std::string out;
  if (!fs::exists(python) || testing::RunCommand(python + " -c 'import numpy'", &out) != 0) {
    GTEST_SKIP() << "Debian's /usr/bin/python3 with numpy is not available";
  }
  TempDir tmp;
  SynthOptions o = TinyVideoOptions(SynthProfile::kClean, 6);
  o.bystanders = 0;
  WriteSynthCapture(SynthesizeCapture(o), tmp.File("cap"));
  const std::string script = R"PY(
import csv, json, os, sys
import numpy as np
root = sys.argv[1]
cap = json.load(open(os.path.join(root, "capture.json")))
assert cap["format"] == "vipcap-capture" and cap["version"] == 1
ref = np.load(os.path.join(root, cap["reference"]), allow_pickle=False)
P, N = len(cap["persons"]), cap["video"]["num_frames"]
M = ref["poses_60Hz"].shape[1]
assert ref["poses"].shape == (P, N, 72), ref["poses"].shape
assert ref["cam_poses"].shape == (N, 4, 4)
assert ref["poses2d"].shape == (P, N, 3, 18)
assert ref["img_frame_ids"].shape == (N,)
S = len(cap["persons"][0]["sensors"])
assert ref["vipcap_global_from_inertial"].shape == (P, S, 3, 3)
assert ref["vipcap_heading_drift"].shape == (P, S, M)
# SMPL's kinematic tree (parents) and joint names, to follow a sensor's bone to the root.
parents = [-1, 0, 0, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 9, 9, 12, 13, 14, 16, 17, 18, 19, 20, 21]
names = ["pelvis", "left_hip", "right_hip", "spine1", "left_knee", "right_knee", "spine2",
         "left_ankle", "right_ankle", "spine3", "left_foot", "right_foot", "neck", "left_collar",
         "right_collar", "head", "left_shoulder", "right_shoulder", "left_elbow", "right_elbow",
         "left_wrist", "right_wrist", "left_hand", "right_hand"]
def exp(w):
    t = np.linalg.norm(w)
    if t < 1e-12: return np.eye(3)
    k = w / t
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + np.sin(t) * K + (1 - np.cos(t)) * K @ K
def global_rot(pose, j):
    chain = []
    while j >= 0:
        chain.append(j); j = parents[j]
    R = np.eye(3)
    for j in reversed(chain): R = R @ exp(pose[3 * j:3 * j + 3])
    return R
def quat(w, x, y, z):
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])
worst = 0.0
for p, person in enumerate(cap["persons"]):
    rows = list(csv.DictReader(open(os.path.join(root, person["imu"]))))
    ref_names = list(ref["vipcap_sensor_names"][p])
    for sensor in person["sensors"]:
        s = ref_names.index(sensor["name"])
        G = ref["vipcap_global_from_inertial"][p, s]
        B = ref["vipcap_bone_from_sensor"][p, s]
        mine = [r for r in rows if r["sensor"] == sensor["name"]]
        assert len(mine) == M, (len(mine), M)
        for k in range(0, M, 7):
            r = mine[k]
            assert abs(float(r["time_s"]) - k / cap["imu_rate_hz"]) < 1e-12
            q = quat(*[float(r[c]) for c in ("qw", "qx", "qy", "qz")])
            d = ref["vipcap_heading_drift"][p, s, k]
            Ry = np.array([[np.cos(d), 0, np.sin(d)], [0, 1, 0], [-np.sin(d), 0, np.cos(d)]])
            predicted = Ry @ G @ q @ B.T
            truth = global_rot(ref["poses_60Hz"][p, k], names.index(sensor["bone"]))
            worst = max(worst, np.abs(predicted - truth).max())
assert worst < 1e-9, worst
# Detections of frame 3 are projections K (R X + t) of the reference joints (clean profile).
K, T = ref["cam_intrinsics"], ref["cam_poses"][3]
det = json.load(open(os.path.join(root, cap["detections"]["folder"],
                                  cap["detections"]["pattern"] % 3)))
assert cap["detections"]["format"] == "BODY_25"
neck = []
for p in range(P):
    X = ref["jointPositions"][p, 3].reshape(24, 3)[12]
    x = K @ (T[:3, :3] @ X + T[:3, 3])
    neck.append(x[:2] / x[2])
for person in det["people"]:
    kp = np.array(person["pose_keypoints_2d"]).reshape(25, 3)
    if kp[1, 2] > 0:
        assert min(np.abs(kp[1, :2] - n).max() for n in neck) < 1e-9
print("ok", worst)
)PY";
  testing::WriteFileBytes(tmp.File("check.py"), script);
  ASSERT_EQ(testing::RunCommand(python + " " + tmp.File("check.py") + " " + tmp.File("cap"), &out), 0)
      << out;
  EXPECT_NE(out.find("ok"), std::string::npos) << out;
}

// ---- Motion sources ------------------------------------------------------------------------

// Checks a clean IMU-only capture from `motion`: readable, upright on the floor, orientations
// consistent with the reference.
void CheckCleanCaptureFrom(const std::string& motion, double seconds) {
  TempDir tmp;
  SynthOptions o = SmallSynthOptions(SynthProfile::kClean, seconds, false);
  o.motion = motion;
  o.people = 2;
  WriteSynthCapture(SynthesizeCapture(o), tmp.File("cap"));
  const Capture c = ReadCapture(tmp.File("cap"));
  const Result ref = ReadResult(c.Resolve(c.reference));
  ASSERT_EQ(ref.num_persons(), 2);
  const int M = ref.num_frames_60Hz();
  EXPECT_EQ(M, static_cast<int>(std::floor(seconds * 60 + 1e-9)) + 1);
  const BodyModel& model = BuiltinBodyModel();
  for (int p = 0; p < 2; ++p) {
    const ImuRecording imu = ReadCaptureImu(c, p);
    double worst = 0.0, min_y = 1e9, head_above = 1e9;
    for (int k = 0; k < M; k += 5) {
      const RowMatrixX3d v = [&] {
        const Eigen::VectorXd b = ref.betas.row(p).transpose();
        BodyEvaluation e = EvaluateBody(model, ref.poses_60Hz[p].row(k).transpose(), b,
                                        ref.trans_60Hz[p].row(k).transpose());
        head_above = std::min(head_above, e.joints(kHead, 1) - e.joints(kPelvis, 1));
        return e.vertices;
      }();
      min_y = std::min(min_y, v.col(1).minCoeff());
      for (size_t s = 0; s < imu.sensors.size(); ++s) {
        const Eigen::Matrix3d predicted = ref.global_from_inertial[p][s] *
                                          imu.sensors[s].inertial_from_sensor[k].toRotationMatrix() *
                                          ref.bone_from_sensor[p][s].transpose();
        const Eigen::Matrix3d truth =
            ReferenceGlobalFromBone(ref, p, c.persons[p].sensors[s].bone_joint, k);
        worst = std::max(worst, (predicted - truth).cwiseAbs().maxCoeff());
      }
    }
    EXPECT_LT(worst, 1e-9) << motion;
    EXPECT_NEAR(min_y, 0.0, 0.05) << motion << ": the body stands on the floor y = 0";
    EXPECT_GT(head_above, 0.3) << motion << ": upright (y up)";
  }
}

TEST(SynthSourcesTest, BuiltinMotions) {
  for (const std::string& name : BuiltinMotionNames()) CheckCleanCaptureFrom("builtin:" + name, 1.0);
}

TEST(SynthSourcesTest, AmassNpz) {
  // An AMASS-like SMPL-H file: the built-in walk at 120 Hz re-expressed in AMASS's z-up world.
  TempDir tmp;
  Motion walk = MakeBuiltinMotion("walk", 120.0, 3.0);
  const Eigen::Vector3d j0 = BuiltinBodyModel().joint_template().row(0).transpose();
  walk = RotateMotionWorld(walk, YUpFromZUp().transpose(), j0);
  const int n = walk.num_frames();
  std::vector<double> poses(n * 156, 0.0), trans(n * 3);
  for (int i = 0; i < n; ++i) {
    for (int c = 0; c < 66; ++c) poses[i * 156 + c] = walk.poses(i, c);
    for (int c = 0; c < 3; ++c) trans[i * 3 + c] = walk.trans(i, c);
  }
  NpzFile npz;
  npz.Set("poses", NpyArray::FromDouble(poses, {n, 156}));
  npz.Set("trans", NpyArray::FromDouble(trans, {n, 3}));
  npz.Set("betas", NpyArray::FromDouble(std::vector<double>(16, 0.0), {16}));
  npz.Set("mocap_framerate", NpyArray::FromDouble({120.0}, {}));
  npz.Set("gender", NpyArray::FromStrings({"male"}, {}));
  WriteNpz(tmp.File("walk_poses.npz"), npz);
  CheckCleanCaptureFrom(tmp.File("walk_poses.npz"), 2.0);
}

TEST(SynthSourcesTest, CmuBvh) {
  VIPCAP_REQUIRE_SHARED_DATA("cmu-mocap/131_03.bvh");
  CheckCleanCaptureFrom(shared_data, 1.5);
}

TEST(SynthSourcesTest, FileMotionsAreTrimmedAndOffsetPerPerson) {
  VIPCAP_REQUIRE_SHARED_DATA("cmu-mocap/131_03.bvh");
  SynthOptions o = SmallSynthOptions(SynthProfile::kClean, 1.0, false);
  o.motion = shared_data;
  o.people = 2;
  const SynthCapture cap = SynthesizeCapture(o);
  EXPECT_NEAR(cap.duration_s, 1.0, 1e-9);
  // Wearer 1 starts 0.5 s later in the file: its poses are not wearer 0's.
  EXPECT_GT((cap.persons[0].motion.poses - cap.persons[1].motion.poses).cwiseAbs().maxCoeff(), 0.05);
}

// ---- Folder safety ---------------------------------------------------------------------------

TEST(SynthCaptureTest, RefusesNonEmptyFoldersAndReplacesOnlyItsOwnFiles) {
  TempDir tmp;
  const SynthCapture cap = SynthesizeCapture(SmallSynthOptions(SynthProfile::kClean, 1.0, false));
  // A folder with someone else's file: refused, even with replace.
  fs::create_directories(tmp.File("other"));
  testing::WriteFileBytes(tmp.File("other/notes.txt"), "mine");
  EXPECT_THROW(WriteSynthCapture(cap, tmp.File("other")), InputError);
  try {
    WriteSynthCapture(cap, tmp.File("other"), SynthOverwrite::kReplacePrevious);
    FAIL() << "replaced a folder that is not a synth output";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("not a previous `vipcap synth` output"), std::string::npos)
        << e.what();
  }
  EXPECT_EQ(testing::ReadFileBytes(tmp.File("other/notes.txt")), "mine");
  // A previous synth output: refused without replace; with replace its files are replaced and
  // a user's extra file survives.
  WriteSynthCapture(cap, tmp.File("cap"));
  testing::WriteFileBytes(tmp.File("cap/notes.txt"), "keep me");
  try {
    WriteSynthCapture(cap, tmp.File("cap"));
    FAIL() << "wrote into a non-empty folder";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("not empty"), std::string::npos) << e.what();
  }
  SynthOptions longer = SmallSynthOptions(SynthProfile::kClean, 2.0, false);
  WriteSynthCapture(SynthesizeCapture(longer), tmp.File("cap"), SynthOverwrite::kReplacePrevious);
  EXPECT_EQ(testing::ReadFileBytes(tmp.File("cap/notes.txt")), "keep me");
  const Capture c = ReadCapture(tmp.File("cap"));
  EXPECT_EQ(ReadCaptureImu(c, 0).sensors[0].num_samples(), 121);
  // An empty existing folder is fine.
  fs::create_directories(tmp.File("empty"));
  WriteSynthCapture(cap, tmp.File("empty"));
  EXPECT_TRUE(fs::exists(tmp.File("empty/capture.json")));
}

}  // namespace
}  // namespace vipcap

#include <apriltag/apriltag.h>
#include <apriltag/tag36h11.h>

#include "datasets/synth/render.h"

namespace vipcap {
namespace {

// The rendered boards decode with libapriltag as the ids board.json lists, at the pixels the
// reference camera projects board.json's world corners to. libapriltag reports pixel
// coordinates with (0, 0) at the top-left corner of the top-left pixel, i.e. +0.5 px from
// OpenCV's convention (measured here: mean offset ≈ (0.48, 0.47) px), which is removed first.
TEST(SynthCaptureTest, RenderedTagsDecodeAtTheProjectedBoardCorners) {
  SynthOptions o = SmallSynthOptions(SynthProfile::kClean, 0.5, true);
  o.image_width = 320;
  o.image_height = 240;
  o.render_supersample = 2;
  o.scene_texture_pixels = 256;
  const SynthCapture cap = SynthesizeCapture(o);
  const Scene scene = MakeSynthScene(cap);
  apriltag_family_t* family = tag36h11_create();
  apriltag_detector_t* detector = apriltag_detector_create();
  apriltag_detector_add_family(detector, family);
  detector->quad_decimate = 1.0;
  detector->nthreads = 1;
  int tags = 0;
  double sum = 0.0, worst = 0.0;
  for (int f : {0, 6, 12}) {
    const std::vector<uint8_t> png = RenderSynthFramePng(cap, scene, f);
    cv::Mat gray = cv::imdecode(png, cv::IMREAD_GRAYSCALE);
    ASSERT_EQ(gray.cols, 320);
    image_u8_t im = {gray.cols, gray.rows, static_cast<int32_t>(gray.step), gray.data};
    zarray_t* detections = apriltag_detector_detect(detector, &im);
    for (int i = 0; i < zarray_size(detections); ++i) {
      apriltag_detection_t* det;
      zarray_get(detections, i, &det);
      const BoardTag* tag = cap.board.Find(det->id);
      ASSERT_NE(tag, nullptr) << "decoded id " << det->id << " is not on the board";
      for (int c = 0; c < 4; ++c) {
        Eigen::Vector2d px;
        ASSERT_TRUE(ProjectSynthPoint(cap.intrinsics.camera_matrix, cap.cam_from_world[f],
                                      tag->corners_in_board[c], &px));
        const double e = std::hypot(det->p[c][0] - 0.5 - px.x(), det->p[c][1] - 0.5 - px.y());
        sum += e;
        worst = std::max(worst, e);
      }
      ++tags;
    }
    apriltag_detections_destroy(detections);
  }
  apriltag_detector_destroy(detector);
  tag36h11_destroy(family);
  EXPECT_GE(tags, 3 * 6);  // at least one full panel per frame
  EXPECT_LT(sum / (4 * tags), 0.5);
  EXPECT_LT(worst, 1.5);
}

}  // namespace
}  // namespace vipcap
