// SPDX-License-Identifier: Apache-2.0
// Tests of the truth export: markers against SimWorld::StateAt through a C3D round trip, noise
// sigma, occlusion and random gaps, the static trial, joint centres (the grand_battement hip
// shift) and segment poses with their CSV.
#include "firmware_sim/truth_export.h"

#include <bit>
#include <cfloat>
#include <cmath>
#include <cstdlib>
#include <sstream>
#include <string>
#include <vector>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "common/temp_dir.h"
#include "core/c3d_reader.h"
#include "core/c3d_writer.h"
#include "core/trc.h"

namespace mocap::sim {
namespace {

using ::mocap::test::ReadText;
using ::mocap::test::TempDir;
using ::testing::HasSubstr;

std::unique_ptr<SimWorld> MakeWorld(const std::string& motion, double seconds, int cameras = 8,
                                    const std::string& marker_set = "ballet72") {
  SimWorldOptions options;
  options.motion = motion;
  options.seconds = seconds;
  options.num_cameras = cameras;
  options.marker_set = marker_set;
  auto world = SimWorld::Create(options);
  EXPECT_TRUE(world.ok()) << world.message();
  return world.ok() ? std::move(world).value() : nullptr;
}

// The truth at the exposure time of frame k: k / fps, in whole nanoseconds as the cameras
// are triggered.
PerformerState TruthAt(const SimWorld& world, int64_t k) {
  return world.StateAt(static_cast<double>(world.ExposureTimeNs(k)) * 1e-9);
}

// A float written from a double and read back: equal up to float rounding.
void ExpectFloatClose(double truth, float read, const std::string& what) {
  const double tolerance = 2.0 * FLT_EPSILON * std::max(1.0, std::abs(truth));
  EXPECT_NEAR(static_cast<double>(read), truth, tolerance) << what;
}

// Maximal runs of invalid samples of one point: (first row, length).
std::vector<std::pair<int64_t, int64_t>> InvalidRuns(const MarkerTake& take, int point) {
  std::vector<std::pair<int64_t, int64_t>> runs;
  for (int64_t f = 0; f < take.num_frames; ++f) {
    if (take.at(f, point).valid()) continue;
    if (!runs.empty() && runs.back().first + runs.back().second == f) {
      ++runs.back().second;
    } else {
      runs.push_back({f, 1});
    }
  }
  return runs;
}

TEST(ExportMarkers, NoiseFreeTakeEqualsStateAtTruthAfterC3dRoundTrip) {
  auto world = MakeWorld("walk", 1.0);
  ASSERT_NE(world, nullptr);
  StatusOr<MarkerTake> take = ExportMarkers(*world, TruthExportOptions{});
  ASSERT_TRUE(take.ok()) << take.message();
  TempDir dir;
  const std::string path = dir.File("walk.c3d");
  ASSERT_TRUE(WriteC3d(path, *take, C3dWriteOptions{}).ok());
  StatusOr<C3dFile> file = ReadC3d(path);
  ASSERT_TRUE(file.ok()) << file.message();
  const MarkerTake& read = file->points;
  ASSERT_EQ(read.num_points(), 72);
  ASSERT_EQ(read.num_frames, world->num_frames());
  EXPECT_EQ(read.num_frames, 120);
  EXPECT_DOUBLE_EQ(read.rate_hz, 120.0);
  EXPECT_EQ(read.first_frame, 1);
  const MarkerSet& set = world->marker_set();
  for (int m = 0; m < read.num_points(); ++m) {
    EXPECT_EQ(read.labels[static_cast<size_t>(m)], set.markers[static_cast<size_t>(m)].name);
  }
  for (int64_t k = 0; k < read.num_frames; ++k) {
    const PerformerState truth = TruthAt(*world, k);
    for (int m = 0; m < read.num_points(); ++m) {
      const MarkerTake::Sample& s = read.at(k, m);
      ASSERT_TRUE(s.valid()) << "frame " << k << " marker " << m;
      for (int a = 0; a < 3; ++a) {
        ExpectFloatClose(truth.markers_world_mm[static_cast<size_t>(m)][a], s.position_mm[a],
                         "frame " + std::to_string(k) + " " + read.labels[static_cast<size_t>(m)]);
      }
    }
  }
}

TEST(ExportMarkers, NoiseHasTheRequestedSigmaAndIsSeeded) {
  auto world = MakeWorld("grand_battement", 2.0);
  ASSERT_NE(world, nullptr);
  TruthExportOptions options;
  options.noise_mm = 0.5;
  options.seed = 7;
  StatusOr<MarkerTake> take = ExportMarkers(*world, options);
  ASSERT_TRUE(take.ok()) << take.message();
  double sum = 0, sum_sq = 0;
  int64_t n = 0;
  for (int64_t k = 0; k < take->num_frames; ++k) {
    const PerformerState truth = TruthAt(*world, k);
    for (int m = 0; m < take->num_points(); ++m) {
      const MarkerTake::Sample& s = take->at(k, m);
      ASSERT_TRUE(s.valid());
      EXPECT_FLOAT_EQ(s.residual_mm, 0.5f);
      for (int a = 0; a < 3; ++a) {
        const double e = static_cast<double>(s.position_mm[a]) -
                         truth.markers_world_mm[static_cast<size_t>(m)][a];
        sum += e;
        sum_sq += e * e;
        ++n;
      }
    }
  }
  const double mean = sum / static_cast<double>(n);
  const double sigma = std::sqrt(sum_sq / static_cast<double>(n) - mean * mean);
  std::printf("noise: %lld draws, mean %.5f mm, sigma %.5f mm (asked 0.5)\n",
              static_cast<long long>(n), mean, sigma);
  // 51840 draws: the standard error of sigma is about 0.3 %.
  EXPECT_NEAR(sigma, 0.5, 0.015);
  EXPECT_NEAR(mean, 0.0, 0.01);

  // The same seed gives the same take; another seed another one.
  StatusOr<MarkerTake> again = ExportMarkers(*world, options);
  ASSERT_TRUE(again.ok());
  EXPECT_EQ(again->at(17, 5).position_mm, take->at(17, 5).position_mm);
  options.seed = 8;
  StatusOr<MarkerTake> other = ExportMarkers(*world, options);
  ASSERT_TRUE(other.ok());
  EXPECT_NE(other->at(17, 5).position_mm, take->at(17, 5).position_mm);
}

TEST(ExportMarkers, OcclusionGapsAreWhereFewerThanTwoCamerasSeeTheMarker) {
  // Four cameras and a pirouette (a foot in passe, the arms around the body): much is hidden.
  auto world = MakeWorld("pirouette", 1.5, 4);
  ASSERT_NE(world, nullptr);
  TruthExportOptions options;
  options.gaps = TruthGapMode::kOcclusion;
  StatusOr<MarkerTake> take = ExportMarkers(*world, options);
  ASSERT_TRUE(take.ok()) << take.message();
  options.gaps = TruthGapMode::kNone;
  StatusOr<MarkerTake> full = ExportMarkers(*world, options);
  ASSERT_TRUE(full.ok()) << full.message();
  int64_t missing = 0, seen_by_one = 0;
  std::vector<MarkerView> views;
  for (int64_t k = 0; k < take->num_frames; ++k) {
    std::vector<uint64_t> mask(static_cast<size_t>(take->num_points()), 0);
    for (int c = 0; c < world->num_cameras(); ++c) {
      world->Truth(c, k, &views);
      ASSERT_EQ(views.size(), mask.size());
      for (size_t m = 0; m < views.size(); ++m) {
        if (views[m].visible) mask[m] |= uint64_t{1} << c;
      }
    }
    for (int m = 0; m < take->num_points(); ++m) {
      const int cameras = std::popcount(mask[static_cast<size_t>(m)]);
      const MarkerTake::Sample& s = take->at(k, m);
      ASSERT_EQ(s.valid(), cameras >= 2) << "frame " << k << " marker " << m;
      EXPECT_TRUE(full->at(k, m).valid());
      EXPECT_EQ(full->at(k, m).camera_mask, mask[static_cast<size_t>(m)]);
      if (s.valid()) {
        EXPECT_EQ(s.camera_mask, mask[static_cast<size_t>(m)]);
        EXPECT_EQ(s.position_mm, full->at(k, m).position_mm);
      } else {
        ++missing;
        if (cameras == 1) ++seen_by_one;
      }
    }
  }
  std::printf("occlusion: %lld of %lld samples missing (%lld of them seen by one camera)\n",
              static_cast<long long>(missing),
              static_cast<long long>(take->num_frames * take->num_points()),
              static_cast<long long>(seen_by_one));
  EXPECT_GT(missing, 0);  // Otherwise the test shows nothing.
}

TEST(ExportMarkers, RandomGapsHaveTheRequestedCountAndLengths) {
  auto world = MakeWorld("walk", 4.0);
  ASSERT_NE(world, nullptr);
  TruthExportOptions options;
  options.gaps = TruthGapMode::kRandom;
  options.gap_count = 40;
  options.gap_min_seconds = 0.1;
  options.gap_max_seconds = 1.0;
  options.seed = 3;
  std::vector<TruthGap> reported;
  StatusOr<MarkerTake> take = ExportMarkers(*world, options, &reported);
  ASSERT_TRUE(take.ok()) << take.message();
  EXPECT_EQ(reported.size(), 40u);
  int64_t gaps = 0, shortest = 1 << 30, longest = 0;
  size_t next_reported = 0;
  for (int m = 0; m < take->num_points(); ++m) {
    for (const auto& [first, length] : InvalidRuns(*take, m)) {
      ++gaps;
      // A gap between valid samples, 0.1 .. 1 s at 120 Hz.
      EXPECT_GT(first, 0);
      EXPECT_LT(first + length, take->num_frames);
      EXPECT_GE(length, 12);
      EXPECT_LE(length, 120);
      shortest = std::min(shortest, length);
      longest = std::max(longest, length);
      ASSERT_LT(next_reported, reported.size());
      EXPECT_EQ(reported[next_reported].marker, m);
      EXPECT_EQ(reported[next_reported].first_frame, first);
      EXPECT_EQ(reported[next_reported].num_frames, length);
      ++next_reported;
    }
  }
  EXPECT_EQ(gaps, 40);
  std::printf("random gaps: %lld gaps, %lld .. %lld frames\n", static_cast<long long>(gaps),
              static_cast<long long>(shortest), static_cast<long long>(longest));
  // Spread over the range, not all one length.
  EXPECT_LT(shortest, 50);
  EXPECT_GT(longest, 80);

  // Another seed cuts other gaps.
  options.seed = 4;
  std::vector<TruthGap> other;
  ASSERT_TRUE(ExportMarkers(*world, options, &other).ok());
  ASSERT_EQ(other.size(), reported.size());
  bool differs = false;
  for (size_t i = 0; i < other.size(); ++i) {
    differs |=
        other[i].marker != reported[i].marker || other[i].first_frame != reported[i].first_frame;
  }
  EXPECT_TRUE(differs);
}

TEST(ExportMarkers, RandomGapsThatCannotFitAreAnErrorNotALoop) {
  auto world = MakeWorld("static", 1.0);
  ASSERT_NE(world, nullptr);
  TruthExportOptions options;
  options.gaps = TruthGapMode::kRandom;
  options.gap_min_seconds = 0.8;  // 96 frames: one per marker fits in 120 frames.
  options.gap_max_seconds = 0.9;
  options.gap_count = 73;
  StatusOr<MarkerTake> take = ExportMarkers(*world, options);
  ASSERT_FALSE(take.ok());
  EXPECT_THAT(take.message(), HasSubstr("could not place random gap 73 of 73"));
  options.gap_count = 72;
  EXPECT_TRUE(ExportMarkers(*world, options).ok());
  options.gap_min_seconds = 2.0;
  options.gap_max_seconds = 2.0;
  options.gap_count = 1;
  take = ExportMarkers(*world, options);
  ASSERT_FALSE(take.ok());
  EXPECT_THAT(take.message(), HasSubstr("need a take of at least 242 frames"));
}

TEST(TruthExportOptions, CheckNamesTheField) {
  TruthExportOptions options;
  EXPECT_TRUE(options.Check().ok());
  options.noise_mm = -1;
  EXPECT_THAT(options.Check().message(), HasSubstr("noise_mm"));
  options = {};
  options.noise_mm = std::nan("");
  EXPECT_THAT(options.Check().message(), HasSubstr("noise_mm"));
  options = {};
  options.gap_count = -2;
  EXPECT_THAT(options.Check().message(), HasSubstr("gap_count"));
  options = {};
  options.gap_min_seconds = 0;
  EXPECT_THAT(options.Check().message(), HasSubstr("gap_min_seconds"));
  options = {};
  options.gap_max_seconds = 0.05;
  EXPECT_THAT(options.Check().message(), HasSubstr("gap_max_seconds"));
  options = {};
  options.min_cameras = 0;
  EXPECT_THAT(options.Check().message(), HasSubstr("min_cameras"));
  EXPECT_TRUE(ParseTruthGapMode("occlusion").ok());
  EXPECT_EQ(*ParseTruthGapMode("random"), TruthGapMode::kRandom);
  EXPECT_THAT(ParseTruthGapMode("sometimes").message(), HasSubstr("known: none, occlusion"));
}

TEST(StaticTrial, IsNearlyStill) {
  SimWorldOptions take_options;
  take_options.motion = "grand_battement";
  take_options.marker_set = "superandre30";
  take_options.seed = 5;
  const SimWorldOptions static_options = StaticTrialWorldOptions(take_options, 2.0);
  EXPECT_EQ(static_options.motion, "static");
  EXPECT_EQ(static_options.marker_set, "superandre30");
  EXPECT_EQ(static_options.seed, 5u);
  auto world = SimWorld::Create(static_options);
  ASSERT_TRUE(world.ok()) << world.message();
  StatusOr<MarkerTake> take = ExportMarkers(**world, TruthExportOptions{});
  ASSERT_TRUE(take.ok()) << take.message();
  EXPECT_EQ(take->num_frames, 240);
  double sway = 0;
  for (int m = 0; m < take->num_points(); ++m) {
    Eigen::Vector3d mean = Eigen::Vector3d::Zero();
    for (int64_t k = 0; k < take->num_frames; ++k)
      mean += take->at(k, m).position_mm.cast<double>();
    mean /= static_cast<double>(take->num_frames);
    for (int64_t k = 0; k < take->num_frames; ++k) {
      sway = std::max(sway, (take->at(k, m).position_mm.cast<double>() - mean).norm());
    }
  }
  std::printf("static trial: largest marker distance from its mean %.3f mm\n", sway);
  EXPECT_LT(sway, 2.0);
}

TEST(ExportJointCenters, EqualTruthAndRoundTripThroughTrc) {
  auto world = MakeWorld("arabesque", 1.0);
  ASSERT_NE(world, nullptr);
  StatusOr<MarkerTake> joints = ExportJointCenters(*world);
  ASSERT_TRUE(joints.ok()) << joints.message();
  ASSERT_EQ(joints->num_points(), static_cast<int>(kBodySegmentNames.size()));
  for (size_t s = 0; s < kBodySegmentNames.size(); ++s) {
    EXPECT_EQ(joints->labels[s], kBodySegmentNames[s]);
  }
  TempDir dir;
  const std::string path = dir.File("joints.trc");
  ASSERT_TRUE(WriteTrc(path, *joints).ok());
  StatusOr<MarkerTake> read = ReadTrc(path);
  ASSERT_TRUE(read.ok()) << read.message();
  ASSERT_EQ(read->num_frames, world->num_frames());
  for (int64_t k = 0; k < read->num_frames; k += 7) {
    const PerformerState truth = TruthAt(*world, k);
    for (int s = 0; s < read->num_points(); ++s) {
      ASSERT_TRUE(read->at(k, s).valid());
      for (int a = 0; a < 3; ++a) {
        ExpectFloatClose(truth.joint_centers_world_mm[static_cast<size_t>(s)][a],
                         read->at(k, s).position_mm[a],
                         "joint " + read->labels[static_cast<size_t>(s)]);
      }
    }
  }
}

// The duet: both performers' joint centres and segment poses, the second's prefixed "P2_", each
// equal to the world's state (where the second dancer's own body is, not the first's).
TEST(ExportJointCenters, TwoPerformersEachExportTheirOwnBody) {
  SimWorldOptions options;
  options.motion = "lift";
  options.seconds = 1.0;
  StatusOr<std::unique_ptr<SimWorld>> world = SimWorld::Create(options);
  ASSERT_TRUE(world.ok()) << world.message();
  ASSERT_EQ((*world)->num_performers(), 2);
  StatusOr<MarkerTake> joints = ExportJointCenters(**world);
  ASSERT_TRUE(joints.ok()) << joints.message();
  StatusOr<SegmentPoseTake> poses = ExportSegmentPoses(**world);
  ASSERT_TRUE(poses.ok()) << poses.message();
  ASSERT_TRUE(poses->Check().ok()) << poses->Check().message();
  const size_t n = kBodySegmentNames.size();
  ASSERT_EQ(joints->labels.size(), 2 * n);
  ASSERT_EQ(poses->segments.size(), 2 * n);
  for (size_t s = 0; s < n; ++s) {
    EXPECT_EQ(joints->labels[n + s], "P2_" + joints->labels[s]);
    EXPECT_EQ(poses->segments[n + s], "P2_" + poses->segments[s]);
    const int parent = poses->parents[s];
    EXPECT_EQ(poses->parents[n + s], parent < 0 ? -1 : parent + static_cast<int>(n));
  }
  double apart_mm = 0;
  for (int64_t k = 0; k < joints->num_frames; k += 11) {
    const PerformerState truth = TruthAt(**world, k);
    ASSERT_EQ(truth.joint_centers_world_mm.size(), 2 * n);
    for (size_t s = 0; s < 2 * n; ++s) {
      const Eigen::Vector3d exported =
          joints->at(k, static_cast<int>(s)).position_mm.cast<double>();
      EXPECT_LT((exported - truth.joint_centers_world_mm[s]).norm(), 1e-3) << joints->labels[s];
      EXPECT_LT((poses->WorldFromSegment(k, static_cast<int>(s)).translation -
                 truth.world_from_segment[s].translation)
                    .norm(),
                1e-9)
          << poses->segments[s];
    }
    apart_mm = std::max(apart_mm,
                        (truth.joint_centers_world_mm[0] - truth.joint_centers_world_mm[n]).norm());
  }
  EXPECT_GT(apart_mm, 300.0);  // Two bodies, not one exported twice.
}

// The hip joint centre in the pelvis frame, minus its nominal place.
double HipShiftMm(const SegmentPoseTake& poses, const MarkerTake& joints, int64_t k, int thigh) {
  const Eigen::Vector3d hip_in_pelvis =
      poses.WorldFromSegment(k, kPelvis).Inverse() * joints.at(k, thigh).position_mm.cast<double>();
  return (hip_in_pelvis - Body::Default().segments()[static_cast<size_t>(thigh)].joint_in_parent_mm)
      .norm();
}

TEST(ExportJointCenters, GrandBattementHipMovesUpToSixMillimetresInThePelvis) {
  auto world = MakeWorld("grand_battement", 4.0);
  ASSERT_NE(world, nullptr);
  StatusOr<MarkerTake> joints = ExportJointCenters(*world);
  StatusOr<SegmentPoseTake> poses = ExportSegmentPoses(*world);
  ASSERT_TRUE(joints.ok() && poses.ok());
  for (int thigh : {kLThigh, kRThigh}) {
    double largest = 0;
    for (int64_t k = 0; k < joints->num_frames; ++k) {
      largest = std::max(largest, HipShiftMm(*poses, *joints, k, thigh));
    }
    std::printf("grand_battement: %s hip centre moves up to %.3f mm in the pelvis frame\n",
                kBodySegmentNames[static_cast<size_t>(thigh)].data(), largest);
    EXPECT_GT(largest, 5.5);
    EXPECT_LT(largest, 6.05);
  }
  // The walk keeps the hip in place (the conventional fixed-offset hip is right there).
  auto walk = MakeWorld("walk", 2.0);
  ASSERT_NE(walk, nullptr);
  joints = ExportJointCenters(*walk);
  poses = ExportSegmentPoses(*walk);
  ASSERT_TRUE(joints.ok() && poses.ok());
  for (int64_t k = 0; k < joints->num_frames; ++k) {
    EXPECT_LT(HipShiftMm(*poses, *joints, k, kLThigh), 0.01);
  }
}

TEST(ExportSegmentPoses, JointRotationsComposeToTheSegmentPosesAndCsvHoldsThem) {
  auto world = MakeWorld("pirouette", 0.5);
  ASSERT_NE(world, nullptr);
  StatusOr<SegmentPoseTake> poses = ExportSegmentPoses(*world);
  ASSERT_TRUE(poses.ok()) << poses.message();
  ASSERT_TRUE(poses->Check().ok());
  ASSERT_EQ(poses->num_segments(), 22);
  EXPECT_EQ(poses->parents[0], -1);
  for (int64_t k = 0; k < poses->num_frames; ++k) {
    for (int s = 0; s < poses->num_segments(); ++s) {
      const int parent = poses->parents[static_cast<size_t>(s)];
      const Eigen::Quaterniond world_from_parent =
          parent < 0 ? Eigen::Quaterniond::Identity() : poses->WorldFromSegment(k, parent).rotation;
      const Eigen::Quaterniond composed = world_from_parent * poses->ParentFromSegment(k, s);
      EXPECT_LT(composed.angularDistance(poses->WorldFromSegment(k, s).rotation), 1e-9);
    }
  }
  TempDir dir;
  const std::string path = dir.File("angles.csv");
  ASSERT_TRUE(WriteSegmentPosesCsv(path, *poses).ok());
  std::istringstream in(ReadText(path));
  std::string line;
  ASSERT_TRUE(std::getline(in, line));
  EXPECT_EQ(line.rfind("frame,time_s,segment,parent,world_qw", 0), 0u);
  int64_t rows = 0;
  while (std::getline(in, line)) {
    std::vector<std::string> fields;
    std::stringstream ss(line);
    for (std::string f; std::getline(ss, f, ',');) fields.push_back(f);
    if (line.back() == ',') fields.emplace_back();
    ASSERT_EQ(fields.size(), 18u) << line;
    const int64_t k = std::stoll(fields[0]) - 1;
    const int s = static_cast<int>(rows % 22);
    EXPECT_EQ(fields[2], kBodySegmentNames[static_cast<size_t>(s)]);
    const Rigid3d& pose = poses->WorldFromSegment(k, s);
    EXPECT_NEAR(std::stod(fields[8]), pose.translation.x(), 1e-9);
    EXPECT_NEAR(std::stod(fields[10]), pose.translation.z(), 1e-9);
    const Eigen::Quaterniond joint(std::stod(fields[11]), std::stod(fields[12]),
                                   std::stod(fields[13]), std::stod(fields[14]));
    EXPECT_LT(joint.angularDistance(poses->ParentFromSegment(k, s)), 1e-9);
    // The rotation vector column is the same rotation.
    const Eigen::Vector3d rv_deg(std::stod(fields[15]), std::stod(fields[16]),
                                 std::stod(fields[17]));
    const double angle = rv_deg.norm() * M_PI / 180.0;
    const Eigen::Quaterniond from_rv =
        angle > 0 ? Eigen::Quaterniond(Eigen::AngleAxisd(angle, rv_deg.normalized()))
                  : Eigen::Quaterniond::Identity();
    EXPECT_LT(from_rv.angularDistance(poses->ParentFromSegment(k, s)), 1e-9);
    ++rows;
  }
  EXPECT_EQ(rows, poses->num_frames * 22);
}

TEST(TruthExport, ScenesWithoutABodyGiveErrors) {
  SimWorldOptions options;
  options.scene = kSceneFloorFrame;
  options.seconds = 0.1;
  auto floor = SimWorld::Create(options);
  ASSERT_TRUE(floor.ok()) << floor.message();
  EXPECT_THAT(ExportJointCenters(**floor).message(), HasSubstr("no body"));
  EXPECT_THAT(ExportSegmentPoses(**floor).message(), HasSubstr("no body"));
  // Its markers are the floor frame's, still exportable.
  EXPECT_TRUE(ExportMarkers(**floor, TruthExportOptions{}).ok());
  options = {};
  options.empty_volume = true;
  options.seconds = 0.1;
  auto empty = SimWorld::Create(options);
  ASSERT_TRUE(empty.ok());
  EXPECT_THAT(ExportMarkers(**empty, TruthExportOptions{}).message(), HasSubstr("empty volume"));
  EXPECT_THAT(ExportJointCenters(**empty).message(), HasSubstr("empty volume"));
}

}  // namespace
}  // namespace mocap::sim
