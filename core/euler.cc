// SPDX-License-Identifier: Apache-2.0
// Euler angles: compose and decompose in the six Tait-Bryan orders, and the seed's formula.
#include "core/euler.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <numbers>
#include <string>

namespace mocap {
namespace {

constexpr double kPi = std::numbers::pi;
constexpr double kTwoPi = 2.0 * std::numbers::pi;

// Below this cos(second) the first and third angles cannot be told apart in double precision
// (their atan2 arguments are rounding noise), so the rotation counts as gimbal-locked.
constexpr double kGimbalLockCos = 1e-12;

// The three axes and the parity of the order: s = +1 for the cyclic orders (XYZ, YZX, ZXY),
// where e_i x e_j = e_k, and -1 for the others, where e_i x e_j = -e_k.
struct OrderAxes {
  int i, j, k;
  double s;
};

OrderAxes AxesOf(EulerOrder order) {
  const std::array<int, 3> a = EulerOrderAxes(order);
  return {a[0], a[1], a[2], a[1] == (a[0] + 1) % 3 ? 1.0 : -1.0};
}

// The right-handed rotation by `angle_rad` about coordinate axis `axis`.
Eigen::Matrix3d AxisRotation(int axis, double angle_rad) {
  const double c = std::cos(angle_rad), s = std::sin(angle_rad);
  const int u = (axis + 1) % 3, v = (axis + 2) % 3;
  Eigen::Matrix3d r = Eigen::Matrix3d::Zero();
  r(axis, axis) = 1.0;
  r(u, u) = c;
  r(u, v) = -s;
  r(v, u) = s;
  r(v, v) = c;
  return r;
}

// `angle` plus the multiple of 2 pi that brings it closest to `reference`.
double Unwrap(double angle, double reference) {
  return angle + kTwoPi * std::round((reference - angle) / kTwoPi);
}

double SquaredDistance(const EulerAngles& x, const EulerAngles& y) {
  const double d1 = x.first_rad - y.first_rad, d2 = x.second_rad - y.second_rad,
               d3 = x.third_rad - y.third_rad;
  return d1 * d1 + d2 * d2 + d3 * d3;
}

struct Decomposition {
  EulerAngles angles;
  bool locked = false;
};

// With R = R_i(a) R_j(b) R_k(c), column k of R is cos b R_i(a) e_k + s sin b e_i, whose j and k
// entries are (-s sin a cos b, cos a cos b): a follows by atan2 whenever cos b is not rounding
// noise. Then M = R_i(a)^T R = R_j(b) R_k(c) holds b in column k (M_ik = s sin b,
// M_kk = cos b) and c in row j (M_ji = s sin c, M_jj = cos c), all well-conditioned, so the
// three angles reproduce R to rounding even when a itself is ill-conditioned (Day 2012).
Decomposition Decompose(const Eigen::Matrix3d& R, EulerOrder order) {
  const auto [i, j, k, s] = AxesOf(order);
  Decomposition out;
  const double cos_b = std::hypot(R(i, i), R(i, j));
  double a;
  if (cos_b > kGimbalLockCos) {
    a = std::atan2(-s * R(j, k), R(k, k));
  } else {
    // Locked: choose c = 0, so R = R_i(a) R_j(b) and column j of R is R_i(a) e_j
    // = cos a e_j + s sin a e_k; a then carries the whole rotation about the locked axis.
    a = std::atan2(s * R(k, j), R(j, j));
    out.locked = true;
  }
  const Eigen::Matrix3d M = AxisRotation(i, a).transpose() * R;
  out.angles.first_rad = a;
  out.angles.second_rad = std::atan2(s * M(i, k), M(k, k));
  out.angles.third_rad = std::atan2(s * M(j, i), M(j, j));
  return out;
}

}  // namespace

std::string_view EulerOrderName(EulerOrder order) {
  switch (order) {
    case EulerOrder::kXYZ:
      return "XYZ";
    case EulerOrder::kXZY:
      return "XZY";
    case EulerOrder::kYXZ:
      return "YXZ";
    case EulerOrder::kYZX:
      return "YZX";
    case EulerOrder::kZXY:
      return "ZXY";
    case EulerOrder::kZYX:
      return "ZYX";
  }
  return "XYZ";
}

StatusOr<EulerOrder> ParseEulerOrder(std::string_view text) {
  std::string upper(text);
  std::transform(upper.begin(), upper.end(), upper.begin(),
                 [](unsigned char c) { return static_cast<char>(std::toupper(c)); });
  for (EulerOrder order : kAllEulerOrders) {
    if (upper == EulerOrderName(order)) return order;
  }
  std::string message = "unknown Euler order '";
  message.append(text).append("': expected one of XYZ, XZY, YXZ, YZX, ZXY, ZYX");
  return Status::Error(message);
}

std::array<int, 3> EulerOrderAxes(EulerOrder order) {
  switch (order) {
    case EulerOrder::kXYZ:
      return {0, 1, 2};
    case EulerOrder::kXZY:
      return {0, 2, 1};
    case EulerOrder::kYXZ:
      return {1, 0, 2};
    case EulerOrder::kYZX:
      return {1, 2, 0};
    case EulerOrder::kZXY:
      return {2, 0, 1};
    case EulerOrder::kZYX:
      return {2, 1, 0};
  }
  return {0, 1, 2};
}

Eigen::Matrix3d ComposeRotation(const EulerAngles& angles, EulerOrder order) {
  const std::array<int, 3> axes = EulerOrderAxes(order);
  return AxisRotation(axes[0], angles.first_rad) * AxisRotation(axes[1], angles.second_rad) *
         AxisRotation(axes[2], angles.third_rad);
}

EulerAngles DecomposeRotation(const Eigen::Matrix3d& R, EulerOrder order) {
  return Decompose(R, order).angles;
}

EulerAngles DecomposeRotation(const Eigen::Matrix3d& R, EulerOrder order,
                              const EulerAngles& previous) {
  const Decomposition primary = Decompose(R, order);
  const EulerAngles& p = primary.angles;
  if (primary.locked) {
    // R_j(+-pi/2) R_k(c) = R_i(+-s c) R_j(+-pi/2), so only a + sigma c is defined, with
    // sigma = s * sign(sin b). Keep that sum and spread its change from `previous` evenly:
    // the smallest step (in the sum of squares) that still gives R.
    const double sigma = AxesOf(order).s * (std::sin(p.second_rad) >= 0.0 ? 1.0 : -1.0);
    const double sum = p.first_rad + sigma * p.third_rad;
    const double change =
        std::remainder(sum - (previous.first_rad + sigma * previous.third_rad), kTwoPi);
    return {previous.first_rad + 0.5 * change, Unwrap(p.second_rad, previous.second_rad),
            previous.third_rad + sigma * 0.5 * change};
  }
  // R_i(a + pi) R_j(pi - b) R_k(c + pi) = R_i(a) R_j(b) R_k(c): R_i(pi) R_j(pi - b)
  // = R_j(b - pi) R_i(pi) and R_i(pi) R_k(pi) = R_j(pi).
  const EulerAngles twin{p.first_rad + kPi, kPi - p.second_rad, p.third_rad + kPi};
  EulerAngles best;
  double best_distance = 0.0;
  bool first = true;
  for (const EulerAngles& candidate : {p, twin}) {
    const EulerAngles unwrapped{Unwrap(candidate.first_rad, previous.first_rad),
                                Unwrap(candidate.second_rad, previous.second_rad),
                                Unwrap(candidate.third_rad, previous.third_rad)};
    const double distance = SquaredDistance(unwrapped, previous);
    if (first || distance < best_distance) {
      best = unwrapped;
      best_distance = distance;
      first = false;
    }
  }
  return best;
}

SeedEulerAngles SeedEulerXyz(const Eigen::Matrix3d& R) {
  const double xx = R(0, 0), xy = R(0, 1), xz = R(0, 2), yz = R(1, 2), zz = R(2, 2);
  SeedEulerAngles out;
  // Z = atan(xy / xx), literally: atan keeps Z in [-90, 90] deg, so for xx < 0 the quadrant
  // is lost (Z is 180 deg off). xx = 0 with xy != 0 divides to +-inf and atan gives +-90 deg
  // (the sign of the infinity follows the signs of xy and of the zero). xx = xy = 0 (exact
  // gimbal lock) is 0 / 0: the formula has no value and Z is reported as 0.
  if (xx == 0.0 && xy == 0.0) {
    out.undefined = true;
  } else {
    out.z_rad = std::atan(xy / xx);
  }
  // Y = -asin(xz). A matrix that is a rotation up to rounding can have |xz| a hair above 1,
  // where asin is undefined: clamp.
  double sin_y = xz;
  if (std::abs(sin_y) > 1.0) {
    sin_y = std::copysign(1.0, sin_y);
    out.clamped = true;
  }
  out.y_rad = -std::asin(sin_y);
  // X = asin(yz / cos Y). Near gimbal lock cos Y is small and inaccurate (asin near +-1), so
  // the ratio can exceed 1 by rounding: clamp to +-1 (X = +-90 deg). At the lock itself
  // cos Y is cos(pi / 2) = 6e-17 rather than 0, so the ratio is huge (or +-inf) and is clamped
  // too; yz = cos Y = 0 (0 / 0) cannot arise from asin's result but is guarded all the same.
  const double cos_y = std::cos(out.y_rad);
  if (yz == 0.0 && cos_y == 0.0) {
    out.undefined = true;
    return out;
  }
  double sin_x = yz / cos_y;
  if (std::abs(sin_x) > 1.0) {
    sin_x = std::copysign(1.0, sin_x);
    out.clamped = true;
  }
  out.x_rad = std::asin(sin_x);
  if (zz < 0.0) out.x_rad = kPi - out.x_rad;
  return out;
}

Eigen::Matrix3d ComposeSeedEulerXyz(const SeedEulerAngles& angles) {
  return ComposeRotation({-angles.x_rad, -angles.y_rad, -angles.z_rad}, EulerOrder::kXYZ);
}

}  // namespace mocap
