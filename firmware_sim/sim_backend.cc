// SPDX-License-Identifier: Apache-2.0
// The sim backend: SimCamera (a PooledCamera rendering SimWorld frames) and its registration.
#include "firmware_sim/sim_backend.h"

#include <charconv>
#include <set>
#include <string>
#include <utility>
#include <vector>

#include "acquisition/internal_util.h"
#include "acquisition/pooled_camera.h"

namespace mocap::sim {
namespace {

using acquisition::BackendOptions;
using acquisition::CameraInfo;

std::string DoubleToString(double value) {
  char buffer[64];
  const auto result = std::to_chars(buffer, buffer + sizeof(buffer), value);
  return std::string(buffer, result.ptr);
}

class SimCamera final : public acquisition::PooledCamera {
 public:
  SimCamera(CameraInfo info, std::shared_ptr<const SimWorld> world, int index)
      : PooledCamera(std::move(info)), world_(std::move(world)), index_(index) {}
  ~SimCamera() override { Stop(); }

 protected:
  ProduceResult ProduceFrame(int64_t sequence, uint8_t* pixels, int stride_bytes, Frame* frame,
                             std::string* /*error*/) override {
    if (sequence >= world_->num_frames()) return ProduceResult::kEndOfStream;
    if (world_->IsDropped(index_, sequence)) return ProduceResult::kSkip;
    world_->Render(index_, sequence, pixels, stride_bytes, &truth_);
    frame->device_timestamp_ns = world_->DeviceTimestampNs(index_, sequence);
    // host_receive_ns is stamped by PooledCamera once the frame is rendered.
    frame->frame_id = sequence;
    frame->camera_id = index_;
    return ProduceResult::kFrame;
  }

  void PaceBeforeFrame(int64_t sequence) override {
    if (world_->options().realtime) PaceToTimestamp(world_->ExposureTimeNs(sequence));
  }

 private:
  std::shared_ptr<const SimWorld> world_;
  int index_;
  std::vector<MarkerView> truth_;  // Reused every frame.
};

class SimBackend final : public acquisition::CameraBackend {
 public:
  explicit SimBackend(std::shared_ptr<const SimWorld> world) : world_(std::move(world)) {}

  std::string name() const override { return kSimBackendName; }

  std::vector<CameraInfo> ListCameras() override {
    std::vector<CameraInfo> cameras;
    for (int i = 0; i < world_->num_cameras(); ++i) cameras.push_back(Info(i));
    return cameras;
  }

  StatusOr<std::unique_ptr<acquisition::Camera>> OpenCamera(const std::string& id) override {
    int index = -1;
    const auto [end, error] = std::from_chars(id.data(), id.data() + id.size(), index);
    if (id.empty() || error != std::errc() || end != id.data() + id.size() || index < 0 ||
        index >= world_->num_cameras()) {
      return Status::Error("sim: no camera '" + id + "' (ids are 0.." +
                           std::to_string(world_->num_cameras() - 1) + ")");
    }
    return std::unique_ptr<acquisition::Camera>(new SimCamera(Info(index), world_, index));
  }

 private:
  CameraInfo Info(int i) const {
    CameraInfo info;
    const CameraModel& camera = world_->cameras()[static_cast<size_t>(i)];
    info.id = std::to_string(i);
    info.name = camera.name();
    info.model = "mocap firmware_sim";
    info.width = camera.intrinsics().width;
    info.height = camera.intrinsics().height;
    info.format = PixelFormat::kMono8;
    return info;
  }

  std::shared_ptr<const SimWorld> world_;
};

}  // namespace

StatusOr<SimWorldOptions> SimWorldOptionsFromBackendOptions(const BackendOptions& options) {
  static const std::set<std::string> kKeys = {"cameras",
                                              "fps",
                                              "seconds",
                                              "motion",
                                              "marker_set",
                                              "seed",
                                              "drop_probability",
                                              "clock_offset_max_us",
                                              "clock_jitter_us",
                                              "realtime",
                                              "empty_volume",
                                              "scene",
                                              "wand",
                                              "floor_frame"};
  for (const auto& [key, value] : options) {
    if (kKeys.count(key) == 0) {
      return Status::Error("sim: unknown option '" + key +
                           "' (known: " + acquisition::JoinNames(kKeys) + ")");
    }
  }
  SimWorldOptions out;
  const auto cameras = acquisition::OptionInt(options, "cameras", out.num_cameras);
  if (!cameras.ok()) return cameras.status();
  if (*cameras < 2 || *cameras > kMaxCameras) {
    return Status::Error("sim: option 'cameras' must be in 2.." + std::to_string(kMaxCameras));
  }
  out.num_cameras = static_cast<int>(*cameras);
  const auto seed = acquisition::OptionInt(options, "seed", static_cast<int64_t>(out.seed));
  if (!seed.ok()) return seed.status();
  if (*seed < 0) return Status::Error("sim: option 'seed' must be >= 0");
  out.seed = static_cast<uint64_t>(*seed);
  struct DoubleKey {
    const char* key;
    double* field;
  };
  for (const DoubleKey& d : {DoubleKey{"fps", &out.fps}, DoubleKey{"seconds", &out.seconds},
                             DoubleKey{"drop_probability", &out.drop_probability},
                             DoubleKey{"clock_offset_max_us", &out.clock_offset_max_us},
                             DoubleKey{"clock_jitter_us", &out.clock_jitter_us}}) {
    const auto value = acquisition::OptionDouble(options, d.key, *d.field);
    if (!value.ok()) return value.status();
    *d.field = *value;
  }
  out.motion = acquisition::OptionString(options, "motion", out.motion);
  out.marker_set = acquisition::OptionString(options, "marker_set", out.marker_set);
  out.scene = acquisition::OptionString(options, "scene", out.scene);
  out.wand = acquisition::OptionString(options, "wand", out.wand);
  out.floor_frame = acquisition::OptionString(options, "floor_frame", out.floor_frame);
  for (const auto& [key, field] :
       {std::pair<const char*, bool*>{"realtime", &out.realtime},
        std::pair<const char*, bool*>{"empty_volume", &out.empty_volume}}) {
    const std::string value = acquisition::OptionString(options, key, *field ? "1" : "0");
    if (value == "1" || value == "true") {
      *field = true;
    } else if (value == "0" || value == "false") {
      *field = false;
    } else {
      return Status::Error(std::string("sim: option '") + key + "': '" + value + "' is not 0 or 1");
    }
  }
  if (Status s = out.Check(); !s.ok()) return s;
  return out;
}

BackendOptions ToBackendOptions(const SimWorldOptions& options) {
  return {{"cameras", std::to_string(options.num_cameras)},
          {"fps", DoubleToString(options.fps)},
          {"seconds", DoubleToString(options.seconds)},
          {"motion", options.motion},
          {"marker_set", options.marker_set},
          {"seed", std::to_string(options.seed)},
          {"drop_probability", DoubleToString(options.drop_probability)},
          {"clock_offset_max_us", DoubleToString(options.clock_offset_max_us)},
          {"clock_jitter_us", DoubleToString(options.clock_jitter_us)},
          {"realtime", options.realtime ? "1" : "0"},
          {"empty_volume", options.empty_volume ? "1" : "0"},
          {"scene", options.scene},
          {"wand", options.wand},
          {"floor_frame", options.floor_frame}};
}

std::unique_ptr<acquisition::CameraBackend> MakeSimBackend(std::shared_ptr<const SimWorld> world) {
  return std::make_unique<SimBackend>(std::move(world));
}

void RegisterSimBackend(acquisition::BackendRegistry& registry) {
  registry.Register(
      kSimBackendName,
      [](const BackendOptions& options) -> StatusOr<std::unique_ptr<acquisition::CameraBackend>> {
        StatusOr<SimWorldOptions> sim_options = SimWorldOptionsFromBackendOptions(options);
        if (!sim_options.ok()) return sim_options.status();
        StatusOr<std::unique_ptr<SimWorld>> world = SimWorld::Create(*sim_options);
        if (!world.ok()) return world.status();
        return MakeSimBackend(std::shared_ptr<const SimWorld>(std::move(world).value()));
      });
}

}  // namespace mocap::sim
