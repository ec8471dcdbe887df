// SPDX-License-Identifier: Apache-2.0
// WandDetector: finds a calibration wand (linear or T) among one camera's centroids, with no
// calibration: collinear marker images in the wand's order and spacing ratio.
#pragma once

#include <array>
#include <cstdint>
#include <span>
#include <vector>

#include <Eigen/Core>

#include "core/calibration_target.h"
#include "core/status.h"
#include "core/types.h"

namespace mocap::triangulation {

struct WandDetectOptions {
  // Marker images of one bar must lie on a line: the largest distance of an inner marker from
  // the line through the bar's end markers, in px, plus a fraction of the bar's image length
  // (the lens is not yet calibrated, so a wide lens bends the line near the image border).
  // 1.5 px covers centroid noise and the bias of small or partly hidden blobs; 1 % of the
  // length covers the bending of the sim's k1 = -0.2, k2 = 0.07 lens (measured: at most 0.6 %
  // of the wand's image length over random poses, see wand_detect_test). Every pixel of
  // slack lets more chance stray triples pass for a wand, so these are kept tight.
  double max_line_distance_px = 1.5;
  double max_line_distance_fraction = 0.01;
  // Largest difference between an inner marker's position ratio along its bar in the image
  // and in the wand (perspective changes the ratio when the wand points at the camera).
  // With ends at depths z0 and z1 a marker at ratio r images at r z1 / ((1 - r) z0 + r z1):
  // for wand500 (r = 0.4) 0.08 accepts z1 / z0 in [0.71, 1.38], i.e. a 500 mm wand pointing
  // straight at a camera 1.3 m away; it must stay below |1 - 2 r| / 2 (0.1 for wand500) or the
  // wand's two ends could not be told apart (the detector's Check() enforces it).
  double ratio_tolerance = 0.08;
  // Blob sizes, when centroids carry an area (0 disables): a blob's diameter 2 sqrt(area / pi)
  // may be off the marker's image diameter by this factor (threshold, blur, saturation bloom).
  // The markers of one bar are at similar depths (within the 1.38 the ratio test allows), so
  // their blob diameters may differ by at most this factor; and a bar of length L mm with
  // markers of diameter D mm images at most L / D marker diameters long, so its image length
  // may be at most this factor times L / D times its blobs' mean diameter. This rejects most
  // chance triples of small strays far apart.
  double size_tolerance = 2.0;
  // Shortest image length of the wand (end to end, px): shorter ones are too far, too
  // foreshortened or noise. For a T-wand it applies to the cross bar and to the stem.
  double min_length_px = 40;
  // Only centroids of these qualities are used; a merged or cut-off blob is a biased centre.
  bool use_saturated = true;
  // A camera with more usable centroids than this (a body or a window in view) gives no view:
  // the search is cubic in the count, and so many blobs make a chance wand-like triple likely.
  // At most kMaxCentroids.
  int max_centroids = 40;
  // T-wand: smallest image angle between the cross bar and the stem. Seen nearly edge-on, the
  // five markers lie almost on one line and their roles are no longer clear.
  double min_stem_angle_deg = 3.0;

  static constexpr int kMaxCentroids = 64;

  Status Check() const;
};

// One camera's view of the wand: the pixel of every wand marker, in the target's marker order.
struct WandView {
  int camera = -1;
  std::vector<Eigen::Vector2d> pixels_px;
};

// The wand at one instant: the cameras that identified it once and unambiguously.
struct WandSample {
  int64_t frame_index = 0;
  TimeNs rig_time_ns = 0;
  std::vector<WandView> views;
};

// Identifies the wand in centroids. A camera where the wand is not seen exactly once (absent,
// partly out of view, hidden, or two candidate triples) gives no view: a missing view costs a
// sample, a wrong one would corrupt the solve.
//
// Supported wands: a linear wand (all markers on a line, 3 to kMaxBarMarkers of them, spaced
// asymmetrically so the ends can be told apart) and a T-wand (markers 0-2 a cross bar, the
// others a stem of at least 2 markers on a line through one cross-bar marker, the hub). Each
// bar is found as collinear centroids whose spacing ratios match the wand's; a T is a cross
// bar and a stem sharing the hub's centroid. Any further centroid on a bar between its ends
// makes the view ambiguous (a stray on the wand line gives no view rather than a wrong one).
class WandDetector {
 public:
  static constexpr int kMaxBarMarkers = 8;

  WandDetector(CalibrationTarget wand, WandDetectOptions options);

  const CalibrationTarget& wand() const { return wand_; }
  const WandDetectOptions& options() const { return options_; }
  // Ok when the options are valid and the target is a wand this detector can identify; when
  // not, FindInCamera never finds anything and this says why.
  const Status& Check() const { return status_; }

  // Fills *pixels_px (target order) and returns true when exactly one wand is found among
  // `centroids`. Does not allocate once *pixels_px has the wand's size.
  bool FindInCamera(std::span<const Centroid> centroids,
                    std::vector<Eigen::Vector2d>* pixels_px) const;
  // Every present camera of a frame set.
  WandSample FromFrameSet(const FrameSet2D& frame_set) const;

  // A line of wand markers, ordered along it: the target index and the position ratio (0 at
  // the first marker, 1 at the last) of each.
  struct Bar {
    int size = 0;
    std::array<int, kMaxBarMarkers> marker{};
    std::array<double, kMaxBarMarkers> ratio{};
    double length_mm = 0.0;
  };

 private:
  Status BuildBars();

  CalibrationTarget wand_;
  WandDetectOptions options_;
  Status status_;
  int num_bars_ = 0;  // 1: linear wand, 2: T-wand (bars_[0] cross bar, bars_[1] stem).
  std::array<Bar, 2> bars_{};
  int hub_in_bar0_ = -1;  // T-wand: the cross-bar position the stem starts from.
};

}  // namespace mocap::triangulation
