// SPDX-License-Identifier: Apache-2.0
// Tests of correspondence + triangulation on synthetic frame sets with known 3D truth.
#include "triangulation/reconstructor.h"

#include <cstdio>
#include <random>

#include <gtest/gtest.h>

#include "test_rig.h"

namespace mocap::triangulation {
namespace {

using testing::RingRig;

struct Scene {
  std::vector<Eigen::Vector3d> points_world_mm;
  std::vector<uint64_t> visible_mask;  // Cameras that see each point.
  FrameSet2D frame_set;
};

// Points spread like markers on a body (a 0.6 x 0.4 x 1.7 m box), each hidden from each
// camera with probability `hide`, centroid noise sigma_px, plus `strays` random 2D spots per
// camera; centroids are shuffled so order carries no information.
Scene MakeScene(const std::vector<CameraModel>& cameras, int num_points, double hide,
                double sigma_px, int strays, uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> ux(-300, 300), uy(-200, 200), uz(50, 1750), u01(0, 1);
  std::normal_distribution<double> noise(0.0, sigma_px);
  Scene s;
  s.frame_set.cameras.resize(cameras.size());
  for (auto& c : s.frame_set.cameras) c.present = true;
  for (int p = 0; p < num_points; ++p) {
    // Keep points at least 25 mm apart, as markers are.
    Eigen::Vector3d x;
    bool ok = false;
    while (!ok) {
      x = Eigen::Vector3d(ux(rng), uy(rng), uz(rng));
      ok = true;
      for (const auto& q : s.points_world_mm) ok = ok && (q - x).norm() > 25.0;
    }
    s.points_world_mm.push_back(x);
    uint64_t mask = 0;
    for (size_t c = 0; c < cameras.size(); ++c) {
      if (u01(rng) < hide) continue;
      const auto pixel = cameras[c].ProjectFromWorld(x);
      if (!pixel || !cameras[c].InImage(*pixel)) continue;
      Centroid centroid;
      centroid.x_px = pixel->x() + noise(rng);
      centroid.y_px = pixel->y() + noise(rng);
      s.frame_set.cameras[c].centroids.push_back(centroid);
      mask |= uint64_t{1} << c;
    }
    s.visible_mask.push_back(mask);
  }
  for (size_t c = 0; c < cameras.size(); ++c) {
    std::uniform_real_distribution<double> px(20, 2020), py(20, 1060);
    for (int k = 0; k < strays; ++k) {
      Centroid centroid;
      centroid.x_px = px(rng);
      centroid.y_px = py(rng);
      s.frame_set.cameras[c].centroids.push_back(centroid);
    }
    std::shuffle(s.frame_set.cameras[c].centroids.begin(), s.frame_set.cameras[c].centroids.end(),
                 rng);
  }
  return s;
}

struct Score {
  int truth_seen2 = 0, found2 = 0;  // True points seen by >= 2 cameras, and found within 2 mm.
  int truth_seen3 = 0, found3 = 0;
  int ghosts = 0, points = 0;
  double sum_sq_err = 0.0;
};

Score Evaluate(const Scene& s, const FrameSet3D& out) {
  Score score;
  score.points = static_cast<int>(out.points.size());
  std::vector<bool> matched(s.points_world_mm.size(), false);
  for (const auto& p : out.points) {
    double best = 1e9;
    int best_i = -1;
    for (size_t i = 0; i < s.points_world_mm.size(); ++i) {
      const double d = (p.position_world_mm - s.points_world_mm[i]).norm();
      if (d < best) {
        best = d;
        best_i = static_cast<int>(i);
      }
    }
    if (best > 2.0) {
      ++score.ghosts;
    } else if (!matched[best_i]) {
      matched[best_i] = true;
      score.sum_sq_err += best * best;
    }
  }
  for (size_t i = 0; i < s.points_world_mm.size(); ++i) {
    const int seen = __builtin_popcountll(s.visible_mask[i]);
    if (seen >= 2) {
      ++score.truth_seen2;
      score.found2 += matched[i] ? 1 : 0;
    }
    if (seen >= 3) {
      ++score.truth_seen3;
      score.found3 += matched[i] ? 1 : 0;
    }
  }
  return score;
}

TEST(Reconstructor, RecoversEveryPointSeenByThreeCamerasWithoutGhosts) {
  const auto cameras = RingRig(8);
  Reconstructor reconstructor(cameras, ReconstructorOptions{});
  Score total;
  for (uint32_t seed = 1; seed <= 20; ++seed) {
    const Scene s = MakeScene(cameras, 72, 0.35, 0.05, 3, seed);
    FrameSet3D out;
    reconstructor.Reconstruct(s.frame_set, &out);
    const Score sc = Evaluate(s, out);
    total.truth_seen2 += sc.truth_seen2;
    total.found2 += sc.found2;
    total.truth_seen3 += sc.truth_seen3;
    total.found3 += sc.found3;
    total.ghosts += sc.ghosts;
    total.points += sc.points;
    total.sum_sq_err += sc.sum_sq_err;
  }
  std::printf("found3 %d/%d found2 %d/%d ghosts %d/%d rmse %.4f\n", total.found3, total.truth_seen3,
              total.found2, total.truth_seen2, total.ghosts, total.points,
              std::sqrt(total.sum_sq_err / total.found2));
  EXPECT_GE(total.found3, total.truth_seen3 * 0.995) << total.found3 << "/" << total.truth_seen3;
  EXPECT_GE(total.found2, total.truth_seen2 * 0.97) << total.found2 << "/" << total.truth_seen2;
  EXPECT_LE(total.ghosts, total.points / 200) << total.ghosts << " ghosts in " << total.points;
  // 0.05 px of centroid noise at ~4 m is ~0.15 mm per ray.
  EXPECT_LT(std::sqrt(total.sum_sq_err / total.found2), 0.2);
}

TEST(Reconstructor, ReportsResidualAndContributingCameras) {
  const auto cameras = RingRig(6);
  Reconstructor reconstructor(cameras, ReconstructorOptions{});
  const Eigen::Vector3d truth(50.0, -80.0, 1000.0);
  FrameSet2D set;
  set.cameras.resize(6);
  for (int c = 0; c < 6; ++c) {
    set.cameras[c].present = (c != 4);  // Camera 4's frame was dropped.
    if (c == 2) continue;               // Camera 2 does not see the marker.
    const auto pixel = cameras[c].ProjectFromWorld(truth);
    set.cameras[c].centroids.push_back({pixel->x(), pixel->y(), 20.f, 200.f, 1.f, {}});
  }
  FrameSet3D out;
  reconstructor.Reconstruct(set, &out);
  ASSERT_EQ(out.points.size(), 1u);
  EXPECT_LT((out.points[0].position_world_mm - truth).norm(), 1e-6);
  EXPECT_EQ(out.points[0].camera_mask, 0b101011u);
  EXPECT_EQ(out.points[0].NumCameras(), 4);
  EXPECT_LT(out.points[0].residual_px, 1e-6);
}

TEST(Reconstructor, OutlierRayIsDroppedAndPointStaysAccurate) {
  const auto cameras = RingRig(8);
  Reconstructor reconstructor(cameras, ReconstructorOptions{});
  const Eigen::Vector3d truth(-150.0, 60.0, 1300.0);
  FrameSet2D set;
  set.cameras.resize(8);
  for (int c = 0; c < 8; ++c) {
    set.cameras[c].present = true;
    auto pixel = *cameras[c].ProjectFromWorld(truth);
    if (c == 3) pixel += Eigen::Vector2d(1.6, 0.0);  // A merged blob pulls this centroid.
    set.cameras[c].centroids.push_back({pixel.x(), pixel.y(), 20.f, 200.f, 1.f, {}});
  }
  FrameSet3D out;
  reconstructor.Reconstruct(set, &out);
  ASSERT_EQ(out.points.size(), 1u);
  EXPECT_EQ(out.points[0].camera_mask & (1u << 3), 0u);
  EXPECT_EQ(out.points[0].NumCameras(), 7);
  EXPECT_LT((out.points[0].position_world_mm - truth).norm(), 1e-4);
}

// Two markers in one epipolar plane of cameras 0 and 1, seen by those two cameras only: each
// centroid lies on the epipolar lines of both centroids of the other camera, so the pairing
// a0-a1 / b0-b1 is as consistent as a0-b1 / b0-a1.
struct AmbiguousPair {
  std::vector<CameraModel> cameras = RingRig(8);
  Eigen::Vector3d a{0.0, 0.0, 1000.0};
  Eigen::Vector3d b;
  FrameSet2D set;

  AmbiguousPair() {
    const Eigen::Vector3d baseline =
        (cameras[1].center_in_world() - cameras[0].center_in_world()).normalized();
    b = a + 80.0 * baseline;
    set.cameras.resize(8);
    for (int c = 0; c < 8; ++c) set.cameras[c].present = true;
    for (int c : {0, 1}) {
      for (const Eigen::Vector3d& x : {a, b}) {
        const auto pixel = *cameras[c].ProjectFromWorld(x);
        set.cameras[c].centroids.push_back({pixel.x(), pixel.y(), 20.f, 200.f, 1.f, {}});
      }
    }
  }
};

TEST(Reconstructor, MergedAndEdgeCentroidsGiveNoRays) {
  const auto cameras = RingRig(4);
  Reconstructor reconstructor(cameras, ReconstructorOptions{});
  const Eigen::Vector3d truth(0.0, 100.0, 900.0);
  FrameSet2D set;
  set.cameras.resize(4);
  for (int c = 0; c < 4; ++c) {
    set.cameras[c].present = true;
    const auto pixel = *cameras[c].ProjectFromWorld(truth);
    Centroid centroid{pixel.x(), pixel.y(), 20.f, 200.f, 1.f, {}};
    if (c == 1) centroid.quality = CentroidQuality::kMerged;
    if (c == 2) centroid.quality = CentroidQuality::kTouchesEdge;
    set.cameras[c].centroids.push_back(centroid);
  }
  FrameSet3D out;
  reconstructor.Reconstruct(set, &out);
  ASSERT_EQ(out.points.size(), 1u);
  EXPECT_EQ(out.points[0].camera_mask, 0b1001u);
}

TEST(Reconstructor, StrayPairThatEveryOtherCameraContradictsIsRejected) {
  const auto cameras = RingRig(8);
  Reconstructor reconstructor(cameras, ReconstructorOptions{});
  // Two stray spots in cameras 0 and 1 that happen to be epipolar-consistent: a point that
  // all six other cameras have in view and none sees.
  const Eigen::Vector3d phantom(-200.0, 300.0, 1500.0);
  FrameSet2D set;
  set.cameras.resize(8);
  for (int c = 0; c < 8; ++c) set.cameras[c].present = true;
  for (int c : {0, 1}) {
    const auto pixel = *cameras[c].ProjectFromWorld(phantom);
    set.cameras[c].centroids.push_back({pixel.x(), pixel.y(), 5.f, 120.f, 1.f, {}});
  }
  FrameSet3D out;
  reconstructor.Reconstruct(set, &out);
  EXPECT_TRUE(out.points.empty());
  // The same two rays continuing a tracked marker are occlusion, not a contradiction.
  const std::vector<Eigen::Vector3d> predicted = {phantom + Eigen::Vector3d(2.0, 0.0, 0.0)};
  reconstructor.Reconstruct(set, &out, predicted);
  ASSERT_EQ(out.points.size(), 1u);
  EXPECT_LT((out.points[0].position_world_mm - phantom).norm(), 1e-6);
}

TEST(Reconstructor, AmbiguousTwoRayPairNeedsAPrediction) {
  AmbiguousPair scene;
  ReconstructorOptions options;
  options.max_two_ray_miss_fraction = 1.0;  // Only the ambiguity is under test here.
  Reconstructor reconstructor(scene.cameras, options);
  FrameSet3D out;
  reconstructor.Reconstruct(scene.set, &out);
  // Without a prediction nothing may be accepted blindly.
  EXPECT_TRUE(out.points.empty()) << out.points.size() << " points from an ambiguous pairing";
  const std::vector<Eigen::Vector3d> predicted = {scene.a + Eigen::Vector3d(1.0, -1.0, 2.0),
                                                  scene.b + Eigen::Vector3d(-2.0, 0.0, 1.0)};
  reconstructor.Reconstruct(scene.set, &out, predicted);
  ASSERT_EQ(out.points.size(), 2u);
  for (const auto& p : out.points) {
    EXPECT_LT(
        std::min((p.position_world_mm - scene.a).norm(), (p.position_world_mm - scene.b).norm()),
        1e-3);
  }
}

TEST(Reconstructor, SingleCameraAndNoCamerasGiveNoPoints) {
  const auto cameras = RingRig(4);
  Reconstructor reconstructor(cameras, ReconstructorOptions{});
  FrameSet2D set;
  set.cameras.resize(4);
  set.cameras[0].present = true;
  set.cameras[0].centroids.push_back({1000.0, 500.0, 20.f, 200.f, 1.f, {}});
  FrameSet3D out;
  reconstructor.Reconstruct(set, &out);
  EXPECT_TRUE(out.points.empty());
  reconstructor.Reconstruct(FrameSet2D{}, &out);
  EXPECT_TRUE(out.points.empty());
}

TEST(ReconstructorOptions, CheckNamesTheBadField) {
  ReconstructorOptions options;
  options.min_cameras = 1;
  const Status status = options.Check();
  EXPECT_FALSE(status.ok());
  EXPECT_NE(status.message().find("min_cameras"), std::string::npos);
}

}  // namespace
}  // namespace mocap::triangulation
