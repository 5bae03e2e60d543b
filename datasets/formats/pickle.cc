#include "datasets/formats/pickle.h"

#include <cstdio>
#include <cstring>
#include <limits>
#include <unordered_map>

#include "core/error.h"
#include "core/file_util.h"

namespace vipcap {
namespace {

// The opcodes read (Python's pickletools names). Everything else is rejected.
enum Op : uint8_t {
  kMark = '(', kStop = '.', kBinInt = 'J', kBinInt1 = 'K', kBinInt2 = 'M', kNone = 'N',
  kBinFloat = 'G', kBinString = 'T', kShortBinString = 'U', kBinUnicode = 'X',
  kBinBytes = 'B', kShortBinBytes = 'C', kAppend = 'a', kAppends = 'e', kBuild = 'b',
  kGlobal = 'c', kBinGet = 'h', kLongBinGet = 'j', kBinPut = 'q', kLongBinPut = 'r',
  kReduce = 'R', kSetItem = 's', kSetItems = 'u', kTuple = 't', kEmptyTuple = ')',
  kEmptyList = ']', kEmptyDict = '}', kProto = 0x80, kTuple1 = 0x85, kTuple2 = 0x86,
  kTuple3 = 0x87, kNewTrue = 0x88, kNewFalse = 0x89, kLong1 = 0x8a, kShortBinUnicode = 0x8c,
  kStackGlobal = 0x93, kMemoize = 0x94, kFrame = 0x95,
};

const char* OpName(uint8_t op) {
  switch (op) {
    case kMark: return "MARK";
    case kStop: return "STOP";
    case kBinInt: return "BININT";
    case kBinInt1: return "BININT1";
    case kBinInt2: return "BININT2";
    case kNone: return "NONE";
    case kBinFloat: return "BINFLOAT";
    case kBinString: return "BINSTRING";
    case kShortBinString: return "SHORT_BINSTRING";
    case kBinUnicode: return "BINUNICODE";
    case kBinBytes: return "BINBYTES";
    case kShortBinBytes: return "SHORT_BINBYTES";
    case kAppend: return "APPEND";
    case kAppends: return "APPENDS";
    case kBuild: return "BUILD";
    case kGlobal: return "GLOBAL";
    case kBinGet: return "BINGET";
    case kLongBinGet: return "LONG_BINGET";
    case kBinPut: return "BINPUT";
    case kLongBinPut: return "LONG_BINPUT";
    case kReduce: return "REDUCE";
    case kSetItem: return "SETITEM";
    case kSetItems: return "SETITEMS";
    case kTuple: return "TUPLE";
    case kEmptyTuple: return "EMPTY_TUPLE";
    case kEmptyList: return "EMPTY_LIST";
    case kEmptyDict: return "EMPTY_DICT";
    case kProto: return "PROTO";
    case kTuple1: return "TUPLE1";
    case kTuple2: return "TUPLE2";
    case kTuple3: return "TUPLE3";
    case kNewTrue: return "NEWTRUE";
    case kNewFalse: return "NEWFALSE";
    case kLong1: return "LONG1";
    case kShortBinUnicode: return "SHORT_BINUNICODE";
    case kStackGlobal: return "STACK_GLOBAL";
    case kMemoize: return "MEMOIZE";
    case kFrame: return "FRAME";
    default: return nullptr;
  }
}

std::string OpText(uint8_t op) {
  if (const char* name = OpName(op)) return name;
  char hex[64];
  std::snprintf(hex, sizeof hex, "unknown opcode 0x%02x", op);
  std::string text = hex;
  if (op >= 0x20 && op < 0x7f) text += StrCat(" '", static_cast<char>(op), "'");
  return text;
}

// The callables a pickle may name, by "module.name"; the value is what REDUCE dispatches on.
const std::unordered_map<std::string, std::string>& AllowedGlobals() {
  static const auto* globals = new std::unordered_map<std::string, std::string>{
      {"numpy.core.multiarray._reconstruct", "_reconstruct"},
      {"numpy._core.multiarray._reconstruct", "_reconstruct"},  // numpy 2
      {"numpy.ndarray", "ndarray"},
      {"numpy.dtype", "dtype"},
      {"_codecs.encode", "encode"},
      {"__builtin__.bytes", "bytes"},  // Python 3, protocol 2, for b''
      {"builtins.bytes", "bytes"},
  };
  return *globals;
}

// UTF-8 text -> one byte per code point (all must be <= U+00FF); false if not possible.
bool Latin1Bytes(const std::string& utf8, std::string* out) {
  out->clear();
  out->reserve(utf8.size());
  for (size_t i = 0; i < utf8.size(); ++i) {
    const auto c = static_cast<unsigned char>(utf8[i]);
    if (c < 0x80) {
      out->push_back(static_cast<char>(c));
    } else if ((c == 0xc2 || c == 0xc3) && i + 1 < utf8.size() &&
               (static_cast<unsigned char>(utf8[i + 1]) & 0xc0) == 0x80) {
      out->push_back(static_cast<char>(((c & 0x03) << 6) | (utf8[++i] & 0x3f)));
    } else {
      return false;
    }
  }
  return true;
}

// Well-formed UTF-8 (what FromStrings and the text accessors assume).
bool ValidUtf8(const std::string& s) {
  for (size_t i = 0; i < s.size();) {
    const auto c = static_cast<unsigned char>(s[i]);
    const size_t n = c < 0x80           ? 1
                     : (c >> 5) == 0x6  ? 2
                     : (c >> 4) == 0xe  ? 3
                     : (c >> 3) == 0x1e ? 4
                                        : 0;
    if (n == 0 || i + n > s.size()) return false;
    for (size_t k = 1; k < n; ++k) {
      if ((static_cast<unsigned char>(s[i + k]) & 0xc0) != 0x80) return false;
    }
    i += n;
  }
  return true;
}

// The pickle machine: a stack of object pointers, a stack of MARKed stacks, the memo.
class Machine {
 public:
  Machine(const uint8_t* bytes, size_t size, const std::string& path,
          std::deque<PickleObject>* objects)
      : bytes_(bytes), size_(size), path_(path), objects_(objects) {}

  const PickleObject* Run() {
    while (true) {
      op_offset_ = at_;
      if (at_ >= size_) {
        op_ = 0;
        throw InputError(path_, "byte ", at_, ": file ends before the pickle's STOP (truncated)");
      }
      op_ = bytes_[at_++];
      if (op_ == kStop) return Pop();
      Step();
    }
  }

 private:
  [[noreturn]] void Fail(const std::string& what) const {
    throw InputError(path_, "byte ", op_offset_, " (", OpText(op_), "): ", what);
  }

  // ---- reading the byte stream, bounded by what is left ----
  const uint8_t* Take(uint64_t n) {
    if (n > size_ - at_) {
      Fail(StrCat("needs ", n, " byte(s), the file has ", size_ - at_, " left (truncated or a bad "
                  "size)"));
    }
    const uint8_t* p = bytes_ + at_;
    at_ += n;
    return p;
  }
  uint64_t Unsigned(int n) {
    const uint8_t* p = Take(n);
    uint64_t v = 0;
    for (int i = n - 1; i >= 0; --i) v = (v << 8) | p[i];
    return v;
  }
  std::string String(uint64_t n) {
    const uint8_t* p = Take(n);
    return std::string(reinterpret_cast<const char*>(p), n);
  }
  std::string Line() {
    const void* end = std::memchr(bytes_ + at_, '\n', size_ - at_);
    if (!end) Fail("no end of line (truncated)");
    std::string line = String(static_cast<const uint8_t*>(end) - (bytes_ + at_) + 1);
    line.pop_back();
    return line;
  }

  // ---- objects and stacks ----
  PickleObject* New(PickleType type) {
    objects_->emplace_back();
    objects_->back().type = type;
    return &objects_->back();
  }
  void Push(PickleObject* o) { stack_.push_back(o); }
  PickleObject* Pop() {
    if (stack_.empty()) Fail("stack underflow (malformed pickle)");
    PickleObject* o = stack_.back();
    stack_.pop_back();
    return o;
  }
  PickleObject* Top() {
    if (stack_.empty()) Fail("stack underflow (malformed pickle)");
    return stack_.back();
  }
  std::vector<PickleObject*> PopMark() {
    if (marks_.empty()) Fail("no MARK before it (malformed pickle)");
    std::vector<PickleObject*> items = std::move(stack_);
    stack_ = std::move(marks_.back());
    marks_.pop_back();
    return items;
  }
  void Put(uint64_t index) { memo_[index] = Top(); }
  void Get(uint64_t index) {
    auto it = memo_.find(index);
    if (it == memo_.end()) Fail(StrCat("memo entry ", index, " was never stored"));
    Push(it->second);
  }
  PickleObject* Tuple(std::vector<PickleObject*> items) {
    PickleObject* t = New(PickleType::kTuple);
    t->items.assign(items.begin(), items.end());
    return t;
  }
  void SetItem(PickleObject* dict, PickleObject* key, PickleObject* value) {
    if (dict->type != PickleType::kDict) Fail(StrCat("SETITEM on a ", dict->TypeName()));
    if (!key->is_string()) Fail(StrCat("dict key is a ", key->TypeName(), " (only str keys)"));
    const std::string k = key->Text();
    for (auto& entry : dict->entries) {
      if (entry.first == k) {
        entry.second = value;
        return;
      }
    }
    dict->entries.emplace_back(k, value);
  }
  void Append(PickleObject* list, PickleObject* item) {
    if (list->type != PickleType::kList) Fail(StrCat("APPEND to a ", list->TypeName()));
    list->items.push_back(item);
  }
  PickleObject* Bytes(PickleType type, uint64_t n) {
    std::string bytes = String(n);  // bounded by the bytes left before anything is allocated
    if (type == PickleType::kText && !ValidUtf8(bytes)) Fail("text that is not valid UTF-8");
    PickleObject* o = New(type);
    o->bytes = std::move(bytes);
    return o;
  }

  void Step();
  void StepScalar();
  void PushGlobal(const std::string& module, const std::string& name);
  void Reduce();
  void Build();
  PickleObject* Reconstruct(const std::vector<const PickleObject*>& args);
  PickleObject* Dtype(const std::vector<const PickleObject*>& args);
  void BuildDtype(PickleObject* dtype, const PickleObject& state);
  void BuildArray(PickleObject* array, const PickleObject& state);

  const uint8_t* bytes_;
  size_t size_;
  const std::string& path_;
  std::deque<PickleObject>* objects_;
  size_t at_ = 0, op_offset_ = 0;
  uint8_t op_ = 0;
  std::vector<PickleObject*> stack_;
  std::vector<std::vector<PickleObject*>> marks_;
  std::unordered_map<uint64_t, PickleObject*> memo_;
};

void Machine::Step() {
  switch (op_) {
    case kProto: {
      const uint64_t version = Unsigned(1);
      if (version < 2 || version > 5) Fail(StrCat("protocol ", version, " (reads 2 to 5)"));
      return;
    }
    case kFrame: {  // framing only groups the opcodes that follow
      const uint64_t n = Unsigned(8);
      if (n > size_ - at_) {
        Fail(StrCat("frame of ", n, " bytes, the file has ", size_ - at_, " left"));
      }
      return;
    }
    case kMark: marks_.push_back(std::move(stack_)), stack_.clear(); return;
    case kEmptyDict: Push(New(PickleType::kDict)); return;
    case kEmptyList: Push(New(PickleType::kList)); return;
    case kEmptyTuple: Push(New(PickleType::kTuple)); return;
    case kBinPut: Put(Unsigned(1)); return;
    case kLongBinPut: Put(Unsigned(4)); return;
    case kMemoize: Put(memo_.size()); return;
    case kBinGet: Get(Unsigned(1)); return;
    case kLongBinGet: Get(Unsigned(4)); return;
    case kSetItem: {
      PickleObject* value = Pop();
      PickleObject* key = Pop();
      SetItem(Top(), key, value);
      return;
    }
    case kSetItems: {
      std::vector<PickleObject*> items = PopMark();
      if (items.size() % 2 != 0) Fail("odd number of items for a dict");
      PickleObject* dict = Top();
      for (size_t i = 0; i < items.size(); i += 2) SetItem(dict, items[i], items[i + 1]);
      return;
    }
    case kAppend: {
      PickleObject* item = Pop();
      Append(Top(), item);
      return;
    }
    case kAppends: {
      std::vector<PickleObject*> items = PopMark();
      PickleObject* list = Top();
      for (PickleObject* item : items) Append(list, item);
      return;
    }
    case kTuple: Push(Tuple(PopMark())); return;
    case kTuple1: case kTuple2: case kTuple3: {
      std::vector<PickleObject*> items(op_ - kTuple1 + 1);
      for (auto it = items.rbegin(); it != items.rend(); ++it) *it = Pop();
      Push(Tuple(std::move(items)));
      return;
    }
    case kGlobal: {
      const std::string module = Line();
      PushGlobal(module, Line());
      return;
    }
    case kStackGlobal: {
      PickleObject* name = Pop();
      PickleObject* module = Pop();
      if (!name->is_string() || !module->is_string()) Fail("module and name must be strings");
      PushGlobal(module->Text(), name->Text());
      return;
    }
    case kReduce: Reduce(); return;
    case kBuild: Build(); return;
    default: StepScalar();
  }
}

// The opcodes that push one number, bool, None or string.
void Machine::StepScalar() {
  switch (op_) {
    case kNone: Push(New(PickleType::kNone)); return;
    case kNewTrue: case kNewFalse: {
      PickleObject* o = New(PickleType::kBool);
      o->boolean = op_ == kNewTrue;
      Push(o);
      return;
    }
    case kBinInt: case kBinInt1: case kBinInt2: {
      const int n = op_ == kBinInt ? 4 : op_ == kBinInt1 ? 1 : 2;
      PickleObject* o = New(PickleType::kInt);
      const uint64_t v = Unsigned(n);
      o->integer = n == 4 ? static_cast<int32_t>(v) : static_cast<int64_t>(v);
      Push(o);
      return;
    }
    case kLong1: {
      const uint64_t n = Unsigned(1);
      if (n > 8) Fail(StrCat("a ", n, "-byte integer (reads up to 64 bits)"));
      const uint64_t v = n ? Unsigned(static_cast<int>(n)) : 0;
      PickleObject* o = New(PickleType::kInt);
      // Two's complement of n bytes, sign-extended.
      const bool negative = n > 0 && n < 8 && ((v >> (8 * n - 1)) & 1);
      o->integer = negative ? static_cast<int64_t>(v - (1ull << (8 * n))) : static_cast<int64_t>(v);
      Push(o);
      return;
    }
    case kBinFloat: {
      const uint8_t* p = Take(8);
      uint64_t bits = 0;
      for (int i = 0; i < 8; ++i) bits = (bits << 8) | p[i];  // big-endian
      PickleObject* o = New(PickleType::kFloat);
      std::memcpy(&o->real, &bits, 8);
      Push(o);
      return;
    }
    case kShortBinString: Push(Bytes(PickleType::kBytes, Unsigned(1))); return;
    case kBinString: Push(Bytes(PickleType::kBytes, Unsigned(4))); return;
    case kShortBinBytes: Push(Bytes(PickleType::kBytes, Unsigned(1))); return;
    case kBinBytes: Push(Bytes(PickleType::kBytes, Unsigned(4))); return;
    case kShortBinUnicode: Push(Bytes(PickleType::kText, Unsigned(1))); return;
    case kBinUnicode: Push(Bytes(PickleType::kText, Unsigned(4))); return;
    default:
      Fail("not an opcode this reader runs (3DPW sequence files and protocol-2 numpy pickles "
           "only)");
  }
}

void Machine::PushGlobal(const std::string& module, const std::string& name) {
  const std::string full = module + "." + name;
  auto it = AllowedGlobals().find(full);
  if (it == AllowedGlobals().end()) {
    Fail(StrCat("global ", full, " is not allowed (only numpy arrays: "
                "numpy.core.multiarray._reconstruct, numpy.ndarray, numpy.dtype, _codecs.encode)"));
  }
  PickleObject* g = New(PickleType::kGlobal);
  g->bytes = it->second;
  Push(g);
}

void Machine::Reduce() {
  PickleObject* args = Pop();
  PickleObject* callable = Pop();
  if (callable->type != PickleType::kGlobal) Fail(StrCat("calls a ", callable->TypeName()));
  if (args->type != PickleType::kTuple) Fail("arguments are not a tuple");
  const std::vector<const PickleObject*>& a = args->items;
  const std::string& f = callable->bytes;
  if (f == "_reconstruct") return Push(Reconstruct(a));
  if (f == "dtype") return Push(Dtype(a));
  if (f == "encode") {
    if (a.size() != 2 || a[0]->type != PickleType::kText || !a[1]->is_string() ||
        (a[1]->Text() != "latin1" && a[1]->Text() != "latin-1")) {
      Fail("_codecs.encode takes (str, 'latin1') here");
    }
    PickleObject* b = New(PickleType::kBytes);
    if (!Latin1Bytes(a[0]->bytes, &b->bytes)) Fail("text with characters beyond U+00FF");
    return Push(b);
  }
  if (f == "bytes" && a.empty()) return Push(New(PickleType::kBytes));
  Fail(StrCat(f, "() with these arguments is not supported"));
}

PickleObject* Machine::Reconstruct(const std::vector<const PickleObject*>& a) {
  if (a.size() != 3 || a[0]->type != PickleType::kGlobal || a[0]->bytes != "ndarray") {
    Fail("_reconstruct takes (numpy.ndarray, shape, typecode) here (ndarray subclasses are not "
         "read)");
  }
  return New(PickleType::kArray);
}

PickleObject* Machine::Dtype(const std::vector<const PickleObject*>& a) {
  if (a.empty() || a.size() > 3 || !a[0]->is_string()) Fail("numpy.dtype takes (descr, ...)");
  const std::string descr = a[0]->Text();
  PickleObject* d = New(PickleType::kDtype);
  d->bytes = descr;
  NpyArray& t = d->array;
  const char kind = descr.empty() ? '?' : descr[0];
  const std::string digits = descr.size() > 1 ? descr.substr(1) : "";
  int size = 0;
  for (char c : digits) {
    if (c < '0' || c > '9' || size > 1000000) Fail(StrCat("dtype '", descr, "' is not read"));
    size = size * 10 + (c - '0');
  }
  switch (kind) {
    case 'f': t.kind = NpyKind::kFloat; break;
    case 'i': t.kind = NpyKind::kInt; break;
    case 'u': t.kind = NpyKind::kUInt; break;
    case 'b': t.kind = NpyKind::kBool; break;
    case 'U': t.kind = NpyKind::kUnicode; size *= 4; break;
    case 'S': t.kind = NpyKind::kBytes; break;
    case 'O': Fail("object arrays (dtype O) are not read");
    default: Fail(StrCat("dtype '", descr, "' is not read (numbers, bool and strings only)"));
  }
  const bool numeric = t.kind != NpyKind::kUnicode && t.kind != NpyKind::kBytes;
  if (numeric && size != 1 && size != 2 && size != 4 && size != 8) {
    Fail(StrCat("dtype '", descr, "' has an unusual size"));
  }
  t.item_size = size;
  return d;
}

void Machine::Build() {
  PickleObject* state = Pop();
  PickleObject* target = Top();
  if (target->built || (target->type != PickleType::kArray && target->type != PickleType::kDtype)) {
    Fail(StrCat("BUILD on a ", target->TypeName(), " (only numpy arrays and dtypes)"));
  }
  if (state->type != PickleType::kTuple) Fail("the state is not a tuple");
  if (target->type == PickleType::kDtype) BuildDtype(target, *state);
  else BuildArray(target, *state);
  target->built = true;
}

// (3, byte order, subarray, names, fields, elsize, alignment, flags[, metadata])
void Machine::BuildDtype(PickleObject* dtype, const PickleObject& state) {
  const auto& s = state.items;
  if ((s.size() != 8 && s.size() != 9) || s[0]->type != PickleType::kInt || !s[1]->is_string() ||
      s[5]->type != PickleType::kInt) {
    Fail(StrCat("dtype state of ", s.size(), " items is not numpy's (3, order, ...)"));
  }
  for (int i : {2, 3, 4}) {
    if (s[i]->type != PickleType::kNone) Fail("structured or sub-array dtypes are not read");
  }
  const std::string order = s[1]->Text();
  if (order != "<" && order != ">" && order != "|" && order != "=") {
    Fail(StrCat("byte order '", order, "'"));
  }
  NpyArray& t = dtype->array;
  t.big_endian = order == ">";
  const int64_t elsize = s[5]->integer;
  if (t.kind == NpyKind::kUnicode || t.kind == NpyKind::kBytes) {
    if (elsize <= 0 || elsize > (1 << 24)) Fail(StrCat("string dtype of size ", elsize));
    t.item_size = static_cast<int>(elsize);
  }
  if (t.item_size <= 0) Fail(StrCat("dtype '", dtype->bytes, "' of size 0"));
}

// ([version,] shape, dtype, fortran_order, raw bytes)
void Machine::BuildArray(PickleObject* array, const PickleObject& state) {
  const auto& s = state.items;
  if (s.size() != 4 && s.size() != 5) Fail("array state is not numpy's (1, shape, dtype, ...)");
  const size_t o = s.size() - 4;
  const PickleObject& shape = *s[o];
  const PickleObject& dtype = *s[o + 1];
  const PickleObject& fortran = *s[o + 2];
  const PickleObject& data = *s[o + 3];
  if (shape.type != PickleType::kTuple) Fail("array shape is not a tuple");
  if (dtype.type != PickleType::kDtype || !dtype.built) Fail("array dtype is not a numpy.dtype");
  if (fortran.type != PickleType::kBool && fortran.type != PickleType::kInt) {
    Fail("array order flag is not a bool");
  }
  if (!data.is_string()) {
    Fail(StrCat("array data is a ", data.TypeName(), " (object arrays are not read)"));
  }
  NpyArray& a = array->array;
  a = dtype.array;
  a.fortran_order = fortran.type == PickleType::kBool ? fortran.boolean : fortran.integer != 0;
  std::string raw;
  if (data.type == PickleType::kText) {
    if (!Latin1Bytes(data.bytes, &raw)) Fail("array data text beyond U+00FF");
  }
  const std::string& bytes = data.type == PickleType::kText ? raw : data.bytes;
  // Element count, bounded by the bytes present at every step (no overflow, no huge alloc).
  uint64_t count = 1;
  const uint64_t max_count = bytes.size() / a.item_size;
  for (const PickleObject* d : shape.items) {
    if (d->type != PickleType::kInt || d->integer < 0) Fail("array shape entry is not a size");
    a.shape.push_back(d->integer);
    const uint64_t n = static_cast<uint64_t>(d->integer);
    count = (n == 0 || count == 0) ? 0 : (count > max_count / n + 1 ? max_count + 1 : count * n);
  }
  if (count > max_count || count * a.item_size != bytes.size()) {
    Fail(StrCat("array ", a.Descr(), " ", a.ShapeString(), " needs ",
                count > max_count ? std::string("more than ") + std::to_string(bytes.size())
                                  : std::to_string(count * a.item_size),
                " bytes of data, the pickle holds ", bytes.size()));
  }
  a.data.assign(bytes.begin(), bytes.end());
}

}  // namespace

std::string Latin1ToUtf8(const std::string& latin1) {
  std::string out;
  for (char ch : latin1) {
    const auto c = static_cast<unsigned char>(ch);
    if (c < 0x80) {
      out.push_back(ch);
    } else {
      out.push_back(static_cast<char>(0xc0 | (c >> 6)));
      out.push_back(static_cast<char>(0x80 | (c & 0x3f)));
    }
  }
  return out;
}

std::string PickleObject::Text() const { return type == PickleType::kBytes ? Latin1ToUtf8(bytes) : bytes; }

const PickleObject* PickleObject::Find(const std::string& key) const {
  for (const auto& entry : entries) {
    if (entry.first == key) return entry.second;
  }
  return nullptr;
}

std::string PickleObject::TypeName() const {
  switch (type) {
    case PickleType::kNone: return "None";
    case PickleType::kBool: return "bool";
    case PickleType::kInt: return "int";
    case PickleType::kFloat: return "float";
    case PickleType::kText: return "str";
    case PickleType::kBytes: return "str (bytes)";
    case PickleType::kList: return StrCat("list of ", items.size());
    case PickleType::kTuple: return StrCat("tuple of ", items.size());
    case PickleType::kDict: return "dict";
    case PickleType::kArray:
      return built ? StrCat("numpy array ", array.Descr(), " ", array.ShapeString())
                   : "numpy array (no state)";
    case PickleType::kDtype: return "numpy.dtype";
    case PickleType::kGlobal: return "callable " + bytes;
  }
  return "?";
}

Pickle ParsePickle(const uint8_t* bytes, size_t size, const std::string& path) {
  Pickle pickle;
  pickle.path_ = path;
  Machine machine(bytes, size, path, &pickle.objects_);
  pickle.root_ = machine.Run();
  return pickle;
}

Pickle ReadPickle(const std::string& path) {
  const std::vector<uint8_t> bytes = ReadFileBytes(path);
  return ParsePickle(bytes.data(), bytes.size(), path);
}

}  // namespace vipcap
