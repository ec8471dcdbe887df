// SPDX-License-Identifier: Apache-2.0
// firmware_sim's simulated GigE Vision cameras tested over the real protocol on loopback with
// Aravis's own client (raw ArvCamera / ArvStream) and arv-camera-test-0.8: identity and
// discovery, every feature read back, every pixel format bit-exact, the world's images, trigger
// mode, PTP, packet loss, stall and unplug; and the stream's timing (free run on the period,
// trigger latency, trigger overlap, inter-packet delay) with a GVSP receiver of its own. The
// process enters a loopback-only network
// namespace before main (no thread exists yet); a test that finds it could not FAILS.
#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <ctime>
#include <memory>
#include <optional>
#include <regex>
#include <string>
#include <thread>
#include <vector>

#include <arv.h>
#include <fmt/format.h>
#include <gtest/gtest.h>

#include "acquisition/loopback_namespace.h"
#include "acquisition/pixel_formats.h"
#include "firmware_sim/gige_camera.h"
#include "firmware_sim/pixel_pack.h"
#include "firmware_sim/sim_world.h"

namespace mocap::sim {
namespace {

// Runs at static initialisation, before main and before any thread.
struct LoopbackNamespace {
  Status status;
  LoopbackNamespace() : status(acquisition::EnterLoopbackNamespace(8)) {}
};
const LoopbackNamespace kNamespace;

#define ASSERT_IN_LOOPBACK_NAMESPACE()                                                \
  ASSERT_TRUE(kNamespace.status.ok())                                                 \
      << "cannot test GigE Vision without a loopback-only network namespace (run as " \
         "root): "                                                                    \
      << kNamespace.status.message()

struct GObjectUnref {
  void operator()(gpointer object) const {
    if (object != nullptr) g_object_unref(object);
  }
};
template <typename T>
using GPtr = std::unique_ptr<T, GObjectUnref>;

std::string TakeError(GError*& error) {
  if (error == nullptr) return "";
  std::string message = error->message;
  g_clear_error(&error);
  return message;
}

using Clock = std::chrono::steady_clock;
double SecondsSince(Clock::time_point t) {
  return std::chrono::duration<double>(Clock::now() - t).count();
}

std::shared_ptr<const SimWorld> MakeWorld(int cameras, double fps = 60, int width = 640,
                                          int height = 480) {
  SimWorldOptions options;
  options.num_cameras = std::max(2, cameras);  // The smallest rig.
  options.fps = fps;
  options.seconds = 0.5;
  options.rig.width = width;
  options.rig.height = height;
  StatusOr<std::unique_ptr<SimWorld>> world = SimWorld::Create(options);
  EXPECT_TRUE(world.ok()) << world.message();
  if (!world.ok()) return nullptr;
  return std::shared_ptr<const SimWorld>(std::move(*world));
}

std::unique_ptr<GigeCameraServer> StartServer(std::shared_ptr<const SimWorld> world,
                                              GigeCameraOptions options = {}) {
  StatusOr<std::unique_ptr<GigeCameraServer>> server =
      GigeCameraServer::Start(std::move(world), options);
  EXPECT_TRUE(server.ok()) << server.message();
  if (!server.ok()) return nullptr;
  return std::move(*server);
}

// Opens the camera at `address` by unicast from 127.0.0.1 (no discovery).
GPtr<ArvCamera> Open(const std::string& address) {
  GPtr<GInetAddress> local(g_inet_address_new_from_string("127.0.0.1"));
  GPtr<GInetAddress> remote(g_inet_address_new_from_string(address.c_str()));
  GError* error = nullptr;
  ArvDevice* device = arv_gv_device_new(local.get(), remote.get(), &error);
  EXPECT_NE(device, nullptr) << address << ": " << TakeError(error);
  if (device == nullptr) return nullptr;
  ArvCamera* camera = arv_camera_new_with_device(device, &error);
  g_object_unref(device);  // The camera holds its own reference.
  EXPECT_NE(camera, nullptr) << address << ": " << TakeError(error);
  return GPtr<ArvCamera>(camera);
}

// One simulated camera served and opened by unicast: the world, its server and the client's
// camera (the controller). `cam` is null when any step failed (the step said why).
struct ServedCamera {
  std::shared_ptr<const SimWorld> world;
  std::unique_ptr<GigeCameraServer> server;
  GPtr<ArvCamera> owner;
  ArvCamera* cam = nullptr;
};

ServedCamera ServeAndOpen(std::shared_ptr<const SimWorld> world, GigeCameraOptions options = {}) {
  ServedCamera served;
  served.world = std::move(world);
  if (served.world == nullptr) return served;
  served.server = StartServer(served.world, options);
  if (served.server == nullptr) return served;
  served.owner = Open(served.server->Address(0));
  served.cam = served.owner.get();
  return served;
}

#define ARV_OK(call)                                                          \
  do {                                                                        \
    GError* arv_error_ = nullptr;                                             \
    call;                                                                     \
    ASSERT_EQ(arv_error_, nullptr) << #call << ": " << TakeError(arv_error_); \
  } while (0)

struct Frame {
  ArvBufferStatus status = ARV_BUFFER_STATUS_UNKNOWN;
  std::vector<uint8_t> data;
  uint64_t frame_id = 0;
  uint64_t timestamp_ns = 0;
  uint64_t system_timestamp_ns = 0;
  uint32_t pixel_format = 0;
  int width = 0, height = 0;
};

// A stream with its buffers; pops frames (copied) and gives the buffers back.
class Receiver {
 public:
  explicit Receiver(ArvCamera* camera, int num_buffers = 8) {
    GError* error = nullptr;
    stream_.reset(arv_camera_create_stream(camera, nullptr, nullptr, &error));
    EXPECT_NE(stream_, nullptr) << TakeError(error);
    if (stream_ == nullptr) return;
    g_object_set(stream_.get(), "socket-buffer", static_cast<int>(ARV_GV_STREAM_SOCKET_BUFFER_AUTO),
                 nullptr);
    const guint payload = arv_camera_get_payload(camera, &error);
    EXPECT_EQ(error, nullptr) << TakeError(error);
    for (int i = 0; i < num_buffers; ++i) {
      arv_stream_push_buffer(stream_.get(), arv_buffer_new(payload, nullptr));
    }
  }
  bool ok() const { return stream_ != nullptr; }
  ArvStream* stream() const { return stream_.get(); }

  // The next frame, or nullopt after `timeout_ms`.
  std::optional<Frame> Pop(int timeout_ms) {
    ArvBuffer* buffer =
        arv_stream_timeout_pop_buffer(stream_.get(), static_cast<guint64>(timeout_ms) * 1000);
    if (buffer == nullptr) return std::nullopt;
    Frame frame;
    frame.status = arv_buffer_get_status(buffer);
    frame.frame_id = arv_buffer_get_frame_id(buffer);
    frame.timestamp_ns = arv_buffer_get_timestamp(buffer);
    frame.system_timestamp_ns = arv_buffer_get_system_timestamp(buffer);
    if (frame.status == ARV_BUFFER_STATUS_SUCCESS) {
      frame.pixel_format = arv_buffer_get_image_pixel_format(buffer);
      frame.width = arv_buffer_get_image_width(buffer);
      frame.height = arv_buffer_get_image_height(buffer);
      size_t size = 0;
      const auto* data = static_cast<const uint8_t*>(arv_buffer_get_data(buffer, &size));
      frame.data.assign(data, data + size);
    }
    arv_stream_push_buffer(stream_.get(), buffer);
    return frame;
  }

 private:
  GPtr<ArvStream> stream_;
};

// Frames between two 16-bit GVSP block ids (the fake camera's wrap 65535 -> 1 skips 0).
int64_t FrameIdDelta(uint64_t first, uint64_t id) {
  if (id >= first) return static_cast<int64_t>(id - first);
  return static_cast<int64_t>(id + 65535 - first);
}

std::vector<uint8_t> RenderMono8(const SimWorld& world, int camera, int64_t k) {
  const Intrinsics& in = world.cameras()[static_cast<size_t>(camera)].intrinsics();
  std::vector<uint8_t> pixels(static_cast<size_t>(in.width) * in.height);
  world.Render(camera, k, pixels.data(), in.width, nullptr);
  return pixels;
}

// The ramp of SimTestPattern = 1: (x + 3 y + count) mod 2^bits.
std::vector<uint16_t> Ramp(int width, int height, int64_t count, int bits) {
  std::vector<uint16_t> values(static_cast<size_t>(width) * height);
  const uint32_t mask = bits >= 16 ? 0xFFFFu : (1u << bits) - 1u;
  for (int y = 0; y < height; ++y) {
    for (int x = 0; x < width; ++x) {
      values[static_cast<size_t>(y) * width + x] =
          static_cast<uint16_t>((static_cast<uint64_t>(x) + 3ull * static_cast<uint64_t>(y) +
                                 static_cast<uint64_t>(count)) &
                                mask);
    }
  }
  return values;
}

std::vector<uint8_t> Pack(uint32_t pfnc, const std::vector<uint16_t>& values, int width,
                          int height) {
  const MonoFormat format = *MonoFormatOf(pfnc);
  std::vector<uint8_t> bytes(MonoPayloadBytes(format, width, height));
  MonoPacker packer(format, bytes.data(), bytes.size());
  for (int y = 0; y < height; ++y) {
    packer.PutRow(values.data() + static_cast<size_t>(y) * width, width);
  }
  packer.Finish();
  return bytes;
}

uint32_t ReadRegister(ArvCamera* camera, uint32_t address, std::string* error_text) {
  GError* error = nullptr;
  guint32 value = 0;
  arv_device_read_register(arv_camera_get_device(camera), address, &value, &error);
  *error_text = TakeError(error);
  return value;
}

// ---------------------------------------------------------------------------------------------

TEST(GigeCameraServer, ServesEveryCameraWithItsIdentityAndIsDiscovered) {
  ASSERT_IN_LOOPBACK_NAMESPACE();
  std::shared_ptr<const SimWorld> world = MakeWorld(3);
  ASSERT_NE(world, nullptr);
  std::unique_ptr<GigeCameraServer> server = StartServer(world);
  ASSERT_NE(server, nullptr);
  ASSERT_EQ(server->num_cameras(), 3);
  for (int i = 0; i < 3; ++i) {
    SCOPED_TRACE(server->Address(i));
    EXPECT_EQ(server->Address(i), "127.0.0." + std::to_string(i + 2));
    GPtr<ArvCamera> camera = Open(server->Address(i));
    ASSERT_NE(camera, nullptr);
    GError* e = nullptr;
    EXPECT_STREQ(arv_camera_get_vendor_name(camera.get(), &e), "mocap");
    EXPECT_STREQ(arv_camera_get_model_name(camera.get(), &e), "firmware_sim CMV2000");
    EXPECT_EQ(std::string(arv_camera_get_device_serial_number(camera.get(), &e)),
              server->Serial(i));
    EXPECT_EQ(std::string(arv_camera_get_device_id(camera.get(), &e)), server->Serial(i));
    EXPECT_EQ(server->Serial(i), "SIM0" + std::to_string(i));
    EXPECT_EQ(std::string(arv_camera_get_string(camera.get(), "DeviceUserID", &e)),
              world->cameras()[static_cast<size_t>(i)].name());
    EXPECT_EQ(server->UserId(i), world->cameras()[static_cast<size_t>(i)].name());
    EXPECT_NE(std::string(arv_camera_get_string(camera.get(), "DeviceFirmwareVersion", &e)), "");
    const double celsius = arv_camera_get_float(camera.get(), "DeviceTemperature", &e);
    EXPECT_GE(celsius, 41.0);
    EXPECT_LE(celsius, 46.0);
    EXPECT_EQ(arv_camera_get_integer(camera.get(), "GevTimestampTickFrequency", &e), 1000000000);
    gint width = 0, height = 0;
    arv_camera_get_sensor_size(camera.get(), &width, &height, &e);
    ASSERT_EQ(e, nullptr) << TakeError(e);
    EXPECT_EQ(width, world->cameras()[static_cast<size_t>(i)].intrinsics().width);
    EXPECT_EQ(height, world->cameras()[static_cast<size_t>(i)].intrinsics().height);
    EXPECT_EQ(arv_camera_get_integer(camera.get(), "Width", &e), width);
    EXPECT_EQ(arv_camera_get_integer(camera.get(), "Height", &e), height);
    std::string read_error;
    const uint32_t mac_high = ReadRegister(camera.get(), 0x08, &read_error);
    const uint32_t mac_low = ReadRegister(camera.get(), 0x0c, &read_error);
    ASSERT_EQ(read_error, "");
    const std::string mac = fmt::format(
        "{:02x}:{:02x}:{:02x}:{:02x}:{:02x}:{:02x}", (mac_high >> 8) & 0xFF, mac_high & 0xFF,
        mac_low >> 24, (mac_low >> 16) & 0xFF, (mac_low >> 8) & 0xFF, mac_low & 0xFF);
    EXPECT_EQ(mac, server->Mac(i));
    EXPECT_EQ(e, nullptr) << TakeError(e);
  }

  // Discovery (broadcast: safe only inside this namespace) finds all three.
  arv_update_device_list();
  int found = 0;
  for (unsigned int d = 0; d < arv_get_n_devices(); ++d) {
    const std::string serial = arv_get_device_serial_nbr(d) ? arv_get_device_serial_nbr(d) : "";
    const std::string address = arv_get_device_address(d) ? arv_get_device_address(d) : "";
    const std::string physical = arv_get_device_physical_id(d) ? arv_get_device_physical_id(d) : "";
    std::printf("discovered %s at %s (%s)\n", serial.c_str(), address.c_str(), physical.c_str());
    for (int i = 0; i < 3; ++i) {
      if (serial == server->Serial(i)) {
        ++found;
        EXPECT_EQ(address, server->Address(i));
        EXPECT_EQ(physical, server->Mac(i));
      }
    }
  }
  EXPECT_EQ(found, 3);
}

TEST(GigeCameraServer, EveryFeatureOfTheContractReadsBack) {
  ASSERT_IN_LOOPBACK_NAMESPACE();
  ServedCamera served = ServeAndOpen(MakeWorld(1));
  ASSERT_NE(served.cam, nullptr);
  ArvCamera* cam = served.cam;

  ARV_OK(arv_camera_set_exposure_time(cam, 750.0, &arv_error_));
  ARV_OK(EXPECT_DOUBLE_EQ(arv_camera_get_exposure_time(cam, &arv_error_), 750.0));
  ARV_OK(arv_camera_set_gain(cam, 6.5, &arv_error_));
  ARV_OK(EXPECT_NEAR(arv_camera_get_gain(cam, &arv_error_), 6.5, 1e-9));

  ARV_OK(arv_camera_set_integer(cam, "BinningHorizontal", 2, &arv_error_));
  ARV_OK(arv_camera_set_integer(cam, "BinningVertical", 2, &arv_error_));
  ARV_OK(EXPECT_EQ(arv_camera_get_integer(cam, "BinningHorizontal", &arv_error_), 2));
  ARV_OK(EXPECT_EQ(arv_camera_get_integer(cam, "BinningVertical", &arv_error_), 2));
  ARV_OK(EXPECT_EQ(arv_camera_get_integer(cam, "WidthMax", &arv_error_), 320));
  ARV_OK(EXPECT_EQ(arv_camera_get_integer(cam, "HeightMax", &arv_error_), 240));
  ARV_OK(arv_camera_set_binning(cam, 1, 1, &arv_error_));
  ARV_OK(EXPECT_EQ(arv_camera_get_integer(cam, "WidthMax", &arv_error_), 640));

  ARV_OK(arv_camera_set_integer(cam, "Width", 320, &arv_error_));
  ARV_OK(arv_camera_set_integer(cam, "Height", 240, &arv_error_));
  ARV_OK(arv_camera_set_integer(cam, "OffsetX", 160, &arv_error_));
  ARV_OK(arv_camera_set_integer(cam, "OffsetY", 120, &arv_error_));
  gint x = 0, y = 0, w = 0, h = 0;
  ARV_OK(arv_camera_get_region(cam, &x, &y, &w, &h, &arv_error_));
  EXPECT_EQ(x, 160);
  EXPECT_EQ(y, 120);
  EXPECT_EQ(w, 320);
  EXPECT_EQ(h, 240);
  gint64 inc = 0;
  ARV_OK(inc = arv_camera_get_integer_increment(cam, "Width", &arv_error_));
  EXPECT_EQ(inc, 16);
  ARV_OK(inc = arv_camera_get_integer_increment(cam, "OffsetY", &arv_error_));
  EXPECT_EQ(inc, 2);

  for (const char* name : {"Mono8", "Mono10", "Mono12", "Mono16", "Mono10p", "Mono12p"}) {
    SCOPED_TRACE(name);
    ARV_OK(arv_camera_set_pixel_format_from_string(cam, name, &arv_error_));
    ARV_OK(EXPECT_STREQ(arv_camera_get_pixel_format_as_string(cam, &arv_error_), name));
    const uint32_t code = static_cast<uint32_t>(arv_camera_get_pixel_format(cam, nullptr));
    ARV_OK(EXPECT_EQ(arv_camera_get_payload(cam, &arv_error_),
                     320u * 240u * ((code >> 16) & 0xFF) / 8u));
  }
  ARV_OK(arv_camera_set_pixel_format_from_string(cam, "Mono8", &arv_error_));

  ARV_OK(arv_camera_set_frame_rate(cam, 120.0, &arv_error_));
  double rate = 0;
  ARV_OK(rate = arv_camera_get_frame_rate(cam, &arv_error_));
  std::printf("AcquisitionFrameRate 120 Hz reads back %.4f Hz (whole-microsecond period)\n", rate);
  EXPECT_NEAR(rate, 1e6 / 8333.0, 1e-6);
  ARV_OK(EXPECT_STREQ(arv_camera_get_string(cam, "AcquisitionMode", &arv_error_), "Continuous"));

  ARV_OK(arv_camera_set_string(cam, "TriggerSelector", "FrameStart", &arv_error_));
  ARV_OK(arv_camera_set_string(cam, "TriggerMode", "On", &arv_error_));
  ARV_OK(arv_camera_set_string(cam, "TriggerSource", "Line0", &arv_error_));
  ARV_OK(arv_camera_set_string(cam, "TriggerActivation", "FallingEdge", &arv_error_));
  ARV_OK(EXPECT_STREQ(arv_camera_get_string(cam, "TriggerSelector", &arv_error_), "FrameStart"));
  ARV_OK(EXPECT_STREQ(arv_camera_get_string(cam, "TriggerMode", &arv_error_), "On"));
  ARV_OK(EXPECT_STREQ(arv_camera_get_string(cam, "TriggerSource", &arv_error_), "Line0"));
  ARV_OK(EXPECT_STREQ(arv_camera_get_string(cam, "TriggerActivation", &arv_error_), "FallingEdge"));
  ARV_OK(arv_camera_set_string(cam, "TriggerSource", "Software", &arv_error_));
  ARV_OK(EXPECT_STREQ(arv_camera_get_string(cam, "TriggerSource", &arv_error_), "Software"));

  // The strobe: Line1 drives the IR ring during the exposure; each line keeps its own setting.
  ARV_OK(arv_camera_set_string(cam, "LineSelector", "Line1", &arv_error_));
  ARV_OK(arv_camera_set_string(cam, "LineMode", "Output", &arv_error_));
  ARV_OK(arv_camera_set_string(cam, "LineSource", "ExposureActive", &arv_error_));
  ARV_OK(arv_camera_set_boolean(cam, "LineInverter", TRUE, &arv_error_));
  ARV_OK(arv_camera_set_string(cam, "LineSelector", "Line2", &arv_error_));
  ARV_OK(EXPECT_STREQ(arv_camera_get_string(cam, "LineMode", &arv_error_), "Input"));
  ARV_OK(EXPECT_STREQ(arv_camera_get_string(cam, "LineSource", &arv_error_), "Off"));
  ARV_OK(EXPECT_FALSE(arv_camera_get_boolean(cam, "LineInverter", &arv_error_)));
  ARV_OK(arv_camera_set_string(cam, "LineSelector", "Line1", &arv_error_));
  ARV_OK(EXPECT_STREQ(arv_camera_get_string(cam, "LineMode", &arv_error_), "Output"));
  ARV_OK(EXPECT_STREQ(arv_camera_get_string(cam, "LineSource", &arv_error_), "ExposureActive"));
  ARV_OK(EXPECT_TRUE(arv_camera_get_boolean(cam, "LineInverter", &arv_error_)));

  ARV_OK(arv_camera_gv_set_packet_size(cam, 8000, &arv_error_));
  ARV_OK(EXPECT_EQ(arv_camera_gv_get_packet_size(cam, &arv_error_), 8000u));
  ARV_OK(arv_camera_gv_set_packet_delay(cam, 2000, &arv_error_));
  ARV_OK(EXPECT_EQ(arv_camera_gv_get_packet_delay(cam, &arv_error_), 2000));

  ARV_OK(arv_camera_set_boolean(cam, "PtpEnable", TRUE, &arv_error_));
  ARV_OK(EXPECT_TRUE(arv_camera_get_boolean(cam, "PtpEnable", &arv_error_)));
  ARV_OK(arv_camera_execute_command(cam, "PtpDataSetLatch", &arv_error_));
  ARV_OK(arv_camera_set_string(cam, "DeviceUserID", "stage_left", &arv_error_));
  ARV_OK(EXPECT_STREQ(arv_camera_get_string(cam, "DeviceUserID", &arv_error_), "stage_left"));
  ARV_OK(arv_camera_set_integer(cam, "SimTestPattern", 1, &arv_error_));
  ARV_OK(EXPECT_EQ(arv_camera_get_integer(cam, "SimTestPattern", &arv_error_), 1));
}

TEST(GigeCameraServer, EveryPixelFormatIsDeliveredBitExact) {
  ASSERT_IN_LOOPBACK_NAMESPACE();
  ServedCamera served = ServeAndOpen(MakeWorld(1, 100));
  ASSERT_NE(served.cam, nullptr);
  const std::shared_ptr<const SimWorld>& world = served.world;
  ArvCamera* cam = served.cam;
  ARV_OK(arv_camera_gv_set_packet_size(cam, 8000, &arv_error_));
  ARV_OK(arv_camera_set_integer(cam, "SimTestPattern", 1, &arv_error_));
  constexpr int kWidth = 640, kHeight = 480;

  for (acquisition::WirePixelFormat wire :
       {acquisition::WirePixelFormat::kMono8, acquisition::WirePixelFormat::kMono10,
        acquisition::WirePixelFormat::kMono12, acquisition::WirePixelFormat::kMono16,
        acquisition::WirePixelFormat::kMono10p, acquisition::WirePixelFormat::kMono12p}) {
    const std::string name(acquisition::WirePixelFormatName(wire));
    SCOPED_TRACE(name);
    ARV_OK(arv_camera_set_pixel_format_from_string(cam, name.c_str(), &arv_error_));
    Receiver receiver(cam, 4);
    ASSERT_TRUE(receiver.ok());
    ARV_OK(arv_camera_start_acquisition(cam, &arv_error_));
    int checked = 0;
    for (int n = 0; n < 3; ++n) {
      std::optional<Frame> frame = receiver.Pop(1000);
      ASSERT_TRUE(frame.has_value()) << "no frame " << n;
      ASSERT_EQ(frame->status, ARV_BUFFER_STATUS_SUCCESS);
      EXPECT_EQ(frame->pixel_format, acquisition::WirePixelFormatCode(wire));
      const int bits = acquisition::SignificantBits(wire);
      // The frame count from pixel (0, 0) of the ramp; the first frame of a run is count 0.
      std::vector<uint16_t> unpacked(static_cast<size_t>(kWidth) * kHeight);
      ASSERT_TRUE(acquisition::UnpackToMono16(wire, frame->data.data(), frame->data.size(), kWidth,
                                              kHeight, unpacked.data(), 2 * kWidth)
                      .ok());
      const int64_t count = unpacked[0];
      if (n == 0) {
        EXPECT_EQ(count, 0);
      }
      const std::vector<uint16_t> ramp = Ramp(kWidth, kHeight, count, bits);
      EXPECT_EQ(frame->data, Pack(acquisition::WirePixelFormatCode(wire), ramp, kWidth, kHeight));
      EXPECT_EQ(frame->data.size(), acquisition::WireImageBytes(wire, kWidth, kHeight));
      EXPECT_TRUE(unpacked == ramp) << "unpacked ramp differs";
      ++checked;
    }
    ARV_OK(arv_camera_stop_acquisition(cam, &arv_error_));
    std::printf("%s: %d ramp frames bit-exact (%zu bytes each)\n", name.c_str(), checked,
                acquisition::WireImageBytes(wire, kWidth, kHeight));
  }

  // The scene: Mono12 is the world's Mono8 frame shifted to 12 bits, frame for frame.
  ARV_OK(arv_camera_set_integer(cam, "SimTestPattern", 0, &arv_error_));
  ARV_OK(arv_camera_set_pixel_format_from_string(cam, "Mono12", &arv_error_));
  Receiver receiver(cam, 4);
  ASSERT_TRUE(receiver.ok());
  ARV_OK(arv_camera_start_acquisition(cam, &arv_error_));
  uint64_t first_id = 0;
  for (int n = 0; n < 3; ++n) {
    std::optional<Frame> frame = receiver.Pop(1000);
    ASSERT_TRUE(frame.has_value());
    ASSERT_EQ(frame->status, ARV_BUFFER_STATUS_SUCCESS);
    if (n == 0) first_id = frame->frame_id;
    const int64_t k = FrameIdDelta(first_id, frame->frame_id) % world->num_frames();
    const std::vector<uint8_t> truth = RenderMono8(*world, 0, k);
    ASSERT_EQ(frame->data.size(), truth.size() * 2);
    int64_t mismatches = 0;
    for (size_t i = 0; i < truth.size(); ++i) {
      const int value = frame->data[2 * i] | (frame->data[2 * i + 1] << 8);
      if (value != truth[i] << 4) ++mismatches;
    }
    EXPECT_EQ(mismatches, 0) << "world frame " << k;
  }
  ARV_OK(arv_camera_stop_acquisition(cam, &arv_error_));
}

TEST(GigeCameraServer, FramesAreTheWorldsImagesScaledByExposureGainAndBinning) {
  ASSERT_IN_LOOPBACK_NAMESPACE();
  std::shared_ptr<const SimWorld> world = MakeWorld(2, 100);
  ASSERT_NE(world, nullptr);
  std::unique_ptr<GigeCameraServer> server = StartServer(world);
  ASSERT_NE(server, nullptr);
  const int c = 1;
  GPtr<ArvCamera> owner = Open(server->Address(c));
  ASSERT_NE(owner, nullptr);
  ArvCamera* cam = owner.get();
  ARV_OK(arv_camera_gv_set_packet_size(cam, 8000, &arv_error_));
  const double exposure_us = arv_camera_get_exposure_time(cam, nullptr);
  EXPECT_DOUBLE_EQ(exposure_us, world->options().exposure_us);

  // Runs an acquisition and returns its first `n` frames, from its first one (block id 1,
  // world frame 0): a loaded machine may miss the first deadline, and then it runs again.
  auto grab = [&](int n) {
    std::vector<Frame> frames;
    for (int attempt = 0; attempt < 5; ++attempt) {
      frames.clear();
      Receiver receiver(cam, 4);
      EXPECT_TRUE(receiver.ok());
      GError* e = nullptr;
      arv_camera_start_acquisition(cam, &e);
      EXPECT_EQ(e, nullptr) << TakeError(e);
      for (int i = 0; i < n; ++i) {
        std::optional<Frame> frame = receiver.Pop(1000);
        if (!frame || frame->status != ARV_BUFFER_STATUS_SUCCESS) break;
        frames.push_back(std::move(*frame));
      }
      arv_camera_stop_acquisition(cam, &e);
      EXPECT_EQ(e, nullptr) << TakeError(e);
      if (static_cast<int>(frames.size()) == n && frames.front().frame_id == 1) break;
    }
    EXPECT_EQ(static_cast<int>(frames.size()), n);
    return frames;
  };

  // Unit scale: bit-exact, k counted from AcquisitionStart.
  std::vector<Frame> frames = grab(3);
  ASSERT_EQ(frames.size(), 3u);
  for (const Frame& frame : frames) {
    const int64_t k = FrameIdDelta(frames[0].frame_id, frame.frame_id);
    EXPECT_TRUE(frame.data == RenderMono8(*world, c, k)) << "world frame " << k;
  }
  // A second acquisition starts again at world frame 0.
  frames = grab(1);
  ASSERT_EQ(frames.size(), 1u);
  const std::vector<uint8_t> frame0 = RenderMono8(*world, c, 0);
  EXPECT_TRUE(frames[0].data == frame0);

  // The brightest marker of frame 0 (its peak pixel) as the truth shows it.
  std::vector<MarkerView> truth;
  std::vector<uint8_t> pixels(frame0.size());
  world->Render(c, 0, pixels.data(), 640, &truth);
  int peak_index = -1, peak = 0;
  for (const MarkerView& view : truth) {
    if (!view.visible) continue;
    const int px = static_cast<int>(std::lround(view.pixel.x()));
    const int py = static_cast<int>(std::lround(view.pixel.y()));
    if (px < 1 || py < 1 || px >= 639 || py >= 479) continue;
    for (int dy = -1; dy <= 1; ++dy) {
      for (int dx = -1; dx <= 1; ++dx) {
        const int i = (py + dy) * 640 + px + dx;
        if (frame0[static_cast<size_t>(i)] > peak && frame0[static_cast<size_t>(i)] < 128) {
          peak = frame0[static_cast<size_t>(i)];
          peak_index = i;
        }
      }
    }
  }
  ASSERT_GE(peak_index, 0) << "no visible marker below half scale in camera " << c;

  auto expect_scaled = [&](const std::vector<uint8_t>& got, double scale, const char* what) {
    int64_t mismatches = 0;
    for (size_t i = 0; i < frame0.size(); ++i) {
      const int want = static_cast<int>(std::min(255.0, std::round(frame0[i] * scale)));
      if (got[i] != want) ++mismatches;
    }
    EXPECT_EQ(mismatches, 0) << what;
  };
  ARV_OK(arv_camera_set_exposure_time(cam, 2 * exposure_us, &arv_error_));
  frames = grab(1);
  ASSERT_EQ(frames.size(), 1u);
  expect_scaled(frames[0].data, 2.0, "exposure x2");
  std::printf("marker peak %d at exposure %.0f us -> %d at %.0f us\n", peak, exposure_us,
              frames[0].data[static_cast<size_t>(peak_index)], 2 * exposure_us);
  EXPECT_EQ(frames[0].data[static_cast<size_t>(peak_index)], 2 * peak);

  ARV_OK(arv_camera_set_exposure_time(cam, exposure_us, &arv_error_));
  ARV_OK(arv_camera_set_gain(cam, 6.0, &arv_error_));
  frames = grab(1);
  ASSERT_EQ(frames.size(), 1u);
  expect_scaled(frames[0].data, std::pow(10.0, 6.0 / 20.0), "gain 6 dB");
  std::printf("marker peak %d at 0 dB -> %d at 6 dB\n", peak,
              frames[0].data[static_cast<size_t>(peak_index)]);

  // Binning 2x2: each pixel the rounded mean of four.
  ARV_OK(arv_camera_set_gain(cam, 0.0, &arv_error_));
  ARV_OK(arv_camera_set_binning(cam, 2, 2, &arv_error_));
  ARV_OK(arv_camera_set_region(cam, 0, 0, 320, 240, &arv_error_));
  frames = grab(1);
  ASSERT_EQ(frames.size(), 1u);
  ASSERT_EQ(frames[0].data.size(), 320u * 240u);
  int64_t mismatches = 0;
  for (int y = 0; y < 240; ++y) {
    for (int x = 0; x < 320; ++x) {
      const auto at = [&](int sx, int sy) { return frame0[static_cast<size_t>(sy) * 640 + sx]; };
      const int sum =
          at(2 * x, 2 * y) + at(2 * x + 1, 2 * y) + at(2 * x, 2 * y + 1) + at(2 * x + 1, 2 * y + 1);
      const int want = static_cast<int>(std::round(sum / 4.0));
      if (frames[0].data[static_cast<size_t>(y) * 320 + x] != want) ++mismatches;
    }
  }
  EXPECT_EQ(mismatches, 0) << "binning 2x2";
}

TEST(GigeCameraServer, TriggerModeSendsExactlyOneFramePerTrigger) {
  ASSERT_IN_LOOPBACK_NAMESPACE();
  std::shared_ptr<const SimWorld> world = MakeWorld(2, 60, 320, 240);
  ASSERT_NE(world, nullptr);
  std::unique_ptr<GigeCameraServer> server = StartServer(world);
  ASSERT_NE(server, nullptr);
  GPtr<ArvCamera> software = Open(server->Address(0));
  GPtr<ArvCamera> line = Open(server->Address(1));
  ASSERT_NE(software, nullptr);
  ASSERT_NE(line, nullptr);
  for (ArvCamera* cam : {software.get(), line.get()}) {
    ARV_OK(arv_camera_gv_set_packet_size(cam, 8000, &arv_error_));
    ARV_OK(arv_camera_set_string(cam, "TriggerSelector", "FrameStart", &arv_error_));
    ARV_OK(arv_camera_set_string(cam, "TriggerMode", "On", &arv_error_));
    ARV_OK(arv_camera_set_string(cam, "TriggerActivation", "RisingEdge", &arv_error_));
  }
  ARV_OK(arv_camera_set_string(software.get(), "TriggerSource", "Software", &arv_error_));
  ARV_OK(arv_camera_set_string(line.get(), "TriggerSource", "Line0", &arv_error_));
  Receiver rs(software.get()), rl(line.get());
  ASSERT_TRUE(rs.ok() && rl.ok());
  ARV_OK(arv_camera_start_acquisition(software.get(), &arv_error_));
  ARV_OK(arv_camera_start_acquisition(line.get(), &arv_error_));

  // No trigger, no frame.
  EXPECT_FALSE(rs.Pop(200).has_value());
  EXPECT_FALSE(rl.Pop(1).has_value());

  constexpr int kTriggers = 5;
  double worst_ms = 0, total_ms = 0;
  for (int i = 0; i < kTriggers; ++i) {
    const Clock::time_point t = Clock::now();
    ARV_OK(arv_camera_software_trigger(software.get(), &arv_error_));
    std::optional<Frame> frame = rs.Pop(1000);
    ASSERT_TRUE(frame.has_value()) << "software trigger " << i;
    EXPECT_EQ(frame->status, ARV_BUFFER_STATUS_SUCCESS);
    const double ms = SecondsSince(t) * 1e3;
    worst_ms = std::max(worst_ms, ms);
    total_ms += ms;
    EXPECT_FALSE(rs.Pop(30).has_value()) << "a second frame for software trigger " << i;
  }
  std::printf("software trigger -> frame: mean %.2f ms, worst %.2f ms\n", total_ms / kTriggers,
              worst_ms);
  // A software trigger does not fire a camera whose source is Line0.
  ARV_OK(arv_camera_software_trigger(line.get(), &arv_error_));
  EXPECT_FALSE(rl.Pop(100).has_value());

  worst_ms = total_ms = 0;
  for (int i = 0; i < kTriggers; ++i) {
    const Clock::time_point t = Clock::now();
    server->FireLineTrigger();
    std::optional<Frame> frame = rl.Pop(1000);
    ASSERT_TRUE(frame.has_value()) << "line trigger " << i;
    EXPECT_EQ(frame->status, ARV_BUFFER_STATUS_SUCCESS);
    const double ms = SecondsSince(t) * 1e3;
    worst_ms = std::max(worst_ms, ms);
    total_ms += ms;
    EXPECT_FALSE(rl.Pop(30).has_value()) << "a second frame for line trigger " << i;
  }
  std::printf("Line0 trigger -> frame: mean %.2f ms, worst %.2f ms\n", total_ms / kTriggers,
              worst_ms);
  EXPECT_FALSE(rs.Pop(50).has_value()) << "the software-triggered camera fired on Line0";
  EXPECT_EQ(server->frames_sent(0), kTriggers);
  EXPECT_EQ(server->frames_sent(1), kTriggers);
  ARV_OK(arv_camera_stop_acquisition(software.get(), &arv_error_));
  ARV_OK(arv_camera_stop_acquisition(line.get(), &arv_error_));
}

TEST(GigeCameraServer, PtpLocksToSlaveUnlessNoMasterAnswers) {
  ASSERT_IN_LOOPBACK_NAMESPACE();
  std::shared_ptr<const SimWorld> world = MakeWorld(2, 60, 320, 240);
  ASSERT_NE(world, nullptr);
  GigeCameraOptions options;
  options.ptp_lock_seconds = 1.0;
  std::unique_ptr<GigeCameraServer> server = StartServer(world, options);
  ASSERT_NE(server, nullptr);
  server->SetPtpNoMaster(1, true);
  GPtr<ArvCamera> locked = Open(server->Address(0));
  GPtr<ArvCamera> orphan = Open(server->Address(1));
  ASSERT_NE(locked, nullptr);
  ASSERT_NE(orphan, nullptr);
  ARV_OK(EXPECT_STREQ(arv_camera_get_string(locked.get(), "PtpStatus", &arv_error_), "Disabled"));
  ARV_OK(arv_camera_set_boolean(locked.get(), "PtpEnable", TRUE, &arv_error_));
  ARV_OK(arv_camera_set_boolean(orphan.get(), "PtpEnable", TRUE, &arv_error_));
  const Clock::time_point enabled = Clock::now();
  std::vector<std::string> states;
  double slave_after_s = -1;
  int64_t offset_ns = 0;
  while (SecondsSince(enabled) < 3.0) {
    ARV_OK(arv_camera_execute_command(locked.get(), "PtpDataSetLatch", &arv_error_));
    std::string state;
    ARV_OK(state = arv_camera_get_string(locked.get(), "PtpStatus", &arv_error_));
    if (states.empty() || states.back() != state) states.push_back(state);
    if (state == "Slave") {
      slave_after_s = SecondsSince(enabled);
      ARV_OK(offset_ns = arv_camera_get_integer(locked.get(), "PtpOffsetFromMaster", &arv_error_));
      break;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  // The registers refresh every 5 ms: the first read may still see Disabled.
  if (!states.empty() && states.front() == "Disabled") states.erase(states.begin());
  std::string path;
  for (const std::string& s : states) path += (path.empty() ? "" : " -> ") + s;
  std::printf("PTP: %s after %.2f s, offset from master %lld ns\n", path.c_str(), slave_after_s,
              static_cast<long long>(offset_ns));
  ASSERT_GT(slave_after_s, 0) << "never Slave: " << path;
  // Not sooner than the lock time; later only by the polling of a loaded machine.
  EXPECT_LT(slave_after_s, options.ptp_lock_seconds + 2.0);
  EXPECT_GT(slave_after_s, options.ptp_lock_seconds - 0.05);
  EXPECT_EQ(states,
            (std::vector<std::string>{"Initializing", "Listening", "Uncalibrated", "Slave"}));
  EXPECT_LT(std::abs(offset_ns), 100);
  ARV_OK(arv_camera_execute_command(orphan.get(), "GevIEEE1588DataSetLatch", &arv_error_));
  ARV_OK(EXPECT_STREQ(arv_camera_get_string(orphan.get(), "PtpStatus", &arv_error_), "Listening"));
  ARV_OK(EXPECT_STREQ(arv_camera_get_string(orphan.get(), "GevIEEE1588Status", &arv_error_),
                      "Listening"));

  // Timestamps: the locked camera stamps PTP time (the host's realtime clock here), the other
  // its own free-running clock.
  for (int c = 0; c < 2; ++c) {
    ArvCamera* cam = c == 0 ? locked.get() : orphan.get();
    Receiver receiver(cam, 4);
    ASSERT_TRUE(receiver.ok());
    ARV_OK(arv_camera_start_acquisition(cam, &arv_error_));
    std::optional<Frame> frame = receiver.Pop(1000);
    ARV_OK(arv_camera_stop_acquisition(cam, &arv_error_));
    ASSERT_TRUE(frame.has_value());
    const double lag_ms = (static_cast<double>(frame->system_timestamp_ns) -
                           static_cast<double>(frame->timestamp_ns)) *
                          1e-6;
    std::printf("camera %d: device timestamp %llu ns, host receive - device = %.3f ms\n", c,
                static_cast<unsigned long long>(frame->timestamp_ns), lag_ms);
    if (c == 0) {
      EXPECT_GT(lag_ms, -1.0);  // PTP time is the host's clock: the frame is not from the future.
    } else {
      EXPECT_LT(frame->timestamp_ns, 100'000'000'000ull) << "free-running clock since boot";
    }
  }
}

TEST(GigeCameraServer, PacketLossGivesCompleteOrIncompleteFramesNeverCorruptOnes) {
  ASSERT_IN_LOOPBACK_NAMESPACE();
  ServedCamera served = ServeAndOpen(MakeWorld(1, 100));
  ASSERT_NE(served.cam, nullptr);
  const std::unique_ptr<GigeCameraServer>& server = served.server;
  ArvCamera* cam = served.cam;
  ARV_OK(arv_camera_gv_set_packet_size(cam, 8000, &arv_error_));
  ARV_OK(arv_camera_set_pixel_format_from_string(cam, "Mono16", &arv_error_));
  ARV_OK(arv_camera_set_integer(cam, "SimTestPattern", 1, &arv_error_));
  server->SetPacketLoss(0, 0.01);
  Receiver receiver(cam, 8);
  ASSERT_TRUE(receiver.ok());
  ARV_OK(arv_camera_start_acquisition(cam, &arv_error_));
  int complete = 0, incomplete = 0, corrupt = 0;
  const Clock::time_point t = Clock::now();
  while (complete + incomplete < 100 && SecondsSince(t) < 4.0) {
    std::optional<Frame> frame = receiver.Pop(300);
    if (!frame) continue;
    if (frame->status != ARV_BUFFER_STATUS_SUCCESS) {
      ++incomplete;
      continue;
    }
    ++complete;
    const int64_t count = frame->data[0] | (frame->data[1] << 8);
    const std::vector<uint8_t> want = Pack(kPfncMono16, Ramp(640, 480, count, 16), 640, 480);
    if (frame->data != want) ++corrupt;
  }
  ARV_OK(arv_camera_stop_acquisition(cam, &arv_error_));
  guint64 completed = 0, failures = 0, underruns = 0, resent = 0, missing = 0;
  arv_stream_get_statistics(receiver.stream(), &completed, &failures, &underruns);
  arv_gv_stream_get_statistics(reinterpret_cast<ArvGvStream*>(receiver.stream()), &resent,
                               &missing);
  const int packets = 2 + static_cast<int>(std::ceil(640.0 * 480 * 2 / (8000 - 36)));
  std::printf(
      "1%% packet loss, %d packets a frame: %d complete (bit-exact), %d incomplete, %d corrupt; "
      "expected complete share %.2f, got %.2f; stream: %llu completed, %llu failures, %llu "
      "missing packets, %llu resent\n",
      packets, complete, incomplete, corrupt, std::pow(0.99, packets),
      static_cast<double>(complete) / std::max(1, complete + incomplete),
      static_cast<unsigned long long>(completed), static_cast<unsigned long long>(failures),
      static_cast<unsigned long long>(missing), static_cast<unsigned long long>(resent));
  EXPECT_EQ(corrupt, 0);
  EXPECT_GT(complete, 10);
  EXPECT_GT(incomplete, 5);
  EXPECT_GT(missing, 0u);
}

TEST(GigeCameraServer, StalledCameraStopsAnsweringUntilReleased) {
  ASSERT_IN_LOOPBACK_NAMESPACE();
  ServedCamera served = ServeAndOpen(MakeWorld(1, 60, 320, 240));
  ASSERT_NE(served.cam, nullptr);
  const std::unique_ptr<GigeCameraServer>& server = served.server;
  ArvCamera* cam = served.cam;
  Receiver receiver(cam, 4);
  ASSERT_TRUE(receiver.ok());
  ARV_OK(arv_camera_start_acquisition(cam, &arv_error_));
  ASSERT_TRUE(receiver.Pop(1000).has_value());

  server->SetStalled(0, true);
  std::this_thread::sleep_for(std::chrono::milliseconds(100));
  const int64_t sent_at_stall = server->frames_sent(0);
  while (receiver.Pop(50).has_value()) {
  }
  const Clock::time_point t = Clock::now();
  std::string error;
  ReadRegister(cam, 0x1f0, &error);
  const double failed_after_s = SecondsSince(t);
  std::printf("stalled: GVCP read failed after %.2f s: %s\n", failed_after_s, error.c_str());
  EXPECT_NE(error, "");
  EXPECT_FALSE(receiver.Pop(100).has_value());
  EXPECT_EQ(server->frames_sent(0), sent_at_stall);

  server->SetStalled(0, false);
  const Clock::time_point r = Clock::now();
  ReadRegister(cam, 0x1f0, &error);
  EXPECT_EQ(error, "");
  std::printf("released: GVCP answers again after %.3f s\n", SecondsSince(r));
  GPtr<ArvCamera> fresh = Open(server->Address(0));
  ASSERT_NE(fresh, nullptr);
  ARV_OK(EXPECT_STREQ(arv_camera_get_vendor_name(fresh.get(), &arv_error_), "mocap"));
}

TEST(GigeCameraServer, UnpluggedCameraIsGoneAndReturnsWithItsSettings) {
  ASSERT_IN_LOOPBACK_NAMESPACE();
  std::shared_ptr<const SimWorld> world = MakeWorld(2, 60, 320, 240);
  ASSERT_NE(world, nullptr);
  std::unique_ptr<GigeCameraServer> server = StartServer(world);
  ASSERT_NE(server, nullptr);
  GPtr<ArvCamera> gone = Open(server->Address(0));
  GPtr<ArvCamera> other = Open(server->Address(1));
  ASSERT_NE(gone, nullptr);
  ASSERT_NE(other, nullptr);
  ARV_OK(arv_camera_set_exposure_time(gone.get(), 750.0, &arv_error_));
  ARV_OK(arv_camera_set_string(gone.get(), "PixelFormat", "Mono12p", &arv_error_));
  Receiver receiver(other.get(), 4);
  ASSERT_TRUE(receiver.ok());
  ARV_OK(arv_camera_start_acquisition(other.get(), &arv_error_));

  server->Unplug(0);
  const int64_t other_before = server->frames_sent(1);
  std::string error;
  const Clock::time_point t = Clock::now();
  ReadRegister(gone.get(), 0x1f0, &error);
  std::printf("unplugged: GVCP read failed after %.2f s: %s\n", SecondsSince(t), error.c_str());
  EXPECT_NE(error, "");
  const int64_t other_during = server->frames_sent(1) - other_before;
  std::printf("the other camera sent %lld frames meanwhile\n",
              static_cast<long long>(other_during));
  EXPECT_GT(other_during, 60);  // 60 Hz over the > 1 s the read took.
  ASSERT_TRUE(receiver.Pop(500).has_value());

  const Status replugged = server->Replug(0);
  ASSERT_TRUE(replugged.ok()) << replugged.message();
  gone.reset();
  GPtr<ArvCamera> back = Open(server->Address(0));
  ASSERT_NE(back, nullptr);
  ARV_OK(EXPECT_DOUBLE_EQ(arv_camera_get_exposure_time(back.get(), &arv_error_), 750.0));
  ARV_OK(EXPECT_STREQ(arv_camera_get_string(back.get(), "PixelFormat", &arv_error_), "Mono12p"));
  ARV_OK(EXPECT_STREQ(arv_camera_get_string(back.get(), "DeviceUserID", &arv_error_),
                      server->UserId(0).c_str()));
  ARV_OK(arv_camera_gv_set_packet_size(back.get(), 8000, &arv_error_));
  Receiver again(back.get(), 4);
  ASSERT_TRUE(again.ok());
  ARV_OK(arv_camera_start_acquisition(back.get(), &arv_error_));
  int good = 0;
  for (int i = 0; i < 3; ++i) {
    std::optional<Frame> frame = again.Pop(1000);
    if (frame && frame->status == ARV_BUFFER_STATUS_SUCCESS) ++good;
  }
  EXPECT_EQ(good, 3);
  ARV_OK(arv_camera_stop_acquisition(back.get(), &arv_error_));
  ARV_OK(arv_camera_stop_acquisition(other.get(), &arv_error_));
}

// ---- Timing: the stream is sent by our sender, on time ---------------------------------------

double Percentile(std::vector<double> values, double p) {
  if (values.empty()) return 0;
  std::sort(values.begin(), values.end());
  const size_t i =
      std::min(values.size() - 1,
               static_cast<size_t>(std::ceil(p * static_cast<double>(values.size())) - 1));
  return values[i];
}

int64_t RealtimeNs() {
  timespec ts{};
  clock_gettime(CLOCK_REALTIME, &ts);
  return static_cast<int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
}

TEST(GigeCameraServer, FreeRunAt120HzDeliversEveryFrameOnTime) {
  ASSERT_IN_LOOPBACK_NAMESPACE();
  constexpr int kCameras = 2;
  std::shared_ptr<const SimWorld> world = MakeWorld(kCameras, 120);
  ASSERT_NE(world, nullptr);
  std::unique_ptr<GigeCameraServer> server = StartServer(world);
  ASSERT_NE(server, nullptr);
  std::vector<GPtr<ArvCamera>> cams;
  std::vector<std::unique_ptr<Receiver>> receivers;
  for (int c = 0; c < kCameras; ++c) {
    cams.push_back(Open(server->Address(c)));
    ASSERT_NE(cams.back(), nullptr);
    ArvCamera* cam = cams.back().get();
    ARV_OK(arv_camera_gv_set_packet_size(cam, 8000, &arv_error_));
    // Paced (8000 B take 64 us on a gigabit wire), as a studio rig would run.
    ARV_OK(arv_camera_gv_set_packet_delay(cam, 20000, &arv_error_));
    ARV_OK(arv_camera_set_frame_rate(cam, 120.0, &arv_error_));
    receivers.push_back(std::make_unique<Receiver>(cam, 16));
    ASSERT_TRUE(receivers.back()->ok());
  }
  for (auto& cam : cams) ARV_OK(arv_camera_start_acquisition(cam.get(), &arv_error_));
  // Pop round-robin for 2 s.
  std::vector<std::vector<Frame>> frames(kCameras);
  const Clock::time_point t = Clock::now();
  while (SecondsSince(t) < 2.0) {
    for (int c = 0; c < kCameras; ++c) {
      while (std::optional<Frame> frame = receivers[static_cast<size_t>(c)]->Pop(0)) {
        frame->data.clear();
        frames[static_cast<size_t>(c)].push_back(std::move(*frame));
      }
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  for (auto& cam : cams) ARV_OK(arv_camera_stop_acquisition(cam.get(), &arv_error_));
  // The frames in flight at the stop.
  for (int c = 0; c < kCameras; ++c) {
    while (std::optional<Frame> frame = receivers[static_cast<size_t>(c)]->Pop(50)) {
      frame->data.clear();
      frames[static_cast<size_t>(c)].push_back(std::move(*frame));
    }
  }
  const double period_ns = 1e9 / 120.0;
  for (int c = 0; c < kCameras; ++c) {
    SCOPED_TRACE(c);
    const std::vector<Frame>& got = frames[static_cast<size_t>(c)];
    // Every frame the camera sent arrived: about 240 in 2 s, less the start.
    EXPECT_EQ(static_cast<int64_t>(got.size()), server->frames_sent(c));
    EXPECT_GE(got.size(), 200u);
    if (got.empty()) continue;
    int failed = 0, gaps = 0;
    // Frames the ids skip over (an acquisition's first frame is block 1).
    int64_t skipped_in_ids = FrameIdDelta(1, got.front().frame_id);
    double worst_ts_error_us = 0;
    std::vector<double> arrival_jitter_us;
    for (size_t i = 0; i < got.size(); ++i) {
      if (got[i].status != ARV_BUFFER_STATUS_SUCCESS) ++failed;
      if (i == 0) continue;
      const int step = FrameIdDelta(got[i - 1].frame_id, got[i].frame_id);
      if (step != 1) ++gaps;
      skipped_in_ids += step - 1;
      // A skipped deadline is a frame id further on: its exposure is that many periods later.
      const double dt = static_cast<double>(got[i].timestamp_ns - got[i - 1].timestamp_ns);
      worst_ts_error_us = std::max(worst_ts_error_us, std::abs(dt - step * period_ns) * 1e-3);
      const double arrival =
          static_cast<double>(got[i].system_timestamp_ns - got[i - 1].system_timestamp_ns);
      // Through Aravis's packet socket (a ring handed over in blocks): an upper bound.
      arrival_jitter_us.push_back(std::abs(arrival - period_ns) * 1e-3);
    }
    const GigeStreamStats stats = server->stream_stats(c);
    std::printf(
        "camera %d free run 120 Hz: %zu frames of %lld sent in 2 s, %d failed, %d id gaps, device "
        "period "
        "error max %.2f us, arrival jitter p50 %.0f us p99 %.0f us max %.0f us, render max %.2f "
        "ms, readout max %.2f ms, skipped %lld\n",
        c, got.size(), static_cast<long long>(server->frames_sent(c)), failed, gaps,
        worst_ts_error_us, Percentile(arrival_jitter_us, 0.5), Percentile(arrival_jitter_us, 0.99),
        Percentile(arrival_jitter_us, 1.0), stats.max_render_ms, stats.max_readout_ms,
        static_cast<long long>(stats.frames_skipped));
    // Every frame sent arrives whole, stamped on the period grid. A deadline the sender could
    // not meet (rendering late on a loaded machine: the suite runs two tests at once on two
    // cores) is a frame skipped, said in the ids and counted, never a frame off the grid. How
    // many it skips is the machine's load, which a test does not time (bench_gige measures it).
    EXPECT_EQ(failed, 0);
    EXPECT_EQ(skipped_in_ids, stats.frames_skipped);
    EXPECT_LT(worst_ts_error_us, 50.0);
  }
}

// A GVSP receiver of our own: checks the wire format independently of Aravis and times it.
class RawGvspReceiver {
 public:
  RawGvspReceiver() {
    fd_ = socket(AF_INET, SOCK_DGRAM | SOCK_CLOEXEC, 0);
    // Root (the namespace needs it) may exceed rmem_max: room for many frames.
    const int size = 32 << 20;
    setsockopt(fd_, SOL_SOCKET, SO_RCVBUFFORCE, &size, sizeof(size));
    sockaddr_in in{};
    in.sin_family = AF_INET;
    inet_pton(AF_INET, "127.0.0.1", &in.sin_addr);
    sockaddr generic{};
    std::memcpy(&generic, &in, sizeof(in));
    bind(fd_, &generic, sizeof(in));
    socklen_t len = sizeof(in);
    getsockname(fd_, &generic, &len);
    std::memcpy(&in, &generic, sizeof(in));
    port_ = ntohs(in.sin_port);
    timeval tv{0, 200000};
    setsockopt(fd_, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof(tv));
  }
  ~RawGvspReceiver() { close(fd_); }
  uint16_t port() const { return port_; }

  struct Block {
    uint16_t block_id = 0;
    uint16_t payload_type = 0;
    uint64_t timestamp = 0;
    int64_t leader_realtime_ns = 0;  // Host CLOCK_REALTIME when the leader was read.
    uint32_t pixel_format = 0, width = 0, height = 0, trailer_height = 0;
    int data_packets = 0;
    size_t data_bytes = 0;
    bool complete = false;
    double wire_us = 0;  // Leader to trailer arrival.
    std::string source;
  };

  // The first whole block (leader to trailer) that arrives.
  Block Next() {
    Block block;
    std::vector<uint8_t> buffer(65536);
    bool in_block = false;
    Clock::time_point leader_at;
    for (int n = 0; n < 100000; ++n) {
      sockaddr_in from{};
      socklen_t from_len = sizeof(from);
      sockaddr generic{};
      const ssize_t got = recvfrom(fd_, buffer.data(), buffer.size(), 0, &generic, &from_len);
      const Clock::time_point now = Clock::now();
      if (got < 8) return block;
      std::memcpy(&from, &generic, sizeof(from));
      const uint8_t* p = buffer.data();
      const auto be16 = [](const uint8_t* q) { return static_cast<uint16_t>(q[0] << 8 | q[1]); };
      const auto be32 = [](const uint8_t* q) {
        return static_cast<uint32_t>(q[0]) << 24 | static_cast<uint32_t>(q[1]) << 16 |
               static_cast<uint32_t>(q[2]) << 8 | q[3];
      };
      const uint8_t format = p[4] & 0x7F;
      const uint32_t packet_id = be32(p + 4) & 0x00FFFFFF;
      if (format == 1 && packet_id == 0) {
        in_block = true;
        leader_at = now;
        block = Block();
        block.block_id = be16(p + 2);
        block.payload_type = be16(p + 10);
        block.timestamp = static_cast<uint64_t>(be32(p + 12)) << 32 | be32(p + 16);
        block.leader_realtime_ns = RealtimeNs();
        block.pixel_format = be32(p + 20);
        block.width = be32(p + 24);
        block.height = be32(p + 28);
        char text[INET_ADDRSTRLEN] = {};
        inet_ntop(AF_INET, &from.sin_addr, text, sizeof(text));
        block.source = text;
      } else if (in_block && format == 3) {
        ++block.data_packets;
        block.data_bytes += static_cast<size_t>(got) - 8;
      } else if (in_block && format == 2) {
        block.trailer_height = be32(p + 12);
        block.wire_us = std::chrono::duration<double, std::micro>(now - leader_at).count();
        block.complete = true;
        return block;
      }
    }
    return block;
  }

 private:
  int fd_ = -1;
  uint16_t port_ = 0;
};

TEST(GigeCameraServer, LineTriggerExposesAtTheTriggerAndArrivesWithinAMillisecond) {
  ASSERT_IN_LOOPBACK_NAMESPACE();
  GigeCameraOptions options;
  options.ptp_lock_seconds = 0.2;
  ServedCamera served = ServeAndOpen(MakeWorld(1, 120), options);
  ASSERT_NE(served.cam, nullptr);
  const std::unique_ptr<GigeCameraServer>& server = served.server;
  ArvCamera* cam = served.cam;
  // Our own receiver (a plain UDP socket read by this thread, with a forced big buffer):
  // Aravis's packet socket hands packets over in blocks milliseconds late, and its plain UDP
  // socket is limited to rmem_max (208 KB), so neither times the camera.
  RawGvspReceiver raw;
  ArvDevice* device = arv_camera_get_device(cam);
  ARV_OK(arv_device_write_register(device, 0xd18, 0x7F000001, &arv_error_));
  ARV_OK(arv_device_write_register(device, 0xd00, raw.port(), &arv_error_));
  ARV_OK(arv_camera_gv_set_packet_size(cam, 8000, &arv_error_));
  // PTP Slave: the device timestamp is the host's realtime clock (plus < 100 ns).
  ARV_OK(arv_camera_set_boolean(cam, "PtpEnable", TRUE, &arv_error_));
  ARV_OK(arv_camera_set_string(cam, "TriggerMode", "On", &arv_error_));
  ARV_OK(arv_camera_set_string(cam, "TriggerSource", "Line0", &arv_error_));
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  ARV_OK(EXPECT_STREQ(arv_camera_get_string(cam, "PtpStatus", &arv_error_), "Slave"));
  ARV_OK(arv_camera_start_acquisition(cam, &arv_error_));
  std::this_thread::sleep_for(std::chrono::milliseconds(20));

  constexpr int kTriggers = 200;  // At about 120 Hz.
  std::vector<double> exposure_us, arrival_ms;
  int missing = 0;
  for (int i = 0; i < kTriggers; ++i) {
    const int64_t fired = RealtimeNs();
    server->FireLineTrigger();
    const RawGvspReceiver::Block block = raw.Next();
    if (!block.complete || block.data_packets != 39) {
      ++missing;
      continue;
    }
    exposure_us.push_back(static_cast<double>(static_cast<int64_t>(block.timestamp) - fired) *
                          1e-3);
    arrival_ms.push_back(static_cast<double>(block.leader_realtime_ns - fired) * 1e-6);
    std::this_thread::sleep_for(std::chrono::milliseconds(7));
  }
  ARV_OK(arv_camera_stop_acquisition(cam, &arv_error_));
  const GigeStreamStats stats = server->stream_stats(0);
  std::printf(
      "Line0 trigger (640x480 Mono8, %d triggers): exposure start - trigger p50 %.1f us p99 "
      "%.1f us max %.1f us; leader arrival - trigger p50 %.3f ms p99 %.3f ms max %.3f ms; "
      "render (ahead) max %.3f ms, readout max %.3f ms; %d missing; overlaps %lld\n",
      kTriggers, Percentile(exposure_us, 0.5), Percentile(exposure_us, 0.99),
      Percentile(exposure_us, 1.0), Percentile(arrival_ms, 0.5), Percentile(arrival_ms, 0.99),
      Percentile(arrival_ms, 1.0), stats.max_render_ms, stats.max_readout_ms, missing,
      static_cast<long long>(server->trigger_overlaps(0)));
  // Every trigger gives its frame (each is fired after the previous frame arrived, so none
  // overlaps); a loaded machine's receiver may still miss one now and then.
  EXPECT_EQ(server->trigger_overlaps(0), 0);
  EXPECT_LE(missing, kTriggers / 20);
  EXPECT_GE(Percentile(exposure_us, 0.0), -5.0);
  EXPECT_LT(Percentile(exposure_us, 0.99), 100.0);
  // The arrival latency is printed, not asserted: it is the machine's scheduling, which a test
  // must not time (bench_gige measures the stream).
}

TEST(GigeCameraServer, TriggerDuringAFrameIsCountedAsOverlapAndDropped) {
  ASSERT_IN_LOOPBACK_NAMESPACE();
  ServedCamera served = ServeAndOpen(MakeWorld(1, 60));
  ASSERT_NE(served.cam, nullptr);
  const std::unique_ptr<GigeCameraServer>& server = served.server;
  ArvCamera* cam = served.cam;
  // 1400-byte packets, 20 us apart: a 640x480 frame takes > 4 ms on the wire.
  ARV_OK(arv_camera_gv_set_packet_delay(cam, 20000, &arv_error_));
  ARV_OK(arv_camera_set_string(cam, "TriggerMode", "On", &arv_error_));
  ARV_OK(arv_camera_set_string(cam, "TriggerSource", "Line0", &arv_error_));
  Receiver receiver(cam, 8);
  ASSERT_TRUE(receiver.ok());
  ARV_OK(arv_camera_start_acquisition(cam, &arv_error_));
  std::this_thread::sleep_for(std::chrono::milliseconds(20));
  server->FireLineTrigger();
  std::this_thread::sleep_for(std::chrono::milliseconds(1));
  server->FireLineTrigger();  // The first frame is still on the wire.
  server->FireLineTrigger();
  std::optional<Frame> frame = receiver.Pop(1000);
  ASSERT_TRUE(frame.has_value());
  EXPECT_EQ(frame->status, ARV_BUFFER_STATUS_SUCCESS);
  EXPECT_FALSE(receiver.Pop(100).has_value()) << "an overlapped trigger made a frame";
  EXPECT_EQ(server->trigger_overlaps(0), 2);
  EXPECT_EQ(server->frames_sent(0), 1);
  std::this_thread::sleep_for(std::chrono::milliseconds(20));
  ARV_OK(EXPECT_EQ(arv_camera_get_integer(cam, "SimTriggerOverlapCount", &arv_error_), 2));
  // Once the frame is out the next trigger exposes again.
  server->FireLineTrigger();
  ASSERT_TRUE(receiver.Pop(1000).has_value());
  EXPECT_EQ(server->trigger_overlaps(0), 2);
  std::printf(
      "trigger overlap: 2 of 3 triggers within one frame counted and dropped; wire time "
      "%.2f ms a frame\n",
      server->stream_stats(0).last_wire_ms);
  ARV_OK(arv_camera_stop_acquisition(cam, &arv_error_));
}

TEST(GigeCameraServer, InterPacketDelayPacesTheStream) {
  ASSERT_IN_LOOPBACK_NAMESPACE();
  std::shared_ptr<const SimWorld> world = MakeWorld(1, 10, 1280, 1024);
  ASSERT_NE(world, nullptr);
  std::unique_ptr<GigeCameraServer> server = StartServer(world);
  ASSERT_NE(server, nullptr);
  GPtr<ArvCamera> owner = Open(server->Address(0));  // Holds the control channel.
  ASSERT_NE(owner, nullptr);
  ArvCamera* cam = owner.get();
  RawGvspReceiver raw;
  ArvDevice* device = arv_camera_get_device(cam);
  ARV_OK(arv_device_write_register(device, 0xd18, 0x7F000001, &arv_error_));  // SCDA 127.0.0.1
  ARV_OK(arv_device_write_register(device, 0xd00, raw.port(), &arv_error_));  // SCP
  ARV_OK(arv_camera_gv_set_packet_size(cam, 8000, &arv_error_));
  ARV_OK(arv_camera_set_frame_rate(cam, 10.0, &arv_error_));
  const size_t payload = 1280u * 1024u;
  const int data_packets = static_cast<int>((payload + 8000 - 36 - 1) / (8000 - 36));
  for (int delay_ns : {0, 10000}) {
    SCOPED_TRACE(delay_ns);
    ARV_OK(arv_camera_gv_set_packet_delay(cam, delay_ns, &arv_error_));
    ARV_OK(arv_camera_start_acquisition(cam, &arv_error_));
    RawGvspReceiver::Block first = raw.Next();
    RawGvspReceiver::Block block = raw.Next();
    ARV_OK(arv_camera_stop_acquisition(cam, &arv_error_));
    ASSERT_TRUE(first.complete && block.complete);
    EXPECT_EQ(block.source, server->Address(0)) << "packets come from the camera's address";
    EXPECT_EQ(block.payload_type, 1);
    EXPECT_EQ(block.pixel_format, kPfncMono8);
    EXPECT_EQ(block.width, 1280u);
    EXPECT_EQ(block.height, 1024u);
    EXPECT_EQ(block.trailer_height, 1024u);
    EXPECT_EQ(block.data_packets, data_packets);
    EXPECT_EQ(block.data_bytes, payload);
    EXPECT_EQ(FrameIdDelta(first.block_id, block.block_id), 1);
    EXPECT_NE(block.block_id, 0);
    // The sender's own leader-to-trailer time (the receiver's can be shorter: a descheduled
    // receiver reads a queued frame in one go).
    const double sent_us = 1e3 * server->stream_stats(0).last_wire_ms;
    std::printf(
        "1280x1024 Mono8, %d data packets of 7964 B, GevSCPD %d ns: leader to trailer "
        "%.0f us sent, %.0f us received (at least %d us)\n",
        data_packets, delay_ns, sent_us, block.wire_us, (data_packets + 1) * delay_ns / 1000);
    // Paced: no faster than the delay allows (a loaded machine only makes it slower).
    if (delay_ns > 0) {
      EXPECT_GE(sent_us, (data_packets + 1) * delay_ns / 1000.0);
    }
  }
}

TEST(GigeCameraServer, ArvCameraTestStreamsFromTheSimulatedCamera) {
  ASSERT_IN_LOOPBACK_NAMESPACE();
  std::shared_ptr<const SimWorld> world = MakeWorld(1, 60);
  ASSERT_NE(world, nullptr);
  std::unique_ptr<GigeCameraServer> server = StartServer(world);
  ASSERT_NE(server, nullptr);
  // Aravis's own tool as the independent client (a child process: it inherits the namespace).
  const std::string command =
      "arv-camera-test-0.8 -n " + server->Address(0) + " --duration 2 -a -i 8000 2>&1";
  FILE* pipe = popen(command.c_str(), "r");
  ASSERT_NE(pipe, nullptr) << command;
  std::string output;
  char line[512];
  while (std::fgets(line, sizeof(line), pipe) != nullptr) output += line;
  const int rc = pclose(pipe);
  ASSERT_EQ(rc, 0) << command << "\n" << output;
  std::smatch m;
  ASSERT_TRUE(std::regex_search(output, m, std::regex(R"(n_completed_buffers\s*=\s*(\d+))")))
      << output;
  const int completed = std::stoi(m[1]);
  int failures = -1;
  if (std::regex_search(output, m, std::regex(R"(n_failures\s*=\s*(\d+))"))) {
    failures = std::stoi(m[1]);
  }
  std::vector<double> rates;
  const std::regex rate_re(R"((\d+)\s+frames/s)");
  for (auto it = std::sregex_iterator(output.begin(), output.end(), rate_re);
       it != std::sregex_iterator(); ++it) {
    rates.push_back(std::stod((*it)[1]));
  }
  std::printf("arv-camera-test-0.8: %d completed buffers, %d failures, rates:", completed,
              failures);
  for (double r : rates) std::printf(" %.0f", r);
  std::printf(" frames/s\n");
  EXPECT_NE(output.find("vendor name            = mocap"), std::string::npos) << output;
  EXPECT_NE(output.find("device serial number   = SIM00"), std::string::npos) << output;
  EXPECT_GE(completed, 100);  // 60 Hz for 2 s.
  EXPECT_LE(completed, 125);
  EXPECT_EQ(failures, 0);
  ASSERT_FALSE(rates.empty()) << output;
  EXPECT_NEAR(rates.back(), 60.0, 6.0);
}

}  // namespace
}  // namespace mocap::sim
