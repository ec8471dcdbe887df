// SPDX-License-Identifier: Apache-2.0
// The simulated studio over the wire: `mocap demo --over-gige` serves each simulated world as
// GigE Vision cameras (firmware_sim/gige_camera.h) on loopback and captures it back through the
// `aravis` backend, as a studio's cameras would be captured, with a simulated sync unit pulsing
// their trigger line at the rig's rate.
#pragma once

#include <memory>

#include "acquisition/camera_backend.h"
#include "core/status.h"
#include "firmware_sim/sim_world.h"

namespace mocap::apps {

// Whether this process's simulated captures go through GigE Vision. Set once, by the demo, after
// it has entered its loopback-only network namespace and before any capture.
void SetStudioOverGige(bool over_gige);
bool StudioOverGige();

// The device settings every simulated GigE camera is opened with: Mono8, hardware trigger on
// Line0 (rising edge), strobe on Line1, 8000-byte packets (loopback carries jumbo frames).
acquisition::BackendOptions GigeStudioDeviceSettings();

// The backend a simulated capture of `world` uses: the in-process `sim` backend, or, over GigE,
// `world` served as GigE Vision cameras and opened through `aravis`. There, once every opened
// camera has started, the sync unit fires world.num_frames() pulses at world.fps(); camera i's
// n-th frame is world frame n, and a camera ends (kEndOfStream) when the pulses are over and its
// frames have arrived (or 0.5 s after the last pulse: what is missing then was lost). Cameras are
// configured at the world's exposure and 0 dB, so their images are the world's.
StatusOr<std::unique_ptr<acquisition::CameraBackend>> MakeStudioBackend(
    std::shared_ptr<const sim::SimWorld> world);

}  // namespace mocap::apps
