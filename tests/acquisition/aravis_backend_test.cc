// SPDX-License-Identifier: Apache-2.0
// The `aravis` backend against firmware_sim's GigE Vision cameras, over the real GVCP / GVSP
// protocol on loopback, inside a network namespace of the test's own (nothing leaves the
// machine). The simulated firmware renders the world's frames, so every delivered image is
// checked against the world's own rendering of that frame.
#include "acquisition/aravis_backend.h"

#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstring>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "acquisition/camera_backend.h"
#include "acquisition/capture_session.h"
#include "acquisition/loopback_namespace.h"
#include "acquisition/pixel_formats.h"
#include "firmware_sim/gige_camera.h"
#include "firmware_sim/sim_world.h"

namespace mocap::acquisition {
namespace {

using ::testing::HasSubstr;

// Before main, while the process has one thread: a network namespace of this test's own with
// lo and 127.0.0.1 .. 127.0.0.8. Each test asserts that it worked (a test that cannot make it
// fails with the reason).
const Status& Namespace() {
  static const Status status = EnterLoopbackNamespace(8);
  return status;
}
[[maybe_unused]] const bool kNamespaceEntered = Namespace().ok();

#define ASSERT_IN_LOOPBACK_NAMESPACE() ASSERT_TRUE(Namespace().ok()) << Namespace().message()

std::shared_ptr<const sim::SimWorld> SmallWorld(int cameras, double fps = 60) {
  sim::SimWorldOptions options;
  options.num_cameras = std::max(cameras, 2);  // A rig has two cameras at least.
  options.fps = fps;
  options.seconds = 2;
  options.rig.width = 640;
  options.rig.height = 512;
  options.drop_probability = 0;  // Frame k must be frame k: drops are tested on the wire.
  auto world = sim::SimWorld::Create(options);
  EXPECT_TRUE(world.ok()) << world.message();
  return world.ok() ? std::shared_ptr<const sim::SimWorld>(std::move(world).value()) : nullptr;
}

struct Rig {
  std::shared_ptr<const sim::SimWorld> world;
  std::unique_ptr<sim::GigeCameraServer> server;
  std::unique_ptr<CameraBackend> backend;
};

Rig ServeRig(int cameras, double fps = 60) {
  Rig rig;
  rig.world = SmallWorld(cameras, fps);
  if (rig.world == nullptr) return rig;
  sim::GigeCameraOptions options;
  options.num_cameras = cameras;
  auto server = sim::GigeCameraServer::Start(rig.world, options);
  EXPECT_TRUE(server.ok()) << server.message();
  if (server.ok()) rig.server = std::move(server).value();
  BackendRegistry registry;
  RegisterBuiltinBackends(registry);
  auto backend = registry.Create(kAravisBackendName, {});
  EXPECT_TRUE(backend.ok()) << backend.message();
  if (backend.ok()) rig.backend = std::move(backend).value();
  return rig;
}

CameraSettings SettingsAt(double fps, const sim::SimWorld& world) {
  CameraSettings settings;
  settings.fps = fps;
  settings.exposure_us = world.options().exposure_us;  // Unit brightness: the world's image.
  settings.gain_db = 0;
  return settings;
}

// The world's own rendering of camera c's frame k, Mono8.
std::vector<uint8_t> WorldImage(const sim::SimWorld& world, int c, int64_t k) {
  const int w = world.cameras()[static_cast<size_t>(c)].intrinsics().width;
  const int h = world.cameras()[static_cast<size_t>(c)].intrinsics().height;
  std::vector<uint8_t> image(static_cast<size_t>(w) * static_cast<size_t>(h));
  world.Render(c, k, image.data(), w, nullptr);
  return image;
}

// Mono8 pixels of a delivered frame as a contiguous image.
std::vector<uint8_t> Pixels8(const Frame& frame) {
  std::vector<uint8_t> out(static_cast<size_t>(frame.image.width) *
                           static_cast<size_t>(frame.image.height));
  for (int y = 0; y < frame.image.height; ++y) {
    std::memcpy(out.data() + static_cast<size_t>(y) * static_cast<size_t>(frame.image.width),
                frame.image.Row(y), static_cast<size_t>(frame.image.width));
  }
  return out;
}

// Which world frame a delivered Mono8 frame of camera c shows: the first k whose rendering it
// equals exactly, -1 when none does. The camera counts frames from its acquisition start, so
// the first one delivered after a loss is found this way and the rest follow by frame id.
int64_t FindWorldFrame(const sim::SimWorld& world, int c, const std::vector<uint8_t>& pixels) {
  for (int64_t k = 0; k < world.num_frames(); ++k) {
    if (WorldImage(world, c, k) == pixels) return k;
  }
  return -1;
}

// Waits for up to `n` frames (at most `timeout_s` in all), calling `check` on each before
// releasing it; returns how many arrived.
template <typename Check>
int TakeFrames(Camera& camera, int n, double timeout_s, Check check) {
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
  int got = 0;
  Frame frame;
  while (got < n && std::chrono::steady_clock::now() < deadline) {
    const WaitResult r = camera.WaitFrame(100'000'000, &frame);
    if (r != WaitResult::kFrame) continue;
    check(frame);
    camera.ReleaseFrame(frame);
    ++got;
  }
  return got;
}

TEST(LoopbackNamespace, OnlyLoopbackIsUpWithTheCamerasAddresses) {
  ASSERT_IN_LOOPBACK_NAMESPACE();
  EXPECT_TRUE(CheckLoopbackOnly().ok());
  const std::vector<std::string> up = UpInterfaceAddresses();
  for (int n = 0; n < 8; ++n) {
    const std::string address = LoopbackAddress(n);
    EXPECT_TRUE(std::any_of(up.begin(), up.end(), [&](const std::string& s) {
      return s.size() >= address.size() &&
             s.compare(s.size() - address.size(), address.size(), address) == 0 &&
             s.rfind("lo", 0) == 0;
    })) << address;
  }
  // Every address can be bound (the simulated cameras each take one).
  const int fd = socket(AF_INET, SOCK_DGRAM, 0);
  ASSERT_GE(fd, 0);
  sockaddr_in in{};
  in.sin_family = AF_INET;
  inet_pton(AF_INET, "127.0.0.8", &in.sin_addr);
  EXPECT_EQ(bind(fd, reinterpret_cast<const sockaddr*>(&in), sizeof(in)), 0);
  close(fd);
}

TEST(AravisDeviceSettings, UnknownKeysAndBadValuesAreNamed) {
  auto defaults = ParseAravisDeviceSettings({});
  ASSERT_TRUE(defaults.ok()) << defaults.message();
  EXPECT_EQ(defaults->pixel_format, "Mono8");
  EXPECT_EQ(defaults->packet_size, 0);
  auto parsed = ParseAravisDeviceSettings(
      {{"pixel_format", "Mono12p"}, {"packet_size", "8000"}, {"socket_buffer_bytes", "auto"}});
  ASSERT_TRUE(parsed.ok()) << parsed.message();
  EXPECT_EQ(parsed->pixel_format, "Mono12p");
  EXPECT_EQ(parsed->packet_size, 8000);
  EXPECT_THAT(ParseAravisDeviceSettings({{"pixel_fromat", "Mono8"}}).message(),
              HasSubstr("settings.pixel_fromat"));
  EXPECT_THAT(ParseAravisDeviceSettings({{"pixel_format", "BayerRG8"}}).message(),
              HasSubstr("settings.pixel_format 'BayerRG8'"));
  EXPECT_THAT(ParseAravisDeviceSettings({{"packet_size", "100"}}).message(),
              HasSubstr("settings.packet_size"));
  EXPECT_THAT(ParseAravisDeviceSettings({{"trigger_activation", "Rising"}}).message(),
              HasSubstr("trigger_activation"));
  EXPECT_THAT(ParseAravisDeviceSettings({{"packet_resend", "yes"}}).message(),
              HasSubstr("packet_resend"));
}

// Opening by address, serial number and user id; every setting applied, read back and
// recorded, with a warning where the camera took something else (its frame rate is a whole
// number of microseconds of period).
TEST(AravisBackend, OpensByAddressSerialAndUserIdAndReadsBackEverySetting) {
  ASSERT_IN_LOOPBACK_NAMESPACE();
  Rig rig = ServeRig(2);
  ASSERT_NE(rig.server, nullptr);
  ASSERT_NE(rig.backend, nullptr);
  for (const std::string& id :
       {rig.server->Address(1), rig.server->Serial(1), rig.server->UserId(1)}) {
    auto camera = rig.backend->OpenConfiguredCamera(id, {{"sync", "free-run"}});
    ASSERT_TRUE(camera.ok()) << id << ": " << camera.message();
    EXPECT_EQ((*camera)->info().details.at("serial"), rig.server->Serial(1)) << id;
    EXPECT_EQ((*camera)->info().name, rig.server->UserId(1)) << id;
  }
  auto camera =
      rig.backend->OpenConfiguredCamera(rig.server->Address(0), {{"sync", "free-run"},
                                                                 {"pixel_format", "Mono12p"},
                                                                 {"offset_x", "64"},
                                                                 {"offset_y", "32"},
                                                                 {"width", "320"},
                                                                 {"height", "240"},
                                                                 {"packet_size", "8000"},
                                                                 {"strobe_line", "Line1"}});
  ASSERT_TRUE(camera.ok()) << camera.message();
  CameraSettings settings = SettingsAt(120, *rig.world);
  settings.exposure_us = 350;
  settings.gain_db = 3;
  ASSERT_TRUE((*camera)->Configure(settings).ok());
  const auto applied = (*camera)->applied_settings();
  EXPECT_EQ(applied.at("PixelFormat"), "Mono12p");
  EXPECT_EQ(applied.at("OffsetX"), "64");
  EXPECT_EQ(applied.at("OffsetY"), "32");
  EXPECT_EQ(applied.at("Width"), "320");
  EXPECT_EQ(applied.at("Height"), "240");
  EXPECT_EQ(applied.at("ExposureTime"), "350");
  EXPECT_EQ(applied.at("Gain"), "3");
  EXPECT_EQ(applied.at("GevSCPSPacketSize"), "8000");
  EXPECT_EQ(applied.at("LineSource[Line1]"), "ExposureActive");
  // 120 Hz is a period of 8333 us: 120.005 Hz.
  EXPECT_NEAR(std::stod(applied.at("AcquisitionFrameRate")), 1e6 / 8333, 1e-3);
  EXPECT_THAT((*camera)->configuration_warnings(),
              testing::Contains(HasSubstr("AcquisitionFrameRate 120 Hz asked")));
  EXPECT_EQ((*camera)->info().width, 320);
  EXPECT_EQ((*camera)->info().format, PixelFormat::kMono16);
  EXPECT_EQ((*camera)->info().significant_bits, 12);
  // A setting the camera lacks: one line naming the camera, the feature and the value.
  auto no_line = rig.backend->OpenConfiguredCamera(
      rig.server->Address(1), {{"sync", "free-run"}, {"strobe_line", "Line7"}});
  ASSERT_TRUE(no_line.ok()) << no_line.message();
  const Status s = (*no_line)->Configure(SettingsAt(60, *rig.world));
  ASSERT_FALSE(s.ok());
  EXPECT_THAT(s.message(), HasSubstr("LineSelector = Line7"));
  EXPECT_THAT(s.message(), HasSubstr(rig.server->UserId(1)));
}

// Discovery (`mocap devices`): every served camera is found, opened by its address and
// described: serial, protocol, interface and MTU, pixel formats, trigger / PTP / strobe offered.
TEST(AravisBackend, DiscoveryListsEveryCameraWithWhatItOffers) {
  ASSERT_IN_LOOPBACK_NAMESPACE();
  Rig rig = ServeRig(3);
  ASSERT_NE(rig.server, nullptr);
  const std::vector<CameraInfo> found = rig.backend->ListCameras();
  ASSERT_EQ(found.size(), 3u);
  for (int c = 0; c < 3; ++c) {
    const auto it = std::find_if(found.begin(), found.end(), [&](const CameraInfo& info) {
      return info.id == rig.server->Address(c);
    });
    ASSERT_NE(it, found.end()) << rig.server->Address(c);
    EXPECT_EQ(it->details.at("serial"), rig.server->Serial(c));
    EXPECT_EQ(it->details.at("protocol"), "GigE Vision");
    EXPECT_EQ(it->details.at("interface").rfind("lo", 0), 0u) << it->details.at("interface");
    EXPECT_EQ(it->details.at("mtu"), "65536");
    EXPECT_EQ(it->details.at("pixel_formats"), "Mono8,Mono10,Mono12,Mono16,Mono10p,Mono12p");
    EXPECT_EQ(it->details.at("trigger"), "yes");
    EXPECT_EQ(it->details.at("ptp"), "yes");
    EXPECT_EQ(it->details.at("strobe"), "yes");
    EXPECT_EQ(it->details.at("may_open"), "yes");
    EXPECT_EQ(it->width, 640);
    EXPECT_EQ(it->height, 512);
  }
}

// Every pixel format: the frame of world frame k arrives as the world rendered it, Mono8 as is
// and the wider formats as the same levels shifted to their bits, whatever the packing.
TEST(AravisBackend, EveryPixelFormatArrivesBitExactly) {
  ASSERT_IN_LOOPBACK_NAMESPACE();
  Rig rig = ServeRig(1, 30);
  ASSERT_NE(rig.server, nullptr);
  for (const WirePixelFormat format : AllWirePixelFormats()) {
    if (format == WirePixelFormat::kMono10Packed || format == WirePixelFormat::kMono12Packed) {
      continue;  // The simulated camera offers the PFNC formats.
    }
    const std::string name(WirePixelFormatName(format));
    auto camera = rig.backend->OpenConfiguredCamera(
        rig.server->Address(0),
        {{"sync", "free-run"}, {"pixel_format", name}, {"packet_size", "8000"}});
    ASSERT_TRUE(camera.ok()) << camera.message();
    ASSERT_TRUE((*camera)->Configure(SettingsAt(30, *rig.world)).ok());
    ASSERT_TRUE((*camera)->Start().ok()) << name;
    const int shift = SignificantBits(format) - 8;
    int64_t first_id = -1;
    int mismatched = 0;
    const int got = TakeFrames(**camera, 3, 5.0, [&](const Frame& frame) {
      // Free run: the cameras share no clock, so the frame carries the host's receive time.
      EXPECT_EQ(frame.device_timestamp_ns, frame.host_receive_ns);
      // Each acquisition starts at world frame 0.
      if (first_id < 0) first_id = frame.frame_id;
      const int64_t k = (frame.frame_id - first_id) % rig.world->num_frames();
      const std::vector<uint8_t> truth = WorldImage(*rig.world, 0, k);
      for (int y = 0; y < frame.image.height; ++y) {
        const uint8_t* row = frame.image.Row(y);
        for (int x = 0; x < frame.image.width; ++x) {
          const unsigned expected =
              static_cast<unsigned>(truth[static_cast<size_t>(y * frame.image.width + x)]) << shift;
          const unsigned value = format == WirePixelFormat::kMono8
                                     ? row[x]
                                     : static_cast<unsigned>(row[2 * x] | (row[2 * x + 1] << 8));
          mismatched += value != expected ? 1 : 0;
        }
      }
    });
    EXPECT_EQ(got, 3) << name;
    EXPECT_EQ(mismatched, 0) << name;
    (*camera)->Stop();
  }
}

// Trigger mode: no frame without a pulse, one frame per pulse.
TEST(AravisBackend, TriggerModeGivesOneFramePerPulseAndNoneWithout) {
  ASSERT_IN_LOOPBACK_NAMESPACE();
  Rig rig = ServeRig(2);
  ASSERT_NE(rig.server, nullptr);
  std::vector<std::unique_ptr<Camera>> cameras;
  for (int c = 0; c < 2; ++c) {
    auto camera = rig.backend->OpenConfiguredCamera(
        rig.server->Address(c), {{"sync", "trigger"}, {"trigger_source", "Line0"}});
    ASSERT_TRUE(camera.ok()) << camera.message();
    ASSERT_TRUE((*camera)->Configure(SettingsAt(60, *rig.world)).ok());
    EXPECT_EQ((*camera)->applied_settings().at("TriggerMode"), "On");
    EXPECT_EQ((*camera)->applied_settings().at("TriggerSource"), "Line0");
    ASSERT_TRUE((*camera)->Start().ok());
    cameras.push_back(std::move(camera).value());
  }
  for (auto& camera : cameras) {
    EXPECT_EQ(TakeFrames(*camera, 1, 0.3, [](const Frame&) {}), 0);
  }
  for (int pulse = 0; pulse < 5; ++pulse) {
    rig.server->FireLineTrigger();
    std::this_thread::sleep_for(std::chrono::milliseconds(40));
  }
  for (auto& camera : cameras) {
    std::vector<FrameId> ids;
    std::vector<TimeNs> stamps;
    EXPECT_EQ(TakeFrames(*camera, 6, 1.0,
                         [&](const Frame& f) {
                           ids.push_back(f.frame_id);
                           stamps.push_back(f.device_timestamp_ns);
                           // Triggered: the device's own stamp, not the host's receive time.
                           EXPECT_NE(f.device_timestamp_ns, f.host_receive_ns);
                         }),
              5);
    // One stamp per pulse, the pulses 40 ms apart on the device clock (30 ppm of drift).
    for (size_t i = 1; i < stamps.size(); ++i) {
      EXPECT_GT(stamps[i] - stamps[i - 1], 30'000'000);
    }
    for (size_t i = 1; i < ids.size(); ++i) EXPECT_EQ(ids[i], ids[i - 1] + 1);
  }
}

// PTP: Start waits until the camera is Slave; a camera that never hears a master is named, with
// its state and the likely reason.
TEST(AravisBackend, PtpStartWaitsForLockAndNamesACameraThatCannotLock) {
  ASSERT_IN_LOOPBACK_NAMESPACE();
  Rig rig = ServeRig(2);
  ASSERT_NE(rig.server, nullptr);
  rig.server->SetPtpNoMaster(1, true);
  auto good = rig.backend->OpenConfiguredCamera(rig.server->Address(0), {{"sync", "ptp"}});
  ASSERT_TRUE(good.ok()) << good.message();
  ASSERT_TRUE((*good)->Configure(SettingsAt(60, *rig.world)).ok());
  const auto t0 = std::chrono::steady_clock::now();
  const Status started = (*good)->Start();
  const double waited_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  ASSERT_TRUE(started.ok()) << started.message();
  EXPECT_EQ((*good)->applied_settings().at("PtpStatus"), "Slave");
  EXPECT_GT(waited_s, 0.5);   // It did wait for the lock (1.5 s from PtpEnable by default).
  EXPECT_LT(waited_s, 10.0);  // It returned once locked (the timeout is 10 s).

  EXPECT_EQ(TakeFrames(**good, 2, 2.0, [](const Frame&) {}), 2);
  auto lonely = rig.backend->OpenConfiguredCamera(rig.server->Address(1),
                                                  {{"sync", "ptp"}, {"ptp_timeout_s", "2"}});
  ASSERT_TRUE(lonely.ok()) << lonely.message();
  ASSERT_TRUE((*lonely)->Configure(SettingsAt(60, *rig.world)).ok());
  const Status failed = (*lonely)->Start();
  ASSERT_FALSE(failed.ok());
  EXPECT_THAT(failed.message(), HasSubstr(rig.server->UserId(1)));
  EXPECT_THAT(failed.message(), HasSubstr("PTP status is Listening after 2 s"));
  EXPECT_THAT(failed.message(), HasSubstr("no master clock"));
}

// 1 % of the packets lost on the wire: frames with a hole are counted as incomplete and never
// delivered; every delivered frame is the world's image exactly.
TEST(AravisBackend, LostPacketsGiveIncompleteFramesNeverCorruptOnes) {
  ASSERT_IN_LOOPBACK_NAMESPACE();
  Rig rig = ServeRig(1, 30);
  ASSERT_NE(rig.server, nullptr);
  rig.server->SetPacketLoss(0, 0.01);
  auto camera = rig.backend->OpenConfiguredCamera(rig.server->Address(0),
                                                  {{"sync", "free-run"}, {"packet_size", "1500"}});
  ASSERT_TRUE(camera.ok()) << camera.message();
  ASSERT_TRUE((*camera)->Configure(SettingsAt(30, *rig.world)).ok());
  ASSERT_TRUE((*camera)->Start().ok());
  int64_t first_id = -1;
  int64_t first_k = -1;
  int corrupt = 0;
  const int got = TakeFrames(**camera, 10, 6.0, [&](const Frame& frame) {
    const std::vector<uint8_t> pixels = Pixels8(frame);
    if (first_id < 0) {
      first_id = frame.frame_id;
      first_k = FindWorldFrame(*rig.world, 0, pixels);
      if (first_k < 0) ++corrupt;
      return;
    }
    // Frame ids count the frames lost on the wire too, so k follows the camera's own count.
    const int64_t k = (first_k + frame.frame_id - first_id) % rig.world->num_frames();
    if (pixels != WorldImage(*rig.world, 0, k)) ++corrupt;
  });
  const CameraStats stats = (*camera)->stats();
  std::printf(
      "1 %% packet loss, 640x512 Mono8 in 1500-byte packets: %lld delivered, %lld incomplete, "
      "%lld packets missing, %lld resent\n",
      static_cast<long long>(stats.delivered), static_cast<long long>(stats.incomplete),
      static_cast<long long>(stats.missing_packets), static_cast<long long>(stats.resent_packets));
  EXPECT_GT(got, 0);
  EXPECT_EQ(corrupt, 0);
  EXPECT_GT(stats.incomplete, 0);  // 230 packets a frame: 90 % of frames lose one.
  EXPECT_GT(stats.missing_packets, 0);
}

// A camera that stops answering mid-take is reported, the other keeps capturing, and once it
// answers again it rejoins, with the time away counted.
TEST(AravisBackend, ACameraThatStopsAnsweringIsReportedAndRejoins) {
  ASSERT_IN_LOOPBACK_NAMESPACE();
  Rig rig = ServeRig(2, 30);
  ASSERT_NE(rig.server, nullptr);
  std::vector<std::unique_ptr<Camera>> cameras;
  for (int c = 0; c < 2; ++c) {
    auto camera = rig.backend->OpenConfiguredCamera(
        rig.server->Address(c),
        {{"sync", "free-run"}, {"packet_size", "8000"}, {"reconnect_interval_s", "0.5"}});
    ASSERT_TRUE(camera.ok()) << camera.message();
    ASSERT_TRUE((*camera)->Configure(SettingsAt(30, *rig.world)).ok());
    ASSERT_TRUE((*camera)->Start().ok());
    cameras.push_back(std::move(camera).value());
  }
  EXPECT_EQ(TakeFrames(*cameras[1], 3, 2.0, [](const Frame&) {}), 3);
  rig.server->Unplug(1);
  // Camera 0 goes on while camera 1 is away; camera 1 notices (control lost).
  const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(8);
  int other_frames = 0;
  while (std::chrono::steady_clock::now() < until && cameras[1]->stats().disconnects == 0) {
    other_frames += TakeFrames(*cameras[0], 1, 0.1, [](const Frame&) {});
    Frame frame;
    if (cameras[1]->WaitFrame(10'000'000, &frame) == WaitResult::kFrame)
      cameras[1]->ReleaseFrame(frame);
  }
  EXPECT_EQ(cameras[1]->stats().disconnects, 1);
  EXPECT_GT(other_frames, 30);
  ASSERT_TRUE(rig.server->Replug(1).ok());
  FrameId before = 0;
  const int rejoined =
      TakeFrames(*cameras[1], 3, 5.0, [&](const Frame& f) { before = f.frame_id; });
  EXPECT_EQ(rejoined, 3);
  const CameraStats stats = cameras[1]->stats();
  EXPECT_EQ(stats.reconnects, 1);
  EXPECT_GT(stats.lost_while_disconnected, 30);  // Seconds away at 30 Hz.
  std::printf(
      "camera away %lld frames (%.1f s at 30 Hz), rejoined; the other delivered %d meanwhile\n",
      static_cast<long long>(stats.lost_while_disconnected),
      static_cast<double>(stats.lost_while_disconnected) / 30.0, other_frames);
}

}  // namespace
}  // namespace mocap::acquisition
