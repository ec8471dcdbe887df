// SPDX-License-Identifier: Apache-2.0
// Tests of the frame-to-frame tracker on synthetic moving markers with known identity.
#include "core/tracker.h"

#include <cmath>
#include <random>

#include <gtest/gtest.h>

namespace mocap {
namespace {

// Marker m at frame f: circles of different radii and speeds, like limbs at 120 Hz.
Eigen::Vector3d MarkerAt(int m, int f) {
  const double t = f / 120.0;
  const double r = 200.0 + 30.0 * m;
  const double w = 2.0 + 0.2 * m;  // Up to 4.5 m/s.
  return {r * std::cos(w * t + m), r * std::sin(w * t + m), 100.0 * m + 30.0 * std::sin(5 * t)};
}

TEST(Tracker, EachTrajectoryFollowsOneMarkerThroughGaps) {
  const int markers = 20, frames = 240;
  Tracker tracker(TrackerOptions{});
  std::mt19937 rng(3);
  std::bernoulli_distribution hidden(0.05);
  std::vector<std::vector<int>> truth_of_point(frames);
  for (int f = 0; f < frames; ++f) {
    FrameSet3D set;
    set.index = f;
    for (int m = 0; m < markers; ++m) {
      if (hidden(rng)) continue;  // Short gaps: the slot must survive them.
      Point3D p;
      p.position_world_mm = MarkerAt(m, f);
      p.residual_mm = 0.1;
      set.points.push_back(p);
      truth_of_point[f].push_back(m);
    }
    std::shuffle(set.points.begin(), set.points.end(), rng);  // Order carries nothing.
    tracker.AddFrame(set);
  }
  ASSERT_EQ(tracker.num_frames(), frames);
  // Every trajectory's valid samples must belong to a single true marker.
  int broken = 0;
  for (const Trajectory& t : tracker.trajectories()) {
    ASSERT_LE(t.first_frame + static_cast<int64_t>(t.positions_world_mm.size()), frames);
    int marker = -1;
    for (size_t i = 0; i < t.positions_world_mm.size(); ++i) {
      const int f = static_cast<int>(t.first_frame + static_cast<int64_t>(i));
      if (!t.Valid(i)) continue;
      int nearest = -1;
      for (int m = 0; m < markers; ++m) {
        if ((MarkerAt(m, f) - t.positions_world_mm[i]).norm() < 1e-9) nearest = m;
      }
      ASSERT_GE(nearest, 0);
      if (marker < 0) marker = nearest;
      if (nearest != marker) ++broken;
    }
  }
  EXPECT_EQ(broken, 0);
  // Gaps of a frame or two do not open new slots.
  EXPECT_EQ(tracker.trajectories().size(), static_cast<size_t>(markers));
}

TEST(Tracker, PointFarFromEverySlotOpensANewTrajectory) {
  Tracker tracker(TrackerOptions{});
  FrameSet3D set;
  Point3D p;
  p.position_world_mm = Eigen::Vector3d(0, 0, 0);
  set.points = {p};
  tracker.AddFrame(set);
  set.points[0].position_world_mm = Eigen::Vector3d(500, 0, 0);
  tracker.AddFrame(set);
  ASSERT_EQ(tracker.trajectories().size(), 2u);
  EXPECT_EQ(tracker.trajectories()[0].first_frame, 0);
  EXPECT_TRUE(tracker.trajectories()[0].Valid(0));
  EXPECT_FALSE(tracker.trajectories()[0].Valid(1));
  EXPECT_EQ(tracker.trajectories()[1].first_frame, 1);
  EXPECT_TRUE(tracker.trajectories()[1].Valid(0));
  EXPECT_EQ(tracker.trajectories()[1].label, "M002");
}

TEST(Tracker, PredictsConstantVelocityThroughAGap) {
  Tracker tracker(TrackerOptions{});
  FrameSet3D set;
  set.points.resize(1);
  set.points[0].camera_mask = 0b111;  // Three rays: the slot is confirmed.
  for (int f = 0; f < 3; ++f) {
    set.points[0].position_world_mm = Eigen::Vector3d(10.0 * f, 100.0, 1000.0 - 5.0 * f);
    tracker.AddFrame(set);
  }
  std::vector<Eigen::Vector3d> predicted;
  tracker.Predict(&predicted);
  ASSERT_EQ(predicted.size(), 1u);
  EXPECT_LT((predicted[0] - Eigen::Vector3d(30.0, 100.0, 985.0)).norm(), 1e-9);
  // Two empty frames: the slot is predicted three steps on.
  tracker.AddFrame(FrameSet3D{});
  tracker.AddFrame(FrameSet3D{});
  tracker.Predict(&predicted);
  ASSERT_EQ(predicted.size(), 1u);
  EXPECT_LT((predicted[0] - Eigen::Vector3d(50.0, 100.0, 975.0)).norm(), 1e-9);
  // Beyond max_gap_frames the slot is no longer predicted.
  for (int f = 0; f < 10; ++f) tracker.AddFrame(FrameSet3D{});
  tracker.Predict(&predicted);
  EXPECT_TRUE(predicted.empty());
  // The ended trajectory keeps its three samples only, not the gap after them.
  ASSERT_EQ(tracker.trajectories().size(), 1u);
  EXPECT_EQ(tracker.trajectories()[0].positions_world_mm.size(), 3u);
}

TEST(Tracker, TwoRayOnlySlotsAreNotPredicted) {
  Tracker tracker(TrackerOptions{});
  FrameSet3D set;
  set.points.resize(1);
  set.points[0].camera_mask = 0b11;  // Only ever two rays: a possible ghost.
  for (int f = 0; f < 5; ++f) {
    set.points[0].position_world_mm = Eigen::Vector3d(5.0 * f, 0.0, 1000.0);
    tracker.AddFrame(set);
  }
  std::vector<Eigen::Vector3d> predicted;
  tracker.Predict(&predicted);
  EXPECT_TRUE(predicted.empty());
  set.points[0].camera_mask = 0b111;
  tracker.AddFrame(set);
  tracker.Predict(&predicted);
  EXPECT_EQ(predicted.size(), 1u);
}

}  // namespace
}  // namespace mocap
