// SPDX-License-Identifier: Apache-2.0
// Synthetic wand waves for wand-calibration tests and the calibration study: a studio camera
// ring with realistic lenses, a smooth random wand path, noisy wand pixels, and the comparison
// of a solved rig with the truth (rigid alignment over the camera centres).
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <numbers>
#include <random>
#include <string>
#include <vector>

#include <Eigen/Geometry>

#include "core/calibration_target.h"
#include "core/camera.h"
#include "triangulation/wand_detect.h"

namespace mocap::triangulation::testing {

// A ring of `n` cameras like the simulated studio (firmware_sim's MakeRig, rebuilt here so the
// triangulation tests need no simulator): 4 m radius, 2.5 m high, aimed at (0, 0, 900 mm) with
// seeded jitter; focal 1150 px +-2 %, near-square pixels, principal point +-3 px, k1 -0.2,
// k2 0.07, small tangential and k3 terms.
inline std::vector<CameraModel> StudioRing(int n, uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  std::vector<CameraModel> cameras;
  for (int i = 0; i < n; ++i) {
    const double azimuth = 2.0 * std::numbers::pi * (i + 0.5) / n;
    const Eigen::Vector3d center =
        Eigen::Vector3d(4000.0 * std::cos(azimuth), 4000.0 * std::sin(azimuth), 2500.0) +
        30.0 * Eigen::Vector3d(u(rng), u(rng), u(rng));
    const Eigen::Vector3d target =
        Eigen::Vector3d(0, 0, 900) + 40.0 * Eigen::Vector3d(u(rng), u(rng), u(rng));
    const Eigen::Vector3d z = (target - center).normalized();
    const Eigen::Vector3d x = z.cross(Eigen::Vector3d::UnitZ()).normalized();
    const Eigen::Vector3d y = z.cross(x);
    Eigen::Matrix3d rotation;
    rotation.row(0) = x.transpose();
    rotation.row(1) = y.transpose();
    rotation.row(2) = z.transpose();
    rotation =
        Eigen::AngleAxisd(std::numbers::pi / 180.0 * u(rng), Eigen::Vector3d::UnitZ()) * rotation;
    Intrinsics in;
    in.width = 2048;
    in.height = 1088;
    in.fx = 1150.0 * (1.0 + 0.02 * u(rng));
    in.fy = in.fx * (1.0 + 0.001 * u(rng));
    in.cx = 1023.5 + 3.0 * u(rng);
    in.cy = 543.5 + 3.0 * u(rng);
    in.distortion.k1 = -0.2 * (1.0 + 0.1 * u(rng));
    in.distortion.k2 = 0.07 * (1.0 + 0.2 * u(rng));
    in.distortion.p1 = 4e-4 * u(rng);
    in.distortion.p2 = 4e-4 * u(rng);
    in.distortion.k3 = 4e-3 * u(rng);
    cameras.emplace_back("cam_" + std::to_string(i), in,
                         Rigid3d(Eigen::Quaterniond(rotation), -(rotation * center)));
  }
  return cameras;
}

// The nominal lens a user would type in: focal `focal_scale` times the mean true focal length,
// principal point at the image centre, no distortion.
inline std::vector<Intrinsics> NominalLenses(const std::vector<CameraModel>& cameras,
                                             double focal_scale) {
  std::vector<Intrinsics> nominal;
  double mean_f = 0.0;
  for (const CameraModel& c : cameras) mean_f += c.intrinsics().fx / cameras.size();
  for (const CameraModel& c : cameras) {
    Intrinsics in;
    in.width = c.intrinsics().width;
    in.height = c.intrinsics().height;
    in.fx = in.fy = focal_scale * mean_f;
    in.cx = 0.5 * (in.width - 1);
    in.cy = 0.5 * (in.height - 1);
    nominal.push_back(in);
  }
  return nominal;
}

struct WandWaveOptions {
  int frames = 1500;
  double rate_hz = 25.0;           // frames / rate_hz is the duration of the wave.
  double half_extent_mm = 1500.0;  // Wand centre within +-this in x and y.
  double z_min_mm = 150.0;
  double z_max_mm = 2200.0;
  double noise_px = 0.05;                 // Gaussian centroid noise per coordinate.
  double stray_view_fraction = 0.0;       // Views whose every marker is moved 5-50 px.
  double margin_px = 2.0;                 // Views with a marker closer to the border are dropped.
  double min_marker_separation_px = 6.0;  // Closer marker images would merge into one blob.
  uint64_t seed = 7;
};

struct WandWave {
  std::vector<WandSample> samples;
  // RMS of the centroid errors themselves, sqrt(mean |error|^2) over every marker pixel of the
  // clean (non-stray) views: the noise floor a calibration can reach.
  double centroid_rms_px = 0.0;
  int views = 0;
  int stray_views = 0;
};

// A person sweeping the wand through the volume: centre and direction are sums of sinusoids
// with seeded frequencies and phases (smooth, covering the volume and all orientations).
inline WandWave MakeWandWave(const std::vector<CameraModel>& cameras, const CalibrationTarget& wand,
                             const WandWaveOptions& options) {
  std::mt19937_64 rng(options.seed);
  std::uniform_real_distribution<double> u01(0.0, 1.0);
  std::normal_distribution<double> noise(0.0, options.noise_px);
  constexpr int kTerms = 3;
  struct Wave {
    double amplitude[kTerms], frequency_hz[kTerms], phase[kTerms];
    double At(double t) const {
      double v = 0.0, norm = 0.0;
      for (int k = 0; k < kTerms; ++k) {
        v += amplitude[k] * std::sin(2.0 * std::numbers::pi * frequency_hz[k] * t + phase[k]);
        norm += amplitude[k];
      }
      return v / norm;  // In [-1, 1].
    }
  };
  auto make_wave = [&](double f_lo, double f_hi) {
    Wave w;
    for (int k = 0; k < kTerms; ++k) {
      w.amplitude[k] = 0.5 + u01(rng);
      w.frequency_hz[k] = f_lo + (f_hi - f_lo) * u01(rng);
      w.phase[k] = 2.0 * std::numbers::pi * u01(rng);
    }
    return w;
  };
  const Wave px = make_wave(0.02, 0.15), py = make_wave(0.02, 0.15), pz = make_wave(0.05, 0.3);
  const Wave dx = make_wave(0.1, 0.6), dy = make_wave(0.1, 0.6), dz = make_wave(0.1, 0.6);
  const Eigen::Vector3d mid = 0.5 * (wand.markers.front().position_in_target_mm +
                                     wand.markers.back().position_in_target_mm);

  WandWave wave;
  double sum_sq = 0.0;
  int clean_markers = 0;
  std::vector<Eigen::Vector2d> pixels;
  for (int i = 0; i < options.frames; ++i) {
    const double t = i / options.rate_hz;
    const Eigen::Vector3d center(
        options.half_extent_mm * px.At(t), options.half_extent_mm * py.At(t),
        options.z_min_mm + (options.z_max_mm - options.z_min_mm) * 0.5 * (1.0 + pz.At(t)));
    Eigen::Vector3d direction(dx.At(t), dy.At(t), dz.At(t));
    if (direction.norm() < 1e-3) direction = Eigen::Vector3d::UnitX();
    const Eigen::Quaterniond world_from_wand =
        Eigen::Quaterniond::FromTwoVectors(Eigen::Vector3d::UnitX(), direction.normalized());
    WandSample sample;
    sample.frame_index = i;
    sample.rig_time_ns = static_cast<TimeNs>(std::llround(t * 1e9));
    for (size_t c = 0; c < cameras.size(); ++c) {
      pixels.clear();
      bool ok = true;
      for (const TargetMarker& m : wand.markers) {
        const Eigen::Vector3d p = center + world_from_wand * (m.position_in_target_mm - mid);
        const auto pixel = cameras[c].ProjectFromWorld(p);
        if (!pixel || !cameras[c].InImage(*pixel, options.margin_px)) {
          ok = false;
          break;
        }
        pixels.push_back(*pixel);
      }
      for (size_t a = 0; ok && a < pixels.size(); ++a) {
        for (size_t b = a + 1; b < pixels.size(); ++b) {
          if ((pixels[a] - pixels[b]).norm() < options.min_marker_separation_px) ok = false;
        }
      }
      if (!ok) continue;
      WandView view;
      view.camera = static_cast<int>(c);
      const bool stray = u01(rng) < options.stray_view_fraction;
      for (const Eigen::Vector2d& p : pixels) {
        Eigen::Vector2d e(noise(rng), noise(rng));
        if (stray) {
          const double angle = 2.0 * std::numbers::pi * u01(rng);
          e = (5.0 + 45.0 * u01(rng)) * Eigen::Vector2d(std::cos(angle), std::sin(angle));
        } else {
          sum_sq += e.squaredNorm();
          ++clean_markers;
        }
        view.pixels_px.push_back(p + e);
      }
      wave.stray_views += stray ? 1 : 0;
      ++wave.views;
      sample.views.push_back(std::move(view));
    }
    if (!sample.views.empty()) wave.samples.push_back(std::move(sample));
  }
  wave.centroid_rms_px = clean_markers > 0 ? std::sqrt(sum_sq / clean_markers) : 0.0;
  return wave;
}

// Errors of a solved rig against the truth, after moving the solved world onto the true one
// by the rigid transform that best maps the solved camera centres onto the true ones (Umeyama,
// no scale: the wand fixes the scale).
struct RigErrors {
  double position_max_mm = 0.0;
  double rotation_max_deg = 0.0;
  double focal_max_fraction = 0.0;  // max |f - f_true| / f_true over fx and fy.
  double principal_point_max_px = 0.0;
};

inline RigErrors CompareWithTruth(const std::vector<CameraModel>& solved,
                                  const std::vector<CameraModel>& truth,
                                  const std::vector<bool>& use = {}) {
  std::vector<int> idx;
  for (size_t c = 0; c < truth.size(); ++c) {
    if (use.empty() || use[c]) idx.push_back(static_cast<int>(c));
  }
  Eigen::Matrix3Xd src(3, idx.size()), dst(3, idx.size());
  for (size_t k = 0; k < idx.size(); ++k) {
    src.col(static_cast<Eigen::Index>(k)) = solved[idx[k]].center_in_world();
    dst.col(static_cast<Eigen::Index>(k)) = truth[idx[k]].center_in_world();
  }
  const Eigen::Matrix4d true_from_solved = Eigen::umeyama(src, dst, false);
  const Eigen::Matrix3d r = true_from_solved.block<3, 3>(0, 0);
  const Eigen::Vector3d t = true_from_solved.block<3, 1>(0, 3);
  RigErrors errors;
  for (int c : idx) {
    const Eigen::Vector3d center = r * solved[c].center_in_world() + t;
    errors.position_max_mm =
        std::max(errors.position_max_mm, (center - truth[c].center_in_world()).norm());
    // cam_from_true_world = cam_from_solved_world * solved_from_true.
    const Eigen::Matrix3d estimated = solved[c].cam_from_world().RotationMatrix() * r.transpose();
    const Eigen::AngleAxisd delta(truth[c].cam_from_world().RotationMatrix() *
                                  estimated.transpose());
    errors.rotation_max_deg =
        std::max(errors.rotation_max_deg, std::abs(delta.angle()) * 180.0 / std::numbers::pi);
    const Intrinsics& a = solved[c].intrinsics();
    const Intrinsics& b = truth[c].intrinsics();
    errors.focal_max_fraction = std::max(
        {errors.focal_max_fraction, std::abs(a.fx - b.fx) / b.fx, std::abs(a.fy - b.fy) / b.fy});
    errors.principal_point_max_px =
        std::max(errors.principal_point_max_px, std::hypot(a.cx - b.cx, a.cy - b.cy));
  }
  return errors;
}

}  // namespace mocap::triangulation::testing
