// SPDX-License-Identifier: Apache-2.0
// Number formatting for the text exporters (TRC, CSV): shortest round-trip and fixed digits.
#pragma once

#include <charconv>
#include <string>

namespace mocap {

// Fixed notation with the fewest digits that read back to the same float.
inline void AppendShortestFloat(std::string& out, float value) {
  char buffer[64];
  auto result = std::to_chars(buffer, buffer + sizeof(buffer), value, std::chars_format::fixed);
  if (result.ec != std::errc()) result = std::to_chars(buffer, buffer + sizeof(buffer), value);
  out.append(buffer, result.ptr);
}

// Shortest text that reads back to the same double.
inline void AppendShortestDouble(std::string& out, double value) {
  char buffer[64];
  const auto result = std::to_chars(buffer, buffer + sizeof(buffer), value);
  out.append(buffer, result.ec == std::errc() ? result.ptr : buffer);
}

// Fixed notation with `decimals` digits after the point.
inline void AppendFixed(std::string& out, double value, int decimals) {
  char buffer[64];
  auto result =
      std::to_chars(buffer, buffer + sizeof(buffer), value, std::chars_format::fixed, decimals);
  if (result.ec != std::errc()) result = std::to_chars(buffer, buffer + sizeof(buffer), value);
  out.append(buffer, result.ptr);
}

}  // namespace mocap
