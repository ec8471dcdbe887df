// SPDX-License-Identifier: Apache-2.0
// The simulated cameras' GigE Vision firmware: one ArvGvFakeCamera per world camera for GVCP
// (discovery, registers, heartbeat, control privilege), a sender thread per camera that
// renders the world's frames and streams them as GVSP (gvsp_sender.h) on its own schedule, and
// a firmware thread that keeps the registers the fake camera's core does not know about (PTP,
// temperature, counters) honest. The fake's own streaming never runs, except as the stall's
// way of holding its thread.
#include "firmware_sim/gige_camera.h"

#include <arpa/inet.h>
#include <ifaddrs.h>
#include <net/if.h>
#include <netinet/in.h>
#include <pthread.h>
#include <sched.h>
#include <sys/prctl.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <cstring>
#include <ctime>
#include <mutex>
#include <thread>
#include <utility>

#include <arv.h>
#include <fmt/format.h>

#include "acquisition/loopback_namespace.h"
#include "core/data_path.h"
#include "firmware_sim/gvsp_sender.h"
#include "firmware_sim/pixel_pack.h"
#include "firmware_sim/random.h"

namespace mocap::sim {
namespace {

// Registers of the fake camera's core (ArvFakeCamera) and the GigE Vision bootstrap.
constexpr uint32_t kRegMacHigh = 0x08;
constexpr uint32_t kRegMacLow = 0x0c;
constexpr uint32_t kRegVendor = 0x48;            // 32 bytes
constexpr uint32_t kRegModel = 0x68;             // 32 bytes
constexpr uint32_t kRegVersion = 0x88;           // 32 bytes
constexpr uint32_t kRegManufacturerInfo = 0xa8;  // 48 bytes
constexpr uint32_t kRegUserId = 0xe8;            // 16 bytes
constexpr uint32_t kRegWidth = 0x100;
constexpr uint32_t kRegHeight = 0x104;
constexpr uint32_t kRegBinningH = 0x108;
constexpr uint32_t kRegBinningV = 0x10c;
constexpr uint32_t kRegSensorHeight = 0x118;
constexpr uint32_t kRegSensorWidth = 0x11c;
constexpr uint32_t kRegExposureUs = 0x120;
constexpr uint32_t kRegFakeAcquisition = 0x124;  // The core's: stays 0 (1 only to hold a stall).
constexpr uint32_t kRegPixelFormat = 0x128;
constexpr uint32_t kRegAcquisitionMode = 0x12c;
constexpr uint32_t kRegOffsetX = 0x130;
constexpr uint32_t kRegOffsetY = 0x134;
constexpr uint32_t kRegFakeFramePeriodUs = 0x138;  // The core's: 1000 (a stall holds in 1 ms).
constexpr uint32_t kRegFakeTriggerMode = 0x300;    // The core's: stays 0 (free run).
constexpr uint32_t kRegTriggerSoftwarePending = 0x30c;
constexpr uint32_t kRegStreamHostPort = 0xd00;     // SCP: low 16 bits.
constexpr uint32_t kRegStreamPacketSize = 0xd04;   // SCPS: low 16 bits.
constexpr uint32_t kRegStreamPacketDelay = 0xd08;  // SCPD: ticks of 1 ns.
constexpr uint32_t kRegStreamDestination = 0xd18;  // SCDA.
constexpr uint32_t kRegControlPrivilege = 0xa00;
// The simulated firmware's own registers (data/genicam/mocap_sim_camera.xml).
constexpr uint32_t kRegGainCentiDb = 0x1010;
constexpr uint32_t kRegTemperatureMilliC = 0x1020;
// AcquisitionStart writes 1, AcquisitionStop 0; the sender acknowledges a start with 2, so a
// stop and start between two of its looks still restarts the acquisition.
constexpr uint32_t kRegAcquisition = 0x1030;
constexpr uint32_t kAcquisitionStarted = 2;
constexpr uint32_t kRegTriggerMode = 0x1034;
constexpr uint32_t kRegFramePeriodUs = 0x1038;
constexpr uint32_t kRegTriggerSource = 0x1044;  // 0 Software, 1 Line0.
constexpr uint32_t kRegTriggerSoftware = 0x1048;
constexpr uint32_t kRegLineMode = 0x1060;  // + 4 * line
constexpr uint32_t kRegPtpEnable = 0x1100;
constexpr uint32_t kRegPtpStatus = 0x1104;
constexpr uint32_t kRegPtpLatch = 0x1108;
constexpr uint32_t kRegPtpOffsetHigh = 0x1110;  // 8-byte signed, big-endian.
constexpr uint32_t kRegPtpOffsetLow = 0x1114;
constexpr uint32_t kRegTestPattern = 0x1200;
constexpr uint32_t kRegPtpNoMaster = 0x1204;
constexpr uint32_t kRegFrameCount = 0x1208;
constexpr uint32_t kRegWorldFrame = 0x120c;
constexpr uint32_t kRegTriggerOverlaps = 0x1210;
constexpr uint32_t kRegFramesSkipped = 0x1214;
constexpr uint32_t kRegFirmwareVersion = 0x1400;  // 32 bytes

constexpr uint32_t kTriggerSourceSoftware = 0;
constexpr uint32_t kTriggerSourceLine0 = 1;

// IEEE 1588 port states (PtpStatus values).
constexpr uint32_t kPtpInitializing = 1;
constexpr uint32_t kPtpDisabled = 3;
constexpr uint32_t kPtpListening = 4;
constexpr uint32_t kPtpUncalibrated = 8;
constexpr uint32_t kPtpSlave = 9;

constexpr uint16_t kGvcpPort = 3956;
constexpr char kGenicamFile[] = "genicam/mocap_sim_camera.xml";
constexpr char kVendor[] = "mocap";
constexpr char kModel[] = "firmware_sim CMV2000";
constexpr char kFirmwareVersion[] = "firmware_sim 1.0";
// The reference exposure of a world rendered without motion blur (exposure_us = 0).
constexpr double kDefaultReferenceExposureUs = 500.0;
// The device clock of a camera without PTP had been running this long when the server started
// (so that a negative clock offset still gives a positive timestamp).
constexpr int64_t kDeviceClockBootNs = 1'000'000'000;
// How long the fake camera's thread may take to reach our stall hold (its idle poll is 100 ms).
constexpr auto kStallHoldTimeout = std::chrono::milliseconds(500);
// How often an idle sender looks at its registers (AcquisitionStart, mode changes).
constexpr int64_t kIdlePollNs = 2'000'000;
// A free-run sender sleeps in slices no longer than this, so AcquisitionStop and shutdown are
// seen within it even at 1 Hz.
constexpr int64_t kMaxSleepSliceNs = 10'000'000;
// Register ranges that Unplug keeps and Replug restores (begin, end): the feature registers,
// not the controller, stream channel or acquisition state.
constexpr std::array<std::pair<uint32_t, uint32_t>, 6> kSnapshotRanges = {{
    {kRegUserId, kRegUserId + 16},
    {kRegWidth, kRegFakeFramePeriodUs + 4},
    {0x300, 0x30c},  // TriggerActivation (0x308).
    {0x938, 0x93c},  // Heartbeat timeout.
    {0xd04, 0xd0c},  // Stream packet size and delay.
    {0x1000, 0x1300},
}};

// CLOCK_MONOTONIC (= std::chrono::steady_clock on Linux), the clock frames are scheduled on.
int64_t SteadyNs() {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
}

int64_t RealtimeNs() {
  timespec ts{};
  clock_gettime(CLOCK_REALTIME, &ts);
  return static_cast<int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
}

void SleepUntilSteady(int64_t target_ns) {
  timespec ts{};
  ts.tv_sec = static_cast<time_t>(target_ns / 1'000'000'000);
  ts.tv_nsec = static_cast<long>(target_ns % 1'000'000'000);
  while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, nullptr) == EINTR) {
  }
}

uint32_t Reg(ArvFakeCamera* fake, uint32_t address) {
  guint32 value = 0;
  arv_fake_camera_read_register(fake, address, &value);
  return value;
}

void SetReg(ArvFakeCamera* fake, uint32_t address, uint32_t value) {
  arv_fake_camera_write_register(fake, address, value);
}

// A zero-padded string register of `size` bytes (the last byte stays 0).
void SetString(ArvFakeCamera* fake, uint32_t address, size_t size, const std::string& text) {
  std::vector<char> bytes(size, '\0');
  std::memcpy(bytes.data(), text.data(), std::min(text.size(), size - 1));
  arv_fake_camera_write_memory(fake, address, static_cast<guint32>(size), bytes.data());
}

// The addresses of the loopback interfaces (getifaddrs).
std::vector<std::string> LoopbackAddresses() {
  std::vector<std::string> out;
  ifaddrs* list = nullptr;
  if (getifaddrs(&list) != 0) return out;
  for (ifaddrs* a = list; a != nullptr; a = a->ifa_next) {
    if (a->ifa_addr == nullptr || a->ifa_addr->sa_family != AF_INET) continue;
    if ((a->ifa_flags & IFF_LOOPBACK) == 0 || (a->ifa_flags & IFF_UP) == 0) continue;
    char text[INET_ADDRSTRLEN] = {};
    sockaddr_in in{};
    std::memcpy(&in, a->ifa_addr, sizeof(in));
    inet_ntop(AF_INET, &in.sin_addr, text, sizeof(text));
    out.emplace_back(text);
  }
  freeifaddrs(list);
  return out;
}

// Ok when UDP port 3956 on `address` is free (the fake camera reports success even when its
// GVCP bind failed, so we find out first).
Status ProbeGvcpPort(const std::string& address) {
  const int fd = socket(AF_INET, SOCK_DGRAM | SOCK_CLOEXEC, 0);
  if (fd < 0) return Status::Error("gige camera " + address + ": socket: " + std::strerror(errno));
  sockaddr_in in{};
  in.sin_family = AF_INET;
  in.sin_port = htons(kGvcpPort);
  inet_pton(AF_INET, address.c_str(), &in.sin_addr);
  sockaddr generic{};
  std::memcpy(&generic, &in, sizeof(in));
  const int rc = bind(fd, &generic, sizeof(in));
  const int error = errno;
  close(fd);
  if (rc != 0) {
    return Status::Error(fmt::format(
        "gige camera {}: UDP port {} is {} (another GigE Vision camera or server on this "
        "address?)",
        address, kGvcpPort, error == EADDRINUSE ? "in use" : std::strerror(error)));
  }
  return Status::Ok();
}

struct GObjectUnref {
  void operator()(gpointer object) const {
    if (object != nullptr) g_object_unref(object);
  }
};
using GvFakeCameraPtr = std::unique_ptr<ArvGvFakeCamera, GObjectUnref>;

// The registers one frame is produced with, read at once (under the camera's mutex).
struct FrameSetup {
  bool run = false;      // Device present, not stalled, AcquisitionStart and a controller.
  bool restart = false;  // AcquisitionStart written since the sender last acknowledged one.
  bool trigger_mode = false;
  uint32_t trigger_source = kTriggerSourceSoftware;
  bool software_trigger = false;  // TriggerSoftware was written (and is now consumed).
  int64_t period_ns = 0;
  int width = 0, height = 0;
  uint32_t pixel_format = 0;
  int offset_x = 0, offset_y = 0;
  int binning_h = 1, binning_v = 1;
  uint32_t exposure_us = 0;
  double gain_db = 0;
  bool test_pattern = false;
  GvspLink link;
};

}  // namespace

Status GigeCameraOptions::Check() const {
  if (num_cameras < 0) {
    return Status::Error(
        fmt::format("gige cameras: num_cameras must be >= 0, got {}", num_cameras));
  }
  if (first_address < 1 || first_address > 253) {
    return Status::Error(
        fmt::format("gige cameras: first_address must be in 1..253, got {}", first_address));
  }
  if (serial_prefix.empty() || serial_prefix.size() > 10) {
    return Status::Error("gige cameras: serial_prefix must have 1..10 characters, got '" +
                         serial_prefix + "'");
  }
  if (!(trigger_poll_hz >= 10 && trigger_poll_hz <= 20000)) {
    return Status::Error(fmt::format("gige cameras: trigger_poll_hz must be in [10, 20000], got {}",
                                     trigger_poll_hz));
  }
  if (!(ptp_lock_seconds > 0 && ptp_lock_seconds <= 600)) {
    return Status::Error(fmt::format("gige cameras: ptp_lock_seconds must be in (0, 600], got {}",
                                     ptp_lock_seconds));
  }
  return Status::Ok();
}

struct GigeCameraServer::Impl {
  // Line0 pulses fired since the server started (the simulated sync unit's frame counter).
  std::atomic<int64_t> line_pulses{0};
  struct Camera {
    Impl* server = nullptr;
    int index = 0;
    std::string address, serial, user_id, mac_text;
    uint64_t mac = 0;
    int sensor_width = 0, sensor_height = 0;

    // Guards `gv` / `fake` against Unplug and Replug (sender, firmware thread, faults).
    std::mutex mutex;
    GvFakeCameraPtr gv;
    ArvFakeCamera* fake = nullptr;  // Owned by gv.
    std::vector<uint8_t> snapshot;  // Registers kept over an Unplug.
    // Stops a frame between packets: stalled or unplugged (written under `mutex`).
    std::atomic<bool> halt{false};

    // Stall: the fake camera's only thread is held in its fill callback (HoldCallback), which
    // it calls once we make it "stream" (0x124 = 1); its streaming sends nothing
    // (gvsp-lost-ratio 1).
    std::mutex stall_mutex;
    std::condition_variable stall_cv;
    bool stalled = false;
    bool held = false;        // The fake's thread is in HoldCallback.
    bool releasing = false;   // Unplug or shutdown: let a held callback go.
    bool forced_ccp = false;  // The stall set CCP (the fake streams only with a controller).

    // Triggers (FireLineTrigger and the sender).
    std::mutex trigger_mutex;
    std::condition_variable trigger_cv;
    bool armed_line = false;  // Streaming in TriggerMode On with TriggerSource Line0.
    bool busy = false;        // A triggered frame is being produced (exposure to trailer).
    bool line_pending = false;
    int64_t line_trigger_ns = 0;

    // PTP as the firmware thread sees it (read by the sender too).
    std::atomic<int64_t> ptp_enabled_at_ns{-1};  // Steady clock; -1: disabled.
    std::atomic<bool> ptp_no_master{false};
    double ptp_initial_offset_ns = 0;  // Signed, from the seed.
    double ptp_phase = 0;
    double temperature_phase = 0;

    // Packet loss: the probability and a reseed request (generation) for the sender's RNG.
    std::atomic<double> packet_loss{0.0};
    std::atomic<uint64_t> loss_generation{0};
    uint64_t loss_seed = 0;

    // Frame state: touched only by the sender thread.
    std::thread sender;
    GvspSender gvsp;
    uint64_t loss_generation_seen = 0;
    int64_t stream_frames = 0;      // Frames of the current acquisition (world frame index).
    std::vector<uint8_t> rendered;  // The sensor's Mono8 image of world frame rendered_k.
    int64_t rendered_k = -1;
    std::vector<uint8_t> payload;
    std::vector<uint16_t> row;
    std::vector<uint16_t> lut;
    double lut_scale = -1;
    int lut_bits = 0, lut_count = 0;
    int64_t overlaps_at_start = 0, skipped_at_start = 0;

    std::atomic<int64_t> frames_sent{0};
    std::atomic<int64_t> frames_skipped{0};
    std::atomic<int64_t> trigger_overlaps{0};
    // The index of the pending Line0 pulse (the sync unit's count: every camera's frame of
    // pulse p is world frame p and block p + 1, whenever its acquisition started). Guarded by
    // trigger_mutex.
    int64_t line_pulse = 0;
    std::atomic<int64_t> packets_sent{0};
    std::atomic<int64_t> packets_dropped{0};
    std::atomic<int64_t> send_errors{0};
    std::atomic<int64_t> max_render_ns{0};
    std::atomic<int64_t> last_readout_ns{0};
    std::atomic<int64_t> max_readout_ns{0};
    std::atomic<int64_t> last_wire_ns{0};
  };

  std::shared_ptr<const SimWorld> world;
  GigeCameraOptions options;
  std::string genicam_path;
  double reference_exposure_us = kDefaultReferenceExposureUs;
  int64_t start_steady_ns = 0;
  std::vector<std::unique_ptr<Camera>> cameras;

  std::thread firmware;
  std::mutex firmware_mutex;
  std::condition_variable firmware_cv;
  bool stop = false;
  std::atomic<bool> stopping{false};

  ~Impl() { Shutdown(); }

  void Shutdown() {
    stopping = true;
    for (auto& cam : cameras) {
      { std::lock_guard<std::mutex> lock(cam->trigger_mutex); }
      cam->trigger_cv.notify_all();
      cam->halt = true;
    }
    for (auto& cam : cameras) {
      if (cam->sender.joinable()) cam->sender.join();
    }
    {
      std::lock_guard<std::mutex> lock(firmware_mutex);
      stop = true;
    }
    firmware_cv.notify_all();
    if (firmware.joinable()) firmware.join();
    for (auto& cam : cameras) {
      std::lock_guard<std::mutex> lock(cam->mutex);
      DestroyDevice(*cam);
    }
  }

  // ---- Devices -----------------------------------------------------------------------------

  Status CreateDevice(Camera& cam) {
    if (Status s = ProbeGvcpPort(cam.address); !s.ok()) return s;
    GvFakeCameraPtr gv(
        arv_gv_fake_camera_new_full(cam.address.c_str(), cam.serial.c_str(), genicam_path.c_str()));
    if (gv == nullptr || !arv_gv_fake_camera_is_running(gv.get())) {
      return Status::Error("gige camera " + cam.address + ": the GigE Vision server did not start");
    }
    ArvFakeCamera* fake = arv_gv_fake_camera_get_fake_camera(gv.get());
    if (fake == nullptr) {
      return Status::Error("gige camera " + cam.address + ": no fake camera");
    }
    // The fake camera never streams: everything it would send is dropped, and its acquisition
    // register stays 0 (our AcquisitionStart is 0x1030) except to hold a stall.
    g_object_set(gv.get(), "gvsp-lost-ratio", 1.0, nullptr);
    SetReg(fake, kRegMacHigh, static_cast<uint32_t>(cam.mac >> 32));
    SetReg(fake, kRegMacLow, static_cast<uint32_t>(cam.mac & 0xFFFFFFFFu));
    SetString(fake, kRegVendor, 32, kVendor);
    SetString(fake, kRegModel, 32, kModel);
    SetString(fake, kRegVersion, 32, "1.0");
    SetString(fake, kRegManufacturerInfo, 48, "simulated camera (mocap firmware_sim)");
    SetString(fake, kRegFirmwareVersion, 32, kFirmwareVersion);
    SetReg(fake, kRegSensorWidth, static_cast<uint32_t>(cam.sensor_width));
    SetReg(fake, kRegSensorHeight, static_cast<uint32_t>(cam.sensor_height));
    if (!cam.snapshot.empty()) {
      RestoreSnapshot(cam, fake);
    } else {
      SetString(fake, kRegUserId, 16, cam.user_id);
      SetReg(fake, kRegWidth, static_cast<uint32_t>(cam.sensor_width));
      SetReg(fake, kRegHeight, static_cast<uint32_t>(cam.sensor_height));
      SetReg(fake, kRegOffsetX, 0);
      SetReg(fake, kRegOffsetY, 0);
      SetReg(fake, kRegBinningH, 1);
      SetReg(fake, kRegBinningV, 1);
      SetReg(fake, kRegPixelFormat, kPfncMono8);
      SetReg(fake, kRegAcquisitionMode, 1);
      SetReg(fake, kRegFramePeriodUs,
             static_cast<uint32_t>(std::max(1.0, std::floor(1e6 / world->fps()))));
      SetReg(fake, kRegExposureUs, static_cast<uint32_t>(std::lround(reference_exposure_us)));
      SetReg(fake, kRegGainCentiDb, 0);
      SetReg(fake, kRegTriggerMode, 0);
      SetReg(fake, kRegTriggerSource, kTriggerSourceSoftware);
      SetReg(fake, kRegLineMode + 4, 1);  // Line1: the strobe output.
      SetReg(fake, kRegPtpEnable, 0);
      SetReg(fake, kRegTestPattern, 0);
      SetReg(fake, kRegPtpNoMaster, cam.ptp_no_master.load() ? 1 : 0);
    }
    SetReg(fake, kRegFakeAcquisition, 0);
    SetReg(fake, kRegFakeFramePeriodUs, 1000);
    SetReg(fake, kRegFakeTriggerMode, 0);
    SetReg(fake, kRegTriggerSoftwarePending, 0);
    SetReg(fake, kRegAcquisition, 0);
    SetReg(fake, kRegTriggerSoftware, 0);
    SetReg(fake, kRegPtpLatch, 0);
    SetReg(fake, kRegFrameCount, 0);
    SetReg(fake, kRegWorldFrame, 0);
    SetReg(fake, kRegTriggerOverlaps, 0);
    SetReg(fake, kRegFramesSkipped, 0);
    cam.ptp_enabled_at_ns = -1;
    UpdateFirmwareRegisters(cam, fake, SteadyNs());
    cam.fake = fake;
    cam.gv = std::move(gv);
    arv_fake_camera_set_fill_pattern(fake, &Impl::HoldCallback, &cam);
    cam.halt = false;
    return Status::Ok();
  }

  // Caller holds cam.mutex.
  void DestroyDevice(Camera& cam) {
    cam.halt = true;
    if (cam.gv == nullptr) return;
    {
      std::lock_guard<std::mutex> lock(cam.stall_mutex);
      cam.releasing = true;
      cam.stalled = false;
      cam.forced_ccp = false;
    }
    cam.stall_cv.notify_all();
    cam.gv.reset();  // Joins the fake camera's thread.
    cam.fake = nullptr;
    std::lock_guard<std::mutex> lock(cam.stall_mutex);
    cam.releasing = false;
    cam.held = false;
  }

  void TakeSnapshot(Camera& cam) {
    cam.snapshot.assign(0x1300, 0);
    for (const auto& [begin, end] : kSnapshotRanges) {
      arv_fake_camera_read_memory(cam.fake, begin, end - begin, cam.snapshot.data() + begin);
    }
  }

  void RestoreSnapshot(Camera& cam, ArvFakeCamera* fake) {
    for (const auto& [begin, end] : kSnapshotRanges) {
      arv_fake_camera_write_memory(fake, begin, end - begin, cam.snapshot.data() + begin);
    }
  }

  // ---- Stall -------------------------------------------------------------------------------

  // The fake camera's fill callback, called in its only thread, and only while a stall makes
  // it stream: holds the thread (no GVCP answers) until the stall ends.
  static void HoldCallback(ArvBuffer* /*buffer*/, void* data, guint32 /*exposure_us*/,
                           guint32 /*gain*/, ArvPixelFormat /*pixel_format*/) {
    auto* cam = static_cast<Camera*>(data);
    std::unique_lock<std::mutex> lock(cam->stall_mutex);
    if (!cam->stalled || cam->releasing) return;
    cam->held = true;
    cam->stall_cv.notify_all();
    cam->stall_cv.wait(lock, [cam] { return !cam->stalled || cam->releasing; });
    cam->held = false;
  }

  void Stall(Camera& cam) {
    {
      std::lock_guard<std::mutex> lock(cam.mutex);
      cam.halt = true;
      if (cam.fake == nullptr) return;  // Unplugged: already silent.
      std::lock_guard<std::mutex> stall_lock(cam.stall_mutex);
      if (cam.stalled) return;
      cam.stalled = true;
      if (Reg(cam.fake, kRegControlPrivilege) == 0) {
        SetReg(cam.fake, kRegControlPrivilege, 2);
        cam.forced_ccp = true;
      }
      SetReg(cam.fake, kRegFakeAcquisition, 1);
    }
    // Return once the fake's thread is held (its idle poll wakes it within 100 ms).
    std::unique_lock<std::mutex> stall_lock(cam.stall_mutex);
    cam.stall_cv.wait_for(stall_lock, kStallHoldTimeout,
                          [&cam] { return cam.held || !cam.stalled || cam.releasing; });
  }

  void Release(Camera& cam) {
    std::lock_guard<std::mutex> lock(cam.mutex);
    {
      std::lock_guard<std::mutex> stall_lock(cam.stall_mutex);
      if (!cam.stalled) return;
      // The fake's thread is held (or not yet there): stop its "stream" before it goes on.
      if (cam.fake != nullptr) {
        SetReg(cam.fake, kRegFakeAcquisition, 0);
        if (cam.forced_ccp) SetReg(cam.fake, kRegControlPrivilege, 0);
      }
      cam.forced_ccp = false;
      cam.stalled = false;
    }
    cam.stall_cv.notify_all();
    cam.halt = cam.gv == nullptr;
  }

  // ---- Firmware thread ---------------------------------------------------------------------

  struct PtpSample {
    uint32_t status = kPtpDisabled;
    int64_t offset_ns = 0;
  };

  // The camera's PTP port at steady time `now_ns`: Initializing for the first tenth of
  // ptp_lock_seconds, Listening until 0.4 of it (for ever without a master), Uncalibrated
  // while the servo pulls the offset from its first microseconds down to ~40 ns, then Slave
  // with tens of nanoseconds of wander.
  PtpSample PtpAt(const Camera& cam, int64_t now_ns) const {
    PtpSample out;
    const int64_t since = cam.ptp_enabled_at_ns.load();
    if (since < 0) return out;
    const double lock_s = options.ptp_lock_seconds;
    const double t = static_cast<double>(now_ns - since) * 1e-9;
    if (t < 0.1 * lock_s) {
      out.status = kPtpInitializing;
      return out;
    }
    if (t < 0.4 * lock_s || cam.ptp_no_master.load()) {
      out.status = kPtpListening;
      return out;
    }
    out.status = t < lock_s ? kPtpUncalibrated : kPtpSlave;
    const double a = std::abs(cam.ptp_initial_offset_ns);
    const double tau = 0.6 * lock_s / std::log(a / 40.0);
    const double servo = cam.ptp_initial_offset_ns * std::exp(-(t - 0.4 * lock_s) / tau);
    const double wander = 8.0 * std::sin(2 * M_PI * (t / 0.37 + cam.ptp_phase)) +
                          5.0 * std::sin(2 * M_PI * (t / 0.089 + 2 * cam.ptp_phase));
    out.offset_ns = std::llround(servo + wander);
    return out;
  }

  // Keeps the registers the core does not know about current (caller holds cam.mutex or owns
  // the camera exclusively).
  void UpdateFirmwareRegisters(Camera& cam, ArvFakeCamera* fake, int64_t now_ns) {
    const bool ptp_on = Reg(fake, kRegPtpEnable) != 0;
    if (ptp_on && cam.ptp_enabled_at_ns.load() < 0) cam.ptp_enabled_at_ns = now_ns;
    if (!ptp_on) cam.ptp_enabled_at_ns = -1;
    cam.ptp_no_master = Reg(fake, kRegPtpNoMaster) != 0;
    const PtpSample ptp = PtpAt(cam, now_ns);
    SetReg(fake, kRegPtpStatus, ptp.status);
    const auto offset = static_cast<uint64_t>(ptp.offset_ns);
    SetReg(fake, kRegPtpOffsetHigh, static_cast<uint32_t>(offset >> 32));
    SetReg(fake, kRegPtpOffsetLow, static_cast<uint32_t>(offset & 0xFFFFFFFFu));
    if (Reg(fake, kRegPtpLatch) != 0) SetReg(fake, kRegPtpLatch, 0);
    // A sensor board at 41-46 C, drifting over minutes.
    const double t = static_cast<double>(now_ns - start_steady_ns) * 1e-9;
    const double celsius = 43.5 + 2.0 * std::sin(2 * M_PI * (t / 900.0 + cam.temperature_phase)) +
                           0.4 * std::sin(2 * M_PI * (t / 97.0 + 2 * cam.temperature_phase));
    SetReg(fake, kRegTemperatureMilliC, static_cast<uint32_t>(std::lround(celsius * 1000.0)));
    SetReg(fake, kRegTriggerOverlaps,
           static_cast<uint32_t>(cam.trigger_overlaps.load() - cam.overlaps_at_start));
    SetReg(fake, kRegFramesSkipped,
           static_cast<uint32_t>(cam.frames_skipped.load() - cam.skipped_at_start));
  }

  void FirmwareLoop() {
    std::unique_lock<std::mutex> lock(firmware_mutex);
    while (!stop) {
      lock.unlock();
      const int64_t now = SteadyNs();
      for (auto& cam : cameras) {
        std::lock_guard<std::mutex> cam_lock(cam->mutex);
        ArvFakeCamera* fake = cam->fake;
        if (fake == nullptr) continue;
        UpdateFirmwareRegisters(*cam, fake, now);
        // A controller that went away (heartbeat timeout) leaves the stream on: stop it, as a
        // camera does when it loses its controller.
        if (Reg(fake, kRegControlPrivilege) == 0 && Reg(fake, kRegAcquisition) != 0) {
          SetReg(fake, kRegAcquisition, 0);
        }
      }
      lock.lock();
      firmware_cv.wait_for(lock, std::chrono::milliseconds(5), [this] { return stop; });
    }
  }

  // ---- Sender thread -----------------------------------------------------------------------

  // Reads the registers a frame depends on (and consumes a TriggerSoftware write).
  FrameSetup ReadSetup(Camera& cam) {
    FrameSetup s;
    std::lock_guard<std::mutex> lock(cam.mutex);
    ArvFakeCamera* fake = cam.fake;
    if (fake == nullptr || cam.halt.load()) return s;
    if (Reg(fake, kRegTriggerSoftware) != 0) {
      SetReg(fake, kRegTriggerSoftware, 0);
      s.software_trigger = true;
    }
    const uint32_t acquisition = Reg(fake, kRegAcquisition);
    s.run = acquisition != 0 && Reg(fake, kRegControlPrivilege) != 0;
    if (!s.run) return s;
    if (acquisition != kAcquisitionStarted) {
      s.restart = true;
      SetReg(fake, kRegAcquisition, kAcquisitionStarted);
    }
    s.trigger_mode = Reg(fake, kRegTriggerMode) == 1;
    s.trigger_source = Reg(fake, kRegTriggerSource);
    s.period_ns =
        1000 * static_cast<int64_t>(std::max<uint32_t>(Reg(fake, kRegFramePeriodUs), 100));
    s.width = static_cast<int>(Reg(fake, kRegWidth));
    s.height = static_cast<int>(Reg(fake, kRegHeight));
    s.pixel_format = Reg(fake, kRegPixelFormat);
    s.offset_x = static_cast<int>(Reg(fake, kRegOffsetX));
    s.offset_y = static_cast<int>(Reg(fake, kRegOffsetY));
    s.binning_h = std::clamp(static_cast<int>(Reg(fake, kRegBinningH)), 1, 2);
    s.binning_v = std::clamp(static_cast<int>(Reg(fake, kRegBinningV)), 1, 2);
    s.exposure_us = Reg(fake, kRegExposureUs);
    s.gain_db = static_cast<double>(Reg(fake, kRegGainCentiDb)) / 100.0;
    s.test_pattern = Reg(fake, kRegTestPattern) == 1;
    s.link.destination_ipv4 = Reg(fake, kRegStreamDestination);
    s.link.destination_port = static_cast<uint16_t>(Reg(fake, kRegStreamHostPort) & 0xFFFF);
    s.link.packet_size = static_cast<int>(Reg(fake, kRegStreamPacketSize) & 0xFFFF);
    s.link.packet_delay_ns = Reg(fake, kRegStreamPacketDelay);
    s.link.loss_probability = cam.packet_loss.load();
    return s;
  }

  void SetArmed(Camera& cam, bool armed) {
    std::lock_guard<std::mutex> lock(cam.trigger_mutex);
    cam.armed_line = armed;
    if (!armed) cam.line_pending = false;
  }

  // Waits up to `timeout_ns` for a line trigger (or shutdown).
  void WaitForTrigger(Camera& cam, int64_t timeout_ns) {
    std::unique_lock<std::mutex> lock(cam.trigger_mutex);
    cam.trigger_cv.wait_for(lock, std::chrono::nanoseconds(timeout_ns),
                            [&] { return cam.line_pending || stopping.load(); });
  }

  void SenderLoop(Camera& cam) {
    prctl(PR_SET_TIMERSLACK, 1UL, 0UL, 0UL, 0UL);  // Wake-ups to the microsecond, not 50 µs.
    // A sensor's timing is hard real time: with the privilege (root, as the namespace needs),
    // the lowest real-time priority keeps a busy 2-core host from waking us a period late.
    // Without it, the normal scheduler (and, under load, skipped frames, counted). The scene
    // is rendered ahead at normal priority, so that it never starves the receivers.
    sched_param param{};
    param.sched_priority = 1;
    const bool real_time = pthread_setschedparam(pthread_self(), SCHED_FIFO, &param) == 0;
    // The renderer's first call on a thread builds its scratch (~15 ms): do it before any
    // deadline.
    EnsureRendered(cam, 0);
    cam.max_render_ns = 0;
    bool streaming = false, was_trigger_mode = false;
    int64_t next_deadline_ns = 0;
    const int64_t software_poll_ns = static_cast<int64_t>(1e9 / options.trigger_poll_hz);
    while (!stopping.load()) {
      const FrameSetup setup = ReadSetup(cam);
      if (!setup.run) {
        if (streaming) {
          streaming = false;
          SetArmed(cam, false);
        }
        WaitForTrigger(cam, kIdlePollNs);
        continue;
      }
      if (!streaming || setup.restart || setup.trigger_mode != was_trigger_mode) {
        if (!streaming || setup.restart) {
          cam.stream_frames = 0;
          cam.overlaps_at_start = cam.trigger_overlaps.load();
          cam.skipped_at_start = cam.frames_skipped.load();
        }
        streaming = true;
        was_trigger_mode = setup.trigger_mode;
        next_deadline_ns = 0;
        SetArmed(cam, setup.trigger_mode && setup.trigger_source == kTriggerSourceLine0);
      }
      // The scene of the next frame depends only on its world frame: render it ahead (the
      // sensor's exposure is then just the crop, scale and pack at the deadline or trigger).
      const int64_t next_k = cam.stream_frames % world->num_frames();
      if (!setup.test_pattern && cam.rendered_k != next_k) {
        if (real_time) SetRealTime(false);
        EnsureRendered(cam, next_k);
        if (real_time) SetRealTime(true);
      }
      if (!setup.trigger_mode) {
        // Free run: exposures start at the multiples of the period on CLOCK_MONOTONIC (the
        // same instants for every camera at the same rate).
        const int64_t period = setup.period_ns;
        const int64_t now = SteadyNs();
        if (next_deadline_ns == 0) next_deadline_ns = (now / period + 1) * period;
        if (now < next_deadline_ns) {
          SleepUntilSteady(std::min(next_deadline_ns, now + kMaxSleepSliceNs));
          continue;  // Re-read the registers at the deadline (or the slice end).
        }
        const int64_t missed = (now - next_deadline_ns) / period;
        if (missed > 0) Skip(cam, missed);
        next_deadline_ns += missed * period;
        Produce(cam, setup, next_deadline_ns);
        next_deadline_ns += period;
        continue;
      }
      // Trigger mode.
      SetArmed(cam, setup.trigger_source == kTriggerSourceLine0);
      int64_t trigger_ns = -1;
      int64_t pulse = -1;
      {
        std::lock_guard<std::mutex> lock(cam.trigger_mutex);
        if (cam.line_pending && setup.trigger_source == kTriggerSourceLine0) {
          trigger_ns = cam.line_trigger_ns;
          pulse = cam.line_pulse;
          cam.line_pending = false;
        } else if (setup.software_trigger && setup.trigger_source == kTriggerSourceSoftware) {
          trigger_ns = SteadyNs();
        }
        if (trigger_ns >= 0) cam.busy = true;
      }
      if (trigger_ns < 0) {
        WaitForTrigger(
            cam, setup.trigger_source == kTriggerSourceSoftware ? software_poll_ns : kIdlePollNs);
        continue;
      }
      // A Line0 frame is the frame of its pulse: every camera on the line shows the same world
      // instant for it, and a pulse this sensor missed (overlap) leaves its gap in the ids.
      if (pulse >= 0) cam.stream_frames = pulse;
      Produce(cam, setup, trigger_ns);
      {
        std::lock_guard<std::mutex> lock(cam.trigger_mutex);
        cam.busy = false;
      }
      // A TriggerSoftware written while the frame was produced overlapped it.
      if (setup.trigger_source == kTriggerSourceSoftware) {
        std::lock_guard<std::mutex> lock(cam.mutex);
        if (cam.fake != nullptr && Reg(cam.fake, kRegTriggerSoftware) != 0) {
          SetReg(cam.fake, kRegTriggerSoftware, 0);
          cam.trigger_overlaps.fetch_add(1);
        }
      }
    }
  }

  static void SetRealTime(bool on) {
    sched_param param{};
    param.sched_priority = on ? 1 : 0;
    pthread_setschedparam(pthread_self(), on ? SCHED_FIFO : SCHED_OTHER, &param);
  }

  // Free-run deadlines the sender could not meet: the sensor exposed them but they are not
  // read out; their block ids are used up, so the client sees the gap.
  void Skip(Camera& cam, int64_t frames) {
    cam.stream_frames += frames;
    cam.frames_skipped.fetch_add(frames);
  }

  // Rebuilds the map from a sum of `count` rendered Mono8 pixels to the output value at `bits`
  // significant bits, scaled by `scale` and clipped at full scale.
  static void UpdateLut(Camera& cam, double scale, int bits, int count) {
    if (scale == cam.lut_scale && bits == cam.lut_bits && count == cam.lut_count) return;
    cam.lut_scale = scale;
    cam.lut_bits = bits;
    cam.lut_count = count;
    const double full = static_cast<double>((1 << bits) - 1);
    const double factor = scale * static_cast<double>(1 << (bits - 8)) / count;
    cam.lut.resize(static_cast<size_t>(255 * count + 1));
    for (size_t sum = 0; sum < cam.lut.size(); ++sum) {
      const double v = std::min(full, std::round(static_cast<double>(sum) * factor));
      cam.lut[sum] = static_cast<uint16_t>(v);
    }
  }

  void EnsureRendered(Camera& cam, int64_t k) {
    if (cam.rendered_k == k) return;
    const int64_t start = SteadyNs();
    world->Render(cam.index, k, cam.rendered.data(), cam.sensor_width, nullptr);
    cam.rendered_k = k;
    const int64_t took = SteadyNs() - start;
    if (took > cam.max_render_ns.load()) cam.max_render_ns = took;
  }

  // Exposes, reads out and sends one frame whose exposure started at steady time
  // `exposure_ns`.
  void Produce(Camera& cam, const FrameSetup& setup, int64_t exposure_ns) {
    const int64_t count = cam.stream_frames;
    // The block id numbers the acquisition's frames: frame n (world frame n) is block n + 1,
    // wrapping 65535 -> 1 (0 is not a block id), so a client reads frame n as n.
    const auto block_id = static_cast<uint16_t>(count % 65535 + 1);
    const int64_t k = count % world->num_frames();
    cam.stream_frames = count + 1;
    const int width = setup.width, height = setup.height;
    const size_t payload = static_cast<size_t>(std::max(width, 0)) *
                           static_cast<size_t>(std::max(height, 0)) *
                           ((setup.pixel_format >> 16) & 0xFF) / 8;
    if (payload > cam.payload.size()) {
      // Geometry beyond the sensor (a raw register write): nothing to read out.
      cam.send_errors.fetch_add(1);
      return;
    }
    uint8_t* out = cam.payload.data();
    const std::optional<MonoFormat> format = MonoFormatOf(setup.pixel_format);
    const int64_t render_start = SteadyNs();
    if (!format || width <= 0 || height <= 0) {
      std::memset(out, 0, payload);
    } else {
      cam.row.resize(static_cast<size_t>(width));
      MonoPacker packer(*format, out, payload);
      if (setup.test_pattern) {
        const uint32_t mask =
            format->significant_bits >= 16 ? 0xFFFFu : (1u << format->significant_bits) - 1u;
        for (int y = 0; y < height; ++y) {
          for (int x = 0; x < width; ++x) {
            cam.row[static_cast<size_t>(x)] =
                static_cast<uint16_t>((static_cast<uint64_t>(x) + 3ull * static_cast<uint64_t>(y) +
                                       static_cast<uint64_t>(count)) &
                                      mask);
          }
          packer.PutRow(cam.row.data(), width);
        }
      } else {
        RenderScene(cam, setup, k, *format, &packer);
      }
      packer.Finish();
    }
    const int64_t readout_ns = SteadyNs() - render_start;
    cam.last_readout_ns = readout_ns;
    if (readout_ns > cam.max_readout_ns.load()) cam.max_readout_ns = readout_ns;

    const uint64_t generation = cam.loss_generation.load();
    if (generation != cam.loss_generation_seen) {
      cam.loss_generation_seen = generation;
      cam.gvsp.SeedLoss(HashKeys({cam.loss_seed, generation}));
    }
    GvspImage image;
    image.block_id = block_id;
    image.timestamp_ticks = static_cast<uint64_t>(TimestampNs(cam, exposure_ns));
    image.pixel_format = setup.pixel_format;
    image.width = static_cast<uint32_t>(width);
    image.height = static_cast<uint32_t>(height);
    image.offset_x = static_cast<uint32_t>(setup.offset_x);
    image.offset_y = static_cast<uint32_t>(setup.offset_y);
    image.payload = out;
    image.payload_bytes = payload;
    const GvspSendResult sent = cam.gvsp.Send(image, setup.link, cam.halt);
    cam.packets_sent.fetch_add(sent.sent);
    cam.packets_dropped.fetch_add(sent.dropped);
    cam.send_errors.fetch_add(sent.errors);
    if (sent.aborted) return;
    cam.last_wire_ns = sent.last_ns - sent.first_ns;
    cam.frames_sent.fetch_add(1);
    std::lock_guard<std::mutex> lock(cam.mutex);
    if (cam.fake != nullptr) {
      SetReg(cam.fake, kRegFrameCount, static_cast<uint32_t>(count + 1));
      SetReg(cam.fake, kRegWorldFrame, static_cast<uint32_t>(k));
    }
  }

  void RenderScene(Camera& cam, const FrameSetup& setup, int64_t k, const MonoFormat& format,
                   MonoPacker* packer) {
    const int sw = cam.sensor_width, sh = cam.sensor_height;
    const int width = setup.width, height = setup.height;
    EnsureRendered(cam, k);
    const int bh = setup.binning_h, bv = setup.binning_v;
    const int ox = setup.offset_x, oy = setup.offset_y;
    const double scale = static_cast<double>(setup.exposure_us) / reference_exposure_us *
                         std::pow(10.0, setup.gain_db / 20.0);
    UpdateLut(cam, scale, format.significant_bits, bh * bv);
    const uint16_t* lut = cam.lut.data();
    uint16_t* row = cam.row.data();
    for (int y = 0; y < height; ++y) {
      const int sy0 = (oy + y) * bv;
      if (bh == 1 && bv == 1 && sy0 < sh && ox + width <= sw) {
        const uint8_t* src = cam.rendered.data() + static_cast<size_t>(sy0) * sw + ox;
        for (int x = 0; x < width; ++x) row[x] = lut[src[x]];
      } else {
        // Binned or partly outside the sensor (pixels outside read 0).
        for (int x = 0; x < width; ++x) {
          const int sx0 = (ox + x) * bh;
          int sum = 0;
          for (int dy = 0; dy < bv; ++dy) {
            const int sy = sy0 + dy;
            if (sy >= sh) continue;
            const uint8_t* src = cam.rendered.data() + static_cast<size_t>(sy) * sw;
            for (int dx = 0; dx < bh; ++dx) {
              if (sx0 + dx < sw) sum += src[sx0 + dx];
            }
          }
          row[x] = lut[sum];
        }
      }
      packer->PutRow(row, width);
    }
  }

  // The leader's timestamp (ns, tick frequency 1 GHz) of an exposure that started at steady
  // time `at_ns`: the PTP time once the servo has stepped the clock (Uncalibrated, Slave) —
  // the host's CLOCK_REALTIME, the simulated grandmaster, plus the offset from master —
  // otherwise the camera's free-running oscillator: boot time plus the time since the server
  // started at the world's rate error, plus its offset.
  int64_t TimestampNs(const Camera& cam, int64_t at_ns) const {
    const PtpSample ptp = PtpAt(cam, at_ns);
    if (ptp.status == kPtpSlave || ptp.status == kPtpUncalibrated) {
      return RealtimeNs() - (SteadyNs() - at_ns) + ptp.offset_ns;
    }
    const double elapsed = static_cast<double>(at_ns - start_steady_ns);
    return kDeviceClockBootNs + std::llround(elapsed * (1.0 + world->ClockRateError(cam.index))) +
           world->ClockOffsetNs(cam.index);
  }

  Camera& At(int camera) { return *cameras.at(static_cast<size_t>(camera)); }
  const Camera& At(int camera) const { return *cameras.at(static_cast<size_t>(camera)); }
};

StatusOr<std::unique_ptr<GigeCameraServer>> GigeCameraServer::Start(
    std::shared_ptr<const SimWorld> world, const GigeCameraOptions& options) {
  if (world == nullptr) return Status::Error("gige cameras: no simulated world");
  if (Status s = options.Check(); !s.ok()) return s;
  if (options.num_cameras > world->num_cameras()) {
    return Status::Error(fmt::format("gige cameras: num_cameras {} exceeds the world's {} cameras",
                                     options.num_cameras, world->num_cameras()));
  }
  const int served = options.num_cameras > 0 ? options.num_cameras : world->num_cameras();
  if (options.first_address + served > 254) {
    return Status::Error(
        fmt::format("gige cameras: {} cameras from 127.0.0.{} do not fit in 127.0.0.0/24", served,
                    options.first_address + 1));
  }
  if (Status s = acquisition::CheckLoopbackOnly(); !s.ok()) {
    return Status::Error("gige cameras: " + s.message());
  }
  const std::string xml =
      options.genicam_path.empty() ? FindDataFile(kGenicamFile) : options.genicam_path;
  if (xml.empty() || access(xml.c_str(), R_OK) != 0) {
    return Status::Error(std::string("gige cameras: GenICam description ") +
                         (xml.empty() ? std::string(kGenicamFile) : xml) +
                         " not found (set MOCAP_DATA_DIR to the repository's data/ folder)");
  }
  const std::vector<std::string> on_lo = LoopbackAddresses();

  std::unique_ptr<GigeCameraServer> server(new GigeCameraServer());
  server->impl_ = std::make_unique<Impl>();
  Impl& impl = *server->impl_;
  impl.world = std::move(world);
  impl.options = options;
  impl.genicam_path = xml;
  if (impl.world->options().exposure_us > 0) {
    impl.reference_exposure_us = impl.world->options().exposure_us;
  }
  impl.start_steady_ns = SteadyNs();
  const uint64_t seed = impl.world->options().seed;
  for (int i = 0; i < served; ++i) {
    auto cam = std::make_unique<Impl::Camera>();
    cam->server = &impl;
    cam->index = i;
    cam->address = acquisition::LoopbackAddress(options.first_address + i);
    if (std::find(on_lo.begin(), on_lo.end(), cam->address) == on_lo.end()) {
      return Status::Error("gige camera " + cam->address +
                           ": the address is not on lo (acquisition::EnterLoopbackNamespace "
                           "adds it, or: ip addr add " +
                           cam->address + "/8 dev lo)");
    }
    if (Status s = cam->gvsp.Open(cam->address, cam->address); !s.ok()) return s;
    cam->serial = fmt::format("{}{:02d}", options.serial_prefix, i);
    cam->user_id = impl.world->cameras()[static_cast<size_t>(i)].name().substr(0, 15);
    cam->mac = 0x026d63000000ull | static_cast<uint64_t>(i & 0xFFFF);
    cam->mac_text = fmt::format("02:6d:63:00:{:02x}:{:02x}", (i >> 8) & 0xFF, i & 0xFF);
    const Intrinsics& intrinsics = impl.world->cameras()[static_cast<size_t>(i)].intrinsics();
    cam->sensor_width = intrinsics.width;
    cam->sensor_height = intrinsics.height;
    const size_t pixels = static_cast<size_t>(cam->sensor_width) * cam->sensor_height;
    cam->rendered.assign(pixels, 0);
    cam->payload.assign(2 * pixels, 0);  // Up to 16 bits a pixel.
    cam->row.reserve(static_cast<size_t>(cam->sensor_width));
    cam->lut.reserve(255 * 4 + 1);
    const uint64_t h = HashKeys({seed, 0x50545000ull /* "PTP" */, static_cast<uint64_t>(i)});
    const double magnitude = 1500.0 + 1500.0 * UniformFromHash(h);
    cam->ptp_initial_offset_ns = (Mix64(h) & 1) ? magnitude : -magnitude;
    cam->ptp_phase = UniformFromHash(Mix64(h ^ 1));
    cam->temperature_phase = UniformFromHash(Mix64(h ^ 2));
    cam->loss_seed = HashKeys({seed, 0x4C4F5353ull /* "LOSS" */, static_cast<uint64_t>(i)});
    cam->gvsp.SeedLoss(HashKeys({cam->loss_seed, 0}));
    impl.cameras.push_back(std::move(cam));
  }
  for (auto& cam : impl.cameras) {
    std::lock_guard<std::mutex> lock(cam->mutex);
    if (Status s = impl.CreateDevice(*cam); !s.ok()) return s;
  }
  impl.firmware = std::thread([&impl] { impl.FirmwareLoop(); });
  for (auto& cam : impl.cameras) {
    Impl::Camera* c = cam.get();
    c->sender = std::thread([&impl, c] { impl.SenderLoop(*c); });
  }
  return server;
}

GigeCameraServer::~GigeCameraServer() = default;

int GigeCameraServer::num_cameras() const { return static_cast<int>(impl_->cameras.size()); }
const SimWorld& GigeCameraServer::world() const { return *impl_->world; }
std::string GigeCameraServer::Address(int camera) const { return impl_->At(camera).address; }
std::string GigeCameraServer::Serial(int camera) const { return impl_->At(camera).serial; }
std::string GigeCameraServer::UserId(int camera) const { return impl_->At(camera).user_id; }
std::string GigeCameraServer::Mac(int camera) const { return impl_->At(camera).mac_text; }

void GigeCameraServer::SetPacketLoss(int camera, double probability) {
  Impl::Camera& cam = impl_->At(camera);
  cam.packet_loss = std::clamp(probability, 0.0, 1.0);
  cam.loss_generation.fetch_add(1);  // The sender reseeds before its next frame.
}

void GigeCameraServer::SetStalled(int camera, bool stalled) {
  Impl::Camera& cam = impl_->At(camera);
  if (stalled) {
    impl_->Stall(cam);
  } else {
    impl_->Release(cam);
  }
}

void GigeCameraServer::Unplug(int camera) {
  Impl::Camera& cam = impl_->At(camera);
  std::lock_guard<std::mutex> lock(cam.mutex);
  if (cam.gv == nullptr) return;
  cam.halt = true;
  impl_->TakeSnapshot(cam);
  impl_->DestroyDevice(cam);
}

Status GigeCameraServer::Replug(int camera) {
  Impl::Camera& cam = impl_->At(camera);
  std::lock_guard<std::mutex> lock(cam.mutex);
  if (cam.gv != nullptr) return Status::Ok();
  return impl_->CreateDevice(cam);
}

void GigeCameraServer::SetPtpNoMaster(int camera, bool no_master) {
  Impl::Camera& cam = impl_->At(camera);
  std::lock_guard<std::mutex> lock(cam.mutex);
  cam.ptp_no_master = no_master;
  if (cam.fake != nullptr) SetReg(cam.fake, kRegPtpNoMaster, no_master ? 1 : 0);
  if (!cam.snapshot.empty()) {
    const uint32_t be = htonl(no_master ? 1u : 0u);
    std::memcpy(cam.snapshot.data() + kRegPtpNoMaster, &be, sizeof(be));
  }
}

void GigeCameraServer::FireLineTrigger() {
  const int64_t now = SteadyNs();
  const int64_t pulse = impl_->line_pulses.fetch_add(1);
  for (auto& cam : impl_->cameras) {
    {
      std::lock_guard<std::mutex> lock(cam->trigger_mutex);
      if (!cam->armed_line) continue;
      if (cam->busy || cam->line_pending) {
        cam->trigger_overlaps.fetch_add(1);  // The sensor is still busy: the trigger is lost.
        continue;
      }
      cam->line_pending = true;
      cam->line_trigger_ns = now;
      cam->line_pulse = pulse;
    }
    cam->trigger_cv.notify_all();
  }
}

int64_t GigeCameraServer::frames_sent(int camera) const {
  return impl_->At(camera).frames_sent.load();
}

int64_t GigeCameraServer::trigger_overlaps(int camera) const {
  return impl_->At(camera).trigger_overlaps.load();
}

GigeStreamStats GigeCameraServer::stream_stats(int camera) const {
  const Impl::Camera& cam = impl_->At(camera);
  GigeStreamStats s;
  s.frames_sent = cam.frames_sent.load();
  s.frames_skipped = cam.frames_skipped.load();
  s.trigger_overlaps = cam.trigger_overlaps.load();
  s.packets_sent = cam.packets_sent.load();
  s.packets_dropped = cam.packets_dropped.load();
  s.send_errors = cam.send_errors.load();
  s.max_render_ms = static_cast<double>(cam.max_render_ns.load()) * 1e-6;
  s.last_readout_ms = static_cast<double>(cam.last_readout_ns.load()) * 1e-6;
  s.max_readout_ms = static_cast<double>(cam.max_readout_ns.load()) * 1e-6;
  s.last_wire_ms = static_cast<double>(cam.last_wire_ns.load()) * 1e-6;
  return s;
}

}  // namespace mocap::sim
