// SPDX-License-Identifier: Apache-2.0
// Pinhole camera with Brown–Conrady distortion (k1 k2 p1 p2 k3, OpenCV's convention) and a
// cam_from_world pose. Lengths in mm, pixels with the origin at the centre of the top-left pixel.
#pragma once

#include <limits>
#include <optional>
#include <string>

#include <Eigen/Core>

#include "core/rigid3d.h"

namespace mocap {

struct Distortion {
  double k1 = 0.0, k2 = 0.0, p1 = 0.0, p2 = 0.0, k3 = 0.0;
  bool IsZero() const { return k1 == 0 && k2 == 0 && p1 == 0 && p2 == 0 && k3 == 0; }
};

struct Intrinsics {
  int width = 0;  // Image size in pixels.
  int height = 0;
  double fx = 0.0, fy = 0.0;  // Focal lengths in pixels.
  double cx = 0.0, cy = 0.0;  // Principal point in pixels.
  Distortion distortion;
};

// Options of the iterative undistortion.
struct UndistortOptions {
  int max_iterations = 50;
  double tolerance_px = 1e-6;  // Stop when the re-distorted point is this close to the input.
};

// Applies Brown–Conrady distortion to normalized image coordinates (x/z, y/z).
Eigen::Vector2d Distort(const Distortion& d, const Eigen::Vector2d& normalized);
// Same, with the 2x2 Jacobian d(distorted)/d(normalized).
Eigen::Vector2d Distort(const Distortion& d, const Eigen::Vector2d& normalized,
                        Eigen::Matrix2d* jacobian);

class CameraModel {
 public:
  CameraModel() = default;
  CameraModel(std::string name, const Intrinsics& intrinsics, const Rigid3d& cam_from_world);

  const std::string& name() const { return name_; }
  const Intrinsics& intrinsics() const { return intrinsics_; }
  const Rigid3d& cam_from_world() const { return cam_from_world_; }
  // Camera centre in world coordinates (mm).
  const Eigen::Vector3d& center_in_world() const { return center_in_world_; }
  void set_cam_from_world(const Rigid3d& cam_from_world);
  void set_intrinsics(const Intrinsics& intrinsics);

  // Normalized coordinates to pixels and back (distortion included).
  Eigen::Vector2d PixelFromNormalized(const Eigen::Vector2d& normalized) const;
  // Iterative (Gauss–Newton on the distortion model); nullopt when it does not converge,
  // which happens far outside the image for strong distortion.
  std::optional<Eigen::Vector2d> NormalizedFromPixel(const Eigen::Vector2d& pixel,
                                                     const UndistortOptions& options = {}) const;

  // Projects a point in camera coordinates; nullopt when it is not in front of the camera.
  // `d_pixel_d_point` (optional) receives the 2x3 Jacobian with respect to point_in_cam.
  std::optional<Eigen::Vector2d> ProjectFromCam(
      const Eigen::Vector3d& point_in_cam,
      Eigen::Matrix<double, 2, 3>* d_pixel_d_point = nullptr) const;
  // Projects a world point; the Jacobian (optional) is with respect to point_in_world.
  std::optional<Eigen::Vector2d> ProjectFromWorld(
      const Eigen::Vector3d& point_in_world,
      Eigen::Matrix<double, 2, 3>* d_pixel_d_point_in_world = nullptr) const;

  // Unit ray direction in world coordinates through a (distorted) pixel, from center_in_world().
  std::optional<Eigen::Vector3d> RayDirectionInWorld(const Eigen::Vector2d& pixel) const;

  // True when the pixel lies inside the image (with a margin in pixels).
  bool InImage(const Eigen::Vector2d& pixel, double margin_px = 0.0) const;

 private:
  std::string name_;
  Intrinsics intrinsics_;
  Rigid3d cam_from_world_;
  Eigen::Matrix3d rotation_cam_from_world_ = Eigen::Matrix3d::Identity();
  Eigen::Vector3d center_in_world_ = Eigen::Vector3d::Zero();
  // Normalized r^2 beyond which the radial polynomial folds back (no real ray lands there).
  double max_monotonic_r2_ = std::numeric_limits<double>::infinity();
};

}  // namespace mocap
