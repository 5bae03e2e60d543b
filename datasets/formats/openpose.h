// Per-frame 2D detections in OpenPose's JSON (--write_json), BODY_25 or COCO-18 keypoints
// (docs/capture-format.md, "2D detections").
//
// One file per video frame: {"version": 1.3, "people": [{"person_id": [-1],
// "pose_keypoints_2d": [x0, y0, c0, x1, y1, c1, ...], ...}, ...]}. x, y are pixels in the image
// frame (OpenCV's: origin at the centre of the top-left pixel, x right, y down) — OpenPose's
// default --keypoint_scale 0; normalised coordinates are not detected and must not be used. c is
// the detector's confidence in [0, 1]; OpenPose writes (0, 0, 0) for a keypoint it did not find,
// and vipcap treats c = 0 as "missing" (tier 3: masked, never an error). Other keys (face, hands,
// 3D, part candidates) are ignored.
#pragma once

#include <Eigen/Core>
#include <string>
#include <vector>

namespace vipcap {

enum class KeypointFormat { kBody25, kCoco18 };

inline constexpr int kBody25NumKeypoints = 25;
inline constexpr int kCoco18NumKeypoints = 18;

int NumKeypoints(KeypointFormat format);
// "BODY_25" / "COCO_18", the spelling capture.json uses.
const char* KeypointFormatName(KeypointFormat format);
// Parses "BODY_25" / "COCO_18"; false if unknown.
bool ParseKeypointFormat(const std::string& name, KeypointFormat* format);
// OpenPose's keypoint names in its order ("Nose", "Neck", "RShoulder", ...).
const std::vector<std::string>& KeypointNames(KeypointFormat format);

// The SMPL joint (body/body_model.h SmplJoint) a keypoint corresponds to, or -1 when no SMPL
// joint does (nose, eyes, ears, small toes, heels). The correspondences are approximate where
// the skeletons differ: OpenPose's hips lie lower and more lateral than SMPL's hip joints,
// MidHip is near but not at SMPL's pelvis joint, and the big toes are matched to SMPL's foot
// (toe) joints. docs/capture-format.md has the table.
int KeypointToSmplJoint(KeypointFormat format, int keypoint);

// BODY_25 keypoint index of each COCO-18 keypoint (COCO-18 is BODY_25 without MidHip and the
// feet, with the hips onwards shifted): kBody25FromCoco18[coco] = body25.
const std::vector<int>& Body25FromCoco18();

using KeypointMatrix = Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>;

// One detected person: K×3 rows (x px, y px, confidence).
struct PersonKeypoints {
  int person_id = -1;  // OpenPose's person_id (-1 = not tracked)
  KeypointMatrix keypoints;
};

struct FrameDetections {
  bool file_present = true;             // false: no file for this frame (nothing detected)
  std::vector<PersonKeypoints> people;  // in file order
};

// Reads one OpenPose JSON file. InputError naming the file and key for: invalid JSON (with
// OpenPose's line/column), a missing or non-array "people", a non-object person, a missing or
// non-array "pose_keypoints_2d", a non-numeric or non-finite value (JSON has no NaN; null is
// rejected), and a keypoint count that does not match `format` ("people[1].pose_keypoints_2d:
// 54 values, expected 75 (BODY_25: 25 keypoints × x, y, c)"). A person with an empty
// pose_keypoints_2d (OpenPose without body) is an error too. A negative confidence is an error.
FrameDetections ReadOpenPoseJson(const std::string& path, KeypointFormat format);
// Same, from text in memory; `path` names it in errors.
FrameDetections ParseOpenPoseJson(const std::string& text, const std::string& path,
                                  KeypointFormat format);

// Writes OpenPose's layout: version 1.3, person_id as a one-element array, the face/hand/3D
// arrays empty. Values in shortest round-trip form (exact round trip). Atomic.
void WriteOpenPoseJson(const std::string& path, const FrameDetections& frame,
                       KeypointFormat format);

// Reads a sequence: frame f from paths[f]. A missing file gives an empty, file_present = false
// frame (masked, counted in *num_missing if non-null); a malformed one throws.
std::vector<FrameDetections> ReadOpenPoseSequence(const std::vector<std::string>& paths,
                                                  KeypointFormat format,
                                                  int* num_missing = nullptr);

// BODY_25 → COCO-18 keypoints (rows picked with Body25FromCoco18), e.g. for 3DPW's poses2d.
KeypointMatrix Body25ToCoco18(const KeypointMatrix& body25);

}  // namespace vipcap
