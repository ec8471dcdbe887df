// SPDX-License-Identifier: Apache-2.0
// The simulated camera's GVSP transmitter: one image block (leader, data packets, trailer; GigE
// Vision 2.x standard ids, not extended) sent over UDP from the camera's own address, paced by
// the inter-packet delay and thinned by a seeded packet-loss fault.
//
// Wire layout (GigE Vision 2.x, "GVSP"; every field big-endian):
//   header (8 bytes): status u16 (0), block id u16 (1..65535), packet format u8 (EI bit 7 = 0,
//     1 leader, 2 trailer, 3 data), packet id u24 (leader 0, data 1..N, trailer N + 1);
//   image leader (36 bytes): reserved u16, payload type u16 (0x0001 image), timestamp high and
//     low u32, pixel format u32, size x, size y, offset x, offset y u32, padding x, y u16;
//   data: payload bytes, packet_size - 36 per packet (20 IP + 8 UDP + 8 GVSP header), the last
//     one shorter;
//   image trailer (8 bytes): reserved u16, payload type u16, size y u32.
#pragma once

#include <atomic>
#include <cstddef>
#include <cstdint>
#include <string>

#include "core/status.h"
#include "firmware_sim/random.h"

namespace mocap::sim {

// IP + UDP + GVSP header bytes of every packet: GevSCPSPacketSize minus this is the data a
// payload packet carries.
inline constexpr int kGvspPacketOverhead = 36;

// One image block to send.
struct GvspImage {
  uint16_t block_id = 1;
  uint64_t timestamp_ticks = 0;
  uint32_t pixel_format = 0;
  uint32_t width = 0, height = 0, offset_x = 0, offset_y = 0;
  const uint8_t* payload = nullptr;
  size_t payload_bytes = 0;
};

struct GvspLink {
  uint32_t destination_ipv4 = 0;  // Host byte order (SCDA, 0xD18); must be in 127.0.0.0/8.
  uint16_t destination_port = 0;  // SCP host port (0xD00, low 16 bits); 0: the channel is closed.
  int packet_size = 1400;         // GevSCPSPacketSize (0xD04, low 16 bits), 100 … 65535.
  int64_t packet_delay_ns = 0;    // GevSCPD (0xD08) at 1 GHz ticks: least time between packets.
  double loss_probability = 0;    // Each packet (leader, data, trailer) dropped with it.
};

struct GvspSendResult {
  int packets = 0;  // Packets of the block (N + 2).
  int sent = 0;
  int dropped = 0;       // By the packet-loss fault.
  int errors = 0;        // sendmsg failures.
  bool aborted = false;  // `halt` became true before the trailer.
  int64_t first_ns = 0;  // CLOCK_MONOTONIC when the leader and the trailer left.
  int64_t last_ns = 0;
};

// Number of packets of a block of `payload_bytes` at `packet_size` (leader + data + trailer).
int GvspPacketCount(size_t payload_bytes, int packet_size);

class GvspSender {
 public:
  GvspSender() = default;
  ~GvspSender();
  GvspSender(const GvspSender&) = delete;
  GvspSender& operator=(const GvspSender&) = delete;

  // Binds a UDP socket to `source_address` (an ephemeral port), so the camera's packets come
  // from its own address. `camera` names the camera in errors.
  Status Open(const std::string& camera, const std::string& source_address);
  // Restarts the loss generator (deterministic per seed).
  void SeedLoss(uint64_t seed) { loss_rng_ = SplitMix64(seed); }

  // Sends one block; returns when the trailer has left (or `halt` turned true: the rest is not
  // sent). Errors: a destination outside 127.0.0.0/8 or port 0 send nothing (errors = packets).
  // Allocates nothing.
  GvspSendResult Send(const GvspImage& image, const GvspLink& link, const std::atomic<bool>& halt);

 private:
  bool SendPacket(const GvspLink& link, const uint8_t* header, size_t header_bytes,
                  const uint8_t* data, size_t data_bytes);

  int fd_ = -1;
  SplitMix64 loss_rng_{0};
};

}  // namespace mocap::sim
