// SPDX-License-Identifier: Apache-2.0
// MarkerDetector: reduces one grey camera image to sub-pixel marker centroids (threshold,
// run-based connected components, intensity-weighted centre, area / roundness / peak filters).
#pragma once

#include <cstdint>
#include <vector>

#include "acquisition/blob_split.h"
#include "acquisition/detector_scan.h"
#include "core/status.h"
#include "core/types.h"

namespace mocap::acquisition {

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
  // Minimum peak grey level (Mono8 scale) of an accepted blob; 0 accepts any.
  int min_peak = 0;
  // Region of interest in pixels; width or height 0 means "to the image border". Blobs that
  // touch the ROI border are flagged kTouchesEdge. Centroids are in full-image pixels.
  int roi_x = 0;
  int roi_y = 0;
  int roi_width = 0;
  int roi_height = 0;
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
// 16 or 32 pixels at a time with SSE2 / AVX2 compares, skipping dark blocks) are
// joined with the 8-connected runs of the previous row through union-find over blob labels
// (the run-length flavour of the classic two-pass labelling of Rosenfeld & Pfaltz, 1966), and
// each blob accumulates the moments of w = I - threshold. The centre is (sum w x, sum w y) /
// sum w with the origin at the centre of the top-left pixel; roundness is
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

  template <typename ReadPixel>
  void Label(const ImageView& image, int threshold, int x0, int y0, int x1, int y1,
             detector_scan::ScanRowFn scan_row, ReadPixel read_pixel);
  int Find(int label);
  int Union(int a, int b);
  int NewBlob(int x_begin, int y);

  bool RejectImage(Status status);
  // Marks the blobs to try splitting and gathers their runs, sorted by blob, into split_runs_.
  void CollectSplitRuns(int x0, int y0, int x1, int y1);
  // Reads the pixels of the split_runs_ [begin, end) again from the image and splits them.
  bool SplitBlob(const ImageView& image, int threshold, size_t begin, size_t end,
                 BlobPart parts[2]);

  DetectorOptions options_;
  ScanPath scan_path_;
  detector_scan::ScanRowFn scan_mono8_;
  detector_scan::ScanRowFn scan_mono16_;
  Status last_status_;
  int64_t bad_images_ = 0;
  std::vector<detector_scan::PixelRun> row_runs_;  // Bright runs of the row being labelled.
  std::vector<Run> previous_runs_;
  std::vector<Run> current_runs_;
  std::vector<int> parent_;
  std::vector<Blob> blobs_;
  // Splitting merged blobs: every run of the image (kept only when splitting is on), the runs
  // of the blobs to split, and their pixels.
  std::vector<StoredRun> all_runs_;
  std::vector<StoredRun> split_runs_;
  std::vector<uint8_t> split_candidate_;
  std::vector<BlobPixel> split_pixels_;
};

}  // namespace mocap::acquisition
