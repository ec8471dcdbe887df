// SPDX-License-Identifier: Apache-2.0
// Small helpers shared by acquisition's implementation files and its backends (firmware_sim's
// included): bounded condition-variable timeouts, the host steady clock, name lists.
#pragma once

#include <algorithm>
#include <chrono>
#include <string>

#include "core/types.h"

namespace mocap::acquisition {

// condition_variable::wait_for adds the timeout to now(); an "infinite" INT64_MAX would
// overflow, so waits are capped at a day (and negative ones are zero).
inline std::chrono::nanoseconds ClampTimeout(TimeNs timeout_ns) {
  constexpr TimeNs kMaxWaitNs = 86'400'000'000'000;
  return std::chrono::nanoseconds(std::clamp<TimeNs>(timeout_ns, 0, kMaxWaitNs));
}

// The host steady clock in nanoseconds (Frame::host_receive_ns).
inline TimeNs SteadyNowNs() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(
             std::chrono::steady_clock::now().time_since_epoch())
      .count();
}

// "a, b, c" from any range of strings, for the "(known: ...)" part of error messages.
template <typename Names>
std::string JoinNames(const Names& names) {
  std::string joined;
  for (const auto& name : names) {
    if (!joined.empty()) joined += ", ";
    joined += name;
  }
  return joined;
}

}  // namespace mocap::acquisition
