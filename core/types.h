// SPDX-License-Identifier: Apache-2.0
// Value types shared by every stage: ids, frames, centroids, frame sets, 3D points, trajectories.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>

namespace mocap {

// Index of a camera in the rig, 0..N-1, the same index as `[cam_N]` in calibration.toml.
using CameraId = int32_t;
// Per-camera frame counter as the device reports it (gaps mean dropped frames).
using FrameId = int64_t;
// Time in nanoseconds. Device clocks and the host clock are different domains.
using TimeNs = int64_t;

// Most cameras a rig may have: contributing cameras are kept as a 64-bit mask.
inline constexpr int kMaxCameras = 64;

enum class PixelFormat : uint8_t {
  kMono8,
  kMono16,  // 10/12/16-bit data in little-endian 16-bit words.
};

// A borrowed, read-only view of a grey image. Row `y` starts at data + y * stride_bytes.
struct ImageView {
  const uint8_t* data = nullptr;
  int width = 0;
  int height = 0;
  int stride_bytes = 0;
  PixelFormat format = PixelFormat::kMono8;

  bool empty() const { return data == nullptr || width <= 0 || height <= 0; }
  const uint8_t* Row(int y) const { return data + static_cast<std::ptrdiff_t>(y) * stride_bytes; }
};

// One image from one camera, as delivered by a backend. The pixels are borrowed from the
// backend's buffer pool and stay valid until the frame is released back to it.
struct Frame {
  ImageView image;
  TimeNs device_timestamp_ns = 0;  // Camera clock (PTP / trigger / free-run counter).
  TimeNs host_receive_ns = 0;      // Host steady clock when the frame arrived.
  FrameId frame_id = 0;
  CameraId camera_id = 0;
};

// Quality of a sub-pixel centre.
enum class CentroidQuality : uint8_t {
  kGood = 0,         // Isolated, unsaturated or mildly saturated, round blob.
  kSaturated = 1,    // Core clipped at full scale; the centroid is still unbiased for a disc.
  kTouchesEdge = 2,  // Blob touches the image border or region of interest: likely cut off.
  kMerged = 3,       // Not round: probably two markers or a partly occluded one.
  kSplit = 4,        // One of two touching markers, separated by the detector.
  kFitted = 5,       // Centre from a model fit of a partly occluded or merged-looking blob.
};

// A marker image centre in pixels (origin at the centre of the top-left pixel).
struct Centroid {
  double x_px = 0.0;
  double y_px = 0.0;
  float area_px = 0.0f;    // Number of pixels above threshold.
  float peak = 0.0f;       // Highest grey level in the blob.
  float roundness = 0.0f;  // Minor / major axis of the intensity second moments, 1 for a disc.
  CentroidQuality quality = CentroidQuality::kGood;
};

// The centroids of one camera for one instant.
struct CameraCentroids {
  bool present = false;  // False when the camera's frame for this instant was dropped or late.
  FrameId frame_id = 0;
  TimeNs device_timestamp_ns = 0;
  std::vector<Centroid> centroids;
};

// The centroids of every camera of the rig for one instant; cameras[i] is camera i.
struct FrameSet2D {
  int64_t index = 0;       // Frame-set counter from the start of the take (0, 1, 2, ...).
  TimeNs rig_time_ns = 0;  // Rig time of this instant (reference camera's clock).
  std::vector<CameraCentroids> cameras;

  int NumPresent() const {
    int n = 0;
    for (const auto& c : cameras) n += c.present ? 1 : 0;
    return n;
  }
};

// A triangulated marker position.
struct Point3D {
  Eigen::Vector3d position_world_mm = Eigen::Vector3d::Zero();
  double residual_px = 0.0;  // RMS reprojection error over the contributing cameras.
  double residual_mm = 0.0;  // RMS distance of the point from the contributing rays.
  uint64_t camera_mask = 0;  // Bit i set when camera i contributed a ray.

  int NumCameras() const { return __builtin_popcountll(camera_mask); }
};

// The 3D points of one instant.
struct FrameSet3D {
  int64_t index = 0;
  TimeNs rig_time_ns = 0;
  std::vector<Point3D> points;
};

// One marker over a take: sample i is frame first_frame + i.
struct Trajectory {
  std::string label;
  int64_t first_frame = 0;
  std::vector<Eigen::Vector3d> positions_world_mm;
  std::vector<double> residuals_mm;  // Point residual (mm); negative where invalid (a gap).
  std::vector<uint64_t> camera_masks;

  bool Valid(size_t i) const { return i < residuals_mm.size() && residuals_mm[i] >= 0.0; }
};

}  // namespace mocap
