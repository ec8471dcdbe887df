// SPDX-License-Identifier: Apache-2.0
// rig.toml reading, checking and writing.
#include "core/rig_config.h"

#include <filesystem>
#include <set>
#include <sstream>
#include <utility>

#include "core/atomic_file.h"
#include "core/toml_fields.h"

namespace mocap {
namespace {

Status ReadCamera(const toml::table& table, const std::string& where, RigCameraConfig* camera) {
  using namespace toml_fields;
  if (Status s = ReadString(table, "backend", false, where, &camera->backend); !s.ok()) return s;
  if (Status s = ReadString(table, "id", false, where, &camera->id); !s.ok()) return s;
  if (Status s = ReadNumber(table, "exposure_us", false, where, &camera->exposure_us); !s.ok()) {
    return s;
  }
  if (Status s = ReadNumber(table, "gain_db", false, where, &camera->gain_db); !s.ok()) return s;
  if (Status s = ReadInt(table, "threshold", false, where, &camera->threshold); !s.ok()) return s;
  if (Status s = ReadString(table, "mask", false, where, &camera->mask); !s.ok()) return s;
  if (Status s = ReadInt(table, "width", true, where, &camera->width); !s.ok()) return s;
  if (Status s = ReadInt(table, "height", true, where, &camera->height); !s.ok()) return s;
  if (Status s = ReadNumber(table, "focal_px", true, where, &camera->focal_px); !s.ok()) return s;
  if (Status s = ReadNumber(table, "cx_px", false, where, &camera->cx_px); !s.ok()) return s;
  if (Status s = ReadNumber(table, "cy_px", false, where, &camera->cy_px); !s.ok()) return s;
  if (const toml::node* node = table.get("distortion")) {
    const toml::array* array = node->as_array();
    if (array == nullptr || (array->size() != 4 && array->size() != 5)) {
      return Status::Error(where + "'distortion' must be [k1, k2, p1, p2] or [k1, k2, p1, p2, k3]");
    }
    double values[5] = {0, 0, 0, 0, 0};
    for (size_t i = 0; i < array->size(); ++i) {
      const toml::node* element = array->get(i);
      if (element == nullptr || !element->is_number()) {
        return Status::Error(where + "'distortion' element " + std::to_string(i) +
                             " must be a number");
      }
      values[i] = element->value<double>().value_or(0.0);
    }
    camera->distortion = Distortion{values[0], values[1], values[2], values[3], values[4]};
  }
  if (const toml::node* node = table.get("settings")) {
    const toml::table* settings = node->as_table();
    if (settings == nullptr) return Status::Error(where + "'settings' must be a table");
    for (const auto& [key, value] : *settings) {
      const std::string name(key.str());
      if (const auto* text = value.as_string()) {
        camera->settings[name] = text->get();
      } else if (const auto* integer = value.as_integer()) {
        camera->settings[name] = std::to_string(integer->get());
      } else if (const auto* number = value.as_floating_point()) {
        std::ostringstream out;
        out.precision(17);
        out << number->get();
        camera->settings[name] = out.str();
      } else if (const auto* flag = value.as_boolean()) {
        camera->settings[name] = flag->get() ? "true" : "false";
      } else {
        return Status::Error(where + "settings." + name +
                             " must be a string, a number or a boolean");
      }
    }
  }
  return Status::Ok();
}

Status CameraError(size_t index, const RigCameraConfig& camera, const std::string& what) {
  return Status::Error("rig: camera " + std::to_string(index) + " (" + camera.name + "): " + what);
}

}  // namespace

const char* SyncModeName(SyncMode mode) {
  switch (mode) {
    case SyncMode::kTrigger:
      return "trigger";
    case SyncMode::kPtp:
      return "ptp";
    case SyncMode::kFreeRun:
      return "free-run";
  }
  return "trigger";
}

Intrinsics RigCameraConfig::NominalIntrinsics() const {
  Intrinsics intrinsics;
  intrinsics.width = width;
  intrinsics.height = height;
  intrinsics.fx = intrinsics.fy = focal_px;
  intrinsics.cx = cx_px >= 0 ? cx_px : 0.5 * (width - 1);
  intrinsics.cy = cy_px >= 0 ? cy_px : 0.5 * (height - 1);
  intrinsics.distortion = distortion;
  return intrinsics;
}

Status RigConfig::Check() const {
  if (!(rate_hz > 0 && rate_hz <= 10000)) {
    return Status::Error("rig: 'rate_hz' must be in (0, 10000], got " + std::to_string(rate_hz));
  }
  if (cameras.empty()) return Status::Error("rig: no cameras ([[camera]] tables)");
  std::set<std::string> names;
  for (size_t i = 0; i < cameras.size(); ++i) {
    const RigCameraConfig& camera = cameras[i];
    if (camera.name.empty()) return CameraError(i, camera, "'name' must not be empty");
    if (!names.insert(camera.name).second) {
      return CameraError(i, camera, "'name' is used by an earlier camera");
    }
    if (camera.backend.empty()) return CameraError(i, camera, "'backend' must not be empty");
    if (camera.width <= 0 || camera.height <= 0) {
      return CameraError(i, camera, "'width' and 'height' must be positive");
    }
    if (!(camera.focal_px > 0)) return CameraError(i, camera, "'focal_px' must be positive");
    if (camera.threshold < 0 || camera.threshold > 254) {
      return CameraError(i, camera, "'threshold' must be in 0..254");
    }
    if (!(camera.exposure_us > 0)) return CameraError(i, camera, "'exposure_us' must be positive");
  }
  if (volume_world_mm) {
    const Eigen::Vector3d& lo = volume_world_mm->min();
    const Eigen::Vector3d& hi = volume_world_mm->max();
    if (!lo.allFinite() || !hi.allFinite() || !(lo.array() < hi.array()).all()) {
      return Status::Error(
          "rig: [volume] 'min_mm' must be below 'max_mm' on every axis (x, y, z in mm)");
    }
  }
  return Status::Ok();
}

int RigConfig::IndexOf(const std::string& camera_name) const {
  for (size_t i = 0; i < cameras.size(); ++i) {
    if (cameras[i].name == camera_name) return static_cast<int>(i);
  }
  return -1;
}

std::string RigConfig::MaskPath(int camera) const {
  const std::string& mask = cameras[static_cast<size_t>(camera)].mask;
  if (mask.empty()) return "";
  const std::filesystem::path path(mask);
  if (path.is_absolute() || folder.empty()) return mask;
  return (std::filesystem::path(folder) / path).string();
}

StatusOr<RigConfig> ReadRigConfig(const std::string& path) {
  using namespace toml_fields;
  StatusOr<toml::table> root = ParseFile(path);
  if (!root.ok()) return root.status();
  const std::string where = path + ": ";
  RigConfig rig;
  rig.folder = std::filesystem::path(path).parent_path().string();
  if (Status s = ReadString(*root, "name", false, where, &rig.name); !s.ok()) return s;
  if (Status s = ReadNumber(*root, "rate_hz", false, where, &rig.rate_hz); !s.ok()) return s;
  std::string sync = SyncModeName(rig.sync);
  if (Status s = ReadString(*root, "sync", false, where, &sync); !s.ok()) return s;
  if (sync == "trigger") {
    rig.sync = SyncMode::kTrigger;
  } else if (sync == "ptp") {
    rig.sync = SyncMode::kPtp;
  } else if (sync == "free-run") {
    rig.sync = SyncMode::kFreeRun;
  } else {
    return Status::Error(where + "'sync' must be \"trigger\", \"ptp\" or \"free-run\", got \"" +
                         sync + "\"");
  }
  if (const toml::node* node = root->get("discovery_interfaces")) {
    const toml::array* array = node->as_array();
    if (array == nullptr) {
      return Status::Error(where + "'discovery_interfaces' must be an array of strings");
    }
    for (size_t i = 0; i < array->size(); ++i) {
      const auto* name = array->get(i)->as_string();
      if (name == nullptr) {
        return Status::Error(where + "'discovery_interfaces' element " + std::to_string(i) +
                             " must be a string");
      }
      rig.discovery_interfaces.push_back(name->get());
    }
  }
  if (const toml::node* node = root->get("volume")) {
    const toml::table* volume = node->as_table();
    if (volume == nullptr) return Status::Error(where + "'volume' must be a table ([volume])");
    const std::string volume_where = where + "[volume] ";
    Eigen::Vector3d lo, hi;
    if (Status s = ReadVector3(*volume, "min_mm", true, volume_where, &lo); !s.ok()) return s;
    if (Status s = ReadVector3(*volume, "max_mm", true, volume_where, &hi); !s.ok()) return s;
    rig.volume_world_mm = Eigen::AlignedBox3d(lo, hi);
  }
  StatusOr<const toml::array*> cameras = TableArray(*root, "camera", true, where);
  if (!cameras.ok()) return cameras.status();
  for (size_t i = 0; i < (*cameras)->size(); ++i) {
    const toml::table& table = *(*cameras)->get(i)->as_table();
    RigCameraConfig camera;
    const std::string index_where = where + "camera " + std::to_string(i) + ": ";
    if (Status s = ReadString(table, "name", true, index_where, &camera.name); !s.ok()) return s;
    const std::string camera_where =
        where + "camera " + std::to_string(i) + " (" + camera.name + "): ";
    if (Status s = ReadCamera(table, camera_where, &camera); !s.ok()) return s;
    rig.cameras.push_back(std::move(camera));
  }
  if (Status s = rig.Check(); !s.ok()) return Status::Error(where + s.message());
  return rig;
}

Status WriteRigConfig(const std::string& path, const RigConfig& rig) {
  if (Status s = rig.Check(); !s.ok()) return Status::Error(path + ": " + s.message());
  toml::table root;
  if (!rig.name.empty()) root.insert("name", rig.name);
  root.insert("rate_hz", rig.rate_hz);
  root.insert("sync", SyncModeName(rig.sync));
  toml::array interfaces;
  for (const std::string& name : rig.discovery_interfaces) interfaces.push_back(name);
  root.insert("discovery_interfaces", std::move(interfaces));
  toml::array cameras;
  for (const RigCameraConfig& camera : rig.cameras) {
    toml::table table;
    table.insert("name", camera.name);
    table.insert("backend", camera.backend);
    table.insert("id", camera.id);
    table.insert("exposure_us", camera.exposure_us);
    table.insert("gain_db", camera.gain_db);
    table.insert("threshold", camera.threshold);
    if (!camera.mask.empty()) table.insert("mask", camera.mask);
    table.insert("width", camera.width);
    table.insert("height", camera.height);
    table.insert("focal_px", camera.focal_px);
    if (camera.cx_px >= 0) table.insert("cx_px", camera.cx_px);
    if (camera.cy_px >= 0) table.insert("cy_px", camera.cy_px);
    const Distortion& d = camera.distortion;
    if (!d.IsZero()) table.insert("distortion", toml::array{d.k1, d.k2, d.p1, d.p2, d.k3});
    if (!camera.settings.empty()) {
      toml::table settings;
      for (const auto& [key, value] : camera.settings) settings.insert(key, value);
      table.insert("settings", std::move(settings));
    }
    cameras.push_back(std::move(table));
  }
  root.insert("camera", std::move(cameras));
  if (rig.volume_world_mm) {
    const Eigen::Vector3d& lo = rig.volume_world_mm->min();
    const Eigen::Vector3d& hi = rig.volume_world_mm->max();
    root.insert("volume", toml::table{{"min_mm", toml::array{lo.x(), lo.y(), lo.z()}},
                                      {"max_mm", toml::array{hi.x(), hi.y(), hi.z()}}});
  }
  std::ostringstream text;
  text << "# rig.toml: the cameras of this rig (see core/rig_config.h for every field).\n"
       << root << "\n";
  return WriteFileAtomically(path, text.str());
}

}  // namespace mocap
