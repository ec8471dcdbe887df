// SPDX-License-Identifier: Apache-2.0
// Floor calibration: target markers found among triangulated points by their pairwise
// distances, averaged over frames, fitted rigidly (Umeyama) to set the world frame.
#include "triangulation/floor_calibration.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>
#include <utility>

#include <Eigen/Geometry>
#include <Eigen/SVD>

namespace mocap::triangulation {
namespace {

// A frame with more points than this (a body in the volume) is skipped: the floor take is of
// a static target in an empty volume, and the search below grows with the count.
constexpr size_t kMaxPointsPerFrame = 200;

std::string Mm(double value) {
  char text[32];
  std::snprintf(text, sizeof(text), "%.1f", value);
  return text;
}

// Finds the assignments of target markers to distinct points whose pairwise distances match
// the target's within an RMS of max_rms_mm (depth-first, pruned by the largest single-pair
// error an RMS that small allows).
class AssignmentSearch {
 public:
  AssignmentSearch(const Eigen::MatrixXd& target_distance_mm, double max_rms_mm)
      : target_distance_mm_(target_distance_mm),
        num_markers_(static_cast<int>(target_distance_mm.rows())),
        num_pairs_(num_markers_ * (num_markers_ - 1) / 2),
        max_sum_sq_(max_rms_mm * max_rms_mm * num_pairs_),
        max_pair_error_mm_(std::sqrt(max_sum_sq_)),
        current_(static_cast<size_t>(num_markers_)),
        best_(static_cast<size_t>(num_markers_)) {}

  // Returns the number of assignments found (stops counting at 2); best() is the one with the
  // lowest distance error.
  int Run(const std::vector<Eigen::Vector3d>& points) {
    points_ = &points;
    used_.assign(points.size(), false);
    found_ = 0;
    best_sum_sq_ = max_sum_sq_;
    Recurse(0, 0.0);
    return found_;
  }
  const std::vector<int>& best() const { return best_; }
  double best_rms_mm() const { return std::sqrt(best_sum_sq_ / num_pairs_); }

 private:
  void Recurse(int marker, double sum_sq) {
    if (found_ >= 2) return;
    if (marker == num_markers_) {
      ++found_;
      if (found_ == 1 || sum_sq < best_sum_sq_) {
        best_sum_sq_ = sum_sq;
        best_ = current_;
      }
      return;
    }
    const std::vector<Eigen::Vector3d>& points = *points_;
    for (size_t p = 0; p < points.size(); ++p) {
      if (used_[p]) continue;
      double s = sum_sq;
      bool fits = true;
      for (int q = 0; q < marker && fits; ++q) {
        const double error = (points[p] - points[static_cast<size_t>(current_[q])]).norm() -
                             target_distance_mm_(marker, q);
        fits = std::abs(error) <= max_pair_error_mm_;
        s += error * error;
      }
      if (!fits || s > max_sum_sq_) continue;
      used_[p] = true;
      current_[static_cast<size_t>(marker)] = static_cast<int>(p);
      Recurse(marker + 1, s);
      used_[p] = false;
    }
  }

  const Eigen::MatrixXd& target_distance_mm_;
  const int num_markers_;
  const int num_pairs_;
  const double max_sum_sq_;
  const double max_pair_error_mm_;
  const std::vector<Eigen::Vector3d>* points_ = nullptr;
  std::vector<bool> used_;
  std::vector<int> current_;
  std::vector<int> best_;
  double best_sum_sq_ = 0.0;
  int found_ = 0;
};

double Median(std::vector<double>* values) {
  const size_t mid = values->size() / 2;
  std::nth_element(values->begin(), values->begin() + static_cast<std::ptrdiff_t>(mid),
                   values->end());
  return (*values)[mid];
}

// The new world frame from a linear wand laid flat: origin under its first marker, X along it,
// Z the cameras' mean up (minus image y) made perpendicular to X.
StatusOr<Rigid3d> WandOnFloor(const std::vector<Eigen::Vector3d>& markers_in_old_mm,
                              const CalibrationTarget& target,
                              const std::vector<CameraModel>& cameras,
                              std::vector<Eigen::Vector3d>* markers_in_new_mm) {
  if (cameras.empty()) {
    return Status::Error("floor calibration: a linear wand ('" + target.name +
                         "') laid flat needs the cameras to tell which way is up");
  }
  const size_t n = markers_in_old_mm.size();
  const Eigen::Vector3d target_axis =
      (target.markers.back().position_in_target_mm - target.markers.front().position_in_target_mm)
          .normalized();
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  double mean_along = 0.0;
  std::vector<double> along(n);
  for (size_t i = 0; i < n; ++i) {
    along[i] = (target.markers[i].position_in_target_mm - target.markers[0].position_in_target_mm)
                   .dot(target_axis);
    mean += markers_in_old_mm[i];
    mean_along += along[i];
  }
  mean /= static_cast<double>(n);
  mean_along /= static_cast<double>(n);
  // The least-squares line through the markers: the principal direction of their scatter.
  Eigen::Matrix3d scatter = Eigen::Matrix3d::Zero();
  for (const Eigen::Vector3d& m : markers_in_old_mm) scatter += (m - mean) * (m - mean).transpose();
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(scatter, Eigen::ComputeFullU);
  Eigen::Vector3d x_axis = svd.matrixU().col(0);
  if (x_axis.dot(markers_in_old_mm.back() - markers_in_old_mm.front()) < 0) x_axis = -x_axis;

  Eigen::Vector3d up = Eigen::Vector3d::Zero();
  for (const CameraModel& camera : cameras) {
    // Image rows point down: the camera's -y axis, in world coordinates, is its "up".
    up -= camera.cam_from_world().RotationMatrix().row(1).transpose();
  }
  up -= up.dot(x_axis) * x_axis;
  if (up.norm() < 1e-3 * static_cast<double>(cameras.size())) {
    return Status::Error("floor calibration: the cameras' mean up is along the wand ('" +
                         target.name + "'): cannot tell the floor's Z; use an L-frame");
  }
  const Eigen::Vector3d z_axis = up.normalized();
  const Eigen::Vector3d y_axis = z_axis.cross(x_axis);
  const double radius_mm = 0.5 * target.marker_diameter_mm;
  const Eigen::Vector3d first_on_line = mean - (mean_along * x_axis);
  const Eigen::Vector3d origin_in_old = first_on_line - radius_mm * z_axis;
  Eigen::Matrix3d new_from_old;
  new_from_old.row(0) = x_axis.transpose();
  new_from_old.row(1) = y_axis.transpose();
  new_from_old.row(2) = z_axis.transpose();
  markers_in_new_mm->resize(n);
  for (size_t i = 0; i < n; ++i) (*markers_in_new_mm)[i] = Eigen::Vector3d(along[i], 0, radius_mm);
  return Rigid3d(Eigen::Quaterniond(new_from_old), -(new_from_old * origin_in_old));
}

}  // namespace

Status FloorOptions::Check() const {
  if (!(max_distance_error_mm > 0))
    return Status::Error("floor calibration: max_distance_error_mm must be > 0");
  if (min_frames < 1) return Status::Error("floor calibration: min_frames must be at least 1");
  return Status::Ok();
}

StatusOr<FloorResult> SolveFloor(std::span<const std::vector<Eigen::Vector3d>> points_per_frame,
                                 const CalibrationTarget& target,
                                 const std::vector<CameraModel>& cameras,
                                 const FloorOptions& options) {
  if (Status s = options.Check(); !s.ok()) return s;
  const int m = static_cast<int>(target.markers.size());
  if (m < 3) {
    return Status::Error("floor calibration: target '" + target.name +
                         "' has fewer than 3 markers");
  }
  Eigen::MatrixXd target_distance_mm(m, m);
  std::vector<Eigen::Vector3d> target_points(static_cast<size_t>(m));
  for (int i = 0; i < m; ++i) {
    target_points[static_cast<size_t>(i)] =
        target.markers[static_cast<size_t>(i)].position_in_target_mm;
    for (int j = 0; j < m; ++j) target_distance_mm(i, j) = target.DistanceMm(i, j);
  }
  AssignmentSearch search(target_distance_mm, options.max_distance_error_mm);
  // Markers told apart by distances only: a target that matches itself in another order (e.g.
  // equal arms) cannot be fitted in a unique orientation.
  if (search.Run(target_points) > 1) {
    return Status::Error("floor calibration: target '" + target.name +
                         "' has markers that its pairwise distances cannot tell apart (within "
                         "max_distance_error_mm = " +
                         Mm(options.max_distance_error_mm) +
                         " mm): use a target with distinct distances");
  }

  // Per frame: the target's markers, identified by distances.
  const int num_frames = static_cast<int>(points_per_frame.size());
  std::vector<std::vector<Eigen::Vector3d>> found;  // Frames showing the target, target order.
  int ambiguous = 0;
  for (const std::vector<Eigen::Vector3d>& points : points_per_frame) {
    if (points.size() < static_cast<size_t>(m) || points.size() > kMaxPointsPerFrame) continue;
    const int count = search.Run(points);
    if (count == 0) continue;
    if (count > 1) {
      ++ambiguous;  // A stray close to a marker: which point is the marker is not certain.
      continue;
    }
    std::vector<Eigen::Vector3d>& markers = found.emplace_back(static_cast<size_t>(m));
    for (int i = 0; i < m; ++i) {
      markers[static_cast<size_t>(i)] =
          points[static_cast<size_t>(search.best()[static_cast<size_t>(i)])];
    }
  }

  // The target is static: a frame whose markers stray from the median over frames (a marker
  // swapped with a nearby stray, a merged image) is inconsistent and left out.
  std::vector<Eigen::Vector3d> median(static_cast<size_t>(m));
  std::vector<double> values(found.size());
  for (int i = 0; i < m; ++i) {
    for (int axis = 0; axis < 3; ++axis) {
      for (size_t f = 0; f < found.size(); ++f) values[f] = found[f][static_cast<size_t>(i)](axis);
      median[static_cast<size_t>(i)](axis) = values.empty() ? 0.0 : Median(&values);
    }
  }
  FloorResult result;
  result.markers_in_old_mm.assign(static_cast<size_t>(m), Eigen::Vector3d::Zero());
  int inconsistent = 0;
  for (const std::vector<Eigen::Vector3d>& markers : found) {
    bool consistent = true;
    for (int i = 0; i < m; ++i) {
      consistent =
          consistent && (markers[static_cast<size_t>(i)] - median[static_cast<size_t>(i)]).norm() <=
                            options.max_distance_error_mm;
    }
    if (!consistent) {
      ++inconsistent;
      continue;
    }
    for (int i = 0; i < m; ++i)
      result.markers_in_old_mm[static_cast<size_t>(i)] += markers[static_cast<size_t>(i)];
    ++result.frames_used;
  }
  if (result.frames_used < options.min_frames) {
    return Status::Error(
        "floor calibration: only " + std::to_string(result.frames_used) + " of " +
        std::to_string(num_frames) + " frames show all " + std::to_string(m) +
        " markers of target '" + target.name + "' with pairwise distances within " +
        Mm(options.max_distance_error_mm) + " mm (" + std::to_string(ambiguous) + " ambiguous, " +
        std::to_string(inconsistent) + " inconsistent with the other frames); min_frames is " +
        std::to_string(options.min_frames) + ". Is '" + target.name +
        "' the target on the floor, fully in view of at least two cameras?");
  }
  for (Eigen::Vector3d& p : result.markers_in_old_mm) p /= result.frames_used;

  // The markers' places in the new world frame, then the rigid fit old_from_new.
  std::vector<Eigen::Vector3d> markers_in_new_mm(static_cast<size_t>(m));
  Rigid3d old_from_new;
  if (target.IsLinear()) {
    StatusOr<Rigid3d> new_from_old =
        WandOnFloor(result.markers_in_old_mm, target, cameras, &markers_in_new_mm);
    if (!new_from_old.ok()) return new_from_old.status();
    old_from_new = new_from_old->Inverse();
  } else {
    // A floor frame's target frame is the world it sets; a wand laid flat has its marker
    // centres one marker radius above the floor.
    const Eigen::Vector3d lift(
        0, 0, target.kind == TargetKind::kWand ? 0.5 * target.marker_diameter_mm : 0.0);
    Eigen::Matrix3Xd src(3, m), dst(3, m);
    for (int i = 0; i < m; ++i) {
      markers_in_new_mm[static_cast<size_t>(i)] = target_points[static_cast<size_t>(i)] + lift;
      src.col(i) = markers_in_new_mm[static_cast<size_t>(i)];
      dst.col(i) = result.markers_in_old_mm[static_cast<size_t>(i)];
    }
    // Least-squares rigid fit without scale: Umeyama, IEEE TPAMI 13(4), 1991.
    const Eigen::Matrix4d t = Eigen::umeyama(src, dst, false);
    old_from_new = Rigid3d(Eigen::Quaterniond(Eigen::Matrix3d(t.topLeftCorner<3, 3>())),
                           t.topRightCorner<3, 1>());
  }
  result.new_world_from_old = old_from_new.Inverse();
  double sum_sq = 0.0;
  for (int i = 0; i < m; ++i) {
    sum_sq += (old_from_new * markers_in_new_mm[static_cast<size_t>(i)] -
               result.markers_in_old_mm[static_cast<size_t>(i)])
                  .squaredNorm();
  }
  result.fit_rms_mm = std::sqrt(sum_sq / m);

  // A rigid fit cannot mirror, so cameras below the floor mean the target was seen from below
  // or laid face down (a planar wand), or the calibration itself is mirrored.
  for (const CameraModel& camera : cameras) {
    const double z_mm = (result.new_world_from_old * camera.center_in_world()).z();
    if (!(z_mm > 0)) {
      return Status::Error("floor calibration: camera '" + camera.name() +
                           "' ends up below the floor (z = " + Mm(z_mm) +
                           " mm): the target's Z points away from the cameras (target '" +
                           target.name + "' upside down, or a mirrored calibration)");
    }
  }
  return result;
}

void ApplyFloor(const Rigid3d& new_world_from_old, std::vector<CameraModel>* cameras) {
  const Rigid3d old_from_new = new_world_from_old.Inverse();
  for (CameraModel& camera : *cameras)
    camera.set_cam_from_world(camera.cam_from_world() * old_from_new);
}

}  // namespace mocap::triangulation
