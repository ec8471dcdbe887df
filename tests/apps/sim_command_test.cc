// SPDX-License-Identifier: Apache-2.0
// Tests of `mocap sim export` end to end: the files it writes read back and match the
// simulator's truth; bad options fail with a message naming the option and write nothing.
#include <bit>
#include <cmath>
#include <filesystem>
#include <functional>
#include <sstream>
#include <string>
#include <vector>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "apps/commands.h"
#include "common/temp_dir.h"
#include "core/c3d_reader.h"
#include "core/trc.h"
#include "firmware_sim/sim_world.h"

namespace mocap::apps {
namespace {

using ::mocap::test::ReadText;
using ::mocap::test::TempDir;
using ::testing::HasSubstr;

std::unique_ptr<sim::SimWorld> WorldOf(const SimExportOptions& o) {
  sim::SimWorldOptions w;
  w.motion = o.motion;
  w.seconds = o.seconds;
  w.fps = o.fps;
  w.num_cameras = o.cameras;
  w.marker_set = o.marker_set;
  w.seed = o.seed;
  auto world = sim::SimWorld::Create(w);
  EXPECT_TRUE(world.ok()) << world.message();
  return world.ok() ? std::move(world).value() : nullptr;
}

TEST(SimExport, WritesTakeStaticTrialAndTruthThatReadBackAsTheSimulatorsTruth) {
  TempDir dir;
  SimExportOptions o;
  o.motion = "grand_battement";
  o.seconds = 1.0;
  o.cameras = 6;
  o.noise_mm = 0.2;
  o.gaps = "occlusion";
  o.seed = 3;
  o.out_path = dir.File("take.c3d");
  o.static_path = dir.File("static.c3d");
  o.truth_trc_path = dir.File("joints.trc");
  o.truth_angles_path = dir.File("angles.csv");
  o.quiet = true;
  ASSERT_EQ(RunSimExport(o), 0);
  auto world = WorldOf(o);
  ASSERT_NE(world, nullptr);

  StatusOr<C3dFile> take = ReadC3d(o.out_path);
  ASSERT_TRUE(take.ok()) << take.message();
  const MarkerTake& markers = take->points;
  ASSERT_EQ(markers.num_points(), 72);
  ASSERT_EQ(markers.num_frames, 120);
  EXPECT_DOUBLE_EQ(markers.rate_hz, 120.0);
  int64_t missing = 0;
  double worst_error = 0;
  std::vector<sim::MarkerView> views;
  for (int64_t k = 0; k < markers.num_frames; ++k) {
    const sim::PerformerState truth = world->StateAt(static_cast<double>(k) / o.fps);
    std::vector<int> seen(72, 0);
    for (int c = 0; c < world->num_cameras(); ++c) {
      world->Truth(c, k, &views);
      for (size_t m = 0; m < views.size(); ++m) seen[m] += views[m].visible ? 1 : 0;
    }
    for (int m = 0; m < 72; ++m) {
      const MarkerTake::Sample& s = markers.at(k, m);
      ASSERT_EQ(s.valid(), seen[static_cast<size_t>(m)] >= 2) << "frame " << k << " marker " << m;
      if (!s.valid()) {
        ++missing;
        continue;
      }
      // Residual = noise sigma, in the file's 0.01 mm counts.
      EXPECT_NEAR(s.residual_mm, 0.2f, 0.006f);
      const Eigen::Vector3d e =
          s.position_mm.cast<double>() - truth.markers_world_mm[static_cast<size_t>(m)];
      worst_error = std::max(worst_error, e.cwiseAbs().maxCoeff());
    }
  }
  std::printf("take: %lld samples missing, largest coordinate error %.3f mm (sigma 0.2)\n",
              static_cast<long long>(missing), worst_error);
  EXPECT_GT(worst_error, 0.3);  // Noise is there ...
  EXPECT_LT(worst_error, 1.2);  // ... with sigma 0.2 (6 sigma over ~26000 draws).

  StatusOr<C3dFile> still = ReadC3d(o.static_path);
  ASSERT_TRUE(still.ok()) << still.message();
  EXPECT_EQ(still->points.num_points(), 72);
  EXPECT_EQ(still->points.num_frames, 240);  // --static-seconds 2.
  for (const MarkerTake::Sample& s : still->points.samples) EXPECT_TRUE(s.valid());

  StatusOr<MarkerTake> joints = ReadTrc(o.truth_trc_path);
  ASSERT_TRUE(joints.ok()) << joints.message();
  ASSERT_EQ(joints->num_points(), 22);
  EXPECT_EQ(joints->labels[16], "l_thigh");
  for (int64_t k = 0; k < joints->num_frames; k += 11) {
    const sim::PerformerState truth = world->StateAt(static_cast<double>(k) / o.fps);
    for (int s = 0; s < 22; ++s) {
      EXPECT_LT((joints->at(k, s).position_mm.cast<double>() -
                 truth.joint_centers_world_mm[static_cast<size_t>(s)])
                    .norm(),
                1e-3);
    }
  }

  std::istringstream csv(ReadText(o.truth_angles_path));
  std::string line;
  int64_t rows = -1;  // Less the header.
  while (std::getline(csv, line)) ++rows;
  EXPECT_EQ(rows, 120 * 22);
}

TEST(SimExport, RandomGapsWithTheConventionalMarkerSet) {
  TempDir dir;
  SimExportOptions o;
  o.motion = "walk";
  o.seconds = 3.0;
  o.marker_set = "superandre30";
  o.gaps = "random";
  o.gap_count = 6;
  o.gap_seconds = "0.2,0.5";
  o.out_path = dir.File("walk.trc");  // The extension picks TRC.
  o.quiet = true;
  ASSERT_EQ(RunSimExport(o), 0);
  StatusOr<MarkerTake> take = ReadTrc(o.out_path);
  ASSERT_TRUE(take.ok()) << take.message();
  EXPECT_EQ(take->num_points(), 30);
  int64_t gaps = 0;
  for (const MarkerGapStats& s : ComputeGapStats(*take)) {
    gaps += s.gaps;
    if (s.gaps > 0) {
      EXPECT_LE(s.longest_gap_frames, 60);
    }
    // Gaps lie between valid samples: every marker is there at the first and last frame.
    EXPECT_EQ(s.first_valid_frame, 1);
    EXPECT_EQ(s.last_valid_frame, 360);
  }
  EXPECT_EQ(gaps, 6);
}

struct BadCase {
  std::string what;
  std::function<void(SimExportOptions&)> change;
  std::string message;
};

TEST(SimExport, BadOptionsFailWithAMessageNamingTheOptionAndWriteNothing) {
  TempDir dir;
  const std::vector<BadCase> cases = {
      {"unknown motion", [](SimExportOptions& o) { o.motion = "jete"; }, "--motion: unknown"},
      {"no output", [](SimExportOptions& o) { o.out_path.clear(); }, "--out"},
      {"output extension", [&](SimExportOptions& o) { o.out_path = dir.File("x.txt"); }, "--out: "},
      {"static extension", [&](SimExportOptions& o) { o.static_path = dir.File("s.bvh"); },
       "--static: "},
      {"seconds", [](SimExportOptions& o) { o.seconds = 0; }, "--seconds"},
      {"fps", [](SimExportOptions& o) { o.fps = -5; }, "--fps"},
      {"cameras", [](SimExportOptions& o) { o.cameras = 1; }, "--cameras"},
      {"noise", [](SimExportOptions& o) { o.noise_mm = -0.1; }, "--noise-mm"},
      {"gap mode", [](SimExportOptions& o) { o.gaps = "often"; }, "--gaps: unknown gap mode"},
      {"gap count", [](SimExportOptions& o) { o.gap_count = -1; }, "--gap-count"},
      {"gap range order", [](SimExportOptions& o) { o.gap_seconds = "1,0.5"; }, "--gap-seconds"},
      {"gap range text", [](SimExportOptions& o) { o.gap_seconds = "0.1,long"; }, "--gap-seconds"},
      {"marker set", [](SimExportOptions& o) { o.marker_set = "ballet99"; }, "--marker-set: "},
      {"gaps that do not fit",
       [](SimExportOptions& o) {
         o.gaps = "random";
         o.gap_seconds = "2,3";
       },
       "--gaps random: "},
      {"unwritable output",
       [&](SimExportOptions& o) { o.out_path = dir.File("no/such/folder/take.c3d"); }, "--out: "},
  };
  for (const BadCase& c : cases) {
    SimExportOptions o;
    o.seconds = 0.5;
    o.out_path = dir.File("take.c3d");
    o.quiet = true;
    c.change(o);
    ::testing::internal::CaptureStderr();
    const int code = RunSimExport(o);
    const std::string err = ::testing::internal::GetCapturedStderr();
    EXPECT_EQ(code, 1) << c.what;
    EXPECT_THAT(err, HasSubstr("mocap sim export: " + c.message)) << c.what;
    EXPECT_EQ(std::count(err.begin(), err.end(), '\n'), 1) << c.what << ": " << err;
    EXPECT_FALSE(std::filesystem::exists(dir.File("take.c3d"))) << c.what;
  }
}

}  // namespace
}  // namespace mocap::apps
