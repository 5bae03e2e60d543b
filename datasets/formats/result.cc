#include "datasets/formats/result.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <set>

#include "core/error.h"
#include "core/npy.h"

namespace vipcap {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

std::string ShapeText(const std::vector<int64_t>& shape) {
  std::string out = "(";
  for (size_t i = 0; i < shape.size(); ++i) {
    out += (i ? ", " : "") + std::to_string(shape[i]);
  }
  return out + (shape.size() == 1 ? ",)" : ")");
}

NpyArray Uint8Array(const std::vector<uint8_t>& values, std::vector<int64_t> shape) {
  NpyArray a;
  a.kind = NpyKind::kUInt;
  a.item_size = 1;
  a.shape = std::move(shape);
  a.data = values;
  VIPCAP_CHECK(static_cast<int64_t>(values.size()) == a.size(), "Uint8Array: ", values.size(),
               " values for shape ", a.ShapeString());
  return a;
}

NpyArray MaskArray(const std::vector<std::vector<bool>>& masks, int64_t n) {
  std::vector<uint8_t> v;
  for (const auto& m : masks) {
    for (bool b : m) v.push_back(b ? 1 : 0);
  }
  return Uint8Array(v, {static_cast<int64_t>(masks.size()), n});
}

// Row-major concatenation of P matrices of equal shape rows × cols.
template <typename Matrix>
NpyArray Stack(const std::vector<Matrix>& mats, int64_t rows, int64_t cols) {
  std::vector<double> v;
  v.reserve(mats.size() * rows * cols);
  for (const Matrix& m : mats) {
    for (int64_t r = 0; r < rows; ++r) {
      for (int64_t c = 0; c < cols; ++c) v.push_back(m(r, c));
    }
  }
  return NpyArray::FromDouble(v, {static_cast<int64_t>(mats.size()), rows, cols});
}

// ---- Reading helpers -----------------------------------------------------------------------

class Reader {
 public:
  explicit Reader(const NpzFile& npz) : npz_(npz) {}

  const NpyArray& At(const std::string& key) const { return npz_.At(key); }
  bool Has(const std::string& key) const { return npz_.Has(key); }
  [[noreturn]] void Fail(const std::string& key, const std::string& what) const {
    throw InputError(npz_.Context(key), what);
  }
  // Checks the shape; −1 entries match anything. `symbolic` names the dimensions, "(P, N, 72)".
  const NpyArray& Shaped(const std::string& key, const std::vector<int64_t>& expected,
                         const std::string& symbolic) const {
    const NpyArray& a = At(key);
    bool ok = a.shape.size() == expected.size();
    for (size_t i = 0; ok && i < expected.size(); ++i) {
      ok = expected[i] < 0 || expected[i] == a.shape[i];
    }
    if (!ok) {
      std::vector<int64_t> shown = expected;
      std::string concrete;
      for (size_t i = 0; i < shown.size(); ++i) {
        concrete +=
            (i ? ", " : "") + (shown[i] < 0 ? std::string("any") : std::to_string(shown[i]));
      }
      Fail(key,
           StrCat("shape ", ShapeText(a.shape), ", expected ", symbolic, " = (", concrete, ")"));
    }
    return a;
  }
  std::vector<double> Doubles(const std::string& key) const {
    const NpyArray& a = At(key);
    if (a.kind != NpyKind::kFloat) {
      Fail(key, StrCat("dtype ", a.Descr(), ", expected a float array (float64)"));
    }
    return a.ToDouble(npz_.Context(key));
  }
  std::vector<int64_t> Ints(const std::string& key) const {
    const NpyArray& a = At(key);
    if (a.kind != NpyKind::kInt && a.kind != NpyKind::kUInt && a.kind != NpyKind::kBool) {
      Fail(key, StrCat("dtype ", a.Descr(), ", expected an integer array"));
    }
    return a.ToInt64(npz_.Context(key));
  }
  std::vector<std::vector<bool>> Mask(const std::string& key, int64_t p, int64_t n) const {
    Shaped(key, {p, n}, "(P, N)");
    const std::vector<int64_t> v = Ints(key);
    std::vector<std::vector<bool>> out(p, std::vector<bool>(n));
    for (int64_t i = 0; i < p; ++i) {
      for (int64_t f = 0; f < n; ++f) {
        const int64_t x = v[i * n + f];
        if (x != 0 && x != 1) {
          Fail(key, StrCat("value ", x, " at [", i, ", ", f, "], a mask holds 0 or 1"));
        }
        out[i][f] = x == 1;
      }
    }
    return out;
  }
  std::vector<std::string> Strings(const std::string& key) const {
    const NpyArray& a = At(key);
    if (a.kind != NpyKind::kUnicode) {
      Fail(key, StrCat("dtype ", a.Descr(), ", expected a unicode string array (<U…)"));
    }
    return a.ToStrings(npz_.Context(key));
  }
  // P arrays of rows × cols from a (P, rows, cols) array.
  template <typename Matrix>
  std::vector<Matrix> Unstack(const std::string& key, int64_t p, int64_t rows, int64_t cols,
                              const std::string& symbolic) const {
    Shaped(key, {p, rows, cols}, symbolic);
    const std::vector<double> v = Doubles(key);
    std::vector<Matrix> out(p, Matrix(rows, cols));
    for (int64_t i = 0; i < p; ++i) {
      for (int64_t r = 0; r < rows; ++r) {
        for (int64_t c = 0; c < cols; ++c) out[i](r, c) = v[(i * rows + r) * cols + c];
      }
    }
    return out;
  }

 private:
  const NpzFile& npz_;
};

}  // namespace

bool Result::Check(std::string* problem) const {
  auto fail = [&](const std::string& what) {
    if (problem) *problem = what;
    return false;
  };
  const size_t p = genders.size();
  if (p == 0) return fail("genders: a result needs at least one person");
  for (size_t i = 0; i < p; ++i) {
    if (genders[i] != "m" && genders[i] != "f" && genders[i] != "n") {
      return fail(StrCat("genders[", i, "]: '", genders[i], "' must be 'm', 'f' or 'n'"));
    }
  }
  if (static_cast<size_t>(betas.rows()) != p || betas.cols() < 1) {
    return fail(StrCat("betas: ", betas.rows(), "×", betas.cols(), ", expected P = ", p,
                       " rows of ≥ 1 coefficients"));
  }
  if (!betas.allFinite()) return fail("betas: non-finite value");
  const int64_t n = num_frames();
  auto sized = [&](const char* key, size_t got) {
    return got == p ? std::string() : StrCat(key, ": ", got, " persons, expected P = ", p);
  };
  for (const std::string& s :
       {sized("poses", poses.size()), sized("trans", trans.size()),
        sized("poses_60Hz", poses_60Hz.size()), sized("trans_60Hz", trans_60Hz.size()),
        sized("jointPositions", joint_positions.size()), sized("poses2d", poses2d.size()),
        sized("campose_valid", campose_valid.size())}) {
    if (!s.empty()) return fail(s);
  }
  const int64_t m = num_frames_60Hz();
  for (size_t i = 0; i < p; ++i) {
    auto rows = [&](const char* key, int64_t got, int64_t want, const char* sym) {
      return got == want ? std::string()
                         : StrCat(key, "[", i, "]: ", got, " frames, expected ", sym, " = ", want);
    };
    for (const std::string& s :
         {rows("poses", poses[i].rows(), n, "N"), rows("trans", trans[i].rows(), n, "N"),
          rows("jointPositions", joint_positions[i].rows(), n, "N"),
          rows("poses2d", static_cast<int64_t>(poses2d[i].size()), n, "N"),
          rows("campose_valid", static_cast<int64_t>(campose_valid[i].size()), n, "N"),
          rows("poses_60Hz", poses_60Hz[i].rows(), m, "M"),
          rows("trans_60Hz", trans_60Hz[i].rows(), m, "M")}) {
      if (!s.empty()) return fail(s);
    }
  }
  if (static_cast<int64_t>(cam_poses.size()) != n) {
    return fail(StrCat("cam_poses: ", cam_poses.size(), " frames, expected N = ", n));
  }
  for (int64_t f = 0; f < n; ++f) {
    const Eigen::Matrix4d& t = cam_poses[f];
    if (t.allFinite() && t.row(3) != Eigen::RowVector4d(0, 0, 0, 1)) {
      return fail(StrCat("cam_poses[", f, "]: last row must be (0, 0, 0, 1)"));
    }
  }
  if (!cam_intrinsics.allFinite()) return fail("cam_intrinsics: non-finite value");
  for (int64_t f = 0; f < n; ++f) {
    if (img_frame_ids[f] < 0 || img_frame_ids[f] >= m) {
      return fail(StrCat("img_frame_ids[", f, "]: ", img_frame_ids[f],
                         " is not an index into the M = ", m, " frames at 60 Hz"));
    }
  }
  if (betas_clothed.size() > 0 && static_cast<size_t>(betas_clothed.rows()) != p) {
    return fail(StrCat("betas_clothed: ", betas_clothed.rows(), " rows, expected P = ", p));
  }
  if (!v_template_clothed.empty()) {
    if (v_template_clothed.size() != p) {
      return fail(
          StrCat("v_template_clothed: ", v_template_clothed.size(), " persons, expected P = ", p));
    }
    for (size_t i = 1; i < p; ++i) {
      if (v_template_clothed[i].rows() != v_template_clothed[0].rows()) {
        return fail(StrCat("v_template_clothed[", i, "]: ", v_template_clothed[i].rows(),
                           " vertices, person 0 has ", v_template_clothed[0].rows()));
      }
    }
  }
  // vipcap extras.
  const bool has_sensors = !sensor_names.empty();
  if (has_sensors && sensor_names.size() != p) {
    return fail(StrCat("vipcap_sensor_names: ", sensor_names.size(), " persons, expected ", p));
  }
  if (!has_sensors &&
      (!global_from_inertial.empty() || !bone_from_sensor.empty() || !heading_drift.empty())) {
    return fail("vipcap_sensor_names: required by the per-sensor vipcap_ arrays");
  }
  for (size_t i = 0; has_sensors && i < p; ++i) {
    std::set<std::string> seen;
    for (const std::string& s : sensor_names[i]) {
      if (s.empty()) return fail(StrCat("vipcap_sensor_names[", i, "]: empty sensor name"));
      if (!seen.insert(s).second) {
        return fail(StrCat("vipcap_sensor_names[", i, "]: '", s, "' twice"));
      }
    }
    const size_t s = sensor_names[i].size();
    if (!global_from_inertial.empty() &&
        (global_from_inertial.size() != p || global_from_inertial[i].size() != s)) {
      return fail(
          StrCat("vipcap_global_from_inertial[", i, "]: does not match the ", s, " sensor names"));
    }
    if (!bone_from_sensor.empty() &&
        (bone_from_sensor.size() != p || bone_from_sensor[i].size() != s)) {
      return fail(
          StrCat("vipcap_bone_from_sensor[", i, "]: does not match the ", s, " sensor names"));
    }
    if (!heading_drift.empty() &&
        (heading_drift.size() != p || static_cast<size_t>(heading_drift[i].rows()) != s ||
         heading_drift[i].cols() != m)) {
      return fail(
          StrCat("vipcap_heading_drift[", i, "]: expected ", s, " sensors × M = ", m, " frames"));
    }
  }
  if (residual_names.empty() != (residual_stats.size() == 0)) {
    return fail("vipcap_residual_names and vipcap_residual_stats: both or neither");
  }
  if (!residual_names.empty() &&
      (static_cast<size_t>(residual_stats.rows()) != p ||
       static_cast<size_t>(residual_stats.cols()) != residual_names.size())) {
    return fail(StrCat("vipcap_residual_stats: ", residual_stats.rows(), "×", residual_stats.cols(),
                       ", expected P × R = ", p, "×", residual_names.size()));
  }
  if (!joint_std.empty()) {
    if (joint_std.size() != p) {
      return fail(StrCat("vipcap_joint_std: ", joint_std.size(), " persons, expected ", p));
    }
    for (size_t i = 0; i < p; ++i) {
      if (joint_std[i].rows() != n || joint_std[i].cols() != 3 * kSmplNumJoints) {
        return fail(StrCat("vipcap_joint_std[", i, "]: ", joint_std[i].rows(), "×",
                           joint_std[i].cols(), ", expected N × 72 = ", n, "×72"));
      }
      for (Eigen::Index k = 0; k < joint_std[i].size(); ++k) {
        const double v = joint_std[i].data()[k];
        if (v < 0.0 || std::isinf(v)) {
          return fail(StrCat("vipcap_joint_std[", i, "]: negative or infinite std ", v));
        }
      }
    }
  }
  if (!frame_valid.empty()) {
    if (frame_valid.size() != p) {
      return fail(StrCat("vipcap_frame_valid: ", frame_valid.size(), " persons, expected ", p));
    }
    for (size_t i = 0; i < p; ++i) {
      if (static_cast<int64_t>(frame_valid[i].size()) != n) {
        return fail(StrCat("vipcap_frame_valid[", i, "]: ", frame_valid[i].size(),
                           " frames, expected N = ", n));
      }
    }
  }
  return true;
}

void WriteResult(const std::string& path, const Result& r) {
  std::string problem;
  VIPCAP_CHECK(r.Check(&problem), "cannot write an invalid result: ", problem);
  const int64_t p = r.num_persons(), n = r.num_frames(), m = r.num_frames_60Hz();
  NpzFile npz(path);
  npz.Set("sequence", NpyArray::FromStrings({r.sequence}, {}));
  npz.Set("genders", NpyArray::FromStrings(r.genders, {p}));
  {
    std::vector<double> v;
    for (int64_t i = 0; i < p; ++i) {
      for (int64_t b = 0; b < r.betas.cols(); ++b) v.push_back(r.betas(i, b));
    }
    npz.Set("betas", NpyArray::FromDouble(v, {p, r.betas.cols()}));
  }
  npz.Set("poses", Stack(r.poses, n, kSmplNumPoseParams));
  npz.Set("trans", Stack(r.trans, n, 3));
  npz.Set("poses_60Hz", Stack(r.poses_60Hz, m, kSmplNumPoseParams));
  npz.Set("trans_60Hz", Stack(r.trans_60Hz, m, 3));
  npz.Set("jointPositions", Stack(r.joint_positions, n, 3 * kSmplNumJoints));
  {
    std::vector<double> v;
    for (const Eigen::Matrix4d& t : r.cam_poses) {
      for (int a = 0; a < 4; ++a) {
        for (int b = 0; b < 4; ++b) v.push_back(t(a, b));
      }
    }
    npz.Set("cam_poses", NpyArray::FromDouble(v, {n, 4, 4}));
    std::vector<double> k;
    for (int a = 0; a < 3; ++a) {
      for (int b = 0; b < 3; ++b) k.push_back(r.cam_intrinsics(a, b));
    }
    npz.Set("cam_intrinsics", NpyArray::FromDouble(k, {3, 3}));
  }
  {
    std::vector<double> v;
    v.reserve(p * n * 3 * kPw3dNumKeypoints);
    for (const auto& person : r.poses2d) {
      for (const Pw3dKeypoints& kp : person) {
        for (int c = 0; c < 3; ++c) {
          for (int j = 0; j < kPw3dNumKeypoints; ++j) v.push_back(kp(c, j));
        }
      }
    }
    npz.Set("poses2d", NpyArray::FromDouble(v, {p, n, 3, kPw3dNumKeypoints}));
  }
  npz.Set("campose_valid", MaskArray(r.campose_valid, n));
  npz.Set("img_frame_ids", NpyArray::FromInt64(r.img_frame_ids, {n}));
  if (r.betas_clothed.size() > 0) {
    std::vector<double> v;
    for (int64_t i = 0; i < p; ++i) {
      for (int64_t b = 0; b < r.betas_clothed.cols(); ++b) v.push_back(r.betas_clothed(i, b));
    }
    npz.Set("betas_clothed", NpyArray::FromDouble(v, {p, r.betas_clothed.cols()}));
  }
  if (!r.v_template_clothed.empty()) {
    npz.Set("v_template_clothed", Stack(r.v_template_clothed, r.v_template_clothed[0].rows(), 3));
  }

  // vipcap extras, sensors padded to S = max S_p.
  npz.Set("vipcap_format", NpyArray::FromStrings({kResultFormatName}, {}));
  npz.Set("vipcap_version", NpyArray::FromInt64({kResultFormatVersion}, {}));
  if (!r.sensor_names.empty()) {
    int64_t s = 0;
    for (const auto& names : r.sensor_names) s = std::max<int64_t>(s, names.size());
    std::vector<std::string> names(p * s);
    for (int64_t i = 0; i < p; ++i) {
      for (size_t j = 0; j < r.sensor_names[i].size(); ++j) names[i * s + j] = r.sensor_names[i][j];
    }
    npz.Set("vipcap_sensor_names", NpyArray::FromStrings(names, {p, s}));
    auto rotations = [&](const std::vector<std::vector<Eigen::Matrix3d>>& rs) {
      std::vector<double> v(p * s * 9, kNaN);
      for (int64_t i = 0; i < p; ++i) {
        for (size_t j = 0; j < rs[i].size(); ++j) {
          for (int a = 0; a < 3; ++a) {
            for (int b = 0; b < 3; ++b) v[((i * s + j) * 3 + a) * 3 + b] = rs[i][j](a, b);
          }
        }
      }
      return NpyArray::FromDouble(v, {p, s, 3, 3});
    };
    if (!r.global_from_inertial.empty()) {
      npz.Set("vipcap_global_from_inertial", rotations(r.global_from_inertial));
    }
    if (!r.bone_from_sensor.empty()) {
      npz.Set("vipcap_bone_from_sensor", rotations(r.bone_from_sensor));
    }
    if (!r.heading_drift.empty()) {
      std::vector<double> v(p * s * m, kNaN);
      for (int64_t i = 0; i < p; ++i) {
        for (int64_t j = 0; j < r.heading_drift[i].rows(); ++j) {
          for (int64_t f = 0; f < m; ++f) v[(i * s + j) * m + f] = r.heading_drift[i](j, f);
        }
      }
      npz.Set("vipcap_heading_drift", NpyArray::FromDouble(v, {p, s, m}));
    }
  }
  if (!r.residual_names.empty()) {
    const int64_t nr = static_cast<int64_t>(r.residual_names.size());
    npz.Set("vipcap_residual_names", NpyArray::FromStrings(r.residual_names, {nr}));
    std::vector<double> v;
    for (int64_t i = 0; i < p; ++i) {
      for (int64_t k = 0; k < nr; ++k) v.push_back(r.residual_stats(i, k));
    }
    npz.Set("vipcap_residual_stats", NpyArray::FromDouble(v, {p, nr}));
  }
  if (!r.frame_valid.empty()) npz.Set("vipcap_frame_valid", MaskArray(r.frame_valid, n));
  if (!r.joint_std.empty()) npz.Set("vipcap_joint_std", Stack(r.joint_std, n, 3 * kSmplNumJoints));
  WriteNpz(path, npz);
}

Result ReadResult(const std::string& path) { return ResultFromArrays(ReadNpz(path)); }

namespace {

// The 3DPW keys every result has: version, sequence, genders, frame ids.
void ReadResultHeader(const Reader& in, Result* r_out) {
  Result& r = *r_out;
  if (in.Has("vipcap_version")) {
    const std::vector<int64_t> v = in.Ints("vipcap_version");
    if (v.size() != 1 || v[0] != kResultFormatVersion) {
      in.Fail("vipcap_version",
              StrCat(v.empty() ? -1 : v[0], " is not supported: this vipcap reads version ",
                     kResultFormatVersion));
    }
  }
  {
    const std::vector<std::string> seq = in.Strings("sequence");
    if (seq.size() != 1) {
      in.Fail("sequence",
              StrCat("shape ", ShapeText(in.At("sequence").shape), ", expected one string"));
    }
    r.sequence = seq[0];
  }
  const NpyArray& genders = in.At("genders");
  if (genders.shape.size() != 1) {
    in.Fail("genders", StrCat("shape ", ShapeText(genders.shape), ", expected (P,)"));
  }
  r.genders = in.Strings("genders");
  const NpyArray& ids = in.At("img_frame_ids");
  if (ids.shape.size() != 1) {
    in.Fail("img_frame_ids", StrCat("shape ", ShapeText(ids.shape), ", expected (N,)"));
  }
  r.img_frame_ids = in.Ints("img_frame_ids");
}

// betas, poses and translations at both rates, joint positions (P persons, N frames, M at 60 Hz).
void ReadResultBodies(const Reader& in, int64_t p, int64_t n, int64_t m, Result* r_out) {
  Result& r = *r_out;
  const NpyArray& betas = in.Shaped("betas", {p, -1}, "(P, B)");
  r.betas.resize(p, betas.shape[1]);
  {
    const std::vector<double> v = in.Doubles("betas");
    for (int64_t i = 0; i < p; ++i) {
      for (int64_t b = 0; b < betas.shape[1]; ++b) r.betas(i, b) = v[i * betas.shape[1] + b];
    }
  }
  r.poses = in.Unstack<PoseMatrix>("poses", p, n, kSmplNumPoseParams, "(P, N, 72)");
  r.trans = in.Unstack<RowMatrixX3d>("trans", p, n, 3, "(P, N, 3)");
  r.poses_60Hz = in.Unstack<PoseMatrix>("poses_60Hz", p, m, kSmplNumPoseParams, "(P, M, 72)");
  r.trans_60Hz = in.Unstack<RowMatrixX3d>("trans_60Hz", p, m, 3, "(P, M, 3)");
  r.joint_positions =
      in.Unstack<JointPositionMatrix>("jointPositions", p, n, 3 * kSmplNumJoints, "(P, N, 72)");
}

// cam_poses (N × 4 × 4) and cam_intrinsics.
void ReadResultCamera(const Reader& in, int64_t n, Result* r) {
  in.Shaped("cam_poses", {n, 4, 4}, "(N, 4, 4)");
  const std::vector<double> v = in.Doubles("cam_poses");
  r->cam_poses.resize(n);
  for (int64_t f = 0; f < n; ++f) {
    for (int a = 0; a < 4; ++a) {
      for (int b = 0; b < 4; ++b) r->cam_poses[f](a, b) = v[(f * 4 + a) * 4 + b];
    }
  }
  in.Shaped("cam_intrinsics", {3, 3}, "(3, 3)");
  const std::vector<double> k = in.Doubles("cam_intrinsics");
  for (int a = 0; a < 3; ++a) {
    for (int b = 0; b < 3; ++b) r->cam_intrinsics(a, b) = k[a * 3 + b];
  }
}

// poses2d (P × N × 3 × 18).
void ReadResultPoses2d(const Reader& in, int64_t p, int64_t n, Result* r) {
  in.Shaped("poses2d", {p, n, 3, kPw3dNumKeypoints}, "(P, N, 3, 18)");
  const std::vector<double> v = in.Doubles("poses2d");
  r->poses2d.assign(p, std::vector<Pw3dKeypoints>(n));
  size_t at = 0;
  for (int64_t i = 0; i < p; ++i) {
    for (int64_t f = 0; f < n; ++f) {
      for (int c = 0; c < 3; ++c) {
        for (int j = 0; j < kPw3dNumKeypoints; ++j) r->poses2d[i][f](c, j) = v[at++];
      }
    }
  }
}

// The optional clothed shape keys.
void ReadResultClothed(const Reader& in, int64_t p, Result* r_out) {
  Result& r = *r_out;
  if (in.Has("betas_clothed")) {
    const NpyArray& bc = in.Shaped("betas_clothed", {p, -1}, "(P, B)");
    const std::vector<double> v = in.Doubles("betas_clothed");
    r.betas_clothed.resize(p, bc.shape[1]);
    for (int64_t i = 0; i < p; ++i) {
      for (int64_t b = 0; b < bc.shape[1]; ++b) r.betas_clothed(i, b) = v[i * bc.shape[1] + b];
    }
  }
  if (in.Has("v_template_clothed")) {
    const NpyArray& vt = in.Shaped("v_template_clothed", {p, -1, 3}, "(P, V, 3)");
    r.v_template_clothed =
        in.Unstack<RowMatrixX3d>("v_template_clothed", p, vt.shape[1], 3, "(P, V, 3)");
  }
}

// vipcap_sensor_names (P × S, empty strings pad); *s: S; per person its sensor count.
std::vector<int> ReadResultSensorNames(const Reader& in, int64_t p, int64_t* s_out, Result* r_out) {
  Result& r = *r_out;
  int64_t& s = *s_out;
  std::vector<int> num_sensors(p, 0);
  if (in.Has("vipcap_sensor_names")) {
    const NpyArray& names = in.Shaped("vipcap_sensor_names", {p, -1}, "(P, S)");
    s = names.shape[1];
    const std::vector<std::string> v = in.Strings("vipcap_sensor_names");
    r.sensor_names.resize(p);
    for (int64_t i = 0; i < p; ++i) {
      bool padding = false;
      for (int64_t j = 0; j < s; ++j) {
        const std::string& name = v[i * s + j];
        if (name.empty()) {
          padding = true;
          continue;
        }
        if (padding) {
          in.Fail("vipcap_sensor_names",
                  StrCat("person ", i, ": name '", name, "' after an empty (padding) entry"));
        }
        r.sensor_names[i].push_back(name);
      }
      num_sensors[i] = static_cast<int>(r.sensor_names[i].size());
    }
  }
  return num_sensors;
}

// A (P, S, 3, 3) per-sensor rotation key.
std::vector<std::vector<Eigen::Matrix3d>> ReadResultRotations(const Reader& in, const std::string& key,
                                                              int64_t p, int64_t s,
                                                              const std::vector<int>& num_sensors) {
  if (!in.Has("vipcap_sensor_names")) in.Fail(key, "needs vipcap_sensor_names");
  in.Shaped(key, {p, s, 3, 3}, "(P, S, 3, 3)");
  const std::vector<double> v = in.Doubles(key);
  std::vector<std::vector<Eigen::Matrix3d>> out(p);
  for (int64_t i = 0; i < p; ++i) {
    out[i].resize(num_sensors[i]);
    for (int j = 0; j < num_sensors[i]; ++j) {
      for (int a = 0; a < 3; ++a) {
        for (int b = 0; b < 3; ++b) out[i][j](a, b) = v[((i * s + j) * 3 + a) * 3 + b];
      }
    }
  }
  return out;
}

// vipcap_heading_drift (P × S × M).
void ReadResultHeadingDrift(const Reader& in, int64_t p, int64_t s, int64_t m,
                            const std::vector<int>& num_sensors, Result* r_out) {
  Result& r = *r_out;
  if (!in.Has("vipcap_sensor_names"))
    in.Fail("vipcap_heading_drift", "needs vipcap_sensor_names");
  in.Shaped("vipcap_heading_drift", {p, s, m}, "(P, S, M)");
  const std::vector<double> v = in.Doubles("vipcap_heading_drift");
  r.heading_drift.resize(p);
  for (int64_t i = 0; i < p; ++i) {
    r.heading_drift[i].resize(num_sensors[i], m);
    for (int j = 0; j < num_sensors[i]; ++j) {
      for (int64_t f = 0; f < m; ++f) r.heading_drift[i](j, f) = v[(i * s + j) * m + f];
    }
  }
}

// vipcap_residual_names (R,) with vipcap_residual_stats (P × R): both or neither.
void ReadResultResidualStats(const Reader& in, int64_t p, Result* r_out) {
  Result& r = *r_out;
  if (in.Has("vipcap_residual_names") != in.Has("vipcap_residual_stats")) {
    in.Fail(in.Has("vipcap_residual_names") ? "vipcap_residual_names" : "vipcap_residual_stats",
            "vipcap_residual_names and vipcap_residual_stats come together");
  }
  if (in.Has("vipcap_residual_names")) {
    const NpyArray& names = in.At("vipcap_residual_names");
    if (names.shape.size() != 1) {
      in.Fail("vipcap_residual_names", StrCat("shape ", ShapeText(names.shape), ", expected (R,)"));
    }
    r.residual_names = in.Strings("vipcap_residual_names");
    const int64_t nr = static_cast<int64_t>(r.residual_names.size());
    in.Shaped("vipcap_residual_stats", {p, nr}, "(P, R)");
    const std::vector<double> v = in.Doubles("vipcap_residual_stats");
    r.residual_stats.resize(p, nr);
    for (int64_t i = 0; i < p; ++i) {
      for (int64_t k = 0; k < nr; ++k) r.residual_stats(i, k) = v[i * nr + k];
    }
  }
}

}  // namespace

Result ResultFromArrays(const NpzFile& npz) {
  const Reader in(npz);
  Result r;
  ReadResultHeader(in, &r);
  const int64_t p = static_cast<int64_t>(r.genders.size());
  const int64_t n = static_cast<int64_t>(r.img_frame_ids.size());
  const NpyArray& p60 = in.Shaped("poses_60Hz", {p, -1, kSmplNumPoseParams}, "(P, M, 72)");
  const int64_t m = p60.shape[1];
  ReadResultBodies(in, p, n, m, &r);
  ReadResultCamera(in, n, &r);
  ReadResultPoses2d(in, p, n, &r);
  r.campose_valid = in.Mask("campose_valid", p, n);
  ReadResultClothed(in, p, &r);

  // vipcap extras.
  int64_t s = 0;
  const std::vector<int> num_sensors = ReadResultSensorNames(in, p, &s, &r);
  if (in.Has("vipcap_global_from_inertial")) {
    r.global_from_inertial = ReadResultRotations(in, "vipcap_global_from_inertial", p, s, num_sensors);
  }
  if (in.Has("vipcap_bone_from_sensor")) {
    r.bone_from_sensor = ReadResultRotations(in, "vipcap_bone_from_sensor", p, s, num_sensors);
  }
  if (in.Has("vipcap_heading_drift")) ReadResultHeadingDrift(in, p, s, m, num_sensors, &r);
  ReadResultResidualStats(in, p, &r);
  if (in.Has("vipcap_frame_valid")) r.frame_valid = in.Mask("vipcap_frame_valid", p, n);
  if (in.Has("vipcap_joint_std")) {
    r.joint_std = in.Unstack<JointPositionMatrix>("vipcap_joint_std", p, n, 3 * kSmplNumJoints,
                                                  "(P, N, 72)");
  }

  std::string problem;
  if (!r.Check(&problem)) {
    throw InputError(npz.Context(problem.substr(0, problem.find_first_of("[:"))), problem);
  }
  return r;
}

}  // namespace vipcap
