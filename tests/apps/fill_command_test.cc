// SPDX-License-Identifier: Apache-2.0
// `mocap fill` end to end on a simulated take with known truth: random 0.1-1 s gaps cut into
// the ballet72 markers of a noisy take, filled by the seed's rigid-neighbour method, compared
// with the noise-free truth (where the markers really are, on the skin). The takes are the
// simulator's honest default, whose markers ride on skin that moves against the bone by a few
// mm (up to 15) as real skin does (see the walk1 figures in tests/core/gap_fill_test.cc);
// where a test also runs the ideal world (markers on bone, `mocap sim export --ideal`) it says
// why.
#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "apps/commands.h"
#include "common/temp_dir.h"
#include "common/y_up_take.h"
#include "core/c3d_reader.h"
#include "core/c3d_writer.h"
#include "core/trc.h"

namespace mocap::apps {
namespace {

using ::mocap::test::TempDir;

MarkerTake Read(const std::string& path) {
  StatusOr<C3dFile> file = ReadC3d(path);
  EXPECT_TRUE(file.ok()) << file.message();
  return file.ok() ? file->points : MarkerTake{};
}

// A simulated take in `dir`: truth.c3d (noise-free, no gaps), and gaps.c3d with static.c3d
// (0.3 mm of noise per coordinate; `gap_count` random gaps of `gap_seconds` "MIN,MAX"), of the
// honest default or of the ideal world (`ideal`: markers on bone).
void ExportGappedTake(const TempDir& dir, const std::string& motion, double seconds, uint64_t seed,
                      int gap_count, const std::string& gap_seconds, bool ideal = false) {
  SimExportOptions exported;
  exported.motion = motion;
  exported.seconds = seconds;
  exported.seed = seed;
  exported.ideal = ideal;
  exported.quiet = true;
  exported.out_path = dir.File("truth.c3d");
  ASSERT_EQ(RunSimExport(exported), 0);
  exported.noise_mm = 0.3;
  exported.static_path = dir.File("static.c3d");
  exported.out_path = dir.File("gaps.c3d");
  exported.gaps = "random";
  exported.gap_count = gap_count;
  exported.gap_seconds = gap_seconds;
  ASSERT_EQ(RunSimExport(exported), 0);
}

// `method` (and `skeleton`) on gaps.c3d with static.c3d into filled.c3d.
void Fill(const TempDir& dir, const std::string& method, const std::string& skeleton = "") {
  FillOptions fill;
  fill.in_path = dir.File("gaps.c3d");
  fill.static_path = dir.File("static.c3d");
  fill.out_path = dir.File("filled.c3d");
  fill.method = method;
  fill.skeleton = skeleton;
  fill.quiet = true;
  ASSERT_EQ(RunFill(fill), 0);
}

// The rigid fill's RMS error over the gaps' samples, printed; `unfilled` receives the samples it
// left missing.
double RigidFillOfRandomGaps(bool ideal, int64_t* unfilled_out) {
  TempDir dir;
  ExportGappedTake(dir, "grand_battement", 8.0, 4, 30, "0.1,1.0", ideal);
  Fill(dir, "rigid");

  const MarkerTake truth = Read(dir.File("truth.c3d"));
  const MarkerTake gaps = Read(dir.File("gaps.c3d"));
  const MarkerTake filled = Read(dir.File("filled.c3d"));
  EXPECT_EQ(truth.labels, filled.labels);
  EXPECT_EQ(truth.num_frames, filled.num_frames);
  if (truth.labels != filled.labels || truth.num_frames != filled.num_frames) return -1;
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
  EXPECT_GT(errors.size(), 1000u);
  if (errors.empty()) return -1;
  double sum_sq = 0.0;
  for (double e : errors) sum_sq += e * e;
  const double rmse = std::sqrt(sum_sq / static_cast<double>(errors.size()));
  std::sort(errors.begin(), errors.end());
  const double p95 = errors[errors.size() * 95 / 100];
  std::printf(
      "%s: rigid fill of 30 random 0.1-1 s gaps: %zu samples, RMS %.3f mm, 95th pct %.3f mm, "
      "max %.3f mm, %lld samples left unfilled\n",
      ideal ? "ideal world (markers on bone)" : "honest default", errors.size(), rmse, p95,
      errors.back(), static_cast<long long>(unfilled));
  *unfilled_out = unfilled;
  return rmse;
}

// The threshold for the seed's method on gaps of 0.1-1 s is an RMS of 1 mm. The honest
// default misses it: measured 2.74 mm (95th percentile 4.88, max 15.8 mm), because the three
// neighbours and the marker itself move on the skin, each its own way, against the frame the
// static trial saw; what the method can do with markers that ride on bone it does in the ideal
// world, where it meets the threshold (measured 0.85 mm; the rest is the neighbours' 0.3 mm
// noise carried through their frame).
TEST(FillCommand, RandomGapsInASimulatedDanceAreFilledCloseToTheTruth) {
  int64_t unfilled = -1;
  const double rmse = RigidFillOfRandomGaps(/*ideal=*/false, &unfilled);
  EXPECT_GE(rmse, 0.0);
  EXPECT_LE(rmse, 1.25 * 2.74);
  EXPECT_EQ(unfilled, 0);
  const double ideal_rmse = RigidFillOfRandomGaps(/*ideal=*/true, &unfilled);
  EXPECT_GE(ideal_rmse, 0.0);
  EXPECT_LE(ideal_rmse, 1.0);
  EXPECT_EQ(unfilled, 0);
}

// Arm markers in a walk: the elbow barely bends, so triples spanning it (wrist and shoulder
// markers) pass as rigid in the take, while the static trial holds the arm in another pose and
// gives them coordinates centimetres off. The fill must prefer the triple whose static-trial
// coordinates meet the measured marker at the gap's ends.
// `ideal`: markers on bone. Every arm gap must be filled; `rmse` and `worst` receive the RMS over
// the gaps' samples and the worst gap's RMS (mm).
void ArmGapsInAWalk(bool ideal, double* rmse_out, double* worst_out) {
  TempDir dir;
  SimExportOptions exported;
  exported.motion = "walk";
  exported.seconds = 8.0;
  exported.seed = 1;
  exported.ideal = ideal;
  exported.quiet = true;
  exported.out_path = dir.File("truth.c3d");
  ASSERT_EQ(RunSimExport(exported), 0);
  exported.noise_mm = 0.3;
  exported.static_path = dir.File("static.c3d");
  exported.out_path = dir.File("noisy.c3d");
  ASSERT_EQ(RunSimExport(exported), 0);
  const MarkerTake truth = Read(dir.File("truth.c3d"));
  MarkerTake take = Read(dir.File("noisy.c3d"));
  // 0.6 s gaps, one per arm marker, at staggered times (never two at once on one arm).
  const std::vector<std::string> arm = {"RELB", "RELM", "RWRA", "RWRB", "LELB", "LELM",
                                        "LWRA", "LWRB", "RUPA", "LUPA", "RFRA", "LFRA"};
  const int64_t length = 72;
  std::vector<std::pair<int, int64_t>> cuts;
  for (size_t i = 0; i < arm.size(); ++i) {
    const auto it = std::find(take.labels.begin(), take.labels.end(), arm[i]);
    ASSERT_NE(it, take.labels.end()) << arm[i];
    const int point = static_cast<int>(it - take.labels.begin());
    const int64_t first = 60 + static_cast<int64_t>(i) * 75;
    for (int64_t r = first; r < first + length; ++r) take.at(r, point).residual_mm = -1;
    cuts.push_back({point, first});
  }
  C3dWriteOptions write;
  ASSERT_TRUE(WriteC3d(dir.File("gaps.c3d"), take, write).ok());
  Fill(dir, "rigid");
  const MarkerTake filled = Read(dir.File("filled.c3d"));
  double sum_sq = 0, worst = 0;
  int64_t n = 0;
  for (const auto& [point, first] : cuts) {
    double gap_sq = 0;
    for (int64_t r = first; r < first + length; ++r) {
      ASSERT_TRUE(filled.at(r, point).valid()) << take.labels[point] << " row " << r;
      const double e =
          (filled.at(r, point).position_mm - truth.at(r, point).position_mm).cast<double>().norm();
      gap_sq += e * e;
    }
    sum_sq += gap_sq;
    n += length;
    worst = std::max(worst, std::sqrt(gap_sq / length));
  }
  const double rmse = std::sqrt(sum_sq / static_cast<double>(n));
  std::printf("%s: rigid fill of %zu arm gaps of 0.6 s in a walk: RMS %.3f mm, worst gap %.3f mm\n",
              ideal ? "ideal world (markers on bone)" : "honest default", cuts.size(), rmse, worst);
  *rmse_out = rmse;
  *worst_out = worst;
}

// Measured on the honest default: RMS 1.319 mm, worst gap 2.262 mm; in the ideal world 0.770 and
// 0.979 mm. With the best-ranked triple alone (the choice before the static-trial check;
// measured by building core/gap_fill.cc with kStaticTriplesTried = 1) the ideal world gives
// 0.813 and 1.148 mm, but the honest default 1.173 and 1.653 mm: presumably because on skin the
// measured marker at the gap's ends moves with the skin too, so meeting it is weaker evidence of
// the right triple. (On the walk before issue 14, on bone, the check took the fill from 1.81
// to 1.19 mm.) Bounds: the measured figures with 25 % margin.
TEST(FillCommand, ArmGapsInAWalkUseTriplesThatAgreeWithTheStaticTrial) {
  double rmse = -1, worst = -1;
  ArmGapsInAWalk(/*ideal=*/false, &rmse, &worst);
  EXPECT_GE(rmse, 0.0);
  EXPECT_LE(rmse, 1.25 * 1.319);
  EXPECT_LE(worst, 1.25 * 2.262);
  rmse = worst = -1;
  ArmGapsInAWalk(/*ideal=*/true, &rmse, &worst);
  EXPECT_GE(rmse, 0.0);
  EXPECT_LE(rmse, 1.25 * 0.770);
  EXPECT_LE(worst, 1.25 * 0.979);
}

// The skeleton fill: the take solved by the least-squares fit predicts every missing marker from
// the segment it rides on, so even markers without three rigid neighbours are filled.
// The skeleton fill of 12 random gaps in a grand_battement, in `dir` (`ideal`: markers on bone):
// the RMS error over the gaps' samples (mm), or -1; every gap must be filled.
double SkeletonFillOfRandomGaps(const TempDir& dir, bool ideal) {
  ExportGappedTake(dir, "grand_battement", 3.0, 5, 12, "0.1,0.5", ideal);
  Fill(dir, "skeleton", "ballet72");
  const MarkerTake truth = Read(dir.File("truth.c3d"));
  const MarkerTake gaps = Read(dir.File("gaps.c3d"));
  const MarkerTake filled = Read(dir.File("filled.c3d"));
  double sum_sq = 0;
  int64_t n = 0, unfilled = 0;
  for (int64_t f = 0; f < truth.num_frames; ++f) {
    for (int p = 0; p < truth.num_points(); ++p) {
      if (gaps.at(f, p).valid()) continue;
      if (!filled.at(f, p).valid()) {
        ++unfilled;
        continue;
      }
      sum_sq +=
          (filled.at(f, p).position_mm - truth.at(f, p).position_mm).cast<double>().squaredNorm();
      ++n;
    }
  }
  EXPECT_GT(n, 100);
  EXPECT_EQ(unfilled, 0);
  if (n == 0) return -1;
  const double rmse = std::sqrt(sum_sq / static_cast<double>(n));
  std::printf(
      "%s: skeleton fill of 12 random 0.1-0.5 s gaps: %lld samples, RMS %.3f mm, %lld left\n",
      ideal ? "ideal world (markers on bone)" : "honest default", static_cast<long long>(n), rmse,
      static_cast<long long>(unfilled));
  return rmse;
}

// Measured 2.178 mm on the honest default: the fit's rigid model puts each marker where the
// static trial had it on its segment, and the skin has moved it since (in the ideal world,
// markers on bone: 0.622 mm). The walk and pirouette of bench/gap_fill_study are worse.
// Bounds: the measured figures with 25 % margin.
TEST(FillCommand, SkeletonFillPredictsMissingMarkersFromTheSolvedSkeleton) {
  {
    TempDir dir;
    const double rmse = SkeletonFillOfRandomGaps(dir, /*ideal=*/false);
    EXPECT_GE(rmse, 0.0);
    EXPECT_LT(rmse, 1.25 * 2.178);

    // Without a skeleton the method has nothing to ask, and says so.
    FillOptions fill;
    fill.in_path = dir.File("gaps.c3d");
    fill.static_path = dir.File("static.c3d");
    fill.out_path = dir.File("filled2.c3d");
    fill.method = "skeleton";
    testing::internal::CaptureStderr();
    EXPECT_EQ(RunFill(fill), 1);
    EXPECT_NE(testing::internal::GetCapturedStderr().find("--skeleton"), std::string::npos);
  }
  TempDir dir;  // A fresh folder.
  const double ideal_rmse = SkeletonFillOfRandomGaps(dir, /*ideal=*/true);
  EXPECT_GE(ideal_rmse, 0.0);
  EXPECT_LT(ideal_rmse, 1.25 * 0.622);
}

// Another studio's Y-up file: filled as the same take given Z up (in the project's frame, where
// take and static trial meet) and written back in its own axes, C3D and TRC alike.
TEST(FillCommand, YUpTakeIsFilledLikeTheZUpOneAndWrittenInItsOwnAxes) {
  TempDir dir;
  ExportGappedTake(dir, "grand_battement", 3.0, 6, 12, "0.1,0.5");
  Fill(dir, "auto");
  test::WriteAsYUpC3d(dir.File("gaps.c3d"), dir.File("gaps_y.c3d"));
  test::WriteAsYUpC3d(dir.File("static.c3d"), dir.File("static_y.c3d"));
  FillOptions fill;
  fill.in_path = dir.File("gaps_y.c3d");
  fill.static_path = dir.File("static_y.c3d");
  fill.method = "auto";
  fill.quiet = true;
  for (const char* out : {"filled_y.c3d", "filled_y.trc"}) {
    fill.out_path = dir.File(out);
    ASSERT_EQ(RunFill(fill), 0) << out;
  }
  const MarkerTake z_up = Read(dir.File("filled.c3d"));
  const MarkerTake y_up = Read(dir.File("filled_y.c3d"));
  EXPECT_EQ(y_up.axes, kYUpAxes);
  TrcReadOptions trc_y_up;
  trc_y_up.y_up = true;
  const StatusOr<MarkerTake> y_up_trc = ReadTrc(dir.File("filled_y.trc"), trc_y_up);
  ASSERT_TRUE(y_up_trc.ok()) << y_up_trc.message();
  ASSERT_EQ(y_up.samples.size(), z_up.samples.size());
  ASSERT_EQ(y_up_trc->samples.size(), z_up.samples.size());
  int64_t filled_samples = 0;
  for (size_t i = 0; i < z_up.samples.size(); ++i) {
    const MarkerTake::Sample& z = z_up.samples[i];
    const MarkerTake::Sample& y = y_up.samples[i];
    ASSERT_EQ(y.valid(), z.valid()) << i;
    ASSERT_EQ(y_up_trc->samples[i].valid(), z.valid()) << i;
    if (!z.valid()) continue;
    // (x, y, z) Z up is (x, z, -y) Y up, exactly: the fill and both turns lose nothing.
    const Eigen::Vector3f expected(z.position_mm.x(), z.position_mm.z(), -z.position_mm.y());
    ASSERT_EQ(y.position_mm, expected) << i;
    ASSERT_EQ(y_up_trc->samples[i].position_mm, expected) << i;
    EXPECT_EQ(y.camera_mask, z.camera_mask) << i;
    filled_samples += z.camera_mask == 0 ? 1 : 0;
  }
  EXPECT_GT(filled_samples, 100);
}

}  // namespace
}  // namespace mocap::apps
