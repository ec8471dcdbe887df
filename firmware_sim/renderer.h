// SPDX-License-Identifier: Apache-2.0
// The marker renderer: Mono8 images of 14.5 mm retroreflective spheres as blurred discs over a
// noisy background, with occlusion by body capsules and static stray reflections, plus the
// per-marker truth (visibility, true pixel position) of each image.
#pragma once

#include <cstdint>
#include <vector>

#include <Eigen/Core>

#include "core/camera.h"
#include "core/status.h"
#include "firmware_sim/body.h"

namespace mocap::sim {

struct RenderOptions {
  double background_level = 10;      // Mean grey level of the background.
  double read_noise_sigma = 2;       // Gaussian read noise per pixel (grey levels); 0 = no noise.
  double marker_peak = 200;          // Disc amplitude (grey levels) at reference_depth_mm.
  double blur_sigma_px = 0.7;        // Gaussian blur of the disc edge (optics + motion), px.
  int strays_per_camera = 3;         // Fixed bright spots per camera (reflections off the set).
  bool occlusion = true;             // Hide markers behind body capsules.
  double marker_radius_mm = 7.25;    // 14.5 mm spheres.
  double reference_depth_mm = 4300;  // Depth at which a marker peaks at marker_peak.
  double brightness_exponent = 1.0;  // Amplitude ~ (reference_depth / depth)^exponent.
  double peak_variation = 0.08;      // Seeded per (camera, marker) gain spread, +-fraction.
  // Capsules are shrunk by this much for the occlusion test so that a marker's own skin does
  // not hide it at grazing angles.
  double occlusion_shrink_mm = 3;

  Status Check() const;
};

// What a camera sees of one marker in one image.
struct MarkerView {
  bool visible = false;  // In front of the camera, inside the image and not occluded.
  // Projection of the marker centre through the camera model (distortion included); NaN when
  // the marker is behind the camera.
  Eigen::Vector2d pixel = Eigen::Vector2d::Zero();
};

class Renderer {
 public:
  // `options` must pass Check(). Precomputes the noisy background tile (a few MB), once.
  Renderer(const RenderOptions& options, uint64_t seed);

  const RenderOptions& options() const { return options_; }

  // Renders the image of camera `camera_index` (used for seeding noise and strays) for frame
  // `frame_index`: markers at markers_world_mm (mm), hidden by `occluders_world` when occlusion
  // is on. Writes camera.intrinsics().width x height Mono8 pixels at `pixels` with
  // `stride_bytes` per row, and (if truth != nullptr) one MarkerView per marker. Deterministic
  // and thread-safe; allocates nothing once `truth` has its size.
  void Render(const CameraModel& camera, int camera_index, int64_t frame_index,
              const std::vector<Eigen::Vector3d>& markers_world_mm,
              const std::vector<Capsule>& occluders_world, uint8_t* pixels, int stride_bytes,
              std::vector<MarkerView>* truth) const;

  // The truth part of Render() alone (visibility and true pixels, nothing drawn): the same
  // MarkerViews that Render() reports for these markers and occluders.
  void Truth(const CameraModel& camera, const std::vector<Eigen::Vector3d>& markers_world_mm,
             const std::vector<Capsule>& occluders_world, std::vector<MarkerView>* truth) const;

  // True when the straight segment from `from` to `to` passes within `radius` of the capsule
  // axis a-b (mm).
  static bool SegmentHitsCapsule(const Eigen::Vector3d& from, const Eigen::Vector3d& to,
                                 const Eigen::Vector3d& a, const Eigen::Vector3d& b, double radius);

 private:
  // Projection, visibility and disc size of one marker; *drawable when any of it is drawn.
  MarkerView ViewOf(const CameraModel& camera, const Eigen::Vector3d& marker_world_mm,
                    const std::vector<Capsule>& occluders_world, bool* drawable, double* radius_px,
                    double* depth_mm) const;
  void DrawDisc(double center_x, double center_y, double radius_px, double amplitude, int width,
                int height, uint8_t* pixels, int stride_bytes) const;

  RenderOptions options_;
  uint64_t seed_;
  std::vector<uint8_t> noise_tile_;  // Quantised background + read noise.
};

}  // namespace mocap::sim
