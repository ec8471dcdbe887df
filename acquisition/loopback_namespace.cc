// SPDX-License-Identifier: Apache-2.0
#include "acquisition/loopback_namespace.h"

#include <arpa/inet.h>
#include <ifaddrs.h>
#include <net/if.h>
#include <netinet/in.h>
#include <sched.h>
#include <sys/ioctl.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <fstream>
#include <set>
#include <string>

namespace mocap::acquisition {
namespace {

std::string Errno(const std::string& what) { return what + ": " + std::strerror(errno); }

int ThreadCount() {
  std::ifstream status("/proc/self/status");
  std::string line;
  while (std::getline(status, line)) {
    if (line.rfind("Threads:", 0) == 0) return std::stoi(line.substr(8));
  }
  return -1;
}

// The addresses of lo now.
std::set<std::string> LoAddresses() {
  std::set<std::string> out;
  ifaddrs* list = nullptr;
  if (getifaddrs(&list) != 0) return out;
  for (ifaddrs* a = list; a != nullptr; a = a->ifa_next) {
    if (a->ifa_addr == nullptr || a->ifa_addr->sa_family != AF_INET) continue;
    if ((a->ifa_flags & IFF_LOOPBACK) == 0) continue;
    char text[INET_ADDRSTRLEN] = {};
    const auto* in = reinterpret_cast<const sockaddr_in*>(a->ifa_addr);
    inet_ntop(AF_INET, &in->sin_addr, text, sizeof(text));
    out.insert(text);
  }
  freeifaddrs(list);
  return out;
}

class Socket {
 public:
  Socket() : fd_(socket(AF_INET, SOCK_DGRAM | SOCK_CLOEXEC, 0)) {}
  ~Socket() {
    if (fd_ >= 0) close(fd_);
  }
  Socket(const Socket&) = delete;
  Socket& operator=(const Socket&) = delete;
  int fd() const { return fd_; }

 private:
  int fd_;
};

}  // namespace

std::string LoopbackAddress(int n) { return "127.0.0." + std::to_string(n + 1); }

Status EnterLoopbackNamespace(int num_addresses) {
  if (num_addresses < 1 || num_addresses > 254) {
    return Status::Error("loopback namespace: the number of addresses must be in 1..254, got " +
                         std::to_string(num_addresses));
  }
  static bool entered = false;
  if (!entered) {
    const int threads = ThreadCount();
    if (threads != 1) {
      return Status::Error("loopback namespace: the process has " + std::to_string(threads) +
                           " threads; enter the namespace before starting any");
    }
    if (unshare(CLONE_NEWNET) != 0) {
      return Status::Error(
          Errno("loopback namespace: unshare(CLONE_NEWNET) failed (needs root or "
                "CAP_SYS_ADMIN)"));
    }
    entered = true;
  }
  Socket s;
  if (s.fd() < 0) return Status::Error(Errno("loopback namespace: socket"));
  ifreq lo{};
  std::memcpy(lo.ifr_name, "lo", 3);
  if (ioctl(s.fd(), SIOCGIFFLAGS, &lo) != 0) {
    return Status::Error(Errno("loopback namespace: SIOCGIFFLAGS lo"));
  }
  if ((lo.ifr_flags & IFF_UP) == 0) {
    lo.ifr_flags = static_cast<short>(lo.ifr_flags | IFF_UP | IFF_RUNNING);
    if (ioctl(s.fd(), SIOCSIFFLAGS, &lo) != 0) {
      return Status::Error(Errno("loopback namespace: bringing lo up"));
    }
  }
  const std::set<std::string> present = LoAddresses();
  for (int n = 1; n < num_addresses; ++n) {
    const std::string address = LoopbackAddress(n);
    if (present.count(address) != 0) continue;
    ifreq alias{};
    const std::string label = "lo:" + std::to_string(n + 1);
    std::memcpy(alias.ifr_name, label.c_str(), std::min<size_t>(label.size(), IFNAMSIZ - 1));
    sockaddr_in in{};
    in.sin_family = AF_INET;
    inet_pton(AF_INET, address.c_str(), &in.sin_addr);
    std::memcpy(&alias.ifr_addr, &in, sizeof(in));
    if (ioctl(s.fd(), SIOCSIFADDR, &alias) != 0) {
      return Status::Error(Errno("loopback namespace: adding " + address + " to lo"));
    }
    sockaddr_in mask{};
    mask.sin_family = AF_INET;
    inet_pton(AF_INET, "255.0.0.0", &mask.sin_addr);
    std::memcpy(&alias.ifr_netmask, &mask, sizeof(mask));
    if (ioctl(s.fd(), SIOCSIFNETMASK, &alias) != 0) {
      return Status::Error(Errno("loopback namespace: netmask of " + address));
    }
  }
  return CheckLoopbackOnly();
}

std::vector<std::string> UpInterfaceAddresses() {
  std::vector<std::string> out;
  ifaddrs* list = nullptr;
  if (getifaddrs(&list) != 0) return out;
  for (ifaddrs* a = list; a != nullptr; a = a->ifa_next) {
    if (a->ifa_addr == nullptr || a->ifa_addr->sa_family != AF_INET) continue;
    if ((a->ifa_flags & IFF_UP) == 0) continue;
    char text[INET_ADDRSTRLEN] = {};
    const auto* in = reinterpret_cast<const sockaddr_in*>(a->ifa_addr);
    inet_ntop(AF_INET, &in->sin_addr, text, sizeof(text));
    out.push_back(std::string(a->ifa_name) + "=" + text);
  }
  freeifaddrs(list);
  return out;
}

Status CheckLoopbackOnly() {
  ifaddrs* list = nullptr;
  if (getifaddrs(&list) != 0) return Status::Error(Errno("getifaddrs"));
  std::string other;
  for (ifaddrs* a = list; a != nullptr && other.empty(); a = a->ifa_next) {
    if ((a->ifa_flags & IFF_UP) == 0 || (a->ifa_flags & IFF_LOOPBACK) != 0) continue;
    other = a->ifa_name;
  }
  freeifaddrs(list);
  if (!other.empty()) {
    return Status::Error("network interface '" + other +
                         "' is up: this must run in a loopback-only network namespace "
                         "(unshare -n, then ip link set lo up)");
  }
  return Status::Ok();
}

}  // namespace mocap::acquisition
