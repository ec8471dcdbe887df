// SPDX-License-Identifier: Apache-2.0
// Typed TOML field access with errors naming the file, table and field.
#include "core/toml_fields.h"

#include <cmath>
#include <limits>
#include <optional>
#include <sstream>

namespace mocap::toml_fields {
namespace {

Status WrongType(const std::string& where, const char* key, const char* wanted,
                 const toml::node& node) {
  return Status::Error(where + "'" + key + "' must be " + wanted + ", not " + TypeName(node));
}

// A number (integer or floating point) as a double.
std::optional<double> AsNumber(const toml::node* node) {
  if (node == nullptr || !node->is_number()) return std::nullopt;
  return node->value<double>();
}

}  // namespace

StatusOr<toml::table> ParseFile(const std::string& path) {
  try {
    return toml::parse_file(path);
  } catch (const toml::parse_error& error) {
    std::ostringstream message;
    message << path << ":" << error.source().begin.line << ": " << error.description();
    return Status::Error(message.str());
  } catch (const std::exception& error) {
    return Status::Error(path + ": cannot read: " + error.what());
  }
}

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

Status ReadString(const toml::table& table, const char* key, bool required,
                  const std::string& where, std::string* out) {
  const toml::node* node = table.get(key);
  if (node == nullptr) {
    return required ? Status::Error(where + "missing '" + key + "'") : Status::Ok();
  }
  const auto* str = node->as_string();
  if (str == nullptr) return WrongType(where, key, "a string", *node);
  if (str->get().find('\n') != std::string::npos) {
    return Status::Error(where + "'" + key + "' must be a single line");
  }
  *out = str->get();
  return Status::Ok();
}

Status ReadNumber(const toml::table& table, const char* key, bool required,
                  const std::string& where, double* out) {
  const toml::node* node = table.get(key);
  if (node == nullptr) {
    return required ? Status::Error(where + "missing '" + key + "'") : Status::Ok();
  }
  const std::optional<double> value = AsNumber(node);
  if (!value) return WrongType(where, key, "a number", *node);
  if (!std::isfinite(*value)) return Status::Error(where + "'" + key + "' must be finite");
  *out = *value;
  return Status::Ok();
}

Status ReadInt(const toml::table& table, const char* key, bool required, const std::string& where,
               int* out) {
  const toml::node* node = table.get(key);
  if (node == nullptr) {
    return required ? Status::Error(where + "missing '" + key + "'") : Status::Ok();
  }
  const auto* integer = node->as_integer();
  if (integer == nullptr) return WrongType(where, key, "an integer", *node);
  const int64_t value = integer->get();
  if (value < std::numeric_limits<int>::min() || value > std::numeric_limits<int>::max()) {
    return Status::Error(where + "'" + key + "' is out of range: " + std::to_string(value));
  }
  *out = static_cast<int>(value);
  return Status::Ok();
}

Status ReadBool(const toml::table& table, const char* key, bool required, const std::string& where,
                bool* out) {
  const toml::node* node = table.get(key);
  if (node == nullptr) {
    return required ? Status::Error(where + "missing '" + key + "'") : Status::Ok();
  }
  const auto* boolean = node->as_boolean();
  if (boolean == nullptr) return WrongType(where, key, "true or false", *node);
  *out = boolean->get();
  return Status::Ok();
}

Status ReadVector3(const toml::table& table, const char* key, bool required,
                   const std::string& where, Eigen::Vector3d* out) {
  const toml::node* node = table.get(key);
  if (node == nullptr) {
    return required ? Status::Error(where + "missing '" + key + "'") : Status::Ok();
  }
  const auto* array = node->as_array();
  if (array == nullptr || array->size() != 3) {
    return Status::Error(where + "'" + key + "' must be an array of 3 numbers [x, y, z]");
  }
  Eigen::Vector3d value;
  for (int i = 0; i < 3; ++i) {
    const toml::node* element = array->get(static_cast<size_t>(i));
    const std::optional<double> number = AsNumber(element);
    if (!number) {
      return Status::Error(where + "'" + key + "' element " + std::to_string(i) +
                           " must be a number" +
                           (element != nullptr ? ", not " + TypeName(*element) : ""));
    }
    value[i] = *number;
  }
  if (!value.allFinite()) return Status::Error(where + "'" + key + "' must be finite");
  *out = value;
  return Status::Ok();
}

StatusOr<const toml::array*> TableArray(const toml::table& table, const char* key, bool required,
                                        const std::string& where) {
  const toml::node* node = table.get(key);
  if (node == nullptr) {
    if (required) return Status::Error(where + "missing '[[" + key + "]]' tables");
    return static_cast<const toml::array*>(nullptr);
  }
  const auto* array = node->as_array();
  if (array == nullptr || !array->is_array_of_tables()) {
    return Status::Error(where + "'" + key + "' must be an array of tables ([[" + key + "]])");
  }
  return array;
}

}  // namespace mocap::toml_fields
