// SPDX-License-Identifier: Apache-2.0
#include "acquisition/pixel_formats.h"

#include <cstdint>
#include <random>
#include <vector>

#include <gtest/gtest.h>

namespace mocap::acquisition {
namespace {

std::vector<uint16_t> Unpack(WirePixelFormat format, const std::vector<uint8_t>& wire, int width,
                             int height) {
  std::vector<uint16_t> out(static_cast<size_t>(width) * static_cast<size_t>(height), 0xDEAD);
  const Status s =
      UnpackToMono16(format, wire.data(), wire.size(), width, height, out.data(), 2 * width);
  EXPECT_TRUE(s.ok()) << s.message();
  return out;
}

// Byte patterns worked out by hand from the layouts in pixel_formats.h.
TEST(PixelFormats, KnownBitPatternsUnpack) {
  // Mono10p: 0x3FF, 0x000, 0x155, 0x2AA as one LSB-first stream of 10-bit pixels.
  EXPECT_EQ(Unpack(WirePixelFormat::kMono10p, {0xFF, 0x03, 0x50, 0x95, 0xAA}, 4, 1),
            (std::vector<uint16_t>{0x3FF, 0x000, 0x155, 0x2AA}));
  // Mono12p: 0xABC, 0x123.
  EXPECT_EQ(Unpack(WirePixelFormat::kMono12p, {0xBC, 0x3A, 0x12}, 2, 1),
            (std::vector<uint16_t>{0xABC, 0x123}));
  // GigE Vision Mono12Packed: 0xABC, 0x123.
  EXPECT_EQ(Unpack(WirePixelFormat::kMono12Packed, {0xAB, 0x3C, 0x12}, 2, 1),
            (std::vector<uint16_t>{0xABC, 0x123}));
  // GigE Vision Mono10Packed: 0x2F1, 0x13E.
  EXPECT_EQ(Unpack(WirePixelFormat::kMono10Packed, {0xBC, 0x21, 0x4F}, 2, 1),
            (std::vector<uint16_t>{0x2F1, 0x13E}));
  // Little-endian words; bits above the significant ones are not data.
  EXPECT_EQ(Unpack(WirePixelFormat::kMono16, {0x34, 0x12, 0xFF, 0xFF}, 2, 1),
            (std::vector<uint16_t>{0x1234, 0xFFFF}));
  EXPECT_EQ(Unpack(WirePixelFormat::kMono12, {0xFF, 0xFF, 0x01, 0x08}, 2, 1),
            (std::vector<uint16_t>{0x0FFF, 0x0801}));
  EXPECT_EQ(Unpack(WirePixelFormat::kMono10, {0xFF, 0xFF, 0x01, 0x02}, 2, 1),
            (std::vector<uint16_t>{0x03FF, 0x0201}));
  EXPECT_EQ(Unpack(WirePixelFormat::kMono8, {0x00, 0x7F, 0xFF}, 3, 1),
            (std::vector<uint16_t>{0x00, 0x7F, 0xFF}));
}

// A reference packer, bit by bit, for the PFNC "p" formats: pixel i's bit b goes to stream bit
// i * bits + b.
std::vector<uint8_t> PackStreamBitByBit(const std::vector<uint16_t>& pixels, int bits) {
  std::vector<uint8_t> wire((pixels.size() * static_cast<size_t>(bits) + 7) / 8, 0);
  for (size_t i = 0; i < pixels.size(); ++i) {
    for (int b = 0; b < bits; ++b) {
      if ((pixels[i] >> b) & 1) {
        const size_t bit = i * static_cast<size_t>(bits) + static_cast<size_t>(b);
        wire[bit / 8] = static_cast<uint8_t>(wire[bit / 8] | (1u << (bit % 8)));
      }
    }
  }
  return wire;
}

// Rows that end inside a group continue the stream (3 pixels of 10 bits a row): every pixel of a
// random image comes back, for odd sizes too.
TEST(PixelFormats, PackedStreamsContinueAcrossRows) {
  std::mt19937 rng(3);
  for (const int bits : {10, 12}) {
    for (const auto& [width, height] : {std::pair{3, 2}, std::pair{7, 5}, std::pair{1, 1}}) {
      std::vector<uint16_t> pixels(static_cast<size_t>(width * height));
      for (uint16_t& p : pixels) p = static_cast<uint16_t>(rng() & ((1u << bits) - 1u));
      const std::vector<uint8_t> wire = PackStreamBitByBit(pixels, bits);
      const WirePixelFormat format =
          bits == 10 ? WirePixelFormat::kMono10p : WirePixelFormat::kMono12p;
      ASSERT_EQ(wire.size(), WireImageBytes(format, width, height));
      EXPECT_EQ(Unpack(format, wire, width, height), pixels)
          << bits << " bits " << width << "x" << height;
    }
  }
}

TEST(PixelFormats, OutputStrideLeavesPaddingAlone) {
  std::vector<uint16_t> out(2 * 8, 0xBEEF);  // Two rows of 8 words for a 5-wide image.
  const std::vector<uint8_t> wire = {1, 0, 2, 0, 3, 0, 4, 0, 5, 0, 6, 0, 7, 0, 8, 0, 9, 0, 10, 0};
  ASSERT_TRUE(
      UnpackToMono16(WirePixelFormat::kMono16, wire.data(), wire.size(), 5, 2, out.data(), 16)
          .ok());
  EXPECT_EQ(out[0], 1);
  EXPECT_EQ(out[4], 5);
  EXPECT_EQ(out[5], 0xBEEF);
  EXPECT_EQ(out[8], 6);
  EXPECT_EQ(out[12], 10);
}

TEST(PixelFormats, NamesCodesAndSizes) {
  for (const WirePixelFormat f : AllWirePixelFormats()) {
    EXPECT_EQ(WirePixelFormatFromName(WirePixelFormatName(f)), f);
    EXPECT_EQ(WirePixelFormatFromCode(WirePixelFormatCode(f)), f);
  }
  // PFNC codes (GenICam PFNC 2.x): bits 16..23 hold the bits per pixel on the wire.
  EXPECT_EQ(WirePixelFormatCode(WirePixelFormat::kMono10p), 0x010A0046u);
  EXPECT_EQ(WirePixelFormatCode(WirePixelFormat::kMono12p), 0x010C0047u);
  for (const WirePixelFormat f : AllWirePixelFormats()) {
    EXPECT_EQ(static_cast<int>((WirePixelFormatCode(f) >> 16) & 0xFF), WireBitsPerPixel(f))
        << WirePixelFormatName(f);
  }
  EXPECT_FALSE(WirePixelFormatFromName("BayerRG8").has_value());
  EXPECT_FALSE(WirePixelFormatFromCode(0x02180014u).has_value());  // RGB8.
  EXPECT_EQ(WireImageBytes(WirePixelFormat::kMono10p, 1280, 1024), 1280u * 1024u * 10u / 8u);
  EXPECT_EQ(WireImageBytes(WirePixelFormat::kMono12Packed, 3, 1), 5u);
  EXPECT_TRUE(IsZeroCopy(WirePixelFormat::kMono12));
  EXPECT_FALSE(IsZeroCopy(WirePixelFormat::kMono12p));
}

TEST(PixelFormats, ShortBuffersAndBadStridesAreErrors) {
  std::vector<uint8_t> wire(4);
  std::vector<uint16_t> out(8);
  const Status short_buffer =
      UnpackToMono16(WirePixelFormat::kMono10p, wire.data(), wire.size(), 4, 1, out.data(), 8);
  EXPECT_FALSE(short_buffer.ok());
  EXPECT_NE(short_buffer.message().find("needs 5"), std::string::npos) << short_buffer.message();
  EXPECT_FALSE(
      UnpackToMono16(WirePixelFormat::kMono8, wire.data(), wire.size(), 4, 1, out.data(), 6).ok());
  EXPECT_FALSE(
      UnpackToMono16(WirePixelFormat::kMono8, wire.data(), wire.size(), 0, 1, out.data(), 8).ok());
}

}  // namespace
}  // namespace mocap::acquisition
