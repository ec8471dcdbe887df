// SPDX-License-Identifier: Apache-2.0
// Static-reflection masks: learning from empty-volume frames, filtering centroids, PGM files.
#include "acquisition/static_mask.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <limits>
#include <string_view>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "core/atomic_file.h"

namespace mocap::acquisition {

namespace {

constexpr uint8_t kMaskedLevel = 255;

}  // namespace

StaticMask::StaticMask(int width, int height)
    : width_(std::max(0, width)),
      height_(std::max(0, height)),
      pixels_(static_cast<size_t>(width_) * static_cast<size_t>(height_), 0) {}

void StaticMask::Set(int x, int y, bool masked) {
  if (x < 0 || y < 0 || x >= width_ || y >= height_) return;
  pixels_[static_cast<size_t>(y) * static_cast<size_t>(width_) + static_cast<size_t>(x)] =
      masked ? kMaskedLevel : 0;
}

int64_t StaticMask::MaskedPixels() const {
  return static_cast<int64_t>(pixels_.size() -
                              static_cast<size_t>(std::count(pixels_.begin(), pixels_.end(), 0)));
}

double StaticMask::MaskedFraction() const {
  if (pixels_.empty()) return 0.0;
  return static_cast<double>(MaskedPixels()) / static_cast<double>(pixels_.size());
}

int StaticMask::Apply(std::vector<Centroid>* centroids) const {
  if (centroids == nullptr || empty()) return 0;
  const auto masked = [this](const Centroid& c) {
    // Pixel centres sit on integers, so the centre pixel is the nearest integer; a NaN or
    // far-away centroid is outside the mask and kept.
    if (!(std::abs(c.x_px) < 1e9 && std::abs(c.y_px) < 1e9)) return false;
    return Masked(static_cast<int>(std::lround(c.x_px)), static_cast<int>(std::lround(c.y_px)));
  };
  const auto end = std::remove_if(centroids->begin(), centroids->end(), masked);
  const int removed = static_cast<int>(centroids->end() - end);
  centroids->erase(end, centroids->end());
  return removed;
}

Status StaticMask::Save(const std::string& path) const {
  if (empty()) return Status::Error("static mask '" + path + "': cannot save an empty mask");
  // The Mat borrows our pixels; imencode only reads them.
  const cv::Mat image(height_, width_, CV_8UC1, const_cast<uint8_t*>(pixels_.data()));
  std::vector<uint8_t> bytes;
  try {
    if (!cv::imencode(".pgm", image, bytes, {cv::IMWRITE_PXM_BINARY, 1})) {
      return Status::Error("static mask '" + path + "': PGM encoding failed");
    }
  } catch (const cv::Exception& e) {
    return Status::Error("static mask '" + path + "': PGM encoding failed: " + e.what());
  }
  return WriteFileAtomically(
      path, std::string_view(reinterpret_cast<const char*>(bytes.data()), bytes.size()));
}

StatusOr<StaticMask> StaticMask::Load(const std::string& path) {
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec)) {
    return Status::Error("static mask '" + path + "': no such file");
  }
  cv::Mat image;
  try {
    image = cv::imread(path, cv::IMREAD_UNCHANGED);
  } catch (const cv::Exception& e) {
    return Status::Error("static mask '" + path + "': cannot read: " + e.what());
  }
  if (image.empty()) {
    return Status::Error("static mask '" + path +
                         "': cannot read (missing, unreadable or not an image)");
  }
  if (image.type() != CV_8UC1) {
    return Status::Error("static mask '" + path +
                         "': expected an 8-bit single-channel image (0 = clear, 255 = masked)");
  }
  StaticMask mask(image.cols, image.rows);
  for (int y = 0; y < image.rows; ++y) {
    const uint8_t* row = image.ptr<uint8_t>(y);
    for (int x = 0; x < image.cols; ++x) mask.Set(x, y, row[x] != 0);
  }
  return mask;
}

Status StaticMaskOptions::Check() const {
  if (threshold < 0 || threshold > 254) {
    return Status::Error("static mask: threshold must be in 0..254, got " +
                         std::to_string(threshold));
  }
  if (mono16_bits < 8 || mono16_bits > 16) {
    return Status::Error("static mask: mono16_bits must be in 8..16, got " +
                         std::to_string(mono16_bits));
  }
  if (!(min_fraction > 0.0 && min_fraction <= 1.0)) {
    return Status::Error("static mask: min_fraction must be in (0, 1], got " +
                         std::to_string(min_fraction));
  }
  if (dilate_px < 0 || dilate_px > 64) {
    return Status::Error("static mask: dilate_px must be in 0..64, got " +
                         std::to_string(dilate_px));
  }
  return Status::Ok();
}

StaticMaskLearner::StaticMaskLearner(StaticMaskOptions options) : options_(options) {}

Status StaticMaskLearner::Add(const ImageView& image) {
  if (image.data == nullptr || image.width <= 0 || image.height <= 0) {
    return Status::Error("static mask: empty image");
  }
  const bool mono16 = image.format == PixelFormat::kMono16;
  if (!mono16 && image.format != PixelFormat::kMono8) {
    return Status::Error("static mask: unsupported pixel format");
  }
  const int bytes_per_pixel = mono16 ? 2 : 1;
  if (image.stride_bytes < image.width * bytes_per_pixel) {
    return Status::Error("static mask: stride shorter than a row");
  }
  if (frames_ == 0) {
    width_ = image.width;
    height_ = image.height;
    format_ = image.format;
    lit_counts_.assign(static_cast<size_t>(width_) * static_cast<size_t>(height_), 0);
  } else if (image.width != width_ || image.height != height_ || image.format != format_) {
    return Status::Error("static mask: frame of " + std::to_string(image.width) + "x" +
                         std::to_string(image.height) + " differs from the first (" +
                         std::to_string(width_) + "x" + std::to_string(height_) +
                         " in the same format)");
  }
  if (frames_ == std::numeric_limits<uint16_t>::max()) {
    return Status::Error("static mask: at most 65535 frames per mask");
  }
  const int bits = mono16 ? std::clamp(options_.mono16_bits, 8, 16) : 8;
  const int threshold = options_.threshold << (bits - 8);
  for (int y = 0; y < height_; ++y) {
    const uint8_t* row = image.Row(y);
    uint16_t* counts = lit_counts_.data() + static_cast<size_t>(y) * static_cast<size_t>(width_);
    if (mono16) {
      for (int x = 0; x < width_; ++x) {
        const int level = static_cast<int>(row[2 * x]) | (static_cast<int>(row[2 * x + 1]) << 8);
        counts[x] = static_cast<uint16_t>(counts[x] + (level > threshold ? 1 : 0));
      }
    } else {
      for (int x = 0; x < width_; ++x) {
        counts[x] = static_cast<uint16_t>(counts[x] + (row[x] > threshold ? 1 : 0));
      }
    }
  }
  ++frames_;
  return Status::Ok();
}

StaticMask StaticMaskLearner::Finish() const {
  if (frames_ == 0) return StaticMask();
  // At least one frame, and at least min_fraction of them.
  const int min_frames =
      std::max(1, static_cast<int>(std::ceil(options_.min_fraction * frames_ - 1e-9)));
  cv::Mat lit(height_, width_, CV_8UC1);
  for (int y = 0; y < height_; ++y) {
    uint8_t* row = lit.ptr<uint8_t>(y);
    const uint16_t* counts =
        lit_counts_.data() + static_cast<size_t>(y) * static_cast<size_t>(width_);
    for (int x = 0; x < width_; ++x) row[x] = counts[x] >= min_frames ? kMaskedLevel : 0;
  }
  if (options_.dilate_px > 0) {
    // A disc of radius dilate_px: the halo of a round reflection grows evenly in every
    // direction (a square would over-mask the diagonals by 41 %).
    const int r = options_.dilate_px;
    const cv::Mat disc =
        cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(2 * r + 1, 2 * r + 1));
    cv::dilate(lit, lit, disc, cv::Point(-1, -1), 1, cv::BORDER_CONSTANT, cv::Scalar(0));
  }
  StaticMask mask(width_, height_);
  for (int y = 0; y < height_; ++y) {
    const uint8_t* row = lit.ptr<uint8_t>(y);
    for (int x = 0; x < width_; ++x) {
      if (row[x] != 0) mask.Set(x, y, true);
    }
  }
  return mask;
}

}  // namespace mocap::acquisition
