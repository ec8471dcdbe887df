// SPDX-License-Identifier: Apache-2.0
// FrameSetAssembler: timestamp grid tracking, slot assignment and in-order frame-set emission.
#include "acquisition/frame_set_assembler.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <string>
#include <utility>

#include "acquisition/internal_util.h"

namespace mocap::acquisition {
namespace {

// Loop gains of each camera's timing tracker, per accepted frame. The phase gain averages
// jitter over about ten frames; the frequency gain k1^2 / 4 makes the second-order loop
// critically damped (a 0.4 % rate error peaks near 0.5 ms of residual at 120 Hz, well inside
// the tolerance, then vanishes).
constexpr double kPhaseGain = 0.1;
constexpr double kFrequencyGain = kPhaseGain * kPhaseGain / 4.0;
// After this many consecutive frames off the grid, or jumped away from the camera's own slot
// sequence, the camera's slot is learned afresh (a clock step, e.g. a PTP re-synchronisation).
constexpr int kRelockAfterRejects = 3;
// A jump of a camera's slot by more than max(max_pending_sets, this) from its previous slot + 1
// needs confirmation (frame ids showing the same gap, or kRelockAfterRejects frames in a row).
constexpr int64_t kMinJumpSlots = 2;
constexpr int64_t kNoSlot = std::numeric_limits<int64_t>::min();
// The tracked period stays within this factor of nominal, whatever the timestamps say.
constexpr double kMaxPeriodFactor = 1.5;
// The reference role (rig time) passes to another camera when the reference ended or is this
// many slots behind the set being emitted.
constexpr int64_t kHandoverLagSlots = 16;

// a - b for frame ids from a device, which may hold anything: wraps instead of overflowing.
int64_t IdDifference(FrameId a, FrameId b) {
  return static_cast<int64_t>(static_cast<uint64_t>(a) - static_cast<uint64_t>(b));
}

}  // namespace

struct FrameSetAssembler::CameraState {
  bool locked = false;    // Slot counting established (first frame, or again after a step).
  bool has_grid = false;  // The grid below has been set at least once.
  bool ended = false;
  int64_t last_slot = kNoSlot;        // Newest slot this camera filled.
  FrameId last_frame_id = 0;          // Frame id of the frame in last_slot.
  int64_t received_at_last_slot = 0;  // stats.frames_received when last_slot was filled.
  int consecutive_rejects = 0;
  // This camera's time grid: frame time of slot s is anchor_rel_ns + (s - anchor_slot) * period.
  double anchor_rel_ns = 0.0;
  int64_t anchor_slot = 0;
  double period_ns = 0.0;
  // Where the grid was (re)locked: a second point to align other cameras' first frames with,
  // so a camera processed long after another (offline) is not aligned by a long extrapolation.
  double lock_rel_ns = 0.0;
  int64_t lock_slot = 0;
  CameraAssemblyStats stats;

  double TimeOf(int64_t slot) const {
    return anchor_rel_ns + static_cast<double>(slot - anchor_slot) * period_ns;
  }
  int64_t NearestSlot(double time_rel_ns) const {
    return anchor_slot + std::llround((time_rel_ns - anchor_rel_ns) / period_ns);
  }
};

Status AssemblerOptions::Check() const {
  if (num_cameras < 1 || num_cameras > kMaxCameras) {
    return Status::Error("assembler options: 'num_cameras' must be in 1.." +
                         std::to_string(kMaxCameras) + ", got " + std::to_string(num_cameras));
  }
  if (!std::isfinite(fps) || fps <= 0) {
    return Status::Error("assembler options: 'fps' must be positive, got " + std::to_string(fps));
  }
  if (!(tolerance_fraction > 0 && tolerance_fraction <= 0.5)) {
    return Status::Error("assembler options: 'tolerance_fraction' must be in (0, 0.5], got " +
                         std::to_string(tolerance_fraction));
  }
  if (max_pending_sets < 0) {
    return Status::Error("assembler options: 'max_pending_sets' must be zero or positive, got " +
                         std::to_string(max_pending_sets));
  }
  return Status::Ok();
}

FrameSetAssembler::FrameSetAssembler(AssemblerOptions options)
    : options_(options),
      nominal_period_ns_(options.fps > 0 ? 1e9 / options.fps : 1e9 / 120.0),
      cameras_(static_cast<size_t>(std::clamp(options.num_cameras, 0, kMaxCameras))) {}

FrameSetAssembler::~FrameSetAssembler() = default;

int64_t FrameSetAssembler::AlignFirstFrame(CameraId camera, double time_rel_ns) const {
  // Round against the frame time, among the lock point and the latest frame of every locked
  // camera, that is nearest: it extrapolates the least period error.
  double best_distance = std::numeric_limits<double>::infinity();
  int64_t best_slot = 0;
  bool found = false;
  for (size_t c = 0; c < cameras_.size(); ++c) {
    const CameraState& other = cameras_[c];
    if (static_cast<CameraId>(c) == camera || !other.locked) continue;
    const std::pair<double, int64_t> points[] = {{other.anchor_rel_ns, other.anchor_slot},
                                                 {other.lock_rel_ns, other.lock_slot}};
    for (const auto& [point_rel_ns, point_slot] : points) {
      const double distance = std::abs(time_rel_ns - point_rel_ns);
      if (distance < best_distance) {
        best_distance = distance;
        best_slot = point_slot + std::llround((time_rel_ns - point_rel_ns) / other.period_ns);
        found = true;
      }
    }
  }
  if (found) return best_slot;
  // Alone: keep counting on the camera's own grid after a step, else this is slot 0.
  const CameraState& self = cameras_[static_cast<size_t>(camera)];
  return self.has_grid ? self.NearestSlot(time_rel_ns) : 0;
}

double FrameSetAssembler::RigTime(int64_t slot) const {
  if (reference_camera_ < 0) return 0.0;
  return cameras_[static_cast<size_t>(reference_camera_)].TimeOf(slot) + reference_shift_ns_;
}

void FrameSetAssembler::UpdateReference(int64_t slot) {
  const CameraState& reference = cameras_[static_cast<size_t>(reference_camera_)];
  if (!reference.ended && reference.last_slot + kHandoverLagSlots >= slot) return;
  int best = -1;
  for (size_t c = 0; c < cameras_.size(); ++c) {
    const CameraState& state = cameras_[c];
    if (state.ended || !state.has_grid) continue;
    if (best < 0 || state.last_slot > cameras_[static_cast<size_t>(best)].last_slot) {
      best = static_cast<int>(c);
    }
  }
  if (best < 0 || best == reference_camera_) return;
  // Keep rig time continuous at this slot across the change of clock.
  reference_shift_ns_ += reference.TimeOf(slot) - cameras_[static_cast<size_t>(best)].TimeOf(slot);
  reference_camera_ = best;
}

FrameSet2D* FrameSetAssembler::PendingSet(int64_t slot) {
  const size_t num_cameras = cameras_.size();
  while (next_slot_ + static_cast<int64_t>(pending_.size()) <= slot) {
    FrameSet2D* set = nullptr;
    if (free_sets_.empty()) {
      storage_.push_back(std::make_unique<FrameSet2D>());
      set = storage_.back().get();
    } else {
      set = free_sets_.back();
      free_sets_.pop_back();
    }
    set->index = next_slot_ + static_cast<int64_t>(pending_.size());
    set->rig_time_ns = 0;
    set->cameras.resize(num_cameras);  // Recycled storage keeps each camera's capacity.
    for (CameraCentroids& entry : set->cameras) {
      entry.present = false;
      entry.frame_id = 0;
      entry.device_timestamp_ns = 0;
      entry.centroids.clear();
    }
    pending_.PushBack(set);
  }
  return pending_[static_cast<size_t>(slot - next_slot_)];
}

int64_t FrameSetAssembler::RelockSlot(CameraId camera, FrameId frame_id, double time_rel_ns) const {
  const CameraState& state = cameras_[static_cast<size_t>(camera)];
  const int64_t aligned = AlignFirstFrame(camera, time_rel_ns);
  if (state.last_slot == kNoSlot) return aligned;
  // The timestamp agrees with the rig (a stall, or a step that brought this clock back in
  // line) when it lands no farther ahead than the newest slot seen and not far behind the
  // camera's own count: trust it.
  const int64_t max_jump = std::max<int64_t>(options_.max_pending_sets, kMinJumpSlots);
  const int64_t expected = state.last_slot + 1;
  if (aligned <= std::max(max_slot_seen_, expected) + max_jump && aligned >= expected - max_jump) {
    return aligned;
  }
  // This camera's clock stepped away from the rig's: continue its slot count instead, from its
  // frame ids when they move forward plausibly, else from the frames it delivered since.
  const int64_t max_id_step = std::max<int64_t>(1000, std::llround(options_.fps * 60.0));
  const int64_t id_step = IdDifference(frame_id, state.last_frame_id);
  if (id_step >= 1 && id_step <= max_id_step) return state.last_slot + id_step;
  return state.last_slot +
         std::max<int64_t>(1, state.stats.frames_received - state.received_at_last_slot);
}

void FrameSetAssembler::Add(CameraId camera, FrameId frame_id, TimeNs device_timestamp_ns,
                            const std::vector<Centroid>& centroids) {
  std::lock_guard<std::mutex> lock(mutex_);
  if (camera < 0 || static_cast<size_t>(camera) >= cameras_.size()) return;
  CameraState& state = cameras_[static_cast<size_t>(camera)];
  ++state.stats.frames_received;
  if (state.ended) {
    ++state.stats.rejected;
    return;
  }
  if (!have_origin_) {
    have_origin_ = true;
    base_ns_ = device_timestamp_ns;
    reference_camera_ = camera;
    next_slot_ = 0;
  }
  const double time_rel_ns = static_cast<double>(device_timestamp_ns - base_ns_);

  // A timestamp far in the future (a glitch) must neither steer the camera's grid nor make us
  // emit millions of empty sets.
  const int64_t max_jump = std::max<int64_t>(1000, std::llround(options_.fps * 60.0));
  const auto is_glitch = [&](int64_t slot) {
    return slot > std::max(next_slot_, max_slot_seen_) + max_jump;
  };
  // Far fewer slots suffice to tell a jump from the camera's own sequence.
  const int64_t max_step = std::max<int64_t>(options_.max_pending_sets, kMinJumpSlots);
  const auto reject = [&state] {
    ++state.stats.rejected;
    if (++state.consecutive_rejects >= kRelockAfterRejects) state.locked = false;
  };

  int64_t slot = 0;
  if (!state.locked) {
    const bool relock = state.has_grid;
    slot =
        relock ? RelockSlot(camera, frame_id, time_rel_ns) : AlignFirstFrame(camera, time_rel_ns);
    if (is_glitch(slot)) {
      ++state.stats.rejected;
      return;
    }
    if (relock) {
      ++state.stats.relocks;
      // Rig time stays continuous across a re-lock of the reference camera: the sets keep
      // their spacing whatever the clock did.
      if (camera == reference_camera_) reference_shift_ns_ += state.TimeOf(slot) - time_rel_ns;
    } else {
      state.period_ns = nominal_period_ns_;
    }
    state.anchor_rel_ns = state.lock_rel_ns = time_rel_ns;
    state.anchor_slot = state.lock_slot = slot;
    state.locked = true;
    state.has_grid = true;
    state.consecutive_rejects = 0;
  } else {
    slot = state.NearestSlot(time_rel_ns);
    const double residual_ns = time_rel_ns - state.TimeOf(slot);
    if (std::abs(residual_ns) > options_.tolerance_fraction * state.period_ns) {
      reject();
      return;
    }
    // Judged against the camera's own sequence: a jump that the frame ids do not confirm (a
    // device drop shows the same gap in both) is a glitch or the start of a clock step; either
    // way it must not move the grid or create sets.
    if (state.last_slot != kNoSlot) {
      const int64_t step = slot - (state.last_slot + 1);
      const bool ids_agree = IdDifference(frame_id, state.last_frame_id) == slot - state.last_slot;
      if ((step > max_step || step < -max_step) && !ids_agree) {
        reject();
        return;
      }
    }
    if (is_glitch(slot)) {
      ++state.stats.rejected;
      return;
    }
    state.consecutive_rejects = 0;
    // Second-order loop pivoting at this slot: the phase branch moves the grid, the frequency
    // branch the period (scaled by the slots since the last frame, over which the phase error
    // of a period error accumulated).
    const double slots_since =
        std::max<double>(1.0, std::abs(static_cast<double>(slot - state.anchor_slot)));
    state.anchor_rel_ns = state.TimeOf(slot) + kPhaseGain * residual_ns;
    state.anchor_slot = slot;
    state.period_ns += kFrequencyGain * residual_ns / slots_since;
    state.period_ns = std::clamp(state.period_ns, nominal_period_ns_ / kMaxPeriodFactor,
                                 nominal_period_ns_ * kMaxPeriodFactor);
  }

  if (slot == state.last_slot) {
    ++state.stats.duplicates;
    return;
  }
  if (slot < next_slot_) {
    ++state.stats.late;
    return;
  }
  FrameSet2D* set = PendingSet(slot);
  CameraCentroids& entry = set->cameras[static_cast<size_t>(camera)];
  if (entry.present) {
    ++state.stats.duplicates;
    return;
  }
  entry.present = true;
  entry.frame_id = frame_id;
  entry.device_timestamp_ns = device_timestamp_ns;
  entry.centroids.assign(centroids.begin(), centroids.end());
  if (state.last_slot == kNoSlot || slot > state.last_slot) {
    state.last_slot = slot;
    state.last_frame_id = frame_id;
    state.received_at_last_slot = state.stats.frames_received;
  }
  max_slot_seen_ = std::max(max_slot_seen_, slot);
  EmitReady();
}

void FrameSetAssembler::EndOfStream(CameraId camera) {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    if (camera < 0 || static_cast<size_t>(camera) >= cameras_.size()) return;
    cameras_[static_cast<size_t>(camera)].ended = true;
    EmitReady();
  }
  ready_cv_.notify_all();  // Also wakes a consumer waiting for the very end.
}

void FrameSetAssembler::EmitReady() {
  const size_t ready_before = ready_.size();
  while (next_slot_ <= max_slot_seen_) {
    const int64_t slot = next_slot_;
    bool can_emit = true;
    for (const CameraState& state : cameras_) {
      // A camera that delivered a later slot has skipped (dropped) this one.
      if (!state.ended && state.last_slot < slot) {
        can_emit = false;
        break;
      }
    }
    if (!can_emit && options_.max_pending_sets > 0 &&
        max_slot_seen_ - slot >= options_.max_pending_sets) {
      can_emit = true;  // Do not hold the fast cameras back on a dead or lagging one.
    }
    if (!can_emit) break;
    EmitFront();
  }
  if (ready_.size() != ready_before) ready_cv_.notify_all();
}

void FrameSetAssembler::EmitFront() {
  FrameSet2D* set = pending_.PopFront();
  UpdateReference(set->index);
  set->rig_time_ns = base_ns_ + std::llround(RigTime(set->index));
  bool complete = true;
  for (size_t c = 0; c < cameras_.size(); ++c) {
    if (set->cameras[c].present) continue;
    complete = false;
    CameraState& state = cameras_[c];
    // An ended camera is only missing from the sets it should still have delivered.
    if (!state.ended || set->index < state.last_slot) ++state.stats.missing;
  }
  ++(complete ? sets_complete_ : sets_incomplete_);
  ready_.PushBack(set);
  ++next_slot_;
}

bool FrameSetAssembler::DoneLocked() const {
  if (!ready_.empty() || next_slot_ <= max_slot_seen_) return false;
  for (const CameraState& state : cameras_) {
    if (!state.ended) return false;
  }
  return true;
}

bool FrameSetAssembler::Done() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return DoneLocked();
}

bool FrameSetAssembler::Next(TimeNs timeout_ns, FrameSet2D* out) {
  std::unique_lock<std::mutex> lock(mutex_);
  ready_cv_.wait_for(lock, ClampTimeout(timeout_ns),
                     [this] { return !ready_.empty() || DoneLocked(); });
  if (ready_.empty()) return false;
  FrameSet2D* set = ready_.PopFront();
  // The caller gets the set; the pool gets the caller's previous storage (and its capacity).
  std::swap(*out, *set);
  free_sets_.push_back(set);
  return true;
}

AssemblerStats FrameSetAssembler::stats() const {
  std::lock_guard<std::mutex> lock(mutex_);
  AssemblerStats stats;
  stats.sets_complete = sets_complete_;
  stats.sets_incomplete = sets_incomplete_;
  if (reference_camera_ >= 0) {
    stats.period_ns = cameras_[static_cast<size_t>(reference_camera_)].period_ns;
  }
  stats.cameras.reserve(cameras_.size());
  for (const CameraState& state : cameras_) {
    stats.cameras.push_back(state.stats);
    if (state.has_grid) {
      stats.cameras.back().offset_ns = state.anchor_rel_ns - RigTime(state.anchor_slot);
      stats.cameras.back().period_ns = state.period_ns;
    }
  }
  return stats;
}

}  // namespace mocap::acquisition
