// SPDX-License-Identifier: Apache-2.0
// Tests of floor calibration: an L-frame (or a wand laid flat) seen as noisy triangulated
// points in an arbitrary old world, with strays and missing markers; the floor frame found
// against the true one.
#include "triangulation/floor_calibration.h"

#include <algorithm>
#include <cmath>
#include <iostream>
#include <numbers>
#include <random>
#include <vector>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "test_rig.h"

namespace mocap::triangulation {
namespace {

using ::testing::HasSubstr;
using testing::RingRig;

CalibrationTarget LoadTarget(const char* name) {
  StatusOr<CalibrationTarget> target = LoadBuiltinCalibrationTarget(name);
  EXPECT_TRUE(target.ok()) << target.message();
  return target.ok() ? *target : CalibrationTarget{};
}

// Any orientation (the wand solve's world is arbitrary, Z may point anywhere), metres away.
Rigid3d RandomRigid(std::mt19937& rng) {
  std::normal_distribution<double> gauss(0.0, 1.0);
  std::uniform_real_distribution<double> shift(-3000.0, 3000.0);
  const Eigen::Quaterniond q(gauss(rng), gauss(rng), gauss(rng), gauss(rng));
  return Rigid3d(q.normalized(), Eigen::Vector3d(shift(rng), shift(rng), shift(rng)));
}

double RotationErrorDeg(const Rigid3d& a, const Rigid3d& b) {
  return Eigen::AngleAxisd(a.rotation * b.rotation.conjugate()).angle() * 180.0 / std::numbers::pi;
}

// The scene of a floor take: the true world is the floor frame; the calibration to be moved
// lives in `old` (old_from_true).
struct FloorScene {
  std::vector<CameraModel> true_cameras;
  std::vector<CameraModel> old_cameras;
  Rigid3d old_from_true;
  std::vector<std::vector<Eigen::Vector3d>> points_per_frame;  // In the old world.
};

// `markers_in_true_mm`: the target's marker centres in the true world. Each frame: every
// marker with 0.1 mm RMS 3D noise (the reconstruction's figure), 0 to 3 strays in the
// volume, in random order.
FloorScene MakeScene(const std::vector<Eigen::Vector3d>& markers_in_true_mm, int frames,
                     uint32_t seed) {
  std::mt19937 rng(seed);
  FloorScene scene;
  scene.true_cameras = RingRig(8);
  scene.old_from_true = RandomRigid(rng);
  const Rigid3d true_from_old = scene.old_from_true.Inverse();
  for (const CameraModel& camera : scene.true_cameras) {
    CameraModel moved = camera;
    moved.set_cam_from_world(camera.cam_from_world() * true_from_old);
    scene.old_cameras.push_back(moved);
  }
  std::normal_distribution<double> noise(0.0, 0.1 / std::sqrt(3.0));
  std::uniform_real_distribution<double> xy(-2000.0, 2000.0);
  std::uniform_real_distribution<double> z(0.0, 2000.0);
  std::uniform_int_distribution<int> num_strays(0, 3);
  for (int f = 0; f < frames; ++f) {
    std::vector<Eigen::Vector3d> points;
    for (const Eigen::Vector3d& m : markers_in_true_mm) {
      points.push_back(scene.old_from_true *
                       (m + Eigen::Vector3d(noise(rng), noise(rng), noise(rng))));
    }
    for (int s = num_strays(rng); s > 0; --s) {
      points.push_back(scene.old_from_true * Eigen::Vector3d(xy(rng), xy(rng), z(rng)));
    }
    std::shuffle(points.begin(), points.end(), rng);
    scene.points_per_frame.push_back(std::move(points));
  }
  return scene;
}

std::vector<Eigen::Vector3d> MarkersOf(const CalibrationTarget& target, double lift_mm = 0.0) {
  std::vector<Eigen::Vector3d> markers;
  for (const TargetMarker& m : target.markers) {
    markers.push_back(m.position_in_target_mm + Eigen::Vector3d(0, 0, lift_mm));
  }
  return markers;
}

// How far the estimated floor frame puts the true world's origin (mm).
double PositionErrorMm(const Rigid3d& estimate, const Rigid3d& truth) {
  return (estimate * (truth.Inverse() * Eigen::Vector3d::Zero())).norm();
}

TEST(SolveFloor, LFrameRecoversTheTrueWorld) {
  // 0.1 mm RMS noise averaged over 50 frames leaves 0.008 mm per marker and axis; over the
  // L-frame's 4 markers (arms 500 and 300 mm) that is about 0.0025 deg RMS of rotation, the
  // limit of any estimator, so 0.005 deg is checked on the RMS over random old worlds and
  // twice that on each one.
  const CalibrationTarget lframe = LoadTarget("lframe4");
  double sum_sq_deg = 0.0, worst_deg = 0.0, worst_mm = 0.0;
  const int trials = 20;
  for (int trial = 1; trial <= trials; ++trial) {
    const FloorScene scene = MakeScene(MarkersOf(lframe), 50, static_cast<uint32_t>(trial));
    const auto floor = SolveFloor(scene.points_per_frame, lframe, scene.old_cameras, {});
    ASSERT_TRUE(floor.ok()) << floor.message();
    EXPECT_EQ(floor->frames_used, 50);
    const Rigid3d truth = scene.old_from_true.Inverse();
    const double deg = RotationErrorDeg(floor->new_world_from_old, truth);
    const double mm = PositionErrorMm(floor->new_world_from_old, truth);
    EXPECT_LT(deg, 0.01) << "trial " << trial;
    EXPECT_LT(mm, 0.05) << "trial " << trial;
    // The averaged markers fit the rigid target to about the averaged noise.
    EXPECT_LT(floor->fit_rms_mm, 0.05);
    sum_sq_deg += deg * deg;
    worst_deg = std::max(worst_deg, deg);
    worst_mm = std::max(worst_mm, mm);
  }
  const double rms_deg = std::sqrt(sum_sq_deg / trials);
  std::cout << "lframe4, 50 frames, 0.1 mm noise, " << trials
            << " random old worlds: rotation error RMS " << rms_deg << " deg, worst " << worst_deg
            << " deg; origin error worst " << worst_mm << " mm\n";
  EXPECT_LT(rms_deg, 0.005);
}

TEST(SolveFloor, FramesMissingAMarkerOrInconsistentAreLeftOut) {
  const CalibrationTarget lframe = LoadTarget("lframe4");
  FloorScene scene = MakeScene(MarkersOf(lframe), 50, 21);
  const Rigid3d truth = scene.old_from_true.Inverse();
  const Eigen::Vector3d short_end_old = scene.old_from_true * MarkersOf(lframe)[3];
  // 12 frames lose the short arm's marker (hidden from all but one camera).
  for (int f = 0; f < 12; ++f) {
    auto& points = scene.points_per_frame[static_cast<size_t>(f)];
    std::erase_if(points, [&](const Eigen::Vector3d& p) { return (p - short_end_old).norm() < 2; });
  }
  // Two frames see the whole frame 12 mm away (distances intact, place wrong).
  for (int f = 12; f < 14; ++f) {
    for (auto& p : scene.points_per_frame[static_cast<size_t>(f)]) {
      p += scene.old_from_true.rotation * Eigen::Vector3d(12, 0, 0);
    }
  }
  // One frame has a stray right beside a marker: which point is the marker is not certain.
  scene.points_per_frame[14].push_back(short_end_old + Eigen::Vector3d(0.5, 0.3, 0));
  const auto floor = SolveFloor(scene.points_per_frame, lframe, scene.old_cameras, {});
  ASSERT_TRUE(floor.ok()) << floor.message();
  EXPECT_EQ(floor->frames_used, 50 - 12 - 2 - 1);
  EXPECT_LT(RotationErrorDeg(floor->new_world_from_old, truth), 0.006);
  EXPECT_LT(PositionErrorMm(floor->new_world_from_old, truth), 0.06);
  // The mean markers are where the L-frame truly is.
  const std::vector<Eigen::Vector3d> truth_markers = MarkersOf(lframe);
  for (size_t i = 0; i < truth_markers.size(); ++i) {
    EXPECT_LT((floor->markers_in_old_mm[i] - scene.old_from_true * truth_markers[i]).norm(), 0.1)
        << lframe.markers[i].name;
  }
}

TEST(SolveFloor, TooFewFramesOrTheWrongTargetIsAClearError) {
  const CalibrationTarget lframe = LoadTarget("lframe4");
  const FloorScene scene = MakeScene(MarkersOf(lframe), 50, 31);
  for (const char* wrong : {"twand5", "wand500"}) {
    const auto floor = SolveFloor(scene.points_per_frame, LoadTarget(wrong), scene.old_cameras, {});
    ASSERT_FALSE(floor.ok());
    EXPECT_THAT(floor.message(), HasSubstr(std::string("target '") + wrong + "'"));
    EXPECT_THAT(floor.message(), HasSubstr("only 0 of 50 frames"));
  }
  const auto few =
      SolveFloor(std::span(scene.points_per_frame).first(3), lframe, scene.old_cameras, {});
  ASSERT_FALSE(few.ok());
  EXPECT_THAT(few.message(), HasSubstr("min_frames"));
  const auto none = SolveFloor({}, lframe, scene.old_cameras, {});
  EXPECT_FALSE(none.ok());
}

TEST(SolveFloor, SymmetricTargetIsRefused) {
  CalibrationTarget square = LoadTarget("lframe4");
  square.name = "equal_arms";
  square.markers[2].position_in_target_mm = Eigen::Vector3d(300, 0, 12);
  square.markers[1].position_in_target_mm = Eigen::Vector3d(300, 300, 12);
  const FloorScene scene = MakeScene(MarkersOf(square), 20, 41);
  const auto floor = SolveFloor(scene.points_per_frame, square, scene.old_cameras, {});
  ASSERT_FALSE(floor.ok());
  EXPECT_THAT(floor.message(), HasSubstr("cannot tell apart"));
}

TEST(SolveFloor, CamerasBelowTheFloorAreReported) {
  const CalibrationTarget lframe = LoadTarget("lframe4");
  FloorScene scene = MakeScene(MarkersOf(lframe), 20, 51);
  // The same points, but cameras hanging 2.5 m below the floor: seen from below.
  std::vector<CameraModel> below;
  for (const CameraModel& camera : RingRig(8, 4000, -2500)) {
    CameraModel moved = camera;
    moved.set_cam_from_world(camera.cam_from_world() * scene.old_from_true.Inverse());
    below.push_back(moved);
  }
  const auto floor = SolveFloor(scene.points_per_frame, lframe, below, {});
  ASSERT_FALSE(floor.ok());
  EXPECT_THAT(floor.message(), HasSubstr("below the floor"));
}

TEST(SolveFloor, LinearWandLaidFlatSetsOriginAndXAndTheCamerasSetUp) {
  const CalibrationTarget wand = LoadTarget("wand500");
  // The wand's floor frame is the true world: first marker's foot at the origin, along +X;
  // its marker centres one radius above the floor.
  const FloorScene scene = MakeScene(MarkersOf(wand, 0.5 * wand.marker_diameter_mm), 50, 61);
  const auto floor = SolveFloor(scene.points_per_frame, wand, scene.old_cameras, {});
  ASSERT_TRUE(floor.ok()) << floor.message();
  const Rigid3d truth = scene.old_from_true.Inverse();
  // The ring's cameras have no roll, so their mean up is the true Z; X from 500 mm of wand.
  EXPECT_LT(RotationErrorDeg(floor->new_world_from_old, truth), 0.01);
  EXPECT_LT(PositionErrorMm(floor->new_world_from_old, truth), 0.1);
  EXPECT_LT(floor->fit_rms_mm, 0.05);
  // Without cameras nothing tells up from down.
  EXPECT_FALSE(SolveFloor(scene.points_per_frame, wand, {}, {}).ok());
}

TEST(SolveFloor, TWandLaidFlatIsFittedLikeAnLFrame) {
  const CalibrationTarget wand = LoadTarget("twand5");
  const FloorScene scene = MakeScene(MarkersOf(wand, 0.5 * wand.marker_diameter_mm), 50, 71);
  const auto floor = SolveFloor(scene.points_per_frame, wand, scene.old_cameras, {});
  ASSERT_TRUE(floor.ok()) << floor.message();
  const Rigid3d truth = scene.old_from_true.Inverse();
  EXPECT_LT(RotationErrorDeg(floor->new_world_from_old, truth), 0.005);
  EXPECT_LT(PositionErrorMm(floor->new_world_from_old, truth), 0.05);
}

TEST(ApplyFloor, MovesTheCamerasBackToTheTrueWorld) {
  const CalibrationTarget lframe = LoadTarget("lframe4");
  const FloorScene scene = MakeScene(MarkersOf(lframe), 50, 81);
  // With the exact transform: the true cameras, to rounding.
  std::vector<CameraModel> cameras = scene.old_cameras;
  ApplyFloor(scene.old_from_true.Inverse(), &cameras);
  for (size_t i = 0; i < cameras.size(); ++i) {
    EXPECT_LT((cameras[i].center_in_world() - scene.true_cameras[i].center_in_world()).norm(),
              1e-9);
    EXPECT_LT(RotationErrorDeg(cameras[i].cam_from_world(), scene.true_cameras[i].cam_from_world()),
              1e-9);
    const Eigen::Vector3d point(100, 200, 900);
    EXPECT_LT((*cameras[i].ProjectFromWorld(point) - *scene.true_cameras[i].ProjectFromWorld(point))
                  .norm(),
              1e-6);
  }
  // With the solved floor: within the floor's accuracy (rotation error times ~5 m).
  const auto floor = SolveFloor(scene.points_per_frame, lframe, scene.old_cameras, {});
  ASSERT_TRUE(floor.ok()) << floor.message();
  cameras = scene.old_cameras;
  ApplyFloor(floor->new_world_from_old, &cameras);
  for (size_t i = 0; i < cameras.size(); ++i) {
    EXPECT_LT((cameras[i].center_in_world() - scene.true_cameras[i].center_in_world()).norm(), 0.5);
    EXPECT_LT(RotationErrorDeg(cameras[i].cam_from_world(), scene.true_cameras[i].cam_from_world()),
              0.005);
    EXPECT_GT(cameras[i].center_in_world().z(), 2000.0);
  }
}

TEST(FloorOptions, CheckNamesTheField) {
  FloorOptions options;
  EXPECT_TRUE(options.Check().ok());
  options.max_distance_error_mm = 0;
  EXPECT_THAT(options.Check().message(), HasSubstr("max_distance_error_mm"));
  options = {};
  options.min_frames = 0;
  EXPECT_THAT(options.Check().message(), HasSubstr("min_frames"));
}

}  // namespace
}  // namespace mocap::triangulation
