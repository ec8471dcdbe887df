// SPDX-License-Identifier: Apache-2.0
// SplitBlobInTwo: weighted 2-means along the major axis of a merged blob, with plausibility tests.
#include "acquisition/blob_split.h"

#include <algorithm>
#include <cmath>
#include <string>
#include <utility>

namespace mocap::acquisition {
namespace {

// Second moment of a unit pixel about its centre (as in the detector: pixels are uniformly lit
// squares, so one pixel is round).
constexpr double kPixelSecondMoment = 1.0 / 12.0;

// Weighted moments about a fixed origin (the blob's first pixel), which keeps the sums small.
struct Moments {
  double sum_w = 0, sum_wx = 0, sum_wy = 0, sum_wxx = 0, sum_wxy = 0, sum_wyy = 0;
  double area = 0;  // Pixels, fractional where a pixel is shared.
  int peak = 0;

  // Adds `share` (0..1] of one pixel.
  void Add(double x, double y, double w, int value, double share = 1.0) {
    const double ws = w * share;
    sum_w += ws;
    sum_wx += ws * x;
    sum_wy += ws * y;
    sum_wxx += ws * x * x;
    sum_wxy += ws * x * y;
    sum_wyy += ws * y * y;
    area += share;
    peak = std::max(peak, value);
  }
};

struct Shape {
  double x, y;  // Weighted centre (in the origin of the moments).
  double lambda_max, lambda_min;
  double axis_x, axis_y;  // Unit eigenvector of lambda_max.
  double roundness;
};

Shape ShapeOf(const Moments& m) {
  Shape s{};
  s.x = m.sum_wx / m.sum_w;
  s.y = m.sum_wy / m.sum_w;
  const double cxx = m.sum_wxx / m.sum_w - s.x * s.x + kPixelSecondMoment;
  const double cyy = m.sum_wyy / m.sum_w - s.y * s.y + kPixelSecondMoment;
  const double cxy = m.sum_wxy / m.sum_w - s.x * s.y;
  const double mean = 0.5 * (cxx + cyy);
  const double spread = std::sqrt(0.25 * (cxx - cyy) * (cxx - cyy) + cxy * cxy);
  s.lambda_max = mean + spread;
  s.lambda_min = std::max(0.0, mean - spread);
  const double angle = 0.5 * std::atan2(2.0 * cxy, cxx - cyy);
  s.axis_x = std::cos(angle);
  s.axis_y = std::sin(angle);
  s.roundness = s.lambda_max > 0 ? std::sqrt(s.lambda_min / s.lambda_max) : 1.0;
  return s;
}

Status RangeError(const char* field, const std::string& range, double value) {
  return Status::Error(std::string("blob split options: '") + field + "' must be " + range +
                       ", got " + std::to_string(value));
}

}  // namespace

Status BlobSplitOptions::Check() const {
  if (!(min_part_fraction >= 0 && min_part_fraction <= 0.5)) {
    return RangeError("min_part_fraction", "in 0..0.5", min_part_fraction);
  }
  if (!(min_part_roundness >= 0 && min_part_roundness <= 1)) {
    return RangeError("min_part_roundness", "in 0..1", min_part_roundness);
  }
  if (!(max_waist_ratio > 0 && std::isfinite(max_waist_ratio))) {
    return RangeError("max_waist_ratio", "positive", max_waist_ratio);
  }
  if (min_part_area_px < 1) return RangeError("min_part_area_px", "at least 1", min_part_area_px);
  if (iterations < 1 || iterations > 100) return RangeError("iterations", "in 1..100", iterations);
  return Status::Ok();
}

bool SplitBlobInTwo(std::span<const BlobPixel> pixels, const BlobSplitOptions& options,
                    BlobPart parts[2]) {
  if (pixels.size() < 2) return false;
  const double origin_x = pixels[0].x;
  const double origin_y = pixels[0].y;
  Moments whole;
  for (const BlobPixel& p : pixels) {
    if (!(p.w > 0)) return false;
    whole.Add(p.x - origin_x, p.y - origin_y, p.w, p.value);
  }
  const Shape shape = ShapeOf(whole);
  const double half = std::sqrt(shape.lambda_max - shape.lambda_min);
  if (half < 0.5) return false;  // Not elongated enough to hold two markers.
  double centre[2][2] = {{shape.x - half * shape.axis_x, shape.y - half * shape.axis_y},
                         {shape.x + half * shape.axis_x, shape.y + half * shape.axis_y}};

  // Lloyd iterations; a pixel belongs to part 1 when it lies beyond the perpendicular
  // bisector of the two centres.
  Moments part[2];
  for (int iteration = 0; iteration < options.iterations; ++iteration) {
    part[0] = Moments{};
    part[1] = Moments{};
    const double dx = centre[1][0] - centre[0][0];
    const double dy = centre[1][1] - centre[0][1];
    const double length = std::hypot(dx, dy);
    if (!(length > 0)) return false;
    const double ux = dx / length, uy = dy / length;
    const double cut =
        0.5 * ((centre[0][0] + centre[1][0]) * ux + (centre[0][1] + centre[1][1]) * uy);
    for (const BlobPixel& p : pixels) {
      const double x = p.x - origin_x;
      const double y = p.y - origin_y;
      // A pixel is a unit square: the one the cut crosses is shared by the fraction on each
      // side (exact for a cut along a pixel axis), so the cut does not snap to the pixel grid
      // and a symmetric pair gives symmetric centres.
      const double share1 = std::clamp(0.5 + (x * ux + y * uy - cut), 0.0, 1.0);
      if (share1 < 1.0) part[0].Add(x, y, p.w, p.value, 1.0 - share1);
      if (share1 > 0.0) part[1].Add(x, y, p.w, p.value, share1);
    }
    if (part[0].sum_w <= 0 || part[1].sum_w <= 0) return false;
    double moved = 0.0;
    for (int k = 0; k < 2; ++k) {
      const double x = part[k].sum_wx / part[k].sum_w;
      const double y = part[k].sum_wy / part[k].sum_w;
      moved = std::max(moved, std::hypot(x - centre[k][0], y - centre[k][1]));
      centre[k][0] = x;
      centre[k][1] = y;
    }
    if (moved < 1e-6) break;
  }
  // The last pass assigned pixels with the centres before their final update; at convergence
  // they are the same, and otherwise the moments are those of a consistent cut.

  Shape part_shape[2];
  for (int k = 0; k < 2; ++k) {
    if (part[k].sum_w < options.min_part_fraction * whole.sum_w) return false;
    if (part[k].area < options.min_part_fraction * whole.area ||
        part[k].area < options.min_part_area_px) {
      return false;
    }
    part_shape[k] = ShapeOf(part[k]);
    // A split that does not make both parts rounder than the whole explains nothing.
    if (part_shape[k].roundness < options.min_part_roundness ||
        part_shape[k].roundness <= shape.roundness) {
      return false;
    }
  }

  // The waist test: pixel counts in one-pixel bands across the line of centres, at the cut and
  // through each centre.
  const double dx = part_shape[1].x - part_shape[0].x;
  const double dy = part_shape[1].y - part_shape[0].y;
  const double distance = std::hypot(dx, dy);
  if (distance < 1.0) return false;
  const double ux = dx / distance, uy = dy / distance;
  const double t0 = part_shape[0].x * ux + part_shape[0].y * uy;
  const double t1 = t0 + distance;
  const double t_cut = 0.5 * (t0 + t1);
  // Tent-weighted counts (a one-pixel half-width triangle, integrating to one) estimate the
  // chord length of the blob across the axis with far less pixel-grid noise than a box.
  const auto tent = [](double t) { return std::max(0.0, 1.0 - std::abs(t)); };
  double width_cut = 0, width0 = 0, width1 = 0;
  for (const BlobPixel& p : pixels) {
    const double t = (p.x - origin_x) * ux + (p.y - origin_y) * uy;
    width_cut += tent(t - t_cut);
    width0 += tent(t - t0);
    width1 += tent(t - t1);
  }
  const double thinner = std::min(width0, width1);
  if (!(thinner > 0) || width_cut > options.max_waist_ratio * thinner) return false;

  for (int k = 0; k < 2; ++k) {
    parts[k].x_px = part_shape[k].x + origin_x;
    parts[k].y_px = part_shape[k].y + origin_y;
    parts[k].sum_w = part[k].sum_w;
    parts[k].area_px = static_cast<int64_t>(std::lround(part[k].area));
    parts[k].peak = part[k].peak;
    parts[k].roundness = part_shape[k].roundness;
  }
  if (parts[1].y_px < parts[0].y_px ||
      (parts[1].y_px == parts[0].y_px && parts[1].x_px < parts[0].x_px)) {
    std::swap(parts[0], parts[1]);
  }
  return true;
}

}  // namespace mocap::acquisition
