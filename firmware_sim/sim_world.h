// SPDX-License-Identifier: Apache-2.0
// SimWorld: the whole simulated take — the scene (performers with a marker set, a wand wave or
// the floor frame), rig (true calibration), renderer, camera clocks and exposures, and the
// studio's imperfections (soft tissue, worn markers, costume glints, dropped frames) — with the
// ground truth of every instant.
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
#include "firmware_sim/soft_tissue.h"

namespace mocap::sim {

// How the cameras' exposures are timed (SimWorldOptions::sync).
//  - "trigger": a sync unit triggers every camera at k / fps; each starts exposing after its own
//    fixed trigger delay plus a jitter (opto-coupler and sensor start-up), so exposures are
//    synchronous to a few microseconds (what studio rigs run);
//  - "free_run": each camera exposes on its own clock: its own phase within the frame period,
//    and a frame rate off nominal by its oscillator's error, so frames of one frame set were
//    exposed up to a period apart and slide against each other over a take.
inline constexpr char kSyncTrigger[] = "trigger";
inline constexpr char kSyncFreeRun[] = "free_run";

// Marker wear: a studio's markers get scuffed and dirty; a worn one returns less light and a
// patch of its surface much less, so its image is dimmer, less round and its centroid pulled
// away from the patch.
struct MarkerWearOptions {
  double worn_fraction = 0.1;  // Share of the markers that are worn (an estimate).
  double reflectivity_min = 0.55, reflectivity_max = 0.85;
  double patch_radius_min_deg = 25, patch_radius_max_deg = 50;
  double patch_contrast_min = 0.15, patch_contrast_max = 0.5;

  Status Check() const;
};

struct SimWorldOptions {
  int num_cameras = 8;  // Overrides rig.num_cameras.
  double fps = 120;
  double seconds = 4;
  // What is in the volume, one of SceneNames() (calibration_scene.h): "performer" (the dancers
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
  // Where the crew lays the floor frame (scene "floor_frame"): its origin on the floor at
  // (x, y) mm and turned by yaw about the vertical. Off the volume's centre by default: on a
  // glossy floor every camera sees the strobe of the camera opposite it reflected at the
  // centre of the ring, where those images (and the masks over them) would swallow the frame's
  // corner marker. Calibrated on it, the world frame of calibration.toml is this frame
  // (SimWorld::FloorFrameFromWorld).
  double floor_frame_x_mm = -900;
  double floor_frame_y_mm = -600;
  double floor_frame_yaw_deg = 20;
  uint64_t seed = 1;  // Seeds everything; overrides rig.seed.

  // Timing. The exposure is the strobe's flash: every marker is lit for all of it, so what
  // moves blurs over it (500 us: the middle of the 250-1000 us studio systems run at; 0 turns
  // motion blur off).
  std::string sync = kSyncTrigger;
  double exposure_us = 500;
  double trigger_delay_spread_us = 10;  // Each camera's fixed delay is uniform in [0, this].
  double trigger_jitter_us = 1;         // Gaussian jitter of each exposure start (sigma).
  // Device clocks: a constant offset uniform in +-clock_offset_max_us and a rate error uniform
  // in +-clock_drift_ppm (the +-30 ppm tolerance class of common quartz oscillators; in free run
  // the same oscillator paces the frames), plus Gaussian jitter of each timestamp.
  double clock_offset_max_us = 300;
  double clock_drift_ppm = 30;
  double clock_jitter_us = 20;
  // Per (camera, frame), deterministic from the seed. 5e-4 (a frame in 2000, about two a second
  // over 8 cameras at 120 Hz) is an estimate for a GigE rig under load, not a measured figure.
  double drop_probability = 5e-4;

  // The performers: 0 for the clip's own (2 for the duet "lift", else 1), or 1 or 2 (a second
  // dancer doing a solo clip elsewhere in the volume, see motion.h). With 2, labels are
  // "<marker>" for the first and "P2_<marker>" for the second.
  int performers = 0;
  SoftTissueOptions soft_tissue;
  MarkerWearOptions wear;
  // Sequins on the costume (trunk, pelvis and upper limbs) that glint (scene "performer").
  int glints_per_performer = 150;

  bool realtime = false;  // The sim backend paces frames to the wall clock.
  // The empty volume: nobody in it, so no performer markers are drawn (nor reported by the
  // truth), while the background, noise, strobes and static strays are as in the take of the
  // same seed. Studio systems learn their static-reflection masks from such frames.
  bool empty_volume = false;
  RigOptions rig;
  RenderOptions render;

  // The same options with every studio imperfection turned off (the simulator the project's
  // figures came from before issue 14): RenderOptions::Ideal(), hardware-synchronous exposures
  // without blur, no clock drift, no drops, markers on bone and new, no glints.
  SimWorldOptions Ideal() const;
  Status Check() const;
};

// Ground truth of the scene at one instant. Per-segment vectors are indexed as
// kBodySegmentNames (SegmentIndex) for each performer in turn (performer p's segment s at
// p * kNumSegments + s) and describe the bodies in the volume: the performers, the operator of
// a wand wave, or nobody (empty vectors) for the floor frame.
struct PerformerState {
  double time_s = 0.0;
  // Marker-set order (SimWorld::marker_set()): the performers' markers, or the calibration
  // target's markers in target order.
  std::vector<Eigen::Vector3d> markers_world_mm;
  // Where each marker would be on bone (its nominal place on the segment): markers_world_mm
  // minus the soft-tissue offset.
  std::vector<Eigen::Vector3d> markers_on_bone_world_mm;
  // Pose of the calibration target (target frame -> world): the wand's at this instant, the
  // identity for the floor frame (its frame is the world frame) and for a performer.
  Rigid3d world_from_target;
  std::vector<Eigen::Vector3d> joint_centers_world_mm;  // Each segment's proximal joint centre
                                                        // (pelvis: the pelvis centre).
  // parent_from_child rotation of each joint; for the pelvis, the world_from_pelvis rotation.
  std::vector<Eigen::Quaterniond> joint_local_rotations;
  std::vector<Rigid3d> world_from_segment;
  std::vector<Capsule> capsules_world;
  std::vector<RenderGlint> glints_world;
};

// The label prefix of performer p's markers, joint centres and segments: "" for the first,
// "P2_" for the second.
std::string PerformerPrefix(int performer);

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
  int num_performers() const { return num_performers_; }
  // The scene's markers. For a calibration scene: named as the target's markers, in target
  // order, each with segment "pelvis" (a placeholder: the target is not worn) and
  // position_in_segment_mm = its position in the target frame; the set's name is the target's.
  // With two performers, the second's markers follow the first's, prefixed "P2_".
  const MarkerSet& marker_set() const { return marker_set_; }
  // The performer (0-based) wearing marker m.
  int PerformerOfMarker(int m) const;
  const Body& body() const { return clip_->body(); }
  // The motion clip of `options().motion` (it moves the body only in the "performer" scene).
  const MotionClip& motion() const { return *clip_; }
  // The floor frame's pose (floor_frame_x_mm, _y_mm, _yaw_deg) as floor_frame_from_world, and
  // the true calibration expressed in that frame: what a perfect floor calibration gives.
  Rigid3d FloorFrameFromWorld() const;
  std::vector<CameraModel> CamerasInFloorFrame() const;
  // The calibration target of a "wand_wave" or "floor_frame" scene; nullptr for a performer.
  const CalibrationTarget* target() const { return target_ ? &*target_ : nullptr; }
  // The wand wave of a "wand_wave" scene; nullptr otherwise.
  const WandWave* wand_wave() const { return wand_wave_.get(); }
  // Whether marker m is worn (reflectivity below 1, a scuffed patch).
  bool IsWorn(int m) const;

  // The trigger instant of frame k (every camera's frame k belongs to it): k / fps.
  TimeNs ExposureTimeNs(int64_t k) const;
  // When camera `camera` starts exposing frame k, and the middle of that exposure (true time).
  TimeNs ExposureStartNs(int camera, int64_t k) const;
  TimeNs ExposureMidNs(int camera, int64_t k) const;
  // What camera `camera`'s clock stamps on frame k: its offset and rate applied to the
  // exposure start, plus Gaussian jitter, deterministic in (seed, camera, k).
  TimeNs DeviceTimestampNs(int camera, int64_t k) const;
  // The camera's constant clock offset (ns).
  TimeNs ClockOffsetNs(int camera) const;
  // The camera's clock rate error (fraction: 30 ppm = 3e-5).
  double ClockRateError(int camera) const;
  // True when camera `camera` drops frame k (deterministic in (seed, camera, k)).
  bool IsDropped(int camera, int64_t k) const;

  // Ground truth at time t (seconds).
  PerformerState StateAt(double t_seconds) const;
  // The truth of camera `camera`'s exposure of frame k as its image shows it: the state at the
  // middle of the exposure, with each marker at the middle of its path over the exposure (what
  // the blurred image is centred on; within a few microns of the marker's position at the middle
  // of the exposure, up to a tenth of a millimetre where a clip's floor contact kinks).
  void FillExposureState(int camera, int64_t k, PerformerState* state) const;
  // Same, reusing `state`'s storage (no allocation once sized).
  void FillStateAt(double t_seconds, PerformerState* state) const;

  // Renders frame k of camera `camera` (width x height Mono8 of the rig, `stride_bytes` per
  // row) over that camera's exposure and, if `truth` is not null, fills one MarkerView per
  // marker (at the middle of the exposure). Thread-safe and deterministic; allocates nothing
  // per call after the first on each thread.
  void Render(int camera, int64_t k, uint8_t* pixels, int stride_bytes,
              std::vector<MarkerView>* truth) const;
  // The truth of Render() without drawing (much cheaper): per marker, visible in camera
  // `camera` at frame k and its true pixel.
  void Truth(int camera, int64_t k, std::vector<MarkerView>* truth) const;

 private:
  SimWorld(const SimWorldOptions& options, MarkerSet marker_set, std::unique_ptr<MotionClip> clip,
           std::optional<CalibrationTarget> target);
  // The poses of every body in the volume at t (performers or the wand's operator).
  void BodyPosesAt(double t, std::vector<BodyPose>* poses) const;
  // Fills the body part of `state` (segments, joints, capsules, markers, glints) at t.
  void FillBodyState(double t, PerformerState* state) const;
  // The scene of camera `camera`'s exposure of frame k, in thread-local storage.
  RenderScene SceneOf(int camera, int64_t k) const;

  SimWorldOptions options_;
  MarkerSet marker_set_;
  int markers_per_performer_ = 0;
  int num_performers_ = 1;
  std::vector<int> marker_segment_;                       // Segment index within its performer.
  std::vector<std::unique_ptr<SoftTissue>> soft_tissue_;  // Per performer.
  struct Wear {
    double reflectivity = 1.0;
    Eigen::Vector3d patch_in_segment = Eigen::Vector3d::Zero();
    double cos_radius = 1.0;
    double contrast = 1.0;
  };
  std::vector<Wear> wear_;
  struct Glint {
    int performer = 0;
    int segment = 0;
    Eigen::Vector3d position_in_segment_mm = Eigen::Vector3d::Zero();
    Eigen::Vector3d normal_in_segment = Eigen::Vector3d::UnitX();
  };
  std::vector<Glint> glints_;
  std::unique_ptr<MotionClip> clip_;
  std::optional<CalibrationTarget> target_;
  std::unique_ptr<WandWave> wand_wave_;
  std::vector<CameraModel> cameras_;
  std::vector<TimeNs> clock_offsets_ns_;
  std::vector<double> clock_rate_error_;
  std::vector<double> trigger_delay_ns_;  // Trigger: fixed delay. Free run: phase.
  Renderer renderer_;
  int64_t num_frames_ = 0;
};

}  // namespace mocap::sim
