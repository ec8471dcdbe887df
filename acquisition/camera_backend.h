// SPDX-License-Identifier: Apache-2.0
// The camera interface every backend implements (sim, files, Aravis, V4L2) and the registry
// that creates backends by name. Nothing outside a backend names its concrete type.
#pragma once

#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "core/status.h"
#include "core/types.h"

namespace mocap::acquisition {

// Backend options as key = value strings (from rig.toml or the command line), e.g. for the
// files backend {"root": "/takes/x/images", "fps": "120"}.
using BackendOptions = std::map<std::string, std::string>;

struct CameraInfo {
  std::string id;     // What OpenCamera() takes: an index, a serial, an IP, a folder name.
  std::string name;   // Human name, matched against calibration.toml's `name`.
  std::string model;  // Vendor / model string.
  int width = 0;
  int height = 0;
  PixelFormat format = PixelFormat::kMono8;
  // Significant bits of a kMono16 frame's words (10, 12 or 16); the detector scales its levels
  // by them (DetectorOptions::mono16_bits). 8 for Mono8.
  int significant_bits = 8;
  // What the device reports of itself where the backend knows it (vendor, serial, firmware,
  // link), for `mocap devices`.
  std::map<std::string, std::string> details = {};
};

struct CameraSettings {
  double fps = 120.0;
  double exposure_us = 1000.0;
  double gain_db = 0.0;
  // Depth of the delivery queue (frames in flight between the camera and its consumer).
  int queue_depth = 8;
  // When true the producer waits for a free buffer instead of dropping the frame (offline
  // playback, simulation faster than real time). Live hardware always drops when full.
  bool lossless = false;

  Status Check() const;
};

struct CameraStats {
  int64_t delivered = 0;          // Frames handed to the consumer.
  int64_t dropped_by_queue = 0;   // Frames lost because the consumer was too slow.
  int64_t dropped_by_device = 0;  // Gaps in the device's frame ids (lost on the wire / sensor).
  // Stream health of network cameras (0 where a backend has no such thing):
  int64_t incomplete = 0;       // Frames that arrived with packets missing: counted, not delivered.
  int64_t resent_packets = 0;   // Packets the host asked again and received.
  int64_t missing_packets = 0;  // Packets that never arrived.
  int64_t underruns = 0;        // Frames lost because the stream had no free buffer.
  int64_t disconnects = 0;      // Times the camera stopped answering (control lost, unplugged).
  int64_t reconnects = 0;       // Times it was opened again and rejoined.
  // Frames the camera's rate expected while it was away (between a disconnect and its rejoin).
  int64_t lost_while_disconnected = 0;
};

enum class WaitResult {
  kFrame,        // *frame is filled; release it with ReleaseFrame().
  kTimeout,      // Nothing arrived within the timeout; the camera may still be alive.
  kEndOfStream,  // A finite source (files, a simulated take) has no more frames.
  kError,        // The camera failed (unplugged, stream error); see last_error().
};

// One opened camera. Thread-compatible: one consumer thread calls WaitFrame/ReleaseFrame.
class Camera {
 public:
  virtual ~Camera() = default;
  virtual const CameraInfo& info() const = 0;
  virtual Status Configure(const CameraSettings& settings) = 0;
  virtual Status Start() = 0;
  virtual void Stop() = 0;
  // Waits up to timeout_ns for the next frame. The frame's pixels stay valid until
  // ReleaseFrame(frame) or Stop().
  virtual WaitResult WaitFrame(TimeNs timeout_ns, Frame* frame) = 0;
  virtual void ReleaseFrame(const Frame& frame) = 0;
  virtual CameraStats stats() const = 0;
  virtual std::string last_error() const = 0;
  // The settings the device actually took, read back after Configure() ("ExposureTime" ->
  // "500"), and one line per setting that differs from what was asked. Empty for backends
  // without device settings.
  virtual std::map<std::string, std::string> applied_settings() const { return {}; }
  virtual std::vector<std::string> configuration_warnings() const { return {}; }
};

// A camera that forwards every call to another it owns: decorators (a rig's exposure, a sync
// unit's pulse train) derive from it and override only what they change.
class ForwardingCamera : public Camera {
 public:
  explicit ForwardingCamera(std::unique_ptr<Camera> inner) : inner_(std::move(inner)) {}
  const CameraInfo& info() const override { return inner_->info(); }
  Status Configure(const CameraSettings& settings) override { return inner_->Configure(settings); }
  Status Start() override { return inner_->Start(); }
  void Stop() override { inner_->Stop(); }
  WaitResult WaitFrame(TimeNs timeout_ns, Frame* frame) override {
    return inner_->WaitFrame(timeout_ns, frame);
  }
  void ReleaseFrame(const Frame& frame) override { inner_->ReleaseFrame(frame); }
  CameraStats stats() const override { return inner_->stats(); }
  std::string last_error() const override { return inner_->last_error(); }
  std::map<std::string, std::string> applied_settings() const override {
    return inner_->applied_settings();
  }
  std::vector<std::string> configuration_warnings() const override {
    return inner_->configuration_warnings();
  }

 protected:
  Camera& inner() { return *inner_; }

 private:
  std::unique_ptr<Camera> inner_;
};

// A kind of camera source (one per backend name), which lists and opens its cameras.
class CameraBackend {
 public:
  virtual ~CameraBackend() = default;
  virtual std::string name() const = 0;
  virtual std::vector<CameraInfo> ListCameras() = 0;
  virtual StatusOr<std::unique_ptr<Camera>> OpenCamera(const std::string& id) = 0;
  // Opens a camera with its own device settings (rig.toml's [camera.settings] table: pixel
  // format, ROI, trigger line, packet size …). Backends without device settings refuse a
  // non-empty table, naming its first key.
  virtual StatusOr<std::unique_ptr<Camera>> OpenConfiguredCamera(
      const std::string& id, const BackendOptions& device_settings);
};

using BackendFactory =
    std::function<StatusOr<std::unique_ptr<CameraBackend>>(const BackendOptions& options)>;

class BackendRegistry {
 public:
  // The process-wide registry.
  static BackendRegistry& Global();

  // Registers (or replaces) a backend factory under `name`.
  void Register(const std::string& name, BackendFactory factory);
  bool Has(const std::string& name) const;
  std::vector<std::string> Names() const;
  // Creates a backend; an unknown name gives an error listing the known ones.
  StatusOr<std::unique_ptr<CameraBackend>> Create(const std::string& name,
                                                  const BackendOptions& options) const;

 private:
  std::map<std::string, BackendFactory> factories_;
};

// Registers the backends that live in acquisition itself ("files", "aravis").
void RegisterBuiltinBackends(BackendRegistry& registry);

// Option helpers shared by backends: a missing key gives `fallback`; a malformed value gives
// an error naming the key.
StatusOr<double> OptionDouble(const BackendOptions& options, const std::string& key,
                              double fallback);
StatusOr<int64_t> OptionInt(const BackendOptions& options, const std::string& key,
                            int64_t fallback);
std::string OptionString(const BackendOptions& options, const std::string& key,
                         const std::string& fallback);

}  // namespace mocap::acquisition
