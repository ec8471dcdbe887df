// SPDX-License-Identifier: Apache-2.0
// The simulated camera rig: N cameras on a ring around the capture volume, looking at its
// centre, with realistic wide-lens intrinsics and Brown–Conrady distortion, seeded.
#pragma once

#include <cstdint>
#include <vector>

#include "core/camera.h"
#include "core/status.h"

namespace mocap::sim {

struct RigOptions {
  int num_cameras = 8;
  int width = 2048;                // px
  int height = 1088;               // px
  double ring_radius_mm = 4000;    // Horizontal distance of the cameras from the volume centre.
  double mount_height_mm = 2500;   // Camera height above the floor.
  double aim_height_mm = 900;      // Height of the point every camera looks at (volume centre).
  double focal_px = 1150;          // Nominal focal length; each camera varies by +-2%.
  double position_jitter_mm = 30;  // Seeded perturbation of each camera position (per axis).
  double aim_jitter_mm = 40;       // Seeded perturbation of the aim point (per axis).
  double roll_jitter_deg = 1.0;    // Seeded roll about the optical axis.
  double k1 = -0.2, k2 = 0.07;     // Nominal radial distortion (each camera varies slightly).
  uint64_t seed = 1;

  Status Check() const;
};

// Cameras "cam_0".."cam_{N-1}", evenly spaced on the ring (camera i at azimuth 2*pi*i/N + pi/N),
// each looking at (0, 0, aim_height_mm) with the image up roughly towards world +Z. Deterministic
// from options.seed. Call Check() first; invalid options give an empty rig.
std::vector<CameraModel> MakeRig(const RigOptions& options);

}  // namespace mocap::sim
