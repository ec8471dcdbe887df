// SPDX-License-Identifier: Apache-2.0
// Tests of the marker renderer against independent measurements of the rendered images:
// centroids, background statistics, occlusion, brightness, strays, determinism and speed.
#include "firmware_sim/renderer.h"

#include <chrono>
#include <cmath>
#include <cstdio>
#include <vector>

#include <gtest/gtest.h>

#include "firmware_sim/rig.h"

namespace mocap::sim {
namespace {

constexpr int kWidth = 2048;
constexpr int kHeight = 1088;

struct Image {
  std::vector<uint8_t> pixels = std::vector<uint8_t>(static_cast<size_t>(kWidth) * kHeight);
  uint8_t at(int x, int y) const {
    return pixels[static_cast<size_t>(y) * kWidth + static_cast<size_t>(x)];
  }
};

CameraModel TestCamera() { return MakeRig(RigOptions{})[0]; }

// Threshold-subtracted intensity-weighted centroid of the window around `guess`.
Eigen::Vector2d Centroid(const Image& image, const Eigen::Vector2d& guess, double threshold,
                         int half = 10) {
  double sum = 0, sx = 0, sy = 0;
  const int gx = static_cast<int>(std::lround(guess.x()));
  const int gy = static_cast<int>(std::lround(guess.y()));
  for (int y = gy - half; y <= gy + half; ++y) {
    for (int x = gx - half; x <= gx + half; ++x) {
      const double w = std::max(0.0, image.at(x, y) - threshold);
      sum += w;
      sx += w * x;
      sy += w * y;
    }
  }
  return sum > 0 ? Eigen::Vector2d(sx / sum, sy / sum) : Eigen::Vector2d(-1, -1);
}

// A world point at `depth_mm` along the ray through `pixel` of `camera`.
Eigen::Vector3d PointAt(const CameraModel& camera, const Eigen::Vector2d& pixel, double depth_mm) {
  const Eigen::Vector2d n = *camera.NormalizedFromPixel(pixel);
  const Eigen::Vector3d in_cam(n.x() * depth_mm, n.y() * depth_mm, depth_mm);
  return camera.cam_from_world().Inverse() * in_cam;
}

RenderOptions Quiet() {
  RenderOptions options;
  options.read_noise_sigma = 0;
  options.strays_per_camera = 0;
  return options;
}

TEST(Renderer, IsolatedMarkerCentroidMatchesTruePixelWithoutNoise) {
  const CameraModel camera = TestCamera();
  const Renderer renderer(Quiet(), 7);
  double worst = 0.0;
  int count = 0;
  for (double depth : {2800.0, 4000.0, 5500.0}) {
    for (int i = 0; i < 12; ++i) {
      // Sub-pixel positions spread over the image, including distorted corners.
      const Eigen::Vector2d pixel(200.0 + 137.31 * i + 0.1 * i, 150.0 + 67.77 * i + 0.07 * i);
      const std::vector<Eigen::Vector3d> markers = {PointAt(camera, pixel, depth)};
      Image image;
      std::vector<MarkerView> truth;
      renderer.Render(camera, 0, i, markers, {}, image.pixels.data(), kWidth, &truth);
      ASSERT_EQ(truth.size(), 1u);
      ASSERT_TRUE(truth[0].visible);
      EXPECT_LT((truth[0].pixel - pixel).norm(), 1e-6);
      const Eigen::Vector2d c = Centroid(image, truth[0].pixel, 10.0 + 3.0);
      worst = std::max(worst, (c - truth[0].pixel).norm());
      ++count;
    }
  }
  EXPECT_LT(worst, 0.05) << "over " << count << " markers";
  std::printf("worst centroid error without noise: %.4f px\n", worst);
}

TEST(Renderer, DiscSizeFollowsDistanceAndCloserIsBrighter) {
  const CameraModel camera = TestCamera();
  const Renderer renderer(Quiet(), 7);
  const Eigen::Vector2d pixel(1000.3, 500.6);
  double previous_area = 1e9;
  int previous_peak = 256;
  for (double depth : {2500.0, 4000.0, 6000.0}) {
    Image image;
    renderer.Render(camera, 0, 0, {PointAt(camera, pixel, depth)}, {}, image.pixels.data(), kWidth,
                    nullptr);
    int area = 0, peak = 0;
    for (int y = 480; y < 520; ++y) {
      for (int x = 980; x < 1020; ++x) {
        area += image.at(x, y) > 10 + 100 ? 1 : 0;
        peak = std::max(peak, static_cast<int>(image.at(x, y)));
      }
    }
    // Area above half height ~ pi r^2 with r = f * 7.25 / depth.
    const double r = camera.intrinsics().fx * 7.25 / depth;
    EXPECT_NEAR(area, 3.14159 * r * r, 0.35 * 3.14159 * r * r + 3) << depth;
    EXPECT_LT(area, previous_area);
    EXPECT_LE(peak, previous_peak);
    if (depth == 2500.0) {
      EXPECT_EQ(peak, 255);  // Close markers saturate.
    }
    if (depth == 6000.0) {
      EXPECT_LT(peak, 200);
    }
    previous_area = area;
    previous_peak = peak;
  }
}

TEST(Renderer, BackgroundMeanAndNoiseMatchTheOptions) {
  const CameraModel camera = TestCamera();
  for (auto [level, sigma] : {std::pair{10.0, 2.0}, std::pair{40.0, 5.0}}) {
    RenderOptions options;
    options.background_level = level;
    options.read_noise_sigma = sigma;
    options.strays_per_camera = 0;
    const Renderer renderer(options, 3);
    Image a, b;
    renderer.Render(camera, 2, 10, {}, {}, a.pixels.data(), kWidth, nullptr);
    renderer.Render(camera, 2, 11, {}, {}, b.pixels.data(), kWidth, nullptr);
    double sum = 0, sum2 = 0, cross = 0;
    for (size_t i = 0; i < a.pixels.size(); ++i) {
      sum += a.pixels[i];
      sum2 += static_cast<double>(a.pixels[i]) * a.pixels[i];
      cross += (a.pixels[i] - level) * (b.pixels[i] - level);
    }
    const double n = static_cast<double>(a.pixels.size());
    const double mean = sum / n;
    const double stddev = std::sqrt(sum2 / n - mean * mean);
    EXPECT_NEAR(mean, level, 0.05);
    // Rounding to grey levels adds 1/12 to the variance.
    EXPECT_NEAR(stddev, std::sqrt(sigma * sigma + 1.0 / 12.0), 0.05);
    // Consecutive frames carry independent-looking noise.
    EXPECT_LT(std::abs(cross / n) / (sigma * sigma), 0.05);
  }
}

TEST(Renderer, NoisyCentroidStaysCloseToTruth) {
  const CameraModel camera = TestCamera();
  const Renderer renderer(RenderOptions{}, 9);
  double sum2 = 0;
  int n = 0;
  for (int i = 0; i < 40; ++i) {
    const Eigen::Vector2d pixel(300.0 + 40.3 * i, 300.0 + 11.9 * i);
    std::vector<MarkerView> truth;
    Image image;
    renderer.Render(camera, 1, i, {PointAt(camera, pixel, 4200)}, {}, image.pixels.data(), kWidth,
                    &truth);
    const Eigen::Vector2d c = Centroid(image, truth[0].pixel, 10 + 12, 6);
    sum2 += (c - truth[0].pixel).squaredNorm();
    ++n;
  }
  EXPECT_LT(std::sqrt(sum2 / n), 0.1);
}

TEST(Renderer, MarkerBehindACapsuleIsInvisibleAndNotDrawn) {
  const CameraModel camera = TestCamera();
  RenderOptions options = Quiet();
  const Renderer renderer(options, 5);
  const Eigen::Vector3d marker = PointAt(camera, Eigen::Vector2d(1000, 600), 4000);
  const Eigen::Vector3d beside = PointAt(camera, Eigen::Vector2d(1300, 600), 4000);
  // A 60 mm capsule across the line of sight, halfway between the camera and the marker.
  const Eigen::Vector3d mid = 0.5 * (camera.center_in_world() + marker);
  const Capsule blocker{mid - Eigen::Vector3d(0, 0, 150), mid + Eigen::Vector3d(0, 0, 150), 60};

  Image occluded, reference;
  std::vector<MarkerView> truth;
  renderer.Render(camera, 0, 0, {marker, beside}, {blocker}, occluded.pixels.data(), kWidth,
                  &truth);
  ASSERT_EQ(truth.size(), 2u);
  EXPECT_FALSE(truth[0].visible);
  EXPECT_TRUE(truth[1].visible);
  // Same marker list with the hidden one moved behind the camera (the per-marker gain is keyed
  // by index, so keep `beside` at index 1).
  const Eigen::Vector3d behind = camera.cam_from_world().Inverse() * Eigen::Vector3d(0, 0, -500);
  renderer.Render(camera, 0, 0, {behind, beside}, {}, reference.pixels.data(), kWidth, nullptr);
  EXPECT_EQ(occluded.pixels, reference.pixels);  // Nothing drawn for the hidden marker.

  // With occlusion off it is drawn.
  options.occlusion = false;
  const Renderer no_occlusion(options, 5);
  no_occlusion.Render(camera, 0, 0, {marker, beside}, {blocker}, occluded.pixels.data(), kWidth,
                      &truth);
  EXPECT_TRUE(truth[0].visible);
  EXPECT_GT(occluded.at(1000, 600), 150);
}

TEST(Renderer, SegmentCapsuleTestAgreesWithSampling) {
  // Independent check: sample the segment densely and measure the distance to the axis.
  const Eigen::Vector3d a(0, 0, 0), b(0, 0, 300);
  for (int i = 0; i < 200; ++i) {
    const Eigen::Vector3d from(-500 + 5.0 * i, 300 - 2.0 * i, -200 + 4.0 * i);
    const Eigen::Vector3d to(400 - 3.0 * i, -250 + 2.5 * i, 500 - 1.0 * i);
    double min_distance = 1e9;
    for (int s = 0; s <= 4000; ++s) {
      const Eigen::Vector3d p = from + (to - from) * (s / 4000.0);
      const double t = std::clamp(p.z() / 300.0, 0.0, 1.0);
      min_distance = std::min(min_distance, (p - (a + (b - a) * t)).norm());
    }
    if (std::abs(min_distance - 80.0) < 1.0) continue;  // Too close to call by sampling.
    EXPECT_EQ(Renderer::SegmentHitsCapsule(from, to, a, b, 80.0), min_distance < 80.0) << i;
  }
}

TEST(Renderer, MarkersOutsideTheImageAreNotVisible) {
  const CameraModel camera = TestCamera();
  const Renderer renderer(Quiet(), 5);
  const Eigen::Vector3d behind = camera.cam_from_world().Inverse() * Eigen::Vector3d(0, 0, -1000);
  const Eigen::Vector3d outside =
      camera.cam_from_world().Inverse() * Eigen::Vector3d(3000, 0, 1000);
  Image image;
  std::vector<MarkerView> truth;
  renderer.Render(camera, 0, 0, {behind, outside}, {}, image.pixels.data(), kWidth, &truth);
  EXPECT_FALSE(truth[0].visible);
  EXPECT_TRUE(std::isnan(truth[0].pixel.x()));
  EXPECT_FALSE(truth[1].visible);
  for (uint8_t v : image.pixels) ASSERT_EQ(v, 10);
}

TEST(Renderer, StraysAreStaticAwayFromTheBorders) {
  const CameraModel camera = TestCamera();
  RenderOptions options = Quiet();
  options.strays_per_camera = 3;
  const Renderer renderer(options, 5);
  Image first, later, other_camera;
  renderer.Render(camera, 4, 0, {}, {}, first.pixels.data(), kWidth, nullptr);
  renderer.Render(camera, 4, 300, {}, {}, later.pixels.data(), kWidth, nullptr);
  renderer.Render(camera, 5, 0, {}, {}, other_camera.pixels.data(), kWidth, nullptr);
  EXPECT_EQ(first.pixels, later.pixels);
  EXPECT_NE(first.pixels, other_camera.pixels);
  int bright = 0;
  for (int y = 0; y < kHeight; ++y) {
    for (int x = 0; x < kWidth; ++x) {
      if (first.at(x, y) > 60) {
        ++bright;
        EXPECT_TRUE(x > 50 && y > 50 && x < kWidth - 50 && y < kHeight - 50);
      }
    }
  }
  EXPECT_GT(bright, 3);
  EXPECT_LT(bright, 3 * 60);
}

TEST(Renderer, OptionsCheckNamesTheField) {
  RenderOptions options;
  EXPECT_TRUE(options.Check().ok());
  options.read_noise_sigma = -1;
  EXPECT_NE(options.Check().message().find("read_noise_sigma"), std::string::npos);
  options = RenderOptions{};
  options.blur_sigma_px = 0;
  EXPECT_NE(options.Check().message().find("blur_sigma_px"), std::string::npos);
  options = RenderOptions{};
  options.strays_per_camera = -2;
  EXPECT_NE(options.Check().message().find("strays_per_camera"), std::string::npos);
}

}  // namespace
}  // namespace mocap::sim
