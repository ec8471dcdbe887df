// SPDX-License-Identifier: Apache-2.0
// The "files" backend: plays image sequences (one folder per camera) as cameras.
#pragma once

#include <memory>

#include "acquisition/camera_backend.h"

namespace mocap::acquisition {

inline constexpr char kFilesBackendName[] = "files";

// Options:
//   root (required): a folder with one sub-folder per camera, each named as the camera in
//     calibration.toml. Cameras are the sub-folders sorted by name; id = name = folder name.
//   fps (default 120): the recording's frame rate; frame k gets device timestamp k * 1e9 / fps.
// A camera delivers its folder's 8-bit grey PNG / PGM frames (extensions matched
// case-insensitively, other files ignored; colour is converted to grey, 16-bit grey gives a
// Mono16 camera) in file-name order, then end of stream. With CameraSettings::lossless the
// frames come as fast as the consumer takes them; otherwise they are paced at fps.
// Registered by RegisterBuiltinBackends(); use it through the registry.
StatusOr<std::unique_ptr<CameraBackend>> CreateFilesBackend(const BackendOptions& options);

}  // namespace mocap::acquisition
