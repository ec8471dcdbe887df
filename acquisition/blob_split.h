// SPDX-License-Identifier: Apache-2.0
// SplitBlobInTwo: separates one merged blob (two touching marker images) into two centroids.
#pragma once

#include <cstdint>
#include <span>

#include "core/status.h"

namespace mocap::acquisition {

// One bright pixel of a blob: its centre (origin at the centre of the top-left pixel), its
// weight (grey level minus threshold, > 0) and its grey level.
struct BlobPixel {
  int x;
  int y;
  double w;
  int value;
};

// One of the two markers found in a merged blob.
struct BlobPart {
  double x_px = 0.0;  // Threshold-subtracted intensity-weighted centre.
  double y_px = 0.0;
  double sum_w = 0.0;      // Total weight.
  int64_t area_px = 0;     // Pixels assigned to this part.
  int peak = 0;            // Highest grey level among them.
  double roundness = 0.0;  // sqrt(lambda_min / lambda_max) of the part's second moments.
};

// When a split is accepted. The defaults accept two touching discs of similar size from about
// 1.2 radii apart (where the pair first looks non-round) and reject a single elongated blob, a
// half-occluded disc and three markers in a row.
struct BlobSplitOptions {
  // Each part must carry at least this fraction of the blob's weight and of its pixels: a
  // tiny part is noise or a shadow, not a marker.
  double min_part_fraction = 0.2;
  // ... and at least this many pixels: two specks are not two markers.
  int min_part_area_px = 4;
  // Each part must be at least this round; a part that still holds two markers (three in a
  // row split in two) is not.
  double min_part_roundness = 0.6;
  // The blob must have a waist: its width across the line of centres at the cut, over its
  // width through the thinner part's centre, must not exceed this. Two touching discs of radius
  // 4 px or more give about 0.8 at 1.6 radii apart, a half-occluded disc or three markers in a
  // row above 1; a streak and small discs (radius 3 px at 1.6 radii, where blur and threshold
  // fill the waist) give 0.95-1.05 and stay kMerged.
  double max_waist_ratio = 0.92;
  // Iterations of the weighted 2-means refinement (it converges in two or three).
  int iterations = 6;

  Status Check() const;
};

// Splits the pixels of one non-round blob into two markers.
//
// The two centres start at the mean +/- sqrt(lambda_max - lambda_min) along the major axis of
// the weighted second moments (exactly the two centres for two equal discs, whose moments
// are d^2/4 + r^2/4 along and r^2/4 across the axis); then a weighted 2-means (Lloyd, 1982)
// assigns each pixel to the nearer centre and recomputes each centre as the weighted centroid
// of its pixels. A straight cut through the overlap of two equal discs moves each centre by
// far less than a tenth of a pixel for separations of 1.6 radii or more, since the cap of one
// disc cut off on the far side is mirrored by the cap of the other on the near side.
//
// Returns true and fills parts[0], parts[1] (ordered by y, then x) when both parts are
// plausible markers (see BlobSplitOptions); false otherwise, parts then unspecified. Does
// not allocate.
bool SplitBlobInTwo(std::span<const BlobPixel> pixels, const BlobSplitOptions& options,
                    BlobPart parts[2]);

}  // namespace mocap::acquisition
