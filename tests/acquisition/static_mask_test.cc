// SPDX-License-Identifier: Apache-2.0
// Tests of StaticMask / StaticMaskLearner against rendered truth (fixed strays, moving markers),
// PGM round trip and errors, and a CaptureSession that drops the centroids of masked strays.
#include "acquisition/static_mask.h"

#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <memory>
#include <string>
#include <vector>

#include <unistd.h>

#include <gtest/gtest.h>

#include "acquisition/capture_session.h"
#include "acquisition/pooled_camera.h"

namespace mocap::acquisition {
namespace {

constexpr int kWidth = 96;
constexpr int kHeight = 64;
constexpr uint8_t kBackground = 10;

struct Spot {
  double x_px;
  double y_px;
  double radius_px;
};

// Draws a disc (pixels whose centre lies within radius) at `level` over `pixels`.
void DrawDisc(const Spot& spot, uint8_t level, int stride_bytes, uint8_t* pixels) {
  for (int y = 0; y < kHeight; ++y) {
    for (int x = 0; x < kWidth; ++x) {
      const double dx = x - spot.x_px;
      const double dy = y - spot.y_px;
      if (dx * dx + dy * dy <= spot.radius_px * spot.radius_px) {
        pixels[y * stride_bytes + x] = level;
      }
    }
  }
}

// Two fixed reflections of every frame.
const std::vector<Spot>& Strays() {
  static const std::vector<Spot> strays = {{20.0, 15.0, 2.0}, {70.0, 45.0, 1.5}};
  return strays;
}

// A marker crossing the image: at frame k of `frames` it is at this point (a different place
// in every frame, so no pixel of its path is lit in half the frames).
Spot MovingMarker(int k, int frames) {
  const double t = (k + 0.5) / frames;
  return {8.0 + t * (kWidth - 16.0), 50.0 - t * 30.0, 3.0};
}

std::vector<uint8_t> RenderFrame(int k, int frames, bool with_marker) {
  std::vector<uint8_t> pixels(static_cast<size_t>(kWidth * kHeight), kBackground);
  for (const Spot& s : Strays()) DrawDisc(s, 200, kWidth, pixels.data());
  if (with_marker) DrawDisc(MovingMarker(k, frames), 220, kWidth, pixels.data());
  return pixels;
}

ImageView View(const std::vector<uint8_t>& pixels) {
  return ImageView{pixels.data(), kWidth, kHeight, kWidth, PixelFormat::kMono8};
}

double DistanceToNearestStray(int x, int y) {
  double best = 1e9;
  for (const Spot& s : Strays()) best = std::min(best, std::hypot(x - s.x_px, y - s.y_px));
  return best;
}

TEST(StaticMaskLearner, MasksFixedStraysAndNotTheMarkersPath) {
  constexpr int kFrames = 10;
  StaticMaskOptions options;
  options.dilate_px = 0;
  StaticMaskLearner learner(options);
  for (int k = 0; k < kFrames; ++k) {
    ASSERT_TRUE(learner.Add(View(RenderFrame(k, kFrames, true))).ok());
  }
  EXPECT_EQ(learner.frames(), kFrames);
  const StaticMask mask = learner.Finish();
  ASSERT_EQ(mask.width(), kWidth);
  ASSERT_EQ(mask.height(), kHeight);
  // Without dilation the mask is exactly the union of the stray discs.
  int64_t expected_masked = 0;
  for (int y = 0; y < kHeight; ++y) {
    for (int x = 0; x < kWidth; ++x) {
      bool in_stray = false;
      for (const Spot& s : Strays()) {
        in_stray |= std::hypot(x - s.x_px, y - s.y_px) <= s.radius_px;
      }
      expected_masked += in_stray ? 1 : 0;
      EXPECT_EQ(mask.Masked(x, y), in_stray) << "pixel " << x << "," << y;
    }
  }
  EXPECT_EQ(mask.MaskedPixels(), expected_masked);
  EXPECT_DOUBLE_EQ(mask.MaskedFraction(),
                   static_cast<double>(expected_masked) / (kWidth * kHeight));
  // Every centre of the marker's path is clear.
  for (int k = 0; k < kFrames; ++k) {
    const Spot m = MovingMarker(k, kFrames);
    EXPECT_FALSE(
        mask.Masked(static_cast<int>(std::lround(m.x_px)), static_cast<int>(std::lround(m.y_px))))
        << "frame " << k;
  }
}

TEST(StaticMaskLearner, SpotLitInFewerThanMinFractionIsNotMasked) {
  StaticMaskOptions options;
  options.dilate_px = 0;
  options.min_fraction = 0.5;
  StaticMaskLearner learner(options);
  // A flicker at (50, 30) in 4 of 10 frames: not static. The strays are in all of them.
  for (int k = 0; k < 10; ++k) {
    std::vector<uint8_t> pixels = RenderFrame(k, 10, false);
    if (k < 4) DrawDisc({50.0, 30.0, 2.0}, 200, kWidth, pixels.data());
    ASSERT_TRUE(learner.Add(View(pixels)).ok());
  }
  const StaticMask mask = learner.Finish();
  EXPECT_FALSE(mask.Masked(50, 30));
  EXPECT_TRUE(mask.Masked(20, 15));
  EXPECT_TRUE(mask.Masked(70, 45));
}

TEST(StaticMaskLearner, DilationGrowsTheMaskByADisc) {
  StaticMaskOptions options;
  options.dilate_px = 3;
  StaticMaskLearner learner(options);
  // One lit pixel at (40, 30).
  std::vector<uint8_t> pixels(static_cast<size_t>(kWidth * kHeight), kBackground);
  pixels[30 * kWidth + 40] = 250;
  ASSERT_TRUE(learner.Add(View(pixels)).ok());
  const StaticMask mask = learner.Finish();
  for (int y = 0; y < kHeight; ++y) {
    for (int x = 0; x < kWidth; ++x) {
      const double d = std::hypot(x - 40.0, y - 30.0);
      // A digital disc of radius 3: everything within 2.9 px is in, nothing beyond 3.7 px.
      if (d <= 2.9) {
        EXPECT_TRUE(mask.Masked(x, y)) << x << "," << y;
      }
      if (d >= 3.7) {
        EXPECT_FALSE(mask.Masked(x, y)) << x << "," << y;
      }
    }
  }
  EXPECT_TRUE(mask.Masked(43, 30));
  EXPECT_TRUE(mask.Masked(40, 27));
}

TEST(StaticMaskLearner, Mono16ThresholdIsScaledByTheSignificantBits) {
  StaticMaskOptions options;
  options.dilate_px = 0;
  options.threshold = 40;
  options.mono16_bits = 12;  // Threshold 40 * 16 = 640.
  StaticMaskLearner learner(options);
  std::vector<uint16_t> words(static_cast<size_t>(kWidth * kHeight), 160);
  words[10 * kWidth + 10] = 641;  // Above.
  words[10 * kWidth + 20] = 640;  // Not strictly above.
  std::vector<uint8_t> bytes(words.size() * 2);
  for (size_t i = 0; i < words.size(); ++i) {
    bytes[2 * i] = static_cast<uint8_t>(words[i] & 0xff);
    bytes[2 * i + 1] = static_cast<uint8_t>(words[i] >> 8);
  }
  ASSERT_TRUE(
      learner.Add(ImageView{bytes.data(), kWidth, kHeight, 2 * kWidth, PixelFormat::kMono16}).ok());
  const StaticMask mask = learner.Finish();
  EXPECT_TRUE(mask.Masked(10, 10));
  EXPECT_FALSE(mask.Masked(20, 10));
  EXPECT_EQ(mask.MaskedPixels(), 1);
}

TEST(StaticMaskLearner, MismatchedOrMalformedFramesAreRejected) {
  StaticMaskLearner learner(StaticMaskOptions{});
  EXPECT_FALSE(learner.Add(ImageView{}).ok());
  std::vector<uint8_t> pixels(static_cast<size_t>(kWidth * kHeight), kBackground);
  ASSERT_TRUE(learner.Add(View(pixels)).ok());
  const Status smaller =
      learner.Add(ImageView{pixels.data(), kWidth / 2, kHeight, kWidth, PixelFormat::kMono8});
  EXPECT_FALSE(smaller.ok());
  EXPECT_NE(smaller.message().find("differs from the first"), std::string::npos);
  EXPECT_FALSE(
      learner.Add(ImageView{pixels.data(), kWidth, kHeight, kWidth - 1, PixelFormat::kMono8}).ok());
  EXPECT_EQ(learner.frames(), 1);
  EXPECT_TRUE(StaticMaskLearner(StaticMaskOptions{}).Finish().empty());
}

TEST(StaticMaskOptions, CheckNamesTheField) {
  StaticMaskOptions options;
  EXPECT_TRUE(options.Check().ok());
  options.min_fraction = 0.0;
  EXPECT_NE(options.Check().message().find("min_fraction"), std::string::npos);
  options = StaticMaskOptions{};
  options.dilate_px = -1;
  EXPECT_NE(options.Check().message().find("dilate_px"), std::string::npos);
  options = StaticMaskOptions{};
  options.threshold = 300;
  EXPECT_NE(options.Check().message().find("threshold"), std::string::npos);
}

class TempDir {
 public:
  TempDir() {
    path_ = std::filesystem::temp_directory_path() /
            ("static_mask_test_" + std::to_string(::getpid()) + "_" +
             std::to_string(std::chrono::steady_clock::now().time_since_epoch().count()));
    std::filesystem::create_directories(path_);
  }
  ~TempDir() {
    std::error_code ec;
    std::filesystem::remove_all(path_, ec);
  }
  std::string File(const std::string& name) const { return (path_ / name).string(); }

 private:
  std::filesystem::path path_;
};

TEST(StaticMask, SaveLoadRoundTrip) {
  StaticMask mask(kWidth, kHeight);
  // An irregular pattern, so a transposed or shifted read would differ.
  for (int y = 0; y < kHeight; ++y) {
    for (int x = 0; x < kWidth; ++x) mask.Set(x, y, (x * 7 + y * 3) % 11 == 0);
  }
  const TempDir dir;
  const std::string path = dir.File("cam_0.pgm");
  ASSERT_TRUE(mask.Save(path).ok());
  EXPECT_FALSE(std::filesystem::exists(path + ".tmp"));
  auto loaded = StaticMask::Load(path);
  ASSERT_TRUE(loaded.ok()) << loaded.message();
  ASSERT_EQ(loaded->width(), kWidth);
  ASSERT_EQ(loaded->height(), kHeight);
  for (int y = 0; y < kHeight; ++y) {
    for (int x = 0; x < kWidth; ++x) {
      ASSERT_EQ(loaded->Masked(x, y), (x * 7 + y * 3) % 11 == 0) << x << "," << y;
    }
  }
  // The file is a plain binary PGM: header then one byte per pixel, 255 where masked.
  std::ifstream in(path, std::ios::binary);
  std::string magic;
  in >> magic;
  EXPECT_EQ(magic, "P5");
  EXPECT_EQ(std::filesystem::file_size(path) >= static_cast<uintmax_t>(kWidth * kHeight), true);
}

TEST(StaticMask, BadFilesGiveErrorsNamingTheFile) {
  const TempDir dir;
  const std::string missing = dir.File("missing.pgm");
  auto result = StaticMask::Load(missing);
  ASSERT_FALSE(result.ok());
  EXPECT_NE(result.message().find(missing), std::string::npos) << result.message();

  const std::string garbage = dir.File("garbage.pgm");
  std::ofstream(garbage) << "this is not an image";
  result = StaticMask::Load(garbage);
  ASSERT_FALSE(result.ok());
  EXPECT_NE(result.message().find(garbage), std::string::npos) << result.message();

  // A 16-bit PGM is not a mask.
  const std::string deep = dir.File("deep.pgm");
  {
    std::ofstream out(deep, std::ios::binary);
    out << "P5\n2 2\n65535\n";
    for (int i = 0; i < 8; ++i) out.put('\x01');
  }
  result = StaticMask::Load(deep);
  ASSERT_FALSE(result.ok());
  EXPECT_NE(result.message().find("8-bit"), std::string::npos) << result.message();

  const std::string unwritable = dir.File("no_such_folder/cam_0.pgm");
  const Status saved = StaticMask(4, 4).Save(unwritable);
  ASSERT_FALSE(saved.ok());
  EXPECT_NE(saved.message().find("no_such_folder"), std::string::npos) << saved.message();
  EXPECT_FALSE(StaticMask().Save(dir.File("empty.pgm")).ok());
}

Centroid At(double x, double y) {
  Centroid c;
  c.x_px = x;
  c.y_px = y;
  return c;
}

TEST(StaticMask, ApplyDropsExactlyTheCentroidsOnMaskedPixels) {
  StaticMask mask(kWidth, kHeight);
  mask.Set(10, 10, true);
  mask.Set(11, 10, true);
  // Pixel (10, 10) covers [9.5, 10.5) x [9.5, 10.5) with centres on integers.
  std::vector<Centroid> centroids = {At(10.0, 10.0), At(9.6, 10.4),         At(9.4, 10.0),
                                     At(11.4, 9.6),  At(12.6, 10.0),        At(30.0, 30.0),
                                     At(-5.0, 10.0), At(std::nan(""), 10.0)};
  std::vector<bool> expect_dropped = {true, true, false, true, false, false, false, false};
  std::vector<Centroid> expected_kept;
  for (size_t i = 0; i < centroids.size(); ++i) {
    if (!expect_dropped[i]) expected_kept.push_back(centroids[i]);
  }
  EXPECT_EQ(mask.Apply(&centroids), 3);
  ASSERT_EQ(centroids.size(), expected_kept.size());
  for (size_t i = 0; i < centroids.size(); ++i) {
    if (std::isnan(expected_kept[i].x_px)) {
      EXPECT_TRUE(std::isnan(centroids[i].x_px));
    } else {
      EXPECT_EQ(centroids[i].x_px, expected_kept[i].x_px);  // Order kept.
    }
    EXPECT_EQ(centroids[i].y_px, expected_kept[i].y_px);
  }
  std::vector<Centroid> untouched = {At(10.0, 10.0)};
  EXPECT_EQ(StaticMask().Apply(&untouched), 0);
  EXPECT_EQ(untouched.size(), 1u);
}

// A camera imaging the two strays plus the moving marker, `frames` frames.
class StrayCamera : public PooledCamera {
 public:
  StrayCamera(int index, int frames)
      : PooledCamera(CameraInfo{std::to_string(index), "stray_" + std::to_string(index), "test",
                                kWidth, kHeight, PixelFormat::kMono8}),
        index_(index),
        frames_(frames) {}
  ~StrayCamera() override { Stop(); }

 protected:
  ProduceResult ProduceFrame(int64_t sequence, uint8_t* pixels, int stride_bytes, Frame* frame,
                             std::string* /*error*/) override {
    if (sequence >= frames_) return ProduceResult::kEndOfStream;
    const std::vector<uint8_t> image = RenderFrame(static_cast<int>(sequence), frames_, true);
    for (int y = 0; y < kHeight; ++y) {
      std::copy(image.begin() + y * kWidth, image.begin() + (y + 1) * kWidth,
                pixels + y * stride_bytes);
    }
    frame->frame_id = sequence;
    frame->camera_id = index_;
    frame->device_timestamp_ns = std::llround(static_cast<double>(sequence) * 1e9 / 120.0);
    return ProduceResult::kFrame;
  }

 private:
  int index_;
  int frames_;
};

TEST(CaptureSession, StaticMaskDropsStrayCentroids) {
  constexpr int kFrames = 20;
  // Learn camera 0's mask from the empty volume (strays only); camera 1 runs unmasked.
  StaticMaskLearner learner(StaticMaskOptions{});
  for (int k = 0; k < 10; ++k) ASSERT_TRUE(learner.Add(View(RenderFrame(k, 10, false))).ok());
  CaptureSessionOptions options;
  options.camera.fps = 120.0;
  options.camera.lossless = true;
  options.camera.queue_depth = 4;
  options.fps = 120.0;
  options.masks = {learner.Finish(), StaticMask()};
  std::vector<std::unique_ptr<Camera>> cameras;
  cameras.push_back(std::make_unique<StrayCamera>(0, kFrames));
  cameras.push_back(std::make_unique<StrayCamera>(1, kFrames));
  auto session = CaptureSession::Start(std::move(cameras), options);
  ASSERT_TRUE(session.ok()) << session.message();
  std::vector<FrameSet2D> sets;
  FrameSet2D set;
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(15);
  while (!(*session)->Finished() && std::chrono::steady_clock::now() < deadline) {
    if ((*session)->Next(100'000'000, &set)) sets.push_back(set);
  }
  ASSERT_EQ(static_cast<int>(sets.size()), kFrames);
  for (const FrameSet2D& s : sets) {
    ASSERT_EQ(s.cameras.size(), 2u);
    const Spot marker = MovingMarker(static_cast<int>(s.index), kFrames);
    // Masked camera: only the marker, at its centre.
    const auto& masked = s.cameras[0].centroids;
    ASSERT_EQ(masked.size(), 1u) << "set " << s.index;
    EXPECT_NEAR(masked[0].x_px, marker.x_px, 0.5);
    EXPECT_NEAR(masked[0].y_px, marker.y_px, 0.5);
    // Unmasked camera: the marker and both strays.
    const auto& unmasked = s.cameras[1].centroids;
    ASSERT_EQ(unmasked.size(), 3u) << "set " << s.index;
    int strays = 0;
    for (const Centroid& c : unmasked) {
      strays += DistanceToNearestStray(static_cast<int>(std::lround(c.x_px)),
                                       static_cast<int>(std::lround(c.y_px))) < 1.0
                    ? 1
                    : 0;
    }
    EXPECT_EQ(strays, 2);
  }
  (*session)->Stop();
  const auto stats = (*session)->camera_stats();
  EXPECT_EQ(stats[0].masked_centroids, 2 * kFrames);
  EXPECT_EQ(stats[1].masked_centroids, 0);
  EXPECT_EQ(stats[0].centroids, kFrames);
}

TEST(CaptureSession, MaskOfTheWrongSizeOrCountIsRefused) {
  CaptureSessionOptions options;
  options.camera.fps = 120.0;
  options.fps = 120.0;
  options.masks = {StaticMask(kWidth + 1, kHeight), StaticMask()};
  std::vector<std::unique_ptr<Camera>> cameras;
  cameras.push_back(std::make_unique<StrayCamera>(0, 5));
  cameras.push_back(std::make_unique<StrayCamera>(1, 5));
  auto session = CaptureSession::Start(std::move(cameras), options);
  ASSERT_FALSE(session.ok());
  EXPECT_NE(session.message().find("stray_0"), std::string::npos) << session.message();

  options.masks = {StaticMask()};
  cameras.clear();
  cameras.push_back(std::make_unique<StrayCamera>(0, 5));
  cameras.push_back(std::make_unique<StrayCamera>(1, 5));
  session = CaptureSession::Start(std::move(cameras), options);
  ASSERT_FALSE(session.ok());
  EXPECT_NE(session.message().find("masks"), std::string::npos) << session.message();
}

}  // namespace
}  // namespace mocap::acquisition
