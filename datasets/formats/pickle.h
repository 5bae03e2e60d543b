// A small, strict reader of Python pickles: exactly what 3DPW's sequence files and the files of
// scripts/export_3dpw_pkl.py hold (docs/evaluation.md, "3DPW pickles and challenge predictions").
//
// Two writers are covered:
//  * Python 2's cPickle, protocol 2 (3DPW's own files): strings are SHORT_BINSTRING/BINSTRING
//    byte strings, read in Python 3 with encoding='latin1', so a byte is one code point;
//  * Python 3's pickle.dump(..., protocol=2): strings are BINUNICODE, and bytes are pickled as
//    _codecs.encode(text, 'latin1') (or __builtin__.bytes() when empty).
// numpy arrays inside are numpy.core.multiarray._reconstruct(numpy.ndarray, (0,), b'b') followed
// by BUILD with (version, shape, dtype, fortran_order, raw bytes); a dtype is numpy.dtype(descr,
// align, copy) followed by BUILD with (3, byte order, None, None, None, elsize, alignment,
// flags). numpy 2's module name numpy._core.multiarray is accepted as the same function.
//
// Nothing else is executed: any other global (os.system, ...), an opcode outside the list in
// pickle.cc, an object array, or a size larger than the bytes left is an InputError naming the
// file, the byte offset and the opcode. Sizes are checked against the bytes remaining before
// anything is allocated. Bytes after STOP are ignored, as pickle.load does.
#pragma once

#include <cstdint>
#include <deque>
#include <string>
#include <utility>
#include <vector>

#include "core/npy.h"

namespace vipcap {

enum class PickleType {
  kNone,
  kBool,
  kInt,
  kFloat,
  kText,   // a Python 3 str (BINUNICODE), UTF-8
  kBytes,  // a Python 2 str (latin1: one byte = one code point) or Python 3 bytes
  kList,
  kTuple,
  kDict,
  kArray,  // numpy.ndarray (after BUILD)
  kDtype,  // numpy.dtype (internal: only as an array's dtype)
  kGlobal  // one of the allowed callables (internal: only before REDUCE)
};

// One Python object. Objects are owned by their Pickle and refer to each other by pointer, as
// the memo shares them (cycles are possible and harmless here).
struct PickleObject {
  PickleType type = PickleType::kNone;
  bool boolean = false;
  int64_t integer = 0;
  double real = 0.0;
  std::string bytes;  // kText (UTF-8), kBytes (raw), kGlobal ("module.name"), kDtype (descr)
  std::vector<const PickleObject*> items;                          // kList, kTuple
  std::vector<std::pair<std::string, const PickleObject*>> entries;  // kDict, in insertion order
  NpyArray array;  // kArray; kDtype: kind, item_size, big_endian (shape/data unused)
  bool built = false;  // kArray / kDtype: BUILD has set its state

  bool is_string() const { return type == PickleType::kText || type == PickleType::kBytes; }
  // A string's text as UTF-8 (kBytes decoded as latin1, as encoding='latin1' does).
  std::string Text() const;
  // A dict's value for `key`, or nullptr.
  const PickleObject* Find(const std::string& key) const;
  // "dict", "list", "numpy array float64 (3, 72)", ... for error messages.
  std::string TypeName() const;
};

class Pickle {
 public:
  const PickleObject& root() const { return *root_; }
  const std::string& path() const { return path_; }

 private:
  friend Pickle ParsePickle(const uint8_t* bytes, size_t size, const std::string& path);
  std::string path_;
  std::deque<PickleObject> objects_;  // stable addresses
  const PickleObject* root_ = nullptr;
};

// Runs the pickle in memory; `path` names it in errors ("seq.pkl: byte 57 (BINPUT): ...").
Pickle ParsePickle(const uint8_t* bytes, size_t size, const std::string& path);
Pickle ReadPickle(const std::string& path);

// Latin-1 bytes as UTF-8 text (each byte is its code point).
std::string Latin1ToUtf8(const std::string& latin1);

}  // namespace vipcap
