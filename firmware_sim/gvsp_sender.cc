// SPDX-License-Identifier: Apache-2.0
#include "firmware_sim/gvsp_sender.h"

#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <sys/uio.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <ctime>

namespace mocap::sim {
namespace {

constexpr uint8_t kFormatLeader = 1;
constexpr uint8_t kFormatTrailer = 2;
constexpr uint8_t kFormatData = 3;
constexpr uint16_t kPayloadTypeImage = 0x0001;
constexpr size_t kHeaderBytes = 8;
constexpr size_t kLeaderBytes = kHeaderBytes + 36;
constexpr size_t kTrailerBytes = kHeaderBytes + 8;
int64_t MonotonicNs() {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
}

// Sleeps (never spins: on a 2-core machine a spinning sender starves the receiver) until
// `target_ns` on CLOCK_MONOTONIC. With the thread's timer slack at 1 ns the wake-up comes a few
// microseconds late, so gaps are at least the delay asked, a little more.
void WaitUntil(int64_t target_ns) {
  if (target_ns <= MonotonicNs()) return;
  timespec ts{};
  ts.tv_sec = static_cast<time_t>(target_ns / 1'000'000'000);
  ts.tv_nsec = static_cast<long>(target_ns % 1'000'000'000);
  while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, nullptr) == EINTR) {
  }
}

void Put16(uint8_t* p, uint16_t v) {
  p[0] = static_cast<uint8_t>(v >> 8);
  p[1] = static_cast<uint8_t>(v);
}

void Put32(uint8_t* p, uint32_t v) {
  p[0] = static_cast<uint8_t>(v >> 24);
  p[1] = static_cast<uint8_t>(v >> 16);
  p[2] = static_cast<uint8_t>(v >> 8);
  p[3] = static_cast<uint8_t>(v);
}

void PutHeader(uint8_t* p, uint16_t block_id, uint8_t format, uint32_t packet_id) {
  Put16(p, 0);  // Status: success.
  Put16(p + 2, block_id);
  Put32(p + 4, (static_cast<uint32_t>(format) << 24) | (packet_id & 0x00FFFFFFu));
}

size_t DataBytesPerPacket(int packet_size) {
  return static_cast<size_t>(packet_size - kGvspPacketOverhead);
}

}  // namespace

int GvspPacketCount(size_t payload_bytes, int packet_size) {
  const size_t per = DataBytesPerPacket(packet_size);
  return static_cast<int>((payload_bytes + per - 1) / per) + 2;
}

GvspSender::~GvspSender() {
  if (fd_ >= 0) close(fd_);
}

Status GvspSender::Open(const std::string& camera, const std::string& source_address) {
  if (fd_ >= 0) return Status::Ok();
  const int fd = socket(AF_INET, SOCK_DGRAM | SOCK_CLOEXEC, 0);
  if (fd < 0) {
    return Status::Error("gige camera " + camera + ": GVSP socket: " + std::strerror(errno));
  }
  // Room for a whole frame in flight (the kernel caps it at wmem_max).
  const int send_buffer = 8 << 20;
  setsockopt(fd, SOL_SOCKET, SO_SNDBUF, &send_buffer, sizeof(send_buffer));
  sockaddr_in in{};
  in.sin_family = AF_INET;
  in.sin_port = 0;
  if (inet_pton(AF_INET, source_address.c_str(), &in.sin_addr) != 1) {
    close(fd);
    return Status::Error("gige camera " + camera + ": bad address '" + source_address + "'");
  }
  sockaddr generic{};
  std::memcpy(&generic, &in, sizeof(in));
  if (bind(fd, &generic, sizeof(in)) != 0) {
    const int error = errno;
    close(fd);
    return Status::Error("gige camera " + camera + ": GVSP socket bind to " + source_address +
                         ": " + std::strerror(error));
  }
  fd_ = fd;
  return Status::Ok();
}

bool GvspSender::SendPacket(const GvspLink& link, const uint8_t* header, size_t header_bytes,
                            const uint8_t* data, size_t data_bytes) {
  sockaddr_in to{};
  to.sin_family = AF_INET;
  to.sin_port = htons(link.destination_port);
  to.sin_addr.s_addr = htonl(link.destination_ipv4);
  iovec iov[2];
  iov[0].iov_base = const_cast<uint8_t*>(header);
  iov[0].iov_len = header_bytes;
  iov[1].iov_base = const_cast<uint8_t*>(data);
  iov[1].iov_len = data_bytes;
  msghdr msg{};
  msg.msg_name = &to;
  msg.msg_namelen = sizeof(to);
  msg.msg_iov = iov;
  msg.msg_iovlen = data_bytes > 0 ? 2 : 1;
  ssize_t rc = 0;
  do {
    rc = sendmsg(fd_, &msg, 0);
  } while (rc < 0 && errno == EINTR);
  return rc >= 0;
}

GvspSendResult GvspSender::Send(const GvspImage& image, const GvspLink& link,
                                const std::atomic<bool>& halt) {
  GvspSendResult result;
  const int packet_size =
      link.packet_size < 100 ? 100 : (link.packet_size > 65535 ? 65535 : link.packet_size);
  const size_t per = DataBytesPerPacket(packet_size);
  const int num_data = static_cast<int>((image.payload_bytes + per - 1) / per);
  result.packets = num_data + 2;
  // Network safety: only loopback destinations, and only an open channel.
  if (fd_ < 0 || (link.destination_ipv4 >> 24) != 127 || link.destination_port == 0) {
    result.errors = result.packets;
    return result;
  }
  uint8_t leader[kLeaderBytes];
  PutHeader(leader, image.block_id, kFormatLeader, 0);
  uint8_t* l = leader + kHeaderBytes;
  Put16(l, 0);
  Put16(l + 2, kPayloadTypeImage);
  Put32(l + 4, static_cast<uint32_t>(image.timestamp_ticks >> 32));
  Put32(l + 8, static_cast<uint32_t>(image.timestamp_ticks & 0xFFFFFFFFu));
  Put32(l + 12, image.pixel_format);
  Put32(l + 16, image.width);
  Put32(l + 20, image.height);
  Put32(l + 24, image.offset_x);
  Put32(l + 28, image.offset_y);
  Put16(l + 32, 0);
  Put16(l + 34, 0);
  uint8_t header[kHeaderBytes];
  uint8_t trailer[kTrailerBytes];
  PutHeader(trailer, image.block_id, kFormatTrailer, static_cast<uint32_t>(num_data + 1));
  Put16(trailer + kHeaderBytes, 0);
  Put16(trailer + kHeaderBytes + 2, kPayloadTypeImage);
  Put32(trailer + kHeaderBytes + 4, image.height);

  int64_t next_ns = MonotonicNs();
  for (int id = 0; id <= num_data + 1; ++id) {
    if (halt.load(std::memory_order_relaxed)) {
      result.aborted = true;
      return result;
    }
    if (id > 0 && link.packet_delay_ns > 0) WaitUntil(next_ns);
    const int64_t start = MonotonicNs();
    if (id == 0) result.first_ns = start;
    next_ns = start + link.packet_delay_ns;
    if (link.loss_probability > 0 && loss_rng_.Uniform() < link.loss_probability) {
      ++result.dropped;
      continue;
    }
    bool ok = false;
    if (id == 0) {
      ok = SendPacket(link, leader, sizeof(leader), nullptr, 0);
    } else if (id <= num_data) {
      const size_t offset = static_cast<size_t>(id - 1) * per;
      const size_t bytes = offset + per <= image.payload_bytes ? per : image.payload_bytes - offset;
      PutHeader(header, image.block_id, kFormatData, static_cast<uint32_t>(id));
      ok = SendPacket(link, header, sizeof(header), image.payload + offset, bytes);
    } else {
      ok = SendPacket(link, trailer, sizeof(trailer), nullptr, 0);
    }
    if (ok) {
      ++result.sent;
    } else {
      ++result.errors;
    }
  }
  result.last_ns = MonotonicNs();
  return result;
}

}  // namespace mocap::sim
