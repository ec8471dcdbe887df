// SPDX-License-Identifier: Apache-2.0
// `mocap devices`: every camera the hardware backends can see, what each offers and whether
// this host may open it.
#include <cstdio>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "acquisition/aravis_backend.h"
#include "acquisition/camera_backend.h"
#include "apps/commands.h"

namespace mocap::apps {
namespace {

std::string Detail(const acquisition::CameraInfo& info, const std::string& key) {
  const auto it = info.details.find(key);
  return it == info.details.end() || it->second.empty() ? "-" : it->second;
}

}  // namespace

int RunDevices(const DevicesOptions& options) {
  acquisition::BackendRegistry registry;
  acquisition::RegisterBuiltinBackends(registry);
  nlohmann::json out = nlohmann::json::array();
  int found = 0;
  // The backends that talk to hardware (the simulated and file backends have nothing to find).
  for (const std::string& name : {std::string(acquisition::kAravisBackendName)}) {
    auto backend = registry.Create(name, {});
    if (!backend.ok()) {
      std::fprintf(stderr, "mocap devices: backend %s: %s\n", name.c_str(),
                   backend.message().c_str());
      continue;
    }
    if (!options.json) {
      std::fprintf(stderr,
                   "mocap devices: looking for %s cameras (GigE Vision discovery on every "
                   "interface, USB3 Vision on the bus)…\n",
                   name.c_str());
    }
    for (const acquisition::CameraInfo& info : (*backend)->ListCameras()) {
      ++found;
      nlohmann::json entry = {{"backend", name},
                              {"id", info.id},
                              {"name", info.name},
                              {"width", info.width},
                              {"height", info.height}};
      for (const auto& [key, value] : info.details) entry[key] = value;
      out.push_back(entry);
      if (options.json) continue;
      std::printf("%s %s  %s %s  serial %s  firmware %s  %s", name.c_str(), info.id.c_str(),
                  Detail(info, "vendor").c_str(), Detail(info, "model").c_str(),
                  Detail(info, "serial").c_str(), Detail(info, "firmware").c_str(),
                  Detail(info, "protocol").c_str());
      if (info.details.count("interface") != 0) {
        std::printf(" via %s (%s, MTU %s), packet size %s", Detail(info, "interface").c_str(),
                    Detail(info, "interface_address").c_str(), Detail(info, "mtu").c_str(),
                    Detail(info, "packet_size").c_str());
      }
      std::printf(
          "\n    sensor %s, image %dx%d, formats %s; trigger %s, PTP %s, strobe output %s; "
          "may open: %s\n",
          Detail(info, "sensor").c_str(), info.width, info.height,
          Detail(info, "pixel_formats").c_str(), Detail(info, "trigger").c_str(),
          Detail(info, "ptp").c_str(), Detail(info, "strobe").c_str(),
          Detail(info, "may_open").c_str());
    }
  }
  acquisition::ShutdownAravis();
  if (options.json) {
    std::printf("%s\n", out.dump(2).c_str());
  } else if (found == 0) {
    std::printf(
        "no cameras found (GigE Vision: is the camera on a network interface of this "
        "host, in its subnet? USB3 Vision: plugged in, and may this user open it?)\n");
  }
  return 0;
}

}  // namespace mocap::apps
