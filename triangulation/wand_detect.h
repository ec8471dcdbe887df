// SPDX-License-Identifier: Apache-2.0
// WandDetector: finds a calibration wand (linear or T) among one camera's centroids, with no
// calibration: collinear marker images in the wand's order and spacing ratio.
#pragma once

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
  double max_line_distance_px = 2.0;
  double max_line_distance_fraction = 0.02;
  // Largest difference between an inner marker's position ratio along its bar in the image
  // and in the wand (perspective changes the ratio when the wand points at the camera).
  double ratio_tolerance = 0.08;
  // Shortest image length of the wand (end to end, px): shorter ones are too far, too
  // foreshortened or noise.
  double min_length_px = 40;
  // Only centroids of these qualities are used; a merged or cut-off blob is a biased centre.
  bool use_saturated = true;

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
class WandDetector {
 public:
  WandDetector(CalibrationTarget wand, WandDetectOptions options);

  const CalibrationTarget& wand() const { return wand_; }

  // Fills *pixels_px (target order) and returns true when exactly one wand is found among
  // `centroids`. Does not allocate once *pixels_px has the wand's size.
  bool FindInCamera(std::span<const Centroid> centroids,
                    std::vector<Eigen::Vector2d>* pixels_px) const;
  // Every present camera of a frame set.
  WandSample FromFrameSet(const FrameSet2D& frame_set) const;

 private:
  CalibrationTarget wand_;
  WandDetectOptions options_;
};

}  // namespace mocap::triangulation
