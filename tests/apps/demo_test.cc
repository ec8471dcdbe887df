// SPDX-License-Identifier: Apache-2.0
// End to end: a short simulated take through the whole pipeline, judged against ground truth.
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>

#include <unistd.h>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "apps/commands.h"
#include "apps/studio.h"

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

// The figures of a run, printed so that the bounds below can be checked against them.
void PrintFigures(const char* name, const nlohmann::json& report) {
  const nlohmann::json& r = report["reconstruction"];
  std::printf(
      "%s: reconstructed %.4f, rmse %.3f mm, ghosts %.4f (phantoms %.4f), centroids %.4f px "
      "(whole and new %.4f)\n",
      name, r["reconstructed_fraction"].get<double>(), r["rmse_mm"].get<double>(),
      r["ghost_fraction"].get<double>(), r["phantom_fraction"].get<double>(),
      report["detection"]["centroid_rmse_px"].get<double>(),
      report["detection"]["centroids"]["whole_new"]["rmse_px"].get<double>());
}

// Every bound below is 1.5x what the deterministic run measures on the honest simulated studio
// (docs/simulator.md; the figure in the comment), for a fraction 1.5x its shortfall from 1. A
// mean that should be zero is bounded by 1.5x the larger of its value and its standard error.

// The studio workflow: masks, wand wave from nominal lenses (focal 5 % off), L-frame, capture
// with the solved calibration.
TEST(Demo, SolvedCalibrationMeetsTheFoundationThresholds) {
  DemoOptions options;
  options.out_dir = OutDir("demo_calibrated_test");
  options.seconds = 1.0;
  options.wand_seconds = 20.0;
  options.wand_max_frames = 1500;
  options.quiet = true;
  const nlohmann::json report = RunAndReadReport(options);
  ASSERT_FALSE(report.empty());
  PrintFigures("calibrated", report);
  const nlohmann::json& calibration = report["calibration"];
  EXPECT_EQ(calibration["source"].get<std::string>(), "wand wave + L-frame");
  EXPECT_LE(calibration["reprojection_rms_px"].get<double>(), 0.053);  // 0.035
  // The goal: the solve within 1.2x of the wand's centroid noise floor (0.92).
  EXPECT_LE(calibration["reprojection_over_centroid_rms"].get<double>(), 1.2);
  // 0.0004 mm, standard error 0.0865 / sqrt(~1500 frames) = 0.0022 mm.
  EXPECT_LE(std::abs(calibration["wand_length_error_mm_mean"].get<double>()), 0.0033);
  EXPECT_LE(calibration["wand_length_error_mm_std"].get<double>(), 0.13);        // 0.0865
  EXPECT_LE(calibration["camera_position_error_mm_max"].get<double>(), 1.12);    // 0.747
  EXPECT_LE(calibration["camera_rotation_error_deg_max"].get<double>(), 0.036);  // 0.0241
  EXPECT_GT(calibration["solve_seconds"].get<double>(), 0.0);
  EXPECT_GE(report["reconstruction"]["reconstructed_fraction"].get<double>(), 0.987);  // 0.9916
  EXPECT_LE(report["reconstruction"]["rmse_mm"].get<double>(), 0.51);                  // 0.329
  EXPECT_LE(report["reconstruction"]["ghost_fraction"].get<double>(), 0.023);          // 0.0150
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
  PrintFigures("true calibration", report);
  EXPECT_EQ(report["frames"].get<int>(), 120);
  EXPECT_EQ(report["cameras"].get<int>(), 8);
  EXPECT_EQ(report["truth"]["markers"].get<int>(), 72);
  EXPECT_GE(report["reconstruction"]["reconstructed_fraction"].get<double>(), 0.987);  // 0.9917
  EXPECT_LE(report["reconstruction"]["rmse_mm"].get<double>(), 0.48);                  // 0.324
  EXPECT_GT(report["reconstruction"]["rmse_mm"].get<double>(), 0.0);
  EXPECT_LE(report["reconstruction"]["ghost_fraction"].get<double>(), 0.021);  // 0.0139
  EXPECT_LE(report["detection"]["centroid_rmse_px"].get<double>(), 0.255);     // 0.1697
  EXPECT_LE(report["detection"]["centroids"]["whole_new"]["rmse_px"].get<double>(),
            0.077);  // 0.0515
  EXPECT_TRUE(std::filesystem::exists(options.out_dir + "/markers.c3d"));
  EXPECT_TRUE(std::filesystem::exists(options.out_dir + "/calibration.toml"));
  // The static lights learned from the empty volume are masked: 3 strays per camera, the other
  // cameras' strobes in view and their floor images (9,110 centroids over 8 x 120 frames).
  EXPECT_GE(report["detection"]["masked_centroids"].get<int64_t>(), 9110 * 2 / 3);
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
  PrintFigures("drops", report);
  EXPECT_EQ(report["frames"].get<int>(), 60);
  int64_t dropped = 0;
  for (const auto& c : report["acquisition"]["cameras"])
    dropped += c["dropped_by_device"].get<int64_t>();
  EXPECT_GT(dropped, 0);
  EXPECT_GT(report["acquisition"]["incomplete_frame_sets"].get<int>(), 0);
  EXPECT_GE(report["reconstruction"]["reconstructed_fraction"].get<double>(), 0.966);  // 0.9777
  EXPECT_LE(report["reconstruction"]["rmse_mm"].get<double>(), 0.42);                  // 0.277
  EXPECT_LE(report["reconstruction"]["ghost_fraction"].get<double>(), 0.0065);         // 0.0043
}

// The whole studio workflow over the wire: the simulated rig served as GigE Vision cameras on
// loopback, every take captured through the aravis backend, hardware-triggered by the simulated
// sync unit. The images are the world's bit for bit, so every camera frame of the take has
// exactly the in-process demo's centroids (read back from both raw stores), and the figures are
// the in-process demo's (equal when no frame came late to its set; a loaded machine may make one
// late, which moves them by a few thousandths).
TEST(Demo, OverGigeCapturesExactlyWhatTheInProcessDemoDoes) {
  DemoOptions options;
  const std::string gige_dir = OutDir("demo_gige_test");
  const std::string local_dir = OutDir("demo_gige_reference_test");
  options.out_dir = gige_dir;
  options.cameras = 3;
  options.fps = 30;
  options.seconds = 1.0;
  options.calibrate = false;
  options.quiet = true;
  options.over_gige = true;
  const nlohmann::json gige = RunAndReadReport(options);
  ASSERT_FALSE(gige.empty());
  PrintFigures("over GigE", gige);
  for (const auto& c : gige["acquisition"]["cameras"]) {
    EXPECT_EQ(c["completed"].get<int64_t>(), 30) << c["name"];
    EXPECT_EQ(c["lost"].get<int64_t>(), 0) << c["name"];
    EXPECT_EQ(c["incomplete"].get<int64_t>(), 0) << c["name"];
    // The settings each camera took, read back from it over GVCP.
    const nlohmann::json& taken = c["settings"];
    EXPECT_EQ(taken["PixelFormat"], "Mono8");
    EXPECT_EQ(taken["TriggerMode"], "On");
    EXPECT_EQ(taken["TriggerSource"], "Line0");
    EXPECT_EQ(taken["GevSCPSPacketSize"], "8000");
    EXPECT_EQ(taken["ExposureTime"], "500");
    EXPECT_EQ(taken["LineSource[Line1]"], "ExposureActive");
  }
  // Triggered cameras stamp the trigger on their own clocks: a set's stamps are as far apart as
  // the simulated clocks' offsets (within +-300 us) and drift (30 ppm over the 1 s take) allow.
  EXPECT_GT(gige["acquisition"]["set_spread_us"]["max"].get<double>(), 0.0);
  EXPECT_LT(gige["acquisition"]["set_spread_us"]["max"].get<double>(), 660.0);
  // The same world in process: 1280 x 1024 cameras with the default field of view, no drops.
  options.out_dir = local_dir;
  options.over_gige = false;
  options.sim_options = {"camera_width=1280", "camera_height=1024", "focal_px=718.75",
                         "drop_probability=0"};
  const nlohmann::json local = RunAndReadReport(options);
  ASSERT_FALSE(local.empty());
  PrintFigures("in process", local);
  // Frame for frame: every camera frame both takes have carries the same centroids.
  std::vector<std::string> names;
  auto over_wire = ReadTake(gige_dir, "", &names);
  auto in_process = ReadTake(local_dir, "", &names);
  ASSERT_TRUE(over_wire.ok()) << over_wire.message();
  ASSERT_TRUE(in_process.ok()) << in_process.message();
  std::map<std::pair<size_t, FrameId>, const CameraCentroids*> reference;
  for (const FrameSet2D& set : *in_process) {
    for (size_t c = 0; c < set.cameras.size(); ++c) {
      if (set.cameras[c].present) reference[{c, set.cameras[c].frame_id}] = &set.cameras[c];
    }
  }
  int compared = 0, different = 0;
  for (const FrameSet2D& set : *over_wire) {
    for (size_t c = 0; c < set.cameras.size(); ++c) {
      if (!set.cameras[c].present) continue;
      const auto it = reference.find({c, set.cameras[c].frame_id});
      if (it == reference.end()) continue;
      ++compared;
      const auto& a = set.cameras[c].centroids;
      const auto& b = it->second->centroids;
      bool same = a.size() == b.size();
      for (size_t i = 0; same && i < a.size(); ++i) {
        same = a[i].x_px == b[i].x_px && a[i].y_px == b[i].y_px && a[i].area_px == b[i].area_px;
      }
      different += same ? 0 : 1;
    }
  }
  std::printf("over GigE vs in process: %d camera frames compared, %d differ\n", compared,
              different);
  EXPECT_GE(compared, 3 * 30 - 3);
  EXPECT_EQ(different, 0);
  EXPECT_NEAR(gige["reconstruction"]["reconstructed_fraction"].get<double>(),
              local["reconstruction"]["reconstructed_fraction"].get<double>(), 0.005);
  EXPECT_NEAR(gige["reconstruction"]["rmse_mm"].get<double>(),
              local["reconstruction"]["rmse_mm"].get<double>(), 0.005);
  EXPECT_NEAR(gige["detection"]["centroid_rmse_px"].get<double>(),
              local["detection"]["centroid_rmse_px"].get<double>(), 0.001);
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
  PrintFigures("six cameras", report);
  EXPECT_EQ(report["cameras"].get<int>(), 6);
  // The walk goes round the whole floor: at its edge, six cameras leave many markers in two
  // views or one.
  EXPECT_GE(report["reconstruction"]["reconstructed_fraction"].get<double>(), 0.845);  // 0.8951
  EXPECT_LE(report["reconstruction"]["rmse_mm"].get<double>(), 0.53);                  // 0.356
  EXPECT_LE(report["reconstruction"]["ghost_fraction"].get<double>(), 0.0078);         // 0.0047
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
