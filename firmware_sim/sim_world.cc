// SPDX-License-Identifier: Apache-2.0
// SimWorld: scene truth (performers, wand wave, floor frame), clocks, exposures and rendering.
#include "firmware_sim/sim_world.h"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <utility>

#include "firmware_sim/random.h"

namespace mocap::sim {
namespace {

constexpr uint64_t kOffsetStream = 0x4f4646ull;     // "OFF"
constexpr uint64_t kJitterStream = 0x4a4954ull;     // "JIT"
constexpr uint64_t kDropStream = 0x44524f50ull;     // "DROP"
constexpr uint64_t kRateStream = 0x52415445ull;     // "RATE"
constexpr uint64_t kDelayStream = 0x44454c4159ull;  // "DELAY"
constexpr uint64_t kTriggerStream = 0x54524947ull;  // "TRIG"
constexpr uint64_t kWearStream = 0x57454152ull;     // "WEAR"
constexpr uint64_t kGlintStream = 0x474c494e54ull;  // "GLINT"
constexpr uint64_t kTissueSeed = 0x534f4654ull;     // "SOFT"

bool EndsWith(const std::string& s, std::string_view suffix) {
  return s.size() >= suffix.size() &&
         s.compare(s.size() - suffix.size(), suffix.size(), suffix) == 0;
}

double DegToRad(double deg) { return deg * std::numbers::pi / 180.0; }

// A unit vector uniform on the sphere.
Eigen::Vector3d RandomDirection(SplitMix64* rng) {
  const double z = rng->Uniform(-1.0, 1.0);
  const double a = rng->Uniform(0.0, 2.0 * std::numbers::pi);
  const double r = std::sqrt(std::max(0.0, 1.0 - z * z));
  return Eigen::Vector3d(r * std::cos(a), r * std::sin(a), z);
}

}  // namespace

Status MarkerWearOptions::Check() const {
  if (!(worn_fraction >= 0.0 && worn_fraction <= 1.0)) {
    return Status::Error("sim: wear.worn_fraction must be in [0, 1]");
  }
  if (!(reflectivity_min > 0.0 && reflectivity_min <= reflectivity_max &&
        reflectivity_max <= 1.0)) {
    return Status::Error("sim: wear reflectivity range must satisfy 0 < min <= max <= 1");
  }
  if (!(patch_radius_min_deg > 0.0 && patch_radius_min_deg <= patch_radius_max_deg &&
        patch_radius_max_deg < 90.0)) {
    return Status::Error("sim: wear patch radius range must satisfy 0 < min <= max < 90 deg");
  }
  if (!(patch_contrast_min >= 0.0 && patch_contrast_min <= patch_contrast_max &&
        patch_contrast_max <= 1.0)) {
    return Status::Error("sim: wear patch contrast range must satisfy 0 <= min <= max <= 1");
  }
  return Status::Ok();
}

SimWorldOptions SimWorldOptions::Ideal() const {
  SimWorldOptions o = *this;
  o.render = RenderOptions::Ideal();
  o.sync = kSyncTrigger;
  o.exposure_us = 0.0;
  o.trigger_delay_spread_us = 0.0;
  o.trigger_jitter_us = 0.0;
  o.clock_drift_ppm = 0.0;
  o.drop_probability = 0.0;
  o.soft_tissue.enabled = false;
  o.wear.worn_fraction = 0.0;
  o.glints_per_performer = 0;
  o.floor_frame_x_mm = 0.0;
  o.floor_frame_y_mm = 0.0;
  o.floor_frame_yaw_deg = 0.0;
  return o;
}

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
  if (sync != kSyncTrigger && sync != kSyncFreeRun) {
    return Status::Error("sim: sync must be '" + std::string(kSyncTrigger) + "' or '" +
                         kSyncFreeRun + "', got '" + sync + "'");
  }
  if (!(exposure_us >= 0.0 && exposure_us < 1e6 / fps)) {
    return Status::Error("sim: exposure_us must be in [0, frame period), got " +
                         std::to_string(exposure_us));
  }
  if (!(trigger_delay_spread_us >= 0.0 && trigger_delay_spread_us <= 1e4)) {
    return Status::Error("sim: trigger_delay_spread_us must be in [0, 1e4]");
  }
  if (!(trigger_jitter_us >= 0.0 && trigger_jitter_us <= 1e4)) {
    return Status::Error("sim: trigger_jitter_us must be in [0, 1e4]");
  }
  if (!(drop_probability >= 0.0 && drop_probability < 1.0)) {
    return Status::Error("sim: drop_probability must be in [0, 1)");
  }
  if (!(clock_offset_max_us >= 0.0 && clock_offset_max_us <= 1e6)) {
    return Status::Error("sim: clock_offset_max_us must be in [0, 1e6]");
  }
  if (!(clock_drift_ppm >= 0.0 && clock_drift_ppm <= 1000.0)) {
    return Status::Error("sim: clock_drift_ppm must be in [0, 1000]");
  }
  if (!(clock_jitter_us >= 0.0 && clock_jitter_us <= 1e5)) {
    return Status::Error("sim: clock_jitter_us must be in [0, 1e5]");
  }
  if (!(std::abs(floor_frame_x_mm) <= 20000.0 && std::abs(floor_frame_y_mm) <= 20000.0 &&
        std::abs(floor_frame_yaw_deg) <= 360.0)) {
    return Status::Error(
        "sim: floor_frame_x_mm / _y_mm must be within +-20 m and "
        "floor_frame_yaw_deg within +-360");
  }
  if (performers < 0 || performers > 2) {
    return Status::Error("sim: performers must be 0 (the clip's own), 1 or 2, got " +
                         std::to_string(performers));
  }
  if (glints_per_performer < 0 || glints_per_performer > 10000) {
    return Status::Error("sim: glints_per_performer must be in 0..10000");
  }
  if (Status s = soft_tissue.Check(); !s.ok()) return s;
  if (Status s = wear.Check(); !s.ok()) return s;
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

std::string PerformerPrefix(int performer) { return performer == 0 ? "" : "P2_"; }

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
  // The clip's own number of dancers (2 for a duet) unless the options ask for one or two.
  StatusOr<std::unique_ptr<MotionClip>> clip =
      MakeMotionClip(options.motion, Body::Default(),
                     options.scene == kScenePerformer ? options.performers : kClipPerformers);
  if (!clip.ok()) return Status::Error("sim: " + clip.message());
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
  const bool performer_scene = options_.scene == kScenePerformer;
  num_performers_ = performer_scene ? clip_->num_performers() : 1;
  markers_per_performer_ = static_cast<int>(marker_set_.markers.size());
  std::vector<Eigen::Vector3d> in_segment;
  for (const MarkerTemplate& m : marker_set_.markers) {
    marker_segment_.push_back(BodySegmentIndex(m.segment));  // Validated by LoadMarkerSet.
    in_segment.push_back(m.position_in_segment_mm);
  }
  if (num_performers_ > 1) {
    const std::vector<MarkerTemplate> first = marker_set_.markers;
    for (int p = 1; p < num_performers_; ++p) {
      for (MarkerTemplate m : first) {
        m.name = PerformerPrefix(1) + m.name;
        marker_set_.markers.push_back(std::move(m));
      }
    }
  }
  if (performer_scene) {
    for (int p = 0; p < num_performers_; ++p) {
      soft_tissue_.push_back(std::make_unique<SoftTissue>(
          options_.soft_tissue, marker_segment_, in_segment,
          HashKeys({options_.seed, kTissueSeed, static_cast<uint64_t>(p)})));
    }
  }
  // Worn markers, keyed by their index in the scene.
  wear_.resize(marker_set_.markers.size());
  for (size_t m = 0; m < wear_.size(); ++m) {
    SplitMix64 rng(HashKeys({options_.seed, kWearStream, m}));
    if (rng.Uniform() >= options_.wear.worn_fraction) continue;
    const MarkerWearOptions& w = options_.wear;
    Wear& wear = wear_[m];
    wear.reflectivity = rng.Uniform(w.reflectivity_min, w.reflectivity_max);
    wear.patch_in_segment = RandomDirection(&rng);
    wear.cos_radius =
        std::cos(DegToRad(rng.Uniform(w.patch_radius_min_deg, w.patch_radius_max_deg)));
    wear.contrast = rng.Uniform(w.patch_contrast_min, w.patch_contrast_max);
  }
  // Sequins on the costume: the bodice (pelvis and spine) mostly, some on the upper limbs.
  if (performer_scene) {
    const Body& body = clip_->body();
    static constexpr int kCostume[] = {kPelvis, kSpine1, kSpine2, kSpine3, kSpine4,    kSpine5,
                                       kPelvis, kSpine3, kLThigh, kRThigh, kLUpperArm, kRUpperArm};
    for (int p = 0; p < num_performers_; ++p) {
      for (int g = 0; g < options_.glints_per_performer; ++g) {
        SplitMix64 rng(HashKeys(
            {options_.seed, kGlintStream, static_cast<uint64_t>(p), static_cast<uint64_t>(g)}));
        const int segment =
            kCostume[static_cast<size_t>(rng.Next() % (sizeof(kCostume) / sizeof(kCostume[0])))];
        const Capsule& c = body.segments()[static_cast<size_t>(segment)].capsule_in_segment;
        const Eigen::Vector3d axis = c.b_mm - c.a_mm;
        const Eigen::Vector3d along = c.a_mm + rng.Uniform(0.1, 0.9) * axis;
        Eigen::Vector3d normal = RandomDirection(&rng);
        if (axis.squaredNorm() > 0.0) {
          const Eigen::Vector3d unit_axis = axis.normalized();
          normal -= normal.dot(unit_axis) * unit_axis;
          if (normal.squaredNorm() < 1e-9) normal = unit_axis.unitOrthogonal();
        }
        normal.normalize();
        const Eigen::Vector3d point = along + c.radius_mm * normal;
        // Sequins sit loosely on the fabric: each faces within 35 degrees of the surface
        // normal, uniformly over that cone.
        const double cos_tilt = 1.0 - rng.Uniform() * (1.0 - std::cos(DegToRad(35.0)));
        const double turn = rng.Uniform(0.0, 2.0 * std::numbers::pi);
        const Eigen::Vector3d u = normal.unitOrthogonal();
        const Eigen::Vector3d v = normal.cross(u);
        const double sin_tilt = std::sqrt(std::max(0.0, 1.0 - cos_tilt * cos_tilt));
        const Eigen::Vector3d facing =
            (cos_tilt * normal + sin_tilt * (std::cos(turn) * u + std::sin(turn) * v)).normalized();
        glints_.push_back({p, segment, point, facing});
      }
    }
  }
  if (options_.scene == kSceneWandWave && target_) {
    wand_wave_ = std::make_unique<WandWave>(*target_, options_.seed, clip_->body());
  }
  const double period_ns = 1e9 / options_.fps;
  for (int c = 0; c < options_.num_cameras; ++c) {
    const uint64_t cam = static_cast<uint64_t>(c);
    const double u = UniformFromHash(HashKeys({options_.seed, kOffsetStream, cam}));
    clock_offsets_ns_.push_back(std::llround((2.0 * u - 1.0) * options_.clock_offset_max_us * 1e3));
    const double r = UniformFromHash(HashKeys({options_.seed, kRateStream, cam}));
    clock_rate_error_.push_back((2.0 * r - 1.0) * options_.clock_drift_ppm * 1e-6);
    const double d = UniformFromHash(HashKeys({options_.seed, kDelayStream, cam}));
    trigger_delay_ns_.push_back(
        options_.sync == kSyncFreeRun ? d * period_ns : d * options_.trigger_delay_spread_us * 1e3);
  }
  num_frames_ = std::max<int64_t>(1, std::llround(options_.seconds * options_.fps));
}

Rigid3d SimWorld::FloorFrameFromWorld() const {
  const Eigen::Quaterniond yaw(
      Eigen::AngleAxisd(DegToRad(options_.floor_frame_yaw_deg), Eigen::Vector3d::UnitZ()));
  const Rigid3d world_from_floor(
      yaw, Eigen::Vector3d(options_.floor_frame_x_mm, options_.floor_frame_y_mm, 0.0));
  return world_from_floor.Inverse();
}

std::vector<CameraModel> SimWorld::CamerasInFloorFrame() const {
  const Rigid3d world_from_floor = FloorFrameFromWorld().Inverse();
  std::vector<CameraModel> out;
  for (const CameraModel& camera : cameras_) {
    out.emplace_back(camera.name(), camera.intrinsics(),
                     camera.cam_from_world() * world_from_floor);
  }
  return out;
}

int SimWorld::PerformerOfMarker(int m) const {
  return markers_per_performer_ > 0 ? m / markers_per_performer_ : 0;
}

bool SimWorld::IsWorn(int m) const {
  return m >= 0 && static_cast<size_t>(m) < wear_.size() &&
         wear_[static_cast<size_t>(m)].contrast < 1.0;
}

TimeNs SimWorld::ExposureTimeNs(int64_t k) const {
  return std::llround(static_cast<double>(k) * 1e9 / options_.fps);
}

TimeNs SimWorld::ExposureStartNs(int camera, int64_t k) const {
  if (camera < 0 || camera >= num_cameras()) return ExposureTimeNs(k);
  const size_t c = static_cast<size_t>(camera);
  if (options_.sync == kSyncFreeRun) {
    // The camera's own oscillator paces its frames from its own phase.
    return std::llround(trigger_delay_ns_[c] +
                        static_cast<double>(k) * 1e9 / options_.fps * (1.0 + clock_rate_error_[c]));
  }
  const double jitter_ns =
      options_.trigger_jitter_us * 1e3 *
      NormalFromHash(HashKeys({options_.seed, kTriggerStream, static_cast<uint64_t>(camera),
                               static_cast<uint64_t>(k)}));
  return ExposureTimeNs(k) + std::llround(trigger_delay_ns_[c] + jitter_ns);
}

TimeNs SimWorld::ExposureMidNs(int camera, int64_t k) const {
  return ExposureStartNs(camera, k) + std::llround(options_.exposure_us * 500.0);
}

TimeNs SimWorld::ClockOffsetNs(int camera) const {
  if (camera < 0 || camera >= num_cameras()) return 0;
  return clock_offsets_ns_[static_cast<size_t>(camera)];
}

double SimWorld::ClockRateError(int camera) const {
  if (camera < 0 || camera >= num_cameras()) return 0.0;
  return clock_rate_error_[static_cast<size_t>(camera)];
}

TimeNs SimWorld::DeviceTimestampNs(int camera, int64_t k) const {
  const double jitter_ns =
      options_.clock_jitter_us * 1e3 *
      NormalFromHash(HashKeys(
          {options_.seed, kJitterStream, static_cast<uint64_t>(camera), static_cast<uint64_t>(k)}));
  const double start = static_cast<double>(ExposureStartNs(camera, k));
  return ClockOffsetNs(camera) + std::llround(start * (1.0 + ClockRateError(camera)) + jitter_ns);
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

void SimWorld::FillExposureState(int camera, int64_t k, PerformerState* state) const {
  const double t_start = static_cast<double>(ExposureStartNs(camera, k)) * 1e-9;
  const double exposure_s = options_.exposure_us * 1e-6;
  FillStateAt(t_start + 0.5 * exposure_s, state);
  if (exposure_s <= 0.0) return;
  thread_local PerformerState start, end;
  FillStateAt(t_start, &start);
  FillStateAt(t_start + exposure_s, &end);
  for (size_t m = 0; m < state->markers_world_mm.size(); ++m) {
    state->markers_world_mm[m] = 0.5 * (start.markers_world_mm[m] + end.markers_world_mm[m]);
  }
}

void SimWorld::BodyPosesAt(double t, std::vector<BodyPose>* poses) const {
  poses->resize(static_cast<size_t>(num_performers_));
  if (wand_wave_) {
    (*poses)[0] = wand_wave_->OperatorPoseAt(t);
    return;
  }
  for (int p = 0; p < num_performers_; ++p) {
    (*poses)[static_cast<size_t>(p)] = clip_->PoseAt(t, p);
  }
}

void SimWorld::FillStateAt(double t_seconds, PerformerState* state) const {
  state->time_s = t_seconds;
  state->glints_world.clear();
  if (options_.scene == kSceneFloorFrame) {
    // Nobody in the volume; the frame lies where the crew put it.
    state->world_from_target = FloorFrameFromWorld().Inverse();
    state->world_from_segment.clear();
    state->joint_centers_world_mm.clear();
    state->joint_local_rotations.clear();
    state->capsules_world.clear();
    state->markers_world_mm.resize(target_->markers.size());
    for (size_t m = 0; m < target_->markers.size(); ++m) {
      state->markers_world_mm[m] =
          state->world_from_target * target_->markers[m].position_in_target_mm;
    }
    state->markers_on_bone_world_mm = state->markers_world_mm;
    return;
  }
  FillBodyState(t_seconds, state);
  if (wand_wave_) {
    state->world_from_target = wand_wave_->WorldFromWandAt(t_seconds);
    state->markers_world_mm.resize(target_->markers.size());
    for (size_t m = 0; m < target_->markers.size(); ++m) {
      state->markers_world_mm[m] =
          state->world_from_target * target_->markers[m].position_in_target_mm;
    }
    state->markers_on_bone_world_mm = state->markers_world_mm;
    return;
  }
  state->world_from_target = Rigid3d();
}

void SimWorld::FillBodyState(double t, PerformerState* state) const {
  const Body& body = clip_->body();
  thread_local std::vector<BodyPose> now, sample_poses;
  thread_local std::vector<SoftTissue::SegmentPoses> path;
  thread_local std::vector<Eigen::Vector3d> offsets;
  const bool tissue = !soft_tissue_.empty() && options_.soft_tissue.enabled;
  BodyPosesAt(t, &now);
  const size_t bodies = now.size();
  const size_t segments = bodies * kNumSegments;
  state->world_from_segment.resize(segments);
  state->joint_centers_world_mm.resize(segments);
  state->joint_local_rotations.resize(segments);
  state->capsules_world.resize(segments);
  const bool performer_scene = options_.scene == kScenePerformer;
  if (performer_scene) {
    state->markers_world_mm.resize(marker_set_.markers.size());
    state->markers_on_bone_world_mm.resize(marker_set_.markers.size());
  }
  for (size_t p = 0; p < bodies; ++p) {
    std::array<Rigid3d, kNumSegments> w_now;
    body.ForwardKinematics(now[p], &w_now);
    for (int i = 0; i < kNumSegments; ++i) {
      const size_t s = static_cast<size_t>(i);
      const size_t out = p * kNumSegments + s;
      state->world_from_segment[out] = w_now[s];
      state->joint_centers_world_mm[out] = w_now[s].translation;
      state->joint_local_rotations[out] =
          i == kPelvis ? now[p].world_from_pelvis.rotation : now[p].local_rotation[s];
      state->capsules_world[out] =
          TransformCapsule(w_now[s], body.segments()[s].capsule_in_segment);
    }
    if (!performer_scene) continue;
    if (tissue) {
      // The sampled path stays within the clip: at its start, centred a little later.
      constexpr int kSamples = SoftTissue::kSamples;
      const double centre = std::max(t, kSamples * SoftTissue::kSampleStepS);
      path.resize(2 * kSamples + 1);
      for (int j = -kSamples; j <= kSamples; ++j) {
        BodyPosesAt(centre + j * SoftTissue::kSampleStepS, &sample_poses);
        body.ForwardKinematics(sample_poses[p], &path[static_cast<size_t>(j + kSamples)]);
      }
      soft_tissue_[p]->Offsets(w_now, path, now[p].local_rotation, &offsets);
    }
    const size_t first = p * static_cast<size_t>(markers_per_performer_);
    for (size_t m = 0; m < static_cast<size_t>(markers_per_performer_); ++m) {
      const Rigid3d& pose = w_now[static_cast<size_t>(marker_segment_[m])];
      const Eigen::Vector3d& nominal = marker_set_.markers[m].position_in_segment_mm;
      state->markers_on_bone_world_mm[first + m] = pose * nominal;
      state->markers_world_mm[first + m] = tissue ? pose * (nominal + offsets[m]) : pose * nominal;
    }
  }
  if (performer_scene) {
    for (const Glint& g : glints_) {
      const Rigid3d& pose =
          state->world_from_segment[static_cast<size_t>(g.performer) * kNumSegments +
                                    static_cast<size_t>(g.segment)];
      state->glints_world.push_back(
          {pose * g.position_in_segment_mm, pose.rotation * g.normal_in_segment});
    }
  }
}

RenderScene SimWorld::SceneOf(int camera, int64_t k) const {
  thread_local PerformerState start, mid, end;
  thread_local std::vector<RenderMarker> markers;
  RenderScene scene;
  scene.rig = cameras_;
  scene.floor = true;
  if (options_.empty_volume) {
    markers.clear();
    return scene;
  }
  const double t_start = static_cast<double>(ExposureStartNs(camera, k)) * 1e-9;
  const double exposure_s = options_.exposure_us * 1e-6;
  FillStateAt(t_start + 0.5 * exposure_s, &mid);
  if (exposure_s > 0.0) {
    FillStateAt(t_start, &start);
    FillStateAt(t_start + exposure_s, &end);
  }
  const PerformerState& s0 = exposure_s > 0.0 ? start : mid;
  const PerformerState& s1 = exposure_s > 0.0 ? end : mid;
  markers.resize(mid.markers_world_mm.size());
  for (size_t m = 0; m < markers.size(); ++m) {
    RenderMarker& r = markers[m];
    r = RenderMarker{};
    r.start_world_mm = s0.markers_world_mm[m];
    r.end_world_mm = s1.markers_world_mm[m];
    const Wear& wear = wear_[m];
    r.reflectivity = wear.reflectivity;
    if (wear.contrast < 1.0) {
      // The patch turns with what carries the marker: its segment, or the wand.
      Eigen::Quaterniond rotation = mid.world_from_target.rotation;
      if (options_.scene == kScenePerformer) {
        const size_t p = static_cast<size_t>(PerformerOfMarker(static_cast<int>(m)));
        const size_t s =
            static_cast<size_t>(marker_segment_[m % static_cast<size_t>(markers_per_performer_)]);
        rotation = mid.world_from_segment[p * kNumSegments + s].rotation;
      }
      r.wear_direction_world = rotation * wear.patch_in_segment;
      r.wear_cos_radius = wear.cos_radius;
      r.wear_contrast = wear.contrast;
    }
  }
  scene.markers = markers;
  scene.occluders = mid.capsules_world;
  scene.glints = mid.glints_world;
  return scene;
}

void SimWorld::Render(int camera, int64_t k, uint8_t* pixels, int stride_bytes,
                      std::vector<MarkerView>* truth) const {
  if (camera < 0 || camera >= num_cameras() || pixels == nullptr) {
    if (truth != nullptr) truth->clear();
    return;
  }
  const RenderScene scene = SceneOf(camera, k);
  renderer_.Render(cameras_[static_cast<size_t>(camera)], camera, k, scene, pixels, stride_bytes,
                   truth);
}

void SimWorld::Truth(int camera, int64_t k, std::vector<MarkerView>* truth) const {
  if (truth == nullptr) return;
  if (camera < 0 || camera >= num_cameras() || options_.empty_volume) {
    truth->clear();
    return;
  }
  const RenderScene scene = SceneOf(camera, k);
  renderer_.Truth(cameras_[static_cast<size_t>(camera)], camera, scene, truth);
}

}  // namespace mocap::sim
