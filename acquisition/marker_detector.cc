// SPDX-License-Identifier: Apache-2.0
// MarkerDetector: run-based connected components and intensity-weighted sub-pixel centroids.
#include "acquisition/marker_detector.h"

#include <algorithm>
#include <cmath>
#include <string>
#include <utility>

namespace mocap::acquisition {
namespace {

// Runs the scan buffers hold beyond one row: a frame of a few hundred markers has some
// thousand runs, so one scan call usually covers the whole image.
constexpr size_t kRunsPerBatch = 8192;

// Second moment of a unit pixel about its centre: a blob of pixels is treated as the union of
// uniformly lit squares, so a single pixel has isotropic spread and roundness 1.
constexpr double kPixelSecondMoment = 1.0 / 12.0;

// Centre and roundness of a blob from its accumulated moments (see the class comment).
void ShapeOfBlob(double sum_w, double sum_wx, double sum_wy, double sum_wxx, double sum_wxy,
                 double sum_wyy, double* x, double* y, double* roundness) {
  *x = sum_wx / sum_w;
  *y = sum_wy / sum_w;
  const double cxx = sum_wxx / sum_w - *x * *x + kPixelSecondMoment;
  const double cyy = sum_wyy / sum_w - *y * *y + kPixelSecondMoment;
  const double cxy = sum_wxy / sum_w - *x * *y;
  const double mean = 0.5 * (cxx + cyy);
  const double spread = std::sqrt(0.25 * (cxx - cyy) * (cxx - cyy) + cxy * cxy);
  const double lambda_max = mean + spread;
  const double lambda_min = std::max(0.0, mean - spread);
  *roundness = lambda_max > 0 ? std::sqrt(lambda_min / lambda_max) : 1.0;
}

// Sums of x and x^2 over the pixels [begin, end) of a row, exact in 64 bits and then in double
// for any image narrower than 2^17 pixels.
double PositionSum(int64_t begin, int64_t end) {
  return static_cast<double>((begin + end - 1) * (end - begin) / 2);
}
double SquareSum(int64_t begin, int64_t end) {
  const auto upto = [](int64_t k) { return k * (k + 1) * (2 * k + 1) / 6; };  // 0^2 + .. + k^2
  return static_cast<double>(upto(end - 1) - upto(begin - 1));
}

Status RangeError(const char* field, const std::string& range, double value) {
  return Status::Error(std::string("detector options: '") + field + "' must be " + range +
                       ", got " + std::to_string(value));
}

}  // namespace

Status DetectorOptions::Check() const {
  if (threshold < 0 || threshold > 254) return RangeError("threshold", "in 0..254", threshold);
  if (mono16_bits < 8 || mono16_bits > 16) {
    return RangeError("mono16_bits", "in 8..16", mono16_bits);
  }
  if (threshold16 < 0 || threshold16 > 65534) {
    return RangeError("threshold16", "in 0..65534", threshold16);
  }
  if (!std::isfinite(min_area_px) || min_area_px < 0) {
    return RangeError("min_area_px", "zero or positive", min_area_px);
  }
  if (!std::isfinite(max_area_px) || max_area_px < min_area_px) {
    return RangeError("max_area_px", "at least min_area_px", max_area_px);
  }
  if (!(min_roundness >= 0 && min_roundness <= 1)) {
    return RangeError("min_roundness", "in 0..1", min_roundness);
  }
  if (!(merged_roundness >= 0 && merged_roundness <= 1)) {
    return RangeError("merged_roundness", "in 0..1", merged_roundness);
  }
  if (min_peak < 0 || min_peak > 255) return RangeError("min_peak", "in 0..255", min_peak);
  if (roi_x < 0) return RangeError("roi_x", "zero or positive", roi_x);
  if (roi_y < 0) return RangeError("roi_y", "zero or positive", roi_y);
  if (roi_width < 0) return RangeError("roi_width", "zero or positive", roi_width);
  if (roi_height < 0) return RangeError("roi_height", "zero or positive", roi_height);
  if (!std::isfinite(max_split_area_px) || max_split_area_px < 0) {
    return RangeError("max_split_area_px", "zero or positive", max_split_area_px);
  }
  if (static_cast<int>(refine) > static_cast<int>(CentroidRefinement::kAll)) {
    return RangeError("refine", "kNone, kFlagged or kAll", static_cast<int>(refine));
  }
  if (Status status = fit.Check(); !status.ok()) {
    return Status::Error("detector options: 'fit': " + status.message());
  }
  if (!(min_fit_radius_px >= 0)) {
    return RangeError("min_fit_radius_px", "zero or positive", min_fit_radius_px);
  }
  if (!(min_pair_fit_radius_px >= 0)) {
    return RangeError("min_pair_fit_radius_px", "zero or positive", min_pair_fit_radius_px);
  }
  if (!(fit_max_area_ratio > 0)) {
    return RangeError("fit_max_area_ratio", "positive", fit_max_area_ratio);
  }
  if (Status status = split.Check(); !status.ok()) {
    return Status::Error("detector options: 'split': " + status.message());
  }
  if (background_margin < 1 || background_margin > 254) {
    return RangeError("background_margin", "in 1..254", background_margin);
  }
  if (tile_width_px < 16 || tile_width_px > 65536) {
    return RangeError("tile_width_px", "in 16..65536", tile_width_px);
  }
  if (tile_height_px < 4 || tile_height_px > 65536) {
    return RangeError("tile_height_px", "in 4..65536", tile_height_px);
  }
  if (!(background_smoothing > 0 && background_smoothing <= 1)) {
    return RangeError("background_smoothing", "in (0, 1]", background_smoothing);
  }
  if (static_cast<int>(scan) < static_cast<int>(ScanPath::kAuto) ||
      static_cast<int>(scan) > static_cast<int>(ScanPath::kAvx2)) {
    return RangeError("scan", "kAuto, kScalar, kSse2 or kAvx2", static_cast<int>(scan));
  }
  return Status::Ok();
}

MarkerDetector::MarkerDetector(DetectorOptions options)
    : options_(std::move(options)),
      fitter_(options_.fit),
      scan_path_(detector_scan::ResolvePath(options_.scan)),
      scan_mono8_(detector_scan::Mono8Scanner(scan_path_)),
      scan_mono16_(detector_scan::Mono16Scanner(scan_path_)) {}

int MarkerDetector::Find(int label) {
  // Path halving keeps the trees flat without recursion.
  while (parent_[static_cast<size_t>(label)] != label) {
    int& up = parent_[static_cast<size_t>(label)];
    up = parent_[static_cast<size_t>(up)];
    label = up;
  }
  return label;
}

int MarkerDetector::Union(int a, int b) {
  if (a == b) return a;
  // The older label (smaller, earlier in raster order) survives so blobs come out in the
  // order of their first pixel.
  const int root = std::min(a, b);
  const int child = std::max(a, b);
  parent_[static_cast<size_t>(child)] = root;
  Blob& into = blobs_[static_cast<size_t>(root)];
  const Blob& from = blobs_[static_cast<size_t>(child)];
  into.sum_w += from.sum_w;
  into.sum_wx += from.sum_wx;
  into.sum_wy += from.sum_wy;
  into.sum_wxx += from.sum_wxx;
  into.sum_wxy += from.sum_wxy;
  into.sum_wyy += from.sum_wyy;
  if (options_.adaptive_threshold) {
    // The child's weights are against its own reference: move them to the root's.
    BlobTiles& tiles_into = blob_tiles_[static_cast<size_t>(root)];
    const BlobTiles& tiles_from = blob_tiles_[static_cast<size_t>(child)];
    const double delta = tiles_from.reference - tiles_into.reference;
    into.sum_w += delta * static_cast<double>(from.area);
    into.sum_wx += delta * tiles_from.sum_x;
    into.sum_wy += delta * tiles_from.sum_y;
    into.sum_wxx += delta * tiles_from.sum_xx;
    into.sum_wxy += delta * tiles_from.sum_xy;
    into.sum_wyy += delta * tiles_from.sum_yy;
    tiles_into.lowest = std::min(tiles_into.lowest, tiles_from.lowest);
    tiles_into.sum_x += tiles_from.sum_x;
    tiles_into.sum_y += tiles_from.sum_y;
    tiles_into.sum_xx += tiles_from.sum_xx;
    tiles_into.sum_xy += tiles_from.sum_xy;
    tiles_into.sum_yy += tiles_from.sum_yy;
  }
  into.area += from.area;
  into.peak = std::max(into.peak, from.peak);
  into.x_min = std::min(into.x_min, from.x_min);
  into.x_max = std::max(into.x_max, from.x_max);
  into.y_min = std::min(into.y_min, from.y_min);
  into.y_max = std::max(into.y_max, from.y_max);
  return root;
}

int MarkerDetector::NewBlob(int x_begin, int y) {
  const int label = static_cast<int>(blobs_.size());
  parent_.push_back(label);
  blobs_.push_back(Blob{0, 0, 0, 0, 0, 0, 0, 0, x_begin, x_begin, y, y});
  if (options_.adaptive_threshold) blob_tiles_.push_back(BlobTiles{0, 0, 0, 0, 0, 0, 0});
  return label;
}

void MarkerDetector::SettleBlobThresholds() {
  for (size_t label = 0; label < blobs_.size(); ++label) {
    if (parent_[label] != static_cast<int>(label)) continue;
    Blob& blob = blobs_[label];
    const BlobTiles& tiles = blob_tiles_[label];
    const double delta = tiles.reference - tiles.lowest;
    blob.sum_w += delta * static_cast<double>(blob.area);
    blob.sum_wx += delta * tiles.sum_x;
    blob.sum_wy += delta * tiles.sum_y;
    blob.sum_wxx += delta * tiles.sum_xx;
    blob.sum_wxy += delta * tiles.sum_xy;
    blob.sum_wyy += delta * tiles.sum_yy;
  }
}

void MarkerDetector::Label(const ImageView& image, int threshold, int x0, int y0, int x1, int y1,
                           detector_scan::ScanRowsFn scan_rows) {
  // The most runs a row can hold (bright, dark, bright, ...). The scan fills the run buffers
  // with as many rows as fit (usually the whole image), so they hold a few rows' worth beyond
  // one row; sized once per image size.
  const int max_runs = (x1 - x0 + 1) / 2;
  const size_t capacity = static_cast<size_t>(max_runs) + kRunsPerBatch;
  if (row_runs_.size() < capacity) {
    row_runs_.resize(capacity);
    row_moments_.resize(capacity);
  }
  if (previous_runs_.size() < static_cast<size_t>(max_runs)) {
    previous_runs_.resize(static_cast<size_t>(max_runs));
    current_runs_.resize(static_cast<size_t>(max_runs));
  }
  if (row_counts_.size() < static_cast<size_t>(y1 - y0))
    row_counts_.resize(static_cast<size_t>(y1 - y0));
  detector_scan::ScanRegion region;
  region.data = image.data;
  region.stride_bytes = image.stride_bytes;
  region.x0 = x0;
  region.x1 = x1;
  region.y0 = y0;
  region.y1 = y1;
  if (options_.adaptive_threshold) {
    region.levels = tile_thresholds_.data();
    region.tiles_x = tiles_x_;
    region.tile_width = options_.tile_width_px;
    region.tile_height = options_.tile_height_px;
  } else {
    region.levels = &threshold;
    region.tiles_x = 1;
    region.tile_width = x1 - x0;
    region.tile_height = y1 - y0;
  }
  // Plain pointers swapped per row: the vectors themselves never change size here.
  Run* previous = previous_runs_.data();
  Run* current = current_runs_.data();
  int num_previous = 0;
  int y = y0;
  while (y < y1) {
    // Most pixels are background: the SIMD scan skips dark blocks at memory speed and gives
    // the runs of the few bright pixels with their moments.
    const int rows = scan_rows(region, y, static_cast<int>(capacity), row_runs_.data(),
                               row_moments_.data(), row_counts_.data());
    const detector_scan::PixelRun* row_runs = row_runs_.data();
    const detector_scan::RunMoments* row_moments = row_moments_.data();
    for (int k = 0; k < rows; ++k, ++y) {
      const int num_runs = row_counts_[static_cast<size_t>(k)];
      // Adaptive threshold: the tiles of this row, walked left to right with the runs.
      const int* row_levels = nullptr;
      int tile = 0;
      int64_t tile_end = 0;
      if (options_.adaptive_threshold) {
        row_levels = tile_thresholds_.data() +
                     static_cast<size_t>((y - y0) / options_.tile_height_px) * tiles_x_;
        tile_end = x0 + static_cast<int64_t>(options_.tile_width_px);
      }
      int first_previous = 0;  // First run of the previous row that may touch the current run.
      for (int r = 0; r < num_runs; ++r) {
        const int x_begin = row_runs[r].x_begin;
        const int x_end = row_runs[r].x_end;
        // 8-connectivity: a previous run [b, e) touches [x_begin, x_end) when
        // e >= x_begin and b <= x_end. Runs are sorted, so the scan start only moves right.
        while (first_previous < num_previous && previous[first_previous].x_end < x_begin) {
          ++first_previous;
        }
        int label = -1;
        for (int q = first_previous; q < num_previous && previous[q].x_begin <= x_end; ++q) {
          const int other = Find(previous[q].label);
          label = label < 0 ? other : Union(label, other);
        }
        const bool new_blob = label < 0;
        if (new_blob) label = NewBlob(x_begin, y);

        // Moments of the run in exact integers (y is constant along it), added to the blob's.
        const detector_scan::RunMoments& moments = row_moments[r];
        Blob& blob = blobs_[static_cast<size_t>(label)];
        const double w = static_cast<double>(moments.sum_w);
        const double wx = static_cast<double>(moments.sum_wx);
        blob.sum_w += w;
        blob.sum_wx += wx;
        blob.sum_wy += w * y;
        blob.sum_wxx += static_cast<double>(moments.sum_wxx);
        blob.sum_wxy += wx * y;
        blob.sum_wyy += w * y * y;
        if (options_.adaptive_threshold) {
          // The scan weighted each piece of the run (one per tile) against its tile's
          // threshold; w changes by the constant (t - reference) over a piece, so its moments
          // move with the closed-form sums of n, x and x^2 over the piece.
          while (x_begin >= tile_end) {
            ++tile;
            tile_end += options_.tile_width_px;
          }
          BlobTiles& tiles = blob_tiles_[static_cast<size_t>(label)];
          if (new_blob) tiles = BlobTiles{row_levels[tile], row_levels[tile], 0, 0, 0, 0, 0};
          for (int begin = x_begin;;) {
            const int end = static_cast<int>(std::min<int64_t>(x_end, tile_end));
            const int tile_threshold = row_levels[tile];
            tiles.lowest = std::min(tiles.lowest, tile_threshold);
            if (const int delta = tile_threshold - tiles.reference; delta != 0) {
              const double n = end - begin;
              const double sum_x = PositionSum(begin, end);
              const double sum_xx = SquareSum(begin, end);
              blob.sum_w += delta * n;
              blob.sum_wx += delta * sum_x;
              blob.sum_wy += delta * n * y;
              blob.sum_wxx += delta * sum_xx;
              blob.sum_wxy += delta * sum_x * y;
              blob.sum_wyy += delta * n * y * y;
            }
            if (end == x_end) break;
            begin = end;
            ++tile;
            tile_end += options_.tile_width_px;
          }
          const double n = x_end - x_begin;
          const double sum_x = PositionSum(x_begin, x_end);
          tiles.sum_x += sum_x;
          tiles.sum_y += n * y;
          tiles.sum_xx += SquareSum(x_begin, x_end);
          tiles.sum_xy += sum_x * y;
          tiles.sum_yy += n * y * y;
        }
        blob.area += x_end - x_begin;
        blob.peak = std::max(blob.peak, moments.peak);
        blob.x_min = std::min(blob.x_min, x_begin);
        blob.x_max = std::max(blob.x_max, x_end - 1);
        blob.y_max = y;
        current[r] = Run{x_begin, x_end, label};
        if (options_.split_merged) all_runs_.push_back(StoredRun{y, x_begin, x_end, label});
      }
      row_runs += num_runs;
      row_moments += num_runs;
      std::swap(previous, current);
      num_previous = num_runs;
    }
  }
}

void MarkerDetector::UpdateTileThresholds(const ImageView& image, int x0, int y0, int x1, int y1,
                                          int base_threshold, int margin, int max_level) {
  const int tile_width = options_.tile_width_px;
  const int tile_height = options_.tile_height_px;
  if (!background_valid_ || x0 != tiles_x0_ || y0 != tiles_y0_ || x1 != tiles_x1_ ||
      y1 != tiles_y1_ || image.format != tiles_format_) {
    // A new tile grid (first image, or the region or format changed): the history of the old
    // one does not apply. Sized here only, so steady state allocates nothing.
    tiles_x_ = (x1 - x0 + tile_width - 1) / tile_width;
    tiles_y_ = (y1 - y0 + tile_height - 1) / tile_height;
    tiles_x0_ = x0;
    tiles_y0_ = y0;
    tiles_x1_ = x1;
    tiles_y1_ = y1;
    tiles_format_ = image.format;
    // Samples at 1/6, 3/6 and 5/6 of each tile's extent: the centres of a 3 x 3 grid of cells.
    const auto place = [](int begin, int end, int size, int count, std::vector<int>* at) {
      at->resize(3 * static_cast<size_t>(count));
      for (int t = 0; t < count; ++t) {
        const int lo = begin + t * size;
        const int extent = std::min(size, end - lo);
        for (int k = 0; k < 3; ++k)
          (*at)[3 * static_cast<size_t>(t) + k] = lo + (2 * k + 1) * extent / 6;
      }
    };
    place(x0, x1, tile_width, tiles_x_, &sample_x_);
    place(y0, y1, tile_height, tiles_y_, &sample_y_);
    const size_t num_tiles = static_cast<size_t>(tiles_x_) * tiles_y_;
    samples_.resize(9 * num_tiles);
    background_.resize(num_tiles);
    tile_thresholds_.resize(num_tiles);
    background_valid_ = false;
  }
  const size_t num_tiles = background_.size();
  const bool mono16 = image.format == PixelFormat::kMono16;
  // Gather: sample k = 3 j + i of tile t (row j, column i of its grid) at samples_[k n + t],
  // so the median below runs over whole arrays.
  for (int ty = 0; ty < tiles_y_; ++ty) {
    for (int j = 0; j < 3; ++j) {
      const uint8_t* row = image.Row(sample_y_[3 * static_cast<size_t>(ty) + j]);
      for (int tx = 0; tx < tiles_x_; ++tx) {
        const size_t tile = static_cast<size_t>(ty) * tiles_x_ + tx;
        for (int i = 0; i < 3; ++i) {
          const int x = sample_x_[3 * static_cast<size_t>(tx) + i];
          const int value =
              mono16 ? (static_cast<int>(row[2 * x]) | (static_cast<int>(row[2 * x + 1]) << 8))
                     : static_cast<int>(row[x]);
          samples_[static_cast<size_t>(3 * j + i) * num_tiles + tile] = static_cast<float>(value);
        }
      }
    }
  }
  // Median of nine without a sort, the row-sort method of hardware 3 x 3 median filters: sort
  // each grid row of three; the median is the median of (largest row minimum, median of the
  // row medians, smallest row maximum) (verified against a full sort on 2 million
  // random sets when written). Branch-free min / max over arrays, which the compiler vectorises.
  const float* __restrict s[9];
  for (int k = 0; k < 9; ++k) s[k] = samples_.data() + static_cast<size_t>(k) * num_tiles;
  float* __restrict background = background_.data();
  const float alpha = static_cast<float>(options_.background_smoothing);
  const float keep = background_valid_ ? 1.0f - alpha : 0.0f;  // Weight of the history.
  const float take = background_valid_ ? alpha : 1.0f;         // Weight of this frame.
  for (size_t t = 0; t < num_tiles; ++t) {
    const auto median3 = [](float a, float b, float c) {
      return std::max(std::min(a, b), std::min(std::max(a, b), c));
    };
    const float lo = std::max(std::max(std::min(std::min(s[0][t], s[1][t]), s[2][t]),
                                       std::min(std::min(s[3][t], s[4][t]), s[5][t])),
                              std::min(std::min(s[6][t], s[7][t]), s[8][t]));
    const float hi = std::min(std::min(std::max(std::max(s[0][t], s[1][t]), s[2][t]),
                                       std::max(std::max(s[3][t], s[4][t]), s[5][t])),
                              std::max(std::max(s[6][t], s[7][t]), s[8][t]));
    const float mid =
        median3(median3(s[0][t], s[1][t], s[2][t]), median3(s[3][t], s[4][t], s[5][t]),
                median3(s[6][t], s[7][t], s[8][t]));
    background[t] = keep * background[t] + take * median3(lo, mid, hi);
  }
  for (size_t t = 0; t < num_tiles; ++t) {
    const int level = static_cast<int>(std::lround(background_[t])) + margin;
    tile_thresholds_[t] = std::min(max_level, std::max(base_threshold, level));
  }
  background_valid_ = true;
}

void MarkerDetector::CollectSplitRuns(int x0, int y0, int x1, int y1) {
  split_runs_.clear();
  split_candidate_.assign(blobs_.size(), 0);
  bool any = false;
  for (size_t label = 0; label < blobs_.size(); ++label) {
    if (parent_[label] != static_cast<int>(label)) continue;
    const Blob& blob = blobs_[label];
    const double area = static_cast<double>(blob.area);
    if (area < 2 || area > options_.max_split_area_px || blob.sum_w <= 0) continue;
    // A blob cut by the border is flagged kTouchesEdge whatever its shape: not split.
    if (blob.x_min == x0 || blob.x_max == x1 - 1 || blob.y_min == y0 || blob.y_max == y1 - 1) {
      continue;
    }
    double x = 0, y = 0, roundness = 1;
    ShapeOfBlob(blob.sum_w, blob.sum_wx, blob.sum_wy, blob.sum_wxx, blob.sum_wxy, blob.sum_wyy, &x,
                &y, &roundness);
    if (roundness < options_.merged_roundness) {
      split_candidate_[label] = 1;
      any = true;
    }
  }
  if (!any) return;
  for (const StoredRun& run : all_runs_) {
    const int root = Find(run.label);
    if (split_candidate_[static_cast<size_t>(root)] != 0) {
      split_runs_.push_back(StoredRun{run.y, run.x_begin, run.x_end, root});
    }
  }
  // Runs were stored in raster order; grouping by blob keeps that order within each blob.
  std::sort(split_runs_.begin(), split_runs_.end(), [](const StoredRun& a, const StoredRun& b) {
    if (a.label != b.label) return a.label < b.label;
    if (a.y != b.y) return a.y < b.y;
    return a.x_begin < b.x_begin;
  });
}

bool MarkerDetector::SplitBlob(const ImageView& image, int threshold, size_t begin, size_t end,
                               BlobPart parts[2]) {
  split_pixels_.clear();
  const bool mono16 = image.format == PixelFormat::kMono16;
  for (size_t r = begin; r < end; ++r) {
    const StoredRun& run = split_runs_[r];
    const uint8_t* row = image.Row(run.y);
    for (int x = run.x_begin; x < run.x_end; ++x) {
      const int value =
          mono16 ? (static_cast<int>(row[2 * x]) | (static_cast<int>(row[2 * x + 1]) << 8))
                 : static_cast<int>(row[x]);
      split_pixels_.push_back(BlobPixel{x, run.y, static_cast<double>(value - threshold), value});
    }
  }
  return SplitBlobInTwo(split_pixels_, options_.split, parts);
}

bool MarkerDetector::RejectImage(Status status) {
  last_status_ = std::move(status);
  ++bad_images_;
  return false;
}

void MarkerDetector::RefineCentroids(const ImageView& image, std::vector<Centroid>* centroids) {
  const int bits = std::clamp(options_.mono16_bits, 8, 16);
  const bool all = options_.refine == CentroidRefinement::kAll;
  for (size_t i = 0; i < centroids->size(); ++i) {
    Centroid& centroid = (*centroids)[i];
    // The radius of a disc with the blob's area above threshold: the fit's starting radius.
    const double radius_px = std::sqrt(static_cast<double>(centroid.area_px) / M_PI);
    switch (centroid.quality) {
      case CentroidQuality::kMerged: {
        if (!options_.split_merged) break;
        const BlobFitResult fit =
            fitter_.FitOne(image, bits, centroid.x_px, centroid.y_px, radius_px);
        // Two merged markers hold more light than one disc: their area gives them away.
        const double disc_area_px = M_PI * (fit.radius_px + 1.0) * (fit.radius_px + 1.0);
        if (fit.ok && centroid.area_px <= options_.fit_max_area_ratio * disc_area_px) {
          centroid.x_px = fit.x_px;
          centroid.y_px = fit.y_px;
          centroid.quality = CentroidQuality::kFitted;
        }
        break;
      }
      case CentroidQuality::kSplit: {
        // The two parts of one split blob come one after the other.
        if (i + 1 >= centroids->size() || (*centroids)[i + 1].quality != CentroidQuality::kSplit) {
          break;
        }
        Centroid& other = (*centroids)[i + 1];
        const double other_radius_px = std::sqrt(static_cast<double>(other.area_px) / M_PI);
        if (std::min(radius_px, other_radius_px) >= options_.min_pair_fit_radius_px) {
          const BlobFitStart start[2] = {{centroid.x_px, centroid.y_px, radius_px},
                                         {other.x_px, other.y_px, other_radius_px}};
          BlobFitResult fits[2];
          if (fitter_.FitTwo(image, bits, start, fits)) {
            centroid.x_px = fits[0].x_px;
            centroid.y_px = fits[0].y_px;
            other.x_px = fits[1].x_px;
            other.y_px = fits[1].y_px;
          }
        }
        ++i;
        break;
      }
      case CentroidQuality::kGood: {
        // Saturated discs keep their centroid: the model has no clipping, and the centroid of
        // a symmetric clipped disc is unbiased.
        if (!all || radius_px < options_.min_fit_radius_px) break;
        const BlobFitResult fit =
            fitter_.FitOne(image, bits, centroid.x_px, centroid.y_px, radius_px);
        if (fit.ok) {
          centroid.x_px = fit.x_px;
          centroid.y_px = fit.y_px;
        }
        break;
      }
      default:
        break;
    }
  }
}

bool MarkerDetector::Detect(const ImageView& image, std::vector<Centroid>* centroids) {
  centroids->clear();
  // Only a change of outcome touches the status, so good frames never allocate.
  if (!last_status_.ok()) last_status_ = Status::Ok();
  // Built only for a rejected image.
  const auto size = [&image] {
    return std::to_string(image.width) + "x" + std::to_string(image.height);
  };
  if (image.width < 0 || image.height < 0) {
    return RejectImage(Status::Error("marker detector: image size " + size() + " is negative"));
  }
  if (image.width == 0 || image.height == 0) return true;  // Nothing to look at.
  if (image.data == nullptr) {
    return RejectImage(Status::Error("marker detector: " + size() + " image has no pixel data"));
  }
  if (image.format != PixelFormat::kMono8 && image.format != PixelFormat::kMono16) {
    return RejectImage(Status::Error("marker detector: unknown pixel format " +
                                     std::to_string(static_cast<int>(image.format))));
  }
  const bool mono16 = image.format == PixelFormat::kMono16;
  const int bytes_per_pixel = mono16 ? 2 : 1;
  if (image.stride_bytes < image.width * bytes_per_pixel) {
    return RejectImage(Status::Error("marker detector: stride " +
                                     std::to_string(image.stride_bytes) +
                                     " bytes is shorter than a row of the " + size() + " image (" +
                                     std::to_string(image.width * bytes_per_pixel) + " bytes)"));
  }

  // Region of interest clipped to the image.
  const int x0 = std::clamp(options_.roi_x, 0, image.width);
  const int y0 = std::clamp(options_.roi_y, 0, image.height);
  const int x1 =
      options_.roi_width > 0 ? std::min(image.width, x0 + options_.roi_width) : image.width;
  const int y1 =
      options_.roi_height > 0 ? std::min(image.height, y0 + options_.roi_height) : image.height;
  if (x0 >= x1 || y0 >= y1) return true;  // The region of interest lies outside the image.

  const int bits = mono16 ? std::clamp(options_.mono16_bits, 8, 16) : 8;
  const int scale = 1 << (bits - 8);
  const int full_scale = (1 << bits) - 1;
  const int threshold =
      mono16 && options_.threshold16 > 0 ? options_.threshold16 : options_.threshold * scale;
  const int min_peak = options_.min_peak * scale;

  previous_runs_.clear();
  all_runs_.clear();
  parent_.clear();
  blobs_.clear();
  blob_tiles_.clear();
  if (options_.adaptive_threshold) {
    UpdateTileThresholds(image, x0, y0, x1, y1, threshold, options_.background_margin * scale,
                         full_scale);
  }
  if (mono16) {
    Label(image, threshold, x0, y0, x1, y1, scan_mono16_);
  } else {
    Label(image, threshold, x0, y0, x1, y1, scan_mono8_);
  }

  if (options_.adaptive_threshold) SettleBlobThresholds();
  if (options_.split_merged) CollectSplitRuns(x0, y0, x1, y1);
  size_t split_cursor = 0;  // First run in split_runs_ of the next blob to split.

  for (size_t label = 0; label < blobs_.size(); ++label) {
    if (parent_[label] != static_cast<int>(label)) continue;  // Merged into an older blob.
    const Blob& blob = blobs_[label];
    const double area = static_cast<double>(blob.area);
    if (area < options_.min_area_px || area > options_.max_area_px) continue;
    if (blob.peak < min_peak || blob.sum_w <= 0) continue;

    double x = 0, y = 0, roundness = 1;
    ShapeOfBlob(blob.sum_w, blob.sum_wx, blob.sum_wy, blob.sum_wxx, blob.sum_wxy, blob.sum_wyy, &x,
                &y, &roundness);
    if (roundness < options_.min_roundness) continue;

    if (options_.split_merged && split_candidate_[label] != 0) {
      while (split_cursor < split_runs_.size() &&
             split_runs_[split_cursor].label < static_cast<int>(label)) {
        ++split_cursor;
      }
      size_t split_end = split_cursor;
      while (split_end < split_runs_.size() &&
             split_runs_[split_end].label == static_cast<int>(label)) {
        ++split_end;
      }
      BlobPart parts[2];
      // The split weighs pixels as the blob's moments do: against the one threshold of the
      // blob (the lowest of its tiles with the adaptive threshold).
      const int blob_threshold =
          options_.adaptive_threshold ? blob_tiles_[label].lowest : threshold;
      const bool split = SplitBlob(image, blob_threshold, split_cursor, split_end, parts);
      split_cursor = split_end;
      if (split) {
        for (const BlobPart& part : parts) {
          Centroid centroid;
          centroid.x_px = part.x_px;
          centroid.y_px = part.y_px;
          centroid.area_px = static_cast<float>(part.area_px);
          centroid.peak = static_cast<float>(part.peak);
          centroid.roundness = static_cast<float>(part.roundness);
          centroid.quality = CentroidQuality::kSplit;
          centroids->push_back(centroid);
        }
        continue;
      }
    }

    Centroid centroid;
    centroid.x_px = x;
    centroid.y_px = y;
    centroid.area_px = static_cast<float>(area);
    centroid.peak = static_cast<float>(blob.peak);
    centroid.roundness = static_cast<float>(roundness);
    // The most consequential flag wins: a cut-off blob is biased, a merged one is ambiguous,
    // a saturated disc is still centred correctly.
    if (blob.x_min == x0 || blob.x_max == x1 - 1 || blob.y_min == y0 || blob.y_max == y1 - 1) {
      centroid.quality = CentroidQuality::kTouchesEdge;
    } else if (roundness < options_.merged_roundness) {
      centroid.quality = CentroidQuality::kMerged;
    } else if (blob.peak >= full_scale) {
      centroid.quality = CentroidQuality::kSaturated;
    } else {
      centroid.quality = CentroidQuality::kGood;
    }
    centroids->push_back(centroid);
  }
  if (options_.refine != CentroidRefinement::kNone) RefineCentroids(image, centroids);
  return true;
}

}  // namespace mocap::acquisition
