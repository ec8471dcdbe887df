// SPDX-License-Identifier: Apache-2.0
// SimWorld: the whole simulated take — the scene (a performer with a marker set, a wand wave or
// the floor frame), rig (true calibration), renderer and camera clocks — with the ground truth
// of every instant.
#pragma once

#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "core/calibration_target.h"
#include "core/camera.h"
#include "core/marker_set.h"
#include "core/rigid3d.h"
#include "core/status.h"
#include "core/types.h"
#include "firmware_sim/body.h"
#include "firmware_sim/calibration_scene.h"
#include "firmware_sim/motion.h"
#include "firmware_sim/renderer.h"
#include "firmware_sim/rig.h"

namespace mocap::sim {

struct SimWorldOptions {
  int num_cameras = 8;  // Overrides rig.num_cameras.
  double fps = 120;
  double seconds = 4;
  // What is in the volume, one of SceneNames() (calibration_scene.h): "performer" (the dancer
  // of `motion` wearing `marker_set`), "wand_wave" (an operator sweeping the wand `wand`; its
  // markers are the scene's markers) or "floor_frame" (the target `floor_frame` lying at the
  // world origin and axes, nobody in the volume).
  std::string scene = "performer";
  std::string motion = "grand_battement";  // One of MotionClipNames() (scene "performer").
  // A built-in marker set name (superandre30, ballet72) or the path of a marker-set .toml
  // (scene "performer").
  std::string marker_set = "ballet72";
  // Calibration targets (core/calibration_target.h): a built-in target name or a .toml path.
  std::string wand = "wand500";         // Must be a wand (scene "wand_wave").
  std::string floor_frame = "lframe4";  // Must be a floor frame (scene "floor_frame").
  uint64_t seed = 1;                    // Seeds everything; overrides rig.seed.
  double drop_probability = 0;          // Per (camera, frame), deterministic from the seed.
  double clock_offset_max_us = 300;     // Each camera's clock offset is uniform in +-this.
  double clock_jitter_us = 20;          // Gaussian jitter of each device timestamp (sigma).
  bool realtime = false;                // The sim backend paces frames to the wall clock.
  // The empty volume: nobody in it, so no performer markers are drawn (nor reported by the
  // truth), while the background, noise and static strays are as in the take of the same seed.
  // Studio systems learn their static-reflection masks from such frames.
  bool empty_volume = false;
  RigOptions rig;
  RenderOptions render;

  Status Check() const;
};

// Ground truth of the scene at one instant. Per-segment vectors are indexed as
// kBodySegmentNames (SegmentIndex) and describe the body in the volume: the performer, the
// operator of a wand wave, or nobody (empty vectors) for the floor frame.
struct PerformerState {
  double time_s = 0.0;
  // Marker-set order (SimWorld::marker_set()): the performer's markers, or the calibration
  // target's markers in target order.
  std::vector<Eigen::Vector3d> markers_world_mm;
  // Pose of the calibration target (target frame -> world): the wand's at this instant, the
  // identity for the floor frame (its frame is the world frame) and for a performer.
  Rigid3d world_from_target;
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
  // The scene's markers. For a calibration scene: named as the target's markers, in target
  // order, each with segment "pelvis" (a placeholder: the target is not worn) and
  // position_in_segment_mm = its position in the target frame; the set's name is the target's.
  const MarkerSet& marker_set() const { return marker_set_; }
  const Body& body() const { return clip_->body(); }
  // The motion clip of `options().motion` (it moves the body only in the "performer" scene).
  const MotionClip& motion() const { return *clip_; }
  // The calibration target of a "wand_wave" or "floor_frame" scene; nullptr for a performer.
  const CalibrationTarget* target() const { return target_ ? &*target_ : nullptr; }
  // The wand wave of a "wand_wave" scene; nullptr otherwise.
  const WandWave* wand_wave() const { return wand_wave_.get(); }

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
  SimWorld(const SimWorldOptions& options, MarkerSet marker_set, std::unique_ptr<MotionClip> clip,
           std::optional<CalibrationTarget> target);
  // Fills the body part of `state` (segments, joints, capsules) from a pose.
  void FillBodyState(const BodyPose& pose, PerformerState* state) const;

  SimWorldOptions options_;
  MarkerSet marker_set_;
  std::vector<int> marker_segment_;
  std::unique_ptr<MotionClip> clip_;
  std::optional<CalibrationTarget> target_;
  std::unique_ptr<WandWave> wand_wave_;
  std::vector<CameraModel> cameras_;
  std::vector<TimeNs> clock_offsets_ns_;
  Renderer renderer_;
  int64_t num_frames_ = 0;
};

}  // namespace mocap::sim
