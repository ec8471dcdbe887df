// SPDX-License-Identifier: Apache-2.0
// Tests of MarkerDetector against independently rendered markers: blurred discs with known
// sub-pixel centres, supersampled, optionally with Gaussian read noise from a fixed seed.
#include "acquisition/marker_detector.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstddef>
#include <functional>
#include <random>
#include <string>

#include <gtest/gtest.h>

#include "acquisition/detector_scan.h"
#include "common/alloc_counter.h"

namespace mocap::acquisition {
namespace {

struct Disc {
  double x_px;
  double y_px;
  double radius_px;
  double amplitude = 190.0;  // Above background, before clipping at 255.
};

// A grey image rendered in double precision and quantised to Mono8.
struct TestImage {
  int width = 0;
  int height = 0;
  std::vector<uint8_t> pixels;

  ImageView View() const { return ImageView{pixels.data(), width, height, width}; }
};

// Each marker is a uniformly bright disc blurred by a Gaussian of sigma `blur_px` (a defocused
// sphere), integrated over each pixel with 8 x 8 sub-samples. The edge profile of a blurred
// disc is approximated by the blurred straight edge 0.5 erfc((d - r) / (sqrt(2) sigma)),
// accurate for r several sigma. Pixel (i, j) covers [i - 0.5, i + 0.5] x [j - 0.5, j + 0.5].
// The background is a level per pixel, background(x, y).
TestImage RenderOn(int width, int height, const std::vector<Disc>& discs, double noise_sigma,
                   uint32_t seed, const std::function<double(int, int)>& background,
                   double blur_px = 0.6) {
  std::vector<double> level(static_cast<size_t>(width) * height);
  for (int y = 0; y < height; ++y) {
    for (int x = 0; x < width; ++x) level[static_cast<size_t>(y) * width + x] = background(x, y);
  }
  constexpr int kSub = 8;
  for (const Disc& disc : discs) {
    const double reach = disc.radius_px + 4.0 * blur_px + 1.0;
    const int x_lo = std::max(0, static_cast<int>(std::floor(disc.x_px - reach)));
    const int x_hi = std::min(width - 1, static_cast<int>(std::ceil(disc.x_px + reach)));
    const int y_lo = std::max(0, static_cast<int>(std::floor(disc.y_px - reach)));
    const int y_hi = std::min(height - 1, static_cast<int>(std::ceil(disc.y_px + reach)));
    for (int j = y_lo; j <= y_hi; ++j) {
      for (int i = x_lo; i <= x_hi; ++i) {
        double sum = 0.0;
        for (int sy = 0; sy < kSub; ++sy) {
          for (int sx = 0; sx < kSub; ++sx) {
            const double px = i - 0.5 + (sx + 0.5) / kSub;
            const double py = j - 0.5 + (sy + 0.5) / kSub;
            const double d = std::hypot(px - disc.x_px, py - disc.y_px);
            sum += 0.5 * std::erfc((d - disc.radius_px) / (std::sqrt(2.0) * blur_px));
          }
        }
        level[static_cast<size_t>(j) * width + i] += disc.amplitude * sum / (kSub * kSub);
      }
    }
  }
  std::mt19937 rng(seed);
  std::normal_distribution<double> noise(0.0, noise_sigma > 0 ? noise_sigma : 1.0);
  TestImage image{width, height, std::vector<uint8_t>(level.size())};
  for (size_t k = 0; k < level.size(); ++k) {
    const double value = level[k] + (noise_sigma > 0 ? noise(rng) : 0.0);
    image.pixels[k] = static_cast<uint8_t>(std::clamp(std::lround(value), 0L, 255L));
  }
  return image;
}

TestImage Render(int width, int height, const std::vector<Disc>& discs, double noise_sigma = 0.0,
                 uint32_t seed = 1, double background = 10.0, double blur_px = 0.6) {
  return RenderOn(
      width, height, discs, noise_sigma, seed, [background](int, int) { return background; },
      blur_px);
}

// Index of the centroid nearest to (x, y), or -1.
int Nearest(const std::vector<Centroid>& centroids, double x, double y, double* distance) {
  int best = -1;
  *distance = 1e9;
  for (size_t k = 0; k < centroids.size(); ++k) {
    const double d = std::hypot(centroids[k].x_px - x, centroids[k].y_px - y);
    if (d < *distance) {
      *distance = d;
      best = static_cast<int>(k);
    }
  }
  return best;
}

// Worst centroid error over isolated markers of each radius at random sub-pixel positions.
double WorstIsolatedError(double noise_sigma) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> fraction(0.0, 1.0);
  MarkerDetector detector(DetectorOptions{});
  std::vector<Centroid> centroids;
  double worst = 0.0;
  for (double radius : {2.0, 3.0, 4.0, 5.0, 6.0, 8.0}) {
    for (int trial = 0; trial < 12; ++trial) {
      const Disc disc{20.0 + fraction(rng), 21.0 + fraction(rng), radius};
      const TestImage image = Render(42, 44, {disc}, noise_sigma, 100 + trial);
      detector.Detect(image.View(), &centroids);
      EXPECT_EQ(centroids.size(), 1u) << "radius " << radius << " trial " << trial;
      if (centroids.size() != 1) continue;
      worst =
          std::max(worst, std::hypot(centroids[0].x_px - disc.x_px, centroids[0].y_px - disc.y_px));
      EXPECT_EQ(centroids[0].quality, CentroidQuality::kGood);
      EXPECT_GT(centroids[0].roundness, 0.9f);
    }
  }
  return worst;
}

TEST(MarkerDetector, IsolatedMarkersAreCentredWithoutNoise) {
  const double worst = WorstIsolatedError(0.0);
  EXPECT_LT(worst, 0.03);
  RecordProperty("worst_error_px", std::to_string(worst));
}

TEST(MarkerDetector, IsolatedMarkersAreCentredWithNoise) {
  const double worst = WorstIsolatedError(2.0);
  EXPECT_LT(worst, 0.1);
  RecordProperty("worst_error_px", std::to_string(worst));
}

TEST(MarkerDetector, PixelCentreIsTheOrigin) {
  // A marker centred exactly on pixel (10, 12) must come out at x = 10, y = 12.
  const TestImage image = Render(30, 30, {{10.0, 12.0, 3.0}});
  MarkerDetector detector(DetectorOptions{});
  std::vector<Centroid> centroids;
  detector.Detect(image.View(), &centroids);
  ASSERT_EQ(centroids.size(), 1u);
  EXPECT_NEAR(centroids[0].x_px, 10.0, 1e-9);
  EXPECT_NEAR(centroids[0].y_px, 12.0, 1e-9);
}

TEST(MarkerDetector, ReportsAreaAndPeak) {
  const TestImage image = Render(40, 40, {{20.3, 19.6, 5.0}});
  int above = 0, peak = 0;
  for (uint8_t v : image.pixels) {
    above += v > 40 ? 1 : 0;
    peak = std::max<int>(peak, v);
  }
  MarkerDetector detector(DetectorOptions{});
  std::vector<Centroid> centroids;
  detector.Detect(image.View(), &centroids);
  ASSERT_EQ(centroids.size(), 1u);
  EXPECT_EQ(centroids[0].area_px, static_cast<float>(above));
  EXPECT_EQ(centroids[0].peak, static_cast<float>(peak));
}

TEST(MarkerDetector, BorderMarkerIsFlaggedTouchesEdge) {
  const TestImage image = Render(40, 30, {{1.2, 15.0, 4.0}, {25.0, 28.5, 3.0}, {20.0, 12.0, 3.0}});
  MarkerDetector detector(DetectorOptions{});
  std::vector<Centroid> centroids;
  detector.Detect(image.View(), &centroids);
  ASSERT_EQ(centroids.size(), 3u);
  double d = 0;
  EXPECT_EQ(centroids[Nearest(centroids, 1.2, 15.0, &d)].quality, CentroidQuality::kTouchesEdge);
  EXPECT_EQ(centroids[Nearest(centroids, 25.0, 28.5, &d)].quality, CentroidQuality::kTouchesEdge);
  const int inner = Nearest(centroids, 20.0, 12.0, &d);
  EXPECT_EQ(centroids[inner].quality, CentroidQuality::kGood);
  EXPECT_LT(d, 0.03);
}

TEST(MarkerDetector, RoiBorderCountsAsEdgeAndCoordinatesStayInImage) {
  const TestImage image = Render(60, 60, {{10.0, 10.0, 3.0}, {40.4, 35.7, 3.0}, {30.0, 21.0, 3.0}});
  DetectorOptions options;
  options.roi_x = 20;
  options.roi_y = 20;
  options.roi_width = 30;
  options.roi_height = 30;
  MarkerDetector detector(options);
  std::vector<Centroid> centroids;
  detector.Detect(image.View(), &centroids);
  ASSERT_EQ(centroids.size(), 2u);  // The marker at (10, 10) is outside the ROI.
  double d = 0;
  const int inside = Nearest(centroids, 40.4, 35.7, &d);
  EXPECT_LT(d, 0.03);
  EXPECT_EQ(centroids[inside].quality, CentroidQuality::kGood);
  EXPECT_EQ(centroids[Nearest(centroids, 30.0, 21.0, &d)].quality, CentroidQuality::kTouchesEdge);
}

TEST(MarkerDetector, TouchingMarkersAreFlaggedMergedOrFiltered) {
  const TestImage image = Render(50, 40, {{20.0, 20.0, 4.0}, {28.0, 20.5, 4.0}});
  DetectorOptions no_split;  // The default.
  MarkerDetector detector(no_split);
  std::vector<Centroid> centroids;
  detector.Detect(image.View(), &centroids);
  ASSERT_EQ(centroids.size(), 1u);
  EXPECT_EQ(centroids[0].quality, CentroidQuality::kMerged)
      << centroids[0].x_px << " " << centroids[0].y_px << " area " << centroids[0].area_px;
  EXPECT_LT(centroids[0].roundness, 0.7f);
  // Two equal discs: the merged centre is their midpoint.
  EXPECT_NEAR(centroids[0].x_px, 24.0, 0.05);
  EXPECT_NEAR(centroids[0].y_px, 20.25, 0.05);

  DetectorOptions strict = no_split;
  strict.min_roundness = 0.6;
  MarkerDetector strict_detector(strict);
  strict_detector.Detect(image.View(), &centroids);
  EXPECT_TRUE(centroids.empty());
}

// Two touching discs of radius r at `separation_r` radii apart, in a random direction and at a
// random sub-pixel position, with read noise.
struct Pair {
  Disc a, b;
};

DetectorOptions Splitting() {
  DetectorOptions options;
  options.split_merged = true;
  return options;
}
Pair RandomPair(double radius, double separation_r, std::mt19937* rng) {
  std::uniform_real_distribution<double> fraction(0.0, 1.0);
  const double angle = 2.0 * M_PI * fraction(*rng);
  const double cx = 30.0 + fraction(*rng), cy = 29.0 + fraction(*rng);
  const double half = 0.5 * separation_r * radius;
  return Pair{{cx - half * std::cos(angle), cy - half * std::sin(angle), radius},
              {cx + half * std::cos(angle), cy + half * std::sin(angle), radius}};
}

TEST(MarkerDetector, TouchingMarkersAreSplitNearTheirTrueCentres) {
  std::mt19937 rng(41);
  MarkerDetector detector(Splitting());
  std::vector<Centroid> centroids;
  double worst_far = 0.0;  // Separation >= 1.6 r.
  int split_near = 0, tried_near = 0;
  for (double radius : {3.0, 4.0, 6.0}) {
    for (double separation_r : {1.0, 1.2, 1.4, 1.6, 1.8, 2.0, 2.2}) {
      for (int trial = 0; trial < 6; ++trial) {
        const Pair pair = RandomPair(radius, separation_r, &rng);
        const TestImage image = Render(62, 60, {pair.a, pair.b}, 2.0, 300 + trial);
        detector.Detect(image.View(), &centroids);
        const std::string where = "r " + std::to_string(radius) + " separation " +
                                  std::to_string(separation_r) + " trial " + std::to_string(trial);
        ASSERT_FALSE(centroids.empty()) << where;
        // Blur (0.6 px) and the threshold fill the waist of small pairs: radius 3 px splits
        // reliably from 1.8 radii apart, larger markers from 1.6.
        if (separation_r >= (radius < 4.0 ? 1.8 : 1.6)) {
          ASSERT_EQ(centroids.size(), 2u) << where;
          for (const Disc& disc : {pair.a, pair.b}) {
            double d = 0;
            const int k = Nearest(centroids, disc.x_px, disc.y_px, &d);
            EXPECT_EQ(centroids[static_cast<size_t>(k)].quality, CentroidQuality::kSplit) << where;
            EXPECT_LT(d, 0.3) << where;
            worst_far = std::max(worst_far, d);
          }
        } else {
          // Closer pairs may stay one blob (kMerged, or kGood when they look round); a split,
          // when made, must still find the two markers (a straight cut through a large overlap
          // biases both centres outwards, some 0.7 px at 1 radius apart).
          ++tried_near;
          ASSERT_LE(centroids.size(), 2u) << where;
          if (centroids.size() == 2) {
            ++split_near;
            for (const Disc& disc : {pair.a, pair.b}) {
              double d = 0;
              Nearest(centroids, disc.x_px, disc.y_px, &d);
              EXPECT_LT(d, 0.8) << where;
            }
          } else if (separation_r >= 1.2) {
            EXPECT_EQ(centroids[0].quality, CentroidQuality::kMerged) << where;
          }
        }
      }
    }
  }
  RecordProperty("worst_split_error_px", std::to_string(worst_far));
  RecordProperty("closer_pairs_split",
                 std::to_string(split_near) + "/" + std::to_string(tried_near));
}

TEST(MarkerDetector, SplitCentresOfEqualDiscsAreSymmetricWithoutNoise) {
  // Without noise, two equal discs on a pixel row: the split centres are mirror images about
  // the midpoint, each close to its disc.
  MarkerDetector detector(Splitting());
  std::vector<Centroid> centroids;
  // 1.8 r apart, mirror images about the pixel column x = 28.
  const TestImage image = Render(60, 40, {{24.4, 20.0, 4.0}, {31.6, 20.0, 4.0}});
  detector.Detect(image.View(), &centroids);
  ASSERT_EQ(centroids.size(), 2u);
  const double left = std::min(centroids[0].x_px, centroids[1].x_px);
  const double right = std::max(centroids[0].x_px, centroids[1].x_px);
  EXPECT_NEAR(0.5 * (left + right), 28.0, 1e-6);
  EXPECT_NEAR(left, 24.4, 0.1);
  EXPECT_NEAR(right, 31.6, 0.1);
  EXPECT_NEAR(centroids[0].y_px, 20.0, 1e-6);
  for (const Centroid& c : centroids) {
    EXPECT_EQ(c.quality, CentroidQuality::kSplit);
    EXPECT_GT(c.roundness, 0.7f);
    // Each part holds about one disc of pixels (the pair's area is about 2 pi r^2 less the
    // overlap).
    EXPECT_GT(c.area_px, 0.6f * static_cast<float>(M_PI) * 16.0f);
    EXPECT_LT(c.area_px, 1.5f * static_cast<float>(M_PI) * 16.0f);
  }
}

TEST(MarkerDetector, ThreeMarkerClustersAreNotSplitIntoNonsense) {
  // Three touching markers (in a row, in a bent row, in a triangle): whatever comes out, no
  // kSplit centre may lie away from every true marker, and at most three centres.
  MarkerDetector detector(Splitting());
  std::vector<Centroid> centroids;
  const std::vector<std::vector<Disc>> clusters = {
      {{20.0, 30.0, 4.0}, {27.2, 30.0, 4.0}, {34.4, 30.0, 4.0}},
      {{20.0, 30.0, 4.0}, {26.8, 31.5, 4.0}, {33.0, 35.0, 4.0}},
      {{20.0, 30.0, 4.0}, {27.0, 30.0, 4.0}, {23.5, 36.0, 4.0}},
      {{20.0, 30.0, 3.0}, {25.5, 30.5, 3.0}, {31.0, 31.0, 3.0}},
  };
  for (size_t n = 0; n < clusters.size(); ++n) {
    for (uint32_t seed : {1u, 2u, 3u}) {
      const TestImage image = Render(56, 56, clusters[n], 2.0, seed);
      detector.Detect(image.View(), &centroids);
      ASSERT_FALSE(centroids.empty()) << "cluster " << n;
      EXPECT_LE(centroids.size(), 3u) << "cluster " << n;
      for (const Centroid& c : centroids) {
        if (c.quality != CentroidQuality::kSplit) continue;
        double nearest = 1e9;
        for (const Disc& disc : clusters[n]) {
          nearest = std::min(nearest, std::hypot(c.x_px - disc.x_px, c.y_px - disc.y_px));
        }
        EXPECT_LT(nearest, 0.5) << "cluster " << n << " seed " << seed;
      }
    }
  }
}

TEST(MarkerDetector, SingleNonRoundBlobsAreNotSplit) {
  MarkerDetector detector(Splitting());
  std::vector<Centroid> centroids;
  // A motion-blurred marker: a streak of 2.5 radii, the sum of discs along a segment.
  std::vector<Disc> streak;
  constexpr int kSteps = 11;
  for (int k = 0; k < kSteps; ++k) {
    streak.push_back(
        {20.0 + 10.0 * k / (kSteps - 1), 22.0 + 4.0 * k / (kSteps - 1), 4.0, 2.0 * 190.0 / kSteps});
  }
  // A marker half hidden behind a straight edge.
  TestImage cut = Render(50, 50, {{25.0, 25.0, 5.0}}, 2.0, 4);
  for (int y = 0; y < 50; ++y) {
    for (int x = 0; x < 50; ++x) {
      if (x + 0.3 * y > 32.0) cut.pixels[static_cast<size_t>(y) * 50 + x] = 10;
    }
  }
  const TestImage streak_image = Render(50, 50, streak, 2.0, 4);
  const TestImage& half = cut;
  for (const TestImage* image : {&streak_image, &half}) {
    detector.Detect(image->View(), &centroids);
    ASSERT_EQ(centroids.size(), 1u);
    EXPECT_EQ(centroids[0].quality, CentroidQuality::kMerged);
  }
}

TEST(MarkerDetector, SplittingDoesNotAllocateAfterWarmUp) {
  std::vector<Disc> discs;
  for (int k = 0; k < 10; ++k) {
    discs.push_back({20.0 + 40 * k, 30.0, 4.0});
    discs.push_back({27.0 + 40 * k, 31.0, 4.0});
  }
  const TestImage image = Render(420, 60, discs, 2.0, 9);
  MarkerDetector detector(Splitting());
  std::vector<Centroid> centroids;
  detector.Detect(image.View(), &centroids);
  ASSERT_EQ(centroids.size(), 20u);
  alloc_test::AllocationCounter allocations;
  for (int k = 0; k < 5; ++k) detector.Detect(image.View(), &centroids);
  EXPECT_EQ(allocations.Stop(), 0);
  EXPECT_EQ(centroids.size(), 20u);
}

TEST(MarkerDetector, SplitMono16MatchesMono8) {
  const TestImage image8 = Render(60, 50, {{24.0, 20.0, 4.0}, {30.5, 23.0, 4.0}}, 2.0, 12);
  std::vector<uint8_t> words(image8.pixels.size() * 2);
  for (size_t k = 0; k < image8.pixels.size(); ++k) {
    const int value = image8.pixels[k] << 4;
    words[2 * k] = static_cast<uint8_t>(value & 0xFF);
    words[2 * k + 1] = static_cast<uint8_t>(value >> 8);
  }
  DetectorOptions options = Splitting();
  options.mono16_bits = 12;
  MarkerDetector detector8(options), detector16(options);
  std::vector<Centroid> centroids8, centroids16;
  detector8.Detect(image8.View(), &centroids8);
  detector16.Detect(ImageView{words.data(), 60, 50, 120, PixelFormat::kMono16}, &centroids16);
  ASSERT_EQ(centroids8.size(), 2u);
  ASSERT_EQ(centroids16.size(), 2u);
  for (size_t k = 0; k < 2; ++k) {
    EXPECT_EQ(centroids8[k].quality, CentroidQuality::kSplit);
    EXPECT_EQ(centroids16[k].quality, CentroidQuality::kSplit);
    EXPECT_NEAR(centroids16[k].x_px, centroids8[k].x_px, 1e-9);
    EXPECT_NEAR(centroids16[k].y_px, centroids8[k].y_px, 1e-9);
  }
}

TEST(MarkerDetector, SaturatedCoreKeepsAccurateCentroid) {
  MarkerDetector detector(DetectorOptions{});
  std::vector<Centroid> centroids;
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> fraction(0.0, 1.0);
  // A bright marker whose core clips while its blurred rim keeps the sub-pixel information
  // (a hard-edged binary disc would carry none, whatever the centroid method).
  double worst = 0.0;
  for (int trial = 0; trial < 10; ++trial) {
    const Disc disc{25.0 + fraction(rng), 24.0 + fraction(rng), 5.0, 450.0};
    const TestImage image = Render(50, 50, {disc}, 0.0, 1, 10.0, 1.0);
    detector.Detect(image.View(), &centroids);
    ASSERT_EQ(centroids.size(), 1u);
    EXPECT_EQ(centroids[0].quality, CentroidQuality::kSaturated);
    EXPECT_EQ(centroids[0].peak, 255.0f);
    worst =
        std::max(worst, std::hypot(centroids[0].x_px - disc.x_px, centroids[0].y_px - disc.y_px));
  }
  EXPECT_LT(worst, 0.03);
  RecordProperty("worst_error_px", std::to_string(worst));
}

TEST(MarkerDetector, HotPixelsAndTinyBlobsAreRejected) {
  TestImage image = Render(40, 40, {{30.0, 30.0, 3.0}});
  image.pixels[5 * 40 + 5] = 255;                                 // Hot pixel.
  image.pixels[10 * 40 + 10] = image.pixels[10 * 40 + 11] = 200;  // Two-pixel speck.
  image.pixels[20 * 40 + 4] = image.pixels[21 * 40 + 5] = 120;    // Diagonal pair.
  MarkerDetector detector(DetectorOptions{});
  std::vector<Centroid> centroids;
  detector.Detect(image.View(), &centroids);
  ASSERT_EQ(centroids.size(), 1u);
  EXPECT_NEAR(centroids[0].x_px, 30.0, 0.03);
  EXPECT_NEAR(centroids[0].y_px, 30.0, 0.03);

  DetectorOptions permissive;
  permissive.min_area_px = 1;
  permissive.min_roundness = 0;
  MarkerDetector permissive_detector(permissive);
  permissive_detector.Detect(image.View(), &centroids);
  EXPECT_EQ(centroids.size(), 4u);  // The diagonal pair is one 8-connected blob.
}

TEST(MarkerDetector, LargeBlobsAndDimPeaksAreRejected) {
  const TestImage image = Render(80, 80, {{20.0, 20.0, 12.0}, {60.0, 60.0, 3.0, 45.0}});
  DetectorOptions options;
  options.max_area_px = 200;  // The big disc has about pi 12^2 = 450 pixels.
  options.min_peak = 60;      // The dim one peaks near 55.
  MarkerDetector detector(options);
  std::vector<Centroid> centroids;
  detector.Detect(image.View(), &centroids);
  EXPECT_TRUE(centroids.empty());
  MarkerDetector defaults(DetectorOptions{});
  defaults.Detect(image.View(), &centroids);
  EXPECT_EQ(centroids.size(), 2u);
}

TEST(MarkerDetector, Mono16GivesTheSameCentresAsMono8) {
  const TestImage image8 =
      Render(64, 64, {{20.3, 30.6, 4.0}, {45.7, 12.2, 2.5}, {40.0, 50.0, 6.0}}, 2.0, 11);
  for (int bits : {16, 12, 10}) {
    std::vector<uint8_t> words(image8.pixels.size() * 2);
    for (size_t k = 0; k < image8.pixels.size(); ++k) {
      const int value = image8.pixels[k] << (bits - 8);  // Same image, wider words.
      words[2 * k] = static_cast<uint8_t>(value & 0xFF);
      words[2 * k + 1] = static_cast<uint8_t>(value >> 8);
    }
    const ImageView view16{words.data(), 64, 64, 128, PixelFormat::kMono16};
    DetectorOptions options;
    options.mono16_bits = bits;
    MarkerDetector detector8(options), detector16(options);
    std::vector<Centroid> centroids8, centroids16;
    detector8.Detect(image8.View(), &centroids8);
    detector16.Detect(view16, &centroids16);
    ASSERT_EQ(centroids8.size(), 3u);
    ASSERT_EQ(centroids16.size(), centroids8.size()) << bits << " bits";
    for (size_t k = 0; k < centroids8.size(); ++k) {
      EXPECT_NEAR(centroids16[k].x_px, centroids8[k].x_px, 1e-9);
      EXPECT_NEAR(centroids16[k].y_px, centroids8[k].y_px, 1e-9);
      EXPECT_EQ(centroids16[k].area_px, centroids8[k].area_px);
      EXPECT_NEAR(centroids16[k].roundness, centroids8[k].roundness, 1e-6);
      EXPECT_EQ(centroids16[k].peak, centroids8[k].peak * static_cast<float>(1 << (bits - 8)));
    }
  }
}

TEST(MarkerDetector, ManyMarkersAllFoundWithoutFalseOnes) {
  // A 2048 x 1088 sensor with markers of radius 2..7 px on a jittered 48 px grid, with noise.
  constexpr int kWidth = 2048, kHeight = 1088;
  std::mt19937 rng(2024);
  std::uniform_real_distribution<double> jitter(-8.0, 8.0), radius(2.0, 7.0);
  std::vector<Disc> discs;
  for (int gy = 1; gy * 48 < kHeight - 24; ++gy) {
    for (int gx = 1; gx * 48 < kWidth - 24; ++gx) {
      discs.push_back({gx * 48 + jitter(rng), gy * 48 + jitter(rng), radius(rng)});
    }
  }
  const TestImage image = Render(kWidth, kHeight, discs, 2.0, 5);
  MarkerDetector detector(DetectorOptions{});
  std::vector<Centroid> centroids;
  detector.Detect(image.View(), &centroids);
  ASSERT_EQ(centroids.size(), discs.size());
  double worst = 0.0;
  std::vector<bool> matched(centroids.size(), false);
  for (const Disc& disc : discs) {
    double d = 0;
    const int k = Nearest(centroids, disc.x_px, disc.y_px, &d);
    ASSERT_GE(k, 0);
    EXPECT_FALSE(matched[static_cast<size_t>(k)]);
    matched[static_cast<size_t>(k)] = true;
    worst = std::max(worst, d);
  }
  EXPECT_LT(worst, 0.1);
  // Speed is not asserted here (a later issue); it is recorded for the report.
  const auto start = std::chrono::steady_clock::now();
  constexpr int kRepeats = 5;
  for (int k = 0; k < kRepeats; ++k) detector.Detect(image.View(), &centroids);
  const double ms_per_frame =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count() /
      kRepeats;
  RecordProperty("detect_ms_per_frame", std::to_string(ms_per_frame));
  RecordProperty("markers", static_cast<int>(discs.size()));
  RecordProperty("worst_error_px", std::to_string(worst));
}

TEST(MarkerDetector, NoAllocationAfterWarmUp) {
  std::vector<Disc> discs;
  for (int k = 0; k < 30; ++k) discs.push_back({20.0 + 30 * (k % 10), 20.0 + 30 * (k / 10), 4.0});
  const TestImage image = Render(320, 100, discs, 2.0, 9);
  MarkerDetector detector(DetectorOptions{});
  std::vector<Centroid> centroids;
  detector.Detect(image.View(), &centroids);  // Warm-up sizes the scratch.
  ASSERT_EQ(centroids.size(), 30u);
  alloc_test::AllocationCounter allocations;
  for (int k = 0; k < 5; ++k) detector.Detect(image.View(), &centroids);
  EXPECT_EQ(allocations.Stop(), 0);
  EXPECT_EQ(centroids.size(), 30u);
}

TEST(MarkerDetector, EmptyOrInvalidImagesGiveNothing) {
  MarkerDetector detector(DetectorOptions{});
  std::vector<Centroid> centroids(3);
  EXPECT_TRUE(detector.Detect(ImageView{}, &centroids));  // Empty, but not malformed.
  EXPECT_TRUE(centroids.empty());
  EXPECT_TRUE(detector.last_status().ok());
  const std::vector<uint8_t> pixels(100, 255);
  centroids.resize(3);
  // Stride too small.
  EXPECT_FALSE(detector.Detect(ImageView{pixels.data(), 10, 10, 5}, &centroids));
  EXPECT_TRUE(centroids.empty());
}

TEST(MarkerDetector, MalformedImagesAreReported) {
  MarkerDetector detector(DetectorOptions{});
  std::vector<Centroid> centroids(2);
  // A bright 10 x 10 Mono8 image would give one blob if it were read.
  const std::vector<uint8_t> pixels(200, 200);
  struct Case {
    ImageView image;
    const char* says;
  };
  const Case cases[] = {
      {ImageView{pixels.data(), 10, 10, 9}, "stride 9"},
      {ImageView{pixels.data(), 10, 10, 19, PixelFormat::kMono16}, "stride 19"},
      {ImageView{nullptr, 10, 10, 10}, "no pixel data"},
      {ImageView{pixels.data(), -4, 10, 10}, "negative"},
  };
  int64_t bad = 0;
  for (const Case& c : cases) {
    centroids.resize(2);
    EXPECT_FALSE(detector.Detect(c.image, &centroids)) << c.says;
    EXPECT_TRUE(centroids.empty()) << c.says;
    EXPECT_FALSE(detector.last_status().ok()) << c.says;
    EXPECT_NE(detector.last_status().message().find(c.says), std::string::npos)
        << detector.last_status().message();
    EXPECT_EQ(detector.bad_images(), ++bad);
  }
  // A good image afterwards clears the status and is detected as usual.
  EXPECT_TRUE(detector.Detect(ImageView{pixels.data(), 10, 10, 10}, &centroids));
  EXPECT_TRUE(detector.last_status().ok());
  ASSERT_EQ(centroids.size(), 1u);
  EXPECT_NEAR(centroids[0].x_px, 4.5, 1e-9);  // Uniform image: the centre, by symmetry.
  EXPECT_NEAR(centroids[0].y_px, 4.5, 1e-9);
  EXPECT_EQ(detector.bad_images(), bad);
}

// The SIMD paths this CPU can run, besides the scalar reference.
std::vector<ScanPath> SimdPathsToTest() {
  std::vector<ScanPath> paths;
  for (ScanPath path : {ScanPath::kSse2, ScanPath::kAvx2}) {
    if (detector_scan::PathSupported(path)) paths.push_back(path);
  }
  return paths;
}

std::vector<ScanPath> AllPathsToTest() {
  std::vector<ScanPath> paths = SimdPathsToTest();
  paths.push_back(ScanPath::kScalar);
  return paths;
}

// One row of pixel levels as the detector reads it: bytes, or little-endian 16-bit words.
std::vector<uint8_t> RowBytes(const std::vector<int>& levels, bool mono16) {
  std::vector<uint8_t> row(levels.size() * (mono16 ? 2 : 1));
  for (size_t x = 0; x < levels.size(); ++x) {
    if (mono16) {
      row[2 * x] = static_cast<uint8_t>(levels[x] & 0xFF);
      row[2 * x + 1] = static_cast<uint8_t>(levels[x] >> 8);
    } else {
      row[x] = static_cast<uint8_t>(levels[x]);
    }
  }
  return row;
}

struct RowScan {
  std::vector<detector_scan::PixelRun> runs;
  std::vector<detector_scan::RunMoments> moments;
};

// Scans pixels [x0, x1) of one row with `path`, tile t (of tile_width pixels from x0) having
// threshold tile_levels[t].
RowScan ScanOneRow(ScanPath path, bool mono16, const std::vector<uint8_t>& row, int x0, int x1,
                   const std::vector<int>& tile_levels, int tile_width) {
  const detector_scan::ScanRowsFn scan =
      mono16 ? detector_scan::Mono16Scanner(path) : detector_scan::Mono8Scanner(path);
  detector_scan::ScanRegion region;
  region.data = row.data();
  region.stride_bytes = static_cast<std::ptrdiff_t>(row.size());
  region.x0 = x0;
  region.x1 = x1;
  region.y0 = 0;
  region.y1 = 1;
  region.levels = tile_levels.data();
  region.tiles_x = static_cast<int>(tile_levels.size());
  region.tile_width = tile_width;
  region.tile_height = 1;
  const int capacity = (x1 - x0 + 1) / 2;
  RowScan out;
  out.runs.assign(static_cast<size_t>(capacity) + 1, detector_scan::PixelRun{-1, -1});
  out.moments.assign(out.runs.size(), detector_scan::RunMoments{-1, -1, -1, -1});
  int count = -1;
  const int rows = scan(region, 0, capacity, out.runs.data(), out.moments.data(), &count);
  EXPECT_EQ(rows, 1);
  out.runs.resize(static_cast<size_t>(std::max(0, count)));
  out.moments.resize(out.runs.size());
  return out;
}

// Runs and moments by the definition, one pixel at a time: a pixel is bright when above its
// own tile's threshold, a run is a maximal stretch of bright pixels, w = level - threshold.
RowScan BruteForceScan(const std::vector<int>& levels, int x0, int x1,
                       const std::vector<int>& tile_levels, int tile_width) {
  RowScan out;
  for (int x = x0; x < x1; ++x) {
    const int threshold = tile_levels[static_cast<size_t>((x - x0) / tile_width)];
    const int value = levels[static_cast<size_t>(x)];
    if (value <= threshold) continue;
    if (out.runs.empty() || out.runs.back().x_end != x) {
      out.runs.push_back({x, x});
      out.moments.push_back({0, 0, 0, 0});
    }
    ++out.runs.back().x_end;
    const int64_t w = value - threshold;
    detector_scan::RunMoments& m = out.moments.back();
    m.sum_w += w;
    m.sum_wx += w * x;
    m.sum_wxx += w * x * x;
    m.peak = std::max(m.peak, value);
  }
  return out;
}

void ExpectSameScan(const RowScan& actual, const RowScan& expected, const std::string& where) {
  ASSERT_EQ(actual.runs.size(), expected.runs.size()) << where;
  for (size_t k = 0; k < expected.runs.size(); ++k) {
    EXPECT_EQ(actual.runs[k].x_begin, expected.runs[k].x_begin) << where << " run " << k;
    EXPECT_EQ(actual.runs[k].x_end, expected.runs[k].x_end) << where << " run " << k;
    EXPECT_EQ(actual.moments[k].sum_w, expected.moments[k].sum_w) << where << " run " << k;
    EXPECT_EQ(actual.moments[k].sum_wx, expected.moments[k].sum_wx) << where << " run " << k;
    EXPECT_EQ(actual.moments[k].sum_wxx, expected.moments[k].sum_wxx) << where << " run " << k;
    EXPECT_EQ(actual.moments[k].peak, expected.moments[k].peak) << where << " run " << k;
  }
}

TEST(DetectorScan, EveryPathFindsTheRunsAndMomentsOfABruteForceScan) {
  std::mt19937 rng(31);
  const auto uniform = [&rng](int lo, int hi) {
    return std::uniform_int_distribution<int>(lo, hi)(rng);
  };
  for (int bits : {8, 12, 16}) {
    const bool mono16 = bits > 8;
    const int max_level = (1 << bits) - 1;
    for (int trial = 0; trial < 400; ++trial) {
      const int width = uniform(1, 600);
      // One tile; tiles of multiples of 128 pixels (the SIMD scans' fast tiled loop); or tiles
      // of other widths around the SIMD blocks (16, 32, 64 pixels), each with a threshold of
      // its own; sometimes a tile all dark (threshold at the top of the 16-bit range) or all
      // bright (negative threshold).
      const int tile_width = trial % 4 == 0   ? width
                             : trial % 4 == 1 ? 128 * uniform(1, 2)
                                              : uniform(1, 3) * (trial % 2 ? 16 : 21);
      std::vector<int> tile_levels(static_cast<size_t>((width + tile_width - 1) / tile_width));
      for (int& level : tile_levels) {
        const int pick = uniform(0, 19);
        level = pick == 0 ? 65535 : pick == 1 ? -1 : uniform(0, max_level - 1);
      }
      const int x0 = uniform(0, width - 1);
      const int x1 = uniform(x0, width);
      // Levels cluster around the thresholds (and the extremes) so that compares at the edge
      // of the range and runs of every length, across 16 / 32 pixel blocks, all occur.
      const double bright_fraction = std::uniform_real_distribution<double>(0.0, 1.0)(rng);
      std::vector<int> levels(static_cast<size_t>(width));
      for (int x = 0; x < width; ++x) {
        const int tile = x >= x0 ? (x - x0) / tile_width : 0;
        const int threshold =
            std::clamp(tile_levels[std::min(tile_levels.size() - 1, static_cast<size_t>(tile))], 0,
                       max_level - 1);
        const bool bright = std::uniform_real_distribution<double>(0.0, 1.0)(rng) < bright_fraction;
        const int pick = uniform(0, 3);
        int& level = levels[static_cast<size_t>(x)];
        if (bright) {
          level = pick == 0 ? max_level : std::min(max_level, threshold + 1 + pick / 2);
        } else {
          level = pick == 0 ? 0 : std::max(0, threshold - pick / 2);
        }
      }
      const RowScan expected = BruteForceScan(levels, x0, x1, tile_levels, tile_width);
      // Pixels outside [x0, x1) are at full scale: a scanner reading them would report them.
      std::vector<int> guarded = levels;
      for (int x = 0; x < width; ++x) {
        if (x < x0 || x >= x1) guarded[static_cast<size_t>(x)] = max_level;
      }
      const std::vector<uint8_t> row = RowBytes(guarded, mono16);
      for (ScanPath path : AllPathsToTest()) {
        ExpectSameScan(ScanOneRow(path, mono16, row, x0, x1, tile_levels, tile_width), expected,
                       std::string(ScanPathName(path)) + " bits " + std::to_string(bits) +
                           " trial " + std::to_string(trial));
      }
    }
  }
}

TEST(DetectorScan, RunsOfEveryLengthAtEveryBlockEdgeHaveExactMoments) {
  // One bright run of 1..300 pixels starting at and around the 16 / 32 / 64 / 128-pixel block
  // edges, with random levels above threshold (up to full scale, so Mono16 weights use all 16
  // bits), in a 512-pixel row; also ending exactly at the end of the scan.
  std::mt19937 rng(5);
  for (int bits : {8, 12, 16}) {
    const bool mono16 = bits > 8;
    const int max_level = (1 << bits) - 1;
    const std::vector<int> thresholds = {(max_level + 1) / 8};
    for (int length = 1; length <= 300; ++length) {
      for (int begin : {0, 1, 15, 16, 31, 32, 63, 64, 127, 128, 129, 200, 512 - length}) {
        if (begin < 0 || begin + length > 512) continue;
        std::vector<int> levels(512, thresholds[0] / 2);
        std::uniform_int_distribution<int> above(thresholds[0] + 1, max_level);
        for (int x = begin; x < begin + length; ++x) levels[static_cast<size_t>(x)] = above(rng);
        const std::vector<uint8_t> row = RowBytes(levels, mono16);
        const RowScan expected = BruteForceScan(levels, 0, 512, thresholds, 512);
        ASSERT_EQ(expected.runs.size(), 1u);
        for (ScanPath path : AllPathsToTest()) {
          ExpectSameScan(ScanOneRow(path, mono16, row, 0, 512, thresholds, 512), expected,
                         std::string(ScanPathName(path)) + " bits " + std::to_string(bits) +
                             " length " + std::to_string(length) + " at " + std::to_string(begin));
        }
      }
    }
  }
}

TEST(DetectorScan, AutoPathIsTheBestSupportedOne) {
  EXPECT_EQ(detector_scan::ResolvePath(ScanPath::kAuto), detector_scan::BestSupportedPath());
  EXPECT_EQ(detector_scan::ResolvePath(ScanPath::kScalar), ScanPath::kScalar);
  EXPECT_TRUE(detector_scan::PathSupported(detector_scan::BestSupportedPath()));
  DetectorOptions options;
  MarkerDetector automatic(options);
  EXPECT_EQ(automatic.scan_path(), detector_scan::BestSupportedPath());
  options.scan = ScanPath::kScalar;
  EXPECT_EQ(MarkerDetector(options).scan_path(), ScanPath::kScalar);
}

// Copies `image` into rows of `stride` bytes (Mono8) or 2 x width + pad bytes (Mono16, values
// shifted to `bits`), padding with bright pixels so a read past the row end would show.
std::vector<uint8_t> Restride(const TestImage& image, int stride_bytes, bool mono16, int bits) {
  std::vector<uint8_t> out(static_cast<size_t>(stride_bytes) * image.height, 0xFF);
  for (int y = 0; y < image.height; ++y) {
    for (int x = 0; x < image.width; ++x) {
      const int value = image.pixels[static_cast<size_t>(y) * image.width + x];
      uint8_t* p = out.data() + static_cast<size_t>(y) * stride_bytes;
      if (mono16) {
        const int wide = value << (bits - 8);
        p[2 * x] = static_cast<uint8_t>(wide & 0xFF);
        p[2 * x + 1] = static_cast<uint8_t>(wide >> 8);
      } else {
        p[x] = static_cast<uint8_t>(value);
      }
    }
  }
  return out;
}

TEST(MarkerDetector, EverySimdPathGivesTheScalarCentroids) {
  const std::vector<ScanPath> simd_paths = SimdPathsToTest();
  if (simd_paths.empty()) GTEST_SKIP() << "this CPU runs no SIMD scan path";
  std::mt19937 rng(77);
  int compared = 0;
  for (int trial = 0; trial < 24; ++trial) {
    // Odd widths, widths just around the 16 / 32 pixel blocks, and wide rows.
    const int widths[] = {17, 31, 33, 47, 63, 65, 97, 129, 255, 333};
    const int width = widths[trial % 10];
    const int height = 20 + trial * 3;
    std::vector<Disc> discs;
    std::uniform_real_distribution<double> x_at(0.0, width - 1.0), y_at(0.0, height - 1.0),
        radius(0.8, 6.0);
    const int num_discs = 2 + trial % 7;
    for (int k = 0; k < num_discs; ++k) discs.push_back({x_at(rng), y_at(rng), radius(rng)});
    // Markers straddling block boundaries and the last column (rows ending in a bright pixel).
    discs.push_back({std::min(width - 1.0, 15.5), height * 0.5, 3.0});
    discs.push_back({std::min(width - 1.0, 31.6), height * 0.3, 2.0});
    discs.push_back({width - 1.0, height * 0.7, 3.5});
    const TestImage image = Render(width, height, discs, trial % 3 == 0 ? 0.0 : 6.0, 500 + trial,
                                   trial % 4 == 0 ? 36.0 : 10.0);
    for (bool mono16 : {false, true}) {
      const int bits = mono16 ? 10 + 2 * (trial % 4) % 8 : 8;
      const int row_bytes = width * (mono16 ? 2 : 1);
      // Odd strides too (Mono16 words then start at odd addresses).
      const int stride = row_bytes + (trial % 5) * (mono16 ? 2 : 1) + trial % 2;
      const std::vector<uint8_t> pixels = Restride(image, stride, mono16, bits);
      const ImageView view{pixels.data(), width, height, stride,
                           mono16 ? PixelFormat::kMono16 : PixelFormat::kMono8};
      DetectorOptions options;
      options.mono16_bits = bits;
      options.min_area_px = 1;  // Keep the tiny blobs of noise too: more runs to compare.
      options.min_roundness = 0;
      if (trial % 3 == 1) {  // A region of interest with odd edges.
        options.roi_x = 3;
        options.roi_y = 2;
        options.roi_width = width - 5;
      }
      if (trial % 4 == 2) {
        // Adaptive threshold over many small tiles (not multiples of the SIMD blocks) with a
        // small margin, so the noise gives neighbouring tiles different thresholds.
        options.adaptive_threshold = true;
        options.tile_width_px = 16 + 8 * (trial % 5);
        options.tile_height_px = 4 + trial % 7;
        options.background_margin = 8;
      }
      options.scan = ScanPath::kScalar;
      MarkerDetector scalar(options);
      ASSERT_EQ(scalar.scan_path(), ScanPath::kScalar);
      std::vector<Centroid> expected;
      ASSERT_TRUE(scalar.Detect(view, &expected));
      ASSERT_FALSE(expected.empty()) << "trial " << trial;
      for (ScanPath path : simd_paths) {
        options.scan = path;
        MarkerDetector simd(options);
        ASSERT_EQ(simd.scan_path(), path);
        std::vector<Centroid> centroids;
        ASSERT_TRUE(simd.Detect(view, &centroids));
        ASSERT_EQ(centroids.size(), expected.size())
            << ScanPathName(path) << " trial " << trial << " mono16 " << mono16;
        for (size_t k = 0; k < expected.size(); ++k) {
          // Exactly equal: the same pixels in the same order give the same sums.
          EXPECT_EQ(centroids[k].x_px, expected[k].x_px) << ScanPathName(path) << " " << k;
          EXPECT_EQ(centroids[k].y_px, expected[k].y_px) << ScanPathName(path) << " " << k;
          EXPECT_EQ(centroids[k].area_px, expected[k].area_px);
          EXPECT_EQ(centroids[k].peak, expected[k].peak);
          EXPECT_EQ(centroids[k].roundness, expected[k].roundness);
          EXPECT_EQ(centroids[k].quality, expected[k].quality);
        }
        ++compared;
      }
    }
  }
  EXPECT_GT(compared, 0);
}

TEST(MarkerDetector, SimdPathsFindRenderedMarkersOnAFullSensor) {
  // Ground truth, not just agreement: every path finds every marker of a 2048 x 1088 frame.
  constexpr int kWidth = 2048, kHeight = 1088;
  std::mt19937 rng(99);
  std::uniform_real_distribution<double> jitter(-10.0, 10.0), radius(2.0, 6.0);
  std::vector<Disc> discs;
  for (int gy = 1; gy * 64 < kHeight - 32; ++gy) {
    for (int gx = 1; gx * 64 < kWidth - 32; gx += 2) {
      discs.push_back({gx * 64 + jitter(rng), gy * 64 + jitter(rng), radius(rng)});
    }
  }
  const TestImage image = Render(kWidth, kHeight, discs, 2.0, 3);
  std::vector<ScanPath> paths = SimdPathsToTest();
  paths.push_back(ScanPath::kScalar);
  for (ScanPath path : paths) {
    DetectorOptions options;
    options.scan = path;
    MarkerDetector detector(options);
    std::vector<Centroid> centroids;
    detector.Detect(image.View(), &centroids);
    ASSERT_EQ(centroids.size(), discs.size()) << ScanPathName(path);
    for (const Disc& disc : discs) {
      double d = 0;
      ASSERT_GE(Nearest(centroids, disc.x_px, disc.y_px, &d), 0);
      EXPECT_LT(d, 0.1) << ScanPathName(path);
    }
  }
}

// Markers on a jittered grid, away from the 128 x 64 tile borders, radius 3.5 .. 5.5 px.
std::vector<Disc> GridOfMarkers(int width, int height, double amplitude, uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> jitter(-6.0, 6.0), radius(3.5, 5.5);
  std::vector<Disc> discs;
  for (int y = 40; y + 20 < height; y += 64) {
    for (int x = 40; x + 20 < width; x += 64) {
      discs.push_back({x + jitter(rng), y + jitter(rng), radius(rng), amplitude});
    }
  }
  return discs;
}

// Matches every disc to its own centroid; returns the worst distance, or 1e9 when a disc has
// no centroid within 1 px or two discs share one. Extra centroids are counted in *extra.
double WorstMatch(const std::vector<Centroid>& centroids, const std::vector<Disc>& discs,
                  int* extra) {
  std::vector<bool> used(centroids.size(), false);
  double worst = 0.0;
  for (const Disc& disc : discs) {
    double d = 0;
    const int k = Nearest(centroids, disc.x_px, disc.y_px, &d);
    if (k < 0 || d > 1.0 || used[static_cast<size_t>(k)]) return 1e9;
    used[static_cast<size_t>(k)] = true;
    worst = std::max(worst, d);
  }
  *extra = static_cast<int>(std::count(used.begin(), used.end(), false));
  return worst;
}

DetectorOptions Adaptive() {
  DetectorOptions options;
  options.adaptive_threshold = true;
  return options;
}

TEST(AdaptiveThreshold, FindsEveryMarkerOnABackgroundRamp) {
  // Background 10 -> 120 grey levels left to right with read noise: a fixed threshold of 40
  // floods most of the image into blobs the area filter rejects, and loses those markers.
  constexpr int kWidth = 1024, kHeight = 512;
  const std::vector<Disc> discs = GridOfMarkers(kWidth, kHeight, 130.0, 17);
  const auto ramp = [](int x, int) { return 10.0 + 110.0 * x / (kWidth - 1); };
  const TestImage image = RenderOn(kWidth, kHeight, discs, 1.0, 23, ramp);
  std::vector<Centroid> centroids;

  MarkerDetector fixed(DetectorOptions{});
  fixed.Detect(image.View(), &centroids);
  int found_fixed = 0;
  for (const Disc& disc : discs) {
    double d = 0;
    if (Nearest(centroids, disc.x_px, disc.y_px, &d) >= 0 && d < 0.05) ++found_fixed;
  }
  EXPECT_LT(found_fixed, static_cast<int>(discs.size()) / 2);
  EXPECT_TRUE(fixed.tile_thresholds().empty());

  for (ScanPath path : AllPathsToTest()) {
    DetectorOptions options = Adaptive();
    options.scan = path;
    MarkerDetector adaptive(options);
    adaptive.Detect(image.View(), &centroids);
    int extra = 0;
    const double worst = WorstMatch(centroids, discs, &extra);
    EXPECT_LT(worst, 0.05) << ScanPathName(path);
    EXPECT_EQ(extra, 0) << ScanPathName(path);
    EXPECT_EQ(centroids.size(), discs.size()) << ScanPathName(path);
    // The tile thresholds follow the ramp: background at the tile's centre plus the margin,
    // within the noise of a median of nine samples.
    ASSERT_EQ(adaptive.tiles_x(), kWidth / 128);
    ASSERT_EQ(adaptive.tiles_y(), kHeight / 64);
    for (int tx = 0; tx < adaptive.tiles_x(); ++tx) {
      const double expected = std::max(40.0, ramp(128 * tx + 64, 0) + 25.0);
      EXPECT_NEAR(adaptive.tile_thresholds()[static_cast<size_t>(tx)], expected, 4.0) << tx;
    }
    if (path == ScanPath::kScalar) {
      RecordProperty("worst_error_px", std::to_string(worst));
      RecordProperty("found_with_fixed_threshold",
                     std::to_string(found_fixed) + "/" + std::to_string(discs.size()));
    }
  }
}

TEST(AdaptiveThreshold, FollowsASuddenBackgroundStepWithinAFewFrames) {
  constexpr int kWidth = 512, kHeight = 256, kStepFrame = 5;
  const std::vector<Disc> discs = GridOfMarkers(kWidth, kHeight, 150.0, 3);
  MarkerDetector detector(Adaptive());
  std::vector<Centroid> centroids;
  int first_good_after_step = -1;
  for (int frame = 0; frame < kStepFrame + 10; ++frame) {
    const double background = frame < kStepFrame ? 20.0 : 80.0;  // The lights come on.
    const TestImage image = Render(kWidth, kHeight, discs, 1.0, 100 + frame, background);
    detector.Detect(image.View(), &centroids);
    int extra = 0;
    const bool good = WorstMatch(centroids, discs, &extra) < 0.05 && extra == 0;
    if (frame < kStepFrame) {
      EXPECT_TRUE(good) << "frame " << frame;
    } else if (good && first_good_after_step < 0) {
      first_good_after_step = frame - kStepFrame;
    } else if (first_good_after_step >= 0) {
      EXPECT_TRUE(good) << "frame " << frame << ": lost again after recovering";
    }
  }
  // Smoothing 0.5: the level is halfway after one frame and within 8 levels after three.
  ASSERT_GE(first_good_after_step, 0);
  EXPECT_LE(first_good_after_step, 3);
  for (int threshold : detector.tile_thresholds()) EXPECT_NEAR(threshold, 80 + 25, 2);
  RecordProperty("frames_to_recover", first_good_after_step);

  // A restart of the history takes the new level at once.
  detector.ResetBackground();
  detector.Detect(Render(kWidth, kHeight, discs, 1.0, 7, 20.0).View(), &centroids);
  for (int threshold : detector.tile_thresholds()) EXPECT_NEAR(threshold, 45, 2);
}

TEST(AdaptiveThreshold, MarkersAcrossTileBordersAreOneCentroid) {
  // Noise-free flat background 30: every tile's threshold is 30 + 25 = 55, so the adaptive
  // detector must give exactly the fixed detector's centroids at threshold 55, including for
  // markers across a vertical border, a horizontal one and a corner of four tiles.
  const std::vector<Disc> discs = {{128.0, 64.0, 5.0}, {256.4, 100.2, 4.0}, {300.3, 127.6, 4.5}};
  const TestImage image = Render(400, 200, discs, 0.0, 1, 30.0);
  DetectorOptions fixed_options;
  fixed_options.threshold = 55;
  MarkerDetector fixed(fixed_options);
  std::vector<Centroid> expected;
  fixed.Detect(image.View(), &expected);
  ASSERT_EQ(expected.size(), discs.size());
  for (ScanPath path : AllPathsToTest()) {
    DetectorOptions options = Adaptive();
    options.scan = path;
    MarkerDetector adaptive(options);
    std::vector<Centroid> centroids;
    adaptive.Detect(image.View(), &centroids);
    for (int threshold : adaptive.tile_thresholds()) EXPECT_EQ(threshold, 55);
    ASSERT_EQ(centroids.size(), expected.size()) << ScanPathName(path);
    for (size_t k = 0; k < expected.size(); ++k) {
      EXPECT_EQ(centroids[k].x_px, expected[k].x_px) << ScanPathName(path);
      EXPECT_EQ(centroids[k].y_px, expected[k].y_px) << ScanPathName(path);
      EXPECT_EQ(centroids[k].area_px, expected[k].area_px) << ScanPathName(path);
      EXPECT_EQ(centroids[k].peak, expected[k].peak) << ScanPathName(path);
    }
  }
  int extra = 0;
  EXPECT_LT(WorstMatch(expected, discs, &extra), 0.03);

  // On a ramp, neighbouring tiles have different thresholds (some 14 levels apart here): a
  // marker across their border is still one blob, each pixel weighted against its own tile.
  const auto ramp = [](int x, int) { return 10.0 + 110.0 * x / 1023.0; };
  const std::vector<Disc> across = {{384.2, 100.0, 5.0, 130.0}, {640.0, 128.3, 4.0, 130.0}};
  MarkerDetector adaptive(Adaptive());
  std::vector<Centroid> centroids;
  adaptive.Detect(RenderOn(1024, 256, across, 1.0, 9, ramp).View(), &centroids);
  const double worst = WorstMatch(centroids, across, &extra);
  EXPECT_LT(worst, 0.05);
  EXPECT_EQ(extra, 0);
  RecordProperty("worst_error_across_ramp_tiles_px", std::to_string(worst));
}

TEST(AdaptiveThreshold, Mono16GivesTheSameCentresAsMono8) {
  // The first frame has no history, so the tile medians, thresholds and weights of a Mono16
  // copy are exactly 2^(bits - 8) times the Mono8 ones.
  constexpr int kWidth = 512, kHeight = 256;
  const auto ramp = [](int x, int) { return 10.0 + 90.0 * x / (kWidth - 1); };
  const TestImage image8 =
      RenderOn(kWidth, kHeight, GridOfMarkers(kWidth, kHeight, 130.0, 8), 1.0, 4, ramp);
  for (int bits : {12, 16}) {
    const std::vector<uint8_t> words = Restride(image8, 2 * kWidth, true, bits);
    DetectorOptions options = Adaptive();
    options.mono16_bits = bits;
    MarkerDetector detector8(options), detector16(options);
    std::vector<Centroid> centroids8, centroids16;
    detector8.Detect(image8.View(), &centroids8);
    detector16.Detect(ImageView{words.data(), kWidth, kHeight, 2 * kWidth, PixelFormat::kMono16},
                      &centroids16);
    ASSERT_FALSE(centroids8.empty());
    ASSERT_EQ(centroids16.size(), centroids8.size()) << bits;
    for (size_t k = 0; k < centroids8.size(); ++k) {
      EXPECT_NEAR(centroids16[k].x_px, centroids8[k].x_px, 1e-9) << bits;
      EXPECT_NEAR(centroids16[k].y_px, centroids8[k].y_px, 1e-9) << bits;
      EXPECT_EQ(centroids16[k].area_px, centroids8[k].area_px) << bits;
    }
    for (size_t t = 0; t < detector8.tile_thresholds().size(); ++t) {
      EXPECT_EQ(detector16.tile_thresholds()[t], detector8.tile_thresholds()[t] << (bits - 8));
    }
  }
}

TEST(AdaptiveThreshold, NoAllocationAfterWarmUp) {
  const auto ramp = [](int x, int) { return 10.0 + 0.2 * x; };
  const TestImage image = RenderOn(400, 200, GridOfMarkers(400, 200, 130.0, 2), 1.0, 5, ramp);
  MarkerDetector detector(Adaptive());
  std::vector<Centroid> centroids;
  detector.Detect(image.View(), &centroids);  // Warm-up sizes the scratch and the tile grid.
  const size_t found = centroids.size();
  ASSERT_GT(found, 0u);
  alloc_test::AllocationCounter allocations;
  for (int k = 0; k < 5; ++k) detector.Detect(image.View(), &centroids);
  EXPECT_EQ(allocations.Stop(), 0);
  EXPECT_EQ(centroids.size(), found);
}

TEST(DetectorOptions, CheckNamesTheField) {
  EXPECT_TRUE(DetectorOptions{}.Check().ok());
  DetectorOptions options;
  options.threshold = 300;
  EXPECT_NE(options.Check().message().find("'threshold'"), std::string::npos);
  options = DetectorOptions{};
  options.max_area_px = 1;
  EXPECT_NE(options.Check().message().find("'max_area_px'"), std::string::npos);
  options = DetectorOptions{};
  options.min_roundness = 1.5;
  EXPECT_NE(options.Check().message().find("'min_roundness'"), std::string::npos);
  options = DetectorOptions{};
  options.mono16_bits = 20;
  EXPECT_NE(options.Check().message().find("'mono16_bits'"), std::string::npos);
  options = DetectorOptions{};
  options.roi_width = -1;
  EXPECT_NE(options.Check().message().find("'roi_width'"), std::string::npos);
  options = DetectorOptions{};
  options.scan = static_cast<ScanPath>(9);
  EXPECT_NE(options.Check().message().find("'scan'"), std::string::npos);
  options = DetectorOptions{};
  options.max_split_area_px = -1;
  EXPECT_NE(options.Check().message().find("'max_split_area_px'"), std::string::npos);
  options = DetectorOptions{};
  options.split.min_part_fraction = 0.7;
  EXPECT_NE(options.Check().message().find("'min_part_fraction'"), std::string::npos);
  options = DetectorOptions{};
  options.background_margin = 0;
  EXPECT_NE(options.Check().message().find("'background_margin'"), std::string::npos);
  options = DetectorOptions{};
  options.tile_width_px = 8;
  EXPECT_NE(options.Check().message().find("'tile_width_px'"), std::string::npos);
  options = DetectorOptions{};
  options.tile_height_px = 0;
  EXPECT_NE(options.Check().message().find("'tile_height_px'"), std::string::npos);
  for (double smoothing : {0.0, 1.5, std::nan("")}) {
    options = DetectorOptions{};
    options.background_smoothing = smoothing;
    EXPECT_NE(options.Check().message().find("'background_smoothing'"), std::string::npos);
  }
  options = Adaptive();
  EXPECT_TRUE(options.Check().ok());
}

}  // namespace
}  // namespace mocap::acquisition

namespace mocap::acquisition {
namespace {

// A disc of radius 6 px with the part beyond a straight occluder edge (a limb in front of the
// marker) replaced by the background: `cut_fraction` of the disc's area is hidden, at a random
// angle. Noise sigma 2.
struct OccludedMarker {
  TestImage image;
  double x_px;
  double y_px;
};

OccludedMarker RenderOccluded(double cut_fraction, std::mt19937* rng) {
  constexpr double kRadius = 6.0;
  std::uniform_real_distribution<double> offset(-0.5, 0.5);
  std::uniform_real_distribution<double> angle(0.0, 2.0 * M_PI);
  const double x = 32.0 + offset(*rng);
  const double y = 32.0 + offset(*rng);
  TestImage image = Render(64, 64, {{x, y, kRadius}}, 0.0, 1, 10.0, 0.7);
  // Distance h of the edge from the centre whose cap holds cut_fraction of the disc:
  // (acos(u) - u sqrt(1 - u^2)) / pi = cut_fraction with u = h / r, by bisection.
  double lo = -1.0, hi = 1.0;
  for (int k = 0; k < 60; ++k) {
    const double u = 0.5 * (lo + hi);
    const double cap = (std::acos(u) - u * std::sqrt(1.0 - u * u)) / M_PI;
    (cap > cut_fraction ? lo : hi) = u;
  }
  const double h = 0.5 * (lo + hi) * kRadius;
  const double a = angle(*rng);
  const Eigen::Vector2d normal(std::cos(a), std::sin(a));
  std::normal_distribution<double> noise(0.0, 2.0);
  for (int j = 0; j < image.height; ++j) {
    for (int i = 0; i < image.width; ++i) {
      uint8_t& pixel = image.pixels[static_cast<size_t>(j) * image.width + i];
      const bool hidden = normal.dot(Eigen::Vector2d(i - x, j - y)) > h;
      const double level = (hidden ? 10.0 : pixel) + noise(*rng);
      pixel = static_cast<uint8_t>(std::clamp(std::lround(level), 0L, 255L));
    }
  }
  return {std::move(image), x, y};
}

TEST(CentroidRefinement, PartlyOccludedMarkersAreFittedNearTheirTrueCentre) {
  std::mt19937 rng(11);
  DetectorOptions plain;
  plain.min_roundness = 0.0;
  DetectorOptions flagged = plain;
  flagged.refine = CentroidRefinement::kFlagged;
  flagged.split_merged = true;  // The splitter rules out two touching markers first.
  DetectorOptions all = plain;
  all.refine = CentroidRefinement::kAll;
  MarkerDetector plain_detector(plain), flagged_detector(flagged), all_detector(all);
  std::vector<Centroid> centroids;
  struct Case {
    double cut_fraction;
    MarkerDetector* refined;
  };
  // A 40 % cut leaves a non-round blob (kMerged): kFlagged refines it. A 20 % cut still looks
  // round enough to pass as kGood: only kAll refines it.
  for (const Case& c : {Case{0.40, &flagged_detector}, Case{0.20, &all_detector}}) {
    double plain_sq = 0.0, refined_sq = 0.0;
    int fitted = 0;
    constexpr int kTrials = 25;
    for (int t = 0; t < kTrials; ++t) {
      const OccludedMarker marker = RenderOccluded(c.cut_fraction, &rng);
      ASSERT_TRUE(plain_detector.Detect(marker.image.View(), &centroids));
      ASSERT_EQ(centroids.size(), 1u);
      plain_sq +=
          std::pow(std::hypot(centroids[0].x_px - marker.x_px, centroids[0].y_px - marker.y_px), 2);
      ASSERT_TRUE(c.refined->Detect(marker.image.View(), &centroids));
      ASSERT_EQ(centroids.size(), 1u);
      refined_sq +=
          std::pow(std::hypot(centroids[0].x_px - marker.x_px, centroids[0].y_px - marker.y_px), 2);
      if (centroids[0].quality == CentroidQuality::kFitted) ++fitted;
    }
    const double plain_rmse = std::sqrt(plain_sq / kTrials);
    const double refined_rmse = std::sqrt(refined_sq / kTrials);
    EXPECT_GT(plain_rmse, 0.5) << "cut " << c.cut_fraction;
    EXPECT_LT(refined_rmse, 0.15) << "cut " << c.cut_fraction;
    if (c.refined == &flagged_detector) {
      EXPECT_EQ(fitted, kTrials);
    }
  }
}

TEST(CentroidRefinement, TwoMergedMarkersAreNeverFittedAsOne) {
  // Two touching discs: without splitting the blob stays kMerged (one disc cannot tell them
  // from an occluded marker, and a disc midway would be a ghost ray); with splitting they are
  // two kSplit centres near the truth, not one kFitted.
  const TestImage image = Render(64, 64, {{26.3, 32.2, 5.0}, {34.9, 32.7, 5.0}}, 2.0, 5);
  std::vector<Centroid> centroids;
  DetectorOptions options;
  options.refine = CentroidRefinement::kFlagged;
  MarkerDetector unsplit(options);
  ASSERT_TRUE(unsplit.Detect(image.View(), &centroids));
  ASSERT_EQ(centroids.size(), 1u);
  EXPECT_EQ(centroids[0].quality, CentroidQuality::kMerged);
  options.split_merged = true;
  MarkerDetector split(options);
  ASSERT_TRUE(split.Detect(image.View(), &centroids));
  ASSERT_EQ(centroids.size(), 2u);
  for (const Centroid& c : centroids) {
    EXPECT_EQ(c.quality, CentroidQuality::kSplit);
    const double error = std::min(std::hypot(c.x_px - 26.3, c.y_px - 32.2),
                                  std::hypot(c.x_px - 34.9, c.y_px - 32.7));
    EXPECT_LT(error, 0.15);
  }
}

TEST(CentroidRefinement, IsolatedMarkersStayWithinTheirCentroidAccuracy) {
  // kAll on round markers: the fitted centre is at least as good as the centroid.
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> offset(-0.5, 0.5);
  DetectorOptions all;
  all.refine = CentroidRefinement::kAll;
  MarkerDetector detector(all);
  std::vector<Centroid> centroids;
  double sq = 0.0;
  for (int t = 0; t < 20; ++t) {
    const double x = 32 + offset(rng), y = 32 + offset(rng);
    const TestImage image = Render(64, 64, {{x, y, 8.0}}, 2.0, static_cast<uint32_t>(t), 10.0, 0.5);
    ASSERT_TRUE(detector.Detect(image.View(), &centroids));
    ASSERT_EQ(centroids.size(), 1u);
    EXPECT_EQ(centroids[0].quality, CentroidQuality::kGood);
    sq += std::pow(std::hypot(centroids[0].x_px - x, centroids[0].y_px - y), 2);
  }
  EXPECT_LT(std::sqrt(sq / 20), 0.02);
}

}  // namespace
}  // namespace mocap::acquisition
