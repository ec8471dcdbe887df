// SPDX-License-Identifier: Apache-2.0
// Rigid transform target_from_source: x_target = rotation * x_source + translation (mm).
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace mocap {

struct Rigid3d {
  Eigen::Quaterniond rotation = Eigen::Quaterniond::Identity();
  Eigen::Vector3d translation = Eigen::Vector3d::Zero();

  Rigid3d() = default;
  Rigid3d(const Eigen::Quaterniond& r, const Eigen::Vector3d& t) : rotation(r.normalized()), translation(t) {}

  Eigen::Vector3d operator*(const Eigen::Vector3d& x) const { return rotation * x + translation; }
  // Composition: (a_from_b * b_from_c) maps c to a.
  Rigid3d operator*(const Rigid3d& b_from_c) const {
    return Rigid3d(rotation * b_from_c.rotation, rotation * b_from_c.translation + translation);
  }
  Rigid3d Inverse() const {
    const Eigen::Quaterniond inv = rotation.conjugate();
    return Rigid3d(inv, -(inv * translation));
  }
  Eigen::Matrix3d RotationMatrix() const { return rotation.toRotationMatrix(); }
};

// Rotation vector (axis * angle, radians; OpenCV's Rodrigues form) to and from quaternion.
Eigen::Quaterniond QuaternionFromRotationVector(const Eigen::Vector3d& rotation_vector);
Eigen::Vector3d RotationVectorFromQuaternion(const Eigen::Quaterniond& q);

}  // namespace mocap
