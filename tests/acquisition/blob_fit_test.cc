// SPDX-License-Identifier: Apache-2.0
// Tests of BlobFitter against markers rendered by an independent supersampled renderer.
#include "acquisition/blob_fit.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <numbers>
#include <random>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "common/alloc_counter.h"

namespace mocap::acquisition {
namespace {

constexpr double kBackground = 10.0;
constexpr double kAmplitude = 180.0;
// The renderer samples the scene on a grid kSuper times finer than the pixels (each sample
// itself the mean of 4 x 4 point tests, so the disc edge is anti-aliased), blurs it with
// cv::GaussianBlur and averages kSuper x kSuper samples into each pixel (cv::resize,
// INTER_AREA): the pixel integral of the blurred scene, by a different route from the
// fitter's tabulated profile.
constexpr int kSuper = 8;

struct Disc {
  double x, y, r;
};

// An occluder: the half-plane n . p > offset (unit n) hides everything behind it at level
// kOccluderLevel.
struct HalfPlane {
  double nx = 0, ny = 0, offset = 1e9;
};
constexpr double kOccluderLevel = kBackground;

// Renders discs (their union: a nearer marker hides a farther one) and an optional occluder
// into a width x height double image.
cv::Mat RenderScene(int width, int height, const std::vector<Disc>& discs, double blur_px,
                    const HalfPlane& occluder = HalfPlane{}) {
  cv::Mat fine(height * kSuper, width * kSuper, CV_64F);
  for (int yy = 0; yy < fine.rows; ++yy) {
    for (int xx = 0; xx < fine.cols; ++xx) {
      double coverage = 0.0, hidden = 0.0;
      for (int j = 0; j < 4; ++j) {
        for (int i = 0; i < 4; ++i) {
          const double x = (xx + (i + 0.5) / 4.0) / kSuper - 0.5;
          const double y = (yy + (j + 0.5) / 4.0) / kSuper - 0.5;
          if (occluder.nx * x + occluder.ny * y > occluder.offset) {
            hidden += 1.0 / 16;
            continue;
          }
          for (const Disc& d : discs) {
            if ((x - d.x) * (x - d.x) + (y - d.y) * (y - d.y) < d.r * d.r) {
              coverage += 1.0 / 16;
              break;
            }
          }
        }
      }
      fine.at<double>(yy, xx) =
          hidden * kOccluderLevel + (1.0 - hidden) * kBackground + kAmplitude * coverage;
    }
  }
  cv::Mat blurred;
  const double sigma = blur_px * kSuper;
  const int ksize = 2 * static_cast<int>(std::ceil(4 * sigma)) + 1;
  cv::GaussianBlur(fine, blurred, cv::Size(ksize, ksize), sigma, sigma, cv::BORDER_REPLICATE);
  cv::Mat out;
  cv::resize(blurred, out, cv::Size(width, height), 0, 0, cv::INTER_AREA);
  return out;
}

// Adds Gaussian noise and quantises to Mono8 (or to Mono16 words holding `bits` bits).
struct Image {
  std::vector<uint8_t> bytes;
  ImageView view;
};
Image Quantise(const cv::Mat& mean, double sigma, std::mt19937_64* rng, bool mono16 = false,
               int bits = 8) {
  Image image;
  const int bpp = mono16 ? 2 : 1;
  image.bytes.resize(static_cast<size_t>(mean.rows * mean.cols * bpp));
  std::normal_distribution<double> noise(0.0, sigma);
  const double scale = mono16 ? static_cast<double>(1 << (bits - 8)) : 1.0;
  const double full = mono16 ? (1 << bits) - 1 : 255;
  for (int y = 0; y < mean.rows; ++y) {
    for (int x = 0; x < mean.cols; ++x) {
      const double level = (mean.at<double>(y, x) + (sigma > 0 ? noise(*rng) : 0.0)) * scale;
      const int q = static_cast<int>(std::clamp(std::round(level), 0.0, full));
      const size_t i = static_cast<size_t>(y * mean.cols + x);
      if (mono16) {
        image.bytes[2 * i] = static_cast<uint8_t>(q & 0xff);
        image.bytes[2 * i + 1] = static_cast<uint8_t>(q >> 8);
      } else {
        image.bytes[i] = static_cast<uint8_t>(q);
      }
    }
  }
  image.view = ImageView{image.bytes.data(), mean.cols, mean.rows, mean.cols * bpp,
                         mono16 ? PixelFormat::kMono16 : PixelFormat::kMono8};
  return image;
}

// The threshold-subtracted intensity-weighted centroid of all pixels above `threshold`, and the
// radius from their count: what the detector hands the fitter.
BlobFitStart ThresholdCentroid(const ImageView& view, double threshold) {
  double sw = 0, swx = 0, swy = 0;
  int area = 0;
  for (int y = 0; y < view.height; ++y) {
    for (int x = 0; x < view.width; ++x) {
      const double v = view.Row(y)[x];
      if (v > threshold) {
        sw += v - threshold;
        swx += (v - threshold) * x;
        swy += (v - threshold) * y;
        ++area;
      }
    }
  }
  if (sw <= 0) return BlobFitStart{view.width / 2.0, view.height / 2.0, 1.0};
  return BlobFitStart{swx / sw, swy / sw, std::sqrt(area / std::numbers::pi)};
}

TEST(BlobFitOptions, CheckNamesTheField) {
  EXPECT_TRUE(BlobFitOptions{}.Check().ok());
  BlobFitOptions options;
  options.robust_scale = 0;
  const Status status = options.Check();
  EXPECT_FALSE(status.ok());
  EXPECT_NE(status.message().find("robust_scale"), std::string::npos) << status.message();
  options = BlobFitOptions{};
  options.max_iterations = 1;
  EXPECT_NE(options.Check().message().find("max_iterations"), std::string::npos);
}

// The table against the closed form at the disc centre, 1 - exp(-r^2 / 2 s^2), and against a
// brute-force 2D integral of the Gaussian over the disc elsewhere.
TEST(BlobFitProfile, TableMatchesIndependentIntegrals) {
  using blob_fit_internal::TabulatedDiscProfile;
  for (double r : {1.0, 1.5, 3.0, 8.0}) {
    for (double s : {0.6, 1.0, 1.5}) {
      EXPECT_NEAR(TabulatedDiscProfile(0.0, r, s), 1.0 - std::exp(-r * r / (2 * s * s)), 2e-4)
          << "r " << r << " s " << s;
      for (double d : {0.5 * r, r - 0.3 * s, r, r + 0.7 * s, r + 2 * s}) {
        // Polar midpoint rule over the disc: sum of the Gaussian at (d, 0).
        constexpr int kRadial = 400, kAngular = 400;
        double sum = 0.0;
        for (int i = 0; i < kRadial; ++i) {
          const double rho = (i + 0.5) * r / kRadial;
          for (int j = 0; j < kAngular; ++j) {
            const double phi = (j + 0.5) * 2 * std::numbers::pi / kAngular;
            const double dx = rho * std::cos(phi) - d, dy = rho * std::sin(phi);
            sum += rho * std::exp(-(dx * dx + dy * dy) / (2 * s * s));
          }
        }
        const double exact = sum * (r / kRadial) * (2 * std::numbers::pi / kAngular) /
                             (2 * std::numbers::pi * s * s);
        EXPECT_NEAR(TabulatedDiscProfile(d, r, s), exact, 2e-4)
            << "r " << r << " s " << s << " d " << d;
      }
    }
  }
}

TEST(BlobFitter, UnoccludedDiscWithinTwoHundredthsAtSigmaTwo) {
  BlobFitter fitter(BlobFitOptions{});
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> offset(-0.5, 0.5);
  for (double r : {2.0, 3.0, 4.0, 6.0, 8.0, 10.0}) {
    const int size = static_cast<int>(2 * r) + 14;
    double sum_sq = 0.0;
    constexpr int kTrials = 8;
    for (int t = 0; t < kTrials; ++t) {
      const double cx = size / 2 + offset(rng), cy = size / 2 + offset(rng);
      const cv::Mat mean = RenderScene(size, size, {{cx, cy, r}}, 0.7);
      const Image image = Quantise(mean, 2.0, &rng);
      const BlobFitStart start = ThresholdCentroid(image.view, kBackground + 8);
      const BlobFitResult fit = fitter.FitOne(image.view, 8, start);
      ASSERT_TRUE(fit.ok) << "r " << r << " termination " << static_cast<int>(fit.termination);
      EXPECT_EQ(fit.termination, BlobFitTermination::kConverged);
      EXPECT_NEAR(fit.radius_px, r, 0.1);
      EXPECT_NEAR(fit.blur_px, 0.7, 0.15);
      // Small discs trade amplitude for radius and blur (nearly Gaussian images).
      EXPECT_NEAR(fit.amplitude, kAmplitude, r < 4 ? 12.0 : 5.0);
      EXPECT_NEAR(fit.noise, 2.0, 0.6);
      EXPECT_LT(fit.sigma_xy_px, 0.03);
      sum_sq += (fit.x_px - cx) * (fit.x_px - cx) + (fit.y_px - cy) * (fit.y_px - cy);
    }
    EXPECT_LT(std::sqrt(sum_sq / kTrials), 0.02) << "r " << r;
  }
}

// A straight occluder edge cutting 25 % of the disc at several angles: the centroid moves
// towards the visible part, the robust fit follows the visible rim.
TEST(BlobFitter, OccludedDiscFitsTheVisibleRim) {
  BlobFitter fitter(BlobFitOptions{});
  std::mt19937_64 rng(11);
  for (double r : {4.0, 6.0}) {
    // Chord at distance h from the centre whose segment holds 25 % of the area:
    // (theta - sin theta) / (2 pi) = 0.25 with theta = 2 acos(h / r).
    double lo = 0, hi = r;
    for (int i = 0; i < 60; ++i) {
      const double h = 0.5 * (lo + hi);
      const double theta = 2 * std::acos(h / r);
      ((theta - std::sin(theta)) / (2 * std::numbers::pi) > 0.25 ? lo : hi) = h;
    }
    const double h = 0.5 * (lo + hi);
    for (double angle : {0.3, 1.9, 3.6, 5.1}) {
      const int size = static_cast<int>(2 * r) + 14;
      const double cx = size / 2 + 0.23, cy = size / 2 - 0.17;
      HalfPlane occluder{std::cos(angle), std::sin(angle), 0};
      occluder.offset = occluder.nx * cx + occluder.ny * cy + h;
      const cv::Mat mean = RenderScene(size, size, {{cx, cy, r}}, 0.7, occluder);
      const Image image = Quantise(mean, 2.0, &rng);
      const BlobFitStart start = ThresholdCentroid(image.view, kBackground + 8);
      const double centroid_error = std::hypot(start.x_px - cx, start.y_px - cy);
      EXPECT_GT(centroid_error, 0.2) << "r " << r << " angle " << angle;
      const BlobFitResult fit = fitter.FitOne(image.view, 8, start);
      ASSERT_TRUE(fit.ok) << "r " << r << " angle " << angle;
      EXPECT_LT(std::hypot(fit.x_px - cx, fit.y_px - cy), 0.1)
          << "r " << r << " angle " << angle << " centroid error " << centroid_error;
      EXPECT_NEAR(fit.radius_px, r, 0.2);
    }
  }
}

TEST(BlobFitter, TouchingPairAtOnePointSevenRadii) {
  BlobFitter fitter(BlobFitOptions{});
  std::mt19937_64 rng(13);
  // Below r = 5 px the pair model's error at the blurred waist (D1 D2 for the lens) leaves
  // 0.05-0.056 px at 1.7 radii (see the touching-pair sweep in docs/detection.md).
  for (double r : {5.0, 6.0, 8.0}) {
    for (double angle : {0.0, 0.7, 2.2}) {
      const double separation = 1.7 * r;
      const int size = static_cast<int>(2 * r + separation) + 14;
      const double mx = size / 2.0 + 0.13, my = size / 2.0 - 0.31;
      const Disc a{mx - 0.5 * separation * std::cos(angle), my - 0.5 * separation * std::sin(angle),
                   r};
      const Disc b{mx + 0.5 * separation * std::cos(angle), my + 0.5 * separation * std::sin(angle),
                   r};
      const cv::Mat mean = RenderScene(size, size, {a, b}, 0.7);
      const Image image = Quantise(mean, 2.0, &rng);
      // Rough starts, as a split of the merged blob would give (biased towards the waist).
      const double towards = 0.3;
      BlobFitStart start[2] = {
          {a.x + towards * std::cos(angle), a.y + towards * std::sin(angle), 0.9 * r},
          {b.x - towards * std::cos(angle), b.y - towards * std::sin(angle), 0.9 * r}};
      BlobFitResult out[2];
      ASSERT_TRUE(fitter.FitTwo(image.view, 8, start, out)) << "r " << r << " angle " << angle;
      EXPECT_LT(std::hypot(out[0].x_px - a.x, out[0].y_px - a.y), 0.05)
          << "r " << r << " angle " << angle << " termination "
          << static_cast<int>(out[0].termination) << " iterations " << out[0].iterations;
      EXPECT_LT(std::hypot(out[1].x_px - b.x, out[1].y_px - b.y), 0.05)
          << "r " << r << " angle " << angle;
    }
  }
}

TEST(BlobFitter, Mono16WithTwelveBits) {
  BlobFitter fitter(BlobFitOptions{});
  std::mt19937_64 rng(17);
  const double cx = 15.37, cy = 14.81, r = 5.0;
  const cv::Mat mean = RenderScene(30, 30, {{cx, cy, r}}, 0.8);
  const Image image = Quantise(mean, 2.0, &rng, /*mono16=*/true, /*bits=*/12);
  const BlobFitResult fit = fitter.FitOne(image.view, 12, 15.0, 15.0, 4.5);
  ASSERT_TRUE(fit.ok);
  EXPECT_LT(std::hypot(fit.x_px - cx, fit.y_px - cy), 0.03);
  // Levels come back on the Mono8 scale.
  EXPECT_NEAR(fit.amplitude, kAmplitude, 5.0);
  EXPECT_NEAR(fit.background, kBackground, 1.0);
}

TEST(BlobFitter, WindowClippedAtTheBorderIsReported) {
  BlobFitter fitter(BlobFitOptions{});
  std::mt19937_64 rng(19);
  // The disc centre 2 px inside the left border and the window reaches beyond it.
  const double cx = 2.2, cy = 12.4, r = 4.0;
  const cv::Mat mean = RenderScene(26, 26, {{cx, cy, r}}, 0.7);
  const Image image = Quantise(mean, 2.0, &rng);
  const BlobFitResult fit = fitter.FitOne(image.view, 8, 3.0, 12.0, 3.5);
  EXPECT_TRUE(fit.clipped);
  if (fit.ok) {
    EXPECT_LT(std::hypot(fit.x_px - cx, fit.y_px - cy), 0.1);
  }
  // A start entirely outside the image: no window at all.
  const BlobFitResult outside = fitter.FitOne(image.view, 8, -40.0, 12.0, 3.0);
  EXPECT_FALSE(outside.ok);
  EXPECT_EQ(outside.termination, BlobFitTermination::kBadInput);
  // A pair cut by the corner does not crash either.
  const BlobFitStart pair[2] = {{0.5, 0.5, 3.0}, {25.5, 25.5, 3.0}};
  BlobFitResult out[2];
  fitter.FitTwo(image.view, 8, pair, out);
  EXPECT_TRUE(out[0].clipped);
}

TEST(BlobFitter, HotPixelAndEmptyWindowAreRejected) {
  BlobFitter fitter(BlobFitOptions{});
  std::mt19937_64 rng(23);
  const cv::Mat flat(24, 24, CV_64F, cv::Scalar(kBackground));
  Image image = Quantise(flat, 2.0, &rng);
  const BlobFitResult empty = fitter.FitOne(image.view, 8, 12.0, 12.0, 3.0);
  EXPECT_FALSE(empty.ok);
  image.bytes[12 * 24 + 12] = 255;  // A hot pixel.
  const BlobFitResult hot =
      fitter.FitOne(image.view, 8, 12.0, 12.0, std::sqrt(1 / std::numbers::pi));
  EXPECT_FALSE(hot.ok) << "radius " << hot.radius_px << " blur " << hot.blur_px;
  // Malformed input.
  ImageView bad = image.view;
  bad.stride_bytes = 3;
  EXPECT_EQ(fitter.FitOne(bad, 8, 12.0, 12.0, 3.0).termination, BlobFitTermination::kBadInput);
  EXPECT_FALSE(fitter.FitOne(image.view, 8, NAN, 12.0, 3.0).ok);
  EXPECT_FALSE(fitter.FitOne(image.view, 8, 12.0, 12.0, -1.0).ok);
}

TEST(BlobFitter, NoAllocationAfterWarmUp) {
  BlobFitter fitter(BlobFitOptions{});
  std::mt19937_64 rng(29);
  const cv::Mat mean = RenderScene(40, 40, {{20.3, 19.6, 6.0}, {8.2, 8.1, 3.0}}, 0.7);
  const Image image = Quantise(mean, 2.0, &rng);
  const BlobFitStart pair[2] = {{20.0, 20.0, 5.5}, {8.0, 8.0, 3.0}};
  BlobFitResult out[2];
  fitter.FitOne(image.view, 8, 20.0, 20.0, 5.5);  // Warm-up: the largest window.
  fitter.FitTwo(image.view, 8, pair, out);
  alloc_test::AllocationCounter counter;
  const BlobFitResult one = fitter.FitOne(image.view, 8, 20.0, 20.0, 5.5);
  const BlobFitResult small = fitter.FitOne(image.view, 8, 8.0, 8.0, 3.0);
  fitter.FitTwo(image.view, 8, pair, out);
  EXPECT_EQ(counter.Stop(), 0);
  EXPECT_TRUE(one.ok);
  EXPECT_TRUE(small.ok);
}

}  // namespace
}  // namespace mocap::acquisition
