// SPDX-License-Identifier: Apache-2.0
#include "acquisition/aravis_backend.h"

#include <arpa/inet.h>
#include <ifaddrs.h>
#include <net/if.h>
#include <netinet/in.h>
#include <sys/ioctl.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cctype>
#include <chrono>
#include <cmath>
#include <cstring>
#include <mutex>
#include <thread>
#include <utility>
#include <vector>

#include <arv.h>
#include <spdlog/spdlog.h>

#include "acquisition/internal_util.h"
#include "acquisition/pixel_formats.h"

// GLib's and Aravis's type macros (ARV_GV_DEVICE, G_CALLBACK, …) expand to C casts: allowed in
// this file, which is the one place that speaks to Aravis.
#pragma GCC diagnostic ignored "-Wold-style-cast"

namespace mocap::acquisition {
namespace {

std::shared_ptr<spdlog::logger> Log() {
  static auto logger = [] {
    auto existing = spdlog::get("acquisition.aravis");
    if (existing) return existing;
    auto l = spdlog::default_logger()->clone("acquisition.aravis");
    spdlog::register_logger(l);
    return l;
  }();
  return logger;
}

// Owns a GError for one call.
class GErrorSlot {
 public:
  GErrorSlot() = default;
  ~GErrorSlot() { Clear(); }
  GErrorSlot(const GErrorSlot&) = delete;
  GErrorSlot& operator=(const GErrorSlot&) = delete;
  GError** out() {
    Clear();
    return &error_;
  }
  bool failed() const { return error_ != nullptr; }
  std::string message() const { return error_ != nullptr ? error_->message : ""; }

 private:
  void Clear() {
    if (error_ != nullptr) g_error_free(error_);
    error_ = nullptr;
  }
  GError* error_ = nullptr;
};

bool IsIpv4(const std::string& id) {
  in_addr address{};
  return inet_pton(AF_INET, id.c_str(), &address) == 1;
}

bool IsLoopbackIpv4(const std::string& id) { return IsIpv4(id) && id.rfind("127.", 0) == 0; }

std::string Text(const char* s) { return s != nullptr ? s : ""; }

std::string NumberText(double v) {
  char text[32];
  std::snprintf(text, sizeof(text), "%.6g", v);
  return text;
}

bool SameText(const std::string& a, const std::string& b) {
  return a.size() == b.size() && std::equal(a.begin(), a.end(), b.begin(), [](char x, char y) {
           return std::tolower(static_cast<unsigned char>(x)) ==
                  std::tolower(static_cast<unsigned char>(y));
         });
}

// What to open for a rig.toml id: an IPv4 address as it is; a serial number, Aravis device id
// or MAC address (physical id) found by discovery becomes that camera's address (or device id
// for USB3 Vision); anything else (a user id) is left to Aravis's own lookup.
std::string Resolve(const std::string& id) {
  if (IsIpv4(id)) return id;
  arv_update_device_list();
  for (unsigned i = 0; i < arv_get_n_devices(); ++i) {
    if (id == Text(arv_get_device_serial_nbr(i)) || id == Text(arv_get_device_id(i)) ||
        SameText(id, Text(arv_get_device_physical_id(i)))) {
      const std::string address = Text(arv_get_device_address(i));
      return IsIpv4(address) ? address : Text(arv_get_device_id(i));
    }
  }
  return id;
}

// The name and MTU of the interface that has this IPv4 address ("", 0 when none has it).
std::pair<std::string, int> InterfaceOf(const std::string& address) {
  std::pair<std::string, int> found{"", 0};
  ifaddrs* list = nullptr;
  if (getifaddrs(&list) != 0) return found;
  for (ifaddrs* a = list; a != nullptr; a = a->ifa_next) {
    if (a->ifa_addr == nullptr || a->ifa_addr->sa_family != AF_INET) continue;
    char text[INET_ADDRSTRLEN] = {};
    inet_ntop(AF_INET, &reinterpret_cast<const sockaddr_in*>(a->ifa_addr)->sin_addr, text,
              sizeof(text));
    if (address != text) continue;
    found.first = a->ifa_name;
    const int fd = socket(AF_INET, SOCK_DGRAM | SOCK_CLOEXEC, 0);
    if (fd >= 0) {
      ifreq request{};
      const std::string base = found.first.substr(0, found.first.find(':'));
      std::memcpy(request.ifr_name, base.c_str(), std::min<size_t>(base.size(), IFNAMSIZ - 1));
      if (ioctl(fd, SIOCGIFMTU, &request) == 0) found.second = request.ifr_mtu;
      close(fd);
    }
    break;
  }
  freeifaddrs(list);
  return found;
}

// " = value", or nothing for an empty value.
std::string ValuePart(const std::string& value) {
  std::string part;
  if (!value.empty()) {
    part = " = ";
    part += value;
  }
  return part;
}

// Feature access on one camera, with one-line errors naming the camera and the feature.
class Features {
 public:
  Features(ArvCamera* camera, std::string name) : camera_(camera), name_(std::move(name)) {}

  bool Has(const char* feature) {
    GErrorSlot e;
    const gboolean available = arv_camera_is_feature_available(camera_, feature, e.out());
    return !e.failed() && available;
  }
  Status SetString(const char* feature, const std::string& value) {
    GErrorSlot e;
    arv_camera_set_string(camera_, feature, value.c_str(), e.out());
    return Result(e, feature, value);
  }
  StatusOr<std::string> GetString(const char* feature) {
    GErrorSlot e;
    const char* value = arv_camera_get_string(camera_, feature, e.out());
    if (e.failed()) return Fail(e, feature, "");
    return Text(value);
  }
  Status SetFloat(const char* feature, double value) {
    GErrorSlot e;
    arv_camera_set_float(camera_, feature, value, e.out());
    return Result(e, feature, NumberText(value));
  }
  StatusOr<double> GetFloat(const char* feature) {
    GErrorSlot e;
    const double value = arv_camera_get_float(camera_, feature, e.out());
    if (e.failed()) return Fail(e, feature, "");
    return value;
  }
  Status SetInteger(const char* feature, int64_t value) {
    GErrorSlot e;
    arv_camera_set_integer(camera_, feature, value, e.out());
    return Result(e, feature, std::to_string(value));
  }
  StatusOr<int64_t> GetInteger(const char* feature) {
    GErrorSlot e;
    const int64_t value = arv_camera_get_integer(camera_, feature, e.out());
    if (e.failed()) return Fail(e, feature, "");
    return value;
  }
  Status SetBoolean(const char* feature, bool value) {
    GErrorSlot e;
    arv_camera_set_boolean(camera_, feature, value ? TRUE : FALSE, e.out());
    return Result(e, feature, value ? "true" : "false");
  }
  StatusOr<bool> GetBoolean(const char* feature) {
    GErrorSlot e;
    const gboolean value = arv_camera_get_boolean(camera_, feature, e.out());
    if (e.failed()) return Fail(e, feature, "");
    return value != FALSE;
  }
  Status Execute(const char* feature) {
    GErrorSlot e;
    arv_camera_execute_command(camera_, feature, e.out());
    return Result(e, feature, "(command)");
  }
  // An error naming the camera, the feature and the value.
  Status Unsupported(const char* feature, const std::string& value) const {
    return Status::Error("camera " + name_ + ": feature " + feature + ValuePart(value) +
                         " is not supported");
  }

 private:
  Status Result(const GErrorSlot& e, const char* feature, const std::string& value) const {
    if (!e.failed()) return Status::Ok();
    return Fail(e, feature, value);
  }
  Status Fail(const GErrorSlot& e, const char* feature, const std::string& value) const {
    return Status::Error("camera " + name_ + ": feature " + feature + ValuePart(value) + ": " +
                         e.message());
  }

  ArvCamera* camera_;
  std::string name_;
};

// The PTP status of a camera, from the SFNC features or the older GigE Vision ones.
struct PtpNames {
  const char* enable;
  const char* status;
  const char* latch;
  const char* offset;
};
constexpr PtpNames kSfncPtp = {"PtpEnable", "PtpStatus", "PtpDataSetLatch", "PtpOffsetFromMaster"};
constexpr PtpNames kGevPtp = {"GevIEEE1588", "GevIEEE1588Status", "GevIEEE1588DataSetLatch",
                              "GevIEEE1588OffsetFromMaster"};

class AravisCamera final : public Camera {
 public:
  AravisCamera(std::string id, AravisDeviceSettings device) : id_(std::move(id)), device_(device) {
    info_.id = id_;
    info_.name = id_;
  }
  ~AravisCamera() override {
    const std::lock_guard<std::mutex> stream_lock(stream_mutex_);
    StopStream();
    Close();
  }
  AravisCamera(const AravisCamera&) = delete;
  AravisCamera& operator=(const AravisCamera&) = delete;

  // Connects to the device (no streaming yet) and reads what it says of itself.
  Status Open() {
    GErrorSlot e;
    ArvCamera* camera = nullptr;
    const std::string target = Resolve(id_);
    if (IsLoopbackIpv4(target)) {
      // Directly by unicast from the loopback interface: no discovery, nothing broadcast.
      GInetAddress* interface_address = g_inet_address_new_from_string("127.0.0.1");
      GInetAddress* device_address = g_inet_address_new_from_string(target.c_str());
      ArvDevice* device = arv_gv_device_new(interface_address, device_address, e.out());
      g_object_unref(interface_address);
      g_object_unref(device_address);
      if (device != nullptr) {
        camera = arv_camera_new_with_device(device, e.out());
        g_object_unref(device);  // The camera holds its own reference.
      }
    } else {
      camera = arv_camera_new(target.c_str(), e.out());
    }
    if (camera == nullptr) {
      return Status::Error("camera " + id_ + ": cannot open: " +
                           (e.failed() ? e.message() : std::string("not found")));
    }
    camera_ = camera;
    ArvDevice* device = arv_camera_get_device(camera_);
    control_lost_ = false;
    control_lost_handler_ =
        g_signal_connect(device, "control-lost", G_CALLBACK(&AravisCamera::OnControlLost), this);
    Features f(camera_, id_);
    info_.model = Text(arv_camera_get_vendor_name(camera_, e.out())) + " " +
                  Text(arv_camera_get_model_name(camera_, e.out()));
    info_.details["vendor"] = Text(arv_camera_get_vendor_name(camera_, e.out()));
    info_.details["model"] = Text(arv_camera_get_model_name(camera_, e.out()));
    info_.details["serial"] = Text(arv_camera_get_device_serial_number(camera_, e.out()));
    if (f.Has("DeviceUserID")) {
      if (auto v = f.GetString("DeviceUserID"); v.ok() && !v->empty()) {
        info_.details["user_id"] = *v;
        info_.name = *v;
      }
    }
    if (f.Has("DeviceFirmwareVersion")) {
      if (auto v = f.GetString("DeviceFirmwareVersion"); v.ok()) {
        info_.details["firmware"] = *v;
      }
    }
    info_.details["protocol"] = arv_camera_is_gv_device(camera_)   ? "GigE Vision"
                                : arv_camera_is_uv_device(camera_) ? "USB3 Vision"
                                                                   : "other";
    gint sensor_w = 0, sensor_h = 0;
    arv_camera_get_sensor_size(camera_, &sensor_w, &sensor_h, e.out());
    info_.details["sensor"] = std::to_string(sensor_w) + "x" + std::to_string(sensor_h);
    gint x = 0, y = 0, w = 0, h = 0;
    arv_camera_get_region(camera_, &x, &y, &w, &h, e.out());
    info_.width = w;
    info_.height = h;
    return Status::Ok();
  }

  // What `mocap devices` tells of an open camera: its pixel formats, whether it offers trigger,
  // PTP and a strobe output, and its link.
  void Probe() {
    Features f(camera_, info_.name);
    GErrorSlot e;
    guint n = 0;
    const char** formats = arv_camera_dup_available_pixel_formats_as_strings(camera_, &n, e.out());
    std::string list;
    for (guint i = 0; formats != nullptr && i < n; ++i) {
      if (!list.empty()) list += ',';
      list += Text(formats[i]);
    }
    g_free(formats);
    info_.details["pixel_formats"] = list;
    info_.details["trigger"] = f.Has("TriggerMode") ? "yes" : "no";
    info_.details["ptp"] = f.Has(kSfncPtp.enable) || f.Has(kGevPtp.enable) ? "yes" : "no";
    info_.details["strobe"] = f.Has("LineSource") ? "yes" : "no";
    if (arv_camera_is_gv_device(camera_)) {
      info_.details["packet_size"] =
          std::to_string(arv_camera_gv_get_packet_size(camera_, e.out()));
      GSocketAddress* local =
          arv_gv_device_get_interface_address(ARV_GV_DEVICE(arv_camera_get_device(camera_)));
      if (local != nullptr && G_IS_INET_SOCKET_ADDRESS(local)) {
        GInetAddress* inet = g_inet_socket_address_get_address(G_INET_SOCKET_ADDRESS(local));
        gchar* text = g_inet_address_to_string(inet);
        const std::string address = Text(text);
        g_free(text);
        info_.details["interface_address"] = address;
        const auto [interface, mtu] = InterfaceOf(address);
        info_.details["interface"] = interface;
        if (mtu > 0) info_.details["mtu"] = std::to_string(mtu);
      }
    }
  }

  const CameraInfo& info() const override { return info_; }

  Status Configure(const CameraSettings& settings) override {
    if (Status s = settings.Check(); !s.ok()) return s;
    settings_ = settings;
    configured_ = true;
    if (camera_ == nullptr) return Status::Error("camera " + id_ + ": not open");
    return Apply();
  }

  Status Start() override {
    if (!configured_) return Status::Error("camera " + id_ + ": Start() before Configure()");
    const std::lock_guard<std::mutex> stream_lock(stream_mutex_);
    if (Status s = StartStream(); !s.ok()) return s;
    if (device_.sync == "ptp") return WaitForPtpLock();
    return Status::Ok();
  }

  void Stop() override {
    const std::lock_guard<std::mutex> stream_lock(stream_mutex_);
    StopStream();
  }

  WaitResult WaitFrame(TimeNs timeout_ns, Frame* frame) override {
    const TimeNs deadline = SteadyNowNs() + timeout_ns;
    while (true) {
      // Held while the stream is used, so Stop() from another thread waits for the pop (at
      // most kPopSliceNs) instead of freeing the stream under it.
      const std::lock_guard<std::mutex> stream_lock(stream_mutex_);
      if (!streaming_wanted_) return WaitResult::kEndOfStream;  // Stopped.
      if (control_lost_ || stream_ == nullptr) {
        Reconnect();
        if (stream_ == nullptr) {
          const TimeNs left = deadline - SteadyNowNs();
          if (left > 0)
            std::this_thread::sleep_for(
                std::chrono::nanoseconds(std::min<TimeNs>(left, 50'000'000)));
          return WaitResult::kTimeout;
        }
      }
      const TimeNs left = deadline - SteadyNowNs();
      if (left <= 0) return WaitResult::kTimeout;
      ArvBuffer* buffer = arv_stream_timeout_pop_buffer(
          stream_, static_cast<guint64>(std::max<TimeNs>(std::min(left, kPopSliceNs) / 1000, 1)));
      if (buffer == nullptr) {
        UpdateStreamCounters();
        continue;  // Timeout (or control lost): loop checks both.
      }
      if (arv_buffer_get_status(buffer) != ARV_BUFFER_STATUS_SUCCESS) {
        // Missing packets, a timeout, a size mismatch: never delivered half a frame.
        {
          const std::lock_guard<std::mutex> lock(mutex_);
          ++stats_.incomplete;
        }
        arv_stream_push_buffer(stream_, buffer);
        UpdateStreamCounters();
        continue;
      }
      if (DeliverBuffer(buffer, frame)) return WaitResult::kFrame;
      arv_stream_push_buffer(stream_, buffer);
    }
  }

  void ReleaseFrame(const Frame& frame) override {
    const std::lock_guard<std::mutex> stream_lock(stream_mutex_);
    for (Held& h : held_) {
      if (h.buffer != nullptr && h.data == frame.image.data) {
        if (stream_ != nullptr && h.stream == stream_) {
          arv_stream_push_buffer(stream_, h.buffer);
        } else {
          g_object_unref(h.buffer);  // Its stream is gone (Stop, reconnect).
        }
        h = Held{};
        return;
      }
    }
  }

  CameraStats stats() const override {
    const std::lock_guard<std::mutex> lock(mutex_);
    return stats_;
  }

  std::string last_error() const override {
    const std::lock_guard<std::mutex> lock(mutex_);
    return error_;
  }

  std::map<std::string, std::string> applied_settings() const override {
    const std::lock_guard<std::mutex> lock(mutex_);
    return applied_;
  }
  std::vector<std::string> configuration_warnings() const override {
    const std::lock_guard<std::mutex> lock(mutex_);
    return warnings_;
  }

 private:
  struct Held {
    ArvBuffer* buffer = nullptr;
    ArvStream* stream = nullptr;
    const uint8_t* data = nullptr;
  };

  static void OnControlLost(ArvDevice* /*device*/, gpointer self) {
    static_cast<AravisCamera*>(self)->control_lost_ = true;
  }

  void Record(const std::string& feature, const std::string& value) {
    const std::lock_guard<std::mutex> lock(mutex_);
    applied_[feature] = value;
  }
  void Warn(const std::string& line) {
    const std::lock_guard<std::mutex> lock(mutex_);
    if (std::find(warnings_.begin(), warnings_.end(), line) == warnings_.end()) {
      warnings_.push_back(line);
    }
  }
  // Records a float feature read back, warning when it is off what was asked by more than
  // `tolerance` (relative).
  void ReadBackFloat(Features& f, const char* feature, double asked, double tolerance,
                     const char* unit) {
    auto got = f.GetFloat(feature);
    if (!got.ok()) return;
    Record(feature, NumberText(*got));
    if (std::abs(*got - asked) > tolerance * std::max(1.0, std::abs(asked))) {
      Warn("camera " + info_.name + ": " + feature + " " + NumberText(asked) + " " + unit +
           " asked, " + NumberText(*got) + " " + unit + " taken");
    }
  }

  Status Apply() {
    Features f(camera_, info_.name);
    GErrorSlot e;
    // 1. A camera keeps its state between sessions: stop it and leave trigger mode first.
    arv_camera_stop_acquisition(camera_, e.out());
    if (f.Has("TriggerSelector")) (void)f.SetString("TriggerSelector", "FrameStart");
    if (f.Has("TriggerMode")) (void)f.SetString("TriggerMode", "Off");
    // 2. Binning, pixel format, ROI.
    if (device_.binning != 1) {
      if (!f.Has("BinningHorizontal"))
        return f.Unsupported("BinningHorizontal", std::to_string(device_.binning));
      arv_camera_set_binning(camera_, device_.binning, device_.binning, e.out());
      if (e.failed()) {
        return Status::Error("camera " + info_.name + ": binning " +
                             std::to_string(device_.binning) + ": " + e.message());
      }
    }
    const std::optional<WirePixelFormat> wanted = WirePixelFormatFromName(device_.pixel_format);
    if (Status s = f.SetString("PixelFormat", device_.pixel_format); !s.ok()) return s;
    const auto code = static_cast<uint32_t>(arv_camera_get_pixel_format(camera_, e.out()));
    const std::optional<WirePixelFormat> got = WirePixelFormatFromCode(code);
    if (!got.has_value()) {
      char hex[16];
      std::snprintf(hex, sizeof(hex), "0x%08x", code);
      return Status::Error("camera " + info_.name + ": PixelFormat reads back as " + hex +
                           ", which the detector cannot read (want a Mono format)");
    }
    if (got != wanted) {
      Warn("camera " + info_.name + ": PixelFormat " + device_.pixel_format + " asked, " +
           std::string(WirePixelFormatName(*got)) + " taken");
    }
    wire_format_ = *got;
    Record("PixelFormat", std::string(WirePixelFormatName(*got)));
    gint sensor_w = 0, sensor_h = 0;
    arv_camera_get_sensor_size(camera_, &sensor_w, &sensor_h, e.out());
    const int full_w = sensor_w / device_.binning;
    const int full_h = sensor_h / device_.binning;
    const int w = device_.width > 0 ? device_.width : full_w - device_.offset_x;
    const int h = device_.height > 0 ? device_.height : full_h - device_.offset_y;
    arv_camera_set_region(camera_, 0, 0, w, h, e.out());
    if (!e.failed())
      arv_camera_set_region(camera_, device_.offset_x, device_.offset_y, w, h, e.out());
    if (e.failed()) {
      return Status::Error("camera " + info_.name + ": ROI " + std::to_string(device_.offset_x) +
                           "," + std::to_string(device_.offset_y) + " " + std::to_string(w) + "x" +
                           std::to_string(h) + ": " + e.message());
    }
    gint rx = 0, ry = 0, rw = 0, rh = 0;
    arv_camera_get_region(camera_, &rx, &ry, &rw, &rh, e.out());
    Record("OffsetX", std::to_string(rx));
    Record("OffsetY", std::to_string(ry));
    Record("Width", std::to_string(rw));
    Record("Height", std::to_string(rh));
    if (rx != device_.offset_x || ry != device_.offset_y || rw != w || rh != h) {
      Warn("camera " + info_.name + ": ROI " + std::to_string(device_.offset_x) + "," +
           std::to_string(device_.offset_y) + " " + std::to_string(w) + "x" + std::to_string(h) +
           " asked, " + std::to_string(rx) + "," + std::to_string(ry) + " " + std::to_string(rw) +
           "x" + std::to_string(rh) + " taken");
    }
    info_.width = rw;
    info_.height = rh;
    info_.format = DetectorPixelFormat(*got);
    info_.significant_bits = SignificantBits(*got);
    // 3. Exposure and gain.
    if (settings_.exposure_us > 0) {
      arv_camera_set_exposure_time(camera_, settings_.exposure_us, e.out());
      if (e.failed()) {
        return Status::Error("camera " + info_.name + ": exposure " +
                             NumberText(settings_.exposure_us) + " us: " + e.message());
      }
      const double taken = arv_camera_get_exposure_time(camera_, e.out());
      Record("ExposureTime", NumberText(taken));
      if (std::abs(taken - settings_.exposure_us) > 0.01 * settings_.exposure_us + 1.0) {
        Warn("camera " + info_.name + ": ExposureTime " + NumberText(settings_.exposure_us) +
             " us asked, " + NumberText(taken) + " us taken");
      }
    }
    if (arv_camera_is_gain_available(camera_, e.out())) {
      arv_camera_set_gain(camera_, settings_.gain_db, e.out());
      if (e.failed()) {
        return Status::Error("camera " + info_.name + ": gain " + NumberText(settings_.gain_db) +
                             " dB: " + e.message());
      }
      const double taken = arv_camera_get_gain(camera_, e.out());
      Record("Gain", NumberText(taken));
      if (std::abs(taken - settings_.gain_db) > 0.05) {
        Warn("camera " + info_.name + ": Gain " + NumberText(settings_.gain_db) + " dB asked, " +
             NumberText(taken) + " dB taken");
      }
    } else if (settings_.gain_db != 0.0) {
      return f.Unsupported("Gain", NumberText(settings_.gain_db) + " dB");
    }
    // 4. The rig's sync.
    if (device_.sync == "trigger") {
      if (!f.Has("TriggerMode")) return f.Unsupported("TriggerMode", "On");
      if (Status s = f.SetString("TriggerSource", device_.trigger_source); !s.ok()) return s;
      if (f.Has("TriggerActivation")) {
        if (Status s = f.SetString("TriggerActivation", device_.trigger_activation); !s.ok()) {
          return s;
        }
      } else if (device_.trigger_activation != "RisingEdge") {
        return f.Unsupported("TriggerActivation", device_.trigger_activation);
      }
      if (Status s = f.SetString("TriggerMode", "On"); !s.ok()) return s;
      for (const char* feature : {"TriggerMode", "TriggerSource", "TriggerActivation"}) {
        if (auto v = f.GetString(feature); v.ok()) Record(feature, *v);
      }
    } else {
      arv_camera_set_frame_rate(camera_, settings_.fps, e.out());
      if (e.failed()) {
        return Status::Error("camera " + info_.name + ": AcquisitionFrameRate " +
                             NumberText(settings_.fps) + " Hz: " + e.message());
      }
      const double taken = arv_camera_get_frame_rate(camera_, e.out());
      Record("AcquisitionFrameRate", NumberText(taken));
      // Any difference is said: 120.005 Hz instead of 120 drifts a frame every 3.5 minutes
      // against a rig that runs at exactly 120.
      if (std::abs(taken - settings_.fps) > 1e-9 * settings_.fps) {
        Warn("camera " + info_.name + ": AcquisitionFrameRate " + NumberText(settings_.fps) +
             " Hz asked, " + NumberText(taken) + " Hz taken");
      }
      if (device_.sync == "ptp") {
        ptp_ = f.Has(kSfncPtp.enable) ? &kSfncPtp : f.Has(kGevPtp.enable) ? &kGevPtp : nullptr;
        if (ptp_ == nullptr) return f.Unsupported("PtpEnable", "true (sync = \"ptp\")");
        if (Status s = f.SetBoolean(ptp_->enable, true); !s.ok()) return s;
        Record(ptp_->enable, "true");
      }
    }
    // 5. The strobe output for the IR ring.
    if (device_.strobe_line != "none") {
      if (!f.Has("LineSelector")) return f.Unsupported("LineSelector", device_.strobe_line);
      if (Status s = f.SetString("LineSelector", device_.strobe_line); !s.ok()) return s;
      if (f.Has("LineMode")) {
        if (Status s = f.SetString("LineMode", "Output"); !s.ok()) return s;
      }
      if (Status s = f.SetString("LineSource", "ExposureActive"); !s.ok()) return s;
      if (auto v = f.GetString("LineSource"); v.ok()) {
        Record("LineSource[" + device_.strobe_line + "]", *v);
      }
    }
    // 6. GigE: packet size and delay.
    if (arv_camera_is_gv_device(camera_)) {
      if (device_.packet_size > 0) {
        arv_camera_gv_set_packet_size(camera_, device_.packet_size, e.out());
      } else {
        // Negotiated: the largest size whose test packet passes (the camera's own when it has
        // no test packet).
        arv_camera_gv_auto_packet_size(camera_, e.out());
      }
      if (e.failed()) {
        return Status::Error("camera " + info_.name + ": packet size: " + e.message());
      }
      const int packet = static_cast<int>(arv_camera_gv_get_packet_size(camera_, e.out()));
      Record("GevSCPSPacketSize", std::to_string(packet));
      info_.details["packet_size"] = std::to_string(packet);
      if (device_.packet_size > 0 && packet != device_.packet_size) {
        Warn("camera " + info_.name + ": GevSCPSPacketSize " + std::to_string(device_.packet_size) +
             " asked, " + std::to_string(packet) + " taken");
      }
      if (device_.packet_delay_ns > 0) {
        arv_camera_gv_set_packet_delay(camera_, device_.packet_delay_ns, e.out());
        if (e.failed()) {
          return Status::Error("camera " + info_.name + ": packet delay: " + e.message());
        }
      }
      Record("GevSCPD_ns", std::to_string(arv_camera_gv_get_packet_delay(camera_, e.out())));
    }
    return Status::Ok();
  }

  Status StartStream() {
    streaming_wanted_ = true;
    GErrorSlot e;
    ArvStream* stream = arv_camera_create_stream(camera_, nullptr, nullptr, e.out());
    if (stream == nullptr) {
      return Status::Error("camera " + info_.name + ": cannot create its stream: " + e.message());
    }
    if (ARV_IS_GV_STREAM(stream)) {
      g_object_set(stream, "packet-resend",
                   device_.packet_resend ? ARV_GV_STREAM_PACKET_RESEND_ALWAYS
                                         : ARV_GV_STREAM_PACKET_RESEND_NEVER,
                   nullptr);
      if (device_.socket_buffer_bytes > 0) {
        g_object_set(stream, "socket-buffer", ARV_GV_STREAM_SOCKET_BUFFER_FIXED,
                     "socket-buffer-size", device_.socket_buffer_bytes, nullptr);
      } else {
        g_object_set(stream, "socket-buffer", ARV_GV_STREAM_SOCKET_BUFFER_AUTO, nullptr);
      }
    }
    const guint payload = arv_camera_get_payload(camera_, e.out());
    if (e.failed() || payload == 0) {
      g_object_unref(stream);
      return Status::Error("camera " + info_.name + ": PayloadSize: " + e.message());
    }
    for (int i = 0; i < device_.stream_buffers; ++i) {
      arv_stream_push_buffer(stream, arv_buffer_new(payload, nullptr));
    }
    // The unpacked images of the packed formats: one per buffer that can be held at once.
    const size_t held_capacity = static_cast<size_t>(device_.stream_buffers);
    held_.assign(held_capacity, Held{});
    if (!IsZeroCopy(wire_format_)) {
      unpacked_.resize(held_capacity);
      for (auto& image : unpacked_) {
        image.assign(static_cast<size_t>(info_.width) * static_cast<size_t>(info_.height), 0);
      }
    } else {
      unpacked_.clear();
    }
    stream_ = stream;
    arv_camera_start_acquisition(camera_, e.out());
    if (e.failed()) {
      StopStream();
      return Status::Error("camera " + info_.name + ": AcquisitionStart: " + e.message());
    }
    resync_frame_id_ = true;
    return Status::Ok();
  }

  void StopStream() {
    streaming_wanted_ = false;
    if (camera_ != nullptr && stream_ != nullptr) {
      GErrorSlot e;
      arv_camera_stop_acquisition(camera_, e.out());
    }
    DropStream();
  }

  // Releases the stream and the buffers we hold (their pixels become invalid).
  void DropStream() {
    if (stream_ == nullptr) return;
    UpdateStreamCounters();
    for (Held& h : held_) {
      if (h.buffer != nullptr) g_object_unref(h.buffer);
      h = Held{};
    }
    g_object_unref(stream_);
    stream_ = nullptr;
    counted_ = {};
  }

  void Close() {
    DropStream();
    if (camera_ != nullptr) {
      ArvDevice* device = arv_camera_get_device(camera_);
      if (device != nullptr && control_lost_handler_ != 0) {
        g_signal_handler_disconnect(device, control_lost_handler_);
      }
      control_lost_handler_ = 0;
      g_object_unref(camera_);
      camera_ = nullptr;
    }
  }

  // The camera stopped answering: drop it, and once every reconnect interval try to open it
  // again by its id, configure it as before and restart its stream.
  void Reconnect() {
    const TimeNs now = SteadyNowNs();
    if (camera_ != nullptr) {
      {
        const std::lock_guard<std::mutex> lock(mutex_);
        ++stats_.disconnects;
        error_ = "camera " + info_.name + " stopped answering (control lost)";
      }
      Log()->warn("camera '{}' stopped answering; the rig continues, trying to reopen it",
                  info_.name);
      disconnected_at_ns_ = now;
      Close();
      next_attempt_ns_ = now;
    }
    if (now < next_attempt_ns_) return;
    next_attempt_ns_ = now + static_cast<TimeNs>(device_.reconnect_interval_s * 1e9);
    if (!Open().ok()) return;
    if (!Apply().ok() || !StartStream().ok()) {
      Close();
      return;
    }
    const double away_s = static_cast<double>(SteadyNowNs() - disconnected_at_ns_) * 1e-9;
    {
      const std::lock_guard<std::mutex> lock(mutex_);
      ++stats_.reconnects;
      pending_lost_frames_ = std::llround(away_s * settings_.fps);
      stats_.lost_while_disconnected += pending_lost_frames_;
      error_.clear();
    }
    Log()->info("camera '{}' answers again and rejoins the take after {:.1f} s", info_.name,
                away_s);
  }

  Status WaitForPtpLock() {
    Features f(camera_, info_.name);
    const TimeNs deadline = SteadyNowNs() + static_cast<TimeNs>(device_.ptp_timeout_s * 1e9);
    std::string status;
    while (true) {
      if (f.Has(ptp_->latch)) (void)f.Execute(ptp_->latch);
      auto s = f.GetString(ptp_->status);
      if (!s.ok()) return s.status();
      status = *s;
      if (status == "Slave" || status == "Master") break;
      if (SteadyNowNs() > deadline) {
        const std::string why =
            status == "Listening"      ? "no master clock answers on its network (is a PTP "
                                         "grandmaster running, does the switch pass PTP?)"
            : status == "Uncalibrated" ? "it hears a master but has not locked yet (a noisy "
                                         "link or a switch without PTP support)"
            : status == "Disabled"     ? "PTP is disabled on the camera"
            : status == "Faulty"       ? "the camera reports a PTP fault"
                                       : "its PTP state machine did not settle";
        return Status::Error("camera " + info_.name + ": PTP status is " + status + " after " +
                             NumberText(device_.ptp_timeout_s) + " s: " + why);
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
    Record(ptp_->status, status);
    if (f.Has(ptp_->offset)) {
      if (auto offset = f.GetInteger(ptp_->offset); offset.ok()) {
        Record(ptp_->offset, std::to_string(*offset));
      }
    }
    return Status::Ok();
  }

  // Hands one complete buffer over as *frame; false when it cannot be read (then the caller
  // recycles it).
  bool DeliverBuffer(ArvBuffer* buffer, Frame* frame) {
    size_t size = 0;
    const auto* data = static_cast<const uint8_t*>(arv_buffer_get_data(buffer, &size));
    const int w = arv_buffer_get_image_width(buffer);
    const int h = arv_buffer_get_image_height(buffer);
    const std::optional<WirePixelFormat> format =
        WirePixelFormatFromCode(static_cast<uint32_t>(arv_buffer_get_image_pixel_format(buffer)));
    size_t slot = held_.size();
    for (size_t i = 0; i < held_.size(); ++i) {
      if (held_[i].buffer == nullptr) {
        slot = i;
        break;
      }
    }
    if (data == nullptr || !format.has_value() || *format != wire_format_ || w != info_.width ||
        h != info_.height || size < WireImageBytes(*format, w, h) || slot == held_.size()) {
      const std::lock_guard<std::mutex> lock(mutex_);
      ++stats_.incomplete;
      return false;
    }
    ImageView image;
    image.width = w;
    image.height = h;
    image.format = DetectorPixelFormat(*format);
    if (IsZeroCopy(*format)) {
      image.data = data;
      image.stride_bytes = *format == WirePixelFormat::kMono8 ? w : 2 * w;
    } else {
      uint16_t* out = unpacked_[slot].data();
      if (!UnpackToMono16(*format, data, size, w, h, out, 2 * w).ok()) {
        const std::lock_guard<std::mutex> lock(mutex_);
        ++stats_.incomplete;
        return false;
      }
      image.data = reinterpret_cast<const uint8_t*>(out);
      image.stride_bytes = 2 * w;
    }
    held_[slot] = Held{buffer, stream_, image.data};
    frame->image = image;
    frame->host_receive_ns = SteadyNowNs();
    // Free-running cameras share no clock (each counts from its own power-up): their frames
    // are stamped, and so assembled, on host time. Triggered and PTP cameras keep the device's.
    frame->device_timestamp_ns = device_.sync == "free-run"
                                     ? frame->host_receive_ns
                                     : static_cast<TimeNs>(arv_buffer_get_timestamp(buffer));
    frame->frame_id = UnwrapFrameId(arv_buffer_get_frame_id(buffer));
    {
      const std::lock_guard<std::mutex> lock(mutex_);
      ++stats_.delivered;
    }
    UpdateStreamCounters();
    return true;
  }

  // GigE Vision 1 block ids are 16 bits and skip 0 (1 … 65535, then 1); GigE Vision 2 and U3V
  // ids are 64 bits. Frame ids count from 0: block id 1 is frame 0 (a camera that numbers its
  // frames from the acquisition start gives frame n for its n-th exposure). Gaps are frames the
  // device or the wire lost.
  FrameId UnwrapFrameId(guint64 raw) {
    if (resync_frame_id_) {
      resync_frame_id_ = false;
      last_raw_id_ = raw;
      // After a reconnect the device counts afresh: continue past the frames lost meanwhile.
      unwrapped_id_ = started_once_ ? unwrapped_id_ + 1 + pending_lost_frames_
                                    : static_cast<FrameId>(raw > 0 ? raw - 1 : 0);
      pending_lost_frames_ = 0;
      started_once_ = true;
      return unwrapped_id_;
    }
    guint64 delta = 0;
    if (raw <= 0xFFFF && last_raw_id_ <= 0xFFFF) {
      delta = (raw + 65535 - last_raw_id_) % 65535;
    } else {
      delta = raw - last_raw_id_;
    }
    last_raw_id_ = raw;
    if (delta == 0 || delta > 30000) {  // A repeat, or the counter restarted.
      unwrapped_id_ += 1;
      return unwrapped_id_;
    }
    if (delta > 1) {
      const std::lock_guard<std::mutex> lock(mutex_);
      stats_.dropped_by_device += static_cast<int64_t>(delta - 1);
    }
    unwrapped_id_ += static_cast<FrameId>(delta);
    return unwrapped_id_;
  }

  // Adds what the stream counted since the last call to the camera's totals.
  void UpdateStreamCounters() {
    if (stream_ == nullptr) return;
    guint64 completed = 0, failures = 0, underruns = 0;
    arv_stream_get_statistics(stream_, &completed, &failures, &underruns);
    guint64 resent = 0, missing = 0;
    if (ARV_IS_GV_STREAM(stream_)) {
      arv_gv_stream_get_statistics(ARV_GV_STREAM(stream_), &resent, &missing);
    }
    const std::lock_guard<std::mutex> lock(mutex_);
    stats_.underruns += static_cast<int64_t>(underruns - counted_.underruns);
    stats_.resent_packets += static_cast<int64_t>(resent - counted_.resent);
    stats_.missing_packets += static_cast<int64_t>(missing - counted_.missing);
    counted_ = {underruns, resent, missing};
  }

  // The longest a WaitFrame holds the stream between looks at Stop().
  static constexpr TimeNs kPopSliceNs = 100'000'000;

  std::mutex stream_mutex_;  // Guards camera_, stream_ and held_ across threads.
  std::string id_;
  AravisDeviceSettings device_;
  CameraInfo info_;
  CameraSettings settings_;
  bool configured_ = false;
  ArvCamera* camera_ = nullptr;
  ArvStream* stream_ = nullptr;
  gulong control_lost_handler_ = 0;
  std::atomic<bool> control_lost_{false};
  bool streaming_wanted_ = false;
  const PtpNames* ptp_ = nullptr;
  WirePixelFormat wire_format_ = WirePixelFormat::kMono8;
  std::vector<Held> held_;
  std::vector<std::vector<uint16_t>> unpacked_;
  // Frame ids.
  bool resync_frame_id_ = true;
  bool started_once_ = false;
  guint64 last_raw_id_ = 0;
  FrameId unwrapped_id_ = 0;
  int64_t pending_lost_frames_ = 0;  // Frames missed while away, for the next frame id.
  // Reconnects.
  TimeNs disconnected_at_ns_ = 0;
  TimeNs next_attempt_ns_ = 0;
  struct Counted {
    guint64 underruns = 0;
    guint64 resent = 0;
    guint64 missing = 0;
  } counted_;
  mutable std::mutex mutex_;  // Guards stats_, error_, applied_, warnings_.
  CameraStats stats_;
  std::string error_;
  std::map<std::string, std::string> applied_;
  std::vector<std::string> warnings_;
};

class AravisBackend final : public CameraBackend {
 public:
  std::string name() const override { return kAravisBackendName; }

  // Every camera Aravis finds (GigE Vision discovery broadcasts on every interface; USB3 Vision
  // enumerates the bus).
  std::vector<CameraInfo> ListCameras() override {
    std::vector<CameraInfo> cameras;
    arv_update_device_list();
    const unsigned n = arv_get_n_devices();
    for (unsigned i = 0; i < n; ++i) {
      CameraInfo info;
      const std::string address = Text(arv_get_device_address(i));
      info.id = address.empty() ? Text(arv_get_device_id(i)) : address;
      info.name = Text(arv_get_device_id(i));
      info.model = Text(arv_get_device_vendor(i)) + " " + Text(arv_get_device_model(i));
      info.details["vendor"] = Text(arv_get_device_vendor(i));
      info.details["model"] = Text(arv_get_device_model(i));
      info.details["serial"] = Text(arv_get_device_serial_nbr(i));
      info.details["protocol"] = Text(arv_get_device_protocol(i));
      info.details["physical_id"] = Text(arv_get_device_physical_id(i));
      info.details["address"] = address;
      // Open it (unicast, by its address) to read what it offers; a camera another host
      // controls, or one that does not answer, says so.
      AravisCamera camera(address.empty() ? info.name : address, AravisDeviceSettings{});
      if (Status s = camera.Open(); s.ok()) {
        camera.Probe();
        for (const auto& [key, value] : camera.info().details) info.details[key] = value;
        info.width = camera.info().width;
        info.height = camera.info().height;
        info.details["may_open"] = "yes";
      } else {
        info.details["may_open"] = "no: " + s.message();
      }
      cameras.push_back(std::move(info));
    }
    return cameras;
  }

  StatusOr<std::unique_ptr<Camera>> OpenCamera(const std::string& id) override {
    return OpenConfiguredCamera(id, {});
  }

  StatusOr<std::unique_ptr<Camera>> OpenConfiguredCamera(
      const std::string& id, const BackendOptions& device_settings) override {
    if (id.empty()) {
      return Status::Error("aravis: a camera needs an id (IP address, serial, user id or MAC)");
    }
    auto settings = ParseAravisDeviceSettings(device_settings);
    if (!settings.ok()) return Status::Error("camera " + id + ": " + settings.message());
    auto camera = std::make_unique<AravisCamera>(id, *settings);
    if (Status s = camera->Open(); !s.ok()) return s;
    return std::unique_ptr<Camera>(std::move(camera));
  }
};

StatusOr<int64_t> IntOrAuto(const BackendOptions& options, const std::string& key) {
  const auto it = options.find(key);
  if (it != options.end() && it->second == "auto") return int64_t{0};
  return OptionInt(options, key, 0);
}

}  // namespace

Status AravisDeviceSettings::Check() const {
  if (!WirePixelFormatFromName(pixel_format).has_value()) {
    std::vector<std::string> names;
    for (const WirePixelFormat f : AllWirePixelFormats()) {
      names.emplace_back(WirePixelFormatName(f));
    }
    const std::string known = JoinNames(names);
    return Status::Error("settings.pixel_format '" + pixel_format + "' is not one of " + known);
  }
  if (binning != 1 && binning != 2 && binning != 4) {
    return Status::Error("settings.binning must be 1, 2 or 4, got " + std::to_string(binning));
  }
  if (offset_x < 0 || offset_y < 0 || width < 0 || height < 0) {
    return Status::Error("settings: offset_x, offset_y, width and height must be >= 0");
  }
  if (sync != "trigger" && sync != "ptp" && sync != "free-run") {
    return Status::Error("settings.sync must be trigger, ptp or free-run, got '" + sync + "'");
  }
  if (trigger_activation != "RisingEdge" && trigger_activation != "FallingEdge") {
    return Status::Error("settings.trigger_activation must be RisingEdge or FallingEdge, got '" +
                         trigger_activation + "'");
  }
  if (trigger_source.empty() || strobe_line.empty()) {
    return Status::Error("settings: trigger_source and strobe_line must not be empty");
  }
  if (packet_size != 0 && (packet_size < 576 || packet_size > 65535)) {
    return Status::Error("settings.packet_size must be auto or 576..65535 bytes, got " +
                         std::to_string(packet_size));
  }
  if (packet_delay_ns < 0) return Status::Error("settings.packet_delay_ns must be >= 0");
  if (stream_buffers < 2 || stream_buffers > 256) {
    return Status::Error("settings.stream_buffers must be in 2..256, got " +
                         std::to_string(stream_buffers));
  }
  if (socket_buffer_bytes < 0) return Status::Error("settings.socket_buffer_bytes must be >= 0");
  if (!(ptp_timeout_s > 0 && ptp_timeout_s < 3600)) {
    return Status::Error("settings.ptp_timeout_s must be in (0, 3600) s");
  }
  if (!(reconnect_interval_s > 0 && reconnect_interval_s < 3600)) {
    return Status::Error("settings.reconnect_interval_s must be in (0, 3600) s");
  }
  return Status::Ok();
}

StatusOr<AravisDeviceSettings> ParseAravisDeviceSettings(const BackendOptions& options) {
  static const char* const kKeys[] = {"pixel_format",
                                      "binning",
                                      "offset_x",
                                      "offset_y",
                                      "width",
                                      "height",
                                      "sync",
                                      "trigger_source",
                                      "trigger_activation",
                                      "strobe_line",
                                      "packet_size",
                                      "packet_delay_ns",
                                      "stream_buffers",
                                      "socket_buffer_bytes",
                                      "packet_resend",
                                      "ptp_timeout_s",
                                      "reconnect_interval_s"};
  for (const auto& [key, value] : options) {
    if (std::none_of(std::begin(kKeys), std::end(kKeys), [&](const char* k) { return key == k; })) {
      return Status::Error("settings." + key + " is not a setting of the aravis backend");
    }
  }
  AravisDeviceSettings s;
  s.pixel_format = OptionString(options, "pixel_format", s.pixel_format);
  s.sync = OptionString(options, "sync", s.sync);
  s.trigger_source = OptionString(options, "trigger_source", s.trigger_source);
  s.trigger_activation = OptionString(options, "trigger_activation", s.trigger_activation);
  s.strobe_line = OptionString(options, "strobe_line", s.strobe_line);
  const auto int_field = [&](const char* key, auto* field) -> Status {
    auto v = OptionInt(options, key, static_cast<int64_t>(*field));
    if (!v.ok()) return v.status();
    if (*v < 0 || *v > (int64_t{1} << 40)) {
      return Status::Error("settings." + std::string(key) + " is out of range");
    }
    *field = static_cast<std::remove_pointer_t<decltype(field)>>(*v);
    return Status::Ok();
  };
  for (auto [key, field] :
       {std::pair{"binning", &s.binning}, std::pair{"offset_x", &s.offset_x},
        std::pair{"offset_y", &s.offset_y}, std::pair{"width", &s.width},
        std::pair{"height", &s.height}, std::pair{"stream_buffers", &s.stream_buffers}}) {
    if (Status st = int_field(key, field); !st.ok()) return st;
  }
  if (Status st = int_field("packet_delay_ns", &s.packet_delay_ns); !st.ok()) return st;
  for (auto [key, field] : {std::pair{"packet_size", &s.packet_size},
                            std::pair{"socket_buffer_bytes", &s.socket_buffer_bytes}}) {
    auto v = IntOrAuto(options, key);
    if (!v.ok()) return v.status();
    if (*v < 0 || *v > (int64_t{1} << 31)) {
      return Status::Error("settings." + std::string(key) + " is out of range");
    }
    *field = static_cast<int>(*v);
  }
  const std::string resend = OptionString(options, "packet_resend", "true");
  if (resend != "true" && resend != "false") {
    return Status::Error("settings.packet_resend must be true or false, got '" + resend + "'");
  }
  s.packet_resend = resend == "true";
  for (auto [key, field] : {std::pair{"ptp_timeout_s", &s.ptp_timeout_s},
                            std::pair{"reconnect_interval_s", &s.reconnect_interval_s}}) {
    auto v = OptionDouble(options, key, *field);
    if (!v.ok()) return v.status();
    *field = *v;
  }
  if (Status st = s.Check(); !st.ok()) return st;
  return s;
}

void RegisterAravisBackend(BackendRegistry& registry) {
  registry.Register(
      kAravisBackendName,
      [](const BackendOptions& options) -> StatusOr<std::unique_ptr<CameraBackend>> {
        if (!options.empty()) {
          return Status::Error("aravis backend: unknown option '" + options.begin()->first + "'");
        }
        return std::unique_ptr<CameraBackend>(std::make_unique<AravisBackend>());
      });
}

void ShutdownAravis() { arv_shutdown(); }

}  // namespace mocap::acquisition
