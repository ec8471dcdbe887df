// SPDX-License-Identifier: Apache-2.0
// CaptureSession: runs a set of opened cameras as one rig. One worker thread per camera waits
// for frames, detects marker centroids and hands them to the FrameSetAssembler; the caller
// pulls synchronized frame sets. Live capture and offline playback share this code path.
#pragma once

#include <atomic>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "acquisition/camera_backend.h"
#include "acquisition/frame_set_assembler.h"
#include "acquisition/marker_detector.h"
#include "acquisition/static_mask.h"
#include "core/status.h"
#include "core/types.h"

namespace mocap::acquisition {

struct CaptureSessionOptions {
  CameraSettings camera;     // Applied to every camera.
  DetectorOptions detector;  // Applied to every camera (per-camera thresholds: later).
  double fps = 120.0;        // Nominal rig rate, for the assembler.
  double tolerance_fraction = 0.4;
  int max_pending_sets = 8;
  TimeNs wait_timeout_ns = 200'000'000;  // Worker wake-up period while a camera is silent.
  // Static-reflection masks, masks[i] for camera i (StaticMask::Apply after detection). Empty
  // = no masks; otherwise one per camera, each either empty (that camera unmasked) or of the
  // camera's image size.
  std::vector<StaticMask> masks;

  Status Check() const;
};

struct CameraRunStats {
  std::string name;
  CameraStats camera;
  int64_t frames_detected = 0;
  int64_t centroids = 0;         // Delivered to the assembler (after the mask).
  int64_t masked_centroids = 0;  // Dropped because their centre pixel was masked.
  double detect_seconds = 0.0;   // Thread CPU spent in the detector.
  std::string error;             // Set when the camera failed during the run.
  // What the device took of its settings (read back after Configure) and the lines that say
  // where that differs from what was asked (Camera::applied_settings, configuration_warnings).
  std::map<std::string, std::string> applied_settings;
  std::vector<std::string> configuration_warnings;
};

class CaptureSession {
 public:
  // Takes ownership of the cameras; camera i becomes CameraId i of the frame sets. Configures
  // and starts every camera; a camera that fails to start gives an error naming it.
  static StatusOr<std::unique_ptr<CaptureSession>> Start(
      std::vector<std::unique_ptr<Camera>> cameras, const CaptureSessionOptions& options);
  ~CaptureSession();

  // The next frame set in time order; false on timeout or once every camera has ended and
  // every set was delivered (check Finished()).
  bool Next(TimeNs timeout_ns, FrameSet2D* out);
  bool Finished() const;
  // Stops the cameras and joins the workers (idempotent).
  void Stop();

  int num_cameras() const { return static_cast<int>(cameras_.size()); }
  std::vector<CameraRunStats> camera_stats() const;
  AssemblerStats assembler_stats() const { return assembler_->stats(); }

 private:
  CaptureSession(std::vector<std::unique_ptr<Camera>> cameras,
                 const CaptureSessionOptions& options);
  void Worker(int camera_index);

  CaptureSessionOptions options_;
  std::vector<std::unique_ptr<Camera>> cameras_;
  std::unique_ptr<FrameSetAssembler> assembler_;
  std::vector<std::thread> workers_;
  mutable std::mutex stats_mutex_;
  std::vector<CameraRunStats> stats_;  // Guarded by stats_mutex_ (worker i writes entry i).
  std::atomic<bool> stopping_{false};
  std::atomic<int> running_workers_{0};
};

}  // namespace mocap::acquisition
