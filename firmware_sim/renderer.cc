// SPDX-License-Identifier: Apache-2.0
// Renderer: background from a precomputed noise tile, analytic blurred discs, capsule occlusion.
#include "firmware_sim/renderer.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>

#include "firmware_sim/random.h"

namespace mocap::sim {
namespace {

constexpr size_t kNoiseTileBytes = size_t{4} << 20;  // 4 MiB, shared by all cameras.
constexpr uint64_t kRowStream = 0x524f57ull;         // "ROW"
constexpr uint64_t kStrayStream = 0x5354524159ull;   // "STRAY"
constexpr uint64_t kGainStream = 0x4741494eull;      // "GAIN"

// Squared distance between segments p0-p1 and q0-q1 (the closest-point construction of
// C. Ericson, "Real-Time Collision Detection", 2005, section 5.1.9).
double SegmentSegmentDistanceSquared(const Eigen::Vector3d& p0, const Eigen::Vector3d& p1,
                                     const Eigen::Vector3d& q0, const Eigen::Vector3d& q1) {
  const Eigen::Vector3d d1 = p1 - p0;
  const Eigen::Vector3d d2 = q1 - q0;
  const Eigen::Vector3d r = p0 - q0;
  const double a = d1.squaredNorm();
  const double e = d2.squaredNorm();
  const double f = d2.dot(r);
  constexpr double kEps = 1e-12;
  double s = 0.0, t = 0.0;
  if (a <= kEps && e <= kEps) return r.squaredNorm();
  if (a <= kEps) {
    t = std::clamp(f / e, 0.0, 1.0);
  } else {
    const double c = d1.dot(r);
    if (e <= kEps) {
      s = std::clamp(-c / a, 0.0, 1.0);
    } else {
      const double b = d1.dot(d2);
      const double denom = a * e - b * b;
      s = denom > kEps ? std::clamp((b * f - c * e) / denom, 0.0, 1.0) : 0.0;
      t = (b * s + f) / e;
      if (t < 0.0) {
        t = 0.0;
        s = std::clamp(-c / a, 0.0, 1.0);
      } else if (t > 1.0) {
        t = 1.0;
        s = std::clamp((b - c) / a, 0.0, 1.0);
      }
    }
  }
  return ((p0 + d1 * s) - (q0 + d2 * t)).squaredNorm();
}

}  // namespace

Status RenderOptions::Check() const {
  if (!(background_level >= 0.0 && background_level <= 255.0)) {
    return Status::Error("render: background_level must be in [0, 255]");
  }
  if (!(read_noise_sigma >= 0.0 && read_noise_sigma <= 50.0)) {
    return Status::Error("render: read_noise_sigma must be in [0, 50]");
  }
  if (!(marker_peak > 0.0 && marker_peak <= 10000.0)) {
    return Status::Error("render: marker_peak must be in (0, 10000]");
  }
  if (!(blur_sigma_px >= 0.05 && blur_sigma_px <= 10.0)) {
    return Status::Error("render: blur_sigma_px must be in [0.05, 10]");
  }
  if (strays_per_camera < 0 || strays_per_camera > 100) {
    return Status::Error("render: strays_per_camera must be in 0..100");
  }
  if (!(marker_radius_mm > 0.0 && marker_radius_mm < 100.0)) {
    return Status::Error("render: marker_radius_mm must be in (0, 100)");
  }
  if (!(reference_depth_mm > 0.0)) return Status::Error("render: reference_depth_mm must be > 0");
  if (!(brightness_exponent >= 0.0 && brightness_exponent <= 4.0)) {
    return Status::Error("render: brightness_exponent must be in [0, 4]");
  }
  if (!(peak_variation >= 0.0 && peak_variation < 1.0)) {
    return Status::Error("render: peak_variation must be in [0, 1)");
  }
  if (!(occlusion_shrink_mm >= 0.0 && occlusion_shrink_mm < 50.0)) {
    return Status::Error("render: occlusion_shrink_mm must be in [0, 50)");
  }
  return Status::Ok();
}

Renderer::Renderer(const RenderOptions& options, uint64_t seed)
    : options_(options), seed_(seed), noise_tile_(kNoiseTileBytes) {
  // Precomputed once: per frame the background is rows copied from pseudo-random offsets of
  // this tile, which keeps a 2048x1088 frame at memcpy speed instead of 2 M Gaussian draws.
  SplitMix64 rng(HashKeys({seed, 0x4e4f495345ull}));  // "NOISE"
  const auto quantise = [this](double normal) {
    const double level = options_.background_level + options_.read_noise_sigma * normal;
    return static_cast<uint8_t>(std::clamp(std::lround(level), 0l, 255l));
  };
  // Box–Muller, using both outputs of each pair.
  for (size_t i = 0; i + 1 < noise_tile_.size(); i += 2) {
    const double radius = std::sqrt(-2.0 * std::log(1.0 - rng.Uniform()));
    const double angle = 6.283185307179586 * rng.Uniform();
    noise_tile_[i] = quantise(radius * std::cos(angle));
    noise_tile_[i + 1] = quantise(radius * std::sin(angle));
  }
}

bool Renderer::SegmentHitsCapsule(const Eigen::Vector3d& from, const Eigen::Vector3d& to,
                                  const Eigen::Vector3d& a, const Eigen::Vector3d& b,
                                  double radius) {
  if (radius <= 0.0) return false;
  return SegmentSegmentDistanceSquared(from, to, a, b) < radius * radius;
}

void Renderer::DrawDisc(double center_x, double center_y, double radius_px, double amplitude,
                        int width, int height, uint8_t* pixels, int stride_bytes) const {
  // Blurred disc: 0.5 * erfc((d - r) / (sqrt(2) sigma)), the profile of a uniform disc edge
  // convolved with a 1D Gaussian across it; accurate when r is a few sigma.
  const double sigma = options_.blur_sigma_px;
  const double inv = 1.0 / (std::sqrt(2.0) * sigma);
  const double reach = radius_px + 4.0 * sigma + 1.0;
  const int x0 = std::max(0, static_cast<int>(std::floor(center_x - reach)));
  const int x1 = std::min(width - 1, static_cast<int>(std::ceil(center_x + reach)));
  const int y0 = std::max(0, static_cast<int>(std::floor(center_y - reach)));
  const int y1 = std::min(height - 1, static_cast<int>(std::ceil(center_y + reach)));
  for (int y = y0; y <= y1; ++y) {
    uint8_t* row = pixels + static_cast<std::ptrdiff_t>(y) * stride_bytes;
    const double dy = y - center_y;
    for (int x = x0; x <= x1; ++x) {
      const double dx = x - center_x;
      const double d = std::sqrt(dx * dx + dy * dy);
      const double value = row[x] + amplitude * 0.5 * std::erfc((d - radius_px) * inv);
      row[x] = static_cast<uint8_t>(std::min(255.0, value + 0.5));
    }
  }
}

void Renderer::Render(const CameraModel& camera, int camera_index, int64_t frame_index,
                      const std::vector<Eigen::Vector3d>& markers_world_mm,
                      const std::vector<Capsule>& occluders_world, uint8_t* pixels,
                      int stride_bytes, std::vector<MarkerView>* truth) const {
  const int width = camera.intrinsics().width;
  const int height = camera.intrinsics().height;
  const uint64_t cam_key = static_cast<uint64_t>(camera_index);

  // Background: each row from its own pseudo-random offset of the noise tile.
  const size_t span = noise_tile_.size() - static_cast<size_t>(width);
  const uint64_t frame_key =
      HashKeys({seed_, kRowStream, cam_key, static_cast<uint64_t>(frame_index)});
  for (int y = 0; y < height; ++y) {
    const size_t offset = Mix64(frame_key + static_cast<uint64_t>(y)) % span;
    std::memcpy(pixels + static_cast<std::ptrdiff_t>(y) * stride_bytes, noise_tile_.data() + offset,
                static_cast<size_t>(width));
  }

  // Static stray reflections, away from the borders.
  for (int i = 0; i < options_.strays_per_camera; ++i) {
    SplitMix64 rng(HashKeys({seed_, kStrayStream, cam_key, static_cast<uint64_t>(i)}));
    const double x = rng.Uniform(64.0, width - 65.0);
    const double y = rng.Uniform(64.0, height - 65.0);
    const double radius = rng.Uniform(1.2, 3.0);
    const double peak = rng.Uniform(120.0, 240.0);
    DrawDisc(x, y, radius, peak, width, height, pixels, stride_bytes);
  }

  if (truth != nullptr) truth->resize(markers_world_mm.size());
  for (size_t m = 0; m < markers_world_mm.size(); ++m) {
    double radius_px = 0.0, depth_mm = 0.0;
    bool drawable = false;
    const MarkerView view =
        ViewOf(camera, markers_world_mm[m], occluders_world, &drawable, &radius_px, &depth_mm);
    if (drawable) {
      const double gain =
          1.0 + options_.peak_variation *
                    (2.0 * UniformFromHash(HashKeys({seed_, kGainStream, cam_key, m})) - 1.0);
      const double amplitude =
          options_.marker_peak * gain *
          std::pow(options_.reference_depth_mm / depth_mm, options_.brightness_exponent);
      DrawDisc(view.pixel.x(), view.pixel.y(), radius_px, amplitude, width, height, pixels,
               stride_bytes);
    }
    if (truth != nullptr) (*truth)[m] = view;
  }
}

void Renderer::Truth(const CameraModel& camera,
                     const std::vector<Eigen::Vector3d>& markers_world_mm,
                     const std::vector<Capsule>& occluders_world,
                     std::vector<MarkerView>* truth) const {
  truth->resize(markers_world_mm.size());
  for (size_t m = 0; m < markers_world_mm.size(); ++m) {
    double radius_px = 0.0, depth_mm = 0.0;
    bool drawable = false;
    (*truth)[m] =
        ViewOf(camera, markers_world_mm[m], occluders_world, &drawable, &radius_px, &depth_mm);
  }
}

MarkerView Renderer::ViewOf(const CameraModel& camera, const Eigen::Vector3d& marker_world_mm,
                            const std::vector<Capsule>& occluders_world, bool* drawable,
                            double* radius_px, double* depth_mm) const {
  const int width = camera.intrinsics().width;
  const int height = camera.intrinsics().height;
  MarkerView view;
  view.pixel.setConstant(std::numeric_limits<double>::quiet_NaN());
  const Rigid3d& cam_from_world = camera.cam_from_world();
  const Eigen::Vector3d point_in_cam = cam_from_world * marker_world_mm;
  const auto pixel = camera.ProjectFromCam(point_in_cam);
  *drawable = pixel.has_value() && point_in_cam.z() > options_.marker_radius_mm;
  if (pixel) view.pixel = *pixel;
  *depth_mm = point_in_cam.z();
  *radius_px = *drawable ? camera.intrinsics().fx * options_.marker_radius_mm / *depth_mm : 0.0;
  if (*drawable) {
    // Partly outside the image is still drawn (clipped); fully outside is not.
    const double reach = *radius_px + 4.0 * options_.blur_sigma_px + 1.0;
    *drawable = view.pixel.x() > -reach && view.pixel.y() > -reach &&
                view.pixel.x() < width - 1 + reach && view.pixel.y() < height - 1 + reach;
  }
  if (*drawable && options_.occlusion) {
    for (const Capsule& capsule : occluders_world) {
      if (SegmentHitsCapsule(camera.center_in_world(), marker_world_mm, capsule.a_mm, capsule.b_mm,
                             capsule.radius_mm - options_.occlusion_shrink_mm)) {
        *drawable = false;
        break;
      }
    }
  }
  view.visible = *drawable && camera.InImage(view.pixel);
  return view;
}

}  // namespace mocap::sim
