// SPDX-License-Identifier: Apache-2.0
// Chessboard intrinsics for visible-light cameras (OpenCV's corner finder and calibrateCamera).
#pragma once

#include <string>
#include <vector>

#include "core/camera.h"
#include "core/status.h"
#include "core/types.h"

namespace mocap::triangulation {

struct ChessboardOptions {
  int inner_cols = 9;  // Inner corners per row (the board's squares minus one).
  int inner_rows = 6;
  double square_mm = 25.0;
  bool refine_tangential = false;
  bool refine_k3 = false;
  int min_images = 5;  // Boards found in fewer images: an error.

  Status Check() const;
};

struct IntrinsicsResult {
  Intrinsics intrinsics;
  double reprojection_rms_px = 0.0;
  int images_total = 0;
  int images_used = 0;                   // The board was found.
  std::vector<std::string> skipped;      // Image names where it was not, for the user.
  std::vector<double> per_image_rms_px;  // Of the images used, in order.
};

// One grey image (Mono8 or Mono16) with its name (file name, for messages).
struct NamedImage {
  std::string name;
  ImageView image;
};

// Finds the board in each image (cv::findChessboardCorners + cv::cornerSubPix) and calibrates
// (cv::calibrateCamera). Images must all have the same size.
StatusOr<IntrinsicsResult> CalibrateIntrinsics(const std::vector<NamedImage>& images,
                                               const ChessboardOptions& options);

// Reads every PNG / PGM / JPEG / TIFF in `folder` (sorted by name) and calibrates.
StatusOr<IntrinsicsResult> CalibrateIntrinsicsFromFolder(const std::string& folder,
                                                         const ChessboardOptions& options);

}  // namespace mocap::triangulation
