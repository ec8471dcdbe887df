// SPDX-License-Identifier: Apache-2.0
// SimWorld: scene truth (performer, wand wave, floor frame), clocks and rendering of the take.
#include "firmware_sim/sim_world.h"

#include <algorithm>
#include <cmath>
#include <utility>

#include "firmware_sim/random.h"

namespace mocap::sim {
namespace {

constexpr uint64_t kOffsetStream = 0x4f4646ull;  // "OFF"
constexpr uint64_t kJitterStream = 0x4a4954ull;  // "JIT"
constexpr uint64_t kDropStream = 0x44524f50ull;  // "DROP"

bool EndsWith(const std::string& s, std::string_view suffix) {
  return s.size() >= suffix.size() &&
         s.compare(s.size() - suffix.size(), suffix.size(), suffix) == 0;
}

}  // namespace

Status SimWorldOptions::Check() const {
  if (num_cameras < 2 || num_cameras > kMaxCameras) {
    return Status::Error("sim: cameras must be in 2.." + std::to_string(kMaxCameras) + ", got " +
                         std::to_string(num_cameras));
  }
  if (!(fps > 0.0 && fps <= 2000.0)) return Status::Error("sim: fps must be in (0, 2000]");
  if (!(seconds > 0.0 && seconds <= 3600.0))
    return Status::Error("sim: seconds must be in (0, 3600]");
  const auto& scenes = SceneNames();
  if (std::find(scenes.begin(), scenes.end(), scene) == scenes.end()) {
    std::string known;
    for (const std::string& n : scenes) known += (known.empty() ? "" : ", ") + n;
    return Status::Error("sim: unknown scene '" + scene + "' (known: " + known + ")");
  }
  if (wand.empty()) return Status::Error("sim: wand must not be empty");
  if (floor_frame.empty()) return Status::Error("sim: floor_frame must not be empty");
  const auto& names = MotionClipNames();
  if (std::find(names.begin(), names.end(), motion) == names.end()) {
    std::string known;
    for (const std::string& n : names) known += (known.empty() ? "" : ", ") + n;
    return Status::Error("sim: unknown motion '" + motion + "' (known: " + known + ")");
  }
  if (marker_set.empty()) return Status::Error("sim: marker_set must not be empty");
  if (!(drop_probability >= 0.0 && drop_probability < 1.0)) {
    return Status::Error("sim: drop_probability must be in [0, 1)");
  }
  if (!(clock_offset_max_us >= 0.0 && clock_offset_max_us <= 1e6)) {
    return Status::Error("sim: clock_offset_max_us must be in [0, 1e6]");
  }
  if (!(clock_jitter_us >= 0.0 && clock_jitter_us <= 1e5)) {
    return Status::Error("sim: clock_jitter_us must be in [0, 1e5]");
  }
  RigOptions rig_checked = rig;
  rig_checked.num_cameras = num_cameras;
  if (Status s = rig_checked.Check(); !s.ok()) return s;
  return render.Check();
}

namespace {

// A calibration target's markers as the scene's marker set (see SimWorld::marker_set()).
MarkerSet MarkerSetOfTarget(const CalibrationTarget& target) {
  MarkerSet set;
  set.name = target.name;
  set.description = target.description;
  for (const TargetMarker& marker : target.markers) {
    MarkerTemplate m;
    m.name = marker.name;
    m.segment = std::string(kBodySegmentNames[kPelvis]);
    m.description = "calibration target '" + target.name + "' marker";
    m.position_in_segment_mm = marker.position_in_target_mm;
    set.markers.push_back(std::move(m));
  }
  return set;
}

// Loads the scene's target and checks that it is of the kind the scene needs.
StatusOr<CalibrationTarget> LoadSceneTarget(const std::string& field, const std::string& name,
                                            TargetKind kind) {
  StatusOr<CalibrationTarget> target = LoadBuiltinCalibrationTarget(name);
  if (!target.ok()) return Status::Error("sim: " + field + ": " + target.message());
  if (target->kind != kind) {
    return Status::Error("sim: " + field + " '" + name + "' is a " +
                         (target->kind == TargetKind::kWand ? "wand" : "floor frame") + ", not a " +
                         (kind == TargetKind::kWand ? "wand" : "floor frame"));
  }
  return target;
}

}  // namespace

StatusOr<std::unique_ptr<SimWorld>> SimWorld::Create(const SimWorldOptions& options) {
  if (Status s = options.Check(); !s.ok()) return s;
  std::optional<CalibrationTarget> target;
  MarkerSet marker_set;
  if (options.scene == kScenePerformer) {
    StatusOr<MarkerSet> set = EndsWith(options.marker_set, ".toml")
                                  ? LoadMarkerSet(options.marker_set)
                                  : LoadBuiltinMarkerSet(options.marker_set);
    if (!set.ok()) return set.status();
    marker_set = std::move(set).value();
  } else {
    const bool wand = options.scene == kSceneWandWave;
    StatusOr<CalibrationTarget> loaded =
        wand ? LoadSceneTarget("wand", options.wand, TargetKind::kWand)
             : LoadSceneTarget("floor_frame", options.floor_frame, TargetKind::kFloorFrame);
    if (!loaded.ok()) return loaded.status();
    marker_set = MarkerSetOfTarget(*loaded);
    target = std::move(loaded).value();
  }
  StatusOr<std::unique_ptr<MotionClip>> clip = MakeMotionClip(options.motion);
  if (!clip.ok()) return clip.status();
  return std::unique_ptr<SimWorld>(
      new SimWorld(options, std::move(marker_set), std::move(clip).value(), std::move(target)));
}

SimWorld::SimWorld(const SimWorldOptions& options, MarkerSet marker_set,
                   std::unique_ptr<MotionClip> clip, std::optional<CalibrationTarget> target)
    : options_(options),
      marker_set_(std::move(marker_set)),
      clip_(std::move(clip)),
      target_(std::move(target)),
      renderer_(options.render, options.seed) {
  options_.rig.num_cameras = options_.num_cameras;
  options_.rig.seed = options_.seed;
  cameras_ = MakeRig(options_.rig);
  for (const MarkerTemplate& m : marker_set_.markers) {
    marker_segment_.push_back(BodySegmentIndex(m.segment));  // Validated by LoadMarkerSet.
  }
  if (options_.scene == kSceneWandWave && target_) {
    wand_wave_ = std::make_unique<WandWave>(*target_, options_.seed, clip_->body());
  }
  for (int c = 0; c < options_.num_cameras; ++c) {
    const double u =
        UniformFromHash(HashKeys({options_.seed, kOffsetStream, static_cast<uint64_t>(c)}));
    clock_offsets_ns_.push_back(std::llround((2.0 * u - 1.0) * options_.clock_offset_max_us * 1e3));
  }
  num_frames_ = std::max<int64_t>(1, std::llround(options_.seconds * options_.fps));
}

TimeNs SimWorld::ExposureTimeNs(int64_t k) const {
  return std::llround(static_cast<double>(k) * 1e9 / options_.fps);
}

TimeNs SimWorld::ClockOffsetNs(int camera) const {
  if (camera < 0 || camera >= num_cameras()) return 0;
  return clock_offsets_ns_[static_cast<size_t>(camera)];
}

TimeNs SimWorld::DeviceTimestampNs(int camera, int64_t k) const {
  const double jitter_ns =
      options_.clock_jitter_us * 1e3 *
      NormalFromHash(HashKeys(
          {options_.seed, kJitterStream, static_cast<uint64_t>(camera), static_cast<uint64_t>(k)}));
  return ExposureTimeNs(k) + ClockOffsetNs(camera) + std::llround(jitter_ns);
}

bool SimWorld::IsDropped(int camera, int64_t k) const {
  if (options_.drop_probability <= 0.0) return false;
  return UniformFromHash(HashKeys({options_.seed, kDropStream, static_cast<uint64_t>(camera),
                                   static_cast<uint64_t>(k)})) < options_.drop_probability;
}

PerformerState SimWorld::StateAt(double t_seconds) const {
  PerformerState state;
  FillStateAt(t_seconds, &state);
  return state;
}

void SimWorld::FillStateAt(double t_seconds, PerformerState* state) const {
  state->time_s = t_seconds;
  if (options_.scene == kSceneFloorFrame) {
    // Nobody in the volume; the frame's markers sit at their target positions.
    state->world_from_target = Rigid3d();
    state->world_from_segment.clear();
    state->joint_centers_world_mm.clear();
    state->joint_local_rotations.clear();
    state->capsules_world.clear();
    state->markers_world_mm.resize(target_->markers.size());
    for (size_t m = 0; m < target_->markers.size(); ++m) {
      state->markers_world_mm[m] = target_->markers[m].position_in_target_mm;
    }
    return;
  }
  if (wand_wave_) {
    state->world_from_target = wand_wave_->WorldFromWandAt(t_seconds);
    FillBodyState(wand_wave_->OperatorPoseAt(t_seconds), state);
    state->markers_world_mm.resize(target_->markers.size());
    for (size_t m = 0; m < target_->markers.size(); ++m) {
      state->markers_world_mm[m] =
          state->world_from_target * target_->markers[m].position_in_target_mm;
    }
    return;
  }
  state->world_from_target = Rigid3d();
  FillBodyState(clip_->PoseAt(t_seconds), state);
  state->markers_world_mm.resize(marker_set_.markers.size());
  for (size_t m = 0; m < marker_set_.markers.size(); ++m) {
    state->markers_world_mm[m] =
        state->world_from_segment[static_cast<size_t>(marker_segment_[m])] *
        marker_set_.markers[m].position_in_segment_mm;
  }
}

void SimWorld::FillBodyState(const BodyPose& pose, PerformerState* state) const {
  const Body& body = clip_->body();
  std::array<Rigid3d, kNumSegments> world_from_segment;
  body.ForwardKinematics(pose, &world_from_segment);
  state->world_from_segment.assign(world_from_segment.begin(), world_from_segment.end());
  state->joint_centers_world_mm.resize(kNumSegments);
  state->joint_local_rotations.resize(kNumSegments);
  state->capsules_world.resize(kNumSegments);
  for (int i = 0; i < kNumSegments; ++i) {
    const size_t s = static_cast<size_t>(i);
    state->joint_centers_world_mm[s] = world_from_segment[s].translation;
    state->joint_local_rotations[s] =
        i == kPelvis ? pose.world_from_pelvis.rotation : pose.local_rotation[s];
    state->capsules_world[s] =
        TransformCapsule(world_from_segment[s], body.segments()[s].capsule_in_segment);
  }
}

void SimWorld::Render(int camera, int64_t k, uint8_t* pixels, int stride_bytes,
                      std::vector<MarkerView>* truth) const {
  if (camera < 0 || camera >= num_cameras() || pixels == nullptr) {
    if (truth != nullptr) truth->clear();
    return;
  }
  // Per-thread scratch so concurrent cameras can render without locks or per-call allocation.
  thread_local PerformerState scratch;
  if (options_.empty_volume) {
    static const std::vector<Eigen::Vector3d> kNoMarkers;
    static const std::vector<Capsule> kNoOccluders;
    renderer_.Render(cameras_[static_cast<size_t>(camera)], camera, k, kNoMarkers, kNoOccluders,
                     pixels, stride_bytes, truth);
    return;
  }
  FillStateAt(static_cast<double>(ExposureTimeNs(k)) * 1e-9, &scratch);
  renderer_.Render(cameras_[static_cast<size_t>(camera)], camera, k, scratch.markers_world_mm,
                   scratch.capsules_world, pixels, stride_bytes, truth);
}

void SimWorld::Truth(int camera, int64_t k, std::vector<MarkerView>* truth) const {
  if (truth == nullptr) return;
  if (camera < 0 || camera >= num_cameras() || options_.empty_volume) {
    truth->clear();
    return;
  }
  thread_local PerformerState scratch;
  FillStateAt(static_cast<double>(ExposureTimeNs(k)) * 1e-9, &scratch);
  renderer_.Truth(cameras_[static_cast<size_t>(camera)], scratch.markers_world_mm,
                  scratch.capsules_world, truth);
}

}  // namespace mocap::sim
