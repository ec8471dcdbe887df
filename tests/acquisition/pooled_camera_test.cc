// SPDX-License-Identifier: Apache-2.0
// Tests of PooledCamera through a small counter-pattern camera: order, lossless and live
// behaviour, drop accounting, end of stream, errors and Stop().
#include "acquisition/pooled_camera.h"

#include <chrono>
#include <future>
#include <thread>

#include <gtest/gtest.h>

#include "common/alloc_counter.h"

namespace mocap::acquisition {
namespace {

using std::chrono::milliseconds;

constexpr TimeNs kSecondNs = 1'000'000'000;

struct CounterOptions {
  int64_t frames = -1;     // End of stream after this many sequences; -1 never.
  int64_t error_at = -1;   // ProduceFrame fails at this sequence.
  int64_t skip_every = 0;  // Sequences divisible by this (and > 0) are device drops.
  milliseconds pace{0};    // Sleep before each frame (a live source).
  PixelFormat format = PixelFormat::kMono8;
};

// Pixel (x, y) of sequence s is (s + 3x + 7y) mod 256 (Mono16: times 257), device time
// s milliseconds, frame id s.
uint16_t Expected(int64_t sequence, int x, int y) {
  return static_cast<uint16_t>((sequence + 3 * x + 7 * y) & 0xFF);
}

class CounterCamera : public PooledCamera {
 public:
  explicit CounterCamera(CounterOptions options)
      : PooledCamera(CameraInfo{"counter", "counter", "test", 13, 5, options.format}),
        options_(options) {}
  ~CounterCamera() override { Stop(); }

 protected:
  ProduceResult ProduceFrame(int64_t sequence, uint8_t* pixels, int stride_bytes, Frame* frame,
                             std::string* error) override {
    if (options_.frames >= 0 && sequence >= options_.frames) return ProduceResult::kEndOfStream;
    if (sequence == options_.error_at) {
      *error = "counter: failure at " + std::to_string(sequence);
      return ProduceResult::kError;
    }
    if (options_.skip_every > 0 && sequence > 0 && sequence % options_.skip_every == 0) {
      return ProduceResult::kSkip;
    }
    for (int y = 0; y < info().height; ++y) {
      for (int x = 0; x < info().width; ++x) {
        const uint16_t value = Expected(sequence, x, y);
        if (info().format == PixelFormat::kMono8) {
          pixels[y * stride_bytes + x] = static_cast<uint8_t>(value);
        } else {
          const uint16_t wide = static_cast<uint16_t>(value * 257);
          pixels[y * stride_bytes + 2 * x] = static_cast<uint8_t>(wide & 0xFF);
          pixels[y * stride_bytes + 2 * x + 1] = static_cast<uint8_t>(wide >> 8);
        }
      }
    }
    frame->frame_id = sequence;
    frame->device_timestamp_ns = sequence * 1'000'000;
    return ProduceResult::kFrame;
  }
  void PaceBeforeFrame(int64_t /*sequence*/) override {
    if (options_.pace.count() > 0) std::this_thread::sleep_for(options_.pace);
  }

 private:
  CounterOptions options_;
};

bool PixelsMatch(const Frame& frame) {
  for (int y = 0; y < frame.image.height; ++y) {
    const uint8_t* row = frame.image.Row(y);
    for (int x = 0; x < frame.image.width; ++x) {
      const uint16_t want = Expected(frame.frame_id, x, y);
      if (frame.image.format == PixelFormat::kMono8) {
        if (row[x] != want) return false;
      } else {
        const int got = row[2 * x] | (row[2 * x + 1] << 8);
        if (got != want * 257) return false;
      }
    }
  }
  return true;
}

CameraSettings Settings(bool lossless, int queue_depth) {
  CameraSettings settings;
  settings.lossless = lossless;
  settings.queue_depth = queue_depth;
  return settings;
}

TEST(PooledCamera, DeliversFramesInOrderThenEndOfStream) {
  CounterCamera camera({.frames = 40});
  ASSERT_TRUE(camera.Configure(Settings(true, 4)).ok());
  ASSERT_TRUE(camera.Start().ok());
  Frame frame;
  for (int64_t k = 0; k < 40; ++k) {
    ASSERT_EQ(camera.WaitFrame(kSecondNs, &frame), WaitResult::kFrame) << k;
    EXPECT_EQ(frame.frame_id, k);
    EXPECT_EQ(frame.device_timestamp_ns, k * 1'000'000);
    EXPECT_EQ(frame.image.width, 13);
    EXPECT_EQ(frame.image.height, 5);
    EXPECT_EQ(frame.image.stride_bytes, 13);
    EXPECT_GT(frame.host_receive_ns, 0);
    EXPECT_TRUE(PixelsMatch(frame)) << "frame " << k;
    camera.ReleaseFrame(frame);
  }
  EXPECT_EQ(camera.WaitFrame(kSecondNs, &frame), WaitResult::kEndOfStream);
  EXPECT_EQ(camera.WaitFrame(kSecondNs, &frame), WaitResult::kEndOfStream);
  const CameraStats stats = camera.stats();
  EXPECT_EQ(stats.delivered, 40);
  EXPECT_EQ(stats.dropped_by_queue, 0);
  EXPECT_EQ(stats.dropped_by_device, 0);
}

TEST(PooledCamera, Mono16BuffersHoldTwoBytesPerPixel) {
  CounterCamera camera({.frames = 3, .format = PixelFormat::kMono16});
  ASSERT_TRUE(camera.Configure(Settings(true, 2)).ok());
  ASSERT_TRUE(camera.Start().ok());
  Frame frame;
  for (int64_t k = 0; k < 3; ++k) {
    ASSERT_EQ(camera.WaitFrame(kSecondNs, &frame), WaitResult::kFrame);
    EXPECT_EQ(frame.image.stride_bytes, 26);
    EXPECT_EQ(frame.image.format, PixelFormat::kMono16);
    EXPECT_TRUE(PixelsMatch(frame));
    camera.ReleaseFrame(frame);
  }
  EXPECT_EQ(camera.WaitFrame(kSecondNs, &frame), WaitResult::kEndOfStream);
}

TEST(PooledCamera, LosslessSlowConsumerLosesNothing) {
  CounterCamera camera({.frames = 30});
  ASSERT_TRUE(camera.Configure(Settings(true, 2)).ok());
  ASSERT_TRUE(camera.Start().ok());
  Frame frame;
  int64_t expected_id = 0;
  while (camera.WaitFrame(kSecondNs, &frame) == WaitResult::kFrame) {
    EXPECT_EQ(frame.frame_id, expected_id++);
    EXPECT_TRUE(PixelsMatch(frame));
    std::this_thread::sleep_for(milliseconds(2));  // Slower than the producer.
    camera.ReleaseFrame(frame);
  }
  EXPECT_EQ(expected_id, 30);
  EXPECT_EQ(camera.stats().dropped_by_queue, 0);
}

TEST(PooledCamera, LiveSlowConsumerDropsAreCounted) {
  constexpr int64_t kFrames = 120;
  CounterCamera camera({.frames = kFrames, .pace = milliseconds(1)});
  ASSERT_TRUE(camera.Configure(Settings(false, 2)).ok());
  ASSERT_TRUE(camera.Start().ok());
  Frame frame;
  int64_t delivered = 0, previous_id = -1, gaps = 0;
  while (camera.WaitFrame(kSecondNs, &frame) == WaitResult::kFrame) {
    EXPECT_GT(frame.frame_id, previous_id);
    gaps += frame.frame_id - previous_id - 1;
    previous_id = frame.frame_id;
    EXPECT_TRUE(PixelsMatch(frame));  // A held buffer is never overwritten.
    ++delivered;
    std::this_thread::sleep_for(milliseconds(4));  // About four times slower than the camera.
    camera.ReleaseFrame(frame);
  }
  const CameraStats stats = camera.stats();
  EXPECT_EQ(stats.delivered, delivered);
  EXPECT_GT(stats.dropped_by_queue, 0);
  // Every sequence was either delivered or dropped by the queue, and the gaps in the ids the
  // consumer saw are exactly those drops (plus any after the last delivered frame).
  EXPECT_EQ(stats.delivered + stats.dropped_by_queue, kFrames);
  EXPECT_EQ(gaps + (kFrames - 1 - previous_id), stats.dropped_by_queue);
}

TEST(PooledCamera, SkippedFramesCountAsDeviceDrops) {
  CounterCamera camera({.frames = 20, .skip_every = 4});  // Skips 4, 8, 12, 16.
  ASSERT_TRUE(camera.Configure(Settings(true, 3)).ok());
  ASSERT_TRUE(camera.Start().ok());
  Frame frame;
  std::vector<int64_t> ids;
  while (camera.WaitFrame(kSecondNs, &frame) == WaitResult::kFrame) {
    ids.push_back(frame.frame_id);
    camera.ReleaseFrame(frame);
  }
  const std::vector<int64_t> expected = {0, 1, 2, 3, 5, 6, 7, 9, 10, 11, 13, 14, 15, 17, 18, 19};
  EXPECT_EQ(ids, expected);
  EXPECT_EQ(camera.stats().dropped_by_device, 4);
}

TEST(PooledCamera, ProducerErrorIsReportedAfterQueuedFrames) {
  CounterCamera camera({.error_at = 5});
  ASSERT_TRUE(camera.Configure(Settings(true, 8)).ok());
  ASSERT_TRUE(camera.Start().ok());
  std::this_thread::sleep_for(milliseconds(20));  // Let the producer reach the failure.
  Frame frame;
  for (int64_t k = 0; k < 5; ++k) {
    ASSERT_EQ(camera.WaitFrame(kSecondNs, &frame), WaitResult::kFrame);
    EXPECT_EQ(frame.frame_id, k);
    camera.ReleaseFrame(frame);
  }
  EXPECT_EQ(camera.WaitFrame(kSecondNs, &frame), WaitResult::kError);
  EXPECT_EQ(camera.last_error(), "counter: failure at 5");
}

TEST(PooledCamera, StopUnblocksConsumerAndProducer) {
  CounterCamera camera({});  // Endless.
  ASSERT_TRUE(camera.Configure(Settings(true, 2)).ok());
  ASSERT_TRUE(camera.Start().ok());
  Frame held_a, held_b;
  ASSERT_EQ(camera.WaitFrame(kSecondNs, &held_a), WaitResult::kFrame);
  ASSERT_EQ(camera.WaitFrame(kSecondNs, &held_b), WaitResult::kFrame);
  // Both buffers are held: the producer waits for one, the consumer waits for a frame.
  auto waiter = std::async(std::launch::async, [&camera] {
    Frame frame;
    return camera.WaitFrame(30 * kSecondNs, &frame);
  });
  EXPECT_EQ(waiter.wait_for(milliseconds(50)), std::future_status::timeout);
  const auto start = std::chrono::steady_clock::now();
  camera.Stop();
  ASSERT_EQ(waiter.wait_for(std::chrono::seconds(2)), std::future_status::ready);
  EXPECT_EQ(waiter.get(), WaitResult::kEndOfStream);
  EXPECT_LT(std::chrono::steady_clock::now() - start, std::chrono::seconds(2));
  camera.Stop();  // Idempotent.
  // Held frames stay readable after Stop (the pool is not freed).
  EXPECT_TRUE(PixelsMatch(held_a));
  EXPECT_TRUE(PixelsMatch(held_b));
}

TEST(PooledCamera, RestartsFromTheFirstFrame) {
  CounterCamera camera({.frames = 5});
  ASSERT_TRUE(camera.Configure(Settings(true, 2)).ok());
  for (int run = 0; run < 2; ++run) {
    ASSERT_TRUE(camera.Start().ok());
    Frame frame;
    int64_t count = 0;
    while (camera.WaitFrame(kSecondNs, &frame) == WaitResult::kFrame) {
      EXPECT_EQ(frame.frame_id, count++);
      camera.ReleaseFrame(frame);
    }
    EXPECT_EQ(count, 5) << "run " << run;
    camera.Stop();
  }
}

TEST(PooledCamera, StartsAgainAfterEndingOnItsOwn) {
  // No Stop() in between: the stream ended (or failed) by itself, and Start() begins anew.
  CounterCamera finite({.frames = 5});
  ASSERT_TRUE(finite.Configure(Settings(true, 2)).ok());
  for (int run = 0; run < 3; ++run) {
    const Status started = finite.Start();
    ASSERT_TRUE(started.ok()) << "run " << run << ": " << started.message();
    Frame frame;
    int64_t count = 0;
    WaitResult result;
    while ((result = finite.WaitFrame(kSecondNs, &frame)) == WaitResult::kFrame) {
      EXPECT_EQ(frame.frame_id, count++);
      EXPECT_TRUE(PixelsMatch(frame));
      finite.ReleaseFrame(frame);
    }
    EXPECT_EQ(result, WaitResult::kEndOfStream);
    EXPECT_EQ(count, 5) << "run " << run;
    EXPECT_EQ(finite.stats().delivered, 5) << "run " << run;
  }

  CounterCamera failing({.error_at = 2});
  ASSERT_TRUE(failing.Configure(Settings(true, 4)).ok());
  for (int run = 0; run < 2; ++run) {
    const Status started = failing.Start();
    ASSERT_TRUE(started.ok()) << "run " << run << ": " << started.message();
    Frame frame;
    int64_t count = 0;
    WaitResult result;
    while ((result = failing.WaitFrame(kSecondNs, &frame)) == WaitResult::kFrame) {
      EXPECT_EQ(frame.frame_id, count++);
      failing.ReleaseFrame(frame);
    }
    EXPECT_EQ(result, WaitResult::kError);
    EXPECT_EQ(count, 2);
    EXPECT_EQ(failing.last_error(), "counter: failure at 2");
  }
  // A camera that ended by itself can be reconfigured before its next start.
  EXPECT_TRUE(finite.Configure(Settings(true, 3)).ok());
}

TEST(PooledCamera, SteadyStateWaitAndReleaseDoNotAllocate) {
  // Counts allocations on every thread, the producer's included, over enough cycles that a
  // node-based queue would have had to allocate.
  for (const bool lossless : {true, false}) {
    SCOPED_TRACE(lossless ? "lossless" : "live");
    CounterCamera camera({});  // Endless.
    ASSERT_TRUE(camera.Configure(Settings(lossless, 4)).ok());
    ASSERT_TRUE(camera.Start().ok());
    Frame frame;
    for (int k = 0; k < 200; ++k) {  // Warm-up.
      ASSERT_EQ(camera.WaitFrame(kSecondNs, &frame), WaitResult::kFrame);
      camera.ReleaseFrame(frame);
    }
    alloc_test::AllocationCounter allocations;
    int64_t previous_id = frame.frame_id;
    for (int k = 0; k < 2000; ++k) {
      ASSERT_EQ(camera.WaitFrame(kSecondNs, &frame), WaitResult::kFrame);
      EXPECT_GT(frame.frame_id, previous_id);
      previous_id = frame.frame_id;
      camera.ReleaseFrame(frame);
    }
    EXPECT_EQ(allocations.Stop(), 0);
    camera.Stop();
  }
}

TEST(PooledCamera, WaitTimesOutWhenNothingArrives) {
  CounterCamera camera({.pace = milliseconds(300)});
  ASSERT_TRUE(camera.Configure(Settings(false, 2)).ok());
  ASSERT_TRUE(camera.Start().ok());
  Frame frame;
  const auto start = std::chrono::steady_clock::now();
  EXPECT_EQ(camera.WaitFrame(20'000'000, &frame), WaitResult::kTimeout);
  const auto waited = std::chrono::steady_clock::now() - start;
  EXPECT_GE(waited, milliseconds(19));
  EXPECT_LT(waited, milliseconds(250));
}

TEST(PooledCamera, WaitBeforeStartIsAnError) {
  CounterCamera camera({.frames = 1});
  Frame frame;
  EXPECT_EQ(camera.WaitFrame(1'000'000, &frame), WaitResult::kError);
  EXPECT_NE(camera.last_error().find("not started"), std::string::npos);
}

TEST(PooledCamera, DoubleReleaseDoesNotDuplicateBuffers) {
  CounterCamera camera({.frames = 10});
  ASSERT_TRUE(camera.Configure(Settings(true, 2)).ok());
  ASSERT_TRUE(camera.Start().ok());
  Frame first;
  ASSERT_EQ(camera.WaitFrame(kSecondNs, &first), WaitResult::kFrame);
  camera.ReleaseFrame(first);
  camera.ReleaseFrame(first);
  camera.ReleaseFrame(Frame{});  // Not ours: ignored.
  // With a duplicated buffer two frames in flight would share pixels; check every frame's
  // content while holding the previous one.
  Frame previous;
  ASSERT_EQ(camera.WaitFrame(kSecondNs, &previous), WaitResult::kFrame);
  Frame frame;
  while (camera.WaitFrame(kSecondNs, &frame) == WaitResult::kFrame) {
    EXPECT_NE(frame.image.data, previous.image.data);
    EXPECT_TRUE(PixelsMatch(previous));
    camera.ReleaseFrame(previous);
    previous = frame;
  }
}

TEST(PooledCamera, ConfigureRejectsBadSettingsAndStreaming) {
  CounterCamera camera({});
  CameraSettings bad;
  bad.queue_depth = 0;
  const Status status = camera.Configure(bad);
  EXPECT_FALSE(status.ok());
  EXPECT_NE(status.message().find("queue_depth"), std::string::npos) << status.message();
  ASSERT_TRUE(camera.Configure(Settings(true, 2)).ok());
  ASSERT_TRUE(camera.Start().ok());
  EXPECT_FALSE(camera.Configure(Settings(true, 3)).ok());
  EXPECT_FALSE(camera.Start().ok());
  camera.Stop();
}

}  // namespace
}  // namespace mocap::acquisition
