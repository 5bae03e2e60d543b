#include "datasets/formats/openpose.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <random>

#include "body/body_model.h"
#include "core/error.h"
#include "test_util.h"

namespace vipcap {
namespace {

using testing::InputErrorOf;
using testing::ExpectContains;

using testing::TempDir;
using testing::WriteFileBytes;



FrameDetections RandomFrame(KeypointFormat format, int people, uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> px(0.0, 1920.0), conf(0.0, 1.0);
  FrameDetections frame;
  for (int p = 0; p < people; ++p) {
    PersonKeypoints person;
    person.person_id = p == 0 ? -1 : 7;
    person.keypoints.resize(NumKeypoints(format), 3);
    for (int j = 0; j < NumKeypoints(format); ++j) {
      person.keypoints.row(j) << px(rng), px(rng), conf(rng);
    }
    person.keypoints.row(3).setZero();  // OpenPose's "not detected"
    frame.people.push_back(person);
  }
  return frame;
}

TEST(OpenPose, RoundTripBothFormats) {
  TempDir dir;
  for (KeypointFormat format : {KeypointFormat::kBody25, KeypointFormat::kCoco18}) {
    const FrameDetections frame = RandomFrame(format, 2, 3);
    const std::string path = dir.File("video_000000000000_keypoints.json");
    WriteOpenPoseJson(path, frame, format);
    const FrameDetections back = ReadOpenPoseJson(path, format);
    EXPECT_TRUE(back.file_present);
    ASSERT_EQ(back.people.size(), 2u);
    for (int p = 0; p < 2; ++p) {
      EXPECT_EQ(back.people[p].person_id, frame.people[p].person_id);
      EXPECT_EQ(back.people[p].keypoints, frame.people[p].keypoints);  // exact
    }
  }
}

TEST(OpenPose, ReadsOpenPoseOwnLayout) {
  // As OpenPose 1.7 writes it with --write_json (values shortened, COCO model).
  std::string kp;
  for (int j = 0; j < 18; ++j) kp += (j ? "," : "") + std::to_string(10 * j) + ",5.5,0.9";
  const std::string text = R"({"version":1.3,"people":[{"person_id":[-1],"pose_keypoints_2d":[)" +
                           kp +
                           R"(],"face_keypoints_2d":[],"hand_left_keypoints_2d":[],)"
                           R"("hand_right_keypoints_2d":[],"pose_keypoints_3d":[],)"
                           R"("face_keypoints_3d":[],"hand_left_keypoints_3d":[],)"
                           R"("hand_right_keypoints_3d":[]}]})";
  const FrameDetections frame = ParseOpenPoseJson(text, "f.json", KeypointFormat::kCoco18);
  ASSERT_EQ(frame.people.size(), 1u);
  EXPECT_EQ(frame.people[0].person_id, -1);
  EXPECT_EQ(frame.people[0].keypoints(17, 0), 170.0);
  EXPECT_EQ(frame.people[0].keypoints(17, 1), 5.5);
  EXPECT_EQ(frame.people[0].keypoints(17, 2), 0.9);
  // Scalar person_id (older writers) and no people.
  std::string body25;
  for (int j = 0; j < 25; ++j) body25 += (j ? "," : "") + std::string("0,0,0");
  EXPECT_EQ(
      ParseOpenPoseJson(R"({"people":[{"person_id":3,"pose_keypoints_2d":[)" + body25 + "]}]}",
                        "f.json", KeypointFormat::kBody25)
          .people[0]
          .person_id,
      3);
  EXPECT_TRUE(ParseOpenPoseJson(R"({"version":1.3,"people":[]})", "f.json", KeypointFormat::kBody25)
                  .people.empty());
}

TEST(OpenPose, MissingFramesAreMaskedNotFatal) {
  TempDir dir;
  const std::vector<std::string> paths = {dir.File("a.json"), dir.File("b.json"),
                                          dir.File("c.json")};
  WriteOpenPoseJson(paths[0], RandomFrame(KeypointFormat::kBody25, 1, 1), KeypointFormat::kBody25);
  WriteOpenPoseJson(paths[2], RandomFrame(KeypointFormat::kBody25, 2, 2), KeypointFormat::kBody25);
  int missing = -1;
  const auto frames = ReadOpenPoseSequence(paths, KeypointFormat::kBody25, &missing);
  ASSERT_EQ(frames.size(), 3u);
  EXPECT_EQ(missing, 1);
  EXPECT_TRUE(frames[0].file_present);
  EXPECT_FALSE(frames[1].file_present);
  EXPECT_TRUE(frames[1].people.empty());
  EXPECT_EQ(frames[2].people.size(), 2u);
}

TEST(OpenPose, KeypointTablesAreConsistent) {
  ASSERT_EQ(KeypointNames(KeypointFormat::kBody25).size(), 25u);
  ASSERT_EQ(KeypointNames(KeypointFormat::kCoco18).size(), 18u);
  // COCO-18 is BODY_25 minus MidHip and the feet: the names must agree through the map.
  for (int i = 0; i < 18; ++i) {
    EXPECT_EQ(KeypointNames(KeypointFormat::kCoco18)[i],
              KeypointNames(KeypointFormat::kBody25)[Body25FromCoco18()[i]]);
    EXPECT_EQ(KeypointToSmplJoint(KeypointFormat::kCoco18, i),
              KeypointToSmplJoint(KeypointFormat::kBody25, Body25FromCoco18()[i]));
  }
  // Spot checks against SMPL's names (left/right must not be swapped).
  const auto& smpl = SmplJointNames();
  auto smpl_of = [&](KeypointFormat f, const std::string& name) {
    const auto& names = KeypointNames(f);
    const int k = static_cast<int>(std::find(names.begin(), names.end(), name) - names.begin());
    const int j = KeypointToSmplJoint(f, k);
    return j < 0 ? std::string("none") : smpl[j];
  };
  EXPECT_EQ(smpl_of(KeypointFormat::kBody25, "LWrist"), "left_wrist");
  EXPECT_EQ(smpl_of(KeypointFormat::kBody25, "RKnee"), "right_knee");
  EXPECT_EQ(smpl_of(KeypointFormat::kBody25, "MidHip"), "pelvis");
  EXPECT_EQ(smpl_of(KeypointFormat::kBody25, "LBigToe"), "left_foot");
  EXPECT_EQ(smpl_of(KeypointFormat::kCoco18, "LHip"), "left_hip");
  EXPECT_EQ(smpl_of(KeypointFormat::kCoco18, "RShoulder"), "right_shoulder");
  EXPECT_EQ(smpl_of(KeypointFormat::kCoco18, "Nose"), "none");
  KeypointFormat f;
  EXPECT_TRUE(ParseKeypointFormat("COCO_18", &f));
  EXPECT_EQ(f, KeypointFormat::kCoco18);
  EXPECT_FALSE(ParseKeypointFormat("COCO", &f));
}

TEST(OpenPose, Body25ToCoco18PicksRows) {
  KeypointMatrix body25(25, 3);
  for (int j = 0; j < 25; ++j) body25.row(j) << j, 100 + j, 0.5;
  const KeypointMatrix coco = Body25ToCoco18(body25);
  ASSERT_EQ(coco.rows(), 18);
  EXPECT_EQ(coco(7, 0), 7);     // LWrist
  EXPECT_EQ(coco(8, 0), 9);     // RHip: BODY_25 8 is MidHip
  EXPECT_EQ(coco(17, 1), 118);  // LEar
}

// ---- Malformed input --------------------------------------------------------------------

TEST(OpenPoseMalformed, TruncatedFile) {
  TempDir dir;
  const std::string path = dir.File("video_000000000004_keypoints.json");
  WriteFileBytes(path, "{\"version\":1.3,\n\"people\":[{\"person_id\":[-1],\"pose_keypo");
  ExpectContains(InputErrorOf([&] { ReadOpenPoseJson(path, KeypointFormat::kBody25); }),
                 {path, "not valid JSON", "line 2"});
}

TEST(OpenPoseMalformed, MissingAndWrongKeys) {
  const auto f = KeypointFormat::kBody25;
  ExpectContains(InputErrorOf([&] { ParseOpenPoseJson(R"({"version":1.3})", "f.json", f); }),
                 {"f.json", "missing key 'people'"});
  ExpectContains(InputErrorOf([&] { ParseOpenPoseJson(R"({"people":{}})", "f.json", f); }),
                 {"f.json", "'people' must be an array"});
  ExpectContains(InputErrorOf([&] { ParseOpenPoseJson(R"({"people":[{}]})", "f.json", f); }),
                 {"f.json", "missing key 'people[0].pose_keypoints_2d'"});
  ExpectContains(InputErrorOf([&] {
                   ParseOpenPoseJson(R"({"people":[{"pose_keypoints_2d":"x"}]})", "f.json", f);
                 }),
                 {"'people[0].pose_keypoints_2d' must be an array"});
  ExpectContains(InputErrorOf([&] {
                   ParseOpenPoseJson(R"({"people":[{"person_id":"a","pose_keypoints_2d":[]}]})",
                                     "f.json", f);
                 }),
                 {"'people[0].person_id'"});
  ExpectContains(InputErrorOf([&] { ParseOpenPoseJson("[1,2]", "f.json", f); }),
                 {"f.json", "JSON object"});
}

TEST(OpenPoseMalformed, WrongKeypointCount) {
  // A COCO-18 file read as BODY_25 (the manifest's format is wrong).
  const FrameDetections coco = RandomFrame(KeypointFormat::kCoco18, 2, 5);
  TempDir dir;
  const std::string path = dir.File("f.json");
  WriteOpenPoseJson(path, coco, KeypointFormat::kCoco18);
  ExpectContains(InputErrorOf([&] { ReadOpenPoseJson(path, KeypointFormat::kBody25); }),
                 {path, "people[0].pose_keypoints_2d", "54 values, expected 75", "BODY_25"});
}

TEST(OpenPoseMalformed, NonNumericNullNaNAndNegativeConfidence) {
  const auto f = KeypointFormat::kCoco18;
  std::string values;
  for (int i = 0; i < 54; ++i) values += (i ? "," : "") + std::string(i == 4 ? "null" : "1");
  ExpectContains(InputErrorOf([&] {
                   ParseOpenPoseJson(R"({"people":[{"pose_keypoints_2d":[)" + values + "]}]}",
                                     "f.json", f);
                 }),
                 {"f.json", "people[0].pose_keypoints_2d[4]", "must be a number", "null"});
  // JSON has no NaN: the token is a parse error naming the position.
  std::string nan_values;
  for (int i = 0; i < 54; ++i) nan_values += (i ? "," : "") + std::string(i == 5 ? "NaN" : "1");
  ExpectContains(InputErrorOf([&] {
                   ParseOpenPoseJson(R"({"people":[{"pose_keypoints_2d":[)" + nan_values + "]}]}",
                                     "f.json", f);
                 }),
                 {"f.json", "not valid JSON", "line 1"});
  std::string negative;
  for (int i = 0; i < 54; ++i) negative += (i ? "," : "") + std::string(i == 8 ? "-0.5" : "1");
  ExpectContains(InputErrorOf([&] {
                   ParseOpenPoseJson(R"({"people":[{"pose_keypoints_2d":[)" + negative + "]}]}",
                                     "f.json", f);
                 }),
                 {"f.json", "keypoint 2 (RShoulder)", "negative confidence"});
}

}  // namespace
}  // namespace vipcap
