// SPDX-License-Identifier: Apache-2.0
// SimWorld: the whole simulated take — performer (body, motion clip, marker set), rig (true
// calibration), renderer and camera clocks — with the ground truth of every instant.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "core/camera.h"
#include "core/marker_set.h"
#include "core/rigid3d.h"
#include "core/status.h"
#include "core/types.h"
#include "firmware_sim/body.h"
#include "firmware_sim/motion.h"
#include "firmware_sim/renderer.h"
#include "firmware_sim/rig.h"

namespace mocap::sim {

struct SimWorldOptions {
  int num_cameras = 8;  // Overrides rig.num_cameras.
  double fps = 120;
  double seconds = 4;
  std::string motion = "grand_battement";  // One of MotionClipNames().
  // A built-in marker set name (superandre30, ballet72) or the path of a marker-set .toml.
  std::string marker_set = "ballet72";
  uint64_t seed = 1;                 // Seeds everything; overrides rig.seed.
  double drop_probability = 0;       // Per (camera, frame), deterministic from the seed.
  double clock_offset_max_us = 300;  // Each camera's clock offset is uniform in +-this.
  double clock_jitter_us = 20;       // Gaussian jitter of each device timestamp (sigma).
  bool realtime = false;             // The sim backend paces frames to the wall clock.
  // The empty volume: nobody in it, so no performer markers are drawn (nor reported by the
  // truth), while the background, noise and static strays are as in the take of the same seed.
  // Studio systems learn their static-reflection masks from such frames.
  bool empty_volume = false;
  RigOptions rig;
  RenderOptions render;

  Status Check() const;
};

// Ground truth of the performer at one instant. Per-segment vectors are indexed as
// kBodySegmentNames (SegmentIndex).
struct PerformerState {
  double time_s = 0.0;
  std::vector<Eigen::Vector3d> markers_world_mm;        // Marker-set order.
  std::vector<Eigen::Vector3d> joint_centers_world_mm;  // Each segment's proximal joint centre
                                                        // (pelvis: the pelvis centre).
  // parent_from_child rotation of each joint; for the pelvis, the world_from_pelvis rotation.
  std::vector<Eigen::Quaterniond> joint_local_rotations;
  std::vector<Rigid3d> world_from_segment;
  std::vector<Capsule> capsules_world;
};

class SimWorld {
 public:
  using MarkerView = sim::MarkerView;

  static StatusOr<std::unique_ptr<SimWorld>> Create(const SimWorldOptions& options);

  const SimWorldOptions& options() const { return options_; }
  // The true calibration of the rig.
  const std::vector<CameraModel>& cameras() const { return cameras_; }
  int num_cameras() const { return static_cast<int>(cameras_.size()); }
  int64_t num_frames() const { return num_frames_; }
  double fps() const { return options_.fps; }
  const MarkerSet& marker_set() const { return marker_set_; }
  const Body& body() const { return clip_->body(); }
  const MotionClip& motion() const { return *clip_; }

  // True exposure time of frame k (every camera is hardware-triggered): k / fps.
  TimeNs ExposureTimeNs(int64_t k) const;
  // What camera `camera`'s clock stamps on frame k: exposure time + the camera's offset +
  // Gaussian jitter, deterministic in (seed, camera, k).
  TimeNs DeviceTimestampNs(int camera, int64_t k) const;
  // The camera's constant clock offset (ns).
  TimeNs ClockOffsetNs(int camera) const;
  // True when camera `camera` drops frame k (deterministic in (seed, camera, k)).
  bool IsDropped(int camera, int64_t k) const;

  // Ground truth at time t (seconds).
  PerformerState StateAt(double t_seconds) const;
  // Same, reusing `state`'s storage (no allocation once sized).
  void FillStateAt(double t_seconds, PerformerState* state) const;

  // Renders frame k of camera `camera` (width x height Mono8 of the rig, `stride_bytes` per
  // row) and, if `truth` is not null, fills one MarkerView per marker. Thread-safe and
  // deterministic; allocates nothing per call after the first on each thread.
  void Render(int camera, int64_t k, uint8_t* pixels, int stride_bytes,
              std::vector<MarkerView>* truth) const;
  // The truth of Render() without drawing (much cheaper): per marker, visible in camera
  // `camera` at frame k and its true pixel.
  void Truth(int camera, int64_t k, std::vector<MarkerView>* truth) const;

 private:
  SimWorld(const SimWorldOptions& options, MarkerSet marker_set, std::unique_ptr<MotionClip> clip);

  SimWorldOptions options_;
  MarkerSet marker_set_;
  std::vector<int> marker_segment_;
  std::unique_ptr<MotionClip> clip_;
  std::vector<CameraModel> cameras_;
  std::vector<TimeNs> clock_offsets_ns_;
  Renderer renderer_;
  int64_t num_frames_ = 0;
};

}  // namespace mocap::sim
