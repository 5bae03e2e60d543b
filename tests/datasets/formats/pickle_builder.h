// Builds pickle byte strings opcode by opcode, the way Python 2's cPickle (protocol 2: strings
// as SHORT_BINSTRING/BINSTRING, numpy data as a raw str) and Python 3's pickle (protocol 2:
// BINUNICODE, numpy data through _codecs.encode(text, 'latin1')) write them. Test-only.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "datasets/formats/pickle.h"

namespace vipcap::testing {

class PickleBuilder {
 public:
  PickleBuilder& Op(char op) { bytes_.push_back(op); return *this; }
  PickleBuilder& Raw(const std::string& s) { bytes_ += s; return *this; }
  PickleBuilder& Proto(int v = 2) { return Op('\x80').Byte(v); }
  PickleBuilder& Byte(int v) { bytes_.push_back(static_cast<char>(v)); return *this; }
  PickleBuilder& U32(uint32_t v) {
    for (int i = 0; i < 4; ++i) Byte((v >> (8 * i)) & 0xff);
    return *this;
  }
  PickleBuilder& Put(int i) { return i < 256 ? Op('q').Byte(i) : Op('r').U32(i); }
  PickleBuilder& Get(int i) { return i < 256 ? Op('h').Byte(i) : Op('j').U32(i); }
  PickleBuilder& Mark() { return Op('('); }
  PickleBuilder& None() { return Op('N'); }
  PickleBuilder& Bool(bool b) { return Op(b ? '\x88' : '\x89'); }
  PickleBuilder& Int(int32_t v) {
    if (v >= 0 && v < 256) return Op('K').Byte(v);
    return Op('J').U32(static_cast<uint32_t>(v));
  }
  // Python 2 str: SHORT_BINSTRING below 256 bytes, else BINSTRING.
  PickleBuilder& Str2(const std::string& s) {
    if (s.size() < 256) return Op('U').Byte(static_cast<int>(s.size())).Raw(s);
    return Op('T').U32(static_cast<uint32_t>(s.size())).Raw(s);
  }
  // Python 3 str (UTF-8).
  PickleBuilder& Unicode(const std::string& utf8) {
    return Op('X').U32(static_cast<uint32_t>(utf8.size())).Raw(utf8);
  }
  PickleBuilder& Global(const std::string& module, const std::string& name) {
    return Op('c').Raw(module + "\n" + name + "\n");
  }
  // Python 3 bytes under protocol 2: _codecs.encode(latin1 text, 'latin1'), or bytes() if empty.
  PickleBuilder& Bytes3(const std::string& raw) {
    if (raw.empty()) return Global("__builtin__", "bytes").Op(')').Op('R');
    return Global("_codecs", "encode").Unicode(Latin1ToUtf8(raw)).Unicode("latin1").Op('\x86')
        .Op('R');
  }
  // A numpy array. `py2`: cPickle layout (str typecode and data, int flags); else Python 3's.
  PickleBuilder& Array(const std::string& descr, const std::string& order,
                       const std::vector<int>& shape, const std::string& raw, bool py2,
                       bool fortran = false) {
    Global("numpy.core.multiarray", "_reconstruct").Global("numpy", "ndarray").Int(0).Op('\x85');
    if (py2) Str2("b");
    else Bytes3("b");
    Op('\x87').Op('R');
    Mark().Int(1).Mark();
    for (int d : shape) Int(d);
    Op('t');
    Global("numpy", "dtype");
    if (py2) Str2(descr).Int(0).Int(1);
    else Unicode(descr).Bool(false).Bool(true);
    Op('\x87').Op('R');
    Mark().Int(3);
    if (py2) Str2(order);
    else Unicode(order);
    None().None().None().Int(-1).Int(-1).Int(0).Op('t').Op('b');
    if (py2) Int(fortran ? 1 : 0).Str2(raw);
    else Bool(fortran).Bytes3(raw);
    return Op('t').Op('b');
  }
  PickleBuilder& Stop() { return Op('.'); }
  const std::string& bytes() const { return bytes_; }

  // Little-endian float64 / uint16 bytes.
  static std::string F8(const std::vector<double>& v) {
    return std::string(reinterpret_cast<const char*>(v.data()), v.size() * sizeof(double));
  }
  static std::string U2(const std::vector<uint16_t>& v) {
    return std::string(reinterpret_cast<const char*>(v.data()), v.size() * sizeof(uint16_t));
  }

 private:
  std::string bytes_;
};

}  // namespace vipcap::testing
