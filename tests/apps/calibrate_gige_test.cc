// SPDX-License-Identifier: Apache-2.0
// `mocap calibrate wand --rig rig.toml` on a rig of GigE Vision cameras, as a studio runs it:
// rig.toml names `aravis` cameras by address, the wand wave is captured live from them (here
// firmware_sim's cameras on loopback, hardware-triggered by a simulated sync unit), and the solve
// is checked against the simulator's truth.
#include <atomic>
#include <chrono>
#include <filesystem>
#include <memory>
#include <string>
#include <thread>

#include <gtest/gtest.h>

#include "acquisition/aravis_backend.h"
#include "acquisition/loopback_namespace.h"
#include "apps/commands.h"
#include "apps/studio.h"
#include "common/temp_dir.h"
#include "core/calibration_io.h"
#include "core/rig_config.h"
#include "firmware_sim/gige_camera.h"
#include "firmware_sim/sim_world.h"

namespace mocap::apps {
namespace {

// Before main, while the process has one thread: a loopback-only network of the test's own.
const Status& Namespace() {
  static const Status status = acquisition::EnterLoopbackNamespace(6);
  return status;
}
[[maybe_unused]] const bool kNamespaceEntered = Namespace().ok();

TEST(CalibrateWand, ARigOfGigeCamerasIsRecordedLiveAndSolved) {
  ASSERT_TRUE(Namespace().ok()) << Namespace().message();
  test::TempDir dir;
  constexpr double kFps = 60;
  sim::SimWorldOptions options;
  options.scene = "wand_wave";
  options.num_cameras = 4;
  options.fps = kFps;
  options.seconds = 60;
  options.rig.focal_px *= 1280.0 / options.rig.width;
  options.rig.width = 1280;
  options.rig.height = 1024;
  options.drop_probability = 0;
  auto created = sim::SimWorld::Create(options);
  ASSERT_TRUE(created.ok()) << created.message();
  const std::shared_ptr<const sim::SimWorld> world(std::move(created).value());

  // The studio's rig.toml: nominal lenses 5 % off, the static masks learned from the empty
  // volume of the same rig (the images over the wire are the simulator's bit for bit), then
  // every camera an `aravis` camera at its address, triggered on Line0.
  RigConfig rig = MakeSimRigConfig(*world, 0.05);
  auto masks = LearnSimMasks(options, dir.path().string(), acquisition::DetectorOptions{}, &rig);
  ASSERT_TRUE(masks.ok()) << masks.message();
  auto server = sim::GigeCameraServer::Start(world, sim::GigeCameraOptions{});
  ASSERT_TRUE(server.ok()) << server.message();
  rig.rate_hz = kFps;
  rig.sync = SyncMode::kTrigger;
  for (int i = 0; i < static_cast<int>(rig.cameras.size()); ++i) {
    RigCameraConfig& camera = rig.cameras[static_cast<size_t>(i)];
    camera.backend = acquisition::kAravisBackendName;
    camera.id = (*server)->Address(i);
    camera.exposure_us = world->options().exposure_us;
    camera.settings = {
        {"trigger_source", "Line0"}, {"packet_size", "8000"}, {"stream_buffers", "64"}};
  }
  const std::string rig_path = dir.File("rig.toml");
  ASSERT_TRUE(WriteRigConfig(rig_path, rig).ok());

  // The sync unit pulses the trigger line at the rig's rate the whole time.
  std::atomic<bool> stop{false};
  std::thread sync([&] {
    auto next = std::chrono::steady_clock::now();
    while (!stop) {
      (*server)->FireLineTrigger();
      next += std::chrono::duration_cast<std::chrono::steady_clock::duration>(
          std::chrono::duration<double>(1.0 / kFps));
      std::this_thread::sleep_until(next);
    }
  });
  CalibrateWandOptions calibrate;
  calibrate.rig_path = rig_path;
  calibrate.record_dir = dir.File("wand");
  calibrate.out_path = dir.File("calibration.toml");
  calibrate.seconds = 20;
  calibrate.quiet = true;
  const int code = RunCalibrateWand(calibrate);
  stop = true;
  sync.join();
  ASSERT_EQ(code, 0);
  auto calibration = ReadCalibration(calibrate.out_path);
  ASSERT_TRUE(calibration.ok()) << calibration.message();
  const CalibrationErrors errors = CompareCalibration(calibration->cameras, world->cameras(), true);
  const double rms = calibration->quality.at("reprojection_rms_px");
  std::printf(
      "wand over GigE (4 cameras, 1280x1024, 20 s at 60 Hz): RMS %.4f px, camera centres within "
      "%.3f mm, orientations within %.4f deg of truth (rigidly aligned)\n",
      rms, errors.position_error_mm_max, errors.rotation_error_deg_max);
  // The take is on disk as recorded from the cameras.
  EXPECT_TRUE(std::filesystem::exists(dir.File("wand/raw.sqlite")));
  // Measured 0.037 px, 1.13 mm, 0.040 deg (a live take: which frames a loaded machine loses
  // varies from run to run); bounds 1.5 times that.
  EXPECT_LT(rms, 0.056);
  EXPECT_LT(errors.position_error_mm_max, 1.7);
  EXPECT_LT(errors.rotation_error_deg_max, 0.06);
}

}  // namespace
}  // namespace mocap::apps
