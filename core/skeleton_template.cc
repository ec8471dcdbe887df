// SPDX-License-Identifier: Apache-2.0
// Skeleton template parsing (TOML + a recursive-descent expression parser), evaluation and the
// subject calibration from the static trial.
#include "core/skeleton_template.h"

#include <cctype>
#include <charconv>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>
#include <utility>

#include <Eigen/Geometry>

#include "core/atomic_file.h"
#include "core/data_path.h"
#include "core/number_text.h"
#include "core/toml_fields.h"

namespace mocap {
namespace {

using Node = SkeletonTemplate::Node;

constexpr const char* kAxisNames = "xyz";

// A direction shorter than this (mm) cannot define an axis; a secondary direction whose part
// orthogonal to the primary is shorter than kMinOrthogonalFraction of its length is parallel.
constexpr double kMinDirectionMm = 1e-6;
constexpr double kMinOrthogonalFraction = 1e-3;

int AxisOf(std::string_view name) {
  if (name.size() != 1) return -1;
  const char* at = std::char_traits<char>::find(kAxisNames, 3, name[0]);
  return at == nullptr ? -1 : static_cast<int>(at - kAxisNames);
}

// Recursive descent over the expression grammar of SkeletonSegment::joint:
//   expr  := NAME | NAME '(' args ')'
//   args  := arg (',' arg)*      arg := expr [':' NUMBER] | NUMBER | NAME['.'AXIS]
class ExpressionParser {
 public:
  ExpressionParser(std::string_view text, int segment, const std::string& where,
                   const std::vector<SkeletonSegment>& segments, const MarkerSet* marker_set,
                   std::vector<Node>* nodes, std::vector<std::string>* marker_names)
      : text_(text),
        segment_(segment),
        where_(where),
        segments_(segments),
        marker_set_(marker_set),
        nodes_(*nodes),
        marker_names_(*marker_names) {}

  // The root node index, or an error.
  StatusOr<int> Parse() {
    StatusOr<int> root = ParseExpr();
    if (!root.ok()) return root;
    SkipSpace();
    if (pos_ != text_.size()) return Error("unexpected '" + std::string(text_.substr(pos_)) + "'");
    return root;
  }

 private:
  Status Error(const std::string& what) const {
    return Status::Error(where_ + what + " in \"" + std::string(text_) + "\"");
  }
  void SkipSpace() {
    while (pos_ < text_.size() && std::isspace(static_cast<unsigned char>(text_[pos_]))) ++pos_;
  }
  bool Accept(char c) {
    SkipSpace();
    if (pos_ < text_.size() && text_[pos_] == c) {
      ++pos_;
      return true;
    }
    return false;
  }
  std::string_view Name() {
    SkipSpace();
    const size_t start = pos_;
    while (pos_ < text_.size() && (std::isalnum(static_cast<unsigned char>(text_[pos_])) ||
                                   text_[pos_] == '_' || text_[pos_] == '.')) {
      ++pos_;
    }
    return text_.substr(start, pos_ - start);
  }
  StatusOr<double> Number() {
    SkipSpace();
    double value = 0;
    const char* begin = text_.data() + pos_;
    if (pos_ < text_.size() && text_[pos_] == '+') ++begin;
    const auto result = std::from_chars(begin, text_.data() + text_.size(), value);
    if (result.ec != std::errc() || !std::isfinite(value)) {
      return Error("expected a number at '" + std::string(text_.substr(pos_)) + "'");
    }
    pos_ = static_cast<size_t>(result.ptr - text_.data());
    return value;
  }
  int FindSegment(std::string_view name) const {
    for (size_t i = 0; i < segments_.size(); ++i) {
      if (segments_[i].name == name) return static_cast<int>(i);
    }
    return -1;
  }
  StatusOr<int> Segment(std::string_view name) {
    const int index = FindSegment(name);
    if (index < 0) return Error("unknown segment '" + std::string(name) + "'");
    return index;
  }
  int Add(Node node) {
    nodes_.push_back(std::move(node));
    return static_cast<int>(nodes_.size()) - 1;
  }
  StatusOr<int> Marker(std::string_view name) {
    if (marker_set_ != nullptr && marker_set_->IndexOf(name) < 0) {
      return Error("unknown marker '" + std::string(name) + "' (not in marker set " +
                   marker_set_->name + ")");
    }
    int index = -1;
    for (size_t i = 0; i < marker_names_.size(); ++i) {
      if (marker_names_[i] == name) index = static_cast<int>(i);
    }
    if (index < 0) {
      marker_names_.emplace_back(name);
      index = static_cast<int>(marker_names_.size()) - 1;
    }
    Node node;
    node.kind = Node::kMarker;
    node.index = index;
    return Add(std::move(node));
  }
  // `x`, `y`, `z` (this segment) or SEG.x: sets *segment and *axis.
  Status AxisRef(std::string_view token, int* segment, int* axis) {
    const size_t dot = token.find('.');
    if (dot == std::string_view::npos) {
      *segment = segment_;
      *axis = AxisOf(token);
    } else {
      StatusOr<int> s = Segment(token.substr(0, dot));
      if (!s.ok()) return s.status();
      *segment = *s;
      *axis = AxisOf(token.substr(dot + 1));
    }
    if (*axis < 0) return Error("'" + std::string(token) + "' is not an axis (x, y, z or SEG.x)");
    return Status::Ok();
  }

  StatusOr<int> ParseExpr() {
    if (++depth_ > 64) return Error("expression nested too deeply");
    const std::string_view name = Name();
    if (name.empty()) {
      return Error(pos_ < text_.size() ? "expected a marker or function at '" +
                                             std::string(text_.substr(pos_)) + "'"
                                       : "expected a marker or function at the end");
    }
    if (!Accept('(')) {
      --depth_;
      return Marker(name);
    }
    StatusOr<int> result = ParseCall(name);
    if (!result.ok()) return result;
    if (!Accept(')')) return Error("expected ')' after the arguments of " + std::string(name));
    --depth_;
    return result;
  }

  StatusOr<int> ParseCall(std::string_view function) {
    Node node;
    if (function == "joint" || function == "origin") {
      StatusOr<int> s = Segment(Name());
      if (!s.ok()) return s;
      node.kind = function == "joint" ? Node::kJoint : Node::kOrigin;
      node.index = *s;
      return Add(std::move(node));
    }
    if (function == "mid" || function == "mean" || function == "wmean") {
      node.kind = function == "mid" ? Node::kMid : function == "mean" ? Node::kMean : Node::kWmean;
      double weight_sum = 0;
      do {
        StatusOr<int> arg = ParseExpr();
        if (!arg.ok()) return arg;
        node.args.push_back(*arg);
        if (node.kind == Node::kWmean) {
          if (!Accept(':')) return Error("wmean needs a weight after each point (A:0.5)");
          StatusOr<double> weight = Number();
          if (!weight.ok()) return weight.status();
          if (*weight < 0) return Error("wmean weights must not be negative");
          node.weights.push_back(*weight);
          weight_sum += *weight;
        }
      } while (Accept(','));
      if (node.kind == Node::kMid && node.args.size() != 2) {
        return Error("mid takes 2 points, got " + std::to_string(node.args.size()));
      }
      if (node.kind == Node::kWmean) {
        if (!(weight_sum > 0)) return Error("wmean weights must sum to more than 0");
        for (double& w : node.weights) w /= weight_sum;
      }
      return Add(std::move(node));
    }
    if (function == "offset") {
      StatusOr<int> point = ParseExpr();
      if (!point.ok()) return point;
      node.args.push_back(*point);
      if (!Accept(',')) return Error("offset takes (P, AXIS, MM) or (P, SEG, DX, DY, DZ)");
      const std::string_view token = Name();
      if (!Accept(',')) return Error("offset takes (P, AXIS, MM) or (P, SEG, DX, DY, DZ)");
      StatusOr<double> first = Number();
      if (!first.ok()) return first.status();
      if (!Accept(',')) {
        node.kind = Node::kOffsetAxis;
        node.mm = *first;
        if (Status s = AxisRef(token, &node.index, &node.axis); !s.ok()) return s;
        return Add(std::move(node));
      }
      node.kind = Node::kOffsetVector;
      StatusOr<int> s = Segment(token);
      if (!s.ok()) return s;
      node.index = *s;
      StatusOr<double> second = Number();
      if (!second.ok()) return second.status();
      if (!Accept(',')) return Error("offset(P, SEG, DX, DY, DZ) needs three offsets");
      StatusOr<double> third = Number();
      if (!third.ok()) return third.status();
      node.vector_mm = Eigen::Vector3d(*first, *second, *third);
      return Add(std::move(node));
    }
    return Error("unknown function '" + std::string(function) +
                 "' (known: mid, mean, wmean, offset, joint, origin)");
  }

  std::string_view text_;
  size_t pos_ = 0;
  int depth_ = 0;
  int segment_;
  const std::string& where_;
  const std::vector<SkeletonSegment>& segments_;
  const MarkerSet* marker_set_;
  std::vector<Node>& nodes_;
  std::vector<std::string>& marker_names_;
};

Status ReadStringArray(const toml::table& table, const char* key, bool required,
                       const std::string& where, std::vector<std::string>* out) {
  const toml::node* node = table.get(key);
  if (node == nullptr) {
    return required ? Status::Error(where + "missing '" + key + "'") : Status::Ok();
  }
  const toml::array* array = node->as_array();
  if (array == nullptr) {
    return Status::Error(where + "'" + key + "' must be an array of strings, not " +
                         toml_fields::TypeName(*node));
  }
  out->clear();
  for (const toml::node& item : *array) {
    const std::optional<std::string> text = item.value<std::string>();
    if (!text) return Status::Error(where + "'" + key + "' must hold strings only");
    out->push_back(*text);
  }
  return Status::Ok();
}

Status ReadFrame(const toml::table& segment_table, const std::string& where,
                 SkeletonFrameSpec* frame) {
  const toml::node* node = segment_table.get("frame");
  if (node == nullptr) return Status::Error(where + "missing 'frame'");
  if (const std::optional<std::string> text = node->value<std::string>()) {
    if (*text != "parent") {
      return Status::Error(where + "'frame' must be \"parent\" or a table, got \"" + *text + "\"");
    }
    frame->from_parent = true;
    return Status::Ok();
  }
  const toml::table* table = node->as_table();
  if (table == nullptr) {
    return Status::Error(where + "'frame' must be \"parent\" or a table, not " +
                         toml_fields::TypeName(*node));
  }
  const std::string frame_where = where + "frame: ";
  if (Status s = toml_fields::ReadString(*table, "origin", false, frame_where, &frame->origin);
      !s.ok()) {
    return s;
  }
  std::string primary;
  if (Status s = toml_fields::ReadString(*table, "primary", true, frame_where, &primary); !s.ok()) {
    return s;
  }
  frame->primary_axis = AxisOf(primary);
  if (frame->primary_axis < 0) {
    return Status::Error(frame_where + "'primary' must be \"x\", \"y\" or \"z\", got \"" + primary +
                         "\"");
  }
  int secondary = -1;
  for (int axis = 0; axis < 3; ++axis) {
    const char key[2] = {kAxisNames[axis], '\0'};
    std::vector<std::string> points;
    if (Status s = ReadStringArray(*table, key, axis == frame->primary_axis, frame_where, &points);
        !s.ok()) {
      return s;
    }
    if (table->get(key) == nullptr) continue;
    if (points.size() != 2) {
      return Status::Error(frame_where + "'" + key + "' must be [FROM, TO], got " +
                           std::to_string(points.size()) + " points");
    }
    if (axis == frame->primary_axis) {
      frame->primary_points = {points[0], points[1]};
    } else if (secondary >= 0) {
      return Status::Error(frame_where + "give the primary axis and exactly one other, not both '" +
                           std::string(1, kAxisNames[secondary]) + "' and '" + key + "'");
    } else {
      secondary = axis;
      frame->secondary_points = {points[0], points[1]};
    }
  }
  if (secondary < 0) {
    return Status::Error(frame_where + "missing the secondary axis (one of x, y, z besides '" +
                         primary + "')");
  }
  frame->secondary_axis = secondary;
  return Status::Ok();
}

std::string SegmentWhere(const std::string& source, size_t index, const std::string& name) {
  return source + ": segment " + std::to_string(index) + " (" + name + "): ";
}

}  // namespace

int SkeletonTemplate::SegmentIndex(std::string_view name) const {
  for (size_t i = 0; i < segments_.size(); ++i) {
    if (segments_[i].name == name) return static_cast<int>(i);
  }
  return -1;
}

int SkeletonTemplate::MarkerIndex(std::string_view name) const {
  for (size_t i = 0; i < marker_names_.size(); ++i) {
    if (marker_names_[i] == name) return static_cast<int>(i);
  }
  return -1;
}

StatusOr<SkeletonTemplate> ParseSkeletonTemplate(std::string_view toml_text,
                                                 const std::string& source,
                                                 const MarkerSet* marker_set) {
  toml::table root;
  try {
    root = toml::parse(toml_text, source);
  } catch (const toml::parse_error& error) {
    std::ostringstream message;
    message << source << ":" << error.source().begin.line << ": " << error.description();
    return Status::Error(message.str());
  }
  const std::string where = source + ": ";
  SkeletonTemplate out;
  if (Status s = toml_fields::ReadString(root, "name", true, where, &out.name_); !s.ok()) return s;
  if (Status s = toml_fields::ReadString(root, "description", false, where, &out.description_);
      !s.ok()) {
    return s;
  }
  if (Status s = toml_fields::ReadString(root, "marker_set", true, where, &out.marker_set_);
      !s.ok()) {
    return s;
  }
  StatusOr<const toml::array*> segment_tables =
      toml_fields::TableArray(root, "segment", true, where);
  if (!segment_tables.ok()) return segment_tables.status();

  // Pass 1: names, parents, drive, frames, marker lists (expressions may name later segments).
  std::vector<const toml::table*> tables;
  for (size_t i = 0; i < (*segment_tables)->size(); ++i) {
    const toml::table& table = *(*segment_tables)->get(i)->as_table();
    tables.push_back(&table);
    SkeletonSegment segment;
    const std::string index_where = where + "segment " + std::to_string(i) + ": ";
    if (Status s = toml_fields::ReadString(table, "name", true, index_where, &segment.name);
        !s.ok()) {
      return s;
    }
    if (segment.name.empty()) return Status::Error(index_where + "'name' must not be empty");
    const std::string seg_where = SegmentWhere(source, i, segment.name);
    if (out.SegmentIndex(segment.name) >= 0) {
      return Status::Error(seg_where + "'name' is used by an earlier segment");
    }
    if (Status s = toml_fields::ReadString(table, "parent", true, seg_where, &segment.parent);
        !s.ok()) {
      return s;
    }
    if (segment.parent.empty()) {
      if (i != 0) {
        return Status::Error(seg_where +
                             "'parent' is empty but only the first segment may be "
                             "the root");
      }
    } else {
      segment.parent_index = out.SegmentIndex(segment.parent);
      if (segment.parent_index < 0) {
        return Status::Error(seg_where + "'parent': unknown segment '" + segment.parent +
                             "' (parents must come before their children)");
      }
    }
    if (i == 0 && !segment.parent.empty()) {
      return Status::Error(seg_where + "the first segment is the root: its 'parent' must be \"\"");
    }
    if (Status s = toml_fields::ReadString(table, "joint", true, seg_where, &segment.joint);
        !s.ok()) {
      return s;
    }
    std::string drive = "fk";
    if (Status s = toml_fields::ReadString(table, "drive", false, seg_where, &drive); !s.ok()) {
      return s;
    }
    if (drive == "fk") {
      segment.drive = SegmentDrive::kFk;
    } else if (drive == "ik") {
      segment.drive = SegmentDrive::kIk;
    } else {
      return Status::Error(seg_where + "'drive' must be \"fk\" or \"ik\", got \"" + drive + "\"");
    }
    if (Status s = ReadFrame(table, seg_where, &segment.frame); !s.ok()) return s;
    if (segment.frame.from_parent && i == 0) {
      return Status::Error(seg_where + "'frame': the root has no parent frame to copy");
    }
    if (Status s = ReadStringArray(table, "markers", false, seg_where, &segment.markers); !s.ok()) {
      return s;
    }
    out.segments_.push_back(std::move(segment));
  }

  // Pass 2: compile the expressions now that every segment name is known.
  std::set<std::string> assigned;  // Markers listed by a segment so far.
  for (size_t i = 0; i < out.segments_.size(); ++i) {
    SkeletonSegment& segment = out.segments_[i];
    const std::string seg_where = SegmentWhere(source, i, segment.name);
    const int self = static_cast<int>(i);
    auto compile = [&](const std::string& text, const std::string& field) -> StatusOr<int> {
      const std::string field_where = seg_where + "'" + field + "': ";
      return ExpressionParser(text, self, field_where, out.segments_, marker_set, &out.nodes_,
                              &out.marker_names_)
          .Parse();
    };
    SkeletonTemplate::SegmentExprs exprs;
    StatusOr<int> joint = compile(segment.joint, "joint");
    if (!joint.ok()) return joint.status();
    exprs.joint = *joint;
    if (!segment.frame.from_parent) {
      if (!segment.frame.origin.empty()) {
        StatusOr<int> origin = compile(segment.frame.origin, "frame.origin");
        if (!origin.ok()) return origin.status();
        exprs.origin = *origin;
      }
      const std::string primary(1, kAxisNames[segment.frame.primary_axis]);
      const std::string secondary(1, kAxisNames[segment.frame.secondary_axis]);
      for (int k = 0; k < 4; ++k) {
        const std::string& text = k < 2
                                      ? segment.frame.primary_points[static_cast<size_t>(k)]
                                      : segment.frame.secondary_points[static_cast<size_t>(k - 2)];
        StatusOr<int> point = compile(text, "frame." + (k < 2 ? primary : secondary));
        if (!point.ok()) return point.status();
        exprs.axis_points[static_cast<size_t>(k)] = *point;
      }
    }
    for (const std::string& marker : segment.markers) {
      if (marker_set != nullptr && marker_set->IndexOf(marker) < 0) {
        return Status::Error(seg_where + "'markers': unknown marker '" + marker +
                             "' (not in marker set " + marker_set->name + ")");
      }
      if (!assigned.insert(marker).second) {
        return Status::Error(seg_where + "'markers': '" + marker +
                             "' is already listed by another segment");
      }
      if (out.MarkerIndex(marker) < 0) out.marker_names_.push_back(marker);
    }
    out.exprs_.push_back(exprs);
  }

  // IK chains.
  StatusOr<const toml::array*> chain_tables =
      toml_fields::TableArray(root, "ik_chain", false, where);
  if (!chain_tables.ok()) return chain_tables.status();
  if (*chain_tables != nullptr) {
    for (size_t i = 0; i < (*chain_tables)->size(); ++i) {
      const toml::table& table = *(*chain_tables)->get(i)->as_table();
      IkChain chain;
      const std::string index_where = where + "ik_chain " + std::to_string(i) + ": ";
      if (Status s = toml_fields::ReadString(table, "name", true, index_where, &chain.name);
          !s.ok()) {
        return s;
      }
      const std::string chain_where =
          where + "ik_chain " + std::to_string(i) + " (" + chain.name + "): ";
      if (Status s = toml_fields::ReadString(table, "root", true, chain_where, &chain.root);
          !s.ok()) {
        return s;
      }
      if (Status s = toml_fields::ReadString(table, "end", true, chain_where, &chain.end);
          !s.ok()) {
        return s;
      }
      chain.root_index = out.SegmentIndex(chain.root);
      chain.end_index = out.SegmentIndex(chain.end);
      if (chain.root_index < 0) {
        return Status::Error(chain_where + "'root': unknown segment '" + chain.root + "'");
      }
      if (chain.end_index < 0) {
        return Status::Error(chain_where + "'end': unknown segment '" + chain.end + "'");
      }
      std::string target = "capsule";
      if (Status s = toml_fields::ReadString(table, "target", false, chain_where, &target);
          !s.ok()) {
        return s;
      }
      if (target == "capsule") {
        chain.target = IkTarget::kCapsule;
      } else if (target == "fixed") {
        chain.target = IkTarget::kFixed;
      } else {
        return Status::Error(chain_where + "'target' must be \"capsule\" or \"fixed\", got \"" +
                             target + "\"");
      }
      // Walk from the root's parent up to the end segment.
      int at = out.segments_[static_cast<size_t>(chain.root_index)].parent_index;
      while (at >= 0) {
        chain.segments.insert(chain.segments.begin(), at);
        if (at == chain.end_index) break;
        at = out.segments_[static_cast<size_t>(at)].parent_index;
      }
      if (at != chain.end_index) {
        return Status::Error(chain_where + "'end' (" + chain.end +
                             ") is not an ancestor of 'root' (" + chain.root + ")");
      }
      if (chain.end_index == 0) {
        return Status::Error(chain_where + "'end' must not be the root segment");
      }
      for (int s : chain.segments) {
        if (out.segments_[static_cast<size_t>(s)].drive != SegmentDrive::kIk) {
          return Status::Error(chain_where + "segment '" +
                               out.segments_[static_cast<size_t>(s)].name +
                               "' is in the chain but its 'drive' is not \"ik\"");
        }
      }
      if (Status s = toml_fields::ReadString(table, "pole", false, chain_where, &chain.pole);
          !s.ok()) {
        return s;
      }
      int pole = -1;
      if (!chain.pole.empty()) {
        StatusOr<int> node =
            ExpressionParser(chain.pole, chain.end_index, chain_where + "'pole': ", out.segments_,
                             marker_set, &out.nodes_, &out.marker_names_)
                .Parse();
        if (!node.ok()) return node.status();
        pole = *node;
      }
      out.pole_exprs_.push_back(pole);
      out.ik_chains_.push_back(std::move(chain));
    }
  }

  // Every IK segment belongs to a chain.
  for (size_t i = 0; i < out.segments_.size(); ++i) {
    if (out.segments_[i].drive != SegmentDrive::kIk) continue;
    bool in_chain = false;
    for (const IkChain& chain : out.ik_chains_) {
      for (int s : chain.segments) in_chain = in_chain || s == static_cast<int>(i);
    }
    if (!in_chain) {
      return Status::Error(SegmentWhere(source, i, out.segments_[i].name) +
                           "'drive' is \"ik\" but no [[ik_chain]] contains the segment");
    }
  }

  // Cycles: evaluate once on distinct synthetic positions; only a cycle can fail there (a
  // degenerate frame on such points means the template's axis points coincide by definition).
  {
    SkeletonEvaluator evaluator(out);
    std::vector<Eigen::Vector3d> points(out.marker_names_.size());
    for (size_t m = 0; m < points.size(); ++m) {
      const double t = static_cast<double>(m) + 1.0;
      points[m] = Eigen::Vector3d(100.0 * std::sin(1.3 * t), 100.0 * std::cos(2.1 * t),
                                  37.0 * t + 50.0 * std::sin(0.7 * t));
    }
    evaluator.EvaluatePoints(points, std::vector<uint8_t>(points.size(), 1));
    for (int s = 0; s < out.num_segments(); ++s) {
      const std::string seg_where =
          SegmentWhere(source, static_cast<size_t>(s), out.segments_[static_cast<size_t>(s)].name);
      if (StatusOr<Eigen::Vector3d> joint = evaluator.Joint(s); !joint.ok()) {
        return Status::Error(seg_where + "'joint': " + joint.message());
      }
      if (StatusOr<Rigid3d> pose = evaluator.WorldFromSegment(s); !pose.ok()) {
        return Status::Error(seg_where + "'frame': " + pose.message());
      }
    }
  }
  return out;
}

StatusOr<SkeletonTemplate> LoadSkeletonTemplate(const std::string& path) {
  std::string text;
  {
    std::ifstream in(path, std::ios::binary);
    if (!in) return Status::Error(path + ": cannot read the skeleton template");
    std::ostringstream buffer;
    buffer << in.rdbuf();
    text = buffer.str();
  }
  // The marker set named inside, to check the names against.
  std::string set_name;
  try {
    const toml::table root = toml::parse(text, path);
    if (const auto name = root["marker_set"].value<std::string>()) set_name = *name;
  } catch (const toml::parse_error&) {
    return ParseSkeletonTemplate(text, path, nullptr);  // Reports the syntax error.
  }
  if (set_name.empty()) return ParseSkeletonTemplate(text, path, nullptr);
  StatusOr<MarkerSet> set = Status::Error("");
  if (set_name.size() > 5 && set_name.compare(set_name.size() - 5, 5, ".toml") == 0) {
    std::filesystem::path set_path(set_name);
    if (set_path.is_relative()) set_path = std::filesystem::path(path).parent_path() / set_path;
    set = LoadMarkerSet(set_path.string());
  } else {
    set = LoadBuiltinMarkerSet(set_name);
  }
  if (!set.ok()) return Status::Error(path + ": 'marker_set': " + set.message());
  return ParseSkeletonTemplate(text, path, &*set);
}

StatusOr<SkeletonTemplate> LoadBuiltinSkeletonTemplate(std::string_view name_or_path) {
  const std::string name(name_or_path);
  if (name.size() > 5 && name.compare(name.size() - 5, 5, ".toml") == 0) {
    return LoadSkeletonTemplate(name);
  }
  if (name.empty() || name.find('/') != std::string::npos || name.find("..") != std::string::npos) {
    return Status::Error("skeleton '" + name +
                         "' is not a plain name (ballet72, superandre30) or a .toml path");
  }
  const std::string path = FindDataFile("skeletons/" + name + ".toml");
  if (path.empty()) {
    return Status::Error("unknown skeleton '" + name +
                         "' (built in: ballet72, superandre30; or give a .toml path)");
  }
  return LoadSkeletonTemplate(path);
}

// ---------------------------------------------------------------------------------------------
// Evaluation.

SkeletonEvaluator::SkeletonEvaluator(const SkeletonTemplate& skeleton) : skeleton_(skeleton) {
  const size_t n = skeleton.segments_.size();
  const size_t m = skeleton.marker_names_.size();
  take_point_of_marker_.assign(m, -1);
  marker_mm_.assign(m, Eigen::Vector3d::Zero());
  marker_valid_.assign(m, 0);
  joint_mm_.assign(n, Eigen::Vector3d::Zero());
  origin_mm_.assign(n, Eigen::Vector3d::Zero());
  rotation_.assign(n, Eigen::Matrix3d::Identity());
  joint_state_.assign(n, kTodo);
  origin_state_.assign(n, kTodo);
  rotation_state_.assign(n, kTodo);
  joint_why_.assign(n, Failure{});
  origin_why_.assign(n, Failure{});
  rotation_why_.assign(n, Failure{});
}

int SkeletonEvaluator::BindLabels(const std::vector<std::string>& labels) {
  int found = 0;
  for (size_t m = 0; m < skeleton_.marker_names_.size(); ++m) {
    take_point_of_marker_[m] = -1;
    for (size_t p = 0; p < labels.size(); ++p) {
      if (labels[p] == skeleton_.marker_names_[m]) {
        take_point_of_marker_[m] = static_cast<int>(p);
        ++found;
        break;
      }
    }
  }
  return found;
}

void SkeletonEvaluator::Evaluate(const MarkerTake& take, int64_t frame) {
  const bool in_range = frame >= 0 && frame < take.num_frames;
  for (size_t m = 0; m < take_point_of_marker_.size(); ++m) {
    const int p = take_point_of_marker_[m];
    marker_valid_[m] = 0;
    if (!in_range || p < 0 || p >= take.num_points()) continue;
    const MarkerTake::Sample& sample = take.at(frame, p);
    if (!sample.valid()) continue;
    marker_mm_[m] = sample.position_mm.cast<double>();
    marker_valid_[m] = 1;
  }
  EvaluateAll();
}

void SkeletonEvaluator::EvaluatePoints(const std::vector<Eigen::Vector3d>& marker_positions_mm,
                                       const std::vector<uint8_t>& valid) {
  for (size_t m = 0; m < marker_mm_.size(); ++m) {
    const bool ok = m < marker_positions_mm.size() && m < valid.size() && valid[m] != 0 &&
                    marker_positions_mm[m].allFinite();
    marker_valid_[m] = ok ? 1 : 0;
    if (ok) marker_mm_[m] = marker_positions_mm[m];
  }
  EvaluateAll();
}

void SkeletonEvaluator::EvaluateAll() {
  std::fill(joint_state_.begin(), joint_state_.end(), kTodo);
  std::fill(origin_state_.begin(), origin_state_.end(), kTodo);
  std::fill(rotation_state_.begin(), rotation_state_.end(), kTodo);
  for (int s = 0; s < skeleton_.num_segments(); ++s) {
    Failure why;
    ResolveJoint(s, &why);
    ResolveRotation(s, &why);
    ResolveOrigin(s, &why);
  }
}

bool SkeletonEvaluator::ResolveJoint(int segment, Failure* why) {
  const size_t s = static_cast<size_t>(segment);
  if (joint_state_[s] == kOk) return true;
  if (joint_state_[s] == kFailed) {
    *why = joint_why_[s];
    return false;
  }
  if (joint_state_[s] == kBusy) {
    *why = {3, segment};
    return false;
  }
  joint_state_[s] = kBusy;
  Failure failure;
  const bool ok = EvalNode(skeleton_.exprs_[s].joint, segment, &joint_mm_[s], &failure);
  joint_state_[s] = ok ? kOk : kFailed;
  joint_why_[s] = failure;
  if (!ok) *why = failure;
  return ok;
}

bool SkeletonEvaluator::ResolveOrigin(int segment, Failure* why) {
  const size_t s = static_cast<size_t>(segment);
  if (origin_state_[s] == kOk) return true;
  if (origin_state_[s] == kFailed) {
    *why = origin_why_[s];
    return false;
  }
  if (origin_state_[s] == kBusy) {
    *why = {3, segment};
    return false;
  }
  origin_state_[s] = kBusy;
  Failure failure;
  bool ok;
  const int expr = skeleton_.exprs_[s].origin;
  if (expr < 0) {
    ok = ResolveJoint(segment, &failure);
    if (ok) origin_mm_[s] = joint_mm_[s];
  } else {
    ok = EvalNode(expr, segment, &origin_mm_[s], &failure);
  }
  origin_state_[s] = ok ? kOk : kFailed;
  origin_why_[s] = failure;
  if (!ok) *why = failure;
  return ok;
}

bool SkeletonEvaluator::ResolveRotation(int segment, Failure* why) {
  const size_t s = static_cast<size_t>(segment);
  if (rotation_state_[s] == kOk) return true;
  if (rotation_state_[s] == kFailed) {
    *why = rotation_why_[s];
    return false;
  }
  if (rotation_state_[s] == kBusy) {
    *why = {3, segment};
    return false;
  }
  rotation_state_[s] = kBusy;
  Failure failure;
  bool ok = true;
  const SkeletonSegment& spec = skeleton_.segments_[s];
  if (spec.frame.from_parent) {
    if (spec.parent_index < 0) {
      failure = {4, segment};
      ok = false;
    } else if ((ok = ResolveRotation(spec.parent_index, &failure))) {
      rotation_[s] = rotation_[static_cast<size_t>(spec.parent_index)];
    }
  } else {
    std::array<Eigen::Vector3d, 4> p;
    for (size_t k = 0; k < 4 && ok; ++k) {
      ok = EvalNode(skeleton_.exprs_[s].axis_points[k], segment, &p[k], &failure);
    }
    if (ok) {
      const Eigen::Vector3d primary = p[1] - p[0];
      const Eigen::Vector3d secondary = p[3] - p[2];
      const double primary_norm = primary.norm();
      const double secondary_norm = secondary.norm();
      if (!(primary_norm > kMinDirectionMm) || !(secondary_norm > kMinDirectionMm)) {
        failure = {2, segment};
        ok = false;
      } else {
        const Eigen::Vector3d u = primary / primary_norm;
        const Eigen::Vector3d w = secondary - secondary.dot(u) * u;
        if (!(w.norm() > kMinOrthogonalFraction * secondary_norm)) {
          failure = {2, segment};
          ok = false;
        } else {
          const int i = spec.frame.primary_axis;
          const int j = spec.frame.secondary_axis;
          const int k = 3 - i - j;
          Eigen::Matrix3d r;
          r.col(i) = u;
          r.col(j) = w.normalized();
          // (i, j, k) cyclic: e_k = e_i x e_j; otherwise e_k = e_j x e_i.
          r.col(k) = ((j - i + 3) % 3 == 1) ? r.col(i).cross(r.col(j)) : r.col(j).cross(r.col(i));
          rotation_[s] = r;
        }
      }
    }
  }
  rotation_state_[s] = ok ? kOk : kFailed;
  rotation_why_[s] = failure;
  if (!ok) *why = failure;
  return ok;
}

bool SkeletonEvaluator::EvalNode(int node_index, int segment, Eigen::Vector3d* out, Failure* why) {
  const Node& node = skeleton_.nodes_[static_cast<size_t>(node_index)];
  switch (node.kind) {
    case Node::kMarker:
      if (!marker_valid_[static_cast<size_t>(node.index)]) {
        *why = {1, node.index};
        return false;
      }
      *out = marker_mm_[static_cast<size_t>(node.index)];
      return true;
    case Node::kJoint:
      if (!ResolveJoint(node.index, why)) return false;
      *out = joint_mm_[static_cast<size_t>(node.index)];
      return true;
    case Node::kOrigin:
      if (!ResolveOrigin(node.index, why)) return false;
      *out = origin_mm_[static_cast<size_t>(node.index)];
      return true;
    case Node::kMid:
    case Node::kMean:
    case Node::kWmean: {
      Eigen::Vector3d sum = Eigen::Vector3d::Zero();
      for (size_t a = 0; a < node.args.size(); ++a) {
        Eigen::Vector3d p;
        if (!EvalNode(node.args[a], segment, &p, why)) return false;
        sum += node.kind == Node::kWmean ? node.weights[a] * p : p;
      }
      *out = node.kind == Node::kWmean ? sum : sum / static_cast<double>(node.args.size());
      return true;
    }
    case Node::kOffsetAxis:
    case Node::kOffsetVector: {
      Eigen::Vector3d p;
      if (!EvalNode(node.args[0], segment, &p, why)) return false;
      if (!ResolveRotation(node.index, why)) return false;
      const Eigen::Matrix3d& r = rotation_[static_cast<size_t>(node.index)];
      *out = node.kind == Node::kOffsetAxis ? Eigen::Vector3d(p + node.mm * r.col(node.axis))
                                            : Eigen::Vector3d(p + r * node.vector_mm);
      return true;
    }
  }
  return false;
}

Status SkeletonEvaluator::FailureStatus(int segment, const char* what, const Failure& why) const {
  const std::string prefix = "segment '" + skeleton_.segments_[static_cast<size_t>(segment)].name +
                             "': " + what + " unknown: ";
  switch (why.kind) {
    case 1:
      return Status::Error(prefix + "marker '" +
                           skeleton_.marker_names_[static_cast<size_t>(why.index)] +
                           "' is missing");
    case 2:
      return Status::Error(prefix + "the frame of segment '" +
                           skeleton_.segments_[static_cast<size_t>(why.index)].name +
                           "' is degenerate (its axis points coincide or its axes are parallel)");
    case 3:
      return Status::Error(prefix + "the definition is a cycle through segment '" +
                           skeleton_.segments_[static_cast<size_t>(why.index)].name + "'");
    case 4:
      return Status::Error(prefix + "the root has no parent frame");
    default:
      return Status::Error(prefix + "not evaluated");
  }
}

StatusOr<Eigen::Vector3d> SkeletonEvaluator::Joint(int segment) const {
  if (segment < 0 || segment >= skeleton_.num_segments()) {
    return Status::Error("segment index " + std::to_string(segment) + " out of range");
  }
  const size_t s = static_cast<size_t>(segment);
  if (joint_state_[s] != kOk) return FailureStatus(segment, "joint", joint_why_[s]);
  return joint_mm_[s];
}

StatusOr<Eigen::Vector3d> SkeletonEvaluator::Origin(int segment) const {
  if (segment < 0 || segment >= skeleton_.num_segments()) {
    return Status::Error("segment index " + std::to_string(segment) + " out of range");
  }
  const size_t s = static_cast<size_t>(segment);
  if (origin_state_[s] != kOk) return FailureStatus(segment, "frame origin", origin_why_[s]);
  return origin_mm_[s];
}

StatusOr<Eigen::Matrix3d> SkeletonEvaluator::Rotation(int segment) const {
  if (segment < 0 || segment >= skeleton_.num_segments()) {
    return Status::Error("segment index " + std::to_string(segment) + " out of range");
  }
  const size_t s = static_cast<size_t>(segment);
  if (rotation_state_[s] != kOk) return FailureStatus(segment, "frame", rotation_why_[s]);
  return rotation_[s];
}

StatusOr<Rigid3d> SkeletonEvaluator::WorldFromSegment(int segment) const {
  StatusOr<Eigen::Matrix3d> rotation = Rotation(segment);
  if (!rotation.ok()) return rotation.status();
  StatusOr<Eigen::Vector3d> origin = Origin(segment);
  if (!origin.ok()) return origin.status();
  return Rigid3d(Eigen::Quaterniond(*rotation), *origin);
}

StatusOr<Eigen::Vector3d> SkeletonEvaluator::PoleOf(int chain) {
  if (chain < 0 || chain >= static_cast<int>(skeleton_.ik_chains_.size())) {
    return Status::Error("IK chain index " + std::to_string(chain) + " out of range");
  }
  const int node = skeleton_.pole_exprs_[static_cast<size_t>(chain)];
  const int end = skeleton_.ik_chains_[static_cast<size_t>(chain)].end_index;
  if (node < 0) {
    return Status::Error("IK chain '" + skeleton_.ik_chains_[static_cast<size_t>(chain)].name +
                         "' has no pole");
  }
  Eigen::Vector3d p;
  Failure why;
  if (!EvalNode(node, end, &p, &why)) return FailureStatus(end, "pole", why);
  return p;
}

// ---------------------------------------------------------------------------------------------
// Subject calibration.

int SubjectCalibration::SegmentIndex(std::string_view name) const {
  for (size_t i = 0; i < segments.size(); ++i) {
    if (segments[i].name == name) return static_cast<int>(i);
  }
  return -1;
}

StatusOr<SubjectCalibration> CalibrateSubject(const SkeletonTemplate& skeleton,
                                              const MarkerTake& static_trial) {
  if (Status s = static_trial.Check(); !s.ok())
    return Status::Error("static trial: " + s.message());
  const std::vector<std::string>& names = skeleton.marker_names();
  // Mean of every marker over its valid frames (the static trial sways below 2 mm).
  std::vector<Eigen::Vector3d> mean(names.size(), Eigen::Vector3d::Zero());
  std::vector<uint8_t> valid(names.size(), 0);
  int64_t frames_with_markers = 0;
  std::vector<int> point_of(names.size(), -1);
  for (size_t m = 0; m < names.size(); ++m) {
    for (int p = 0; p < static_trial.num_points(); ++p) {
      if (static_trial.labels[static_cast<size_t>(p)] == names[m]) point_of[m] = p;
    }
  }
  for (int64_t f = 0; f < static_trial.num_frames; ++f) {
    bool any = false;
    for (size_t m = 0; m < names.size(); ++m) {
      if (point_of[m] >= 0 && static_trial.at(f, point_of[m]).valid()) any = true;
    }
    if (any) ++frames_with_markers;
  }
  if (frames_with_markers == 0) {
    return Status::Error("static trial: no frame has any marker of skeleton '" + skeleton.name() +
                         "'");
  }
  for (size_t m = 0; m < names.size(); ++m) {
    if (point_of[m] < 0) continue;
    int64_t count = 0;
    for (int64_t f = 0; f < static_trial.num_frames; ++f) {
      const MarkerTake::Sample& sample = static_trial.at(f, point_of[m]);
      if (!sample.valid()) continue;
      mean[m] += sample.position_mm.cast<double>();
      ++count;
    }
    if (count > 0) {
      mean[m] /= static_cast<double>(count);
      valid[m] = 1;
    }
  }
  SkeletonEvaluator evaluator(skeleton);
  evaluator.EvaluatePoints(mean, valid);

  SubjectCalibration out;
  out.skeleton = skeleton.name();
  out.frames_averaged = frames_with_markers;
  std::vector<Rigid3d> world_from(static_cast<size_t>(skeleton.num_segments()));
  std::vector<Eigen::Vector3d> joints(world_from.size());
  for (int s = 0; s < skeleton.num_segments(); ++s) {
    StatusOr<Rigid3d> pose = evaluator.WorldFromSegment(s);
    if (!pose.ok()) return Status::Error("static trial: " + pose.message());
    StatusOr<Eigen::Vector3d> joint = evaluator.Joint(s);
    if (!joint.ok()) return Status::Error("static trial: " + joint.message());
    world_from[static_cast<size_t>(s)] = *pose;
    joints[static_cast<size_t>(s)] = *joint;
  }
  for (int s = 0; s < skeleton.num_segments(); ++s) {
    const SkeletonSegment& spec = skeleton.segments()[static_cast<size_t>(s)];
    SubjectCalibration::Segment segment;
    segment.name = spec.name;
    segment.parent = spec.parent;
    segment.world_from_segment = world_from[static_cast<size_t>(s)];
    segment.joint_in_segment_mm =
        world_from[static_cast<size_t>(s)].Inverse() * joints[static_cast<size_t>(s)];
    if (spec.parent_index >= 0) {
      const size_t parent = static_cast<size_t>(spec.parent_index);
      segment.joint_in_parent_mm = world_from[parent].Inverse() * joints[static_cast<size_t>(s)];
      segment.bone_length_mm = (joints[static_cast<size_t>(s)] - joints[parent]).norm();
    }
    out.segments.push_back(std::move(segment));
  }
  for (const IkChain& chain : skeleton.ik_chains()) {
    const SkeletonSegment& end = skeleton.segments()[static_cast<size_t>(chain.end_index)];
    SubjectCalibration::Capsule capsule;
    capsule.chain = chain.name;
    capsule.segment = end.name;
    capsule.frame_segment = end.parent;
    capsule.position_mm = world_from[static_cast<size_t>(end.parent_index)].Inverse() *
                          joints[static_cast<size_t>(chain.end_index)];
    out.capsules.push_back(std::move(capsule));
  }
  for (int s = 0; s < skeleton.num_segments(); ++s) {
    const SkeletonSegment& spec = skeleton.segments()[static_cast<size_t>(s)];
    for (const std::string& marker : spec.markers) {
      const int m = skeleton.MarkerIndex(marker);
      if (m < 0 || !valid[static_cast<size_t>(m)]) {
        out.missing_markers.push_back(marker);
        continue;
      }
      out.markers.push_back(
          {marker, spec.name,
           world_from[static_cast<size_t>(s)].Inverse() * mean[static_cast<size_t>(m)]});
    }
  }
  return out;
}

namespace {

void AppendVector(std::string& out, const Eigen::Vector3d& v) {
  out += '[';
  for (int i = 0; i < 3; ++i) {
    if (i > 0) out += ", ";
    AppendShortestDouble(out, v[i]);
  }
  out += ']';
}

void AppendQuoted(std::string& out, const std::string& text) {
  out += '"';
  for (char c : text) {
    if (c == '"' || c == '\\') out += '\\';
    out += c;
  }
  out += '"';
}

}  // namespace

Status SaveSubjectCalibration(const std::string& path, const SubjectCalibration& calibration) {
  std::string out =
      "# SPDX-License-Identifier: Apache-2.0\n"
      "# Subject calibration from the static trial: joints in the parent frame (mm), bone\n"
      "# lengths, IK capsules in the end segment's parent frame, markers in their segment.\n";
  out += "skeleton = ";
  AppendQuoted(out, calibration.skeleton);
  out += "\nframes_averaged = " + std::to_string(calibration.frames_averaged) + "\n";
  if (!calibration.missing_markers.empty()) {
    out += "missing_markers = [";
    for (size_t i = 0; i < calibration.missing_markers.size(); ++i) {
      if (i > 0) out += ", ";
      AppendQuoted(out, calibration.missing_markers[i]);
    }
    out += "]\n";
  }
  for (const SubjectCalibration::Segment& s : calibration.segments) {
    out += "\n[[segment]]\nname = ";
    AppendQuoted(out, s.name);
    out += "\nparent = ";
    AppendQuoted(out, s.parent);
    out += "\njoint_in_parent_mm = ";
    AppendVector(out, s.joint_in_parent_mm);
    out += "\nbone_length_mm = ";
    AppendShortestDouble(out, s.bone_length_mm);
    const Eigen::Quaterniond& q = s.world_from_segment.rotation;
    out += "\nstatic_rotation_wxyz = [";
    AppendShortestDouble(out, q.w());
    for (double v : {q.x(), q.y(), q.z()}) {
      out += ", ";
      AppendShortestDouble(out, v);
    }
    out += "]\nstatic_translation_mm = ";
    AppendVector(out, s.world_from_segment.translation);
    out += "\njoint_in_segment_mm = ";
    AppendVector(out, s.joint_in_segment_mm);
    out += '\n';
  }
  for (const SubjectCalibration::Capsule& c : calibration.capsules) {
    out += "\n[[capsule]]\nchain = ";
    AppendQuoted(out, c.chain);
    out += "\nsegment = ";
    AppendQuoted(out, c.segment);
    out += "\nframe_segment = ";
    AppendQuoted(out, c.frame_segment);
    out += "\nposition_mm = ";
    AppendVector(out, c.position_mm);
    out += '\n';
  }
  for (const SubjectCalibration::Marker& m : calibration.markers) {
    out += "\n[[marker]]\nname = ";
    AppendQuoted(out, m.name);
    out += "\nsegment = ";
    AppendQuoted(out, m.segment);
    out += "\nposition_mm = ";
    AppendVector(out, m.position_in_segment_mm);
    out += '\n';
  }
  if (Status s = WriteFileAtomically(path, out); !s.ok()) return s;
  return Status::Ok();
}

StatusOr<SubjectCalibration> LoadSubjectCalibration(const std::string& path) {
  StatusOr<toml::table> root = toml_fields::ParseFile(path);
  if (!root.ok()) return root.status();
  const std::string where = path + ": ";
  SubjectCalibration out;
  if (Status s = toml_fields::ReadString(*root, "skeleton", true, where, &out.skeleton); !s.ok()) {
    return s;
  }
  int frames = 0;
  if (Status s = toml_fields::ReadInt(*root, "frames_averaged", false, where, &frames); !s.ok()) {
    return s;
  }
  out.frames_averaged = frames;
  if (Status s = ReadStringArray(*root, "missing_markers", false, where, &out.missing_markers);
      !s.ok()) {
    return s;
  }
  StatusOr<const toml::array*> segments = toml_fields::TableArray(*root, "segment", true, where);
  if (!segments.ok()) return segments.status();
  for (size_t i = 0; i < (*segments)->size(); ++i) {
    const toml::table& table = *(*segments)->get(i)->as_table();
    SubjectCalibration::Segment s;
    const std::string w = where + "segment " + std::to_string(i) + ": ";
    Eigen::Vector3d translation = Eigen::Vector3d::Zero();
    std::vector<double> q;
    if (Status st = toml_fields::ReadString(table, "name", true, w, &s.name); !st.ok()) return st;
    const std::string sw = where + "segment " + std::to_string(i) + " (" + s.name + "): ";
    if (Status st = toml_fields::ReadString(table, "parent", true, sw, &s.parent); !st.ok()) {
      return st;
    }
    if (Status st =
            toml_fields::ReadVector3(table, "joint_in_parent_mm", true, sw, &s.joint_in_parent_mm);
        !st.ok()) {
      return st;
    }
    if (Status st = toml_fields::ReadNumber(table, "bone_length_mm", true, sw, &s.bone_length_mm);
        !st.ok()) {
      return st;
    }
    if (Status st =
            toml_fields::ReadVector3(table, "static_translation_mm", true, sw, &translation);
        !st.ok()) {
      return st;
    }
    const toml::array* rotation = table["static_rotation_wxyz"].as_array();
    if (rotation == nullptr || rotation->size() != 4) {
      return Status::Error(sw + "'static_rotation_wxyz' must be an array of 4 numbers");
    }
    for (const toml::node& v : *rotation) {
      const std::optional<double> x = v.value<double>();
      if (!x || !std::isfinite(*x)) {
        return Status::Error(sw + "'static_rotation_wxyz' must be an array of 4 numbers");
      }
      q.push_back(*x);
    }
    const Eigen::Quaterniond quaternion(q[0], q[1], q[2], q[3]);
    if (!(std::abs(quaternion.norm() - 1.0) < 1e-6)) {
      return Status::Error(sw + "'static_rotation_wxyz' must be a unit quaternion");
    }
    s.world_from_segment = Rigid3d(quaternion, translation);
    if (table.contains("joint_in_segment_mm")) {
      if (Status st = toml_fields::ReadVector3(table, "joint_in_segment_mm", true, sw,
                                               &s.joint_in_segment_mm);
          !st.ok()) {
        return st;
      }
    } else {
      // Older files: the joint is where the parent's static frame puts it.
      for (const SubjectCalibration::Segment& up : out.segments) {
        if (up.name == s.parent) {
          s.joint_in_segment_mm =
              s.world_from_segment.Inverse() * (up.world_from_segment * s.joint_in_parent_mm);
          break;
        }
      }
    }
    out.segments.push_back(std::move(s));
  }
  StatusOr<const toml::array*> capsules = toml_fields::TableArray(*root, "capsule", false, where);
  if (!capsules.ok()) return capsules.status();
  if (*capsules != nullptr) {
    for (size_t i = 0; i < (*capsules)->size(); ++i) {
      const toml::table& table = *(*capsules)->get(i)->as_table();
      SubjectCalibration::Capsule c;
      const std::string w = where + "capsule " + std::to_string(i) + ": ";
      if (Status st = toml_fields::ReadString(table, "chain", true, w, &c.chain); !st.ok()) {
        return st;
      }
      if (Status st = toml_fields::ReadString(table, "segment", true, w, &c.segment); !st.ok()) {
        return st;
      }
      if (Status st = toml_fields::ReadString(table, "frame_segment", true, w, &c.frame_segment);
          !st.ok()) {
        return st;
      }
      if (Status st = toml_fields::ReadVector3(table, "position_mm", true, w, &c.position_mm);
          !st.ok()) {
        return st;
      }
      out.capsules.push_back(std::move(c));
    }
  }
  StatusOr<const toml::array*> markers = toml_fields::TableArray(*root, "marker", false, where);
  if (!markers.ok()) return markers.status();
  if (*markers != nullptr) {
    for (size_t i = 0; i < (*markers)->size(); ++i) {
      const toml::table& table = *(*markers)->get(i)->as_table();
      SubjectCalibration::Marker m;
      const std::string w = where + "marker " + std::to_string(i) + ": ";
      if (Status st = toml_fields::ReadString(table, "name", true, w, &m.name); !st.ok()) {
        return st;
      }
      if (Status st = toml_fields::ReadString(table, "segment", true, w, &m.segment); !st.ok()) {
        return st;
      }
      if (out.SegmentIndex(m.segment) < 0) {
        return Status::Error(w + "'segment': unknown segment '" + m.segment + "'");
      }
      if (Status st =
              toml_fields::ReadVector3(table, "position_mm", true, w, &m.position_in_segment_mm);
          !st.ok()) {
        return st;
      }
      out.markers.push_back(std::move(m));
    }
  }
  return out;
}

}  // namespace mocap
