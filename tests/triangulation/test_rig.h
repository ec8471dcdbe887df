// SPDX-License-Identifier: Apache-2.0
// A synthetic ring of cameras for triangulation tests, built independently of firmware_sim.
#pragma once

#include <cmath>
#include <numbers>
#include <string>
#include <vector>

#include "core/camera.h"

namespace mocap::triangulation::testing {

// A camera at `center` looking at `target`, world Z up, OpenCV camera axes.
inline CameraModel LookAtCamera(const std::string& name, const Eigen::Vector3d& center,
                                const Eigen::Vector3d& target, const Intrinsics& intrinsics) {
  const Eigen::Vector3d z = (target - center).normalized();
  const Eigen::Vector3d x = z.cross(Eigen::Vector3d::UnitZ()).normalized();
  const Eigen::Vector3d y = z.cross(x);
  Eigen::Matrix3d world_from_cam;
  world_from_cam << x, y, z;
  const Eigen::Matrix3d cam_from_world = world_from_cam.transpose();
  return CameraModel(name, intrinsics,
                     Rigid3d(Eigen::Quaterniond(cam_from_world), -(cam_from_world * center)));
}

inline Intrinsics WideLens() {
  Intrinsics in;
  in.width = 2048;
  in.height = 1088;
  in.fx = in.fy = 1300.0;
  in.cx = 1023.5 + 3.0;
  in.cy = 543.5 - 2.0;
  in.distortion = {-0.2, 0.07, 4e-4, -3e-4, -0.01};
  return in;
}

inline std::vector<CameraModel> RingRig(int n, double radius_mm = 4000, double height_mm = 2500) {
  std::vector<CameraModel> cameras;
  for (int i = 0; i < n; ++i) {
    const double angle = 2.0 * std::numbers::pi * i / n;
    const Eigen::Vector3d center(radius_mm * std::cos(angle), radius_mm * std::sin(angle),
                                 height_mm);
    cameras.push_back(
        LookAtCamera("cam_" + std::to_string(i), center, Eigen::Vector3d(0, 0, 900), WideLens()));
  }
  return cameras;
}

}  // namespace mocap::triangulation::testing
