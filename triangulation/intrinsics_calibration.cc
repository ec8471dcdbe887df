// SPDX-License-Identifier: Apache-2.0
// Chessboard intrinsics: OpenCV's corner finder and sub-pixel refinement per image, then
// cv::calibrateCamera (Zhang, "A flexible new technique for camera calibration", PAMI 2000).
#include "triangulation/intrinsics_calibration.h"

#include <algorithm>
#include <cctype>
#include <cfloat>
#include <cmath>
#include <filesystem>
#include <system_error>
#include <utility>

#include <spdlog/spdlog.h>
#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

namespace mocap::triangulation {
namespace {

namespace fs = std::filesystem;

std::shared_ptr<spdlog::logger> Log() {
  static auto logger = [] {
    auto existing = spdlog::get("triangulation.calibration");
    if (existing) return existing;
    auto l = spdlog::default_logger()->clone("triangulation.calibration");
    spdlog::register_logger(l);
    return l;
  }();
  return logger;
}

std::string SizeText(int width, int height) {
  return std::to_string(width) + "x" + std::to_string(height);
}

std::string BoardText(const ChessboardOptions& options) {
  return SizeText(options.inner_cols, options.inner_rows);
}

// The image as OpenCV matrices: `search` (8-bit, for the corner finder, which needs 8 bits)
// and `refine` (the full bit depth, for cornerSubPix). False when the view is not usable.
bool ToMats(const ImageView& image, cv::Mat* search, cv::Mat* refine) {
  if (image.empty()) return false;
  const int bytes_per_pixel = image.format == PixelFormat::kMono16 ? 2 : 1;
  if (image.stride_bytes < image.width * bytes_per_pixel ||
      image.stride_bytes % bytes_per_pixel != 0) {
    return false;
  }
  // OpenCV only reads these views; its Mat has no const-data constructor.
  auto* data = const_cast<uint8_t*>(image.data);
  const auto stride = static_cast<size_t>(image.stride_bytes);
  if (image.format == PixelFormat::kMono8) {
    *search = cv::Mat(image.height, image.width, CV_8UC1, data, stride);
    *refine = *search;
    return true;
  }
  const cv::Mat wide(image.height, image.width, CV_16UC1, data, stride);
  double low = 0.0, high = 0.0;
  cv::minMaxLoc(wide, &low, &high);
  // 10- and 12-bit data fill only part of the 16-bit range: stretch what is there.
  const double scale = high > low ? 255.0 / (high - low) : 1.0;
  wide.convertTo(*search, CV_8U, scale, -low * scale);
  wide.convertTo(*refine, CV_32F);  // cornerSubPix takes 8-bit or float images.
  return true;
}

// Gathers the corners of every image, then calibrates: images are handled one at a time, so a
// folder of large images never sits in memory at once.
class BoardCollector {
 public:
  explicit BoardCollector(const ChessboardOptions& options) : options_(options) {
    for (int row = 0; row < options.inner_rows; ++row) {
      for (int col = 0; col < options.inner_cols; ++col) {
        // The corner finder reports corners row by row, matching this order.
        board_points_mm_.emplace_back(static_cast<float>(col * options.square_mm),
                                      static_cast<float>(row * options.square_mm), 0.0f);
      }
    }
  }

  Status Add(const NamedImage& named) {
    const ImageView& image = named.image;
    if (image.empty()) return Status::Error("intrinsics: " + named.name + ": empty image");
    if (result_.images_total == 0) {
      width_ = image.width;
      height_ = image.height;
      first_name_ = named.name;
    } else if (image.width != width_ || image.height != height_) {
      return Status::Error("intrinsics: " + named.name + ": image is " +
                           SizeText(image.width, image.height) + " but " + first_name_ + " is " +
                           SizeText(width_, height_) +
                           " (all images must come from one camera at one resolution)");
    }
    ++result_.images_total;
    std::optional<std::vector<Eigen::Vector2d>> corners;
    try {
      corners = FindChessboardCorners(image, options_);
    } catch (const cv::Exception& e) {
      return Status::Error("intrinsics: " + named.name + ": OpenCV failed (" + e.err + ")");
    }
    if (!corners) {
      Log()->debug("{}: no {} board found", named.name, BoardText(options_));
      result_.skipped.push_back(named.name);
      return Status::Ok();
    }
    std::vector<cv::Point2f>& points = image_points_.emplace_back();
    for (const Eigen::Vector2d& c : *corners) {
      points.emplace_back(static_cast<float>(c.x()), static_cast<float>(c.y()));
    }
    result_.used.push_back(named.name);
    return Status::Ok();
  }

  StatusOr<IntrinsicsResult> Finish() {
    result_.images_used = static_cast<int>(image_points_.size());
    if (result_.images_total == 0) return Status::Error("intrinsics: no images");
    if (result_.images_used < options_.min_images) {
      std::string message = "intrinsics: the " + BoardText(options_) + " board was found in only " +
                            std::to_string(result_.images_used) + " of " +
                            std::to_string(result_.images_total) + " images (need " +
                            std::to_string(options_.min_images) +
                            "; check the board size, counted in inner corners)";
      if (!result_.skipped.empty()) {
        message += "; not found in ";
        const size_t shown = std::min<size_t>(result_.skipped.size(), 10);
        for (size_t i = 0; i < shown; ++i) message += (i ? ", " : "") + result_.skipped[i];
        if (shown < result_.skipped.size()) message += ", ...";
      }
      return Status::Error(std::move(message));
    }

    const std::vector<std::vector<cv::Point3f>> object_points(image_points_.size(),
                                                              board_points_mm_);
    int flags = 0;
    if (!options_.refine_tangential) flags |= cv::CALIB_ZERO_TANGENT_DIST;
    if (!options_.refine_k3) flags |= cv::CALIB_FIX_K3;
    cv::Mat camera_matrix, distortion, std_intrinsics, std_extrinsics, per_view_rms;
    std::vector<cv::Mat> rotations, translations;
    double rms = 0.0;
    try {
      rms = cv::calibrateCamera(
          object_points, image_points_, cv::Size(width_, height_), camera_matrix, distortion,
          rotations, translations, std_intrinsics, std_extrinsics, per_view_rms, flags,
          cv::TermCriteria(cv::TermCriteria::COUNT + cv::TermCriteria::EPS, 100, DBL_EPSILON));
    } catch (const cv::Exception& e) {
      return Status::Error("intrinsics: calibration failed (" + e.err + ")");
    }
    camera_matrix.convertTo(camera_matrix, CV_64F);
    distortion.convertTo(distortion, CV_64F);
    std_intrinsics.convertTo(std_intrinsics, CV_64F);
    Intrinsics& k = result_.intrinsics;
    k.width = width_;
    k.height = height_;
    k.fx = camera_matrix.at<double>(0, 0);
    k.fy = camera_matrix.at<double>(1, 1);
    k.cx = camera_matrix.at<double>(0, 2);
    k.cy = camera_matrix.at<double>(1, 2);
    const auto coefficient = [](const cv::Mat& m, int i) {
      return static_cast<int>(m.total()) > i ? m.at<double>(i) : 0.0;
    };
    k.distortion = {coefficient(distortion, 0), coefficient(distortion, 1),
                    coefficient(distortion, 2), coefficient(distortion, 3),
                    coefficient(distortion, 4)};
    // stdDeviationsIntrinsics order: fx fy cx cy k1 k2 p1 p2 k3 ...
    Intrinsics& sd = result_.std_dev;
    sd.fx = coefficient(std_intrinsics, 0);
    sd.fy = coefficient(std_intrinsics, 1);
    sd.cx = coefficient(std_intrinsics, 2);
    sd.cy = coefficient(std_intrinsics, 3);
    sd.distortion = {coefficient(std_intrinsics, 4), coefficient(std_intrinsics, 5),
                     coefficient(std_intrinsics, 6), coefficient(std_intrinsics, 7),
                     coefficient(std_intrinsics, 8)};
    result_.reprojection_rms_px = rms;
    per_view_rms.convertTo(per_view_rms, CV_64F);
    for (int i = 0; i < static_cast<int>(per_view_rms.total()); ++i) {
      result_.per_image_rms_px.push_back(per_view_rms.at<double>(i));
    }
    const bool finite = std::isfinite(rms) && std::isfinite(k.fx) && std::isfinite(k.fy) &&
                        std::isfinite(k.cx) && std::isfinite(k.cy) && k.fx > 0 && k.fy > 0;
    if (!finite) {
      return Status::Error(
          "intrinsics: calibration diverged (boards too similar in pose? tilt "
          "the board in different directions)");
    }
    Log()->info(
        "intrinsics: {} of {} images, RMS {:.3f} px, fx {:.2f} fy {:.2f} cx {:.2f} cy "
        "{:.2f} k1 {:.4f} k2 {:.4f}",
        result_.images_used, result_.images_total, rms, k.fx, k.fy, k.cx, k.cy, k.distortion.k1,
        k.distortion.k2);
    return std::move(result_);
  }

 private:
  ChessboardOptions options_;
  std::vector<cv::Point3f> board_points_mm_;
  std::vector<std::vector<cv::Point2f>> image_points_;
  int width_ = 0;
  int height_ = 0;
  std::string first_name_;
  IntrinsicsResult result_;
};

bool IsImageFile(const fs::directory_entry& entry) {
  std::error_code error;
  if (!entry.is_regular_file(error)) return false;
  std::string extension = entry.path().extension().string();
  std::transform(extension.begin(), extension.end(), extension.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return extension == ".png" || extension == ".pgm" || extension == ".jpg" ||
         extension == ".jpeg" || extension == ".tif" || extension == ".tiff";
}

}  // namespace

Status ChessboardOptions::Check() const {
  if (inner_cols < 2 || inner_rows < 2) {
    return Status::Error(
        "chessboard: inner_cols and inner_rows must be >= 2 (inner corners, "
        "the squares minus one), got " +
        SizeText(inner_cols, inner_rows));
  }
  if (!(std::isfinite(square_mm) && square_mm > 0)) {
    return Status::Error("chessboard: square_mm must be > 0, got " + std::to_string(square_mm));
  }
  if (min_images < 3) {
    // Fewer planar views cannot separate the focal lengths from the principal point (Zhang).
    return Status::Error("chessboard: min_images must be >= 3, got " + std::to_string(min_images));
  }
  return Status::Ok();
}

std::optional<std::vector<Eigen::Vector2d>> FindChessboardCorners(
    const ImageView& image, const ChessboardOptions& options) {
  cv::Mat search, refine;
  if (!ToMats(image, &search, &refine)) return std::nullopt;
  const cv::Size pattern(options.inner_cols, options.inner_rows);
  std::vector<cv::Point2f> corners;
  // FAST_CHECK: without it an image with no board costs seconds (every threshold and dilation
  // is tried); measured 12 s for one 800x600 noisy frame against 15 ms for a board.
  if (!cv::findChessboardCorners(
          search, pattern, corners,
          cv::CALIB_CB_ADAPTIVE_THRESH | cv::CALIB_CB_NORMALIZE_IMAGE | cv::CALIB_CB_FAST_CHECK)) {
    return std::nullopt;
  }
  // The refinement window must stay inside the squares around a corner, or the neighbouring
  // corners pull on it: its half size is kept under half the smallest corner spacing.
  double spacing_px = HUGE_VAL;
  for (int row = 0; row < options.inner_rows; ++row) {
    for (int col = 0; col < options.inner_cols; ++col) {
      const cv::Point2f& p = corners[static_cast<size_t>(row * options.inner_cols + col)];
      if (col + 1 < options.inner_cols) {
        spacing_px = std::min<double>(
            spacing_px,
            cv::norm(corners[static_cast<size_t>(row * options.inner_cols + col + 1)] - p));
      }
      if (row + 1 < options.inner_rows) {
        spacing_px = std::min<double>(
            spacing_px,
            cv::norm(corners[static_cast<size_t>((row + 1) * options.inner_cols + col)] - p));
      }
    }
  }
  const int half_window = std::clamp(static_cast<int>(0.4 * spacing_px), 2, 11);
  cv::cornerSubPix(refine, corners, cv::Size(half_window, half_window), cv::Size(-1, -1),
                   cv::TermCriteria(cv::TermCriteria::COUNT + cv::TermCriteria::EPS, 50, 1e-4));
  // cornerSubPix works in coordinates where integers are pixel centres, which is our
  // convention: no half-pixel shift.
  std::vector<Eigen::Vector2d> result;
  result.reserve(corners.size());
  for (const cv::Point2f& c : corners) result.emplace_back(c.x, c.y);
  return result;
}

StatusOr<IntrinsicsResult> CalibrateIntrinsics(const std::vector<NamedImage>& images,
                                               const ChessboardOptions& options) {
  if (Status s = options.Check(); !s.ok()) return s;
  BoardCollector collector(options);
  for (const NamedImage& image : images) {
    if (Status s = collector.Add(image); !s.ok()) return s;
  }
  return collector.Finish();
}

StatusOr<IntrinsicsResult> CalibrateIntrinsicsFromFolder(const std::string& folder,
                                                         const ChessboardOptions& options) {
  if (Status s = options.Check(); !s.ok()) return s;
  std::error_code error;
  if (!fs::is_directory(folder, error)) {
    return Status::Error("intrinsics: " + folder + ": not a folder");
  }
  std::vector<fs::path> files;
  for (fs::directory_iterator it(folder, error), end; !error && it != end; it.increment(error)) {
    if (IsImageFile(*it)) files.push_back(it->path());
  }
  if (error) {
    return Status::Error("intrinsics: " + folder + ": cannot list folder (" + error.message() +
                         ")");
  }
  if (files.empty()) {
    return Status::Error("intrinsics: " + folder + ": no PNG, PGM, JPEG or TIFF images");
  }
  std::sort(files.begin(), files.end());
  BoardCollector collector(options);
  for (const fs::path& file : files) {
    const cv::Mat image = cv::imread(file.string(), cv::IMREAD_GRAYSCALE | cv::IMREAD_ANYDEPTH);
    if (image.empty()) {
      return Status::Error("intrinsics: " + file.string() + ": cannot read image");
    }
    if (image.type() != CV_8UC1 && image.type() != CV_16UC1) {
      return Status::Error("intrinsics: " + file.string() +
                           ": unsupported pixel type (need 8- or 16-bit)");
    }
    NamedImage named;
    named.name = file.filename().string();
    named.image.data = image.data;
    named.image.width = image.cols;
    named.image.height = image.rows;
    named.image.stride_bytes = static_cast<int>(image.step[0]);
    named.image.format = image.type() == CV_16UC1 ? PixelFormat::kMono16 : PixelFormat::kMono8;
    if (Status s = collector.Add(named); !s.ok()) {
      return Status::Error(s.message() + " (in " + folder + ")");
    }
  }
  StatusOr<IntrinsicsResult> result = collector.Finish();
  if (!result.ok()) return Status::Error(result.message() + " (in " + folder + ")");
  return result;
}

}  // namespace mocap::triangulation
