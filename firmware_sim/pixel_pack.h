// SPDX-License-Identifier: Apache-2.0
// The simulated camera's pixel output stage: monochrome pixel values (at the format's
// significant bits) written in the GenICam PFNC wire layout the client asked for. The camera's
// own implementation, written apart from acquisition/pixel_formats (the client's unpacker) so
// that each checks the other over the wire.
//
// Layouts (PFNC 2.x):
//   Mono8: one byte per pixel.
//   Mono10, Mono12, Mono16: one little-endian 16-bit word per pixel, value in the low bits.
//   Mono10p, Mono12p: one bit stream over the whole image, least significant bit first:
//     pixel i occupies stream bits [i * bits, (i + 1) * bits), bit b of the stream is bit
//     (b mod 8) of byte b / 8. Rows are not padded (a row continues the stream).
#pragma once

#include <cstddef>
#include <cstdint>
#include <optional>

namespace mocap::sim {

// PFNC codes of the formats the simulated camera produces.
inline constexpr uint32_t kPfncMono8 = 0x01080001;
inline constexpr uint32_t kPfncMono10 = 0x01100003;
inline constexpr uint32_t kPfncMono12 = 0x01100005;
inline constexpr uint32_t kPfncMono16 = 0x01100007;
inline constexpr uint32_t kPfncMono10p = 0x010A0046;
inline constexpr uint32_t kPfncMono12p = 0x010C0047;

struct MonoFormat {
  uint32_t pfnc = kPfncMono8;
  int significant_bits = 8;  // 8, 10, 12 or 16.
  int wire_bits = 8;         // Bits a pixel takes on the wire: 8, 16, 10 or 12.
  bool packed = false;       // A bit stream (Mono10p, Mono12p).
};

// The format of a PFNC code; nullopt for one the camera does not produce.
std::optional<MonoFormat> MonoFormatOf(uint32_t pfnc);

// Bytes of a width x height image as the camera's payload computation counts them
// (width * height * wire bits / 8, rounded down like the GigE Vision PayloadSize formula).
size_t MonoPayloadBytes(const MonoFormat& format, int width, int height);

// Writes rows of pixel values into a payload buffer, continuing a packed stream across rows.
// Values above the significant bits are masked. Never writes past `capacity_bytes`.
class MonoPacker {
 public:
  MonoPacker(const MonoFormat& format, uint8_t* out, size_t capacity_bytes);

  void PutRow(const uint16_t* values, int count);
  // Flushes the last partial byte of a packed stream (if it fits); returns the bytes written.
  size_t Finish();

 private:
  MonoFormat format_;
  uint8_t* out_;
  size_t capacity_;
  size_t written_ = 0;
  uint64_t bits_ = 0;  // Pending stream bits (packed formats), lowest first.
  int num_bits_ = 0;
  uint16_t mask_;
};

}  // namespace mocap::sim
