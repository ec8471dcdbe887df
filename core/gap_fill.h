// SPDX-License-Identifier: Apache-2.0
// Gap filling of labeled marker takes: the seed's rigid-neighbour method, spline, pattern and a
// skeleton hook, with `auto` choosing per gap, and a table of every gap and how it was filled.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include <Eigen/Core>

#include "core/marker_take.h"
#include "core/status.h"

namespace mocap {

// A gap: a maximal run of invalid samples of one marker with a valid sample on both sides.
// Leading and trailing absence (a marker not yet seen, or lost for the rest of the take) is not
// a gap: nothing brackets it, so no method here can anchor a fill there and FindGaps leaves it
// out.
struct Gap {
  int point = 0;           // Index into MarkerTake::labels.
  int64_t first_row = 0;   // Sample row (0-based) of the first missing frame.
  int64_t num_frames = 0;  // Missing frames; rows first_row .. first_row + num_frames - 1.
  int64_t last_row() const { return first_row + num_frames - 1; }
};

// Every gap of every marker, ordered by point, then by first_row.
std::vector<Gap> FindGaps(const MarkerTake& take);

enum class GapFillMethod {
  kNone,      // Report only: used in GapReport::method for a gap left unfilled.
  kAuto,      // Per gap: spline if short, else rigid, else skeleton (if given), else pattern.
  kRigid,     // The seed's method: three rigid neighbours and the static trial.
  kSpline,    // Spline through the samples on both sides (short gaps), see SplineFit.
  kPattern,   // Follow the best-correlated marker, blended onto both ends.
  kSkeleton,  // Marker predicted by a solved skeleton, through SkeletonMarkerPredictor.
};

// "none", "auto", "rigid", "spline", "pattern", "skeleton".
std::string_view GapFillMethodName(GapFillMethod method);
// Inverse of GapFillMethodName (not "none"); the error lists the accepted names.
StatusOr<GapFillMethod> ParseGapFillMethod(std::string_view name);

// Where the rigid method takes the missing marker's coordinates in its neighbours' frame.
enum class RigidReference {
  // The seed's step 3: averaged over the frames of the static trial. The default, because it
  // is the seed's method, and because the reference then comes from a trial where every marker
  // is seen clearly, not from the frames next to the gap, where a marker about to be lost is
  // often partly hidden or merged with a neighbour and measured with a bias. The blend at the
  // ends makes the fill continuous either way.
  kStaticTrial,
  // From the take's own valid frames just before and after the gap (rigid_context_frames on
  // each side), interpolated linearly across the gap; needs no static trial. On the real walk
  // of the tests both references give the same errors within 0.1 mm.
  kAdjacentFrames,
};

// How the spline fill uses the samples around the gap.
enum class SplineFit {
  // A quintic fitted by least squares (Woltring-style; smooths), blended onto the two
  // bracketing samples. The default: on raw triangulated data it averages the noise away
  // (error ~0.1 mm at 0.05 mm noise), where interpolation amplifies it.
  kSmoothingQuintic,
  // A cubic spline through every context sample. Better on data already smoothed by another
  // system (0.04-0.12 mm against 0.1-1 mm on the real walk for 0.1 s gaps).
  kInterpolatingCubic,
};

// Hook for the skeleton-based fill (the solved skeleton predicts where a marker is). The
// skeleton solver implements it; until a solved skeleton is passed, kSkeleton gaps are left
// unfilled with the reason "needs a solved skeleton".
class SkeletonMarkerPredictor {
 public:
  virtual ~SkeletonMarkerPredictor() = default;
  // Where marker `point` is at sample row `row` (world frame, mm), or nullopt when the skeleton
  // cannot say (segment not solved in that frame).
  virtual std::optional<Eigen::Vector3d> PredictMarker(int point, int64_t row) const = 0;
};

struct GapFillOptions {
  GapFillMethod method = GapFillMethod::kAuto;  // Not kNone.
  // Gaps longer than this are refused by every method (0: no limit).
  int max_gap_frames = 0;

  // kSpline: longest gap it fills (and, under kAuto, gaps up to this length use the spline).
  // 10 frames is 83 ms at 120 Hz: short enough for a polynomial not to wander.
  int spline_max_gap_frames = 10;
  // Valid samples on each side of the gap the spline is fitted to (at least 3).
  int spline_context_frames = 5;
  SplineFit spline_fit = SplineFit::kSmoothingQuintic;

  // kRigid (seed-method.md, "Restoring lost markers").
  RigidReference rigid_reference = RigidReference::kStaticTrial;
  // Frames on each side of the gap over which the constancy of distances is measured (0: the
  // whole take). 1000 (8 s at 120 Hz) covers short takes whole, judges rigidity near where it
  // is used, and bounds the cost on long takes.
  int rigid_window_frames = 1000;
  // A neighbour is rigid with the marker when the standard deviation of their distance over
  // the window is at most this. Skin moves markers on one segment by a few mm; markers on
  // different segments change their distance by tens of mm.
  double rigid_max_distance_sd_mm = 4.0;
  // Neighbours farther than this (mean distance to the marker) are not considered.
  double rigid_max_neighbour_distance_mm = 600.0;
  // Frames (in the window) where marker and neighbour are both valid, needed to judge rigidity.
  int rigid_min_common_frames = 10;
  // A triple's frame is well conditioned when, in every frame used, the triangle's smallest
  // height is at least this fraction of its longest side (0.5 * sqrt(3) = 0.866 for an
  // equilateral triangle, 0 when collinear).
  double rigid_min_triangle_shape = 0.1;
  // Candidates (best first) among which the triple is chosen: C(8, 3) = 56 triples at most.
  int rigid_max_candidates = 8;
  // kAdjacentFrames: valid frames on each side of the gap that give the local coordinates.
  int rigid_context_frames = 5;

  // kPattern: frames on each side of the gap over which a donor's motion is compared.
  int pattern_window_frames = 60;
  // A donor is accepted when the RMS variation of its offset to the marker over the window
  // (the part of the marker's motion it does not explain) is at most this.
  double pattern_max_offset_rms_mm = 15.0;
  // Frames (in the window, on each side) where marker and donor are both valid.
  int pattern_min_common_frames = 5;

  // kSkeleton (and kAuto after rigid): borrowed, may be null.
  const SkeletonMarkerPredictor* skeleton = nullptr;

  Status Check() const;
};

// One row of the gap table.
struct GapReport {
  Gap gap;
  std::string label;
  int64_t first_frame = 0;  // File frame number of the first missing frame (take.first_frame +
                            // gap.first_row).
  GapFillMethod method = GapFillMethod::kNone;  // Method that filled it; kNone when unfilled.
  bool filled() const { return method != GapFillMethod::kNone; }
  std::vector<std::string> neighbours;  // Rigid: the three (origin first); pattern: the donor.
  // Filled: what the blend corrected at the two ends (|measured - prediction|, mm; noise level
  // for the spline). A large value says the prediction was off.
  double start_offset_mm = 0;
  double end_offset_mm = 0;
  // Unfilled: why, one reason per method tried ("rigid: fewer than three rigid neighbours valid
  // through the gap; pattern: ..."). Filled: empty.
  std::string reason;
};

struct GapFillResult {
  // The input take with the gaps filled. Filled samples have residual_mm = 0 and camera_mask = 0:
  // the C3D convention for interpolated data (a residual of 0 means "computed, not measured";
  // negative means invalid), which WriteC3d stores as is, so exporters and users can tell them
  // apart from measured samples (residual > 0 or a camera bit set).
  MarkerTake take;
  std::vector<GapReport> gaps;  // One per gap found, ordered as FindGaps.
  int num_filled = 0;
  int num_unfilled = 0;
};

// Fills the gaps of `take` with options.method. `static_trial` (may be null) is the static
// trial of the same subject, matched to the take by label; the rigid method with
// kStaticTrial needs it. Every fill reads only the measured samples of `take`, never another
// gap's fill, so results do not depend on the order gaps are visited. Errors: invalid options,
// or a take / static trial that fails MarkerTake::Check (the message names which). A gap that
// cannot be filled is not an error: it is reported with its reason.
StatusOr<GapFillResult> FillGaps(const MarkerTake& take, const MarkerTake* static_trial,
                                 const GapFillOptions& options);

// The gap table as aligned text, one line per gap (marker, first frame, length, method,
// neighbours, offsets or reason), for the CLI and reports.
std::string FormatGapTable(const GapFillResult& result);

}  // namespace mocap
