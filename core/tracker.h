// SPDX-License-Identifier: Apache-2.0
// Frame-to-frame tracker: links the unlabeled 3D points of successive frames into trajectories
// (constant-velocity prediction, greedy nearest match within a gate). Labels come later from
// the marker-set labeler; this gives every point a slot that stays with the same marker.
#pragma once

#include <vector>

#include "core/status.h"
#include "core/types.h"

namespace mocap {

struct TrackerOptions {
  double match_gate_mm = 25.0;  // Largest distance from the prediction to accept a point.
  // Gate for a slot seen once (no velocity yet): how far a marker may move in one frame
  // (60 mm is 7 m/s at 120 Hz, a fast kick).
  double initial_gate_mm = 60.0;
  int max_gap_frames = 10;  // A slot keeps predicting through gaps up to this long, then ends.

  Status Check() const;
};

class Tracker {
 public:
  explicit Tracker(const TrackerOptions& options);

  // Adds the points of the next frame (frames must come in order, one call per frame; frame
  // numbers count from 0).
  void AddFrame(const FrameSet3D& frame);

  // Where each live, confirmed slot is expected in the next frame (constant velocity). A slot
  // is confirmed once one of its points had three or more rays, so a two-ray ghost never
  // vouches for itself. Fills `predicted_world_mm` (cleared first).
  void Predict(std::vector<Eigen::Vector3d>* predicted_world_mm) const;

  // Trajectories so far; trajectory i is slot i, labelled "M###", starting at the frame its
  // slot opened (first_frame) and ending at its last valid sample once the slot has ended
  // (live slots run to the current frame, invalid samples marking their gaps).
  const std::vector<Trajectory>& trajectories() const { return trajectories_; }
  int64_t num_frames() const { return num_frames_; }

 private:
  struct Slot {
    Eigen::Vector3d last = Eigen::Vector3d::Zero();
    Eigen::Vector3d velocity = Eigen::Vector3d::Zero();  // mm per frame.
    int64_t last_frame = -1;
    bool has_velocity = false;
    bool confirmed = false;
  };
  struct Pair {
    double distance_sq;
    int slot;
    int point;
  };

  void EndSlot(int slot);

  TrackerOptions options_;
  std::vector<Slot> slots_;  // slots_[i] feeds trajectories_[i].
  std::vector<Trajectory> trajectories_;
  std::vector<int> live_;  // Slots still tracked.
  int64_t num_frames_ = 0;
  // Scratch, reused every frame.
  std::vector<Pair> pairs_;
  std::vector<int> point_slot_;
  std::vector<uint8_t> slot_taken_;
  std::vector<int> still_live_;
};

}  // namespace mocap
