// SPDX-License-Identifier: Apache-2.0
// The monochrome pixel formats machine-vision cameras send (GenICam PFNC names and codes) and
// their conversion to what the marker detector reads: Mono8 as it is, and 10/12/16-bit data as
// little-endian 16-bit words (PixelFormat::kMono16 with DetectorOptions::mono16_bits). Mono8,
// Mono10, Mono12 and Mono16 arrive in that layout already and are handed over without a copy;
// the packed formats are unpacked row by row into a buffer of the caller's.
//
// Layouts (GenICam Pixel Format Naming Convention 2.x, and GigE Vision 2.x for the "Packed"):
//   Mono10, Mono12, Mono16: one 16-bit little-endian word per pixel, value in the low bits.
//   Mono10p: the pixels' bits as one little-endian bit stream, 10 bits each (4 pixels in 5
//     bytes), pixel 0 in the lowest bits of byte 0.
//   Mono12p: the same with 12 bits (2 pixels in 3 bytes).
//   Mono10Packed (GigE Vision): 2 pixels in 3 bytes; byte 0 = pixel 0 bits 9..2, byte 1 bits
//     1..0 = pixel 0 bits 1..0 and bits 5..4 = pixel 1 bits 1..0, byte 2 = pixel 1 bits 9..2.
//   Mono12Packed (GigE Vision): 2 pixels in 3 bytes; byte 0 = pixel 0 bits 11..4, byte 1 low
//     nibble = pixel 0 bits 3..0 and high nibble = pixel 1 bits 3..0, byte 2 = pixel 1 bits
//     11..4.
// Packed rows are not padded: a row of a packed format whose width does not fill whole groups
// continues the bit stream into the next row (PFNC), so the image is unpacked as one stream.
#pragma once

#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "core/status.h"
#include "core/types.h"

namespace mocap::acquisition {

enum class WirePixelFormat : uint8_t {
  kMono8,
  kMono10,
  kMono12,
  kMono16,
  kMono10p,
  kMono12p,
  kMono10Packed,
  kMono12Packed,
};

// Every format above, in declaration order.
const std::vector<WirePixelFormat>& AllWirePixelFormats();

// The GenICam name ("Mono10p") and PFNC code (0x010A0046) of a format.
std::string_view WirePixelFormatName(WirePixelFormat format);
uint32_t WirePixelFormatCode(WirePixelFormat format);
// The format of a GenICam name or PFNC code; nullopt for one we do not read (colour, Bayer…).
std::optional<WirePixelFormat> WirePixelFormatFromName(std::string_view name);
std::optional<WirePixelFormat> WirePixelFormatFromCode(uint32_t code);

// Significant bits of a pixel (8, 10, 12 or 16).
int SignificantBits(WirePixelFormat format);
// Bits one pixel occupies on the wire (8, 10, 12 or 16).
int WireBitsPerPixel(WirePixelFormat format);
// Bytes of a whole width x height image on the wire (packed streams rounded up to a byte).
size_t WireImageBytes(WirePixelFormat format, int width, int height);
// True when the detector reads the wire bytes as they are (Mono8 and the unpacked 16-bit words).
bool IsZeroCopy(WirePixelFormat format);
// What the detector reads for this format: kMono8 for Mono8, kMono16 otherwise.
PixelFormat DetectorPixelFormat(WirePixelFormat format);

// Unpacks a packed image (`wire`, WireImageBytes(format, width, height) bytes or more) into
// 16-bit words, `out_stride_bytes` per row (at least 2 * width). Also accepts the unpacked
// formats (copies, masking bits above the significant ones) and Mono8 (widens). Errors: a
// buffer shorter than the image, a stride too small, a non-positive size.
Status UnpackToMono16(WirePixelFormat format, const uint8_t* wire, size_t wire_bytes, int width,
                      int height, uint16_t* out, int out_stride_bytes);

}  // namespace mocap::acquisition
