// SPDX-License-Identifier: Apache-2.0
// BVH writer and reader, written from the Biovision format description (M. Meredith and
// S. Maddock, "Motion Capture File Formats Explained", University of Sheffield, 2001) and the
// files MotionBuilder, Blender and the CMU motion-capture database produce.
#include "core/bvh.h"

#include <algorithm>
#include <array>
#include <cctype>
#include <charconv>
#include <cmath>
#include <fstream>
#include <numbers>
#include <optional>
#include <set>
#include <sstream>
#include <string_view>

#include "core/atomic_file.h"
#include "core/number_text.h"

namespace mocap {
namespace {

constexpr double kDegPerRad = 180.0 / std::numbers::pi;
constexpr double kRadPerDeg = std::numbers::pi / 180.0;
// Deeper nesting than any skeleton has; bounds the reader's recursion on hostile files.
constexpr int kMaxDepth = 256;
constexpr std::array<char, 3> kAxisLetters = {'X', 'Y', 'Z'};

// Our Z-up world to the file's Y-up axes: (x, y, z) -> (x, z, -y).
Eigen::Matrix3d FileFromWorldAxes(bool y_up) {
  Eigen::Matrix3d c = Eigen::Matrix3d::Identity();
  if (y_up) c << 1, 0, 0, 0, 0, 1, 0, -1, 0;
  return c;
}

std::optional<double> MmPerUnit(std::string_view units) {
  if (units == "mm") return 1.0;
  if (units == "cm") return 10.0;
  if (units == "m") return 1000.0;
  return std::nullopt;
}

// 'text' (appended: GCC 12 warns falsely on "literal" + std::string at -O3).
std::string Quoted(std::string_view text) {
  std::string quoted(1, '\'');
  quoted.append(text);
  quoted.push_back('\'');
  return quoted;
}

// --- Writing. ---

// Fixed notation with `decimals` digits, trailing zeros (and a bare point) dropped, "-0" as
// "0": short lines for the many values that are round, no exponent for any.
void AppendNumber(std::string& out, double value, int decimals) {
  const size_t start = out.size();
  AppendFixed(out, value, decimals);
  if (out.find('.', start) != std::string::npos) {
    while (out.back() == '0') out.pop_back();
    if (out.back() == '.') out.pop_back();
  }
  if (out.size() - start == 2 && out[start] == '-' && out[start + 1] == '0') {
    out.erase(start, 1);
  }
}

// Fixed notation, shortest digits that read back to the same double.
void AppendShortestFixed(std::string& out, double value) {
  char buffer[512];
  auto result = std::to_chars(buffer, buffer + sizeof(buffer), value, std::chars_format::fixed);
  if (result.ec != std::errc()) result = std::to_chars(buffer, buffer + sizeof(buffer), value);
  out.append(buffer, result.ptr);
}

Status CheckJoints(const std::string& path, const std::vector<BvhJoint>& joints) {
  const std::string where = "BVH export " + path + ": ";
  if (joints.empty()) return Status::Error(where + "no joints");
  std::set<std::string_view> names;
  for (size_t j = 0; j < joints.size(); ++j) {
    const BvhJoint& joint = joints[j];
    const std::string which = "joint " + std::to_string(j) + " (" + Quoted(joint.name) + ")";
    if (joint.name.empty()) {
      return Status::Error(where + "joint " + std::to_string(j) + ": empty name");
    }
    if (joint.name.find_first_of(" \t\r\n{}") != std::string::npos) {
      return Status::Error(where + which + ": the name holds white space or a brace");
    }
    if (!names.insert(joint.name).second) {
      return Status::Error(where + which + ": the name appears twice");
    }
    if (joint.parent < -1 || joint.parent >= static_cast<int>(j)) {
      return Status::Error(where + which + ": parent " + std::to_string(joint.parent) +
                           " must be -1 or the index of an earlier joint");
    }
    if (!joint.offset_mm.allFinite() || !joint.end_site_mm.allFinite()) {
      return Status::Error(where + which + ": offset or end site is not finite");
    }
  }
  return Status::Ok();
}

class BvhWriter {
 public:
  BvhWriter(const std::vector<BvhJoint>& joints, const BvhOptions& options, double mm_per_unit)
      : joints_(joints),
        file_from_world_(FileFromWorldAxes(options.y_up)),
        units_per_mm_(1.0 / mm_per_unit),
        // 1e-8 mm in the file's unit.
        length_decimals_(8 + static_cast<int>(std::lround(std::log10(mm_per_unit)))),
        children_(joints.size()) {
    for (size_t j = 0; j < joints.size(); ++j) {
      if (joints[j].parent >= 0) children_[static_cast<size_t>(joints[j].parent)].push_back(j);
    }
  }

  // The hierarchy text; fills the depth-first joint order of the motion lines.
  std::string Hierarchy() {
    std::string out = "HIERARCHY\n";
    for (size_t j = 0; j < joints_.size(); ++j) {
      if (joints_[j].parent < 0) AppendJoint(out, j, 0);
    }
    out += "MOTION\n";
    return out;
  }

  const std::vector<size_t>& order() const { return order_; }

  void AppendLength(std::string& out, double value_in_file) const {
    AppendNumber(out, value_in_file, length_decimals_);
  }
  Eigen::Vector3d ToFile(const Eigen::Vector3d& v_mm) const {
    return units_per_mm_ * (file_from_world_ * v_mm);
  }
  Eigen::Matrix3d ToFile(const Eigen::Matrix3d& r) const {
    return file_from_world_ * r * file_from_world_.transpose();
  }

 private:
  void AppendVector(std::string& out, const Eigen::Vector3d& v_mm) const {
    const Eigen::Vector3d v = ToFile(v_mm);
    for (int a = 0; a < 3; ++a) {
      out += ' ';
      AppendLength(out, v[a]);
    }
  }

  void AppendJoint(std::string& out, size_t j, int depth) {
    order_.push_back(j);
    const BvhJoint& joint = joints_[j];
    const std::string indent(static_cast<size_t>(depth), '\t');
    out.append(indent).append(depth == 0 ? "ROOT " : "JOINT ").append(joint.name) += '\n';
    out.append(indent).append("{\n");
    out.append(indent).append("\tOFFSET");
    AppendVector(out, joint.offset_mm);
    out += '\n';
    out.append(indent).append(joint.has_position ? "\tCHANNELS 6" : "\tCHANNELS 3");
    if (joint.has_position) out += " Xposition Yposition Zposition";
    for (int axis : EulerOrderAxes(joint.order)) {
      out.append(" ").push_back(kAxisLetters[static_cast<size_t>(axis)]);
      out += "rotation";
    }
    out += '\n';
    for (size_t child : children_[j]) AppendJoint(out, child, depth + 1);
    if (children_[j].empty() || !joint.end_site_mm.isZero()) {
      out.append(indent).append("\tEnd Site\n");
      out.append(indent).append("\t{\n");
      out.append(indent).append("\t\tOFFSET");
      AppendVector(out, joint.end_site_mm);
      out += '\n';
      out.append(indent).append("\t}\n");
    }
    out.append(indent).append("}\n");
  }

  const std::vector<BvhJoint>& joints_;
  const Eigen::Matrix3d file_from_world_;
  const double units_per_mm_;
  const int length_decimals_;
  std::vector<std::vector<size_t>> children_;
  std::vector<size_t> order_;
};

// --- Reading. ---

bool IsSpace(char c) { return c == ' ' || c == '\t' || c == '\r' || c == '\f' || c == '\v'; }

std::string_view Trim(std::string_view s) {
  while (!s.empty() && IsSpace(s.front())) s.remove_prefix(1);
  while (!s.empty() && IsSpace(s.back())) s.remove_suffix(1);
  return s;
}

void SplitWords(std::string_view line, std::vector<std::string_view>& words) {
  words.clear();
  size_t i = 0;
  while (i < line.size()) {
    while (i < line.size() && IsSpace(line[i])) ++i;
    const size_t start = i;
    while (i < line.size() && !IsSpace(line[i])) ++i;
    if (i > start) words.push_back(line.substr(start, i - start));
  }
}

bool EqualsIgnoringCase(std::string_view a, std::string_view b) {
  return a.size() == b.size() && std::equal(a.begin(), a.end(), b.begin(), [](char x, char y) {
           return std::tolower(static_cast<unsigned char>(x)) ==
                  std::tolower(static_cast<unsigned char>(y));
         });
}

// A finite decimal number (an optional '+', fixed or scientific); nullopt otherwise.
std::optional<double> ParseNumber(std::string_view word) {
  if (!word.empty() && word.front() == '+') word.remove_prefix(1);
  if (word.empty()) return std::nullopt;
  double value = 0;
  const auto [end, ec] = std::from_chars(word.data(), word.data() + word.size(), value);
  if (ec != std::errc() || end != word.data() + word.size() || !std::isfinite(value)) {
    return std::nullopt;
  }
  return value;
}

struct Token {
  std::string_view text;
  int line = 0;
};

// Where a joint's values sit in a motion line.
struct JointChannels {
  std::array<int, 3> position = {-1, -1, -1};  // Per file axis X, Y, Z; -1: none.
  std::array<int, 3> rotation = {-1, -1, -1};  // In the order's sequence; -1: none.
  int declared_line = 0;                       // Of CHANNELS; 0: not declared.
  bool has_offset = false;
};

class BvhParser {
 public:
  BvhParser(const std::string& path, const std::string& text, const BvhOptions& options,
            double mm_per_unit)
      : path_(path),
        text_(text),
        world_from_file_(FileFromWorldAxes(options.y_up).transpose()),
        mm_per_unit_(mm_per_unit) {}

  StatusOr<BvhFile> Parse() {
    TokenizeHierarchy();
    if (Status s = ParseHierarchy(); !s.ok()) return s;
    if (!motion_found_) return Error(line_, "missing MOTION section after the hierarchy");
    if (Status s = ParseMotion(); !s.ok()) return s;
    return std::move(file_);
  }

 private:
  Status Error(int line, const std::string& what) const {
    std::string where = path_;
    where.append(":").append(std::to_string(line)).append(": ");
    return Status::Error(where.append(what));
  }

  // The next line (without '\n'), or false at the end of the text.
  bool NextLine(std::string_view& line) {
    if (pos_ >= text_.size()) return false;
    const size_t end = text_.find('\n', pos_);
    line = std::string_view(text_).substr(pos_, end == std::string::npos ? end : end - pos_);
    pos_ = end == std::string::npos ? text_.size() : end + 1;
    ++line_;
    return true;
  }

  // Every word up to the MOTION line, with its line number.
  void TokenizeHierarchy() {
    std::string_view line;
    std::vector<std::string_view> words;
    while (NextLine(line)) {
      SplitWords(line, words);
      if (!words.empty() && EqualsIgnoringCase(words[0], "MOTION")) {
        motion_found_ = true;
        return;
      }
      for (std::string_view w : words) tokens_.push_back({w, line_});
    }
  }

  bool AtEnd() const { return next_ >= tokens_.size(); }
  int CurrentLine() const { return AtEnd() ? line_ : tokens_[next_].line; }

  Status Expect(std::string_view word, std::string_view context) {
    if (AtEnd()) {
      return Error(CurrentLine(), "expected " + Quoted(word) + " " + std::string(context) +
                                      ", found the end of the hierarchy");
    }
    if (!EqualsIgnoringCase(tokens_[next_].text, word)) {
      return Error(CurrentLine(), "expected " + Quoted(word) + " " + std::string(context) +
                                      ", found " + Quoted(tokens_[next_].text));
    }
    ++next_;
    return Status::Ok();
  }

  Status ReadVector(Eigen::Vector3d& v, std::string_view context) {
    for (int a = 0; a < 3; ++a) {
      if (AtEnd())
        return Error(CurrentLine(), "OFFSET of " + std::string(context) + " needs 3 numbers");
      const Token& t = tokens_[next_++];
      const std::optional<double> value = ParseNumber(t.text);
      if (!value) {
        return Error(t.line, "OFFSET of " + std::string(context) + ": " + Quoted(t.text) +
                                 " is not a number");
      }
      v[a] = *value;
    }
    v = mm_per_unit_ * (world_from_file_ * v);
    return Status::Ok();
  }

  Status ParseHierarchy() {
    if (tokens_.empty() && !motion_found_) return Error(1, "not a BVH file: empty");
    if (AtEnd() || !EqualsIgnoringCase(tokens_[0].text, "HIERARCHY")) {
      return Error(CurrentLine(), "not a BVH file: it must start with HIERARCHY");
    }
    ++next_;
    while (!AtEnd()) {
      if (Status s = Expect("ROOT", "(a hierarchy is one or more ROOT blocks)"); !s.ok()) return s;
      if (Status s = ParseJoint(-1, tokens_[next_ - 1].line, 0); !s.ok()) return s;
    }
    if (file_.joints.empty()) return Error(CurrentLine(), "the hierarchy has no ROOT");
    return Status::Ok();
  }

  // After ROOT or JOINT (on `keyword_line`): the name, then the block.
  Status ParseJoint(int parent, int keyword_line, int depth) {
    if (depth > kMaxDepth) return Error(keyword_line, "joints nested deeper than 256 levels");
    std::string name;
    while (!AtEnd() && tokens_[next_].line == keyword_line && tokens_[next_].text != "{") {
      if (!name.empty()) name += ' ';
      name.append(tokens_[next_++].text);
    }
    if (name.empty()) return Error(keyword_line, "a joint without a name");
    const int index = static_cast<int>(file_.joints.size());
    BvhJoint joint;
    joint.name = name;
    joint.parent = parent;
    file_.joints.push_back(std::move(joint));
    channels_.emplace_back();
    const std::string context = "joint " + Quoted(name);
    if (Status s = Expect("{", "after " + context); !s.ok()) return s;
    bool end_site = false;
    while (true) {
      if (AtEnd()) return Error(CurrentLine(), context + ": missing '}'");
      const Token t = tokens_[next_++];
      if (t.text == "}") break;
      if (EqualsIgnoringCase(t.text, "OFFSET")) {
        if (channels_[static_cast<size_t>(index)].has_offset) {
          return Error(t.line, context + " has a second OFFSET");
        }
        channels_[static_cast<size_t>(index)].has_offset = true;
        if (Status s = ReadVector(file_.joints[static_cast<size_t>(index)].offset_mm, context);
            !s.ok()) {
          return s;
        }
      } else if (EqualsIgnoringCase(t.text, "CHANNELS")) {
        if (Status s = ParseChannels(index, t.line, context); !s.ok()) return s;
      } else if (EqualsIgnoringCase(t.text, "JOINT")) {
        if (Status s = ParseJoint(index, t.line, depth + 1); !s.ok()) return s;
      } else if (EqualsIgnoringCase(t.text, "End")) {
        if (end_site) return Error(t.line, context + " has more than one End Site");
        end_site = true;
        if (Status s = Expect("Site", "after 'End'"); !s.ok()) return s;
        if (Status s = Expect("{", "after 'End Site'"); !s.ok()) return s;
        if (Status s = Expect("OFFSET", "in the End Site of " + context); !s.ok()) return s;
        if (Status s = ReadVector(file_.joints[static_cast<size_t>(index)].end_site_mm,
                                  "the End Site of " + context);
            !s.ok()) {
          return s;
        }
        if (Status s = Expect("}", "closing the End Site of " + context); !s.ok()) return s;
      } else {
        return Error(t.line, context + ": unexpected " + Quoted(t.text) +
                                 " (expected OFFSET, CHANNELS, JOINT, End Site or '}')");
      }
    }
    if (!channels_[static_cast<size_t>(index)].has_offset) {
      return Error(keyword_line, context + " has no OFFSET");
    }
    return Status::Ok();
  }

  Status ParseChannels(int index, int line, const std::string& context) {
    JointChannels& jc = channels_[static_cast<size_t>(index)];
    if (jc.declared_line > 0) return Error(line, context + " has a second CHANNELS line");
    jc.declared_line = line;
    if (AtEnd()) return Error(line, "CHANNELS of " + context + " needs a count");
    const Token count_token = tokens_[next_++];
    const std::optional<double> count = ParseNumber(count_token.text);
    if (!count || *count < 0 || *count > 6 || *count != std::floor(*count)) {
      return Error(count_token.line, "CHANNELS of " + context + ": the count " +
                                         Quoted(count_token.text) + " is not 0 to 6");
    }
    int positions = 0, rotations = 0;
    std::array<int, 3> rotation_axes = {-1, -1, -1};
    for (int c = 0; c < static_cast<int>(*count); ++c) {
      if (AtEnd() || tokens_[next_].line != line) {
        return Error(line, "CHANNELS of " + context + " lists fewer than " +
                               std::string(count_token.text) + " channels");
      }
      const std::string_view word = tokens_[next_++].text;
      int axis = -1;
      if (word.size() > 1) {
        const char letter = static_cast<char>(std::toupper(static_cast<unsigned char>(word[0])));
        for (int a = 0; a < 3; ++a) {
          if (letter == kAxisLetters[static_cast<size_t>(a)]) axis = a;
        }
      }
      const std::string_view kind = word.size() > 1 ? word.substr(1) : "";
      const int channel = channel_count_++;
      if (axis >= 0 && EqualsIgnoringCase(kind, "position")) {
        if (jc.position[static_cast<size_t>(axis)] >= 0) {
          return Error(line, "CHANNELS of " + context + " repeats " + Quoted(word));
        }
        jc.position[static_cast<size_t>(axis)] = channel;
        ++positions;
      } else if (axis >= 0 && EqualsIgnoringCase(kind, "rotation")) {
        if (std::find(rotation_axes.begin(), rotation_axes.end(), axis) != rotation_axes.end()) {
          return Error(line, "CHANNELS of " + context + " repeats " + Quoted(word));
        }
        rotation_axes[static_cast<size_t>(rotations)] = axis;
        jc.rotation[static_cast<size_t>(rotations)] = channel;
        ++rotations;
      } else {
        return Error(line, "CHANNELS of " + context + ": unknown channel " + Quoted(word));
      }
    }
    if (!AtEnd() && tokens_[next_].line == line) {
      return Error(line, "CHANNELS of " + context + " lists more than " +
                             std::string(count_token.text) + " channels");
    }
    if ((positions != 0 && positions != 3) || (rotations != 0 && rotations != 3)) {
      return Error(
          line, "CHANNELS of " + context + ": need 0 or 3 position and 0 or 3 rotation channels");
    }
    BvhJoint& joint = file_.joints[static_cast<size_t>(index)];
    joint.has_position = positions == 3;
    if (rotations == 3) {
      for (EulerOrder order : kAllEulerOrders) {
        if (EulerOrderAxes(order) == rotation_axes) joint.order = order;
      }
    }
    return Status::Ok();
  }

  // "Key: value" on the next non-blank line, the key compared word by word ignoring case.
  Status HeaderValue(std::string_view key, double& value) {
    std::string_view line;
    do {
      if (!NextLine(line)) return Error(line_, "missing " + Quoted(key) + " after MOTION");
    } while (Trim(line).empty());
    const size_t colon = line.find(':');
    std::vector<std::string_view> key_words, expected_words;
    SplitWords(line.substr(0, colon), key_words);
    SplitWords(key, expected_words);
    const bool same =
        colon != std::string_view::npos && key_words.size() == expected_words.size() &&
        std::equal(key_words.begin(), key_words.end(), expected_words.begin(), EqualsIgnoringCase);
    if (!same) {
      return Error(line_, "expected " + Quoted(std::string(key) + ": ...") + ", found " +
                              Quoted(Trim(line)));
    }
    const std::string_view text = Trim(line.substr(colon + 1));
    const std::optional<double> v = ParseNumber(text);
    if (!v) return Error(line_, std::string(key) + ": " + Quoted(text) + " is not a number");
    value = *v;
    return Status::Ok();
  }

  // One frame from the values of a motion line, in our units and axes.
  void AddPose(const std::vector<double>& values) {
    const size_t joint_count = file_.joints.size();
    BvhPose& pose = file_.motion.frames.emplace_back();
    pose.translation_mm.resize(joint_count);
    pose.parent_from_joint.resize(joint_count);
    for (size_t j = 0; j < joint_count; ++j) {
      const JointChannels& jc = channels_[j];
      const BvhJoint& joint = file_.joints[j];
      if (joint.has_position) {
        Eigen::Vector3d t;
        for (int a = 0; a < 3; ++a)
          t[a] = values[static_cast<size_t>(jc.position[static_cast<size_t>(a)])];
        pose.translation_mm[j] = mm_per_unit_ * (world_from_file_ * t);
      } else {
        pose.translation_mm[j] = joint.offset_mm;
      }
      if (jc.rotation[0] >= 0) {
        const EulerAngles angles{kRadPerDeg * values[static_cast<size_t>(jc.rotation[0])],
                                 kRadPerDeg * values[static_cast<size_t>(jc.rotation[1])],
                                 kRadPerDeg * values[static_cast<size_t>(jc.rotation[2])]};
        const Eigen::Matrix3d r =
            world_from_file_ * ComposeRotation(angles, joint.order) * world_from_file_.transpose();
        pose.parent_from_joint[j] = Eigen::Quaterniond(r);
      } else {
        pose.parent_from_joint[j] = Eigen::Quaterniond::Identity();
      }
    }
  }

  Status ParseMotion() {
    double frames = 0;
    if (Status s = HeaderValue("Frames", frames); !s.ok()) return s;
    if (frames < 0 || frames != std::floor(frames) || frames > 1e9) {
      return Error(line_, "Frames: must be a whole number >= 0");
    }
    const int frames_line = line_;
    if (Status s = HeaderValue("Frame Time", file_.motion.frame_time_s); !s.ok()) return s;
    if (!(file_.motion.frame_time_s > 0)) return Error(line_, "Frame Time: must be positive");

    const auto frame_count = static_cast<size_t>(frames);
    // Lines that can still be frames bound the reservation (the count is the file's word).
    file_.motion.frames.reserve(std::min(frame_count, (text_.size() - pos_) / 2 + 1));
    std::vector<double> values(static_cast<size_t>(channel_count_));
    std::vector<std::string_view> words;
    std::string_view line;
    while (NextLine(line)) {
      SplitWords(line, words);
      if (words.empty()) continue;
      if (file_.motion.frames.size() == frame_count) {
        return Error(line_, "more frame lines than 'Frames: " + std::to_string(frame_count) +
                                "' (line " + std::to_string(frames_line) + ")");
      }
      if (words.size() != values.size()) {
        return Error(line_, "frame " + std::to_string(file_.motion.frames.size() + 1) + " has " +
                                std::to_string(words.size()) + " values, the hierarchy has " +
                                std::to_string(values.size()) + " channels");
      }
      for (size_t c = 0; c < words.size(); ++c) {
        const std::optional<double> v = ParseNumber(words[c]);
        if (!v) {
          return Error(line_, "frame " + std::to_string(file_.motion.frames.size() + 1) +
                                  ", value " + std::to_string(c + 1) + ": " + Quoted(words[c]) +
                                  " is not a number");
        }
        values[c] = *v;
      }
      AddPose(values);
    }
    // Without channels the frame lines are empty (blank lines are skipped): every frame is
    // the rest pose.
    if (channel_count_ == 0) {
      while (file_.motion.frames.size() < frame_count) AddPose(values);
    }
    if (file_.motion.frames.size() != frame_count) {
      return Error(line_, "'Frames: " + std::to_string(frame_count) + "' (line " +
                              std::to_string(frames_line) + ") but " +
                              std::to_string(file_.motion.frames.size()) + " frame lines");
    }
    return Status::Ok();
  }

  const std::string& path_;
  const std::string& text_;
  const Eigen::Matrix3d world_from_file_;
  const double mm_per_unit_;
  size_t pos_ = 0;
  int line_ = 0;
  bool motion_found_ = false;
  std::vector<Token> tokens_;
  size_t next_ = 0;
  std::vector<JointChannels> channels_;
  int channel_count_ = 0;
  BvhFile file_;
};

}  // namespace

Status BvhOptions::Check() const {
  if (!MmPerUnit(units)) {
    return Status::Error("BVH options: units must be \"mm\", \"cm\" or \"m\", got " +
                         Quoted(units));
  }
  return Status::Ok();
}

void BvhForwardKinematics(const std::vector<BvhJoint>& joints, const BvhPose& pose,
                          std::vector<Eigen::Vector3d>* joint_mm,
                          std::vector<Eigen::Quaterniond>* world_from_joint) {
  std::vector<Eigen::Quaterniond> local_rotations;
  std::vector<Eigen::Quaterniond>& rotation =
      world_from_joint != nullptr ? *world_from_joint : local_rotations;
  joint_mm->resize(joints.size());
  rotation.resize(joints.size());
  for (size_t j = 0; j < joints.size(); ++j) {
    const int parent = joints[j].parent;
    if (parent < 0) {
      (*joint_mm)[j] = pose.translation_mm[j];
      rotation[j] = pose.parent_from_joint[j];
    } else {
      const size_t p = static_cast<size_t>(parent);
      (*joint_mm)[j] = (*joint_mm)[p] + rotation[p] * pose.translation_mm[j];
      rotation[j] = rotation[p] * pose.parent_from_joint[j];
    }
  }
}

Status WriteBvh(const std::string& path, const std::vector<BvhJoint>& joints,
                const BvhMotion& motion, const BvhOptions& options) {
  if (Status s = options.Check(); !s.ok()) return s;
  if (Status s = CheckJoints(path, joints); !s.ok()) return s;
  const std::string where = "BVH export " + path + ": ";
  if (!(motion.frame_time_s > 0) || !std::isfinite(motion.frame_time_s)) {
    return Status::Error(where + "frame_time_s must be positive and finite");
  }
  BvhWriter writer(joints, options, *MmPerUnit(options.units));
  std::string out = writer.Hierarchy();
  out += "Frames: ";
  out += std::to_string(motion.frames.size());
  out += "\nFrame Time: ";
  AppendShortestFixed(out, motion.frame_time_s);
  out += '\n';

  StatusOr<AtomicFile> file = AtomicFile::Create(path);
  if (!file.ok()) return file.status();
  std::vector<EulerAngles> previous(joints.size());
  for (size_t f = 0; f < motion.frames.size(); ++f) {
    const BvhPose& pose = motion.frames[f];
    const std::string frame = "frame " + std::to_string(f);
    if (pose.translation_mm.size() != joints.size() ||
        pose.parent_from_joint.size() != joints.size()) {
      return Status::Error(where + frame + " has " + std::to_string(pose.translation_mm.size()) +
                           " translations and " + std::to_string(pose.parent_from_joint.size()) +
                           " rotations for " + std::to_string(joints.size()) + " joints");
    }
    bool first_value = true;
    for (size_t j : writer.order()) {
      const BvhJoint& joint = joints[j];
      const Eigen::Quaterniond& q = pose.parent_from_joint[j];
      const double norm = q.norm();
      if (!q.coeffs().allFinite() || !(norm > 0.5 && norm < 2.0)) {
        return Status::Error(where + frame + ", joint " + Quoted(joint.name) +
                             ": the rotation is not a unit quaternion");
      }
      if (joint.has_position) {
        if (!pose.translation_mm[j].allFinite()) {
          return Status::Error(where + frame + ", joint " + Quoted(joint.name) +
                               ": the translation is not finite");
        }
        const Eigen::Vector3d t = writer.ToFile(pose.translation_mm[j]);
        for (int a = 0; a < 3; ++a) {
          if (!first_value) out += ' ';
          first_value = false;
          writer.AppendLength(out, t[a]);
        }
      }
      const Eigen::Matrix3d r = writer.ToFile(Eigen::Matrix3d(q.normalized().toRotationMatrix()));
      const EulerAngles angles = f == 0 ? DecomposeRotation(r, joint.order)
                                        : DecomposeRotation(r, joint.order, previous[j]);
      previous[j] = angles;
      for (double angle : {angles.first_rad, angles.second_rad, angles.third_rad}) {
        if (!first_value) out += ' ';
        first_value = false;
        AppendNumber(out, kDegPerRad * angle, 9);
      }
    }
    out += '\n';
    if (Status s = file->WriteWhenFull(&out); !s.ok()) return s;
  }
  return file->FinishAndCommit(out);
}

StatusOr<BvhFile> ReadBvh(const std::string& path, const BvhOptions& options) {
  if (Status s = options.Check(); !s.ok()) return s;
  std::ifstream in(path, std::ios::binary);
  if (!in) return Status::Error(path + ": cannot open for reading");
  std::stringstream buffer;
  buffer << in.rdbuf();
  if (in.bad()) return Status::Error(path + ": read error");
  const std::string text = buffer.str();
  BvhParser parser(path, text, options, *MmPerUnit(options.units));
  return parser.Parse();
}

}  // namespace mocap
