// SPDX-License-Identifier: Apache-2.0
// WandDetector: wand identification in one camera's centroids by collinearity and spacing ratio.
#include "triangulation/wand_detect.h"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <string>
#include <utility>

namespace mocap::triangulation {
namespace {

using Bar = WandDetector::Bar;

// Relative tolerance of the target's own collinearity (its geometry is exact data).
constexpr double kTargetLineTolerance = 1e-6;
// Most candidate placements of one bar kept per camera (T-wand): each bar of the true wand
// gives at most two (the stem and the cross bar can each read as the other), so more means
// a cluttered view where a unique answer is unlikely anyway.
constexpr int kMaxBarCandidates = 32;

// Where one bar may lie in the image: the usable-centroid index of each bar position.
struct BarCandidate {
  std::array<int, WandDetector::kMaxBarMarkers> point{};
  // Another centroid on the bar between its ends, or two matches for one marker: if this
  // placement is the wand, which centroid is which is not certain.
  bool ambiguous = false;
};

double Cross(const Eigen::Vector2d& a, const Eigen::Vector2d& b) {
  return a.x() * b.y() - a.y() * b.x();
}

// Every placement of `bar` among points[0..n): ordered end pairs at least min_length_px apart
// with a centroid on the line between them at each inner marker's ratio. Fills up to
// `capacity` candidates and returns how many were found, stopping early at capacity + 1.
// `diameters_px` are the blobs' diameters from their areas (0: unknown).
int FindBarCandidates(std::span<const Eigen::Vector2d> points, std::span<const double> diameters_px,
                      const Bar& bar, double marker_diameter_mm, const WandDetectOptions& options,
                      BarCandidate* candidates, int capacity) {
  const int n = static_cast<int>(points.size());
  const double size_tolerance = options.size_tolerance;
  const bool use_size = size_tolerance > 0;
  const double max_length_in_diameters = size_tolerance * bar.length_mm / marker_diameter_mm;
  const int num_inner = bar.size - 2;
  const double min_length2 = options.min_length_px * options.min_length_px;
  int found = 0;
  for (int i = 0; i < n; ++i) {
    for (int j = i + 1; j < n; ++j) {
      const Eigen::Vector2d d = points[j] - points[i];
      const double length2 = d.squaredNorm();
      if (length2 < min_length2 || length2 <= 0.0) continue;
      const double length = std::sqrt(length2);
      const double d_i = diameters_px[i];
      const double d_j = diameters_px[j];
      const bool sized = use_size && d_i > 0 && d_j > 0;
      const double smaller_end = std::min(d_i, d_j);
      const double larger_end = std::max(d_i, d_j);
      if (sized && (larger_end > size_tolerance * smaller_end ||
                    length > max_length_in_diameters * 0.5 * (d_i + d_j))) {
        continue;
      }
      const double max_line_distance =
          options.max_line_distance_px + options.max_line_distance_fraction * length;
      // Matches for each inner marker, orientation 0: points[i] is the bar's first marker,
      // orientation 1: points[j] is.
      std::array<std::array<int, WandDetector::kMaxBarMarkers>, 2> count{};
      std::array<std::array<int, WandDetector::kMaxBarMarkers>, 2> match{};
      int on_segment = 0;
      for (int k = 0; k < n; ++k) {
        if (k == i || k == j) continue;
        const Eigen::Vector2d v = points[k] - points[i];
        const double t = v.dot(d) / length2;
        if (t <= 0.0 || t >= 1.0) continue;
        if (std::abs(Cross(d, v)) > max_line_distance * length) continue;
        ++on_segment;  // Whatever its size: a blob on the bar makes the placement uncertain.
        const double d_k = diameters_px[k];
        if (sized && d_k > 0 &&
            (d_k > size_tolerance * smaller_end || size_tolerance * d_k < larger_end)) {
          continue;
        }
        for (int m = 1; m <= num_inner; ++m) {
          if (std::abs(t - bar.ratio[m]) <= options.ratio_tolerance) {
            ++count[0][m];
            match[0][m] = k;
          }
          if (std::abs(1.0 - t - bar.ratio[m]) <= options.ratio_tolerance) {
            ++count[1][m];
            match[1][m] = k;
          }
        }
      }
      if (on_segment < num_inner) continue;
      for (int orientation = 0; orientation < 2; ++orientation) {
        bool complete = true;
        bool ambiguous = on_segment > num_inner;
        for (int m = 1; m <= num_inner; ++m) {
          complete = complete && count[orientation][m] >= 1;
          ambiguous = ambiguous || count[orientation][m] > 1;
        }
        if (!complete) continue;
        if (found < capacity) {
          BarCandidate& c = candidates[found];
          c.point[0] = orientation == 0 ? i : j;
          c.point[bar.size - 1] = orientation == 0 ? j : i;
          for (int m = 1; m <= num_inner; ++m) c.point[m] = match[orientation][m];
          c.ambiguous = ambiguous;
        }
        if (++found > capacity) return found;
      }
    }
  }
  return found;
}

// Checks that one bar's markers can be told apart and its two ends too: the gaps between
// consecutive ratios must exceed twice the tolerance (a centroid then matches one marker at
// most), and the reversed bar must not match the bar within twice the tolerance.
Status CheckBarRatios(const Bar& bar, const std::string& what, const WandDetectOptions& options,
                      const std::string& wand_name) {
  const double tol2 = 2.0 * options.ratio_tolerance;
  for (int m = 1; m < bar.size; ++m) {
    if (bar.ratio[m] - bar.ratio[m - 1] <= tol2) {
      return Status::Error("wand detection: markers of the " + what + " of wand '" + wand_name +
                           "' are closer (ratio " +
                           std::to_string(bar.ratio[m] - bar.ratio[m - 1]) +
                           " of its length) than twice ratio_tolerance (" +
                           std::to_string(options.ratio_tolerance) + ")");
    }
  }
  bool symmetric = true;
  for (int m = 1; m + 1 < bar.size; ++m) {
    symmetric = symmetric && std::abs(1.0 - bar.ratio[bar.size - 1 - m] - bar.ratio[m]) <= tol2;
  }
  if (symmetric) {
    return Status::Error("wand detection: the " + what + " of wand '" + wand_name +
                         "' is symmetric within twice ratio_tolerance (" +
                         std::to_string(options.ratio_tolerance) +
                         "): its two ends cannot be told apart");
  }
  return Status::Ok();
}

// Orders `indices` along the line from `origin` in direction `axis`; returns the bar.
Bar MakeBar(const CalibrationTarget& wand, std::span<const int> indices,
            const Eigen::Vector3d& origin, const Eigen::Vector3d& axis) {
  Bar bar;
  bar.size = static_cast<int>(indices.size());
  std::vector<std::pair<double, int>> along(indices.size());
  for (int m = 0; m < bar.size; ++m) {
    const int index = indices[static_cast<size_t>(m)];
    along[m] = {(wand.markers[static_cast<size_t>(index)].position_in_target_mm - origin).dot(axis),
                index};
  }
  std::sort(along.begin(), along.end());
  const double first = along[0].first;
  const double length = along[bar.size - 1].first - first;
  bar.length_mm = length;
  for (int m = 0; m < bar.size; ++m) {
    bar.marker[m] = along[m].second;
    bar.ratio[m] = (along[m].first - first) / length;
  }
  return bar;
}

bool OnLine(const Eigen::Vector3d& p, const Eigen::Vector3d& origin, const Eigen::Vector3d& axis,
            double tolerance_mm) {
  const Eigen::Vector3d v = p - origin;
  return (v - v.dot(axis) * axis).norm() <= tolerance_mm;
}

}  // namespace

Status WandDetectOptions::Check() const {
  if (!(max_line_distance_px >= 0))
    return Status::Error("wand detection: max_line_distance_px must be >= 0");
  if (!(max_line_distance_fraction >= 0 && max_line_distance_fraction < 0.5))
    return Status::Error("wand detection: max_line_distance_fraction must be in [0, 0.5)");
  if (!(ratio_tolerance > 0 && ratio_tolerance < 0.25))
    return Status::Error("wand detection: ratio_tolerance must be in (0, 0.25)");
  if (!(min_length_px >= 0)) return Status::Error("wand detection: min_length_px must be >= 0");
  if (!(size_tolerance == 0 || size_tolerance >= 1))
    return Status::Error("wand detection: size_tolerance must be 0 (off) or >= 1");
  if (max_centroids < 3 || max_centroids > kMaxCentroids) {
    return Status::Error("wand detection: max_centroids must be in [3, " +
                         std::to_string(kMaxCentroids) + "]");
  }
  if (!(min_stem_angle_deg >= 0 && min_stem_angle_deg < 90))
    return Status::Error("wand detection: min_stem_angle_deg must be in [0, 90)");
  return Status::Ok();
}

WandDetector::WandDetector(CalibrationTarget wand, WandDetectOptions options)
    : wand_(std::move(wand)), options_(options) {
  status_ = options_.Check();
  if (status_.ok()) status_ = BuildBars();
}

Status WandDetector::BuildBars() {
  const std::string& name = wand_.name;
  const int n = static_cast<int>(wand_.markers.size());
  if (wand_.kind != TargetKind::kWand) {
    return Status::Error("wand detection: target '" + name + "' is not a wand (kind)");
  }
  if (n < 3) return Status::Error("wand detection: wand '" + name + "' has fewer than 3 markers");
  auto pos = [&](int i) -> const Eigen::Vector3d& {
    return wand_.markers[static_cast<size_t>(i)].position_in_target_mm;
  };
  double extent = 0.0;
  for (int i = 0; i < n; ++i) {
    for (int j = i + 1; j < n; ++j) extent = std::max(extent, (pos(i) - pos(j)).norm());
  }
  const double tolerance_mm = kTargetLineTolerance * extent;

  std::array<int, kMaxBarMarkers> indices{};
  if (wand_.IsLinear()) {
    if (n > kMaxBarMarkers) {
      return Status::Error("wand detection: linear wand '" + name + "' has more than " +
                           std::to_string(kMaxBarMarkers) + " markers");
    }
    for (int i = 0; i < n; ++i) indices[i] = i;
    const Eigen::Vector3d axis = (pos(n - 1) - pos(0)).normalized();
    num_bars_ = 1;
    bars_[0] = MakeBar(wand_, std::span<const int>(indices.data(), n), pos(0), axis);
    return CheckBarRatios(bars_[0], "bar", options_, name);
  }

  // T-wand: markers 0-2 the cross bar, the rest a stem through one of them (the hub).
  const int stem_markers = n - 3;
  if (stem_markers < 2 || stem_markers + 1 > kMaxBarMarkers) {
    return Status::Error("wand detection: wand '" + name +
                         "' is neither linear nor a T-wand (3 cross-bar markers, then 2 to " +
                         std::to_string(kMaxBarMarkers - 1) + " stem markers)");
  }
  const Eigen::Vector3d bar_axis = (pos(2) - pos(0)).normalized();
  if (!OnLine(pos(1), pos(0), bar_axis, tolerance_mm)) {
    return Status::Error("wand detection: wand '" + name +
                         "': markers 0-2 (the cross bar of a T-wand) are not on one line");
  }
  int hub = -1;
  Eigen::Vector3d stem_axis = Eigen::Vector3d::Zero();
  for (int h = 0; h < 3; ++h) {
    int farthest = 3;
    for (int s = 3; s < n; ++s) {
      if ((pos(s) - pos(h)).norm() > (pos(farthest) - pos(h)).norm()) farthest = s;
    }
    const Eigen::Vector3d axis = (pos(farthest) - pos(h)).normalized();
    bool on_stem = std::abs(axis.dot(bar_axis)) < 1.0 - 1e-6;
    for (int s = 3; s < n && on_stem; ++s) {
      on_stem = OnLine(pos(s), pos(h), axis, tolerance_mm) && (pos(s) - pos(h)).dot(axis) > 0;
    }
    if (on_stem) {
      hub = h;
      stem_axis = axis;
    }
  }
  if (hub < 0) {
    return Status::Error("wand detection: wand '" + name +
                         "': markers 3.. (the stem of a T-wand) are not on one line through a "
                         "cross-bar marker");
  }
  num_bars_ = 2;
  for (int i = 0; i < 3; ++i) indices[i] = i;
  bars_[0] = MakeBar(wand_, std::span<const int>(indices.data(), 3), pos(0), bar_axis);
  indices[0] = hub;
  for (int s = 3; s < n; ++s) indices[s - 2] = s;
  bars_[1] =
      MakeBar(wand_, std::span<const int>(indices.data(), stem_markers + 1), pos(hub), stem_axis);
  for (int m = 0; m < 3; ++m) {
    if (bars_[0].marker[m] == hub) hub_in_bar0_ = m;
  }
  if (Status s = CheckBarRatios(bars_[0], "cross bar", options_, name); !s.ok()) return s;
  return CheckBarRatios(bars_[1], "stem", options_, name);
}

bool WandDetector::FindInCamera(std::span<const Centroid> centroids,
                                std::vector<Eigen::Vector2d>* pixels_px) const {
  if (!status_.ok()) return false;
  std::array<Eigen::Vector2d, WandDetectOptions::kMaxCentroids> points;
  std::array<double, WandDetectOptions::kMaxCentroids> diameters_px;
  int n = 0;
  for (const Centroid& c : centroids) {
    const bool usable = c.quality == CentroidQuality::kGood ||
                        (options_.use_saturated && c.quality == CentroidQuality::kSaturated);
    if (!usable) continue;
    if (n == options_.max_centroids) return false;
    diameters_px[n] = c.area_px > 0 ? 2.0 * std::sqrt(c.area_px / std::numbers::pi) : 0.0;
    points[n++] = Eigen::Vector2d(c.x_px, c.y_px);
  }
  const int num_markers = static_cast<int>(wand_.markers.size());
  if (n < num_markers) return false;
  const std::span<const Eigen::Vector2d> usable(points.data(), static_cast<size_t>(n));
  const std::span<const double> diameters(diameters_px.data(), static_cast<size_t>(n));
  const double marker_mm = wand_.marker_diameter_mm;

  if (num_bars_ == 1) {
    // Two slots are enough to know whether the wand is there exactly once.
    std::array<BarCandidate, 2> candidates;
    const Bar& bar = bars_[0];
    if (FindBarCandidates(usable, diameters, bar, marker_mm, options_, candidates.data(), 1) != 1)
      return false;
    if (candidates[0].ambiguous) return false;
    pixels_px->resize(static_cast<size_t>(num_markers));
    for (int m = 0; m < bar.size; ++m) {
      (*pixels_px)[static_cast<size_t>(bar.marker[m])] = points[candidates[0].point[m]];
    }
    return true;
  }

  std::array<BarCandidate, kMaxBarCandidates> cross;
  std::array<BarCandidate, kMaxBarCandidates> stem;
  const Bar& cross_bar = bars_[0];
  const Bar& stem_bar = bars_[1];
  const int num_cross = FindBarCandidates(usable, diameters, cross_bar, marker_mm, options_,
                                          cross.data(), kMaxBarCandidates);
  if (num_cross == 0 || num_cross > kMaxBarCandidates) return false;
  const int num_stem = FindBarCandidates(usable, diameters, stem_bar, marker_mm, options_,
                                         stem.data(), kMaxBarCandidates);
  if (num_stem == 0 || num_stem > kMaxBarCandidates) return false;

  const double min_sin = std::sin(options_.min_stem_angle_deg * std::numbers::pi / 180.0);
  int found = 0;
  int found_cross = -1, found_stem = -1;
  for (int a = 0; a < num_cross; ++a) {
    const BarCandidate& c = cross[a];
    const int hub = c.point[hub_in_bar0_];
    const Eigen::Vector2d cross_dir = points[c.point[2]] - points[c.point[0]];
    for (int b = 0; b < num_stem; ++b) {
      const BarCandidate& s = stem[b];
      if (s.point[0] != hub) continue;
      bool distinct = true;
      for (int m = 1; m < stem_bar.size && distinct; ++m) {
        for (int k = 0; k < 3; ++k) distinct = distinct && s.point[m] != c.point[k];
      }
      if (!distinct) continue;
      const Eigen::Vector2d stem_dir = points[s.point[stem_bar.size - 1]] - points[s.point[0]];
      if (std::abs(Cross(cross_dir, stem_dir)) < min_sin * cross_dir.norm() * stem_dir.norm()) {
        continue;
      }
      if (c.ambiguous || s.ambiguous || ++found > 1) return false;
      found_cross = a;
      found_stem = b;
    }
  }
  if (found != 1) return false;
  pixels_px->resize(static_cast<size_t>(num_markers));
  for (int m = 0; m < cross_bar.size; ++m) {
    (*pixels_px)[static_cast<size_t>(cross_bar.marker[m])] = points[cross[found_cross].point[m]];
  }
  for (int m = 1; m < stem_bar.size; ++m) {
    (*pixels_px)[static_cast<size_t>(stem_bar.marker[m])] = points[stem[found_stem].point[m]];
  }
  return true;
}

WandSample WandDetector::FromFrameSet(const FrameSet2D& frame_set) const {
  WandSample sample;
  sample.frame_index = frame_set.index;
  sample.rig_time_ns = frame_set.rig_time_ns;
  std::vector<Eigen::Vector2d> pixels(wand_.markers.size());
  for (size_t c = 0; c < frame_set.cameras.size(); ++c) {
    const CameraCentroids& camera = frame_set.cameras[c];
    if (!camera.present) continue;
    if (FindInCamera(camera.centroids, &pixels)) {
      sample.views.push_back(WandView{static_cast<int>(c), pixels});
    }
  }
  return sample;
}

}  // namespace mocap::triangulation
