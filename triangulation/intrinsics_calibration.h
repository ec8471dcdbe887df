// SPDX-License-Identifier: Apache-2.0
// Chessboard intrinsics for visible-light cameras (OpenCV's corner finder and calibrateCamera).
#pragma once

#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "core/camera.h"
#include "core/status.h"
#include "core/types.h"

namespace mocap::triangulation {

struct ChessboardOptions {
  int inner_cols = 9;  // Inner corners per row (the board's squares minus one).
  int inner_rows = 6;
  double square_mm = 25.0;
  // Distortion is k1 k2 always; p1 p2 and k3 are solved only when asked (fixed to 0 otherwise:
  // with few boards they fit noise rather than the lens).
  bool refine_tangential = false;
  bool refine_k3 = false;
  int min_images = 5;  // Boards found in fewer images: an error. At least 3.

  Status Check() const;
};

struct IntrinsicsResult {
  // Pixel origin at the centre of the top-left pixel (OpenCV's corner coordinates use the same
  // convention, so nothing is shifted).
  Intrinsics intrinsics;
  // One standard deviation of each parameter as calibrateCamera estimates it (width and
  // height unset); parameters held fixed have 0.
  Intrinsics std_dev;
  double reprojection_rms_px = 0.0;
  int images_total = 0;
  int images_used = 0;                   // The board was found.
  std::vector<std::string> used;         // Their names, in order.
  std::vector<std::string> skipped;      // Image names where it was not, for the user.
  std::vector<double> per_image_rms_px;  // Of the images used, in order.
};

// One grey image (Mono8 or Mono16) with its name (file name, for messages).
struct NamedImage {
  std::string name;
  ImageView image;
};

// The board's inner corners in one image, row by row (inner_cols per row), refined to sub-pixel
// (pixel origin at the centre of the top-left pixel); nullopt when the whole board is not
// found or the image is empty. Mono16 images are scaled to their own range for the search.
std::optional<std::vector<Eigen::Vector2d>> FindChessboardCorners(const ImageView& image,
                                                                  const ChessboardOptions& options);

// Finds the board in each image (cv::findChessboardCorners + cv::cornerSubPix) and calibrates
// (cv::calibrateCamera). Images must all have the same size.
StatusOr<IntrinsicsResult> CalibrateIntrinsics(const std::vector<NamedImage>& images,
                                               const ChessboardOptions& options);

// Reads every PNG / PGM / JPEG / TIFF in `folder` (sorted by name; colour is read as grey,
// 16-bit stays 16-bit) and calibrates; image names are the file names. A file that cannot be
// read is an error naming it.
StatusOr<IntrinsicsResult> CalibrateIntrinsicsFromFolder(const std::string& folder,
                                                         const ChessboardOptions& options);

}  // namespace mocap::triangulation
