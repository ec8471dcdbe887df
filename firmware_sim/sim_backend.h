// SPDX-License-Identifier: Apache-2.0
// The `sim` camera backend: the simulated rig's cameras served through acquisition's
// CameraBackend interface, plus the SimWorldOptions <-> BackendOptions conversion.
#pragma once

#include <memory>

#include "acquisition/camera_backend.h"
#include "core/status.h"
#include "firmware_sim/sim_world.h"

namespace mocap::sim {

inline constexpr char kSimBackendName[] = "sim";

// Backend option keys (all optional; defaults are SimWorldOptions'): cameras, fps, seconds,
// scene, motion, marker_set, wand, floor_frame, seed, drop_probability, clock_offset_max_us,
// clock_jitter_us, realtime and empty_volume ("0"/"1"). An unknown key or a malformed value gives
// an error naming the key.
StatusOr<SimWorldOptions> SimWorldOptionsFromBackendOptions(
    const acquisition::BackendOptions& options);
acquisition::BackendOptions ToBackendOptions(const SimWorldOptions& options);

// Registers "sim": the factory builds a SimWorld from the options. Its cameras are listed as
// ids "0".."N-1" (names cam_i, 2048x1088 Mono8 by default); camera i delivers frame k of the
// take with frame_id = k, the simulated device timestamp, dropped frames skipped, and ends
// after the take's last frame. With realtime=1 frames are paced to the wall clock; otherwise
// they come as fast as the consumer takes them.
void RegisterSimBackend(acquisition::BackendRegistry& registry);

// The sim backend around an existing world (shared with whoever also wants its ground truth,
// such as the demo).
std::unique_ptr<acquisition::CameraBackend> MakeSimBackend(std::shared_ptr<const SimWorld> world);

}  // namespace mocap::sim
