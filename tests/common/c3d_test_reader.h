// SPDX-License-Identifier: Apache-2.0
// A small header-only C3D reader for tests (Intel byte order, float or integer storage), written
// from "The C3D File Format User Guide" (C3D.org) independently of core/c3d_writer.
#pragma once

#include <bit>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

#include <gtest/gtest.h>

namespace mocap::c3d_test {

inline std::string ReadBytes(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream buffer;
  buffer << in.rdbuf();
  return buffer.str();
}

// Little-endian (Intel) scalars at byte offset `pos`; .at() throws on a short file, which
// GoogleTest reports as a failure of the test instead of reading past the buffer.
inline uint8_t U8(const std::string& b, size_t pos) { return static_cast<uint8_t>(b.at(pos)); }
inline int8_t I8(const std::string& b, size_t pos) { return static_cast<int8_t>(U8(b, pos)); }
inline uint16_t U16(const std::string& b, size_t pos) {
  return static_cast<uint16_t>(U8(b, pos) | (U8(b, pos + 1) << 8));
}
inline int16_t I16(const std::string& b, size_t pos) { return static_cast<int16_t>(U16(b, pos)); }
inline float F32(const std::string& b, size_t pos) {
  const uint32_t bits =
      static_cast<uint32_t>(U16(b, pos)) | (static_cast<uint32_t>(U16(b, pos + 2)) << 16);
  return std::bit_cast<float>(bits);
}
// Header word n, numbered from 1 as in the guide.
inline uint16_t Word(const std::string& b, int n) { return U16(b, 2 * static_cast<size_t>(n - 1)); }

// One parameter record: type (-1 char, 1 byte, 2 int16, 4 float), dimensions, raw data.
struct Parameter {
  int8_t type = 0;
  std::vector<int> dims;
  std::string data;
  std::string description;

  size_t count() const {
    size_t n = 1;
    for (int d : dims) n *= static_cast<size_t>(d);
    return n;
  }
  int16_t Int16(size_t i = 0) const { return I16(data, 2 * i); }
  uint16_t UInt16(size_t i = 0) const { return U16(data, 2 * i); }
  float Float(size_t i = 0) const { return F32(data, 4 * i); }
  std::string String() const { return data; }
  // Column `i` of a 2D char array, trailing spaces removed.
  std::string Row(size_t i) const {
    std::string s = data.substr(i * static_cast<size_t>(dims.at(0)), dims.at(0));
    while (!s.empty() && s.back() == ' ') s.pop_back();
    return s;
  }
};

struct ParsedC3d {
  std::string bytes;
  int parameter_block = 0;
  int parameter_blocks = 0;
  int processor = 0;
  std::map<int, std::string> groups;        // id -> name.
  std::map<std::string, Parameter> params;  // "GROUP:NAME".
  std::vector<std::string> order;           // Records in file order, for diagnostics.
  std::string error;                        // Set when the structure is broken.

  bool Has(const std::string& key) const { return params.count(key) != 0; }
  // The parameter; a missing one is a test failure (and reads as an empty parameter).
  const Parameter& Get(const std::string& key) const {
    static const Parameter kMissing;
    const auto it = params.find(key);
    EXPECT_NE(it, params.end()) << "missing parameter " << key;
    return it == params.end() ? kMissing : it->second;
  }
};

// Reads `path` and walks the parameter section record by record following the offsets,
// checking that every record's offset matches its own contents (for parameters) and stays in
// the section. Only the Intel processor type is decoded (the caller checks `processor`).
inline ParsedC3d ParseC3d(const std::string& path) {
  ParsedC3d c3d;
  c3d.bytes = ReadBytes(path);
  const std::string& b = c3d.bytes;
  if (b.size() < 1024) {
    c3d.error = "file too short";
    return c3d;
  }
  c3d.parameter_block = U8(b, 0);
  if (c3d.parameter_block < 1) {
    c3d.error = "parameter block number 0";
    return c3d;
  }
  const size_t start = static_cast<size_t>(c3d.parameter_block - 1) * 512;
  if (start + 4 > b.size()) {
    c3d.error = "parameter section beyond the end of the file";
    return c3d;
  }
  c3d.parameter_blocks = U8(b, start + 2);
  c3d.processor = U8(b, start + 3);
  const size_t end = start + 512 * static_cast<size_t>(c3d.parameter_blocks);
  if (end > b.size()) {
    c3d.error = "parameter section beyond the end of the file";
    return c3d;
  }
  std::map<int, std::vector<std::pair<std::string, Parameter>>> pending;  // By group id.
  size_t pos = start + 4;
  while (pos + 2 <= end) {
    const int name_length = std::abs(I8(b, pos));
    const int id = I8(b, pos + 1);
    if (name_length == 0) break;
    const std::string name = b.substr(pos + 2, name_length);
    const size_t offset_pos = pos + 2 + name_length;
    const int offset = I16(b, offset_pos);
    size_t content = offset_pos + 2;
    if (id < 0) {
      const int description_length = U8(b, content);
      const size_t expected = 2 + 1 + static_cast<size_t>(description_length);
      if (offset != 0 && static_cast<size_t>(offset) != expected) {
        c3d.error = "group " + name + ": offset " + std::to_string(offset) + " != size " +
                    std::to_string(expected);
        return c3d;
      }
      c3d.groups[-id] = name;
      c3d.order.push_back(name);
    } else if (id > 0) {
      Parameter p;
      p.type = I8(b, content);
      const int num_dims = U8(b, content + 1);
      for (int d = 0; d < num_dims; ++d) p.dims.push_back(U8(b, content + 2 + d));
      const size_t data_pos = content + 2 + num_dims;
      const size_t data_size = p.count() * static_cast<size_t>(std::abs(p.type));
      p.data = b.substr(data_pos, data_size);
      const int description_length = U8(b, data_pos + data_size);
      p.description = b.substr(data_pos + data_size + 1, description_length);
      const size_t expected = 2 + 2 + num_dims + data_size + 1 + description_length;
      if (offset != 0 && static_cast<size_t>(offset) != expected) {
        c3d.error = "parameter " + name + ": offset " + std::to_string(offset) + " != size " +
                    std::to_string(expected);
        return c3d;
      }
      pending[id].emplace_back(name, p);
      c3d.order.push_back(name);
    } else {
      c3d.error = "record with group id 0";
      return c3d;
    }
    if (offset == 0) break;  // Last record.
    if (offset < 0 || offset_pos + offset > end) {
      c3d.error = "offset chain leaves the parameter section at " + name;
      return c3d;
    }
    pos = offset_pos + offset;
  }
  for (const auto& [id, list] : pending) {
    const auto group = c3d.groups.find(id);
    if (group == c3d.groups.end()) {
      c3d.error = "parameter of undeclared group " + std::to_string(id);
      return c3d;
    }
    for (const auto& [name, p] : list) c3d.params[group->second + ":" + name] = p;
  }
  return c3d;
}

// One 3D sample as stored: coordinates in POINT:UNITS and the decoded residual word.
struct PointSample {
  float x = 0, y = 0, z = 0;
  bool valid = false;      // Residual word >= 0 (the guide marks invalid samples with -1).
  float residual = -1;     // Residual count * |POINT:SCALE| (in POINT:UNITS); -1 if invalid.
  int camera_mask = 0;     // High byte of the residual word (cameras 0..6).
  int residual_word = -1;  // The whole word as an integer.
};

// The 3D point data of a file, frame-major: at(frame, point) with frames counted from 0.
struct PointData {
  int num_points = 0;  // POINT:USED.
  int num_frames = 0;  // POINT:FRAMES (POINT:LONG_FRAMES when FRAMES is saturated).
  double rate_hz = 0;  // POINT:RATE.
  float scale = 0;     // POINT:SCALE (negative: float storage).
  int data_start = 0;  // POINT:DATA_START, the first block of the 3D data.
  bool float_storage = false;
  std::string units;  // POINT:UNITS (trailing spaces removed); empty when absent.
  std::vector<std::string> labels;
  std::vector<PointSample> samples;
  std::string error;  // Set when the data cannot be read; the rest is then partial.

  const PointSample& at(int frame, int point) const {
    return samples.at(static_cast<size_t>(frame) * static_cast<size_t>(num_points) +
                      static_cast<size_t>(point));
  }
};

// Decodes POINT:USED / RATE / SCALE / DATA_START / LABELS / FRAMES and every frame's X Y Z and
// residual word. Each frame holds 4 values per point followed by header word 3 analog values,
// as floats (SCALE < 0) or as int16 multiplied by SCALE (SCALE > 0). The residual word's integer
// value is camera_mask << 8 | count; a negative word marks an invalid sample.
inline PointData ReadPoints(const ParsedC3d& c3d) {
  PointData out;
  if (!c3d.error.empty()) {
    out.error = "parameter section: " + c3d.error;
    return out;
  }
  if (c3d.processor != 84) {
    out.error = "processor type " + std::to_string(c3d.processor) + " is not Intel (84)";
    return out;
  }
  for (const char* key :
       {"POINT:USED", "POINT:RATE", "POINT:SCALE", "POINT:DATA_START", "POINT:FRAMES"}) {
    if (!c3d.Has(key)) {
      out.error = std::string("missing parameter ") + key;
      return out;
    }
  }
  const std::string& b = c3d.bytes;
  out.num_points = c3d.params.at("POINT:USED").Int16();
  out.rate_hz = c3d.params.at("POINT:RATE").Float();
  out.scale = c3d.params.at("POINT:SCALE").Float();
  out.data_start = c3d.params.at("POINT:DATA_START").UInt16();
  out.num_frames = c3d.params.at("POINT:FRAMES").UInt16();
  if (out.num_frames == 65535 && c3d.Has("POINT:LONG_FRAMES")) {
    out.num_frames = static_cast<int>(c3d.params.at("POINT:LONG_FRAMES").Float());
  }
  out.float_storage = out.scale < 0;
  if (c3d.Has("POINT:UNITS")) {
    out.units = c3d.params.at("POINT:UNITS").String();
    while (!out.units.empty() && out.units.back() == ' ') out.units.pop_back();
  }
  if (out.num_points < 0 || out.num_frames < 0 || out.data_start < 1) {
    out.error = "negative POINT:USED or FRAMES, or DATA_START 0";
    return out;
  }
  if (out.num_points > 0) {
    if (!c3d.Has("POINT:LABELS")) {
      out.error = "missing parameter POINT:LABELS";
      return out;
    }
    // LABELS holds up to 255 labels; LABELS2, LABELS3 ... continue it.
    for (int k = 1; static_cast<int>(out.labels.size()) < out.num_points; ++k) {
      const std::string key = k == 1 ? "POINT:LABELS" : "POINT:LABELS" + std::to_string(k);
      if (!c3d.Has(key)) {
        out.error =
            "missing parameter " + key + " for points beyond " + std::to_string(out.labels.size());
        return out;
      }
      const Parameter& labels = c3d.params.at(key);
      if (labels.dims.size() != 2) {
        out.error = key + " is not a 2D array of labels";
        return out;
      }
      for (int p = 0; p < labels.dims[1] && static_cast<int>(out.labels.size()) < out.num_points;
           ++p) {
        out.labels.push_back(labels.Row(p));
      }
      if (labels.dims[1] == 0) {
        out.error = key + " is empty";
        return out;
      }
    }
  }
  const size_t value_bytes = out.float_storage ? 4 : 2;
  const size_t analog_values = Word(b, 3);
  const size_t frame_bytes =
      (4 * static_cast<size_t>(out.num_points) + analog_values) * value_bytes;
  const size_t data = (static_cast<size_t>(out.data_start) - 1) * 512;
  if (data + frame_bytes * static_cast<size_t>(out.num_frames) > b.size()) {
    out.error = "3D data beyond the end of the file";
    return out;
  }
  const float abs_scale = std::abs(out.scale);
  out.samples.resize(static_cast<size_t>(out.num_points) * static_cast<size_t>(out.num_frames));
  for (int f = 0; f < out.num_frames; ++f) {
    for (int p = 0; p < out.num_points; ++p) {
      const size_t at =
          data + static_cast<size_t>(f) * frame_bytes + static_cast<size_t>(p) * 4 * value_bytes;
      PointSample& s = out.samples[static_cast<size_t>(f) * static_cast<size_t>(out.num_points) +
                                   static_cast<size_t>(p)];
      int word = 0;
      if (out.float_storage) {
        s.x = F32(b, at);
        s.y = F32(b, at + 4);
        s.z = F32(b, at + 8);
        const float w = F32(b, at + 12);
        word = w < 0 ? -1 : static_cast<int>(w);
      } else {
        s.x = static_cast<float>(I16(b, at)) * out.scale;
        s.y = static_cast<float>(I16(b, at + 2)) * out.scale;
        s.z = static_cast<float>(I16(b, at + 4)) * out.scale;
        word = I16(b, at + 6);
      }
      s.residual_word = word;
      s.valid = word >= 0;
      if (s.valid) {
        s.camera_mask = (word >> 8) & 0x7F;
        s.residual = static_cast<float>(word & 0xFF) * abs_scale;
      }
    }
  }
  return out;
}

inline PointData ReadPoints(const std::string& path) { return ReadPoints(ParseC3d(path)); }

}  // namespace mocap::c3d_test
