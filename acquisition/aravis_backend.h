// SPDX-License-Identifier: Apache-2.0
// The `aravis` backend: GigE Vision and USB3 Vision cameras through libaravis 0.8. Nothing
// outside aravis_backend.cc names an Aravis type.
//
// A camera is opened by the id rig.toml gives: an IPv4 address (GigE: opened directly, by
// unicast, no discovery), or a serial number, user id, MAC address or "vendor-model-serial"
// (Aravis looks it up, which broadcasts a discovery on every interface). Each camera has one
// stream with its own pool of buffers; Mono8, Mono10, Mono12 and Mono16 frames are handed to
// the detector in the stream's buffer without a copy, the packed formats (Mono10p, Mono12p,
// Mono10Packed, Mono12Packed) are unpacked into a buffer of the camera's.
//
// Configuration is applied in this order and every value read back (what the camera took is
// what applied_settings() reports, with a warning where it differs from what was asked):
//   1. AcquisitionStop, TriggerMode Off (a camera keeps its state between sessions);
//   2. binning, pixel format, ROI (offsets to 0, size, then offsets);
//   3. exposure (µs), gain (dB);
//   4. the rig's sync: "trigger" -> TriggerSelector FrameStart, TriggerMode On, TriggerSource,
//      TriggerActivation; "ptp" and "free-run" -> AcquisitionFrameRate; "ptp" also PtpEnable
//      (or GevIEEE1588);
//   5. the strobe output (LineSelector, LineMode Output, LineSource ExposureActive);
//   6. GigE: packet size (negotiated, or the one given), inter-packet delay;
//   7. stream: buffer count, socket buffer, packet resend.
// Start() waits, with sync "ptp", until the camera reports Slave (or Master) and says which
// state it is stuck in otherwise. Frames carry the device's timestamp (trigger, ptp) or, in
// free run, where the cameras share no clock, the host's receive time, on which they are then
// assembled (report.json's acquisition.set_spread_us says how far apart a set's stamps are).
//
// Device settings (rig.toml [camera.settings], all optional):
//   pixel_format        Mono8 | Mono10 | Mono12 | Mono16 | Mono10p | Mono12p | Mono10Packed |
//                       Mono12Packed (default Mono8)
//   binning             1, 2, 4 (default 1)
//   offset_x, offset_y, width, height   ROI in pixels (0 = the whole sensor)
//   sync                trigger | ptp | free-run (default: the rig's; set by the pipeline)
//   trigger_source      Line0 … | Software (default Line0)
//   trigger_activation  RisingEdge | FallingEdge (default RisingEdge)
//   strobe_line         the output line for the IR ring (default Line1; "none" leaves lines)
//   packet_size         bytes, or auto (default auto: the largest that passes)
//   packet_delay_ns     inter-packet delay (default 0; raise it when N cameras share a link)
//   stream_buffers      2..256 (default 16)
//   socket_buffer_bytes bytes, or auto (default auto: one frame)
//   packet_resend       true | false (default true)
//   ptp_timeout_s       seconds to wait for PTP lock (default 10)
//   reconnect_interval_s  how often a camera that stopped answering is tried again (default 1)
#pragma once

#include <string>

#include "acquisition/camera_backend.h"
#include "core/status.h"

namespace mocap::acquisition {

inline constexpr char kAravisBackendName[] = "aravis";

// The device settings above, parsed and checked.
struct AravisDeviceSettings {
  std::string pixel_format = "Mono8";
  int binning = 1;
  int offset_x = 0;
  int offset_y = 0;
  int width = 0;
  int height = 0;
  std::string sync = "trigger";
  std::string trigger_source = "Line0";
  std::string trigger_activation = "RisingEdge";
  std::string strobe_line = "Line1";
  int packet_size = 0;  // 0 = auto.
  int64_t packet_delay_ns = 0;
  int stream_buffers = 16;
  int socket_buffer_bytes = 0;  // 0 = auto.
  bool packet_resend = true;
  double ptp_timeout_s = 10;
  double reconnect_interval_s = 1;

  Status Check() const;
};

// Parses [camera.settings]; an unknown key or a malformed value is an error naming it.
StatusOr<AravisDeviceSettings> ParseAravisDeviceSettings(const BackendOptions& options);

// Registers "aravis". Backend options: none yet (discovery uses every interface Aravis sees).
void RegisterAravisBackend(BackendRegistry& registry);

// Releases Aravis's process-wide state (interfaces, caches); call once at exit, after every
// camera is closed. Harmless when Aravis was never used.
void ShutdownAravis();

}  // namespace mocap::acquisition
