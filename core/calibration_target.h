// SPDX-License-Identifier: Apache-2.0
// Calibration targets as data: wands (waved through the volume) and floor frames (an L-frame
// laid on the floor), each a rigid set of markers at known places in the target's own frame.
#pragma once

#include <string>
#include <string_view>
#include <vector>

#include <Eigen/Core>

#include "core/status.h"

namespace mocap {

enum class TargetKind {
  kWand,        // Waved through the volume; its marker distances give the metric scale.
  kFloorFrame,  // Laid on the floor; its frame becomes the world frame.
};

struct TargetMarker {
  std::string name;
  Eigen::Vector3d position_in_target_mm = Eigen::Vector3d::Zero();
};

// A rigid calibration object.
//
// Target frame conventions:
//  - linear wand: markers on the +X axis, the first at the origin, in order along the wand
//    (the middle marker off centre, so the two ends can be told apart);
//  - T-wand: the first three markers are the cross bar on the X axis, the others on the stem
//    along +Y;
//  - floor frame: the target frame is the world frame it sets: origin at the corner marker's
//    foot, X along the long arm, Y along the short arm, Z up; marker centres sit at their
//    height above the floor (their z).
struct CalibrationTarget {
  std::string name;
  std::string description;
  TargetKind kind = TargetKind::kWand;
  double marker_diameter_mm = 14.5;
  std::vector<TargetMarker> markers;

  // True when every marker lies on one straight line (a linear wand).
  bool IsLinear() const;
  // Distance between the first and the last marker (a linear wand's length).
  double LengthMm() const;
  // Distance between markers i and j.
  double DistanceMm(int i, int j) const;
};

// Loads a target TOML file:
//   name = "wand500"
//   description = "..."
//   kind = "wand"            # or "floor_frame"
//   marker_diameter_mm = 14.5
//   [[marker]]
//   name = "end_a"
//   position_mm = [0, 0, 0]
// Needs at least 3 markers, unique names, distinct positions at least one marker diameter
// apart; a floor frame's markers must not be collinear. Errors name the file, the marker and
// the field.
StatusOr<CalibrationTarget> LoadCalibrationTarget(const std::string& path);

// A target shipped with the tool (data/targets/<name>.toml): "wand500" (3-marker linear wand,
// 500 mm), "twand5" (5-marker T-wand), "lframe4" (4-marker L-frame). A name ending in .toml is
// read as a path.
StatusOr<CalibrationTarget> LoadBuiltinCalibrationTarget(std::string_view name_or_path);

}  // namespace mocap
