// SPDX-License-Identifier: Apache-2.0
// `mocap sim cameras`: the simulated rig served as GigE Vision cameras on 127.0.0.N inside a
// loopback-only network namespace of its own, until Ctrl-C or --seconds.
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <memory>
#include <string>
#include <thread>

#include <fmt/format.h>

#include "acquisition/loopback_namespace.h"
#include "apps/commands.h"
#include "apps/studio.h"
#include "core/types.h"
#include "firmware_sim/gige_camera.h"
#include "firmware_sim/motion.h"
#include "firmware_sim/sim_world.h"

namespace mocap::apps {
namespace {

volatile std::sig_atomic_t g_stop_signal = 0;
extern "C" void OnStopSignal(int signal) { g_stop_signal = signal; }

int Fail(const std::string& message) {
  std::fprintf(stderr, "mocap sim cameras: %s\n", message.c_str());
  return 1;
}

}  // namespace

Status SimCamerasOptions::Check() const {
  if (count < 1 || count > kMaxCameras) {
    return Status::Error(fmt::format("--count must be in 1..{}, got {}", kMaxCameras, count));
  }
  if (fps != 0 && !(fps > 0 && fps <= 1000)) {
    return Status::Error(fmt::format("--fps must be in (0, 1000] Hz, got {}", fps));
  }
  if (!(seconds >= 0)) return Status::Error(fmt::format("--seconds must be >= 0, got {}", seconds));
  const std::vector<std::string>& motions = sim::MotionClipNames();
  if (std::find(motions.begin(), motions.end(), motion) == motions.end()) {
    std::string known;
    for (const std::string& n : motions) known += (known.empty() ? "" : ", ") + n;
    return Status::Error("--motion: unknown motion '" + motion + "' (known: " + known + ")");
  }
  return Status::Ok();
}

int RunSimCameras(const SimCamerasOptions& options) {
  if (Status s = options.Check(); !s.ok()) return Fail(s.message());
  // First, while the process has one thread: a network of its own with 127.0.0.1 .. N+1.
  if (Status s = acquisition::EnterLoopbackNamespace(options.count + 1); !s.ok()) {
    return Fail(s.message());
  }
  sim::SimWorldOptions world_options;
  if (Status s = ApplyStudioOptions(options.ideal, options.sim_options, &world_options); !s.ok()) {
    return Fail(s.message());
  }
  world_options.motion = options.motion;
  if (options.fps > 0) world_options.fps = options.fps;
  // The default rig (8 cameras on the ring), of which --count picks the first; a larger rig
  // when more are asked.
  world_options.num_cameras = std::max(world_options.num_cameras, options.count);
  StatusOr<std::unique_ptr<sim::SimWorld>> world = sim::SimWorld::Create(world_options);
  if (!world.ok()) return Fail(world.message());
  std::shared_ptr<const sim::SimWorld> shared(std::move(*world));
  struct sigaction action {};
  action.sa_handler = OnStopSignal;
  sigemptyset(&action.sa_mask);
  sigaction(SIGINT, &action, nullptr);
  sigaction(SIGTERM, &action, nullptr);

  sim::GigeCameraOptions server_options;
  server_options.num_cameras = options.count;
  StatusOr<std::unique_ptr<sim::GigeCameraServer>> server =
      sim::GigeCameraServer::Start(shared, server_options);
  if (!server.ok()) return Fail(server.message());
  const sim::GigeCameraServer& cameras = **server;
  std::printf("serving %d simulated GigE Vision cameras (%s, %g Hz, %lld frames looped)\n",
              cameras.num_cameras(), options.motion.c_str(), shared->fps(),
              static_cast<long long>(shared->num_frames()));
  for (int i = 0; i < cameras.num_cameras(); ++i) {
    const Intrinsics& in = shared->cameras()[static_cast<size_t>(i)].intrinsics();
    std::printf("  %-10s serial %s  user id %-8s MAC %s  %dx%d\n", cameras.Address(i).c_str(),
                cameras.Serial(i).c_str(), cameras.UserId(i).c_str(), cameras.Mac(i).c_str(),
                in.width, in.height);
  }
  std::printf(
      "they live in this process's network namespace; from another shell:\n"
      "  nsenter --net=/proc/%d/ns/net arv-camera-test-0.8 -n %s --duration 5 -a\n",
      static_cast<int>(getpid()), cameras.Address(0).c_str());
  std::printf("%s\n", options.seconds > 0 ? fmt::format("serving for {} s", options.seconds).c_str()
                                          : "Ctrl-C stops");
  std::fflush(stdout);

  const auto start = std::chrono::steady_clock::now();
  while (g_stop_signal == 0) {
    if (options.seconds > 0 &&
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count() >=
            options.seconds) {
      break;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  int64_t frames = 0;
  for (int i = 0; i < cameras.num_cameras(); ++i) frames += cameras.frames_sent(i);
  server->reset();
  std::printf("stopped%s: %lld frames sent\n", g_stop_signal != 0 ? " (signal)" : "",
              static_cast<long long>(frames));
  return 0;
}

}  // namespace mocap::apps
