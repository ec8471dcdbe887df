// SPDX-License-Identifier: Apache-2.0
// Tests of gap filling against ground truth: rigid clusters with a static trial (the seed's
// method), smooth curves (spline), a follower marker (pattern), auto, and real walking data.
#include "core/gap_fill.h"

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <map>
#include <random>
#include <string>
#include <vector>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <Eigen/Geometry>

#include "core/c3d_reader.h"

namespace mocap {
namespace {

using ::testing::AllOf;
using ::testing::HasSubstr;

constexpr double kRateHz = 120.0;
constexpr double kNoiseMm = 0.05;

// A smooth "random" signal: a sum of three sinusoids with random frequency and phase.
struct Wiggle {
  std::array<double, 3> amplitude{};
  std::array<double, 3> frequency_hz{};
  std::array<double, 3> phase{};

  static Wiggle Random(std::mt19937& rng, double amplitude, double max_hz) {
    std::uniform_real_distribution<double> unit(0.0, 1.0);
    Wiggle w;
    for (int i = 0; i < 3; ++i) {
      w.amplitude[i] = amplitude * (0.3 + 0.7 * unit(rng)) / 2;
      w.frequency_hz[i] = max_hz * (0.2 + 0.8 * unit(rng));
      w.phase[i] = 2 * M_PI * unit(rng);
    }
    return w;
  }
  double operator()(double t) const {
    double v = 0;
    for (int i = 0; i < 3; ++i)
      v += amplitude[i] * std::sin(2 * M_PI * frequency_hz[i] * t + phase[i]);
    return v;
  }
};

struct WiggleVector {
  std::array<Wiggle, 3> axes;
  static WiggleVector Random(std::mt19937& rng, double amplitude, double max_hz) {
    return {{Wiggle::Random(rng, amplitude, max_hz), Wiggle::Random(rng, amplitude, max_hz),
             Wiggle::Random(rng, amplitude, max_hz)}};
  }
  Eigen::Vector3d operator()(double t) const { return {axes[0](t), axes[1](t), axes[2](t)}; }
};

// A rigid segment: markers fixed in the segment frame, the segment moving smoothly (random
// rotation of up to about a radian and translation of hundreds of mm, under 1 Hz).
struct Segment {
  std::vector<std::string> labels;
  std::vector<Eigen::Vector3d> markers_in_segment_mm;
  WiggleVector rotation_rad;
  WiggleVector translation_mm;
  Eigen::Vector3d base_mm = Eigen::Vector3d::Zero();

  Eigen::Isometry3d WorldFromSegment(double t) const {
    const Eigen::Vector3d rv = rotation_rad(t);
    Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
    if (rv.norm() > 0) pose.linear() = Eigen::AngleAxisd(rv.norm(), rv.normalized()).matrix();
    pose.translation() = base_mm + translation_mm(t);
    return pose;
  }
};

// Truth (noise-free) and measured (noise added) takes of some segments, plus a static trial of
// the same markers standing still (the segments at t = 0, with noise).
struct Scene {
  MarkerTake truth;
  MarkerTake measured;
  MarkerTake static_trial;
};

Scene MakeScene(const std::vector<Segment>& segments, int64_t frames, uint32_t seed) {
  Scene scene;
  std::vector<std::string> labels;
  for (const Segment& s : segments) labels.insert(labels.end(), s.labels.begin(), s.labels.end());
  for (MarkerTake* take : {&scene.truth, &scene.measured, &scene.static_trial}) {
    take->rate_hz = kRateHz;
    take->labels = labels;
  }
  scene.truth.Resize(frames);
  scene.measured.Resize(frames);
  scene.static_trial.Resize(60);
  std::mt19937 rng(seed);
  std::normal_distribution<double> noise(0.0, kNoiseMm);
  auto noisy = [&](const Eigen::Vector3d& p) {
    return Eigen::Vector3d(p + Eigen::Vector3d(noise(rng), noise(rng), noise(rng)));
  };
  for (int64_t r = 0; r < frames; ++r) {
    const double t = static_cast<double>(r) / kRateHz;
    int point = 0;
    for (const Segment& s : segments) {
      const Eigen::Isometry3d world_from_segment = s.WorldFromSegment(t);
      for (const Eigen::Vector3d& m : s.markers_in_segment_mm) {
        const Eigen::Vector3d p = world_from_segment * m;
        scene.truth.at(r, point) = {p.cast<float>(), 0.5f, 0x3};
        scene.measured.at(r, point) = {noisy(p).cast<float>(), 0.5f, 0x3};
        ++point;
      }
    }
  }
  for (int64_t r = 0; r < scene.static_trial.num_frames; ++r) {
    int point = 0;
    for (const Segment& s : segments) {
      const Eigen::Isometry3d world_from_segment = s.WorldFromSegment(0.0);
      for (const Eigen::Vector3d& m : s.markers_in_segment_mm) {
        scene.static_trial.at(r, point++) = {noisy(world_from_segment * m).cast<float>(), 0.5f,
                                             0x3};
      }
    }
  }
  return scene;
}

int PointIndex(const MarkerTake& take, const std::string& label) {
  for (int p = 0; p < take.num_points(); ++p) {
    if (take.labels[p] == label) return p;
  }
  ADD_FAILURE() << "no marker " << label;
  return 0;
}

void Cut(MarkerTake& take, int point, int64_t first_row, int64_t frames) {
  for (int64_t r = first_row; r < first_row + frames; ++r) take.at(r, point) = {};
}

// RMS distance between `filled` and `truth` over the gap's rows.
double GapRmsMm(const MarkerTake& filled, const MarkerTake& truth, int point, int64_t first_row,
                int64_t frames) {
  double sum_sq = 0;
  for (int64_t r = first_row; r < first_row + frames; ++r) {
    sum_sq += (filled.at(r, point).position_mm - truth.at(r, point).position_mm)
                  .cast<double>()
                  .squaredNorm();
  }
  return std::sqrt(sum_sq / static_cast<double>(frames));
}

// The "thigh": five markers moving rigidly; A0 is the one that goes missing.
Segment ThighSegment(std::mt19937& rng) {
  Segment s;
  s.labels = {"A0", "A1", "A2", "A3", "A4"};
  s.markers_in_segment_mm = {{60, 0, 0}, {-50, 40, 10}, {0, -60, 30}, {-20, 30, -80}, {40, 50, 90}};
  s.rotation_rad = WiggleVector::Random(rng, 1.0, 0.6);
  s.translation_mm = WiggleVector::Random(rng, 500.0, 0.8);
  s.base_mm = {0, 0, 1000};
  return s;
}

// The thigh plus a "shank" of four markers whose origin sits 70 mm beyond A0 along the thigh's
// x axis, sliding up to ~60 mm and turning on its own against the thigh: its markers are nearer
// A0 (40-110 mm) than some of A0's own neighbours, but move differently.
Scene MakeThighShankScene(int64_t frames, uint32_t seed, int thigh_markers = 5) {
  std::mt19937 rng(seed);
  Segment thigh = ThighSegment(rng);
  thigh.labels.resize(static_cast<size_t>(thigh_markers));
  thigh.markers_in_segment_mm.resize(static_cast<size_t>(thigh_markers));
  const WiggleVector shank_rotation = WiggleVector::Random(rng, 1.5, 0.9);
  const WiggleVector slide_mm = WiggleVector::Random(rng, 60.0, 1.2);
  const std::vector<Eigen::Vector3d> shank_in_shank = {
      {30, 0, 0}, {0, 30, 20}, {0, -30, -20}, {-10, 0, 40}};
  const std::vector<std::string> shank_labels = {"B0", "B1", "B2", "B3"};

  Scene scene;
  std::vector<std::string> labels = thigh.labels;
  labels.insert(labels.end(), shank_labels.begin(), shank_labels.end());
  for (MarkerTake* take : {&scene.truth, &scene.measured, &scene.static_trial}) {
    take->rate_hz = kRateHz;
    take->labels = labels;
  }
  scene.truth.Resize(frames);
  scene.measured.Resize(frames);
  scene.static_trial.Resize(60);
  std::normal_distribution<double> noise(0.0, kNoiseMm);
  auto positions = [&](double t) {
    std::vector<Eigen::Vector3d> p;
    const Eigen::Isometry3d world_from_thigh = thigh.WorldFromSegment(t);
    for (const Eigen::Vector3d& m : thigh.markers_in_segment_mm) p.push_back(world_from_thigh * m);
    // Shank origin 130 mm from the thigh origin along its x axis (70 mm beyond A0), sliding.
    const Eigen::Vector3d origin = world_from_thigh * (Eigen::Vector3d(130, 0, 0) + slide_mm(t));
    const Eigen::Vector3d rv = shank_rotation(t);
    const Eigen::Matrix3d rotation =
        world_from_thigh.linear() * Eigen::AngleAxisd(rv.norm(), rv.normalized()).matrix();
    for (const Eigen::Vector3d& m : shank_in_shank) p.push_back(rotation * m + origin);
    return p;
  };
  auto noisy = [&](const Eigen::Vector3d& p) {
    return Eigen::Vector3d(p + Eigen::Vector3d(noise(rng), noise(rng), noise(rng)));
  };
  for (int64_t r = 0; r < frames; ++r) {
    const std::vector<Eigen::Vector3d> p = positions(static_cast<double>(r) / kRateHz);
    for (int i = 0; i < static_cast<int>(p.size()); ++i) {
      scene.truth.at(r, i) = {p[static_cast<size_t>(i)].cast<float>(), 0.5f, 0x3};
      scene.measured.at(r, i) = {noisy(p[static_cast<size_t>(i)]).cast<float>(), 0.5f, 0x3};
    }
  }
  const std::vector<Eigen::Vector3d> standing = positions(0.0);
  for (int64_t r = 0; r < scene.static_trial.num_frames; ++r) {
    for (int i = 0; i < static_cast<int>(standing.size()); ++i) {
      scene.static_trial.at(r, i) = {noisy(standing[static_cast<size_t>(i)]).cast<float>(), 0.5f,
                                     0x3};
    }
  }
  return scene;
}

GapFillOptions Method(GapFillMethod method) {
  GapFillOptions options;
  options.method = method;
  return options;
}

GapFillResult MustFill(const MarkerTake& take, const MarkerTake* static_trial,
                       const GapFillOptions& options) {
  StatusOr<GapFillResult> result = FillGaps(take, static_trial, options);
  EXPECT_TRUE(result.ok()) << result.message();
  return result.ok() ? std::move(result).value() : GapFillResult{};
}

TEST(FindGaps, BracketedRunsOnlyLeadingAndTrailingAbsenceIsNoGap) {
  MarkerTake take;
  take.rate_hz = 100;
  take.labels = {"a", "b"};
  take.Resize(20);
  for (int64_t r = 0; r < 20; ++r) take.at(r, 0).residual_mm = 1;
  for (int64_t r = 3; r < 17; ++r) take.at(r, 1).residual_mm = 1;
  Cut(take, 0, 5, 3);   // Gap of 3 at rows 5-7.
  Cut(take, 0, 10, 1);  // Gap of 1 at row 10.
  Cut(take, 1, 8, 2);   // Gap of 2; b is absent at rows 0-2 and 17-19 (not gaps).
  Cut(take, 0, 18, 2);  // Trailing: not a gap.
  const std::vector<Gap> gaps = FindGaps(take);
  ASSERT_EQ(gaps.size(), 3u);
  EXPECT_EQ(gaps[0].point, 0);
  EXPECT_EQ(gaps[0].first_row, 5);
  EXPECT_EQ(gaps[0].num_frames, 3);
  EXPECT_EQ(gaps[1].first_row, 10);
  EXPECT_EQ(gaps[1].num_frames, 1);
  EXPECT_EQ(gaps[2].point, 1);
  EXPECT_EQ(gaps[2].first_row, 8);
  EXPECT_EQ(gaps[2].last_row(), 9);
}

// The threshold: gaps of 0.1-1 s cut into a marker with rigid neighbours are filled by
// the seed's method with RMS error <= 1 mm.
TEST(RigidFill, GapsOfTenthToOneSecondWithinOneMillimetre) {
  Scene scene = MakeThighShankScene(720, 7);
  const int a0 = PointIndex(scene.measured, "A0");
  const std::vector<std::pair<int64_t, int64_t>> cuts = {
      {100, 12}, {200, 30}, {320, 60}, {480, 120}};
  for (const auto& [row, frames] : cuts) Cut(scene.measured, a0, row, frames);
  const GapFillResult result =
      MustFill(scene.measured, &scene.static_trial, Method(GapFillMethod::kRigid));
  ASSERT_EQ(result.gaps.size(), cuts.size());
  for (size_t i = 0; i < cuts.size(); ++i) {
    const auto [row, frames] = cuts[i];
    const GapReport& report = result.gaps[i];
    ASSERT_EQ(report.method, GapFillMethod::kRigid) << report.reason;
    EXPECT_EQ(report.gap.first_row, row);
    EXPECT_EQ(report.gap.num_frames, frames);
    EXPECT_EQ(report.first_frame, scene.measured.first_frame + row);
    // Only markers of the thigh, never the nearer shank markers that move differently.
    ASSERT_EQ(report.neighbours.size(), 3u);
    for (const std::string& n : report.neighbours) {
      EXPECT_THAT(n, AllOf(testing::StartsWith("A"), testing::Ne("A0")));
    }
    const double rms = GapRmsMm(result.take, scene.truth, a0, row, frames);
    std::printf(
        "rigid (static trial) gap %3lld frames (%.2f s): RMS %.3f mm, neighbours %s %s %s\n",
        static_cast<long long>(frames), static_cast<double>(frames) / kRateHz, rms,
        report.neighbours[0].c_str(), report.neighbours[1].c_str(), report.neighbours[2].c_str());
    EXPECT_LE(rms, 1.0);
  }
  EXPECT_EQ(result.num_filled, 4);
  EXPECT_EQ(result.num_unfilled, 0);
}

// The blend: the first and last filled samples continue the measured curve; the jump from the
// last measured sample into the gap matches the true motion over that frame.
TEST(RigidFill, BlendLeavesNoStepAtTheEnds) {
  Scene scene = MakeThighShankScene(720, 11);
  const int a0 = PointIndex(scene.measured, "A0");
  Cut(scene.measured, a0, 300, 90);
  // A static trial offset by a few mm from the take (marker re-stuck, skin): the rigid
  // prediction is then off at the ends and the blend has work to do.
  MarkerTake shifted_static = scene.static_trial;
  for (int64_t r = 0; r < shifted_static.num_frames; ++r) {
    shifted_static.at(r, a0).position_mm += Eigen::Vector3f(3, -2, 1);
  }
  const GapFillResult result =
      MustFill(scene.measured, &shifted_static, Method(GapFillMethod::kRigid));
  ASSERT_EQ(result.gaps.size(), 1u);
  ASSERT_TRUE(result.gaps[0].filled()) << result.gaps[0].reason;
  EXPECT_GT(result.gaps[0].start_offset_mm, 1.0);  // The prediction alone had a step.
  auto step_error = [&](int64_t inside, int64_t outside) {
    const Eigen::Vector3f filled_step =
        result.take.at(inside, a0).position_mm - scene.measured.at(outside, a0).position_mm;
    const Eigen::Vector3f true_step =
        scene.truth.at(inside, a0).position_mm - scene.truth.at(outside, a0).position_mm;
    return (filled_step - true_step).norm();
  };
  // Noise is 0.05 mm per coordinate on each sample involved.
  EXPECT_LT(step_error(300, 299), 0.4);
  EXPECT_LT(step_error(389, 390), 0.4);
}

TEST(RigidFill, OnlyTwoRigidNeighboursIsReportedUnfilled) {
  Scene scene = MakeThighShankScene(480, 3, /*thigh_markers=*/3);
  const int a0 = PointIndex(scene.measured, "A0");
  Cut(scene.measured, a0, 200, 60);
  const GapFillResult result =
      MustFill(scene.measured, &scene.static_trial, Method(GapFillMethod::kRigid));
  ASSERT_EQ(result.gaps.size(), 1u);
  EXPECT_FALSE(result.gaps[0].filled());
  EXPECT_THAT(result.gaps[0].reason,
              AllOf(HasSubstr("fewer than three rigid neighbours valid through the gap"),
                    HasSubstr("found 2: A")));
  EXPECT_EQ(result.num_unfilled, 1);
  // Unfilled samples stay invalid.
  EXPECT_FALSE(result.take.at(230, a0).valid());
}

TEST(RigidFill, NeighbourMissingDuringTheGapDoesNotCount) {
  Scene scene = MakeThighShankScene(480, 5, /*thigh_markers=*/4);
  const int a0 = PointIndex(scene.measured, "A0");
  Cut(scene.measured, a0, 200, 60);
  Cut(scene.measured, PointIndex(scene.measured, "A2"), 250, 3);
  const GapFillResult result =
      MustFill(scene.measured, &scene.static_trial, Method(GapFillMethod::kRigid));
  ASSERT_EQ(result.gaps.size(), 2u);  // A0's gap and A2's.
  EXPECT_THAT(result.gaps[0].reason,
              HasSubstr("fewer than three rigid neighbours valid through the gap (found 2"));
}

TEST(RigidFill, CollinearNeighboursAreRefused) {
  std::mt19937 rng(9);
  Segment s = ThighSegment(rng);
  s.markers_in_segment_mm = {{0, 60, 0}, {-50, 0, 0}, {0, 0, 0}, {50, 0, 0}};
  s.labels = {"A0", "A1", "A2", "A3"};
  Scene scene = MakeScene({s}, 480, 9);
  Cut(scene.measured, 0, 200, 60);
  const GapFillResult result =
      MustFill(scene.measured, &scene.static_trial, Method(GapFillMethod::kRigid));
  ASSERT_EQ(result.gaps.size(), 1u);
  EXPECT_FALSE(result.gaps[0].filled());
  EXPECT_THAT(result.gaps[0].reason, HasSubstr("collinear"));
}

TEST(RigidFill, AdjacentFramesReferenceNeedsNoStaticTrial) {
  Scene scene = MakeThighShankScene(720, 13);
  const int a0 = PointIndex(scene.measured, "A0");
  Cut(scene.measured, a0, 300, 120);
  // Without a static trial the default reference has nothing to work from.
  const GapFillResult without = MustFill(scene.measured, nullptr, Method(GapFillMethod::kRigid));
  ASSERT_EQ(without.gaps.size(), 1u);
  EXPECT_THAT(without.gaps[0].reason, HasSubstr("no static trial given"));

  GapFillOptions options = Method(GapFillMethod::kRigid);
  options.rigid_reference = RigidReference::kAdjacentFrames;
  const GapFillResult result = MustFill(scene.measured, nullptr, options);
  ASSERT_TRUE(result.gaps[0].filled()) << result.gaps[0].reason;
  const double rms = GapRmsMm(result.take, scene.truth, a0, 300, 120);
  std::printf("rigid (adjacent frames) gap 120 frames: RMS %.3f mm\n", rms);
  EXPECT_LE(rms, 1.0);
}

TEST(RigidFill, StaticTrialMatchedByLabelNotOrder) {
  Scene scene = MakeThighShankScene(480, 17);
  const int a0 = PointIndex(scene.measured, "A0");
  Cut(scene.measured, a0, 200, 60);
  // The static trial's points in reverse order.
  MarkerTake reversed = scene.static_trial;
  const int n = reversed.num_points();
  for (int64_t r = 0; r < reversed.num_frames; ++r) {
    for (int p = 0; p < n; ++p) {
      reversed.at(r, p) = scene.static_trial.at(r, n - 1 - p);
      reversed.labels[static_cast<size_t>(p)] =
          scene.static_trial.labels[static_cast<size_t>(n - 1 - p)];
    }
  }
  const GapFillResult result = MustFill(scene.measured, &reversed, Method(GapFillMethod::kRigid));
  ASSERT_TRUE(result.gaps[0].filled()) << result.gaps[0].reason;
  EXPECT_LE(GapRmsMm(result.take, scene.truth, a0, 200, 60), 1.0);

  // A static trial without the missing marker: the reason names it.
  MarkerTake partial = scene.static_trial;
  partial.labels[static_cast<size_t>(a0)] = "renamed";
  const GapFillResult missing = MustFill(scene.measured, &partial, Method(GapFillMethod::kRigid));
  EXPECT_THAT(missing.gaps[0].reason, HasSubstr("static trial has no marker 'A0'"));
}

TEST(FilledSamples, AreMarkedComputedAndMeasuredOnesUntouched) {
  Scene scene = MakeThighShankScene(480, 19);
  const int a0 = PointIndex(scene.measured, "A0");
  Cut(scene.measured, a0, 200, 30);
  const GapFillResult result =
      MustFill(scene.measured, &scene.static_trial, Method(GapFillMethod::kRigid));
  for (int64_t r = 0; r < scene.measured.num_frames; ++r) {
    for (int p = 0; p < scene.measured.num_points(); ++p) {
      const MarkerTake::Sample& out = result.take.at(r, p);
      if (p == a0 && r >= 200 && r < 230) {
        EXPECT_EQ(out.residual_mm, 0.0f);
        EXPECT_EQ(out.camera_mask, 0u);
        EXPECT_TRUE(out.valid());
      } else {
        const MarkerTake::Sample& in = scene.measured.at(r, p);
        EXPECT_EQ(out.residual_mm, in.residual_mm);
        EXPECT_EQ(out.camera_mask, in.camera_mask);
        EXPECT_EQ(out.position_mm, in.position_mm);
      }
    }
  }
}

// A smooth trajectory (motion under 1 Hz, hundreds of mm): short gaps bridged by the spline.
TEST(SplineFill, ShortGapsSmallErrorLongGapsRefused) {
  std::mt19937 rng(21);
  Segment s;
  s.labels = {"m"};
  s.markers_in_segment_mm = {{0, 0, 0}};
  s.translation_mm = WiggleVector::Random(rng, 600.0, 1.0);
  Scene scene = MakeScene({s}, 600, 21);
  const std::vector<std::pair<int64_t, int64_t>> cuts = {{50, 2}, {150, 5}, {250, 10}, {400, 30}};
  for (const auto& [row, frames] : cuts) Cut(scene.measured, 0, row, frames);
  const GapFillResult result = MustFill(scene.measured, nullptr, Method(GapFillMethod::kSpline));
  ASSERT_EQ(result.gaps.size(), 4u);
  for (size_t i = 0; i < 3; ++i) {
    const auto [row, frames] = cuts[i];
    ASSERT_EQ(result.gaps[i].method, GapFillMethod::kSpline) << result.gaps[i].reason;
    const double rms = GapRmsMm(result.take, scene.truth, 0, row, frames);
    std::printf("spline gap %2lld frames: RMS %.3f mm\n", static_cast<long long>(frames), rms);
    EXPECT_LE(rms, 0.3);
  }
  EXPECT_FALSE(result.gaps[3].filled());
  EXPECT_THAT(result.gaps[3].reason, HasSubstr("gap longer than spline_max_gap_frames (30 > 10)"));

  // The interpolating cubic passes through the samples: exact on noise-free data, but it
  // carries the noise of the context samples into the gap, which the smoothing quintic averages.
  GapFillOptions cubic = Method(GapFillMethod::kSpline);
  cubic.spline_fit = SplineFit::kInterpolatingCubic;
  MarkerTake clean = scene.truth;
  for (const auto& [row, frames] : cuts) Cut(clean, 0, row, frames);
  const GapFillResult clean_result = MustFill(clean, nullptr, cubic);
  const GapFillResult noisy_result = MustFill(scene.measured, nullptr, cubic);
  for (size_t i = 0; i < 3; ++i) {
    const auto [row, frames] = cuts[i];
    ASSERT_TRUE(clean_result.gaps[i].filled()) << clean_result.gaps[i].reason;
    const double clean_rms = GapRmsMm(clean_result.take, scene.truth, 0, row, frames);
    const double noisy_rms = GapRmsMm(noisy_result.take, scene.truth, 0, row, frames);
    std::printf("interpolating cubic gap %2lld frames: RMS %.4f mm noise-free, %.3f mm noisy\n",
                static_cast<long long>(frames), clean_rms, noisy_rms);
    EXPECT_LE(clean_rms, 0.05);
    EXPECT_LE(noisy_rms, 1.0);
  }

  // One valid sample on a side is not enough for a cubic.
  MarkerTake flicker = scene.measured;
  Cut(flicker, 0, 148, 1);  // Row 149 alone before the gap at 150.
  const GapFillResult refused = MustFill(flicker, nullptr, Method(GapFillMethod::kSpline));
  bool found = false;
  for (const GapReport& g : refused.gaps) {
    if (g.gap.first_row == 150) {
      found = true;
      EXPECT_THAT(g.reason, HasSubstr("fewer than two valid samples on each side"));
    }
  }
  EXPECT_TRUE(found);
}

// A marker that follows another at a slowly varying offset (as a marker near another on soft
// tissue), among markers moving independently.
TEST(PatternFill, FollowsTheCorrelatedMarker) {
  std::mt19937 rng(23);
  std::vector<Segment> segments;
  for (const char* name : {"leader", "other1", "other2"}) {
    Segment s;
    s.labels = {name};
    s.markers_in_segment_mm = {{0, 0, 0}};
    s.translation_mm = WiggleVector::Random(rng, 600.0, 1.0);
    segments.push_back(s);
  }
  Segment follower = segments[0];
  follower.labels = {"follower"};
  follower.base_mm = {40, -30, 20};
  // Same motion as the leader, 55 mm away, plus an offset that drifts by a few mm, slowly.
  const WiggleVector drift = WiggleVector::Random(rng, 6.0, 0.1);
  segments.push_back(follower);
  Scene scene = MakeScene(segments, 600, 23);
  // The drift, applied to truth and measurement alike.
  const int f = 3;
  for (int64_t r = 0; r < 600; ++r) {
    const Eigen::Vector3f d = drift(static_cast<double>(r) / kRateHz).cast<float>();
    scene.truth.at(r, f).position_mm += d;
    scene.measured.at(r, f).position_mm += d;
  }
  Cut(scene.measured, f, 250, 60);
  const GapFillResult result = MustFill(scene.measured, nullptr, Method(GapFillMethod::kPattern));
  ASSERT_EQ(result.gaps.size(), 1u);
  ASSERT_EQ(result.gaps[0].method, GapFillMethod::kPattern) << result.gaps[0].reason;
  EXPECT_THAT(result.gaps[0].neighbours, testing::ElementsAre("leader"));
  const double rms = GapRmsMm(result.take, scene.truth, f, 250, 60);
  std::printf("pattern gap 60 frames: RMS %.3f mm\n", rms);
  EXPECT_LE(rms, 0.5);

  // No marker moves with "other1": refused with the reason.
  MarkerTake alone = scene.truth;
  Cut(alone, 1, 250, 60);
  const GapFillResult refused = MustFill(alone, nullptr, Method(GapFillMethod::kPattern));
  ASSERT_EQ(refused.gaps.size(), 1u);
  EXPECT_THAT(refused.gaps[0].reason, HasSubstr("no marker moves with it"));
}

// A solved-skeleton stand-in: truth plus a constant offset (as a skeleton's marker model is
// never exact); the blend removes the constant part.
class OffsetTruthPredictor : public SkeletonMarkerPredictor {
 public:
  explicit OffsetTruthPredictor(const MarkerTake& truth) : truth_(truth) {}
  std::optional<Eigen::Vector3d> PredictMarker(int point, int64_t row) const override {
    return truth_.at(row, point).position_mm.cast<double>() + Eigen::Vector3d(8, -5, 3);
  }

 private:
  const MarkerTake& truth_;
};

TEST(SkeletonFill, NeedsASolvedSkeletonAndUsesTheHookWhenGiven) {
  Scene scene = MakeThighShankScene(480, 29);
  const int a0 = PointIndex(scene.measured, "A0");
  Cut(scene.measured, a0, 200, 60);
  const GapFillResult without = MustFill(scene.measured, nullptr, Method(GapFillMethod::kSkeleton));
  ASSERT_EQ(without.gaps.size(), 1u);
  EXPECT_FALSE(without.gaps[0].filled());
  EXPECT_THAT(without.gaps[0].reason, HasSubstr("needs a solved skeleton"));

  const OffsetTruthPredictor predictor(scene.truth);
  GapFillOptions options = Method(GapFillMethod::kSkeleton);
  options.skeleton = &predictor;
  const GapFillResult result = MustFill(scene.measured, nullptr, options);
  ASSERT_EQ(result.gaps[0].method, GapFillMethod::kSkeleton) << result.gaps[0].reason;
  EXPECT_NEAR(result.gaps[0].start_offset_mm, std::sqrt(64.0 + 25 + 9), 0.3);
  EXPECT_LE(GapRmsMm(result.take, scene.truth, a0, 200, 60), 0.2);
}

// Auto per gap: short -> spline; long with rigid neighbours -> rigid; long without (a lone
// follower) -> pattern; nothing to follow -> unfilled, with every method's reason.
TEST(AutoFill, ChoosesPerGapAndSaysWhy) {
  Scene scene = MakeThighShankScene(720, 31);
  // Append a follower of B0 (offset 25 mm) and a lone marker on its own path.
  MarkerTake& take = scene.measured;
  std::mt19937 rng(31);
  const WiggleVector lone_path = WiggleVector::Random(rng, 800.0, 1.3);
  MarkerTake extended;
  extended.rate_hz = take.rate_hz;
  extended.labels = take.labels;
  extended.labels.push_back("F");
  extended.labels.push_back("L");
  extended.Resize(take.num_frames);
  MarkerTake truth = extended;
  const int b0 = PointIndex(take, "B0");
  for (int64_t r = 0; r < take.num_frames; ++r) {
    for (int p = 0; p < take.num_points(); ++p) {
      extended.at(r, p) = take.at(r, p);
      truth.at(r, p) = scene.truth.at(r, p);
    }
    const Eigen::Vector3f follower = scene.truth.at(r, b0).position_mm + Eigen::Vector3f(0, 25, 0);
    const Eigen::Vector3f lone =
        (lone_path(static_cast<double>(r) / kRateHz) + Eigen::Vector3d(0, 2000, 1000))
            .cast<float>();
    const int f = take.num_points();
    extended.at(r, f) = truth.at(r, f) = {follower, 0.5f, 1};
    extended.at(r, f + 1) = truth.at(r, f + 1) = {lone, 0.5f, 1};
  }
  const int a0 = PointIndex(extended, "A0");
  const int f = PointIndex(extended, "F");
  const int l = PointIndex(extended, "L");
  Cut(extended, a0, 100, 6);    // Short: spline.
  Cut(extended, a0, 300, 100);  // Long, rigid neighbours: rigid.
  Cut(extended, f, 300, 100);   // Long, no rigid triple: pattern (follows B0).
  Cut(extended, l, 300, 100);   // Long, nothing moves with it: unfilled.
  const GapFillResult result = MustFill(extended, &scene.static_trial, GapFillOptions{});
  ASSERT_EQ(result.gaps.size(), 4u);
  std::map<std::pair<int, int64_t>, const GapReport*> by_gap;
  auto at = [&](int point, int64_t row) { return by_gap[std::make_pair(point, row)]; };
  for (const GapReport& g : result.gaps) by_gap[std::make_pair(g.gap.point, g.gap.first_row)] = &g;
  EXPECT_EQ(at(a0, 100)->method, GapFillMethod::kSpline);
  EXPECT_EQ(at(a0, 300)->method, GapFillMethod::kRigid);
  EXPECT_EQ(at(f, 300)->method, GapFillMethod::kPattern);
  EXPECT_THAT(at(f, 300)->neighbours, testing::ElementsAre("B0"));
  const GapReport& lone = *at(l, 300);
  EXPECT_FALSE(lone.filled());
  EXPECT_THAT(lone.reason, AllOf(HasSubstr("rigid: fewer than three rigid neighbours"),
                                 HasSubstr("pattern: no marker moves with it")));
  EXPECT_LE(GapRmsMm(result.take, truth, a0, 100, 6), 0.3);
  EXPECT_LE(GapRmsMm(result.take, truth, a0, 300, 100), 1.0);
  EXPECT_LE(GapRmsMm(result.take, truth, f, 300, 100), 1.0);

  const std::string table = FormatGapTable(result);
  std::printf("%s", table.c_str());
  EXPECT_THAT(table, AllOf(HasSubstr("spline"), HasSubstr("rigid"), HasSubstr("pattern"),
                           HasSubstr("unfilled: rigid:"), HasSubstr("3 filled, 1 unfilled")));

  // max_gap_frames refuses long gaps whatever the method.
  GapFillOptions capped;
  capped.max_gap_frames = 50;
  const GapFillResult capped_result = MustFill(extended, &scene.static_trial, capped);
  EXPECT_EQ(capped_result.num_filled, 1);
  EXPECT_THAT(capped_result.gaps[1].reason, HasSubstr("gap longer than max_gap_frames (100 > 50)"));
}

TEST(GapFillOptions, CheckNamesTheField) {
  EXPECT_TRUE(GapFillOptions{}.Check().ok());
  GapFillOptions o;
  o.spline_context_frames = 2;
  EXPECT_THAT(o.Check().message(), HasSubstr("spline_context_frames"));
  o = {};
  o.rigid_max_distance_sd_mm = -1;
  EXPECT_THAT(o.Check().message(), HasSubstr("rigid_max_distance_sd_mm"));
  o = {};
  o.rigid_min_triangle_shape = 0.9;
  EXPECT_THAT(o.Check().message(), HasSubstr("rigid_min_triangle_shape"));
  o = {};
  o.method = GapFillMethod::kNone;
  EXPECT_THAT(o.Check().message(), HasSubstr("method"));
  o = {};
  o.max_gap_frames = -3;
  MarkerTake empty;
  empty.rate_hz = 100;
  const StatusOr<GapFillResult> bad = FillGaps(empty, nullptr, o);
  EXPECT_FALSE(bad.ok());
  EXPECT_THAT(bad.message(), HasSubstr("max_gap_frames"));

  MarkerTake broken;
  broken.rate_hz = 100;
  broken.labels = {"a"};
  broken.num_frames = 3;  // No samples.
  const StatusOr<GapFillResult> broken_result = FillGaps(broken, nullptr, GapFillOptions{});
  EXPECT_THAT(broken_result.message(), HasSubstr("take: MarkerTake: samples"));
}

TEST(GapFillMethod, NamesRoundTrip) {
  for (const GapFillMethod m : {GapFillMethod::kAuto, GapFillMethod::kRigid, GapFillMethod::kSpline,
                                GapFillMethod::kPattern, GapFillMethod::kSkeleton}) {
    const StatusOr<GapFillMethod> parsed = ParseGapFillMethod(GapFillMethodName(m));
    ASSERT_TRUE(parsed.ok());
    EXPECT_EQ(*parsed, m);
  }
  EXPECT_THAT(ParseGapFillMethod("cubic").message(), HasSubstr("expected auto, rigid"));
}

// Real walking data from another capture system (60 Hz, Helen Hayes markers, 151 frames).
// Artificial gaps of 0.1-1 s are cut at row 80, one marker at a time, into markers where they
// are valid; the "static trial" is the take's first second (rows 0-59, before every gap; the
// subject walks there, which is fine because the method averages the marker's coordinates in
// its neighbours' frame, which rigidity keeps constant, not its positions). The file's computed
// V* points are left out so they cannot serve as neighbours of the markers they were computed
// from. The Helen Hayes set has three markers per segment at most, so a cut marker never has
// three neighbours on its own segment (the seed's reason for its dense 72-marker set): the
// head and pelvis markers borrow a shoulder or back marker, the feet have no rigid triple.
TEST(RealData, Walk1ErrorsPerMethodAndGapLength) {
  const std::string path = std::string(MOCAP_SHARED_DATA_DIR) + "/c3d/walk1_motion_analysis.c3d";
  if (!std::filesystem::exists(path)) GTEST_SKIP() << "real C3D sample not found at " << path;
  StatusOr<C3dFile> file = ReadC3d(path);
  ASSERT_TRUE(file.ok()) << file.message();
  const MarkerTake& all = file->points;
  // The 25 physical markers are the points before the first computed one.
  MarkerTake take;
  take.rate_hz = all.rate_hz;
  take.first_frame = all.first_frame;
  for (int p = 0; p < all.num_points() && p < 25; ++p) take.labels.push_back(all.labels[p]);
  take.Resize(all.num_frames);
  for (int64_t r = 0; r < all.num_frames; ++r) {
    for (int p = 0; p < take.num_points(); ++p) take.at(r, p) = all.at(r, p);
  }
  ASSERT_EQ(take.labels[24], "L.TO");
  ASSERT_GE(take.num_frames, 141);
  MarkerTake first_second = take;
  const int64_t static_frames = static_cast<int64_t>(take.rate_hz);
  first_second.Resize(static_frames);
  for (int64_t r = 0; r < static_frames; ++r) {
    for (int p = 0; p < take.num_points(); ++p) first_second.at(r, p) = take.at(r, p);
  }

  // Head and pelvis markers (rigid-ish neighbours exist), then the ankles (none).
  const std::vector<std::string> targets = {"THEA", "FHEA", "RASI", "LASI", "VSAC", "RANK", "LANK"};
  const std::vector<std::string> rigid_ish = {"THEA", "FHEA", "RASI", "LASI", "VSAC"};
  const std::vector<double> lengths_s = {0.1, 0.25, 0.5, 1.0};
  constexpr int64_t kFirstRow = 80;
  struct Variant {
    std::string name;
    GapFillOptions options;
    const MarkerTake* static_trial;
  };
  GapFillOptions rigid_static = Method(GapFillMethod::kRigid);
  GapFillOptions rigid_adjacent = rigid_static;
  rigid_adjacent.rigid_reference = RigidReference::kAdjacentFrames;
  // The splines are measured at every length, to show where they break down.
  GapFillOptions quintic = Method(GapFillMethod::kSpline);
  quintic.spline_max_gap_frames = 1000;
  GapFillOptions cubic = quintic;
  cubic.spline_fit = SplineFit::kInterpolatingCubic;
  const std::vector<Variant> variants = {
      {"rigid/first-second", rigid_static, &first_second},
      {"rigid/adjacent", rigid_adjacent, nullptr},
      {"spline/quintic", quintic, nullptr},
      {"spline/cubic", cubic, nullptr},
      {"pattern", Method(GapFillMethod::kPattern), nullptr},
      {"auto", GapFillOptions{}, &first_second},
  };
  // rms[variant][marker][length index]; NaN where the gap was left unfilled.
  std::map<std::string, std::map<std::string, std::vector<double>>> rms;
  std::printf("walk1: RMS error (mm) of gaps cut at frame %lld; '-' = left unfilled\n",
              static_cast<long long>(take.first_frame + kFirstRow));
  std::printf("%-19s %-5s", "method", "mark");
  for (const double s : lengths_s) std::printf(" %7.2fs", s);
  std::printf("  method used / neighbours at 1 s\n");
  for (const Variant& v : variants) {
    for (const std::string& label : targets) {
      std::printf("%-19s %-5s", v.name.c_str(), label.c_str());
      std::string last_detail;
      for (const double seconds : lengths_s) {
        const int64_t frames = static_cast<int64_t>(std::lround(seconds * take.rate_hz));
        MarkerTake cut = take;
        const int point = PointIndex(take, label);
        Cut(cut, point, kFirstRow, frames);
        const GapFillResult result = MustFill(cut, v.static_trial, v.options);
        ASSERT_EQ(result.gaps.size(), 1u);
        const GapReport& report = result.gaps[0];
        double value = std::nan("");
        if (report.filled()) {
          value = GapRmsMm(result.take, take, point, kFirstRow, frames);
          last_detail = std::string(GapFillMethodName(report.method));
          for (const std::string& n : report.neighbours) last_detail += " " + n;
          std::printf(" %8.2f", value);
        } else {
          last_detail = report.reason;
          std::printf(" %8s", "-");
        }
        rms[v.name][label].push_back(value);
      }
      std::printf("  %s\n", last_detail.c_str());
    }
  }
  // Summaries over the markers with rigid-ish neighbours (those a method left unfilled are
  // skipped and counted).
  auto summary_over = [&](const std::string& name, size_t length,
                          const std::vector<std::string>& labels) {
    double sum_sq = 0;
    int filled = 0;
    for (const std::string& label : labels) {
      const double value = rms[name][label][length];
      if (std::isnan(value)) continue;
      sum_sq += value * value;
      ++filled;
    }
    return std::make_pair(filled > 0 ? std::sqrt(sum_sq / filled) : std::nan(""), filled);
  };
  auto summary = [&](const std::string& name, size_t length) {
    return summary_over(name, length, rigid_ish).first;
  };
  std::printf("RMS over THEA FHEA RASI LASI VSAC (mm / markers filled):\n");
  for (const Variant& v : variants) {
    std::printf("%-25s", v.name.c_str());
    for (size_t i = 0; i < lengths_s.size(); ++i) {
      const auto [value, filled] = summary_over(v.name, i, rigid_ish);
      std::printf(" %6.2f/%d", value, filled);
    }
    std::printf("\n");
  }

  for (const std::string& label : rigid_ish) {
    for (size_t i = 0; i < lengths_s.size(); ++i) {
      EXPECT_FALSE(std::isnan(rms["rigid/first-second"][label][i])) << label;
    }
  }
  // The ankles have no three mutually rigid neighbours (ankle, heel and toe are the foot's only
  // markers): the seed's step 5, the gap stays.
  for (const std::string label : {"RANK", "LANK"}) {
    EXPECT_TRUE(std::isnan(rms["rigid/first-second"][label][3])) << label;
  }
  for (const char* rigid : {"rigid/first-second", "rigid/adjacent"}) {
    // Short gaps: within 2 mm. Long gaps: the pelvis's third neighbour is on the back, which
    // turns against the pelvis over a stride; still within 8 mm, and better than the others.
    EXPECT_LE(summary(rigid, 0), 2.0) << rigid;
    EXPECT_LE(summary(rigid, 1), 2.0) << rigid;
    EXPECT_LE(summary(rigid, 2), 8.0) << rigid;
    EXPECT_LE(summary(rigid, 3), 8.0) << rigid;
    for (size_t i = 2; i < lengths_s.size(); ++i) {
      EXPECT_LT(summary(rigid, i), summary("spline/quintic", i));
      EXPECT_LT(summary(rigid, i), summary("spline/cubic", i));
      // Pattern fill leaves some of them unfilled: compared where it filled.
      std::vector<std::string> pattern_filled;
      for (const std::string& label : rigid_ish) {
        if (!std::isnan(rms["pattern"][label][i])) pattern_filled.push_back(label);
      }
      EXPECT_GE(pattern_filled.size(), 3u);
      EXPECT_LT(summary_over(rigid, i, pattern_filled).first,
                summary_over("pattern", i, pattern_filled).first);
    }
    // The head markers have two rigid neighbours and a shoulder: within 2 mm at every length.
    for (size_t i = 0; i < lengths_s.size(); ++i) {
      EXPECT_LE(rms[rigid]["THEA"][i], 2.0);
      EXPECT_LE(rms[rigid]["FHEA"][i], 2.0);
    }
  }
  EXPECT_LE(summary("spline/quintic", 0), 1.0);
  EXPECT_LE(summary("spline/cubic", 0), 0.5);
  EXPECT_LE(summary("auto", 0), 1.0);
  EXPECT_LE(summary("auto", 1), 2.0);
  EXPECT_LE(summary("auto", 3), 8.0);
}

}  // namespace
}  // namespace mocap
