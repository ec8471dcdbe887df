// SPDX-License-Identifier: Apache-2.0
// Greedy nearest-neighbour frame-to-frame tracking with constant-velocity prediction.
#include "core/tracker.h"

#include <algorithm>
#include <cstdio>

namespace mocap {

Status TrackerOptions::Check() const {
  if (!(match_gate_mm > 0)) return Status::Error("tracker: match_gate_mm must be > 0");
  if (!(initial_gate_mm > 0)) return Status::Error("tracker: initial_gate_mm must be > 0");
  if (max_gap_frames < 0) return Status::Error("tracker: max_gap_frames must be >= 0");
  return Status::Ok();
}

Tracker::Tracker(const TrackerOptions& options) : options_(options) {}

void Tracker::Predict(std::vector<Eigen::Vector3d>* predicted_world_mm) const {
  predicted_world_mm->clear();
  for (const int s : live_) {
    const Slot& slot = slots_[s];
    if (!slot.confirmed || !slot.has_velocity) continue;
    const int64_t gap = num_frames_ - slot.last_frame;
    predicted_world_mm->push_back(slot.last + slot.velocity * static_cast<double>(gap));
  }
}

void Tracker::EndSlot(int s) {
  // Drop the trailing gap: the trajectory ends at its last valid sample.
  Trajectory& t = trajectories_[s];
  while (!t.residuals_mm.empty() && t.residuals_mm.back() < 0.0) {
    t.positions_world_mm.pop_back();
    t.residuals_mm.pop_back();
    t.camera_masks.pop_back();
  }
}

void Tracker::AddFrame(const FrameSet3D& frame) {
  const int64_t f = num_frames_++;
  // Slots whose gap has grown too long end here.
  still_live_.clear();
  for (const int s : live_) {
    if (f - slots_[s].last_frame > options_.max_gap_frames + 1) {
      EndSlot(s);
    } else {
      still_live_.push_back(s);
    }
  }
  live_.swap(still_live_);

  const double gate_sq = options_.match_gate_mm * options_.match_gate_mm;
  const double initial_gate_sq = options_.initial_gate_mm * options_.initial_gate_mm;
  pairs_.clear();
  for (const int s : live_) {
    const Slot& slot = slots_[s];
    Eigen::Vector3d predicted = slot.last;
    if (slot.has_velocity) predicted += slot.velocity * static_cast<double>(f - slot.last_frame);
    const double slot_gate_sq = slot.has_velocity ? gate_sq : initial_gate_sq;
    for (int p = 0; p < static_cast<int>(frame.points.size()); ++p) {
      const double d = (frame.points[p].position_world_mm - predicted).squaredNorm();
      if (d < slot_gate_sq) pairs_.push_back({d, s, p});
    }
  }
  std::sort(pairs_.begin(), pairs_.end(),
            [](const Pair& a, const Pair& b) { return a.distance_sq < b.distance_sq; });
  point_slot_.assign(frame.points.size(), -1);
  slot_taken_.assign(slots_.size(), 0);
  for (const Pair& pair : pairs_) {
    if (slot_taken_[pair.slot] || point_slot_[pair.point] >= 0) continue;
    slot_taken_[pair.slot] = 1;
    point_slot_[pair.point] = pair.slot;
  }
  // Every live slot gets this frame's sample, a gap unless a point is matched below.
  for (const int s : live_) {
    Trajectory& t = trajectories_[s];
    t.positions_world_mm.emplace_back(Eigen::Vector3d::Zero());
    t.residuals_mm.push_back(-1.0);
    t.camera_masks.push_back(0);
  }
  for (int p = 0; p < static_cast<int>(frame.points.size()); ++p) {
    if (point_slot_[p] >= 0) continue;
    const int s = static_cast<int>(slots_.size());
    point_slot_[p] = s;
    slots_.push_back(Slot{});
    live_.push_back(s);
    Trajectory t;
    char label[16];
    std::snprintf(label, sizeof(label), "M%03d", s + 1);
    t.label = label;
    t.first_frame = f;
    t.positions_world_mm.emplace_back(Eigen::Vector3d::Zero());
    t.residuals_mm.push_back(-1.0);
    t.camera_masks.push_back(0);
    trajectories_.push_back(std::move(t));
  }
  for (int p = 0; p < static_cast<int>(frame.points.size()); ++p) {
    const int s = point_slot_[p];
    const Point3D& point = frame.points[p];
    Slot& slot = slots_[s];
    if (slot.last_frame >= 0) {
      slot.velocity =
          (point.position_world_mm - slot.last) / static_cast<double>(f - slot.last_frame);
      slot.has_velocity = true;
    }
    slot.last = point.position_world_mm;
    slot.last_frame = f;
    slot.confirmed = slot.confirmed || point.NumCameras() >= 3;
    Trajectory& t = trajectories_[s];
    t.positions_world_mm.back() = point.position_world_mm;
    t.residuals_mm.back() = point.residual_mm;
    t.camera_masks.back() = point.camera_mask;
  }
}

}  // namespace mocap
