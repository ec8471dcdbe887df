// SPDX-License-Identifier: Apache-2.0
// Pinhole + Brown–Conrady projection, Jacobians and iterative undistortion.
#include "core/camera.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <utility>

namespace mocap {
namespace {

// True when the radial part of the distortion, r_d(r) = r (1 + k1 r^2 + k2 r^4 + k3 r^6), is
// still increasing on [0, r] for r^2 = `r2`. Beyond the first turning point the polynomial
// folds back, so points far outside the field of view would land inside the image and
// undistortion would find a second, meaningless preimage; both are rejected with this test.
// d r_d / d r = q(s) = 1 + 3 k1 s + 5 k2 s^2 + 7 k3 s^3 with s = r^2; q(0) = 1, so it suffices
// that q > 0 at s = r2 and at the critical points of q inside (0, r2).
// Largest r^2 up to which the radial map r -> r (1 + k1 r^2 + k2 r^4 + k3 r^6) still increases:
// the first positive root of q(s) = 1 + 3 k1 s + 5 k2 s^2 + 7 k3 s^3 (s = r^2; q(0) = 1), or
// +infinity when q stays positive. Found by stepping to the first sign change, then bisecting.
double MonotonicRadiusSquaredLimit(const Distortion& d) {
  auto q = [&](double s) { return 1.0 + s * (3.0 * d.k1 + s * (5.0 * d.k2 + s * 7.0 * d.k3)); };
  constexpr double kStep = 1e-2, kMaxS = 400.0;  // r up to 20: about 87 degrees off axis.
  double lo = 0.0;
  for (double hi = kStep; hi <= kMaxS; hi += kStep) {
    if (q(hi) > 0.0) {
      lo = hi;
      continue;
    }
    for (int it = 0; it < 60; ++it) {
      const double mid = 0.5 * (lo + hi);
      (q(mid) > 0.0 ? lo : hi) = mid;
    }
    return lo;
  }
  return std::numeric_limits<double>::infinity();
}

}  // namespace

Eigen::Vector2d Distort(const Distortion& d, const Eigen::Vector2d& n) {
  return Distort(d, n, nullptr);
}

Eigen::Vector2d Distort(const Distortion& d, const Eigen::Vector2d& n, Eigen::Matrix2d* jacobian) {
  const double x = n.x(), y = n.y();
  const double r2 = x * x + y * y;
  const double radial = 1.0 + r2 * (d.k1 + r2 * (d.k2 + r2 * d.k3));
  // d(radial)/d(r2).
  const double dradial = d.k1 + r2 * (2.0 * d.k2 + 3.0 * r2 * d.k3);
  if (jacobian != nullptr) {
    // d r2 / dx = 2x, d r2 / dy = 2y.
    (*jacobian)(0, 0) = radial + x * dradial * 2.0 * x + 2.0 * d.p1 * y + d.p2 * 6.0 * x;
    (*jacobian)(0, 1) = x * dradial * 2.0 * y + 2.0 * d.p1 * x + d.p2 * 2.0 * y;
    (*jacobian)(1, 0) = y * dradial * 2.0 * x + d.p1 * 2.0 * x + 2.0 * d.p2 * y;
    (*jacobian)(1, 1) = radial + y * dradial * 2.0 * y + d.p1 * 6.0 * y + 2.0 * d.p2 * x;
  }
  return {x * radial + 2.0 * d.p1 * x * y + d.p2 * (r2 + 2.0 * x * x),
          y * radial + d.p1 * (r2 + 2.0 * y * y) + 2.0 * d.p2 * x * y};
}

CameraModel::CameraModel(std::string name, const Intrinsics& intrinsics,
                         const Rigid3d& cam_from_world)
    : name_(std::move(name)), intrinsics_(intrinsics) {
  set_cam_from_world(cam_from_world);
  max_monotonic_r2_ = MonotonicRadiusSquaredLimit(intrinsics_.distortion);
}

void CameraModel::set_intrinsics(const Intrinsics& intrinsics) {
  intrinsics_ = intrinsics;
  max_monotonic_r2_ = MonotonicRadiusSquaredLimit(intrinsics_.distortion);
}

void CameraModel::set_cam_from_world(const Rigid3d& cam_from_world) {
  cam_from_world_ = cam_from_world;
  rotation_cam_from_world_ = cam_from_world.RotationMatrix();
  center_in_world_ = -(rotation_cam_from_world_.transpose() * cam_from_world.translation);
}

Eigen::Vector2d CameraModel::PixelFromNormalized(const Eigen::Vector2d& normalized) const {
  const Eigen::Vector2d d = Distort(intrinsics_.distortion, normalized);
  return {intrinsics_.fx * d.x() + intrinsics_.cx, intrinsics_.fy * d.y() + intrinsics_.cy};
}

std::optional<Eigen::Vector2d> CameraModel::NormalizedFromPixel(
    const Eigen::Vector2d& pixel, const UndistortOptions& options) const {
  const Eigen::Vector2d target((pixel.x() - intrinsics_.cx) / intrinsics_.fx,
                               (pixel.y() - intrinsics_.cy) / intrinsics_.fy);
  if (intrinsics_.distortion.IsZero()) return target;
  // Gauss–Newton on Distort(n) = target, starting from the distorted point itself. The
  // tolerance is given in pixels, so scale the residual by the focal length.
  const double tol = options.tolerance_px / std::max(intrinsics_.fx, intrinsics_.fy);
  Eigen::Vector2d n = target;
  for (int it = 0; it < options.max_iterations; ++it) {
    Eigen::Matrix2d jac;
    const Eigen::Vector2d r = Distort(intrinsics_.distortion, n, &jac) - target;
    if (r.norm() < tol) {
      if (!(n.squaredNorm() < max_monotonic_r2_)) {
        return std::nullopt;
      }
      return n;
    }
    const double det = jac.determinant();
    if (!(std::abs(det) > 1e-12)) return std::nullopt;
    n -= jac.inverse() * r;
    if (!n.allFinite()) return std::nullopt;
  }
  const Eigen::Vector2d r = Distort(intrinsics_.distortion, n) - target;
  if (r.norm() < tol && n.squaredNorm() < max_monotonic_r2_) {
    return n;
  }
  return std::nullopt;
}

std::optional<Eigen::Vector2d> CameraModel::ProjectFromCam(
    const Eigen::Vector3d& p, Eigen::Matrix<double, 2, 3>* d_pixel_d_point) const {
  if (!(p.z() > 1e-9)) return std::nullopt;
  const double inv_z = 1.0 / p.z();
  const Eigen::Vector2d n(p.x() * inv_z, p.y() * inv_z);
  // Outside the lens model's domain (beyond the fold of the radial polynomial) the point is
  // outside the field of view, even though the polynomial would map it into the image.
  if (!(n.squaredNorm() < max_monotonic_r2_)) return std::nullopt;
  if (d_pixel_d_point == nullptr) return PixelFromNormalized(n);
  Eigen::Matrix2d d_dist_d_n;
  const Eigen::Vector2d d = Distort(intrinsics_.distortion, n, &d_dist_d_n);
  Eigen::Matrix<double, 2, 3> d_n_d_p;
  d_n_d_p << inv_z, 0.0, -n.x() * inv_z, 0.0, inv_z, -n.y() * inv_z;
  Eigen::Matrix2d d_pix_d_dist = Eigen::Matrix2d::Zero();
  d_pix_d_dist(0, 0) = intrinsics_.fx;
  d_pix_d_dist(1, 1) = intrinsics_.fy;
  *d_pixel_d_point = d_pix_d_dist * d_dist_d_n * d_n_d_p;
  return Eigen::Vector2d(intrinsics_.fx * d.x() + intrinsics_.cx,
                         intrinsics_.fy * d.y() + intrinsics_.cy);
}

std::optional<Eigen::Vector2d> CameraModel::ProjectFromWorld(
    const Eigen::Vector3d& point_in_world,
    Eigen::Matrix<double, 2, 3>* d_pixel_d_point_in_world) const {
  const Eigen::Vector3d point_in_cam =
      rotation_cam_from_world_ * point_in_world + cam_from_world_.translation;
  if (d_pixel_d_point_in_world == nullptr) return ProjectFromCam(point_in_cam);
  Eigen::Matrix<double, 2, 3> d_pix_d_cam;
  auto pixel = ProjectFromCam(point_in_cam, &d_pix_d_cam);
  if (pixel) *d_pixel_d_point_in_world = d_pix_d_cam * rotation_cam_from_world_;
  return pixel;
}

std::optional<Eigen::Vector3d> CameraModel::RayDirectionInWorld(
    const Eigen::Vector2d& pixel) const {
  const auto n = NormalizedFromPixel(pixel);
  if (!n) return std::nullopt;
  return (rotation_cam_from_world_.transpose() * Eigen::Vector3d(n->x(), n->y(), 1.0)).normalized();
}

bool CameraModel::InImage(const Eigen::Vector2d& pixel, double margin_px) const {
  // Pixel centres run from 0 to size-1; the image covers [-0.5, size-0.5].
  return pixel.x() >= -0.5 + margin_px && pixel.y() >= -0.5 + margin_px &&
         pixel.x() <= intrinsics_.width - 0.5 - margin_px &&
         pixel.y() <= intrinsics_.height - 0.5 - margin_px;
}

}  // namespace mocap
