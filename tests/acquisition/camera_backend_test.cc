// SPDX-License-Identifier: Apache-2.0
// Tests of the backend registry, the backend option helpers and CameraSettings::Check.
#include "acquisition/camera_backend.h"

#include <gtest/gtest.h>

namespace mocap::acquisition {
namespace {

class NullBackend : public CameraBackend {
 public:
  std::string name() const override { return "null"; }
  std::vector<CameraInfo> ListCameras() override { return {}; }
  StatusOr<std::unique_ptr<Camera>> OpenCamera(const std::string& id) override {
    return Status::Error("null: no camera '" + id + "'");
  }
};

TEST(BackendRegistry, UnknownNameListsKnownBackends) {
  BackendRegistry registry;
  registry.Register("sim", [](const BackendOptions&) -> StatusOr<std::unique_ptr<CameraBackend>> {
    return std::unique_ptr<CameraBackend>(std::make_unique<NullBackend>());
  });
  RegisterBuiltinBackends(registry);
  const auto backend = registry.Create("x", {});
  ASSERT_FALSE(backend.ok());
  EXPECT_EQ(backend.message(), "unknown camera backend 'x' (known: aravis, files, sim)");
  EXPECT_EQ(registry.Names(), (std::vector<std::string>{"aravis", "files", "sim"}));
  EXPECT_TRUE(registry.Has("files"));
  EXPECT_FALSE(registry.Has("x"));
  const auto sim = registry.Create("sim", {});
  ASSERT_TRUE(sim.ok()) << sim.message();
  EXPECT_EQ((*sim)->name(), "null");
}

TEST(BackendRegistry, GlobalIsOneInstance) {
  EXPECT_EQ(&BackendRegistry::Global(), &BackendRegistry::Global());
}

TEST(BackendRegistry, FactoryErrorsPassThrough) {
  BackendRegistry registry;
  RegisterBuiltinBackends(registry);
  const auto files = registry.Create("files", {});
  ASSERT_FALSE(files.ok());
  EXPECT_NE(files.message().find("'root' is required"), std::string::npos) << files.message();
}

TEST(BackendOptions, ParsesNumbersAndFallsBack) {
  const BackendOptions options = {
      {"fps", "119.88"}, {"count", " 42 "}, {"neg", "-7"}, {"name", "cam_1"}};
  EXPECT_DOUBLE_EQ(*OptionDouble(options, "fps", 1.0), 119.88);
  EXPECT_DOUBLE_EQ(*OptionDouble(options, "missing", 2.5), 2.5);
  EXPECT_DOUBLE_EQ(*OptionDouble(options, "count", 0.0), 42.0);
  EXPECT_EQ(*OptionInt(options, "count", 0), 42);
  EXPECT_EQ(*OptionInt(options, "neg", 0), -7);
  EXPECT_EQ(*OptionInt(options, "missing", 9), 9);
  EXPECT_EQ(OptionString(options, "name", ""), "cam_1");
  EXPECT_EQ(OptionString(options, "missing", "dflt"), "dflt");
}

TEST(BackendOptions, MalformedValuesNameTheKey) {
  const BackendOptions options = {{"fps", "12x"},
                                  {"empty", ""},
                                  {"ratio", "1.5"},
                                  {"huge", "99999999999999999999999"},
                                  {"inf", "inf"}};
  const auto fps = OptionDouble(options, "fps", 0.0);
  ASSERT_FALSE(fps.ok());
  EXPECT_EQ(fps.message(), "option 'fps': '12x' is not a number");
  EXPECT_FALSE(OptionDouble(options, "empty", 0.0).ok());
  EXPECT_FALSE(OptionDouble(options, "inf", 0.0).ok());
  const auto ratio = OptionInt(options, "ratio", 0);
  ASSERT_FALSE(ratio.ok());
  EXPECT_EQ(ratio.message(), "option 'ratio': '1.5' is not an integer");
  const auto huge = OptionInt(options, "huge", 0);
  ASSERT_FALSE(huge.ok());
  EXPECT_EQ(huge.message(), "option 'huge': '99999999999999999999999' is out of range");
}

TEST(CameraSettings, CheckNamesTheField) {
  CameraSettings settings;
  EXPECT_TRUE(settings.Check().ok());
  settings.fps = 0;
  EXPECT_NE(settings.Check().message().find("'fps'"), std::string::npos);
  settings = CameraSettings{};
  settings.exposure_us = -1;
  EXPECT_NE(settings.Check().message().find("'exposure_us'"), std::string::npos);
  settings = CameraSettings{};
  settings.queue_depth = 0;
  EXPECT_NE(settings.Check().message().find("'queue_depth'"), std::string::npos);
}

}  // namespace
}  // namespace mocap::acquisition
