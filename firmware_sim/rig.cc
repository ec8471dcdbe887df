// SPDX-License-Identifier: Apache-2.0
// MakeRig: ring placement, look-at orientation, seeded intrinsics and distortion.
#include "firmware_sim/rig.h"

#include <cmath>
#include <string>

#include "firmware_sim/random.h"

namespace mocap::sim {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr uint64_t kRigStream = 0x5249470000000000ull;  // "RIG"

// cam_from_world for a camera at `center` looking at `target`, OpenCV axes (x right, y down,
// z forward), rolled by `roll_rad` about the optical axis.
Rigid3d LookAt(const Eigen::Vector3d& center, const Eigen::Vector3d& target, double roll_rad) {
  const Eigen::Vector3d z = (target - center).normalized();
  const Eigen::Vector3d x = z.cross(Eigen::Vector3d::UnitZ()).normalized();
  const Eigen::Vector3d y = z.cross(x);
  Eigen::Matrix3d cam_from_world_rotation;
  cam_from_world_rotation.row(0) = x.transpose();
  cam_from_world_rotation.row(1) = y.transpose();
  cam_from_world_rotation.row(2) = z.transpose();
  const Eigen::Matrix3d roll =
      Eigen::AngleAxisd(roll_rad, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  const Eigen::Matrix3d rotation = roll * cam_from_world_rotation;
  return Rigid3d(Eigen::Quaterniond(rotation), -(rotation * center));
}

}  // namespace

Status RigOptions::Check() const {
  if (num_cameras < 2 || num_cameras > 64) {
    return Status::Error("rig: num_cameras must be in 2..64, got " + std::to_string(num_cameras));
  }
  if (width < 64 || height < 64 || width > 16384 || height > 16384) {
    return Status::Error("rig: width and height must be in 64..16384 px");
  }
  if (!(ring_radius_mm > 500.0 && ring_radius_mm < 50000.0)) {
    return Status::Error("rig: ring_radius_mm must be in (500, 50000)");
  }
  if (!(mount_height_mm > 0.0 && mount_height_mm < 20000.0)) {
    return Status::Error("rig: mount_height_mm must be in (0, 20000)");
  }
  if (!(aim_height_mm >= 0.0 && aim_height_mm < 20000.0)) {
    return Status::Error("rig: aim_height_mm must be in [0, 20000)");
  }
  if (!(focal_px > 50.0 && focal_px < 100000.0))
    return Status::Error("rig: focal_px must be in (50, 1e5)");
  if (!(position_jitter_mm >= 0.0 && position_jitter_mm < 500.0)) {
    return Status::Error("rig: position_jitter_mm must be in [0, 500)");
  }
  if (!(aim_jitter_mm >= 0.0 && aim_jitter_mm < 500.0))
    return Status::Error("rig: aim_jitter_mm must be in [0, 500)");
  if (!(roll_jitter_deg >= 0.0 && roll_jitter_deg < 45.0)) {
    return Status::Error("rig: roll_jitter_deg must be in [0, 45)");
  }
  if (!(std::abs(k1) < 1.0 && std::abs(k2) < 1.0))
    return Status::Error("rig: |k1| and |k2| must be < 1");
  return Status::Ok();
}

std::vector<CameraModel> MakeRig(const RigOptions& options) {
  std::vector<CameraModel> cameras;
  if (!options.Check().ok()) return cameras;
  cameras.reserve(static_cast<size_t>(options.num_cameras));
  for (int i = 0; i < options.num_cameras; ++i) {
    SplitMix64 rng(HashKeys({options.seed, kRigStream, static_cast<uint64_t>(i)}));
    const double azimuth = 2.0 * kPi * i / options.num_cameras + kPi / options.num_cameras;
    const Eigen::Vector3d jitter(rng.Uniform(-1, 1), rng.Uniform(-1, 1), rng.Uniform(-1, 1));
    const Eigen::Vector3d center =
        Eigen::Vector3d(options.ring_radius_mm * std::cos(azimuth),
                        options.ring_radius_mm * std::sin(azimuth), options.mount_height_mm) +
        options.position_jitter_mm * jitter;
    const Eigen::Vector3d aim_jitter(rng.Uniform(-1, 1), rng.Uniform(-1, 1), rng.Uniform(-1, 1));
    const Eigen::Vector3d target =
        Eigen::Vector3d(0, 0, options.aim_height_mm) + options.aim_jitter_mm * aim_jitter;
    const double roll = options.roll_jitter_deg * kPi / 180.0 * rng.Uniform(-1, 1);

    Intrinsics intrinsics;
    intrinsics.width = options.width;
    intrinsics.height = options.height;
    intrinsics.fx = options.focal_px * (1.0 + 0.02 * rng.Uniform(-1, 1));
    intrinsics.fy = intrinsics.fx * (1.0 + 0.001 * rng.Uniform(-1, 1));  // Near-square pixels.
    intrinsics.cx = 0.5 * (options.width - 1) + 3.0 * rng.Uniform(-1, 1);
    intrinsics.cy = 0.5 * (options.height - 1) + 3.0 * rng.Uniform(-1, 1);
    intrinsics.distortion.k1 = options.k1 * (1.0 + 0.1 * rng.Uniform(-1, 1));
    intrinsics.distortion.k2 = options.k2 * (1.0 + 0.2 * rng.Uniform(-1, 1));
    intrinsics.distortion.p1 = 4e-4 * rng.Uniform(-1, 1);
    intrinsics.distortion.p2 = 4e-4 * rng.Uniform(-1, 1);
    intrinsics.distortion.k3 = 4e-3 * rng.Uniform(-1, 1);
    cameras.emplace_back("cam_" + std::to_string(i), intrinsics, LookAt(center, target, roll));
  }
  return cameras;
}

}  // namespace mocap::sim
