// SPDX-License-Identifier: Apache-2.0
// FrameSetAssembler: groups the centroids of every camera by device timestamp into FrameSet2D,
// tolerating per-camera clock offsets and jitter, accounting for dropped, late and duplicate
// frames, and never holding a fast camera back on a dead one.
#pragma once

#include <condition_variable>
#include <memory>
#include <mutex>
#include <vector>

#include "acquisition/ring_queue.h"
#include "core/status.h"
#include "core/types.h"

namespace mocap::acquisition {

struct AssemblerOptions {
  int num_cameras = 0;
  // Nominal frame rate of the rig; the period is then tracked from the timestamps.
  double fps = 120.0;
  // A frame is assigned to the nearest slot of the tracked time grid when its residual is
  // within this fraction of the frame period; farther ones are rejected (counted).
  double tolerance_fraction = 0.4;
  // A set is emitted incomplete once any camera is this many frames ahead of it, so a fast
  // camera never waits on a dead or late one. 0 waits for every camera that has not ended
  // (offline, lossless playback: nothing is ever late, memory grows with the lag).
  int max_pending_sets = 8;

  Status Check() const;
};

struct CameraAssemblyStats {
  int64_t frames_received = 0;  // Add() calls for this camera.
  int64_t missing = 0;          // Emitted sets without this camera while it had not ended.
  int64_t late = 0;             // Frames that came after their set was emitted (discarded).
  int64_t duplicates = 0;       // A second frame for a slot or frame id (discarded).
  int64_t rejected = 0;         // Timestamp off the grid, a jump, or after EndOfStream.
  int64_t relocks = 0;          // Times the grid was learned afresh after a clock step.
  double offset_ns = 0.0;       // Learned clock offset from the rig time.
  double period_ns = 0.0;       // Tracked frame period of this camera.
};

struct AssemblerStats {
  int64_t sets_complete = 0;    // Every camera present.
  int64_t sets_incomplete = 0;  // At least one camera absent.
  double period_ns = 0.0;       // Tracked frame period of the reference camera.
  std::vector<CameraAssemblyStats> cameras;
};

// Thread-safe: each camera's worker thread calls Add() / EndOfStream(), one consumer calls
// Next().
//
// Timing model: the rig is synchronised (hardware trigger or PTP), so device timestamps share
// one timebase up to a per-camera offset (up to a few hundred microseconds) and jitter (tens
// of microseconds). Each camera's first frame takes the slot of the nearest frame time of the
// cameras already locked (round((t - t_other) / period) slots from it), which learns its offset
// up to ~0.4 period. From then on each camera keeps its own time grid, tracked through a
// critically damped second-order phase-locked loop on its own (in-order) timestamps (Gardner,
// "Phaselock Techniques", ch. 2): phase and period follow offset changes and a rate a little
// off nominal without drifting, and cameras processed far apart in time (offline) do not
// disturb each other. Rig time is the grid of a reference camera (the first to deliver; the
// role passes on when it ends or falls behind).
//
// Clock steps and glitches: a frame whose slot jumps more than max(max_pending_sets, 2) slots
// from the camera's previous slot + 1 (either way) while its frame id does not show the same
// gap (a device drop does) is rejected without touching the grid or creating sets: one
// glitched timestamp costs that frame only. After kRelockAfterRejects rejected frames in a row
// (off the grid or jumped) the camera re-locks: on the other cameras' grids when its
// timestamps agree with what the rig has seen, otherwise (its own clock stepped) by
// continuing its slot count from the frame ids (or the frames received), keeping rig time
// continuous when it is the reference.
//
// Emission, in slot order: a slot is emitted when every camera that has not ended has
// delivered a frame for it or a later slot (a camera skipping a slot has dropped it), or when
// any camera is max_pending_sets slots ahead of it. A frame for an already emitted slot is
// late. FrameSet2D storage is pooled and swapped with the caller's, so steady state does not
// allocate.
class FrameSetAssembler {
 public:
  explicit FrameSetAssembler(AssemblerOptions options);
  ~FrameSetAssembler();
  FrameSetAssembler(const FrameSetAssembler&) = delete;
  FrameSetAssembler& operator=(const FrameSetAssembler&) = delete;

  void Add(CameraId camera, FrameId frame_id, TimeNs device_timestamp_ns,
           const std::vector<Centroid>& centroids);
  // The camera finished or died: no set waits for it any more.
  void EndOfStream(CameraId camera);

  // Blocks up to timeout_ns for the next set in order. False on timeout or when every camera
  // ended and every set was handed out (then Done() is true). *out's previous storage is
  // recycled.
  bool Next(TimeNs timeout_ns, FrameSet2D* out);
  bool Done() const;

  AssemblerStats stats() const;

 private:
  struct CameraState;

  int64_t AlignFirstFrame(CameraId camera, double time_rel_ns) const;
  int64_t RelockSlot(CameraId camera, FrameId frame_id, double time_rel_ns) const;
  double RigTime(int64_t slot) const;
  void UpdateReference(int64_t slot);
  FrameSet2D* PendingSet(int64_t slot);
  void EmitReady();
  void EmitFront();
  bool DoneLocked() const;

  const AssemblerOptions options_;
  mutable std::mutex mutex_;
  std::condition_variable ready_cv_;

  // Times are relative to the first timestamp seen, which is kept as an integer so large
  // device clocks (PTP epoch nanoseconds) keep full precision in the doubles.
  bool have_origin_ = false;
  TimeNs base_ns_ = 0;
  const double nominal_period_ns_;
  // Rig time is the reference camera's grid plus a shift that keeps it continuous when the
  // reference role passes to another camera.
  int reference_camera_ = -1;
  double reference_shift_ns_ = 0.0;

  std::vector<CameraState> cameras_;
  int64_t next_slot_ = 0;           // Oldest slot not yet emitted.
  int64_t max_slot_seen_ = -1;      // Newest slot any camera delivered.
  RingQueue<FrameSet2D*> pending_;  // Slots next_slot_, next_slot_ + 1, ...
  RingQueue<FrameSet2D*> ready_;    // Emitted, waiting for Next().
  std::vector<FrameSet2D*> free_sets_;
  std::vector<std::unique_ptr<FrameSet2D>> storage_;
  int64_t sets_complete_ = 0;
  int64_t sets_incomplete_ = 0;
};

}  // namespace mocap::acquisition
