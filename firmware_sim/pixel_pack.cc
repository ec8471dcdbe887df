// SPDX-License-Identifier: Apache-2.0
#include "firmware_sim/pixel_pack.h"

namespace mocap::sim {

std::optional<MonoFormat> MonoFormatOf(uint32_t pfnc) {
  switch (pfnc) {
    case kPfncMono8:
      return MonoFormat{pfnc, 8, 8, false};
    case kPfncMono10:
      return MonoFormat{pfnc, 10, 16, false};
    case kPfncMono12:
      return MonoFormat{pfnc, 12, 16, false};
    case kPfncMono16:
      return MonoFormat{pfnc, 16, 16, false};
    case kPfncMono10p:
      return MonoFormat{pfnc, 10, 10, true};
    case kPfncMono12p:
      return MonoFormat{pfnc, 12, 12, true};
    default:
      return std::nullopt;
  }
}

size_t MonoPayloadBytes(const MonoFormat& format, int width, int height) {
  if (width <= 0 || height <= 0) return 0;
  return static_cast<size_t>(width) * static_cast<size_t>(height) *
         static_cast<size_t>(format.wire_bits) / 8;
}

MonoPacker::MonoPacker(const MonoFormat& format, uint8_t* out, size_t capacity_bytes)
    : format_(format),
      out_(out),
      capacity_(capacity_bytes),
      mask_(static_cast<uint16_t>(
          format.significant_bits >= 16 ? 0xFFFF : (1u << format.significant_bits) - 1u)) {}

void MonoPacker::PutRow(const uint16_t* values, int count) {
  if (count <= 0) return;
  const size_t n = static_cast<size_t>(count);
  if (!format_.packed && format_.wire_bits == 8) {
    const size_t take = written_ + n <= capacity_ ? n : capacity_ - written_;
    for (size_t i = 0; i < take; ++i) out_[written_ + i] = static_cast<uint8_t>(values[i]);
    written_ += take;
    return;
  }
  if (!format_.packed) {  // 16-bit little-endian words.
    for (size_t i = 0; i < n && written_ + 2 <= capacity_; ++i) {
      const uint16_t v = static_cast<uint16_t>(values[i] & mask_);
      out_[written_] = static_cast<uint8_t>(v & 0xFF);
      out_[written_ + 1] = static_cast<uint8_t>(v >> 8);
      written_ += 2;
    }
    return;
  }
  const int bits = format_.wire_bits;
  for (size_t i = 0; i < n; ++i) {
    bits_ |= static_cast<uint64_t>(values[i] & mask_) << num_bits_;
    num_bits_ += bits;
    while (num_bits_ >= 8) {
      if (written_ < capacity_) out_[written_++] = static_cast<uint8_t>(bits_ & 0xFF);
      bits_ >>= 8;
      num_bits_ -= 8;
    }
  }
}

size_t MonoPacker::Finish() {
  if (num_bits_ > 0 && written_ < capacity_) {
    out_[written_++] = static_cast<uint8_t>(bits_ & 0xFF);
  }
  bits_ = 0;
  num_bits_ = 0;
  return written_;
}

}  // namespace mocap::sim
