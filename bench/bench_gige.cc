// SPDX-License-Identifier: Apache-2.0
// GigE Vision ingest on this machine: K simulated cameras (firmware_sim's GigE Vision server,
// 1280 x 1024 Mono8, free run at F Hz, 8000-byte packets) captured for a few seconds.
//
//   Ours/K/F          the aravis backend with the capture session: every frame detected
//                     (marker centroids), assembled into frame sets.
//   ArvCameraTest/K/F Aravis's own receiver, no detection: K `arv-camera-test-0.8` processes
//                     streaming the same cameras (the baseline, in the same run).
//
// Counters: fps (frames a second over all cameras), MBps (image bytes a second), lost (frames
// the cameras sent that did not arrive complete: sent - completed), and for Ours the ratio of
// its frame rate to the baseline's of the same K and F (measured just before it). The largest
// rig with lost = 0 is what this machine sustains. The server renders every frame on the same
// two cores (5-16 ms a frame), so both columns carry that load; the ratio is the receive path's.
//
// Everything runs in a loopback-only network namespace the program makes for itself before
// main (needs root); nothing leaves the machine.
#include <cstdio>
#include <cstdlib>
#include <map>
#include <memory>
#include <regex>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include <benchmark/benchmark.h>

#include "acquisition/aravis_backend.h"
#include "acquisition/camera_backend.h"
#include "acquisition/capture_session.h"
#include "acquisition/loopback_namespace.h"
#include "firmware_sim/gige_camera.h"
#include "firmware_sim/sim_world.h"

namespace {

using mocap::Status;
namespace acq = mocap::acquisition;
namespace sim = mocap::sim;

constexpr double kSeconds = 3.0;
constexpr int kWidth = 1280, kHeight = 1024;

const Status& Namespace() {
  static const Status status = acq::EnterLoopbackNamespace(9);
  return status;
}
[[maybe_unused]] const bool kNamespaceEntered = Namespace().ok();

std::shared_ptr<const sim::SimWorld> World(int cameras, double fps) {
  sim::SimWorldOptions options;
  options.num_cameras = std::max(cameras, 2);
  options.fps = fps;
  options.seconds = 2;  // Looped by the cameras.
  options.rig.focal_px *= static_cast<double>(kWidth) / options.rig.width;
  options.rig.width = kWidth;
  options.rig.height = kHeight;
  auto world = sim::SimWorld::Create(options);
  if (!world.ok()) return nullptr;
  return std::shared_ptr<const sim::SimWorld>(std::move(world).value());
}

// K cameras of a world at `fps` served on loopback; a null server when that failed.
struct Served {
  std::shared_ptr<const sim::SimWorld> world;
  std::unique_ptr<sim::GigeCameraServer> server;
};
Served Serve(int cameras, double fps) {
  Served served;
  served.world = World(cameras, fps);
  if (served.world == nullptr) return served;
  sim::GigeCameraOptions options;
  options.num_cameras = cameras;
  auto server = sim::GigeCameraServer::Start(served.world, options);
  if (server.ok()) served.server = std::move(server).value();
  return served;
}

int64_t FramesSent(const sim::GigeCameraServer& server) {
  int64_t sent = 0;
  for (int c = 0; c < server.num_cameras(); ++c) sent += server.stream_stats(c).frames_sent;
  return sent;
}

// The baseline's frame rate per (K, F), for the ratio.
std::map<std::pair<int, int>, double>& BaselineFps() {
  static std::map<std::pair<int, int>, double> fps;
  return fps;
}

void ArvCameraTest(benchmark::State& state) {
  if (!Namespace().ok()) return state.SkipWithError(Namespace().message().c_str());
  const int cameras = static_cast<int>(state.range(0));
  const int fps = static_cast<int>(state.range(1));
  for (auto _ : state) {
    Served served = Serve(cameras, fps);
    if (served.server == nullptr) return state.SkipWithError("cannot serve the simulated cameras");
    sim::GigeCameraServer* server = served.server.get();
    std::vector<FILE*> pipes;
    const int64_t sent_before = FramesSent(*server);
    for (int c = 0; c < cameras; ++c) {
      const std::string command = "arv-camera-test-0.8 -n " + server->Address(c) +
                                  " -a -i 8000 -f " + std::to_string(fps) + " --duration " +
                                  std::to_string(static_cast<int>(kSeconds)) + " 2>&1";
      pipes.push_back(popen(command.c_str(), "r"));
    }
    int64_t completed = 0;
    for (FILE* pipe : pipes) {
      if (pipe == nullptr) continue;
      std::string output;
      char buffer[4096];
      size_t n = 0;
      while ((n = fread(buffer, 1, sizeof(buffer), pipe)) > 0) output.append(buffer, n);
      pclose(pipe);
      std::smatch m;
      if (std::regex_search(output, m, std::regex(R"(n_completed_buffers\s*=\s*(\d+))"))) {
        completed += std::stoll(m[1]);
      }
    }
    const int64_t sent = FramesSent(*server) - sent_before;
    state.SetIterationTime(kSeconds);
    const double rate = static_cast<double>(completed) / kSeconds;
    BaselineFps()[{cameras, fps}] = rate;
    state.counters["fps"] = rate;
    state.counters["MBps"] = rate * kWidth * kHeight / 1e6;
    state.counters["lost"] = static_cast<double>(std::max<int64_t>(0, sent - completed));
  }
}

void Ours(benchmark::State& state) {
  if (!Namespace().ok()) return state.SkipWithError(Namespace().message().c_str());
  const int cameras = static_cast<int>(state.range(0));
  const int fps = static_cast<int>(state.range(1));
  for (auto _ : state) {
    Served served = Serve(cameras, fps);
    if (served.server == nullptr) return state.SkipWithError("cannot serve the simulated cameras");
    const auto& world = served.world;
    sim::GigeCameraServer* server = served.server.get();
    acq::BackendRegistry registry;
    acq::RegisterBuiltinBackends(registry);
    auto backend = registry.Create(acq::kAravisBackendName, {});
    if (!backend.ok()) return state.SkipWithError(backend.message().c_str());
    std::vector<std::unique_ptr<acq::Camera>> opened;
    for (int c = 0; c < cameras; ++c) {
      auto camera = (*backend)->OpenConfiguredCamera(
          server->Address(c),
          {{"sync", "free-run"}, {"packet_size", "8000"}, {"stream_buffers", "64"}});
      if (!camera.ok()) return state.SkipWithError(camera.message().c_str());
      opened.push_back(std::move(camera).value());
    }
    acq::CaptureSessionOptions options;
    options.fps = fps;
    options.camera.fps = fps;
    options.camera.exposure_us = world->options().exposure_us;
    auto session = acq::CaptureSession::Start(std::move(opened), options);
    if (!session.ok()) return state.SkipWithError(session.message().c_str());
    // Warm up half a second, then count.
    mocap::FrameSet2D set;
    const auto warm_until = std::chrono::steady_clock::now() + std::chrono::milliseconds(500);
    while (std::chrono::steady_clock::now() < warm_until) (*session)->Next(50'000'000, &set);
    const auto stats_before = (*session)->camera_stats();
    const int64_t sent_before = FramesSent(*server);
    const auto until = std::chrono::steady_clock::now() + std::chrono::duration<double>(kSeconds);
    while (std::chrono::steady_clock::now() < until) (*session)->Next(50'000'000, &set);
    const auto stats_after = (*session)->camera_stats();
    const int64_t sent = FramesSent(*server) - sent_before;
    (*session)->Stop();
    int64_t detected = 0;
    for (size_t c = 0; c < stats_after.size(); ++c) {
      detected += stats_after[c].frames_detected - stats_before[c].frames_detected;
    }
    state.SetIterationTime(kSeconds);
    const double rate = static_cast<double>(detected) / kSeconds;
    state.counters["fps"] = rate;
    state.counters["MBps"] = rate * kWidth * kHeight / 1e6;
    state.counters["lost"] = static_cast<double>(std::max<int64_t>(0, sent - detected));
    const auto baseline = BaselineFps().find({cameras, fps});
    if (baseline != BaselineFps().end() && baseline->second > 0) {
      state.counters["vs_arv"] = rate / baseline->second;
    }
  }
}

// Baseline first, then ours, for each rig.
void Rigs(benchmark::internal::Benchmark* b) {
  for (const int cameras : {1, 2, 4}) {
    for (const int fps : {60, 120}) b->Args({cameras, fps});
  }
}

BENCHMARK(ArvCameraTest)->Apply(Rigs)->Iterations(1)->UseManualTime()->Unit(benchmark::kSecond);
BENCHMARK(Ours)->Apply(Rigs)->Iterations(1)->UseManualTime()->Unit(benchmark::kSecond);

}  // namespace

BENCHMARK_MAIN();
