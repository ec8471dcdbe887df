// SPDX-License-Identifier: Apache-2.0
// Marker-set TOML loading and validation.
#include "core/marker_set.h"

#include <optional>
#include <set>
#include <sstream>
#include <utility>

#include <toml++/toml.h>  // Debian 12 ships toml.h only (no toml.hpp).

#include "core/data_path.h"

namespace mocap {
namespace {

std::string TypeName(const toml::node& node) {
  switch (node.type()) {
    case toml::node_type::string:
      return "a string";
    case toml::node_type::integer:
      return "an integer";
    case toml::node_type::floating_point:
      return "a number";
    case toml::node_type::boolean:
      return "a boolean";
    case toml::node_type::array:
      return "an array";
    case toml::node_type::table:
      return "a table";
    default:
      return "a date/time";
  }
}

// Reads a required (or optional, when `required` is false) one-line string field.
Status ReadString(const toml::table& table, const char* key, bool required,
                  const std::string& where, std::string* out) {
  const toml::node* node = table.get(key);
  if (node == nullptr) {
    if (!required) return Status::Ok();
    return Status::Error(where + "missing '" + key + "'");
  }
  const auto* str = node->as_string();
  if (str == nullptr) {
    return Status::Error(where + "'" + key + "' must be a string, not " + TypeName(*node));
  }
  *out = str->get();
  if (out->find('\n') != std::string::npos) {
    return Status::Error(where + "'" + key + "' must be a single line");
  }
  return Status::Ok();
}

Status ReadMarker(const toml::table& table, const std::string& where, MarkerTemplate* marker) {
  if (Status s = ReadString(table, "segment", true, where, &marker->segment); !s.ok()) return s;
  if (BodySegmentIndex(marker->segment) < 0) {
    std::string names;
    for (std::string_view n : kBodySegmentNames)
      names += (names.empty() ? "" : ", ") + std::string(n);
    return Status::Error(where + "'segment' \"" + marker->segment +
                         "\" is not a body segment (one of: " + names + ")");
  }
  const toml::node* position = table.get("position_mm");
  if (position == nullptr) return Status::Error(where + "missing 'position_mm'");
  const auto* array = position->as_array();
  if (array == nullptr || array->size() != 3) {
    return Status::Error(where + "'position_mm' must be an array of 3 numbers [x, y, z] (mm)");
  }
  for (int i = 0; i < 3; ++i) {
    const toml::node* element = array->get(static_cast<size_t>(i));
    const std::optional<double> value =
        element != nullptr ? element->value<double>() : std::optional<double>();
    if (element == nullptr || !element->is_number() || !value) {
      return Status::Error(where + "'position_mm' element " + std::to_string(i) +
                           " must be a number" +
                           (element != nullptr ? ", not " + TypeName(*element) : ""));
    }
    marker->position_in_segment_mm[i] = *value;
  }
  if (!marker->position_in_segment_mm.allFinite()) {
    return Status::Error(where + "'position_mm' must be finite");
  }
  return ReadString(table, "description", false, where, &marker->description);
}

}  // namespace

int BodySegmentIndex(std::string_view name) {
  for (size_t i = 0; i < kBodySegmentNames.size(); ++i) {
    if (kBodySegmentNames[i] == name) return static_cast<int>(i);
  }
  return -1;
}

int MarkerSet::IndexOf(std::string_view marker_name) const {
  for (size_t i = 0; i < markers.size(); ++i) {
    if (markers[i].name == marker_name) return static_cast<int>(i);
  }
  return -1;
}

StatusOr<MarkerSet> LoadMarkerSet(const std::string& path) {
  toml::table root;
  try {
    root = toml::parse_file(path);
  } catch (const toml::parse_error& error) {
    std::ostringstream message;
    message << path << ":" << error.source().begin.line << ": " << error.description();
    return Status::Error(message.str());
  } catch (const std::exception& error) {
    return Status::Error(path + ": cannot read: " + error.what());
  }

  MarkerSet set;
  const std::string file_where = path + ": ";
  if (Status s = ReadString(root, "name", true, file_where, &set.name); !s.ok()) return s;
  if (Status s = ReadString(root, "description", false, file_where, &set.description); !s.ok()) {
    return s;
  }
  const toml::node* markers_node = root.get("marker");
  if (markers_node == nullptr) return Status::Error(file_where + "missing '[[marker]]' tables");
  const auto* markers = markers_node->as_array();
  if (markers == nullptr) {
    return Status::Error(file_where + "'marker' must be an array of tables ([[marker]])");
  }

  std::set<std::string> seen;
  set.markers.reserve(markers->size());
  for (size_t i = 0; i < markers->size(); ++i) {
    const std::string index_where = file_where + "marker " + std::to_string(i);
    const toml::node* node = markers->get(i);
    const auto* table = node != nullptr ? node->as_table() : nullptr;
    if (table == nullptr) return Status::Error(index_where + ": must be a table ([[marker]])");
    MarkerTemplate marker;
    if (Status s = ReadString(*table, "name", true, index_where + ": ", &marker.name); !s.ok()) {
      return s;
    }
    if (marker.name.empty()) return Status::Error(index_where + ": 'name' must not be empty");
    const std::string where = index_where + " (" + marker.name + "): ";
    if (!seen.insert(marker.name).second) {
      return Status::Error(where + "'name' is used by an earlier marker; names must be unique");
    }
    if (Status s = ReadMarker(*table, where, &marker); !s.ok()) return s;
    set.markers.push_back(std::move(marker));
  }
  if (set.markers.empty()) return Status::Error(file_where + "no markers");
  return set;
}

StatusOr<MarkerSet> LoadBuiltinMarkerSet(std::string_view name) {
  if (name.empty() || name.find('/') != std::string_view::npos ||
      name.find('\\') != std::string_view::npos || name.find("..") != std::string_view::npos) {
    return Status::Error("marker set name '" + std::string(name) +
                         "' is not a plain name (e.g. ballet72, superandre30)");
  }
  const std::string relative = "marker_sets/" + std::string(name) + ".toml";
  const std::string path = FindDataFile(relative);
  if (path.empty()) {
    return Status::Error("marker set '" + std::string(name) + "' not found: no data/" + relative +
                         " under $MOCAP_DATA_DIR, next to the executable or in the source tree "
                         "(set MOCAP_DATA_DIR to the repository's data folder)");
  }
  return LoadMarkerSet(path);
}

}  // namespace mocap
