// SPDX-License-Identifier: Apache-2.0
// Tests of CaptureSession with fake PooledCamera cameras that image one bright disc at a known
// position per frame: sets in order with the right centroids, a camera failing mid-run, Stop()
// mid-stream, Finished() at the end of the stream.
#include "acquisition/capture_session.h"

#include <chrono>
#include <cmath>
#include <memory>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include <gtest/gtest.h>

#include "acquisition/pooled_camera.h"

namespace mocap::acquisition {
namespace {

using Clock = std::chrono::steady_clock;

constexpr int kWidth = 64;
constexpr int kHeight = 48;
constexpr double kFps = 120.0;
constexpr double kPeriodNs = 1e9 / kFps;
constexpr TimeNs kBaseNs = 1'700'000'000'000'000'000;  // PTP-like epoch nanoseconds.
constexpr TimeNs kMillisecondNs = 1'000'000;

// Centre of camera c's disc in frame k, on the half-pixel lattice: the disc below is then
// mirror-symmetric about it, so its intensity-weighted centroid is exactly this point.
struct Point {
  double x_px;
  double y_px;
};
Point DiscCentre(int camera, int64_t k) {
  return {16.0 + 0.5 * static_cast<double>((k + 3 * camera) % 40),
          12.0 + 0.5 * static_cast<double>((2 * k + camera) % 30)};
}

struct DiscOptions {
  int camera = 0;
  int64_t frames = -1;   // End of stream after this many frames; -1 never ends.
  int64_t fail_at = -1;  // The sensor fails at this frame.
  bool paced = false;    // Frames leave at their timestamps (a live camera).
};

// Background 10, a disc of radius 3 px at level 220 (pixels whose centre lies within it).
class DiscCamera : public PooledCamera {
 public:
  explicit DiscCamera(DiscOptions options)
      : PooledCamera(CameraInfo{std::to_string(options.camera),
                                "disc_" + std::to_string(options.camera), "test", kWidth, kHeight,
                                PixelFormat::kMono8}),
        options_(options) {}
  ~DiscCamera() override { Stop(); }

 protected:
  ProduceResult ProduceFrame(int64_t sequence, uint8_t* pixels, int stride_bytes, Frame* frame,
                             std::string* error) override {
    if (options_.frames >= 0 && sequence >= options_.frames) return ProduceResult::kEndOfStream;
    if (sequence == options_.fail_at) {
      *error = "disc camera " + std::to_string(options_.camera) + ": sensor failure at frame " +
               std::to_string(sequence);
      return ProduceResult::kError;
    }
    const Point centre = DiscCentre(options_.camera, sequence);
    for (int y = 0; y < kHeight; ++y) {
      for (int x = 0; x < kWidth; ++x) {
        const double dx = x - centre.x_px;
        const double dy = y - centre.y_px;
        pixels[y * stride_bytes + x] = static_cast<uint8_t>(dx * dx + dy * dy <= 9.0 ? 220 : 10);
      }
    }
    frame->frame_id = sequence;
    frame->camera_id = options_.camera;
    frame->device_timestamp_ns = kBaseNs + StreamTimeNs(sequence) + 40'000 * options_.camera;
    return ProduceResult::kFrame;
  }

  void PaceBeforeFrame(int64_t sequence) override {
    if (options_.paced) PaceToTimestamp(StreamTimeNs(sequence));
  }

 private:
  static TimeNs StreamTimeNs(int64_t sequence) {
    return std::llround(static_cast<double>(sequence) * kPeriodNs);
  }

  DiscOptions options_;
};

std::vector<std::unique_ptr<Camera>> MakeCameras(std::vector<DiscOptions> options) {
  std::vector<std::unique_ptr<Camera>> cameras;
  for (const DiscOptions& o : options) cameras.push_back(std::make_unique<DiscCamera>(o));
  return cameras;
}

CaptureSessionOptions SessionOptions(bool lossless) {
  CaptureSessionOptions options;
  options.camera.fps = kFps;
  options.camera.lossless = lossless;
  options.camera.queue_depth = 4;
  options.fps = kFps;
  return options;
}

// Pulls sets until the session is finished (or a generous deadline passes).
std::vector<FrameSet2D> DrainUntilFinished(CaptureSession& session) {
  std::vector<FrameSet2D> sets;
  FrameSet2D set;
  const auto deadline = Clock::now() + std::chrono::seconds(15);
  while (!session.Finished() && Clock::now() < deadline) {
    if (session.Next(100 * kMillisecondNs, &set)) sets.push_back(set);
  }
  EXPECT_TRUE(session.Finished()) << "the session did not finish";
  return sets;
}

// Camera c's entry of set k holds frame k and one centroid at the disc's centre.
void ExpectDiscSeen(const FrameSet2D& set, int camera) {
  const CameraCentroids& entry = set.cameras[static_cast<size_t>(camera)];
  ASSERT_TRUE(entry.present) << "set " << set.index << " camera " << camera;
  EXPECT_EQ(entry.frame_id, set.index);
  ASSERT_EQ(entry.centroids.size(), 1u) << "set " << set.index << " camera " << camera;
  const Point centre = DiscCentre(camera, set.index);
  EXPECT_NEAR(entry.centroids[0].x_px, centre.x_px, 1e-9);
  EXPECT_NEAR(entry.centroids[0].y_px, centre.y_px, 1e-9);
  EXPECT_EQ(entry.centroids[0].quality, CentroidQuality::kGood);
}

TEST(CaptureSession, FramesFlowToSetsInOrderWithTheirCentroids) {
  constexpr int kCameras = 3;
  constexpr int kFrames = 60;
  std::vector<DiscOptions> options;
  for (int c = 0; c < kCameras; ++c) options.push_back({.camera = c, .frames = kFrames});
  auto session = CaptureSession::Start(MakeCameras(options), SessionOptions(true));
  ASSERT_TRUE(session.ok()) << session.message();
  CaptureSession& capture = **session;
  ASSERT_EQ(capture.num_cameras(), kCameras);

  std::vector<FrameSet2D> sets;
  FrameSet2D set;
  ASSERT_TRUE(capture.Next(5000 * kMillisecondNs, &set));
  sets.push_back(set);
  // The workers soon deliver everything, but the sets not yet pulled keep the session open.
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  EXPECT_FALSE(capture.Finished());
  for (FrameSet2D& rest : DrainUntilFinished(capture)) sets.push_back(std::move(rest));
  EXPECT_FALSE(capture.Next(0, &set));

  ASSERT_EQ(static_cast<int>(sets.size()), kFrames);
  for (int k = 0; k < kFrames; ++k) {
    const FrameSet2D& frame_set = sets[static_cast<size_t>(k)];
    ASSERT_EQ(frame_set.index, k);
    ASSERT_EQ(static_cast<int>(frame_set.cameras.size()), kCameras);
    for (int c = 0; c < kCameras; ++c) ExpectDiscSeen(frame_set, c);
  }
  EXPECT_EQ(capture.assembler_stats().sets_complete, kFrames);

  capture.Stop();
  const std::vector<CameraRunStats> stats = capture.camera_stats();
  ASSERT_EQ(static_cast<int>(stats.size()), kCameras);
  for (int c = 0; c < kCameras; ++c) {
    const CameraRunStats& camera = stats[static_cast<size_t>(c)];
    EXPECT_EQ(camera.name, "disc_" + std::to_string(c));
    EXPECT_EQ(camera.frames_detected, kFrames);
    EXPECT_EQ(camera.centroids, kFrames);
    EXPECT_EQ(camera.camera.delivered, kFrames);
    EXPECT_EQ(camera.camera.dropped_by_queue, 0);
    EXPECT_TRUE(camera.error.empty()) << camera.error;
  }
}

TEST(CaptureSession, FailedCameraIsReportedAndTheOthersContinue) {
  constexpr int kFrames = 60;
  constexpr int kFailAt = 20;
  auto session = CaptureSession::Start(MakeCameras({{.camera = 0, .frames = kFrames},
                                                    {.camera = 1, .fail_at = kFailAt},
                                                    {.camera = 2, .frames = kFrames}}),
                                       SessionOptions(true));
  ASSERT_TRUE(session.ok()) << session.message();
  CaptureSession& capture = **session;
  const std::vector<FrameSet2D> sets = DrainUntilFinished(capture);
  ASSERT_EQ(static_cast<int>(sets.size()), kFrames);
  for (int k = 0; k < kFrames; ++k) {
    const FrameSet2D& set = sets[static_cast<size_t>(k)];
    ASSERT_EQ(set.index, k);
    ExpectDiscSeen(set, 0);
    ExpectDiscSeen(set, 2);
    if (k < kFailAt) {
      ExpectDiscSeen(set, 1);  // Frames queued before the failure are still delivered.
    } else {
      EXPECT_FALSE(set.cameras[1].present) << "set " << k;
    }
  }

  capture.Stop();
  const std::vector<CameraRunStats> stats = capture.camera_stats();
  ASSERT_EQ(stats.size(), 3u);
  EXPECT_EQ(stats[1].error, "disc camera 1: sensor failure at frame 20");
  EXPECT_EQ(stats[1].frames_detected, kFailAt);
  for (const int c : {0, 2}) {
    EXPECT_TRUE(stats[static_cast<size_t>(c)].error.empty()) << stats[static_cast<size_t>(c)].error;
    EXPECT_EQ(stats[static_cast<size_t>(c)].frames_detected, kFrames);
  }
}

TEST(CaptureSession, StopMidStreamReturnsPromptly) {
  // Endless cameras, live (paced at 120 Hz) and lossless. The workers' wake-up period is far
  // longer than the bound below, so only Stop() waking them can make it return in time.
  for (const bool lossless : {false, true}) {
    SCOPED_TRACE(lossless ? "lossless" : "live");
    CaptureSessionOptions options = SessionOptions(lossless);
    options.wait_timeout_ns = 60'000 * kMillisecondNs;
    auto session = CaptureSession::Start(
        MakeCameras({{.camera = 0, .paced = !lossless}, {.camera = 1, .paced = !lossless}}),
        options);
    ASSERT_TRUE(session.ok()) << session.message();
    CaptureSession& capture = **session;
    FrameSet2D set;
    for (int k = 0; k < 10; ++k) {
      ASSERT_TRUE(capture.Next(5000 * kMillisecondNs, &set)) << "set " << k;
      EXPECT_EQ(set.index, k);
      for (int c = 0; c < 2; ++c) {
        // A live camera may drop a frame when the machine is busy; whatever came is right.
        if (lossless || set.cameras[static_cast<size_t>(c)].present) ExpectDiscSeen(set, c);
      }
    }
    EXPECT_FALSE(capture.Finished());

    const auto start = Clock::now();
    capture.Stop();
    const auto stop_duration = Clock::now() - start;
    EXPECT_LT(stop_duration, std::chrono::seconds(2));
    RecordProperty(
        lossless ? "stop_ms_lossless" : "stop_ms_live",
        std::to_string(std::chrono::duration<double, std::milli>(stop_duration).count()));

    // What was assembled before the stop is still delivered, in order; then the session is
    // finished.
    int64_t previous = set.index;
    while (capture.Next(0, &set)) {
      EXPECT_EQ(set.index, previous + 1);
      previous = set.index;
    }
    EXPECT_TRUE(capture.Finished());
    capture.Stop();  // Idempotent.
    for (const CameraRunStats& camera : capture.camera_stats()) {
      EXPECT_TRUE(camera.error.empty()) << camera.error;
      EXPECT_GE(camera.frames_detected, lossless ? 10 : 1);
    }
  }
}

}  // namespace
}  // namespace mocap::acquisition
