// SPDX-License-Identifier: Apache-2.0
// Typed field access for the TOML files core reads (marker sets, targets, rig.toml), with
// errors that name the file, the table and the field. Private to core.
#pragma once

#include <string>

#include <toml++/toml.h>  // Debian 12 ships toml.h only (no toml.hpp).
#include <Eigen/Core>

#include "core/status.h"

namespace mocap::toml_fields {

// Parses a whole file; errors read "PATH:LINE: what is wrong" or "PATH: cannot read: why".
StatusOr<toml::table> ParseFile(const std::string& path);

// "a string", "an integer", "a number", ... for messages.
std::string TypeName(const toml::node& node);

// Each reader leaves *out untouched when the field is absent and not required. `where` is the
// message prefix ("rig.toml: camera 2 (cam_2): "). Strings must be a single line.
Status ReadString(const toml::table& table, const char* key, bool required,
                  const std::string& where, std::string* out);
Status ReadNumber(const toml::table& table, const char* key, bool required,
                  const std::string& where, double* out);
Status ReadInt(const toml::table& table, const char* key, bool required, const std::string& where,
               int* out);
Status ReadBool(const toml::table& table, const char* key, bool required, const std::string& where,
                bool* out);
Status ReadVector3(const toml::table& table, const char* key, bool required,
                   const std::string& where, Eigen::Vector3d* out);

// The array of tables `key` ([[key]] in the file); an error when it is absent (if required)
// or not an array of tables. Null when absent and not required.
StatusOr<const toml::array*> TableArray(const toml::table& table, const char* key, bool required,
                                        const std::string& where);

}  // namespace mocap::toml_fields
