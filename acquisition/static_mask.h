// SPDX-License-Identifier: Apache-2.0
// StaticMask and StaticMaskLearner: per-camera masks of static reflections, learned from a few
// frames of the empty volume and applied to the detected centroids.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "core/status.h"
#include "core/types.h"

namespace mocap::acquisition {

// A per-pixel mask of one camera: true where a static reflection (a shiny screw, a lamp, the
// strobe of the camera opposite) lights the sensor even with nobody in the volume.
//
// On disk a mask is an 8-bit binary PGM (P5) of the camera's size, 0 = clear, 255 = masked
// (any non-zero level reads as masked), so it can be inspected and edited with any image tool.
// The demo stores them beside calibration.toml as masks/cam_<i>.pgm.
class StaticMask {
 public:
  StaticMask() = default;             // 0 x 0: masks nothing.
  StaticMask(int width, int height);  // All clear.

  int width() const { return width_; }
  int height() const { return height_; }
  bool empty() const { return width_ == 0 || height_ == 0; }

  // True when pixel (x, y) is masked; pixels outside the mask are not.
  bool Masked(int x, int y) const {
    return x >= 0 && y >= 0 && x < width_ && y < height_ &&
           pixels_[static_cast<size_t>(y) * static_cast<size_t>(width_) + static_cast<size_t>(x)] !=
               0;
  }
  void Set(int x, int y, bool masked);
  // Masked pixels / all pixels (0 for an empty mask).
  double MaskedFraction() const;
  int64_t MaskedPixels() const;

  // Removes, in place and keeping the order of the rest, the centroids whose centre pixel
  // (the nearest pixel centre, origin at the centre of the top-left pixel) is masked; returns
  // how many it removed. As on commercial systems, a real marker passing over a masked spot is
  // lost in this camera for those frames: the other cameras still see it. Allocates nothing.
  int Apply(std::vector<Centroid>* centroids) const;

  // 8-bit PGM, written atomically (temporary file + fsync + rename). Errors name the file.
  Status Save(const std::string& path) const;
  // Reads a mask written by Save() (or any 8-bit single-channel PGM/PNG). Errors name the file.
  static StatusOr<StaticMask> Load(const std::string& path);

  const std::vector<uint8_t>& pixels() const { return pixels_; }  // Row-major, 0 or 255.

 private:
  int width_ = 0;
  int height_ = 0;
  std::vector<uint8_t> pixels_;
};

struct StaticMaskOptions {
  // Grey level, on the Mono8 scale, above which a pixel is lit (as DetectorOptions::threshold:
  // use the detector's own threshold so the mask covers what the detector would find).
  int threshold = 40;
  // Mono16 images: significant bits of the 16-bit words; the threshold is scaled by
  // 2^(bits - 8), as the detector does.
  int mono16_bits = 16;
  // A pixel is masked when it is lit in at least this fraction of the frames: a reflection is
  // static, sensor noise and anything passing through are not.
  double min_fraction = 0.5;
  // The masked pixels are grown by a disc of this radius (px) so that the dim halo of a
  // reflection, which crosses the threshold in some frames only, is covered too.
  int dilate_px = 3;

  Status Check() const;
};

// Accumulates frames of the empty volume of one camera and turns them into its StaticMask.
// Every frame must have the size and pixel format of the first.
class StaticMaskLearner {
 public:
  explicit StaticMaskLearner(StaticMaskOptions options);

  const StaticMaskOptions& options() const { return options_; }
  int frames() const { return frames_; }

  // Counts the lit pixels of one frame (Mono8 or Mono16). A malformed image or one whose size
  // or format differs from the first gives an error and is not counted.
  Status Add(const ImageView& image);
  // The mask of the frames added so far (an empty mask when none was). The learner may go on
  // accumulating afterwards.
  StaticMask Finish() const;

 private:
  StaticMaskOptions options_;
  int width_ = 0;
  int height_ = 0;
  PixelFormat format_ = PixelFormat::kMono8;
  int frames_ = 0;
  std::vector<uint16_t> lit_counts_;  // Per pixel, frames in which it was above threshold.
};

}  // namespace mocap::acquisition
