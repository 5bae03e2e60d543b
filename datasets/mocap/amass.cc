#include "datasets/mocap/amass.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>

#include "core/error.h"

namespace vipcap {

bool AmassOptions::Check() const {
  if (max_betas < 0) return false;
  if (up_axis == AmassUpAxis::kConvertToYUp && !pelvis_rest_joint.allFinite()) return false;
  return true;
}

namespace {

const char* FramerateKey(const NpzFile& npz) {
  if (npz.Has("mocap_framerate")) return "mocap_framerate";
  if (npz.Has("mocap_frame_rate")) return "mocap_frame_rate";
  throw InputError(npz.path(), "missing key 'mocap_framerate' (has: ", [&] {
    std::string keys;
    for (const std::string& k : npz.Keys()) keys += (keys.empty() ? "" : ", ") + k;
    return keys;
  }(), ")");
}

// The first non-finite value's frame (row of a row-major N×cols array), or −1.
int FirstNonFiniteRow(const std::vector<double>& values, int cols) {
  for (size_t i = 0; i < values.size(); ++i) {
    if (!std::isfinite(values[i])) return static_cast<int>(i / cols);
  }
  return -1;
}

}  // namespace

Motion AmassFromNpz(const NpzFile& npz, const AmassOptions& options) {
  VIPCAP_CHECK(options.Check(), "invalid AmassOptions (pelvis_rest_joint must be finite to "
                                "convert to y up; max_betas >= 0)");
  const std::string& path = npz.path();

  // poses
  const NpyArray& poses_array = npz.At("poses");
  const std::vector<int64_t>& ps = poses_array.shape;
  if (ps.size() != 2 || (ps[1] != 72 && ps[1] != 156 && ps[1] != 165)) {
    throw InputError(path, "poses: expected N×72 (SMPL), N×156 (SMPL-H) or N×165 (SMPL-X), found ",
                     poses_array.ShapeString());
  }
  const int n = static_cast<int>(ps[0]);
  const int cols = static_cast<int>(ps[1]);
  const std::vector<double> poses = poses_array.ToDouble(npz.Context("poses"));
  if (int bad = FirstNonFiniteRow(poses, cols); bad >= 0) {
    throw InputError(path, "poses: non-finite value at frame ", bad);
  }

  // trans
  const NpyArray& trans_array = npz.At("trans");
  if (trans_array.shape.size() != 2 || trans_array.shape[1] != 3 || trans_array.shape[0] != n) {
    throw InputError(path, "trans: expected (", n, ", 3) to match poses, found ",
                     trans_array.ShapeString());
  }
  const std::vector<double> trans = trans_array.ToDouble(npz.Context("trans"));
  if (int bad = FirstNonFiniteRow(trans, 3); bad >= 0) {
    throw InputError(path, "trans: non-finite value at frame ", bad);
  }

  // mocap_framerate
  const char* fps_key = FramerateKey(npz);
  const NpyArray& fps_array = npz.At(fps_key);
  if (fps_array.size() != 1) {
    throw InputError(path, fps_key, ": expected a scalar, found shape ", fps_array.ShapeString());
  }
  const double fps = fps_array.ToDouble(npz.Context(fps_key))[0];
  if (!std::isfinite(fps) || fps <= 0.0) {
    throw InputError(path, fps_key, ": must be a positive frame rate, found ", fps);
  }

  Motion motion;
  motion.fps = fps;
  motion.source = path;
  motion.poses.setZero(n, kSmplNumPoseParams);
  motion.trans.resize(n, 3);
  const int body_values = cols == 72 ? 72 : 66;  // SMPL-H/X: joints 0..21 only
  for (int i = 0; i < n; ++i) {
    for (int k = 0; k < body_values; ++k) motion.poses(i, k) = poses[static_cast<size_t>(i) * cols + k];
    for (int c = 0; c < 3; ++c) motion.trans(i, c) = trans[static_cast<size_t>(i) * 3 + c];
  }

  // betas (optional in some exports)
  if (npz.Has("betas")) {
    const std::vector<double> betas = npz.At("betas").ToDouble(npz.Context("betas"));
    const int keep = std::min(static_cast<int>(betas.size()), options.max_betas);
    motion.betas.resize(keep);
    for (int b = 0; b < keep; ++b) {
      if (!std::isfinite(betas[b])) throw InputError(path, "betas: non-finite value at index ", b);
      motion.betas[b] = betas[b];
    }
  }

  // gender (optional): a unicode or bytes string array (AMASS has both); anything else is
  // reported.
  if (npz.Has("gender")) {
    const NpyArray& g = npz.At("gender");
    if (g.kind != NpyKind::kUnicode && g.kind != NpyKind::kBytes) {
      throw InputError(path, "gender: expected a string, found dtype ", g.Descr());
    }
    const std::vector<std::string> strings = g.ToStrings(npz.Context("gender"));
    if (!strings.empty()) motion.gender = strings[0];
  }

  if (options.up_axis == AmassUpAxis::kConvertToYUp) {
    motion = RotateMotionWorld(motion, YUpFromZUp(), options.pelvis_rest_joint);
  }
  return motion;
}

Motion ReadAmass(const std::string& path, const AmassOptions& options) {
  return AmassFromNpz(ReadNpz(path), options);
}

}  // namespace vipcap
