// SPDX-License-Identifier: Apache-2.0
// Tests of MarkerDetector against independently rendered markers: blurred discs with known
// sub-pixel centres, supersampled, optionally with Gaussian read noise from a fixed seed.
#include "acquisition/marker_detector.h"

#include <algorithm>
#include <chrono>
#include <cmath>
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
TestImage Render(int width, int height, const std::vector<Disc>& discs, double noise_sigma = 0.0,
                 uint32_t seed = 1, double background = 10.0, double blur_px = 0.6) {
  std::vector<double> level(static_cast<size_t>(width) * height, background);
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
  EXPECT_EQ(centroids[0].quality, CentroidQuality::kMerged);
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

// Runs of pixels above threshold by the definition, one pixel at a time.
std::vector<detector_scan::PixelRun> BruteForceRuns(const std::vector<int>& levels, int x0, int x1,
                                                    int threshold) {
  std::vector<detector_scan::PixelRun> runs;
  for (int x = x0; x < x1; ++x) {
    if (levels[static_cast<size_t>(x)] <= threshold) continue;
    if (!runs.empty() && runs.back().x_end == x) {
      ++runs.back().x_end;
    } else {
      runs.push_back({x, x + 1});
    }
  }
  return runs;
}

TEST(DetectorScan, EveryPathFindsTheRunsOfABruteForceScan) {
  std::mt19937 rng(31);
  for (bool mono16 : {false, true}) {
    const int max_level = mono16 ? 65535 : 255;
    for (int trial = 0; trial < 400; ++trial) {
      const int width = std::uniform_int_distribution<int>(1, 300)(rng);
      const int threshold = std::uniform_int_distribution<int>(0, max_level - 1)(rng);
      // Levels cluster around the threshold (and the extremes) so that compares at the edge of
      // the range and runs of every length, across 16 / 32 pixel blocks, all occur.
      const double bright_fraction = std::uniform_real_distribution<double>(0.0, 1.0)(rng);
      std::vector<int> levels(static_cast<size_t>(width));
      for (int& level : levels) {
        const bool bright = std::uniform_real_distribution<double>(0.0, 1.0)(rng) < bright_fraction;
        const int pick = std::uniform_int_distribution<int>(0, 3)(rng);
        if (bright) {
          level = pick == 0 ? max_level : std::min(max_level, threshold + 1 + pick / 2);
        } else {
          level = pick == 0 ? 0 : threshold - pick / 2 < 0 ? 0 : threshold - pick / 2;
        }
      }
      const int x0 = std::uniform_int_distribution<int>(0, width - 1)(rng);
      const int x1 = std::uniform_int_distribution<int>(x0, width)(rng);
      // Pixels outside [x0, x1) are bright: a scanner reading them would report them.
      std::vector<int> guarded = levels;
      for (int x = 0; x < width; ++x) {
        if (x < x0 || x >= x1) guarded[static_cast<size_t>(x)] = max_level;
      }
      const int bytes = mono16 ? 2 : 1;
      std::vector<uint8_t> row(static_cast<size_t>(width) * bytes);
      for (int x = 0; x < width; ++x) {
        const int v = guarded[static_cast<size_t>(x)];
        if (mono16) {
          row[2 * static_cast<size_t>(x)] = static_cast<uint8_t>(v & 0xFF);
          row[2 * static_cast<size_t>(x) + 1] = static_cast<uint8_t>(v >> 8);
        } else {
          row[static_cast<size_t>(x)] = static_cast<uint8_t>(v);
        }
      }
      const std::vector<detector_scan::PixelRun> expected =
          BruteForceRuns(levels, x0, x1, threshold);
      std::vector<ScanPath> paths = SimdPathsToTest();
      paths.push_back(ScanPath::kScalar);
      for (ScanPath path : paths) {
        const detector_scan::ScanRowFn scan =
            mono16 ? detector_scan::Mono16Scanner(path) : detector_scan::Mono8Scanner(path);
        std::vector<detector_scan::PixelRun> runs(static_cast<size_t>(x1 - x0 + 1) / 2 + 1);
        const int count = scan(row.data(), x0, x1, threshold, runs.data());
        ASSERT_EQ(count, static_cast<int>(expected.size()))
            << ScanPathName(path) << " mono16 " << mono16 << " trial " << trial;
        for (int k = 0; k < count; ++k) {
          EXPECT_EQ(runs[static_cast<size_t>(k)].x_begin, expected[static_cast<size_t>(k)].x_begin)
              << ScanPathName(path) << " trial " << trial << " run " << k;
          EXPECT_EQ(runs[static_cast<size_t>(k)].x_end, expected[static_cast<size_t>(k)].x_end)
              << ScanPathName(path) << " trial " << trial << " run " << k;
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
}

}  // namespace
}  // namespace mocap::acquisition
