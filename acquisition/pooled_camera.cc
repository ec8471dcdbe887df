// SPDX-License-Identifier: Apache-2.0
// PooledCamera: buffer pool, bounded delivery queue and producer thread shared by our cameras.
#include "acquisition/pooled_camera.h"

#include <chrono>
#include <utility>

#include "acquisition/internal_util.h"

namespace mocap::acquisition {
namespace {

int BytesPerPixel(PixelFormat format) { return format == PixelFormat::kMono16 ? 2 : 1; }

}  // namespace

PooledCamera::PooledCamera(CameraInfo info) : info_(std::move(info)) {}

PooledCamera::~PooledCamera() {
  // Safety net only: by now the derived part is gone, so a producer still running could call
  // a pure virtual. Derived classes stop in their own destructor; then this is a no-op.
  Stop();
}

Status PooledCamera::Configure(const CameraSettings& settings) {
  if (Status status = settings.Check(); !status.ok()) {
    return Status::Error("camera '" + info_.name + "': " + status.message());
  }
  std::lock_guard<std::mutex> lock(mutex_);
  if (running_) {
    return Status::Error("camera '" + info_.name + "': cannot configure while streaming");
  }
  settings_ = settings;
  return Status::Ok();
}

Status PooledCamera::Start() {
  if (info_.width <= 0 || info_.height <= 0) {
    return Status::Error("camera '" + info_.name + "': image size " + std::to_string(info_.width) +
                         "x" + std::to_string(info_.height) + " is not valid");
  }
  {
    std::lock_guard<std::mutex> lock(mutex_);
    if (running_) return Status::Error("camera '" + info_.name + "': already started");
  }
  // A previous run that ended on its own (end of stream, error) or was stopped leaves a
  // finished (or finishing) thread; the producer clears running_ as it leaves.
  if (producer_.joinable()) producer_.join();

  std::lock_guard<std::mutex> lock(mutex_);
  stride_bytes_ = info_.width * BytesPerPixel(info_.format);
  const size_t buffer_bytes = static_cast<size_t>(stride_bytes_) * info_.height;
  const size_t depth = static_cast<size_t>(settings_.queue_depth);
  // The pool is allocated once and kept across Stop()/Start() while the geometry stays the same.
  // One extra buffer, never handed out, is the scratch a live source renders into when the
  // queue is full: the frame is still produced (so a finite source reaches its end and a
  // device drop is still seen) and then counted as dropped by the queue.
  if (buffers_.size() != depth + 1 || buffers_.front().size() != buffer_bytes) {
    buffers_.assign(depth + 1, std::vector<uint8_t>(buffer_bytes, 0));
  }
  frames_.assign(depth + 1, Frame{});
  held_.assign(depth + 1, false);
  // Both queues can hold every buffer that is ever handed out, so they never grow mid-run.
  free_buffers_.Clear();
  ready_buffers_.Clear();
  free_buffers_.Reserve(depth);
  ready_buffers_.Reserve(depth);
  for (size_t i = 0; i < depth; ++i) free_buffers_.PushBack(static_cast<int>(i));
  end_of_stream_ = false;
  failed_ = false;
  error_.clear();
  stats_ = CameraStats{};
  running_ = true;
  producer_ = std::thread(&PooledCamera::ProducerLoop, this);
  return Status::Ok();
}

void PooledCamera::Stop() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    running_ = false;
    // Consumers blocked in WaitFrame see the end of the stream; the producer blocked on a
    // free buffer (lossless) wakes and exits.
    if (!failed_) end_of_stream_ = true;
  }
  ready_cv_.notify_all();
  free_cv_.notify_all();
  if (producer_.joinable() && producer_.get_id() != std::this_thread::get_id()) producer_.join();
  std::lock_guard<std::mutex> lock(mutex_);
  // Undelivered frames go back to the pool; buffers stay allocated so frames the consumer
  // still holds do not dangle.
  while (!ready_buffers_.empty()) free_buffers_.PushBack(ready_buffers_.PopFront());
}

void PooledCamera::PaceToTimestamp(TimeNs stream_time_ns) {
  std::this_thread::sleep_until(pace_start_ + std::chrono::nanoseconds(stream_time_ns));
}

void PooledCamera::ProducerLoop() {
  const PixelFormat format = info_.format;
  const int scratch = static_cast<int>(buffers_.size()) - 1;
  pace_start_ = std::chrono::steady_clock::now();
  for (int64_t sequence = 0; running_; ++sequence) {
    PaceBeforeFrame(sequence);
    int index = scratch;
    {
      std::unique_lock<std::mutex> lock(mutex_);
      if (settings_.lossless) {
        free_cv_.wait(lock, [this] { return !running_ || !free_buffers_.empty(); });
      }
      if (!running_) return;
      // A live source with a slow consumer renders into the scratch buffer: like a real
      // camera, the frame exists but is lost.
      if (!free_buffers_.empty()) index = free_buffers_.PopFront();
    }

    uint8_t* pixels = buffers_[static_cast<size_t>(index)].data();
    Frame& frame = frames_[static_cast<size_t>(index)];
    frame = Frame{};
    std::string error;
    const ProduceResult result = ProduceFrame(sequence, pixels, stride_bytes_, &frame, &error);
    // The image view always describes our buffer, whatever the derived class wrote.
    frame.image = ImageView{pixels, info_.width, info_.height, stride_bytes_, format};
    if (frame.host_receive_ns == 0) frame.host_receive_ns = SteadyNowNs();

    {
      std::lock_guard<std::mutex> lock(mutex_);
      switch (result) {
        case ProduceResult::kFrame:
          if (index == scratch) {
            ++stats_.dropped_by_queue;
          } else {
            ready_buffers_.PushBack(index);
          }
          break;
        case ProduceResult::kSkip:
          ++stats_.dropped_by_device;
          break;
        case ProduceResult::kEndOfStream:
          end_of_stream_ = true;
          running_ = false;  // The run is over: Start() may begin the next one.
          break;
        case ProduceResult::kError:
          failed_ = true;
          error_ = error.empty() ? "camera '" + info_.name + "' failed" : error;
          running_ = false;
          break;
      }
      if (index != scratch && result != ProduceResult::kFrame) free_buffers_.PushBack(index);
    }
    if (result == ProduceResult::kFrame) {
      ready_cv_.notify_one();
    } else if (result == ProduceResult::kEndOfStream || result == ProduceResult::kError) {
      ready_cv_.notify_all();
      return;
    }
  }
}

WaitResult PooledCamera::WaitFrame(TimeNs timeout_ns, Frame* frame) {
  std::unique_lock<std::mutex> lock(mutex_);
  const bool woke = ready_cv_.wait_for(lock, ClampTimeout(timeout_ns), [this] {
    return !ready_buffers_.empty() || end_of_stream_ || failed_ || !running_;
  });
  if (!woke) return WaitResult::kTimeout;
  // Frames produced before an error or the end of the stream are still delivered first.
  if (!ready_buffers_.empty()) {
    const int index = ready_buffers_.PopFront();
    held_[static_cast<size_t>(index)] = true;
    *frame = frames_[static_cast<size_t>(index)];
    ++stats_.delivered;
    return WaitResult::kFrame;
  }
  if (failed_) return WaitResult::kError;
  if (end_of_stream_) return WaitResult::kEndOfStream;
  error_ = "camera '" + info_.name + "' is not started";
  return WaitResult::kError;
}

void PooledCamera::ReleaseFrame(const Frame& frame) {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    int index = -1;
    for (size_t i = 0; i + 1 < buffers_.size(); ++i) {  // The scratch is never handed out.
      if (buffers_[i].data() == frame.image.data) index = static_cast<int>(i);
    }
    if (index < 0) return;  // Not one of ours (or a default Frame): nothing to return.
    // A second release of the same frame, or a frame of a previous run, must not put the
    // buffer in the pool twice.
    if (!held_[static_cast<size_t>(index)]) return;
    held_[static_cast<size_t>(index)] = false;
    free_buffers_.PushBack(index);
  }
  free_cv_.notify_one();
}

CameraStats PooledCamera::stats() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return stats_;
}

std::string PooledCamera::last_error() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return error_;
}

}  // namespace mocap::acquisition
