// SPDX-License-Identifier: Apache-2.0
// MarkerDetector: run-based connected components and intensity-weighted sub-pixel centroids.
#include "acquisition/marker_detector.h"

#include <algorithm>
#include <cmath>
#include <string>
#include <utility>

namespace mocap::acquisition {
namespace {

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
  if (Status status = split.Check(); !status.ok()) {
    return Status::Error("detector options: 'split': " + status.message());
  }
  if (static_cast<int>(scan) < static_cast<int>(ScanPath::kAuto) ||
      static_cast<int>(scan) > static_cast<int>(ScanPath::kAvx2)) {
    return RangeError("scan", "kAuto, kScalar, kSse2 or kAvx2", static_cast<int>(scan));
  }
  return Status::Ok();
}

MarkerDetector::MarkerDetector(DetectorOptions options)
    : options_(std::move(options)),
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
  return label;
}

template <typename ReadPixel>
void MarkerDetector::Label(const ImageView& image, int threshold, int x0, int y0, int x1, int y1,
                           detector_scan::ScanRowFn scan_row, ReadPixel read_pixel) {
  // The most runs a row can hold (bright, dark, bright, ...); sized once per image width.
  const size_t max_runs = static_cast<size_t>(x1 - x0 + 1) / 2;
  if (row_runs_.size() < max_runs) row_runs_.resize(max_runs);
  for (int y = y0; y < y1; ++y) {
    const uint8_t* row = image.Row(y);
    current_runs_.clear();
    size_t previous = 0;  // First run of the previous row that may touch the current run.
    // Most pixels are background: the SIMD scan finds the few bright ones, and only those are
    // read again for their moments.
    const int num_runs = scan_row(row, x0, x1, threshold, row_runs_.data());
    for (int r = 0; r < num_runs; ++r) {
      const int x_begin = row_runs_[static_cast<size_t>(r)].x_begin;
      const int x_end = row_runs_[static_cast<size_t>(r)].x_end;
      // Moments of the run in exact integers; y is constant along it.
      int64_t sum_w = 0, sum_wx = 0, sum_wxx = 0;
      int peak = 0;
      for (int x = x_begin; x < x_end; ++x) {
        const int value = read_pixel(row, x);
        const int64_t w = value - threshold;
        sum_w += w;
        sum_wx += w * x;
        sum_wxx += w * x * x;
        peak = std::max(peak, value);
      }

      // 8-connectivity: a previous run [b, e) touches [x_begin, x_end) when
      // e >= x_begin and b <= x_end. Runs are sorted, so the scan start only moves right.
      while (previous < previous_runs_.size() && previous_runs_[previous].x_end < x_begin) {
        ++previous;
      }
      int label = -1;
      for (size_t q = previous; q < previous_runs_.size() && previous_runs_[q].x_begin <= x_end;
           ++q) {
        const int other = Find(previous_runs_[q].label);
        label = label < 0 ? other : Union(label, other);
      }
      if (label < 0) label = NewBlob(x_begin, y);

      Blob& blob = blobs_[static_cast<size_t>(label)];
      const double w = static_cast<double>(sum_w);
      const double wx = static_cast<double>(sum_wx);
      blob.sum_w += w;
      blob.sum_wx += wx;
      blob.sum_wy += w * y;
      blob.sum_wxx += static_cast<double>(sum_wxx);
      blob.sum_wxy += wx * y;
      blob.sum_wyy += w * y * y;
      blob.area += x_end - x_begin;
      blob.peak = std::max(blob.peak, peak);
      blob.x_min = std::min(blob.x_min, x_begin);
      blob.x_max = std::max(blob.x_max, x_end - 1);
      blob.y_max = y;
      current_runs_.push_back(Run{x_begin, x_end, label});
      if (options_.split_merged) all_runs_.push_back(StoredRun{y, x_begin, x_end, label});
    }
    std::swap(previous_runs_, current_runs_);
  }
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
  if (mono16) {
    Label(image, threshold, x0, y0, x1, y1, scan_mono16_, [](const uint8_t* row, int x) {
      return static_cast<int>(row[2 * x]) | (static_cast<int>(row[2 * x + 1]) << 8);
    });
  } else {
    Label(image, threshold, x0, y0, x1, y1, scan_mono8_,
          [](const uint8_t* row, int x) { return static_cast<int>(row[x]); });
  }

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
      const bool split = SplitBlob(image, threshold, split_cursor, split_end, parts);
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
  return true;
}

}  // namespace mocap::acquisition
