// SPDX-License-Identifier: Apache-2.0
// Calibration target TOML loading and validation.
#include "core/calibration_target.h"

#include <set>
#include <utility>

#include "core/data_path.h"
#include "core/toml_fields.h"

namespace mocap {
namespace {

// Relative tolerance of the collinearity test: a marker within this fraction of the target's
// extent from the line through the two farthest markers is on it.
constexpr double kCollinearTolerance = 1e-6;

bool AllCollinear(const std::vector<TargetMarker>& markers) {
  if (markers.size() < 3) return true;
  // The line through the two farthest-apart markers.
  size_t a = 0, b = 1;
  double best = -1;
  for (size_t i = 0; i < markers.size(); ++i) {
    for (size_t j = i + 1; j < markers.size(); ++j) {
      const double d = (markers[i].position_in_target_mm - markers[j].position_in_target_mm).norm();
      if (d > best) {
        best = d;
        a = i;
        b = j;
      }
    }
  }
  const Eigen::Vector3d origin = markers[a].position_in_target_mm;
  const Eigen::Vector3d axis = (markers[b].position_in_target_mm - origin).normalized();
  for (const TargetMarker& marker : markers) {
    const Eigen::Vector3d offset = marker.position_in_target_mm - origin;
    if ((offset - offset.dot(axis) * axis).norm() > kCollinearTolerance * best) return false;
  }
  return true;
}

}  // namespace

bool CalibrationTarget::IsLinear() const { return AllCollinear(markers); }

double CalibrationTarget::LengthMm() const {
  if (markers.size() < 2) return 0.0;
  return DistanceMm(0, static_cast<int>(markers.size()) - 1);
}

double CalibrationTarget::DistanceMm(int i, int j) const {
  return (markers[static_cast<size_t>(i)].position_in_target_mm -
          markers[static_cast<size_t>(j)].position_in_target_mm)
      .norm();
}

StatusOr<CalibrationTarget> LoadCalibrationTarget(const std::string& path) {
  StatusOr<toml::table> root = toml_fields::ParseFile(path);
  if (!root.ok()) return root.status();
  const std::string where = path + ": ";
  CalibrationTarget target;
  if (Status s = toml_fields::ReadString(*root, "name", true, where, &target.name); !s.ok()) {
    return s;
  }
  if (Status s = toml_fields::ReadString(*root, "description", false, where, &target.description);
      !s.ok()) {
    return s;
  }
  std::string kind;
  if (Status s = toml_fields::ReadString(*root, "kind", true, where, &kind); !s.ok()) return s;
  if (kind == "wand") {
    target.kind = TargetKind::kWand;
  } else if (kind == "floor_frame") {
    target.kind = TargetKind::kFloorFrame;
  } else {
    return Status::Error(where + "'kind' must be \"wand\" or \"floor_frame\", got \"" + kind +
                         "\"");
  }
  if (Status s = toml_fields::ReadNumber(*root, "marker_diameter_mm", false, where,
                                         &target.marker_diameter_mm);
      !s.ok()) {
    return s;
  }
  if (!(target.marker_diameter_mm > 0)) {
    return Status::Error(where + "'marker_diameter_mm' must be positive");
  }
  StatusOr<const toml::array*> markers = toml_fields::TableArray(*root, "marker", true, where);
  if (!markers.ok()) return markers.status();
  std::set<std::string> names;
  for (size_t i = 0; i < (*markers)->size(); ++i) {
    const toml::table& table = *(*markers)->get(i)->as_table();
    const std::string index_where = where + "marker " + std::to_string(i) + ": ";
    TargetMarker marker;
    if (Status s = toml_fields::ReadString(table, "name", true, index_where, &marker.name);
        !s.ok()) {
      return s;
    }
    const std::string marker_where =
        where + "marker " + std::to_string(i) + " (" + marker.name + "): ";
    if (marker.name.empty()) return Status::Error(index_where + "'name' must not be empty");
    if (!names.insert(marker.name).second) {
      return Status::Error(marker_where + "'name' is used by an earlier marker");
    }
    if (Status s = toml_fields::ReadVector3(table, "position_mm", true, marker_where,
                                            &marker.position_in_target_mm);
        !s.ok()) {
      return s;
    }
    for (const TargetMarker& other : target.markers) {
      if ((other.position_in_target_mm - marker.position_in_target_mm).norm() <
          target.marker_diameter_mm) {
        return Status::Error(marker_where + "closer than one marker diameter to '" + other.name +
                             "'");
      }
    }
    target.markers.push_back(std::move(marker));
  }
  if (target.markers.size() < 3) {
    return Status::Error(where + "a target needs at least 3 markers, got " +
                         std::to_string(target.markers.size()));
  }
  if (target.kind == TargetKind::kFloorFrame && target.IsLinear()) {
    return Status::Error(where + "the markers of a floor frame must not lie on one line");
  }
  return target;
}

StatusOr<CalibrationTarget> LoadBuiltinCalibrationTarget(std::string_view name_or_path) {
  const std::string name(name_or_path);
  if (name.size() > 5 && name.compare(name.size() - 5, 5, ".toml") == 0) {
    return LoadCalibrationTarget(name);
  }
  const std::string path = FindDataFile("targets/" + name + ".toml");
  if (path.empty()) {
    return Status::Error("unknown calibration target '" + name +
                         "' (built in: wand500, twand5, lframe4; or give a .toml path)");
  }
  return LoadCalibrationTarget(path);
}

}  // namespace mocap
