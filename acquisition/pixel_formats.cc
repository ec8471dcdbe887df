// SPDX-License-Identifier: Apache-2.0
#include "acquisition/pixel_formats.h"

#include <array>
#include <cstring>

namespace mocap::acquisition {
namespace {

struct FormatSpec {
  WirePixelFormat format;
  std::string_view name;
  uint32_t code;  // PFNC.
  int significant_bits;
  int wire_bits;
};

constexpr std::array<FormatSpec, 8> kFormats = {{
    {WirePixelFormat::kMono8, "Mono8", 0x01080001u, 8, 8},
    {WirePixelFormat::kMono10, "Mono10", 0x01100003u, 10, 16},
    {WirePixelFormat::kMono12, "Mono12", 0x01100005u, 12, 16},
    {WirePixelFormat::kMono16, "Mono16", 0x01100007u, 16, 16},
    {WirePixelFormat::kMono10p, "Mono10p", 0x010A0046u, 10, 10},
    {WirePixelFormat::kMono12p, "Mono12p", 0x010C0047u, 12, 12},
    {WirePixelFormat::kMono10Packed, "Mono10Packed", 0x010C0004u, 10, 12},
    {WirePixelFormat::kMono12Packed, "Mono12Packed", 0x010C0006u, 12, 12},
}};

const FormatSpec& Spec(WirePixelFormat format) { return kFormats[static_cast<size_t>(format)]; }

// Pixel i of a little-endian bit stream of `bits`-bit pixels (bits <= 12, so a pixel spans at
// most two bytes).
inline uint16_t StreamPixel(const uint8_t* wire, size_t i, int bits) {
  const size_t bit = i * static_cast<size_t>(bits);
  const size_t byte = bit >> 3;
  const unsigned shift = static_cast<unsigned>(bit & 7);
  const unsigned word =
      static_cast<unsigned>(wire[byte]) | (static_cast<unsigned>(wire[byte + 1]) << 8);
  return static_cast<uint16_t>((word >> shift) & ((1u << bits) - 1u));
}

// Pixel i of a GigE Vision Mono10Packed / Mono12Packed stream.
inline uint16_t GevPackedPixel(const uint8_t* wire, size_t i, bool twelve) {
  const uint8_t* group = wire + (i >> 1) * 3;
  const bool odd = (i & 1) != 0;
  const unsigned high = odd ? group[2] : group[0];
  const unsigned middle = group[1];
  if (twelve) {
    const unsigned low = odd ? (middle >> 4) : (middle & 0x0Fu);
    return static_cast<uint16_t>((high << 4) | low);
  }
  const unsigned low = odd ? ((middle >> 4) & 0x03u) : (middle & 0x03u);
  return static_cast<uint16_t>((high << 2) | low);
}

}  // namespace

const std::vector<WirePixelFormat>& AllWirePixelFormats() {
  static const std::vector<WirePixelFormat> all = [] {
    std::vector<WirePixelFormat> v;
    for (const FormatSpec& s : kFormats) v.push_back(s.format);
    return v;
  }();
  return all;
}

std::string_view WirePixelFormatName(WirePixelFormat format) { return Spec(format).name; }
uint32_t WirePixelFormatCode(WirePixelFormat format) { return Spec(format).code; }

std::optional<WirePixelFormat> WirePixelFormatFromName(std::string_view name) {
  for (const FormatSpec& s : kFormats) {
    if (s.name == name) return s.format;
  }
  return std::nullopt;
}

std::optional<WirePixelFormat> WirePixelFormatFromCode(uint32_t code) {
  for (const FormatSpec& s : kFormats) {
    if (s.code == code) return s.format;
  }
  return std::nullopt;
}

int SignificantBits(WirePixelFormat format) { return Spec(format).significant_bits; }
int WireBitsPerPixel(WirePixelFormat format) { return Spec(format).wire_bits; }

size_t WireImageBytes(WirePixelFormat format, int width, int height) {
  if (width <= 0 || height <= 0) return 0;
  const size_t bits = static_cast<size_t>(width) * static_cast<size_t>(height) *
                      static_cast<size_t>(WireBitsPerPixel(format));
  return (bits + 7) / 8;
}

bool IsZeroCopy(WirePixelFormat format) {
  switch (format) {
    case WirePixelFormat::kMono8:
    case WirePixelFormat::kMono10:
    case WirePixelFormat::kMono12:
    case WirePixelFormat::kMono16:
      return true;
    default:
      return false;
  }
}

PixelFormat DetectorPixelFormat(WirePixelFormat format) {
  return format == WirePixelFormat::kMono8 ? PixelFormat::kMono8 : PixelFormat::kMono16;
}

Status UnpackToMono16(WirePixelFormat format, const uint8_t* wire, size_t wire_bytes, int width,
                      int height, uint16_t* out, int out_stride_bytes) {
  if (width <= 0 || height <= 0) {
    return Status::Error("unpack " + std::string(WirePixelFormatName(format)) +
                         ": image size must be positive, got " + std::to_string(width) + "x" +
                         std::to_string(height));
  }
  const size_t need = WireImageBytes(format, width, height);
  if (wire == nullptr || wire_bytes < need) {
    return Status::Error("unpack " + std::string(WirePixelFormatName(format)) + ": " +
                         std::to_string(wire_bytes) + " bytes for a " + std::to_string(width) +
                         "x" + std::to_string(height) + " image that needs " +
                         std::to_string(need));
  }
  if (out == nullptr || out_stride_bytes < 2 * width || out_stride_bytes % 2 != 0) {
    return Status::Error("unpack " + std::string(WirePixelFormatName(format)) + ": output stride " +
                         std::to_string(out_stride_bytes) +
                         " bytes is too small (or odd) for width " + std::to_string(width));
  }
  const size_t out_stride = static_cast<size_t>(out_stride_bytes) / 2;
  const size_t w = static_cast<size_t>(width);
  const int bits = SignificantBits(format);
  const uint16_t mask = static_cast<uint16_t>(bits >= 16 ? 0xFFFFu : (1u << bits) - 1u);
  for (size_t y = 0; y < static_cast<size_t>(height); ++y) {
    uint16_t* row = out + y * out_stride;
    const size_t first = y * w;
    switch (format) {
      case WirePixelFormat::kMono8:
        for (size_t x = 0; x < w; ++x) row[x] = wire[first + x];
        break;
      case WirePixelFormat::kMono10:
      case WirePixelFormat::kMono12:
      case WirePixelFormat::kMono16:
        for (size_t x = 0; x < w; ++x) {
          const uint8_t* p = wire + 2 * (first + x);
          row[x] = static_cast<uint16_t>((p[0] | (p[1] << 8)) & mask);
        }
        break;
      case WirePixelFormat::kMono10p:
        for (size_t x = 0; x < w; ++x) row[x] = StreamPixel(wire, first + x, 10);
        break;
      case WirePixelFormat::kMono12p:
        for (size_t x = 0; x < w; ++x) row[x] = StreamPixel(wire, first + x, 12);
        break;
      case WirePixelFormat::kMono10Packed:
        for (size_t x = 0; x < w; ++x) row[x] = GevPackedPixel(wire, first + x, false);
        break;
      case WirePixelFormat::kMono12Packed:
        for (size_t x = 0; x < w; ++x) row[x] = GevPackedPixel(wire, first + x, true);
        break;
    }
  }
  return Status::Ok();
}

}  // namespace mocap::acquisition
