// 3DPW's files as vipcap reads them (docs/evaluation.md, "3DPW pickles and challenge
// predictions"):
//  * a sequence pickle (3DPW's sequenceFiles/<split>/<sequence>.pkl, or what
//    scripts/export_3dpw_pkl.py writes) becomes the arrays of a result.npz: a per-person list of
//    equal-shaped arrays is stacked to (P, ...), as np.array(list) does, a str to a scalar
//    string, a list of str to (P,) strings; None, empty lists and lists of None are absent
//    keys. ResultFromArrays (datasets/formats/result.h) then validates them exactly as a result.npz;
//  * a 3DPW challenge prediction (.pkl or .npz) holds per person only `jointPositions`
//    (N × 24 × 3, m, camera frame of each image) and optionally `orientations` (N × 9 × 3 × 3,
//    camera_from_part rotations of SMPL joints 0, 1, 2, 4, 5, 16, 17, 18, 19), as 3DPW's
//    evaluate.py reads predictions.
// The file kind is told by content (a zip is an npz, 0x80 a pickle), not by the extension.
#pragma once

#include <string>

#include "core/npy.h"
#include "datasets/eval/evaluate_result.h"  // JointPrediction
#include "datasets/formats/pickle.h"
#include "datasets/formats/result.h"

namespace vipcap {

// The top-level dict of a pickle as arrays. Values that do not convert (ragged lists, dicts,
// numbers mixed with strings) are an InputError naming the key when the key is one vipcap reads
// (3DPW's keys, vipcap_*, orientations), and are left out otherwise.
NpzFile PickleToArrays(const Pickle& pickle);
// An .npz, or a pickle converted by PickleToArrays.
NpzFile ReadResultArrays(const std::string& path);

// A result.npz or a 3DPW sequence pickle as a Result.
Result ReadResultOrPw3dPickle(const std::string& path);

// True for a 3DPW challenge prediction: jointPositions without poses_60Hz (a result has both).
bool IsJointPrediction(const NpzFile& arrays);
// jointPositions (P, N, 24, 3) and, if present, orientations (P, N, 9, 3, 3); InputError naming
// the file and key otherwise (a (P, N, 72) jointPositions is a result's, in the world frame).
JointPrediction JointPredictionFromArrays(const NpzFile& arrays);

}  // namespace vipcap
