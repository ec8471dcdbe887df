// SPDX-License-Identifier: Apache-2.0
#include "apps/gige_studio.h"

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <mutex>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include "acquisition/aravis_backend.h"
#include "firmware_sim/gige_camera.h"
#include "firmware_sim/sim_backend.h"

namespace mocap::apps {
namespace {

std::atomic<bool> g_over_gige{false};

using Clock = std::chrono::steady_clock;

class GigeStudioBackend;

// An aravis camera of the simulated studio: tells the backend when it starts and stops, and ends
// its stream once the sync unit's pulse train is over.
class StudioCamera final : public acquisition::ForwardingCamera {
 public:
  StudioCamera(std::unique_ptr<acquisition::Camera> inner, GigeStudioBackend* backend,
               double exposure_us)
      : ForwardingCamera(std::move(inner)), backend_(backend), exposure_us_(exposure_us) {}
  ~StudioCamera() override;

  Status Configure(const acquisition::CameraSettings& settings) override {
    acquisition::CameraSettings at_world = settings;
    at_world.exposure_us = exposure_us_;
    at_world.gain_db = 0;
    return inner().Configure(at_world);
  }
  Status Start() override;
  void Stop() override;
  acquisition::WaitResult WaitFrame(TimeNs timeout_ns, Frame* frame) override;

 private:
  GigeStudioBackend* backend_;
  double exposure_us_;
  int64_t train_ = -1;  // The pulse train this camera's run belongs to.
  int64_t frames_ = 0;  // Frames delivered in this run.
  bool started_ = false;
};

class GigeStudioBackend final : public acquisition::CameraBackend {
 public:
  GigeStudioBackend(std::shared_ptr<const sim::SimWorld> world,
                    std::unique_ptr<sim::GigeCameraServer> server,
                    std::unique_ptr<acquisition::CameraBackend> aravis)
      : world_(std::move(world)), server_(std::move(server)), aravis_(std::move(aravis)) {}
  ~GigeStudioBackend() override {
    {
      const std::lock_guard<std::mutex> lock(mutex_);
      stop_ = true;
    }
    cv_.notify_all();
    if (sync_.joinable()) sync_.join();
  }

  std::string name() const override { return "aravis (simulated GigE Vision studio)"; }

  std::vector<acquisition::CameraInfo> ListCameras() override {
    std::vector<acquisition::CameraInfo> cameras;
    for (int i = 0; i < server_->num_cameras(); ++i) {
      acquisition::CameraInfo info;
      info.id = server_->Address(i);
      info.name = server_->UserId(i);
      info.width = world_->cameras()[static_cast<size_t>(i)].intrinsics().width;
      info.height = world_->cameras()[static_cast<size_t>(i)].intrinsics().height;
      cameras.push_back(std::move(info));
    }
    return cameras;
  }

  StatusOr<std::unique_ptr<acquisition::Camera>> OpenCamera(const std::string& id) override {
    auto camera = aravis_->OpenConfiguredCamera(id, GigeStudioDeviceSettings());
    if (!camera.ok()) return camera.status();
    {
      const std::lock_guard<std::mutex> lock(mutex_);
      ++opened_;
    }
    return std::unique_ptr<acquisition::Camera>(std::make_unique<StudioCamera>(
        std::move(camera).value(), this, world_->options().exposure_us));
  }

  // Camera lifecycle, from StudioCamera. Returns the train its run belongs to.
  int64_t Started() {
    std::unique_lock<std::mutex> lock(mutex_);
    ++started_;
    if (started_ == opened_ && !train_running_) {
      // Every opened camera is waiting for pulses: the sync unit fires a train.
      if (sync_.joinable()) sync_.join();
      train_running_ = true;
      ++train_;
      sync_ = std::thread([this] { FireTrain(); });
    }
    return train_running_ ? train_ : train_ + 1;
  }
  void Stopped() {
    const std::lock_guard<std::mutex> lock(mutex_);
    --started_;
  }
  void Closed() {
    const std::lock_guard<std::mutex> lock(mutex_);
    --opened_;
  }
  // Whether `train` is over, and since when.
  bool TrainOver(int64_t train, Clock::time_point* since) {
    const std::lock_guard<std::mutex> lock(mutex_);
    if (train < train_ || (train == train_ && !train_running_)) {
      *since = train == train_ ? train_end_ : Clock::time_point{};
      return true;
    }
    return false;
  }
  int64_t pulses() const { return world_->num_frames(); }

 private:
  // The sync unit: one pulse on every camera's Line0 per frame period, world.num_frames() of
  // them, on the steady clock.
  void FireTrain() {
    const auto period = std::chrono::duration_cast<Clock::duration>(
        std::chrono::duration<double>(1.0 / world_->fps()));
    // A little time for the last camera's stream to be listening.
    auto next = Clock::now() + std::chrono::milliseconds(50);
    for (int64_t k = 0; k < world_->num_frames(); ++k) {
      {
        std::unique_lock<std::mutex> lock(mutex_);
        if (cv_.wait_until(lock, next, [this] { return stop_; })) break;
      }
      server_->FireLineTrigger();
      next += period;
    }
    const std::lock_guard<std::mutex> lock(mutex_);
    train_running_ = false;
    train_end_ = Clock::now();
  }

  std::shared_ptr<const sim::SimWorld> world_;
  std::unique_ptr<sim::GigeCameraServer> server_;
  std::unique_ptr<acquisition::CameraBackend> aravis_;
  std::mutex mutex_;
  std::condition_variable cv_;
  std::thread sync_;
  int opened_ = 0;
  int started_ = 0;
  int64_t train_ = -1;
  bool train_running_ = false;
  bool stop_ = false;
  Clock::time_point train_end_;
};

StudioCamera::~StudioCamera() {
  Stop();
  backend_->Closed();
}

Status StudioCamera::Start() {
  if (Status s = inner().Start(); !s.ok()) return s;
  frames_ = 0;
  started_ = true;
  train_ = backend_->Started();
  return Status::Ok();
}

void StudioCamera::Stop() {
  inner().Stop();
  if (started_) backend_->Stopped();
  started_ = false;
}

acquisition::WaitResult StudioCamera::WaitFrame(TimeNs timeout_ns, Frame* frame) {
  const auto deadline = Clock::now() + std::chrono::nanoseconds(timeout_ns);
  while (true) {
    Clock::time_point over_since;
    if (backend_->TrainOver(train_, &over_since)) {
      // Every pulse has been fired: the frames still on the way arrive within milliseconds.
      if (frames_ >= backend_->pulses() ||
          Clock::now() - over_since > std::chrono::milliseconds(500)) {
        return acquisition::WaitResult::kEndOfStream;
      }
    }
    const TimeNs left =
        std::chrono::duration_cast<std::chrono::nanoseconds>(deadline - Clock::now()).count();
    if (left <= 0) return acquisition::WaitResult::kTimeout;
    const acquisition::WaitResult r = inner().WaitFrame(std::min<TimeNs>(left, 100'000'000), frame);
    if (r == acquisition::WaitResult::kFrame) {
      ++frames_;
      return r;
    }
    if (r != acquisition::WaitResult::kTimeout) return r;
  }
}

}  // namespace

void SetStudioOverGige(bool over_gige) { g_over_gige = over_gige; }
bool StudioOverGige() { return g_over_gige; }

acquisition::BackendOptions GigeStudioDeviceSettings() {
  return {
      {"sync", "trigger"},      {"trigger_source", "Line0"}, {"trigger_activation", "RisingEdge"},
      {"strobe_line", "Line1"}, {"pixel_format", "Mono8"},   {"packet_size", "8000"},
      {"stream_buffers", "64"}};
}

StatusOr<std::unique_ptr<acquisition::CameraBackend>> MakeStudioBackend(
    std::shared_ptr<const sim::SimWorld> world) {
  if (!StudioOverGige()) return sim::MakeSimBackend(std::move(world));
  auto server = sim::GigeCameraServer::Start(world, sim::GigeCameraOptions{});
  if (!server.ok()) return Status::Error("simulated GigE cameras: " + server.message());
  acquisition::BackendRegistry registry;
  acquisition::RegisterBuiltinBackends(registry);
  auto aravis = registry.Create(acquisition::kAravisBackendName, {});
  if (!aravis.ok()) return aravis.status();
  return std::unique_ptr<acquisition::CameraBackend>(std::make_unique<GigeStudioBackend>(
      std::move(world), std::move(server).value(), std::move(aravis).value()));
}

}  // namespace mocap::apps
