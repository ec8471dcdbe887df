// SPDX-License-Identifier: Apache-2.0
// MarkerDetector: reduces one grey camera image to sub-pixel marker centroids (threshold,
// run-based connected components, intensity-weighted centre, area / roundness / peak filters).
#pragma once

#include <cstdint>
#include <vector>

#include "acquisition/blob_fit.h"
#include "acquisition/blob_split.h"
#include "acquisition/detector_scan.h"
#include "core/status.h"
#include "core/types.h"

namespace mocap::acquisition {

// Model-fit refinement of centroids (BlobFitter: a blurred-disc image model fitted with a
// robust loss; see docs/detection.md). The fit costs about 70 us (r = 3 px) to 370 us
// (r = 12 px) per marker, so it runs only where it pays.
enum class CentroidRefinement : uint8_t {
  kNone = 0,
  // Blobs the moments cannot centre: with split_merged on, a non-round blob the splitter left
  // whole (it has no waist: a partly occluded marker, not two touching ones) is fitted with one
  // disc and, when that disc can hold the blob (see fit_max_area_ratio), becomes kFitted with
  // the fitted centre (without splitting, a non-round blob may be two markers, which one disc
  // cannot tell apart from an occluded one: it stays kMerged); the two kSplit parts of a split blob
  // of radius >= min_pair_fit_radius_px are fitted jointly (below that the split centres are better
  // than the pair fit).
  kFlagged = 1,
  // Also every kGood / kSaturated marker of radius >= min_fit_radius_px (the centre reaches
  // the Cramer-Rao bound where the threshold-subtracted centroid does not: large sharp
  // markers); for offline work and low marker counts.
  kAll = 2,
};

struct DetectorOptions {
  // Grey level, on the Mono8 scale, above which a pixel belongs to a marker. The weight of a
  // pixel in the centroid is its level minus this threshold.
  int threshold = 40;
  // Mono16 images: significant bits of the 16-bit words (10, 12 or 16). Levels given on the
  // Mono8 scale (threshold, min_peak) are multiplied by 2^(bits - 8), and full scale (for the
  // saturation flag) is 2^bits - 1.
  int mono16_bits = 16;
  // Mono16 images: when positive, the threshold in raw 16-bit units instead of the scaled one.
  int threshold16 = 0;
  // Accepted blob area in pixels above threshold: rejects hot pixels, noise and floods.
  double min_area_px = 3;
  double max_area_px = 5000;
  // Blobs less round than this (sqrt of the minor / major eigenvalue of the weighted second
  // moments) are discarded; those below merged_roundness are kept but flagged kMerged.
  // Low enough that two or three touching markers survive as one kMerged blob: triangulation
  // does not use it as a ray, but it tells that camera did see something there.
  double min_roundness = 0.2;
  double merged_roundness = 0.7;
  // Blobs flagged kMerged (not touching the border, area at most max_split_area_px) are split
  // into two centroids flagged kSplit when the pixels look like two touching markers (see
  // SplitBlobInTwo); otherwise they stay one kMerged centroid. Off by default: in the demos
  // it raises the reconstructed fraction (4 cameras, walk: 0.872 -> 0.944) and lowers ghosts,
  // but split centres (errors 0.02-0.07 px against 0.016 px for isolated markers) raise the
  // 3D RMSE (pirouette: 0.077 -> 0.127 mm).
  bool split_merged = false;
  double max_split_area_px = 2000;
  BlobSplitOptions split;
  // Model-fit refinement (off by default: see CentroidRefinement for what it costs).
  CentroidRefinement refine = CentroidRefinement::kNone;
  BlobFitOptions fit;
  double min_fit_radius_px = 2.0;       // kAll: smaller markers keep their centroid.
  double min_pair_fit_radius_px = 6.0;  // kFlagged: split pairs at least this large.
  // A non-round blob is one partly hidden marker only when its area above threshold is at most
  // this times the area of the fitted disc grown by 1 px (the blurred rim above threshold);
  // two merged markers have about twice one disc's area, and the robust fit locks onto one.
  double fit_max_area_ratio = 1.15;
  // Minimum peak grey level (Mono8 scale) of an accepted blob; 0 accepts any.
  int min_peak = 0;
  // Region of interest in pixels; width or height 0 means "to the image border". Blobs that
  // touch the ROI border are flagged kTouchesEdge. Centroids are in full-image pixels.
  int roi_x = 0;
  int roi_y = 0;
  int roi_width = 0;
  int roi_height = 0;
  // Adaptive threshold, for backgrounds that are not dark everywhere (daylight through a
  // window, a lit floor): the region of interest is cut into tiles of tile_width_px x
  // tile_height_px pixels from its top-left corner (the last column and row of tiles may be
  // narrower), and each tile's threshold is max(threshold, background + background_margin),
  // background being the tile's level estimated in every frame (the median of a 3 x 3 grid of
  // its pixels: markers cover far fewer than half of them) and smoothed over frames. A pixel is
  // bright when above its own tile's threshold; the weights of a blob's pixels are I minus the
  // lowest threshold among the blob's tiles, one level for the whole blob (a step of weight at
  // a tile border would pull a marker across it towards the lower side: 0.2 px for a step of
  // 14 levels). Off: one threshold for the image.
  bool adaptive_threshold = false;
  // Grey levels (Mono8 scale) above the background that a pixel needs to count as a marker.
  int background_margin = 25;
  // Tile size in pixels. Widths that are multiples of 128 keep the Mono8 SIMD scans at full
  // speed.
  int tile_width_px = 128;
  int tile_height_px = 64;
  // Weight of the newest frame's estimate in each tile's running background level
  // (exponential smoothing): 1 follows every frame, smaller values average out noise and
  // follow a change of background more slowly (0.5: within 1 % of a step after 7 frames).
  double background_smoothing = 0.5;
  // Row scanner used to find bright pixels. kAuto picks the widest SIMD path the CPU runs
  // (AVX2, else SSE2, else scalar); the explicit paths are for tests and benchmarks, and one
  // the CPU lacks falls back to the widest supported path below it. Every path gives exactly
  // the same centroids.
  ScanPath scan = ScanPath::kAuto;

  Status Check() const;
};

// Finds bright blobs in one image and reports their intensity-weighted centroids.
//
// One pass over the rows of the region of interest: runs of pixels above the threshold (found
// 16 or 32 pixels at a time with SSE2 / AVX2 compares, skipping dark blocks, their moments
// taken from the same vectors; detector_scan.h) are joined with the 8-connected runs of the
// previous row through union-find over blob labels (the run-length flavour of the classic
// two-pass labelling of Rosenfeld & Pfaltz, 1966), and each blob accumulates the moments of
// w = I - threshold (per tile with adaptive_threshold, see DetectorOptions). The centre is
// (sum w x, sum w y) / sum w with the origin at the centre of the top-left pixel; roundness is
// sqrt(lambda_min / lambda_max) of the weighted central second moments.
//
// One instance per camera: not thread-safe. Internal scratch is reused, so after the first
// frames Detect() does not allocate.
class MarkerDetector {
 public:
  explicit MarkerDetector(DetectorOptions options);

  const DetectorOptions& options() const { return options_; }
  // The row scanner actually in use (options().scan resolved against this CPU).
  ScanPath scan_path() const { return scan_path_; }

  // Clears *centroids and fills it with the accepted blobs in raster order of their first
  // pixel. Mono8 and Mono16 (little-endian words) images are supported; an image of width or
  // height 0 gives no centroids. Returns false for a malformed image (no pixel data, negative
  // size, stride shorter than a row, unknown pixel format): no centroids, last_status() says
  // why and bad_images() counts it. The result is deliberately not [[nodiscard]]: a caller
  // that only wants centroids may ignore it and read bad_images() when it reports.
  bool Detect(const ImageView& image, std::vector<Centroid>* centroids);

  // The outcome of the latest Detect(): OK, or why the image was rejected.
  const Status& last_status() const { return last_status_; }
  // Malformed images seen since construction.
  int64_t bad_images() const { return bad_images_; }

  // Adaptive threshold: the tile thresholds the latest Detect() used, in the image's pixel
  // units, row by row of tiles (tiles_x() per row of tiles); empty when adaptive_threshold
  // is off or no image has been seen.
  const std::vector<int>& tile_thresholds() const { return tile_thresholds_; }
  int tiles_x() const { return tiles_x_; }
  int tiles_y() const { return tiles_y_; }
  // Forgets the background history, so the next image sets the levels on its own (after a
  // change of exposure or gain, say). A change of image size, format or region of interest
  // does this by itself.
  void ResetBackground() { background_valid_ = false; }

 private:
  struct Run {
    int x_begin;  // First pixel of the run.
    int x_end;    // One past the last pixel.
    int label;    // Blob label at the time the run was found (resolve with Find()).
  };
  struct StoredRun {
    int y;
    int x_begin;
    int x_end;
    int label;
  };
  struct Blob {
    double sum_w, sum_wx, sum_wy, sum_wxx, sum_wxy, sum_wyy;
    int64_t area;
    int peak;
    int x_min, x_max, y_min, y_max;
  };
  // Adaptive threshold only, one per blob: the blob's moments are of w = I - reference (the
  // threshold of its first pixel's tile); the sums of its pixel positions let them move to
  // another threshold (w changes by a constant), which merging blobs and the final lowest
  // threshold need.
  struct BlobTiles {
    int reference;
    int lowest;  // Lowest threshold among the blob's pixels.
    double sum_x, sum_y, sum_xx, sum_xy, sum_yy;
  };

  // Finds the runs of every row of [x0, x1) x [y0, y1), their moments, and the blobs they
  // join into. `threshold` is the fixed threshold; with adaptive_threshold the tile
  // thresholds are used instead.
  void Label(const ImageView& image, int threshold, int x0, int y0, int x1, int y1,
             detector_scan::ScanRowsFn scan_rows);
  // Estimates the background of every tile from this image, smooths it with the history and
  // sets tile_thresholds_ (levels in the image's units: base threshold, margin, top level).
  void UpdateTileThresholds(const ImageView& image, int x0, int y0, int x1, int y1,
                            int base_threshold, int margin, int max_level);
  // Adaptive threshold: moves each blob's moments to the lowest threshold of its tiles.
  void SettleBlobThresholds();
  int Find(int label);
  int Union(int a, int b);
  int NewBlob(int x_begin, int y);

  bool RejectImage(Status status);
  // The model-fit pass over the accepted centroids (options().refine).
  void RefineCentroids(const ImageView& image, std::vector<Centroid>* centroids);
  // Marks the blobs to try splitting and gathers their runs, sorted by blob, into split_runs_.
  void CollectSplitRuns(int x0, int y0, int x1, int y1);
  // Reads the pixels of the split_runs_ [begin, end) again from the image and splits them.
  bool SplitBlob(const ImageView& image, int threshold, size_t begin, size_t end,
                 BlobPart parts[2]);

  DetectorOptions options_;
  BlobFitter fitter_;
  ScanPath scan_path_;
  detector_scan::ScanRowsFn scan_mono8_;
  detector_scan::ScanRowsFn scan_mono16_;
  Status last_status_;
  int64_t bad_images_ = 0;
  // Bright runs of the rows being labelled, their moments and the runs per row; runs of this
  // row and the previous one with their labels. Sized for the largest image seen, never
  // shrunk.
  std::vector<detector_scan::PixelRun> row_runs_;
  std::vector<detector_scan::RunMoments> row_moments_;
  std::vector<int> row_counts_;
  std::vector<Run> previous_runs_;
  std::vector<Run> current_runs_;
  // Adaptive threshold: the tile grid the history belongs to (region of interest, pixel
  // format), the sample positions, the samples of the current image (nine per tile, sample k
  // of every tile together), the smoothed background and the thresholds of each tile.
  int tiles_x_ = 0;
  int tiles_y_ = 0;
  int tiles_x0_ = 0, tiles_y0_ = 0, tiles_x1_ = 0, tiles_y1_ = 0;
  PixelFormat tiles_format_ = PixelFormat::kMono8;
  bool background_valid_ = false;
  std::vector<int> sample_x_;  // Three columns per tile column.
  std::vector<int> sample_y_;  // Three rows per tile row.
  std::vector<float> samples_;
  std::vector<float> background_;
  std::vector<int> tile_thresholds_;
  std::vector<int> parent_;
  std::vector<Blob> blobs_;
  std::vector<BlobTiles> blob_tiles_;
  // Splitting merged blobs: every run of the image (kept only when splitting is on), the runs
  // of the blobs to split, and their pixels.
  std::vector<StoredRun> all_runs_;
  std::vector<StoredRun> split_runs_;
  std::vector<uint8_t> split_candidate_;
  std::vector<BlobPixel> split_pixels_;
};

}  // namespace mocap::acquisition
