// SPDX-License-Identifier: Apache-2.0
// Tests of rig.toml: a written rig reads back field for field, and bad files name the field.
#include "core/rig_config.h"

#include <string>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "common/temp_dir.h"

namespace mocap {
namespace {

using ::testing::HasSubstr;

RigConfig SampleRig() {
  RigConfig rig;
  rig.name = "studio A";
  rig.rate_hz = 240;
  rig.sync = SyncMode::kPtp;
  rig.discovery_interfaces = {"lo", "eth1"};
  for (int i = 0; i < 3; ++i) {
    RigCameraConfig camera;
    camera.name = "cam_" + std::to_string(i);
    camera.backend = i == 2 ? "v4l2" : "aravis";
    camera.id = "127.0.0." + std::to_string(10 + i);
    camera.exposure_us = 350.5 + i;
    camera.gain_db = 1.25 * i;
    camera.threshold = 30 + i;
    camera.mask = i == 1 ? "" : "masks/cam_" + std::to_string(i) + ".pgm";
    camera.width = 2048;
    camera.height = 1088;
    camera.focal_px = 1150.0 + 0.1 * i;
    if (i == 0) {
      camera.cx_px = 1020.25;
      camera.cy_px = 540.75;
      camera.distortion = Distortion{-0.2, 0.07, 1e-4, -2e-4, 0.01};
      camera.settings = {{"pixel_format", "Mono12p"}, {"packet_size", "8000"}};
    }
    rig.cameras.push_back(camera);
  }
  return rig;
}

TEST(RigConfig, WrittenRigReadsBackFieldForField) {
  test::TempDir dir;
  const RigConfig rig = SampleRig();
  const std::string path = dir.File("rig.toml");
  ASSERT_TRUE(WriteRigConfig(path, rig).ok());
  const auto read = ReadRigConfig(path);
  ASSERT_TRUE(read.ok()) << read.message();
  EXPECT_EQ(read->name, rig.name);
  EXPECT_EQ(read->rate_hz, rig.rate_hz);
  EXPECT_EQ(read->sync, rig.sync);
  EXPECT_EQ(read->discovery_interfaces, rig.discovery_interfaces);
  EXPECT_EQ(read->folder, dir.path().string());
  ASSERT_EQ(read->cameras.size(), rig.cameras.size());
  for (size_t i = 0; i < rig.cameras.size(); ++i) {
    const RigCameraConfig& a = rig.cameras[i];
    const RigCameraConfig& b = read->cameras[i];
    EXPECT_EQ(a.name, b.name);
    EXPECT_EQ(a.backend, b.backend);
    EXPECT_EQ(a.id, b.id);
    EXPECT_EQ(a.exposure_us, b.exposure_us);
    EXPECT_EQ(a.gain_db, b.gain_db);
    EXPECT_EQ(a.threshold, b.threshold);
    EXPECT_EQ(a.mask, b.mask);
    EXPECT_EQ(a.width, b.width);
    EXPECT_EQ(a.height, b.height);
    EXPECT_EQ(a.focal_px, b.focal_px);
    EXPECT_EQ(a.cx_px, b.cx_px);
    EXPECT_EQ(a.cy_px, b.cy_px);
    EXPECT_EQ(a.distortion.k1, b.distortion.k1);
    EXPECT_EQ(a.distortion.k2, b.distortion.k2);
    EXPECT_EQ(a.distortion.p1, b.distortion.p1);
    EXPECT_EQ(a.distortion.p2, b.distortion.p2);
    EXPECT_EQ(a.distortion.k3, b.distortion.k3);
    EXPECT_EQ(a.settings, b.settings);
  }
  EXPECT_EQ(read->MaskPath(0), (dir.path() / "masks/cam_0.pgm").string());
  EXPECT_EQ(read->MaskPath(1), "");
  EXPECT_FALSE(read->volume_world_mm.has_value());
}

// A hand-written [camera.settings] table: numbers and booleans come through as their text; a
// nested table is an error naming it.
TEST(RigConfig, CameraSettingsTableReadsAsText) {
  test::TempDir dir;
  const std::string good = dir.Write("rig.toml", R"(
rate_hz = 120
[[camera]]
name = "c0"
backend = "aravis"
id = "127.0.0.2"
width = 1280
height = 1024
focal_px = 1000
[camera.settings]
pixel_format = "Mono10p"
packet_size = 8000
packet_resend = false
ptp_timeout_s = 2.5
)");
  const auto read = ReadRigConfig(good);
  ASSERT_TRUE(read.ok()) << read.message();
  const std::map<std::string, std::string> expected = {{"pixel_format", "Mono10p"},
                                                       {"packet_size", "8000"},
                                                       {"packet_resend", "false"},
                                                       {"ptp_timeout_s", "2.5"}};
  EXPECT_EQ(read->cameras.at(0).settings, expected);
  const std::string bad = dir.Write("bad.toml", R"(
rate_hz = 120
[[camera]]
name = "c0"
width = 1280
height = 1024
focal_px = 1000
[camera.settings]
roi = { x = 1 }
)");
  const auto error = ReadRigConfig(bad);
  ASSERT_FALSE(error.ok());
  EXPECT_THAT(error.message(), HasSubstr("settings.roi"));
}

TEST(RigConfig, CaptureVolumeReadsBack) {
  test::TempDir dir;
  RigConfig rig = SampleRig();
  rig.volume_world_mm =
      Eigen::AlignedBox3d(Eigen::Vector3d(-3000.5, -2500, -100), Eigen::Vector3d(3000, 2500, 2800));
  const std::string path = dir.File("rig.toml");
  ASSERT_TRUE(WriteRigConfig(path, rig).ok());
  const auto read = ReadRigConfig(path);
  ASSERT_TRUE(read.ok()) << read.message();
  ASSERT_TRUE(read->volume_world_mm.has_value());
  EXPECT_EQ(read->volume_world_mm->min(), rig.volume_world_mm->min());
  EXPECT_EQ(read->volume_world_mm->max(), rig.volume_world_mm->max());
  EXPECT_THAT(test::ReadText(path), HasSubstr("[volume]"));
}

TEST(RigConfig, NominalIntrinsicsDefaultToTheImageCentre) {
  RigCameraConfig camera;
  camera.width = 2048;
  camera.height = 1088;
  camera.focal_px = 1200;
  const Intrinsics intrinsics = camera.NominalIntrinsics();
  EXPECT_EQ(intrinsics.fx, 1200);
  EXPECT_EQ(intrinsics.fy, 1200);
  // Pixel centres are integers: the centre of a 2048-wide image lies between 1023 and 1024.
  EXPECT_EQ(intrinsics.cx, 1023.5);
  EXPECT_EQ(intrinsics.cy, 543.5);
  EXPECT_TRUE(intrinsics.distortion.IsZero());
}

TEST(RigConfig, BadFilesNameTheCameraAndField) {
  test::TempDir dir;
  const std::string camera = "[[camera]]\nname = \"cam_0\"\nwidth = 640\nheight = 480\n";
  struct Case {
    std::string text;
    const char* expected;
  };
  const Case cases[] = {
      {"rate_hz = 120\n", "[[camera]]"},
      {"sync = \"genlock\"\n" + camera + "focal_px = 500\n", "'sync'"},
      {camera, "camera 0 (cam_0): missing 'focal_px'"},
      {camera + "focal_px = \"big\"\n", "'focal_px' must be a number, not a string"},
      {camera + "focal_px = 500\nthreshold = 300\n", "camera 0 (cam_0): 'threshold'"},
      {camera + "focal_px = 500\n" + camera + "focal_px = 500\n",
       "camera 1 (cam_0): 'name' is used"},
      {camera + "focal_px = 500\ndistortion = [1, 2]\n", "'distortion'"},
      {"rate_hz = -5\n" + camera + "focal_px = 500\n", "'rate_hz'"},
      {"rate_hz = = 5\n", ":1:"},
      {camera + "focal_px = 500\n[volume]\nmin_mm = [0, 0, 0]\n", "[volume] missing 'max_mm'"},
      {camera + "focal_px = 500\n[volume]\nmin_mm = [0, 0]\nmax_mm = [1, 1, 1]\n",
       "[volume] 'min_mm' must be an array of 3 numbers"},
      {camera + "focal_px = 500\n[volume]\nmin_mm = [0, 0, 0]\nmax_mm = [1000, -5, 1000]\n",
       "[volume] 'min_mm' must be below 'max_mm'"},
      {"volume = 3\n" + camera + "focal_px = 500\n", "'volume' must be a table"},
  };
  for (const Case& c : cases) {
    const std::string path = dir.Write("rig.toml", c.text);
    const auto rig = ReadRigConfig(path);
    ASSERT_FALSE(rig.ok()) << c.text;
    EXPECT_THAT(rig.message(), HasSubstr(path)) << c.text;
    EXPECT_THAT(rig.message(), HasSubstr(c.expected)) << c.text;
  }
}

}  // namespace
}  // namespace mocap
