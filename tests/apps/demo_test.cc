// SPDX-License-Identifier: Apache-2.0
// End to end: a short simulated take through the whole pipeline, judged against ground truth.
#include <cmath>
#include <filesystem>
#include <fstream>

#include <unistd.h>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "apps/commands.h"

namespace mocap::apps {
namespace {

// A fresh output folder per test and process, so parallel runs never share one.
std::string OutDir(const std::string& name) {
  const auto dir =
      std::filesystem::temp_directory_path() / ("mocap_" + name + "_" + std::to_string(::getpid()));
  std::filesystem::remove_all(dir);
  return dir.string();
}

// Runs the demo; an empty object when it failed (the test then fails on its first field).
nlohmann::json RunAndReadReport(const DemoOptions& options) {
  const int code = RunDemo(options);
  EXPECT_EQ(code, 0);
  std::ifstream in(options.out_dir + "/report.json");
  EXPECT_TRUE(in.good()) << "no report.json in " << options.out_dir;
  if (code != 0 || !in.good()) return nlohmann::json::object();
  return nlohmann::json::parse(in, nullptr, /*allow_exceptions=*/false);
}

// The studio workflow: masks, wand wave from nominal lenses (focal 5 % off), L-frame, capture
// with the solved calibration. The foundation's thresholds must still hold.
TEST(Demo, SolvedCalibrationMeetsTheFoundationThresholds) {
  DemoOptions options;
  options.out_dir = OutDir("demo_calibrated_test");
  options.seconds = 1.0;
  options.wand_seconds = 20.0;
  options.wand_max_frames = 1500;
  options.quiet = true;
  const nlohmann::json report = RunAndReadReport(options);
  ASSERT_FALSE(report.empty());
  const nlohmann::json& calibration = report["calibration"];
  EXPECT_EQ(calibration["source"].get<std::string>(), "wand wave + L-frame");
  EXPECT_LE(calibration["reprojection_rms_px"].get<double>(), 0.1);
  EXPECT_LE(std::abs(calibration["wand_length_error_mm_mean"].get<double>()), 0.1);
  EXPECT_LE(calibration["wand_length_error_mm_std"].get<double>(), 0.3);
  EXPECT_LE(calibration["camera_position_error_mm_max"].get<double>(), 2.0);
  EXPECT_LE(calibration["camera_rotation_error_deg_max"].get<double>(), 0.05);
  EXPECT_GT(calibration["solve_seconds"].get<double>(), 0.0);
  EXPECT_GE(report["reconstruction"]["reconstructed_fraction"].get<double>(), 0.98);
  EXPECT_LE(report["reconstruction"]["rmse_mm"].get<double>(), 0.5);
  EXPECT_LE(report["reconstruction"]["ghost_fraction"].get<double>(), 0.01);
  for (const char* file : {"/rig.toml", "/wand/raw.sqlite", "/floor/raw.sqlite", "/raw.sqlite",
                           "/calibration.toml", "/markers.c3d"}) {
    EXPECT_TRUE(std::filesystem::exists(options.out_dir + file)) << file;
  }
}

TEST(Demo, ShortGrandBattementMeetsTheAccuracyThresholds) {
  DemoOptions options;
  options.out_dir = OutDir("demo_test");
  options.seconds = 1.0;
  options.quiet = true;
  options.calibrate = false;  // The simulator's calibration: this test is about capture.
  const nlohmann::json report = RunAndReadReport(options);
  ASSERT_FALSE(report.empty());
  EXPECT_EQ(report["frames"].get<int>(), 120);
  EXPECT_EQ(report["cameras"].get<int>(), 8);
  EXPECT_EQ(report["truth"]["markers"].get<int>(), 72);
  EXPECT_GE(report["reconstruction"]["reconstructed_fraction"].get<double>(), 0.98);
  EXPECT_LE(report["reconstruction"]["rmse_mm"].get<double>(), 0.5);
  EXPECT_GT(report["reconstruction"]["rmse_mm"].get<double>(), 0.0);
  EXPECT_LE(report["reconstruction"]["ghost_fraction"].get<double>(), 0.01);
  EXPECT_LE(report["detection"]["centroid_rmse_px"].get<double>(), 0.1);
  EXPECT_TRUE(std::filesystem::exists(options.out_dir + "/markers.c3d"));
  EXPECT_TRUE(std::filesystem::exists(options.out_dir + "/calibration.toml"));
  // The stray reflections (3 per camera) are learned from the empty volume and masked.
  EXPECT_GE(report["detection"]["masked_centroids"].get<int64_t>(), 3 * 8 * 120 * 9 / 10);
  EXPECT_TRUE(std::filesystem::exists(options.out_dir + "/masks/cam_0.pgm"));
}

TEST(Demo, DroppedFramesAreAccountedAndDoNotBreakReconstruction) {
  DemoOptions options;
  options.out_dir = OutDir("demo_drop_test");
  options.seconds = 0.5;
  options.motion = "walk";
  options.drop_probability = 0.05;
  options.quiet = true;
  options.calibrate = false;  // The simulator's calibration: this test is about capture.
  const nlohmann::json report = RunAndReadReport(options);
  ASSERT_FALSE(report.empty());
  EXPECT_EQ(report["frames"].get<int>(), 60);
  int64_t dropped = 0;
  for (const auto& c : report["acquisition"]["cameras"])
    dropped += c["dropped_by_device"].get<int64_t>();
  EXPECT_GT(dropped, 0);
  EXPECT_GT(report["acquisition"]["incomplete_frame_sets"].get<int>(), 0);
  EXPECT_GE(report["reconstruction"]["reconstructed_fraction"].get<double>(), 0.97);
  EXPECT_LE(report["reconstruction"]["ghost_fraction"].get<double>(), 0.02);
}

TEST(Demo, SixCameraRigStillReconstructsWalking) {
  DemoOptions options;
  options.out_dir = OutDir("demo_six_test");
  options.seconds = 1.0;
  options.cameras = 6;
  options.motion = "walk";
  options.quiet = true;
  options.calibrate = false;  // The simulator's calibration: this test is about capture.
  const nlohmann::json report = RunAndReadReport(options);
  ASSERT_FALSE(report.empty());
  EXPECT_EQ(report["cameras"].get<int>(), 6);
  // Fewer cameras leave more markers with two clean views, which the tracker's predictions
  // disambiguate; merged blobs (split in the detector's next issue) cost the rest.
  EXPECT_GE(report["reconstruction"]["reconstructed_fraction"].get<double>(), 0.97);
  EXPECT_LE(report["reconstruction"]["rmse_mm"].get<double>(), 0.5);
  EXPECT_LE(report["reconstruction"]["ghost_fraction"].get<double>(), 0.01);
}

TEST(Demo, BadOptionsFailWithAMessage) {
  DemoOptions options;
  options.out_dir = OutDir("demo_bad_test");
  options.motion = "tango";
  options.quiet = true;
  options.calibrate = false;  // The simulator's calibration: this test is about capture.
  EXPECT_NE(RunDemo(options), 0);
  EXPECT_FALSE(std::filesystem::exists(options.out_dir + "/report.json"));
}

}  // namespace
}  // namespace mocap::apps
