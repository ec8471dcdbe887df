// SPDX-License-Identifier: Apache-2.0
// Rotation-vector conversions for Rigid3d.
#include "core/rigid3d.h"

#include <cmath>

namespace mocap {

Eigen::Quaterniond QuaternionFromRotationVector(const Eigen::Vector3d& rotation_vector) {
  const double angle = rotation_vector.norm();
  if (angle < 1e-12) return Eigen::Quaterniond::Identity();
  return Eigen::Quaterniond(Eigen::AngleAxisd(angle, rotation_vector / angle));
}

Eigen::Vector3d RotationVectorFromQuaternion(const Eigen::Quaterniond& q) {
  const Eigen::AngleAxisd aa(q.normalized());
  return aa.axis() * aa.angle();
}

}  // namespace mocap
