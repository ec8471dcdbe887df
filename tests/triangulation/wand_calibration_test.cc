// SPDX-License-Identifier: Apache-2.0
// Tests of triangulation/wand_calibration: synthetic wand waves through a known camera ring,
// solved from nominal lenses (focal 5 % off, no distortion) and compared with the truth.
#include "triangulation/wand_calibration.h"

#include <algorithm>
#include <cstdio>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "core/calibration_target.h"
#include "synthetic_wand_wave.h"

namespace mocap::triangulation {
namespace {

using testing::CompareWithTruth;
using testing::MakeWandWave;
using testing::NominalLenses;
using testing::RigErrors;
using testing::StudioRing;
using testing::WandWave;
using testing::WandWaveOptions;

CalibrationTarget Wand500() {
  auto wand = LoadBuiltinCalibrationTarget("wand500");
  EXPECT_TRUE(wand.ok()) << wand.message();
  return *wand;
}

std::vector<std::string> Names(const std::vector<CameraModel>& cameras) {
  std::vector<std::string> names;
  for (const CameraModel& c : cameras) names.push_back(c.name());
  return names;
}

bool Contains(const std::vector<std::string>& lines, const std::string& a, const std::string& b) {
  return std::any_of(lines.begin(), lines.end(), [&](const std::string& l) {
    return l.find(a) != std::string::npos && l.find(b) != std::string::npos;
  });
}

// The thresholds: reprojection RMS <= 1.2x the centroid noise RMS, wand length
// |mean| <= 0.1 mm and std <= 0.3 mm, centres within 1 mm, orientations within 0.02 degrees,
// focal within 0.1 %.
void ExpectNoiseFloor(const WandCalibrationResult& result, const std::vector<CameraModel>& truth,
                      double centroid_rms_px, const std::vector<bool>& use = {}) {
  const RigErrors e = CompareWithTruth(result.cameras, truth, use);
  std::printf(
      "reprojection %.4f px (noise %.4f px), wand length %+.4f +- %.4f mm, centres %.3f mm, "
      "rotations %.4f deg, focal %.4f %%, principal point %.3f px, %.1f s\n",
      result.report.reprojection_rms_px, centroid_rms_px, result.report.wand_length_error_mm_mean,
      result.report.wand_length_error_mm_std, e.position_max_mm, e.rotation_max_deg,
      100.0 * e.focal_max_fraction, e.principal_point_max_px, result.report.solve_seconds);
  EXPECT_LE(result.report.reprojection_rms_px, 1.2 * centroid_rms_px);
  EXPECT_LE(std::abs(result.report.wand_length_error_mm_mean), 0.1);
  EXPECT_LE(result.report.wand_length_error_mm_std, 0.3);
  EXPECT_LE(e.position_max_mm, 1.0);
  EXPECT_LE(e.rotation_max_deg, 0.02);
  EXPECT_LE(e.focal_max_fraction, 1e-3);
  EXPECT_LE(e.principal_point_max_px, 1.0);
}

TEST(WandCalibration, EightCameraRingToTheNoiseFloor) {
  const std::vector<CameraModel> truth = StudioRing(8, 11);
  WandWaveOptions wave_options;
  wave_options.frames = 1500;  // 60 s at 25 Hz: the volume covered, fewer frames to solve.
  wave_options.noise_px = 0.05;
  const WandWave wave = MakeWandWave(truth, Wand500(), wave_options);
  ASSERT_GT(wave.samples.size(), 1000u);

  WandCalibrationOptions options;
  std::vector<std::string> progress;
  auto result = CalibrateFromWand(wave.samples, Wand500(), Names(truth), NominalLenses(truth, 1.05),
                                  options, [&](const std::string& l) { progress.push_back(l); });
  ASSERT_TRUE(result.ok()) << result.message();
  ASSERT_EQ(result->cameras.size(), truth.size());
  for (const CameraCalibrationQuality& q : result->report.cameras) {
    EXPECT_TRUE(q.solved) << q.name;
    EXPECT_GT(q.views, options.min_views_warn) << q.name;
    EXPECT_NE(q.rating, "poor") << q.name;
  }
  EXPECT_TRUE(result->report.warnings.empty()) << result->report.warnings.front();
  EXPECT_EQ(result->report.outlier_views, 0);
  EXPECT_FALSE(progress.empty());
  ExpectNoiseFloor(*result, truth, wave.centroid_rms_px);
  EXPECT_NE(result->report.Table().find("cam_7"), std::string::npos);
}

TEST(WandCalibration, StrayViewsAreDroppedAndAdviceNamesTheEmptyRegion) {
  const std::vector<CameraModel> truth = StudioRing(5, 23);
  WandWaveOptions wave_options;
  wave_options.frames = 1000;
  wave_options.half_extent_mm = 2500;  // A wide sweep: every camera's whole view is covered.
  wave_options.noise_px = 0.03;
  wave_options.stray_view_fraction = 0.05;
  WandWave wave = MakeWandWave(truth, Wand500(), wave_options);
  ASSERT_GT(wave.stray_views, 100);
  // cam_0 never sees the wand in the left half of the lower half of its image.
  const Intrinsics& in0 = truth[0].intrinsics();
  for (WandSample& s : wave.samples) {
    std::erase_if(s.views, [&](const WandView& v) {
      return v.camera == 0 && std::any_of(v.pixels_px.begin(), v.pixels_px.end(), [&](auto& p) {
               return p.x() < 0.5 * in0.width && p.y() > 0.5 * in0.height;
             });
    });
  }
  auto result = CalibrateFromWand(wave.samples, Wand500(), Names(truth), NominalLenses(truth, 1.05),
                                  WandCalibrationOptions{});
  ASSERT_TRUE(result.ok()) << result.message();
  std::printf("%s", result->report.Table().c_str());
  EXPECT_GE(result->report.outlier_views, 0.8 * wave.stray_views);  // 5-50 px: all found.
  ExpectNoiseFloor(*result, truth, wave.centroid_rms_px);
  EXPECT_NE(result->report.cameras[0].advice.find("lower left"), std::string::npos)
      << result->report.cameras[0].advice;
}

TEST(WandCalibration, CameraWithFewViewsWarnsAndOneWithNoneIsLeftOut) {
  const std::vector<CameraModel> truth = StudioRing(6, 5);
  WandWaveOptions wave_options;
  wave_options.frames = 1500;
  WandWave wave = MakeWandWave(truth, Wand500(), wave_options);
  // cam_2 keeps 100 views spread over the wave; cam_4 sees nothing.
  int cam2_views = 0;
  for (const WandSample& s : wave.samples) {
    for (const WandView& v : s.views) cam2_views += v.camera == 2 ? 1 : 0;
  }
  ASSERT_GT(cam2_views, 400);
  int seen = 0, kept = 0;
  for (WandSample& s : wave.samples) {
    std::erase_if(s.views, [&](const WandView& v) {
      if (v.camera == 4) return true;
      if (v.camera != 2) return false;
      const bool keep = kept < 100 && seen++ % (cam2_views / 100) == 0;
      kept += keep ? 1 : 0;
      return !keep;
    });
  }
  ASSERT_EQ(kept, 100);
  auto result = CalibrateFromWand(wave.samples, Wand500(), Names(truth), NominalLenses(truth, 1.05),
                                  WandCalibrationOptions{});
  ASSERT_TRUE(result.ok()) << result.message();
  const WandCalibrationReport& report = result->report;
  ASSERT_EQ(report.cameras.size(), 6u);
  EXPECT_TRUE(report.cameras[2].solved);
  EXPECT_LE(report.cameras[2].views, 100);
  EXPECT_TRUE(Contains(report.warnings, "cam_2", "only"));
  EXPECT_FALSE(report.cameras[2].advice.empty());
  EXPECT_NE(report.cameras[2].rating, "excellent");
  EXPECT_FALSE(report.cameras[4].solved);
  EXPECT_TRUE(Contains(report.warnings, "cam_4", "not solved"));
  EXPECT_EQ(report.rig_rating, "poor");
  // The other cameras are still right, and cam_2 nearly so.
  const RigErrors e =
      CompareWithTruth(result->cameras, truth, {true, true, true, true, false, true});
  EXPECT_LE(e.position_max_mm, 1.0);
  EXPECT_LE(e.rotation_max_deg, 0.06);  // cam_2's orientation rests on its 100 views.
  const RigErrors e_others =
      CompareWithTruth(result->cameras, truth, {true, true, false, true, false, true});
  EXPECT_LE(e_others.position_max_mm, 1.0);
  EXPECT_LE(e_others.rotation_max_deg, 0.02);
}

TEST(WandCalibration, PairwiseBaselineIsLessAccurateThanTheGlobalSolve) {
  const std::vector<CameraModel> truth = StudioRing(4, 3);
  WandWaveOptions wave_options;
  wave_options.frames = 800;
  const WandWave wave = MakeWandWave(truth, Wand500(), wave_options);
  WandCalibrationOptions options;
  const auto nominal = NominalLenses(truth, 1.05);
  auto ours = CalibrateFromWand(wave.samples, Wand500(), Names(truth), nominal, options);
  auto pairwise =
      CalibrateFromWandPairwise(wave.samples, Wand500(), Names(truth), nominal, options);
  ASSERT_TRUE(ours.ok()) << ours.message();
  ASSERT_TRUE(pairwise.ok()) << pairwise.message();
  const RigErrors e_ours = CompareWithTruth(ours->cameras, truth);
  const RigErrors e_pair = CompareWithTruth(pairwise->cameras, truth);
  // The baseline is a working calibration, only a less accurate one.
  EXPECT_LE(e_pair.position_max_mm, 20.0);
  EXPECT_LE(e_pair.rotation_max_deg, 0.5);
  EXPECT_LE(std::abs(pairwise->report.wand_length_error_mm_mean), 1.0);
  EXPECT_LT(e_ours.position_max_mm, e_pair.position_max_mm);
  EXPECT_LT(ours->report.reprojection_rms_px, pairwise->report.reprojection_rms_px);
}

TEST(WandCalibration, BadInputGivesAStatusNotACrash) {
  const std::vector<CameraModel> truth = StudioRing(3, 1);
  const auto nominal = NominalLenses(truth, 1.0);
  std::vector<WandSample> samples(1);
  samples[0].views.push_back({7, {{1, 1}, {2, 2}, {3, 3}}});  // Unknown camera.
  samples[0].views.push_back({0, {{1, 1}}});                  // Wrong marker count.
  auto no_pairs = CalibrateFromWand(samples, Wand500(), Names(truth), nominal, {});
  EXPECT_FALSE(no_pairs.ok());
  EXPECT_NE(no_pairs.message().find("wave"), std::string::npos) << no_pairs.message();
  auto mismatch = CalibrateFromWand(samples, Wand500(), {"a", "b"}, nominal, {});
  EXPECT_FALSE(mismatch.ok());
  EXPECT_NE(mismatch.message().find("names"), std::string::npos) << mismatch.message();
}

TEST(WandCalibrationOptions, CheckNamesTheField) {
  EXPECT_TRUE(WandCalibrationOptions{}.Check().ok());
  WandCalibrationOptions o;
  o.robust_loss_px = 0;
  EXPECT_NE(o.Check().message().find("robust_loss_px"), std::string::npos);
  o = {};
  o.min_views_warn = o.min_views_to_solve - 1;
  EXPECT_NE(o.Check().message().find("min_views_warn"), std::string::npos);
  o = {};
  o.ransac_confidence = 1.0;
  EXPECT_NE(o.Check().message().find("ransac_confidence"), std::string::npos);
  o = {};
  o.coverage_cols = 0;
  EXPECT_NE(o.Check().message().find("coverage_cols"), std::string::npos);
}

TEST(WandCoverage, CountsViewsAndCells) {
  Intrinsics in;
  in.width = 600;
  in.height = 400;
  in.fx = in.fy = 500;
  WandCoverage coverage({"a", "b"}, {in, in}, 3, 2);  // Cells of 200 x 200 px.
  WandSample s;
  s.views.push_back({0, {{10, 10}, {250, 10}, {590, 390}}});  // Cells (0,0), (0,1), (1,2).
  s.views.push_back({5, {{10, 10}, {20, 20}, {30, 30}}});     // Unknown camera: ignored.
  coverage.Add(s);
  coverage.Add(s);
  EXPECT_EQ(coverage.Views(0), 2);
  EXPECT_EQ(coverage.Views(1), 0);
  EXPECT_DOUBLE_EQ(coverage.Coverage(0), 3.0 / 6.0);
  EXPECT_DOUBLE_EQ(coverage.Coverage(1), 0.0);
  EXPECT_EQ(coverage.Line(), "a 2 50% | b 0 0%");
}

}  // namespace
}  // namespace mocap::triangulation
