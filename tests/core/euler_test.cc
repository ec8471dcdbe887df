// SPDX-License-Identifier: Apache-2.0
// Property tests of the Euler-angle conventions: every BVH order against rotations built
// independently with Eigen::AngleAxis, gimbal lock and continuity, and the seed's formula
// against the standard decomposition (where they agree, where and how much they differ).
#include "core/euler.h"

#include <cmath>
#include <cstdio>
#include <numbers>
#include <random>
#include <string>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <Eigen/Geometry>

namespace mocap {
namespace {

using ::testing::HasSubstr;

constexpr double kPi = std::numbers::pi;

// R_a(first) R_b(second) R_c(third) from the letters of the order's name, with Eigen's own
// axis-angle rotations (independent of the code under test).
Eigen::Matrix3d Reference(EulerOrder order, double first, double second, double third) {
  const std::string_view name = EulerOrderName(order);
  auto axis = [](char letter) -> Eigen::Vector3d { return Eigen::Vector3d::Unit(letter - 'X'); };
  return (Eigen::AngleAxisd(first, axis(name[0])) * Eigen::AngleAxisd(second, axis(name[1])) *
          Eigen::AngleAxisd(third, axis(name[2])))
      .toRotationMatrix();
}

Eigen::Matrix3d RandomRotation(std::mt19937& rng) {
  std::normal_distribution<double> normal;
  Eigen::Quaterniond q(normal(rng), normal(rng), normal(rng), normal(rng));
  return q.normalized().toRotationMatrix();
}

double MaxAbsDiff(const Eigen::Matrix3d& a, const Eigen::Matrix3d& b) {
  return (a - b).cwiseAbs().maxCoeff();
}

// The angle of the rotation taking a to b (accurate for small angles too).
double RotationErrorRad(const Eigen::Matrix3d& a, const Eigen::Matrix3d& b) {
  return Eigen::AngleAxisd(Eigen::Quaterniond(a.transpose() * b).normalized()).angle();
}

// x - y reduced to [-pi, pi].
double AngleDiff(double x, double y) { return std::remainder(x - y, 2.0 * kPi); }

TEST(EulerOrder, NamesParseAndFormat) {
  for (EulerOrder order : kAllEulerOrders) {
    const StatusOr<EulerOrder> parsed = ParseEulerOrder(EulerOrderName(order));
    ASSERT_TRUE(parsed.ok()) << parsed.message();
    EXPECT_EQ(*parsed, order);
    const std::array<int, 3> axes = EulerOrderAxes(order);
    for (int n = 0; n < 3; ++n) EXPECT_EQ(EulerOrderName(order)[n], 'X' + axes[n]);
  }
  const StatusOr<EulerOrder> lower = ParseEulerOrder("zxy");
  ASSERT_TRUE(lower.ok());
  EXPECT_EQ(*lower, EulerOrder::kZXY);
  const StatusOr<EulerOrder> bad = ParseEulerOrder("XXY");
  ASSERT_FALSE(bad.ok());
  EXPECT_THAT(bad.message(), HasSubstr("'XXY'"));
  EXPECT_THAT(bad.message(), HasSubstr("ZXY"));
}

TEST(EulerCompose, IsTheProductOfAxisRotationsInTheOrder) {
  std::mt19937 rng(1);
  std::uniform_real_distribution<double> angle(-4.0, 4.0);
  for (EulerOrder order : kAllEulerOrders) {
    for (int n = 0; n < 1000; ++n) {
      const double a = angle(rng), b = angle(rng), c = angle(rng);
      EXPECT_LT(MaxAbsDiff(ComposeRotation({a, b, c}, order), Reference(order, a, b, c)), 1e-14)
          << EulerOrderName(order);
    }
  }
  // The convention spelled out: a positive angle is counter-clockwise seen from the axis tip,
  // and the third rotation is applied first to a vector of the child frame.
  const Eigen::Matrix3d r = ComposeRotation({kPi / 2, kPi / 2, 0.0}, EulerOrder::kZXY);
  // Rx(90) takes y to z, then Rz(90) leaves z alone; Rx(90) takes z to -y, Rz(90) -y to x.
  EXPECT_LT((r * Eigen::Vector3d::UnitY() - Eigen::Vector3d::UnitZ()).norm(), 1e-15);
  EXPECT_LT((r * Eigen::Vector3d::UnitZ() - Eigen::Vector3d::UnitX()).norm(), 1e-15);
}

TEST(EulerDecompose, EveryOrderRoundTripsRandomRotations) {
  std::mt19937 rng(2);
  for (EulerOrder order : kAllEulerOrders) {
    double worst = 0.0;
    for (int n = 0; n < 20000; ++n) {
      const Eigen::Matrix3d r = RandomRotation(rng);
      const EulerAngles e = DecomposeRotation(r, order);
      worst =
          std::max(worst, MaxAbsDiff(Reference(order, e.first_rad, e.second_rad, e.third_rad), r));
      ASSERT_LE(std::abs(e.first_rad), kPi);
      ASSERT_LE(std::abs(e.third_rad), kPi);
      ASSERT_LE(std::abs(e.second_rad), kPi / 2 + 1e-12);
    }
    EXPECT_LT(worst, 1e-12) << EulerOrderName(order);
  }
}

TEST(EulerDecompose, RecoversTheAnglesInsideTheirRange) {
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> outer(-kPi + 1e-6, kPi - 1e-6), middle(-1.5, 1.5);
  for (EulerOrder order : kAllEulerOrders) {
    for (int n = 0; n < 5000; ++n) {
      const double a = outer(rng), b = middle(rng), c = outer(rng);
      const EulerAngles e = DecomposeRotation(Reference(order, a, b, c), order);
      ASSERT_NEAR(e.first_rad, a, 1e-12) << EulerOrderName(order);
      ASSERT_NEAR(e.second_rad, b, 1e-12) << EulerOrderName(order);
      ASSERT_NEAR(e.third_rad, c, 1e-12) << EulerOrderName(order);
    }
  }
}

TEST(EulerDecompose, ExactAndNearGimbalLockStayValid) {
  std::mt19937 rng(4);
  std::uniform_real_distribution<double> outer(-kPi, kPi);
  for (EulerOrder order : kAllEulerOrders) {
    for (double sign : {1.0, -1.0}) {
      for (int n = 0; n < 500; ++n) {
        const double a = outer(rng), c = outer(rng);
        // Exactly at the lock: valid, the third angle 0, the rotation in the first.
        const Eigen::Matrix3d locked = Reference(order, a, sign * kPi / 2, c);
        const EulerAngles e = DecomposeRotation(locked, order);
        EXPECT_LT(MaxAbsDiff(ComposeRotation(e, order), locked), 1e-12) << EulerOrderName(order);
        EXPECT_LT(std::abs(e.third_rad), 1e-12);
        EXPECT_NEAR(e.second_rad, sign * kPi / 2, 1e-8);
        // A hair away from it (cos(second) from 1e-3 down to 1e-15): still exact.
        for (double delta = 1e-3; delta > 1e-16; delta *= 0.01) {
          const Eigen::Matrix3d near = Reference(order, a, sign * (kPi / 2 - delta), c);
          EXPECT_LT(MaxAbsDiff(ComposeRotation(DecomposeRotation(near, order), order), near), 1e-12)
              << EulerOrderName(order) << " delta " << delta;
        }
      }
    }
  }
}

TEST(EulerDecompose, TheTwinIsTheSameRotation) {
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> angle(-kPi, kPi);
  for (EulerOrder order : kAllEulerOrders) {
    for (int n = 0; n < 1000; ++n) {
      const double a = angle(rng), b = angle(rng), c = angle(rng);
      EXPECT_LT(MaxAbsDiff(Reference(order, a + kPi, kPi - b, c + kPi), Reference(order, a, b, c)),
                1e-14);
    }
  }
}

TEST(EulerDecomposeWithHint, RecoversUnwrappedAnglesAndTheTwinNearThePrevious) {
  std::mt19937 rng(6);
  std::uniform_real_distribution<double> wide(-3 * kPi, 3 * kPi), noise(-0.2, 0.2);
  for (EulerOrder order : kAllEulerOrders) {
    int checked = 0;
    while (checked < 5000) {
      const EulerAngles truth{wide(rng), wide(rng), wide(rng)};
      if (std::abs(std::cos(truth.second_rad)) < 0.3) continue;  // Away from the lock.
      ++checked;
      const EulerAngles hint{truth.first_rad + noise(rng), truth.second_rad + noise(rng),
                             truth.third_rad + noise(rng)};
      const EulerAngles e = DecomposeRotation(
          Reference(order, truth.first_rad, truth.second_rad, truth.third_rad), order, hint);
      ASSERT_NEAR(e.first_rad, truth.first_rad, 1e-11) << EulerOrderName(order);
      ASSERT_NEAR(e.second_rad, truth.second_rad, 1e-11) << EulerOrderName(order);
      ASSERT_NEAR(e.third_rad, truth.third_rad, 1e-11) << EulerOrderName(order);
    }
  }
}

// A smooth motion whose middle angle sweeps through +90 deg (exactly at the middle sample):
// with the hint the curves stay continuous and end on the true angles; without it they jump.
TEST(EulerDecomposeWithHint, CurvesStayContinuousThroughGimbalLock) {
  constexpr int kSamples = 201;
  for (EulerOrder order : kAllEulerOrders) {
    for (double c_rate : {1.5, -1.5}) {
      EulerAngles previous;
      double max_step = 0.0, max_step_unhinted = 0.0, max_error = 0.0;
      EulerAngles previous_unhinted;
      for (int n = 0; n < kSamples; ++n) {
        const double t = static_cast<double>(n) / (kSamples - 1);
        const EulerAngles truth{0.3 + 2.0 * t, kPi / 2 + 0.4 * (t - 0.5), -0.2 + c_rate * t};
        const Eigen::Matrix3d r =
            Reference(order, truth.first_rad, truth.second_rad, truth.third_rad);
        const EulerAngles e =
            n == 0 ? DecomposeRotation(r, order) : DecomposeRotation(r, order, previous);
        const EulerAngles u = DecomposeRotation(r, order);
        max_error = std::max(max_error, MaxAbsDiff(ComposeRotation(e, order), r));
        if (n > 0) {
          for (double step : {e.first_rad - previous.first_rad, e.second_rad - previous.second_rad,
                              e.third_rad - previous.third_rad}) {
            max_step = std::max(max_step, std::abs(step));
          }
          for (double step : {u.first_rad - previous_unhinted.first_rad,
                              u.third_rad - previous_unhinted.third_rad}) {
            max_step_unhinted = std::max(max_step_unhinted, std::abs(step));
          }
        }
        previous = e;
        previous_unhinted = u;
        if (n == kSamples - 1) {
          EXPECT_NEAR(e.first_rad, truth.first_rad, 1e-9) << EulerOrderName(order);
          EXPECT_NEAR(e.second_rad, truth.second_rad, 1e-9) << EulerOrderName(order);
          EXPECT_NEAR(e.third_rad, truth.third_rad, 1e-9) << EulerOrderName(order);
        }
      }
      EXPECT_LT(max_error, 1e-12) << EulerOrderName(order);
      // True steps are at most 0.015 rad per sample; the locked sample may split the
      // locked sum differently from the truth by about one step.
      EXPECT_LT(max_step, 0.04) << EulerOrderName(order) << " c_rate " << c_rate;
      EXPECT_GT(max_step_unhinted, 2.0) << "without the hint the angles jump at the lock";
    }
  }
}

// --- The seed's formula. ---

// The seed's angles negated are the standard XYZ angles: R = Rx(-X) Ry(-Y) Rz(-Z), built
// here with AngleAxis, independently of ComposeSeedEulerXyz.
Eigen::Matrix3d SeedRotation(const SeedEulerAngles& s) {
  return (Eigen::AngleAxisd(-s.x_rad, Eigen::Vector3d::UnitX()) *
          Eigen::AngleAxisd(-s.y_rad, Eigen::Vector3d::UnitY()) *
          Eigen::AngleAxisd(-s.z_rad, Eigen::Vector3d::UnitZ()))
      .toRotationMatrix();
}

// Inside the seed's domain (xx > 0, i.e. |Z| < 90 deg) and clear of gimbal lock, the seed's
// angles are the negated standard XYZ angles: to rounding where |zz| is not small, and to
// about sqrt(eps) where X is near +-90 deg (asin near +-1 there, see XNear90Degrees...).
TEST(SeedEuler, IsTheNegatedStandardXyzInsideItsDomain) {
  std::mt19937 rng(7);
  int inside = 0, zz_negative = 0;
  double worst_angle = 0.0, worst_matrix = 0.0, worst_angle_clear = 0.0;
  for (int n = 0; n < 100000; ++n) {
    const Eigen::Matrix3d r = RandomRotation(rng);
    if (!(r(0, 0) > 0.0)) continue;  // |Z| < 90 deg.
    const SeedEulerAngles s = SeedEulerXyz(r);
    if (std::abs(s.y_rad) > 80.0 * kPi / 180.0) continue;  // Clear of the lock.
    ++inside;
    if (r(2, 2) < 0.0) ++zz_negative;
    ASSERT_FALSE(s.undefined);
    ASSERT_FALSE(s.clamped);
    const EulerAngles xyz = DecomposeRotation(r, EulerOrder::kXYZ);
    const EulerAngles zyx_of_transpose = DecomposeRotation(r.transpose(), EulerOrder::kZYX);
    double worst_here = 0.0;
    for (double d :
         {AngleDiff(s.x_rad, -xyz.first_rad), AngleDiff(s.y_rad, -xyz.second_rad),
          AngleDiff(s.z_rad, -xyz.third_rad), AngleDiff(s.z_rad, zyx_of_transpose.first_rad),
          AngleDiff(s.y_rad, zyx_of_transpose.second_rad),
          AngleDiff(s.x_rad, zyx_of_transpose.third_rad)}) {
      worst_here = std::max(worst_here, std::abs(d));
    }
    worst_angle = std::max(worst_angle, worst_here);
    // |zz| > 0.1 keeps X at least ~6 deg from +-90.
    if (std::abs(r(2, 2)) > 0.1) worst_angle_clear = std::max(worst_angle_clear, worst_here);
    worst_matrix = std::max(worst_matrix, MaxAbsDiff(SeedRotation(s), r));
    worst_matrix = std::max(worst_matrix, MaxAbsDiff(ComposeSeedEulerXyz(s), r));
  }
  EXPECT_GT(inside, 30000);
  EXPECT_GT(zz_negative, 5000);  // The 180 - X branch was exercised.
  EXPECT_LT(worst_angle_clear, 1e-12);
  EXPECT_LT(worst_angle, 1e-7);
  EXPECT_LT(worst_matrix, 1e-7);
  std::printf(
      "seed vs -XYZ inside the domain (%d rotations, %d with zz < 0): max angle difference "
      "%.2e rad (%.2e rad where |zz| > 0.1), max matrix difference %.2e\n",
      inside, zz_negative, worst_angle, worst_angle_clear, worst_matrix);
}

// X = asin(yz / cos Y) is ill-conditioned where X nears +-90 deg (asin near +-1, and zz
// near 0 chooses the branch): the seed keeps only about half the digits there.
TEST(SeedEuler, XNear90DegreesLosesHalfTheDigits) {
  std::mt19937 rng(12);
  std::uniform_real_distribution<double> small(-1.0, 1.0);
  std::printf("X: delta_rad  seed_max_rot_err_rad  standard_max_rot_err_rad\n");
  double worst = 0.0;
  for (int k = 1; k <= 12; ++k) {
    const double delta = std::pow(10.0, -k);
    double seed_error = 0.0, standard_error = 0.0;
    for (int n = 0; n < 2000; ++n) {
      const double a = (n % 2 ? 1 : -1) * (kPi / 2 + (n % 4 < 2 ? delta : -delta));
      const Eigen::Matrix3d r = Reference(EulerOrder::kXYZ, a, small(rng), small(rng));
      seed_error = std::max(seed_error, RotationErrorRad(SeedRotation(SeedEulerXyz(r)), r));
      standard_error = std::max(
          standard_error,
          RotationErrorRad(
              ComposeRotation(DecomposeRotation(r, EulerOrder::kXYZ), EulerOrder::kXYZ), r));
    }
    std::printf("   %8.0e  %20.2e  %24.2e\n", delta, seed_error, standard_error);
    EXPECT_LT(standard_error, 1e-14) << "delta " << delta;
    worst = std::max(worst, seed_error);
  }
  EXPECT_GT(worst, 1e-10);  // Far above the standard decomposition's rounding...
  EXPECT_LT(worst, 1e-7);   // ...but bounded by about sqrt(eps).
}

TEST(SeedEuler, ZzNegativeBranchGivesXBeyond90Degrees) {
  std::mt19937 rng(8);
  std::uniform_real_distribution<double> big(kPi / 2 + 0.01, kPi - 0.01), small(-1.2, 1.2);
  for (int n = 0; n < 2000; ++n) {
    const double a = (n % 2 ? 1 : -1) * big(rng), b = small(rng), c = small(rng);
    const Eigen::Matrix3d r = Reference(EulerOrder::kXYZ, a, b, c);
    ASSERT_LT(r(2, 2), 0.0);
    const SeedEulerAngles s = SeedEulerXyz(r);
    EXPECT_GT(s.x_rad, kPi / 2);  // In (90, 270) deg, not (-180, 180].
    EXPECT_LT(s.x_rad, 3 * kPi / 2);
    EXPECT_NEAR(AngleDiff(s.x_rad, -a), 0.0, 1e-12);  // Same angle mod 360 deg.
    EXPECT_LT(MaxAbsDiff(SeedRotation(s), r), 1e-12);
  }
}

TEST(SeedEuler, LosesTheQuadrantOfZWhenXxIsNegative) {
  std::mt19937 rng(9);
  std::uniform_real_distribution<double> big(kPi / 2 + 0.01, kPi - 0.01), small(-1.2, 1.2);
  for (int n = 0; n < 2000; ++n) {
    const double a = small(rng), b = small(rng), c = (n % 2 ? 1 : -1) * big(rng);
    const Eigen::Matrix3d r = Reference(EulerOrder::kXYZ, a, b, c);
    ASSERT_LT(r(0, 0), 0.0);
    const SeedEulerAngles s = SeedEulerXyz(r);
    EXPECT_LT(std::abs(s.z_rad), kPi / 2);
    EXPECT_NEAR(std::abs(AngleDiff(s.z_rad, -c)), kPi, 1e-12);  // Z off by 180 deg.
    EXPECT_NEAR(AngleDiff(s.x_rad, -a), 0.0, 1e-12);            // X and Y are right.
    EXPECT_NEAR(AngleDiff(s.y_rad, -b), 0.0, 1e-12);
    // So the seed's angles describe R * Rz(pi): 180 deg off, about the child's z axis.
    EXPECT_NEAR(RotationErrorRad(SeedRotation(s), r), kPi, 1e-9);
    const Eigen::Matrix3d flipped = r * Eigen::AngleAxisd(kPi, Eigen::Vector3d::UnitZ());
    EXPECT_LT(MaxAbsDiff(SeedRotation(s), flipped), 1e-12);
    // The standard decomposition has no such limit.
    EXPECT_LT(
        MaxAbsDiff(ComposeRotation(DecomposeRotation(r, EulerOrder::kXYZ), EulerOrder::kXYZ), r),
        1e-12);
  }
}

// Rotation error of the seed's formula and of the standard decomposition as Y approaches
// +-90 deg (delta = 90 deg - |Y|), over random X and Z in (-69, 69) deg (xx > 0, zz > 0).
TEST(SeedEuler, ErrorGrowsNearGimbalLock) {
  std::mt19937 rng(10);
  std::uniform_real_distribution<double> outer(-1.2, 1.2);
  std::printf(
      "Y: delta_rad  seed_max_rot_err_rad  seed_max_X_err_rad  standard_max_rot_err_rad"
      "  seed_clamped\n");
  double previous_seed = 0.0;
  for (int k = 1; k <= 10; ++k) {
    const double delta = std::pow(10.0, -k);
    double seed_error = 0.0, seed_x_error = 0.0, standard_error = 0.0;
    int clamped = 0;
    for (int n = 0; n < 2000; ++n) {
      const double a = outer(rng), c = outer(rng), b = (n % 2 ? 1 : -1) * (kPi / 2 - delta);
      const Eigen::Matrix3d r = Reference(EulerOrder::kXYZ, a, b, c);
      const SeedEulerAngles s = SeedEulerXyz(r);
      clamped += s.clamped ? 1 : 0;
      seed_error = std::max(seed_error, RotationErrorRad(SeedRotation(s), r));
      seed_x_error = std::max(seed_x_error, std::abs(AngleDiff(s.x_rad, -a)));
      standard_error = std::max(
          standard_error,
          RotationErrorRad(
              ComposeRotation(DecomposeRotation(r, EulerOrder::kXYZ), EulerOrder::kXYZ), r));
    }
    std::printf("   %8.0e  %20.2e  %18.2e  %24.2e  %12d\n", delta, seed_error, seed_x_error,
                standard_error, clamped);
    EXPECT_LT(standard_error, 1e-14) << "delta " << delta;
    if (k == 1) {
      EXPECT_LT(seed_error, 1e-12);
    }
    // Rounding of xz becomes an error of eps / cos^2(Y) in X: 100 times per decade.
    if (k >= 2 && k <= 6) {
      EXPECT_GT(seed_error, 10.0 * previous_seed) << "delta " << delta;
    }
    // Within 1e-8 rad of the lock xz rounds to +-1: X and Z are meaningless.
    if (k >= 8) {
      EXPECT_GT(seed_error, 1.0) << "delta " << delta;
    }
    previous_seed = seed_error;
  }
}

TEST(SeedEuler, ExactGimbalLockIsFlaggedAndStillValid) {
  // Ry(-90 deg) written exactly: xx = xy = 0, so atan(xy / xx) is 0 / 0.
  Eigen::Matrix3d r;
  r << 0, 0, -1, 0, 1, 0, 1, 0, 0;
  const SeedEulerAngles s = SeedEulerXyz(r);
  EXPECT_TRUE(s.undefined);
  EXPECT_NEAR(s.y_rad, kPi / 2, 1e-15);
  EXPECT_EQ(s.z_rad, 0.0);
  EXPECT_LT(MaxAbsDiff(SeedRotation(s), r), 1e-15);
  // xx = 0 with xy != 0: atan(+-inf) = +-90 deg, which is right (Rz(-90 deg) exactly).
  Eigen::Matrix3d z;
  z << 0, 1, 0, -1, 0, 0, 0, 0, 1;
  const SeedEulerAngles sz = SeedEulerXyz(z);
  EXPECT_FALSE(sz.undefined);
  EXPECT_NEAR(sz.z_rad, kPi / 2, 1e-15);
  EXPECT_LT(MaxAbsDiff(SeedRotation(sz), z), 1e-15);
}

}  // namespace
}  // namespace mocap
