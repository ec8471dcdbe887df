// SPDX-License-Identifier: Apache-2.0
// Euler angles: the six Tait-Bryan orders of BVH (compose, robust decompose, continuity across
// frames) and the seed's equation (4-1) exactly, with the standard decomposition it matches.
#pragma once

#include <array>
#include <string_view>

#include <Eigen/Core>

#include "core/status.h"

namespace mocap {

// A Tait-Bryan order "abc" means R = R_a(first) * R_b(second) * R_c(third), where R_x(t) is
// the right-handed rotation by t about axis x (counter-clockwise seen from the positive side
// of the axis looking at the origin) and R acts on column vectors: v_parent = R * v_child.
// Read right to left these are rotations about the child's (moving) axes, which is how BVH
// applies its channels: a joint with "CHANNELS 3 Zrotation Xrotation Yrotation" has order
// kZXY, its first value is the angle about Z, and its rotation is Rz(z) * Rx(x) * Ry(y).
enum class EulerOrder { kXYZ, kXZY, kYXZ, kYZX, kZXY, kZYX };

inline constexpr std::array<EulerOrder, 6> kAllEulerOrders = {EulerOrder::kXYZ, EulerOrder::kXZY,
                                                              EulerOrder::kYXZ, EulerOrder::kYZX,
                                                              EulerOrder::kZXY, EulerOrder::kZYX};

// "XYZ", "ZXY", ...
std::string_view EulerOrderName(EulerOrder order);

// Parses "ZXY" (any case) into an order; the error names the text and the six valid names.
StatusOr<EulerOrder> ParseEulerOrder(std::string_view text);

// The axes of the order, first to third (0 = X, 1 = Y, 2 = Z).
std::array<int, 3> EulerOrderAxes(EulerOrder order);

// Angles in radians about the order's axes, in the order's sequence (for kZXY: first = about
// Z, second = about X, third = about Y).
struct EulerAngles {
  double first_rad = 0.0;
  double second_rad = 0.0;
  double third_rad = 0.0;
};

// R_a(first) * R_b(second) * R_c(third) for order "abc".
Eigen::Matrix3d ComposeRotation(const EulerAngles& angles, EulerOrder order);

// Angles with ComposeRotation(angles, order) == R (R must be a rotation: orthonormal, det +1).
// first and third lie in (-pi, pi], second in [-pi/2, pi/2] (up to rounding at the ends).
// Accurate everywhere: the first angle comes from the well-conditioned pair of R's entries
// and the other two from R with the first rotation taken out (the method of M. Day,
// "Extracting Euler Angles from a Rotation Matrix", Insomniac Games, 2012, generalised to all
// six orders), so compose(decompose(R)) reproduces R to rounding even a hair from gimbal
// lock, where the first and third angles are individually ill-conditioned.
// At gimbal lock (second = +-pi/2, i.e. cos(second) below 1e-12) only first +- third is
// defined; the third angle is 0 (to rounding) and the whole rotation about the locked axis
// goes into the first, so the answer is valid and depends continuously on R within the locked
// set.
EulerAngles DecomposeRotation(const Eigen::Matrix3d& R, EulerOrder order);

// As above, but of the equivalent angle sets (the twin (first + pi, pi - second, third + pi)
// and every angle shifted by multiples of 2 pi) the one closest to `previous` (the previous
// frame's answer) in the sum of squared differences, so animation curves do not jump by
// 2 pi or flip to the twin. Angles are therefore not confined to (-pi, pi]. At gimbal lock the
// defined combination first +- third is split so that the change from `previous` is as small
// as possible (half to each angle) instead of putting it all into the first angle.
EulerAngles DecomposeRotation(const Eigen::Matrix3d& R, EulerOrder order,
                              const EulerAngles& previous);

// --- The seed's formula (seed-method.md, "Skeleton model"; the paper's equation (4-1)). ---
//
// The seed states its convention as "XYZ order; left-handed coordinates; positive rotation is
// clockwise seen from the positive side of the axis" and, with
// R = [[xx, xy, xz], [yx, yy, yz], [zx, zy, zz]] (row-major, xy = R(0, 1)), gives
//   Z = atan(xy / xx);  Y = -asin(xz);  X = asin(yz / cos Y), and X = 180 deg - X if zz < 0.
// In our right-handed frame with column vectors this is (verified numerically in
// tests/core/euler_test.cc) the standard XYZ decomposition with every angle negated:
//   R = Rx(-X) * Ry(-Y) * Rz(-Z), i.e. (X, Y, Z) = -DecomposeRotation(R, kXYZ),
// equivalently R^T = Rz(Z) * Ry(Y) * Rx(X), i.e. (Z, Y, X) = DecomposeRotation(R^T, kZYX).
// Negating an angle is exactly "positive is clockwise seen from the positive side": Rx(-X)
// with X > 0 turns +y towards -z. Read with row vectors (v' = v * R, the usual convention
// of left-handed graphics APIs) the same matrix is R^T acting on columns, which is the second
// form, with ordinary counter-clockwise angles applied X first, then Y, then Z.
// Where the seed and the standard decomposition differ:
// - The quadrant of Z: atan, not atan2, keeps Z in (-90, 90) deg. When xx < 0 (|Z| > 90 deg)
//   the seed's Z is off by 180 deg and its (X, Y, Z) describe R * Rz(pi), not R.
// - zz < 0 (|X| > 90 deg): the 180 deg - X branch recovers X correctly, but in (90, 270) deg
//   rather than (-180, -90]: the same rotation, the angle 360 deg apart.
// - Near gimbal lock (|Y| -> 90 deg): asin(xz) loses accuracy as 1/cos Y and X divides by
//   cos Y, so the rotation error grows as eps / cos^2 Y (measured: 1e-5 rad at 1e-5 rad from
//   the lock, 1e-3 rad at 1e-6), and within about 1e-8 rad of it xz rounds to +-1 and X, Z
//   are meaningless (errors of 90 deg). The standard decomposition stays at 5e-16 rad.
// - Near |X| = 90 deg (zz -> 0): asin(yz / cos Y) near +-1 loses half the digits, an error
//   growing as eps / (90 deg - |X|) up to about 5e-8 rad (standard: rounding).
struct SeedEulerAngles {
  double x_rad = 0.0;
  double y_rad = 0.0;
  double z_rad = 0.0;
  // The formula divided 0 by 0 (exact gimbal lock: xx = xy = 0, or cos Y = 0 with yz = 0),
  // so it gives no value for Z or X; that angle is returned as 0.
  bool undefined = false;
  // |yz / cos Y| exceeded 1 (rounding near gimbal lock, or cos Y = 0) and was clamped to +-1.
  bool clamped = false;
};

// The seed's formula, literally (atan of the ratio, not atan2). Where it is undefined or out
// of asin's domain see SeedEulerAngles.
SeedEulerAngles SeedEulerXyz(const Eigen::Matrix3d& R);

// The rotation the seed's angles describe in our frame: Rx(-X) * Ry(-Y) * Rz(-Z).
Eigen::Matrix3d ComposeSeedEulerXyz(const SeedEulerAngles& angles);

}  // namespace mocap
