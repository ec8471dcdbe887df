// SPDX-License-Identifier: Apache-2.0
// Tests of the "files" backend: image folders written with OpenCV, played through the
// registry, checked for pixels, order, timestamps, end of stream and error messages.
#include "acquisition/files_backend.h"

#include <chrono>
#include <filesystem>
#include <fstream>

#include <gtest/gtest.h>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

namespace mocap::acquisition {
namespace {

namespace fs = std::filesystem;

constexpr TimeNs kSecondNs = 1'000'000'000;

// Pixel (x, y) of frame k of camera c.
uint8_t Pattern(int camera, int k, int x, int y) {
  return static_cast<uint8_t>((x + 2 * y + 10 * k + 50 * camera) & 0xFF);
}

cv::Mat PatternImage(int camera, int k, int width, int height) {
  cv::Mat image(height, width, CV_8UC1);
  for (int y = 0; y < height; ++y) {
    for (int x = 0; x < width; ++x) image.at<uint8_t>(y, x) = Pattern(camera, k, x, y);
  }
  return image;
}

// "prefix<k>extension", built by appending (GCC 12 raises a false -Wrestrict on chained
// operator+ of a literal and a temporary string).
std::string FrameName(const char* prefix, int k, const char* extension) {
  std::string name(prefix);
  name.append(std::to_string(k)).append(extension);
  return name;
}

// A fresh folder per test, removed afterwards.
class FilesBackendTest : public ::testing::Test {
 protected:
  void SetUp() override {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    root_ = fs::path(::testing::TempDir()) /
            FrameName(("mocap_files_" + std::string(info->name()) + "_").c_str(), ::getpid(), "");
    fs::remove_all(root_);
    fs::create_directories(root_);
  }
  void TearDown() override { fs::remove_all(root_); }

  fs::path Folder(const std::string& name) {
    fs::create_directories(root_ / name);
    return root_ / name;
  }
  static void Write(const fs::path& path, const cv::Mat& image) {
    ASSERT_TRUE(cv::imwrite(path.string(), image)) << path;
  }
  StatusOr<std::unique_ptr<CameraBackend>> Create(const std::string& fps = "100") {
    BackendRegistry registry;
    RegisterBuiltinBackends(registry);
    return registry.Create("files", {{"root", root_.string()}, {"fps", fps}});
  }
  static std::unique_ptr<Camera> OpenAndStart(CameraBackend& backend, const std::string& name,
                                              bool lossless = true) {
    auto camera = backend.OpenCamera(name);
    EXPECT_TRUE(camera.ok()) << camera.message();
    if (!camera.ok()) return nullptr;
    CameraSettings settings;
    settings.lossless = lossless;
    settings.queue_depth = 2;
    EXPECT_TRUE((*camera)->Configure(settings).ok());
    EXPECT_TRUE((*camera)->Start().ok());
    return std::move(*camera);
  }

  fs::path root_;
};

TEST_F(FilesBackendTest, PlaysFoldersInNameOrderThroughTheRegistry) {
  // cam_a: PNG frames written out of order with mixed-case extensions, plus stray files.
  const fs::path cam_a = Folder("cam_a");
  Write(cam_a / "frame_0002.png", PatternImage(0, 2, 16, 8));
  Write(cam_a / "frame_0000.png", PatternImage(0, 0, 16, 8));
  Write(cam_a / "frame_0001.PNG", PatternImage(0, 1, 16, 8));
  std::ofstream(cam_a / "notes.txt") << "not a frame\n";
  std::ofstream(cam_a / "frame_0003.jpg.bak") << "x";
  fs::create_directories(cam_a / "frame_0004.png");  // A folder, not a frame.
  // cam_b: PGM frames.
  const fs::path cam_b = Folder("cam_b");
  for (int k = 0; k < 4; ++k) {
    Write(cam_b / FrameName("img", k, ".pgm"), PatternImage(1, k, 16, 8));
  }
  std::ofstream(root_ / "calibration.toml") << "# a file beside the camera folders\n";

  auto backend = Create();
  ASSERT_TRUE(backend.ok()) << backend.message();
  EXPECT_EQ((*backend)->name(), "files");
  const std::vector<CameraInfo> cameras = (*backend)->ListCameras();
  ASSERT_EQ(cameras.size(), 2u);
  EXPECT_EQ(cameras[0].id, "cam_a");
  EXPECT_EQ(cameras[0].name, "cam_a");
  EXPECT_EQ(cameras[1].id, "cam_b");
  EXPECT_EQ(cameras[0].width, 16);
  EXPECT_EQ(cameras[0].height, 8);
  EXPECT_EQ(cameras[1].format, PixelFormat::kMono8);

  const int expected_frames[] = {3, 4};
  for (int c = 0; c < 2; ++c) {
    std::unique_ptr<Camera> camera = OpenAndStart(**backend, cameras[static_cast<size_t>(c)].id);
    ASSERT_NE(camera, nullptr);
    EXPECT_EQ(camera->info().width, 16);
    Frame frame;
    for (int k = 0; k < expected_frames[c]; ++k) {
      ASSERT_EQ(camera->WaitFrame(kSecondNs, &frame), WaitResult::kFrame) << camera->last_error();
      EXPECT_EQ(frame.frame_id, k);
      EXPECT_EQ(frame.device_timestamp_ns, k * 10'000'000);  // 100 fps.
      ASSERT_EQ(frame.image.width, 16);
      ASSERT_EQ(frame.image.height, 8);
      int mismatches = 0;
      for (int y = 0; y < 8; ++y) {
        for (int x = 0; x < 16; ++x) mismatches += frame.image.Row(y)[x] != Pattern(c, k, x, y);
      }
      EXPECT_EQ(mismatches, 0) << "camera " << c << " frame " << k;
      camera->ReleaseFrame(frame);
    }
    EXPECT_EQ(camera->WaitFrame(kSecondNs, &frame), WaitResult::kEndOfStream);
    EXPECT_EQ(camera->stats().delivered, expected_frames[c]);
  }
}

TEST_F(FilesBackendTest, ColourFramesBecomeGreyAndSixteenBitGivesMono16) {
  const fs::path colour = Folder("colour");
  cv::Mat bgr(6, 10, CV_8UC3);
  for (int y = 0; y < 6; ++y) {
    for (int x = 0; x < 10; ++x) {
      const uint8_t v = Pattern(0, 0, x, y);
      bgr.at<cv::Vec3b>(y, x) = cv::Vec3b(v, v, v);  // Neutral colour: grey equals v exactly.
    }
  }
  Write(colour / "0.png", bgr);
  const fs::path deep = Folder("deep");
  cv::Mat wide(6, 10, CV_16UC1);
  for (int y = 0; y < 6; ++y) {
    for (int x = 0; x < 10; ++x) wide.at<uint16_t>(y, x) = static_cast<uint16_t>(1000 * x + y);
  }
  Write(deep / "0.png", wide);

  auto backend = Create();
  ASSERT_TRUE(backend.ok()) << backend.message();
  Frame frame;
  std::unique_ptr<Camera> grey = OpenAndStart(**backend, "colour");
  ASSERT_NE(grey, nullptr);
  ASSERT_EQ(grey->WaitFrame(kSecondNs, &frame), WaitResult::kFrame) << grey->last_error();
  EXPECT_EQ(frame.image.format, PixelFormat::kMono8);
  for (int y = 0; y < 6; ++y) {
    for (int x = 0; x < 10; ++x) EXPECT_EQ(frame.image.Row(y)[x], Pattern(0, 0, x, y));
  }
  grey->ReleaseFrame(frame);

  std::unique_ptr<Camera> mono16 = OpenAndStart(**backend, "deep");
  ASSERT_NE(mono16, nullptr);
  EXPECT_EQ(mono16->info().format, PixelFormat::kMono16);
  ASSERT_EQ(mono16->WaitFrame(kSecondNs, &frame), WaitResult::kFrame) << mono16->last_error();
  EXPECT_EQ(frame.image.format, PixelFormat::kMono16);
  EXPECT_EQ(frame.image.stride_bytes, 20);
  for (int y = 0; y < 6; ++y) {
    for (int x = 0; x < 10; ++x) {
      const uint8_t* p = frame.image.Row(y) + 2 * x;
      EXPECT_EQ(p[0] | (p[1] << 8), 1000 * x + y);  // Little-endian words.
    }
  }
  mono16->ReleaseFrame(frame);
}

TEST_F(FilesBackendTest, LivePlaybackIsPacedAtTheRecordingRate) {
  const fs::path cam = Folder("cam");
  for (int k = 0; k < 6; ++k) Write(cam / FrameName("f", k, ".pgm"), PatternImage(0, k, 8, 4));
  auto backend = Create("100");
  ASSERT_TRUE(backend.ok()) << backend.message();
  const auto start = std::chrono::steady_clock::now();
  std::unique_ptr<Camera> camera = OpenAndStart(**backend, "cam", /*lossless=*/false);
  ASSERT_NE(camera, nullptr);
  Frame frame;
  int delivered = 0;
  while (camera->WaitFrame(kSecondNs, &frame) == WaitResult::kFrame) {
    ++delivered;
    camera->ReleaseFrame(frame);
  }
  // Frame 5 is due 50 ms after frame 0.
  EXPECT_GE(std::chrono::steady_clock::now() - start, std::chrono::milliseconds(49));
  EXPECT_EQ(delivered + camera->stats().dropped_by_queue, 6);
}

TEST_F(FilesBackendTest, UnreadableFrameIsAnErrorNamingTheFile) {
  const fs::path cam = Folder("cam_2");
  Write(cam / "0000.png", PatternImage(0, 0, 16, 8));
  Write(cam / "0001.png", PatternImage(0, 1, 16, 8));
  std::ofstream(cam / "0002.png") << "this is not a PNG";
  auto backend = Create();
  ASSERT_TRUE(backend.ok()) << backend.message();
  std::unique_ptr<Camera> camera = OpenAndStart(**backend, "cam_2");
  ASSERT_NE(camera, nullptr);
  Frame frame;
  for (int k = 0; k < 2; ++k) {
    ASSERT_EQ(camera->WaitFrame(kSecondNs, &frame), WaitResult::kFrame);
    camera->ReleaseFrame(frame);
  }
  EXPECT_EQ(camera->WaitFrame(kSecondNs, &frame), WaitResult::kError);
  EXPECT_EQ(camera->last_error(), "files: " + (cam / "0002.png").string() + ": cannot read image");
}

TEST_F(FilesBackendTest, SizeChangeIsAnErrorNamingTheFile) {
  const fs::path cam = Folder("cam");
  Write(cam / "0000.pgm", PatternImage(0, 0, 16, 8));
  Write(cam / "0001.pgm", PatternImage(0, 1, 12, 6));
  auto backend = Create();
  ASSERT_TRUE(backend.ok()) << backend.message();
  std::unique_ptr<Camera> camera = OpenAndStart(**backend, "cam");
  ASSERT_NE(camera, nullptr);
  Frame frame;
  ASSERT_EQ(camera->WaitFrame(kSecondNs, &frame), WaitResult::kFrame);
  camera->ReleaseFrame(frame);
  EXPECT_EQ(camera->WaitFrame(kSecondNs, &frame), WaitResult::kError);
  EXPECT_EQ(camera->last_error(), "files: " + (cam / "0001.pgm").string() +
                                      ": size 12x6 differs from the first frame's 16x8");
}

TEST_F(FilesBackendTest, BadRootsAndOptionsGiveOneLineErrors) {
  BackendRegistry registry;
  RegisterBuiltinBackends(registry);
  auto missing = registry.Create("files", {});
  ASSERT_FALSE(missing.ok());
  EXPECT_NE(missing.message().find("option 'root' is required"), std::string::npos);

  const std::string nowhere = (root_ / "nowhere").string();
  auto absent = registry.Create("files", {{"root", nowhere}});
  ASSERT_FALSE(absent.ok());
  EXPECT_EQ(absent.message(), "files: root '" + nowhere + "' is not a folder");

  std::ofstream(root_ / "loose.png") << "x";  // Files but no camera folders.
  auto empty = registry.Create("files", {{"root", root_.string()}});
  ASSERT_FALSE(empty.ok());
  EXPECT_EQ(empty.message(), "files: root '" + root_.string() + "' has no camera folders");

  Folder("cam_1");
  auto bad_fps = registry.Create("files", {{"root", root_.string()}, {"fps", "12x"}});
  ASSERT_FALSE(bad_fps.ok());
  EXPECT_EQ(bad_fps.message(), "files: option 'fps': '12x' is not a number");
  auto negative_fps = registry.Create("files", {{"root", root_.string()}, {"fps", "-5"}});
  ASSERT_FALSE(negative_fps.ok());
  EXPECT_NE(negative_fps.message().find("'fps' must be positive"), std::string::npos);

  auto backend = registry.Create("files", {{"root", root_.string()}});
  ASSERT_TRUE(backend.ok()) << backend.message();
  auto unknown = (*backend)->OpenCamera("cam_9");
  ASSERT_FALSE(unknown.ok());
  EXPECT_NE(unknown.message().find("no camera folder 'cam_9'"), std::string::npos);
  EXPECT_NE(unknown.message().find("known: cam_1"), std::string::npos);
  std::ofstream(root_ / "cam_1" / "readme.txt") << "no frames here";
  auto no_frames = (*backend)->OpenCamera("cam_1");
  ASSERT_FALSE(no_frames.ok());
  EXPECT_EQ(no_frames.message(), "files: " + (root_ / "cam_1").string() + ": no PNG or PGM frames");
}

}  // namespace
}  // namespace mocap::acquisition
