// SPDX-License-Identifier: Apache-2.0
// Floor calibration: an L-frame (or a T-wand / linear wand laid flat) on the floor sets the
// world frame: origin, Z up, X axis. The whole calibration is moved into that frame.
#pragma once

#include <span>
#include <vector>

#include <Eigen/Core>

#include "core/calibration_target.h"
#include "core/camera.h"
#include "core/rigid3d.h"
#include "core/status.h"

namespace mocap::triangulation {

struct FloorOptions {
  // The triangulated markers are matched to the target by their pairwise distances; a
  // candidate assignment whose distances differ from the target's by more than this (mm,
  // RMS) is rejected.
  double max_distance_error_mm = 4.0;
  // At least this many frames must show the whole target (the frame is static: its marker
  // positions are averaged over frames).
  int min_frames = 5;

  Status Check() const;
};

struct FloorResult {
  // Maps the calibration's current world frame to the floor frame (the new world).
  Rigid3d new_world_from_old;
  // Mean position of each target marker in the old world frame, target order.
  std::vector<Eigen::Vector3d> markers_in_old_mm;
  double fit_rms_mm = 0.0;  // RMS distance of the fitted target markers from the measured ones.
  int frames_used = 0;
};

// Solves the floor frame from the 3D points triangulated in every frame of the floor take
// (unlabelled; other points, e.g. strays, may be present). A floor-frame target (or any
// target with markers not on one line) is fitted rigidly (Kabsch / Umeyama without scale) and
// its frame becomes the world. A linear wand laid flat sets the origin (first marker's foot)
// and X (along the wand); Z is then taken as the mean "up" of the cameras (which hang above
// the floor, image rows pointing down), made perpendicular to X: good to about the cameras'
// roll, so an L-frame is preferred. `cameras` are those of the calibration being moved (their
// centres decide which side of the floor is up).
StatusOr<FloorResult> SolveFloor(std::span<const std::vector<Eigen::Vector3d>> points_per_frame,
                                 const CalibrationTarget& target,
                                 const std::vector<CameraModel>& cameras,
                                 const FloorOptions& options);

// Moves every camera into the new world frame: cam_from_new = cam_from_old * old_from_new.
void ApplyFloor(const Rigid3d& new_world_from_old, std::vector<CameraModel>* cameras);

}  // namespace mocap::triangulation
