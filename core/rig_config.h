// SPDX-License-Identifier: Apache-2.0
// rig.toml: the cameras of a rig (backend, device, exposure, gain, threshold, mask, nominal
// lens), its frame rate, sync mode, the network interfaces discovery may use and, optionally,
// the capture volume.
#pragma once

#include <map>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Geometry>

#include "core/camera.h"
#include "core/status.h"

namespace mocap {

enum class SyncMode { kTrigger, kPtp, kFreeRun };
const char* SyncModeName(SyncMode mode);  // "trigger", "ptp", "free-run"

struct RigCameraConfig {
  std::string name;             // Unique; the calibration's camera of the same name.
  std::string backend = "sim";  // A registered backend: sim, files, aravis, v4l2.
  std::string id;               // Device id or address within the backend ("" = by order).
  double exposure_us = 500;
  double gain_db = 0;
  int threshold = 40;  // Detector threshold, Mono8 grey levels.
  // Static-reflection mask (PGM, non-zero = masked) relative to the rig.toml folder; "" = none.
  std::string mask;
  // Nominal lens, the starting point of the wand calibration: image size, focal length (px;
  // the lens's focal length over the pixel pitch), principal point (default: image centre)
  // and distortion (default none).
  int width = 0;
  int height = 0;
  double focal_px = 0;
  double cx_px = -1;  // < 0: (width - 1) / 2.
  double cy_px = -1;  // < 0: (height - 1) / 2.
  Distortion distortion;
  // The backend's own device settings ([camera.settings] table: pixel format, ROI, trigger
  // line, packet size … for "aravis"; see that backend), as text. The backend checks them.
  std::map<std::string, std::string> settings;

  // The nominal intrinsics above as the camera model's Intrinsics.
  Intrinsics NominalIntrinsics() const;
};

struct RigConfig {
  std::string name;
  double rate_hz = 120;
  SyncMode sync = SyncMode::kTrigger;
  // Interfaces camera discovery may use ("lo" only on test machines).
  std::vector<std::string> discovery_interfaces;
  std::vector<RigCameraConfig> cameras;
  // The capture volume, an axis-aligned box in the calibration's world frame (mm), when the
  // studio gives one ([volume] table); points outside it are rejected. Unset (the usual case):
  // the reconstruction derives the volume from the calibrated cameras (ReconstructorOptions).
  // A box only makes sense in a known world frame (the floor frame after `calibrate floor`).
  std::optional<Eigen::AlignedBox3d> volume_world_mm;
  // Folder of the rig.toml this came from ("" when built in memory); relative paths (masks)
  // are taken from here.
  std::string folder;

  // Unique non-empty names, positive rate, sizes and focal lengths, thresholds in 0..254, a
  // volume (when given) with min below max on every axis.
  Status Check() const;
  // Index of the camera with this name, -1 when none has it.
  int IndexOf(const std::string& name) const;
  // A camera's mask path resolved against `folder` ("" when it has none).
  std::string MaskPath(int camera) const;
};

// Reads rig.toml (top-level name, rate_hz, sync, discovery_interfaces; one [[camera]] table per
// camera with the fields of RigCameraConfig: name, backend, id, exposure_us, gain_db,
// threshold, mask, width, height, focal_px, cx_px, cy_px, distortion = [k1, k2, p1, p2, k3],
// and an optional [camera.settings] table of strings, numbers or booleans for the backend;
// an optional [volume] table with min_mm = [x, y, z] and max_mm = [x, y, z], both required when
// the table is there). Errors name the file, the camera or table and the field.
StatusOr<RigConfig> ReadRigConfig(const std::string& path);

// Writes rig.toml atomically (temp file, fsync, rename) in the layout ReadRigConfig reads.
Status WriteRigConfig(const std::string& path, const RigConfig& rig);

}  // namespace mocap
