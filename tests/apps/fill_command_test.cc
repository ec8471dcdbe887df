// SPDX-License-Identifier: Apache-2.0
// `mocap fill` end to end on a simulated take with known truth: random 0.1-1 s gaps cut into
// the ballet72 markers of a noisy take, filled by the seed's rigid-neighbour method, compared
// with the noise-free truth. (The simulator's markers ride rigidly on their segments; real skin
// moves, see the walk1 figures in tests/core/gap_fill_test.cc.)
#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "apps/commands.h"
#include "common/temp_dir.h"
#include "core/c3d_reader.h"

namespace mocap::apps {
namespace {

using ::mocap::test::TempDir;

MarkerTake Read(const std::string& path) {
  StatusOr<C3dFile> file = ReadC3d(path);
  EXPECT_TRUE(file.ok()) << file.message();
  return file.ok() ? file->points : MarkerTake{};
}

TEST(FillCommand, RandomGapsInASimulatedDanceAreFilledCloseToTheTruth) {
  TempDir dir;
  SimExportOptions exported;
  exported.motion = "grand_battement";
  exported.seconds = 8.0;
  exported.seed = 4;
  exported.quiet = true;
  exported.out_path = dir.File("truth.c3d");  // Noise-free, no gaps.
  ASSERT_EQ(RunSimExport(exported), 0);
  // The measured take and its static trial: 0.3 mm of noise per coordinate, random gaps.
  exported.noise_mm = 0.3;
  exported.static_path = dir.File("static.c3d");
  exported.out_path = dir.File("gaps.c3d");
  exported.gaps = "random";
  exported.gap_count = 30;
  exported.gap_seconds = "0.1,1.0";
  ASSERT_EQ(RunSimExport(exported), 0);

  FillOptions fill;
  fill.in_path = dir.File("gaps.c3d");
  fill.static_path = dir.File("static.c3d");
  fill.out_path = dir.File("filled.c3d");
  fill.method = "rigid";
  fill.quiet = true;
  ASSERT_EQ(RunFill(fill), 0);

  const MarkerTake truth = Read(dir.File("truth.c3d"));
  const MarkerTake gaps = Read(dir.File("gaps.c3d"));
  const MarkerTake filled = Read(dir.File("filled.c3d"));
  ASSERT_EQ(truth.labels, filled.labels);
  ASSERT_EQ(truth.num_frames, filled.num_frames);
  // Per filled gap sample: the error against the truth. Measured samples must be unchanged.
  std::vector<double> errors;
  int64_t unfilled = 0;
  for (int64_t f = 0; f < truth.num_frames; ++f) {
    for (int p = 0; p < truth.num_points(); ++p) {
      const auto& measured = gaps.at(f, p);
      const auto& out = filled.at(f, p);
      if (measured.valid()) {
        EXPECT_LE((out.position_mm - measured.position_mm).norm(), 1e-3f);  // Unchanged.
        continue;
      }
      if (!out.valid()) {
        ++unfilled;
        continue;
      }
      EXPECT_EQ(out.camera_mask, 0u);  // Marked as computed, not measured.
      errors.push_back((out.position_mm - truth.at(f, p).position_mm).cast<double>().norm());
    }
  }
  ASSERT_GT(errors.size(), 1000u);
  double sum_sq = 0.0;
  for (double e : errors) sum_sq += e * e;
  const double rmse = std::sqrt(sum_sq / static_cast<double>(errors.size()));
  std::sort(errors.begin(), errors.end());
  const double p95 = errors[errors.size() * 95 / 100];
  std::printf(
      "rigid fill of 30 random 0.1-1 s gaps: %zu samples, RMS %.3f mm, 95th pct %.3f mm, "
      "max %.3f mm, %lld samples left unfilled\n",
      errors.size(), rmse, p95, errors.back(), static_cast<long long>(unfilled));
  // The threshold for the seed's method on gaps of 0.1-1 s.
  EXPECT_LE(rmse, 1.0);
  EXPECT_EQ(unfilled, 0);
}

}  // namespace
}  // namespace mocap::apps
