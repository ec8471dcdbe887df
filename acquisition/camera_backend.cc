// SPDX-License-Identifier: Apache-2.0
// The backend registry, the option helpers shared by backends and CameraSettings::Check.
#include "acquisition/camera_backend.h"

#include <charconv>
#include <cmath>
#include <mutex>
#include <string_view>
#include <system_error>
#include <utility>

#include "acquisition/aravis_backend.h"
#include "acquisition/files_backend.h"
#include "acquisition/internal_util.h"

namespace mocap::acquisition {
namespace {

// Registration normally happens once at start-up, but a mutex keeps a late Register() from
// racing a Create() on another thread. One mutex serves every registry instance.
std::mutex& RegistryMutex() {
  static std::mutex mutex;
  return mutex;
}

// Strips leading and trailing blanks so "120 " from a hand-edited file still parses.
std::string_view Trim(std::string_view text) {
  const auto first = text.find_first_not_of(" \t\r\n");
  if (first == std::string_view::npos) return {};
  const auto last = text.find_last_not_of(" \t\r\n");
  return text.substr(first, last - first + 1);
}

}  // namespace

Status CameraSettings::Check() const {
  if (!std::isfinite(fps) || fps <= 0.0) {
    return Status::Error("camera settings: 'fps' must be positive, got " + std::to_string(fps));
  }
  if (!std::isfinite(exposure_us) || exposure_us < 0.0) {
    return Status::Error("camera settings: 'exposure_us' must be zero or positive, got " +
                         std::to_string(exposure_us));
  }
  if (!std::isfinite(gain_db)) {
    return Status::Error("camera settings: 'gain_db' must be a finite number");
  }
  if (queue_depth < 1 || queue_depth > 1024) {
    return Status::Error("camera settings: 'queue_depth' must be in 1..1024, got " +
                         std::to_string(queue_depth));
  }
  return Status::Ok();
}

BackendRegistry& BackendRegistry::Global() {
  static BackendRegistry registry;
  return registry;
}

void BackendRegistry::Register(const std::string& name, BackendFactory factory) {
  std::lock_guard<std::mutex> lock(RegistryMutex());
  factories_[name] = std::move(factory);
}

bool BackendRegistry::Has(const std::string& name) const {
  std::lock_guard<std::mutex> lock(RegistryMutex());
  return factories_.count(name) > 0;
}

std::vector<std::string> BackendRegistry::Names() const {
  std::lock_guard<std::mutex> lock(RegistryMutex());
  std::vector<std::string> names;
  names.reserve(factories_.size());
  for (const auto& [name, factory] : factories_) names.push_back(name);
  return names;  // std::map keeps them sorted.
}

StatusOr<std::unique_ptr<CameraBackend>> BackendRegistry::Create(
    const std::string& name, const BackendOptions& options) const {
  BackendFactory factory;
  {
    std::lock_guard<std::mutex> lock(RegistryMutex());
    const auto it = factories_.find(name);
    if (it != factories_.end()) factory = it->second;
  }
  if (!factory) {
    std::string known = JoinNames(Names());
    if (known.empty()) known = "none registered";
    return Status::Error("unknown camera backend '" + name + "' (known: " + known + ")");
  }
  // The factory runs outside the lock: it may touch the file system or the network.
  return factory(options);
}

StatusOr<std::unique_ptr<Camera>> CameraBackend::OpenConfiguredCamera(
    const std::string& id, const BackendOptions& device_settings) {
  if (!device_settings.empty()) {
    return Status::Error("backend '" + name() + "' has no device settings, but camera '" + id +
                         "' gives '" + device_settings.begin()->first + "'");
  }
  return OpenCamera(id);
}

void RegisterBuiltinBackends(BackendRegistry& registry) {
  registry.Register(kFilesBackendName, CreateFilesBackend);
  RegisterAravisBackend(registry);
}

StatusOr<double> OptionDouble(const BackendOptions& options, const std::string& key,
                              double fallback) {
  const auto it = options.find(key);
  if (it == options.end()) return fallback;
  const std::string_view text = Trim(it->second);
  double value = 0.0;
  const auto [end, error] = std::from_chars(text.data(), text.data() + text.size(), value);
  if (text.empty() || error == std::errc::invalid_argument || end != text.data() + text.size() ||
      (error == std::errc() && !std::isfinite(value))) {
    return Status::Error("option '" + key + "': '" + it->second + "' is not a number");
  }
  if (error == std::errc::result_out_of_range) {
    return Status::Error("option '" + key + "': '" + it->second + "' is out of range");
  }
  return value;
}

StatusOr<int64_t> OptionInt(const BackendOptions& options, const std::string& key,
                            int64_t fallback) {
  const auto it = options.find(key);
  if (it == options.end()) return fallback;
  std::string_view text = Trim(it->second);
  if (!text.empty() && text.front() == '+') text.remove_prefix(1);  // from_chars rejects '+'.
  int64_t value = 0;
  const auto [end, error] = std::from_chars(text.data(), text.data() + text.size(), value);
  if (text.empty() || error == std::errc::invalid_argument || end != text.data() + text.size()) {
    return Status::Error("option '" + key + "': '" + it->second + "' is not an integer");
  }
  if (error == std::errc::result_out_of_range) {
    return Status::Error("option '" + key + "': '" + it->second + "' is out of range");
  }
  return value;
}

std::string OptionString(const BackendOptions& options, const std::string& key,
                         const std::string& fallback) {
  const auto it = options.find(key);
  return it == options.end() ? fallback : it->second;
}

}  // namespace mocap::acquisition
