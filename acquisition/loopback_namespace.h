// SPDX-License-Identifier: Apache-2.0
// A loopback-only network for simulated GigE Vision cameras: the process moves into a network
// namespace of its own (unshare(CLONE_NEWNET), needs root or CAP_SYS_ADMIN) whose only interface
// is `lo`, brought up with the addresses 127.0.0.1 .. 127.0.0.N. Nothing sent from there can
// reach a real network, so Aravis's discovery broadcasts and the simulated cameras' streams stay
// on this machine. Tests, `mocap sim cameras` and `mocap demo --over-gige` call it before they
// start any thread (a namespace is per thread: threads started earlier stay outside).
#pragma once

#include <string>
#include <vector>

#include "core/status.h"

namespace mocap::acquisition {

// Enters the namespace and adds 127.0.0.2 .. 127.0.0.`num_addresses` to lo (labels lo:2 …).
// Errors (one line, with the reason): not single-threaded, unshare refused (not root), an
// ioctl failed. Calling it again in a process already inside adds the missing addresses.
Status EnterLoopbackNamespace(int num_addresses);

// The IPv4 addresses of the interfaces that are up, as "name=address" (getifaddrs).
std::vector<std::string> UpInterfaceAddresses();

// Ok when every interface that is up is a loopback interface (the namespace above, or one made
// with `unshare -n`); otherwise an error naming the first other interface. Whatever starts
// Aravis discovery on a machine that must not broadcast checks this first.
Status CheckLoopbackOnly();

// The address of the n-th simulated camera's interface: "127.0.0.<n + 1>" (n from 0).
std::string LoopbackAddress(int n);

}  // namespace mocap::acquisition
