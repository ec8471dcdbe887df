// SPDX-License-Identifier: Apache-2.0
// Tests of the pinhole + Brown–Conrady camera model and Rigid3d against independent formulas.
#include "core/camera.h"

#include <cmath>
#include <random>

#include <gtest/gtest.h>

#include "core/rigid3d.h"

namespace mocap {
namespace {

// The wide lens of the simulated studio rig.
Intrinsics WideLens() {
  Intrinsics in;
  in.width = 2048;
  in.height = 1088;
  in.fx = 1200.0;
  in.fy = 1200.0;
  in.cx = 1023.5;
  in.cy = 543.5;
  in.distortion = {-0.25, 0.08, 1e-3, -5e-4, -0.01};
  return in;
}

// A camera 4 m from the origin looking at it, with a generic orientation.
CameraModel WideCamera() {
  const Eigen::Quaterniond rotation = QuaternionFromRotationVector(Eigen::Vector3d(1.9, 0.4, -0.3));
  const Eigen::Vector3d center_in_world(3000.0, -2500.0, 1500.0);
  // t = -R * C so that the centre maps to the camera origin.
  return CameraModel("wide", WideLens(),
                     Rigid3d(rotation, -(rotation.toRotationMatrix() * center_in_world)));
}

// Brown–Conrady as written in OpenCV's documentation, coded separately from camera.cc.
Eigen::Vector2d ReferencePixel(const Intrinsics& in, const Eigen::Vector3d& p) {
  const double x = p.x() / p.z();
  const double y = p.y() / p.z();
  const double r2 = x * x + y * y;
  const Distortion& d = in.distortion;
  const double radial = 1.0 + d.k1 * r2 + d.k2 * std::pow(r2, 2) + d.k3 * std::pow(r2, 3);
  const double xd = x * radial + 2.0 * d.p1 * x * y + d.p2 * (r2 + 2.0 * x * x);
  const double yd = y * radial + d.p1 * (r2 + 2.0 * y * y) + 2.0 * d.p2 * x * y;
  return {in.fx * xd + in.cx, in.fy * yd + in.cy};
}

// Rodrigues' rotation formula R = I + sin(t) K + (1 - cos(t)) K^2, coded separately.
Eigen::Matrix3d ReferenceRotation(const Eigen::Vector3d& rotation_vector) {
  const double angle = rotation_vector.norm();
  if (angle == 0.0) return Eigen::Matrix3d::Identity();
  const Eigen::Vector3d axis = rotation_vector / angle;
  Eigen::Matrix3d k;
  k << 0, -axis.z(), axis.y(), axis.z(), 0, -axis.x(), -axis.y(), axis.x(), 0;
  return Eigen::Matrix3d::Identity() + std::sin(angle) * k + (1.0 - std::cos(angle)) * k * k;
}

TEST(CameraModel, ProjectionMatchesIndependentBrownConrady) {
  CameraModel camera("wide", WideLens(), Rigid3d());
  std::mt19937 rng(1);
  std::uniform_real_distribution<double> xy(-0.7, 0.7), depth(500.0, 9000.0);
  for (int i = 0; i < 1000; ++i) {
    const double z = depth(rng);
    const Eigen::Vector3d point_in_cam(xy(rng) * z, xy(rng) * z * 0.6, z);
    const auto pixel = camera.ProjectFromCam(point_in_cam);
    ASSERT_TRUE(pixel.has_value());
    const Eigen::Vector2d expected = ReferencePixel(camera.intrinsics(), point_in_cam);
    EXPECT_NEAR((*pixel - expected).norm(), 0.0, 1e-9) << point_in_cam.transpose();
  }
}

TEST(CameraModel, WorldProjectionUsesCamFromWorld) {
  const CameraModel camera = WideCamera();
  const Eigen::Vector3d point_in_world(100.0, -200.0, 900.0);
  const Eigen::Matrix3d rotation = ReferenceRotation(Eigen::Vector3d(1.9, 0.4, -0.3));
  const Eigen::Vector3d point_in_cam =
      rotation * (point_in_world - Eigen::Vector3d(3000.0, -2500.0, 1500.0));
  ASSERT_GT(point_in_cam.z(), 0.0);
  const auto pixel = camera.ProjectFromWorld(point_in_world);
  ASSERT_TRUE(pixel.has_value());
  EXPECT_NEAR((*pixel - ReferencePixel(camera.intrinsics(), point_in_cam)).norm(), 0.0, 1e-8);
  EXPECT_NEAR((camera.center_in_world() - Eigen::Vector3d(3000.0, -2500.0, 1500.0)).norm(), 0.0,
              1e-9);
}

// Central differences of the projection, for comparison with the analytic Jacobians.
template <typename Projector>
Eigen::Matrix<double, 2, 3> NumericJacobian(const Projector& project, const Eigen::Vector3d& p,
                                            double step) {
  Eigen::Matrix<double, 2, 3> jacobian;
  for (int c = 0; c < 3; ++c) {
    Eigen::Vector3d plus = p, minus = p;
    plus[c] += step;
    minus[c] -= step;
    jacobian.col(c) = (*project(plus) - *project(minus)) / (2.0 * step);
  }
  return jacobian;
}

TEST(CameraModel, ProjectFromCamJacobianMatchesFiniteDifferences) {
  CameraModel camera("wide", WideLens(), Rigid3d());
  std::mt19937 rng(2);
  std::uniform_real_distribution<double> xy(-0.75, 0.75), depth(800.0, 8000.0);
  auto project = [&](const Eigen::Vector3d& p) { return camera.ProjectFromCam(p); };
  for (int i = 0; i < 200; ++i) {
    const double z = depth(rng);
    const Eigen::Vector3d p(xy(rng) * z, xy(rng) * z * 0.6, z);
    Eigen::Matrix<double, 2, 3> analytic;
    ASSERT_TRUE(camera.ProjectFromCam(p, &analytic).has_value());
    const Eigen::Matrix<double, 2, 3> numeric = NumericJacobian(project, p, 1e-3);
    EXPECT_LT((analytic - numeric).norm(), 1e-6 * analytic.norm())
        << "point " << p.transpose() << "\n"
        << analytic << "\n"
        << numeric;
  }
}

TEST(CameraModel, ProjectFromWorldJacobianMatchesFiniteDifferences) {
  const CameraModel camera = WideCamera();
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> coordinate(-1500.0, 1500.0);
  auto project = [&](const Eigen::Vector3d& p) { return camera.ProjectFromWorld(p); };
  int tested = 0;
  for (int i = 0; i < 400; ++i) {
    const Eigen::Vector3d p(coordinate(rng), coordinate(rng), coordinate(rng) + 1000.0);
    Eigen::Matrix<double, 2, 3> analytic;
    const auto pixel = camera.ProjectFromWorld(p, &analytic);
    if (!pixel || !camera.InImage(*pixel)) continue;
    ++tested;
    const Eigen::Matrix<double, 2, 3> numeric = NumericJacobian(project, p, 1e-3);
    EXPECT_LT((analytic - numeric).norm(), 1e-6 * analytic.norm()) << p.transpose();
  }
  EXPECT_GT(tested, 100);
}

TEST(CameraModel, UndistortRoundTripOverTheWholeImage) {
  const CameraModel camera("wide", WideLens(), Rigid3d());
  double worst_px = 0.0;
  int points = 0;
  const int width = camera.intrinsics().width, height = camera.intrinsics().height;
  // Every 4th pixel plus the image border, edges and corners included (x = -0.5 .. w - 0.5).
  for (double y = -0.5; y <= height - 0.5; y += (y < height - 4.5 ? 4.0 : 1.0)) {
    for (double x = -0.5; x <= width - 0.5; x += (x < width - 4.5 ? 4.0 : 1.0)) {
      const Eigen::Vector2d pixel(x, y);
      const auto normalized = camera.NormalizedFromPixel(pixel);
      ASSERT_TRUE(normalized.has_value()) << "no undistortion at " << pixel.transpose();
      worst_px = std::max(worst_px, (camera.PixelFromNormalized(*normalized) - pixel).norm());
      ++points;
    }
  }
  EXPECT_LT(worst_px, 1e-6) << "over " << points << " pixels";
}

TEST(CameraModel, UndistortOfProjectionRecoversTheNormalizedPoint) {
  const CameraModel camera("wide", WideLens(), Rigid3d());
  std::mt19937 rng(4);
  std::uniform_real_distribution<double> xy(-0.8, 0.8);
  for (int i = 0; i < 1000; ++i) {
    const Eigen::Vector2d normalized(xy(rng), xy(rng) * 0.55);
    const Eigen::Vector2d pixel = camera.PixelFromNormalized(normalized);
    if (!camera.InImage(pixel)) continue;
    const auto back = camera.NormalizedFromPixel(pixel);
    ASSERT_TRUE(back.has_value());
    // 1e-6 px at f = 1200 is about 1e-9 in normalized units; allow for the slope of the lens.
    EXPECT_LT((*back - normalized).norm(), 5e-9) << normalized.transpose();
  }
}

TEST(CameraModel, PointsBehindTheCameraAreRejected) {
  const CameraModel camera = WideCamera();
  EXPECT_FALSE(camera.ProjectFromCam(Eigen::Vector3d(10.0, 20.0, -500.0)).has_value());
  EXPECT_FALSE(camera.ProjectFromCam(Eigen::Vector3d(10.0, 20.0, 0.0)).has_value());
  Eigen::Matrix<double, 2, 3> jacobian;
  EXPECT_FALSE(camera.ProjectFromCam(Eigen::Vector3d(0.0, 0.0, -1.0), &jacobian).has_value());
  // A world point behind the camera centre: the centre minus the viewing direction.
  const Eigen::Vector3d forward_in_world =
      camera.cam_from_world().RotationMatrix().transpose() * Eigen::Vector3d::UnitZ();
  const Eigen::Vector3d behind = camera.center_in_world() - 1000.0 * forward_in_world;
  EXPECT_FALSE(camera.ProjectFromWorld(behind).has_value());
  EXPECT_FALSE(camera.ProjectFromWorld(behind, &jacobian).has_value());
  EXPECT_TRUE(camera.ProjectFromWorld(camera.center_in_world() + 1000.0 * forward_in_world));
}

// Largest distorted radius the radial model reaches before it folds back (scan of r_d(r)).
double FoldRadius(const Distortion& d, double* distorted_at_fold) {
  double previous = 0.0;
  for (double r = 1e-3; r < 10.0; r += 1e-4) {
    const double r2 = r * r;
    const double rd = r * (1.0 + d.k1 * r2 + d.k2 * r2 * r2 + d.k3 * r2 * r2 * r2);
    if (rd < previous) {
      *distorted_at_fold = previous;
      return r;
    }
    previous = rd;
  }
  *distorted_at_fold = previous;
  return 10.0;
}

TEST(CameraModel, UndistortFarOutsideTheImageGivesNoGarbage) {
  const CameraModel camera("wide", WideLens(), Rigid3d());
  double distorted_at_fold = 0.0;
  const double fold_radius = FoldRadius(camera.intrinsics().distortion, &distorted_at_fold);
  ASSERT_LT(fold_radius, 3.0);  // This lens does fold, about 2 focal lengths off axis.
  int solved = 0, rejected = 0;
  for (double radius_px = 0.0; radius_px < 6000.0; radius_px += 37.0) {
    for (double angle = 0.0; angle < 2 * M_PI; angle += 0.2) {
      const Eigen::Vector2d pixel(camera.intrinsics().cx + radius_px * std::cos(angle),
                                  camera.intrinsics().cy + radius_px * std::sin(angle));
      const auto normalized = camera.NormalizedFromPixel(pixel);
      const double distorted_radius = radius_px / camera.intrinsics().fx;
      if (distorted_radius > 1.1 * distorted_at_fold) {
        // No ray reaches this pixel: the model must say so.
        EXPECT_FALSE(normalized.has_value()) << pixel.transpose();
      }
      if (!normalized) {
        ++rejected;
        continue;
      }
      ++solved;
      // Any answer must re-distort onto the pixel and lie on the unfolded side of the lens.
      EXPECT_LT((camera.PixelFromNormalized(*normalized) - pixel).norm(), 1e-5);
      EXPECT_LT(normalized->norm(), fold_radius) << pixel.transpose();
    }
  }
  EXPECT_GT(solved, 0);
  EXPECT_GT(rejected, 0);
}

TEST(CameraModel, PointsBeyondTheLensFoldDoNotProject) {
  const CameraModel camera("wide", WideLens(), Rigid3d());
  double distorted_at_fold = 0.0;
  const double fold_radius = FoldRadius(camera.intrinsics().distortion, &distorted_at_fold);
  // 2.3 focal lengths off axis (66 degrees) the polynomial maps back into the image; such a
  // point is outside the field of view and must not project.
  for (double r = fold_radius * 1.02; r < 4.0; r += 0.05) {
    const Eigen::Vector3d point_in_cam(r * 1000.0, 0.0, 1000.0);
    EXPECT_FALSE(camera.ProjectFromCam(point_in_cam).has_value()) << "r = " << r;
  }
  // Inside the fold it still projects, even outside the image.
  EXPECT_TRUE(camera.ProjectFromCam(Eigen::Vector3d(0.95 * fold_radius * 1000.0, 0.0, 1000.0)));
}

TEST(CameraModel, RayDirectionPassesThroughTheWorldPoint) {
  const CameraModel camera = WideCamera();
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> coordinate(-1500.0, 1500.0);
  int tested = 0;
  for (int i = 0; i < 500; ++i) {
    const Eigen::Vector3d point_in_world(coordinate(rng), coordinate(rng),
                                         coordinate(rng) + 1000.0);
    const auto pixel = camera.ProjectFromWorld(point_in_world);
    if (!pixel || !camera.InImage(*pixel)) continue;
    ++tested;
    const auto direction = camera.RayDirectionInWorld(*pixel);
    ASSERT_TRUE(direction.has_value());
    EXPECT_NEAR(direction->norm(), 1.0, 1e-12);
    const Eigen::Vector3d to_point = point_in_world - camera.center_in_world();
    EXPECT_GT(direction->dot(to_point), 0.0);
    // Distance of the point from the ray: |to_point x direction|.
    EXPECT_LT(to_point.cross(*direction).norm(), 1e-5) << point_in_world.transpose();
  }
  EXPECT_GT(tested, 100);
}

TEST(CameraModel, InImageCoversPixelEdges) {
  const CameraModel camera("wide", WideLens(), Rigid3d());
  EXPECT_TRUE(camera.InImage({-0.5, -0.5}));
  EXPECT_TRUE(camera.InImage({2047.5, 1087.5}));
  EXPECT_FALSE(camera.InImage({-0.6, 10.0}));
  EXPECT_FALSE(camera.InImage({10.0, 1087.6}));
  EXPECT_FALSE(camera.InImage({5.0, 5.0}, 10.0));
}

TEST(Rigid3d, InverseAndCompositionAgreeWithMatrices) {
  std::mt19937 rng(6);
  std::uniform_real_distribution<double> angle(-1.0, 1.0), offset(-5000.0, 5000.0);
  for (int i = 0; i < 100; ++i) {
    const Eigen::Vector3d r1(angle(rng), angle(rng), angle(rng));
    const Eigen::Vector3d r2(angle(rng) * 3, angle(rng), angle(rng));
    const Rigid3d a_from_b(QuaternionFromRotationVector(r1),
                           Eigen::Vector3d(offset(rng), offset(rng), offset(rng)));
    const Rigid3d b_from_c(QuaternionFromRotationVector(r2),
                           Eigen::Vector3d(offset(rng), offset(rng), offset(rng)));
    const Eigen::Vector3d x(offset(rng), offset(rng), offset(rng));
    // Composition maps c to a like applying both in turn.
    EXPECT_LT(((a_from_b * b_from_c) * x - a_from_b * (b_from_c * x)).norm(), 1e-8);
    // The inverse undoes the transform, on either side.
    EXPECT_LT((a_from_b.Inverse() * (a_from_b * x) - x).norm(), 1e-8);
    const Rigid3d identity = a_from_b * a_from_b.Inverse();
    EXPECT_LT(identity.translation.norm(), 1e-8);
    EXPECT_NEAR(std::abs(identity.rotation.w()), 1.0, 1e-12);
    // Against 4x4 homogeneous matrices built independently from Rodrigues' formula.
    Eigen::Matrix4d a = Eigen::Matrix4d::Identity(), b = Eigen::Matrix4d::Identity();
    a.topLeftCorner<3, 3>() = ReferenceRotation(r1);
    a.topRightCorner<3, 1>() = a_from_b.translation;
    b.topLeftCorner<3, 3>() = ReferenceRotation(r2);
    b.topRightCorner<3, 1>() = b_from_c.translation;
    const Eigen::Vector4d expected = a * b * x.homogeneous();
    EXPECT_LT(((a_from_b * b_from_c) * x - expected.head<3>()).norm(), 1e-8);
    const Eigen::Vector4d expected_inverse = a.inverse() * x.homogeneous();
    EXPECT_LT((a_from_b.Inverse() * x - expected_inverse.head<3>()).norm(), 1e-8);
  }
}

TEST(Rigid3d, RotationVectorRoundTrip) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> component(-1.0, 1.0);
  std::vector<Eigen::Vector3d> vectors = {Eigen::Vector3d(1e-9, -2e-9, 3e-9),
                                          Eigen::Vector3d(0.0, 0.0, M_PI - 1e-6),
                                          Eigen::Vector3d(0.3, -0.2, 0.1)};
  for (int i = 0; i < 200; ++i) {
    Eigen::Vector3d v(component(rng), component(rng), component(rng));
    vectors.push_back(v.normalized() * (M_PI - 1e-3) * std::abs(component(rng)));
  }
  for (const Eigen::Vector3d& v : vectors) {
    const Eigen::Quaterniond q = QuaternionFromRotationVector(v);
    EXPECT_LT((q.toRotationMatrix() - ReferenceRotation(v)).norm(), 1e-12) << v.transpose();
    const Eigen::Vector3d back = RotationVectorFromQuaternion(q);
    EXPECT_LT((back - v).norm(), 1e-9 * std::max(1.0, v.norm())) << v.transpose();
  }
  // A quaternion with negative w is the same rotation: the vector must say so.
  const Eigen::Vector3d v(0.4, -0.5, 0.6);
  const Eigen::Quaterniond q = QuaternionFromRotationVector(v);
  const Eigen::Quaterniond negated(-q.w(), -q.x(), -q.y(), -q.z());
  EXPECT_LT((RotationVectorFromQuaternion(negated) - v).norm(), 1e-12);
  EXPECT_LT(RotationVectorFromQuaternion(Eigen::Quaterniond::Identity()).norm(), 1e-15);
}

}  // namespace
}  // namespace mocap
