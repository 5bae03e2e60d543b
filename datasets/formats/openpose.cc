#include "datasets/formats/openpose.h"

#include <cmath>
#include <filesystem>
#include <nlohmann/json.hpp>

#include "body/body_model.h"
#include "core/error.h"
#include "core/file_util.h"

namespace vipcap {
namespace {

using nlohmann::json;

const std::vector<std::string>& Body25Names() {
  static const std::vector<std::string> names = {
      "Nose",   "Neck",    "RShoulder", "RElbow", "RWrist", "LShoulder", "LElbow",
      "LWrist", "MidHip",  "RHip",      "RKnee",  "RAnkle", "LHip",      "LKnee",
      "LAnkle", "REye",    "LEye",      "REar",   "LEar",   "LBigToe",   "LSmallToe",
      "LHeel",  "RBigToe", "RSmallToe", "RHeel"};
  return names;
}

const std::vector<std::string>& Coco18Names() {
  static const std::vector<std::string> names = {
      "Nose",  "Neck",   "RShoulder", "RElbow", "RWrist", "LShoulder", "LElbow", "LWrist", "RHip",
      "RKnee", "RAnkle", "LHip",      "LKnee",  "LAnkle", "REye",      "LEye",   "REar",   "LEar"};
  return names;
}

// SMPL joint of each BODY_25 keypoint (-1: none).
const std::vector<int>& Body25ToSmpl() {
  // clang-format off
  static const std::vector<int> map = {
      -1,              // 0 Nose
      kNeck,           // 1 Neck (between the shoulders; SMPL's neck joint is at the neck base)
      kRightShoulder,  // 2 RShoulder
      kRightElbow,     // 3 RElbow
      kRightWrist,     // 4 RWrist
      kLeftShoulder,   // 5 LShoulder
      kLeftElbow,      // 6 LElbow
      kLeftWrist,      // 7 LWrist
      kPelvis,         // 8 MidHip (approximate)
      kRightHip,       // 9 RHip
      kRightKnee,      // 10 RKnee
      kRightAnkle,     // 11 RAnkle
      kLeftHip,        // 12 LHip
      kLeftKnee,       // 13 LKnee
      kLeftAnkle,      // 14 LAnkle
      -1, -1, -1, -1,  // 15-18 REye, LEye, REar, LEar
      kLeftFoot,       // 19 LBigToe (SMPL's foot joint sits at the toe base)
      -1, -1,          // 20-21 LSmallToe, LHeel
      kRightFoot,      // 22 RBigToe
      -1, -1};         // 23-24 RSmallToe, RHeel
  // clang-format on
  return map;
}

}  // namespace

int NumKeypoints(KeypointFormat format) {
  return format == KeypointFormat::kBody25 ? kBody25NumKeypoints : kCoco18NumKeypoints;
}

const char* KeypointFormatName(KeypointFormat format) {
  return format == KeypointFormat::kBody25 ? "BODY_25" : "COCO_18";
}

bool ParseKeypointFormat(const std::string& name, KeypointFormat* format) {
  if (name == "BODY_25") {
    *format = KeypointFormat::kBody25;
    return true;
  }
  if (name == "COCO_18") {
    *format = KeypointFormat::kCoco18;
    return true;
  }
  return false;
}

const std::vector<std::string>& KeypointNames(KeypointFormat format) {
  return format == KeypointFormat::kBody25 ? Body25Names() : Coco18Names();
}

const std::vector<int>& Body25FromCoco18() {
  static const std::vector<int> map = {0,  1,  2,  3,  4,  5,  6,  7,  9,
                                       10, 11, 12, 13, 14, 15, 16, 17, 18};
  return map;
}

int KeypointToSmplJoint(KeypointFormat format, int keypoint) {
  VIPCAP_CHECK(keypoint >= 0 && keypoint < NumKeypoints(format), "keypoint ", keypoint,
               " out of range for ", KeypointFormatName(format));
  const int body25 = format == KeypointFormat::kBody25 ? keypoint : Body25FromCoco18()[keypoint];
  return Body25ToSmpl()[body25];
}

KeypointMatrix Body25ToCoco18(const KeypointMatrix& body25) {
  VIPCAP_CHECK(body25.rows() == kBody25NumKeypoints, "expected 25 BODY_25 rows, got ",
               body25.rows());
  KeypointMatrix coco(kCoco18NumKeypoints, 3);
  for (int i = 0; i < kCoco18NumKeypoints; ++i) coco.row(i) = body25.row(Body25FromCoco18()[i]);
  return coco;
}

FrameDetections ParseOpenPoseJson(const std::string& text, const std::string& path,
                                  KeypointFormat format) {
  json doc;
  try {
    doc = json::parse(text);
  } catch (const json::parse_error& e) {
    // e.what() reads "[json.exception.parse_error.101] parse error at line 3, column 7: ...".
    throw InputError(path, "not valid JSON (truncated file?): ", e.what());
  }
  if (!doc.is_object()) throw InputError(path, "top level must be a JSON object");
  auto people_it = doc.find("people");
  if (people_it == doc.end()) throw InputError(path, "missing key 'people'");
  if (!people_it->is_array()) throw InputError(path, "key 'people' must be an array");

  const int k = NumKeypoints(format);
  FrameDetections frame;
  frame.file_present = true;
  for (size_t p = 0; p < people_it->size(); ++p) {
    const json& person = (*people_it)[p];
    const std::string key = StrCat("people[", p, "]");
    if (!person.is_object()) throw InputError(path, "key '", key, "' must be an object");
    PersonKeypoints out;
    auto id_it = person.find("person_id");
    if (id_it != person.end()) {
      const json* id = &*id_it;
      if (id->is_array()) {
        if (id->size() != 1) {
          throw InputError(path, "key '", key, ".person_id' must hold one integer, has ",
                           id->size(), " values");
        }
        id = &(*id)[0];
      }
      if (!id->is_number_integer()) {
        throw InputError(path, "key '", key, ".person_id' must be an integer (or [integer])");
      }
      out.person_id = id->get<int>();
    }
    auto kp_it = person.find("pose_keypoints_2d");
    const std::string kp_key = key + ".pose_keypoints_2d";
    if (kp_it == person.end()) throw InputError(path, "missing key '", kp_key, "'");
    if (!kp_it->is_array()) throw InputError(path, "key '", kp_key, "' must be an array");
    if (static_cast<int>(kp_it->size()) != 3 * k) {
      throw InputError(path, "key '", kp_key, "': ", kp_it->size(), " values, expected ", 3 * k,
                       " (", KeypointFormatName(format), ": ", k,
                       " keypoints × x, y, c; is the manifest's detections.format right?)");
    }
    out.keypoints.resize(k, 3);
    for (int i = 0; i < 3 * k; ++i) {
      const json& v = (*kp_it)[i];
      if (!v.is_number()) {
        throw InputError(path, "key '", kp_key, "[", i, "]' must be a number, got ", v.type_name());
      }
      const double value = v.get<double>();
      if (!std::isfinite(value)) {
        throw InputError(path, "key '", kp_key, "[", i, "]' is not finite");
      }
      out.keypoints(i / 3, i % 3) = value;
    }
    for (int j = 0; j < k; ++j) {
      if (out.keypoints(j, 2) < 0.0) {
        throw InputError(path, "key '", kp_key, "': keypoint ", j, " (", KeypointNames(format)[j],
                         ") has negative confidence ", out.keypoints(j, 2));
      }
    }
    frame.people.push_back(std::move(out));
  }
  return frame;
}

FrameDetections ReadOpenPoseJson(const std::string& path, KeypointFormat format) {
  return ParseOpenPoseJson(ReadFileText(path), path, format);
}

void WriteOpenPoseJson(const std::string& path, const FrameDetections& frame,
                       KeypointFormat format) {
  const int k = NumKeypoints(format);
  json doc;
  doc["version"] = 1.3;
  doc["people"] = json::array();
  for (const PersonKeypoints& person : frame.people) {
    VIPCAP_CHECK(person.keypoints.rows() == k, "person with ", person.keypoints.rows(),
                 " keypoints written as ", KeypointFormatName(format));
    json p;
    p["person_id"] = json::array({person.person_id});
    json values = json::array();
    for (int j = 0; j < k; ++j) {
      for (int c = 0; c < 3; ++c) values.push_back(person.keypoints(j, c));
    }
    p["pose_keypoints_2d"] = std::move(values);
    for (const char* empty : {"face_keypoints_2d", "hand_left_keypoints_2d",
                              "hand_right_keypoints_2d", "pose_keypoints_3d", "face_keypoints_3d",
                              "hand_left_keypoints_3d", "hand_right_keypoints_3d"}) {
      p[empty] = json::array();
    }
    doc["people"].push_back(std::move(p));
  }
  WriteTextAtomically(path, doc.dump() + "\n");
}

std::vector<FrameDetections> ReadOpenPoseSequence(const std::vector<std::string>& paths,
                                                  KeypointFormat format, int* num_missing) {
  std::vector<FrameDetections> frames;
  frames.reserve(paths.size());
  int missing = 0;
  for (const std::string& path : paths) {
    std::error_code ec;
    if (!std::filesystem::exists(path, ec)) {
      FrameDetections none;
      none.file_present = false;
      frames.push_back(std::move(none));
      ++missing;
      continue;
    }
    frames.push_back(ReadOpenPoseJson(path, format));
  }
  if (num_missing) *num_missing = missing;
  return frames;
}

}  // namespace vipcap
