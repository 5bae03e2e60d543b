#include "datasets/mocap/bvh.h"

#include <Eigen/Geometry>
#include <charconv>
#include <cmath>
#include <limits>
#include <map>

#include "core/error.h"
#include "core/file_util.h"

namespace vipcap {

const char* BvhChannelName(BvhChannel channel) {
  switch (channel) {
    case BvhChannel::kXposition: return "Xposition";
    case BvhChannel::kYposition: return "Yposition";
    case BvhChannel::kZposition: return "Zposition";
    case BvhChannel::kXrotation: return "Xrotation";
    case BvhChannel::kYrotation: return "Yrotation";
    case BvhChannel::kZrotation: return "Zrotation";
  }
  return "?";
}

int BvhMotion::num_channels() const {
  int n = 0;
  for (const BvhJoint& j : joints) n += static_cast<int>(j.channels.size());
  return n;
}

int BvhMotion::FindJoint(const std::string& name) const {
  for (int i = 0; i < num_joints(); ++i) {
    if (joints[i].name == name) return i;
  }
  return -1;
}

std::string BvhMotion::JointNames() const {
  std::string out;
  for (const BvhJoint& j : joints) out += (out.empty() ? "" : ", ") + j.name;
  return out;
}

namespace {

bool IsSpace(char c) { return c == ' ' || c == '\t' || c == '\v' || c == '\f'; }

// Splits the text into lines; "\n", "\r\n" and a lone "\r" all end a line (CMU's files mix
// CRLF and LF).
std::vector<std::string> SplitLines(const std::string& text) {
  std::vector<std::string> lines;
  std::string current;
  for (size_t i = 0; i < text.size(); ++i) {
    const char c = text[i];
    if (c == '\n' || c == '\r') {
      lines.push_back(std::move(current));
      current.clear();
      if (c == '\r' && i + 1 < text.size() && text[i + 1] == '\n') ++i;
    } else {
      current += c;
    }
  }
  if (!current.empty()) lines.push_back(std::move(current));
  return lines;
}

// Whitespace-separated words; '{' and '}' are words of their own even when glued to others.
std::vector<std::string> SplitWords(const std::string& line, bool split_braces) {
  std::vector<std::string> words;
  std::string current;
  auto flush = [&] {
    if (!current.empty()) words.push_back(std::move(current));
    current.clear();
  };
  for (char c : line) {
    if (IsSpace(c)) {
      flush();
    } else if (split_braces && (c == '{' || c == '}')) {
      flush();
      words.emplace_back(1, c);
    } else {
      current += c;
    }
  }
  flush();
  return words;
}

// Strict number parsing: the whole token must be a number (an optional leading '+' is allowed,
// as some writers emit it). NaN and infinities parse; callers reject them with context.
bool ParseNumber(const std::string& token, double* value) {
  const char* begin = token.data();
  const char* end = token.data() + token.size();
  if (begin != end && *begin == '+') ++begin;
  if (begin == end) return false;
  const std::from_chars_result r = std::from_chars(begin, end, *value);
  return r.ec == std::errc() && r.ptr == end;
}

struct Token {
  std::string text;
  int line = 0;  // 1-based
};

// The hierarchy part: a token stream over the lines, with line numbers.
class Lexer {
 public:
  Lexer(const std::vector<std::string>& lines, const std::string& path)
      : lines_(lines), path_(path) {}

  // Next token, or an empty token (line = last line) at the end of the file.
  Token Next() {
    while (word_ >= words_.size()) {
      if (line_ >= lines_.size()) return Token{"", static_cast<int>(lines_.size())};
      words_ = SplitWords(lines_[line_], true);
      word_ = 0;
      ++line_;
    }
    return Token{words_[word_++], static_cast<int>(line_)};
  }
  // The remaining words of the current line (consumed).
  std::vector<Token> RestOfLine() {
    std::vector<Token> out;
    while (word_ < words_.size()) out.push_back(Token{words_[word_++], static_cast<int>(line_)});
    return out;
  }
  // Index (0-based) of the first line not yet tokenized; valid when the current line is done.
  size_t next_line() const { return line_; }
  bool line_done() const { return word_ >= words_.size(); }

  template <typename... Args>
  [[noreturn]] void Fail(int line, Args&&... what) const {
    throw InputError(path_, "line ", line, ": ", std::forward<Args>(what)...);
  }

  double Number(const Token& t, const char* what) const {
    double v = 0.0;
    if (t.text.empty()) Fail(t.line, "unexpected end of file, expected ", what);
    if (!ParseNumber(t.text, &v)) Fail(t.line, "'", t.text, "' is not a number (", what, ")");
    if (!std::isfinite(v)) Fail(t.line, what, " is ", t.text, " (must be finite)");
    return v;
  }

 private:
  const std::vector<std::string>& lines_;
  const std::string& path_;
  size_t line_ = 0;              // lines consumed
  std::vector<std::string> words_;
  size_t word_ = 0;
};

bool ChannelFromName(const std::string& name, BvhChannel* channel) {
  static const std::map<std::string, BvhChannel> kNames = {
      {"Xposition", BvhChannel::kXposition}, {"Yposition", BvhChannel::kYposition},
      {"Zposition", BvhChannel::kZposition}, {"Xrotation", BvhChannel::kXrotation},
      {"Yrotation", BvhChannel::kYrotation}, {"Zrotation", BvhChannel::kZrotation}};
  auto it = kNames.find(name);
  if (it == kNames.end()) return false;
  *channel = it->second;
  return true;
}

class HierarchyParser {
 public:
  HierarchyParser(Lexer* lex, BvhMotion* bvh) : lex_(*lex), bvh_(*bvh) {}

  // Parses from HIERARCHY up to and including the MOTION keyword.
  void Parse() {
    Token t = lex_.Next();
    if (t.text != "HIERARCHY") {
      lex_.Fail(t.line, t.text.empty() ? "empty file, expected HIERARCHY"
                                       : StrCat("expected HIERARCHY, found '", t.text, "'"));
    }
    for (;;) {
      t = lex_.Next();
      if (t.text == "ROOT") {
        ParseJoint(t, -1);
      } else if (t.text == "MOTION") {
        if (bvh_.joints.empty()) lex_.Fail(t.line, "MOTION before any ROOT joint");
        return;
      } else if (t.text.empty()) {
        lex_.Fail(t.line, "unexpected end of file: no MOTION section");
      } else if (t.text == "}") {
        lex_.Fail(t.line, "unexpected '}' (no joint is open)");
      } else {
        lex_.Fail(t.line, "unknown keyword '", t.text, "' (expected ROOT or MOTION)");
      }
    }
  }

 private:
  // `keyword` is the ROOT/JOINT token just read.
  void ParseJoint(const Token& keyword, int parent) {
    std::vector<Token> rest = lex_.RestOfLine();
    bool brace_on_line = !rest.empty() && rest.back().text == "{";
    if (brace_on_line) rest.pop_back();
    if (rest.empty()) lex_.Fail(keyword.line, keyword.text, " without a name");
    std::string name;
    for (const Token& w : rest) name += (name.empty() ? "" : " ") + w.text;
    for (const Token& w : rest) {
      if (w.text == "{" || w.text == "}") {
        lex_.Fail(keyword.line, "unexpected '", w.text, "' in the name of ", keyword.text, " ",
                  name);
      }
    }
    const int existing = bvh_.FindJoint(name);
    if (existing >= 0) {
      lex_.Fail(keyword.line, "duplicate joint name '", name, "' (first declared at line ",
                bvh_.joints[existing].line, ")");
    }
    if (!brace_on_line) {
      const Token open = lex_.Next();
      if (open.text != "{") {
        lex_.Fail(open.line, "expected '{' after ", keyword.text, " ", name, ", found ",
                  open.text.empty() ? "end of file" : "'" + open.text + "'");
      }
    }
    const int index = static_cast<int>(bvh_.joints.size());
    {
      BvhJoint joint;
      joint.name = name;
      joint.parent = parent;
      joint.line = keyword.line;
      joint.first_channel = channel_count_;
      bvh_.joints.push_back(std::move(joint));
    }
    bool have_offset = false;
    bool have_channels = false;
    for (;;) {
      const Token t = lex_.Next();
      if (t.text == "OFFSET") {
        if (have_offset) lex_.Fail(t.line, "second OFFSET in joint '", name, "'");
        bvh_.joints[index].offset = ReadVector("OFFSET");
        have_offset = true;
      } else if (t.text == "CHANNELS") {
        if (have_channels) lex_.Fail(t.line, "second CHANNELS in joint '", name, "'");
        if (static_cast<int>(bvh_.joints.size()) != index + 1) {
          lex_.Fail(t.line, "CHANNELS of joint '", name,
                    "' must come before its child joints (the motion columns follow "
                    "declaration order)");
        }
        ReadChannels(t, index);
        have_channels = true;
      } else if (t.text == "JOINT") {
        if (!have_offset) lex_.Fail(t.line, "joint '", name, "' has no OFFSET before its children");
        ParseJoint(t, index);
      } else if (t.text == "End") {
        ReadEndSite(t, index);
      } else if (t.text == "}") {
        if (!have_offset) lex_.Fail(t.line, "joint '", name, "' has no OFFSET");
        return;
      } else if (t.text.empty() || t.text == "MOTION") {
        lex_.Fail(t.line, "missing '}' closing ", keyword.text, " ", name, " (opened at line ",
                  keyword.line, ")", t.text.empty() ? " before the end of the file" : "");
      } else if (t.text == "{") {
        lex_.Fail(t.line, "unexpected '{' in joint '", name, "'");
      } else {
        lex_.Fail(t.line, "unknown keyword '", t.text, "' in joint '", name,
                  "' (expected OFFSET, CHANNELS, JOINT, End Site or '}')");
      }
    }
  }

  Eigen::Vector3d ReadVector(const char* what) {
    Eigen::Vector3d v;
    for (int i = 0; i < 3; ++i) v[i] = lex_.Number(lex_.Next(), what);
    return v;
  }

  void ReadChannels(const Token& keyword, int index) {
    const Token count_token = lex_.Next();
    double count_value = 0.0;
    if (!ParseNumber(count_token.text, &count_value) || count_value != std::floor(count_value) ||
        count_value < 0 || count_value > 6) {
      lex_.Fail(count_token.line, "CHANNELS count must be an integer 0..6, found '",
                count_token.text, "'");
    }
    BvhJoint& joint = bvh_.joints[index];
    const int count = static_cast<int>(count_value);
    for (int i = 0; i < count; ++i) {
      const Token t = lex_.Next();
      BvhChannel c;
      if (!ChannelFromName(t.text, &c)) {
        lex_.Fail(t.line, "unknown channel '", t.text, "' in joint '", joint.name,
                  "' (CHANNELS says ", count, "; expected X/Y/Zposition or X/Y/Zrotation)");
      }
      for (BvhChannel seen : joint.channels) {
        if (seen == c) lex_.Fail(t.line, "channel ", t.text, " listed twice in joint '", joint.name, "'");
      }
      joint.channels.push_back(c);
    }
    joint.first_channel = channel_count_;
    channel_count_ += count;
  }

  void ReadEndSite(const Token& keyword, int index) {
    const Token site = lex_.Next();
    if (site.text != "Site") {
      lex_.Fail(site.line, "expected 'End Site', found 'End ", site.text, "'");
    }
    BvhJoint& joint = bvh_.joints[index];
    if (joint.has_end_site) lex_.Fail(keyword.line, "second End Site in joint '", joint.name, "'");
    Token t = lex_.Next();
    if (t.text != "{") lex_.Fail(t.line, "expected '{' after End Site, found '", t.text, "'");
    t = lex_.Next();
    if (t.text != "OFFSET") lex_.Fail(t.line, "expected OFFSET in End Site, found '", t.text, "'");
    bvh_.joints[index].end_site = ReadVector("End Site OFFSET");
    bvh_.joints[index].has_end_site = true;
    t = lex_.Next();
    if (t.text != "}") {
      lex_.Fail(t.line, "missing '}' closing the End Site of '", bvh_.joints[index].name,
                "' (opened at line ", keyword.line, "), found ",
                t.text.empty() ? "end of file" : "'" + t.text + "'");
    }
  }

  Lexer& lex_;
  BvhMotion& bvh_;
  int channel_count_ = 0;
};

}  // namespace

BvhMotion ParseBvh(const std::string& text, const std::string& path) {
  BvhMotion bvh;
  bvh.path = path;
  const std::vector<std::string> lines = SplitLines(text);
  Lexer lex(lines, path);
  HierarchyParser(&lex, &bvh).Parse();

  // MOTION header: "Frames: N" and "Frame Time: dt" (tokens may share or span lines).
  Token t = lex.Next();
  if (t.text != "Frames:") {
    lex.Fail(t.line, "expected 'Frames:' after MOTION, found ",
             t.text.empty() ? "end of file" : "'" + t.text + "'");
  }
  const int frames_line = t.line;
  t = lex.Next();
  double frames_value = 0.0;
  if (!ParseNumber(t.text, &frames_value) || frames_value < 0 ||
      frames_value != std::floor(frames_value) || frames_value > 1e9) {
    lex.Fail(t.line, "Frames: must be a non-negative integer, found '", t.text, "'");
  }
  const int declared_frames = static_cast<int>(frames_value);
  t = lex.Next();
  if (t.text != "Frame") lex.Fail(t.line, "expected 'Frame Time:', found '", t.text, "'");
  t = lex.Next();
  if (t.text != "Time:") lex.Fail(t.line, "expected 'Frame Time:', found 'Frame ", t.text, "'");
  t = lex.Next();
  double frame_time = 0.0;
  if (!ParseNumber(t.text, &frame_time)) {
    lex.Fail(t.line, "Frame Time: '", t.text, "' is not a number");
  }
  if (!std::isfinite(frame_time) || frame_time <= 0.0) {
    lex.Fail(t.line, "Frame Time must be a positive number of seconds, got ", t.text);
  }
  bvh.frame_time = frame_time;
  if (!lex.line_done()) {
    lex.Fail(t.line, "unexpected '", lex.RestOfLine().front().text, "' after the Frame Time");
  }

  // Rows: one per non-blank line.
  const int channels = bvh.num_channels();
  bvh.frames.resize(declared_frames, channels);
  int frame = 0;
  int last_line = frames_line;
  for (size_t i = lex.next_line(); i < lines.size(); ++i) {
    const int line = static_cast<int>(i) + 1;
    const std::vector<std::string> values = SplitWords(lines[i], false);
    if (values.empty()) continue;
    if (frame >= declared_frames) {
      throw InputError(path, "line ", line, ": more frame rows than 'Frames: ", declared_frames,
                       "' (line ", frames_line, ") declares");
    }
    if (static_cast<int>(values.size()) != channels) {
      throw InputError(path, "line ", line, ": frame ", frame, " has ", values.size(),
                       " values, expected ", channels, " (one per channel)");
    }
    for (int c = 0; c < channels; ++c) {
      double v = 0.0;
      if (!ParseNumber(values[c], &v)) {
        throw InputError(path, "line ", line, ": '", values[c], "' is not a number (value ",
                         c + 1, " of frame ", frame, ")");
      }
      if (!std::isfinite(v)) {
        throw InputError(path, "line ", line, ": value ", c + 1, " of frame ", frame, " is ",
                         values[c], " (must be finite)");
      }
      bvh.frames(frame, c) = v;
    }
    ++frame;
    last_line = line;
  }
  if (frame != declared_frames) {
    throw InputError(path, "line ", frames_line, ": 'Frames: ", declared_frames, "' but ",
                     frame, " frame rows follow (the data ends at line ", last_line, ")");
  }
  return bvh;
}

BvhMotion ReadBvh(const std::string& path) { return ParseBvh(ReadFileText(path), path); }

Eigen::Matrix3d BvhLocalRotation(const BvhJoint& joint, const double* row) {
  Eigen::Matrix3d r = Eigen::Matrix3d::Identity();
  if (row == nullptr) return r;
  constexpr double kDegree = 3.14159265358979323846 / 180.0;
  for (size_t k = 0; k < joint.channels.size(); ++k) {
    const double angle = row[joint.first_channel + k] * kDegree;
    switch (joint.channels[k]) {
      case BvhChannel::kXrotation:
        r = r * Eigen::AngleAxisd(angle, Eigen::Vector3d::UnitX()).toRotationMatrix();
        break;
      case BvhChannel::kYrotation:
        r = r * Eigen::AngleAxisd(angle, Eigen::Vector3d::UnitY()).toRotationMatrix();
        break;
      case BvhChannel::kZrotation:
        r = r * Eigen::AngleAxisd(angle, Eigen::Vector3d::UnitZ()).toRotationMatrix();
        break;
      default:
        break;
    }
  }
  return r;
}

Eigen::Vector3d BvhLocalTranslation(const BvhJoint& joint, const double* row) {
  Eigen::Vector3d t = joint.offset;
  if (row == nullptr) return t;
  for (size_t k = 0; k < joint.channels.size(); ++k) {
    const double v = row[joint.first_channel + k];
    switch (joint.channels[k]) {
      case BvhChannel::kXposition: t.x() += v; break;
      case BvhChannel::kYposition: t.y() += v; break;
      case BvhChannel::kZposition: t.z() += v; break;
      default: break;
    }
  }
  return t;
}

BvhPose BvhForwardKinematics(const BvhMotion& bvh, int frame) {
  VIPCAP_CHECK(frame == kBvhRestPose || (frame >= 0 && frame < bvh.num_frames()), "frame ", frame,
               " out of range for ", bvh.path, " (", bvh.num_frames(), " frames)");
  const double* row = frame == kBvhRestPose ? nullptr : bvh.frames.row(frame).data();
  const int n = bvh.num_joints();
  BvhPose pose;
  pose.world_from_joint.resize(n);
  pose.joint_in_world.resize(n);
  pose.end_site_in_world.assign(
      n, Eigen::Vector3d::Constant(std::numeric_limits<double>::quiet_NaN()));
  for (int j = 0; j < n; ++j) {
    const BvhJoint& joint = bvh.joints[j];
    const Eigen::Matrix3d local_r = BvhLocalRotation(joint, row);
    const Eigen::Vector3d local_t = BvhLocalTranslation(joint, row);
    if (joint.parent < 0) {
      pose.world_from_joint[j] = local_r;
      pose.joint_in_world[j] = local_t;
    } else {
      const Eigen::Matrix3d& parent_r = pose.world_from_joint[joint.parent];
      pose.world_from_joint[j] = parent_r * local_r;
      pose.joint_in_world[j] = pose.joint_in_world[joint.parent] + parent_r * local_t;
    }
    if (joint.has_end_site) {
      pose.end_site_in_world[j] = pose.joint_in_world[j] + pose.world_from_joint[j] * joint.end_site;
    }
  }
  return pose;
}

}  // namespace vipcap
