// SPDX-License-Identifier: Apache-2.0
// firmware_sim as GigE Vision cameras on the wire: each simulated camera of a SimWorld is served
// on its own loopback address, its control channel (GVCP) by libaravis's ArvGvFakeCamera with
// our GenICam description (data/genicam/mocap_sim_camera.xml), its stream (GVSP) by our own
// sender, on time: free run at exact multiples of the period, one frame per trigger within
// microseconds of it, packets paced by GevSCPD. The registers the simulated firmware honours:
// the frames are the world's rendered images in the pixel format asked,
// exposure and gain change the markers' brightness, trigger mode waits for a trigger, PTP status
// moves from Initializing to Slave, and fault switches drop packets, stall or unplug a camera.
// docs/cameras.md ("The simulated GigE Vision cameras") describes the features and registers.
//
// Must run in a loopback-only network namespace (acquisition/loopback_namespace.h) with the
// addresses of the cameras on lo; Start() checks both.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "core/status.h"
#include "core/types.h"
#include "firmware_sim/sim_world.h"

namespace mocap::sim {

struct GigeCameraOptions {
  // Camera i is served on acquisition::LoopbackAddress(first_address + i): 127.0.0.2, … by
  // default (127.0.0.1 is the host's own).
  int first_address = 1;
  // Serve the first num_cameras cameras of the world (0: all of them).
  int num_cameras = 0;
  // Serial numbers "<prefix>NN" (SIM00, SIM01, …); user ids are the world's camera names.
  std::string serial_prefix = "SIM";
  // How often the firmware looks for a TriggerSoftware write while in trigger mode (Hz; a
  // line trigger wakes the camera at once).
  double trigger_poll_hz = 2000;
  // Seconds PTP takes from PtpEnable to Slave (Initializing, Listening, Uncalibrated, Slave).
  double ptp_lock_seconds = 1.5;
  // The GenICam description served; empty: FindDataFile("genicam/mocap_sim_camera.xml").
  std::string genicam_path;

  Status Check() const;
};

// A camera's stream counters since Start (all runs of its stream).
struct GigeStreamStats {
  int64_t frames_sent = 0;       // Frames whose trailer left (packet-loss drops included).
  int64_t frames_skipped = 0;    // Free-run deadlines missed (render + send overran the period).
  int64_t trigger_overlaps = 0;  // Triggers lost because the previous frame was not done.
  int64_t packets_sent = 0;
  int64_t packets_dropped = 0;  // By SetPacketLoss.
  int64_t send_errors = 0;      // Packets not sent: closed channel, non-loopback destination.
  // World render of a frame's scene (done ahead, while the camera waits for its deadline or
  // trigger), and the readout (crop, bin, scale, pack; whatever render was not done ahead)
  // between the exposure start and the first packet.
  double max_render_ms = 0;
  double last_readout_ms = 0;
  double max_readout_ms = 0;
  double last_wire_ms = 0;  // Leader to trailer of the last frame (the pacing shows here).
};

class GigeCameraServer {
 public:
  // Serves the cameras of `world` (kept alive by the server; options.num_cameras of them). Errors:
  // not in a loopback-only namespace, an address missing on lo or already in use, the GenICam file
  // not found.
  static StatusOr<std::unique_ptr<GigeCameraServer>> Start(std::shared_ptr<const SimWorld> world,
                                                           const GigeCameraOptions& options);
  ~GigeCameraServer();  // Stops every camera.
  GigeCameraServer(const GigeCameraServer&) = delete;
  GigeCameraServer& operator=(const GigeCameraServer&) = delete;

  int num_cameras() const;
  const SimWorld& world() const;
  std::string Address(int camera) const;  // "127.0.0.2"
  std::string Serial(int camera) const;   // "SIM00"
  std::string UserId(int camera) const;   // The world camera's name (at most 15 characters).
  std::string Mac(int camera) const;      // Locally administered: "02:6d:63:00:00:NN".

  // Fault switches. Packet loss: each GVSP packet of the camera is dropped with this
  // probability (0 … 1; the camera's own generator is re-seeded from the world's seed, the
  // camera and the number of calls, so a run is reproducible). Stalled: the camera neither
  // answers GVCP nor sends frames until released (its controller's heartbeat then times out);
  // frames stop at once, GVCP within the fake camera's 100 ms idle poll (SetStalled(true)
  // returns when it holds, at most 0.5 s). Unplug: the
  // camera is gone from the network; Replug brings it back with the feature registers it had
  // (not the controller or the stream destination: a client must open it again, as after a
  // power cycle). No PTP master: the camera's PTP never gets past Listening (also the register
  // SimPtpNoMaster).
  void SetPacketLoss(int camera, double probability);
  void SetStalled(int camera, bool stalled);
  void Unplug(int camera);
  Status Replug(int camera);
  void SetPtpNoMaster(int camera, bool no_master);

  // The sync unit's pulse on Line0: every camera in TriggerMode On with TriggerSource Line0
  // (rising or falling edge alike) exposes one frame. Pulses are counted from the server's
  // start: every camera's frame of pulse p is world frame p (mod the take's length) with block
  // id p + 1, whenever its acquisition started, so the cameras agree on the instant.
  void FireLineTrigger();

  // Frames the camera has sent since Start (all runs of its stream).
  int64_t frames_sent(int camera) const;
  // Triggers the camera lost since Start because they came while it was still producing the
  // previous frame (a sensor's "trigger overlap"; also SimTriggerOverlapCount per acquisition).
  int64_t trigger_overlaps(int camera) const;
  GigeStreamStats stream_stats(int camera) const;

 private:
  GigeCameraServer() = default;
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace mocap::sim
