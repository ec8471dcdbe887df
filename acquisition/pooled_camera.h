// SPDX-License-Identifier: Apache-2.0
// PooledCamera: the shared machinery of cameras whose frames are produced by a thread of ours
// (simulated cameras, image-sequence playback): a fixed pool of frame buffers allocated at
// Start(), a bounded delivery queue, drop accounting, lossless or live behaviour. A backend
// derives from it and implements ProduceFrame(); nothing is allocated per frame.
//
// Start() may be called again after Stop() or after the stream ended on its own (end of
// stream, error): the next run begins at sequence 0. Frames of a previous run must not be used
// after the next Start(); releasing one then is ignored.
#pragma once

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "acquisition/camera_backend.h"
#include "acquisition/ring_queue.h"

namespace mocap::acquisition {

class PooledCamera : public Camera {
 public:
  explicit PooledCamera(CameraInfo info);
  ~PooledCamera() override;  // Derived classes must call Stop() in their destructor.

  const CameraInfo& info() const override { return info_; }
  Status Configure(const CameraSettings& settings) override;
  Status Start() override;
  void Stop() override;
  WaitResult WaitFrame(TimeNs timeout_ns, Frame* frame) override;
  void ReleaseFrame(const Frame& frame) override;
  CameraStats stats() const override;
  std::string last_error() const override;

 protected:
  enum class ProduceResult { kFrame, kSkip, kEndOfStream, kError };
  // Called on the producer thread for frame number `sequence` (0, 1, 2, ...). Fill `pixels`
  // (info().width x info().height, `stride_bytes` per row, Mono8 or Mono16 per info().format)
  // and the frame's timestamps and frame id. kSkip means the device dropped this frame
  // (counted in dropped_by_device, nothing delivered). On kError set *error.
  virtual ProduceResult ProduceFrame(int64_t sequence, uint8_t* pixels, int stride_bytes,
                                     Frame* frame, std::string* error) = 0;
  // Live sources pace production; the default produces as fast as the consumer allows.
  // Called before each frame with the sequence number; may sleep.
  virtual void PaceBeforeFrame(int64_t /*sequence*/) {}
  // For PaceBeforeFrame() of a live source: sleeps until `stream_time_ns` after the start of
  // the run (when sequence 0 was about to be produced), so a frame stamped t after the first
  // one is produced t after it. Producer thread only.
  void PaceToTimestamp(TimeNs stream_time_ns);

  const CameraSettings& settings() const { return settings_; }

 private:
  void ProducerLoop();

  CameraInfo info_;
  CameraSettings settings_;
  int stride_bytes_ = 0;
  std::vector<std::vector<uint8_t>> buffers_;
  std::vector<Frame> frames_;  // Metadata of each buffer while in flight.
  // Buffer indices; reserved at Start() for the whole pool, so pushes never allocate.
  RingQueue<int> free_buffers_;   // Guarded by mutex_.
  RingQueue<int> ready_buffers_;  // Guarded by mutex_.
  std::vector<bool> held_;        // Buffer handed to the consumer. Guarded by mutex_.
  std::chrono::steady_clock::time_point pace_start_;  // Producer thread only.
  mutable std::mutex mutex_;
  std::condition_variable ready_cv_;
  std::condition_variable free_cv_;
  std::thread producer_;
  // Between Start() and Stop() or the producer's own end (end of stream, error).
  std::atomic<bool> running_{false};
  bool end_of_stream_ = false;  // Guarded by mutex_.
  bool failed_ = false;         // Guarded by mutex_.
  std::string error_;           // Guarded by mutex_.
  CameraStats stats_;           // Guarded by mutex_.
};

}  // namespace mocap::acquisition
