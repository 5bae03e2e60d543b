#include "datasets/eval/pw3d_files.h"

#include <set>

#include "core/error.h"
#include "core/file_util.h"

namespace vipcap {
namespace {

// The keys a Result or a challenge prediction reads: a value that does not convert is an error
// for these and ignored for any other key.
bool KeyIsRead(const std::string& key) {
  static const std::set<std::string> keys = {
      "sequence",       "genders",        "betas",         "poses",        "trans",
      "poses_60Hz",     "trans_60Hz",     "jointPositions", "cam_poses",   "cam_intrinsics",
      "poses2d",        "campose_valid",  "img_frame_ids", "betas_clothed", "v_template_clothed",
      "orientations"};
  return keys.count(key) > 0 || key.rfind("vipcap_", 0) == 0;
}

// A nested value flattened in C order: numbers (and bools) or strings, with numpy's shape.
struct Flat {
  enum Kind { kEmpty, kBool, kInt, kFloat, kString } kind = kEmpty;
  std::vector<int64_t> shape;
  std::vector<double> reals;       // every number (kBool, kInt, kFloat)
  std::vector<int64_t> integers;   // kBool, kInt
  std::vector<std::string> strings;
};

struct Unconvertible {
  std::string why;
};

Flat::Kind NumberKind(NpyKind kind) {
  switch (kind) {
    case NpyKind::kBool: return Flat::kBool;
    case NpyKind::kInt: case NpyKind::kUInt: return Flat::kInt;
    case NpyKind::kFloat: return Flat::kFloat;
    default: return Flat::kString;
  }
}

Flat FlattenArray(const NpyArray& a, const std::string& context) {
  Flat f;
  f.shape = a.shape;
  f.kind = NumberKind(a.kind);
  if (f.kind == Flat::kString) {
    f.strings = a.ToStrings(context);
  } else {
    f.reals = a.ToDouble(context);
    if (f.kind != Flat::kFloat) f.integers = a.ToInt64(context);
  }
  return f;
}

Flat Flatten(const PickleObject& o, const std::string& context, int depth);

// A list or tuple: numpy stacks equal-shaped items; the kind is the widest item kind.
Flat FlattenSequence(const PickleObject& o, const std::string& context, int depth) {
  Flat out;
  out.shape = {static_cast<int64_t>(o.items.size())};
  if (o.items.empty()) out.kind = Flat::kFloat;  // np.array([]) is float64
  for (size_t i = 0; i < o.items.size(); ++i) {
    Flat item = Flatten(*o.items[i], context, depth + 1);
    if (i == 0) {
      out.shape.insert(out.shape.end(), item.shape.begin(), item.shape.end());
      out.kind = item.kind;
    } else if (!std::equal(item.shape.begin(), item.shape.end(), out.shape.begin() + 1,
                           out.shape.end()) || item.shape.size() + 1 != out.shape.size()) {
      throw Unconvertible{StrCat("item ", i, " is a ", o.items[i]->TypeName(),
                                 ", unlike item 0 (a ", o.items[0]->TypeName(), ")")};
    }
    if ((item.kind == Flat::kString) != (out.kind == Flat::kString)) {
      throw Unconvertible{"mixes strings and numbers"};
    }
    out.kind = std::max(out.kind, item.kind);
    out.reals.insert(out.reals.end(), item.reals.begin(), item.reals.end());
    out.integers.insert(out.integers.end(), item.integers.begin(), item.integers.end());
    out.strings.insert(out.strings.end(), item.strings.begin(), item.strings.end());
  }
  if (out.kind == Flat::kFloat) out.integers.clear();
  return out;
}

Flat Flatten(const PickleObject& o, const std::string& context, int depth) {
  if (depth > 8) throw Unconvertible{"nested more than 8 levels deep"};
  Flat f;
  switch (o.type) {
    case PickleType::kArray: return FlattenArray(o.array, context);
    case PickleType::kList: case PickleType::kTuple: return FlattenSequence(o, context, depth);
    case PickleType::kBool: case PickleType::kInt:
      f.kind = o.type == PickleType::kBool ? Flat::kBool : Flat::kInt;
      f.integers = {o.type == PickleType::kBool ? int64_t{o.boolean} : o.integer};
      f.reals = {static_cast<double>(f.integers[0])};
      return f;
    case PickleType::kFloat:
      f.kind = Flat::kFloat;
      f.reals = {o.real};
      return f;
    case PickleType::kText: case PickleType::kBytes:
      f.kind = Flat::kString;
      f.strings = {o.Text()};
      return f;
    default: throw Unconvertible{StrCat("holds a ", o.TypeName())};
  }
}

NpyArray ToArray(const Flat& f) {
  switch (f.kind) {
    case Flat::kString: return NpyArray::FromStrings(f.strings, f.shape);
    case Flat::kBool:
      return NpyArray::FromBool(std::vector<bool>(f.integers.begin(), f.integers.end()), f.shape);
    case Flat::kInt: return NpyArray::FromInt64(f.integers, f.shape);
    default: return NpyArray::FromDouble(f.reals, f.shape);
  }
}

// None, [] and [None, ...] mean "not there" (export_3dpw_pkl.py writes v_template_clothed as
// P × None and texture_maps as []).
bool Absent(const PickleObject& o) {
  if (o.type == PickleType::kNone) return true;
  if (o.type != PickleType::kList && o.type != PickleType::kTuple) return false;
  for (const PickleObject* item : o.items) {
    if (item->type != PickleType::kNone) return false;
  }
  return true;
}

}  // namespace

NpzFile PickleToArrays(const Pickle& pickle) {
  const PickleObject& root = pickle.root();
  if (root.type != PickleType::kDict) {
    throw InputError(pickle.path(), "the pickle holds a ", root.TypeName(),
                     ", expected a dict (a 3DPW sequence file or challenge prediction)");
  }
  NpzFile npz(pickle.path());
  for (const auto& [key, value] : root.entries) {
    if (Absent(*value)) continue;
    // A single array keeps its dtype as stored; lists are stacked.
    if (value->type == PickleType::kArray) {
      npz.Set(key, value->array);
      continue;
    }
    try {
      npz.Set(key, ToArray(Flatten(*value, npz.Context(key), 0)));
    } catch (const Unconvertible& e) {
      if (KeyIsRead(key)) {
        throw InputError(npz.Context(key), "is not an array or a list of equal-shaped arrays: ",
                         e.why);
      }
    }
  }
  return npz;
}

NpzFile ReadResultArrays(const std::string& path) {
  const std::vector<uint8_t> bytes = ReadFileBytes(path);
  if (bytes.size() >= 2 && bytes[0] == 'P' && bytes[1] == 'K') {
    return ParseNpz(bytes.data(), bytes.size(), path);
  }
  if (!bytes.empty() && bytes[0] == 0x80) {
    return PickleToArrays(ParsePickle(bytes.data(), bytes.size(), path));
  }
  throw InputError(path, bytes.empty() ? "empty file" : "unknown file kind",
                   ": expected an .npz (zip) or a protocol-2 pickle (3DPW .pkl)");
}

Result ReadResultOrPw3dPickle(const std::string& path) {
  return ResultFromArrays(ReadResultArrays(path));
}

bool IsJointPrediction(const NpzFile& arrays) {
  return arrays.Has("jointPositions") && !arrays.Has("poses_60Hz");
}

namespace {

const NpyArray& FloatArray(const NpzFile& arrays, const std::string& key,
                           const std::vector<int64_t>& tail, const std::string& symbolic) {
  const NpyArray& a = arrays.At(key);
  bool ok = a.shape.size() == tail.size() + 2;
  for (size_t i = 0; ok && i < tail.size(); ++i) ok = a.shape[i + 2] == tail[i];
  if (!ok) {
    throw InputError(arrays.Context(key), "shape ", a.ShapeString(), ", expected ", symbolic,
                     " (a 3DPW challenge prediction, camera frame); a vipcap result also holds "
                     "poses_60Hz");
  }
  if (a.kind != NpyKind::kFloat && a.kind != NpyKind::kInt && a.kind != NpyKind::kUInt) {
    throw InputError(arrays.Context(key), "dtype ", a.Descr(), ", expected numbers");
  }
  return a;
}

}  // namespace

JointPrediction JointPredictionFromArrays(const NpzFile& arrays) {
  const int J = kSmplNumJoints;
  const NpyArray& jp = FloatArray(arrays, "jointPositions", {J, 3}, "(P, N, 24, 3)");
  const int64_t p = jp.shape[0], n = jp.shape[1];
  JointPrediction out;
  const std::vector<double> v = jp.ToDouble(arrays.Context("jointPositions"));
  out.joints.assign(p, PointSequence(n, RowMatrixX3d(J, 3)));
  for (int64_t i = 0; i < p; ++i) {
    for (int64_t f = 0; f < n; ++f) {
      for (int j = 0; j < J; ++j) {
        for (int c = 0; c < 3; ++c) out.joints[i][f](j, c) = v[((i * n + f) * J + j) * 3 + c];
      }
    }
  }
  if (!arrays.Has("orientations")) return out;
  const int K = static_cast<int>(Pw3dOrientationJoints().size());
  const NpyArray& o = FloatArray(arrays, "orientations", {K, 3, 3}, "(P, N, 9, 3, 3)");
  if (o.shape[0] != p || o.shape[1] != n) {
    throw InputError(arrays.Context("orientations"), "shape ", o.ShapeString(),
                     ", expected (P, N) = (", p, ", ", n, ") as jointPositions");
  }
  const std::vector<double> r = o.ToDouble(arrays.Context("orientations"));
  out.orientations.assign(p, RotationSequence(n, std::vector<Eigen::Matrix3d>(K)));
  for (int64_t i = 0; i < p; ++i) {
    for (int64_t f = 0; f < n; ++f) {
      for (int k = 0; k < K; ++k) {
        Eigen::Matrix3d& m = out.orientations[i][f][k];
        for (int a = 0; a < 9; ++a) m(a / 3, a % 3) = r[((i * n + f) * K + k) * 9 + a];
      }
    }
  }
  return out;
}

}  // namespace vipcap
