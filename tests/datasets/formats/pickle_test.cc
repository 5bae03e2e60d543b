// The strict pickle reader on byte strings built here: Python-2 cPickle layout (latin1 str
// data), Python-3 protocol-2 layout (_codecs.encode data), the memo, and every error naming the
// file, the byte offset and the opcode.
#include "datasets/formats/pickle.h"

#include <gtest/gtest.h>

#include "datasets/formats/pickle_builder.h"
#include "test_util.h"

namespace vipcap {
namespace {

using testing::ExpectContains;
using testing::InputErrorOf;
using testing::PickleBuilder;

Pickle Parse(const std::string& bytes, const std::string& path = "seq.pkl") {
  return ParsePickle(reinterpret_cast<const uint8_t*>(bytes.data()), bytes.size(), path);
}
std::string ErrorFor(const std::string& bytes) {
  return InputErrorOf([&] { Parse(bytes, "bad.pkl"); });
}

TEST(PickleTest, Python2CpickleLayoutWithLatin1StrData) {
  const std::vector<double> values = {1.0, 2.0, 3.0, 4.0, 5.5, -6.25};
  PickleBuilder p;
  p.Proto().Op('}').Put(0).Mark();
  p.Str2("sequence").Put(1).Str2("courtyard").Put(2);
  p.Str2("poses").Op(']').Put(3).Mark();
  p.Array("f8", "<", {2, 3}, PickleBuilder::F8(values), /*py2=*/true).Put(4);
  p.Get(4);  // the same array object again (memo): np.array([A, A]) stacks it
  p.Op('e');
  p.Str2("img_frame_ids").Array("u2", "<", {3}, PickleBuilder::U2({0, 2, 300}), true);
  p.Str2("genders").Op(']').Mark().Str2("m").Str2("\xe9").Op('e');  // latin1 e-acute
  p.Str2("big").Op('\x8a').Byte(5).Raw(std::string("\x00\x00\x00\x00\x80", 5));  // LONG1 -2^39
  p.Op('u').Stop();
  const Pickle pickle = Parse(p.bytes());
  const PickleObject& root = pickle.root();
  ASSERT_EQ(root.type, PickleType::kDict);
  ASSERT_EQ(root.entries.size(), 5u);
  EXPECT_EQ(root.entries[0].first, "sequence");  // insertion order kept
  EXPECT_EQ(root.Find("sequence")->Text(), "courtyard");
  const PickleObject* poses = root.Find("poses");
  ASSERT_EQ(poses->type, PickleType::kList);
  ASSERT_EQ(poses->items.size(), 2u);
  EXPECT_EQ(poses->items[0], poses->items[1]);  // BINGET returns the memoised object itself
  const NpyArray& a = poses->items[0]->array;
  EXPECT_EQ(a.Descr(), "<f8");
  EXPECT_EQ(a.shape, (std::vector<int64_t>{2, 3}));
  EXPECT_EQ(a.ToDouble(), values);  // 1.0 = 00..f0 3f: bytes above 0x7f survive
  const NpyArray& ids = root.Find("img_frame_ids")->array;
  EXPECT_EQ(ids.Descr(), "<u2");
  EXPECT_EQ(ids.ToInt64(), (std::vector<int64_t>{0, 2, 300}));
  const PickleObject* genders = root.Find("genders");
  EXPECT_EQ(genders->items[0]->Text(), "m");
  EXPECT_EQ(genders->items[1]->Text(), "\xc3\xa9");  // latin1 0xe9 as UTF-8
  EXPECT_EQ(root.Find("big")->integer, -(int64_t{1} << 39));
}

TEST(PickleTest, Python3Protocol2LayoutWithCodecsEncode) {
  // Big-endian, Fortran-ordered 2 x 2 and an empty (0, 3) array (Python 3 pickles b'' as
  // __builtin__.bytes()); LONG_BINPUT/LONG_BINGET for memo slots >= 256; BINFLOAT; bools.
  std::string be;
  for (double v : {1.0, 3.0, 2.0, 4.0}) {  // column-major of [[1, 2], [3, 4]]
    const std::string le = PickleBuilder::F8({v});
    be += std::string(le.rbegin(), le.rend());
  }
  PickleBuilder p;
  p.Proto().Op('}').Put(0).Mark();
  p.Unicode("m").Array("f8", ">", {2, 2}, be, /*py2=*/false, /*fortran=*/true);
  p.Unicode("empty").Array("f8", "<", {0, 3}, "", false).Put(300);
  p.Unicode("again").Get(300);
  p.Unicode("x").Op('G').Raw(std::string("\x3f\xf8\x00\x00\x00\x00\x00\x00", 8));  // 1.5
  p.Unicode("t").Bool(true).Unicode("n").Int(-7).Unicode("k").Op('M').Byte(0x34).Byte(0x12);
  p.Unicode("u").Op('\x8c').Byte(3).Raw("\xc3\xa9z");  // SHORT_BINUNICODE
  p.Op('u').Stop();
  const Pickle pickle = Parse(p.bytes());
  const PickleObject& root = pickle.root();
  const NpyArray& m = root.Find("m")->array;
  EXPECT_TRUE(m.big_endian);
  EXPECT_TRUE(m.fortran_order);
  EXPECT_EQ(m.ToDouble(), (std::vector<double>{1, 2, 3, 4}));  // C order after conversion
  EXPECT_EQ(root.Find("empty")->array.shape, (std::vector<int64_t>{0, 3}));
  EXPECT_EQ(root.Find("again"), root.Find("empty"));
  EXPECT_EQ(root.Find("x")->real, 1.5);
  EXPECT_TRUE(root.Find("t")->boolean);
  EXPECT_EQ(root.Find("n")->integer, -7);
  EXPECT_EQ(root.Find("k")->integer, 0x1234);
  EXPECT_EQ(root.Find("u")->Text(), "\xc3\xa9z");
}

TEST(PickleTest, TruncatedFilesNameTheFileAndOffset) {
  PickleBuilder p;
  p.Proto().Op('}').Put(0).Mark().Unicode("poses");
  p.Array("f8", "<", {2}, PickleBuilder::F8({1, 2}), false).Op('u').Stop();
  const std::string full = p.bytes();
  ASSERT_NO_THROW(Parse(full));
  // Every proper prefix fails with an InputError naming the file and a byte offset.
  for (size_t cut = 0; cut < full.size(); ++cut) {
    const std::string message = ErrorFor(full.substr(0, cut));
    ExpectContains(message, {"bad.pkl: byte "});
  }
  ExpectContains(ErrorFor(full.substr(0, full.size() - 1)),
                 {"bad.pkl: byte " + std::to_string(full.size() - 1), "before the pickle's STOP"});
  // Cut inside the 5-byte BINUNICODE 'poses' (opcode at byte 6): the opcode's offset is named.
  ExpectContains(ErrorFor(full.substr(0, 13)), {"byte 6 (BINUNICODE)", "needs 5 byte(s)"});
}

TEST(PickleTest, UnknownOpcodeAndGlobalAreRejected) {
  // INT (protocol 0, 'I') is not an opcode these files use.
  ExpectContains(ErrorFor(PickleBuilder().Proto().Op('}').Raw("I1\n").Stop().bytes()),
                 {"bad.pkl: byte 3", "unknown opcode 0x49 'I'"});
  // os.system must never be callable.
  const std::string evil =
      PickleBuilder().Proto().Global("os", "system").Unicode("true").Op('\x85').Op('R').Stop()
          .bytes();
  ExpectContains(ErrorFor(evil), {"bad.pkl: byte 2 (GLOBAL)", "os.system is not allowed"});
  // An allowed module with a name outside the list.
  ExpectContains(ErrorFor(PickleBuilder().Proto().Global("numpy", "load").Stop().bytes()),
                 {"byte 2 (GLOBAL)", "numpy.load"});
  // Object arrays are not read.
  PickleBuilder obj;
  obj.Proto().Global("numpy", "dtype").Unicode("O8").Bool(false).Bool(true).Op('\x87').Op('R');
  ExpectContains(ErrorFor(obj.Stop().bytes()), {"(REDUCE)", "object arrays"});
  // A memo slot that was never stored.
  ExpectContains(ErrorFor(PickleBuilder().Proto().Get(7).Stop().bytes()),
                 {"byte 2 (BINGET)", "memo entry 7"});
  // APPENDS without a MARK, SETITEMS on a list.
  ExpectContains(ErrorFor(PickleBuilder().Proto().Op(']').Op('e').Stop().bytes()),
                 {"byte 3 (APPENDS)", "no MARK"});
  ExpectContains(ErrorFor(PickleBuilder().Proto().Op(']').Mark().Int(1).Int(2).Op('u').bytes()),
                 {"(SETITEMS)", "SETITEM on a list"});
}

TEST(PickleTest, SizesLargerThanTheFileAreRejectedBeforeAllocating) {
  // BINUNICODE / BINSTRING / BINBYTES claiming 4 GB - 1 in a 12-byte file.
  for (char op : {'X', 'T', 'B'}) {
    const std::string bytes = PickleBuilder().Proto().Op(op).U32(0xffffffffu).Raw("ab").bytes();
    ExpectContains(ErrorFor(bytes), {"bad.pkl: byte 2", "needs 4294967295 byte(s)",
                                     "the file has 2 left"});
  }
  // An array whose shape needs far more bytes than the data holds (10^18 elements).
  PickleBuilder p;
  p.Proto().Array("f8", "<", {1000000000, 1000000000}, PickleBuilder::F8({1.0}), false).Stop();
  ExpectContains(ErrorFor(p.bytes()), {"bad.pkl: byte ", "(BUILD)", "(1000000000, 1000000000)",
                                       "the pickle holds 8"});
  // A FRAME longer than the file, a LONG1 wider than 64 bits.
  const std::string frame =
      PickleBuilder().Proto(4).Op('\x95').bytes() + std::string("\x10\0\0\0\0\0\0\0", 8);
  ExpectContains(ErrorFor(frame + "N."), {"byte 2 (FRAME)", "frame of 16 bytes"});
  ExpectContains(ErrorFor(PickleBuilder().Proto().Op('\x8a').Byte(9).Raw("123456789").bytes()),
                 {"byte 2 (LONG1)", "9-byte integer"});
}

}  // namespace
}  // namespace vipcap
